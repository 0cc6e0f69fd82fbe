"""The PyBullet backend for robots from a URDF file (A1, Mini Cheetah) against the MuJoCo one:
the same masses, the same feet for the same CPG angles, torque commands clipped as MuJoCo's
control range, the abduction servo, the force-threshold contact, the free mount's extra body
joints, the compiled step and both engines, one-line errors, and 20 s trots (slow)."""

from __future__ import annotations

import dataclasses
import sys

import numpy as np
import pytest
from conftest import pybullet_steps_side_by_side, require
from hydra import compose, initialize_config_module
from hydra.core.global_hydra import GlobalHydra

pb = require("pybullet", "pybullet", required_in_ci=sys.version_info < (3, 12))

from morti_lab.backends.base import Backend, Command  # noqa: E402
from morti_lab.backends.mujoco import MujocoOptions  # noqa: E402
from morti_lab.backends.mujoco_file import make_mujoco  # noqa: E402
from morti_lab.backends.pybullet import PybulletOptions  # noqa: E402
from morti_lab.backends.pybullet_file import PybulletFileBackend, make_pybullet  # noqa: E402
from morti_lab.config import ConfigError, to_container  # noqa: E402
from morti_lab.robots.file_urdf import bullet_urdf, rotors_urdf  # noqa: E402
from morti_lab.robots.world import HeightStep, build_world  # noqa: E402
from morti_lab.run_spec import validate_run  # noqa: E402

HIPS = np.array([0.2, -0.1, 0.15, 0.05])
KNEES = np.array([0.3, 0.1, -0.2, 0.4])
"""CPG-convention angles (rad) off the standing pose, one per leg."""


def config(*overrides: str) -> dict:
    GlobalHydra.instance().clear()
    with initialize_config_module("morti_lab.conf", version_base="1.3"):
        cfg = compose("config", overrides=["task=rollout", *overrides])
    GlobalHydra.instance().clear()
    return {k: v for k, v in to_container(cfg).items() if k != "hydra"}


def file_robot(*overrides: str):
    return validate_run(config(*overrides)).robot.create()


@pytest.fixture(scope="module")
def a1():
    return file_robot("robot=a1")


@pytest.fixture
def bullet(a1):
    backend = make_pybullet(PybulletOptions(), a1, 0)
    yield backend
    backend.close()


def total_mass(backend: PybulletFileBackend) -> float:
    links = range(-1, pb.getNumJoints(backend.body, physicsClientId=backend.client))
    return sum(pb.getDynamicsInfo(backend.body, link, physicsClientId=backend.client)[0]
               for link in links)


def foot_positions(backend: PybulletFileBackend) -> np.ndarray:
    feet = sorted(backend._foot_leg, key=backend._foot_leg.get)
    states = pb.getLinkStates(backend.body, feet, computeForwardKinematics=1,
                              physicsClientId=backend.client)
    return np.array([state[4] for state in states])


def hold(backend: PybulletFileBackend, ticks: int, kp: float = 150.0, kd: float = 3.0):
    """``ticks`` control steps of a PD loop holding the standing pose (torque commands)."""
    command = Command()
    obs = backend.observation
    for _ in range(ticks):
        command.hip_current[:] = -kp * obs.hip_angle - kd * obs.hip_velocity
        command.knee_current[:] = -kp * obs.knee_angle - kd * obs.knee_velocity
        obs = backend.step(command)
    return obs


def test_make_pybullet_gives_the_file_backend_at_the_standing_pose(bullet, a1):
    assert isinstance(bullet, PybulletFileBackend) and isinstance(bullet, Backend)
    assert bullet.control_dt == pytest.approx(0.002)
    obs = bullet.reset(0)
    assert np.all(obs.hip_angle == 0.0) and np.all(obs.knee_angle == 0.0)
    assert obs.body_z == pytest.approx(a1.standing_height + a1.options.initial.drop)
    feet = foot_positions(bullet)
    np.testing.assert_allclose(feet[:, 2], a1.foot_radius + a1.options.initial.drop, atol=1e-6)


def test_every_leg_joint_and_foot_is_found(bullet, a1):
    for leg in a1.legs_map:
        for name in (leg.abduction, leg.hip, leg.knee):
            assert name in bullet.joints
    assert len(bullet._leg_joints) == 12 and len(bullet._all_joints) == 15
    assert sorted(bullet._foot_leg.values()) == [0, 1, 2, 3]
    assert sorted(bullet.rotor_joints) == sorted(f"{name}_rotor" for leg in a1.legs_map
                                                 for name in (leg.abduction, leg.hip, leg.knee))


