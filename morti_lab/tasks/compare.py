"""``task=compare task.sweep=<dir>``: the table of a finished multirun and, for campaigns, best
cost against rollouts per choice (seeds as a band around their median), with convergence figures
per choice: median best cost, median rollouts to come within ``tolerance`` of the final best,
median wall time. Writes summary.csv, comparison.csv and best_cost_vs_rollouts.png/.pdf there.

Multi-objective campaigns (``task.objectives``) add the hypervolume of each campaign's rollouts
so far against rollouts (hypervolume_vs_rollouts.png/.pdf) and its median final value per
choice, all against one reference point (``task.reference_point``, or one derived from the
sweep: :func:`default_reference`).

Campaigns of the plain cost add their outcomes per choice (outcomes.csv; spread over seeds as
median [min–max]): best cost, falls in all and after the initial random rollouts, the feedback
term's median in the first and last ``block`` rollouts and its change, rollouts until a cost of
``target_cost``, and how many seeds meet each campaign goal (:mod:`morti_lab.results.outcomes`).
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from morti_lab import registry
from morti_lab.config import ConfigError, RangeError, check_choice, check_range, defaults_from
from morti_lab.results import ablation, outcomes, summary
from morti_lab.results.pareto import hypervolume_curve, objective_vector

ROLLOUTS_FILE = "rollouts.csv"
COMPARISON_FILE = "comparison.csv"
OUTCOMES_FILE = "outcomes.csv"
FIGURE_STEM = "best_cost_vs_rollouts"
HYPERVOLUME_STEM = "hypervolume_vs_rollouts"
CONFIG_FILE = "campaign_config.yaml"
REFERENCE_MARGIN = 0.1
"""The default reference point lies this share of each objective's range beyond its worst."""
BANDS = ("minmax", "quartiles")
TABLE_FIGURES = (
    "best_cost", "cost", "failed", "distance_m", "normalized_torque", "wall_time_s",
    "job_wall_time_s",
)
"""Figures the printed table shows beside the overrides (all of them are in summary.csv)."""
ROLLOUT_FIGURES = ("distance_m", "normalized_torque")
"""Rollout figures whose median per choice the comparison adds where the jobs have them."""


@dataclass(frozen=True)
@defaults_from("task/compare.yaml")
class CompareOptions:
    sweep: str  # the multirun's sweep directory: the folder that holds its job folders
    tolerance: float  # converged once the best is within this share of the final best
    band: str  # seeds' spread around the median: minmax or quartiles (25-75 %)
    repeat_keys: tuple[str, ...]  # overrides that repeat a choice (drawn as its band)
    push_trace: bool  # ablation sweeps: re-run a push with and without reflexes, draw it
    reference_point: tuple[float, ...] | None  # hypervolume reference, one per objective
    target_cost: float  # campaigns: rollouts until a cost at or below this (a campaign goal)
    block: int  # campaigns: the feedback median of the first and of the last this many rollouts

    def __post_init__(self) -> None:
        check_range(self, "tolerance", 0.0, 1.0)
        check_range(self, "block", 1)
        check_choice(self, "band", BANDS)
        if self.sweep in ("", "???"):
            raise RangeError("sweep", self.sweep, "missing: set it to a multirun's sweep directory")
        if not Path(self.sweep).is_dir():
            raise RangeError("sweep", self.sweep, "no such directory")
        if not summary.find_job_dirs(Path(self.sweep)):
            raise RangeError("sweep", self.sweep, "holds no Hydra jobs (no */.hydra or job.json)")


@dataclass
class Choice:
    """The jobs of one choice (same overrides apart from the repeat keys)."""

    label: str
    rows: list[summary.JobRow]
    curves: list[np.ndarray | None]
    """Per row: the running minimum of its campaign's cost per rollout (None: no rollouts.csv)."""
    volumes: list[np.ndarray] = dataclasses.field(default_factory=list)
    """Per multi-objective campaign: its hypervolume after each rollout (:func:`hypervolumes`)."""

    @property
    def campaign_curves(self) -> list[np.ndarray]:
        return [curve for curve in self.curves if curve is not None]


