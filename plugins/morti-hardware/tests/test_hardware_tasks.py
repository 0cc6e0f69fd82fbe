"""task=hardware_validation in the emulator (short durations), its resume, task=sim2real on its
output, and its sets as calibration targets."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np
import pytest
import yaml
from emulated_robot import EMULATED
from hydra import compose, initialize_config_module
from hydra.core.global_hydra import GlobalHydra

from morti_hardware.tasks import (
    SIM2REAL_FILE,
    VALIDATION_FILE,
    ValidationOptions,
    parameter_sets,
    stable_start,
)
from morti_lab import registry
from morti_lab.app import run_task
from morti_lab.calibration.target import load_target
from morti_lab.config import ConfigError, RangeError

SHORT = ["task.sets=2", "task.air_s=0.3", "task.run_s=2.5", "rollout.entrainment_s=0.6",
         "rollout.evaluation_s=1.5"]


def run(run_dir: Path, *overrides: str):
    registry.load_plugins()
    GlobalHydra.instance().clear()
    with initialize_config_module("morti_lab.conf", version_base="1.3"):
        cfg = compose("config", list(overrides))
    GlobalHydra.instance().clear()
    return run_task(cfg, run_dir, list(overrides))


def rows(path: Path) -> list[dict[str, str]]:
    with path.open() as file:
        return list(csv.DictReader(file))


@pytest.fixture(scope="module")
def campaign(tmp_path_factory) -> Path:
    """A small simulated campaign: the simulation side of sim2real."""
    run_dir = tmp_path_factory.mktemp("campaign")
    run(run_dir, "executor=serial", "task.rollouts=2", "task.initial_random=2",
        "rollout.entrainment_s=0.5", "rollout.evaluation_s=1.5")
    return run_dir


@pytest.fixture(scope="module")
def validation(tmp_path_factory) -> Path:
    """A short validation around params.* (the paper's simulated optimum, Table S6)."""
    run_dir = tmp_path_factory.mktemp("validation")
    run(run_dir, "task=hardware_validation", *EMULATED, *SHORT)
    return run_dir


@pytest.mark.slow
def test_validation_runs_the_protocol(validation: Path):
    stored = yaml.safe_load((validation / "validation_sets.yaml").read_text())
    optimum = {name: stored["optimum"][name] for name in stored["varied"]}
    assert set(optimum) == {"hip_offset", "hip_amplitude", "knee_phase_shift", "overswing",
                            "duty_factor_front", "duty_factor_hind"}
    journal = rows(validation / VALIDATION_FILE)
    assert [row["index"] for row in journal] == ["0", "1"]
    for index, row in enumerate(journal):
        assert row["failed"] == "false", row["failure_reason"]
        for name, value in optimum.items():  # within ±10 % of the optimum
            assert abs(float(row[name]) - value) <= 0.1 * abs(value) + 1e-12
        assert any(float(row[n]) != v for n, v in optimum.items() if v)
        result = yaml.safe_load((validation / f"set_{index:03d}" / "result.json").read_text())
        ground = result["extra"]["on_ground_s"]
        assert ground == pytest.approx(0.3 + 0.04 / 0.2, abs=0.005)  # air, then lowered
        assert float(row["window_start_s"]) >= ground + 0.6 - 1e-9  # rollout.entrainment_s
        assert result["extra"]["entrainment_s"] == pytest.approx(float(row["window_start_s"]))
        assert float(row["x_body_m"]) > 0 and math.isfinite(float(row["cost"]))
        kinds = [event["kind"] for event in result["safety_events"]]
        assert kinds == ["homed", "armed", "soft_start", "disarmed"]
        assert result["extra"]["loop"]["overruns"] == 0
        assert (validation / f"set_{index:03d}" / "trace.csv").is_file()


@pytest.mark.slow
def test_a_validation_resumes_where_it_stopped(validation: Path, tmp_path: Path):
    journal = validation / VALIDATION_FILE
    lines = journal.read_text().splitlines(keepends=True)
    journal.write_text("".join(lines[:-1]))  # the second set never finished
    kept = (validation / "set_000" / "result.json").stat().st_mtime_ns
    run(tmp_path, "task=hardware_validation", *EMULATED, f"task.resume={validation}")
    assert journal.read_text().splitlines(keepends=True)[1] == lines[1]
    assert len(rows(journal)) == 2
    assert (validation / "set_000" / "result.json").stat().st_mtime_ns == kept


@pytest.mark.slow
def test_sim2real_on_the_validation(validation: Path, campaign: Path, tmp_path: Path):
    run(tmp_path, "task=sim2real", f"task.sim={campaign}", f"task.real={validation}")
    table = (tmp_path / SIM2REAL_FILE).read_text()
    hardware = rows(validation / VALIDATION_FILE)
    simulated = [r for r in rows(campaign / "rollouts.csv") if r["failed"] == "false"]
    best = min(simulated, key=lambda r: float(r["cost"]))
    lines = {line.split("|")[1].strip(): line for line in table.splitlines()
             if line.startswith("| ") and "---" not in line}
    costs = [float(r["cost"]) for r in hardware]
    cells = lines["total"].split("|")
    assert float(cells[2]) == pytest.approx(float(best["cost"]), abs=1e-3)
    assert cells[3].strip() == f"{np.mean(costs):.3f} ± {np.std(costs, ddof=1):.2f}"
    gap = 100 * (np.mean(costs) - float(best["cost"])) / float(best["cost"])
    assert cells[4].strip() == f"{gap:+.0f} %"
    for term in ("distance", "pitch", "feedback", "contact", "periodicity"):
        assert term in lines
    assert (tmp_path / "sim2real.png").stat().st_size > 10_000


@pytest.mark.slow
def test_sim2real_with_a_validation_on_the_simulation_side(validation: Path, tmp_path: Path):
    """task.sim may be a validation (e.g. the emulated ideal model's): its sets' mean is the
    simulation column; against itself every gap is 0."""
    run(tmp_path, "task=sim2real", f"task.sim={validation}", f"task.real={validation}")
    table = (tmp_path / SIM2REAL_FILE).read_text()
    assert f"the mean of the sets of `{validation}`" in table
    lines = {line.split("|")[1].strip(): line.split("|") for line in table.splitlines()
             if line.startswith("| ") and "---" not in line}
    costs = [float(r["cost"]) for r in rows(validation / VALIDATION_FILE)]
    assert float(lines["total"][2]) == pytest.approx(np.mean(costs), abs=1e-3)
    assert lines["total"][4].strip() in ("+0 %", "-0 %")
    assert (tmp_path / "sim2real.png").is_file()


def test_sim2real_refuses_a_simulation_side_without_a_journal(tmp_path: Path):
    with pytest.raises(ConfigError, match="rollouts.csv or validation.csv"):
        run(tmp_path, "task=sim2real", f"task.sim={tmp_path}", f"task.real={tmp_path}")


@pytest.mark.slow
def test_a_validation_set_is_a_calibration_target(validation: Path):
    target = load_target(str(validation / "set_001"))
    result = yaml.safe_load((validation / "set_001" / "result.json").read_text())
    for name, value in result["terms"].items():
        assert target.wanted[f"term_{name}"] == pytest.approx(value)
    assert "mean_height_m" in target.wanted


def test_parameter_sets_stay_within_the_variation():
    optimum = {"hip_amplitude": 14.0, "overswing": 0.5, "frequency": 1.0}
    sets = parameter_sets(optimum, ["hip_amplitude", "overswing"], 50, 0.1, seed=3)
    assert sets == parameter_sets(optimum, ["hip_amplitude", "overswing"], 50, 0.1, seed=3)
    values = np.array([[s["hip_amplitude"], s["overswing"]] for s in sets])
    assert (np.abs(values / [14.0, 0.5] - 1) <= 0.1).all()
    assert (np.abs(values / [14.0, 0.5] - 1) > 0.05).any()
    assert all(s["frequency"] == 1.0 for s in sets)


def test_the_window_starts_once_the_gait_is_stable():
    t = np.arange(0.0, 20.0, 0.002)
    speed = np.where(t < 6.0, 0.05 * t, 0.3)  # accelerates until 6 s, then steady
    x = np.cumsum(speed) * 0.002
    start, stable = stable_start(t, x, 1.0, 2.0, 5.0, 0.05, cycle_s=1.0, end_s=20.0)
    assert stable and start == pytest.approx(8.0)
    start, stable = stable_start(t, 0.01 * t**2, 1.0, 2.0, 5.0, 0.05, cycle_s=1.0, end_s=20.0)
    assert not stable and start == pytest.approx(15.0)


def test_the_run_on_the_belt_must_hold_the_settling_and_the_window():
    options = ValidationOptions(run_s=5.0)
    options.check_run({"backend": {"name": "hardware"},
                       "rollout": {"entrainment_s": 2.0, "evaluation_s": 3.0}})
    with pytest.raises(ConfigError, match=r"^task.run_s=5.0: must hold rollout.entrainment_s"):
        options.check_run({"backend": {"name": "hardware"},
                           "rollout": {"entrainment_s": 2.0, "evaluation_s": 3.5}})
    with pytest.raises(ConfigError, match="^backend=mujoco: task=hardware_validation runs on"):
        options.check_run({"backend": {"name": "mujoco"}, "rollout": {}})


@pytest.mark.parametrize("values,key", [({"sets": 0}, "sets"),
                                        ({"params_file": "missing.yaml"}, "params_file"),
                                        ({"variation": 0.9}, "variation")])
def test_validation_options_say_what_is_wrong(values, key):
    with pytest.raises(RangeError, match=f"^{key}="):
        ValidationOptions(**values)


@pytest.mark.slow
def test_ctrl_c_stops_a_validation_resumable(tmp_path: Path, monkeypatch):
    import os
    import signal

    from morti_hardware.backend import HardwareBackend

    stopped = []

    def interrupt_while_lowering(backend):
        stopped.append(backend)
        os.kill(os.getpid(), signal.SIGINT)  # an operator's Ctrl-C: an e-stop at the next tick

    monkeypatch.setattr(HardwareBackend, "lower", interrupt_while_lowering)
    with pytest.raises(SystemExit) as exit_info:
        run(tmp_path, "task=hardware_validation", *EMULATED, *SHORT)
    assert exit_info.value.code == 130
    assert rows(tmp_path / VALIDATION_FILE) == []  # nothing journalled: a resume runs set 0
    backend = stopped[0]
    assert backend.health.state == "estopped" and "SIGINT" in backend.health.reason
    assert not any(board.on for board in backend.stand.world.boards)


@pytest.mark.slow
def test_a_fall_stops_a_validation_set(tmp_path: Path):
    """The validation runs on the core's rollout loop, its fall check included: with a pitch
    limit of 1° the set ends at the first tick beyond it, is journalled as failed, and the
    campaign's fall rule says so."""
    run(tmp_path, "task=hardware_validation", *EMULATED, *SHORT, "task.sets=1",
        "cost.failure.max_pitch_deg=1")
    row = rows(tmp_path / VALIDATION_FILE)[0]
    assert row["failed"] == "true" and "fell at" in row["failure_reason"]
    trace = rows(tmp_path / "set_000" / "trace.csv")
    pitch = np.abs([float(r["pitch"]) for r in trace])
    assert pitch[-1] > 1.0 and (pitch[:-1] <= 1.0).all()  # stopped at the fall, not after it
    assert float(trace[-1]["t"]) < 0.3 + 0.2 + 2.5 - 0.1  # before the protocol's end


@pytest.mark.slow
def test_a_robot_not_lowered_in_time_is_estopped_and_the_set_fails(tmp_path: Path, monkeypatch):
    """The lowering phase ends when the stand says the robot is on the belt; when it never does
    within ``task.lowering_wait_s``, the loop e-stops, the set fails with the reason and the
    validation stops, resumable."""
    from morti_hardware.emulator import Emulator

    monkeypatch.setattr(Emulator, "lower", lambda self: None)  # the lift never moves
    run(tmp_path, "task=hardware_validation", *EMULATED, *SHORT, "task.lowering_wait_s=0.2")
    journal = rows(tmp_path / VALIDATION_FILE)
    assert len(journal) == 1 and journal[0]["failed"] == "true"
    assert "not lowered within 0.2 s" in journal[0]["failure_reason"]
    result = yaml.safe_load((tmp_path / "set_000" / "result.json").read_text())
    assert result["extra"]["on_ground_s"] is None and result["extra"]["estopped"]
    trace = rows(tmp_path / "set_000" / "trace.csv")
    assert float(trace[-1]["t"]) == pytest.approx(0.3 + 0.2, abs=0.005)  # air, then the wait
