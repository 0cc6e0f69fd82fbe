"""``task=report task.run=<dir>``: the paper's figures for a finished run, written into that run
directory with a ``report.md`` that links them. A campaign directory (``rollouts.csv``) gets
Fig. 5a, 5b, 6 and Table S6 plus the rollout figures of its best rollout; a rollout directory
(``trace.csv`` and ``result.json``) gets Fig. 4a, 4b and S3. Anything else is refused before
anything is written.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd
from omegaconf import OmegaConf

from morti_lab import registry
from morti_lab.config import RangeError, build, check_range, defaults_from, to_container
from morti_lab.cpg.params import CpgParams
from morti_lab.results.result import RolloutResult
from morti_lab.results.trace import Trace
from morti_lab.rollout.evaluate import RESULT_FILE, TRACE_FILE
from morti_lab.run_spec import upgrade_stored

ROLLOUTS_FILE = "rollouts.csv"
CAMPAIGN_FILE = "campaign.json"
BEST_PARAMS_FILE = "best_params.yaml"
SAVED_CONFIGS = ("campaign_config.yaml", str(Path(".hydra") / "config.yaml"))
"""Where a run's composed config is kept: the campaign's own copy, then Hydra's."""
BEST_ROLLOUT_DIR = "best_rollout"
VIDEO_FILE = "rollout.mp4"
REPORT_FILE = "report.md"
TABLE_FILE = "table_s6.md"

PAPER_REFLEX_PERCENT = {"ltd": 7.0, "etd": 5.0, "lto": 8.0, "eto": 9.0}
"""Share of the step cycle each reflex was active in the paper's Fig. 4b rollout (Results)."""
PAPER_CAMPAIGN = {
    "rollouts": "150", "failed": "16 (11%)", "best_cost": "2.59 (rollout 109)",
    "worst_cost": "5.62", "mean_cost": "3.49 ± 0.66", "median_cost": "3.34",
    "torque_first": "2.52", "torque_last": "1.02", "torque_mean": "1.7 ± 0.5",
    "torque_median": "1.55", "failed_first": "9", "feedback_first": "–",
    "feedback_last": "0.13 at the optimum",
}
"""The figures the paper's Results quote for its simulated campaign."""


@dataclass(frozen=True)
@defaults_from("task/report.yaml")
class ReportOptions:
    run: str | None  # the run directory to report on: a campaign's or a rollout's
    cpg_strides: float  # strides shown in Fig. 4a (the last ones of the trace)
    reflex_strides: float  # strides shown in Fig. 4b (the last ones of the trace)
    footfall_strides: int  # strides averaged in the footfall diagram (Fig. S3)
    rerun_best: bool  # re-run a campaign's best rollout when no trace of it was kept

    def __post_init__(self) -> None:
        check_range(self, "cpg_strides", 0.1, 100.0)
        check_range(self, "reflex_strides", 0.1, 100.0)
        check_range(self, "footfall_strides", 1, 1000)
        if self.run is None:
            raise RangeError("run", None, "set it to a campaign's or a rollout's run directory")
        problem = run_dir_problem(Path(self.run))
        if problem:
            raise RangeError("run", self.run, problem)


def run_dir_problem(path: Path) -> str | None:
    """Why ``path`` is no run directory to report on, or None when it is one."""
    if not path.is_dir():
        return "no such directory"
    if (path / ROLLOUTS_FILE).is_file():
        return None
    rollout_files = [name for name in (TRACE_FILE, RESULT_FILE) if (path / name).is_file()]
    if len(rollout_files) == 2:
        return None
    if rollout_files:
        missing = TRACE_FILE if RESULT_FILE in rollout_files else RESULT_FILE
        return f"a rollout directory needs {missing} beside {rollout_files[0]}"
    return (f"not a run directory: it has no {ROLLOUTS_FILE} (campaign) and no "
            f"{TRACE_FILE} with {RESULT_FILE} (rollout)")


@dataclass
class ReportSection:
    """A part of report.md: a heading, Markdown lines and the files it links."""

    title: str
    lines: list[str]


