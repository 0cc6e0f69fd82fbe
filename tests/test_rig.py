"""The rig's non-idealities (``robot.rig``): all off by default on every robot with the pinned
traces unchanged; each one's measurable effect in a short rollout or a few ticks, on both
backends where it is the simulator's (friction, the carriage, the soft feet) and on the
backend-neutral command and observation paths (backlash, current loop, latencies, contact
loss); the compiled loop runs the latter in compiled code around MuJoCo (the python loop
around PyBullet), with both engines and both loops equal."""

from __future__ import annotations

import hashlib
import importlib.resources
import logging
import math

import numpy as np
import pytest
import yaml
from conftest import compose_run, require
from omegaconf import OmegaConf

from morti_lab import rollout
from morti_lab.app import run_task
from morti_lab.backends import rig as rig_module
from morti_lab.backends.base import Command
from morti_lab.backends.rig import RigBackend
from morti_lab.config import ConfigError
from morti_lab.robots.rig import RigConfig
from morti_lab.run_spec import validate_run

SHORT = ["task=rollout", "rollout.entrainment_s=1", "rollout.evaluation_s=1"]
IN_AIR = [*SHORT, "robot.initial.drop=0.1"]  # about 0.14 s of free fall: the legs swing freely
BACKENDS = ["mujoco", "pybullet"]
PINNED = {  # md5 of trace.csv of `morti-lab task=rollout <overrides>` with every rig key off
    "morti": ([], "2a261796e29ae9ba567aa6a17eac2435"),
    "a1": (["robot=a1"], "0b527509a2c5c39c0dec61fdcef77793"),
    "morti_pybullet": (["backend=pybullet"], "45556706b2554a0cbf5df2c49e650df8"),
}


@pytest.fixture(autouse=True)
def fresh_cache():
    rollout.clear_cache()
    yield
    rollout.clear_cache()


def composed(*overrides: str):
    return compose_run(*overrides)


def plain(*overrides: str) -> dict:
    values = OmegaConf.to_container(composed(*overrides), resolve=True)
    values.pop("hydra", None)
    return values


def needs(overrides: tuple[str, ...] | list[str]) -> None:
    if "backend=pybullet" in overrides:
        require("pybullet", "pybullet")
    if any(o.startswith("robot=") and o != "robot=morti" for o in overrides):
        require("pybullet_data", "pybullet")


def backend(*overrides: str):
    needs(overrides)
    return rollout.setup_for(plain(*overrides)).backend


def trace(*overrides: str, seed: int = 0, walks: bool = True):
    """The recorded trace of a rollout (``walks``: one that did not fail)."""
    needs(overrides)
    result, recorded = rollout.evaluate_with_trace(plain(*overrides), {}, seed)
    assert recorded is not None and not (walks and result.failed), result.failure_reason
    return recorded


def hold(backend_: object, ticks: int, hip: float = 0.0, knee: float = 0.0) -> list:
    """``ticks`` steps of constant currents from a reset; the observations' copies."""
    command, seen = Command(), []
    backend_.reset(0)
    command.hip_current[:], command.knee_current[:] = hip, knee
    for _ in range(ticks):
        obs = backend_.step(command)
        seen.append((obs.hip_angle.copy(), obs.hip_velocity.copy(), obs.contact.copy()))
    return seen


@pytest.mark.parametrize("robot", ["morti", "a1", "mini_cheetah"])
def test_every_robot_has_the_rig_section_with_every_key_off(robot):
    needs([f"robot={robot}"])
    options = validate_run(composed(f"robot={robot}")).robot.options
    assert options.rig == RigConfig()
    assert not options.rig.in_loop and not options.rig.soft_feet
    assert all(value == 0 for value in vars(options.rig).values())


def test_the_file_robots_rig_section_is_mortis():
    conf = importlib.resources.files("morti_lab.conf") / "robot"
    sections = [yaml.safe_load((conf / f"{name}.yaml").read_text(encoding="utf-8"))["rig"]
                for name in ("morti", "urdf")]
    assert sections[0] == sections[1]


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(PINNED))
def test_with_every_key_off_the_pinned_traces_are_unchanged(name, tmp_path):
    overrides, digest = PINNED[name]
    needs(overrides)
    run_task(composed("task=rollout", *overrides), tmp_path)
    assert hashlib.md5((tmp_path / "trace.csv").read_bytes()).hexdigest() == digest