def running_best(rollouts_csv: Path) -> np.ndarray:
    """Best cost so far after each rollout, in rollout order (``index`` column where present)."""
    table = pd.read_csv(rollouts_csv)
    if "index" in table:
        table = table.sort_values("index")
    costs = pd.to_numeric(table["cost"], errors="coerce").astype(float)
    return costs.cummin().ffill().to_numpy()


def rollouts_to_converge(curve: np.ndarray, tolerance: float) -> int | None:
    """Rollouts until the running best is within ``tolerance`` (share) of the final best."""
    finite = np.isfinite(curve)
    if not finite.any():
        return None
    final = curve[finite][-1]
    reached = np.nonzero(finite & (curve <= final + tolerance * abs(final)))[0]
    return int(reached[0]) + 1


def group_choices(rows: list[summary.JobRow], repeat_keys: tuple[str, ...]) -> list[Choice]:
    """Jobs grouped by the overrides that differ between jobs, repeat keys left out."""
    keys = [k for k in _override_keys(rows) if k not in repeat_keys and _varies(rows, k)]
    groups: dict[str, list[summary.JobRow]] = {}
    for row in rows:
        label = " ".join(f"{k}={row.overrides.get(k, '')}" for k in keys) or "all jobs"
        groups.setdefault(label, []).append(row)
    return [
        Choice(label, members, [_curve(row) for row in members])
        for label, members in groups.items()
    ]


def convergence(choices: list[Choice], tolerance: float) -> pd.DataFrame:
    """One row per choice: jobs, median best cost, median rollouts to converge, median wall time
    (and medians of :data:`ROLLOUT_FIGURES` for rollout jobs)."""
    records = []
    for choice in choices:
        best = [_best(row, curve) for row, curve in zip(choice.rows, choice.curves, strict=True)]
        steps = [rollouts_to_converge(curve, tolerance) for curve in choice.campaign_curves]
        wall = [_wall_time(row) for row in choice.rows]
        records.append({
            "choice": choice.label,
            "jobs": len(choice.rows),
            "failed_jobs": sum(row.status == "failed" for row in choice.rows),
            "median_best_cost": _median(best),
            f"median_rollouts_to_{round(100 * tolerance)}pct": _median(steps),
            "median_wall_time_s": _median(wall),
            **({"median_hypervolume": _median([float(v[-1]) for v in choice.volumes if len(v)])}
               if choice.volumes else {}),
            **{
                f"median_{name}": _median([_number(row.figures.get(name)) for row in choice.rows])
                for name in ROLLOUT_FIGURES
                if any(name in row.figures for row in choice.rows)
            },
        })
    return pd.DataFrame.from_records(records)


def verdict(table: pd.DataFrame) -> list[str]:
    """Which choice reaches the lowest median best cost, and which converges in fewest rollouts
    (every tied choice is named)."""
    steps = next((c for c in table.columns if c.startswith("median_rollouts_to_")), None)
    lines = []
    for column, what in (("median_best_cost", "lowest median best cost"),
                         (steps, "fewest rollouts to converge"),
                         ("median_hypervolume", "largest median hypervolume")):
        if len(table) < 2 or column not in table or table[column].isna().all():
            continue
        extreme = table[column].max() if column == "median_hypervolume" else table[column].min()
        tied = table.loc[np.isclose(table[column], extreme), "choice"]
        lines.append(f"{what}: {', '.join(tied)} ({extreme:.4g})")
    return lines


