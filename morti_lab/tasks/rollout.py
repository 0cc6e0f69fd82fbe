"""``task=rollout`` and :func:`evaluate`, the rollout every campaign runs: entrainment from
standing still, then the evaluated window (the paper's 10 s + 10 s), scored by the cost of S24
with the failure rules of S4. :func:`evaluate` never raises for a failed rollout.
"""

from __future__ import annotations

import dataclasses
import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from morti_lab import registry
from morti_lab.config import ConfigError, RangeError, build, check_range, to_container
from morti_lab.costs import evaluate_cost, rollout_metrics
from morti_lab.costs.recovery import recovery_metrics
from morti_lab.cpg.params import CpgParams
from morti_lab.executors.timeout import stepping, times_stepping_only
from morti_lab.registry import did_you_mean
from morti_lab.results.recorder import Recorder
from morti_lab.results.rollout_result import RolloutResult
from morti_lab.results.summary import SEED_PREFIX
from morti_lab.results.trace import REFLEXES, Trace
from morti_lab.robots.world import build_world
from morti_lab.tasks.spec import RunSpec, validate_run

RESULT_FILE = "result.json"
TRACE_FILE = "trace.csv"
VIDEO_FILE = "rollout.mp4"
_CACHE_SIZE = 4


@dataclass(frozen=True)
class RolloutOptions:
    entrainment_s: float = 10.0  # s, entrainment from standing still, not evaluated
    evaluation_s: float = 10.0  # s, the evaluated window after entrainment
    params_file: str | None = None  # a best_params.yaml whose keys override params.*
    stop_at_fall: bool = True  # end the simulation at a fall (the cost evaluates up to it)
    write_trace: bool = True  # write trace.csv beside result.json
    render: bool = False  # write rollout.mp4 (MuJoCo's offscreen renderer, headless)
    render_fps: int = 30  # frames per simulated second of rollout.mp4
    viewer: bool = False  # show the rollout in MuJoCo's interactive viewer (needs a desktop)
    seeds: tuple[int, ...] | None = None  # roll out each of these seeds into seed_<s>/ (not `seed`)

    def __post_init__(self) -> None:
        check_range(self, "entrainment_s", 0.0, 600.0)
        check_range(self, "evaluation_s", 0.01, 600.0)
        check_range(self, "render_fps", 1, 240)
        check_params_file(self)
        if self.seeds is not None:
            if not self.seeds or len(set(self.seeds)) != len(self.seeds):
                raise RangeError("seeds", list(self.seeds), "name distinct seeds, at least one")
            if self.render or self.viewer:
                raise RangeError("seeds", list(self.seeds),
                                 "render one seed at a time (task.render, task.viewer)")


@dataclass(frozen=True)
class RolloutTiming:
    """The rollout's durations, read from the task section where it has them."""

    entrainment_s: float = 10.0
    evaluation_s: float = 10.0
    stop_at_fall: bool = True

    @classmethod
    def from_task(cls, task: dict[str, Any]) -> RolloutTiming:
        keys = ("entrainment_s", "evaluation_s", "stop_at_fall")
        return cls(**{k: task[k] for k in keys if task.get(k) is not None})


@dataclass
class RolloutSetup:
    """Everything of a rollout that does not depend on the CPG parameters (cached)."""

    spec: RunSpec
    robot: Any
    backend: Any
    motor: Any
    recorder: Recorder
    timing: RolloutTiming
    observers: list[Any] = field(default_factory=list)  # called every tick (video, viewer)
    perturbations: list[Any] = field(default_factory=list)  # morti_lab.perturbations instances
    world_seed: int | None = None  # the seed the floor was drawn with (seeded terrain only)

    @property
    def ticks(self) -> int:
        total = self.timing.entrainment_s + self.timing.evaluation_s
        return int(round(total / self.backend.control_dt))


_SETUPS: dict[str, RolloutSetup] = {}


