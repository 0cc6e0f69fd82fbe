"""The rollout task and its campaign entry point: files, determinism, failure rules, the default
trot (slow), and the bench task."""

from __future__ import annotations

import json
import math

import numpy as np
import pandas as pd
import pytest
import toy_reflexes
from conftest import compose_run, plain_run

from morti_lab import LEGS, rollout
from morti_lab.app import run_task
from morti_lab.cpg.params import CpgParams
from morti_lab.results.result import RolloutResult
from morti_lab.results.trace import trace_columns

SHORT = ["task=rollout", "rollout.entrainment_s=1", "rollout.evaluation_s=1"]


def composed(overrides: list[str]):
    return compose_run(*overrides)


def plain(overrides: list[str]) -> dict:
    return plain_run(*overrides)


@pytest.fixture(autouse=True)
def fresh_cache():
    rollout.clear_cache()
    yield
    rollout.clear_cache()


def test_rollout_task_writes_result_and_trace(tmp_path, capsys):
    cost = run_task(composed(SHORT), tmp_path)
    result = RolloutResult.from_json(tmp_path / "result.json")
    assert result.cost == pytest.approx(cost)
    assert result.params["hip_amplitude"] == 16.0
    assert result.sim_time_s == pytest.approx(2.0)
    frame = pd.read_csv(tmp_path / "trace.csv")
    assert list(frame.columns) == trace_columns()
    assert len(frame) == 1000
    np.testing.assert_allclose(np.diff(frame["t"]), 0.002, atol=1e-9)
    assert set(np.unique(frame["contact_FL"])) <= {0.0, 1.0}
    knee = frame[[f"knee_{leg}" for leg in ("FL", "FR", "HL", "HR")]]
    assert knee.min().min() > -1.0 and knee.max().max() < 100.0
    assert (knee.max() > 2 * math.pi).all()  # degrees: a knee angle in radians stays below 2π
    assert "cost" in capsys.readouterr().out


@pytest.mark.slow
def test_a_third_party_reflex_is_recorded_only_where_the_run_enables_it(scratch_registry,
                                                                          tmp_path):
    run_task(composed(SHORT), tmp_path / "before")
    before = (tmp_path / "before" / "trace.csv").read_bytes()
    toy_reflexes.register()  # a plugin installed: the default run writes the same bytes
    rollout.clear_cache()
    run_task(composed(SHORT), tmp_path / "installed")
    run_task(composed([*SHORT, "+reflexes.foot_down.enabled=true"]), tmp_path / "enabled")
    assert (tmp_path / "installed" / "trace.csv").read_bytes() == before
    built_ins = ["ltd", "etd", "eto", "lto"]
    for run, recorded in (("installed", built_ins), ("enabled", [*built_ins, "foot_down"])):
        frame = pd.read_csv(tmp_path / run / "trace.csv")
        assert list(frame.columns) == trace_columns(tuple(recorded)), run
        result = RolloutResult.from_json(tmp_path / run / "result.json")
        assert list(result.reflex_activity) == recorded, run
    frame = pd.read_csv(tmp_path / "enabled" / "trace.csv")
    window = frame[frame["t"] >= 1.0].iloc[:-1]
    share = float(window[[f"reflex_foot_down_{leg}" for leg in LEGS]].to_numpy().mean())
    assert share == pytest.approx(window[[f"contact_{leg}" for leg in LEGS]].to_numpy().mean(),
                                  abs=0.02)  # active while the foot is down (as the reflex saw it)
    assert result.reflex_activity["foot_down"] == pytest.approx(100 * share, abs=0.1)


def test_params_file_overrides_params(tmp_path):
    best = tmp_path / "best_params.yaml"
    best.write_text("hip_amplitude: 12.0\nduty_factor_front: 0.6\n")
    run_task(composed([*SHORT, f"task.params_file={best}"]), tmp_path)
    result = RolloutResult.from_json(tmp_path / "result.json")
    assert result.params["hip_amplitude"] == 12.0
    assert result.params["duty_factor_front"] == 0.6


