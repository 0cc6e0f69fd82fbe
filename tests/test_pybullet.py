"""The PyBullet backend against the MuJoCo one: the same masses, limits and passive torques read
through both simulators' APIs, the one-directional knee drive, the FootTile contact, determinism,
divergence, the bench hooks, and rollouts end to end (task=rollout and task=parity)."""

from __future__ import annotations

import json
import math
import sys

import numpy as np
import pytest
from conftest import pybullet_steps_side_by_side, require
from hydra import compose, initialize_config_module
from omegaconf import OmegaConf

# The pybullet extra has wheels for Python < 3.12 only: required in CI there.
pb = require("pybullet", "pybullet", required_in_ci=sys.version_info < (3, 12))

from morti_lab.app import run_task  # noqa: E402
from morti_lab.backends.base import Backend, Command  # noqa: E402
from morti_lab.backends.mujoco import MujocoBackend, MujocoOptions  # noqa: E402
from morti_lab.backends.pybullet import PassiveTorques, PybulletBackend, PybulletOptions  # noqa: E402
from morti_lab.robots.morti import InitialPose, MortiOptions, build_morti  # noqa: E402
from morti_lab.robots.urdf import morti_urdf  # noqa: E402

LEG_JOINTS = ("hip", "knee", "ankle")


@pytest.fixture(scope="module")
def robot():
    return build_morti(MortiOptions())


@pytest.fixture
def bullet(robot):
    backend = PybulletBackend(PybulletOptions(), robot, seed=0)
    yield backend
    backend.close()


@pytest.fixture(scope="module")
def mujoco(robot):
    return MujocoBackend(MujocoOptions(), robot, seed=0)


def mujoco_joint(backend: MujocoBackend, name: str) -> int:
    import mujoco as mj

    return mj.mj_name2id(backend.model, mj.mjtObj.mjOBJ_JOINT, name)


def lift(backend: PybulletBackend, height: float = 3.0) -> None:
    """Raise the body on its rail so that no foot touches the floor (for about 0.7 s of fall)."""
    backend.set_joints({"rail_z": height})


def compose_run(overrides: list[str]):
    with initialize_config_module("morti_lab.conf", version_base="1.3"):
        return compose("config", overrides=overrides)


def test_is_a_backend_with_two_physics_steps_per_control_step(bullet):
    assert isinstance(bullet, Backend)
    assert bullet.control_dt == pytest.approx(0.002)
    assert pb.getPhysicsEngineParameters(physicsClientId=bullet.client)["fixedTimeStep"] == (
        pytest.approx(0.001)
    )


def test_total_mass_matches_mujoco(bullet, mujoco, robot):
    links = range(-1, pb.getNumJoints(bullet.body, physicsClientId=bullet.client))
    bullet_mass = sum(
        pb.getDynamicsInfo(bullet.body, link, physicsClientId=bullet.client)[0] for link in links
    )
    assert bullet_mass == pytest.approx(float(mujoco.model.body_mass.sum()), abs=1e-4)
    assert bullet_mass == pytest.approx(robot.total_mass, abs=1e-4)


def test_segment_masses_and_pitch_inertias_match_mujoco(bullet, mujoco):
    import mujoco as mj

    for leg in ("FL", "HR"):
        for segment, joint in (("femur", "hip"), ("shank", "knee"), ("foot", "ankle")):
            info = pb.getDynamicsInfo(
                bullet.body, bullet.joints[f"{leg}_{joint}"], physicsClientId=bullet.client
            )
            body = mj.mj_name2id(mujoco.model, mj.mjtObj.mjOBJ_BODY, f"{leg}_{segment}")
            assert info[0] == pytest.approx(mujoco.model.body_mass[body])
            assert info[2][1] == pytest.approx(mujoco.model.body_inertia[body][1])


def test_folded_armature_adds_to_the_child_links_and_leaves_out_the_rotors(robot, bullet):
    folded = PybulletBackend(PybulletOptions(armature="link"), robot, seed=0)
    try:
        assert folded.rotor_body is None and not folded.rotor_joints
        assert sorted(bullet.rotor_joints) == sorted(
            f"{leg}_{joint}_rotor" for leg in robot.legs for joint in ("hip", "knee"))
        assert not any(name.endswith("_rotor") for name in bullet.joints)
        motors = robot.options.motors
        for joint, armature in (("FL_hip", motors.hip_armature), ("FL_knee", motors.knee_armature)):
            rotor_mode = pb.getDynamicsInfo(
                bullet.body, bullet.joints[joint], physicsClientId=bullet.client
            )[2][1]
            link_mode = pb.getDynamicsInfo(
                folded.body, folded.joints[joint], physicsClientId=folded.client
            )[2][1]
            assert link_mode == pytest.approx(rotor_mode + armature)
        assert not folded.step(Command()).diverged
    finally:
        folded.close()


