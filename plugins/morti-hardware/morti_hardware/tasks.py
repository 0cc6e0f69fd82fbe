"""``task=hardware_validation`` and ``task=sim2real`` (paper III-F, Fig. 5).

hardware_validation: the paper's protocol on ``backend=hardware``. For each of ``task.sets``
parameter sets, drawn uniformly within ±``task.variation`` of the optimum (``task.params_file``,
a campaign's best_params.yaml): entrain in the air, lower onto the treadmill (an operator prompt
on the robot, automatic in the emulator), run ``task.run_s``, and score, with the simulation's
cost, the first ``rollout.evaluation_s`` window at least ``rollout.entrainment_s`` after
touchdown in which the gait is stable. x_body counts from ``rollout.entrainment_s`` before the
window, so the distance term spans what it spans in simulation. Each set is journalled in
validation.csv as it finishes (a resume continues the journal) and writes result.json and
trace.csv into ``set_<i>/``: targets for ``task=calibrate``.

sim2real: the weighted cost terms of a campaign's best rollout beside the validation's mean ± sd,
with the gap in percent, as sim2real.md and a Fig. 5-style figure (sim2real.png, .pdf). The
simulation side may be a validation too (its sets' mean: e.g. the emulated ideal model against
the emulated twin, ``robot=morti_rig``).
"""

from __future__ import annotations

import dataclasses
import json
import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from morti_hardware import _core
from morti_hardware.task_options import (
    SIM2REAL_FIGURE,
    SIM2REAL_FILE,
    VALIDATION_FILE,
    Sim2RealOptions,
    ValidationOptions,
)

SETS_FILE = "validation_sets.yaml"
SUMMARY_FILE = "validation.json"
RUN_PREFIX = "set_"
VARIED = ("hip_offset", "hip_amplitude", "knee_phase_shift", "overswing", "duty_factor_front",
          "duty_factor_hind")
"""Parameters varied without a params_file: the six the paper optimised (III-E)."""
SMALLEST_FOR_A_GAP = 0.01
"""A weighted term below this in simulation gets no gap in percent."""
EXTRA_COLUMNS = ("window_start_s", "stable", "overruns", "tick_p99_ms", "lost_frames")
PAPER_HARDWARE = {"distance": (2.13, 0.36), "pitch": (0.85, 0.22), "feedback": (0.43, 0.06),
                  "periodicity": (0.15, 0.33), "contact": (0.12, 0.09)}
"""The paper's hardware terms, mean and sd (Results, Fig. 5b)."""
PAPER_SIMULATION = {"distance": 1.67, "pitch": 0.80, "feedback": 0.13, "contact": 0.03,
                    "periodicity": 0.0}


# -- hardware_validation ---------------------------------------------------------------------

def parameter_sets(optimum: dict[str, float], varied: list[str], count: int, variation: float,
                   seed: int) -> list[dict[str, float]]:
    """``count`` sets, each varied parameter uniform in optimum·(1 ± variation)."""
    rng = np.random.default_rng((seed, 13))
    sets = []
    for _ in range(count):
        params = dict(optimum)
        for name in varied:
            params[name] = float(optimum[name] * (1.0 + rng.uniform(-variation, variation)))
        sets.append(params)
    return sets


def stable_start(t: np.ndarray, x: np.ndarray, ground_s: float, settle_s: float,
                 window_s: float, tolerance: float, cycle_s: float, end_s: float
                 ) -> tuple[float, bool]:
    """The first cycle-aligned time, ``settle_s`` or more after touchdown, at which the forward
    speeds of the two cycles before differ by at most ``tolerance`` (a share): the start of the
    evaluated window, and whether it is stable (else the latest window that fits)."""
    earliest = ground_s + settle_s
    latest = end_s - window_s
    start = earliest
    while start <= latest + 1e-9:
        if start - 2.0 * cycle_s >= ground_s:
            a, b, c = np.interp([start - 2.0 * cycle_s, start - cycle_s, start], t, x)
            first, second = (b - a) / cycle_s, (c - b) / cycle_s
            if first > 0 and second > 0 and abs(first - second) <= tolerance * max(first, second):
                return float(start), True
        start += cycle_s
    return float(max(latest, earliest)), False


