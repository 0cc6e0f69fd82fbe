"""Perturbation plugins on both backends, the seeded random inputs, recovery metrics and the
reflex-ablation report of ``task=compare``."""

from __future__ import annotations

import json
import math

import numpy as np
import pandas as pd
import pytest
from conftest import compose_run, morti_lab_command, plain_run
from hydra import initialize_config_module
from hydra.core.override_parser.overrides_parser import OverridesParser

from morti_lab import registry, rollout
from morti_lab.backends.base import Command
from morti_lab.backends.mujoco import MujocoOptions
from morti_lab.cli_checks import identical_seeds_warning
from morti_lab.config import ConfigError
from morti_lab.cpg.params import CpgParams
from morti_lab.registry import Plugin
from morti_lab.results.summary import JobRow
from morti_lab.robots.mjcf import floor_geoms, morti_mjcf
from morti_lab.robots.world import FrictionPatch, HeightStep, build_world
from morti_lab.run_spec import random_inputs, validate_run

pytest.importorskip("pybullet")

BACKENDS = ("mujoco", "pybullet")
SHORT = ["task=rollout", "rollout.entrainment_s=1", "rollout.evaluation_s=2",
         "rollout.stop_at_fall=false"]
ACTING = {
    "push": ["perturbations=push", "perturbations.push.start_s=1.5",
             "perturbations.push.force=15"],
    "step": ["perturbations=step", "perturbations.step.x=0.4", "perturbations.step.height=0.03"],
    "rough": ["perturbations=rough", "perturbations.rough.start_x=0.4",
              "perturbations.rough.max_height=0.02"],
    "friction": ["perturbations=friction", "perturbations.friction.start_x=0.4",
                 "perturbations.friction.coefficient=0.05"],
    "sensor_dropout": ["perturbations=sensor_dropout", "perturbations.sensor_dropout.start_s=1.5",
                       "perturbations.sensor_dropout.probability=0.5"],
}
"""Each perturbation, set to act within a 3 s rollout."""


def composed(overrides: list[str], hydra: bool = False):
    return compose_run(*overrides, hydra=hydra)


def plain(overrides: list[str]) -> dict:
    return plain_run(*overrides)


def run(overrides: list[str], seed: int = 0):
    setup = rollout.setup_for(plain(overrides), seed)
    trace, diverged = rollout.simulate(setup, rollout.controller_for(setup, CpgParams()), seed,
                                       1.0)
    assert not diverged
    return setup, trace


@pytest.fixture(autouse=True)
def fresh_cache():
    rollout.clear_cache()
    yield
    rollout.clear_cache()


@pytest.mark.slow
def test_every_perturbation_is_registered_and_composes_as_a_list():
    assert registry.names("perturbation") == sorted(ACTING)
    cfg = composed(["task=rollout", "perturbations=[push,friction]"])
    assert list(validate_run(cfg).perturbations) == ["push", "friction"]
    assert validate_run(composed(["task=rollout"])).perturbations == {}
    assert validate_run(composed(["task=rollout", "perturbations=none"])).perturbations == {}


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("name", sorted(ACTING))
@pytest.mark.slow
def test_each_perturbation_acts_on_each_backend_and_is_in_the_trace(backend, name):
    base = [*SHORT, f"backend={backend}"]
    _, undisturbed = run(base)
    _, trace = run([*base, *ACTING[name]])
    column = trace[f"perturbation_{name}"]
    assert (column != 0).any() and (column == 0).any()
    assert f"perturbation_{name}" not in undisturbed.columns
    acting = np.flatnonzero(column != 0)[0]
    first_change = np.flatnonzero(
        np.any([trace[c] != undisturbed[c] for c in ("x", "z", "pitch", "contact_FL",
                                                        "contact_HL")], axis=0))
    assert len(first_change), "the perturbation changed nothing"
    if name in ("push", "sensor_dropout"):  # timed: the trace is the same up to its onset
        assert first_change[0] >= acting - 1


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.slow
def test_a_push_forward_speeds_the_body_up_and_its_column_holds_the_force(backend):
    base = [*SHORT, f"backend={backend}"]
    _, undisturbed = run(base)
    _, pushed = run([*base, *ACTING["push"], "perturbations.push.duration_s=0.1"])
    column = pushed["perturbation_push"]
    rows = np.flatnonzero(column)
    assert len(rows) == 50 and np.all(column[rows] == 15.0)
    assert pushed["t"][rows[0]] == pytest.approx(1.502)
    end = rows[-1]
    assert pushed["x"][end] - undisturbed["x"][end] > 0.005


