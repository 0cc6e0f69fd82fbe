"""task=campaign on the emulated robot (short rollouts): the operator's gate, the fall envelope
(a fake optimiser's fall model), safety trips journalled as failed with their safety events, and
the resume after the operator's stop or a Ctrl-C."""

from __future__ import annotations

import csv
import importlib
import io
import json
import logging
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from emulated_robot import EMULATED
from hydra import compose, initialize_config_module
from hydra.core.global_hydra import GlobalHydra
from omegaconf import open_dict

from morti_lab import registry
from morti_lab.app import run_task
from morti_lab.campaign.safety import ENVELOPE_REASON, SAFETY_FILE, read_safety
from morti_lab.optimizers.random_search import RandomOptions, RandomSearch

SHORT = ["rollout.entrainment_s=0.3", "rollout.evaluation_s=0.5", "task.initial_random=2"]
FAULTS = ["backend.faults=[bus_error]", "backend.fault_rate=1000", "backend.fault_start_s=0.05"]
"""Every rollout trips the safety layer (a bus error) early."""
FALL_AMPLITUDE = 12.0
"""The fake fall model predicts a fall above this hip amplitude (deg)."""


class FallModel(RandomSearch):
    """Random proposals with a fall model: 0.9 above :data:`FALL_AMPLITUDE`, else 0.1."""

    def fall_probability(self, points):
        return [0.9 if p["hip_amplitude"] > FALL_AMPLITUDE else 0.1 for p in points]


def make_fall_model(options, space, seed, initial_random):
    return FallModel(space, seed, initial_random)


@pytest.fixture
def fall_model(monkeypatch):
    """``optimizer.name=fall_model`` in a scratch copy of the registry."""
    registry.load_plugins()
    for kind, lazy in registry._LAZY.items():  # imported now, so registered in both copies
        for name in list(lazy):
            try:
                registry.get(kind, name)
            except ImportError:  # an optional dependency that is not installed
                pass
    monkeypatch.setattr(registry, "_PLUGINS",
                        {kind: dict(plugins) for kind, plugins in registry._PLUGINS.items()})
    monkeypatch.setattr(registry, "_LAZY",
                        {kind: dict(lazy) for kind, lazy in registry._LAZY.items()})
    registry.register("optimizer", "fall_model", make_fall_model, schema=RandomOptions)
    return "fall_model"


def composed(*overrides: str, optimizer: str | None = None):
    registry.load_plugins()
    GlobalHydra.instance().clear()
    with initialize_config_module("morti_lab.conf", version_base="1.3"):
        cfg = compose("config", list(overrides))
    GlobalHydra.instance().clear()
    if optimizer is not None:
        with open_dict(cfg):
            cfg.optimizer = {"name": optimizer}
    return cfg


def campaign(run_dir: Path, *overrides: str, optimizer: str | None = None):
    return run_task(composed(*overrides, optimizer=optimizer), run_dir, list(overrides))


def rows(path: Path) -> list[dict[str, str]]:
    if not path.exists():
        return []
    with path.open() as file:
        return list(csv.DictReader(file))


@pytest.mark.slow
@pytest.mark.parametrize("backend", ["hardware", "mujoco"])
def test_no_proposal_above_the_fall_limit_runs_on_the_robot(tmp_path, fall_model, backend):
    selected = EMULATED if backend == "hardware" else []
    campaign(tmp_path, *selected, *SHORT, "executor=serial", "task.rollouts=6",
             "optimizer=random", optimizer=fall_model)
    journal = rows(tmp_path / "rollouts.csv")
    rejected = rows(tmp_path / "rejected.csv")
    outside = [r for r in rejected if r["reason"].startswith(ENVELOPE_REASON)]
    summary = json.loads((tmp_path / "campaign.json").read_text())
    assert len(journal) == 6
    if backend == "mujoco":  # a simulation keeps no envelope
        assert not outside and "max_fall_probability" not in summary
        assert any(float(r["hip_amplitude"]) > FALL_AMPLITUDE for r in journal)
        return
    modelled = journal[2:]  # after task.initial_random=2 random rollouts
    assert all(float(r["hip_amplitude"]) <= FALL_AMPLITUDE for r in modelled)
    assert outside and all(float(r["hip_amplitude"]) > FALL_AMPLITUDE for r in outside)
    assert outside[0]["reason"] == (f"{ENVELOPE_REASON}: predicted fall probability 0.9 above "
                                    "task.max_fall_probability=0.5")
    assert summary["n_outside_envelope"] == len(outside) and summary["fall_envelope_kept"]
    assert summary["max_fall_probability"] == 0.5 and summary["n_unchecked"] == 2


@pytest.mark.slow
def test_without_a_fall_model_the_campaign_runs_and_says_so_once(tmp_path, caplog):
    with caplog.at_level(logging.WARNING, logger="morti_lab.campaign.safety"):
        campaign(tmp_path, *EMULATED, *SHORT, "executor=serial", "task.rollouts=3",
                 "optimizer=random")
    said = [r for r in caplog.records if "has no fall model" in r.getMessage()]
    assert len(said) == 1
    assert len(rows(tmp_path / "rollouts.csv")) == 3
    summary = json.loads((tmp_path / "campaign.json").read_text())
    assert summary["fall_envelope_kept"] is False and summary["n_outside_envelope"] == 0
    assert summary["n_unchecked"] == 3  # two random rollouts, then one said once
    assert summary["loop"]["rollouts"] == 3 and summary["loop"]["overruns"] == 0


