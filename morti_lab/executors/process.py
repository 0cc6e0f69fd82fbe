"""``executor=process``: a pool of local worker processes, one rollout each at a time.

Workers are started with ``spawn`` (or ``forkserver``) and live for the whole campaign, so the
rollout's per-process caches (the built simulator) are reused. A worker that dies mid-rollout
(``os._exit``, a segfault) is replaced and its job retried once, then recorded as failed; one
that overruns the time-out by ``HARD_TIMEOUT_GRACE_S`` (stuck in C code) is killed and replaced,
and so is one whose rollout timed out or whose evaluator raised (it may hold half-built state).
"""

from __future__ import annotations

import logging
import multiprocessing
import os
import signal
import time
from collections import deque
from dataclasses import dataclass, replace
from multiprocessing.connection import Connection, wait
from typing import Any

from morti_lab import registry
from morti_lab.config import check_choice, check_range, defaults_from
from morti_lab.executors.base import (
    Evaluation,
    Executor,
    Job,
    Outcome,
    exclusive_workers,
    exit_now,
    run_job,
    warm_up,
)
from morti_lab.results.result import RolloutResult

log = logging.getLogger(__name__)

HARD_TIMEOUT_GRACE_S = 5.0
"""How long past ``timeout_s`` a worker may stay silent before it is killed."""


def available_cpus() -> int:
    """CPUs this process may run on (the affinity mask where the OS has one)."""
    if hasattr(os, "sched_getaffinity"):
        return len(os.sched_getaffinity(0))
    return os.cpu_count() or 1


@dataclass(frozen=True)
@defaults_from("executor/process.yaml")
class ProcessOptions:
    workers: int | None  # worker processes (None: the CPUs this process may use)
    start_method: str  # how workers start: spawn or forkserver
    queued_ahead: int  # proposals waiting beyond the running rollouts (0: none)
    worker_nice: int  # niceness added to each worker process (0: as the campaign's)

    def __post_init__(self) -> None:
        check_range(self, "workers", 1)
        check_range(self, "queued_ahead", 0)
        check_range(self, "worker_nice", 0, 19)
        check_choice(self, "start_method", ("spawn", "forkserver"))


