""":func:`evaluate`, the rollout every campaign runs: entrainment from standing still, then the
evaluated window (the paper's 10 s + 10 s, ``rollout.*``), scored by the cost of S24 with the
failure rules of S4. It never raises for a failed rollout (a failed result says why).
"""

from __future__ import annotations

import dataclasses
import math
import time
from pathlib import Path
from typing import Any

import numpy as np

from morti_lab import registry
from morti_lab.backends.base import Observation
from morti_lab.config import build
from morti_lab.costs import evaluate_cost, rollout_metrics
from morti_lab.costs.recovery import recovery_metrics
from morti_lab.cpg.params import CpgParams
from morti_lab.executors.base import prepares_with
from morti_lab.executors.timeout import times_stepping_only
from morti_lab.results.result import RolloutResult
from morti_lab.results.trace import Trace
from morti_lab.robots.rig import drawn_rig
from morti_lab.rollout.loop import simulate
from morti_lab.rollout.setup import RolloutSetup, controller_for, initial_phases, setup_for
from morti_lab.run_spec import RunSpec

RESULT_FILE = "result.json"
TRACE_FILE = "trace.csv"


def prepare(cfg: dict[str, Any]) -> None:
    """A worker's warm-up: build and cache the setup :func:`evaluate` will use for ``cfg``, and
    build, reset and call a controller once (on a neutral observation), which loads the
    compiled control tick: its first call takes about 10 to 25 ms, past a real-time backend's
    first deadline. The backend is not stepped."""
    seed = cfg.get("seed")
    setup = setup_for(cfg, seed)
    controller = controller_for(setup, build(CpgParams, dict(cfg.get("params") or {}), "params"))
    controller.reset(seed, initial_phases(setup))
    controller(Observation())


@registry.register("evaluator", "rollout")
@times_stepping_only
@prepares_with(prepare)
def evaluate(cfg: dict[str, Any], params: dict[str, float], seed: int,
             run_dir: Path | None = None, spec: RunSpec | None = None) -> RolloutResult:
    """One rollout of the plain-dict config ``cfg`` with ``params`` overriding ``cfg["params"]``.

    ``spec``: ``cfg`` validated (else validated here, once per cached setup). The durations are
    ``rollout.*``. Exceptions and diverging physics give a failed result with the failure penalty
    and ``failure_reason``. With ``run_dir``, result.json and trace.csv (unless the task says
    ``write_trace: false``) go there. A campaign's rollout time-out covers the stepping loop only
    (not the cached setup).
    """
    randomize = (cfg.get("robot") or {}).get("randomize") or {}
    if randomize.get("spread", 0) > 0:
        return evaluate_draws(cfg, params, seed, run_dir)
    setup = setup_for(cfg, seed, spec)
    result, trace = evaluate_with_trace(cfg, params, seed, setup)
    if run_dir is not None:
        write_run(run_dir, result, trace if _writes_trace(setup.spec) else None)
    return result


def evaluate_draws(cfg: dict[str, Any], params: dict[str, float], seed: int,
                   run_dir: Path | None = None) -> RolloutResult:
    """``robot.randomize``: one rollout at each of its ``draws`` draws of ``robot.rig``
    (:func:`~morti_lab.robots.rig.drawn_rig`, seeded by the rollout seed: a campaign's proposals
    all meet the same draws). The result is the first draw's with the mean cost and weighted
    terms over the draws, each draw's cost and rig in ``extra``; the first draw that fails is
    the result (a gait that falls at one draw fails). The trace written is the first draw's."""
    robot = cfg["robot"]
    options = robot["randomize"]
    results, rigs, first = [], [], None
    for draw in range(int(options["draws"])):
        rig = drawn_rig(robot["rig"], float(options["spread"]), seed, draw)
        run = {**cfg, "robot": {**robot, "rig": rig, "randomize": {**options, "spread": 0.0}}}
        setup = setup_for(run, seed)
        result, trace = evaluate_with_trace(run, params, seed, setup)
        first = first or (result, trace, setup)
        results.append(result)
        rigs.append(rig)
        if result.failed:
            result.extra["draw"] = draw
            first = (result, trace, setup)
            break
    result, trace, setup = first
    if not result.failed:
        result = dataclasses.replace(
            result, cost=float(np.mean([r.cost for r in results])),
            terms={k: float(np.mean([r.terms[k] for r in results])) for k in result.terms})
    result.extra["draw_costs"] = [r.cost for r in results]
    result.extra["draw_rigs"] = rigs
    result.wall_time_s = sum(r.wall_time_s for r in results)
    if run_dir is not None:
        write_run(run_dir, result, trace if _writes_trace(setup.spec) else None)
    return result


