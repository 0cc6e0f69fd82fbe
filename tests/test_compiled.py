"""control.engine=compiled against the readable Python tick: the same numbers over every gait,
every reflex set (none, each alone, all, each ablation), every option of every reflex off its
default, parameter and gait changes while the CPG runs, and MuJoCo and PyBullet rollouts through
the compiled loop; a reflex without a kernel of its own runs the Python engine and says so
once."""

from __future__ import annotations

import functools
import logging
import math
import subprocess
import sys
from dataclasses import fields
from importlib.resources import files
from typing import Any

import numpy as np
import pytest
import yaml
from conftest import plain_run

from morti_lab import registry
from morti_lab.backends.base import Observation
from morti_lab.config import ConfigError, Section, build
from morti_lab.control.controller import (
    _SAID,
    ControlConfig,
    Controller,
    MotorConstants,
    make_controller,
)
from morti_lab.cpg.params import CpgParams
from morti_lab.reflexes.base import Reflex, declared_kernel
from morti_lab.reflexes.lto import LateToeOff
from morti_lab.run_spec import validate_run

pytest.importorskip("numba")

from morti_lab.control.compiled import CompiledController, without_kernel  # noqa: E402

GAITS = ("trot", "pace", "bound", "walk")
REFLEX_SETS = tuple(sorted(p.name[:-5] for p in files("morti_lab.conf").joinpath(
    "reflexes").iterdir() if p.name.endswith(".yaml")))
TWO_PI = 2.0 * math.pi
TOUCHDOWN_LAGS = (0.0, 0.3, -0.1, -0.6)
"""rad of warped phase by which the open-loop contacts begin after the expected touchdown."""
OTHER = CpgParams(hip_offset=2.0, hip_amplitude=12.0, knee_amplitude=25.0, knee_offset=7.0,
                  frequency=1.3, knee_phase_shift=0.2, duty_factor_front=0.5,
                  duty_factor_hind=0.62, overswing=-0.05)


def spec_of(*overrides: str):
    return plain_run("task=rollout", *overrides)


