"""The signals while a campaign runs: SIGTERM stops it as Ctrl-C does, and neither interrupts its
shutdown."""

from __future__ import annotations

import logging
import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

log = logging.getLogger(__name__)


class StopState:
    """Whether the campaign is shutting down (workers stopping, summary being written)."""

    shutting_down = False


@contextmanager
def stop_signals() -> Iterator[StopState]:
    """While rollouts run, SIGTERM acts like Ctrl-C (a clean stop, journal intact); once the
    campaign shuts down, SIGTERM and Ctrl-C are held off so that the shutdown completes."""
    state = StopState()
    if threading.current_thread() is not threading.main_thread():
        yield state
        return

    def interrupt(signum: int, frame: Any) -> None:
        if state.shutting_down:
            log.warning("signal %d during shutdown: finishing the shutdown first", signum)
            return
        raise KeyboardInterrupt

    previous = {sig: signal.signal(sig, interrupt) for sig in (signal.SIGTERM, signal.SIGINT)}
    try:
        yield state
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
