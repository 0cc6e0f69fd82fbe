"""task=campaign end to end with cheap evaluators: journal, summary files, resume after a
kill or a stop, failures that do not stop the campaign, and composition-time checks."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import toy_evaluators
import yaml
from conftest import compose_run
from hydra import compose, initialize_config_module

from morti_lab import registry
from morti_lab.app import run_task
from morti_lab.campaign import (
    BEST_PARAMS_FILE,
    CONFIG_FILE,
    OUTPUT_FILES,
    SUMMARY_FILE,
    check_writable,
)
from morti_lab.cli_checks import preflight
from morti_lab.config import ConfigError
from morti_lab.executors.serial import SerialExecutor
from morti_lab.results.journal import Journal, read_rows
from morti_lab.run_spec import validate_run
from morti_lab.tasks.campaign import CampaignOptions

TESTS_DIR = os.pathsep.join([str(Path(toy_evaluators.__file__).parent),
                            str(toy_evaluators.PLUGIN_PATH)])
"""The PYTHONPATH of a morti-lab subprocess that sees the toy evaluators."""
FAST_SKOPT = [
    "optimizer.acq_optimizer=sampling",
    "optimizer.n_points=300",
    "optimizer.gp_restarts=0",
]


def campaign(run_dir: Path, *overrides: str, evaluator: str = "quadratic") -> float:
    cfg = compose_run(f"task.evaluator={evaluator}", "executor=serial", *overrides)
    return run_task(cfg, run_dir)


def journal_rows(run_dir: Path) -> list[dict]:
    return read_rows(run_dir / "rollouts.csv")


def test_the_default_run_is_the_papers_campaign():
    spec = validate_run(compose_run())
    options = spec.task.options
    assert spec.task.name == "campaign" and spec.optimizer.name == "skopt_gp"
    assert spec.executor.name == "process" and spec.executor.options.workers is None
    assert (options.rollouts, options.initial_random) == (150, 15)
    assert options.evaluator == "rollout"
    assert spec.optimizer.options.acq_func == "gp_hedge"


@pytest.mark.slow
def test_a_short_campaign_writes_journal_summary_and_best_params(tmp_path, capsys):
    best = campaign(tmp_path, "task.rollouts=8", "task.initial_random=3", *FAST_SKOPT)
    rows = journal_rows(tmp_path)
    assert [r["index"] for r in rows] == list(range(8))
    summary = json.loads((tmp_path / SUMMARY_FILE).read_text())
    assert summary["best_cost"] == best == min(r["cost"] for r in rows)
    assert summary["n_rollouts"] == 8 and summary["n_failed"] == 0
    assert summary["optimizer"] == "skopt_gp" and summary["executor"] == "serial"
    assert summary["optimizer_overhead_s"] > 0 and summary["wall_time_s"] > 0
    assert 0 < summary["optimizer_cpu_s"] <= summary["optimizer_overhead_s"] + 0.05
    best_row = rows[summary["best_index"]]
    params = yaml.safe_load((tmp_path / BEST_PARAMS_FILE).read_text())
    assert set(params) == set(compose_run().params)
    assert params["knee_amplitude"] == 30.0 and params["frequency"] == 1.0
    assert all(params[name] == best_row[name] for name in summary["best_params"])
    assert "task.params_file=" in capsys.readouterr().out
    assert (tmp_path / "campaign.log").read_text()


@pytest.mark.slow
def test_a_proposal_waits_queued_beside_the_running_rollouts(tmp_path, monkeypatch):
    """With ``queued_ahead`` the campaign keeps workers + queued_ahead points in flight, so a
    worker that finishes has its next rollout at once; the budget and journal stay exact."""
    in_flight = []
    submit = SerialExecutor.submit

    def counting(self, job):
        submit(self, job)
        in_flight.append(self.pending)

    monkeypatch.setattr(SerialExecutor, "queued_ahead", 1)
    monkeypatch.setattr(SerialExecutor, "submit", counting)
    campaign(tmp_path, "task.rollouts=9", "task.initial_random=3", *FAST_SKOPT)
    rows = journal_rows(tmp_path)
    assert [r["index"] for r in rows] == list(range(9))
    assert max(in_flight) == 2 and len(in_flight) == 9
    assert all(r["started_at"] is not None for r in rows)
    summary = json.loads((tmp_path / SUMMARY_FILE).read_text())
    assert 0.0 <= summary["worker_idle_share"] < 1.0


@pytest.mark.slow
def test_a_campaign_with_two_workers_is_reproducible_whatever_finishes_first(tmp_path):
    """Rollouts that finish out of order are journaled and told in the order they were
    proposed, so two runs of a two-worker campaign propose the same points."""
    runs = []
    for name in ("a", "b"):
        cfg = compose_run("task.evaluator=uneven", "executor=process", "executor.workers=2",
                       "task.rollouts=14", "task.initial_random=4", *FAST_SKOPT)
        run_task(cfg, tmp_path / name)
        runs.append(journal_rows(tmp_path / name))
    first, second = runs
    assert [r["index"] for r in first] == list(range(14))
    names = list(CampaignOptions().space)
    assert [[r[n] for n in names] for r in first] == [[r[n] for n in names] for r in second]
    assert [r["cost"] for r in first] == [r["cost"] for r in second]
    ends = [r["started_at"] + r["wall_time_s"] for r in first]
    assert any(later < earlier for earlier, later in zip(ends, ends[1:], strict=False))


@pytest.mark.parametrize("evaluator", ["raising", "nan_cost"])
def test_failed_rollouts_get_the_penalty_and_the_campaign_goes_on(tmp_path, evaluator):
    campaign(
        tmp_path,
        "optimizer=random",
        "task.rollouts=20",
        "task.initial_random=2",
        evaluator=evaluator,
    )
    rows = journal_rows(tmp_path)
    failed = [r for r in rows if r["failed"]]
    assert len(rows) == 20 and failed
    assert all(r["cost"] == 100.0 and r["hip_offset"] > 3.0 for r in failed)
    assert all(r["hip_offset"] <= 3.0 for r in rows if not r["failed"])


@pytest.mark.slow
def test_resume_completes_a_partial_journal_without_repeating_rows(tmp_path):
    campaign(tmp_path, "optimizer=tpe", "task.rollouts=10", "task.initial_random=4")
    lines = (tmp_path / "rollouts.csv").read_text().splitlines(keepends=True)
    (tmp_path / "rollouts.csv").write_text("".join(lines[:5]) + lines[5][:20])
    kept = journal_rows(tmp_path)
    elsewhere = tmp_path / "hydra-of-the-resume"
    best = run_task(compose_run(f"task.resume={tmp_path}", "executor=serial"), elsewhere)
    rows = journal_rows(tmp_path)
    assert [r["index"] for r in rows] == list(range(10))
    assert rows[:4] == kept
    points = {tuple(r[n] for n in ("hip_offset", "overswing")) for r in rows}
    assert len(points) == 10
    summary = json.loads((tmp_path / SUMMARY_FILE).read_text())
    assert summary["resumed_rows"] == 4 and summary["optimizer"] == "tpe"
    assert best == summary["best_cost"] and not (elsewhere / "rollouts.csv").exists()


def test_resuming_a_finished_campaign_only_rewrites_the_summary(tmp_path):
    campaign(tmp_path, "optimizer=random", "task.rollouts=3", "task.initial_random=1")
    run_task(compose_run(f"task.resume={tmp_path}", "executor=serial"), tmp_path)
    assert json.loads((tmp_path / SUMMARY_FILE).read_text())["resumed_rows"] == 3
    assert len(journal_rows(tmp_path)) == 3


@pytest.mark.parametrize(
    ("overrides", "key"),
    [
        (["task.evaluator=quadratik"], "task.evaluator=quadratik: unknown evaluator"),
        (["task.initial_random=20", "task.rollouts=10"], "task.initial_random"),
        (["task.space.hip_offset=[5,-5]"], "task.space.hip_offset"),
        (["task.rollout_timeout_s=0"], "task.rollout_timeout_s"),
        (["executor.workers=0"], "executor.workers"),
    ],
)
def test_bad_campaign_options_fail_at_composition(overrides, key):
    with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
        validate_run(compose_run(*overrides))


def test_an_unknown_evaluator_is_refused_with_the_registered_ones():
    with pytest.raises(ConfigError) as caught:
        validate_run(compose_run("task.evaluator=quadratik"))
    message = str(caught.value)
    assert message.startswith("task.evaluator=quadratik: unknown evaluator (did you mean "
                              "'quadratic'?); available: ")
    assert "calibration" in message and "rollout" in message


def test_an_evaluator_that_does_not_import_fails_before_any_rollout(tmp_path, monkeypatch):
    monkeypatch.setattr(registry, "_LAZY", {k: dict(v) for k, v in registry._LAZY.items()})
    registry.register("evaluator", "unimportable", "no_such_module:evaluate")
    with pytest.raises(ConfigError, match="task.evaluator=unimportable: cannot import"):
        run_task(compose_run("task.evaluator=unimportable", "executor=serial"), tmp_path)
    assert not (tmp_path / "rollouts.csv").exists()


def test_a_new_campaign_refuses_a_directory_that_holds_one(tmp_path):
    campaign(tmp_path, "optimizer=random", "task.rollouts=2", "task.initial_random=1")
    with pytest.raises(ConfigError, match="already holds a campaign.*task.resume="):
        campaign(tmp_path, "optimizer=random", "task.rollouts=2", "task.initial_random=1")


def test_resume_needs_a_campaign_directory(tmp_path):
    with pytest.raises(ConfigError, match="task.resume.*not a campaign run directory"):
        run_task(compose_run(f"task.resume={tmp_path}"), tmp_path / "new")


def cli(run_dir: Path, *overrides: str, sleep_s: float = 0.0) -> subprocess.Popen:
    env = {**os.environ, "PYTHONPATH": TESTS_DIR, "TOY_SLEEP_S": str(sleep_s)}
    command = [sys.executable, "-m", "morti_lab.app", *overrides, f"hydra.run.dir={run_dir}"]
    return subprocess.Popen(
        command,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )


def wait_for_rows(run_dir: Path, n: int, process: subprocess.Popen, limit_s: float = 120.0) -> None:
    journal = run_dir / "rollouts.csv"
    deadline = time.monotonic() + limit_s
    while time.monotonic() < deadline:
        if journal.exists() and len(journal.read_text().splitlines()) > n:
            return
        assert process.poll() is None, process.communicate()
        time.sleep(0.05)
    raise AssertionError(f"fewer than {n} rows after {limit_s} s")


@pytest.mark.slow
def test_sigkill_mid_campaign_then_resume_gives_exactly_the_budget(tmp_path):
    budget = 16
    overrides = [
        "task.evaluator=quadratic",
        f"task.rollouts={budget}",
        "task.initial_random=4",
        "executor.workers=2",
        *FAST_SKOPT,
    ]
    process = cli(tmp_path, *overrides, sleep_s=0.3)
    wait_for_rows(tmp_path, 5, process)
    os.killpg(process.pid, signal.SIGKILL)
    process.communicate()
    before = journal_rows(tmp_path)
    assert 5 <= len(before) < budget
    resumed = cli(tmp_path / "resume", f"task.resume={tmp_path}", "executor.workers=2")
    out, err = resumed.communicate(timeout=300)
    assert resumed.returncode == 0, err
    rows = journal_rows(tmp_path)
    assert len(rows) == budget and [r["index"] for r in rows] == list(range(budget))
    assert rows[: len(before)] == before
    assert json.loads((tmp_path / SUMMARY_FILE).read_text())["resumed_rows"] == len(before)


@pytest.mark.slow
def test_ctrl_c_stops_cleanly_and_says_how_to_resume(tmp_path):
    overrides = [
        "task.evaluator=quadratic",
        "task.rollouts=200",
        "task.initial_random=2",
        "optimizer=random",
        "executor.workers=2",
    ]
    process = cli(tmp_path, *overrides, sleep_s=0.2)
    wait_for_rows(tmp_path, 3, process)
    os.killpg(process.pid, signal.SIGINT)
    out, err = process.communicate(timeout=60)
    assert process.returncode == 130, err
    assert f"task.resume={tmp_path}" in err and "Traceback" not in err
    rows = journal_rows(tmp_path)
    assert 3 <= len(rows) < 200 and [r["index"] for r in rows] == list(range(len(rows)))
    assert (tmp_path / CONFIG_FILE).exists() and not (tmp_path / SUMMARY_FILE).exists()


@pytest.mark.slow
def test_a_crashing_worker_is_retried_then_recorded_and_the_campaign_completes(tmp_path):
    cfg = compose_run(
        "task.evaluator=crashing",
        "optimizer=random",
        "task.rollouts=12",
        "task.initial_random=2",
        "executor.workers=2",
        "seed=3",
    )
    run_task(cfg, tmp_path)
    rows = journal_rows(tmp_path)
    crashed = [r for r in rows if r["failed"]]
    assert len(rows) == 12 and crashed
    assert all("died twice" in r["failure_reason"] and r["cost"] == 100.0 for r in crashed)
    assert "retrying it once" in (tmp_path / "campaign.log").read_text()


@pytest.mark.slow
def test_the_console_shows_progress_warnings_and_result_and_the_log_keeps_the_rest(tmp_path):
    process = cli(
        tmp_path, "task.evaluator=crashing", "optimizer=random", "task.rollouts=12",
        "task.initial_random=2", "executor.workers=2", "seed=3", *TIGHT_KNEE,
    )
    out, err = process.communicate(timeout=300)
    assert process.returncode == 0, err
    console = out + err
    log = (tmp_path / "campaign.log").read_text()
    for info in ("proposal rejected before its rollout: ", ") failed: worker process died twice"):
        assert info in log and info not in console
    assert "[INFO]" not in console and " INFO morti_lab.campaign.loop: " in log
    assert "[WARNING] - worker died (exit code 3) in job" in console
    assert "campaign 12/12 [" in err and "  rejected " in err and "best cost " in out


@pytest.mark.slow
def test_a_short_mujoco_campaign_and_the_replay_of_its_best_gait(tmp_path):
    timing = ["rollout.entrainment_s=0.4", "rollout.evaluation_s=0.4"]
    cfg = compose_run(
        "task.rollouts=4", "task.initial_random=2", "executor=serial", *timing, *FAST_SKOPT
    )
    best = run_task(cfg, tmp_path / "campaign")
    rows = journal_rows(tmp_path / "campaign")
    assert len(rows) == 4 and all(r["worker"] for r in rows)
    assert best == min(r["cost"] for r in rows)
    params_file = tmp_path / "campaign" / BEST_PARAMS_FILE
    replay = compose_run("task=rollout", f"task.params_file={params_file}", *timing)
    assert run_task(replay, tmp_path / "replay") == pytest.approx(best, rel=1e-9)
    assert json.loads((tmp_path / "replay" / "result.json").read_text())["cost"] == pytest.approx(
        best, rel=1e-9
    )


def snapshot(run_dir: Path) -> dict[str, bytes]:
    return {str(p.relative_to(run_dir)): p.read_bytes() for p in run_dir.rglob("*") if p.is_file()}


@pytest.fixture(scope="module")
def finished(tmp_path_factory) -> Path:
    """A finished six-rollout campaign (toy evaluator), copied by the tests that damage it."""
    run_dir = tmp_path_factory.mktemp("finished")
    campaign(run_dir, "optimizer=random", "task.rollouts=6", "task.initial_random=2")
    (run_dir / ".hydra").mkdir()
    shutil.copy(run_dir / CONFIG_FILE, run_dir / ".hydra" / "config.yaml")
    return run_dir


def stored(run_dir: Path) -> dict:
    return yaml.safe_load((run_dir / CONFIG_FILE).read_text())


def truncate_config(run_dir: Path) -> None:
    text = (run_dir / CONFIG_FILE).read_text()
    (run_dir / CONFIG_FILE).write_text(text[: text.index("\nparams:")])


def set_cell(path: Path, line: int, column: str, value: str) -> None:
    lines = [line.split(",") for line in path.read_text().splitlines()]
    lines[line - 1][lines[0].index(column)] = value
    path.write_text("".join(",".join(cells) + "\n" for cells in lines))


def lower_budget(run_dir: Path) -> None:
    values = stored(run_dir)
    values["task"]["rollouts"] = 4
    (run_dir / CONFIG_FILE).write_text(yaml.safe_dump(values, sort_keys=False))


def lower_budget_and_cut_the_last_newline(run_dir: Path) -> None:
    values = stored(run_dir)
    values["task"]["rollouts"] = 5
    (run_dir / CONFIG_FILE).write_text(yaml.safe_dump(values, sort_keys=False))
    journal = run_dir / "rollouts.csv"
    journal.write_text(journal.read_text()[:-1])  # the sixth row, complete, counts


DAMAGES = {
    "non-numeric cost": (
        lambda d: set_cell(d / "rollouts.csv", 3, "cost", "abc"),
        r"rollouts.csv, line 3, column cost: 'abc' is not a number",
    ),
    "empty journal": (
        lambda d: (d / "rollouts.csv").write_text(""),
        r"rollouts.csv: is empty",
    ),
    "empty config": (lambda d: (d / CONFIG_FILE).write_text(""), rf"{CONFIG_FILE}: is empty"),
    "scalar config": (
        lambda d: (d / CONFIG_FILE).write_text("42\n"),
        rf"{CONFIG_FILE}: is not a config mapping \(it holds 42\)",
    ),
    "bad YAML": (
        lambda d: (d / CONFIG_FILE).write_text("task: [1,\n  seed: {\n"),
        rf"{CONFIG_FILE}, line 3, column 1: is not valid YAML",
    ),
    "truncated config": (truncate_config, rf"{CONFIG_FILE}: params: missing section"),
    "deleted config": (
        lambda d: (d / CONFIG_FILE).unlink(),
        rf"{CONFIG_FILE}: is missing beside rollouts.csv; .*\.hydra/config.yaml holds the config",
    ),
    "budget below the rows": (
        lower_budget,
        rf"{CONFIG_FILE}: task.rollouts=4 is below the 6 rollouts already in rollouts.csv",
    ),
    "budget below the rows, the last without its newline": (
        lower_budget_and_cut_the_last_newline,
        rf"{CONFIG_FILE}: task.rollouts=5 is below the 6 rollouts already in rollouts.csv",
    ),
}


@pytest.mark.parametrize("case", list(DAMAGES))
@pytest.mark.slow
def test_a_damaged_run_directory_stops_a_resume_before_anything_changes(finished, tmp_path, case):
    damage, message = DAMAGES[case]
    run_dir = tmp_path / "run"
    shutil.copytree(finished, run_dir)
    damage(run_dir)
    before = snapshot(run_dir)
    with pytest.raises(ConfigError, match=message) as checked:
        preflight("morti_lab.conf", [f"task.resume={run_dir}"])
    with pytest.raises(ConfigError, match=message) as resumed:
        run_task(compose_run(f"task.resume={run_dir}", "executor=serial"), tmp_path / "other")
    assert str(checked.value) == str(resumed.value) and "\n" not in str(resumed.value)
    assert str(resumed.value).startswith(str(run_dir))
    assert snapshot(run_dir) == before and not (tmp_path / "other").exists()


def test_a_config_saved_again_with_sorted_keys_resumes(finished, tmp_path):
    run_dir = tmp_path / "run"
    shutil.copytree(finished, run_dir)
    values = stored(run_dir)
    values["task"]["rollouts"] = 8
    (run_dir / CONFIG_FILE).write_text(yaml.safe_dump(values, sort_keys=True))
    run_task(compose_run(f"task.resume={run_dir}", "executor=serial"), tmp_path / "other")
    rows = journal_rows(run_dir)
    assert [r["index"] for r in rows] == list(range(8)) and rows[:6] == journal_rows(finished)


def test_an_unwritable_output_file_stops_a_resume_before_the_first_rollout(finished, tmp_path):
    run_dir = tmp_path / "run"
    shutil.copytree(finished, run_dir)
    lower = stored(run_dir)
    lower["task"]["rollouts"] = 8
    (run_dir / CONFIG_FILE).write_text(yaml.safe_dump(lower, sort_keys=False))
    (run_dir / SUMMARY_FILE).unlink()
    (run_dir / SUMMARY_FILE).mkdir()  # as good as a file that cannot be written
    before = snapshot(run_dir)
    message = rf"{SUMMARY_FILE}: cannot be written \(Is a directory\)"
    with pytest.raises(ConfigError, match=message):
        preflight("morti_lab.conf", [f"task.resume={run_dir}"])
    with pytest.raises(ConfigError, match=message):
        run_task(compose_run(f"task.resume={run_dir}", "executor=serial"), tmp_path / "other")
    assert snapshot(run_dir) == before


def test_the_writability_check_names_a_file_of_an_unwritable_directory(tmp_path, monkeypatch):
    monkeypatch.setattr(os, "access", lambda path, mode: Path(path) != tmp_path)
    with pytest.raises(ConfigError, match=rf"{tmp_path}/rollouts.csv: cannot be created"):
        check_writable(tmp_path, OUTPUT_FILES)


def test_a_concurrent_resume_is_one_line(finished, tmp_path):
    run_dir = tmp_path / "run"
    shutil.copytree(finished, run_dir)
    journal = run_dir / "rollouts.csv"
    header = journal.read_text().splitlines()[0].split(",")
    with Journal(journal, header):  # another campaign holds it
        with pytest.raises(ConfigError, match="rollouts.csv: is being written by another campaign"):
            run_task(compose_run(f"task.resume={run_dir}", "executor=serial"), tmp_path / "other")


def test_sigterm_during_shutdown_lets_the_campaign_finish(tmp_path, monkeypatch):
    close = SerialExecutor.close

    def close_then_sigterm(self: SerialExecutor) -> None:
        os.kill(os.getpid(), signal.SIGTERM)  # lands while the campaign shuts down
        close(self)

    monkeypatch.setattr(SerialExecutor, "close", close_then_sigterm)
    best = campaign(tmp_path, "optimizer=random", "task.rollouts=3", "task.initial_random=1")
    assert json.loads((tmp_path / SUMMARY_FILE).read_text())["best_cost"] == best
    assert (tmp_path / BEST_PARAMS_FILE).exists()


def test_a_stop_counts_the_rows_on_disk_and_a_second_signal_is_held_off(
    tmp_path, monkeypatch, capsys
):
    write = Journal._write
    close = SerialExecutor.close

    def write_then_stop(self: Journal, cells: list[str]) -> None:
        write(self, cells)
        if cells[0] == "2":  # the third row is on disk, the journal has not counted it yet
            raise KeyboardInterrupt

    def close_then_sigterm(self: SerialExecutor) -> None:
        os.kill(os.getpid(), signal.SIGTERM)
        close(self)

    monkeypatch.setattr(Journal, "_write", write_then_stop)
    monkeypatch.setattr(SerialExecutor, "close", close_then_sigterm)
    with pytest.raises(SystemExit) as stopped:
        campaign(tmp_path, "optimizer=random", "task.rollouts=6", "task.initial_random=1")
    assert stopped.value.code == 130
    assert len(journal_rows(tmp_path)) == 3
    assert "campaign stopped: 3 of 6 rollouts" in capsys.readouterr().err
    assert not (tmp_path / SUMMARY_FILE).exists()


@pytest.mark.slow
def test_a_damaged_resume_on_the_command_line_is_one_line_and_exit_2(finished, tmp_path):
    run_dir = tmp_path / "run"
    shutil.copytree(finished, run_dir)
    set_cell(run_dir / "rollouts.csv", 4, "cost", "abc")
    before = snapshot(run_dir)
    process = cli(tmp_path / "other", f"task.resume={run_dir}")
    out, err = process.communicate(timeout=120)
    assert process.returncode == 2
    assert err == (
        f"morti-lab: error: {run_dir}/rollouts.csv, line 4, column cost: 'abc' is not a number\n"
    )
    assert snapshot(run_dir) == before and not (tmp_path / "other").exists()


@pytest.mark.slow
def test_a_run_dir_that_cannot_be_created_is_one_line_and_exit_2(tmp_path):
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    process = cli(blocker / "run", "task=plugins")
    out, err = process.communicate(timeout=120)
    assert process.returncode == 2
    assert err == (
        f"morti-lab: error: hydra.run.dir={blocker}/run: cannot be created: "
        f"{blocker} is not a directory\n"
    )


@pytest.mark.slow
def test_a_resume_into_its_own_run_dir_keeps_the_hydra_config(finished, tmp_path):
    run_dir = tmp_path / "run"
    shutil.copytree(finished, run_dir)
    original = (run_dir / ".hydra" / "config.yaml").read_bytes()
    process = cli(run_dir, f"task.resume={run_dir}", "executor=serial")
    out, err = process.communicate(timeout=120)
    assert process.returncode == 0, err
    assert (run_dir / ".hydra" / "config.yaml").read_bytes() == original
    (resumed,) = (run_dir / ".hydra").glob("resume-*/config.yaml")
    assert yaml.safe_load(resumed.read_text())["task"]["resume"] == str(run_dir)


def resume_cfg(run_dir: Path, *overrides: str):
    """A resume's config as the command line composes it (with its overrides in ``hydra``)."""
    with initialize_config_module("morti_lab.conf", version_base="1.3"):
        return compose(
            "config", overrides=[f"task.resume={run_dir}", *overrides], return_hydra_config=True
        )


