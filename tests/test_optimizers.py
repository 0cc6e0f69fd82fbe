"""Optimisers: the search space from config, ask/tell behaviour, resume by re-telling, and
each optimiser beating random search on a known function at the same small budget."""

from __future__ import annotations

import math
import statistics

import pytest
from conftest import require
from toy_evaluators import shifted_sphere

from morti_lab import registry
from morti_lab.config import ConfigError, RangeError, build, build_plugin_config
from morti_lab.optimizers import SearchSpace
from morti_lab.tasks.campaign import CampaignOptions

SPACE = SearchSpace.from_config(CampaignOptions().space)
FAST_SKOPT = {"acq_optimizer": "sampling", "n_points": 500, "gp_restarts": 0}
OPTIONS = {"skopt_gp": FAST_SKOPT, "tpe": {}, "cmaes": {}, "random": {}}
AVAILABLE = [name for name in registry.names("optimizer") if name != "gp"]


def make(name: str, seed: int = 0, initial: int = 5, **overrides: object):
    plugin = registry.get("optimizer", name)
    options = build(plugin.schema, {**OPTIONS.get(name, {}), **overrides}, "optimizer")
    return plugin.factory(options, SPACE, seed, initial)


def minimise(optimizer, budget: int, function=shifted_sphere, workers: int = 1) -> float:
    """Best cost after ``budget`` evaluations, ``workers`` points in flight at a time."""
    best, told, pending = math.inf, 0, []
    while told < budget:
        free = min(workers, budget - told) - len(pending)
        if free > 0:
            pending.extend(optimizer.ask(free))
        point = pending.pop(0)
        cost = function(SPACE, point)
        best = min(best, cost)
        optimizer.tell([point], [cost])
        told += 1
    return best


def test_paper_space_is_table_s6():
    assert SPACE.names == [
        "hip_offset",
        "hip_amplitude",
        "duty_factor_front",
        "duty_factor_hind",
        "knee_phase_shift",
        "overswing",
    ]
    assert SPACE.lows[0] == -5.0 and SPACE.highs[1] == 20.0
    assert SPACE.highs[4] == pytest.approx(0.2 * math.pi)


@pytest.mark.parametrize(
    ("space", "message"),
    [
        ({"hip_ofset": [-5, 5]}, "not a CPG parameter"),
        ({"hip_offset": [5, -5]}, "low < high"),
        ({"hip_offset": [1]}, "[low, high]"),
        ({"duty_factor_front": [0.3, 0.99]}, "bound outside params"),
        ({}, "at least one"),
    ],
)
def test_space_validation_names_the_problem(space, message):
    with pytest.raises(RangeError, match=message.replace("[", r"\[").replace("]", r"\]")):
        SearchSpace.from_config(space)


def test_bad_space_fails_at_composition():
    with pytest.raises(ConfigError, match=r"task\.space\.hip_ofset"):
        build_plugin_config("task", {"name": "campaign", "space": {"hip_ofset": [-5, 5]}}, "task")


@pytest.mark.parametrize("name", AVAILABLE)
@pytest.mark.slow
def test_ask_returns_distinct_points_inside_the_box(name):
    optimizer = make(name)
    points = []
    for _ in range(4):
        batch = optimizer.ask(3)
        assert len(batch) == 3
        points += batch
        optimizer.tell(batch[:2], [shifted_sphere(SPACE, p) for p in batch[:2]])
    assert all(SPACE.contains(p) and list(p) == SPACE.names for p in points)
    assert len({tuple(p.values()) for p in points}) == len(points)
    assert optimizer.n_told == 8 and optimizer.overhead_s > 0 and optimizer.overhead_cpu_s > 0


@pytest.mark.parametrize("name", AVAILABLE)
def test_tell_refuses_a_nan_cost(name):
    optimizer = make(name)
    point = optimizer.ask(1)[0]
    with pytest.raises(ValueError, match="finite"):
        optimizer.tell([point], [math.nan])


@pytest.mark.parametrize("name", AVAILABLE)
def test_state_is_rebuilt_by_telling_journal_rows(name):
    """Telling never-asked points (a journal) then asking continues from that data."""
    first = make(name, seed=1)
    rows = first.ask(6)
    costs = [shifted_sphere(SPACE, p) for p in rows]
    resumed = make(name, seed=2)
    resumed.tell(rows, costs)
    assert resumed.n_told == 6
    following = resumed.ask(2)
    assert all(SPACE.contains(p) for p in following)
    assert not {tuple(p.values()) for p in following} & {tuple(p.values()) for p in rows}


