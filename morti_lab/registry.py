"""One registry for every component kind (robot, backend, gait, reflex, cost term, optimizer,
executor, task, perturbation, evaluator). Built-ins are registered lazily: :data:`BUILTINS` maps
each name to ``"module:attribute"``, and the module is imported (and registers itself) the first
time the plugin is looked up, so loading the registry imports no simulator or optimiser. The gaits
are the YAML files of ``conf/gait/``. Third-party distributions register through the
``morti_lab.plugins`` entry-point group, eagerly or with a ``"module:attribute"`` string. Unknown
names raise with the sorted list of known ones.
"""

from __future__ import annotations

import difflib
import importlib
from collections.abc import Callable
from dataclasses import dataclass, field
from importlib.metadata import entry_points
from typing import Any

KINDS = (
    "robot", "backend", "gait", "reflex", "cost_term", "optimizer", "executor", "task",
    "perturbation", "evaluator",
)
ENTRY_POINT_GROUP = "morti_lab.plugins"

BUILTINS: dict[str, dict[str, str]] = {
    "robot": {
        "morti": "morti_lab.robots.morti:build_morti",
        **{name: "morti_lab.robots.from_file:build_file_robot"
           for name in ("a1", "mini_cheetah", "urdf")},
    },
    "backend": {
        "mujoco": "morti_lab.backends.mujoco_file:make_mujoco",
        "pybullet": "morti_lab.backends.pybullet_file:make_pybullet",
    },
    # In the order of the trace's reflex columns (reflex_names()).
    "reflex": {
        "ltd": "morti_lab.reflexes.ltd:LateTouchdown",
        "etd": "morti_lab.reflexes.etd:EarlyTouchdown",
        "eto": "morti_lab.reflexes.eto:EarlyToeOff",
        "lto": "morti_lab.reflexes.lto:LateToeOff",
    },
    "cost_term": {
        name: f"morti_lab.costs.terms:{name}"
        for name in ("feedback", "distance", "periodicity", "contact", "pitch", "roll", "lateral")
    },
    "optimizer": {
        "skopt_gp": "morti_lab.optimizers.skopt_gp:make_skopt_gp",
        "skopt_gp_safe": "morti_lab.optimizers.safe_gp:make_skopt_gp_safe",
        "tpe": "morti_lab.optimizers.optuna_samplers:make_tpe",
        "nsga2": "morti_lab.optimizers.optuna_samplers:make_nsga2",
        "cmaes": "morti_lab.optimizers.optuna_samplers:make_cmaes",
        "gp": "morti_lab.optimizers.optuna_samplers:make_gp",
        "random": "morti_lab.optimizers.random_search:make_random",
    },
    "executor": {
        "serial": "morti_lab.executors.serial:make_serial",
        "process": "morti_lab.executors.process:make_process",
        "ray": "morti_lab.executors.ray_executor:make_ray",
    },
    "task": {
        "bench": "morti_lab.tasks.bench:run_bench",
        "calibrate": "morti_lab.tasks.calibrate:run_calibrate",
        "campaign": "morti_lab.tasks.campaign:run_campaign",
        "compare": "morti_lab.tasks.compare:run_compare",
        "cpg": "morti_lab.tasks.cpg:run_cpg",
        "doctor": "morti_lab.tasks.doctor:run_doctor",
        "gap": "morti_lab.tasks.gap:run_gap",
        "parity": "morti_lab.tasks.parity:run_parity",
        "pendulum": "morti_lab.tasks.pendulum:run_pendulum",
        "plugins": "morti_lab.tasks.plugins:run_plugins",
        "report": "morti_lab.tasks.report:run_report",
        "robot": "morti_lab.tasks.robot:run_robot",
        "rollout": "morti_lab.tasks.rollout:run_rollout",
    },
    "perturbation": {
        "push": "morti_lab.perturbations.push:Push",
        "step": "morti_lab.perturbations.terrain:Step",
        "rough": "morti_lab.perturbations.terrain:Rough",
        "friction": "morti_lab.perturbations.terrain:Friction",
        "sensor_dropout": "morti_lab.perturbations.dropout:SensorDropout",
    },
    "evaluator": {
        "rollout": "morti_lab.rollout.evaluate:evaluate",
        "calibration": "morti_lab.tasks.calibrate:evaluate",
    },
}
"""Every built-in plugin but the gaits: kind -> name -> ``"module:attribute"``. The module
registers the attribute under that name when it is imported."""
GAIT_MODULE = "morti_lab.cpg.gaits"
"""Registers the gaits of ``conf/gait/*.yaml`` (data, no heavy import) when it is imported; once
the entry points are loaded, it gives every other registered gait its Hydra config node."""