def run_validation(spec: Any, cfg: Any, run_dir: Path) -> float:
    """The validation protocol for ``task.sets`` sets; returns the mean cost."""
    options: ValidationOptions = spec.task.options
    plain, params = _core.rollout_inputs(cfg, options.params_file)
    if options.resume:
        run_dir = Path(options.resume)
        plain["task"]["resume"] = None
    elif (run_dir / VALIDATION_FILE).exists():
        raise _core.ConfigError("hydra.run.dir", str(run_dir), "already holds a validation; "
                                f"continue it with task.resume={run_dir} or choose another")
    run_dir.mkdir(parents=True, exist_ok=True)
    sets_file = run_dir / SETS_FILE
    if sets_file.is_file():
        sets = yaml.safe_load(sets_file.read_text())["sets"]
    else:
        varied = list(_core.load_params_file(options.params_file)) if options.params_file \
            else list(VARIED)
        sets = parameter_sets(params, varied, options.sets, options.variation, spec.seed)
        (run_dir / _core.CONFIG_FILE).write_text(yaml.safe_dump(plain, sort_keys=False))
        sets_file.write_text(yaml.safe_dump({"optimum": params, "varied": varied, "sets": sets},
                                            sort_keys=False))
    names = list(sets[0])
    reflexes = _core.recorded_reflex_names(spec.reflexes)
    columns = [*_core.journal_columns(names, list(spec.cost.terms), reflexes), *EXTRA_COLUMNS]
    journal = _core.Journal(run_dir / VALIDATION_FILE, columns)
    try:
        for index in range(len(journal), len(sets)):
            result = validate_one(plain, sets[index], spec.seed + index,
                                  run_dir / f"{RUN_PREFIX}{index:03d}", options)
            stats = result.extra.get("loop", {})
            row = _core.outcome_row(result, sets[index], _core.worker_name(),
                                    result.wall_time_s)
            row.update(window_start_s=result.extra.get("window_start_s"),
                       stable=float(bool(result.extra.get("stable"))),
                       overruns=stats.get("overruns"), tick_p99_ms=stats.get("tick_p99_ms"),
                       lost_frames=stats.get("lost_frames"))
            journal.append(row)
            fault = f"  ({result.failure_reason})" if result.failed else ""
            print(f"set {index}: cost {result.cost:.4g}, x_body {result.x_body_m:.3f} m{fault}")
            if result.extra.get("estopped"):
                print("e-stopped: resume with task.resume=" + str(run_dir))
                break
        rows = journal.rows
    except KeyboardInterrupt:  # Ctrl-C: the backend switched the motors off before raising
        print(f"interrupted: the set in progress is not journalled; resume with "
              f"task.resume={run_dir}")
        raise SystemExit(130) from None
    finally:
        journal.close()
        _core.clear_cache()
    return _summarise(run_dir, rows, list(spec.cost.terms))


def protocol(backend: Any, options: ValidationOptions) -> tuple[Any, ...]:
    """The validation's phases on the core's rollout loop: ``air`` (entrainment held up),
    ``lowering`` (the stand lowers the robot; an e-stop when it is not on the belt within
    ``task.lowering_wait_s``), ``run`` (``task.run_s`` on the belt)."""
    dt = backend.control_dt
    air, wait, run = (int(round(s / dt)) for s in (options.air_s, options.lowering_wait_s,
                                                     options.run_s))

    def not_lowered(backend: Any) -> None:
        backend.request_estop(f"not lowered within {options.lowering_wait_s:g} s")

    return (_core.Phase("air", air),
            _core.Phase("lowering", wait, enter=lambda backend: backend.lower(),
                        until=lambda: backend.on_ground, missed=not_lowered),
            _core.Phase("run", run))