def settled_height(backend_name: str, world_features: list, x: float) -> tuple[float, float]:
    """Body height and x of the robot placed at ``x`` with the motors off, after 0.4 s."""
    cfg = plain(["task=rollout", f"backend={backend_name}"])
    spec = validate_run(cfg)
    import dataclasses

    robot = dataclasses.replace(spec.robot.create(), world=build_world(world_features))
    backend = spec.backend.create(robot, 0)
    try:
        if backend_name == "mujoco":
            backend.data.qpos[0] = x
            backend.data.qpos[1] += robot.world.height_at(x)
        else:
            backend.set_joints({"rail_x": x, "rail_z": backend.observation.body_z
                                + robot.world.height_at(x)})
        command = Command()
        command.hip_current[:] = 0.0
        for _ in range(200):
            obs = backend.step(command)
        return obs.body_z, obs.body_x
    finally:
        backend.close()


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("rise", [0.03, -0.03])
@pytest.mark.slow
def test_the_robot_stands_on_a_step_at_its_height(backend, rise):
    flat, _ = settled_height(backend, [], 1.0)
    on_step, _ = settled_height(backend, [HeightStep(0.5, rise)], 1.0)
    assert on_step - flat == pytest.approx(rise, abs=0.003)


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.slow
def test_a_low_friction_patch_lets_the_feet_slide(backend):
    def slide(features: list) -> float:
        cfg = plain(["task=rollout", f"backend={backend}"])
        spec = validate_run(cfg)
        import dataclasses

        robot = dataclasses.replace(spec.robot.create(), world=build_world(features))
        engine = spec.backend.create(robot, 0)
        try:
            command, obs = Command(), engine.observation

            def hold(ticks: int) -> None:  # hips held at 0 by a PD loop, knees on their springs
                for _ in range(ticks):
                    command.hip_current[:] = -40.0 * obs.hip_angle - 2.0 * obs.hip_velocity
                    engine.step(command)

            hold(100)
            start = obs.body_x
            engine.set_body_force(25.0)
            hold(100)
            return obs.body_x - start
        finally:
            engine.close()

    grippy = slide([])
    slippery = slide([FrictionPatch(-1.0, 1.0, 0.02)])
    assert slippery > grippy + 0.01


def test_the_floor_pieces_carry_height_and_friction_into_the_mjcf():
    world = build_world([HeightStep(2.0, 0.02), FrictionPatch(3.0, 4.0, 0.2)])
    assert [(p.start, p.end, p.height, p.friction) for p in world.pieces] == [
        (-20.0, 2.0, 0.0, None), (2.0, 3.0, 0.02, None), (3.0, 4.0, 0.02, 0.2),
        (4.0, 200.0, 0.02, None)]
    spec = validate_run(plain(["task=rollout"]))
    import dataclasses

    robot = dataclasses.replace(spec.robot.create(), world=world)
    dome = robot.options.foot.friction  # the floor outside a patch keeps the dome's friction
    assert [f for _, f in floor_geoms(robot)] == [dome, dome, 0.2, dome]
    xml = morti_mjcf(robot, MujocoOptions().physics())
    assert 'name="floor_2"' in xml and 'type="plane"' not in xml
    assert 'type="plane"' in morti_mjcf(spec.robot.create(), MujocoOptions().physics())


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.slow
def test_missed_contacts_read_no_contact_while_the_dropout_lasts(backend):
    _, trace = run([*SHORT, f"backend={backend}", "perturbations=sensor_dropout",
                    "perturbations.sensor_dropout.start_s=1.5",
                    "perturbations.sensor_dropout.probability=1",
                    "perturbations.sensor_dropout.mode=missed"])
    t = trace["t"]
    during = (t >= 1.51) & (t < 2.49)
    assert not trace.legs("contact")[during].any()
    assert np.all(trace["perturbation_sensor_dropout"][during] == 4)
    assert trace.legs("contact")[t > 2.6].any()


