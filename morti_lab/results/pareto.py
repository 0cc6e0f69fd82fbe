"""Multi-objective campaigns: objective vectors of journal rows, the non-dominated (Pareto)
front and its hypervolume.

Every objective is turned into one to minimise (a maximised one is negated). A failed rollout,
or one without a finite value of every objective, has no vector and is never on the front.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

NOT_OBJECTIVES = ("index", "failed", "fell_at_s", "worker", "failure_reason")
"""Journal columns that are no objective (bookkeeping, or empty for a rollout that did not
fall); the search parameters are none either."""


def objective_columns(columns: Sequence[str], params: Sequence[str]) -> list[str]:
    """The journal columns a campaign may name in ``task.objectives``."""
    return [c for c in columns if c not in NOT_OBJECTIVES and c not in params]


def objective_vector(
    row: Mapping[str, Any], objectives: Sequence[str], maximize: Sequence[str] = ()
) -> list[float] | None:
    """The row's objectives as values to minimise, or None (failed, or a value missing)."""
    if _truthy(row.get("failed")):
        return None
    vector = []
    for name in objectives:
        value = row.get(name)
        try:
            number = float(value)  # type: ignore[arg-type]
        except (TypeError, ValueError):
            return None
        if not math.isfinite(number):
            return None
        vector.append(-number if name in maximize else number)
    return vector


def non_dominated(points: np.ndarray) -> np.ndarray:
    """A mask of the rows of ``points`` (n × k, minimised) that no other row dominates; of
    equal rows, each is kept."""
    points = np.asarray(points, dtype=float).reshape(len(points), -1)
    keep = np.ones(len(points), dtype=bool)
    for i, point in enumerate(points):
        dominated = np.all(points <= point, axis=1) & np.any(points < point, axis=1)
        keep[i] = not dominated.any()
    return keep


def pareto_front(
    rows: Sequence[Mapping[str, Any]],
    objectives: Sequence[str],
    maximize: Sequence[str],
    params: Sequence[str],
) -> list[dict[str, Any]]:
    """The non-dominated rows, in journal order: ``index``, ``objectives`` (name -> value as
    journalled) and ``params`` (name -> value)."""
    usable = [(row, objective_vector(row, objectives, maximize)) for row in rows]
    usable = [(row, vector) for row, vector in usable if vector is not None]
    if not usable:
        return []
    mask = non_dominated(np.array([vector for _, vector in usable]))
    return [
        {
            "index": int(row["index"]),
            "objectives": {name: float(row[name]) for name in objectives},
            "params": {name: float(row[name]) for name in params},
        }
        for (row, _), kept in zip(usable, mask, strict=True)
        if kept
    ]


def hypervolume(points: np.ndarray, reference: Sequence[float]) -> float:
    """The volume dominated by ``points`` (n × k, minimised) and bounded by ``reference``; points
    not strictly better than the reference in every objective add nothing."""
    ref = np.asarray(reference, dtype=float)
    points = np.asarray(points, dtype=float).reshape(-1, len(ref))
    points = points[np.all(points < ref, axis=1)]
    if len(points) == 0:
        return 0.0
    points = points[non_dominated(points)]
    return _volume(points, ref)


def _volume(points: np.ndarray, ref: np.ndarray) -> float:
    if points.shape[1] == 1:
        return float(ref[0] - points[:, 0].min())
    order = np.argsort(points[:, -1], kind="stable")
    points = points[order]
    if points.shape[1] == 2:  # a sweep along the second objective
        heights = np.diff(points[:, 1], append=ref[1])
        widths = ref[0] - np.minimum.accumulate(points[:, 0])
        return float(np.sum(heights * widths))
    total = 0.0
    for i in range(len(points)):
        upper = points[i + 1, -1] if i + 1 < len(points) else ref[-1]
        height = upper - points[i, -1]
        if height > 0:
            total += height * _volume(points[: i + 1, :-1], ref[:-1])
    return total


def hypervolume_curve(vectors: Sequence[Sequence[float] | None], reference: Sequence[float]
                      ) -> np.ndarray:
    """The hypervolume of the rollouts so far after each rollout (None vectors: failed)."""
    curve = np.zeros(len(vectors))
    seen: list[Sequence[float]] = []
    volume = 0.0
    for i, vector in enumerate(vectors):
        if vector is not None:
            seen.append(vector)
            volume = hypervolume(np.array(seen), reference)
        curve[i] = volume
    return curve


def _truthy(value: Any) -> bool:
    if isinstance(value, str):
        return value.strip().lower() in ("true", "1", "yes")
    return bool(value) and not (isinstance(value, float) and math.isnan(value))