@pytest.mark.slow
def test_task_rollouts_extends_a_finished_campaign(finished, tmp_path):
    run_dir = tmp_path / "run"
    shutil.copytree(finished, run_dir)
    preflight("morti_lab.conf", [f"task.resume={run_dir}", "task.rollouts=9"])
    run_task(resume_cfg(run_dir, "task.rollouts=9", "executor=serial"), tmp_path / "other")
    rows = journal_rows(run_dir)
    assert [r["index"] for r in rows] == list(range(9)) and rows[:6] == journal_rows(finished)
    summary = json.loads((run_dir / SUMMARY_FILE).read_text())
    assert summary["n_rollouts"] == 9 and summary["resumed_rows"] == 6
    assert stored(run_dir)["task"]["rollouts"] == 9  # a later plain resume keeps the budget
    run_task(resume_cfg(run_dir, "executor=serial"), tmp_path / "again")
    assert len(journal_rows(run_dir)) == 9


def test_preflight_checks_the_config_the_resume_runs(finished, tmp_path):
    """The stored initial_random=2 counts, not the default 15, against task.rollouts=7."""
    run_dir = tmp_path / "run"
    shutil.copytree(finished, run_dir)
    preflight("morti_lab.conf", [f"task.resume={run_dir}", "task.rollouts=7"])
    with pytest.raises(ConfigError, match=r"^task.rollouts=5: is below the 6 rollouts already"):
        preflight("morti_lab.conf", [f"task.resume={run_dir}", "task.rollouts=5"])


