"""The validated run: every section of a composed config checked against its schema.

A task's options may define ``check_run(run: dict)``: cross-checks against the other sections
(raising :class:`ConfigError`), called once every section is valid.

:func:`validate_run` is called before any work (by the command-line front end and again by each
Hydra job). Components get their own validated options; nothing downstream reads raw YAML.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

from omegaconf import DictConfig

from morti_lab import registry
from morti_lab.calibration.free_keys import CalibrationConfig
from morti_lab.config import (
    MISSING,
    ConfigError,
    Section,
    build,
    build_plugin_config,
    check_range,
    coerce,
    defaults_from,
    plugin,
    to_container,
)
from morti_lab.control.controller import ControlConfig
from morti_lab.costs import FailureRules
from morti_lab.cpg.gaits import GaitConfig
from morti_lab.cpg.params import CpgParams
from morti_lab.executors.base import exclusive_error
from morti_lab.registry import did_you_mean

REQUIRED_KEYS = (
    "task", "params", "gait", "reflexes", "robot", "backend", "control", "cost",
    "optimizer", "executor", "seed",
)
OPTIONAL_KEYS = ("rollout", "calibration", "perturbations")
"""Sections a run may lack (configs stored before they existed: their defaults apply;
``perturbations``: none)."""
TOP_LEVEL_KEYS = REQUIRED_KEYS + OPTIONAL_KEYS
MOVED_KEYS = {f"task.{name}": f"rollout.{name}"
              for name in ("entrainment_s", "evaluation_s", "stop_at_fall")}
"""Keys of earlier versions and where they are now (an old key is refused, naming the new)."""
MOVED_EVALUATORS = {
    "morti_lab.tasks.rollout:evaluate": "rollout",
    "morti_lab.rollout:evaluate": "rollout",
    "morti_lab.tasks.calibrate:evaluate": "calibration",
    "morti_lab.rollout.calibration:evaluate": "calibration",
}
"""``task.evaluator`` paths of earlier versions and the registered evaluators they were."""


@dataclass(frozen=True)
@defaults_from("rollout/default.yaml")
class RolloutConfig:
    """How long a rollout runs and whether a fall ends it (config section ``rollout``), the
    same for every task that rolls out (rollout, campaign, calibrate, parity, bench, ...)."""

    entrainment_s: float  # s, entrainment from standing still, not evaluated
    evaluation_s: float  # s, the evaluated window after entrainment
    stop_at_fall: bool  # end the simulation at a fall (the cost evaluates up to it)

    def __post_init__(self) -> None:
        check_range(self, "entrainment_s", 0.0, 600.0)
        check_range(self, "evaluation_s", 0.01, 600.0)


@dataclass(frozen=True)
class CostSpec:
    """The cost of S24: weighted terms (each a registered ``cost_term``) and the failure penalty."""

    terms: dict[str, Section]
    failure_penalty: float
    failure: FailureRules = FailureRules()
    """Thresholds of a fall and of backward motion (``cost.failure``)."""


@dataclass(frozen=True)
class RunSpec:
    """Everything a task needs, validated."""

    task: Section
    params: CpgParams
    gait: GaitConfig
    reflexes: dict[str, Section]
    """Enabled reflexes by name (registry order), each with its validated options."""
    robot: Section
    backend: Section
    control: ControlConfig
    cost: CostSpec
    optimizer: Section
    executor: Section
    seed: int
    rollout: RolloutConfig
    """The rollout's durations and fall rule (``rollout``)."""
    calibration: CalibrationConfig
    """Free robot keys of ``task=calibrate`` (``calibration`` group; none without it)."""
    perturbations: dict[str, Section] = field(default_factory=dict)
    """Perturbations by name (the ``perturbations`` group's order), with validated options."""


