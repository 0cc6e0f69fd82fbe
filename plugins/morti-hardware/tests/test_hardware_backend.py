"""The emulated robot end to end: the protocol, homing, sensing, current limits, the watchdog
under every injected fault, the fall stop, arm/disarm on every exit path, loop statistics."""

from __future__ import annotations

import importlib.util
import math
import os
import signal
import subprocess
import sys

import numpy as np
import pytest
from emulated_robot import make_backend

from morti_hardware.options import FAULTS
from morti_lab.backends.base import Backend, Command
from morti_lab.executors.base import exclusive_workers
from morti_lab.executors.timeout import RolloutTimeout, time_limit

DT = 0.002


@pytest.fixture
def backend_factory():
    """Emulated backends of ``backend.*`` overrides, closed after the test."""
    built = []

    def factory(*overrides: str, seed: int = 0):
        backend = make_backend(*overrides, seed=seed)
        built.append(backend)
        return backend

    yield factory
    for backend in built:
        backend.close()


def boards_on(backend) -> bool:
    return any(board.on for board in backend.stand.world.boards)


def run(backend, ticks: int, command: Command | None = None):
    command = command or Command()
    obs = backend.observation
    for _ in range(ticks):
        obs = backend.step(command)
        if obs.diverged:
            break
    return obs


def test_it_is_a_backend_and_exclusive(backend_factory):
    backend = backend_factory()
    assert isinstance(backend, Backend)
    assert backend.exclusive_realtime and backend.control_dt == pytest.approx(DT)
    assert backend.health.ok and backend.overruns == 0


def test_homing_and_sensors_read_the_emulated_robot(backend_factory):
    backend = backend_factory()
    obs = backend.reset(3)
    truth = backend.stand.world.physics.observation
    events = [e["kind"] for e in backend.safety_events]
    assert events == ["homed"]
    # the boards' rotor counters started at random offsets; homing found each hip's zero
    np.testing.assert_allclose(obs.hip_angle, truth.hip_angle, atol=2e-3)
    resolution = 2 * math.pi / 4096
    with backend:
        run(backend, 99)
        hips = truth.hip_angle.copy()  # a board reports the hip where the period began
        obs = run(backend, 1)
        np.testing.assert_allclose(obs.knee_angle, truth.knee_angle, atol=resolution)
        np.testing.assert_allclose(obs.ankle_angle, truth.ankle_angle, atol=resolution)
        np.testing.assert_allclose(obs.hip_angle, hips, atol=2e-3)
        qpos = backend.stand.world.physics.data.qpos
        assert obs.body_x == pytest.approx(float(qpos[0]), abs=1e-3)
        assert obs.body_z == pytest.approx(float(qpos[1]), abs=2e-3)
        assert obs.body_pitch == pytest.approx(float(qpos[2]), abs=resolution)
    assert obs.contact.all() and (obs.foot_pressure > 100.0).all()  # standing on the belt
    assert obs.time == pytest.approx(100 * DT)


def test_homing_fails_without_a_hall_switch(backend_factory, monkeypatch):
    backend = backend_factory("backend.homing_timeout_s=0.05")
    monkeypatch.setattr(backend.stand.world, "hall_active", lambda: [False, True, True, True])
    obs = backend.reset(0)
    assert obs.diverged and backend.health.state == "fault"
    assert "homing: no hall switch of FL" in backend.health.reason
    assert not boards_on(backend)


@pytest.mark.parametrize("overrides", [(), ("backend.max_hip_current=1.5",
                                            "backend.max_knee_current=2.0")])
def test_no_command_passes_the_current_limits(backend_factory, overrides):
    backend = backend_factory("backend.max_pitch_deg=90", "backend.rail_limit_m=5",
                              "backend.max_input_current=200", "backend.soft_start_s=0.1",
                              *overrides)
    hip_max, knee_max = backend.limits.hip_max, backend.limits.knee_max
    motors = backend.robot.options.motors
    assert hip_max <= motors.hip_max_current and knee_max <= motors.knee_max_current
    rng = np.random.default_rng(0)
    backend.reset(0)
    highest = np.zeros(2)
    with backend:
        for tick in range(300):
            command = Command(hip_current=rng.normal(0, 50, 4), knee_current=rng.normal(0, 50, 4),
                              hip_enabled=rng.random(4) < 0.8)
            if tick % 7 == 0:
                command.hip_current[tick % 4] = [math.nan, math.inf, -math.inf, 1e12][tick % 4]
                command.knee_current[(tick + 1) % 4] = -1e12
            if backend.step(command).diverged:
                break
            scale = min(1.0, tick * DT / 0.1)
            for board in backend.stand.world.boards:
                assert abs(board.hip_a) <= hip_max * scale + 1e-3
                assert -1e-9 <= board.knee_a <= knee_max * scale + 1e-3
                highest = np.maximum(highest, [abs(board.hip_a), board.knee_a])
    assert backend.health.ok
    assert highest == pytest.approx([hip_max, knee_max], abs=1e-3)  # the limits were reached
    assert backend.limits.clamped > 0