def motor_constants(robot: Any) -> Any:
    """The controller's :class:`MotorConstants` from the robot model's numbers."""
    from morti_lab.control.controller import MotorConstants

    motors = robot.options.motors
    springs = robot.options.springs
    return MotorConstants(
        hip_torque_constant=motors.torque_constant,
        knee_torque_constant=motors.torque_constant,
        hip_gear=motors.hip_gear,
        knee_gear=motors.knee_gear,
        hip_max_current=motors.hip_max_current,
        knee_max_current=motors.knee_max_current,
        knee_spring_stiffness=springs.knee_stiffness * 1000.0,
        knee_cam_radius=springs.knee_cam_radius,
    )


def setup_for(cfg: dict[str, Any], seed: int | None = None) -> RolloutSetup:
    """The cached setup of ``cfg`` (keyed on everything but ``params``), built on first use;
    rebuilt for a rollout ``seed`` other than its floor's where the floor is seeded (rough)."""
    key = json.dumps({k: v for k, v in cfg.items() if k != "params"}, sort_keys=True, default=str)
    found = _SETUPS.get(key)
    if found is not None and found.world_seed not in (None, seed) and seed is not None:
        _SETUPS.pop(key).backend.close()
        found = None
    if found is None:
        found = _build_setup(cfg, seed)
        if len(_SETUPS) >= _CACHE_SIZE:
            stale = _SETUPS.pop(next(iter(_SETUPS)))
            stale.backend.close()
        _SETUPS[key] = found
    return found


def clear_cache() -> None:
    """Close and forget every cached backend."""
    while _SETUPS:
        _SETUPS.popitem()[1].backend.close()


def _build_setup(cfg: dict[str, Any], seed: int | None = None) -> RolloutSetup:
    spec = validate_run(cfg)
    seed = spec.seed if seed is None else seed
    perturbations = [section.create() for section in spec.perturbations.values()]
    robot = spec.robot.create()
    features = [feature for p in perturbations for feature in p.terrain(seed)]
    if features:
        robot = dataclasses.replace(robot, world=build_world(features))
    backend = spec.backend.create(robot, spec.seed)
    for perturbation in perturbations:
        perturbation.attach(backend, backend.contact_dt)
    timing = RolloutTiming.from_task(dict(cfg.get("task") or {}))
    setup = RolloutSetup(spec, robot, backend, motor_constants(robot), Recorder(1), timing,
                         perturbations=perturbations)
    if any(p.seeded_terrain for p in perturbations):
        setup.world_seed = seed
    setup.recorder = Recorder(setup.ticks + 1, REFLEXES)
    return setup


def make_controller(setup: RolloutSetup, params: CpgParams) -> Any:
    from morti_lab.control.controller import Controller

    spec = setup.spec
    return Controller(params, spec.gait, spec.reflexes, spec.control, setup.motor)


def simulate(setup: RolloutSetup, controller: Any, seed: int, frequency: float
             ) -> tuple[Trace, bool]:
    """Run the rollout from standing still; the trace and whether the physics diverged.
    ``frequency`` (the commanded CPG frequency, Hz) goes into the trace's meta. Perturbations
    act between runs of plain ticks (no per-tick work without them) and each adds its column
    ``perturbation_<name>`` to the trace."""
    backend, recorder = setup.backend, setup.recorder
    recorder.clear()
    obs = backend.reset(seed)
    x_start = obs.body_x
    controller.reset(seed, initial_phases(setup))
    done, diverged = 0, False
    # Entering the backend arms it; leaving by any path (a fall, an error, the time-out)
    # disarms it. The time-out interrupts only here, and never inside an exclusive backend's step.
    with backend, stepping():
        for at, actions in [*schedule(setup, seed), (setup.ticks, [])]:
            if at > done:
                obs, ran, diverged, stopped = _run_ticks(setup, controller, obs, at - done)
                done += ran
                if diverged or stopped:
                    break
            for action in actions:
                action(backend)
    meta = {
        "control_dt": backend.control_dt,
        "entrainment_s": setup.timing.entrainment_s,
        "evaluation_s": setup.timing.evaluation_s,
        "frequency": frequency,
        "x_start": x_start,
    }
    trace = recorder.trace(meta)
    for perturbation in setup.perturbations:
        trace.columns[f"perturbation_{perturbation.name}"] = perturbation.activity(
            trace, seed, setup.robot)
    return trace, diverged


