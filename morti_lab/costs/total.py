"""The cost of one rollout: the weighted sum of S24 over the evaluated window and the failure
rules of S4 (fall before the end of entrainment, backward motion, divergence → the penalty).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Protocol

from morti_lab.config import check_range, defaults_from
from morti_lab.costs.falls import first_fall_row, first_nonfinite_row
from morti_lab.costs.signals import row_durations
from morti_lab.costs.terms import distance_travelled
from morti_lab.results.result import failed_terms

if TYPE_CHECKING:
    from morti_lab.results.trace import Trace


@dataclass(frozen=True)
@defaults_from("cost/paper.yaml", "failure")
class FailureRules:
    """When a rollout fails (config section ``cost.failure``)."""

    max_pitch_deg: float  # a fall: |body pitch| beyond this, deg
    min_height_m: float | None  # a fall: body height z below this, m; null: the robot's
    min_distance_m: float  # backward motion: evaluated x at or below this, m
    max_roll_deg: float  # a fall on a free mount: |body roll| beyond this, deg

    def __post_init__(self) -> None:
        check_range(self, "max_pitch_deg", 0.0, 180.0)
        check_range(self, "max_roll_deg", 0.0, 180.0)
        check_range(self, "min_height_m", 0.0)
        check_range(self, "min_distance_m", 0.0)


class TermSection(Protocol):
    """A configured cost term: ``options.weight`` and ``create(window, frequency=...)``."""

    options: Any

    def create(self, *args: Any, **kwargs: Any) -> Any: ...


class CostConfig(Protocol):
    """What :func:`evaluate_cost` reads of a cost spec (``morti_lab.run_spec.CostSpec``)."""

    terms: Mapping[str, TermSection]
    failure_penalty: float


@dataclass
class CostBreakdown:
    """The outcome of :func:`evaluate_cost`."""

    cost: float  # J (S24), or the failure penalty
    terms: dict[str, float]  # w_j·J_j by term name (NaN for every term when failed)
    raw_terms: dict[str, float]  # J_j by term name (NaN for every term when failed)
    failed: bool  # penalised: fall before the end of entrainment, backward motion, divergence
    fell_at_s: float | None = None  # time of the first fallen row, None without a fall
    failure_reason: str | None = None  # why it failed, for a person
    evaluated_s: tuple[float, float] | None = None  # [start, end) evaluated, None when failed


def evaluate_cost(
    trace: Trace,
    cost: CostConfig,
    frequency: float,
    entrainment_s: float,
    *,
    diverged: bool = False,
) -> CostBreakdown:
    """J = Σ_j w_j·J_j (S24) over [entrainment_s, end), with the failure rules of S4.

    ``end`` is the trace's end, or the time of a fall after entrainment (the rollout is then
    evaluated up to the fall; its distance term grows as 1/x of the shorter walk; not failed).
    Failed, costing ``cost.failure_penalty``: ``diverged``, a non-finite value before any fall,
    a fall before ``entrainment_s``, fewer than 2 evaluated rows, x ≤ ``failure.min_distance_m``,
    or a term that is not finite.
    """
    if not frequency > 0.0:
        raise ValueError(f"frequency={frequency!r}: the CPG frequency must be > 0 Hz")
    rules: FailureRules = getattr(cost, "failure", None) or FailureRules()
    names = list(cost.terms)

    def failure(reason: str, fell_at_s: float | None = None) -> CostBreakdown:
        nan = failed_terms(names)
        return CostBreakdown(float(cost.failure_penalty), nan, dict(nan), True, fell_at_s, reason)

    if diverged:
        return failure("the physics diverged")
    if len(trace) == 0:
        return failure("the trace is empty")
    t = trace["t"]
    nonfinite = first_nonfinite_row(trace)
    fall = first_fall_row(
        trace,
        max_pitch_deg=rules.max_pitch_deg,
        min_height_m=rules.min_height_m,
        max_roll_deg=rules.max_roll_deg,
        before_row=None if nonfinite is None else nonfinite[0] + 1,
    )
    fell_at_s = None if fall is None else float(t[fall])
    if fell_at_s is not None and fell_at_s < entrainment_s:
        return failure(
            f"fell at {fell_at_s:.3f} s, before the end of entrainment at {entrainment_s:g} s",
            fell_at_s,
        )
    if fall is None and nonfinite is not None:
        row, column = nonfinite
        return failure(f"non-finite {column} from row {row} on")
    end_s = fell_at_s if fell_at_s is not None else float(t[-1] + row_durations(t)[-1])
    window = trace.window(entrainment_s, end_s)
    if len(window) < 2:
        return failure(f"fewer than 2 rows in the evaluated window [{entrainment_s:g}, "
                       f"{end_s:.3f}) s", fell_at_s)
    travelled = distance_travelled(window)
    if travelled <= rules.min_distance_m:
        return failure(
            f"moved {travelled:.3f} m forward in the evaluated window "
            f"(backward motion: at most {rules.min_distance_m:g} m)",
            fell_at_s,
        )
    raw = {name: float(term.create(window, frequency=frequency)) for name, term in
           cost.terms.items()}
    for name, value in raw.items():
        if not math.isfinite(value):
            return failure(f"cost term {name} is {value}", fell_at_s)
    weighted = {name: float(cost.terms[name].options.weight) * value for name, value in
                raw.items()}
    return CostBreakdown(
        cost=float(sum(weighted.values())),
        terms=weighted,
        raw_terms=raw,
        failed=False,
        fell_at_s=fell_at_s,
        evaluated_s=(float(entrainment_s), end_s),
    )
