"""Per-tick recording of a rollout into preallocated arrays, turned into a :class:`Trace`.

One row per control tick in the column order of :func:`morti_lab.results.trace.trace_columns`;
the tick loop stores radians and the trace converts angle columns to degrees once at the end.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from morti_lab.reflexes.base import recorded_reflex_names
from morti_lab.results.trace import Trace, trace_columns

ANGLE_COLUMNS = ("pitch", "hip_des", "hip", "knee_des", "knee")
"""Columns recorded in radians and written in degrees (with a free mount's roll)."""
BODY_ANGLES = ("pitch", "roll")


class Recorder:
    """Stores ``capacity`` ticks of (observation, controller state); ``trace()`` returns them.

    Storage is one preallocated array per column (``columns`` × ``capacity``, each column
    contiguous); a tick writes one entry of each and allocates no array.
    """

    def __init__(self, capacity: int, reflexes: tuple[str, ...] | None = None,
                 body: tuple[str, ...] = ()) -> None:
        self.reflexes = recorded_reflex_names() if reflexes is None else reflexes
        """The reflexes recorded, in column order (None: the built-ins; a run's:
        ``recorded_reflex_names(spec.reflexes)``)."""
        self.body = tuple(body)
        """A free mount's body columns (``FREE_COLUMNS``: y, roll), or none."""
        self.columns = trace_columns(self.reflexes, self.body)
        self.data = np.zeros((len(self.columns), capacity))
        """Column-major storage: ``data[column, tick]``, angles in radians."""
        self.count = np.zeros(1, dtype=np.intp)
        """Ticks recorded (an array, so that compiled code can append)."""
        self._bound: tuple[Any, Any] = (None, None)
        self._sources: tuple[np.ndarray, ...] = ()
        per_leg = len(self.columns) - 4 - len(self.body)
        self._per_leg = self.data[4:4 + per_leg]
        self._body_rows = [self.columns.index(name) for name in self.body]

    def holding(self, capacity: int) -> Recorder:
        """This recorder if it holds ``capacity`` ticks, else an empty one with its columns
        that does (a protocol longer than the run's ticks: the hardware validation's)."""
        if self.data.shape[1] >= capacity:
            return self
        return Recorder(capacity, self.reflexes, self.body)

    def clear(self) -> None:
        self.count[0] = 0

    def __len__(self) -> int:
        return int(self.count[0])

    @property
    def rows(self) -> np.ndarray:
        """The ticks recorded so far, (ticks, columns) in the order of ``columns``: a read-only
        view (angles still in radians), for observers such as the video's overlay."""
        view = self.data[:, : len(self)].T
        view.flags.writeable = False
        return view

    def record(self, obs: Any, controller: Any) -> None:
        """Append one tick: ``obs`` an Observation, ``controller`` with ``phase``, ``hip_des``,
        ``knee_des`` and ``reflex_active`` (arrays over the legs, updated in place)."""
        if self._bound[0] is not obs or self._bound[1] is not controller:
            self._bind(obs, controller)
        data, count = self.data, self.count
        tick = count[0]
        data[0, tick] = obs.time
        data[1, tick] = obs.body_x
        data[2, tick] = obs.body_z
        data[3, tick] = obs.body_pitch
        np.concatenate(self._sources, out=self._per_leg[:, tick])
        if self._body_rows:
            data[self._body_rows[0], tick] = obs.body_y
            data[self._body_rows[1], tick] = obs.body_roll
        count[0] = tick + 1

    def body_rows(self) -> np.ndarray:
        """The rows of the lateral position and the roll in :attr:`data` (-1: not recorded),
        for the compiled loop."""
        rows = [self.columns.index(name) if name in self.columns else -1
                for name in ("y", "roll")]
        return np.array(rows, dtype=np.intp)

    def sources(self, obs: Any, controller: Any) -> tuple[np.ndarray, ...]:
        """The per-leg arrays of a row, in the order of PER_LEG_COLUMNS in
        morti_lab.results.trace, then the reflexes."""
        active = controller.reflex_active
        return (
            controller.phase, obs.contact, controller.hip_des, obs.hip_angle,
            controller.knee_des, obs.knee_angle, obs.hip_torque, obs.knee_torque,
            *[active[name] for name in self.reflexes],
        )

    def _bind(self, obs: Any, controller: Any) -> None:
        """The same objects every tick, so the tuple is built once per (observation,
        controller) pair."""
        self._sources = self.sources(obs, controller)
        self._bound = (obs, controller)

    def trace(self, meta: dict[str, float] | None = None) -> Trace:
        """The recorded ticks as a :class:`Trace` (angles in degrees, phases in radians)."""
        data = self.data[:, : len(self)].copy()  # one copy; the columns are its rows
        columns = {name: data[i] for i, name in enumerate(self.columns)}
        degrees = 180.0 / math.pi
        for name in self.columns:
            if name in BODY_ANGLES or name.rsplit("_", 1)[0] in ANGLE_COLUMNS:
                columns[name] *= degrees
        return Trace(columns, dict(meta or {}))

