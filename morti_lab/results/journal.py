"""``rollouts.csv``: the append-only journal of a campaign, one row per finished rollout.

A row is written, flushed and fsynced before the optimiser hears of it, so a killed campaign
loses nothing it was told. Opening an existing journal checks its header, drops a torn last
line (a write cut short by a kill) and takes an exclusive lock: one campaign per journal.
Floats are written with ``repr`` and read back bit for bit; missing values are empty cells.
"""

from __future__ import annotations

import csv
import io
import logging
import math
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from morti_lab.results.rollout_result import RolloutResult

try:
    import fcntl
except ImportError:  # not POSIX: no advisory lock
    fcntl = None  # type: ignore[assignment]

log = logging.getLogger(__name__)

JOURNAL_FILE = "rollouts.csv"


def journal_columns(
    params: Sequence[str], terms: Sequence[str], reflexes: Sequence[str]
) -> list[str]:
    """Column names in file order: index, the parameters, cost, ``term_<name>`` (weighted),
    failed, fell_at_s, distance_m, x_body_m, normalized_torque, ``reflex_<name>`` (% of the cycle),
    wall_time_s, worker, failure_reason."""
    return [
        "index",
        *params,
        "cost",
        *(f"term_{t}" for t in terms),
        "failed",
        "fell_at_s",
        "distance_m",
        "x_body_m",
        "normalized_torque",
        *(f"reflex_{r}" for r in reflexes),
        "wall_time_s",
        "worker",
        "failure_reason",
    ]


class JournalError(RuntimeError):
    """A journal that cannot be used: wrong header, duplicate index, locked by another run."""


class Journal:
    """Rows as dicts of typed values (int index, float numbers, bool failed, str worker)."""

    def __init__(self, path: Path, columns: Sequence[str]) -> None:
        self.path = Path(path)
        self.columns = list(columns)
        self._file = self.path.open("a", encoding="utf-8", newline="")
        self._lock()
        self._rows = self._load()
        if self.path.stat().st_size == 0:
            self._write(self.columns)
            _fsync_dir(self.path.parent)

    def __len__(self) -> int:
        return len(self._rows)

    @property
    def rows(self) -> list[dict[str, Any]]:
        return list(self._rows)

    def append(self, row: Mapping[str, Any]) -> dict[str, Any]:
        """Write one row (its ``index`` is the next one) and make it durable."""
        values = {c: row.get(c) for c in self.columns}
        values["index"] = len(self._rows)
        self._write([_cell(values[c]) for c in self.columns])
        self._rows.append(values)
        return values

    def close(self) -> None:
        self._file.close()

    def __enter__(self) -> Journal:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _write(self, cells: Sequence[str]) -> None:
        buffer = io.StringIO()
        csv.writer(buffer, lineterminator="\n").writerow(cells)
        self._file.write(buffer.getvalue())
        self._file.flush()
        os.fsync(self._file.fileno())

    def _lock(self) -> None:
        if fcntl is None:
            return
        try:
            fcntl.flock(self._file.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            self._file.close()
            raise JournalError(f"{self.path} is being written by another campaign") from None

    def _load(self) -> list[dict[str, Any]]:
        _drop_torn_tail(self.path)
        header, rows = _parse_file(self.path)
        if header and header != self.columns:
            raise JournalError(
                f"{self.path} has columns {', '.join(header)}; "
                f"this campaign writes {', '.join(self.columns)}"
            )
        return rows


def read_rows(path: Path) -> list[dict[str, Any]]:
    """The rows of a journal, typed, without locking or repairing it (a torn last line is
    left out); for reading a campaign that may still be running."""
    return _parse_file(Path(path))[1]


def _parse_file(path: Path) -> tuple[list[str], list[dict[str, Any]]]:
    text = path.read_text(encoding="utf-8")
    if not text.endswith("\n"):
        text = text[: text.rfind("\n") + 1]
    lines = list(csv.reader(io.StringIO(text, newline="")))
    if not lines:
        return [], []
    header = lines[0]
    rows = []
    for position, cells in enumerate(lines[1:]):
        if len(cells) != len(header):
            raise JournalError(
                f"{path}: row {position + 1} has {len(cells)} cells, the header {len(header)}"
            )
        row = {c: _value(c, cell) for c, cell in zip(header, cells, strict=True)}
        if row["index"] != position:
            raise JournalError(f"{path}: row {position + 1} has index {row['index']}")
        rows.append(row)
    return header, rows


def outcome_row(
    result: RolloutResult, params: Mapping[str, float], worker: str, wall_time_s: float
) -> dict[str, Any]:
    """The journal row of a finished rollout (``index`` is assigned by :meth:`Journal.append`)."""
    row: dict[str, Any] = dict(params)
    row.update(
        cost=result.cost,
        failed=result.failed,
        fell_at_s=result.fell_at_s,
        distance_m=result.distance_m,
        x_body_m=result.x_body_m,
        normalized_torque=result.normalized_torque,
        wall_time_s=wall_time_s,
        worker=worker,
        failure_reason=result.failure_reason,
    )
    row.update({f"term_{k}": v for k, v in result.terms.items()})
    row.update({f"reflex_{k}": v for k, v in result.reflex_activity.items()})
    return row


_TEXT_COLUMNS = ("worker", "failure_reason")


def _cell(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value) if math.isfinite(value) else ""
    return str(value)


def _value(column: str, cell: str) -> Any:
    if column in _TEXT_COLUMNS:
        return cell or None
    if column == "index":
        return int(cell)
    if column == "failed":
        return cell == "true"
    return float(cell) if cell else None


def _drop_torn_tail(path: Path) -> None:
    """Cut an unterminated last line (a row whose write a kill interrupted)."""
    data = path.read_bytes()
    if not data or data.endswith(b"\n"):
        return
    keep = data.rfind(b"\n") + 1
    log.warning("%s: dropping an incomplete last line (%d bytes)", path, len(data) - keep)
    with path.open("r+b") as file:
        file.truncate(keep)
        file.flush()
        os.fsync(file.fileno())


def _fsync_dir(directory: Path) -> None:
    """Make a new file's directory entry durable (POSIX)."""
    try:
        fd = os.open(directory, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)
