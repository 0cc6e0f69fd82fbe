"""A calibration rollout: the run config with the free robot values applied, rolled out and
scored by its distance to the target (:mod:`morti_lab.calibration.target`); :func:`evaluate` is
the executor's evaluator of ``task=calibrate``.
"""

from __future__ import annotations

import json
import math
from dataclasses import replace
from typing import Any

from morti_lab import registry
from morti_lab.calibration.spec import CalibrationConfig, apply_free
from morti_lab.calibration.target import (
    Target,
    achieved_features,
    declared_targets,
    load_target,
)
from morti_lab.executors.timeout import times_stepping_only
from morti_lab.results.rollout_result import RolloutResult
from morti_lab.results.trace import Trace
from morti_lab.rollout import evaluate_with_trace, failed_result, setup_for
from morti_lab.spec import RolloutConfig


@registry.register("evaluator", "calibration")
@times_stepping_only
def evaluate(
    cfg: dict[str, Any], params: dict[str, float], seed: int, run_dir: Any = None
) -> RolloutResult:
    """One calibration rollout of the free values ``params`` (the executor's evaluator)."""
    return calibration_rollout(cfg, params, seed)[0]


def calibration_rollout(
    cfg: dict[str, Any], params: dict[str, float], seed: int
) -> tuple[RolloutResult, Trace | None, dict[str, Any]]:
    """The result (``cost`` = the target error, or the failure penalty when a rollout fails
    or lacks a feature), its trace and the run config with the free values applied. A target of
    ``seeds`` > 1 is scored by the mean features of that many rollouts (seeds ``seed``,
    ``seed + 1``, ...; ``extra["features"]``); the result and trace are the first one's."""
    calibration = CalibrationConfig.from_config(cfg.get("calibration"))
    penalty = float(cfg["cost"].get("failure_penalty", 100.0))
    try:
        run = apply_free(calibration, cfg, params)
    except ValueError as error:
        result = failed_result(setup_for(cfg), dict(cfg["params"]), str(error))
        return replace(result, params=dict(params)), None, cfg
    target = target_of(cfg)
    first: tuple[RolloutResult, Trace | None] | None = None
    runs = []
    for offset in range(target.seeds):
        result, trace = evaluate_with_trace(run, {}, seed + offset)
        result = replace(result, params=dict(params))
        first = first or (result, trace)
        if result.failed:
            return replace(result, cost=penalty), trace, run
        runs.append(achieved_features(result, trace, entrainment_of(cfg)))
    result, trace = first
    achieved = mean_features(runs)
    errors = target.errors(achieved)
    error = target.error(achieved)
    if not math.isfinite(error):
        missing = ", ".join(f for f, e in errors.items() if not math.isfinite(e))
        return (
            replace(
                result,
                cost=penalty,
                failed=True,
                failure_reason=f"the rollout has no finite {missing}",
            ),
            trace,
            run,
        )
    extra = {**result.extra, "target_errors": errors}
    if target.seeds > 1:
        extra["features"] = achieved
    return replace(result, cost=error, extra=extra), trace, run


def mean_features(runs: list[dict[str, float]]) -> dict[str, float]:
    """Each feature's mean over rollouts (features some rollout lacks are left out)."""
    shared = set(runs[0]).intersection(*runs[1:])
    return {f: float(sum(r[f] for r in runs) / len(runs)) for f in runs[0] if f in shared}


_TARGETS: dict[str, Target] = {}


def entrainment_of(cfg: dict[str, Any]) -> float:
    """``rollout.entrainment_s`` of the plain-dict run config ``cfg`` (its default without a
    ``rollout`` section)."""
    return float((cfg.get("rollout") or {}).get("entrainment_s", RolloutConfig.entrainment_s))


def target_of(cfg: dict[str, Any]) -> Target:
    """The target of the run config ``cfg``'s task, loaded once per process."""
    task = cfg["task"]
    weights = dict(task.get("weights") or {})
    entrainment = entrainment_of(cfg)
    targets = task.get("targets")
    key = json.dumps([task["target"], weights, entrainment, targets], sort_keys=True)
    if key not in _TARGETS:
        declared = declared_targets(targets) if targets is not None else None
        _TARGETS[key] = load_target(str(task["target"]), weights, entrainment, declared)
    return _TARGETS[key]