CHANGED = {
    "optimizer=tpe": r"optimizer.name=tpe: .* ran with optimizer.name=random",
    "seed=3": r"seed=3: .* ran with seed=0 ",
    "task.space.hip_offset=[-1,1]": r"task.space.hip_offset=\[-1, 1\]: .* ran with "
    r"task.space.hip_offset=\[-5.0, 5.0\]",
    "cost.failure_penalty=50": r"cost.failure_penalty=50: .* ran with cost.failure_penalty=100.0",
    "gait=pace": r"gait.name=pace: .* ran with gait.name=trot",
    "reflexes=none": r"reflexes.ltd.* ran with reflexes.ltd",
    "task.initial_random=3": r"task.initial_random=3: .* ran with task.initial_random=2 ",
}


@pytest.mark.parametrize("override", list(CHANGED))
@pytest.mark.slow
def test_a_resume_that_changes_a_key_is_one_line_before_anything_is_written(
    finished, tmp_path, override
):
    run_dir = tmp_path / "run"
    shutil.copytree(finished, run_dir)
    before = snapshot(run_dir)
    with pytest.raises(ConfigError, match=CHANGED[override]) as checked:
        preflight("morti_lab.conf", [f"task.resume={run_dir}", override])
    assert "\n" not in str(checked.value) and "may change only task.rollouts" in str(checked.value)
    with pytest.raises(ConfigError, match=CHANGED[override]):
        run_task(resume_cfg(run_dir, override, "executor=serial"), tmp_path / "other")
    assert snapshot(run_dir) == before and not (tmp_path / "other").exists()


