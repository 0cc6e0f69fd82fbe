"""What a calibration may change: the free ``robot.*``/``backend.*`` keys with their ranges and
reasons, and the robot's totals that must hold (config group ``calibration``).

:func:`check_against` checks a calibration against a composed run before any rollout;
:func:`apply_free` turns a point of free values into the ``robot`` and ``backend`` sections of
one rollout, with each total's absorbing key taking up what the free keys changed.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass
from typing import Any

from morti_lab import registry
from morti_lab.config import ConfigError, RangeError, build
from morti_lab.registry import did_you_mean

SECTIONS = ("robot", "backend")
"""Top-level sections whose keys a calibration may free."""


@dataclass(frozen=True)
class FreeKey:
    """One free key: its closed range and the one-line reason it is free."""

    range: tuple[float, float]  # [low, high] in the key's own units
    why: str | None = None  # why the paper leaves it open and the range is plausible (needed)
    integer: bool | None = None  # true: a whole number (ticks), the point's value is rounded

    def __post_init__(self) -> None:
        low, high = (float(v) for v in self.range)
        if len(self.range) != 2 or not (math.isfinite(low) and math.isfinite(high) and low < high):
            raise RangeError("range", list(self.range), "must be [low, high] with low < high")
        if not (self.why or "").strip():
            raise RangeError("why", self.why, "give a one-line reason the key is free")


@dataclass(frozen=True)
class CalibrationConfig:
    """The ``calibration`` section."""

    free: dict[str, FreeKey]  # dotted key -> range and reason
    totals: dict[str, str]  # robot total -> key that absorbs it

    @classmethod
    def from_config(cls, node: Any) -> CalibrationConfig:
        values = dict(node or {})
        free = {
            str(key): build(FreeKey, options, f"calibration.free.{key}")
            for key, options in dict(values.pop("free", None) or {}).items()
        }
        totals = {str(k): str(v) for k, v in dict(values.pop("totals", None) or {}).items()}
        if values:
            key = next(iter(values))
            raise ConfigError(
                f"calibration.{key}", values[key], "unknown key; allowed: free, totals"
            )
        return cls(free=free, totals=totals)

    @property
    def space(self) -> dict[str, list[float]]:
        """``{key: [low, high]}`` of the free keys, for the optimiser."""
        return {key: [float(v) for v in free.range] for key, free in self.free.items()}


def check_against(calibration: CalibrationConfig, run: dict[str, Any]) -> None:
    """Raise :class:`ConfigError` unless every free key and absorbing key is a number of the
    composed ``run``, no free key is one the robot plugin fixes (Table S1), and each named
    total is one the robot plugin defines."""
    if not calibration.free:
        raise ConfigError("calibration.free", {}, "name at least one robot.* key to calibrate")
    given, totals = _robot_facts(run)
    for key, free in calibration.free.items():
        where = f"calibration.free.{key}"
        _number_at(run, key, where)
        if key.removeprefix("robot.") in given:
            raise ConfigError(where, list(free.range), "given by Table S1: it is never free")
        if key in calibration.totals.values():
            raise ConfigError(where, list(free.range), "absorbs a total: it cannot also be free")
    for total, key in calibration.totals.items():
        where = f"calibration.totals.{total}"
        if total not in totals:
            raise ConfigError(where, key, f"unknown total; the robot has: {', '.join(totals)}")
        if not key.startswith("robot."):
            raise ConfigError(where, key, "a total is absorbed by a robot.* key")
        _number_at(run, key, where)


def apply_free(
    calibration: CalibrationConfig, run: dict[str, Any], point: dict[str, float]
) -> dict[str, Any]:
    """A copy of ``run`` with the free values of ``point`` set and every total restored by its
    absorbing key. Raises :class:`ValueError` when an absorbing key would leave its schema's
    range (the point is infeasible)."""
    updated = copy.deepcopy(run)
    _, totals = _robot_facts(run)
    before = {name: totals[name](run["robot"]) for name in calibration.totals}
    for key, value in point.items():
        free = calibration.free.get(key)
        _set(updated, key, round(value) if free is not None and free.integer else float(value))
    for name, key in calibration.totals.items():
        change = before[name] - totals[name](updated["robot"])
        _set(updated, key, value_at(updated, key) + change)
    robot = registry.get("robot", updated["robot"]["name"])
    try:
        build(robot.schema, {k: v for k, v in updated["robot"].items() if k != "name"}, "robot")
    except ConfigError as error:
        raise ValueError(f"infeasible robot: {error}") from None
    return updated


def _robot_facts(run: dict[str, Any]) -> tuple[tuple[str, ...], dict[str, Any]]:
    schema = registry.get("robot", run["robot"]["name"]).schema
    return tuple(getattr(schema, "given", ())), dict(getattr(schema, "totals", {}))


def _number_at(run: dict[str, Any], key: str, where: str) -> None:
    section = key.split(".", 1)[0]
    if section not in SECTIONS:
        raise ConfigError(where, key, f"must be a key of {' or '.join(SECTIONS)}")
    try:
        value = value_at(run, key)
    except KeyError as error:
        raise ConfigError(where, key, str(error.args[0])) from None
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ConfigError(where, value, f"{key} is not a number")


def value_at(run: dict[str, Any], key: str) -> Any:
    """The value at dotted ``key`` of ``run``; :class:`KeyError` naming the missing part."""
    node: Any = run
    path = key.split(".")
    for depth, part in enumerate(path):
        if not isinstance(node, dict) or part not in node:
            known = sorted(node) if isinstance(node, dict) else []
            prefix = ".".join(path[:depth]) or "the config"
            raise KeyError(
                f"{prefix} has no key {part!r}{did_you_mean(part, known)}; "
                f"known: {', '.join(map(str, known))}"
            )
        node = node[part]
    return node


def _set(run: dict[str, Any], key: str, value: float | int) -> None:
    *parents, last = key.split(".")
    node = run
    for part in parents:
        node = node[part]
    node[last] = value
