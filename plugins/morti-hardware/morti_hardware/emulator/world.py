"""The emulated robot on its treadmill: MuJoCo's Morti, the lift that holds it in the air, the
belt and rail, and each device's state as its bus would show it.

One :meth:`World.advance` is one control period of physics with the currents the motor boards
hold: joint angles become encoder counts, the domes' normal force a FootTile pressure (first-order
lag, noise, a conversion every ``contact_every`` periods), currents the ACS723's input current.
Body x is ground truth; the belt follows the treadmill's speed command with a lag, so the rail
reads x minus belt travel. Each board switches itself off when no valid frame came within its
time-out; the time its outputs went off is kept.

The robot's non-idealities (``robot.rig``, e.g. ``robot=morti_rig``) live here, behind the
buses: the physical ones in MuJoCo's model; the boards' currents pass the actuation latency, the
current loop and the gearbox's backlash (the hip and knee rotor counts read the rotor inside the
play); the joint encoders and the FootTiles see the physics ``sensor_latency_ticks`` late; a
contact loss is a FootTile reading idle pressure for its conversions.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from morti_hardware import frames
from morti_hardware.options import HardwareOptions
from morti_hardware.wiring import GEOMETRY, Geometry

BELT_TIME_CONSTANT_S = 0.3
"""The treadmill's belt speed follows its command with this first-order lag (s)."""
BOARD_RESISTANCE_OHM = 0.2
"""Winding resistance seen by a board's input current (I²R), per motor."""
BUS_VOLTAGE = 24.0
"""Two 12 V lead batteries in series (S1)."""


@dataclass
class Board:
    """One motor-driver board's state: what it applies and when it heard from the host."""

    hip_a: float = 0.0
    knee_a: float = 0.0
    hip_on: bool = False
    knee_on: bool = False
    last_frame_s: float = -math.inf
    timed_out: bool = False
    off_at_s: float | None = None  # when its outputs last went from on to off
    rotor_offset: np.ndarray = field(default_factory=lambda: np.zeros(2))  # counts at power-up

    @property
    def on(self) -> bool:
        return self.hip_on or self.knee_on

    def switch(self, hip_on: bool, knee_on: bool, at_s: float) -> None:
        if self.on and not (hip_on or knee_on):
            self.off_at_s = at_s
        self.hip_on, self.knee_on = hip_on, knee_on


