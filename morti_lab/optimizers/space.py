"""The search space of a campaign: named real intervals over CPG parameters (``params.*``).

Built from a ``{name: [low, high]}`` mapping (``task.space``) and validated: every name is a
CPG parameter, ``low < high``, and both bounds are values :class:`CpgParams` accepts.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

from morti_lab.config import RangeError
from morti_lab.cpg.params import CpgParams


@dataclass(frozen=True)
class Dimension:
    """One optimised CPG parameter and its closed interval, in config units."""

    name: str
    low: float
    high: float

    def contains(self, value: float) -> bool:
        return self.low <= value <= self.high


@dataclass(frozen=True)
class SearchSpace:
    """Ordered dimensions; points are ``{name: value}`` dicts in this order."""

    dimensions: tuple[Dimension, ...]

    @classmethod
    def from_config(cls, space: Mapping[str, Sequence[float]], field: str = "space") -> SearchSpace:
        """Validate ``space`` (``name -> [low, high]`` over CPG parameters); ``field`` names it
        in errors."""
        return cls.from_bounds(space, field, _check_cpg_bounds, "CPG parameter")

    @classmethod
    def from_bounds(
        cls,
        space: Mapping[str, Sequence[float]],
        field: str,
        check: Callable[[str, float, float], None],
        what: str,
    ) -> SearchSpace:
        """Validate ``space`` (``name -> [low, high]``): ``check(name, low, high)`` raises
        :class:`RangeError` for a name or bound it refuses; ``what`` says what a name is."""
        if not space:
            raise RangeError(field, dict(space), f"must name at least one {what} to vary")
        dimensions = []
        for name, bounds in space.items():
            if len(bounds) != 2:
                raise RangeError(f"{field}.{name}", list(bounds), "must be [low, high]")
            low, high = float(bounds[0]), float(bounds[1])
            if not low < high:
                raise RangeError(f"{field}.{name}", [low, high], "needs low < high")
            try:
                check(name, low, high)
            except RangeError as error:
                raise RangeError(f"{field}.{name}", [low, high], error.allowed) from None
            dimensions.append(Dimension(name, low, high))
        return cls(tuple(dimensions))

    @property
    def names(self) -> list[str]:
        return [d.name for d in self.dimensions]

    @property
    def lows(self) -> list[float]:
        return [d.low for d in self.dimensions]

    @property
    def highs(self) -> list[float]:
        return [d.high for d in self.dimensions]

    def to_point(self, values: Sequence[float]) -> dict[str, float]:
        """``{name: value}`` from values in dimension order, clipped into the box."""
        return {
            d.name: min(max(float(v), d.low), d.high)
            for d, v in zip(self.dimensions, values, strict=True)
        }

    def to_values(self, point: Mapping[str, float]) -> list[float]:
        """Values in dimension order from a point; raises ``KeyError`` for a missing name."""
        return [float(point[name]) for name in self.names]

    def contains(self, point: Mapping[str, float]) -> bool:
        return all(d.contains(float(point[d.name])) for d in self.dimensions)


def _check_cpg_bounds(name: str, low: float, high: float) -> None:
    known = [f.name for f in dataclasses.fields(CpgParams)]
    if name not in known:
        raise RangeError(name, [low, high], f"not a CPG parameter; known: {', '.join(known)}")
    for bound in (low, high):
        try:
            CpgParams(**{name: bound})
        except RangeError as error:
            raise RangeError(name, [low, high], f"bound outside params: {error.allowed}") from None
