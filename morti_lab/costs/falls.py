"""Fall and divergence detection on a recorded trace.

A fall is the first row where |body pitch| exceeds ``max_pitch_deg``, body height z drops
below ``min_height_m`` or, on a free mount (a ``roll`` column), |body roll| exceeds
``max_roll_deg``; divergence is the first row holding a non-finite value in any column.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from morti_lab.results.trace import Trace


def first_nonfinite_row(trace: Trace) -> tuple[int, str] | None:
    """(row, column) of the earliest NaN/inf in the trace, or None when every value is finite."""
    found: tuple[int, str] | None = None
    for name, values in trace.columns.items():
        bad = np.flatnonzero(~np.isfinite(np.asarray(values, dtype=float)))
        if len(bad) and (found is None or bad[0] < found[0]):
            found = (int(bad[0]), name)
    return found


def first_fall_row(
    trace: Trace, *, max_pitch_deg: float, min_height_m: float, max_roll_deg: float = 180.0,
    before_row: int | None = None,
) -> int | None:
    """Index of the first row (below ``before_row`` if given) where the robot has fallen.

    NaN pitch or height never counts as a fall."""
    pitch = np.asarray(trace["pitch"], dtype=float)[:before_row]
    height = np.asarray(trace["z"], dtype=float)[:before_row]
    fallen = (np.abs(pitch) > max_pitch_deg) | (height < min_height_m)
    if "roll" in trace.columns:
        fallen |= np.abs(np.asarray(trace["roll"], dtype=float)[:before_row]) > max_roll_deg
    fallen = np.flatnonzero(fallen)
    return int(fallen[0]) if len(fallen) else None
