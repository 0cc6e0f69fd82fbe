"""``push``: a horizontal force on the body for a while, or a train of pushes at seeded random
times; applied through the backend's ``set_body_force`` (MuJoCo ``xfrc_applied``, PyBullet a
force on the rail)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from morti_lab import registry
from morti_lab.config import RangeError, check_range, defaults_from
from morti_lab.perturbations.base import Action, Perturbation, row_ticks

PUSH_STREAM = 3
"""Child stream of the rollout seed for the times of a push train."""


@dataclass(frozen=True)
@defaults_from("perturbations/push.yaml", "push")
class PushOptions:
    force: float  # N, horizontal force on the body (+x forward, negative: backward)
    start_s: float  # s, start of the push (a train: start of its window)
    duration_s: float  # s, how long each push lasts
    count: int  # pushes: 1 at start_s; more: a train at seeded random times until end_s
    end_s: float  # s, end of a train's window (count > 1; one push per equal slot)

    def __post_init__(self) -> None:
        check_range(self, "force", -500.0, 500.0)
        check_range(self, "start_s", 0.0, None)
        check_range(self, "duration_s", 0.002, 10.0)
        check_range(self, "count", 1, 1000)
        if self.count > 1 and (self.end_s - self.start_s) / self.count <= self.duration_s:
            raise RangeError("end_s", self.end_s,
                             f"the window from start_s ({self.start_s:g} s) must give each of "
                             f"the {self.count} pushes more than duration_s")


class Push(Perturbation):
    name = "push"
    needs = "body_force"

    def __init__(self, options: PushOptions) -> None:
        self.options = options

    @property
    def random(self) -> bool:
        return self.options.count > 1

    def starts(self, seed: int) -> list[float]:
        """Start times (s) of the pushes at ``seed``."""
        o = self.options
        if o.count == 1:
            return [o.start_s]
        slot = (o.end_s - o.start_s) / o.count
        draws = np.random.default_rng((seed, PUSH_STREAM)).random(o.count)
        return [o.start_s + i * slot + u * (slot - o.duration_s) for i, u in enumerate(draws)]

    def events(self, seed: int) -> list[tuple[float, Action]]:
        force = self.options.force
        events: list[tuple[float, Action]] = []
        for start in self.starts(seed):
            events.append((start, lambda backend: backend.set_body_force(force)))
            events.append((start + self.options.duration_s,
                           lambda backend: backend.set_body_force(0.0)))
        return events

    def activity(self, trace: Any, seed: int, robot: Any) -> np.ndarray:
        """The force (N) on the rows of the control steps it acted in."""
        dt = float(trace.meta["control_dt"])
        ticks = row_ticks(trace)
        column = np.zeros(len(ticks))
        for start in self.starts(seed):
            first = int(round(start / dt))
            last = int(round((start + self.options.duration_s) / dt))
            column[(ticks > first) & (ticks <= last)] = self.options.force
        return column


registry.register("perturbation", "push", Push, schema=PushOptions)