def validate_one(plain: dict[str, Any], params: dict[str, float], seed: int, run_dir: Path,
                 options: ValidationOptions) -> Any:
    """One set: air, lowering, the run on the belt (the core's loop, its fall check
    included), the stable window scored."""
    started = time.perf_counter()
    setup = _core.setup_for(plain, seed)
    backend = setup.backend
    merged = {**dict(plain.get("params") or {}), **params}
    trace = None
    try:
        cpg = _core.build(_core.CpgParams, merged, "params")
        backend.start = "air"
        trace, stopped = _core.simulate(setup, _core.controller_for(setup, cpg), seed,
                                        cpg.frequency, phases=protocol(backend, options))
        ground_s = trace.meta["phases"].get("run") if backend.on_ground else None
        cycle = 1.0 / cpg.frequency
        settle, window_s = setup.spec.rollout.entrainment_s, setup.spec.rollout.evaluation_s
        end = float(trace["t"][-1]) if len(trace) else 0.0
        if ground_s is None or stopped or end < ground_s + settle + window_s:
            start, stable = (ground_s or 0.0) + settle, False
        else:
            start, stable = stable_start(trace["t"], trace["x"], ground_s, settle, window_s,
                                         options.stable_tolerance, cycle, end)
        trace.meta["x_start"] = float(np.interp(max(start - settle, ground_s or 0.0),
                                                trace["t"], trace["x"])) if len(trace) else 0.0
        trace.meta["entrainment_s"] = start
        window = trace.window(0.0, start + window_s)
        rollout = dataclasses.replace(setup.spec.rollout, entrainment_s=start)
        timed = dataclasses.replace(setup, spec=dataclasses.replace(setup.spec, rollout=rollout))
        result = _core.score(timed, window, cpg, stopped, merged)
        result.extra.update(window_start_s=start, stable=stable, on_ground_s=ground_s)
    except Exception as error:  # a set that fails is journalled as failed
        result = _core.failed_result(setup, merged, f"{type(error).__name__}: {error}")
    _core.note_health(backend, result)
    result.extra["estopped"] = backend.health.state == "estopped"
    result.wall_time_s = time.perf_counter() - started
    _core.write_run(run_dir, result, trace if options.write_trace else None)
    return result


def _summarise(run_dir: Path, rows: list[dict[str, Any]], terms: list[str]) -> float:
    ok = [row for row in rows if not row["failed"]]
    costs = [row["cost"] for row in rows]
    summary = {
        "sets": len(rows),
        "failed": len(rows) - len(ok),
        "cost_mean": _mean([row["cost"] for row in ok]),
        "cost_sd": _sd([row["cost"] for row in ok]),
        "terms": {t: {"mean": _mean([row[f"term_{t}"] for row in ok]),
                      "sd": _sd([row[f"term_{t}"] for row in ok])} for t in terms},
    }
    (run_dir / SUMMARY_FILE).write_text(json.dumps(_safe(summary), indent=2) + "\n")
    print(f"validation: {len(ok)} of {len(rows)} sets ok, cost {summary['cost_mean']:.4g} "
          f"± {summary['cost_sd']:.3g}")
    return float(np.mean(costs)) if costs else math.nan


def _mean(values: list[float]) -> float:
    return float(np.mean(values)) if values else math.nan


def _sd(values: list[float]) -> float:
    return float(np.std(values, ddof=1)) if len(values) > 1 else math.nan


def _safe(value: Any) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _safe(v) for k, v in value.items()}
    return value


# -- sim2real --------------------------------------------------------------------------------

