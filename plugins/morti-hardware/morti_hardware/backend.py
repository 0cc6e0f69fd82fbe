"""``backend=hardware``: the real Morti (or its bus-level emulator) behind morti-lab's Backend
protocol, on a fixed-rate loop with the safety layer between the command and the motors. It talks
to buses only: the stand (:mod:`morti_hardware.stand`: the robot's, or the emulator) gives the
buses and the clock, and lowers the robot.

``step(command)``: limit the currents (soft start), send each leg's board its set-points, wait
for the control deadline, read every sensor, run the watchdog and the fall stop; a fault, an
e-stop or a missed deadline switches every motor off and marks the observation diverged, so the
rollout ends. ``reset`` homes the hips on their hall switches (the seed only seeds the stand).
Body x is the belt's travel plus the rail's displacement, as x_body in simulation.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from morti_hardware import wiring
from morti_hardware.clock import Deadlines
from morti_hardware.devices import (
    CurrentSensors,
    Encoder,
    FootTiles,
    HallSwitches,
    MotorBoards,
    RailEncoder,
    Roller,
    Treadmill,
    Unwrapper,
)
from morti_hardware.frames import ROTOR_COUNTS, STATUS_TIMED_OUT
from morti_hardware.options import HardwareOptions
from morti_hardware.safety import (
    CurrentLimits,
    LostFrames,
    SafetyLog,
    StopSignals,
    fall_reason,
    soft_start_scale,
)
from morti_hardware.stand import Stand, make_stand
from morti_lab.backends.base import HEALTHY, Command, Health, Observation
from morti_lab.executors.timeout import UNINTERRUPTED

VELOCITY_TIME_CONSTANT_S = 0.004
"""Low-pass of the velocities differentiated from encoder counts (s)."""
TREADMILL_EVERY = 10
"""Control ticks between two treadmill speed commands (50 Hz at 500 Hz)."""
_DEVICES = ("board FL", "board FR", "board HL", "board HR", "knee FL", "knee FR", "knee HL",
            "knee HR", "ankle FL", "ankle FR", "ankle HL", "ankle HR", "roller", "pitch",
            "lever", "rail", "FootTile FL", "FootTile FR", "FootTile HL", "FootTile HR")


class HardwareBackend:
    """A :class:`~morti_lab.backends.base.Backend` over the robot's buses."""

    exclusive_realtime = True
    models_rig = True
    """``robot.rig``'s command- and observation-path non-idealities are not added on the host:
    the robot has its own; the emulator runs the robot's behind the buses."""

    def __init__(self, options: HardwareOptions, robot: Any, stand: Stand) -> None:
        self.options, self.robot, self.stand = options, robot, stand
        self.control_dt = options.control_dt
        self.contact_dt = self.control_dt * options.contact_every
        self.geometry = wiring.GEOMETRY
        motor_bus, sensor_bus, i2c = stand.buses
        self.clock = clock = stand.clock
        self.boards = MotorBoards(motor_bus)
        self.knees = [Encoder(sensor_bus, d) for d in wiring.KNEE_ENCODERS]
        self.ankles = [Encoder(sensor_bus, d) for d in wiring.ANKLE_ENCODERS]
        self.pitch_encoder = Encoder(sensor_bus, wiring.PITCH_ENCODER)
        self.lever_encoder = Encoder(sensor_bus, wiring.LEVER_ENCODER)
        self.rail = RailEncoder(sensor_bus)
        self.roller = Roller(sensor_bus, self.geometry.roller_radius_m)
        self.halls = HallSwitches(i2c)
        self.feet = FootTiles(i2c)
        self.currents = CurrentSensors(sensor_bus)
        self.treadmill = Treadmill(sensor_bus)
        motors = robot.options.motors
        self.limits = CurrentLimits(
            min(options.max_hip_current or math.inf, motors.hip_max_current),
            min(options.max_knee_current or math.inf, motors.knee_max_current))
        self._hip_gear, self._knee_gear = motors.hip_gear, motors.knee_gear
        self._hip_torque = motors.torque_constant * motors.hip_gear
        self._knee_torque = motors.torque_constant * motors.knee_gear
        self.deadlines = Deadlines(clock, self.control_dt, options.overrun_tolerance_s)
        self.safety = SafetyLog()
        self.lost = LostFrames(len(_DEVICES), options.lost_frames)
        self.observation = Observation()
        self.health: Health = HEALTHY
        self.armed = False
        self.input_current = np.zeros(4)
        self._signals = StopSignals(self.request_estop)
        self._estop: str | None = None
        self._hip_zero = np.zeros(4)
        self._hip_unwrap = [Unwrapper(65536) for _ in range(4)]
        self._hip_out, self._knee_out = np.zeros(4), np.zeros(4)
        self._stale = np.zeros(4, dtype=int)
        self._last_contact_s = np.zeros(4)
        self._alpha = self.control_dt / (VELOCITY_TIME_CONSTANT_S + self.control_dt)
        self._tick = 0
        self._armed_tick = 0
        self._belt_integral = 0.0
        self._belt = self._rail_m = 0.0
        self.start = options.start
        """Where the robot is at the next reset: ground (on the belt) or air (held up by the
        stand; the validation sets air). Until it is on the belt, the treadmill stands and the
        contact monitor waits."""

    # -- the protocol --------------------------------------------------------------------------

    @property
    def overruns(self) -> int:
        return self.deadlines.overruns

    def reset(self, seed: int = 0) -> Observation:
        """Motors off, counters zeroed, hips homed on their hall switches; the rollout's clock
        starts at 0 afterwards. ``seed`` seeds the stand alone (the emulator's draws)."""
        self.disarm()
        self.stand.reset(seed, air=self.start == "air")
        self.health, self._estop = HEALTHY, None
        self.safety.clear()
        self.lost.reset()
        self.limits.clamped = 0
        self._belt_integral = 0.0
        self._belt = self._rail_m = 0.0
        self._stale[:] = 0
        obs = self.observation
        obs.diverged = False
        self._tick = 0
        try:
            self.halls.configure()
            self.boards.off()
            if not (self.rail.zero() and self.roller.zero()):
                self._fault(-1.0, "rail or roller encoder gives no valid word")
            self._home()
        except OSError as error:
            self._fault(-1.0, f"bus error during reset: {error}")
        self._tick = 0
        self.deadlines.restart()
        self.stand.begin_rollout()
        if self.health.ok:
            self._read(first=True)
        obs.time = 0.0
        obs.diverged = not self.health.ok
        self._last_contact_s[:] = 0.0
        return obs

    def arm(self) -> None:
        """Motor output allowed from now, the current limits ramping up over soft_start_s;
        SIGINT and SIGTERM become e-stops while armed."""
        if self.armed or not self.health.ok:
            return
        self.armed = True
        self._armed_tick = self._tick
        self.stand.armed(self.request_estop)
        self.deadlines.restart()  # the fixed-rate loop starts with the motors
        self._signals.install()
        detail = "dry run: no motor output" if self.options.dry_run else "motors enabled"
        self.safety.add(self.observation.time, "armed", detail)
        if self.options.soft_start_s > 0:
            self.safety.add(self.observation.time, "soft_start",
                            f"current limits ramp over {self.options.soft_start_s:g} s")

    def disarm(self) -> None:
        """Every motor off (best effort on a failing bus: the boards then switch themselves
        off after their time-out); never raises."""
        was_armed, self.armed = self.armed, False
        try:
            self.boards.off()
            self.treadmill.set_speed(0.0)
        except OSError as error:
            self.safety.add(self.observation.time, "fault",
                            f"motors-off frames failed ({error}); the boards time out")
        self._signals.restore()
        if was_armed:
            self.stand.disarmed()
        if was_armed:
            self.safety.add(self.observation.time, "disarmed", str(self.health))

    def __enter__(self) -> HardwareBackend:
        self.arm()
        return self

    def __exit__(self, *exc: object) -> None:
        self.disarm()

    def close(self) -> None:
        self.disarm()
        self.stand.close()

    def step(self, command: Command) -> Observation:
        obs = self.observation
        if not self.health.ok:
            obs.diverged = True
            return obs
        with UNINTERRUPTED:  # the rollout's time-out lands after the step, never inside it
            self._step(command)
        if self._estop in ("SIGINT", "SIGTERM") and self.health.state == "estopped":
            raise KeyboardInterrupt if self._estop == "SIGINT" else SystemExit(143)
        return obs

    # -- beyond the protocol -----------------------------------------------------------------

    def request_estop(self, source: str) -> None:
        """An e-stop from ``source`` (a signal's name, ``key``): motors off at the next tick."""
        self._estop = self._estop or source

    def lower(self) -> None:
        """Lower the robot from the air onto the belt (the stand's job: the emulator's lift, an
        operator prompt on the robot); the loop keeps running meanwhile."""
        self.stand.lower()

    @property
    def on_ground(self) -> bool:
        return self.stand.on_ground

    @property
    def safety_events(self) -> list[dict[str, Any]]:
        return self.safety.as_dicts()

    def statistics(self) -> dict[str, Any]:
        """The loop's tick statistics, lost frames, clamped set-points and what the stand adds
        (the emulator: the injected faults with the time until every motor was off)."""
        stats: dict[str, Any] = dict(self.deadlines.statistics())
        stats["lost_frames"] = int(self.lost.total)
        stats["clamped_setpoints"] = int(self.limits.clamped)
        stats.update(self.stand.report())
        return stats

    # -- one tick ------------------------------------------------------------------------------

    def _step(self, command: Command) -> None:
        obs = self.observation
        if self._estop is not None:
            self._stop("estopped", f"e-stop ({self._estop})")
            obs.diverged = True
            return
        try:
            self._write(command)
            if not self.health.ok:
                obs.diverged = True
                return
            late = self.deadlines.wait()
            self._tick += 1
            obs.time = self._tick * self.control_dt
            if late > self.options.late_periods * self.control_dt:
                self._fault(obs.time, f"deadline missed by {late * 1000:.2f} ms")
            else:
                self._read()
        except OSError as error:
            self._fault(obs.time, f"bus error: {error}")
        if not self.health.ok:
            obs.diverged = True

    def _write(self, command: Command) -> None:
        armed = self.armed and not self.options.dry_run
        scale = soft_start_scale((self._tick - self._armed_tick) * self.control_dt,
                                 self.options.soft_start_s)
        hip, knee = self._hip_out, self._knee_out
        self.limits.apply(command.hip_current, command.knee_current, scale, hip, knee)
        enabled = command.hip_enabled
        for leg in range(4):
            hip_on = armed and bool(enabled[leg])
            reply = self.boards.exchange(leg, hip[leg] if hip_on else 0.0,
                                         knee[leg] if armed else 0.0, hip_on, armed)
            self._board_reply(leg, reply)
            if not self.health.ok:  # disarmed: the other boards got their off frames
                return
        if self._tick % TREADMILL_EVERY == 0:
            self._treadmill()

    def _board_reply(self, leg: int, reply: Any) -> None:
        obs = self.observation
        if self.lost.note(leg, reply is None):
            self._fault(obs.time, f"{_DEVICES[leg]}: {self.lost.count[leg]} frames lost in a row")
            return
        if reply is None:
            return
        if reply.status & STATUS_TIMED_OUT and self.armed:
            self._fault(obs.time, f"{_DEVICES[leg]} timed out (no frame within its time-out)")
        hip_angle = (self._hip_unwrap[leg].update(reply.hip_counts) - self._hip_zero[leg]) * (
            2.0 * math.pi / (ROTOR_COUNTS * self._hip_gear))
        self._velocity(obs.hip_angle, obs.hip_velocity, leg, hip_angle)
        obs.hip_torque[leg] = reply.hip_a * self._hip_torque
        obs.knee_torque[leg] = reply.knee_a * self._knee_torque

    def _treadmill(self) -> None:
        speed = 0.0
        if self.on_ground and self.armed:
            rail = self.observation.body_x - self._belt
            self._belt_integral += rail * TREADMILL_EVERY * self.control_dt
            speed = (self.options.treadmill_gain * rail
                     + self.options.treadmill_integral * self._belt_integral)
            speed = min(max(speed, 0.0), self.options.max_belt_speed)
        self.treadmill.set_speed(speed)

    def _read(self, first: bool = False) -> None:
        obs, g, lost = self.observation, self.geometry, self.lost
        joints = (  # encoders, first device index, zero count, sign, angles, velocities
            (self.knees, 4, g.knee_zero_counts, g.knee_sign, obs.knee_angle, obs.knee_velocity),
            (self.ankles, 8, g.ankle_zero_counts, g.ankle_sign, obs.ankle_angle,
             obs.ankle_velocity),
        )
        for leg in range(4):
            for encoders, first_device, zero, sign, angles, velocities in joints:
                counts = encoders[leg].read()
                device = first_device + leg
                if lost.note(device, counts is None):
                    return self._fault(obs.time, f"{_DEVICES[device]}: encoder frames lost")
                if counts is not None:
                    angle = g.counts_to_angle(counts, zero, sign)
                    self._velocity(angles, velocities, leg, angle, first)
        belt, rail = self.roller.read(), self.rail.read()
        pitch, lever = self.pitch_encoder.read(), self.lever_encoder.read()
        for index, value in ((12, belt), (15, rail), (13, pitch), (14, lever)):
            if lost.note(index, value is None):
                return self._fault(obs.time, f"{_DEVICES[index]}: frames lost")
        if belt is not None and rail is not None:
            self._belt = belt
            obs.body_x = belt + rail
            self._rail_m = rail
        if lever is not None:
            obs.body_z = g.lever_height(g.counts_to_angle(lever, g.lever_zero_counts))
        if pitch is not None:
            angle = g.counts_to_angle(pitch, g.pitch_zero_counts)
            rate = (angle - obs.body_pitch) / self.control_dt
            obs.body_pitch_rate = 0.0 if first else obs.body_pitch_rate + self._alpha * (
                rate - obs.body_pitch_rate)
            obs.body_pitch = angle
        for board in range(4):
            self.input_current[board] = self.currents.read(board)
        if first or self._tick % self.options.contact_every == 0:
            self._sample_feet()
        self._check(first)

    def _sample_feet(self) -> None:
        obs = self.observation
        threshold = self.robot.options.foot.contact_threshold
        for leg in range(4):
            pressure, fresh = self.feet.read(leg)
            if fresh:
                self._stale[leg] = 0
                obs.foot_pressure[leg] = pressure
                obs.contact[leg] = pressure > threshold
                if obs.contact[leg]:
                    self._last_contact_s[leg] = obs.time
            else:
                self._stale[leg] += 1
                if self._stale[leg] > self.options.stale_samples:
                    return self._fault(obs.time, f"{_DEVICES[16 + leg]}: no new conversion "
                                       f"in {self._stale[leg]} samples (stuck sensor)")

    def _check(self, first: bool) -> None:
        """The fall stop, the boards' input currents and the feet's contact."""
        obs, options = self.observation, self.options
        if not self.health.ok or first:
            return
        reason = fall_reason(obs.body_pitch, self._rail_m,
                             options.max_pitch_deg, options.rail_limit_m)
        if reason is not None:
            self._stop("fault", f"fall stop: {reason}", kind="fall_stop")
            return
        worst = int(np.argmax(self.input_current))
        if self.input_current[worst] > options.max_input_current:
            self._fault(obs.time, f"board {('FL', 'FR', 'HL', 'HR')[worst]} input current "
                        f"{self.input_current[worst]:.1f} A beyond {options.max_input_current:g} A")
            return
        if self.on_ground and self.armed:
            quiet = obs.time - self._last_contact_s
            leg = int(np.argmax(quiet))
            if quiet[leg] > options.no_contact_s:
                self._fault(obs.time, f"{_DEVICES[16 + leg]}: no contact for {quiet[leg]:.2f} s "
                            "on the ground (lost contact)")
        else:
            self._last_contact_s[:] = obs.time

    def _velocity(self, angles: np.ndarray, velocities: np.ndarray, leg: int, angle: float,
                  first: bool = False) -> None:
        if first:
            velocities[leg] = 0.0
        else:
            rate = (angle - angles[leg]) / self.control_dt
            velocities[leg] += self._alpha * (rate - velocities[leg])
        angles[leg] = angle

    # -- homing ---------------------------------------------------------------------------------

    def _home(self) -> None:
        """Each hip seeks the edge of its hall switch moving backward at homing_current (a
        hip that starts on the switch first moves forward off it); the rotor count at that edge
        is the hip's hall angle. Motors off afterwards."""
        obs, g = self.observation, self.geometry
        counts_per_rad = ROTOR_COUNTS * self._hip_gear / (2.0 * math.pi)
        rotor = np.zeros(4)
        for leg in range(4):
            self._hip_unwrap[leg] = Unwrapper(65536)
        dry = self.options.dry_run
        homing_current = min(self.options.homing_current, self.limits.hip_max)  # a limit too
        active = self.halls.read()
        leaving = np.array(active, dtype=bool)  # on the switch: move forward off it first
        homed = np.zeros(4, dtype=bool)
        ticks = int(round(2.0 * self.options.homing_timeout_s / self.control_dt))
        self.deadlines.restart()
        for _ in range(ticks if not dry else 1):
            for leg in range(4):
                on = not homed[leg] and not dry
                current = homing_current * (1.0 if leaving[leg] else -1.0)
                reply = self.boards.exchange(leg, current if on else 0.0, 0.0, on, False)
                if reply is not None:
                    rotor[leg] = self._hip_unwrap[leg].update(reply.hip_counts)
            if dry:
                break
            self.deadlines.wait()
            active = self.halls.read()
            for leg in range(4):
                if leaving[leg] and not active[leg]:
                    leaving[leg] = False
                elif not leaving[leg] and active[leg] and not homed[leg]:
                    homed[leg] = True
                    self._hip_zero[leg] = rotor[leg] - math.radians(
                        g.hall_hip_angle_deg) * counts_per_rad
            if homed.all():
                break
        self.boards.off()
        if dry:
            self._hip_zero[:] = rotor
            obs.hip_angle[:] = 0.0
            self.safety.add(-1.0, "homed", "dry run: hips read 0 where they stand (no motion)")
            return
        if not homed.all():
            legs = ", ".join(("FL", "FR", "HL", "HR")[i] for i in np.flatnonzero(~homed))
            self._fault(-1.0, f"homing: no hall switch of {legs} within "
                        f"{2 * self.options.homing_timeout_s:g} s")
            return
        for leg in range(4):
            rotor[leg] = self._hip_unwrap[leg].update(self._read_rotor(leg))
        obs.hip_angle[:] = (rotor - self._hip_zero) / counts_per_rad
        self.safety.add(-1.0, "homed", "every hip on its hall switch")

    def _read_rotor(self, leg: int) -> int:
        reply = self.boards.exchange(leg, 0.0, 0.0, False, False)
        if reply is None:
            raise OSError(f"{_DEVICES[leg]}: no reply after homing")
        return reply.hip_counts

    # -- faults -------------------------------------------------------------------------------

    def _fault(self, time_s: float, reason: str) -> None:
        self._stop("fault", reason, time_s=time_s)

    def _stop(self, state: str, reason: str, kind: str | None = None,
              time_s: float | None = None) -> None:
        if not self.health.ok:
            return
        self.health = Health(state, reason)
        self.safety.add(self.observation.time if time_s is None else time_s,
                        kind or ("estop" if state == "estopped" else "fault"), reason)
        self.disarm()


def make_hardware(options: HardwareOptions, robot: Any, seed: int = 0) -> HardwareBackend:
    """Backend factory: ``factory(options, robot_model, seed) -> Backend``, on the stand that
    ``backend.bus`` names."""
    return HardwareBackend(options, robot, make_stand(options, robot, seed))
