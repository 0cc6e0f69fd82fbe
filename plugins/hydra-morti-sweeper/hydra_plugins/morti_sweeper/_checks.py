"""Checks of ``hydra/sweeper=morti``'s keys and of its search space, before any trial runs.

The sweeper runs them when Hydra builds it; a host app runs them before Hydra starts, through
:meth:`~.morti_sweeper.MortiSweeper.check_config`. Each failure is one :class:`ConfigError`
(a ValueError): ``hydra.sweeper.<key>=<value>: what is allowed``.
"""

from __future__ import annotations

import dataclasses
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from hydra.errors import HydraException
from hydra_plugins.morti_sweeper._space import SweptKey, search_space
from hydra_plugins.morti_sweeper.config import MortiSweeperConf

from morti_lab import registry
from morti_lab.config import (
    CONFIG_MODULE,
    ConfigError,
    RangeError,
    Section,
    build,
    build_plugin_config,
    check_range,
    compose_option,
    to_container,
)
from morti_lab.registry import did_you_mean

SWEEPER_KEY = "hydra.sweeper"
OPTIONS_KEY = f"{SWEEPER_KEY}.optimizer_options"
DIRECTIONS = ("minimize", "maximize")
STUDY_SAMPLERS = ("nsga2", "tpe", "random")
"""Optimisers that can propose for several directions: Optuna's samplers in the study."""
MAX_SEED = 2**32 - 1
"""The largest seed NumPy's and Optuna's random states take."""
_STORAGE_URL = re.compile(r"^[A-Za-z][A-Za-z0-9+.-]*://")


@dataclass(frozen=True)
class Nsga2Options:
    population_size: int = 50  # trials per generation
    mutation_prob: float | None = None  # per-parameter mutation probability (None: 1/params)
    crossover_prob: float = 0.9  # probability that a child is a crossover of two parents
    swapping_prob: float = 0.5  # probability of taking each parameter from the other parent

    def __post_init__(self) -> None:
        check_range(self, "population_size", 2)
        check_range(self, "mutation_prob", 0.0, 1.0)
        check_range(self, "crossover_prob", 0.0, 1.0)
        check_range(self, "swapping_prob", 0.0, 1.0)


@dataclass
class CheckedSweeperConf(MortiSweeperConf):
    """:class:`~.config.MortiSweeperConf` whose values are checked when it is built."""

    def __post_init__(self) -> None:
        check_range(self, "n_trials", 1)
        check_range(self, "n_jobs", 1)
        check_range(self, "batch_size", 1)
        if self.batch_size is not None and self.n_jobs not in (1, self.batch_size):
            raise RangeError(
                "batch_size",
                self.batch_size,
                f"the former name of n_jobs, here {self.n_jobs}: set only one of them",
            )
        if not 0 <= self.seed <= MAX_SEED:
            raise RangeError("seed", self.seed, f"must lie in [0, {MAX_SEED}]")
        check_range(self, "initial_random", 0)
        check_range(self, "max_failure_rate", 0.0, 1.0)
        directions = directions_of(self.direction)
        if len(directions) > 1 and self.optimizer not in STUDY_SAMPLERS:
            raise RangeError(
                "optimizer",
                self.optimizer,
                f"is single-objective; with {len(directions)} directions choose one of "
                f"{', '.join(STUDY_SAMPLERS)}",
            )
        if self.storage is not None and not _STORAGE_URL.match(self.storage):
            allowed = "must be an Optuna storage URL (sqlite:///sweep.db) or null"
            raise RangeError("storage", self.storage, allowed)


def check_options(options: Mapping[str, Any]) -> CheckedSweeperConf:
    """``options`` (the keys of ``hydra.sweeper``, ``_target_`` aside) checked key by key: known
    keys, their types and ranges, the optimiser and its options, ``params`` and
    ``custom_search_space``; the first bad one raises :class:`ConfigError`."""
    values = {name: to_container(v) for name, v in options.items() if name != "_target_"}
    allowed = sorted(f.name for f in dataclasses.fields(MortiSweeperConf) if f.name != "_target_")
    for name, value in values.items():
        if name not in allowed:
            hint = f"unknown key{did_you_mean(name, allowed)}; allowed: {', '.join(allowed)}"
            raise ConfigError(f"{SWEEPER_KEY}.{name}", value, hint)
    conf = build(CheckedSweeperConf, values, SWEEPER_KEY)
    _check_optimizer(conf.optimizer, conf.optimizer_options)
    for name, expression in (conf.params or {}).items():
        _check_param(name, expression)
    if conf.custom_search_space is not None:
        _check_function(conf.custom_search_space)
    return conf


