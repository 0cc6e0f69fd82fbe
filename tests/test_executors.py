"""Executors: every job ends in exactly one outcome; exceptions, NaN costs, time-outs and dead
workers become failed results with the penalty; process workers run in parallel."""

from __future__ import annotations

import logging
import math
import os
from pathlib import Path

import pytest
import toy_evaluators

from morti_lab import registry
from morti_lab.config import build
from morti_lab.executors import Evaluation, Job
from morti_lab.optimizers import PAPER_SPACE

PENALTY = 100.0
CFG = {
    "task": {"space": PAPER_SPACE},
    "cost": {"terms": {"distance": {"weight": 9.0}, "pitch": {"weight": 1.0}}},
    "params": {"hip_offset": 0.0, "hip_amplitude": 16.0},
}
GOOD = {
    "hip_offset": 0.5,
    "hip_amplitude": 10.0,
    "duty_factor_front": 0.5,
    "duty_factor_hind": 0.5,
    "knee_phase_shift": 0.0,
    "overswing": 0.1,
}
BAD = {**GOOD, "hip_offset": 4.0}
EXECUTORS = ["serial", pytest.param("process", marks=pytest.mark.slow)]


def evaluation(function: str, timeout_s: float | None = None) -> Evaluation:
    return Evaluation(f"{toy_evaluators.__name__}:{function}", CFG, PENALTY, timeout_s)


def executor(name: str, function: str, timeout_s: float | None = None, **options: object):
    plugin = registry.get("executor", name)
    return plugin.factory(
        build(plugin.schema, options, "executor"), evaluation(function, timeout_s)
    )


def jobs(*points: dict) -> list[Job]:
    return [Job(key, point, seed=0) for key, point in enumerate(points)]


@pytest.mark.parametrize("name", EXECUTORS)
def test_map_returns_one_outcome_per_job_in_order(name):
    points = [GOOD, {**GOOD, "hip_offset": -2.0}, {**GOOD, "overswing": -0.3}]
    options = {"workers": 2} if name == "process" else {}
    with executor(name, "quadratic", **options) as pool:
        outcomes = pool.map(jobs(*points))
    assert [o.job.params for o in outcomes] == points
    assert all(not o.result.failed and math.isfinite(o.result.cost) for o in outcomes)
    assert all("/" in o.worker for o in outcomes)


@pytest.mark.parametrize("name", EXECUTORS)
@pytest.mark.parametrize(
    ("function", "reason"), [("raising", "RuntimeError: simulated"), ("nan_cost", "non-finite")]
)
def test_a_rollout_error_gives_a_failed_result_with_the_penalty(name, function, reason):
    options = {"workers": 1} if name == "process" else {}
    with executor(name, function, **options) as pool:
        bad, good = pool.map(jobs(BAD, GOOD))
    assert bad.result.failed and bad.result.cost == PENALTY and reason in bad.result.failure_reason
    assert not good.result.failed


@pytest.mark.parametrize("name", EXECUTORS)
def test_a_rollout_past_its_time_out_fails_and_the_next_runs(name):
    options = {"workers": 1} if name == "process" else {}
    with executor(name, "hanging", timeout_s=0.5, **options) as pool:
        slow, fast = pool.map(jobs(BAD, GOOD))
    assert slow.result.failed and "timed out after 0.5 s" in slow.result.failure_reason
    assert not fast.result.failed


@pytest.mark.slow
def test_a_worker_stuck_where_the_alarm_cannot_reach_is_killed():
    with executor("process", "stubborn", timeout_s=0.5, workers=1) as pool:
        stuck, after = pool.map(jobs(BAD, GOOD))
    assert stuck.result.failed and "worker killed" in stuck.result.failure_reason
    assert not after.result.failed


@pytest.mark.slow
def test_a_dead_worker_is_replaced_and_its_rollout_retried_once(caplog):
    caplog.set_level(logging.WARNING, logger="morti_lab")
    with executor("process", "crashing", workers=2) as pool:
        outcomes = pool.map(jobs(GOOD, BAD, GOOD, GOOD))
        pids = {w.process.pid for w in pool._pool}
    crashed = outcomes[1].result
    assert crashed.failed and crashed.cost == PENALTY
    assert "died twice (exit code 3)" in crashed.failure_reason
    assert [o.result.failed for o in outcomes] == [False, True, False, False]
    assert sum("retrying it once" in r.message for r in caplog.records) == 1
    assert os.getpid() not in pids and len(pids) == 2


@pytest.mark.slow
def test_ray_tasks_on_a_local_instance():
    ray = pytest.importorskip("ray", reason="executor=ray needs the ray extra")
    tests_dir = str(Path(toy_evaluators.__file__).parent)
    ray.init(
        num_cpus=1, include_dashboard=False, runtime_env={"env_vars": {"PYTHONPATH": tests_dir}}
    )
    try:
        with executor("ray", "raising") as pool:
            assert pool.workers == 1
            outcomes = pool.map(jobs(GOOD, BAD, {**GOOD, "overswing": 0.3}))
    finally:
        ray.shutdown()
    assert [o.result.failed for o in outcomes] == [False, True, False]
    assert outcomes[1].result.cost == PENALTY
    assert outcomes[0].result.cost < outcomes[2].result.cost


@pytest.mark.slow
def test_an_idle_worker_killed_from_outside_is_replaced():
    with executor("process", "quadratic", workers=1) as pool:
        victim = pool._pool[0].process
        victim.kill()
        victim.join(5)
        (outcome,) = pool.map(jobs(GOOD))
    assert not outcome.result.failed and pool._pool[0].process.pid != victim.pid