def test_same_config_and_seed_give_bit_identical_traces():
    cfg = plain(SHORT)
    setup = rollout.setup_for(cfg)
    params = CpgParams()
    first, _ = rollout.simulate(setup, rollout.controller_for(setup, params), 0, 1.0)
    again, _ = rollout.simulate(setup, rollout.controller_for(setup, params), 0, 1.0)
    rollout.clear_cache()
    fresh_setup = rollout.setup_for(cfg)
    fresh, _ = rollout.simulate(fresh_setup, rollout.controller_for(fresh_setup, params), 0, 1.0)
    for name in first.columns:
        assert np.array_equal(first[name], again[name]), name
        assert np.array_equal(first[name], fresh[name]), name


def test_invalid_params_give_a_failed_result_not_an_exception():
    result = rollout.evaluate(plain(SHORT), {"hip_amplitude": 400.0}, 0)
    assert result.failed and result.cost == 100.0
    assert "hip_amplitude" in result.failure_reason


def test_a_fall_before_the_end_of_entrainment_costs_the_penalty(tmp_path):
    # Without hip stiffness the legs splay and the body drops onto the floor.
    cfg = plain([*SHORT, "control.hip_pid.kp=0", "control.hip_pid.kd=0"])
    result = rollout.evaluate(cfg, {}, 0, tmp_path)
    assert result.failed and result.cost == 100.0
    assert result.fell_at_s is not None and result.fell_at_s < 1.0
    frame = pd.read_csv(tmp_path / "trace.csv")
    assert frame["t"].iloc[-1] == pytest.approx(result.fell_at_s, abs=0.01)  # stopped at the fall


def test_diverging_physics_is_a_failed_result(monkeypatch):
    cfg = plain(SHORT)
    setup = rollout.setup_for(cfg)
    original = setup.backend.step

    def poisoned(command):
        setup.backend.data.qvel[0] = math.nan
        return original(command)

    monkeypatch.setattr(setup.backend, "step", poisoned)
    result = rollout.evaluate(cfg, {}, 0)
    assert result.failed and result.cost == 100.0
    assert "diverged" in result.failure_reason


@pytest.mark.slow
def test_default_rollout_trots_forward_for_20_s(tmp_path):
    result = rollout.evaluate(plain(["task=rollout"]), {}, 0, tmp_path)
    assert not result.failed and result.fell_at_s is None
    assert result.sim_time_s == pytest.approx(20.0, abs=0.01)
    frame = pd.read_csv(tmp_path / "trace.csv")
    evaluated = frame[frame["t"] >= 10.0]
    travelled = evaluated["x"].iloc[-1] - evaluated["x"].iloc[0]
    assert result.distance_m == pytest.approx(travelled, rel=0.01, abs=0.005)
    assert result.distance_m > 1.0  # toward +x over the evaluated 10 s, more than ~5 strides
    assert result.extra["speed_m_s"] == pytest.approx(result.distance_m / 10.0, rel=1e-3)
    together = (
        (evaluated["contact_FL"] == evaluated["contact_HR"]).mean()
        + (evaluated["contact_FR"] == evaluated["contact_HL"]).mean()
    ) / 2
    apart = (evaluated["contact_FL"] == evaluated["contact_FR"]).mean()
    assert together > 0.7 and together > apart  # trot: diagonal legs in contact together


@pytest.mark.slow
def test_bench_task_writes_bench_json(tmp_path):
    run_task(
        composed(
            ["task=bench", "rollout.entrainment_s=0.5", "rollout.evaluation_s=0.5",
             "task.repeats=1"]
        ),
        tmp_path,
    )
    bench = json.loads((tmp_path / "bench.json").read_text())
    assert bench["backend"] == "mujoco" and bench["ticks"] == 500
    assert bench["simulated_s"] == pytest.approx(1.0) and bench["physics_steps"] == 1000
    assert bench["realtime_factor"] == pytest.approx(1.0 / bench["rollout_wall_s"])
    ratio = bench["rollout_wall_s"] / bench["physics_only_wall_s"]
    assert bench["overhead_ratio"] == pytest.approx(ratio)
    assert bench["physics_step_us"] == pytest.approx(1e3 * bench["physics_only_wall_s"])
    per_tick_us = 1e6 * bench["rollout_wall_s"] / bench["ticks"]
    parts = ("controller_tick_us", "backend_step_us", "recorder_tick_us")
    assert all(0.0 < bench[part] < 5 * per_tick_us for part in parts)
