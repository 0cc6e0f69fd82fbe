"""Validation of a composed Hydra config against structured configs (dataclasses).

Every section is checked when the run is composed, before any work: unknown keys, wrong types,
missing values, out-of-range values and unknown plugin names raise :class:`ConfigError`, whose
one-line message names the key, the value and what is allowed.
"""

from __future__ import annotations

import copy
import dataclasses
import functools
import importlib.resources
import types
import typing
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import yaml
from omegaconf import DictConfig, ListConfig, OmegaConf
from omegaconf._utils import get_yaml_loader

from morti_lab import registry
from morti_lab.registry import UnknownPluginError, did_you_mean

MISSING = "missing value: set it in the config or on the command line"
"""The message of a required value that is not set (``???``)."""


class ConfigError(ValueError):
    """A config value a run cannot start with: ``key=value: what is allowed``."""

    def __init__(self, key: str, value: Any, allowed: str) -> None:
        self.key, self.value, self.allowed = key, value, allowed
        super().__init__(f"{key}={_show(value)}: {allowed}")


class FileError(ConfigError):
    """A file of a run directory that a run cannot use or write: ``path: line L, column C:
    what is wrong``. A :class:`ConfigError`, so it ends the command the same way (one line,
    exit status 2)."""

    def __init__(
        self, path: Any, problem: str, line: int | None = None, column: str | None = None
    ) -> None:
        where = "".join(
            [f", line {line}" if line is not None else "", f", column {column}" if column else ""]
        )
        self.key, self.value, self.allowed = str(path), None, problem
        self.path, self.line, self.column = path, line, column
        ValueError.__init__(self, f"{path}{where}: {problem}")


class RangeError(ValueError):
    """Raised by a schema's ``__post_init__`` for one field; :func:`build` adds the key path."""

    def __init__(self, field_name: str, value: Any, allowed: str) -> None:
        self.field_name, self.value, self.allowed = field_name, value, allowed
        super().__init__(f"{field_name}={value!r}: {allowed}")


def check_range(obj: Any, name: str, low: float | None = None, high: float | None = None) -> None:
    """Raise :class:`RangeError` unless ``low <= obj.name <= high`` (either bound optional)."""
    value = getattr(obj, name)
    if value is None:
        return
    if (low is not None and value < low) or (high is not None and value > high):
        lo = "-inf" if low is None else f"{low:g}"
        hi = "inf" if high is None else f"{high:g}"
        raise RangeError(name, value, f"must lie in [{lo}, {hi}]")


def check_choice(obj: Any, name: str, choices: tuple[str, ...]) -> None:
    """Raise :class:`RangeError` unless ``obj.name`` is one of ``choices``."""
    value = getattr(obj, name)
    if value not in choices:
        raise RangeError(
            name, value, f"must be one of {', '.join(choices)}{did_you_mean(value, choices)}"
        )


def to_container(node: Any) -> Any:
    """A plain Python value (dicts, lists, scalars) from an OmegaConf node, resolving ``${}``."""
    if isinstance(node, DictConfig | ListConfig):
        return OmegaConf.to_container(node, resolve=True)
    return node


def load_yaml(path: Any) -> dict[str, Any]:
    """The plain mapping stored in the YAML file ``path`` (resolving ``${}``)."""
    return to_container(OmegaConf.load(path)) or {}


SELECTOR_KEYS = ("name", "enabled", "defaults")
"""Keys of a config file that choose a plugin, switch it on or compose others: not options."""


def defaults_from(path: str, key: str | None = None, package: str = "morti_lab.conf"
                  ) -> Callable[[type], type]:
    """Class decorator, written under ``@dataclass``: every field's default is its value in the
    config file ``path`` of ``package`` (at the dotted ``key``; ``???`` there: no default).

    The config file is the one place a default is written: a field with a value in the class,
    a field the file lacks and a key of the file that is not a field raise :class:`TypeError`
    when the class is defined. One exception: an optional field the file leaves out may be
    ``None`` in the class (not set, as CpgParams' per-pair overrides). ``schema.defaults_file``
    names the file and key.
    """

    def apply(cls: type) -> type:
        where = f"{path}:{key}" if key else path
        values = _config_file(package, path)
        for part in key.split(".") if key else ():
            values = values.get(part) if isinstance(values, Mapping) else None
        if not isinstance(values, Mapping):
            raise TypeError(f"{cls.__name__}: {where} is not a mapping of its fields")
        hints = typing.get_type_hints(cls)
        names = [n for n in cls.__dict__.get("__annotations__", {})
                 if typing.get_origin(hints[n]) is not typing.ClassVar]
        for name in names:
            if name in cls.__dict__:
                unset = cls.__dict__[name] is None and type(None) in typing.get_args(hints[name])
                if name in values or not unset:
                    raise TypeError(f"{cls.__name__}.{name}: default written in the class; "
                                    f"{where} gives the defaults")
                continue
            if name not in values:
                raise TypeError(f"{where}: {name} missing; it gives every field of "
                                f"{cls.__name__}")
            if values[name] != "???":
                setattr(cls, name, _default(coerce(hints[name], values[name], f"{where}.{name}")))
        extra = [n for n in values if n not in names and n not in SELECTOR_KEYS]
        if extra:
            raise TypeError(f"{where}: {extra[0]} is not a field of {cls.__name__}")
        cls.defaults_file = where
        return cls

    return apply