class World:
    """MuJoCo's Morti seen through the robot's devices."""

    def __init__(self, options: HardwareOptions, robot: object, seed: int,
                 geometry: Geometry = GEOMETRY) -> None:
        from morti_lab.backends.base import Command
        from morti_lab.backends.foottile import RIG_STREAM, ContactFaults, FootTile
        from morti_lab.backends.mujoco import MujocoBackend, MujocoOptions
        from morti_lab.backends.rig import with_rig

        self.options, self.robot, self.geometry = options, robot, geometry
        self.physics = with_rig(MujocoBackend(MujocoOptions(), robot, seed), robot, "python",
                                contact_loss=False)
        self.dt = self.physics.control_dt
        rig = robot.options.rig
        self.contact_loss: ContactFaults | None = None
        """The rig's contact loss (``robot.rig.contact_loss_*``): a FootTile that reads idle
        pressure for the loss's conversions; None when off."""
        if rig.contact_loss_rate_hz > 0:
            sample = self.dt * options.contact_every
            self.contact_loss = ContactFaults(
                min(1.0, rig.contact_loss_rate_hz * sample), "missed", 0.0, math.inf, sample,
                hold=max(1, int(round(rig.contact_loss_s / sample))), stream=RIG_STREAM)
        self._forces = np.zeros((rig.sensor_latency_ticks + 1, 4))
        """The domes' normal forces on their way to the FootTiles (the sensor latency)."""
        self.timeout_s = options.driver_timeout_periods * self.dt
        self._command = Command()
        self._foot = FootTile(robot.options.foot, self.dt)
        self.boards = [Board() for _ in range(4)]
        self.time = 0.0
        self.pressure = np.zeros(4)
        self.new_data = np.zeros(4, dtype=bool)
        self.stuck = np.zeros(4, dtype=bool)  # a FootTile that stopped converting
        self.numb = np.zeros(4, dtype=bool)  # a FootTile that reads idle (lost contact)
        self.belt_speed_command = 0.0
        self.belt_speed = 0.0
        self.belt_travel = 0.0
        self.held = False
        self._hold_height = 0.0
        self._ground_height = 0.0
        self._lowering = False
        self._rng = np.random.default_rng(seed)
        self._period = 0
        motors = robot.options.motors
        self._gears = np.array([motors.hip_gear, motors.knee_gear])
        self._torque_constant = motors.torque_constant
        self.reset(seed, options.start == "air")

    # -- life cycle --------------------------------------------------------------------------

    def reset(self, seed: int, air: bool) -> None:
        """The robot standing on the belt, or held above it (``air``); the boards' rotor
        counters start from a random power-up offset."""
        self._rng = np.random.default_rng((seed, 7))
        self.physics.reset(seed)
        _, _, self._ground_height = self.robot.initial_pose(seed)
        self.held = air
        self._hold_height = self._ground_height + self.options.air_clearance
        self._lowering = False
        if self.held:
            self._hold()
        self.boards = [Board(rotor_offset=self._rng.integers(0, 65536, 2).astype(float))
                       for _ in range(4)]
        self.stuck[:] = False
        self.numb[:] = False
        self.belt_speed_command = self.belt_speed = self.belt_travel = 0.0
        self._forces[:] = self.physics.foot_force()
        if self.contact_loss is not None:
            self.contact_loss.reset(seed)
        self._foot.reset(self._forces[0])
        self._foot.reseed(seed)
        self._period = 0
        self._convert()

    def align_conversions(self) -> None:
        """The FootTiles convert from now on every ``contact_every`` periods, in phase with the
        loop's samples (the loop reads right after a conversion)."""
        self._period = 0

    def lower(self) -> None:
        """Start lowering the robot onto the belt (it is released on touching it)."""
        if self.held:
            self._lowering = True

    # -- one control period --------------------------------------------------------------------

    def advance(self) -> None:
        command, now = self._command, self.time
        for leg, board in enumerate(self.boards):
            if board.on and now - board.last_frame_s >= self.timeout_s - 1e-9:
                board.timed_out = True
                board.switch(False, False, now)
            command.hip_current[leg] = board.hip_a if board.hip_on else 0.0
            command.knee_current[leg] = board.knee_a if board.knee_on else 0.0
        command.hip_enabled[:] = True
        self.physics.step(command)
        if self.held:
            self._hold()
        dt = self.dt
        self.belt_speed += (self.belt_speed_command - self.belt_speed) * dt / (
            BELT_TIME_CONSTANT_S + dt)
        self.belt_travel += self.belt_speed * dt
        forces = self._forces
        forces[:-1] = forces[1:]
        forces[-1] = self.physics.foot_force()
        self._foot.update(forces[0])
        self.time = now + dt
        self._period += 1
        if self._period % self.options.contact_every == 0:
            self._convert()

    def _hold(self) -> None:
        data = self.physics.data
        if self._lowering:
            self._hold_height -= self.options.lowering_speed * self.dt
            if self._hold_height <= self._ground_height:
                self.held = self._lowering = False
                return
        data.qpos[0:3] = (0.0, self._hold_height, 0.0)
        data.qvel[0:3] = 0.0

    def _convert(self) -> None:
        """One FootTile conversion: p = p_idle + gain·F (lagged) + noise, where it converts."""
        foot = self._foot
        fresh = foot.idle_pressure + foot.pressure_gain * foot.force
        if self.options.pressure_noise > 0:
            fresh = fresh + self._rng.normal(0.0, self.options.pressure_noise, 4)
        fresh[self.numb] = foot.idle_pressure
        if self.contact_loss is not None:
            reading = np.ones(4, dtype=bool)
            self.contact_loss.apply(reading, reading)
            fresh[~reading] = foot.idle_pressure
        converting = ~self.stuck
        self.pressure[converting] = fresh[converting]
        self.new_data[converting] = True

    # -- what the devices read ---------------------------------------------------------------

    @property
    def state(self) -> object:
        return self.physics.observation

    @property
    def body_x(self) -> float:
        return float(self.physics.data.qpos[0])

    @property
    def rail_displacement(self) -> float:
        return self.body_x - self.belt_travel

    def rotor_counts(self, leg: int) -> tuple[int, int]:
        obs = self.physics.observation
        board = self.boards[leg]
        scale = frames.ROTOR_COUNTS / (2.0 * math.pi)
        hip, knee = obs.hip_angle[leg], obs.knee_angle[leg]
        gap = getattr(self.physics, "backlash_gap", None)
        if gap is not None:  # the rotor sits inside the gearbox's play
            hip, knee = hip + gap[leg], knee + gap[4 + leg]
        hip = hip * self._gears[0] * scale + board.rotor_offset[0]
        knee = knee * self._gears[1] * scale + board.rotor_offset[1]
        return int(round(hip)), int(round(knee))

    def applied_currents(self, leg: int) -> tuple[float, float]:
        board = self.boards[leg]
        motors = self.robot.options.motors
        hip = float(np.clip(board.hip_a, -motors.hip_max_current, motors.hip_max_current))
        knee = float(np.clip(board.knee_a, 0.0, motors.knee_max_current))
        return (hip if board.hip_on else 0.0), (knee if board.knee_on else 0.0)

    def input_current(self, leg: int) -> float:
        """A board's input current: copper losses plus mechanical power over the bus voltage."""
        obs = self.physics.observation
        hip, knee = self.applied_currents(leg)
        power = BOARD_RESISTANCE_OHM * (hip * hip + knee * knee)
        power += abs(hip * self._torque_constant * self._gears[0] * obs.hip_velocity[leg])
        power += abs(knee * self._torque_constant * self._gears[1] * obs.knee_velocity[leg])
        return power / BUS_VOLTAGE

    def hall_active(self) -> list[bool]:
        hips = np.degrees(self.physics.observation.hip_angle)
        edge, width = self.geometry.hall_hip_angle_deg, self.geometry.hall_width_deg
        return list((hips <= edge) & (hips >= edge - width))

    def motors_off_since(self) -> float | None:
        """When the last board's outputs went off, None while any is on."""
        if any(board.on for board in self.boards):
            return None
        times = [board.off_at_s for board in self.boards if board.off_at_s is not None]
        return max(times) if times else None
