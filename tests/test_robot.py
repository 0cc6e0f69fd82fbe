"""Morti's model: mass, geometry, springs and joint sign conventions of the generated MJCF."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from morti_lab import LEGS, registry
from morti_lab.backends.mujoco import MujocoOptions
from morti_lab.config import ConfigError, build
from morti_lab.robots.mjcf import morti_mjcf
from morti_lab.robots.morti import MortiOptions, build_morti


@pytest.fixture(scope="module")
def robot():
    return build_morti(MortiOptions())


@pytest.fixture()
def sim(robot):
    model = mujoco.MjModel.from_xml_string(morti_mjcf(robot, MujocoOptions().physics()))
    return model, mujoco.MjData(model)


def joint(model, data, name):
    j = model.joint(name)
    return int(j.qposadr[0]), int(j.dofadr[0])


def test_model_weighs_3_6_kg_and_has_the_rail_freedoms(robot, sim):
    model, _ = sim
    assert robot.total_mass == pytest.approx(3.6)
    assert float(np.sum(model.body_mass)) == pytest.approx(3.6)
    rail = [model.joint(i).name for i in range(3)]
    assert rail == ["rail_x", "rail_z", "pitch"]
    assert model.nq == 3 + 4 * 3


def test_leg_is_408_mm_and_the_toe_lies_below_the_hip(robot):
    assert robot.options.leg.length == pytest.approx(0.408)
    x, z = robot.toe_position(0.0, 0.0, 0.0)
    assert x == pytest.approx(0.0, abs=1e-12)
    assert z < -0.3


def test_knee_spring_gives_k_r_squared(robot, sim):
    model, data = sim
    knee_q, knee_dof = joint(model, data, "FL_knee")
    ankle_q, _ = joint(model, data, "FL_ankle")
    deflection = math.radians(10.0)
    data.qpos[knee_q] = deflection
    data.qpos[ankle_q] = deflection  # biarticular spring relaxed
    mujoco.mj_forward(model, data)
    assert robot.knee_spring_stiffness == pytest.approx(10890.0 * 0.03**2)
    assert data.qfrc_passive[knee_dof] == pytest.approx(-9.801 * deflection, rel=1e-3)


def test_biarticular_spring_extends_the_ankle_and_flexes_the_knee(robot, sim):
    model, data = sim
    _, knee_dof = joint(model, data, "FL_knee")
    ankle_q, ankle_dof = joint(model, data, "FL_ankle")
    stretch = math.radians(8.0)
    data.qpos[ankle_q] = stretch
    mujoco.mj_forward(model, data)
    torque = robot.biarticular_stiffness * stretch
    assert robot.biarticular_stiffness == pytest.approx(9800.0 * 0.025**2)
    assert data.qfrc_passive[ankle_dof] == pytest.approx(-torque, rel=1e-6)
    assert data.qfrc_passive[knee_dof] == pytest.approx(torque, rel=1e-6)


def test_hard_stops_hold_knee_and_parallel_mechanism(sim):
    model, data = sim
    knee = model.joint("FL_knee")
    assert knee.range[0] == 0.0 and knee.limited
    tendon = model.tendon("FL_biarticular").id
    assert model.tendon_range[tendon][0] == pytest.approx(0.0) and model.tendon_limited[tendon]


def site_x_z(model, data, name):
    mujoco.mj_kinematics(model, data)
    position = data.site(name).xpos
    return float(position[0]), float(position[2])


@pytest.mark.parametrize("leg", LEGS)
def test_joint_signs_follow_the_conventions(sim, leg):
    model, data = sim
    hip_q, _ = joint(model, data, f"{leg}_hip")
    knee_q, _ = joint(model, data, f"{leg}_knee")
    ankle_q, _ = joint(model, data, f"{leg}_ankle")
    x0, z0 = site_x_z(model, data, f"{leg}_foot_site")
    data.qpos[hip_q] = math.radians(15.0)
    x1, _ = site_x_z(model, data, f"{leg}_foot_site")
    assert x1 > x0 + 0.05  # a positive hip angle swings the leg forward
    data.qpos[hip_q] = 0.0
    data.qpos[knee_q] = data.qpos[ankle_q] = math.radians(30.0)
    _, z2 = site_x_z(model, data, f"{leg}_foot_site")
    assert z2 > z0 + 0.03  # knee flexion shortens the leg


def test_positive_pitch_lifts_the_nose(sim):
    model, data = sim
    pitch_q, _ = joint(model, data, "pitch")
    data.qpos[pitch_q] = math.radians(10.0)
    mujoco.mj_kinematics(model, data)
    assert data.body("FL_femur").xpos[2] > data.body("HL_femur").xpos[2] + 0.05


def test_motor_limits_come_from_table_s1(robot, sim):
    model, _ = sim
    hip = model.actuator("FL_hip_motor")
    knee = model.actuator("FL_knee_motor")
    assert hip.gear[0] * hip.ctrlrange[1] == pytest.approx(6.2)
    assert knee.gear[0] * knee.ctrlrange[1] == pytest.approx(14.9)
    assert knee.ctrlrange[0] == 0.0  # the cable drive only flexes


def test_bad_geometry_is_rejected_with_the_key():
    plugin = registry.get("robot", "morti")
    with pytest.raises(ConfigError, match="robot.leg.femur_angle"):
        build(plugin.schema, {"leg": {"femur_angle": 59.0}}, "robot")
