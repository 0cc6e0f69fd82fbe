"""The rollout layer below the tasks: the default rollout's trace pinned, one ``rollout`` section
for every task (old spellings refused, stored old configs upgraded), one control period, the
validated spec handed down, one loop, one failed-result constructor and serialiser, backends
released in one place, and no task importing another."""

from __future__ import annotations

import ast
import hashlib
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import toy_evaluators  # noqa: F401 (registers the toy evaluators)
import yaml
from conftest import morti_lab_command
from hydra import compose, initialize_config_module
from test_rollout import fresh_cache, plain  # noqa: F401 (fresh_cache: an autouse fixture)

import morti_lab
from morti_lab import rollout
from morti_lab.app import run_task
from morti_lab.campaign import CONFIG_FILE, resolve_run
from morti_lab.cli_checks import preflight
from morti_lab.config import ConfigError
from morti_lab.cpg.params import CpgParams
from morti_lab.results.journal import outcome_row
from morti_lab.results.result import HEADLINE_FIELDS, RolloutResult
from morti_lab.run_spec import MOVED_KEYS, upgrade_stored, validate_run
from morti_lab.tasks.bench import _profile_parts

DEFAULT_TRACE_MD5 = "2a261796e29ae9ba567aa6a17eac2435"
"""md5 of trace.csv of ``morti-lab task=rollout`` (MuJoCo, the paper's defaults)."""
SHORT = ["task=rollout", "rollout.entrainment_s=1", "rollout.evaluation_s=1"]
TASKS_DIR = Path(morti_lab.__file__).parent / "tasks"


def composed(*overrides: str):
    with initialize_config_module("morti_lab.conf", version_base="1.3"):
        return compose("config", overrides=list(overrides))


@pytest.mark.slow
def test_the_default_rollouts_trace_is_unchanged(tmp_path):
    run_task(composed("task=rollout"), tmp_path)
    digest = hashlib.md5((tmp_path / "trace.csv").read_bytes()).hexdigest()
    assert digest == DEFAULT_TRACE_MD5


def test_a_trace_is_written_as_pandas_writes_it(tmp_path):
    import pandas as pd

    from morti_lab.results.trace import Trace

    rng = np.random.default_rng(3)
    columns = {
        "t": np.arange(50) * 0.002,
        "x_body": rng.normal(0.0, 1e3, 50) ** 3,
        "small": rng.normal(0.0, 1e-7, 50),
        "odd": np.array([np.nan, np.inf, -np.inf, -0.0, 0.0, 1.0, 123456.5, 1234567.0, 1e-5,
                         2.5e-320] * 5),
        "count": np.arange(50, dtype=np.int64) * 100_001,
        "flag": np.arange(50) % 3 == 0,
        "a, quoted \"name\"": np.linspace(-1.0, 1.0, 50),
    }
    Trace(columns).to_csv(tmp_path / "mine.csv")
    pd.DataFrame(columns).to_csv(tmp_path / "pandas.csv", index=False, float_format="%.6g")
    assert (tmp_path / "mine.csv").read_bytes() == (tmp_path / "pandas.csv").read_bytes()


@pytest.mark.parametrize("task", ["rollout", "campaign", "calibrate", "parity", "bench"])
def test_every_task_that_rolls_out_reads_the_rollout_section(task):
    spec = validate_run(composed(f"task={task}", "rollout.entrainment_s=2.5",
                                 "rollout.evaluation_s=3", "rollout.stop_at_fall=false"))
    assert (spec.rollout.entrainment_s, spec.rollout.evaluation_s) == (2.5, 3.0)
    assert spec.rollout.stop_at_fall is False
    for name in ("entrainment_s", "evaluation_s", "stop_at_fall"):
        assert not hasattr(spec.task.options, name)


def test_a_rollout_runs_as_long_as_the_rollout_section_says():
    result = rollout.evaluate(plain([*SHORT, "rollout.evaluation_s=0.5"]), {}, 0)
    assert result.sim_time_s == pytest.approx(1.5, abs=0.003)
    assert result.extra["entrainment_s"] == 1.0


