"""``summary.csv`` of a multirun: one row per job found under the sweep directory.

A row holds the job number and status, one column per overridden key (from the job's
``job.json`` or ``.hydra/overrides.yaml``) and the headline figures of the job's
``campaign.json`` / ``result.json``. Light imports only (it runs inside Hydra callbacks).
"""

from __future__ import annotations

import csv
import json
import math
import os
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

SUMMARY_FILE = "summary.csv"
JOB_FILE = "job.json"
"""Written into each job directory when the job ends: number, status, overrides, return value,
error line and wall time (``job_wall_time_s`` in the summary)."""
RESULT_FILES = ("campaign.json", "result.json")
"""Files whose figures a row carries, in order of precedence."""
NOT_HEADLINE = frozenset({"params", "best_params", "raw_terms", "extra"})
"""Result fields too wide or too wordy for one row of a table."""
FIRST_FIGURES = (
    "best_cost", "cost", "failed", "distance_m", "x_body_m", "normalized_torque", "fell_at_s",
    "n_rollouts", "rollouts", "wall_time_s", "job_wall_time_s",
)
"""Figures shown first, in this order; the others follow in file order."""
RESERVED_COLUMNS = ("job", "status", "return_value", "dir")
PERTURBATION_KEY = "perturbations"
UNDISTURBED = ("none", "[]", "")
"""Values of ``perturbations`` that mean no perturbation."""
DISTANCE_LOST = "recovery.distance_lost_m"
"""The figure a perturbed job gains in a sweep over ``perturbations``: the undisturbed job's
``distance_m`` (same other overrides, the seed among them) minus its own."""
SEED_PREFIX = "seed_"
"""Directory name prefix of a seed's rollout inside a job that rolled out several."""


@dataclass
class JobRow:
    """One job of a sweep: where it ran, how it ended, what it overrode and what it measured."""

    job: int
    status: str
    job_dir: Path
    overrides: dict[str, str] = field(default_factory=dict)
    figures: dict[str, Any] = field(default_factory=dict)
    return_value: float | None = None
    dir_name: str = ""
    """The ``dir`` column: the job directory's name, ``<job dir>/seed_<s>`` for a seed of a job
    that rolled out several (``task.seeds``); empty: the job directory's name."""


def find_job_dirs(sweep_dir: Path) -> list[Path]:
    """Job directories under ``sweep_dir`` (any depth): those with a job file or Hydra's
    ``.hydra/overrides.yaml``, sorted by path."""
    found = {p.parent for p in sweep_dir.rglob(JOB_FILE)}
    found |= {p.parent.parent for p in sweep_dir.rglob(".hydra/overrides.yaml")}
    return sorted(d for d in found if d != sweep_dir)


def collect(sweep_dir: Path) -> list[JobRow]:
    """Every job of the sweep at ``sweep_dir``, ordered by job number; a job that rolled out
    several seeds (``task.seeds``: ``seed_<s>/result.json`` in its directory) gives one row per
    seed, with ``seed`` among its overrides."""
    rows = []
    for index, job_dir in enumerate(find_job_dirs(sweep_dir)):
        rows += seed_rows(read_job(job_dir, index))
    add_distance_lost(rows)
    return sorted(rows, key=lambda row: (row.job, _seed_order(row)))


def add_distance_lost(rows: list[JobRow]) -> None:
    """Give each row of a sweep over ``perturbations`` its :data:`DISTANCE_LOST` (NaN where the
    sweep has no undisturbed job with the same other overrides; 0 for an undisturbed one)."""
    if not any(PERTURBATION_KEY in row.overrides for row in rows):
        return
    keys = [k for k in dict.fromkeys(k for r in rows for k in r.overrides) if k != PERTURBATION_KEY]

    def match(row: JobRow) -> tuple[str, ...]:
        return tuple(row.overrides.get(k, "") for k in keys)

    undisturbed = {match(r): _as_float(r.figures.get("distance_m")) for r in rows
                   if r.overrides.get(PERTURBATION_KEY, "none").strip() in UNDISTURBED}
    for row in rows:
        reference, own = undisturbed.get(match(row)), _as_float(row.figures.get("distance_m"))
        lost = math.nan if reference is None or own is None else reference - own
        row.figures[DISTANCE_LOST] = lost


def seed_rows(row: JobRow) -> list[JobRow]:
    """``row`` itself, or one row per ``seed_<s>/`` of its job directory."""
    found = sorted(
        (int(d.name.removeprefix(SEED_PREFIX)), d)
        for d in row.job_dir.glob(f"{SEED_PREFIX}*")
        if d.name.removeprefix(SEED_PREFIX).isdigit() and (d / "result.json").is_file()
    )
    if not found:
        return [row]
    return [
        JobRow(
            job=row.job, status=row.status, job_dir=row.job_dir,
            overrides={**row.overrides, "seed": str(seed)},
            figures={**headline_figures(seed_dir),
                     **{k: v for k, v in row.figures.items() if k == "job_wall_time_s"}},
            return_value=row.return_value, dir_name=f"{row.job_dir.name}/{seed_dir.name}",
        )
        for seed, seed_dir in found
    ]


def _seed_order(row: JobRow) -> int:
    seed = row.overrides.get("seed", "")
    return int(seed) if seed.lstrip("-").isdigit() else 0


