"""The ask/tell interface every optimiser plugin implements (kind ``optimizer``).

A plugin factory is ``factory(options, space: SearchSpace, seed: int, initial_random: int)``.
``ask(n)`` proposes ``n`` points (dicts ``name -> value``) that may be evaluated in parallel;
``tell(points, costs)`` records finished ones. Telling points that were never asked (the rows of
a journal) rebuilds the state of a resumed campaign. Costs are minimised and must be finite.

Multi-objective optimisers (class attribute ``multi_objective = True``, the plugin registered
with ``multi_objective=True``) also take ``use_objectives(n)`` once, before anything is told,
and then ``tell_vectors(points, vectors)``: per point a sequence of ``n`` finite values, each
minimised, or None for a failed rollout (no objective values, never on the front).
"""

from __future__ import annotations

import math
import time
from abc import ABC, abstractmethod
from collections.abc import Iterator, Mapping, Sequence
from contextlib import contextmanager
from typing import Any

from morti_lab.optimizers.space import SearchSpace


class Optimizer(ABC):
    """Subclasses implement :meth:`_ask` and :meth:`_tell` on value lists in dimension order.

    The public methods convert to and from named points, check the inputs and add the time
    spent to :attr:`overhead_s` (the optimiser's own cost, apart from the rollouts; wall
    seconds) and the CPU time of the calling thread to :attr:`overhead_cpu_s` (steadier on a
    loaded machine; the optimisers keep their numerical work on that thread).
    """

    def __init__(self, space: SearchSpace, seed: int, initial_random: int) -> None:
        self.space = space
        self.seed = seed
        self.initial_random = initial_random
        self.overhead_s = 0.0
        self.overhead_cpu_s = 0.0
        self.n_told = 0
        self.n_objectives = 1

    multi_objective = False
    """Whether :meth:`use_objectives` and :meth:`tell_vectors` are supported."""

    reads_study = False
    """Whether a resumed campaign with ``task.storage`` rebuilds this optimiser from the stored
    Optuna study (:meth:`resume_from_study`) rather than from the journal's rows."""

    def sampler_attrs(self, point: Mapping[str, float]) -> dict[str, Any]:
        """What the optimiser noted on the pending ``point`` (stored with its trial)."""
        return {}

    def resume_from_study(self, told: Sequence[Any]) -> None:
        """Take the trials of a stored study (:class:`morti_lab.results.study.Told`), before
        anything is told; optimisers with :attr:`reads_study` implement it."""
        raise NotImplementedError(f"{type(self).__name__} is rebuilt from the journal")

    def fall_probability(self, points: Sequence[Mapping[str, float]]) -> list[float] | None:
        """The predicted probability that each of ``points`` falls, or None when this
        optimiser has no model of falls (then no safety envelope can be kept)."""
        return None

    def use_objectives(self, n: int) -> None:
        """Optimise ``n`` objectives, told by :meth:`tell_vectors`; before any ask or tell."""
        if not self.multi_objective:
            raise ValueError(f"{type(self).__name__} optimises a single cost")
        if n < 1:
            raise ValueError(f"use_objectives(n) needs n >= 1, got {n}")
        if self.n_told:
            raise ValueError("use_objectives must come before anything is told")
        self._use_objectives(n)
        self.n_objectives = n

    def tell_vectors(
        self, points: Sequence[Mapping[str, float]], vectors: Sequence[Sequence[float] | None]
    ) -> None:
        """Record the objective vectors of evaluated points (None: a failed rollout)."""
        if len(points) != len(vectors):
            raise ValueError(f"tell_vectors got {len(points)} points but {len(vectors)} vectors")
        if not self.multi_objective:
            raise ValueError(f"{type(self).__name__} optimises a single cost")
        checked: list[list[float] | None] = []
        for vector in vectors:
            if vector is None:
                checked.append(None)
                continue
            if len(vector) != self.n_objectives or not all(math.isfinite(v) for v in vector):
                raise ValueError(
                    f"tell_vectors needs {self.n_objectives} finite values per point, "
                    f"got {list(vector)!r}"
                )
            checked.append([float(v) for v in vector])
        if not points:
            return
        values = [self.space.to_values(p) for p in points]
        with self._timed():
            self._tell_vectors(values, checked)
        self.n_told += len(points)

    def _use_objectives(self, n: int) -> None:
        """Prepare for ``n`` objectives (multi-objective optimisers override it)."""
        raise NotImplementedError

    def _tell_vectors(self, values: list[list[float]], vectors: list[list[float] | None]) -> None:
        """Incorporate evaluated points with objective vectors (None: failed)."""
        raise NotImplementedError

    def ask(self, n: int = 1) -> list[dict[str, float]]:
        """``n`` new points to evaluate, distinct from each other and from pending ones."""
        if n < 1:
            raise ValueError(f"ask(n) needs n >= 1, got {n}")
        with self._timed():
            values = self._ask(n)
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
        with self._timed():
            self._tell(values, [float(c) for c in costs])
        self.n_told += len(points)

    @contextmanager
    def _timed(self) -> Iterator[None]:
        """Add the wall and CPU time of the block to the overhead."""
        start, cpu = time.perf_counter(), time.thread_time()
        try:
            yield
        finally:
            self.overhead_s += time.perf_counter() - start
            self.overhead_cpu_s += time.thread_time() - cpu

    @abstractmethod
    def _ask(self, n: int) -> list[list[float]]:
        """``n`` points as value lists in :attr:`space` order."""

    @abstractmethod
    def _tell(self, values: list[list[float]], costs: list[float]) -> None:
        """Incorporate evaluated points (value lists in :attr:`space` order)."""