def rollout_figures(rollout_dir: Path, out_dir: Path, options: ReportOptions,
                    title: str = "Rollout") -> ReportSection:
    """Fig. 4a, 4b and S3 of the rollout in ``rollout_dir``, written into ``out_dir``."""
    from morti_lab.plots import trace_figures as plots

    result = RolloutResult.from_json(rollout_dir / RESULT_FILE)
    trace = Trace.from_csv(rollout_dir / TRACE_FILE)
    params = cpg_params(result.params)
    lines = _result_lines(result)
    if (rollout_dir / VIDEO_FILE).is_file():
        video = (rollout_dir / VIDEO_FILE).relative_to(out_dir).as_posix()
        lines += ["", f"Video of the rollout: [{VIDEO_FILE}]({video})."]
    if len(trace) < 2:
        return ReportSection(title, [*lines, "", "The trace is empty: no rollout figures."])
    lines.append("")
    cpg = plots.cpg_trajectories(trace, params, out_dir, options.cpg_strides)
    lines += _figure_lines("Fig. 4a: coupled phases and FL's hip and knee trajectories",
                           cpg.paths, out_dir)
    duty = params.per_leg("duty_factor")[0]
    lines.append(f"Commanded stance share of FL (hip sweeping backward): "
                 f"{cpg.series['commanded_duty']:.2f} (D = {duty:.2f}).")
    lines.append("")
    reflexes = plots.reflex_activity(trace, params.frequency, out_dir, options.reflex_strides)
    lines += _figure_lines("Fig. 4b: reflex activity of the front legs, stance shaded",
                           reflexes.paths, out_dir)
    try:
        gait = plots.footfall(trace, params.frequency, out_dir, options.footfall_strides)
    except ValueError as error:
        lines.append(f"No footfall diagram (Fig. S3): {error}.")
    else:
        lines += _figure_lines(f"Fig. S3: footfall diagram over {gait.series['strides']} strides",
                               gait.paths, out_dir)
        duty = ", ".join(f"{leg} {d:.2f}" for leg, d in
                         zip(("FL", "FR", "HL", "HR"), gait.series["duty"], strict=True))
        lines.append(f"Contact share per leg: {duty}.")
    return ReportSection(title, lines)


def campaign_figures(campaign_dir: Path, options: ReportOptions) -> list[ReportSection]:
    """Fig. 5a, 5b, 6 and Table S6 of a campaign, and the rollout figures of its best rollout."""
    from morti_lab.plots import campaign as plots

    rollouts = pd.read_csv(campaign_dir / ROLLOUTS_FILE)
    config = saved_config(campaign_dir)
    lines = _campaign_summary(plots.summary(rollouts))
    lines.append("")
    lines += _figure_lines("Fig. 5a: cost per rollout, running and global minimum, failures",
                           plots.reward(rollouts, campaign_dir).paths, campaign_dir)
    lines += _figure_lines("Fig. 5b: weighted cost terms per rollout",
                           plots.reward_terms(rollouts, campaign_dir).paths, campaign_dir)
    lines += _figure_lines("Fig. 6: normalised torque per rollout",
                           plots.normalized_torque(rollouts, campaign_dir).paths, campaign_dir)
    lines += _figure_lines("Weighted feedback term per rollout, first and last 30 (medians)",
                           plots.feedback(rollouts, campaign_dir).paths, campaign_dir)
    objectives, maximize = campaign_objectives(config)
    if objectives != ["cost"] or maximize:
        lines += pareto_lines(rollouts, objectives, maximize, campaign_dir)
    best = plots.best_row(rollouts)
    params = best_params(campaign_dir, rollouts, config)
    if best is None:
        rollout_sections = [ReportSection("Best rollout", ["Every rollout failed."])]
    else:
        rollout_sections = [best_rollout_section(campaign_dir, best, params, config, options),
                            _terms_section(best, plots)]
    kept = campaign_dir / BEST_ROLLOUT_DIR / RESULT_FILE
    if kept.is_file():
        params = {**RolloutResult.from_json(kept).params, **params}
    table = plots.table_s6(params, search_ranges(config))
    (campaign_dir / TABLE_FILE).write_text(table)
    table_lines = [f"([{TABLE_FILE}]({TABLE_FILE}))", "", table.rstrip()]
    return [ReportSection("Campaign", lines),
            ReportSection("Table S6: best parameters", table_lines), *rollout_sections]


def campaign_objectives(config: dict[str, Any] | None) -> tuple[list[str], list[str]]:
    """A campaign's ``task.objectives`` and ``task.maximize`` (a config without them: the cost)."""
    task = (config or {}).get("task") or {}
    return list(task.get("objectives") or ["cost"]), list(task.get("maximize") or [])


def pareto_lines(rollouts: pd.DataFrame, objectives: list[str], maximize: list[str],
                 campaign_dir: Path) -> list[str]:
    """The Pareto-front figure of a multi-objective campaign and the table of its front."""
    from morti_lab.plots import campaign as plots

    plotted = plots.pareto(rollouts, objectives, maximize, campaign_dir)
    caption = ("Pareto front of " + " and ".join(objectives)
               + (f" ({', '.join(maximize)} maximised)" if maximize else "")
               + ": rollouts, non-dominated ones connected, the paper's optimum where known")
    lines = _figure_lines(caption, plotted.paths, campaign_dir)
    lines += [*(f"{note.capitalize()}." for note in plotted.series["notes"]), ""]
    lines += ["| Rollout | " + " | ".join(objectives) + " |",
              "|---" * (len(objectives) + 1) + "|"]
    by_index = rollouts.set_index("index")
    for index in plotted.series["front_index"]:
        row = by_index.loc[index]
        lines.append(f"| {int(index)} | "
                     + " | ".join(_fmt(float(row[name]), 4) for name in objectives) + " |")
    return [*lines, ""]


