"""``robot.randomize``: the rig's non-idealities drawn per rollout around their values (seeded,
each key from its own stream), the rollout's cost the mean over the draws (docs/sim2real.md,
"A campaign over the rig's draws")."""

from __future__ import annotations

import csv

import numpy as np
import pytest
from conftest import morti_lab_command, plain_run

from morti_lab.config import ConfigError
from morti_lab.robots.rig import RigConfig, drawn_rig
from morti_lab.rollout import evaluate, released
from morti_lab.run_spec import validate_run

SHORT = ("rollout.entrainment_s=2", "rollout.evaluation_s=2")


def twin_rig() -> dict:
    return plain_run("robot=morti_rig")["robot"]["rig"]


def test_randomize_is_off_by_default():
    for robot in ("morti", "morti_rig", "a1"):
        assert plain_run(f"robot={robot}")["robot"]["randomize"] == {"spread": 0.0, "draws": 1}


def test_a_draw_stays_within_the_spread_and_keeps_off_keys_off():
    rig = twin_rig()
    for draw in range(20):
        drawn = drawn_rig(rig, 0.2, 0, draw)
        RigConfig(**drawn)
        for key, value in rig.items():
            if not value:
                assert drawn[key] == 0
            else:
                assert abs(drawn[key] - value) <= 0.2 * value + 0.5 * isinstance(value, int)
        assert isinstance(drawn["sensor_latency_ticks"], int)


def test_draws_are_seeded_and_each_key_has_its_own_stream():
    rig = twin_rig()
    assert drawn_rig(rig, 0.2, 3, 1) == drawn_rig(rig, 0.2, 3, 1)
    assert drawn_rig(rig, 0.2, 3, 1) != drawn_rig(rig, 0.2, 3, 2)  # another draw
    assert drawn_rig(rig, 0.2, 3, 1) != drawn_rig(rig, 0.2, 4, 1)  # another seed
    without = drawn_rig({**rig, "backlash_deg": 0.0}, 0.2, 3, 1)
    assert without["rail_friction_n"] == drawn_rig(rig, 0.2, 3, 1)["rail_friction_n"]
    values = [drawn_rig(rig, 0.2, 0, d)["rail_friction_n"] for d in range(200)]
    assert np.mean(values) == pytest.approx(rig["rail_friction_n"], rel=0.03)


@pytest.mark.parametrize("override,key", [("robot.randomize.spread=1.5", "spread"),
                                          ("robot.randomize.draws=0", "draws")])
def test_a_bad_randomize_value_names_its_key(override, key):
    with pytest.raises(ConfigError, match=f"randomize.{key}="):
        validate_run(plain_run("robot=morti_rig", override))


@pytest.mark.slow
def test_a_randomised_rollout_costs_the_mean_over_its_draws():
    cfg = plain_run("robot=morti_rig", "robot.randomize.spread=0.3", "robot.randomize.draws=3",
                   *SHORT)
    with released():
        result = evaluate(cfg, {}, 0)
        again = evaluate(cfg, {}, 0)
        other_params = evaluate(cfg, {"hip_amplitude": 14.0}, 0)
        other_seed = evaluate(cfg, {}, 1)
    assert not result.failed, result.failure_reason
    costs = result.extra["draw_costs"]
    assert len(costs) == 3 and len(set(costs)) == 3  # each draw another rig, another cost
    assert result.cost == pytest.approx(np.mean(costs))
    assert sum(result.terms.values()) == pytest.approx(result.cost)
    assert again.extra["draw_costs"] == costs  # seeded
    assert other_params.extra["draw_rigs"] == result.extra["draw_rigs"]  # every proposal
    assert other_seed.extra["draw_rigs"] != result.extra["draw_rigs"]


@pytest.mark.slow
def test_a_campaign_over_the_draws_journals_their_mean(tmp_path):
    run_dir = tmp_path / "campaign"
    done = morti_lab_command(
        tmp_path, "robot=morti_rig", "robot.randomize.spread=0.2", "robot.randomize.draws=2",
        "task.rollouts=2", "task.initial_random=2", "executor=serial", *SHORT,
        f"hydra.run.dir={run_dir}")
    assert done.returncode == 0, done.stderr
    with (run_dir / "rollouts.csv").open() as handle:
        rows = list(csv.DictReader(handle))
    assert len(rows) == 2
    for row in rows:
        if row["failed"] == "false":  # the mean of the draws' terms sums to their mean cost
            terms = sum(float(v) for k, v in row.items() if k.startswith("term_"))
            assert float(row["cost"]) == pytest.approx(terms, rel=1e-6)