def open_loop(engine: type, gait: str, reflex_set: str, *overrides: str, ticks: int = 4000
              ) -> np.ndarray:
    """The controller against contacts around its expected stance that end early or late (by
    0.4 rad, alternating every second), begin on time, late or early (:data:`TOUCHDOWN_LAGS`,
    each for 1.4 s) and flip at random, with noisy joint readings, new parameters every 1.2 s
    and a gait change at 4 s."""
    spec = validate_run(spec_of(f"gait={gait}", f"reflexes={reflex_set}", *overrides))
    motor = MotorConstants.from_robot(spec.robot.options)
    made = engine(CpgParams(), spec.gait, spec.reflexes, spec.control, motor)
    made.reset(3)
    obs = Observation()
    rng = np.random.default_rng(7)
    flips = rng.random((ticks, 4)) < 0.03
    noise = rng.normal(0.0, 0.02, (ticks, 4, 3))
    other_gait = registry.get("gait", "pace" if gait != "pace" else "trot").factory()
    names = sorted(made.reflex_active)
    rows = np.zeros((ticks, 4, 7 + len(names)))
    for tick in range(ticks):
        if tick % 600 == 0:
            made.set_params(OTHER if (tick // 600) % 2 else CpgParams())
        if tick == 2000:
            made.set_gait(other_gait)
        lag = 0.4 if (tick // 500) % 2 else -0.4
        late = TOUCHDOWN_LAGS[(tick // 700) % len(TOUCHDOWN_LAGS)]
        down = (made.warped_phase - late) % TWO_PI < math.pi + lag - late
        np.not_equal(down, flips[tick], out=obs.contact)
        obs.hip_angle[:] = made.hip_des + noise[tick, :, 0]
        obs.knee_angle[:] = made.knee_des + noise[tick, :, 1]
        obs.hip_velocity[:] = noise[tick, :, 2]
        command = made(obs)
        rows[tick, :, :7] = np.array([made.phase, made.warped_phase, made.hip_des,
                                      made.knee_des, command.hip_current, command.knee_current,
                                      command.hip_enabled]).T
        rows[tick, :, 7:] = np.array([made.reflex_active[name] for name in names]).T
    return rows


@pytest.mark.parametrize("gait", GAITS)
@pytest.mark.parametrize("reflex_set", REFLEX_SETS)
@pytest.mark.slow
def test_engines_agree_open_loop(gait: str, reflex_set: str) -> None:
    reference = open_loop(Controller, gait, reflex_set)
    compiled = open_loop(CompiledController, gait, reflex_set)
    assert np.abs(reference - compiled).max() <= 1e-9
    hip_switched_off = reference[:, :, 6].min() == 0.0
    assert hip_switched_off == (reflex_set in ("all", "etd", "no_eto", "no_ltd", "no_lto"))


def test_reflexes_fire_in_the_open_loop_run() -> None:
    """The comparison above exercises each reflex: every one is active somewhere."""
    rows = open_loop(CompiledController, "trot", "all")
    assert rows[:, :, 7:].any(axis=(0, 1)).sum() >= 4


def rollout(engine: str, *overrides: str) -> dict[str, np.ndarray]:
    from morti_lab.rollout import clear_cache, evaluate_with_trace

    cfg = spec_of(f"control.engine={engine}", "rollout.entrainment_s=3",
                  "rollout.evaluation_s=2", *overrides)
    try:
        result, trace = evaluate_with_trace(cfg, {}, 1)
    finally:
        clear_cache()
    assert not result.failed or result.fell_at_s is not None, result.failure_reason
    return trace.columns


@pytest.mark.slow
@pytest.mark.parametrize("overrides", [
    (), ("gait=pace", "reflexes=none"), ("gait=bound", "reflexes=etd"),
    ("gait=walk", "reflexes=no_eto"), ("params.hip_offset=-5",),
    ("reflexes=ltd", "params.duty_factor_front=0.45", "params.duty_factor_hind=0.45"),
    # every reflex option off its default: a margin's sign or a flag's branch shows
    ("reflexes.ltd.margin=0.2", "reflexes.ltd.decay=0.9", "reflexes.etd.margin=0.15",
     "reflexes.etd.window_start=0.3", "reflexes.etd.extra_knee_flexion=8",
     "reflexes.eto.margin=0.25", "reflexes.eto.earliest=1.2", "reflexes.lto.margin=0.3"),
    ("reflexes.etd.disable_hip=false", "reflexes.eto.retime_knee=false",
     "reflexes.lto.decelerate=true", "reflexes.lto.decay=0.9", "reflexes.lto.margin=0.1"),
])
def test_engines_agree_on_mujoco(overrides: tuple[str, ...]) -> None:
    reference, compiled = rollout("python", *overrides), rollout("compiled", *overrides)
    assert reference.keys() == compiled.keys()
    for name in reference:
        assert np.abs(reference[name] - compiled[name]).max() <= 1e-9, name


REFLEX_OPTIONS = {
    # reflex: {option: (a value off its default, the other overrides it needs to act)}
    "ltd": {"decay": ("0.9",), "margin": ("0.2",)},
    "etd": {"extra_knee_flexion": ("8",), "disable_hip": ("false",), "margin": ("0.15",),
            "window_start": ("0.3",)},
    "eto": {"retime_knee": ("false",), "margin": ("0.25",), "earliest": ("1.2",)},
    "lto": {"decelerate": ("true",), "decay": ("0.9", "reflexes.lto.decelerate=true"),
            "margin": ("0.3",)},
}
"""Every option of every reflex with a kernel, off its default: the engines must agree there too
(every margin defaults to 0, where a sign error in a kernel does not show)."""
REFLEX_OPTION_CASES = [(reflex, option) for reflex, options in REFLEX_OPTIONS.items()
                       for option in options]


def option_overrides(reflex: str, option: str) -> tuple[str, ...]:
    """The overrides that set ``option`` of ``reflex`` off its default (and what it needs)."""
    value, *needs = REFLEX_OPTIONS[reflex][option]
    return (f"reflexes.{reflex}.{option}={value}", *needs)


def test_every_option_of_every_reflex_with_a_kernel_is_varied() -> None:
    with_kernel = [name for name in registry.ordered_names("reflex")
                   if vars(registry.get("reflex", name).factory).get("kernel")]
    assert sorted(with_kernel) == sorted(REFLEX_OPTIONS)
    for name in with_kernel:
        schema = registry.get("reflex", name).schema
        assert set(REFLEX_OPTIONS[name]) == {f.name for f in fields(schema)}, name
        for option, (value, *_) in REFLEX_OPTIONS[name].items():
            assert float(yaml.safe_load(value)) != float(getattr(schema(), option)), option


@functools.cache
def open_loop_python(*overrides: str) -> np.ndarray:
    return open_loop(Controller, "trot", "all", *overrides)


@pytest.mark.parametrize(("reflex", "option"), REFLEX_OPTION_CASES)
@pytest.mark.slow
def test_engines_agree_open_loop_on_each_reflex_option(reflex: str, option: str) -> None:
    overrides = option_overrides(reflex, option)
    reference = open_loop_python(*overrides)
    compiled = open_loop(CompiledController, "trot", "all", *overrides)
    assert np.abs(reference - compiled).max() <= 1e-9
    # The option acts in this run: the comparison above tests it.
    assert not np.array_equal(reference, open_loop_python(*overrides[1:]))


def rollout_result(engine: str, *overrides: str) -> tuple[Any, dict[str, np.ndarray]]:
    """A 4 s MuJoCo rollout (2 s entrainment, 2 s evaluated) of ``engine``: result and trace."""
    from morti_lab.rollout import clear_cache, evaluate_with_trace

    cfg = spec_of(f"control.engine={engine}", "rollout.entrainment_s=2",
                  "rollout.evaluation_s=2", *overrides)
    try:
        result, trace = evaluate_with_trace(cfg, {}, 1)
    finally:
        clear_cache()
    return result, trace.columns


def figures(result: Any) -> dict[str, float]:
    """The numbers of a rollout result, by name."""
    return {"cost": result.cost, "distance_m": result.distance_m,
            "normalized_torque": result.normalized_torque, "failed": float(result.failed),
            **{f"term_{n}": v for n, v in result.terms.items()},
            **{f"reflex_{n}": v for n, v in result.reflex_activity.items()}}


@pytest.mark.parametrize(("reflex", "option"), REFLEX_OPTION_CASES)
@pytest.mark.slow
def test_engines_agree_on_mujoco_on_each_reflex_option(reflex: str, option: str) -> None:
    overrides = option_overrides(reflex, option)
    (reference, reference_trace), (compiled, compiled_trace) = (
        rollout_result(engine, *overrides) for engine in ("python", "compiled"))
    assert reference_trace.keys() == compiled_trace.keys()
    for name in reference_trace:
        assert np.abs(reference_trace[name] - compiled_trace[name]).max() <= 1e-9, name
    expected, got = figures(reference), figures(compiled)
    assert expected.keys() == got.keys()
    for name, value in expected.items():
        assert got[name] == pytest.approx(value, abs=1e-9, nan_ok=True), name


def pybullet_loops(*overrides: str) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """One PyBullet rollout of the compiled controller through the Python loop (a plain wrap
    keeps the compiled loop out) and one through the compiled loop, on the same setup."""
    pytest.importorskip("pybullet")
    from morti_lab.rollout import clear_cache, controller_for, setup_for, simulate
    from morti_lab.rollout.loop import compiled_loop

    cfg = spec_of("backend=pybullet", "rollout.entrainment_s=2", "rollout.evaluation_s=1.5",
                  *overrides)
    try:
        setup = setup_for(cfg)
        params = validate_run(cfg).params
        assert compiled_loop(setup, controller_for(setup, params)) is not None
        python_loop = simulate(setup, controller_for(setup, params), 0, params.frequency,
                               wrap=lambda part, call: call)[0]
        compiled = simulate(setup, controller_for(setup, params), 0, params.frequency)[0]
    finally:
        clear_cache()
    return python_loop.columns, compiled.columns


@pytest.mark.slow
@pytest.mark.parametrize("overrides", [
    (), ("gait=bound", "reflexes=no_eto"),
    ("perturbations=push", "perturbations.push.start_s=1.0", "perturbations.push.force=15"),
    ("perturbations=step", "perturbations.step.x=0.4", "perturbations.step.height=0.01"),
    ("params.hip_offset=-20",),  # falls after 0.6 s
])
def test_compiled_loop_on_pybullet_matches_the_python_loop(overrides: tuple[str, ...]) -> None:
    python_loop, compiled_loop = pybullet_loops(*overrides)
    assert python_loop.keys() == compiled_loop.keys()
    ticks = len(python_loop["t"])
    assert ticks == len(compiled_loop["t"])
    assert ticks > 200
    if "params.hip_offset=-20" in overrides:
        assert ticks < 500  # the fall ended both loops at the same tick
    for name in python_loop:
        assert np.array_equal(python_loop[name], compiled_loop[name]), name


@pytest.mark.slow
def test_engines_agree_on_pybullet() -> None:
    pytest.importorskip("pybullet")
    reference = rollout("python", "backend=pybullet", "gait=walk", "reflexes=no_lto")
    compiled = rollout("compiled", "backend=pybullet", "gait=walk", "reflexes=no_lto")
    for name in reference:
        assert np.abs(reference[name] - compiled[name]).max() <= 1e-9, name


@pytest.mark.slow
def test_pybullet_runs_the_python_loop_where_the_foot_tile_draws_numbers() -> None:
    pytest.importorskip("pybullet")
    from morti_lab.rollout import clear_cache, controller_for, setup_for
    from morti_lab.rollout.loop import compiled_loop

    for extra, compiled in ((), True), (("robot.foot.pressure_noise=1.0",), False):
        cfg = spec_of("backend=pybullet", *extra)
        try:
            setup = setup_for(cfg)
            setup.backend.reset(0)
            controller = controller_for(setup, validate_run(cfg).params)
            assert (compiled_loop(setup, controller) is not None) == compiled, extra
        finally:
            clear_cache()


@pytest.mark.slow
def test_compiled_loop_follows_parameter_changes() -> None:
    """Runs of the compiled loop with set_params / set_gait between them match the Python
    loop tick for tick."""
    from morti_lab.rollout import (
        clear_cache,
        controller_for,
        fall_limits,
        initial_phases,
        run_ticks,
        setup_for,
    )
    from morti_lab.rollout.compiled import compiled_runner

    traces = {}
    cfg = spec_of("rollout.entrainment_s=4", "rollout.evaluation_s=1")
    for engine in ("python", "compiled"):
        cfg["control"]["engine"] = engine
        setup = setup_for(cfg)
        controller = controller_for(setup, CpgParams())
        setup.recorder.clear()
        obs = setup.backend.reset(0)
        controller.reset(0, initial_phases(setup))
        run = compiled_runner(setup.backend, controller, setup.recorder, (), fall_limits(setup))
        assert (run is None) == (engine == "python")
        for part, change in enumerate((OTHER, registry.get("gait", "pace").factory(), None)):
            if run is None:
                obs, ran, diverged, fell = run_ticks(
                    controller, setup.backend.step, obs, 700, setup.recorder.record,
                    fall=fall_limits(setup))
            else:
                obs, ran, diverged, fell = run(700)
            assert (ran, diverged, fell) == (700, False, False), part
            if isinstance(change, CpgParams):
                controller.set_params(change)
            elif change is not None:
                controller.set_gait(change)
        traces[engine] = setup.recorder.trace().columns
        clear_cache()
    for name, column in traces["python"].items():
        assert len(column) == 2100
        assert np.abs(column - traces["compiled"][name]).max() <= 1e-9, name


class Watching(Reflex):
    """A third-party reflex: active whenever the leg has contact."""

    name = "watching"

    def __init__(self, options: object = None) -> None:
        super().__init__()

    def update(self, legs) -> None:  # noqa: ANN001
        for leg in range(4):
            self._set(leg, legs.contact[leg])


def test_a_python_reflex_runs_the_python_engine(caplog: pytest.LogCaptureFixture) -> None:
    spec = validate_run(spec_of())
    chosen = dict(spec.reflexes)
    chosen["watching"] = Section(registry.Plugin("reflex", "watching", Watching), None)
    _SAID.clear()
    with caplog.at_level(logging.INFO, logger="morti_lab.control.controller"):
        motor = MotorConstants.from_robot(spec.robot.options)
        made = [make_controller(CpgParams(), spec.gait, chosen, spec.control, motor)
                for _ in range(2)]
    assert all(type(m) is Controller for m in made)
    said = [r.getMessage() for r in caplog.records if "watching" in r.getMessage()]
    assert len(said) == 1
    obs = Observation()
    obs.contact[:] = True
    made[0](obs)
    assert made[0].reflex_active["watching"].all()
    builtin = make_controller(CpgParams(), spec.gait, spec.reflexes, spec.control,
                              MotorConstants.from_robot(spec.robot.options))
    assert type(builtin) is CompiledController


class WatchingLateToeOff(LateToeOff):
    """A built-in reflex's subclass: another update, so not the built-in's kernel."""

    def update(self, legs) -> None:  # noqa: ANN001
        for leg in range(4):
            self._set(leg, not legs.contact[leg])


class UnknownKernel(Watching):
    """A reflex that names a kernel the compiled tick does not have."""

    kernel = "no_such_kernel"


@pytest.mark.parametrize("kind", [WatchingLateToeOff, UnknownKernel])
def test_a_reflex_without_a_kernel_of_its_own_runs_the_python_engine(
        kind: type, caplog: pytest.LogCaptureFixture) -> None:
    spec = validate_run(spec_of())
    chosen = dict(spec.reflexes)
    options = spec.reflexes["lto"].options
    chosen["odd"] = Section(registry.Plugin("reflex", "odd", kind), options)
    _SAID.clear()
    with caplog.at_level(logging.INFO, logger="morti_lab.control.controller"):
        motor = MotorConstants.from_robot(spec.robot.options)
        made = make_controller(CpgParams(), spec.gait, chosen, spec.control, motor)
    assert type(made) is Controller
    said = [r.getMessage() for r in caplog.records if "no compiled kernel" in r.getMessage()]
    assert said == ["reflexes odd have no compiled kernel: running the python engine"]
    with pytest.raises(ValueError, match="odd"):
        CompiledController(CpgParams(), spec.gait, chosen, spec.control, motor)


def test_every_built_in_reflex_brings_its_kernel_and_constants() -> None:
    from morti_lab.control import kernels

    spec = validate_run(spec_of())
    used: set[int] = set()
    for name, section in spec.reflexes.items():
        reflex = section.create()
        assert declared_kernel(reflex) in kernels.REFLEX_KERNELS, name
        switch, count, activity = kernels.REFLEX_KERNELS[declared_kernel(reflex)]
        assert callable(getattr(kernels, declared_kernel(reflex)))
        assert len(reflex.kernel_constants()) == count, name
        entries = set(range(switch, switch + count + 1))
        assert not entries & used and max(entries) < kernels.CONSTANTS, name
        used |= entries
        assert kernels.LTD_ON <= activity < kernels.FLAG_ROWS
    assert not without_kernel({n: s.create() for n, s in spec.reflexes.items()})


def test_the_compiled_engine_does_not_import_the_python_one() -> None:
    """Imports point one way: the python engine's module chooses (and lazily imports) the
    compiled one, which imports the shared control config only."""
    code = ("import sys, morti_lab.control.compiled; "
            "print('morti_lab.control.controller' in sys.modules)")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          check=True, timeout=120)
    assert done.stdout.strip() == "False"


def test_engine_is_checked() -> None:
    with pytest.raises(ConfigError, match="engine"):
        build(ControlConfig, {"engine": "fortran"}, "control")


@pytest.mark.slow
def test_time_view_reads_mujoco_time() -> None:
    from morti_lab.backends.mujoco_kernels import time_view
    from morti_lab.rollout import clear_cache, setup_for

    setup = setup_for(spec_of())
    try:
        data = setup.backend.data
        view = time_view(data)
        data.time = 1.25
        assert view[0] == 1.25
    finally:
        clear_cache()