def validate_run(cfg: DictConfig | dict[str, Any]) -> RunSpec:
    """Check a composed run config; raise :class:`ConfigError` on the first problem."""
    values = cfg
    for key in values:
        if key not in TOP_LEVEL_KEYS and key != "hydra":
            raise ConfigError(
                key, to_container(values[key]),
                f"unknown top-level key{did_you_mean(key, TOP_LEVEL_KEYS)}; "
                f"allowed: {', '.join(TOP_LEVEL_KEYS)}",
            )
    for key in REQUIRED_KEYS:
        if key not in values:
            raise ConfigError(key, None, "missing section")
    check_moved_keys(to_container(values["task"]))
    for key in values:
        if key != "hydra":
            _check_finite(to_container(values[key]), key)
    task = Section(*build_plugin_config("task", values["task"], "task"))
    backend = Section(*build_plugin_config("backend", values["backend"], "backend"))
    spec = RunSpec(
        task=task,
        params=build(CpgParams, values["params"], "params"),
        gait=_gait(values["gait"]),
        reflexes=_reflexes(values["reflexes"]),
        robot=Section(*build_plugin_config("robot", values["robot"], "robot")),
        backend=backend,
        control=build(ControlConfig, values["control"], "control"),
        cost=_cost(values["cost"], _mount(values["robot"])),
        optimizer=Section(*build_plugin_config("optimizer", values["optimizer"], "optimizer")),
        executor=Section(*build_plugin_config("executor", values["executor"], "executor")),
        seed=coerce(int, to_container(values["seed"]), "seed"),
        rollout=build(RolloutConfig, values.get("rollout"), "rollout"),
        perturbations=_perturbations(values.get("perturbations"), backend),
        calibration=CalibrationConfig.from_config(to_container(values.get("calibration"))),
    )
    spec = _robot_fall_height(spec)
    check_control_rate(spec.control, backend)
    _check_exclusive(spec)
    _check_failure_cost(spec)
    check_run = getattr(task.options, "check_run", None)
    if check_run is not None:
        check_run({key: to_container(values[key]) for key in values if key != "hydra"})
    return spec


def check_moved_keys(task: Any) -> None:
    """Raise :class:`ConfigError` for a key of :data:`MOVED_KEYS` in the ``task`` section."""
    for old, new in MOVED_KEYS.items():
        name = old.split(".", 1)[1]
        if isinstance(task, dict) and name in task:
            raise ConfigError(old, task[name], f"has moved: set {new} instead")


def upgrade_stored(cfg: dict[str, Any]) -> dict[str, Any]:
    """A copy of a run config stored by an earlier version (a campaign's campaign_config.yaml,
    a job's .hydra/config.yaml) with the keys of :data:`MOVED_KEYS` where they are now."""
    task = cfg.get("task")
    if not isinstance(task, dict):
        return cfg
    task = dict(task)
    rollout = dict(cfg.get("rollout") or {})
    for old, new in MOVED_KEYS.items():
        name = old.split(".", 1)[1]
        if name in task:
            rollout.setdefault(new.split(".", 1)[1], task.pop(name))
    evaluator = task.get("evaluator")
    if isinstance(evaluator, str) and evaluator in MOVED_EVALUATORS:
        task["evaluator"] = MOVED_EVALUATORS[evaluator]
    if task == cfg["task"]:
        return cfg
    return {**cfg, "task": task, "rollout": rollout}


def check_control_rate(control: ControlConfig, backend: Section) -> None:
    """The control period has one source, the backend (``backend.timestep`` ×
    ``backend.control_substeps`` where its options have them): ``control.control_hz`` must
    agree with it, else :class:`ConfigError` names both."""
    options = backend.options
    timestep = getattr(options, "timestep", None)
    substeps = getattr(options, "control_substeps", None)
    if getattr(options, "control_hz", None) is not None:  # a real machine's fixed-rate loop
        rate = float(options.control_hz)
        if not math.isclose(control.control_hz, rate, rel_tol=1e-9):
            raise ConfigError(
                "control.control_hz", control.control_hz,
                f"must equal the backend's control rate, backend.control_hz={rate:g}",
            )
        return
    if timestep is None or substeps is None:
        return
    rate = 1.0 / (timestep * substeps)
    if not math.isclose(control.control_hz, rate, rel_tol=1e-9):
        raise ConfigError(
            "control.control_hz", control.control_hz,
            f"must equal the backend's control rate, {rate:g} Hz (backend.timestep={timestep:g} "
            f"s x backend.control_substeps={substeps}); change those to change the rate",
        )


