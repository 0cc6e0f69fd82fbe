"""``rollouts.csv``: the append-only journal of a campaign, one row per finished rollout.

A row is written, flushed and fsynced before the optimiser hears of it, so a killed campaign
loses nothing it was told. Opening an existing journal checks its header (by column name, not
order), keeps a last row that lacks only its newline, drops a torn one (a write cut short by a
kill) and takes an exclusive lock: one campaign per journal. Floats are written with ``repr``
and read back bit for bit; missing values are empty cells. A damaged journal raises
:class:`JournalError` naming the file, the line and the column.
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

from morti_lab.config import FileError
from morti_lab.results.result import RolloutResult

try:
    import fcntl
except ImportError:  # not POSIX: no advisory lock
    fcntl = None  # type: ignore[assignment]

log = logging.getLogger(__name__)

JOURNAL_FILE = "rollouts.csv"


OPTIONAL_COLUMNS = ("started_at",)
"""Columns a journal written before they existed may lack (its rows keep going without them)."""

RECOVERY_COLUMNS = ("phase_relock_s", "footfall_relock_s", "relocked", "reflex_after_total")
"""Recovery metrics a perturbed campaign journals (``recovery_<name>``; relocked as 1/0)."""


def journal_columns(
    params: Sequence[str], terms: Sequence[str], reflexes: Sequence[str], recovery: bool = False
) -> list[str]:
    """Column names in file order: index, the parameters, cost, ``term_<name>`` (weighted),
    failed, fell_at_s, distance_m, x_body_m, normalized_torque, ``reflex_<name>`` (% of the cycle),
    with ``recovery`` the ``recovery_<name>`` of :data:`RECOVERY_COLUMNS`, started_at,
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
        *(f"recovery_{name}" for name in (RECOVERY_COLUMNS if recovery else ())),
        "started_at",
        "wall_time_s",
        "worker",
        "failure_reason",
    ]


class JournalError(FileError):
    """A journal that cannot be used: damaged, of other columns, locked by another run."""


class Journal:
    """Rows as dicts of typed values (int index, float numbers, bool failed, str worker)."""

    def __init__(self, path: Path, columns: Sequence[str]) -> None:
        self.path = Path(path)
        self.columns = list(columns)
        existed = self.path.exists()
        self._file = self.path.open("a", encoding="utf-8", newline="")
        try:
            self._lock()
            self._rows = self._load(existed)
        except BaseException:
            self._file.close()
            raise
        if self.path.stat().st_size == 0:
            self._write(self.columns)
            _fsync_dir(self.path.parent)

    def __len__(self) -> int:
        return len(self._rows)

    @property
    def rows(self) -> list[dict[str, Any]]:
        return list(self._rows)

    def rows_on_disk(self) -> int:
        """How many rows the file holds now (one more than ``len`` while an append is cut
        short between its write and its bookkeeping)."""
        return len(read_rows(self.path))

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
            raise JournalError(self.path, "is being written by another campaign") from None

    def _load(self, existed: bool) -> list[dict[str, Any]]:
        header, rows = _parse_file(self.path, self.columns)
        if existed and not header:
            raise JournalError(
                self.path, "is empty (not even a header); remove it to start the campaign anew"
            )
        if header:
            self.columns = header  # appends follow the file's column order
        if _repair_tail(self.path):
            rows = _parse_file(self.path)[1]
        return rows


def read_rows(path: Path) -> list[dict[str, Any]]:
    """The rows of a journal, typed, without locking or repairing it (a last line without its
    newline is left out); for reading a campaign that may still be running."""
    return _parse_file(Path(path))[1]


def checked_rows(path: Path, columns: Sequence[str]) -> list[dict[str, Any]]:
    """The rows of the journal at ``path``; :class:`JournalError` unless it has a header of
    ``columns`` (in any order) and every row parses. Reads only: for checks before a campaign
    opens it."""
    path = Path(path)
    header, rows = _parse_file(path, columns, complete_tail=True)
    if not header:
        raise JournalError(
            path, "is empty (not even a header); remove it to start the campaign anew"
        )
    return rows


def _check_header(path: Path, header: list[str], columns: list[str]) -> None:
    """Raise :class:`JournalError` unless ``header`` holds exactly ``columns``, in any order."""
    extra = [c for c in header if c not in columns]
    missing = [c for c in columns if c not in header and c not in OPTIONAL_COLUMNS]
    twice = sorted({c for c in header if header.count(c) > 1})
    problems = [
        f"column{'s' * (len(extra) > 1)} {', '.join(extra)} not written by this campaign"
        if extra
        else "",
        f"no column {', '.join(missing)}" if missing else "",
        f"column {', '.join(twice)} twice" if twice else "",
    ]
    problems = [p for p in problems if p]
    if problems:
        raise JournalError(
            path, "; ".join(problems) + " (the header does not match the campaign's config)", 1
        )


