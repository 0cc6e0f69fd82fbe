"""``task=calibrate``: system identification of the robot keys the paper does not give.

The free ``robot.*`` keys of the ``calibration`` group are searched like a campaign searches
the CPG (optimiser, executor, journal, resume, progress), at fixed CPG parameters (``params``,
or ``task.params_file``), each rollout scored by its distance to the target
(:mod:`morti_lab.calibration.target`). A declared target (``task.targets``) may name the CPG
parameters it was measured at and the ``calibration`` option whose free keys fit it; they
replace the run's (:func:`with_target`). Writes calibration.json and a complete robot config,
``<run dir>/conf/robot/calibrated.yaml``, selected by
``morti-lab hydra.searchpath=[file://<run dir>/conf] robot=calibrated``.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from morti_lab import registry
from morti_lab.calibration.spec import CalibrationConfig, check_against, value_at
from morti_lab.calibration.target import (
    Target,
    achieved_features,
    declared_targets,
    load_target,
)
from morti_lab.campaign import Campaign, check_campaign, run_search
from morti_lab.config import ConfigError, check_range, compose_option, defaults_from, to_container
from morti_lab.executors.base import check_evaluator
from morti_lab.optimizers.space import SearchSpace
from morti_lab.results.rollout_result import RolloutResult, json_safe
from morti_lab.results.trace import Trace
from morti_lab.rollout import check_params_file, load_params_file
from morti_lab.rollout.calibration import calibration_rollout, entrainment_of, target_of
from morti_lab.spec import RunSpec, validate_run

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