def read_job(job_dir: Path, fallback_number: int = 0) -> JobRow:
    """The row of one job directory; a job without a job file is ``finished`` when it left a
    result file, ``unfinished`` otherwise."""
    figures = headline_figures(job_dir)
    record = _read_json(job_dir / JOB_FILE) or {}
    if _as_float(record.get("wall_time_s")) is not None:
        figures.setdefault("job_wall_time_s", record["wall_time_s"])
    overrides = record.get("overrides")
    if overrides is None:
        overrides = _hydra_overrides(job_dir)
    number = record["num"] if "num" in record else _hydra_job_number(job_dir)
    status = record.get("status") or ("finished" if figures else "unfinished")
    return JobRow(
        job=int(fallback_number if number is None else number),
        status=str(status),
        job_dir=job_dir,
        overrides=parse_overrides(overrides),
        figures=figures,
        return_value=_as_float(record.get("return_value")),
    )


def parse_overrides(lines: Iterable[str]) -> dict[str, str]:
    """``{"key": "value"}`` from override lines, as Hydra parses them (``+``/``~`` prefixes and
    escapes dropped; lists and dicts in override syntax)."""
    from hydra.core.override_parser.overrides_parser import OverridesParser
    from hydra.errors import HydraException

    parser = OverridesParser.create()
    parsed: dict[str, str] = {}
    for line in lines:
        try:
            override = parser.parse_override(str(line))
        except HydraException:
            key, _, text = str(line).partition("=")
            parsed[key.lstrip("+~")] = text
            continue
        value = override.value()
        parsed[override.key_or_group] = (
            value if isinstance(value, str) else override.get_value_element_as_str()
        )
    return parsed


def headline_figures(job_dir: Path) -> dict[str, Any]:
    """Scalar fields of the job's result files, nested mappings flattened to ``key.sub``."""
    figures: dict[str, Any] = {}
    for name in RESULT_FILES:
        for key, value in _flatten(_read_json(job_dir / name) or {}).items():
            figures.setdefault(key, value)
    return figures


def table(rows: list[JobRow]) -> tuple[list[str], list[dict[str, Any]]]:
    """Column names and one record per row: job, status, overrides, figures, return value, dir."""
    override_columns = _unique(key for row in rows for key in row.overrides)
    figure_columns = _ordered_figures(_unique(key for row in rows for key in row.figures))
    override_columns = [c for c in override_columns if c not in RESERVED_COLUMNS]
    figure_columns = [c for c in figure_columns if c not in (*RESERVED_COLUMNS, *override_columns)]
    columns = ["job", "status", *override_columns, *figure_columns, "return_value", "dir"]
    records = []
    for row in rows:
        record: dict[str, Any] = {"job": row.job, "status": row.status}
        record.update({key: row.overrides.get(key, "") for key in override_columns})
        record.update({key: row.figures.get(key, "") for key in figure_columns})
        record["return_value"] = "" if row.return_value is None else row.return_value
        record["dir"] = row.dir_name or row.job_dir.name
        records.append(record)
    return columns, records


def write_summary(sweep_dir: Path, filename: str = SUMMARY_FILE) -> Path | None:
    """Write ``filename`` at ``sweep_dir`` (atomically); ``None`` when the sweep has no jobs."""
    rows = collect(sweep_dir)
    if not rows:
        return None
    columns, records = table(rows)
    target = sweep_dir / filename
    partial = target.with_name(f".{filename}.{os.getpid()}.tmp")
    with partial.open("w", newline="") as stream:
        writer = csv.DictWriter(stream, fieldnames=columns)
        writer.writeheader()
        writer.writerows(records)
    os.replace(partial, target)
    return target


def _flatten(values: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    flat: dict[str, Any] = {}
    for key, value in values.items():
        if key in NOT_HEADLINE:
            continue
        name = f"{prefix}{key}"
        if isinstance(value, Mapping) and not prefix:
            flat.update(_flatten(value, f"{name}."))
        elif value is None or isinstance(value, bool | int | float | str):
            flat[name] = value
    return flat


def _ordered_figures(names: list[str]) -> list[str]:
    first = [n for n in FIRST_FIGURES if n in names]
    return first + [n for n in names if n not in first]


def _unique(items: Iterable[str]) -> list[str]:
    return list(dict.fromkeys(items))


def _read_json(path: Path) -> dict[str, Any] | None:
    try:
        loaded = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    return loaded if isinstance(loaded, dict) else None


def _hydra_overrides(job_dir: Path) -> list[str]:
    """The override lines of ``.hydra/overrides.yaml`` (a YAML list of plain strings)."""
    path = job_dir / ".hydra" / "overrides.yaml"
    if not path.exists():
        return []
    from omegaconf import OmegaConf

    loaded = OmegaConf.load(path)
    return [str(line) for line in loaded] if loaded is not None else []


def _hydra_job_number(job_dir: Path) -> int | None:
    path = job_dir / ".hydra" / "hydra.yaml"
    if not path.exists():
        return None
    from omegaconf import OmegaConf

    number = OmegaConf.select(OmegaConf.load(path), "hydra.job.num", default=None)
    return int(number) if isinstance(number, int) else None


def _as_float(value: Any) -> float | None:
    if isinstance(value, bool) or not isinstance(value, int | float):
        return None
    return float(value) if math.isfinite(value) else None
