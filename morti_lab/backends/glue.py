"""What the compiled kernels of a simulated backend share (:mod:`mujoco_kernels`,
:mod:`pybullet_kernels`): the observation's scalars and the backend's tick count are arrays
while a compiled run goes on, handed over from and back to the backend around it."""

from __future__ import annotations

from typing import Any

import numpy as np

# Entries of the observation's scalars ``scalars``.
TIME, BODY_X, BODY_Z, BODY_PITCH, BODY_PITCH_RATE = range(5)
SCALARS = 5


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
                           obs.body_pitch_rate)

    def finish(self, diverged: bool) -> None:
        obs = self.backend.observation
        self.backend._tick = int(self.counts[self._tick_index])
        (obs.time, obs.body_x, obs.body_z, obs.body_pitch,
         obs.body_pitch_rate) = self.scalars.tolist()
        obs.diverged = obs.diverged or diverged
