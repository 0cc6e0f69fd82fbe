"""The MuJoCo backend: motor model, FootTile contact, divergence and determinism."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from conftest import missing

from morti_lab import registry
from morti_lab.backends.base import Backend, Command
from morti_lab.backends.mujoco import WARNINGS, MujocoBackend, MujocoOptions
from morti_lab.robots.morti import FootConfig, MortiOptions, build_morti


def make_backend(**foot: float) -> MujocoBackend:
    options = MortiOptions(foot=FootConfig(**foot)) if foot else MortiOptions()
    return MujocoBackend(MujocoOptions(), build_morti(options), seed=0)


def hold_posture(backend: MujocoBackend, command: Command, ticks: int) -> None:
    """Hip and knee PD around the initial pose (independent of the project's controller)."""
    obs = backend.observation
    for _ in range(ticks):
        command.hip_current[:] = -40.0 * obs.hip_angle - 1.0 * obs.hip_velocity
        error = math.radians(5.0) - obs.knee_angle
        command.knee_current[:] = 20.0 * error + 10.0 * obs.knee_angle
        backend.step(command)


@pytest.mark.parametrize("name", registry.names("backend"))
def test_every_backend_resets_and_steps_without_nan(name):
    plugin = registry.get("backend", name)
    if plugin.extra.get("exclusive_realtime"):
        pytest.skip(f"backend {name!r} is a real machine: its distribution tests it (emulated)")
    try:
        backend = plugin.factory(plugin.schema(), build_morti(MortiOptions()), 0)
    except ImportError as error:  # an optional simulator (the pybullet extra) is absent
        missing(f"backend {name!r} needs a simulator that does not import: {error}")
    try:
        assert isinstance(backend, Backend)
        obs = backend.reset(0)
        for _ in range(50):
            obs = backend.step(Command())
        assert not obs.diverged
        assert obs.time == pytest.approx(50 * backend.control_dt)
        assert np.all(np.isfinite(obs.hip_angle)) and math.isfinite(obs.body_z)
    finally:
        backend.close()


def test_two_physics_steps_per_control_step():
    backend = make_backend()
    assert backend.control_dt == pytest.approx(0.002)
    assert backend.model.opt.timestep == pytest.approx(0.001)


def test_currents_become_clipped_torques_and_a_disabled_hip_gives_none():
    backend = make_backend()
    command = Command()
    command.hip_current[:] = [100.0, -100.0, 1.0, 1.0]
    command.hip_enabled[:] = [True, True, True, False]
    command.knee_current[:] = [100.0, 2.0, 0.0, 0.0]
    obs = backend.step(command)
    np.testing.assert_allclose(obs.hip_torque, [6.2, -6.2, 0.083 * 5.0, 0.0])
    np.testing.assert_allclose(obs.knee_torque, [14.9, 0.083 * 12.0 * 2.0, 0.0, 0.0])


def test_the_knee_motor_cannot_extend_the_knee():
    backend = make_backend()
    command = Command()
    command.knee_current[:] = -10.0
    obs = backend.step(command)
    assert np.all(obs.knee_torque == 0.0)
    assert np.all(backend.data.actuator_force[4:8] == 0.0)


def test_contact_toggles_at_the_pressure_threshold():
    # Standing on four legs loads each foot with about 9 N: 0.1 kPa/N stays below 100 kPa,
    # 0.3 kPa/N rises above it.
    readings = {}
    for gain in (0.1, 0.3):
        backend = make_backend(pressure_gain=gain)
        hold_posture(backend, Command(), 500)
        readings[gain] = (
            backend.observation.foot_pressure.copy(),
            backend.observation.contact.copy(),
        )
    low_pressure, low_contact = readings[0.1]
    high_pressure, high_contact = readings[0.3]
    assert np.all(low_pressure < 100.0) and not low_contact.any()
    assert np.all(high_pressure > 100.0) and high_contact.all()


def test_contact_is_off_in_the_air_and_held_between_samples():
    backend = make_backend()
    obs = backend.reset(0)
    assert not obs.contact.any()  # toes start just above the ground
    np.testing.assert_allclose(obs.foot_pressure, 98.7)
    command = Command()
    changes = 0
    previous = obs.contact.copy()
    for tick in range(1, 200):
        backend.step(command)
        if not np.array_equal(obs.contact, previous):
            changes += 1
            assert tick % 2 == 0  # a new sample every other control step (250 Hz)
            previous = obs.contact.copy()
    assert changes >= 1


def test_diverging_physics_is_reported_not_raised():
    backend = make_backend()
    backend.data.qvel[0] = math.nan
    obs = backend.step(Command())
    assert obs.diverged
    assert backend.step(Command()).diverged  # stays failed, no exception
    assert "QVEL" in WARNINGS[-1]  # kept in the process, not written to MUJOCO_LOG.TXT


def test_huge_velocity_counts_as_diverged():
    backend = MujocoBackend(
        dataclasses.replace(MujocoOptions(), max_speed=5.0), build_morti(MortiOptions()), 0
    )
    backend.data.qvel[1] = -50.0
    assert backend.step(Command()).diverged


def test_reset_restores_the_same_run_bit_for_bit():
    backend = make_backend()
    runs = []
    for _ in range(2):
        backend.reset(3)
        hold_posture(backend, Command(), 100)
        runs.append(backend.data.qpos.copy())
    assert np.array_equal(runs[0], runs[1])


def test_seeded_perturbation_changes_only_with_the_seed():
    options = MortiOptions(initial=dataclasses.replace(MortiOptions().initial, perturbation=2.0))
    backend = MujocoBackend(MujocoOptions(), build_morti(options), 0)
    first = backend.reset(1).hip_angle.copy()
    again = backend.reset(1).hip_angle.copy()
    other = backend.reset(2).hip_angle.copy()
    assert np.array_equal(first, again)
    assert not np.array_equal(first, other)


def test_a_simulator_is_healthy_has_no_deadline_and_arms_as_a_context():
    backend = MujocoBackend(MujocoOptions(), build_morti(MortiOptions()))
    try:
        assert not backend.exclusive_realtime and backend.health.ok and backend.overruns == 0
        assert str(backend.health) == "ok"
        with pytest.raises(RuntimeError):
            with backend as entered:
                assert entered is backend and backend.armed
                raise RuntimeError("leaving by an exception")
        assert not backend.armed
    finally:
        backend.close()