def _worker_main(connection: Connection, evaluation: Evaluation, nice: int = 0) -> None:
    """Worker loop: receive a job, send its outcome; stop on ``None`` or a closed pipe.

    Ctrl-C is left to the campaign, which terminates the workers itself (a backend that turns
    it into an e-stop while armed, the robot's, ends its rollout and the worker quietly).
    ``nice`` is added to the process's niceness first, so that on a machine with as many workers
    as cores the campaign's proposals, which the workers wait for, are not slowed by the
    rollouts.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if nice and hasattr(os, "nice"):
        os.nice(nice)
    warm_up(evaluation)
    while True:
        try:
            job = connection.recv()
        except (EOFError, OSError):
            break
        if job is None:
            break
        try:
            outcome = run_job(evaluation, job)
        except KeyboardInterrupt:  # an e-stop of the robot's backend: the campaign stops too
            break
        connection.send(outcome)
    exit_now()  # the worker holds nothing to save, and its outcomes have been sent


@dataclass
class _Worker:
    process: Any
    connection: Connection
    job: Job | None = None
    started: float = 0.0


class ProcessExecutor(Executor):
    """Local worker processes fed over pipes; the campaign's process schedules them."""

    def __init__(self, options: ProcessOptions, evaluation: Evaluation) -> None:
        super().__init__(evaluation)
        self.workers = exclusive_workers(evaluation.cfg, options.workers, available_cpus())
        self.queued_ahead = options.queued_ahead
        self._nice = options.worker_nice
        self._context = multiprocessing.get_context(options.start_method)
        self._queue: deque[Job] = deque()
        self._done: deque[Outcome] = deque()
        self._pool = [self._start_worker() for _ in range(self.workers)]

    def _start_worker(self) -> _Worker:
        parent, child = self._context.Pipe()
        process = self._context.Process(
            target=_worker_main,
            args=(child, self.evaluation, self._nice),
            daemon=True,
            name="morti-lab-worker",
        )
        process.start()
        child.close()
        return _Worker(process, parent)

    def submit(self, job: Job) -> None:
        self._queue.append(job)
        self._dispatch()

    @property
    def pending(self) -> int:
        return len(self._queue) + len(self._done) + sum(w.job is not None for w in self._pool)

    def next_done(self) -> Outcome:
        if not self.pending:
            raise RuntimeError("next_done() with no job submitted")
        while not self._done:
            self._dispatch()
            busy = [w for w in self._pool if w.job is not None]
            ready = wait(
                [w.connection for w in busy] + [w.process.sentinel for w in busy],
                self._wait_s(busy),
            )
            for worker in busy:
                self._collect(worker, ready)
        self._dispatch()  # a freed worker starts a queued job before the caller proposes more
        return self._done.popleft()

    def _dispatch(self) -> None:
        for worker in self._pool:
            if not self._queue:
                return
            if worker.job is None:
                job = self._queue.popleft()
                try:
                    worker.connection.send(job)
                except OSError:
                    log.warning("idle worker %d is gone; starting another", worker.process.pid)
                    self._replace(worker)
                    worker.connection.send(job)
                worker.job, worker.started = job, time.monotonic()

    def _wait_s(self, busy: list[_Worker]) -> float | None:
        if self.evaluation.timeout_s is None:
            return None
        limit = self.evaluation.timeout_s + HARD_TIMEOUT_GRACE_S
        return max(0.0, min(w.started + limit for w in busy) - time.monotonic())

    def _collect(self, worker: _Worker, ready: list[Any]) -> None:
        """Take ``worker``'s outcome if it sent one; handle its death or its overrun."""
        if worker.connection in ready or worker.process.sentinel in ready:
            try:
                outcome = worker.connection.recv()
            except (EOFError, OSError):
                self._died(worker)
                return
            self._done.append(outcome)
            worker.job = None
            if outcome.replace_worker:
                log.info("job %d left its worker unusable; starting another", outcome.job.key)
                self._replace(worker)
            return
        limit = self.evaluation.timeout_s
        if limit is not None and time.monotonic() - worker.started > limit + HARD_TIMEOUT_GRACE_S:
            job = worker.job
            log.warning(
                "job %d overran its %g s time-out; killing worker %d",
                job.key,
                limit,
                worker.process.pid,
            )
            self._replace(worker)
            reason = f"timed out after {limit:g} s (worker killed)"
            self._done.append(self._failed(job, reason))

    def _died(self, worker: _Worker) -> None:
        job = worker.job
        worker.process.join(1.0)
        code = worker.process.exitcode
        self._replace(worker)
        if job.attempt == 0:
            log.warning("worker died (exit code %s) in job %d; retrying it once", code, job.key)
            self._queue.appendleft(replace(job, attempt=1))
        else:
            log.warning(
                "worker died again (exit code %s) in job %d; recording a failure", code, job.key
            )
            self._done.append(self._failed(job, f"worker process died twice (exit code {code})"))

    def _failed(self, job: Job, reason: str) -> Outcome:
        result = RolloutResult.failure(job.params, self.evaluation.failure_penalty, reason)
        return Outcome(job, result, "lost", 0.0)

    def _replace(self, worker: _Worker) -> None:
        _stop(worker, terminate=True)
        fresh = self._start_worker()
        worker.process, worker.connection, worker.job = fresh.process, fresh.connection, None

    def close(self) -> None:
        for worker in self._pool:  # all are asked first, so that they exit side by side
            _ask_to_stop(worker, terminate=worker.job is not None)
        for worker in self._pool:
            _reap(worker)
        self._queue.clear()


def _stop(worker: _Worker, terminate: bool) -> None:
    """Ask an idle worker to exit, terminate a busy one; kill it if it lingers."""
    _ask_to_stop(worker, terminate)
    _reap(worker)


def _ask_to_stop(worker: _Worker, terminate: bool) -> None:
    try:
        if terminate:
            worker.process.terminate()
        else:
            worker.connection.send(None)
    except (OSError, ValueError):
        pass


def _reap(worker: _Worker) -> None:
    """Wait for an asked worker's exit; kill it if it lingers."""
    worker.process.join(2.0)
    if worker.process.is_alive():
        worker.process.kill()
        worker.process.join(1.0)
    worker.connection.close()


@registry.register("executor", "process", schema=ProcessOptions)
def make_process(options: ProcessOptions, evaluation: Evaluation) -> ProcessExecutor:
    """Local worker processes (default: one per CPU)."""
    return ProcessExecutor(options, evaluation)