def _robot_fall_height(spec: RunSpec) -> RunSpec:
    """``cost.failure.min_height_m: null`` (a robot's ``reference.fall_height_m: null``): the
    robot's own fall height, from its model (a file robot: half its standing height)."""
    rules = spec.cost.failure
    if rules.min_height_m is not None:
        return spec
    height = float(spec.robot.create().fall_height)
    failure = dataclasses.replace(rules, min_height_m=height)
    return dataclasses.replace(spec, cost=dataclasses.replace(spec.cost, failure=failure))


def _check_exclusive(spec: RunSpec) -> None:
    """An exclusive, real-time backend (the robot) runs one rollout at a time."""
    workers = getattr(spec.executor.options, "workers", None)
    if spec.backend.plugin.extra.get("exclusive_realtime") and workers is not None and workers > 1:
        raise exclusive_error(spec.backend.name, workers)


def _check_failure_cost(spec: RunSpec) -> None:
    """An optimiser that tells failures apart by their cost needs the cost's failure penalty."""
    options = spec.optimizer.options
    failure_cost = getattr(options, "failure_cost", None)
    if hasattr(options, "failures"):
        uses, setting = options.failures != "penalty", f"optimizer.failures={options.failures}"
    elif hasattr(options, "constraints"):
        uses, setting = "fall" in options.constraints, "optimizer.constraints=[fall]"
    else:
        uses, setting = True, f"optimizer={spec.optimizer.name}"
    if not uses or failure_cost is None:
        return
    if failure_cost != spec.cost.failure_penalty:
        raise ConfigError(
            "optimizer.failure_cost", failure_cost,
            f"must equal cost.failure_penalty ({spec.cost.failure_penalty:g}) with "
            f"{setting}: it is how the optimiser tells a failure",
        )


def _check_finite(value: Any, key: str) -> None:
    """Raise :class:`ConfigError` at the first NaN or infinite number under ``key``."""
    if isinstance(value, float) and not math.isfinite(value):
        raise ConfigError(key, value, "must be a finite number")
    if isinstance(value, dict):
        for name, item in value.items():
            _check_finite(item, f"{key}.{name}")
    elif isinstance(value, list | tuple):
        for index, item in enumerate(value):
            _check_finite(item, f"{key}[{index}]")


def _perturbations(node: Any, backend: Section) -> dict[str, Section]:
    """``perturbations`` maps perturbation names to their options with an ``enabled`` flag
    (absent or false: off, options still checked); each enabled one must be one the backend can
    apply (its plugin's ``features``)."""
    values = to_container(node) or {}
    if not isinstance(values, dict):
        known = ", ".join(registry.names("perturbation"))
        raise ConfigError("perturbations", values,
                          f"must map perturbation names to their options: {known}")
    chosen: dict[str, Section] = {}
    features = tuple(backend.plugin.extra.get("features", ()))
    for name, node in values.items():
        found = plugin("perturbation", name, f"perturbations.{name}")
        options = dict(node or {})
        enabled = coerce(bool, options.pop("enabled", False), f"perturbations.{name}.enabled")
        section = Section(found, build(found.schema, options, f"perturbations.{name}"))
        if not enabled:
            continue
        needs = section.create().needs
        if needs not in features:
            raise ConfigError(
                f"perturbations.{name}", "on",
                f"backend {backend.name!r} cannot apply it (needs {needs}; the backend has: "
                f"{', '.join(features) or 'none'})",
            )
        chosen[name] = section
    return chosen