@pytest.mark.parametrize("fault", FAULTS)
def test_every_injected_fault_turns_the_motors_off_in_time(backend_factory, fault):
    backend = backend_factory(f"backend.faults=[{fault}]", "backend.fault_rate=40",
                              "backend.fault_start_s=0.05", "backend.no_contact_s=0.1")
    backend.reset(0)
    with backend:
        obs = run(backend, 1000)
    assert obs.diverged and backend.health.state == "fault", backend.health
    assert not boards_on(backend) and not backend.armed
    first = backend.statistics()["injected_faults"][0]
    assert first["kind"] == fault
    allowed = 2 * DT + (0.1 + 2 * DT if fault == "lost_contact" else 0.0)
    assert first["motors_off_after_s"] is not None
    assert 0.0 <= first["motors_off_after_s"] <= allowed + 1e-9, first
    kinds = [e["kind"] for e in backend.safety_events]
    assert kinds[:3] == ["homed", "armed", "soft_start"] and "fault" in kinds
    assert kinds[-1] == "disarmed"


@pytest.mark.slow
def test_without_faults_nothing_stops(backend_factory):
    backend = backend_factory()
    backend.reset(0)
    with backend:
        obs = run(backend, 500)
    assert not obs.diverged and backend.health.ok
    assert backend.statistics()["injected_faults"] == []


@pytest.mark.parametrize("tilt,reason", [("pitch", "pitch 35.0 deg beyond"),
                                         ("rail", "beyond its end")])
def test_fall_stop(backend_factory, tilt, reason):
    backend = backend_factory()
    backend.reset(0)
    world = backend.stand.world
    with backend:
        run(backend, 20)
        assert boards_on(backend)
        if tilt == "pitch":
            world.held = True
            world._hold_height = float(world.physics.data.qpos[1])
            world.physics.data.qpos[2] = math.radians(35.0)
            world.held = False
            obs = run(backend, 3)
        else:  # the body held, the belt runs backward (below the rail encoder's 1 mm a tick)
            world.held = True
            world._hold_height = float(world.physics.data.qpos[1])
            for _ in range(400):
                world.belt_speed = world.belt_speed_command = -0.4
                obs = backend.step(Command())
                if obs.diverged:
                    break
    assert obs.diverged and backend.health.state == "fault"
    assert backend.health.reason.startswith("fall stop") and reason in backend.health.reason
    assert "fall_stop" in [e["kind"] for e in backend.safety_events]
    assert not boards_on(backend)


def test_an_exception_inside_disarms(backend_factory):
    backend = backend_factory()
    backend.reset(0)
    with pytest.raises(RuntimeError, match="controller"):
        with backend:
            run(backend, 10)
            assert boards_on(backend) and backend.armed
            raise RuntimeError("controller failed")
    assert not boards_on(backend) and not backend.armed


@pytest.mark.parametrize("number,raised", [(signal.SIGINT, KeyboardInterrupt),
                                           (signal.SIGTERM, SystemExit)])
def test_a_stop_signal_is_an_estop(backend_factory, number, raised):
    backend = backend_factory()
    backend.reset(0)
    before = signal.getsignal(number)
    with pytest.raises(raised):
        with backend:
            run(backend, 10)
            os.kill(os.getpid(), number)  # recorded only; acted on at the next tick
            assert boards_on(backend)
            backend.step(Command())
    assert backend.health.state == "estopped" and signal.Signals(number).name in str(
        backend.health)
    assert not boards_on(backend) and signal.getsignal(number) is before


def test_a_key_estop_ends_the_rollout_without_raising(backend_factory):
    backend = backend_factory()
    backend.reset(0)
    with backend:
        run(backend, 10)
        backend.request_estop("key")
        obs = backend.step(Command())
    assert obs.diverged and backend.health.state == "estopped"
    assert not boards_on(backend)
    assert backend.reset(0) is obs and not obs.diverged and backend.health.ok  # a reset clears


def test_dry_run_never_drives_a_motor(backend_factory):
    backend = backend_factory("backend.dry_run=true")
    backend.reset(0)
    with backend:
        for _ in range(200):
            backend.step(Command(hip_current=np.full(4, 3.0), knee_current=np.full(4, 3.0)))
            assert not boards_on(backend)
    assert backend.health.ok
    assert "dry run" in [e for e in backend.safety_events if e["kind"] == "armed"][0]["detail"]


@pytest.mark.slow
def test_loop_statistics_under_a_slow_bus(backend_factory):
    fast = backend_factory()
    fast.reset(0)
    with fast:
        run(fast, 200)
    stats = fast.statistics()
    assert stats["overruns"] == 0 and stats["ticks"] == 200
    assert stats["tick_p50_ms"] == pytest.approx(2.0) and stats["tick_p99_ms"] == pytest.approx(2.0)
    slow = backend_factory("backend.bus_latency_s=0.000135")  # 20 transfers a tick, 28 with feet
    slow.reset(0)
    with slow:
        obs = run(slow, 200)
    stats = slow.statistics()
    assert not obs.diverged and slow.health.ok
    assert stats["overruns"] >= 199 and stats["tick_p50_ms"] > 2.5
    assert stats["worst_late_ms"] < 2.0
    stalled = backend_factory("backend.bus_latency_s=0.0002")
    stalled.reset(0)
    with stalled:
        obs = run(stalled, 50)
    assert obs.diverged and "deadline missed by" in stalled.health.reason
    assert not boards_on(stalled)


