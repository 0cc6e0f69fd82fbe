"""The table of a reflex-ablation sweep (jobs over ``reflexes`` x ``perturbations`` x seeds):
mean ± sd over the seeds and fall rate per reflex set and perturbation, and the distance each
perturbed rollout lost against the undisturbed job at the same seed and other overrides.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pandas as pd

from morti_lab.results.summary import DISTANCE_LOST, PERTURBATION_KEY, UNDISTURBED, JobRow

REFLEX_KEY = "reflexes"
REFLEX_ORDER = ("all", "none", "no_ltd", "no_etd", "no_eto", "no_lto")
PERTURBATION_ORDER = ("none", "push", "step", "rough", "friction", "sensor_dropout")
FIGURES = (
    ("distance_m", "distance_m"),
    ("distance_lost_m", "distance_lost_m"),
    ("cost", "cost"),
    ("footfall_relock_s", "recovery.footfall_relock_s"),
    ("reflex_after_total", "recovery.reflex_after_total"),
)
"""(column of the table, figure of summary.csv) whose mean and sd the table gives."""


def is_ablation(rows: list[JobRow]) -> bool:
    """True when the jobs vary both the reflex set and the perturbation."""
    values = {key: {row.overrides.get(key) for row in rows}
              for key in (REFLEX_KEY, PERTURBATION_KEY)}
    return all(None not in found and len(found) > 1 for found in values.values())


def perturbation_of(row: JobRow) -> str:
    value = row.overrides.get(PERTURBATION_KEY, "none").strip()
    return "none" if value in UNDISTURBED else value


def job_frame(rows: list[JobRow]) -> pd.DataFrame:
    """One record per job: reflexes, perturbation, seed, the figures of :data:`FIGURES`, fell,
    and ``distance_lost_m`` (the undisturbed job's distance minus this one's; 0 undisturbed)."""
    records = []
    for row in rows:
        record: dict[str, Any] = {
            "reflexes": row.overrides.get(REFLEX_KEY, ""),
            "perturbation": perturbation_of(row),
            "seed": row.overrides.get("seed", ""),
            "fell": _fell(row),
            "job": row.job,
        }
        for column, figure in FIGURES:
            record[column] = _number(row.figures.get(figure))
        records.append(record)
    frame = pd.DataFrame.from_records(records)
    if frame.empty:
        return frame
    frame["distance_lost_m"] = [_number(row.figures.get(DISTANCE_LOST)) for row in rows]
    return frame


def ablation_table(frame: pd.DataFrame) -> pd.DataFrame:
    """Per reflex set and perturbation: jobs, fall rate, and mean and sd over the seeds."""
    records = []
    for (reflexes, perturbation), group in _ordered_groups(frame):
        record: dict[str, Any] = {
            "reflexes": reflexes, "perturbation": perturbation, "jobs": len(group),
            "fall_rate": float(group["fell"].mean()),
        }
        for column, _ in FIGURES:
            values = group[column].dropna()
            record[f"{column}_mean"] = float(values.mean()) if len(values) else math.nan
            record[f"{column}_sd"] = float(values.std(ddof=1)) if len(values) > 1 else math.nan
        record["relocked_share"] = float(group["footfall_relock_s"].notna().mean())
        records.append(record)
    return pd.DataFrame.from_records(records)


def printable(table: pd.DataFrame) -> pd.DataFrame:
    """The table with ``mean ± sd`` cells."""
    shown = table[["reflexes", "perturbation", "jobs", "fall_rate"]].copy()
    shown["relocked"] = [f"{share:.0%}" for share in table["relocked_share"]]
    for column, _ in FIGURES:
        shown[column] = [
            f"{m:.3g} ± {s:.2g}" if math.isfinite(m) and math.isfinite(s)
            else (f"{m:.3g}" if math.isfinite(m) else "-")
            for m, s in zip(table[f"{column}_mean"], table[f"{column}_sd"], strict=True)
        ]
    return shown


def findings(table: pd.DataFrame) -> list[str]:
    """Per perturbation: fall rate and distance of every reflex set, and the left-out reflex
    whose removal changes the outcome most against the full set (fall rate first, then
    distance; the sign says whether removing it hurts or helps)."""
    lines = []
    for perturbation in _ordered(table["perturbation"].unique(), PERTURBATION_ORDER):
        rows = table[table["perturbation"] == perturbation].set_index("reflexes")
        if "all" not in rows.index:
            continue
        full = rows.loc["all"]
        parts = [f"every reflex {full['fall_rate']:.0%} falls, {full['distance_m_mean']:.2f} m"]
        left_out = [r for r in rows.index if str(r).startswith("no_")]
        for name in left_out:
            other = rows.loc[name]
            parts.append(f"without {name[3:]} {other['fall_rate']:.0%}, "
                         f"{other['distance_m_mean']:.2f} m")
        if "none" in rows.index:
            none = rows.loc["none"]
            parts.append(f"no reflexes {none['fall_rate']:.0%}, {none['distance_m_mean']:.2f} m")
        line = f"{perturbation}: " + "; ".join(parts)
        if left_out:
            def effect(name: str, full: pd.Series = full, rows: pd.DataFrame = rows) -> tuple:
                other = rows.loc[name]
                return (abs(other["fall_rate"] - full["fall_rate"]),
                        abs(_nan0(other["distance_m_mean"] - full["distance_m_mean"])))

            top = max(left_out, key=effect)
            other = rows.loc[top]
            line += (f". Largest effect: leaving out {top[3:]} (fall rate "
                     f"{100 * (other['fall_rate'] - full['fall_rate']):+.0f} points, distance "
                     f"{other['distance_m_mean'] - full['distance_m_mean']:+.2f} m)")
        lines.append(line)
    return lines


def _ordered_groups(frame: pd.DataFrame) -> list[tuple[tuple[str, str], pd.DataFrame]]:
    groups = dict(tuple(frame.groupby(["reflexes", "perturbation"], sort=False)))
    reflexes = _ordered(frame["reflexes"].unique(), REFLEX_ORDER)
    perturbations = _ordered(frame["perturbation"].unique(), PERTURBATION_ORDER)
    return [((r, p), groups[(r, p)]) for p in perturbations for r in reflexes
            if (r, p) in groups]


def _ordered(values: Any, order: tuple[str, ...]) -> list[str]:
    values = [str(v) for v in values]
    return [v for v in order if v in values] + sorted(v for v in values if v not in order)


def _fell(row: JobRow) -> bool:
    fell = row.figures.get("recovery.fell")
    if isinstance(fell, bool):
        return fell
    return _number(row.figures.get("fell_at_s")) is not None or row.figures.get("failed") is True


def _number(value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        return math.nan
    return float(value)


def _nan0(value: float) -> float:
    return 0.0 if not np.isfinite(value) else float(value)