def test_stuck_contacts_repeat_the_last_reading():
    _, trace = run([*SHORT, "perturbations=sensor_dropout",
                    "perturbations.sensor_dropout.start_s=1.5",
                    "perturbations.sensor_dropout.probability=1",
                    "perturbations.sensor_dropout.mode=stuck"])
    t = trace["t"]
    during = trace.legs("contact")[(t >= 1.51) & (t < 2.49)]
    assert (during == during[0]).all()


@pytest.mark.slow
def test_a_perturbation_that_is_not_enabled_stays_off_but_its_options_are_checked():
    cfg = plain(["task=rollout", "+perturbations.push.force=5"])
    assert validate_run(cfg).perturbations == {}
    with pytest.raises(ConfigError, match=r"perturbations\.push\.forcee=5: unknown key"):
        validate_run(plain(["task=rollout", "+perturbations.push.forcee=5"]))


def test_backend_without_the_feature_refuses_the_perturbation_in_one_line(monkeypatch):
    mujoco = registry.get("backend", "mujoco")
    bare = Plugin("backend", "bare", mujoco.factory, mujoco.schema, "tests", extra={})
    monkeypatch.setitem(registry._PLUGINS["backend"], "bare", bare)
    cfg = plain(["task=rollout", "perturbations=push"])
    cfg["backend"]["name"] = "bare"
    with pytest.raises(ConfigError) as raised:
        validate_run(cfg)
    message = str(raised.value)
    assert message.startswith("perturbations.push=on: backend 'bare' cannot apply it")
    assert "\n" not in message


def test_an_out_of_range_option_names_the_key():
    with pytest.raises(ConfigError, match=r"perturbations\.friction\.end_x=2"):
        validate_run(plain(["task=rollout", "perturbations=friction",
                            "perturbations.friction.end_x=2"]))


RANDOM_INPUTS = {
    "robot.initial.perturbation": ["robot.initial.perturbation=2"],
    "robot.foot.pressure_noise": ["robot.foot.pressure_noise=1"],
    "perturbations.sensor_dropout": ACTING["sensor_dropout"],
    "perturbations.push": [*ACTING["push"], "perturbations.push.count=2",
                           "perturbations.push.end_s=2.9", "perturbations.push.duration_s=0.1"],
    "perturbations.rough": ACTING["rough"],
}


@pytest.mark.parametrize("key", sorted(RANDOM_INPUTS))
@pytest.mark.slow
def test_two_seeds_differ_when_a_random_input_is_on(key):
    overrides = [*SHORT, *RANDOM_INPUTS[key]]
    assert random_inputs(validate_run(plain(overrides))) == [key]
    _, first = run(overrides, seed=0)
    _, second = run(overrides, seed=1)
    _, again = run(overrides, seed=0)
    assert any(not np.array_equal(first[c], second[c]) for c in first.columns)
    assert all(np.array_equal(first[c], again[c]) for c in first.columns)


@pytest.mark.parametrize("extra", [[], ["perturbations=[push,step,friction]"]])
@pytest.mark.slow
def test_seeds_are_bit_identical_when_no_random_input_is_on(extra):
    overrides = [*SHORT, *extra]
    assert random_inputs(validate_run(plain(overrides))) == []
    _, first = run(overrides, seed=0)
    _, second = run(overrides, seed=7)
    assert all(np.array_equal(first[c], second[c]) for c in first.columns)


