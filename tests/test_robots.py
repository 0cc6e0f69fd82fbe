"""Robots from a file (A1 and Mini Cheetah from pybullet_data's URDFs, or a user's): the leg map
(given and guessed), the standing pose, the compiler's repairs, the one-line errors, the rail and
free mounts (the free mount's trace columns, cost terms and roll fall), the engines' agreement,
a 20 s trot, a short campaign and ``task=robot``."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from conftest import compose_run, require
from omegaconf import OmegaConf

from morti_lab import rollout
from morti_lab.app import run_task
from morti_lab.config import ConfigError
from morti_lab.costs.falls import first_fall_row
from morti_lab.results.journal import read_rows
from morti_lab.results.trace import Trace
from morti_lab.robots.from_file import leg_geometry
from morti_lab.run_spec import validate_run

require("pybullet_data", "pybullet")  # the robots' files ship with pybullet

SHIPPED = ["a1", "mini_cheetah"]
MOUNTS = ["rail", "free"]
SHORT = ["task=rollout", "rollout.entrainment_s=1", "rollout.evaluation_s=1"]


@pytest.fixture(autouse=True)
def fresh_cache():
    rollout.clear_cache()
    yield
    rollout.clear_cache()


def composed(*overrides: str, searchpath: Path | None = None):
    extra = [f"hydra.searchpath=[file://{searchpath}]"] if searchpath is not None else []
    return compose_run(*extra, *overrides)


def plain(*overrides: str, searchpath: Path | None = None) -> dict:
    values = OmegaConf.to_container(composed(*overrides, searchpath=searchpath), resolve=True)
    values.pop("hydra", None)
    return values


def model(*overrides: str):
    return validate_run(composed(*overrides)).robot.create()


def test_a1s_leg_map_is_guessed_from_its_unitree_joint_names():
    a1 = model("robot=a1")
    front_left, hind_right = a1.legs_map[0], a1.legs_map[3]
    assert vars(front_left) == {"abduction": "FL_hip_joint", "hip": "FL_upper_joint",
                                "knee": "FL_lower_joint", "foot": "FL_toe"}
    assert (hind_right.hip, hind_right.foot) == ("RR_upper_joint", "RR_toe")


def test_mini_cheetahs_map_is_its_yaml_and_its_masses_sum_to_the_file():
    cheetah = model("robot=mini_cheetah")
    assert cheetah.legs_map[2].knee == "thigh_hl_to_knee_hl_j"
    masses = cheetah.description()["mass_kg"]
    assert masses["total"] == pytest.approx(sum(cheetah.urdf.masses.values()), abs=1e-3)
    assert masses["body"] + 4 * masses["FL"] == pytest.approx(masses["total"], abs=1e-3)


@pytest.mark.parametrize("name", SHIPPED)
def test_the_standing_pose_puts_each_foot_below_its_hip(name):
    robot = model(f"robot={name}")
    for leg, joints in enumerate(robot.legs_map):
        geometry = leg_geometry(robot.urdf, joints)
        foot = geometry.foot_at(robot.hip_pose[leg], robot.knee_pose[leg])
        assert abs(foot[0] - geometry.hip[0]) < 1e-6  # x: below the hip
        assert foot[2] < geometry.hip[2] - 0.15  # z: a leg's length below it
    assert 0.2 < robot.standing_height < 0.4
    assert robot.fall_height < robot.standing_height


def test_a_wrong_joint_name_is_one_line_with_did_you_mean():
    with pytest.raises(ConfigError, match="did you mean 'abduct_fl_to_thigh_fl_j'"):
        model("robot=mini_cheetah", "robot.legs.FL.hip=abduct_fl_to_thig_fl_j")


def test_a_missing_file_and_a_file_that_is_not_urdf_are_refused(tmp_path):
    with pytest.raises(ConfigError, match="robot.file"):
        model("robot=a1", "robot.file=pybullet_data:a1/a2.urdf")
    text = tmp_path / "robot.urdf"
    text.write_text("<sdf/>")
    with pytest.raises(ConfigError, match="not a URDF file"):
        model("robot=a1", f"robot.file={text}")


def test_mini_cheetah_without_its_repair_names_the_file_and_the_option():
    cfg = plain("robot=mini_cheetah", "robot.repair=[]", *SHORT)
    spec = validate_run(cfg)
    from morti_lab.rollout.setup import setup_for

    with pytest.raises(ConfigError) as raised:
        setup_for(cfg, 0, spec)
    message = str(raised.value)
    assert "mini_cheetah.urdf" in message and "robot.repair=[balanceinertia]" in message
    assert "\n" not in message


def test_morti_keeps_to_its_rail():
    with pytest.raises(ConfigError, match="robot.mount=free: Morti supports rail only"):
        validate_run(composed("robot.mount=free"))
    with pytest.raises(ConfigError, match="robot.mount"):
        validate_run(composed("robot=a1", "robot.mount=boom"))


def test_the_robots_params_search_box_and_fall_height_are_its_own():
    spec = validate_run(composed("robot=a1"))
    assert spec.params.frequency == 2.0 and spec.cost.failure.min_height_m == 0.15
    assert list(spec.task.options.space["hip_amplitude"]) == [5.0, 20.0]
    cheetah = validate_run(composed("robot=mini_cheetah")).task.options.space
    assert list(cheetah["hip_amplitude"]) == [5.0, 15.0]  # its own box, not urdf.yaml's
    assert list(cheetah["hip_offset"]) == [-16.0, 4.0]
    morti = validate_run(composed())
    assert morti.params.frequency != 2.0 and morti.cost.failure.min_height_m == 0.15


@pytest.mark.parametrize("name", SHIPPED)
def test_the_urdfs_meshes_are_kept_for_the_video_and_never_collide_or_weigh(name):
    """task.render shows the robot's own meshes: the URDF's visuals are compiled (group 1),
    without contacts or mass of their own, so the physics is that of the colliders alone."""
    m = rollout.setup_for(plain(f"robot={name}", *SHORT)).backend.model
    meshes = [g for g in range(m.ngeom) if m.geom_type[g] == 7]  # mjGEOM_MESH
    assert m.nmesh > 0 and meshes
    for g in meshes:
        assert m.geom_group[g] == 1 and m.geom_contype[g] == 0 and m.geom_conaffinity[g] == 0
    urdf = model(f"robot={name}").urdf
    assert float(np.sum(m.body_mass)) == pytest.approx(sum(urdf.masses.values()), rel=1e-6)


def test_a_free_mount_records_y_and_roll_and_costs_them():
    free = rollout.evaluate_with_trace(plain("robot=a1", "robot.mount=free", *SHORT), {}, 0)
    rail = rollout.evaluate_with_trace(plain("robot=a1", *SHORT), {}, 0)
    (result, trace), (rail_result, rail_trace) = free, rail
    assert not result.failed and {"roll", "lateral"} <= set(result.terms)
    assert "roll" not in rail_result.terms and "y" not in rail_trace.columns
    roll = np.asarray(trace["roll"])
    assert np.ptp(roll) > 0.1  # deg: a trot rocks about its diagonals
    assert result.raw_terms["roll"] == pytest.approx(
        math.radians(np.ptp(roll[trace["t"] >= 1.0])), rel=0.5)
    assert np.any(np.asarray(trace["y"]) != 0.0)


def test_a_roll_beyond_its_limit_is_a_fall():
    t = np.arange(5) * 0.002
    columns = {"t": t, "x": t, "z": np.full(5, 0.3), "pitch": np.zeros(5),
               "roll": np.array([0.0, 10.0, 50.0, 0.0, 0.0])}
    trace = Trace(columns)
    assert first_fall_row(trace, max_pitch_deg=60.0, min_height_m=0.1, max_roll_deg=45.0) == 2
    assert first_fall_row(trace, max_pitch_deg=60.0, min_height_m=0.1, max_roll_deg=60.0) is None


@pytest.mark.parametrize("name", SHIPPED)
@pytest.mark.parametrize("mount", MOUNTS)
@pytest.mark.slow
def test_the_python_and_compiled_engines_agree(name, mount):
    require("numba", "campaign")
    overrides = [f"robot={name}", f"robot.mount={mount}", *SHORT, "reflexes.lto.margin=0.3",
                 "reflexes.ltd.margin=0.2"]
    compiled = rollout.evaluate_with_trace(plain(*overrides, "control.engine=compiled"), {}, 0)
    python = rollout.evaluate_with_trace(plain(*overrides, "control.engine=python"), {}, 0)
    for name_ in compiled[1].columns:
        np.testing.assert_allclose(compiled[1][name_], python[1][name_], atol=1e-9,
                                   err_msg=name_)
    assert compiled[0].cost == pytest.approx(python[0].cost, abs=1e-9)


@pytest.mark.slow
@pytest.mark.parametrize("name", SHIPPED)
@pytest.mark.parametrize("mount", MOUNTS)
def test_each_robot_trots_20_s_without_a_fall_on_mujoco(name, mount):
    result, trace = rollout.evaluate_with_trace(
        plain("task=rollout", f"robot={name}", f"robot.mount={mount}"), {}, 0)
    assert not result.failed and result.fell_at_s is None
    assert trace["t"][-1] == pytest.approx(20.0, abs=0.01)
    assert result.extra.get("distance_m", trace["x"][-1] - trace["x"][0]) > 2.0


@pytest.mark.slow
@pytest.mark.parametrize(("name", "mount"), [("a1", "rail"), ("mini_cheetah", "free")])
def test_a_short_campaign_on_each_robot(name, mount, tmp_path):
    cost = run_task(composed(
        f"robot={name}", f"robot.mount={mount}", "executor=serial", "task.rollouts=4",
        "task.initial_random=3",
        "rollout.entrainment_s=1", "rollout.evaluation_s=2", "optimizer.acq_optimizer=sampling",
        "optimizer.n_points=300", "optimizer.gp_restarts=0"), tmp_path)
    rows = read_rows(tmp_path / "rollouts.csv")
    assert len(rows) == 4 and math.isfinite(cost)
    space = validate_run(composed(f"robot={name}")).task.options.space
    for row in rows:
        assert space["hip_amplitude"][0] <= float(row["hip_amplitude"]) <= space[
            "hip_amplitude"][1]
    # the paper's figures of the campaign, its best rollout re-run on the campaign's robot
    run_task(composed("task=report", f"task.run={tmp_path}"), tmp_path / "report")
    report = (tmp_path / "report.md").read_text()
    assert "Weighted feedback, median of the first 30" in report
    assert len(list(tmp_path.glob("*.png"))) >= 4


def test_task_robot_prints_the_map_masses_and_standing_height(tmp_path, capsys):
    run_task(composed("task=robot", "robot=a1"), tmp_path)
    out = capsys.readouterr().out
    assert "FL: abduction FL_hip_joint  hip FL_upper_joint" in out
    assert "standing_height_m: 0.30" in out
    described = json.loads((tmp_path / "robot.json").read_text())
    assert described["mass_kg"]["total"] == pytest.approx(12.458, abs=0.01)


def test_a_users_robot_from_a_yaml_file_with_auto_legs_runs(tmp_path):
    folder = tmp_path / "conf" / "robot"
    folder.mkdir(parents=True)
    (folder / "my_a1.yaml").write_text(
        "defaults:\n  - urdf\n  - _self_\nfile: pybullet_data:a1/a1.urdf\n"
        "legs: auto\n")
    cfg = plain("robot=my_a1", *SHORT, searchpath=tmp_path / "conf")
    spec = validate_run(cfg)
    height = spec.robot.create().standing_height
    assert spec.cost.failure.min_height_m == pytest.approx(0.5 * height)  # null: half of it
    result, _ = rollout.evaluate_with_trace(cfg, {}, 0)
    assert not result.failed


def test_bad_robot_options_name_the_key():
    with pytest.raises(ConfigError, match="robot.repair"):
        validate_run(composed("robot=a1", "robot.repair=[balance]"))