@pytest.mark.parametrize("value", ["-1", "0", "601"])
def test_rollout_durations_out_of_range_name_the_key(value):
    key = "rollout.entrainment_s" if value == "-1" else "rollout.evaluation_s"
    with pytest.raises(ConfigError, match=rf"^{key}="):
        validate_run(composed(f"{key}={value}"))


@pytest.mark.parametrize("old", sorted(MOVED_KEYS))
def test_an_old_key_on_the_command_line_names_the_new_one(old):
    with pytest.raises(ConfigError) as raised:
        preflight("morti_lab.conf", ["task=rollout", f"{old}=1"])
    assert raised.value.key == old and MOVED_KEYS[old] in str(raised.value)


def test_an_old_key_in_a_config_names_the_new_one():
    cfg = plain(["task=campaign"])
    cfg["task"]["evaluation_s"] = 4.0
    with pytest.raises(ConfigError, match=r"task.evaluation_s=4.0: has moved: set "
                                          r"rollout.evaluation_s instead"):
        validate_run(cfg)


@pytest.mark.slow
def test_the_command_refuses_an_old_key_with_one_line_and_writes_nothing(tmp_path):
    run_dir = tmp_path / "run"
    done = morti_lab_command(None, "task=rollout", "task.entrainment_s=1",
                             f"hydra.run.dir={run_dir}")
    assert done.returncode == 2
    assert done.stderr.strip().splitlines() == [
        "morti-lab: error: task.entrainment_s=1: has moved: set rollout.entrainment_s instead"]
    assert not run_dir.exists()


def test_a_stored_config_with_the_old_keys_is_upgraded():
    stored = {"task": {"name": "campaign", "entrainment_s": 3.0, "stop_at_fall": False,
                       "evaluator": "morti_lab.tasks.rollout:evaluate"}, "seed": 1}
    upgraded = upgrade_stored(stored)
    assert upgraded["rollout"] == {"entrainment_s": 3.0, "stop_at_fall": False}
    assert upgraded["task"] == {"name": "campaign", "evaluator": "rollout"}
    assert stored["task"]["entrainment_s"] == 3.0  # a copy
    current = {"task": {"name": "rollout"}, "rollout": {"evaluation_s": 2.0}}
    assert upgrade_stored(current) is current


@pytest.mark.slow
def test_a_campaign_stored_with_the_old_keys_resumes(tmp_path):
    cfg = composed("task.evaluator=quadratic", "executor=serial", "task.rollouts=3",
                   "task.initial_random=2", "rollout.entrainment_s=0.7")
    run_task(cfg, tmp_path)
    stored = yaml.safe_load((tmp_path / CONFIG_FILE).read_text())
    stored["task"].update(stored.pop("rollout"))  # as an earlier version wrote it
    (tmp_path / CONFIG_FILE).write_text(yaml.safe_dump(stored, sort_keys=False))
    overrides = [f"task.resume={tmp_path}", "task.rollouts=5", "executor=serial"]
    resumed, spec = resolve_run(composed(*overrides), overrides)
    assert spec.rollout.entrainment_s == 0.7 and "entrainment_s" not in resumed["task"]
    run_task(composed(*overrides), tmp_path / "elsewhere", overrides)
    assert len((tmp_path / "rollouts.csv").read_text().splitlines()) == 1 + 5


def test_a_control_rate_the_backend_does_not_run_is_refused():
    with pytest.raises(ConfigError, match=r"^control.control_hz=1000.0: must equal the "
                                          r"backend's control rate, 500 Hz"):
        validate_run(composed("task=rollout", "control.control_hz=1000"))
    spec = validate_run(composed("task=rollout", "control.control_hz=1000",
                                 "backend.control_substeps=1"))
    assert spec.control.dt == pytest.approx(0.001)


def test_a_backend_that_hides_its_rate_is_checked_when_built():
    cfg = plain(SHORT)
    spec = validate_run(cfg)
    mismatched = replace(spec, control=replace(spec.control, control_hz=250.0))
    with pytest.raises(ConfigError, match=r"^control.control_hz=250.0: must equal backend "
                                          r"'mujoco''s control rate, 500 Hz"):
        rollout.setup_for(cfg, spec=mismatched)
    assert not rollout.setup._SETUPS


