"""executor=ray: its own ray.init inside a campaign, the time-out past which a worker is
killed, the retry after a worker dies, and the replacement of a worker a time-out broke."""

from __future__ import annotations

import os
from pathlib import Path

import pytest
import toy_evaluators
from conftest import require
from hydra import compose, initialize_config_module
from test_executors import BAD, GOOD, PENALTY, executor, jobs

from morti_lab.app import run_task
from morti_lab.executors import ray_executor
from morti_lab.results.journal import read_rows

TESTS_DIR = str(Path(toy_evaluators.__file__).parent)
pytestmark = pytest.mark.slow


def test_a_campaign_on_ray_starts_and_stops_its_own_instance(tmp_path, monkeypatch, capfd):
    ray = require("ray", "ray")
    assert not ray.is_initialized()  # first in this module, before the shared instance
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([TESTS_DIR, os.environ.get("PYTHONPATH", "")]))
    overrides = [
        "task.evaluator=crashing",
        "executor=ray",
        "executor.workers=2",
        "optimizer=random",
        "task.rollouts=5",
        "task.initial_random=2",
        "seed=3",
    ]
    with initialize_config_module("morti_lab.conf", version_base="1.3"):
        cfg = compose("config", overrides=overrides)
    best = run_task(cfg, tmp_path)
    assert not ray.is_initialized()
    rows = read_rows(tmp_path / "rollouts.csv")
    assert [r["index"] for r in rows] == list(range(5))
    assert best == min(r["cost"] for r in rows) < PENALTY
    failed = [r for r in rows if r["failed"]]
    assert failed and all(r["cost"] == PENALTY for r in failed)
    assert all(r["failure_reason"].startswith("Ray worker died twice") for r in failed)
    assert all(r["failed"] == (r["hip_offset"] > toy_evaluators.BAD_HIP_OFFSET) for r in rows)
    assert len({r["worker"] for r in rows}) >= 2
    log = (tmp_path / "campaign.log").read_text()
    assert "Ray's own logs" in log and "morti_lab.raylet: (raylet) A worker died" in log
    terminal = "".join(capfd.readouterr())
    assert "(raylet)" not in terminal and "\x1b[" not in terminal


@pytest.fixture(scope="module")
def ray():
    ray = require("ray", "ray")
    ray.init(
        num_cpus=2, include_dashboard=False, runtime_env={"env_vars": {"PYTHONPATH": TESTS_DIR}}
    )
    yield ray
    ray.shutdown()


def test_a_worker_stuck_past_its_time_out_is_killed_and_replaced(ray, monkeypatch):
    monkeypatch.setattr(ray_executor, "HARD_TIMEOUT_GRACE_S", 0.5)
    with executor("ray", "stubborn", timeout_s=0.3, workers=1) as pool:
        stuck, after = pool.map(jobs(BAD, GOOD))
    assert stuck.result.failed and stuck.result.cost == PENALTY
    assert stuck.result.failure_reason == "timed out after 0.3 s (worker killed)"
    assert not after.result.failed and after.worker != stuck.worker


def test_an_actor_prepares_the_evaluator_before_its_first_job(ray):
    with executor("ray", "prepared", workers=1) as pool:
        first, second = pool.map(jobs(GOOD, GOOD))
    assert first.result.extra["prepared"] is True and second.result.extra["prepared"] is True


def test_a_dead_worker_is_replaced_and_its_job_retried_once(ray):
    with executor("ray", "crashing", workers=1) as pool:
        good, crashed, after = pool.map(jobs(GOOD, BAD, GOOD))
    assert crashed.result.failed and crashed.result.cost == PENALTY
    assert crashed.result.failure_reason.startswith("Ray worker died twice")
    assert crashed.job.attempt == 1  # the retry died too
    assert not good.result.failed and not after.result.failed
    assert good.worker != after.worker


def test_a_worker_whose_rollout_timed_out_is_replaced(ray):
    with executor("ray", "hanging", timeout_s=0.3, workers=1) as pool:
        good, slow, after = pool.map(jobs(GOOD, BAD, GOOD))
    assert slow.result.failure_reason == "timed out after 0.3 s" and slow.replace_worker
    assert slow.worker == good.worker != after.worker
    assert not after.result.failed and after.result.cost == good.result.cost
