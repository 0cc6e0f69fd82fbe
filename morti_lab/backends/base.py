"""The Backend protocol: where rollouts run (a simulator or the robot).

``reset(seed) -> Observation``; ``step(command) -> Observation`` advances one control period
(2 ms at 500 Hz); ``close()``. Backends fill preallocated arrays in place: an observation is valid
until the next ``step``; copy what you keep. Per-leg arrays follow :data:`morti_lab.LEGS`.

For a real machine the protocol also carries a clock (``step`` returns at the next control
deadline; ``overruns`` counts the missed ones), a :class:`Health` beside ``diverged``,
``arm()``/``disarm()`` and use as a context manager (entering arms, leaving by any path disarms),
homing in ``reset`` and the ``exclusive_realtime`` flag that executors honour.
:class:`SimulatedBackend` gives a simulator all of it: no clock to wait for, always healthy.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import numpy as np


def _legs(dtype: type = np.float64) -> np.ndarray:
    return np.zeros(4, dtype=dtype)


@dataclass
class Observation:
    """What the controller may read after a control step. Angles in rad, velocities in rad/s,
    torques in N m (at the joint, after gears), positions in m.

    Joint conventions: a positive hip angle swings the leg forward (+x); a positive knee angle is
    flexion; the ankle angle is the foot's flexion relative to the shank, positive when the
    biarticular spring is loaded.
    """

    time: float = 0.0
    hip_angle: np.ndarray = field(default_factory=_legs)
    hip_velocity: np.ndarray = field(default_factory=_legs)
    knee_angle: np.ndarray = field(default_factory=_legs)
    knee_velocity: np.ndarray = field(default_factory=_legs)
    ankle_angle: np.ndarray = field(default_factory=_legs)
    ankle_velocity: np.ndarray = field(default_factory=_legs)
    contact: np.ndarray = field(default_factory=lambda: _legs(bool))
    """Binary foot contact, sampled at the contact rate (250 Hz) and held between samples."""
    foot_pressure: np.ndarray = field(default_factory=_legs)
    """FootTile pressure in kPa at the last contact sample (idle about 98.7 kPa)."""
    hip_torque: np.ndarray = field(default_factory=_legs)
    knee_torque: np.ndarray = field(default_factory=_legs)
    """Joint torques the motors actually applied over the last control period (N m)."""
    body_x: float = 0.0
    body_z: float = 0.0
    body_pitch: float = 0.0
    """Body pitch in rad, positive nose up."""
    body_pitch_rate: float = 0.0
    body_y: float = 0.0
    """Lateral position in m, +y left (a free mount; 0 on the rail)."""
    body_roll: float = 0.0
    """Body roll in rad, positive right side down (a free mount; 0 on the rail)."""
    diverged: bool = False
    """True when the physics produced NaN or blew up; the rollout ends as failed."""


@dataclass
class Command:
    """Desired motor currents (A) per leg and the per-leg hip motor enable flag."""

    hip_current: np.ndarray = field(default_factory=_legs)
    knee_current: np.ndarray = field(default_factory=_legs)
    hip_enabled: np.ndarray = field(default_factory=lambda: np.ones(4, dtype=bool))


HEALTH_STATES = ("ok", "fault", "estopped")


@dataclass(frozen=True)
class Health:
    """A backend's health: ``ok``, ``fault`` (with the reason) or ``estopped`` (an operator's
    stop). A backend that is not ok has its motors off and marks its observation diverged, so
    the rollout ends there."""

    state: str = "ok"
    reason: str = ""

    def __post_init__(self) -> None:
        if self.state not in HEALTH_STATES:
            raise ValueError(f"health state {self.state!r}: one of {', '.join(HEALTH_STATES)}")

    @property
    def ok(self) -> bool:
        return self.state == "ok"

    def __str__(self) -> str:
        return self.state if not self.reason else f"{self.state}: {self.reason}"


HEALTHY = Health()


@runtime_checkable
class Backend(Protocol):
    """A place a rollout runs: MuJoCo, PyBullet, or the robot."""

    control_dt: float
    """Seconds per ``step`` (0.002 at 500 Hz)."""
    exclusive_realtime: bool
    """True for a backend that runs one rollout at a time against the wall clock (the robot):
    executors refuse to run two at once and the rollout time-out never interrupts ``step``."""
    health: Health
    overruns: int
    """Control deadlines missed since the last reset (0 in simulation: no deadline)."""

    def reset(self, seed: int = 0) -> Observation:
        """The start of a rollout (homing on hardware, where ``seed`` means nothing)."""
        ...

    def step(self, command: Command) -> Observation: ...

    def arm(self) -> None:
        """Allow motor output (hardware: after homing, with soft start)."""
        ...

    def disarm(self) -> None:
        """Motors off; never raises, safe to call again."""
        ...

    def close(self) -> None: ...

    def __enter__(self) -> Backend: ...

    def __exit__(self, *exc: object) -> None: ...


SIMULATOR_FEATURES = ("body_force", "terrain", "contact_faults")
"""What the perturbations may ask of a simulator backend (:mod:`morti_lab.perturbations`):
MuJoCo's and PyBullet's give all three."""


class SimulatedBackend:
    """The real-machine part of the protocol for a simulator: no deadline to wait for, no
    health to lose, arming is a flag."""

    exclusive_realtime = False
    health = HEALTHY
    overruns = 0
    armed = False
    kernels: str | None = None
    """The module of this backend's compiled kernels (its class ``Glue``), or None."""
    _glue: Any = None

    def kernel_glue(self) -> Any:
        """This backend's step for compiled code (the ``Glue`` of :attr:`kernels`, built once),
        or None: no kernels, or no numba."""
        if self._glue is None:
            try:
                module = importlib.import_module(self.kernels) if self.kernels else None
            except ImportError:
                module = None
            self._glue = False if module is None else module.Glue(self)
        return self._glue or None

    def arm(self) -> None:
        self.armed = True

    def disarm(self) -> None:
        self.armed = False

    def __enter__(self) -> SimulatedBackend:
        self.arm()
        return self

    def __exit__(self, *exc: object) -> None:
        self.disarm()