def best_rollout_section(campaign_dir: Path, best: pd.Series, params: dict[str, float],
                         config: dict[str, Any] | None, options: ReportOptions) -> ReportSection:
    """Rollout figures of the campaign's best rollout, re-running it when no trace was kept."""
    title = f"Best rollout (rollout {int(best['index'])})"
    rollout_dir = campaign_dir / BEST_ROLLOUT_DIR
    if not _is_rollout_dir(rollout_dir) or not _same_params(rollout_dir, params):
        if not options.rerun_best:
            return ReportSection(title, ["No trace of the best rollout was kept "
                                         "(task.rerun_best=false)."])
        if config is None:
            return ReportSection(title, ["No trace of the best rollout and no saved config "
                                         f"({' or '.join(SAVED_CONFIGS)}) to re-run it with."])
        rerun_best(config, params, _seed(best, config), rollout_dir)
    section = rollout_figures(rollout_dir, campaign_dir, options, title)
    rerun_cost = RolloutResult.from_json(rollout_dir / RESULT_FILE).cost
    section.lines[:0] = [f"Its rollout files are in [{BEST_ROLLOUT_DIR}/]({BEST_ROLLOUT_DIR}/): "
                         f"cost {_fmt(rerun_cost, 4)} there, {_fmt(float(best['cost']), 4)} in "
                         f"the campaign.", ""]
    return section


def rerun_best(config: dict[str, Any], params: dict[str, float], seed: int, run_dir: Path) -> None:
    """Run the best rollout again with the campaign's config, writing its trace to ``run_dir``."""
    from morti_lab.rollout import evaluate

    cfg = upgrade_stored({k: v for k, v in config.items() if k != "hydra"})
    task = dict(cfg.get("task") or {})
    if "write_trace" in task:
        task["write_trace"] = True
    cfg["task"] = task
    evaluate(cfg, params, seed, run_dir=run_dir)


def saved_config(run_dir: Path) -> dict[str, Any] | None:
    """The composed config saved with the run (see :data:`SAVED_CONFIGS`), or None."""
    for name in SAVED_CONFIGS:
        if (run_dir / name).is_file():
            return to_container(OmegaConf.load(run_dir / name))
    return None


def best_params(campaign_dir: Path, rollouts: pd.DataFrame,
                config: dict[str, Any] | None) -> dict[str, float]:
    """The best parameters: best_params.yaml (or the best row of the table) over the config's."""
    from morti_lab.plots.campaign import best_row

    params = dict((config or {}).get("params") or {})
    path = campaign_dir / BEST_PARAMS_FILE
    if path.is_file():
        values = to_container(OmegaConf.load(path)) or {}
        params.update(values.get("params", values) if isinstance(values, dict) else {})
        return params
    best = best_row(rollouts)
    if best is not None:
        known = {f.name for f in dataclasses.fields(CpgParams)}
        params.update({k: float(v) for k, v in best.items() if k in known and pd.notna(v)})
    return params


def search_ranges(config: dict[str, Any] | None) -> dict[str, tuple[float, float]]:
    """The campaign's search space (``task.space``: name -> [low, high]), empty if unknown."""
    space = ((config or {}).get("task") or {}).get("space") or {}
    return {name: (float(b[0]), float(b[1])) for name, b in space.items()}


def cpg_params(values: dict[str, Any]) -> CpgParams:
    """CpgParams from a result's parameters (keys that are no CPG parameter are ignored)."""
    known = {f.name for f in dataclasses.fields(CpgParams)}
    return build(CpgParams, {k: v for k, v in values.items() if k in known}, "params")


def write_report(run_dir: Path, options: ReportOptions) -> Path:
    """All figures of the run in ``run_dir`` and the report.md that links them."""
    if (run_dir / ROLLOUTS_FILE).is_file():
        kind, sections = "campaign", campaign_figures(run_dir, options)
    else:
        kind, sections = "rollout", [rollout_figures(run_dir, run_dir, options)]
    text = [f"# Report: {kind} `{run_dir.name}`", ""]
    for section in sections:
        text += [f"## {section.title}", "", *section.lines, ""]
    path = run_dir / REPORT_FILE
    path.write_text("\n".join(text))
    return path


@registry.register("task", "report", schema=ReportOptions)
def run_report(spec: Any, cfg: Any, run_dir: Path) -> None:
    """Write the paper's figures for the run directory ``task.run`` and a report.md."""
    options: ReportOptions = spec.task.options
    path = write_report(Path(options.run), options)
    print(f"report: {path}")