def test_joint_limits_match_mujoco(bullet, mujoco):
    for leg in ("FL", "FR", "HL", "HR"):
        for joint in ("knee", "ankle"):
            name = f"{leg}_{joint}"
            info = pb.getJointInfo(bullet.body, bullet.joints[name], physicsClientId=bullet.client)
            low, high = mujoco.model.jnt_range[mujoco_joint(mujoco, name)]
            assert (info[8], info[9]) == pytest.approx((low, high))


def test_the_extension_stop_catches_a_knee_the_spring_snaps_straight(bullet):
    lift(bullet)
    bullet.set_joints({"FL_knee": 0.4, "FL_ankle": 0.4})
    lowest = math.inf
    for _ in range(150):
        obs = bullet.step(Command())
        lowest = min(lowest, float(obs.knee_angle[0]))
    assert not obs.diverged
    assert lowest > -math.radians(1.0)
    assert obs.knee_angle[0] == pytest.approx(0.0, abs=math.radians(1.0))


@pytest.mark.parametrize(
    ("knee", "ankle", "knee_rate", "ankle_rate"),
    [
        (0.3, 0.5, 0.0, 0.0),
        (0.6, 0.7, 1.5, -2.0),
        (0.2, 0.9, -1.0, 3.0),
    ],
)
def test_passive_torques_equal_mujocos_joint_and_tendon_springs(
    mujoco, robot, knee, ankle, knee_rate, ankle_rate
):
    import mujoco as mj

    model, data = mujoco.model, mujoco.data
    mj.mj_resetData(model, data)
    qpos = {"knee": knee, "ankle": ankle}
    qvel = {"knee": knee_rate, "ankle": ankle_rate}
    for joint in ("knee", "ankle"):
        index = mujoco_joint(mujoco, f"FL_{joint}")
        data.qpos[model.jnt_qposadr[index]] = qpos[joint]
        data.qvel[model.jnt_dofadr[index]] = qvel[joint]
    mj.mj_forward(model, data)
    expected = [
        data.qfrc_passive[model.jnt_dofadr[mujoco_joint(mujoco, f"FL_{j}")]]
        for j in ("knee", "ankle")
    ]
    states = [(0.0, 0.0)] * 15
    states[7] = (knee, knee_rate)
    states[11] = (ankle, ankle_rate)
    torques = PassiveTorques.of(robot, PybulletOptions()).torques(states, [0.0] * 12)
    assert [torques[4], torques[8]] == pytest.approx(expected, rel=1e-9, abs=1e-12)


def test_a_deflected_leg_in_the_air_accelerates_as_in_mujoco(bullet, mujoco):
    """The springs act through both simulators' dynamics: the joint speeds one control step
    after releasing a deflected leg agree (armature and stop models differ slightly)."""
    import mujoco as mj

    pose = {"rail_z": 1.0, "FL_knee": 0.5, "FL_ankle": 0.8}
    lift(bullet)
    bullet.set_joints(pose)
    bullet_obs = bullet.step(Command())
    mujoco.reset(0)
    model, data = mujoco.model, mujoco.data
    for name, value in pose.items():
        data.qpos[model.jnt_qposadr[mujoco_joint(mujoco, name)]] = value
    mj.mj_forward(model, data)
    mujoco_obs = mujoco.step(Command())
    for joint in ("knee_velocity", "ankle_velocity"):
        speed = getattr(bullet_obs, joint)[0]
        assert abs(speed) > 1.0
        assert speed == pytest.approx(getattr(mujoco_obs, joint)[0], rel=0.1)


def test_bullets_own_additions_are_off(bullet, robot):
    for leg in robot.legs:
        info = pb.getDynamicsInfo(
            bullet.body, bullet.joints[f"{leg}_ankle"], physicsClientId=bullet.client
        )
        assert info[1] == pytest.approx(robot.options.foot.friction)
        assert info[5] == 0.0 and info[6] == 0.0 and info[7] == 0.0
    assert pb.getDynamicsInfo(bullet.floor, -1, physicsClientId=bullet.client)[1] == 1.0
    lift(bullet)
    for _ in range(300):
        obs = bullet.step(Command())
    # Free fall without Bullet's default link damping (0.04, which falls 3 % short here).
    assert obs.body_z - 3.0 == pytest.approx(-9.81 * obs.time**2 / 2, rel=0.005)