def warning_for(line: list[str]) -> str | None:
    parsed = OverridesParser.create().parse_overrides(line)
    with initialize_config_module("morti_lab.conf", version_base="1.3"):
        return identical_seeds_warning(line, parsed)


@pytest.mark.slow
def test_a_seed_sweep_without_random_inputs_warns_in_one_line():
    message = warning_for(["task=rollout", "seed=0,1,2"])
    assert message is not None and "identical" in message and "\n" not in message
    assert warning_for(["task=rollout", "seed=0,1,2", "robot.foot.pressure_noise=0.5"]) is None
    assert warning_for(["task=rollout", "reflexes=all,none"]) is None
    assert warning_for(["task=campaign", "seed=0,1"]) is None  # the seed drives the optimiser
    assert warning_for(["experiment=reflex_ablation"]) is None  # its preset turns noise on
    seeds = warning_for(["task=rollout", "task.seeds=[0,1]"])
    assert seeds is not None and seeds.startswith("task.seeds names several seeds")
    assert warning_for(["experiment=reflex_ablation", "robot.initial.perturbation=0",
                        "robot.foot.pressure_noise=0"]) is not None


@pytest.mark.slow
def test_recovery_metrics_land_in_result_json(tmp_path):
    result = rollout.evaluate(plain([*SHORT, *ACTING["push"]]), {}, 0, tmp_path)
    written = json.loads((tmp_path / "result.json").read_text())["recovery"]
    assert written == json.loads(json.dumps(result.recovery))
    assert written["perturbations"] == 1
    assert set(written) >= {"fell", "phase_relock_s", "footfall_relock_s", "relocked",
                            "reflex_after_etd", "reflex_after_total"}
    assert written["reflex_after_total"] == pytest.approx(
        sum(written[f"reflex_after_{r}"] for r in ("ltd", "etd", "eto", "lto")))
    frame = pd.read_csv(tmp_path / "trace.csv")
    assert (frame["perturbation_push"] == 15.0).sum() == 100


def test_relock_time_is_measured_from_the_onset_until_the_error_stays_low():
    from morti_lab.costs.recovery import relock_time

    t = np.arange(0.0, 5.0, 0.01)
    error = np.where((t >= 1.0) & (t < 1.7), 0.3, 0.02)
    assert relock_time(t, error, 1.0, math.inf) == pytest.approx(0.7)
    assert relock_time(t, np.full_like(t, 0.02), 1.0, math.inf) == 0.0
    assert relock_time(t, np.where(t > 4.5, 0.3, 0.0), 1.0, math.inf) is None


def row(job: int, reflexes: str, perturbation: str, seed: int, distance: float, fell: bool
        ) -> JobRow:
    from pathlib import Path

    return JobRow(job, "completed", Path(f"/nowhere/{job}"),
                  {"reflexes": reflexes, "perturbations": perturbation, "seed": str(seed)},
                  {"distance_m": distance, "cost": 1.0, "recovery.fell": fell})


def test_the_ablation_table_gives_mean_sd_fall_rate_and_distance_lost():
    from morti_lab.results import ablation

    rows = [
        row(0, "all", "none", 0, 2.0, False), row(1, "all", "none", 1, 2.2, False),
        row(2, "all", "push", 0, 1.5, False), row(3, "all", "push", 1, 1.9, True),
        row(4, "none", "none", 0, 1.0, False), row(5, "none", "none", 1, 1.0, False),
        row(6, "none", "push", 0, 0.8, True), row(7, "none", "push", 1, 0.6, True),
    ]
    assert ablation.is_ablation(rows)
    from morti_lab.results.summary import DISTANCE_LOST, add_distance_lost

    add_distance_lost(rows)  # what summary.collect does for a sweep over perturbations
    assert [r.figures[DISTANCE_LOST] for r in rows] == pytest.approx(
        [0.0, 0.0, 0.5, 0.3, 0.0, 0.0, 0.2, 0.4])
    frame = ablation.job_frame(rows)
    assert frame["distance_lost_m"].tolist() == pytest.approx(
        [0.0, 0.0, 0.5, 0.3, 0.0, 0.0, 0.2, 0.4])
    table = ablation.ablation_table(frame).set_index(["reflexes", "perturbation"])
    assert table.loc[("all", "push"), "fall_rate"] == 0.5
    assert table.loc[("none", "push"), "fall_rate"] == 1.0
    assert table.loc[("all", "push"), "distance_lost_m_mean"] == pytest.approx(0.4)
    assert table.loc[("all", "push"), "distance_lost_m_sd"] == pytest.approx(math.sqrt(0.02))
    assert "±" in ablation.printable(ablation.ablation_table(frame))["distance_m"][0]


