"""``task=calibrate``: system identification of the robot keys the paper does not give.

The free ``robot.*`` keys of the ``calibration`` group are searched like a campaign searches
the CPG (optimiser, executor, journal, resume, progress), at fixed CPG parameters (``params``,
or ``task.params_file``), each rollout scored by its distance to the target
(:mod:`morti_lab.calibration.target`). A declared target (``task.targets``) may name the CPG
parameters it was measured at and the ``calibration`` option whose free keys fit it; they
replace the run's (:func:`with_target`). Writes calibration.json and a complete robot config,
``<run dir>/conf/robot/calibrated.yaml``, selected by
``morti-lab hydra.searchpath=[file://<run dir>/conf] robot=calibrated``.

Its rollouts are :func:`evaluate`, the executor's evaluator ``calibration``: the run config with
the free robot values applied, rolled out and scored by its distance to the target.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import yaml

from morti_lab import registry
from morti_lab.calibration.free_keys import CalibrationConfig, apply_free, check_against, value_at
from morti_lab.calibration.target import (
    Target,
    achieved_features,
    declared_targets,
    load_target,
)
from morti_lab.campaign import Campaign, check_campaign, run_search
from morti_lab.config import ConfigError, check_range, compose_option, defaults_from, to_container
from morti_lab.executors.base import check_evaluator
from morti_lab.executors.timeout import times_stepping_only
from morti_lab.optimizers.space import SearchSpace
from morti_lab.results.result import RolloutResult, json_safe
from morti_lab.results.trace import Trace
from morti_lab.rollout import (
    check_params_file,
    evaluate_with_trace,
    failed_result,
    load_params_file,
    setup_for,
)
from morti_lab.run_spec import RolloutConfig, RunSpec, validate_run

RESULT_FILE = "calibration.json"
ROBOT_FILE = Path("conf") / "robot" / "calibrated.yaml"


@dataclass(frozen=True)
@defaults_from("task/calibrate.yaml")
class CalibrateOptions:
    target: str  # a declared target (``targets``) or a rollout's run directory
    weights: dict[str, float]  # feature -> weight in the error (over the target's own)
    params_file: str | None  # a best_params.yaml for the fixed CPG parameters
    rollouts: int  # budget: rollouts in all, the random ones included
    initial_random: int  # random rollouts before the optimiser's model is used
    evaluator: str  # the registered evaluator run for each rollout
    rollout_timeout_s: float | None  # wall-clock limit of one rollout, s
    resume: str | None  # run directory of a stopped calibration to continue
    targets: dict[str, Any]  # name -> a declared target (DeclaredTarget's keys)

    def __post_init__(self) -> None:
        try:
            declared_targets(self.targets)
        except ValueError as error:
            raise ConfigError("task.targets", "...", str(error)) from None
        check_range(self, "rollouts", 1)
        check_range(self, "initial_random", 1, self.rollouts)
        check_evaluator(self.evaluator)
        check_range(self, "rollout_timeout_s", 0.001)
        check_params_file(self)

    def check_run(self, run: dict[str, Any]) -> None:
        """Cross-checks with the rest of the run: the target can be read at the run's
        entrainment, the free keys exist and may be free."""
        try:
            load_target(self.target, self.weights, entrainment_of(run),
                        declared_targets(self.targets))
        except ValueError as error:
            raise ConfigError("task.target", self.target, str(error)) from None
        run = with_target(run)
        check_against(CalibrationConfig.from_config(run.get("calibration")), run)

    def search_space(self, spec: RunSpec) -> SearchSpace:
        """The free keys of the run's ``calibration`` section, for the optimiser."""
        space = spec.calibration.space
        return SearchSpace.from_bounds(space, "calibration.free", _any, "robot key")


@registry.register("task", "calibrate", schema=CalibrateOptions, preflight=check_campaign)
def run_calibrate(spec: RunSpec, cfg: Any, run_dir: Path) -> float:
    """Fit the free keys of ``calibration`` to ``task.target``; returns the best error."""
    options: CalibrateOptions = spec.task.options
    if not options.resume:
        plain = with_target(to_container(cfg))
        if options.params_file:
            plain["params"] = {**plain["params"], **load_params_file(options.params_file)}
            plain["task"]["params_file"] = None
        if plain != to_container(cfg):
            cfg, spec = plain, validate_run(plain)
    return run_search(Calibration, spec, cfg, run_dir)