@functools.cache
def _config_file(package: str, path: str) -> dict[str, Any]:
    """The plain values of a config file; a ``${robot.<key>}`` value (a default the robot
    gives, as ``params.*``) is the default robot's (config.yaml's defaults list)."""
    return _robot_values(package, _raw_file(package, path))


@functools.cache
def _raw_file(package: str, path: str) -> Any:
    return read_yaml((importlib.resources.files(package) / path).read_text(encoding="utf-8"))


def _robot_values(package: str, values: Any) -> Any:
    if isinstance(values, dict):
        return {k: _robot_values(package, v) for k, v in values.items()}
    if isinstance(values, str) and values.startswith(ROBOT_REFERENCE) and values.endswith("}"):
        found: Any = _raw_file(package, f"robot/{_default_robot(package)}.yaml")
        for part in values[len(ROBOT_REFERENCE):-1].split("."):
            found = found[part]
        return found
    return values


ROBOT_REFERENCE = "${robot."
"""How a config file takes a default from the robot's section."""


def _default_robot(package: str) -> str:
    """The robot config.yaml's defaults list chooses."""
    defaults = _raw_file(package, "config.yaml")["defaults"]
    return next(entry["robot"] for entry in defaults
                if isinstance(entry, dict) and "robot" in entry)


def read_yaml(text: str) -> Any:
    """The plain value of YAML ``text`` as OmegaConf reads it (its YAML 1.2 floats such as
    ``5.0e4``; no interpolation), with libyaml's parser where PyYAML has it: a tenth of the
    time, which every import of a schema module pays."""
    return yaml.load(text, Loader=_LOADER)


_LOADER = type("ConfLoader", (getattr(yaml, "CSafeLoader", yaml.SafeLoader),), {
    "yaml_implicit_resolvers": get_yaml_loader().yaml_implicit_resolvers,
})


def _default(value: Any) -> Any:
    """``value`` as a dataclass field default: itself if hashable, else a factory of copies."""
    try:
        hash(value)
    except TypeError:
        return dataclasses.field(default_factory=functools.partial(copy.deepcopy, value))
    return value
CONFIG_MODULE = "morti_lab.conf"
"""The package holding morti-lab's config groups (``conf/`` in the source tree)."""


def compose_option(group: str, name: str) -> dict[str, Any] | None:
    """The config node ``<group>/<name>`` as Hydra composes it: morti-lab's config groups, then
    Hydra's ConfigStore (where a plugin stores its nodes) and the search-path plugins; None when
    no such node exists. Works inside and outside a running Hydra app."""
    from hydra._internal.config_loader_impl import ConfigLoaderImpl
    from hydra._internal.config_repository import ConfigRepository
    from hydra._internal.utils import create_config_search_path
    from hydra.types import RunMode

    search_path = create_config_search_path(f"pkg://{CONFIG_MODULE}")
    if not ConfigRepository(search_path).config_exists(f"{group}/{name}"):
        return None
    cfg = ConfigLoaderImpl(config_search_path=search_path).load_configuration(
        config_name=None, overrides=[f"+{group}={name}"], run_mode=RunMode.RUN
    )
    return to_container(cfg[group])


def build(schema: type, node: Any, key: str) -> Any:
    """An instance of dataclass ``schema`` from ``node`` (a mapping), checked field by field.

    ``key`` is the dotted path of ``node`` in the run config, used in error messages.
    """
    if node is None:
        node = {}
    if isinstance(node, DictConfig):
        for name in node:
            if OmegaConf.is_missing(node, name):
                raise ConfigError(f"{key}.{name}", "???", MISSING)
    values = to_container(node)
    if not isinstance(values, Mapping):
        keys = ", ".join(_field_names(schema))
        raise ConfigError(key, values, f"must be a mapping with keys {keys}")
    hints = typing.get_type_hints(schema)
    fields = {f.name: f for f in dataclasses.fields(schema) if f.init}
    kwargs: dict[str, Any] = {}
    for name, value in values.items():
        if name not in fields:
            allowed = sorted(fields)
            raise ConfigError(
                f"{key}.{name}",
                value,
                f"unknown key{did_you_mean(name, allowed)}; allowed: {', '.join(allowed)}",
            )
        if isinstance(value, str) and value == "???":  # OmegaConf's missing marker, nested
            raise ConfigError(f"{key}.{name}", "???", MISSING)
        kwargs[name] = coerce(hints[name], value, f"{key}.{name}")
    for name, f in fields.items():
        required = f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING
        if name not in kwargs and required:
            raise ConfigError(f"{key}.{name}", "???", MISSING)
    try:
        return schema(**kwargs)
    except RangeError as error:
        raise ConfigError(f"{key}.{error.field_name}", error.value, error.allowed) from None


