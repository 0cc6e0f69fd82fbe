"""summary.csv of a multirun: rows from job directories, override columns, headline figures, and
the Hydra callback that writes it (also when a job fails)."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest
from conftest import python_command

from morti_lab.results import summary

TOY_APP = Path(__file__).parent / "toy_app" / "toy_app.py"


def make_job(
    sweep: Path,
    number: int,
    overrides: list[str],
    result: dict | None = None,
    job_file: bool = True,
    result_name: str = "result.json",
) -> Path:
    """A job folder as Hydra and the callback leave it."""
    job_dir = sweep / str(number)
    (job_dir / ".hydra").mkdir(parents=True)
    (job_dir / ".hydra" / "overrides.yaml").write_text("".join(f"- {o}\n" for o in overrides))
    (job_dir / ".hydra" / "hydra.yaml").write_text(f"hydra:\n  job:\n    num: {number}\n")
    if job_file:
        record = {
            "num": number,
            "status": "completed",
            "overrides": overrides,
            "return_value": (result or {}).get("cost"),
            "wall_time_s": 1.5,
        }
        (job_dir / summary.JOB_FILE).write_text(json.dumps(record))
    if result is not None:
        (job_dir / result_name).write_text(json.dumps(result))
    return job_dir


def read_csv(path: Path) -> list[dict[str, str]]:
    with path.open() as stream:
        return list(csv.DictReader(stream))


ROLLOUT = {
    "cost": 2.6,
    "terms": {"distance": 1.7, "feedback": 0.1},
    "raw_terms": {"distance": 0.19},
    "failed": False,
    "fell_at_s": None,
    "distance_m": 5.3,
    "normalized_torque": 1.1,
    "reflex_activity": {"ltd": 4.0, "etd": 1.0},
    "params": {"hip_amplitude": 16.0},
    "sim_time_s": 20.0,
    "wall_time_s": 3.0,
    "failure_reason": None,
    "extra": {"speed": 0.3},
}


def test_rows_carry_overrides_and_headline_figures(tmp_path: Path) -> None:
    make_job(tmp_path, 0, ["task=rollout", "reflexes=all"], ROLLOUT)
    make_job(tmp_path, 1, ["task=rollout", "reflexes=none"], {**ROLLOUT, "cost": 7.5})
    written = summary.write_summary(tmp_path)
    rows = read_csv(written)
    assert [r["reflexes"] for r in rows] == ["all", "none"]
    assert [float(r["cost"]) for r in rows] == [2.6, 7.5]
    assert rows[0]["job"] == "0" and rows[0]["status"] == "completed"
    assert rows[0]["reflex_activity.ltd"] == "4.0" and rows[0]["distance_m"] == "5.3"
    assert rows[0]["job_wall_time_s"] == "1.5" and rows[0]["return_value"] == "2.6"
    header = list(rows[0])
    assert header[:4] == ["job", "status", "task", "reflexes"]
    assert not any(c.startswith(("params", "raw_terms", "extra")) for c in header)


def test_campaign_figures_win_over_rollout_ones(tmp_path: Path) -> None:
    job_dir = make_job(
        tmp_path,
        0,
        ["optimizer=tpe", "seed=1"],
        {"best_cost": 3.0, "cost": 9.0},
        result_name="campaign.json",
    )
    (job_dir / "result.json").write_text(json.dumps({"cost": 4.0, "distance_m": 2.0}))
    (row,) = summary.collect(tmp_path)
    assert row.figures["best_cost"] == 3.0 and row.figures["cost"] == 9.0
    assert row.figures["distance_m"] == 2.0
    assert row.overrides == {"optimizer": "tpe", "seed": "1"}


def test_jobs_without_job_file_fall_back_to_hydra_files(tmp_path: Path) -> None:
    make_job(tmp_path, 3, ["+extra.key=5", "gait=walk"], ROLLOUT, job_file=False)
    make_job(tmp_path, 4, ["gait=pace"], None, job_file=False)
    rows = summary.collect(tmp_path)
    assert [(r.job, r.status) for r in rows] == [(3, "finished"), (4, "unfinished")]
    assert rows[0].overrides == {"extra.key": "5", "gait": "walk"}


def test_rows_are_ordered_by_job_number_not_by_folder_name(tmp_path: Path) -> None:
    for number in (10, 2, 1):
        make_job(tmp_path, number, [f"seed={number}"], {"cost": float(number)})
    assert [row.job for row in summary.collect(tmp_path)] == [1, 2, 10]


def test_a_sweep_without_jobs_writes_nothing(tmp_path: Path) -> None:
    (tmp_path / "multirun.yaml").write_text("hydra: {}\n")
    assert summary.write_summary(tmp_path) is None
    assert not (tmp_path / summary.SUMMARY_FILE).exists()


@pytest.mark.slow
def test_callback_writes_summary_even_when_a_job_fails(tmp_path: Path) -> None:
    """Hydra's basic sweeper stops with the job's error; the summary still lists every job."""
    sweep = tmp_path / "sweep"
    result = python_command([str(TOY_APP), "-m", "x=1,-99,3", "label=a",
                             f"hydra.sweep.dir={sweep}"], tmp_path, timeout=60)
    assert result.returncode == 1 and "x=-99 is the failing job" in result.stderr
    rows = read_csv(sweep / summary.SUMMARY_FILE)
    assert [(r["job"], r["x"], r["status"]) for r in rows] == [
        ("0", "1", "completed"),
        ("1", "-99", "failed"),
        ("2", "3", "completed"),
    ]
    assert [r["cost"] for r in rows] == ["1.0", "", "1.0"]
    assert "RuntimeError" in json.loads((sweep / "1" / summary.JOB_FILE).read_text())["error"]


def test_a_campaign_outcome_counts_falls_and_the_feedback_change(tmp_path):
    from morti_lab.results.outcomes import campaign_outcome, spread

    costs = [100.0, 5.0, 100.0, 4.0, 2.5, 100.0, 2.8, 2.9]
    feedback = ["", "0.6", "", "0.5", "0.1", "", "0.2", "0.3"]
    lines = ["index,cost,term_feedback,failed"] + [
        f"{i},{c},{f},{str(c >= 100).lower()}"
        for i, (c, f) in enumerate(zip(costs, feedback, strict=True))
    ]
    path = tmp_path / "rollouts.csv"
    path.write_text("\n".join([lines[0], *reversed(lines[1:])]))  # read in index order
    outcome = campaign_outcome(path, initial_random=3, penalty=100.0, target_cost=3.0, block=4)
    assert (outcome.falls, outcome.falls_after_random, outcome.falls_in_first_block) == (3, 1, 2)
    assert outcome.best_cost == 2.5 and outcome.feedback_at_best == 0.1
    assert outcome.feedback_first == 0.55 and outcome.feedback_last == 0.2
    assert outcome.feedback_change == pytest.approx(0.2 / 0.55 - 1) and outcome.feedback_falls
    assert outcome.rollouts_to_target == 5
    assert outcome.goals(3.0) == {"best_at_target": True, "matched_at_best": True,
                                  "feedback_falls": True}
    assert spread([3, 1, 2, float("nan")]) == "2 [1–3]" and spread([]) == "–"
