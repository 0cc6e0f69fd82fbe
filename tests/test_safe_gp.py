"""optimizer=skopt_gp_safe: the fall classifier on a toy problem with a known region that falls,
proposals that keep out of that region once it has been seen, a state rebuilt from a journal
that proposes what an uninterrupted run does, in the optimiser and in a resumed campaign; and
the Optuna samplers' fall constraint."""

from __future__ import annotations

import shutil

import numpy as np
import pytest
from conftest import compose_run
from test_campaign import campaign, journal_rows

from morti_lab import registry
from morti_lab.app import run_task
from morti_lab.config import ConfigError, build
from morti_lab.optimizers import SearchSpace
from morti_lab.tasks.campaign import CampaignOptions

SPACE = SearchSpace.from_config(CampaignOptions().space)
LOWS, HIGHS = np.asarray(SPACE.lows), np.asarray(SPACE.highs)
PENALTY = 100.0
CLIFF = 0.6
"""The toy falls where the first parameter, in the unit cube, lies above this."""


def make(seed: int = 0, initial: int = 12, **overrides: object):
    plugin = registry.get("optimizer", "skopt_gp_safe")
    options = build(plugin.schema, {"n_points": 500, **overrides}, "optimizer")
    return plugin.factory(options, SPACE, seed, initial)


def unit(point: dict[str, float]) -> np.ndarray:
    return (np.asarray(SPACE.to_values(point)) - LOWS) / (HIGHS - LOWS)


def at(values: np.ndarray) -> dict[str, float]:
    return SPACE.to_point(LOWS + np.asarray(values) * (HIGHS - LOWS))


def cliff(point: dict[str, float]) -> float:
    """Falls beyond the cliff; walking costs fall towards it, so the best gaits lie beside it."""
    u = unit(point)
    if u[0] > CLIFF:
        return PENALTY
    return float(1.0 + 3.0 * (1.0 - u[0]) + np.sum((u[1:] - 0.5) ** 2))


def run(optimizer, budget: int) -> list[dict[str, float]]:
    points = []
    for _ in range(budget):
        point = optimizer.ask(1)[0]
        optimizer.tell([point], [cliff(point)])
        points.append(point)
    return points


def test_the_classifier_gives_the_region_that_falls_a_high_probability():
    rng = np.random.default_rng(0)
    optimizer = make()
    assert optimizer.fall_probability([at(np.full(6, 0.5))]) is None
    told = [at(u) for u in rng.random((150, 6))]
    optimizer.tell(told, [cliff(p) for p in told])
    inside = [at(np.r_[u0, rest]) for u0 in (0.8, 0.9) for rest in rng.random((5, 5))]
    outside = [at(np.r_[u0, rest]) for u0 in (0.2, 0.3) for rest in rng.random((5, 5))]
    falling, walking = optimizer.fall_probability(inside), optimizer.fall_probability(outside)
    assert np.mean(falling) > 0.7 and min(falling) > 0.35
    assert np.mean(walking) < 0.1 and max(walking) < 0.3
    assert all(0.0 <= p <= 1.0 for p in optimizer.fall_probability(told))


def test_proposals_keep_out_of_a_region_seen_to_fall():
    """After the random rollouts (some of them beyond the cliff) no proposal lies well inside
    the region that falls, although the walking cost falls towards it."""
    optimizer = make(seed=3)
    points = run(optimizer, 40)
    assert any(cliff(p) == PENALTY for p in points[:12])
    proposed = [unit(p)[0] for p in points[12:]]
    assert max(proposed) < CLIFF + 0.1
    assert max(proposed) > CLIFF - 0.15  # it does go up to the cliff, where the best gaits are


def test_the_restriction_and_the_weight_can_be_turned_off():
    with pytest.raises(ConfigError, match="max_fall_probability"):
        make(max_fall_probability=1.5)
    free = make(seed=3, max_fall_probability=1.0, weight_by_walk=False)
    assert len(run(free, 14)) == 14


def test_a_state_rebuilt_from_the_journal_proposes_as_an_uninterrupted_run():
    uninterrupted = make(seed=5)
    points = run(uninterrupted, 24)
    resumed = make(seed=5)
    resumed.tell(points[:17], [cliff(p) for p in points[:17]])
    assert run(resumed, 7) == points[17:]


def test_points_in_flight_are_distinct():
    optimizer = make(seed=1)
    run(optimizer, 14)
    batch = optimizer.ask(3)
    assert len({tuple(p.values()) for p in batch}) == 3


@pytest.mark.slow
def test_a_resumed_campaign_gives_the_rows_of_an_uninterrupted_one(tmp_path):
    options = ("optimizer=skopt_gp_safe", "optimizer.n_points=300", "task.rollouts=22",
               "task.initial_random=8")
    whole, cut = tmp_path / "whole", tmp_path / "cut"
    campaign(whole, *options, evaluator="raising")
    rows = journal_rows(whole)
    assert any(r["failed"] for r in rows[8:]) or any(r["failed"] for r in rows[:8])
    rejected = whole / "rejected.csv"
    assert not rejected.exists() or not rejected.read_text().strip().splitlines()[1:]
    shutil.copytree(whole, cut)
    lines = (cut / "rollouts.csv").read_text().splitlines(keepends=True)
    (cut / "rollouts.csv").write_text("".join(lines[:15]))
    run_task(compose_run(f"task.resume={cut}", "executor=serial"), tmp_path / "hydra")
    names = SPACE.names
    assert [[r[n] for n in names] + [r["cost"]] for r in journal_rows(cut)] == \
        [[r[n] for n in names] + [r["cost"]] for r in rows]


@pytest.mark.parametrize("name", ["tpe", "nsga2"])
def test_optuna_samplers_mark_falls_infeasible(name):
    plugin = registry.get("optimizer", name)
    options = build(plugin.schema, {"constraints": ["fall"]}, "optimizer")
    optimizer = plugin.factory(options, SPACE, 0, 4)
    asked = optimizer.ask(2)
    replayed = [at(np.full(6, 0.9)), at(np.full(6, 0.2))]
    optimizer.tell(asked + replayed, [PENALTY, 3.0, PENALTY, 2.0])
    constraints = [t.constraints for t in optimizer._study.trials]
    assert constraints == [{"fall": 1.0}, {"fall": -1.0}, {"fall": 1.0}, {"fall": -1.0}]
    unconstrained = plugin.factory(build(plugin.schema, {}, "optimizer"), SPACE, 0, 4)
    unconstrained.tell(replayed, [PENALTY, 2.0])
    assert all(not t.constraints for t in unconstrained._study.trials)
    with pytest.raises(ConfigError, match="not a constraint"):
        build(plugin.schema, {"constraints": ["fal"]}, "optimizer")