@pytest.mark.parametrize("backend_name", BACKENDS)
@pytest.mark.parametrize("robot, current, coulomb, viscous",
                         [("morti", 1.0, 0.1, 0.05), ("a1", 5.0, 1.25, 0.3)])
@pytest.mark.slow
def test_joint_friction_slows_a_swinging_leg(robot, current, coulomb, viscous, backend_name):
    """A hip current for 0.1 s in the air: Coulomb friction takes f off the torque, viscous
    friction c·q̇; both leave the hip slower."""
    base = [*IN_AIR, f"robot={robot}", f"backend={backend_name}"]
    speeds = {}
    for name, key in (("off", None), ("coulomb", f"robot.rig.joint_coulomb_nm={coulomb}"),
                      ("viscous", f"robot.rig.joint_viscous_nms={viscous}")):
        seen = hold(backend(*base, *([key] if key else [])), 50, hip=current)
        assert not seen[-1][2].any()  # still in the air
        speeds[name] = float(seen[-1][1][0])
    torque = current * (0.083 * 5.0 if robot == "morti" else 1.0)
    assert speeds["off"] > 1.0
    assert speeds["coulomb"] < speeds["off"] * (1.0 - 0.5 * coulomb / torque)
    assert speeds["viscous"] < 0.9 * speeds["off"]


@pytest.mark.parametrize("backend_name", BACKENDS)
@pytest.mark.slow
def test_rail_friction_slows_the_walk(backend_name):
    base = ["task=rollout", "rollout.entrainment_s=2", "rollout.evaluation_s=2",
            f"backend={backend_name}"]
    free = np.asarray(trace(*base)["x"])
    braked = np.asarray(trace(*base, "robot.rig.rail_friction_n=3")["x"])
    assert braked[-1] - braked[0] < 0.9 * (free[-1] - free[0])


@pytest.mark.parametrize("backend_name", BACKENDS)
@pytest.mark.slow
def test_the_carriage_weighs_on_the_feet(backend_name):
    """Standing, the feet carry the carriage's weight besides the robot's."""

    def load(*overrides: str) -> float:
        b = backend(*SHORT, f"backend={backend_name}", *overrides)
        forces = []
        b.reset(0)
        for _ in range(300):
            b.step(Command())
            forces.append(float(np.sum(b._normal_force if backend_name == "pybullet"
                                       else b.foot_force())))
        return float(np.mean(forces[-100:]))

    assert load("robot.rig.carriage_mass_kg=1.0") - load() == pytest.approx(9.81, rel=0.15)


@pytest.mark.parametrize("backend_name", BACKENDS)
@pytest.mark.slow
def test_soft_feet_sink_by_their_share_of_the_weight(backend_name):
    """The domes as springs of k under a quarter of the weight: the body stands lower by
    about W/4·(1/k_soft - 1/k_stiff) (critically damped, the first 0.2-0.4 s standing)."""

    def height(stiffness: float) -> float:
        damping = 2.0 * math.sqrt(stiffness * 0.9)
        t = trace("task=rollout", "rollout.entrainment_s=0.5", "rollout.evaluation_s=0.1",
                  f"backend={backend_name}", f"robot.rig.foot_stiffness_n_per_m={stiffness}",
                  f"robot.rig.foot_damping_ns_per_m={damping}", walks=False)
        time, z = np.asarray(t["t"]), np.asarray(t["z"])
        return float(np.mean(z[(time > 0.2) & (time < 0.4)]))

    share = 3.6 * 9.81 / 4
    expected = share * (1 / 2000.0 - 1 / 1e5)
    assert height(1e5) - height(2000.0) == pytest.approx(expected, rel=0.4)