def _parse_file(
    path: Path, columns: Sequence[str] | None = None, complete_tail: bool = False
) -> tuple[list[str], list[dict[str, Any]]]:
    """The header and the typed rows; with ``columns``, the header is checked against them
    before any row (a wrong header is the first thing to report). A last line without its
    newline is left out, or read where ``complete_tail`` and it is a whole row."""
    text = path.read_text(encoding="utf-8")
    if not text.endswith("\n"):
        keep = text.rfind("\n") + 1
        whole = complete_tail and keep > 0 and _complete(text[:keep].encode(), text[keep:].encode())
        text = text + "\n" if whole else text[:keep]
    reader = csv.reader(io.StringIO(text, newline=""))
    header = next(reader, [])
    if header:
        _check_header_shape(path, header)
        if columns is not None:
            _check_header(path, header, list(columns))
    rows = []
    for cells in reader:
        row = _parse_row(path, header, cells, reader.line_num)
        if row["index"] != len(rows):
            raise JournalError(
                path, f"index {row['index']}, expected {len(rows)}", reader.line_num, "index"
            )
        rows.append(row)
    return header, rows


def _check_header_shape(path: Path, header: list[str]) -> None:
    if header[0] != "index":
        raise JournalError(
            path, f"is not a header (it should start with 'index,'): {','.join(header)[:60]}", 1
        )


def _parse_row(path: Path, header: list[str], cells: list[str], line: int) -> dict[str, Any]:
    if len(cells) != len(header):
        raise JournalError(path, f"{len(cells)} cells, the header has {len(header)}", line)
    row = {}
    for column, cell in zip(header, cells, strict=True):
        try:
            row[column] = _value(column, cell)
        except ValueError:
            raise JournalError(
                path, f"{cell!r} is not {_KINDS.get(column, 'a number')}", line, column
            ) from None
    return row


def outcome_row(
    result: RolloutResult,
    params: Mapping[str, float],
    worker: str,
    wall_time_s: float,
    started_at: float | None = None,
) -> dict[str, Any]:
    """The journal row of a finished rollout (``index`` is assigned by :meth:`Journal.append`);
    ``started_at``: Unix time its worker started it (None where unknown: a lost worker)."""
    row: dict[str, Any] = {**dict(params), **result.row(), "started_at": started_at,
                           "wall_time_s": wall_time_s, "worker": worker}
    row.update({
        f"recovery_{name}": float(value) if isinstance(value, bool) else value
        for name, value in result.recovery.items() if name in RECOVERY_COLUMNS
    })
    return row


_TEXT_COLUMNS = ("worker", "failure_reason")
_KINDS = {"index": "a row number", "failed": "true or false"}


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
        if cell not in ("true", "false"):
            raise ValueError(cell)
        return cell == "true"
    return float(cell) if cell else None


def _repair_tail(path: Path) -> bool:
    """Finish a last line that lacks only its newline (the row is complete: keep it, and say
    so); cut one that does not parse (a row whose write a kill interrupted)."""
    data = path.read_bytes()
    if not data or data.endswith(b"\n"):
        return False
    keep = data.rfind(b"\n") + 1
    if keep and _complete(data[:keep], data[keep:]):
        log.warning("%s: the last row lacks its newline; keeping it", path)
        with path.open("ab") as file:
            file.write(b"\n")
            file.flush()
            os.fsync(file.fileno())
        return True
    log.warning("%s: dropping an incomplete last line (%d bytes)", path, len(data) - keep)
    with path.open("r+b") as file:
        file.truncate(keep)
        file.flush()
        os.fsync(file.fileno())
    return False


def _complete(head: bytes, last: bytes) -> bool:
    """Whether ``last`` is a whole row under the header that starts ``head``."""
    try:
        header = next(csv.reader(io.StringIO(head.decode("utf-8"), newline="")))
        lines = list(csv.reader(io.StringIO(last.decode("utf-8"), newline="")))
        if len(lines) != 1 or len(lines[0]) != len(header):
            return False
        for column, cell in zip(header, lines[0], strict=True):
            _value(column, cell)
    except (ValueError, StopIteration, csv.Error):
        return False
    return True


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
