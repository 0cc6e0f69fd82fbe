"""The ask/tell interface every optimiser plugin implements (kind ``optimizer``).

A plugin factory is ``factory(options, space: SearchSpace, seed: int, initial_random: int)``.
``ask(n)`` proposes ``n`` points (dicts ``name -> value``) that may be evaluated in parallel;
``tell(points, costs)`` records finished ones. Telling points that were never asked (the rows of
a journal) rebuilds the state of a resumed campaign. Costs are minimised and must be finite.
"""

from __future__ import annotations

import math
import time
from abc import ABC, abstractmethod
from collections.abc import Mapping, Sequence

from morti_lab.optimizers.space import SearchSpace


class Optimizer(ABC):
    """Subclasses implement :meth:`_ask` and :meth:`_tell` on value lists in dimension order.

    The public methods convert to and from named points, check the inputs and add the time
    spent to :attr:`overhead_s` (the optimiser's own cost, apart from the rollouts).
    """

    def __init__(self, space: SearchSpace, seed: int, initial_random: int) -> None:
        self.space = space
        self.seed = seed
        self.initial_random = initial_random
        self.overhead_s = 0.0
        self.n_told = 0

    def ask(self, n: int = 1) -> list[dict[str, float]]:
        """``n`` new points to evaluate, distinct from each other and from pending ones."""
        if n < 1:
            raise ValueError(f"ask(n) needs n >= 1, got {n}")
        start = time.perf_counter()
        try:
            values = self._ask(n)
        finally:
            self.overhead_s += time.perf_counter() - start
        return [self.space.to_point(v) for v in values]

    def tell(self, points: Sequence[Mapping[str, float]], costs: Sequence[float]) -> None:
        """Record the costs of evaluated points (asked before, or replayed from a journal)."""
        if len(points) != len(costs):
            raise ValueError(f"tell got {len(points)} points but {len(costs)} costs")
        if not points:
            return
        for cost in costs:
            if not math.isfinite(cost):
                raise ValueError(
                    f"tell needs finite costs, got {cost!r}: record failures with the penalty"
                )
        values = [self.space.to_values(p) for p in points]
        start = time.perf_counter()
        try:
            self._tell(values, [float(c) for c in costs])
        finally:
            self.overhead_s += time.perf_counter() - start
        self.n_told += len(points)

    @abstractmethod
    def _ask(self, n: int) -> list[list[float]]:
        """``n`` points as value lists in :attr:`space` order."""

    @abstractmethod
    def _tell(self, values: list[list[float]], costs: list[float]) -> None:
        """Incorporate evaluated points (value lists in :attr:`space` order)."""