def test_currents_become_clipped_torques_and_a_disabled_hip_gives_none(bullet, robot):
    command = Command()
    command.hip_current[:] = [100.0, -100.0, 1.0, 1.0]
    command.hip_enabled[:] = [True, True, True, False]
    command.knee_current[:] = [100.0, 2.0, 0.0, 0.0]
    obs = bullet.step(command)
    gain = robot.options.motors.torque_constant
    np.testing.assert_allclose(obs.hip_torque, [6.2, -6.2, gain * 5.0, 0.0])
    np.testing.assert_allclose(obs.knee_torque, [14.9, gain * 12.0 * 2.0, 0.0, 0.0])


def test_the_knee_motor_cannot_extend_the_knee(robot):
    runs = {}
    for current in (-10.0, 0.0):
        backend = PybulletBackend(PybulletOptions(), robot, seed=0)
        command = Command()
        command.knee_current[:] = current
        knees = []
        for _ in range(100):
            obs = backend.step(command)
            knees.append(obs.knee_angle.copy())
            assert np.all(obs.knee_torque == 0.0)
        assert np.all(backend.applied_controls()[4:8] == 0.0)
        runs[current] = np.array(knees)
        backend.close()
    np.testing.assert_array_equal(runs[-10.0], runs[0.0])


def test_feet_read_idle_pressure_in_the_air_and_contact_when_standing(bullet, robot):
    idle = robot.options.foot.idle_pressure
    lift(bullet)
    for _ in range(10):
        obs = bullet.step(Command())
    np.testing.assert_allclose(obs.foot_pressure, idle)
    assert not obs.contact.any()
    obs = bullet.reset(0)
    for _ in range(50):
        obs = bullet.step(Command())
    assert obs.contact.all()
    assert np.all(obs.foot_pressure > robot.options.foot.contact_threshold)


def _rollout(backend: PybulletBackend, seed: int, ticks: int = 300) -> np.ndarray:
    obs = backend.reset(seed)
    command = Command()
    rows = []
    for tick in range(ticks):
        command.hip_current[:] = 3.0 * np.sin(0.02 * tick + np.arange(4))
        command.knee_current[:] = 2.0 + 2.0 * np.sin(0.03 * tick)
        obs = backend.step(command)
        rows.append(
            np.concatenate(
                [
                    obs.hip_angle,
                    obs.knee_angle,
                    obs.ankle_angle,
                    obs.foot_pressure,
                    [obs.body_x, obs.body_z, obs.body_pitch],
                ]
            )
        )
    return np.array(rows)


def test_same_seed_gives_bit_identical_rollouts(robot):
    perturbed = build_morti(MortiOptions(initial=InitialPose(perturbation=2.0)))
    first = PybulletBackend(PybulletOptions(), perturbed, seed=3)
    second = PybulletBackend(PybulletOptions(), perturbed, seed=3)
    try:
        reference = _rollout(first, 3)
        np.testing.assert_array_equal(_rollout(first, 3), reference)
        np.testing.assert_array_equal(_rollout(second, 3), reference)
        assert not np.array_equal(_rollout(first, 4), reference)
    finally:
        first.close()
        second.close()


def test_replayed_controls_reproduce_the_stepped_physics(bullet):
    controls = []
    command = Command()
    obs = bullet.reset(0)
    for tick in range(200):
        command.hip_current[:] = 2.0 * math.sin(0.05 * tick)
        command.knee_current[:] = 1.0
        obs = bullet.step(command)
        controls.append(bullet.applied_controls())
    stepped = obs.hip_angle.copy()
    bullet.reset(0)
    bullet.replay_physics(np.array(controls))
    replayed = bullet.set_joints({})
    np.testing.assert_array_equal(replayed.hip_angle, stepped)


def test_nan_currents_end_as_diverged_without_raising(bullet):
    command = Command()
    command.hip_current[:] = math.nan
    obs = bullet.step(command)
    assert obs.diverged
    assert bullet.step(command).diverged
    assert not bullet.reset(0).diverged


def test_backend_option_ranges_are_checked():
    from morti_lab.config import RangeError

    with pytest.raises(RangeError, match="contact_substeps"):
        PybulletOptions(contact_substeps=3)
    with pytest.raises(RangeError, match="cone"):
        PybulletOptions(cone="round")


def test_urdf_names_every_joint_the_backend_uses(robot):
    urdf = morti_urdf(robot)
    for name in ("rail_x", "rail_z", "pitch"):
        assert f'<joint name="{name}"' in urdf
    for leg in robot.legs:
        for joint in LEG_JOINTS:
            assert f'<joint name="{leg}_{joint}"' in urdf