def test_mass_matches_mujoco_and_only_the_feet_collide(bullet, a1):
    mujoco = make_mujoco(MujocoOptions(), a1, 0)
    assert total_mass(bullet) == pytest.approx(float(mujoco.model.body_mass.sum()), abs=1e-4)
    colliding = {pb.getJointInfo(bullet.body, link, physicsClientId=bullet.client)[12].decode()
                 for link in range(pb.getNumJoints(bullet.body, physicsClientId=bullet.client))
                 if pb.getCollisionShapeData(bullet.body, link, physicsClientId=bullet.client)}
    assert colliding == {leg.foot for leg in a1.legs_map}
    urdf = bullet_urdf(a1)
    assert "<mesh" not in urdf and "<visual" not in urdf


def test_collision_file_keeps_the_primitives_and_never_a_mesh():
    urdf = bullet_urdf(file_robot("robot=a1", "robot.collision=file"))
    assert "<box" in urdf and "<cylinder" in urdf and "<mesh" not in urdf
    cheetah = bullet_urdf(file_robot("robot=mini_cheetah", "robot.collision=file"))
    assert "<mesh" not in cheetah and cheetah.count("<sphere") == 4


def test_the_same_cpg_angles_put_the_feet_where_mujoco_does(bullet, a1):
    import mujoco as mj

    mujoco = make_mujoco(MujocoOptions(), a1, 0)
    mujoco.observation.hip_angle[:] = HIPS
    mujoco.observation.knee_angle[:] = KNEES
    mj.mj_forward(mujoco.model, mujoco.data)
    hips, knees = a1.file_angles(HIPS, KNEES)
    names = {leg.hip: float(a) for leg, a in zip(a1.legs_map, hips, strict=True)}
    names |= {leg.knee: float(a) for leg, a in zip(a1.legs_map, knees, strict=True)}
    obs = bullet.set_joints(names)
    np.testing.assert_allclose(obs.hip_angle, HIPS, atol=1e-12)
    np.testing.assert_allclose(obs.knee_angle, KNEES, atol=1e-12)
    expected = [mujoco.data.xpos[mj.mj_name2id(mujoco.model, mj.mjtObj.mjOBJ_BODY, leg.foot)]
                for leg in a1.legs_map]
    np.testing.assert_allclose(foot_positions(bullet), expected, atol=1e-6)


def test_torque_commands_are_clipped_both_ways_and_a_disabled_hip_gets_none(bullet, a1):
    command = Command()
    command.hip_current[:] = [100.0, -100.0, 5.0, 5.0]
    command.hip_enabled[:] = [True, True, True, False]
    command.knee_current[:] = [100.0, -100.0, -3.0, 2.0]
    obs = bullet.step(command)
    limit = a1.hip_max_torque
    np.testing.assert_array_equal(obs.hip_torque, [limit, -limit, 5.0, 0.0])
    np.testing.assert_array_equal(obs.knee_torque, [a1.knee_max_torque, -a1.knee_max_torque,
                                                    -3.0, 2.0])
    np.testing.assert_array_equal(bullet.applied_controls(), [*obs.hip_torque, *obs.knee_torque])


def test_a_positive_torque_turns_the_joint_the_cpgs_positive_way(bullet):
    bullet.set_joints({"rail_z": 2.0})
    command = Command()
    command.hip_current[:] = 5.0
    command.knee_current[:] = 5.0
    for _ in range(20):
        obs = bullet.step(command)
    assert np.all(obs.hip_velocity > 0.0) and np.all(obs.knee_velocity > 0.0)


def test_it_stands_on_four_feet_with_the_abductions_held(bullet, a1):
    obs = hold(bullet, 400)
    assert not obs.diverged
    assert obs.body_z == pytest.approx(a1.standing_height, abs=0.02)
    assert obs.contact.all()
    weight = total_mass(bullet) * 9.81
    assert bullet.foot_force().sum() == pytest.approx(weight, rel=0.02)
    abductions = [state[0] for state in pb.getJointStates(
        bullet.body, bullet._leg_joints[8:], physicsClientId=bullet.client)]
    np.testing.assert_allclose(abductions, a1.abduction_pose, atol=0.02)


def test_no_contact_in_the_air(bullet):
    bullet.set_joints({"rail_z": 2.0})
    for _ in range(10):
        obs = bullet.step(Command())
    assert not obs.contact.any()
    np.testing.assert_array_equal(obs.foot_pressure, 0.0)


def test_the_free_mount_reads_the_lateral_position_and_the_roll():
    robot = file_robot("robot=a1", "robot.mount=free")
    backend = make_pybullet(PybulletOptions(), robot, 0)
    try:
        assert len(backend._all_joints) == 18 and backend._lateral_and_roll == (3, 4)
        obs = backend.set_joints({"lateral": 0.05, "roll": 0.1})
        assert (obs.body_y, obs.body_roll) == pytest.approx((0.05, 0.1))
        obs = hold(backend, 200)  # drops onto its four feet, which level the body
        assert not obs.diverged and obs.contact.all() and abs(obs.body_roll) < 0.05
    finally:
        backend.close()


