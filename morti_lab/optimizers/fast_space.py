"""scikit-optimize's search space with array paths for a box of uniform real dimensions.

skopt draws its acquisition candidates as ``space.transform(space.rvs(n_points))``: each
dimension draws a column, the columns are transposed into a list of rows by a Python double
loop, and ``transform`` packs the rows back into columns the same way before scaling them. For
10000 candidates the two loops took longer than the GP's prediction at those points.
:class:`ArraySpace` does the same steps with array operations: the same draws from the same
random state in the same order, the same clipping and scaling, so the rows and the transformed
array are equal to skopt's value for value (``tests/test_fast_gp.py``). Anything else (a
constraint, another dimension type or prior, a value outside the bounds) goes to skopt's code.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from typing import Any, overload

import numpy as np
from skopt.space import Real, Space
from skopt.space.transformers import Identity, Normalize, Pipeline


class ArraySpace(Space):
    """:class:`skopt.space.Space` whose ``rvs`` and ``transform`` use arrays for a box of
    ``Real(prior="uniform", transform="normalize")`` dimensions."""

    def __init__(self, dimensions: Any, constraint: Any = None) -> None:
        super().__init__(dimensions, constraint)
        self._box = _uniform_box(self.dimensions) if constraint is None else None

    @classmethod
    def of(cls, space: Space) -> ArraySpace:
        """The same dimensions (the objects themselves) and constraint as ``space``."""
        return cls(space.dimensions, space.constraint)

    def rvs(self, n_samples: int = 1, random_state: Any = None) -> Sequence[list[float]]:
        if self._box is None:
            return super().rvs(n_samples, random_state)
        from sklearn.utils import check_random_state

        rng = check_random_state(random_state)
        lows, highs = self._box
        columns = []
        for dim, low, high in zip(self.dimensions, lows, highs, strict=True):
            # Real.rvs: draw in the unit interval, Normalize.inverse_transform, clip, float
            unit = np.asarray(dim._rvs.rvs(size=n_samples, random_state=rng), dtype=float)
            columns.append(np.clip(unit * (high - low) + low, low, high))
        return Rows(np.column_stack(columns))

    def transform(self, X: Any) -> np.ndarray:
        if self._box is None:
            return super().transform(X)
        rows = X.array if isinstance(X, Rows) else np.asarray(X, dtype=float)
        lows, highs = self._box
        if rows.ndim != 2 or rows.shape[1] != lows.size:
            return super().transform(X)
        if np.any(rows > highs + 1e-8) or np.any(rows < lows - 1e-8):
            return super().transform(X)  # skopt's error for the value out of bounds
        return (rows - lows) / (highs - lows)


class Rows(Sequence[list[float]]):
    """The sampled rows as skopt returns them (lists of floats, made when a row is read),
    kept as one array that :meth:`ArraySpace.transform` scales without converting."""

    def __init__(self, array: np.ndarray) -> None:
        self.array = array

    def __len__(self) -> int:
        return len(self.array)

    @overload
    def __getitem__(self, index: int) -> list[float]: ...
    @overload
    def __getitem__(self, index: slice) -> list[list[float]]: ...
    def __getitem__(self, index: int | slice) -> list[float] | list[list[float]]:
        return self.array[index].tolist()

    def __iter__(self) -> Iterator[list[float]]:
        return iter(self.array.tolist())

    def __eq__(self, other: object) -> bool:
        return list(self) == other

    __hash__ = None  # type: ignore[assignment]  # a mutable-looking sequence, as a list

    def __repr__(self) -> str:
        return repr(list(self))


def _uniform_box(dimensions: list[Any]) -> tuple[np.ndarray, np.ndarray] | None:
    """(lows, highs) when every dimension is a float ``Real`` with a uniform prior, normalised
    by ``Pipeline([Identity(), Normalize(low, high)])`` over a non-empty interval; else None."""
    lows, highs = [], []
    for dim in dimensions:
        if not (
            type(dim) is Real
            and dim.prior == "uniform"
            and dim.transform_ == "normalize"
            and dim.dtype in (float, "float")
            and isinstance(dim.transformer, Pipeline)
            and len(dim.transformer.transformers) == 2
            and isinstance(dim.transformer.transformers[0], Identity)
            and isinstance(dim.transformer.transformers[1], Normalize)
            and not dim.transformer.transformers[1].is_int
            and dim.high > dim.low
        ):
            return None
        normalize = dim.transformer.transformers[1]
        lows.append(normalize.low)
        highs.append(normalize.high)
    return np.array(lows), np.array(highs)
