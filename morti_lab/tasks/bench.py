"""``task=bench``: how fast a rollout runs. Times the rollout loop (backend, controller,
recorder), the bare physics of the same model replaying the motor currents of that very rollout
(the same ``mj_step`` calls, sensors included), and each part per tick in an instrumented pass
of the Python loop; writes bench.json (a benchmark: it prints figures, it asserts nothing).
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from morti_lab import registry
from morti_lab.config import build, check_range, defaults_from, to_container
from morti_lab.cpg.params import CpgParams
from morti_lab.rollout import controller_for, setup_for, simulate
from morti_lab.rollout.loop import compiled_loop
from morti_lab.run_spec import RunSpec

BENCH_FILE = "bench.json"


@dataclass(frozen=True)
@defaults_from("task/bench.yaml")
class BenchOptions:
    repeats: int  # timed repetitions of each measurement; the fastest is reported

    def __post_init__(self) -> None:
        check_range(self, "repeats", 1, 100)


@dataclass
class BenchResult:
    backend: str  # the backend's name
    engine: str  # the controller's tick that ran: compiled or python (control.engine)
    loop: str  # the rollout loop that ran: compiled (one numba call per run of ticks) or python
    simulated_s: float  # simulated seconds of one rollout
    ticks: int  # control ticks of one rollout
    physics_steps: int  # physics steps of one rollout (control_substeps per tick)
    rollout_wall_s: float  # wall seconds of the rollout loop (backend + controller + recorder)
    physics_only_wall_s: float  # wall seconds of the bare physics for the same ticks
    realtime_factor: float  # simulated s / rollout wall s
    overhead_ratio: float  # rollout wall / physics-only wall
    rollout_cpu_s: float  # CPU seconds of the rollout loop (steadier than wall on a busy machine)
    physics_only_cpu_s: float  # CPU seconds of the bare physics
    realtime_factor_cpu: float  # simulated s / rollout CPU s
    overhead_ratio_cpu: float  # rollout CPU / physics-only CPU
    physics_step_us: float  # wall µs per physics step (physics-only run)
    physics_step_cpu_us: float  # CPU µs per physics step (physics-only run)
    controller_tick_us: float  # µs per controller call (instrumented pass)
    backend_step_us: float  # µs per backend step, physics and its glue (instrumented pass)
    recorder_tick_us: float  # µs per recorded tick (instrumented pass)


def measure(cfg: dict[str, Any], seed: int, repeats: int, spec: RunSpec | None = None
            ) -> BenchResult:
    """Time one rollout of ``cfg`` (``rollout.*``: its durations) and its parts, each the
    fastest of ``repeats``."""
    setup = setup_for(cfg, spec=spec)
    cpg = spec.params if spec is not None else build(CpgParams, dict(cfg["params"]), "params")
    backend = setup.backend
    controls, parts = _profile_parts(setup, cpg, seed)
    rollout_times, physics_times = [], []
    for _ in range(repeats):  # interleaved, so that all see the same machine load
        rollout_times.append(_timed(lambda: _run_rollout(setup, cpg, seed)))
        physics_times.append(_timed(lambda: _run_physics(backend, controls, seed)))
        again = _profile_parts(setup, cpg, seed)[1]
        parts = {name: min(spent, again[name]) for name, spent in parts.items()}
    (rollout_wall, rollout_cpu), (physics_wall, physics_cpu) = (
        (min(t[0] for t in times), min(t[1] for t in times))
        for times in (rollout_times, physics_times)
    )
    ticks = len(controls)
    steps = ticks * backend.options.control_substeps
    simulated = ticks * backend.control_dt
    controller = controller_for(setup, cpg)
    return BenchResult(
        backend=setup.spec.backend.name,
        engine=getattr(controller, "engine", "python"),
        loop="python" if compiled_loop(setup, controller) is None else "compiled",
        simulated_s=simulated,
        ticks=ticks,
        physics_steps=steps,
        rollout_wall_s=rollout_wall,
        physics_only_wall_s=physics_wall,
        realtime_factor=simulated / rollout_wall,
        overhead_ratio=rollout_wall / physics_wall,
        rollout_cpu_s=rollout_cpu,
        physics_only_cpu_s=physics_cpu,
        realtime_factor_cpu=simulated / max(rollout_cpu, 1e-9),
        overhead_ratio_cpu=rollout_cpu / max(physics_cpu, 1e-9),
        physics_step_us=1e6 * physics_wall / steps,
        physics_step_cpu_us=1e6 * physics_cpu / steps,
        controller_tick_us=1e6 * parts["controller"] / ticks,
        backend_step_us=1e6 * parts["backend"] / ticks,
        recorder_tick_us=1e6 * parts["recorder"] / ticks,
    )


def _timed(work: Callable[[], None]) -> tuple[float, float]:
    """(wall s, CPU s) of ``work()``."""
    wall, cpu = time.perf_counter(), time.process_time()
    work()
    return time.perf_counter() - wall, time.process_time() - cpu


def _run_rollout(setup: Any, cpg: CpgParams, seed: int) -> None:
    simulate(setup, controller_for(setup, cpg), seed, cpg.frequency)


def _profile_parts(setup: Any, cpg: CpgParams, seed: int) -> tuple[np.ndarray, dict[str, float]]:
    """One instrumented rollout through :func:`simulate` (same start, same end at a fall or
    divergence): the applied controls of every tick and the seconds spent in controller,
    backend and recorder."""
    backend = setup.backend
    controls: list[np.ndarray] = []
    spent = {"controller": 0.0, "backend": 0.0, "recorder": 0.0}
    clock = time.perf_counter

    def wrap(part: str, call: Callable[..., Any]) -> Callable[..., Any]:
        name = {"controller": "controller", "step": "backend", "record": "recorder"}[part]

        def timed(*args: Any) -> Any:
            start = clock()
            out = call(*args)
            spent[name] += clock() - start
            if part == "step":
                controls.append(backend.applied_controls())
            return out

        return timed

    simulate(setup, controller_for(setup, cpg), seed, cpg.frequency, wrap)
    return np.array(controls), spent


def _run_physics(backend: Any, controls: np.ndarray, seed: int) -> None:
    backend.reset(seed)
    backend.replay_physics(controls)


@registry.register("task", "bench", schema=BenchOptions)
def run_bench(spec: RunSpec, cfg: Any, run_dir: Path) -> None:
    """Time a rollout, the bare physics and the controller; write bench.json."""
    options: BenchOptions = spec.task.options
    plain = {k: v for k, v in to_container(cfg).items() if k != "hydra"}
    result = measure(plain, spec.seed, options.repeats, spec)
    run_dir.mkdir(parents=True, exist_ok=True)
    (run_dir / BENCH_FILE).write_text(json.dumps(asdict(result), indent=2) + "\n")
    for name, value in asdict(result).items():
        print(f"{name}: {value:.4g}" if isinstance(value, float) else f"{name}: {value}")
