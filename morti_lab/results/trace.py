"""A recorded rollout: one row per control tick, columns as named arrays.

Column names (angles in degrees, phases in radians, torques in N m, positions in m):
``t``, ``x``, ``z``, ``pitch`` and, for each leg in ``FL, FR, HL, HR``: ``phase_<leg>``,
``contact_<leg>``, ``hip_des_<leg>``, ``hip_<leg>``, ``knee_des_<leg>``, ``knee_<leg>``,
``hip_torque_<leg>``, ``knee_torque_<leg>``, ``reflex_<name>_<leg>`` (0/1 activity of every
built-in reflex, 0 for one the run leaves off, and of every reflex the run enables, a third
party's too: :func:`morti_lab.reflexes.base.recorded_reflex_names`), and one
``perturbation_<name>`` per perturbation of the rollout (non-zero while it acts).
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from morti_lab import LEGS
from morti_lab.reflexes.base import recorded_reflex_names

PER_LEG_COLUMNS = (
    "phase", "contact", "hip_des", "hip", "knee_des", "knee", "hip_torque", "knee_torque",
)


FREE_COLUMNS = ("y", "roll")
"""The body's lateral position (m, +y left) and roll (deg) of a free mount, after the reflexes."""


def trace_columns(reflexes: tuple[str, ...] | None = None,
                  body: tuple[str, ...] = ()) -> list[str]:
    """All column names of a trace, in file order; ``reflexes`` None: those of a run that
    enables no third-party reflex, the built-ins
    (:func:`morti_lab.reflexes.base.recorded_reflex_names`); ``body``: a free mount's
    :data:`FREE_COLUMNS` (none on a rail)."""
    reflexes = recorded_reflex_names() if reflexes is None else reflexes
    names = ["t", "x", "z", "pitch"]
    names += [f"{c}_{leg}" for c in PER_LEG_COLUMNS for leg in LEGS]
    names += [f"reflex_{r}_{leg}" for r in reflexes for leg in LEGS]
    return names + list(body)


@dataclass
class Trace:
    """Columns of equal length ``n``; ``legs(name)`` gives the (n, 4) block of a per-leg column."""

    columns: dict[str, np.ndarray]
    meta: dict[str, float] = field(default_factory=dict)
    """Rollout facts the cost needs: ``control_dt``, ``entrainment_s``, ``frequency``,
    ``x_start`` (body x where the rollout started; the first row's x when not recorded), ..."""

    def __post_init__(self) -> None:
        if "x_start" not in self.meta and len(self.columns.get("x", ())):
            self.meta["x_start"] = float(self.columns["x"][0])

    def __len__(self) -> int:
        return len(self.columns["t"])

    def __getitem__(self, name: str) -> np.ndarray:
        return self.columns[name]

    def legs(self, name: str) -> np.ndarray:
        """The (n, 4) array of per-leg column ``name`` (e.g. ``"contact"``, ``"reflex_ltd"``)."""
        return np.stack([self.columns[f"{name}_{leg}"] for leg in LEGS], axis=1)

    def window(self, start_s: float, end_s: float | None = None) -> Trace:
        """Rows with ``start_s <= t < end_s`` (to the end when ``end_s`` is None). Time runs
        forward in a recorded trace, so its window's columns are views of this trace's, not
        copies; a trace whose times do not is masked row by row."""
        t = self.columns["t"]
        if len(t) < 2 or bool(np.all(t[1:] >= t[:-1])):
            first = int(np.searchsorted(t, start_s, side="left"))
            last = len(t) if end_s is None else int(np.searchsorted(t, end_s, side="left"))
            rows: slice | np.ndarray = slice(first, max(first, last))
        else:
            rows = t >= start_s
            if end_s is not None:
                rows &= t < end_s
        return Trace({k: v[rows] for k, v in self.columns.items()}, dict(self.meta))

    def to_csv(self, path: Path) -> None:
        """The columns as CSV, byte for byte what ``pandas.DataFrame.to_csv(index=False,
        float_format="%.6g")`` writes (a float as ``%.6g``, NaN as an empty field, any other
        value as ``str``), in about 60 % of its time and without importing pandas."""
        columns = [_csv_fields(values) for values in self.columns.values()]
        end = os.linesep  # pandas' line end
        with open(path, "w", newline="") as stream:
            stream.write(",".join(_csv_name(name) for name in self.columns) + end)
            for row in zip(*columns, strict=True):
                stream.write(",".join(row) + end)

    @classmethod
    def from_csv(cls, path: Path) -> Trace:
        import pandas as pd

        frame = pd.read_csv(path)
        return cls({name: frame[name].to_numpy() for name in frame.columns})


def _csv_fields(values: np.ndarray) -> list[str]:
    """One column's CSV fields (:meth:`Trace.to_csv`)."""
    values = np.asarray(values)
    if values.dtype.kind == "f":
        return ["" if v != v else f"{v:.6g}" for v in values.tolist()]
    return [str(v) for v in values.tolist()]


def _csv_name(name: str) -> str:
    """A column name as a CSV header field: quoted where it holds a comma, a quote or a line
    break (pandas' minimal quoting)."""
    if any(c in name for c in ',"\r\n'):
        return '"' + name.replace('"', '""') + '"'
    return name
