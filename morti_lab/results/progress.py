"""A one-line campaign progress display on stderr: rollouts done, best cost, failures, time left.

On a terminal the line is redrawn in place; otherwise (a log file, a pipe) a line is printed at
most every ``interval_s`` seconds and at the end. Time left is extrapolated from this run's pace.
"""

from __future__ import annotations

import sys
import time
from typing import TextIO

BAR_WIDTH = 24


class Progress:
    def __init__(
        self, total: int, done: int = 0, stream: TextIO | None = None, interval_s: float = 10.0,
        label: str = "campaign",
    ) -> None:
        self.total = total
        self.label = label
        self.start_done = done
        self.stream = stream or sys.stderr
        self.interval_s = interval_s
        self.started = time.monotonic()
        self._last_print = -float("inf")
        self._interactive = bool(getattr(self.stream, "isatty", lambda: False)())

    def update(self, done: int, best: float | None, failed: int, rejected: int = 0) -> None:
        now = time.monotonic()
        finished = done >= self.total
        if not self._interactive and not finished and now - self._last_print < self.interval_s:
            return
        self._last_print = now
        line = self.line(done, best, failed, now, rejected)
        if self._interactive:
            self.stream.write("\r" + line + "\x1b[K" + ("\n" if finished else ""))
        else:
            self.stream.write(line + "\n")
        self.stream.flush()

    def line(
        self, done: int, best: float | None, failed: int, now: float | None = None,
        rejected: int = 0,
    ) -> str:
        """``campaign  37/150 [######------] best 3.41  failed 2  left 0:41``; with points the
        CPG rejected before a rollout, ``rejected 3`` after ``failed``."""
        now = time.monotonic() if now is None else now
        filled = int(BAR_WIDTH * done / self.total) if self.total else BAR_WIDTH
        bar = "#" * filled + "-" * (BAR_WIDTH - filled)
        best_text = "-" if best is None else f"{best:.4g}"
        return (
            f"{self.label} {done:>{len(str(self.total))}}/{self.total} [{bar}] best {best_text}  "
            f"failed {failed}  {f'rejected {rejected}  ' if rejected else ''}"
            f"left {self._left(done, now)}"
        )

    def _left(self, done: int, now: float) -> str:
        ran = done - self.start_done
        if done >= self.total:
            return "0:00"
        if ran <= 0:
            return "?"
        seconds = int((now - self.started) / ran * (self.total - done))
        return f"{seconds // 60}:{seconds % 60:02d}"
