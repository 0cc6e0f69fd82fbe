"""Figures and tables of a campaign from its ``rollouts.csv`` table: Fig. 5a (cost per rollout,
running and global minimum, failures), Fig. 5b (weighted cost terms), Fig. 6 (normalised torque,
eq. 1) and Table S6 (best parameters beside the paper's) in Markdown.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd

from morti_lab.cpg.params import symbol
from morti_lab.plots.figure import Plotted, pyplot, save_figure

TERMS = ("feedback", "distance", "periodicity", "contact", "pitch")
"""The weighted cost terms of S24 / Table S3; ``rollouts.csv`` holds them as ``term_<name>``."""

PAPER_TERMS_AT_OPTIMUM = {
    "distance": 1.67, "pitch": 0.80, "feedback": 0.13, "contact": 0.03, "periodicity": 0.0,
}
"""Weighted terms the paper reports for its simulated optimum (Results)."""

TABLE_S6 = (
    # (parameter, unit, paper simulation, paper hardware, paper range); labelled by its symbol
    ("hip_offset", "°", 0.0, -0.45, "[-5, 5]°"),
    ("hip_amplitude", "°", 16.0, 15.0, "[5, 20]°"),
    ("knee_amplitude", "°", 30.0, 30.0, "[30]° (fixed)"),
    ("knee_phase_shift", " rad", 0.1, 0.8, "[-0.2π, 0.2π]"),
    ("overswing", " rad", 0.13, 0.11, "[-0.2π, 0.2π]"),
    ("duty_factor_front", "", 0.56, 0.55, "[0.3, 0.6]"),
    ("duty_factor_hind", "", 0.56, 0.55, "[0.3, 0.6]"),
)


def failed_mask(rollouts: pd.DataFrame) -> np.ndarray:
    """Which rows failed; the ``failed`` column may hold booleans, 0/1 or true/false text."""
    column = rollouts["failed"]
    if pd.api.types.is_bool_dtype(column) or pd.api.types.is_numeric_dtype(column):
        return column.fillna(False).astype(bool).to_numpy()
    return column.astype(str).str.strip().str.lower().isin(("true", "1", "yes")).to_numpy()


def succeeded(rollouts: pd.DataFrame) -> pd.DataFrame:
    """Rows of rollouts that did not fail."""
    return rollouts[~failed_mask(rollouts)]


def term_columns(rollouts: pd.DataFrame) -> dict[str, str]:
    """Term name -> its column in ``rollouts`` (``term_<name>``, or plain ``<name>``)."""
    found = {}
    for column in rollouts.columns:
        name = column.removeprefix("term_")
        if name in TERMS and (column.startswith("term_") or name not in found):
            found[name] = column
    return {name: found[name] for name in TERMS if name in found}


def best_row(rollouts: pd.DataFrame) -> pd.Series | None:
    """The rollout with the lowest cost among those that did not fail (None if all failed)."""
    ok = succeeded(rollouts).dropna(subset=["cost"])
    if ok.empty:
        return None
    return ok.loc[ok["cost"].idxmin()]


def reward(rollouts: pd.DataFrame, out_dir: Path) -> Plotted:
    """Fig. 5a: cost J (S24) per rollout, its running minimum, the global minimum (red dot) and
    the failed rollouts (crosses, at the failure penalty)."""
    index = rollouts["index"].to_numpy()
    cost = rollouts["cost"].to_numpy(dtype=float)
    failed = failed_mask(rollouts)
    running_min = pd.Series(cost).cummin().ffill().to_numpy()
    best = best_row(rollouts)
    series = {
        "index": index, "cost": cost, "running_min": running_min,
        "failed_index": index[failed], "failed_cost": cost[failed],
        "best_index": None if best is None else int(best["index"]),
        "best_cost": None if best is None else float(best["cost"]),
    }
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7.0, 3.6))
    ax.plot(index[~failed], cost[~failed], "o-", color="tab:blue", markersize=3, linewidth=0.8,
            label="cost per rollout")
    ax.step(index, running_min, where="post", color="tab:orange", label="current minimum")
    if failed.any():
        ax.plot(index[failed], cost[failed], "x", color="k", label="failed rollout")
        ax.set_yscale("log")
    if best is not None:
        ax.plot([series["best_index"]], [series["best_cost"]], "o", color="red", markersize=8,
                label=f"global minimum {series['best_cost']:.2f} (rollout {series['best_index']})")
    ax.set_xlabel("rollout")
    ax.set_ylabel("cost J")
    ax.legend(fontsize="small", loc="best")
    ax.set_title("Cost over the optimisation (cf. Fig. 5a)")
    return Plotted(save_figure(fig, out_dir, "fig5a_reward"), series)


def reward_terms(rollouts: pd.DataFrame, out_dir: Path) -> Plotted:
    """Fig. 5b: the weighted terms w_j·J_j of the rollouts that did not fail; the paper's values at
    its simulated optimum are drawn as dashed levels."""
    ok = succeeded(rollouts)
    index = ok["index"].to_numpy()
    terms = {name: ok[column].to_numpy(dtype=float)
             for name, column in term_columns(rollouts).items()}
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7.0, 3.6))
    for name, values in terms.items():
        (line,) = ax.plot(index, values, linewidth=1, label=name)
        if name in PAPER_TERMS_AT_OPTIMUM:
            ax.axhline(PAPER_TERMS_AT_OPTIMUM[name], color=line.get_color(), linestyle="--",
                       linewidth=0.8)
    ax.set_xlabel("rollout")
    ax.set_ylabel("weighted term w_j·J_j")
    ax.legend(fontsize="small", ncol=3, title="dashed: paper's simulated optimum",
              title_fontsize="x-small")
    ax.set_title("Cost terms over the optimisation (cf. Fig. 5b)")
    series = {"index": index, "terms": terms}
    return Plotted(save_figure(fig, out_dir, "fig5b_reward_terms"), series)


def normalized_torque(rollouts: pd.DataFrame, out_dir: Path, trend_window: int = 10) -> Plotted:
    """Fig. 6: the normalised torque (eq. 1) of the rollouts that did not fail, with its running
    mean over ``trend_window`` rollouts."""
    ok = succeeded(rollouts).dropna(subset=["normalized_torque"])
    index = ok["index"].to_numpy()
    torque = ok["normalized_torque"].to_numpy(dtype=float)
    trend = pd.Series(torque).rolling(trend_window, min_periods=1).mean().to_numpy()
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7.0, 3.6))
    ax.plot(index, torque, "o", color="tab:blue", markersize=3, label="rollout")
    ax.plot(index, trend, color="tab:orange", label=f"running mean of {trend_window}")
    ax.set_xlabel("rollout")
    ax.set_ylabel("normalised torque (N m s/m)")
    ax.legend(fontsize="small")
    ax.set_title("Normalised torque over the optimisation (cf. Fig. 6)")
    series = {"index": index, "normalized_torque": torque, "trend": trend}
    return Plotted(save_figure(fig, out_dir, "fig6_normalized_torque"), series)


def feedback(rollouts: pd.DataFrame, out_dir: Path, window: int = 30) -> Plotted:
    """The weighted feedback term w·J_feedback (S18) of the rollouts that did not fail, against
    the rollout index, with the median of the first and of the last ``window`` rollouts, the
    feedback of the current minimum (the lowest-cost rollout so far, as Fig. 5a's orange line)
    and the paper's 0.13 at its simulated optimum: whether the neuroelastic activity falls."""
    ok = succeeded(rollouts)
    column = term_columns(rollouts).get("feedback")
    if column is None:
        raise ValueError("the journal has no feedback term column (term_feedback)")
    ok = ok.dropna(subset=[column])
    index = ok["index"].to_numpy()
    values = ok[column].to_numpy(dtype=float)
    first, last = feedback_medians(rollouts, window)
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7.0, 3.6))
    ax.plot(index, values, "o", color="tab:blue", markersize=3, label="rollout")
    incumbent = incumbent_feedback(rollouts, column)
    ax.step(rollouts["index"].to_numpy(), incumbent, where="post", color="tab:green",
            linewidth=1.2, label="feedback of the current minimum")
    spans = ((rollouts["index"].min(), window, first, "first"),
             (rollouts["index"].max() - window + 1, window, last, "last"))
    for start, width, level, which in spans:
        if level is not None:
            ax.hlines(level, start, start + width - 1, color="tab:orange", linewidth=2)
            ax.annotate(f"median of the {which} {width}: {level:.2f}", (start, level),
                        textcoords="offset points", xytext=(0, 6), fontsize="small")
    ax.axhline(PAPER_TERMS_AT_OPTIMUM["feedback"], color="tab:red", linestyle="--",
               linewidth=0.8, label="paper's simulated optimum (0.13)")
    ax.set_xlabel("rollout")
    ax.set_ylabel("weighted feedback term")
    ax.legend(fontsize="small")
    ax.set_title("Neuroelastic activity over the optimisation")
    series = {"index": index, "feedback": values, "first_median": first, "last_median": last,
              "incumbent": incumbent}
    return Plotted(save_figure(fig, out_dir, "feedback_over_rollouts"), series)


