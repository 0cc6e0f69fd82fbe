"""The Backend protocol: where rollouts run (a simulator or the robot).

``reset(seed) -> Observation``; ``step(command) -> Observation`` advances one control period
(2 ms at 500 Hz); ``close()``. Backends fill preallocated arrays in place: an observation is valid
until the next ``step``; copy what you keep. Per-leg arrays follow :data:`morti_lab.LEGS`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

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
    diverged: bool = False
    """True when the physics produced NaN or blew up; the rollout ends as failed."""


@dataclass
class Command:
    """Desired motor currents (A) per leg and the per-leg hip motor enable flag."""

    hip_current: np.ndarray = field(default_factory=_legs)
    knee_current: np.ndarray = field(default_factory=_legs)
    hip_enabled: np.ndarray = field(default_factory=lambda: np.ones(4, dtype=bool))


@runtime_checkable
class Backend(Protocol):
    """A place a rollout runs: MuJoCo, PyBullet, or the robot."""

    control_dt: float
    """Seconds per ``step`` (0.002 at 500 Hz)."""

    def reset(self, seed: int = 0) -> Observation: ...

    def step(self, command: Command) -> Observation: ...

    def close(self) -> None: ...