def _run_ticks(setup: RolloutSetup, controller: Any, obs: Any, ticks: int
               ) -> tuple[Any, int, bool, bool]:
    """Up to ``ticks`` control ticks from observation ``obs``: (the last observation, ticks
    run, diverged, stopped at a fall)."""
    stop_at_fall, min_height, max_pitch = fall_limits(setup)
    step, record, observers = setup.backend.step, setup.recorder.record, tuple(setup.observers)
    for ran in range(1, ticks + 1):
        obs = step(controller(obs))
        if obs.diverged:
            return obs, ran, True, False
        record(obs, controller)
        for observe in observers:
            observe()
        if stop_at_fall and (obs.body_z < min_height or abs(obs.body_pitch) > max_pitch):
            return obs, ran, False, True
    return obs, ticks, False, False


def schedule(setup: RolloutSetup, seed: int) -> list[tuple[int, list[Any]]]:
    """The perturbations' timed actions at ``seed`` by control tick, in tick order."""
    dt = setup.backend.control_dt
    by_tick: dict[int, list[Any]] = {}
    for perturbation in setup.perturbations:
        for time_s, action in perturbation.events(seed):
            tick = int(round(time_s / dt))
            if tick < setup.ticks:
                by_tick.setdefault(tick, []).append(action)
    return sorted(by_tick.items())


def fall_limits(setup: RolloutSetup) -> tuple[bool, float, float]:
    """Whether a fall ends the rollout, and the fall's limits: body height (m) and |pitch| (rad)
    of the failure rules (S4)."""
    rules = setup.spec.cost.failure
    return setup.timing.stop_at_fall, rules.min_height_m, math.radians(rules.max_pitch_deg)


def initial_phases(setup: RolloutSetup) -> list[float]:
    """The oscillators start entrained in the gait's pattern (FL at touchdown, φ = 0)."""
    return [2.0 * math.pi * offset for offset in setup.spec.gait.phase_offsets]


@times_stepping_only
def evaluate(cfg: dict[str, Any], params: dict[str, float], seed: int,
             run_dir: Path | None = None) -> RolloutResult:
    """One rollout of the plain-dict config ``cfg`` with ``params`` overriding ``cfg["params"]``.

    The durations come from ``cfg["task"]`` (``entrainment_s``, ``evaluation_s``) where the task
    has them, else 10 s + 10 s. Exceptions and diverging physics give a failed result with the
    failure penalty and ``failure_reason``. With ``run_dir``, result.json and trace.csv go there.
    A campaign's rollout time-out covers the stepping loop only (not the cached setup).
    """
    result, trace = evaluate_with_trace(cfg, params, seed)
    if run_dir is not None:
        write_run(run_dir, result, trace if _writes_trace(cfg) else None)
    return result


def evaluate_with_trace(cfg: dict[str, Any], params: dict[str, float], seed: int
                        ) -> tuple[RolloutResult, Trace | None]:
    """:func:`evaluate` without writing: the result and the recorded trace (None when the
    rollout failed before recording)."""
    start = time.perf_counter()
    setup = setup_for(cfg, seed)
    merged = {**dict(cfg.get("params") or {}), **params}
    trace: Trace | None = None
    try:
        cpg = build(CpgParams, merged, "params")
        trace, diverged = simulate(setup, make_controller(setup, cpg), seed, cpg.frequency)
        result = score(setup, trace, cpg, diverged, merged)
    except Exception as error:  # a rollout failure must not end a campaign
        result = failed_result(setup, merged, f"{type(error).__name__}: {error}")
    note_health(setup.backend, result)
    result.wall_time_s = time.perf_counter() - start
    result.extra["realtime_factor"] = result.sim_time_s / max(result.wall_time_s, 1e-9)
    return result, trace