def campaign_outcomes(choices: list[Choice], penalty: float, target_cost: float,
                      block: int) -> pd.DataFrame:
    """One row per choice with campaigns of the plain cost: each outcome's spread over its
    seeds (:func:`outcomes.spread`) and how many seeds meet each campaign goal."""
    records = []
    for choice in choices:
        found = [_outcome(row, penalty, target_cost, block) for row in choice.rows]
        found = [o for o in found if o is not None]
        if not found:
            continue
        goals = [o.goals(target_cost) for o in found]
        n = len(found)
        records.append({
            "choice": choice.label,
            "campaigns": n,
            "best_cost": outcomes.spread([o.best_cost for o in found]),
            "falls": outcomes.spread([o.falls for o in found]),
            "falls_after_random": outcomes.spread([o.falls_after_random for o in found]),
            f"falls_in_first_{block}": outcomes.spread([o.falls_in_first_block for o in found]),
            f"feedback_first_{block}": outcomes.spread([o.feedback_first for o in found]),
            f"feedback_last_{block}": outcomes.spread([o.feedback_last for o in found]),
            "feedback_change": outcomes.spread([o.feedback_change for o in found]),
            f"rollouts_to_{target_cost:g}": outcomes.spread([o.rollouts_to_target for o in found]),
            f"best_le_{target_cost:g}": f"{sum(g['best_at_target'] for g in goals)}/{n}",
            f"feedback_at_best_le_{outcomes.MATCHED_FEEDBACK:g}":
                f"{sum(g['matched_at_best'] for g in goals)}/{n}",
            f"feedback_falls_{round(100 * outcomes.FEEDBACK_DROP)}pct":
                f"{sum(g['feedback_falls'] for g in goals)}/{n}",
            "all_three": f"{sum(all(g.values()) for g in goals)}/{n}",
        })
    return pd.DataFrame.from_records(records)


def _outcome(row: summary.JobRow, penalty: float, target_cost: float,
             block: int) -> outcomes.Outcome | None:
    """The outcome of a job's campaign of the plain cost (None: no campaign, or objectives)."""
    import yaml

    path = row.job_dir / CONFIG_FILE
    if not path.is_file() or not (row.job_dir / ROLLOUTS_FILE).is_file() \
            or job_objectives(row) is not None:
        return None
    task = (yaml.safe_load(path.read_text(encoding="utf-8")) or {}).get("task") or {}
    initial_random = int(task.get("initial_random", 0))
    return outcomes.campaign_outcome(row.job_dir / ROLLOUTS_FILE, initial_random, penalty,
                                     target_cost, block)


def walking_best(curve: np.ndarray, penalty: float) -> np.ndarray:
    """A running best with the rollouts before the first that walked (best ≥ ``penalty``, the
    failure penalty) as NaN: they are not drawn, so the penalty does not set the axis."""
    return np.where(curve >= penalty, np.nan, curve)


def plot_best_cost(choices: list[Choice], band: str, out_dir: Path,
                   penalty: float) -> list[Path]:
    """Best cost against rollouts, one median line per choice with its seeds' band, on a log
    axis; while a seed has not yet had a rollout that walked (its best is the failure
    ``penalty``) it is left out of the median and the band."""
    from morti_lab.plots.figure import pyplot, save_figure

    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6.0, 4.0))
    for choice in choices:
        curves = choice.campaign_curves
        if not curves:
            continue
        length = min(len(c) for c in curves)
        stack = np.vstack([walking_best(c[:length], penalty) for c in curves])
        if np.isnan(stack).all():
            continue
        x = np.arange(1, length + 1)
        with warnings.catch_warnings():  # a column where no seed walked yet is all NaN
            warnings.simplefilter("ignore", RuntimeWarning)
            low, high = (
                (np.nanmin(stack, axis=0), np.nanmax(stack, axis=0))
                if band == "minmax"
                else (np.nanquantile(stack, 0.25, axis=0), np.nanquantile(stack, 0.75, axis=0))
            )
            middle = np.nanmedian(stack, axis=0)
        label = f"{choice.label} (n={len(stack)})"
        (line,) = ax.plot(x, middle, drawstyle="steps-post", label=label)
        ax.fill_between(x, low, high, step="post", color=line.get_color(), alpha=0.2, linewidth=0)
    ax.set_yscale("log")
    ax.set_xlabel("rollout")
    ax.set_ylabel(f"best cost so far (log; before a rollout under {penalty:g} walked: not drawn)")
    ax.set_title(f"Best cost against rollouts (median, {band} band across seeds)")
    ax.legend(fontsize="x-small")
    return save_figure(fig, out_dir, FIGURE_STEM)


