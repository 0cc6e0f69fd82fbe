"""Worker utilisation from the journal's start times and durations."""

from __future__ import annotations

import pytest

from morti_lab.results.utilisation import utilisation


def rows(*spans: tuple[str, float, float]) -> list[dict]:
    return [{"worker": w, "started_at": s, "wall_time_s": d} for w, s, d in spans]


def test_two_workers_always_busy_have_no_idle_time():
    u = utilisation(rows(("a", 0.0, 1.0), ("b", 0.0, 2.0), ("a", 1.0, 1.0)))
    assert (u.workers, u.window_s, u.busy_s) == (2, 2.0, 4.0)
    assert u.idle_share == 0.0 and u.gap_mean_s == 0.0 and u.gap_max_s == 0.0


def test_gaps_between_a_workers_rollouts_are_idle_time():
    u = utilisation(rows(("a", 0.0, 1.0), ("a", 1.5, 1.0), ("b", 0.0, 1.0), ("b", 2.0, 0.5)))
    assert u.window_s == 2.5 and u.busy_s == 3.5
    assert u.idle_share == pytest.approx(1 - 3.5 / 5.0)
    assert u.gap_mean_s == pytest.approx(0.75) and u.gap_max_s == pytest.approx(1.0)


def test_slots_count_a_worker_that_never_ran_and_rows_without_a_start_are_left_out():
    spans = rows(("a", 10.0, 2.0), ("a", 12.0, 2.0))
    spans.append({"worker": "lost", "started_at": None, "wall_time_s": 0.0})
    assert utilisation(spans).idle_share == 0.0
    assert utilisation(spans, workers=2).idle_share == pytest.approx(0.5)
    assert utilisation([]).workers == 0
