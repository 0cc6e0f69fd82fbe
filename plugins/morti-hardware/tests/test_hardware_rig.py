"""The emulator runs the composed robot's non-idealities (``robot.rig``, e.g. ``robot=morti_rig``)
behind the buses, and the host adds none of them: the friction in MuJoCo's model, the gearbox's
play under the rotor counts, the FootTiles' contact loss and the sensors' latency."""

from __future__ import annotations

import math

import numpy as np
import pytest
from emulated_robot import EMULATED, make_backend, plain_config

from morti_lab.backends.rig import RigBackend
from morti_lab.rollout import evaluate, released, setup_for

QUIET = ("backend.pressure_noise=0",)


@pytest.fixture
def world_factory():
    """The emulated worlds of ``robot.*``/``backend.*`` overrides, standing on the belt as
    reset (not homed: the same physics whatever the sensors), closed after the test."""
    built = []

    def factory(*overrides: str, seed: int = 0):
        backend = make_backend(*QUIET, *overrides, seed=seed)
        built.append(backend)
        world = backend.stand.world
        world.reset(seed, air=False)
        return world

    yield factory
    for backend in built:
        backend.close()


def pressures(world, periods: int, settle: int = 0) -> np.ndarray:
    """The FootTiles' pressure after each of ``periods`` control periods without current,
    after ``settle`` periods more."""
    for _ in range(settle):
        world.advance()
    rows = []
    for _ in range(periods):
        world.advance()
        rows.append(world.pressure.copy())
    return np.array(rows)


def test_the_host_adds_no_rig_the_emulator_runs_it():
    with released():
        setup = setup_for(plain_config(*EMULATED, "robot=morti_rig"))
        backend = setup.backend
        assert not isinstance(backend, RigBackend) and backend.models_rig
        world = backend.stand.world
        assert isinstance(world.physics, RigBackend)
        assert world.physics.loss is None and world.contact_loss is not None  # in the FootTiles
        friction = world.physics.backend.model.dof_frictionloss
        assert friction.max() > 0  # rail and joint friction in MuJoCo's model


def test_the_ideal_robots_emulator_is_plain_mujoco(world_factory):
    world = world_factory()
    assert not isinstance(world.physics, RigBackend) and world.contact_loss is None


@pytest.mark.slow
def test_a_contact_loss_is_a_foottile_reading_idle_pressure(world_factory):
    lossy = ("robot.rig.contact_loss_rate_hz=20", "robot.rig.contact_loss_s=0.02")
    plain = pressures(world_factory(), 400, settle=200)  # the feet on the belt from here on
    lost = pressures(world_factory(*lossy), 400, settle=200)
    again = pressures(world_factory(*lossy), 400, settle=200)
    other = pressures(world_factory(*lossy, seed=1), 400, settle=200)
    idle = world_factory().robot.options.foot.idle_pressure
    assert not np.isclose(plain, idle).any()  # standing: every foot reads its load
    reads_idle = np.isclose(lost, idle)
    assert 0 < reads_idle.mean() < 0.9
    assert np.array_equal(lost, again)  # seeded
    assert not np.array_equal(lost, other)  # each seed draws other losses
    assert np.allclose(lost[~reads_idle], plain[~reads_idle])


def test_the_foottiles_see_the_domes_sensor_latency_ticks_late(world_factory):
    plain = pressures(world_factory(), 60)
    late = pressures(world_factory("robot.rig.sensor_latency_ticks=2"), 60)
    assert not np.allclose(plain[2:], plain[:-2])  # the robot settles: the pressure changes
    assert np.allclose(late[2:], plain[:-2])


def test_the_rotor_counts_read_the_rotor_inside_the_play(world_factory):
    world = world_factory("robot.rig.backlash_deg=3")
    assert isinstance(world.physics, RigBackend)
    before = world.rotor_counts(1)
    world.physics.backlash_gap[[1, 5]] = math.radians(1.5)
    after = world.rotor_counts(1)
    counts_per_rad = 4096 / (2 * math.pi)
    motors = world.robot.options.motors
    assert after[0] - before[0] == pytest.approx(
        math.radians(1.5) * motors.hip_gear * counts_per_rad, abs=1)
    assert after[1] - before[1] == pytest.approx(
        math.radians(1.5) * motors.knee_gear * counts_per_rad, abs=1)


def test_the_boards_currents_cross_the_gearboxs_play(world_factory):
    """A hip current first turns the rotor across the play: the joint feels no torque yet."""
    world = world_factory("robot.rig.backlash_deg=3")
    board = world.boards[0]
    board.hip_a, board.hip_on, board.last_frame_s = 2.0, True, world.time
    world.advance()
    assert world.physics.backend.observation.hip_torque[0] == pytest.approx(0.0, abs=1e-9)
    assert world.physics.backlash_gap[0] > 0


@pytest.mark.slow
def test_the_twins_gap_reaches_the_emulated_robot():
    """At the same CPG parameters the emulated twin's reflexes work harder and it walks less
    far than the emulated ideal model, as in simulation (docs/sim2real.md)."""
    terms = {}
    with released():
        for robot in ("morti", "morti_rig"):
            cfg = plain_config(*EMULATED, f"robot={robot}", "rollout.entrainment_s=4",
                               "rollout.evaluation_s=4")
            result = evaluate(cfg, {}, 0)
            assert not result.failed, result.failure_reason
            terms[robot] = result.terms
    assert terms["morti_rig"]["feedback"] > 1.5 * terms["morti"]["feedback"]
    assert terms["morti_rig"]["distance"] > terms["morti"]["distance"]