def coerce(hint: Any, value: Any, key: str) -> Any:
    """``value`` checked against type ``hint`` (int is accepted for float; bool is never a
    number)."""
    origin = typing.get_origin(hint)
    args = typing.get_args(hint)
    if origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        options = [a for a in args if a is not type(None)]
        errors = []
        for option in options:
            try:
                return coerce(option, value, key)
            except ConfigError as error:
                errors.append(error)
        if len(errors) == 1:
            raise errors[0]
        raise ConfigError(key, value, f"must be {' or '.join(_type_name(a) for a in args)}")
    if hint is Any:
        return value
    if dataclasses.is_dataclass(hint):
        return build(hint, value, key)
    if origin in (list, tuple):
        if not isinstance(value, list | tuple):
            items = _type_name(args[0]) if args else "values"
            raise ConfigError(key, value, f"must be a list of {items}")
        item = args[0] if args else Any
        items = [coerce(item, v, f"{key}[{i}]") for i, v in enumerate(value)]
        return items if origin is list else tuple(items)
    if origin is dict:
        if not isinstance(value, Mapping):
            raise ConfigError(key, value, "must be a mapping")
        return {k: coerce(args[1] if args else Any, v, f"{key}.{k}") for k, v in value.items()}
    if hint is bool:
        if isinstance(value, bool):
            return value
        raise ConfigError(key, value, "must be true or false")
    if hint is float:
        if isinstance(value, int | float) and not isinstance(value, bool):
            return float(value)
        raise ConfigError(key, value, "must be a number")
    if hint is int:
        if isinstance(value, int) and not isinstance(value, bool):
            return value
        if isinstance(value, float) and value.is_integer():
            return int(value)
        raise ConfigError(key, value, "must be an integer")
    if hint is str:
        if isinstance(value, str):
            return value
        raise ConfigError(key, value, "must be a string")
    return value


def plugin(kind: str, name: Any, key: str) -> registry.Plugin:
    """The registered plugin ``name`` of ``kind``, or a :class:`ConfigError` naming ``key``."""
    if not isinstance(name, str):
        known = ", ".join(registry.names(kind))
        raise ConfigError(key, name, f"must name a registered {kind}: {known}")
    try:
        return registry.get(kind, name)
    except UnknownPluginError as error:
        hint = did_you_mean(name, error.known)
        known = ", ".join(error.known)
        raise ConfigError(key, name, f"unknown {kind}{hint}; available: {known}") from None


def build_plugin_config(kind: str, node: Any, key: str) -> tuple[registry.Plugin, Any]:
    """Validate a config section that selects a plugin with its ``name`` key.

    Returns the plugin and its schema instance built from the section's other keys.
    """
    values = dict(to_container(node) or {})
    if "name" not in values:
        known = ", ".join(registry.names(kind))
        raise ConfigError(f"{key}.name", None, f"missing: choose one of {known}")
    found = plugin(kind, values.pop("name"), f"{key}.name")
    options = build(found.schema, values, key) if found.schema is not None else None
    if found.schema is None and values:
        first = next(iter(values))
        raise ConfigError(
            f"{key}.{first}", values[first], f"{kind} {found.name!r} takes no options"
        )
    return found, options


@dataclass(frozen=True)
class Section:
    """A plugin chosen for one config section, with its validated options."""

    plugin: registry.Plugin
    options: Any

    @property
    def name(self) -> str:
        return self.plugin.name

    def create(self, *args: Any, **kwargs: Any) -> Any:
        """Build the component: ``factory(options, *args, **kwargs)``."""
        return self.plugin.factory(self.options, *args, **kwargs)


def _show(value: Any) -> str:
    if isinstance(value, str):
        return value
    return repr(value)


def _field_names(schema: type) -> list[str]:
    return [f.name for f in dataclasses.fields(schema)]


def _type_name(hint: Any) -> str:
    if hint is type(None):
        return "null"
    return getattr(hint, "__name__", str(hint))
