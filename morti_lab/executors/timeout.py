"""The per-rollout time-out: a SIGALRM that interrupts a rollout's stepping, never its setup.

:func:`time_limit` opens a job's budget around the evaluator call. An evaluator decorated with
:func:`times_stepping_only` marks its stepping loop with :func:`stepping`: only the time spent
there counts and only there can the alarm interrupt it, so a lazy ``import mujoco`` or a model
build is never cut in half. Any other evaluator is limited as a whole. POSIX main thread only.
"""

from __future__ import annotations

import signal
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any, TypeVar

F = TypeVar("F", bound=Callable[..., Any])

_MARK = "__morti_times_stepping_only__"



class RolloutTimeout(BaseException):
    """Raised inside a rollout when it runs past its time-out (not an ``Exception``, so an
    evaluator's own error handling does not swallow it)."""


class _Budget:
    """The running job's time-out: seconds left, and whether the alarm is armed now."""

    def __init__(self, seconds: float) -> None:
        self.remaining = seconds
        self.armed = False


_BUDGET: _Budget | None = None


def times_stepping_only(function: F) -> F:
    """Mark an evaluator whose time-out covers only its :func:`stepping` sections."""
    setattr(function, _MARK, True)
    return function


def stepping_only(function: Any) -> bool:
    """Whether ``function`` was marked with :func:`times_stepping_only`."""
    return bool(getattr(function, _MARK, False))


def _usable() -> bool:
    return hasattr(signal, "setitimer") and threading.current_thread() is threading.main_thread()


@contextmanager
def time_limit(seconds: float | None, whole_call: bool) -> Iterator[None]:
    """The budget of one job: armed now (``whole_call``) or only inside :func:`stepping`."""
    global _BUDGET
    if not seconds or not _usable():
        yield
        return
    previous = signal.signal(signal.SIGALRM, _expired)
    _BUDGET = _Budget(seconds)
    try:
        if whole_call:
            with _armed(_BUDGET):
                yield
        else:
            yield
    finally:
        _BUDGET = None
        signal.signal(signal.SIGALRM, previous)


@contextmanager
def stepping() -> Iterator[None]:
    """Where the running job's time-out may interrupt it (a no-op outside a limited job)."""
    budget = _BUDGET
    if budget is None or budget.armed:
        yield
        return
    if budget.remaining <= 0:
        raise RolloutTimeout
    with _armed(budget):
        yield


@contextmanager
def _armed(budget: _Budget) -> Iterator[None]:
    start = time.perf_counter()
    budget.armed = True
    signal.setitimer(signal.ITIMER_REAL, budget.remaining)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        budget.armed = False
        budget.remaining -= time.perf_counter() - start


class _Uninterrupted:
    """``with UNINTERRUPTED:`` a time-out that expires inside is raised when the block ends
    (a backend whose step must never be cut, ``exclusive_realtime``, steps inside one)."""

    deferred = False
    pending = False

    def __enter__(self) -> None:
        _Uninterrupted.deferred = True

    def __exit__(self, kind: object, *exc: object) -> None:
        _Uninterrupted.deferred = False
        if _Uninterrupted.pending:
            _Uninterrupted.pending = False
            if kind is None:
                raise RolloutTimeout


UNINTERRUPTED = _Uninterrupted()


def _expired(signum: int, frame: Any) -> None:
    if _Uninterrupted.deferred:
        _Uninterrupted.pending = True
        return
    raise RolloutTimeout