Objectives = tuple[tuple[str, ...], tuple[str, ...]]
"""A campaign's ``(task.objectives, task.maximize)``."""


def job_objectives(row: summary.JobRow) -> Objectives | None:
    """The objectives of a job's multi-objective campaign (its campaign_config.yaml), or None
    (no campaign, or the plain cost)."""
    import yaml

    path = row.job_dir / CONFIG_FILE
    if not path.is_file() or not (row.job_dir / ROLLOUTS_FILE).is_file():
        return None
    task = (yaml.safe_load(path.read_text(encoding="utf-8")) or {}).get("task") or {}
    objectives = tuple(task.get("objectives") or ("cost",))
    maximize = tuple(task.get("maximize") or ())
    if objectives == ("cost",) and not maximize:
        return None
    return objectives, maximize


def sweep_objectives(sweep: Path, rows: list[summary.JobRow],
                     reference_point: tuple[float, ...] | None = None) -> Objectives | None:
    """The objectives the sweep's multi-objective campaigns share (None: it has none);
    :class:`ConfigError` on ``task.sweep`` when they differ (no common hypervolume), on
    ``task.reference_point`` when it has not one value per objective."""
    found = {o for o in (job_objectives(row) for row in rows) if o is not None}
    if len(found) > 1:
        described = "; ".join(f"objectives={list(o)} maximize={list(m)}" for o, m in sorted(found))
        raise ConfigError("task.sweep", str(sweep), f"its campaigns optimise different objectives "
                          f"({described}): no common hypervolume")
    objectives = found.pop() if found else None
    if objectives is not None and reference_point is not None \
            and len(reference_point) != len(objectives[0]):
        raise ConfigError("task.reference_point", list(reference_point),
                          f"needs one value per objective: {', '.join(objectives[0])}")
    return objectives


def check_compare(spec: Any) -> None:
    """The checks of the sweep's campaigns before anything is written (the command's
    preflight): one set of objectives, a reference point that fits it."""
    options: CompareOptions = spec.task.options
    sweep = Path(options.sweep)
    sweep_objectives(sweep, summary.collect(sweep), options.reference_point)


def job_vectors(row: summary.JobRow, objectives: tuple[str, ...],
                maximize: tuple[str, ...]) -> list[list[float] | None]:
    """The campaign's objective vectors (minimised) in rollout order (None: failed)."""
    table = pd.read_csv(row.job_dir / ROLLOUTS_FILE)
    if "index" in table:
        table = table.sort_values("index")
    return [objective_vector(r, objectives, maximize) for r in table.to_dict("records")]


def default_reference(vectors: list[list[float]]) -> list[float]:
    """The reference point when none is given: per objective (minimised) the worst value of
    every successful rollout of the sweep, moved :data:`REFERENCE_MARGIN` of the objective's
    range beyond it (by 1 where the range is 0), so that every rollout on a front counts."""
    stack = np.asarray(vectors, dtype=float)
    worst, best = stack.max(axis=0), stack.min(axis=0)
    span = np.where(worst > best, worst - best, 1.0)
    return [float(v) for v in worst + REFERENCE_MARGIN * span]


def reference_in_minimised(given: tuple[float, ...] | None, objectives: tuple[str, ...],
                           maximize: tuple[str, ...],
                           vectors: dict[int, list[list[float] | None]]) -> list[float]:
    """The reference point as values to minimise: ``task.reference_point`` (in the objectives'
    own units, a maximised one negated) or :func:`default_reference`."""
    if given is not None:
        return [-float(v) if name in maximize else float(v)
                for name, v in zip(objectives, given, strict=True)]
    found = [v for job in vectors.values() for v in job if v is not None]
    if not found:
        return [0.0] * len(objectives)
    return default_reference(found)