@pytest.mark.slow
def test_a_key_given_with_its_stored_value_and_changed_defaults_resume(finished, tmp_path):
    """Only command-line keys are compared: a stored value that is no longer the default
    (seed=0 against seed=7 here) does not stop a plain resume."""
    run_dir = tmp_path / "run"
    shutil.copytree(finished, run_dir)
    values = stored(run_dir)
    values["seed"] = 7  # as if the default had changed since the campaign started
    (run_dir / CONFIG_FILE).write_text(yaml.safe_dump(values, sort_keys=False))
    preflight("morti_lab.conf", [f"task.resume={run_dir}", "optimizer=random", "seed=7"])
    run_task(resume_cfg(run_dir, "optimizer=random", "executor=serial"), tmp_path / "other")
    assert json.loads((run_dir / SUMMARY_FILE).read_text())["n_rollouts"] == 6


TIGHT_KNEE = ["task.space.knee_phase_shift=[0.6,0.628]", "task.space.overswing=[-0.628,0.0]"]
"""A space where about a third of the points leave the knee no room (CpgParams rejects them)."""


def knee_rejects(point: dict) -> bool:
    from morti_lab.cpg.params import CpgParams

    values = {**compose_run().params, **point}
    try:
        CpgParams(**{k: values[k] for k in ("knee_phase_shift", "overswing")})
    except ValueError as error:
        assert "no room to flex and extend" in str(error)
        return True
    return False


