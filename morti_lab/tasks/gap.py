"""``task=gap``: what explains the gap between the ideal model and the composed robot's rig
(``robot.rig``, docs/sim2real.md "What explains the gap"). Each non-ideality that is on in the
composed robot is rolled out alone (every other one off) and left out (all but that one), beside
the ideal model (all off) and the twin (all on), each the mean over ``task.seeds``.

A non-ideality's share of a term's gap: alone, (alone − ideal) / (twin − ideal); all but one,
(twin − all but one) / (twin − ideal). gap.csv holds one row per variant, the table is printed.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from morti_lab import registry
from morti_lab.config import ConfigError, RangeError, defaults_from
from morti_lab.results.result import RolloutResult
from morti_lab.robots.rig import non_idealities_on, with_only
from morti_lab.rollout import check_params_file, evaluate, rollout_inputs
from morti_lab.run_spec import RunSpec

GAP_FILE = "gap.csv"
IDEAL, TWIN, ALONE, ALL_BUT_ONE = "ideal", "twin", "alone", "all_but_one"


@dataclass(frozen=True)
@defaults_from("task/gap.yaml")
class GapOptions:
    seeds: tuple[int, ...]  # each variant's terms are the mean over rollouts at these seeds
    params_file: str | None  # a best_params.yaml whose keys override params.*

    def __post_init__(self) -> None:
        if not self.seeds or len(set(self.seeds)) != len(self.seeds):
            raise RangeError("seeds", list(self.seeds), "name distinct seeds, at least one")
        check_params_file(self)


@dataclass(frozen=True)
class Variant:
    """One rig of the table: the twin's non-idealities ``on`` (the rest off)."""

    kind: str  # ideal, twin, alone or all_but_one
    non_ideality: str  # the one alone or left out; "" for the ideal model and the twin
    on: tuple[str, ...]


def variants(names: list[str]) -> list[Variant]:
    """The ideal model, the twin, each of ``names`` alone and all but each."""
    rows = [Variant(IDEAL, "", ()), Variant(TWIN, "", tuple(names))]
    rows += [Variant(ALONE, name, (name,)) for name in names]
    rows += [Variant(ALL_BUT_ONE, name, tuple(n for n in names if n != name)) for name in names]
    return rows


def mean_terms(results: list[RolloutResult]) -> dict[str, float]:
    """Each weighted term's and the cost's mean over the rollouts that walked (NaN: none did)."""
    walked = [r for r in results if not r.failed]
    if not walked:
        return {"cost": math.nan}
    means = {name: float(np.mean([r.terms[name] for r in walked])) for name in walked[0].terms}
    return {"cost": float(np.mean([r.cost for r in walked])), **means}


def share(variant: Variant, value: float, ideal: float, twin: float) -> float:
    """The variant's non-ideality's share of the term's gap (NaN for the ideal model and the
    twin, and where the twin has no gap in that term)."""
    gap = twin - ideal
    if variant.kind not in (ALONE, ALL_BUT_ONE) or not gap or not math.isfinite(value):
        return math.nan
    return (value - ideal) / gap if variant.kind == ALONE else (twin - value) / gap


def gap_rows(measured: list[tuple[Variant, list[RolloutResult]]]) -> list[dict[str, Any]]:
    """gap.csv's rows: each variant's mean terms and, per term, its share of the gap."""
    means = [(variant, mean_terms(results), results) for variant, results in measured]
    ideal = next(m for v, m, _ in means if v.kind == IDEAL)
    twin = next(m for v, m, _ in means if v.kind == TWIN)
    terms = [name for name in twin if name != "cost"]
    rows = []
    for variant, mean, results in means:
        row: dict[str, Any] = {
            "kind": variant.kind, "non_ideality": variant.non_ideality,
            "on": "+".join(variant.on), "walked": sum(not r.failed for r in results),
            "rollouts": len(results), "cost": mean["cost"],
        }
        for name in terms:
            row[f"term_{name}"] = mean.get(name, math.nan)
        for name in terms:
            row[f"share_{name}"] = share(variant, mean.get(name, math.nan),
                                         ideal.get(name, math.nan), twin.get(name, math.nan))
        rows.append(row)
    return rows


def table_lines(rows: list[dict[str, Any]]) -> list[str]:
    """The printed table: each variant's terms, then each non-ideality's shares in percent."""
    terms = [k.removeprefix("term_") for k in rows[0] if k.startswith("term_")]
    label = {IDEAL: "ideal", TWIN: "twin", ALONE: "alone: ", ALL_BUT_ONE: "all but: "}
    width = max(len(label[r["kind"]] + r["non_ideality"]) for r in rows) + 2
    lines = ["weighted terms, mean over the seeds that walked:",
             " " * width + "".join(f"{t:>12}" for t in ["cost", *terms]) + "  walked"]
    for row in rows:
        name = label[row["kind"]] + row["non_ideality"]
        values = [row["cost"], *(row[f"term_{t}"] for t in terms)]
        lines.append(f"{name:<{width}}" + "".join(f"{v:12.3f}" for v in values)
                     + f"  {row['walked']}/{row['rollouts']}")
    lines.append("share of each term's gap (twin − ideal), %: alone | all but one")
    lines.append(" " * width + "".join(f"{t:>16}" for t in terms))
    by_name = {(r["kind"], r["non_ideality"]): r for r in rows}
    for name in [r["non_ideality"] for r in rows if r["kind"] == ALONE]:
        cells = []
        for term in terms:
            alone = by_name[(ALONE, name)][f"share_{term}"]
            left_out = by_name[(ALL_BUT_ONE, name)][f"share_{term}"]
            cells.append(f"{_percent(alone)} | {_percent(left_out)}")
        lines.append(f"{name:<{width}}" + "".join(f"{c:>16}" for c in cells))
    return lines


def _percent(value: float) -> str:
    return "n/a" if not math.isfinite(value) else f"{100 * value:.0f}"


def write_gap(path: Path, rows: list[dict[str, Any]]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="", encoding="utf-8") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)


@registry.register("task", "gap", schema=GapOptions)
def run_gap(spec: RunSpec, cfg: Any, run_dir: Path) -> list[dict[str, Any]]:
    """Roll out every variant at every seed, write gap.csv, print the table; returns the rows."""
    options: GapOptions = spec.task.options
    plain, params = rollout_inputs(cfg, options.params_file)
    robot = plain["robot"]
    rig = robot.get("rig")
    names = non_idealities_on(rig or {})
    if not names:
        raise ConfigError("robot.rig", "all off", "the gap needs a robot with non-idealities "
                                                  "on, e.g. robot=morti_rig")
    measured = []
    for variant in variants(names):
        run = {**plain, "robot": {**robot, "rig": with_only(rig, variant.on)}}
        results = [evaluate(run, params, seed) for seed in options.seeds]
        measured.append((variant, results))
        print(f"{variant.kind} {variant.non_ideality}".rstrip() + ": cost "
              + ", ".join(f"{r.cost:.3f}" for r in results), flush=True)
    rows = gap_rows(measured)
    write_gap(run_dir / GAP_FILE, rows)
    for line in table_lines(rows):
        print(line)
    print(f"gap table: {run_dir / GAP_FILE}")
    return rows