@dataclass
class TermRow:
    term: str
    simulation: float
    hardware_mean: float
    hardware_sd: float
    hardware_values: list[float]

    @property
    def gap_percent(self) -> float:
        """(hardware − simulation) / simulation in %; NaN where the simulated term is below
        :data:`SMALLEST_FOR_A_GAP` (a share of almost nothing says nothing)."""
        if abs(self.simulation) < SMALLEST_FOR_A_GAP or not math.isfinite(self.hardware_mean):
            return math.nan
        return 100.0 * (self.hardware_mean - self.simulation) / abs(self.simulation)


def sim_journal(sim_dir: Path) -> Path:
    """The simulation side's journal: a campaign's rollouts.csv, else a validation's."""
    campaign = sim_dir / _core.JOURNAL_FILE
    return campaign if campaign.is_file() else sim_dir / VALIDATION_FILE


def sim2real_rows(sim_dir: Path, real_dir: Path) -> list[TermRow]:
    """One row per cost term and the total: the campaign's best rollout (or a validation's
    mean) against the hardware sets that did not fail. :class:`ValueError` when either side has
    no usable row."""
    journal = sim_journal(sim_dir)
    sim_rows = [r for r in _core.read_rows(journal) if not r["failed"]]
    real_rows = [r for r in _core.read_rows(real_dir / VALIDATION_FILE) if not r["failed"]]
    if not sim_rows:
        raise ValueError(f"{journal}: no rollout that did not fail")
    if not real_rows:
        raise ValueError(f"{real_dir / VALIDATION_FILE}: no set that did not fail")
    if journal.name == VALIDATION_FILE:
        columns = [c for c in sim_rows[0] if c.startswith("term_") or c == "cost"]
        simulated = {c: _mean([float(r[c]) for r in sim_rows]) for c in columns}
    else:
        simulated = min(sim_rows, key=lambda r: r["cost"])
    terms = [c.removeprefix("term_") for c in simulated if c.startswith("term_")]
    rows = []
    for term, column in [*((t, f"term_{t}") for t in terms), ("total", "cost")]:
        values = [float(r[column]) for r in real_rows if column in r]
        rows.append(TermRow(term, float(simulated[column]), _mean(values), _sd(values), values))
    return rows


def failed_sets(real_dir: Path) -> list[str]:
    """Why each failed set of a validation failed, in set order."""
    return [f"set {r['index']}: {r['failure_reason']}"
            for r in _core.read_rows(real_dir / VALIDATION_FILE) if r["failed"]]


def sim2real_table(rows: list[TermRow], sim_dir: Path, real_dir: Path, count: int,
                   failed: list[str] | None = None) -> str:
    lines = [
        "# Simulation to hardware",
        "",
        f"Simulation: {_simulation_side(sim_dir)}. Hardware: the {count} sets of "
        f"`{real_dir}` that did not fail (mean ± sd). Weighted cost terms (S24); gap = "
        f"(hardware − simulation) / simulation (n/a below {SMALLEST_FOR_A_GAP:g} in "
        "simulation).",
        "",
        "| term | simulation | hardware | gap | paper: simulation | paper: hardware |",
        "| --- | ---: | ---: | ---: | ---: | ---: |",
    ]
    for row in rows:
        gap = "n/a" if not math.isfinite(row.gap_percent) else f"{row.gap_percent:+.0f} %"
        sd = "" if not math.isfinite(row.hardware_sd) else f" ± {row.hardware_sd:.2f}"
        paper_sim = PAPER_SIMULATION.get(row.term, 2.59 if row.term == "total" else None)
        paper_hw = PAPER_HARDWARE.get(row.term, (4.96, 0.38) if row.term == "total" else None)
        lines.append(
            f"| {row.term} | {row.simulation:.3f} | {row.hardware_mean:.3f}{sd} | {gap} | "
            f"{'' if paper_sim is None else f'{paper_sim:.2f}'} | "
            f"{'' if paper_hw is None else f'{paper_hw[0]:.2f} ± {paper_hw[1]:.2f}'} |")
    if failed:
        lines += ["", f"Failed sets ({len(failed)}, not in the hardware column):", "",
                  *(f"- {reason}" for reason in failed)]
    return "\n".join(lines) + "\n"


