"""The rig's non-idealities on the command and observation paths (``robot.rig``, docs/robot.md
"Non-idealities"), the same for every backend: :class:`RigBackend` wraps one and passes each
command through the actuation latency, the current loop and the gearbox's backlash, and each
observation through the contact loss and the sensor latency. The physical non-idealities
(friction, the carriage, the soft feet) are in the simulators' models instead.

Per control tick, in this order: the command of ``actuation_latency_ticks`` ago reaches the
drivers; their current follows it through a first-order lag of ``current_bandwidth_hz``; the
gearbox passes the motor's torque only while its play is closed on the torque's side. The
controller sees the joint angles, velocities, pressures and contacts of
``sensor_latency_ticks`` ago; each contact sample may read no contact (``contact_loss_*``).
The body's state and the applied torques are passed on undelayed (the trace's truth).

This Python class is the reference implementation and the path of every backend. Around MuJoCo,
:mod:`morti_lab.backends.rig_kernels` gives the same operations as compiled code
(:meth:`RigBackend.kernel_glue`), which the compiled control loop runs with the backend's
kernels; around PyBullet (whose physics only Python steps) the python loop runs the rig.
"""

from __future__ import annotations

import logging
import math
from typing import Any

import numpy as np

from morti_lab.backends.base import Command, Observation
from morti_lab.backends.foottile import RIG_STREAM, ContactFaults
from morti_lab.config import ConfigError
from morti_lab.robots.rig import RigConfig

log = logging.getLogger(__name__)

SENSED = ("hip_angle", "knee_angle", "ankle_angle", "hip_velocity", "knee_velocity",
          "ankle_velocity", "foot_pressure", "contact")
"""The observation's arrays that pass the sensor latency (and, the last, the contact loss)."""
SCALARS = ("time", "body_x", "body_z", "body_pitch", "body_pitch_rate", "body_y", "body_roll",
           "diverged")
"""The observation's scalars passed on as the backend gives them."""
_logged = False


def drive_constants(robot: Any) -> tuple[np.ndarray, np.ndarray]:
    """(torque per current, N m/A; reflected rotor inertia, kg m^2) of the hips then the knees:
    Morti's k_t·gear and armatures, or a file robot's torque command (1) and armature."""
    if hasattr(robot, "legs_map"):
        return np.ones(8), np.full(8, robot.options.motors.armature)
    motors = robot.options.motors
    gains = np.repeat([robot.hip_torque_gain, robot.knee_torque_gain], 4)
    return gains, np.repeat([motors.hip_armature, motors.knee_armature], 4)


class Backlash:
    """The free play of the hip and knee gearboxes, ``width`` rad at the joint: the rotor (its
    reflected inertia ``armature``) crosses the play under the motor's torque, the joint moves
    through it freely, and the torque reaches the joint only while the play is closed on the
    torque's side. The play opens when the torque reverses or is zero."""

    def __init__(self, width: float, gains: np.ndarray, armature: np.ndarray, dt: float) -> None:
        if width > 0 and not np.all(armature > 0):
            raise ConfigError("robot.rig.backlash_deg", math.degrees(width),
                              "needs the motors' armature > 0 (the rotor that crosses the play)")
        self.half, self.gains, self.dt = width / 2, gains, dt
        self._inverse_inertia = np.divide(1.0, armature, out=np.zeros(8), where=armature > 0)
        self.gap = np.zeros(8)
        """rad: rotor minus joint angle at the joint, within ±half the play."""
        self.rotor_speed = np.zeros(8)
        """rad/s at the joint."""

    def reset(self) -> None:
        """The play centred, the rotors at rest."""
        self.gap[:] = 0.0
        self.rotor_speed[:] = 0.0

    def transmit(self, current: np.ndarray, joint_speed: np.ndarray) -> np.ndarray:
        """The currents (A, hips then knees) whose torque reaches the joints this tick: the
        motor's where the play is closed on its side, 0 where the rotor is crossing it."""
        torque = current * self.gains
        engaged = ((self.gap >= self.half) & (torque > 0)) | ((self.gap <= -self.half)
                                                             & (torque < 0))
        free = ~engaged
        self.rotor_speed[engaged] = joint_speed[engaged]
        self.rotor_speed[free] += torque[free] * self._inverse_inertia[free] * self.dt
        self.gap[free] += (self.rotor_speed[free] - joint_speed[free]) * self.dt
        np.clip(self.gap, -self.half, self.half, out=self.gap)
        return np.where(engaged, current, 0.0)


