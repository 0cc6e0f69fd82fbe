"""Executors: every job ends in exactly one outcome; exceptions, NaN costs, time-outs and dead
workers become failed results with the penalty; process workers run in parallel."""

from __future__ import annotations

import logging
import math
import os
import time

import pytest
import toy_evaluators
from conftest import require
from hydra import compose, initialize_config_module
from omegaconf import OmegaConf

from morti_lab import registry
from morti_lab.config import build
from morti_lab.executors import Evaluation, Job
from morti_lab.executors.base import evaluator_of
from morti_lab.executors.process import ProcessOptions
from morti_lab.executors.serial import SerialExecutor
from morti_lab.tasks.campaign import CampaignOptions

PENALTY = 100.0
CFG = {
    "task": {"space": CampaignOptions().space},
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
    return Evaluation(getattr(toy_evaluators, function), CFG, PENALTY, timeout_s)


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
@pytest.mark.slow
def test_a_rollout_past_its_time_out_fails_and_the_next_runs(name):
    options = {"workers": 1} if name == "process" else {}
    with executor(name, "hanging", timeout_s=0.5, **options) as pool:
        slow, fast = pool.map(jobs(BAD, GOOD))
    assert slow.result.failed and slow.result.failure_reason == "timed out after 0.5 s"
    assert slow.result.cost == PENALTY and fast.result.cost < PENALTY
    assert not fast.result.failed


@pytest.mark.slow
def test_a_time_out_shorter_than_the_setup_interrupts_only_the_stepping(monkeypatch):
    monkeypatch.setattr(toy_evaluators, "_set_up", [])
    with executor("serial", "slow_setup", timeout_s=0.1) as pool:
        first, slow, after = pool.map(jobs(GOOD, BAD, GOOD))
    assert first.wall_time_s > toy_evaluators.SETUP_S > 0.1
    assert not first.result.failed and first.result.cost == after.result.cost
    assert slow.result.failed and slow.result.cost == PENALTY
    assert slow.result.failure_reason == "timed out after 0.1 s"
    assert not after.result.failed


@pytest.mark.slow
def test_a_worker_whose_rollout_timed_out_is_replaced():
    with executor("process", "slow_setup", timeout_s=0.1, workers=1) as pool:
        first, slow, after = pool.map(jobs(GOOD, BAD, GOOD))
    assert first.wall_time_s > 0.1 and not first.result.failed
    assert slow.result.failure_reason == "timed out after 0.1 s" and slow.replace_worker
    assert slow.result.cost == PENALTY
    assert not after.result.failed and after.worker != first.worker
    assert after.wall_time_s > toy_evaluators.SETUP_S  # a fresh process sets up again


@pytest.mark.slow
def test_a_worker_whose_evaluator_raised_is_replaced_and_a_good_one_kept():
    with executor("process", "raising", workers=1) as pool:
        good, bad, after = pool.map(jobs(GOOD, BAD, GOOD))
    assert good.worker == bad.worker and not good.replace_worker
    assert bad.replace_worker and bad.result.cost == PENALTY
    assert after.worker != bad.worker and not after.result.failed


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
def test_an_idle_worker_killed_from_outside_is_replaced():
    with executor("process", "quadratic", workers=1) as pool:
        victim = pool._pool[0].process
        victim.kill()
        victim.join(5)
        (outcome,) = pool.map(jobs(GOOD))
    assert not outcome.result.failed and pool._pool[0].process.pid != victim.pid


def rollout_cfg(*overrides: str) -> dict:
    with initialize_config_module("morti_lab.conf", version_base="1.3"):
        cfg = compose("config", overrides=list(overrides))
    values = OmegaConf.to_container(cfg, resolve=True)
    values.pop("hydra", None)
    return values


@pytest.mark.slow
def test_mujoco_rollouts_in_a_fresh_worker_with_a_time_out_shorter_than_its_setup():
    """The first rollout of a fresh worker that has not prepared the evaluator builds the
    MuJoCo model, which takes longer than the time-out; only the stepping counts, so the worker
    survives and the same parameters cost exactly what they cost in serial without a time-out.
    A worker of the ``rollout`` evaluator itself builds the model before its first job."""
    require("mujoco")
    cfg = rollout_cfg("rollout.entrainment_s=0.05", "rollout.evaluation_s=0.05")
    points = [GOOD, {**GOOD, "hip_amplitude": 15.0}, GOOD]
    timeout = 0.08
    evaluator = evaluator_of(CampaignOptions().evaluator)
    unprepared = toy_evaluators.unprepared_rollout
    limited = Evaluation(unprepared, cfg, PENALTY, timeout)
    with registry.get("executor", "process").factory(ProcessOptions(workers=1), limited) as pool:
        in_worker = pool.map(jobs(*points))
    prepared = Evaluation(evaluator, cfg, PENALTY, timeout)
    with registry.get("executor", "process").factory(ProcessOptions(workers=1), prepared) as pool:
        in_prepared = pool.map(jobs(*points))
    with SerialExecutor(Evaluation(evaluator, cfg, PENALTY)) as pool:
        in_serial = pool.map(jobs(*points))
    assert in_worker[0].wall_time_s > timeout  # the setup alone took longer than the time-out
    assert in_prepared[0].wall_time_s < in_worker[0].wall_time_s / 2  # built before the job
    assert [o.result.cost for o in in_prepared] == [o.result.cost for o in in_serial]
    assert not any(o.replace_worker for o in in_worker)
    assert len({o.worker for o in in_worker}) == 1
    assert all("timed out" not in (o.result.failure_reason or "") for o in in_worker)
    for name in ("cost", "distance_m", "normalized_torque", "reflex_activity"):
        assert [repr(getattr(o.result, name)) for o in in_worker] == [
            repr(getattr(o.result, name)) for o in in_serial
        ]
    distances = [o.result.distance_m for o in in_worker]
    assert distances[0] == distances[2] != distances[1] and math.isfinite(distances[1])


@pytest.mark.slow
def test_a_queued_job_starts_when_a_worker_frees_not_when_the_caller_submits(monkeypatch):
    """The campaign proposes while the workers run: the job waiting in the queue is handed to
    the worker that finished before next_done returns, not at the caller's next submit."""
    monkeypatch.setenv("TOY_SLEEP_S", "0.3")
    with executor("process", "quadratic", workers=1) as pool:
        assert pool.queued_ahead == 1
        pool.submit(Job(0, GOOD, seed=0))
        pool.submit(Job(1, {**GOOD, "hip_offset": -1.0}, seed=0))
        first = pool.next_done()
        returned = time.time()
        time.sleep(1.0)  # the caller's model fit
        second = pool.next_done()
    assert first.started_at is not None and second.started_at is not None
    assert second.started_at < returned + 0.5
    assert second.started_at >= first.started_at + first.wall_time_s - 0.05


@pytest.mark.slow
def test_a_worker_prepares_the_evaluator_before_its_first_job():
    """A process worker runs the evaluator's ``prepare`` when it starts, so its first rollout
    does not pay for the setup; a ``prepare`` that fails leaves the job to run as it would."""
    with executor("process", "prepared", workers=1) as pool:
        time.sleep(2 * toy_evaluators.SETUP_S)
        first = pool.map(jobs(GOOD))[0]
    assert first.result.extra["prepared"] is True
    assert not first.result.failed
    assert first.wall_time_s < toy_evaluators.SETUP_S / 2
    failing = Evaluation(toy_evaluators.prepared,
                         {**CFG, "params": {**CFG["params"], "prepare_fails": True}}, PENALTY)
    with registry.get("executor", "process").factory(ProcessOptions(workers=1), failing) as pool:
        outcome = pool.map(jobs(GOOD))[0]
    assert not outcome.result.failed and outcome.result.extra["prepared"] is False


@pytest.mark.slow
def test_workers_run_at_the_niceness_asked_for_above_the_campaigns():
    own = os.nice(0)
    with executor("process", "prepared", workers=1) as pool:
        default = pool.map(jobs(GOOD))[0].result.extra["nice"]
    with executor("process", "prepared", workers=1, worker_nice=0) as pool:
        same = pool.map(jobs(GOOD))[0].result.extra["nice"]
    assert default == min(own + ProcessOptions().worker_nice, 19) and default > own
    assert same == own


def test_serial_keeps_no_job_waiting_and_stamps_each_start():
    with executor("serial", "quadratic") as pool:
        assert pool.queued_ahead == 0
        before = time.time()
        outcome = pool.map(jobs(GOOD))[0]
    assert before <= outcome.started_at <= time.time()


def test_a_time_out_inside_an_uninterrupted_block_lands_at_its_end():
    from morti_lab.executors.timeout import UNINTERRUPTED, RolloutTimeout, time_limit

    finished = []
    with pytest.raises(RolloutTimeout):
        with time_limit(0.01, whole_call=True):
            with UNINTERRUPTED:
                end = time.perf_counter() + 0.05
                while time.perf_counter() < end:
                    pass
                finished.append(True)
    assert finished == [True]
    with pytest.raises(RolloutTimeout):  # outside one, it interrupts at once
        with time_limit(0.01, whole_call=True):
            time.sleep(1.0)