class UnknownPluginError(KeyError):
    """A name that no plugin of that kind is registered under."""

    def __init__(self, kind: str, name: str, known: list[str]) -> None:
        self.kind, self.name, self.known = kind, name, known
        hint = did_you_mean(name, known)
        super().__init__(f"unknown {kind} {name!r}{hint}; available: {', '.join(known) or 'none'}")

    def __str__(self) -> str:
        return self.args[0]


def did_you_mean(word: str, choices: list[str] | tuple[str, ...]) -> str:
    """A ``" (did you mean 'x'?)"`` suffix for the closest choice, or an empty string."""
    close = difflib.get_close_matches(str(word), list(choices), n=1, cutoff=0.6)
    return f" (did you mean {close[0]!r}?)" if close else ""


@dataclass(frozen=True)
class Plugin:
    """A registered component: how to build it and which dataclass validates its config."""

    kind: str
    name: str
    factory: Callable[..., Any]
    schema: type | None = None
    origin: str = "morti_lab"
    description: str = ""
    extra: dict[str, Any] = field(default_factory=dict)


_PLUGINS: dict[str, dict[str, Plugin]] = {kind: {} for kind in KINDS}
_LAZY: dict[str, dict[str, str]] = {kind: {} for kind in KINDS}
"""Names registered as ``"module:attribute"`` and not imported yet."""
_loaded = False


def register(
    kind: str,
    name: str,
    factory: Callable[..., Any] | str | None = None,
    *,
    schema: type | None = None,
    origin: str | None = None,
    description: str = "",
    **extra: Any,
) -> Any:
    """Register ``factory`` as the ``kind`` plugin ``name``; usable as a decorator.

    ``factory`` may be a ``"module:attribute"`` string: the module is imported when the plugin is
    first looked up, and must register that attribute under ``name`` then (with its schema).
    Registering the same object twice is a no-op; a different object under a taken name raises.
    """
    if kind not in _PLUGINS:
        raise ValueError(f"unknown plugin kind {kind!r}; kinds: {', '.join(KINDS)}")
    if isinstance(factory, str):
        _register_lazy(kind, name, factory)
        return factory

    def _register(obj: Callable[..., Any]) -> Callable[..., Any]:
        module = getattr(obj, "__module__", None) or "morti_lab"
        plugin = Plugin(
            kind=kind,
            name=name,
            factory=obj,
            schema=schema,
            origin=origin or module,
            description=description or _first_line(obj.__doc__),
            extra=dict(extra),
        )
        taken = _PLUGINS[kind].get(name)
        if taken is not None and taken.factory is not obj:
            raise ValueError(
                f"{kind} {name!r} is already registered by {taken.origin}; "
                f"choose another name for the one from {plugin.origin}"
            )
        promised = _LAZY[kind].get(name)
        if promised is not None and promised != _target(obj):
            raise ValueError(
                f"{kind} {name!r} is already registered by {promised.split(':')[0]}; "
                f"choose another name for the one from {plugin.origin}"
            )
        _PLUGINS[kind][name] = plugin
        _LAZY[kind].pop(name, None)
        return obj

    return _register if factory is None else _register(factory)