@pytest.mark.slow
def test_the_validated_spec_flows_down(monkeypatch, tmp_path):
    calls = []
    import morti_lab.campaign.resume as resume_module
    import morti_lab.rollout.setup as setup_module

    for module in (setup_module, resume_module):
        real = module.validate_run
        monkeypatch.setattr(module, "validate_run",
                            lambda cfg, real=real: calls.append(1) or real(cfg))
    run_task(composed(*SHORT), tmp_path)
    assert len(calls) == 1  # the command's own validation; the rollout gets that spec


@pytest.mark.slow
def test_bench_profiles_the_same_ticks_as_the_rollout():
    for overrides in (SHORT, [*SHORT, "cost.failure.min_height_m=10"]):
        setup = rollout.setup_for(plain(overrides))
        cpg = setup.spec.params
        trace, _ = rollout.simulate(setup, rollout.controller_for(setup, cpg), 0, cpg.frequency)
        controls, spent = _profile_parts(setup, cpg, 0)
        assert len(controls) == len(trace) and controls.shape[1] > 0
        assert min(spent.values()) > 0.0
    assert len(trace) == 1  # the second one "fell" at its first tick and stopped


def test_the_loop_stops_at_divergence_before_recording():
    class Obs:
        def __init__(self, tick):
            self.diverged, self.body_z, self.body_pitch, self.tick = tick == 3, 1.0, 0.0, tick

    recorded = []
    ticks = iter(range(1, 100))
    obs, ran, diverged, fell = rollout.run_ticks(
        lambda obs: None, lambda command: Obs(next(ticks)), Obs(0), 10,
        lambda obs, state: recorded.append(obs.tick))
    assert (ran, diverged, fell, recorded) == (3, True, False, [1, 2])


def test_the_loop_stops_at_a_fall_after_recording_it():
    heights = iter([0.3, 0.2, 0.1, 0.3])

    class Obs:
        diverged, body_pitch = False, 0.0

        def __init__(self):
            self.body_z = next(heights)

    recorded = []
    obs, ran, diverged, fell = rollout.run_ticks(
        lambda obs: None, lambda command: Obs(), None, 10,
        lambda obs, state: recorded.append(obs.body_z), fall=(0.15, math.radians(60)))
    assert (ran, diverged, fell, recorded) == (3, False, True, [0.3, 0.2, 0.1])


def test_one_failed_result_everywhere():
    failed = RolloutResult.failure({"hip_amplitude": 1.0}, 100.0, "because",
                                   terms=["distance", "pitch"], wall_time_s=0.5)
    assert failed.failed and failed.cost == 100.0 and failed.failure_reason == "because"
    assert all(math.isnan(v) for v in [*failed.terms.values(), *failed.raw_terms.values()])
    assert list(failed.terms) == ["distance", "pitch"] and failed.wall_time_s == 0.5
    result = rollout.evaluate(plain(SHORT), {"hip_amplitude": 400.0}, 0)
    assert result.failed and list(result.terms) == list(plain(SHORT)["cost"]["terms"])
    assert result.extra["backend"] == "mujoco"


def test_the_journal_row_is_the_results_own_row():
    result = rollout.evaluate(plain(SHORT), {}, 0)
    row = outcome_row(result, {"hip_amplitude": 16.0}, "here/1", 2.5)
    flat = result.row()
    assert list(flat)[: len(HEADLINE_FIELDS)] == list(HEADLINE_FIELDS)
    assert {k: row[k] for k in flat} == flat
    assert row["wall_time_s"] == 2.5 and row["worker"] == "here/1"
    assert row["hip_amplitude"] == 16.0
    assert set(result.terms) == {k.removeprefix("term_") for k in flat if k.startswith("term_")}