def plot_hypervolume(choices: list[Choice], band: str, out_dir: Path,
                     objectives: tuple[str, ...]) -> list[Path]:
    """Hypervolume of the rollouts so far against rollouts, one median line per choice with
    its seeds' band."""
    from morti_lab.plots.figure import pyplot, save_figure

    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6.0, 4.0))
    for choice in choices:
        if not choice.volumes:
            continue
        length = min(len(v) for v in choice.volumes)
        stack = np.vstack([v[:length] for v in choice.volumes])
        x = np.arange(1, length + 1)
        low, high = (
            (stack.min(axis=0), stack.max(axis=0)) if band == "minmax"
            else (np.quantile(stack, 0.25, axis=0), np.quantile(stack, 0.75, axis=0))
        )
        (line,) = ax.plot(x, np.median(stack, axis=0), drawstyle="steps-post",
                          label=f"{choice.label} (n={len(stack)})")
        ax.fill_between(x, low, high, step="post", color=line.get_color(), alpha=0.2, linewidth=0)
    ax.set_xlabel("rollout")
    ax.set_ylabel("hypervolume of the rollouts so far")
    ax.set_title(f"Hypervolume of {', '.join(objectives)} (median, {band} band across seeds)")
    ax.legend(fontsize="x-small")
    return save_figure(fig, out_dir, HYPERVOLUME_STEM)


def job_table(rows: list[summary.JobRow]) -> pd.DataFrame:
    """The printed table: job, status, the overrides that vary, and the headline figures."""
    columns, records = summary.table(rows)
    frame = pd.DataFrame.from_records(records, columns=columns)
    varying = [k for k in _override_keys(rows) if _varies(rows, k)]
    reflexes = [c for c in columns if c.startswith("reflex_activity.")]
    shown = ["job", "status", *varying, *[c for c in TABLE_FIGURES if c in columns], *reflexes]
    return frame[list(dict.fromkeys(shown))]


@registry.register("task", "compare", schema=CompareOptions, preflight=check_compare)
def run_compare(spec: Any, cfg: Any, run_dir: Path) -> None:
    """Print a multirun's table and convergence per choice; draw best cost against rollouts."""
    options: CompareOptions = spec.task.options
    sweep = Path(options.sweep)
    rows = summary.collect(sweep)
    objectives = sweep_objectives(sweep, rows, options.reference_point)
    vectors: dict[int, list[list[float] | None]] = {}
    reference: list[float] = []
    if objectives is not None:
        vectors = {row.job: job_vectors(row, *objectives) for row in rows
                   if job_objectives(row) == objectives}
        reference = reference_in_minimised(options.reference_point, *objectives, vectors)
    summary.write_summary(sweep)
    choices = group_choices(rows, options.repeat_keys)
    for choice in choices:
        choice.volumes = [hypervolume_curve(vectors[row.job], reference)
                          for row in choice.rows if row.job in vectors]
    table = convergence(choices, options.tolerance)
    with pd.option_context("display.width", 200, "display.max_columns", 40):
        print(job_table(rows).to_string(index=False))
        print()
        print(table.to_string(index=False))
    for line in verdict(table):
        print(line)
    table.to_csv(sweep / COMPARISON_FILE, index=False)
    reached = campaign_outcomes(choices, spec.cost.failure_penalty, options.target_cost,
                                options.block)
    if len(reached):
        print()
        print("campaign outcomes per choice (median [min–max] over seeds; goals met: seeds)")
        with pd.option_context("display.width", 250, "display.max_columns", 40):
            print(reached.to_string(index=False))
        reached.to_csv(sweep / OUTCOMES_FILE, index=False)
    if any(choice.campaign_curves for choice in choices):
        for path in plot_best_cost(choices, options.band, sweep, spec.cost.failure_penalty):
            print(f"wrote {path}")
    if objectives is not None:
        shown = [-r if name in objectives[1] else r for name, r in zip(objectives[0], reference,
                                                                        strict=True)]
        print("hypervolume of " + ", ".join(objectives[0]) + " against the reference point "
              + ", ".join(f"{name}={r:.6g}" for name, r in zip(objectives[0], shown, strict=True)))
        for path in plot_hypervolume(choices, options.band, sweep, objectives[0]):
            print(f"wrote {path}")
    if ablation.is_ablation(rows):
        report_ablation(rows, sweep, options.push_trace)


