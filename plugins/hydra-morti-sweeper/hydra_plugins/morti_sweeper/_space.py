"""Hydra sweep overrides as a search space: one real dimension per swept key for morti-lab's
optimisers, and the matching Optuna distribution for the study that records every trial.

``interval`` is a real dimension as is, ``tag(log, ...)`` one in log space, integers and
``choice``/``range`` lists are relaxed intervals that are floored (a listed value is an index).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from hydra.core.override_parser.overrides_parser import OverridesParser
from hydra.core.override_parser.types import Override, Transformer
from hydra.errors import HydraException
from optuna.distributions import CategoricalDistribution, FloatDistribution, IntDistribution

from morti_lab.config import ConfigError

STUDY_CHOICE_TYPES = (type(None), bool, int, float, str)
"""Values an Optuna categorical distribution holds; other listed values are stored as text."""


@dataclass(frozen=True)
class SweptKey:
    """One swept override: how a coordinate of its real dimension becomes an override value."""

    key: str
    low: float
    high: float
    kind: str
    """``float``, ``int``, ``log_float``, ``log_int`` or ``choice``."""
    choices: tuple[Any, ...] = ()
    """The listed values of a ``choice``/``range`` sweep."""
    choice_texts: tuple[str, ...] = ()
    """The same values as they are written in an override."""
    bounds: tuple[float, float] = (0, 0)
    """An interval's own ends (an integer dimension is widened to give each its share)."""

    def decode(self, coordinate: float) -> tuple[Any, str]:
        """The value for ``coordinate`` and its override text."""
        if self.kind == "choice":
            index = min(max(int(math.floor(coordinate)), 0), len(self.choices) - 1)
            return self.choices[index], self.choice_texts[index]
        raw = math.exp(coordinate) if self.kind.startswith("log") else float(coordinate)
        if self.kind in ("float", "log_float"):
            value = min(max(raw, self.bounds[0]), self.bounds[1])
            return value, repr(value)
        value = int(min(max(math.floor(raw), self.bounds[0]), self.bounds[1]))
        return value, str(value)

    def encode(self, value: Any) -> float:
        """The coordinate of a recorded study value (the middle of an integer's share)."""
        if self.kind == "choice":
            return self.study_choices.index(value) + 0.5
        if self.kind == "float":
            return float(value)
        if self.kind == "log_float":
            return math.log(value)
        return math.log(value + 0.5) if self.kind == "log_int" else value + 0.5

    @property
    def study_choices(self) -> tuple[Any, ...]:
        """The listed values as the study records them (text for lists and mappings)."""
        return tuple(
            c if isinstance(c, STUDY_CHOICE_TYPES) else t
            for c, t in zip(self.choices, self.choice_texts, strict=True)
        )

    def study_value(self, coordinate: float) -> Any:
        """The value the study records for ``coordinate``."""
        if self.kind == "choice":
            index = min(max(int(math.floor(coordinate)), 0), len(self.choices) - 1)
            return self.study_choices[index]
        return self.decode(coordinate)[0]

    def text(self, study_value: Any) -> str:
        """The override text of a value the study recorded."""
        if self.kind == "choice":
            return self.choice_texts[_index(self.study_choices, study_value)]
        return repr(float(study_value)) if self.kind.endswith("float") else str(int(study_value))

    def describe(self) -> str:
        """The sweep in canonical form (how a changed search space is told apart)."""
        if self.kind == "choice":
            return f"choice({', '.join(self.choice_texts)})"
        start, end = self.bounds
        text = f"interval({start!r}, {end!r})"
        if self.kind.endswith("int"):
            text = f"int({text})"
        return f"tag(log, {text})" if self.kind.startswith("log") else text

    def distribution(self) -> Any:
        """The Optuna distribution of this key's values."""
        if self.kind == "choice":
            return CategoricalDistribution(self.study_choices)
        log_scale = self.kind.startswith("log")
        if self.kind.endswith("int"):
            return IntDistribution(int(self.bounds[0]), int(self.bounds[1]), log=log_scale)
        return FloatDistribution(self.bounds[0], self.bounds[1], log=log_scale)


def _index(values: Sequence[Any], value: Any) -> int:
    """The index of ``value`` in ``values``, telling ``True`` and ``1`` apart."""
    for index, candidate in enumerate(values):
        if type(candidate) is type(value) and candidate == value:
            return index
    raise ValueError(f"{value!r} is not one of {list(values)}")


def swept_key(override: Override) -> SweptKey:
    """The dimension of one sweep override (interval, choice or range); a
    :class:`ConfigError` names a sweep that cannot be searched."""
    key = override.get_key_element()
    text = override.input_line.split("=", 1)[1]
    if not override.is_interval_sweep():
        try:
            texts = tuple(override.sweep_string_iterator())
        except HydraException as error:
            reason = str(error).splitlines()[0]
            raise ConfigError(key, text, f"cannot be searched: {reason}") from None
        values = tuple(override.sweep_iterator(transformer=Transformer.encode))
        if not texts:
            raise ConfigError(key, text, "the sweep lists no values")
        return SweptKey(key, 0.0, float(len(texts)), "choice", choices=values, choice_texts=texts)
    interval = override.value()
    start, end = interval.start, interval.end
    log_scale = "log" in interval.tags
    if log_scale and start <= 0:
        raise ConfigError(key, text, "tag(log, interval(a, b)) needs a > 0")
    if isinstance(start, int) and isinstance(end, int):
        if start > end:
            raise ConfigError(key, text, "int(interval(a, b)) needs a <= b")
        top = end + 1
        low, high = (math.log(start), math.log(top)) if log_scale else (start, top)
        kind = "log_int" if log_scale else "int"
        return SweptKey(key, float(low), float(high), kind, bounds=(start, end))
    if start >= end:
        raise ConfigError(key, text, "interval(a, b) needs a < b")
    low, high = (math.log(start), math.log(end)) if log_scale else (start, end)
    kind = "log_float" if log_scale else "float"
    return SweptKey(key, float(low), float(high), kind, bounds=(float(start), float(end)))


def search_space(lines: Sequence[str]) -> tuple[list[SweptKey], list[str]]:
    """The swept keys and the fixed override lines of ``lines`` (later lines win per key)."""
    by_key: dict[str, Override] = {}
    for override in OverridesParser.create().parse_overrides(list(lines)):
        by_key[override.get_key_element()] = override
    swept = [swept_key(o) for o in by_key.values() if o.is_sweep_override()]
    fixed = [o.input_line for o in by_key.values() if not o.is_sweep_override()]
    return swept, fixed
