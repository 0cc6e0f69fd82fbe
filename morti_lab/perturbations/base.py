"""What a perturbation plugin is: ``factory(options) -> Perturbation``, registered as kind
``perturbation`` and chosen in the ``perturbations`` config group (a list; default none).

A perturbation may change the floor (:meth:`Perturbation.terrain`), act at given times through
the backend (:meth:`Perturbation.events`, e.g. a body force), or change the backend's sensors
once (:meth:`Perturbation.attach`). It names the backend feature it needs (``needs``, checked
against the backend plugin's ``features`` when the run is validated) and gives the trace column
``perturbation_<name>``, non-zero while it acts (:meth:`Perturbation.activity`).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from morti_lab.robots.world import FrictionPatch, HeightStep

Action = Callable[[Any], None]
"""Something done to the backend at a given time (``action(backend)``)."""

FOOTPRINT_MARGIN = 0.15
"""m beyond the hips within which a foot may land: ground under the robot spans
x_body ± (half body length + this)."""


class Perturbation:
    """Base class: no terrain, no timed actions, no sensor change; subclasses override."""

    name = "perturbation"
    needs = ""
    """The backend feature it uses: body_force, terrain or contact_faults."""
    seeded_terrain = False
    """True when :meth:`terrain` draws from the seed (the backend is rebuilt per seed)."""

    @property
    def random(self) -> bool:
        """Whether the rollout seed changes what it does."""
        return False

    def terrain(self, seed: int) -> list[HeightStep | FrictionPatch]:
        """Floor features (geometry through the shared world description)."""
        return []

    def events(self, seed: int) -> list[tuple[float, Action]]:
        """(time in s, action on the backend) pairs of one rollout at ``seed``."""
        return []

    def attach(self, backend: Any, sample_dt: float) -> None:
        """Change the backend once when it is built (``sample_dt``: s per contact sample)."""

    def activity(self, trace: Any, seed: int, robot: Any) -> np.ndarray:
        """The trace column ``perturbation_<name>``: non-zero at the rows where it acts."""
        return np.zeros(len(trace))


def footprint_activity(trace: Any, robot: Any, start: float, end: float, value: float
                       ) -> np.ndarray:
    """``value`` at the rows where the ground from ``start`` to ``end`` (m) lies under the
    robot's feet (x_body ± half body length ± :data:`FOOTPRINT_MARGIN`), else 0."""
    half = 0.5 * robot.options.body.length + FOOTPRINT_MARGIN
    x = np.asarray(trace["x"], dtype=float)
    over = (x + half >= start) & (x - half <= end)
    return np.where(over, value, 0.0)


def row_ticks(trace: Any) -> np.ndarray:
    """The control tick each trace row ends (row time / control period)."""
    dt = float(trace.meta["control_dt"])
    return np.rint(np.asarray(trace["t"], dtype=float) / dt).astype(int)