def incumbent_feedback(rollouts: pd.DataFrame, column: str) -> np.ndarray:
    """For each journal row, the feedback term of the lowest-cost rollout that did not fail up
    to and including that row (NaN before the first such rollout)."""
    failed = failed_mask(rollouts)
    costs = rollouts["cost"].to_numpy(dtype=float)
    terms = rollouts[column].to_numpy(dtype=float)
    out = np.full(len(rollouts), np.nan)
    best, current = math.inf, math.nan
    for row, (cost, term, bad) in enumerate(zip(costs, terms, failed, strict=True)):
        if not bad and cost < best:
            best, current = cost, term
        out[row] = current
    return out


def feedback_medians(rollouts: pd.DataFrame, window: int = 30
                     ) -> tuple[float | None, float | None]:
    """Median weighted feedback of the first and of the last ``window`` journal rows (the
    failed rows, which have none, are left out)."""
    column = term_columns(rollouts).get("feedback")
    if column is None:
        return None, None
    ordered = rollouts.sort_values("index")
    values = [
        part[~failed_mask(part)][column].to_numpy(dtype=float)
        for part in (ordered.head(window), ordered.tail(window))
    ]
    return _stat(np.median, values[0]), _stat(np.median, values[1])


def table_s6(best: dict[str, float], ranges: dict[str, tuple[float, float]] | None = None) -> str:
    """Table S6 in Markdown: ``best`` parameters beside the paper's simulation and hardware
    results and optimisation ranges (and this run's ranges where ``ranges`` gives them)."""
    ranges = ranges or {}
    header = ["Parameter", "This run", "Paper (simulation)", "Paper (hardware)", "Paper's range"]
    if ranges:
        header.append("This run's range")
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for name, unit, sim, hardware, paper_range in TABLE_S6:
        row = [f"{symbol(name)} (`{name}`)", _value(best.get(name), unit), _value(sim, unit),
               _value(hardware, unit), paper_range]
        if ranges:
            low_high = ranges.get(name)
            row.append("fixed" if low_high is None else
                       f"[{_number(low_high[0])}, {_number(low_high[1])}]{unit}")
        lines.append("| " + " | ".join(row) + " |")
    return "\n".join(lines) + "\n"