def _gait(node: Any) -> GaitConfig:
    """``gait.name`` names a registered gait; the section's fields (the gait's own, or the
    command line's overrides of them) are validated by its schema and passed to its factory."""
    values = dict(to_container(node) or {})
    found = plugin("gait", values.get("name"), "gait.name")
    return found.factory(build(found.schema or GaitConfig, values, "gait"))


def _reflexes(node: Any) -> dict[str, Section]:
    """``reflexes`` maps reflex names to options with an ``enabled`` flag; absent means off."""
    values = dict(to_container(node) or {})
    chosen: dict[str, Section] = {}
    for name in registry.names("reflex"):
        options = dict(values.pop(name, None) or {})
        enabled = coerce(bool, options.pop("enabled", False), f"reflexes.{name}.enabled")
        found = registry.get("reflex", name)
        if enabled:
            chosen[name] = Section(found, build(found.schema, options, f"reflexes.{name}"))
        elif options:
            build(found.schema, options, f"reflexes.{name}")
    if values:
        plugin("reflex", next(iter(values)), "reflexes")
    return chosen


def _mount(node: Any) -> str:
    """The robot's mount (``robot.mount``; rail where a robot has no such key)."""
    mount = (to_container(node) or {}).get("mount", "rail")
    return mount if isinstance(mount, str) else "rail"


def _cost(node: Any, mount: str = "rail") -> CostSpec:
    """``cost``: the terms, with those ``cost.mount_terms`` adds for the robot's mount."""
    values = dict(to_container(node) or {})
    mount_terms = values.pop("mount_terms", None) or {}
    if not isinstance(mount_terms, dict):
        raise ConfigError("cost.mount_terms", mount_terms,
                          "must map a mount (rail, free) to the cost terms it adds")
    if "failure_penalty" not in values:
        raise ConfigError("cost.failure_penalty", "???", MISSING)
    penalty = coerce(float, values.pop("failure_penalty"), "cost.failure_penalty")
    failure = build(FailureRules, values.pop("failure", None), "cost.failure")
    terms_node = values.pop("terms", None)
    if values:
        key = next(iter(values))
        raise ConfigError(
            f"cost.{key}", values[key],
            "unknown key; allowed: failure, failure_penalty, terms, mount_terms",
        )
    if not isinstance(terms_node, dict) or not terms_node:
        raise ConfigError("cost.terms", terms_node, "must map cost-term names to their options")
    terms = {}
    added = {f"mount_terms.{mount}.{name}": options
             for name, options in (mount_terms.get(mount) or {}).items()}
    for key, options in [*[(f"terms.{n}", o) for n, o in terms_node.items()], *added.items()]:
        name = key.rsplit(".", 1)[1]
        found = plugin("cost_term", name, f"cost.{key}")
        if name in terms:
            raise ConfigError(f"cost.{key}", options, f"cost.terms already has {name}")
        terms[name] = Section(found, build(found.schema, options, f"cost.{key}"))
    return CostSpec(terms=terms, failure_penalty=penalty, failure=failure)


def random_inputs(spec: RunSpec) -> list[str]:
    """The config keys of the rollout's random inputs that are switched on (the seed drives
    them): the initial hip perturbation, FootTile pressure noise, the rig's contact loss,
    random perturbations."""
    found = []
    robot = spec.robot.options
    if getattr(getattr(robot, "initial", None), "perturbation", 0.0) > 0:
        found.append("robot.initial.perturbation")
    if getattr(getattr(robot, "foot", None), "pressure_noise", 0.0) > 0:
        found.append("robot.foot.pressure_noise")
    if getattr(getattr(robot, "rig", None), "contact_loss_rate_hz", 0.0) > 0:
        found.append("robot.rig.contact_loss_rate_hz")
    found += [f"perturbations.{name}" for name, section in spec.perturbations.items()
              if section.create().random]
    return found
