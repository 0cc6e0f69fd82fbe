"""One registry for every component kind (robot, backend, gait, reflex, cost term, optimizer,
executor, task, perturbation). Built-ins register on import; third-party distributions register
through the ``morti_lab.plugins`` entry-point group. Unknown names raise with the sorted list of
known ones.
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
    "perturbation",
)
ENTRY_POINT_GROUP = "morti_lab.plugins"

# Modules whose import registers the built-in plugins. Each keeps heavy imports (simulators,
# optimiser libraries) inside functions so that loading the registry stays fast.
BUILTIN_MODULES = (
    "morti_lab.robots",
    "morti_lab.backends",
    "morti_lab.cpg.gaits",
    "morti_lab.reflexes",
    "morti_lab.costs",
    "morti_lab.optimizers",
    "morti_lab.executors",
    "morti_lab.tasks",
    "morti_lab.perturbations",
)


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
_loaded = False


def register(
    kind: str,
    name: str,
    factory: Callable[..., Any] | None = None,
    *,
    schema: type | None = None,
    origin: str | None = None,
    description: str = "",
    **extra: Any,
) -> Any:
    """Register ``factory`` as the ``kind`` plugin ``name``; usable as a decorator.

    Registering the same object twice is a no-op; a different object under a taken name raises.
    """
    if kind not in _PLUGINS:
        raise ValueError(f"unknown plugin kind {kind!r}; kinds: {', '.join(KINDS)}")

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
        _PLUGINS[kind][name] = plugin
        return obj

    return _register if factory is None else _register(factory)


def get(kind: str, name: str) -> Plugin:
    """The ``kind`` plugin registered as ``name``; raises :class:`UnknownPluginError`."""
    load_plugins()
    try:
        return _PLUGINS[kind][name]
    except KeyError:
        raise UnknownPluginError(kind, name, names(kind)) from None


def names(kind: str) -> list[str]:
    """Sorted names registered for ``kind``."""
    load_plugins()
    return sorted(_PLUGINS[kind])


def all_plugins() -> list[Plugin]:
    """Every registered plugin, ordered by kind then name."""
    load_plugins()
    return [_PLUGINS[kind][name] for kind in KINDS for name in sorted(_PLUGINS[kind])]


def load_plugins() -> None:
    """Import the built-ins, then every entry point of the ``morti_lab.plugins`` group.

    An entry point names a module (imported for its ``register`` calls) or a callable that is
    called with no arguments. A third-party plugin that fails to load is reported and skipped.
    """
    global _loaded
    if _loaded:
        return
    _loaded = True
    for module in BUILTIN_MODULES:
        importlib.import_module(module)
    for entry in entry_points(group=ENTRY_POINT_GROUP):
        try:
            loaded = entry.load()
            if callable(loaded) and not isinstance(loaded, type(importlib)):
                loaded()
        except Exception as error:  # a broken third-party plugin must not break the app
            print(f"morti-lab: plugin entry point {entry.name!r} failed to load: {error}")


def _first_line(doc: str | None) -> str:
    return (doc or "").strip().splitlines()[0] if (doc or "").strip() else ""
