"""What a finished campaign achieved against the project's campaign goals, from its
``rollouts.csv``: best cost, falls (all, after the initial random rollouts, within the first
block), the feedback term's median in the first and last block of rollouts, the feedback at
the best, and rollouts until a target cost. :func:`spread` summarises a figure over seeds.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import pandas as pd

FEEDBACK_DROP = 0.2
"""The feedback "falls" when the last block's median is at least this share below the first's."""
MATCHED_FEEDBACK = 0.3
"""The weighted feedback at the best at or below which a campaign's best counts as matched."""


@dataclass(frozen=True)
class Outcome:
    """One campaign's figures (NaN where there is nothing to measure)."""

    rollouts: int
    best_cost: float
    feedback_at_best: float
    falls: int
    falls_after_random: int
    falls_in_first_block: int
    feedback_first: float  # median weighted feedback of the walking rollouts in the first block
    feedback_last: float  # the same in the last block
    rollouts_to_target: float  # rollouts until one cost at most the target (NaN: never)

    @property
    def feedback_change(self) -> float:
        """Relative change of the feedback median from the first block to the last."""
        if not (self.feedback_first > 0):
            return math.nan
        return self.feedback_last / self.feedback_first - 1.0

    @property
    def feedback_falls(self) -> bool:
        return self.feedback_change <= -FEEDBACK_DROP

    def goals(self, target_cost: float) -> dict[str, bool]:
        """The three campaign goals: best at most the target, matched at the best, feedback
        falling by at least :data:`FEEDBACK_DROP`."""
        return {
            "best_at_target": self.best_cost <= target_cost,
            "matched_at_best": self.feedback_at_best <= MATCHED_FEEDBACK,
            "feedback_falls": self.feedback_falls,
        }

    def as_dict(self, target_cost: float) -> dict[str, float | bool]:
        goals = self.goals(target_cost)
        return {**asdict(self), "feedback_change": self.feedback_change, **goals,
                "all_goals": all(goals.values())}


def campaign_outcome(rollouts_csv: Path, initial_random: int, penalty: float,
                     target_cost: float, block: int) -> Outcome:
    """The figures of the campaign whose journal is ``rollouts_csv`` (rollout order: the
    ``index`` column); a rollout at or above ``penalty``, or marked failed, fell."""
    table = pd.read_csv(rollouts_csv)
    if "index" in table:
        table = table.sort_values("index")
    costs = pd.to_numeric(table["cost"], errors="coerce").to_numpy(dtype=float)
    fell = costs >= penalty
    if "failed" in table:
        fell |= table["failed"].astype(str).str.lower().eq("true").to_numpy()
    feedback = (pd.to_numeric(table["term_feedback"], errors="coerce").to_numpy(dtype=float)
                if "term_feedback" in table else np.full(len(costs), math.nan))
    feedback = np.where(fell, math.nan, feedback)
    best = int(np.nanargmin(costs)) if np.isfinite(costs).any() else None
    reached = np.nonzero(costs <= target_cost)[0]
    return Outcome(
        rollouts=len(costs),
        best_cost=math.nan if best is None else float(costs[best]),
        feedback_at_best=math.nan if best is None else float(feedback[best]),
        falls=int(fell.sum()),
        falls_after_random=int(fell[initial_random:].sum()),
        falls_in_first_block=int(fell[:block].sum()),
        feedback_first=_nanmedian(feedback[:block]),
        feedback_last=_nanmedian(feedback[-block:]),
        rollouts_to_target=float(reached[0] + 1) if reached.size else math.nan,
    )


def spread(values: Sequence[float]) -> str:
    """``median [min–max]`` of the finite values (``–`` when there are none)."""
    finite = [v for v in values if v is not None and math.isfinite(v)]
    if not finite:
        return "–"
    return f"{np.median(finite):.4g} [{min(finite):.4g}–{max(finite):.4g}]"


def _nanmedian(values: np.ndarray) -> float:
    finite = values[np.isfinite(values)]
    return float(np.median(finite)) if finite.size else math.nan