def test_backends_are_released_however_a_task_ends(monkeypatch, tmp_path):
    import morti_lab.campaign.resume as resume

    closed = []
    cfg = composed(*SHORT)
    spec = validate_run(cfg)

    def failing(spec, cfg, run_dir):
        setup = rollout.setup_for(plain(SHORT))
        real = setup.backend.close
        monkeypatch.setattr(setup.backend, "close", lambda: closed.append(True) or real())
        raise RuntimeError("the task broke")

    task = replace(spec.task, plugin=replace(spec.task.plugin, factory=failing))
    monkeypatch.setattr(resume, "resolve_run",
                        lambda cfg, overrides: (cfg, replace(spec, task=task)))
    with pytest.raises(RuntimeError, match="the task broke"):
        run_task(cfg, tmp_path)
    assert closed == [True] and not rollout.setup._SETUPS


def test_the_cpg_task_runs_through_the_one_loop(monkeypatch):
    from morti_lab.control.controller import Controller, MotorConstants
    from morti_lab.tasks import cpg

    calls = []
    real = cpg.run_ticks
    monkeypatch.setattr(cpg, "run_ticks", lambda *a, **k: calls.append(a[3]) or real(*a, **k))
    spec = validate_run(composed("task=cpg"))
    motor = MotorConstants.from_robot(spec.robot.options)
    controller = Controller(CpgParams(), spec.gait, spec.reflexes, spec.control, motor)
    controller.reset(0, None)
    trace = cpg.run_open_loop(controller, 0.1)
    assert calls == [50] and np.all(np.diff(trace.time) > 0) and len(trace.time) == 50


def _task_imports(path: Path) -> list[str]:
    found = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom) and node.module:
            names = [node.module, *(f"{node.module}.{a.name}" for a in node.names)]
        elif isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        else:
            continue
        found += [n for n in names if n.startswith("morti_lab.tasks.")
                  or n == "morti_lab.tasks"]
    return found


@pytest.mark.parametrize("path", sorted(p.name for p in TASKS_DIR.glob("*.py")
                                        if p.name != "__init__.py"))
def test_no_task_imports_another_task(path):
    assert _task_imports(TASKS_DIR / path) == []


def test_the_layers_below_the_tasks_import_no_task():
    root = TASKS_DIR.parent
    below = [p for p in root.rglob("*.py") if "tasks" not in p.relative_to(root).parts]
    assert below and {str(p.relative_to(root)): _task_imports(p) for p in below
                      if _task_imports(p)} == {}


def test_a_protocol_runs_its_phases_in_order_on_the_one_loop():
    """simulate's phases: ``enter`` before a phase's first tick, ``until`` ends a phase early,
    ``missed`` acts when it never held; the trace spans every phase and says when each began.
    One phase of the run's ticks is the rollout as it always was."""
    setup = rollout.setup_for(plain(SHORT))
    cpg = setup.spec.params
    calls: list[tuple[str, int]] = []

    def recorded() -> int:  # the protocol is longer than the run: a recorder that holds it
        return len(setup.recorder)

    def at(name: str):
        return lambda backend: calls.append((name, recorded()))

    phases = (rollout.Phase("air", 100, enter=at("air")),
              rollout.Phase("lowering", 300, enter=at("lowering"),
                            until=lambda: recorded() >= 150, missed=at("lowering missed")),
              rollout.Phase("settling", 50, until=lambda: False, missed=at("settling missed")),
              rollout.Phase("run", 1200))
    trace, diverged = rollout.simulate(setup, rollout.controller_for(setup, cpg), 0,
                                       cpg.frequency, phases=phases)
    dt = setup.backend.control_dt
    assert not diverged and len(trace) == 100 + 50 + 50 + 1200  # lowering ended at tick 150
    assert calls == [("air", 0), ("lowering", 100), ("settling missed", 200)]
    assert trace.meta["phases"] == pytest.approx({"air": 0.0, "lowering": 100 * dt,
                                                  "settling": 150 * dt, "run": 200 * dt})
    plain_trace, _ = rollout.simulate(setup, rollout.controller_for(setup, cpg), 0, cpg.frequency)
    one, _ = rollout.simulate(setup, rollout.controller_for(setup, cpg), 0, cpg.frequency,
                              phases=(rollout.Phase("run", setup.ticks),))
    assert plain_trace.meta["phases"] == {"run": 0.0}
    for name in plain_trace.columns:
        assert np.array_equal(plain_trace[name], one[name]), name
