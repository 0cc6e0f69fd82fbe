"""The executor interface (kind ``executor``) and the job every worker runs.

A plugin factory is ``factory(options, evaluation: Evaluation) -> Executor``. ``submit(job)``
queues a rollout, ``next_done()`` blocks until one finishes and returns its :class:`Outcome`;
at most ``workers`` run at once. Every job ends in exactly one outcome: an exception, a
non-finite cost or a time-out inside the rollout gives a failed result with the penalty. An
outcome whose rollout timed out or whose evaluator raised says ``replace_worker``: the process
may hold half-built state, and executors with worker processes start a fresh one.
"""

from __future__ import annotations

import logging
import math
import os
import socket
import sys
import time
from abc import ABC, abstractmethod
from collections.abc import Callable, Iterable
from dataclasses import dataclass, replace
from typing import Any, NoReturn

from morti_lab import registry
from morti_lab.config import RangeError
from morti_lab.executors.timeout import F, RolloutTimeout, stepping_only, time_limit
from morti_lab.registry import did_you_mean
from morti_lab.results.result import RolloutResult

log = logging.getLogger(__name__)

Evaluator = Callable[..., RolloutResult]
"""``evaluate(cfg: dict, params: dict[str, float], seed: int, run_dir=None) -> RolloutResult``."""


@dataclass(frozen=True)
class Evaluation:
    """What every worker calls, with the inputs shared by all jobs (picklable)."""

    evaluator: Evaluator  # a module-level function (workers import it by reference)
    cfg: dict[str, Any]  # the composed run config as plain containers, without ``hydra``
    failure_penalty: float  # cost of a failed rollout (S4)
    timeout_s: float | None = None  # wall-clock limit of one rollout


@dataclass(frozen=True)
class Job:
    """One rollout to run: its proposal number, parameters and seed."""

    key: int
    params: dict[str, float]
    seed: int
    attempt: int = 0  # 1 for the single retry after a worker died


@dataclass
class Outcome:
    """A finished job: the result (failed ones carry the penalty) and where it ran."""

    job: Job
    result: RolloutResult
    worker: str
    wall_time_s: float
    replace_worker: bool = False  # the rollout timed out or its evaluator raised
    started_at: float | None = None  # Unix time the worker started the job (None: lost)


def check_evaluator(name: str) -> None:
    """Raise :class:`RangeError` (key ``evaluator``) unless ``name`` is a registered evaluator
    (nothing is imported)."""
    known = registry.names("evaluator")
    if name not in known:
        raise RangeError("evaluator", name, f"unknown evaluator{did_you_mean(name, known)}; "
                                            f"available: {', '.join(known)}")


def evaluator_of(name: str) -> Evaluator:
    """The registered evaluator ``name``, which an :class:`Evaluation` carries to the workers
    (pickled by reference: a worker imports its module); an evaluator that does not import, or
    is no module-level function, raises ``ValueError`` saying why."""
    try:
        registry.target_of("evaluator", name)  # a module-level function, or ValueError
        return registry.get("evaluator", name).factory
    except ImportError as error:
        raise ValueError(f"cannot import the evaluator {name!r}: {error}") from None


def exclusive_backend(cfg: dict[str, Any]) -> str | None:
    """The name of the run's backend where it is exclusive and real-time (the robot: one
    rollout at a time), else None."""
    from morti_lab import registry

    name = str((cfg.get("backend") or {}).get("name", ""))
    try:
        found = registry.get("backend", name)
    except KeyError:
        return None
    return name if found.extra.get("exclusive_realtime") else None


def exclusive_workers(cfg: dict[str, Any], workers: int | None, default: int) -> int:
    """How many rollouts an executor may run at once: ``workers`` (None: ``default``), one on
    an exclusive backend, where more is a :class:`ConfigError`."""
    backend = exclusive_backend(cfg)
    if backend is None:
        return workers or default
    if workers is not None and workers > 1:
        raise exclusive_error(backend, workers)
    return 1


def exclusive_error(backend: str, workers: int) -> Exception:
    from morti_lab.config import ConfigError

    return ConfigError(
        "executor.workers", workers,
        f"backend={backend} is exclusive and real-time: one rollout at a time "
        "(executor.workers=1 or executor=serial)",
    )


_PREPARE = "__morti_prepare__"


def worker_name() -> str:
    """``host/pid`` of the process running a rollout."""
    return f"{socket.gethostname()}/{os.getpid()}"


