"""executor=ray: its options checked at composition, the extra named when Ray is missing, the
raylet's messages routed to campaign.log, its own ray.init inside a campaign, the time-out past
which a worker is killed, the retry after a worker dies, and the replacement of a worker a
time-out broke."""

from __future__ import annotations

import logging
import logging.handlers
import os
import sys
import types
from pathlib import Path

import pytest
import toy_evaluators
from conftest import compose_run, require
from hydra import compose, initialize_config_module
from test_executors import BAD, GOOD, PENALTY, executor, jobs

from morti_lab.app import run_task
from morti_lab.campaign.logs import CampaignLog
from morti_lab.config import ConfigError
from morti_lab.executors import ray_executor
from morti_lab.executors.ray_executor import RAYLET_LOGGER, RayExecutor, RayOptions
from morti_lab.extras import MissingExtraError
from morti_lab.results.journal import read_rows
from morti_lab.run_spec import validate_run

TESTS_DIR = str(Path(toy_evaluators.__file__).parent)
pytestmark = pytest.mark.xdist_group("ray")  # one worker: one Ray instance at a time, in order
BAD_OPTIONS = [
    ("executor.workers=0", "executor.workers=0: must lie in [1, inf]"),
    ("executor.queued_ahead=-1", "executor.queued_ahead=-1: must lie in [0, inf]"),
    ("executor.cpus_per_rollout=0", "executor.cpus_per_rollout=0.0: must be > 0"),
    ("+executor.adress=auto", "executor.adress=auto: unknown key (did you mean 'address'?)"),
]
"""An option of executor=ray out of its range, and a misspelt key, with the start of the
one-line message each fails with."""


def composed(*overrides: str):
    return compose_run("executor=ray", *overrides)


def without_ray(monkeypatch: pytest.MonkeyPatch) -> None:
    """Make ``import ray`` fail as it does where the extra is not installed."""
    monkeypatch.setitem(sys.modules, "ray", None)


def test_executor_ray_composes_and_validates_without_importing_ray(monkeypatch):
    without_ray(monkeypatch)
    spec = validate_run(composed("executor.workers=3"))
    assert spec.executor.plugin.factory is ray_executor.make_ray
    assert spec.executor.options == RayOptions(
        address=None, workers=3, cpus_per_rollout=1.0, queued_ahead=1
    )


@pytest.mark.parametrize(("override", "message"), BAD_OPTIONS, ids=[o for o, _ in BAD_OPTIONS])
def test_bad_ray_options_fail_at_composition_naming_the_key(override, message):
    with pytest.raises(ConfigError) as caught:
        validate_run(composed(override))
    assert str(caught.value).startswith(message)


def test_a_campaign_on_ray_without_ray_names_the_extra_before_any_rollout(tmp_path, monkeypatch):
    without_ray(monkeypatch)
    cfg = composed("task.evaluator=quadratic", "optimizer=random")
    with pytest.raises(MissingExtraError) as caught:
        run_task(cfg, tmp_path)
    assert str(caught.value) == 'executor=ray needs the extra [ray]: pip install "morti-lab[ray]"'
    assert read_rows(tmp_path / "rollouts.csv") == []


def fake_ray_worker(monkeypatch: pytest.MonkeyPatch) -> types.ModuleType:
    """A stand-in for ``ray._private.worker``, whose ``print_to_stdstream`` prints the raylet's
    messages to the terminal (here: records them in ``printed``); no Ray is imported."""
    worker = types.ModuleType("ray._private.worker")
    worker.printed = []
    worker.print_to_stdstream = lambda data, ignore_prefix: worker.printed.append(data)
    private = types.ModuleType("ray._private")
    private.worker = worker
    ray = types.ModuleType("ray")
    ray._private = private
    for module in (ray, private, worker):
        monkeypatch.setitem(sys.modules, module.__name__, module)
    return worker


def test_raylet_messages_go_uncoloured_to_campaign_log_and_not_to_the_terminal(
    tmp_path, monkeypatch, capfd
):
    worker = fake_ray_worker(monkeypatch)
    ray_printer = worker.print_to_stdstream
    levels = {name: logging.getLogger(name).level for name in ("morti_lab", RAYLET_LOGGER)}
    console = logging.handlers.BufferingHandler(capacity=10)  # Hydra puts its console one here
    logging.getLogger().addHandler(console)
    logs = CampaignLog(tmp_path / "campaign.log")
    logs.follow(RayExecutor)  # the loggers the executor declares
    try:
        original = ray_executor._divert_raylet_messages()
        message = "\x1b[33mA worker died or was killed while executing a task\x1b[0m"
        # As Ray's error listener calls it.
        worker.print_to_stdstream(
            {"lines": [message], "pid": "raylet", "is_err": False}, ignore_prefix=False
        )
        ray_executor._restore_raylet_messages(original)
    finally:
        logs.close()
        logging.getLogger().removeHandler(console)
        for name, level in levels.items():
            logging.getLogger(name).setLevel(level)
    assert original is ray_printer and worker.print_to_stdstream is ray_printer
    assert worker.printed == []
    (line,) = (tmp_path / "campaign.log").read_text().splitlines()
    assert line.endswith(
        " WARNING morti_lab.raylet: (raylet) A worker died or was killed while executing a task"
    )
    assert console.buffer == [] and capfd.readouterr() == ("", "")


@pytest.mark.slow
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


@pytest.mark.slow
def test_a_worker_stuck_past_its_time_out_is_killed_and_replaced(ray, monkeypatch):
    monkeypatch.setattr(ray_executor, "HARD_TIMEOUT_GRACE_S", 0.5)
    with executor("ray", "stubborn", timeout_s=0.3, workers=1) as pool:
        stuck, after = pool.map(jobs(BAD, GOOD))
    assert stuck.result.failed and stuck.result.cost == PENALTY
    assert stuck.result.failure_reason == "timed out after 0.3 s (worker killed)"
    assert not after.result.failed and after.worker != stuck.worker


@pytest.mark.slow
def test_an_actor_prepares_the_evaluator_before_its_first_job(ray):
    with executor("ray", "prepared", workers=1) as pool:
        first, second = pool.map(jobs(GOOD, GOOD))
    assert first.result.extra["prepared"] is True and second.result.extra["prepared"] is True


@pytest.mark.slow
def test_a_dead_worker_is_replaced_and_its_job_retried_once(ray):
    with executor("ray", "crashing", workers=1) as pool:
        good, crashed, after = pool.map(jobs(GOOD, BAD, GOOD))
    assert crashed.result.failed and crashed.result.cost == PENALTY
    assert crashed.result.failure_reason.startswith("Ray worker died twice")
    assert crashed.job.attempt == 1  # the retry died too
    assert not good.result.failed and not after.result.failed
    assert good.worker != after.worker


@pytest.mark.slow
def test_a_worker_whose_rollout_timed_out_is_replaced(ray):
    with executor("ray", "hanging", timeout_s=0.3, workers=1) as pool:
        good, slow, after = pool.map(jobs(GOOD, BAD, GOOD))
    assert slow.result.failure_reason == "timed out after 0.3 s" and slow.replace_worker
    assert slow.worker == good.worker != after.worker
    assert not after.result.failed and after.result.cost == good.result.cost
