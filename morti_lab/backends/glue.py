"""What the compiled kernels of the simulated backends share (:mod:`mujoco_kernels`,
:mod:`pybullet_kernels`): the layout of their float constants ``glue``, the FootTile's lag and
sample, and the hand-over around a compiled run (the observation's scalars and the backend's
tick count are arrays while it goes on)."""

from __future__ import annotations

from typing import Any

import numpy as np
from numba import njit

from morti_lab import kernel_cache

kernel_cache.install()  # before the first @njit: the cache keyed on every kernel module

# Entries of the float constants ``glue`` (entry 0 is the backend's own).
MAX_SPEED_SQ, LAG_STEP, PRESSURE_GAIN, IDLE_PRESSURE, THRESHOLD = range(1, 6)
# Entries of the observation's scalars ``scalars``.
TIME, BODY_X, BODY_Z, BODY_PITCH, BODY_PITCH_RATE, BODY_Y, BODY_ROLL = range(7)
SCALARS = 7


@njit(cache=True)
def foot_tile(glue, tick, contact_every, normal_force, force, pressure, contact):
    """The FootTile of :mod:`morti_lab.backends.foottile` for one tick: the lag towards the
    simulator's ``normal_force`` (N) and, every ``contact_every`` ticks, the pressures (kPa)
    and contacts."""
    lag = glue[LAG_STEP]
    for leg in range(4):
        force[leg] += (normal_force[leg] - force[leg]) * lag
    if tick % contact_every == 0:
        gain, idle, threshold = glue[PRESSURE_GAIN], glue[IDLE_PRESSURE], glue[THRESHOLD]
        for leg in range(4):
            pressure[leg] = force[leg] * gain + idle
            contact[leg] = pressure[leg] > threshold


def lateral_and_roll(backend: Any) -> tuple[int, int]:
    """The indices of the body's lateral position and roll among the backend's generalised
    positions (``qpos``, or PyBullet's joint positions): a free mount's, (-1, -1) on a rail."""
    return getattr(backend, "_lateral_and_roll", (-1, -1))


def glue_constants(first: float, backend: Any) -> np.ndarray:
    """The float constants ``glue`` of ``backend``: ``first`` (the backend's own), the speed
    limit squared and the FootTile's lag step, pressure gain, idle pressure and threshold."""
    tile = backend._foot_tile
    return np.array([first, backend._max_speed_sq, tile._lag_step, tile.pressure_gain,
                     tile.idle_pressure, tile.threshold])


class KernelGlue:
    """The arrays of one backend that its kernels work on. ``counts[tick_index]`` holds the
    backend's tick count during a compiled run; :meth:`start` and :meth:`finish` hand it and
    the observation's scalars over before and after the run."""

    python_physics = False
    """Whether the physics runs in Python between two kernels (the backend's ``advance``)."""

    def __init__(self, backend: Any, counts: np.ndarray, tick_index: int) -> None:
        self.backend = backend
        self.counts = counts
        self.scalars = np.zeros(SCALARS)
        self._tick_index = tick_index

    def usable(self) -> bool:
        """Whether the backend's step is the plain one the kernels follow (no pressure noise
        or contact faults: those draw random numbers in Python)."""
        return not self.backend._foot_tile.random

    def start(self) -> None:
        obs = self.backend.observation
        self.counts[self._tick_index] = self.backend._tick
        self.scalars[:] = (obs.time, obs.body_x, obs.body_z, obs.body_pitch,
                           obs.body_pitch_rate, obs.body_y, obs.body_roll)

    def finish(self, diverged: bool) -> None:
        obs = self.backend.observation
        self.backend._tick = int(self.counts[self._tick_index])
        (obs.time, obs.body_x, obs.body_z, obs.body_pitch, obs.body_pitch_rate, obs.body_y,
         obs.body_roll) = self.scalars.tolist()
        obs.diverged = obs.diverged or diverged
