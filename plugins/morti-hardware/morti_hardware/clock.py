"""The fixed-rate loop's clock and deadline accounting.

:class:`Deadlines` keeps a tick every ``period`` on a monotonic clock: :meth:`Deadlines.wait`
returns at the next deadline, counts an overrun when it wakes later than ``tolerance`` after it,
and re-phases after one (no burst of catch-up ticks). Every wake-up time is kept, so the tick
periods' statistics (p50, p99) come from measurements.
"""

from __future__ import annotations

import time
from typing import Protocol

import numpy as np


class Clock(Protocol):
    def now(self) -> float:
        """Seconds on a monotonic clock."""
        ...

    def sleep_until(self, deadline: float) -> None: ...


class WallClock:
    """``time.monotonic``; sleeps, then spins the last ``spin_s`` for a precise wake-up."""

    def __init__(self, spin_s: float = 0.0002) -> None:
        self.spin_s = spin_s
        self._origin = time.monotonic()

    def now(self) -> float:
        return time.monotonic() - self._origin

    def sleep_until(self, deadline: float) -> None:
        rest = deadline - self.now() - self.spin_s
        if rest > 0:
            time.sleep(rest)
        while self.now() < deadline:
            pass


class Deadlines:
    """Deadline accounting of a loop with period ``period`` on ``clock``."""

    def __init__(self, clock: Clock, period: float, tolerance: float) -> None:
        self.clock, self.period, self.tolerance = clock, period, tolerance
        self._wakes = np.zeros(1024)
        self.restart()

    def restart(self) -> None:
        """Start counting now: the first deadline is one period away."""
        now = self.clock.now()
        self.deadline = now + self.period
        self.overruns = 0
        self.worst_late = 0.0
        self._wakes[0] = now
        self._count = 1

    def wait(self) -> float:
        """Return at the deadline; how late (s) the loop woke after it (0 when on time)."""
        clock, deadline = self.clock, self.deadline
        if clock.now() < deadline:
            clock.sleep_until(deadline)
        else:
            clock.sleep_until(clock.now())  # the emulator's world catches up with the clock
        wake = clock.now()
        late = wake - deadline
        if late > self.tolerance:
            self.overruns += 1
            self.worst_late = max(self.worst_late, late)
            self.deadline = wake + self.period
        else:
            self.deadline = deadline + self.period
        if self._count == len(self._wakes):
            self._wakes = np.concatenate([self._wakes, np.zeros(len(self._wakes))])
        self._wakes[self._count] = wake
        self._count += 1
        return max(late, 0.0)

    def tick_periods(self) -> np.ndarray:
        """Seconds between consecutive wake-ups since the restart."""
        return np.diff(self._wakes[: self._count])

    def statistics(self) -> dict[str, float]:
        """Tick period p50, p99 and max (ms), overruns and ticks."""
        periods = self.tick_periods() * 1000.0
        if not len(periods):
            return {"ticks": 0, "overruns": self.overruns}
        return {
            "ticks": int(len(periods)),
            "period_ms": self.period * 1000.0,
            "tick_p50_ms": float(np.percentile(periods, 50)),
            "tick_p99_ms": float(np.percentile(periods, 99)),
            "tick_max_ms": float(periods.max()),
            "overruns": int(self.overruns),
            "worst_late_ms": self.worst_late * 1000.0,
        }