def evaluate_with_trace(cfg: dict[str, Any], params: dict[str, float], seed: int,
                        setup: RolloutSetup | None = None) -> tuple[RolloutResult, Trace | None]:
    """:func:`evaluate` without writing: the result and the recorded trace (None when the
    rollout failed before recording)."""
    start = time.perf_counter()
    setup = setup_for(cfg, seed) if setup is None else setup
    merged = {**dict(cfg.get("params") or {}), **params}
    trace: Trace | None = None
    try:
        cpg = build(CpgParams, merged, "params")
        trace, diverged = simulate(setup, controller_for(setup, cpg), seed, cpg.frequency)
        result = score(setup, trace, cpg, diverged, merged)
    except Exception as error:  # a rollout failure must not end a campaign
        result = failed_result(setup, merged, f"{type(error).__name__}: {error}")
    note_health(setup.backend, result)
    result.wall_time_s = time.perf_counter() - start
    result.extra["realtime_factor"] = result.sim_time_s / max(result.wall_time_s, 1e-9)
    return result, trace


def score(setup: RolloutSetup, trace: Trace, cpg: CpgParams, diverged: bool,
          params: dict[str, float]) -> RolloutResult:
    """The cost (S24 and the failure rules) and the reported metrics of a recorded rollout."""
    entrainment = setup.timing.entrainment_s
    breakdown = evaluate_cost(trace, setup.spec.cost, cpg.frequency, entrainment,
                              diverged=diverged)
    end = breakdown.evaluated_s[1] if breakdown.evaluated_s else None
    metrics = rollout_metrics(trace, entrainment_s=entrainment, end_s=end)
    sim_time = float(trace["t"][-1]) if len(trace) else 0.0
    evaluated = (end if end is not None else sim_time) - entrainment
    distance = float(metrics["distance_m"])
    speed = distance / evaluated if evaluated > 0 else math.nan
    return RolloutResult(
        cost=breakdown.cost,
        terms=breakdown.terms,
        raw_terms=breakdown.raw_terms,
        failed=breakdown.failed,
        fell_at_s=breakdown.fell_at_s,
        distance_m=distance,
        x_body_m=float(metrics["x_body_m"]),
        normalized_torque=float(metrics["normalized_torque"]),
        reflex_activity=dict(metrics["reflex_activity"]),
        params=dict(params),
        sim_time_s=sim_time,
        wall_time_s=0.0,
        failure_reason=breakdown.failure_reason,
        extra={"backend": setup.spec.backend.name, "speed_m_s": speed,
               "entrainment_s": entrainment},
        recovery=recovery_metrics(trace, setup.spec.gait.phase_offsets, cpg.frequency,
                                  breakdown.fell_at_s),
    )


def note_health(backend: Any, result: RolloutResult) -> None:
    """A real backend's safety events and loop statistics go into the result; a rollout its
    health stopped failed for that reason (not for a diverged simulation)."""
    events = getattr(backend, "safety_events", None)
    if events:
        result.safety_events = list(events)
    health = getattr(backend, "health", None)
    if health is not None and not health.ok:
        result.failed, result.failure_reason = True, str(health)
    statistics = getattr(backend, "statistics", None)
    if callable(statistics):  # a real backend's loop: tick periods, overruns, lost frames
        result.extra["loop"] = statistics()


def failed_result(setup: RolloutSetup, params: dict[str, float], reason: str) -> RolloutResult:
    """A rollout of ``setup`` that failed before it could be scored."""
    spec = setup.spec
    return RolloutResult.failure(params, spec.cost.failure_penalty, reason,
                                 terms=spec.cost.terms, extra={"backend": spec.backend.name})


def write_run(run_dir: Path, result: RolloutResult, trace: Trace | None) -> None:
    run_dir.mkdir(parents=True, exist_ok=True)
    result.to_json(run_dir / RESULT_FILE)
    if trace is not None:
        trace.to_csv(run_dir / TRACE_FILE)


def _writes_trace(spec: RunSpec) -> bool:
    """Whether the run's task keeps trace.csv (its ``write_trace`` option; tasks without one
    do)."""
    return bool(getattr(spec.task.options, "write_trace", True))