def test_backlash_is_a_dead_band_after_each_torque_reversal():
    """In the air, a hip current reversing every 20 ticks: with a play of b the torque stops
    for about sqrt(2·b·J/τ) after each reversal, the time the rotor (J) takes to cross it."""
    play, current, period = 2.0, 1.0, 20
    torques = {}
    for width in (0.0, play):
        b = backend(*IN_AIR, f"robot.rig.backlash_deg={width}")
        inner = b.backend if isinstance(b, RigBackend) else b
        command = Command()
        inner_torques = []
        b.reset(0)
        for tick in range(4 * period):
            command.hip_current[:] = current if (tick // period) % 2 == 0 else -current
            b.step(command)
            inner_torques.append(inner.observation.hip_torque[0])
        torques[width] = np.asarray(inner_torques)
    assert np.all(torques[0.0] != 0.0)
    torque = current * 0.083 * 5.0
    crossing = math.sqrt(2 * math.radians(play) * 0.001 / torque) / 0.002  # ticks
    for reversal in (period, 2 * period, 3 * period):
        window = torques[play][reversal:reversal + period]
        dead = int(np.argmax(window != 0.0))
        assert crossing - 2 <= dead <= crossing + 3
        assert np.all(window[:dead] == 0.0)
    assert np.all(torques[play][:2] == 0.0)  # the play starts centred: half a crossing


def test_latencies_delay_commands_and_readings_by_exactly_their_ticks():
    """With latencies of 3 (actuation) and 2 (sensing) ticks, a backend fed commands c_t shows
    at tick t what the plain backend fed c_(t-3) shows at t-2; the body's state is not delayed."""
    rng = np.random.default_rng(5)
    commands = rng.uniform(-1.0, 1.0, (60, 8))
    commands[:, 4:] = np.abs(commands[:, 4:])
    delayed = backend(*SHORT, "robot.rig.actuation_latency_ticks=3",
                      "robot.rig.sensor_latency_ticks=2")
    plain_backend = rollout.setup_for(plain(*SHORT)).backend
    assert isinstance(delayed, RigBackend) and not isinstance(plain_backend, RigBackend)

    def run(b: object, rows: np.ndarray) -> list:
        command, seen = Command(), []
        b.reset(0)
        for row in rows:
            command.hip_current[:], command.knee_current[:] = row[:4], row[4:]
            obs = b.step(command)
            seen.append((obs.hip_angle.copy(), obs.knee_velocity.copy(), obs.body_x))
        return seen

    late = run(delayed, commands)
    reference = run(plain_backend, np.vstack([np.zeros((3, 8)), commands[:-3]]))
    for tick in range(2, 60):
        assert np.array_equal(late[tick][0], reference[tick - 2][0])
        assert np.array_equal(late[tick][1], reference[tick - 2][1])
        assert late[tick][2] == reference[tick][2]


def test_the_current_loop_is_a_first_order_lag_of_its_bandwidth():
    b = backend(*SHORT, "robot.rig.current_bandwidth_hz=40")
    command = Command()
    command.knee_current[:] = 0.5
    b.reset(0)
    applied = []
    for _ in range(20):
        b.step(command)
        applied.append(b.applied_controls()[4])
    ticks = np.arange(1, 21)
    expected = 0.5 * (1.0 - np.exp(-2.0 * math.pi * 40.0 * 0.002) ** ticks)
    assert np.allclose(applied, expected, rtol=1e-12)


@pytest.mark.slow
def test_contact_loss_happens_at_its_rate_for_its_duration_seeded():
    """5 losses per second and foot of 8 ms (two 250 Hz samples) each, from the seed's own
    stream: a foot in contact then reads no contact."""
    overrides = ["task=rollout", "rollout.entrainment_s=2", "rollout.evaluation_s=2",
                 "robot.rig.contact_loss_rate_hz=5", "robot.rig.contact_loss_s=0.008"]
    seen = trace(*overrides)
    b = rollout.setup_for(plain(*overrides)).backend
    loss = b.loss
    expected = 5.0 * 4 * 4.0
    assert loss.started == pytest.approx(expected, rel=0.35)
    faulty_samples = sum(count for _, count in loss.log)
    assert 2 * loss.started - 8 <= faulty_samples <= 2 * loss.started
    first = list(loss.log)
    lost_rows = sum(1 for _ in first)
    assert lost_rows > 0
    assert "contact_FL" in seen.columns
    trace(*overrides, seed=1)
    assert loss.log != first
    trace(*overrides)
    assert loss.log == first


IN_LOOP = {  # each command- or observation-path non-ideality alone, then together
    "backlash": ["robot.rig.backlash_deg=3"],
    "actuation_latency": ["robot.rig.actuation_latency_ticks=2"],
    "current_loop": ["robot.rig.current_bandwidth_hz=100"],
    "sensor_latency": ["robot.rig.sensor_latency_ticks=2"],
    "contact_loss": ["robot.rig.contact_loss_rate_hz=5", "robot.rig.contact_loss_s=0.008"],
    "contact_loss_one_sample": ["robot.rig.contact_loss_rate_hz=5",
                                "robot.rig.contact_loss_s=0.004"],
    "all": ["robot.rig.backlash_deg=1", "robot.rig.current_bandwidth_hz=200",
            "robot.rig.actuation_latency_ticks=1", "robot.rig.sensor_latency_ticks=1",
            "robot.rig.contact_loss_rate_hz=2", "robot.rig.contact_loss_s=0.004"],
    "morti_rig_pushed": ["robot=morti_rig", "robot.rig.contact_loss_rate_hz=5",
                         "perturbations=push", "perturbations.push.start_s=0.5",
                         "perturbations.push.count=3", "perturbations.push.end_s=1.8"],
    "a1": ["robot=a1", "robot.rig.backlash_deg=2", "robot.rig.sensor_latency_ticks=2",
           "robot.rig.contact_loss_rate_hz=5", "robot.rig.contact_loss_s=0.008"],
    "a1_falls": ["robot=a1", "robot.mount=free", "robot.rig.sensor_latency_ticks=40",
                 "robot.rig.actuation_latency_ticks=20", "robot.rig.backlash_deg=5"],
}


def both_loops(*overrides: str, base: list = SHORT) -> tuple[dict, dict, list]:
    """One rollout of the compiled controller through the python loop (a plain wrap keeps the
    compiled loop out) and one through the compiled loop, on the same RigBackend around MuJoCo;
    their columns and their contact losses' (started, log)."""
    pytest.importorskip("numba")
    from morti_lab.rollout import controller_for, simulate
    from morti_lab.rollout.loop import compiled_loop

    needs(overrides)
    run = plain(*base, *overrides, "control.engine=compiled")
    setup = rollout.setup_for(run)
    assert isinstance(setup.backend, RigBackend)
    params = validate_run(run).params
    columns, losses = [], []
    for wrap in ((lambda part, call: call), None):
        controller = controller_for(setup, params)
        if wrap is None:
            setup.backend.reset(0)
            assert compiled_loop(setup, controller) is not None  # no fallback
            seen = simulate(setup, controller, 0, params.frequency)[0]
        else:
            seen = simulate(setup, controller, 0, params.frequency, wrap=wrap)[0]
        columns.append(seen.columns)
        loss = setup.backend.loss
        losses.append(None if loss is None else (loss.started, list(loss.log), loss._index))
    assert losses[0] == losses[1]
    return columns[0], columns[1], losses


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(IN_LOOP))
def test_the_compiled_loop_runs_the_rig_on_mujoco_as_the_python_loop(name):
    """The rig's kernels (backends/rig_kernels.py) around MuJoCo's: the trace of the compiled
    loop is the python loop's, bit for bit, and so is the contact loss's draw."""
    python_loop, compiled_loop, losses = both_loops(*IN_LOOP[name])
    assert python_loop.keys() == compiled_loop.keys()
    ticks = len(python_loop["t"])
    assert ticks == len(compiled_loop["t"])  # a fall (the pushes, a1_falls) at the same tick
    assert ticks in {"a1_falls": range(50, 500), "morti_rig_pushed": range(500, 1001)}.get(
        name, [1000])
    for column in python_loop:
        assert np.array_equal(python_loop[column], compiled_loop[column]), column
    if "contact_loss" in name:
        assert losses[0][0] > 0 and losses[0][1]  # the loss happened


