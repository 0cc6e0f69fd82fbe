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
from morti_lab.calibration.target import Target, achieved_features, load_target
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
    """The result (``cost`` = the target error, or the failure penalty when the rollout fails
    or lacks a feature), its trace and the run config with the free values applied."""
    calibration = CalibrationConfig.from_config(cfg.get("calibration"))
    penalty = float(cfg["cost"].get("failure_penalty", 100.0))
    try:
        run = apply_free(calibration, cfg, params)
    except ValueError as error:
        result = failed_result(setup_for(cfg), dict(cfg["params"]), str(error))
        return replace(result, params=dict(params)), None, cfg
    result, trace = evaluate_with_trace(run, {}, seed)
    result = replace(result, params=dict(params))
    if result.failed:
        return replace(result, cost=penalty), trace, run
    achieved = achieved_features(result, trace, entrainment_of(cfg))
    target = target_of(cfg)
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
    return replace(result, cost=error, extra={**result.extra, "target_errors": errors}), trace, run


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
    key = json.dumps([task["target"], weights, entrainment], sort_keys=True)
    if key not in _TARGETS:
        _TARGETS[key] = load_target(str(task["target"]), weights, entrainment)
    return _TARGETS[key]