def rejected_rows(run_dir: Path) -> list[dict]:
    import csv

    with (run_dir / "rejected.csv").open() as file:
        return list(csv.DictReader(file))


@pytest.mark.parametrize("optimizer", ["random", "tpe"])
@pytest.mark.slow
def test_points_the_cpg_rejects_cost_no_rollout_and_are_counted_apart(
    tmp_path, capsys, optimizer
):
    campaign(
        tmp_path, f"optimizer={optimizer}", "task.rollouts=12", "task.initial_random=3",
        *TIGHT_KNEE,
    )
    rows = journal_rows(tmp_path)
    assert len(rows) == 12 and not any(r["failed"] for r in rows)
    assert not any(knee_rejects(r) for r in rows)  # the journal holds rollouts only
    rejected = rejected_rows(tmp_path)
    assert rejected and all("no room to flex" in r["reason"] for r in rejected)
    assert all(knee_rejects({k: float(r[k]) for k in ("knee_phase_shift", "overswing")})
               for r in rejected)
    summary = json.loads((tmp_path / SUMMARY_FILE).read_text())
    assert summary["n_rejected"] == len(rejected) and summary["n_failed"] == 0
    assert f"rejected {len(rejected)}" in capsys.readouterr().err
    assert "proposal rejected before its rollout" in (tmp_path / "campaign.log").read_text()
    # a resume learns of them from rejected.csv and goes on counting
    run_task(resume_cfg(tmp_path, "task.rollouts=16", "executor=serial"), tmp_path / "other")
    again = json.loads((tmp_path / SUMMARY_FILE).read_text())
    assert again["n_rejected"] == len(rejected_rows(tmp_path)) >= len(rejected)
    assert len(journal_rows(tmp_path)) == 16