def prepares_with(prepare: Callable[[dict[str, Any]], None]) -> Callable[[F], F]:
    """Mark an evaluator whose cached setup ``prepare(cfg)`` builds: a worker process calls it
    when it starts, so imports and model builds overlap the campaign's own start-up instead of
    delaying the worker's first rollout."""

    def mark(function: F) -> F:
        setattr(function, _PREPARE, prepare)
        return function

    return mark


def warm_up(evaluation: Evaluation) -> None:
    """Load the evaluator and run its ``prepare`` (:func:`prepares_with`) in this process. Any
    error is left to the first job, which reports it as that rollout's failure."""
    try:
        prepare = getattr(evaluation.evaluator, _PREPARE, None)
        if prepare is not None:
            prepare(evaluation.cfg)
    except Exception as error:  # the first job reports it
        log.debug("warm-up skipped: %s: %s", type(error).__name__, error)


def run_job(evaluation: Evaluation, job: Job) -> Outcome:
    """Run one rollout in this process; never raises for a rollout failure."""
    started_at = time.time()
    start = time.perf_counter()
    broken = True
    try:
        evaluate = evaluation.evaluator
        with time_limit(evaluation.timeout_s, whole_call=not stepping_only(evaluate)):
            result = evaluate(evaluation.cfg, dict(job.params), job.seed)
        broken = False
        result = _checked(result, job, evaluation.failure_penalty, time.perf_counter() - start)
    except RolloutTimeout:
        reason = f"timed out after {evaluation.timeout_s:g} s"
        result = RolloutResult.failure(
            job.params, evaluation.failure_penalty, reason, wall_time_s=time.perf_counter() - start
        )
    except Exception as error:
        reason = f"{type(error).__name__}: {error}"
        result = RolloutResult.failure(
            job.params, evaluation.failure_penalty, reason, wall_time_s=time.perf_counter() - start
        )
    return Outcome(job, result, worker_name(), time.perf_counter() - start, broken, started_at)


def _checked(result: Any, job: Job, penalty: float, wall_time_s: float) -> RolloutResult:
    if not isinstance(result, RolloutResult):
        reason = f"evaluator returned {type(result).__name__}, not a RolloutResult"
        return RolloutResult.failure(job.params, penalty, reason, wall_time_s=wall_time_s)
    if not math.isfinite(result.cost):
        reason = result.failure_reason or f"non-finite cost {result.cost!r}"
        return replace(result, cost=penalty, failed=True, failure_reason=reason)
    return result


class Executor(ABC):
    """Runs jobs on ``workers`` workers; :meth:`map` is a convenience on top of the queue."""

    workers: int
    queued_ahead: int = 0
    """Jobs a campaign keeps waiting beyond the ``workers`` running ones: a worker that finishes
    starts the next job at once, while the optimiser proposes the one after it."""
    loggers: tuple[str, ...] = ()
    """Loggers outside the package's (or that do not propagate to it) whose records belong in the
    campaign's log: where the executor routes what its workers or its cluster print."""

    def __init__(self, evaluation: Evaluation) -> None:
        self.evaluation = evaluation

    @abstractmethod
    def submit(self, job: Job) -> None:
        """Queue ``job``; it starts as soon as a worker is free."""

    @abstractmethod
    def next_done(self) -> Outcome:
        """Block until a submitted job finishes; raises ``RuntimeError`` if none is pending."""

    @property
    @abstractmethod
    def pending(self) -> int:
        """Jobs submitted and not yet returned by :meth:`next_done`."""

    @abstractmethod
    def close(self) -> None:
        """Stop every worker (running rollouts are abandoned); the executor is unusable after."""

    def map(self, jobs: Iterable[Job]) -> list[Outcome]:
        """Run ``jobs`` and return their outcomes in job order."""
        jobs = list(jobs)
        for job in jobs:
            self.submit(job)
        done = {}
        while len(done) < len(jobs):
            outcome = self.next_done()
            done[outcome.job.key] = outcome
        return [done[job.key] for job in jobs]

    def __enter__(self) -> Executor:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def exit_now(status: int = 0) -> NoReturn:
    """End this process without the interpreter's teardown, which takes a quarter to half a
    second with the optimiser's libraries or the simulator and the compiled code loaded. For a
    process whose work is done and written: log handlers and the output streams are flushed
    first, and nothing else runs (no atexit handlers, no finalisers)."""
    logging.shutdown()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):
            pass
    os._exit(status)