def score(setup: RolloutSetup, trace: Trace, cpg: CpgParams, diverged: bool,
          params: dict[str, float]) -> RolloutResult:
    """The cost (S24 and the failure rules) and the reported metrics of a recorded rollout."""
    entrainment = setup.timing.entrainment_s
    breakdown = evaluate_cost(trace, setup.spec.cost, cpg.frequency, entrainment,
                              diverged=diverged)
    end = breakdown.evaluated_s[1] if breakdown.evaluated_s else None
    metrics = rollout_metrics(trace, entrainment_s=entrainment, end_s=end)
    sim_time = float(trace["t"][-1]) if len(trace) else 0.0
    evaluated = (end if end is not None else sim_time) - entrainment
    distance = float(metrics["distance_m"])
    speed = distance / evaluated if evaluated > 0 else math.nan
    return RolloutResult(
        cost=breakdown.cost,
        terms=breakdown.terms,
        raw_terms=breakdown.raw_terms,
        failed=breakdown.failed,
        fell_at_s=breakdown.fell_at_s,
        distance_m=distance,
        x_body_m=float(metrics["x_body_m"]),
        normalized_torque=float(metrics["normalized_torque"]),
        reflex_activity=dict(metrics["reflex_activity"]),
        params=dict(params),
        sim_time_s=sim_time,
        wall_time_s=0.0,
        failure_reason=breakdown.failure_reason,
        extra={"backend": setup.spec.backend.name, "speed_m_s": speed,
               "entrainment_s": entrainment},
        recovery=recovery_metrics(trace, setup.spec.gait.phase_offsets, cpg.frequency,
                                  breakdown.fell_at_s),
    )


def note_health(backend: Any, result: RolloutResult) -> None:
    """A real backend's safety events and loop statistics go into the result; a rollout its
    health stopped failed for that reason (not for a diverged simulation)."""
    events = getattr(backend, "safety_events", None)
    if events:
        result.safety_events = list(events)
    health = getattr(backend, "health", None)
    if health is not None and not health.ok:
        result.failed, result.failure_reason = True, str(health)
    statistics = getattr(backend, "statistics", None)
    if callable(statistics):  # a real backend's loop: tick periods, overruns, lost frames
        result.extra["loop"] = statistics()


def failed_result(setup: RolloutSetup, params: dict[str, float], reason: str) -> RolloutResult:
    names = list(setup.spec.cost.terms)
    nan = dict.fromkeys(names, math.nan)
    return RolloutResult(
        cost=float(setup.spec.cost.failure_penalty), terms=nan, raw_terms=dict(nan), failed=True,
        fell_at_s=None, distance_m=math.nan, normalized_torque=math.nan, reflex_activity={},
        params=dict(params), sim_time_s=0.0, wall_time_s=0.0, failure_reason=reason,
        extra={"backend": setup.spec.backend.name},
    )


def write_run(run_dir: Path, result: RolloutResult, trace: Trace | None) -> None:
    run_dir.mkdir(parents=True, exist_ok=True)
    result.to_json(run_dir / RESULT_FILE)
    if trace is not None:
        trace.to_csv(run_dir / TRACE_FILE)


def _writes_trace(cfg: dict[str, Any]) -> bool:
    return bool((cfg.get("task") or {}).get("write_trace", True))