def get(kind: str, name: str) -> Plugin:
    """The ``kind`` plugin registered as ``name`` (importing its module if it was registered
    lazily); raises :class:`UnknownPluginError`."""
    load_plugins()
    found = _PLUGINS[kind].get(name)
    if found is not None:
        return found
    target = _LAZY[kind].get(name)
    if target is None:
        raise UnknownPluginError(kind, name, names(kind))
    importlib.import_module(target.split(":")[0])
    found = _PLUGINS[kind].get(name)
    if found is None or _target(found.factory) != target:
        raise ImportError(f"{target.split(':')[0]} did not register {kind} {name!r} as {target}")
    return found


def names(kind: str) -> list[str]:
    """Sorted names registered for ``kind`` (nothing is imported)."""
    load_plugins()
    return sorted({*_PLUGINS[kind], *_LAZY[kind]})


def ordered_names(kind: str) -> list[str]:
    """The names of ``kind`` in registration order: the built-ins in :data:`BUILTINS` order,
    then the others as they were registered (nothing is imported)."""
    load_plugins()
    builtin = list(BUILTINS.get(kind, {}))
    return [*builtin, *[n for n in {**_PLUGINS[kind], **_LAZY[kind]} if n not in builtin]]


def builtin(kind: str, name: str) -> bool:
    """Whether the ``kind`` plugin ``name`` is registered by morti_lab itself (its origin, or
    the module of its ``"module:attribute"``, lies in the ``morti_lab`` package), not by a third
    party; False for an unknown name. Nothing is imported."""
    load_plugins()
    found = _PLUGINS[kind].get(name)
    origin = found.origin if found is not None else _LAZY[kind].get(name, "").split(":")[0]
    return origin.split(".")[0] == "morti_lab"


def all_plugins() -> list[Plugin]:
    """Every registered plugin, ordered by kind then name (importing every lazy one)."""
    load_plugins()
    return [get(kind, name) for kind in KINDS for name in names(kind)]


def load_plugins() -> None:
    """Register the built-ins (lazily), then load every entry point of the ``morti_lab.plugins``
    group.

    An entry point names a module (imported for its ``register`` calls) or a callable that is
    called with no arguments. A third-party plugin that fails to load is reported and skipped.
    """
    global _loaded
    if _loaded:
        return
    _loaded = True
    for kind, table in BUILTINS.items():
        for name, target in table.items():
            if name not in _PLUGINS[kind]:
                _LAZY[kind].setdefault(name, target)
    importlib.import_module(GAIT_MODULE)
    for entry in entry_points(group=ENTRY_POINT_GROUP):
        try:
            loaded = entry.load()
            if callable(loaded) and not isinstance(loaded, type(importlib)):
                loaded()
        except Exception as error:  # a broken third-party plugin must not break the app
            print(f"morti-lab: plugin entry point {entry.name!r} failed to load: {error}")
    importlib.import_module(GAIT_MODULE).store_config_nodes()


def _register_lazy(kind: str, name: str, target: str) -> None:
    module, _, attribute = target.partition(":")
    if not module or not attribute:
        raise ValueError(f"{kind} {name!r}: {target!r} must be 'module:attribute'")
    taken = _PLUGINS[kind].get(name)
    if taken is not None and _target(taken.factory) != target:
        raise ValueError(f"{kind} {name!r} is already registered by {taken.origin}; "
                         f"choose another name for the one from {module}")
    promised = _LAZY[kind].get(name)
    if promised is not None and promised != target:
        raise ValueError(f"{kind} {name!r} is already registered by {promised.split(':')[0]}; "
                         f"choose another name for the one from {module}")
    if taken is None:
        _LAZY[kind][name] = target


def target_of(kind: str, name: str) -> str:
    """``"module:attribute"`` of the plugin ``name``: how a fresh process (an executor's worker)
    imports it without the registrations of this one."""
    target = _target(get(kind, name).factory)
    if not target:
        raise ValueError(f"{kind} {name!r} is not a module-level class or function")
    return target


def _target(obj: Any) -> str:
    """``"module:qualname"`` of a class or function (empty for other objects)."""
    qualname = getattr(obj, "__qualname__", None)
    return f"{obj.__module__}:{qualname}" if qualname and hasattr(obj, "__module__") else ""


def _first_line(doc: str | None) -> str:
    return (doc or "").strip().splitlines()[0] if (doc or "").strip() else ""