def _is_rollout_dir(path: Path) -> bool:
    return (path / TRACE_FILE).is_file() and (path / RESULT_FILE).is_file()


def _same_params(rollout_dir: Path, params: dict[str, float]) -> bool:
    """Whether the kept rollout ran with ``params`` (a stale one is re-run)."""
    kept = RolloutResult.from_json(rollout_dir / RESULT_FILE).params
    return all(math.isclose(float(kept[k]), float(v), rel_tol=1e-6, abs_tol=1e-9)
               for k, v in params.items() if k in kept)


def _seed(best: pd.Series, config: dict[str, Any]) -> int:
    if "seed" in best and pd.notna(best["seed"]):
        return int(best["seed"])
    return int(config.get("seed", 0))


def _figure_lines(caption: str, paths: list[Path], out_dir: Path) -> list[str]:
    png, *others = [p.relative_to(out_dir).as_posix() for p in paths]
    links = ", ".join(f"[{Path(o).suffix[1:].upper()}]({o})" for o in others)
    return [f"![{caption}]({png})", "", f"*{caption}* ({links})", ""]


def _fmt(value: float | None, digits: int = 3) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "–"
    return f"{value:.{digits}g}"


def _result_lines(result: RolloutResult) -> list[str]:
    status = f"failed ({result.failure_reason})" if result.failed else "completed"
    lines = [
        f"Rollout {status}: cost {_fmt(result.cost)}, distance {_fmt(result.distance_m)} m over "
        f"the evaluated window, normalised torque {_fmt(result.normalized_torque)} N m s/m.",
        "",
        "| Reflex | Active (% of the step cycle) | Paper (Fig. 4b rollout) |",
        "|---|---|---|",
    ]
    others = [name for name in result.reflex_activity if name not in PAPER_REFLEX_PERCENT]
    for name in [*PAPER_REFLEX_PERCENT, *others]:
        paper = PAPER_REFLEX_PERCENT.get(name)
        lines.append(f"| {name.upper()} | {_fmt(result.reflex_activity.get(name))} | "
                     f"{'–' if paper is None else f'{paper:g}'} |")
    return lines


def _campaign_summary(summary: dict[str, Any]) -> list[str]:
    failed_share = f"{summary['failed']} ({summary['failed_percent']:.0f}%)"
    best = "–" if summary["best_cost"] is None else (
        f"{summary['best_cost']:.3g} (rollout {summary['best_index']})")
    rows = [
        ("Rollouts", str(summary["rollouts"])), ("Failed rollouts", failed_share),
        ("Best cost", best), ("Worst cost (not failed)", _fmt(summary["worst_cost"])),
        ("Mean cost (not failed)", f"{_fmt(summary['mean_cost'])} ± {_fmt(summary['std_cost'])}"),
        ("Median cost (not failed)", _fmt(summary["median_cost"])),
        ("Normalised torque, first rollout", _fmt(summary["torque_first"])),
        ("Normalised torque, last rollout", _fmt(summary["torque_last"])),
        ("Normalised torque, mean",
         f"{_fmt(summary['torque_mean'])} ± {_fmt(summary['torque_std'])}"),
        ("Normalised torque, median", _fmt(summary["torque_median"])),
        ("Failed among the first 15", str(summary["failed_in_first_15"])),
        ("Weighted feedback, median of the first 30", _fmt(summary["feedback_first_30"])),
        ("Weighted feedback, median of the last 30", _fmt(summary["feedback_last_30"])),
    ]
    keys = ("rollouts", "failed", "best_cost", "worst_cost", "mean_cost", "median_cost",
            "torque_first", "torque_last", "torque_mean", "torque_median", "failed_first",
            "feedback_first", "feedback_last")
    lines = ["| Figure | This run | Paper (simulation) |", "|---|---|---|"]
    lines += [f"| {label} | {value} | {PAPER_CAMPAIGN[key]} |"
              for (label, value), key in zip(rows, keys, strict=True)]
    return lines


def _terms_section(best: pd.Series, plots: Any) -> ReportSection:
    lines = ["| Term | Best rollout (weighted) | Paper's simulated optimum |", "|---|---|---|"]
    columns = plots.term_columns(best.to_frame().T)
    for name in plots.TERMS:
        column = columns.get(name)
        value = float(best[column]) if column and pd.notna(best[column]) else None
        lines.append(f"| {name} | {_fmt(value)} | {plots.PAPER_TERMS_AT_OPTIMUM[name]:g} |")
    lines.append(f"| total | {_fmt(float(best['cost']))} | 2.59 |")
    return ReportSection("Cost terms of the best rollout", lines)