@pytest.mark.slow
@pytest.mark.parametrize("name", ["all", "a1"])
def test_with_loop_non_idealities_both_engines_give_the_same_trace(name, caplog):
    """On MuJoCo the compiled engine runs the rig in compiled code (no fallback said)."""
    rig_module._logged = False
    with caplog.at_level(logging.INFO, logger="morti_lab.backends.rig"):
        compiled = trace(*SHORT, *IN_LOOP[name], "control.engine=compiled")
        python = trace(*SHORT, *IN_LOOP[name], "control.engine=python")
    assert not any("python control loop" in r.message for r in caplog.records)
    for column in compiled.columns:
        assert np.allclose(np.asarray(compiled[column], dtype=float),
                           np.asarray(python[column], dtype=float), rtol=0, atol=1e-9), column


@pytest.mark.slow
def test_the_compiled_rig_runs_a_twenty_second_rollout_of_morti_rig_as_python():
    """Ten compiled calls (CHUNK ticks each) of robot=morti_rig: the contact loss's numbers
    drawn ahead per call leave its Generator where the python loop leaves it."""
    python_loop, compiled_loop, _ = both_loops("robot=morti_rig", base=["task=rollout"])
    assert len(compiled_loop["t"]) == 10000
    for column in python_loop:
        assert np.array_equal(python_loop[column], compiled_loop[column]), column