@pytest.mark.slow
def test_a_safety_trip_is_a_failed_rollout_with_its_events_and_gate_failures_asks(
        tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(sys, "stdin", io.StringIO("\n\n"))
    campaign(tmp_path, *EMULATED, *SHORT, *FAULTS, "executor=serial", "task.rollouts=3",
             "optimizer=random", "task.gate=failures")
    journal = rows(tmp_path / "rollouts.csv")
    assert [r["failed"] for r in journal] == ["true"] * 3
    assert all(r["failure_reason"].startswith("fault: bus error") for r in journal)
    lines = read_safety(tmp_path / SAFETY_FILE)
    assert [line["index"] for line in lines] == [0, 1, 2]
    for line, row in zip(lines, journal, strict=True):
        kinds = [event["kind"] for event in line["safety_events"]]
        assert line["failed"] and line["failure_reason"] == row["failure_reason"]
        assert kinds[:3] == ["homed", "armed", "soft_start"]
        assert "fault" in kinds and "disarmed" in kinds
    err = capsys.readouterr().err
    assert err.count("press Enter to run it") == 2  # before rollouts 1 and 2, after each failure
    assert "rollout 0 failed (fault: bus error" in err


@pytest.mark.slow
def test_the_operator_stops_at_the_gate_and_the_campaign_resumes(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(sys, "stdin", io.StringIO("\n\nq\n"))
    with pytest.raises(SystemExit) as stopped:
        campaign(tmp_path, *EMULATED, *SHORT, "executor=serial", "task.rollouts=4",
                 "optimizer=random", "task.gate=each")
    assert stopped.value.code == 130
    before = rows(tmp_path / "rollouts.csv")
    assert len(before) == 2 and f"task.resume={tmp_path}" in capsys.readouterr().err
    campaign(tmp_path / "resume", f"task.resume={tmp_path}", "task.gate=none")
    after = rows(tmp_path / "rollouts.csv")
    assert after[:2] == before and [r["index"] for r in after] == ["0", "1", "2", "3"]
    assert [line["index"] for line in read_safety(tmp_path / SAFETY_FILE)] == [0, 1, 2, 3]


def cli(run_dir: Path, *overrides: str) -> subprocess.Popen:
    command = [sys.executable, "-m", "morti_lab.app", f"hydra.run.dir={run_dir}", *overrides]
    return subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)


@pytest.mark.slow
def test_ctrl_c_mid_campaign_then_resume_loses_nothing(tmp_path):
    budget = 8
    process = cli(tmp_path, *EMULATED, *SHORT, f"task.rollouts={budget}", "optimizer=random")
    journal = tmp_path / "rollouts.csv"
    deadline = time.monotonic() + 120
    while len(rows(journal)) < 3:
        assert process.poll() is None and time.monotonic() < deadline, process.communicate()
        time.sleep(0.05)
    os.killpg(process.pid, signal.SIGINT)  # Ctrl-C: the worker's rollout is e-stopped
    out, err = process.communicate(timeout=60)
    assert process.returncode == 130, err
    assert "Traceback" not in err and f"task.resume={tmp_path}" in err
    before = rows(journal)
    assert 3 <= len(before) < budget
    resumed = cli(tmp_path / "resume", f"task.resume={tmp_path}")
    out, err = resumed.communicate(timeout=300)
    assert resumed.returncode == 0, err
    after = rows(journal)
    assert after[: len(before)] == before
    assert [r["index"] for r in after] == [str(i) for i in range(budget)]
    assert [line["index"] for line in read_safety(tmp_path / SAFETY_FILE)] == list(range(budget))
    assert json.loads((tmp_path / "campaign.json").read_text())["resumed_rows"] == len(before)



class CountedController:
    """A controller that notes each observation it is called on."""

    def __init__(self, controller, calls: list) -> None:
        self.controller, self.calls = controller, calls

    def reset(self, *args, **kwargs):
        return self.controller.reset(*args, **kwargs)

    def __call__(self, obs):
        self.calls.append(obs)
        return self.controller(obs)


def test_the_workers_warm_up_calls_the_control_tick_once(monkeypatch):
    """Its first call loads the compiled tick (10 to 25 ms); left to the first rollout, it made
    that rollout miss its first deadline on the wall clock, a fault."""
    from emulated_robot import plain_config

    from morti_lab.backends.base import Observation

    evaluate = importlib.import_module("morti_lab.rollout.evaluate")  # the module
    calls: list = []
    real = evaluate.controller_for
    monkeypatch.setattr(evaluate, "controller_for",
                        lambda *args: CountedController(real(*args), calls))
    evaluate.prepare(plain_config(*EMULATED, *SHORT, "backend.realtime=true"))
    assert len(calls) == 1 and isinstance(calls[0], Observation)