def load_params_file(path: str | Path) -> dict[str, float]:
    """The parameters of a best_params.yaml (keys = ``params`` names), checked: the file is a
    YAML mapping of known parameter names to finite numbers inside their ranges. A
    :class:`ValueError` names the file and, where it applies, the key (never its content)."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"{path}: no such file")
    try:
        values = yaml.safe_load(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, yaml.YAMLError):
        raise ValueError(f"{path}: not a YAML file of parameters") from None
    if not isinstance(values, dict) or not values:
        raise ValueError(f"{path}: not a mapping of params.* names to values")
    known = [f.name for f in dataclasses.fields(CpgParams)]
    for key, value in values.items():
        if key not in known:
            raise ValueError(f"{path}: unknown parameter {str(key)[:40]!r}"
                             f"{did_you_mean(str(key), known)}; known: {', '.join(known)}")
        if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(
                value):
            raise ValueError(f"{path}: {key} is not a finite number")
    try:
        build(CpgParams, values, "params")
    except ConfigError as error:
        raise ValueError(f"{path}: {error}") from None
    return {str(k): float(v) for k, v in values.items()}


def check_params_file(options: Any) -> None:
    """Raise :class:`RangeError` for ``options.params_file`` unless :func:`load_params_file`
    accepts it (a task's options call it, so a bad file stops before any work)."""
    if options.params_file is not None:
        try:
            load_params_file(options.params_file)
        except ValueError as error:
            message = str(error).removeprefix(f"{Path(options.params_file)}: ")
            raise RangeError("params_file", options.params_file, message) from None


def rollout_inputs(cfg: Any, params_file: str | None) -> tuple[dict[str, Any], dict[str, float]]:
    """The plain-dict config (without ``hydra``) and its parameters, ``params_file`` on top."""
    plain = {k: v for k, v in to_container(cfg).items() if k != "hydra"}
    params = dict(plain["params"])
    if params_file:
        params.update(load_params_file(params_file))
    return plain, params


def summary_lines(result: RolloutResult) -> list[str]:
    """A short human summary of a rollout."""
    evaluated = result.sim_time_s
    lines = [
        f"cost {result.cost:.4g}" + (f"  FAILED: {result.failure_reason}" if result.failed else ""),
        "terms " + "  ".join(f"{k} {v:.3g}" for k, v in result.terms.items()),
        f"distance {result.distance_m:.3f} m in the evaluated window; "
        f"x_body {result.x_body_m:.3f} m from the start (S19)",
        "fell " + ("no" if result.fell_at_s is None else f"at {result.fell_at_s:.2f} s"),
        "reflex activity % " + "  ".join(f"{k} {v:.1f}" for k, v in result.reflex_activity.items()),
        f"normalised torque {result.normalized_torque:.3g} N m s/m",
        f"simulated {evaluated:.2f} s in {result.wall_time_s:.2f} s wall "
        f"(realtime factor {result.extra.get('realtime_factor', math.nan):.1f})",
    ]
    speed = result.extra.get("speed_m_s")
    if speed is not None:
        lines.insert(3, f"speed {speed:.3f} m/s")
    return lines


def run_seeds(plain: dict[str, Any], params: dict[str, float], seeds: tuple[int, ...],
              run_dir: Path) -> float:
    """One rollout per seed into ``run_dir/seed_<s>/`` (summary.csv reads them as one row per
    seed), the backend built once; returns the mean cost."""
    try:
        costs = []
        for seed in seeds:
            result = evaluate(plain, params, seed, run_dir / f"{SEED_PREFIX}{seed}")
            costs.append(result.cost)
            fell = "" if result.fell_at_s is None else f", fell at {result.fell_at_s:.2f} s"
            print(f"seed {seed}: cost {result.cost:.4g}, {result.distance_m:.3f} m{fell}")
        return float(sum(costs) / len(costs))
    finally:
        clear_cache()


@registry.register("task", "rollout", schema=RolloutOptions)
def run_rollout(spec: RunSpec, cfg: Any, run_dir: Path) -> float:
    """One rollout of the composed config: result.json and trace.csv in the run directory."""
    options: RolloutOptions = spec.task.options
    plain, params = rollout_inputs(cfg, options.params_file)
    if options.seeds is not None:
        return run_seeds(plain, params, options.seeds, run_dir)
    try:
        from morti_lab.plots.video import watch

        setup = setup_for(plain)
        video = run_dir / VIDEO_FILE if options.render else None
        with watch(setup.backend, video, options.render_fps, options.viewer,
                   recorder=setup.recorder) as observers:
            setup.observers[:] = observers
            result = evaluate(plain, params, spec.seed, run_dir)
        for line in summary_lines(result):
            print(line)
        return result.cost
    finally:
        clear_cache()
