"""``optimizer=random``: uniform samples from the search-space box (the baseline to beat).

Proposals ignore the costs; the stream is fixed by the seed, so a campaign is reproducible.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from morti_lab import registry
from morti_lab.config import defaults_from
from morti_lab.optimizers.base import Optimizer
from morti_lab.optimizers.space import SearchSpace


@dataclass(frozen=True)
@defaults_from("optimizer/random.yaml")
class RandomOptions:
    """Random search has no options of its own."""


class RandomSearch(Optimizer):
    """Independent uniform draws in ``[low, high]`` per dimension."""

    def __init__(self, space: SearchSpace, seed: int, initial_random: int) -> None:
        super().__init__(space, seed, initial_random)
        self._rng = np.random.default_rng(seed)

    def _ask(self, n: int) -> list[list[float]]:
        draws = self._rng.uniform(
            self.space.lows, self.space.highs, size=(n, len(self.space.names))
        )
        return draws.tolist()

    def _tell(self, values: list[list[float]], costs: list[float]) -> None:
        return None


@registry.register("optimizer", "random", schema=RandomOptions)
def make_random(
    options: RandomOptions, space: SearchSpace, seed: int, initial_random: int
) -> RandomSearch:
    """Uniform random search over the search-space box."""
    return RandomSearch(space, seed, initial_random)