@pytest.mark.slow
def test_a_space_the_cpg_rejects_everywhere_stops_with_one_line(tmp_path):
    with pytest.raises(ConfigError, match=r"^task.space=.*500 points in a row that the CPG "
                       r"rejects \(the last: params.knee_phase_shift=.*no room"):
        campaign(
            tmp_path, "optimizer=random", "task.rollouts=3", "task.initial_random=1",
            "task.space.knee_phase_shift=[0.62,0.628]", "task.space.overswing=[-0.628,-0.6]",
        )
    assert journal_rows(tmp_path) == []


@pytest.mark.slow
def test_a_changed_key_on_the_resume_command_line_is_one_line_and_exit_2(finished, tmp_path):
    run_dir = tmp_path / "run"
    shutil.copytree(finished, run_dir)
    before = snapshot(run_dir)
    process = cli(tmp_path / "other", f"task.resume={run_dir}", "seed=3")
    out, err = process.communicate(timeout=120)
    assert process.returncode == 2
    assert err == (
        f"morti-lab: error: seed=3: the campaign in {run_dir} ran with seed=0 ({CONFIG_FILE}); "
        "a resume may change only task.rollouts, task.storage, task.study_name, task.gate and "
        "executor.*\n"
    )
    assert snapshot(run_dir) == before and not (tmp_path / "other").exists()
