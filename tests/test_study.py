"""task.storage: the journal mirrored into an Optuna study, read back with Optuna, over
optuna-dashboard's HTTP API, and after a SIGKILL and a resume."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import optuna
import pytest
from conftest import compose_run, require
from test_campaign import (
    FAST_SKOPT,
    TIGHT_KNEE,
    cli,
    journal_rows,
    rejected_rows,
    resume_cfg,
    wait_for_rows,
)

from morti_lab.app import run_task
from morti_lab.cli_checks import preflight
from morti_lab.config import ConfigError
from morti_lab.optimizers.optuna_samplers import OptunaOptimizer
from morti_lab.optimizers.space import SearchSpace
from morti_lab.results.study import StudyMirror, Told, open_storage
from morti_lab.run_spec import validate_run


def composed(*overrides: str):
    return compose_run(*overrides, hydra=True)


def campaign(run_dir: Path, *overrides: str, evaluator: str = "quadratic") -> float:
    cfg = composed(f"task.evaluator={evaluator}", "executor=serial", *overrides)
    return run_task(cfg, run_dir)


def finished_trials(storage: str, name: str) -> list[optuna.trial.FrozenTrial]:
    study = optuna.load_study(study_name=name, storage=open_storage(storage))
    states = (optuna.trial.TrialState.COMPLETE, optuna.trial.TrialState.FAIL)
    return [t for t in study.get_trials() if t.state in states]


@pytest.mark.parametrize(
    "optimizer,kind", [("random", "sqlite"), ("skopt_gp", "journal")]
)
@pytest.mark.slow
def test_every_journal_row_is_a_trial_of_the_study(tmp_path, optimizer, kind):
    db = tmp_path / ("runs.db" if kind == "sqlite" else "runs.log")
    storage = f"sqlite:///{db}" if kind == "sqlite" else str(db)
    run_dir = tmp_path / "run"
    extra = FAST_SKOPT if optimizer == "skopt_gp" else []
    campaign(
        run_dir, f"optimizer={optimizer}", "task.rollouts=8", "task.initial_random=3",
        f"task.storage={storage}", "task.study_name=first", *extra, evaluator="raising",
    )
    rows = journal_rows(run_dir)
    trials = sorted(finished_trials(storage, "first"), key=lambda t: t.user_attrs["index"])
    assert [t.user_attrs["index"] for t in trials] == [r["index"] for r in rows]
    for row, trial in zip(rows, trials, strict=True):
        names = [n for n in trial.params]
        assert all(trial.params[n] == row[n] for n in names) and len(names) == 6
        dist = trial.distributions["hip_offset"]
        assert (dist.low, dist.high) == (-5.0, 5.0)
        if row["failed"]:
            assert trial.state == optuna.trial.TrialState.FAIL and trial.value is None
            assert trial.user_attrs["failure_reason"] and trial.user_attrs["cost"] == 100.0
        else:
            assert trial.state == optuna.trial.TrialState.COMPLETE and trial.value == row["cost"]
        for key in ("term_feedback", "reflex_ltd", "distance_m", "x_body_m", "normalized_torque"):
            assert key in trial.user_attrs
            assert trial.user_attrs[key] == (None if row[key] is None else row[key])


def test_a_bad_storage_is_one_line_before_anything_is_written(tmp_path):
    with pytest.raises(ConfigError, match=r"^task.storage=sqlite:///.*/no/such/x.db: .* is not "
                       r"a directory$"):
        preflight("morti_lab.conf", [f"task.storage=sqlite:///{tmp_path}/no/such/x.db"])
    with pytest.raises(ConfigError, match=r"^task.storage=sqlite://x.db: a sqlite storage is"):
        preflight("morti_lab.conf", ["task.storage=sqlite://x.db"])
    assert list(tmp_path.iterdir()) == []


@pytest.mark.slow
def test_a_study_of_another_campaign_is_refused(tmp_path):
    storage = f"sqlite:///{tmp_path / 'runs.db'}"
    args = ["optimizer=random", "task.rollouts=3", "task.initial_random=1",
            f"task.storage={storage}", "task.study_name=shared"]
    campaign(tmp_path / "a", *args)
    message = r"task.study_name=shared: .* holds trials of rollout 0, which the journal lacks"
    with pytest.raises(ConfigError, match=message):
        campaign(tmp_path / "b", *args[:1], "task.rollouts=1", *args[2:])


def free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def get_json(url: str) -> dict:
    with urllib.request.urlopen(url, timeout=5) as response:  # noqa: S310 (loopback only)
        return json.loads(response.read())


@pytest.mark.slow
def test_optuna_dashboard_serves_the_campaign_over_http(tmp_path):
    require("optuna_dashboard", "dashboard")
    storage = f"sqlite:///{tmp_path / 'runs.db'}"
    run_dir = tmp_path / "run"
    campaign(run_dir, "optimizer=tpe", "task.rollouts=5", "task.initial_random=2",
             f"task.storage={storage}", "task.study_name=watched")
    port = free_port()
    server = subprocess.Popen(
        [sys.executable, "-c", "import sys; from optuna_dashboard import run_server; "
         "run_server(sys.argv[1], host='127.0.0.1', port=int(sys.argv[2]))", storage, str(port)],
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
    )
    base = f"http://127.0.0.1:{port}"
    try:
        deadline = time.monotonic() + 60
        while True:
            try:
                studies = get_json(f"{base}/api/studies")["study_summaries"]
                break
            except OSError:
                assert server.poll() is None, server.communicate()[1]
                assert time.monotonic() < deadline, "the dashboard did not answer in 60 s"
                time.sleep(0.2)
        (study,) = [s for s in studies if s["study_name"] == "watched"]
        detail = get_json(f"{base}/api/studies/{study['study_id']}")
        rows = journal_rows(run_dir)
        trials = sorted(detail["trials"], key=lambda t: t["number"])
        assert len(trials) == len(rows) == 5
        for row, trial in zip(rows, trials, strict=True):
            assert trial["state"] == "Complete" and trial["values"] == [row["cost"]]
            params = {p["name"]: float(p["param_external_value"]) for p in trial["params"]}
            assert params == {n: row[n] for n in params} and len(params) == 6
            attrs = {a["key"]: a["value"] for a in trial["user_attrs"]}
            assert attrs["index"] == str(row["index"]) and "normalized_torque" in attrs
    finally:
        server.send_signal(signal.SIGTERM)
        try:
            server.wait(timeout=10)
        except subprocess.TimeoutExpired:
            os.kill(server.pid, signal.SIGKILL)
            server.wait(timeout=10)


@pytest.mark.slow
def test_after_a_sigkill_and_a_resume_the_study_and_the_journal_agree(tmp_path):
    storage = f"sqlite:///{tmp_path / 'runs.db'}"
    run_dir = tmp_path / "run"
    overrides = ["task.evaluator=quadratic", "optimizer=tpe", "task.rollouts=6",
                 "task.initial_random=2", "executor=serial", f"task.storage={storage}",
                 "task.study_name=killed"]
    process = cli(run_dir, *overrides, sleep_s=0.3)
    wait_for_rows(run_dir, 2, process)
    os.killpg(process.pid, signal.SIGKILL)
    process.wait(timeout=30)
    rows = journal_rows(run_dir)
    mirrored = {t.user_attrs["index"] for t in finished_trials(storage, "killed")}
    assert mirrored <= {r["index"] for r in rows} and len(mirrored) >= len(rows) - 1
    resumed = cli(tmp_path / "resume", f"task.resume={run_dir}")
    out, err = resumed.communicate(timeout=300)
    assert resumed.returncode == 0, err
    rows = journal_rows(run_dir)
    trials = finished_trials(storage, "killed")
    assert len(rows) == 6
    assert sorted(t.user_attrs["index"] for t in trials) == [r["index"] for r in rows]
    assert all(t.value == rows[t.user_attrs["index"]]["cost"] for t in trials)
    assert "optimiser rebuilt from study 'killed'" in (run_dir / "campaign.log").read_text()


def indexed(trials, attr="index"):
    return sorted((t for t in trials if attr in t.user_attrs), key=lambda t: t.user_attrs[attr])


@pytest.mark.slow
def test_an_optuna_optimiser_resumes_from_the_study(tmp_path, monkeypatch):
    """The study holds the rows and the rejected proposals; a resume tells the optimiser the
    study's trials (with their sampler attributes), not the journal's rows."""
    storage = f"sqlite:///{tmp_path / 'runs.db'}"
    run_dir = tmp_path / "run"
    campaign(run_dir, "optimizer=tpe", "task.rollouts=8", "task.initial_random=3",
             f"task.storage={storage}", "task.study_name=s", *TIGHT_KNEE)
    rows, rejected = journal_rows(run_dir), rejected_rows(run_dir)
    assert rejected, "the tight knee space makes the CPG reject some proposals"
    trials = finished_trials(storage, "s")
    assert len(trials) == len(rows) + len(rejected)
    assert [t.user_attrs["index"] for t in indexed(trials)] == [r["index"] for r in rows]
    refused = indexed(trials, "rejected")
    assert [t.user_attrs["rejected"] for t in refused] == list(range(len(rejected)))
    for trial, row in zip(refused, rejected, strict=True):
        assert trial.state == optuna.trial.TrialState.FAIL
        assert trial.user_attrs["failure_reason"] == row["reason"]
        assert trial.params["overswing"] == float(row["overswing"])

    told: list[list[Told]] = []
    replayed: list[int] = []
    resume = OptunaOptimizer.resume_from_study
    tell = OptunaOptimizer._tell
    monkeypatch.setattr(OptunaOptimizer, "resume_from_study",
                        lambda self, history: (told.append(list(history)), resume(self, history)))
    monkeypatch.setattr(OptunaOptimizer, "_tell",
                        lambda self, values, costs: (replayed.append(len(values)),
                                                     tell(self, values, costs)))
    run_task(resume_cfg(run_dir, "task.rollouts=10", "executor=serial"), tmp_path / "other")
    assert len(told) == 1 and len(told[0]) == len(rows) + len(rejected)
    assert [t.point for t in told[0][: len(rows)]] == [
        {n: r[n] for n in t.point} for r, t in zip(rows, told[0], strict=False)
    ]
    assert [t.values for t in told[0][: len(rows)]] == [[r["cost"]] for r in rows]
    assert all(t.values == [100.0] for t in told[0][len(rows):])  # rejected: the penalty
    assert sum(replayed) == 2 + len(rejected_rows(run_dir)) - len(rejected)  # new rows only
    rows = journal_rows(run_dir)
    trials = finished_trials(storage, "s")
    assert [t.user_attrs["index"] for t in indexed(trials)] == list(range(10))
    assert len(indexed(trials, "rejected")) == len(rejected_rows(run_dir))


@pytest.mark.slow
def test_a_resume_into_a_new_storage_fills_it_from_the_journal(tmp_path):
    run_dir = tmp_path / "run"
    campaign(run_dir, "optimizer=tpe", "task.rollouts=6", "task.initial_random=3", *TIGHT_KNEE)
    storage = f"sqlite:///{tmp_path / 'later.db'}"
    run_task(resume_cfg(run_dir, "task.rollouts=7", "executor=serial",
                        f"task.storage={storage}", "task.study_name=later"), tmp_path / "o")
    trials = finished_trials(storage, "later")
    assert [t.user_attrs["index"] for t in indexed(trials)] == list(range(7))
    assert len(indexed(trials, "rejected")) == len(rejected_rows(run_dir))
    assert len(trials) == 7 + len(rejected_rows(run_dir))


@pytest.mark.slow
def test_a_multi_objective_study_has_a_direction_per_objective(tmp_path):
    storage = f"sqlite:///{tmp_path / 'runs.db'}"
    run_dir = tmp_path / "run"
    campaign(run_dir, "optimizer=nsga2", "task.rollouts=6", "task.initial_random=2",
             "task.objectives=[cost,distance_m]", "task.maximize=[distance_m]",
             f"task.storage={storage}", "task.study_name=front")
    study = optuna.load_study(study_name="front", storage=open_storage(storage))
    assert [d.name for d in study.directions] == ["MINIMIZE", "MAXIMIZE"]
    rows = journal_rows(run_dir)
    for trial in indexed(study.get_trials()):
        row = rows[trial.user_attrs["index"]]
        assert trial.values == [row["cost"], row["distance_m"]]
        # NSGA-II's generation goes with each trial
        assert any("generation" in key for key in trial.system_attrs)
    mirror = StudyMirror(storage, "front", SearchSpace.from_config(composed().task.space),
                         objectives=["cost", "distance_m"], maximize=["distance_m"])
    for told, row in zip(mirror.history(), rows, strict=True):
        assert told.values == [row["cost"], -row["distance_m"]]  # minimised, as told
    with pytest.raises(ConfigError, match=r"^task.study_name=front: in sqlite:.* has the "
                       r"directions \[minimize, maximize\], not a study minimising the cost"):
        StudyMirror(storage, "front", SearchSpace.from_config(composed().task.space))


@pytest.mark.slow
def test_resuming_from_the_study_proposes_what_a_replay_of_the_journal_does():
    space = SearchSpace.from_config(composed().task.space)
    first = registry_optimizer("tpe", space)
    points = first.ask(4)
    costs = [1.0, 2.0, 100.0, 0.5]
    replayed = registry_optimizer("tpe", space)
    replayed.tell(points, costs)
    resumed = registry_optimizer("tpe", space)
    resumed.resume_from_study([Told(p, [c], {}) for p, c in zip(points, costs, strict=True)])
    assert resumed.n_told == replayed.n_told == 4
    assert resumed.ask(3) == replayed.ask(3)
    with pytest.raises(ValueError, match="before anything is told"):
        replayed.resume_from_study([])


def registry_optimizer(name: str, space: SearchSpace):
    spec = validate_run(composed(f"optimizer={name}", "task.initial_random=2"))
    return spec.optimizer.create(space, 7, 2)