def summary(rollouts: pd.DataFrame) -> dict[str, float | int | None]:
    """Campaign figures the paper's Results quote: rollouts, failures, cost statistics and the
    normalised torque at the start, at the end and at the best rollout."""
    ok = succeeded(rollouts)
    cost = ok["cost"].to_numpy(dtype=float)
    torque = ok["normalized_torque"].to_numpy(dtype=float)
    best = best_row(rollouts)
    n_failed = int(len(rollouts) - len(ok))
    return {
        "rollouts": int(len(rollouts)), "failed": n_failed,
        "failed_percent": 100.0 * n_failed / max(len(rollouts), 1),
        "best_index": None if best is None else int(best["index"]),
        "best_cost": None if best is None else float(best["cost"]),
        "worst_cost": _stat(np.max, cost), "mean_cost": _stat(np.mean, cost),
        "std_cost": _stat(np.std, cost), "median_cost": _stat(np.median, cost),
        "torque_first": float(torque[0]) if len(torque) else None,
        "torque_last": float(torque[-1]) if len(torque) else None,
        "torque_best": None if best is None else float(best["normalized_torque"]),
        "torque_mean": _stat(np.mean, torque), "torque_std": _stat(np.std, torque),
        "torque_median": _stat(np.median, torque),
        "failed_in_first_15": int(failed_mask(rollouts.sort_values("index").head(15)).sum()),
        "feedback_first_30": feedback_medians(rollouts)[0],
        "feedback_last_30": feedback_medians(rollouts)[1],
    }


def _stat(fn: object, values: np.ndarray) -> float | None:
    finite = values[np.isfinite(values)]
    return float(fn(finite)) if len(finite) else None


