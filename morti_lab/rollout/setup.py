"""What a rollout needs besides the CPG parameters: the robot, the backend, the recorder and the
perturbations of a validated run, built once and cached per config (keyed on everything but
``params``). :func:`released` closes every cached backend; the command wraps each task in it.
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any

from morti_lab.backends.rig import with_rig
from morti_lab.config import ConfigError
from morti_lab.cpg.params import CpgParams
from morti_lab.reflexes.base import recorded_reflex_names
from morti_lab.results.recorder import Recorder
from morti_lab.results.trace import FREE_COLUMNS
from morti_lab.robots.world import build_world
from morti_lab.run_spec import RolloutConfig, RunSpec, validate_run

_CACHE_SIZE = 4


@dataclass
class RolloutSetup:
    """Everything of a rollout that does not depend on the CPG parameters (cached)."""

    spec: RunSpec
    robot: Any
    backend: Any
    motor: Any
    recorder: Recorder
    observers: list[Any] = field(default_factory=list)  # called every tick (video, viewer)
    perturbations: list[Any] = field(default_factory=list)  # morti_lab.perturbations instances
    world_seed: int | None = None  # the seed the floor was drawn with (seeded terrain only)

    @property
    def timing(self) -> RolloutConfig:
        """The run's ``rollout`` section: durations and whether a fall ends the rollout."""
        return self.spec.rollout

    @property
    def ticks(self) -> int:
        total = self.timing.entrainment_s + self.timing.evaluation_s
        return int(round(total / self.backend.control_dt))


_SETUPS: dict[str, RolloutSetup] = {}


def motor_constants(robot: Any) -> Any:
    """The controller's :class:`MotorConstants` from the robot model's numbers."""
    from morti_lab.control.controller import MotorConstants

    if hasattr(robot, "legs_map"):  # a robot from a file, commanded in joint torque
        return MotorConstants.torque_commanded(robot.hip_max_torque, robot.knee_max_torque)
    return MotorConstants.from_robot(robot.options)


def setup_for(cfg: dict[str, Any], seed: int | None = None, spec: RunSpec | None = None
              ) -> RolloutSetup:
    """The cached setup of the plain-dict config ``cfg``, built on first use from ``spec``
    (``cfg`` validated once where no spec is given); rebuilt for a rollout ``seed`` other than
    its floor's where the floor is seeded (rough)."""
    key = json.dumps({k: v for k, v in cfg.items() if k != "params"}, sort_keys=True, default=str)
    found = _SETUPS.get(key)
    if found is not None and found.world_seed not in (None, seed) and seed is not None:
        _SETUPS.pop(key).backend.close()
        found = None
    if found is None:
        found = _build_setup(spec if spec is not None else validate_run(cfg), seed)
        if len(_SETUPS) >= _CACHE_SIZE:
            stale = _SETUPS.pop(next(iter(_SETUPS)))
            stale.backend.close()
        _SETUPS[key] = found
    return found


def clear_cache() -> None:
    """Close and forget every cached backend."""
    while _SETUPS:
        _SETUPS.popitem()[1].backend.close()


@contextmanager
def released() -> Iterator[None]:
    """Every backend built inside is closed on the way out, however the block ends."""
    try:
        yield
    finally:
        clear_cache()


def _build_setup(spec: RunSpec, seed: int | None = None) -> RolloutSetup:
    seed = spec.seed if seed is None else seed
    perturbations = [section.create() for section in spec.perturbations.values()]
    robot = spec.robot.create()
    features = [feature for p in perturbations for feature in p.terrain(seed)]
    if features:
        robot = dataclasses.replace(robot, world=build_world(features))
    backend = with_rig(spec.backend.create(robot, spec.seed), robot, spec.control.engine)
    try:
        check_control_period(spec, backend)
    except ConfigError:
        backend.close()
        raise
    for perturbation in perturbations:
        perturbation.attach(backend, backend.contact_dt)
    setup = RolloutSetup(spec, robot, backend, motor_constants(robot), Recorder(1),
                         perturbations=perturbations)
    if any(p.seeded_terrain for p in perturbations):
        setup.world_seed = seed
    setup.recorder = Recorder(setup.ticks + 1, recorded_reflex_names(spec.reflexes),
                              body=FREE_COLUMNS if free_mount(spec) else ())
    return setup


def check_control_period(spec: RunSpec, backend: Any) -> None:
    """The control period comes from the backend: ``control.control_hz`` must agree with its
    ``control_dt`` (backends whose options do not show their rate are checked here)."""
    rate = 1.0 / backend.control_dt
    if not math.isclose(spec.control.control_hz, rate, rel_tol=1e-9):
        raise ConfigError("control.control_hz", spec.control.control_hz,
                          f"must equal backend {spec.backend.name!r}'s control rate, {rate:g} Hz")


def controller_for(setup: RolloutSetup, params: CpgParams) -> Any:
    """The controller of ``control.engine`` (compiled, or the python reference) for ``setup``'s
    spec at ``params`` (:func:`morti_lab.control.controller.make_controller` builds it from the
    parts)."""
    from morti_lab.control.controller import make_controller as build

    spec = setup.spec
    return build(params, spec.gait, spec.reflexes, spec.control, setup.motor)


def initial_phases(setup: RolloutSetup) -> list[float]:
    """The oscillators start entrained in the gait's pattern (FL at touchdown, φ = 0)."""
    return [2.0 * math.pi * offset for offset in setup.spec.gait.phase_offsets]


def fall_limits(setup: RolloutSetup) -> tuple[float, ...] | None:
    """The limits of a fall that ends the rollout, body height (m) and |pitch| (rad) of the
    failure rules (S4), and |roll| (rad) on a free mount; None where ``rollout.stop_at_fall``
    is off."""
    if not setup.timing.stop_at_fall:
        return None
    rules = setup.spec.cost.failure
    limits = (rules.min_height_m, math.radians(rules.max_pitch_deg))
    if free_mount(setup.spec):
        return (*limits, math.radians(rules.max_roll_deg))
    return limits


def free_mount(spec: Any) -> bool:
    """Whether the run's robot is on a free mount (a floating base in 3D)."""
    return getattr(spec.robot.options, "mount", "rail") == "free"