@pytest.mark.slow
def test_around_pybullet_the_rig_runs_the_python_loop_with_both_engines_alike(caplog):
    pytest.importorskip("numba")
    from morti_lab.rollout import controller_for
    from morti_lab.rollout.loop import compiled_loop

    keys = ["backend=pybullet", *IN_LOOP["all"]]
    rig_module._logged = False
    with caplog.at_level(logging.INFO, logger="morti_lab.backends.rig"):
        compiled = trace(*SHORT, *keys, "control.engine=compiled")
        python = trace(*SHORT, *keys, "control.engine=python")
    assert sum("python control loop" in r.message for r in caplog.records) == 1
    for column in compiled.columns:
        assert np.array_equal(np.asarray(compiled[column]), np.asarray(python[column])), column
    run = plain(*SHORT, *keys, "control.engine=compiled")
    setup = rollout.setup_for(run)
    assert setup.backend.kernel_glue() is None
    assert compiled_loop(setup, controller_for(setup, validate_run(run).params)) is None


def test_a_rig_with_a_replaced_backend_step_runs_the_python_loop():
    pytest.importorskip("numba")
    b = backend(*SHORT, "robot.rig.sensor_latency_ticks=1")
    assert b.kernel_glue() is not None
    b.backend.step = b.backend.step
    assert b.kernel_glue() is None


@pytest.mark.parametrize("overrides, key", [
    (["robot=a1", "robot.mount=free", "robot.rig.rail_friction_n=1"], "robot.rig.rail_friction_n"),
    (["robot=a1", "robot.rig.carriage_mass_kg=1"], "robot.rig.carriage_mass_kg"),
    (["robot.rig.sensor_latency_ticks=1.5"], "robot.rig.sensor_latency_ticks"),
    (["robot.rig.backlash_deg=-1"], "robot.rig.backlash_deg"),
    (["robot.rig.foot_damping_ns_per_m=10"], "robot.rig.foot_damping_ns_per_m"),
])
def test_rig_keys_out_of_range_name_the_key(overrides, key):
    needs(overrides)
    with pytest.raises(ConfigError, match=rf"^{key}="):
        validate_run(composed(*overrides))


def test_a_calibration_may_free_every_rig_key():
    """Every key is a plain number under ``robot.rig``: a free key of ``task=calibrate``."""
    from morti_lab.calibration.free_keys import CalibrationConfig, apply_free, check_against

    run = plain(*SHORT)
    free = {f"robot.rig.{key}": {"range": [0.0, 2.0], "why": "the rig's, not in the paper"}
            for key in vars(RigConfig())}
    calibration = CalibrationConfig.from_config({"free": free})
    check_against(calibration, run)
    point = {key: 1.0 for key in free}
    updated = apply_free(calibration, run, point)
    assert validate_run(updated).robot.options.rig.actuation_latency_ticks == 1


@pytest.mark.parametrize("backend_name", BACKENDS)
@pytest.mark.slow
def test_the_physical_non_idealities_keep_the_compiled_loop_equal_to_python(backend_name):
    keys = [f"backend={backend_name}", "robot.rig.joint_coulomb_nm=0.02",
            "robot.rig.joint_viscous_nms=0.01", "robot.rig.rail_friction_n=1",
            "robot.rig.carriage_mass_kg=0.3", "robot.rig.foot_stiffness_n_per_m=20000",
            "robot.rig.foot_damping_ns_per_m=200"]
    assert not isinstance(backend(*SHORT, *keys), RigBackend)
    compiled = trace(*SHORT, *keys, "control.engine=compiled")
    python = trace(*SHORT, *keys, "control.engine=python")
    for column in compiled.columns:
        assert np.array_equal(np.asarray(compiled[column]), np.asarray(python[column])), column
