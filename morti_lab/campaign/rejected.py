"""``rejected.csv``: the proposals rejected before a rollout was spent on them."""

from __future__ import annotations

import csv
import io
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from morti_lab.campaign.safety import ENVELOPE_REASON
from morti_lab.config import FileError


class RejectedPoints:
    """``rejected.csv``: the proposals rejected before their rollout, one row each (the search
    space's parameters and the reason: the CPG's, or the fall envelope's, which starts with
    ``safety envelope``), appended and fsynced as they come. A resume tells them to the optimiser
    again at the failure penalty; a torn last row (a kill) is left out."""

    def __init__(self, path: Path, names: Sequence[str]) -> None:
        self.path = path
        self.names = list(names)
        self._reasons: list[str] = []
        self._rows = self._read()
        self._file: Any = None

    def __len__(self) -> int:
        return len(self._rows)

    def points(self) -> list[dict[str, float]]:
        return [dict(point) for point in self._rows]

    def envelope_rejections(self) -> int:
        """How many rows the fall envelope rejected."""
        return sum(reason.startswith(ENVELOPE_REASON) for reason in self._reasons)

    def append(self, point: dict[str, float], reason: str) -> None:
        if self._file is None:
            new = not self.path.exists() or self.path.stat().st_size == 0
            self._file = self.path.open("a", encoding="utf-8", newline="")
            if new:
                csv.writer(self._file, lineterminator="\n").writerow([*self.names, "reason"])
        cells = [repr(float(point[n])) for n in self.names]
        csv.writer(self._file, lineterminator="\n").writerow([*cells, reason])
        self._file.flush()
        os.fsync(self._file.fileno())
        self._rows.append({n: float(point[n]) for n in self.names})
        self._reasons.append(reason)

    def close(self) -> None:
        if self._file is not None:
            self._file.close()
            self._file = None

    def _read(self) -> list[dict[str, float]]:
        if not self.path.is_file():
            return []
        text = self.path.read_text(encoding="utf-8")
        complete = text if text.endswith("\n") else text[: text.rfind("\n") + 1]
        rows = []
        for line_number, row in enumerate(csv.DictReader(io.StringIO(complete)), start=2):
            try:
                rows.append({n: float(row[n]) for n in self.names})
                self._reasons.append(str(row.get("reason") or ""))
            except (KeyError, TypeError, ValueError):
                raise FileError(
                    self.path, f"line {line_number} is not a point of {', '.join(self.names)}"
                ) from None
        return rows