ABLATION_FILE = "ablation.csv"
ABLATION_JOBS_FILE = "ablation_jobs.csv"


def report_ablation(rows: list[summary.JobRow], sweep: Path, push_trace: bool) -> None:
    """A reflex-ablation sweep: mean ± sd and fall rate per reflex set and perturbation, the
    findings, ablation.csv, ablation_jobs.csv, the strip/box figure and the push traces."""
    from morti_lab.plots.ablation import plot_ablation, plot_push_traces

    frame = ablation.job_frame(rows)
    table = ablation.ablation_table(frame)
    print()
    print("reflex ablation (mean ± sd over seeds; distance lost against the undisturbed job "
          "at the same seed)")
    with pd.option_context("display.width", 250, "display.max_columns", 40):
        print(ablation.printable(table).to_string(index=False))
    for line in ablation.findings(table):
        print(line)
    table.to_csv(sweep / ABLATION_FILE, index=False)
    frame.to_csv(sweep / ABLATION_JOBS_FILE, index=False)
    paths = plot_ablation(frame, sweep).paths
    traces = push_traces(rows) if push_trace else {}
    if len(traces) == 2:
        paths += plot_push_traces(traces, sweep).paths
    for path in paths:
        print(f"wrote {path}")


def push_traces(rows: list[summary.JobRow]) -> dict[str, Any]:
    """The traces of the push job with the lowest seed, with every reflex and with none,
    re-run from the jobs' own configs (``.hydra/config.yaml``); empty when either is missing."""
    from omegaconf import OmegaConf

    from morti_lab.config import build
    from morti_lab.cpg.params import CpgParams
    from morti_lab.rollout import controller_for, released, rollout_inputs, setup_for, simulate
    from morti_lab.run_spec import upgrade_stored

    pushed = [r for r in rows if ablation.perturbation_of(r) == "push"
              and (r.job_dir / ".hydra" / "config.yaml").exists()]
    traces: dict[str, Any] = {}
    for reflexes, label in (("all", "every reflex"), ("none", "no reflexes")):
        candidates = sorted((r for r in pushed if r.overrides.get("reflexes") == reflexes),
                            key=lambda r: str(r.overrides.get("seed", "")))
        if not candidates:
            return {}
        cfg = OmegaConf.load(candidates[0].job_dir / ".hydra" / "config.yaml")
        plain, params = rollout_inputs(cfg, None)
        plain = upgrade_stored(plain)
        seed = int(candidates[0].overrides.get("seed", plain["seed"]))  # a job's task.seeds too
        with released():  # one job's backend open at a time
            setup = setup_for(plain, seed)
            cpg = build(CpgParams, params, "params")
            traces[label] = simulate(setup, controller_for(setup, cpg), seed, cpg.frequency)[0]
    return traces


def _curve(row: summary.JobRow) -> np.ndarray | None:
    path = row.job_dir / ROLLOUTS_FILE
    return running_best(path) if path.exists() else None


def _best(row: summary.JobRow, curve: np.ndarray | None) -> float | None:
    for key in ("best_cost", "cost"):
        value = _number(row.figures.get(key))
        if value is not None:
            return value
    if curve is not None and np.isfinite(curve).any():
        return float(curve[np.isfinite(curve)][-1])
    return row.return_value


def _wall_time(row: summary.JobRow) -> float | None:
    for key in ("wall_time_s", "job_wall_time_s"):
        value = _number(row.figures.get(key))
        if value is not None:
            return value
    return None


def _median(values: list[Any]) -> float:
    numbers = [v for v in values if v is not None and math.isfinite(v)]
    return float(np.median(numbers)) if numbers else math.nan


def _number(value: Any) -> float | None:
    if isinstance(value, bool) or not isinstance(value, int | float):
        return None
    return float(value) if math.isfinite(value) else None


def _override_keys(rows: list[summary.JobRow]) -> list[str]:
    return list(dict.fromkeys(key for row in rows for key in row.overrides))


def _varies(rows: list[summary.JobRow], key: str) -> bool:
    return len({row.overrides.get(key) for row in rows}) > 1