def _number(value: float) -> str:
    if abs(value) > 0 and abs(value / math.pi * 5 - round(value / math.pi * 5)) < 1e-9:
        return f"{value / math.pi:.1f}π"
    return f"{value:.3g}"


def _value(value: float | None, unit: str) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "–"
    return f"{value:.2f}{unit}"


PAPER_OBJECTIVES = {"cost": 2.59, **{f"term_{t}": v for t, v in PAPER_TERMS_AT_OPTIMUM.items()}}
"""Journal columns with a value at the paper's simulated optimum (its best cost, its weighted
terms); the others (normalised torque among them: the paper's is on another scale) have none."""


def pareto(rollouts: pd.DataFrame, objectives: list[str], maximize: list[str],
           out_dir: Path) -> Plotted:
    """The Pareto front of a multi-objective campaign: every rollout that did not fail (grey),
    the non-dominated ones (red, connected); with more than two objectives one panel per pair
    (the front is the one of all objectives). The paper's optimum is marked on the objectives
    of :data:`PAPER_OBJECTIVES` (a point when both axes have a value, a dashed line when one
    has); the figure names the objectives without a paper value."""
    from morti_lab.results.pareto import non_dominated, objective_vector

    records = rollouts.to_dict("records")
    vectors = [objective_vector(r, objectives, maximize) for r in records]
    ok = [i for i, v in enumerate(vectors) if v is not None]
    values = rollouts.iloc[ok][list(objectives)].to_numpy(dtype=float)
    front = non_dominated(np.array([vectors[i] for i in ok])) if ok else np.zeros(0, bool)
    index = rollouts["index"].to_numpy()[ok]
    pairs = [(a, b) for i, a in enumerate(objectives) for b in objectives[i + 1:]]
    paper = {name: PAPER_OBJECTIVES[name] for name in objectives if name in PAPER_OBJECTIVES}
    missing = [name for name in objectives if name not in PAPER_OBJECTIVES]
    plt = pyplot()
    columns = min(3, len(pairs))
    rows = math.ceil(len(pairs) / columns)
    fig, axes = plt.subplots(rows, columns, figsize=(5.0 * columns, 4.2 * rows), squeeze=False)
    for ax, (a, b) in zip(axes.flat, pairs, strict=False):
        x, y = values[:, objectives.index(a)], values[:, objectives.index(b)]
        ax.plot(x, y, "o", color="0.6", markersize=3, label="rollout")
        order = np.argsort(x[front], kind="stable")
        ax.plot(x[front][order], y[front][order], "o-", color="tab:red", markersize=5,
                linewidth=1, label="non-dominated")
        if a in paper and b in paper:
            ax.plot([paper[a]], [paper[b]], "*", color="k", markersize=12,
                    label="paper's simulated optimum")
        elif a in paper:
            ax.axvline(paper[a], color="k", linestyle="--", linewidth=0.8,
                       label=f"paper's optimum: {a} {paper[a]:g}")
        elif b in paper:
            ax.axhline(paper[b], color="k", linestyle="--", linewidth=0.8,
                       label=f"paper's optimum: {b} {paper[b]:g}")
        ax.set_xlabel(_objective_label(a, maximize))
        ax.set_ylabel(_objective_label(b, maximize))
        ax.legend(fontsize="x-small", loc="best")
    for ax in list(axes.flat)[len(pairs):]:
        ax.set_visible(False)
    failed = len(records) - len(ok)
    fig.suptitle(f"Pareto front: {int(front.sum())} non-dominated of {len(ok)} rollouts "
                 f"({failed} failed, not drawn)")
    notes = [_no_paper_value(name) for name in missing]
    if notes:
        fig.text(0.5, 0.005, "; ".join(notes), ha="center", va="bottom", fontsize="small")
    fig.tight_layout(rect=(0, 0.04 if notes else 0, 1, 0.95))
    series = {"objectives": list(objectives), "index": index, "values": values,
              "front_index": index[front], "pairs": pairs, "paper": paper,
              "no_paper_value": missing, "notes": notes}
    return Plotted(save_figure(fig, out_dir, "pareto_front"), series)


def _objective_label(name: str, maximize: list[str]) -> str:
    return f"{name} ({'maximised' if name in maximize else 'minimised'})"


def _no_paper_value(name: str) -> str:
    if name == "normalized_torque":
        return "normalised torque: no paper value on our scale"
    return f"{name}: no paper value"