@pytest.mark.slow
def test_short_rollout_end_to_end(tmp_path):
    cfg = compose_run(
        ["task=rollout", "backend=pybullet", "rollout.entrainment_s=0.5",
         "rollout.evaluation_s=0.5"]
    )
    run_task(cfg, tmp_path)
    result = json.loads((tmp_path / "result.json").read_text())
    assert result["extra"]["backend"] == "pybullet"
    assert result["sim_time_s"] == pytest.approx(1.0)
    assert (tmp_path / "trace.csv").exists()


@pytest.mark.slow
def test_parity_task_runs_both_backends_side_by_side(tmp_path, capsys):
    cfg = compose_run(
        ["task=parity", "rollout.entrainment_s=0.3", "rollout.evaluation_s=0.3",
         "task.write_trace=false"]
    )
    run_task(cfg, tmp_path)
    header = (tmp_path / "parity.csv").read_text().splitlines()[0]
    assert header == "figure,mujoco,pybullet"
    for backend in ("mujoco", "pybullet"):
        result = json.loads((tmp_path / backend / "result.json").read_text())
        assert result["extra"]["backend"] == backend
    assert "| reflex etd % |" in capsys.readouterr().out


PARITY_DISTANCE_REL = 0.25
"""Evaluated distances within 25 % of each other (docs/pybullet.md: 5 % today; any small change
of the physics moves a backend's distance by up to 10 %, and the robot model is still moving)."""
PARITY_REFLEX_POINTS = 3.0
"""Each reflex's activity within 3 percentage points (today: within 0.3)."""
PARITY_TORQUE_REL = 0.25
"""Normalised torque within 25 % (today: 4 %)."""


@pytest.mark.slow
def test_the_default_rollout_agrees_between_mujoco_and_pybullet():
    """The paper's 20 s rollout in both backends: neither fails nor falls, both trot forward the
    whole time, and distance, reflex activity and torque agree within the stated tolerances."""
    from morti_lab import rollout

    results = {}
    for backend in ("mujoco", "pybullet"):
        cfg = compose_run(["task=rollout", f"backend={backend}", "task.write_trace=false"])
        values = OmegaConf.to_container(cfg, resolve=True)
        values.pop("hydra", None)
        try:
            results[backend] = rollout.evaluate(values, {}, 0)
        finally:
            rollout.clear_cache()
    mujoco, bullet = results["mujoco"], results["pybullet"]
    for result in (mujoco, bullet):
        assert not result.failed and result.fell_at_s is None, result.failure_reason
        assert result.sim_time_s == pytest.approx(20.0, abs=0.01)
        assert result.distance_m > 0.0
    assert bullet.extra["backend"] == "pybullet" and mujoco.extra["backend"] == "mujoco"
    assert bullet.distance_m == pytest.approx(mujoco.distance_m, rel=PARITY_DISTANCE_REL)
    assert bullet.reflex_activity.keys() == mujoco.reflex_activity.keys()
    for name, activity in mujoco.reflex_activity.items():
        assert abs(bullet.reflex_activity[name] - activity) <= PARITY_REFLEX_POINTS, name
    assert bullet.normalized_torque == pytest.approx(
        mujoco.normalized_torque, rel=PARITY_TORQUE_REL
    )


@pytest.mark.slow
def test_the_compiled_step_around_the_physics_is_the_python_step(robot):
    """pybullet_kernels.actuate and sense, with the backend's advance between them, do what
    step does: currents limited (a disabled hip gets 0 A), torques, joints, scalars, the
    FootTile lag and its samples, tick by tick."""
    command = Command()
    command.hip_current[:] = [2.0, -20.0, 30.0, -1.0]  # clipped at ±14.94 A, 0 A where off
    command.knee_current[:] = [-1.0, 20.0, 2.0, 0.5]  # clipped to [0, 14.96] A
    command.hip_enabled[:] = [True, True, False, True]
    python, kernels = (PybulletBackend(PybulletOptions(), robot, seed=0) for _ in range(2))
    try:
        for _, obs, mine in pybullet_steps_side_by_side(python, kernels, command, 20):
            assert kernels.applied_controls()[2] == 0.0
            assert (mine.time, mine.body_x, mine.body_pitch_rate) == (
                obs.time, obs.body_x, obs.body_pitch_rate)
        assert kernels._tick == python._tick == 20
        assert obs.contact.any() and obs.foot_pressure.max() > 100.0
    finally:
        python.close()
        kernels.close()
