"""``task=parity``: the same rollout (robot, controller, parameters, seed) on several backends,
side by side: cost and its weighted terms, distance, speed, fall, reflex activity and normalised
torque. Each backend's rollout is :func:`morti_lab.rollout.evaluate`; the table is printed
and written to parity.csv, every rollout's result.json (and trace.csv) to ``<run dir>/<backend>/``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from omegaconf import OmegaConf

from morti_lab import registry
from morti_lab.config import RangeError, compose_option, defaults_from
from morti_lab.results.result import RolloutResult
from morti_lab.rollout import check_params_file, evaluate, released, rollout_inputs
from morti_lab.run_spec import RunSpec

PARITY_FILE = "parity.csv"


@dataclass(frozen=True)
@defaults_from("task/parity.yaml")
class ParityOptions:
    backends: tuple[str, ...]  # backends compared, in column order
    params_file: str | None  # a best_params.yaml whose keys override params.*
    write_trace: bool  # write each backend's trace.csv beside its result.json

    def __post_init__(self) -> None:
        if not self.backends:
            raise RangeError("backends", self.backends, "name at least one backend")
        known = registry.names("backend")
        for name in self.backends:
            if name not in known:
                raise RangeError("backends", self.backends,
                                 f"unknown backend {name!r}; known: {', '.join(known)}")
        check_params_file(self)


def backend_section(cfg: dict[str, Any], name: str) -> dict[str, Any]:
    """The ``backend`` section for ``name``: the run's own where it selected ``name`` (with its
    overrides), else the config node ``backend/<name>`` as Hydra composes it (a file of the
    group or a plugin's ConfigStore node), else the plugin's defaults."""
    if cfg["backend"]["name"] == name:
        return dict(cfg["backend"])
    composed = compose_option("backend", name)
    if composed is not None:
        return composed
    schema = registry.get("backend", name).schema
    return {"name": name, **(OmegaConf.to_container(OmegaConf.structured(schema)) or {})}


def run_backends(cfg: dict[str, Any], backends: tuple[str, ...], params: dict[str, float],
                 seed: int, run_dir: Path | None) -> dict[str, RolloutResult]:
    """One rollout per backend of the plain-dict config ``cfg`` (results by backend name)."""
    results = {}
    for name in backends:
        plain = {**cfg, "backend": backend_section(cfg, name)}
        out = run_dir / name if run_dir is not None else None
        with released():  # one backend open at a time
            results[name] = evaluate(plain, params, seed, out)
    return results


def table_rows(results: dict[str, RolloutResult]) -> list[tuple[str, list[float | str]]]:
    """(label, value per backend) rows: cost, weighted terms, distance, speed, fall, reflex
    activity per reflex, normalised torque, wall time and realtime factor."""
    ordered = list(results.values())
    terms = list(dict.fromkeys(k for r in ordered for k in r.terms))
    reflexes = list(dict.fromkeys(k for r in ordered for k in r.reflex_activity))
    rows: list[tuple[str, list[float | str]]] = [("cost", [r.cost for r in ordered])]
    rows += [(f"term {k}", [r.terms.get(k, math.nan) for r in ordered]) for k in terms]
    rows += [
        ("distance m (in the window)", [r.distance_m for r in ordered]),
        ("x_body m (S19, from the start)", [r.x_body_m for r in ordered]),
        ("speed m/s", [r.extra.get("speed_m_s", math.nan) for r in ordered]),
        ("fell at s", [r.fell_at_s if r.fell_at_s is not None else "no" for r in ordered]),
    ]
    rows += [(f"reflex {k} %", [r.reflex_activity.get(k, math.nan) for r in ordered])
             for k in reflexes]
    rows += [
        ("normalised torque N m s/m", [r.normalized_torque for r in ordered]),
        ("wall s", [r.wall_time_s for r in ordered]),
        ("realtime factor", [r.extra.get("realtime_factor", math.nan) for r in ordered]),
    ]
    return rows


def format_table(backends: list[str], rows: list[tuple[str, list[float | str]]]) -> str:
    """A Markdown table: one row per figure, one column per backend."""
    lines = ["| figure | " + " | ".join(backends) + " |",
             "|---|" + "---:|" * len(backends)]
    for label, values in rows:
        lines.append(f"| {label} | " + " | ".join(_cell(v) for v in values) + " |")
    return "\n".join(lines)


def write_csv(path: Path, backends: list[str], rows: list[tuple[str, list[float | str]]]) -> None:
    lines = ["figure," + ",".join(backends)]
    lines += [f"{label}," + ",".join(str(v) for v in values) for label, values in rows]
    path.write_text("\n".join(lines) + "\n")


@registry.register("task", "parity", schema=ParityOptions)
def run_parity(spec: RunSpec, cfg: Any, run_dir: Path) -> None:
    """The default rollout on each backend of ``task.backends``, printed side by side."""
    options: ParityOptions = spec.task.options
    plain, params = rollout_inputs(cfg, options.params_file)
    results = run_backends(plain, options.backends, params, spec.seed, run_dir)
    backends = list(results)
    rows = table_rows(results)
    run_dir.mkdir(parents=True, exist_ok=True)
    write_csv(run_dir / PARITY_FILE, backends, rows)
    print(format_table(backends, rows))
    for name, result in results.items():
        if result.failed:
            print(f"{name}: FAILED: {result.failure_reason}")


def _cell(value: float | str) -> str:
    if isinstance(value, str):
        return value
    if not math.isfinite(value):
        return "-"
    return f"{value:.3g}" if abs(value) < 1000 else f"{value:.0f}"