def _simulation_side(sim_dir: Path) -> str:
    if sim_journal(sim_dir).name == VALIDATION_FILE:
        return f"the mean of the sets of `{sim_dir}` that did not fail"
    return f"the best rollout of `{sim_dir}`"


def sim2real_figure(rows: list[TermRow], sim_dir: Path, out_dir: Path) -> list[Path]:
    """Fig. 5-style: left, the campaign's cost per rollout with its running minimum and the
    hardware sets' costs beside it; right, each term in simulation (bar) and on hardware (dots,
    mean ± sd)."""
    from morti_lab.plots.figure import pyplot, save_figure

    plt = pyplot()
    journal = _core.read_rows(sim_journal(sim_dir))
    costs = np.array([r["cost"] for r in journal], dtype=float)
    failed = np.array([bool(r["failed"]) for r in journal])
    fig, (left, right) = plt.subplots(1, 2, figsize=(10, 3.8), width_ratios=(1.4, 1))
    index = np.arange(len(costs))
    total = rows[-1]
    ok = costs[~failed]
    top = 1.15 * max(float(np.percentile(ok, 90)) if len(ok) else 1.0,
                     max(total.hardware_values, default=0.0))
    left.plot(index[~failed], costs[~failed], ".", color="tab:blue", label="simulation")
    left.plot(index[failed], np.minimum(costs[failed], top), "x", color="0.5",
              label="failed (at the top)")
    if sim_journal(sim_dir).name != VALIDATION_FILE:  # a campaign: its search and optimum
        left.plot(index, np.minimum.accumulate(costs), color="tab:orange",
                  label="running minimum")
        best = int(np.argmin(costs))
        left.plot([best], [costs[best]], "o", color="red", label="optimum")
    beside = np.full(len(total.hardware_values), len(costs) + max(3, len(costs) // 30))
    left.plot(beside, total.hardware_values, "o", mfc="none", color="black",
              label="hardware sets")
    left.set(xlabel="rollout", ylabel="cost J (S24)", ylim=(0, top))
    left.legend(fontsize=7)
    terms = rows[:-1]
    x = np.arange(len(terms))
    right.bar(x, [r.simulation for r in terms], color="tab:blue", alpha=0.6, label="simulation")
    for i, row in enumerate(terms):
        right.plot(np.full(len(row.hardware_values), i + 0.15), row.hardware_values, ".",
                   color="black", alpha=0.5)
    right.errorbar(x + 0.3, [r.hardware_mean for r in terms],
                   yerr=[0 if not math.isfinite(r.hardware_sd) else r.hardware_sd for r in terms],
                   fmt="o", color="black", capsize=3, label="hardware mean ± sd")
    right.set_xticks(x, [r.term for r in terms], rotation=30)
    right.set(ylabel="weighted term")
    right.legend(fontsize=7)
    fig.tight_layout()
    return save_figure(fig, out_dir, SIM2REAL_FIGURE)


def run_sim2real(spec: Any, cfg: Any, run_dir: Path) -> None:
    """The reward terms side by side: sim2real.md and sim2real.png/.pdf in the run directory."""
    options: Sim2RealOptions = spec.task.options
    sim_dir, real_dir = Path(options.sim), Path(options.real)
    try:
        rows = sim2real_rows(sim_dir, real_dir)
    except ValueError as error:
        raise _core.FileError(str(error).split(":")[0], str(error).split(": ", 1)[-1]) from None
    run_dir.mkdir(parents=True, exist_ok=True)
    table = sim2real_table(rows, sim_dir, real_dir, len(rows[-1].hardware_values),
                           failed_sets(real_dir))
    (run_dir / SIM2REAL_FILE).write_text(table)
    print(table, end="")
    try:
        sim2real_figure(rows, sim_dir, run_dir)
    except ImportError as error:
        print(f"no figure ({error}): pip install 'morti-hardware[plots]'")
