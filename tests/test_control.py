"""Joint control (S14-S15): PID currents, knee-spring feed-forward, limits, hip enable, and the
controller's config (conf/control/default.yaml against ControlConfig)."""

from __future__ import annotations

import math
from dataclasses import asdict

import numpy as np
import pytest
from hydra import compose, initialize_config_module

from morti_lab.config import ConfigError, build
from morti_lab.control.controller import ControlConfig
from morti_lab.control.motor import MotorConstants
from morti_lab.control.pid import JointPid, PidGains
from morti_lab.robots.morti import MortiOptions

DT = 0.002
MOTOR = MotorConstants.from_robot(MortiOptions())


def gains(kp: float = 10.0, ki: float = 0.0, kd: float = 0.2, integral_limit: float = 0.2
          ) -> PidGains:
    return PidGains(kp=kp, ki=ki, kd=kd, integral_limit=integral_limit)


def currents(pid: JointPid, desired, angle, velocity=(0.0,) * 4, enabled=None) -> np.ndarray:
    out = np.zeros(4)
    pid.update(list(desired), list(angle), list(velocity), out, enabled)
    return out


def test_proportional_current_is_joint_gain_over_torque_per_amp() -> None:
    pid = JointPid(gains(kp=10.0, kd=0.0), MOTOR.hip_torque_per_amp, MOTOR.hip_max_current, DT)
    pid.reset([0.1] * 4)
    out = currents(pid, [0.1] * 4, [0.0, 0.05, 0.1, 0.2])
    np.testing.assert_allclose(out, 10.0 * np.array([0.1, 0.05, 0.0, -0.1]) / (0.083 * 5.0))


def test_derivative_uses_target_rate_and_measured_velocity_without_kick_after_reset() -> None:
    pid = JointPid(gains(kp=0.0, kd=1.0), 1.0, 100.0, DT)
    pid.reset([0.0] * 4)
    np.testing.assert_allclose(
        currents(pid, [0.0] * 4, [0.0] * 4, [1.0, 0.0, -2.0, 0.0]), [-1, 0, 2, 0]
    )
    np.testing.assert_allclose(currents(pid, [0.002] * 4, [0.0] * 4), [1.0] * 4)  # 1 rad/s target


def test_integral_is_bounded() -> None:
    pid = JointPid(gains(kp=0.0, ki=1.0, kd=0.0, integral_limit=0.05), 1.0, 100.0, DT)
    pid.reset([1.0] * 4)
    for _ in range(1000):
        out = currents(pid, [1.0] * 4, [0.0] * 4)
    np.testing.assert_allclose(out, 0.05)


def test_currents_are_clipped_and_the_knee_only_flexes() -> None:
    hip = JointPid(gains(kp=100.0), MOTOR.hip_torque_per_amp, MOTOR.hip_max_current, DT)
    knee = JointPid(
        gains(kp=100.0), MOTOR.knee_torque_per_amp, MOTOR.knee_max_current, DT, min_current=0.0
    )
    hip.reset([0.0] * 4)
    knee.reset([0.0] * 4)
    np.testing.assert_allclose(
        currents(hip, [1, -1, 0, 0], [0, 0, 0, 0]),
        [MOTOR.hip_max_current, -MOTOR.hip_max_current, 0, 0],
    )
    np.testing.assert_allclose(
        currents(knee, [1, -1, 0, 0], [0, 0, 0, 0]), [MOTOR.knee_max_current, 0, 0, 0]
    )


def test_knee_spring_feed_forward_uses_the_knee_angle() -> None:
    """S15: i_ff = c_spring·r_cam²·Θ_knee/(k_t·i_gear)."""
    per_rad = 10890.0 * 0.03**2 / (0.083 * 12.0)
    assert MOTOR.knee_spring_current_per_rad == pytest.approx(per_rad)
    knee = JointPid(
        gains(kp=0.0, kd=0.0),
        MOTOR.knee_torque_per_amp,
        100.0,
        DT,
        feedforward_per_rad=MOTOR.knee_spring_current_per_rad,
    )
    knee.reset([0.5] * 4)
    angles = [0.0, 0.2, 0.5, 1.0]
    np.testing.assert_allclose(currents(knee, [0.5] * 4, angles), per_rad * np.array(angles))


def test_disabled_hip_gets_no_current() -> None:
    pid = JointPid(gains(kp=10.0, ki=1.0), 1.0, 100.0, DT)
    pid.reset([0.0] * 4)
    out = currents(pid, [0.3] * 4, [0.0] * 4, enabled=[True, False, True, False])
    assert out[1] == out[3] == 0.0 and out[0] > 0.0


def test_motor_constants_built_from_a_mapping_name_a_misspelt_key() -> None:
    changed = {"hip_torque_constant": 0.1, "knee_gear": 10}
    made = build(MotorConstants, {**asdict(MOTOR), **changed}, "motor")
    assert made.hip_torque_constant == 0.1 and made.knee_gear == 10.0
    assert made.hip_torque_per_amp == pytest.approx(0.5)
    with pytest.raises(ConfigError, match="did you mean 'knee_gear'"):
        build(MotorConstants, {"knee_gears": 12}, "motor")
    with pytest.raises(ConfigError, match="motor.hip_gear"):
        build(MotorConstants, {**asdict(MOTOR), "hip_gear": 0.0}, "motor")


def test_the_default_control_period_is_2_ms() -> None:
    with initialize_config_module("morti_lab.conf", version_base="1.3"):
        cfg = compose("config", overrides=["task=cpg"])
    assert build(ControlConfig, cfg.control, "control").dt == pytest.approx(0.002)


def test_control_config_nested_errors_name_the_key() -> None:
    with pytest.raises(ConfigError, match=r"control\.hip_pid\.kp=-1"):
        build(ControlConfig, {"hip_pid": {"kp": -1.0, "ki": 0.0, "kd": 0.8, "integral_limit": 0.2}},
              "control")
    with pytest.raises(
        ConfigError, match=r"control\.smoothing\.frequncy.*did you mean 'frequency'"
    ):
        build(ControlConfig, {"smoothing": {"frequncy": 1.0}}, "control")
    assert math.isclose(
        build(ControlConfig, {"smoothing": {"frequency": 2}}, "c").smoothing.frequency, 2.0
    )


def test_both_engines_get_the_smoothed_values_in_controller_units() -> None:
    from morti_lab.control.config import (
        SMOOTHED_NAMES,
        InitialParams,
        internal_values,
        smoothing_rates,
    )
    from morti_lab.cpg.params import PARAMETERS, CpgParams

    params = CpgParams(hip_offset=3.0, hip_amplitude_front=10.0, overswing=0.1, frequency=1.5)
    values = internal_values(params)
    assert list(values) == [name for name in SMOOTHED_NAMES if name != "phase_offset"]
    for name, legs in values.items():
        if name == "omega":
            assert legs == pytest.approx([2.0 * math.pi * 1.5] * 4)
        elif PARAMETERS[name].unit == "deg":
            assert legs == pytest.approx(np.radians(params.per_leg(name)))
        else:
            assert legs == pytest.approx(params.per_leg(name))
    assert values["hip_amplitude"][0] != values["hip_amplitude"][2]
    started = internal_values(params, InitialParams(hip_amplitude=0.0, frequency=None))
    assert started["hip_amplitude"] == [0.0] * 4 and "omega" not in started
    rates = smoothing_rates(ControlConfig().smoothing)
    assert tuple(rates) == SMOOTHED_NAMES
    assert rates["omega"] == ControlConfig().smoothing.frequency
    assert rates["phase_offset"] == ControlConfig().smoothing.phase_difference