def directions_of(direction: Any) -> list[str]:
    """``direction`` (a string or a list of them) as a checked list."""
    listed = list(direction) if isinstance(direction, list | tuple) else [direction]
    if listed and all(isinstance(d, str) and d in DIRECTIONS for d in listed):
        return listed
    wrong = next((d for d in listed if d not in DIRECTIONS), direction)
    raise ConfigError(
        f"{SWEEPER_KEY}.direction",
        direction,
        f"must be minimize or maximize{did_you_mean(str(wrong), DIRECTIONS)}, or a list of them "
        "(one per value the task returns)",
    )


def optimizer_section(name: str, options: Any) -> Section:
    """The optimiser ``name`` with its morti-lab preset's options (the config node
    ``optimizer/<name>`` as Hydra composes it, a plugin's too), ``options`` on top."""
    values = compose_option("optimizer", name) or {"name": name}
    values.update(to_container(options))
    return Section(*build_plugin_config("optimizer", values, OPTIONS_KEY))


def nsga2_options(options: Any) -> Nsga2Options:
    """The options of Optuna's NSGA-II (``optimizer=nsga2``), checked."""
    return build(Nsga2Options, dict(to_container(options)), OPTIONS_KEY)


def search_space_of(
    params: Mapping[str, str] | None, arguments: Sequence[str]
) -> tuple[list[SweptKey], list[str]]:
    """The swept keys and fixed overrides of ``params`` and the command line's ``arguments``;
    a :class:`ConfigError` names a sweep that cannot be searched, or says there is none."""
    lines = [f"{name}={expression}" for name, expression in (params or {}).items()]
    try:
        swept, fixed = search_space([*lines, *arguments])
    except HydraException as error:
        raise ConfigError("command line", " ".join(arguments), _first_line(error)) from None
    if not swept:
        raise ConfigError(
            f"{SWEEPER_KEY}.params",
            params,
            "hydra/sweeper=morti needs a search space: sweep a key on the command line "
            "(x=interval(0,1)) or list it in hydra.sweeper.params",
        )
    return swept, fixed


def _check_optimizer(optimizer: str, options: dict[str, Any]) -> None:
    """``optimizer``: a morti-lab optimiser or preset (``optimizer/<name>``), or nsga2; and its
    ``optimizer_options``."""
    known = sorted({*registry.names("optimizer"), *_presets("optimizer"), "nsga2"})
    if optimizer not in known:
        hint = did_you_mean(optimizer, known)
        allowed = f"unknown optimizer{hint}; available: {', '.join(known)}"
        raise ConfigError(f"{SWEEPER_KEY}.optimizer", optimizer, allowed)
    if "name" in options:
        allowed = f"set {SWEEPER_KEY}.optimizer instead"
        raise ConfigError(f"{OPTIONS_KEY}.name", options["name"], allowed)
    if optimizer == "nsga2":
        nsga2_options(options)
    else:
        optimizer_section(optimizer, options)


def _presets(group: str) -> list[str]:
    """The config nodes of ``group`` that Hydra composes: morti-lab's, a plugin's too."""
    from hydra._internal.config_repository import ConfigRepository
    from hydra._internal.utils import create_config_search_path

    search_path = create_config_search_path(f"pkg://{CONFIG_MODULE}")
    return ConfigRepository(search_path).get_group_options(group)


def _check_param(name: str, expression: str) -> None:
    """One ``params`` entry: a value or a sweep that can be searched."""
    key = f"{SWEEPER_KEY}.params.{name}"
    try:
        search_space([f"{name}={expression}"])
    except HydraException as error:
        reason = _first_line(error)
        raise ConfigError(key, expression, f"not a sweep expression: {reason}") from None
    except ConfigError as error:
        raise ConfigError(key, expression, error.allowed) from None


def _check_function(path: str) -> None:
    """``custom_search_space``: the dotted path of a callable that can be imported."""
    from hydra._internal.utils import _locate

    key = f"{SWEEPER_KEY}.custom_search_space"
    allowed = "must be the dotted path of a function f(cfg, trial)"
    try:
        function = _locate(path)
    except (ImportError, ValueError) as error:
        reason = error.__cause__ or error
        raise ConfigError(key, path, f"{allowed}: {_first_line(reason)}") from None
    if not callable(function):
        raise ConfigError(key, path, f"{allowed}: it is a {type(function).__name__}")


def _first_line(error: BaseException) -> str:
    text = str(error).strip() or type(error).__name__
    return text.splitlines()[0]