def test_folded_armature_leaves_out_the_rotors(a1):
    backend = make_pybullet(PybulletOptions(armature="link"), a1, 0)
    try:
        assert backend.rotor_body is None and not backend.rotor_joints
        assert not hold(backend, 100).diverged
    finally:
        backend.close()
    assert rotors_urdf(a1).count("_rotor\"") >= 12


def test_replayed_controls_reproduce_the_stepped_physics(bullet):
    command, controls = Command(), []
    bullet.reset(0)
    for tick in range(100):
        command.hip_current[:] = 5.0 * np.sin(0.05 * tick + np.arange(4))
        command.knee_current[:] = -3.0
        obs = bullet.step(command)
        controls.append(bullet.applied_controls())
    stepped = obs.knee_angle.copy()
    bullet.reset(0)
    bullet.replay_physics(np.array(controls))
    np.testing.assert_array_equal(bullet.set_joints({}).knee_angle, stepped)


def test_the_compiled_step_around_the_physics_is_the_python_step(a1):
    command = Command()
    command.hip_current[:] = [2.0, -50.0, 30.0, -1.0]
    command.knee_current[:] = [-40.0, 20.0, -2.0, 0.5]
    command.hip_enabled[:] = [True, True, False, True]
    python, kernels = (make_pybullet(PybulletOptions(), a1, 0) for _ in range(2))
    try:
        for _, obs, mine in pybullet_steps_side_by_side(python, kernels, command, 30):
            assert (mine.time, mine.body_x, mine.body_z) == (obs.time, obs.body_x, obs.body_z)
        assert obs.contact.any()
    finally:
        python.close()
        kernels.close()


@pytest.mark.parametrize("mount", ["rail", "free"])
@pytest.mark.slow
def test_both_engines_give_the_same_rollout(mount):
    """control.engine=python steps the backend, compiled runs the compiled loop around
    :meth:`advance`: the same trace."""
    pytest.importorskip("numba")
    from morti_lab.rollout import clear_cache, controller_for, evaluate_with_trace, setup_for
    from morti_lab.rollout.loop import compiled_loop

    traces = {}
    for engine in ("python", "compiled"):
        cfg = config("robot=a1", f"robot.mount={mount}", "backend=pybullet",
                     f"control.engine={engine}", "rollout.entrainment_s=0.4",
                     "rollout.evaluation_s=0.4")
        try:
            setup = setup_for(cfg)
            runner = compiled_loop(setup, controller_for(setup, validate_run(cfg).params))
            assert (runner is not None) == (engine == "compiled")
            result, trace = evaluate_with_trace(cfg, {}, 0)
        finally:
            clear_cache()
        assert not result.failed, result.failure_reason
        traces[engine] = trace.columns
    assert len(traces["python"]["t"]) == 400
    for name, column in traces["python"].items():
        assert np.abs(column - traces["compiled"][name]).max() <= 1e-9, name


def test_bad_input_fails_in_one_line(a1):
    with pytest.raises(ConfigError, match=r"robot\.repair=\[balanceinertia\] fixes it"):
        make_pybullet(PybulletOptions(), file_robot("robot=mini_cheetah", "robot.repair=[]"), 0)
    stepped = dataclasses.replace(a1, world=build_world([HeightStep(0.5, 0.02)]))
    with pytest.raises(ConfigError, match="only a flat floor is built for file robots"):
        make_pybullet(PybulletOptions(), stepped, 0)


@pytest.mark.slow
@pytest.mark.parametrize("mount", ["rail", "free"])
@pytest.mark.parametrize("name", ["a1", "mini_cheetah"])
def test_each_robot_trots_20_s_on_both_backends_and_they_agree(name, mount):
    """A 20 s trot without a fall on each backend, and Morti's parity (tests/test_pybullet.py):
    distance within 25 %, each reflex's activity within 3 points."""
    from morti_lab.rollout import clear_cache, evaluate

    results = {}
    for backend in ("mujoco", "pybullet"):
        try:
            results[backend] = evaluate(
                config(f"robot={name}", f"robot.mount={mount}", f"backend={backend}"), {}, 0)
        finally:
            clear_cache()
    for result in results.values():
        assert not result.failed and result.fell_at_s is None, result.failure_reason
        assert result.sim_time_s == pytest.approx(20.0, abs=0.01)
        assert result.distance_m > 1.0
    mujoco, bullet = results["mujoco"], results["pybullet"]
    assert bullet.distance_m == pytest.approx(mujoco.distance_m, rel=0.25)
    for name, activity in mujoco.reflex_activity.items():
        assert abs(bullet.reflex_activity[name] - activity) <= 3.0, name