@pytest.mark.slow
def test_compare_reports_an_ablation_sweep_with_figures_and_push_traces(tmp_path):

    sweep = tmp_path / "sweep"
    tiny = ["rollout.entrainment_s=1", "rollout.evaluation_s=1.5", "task.write_trace=false",
            "++perturbations.push.start_s=1.2", "robot.foot.pressure_noise=0.5"]

    swept = morti_lab_command(tmp_path, "-m", "task=rollout", "reflexes=all,none",
                              "perturbations=none,push", "seed=0,1",
                              "++perturbations.push.force=15", *tiny, f"hydra.sweep.dir={sweep}")
    assert swept.returncode == 0, swept.stderr
    assert "identical" not in swept.stderr
    summary = pd.read_csv(sweep / "summary.csv")
    assert {"recovery.fell", "recovery.footfall_relock_s", "recovery.reflex_after_etd",
            "recovery.distance_lost_m"} <= set(summary.columns)
    undisturbed = summary[summary["perturbations"] == "none"]
    assert (undisturbed["recovery.distance_lost_m"] == 0).all()
    compared = morti_lab_command(tmp_path, "task=compare", f"task.sweep={sweep}")
    assert compared.returncode == 0, compared.stderr
    assert "reflex ablation (mean ± sd" in compared.stdout
    table = pd.read_csv(sweep / "ablation.csv")
    assert len(table) == 4 and set(table["jobs"]) == {2}
    jobs = pd.read_csv(sweep / "ablation_jobs.csv")
    assert (jobs.loc[jobs["perturbation"] == "none", "distance_lost_m"] == 0).all()
    assert jobs.loc[jobs["perturbation"] == "push", "distance_lost_m"].notna().all()
    for stem in ("ablation", "push_trace"):
        assert (sweep / f"{stem}.png").stat().st_size > 0


@pytest.mark.slow
def test_a_perturbed_campaign_journals_its_recovery(tmp_path):

    from morti_lab.results.journal import RECOVERY_COLUMNS, read_rows

    run_dir = tmp_path / "campaign"
    done = morti_lab_command(
        tmp_path, "task.rollouts=2", "task.initial_random=2", "rollout.entrainment_s=1",
        "rollout.evaluation_s=2", "perturbations=push", "perturbations.push.start_s=1.5",
        "executor=serial", f"hydra.run.dir={run_dir}")
    assert done.returncode == 0, done.stderr
    rows = read_rows(run_dir / "rollouts.csv")
    assert len(rows) == 2 and any(not row["failed"] for row in rows)
    for row in rows:
        assert {f"recovery_{name}" for name in RECOVERY_COLUMNS} <= set(row)
        if not row["failed"]:
            assert row["recovery_relocked"] in (0.0, 1.0)
            assert row["recovery_reflex_after_total"] is not None
    plain_run = tmp_path / "plain"
    done = morti_lab_command(
        tmp_path, "task.rollouts=1", "task.initial_random=1", "rollout.entrainment_s=1",
        "rollout.evaluation_s=1", "executor=serial", f"hydra.run.dir={plain_run}")
    assert done.returncode == 0, done.stderr
    assert not any(c.startswith("recovery_") for c in read_rows(plain_run / "rollouts.csv")[0])
