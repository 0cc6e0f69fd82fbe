"""The cost of a rollout (S18–S24 with the failure rules of S4) and its reported metrics.

Pure numpy functions of a recorded :class:`~morti_lab.results.trace.Trace` and the config;
importing this package registers the ``cost_term`` plugins feedback, distance, periodicity,
contact and pitch (module :mod:`morti_lab.costs.terms`). Public entry points::

    evaluate_cost(trace: Trace, cost: CostConfig, frequency: float, entrainment_s: float, *,
                  diverged: bool = False) -> CostBreakdown

``cost`` is duck-typed (``morti_lab.run_spec.CostSpec`` fits): ``cost.terms`` maps term names
to configured terms with ``.options.weight`` and ``.create(window, frequency=f) -> J_j``
(a ``morti_lab.config.Section``); ``cost.failure_penalty`` is the penalty; an optional
``cost.failure`` (:class:`FailureRules`) sets the fall and backward-motion thresholds.
``frequency`` is the commanded CPG frequency (Hz), ``entrainment_s`` the start of the evaluated
window (s). :class:`CostBreakdown` has ``cost, terms, raw_terms, failed, fell_at_s,
failure_reason, evaluated_s``::

    rollout_metrics(trace: Trace, *, entrainment_s: float, end_s: float | None = None)
        -> {"distance_m": float, "x_body_m": float, "normalized_torque": float,
            "reflex_activity": {name: percent}}

over [entrainment_s, end_s); pass ``CostBreakdown.evaluated_s[1]`` (or ``fell_at_s``) as
``end_s`` to stop at a fall. The formulas are documented in docs/cost.md.
"""

from morti_lab.costs import terms
from morti_lab.costs.falls import first_fall_row, first_nonfinite_row
from morti_lab.costs.metrics import normalized_torque, reflex_activity, rollout_metrics
from morti_lab.costs.total import CostBreakdown, CostConfig, FailureRules, evaluate_cost

__all__ = [
    "CostBreakdown",
    "CostConfig",
    "FailureRules",
    "evaluate_cost",
    "first_fall_row",
    "first_nonfinite_row",
    "normalized_torque",
    "reflex_activity",
    "rollout_metrics",
    "terms",
]