class RigBackend:
    """A backend with the rig's command- and observation-path non-idealities (module
    docstring); everything else is the wrapped backend's. Its compiled step
    (:meth:`kernel_glue`) is MuJoCo's only: around PyBullet, or a backend without kernels, the
    python control loop runs it."""

    _glue: Any = None

    def __init__(self, backend: Any, robot: Any, contact_loss: bool = True) -> None:
        """``contact_loss`` False: the contact loss is left to the caller, which emulates it in
        its own contact sensors (the hardware emulator's FootTiles)."""
        rig: RigConfig = robot.options.rig
        self.backend = backend
        self.rig = rig
        dt = backend.control_dt
        self._sample_every = max(1, int(round(backend.contact_dt / dt)))
        gains, armature = drive_constants(robot)
        self._backlash = Backlash(math.radians(rig.backlash_deg), gains, armature, dt)
        bandwidth = rig.current_bandwidth_hz
        self._current_step = 1.0 - math.exp(-2.0 * math.pi * bandwidth * dt) if bandwidth else 1.0
        """The current loop's first-order lag per tick (1: ideal)."""
        self.loss: ContactFaults | None = None
        """The contact loss (``contact_loss_*``), None when off; its ``log`` and ``started``
        tell what it did."""
        if rig.contact_loss_rate_hz > 0 and contact_loss:
            sample = backend.contact_dt
            self.loss = ContactFaults(
                min(1.0, rig.contact_loss_rate_hz * sample), "missed", 0.0, math.inf, sample,
                hold=max(1, int(round(rig.contact_loss_s / sample))), stream=RIG_STREAM)
        inner = backend.observation
        self.observation = Observation(hip_torque=inner.hip_torque, knee_torque=inner.knee_torque)
        self._sensed = np.zeros((rig.sensor_latency_ticks + 1, len(SENSED), 4))
        self._commands = np.zeros((rig.actuation_latency_ticks + 1, 3, 4))
        """Commands on their way, oldest first: hip current, knee current, hip enabled."""
        self._current = np.zeros(8)
        self._contact = np.zeros(4, dtype=bool)
        self._out = Command()
        self._tick = 0

    def __getattr__(self, name: str) -> Any:
        return getattr(self.backend, name)

    def kernel_glue(self) -> Any:
        """The rig's step for compiled code (:class:`morti_lab.backends.rig_kernels.Glue`
        around the wrapped backend's glue, built once), or None: a wrapped backend without
        kernels, one whose physics runs in Python (PyBullet), a step replaced on its instance,
        or no numba. :func:`morti_lab.rollout.compiled.compiled_runner` then falls back to the
        python loop."""
        if "step" in vars(self.backend):  # a step wrapped by its caller
            return None
        if self._glue is None:
            glue = _plant_glue(self.backend)
            if glue is None:
                self._glue = False
            else:
                from morti_lab.backends import rig_kernels

                self._glue = rig_kernels.Glue(self, glue, SENSED, SCALARS)
        return self._glue or None

    @property
    def backlash_gap(self) -> np.ndarray:
        """rad at the joint, hips then knees: each rotor's angle minus its joint's inside the
        gearbox's play (0 without backlash)."""
        return self._backlash.gap

    def __enter__(self) -> RigBackend:
        self.backend.__enter__()
        return self

    def __exit__(self, *exc: object) -> None:
        self.backend.__exit__(*exc)

    def reset(self, seed: int = 0) -> Observation:
        """The backend's reset; the delay lines filled with its first reading and with zero
        commands, the current loop and the play at rest, the contact loss reseeded."""
        inner = self.backend.reset(seed)
        self._tick = 0
        self._backlash.reset()
        self._current[:] = 0.0
        self._commands[:] = 0.0
        self._commands[:, 2] = 1.0
        if self.loss is not None:
            self.loss.reset(seed)
        self._sense(inner)
        self._sensed[:] = self._sensed[-1]
        self._publish(inner)
        return self.observation

    def step(self, command: Command) -> Observation:
        lines = self._commands
        lines[:-1] = lines[1:]
        lines[-1, 0], lines[-1, 1], lines[-1, 2] = (command.hip_current, command.knee_current,
                                                   command.hip_enabled)
        hip, knee, enabled = lines[0]
        target = np.concatenate([hip * enabled, knee])
        self._current += (target - self._current) * self._current_step
        current = self._current
        if self._backlash.half > 0:
            inner = self.backend.observation
            speed = np.concatenate([inner.hip_velocity, inner.knee_velocity])
            current = self._backlash.transmit(current, speed)
        out = self._out
        out.hip_current[:], out.knee_current[:] = current[:4], current[4:]
        inner = self.backend.step(out)
        self._tick += 1
        if not inner.diverged:
            self._sensed[:-1] = self._sensed[1:]
            self._sense(inner)
        self._publish(inner)
        return self.observation

    def _sense(self, inner: Observation) -> None:
        """This tick's reading into the newest slot of the sensor delay line, contact loss on a
        contact sample."""
        slot = self._sensed[-1]
        for row, name in enumerate(SENSED):
            slot[row] = getattr(inner, name)
        if self.loss is not None:
            if self._tick % self._sample_every == 0:  # the backend's samples, held between
                self._contact[:] = inner.contact
                self.loss.apply(self._contact, self._contact)
            slot[-1] = self._contact

    def _publish(self, inner: Observation) -> None:
        """The controller's observation: the oldest reading, the backend's scalars."""
        obs = self.observation
        for name in SCALARS:
            setattr(obs, name, getattr(inner, name))
        oldest = self._sensed[0]
        for row, name in enumerate(SENSED):
            getattr(obs, name)[:] = oldest[row]


def with_rig(backend: Any, robot: Any, engine: str, contact_loss: bool = True) -> Any:
    """``backend`` inside a :class:`RigBackend` where ``robot.rig`` has a command- or
    observation-path non-ideality on, else ``backend`` itself. The compiled engine runs them
    in compiled code around MuJoCo, and in the python loop around PyBullet (said once per
    process). A backend whose ``models_rig`` is true has them itself (a real robot's are its
    own; its emulator runs them behind the buses) and is returned as it is. ``contact_loss``:
    as :class:`RigBackend`'s."""
    rig = getattr(getattr(robot, "options", None), "rig", None)
    if rig is None or not rig.in_loop or getattr(backend, "models_rig", False):
        return backend
    global _logged
    if engine == "compiled" and not _logged and _plant_glue(backend) is None:
        _logged = True
        log.info("robot.rig: backlash, contact loss, latency or the current loop is on; "
                 "the python control loop runs them (the compiled loop has their kernels "
                 "on MuJoCo only)")
    return RigBackend(backend, robot, contact_loss)


def _plant_glue(backend: Any) -> Any:
    """``backend``'s glue whose kernels the compiled loop steps (MuJoCo's), or None."""
    kernels = getattr(backend, "kernel_glue", None)
    glue = kernels() if kernels is not None else None
    return None if glue is None or glue.python_physics else glue