def test_the_rollout_timeout_never_interrupts_a_step(backend_factory, monkeypatch):
    backend = backend_factory()
    backend.reset(0)
    wait = backend.deadlines.wait

    def slow_wait():
        end = __import__("time").perf_counter() + 0.05
        while __import__("time").perf_counter() < end:
            pass
        return wait()

    monkeypatch.setattr(backend.deadlines, "wait", slow_wait)
    with backend:
        with pytest.raises(RolloutTimeout):
            with time_limit(0.01, whole_call=True):
                backend.step(Command())
        assert backend.observation.time == pytest.approx(DT)  # the step ran to its end
        assert backend.health.ok


def test_executors_run_one_rollout_at_a_time_on_it():
    cfg = {"backend": {"name": "hardware"}}
    assert exclusive_workers(cfg, None, 8) == 1
    assert exclusive_workers({"backend": {"name": "mujoco"}}, None, 8) == 8
    with pytest.raises(ValueError, match="executor.workers=2: backend=hardware is exclusive"):
        exclusive_workers(cfg, 2, 8)


@pytest.mark.slow
@pytest.mark.parametrize("args,message", [
    (["executor.workers=2", "backend.bus=emulated"],
     "executor.workers=2: backend=hardware is exclusive and real-time: one rollout at a time"),
    (["task=hardware_validation", "backend=mujoco"], "task=hardware_validation runs on backend"),
    (["task=rollout", "backend.bus=emulated", "backend.faults=[drop_frame]"],
     "unknown fault 'drop_frame'"),
    (["task=rollout"], "backend.bus=spi: needs spidev"),
])
def test_bad_runs_stop_with_one_line(tmp_path, args, message):
    if "needs spidev" in message and importlib.util.find_spec("spidev") is not None:
        pytest.skip("this computer has the robot's bus libraries")
    argv = ["backend=hardware", *args] if "backend=mujoco" not in args else args
    result = subprocess.run([sys.executable, "-m", "morti_lab.app", *argv,
                             f"hydra.run.dir={tmp_path / 'run'}"], capture_output=True, text=True,
                            timeout=120, cwd=tmp_path)
    assert result.returncode == 2, result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0], lines
    assert not (tmp_path / "run").exists()


def test_the_backend_reaches_the_robot_through_its_stand_only():
    """What only a stand can do is the stand's: no name in the backend's code (its docstrings
    aside) is about the emulator, and no branch asks which bus it is on."""
    import ast
    import inspect

    from morti_hardware import backend

    tree = ast.parse(inspect.getsource(backend))
    names = {node.id for node in ast.walk(tree) if isinstance(node, ast.Name)}
    names |= {node.attr for node in ast.walk(tree) if isinstance(node, ast.Attribute)}
    names |= {alias.name for node in ast.walk(tree) if isinstance(node, ast.ImportFrom)
              for alias in node.names} | {node.module for node in ast.walk(tree)
                                          if isinstance(node, ast.ImportFrom)}
    assert not [name for name in names if "emulat" in name.lower()]
    assert "bus" not in {node.attr for node in ast.walk(tree) if isinstance(node, ast.Attribute)}


def test_the_operator_lowers_the_robot_and_answers_with_enter(monkeypatch, capsys):
    import io

    from morti_hardware.stand import OperatorStand

    class Closed:
        closed = False

        def close(self):
            self.closed = True

    buses = (Closed(), Closed(), Closed())
    stand = OperatorStand(buses)
    stand.reset(0, air=True)
    assert not stand.on_ground
    stand.reset(0, air=False)
    assert stand.on_ground  # a rollout that starts on the belt needs no operator
    stand.reset(0, air=True)
    monkeypatch.setattr("sys.stdin", io.StringIO("\n"))
    stand.lower()
    stand._prompt.join(timeout=5)
    assert stand.on_ground
    assert "lower the robot onto the treadmill, then press Enter" in capsys.readouterr().out
    stand.lower()  # a second call while the prompt is answered prompts no more
    assert capsys.readouterr().out == ""
    assert stand.report() == {}
    stand.close()
    assert all(bus.closed for bus in buses)


def test_the_emulated_stand_holds_lowers_and_reports_its_faults(backend_factory):
    backend = backend_factory()
    backend.start = "air"
    backend.reset(0)
    assert not backend.on_ground
    backend.lower()
    with backend:
        obs = run(backend, 400)
    assert not obs.diverged and backend.on_ground
    assert backend.statistics()["injected_faults"] == []
