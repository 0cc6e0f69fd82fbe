"""The Hartmann 6-D function on a search-space box, for the optimiser benchmark: a point
``{name: value}`` of a :class:`SearchSpace` is mapped to the unit cube; the minimum value is
known, so a budget's best cost says how well an optimiser did.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from morti_lab.optimizers.space import SearchSpace

HARTMANN6_MINIMUM = -3.32237
"""Global minimum of the six-dimensional Hartmann function on the unit cube."""

_HARTMANN_ALPHA = np.array([1.0, 1.2, 3.0, 3.2])
_HARTMANN_A = np.array(
    [
        [10, 3, 17, 3.5, 1.7, 8],
        [0.05, 10, 17, 0.1, 8, 14],
        [3, 3.5, 1.7, 10, 17, 8],
        [17, 8, 0.05, 10, 0.1, 14],
    ]
)
_HARTMANN_P = 1e-4 * np.array(
    [
        [1312, 1696, 5569, 124, 8283, 5886],
        [2329, 4135, 8307, 3736, 1004, 9991],
        [2348, 1451, 3522, 2883, 3047, 6650],
        [4047, 8828, 8732, 5743, 1091, 381],
    ]
)


def unit(space: SearchSpace, point: Mapping[str, float]) -> np.ndarray:
    """The point scaled into the unit cube, in dimension order."""
    values = np.asarray(space.to_values(point))
    return (values - np.asarray(space.lows)) / (np.asarray(space.highs) - np.asarray(space.lows))


def hartmann6(space: SearchSpace, point: Mapping[str, float]) -> float:
    """Hartmann 6-D (multimodal, minimum -3.32237) over a six-dimensional box."""
    u = unit(space, point)
    inner = np.sum(_HARTMANN_A * (u - _HARTMANN_P) ** 2, axis=1)
    return float(-np.sum(_HARTMANN_ALPHA * np.exp(-inner)))

