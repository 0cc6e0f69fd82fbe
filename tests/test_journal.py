"""The campaign journal: durable appends, exact round trips, torn-tail repair, one writer, the
reflex columns of a campaign."""

from __future__ import annotations

import math
import os

import pytest
import toy_evaluators  # noqa: F401  (registers task.evaluator=quadratic)
from conftest import compose_run

from morti_lab.app import run_task
from morti_lab.config import ConfigError
from morti_lab.results.journal import (
    Journal,
    JournalError,
    checked_rows,
    journal_columns,
    outcome_row,
    read_rows,
)
from morti_lab.results.result import RolloutResult
from morti_lab.run_spec import validate_run

COLUMNS = journal_columns(["hip_offset", "overswing"], ["distance", "pitch"], ["ltd", "etd"])


def result(cost: float, failed: bool = False) -> RolloutResult:
    return RolloutResult(
        cost=cost,
        terms={"distance": cost * 0.7, "pitch": cost * 0.3},
        raw_terms={},
        failed=failed,
        fell_at_s=3.25 if failed else None,
        distance_m=math.nan if failed else 5.4,
        normalized_torque=1.02,
        reflex_activity={"ltd": 7.0, "etd": 5.0},
        params={},
        sim_time_s=20.0,
        wall_time_s=0.4,
        failure_reason="fell" if failed else None,
    )


def row(cost: float, hip_offset: float = 0.1, failed: bool = False) -> dict:
    params = {"hip_offset": hip_offset, "overswing": 1 / 3}
    return outcome_row(result(cost, failed), params, "host/12", 0.41, 1_800_000_000.25)


def test_columns_follow_the_documented_order():
    assert COLUMNS == [
        "index",
        "hip_offset",
        "overswing",
        "cost",
        "term_distance",
        "term_pitch",
        "failed",
        "fell_at_s",
        "distance_m",
        "x_body_m",
        "normalized_torque",
        "reflex_ltd",
        "reflex_etd",
        "started_at",
        "wall_time_s",
        "worker",
        "failure_reason",
    ]


def test_rows_round_trip_exactly(tmp_path):
    path = tmp_path / "rollouts.csv"
    with Journal(path, COLUMNS) as journal:
        first = journal.append(row(2.59))
        journal.append(row(100.0, hip_offset=-4.999999999999999, failed=True))
    assert first["index"] == 0
    with Journal(path, COLUMNS) as journal:
        rows = journal.rows
    assert [r["index"] for r in rows] == [0, 1]
    assert rows[0]["overswing"] == 1 / 3 and rows[1]["hip_offset"] == -4.999999999999999
    assert rows[0]["term_distance"] == 2.59 * 0.7
    assert rows[0]["failed"] is False and rows[1]["failed"] is True
    assert rows[0]["fell_at_s"] is None and rows[1]["fell_at_s"] == 3.25
    assert rows[1]["distance_m"] is None
    assert rows[1]["failure_reason"] == "fell" and rows[0]["failure_reason"] is None
    assert rows[0]["worker"] == "host/12" and rows[0]["started_at"] == 1_800_000_000.25


def test_a_journal_from_before_the_start_column_goes_on_without_it(tmp_path):
    path = tmp_path / "rollouts.csv"
    older = [c for c in COLUMNS if c != "started_at"]
    with Journal(path, older) as journal:
        journal.append(row(3.0))
    assert checked_rows(path, COLUMNS)[0]["cost"] == 3.0
    with Journal(path, COLUMNS) as journal:
        assert journal.append(row(4.0))["index"] == 1
    assert path.read_text().splitlines()[0].split(",") == older
    assert [r["cost"] for r in read_rows(path)] == [3.0, 4.0]


def test_each_row_is_on_disk_when_append_returns(tmp_path):
    path = tmp_path / "rollouts.csv"
    journal = Journal(path, COLUMNS)
    journal.append(row(3.0))
    assert len(path.read_text().splitlines()) == 2
    journal.close()


def test_a_torn_last_line_is_dropped_on_open(tmp_path):
    path = tmp_path / "rollouts.csv"
    with Journal(path, COLUMNS) as journal:
        journal.append(row(3.0))
        journal.append(row(4.0))
    text = path.read_text()
    path.write_text(text[: len(text) - 9])
    with Journal(path, COLUMNS) as journal:
        assert len(journal) == 1
        assert journal.append(row(5.0))["index"] == 1
    with Journal(path, COLUMNS) as journal:
        assert [r["cost"] for r in journal.rows] == [3.0, 5.0]


def test_a_journal_of_other_columns_is_refused(tmp_path):
    path = tmp_path / "rollouts.csv"
    Journal(path, COLUMNS).close()
    with pytest.raises(JournalError, match="line 1: columns overswing, term_pitch.* not written"):
        Journal(path, journal_columns(["hip_offset"], ["distance"], ["ltd"]))


def test_only_one_writer_at_a_time(tmp_path):
    path = tmp_path / "rollouts.csv"
    with Journal(path, COLUMNS):
        with pytest.raises(JournalError, match="another campaign"):
            Journal(path, COLUMNS)
    Journal(path, COLUMNS).close()