def with_target(run: dict[str, Any]) -> dict[str, Any]:
    """``run`` with its declared target's CPG parameters (over ``params.*``) and its
    ``calibration`` option (over the run's), as that target was measured and is fitted; ``run``
    itself for a target without them or a run directory."""
    task = run["task"]
    entry = declared_targets(task.get("targets")).get(str(task["target"]))
    if entry is None or (not entry.params and entry.calibration is None):
        return run
    run = {**run, "params": {**run["params"], **entry.params}}
    if entry.calibration is not None:
        calibration = compose_option("calibration", entry.calibration)
        if calibration is None:
            raise ConfigError(f"task.targets.{task['target']}.calibration", entry.calibration,
                              "no such option of the calibration group (conf/calibration/)")
        run["calibration"] = calibration
    return run


class Calibration(Campaign):
    """A campaign over the free robot keys, scored against a target."""

    def rejection(self, point: dict[str, float]) -> str | None:
        """None: the CPG parameters are fixed (checked before the first rollout)."""
        return None

    def _write_results(self, best: dict[str, Any], summary: dict[str, Any]) -> None:
        point = summary["best_params"]
        result, trace, run = calibration_rollout(self.plain, point, self.spec.seed)
        target = target_of(self.plain)
        report = calibration_report(target, result, trace, run, self.plain, point)
        report.update({k: v for k, v in summary.items() if k != "best_params"})
        report["best_error"] = report.pop("best_cost")
        (self.run_dir / RESULT_FILE).write_text(json.dumps(json_safe(report), indent=2) + "\n")
        robot_file = self.run_dir / ROBOT_FILE
        robot_file.parent.mkdir(parents=True, exist_ok=True)
        header = (
            f"# Morti calibrated against target {target.source} "
            f"(error {report['replayed_error']:.4g}); see {RESULT_FILE}\n"
        )
        robot_file.write_text(header + yaml.safe_dump(run["robot"], sort_keys=False))
        for line in report_lines(report):
            print(line)
        print(
            f"robot config: {robot_file}; use it with: morti-lab "
            f"hydra.searchpath=[file://{(self.run_dir / 'conf').resolve()}] robot=calibrated"
        )


def calibration_report(
    target: Target,
    result: RolloutResult,
    trace: Trace | None,
    run: dict[str, Any],
    start: dict[str, Any],
    point: dict[str, float],
) -> dict[str, Any]:
    """calibration.json's content: each target feature, the fitted and absorbing values."""
    achieved = result.extra.get("features") or achieved_features(
        result, trace, entrainment_of(start)
    )
    errors = target.errors(achieved)
    calibration = CalibrationConfig.from_config(start.get("calibration"))
    changed = [*point, *calibration.totals.values()]
    return {
        "target": target.source,
        "replayed_error": result.cost,
        "replayed_failed": result.failed,
        "features": {
            feature: {
                "wanted": wanted,
                "achieved": achieved.get(feature),
                "tolerance": target.tolerance(feature),
                "error": errors[feature],
                "met": errors[feature] <= 1.0,
            }
            for feature, wanted in target.wanted.items()
        },
        "fitted": {
            key: {"value": float(value_at(run, key)), "was": float(value_at(start, key))}
            for key in changed
        },
        "best_params": point,
    }


def report_lines(report: dict[str, Any]) -> list[str]:
    """A short human summary of calibration.json."""
    met = sum(f["met"] for f in report["features"].values())
    lines = [
        f"calibration against {report['target']}: error {report['replayed_error']:.4g}, "
        f"{met} of {len(report['features'])} target features met"
    ]
    for name, f in report["features"].items():
        achieved = "n/a" if f["achieved"] is None else f"{f['achieved']:.4g}"
        lines.append(
            f"  {name}: {achieved} (wanted {f['wanted']:.4g} ± {f['tolerance']:.3g})"
            f"{'' if f['met'] else '  NOT MET'}"
        )
    for key, fitted in report["fitted"].items():
        lines.append(f"  {key} = {fitted['value']:.6g} (was {fitted['was']:.6g})")
    return lines


def _any(name: str, low: float, high: float) -> None:
    """Free keys are checked against the run by :func:`check_against`."""


# -- the calibration's rollouts (the evaluator) -------------------------------------------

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
