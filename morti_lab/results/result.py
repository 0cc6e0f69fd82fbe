"""The outcome of one rollout, as written to ``result.json`` and appended to the journal."""

from __future__ import annotations

import json
import math
from collections.abc import Iterable, Mapping
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

HEADLINE_FIELDS = (
    "cost", "failed", "fell_at_s", "distance_m", "x_body_m", "normalized_torque",
)
"""The scalar figures of a result, in the order a row of a table carries them."""


def failed_terms(names: Iterable[str]) -> dict[str, float]:
    """The terms of a failed rollout: NaN for every term name (weighted and raw alike)."""
    return dict.fromkeys(names, math.nan)


@dataclass
class RolloutResult:
    cost: float  # total cost J (S24), or the failure penalty
    terms: dict[str, float]  # weighted w_j·J_j by term name; they sum to cost unless failed
    raw_terms: dict[str, float]  # unweighted J_j
    failed: bool  # fell before the end of entrainment, moved backward, or diverged/crashed
    fell_at_s: float | None  # simulated time of the fall, None without one
    distance_m: float  # body x travelled inside the evaluated window
    normalized_torque: float  # eq. 1 over the evaluated window (never in the cost)
    reflex_activity: dict[str, float]  # percent of the step cycle each reflex was active
    params: dict[str, float]  # the CPG parameters of the rollout
    sim_time_s: float  # simulated seconds
    wall_time_s: float  # wall-clock seconds
    failure_reason: str | None = None  # why it failed, for a person
    x_body_m: float = math.nan  # x_body of S19: body x at the window's end from the start, m
    extra: dict[str, Any] = field(default_factory=dict)  # backend-specific facts
    recovery: dict[str, Any] = field(default_factory=dict)  # how it coped with perturbations
    safety_events: list[dict[str, Any]] = field(default_factory=list)  # a real backend's stops

    @classmethod
    def failure(cls, params: Mapping[str, float], penalty: float, reason: str, *,
                terms: Iterable[str] = (), wall_time_s: float = 0.0,
                extra: dict[str, Any] | None = None) -> RolloutResult:
        """A failed rollout without figures of its own: ``penalty`` as its cost, every term of
        ``terms`` NaN, ``reason`` for a person."""
        nan = failed_terms(terms)
        return cls(
            cost=float(penalty), terms=nan, raw_terms=dict(nan), failed=True, fell_at_s=None,
            distance_m=math.nan, normalized_torque=math.nan, reflex_activity={},
            params=dict(params), sim_time_s=0.0, wall_time_s=wall_time_s,
            failure_reason=reason, extra=dict(extra or {}),
        )

    def row(self) -> dict[str, Any]:
        """The result as one flat row: :data:`HEADLINE_FIELDS`, ``failure_reason``,
        ``term_<name>`` (weighted) and ``reflex_<name>`` (percent), in that order."""
        row: dict[str, Any] = {name: getattr(self, name) for name in HEADLINE_FIELDS}
        row["failure_reason"] = self.failure_reason
        row.update({f"term_{k}": v for k, v in self.terms.items()})
        row.update({f"reflex_{k}": v for k, v in self.reflex_activity.items()})
        return row

    def to_json(self, path: Path) -> None:
        path.write_text(json.dumps(json_safe(asdict(self)), indent=2) + "\n")

    @classmethod
    def from_json(cls, path: Path) -> RolloutResult:
        return cls(**json.loads(path.read_text()))


def json_safe(value: Any) -> Any:
    """JSON has no NaN/inf: write them as null."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: json_safe(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [json_safe(v) for v in value]
    return value