def written(path, *costs: float) -> str:
    with Journal(path, COLUMNS) as journal:
        for cost in costs:
            journal.append(row(cost))
    return path.read_text()


@pytest.mark.parametrize(
    ("damage", "message"),
    [
        (
            lambda lines: lines[:2] + [lines[2].replace(",4.0,", ",abc,", 1)] + lines[3:],
            "line 3, column cost: 'abc' is not a number",
        ),
        (lambda lines: lines[1:], "line 1: is not a header"),
        (
            lambda lines: [lines[0] + ",extra"] + [line + ",1" for line in lines[1:]],
            "line 1: column extra not written by this campaign",
        ),
        (
            lambda lines: [lines[0].replace(",term_pitch", "")] + lines[1:],
            "line 1: no column term_pitch",
        ),
        (
            lambda lines: [lines[0] + ",a,b"] + [line + ",1,2" for line in lines[1:]],
            "line 1: columns a, b not written by this campaign",
        ),
        (
            lambda lines: [lines[0] + ",cost"] + [line + ",1" for line in lines[1:]],
            "line 1: column cost twice",
        ),
        (
            lambda lines: lines[:1] + [lines[1].replace(",false,", ",maybe,")] + lines[2:],
            "line 2, column failed: 'maybe' is not true or false",
        ),
        (
            lambda lines: lines[:1] + [lines[1].replace("0,", "7,", 1)] + lines[2:],
            "line 2, column index: index 7, expected 0",
        ),
        (
            lambda lines: lines[:1] + [lines[1] + ",1"] + lines[2:],
            f"line 2: {len(COLUMNS) + 1} cells, the header has {len(COLUMNS)}",
        ),
        (lambda lines: [], "is empty"),
    ],
)
def test_a_damaged_journal_is_refused_naming_line_and_column(tmp_path, damage, message):
    path = tmp_path / "rollouts.csv"
    lines = written(path, 3.0, 4.0).splitlines()
    damaged = "".join(f"{line}\n" for line in damage(lines))
    path.write_text(damaged)
    with pytest.raises(JournalError, match=message.replace("(", r"\(")) as error:
        Journal(path, COLUMNS)
    assert str(error.value).startswith(f"{path}")
    assert "\n" not in str(error.value) and path.read_text() == damaged


def test_a_journal_whose_columns_are_in_another_order_is_accepted(tmp_path):
    path = tmp_path / "rollouts.csv"
    written(path, 3.0)
    reordered = [COLUMNS[0], *reversed(COLUMNS[1:])]
    with Journal(path, reordered) as journal:
        assert journal.columns == COLUMNS  # appends follow the file's order
        journal.append(row(5.0))
    with Journal(path, COLUMNS) as journal:
        assert [r["cost"] for r in journal.rows] == [3.0, 5.0]


def test_a_complete_last_row_without_its_newline_is_kept(tmp_path):
    path = tmp_path / "rollouts.csv"
    text = written(path, 3.0, 4.0)
    path.write_text(text[:-1])
    with Journal(path, COLUMNS) as journal:
        assert [r["cost"] for r in journal.rows] == [3.0, 4.0]
        journal.append(row(5.0))
    assert path.read_text() == written(tmp_path / "fresh.csv", 3.0, 4.0, 5.0)


def test_every_append_is_fsynced(tmp_path, monkeypatch):
    path = tmp_path / "rollouts.csv"
    journal = Journal(path, COLUMNS)
    synced: list[int] = []
    monkeypatch.setattr(os, "fsync", lambda fd: synced.append(fd))
    journal.append(row(3.0))
    journal.append(row(4.0))
    assert synced == [journal._file.fileno()] * 2
    journal.close()


@pytest.mark.slow
def test_a_campaign_journals_the_reflexes_its_rollouts_record(third_party_reflex, tmp_path):
    """The reflex columns follow the trace's rule (the built-ins, and a third party's reflex
    only where the campaign enables it), when the campaign starts and when it resumes."""
    short = ["task.evaluator=quadratic", "executor=serial", "task.rollouts=2",
             "task.initial_random=1"]
    enable = f"+reflexes.{third_party_reflex}.enabled=true"
    run_task(compose_run(*short, "optimizer=random"), tmp_path / "off")
    run_task(compose_run(*short, "optimizer=random", enable), tmp_path / "on")
    built_ins = ["reflex_ltd", "reflex_etd", "reflex_eto", "reflex_lto"]
    for run, recorded in (("off", built_ins), ("on", [*built_ins, f"reflex_{third_party_reflex}"])):
        journal = tmp_path / run / "rollouts.csv"
        header = journal.read_text().splitlines()[0].split(",")
        assert [c for c in header if c.startswith("reflex_")] == recorded, run
        run_task(compose_run(f"task.resume={tmp_path / run}", "executor=serial"), tmp_path / run)
        assert len(read_rows(journal)) == 2
    objectives = [*short, "optimizer=nsga2", f"task.objectives=[cost,reflex_{third_party_reflex}]"]
    with pytest.raises(ConfigError, match=f"reflex_{third_party_reflex}.*is no journal column"):
        validate_run(compose_run(*objectives))
    assert validate_run(compose_run(*objectives, enable)).task.options.multi_objective