def test_skopt_switches_to_the_model_after_the_initial_points():
    optimizer = make("skopt_gp", initial=4)
    minimise(optimizer, 6, workers=2)
    assert len(optimizer._opt.models) == 1
    assert len(optimizer._opt.yi) == 6


def test_skopt_refits_hyperparameters_only_every_k_updates():
    optimizer = make("skopt_gp", initial=3, hyperparameter_refit_every=3)
    minimise(optimizer, 8)
    assert optimizer._fits == 6
    assert optimizer._opt.models[-1].optimizer is None
    assert str(optimizer._opt.models[-1].kernel_).count("WhiteKernel") == 1
    optimizer.tell(optimizer.ask(1), [1.0])
    assert optimizer._opt.models[-1].optimizer == "fmin_l_bfgs_b"


def test_skopt_models_log1p_of_the_cost_when_asked():
    plain, logged = make("skopt_gp", initial=3), make("skopt_gp", initial=3,
                                                      cost_transform="log1p")
    points = plain.ask(3)
    costs = [0.0, 2.5, 100.0]
    plain.tell(points, costs)
    logged.tell(points, costs)
    assert plain._opt.yi == costs
    assert logged._opt.yi == pytest.approx([math.log1p(c) for c in costs])
    with pytest.raises(ConfigError, match="optimizer.cost_transform"):
        make("skopt_gp", cost_transform="log")
    with pytest.raises(ValueError, match="needs costs >= 0"):  # nothing told
        logged.tell(logged.ask(1), [-0.5])
    assert len(logged._opt.yi) == 3 and not logged._told[3:]


def test_skopt_tells_failures_at_the_worst_walking_cost_when_asked():
    penalty, worst = make("skopt_gp", initial=3), make("skopt_gp", initial=3, failures="worst")
    points = penalty.ask(5)
    penalty.tell(points[:3], [100.0, 2.5, 4.0])
    worst.tell(points[:3], [100.0, 2.5, 4.0])
    assert penalty._opt.yi == [100.0, 2.5, 4.0]
    assert worst._opt.yi == [4.0, 2.5, 4.0]
    worst.tell(points[3:], [7.5, 100.0])  # a new worst raises the earlier failure with it
    assert worst._opt.yi == [7.5, 2.5, 4.0, 7.5, 7.5]
    logged = make("skopt_gp", initial=3, failures="worst", cost_transform="log1p")
    logged.tell(points[:3], [100.0, 2.5, 4.0])
    assert logged._opt.yi == pytest.approx([math.log1p(4.0), math.log1p(2.5), math.log1p(4.0)])
    only_failures = make("skopt_gp", initial=3, failures="worst")
    only_failures.tell(points[:2], [100.0, 100.0])  # nothing walked yet: the penalty
    assert only_failures._opt.yi == [100.0, 100.0]
    with pytest.raises(ConfigError, match="optimizer.failures"):
        make("skopt_gp", failures="best")


def test_skopt_weighs_the_hedge_gains_by_hedge_eta():
    """gp_hedge picks EI, LCB or PI with softmax(eta × gains); the gains are in cost units."""
    assert make("skopt_gp")._opt.eta == 1.0
    optimizer = make("skopt_gp", initial=3, hedge_eta=0.05)
    minimise(optimizer, 5)
    assert optimizer._opt.eta == 0.05 and len(optimizer._opt.gains_) == 3
    with pytest.raises(ConfigError, match="optimizer.hedge_eta"):
        make("skopt_gp", hedge_eta=-1.0)


def test_gp_without_torch_is_a_one_line_error():
    require("optuna", "all")
    try:
        import torch  # noqa: F401
    except ImportError:
        with pytest.raises(ConfigError, match=r"optimizer\.name=gp: .*morti-lab\[gp\]"):
            build_plugin_config("optimizer", {"name": "gp"}, "optimizer")
    else:
        build_plugin_config("optimizer", {"name": "gp"}, "optimizer")


@pytest.mark.slow
@pytest.mark.parametrize("name", [n for n in AVAILABLE if n != "random"])
def test_beats_random_search_at_the_same_budget(name):
    """Median best cost over three seeds on a shifted sphere in the Table S6 box."""
    seeds = range(3)
    budget = 60 if name in ("cmaes", "nsga2") else 25  # evolutionary: generations of 8
    mine = statistics.median(minimise(make(name, seed=s, initial=8), budget) for s in seeds)
    baseline = statistics.median(minimise(make("random", seed=s, initial=8), budget) for s in seeds)
    assert mine < 0.5 * baseline
