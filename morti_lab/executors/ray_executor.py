"""``executor=ray``: rollouts as Ray tasks, on a local Ray instance or a cluster (``address``).

Ray is an optional extra (``pip install 'morti-lab[ray]'``), imported when the executor is
built. A task whose worker process dies is retried once by Ray (``max_retries=1``), then
recorded as failed; a task that overruns its time-out is cancelled. Every node needs
morti-lab (and the evaluator's module) installed.
"""

from __future__ import annotations

import logging
import time
from collections import deque
from dataclasses import dataclass
from typing import Any

from morti_lab import registry
from morti_lab.config import RangeError, check_range
from morti_lab.executors.base import Evaluation, Executor, Job, Outcome, failed_result, run_job
from morti_lab.executors.process import HARD_TIMEOUT_GRACE_S

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class RayOptions:
    address: str | None = (
        None  # cluster to join ("auto", "ray://head:10001"); None: start a local one
    )
    workers: int | None = None  # rollouts in flight (None: the cluster's CPUs / cpus_per_rollout)
    cpus_per_rollout: float = 1.0  # CPUs Ray reserves for each rollout task

    def __post_init__(self) -> None:
        check_range(self, "workers", 1)
        if self.cpus_per_rollout <= 0:
            raise RangeError("cpus_per_rollout", self.cpus_per_rollout, "must be > 0")


class RayExecutor(Executor):
    """Keeps at most ``workers`` Ray tasks in flight; the rest wait in a local queue."""

    def __init__(self, options: RayOptions, evaluation: Evaluation) -> None:
        try:
            import ray
        except ImportError:
            raise RuntimeError("executor=ray needs Ray: pip install 'morti-lab[ray]'") from None
        super().__init__(evaluation)
        self._ray = ray
        self._owns_ray = not ray.is_initialized()
        if self._owns_ray:
            local = {"num_cpus": options.workers} if options.address is None else {}
            ray.init(
                address=options.address,
                include_dashboard=False,
                logging_level=logging.WARNING,
                **local,
            )
        cpus = ray.cluster_resources().get("CPU", 1.0)
        self.workers = options.workers or max(1, int(cpus // options.cpus_per_rollout))
        self._remote = ray.remote(num_cpus=options.cpus_per_rollout, max_retries=1)(run_job)
        self._evaluation_ref = ray.put(evaluation)
        self._queue: deque[Job] = deque()
        self._running: dict[Any, tuple[Job, float]] = {}

    def submit(self, job: Job) -> None:
        self._queue.append(job)
        self._dispatch()

    @property
    def pending(self) -> int:
        return len(self._queue) + len(self._running)

    def _dispatch(self) -> None:
        while self._queue and len(self._running) < self.workers:
            job = self._queue.popleft()
            self._running[self._remote.remote(self._evaluation_ref, job)] = (job, time.monotonic())

    def next_done(self) -> Outcome:
        if not self.pending:
            raise RuntimeError("next_done() with no job submitted")
        while True:
            self._dispatch()
            ready, _ = self._ray.wait(list(self._running), num_returns=1, timeout=self._wait_s())
            if ready:
                return self._collect(ready[0])
            overrun = self._overrun()
            if overrun is not None:
                return overrun

    def _wait_s(self) -> float | None:
        if self.evaluation.timeout_s is None:
            return None
        limit = self.evaluation.timeout_s + HARD_TIMEOUT_GRACE_S
        first = min(started for _, started in self._running.values())
        return max(0.0, first + limit - time.monotonic())

    def _collect(self, ref: Any) -> Outcome:
        job, started = self._running.pop(ref)
        try:
            return self._ray.get(ref)
        except self._ray.exceptions.RayError as error:
            reason = f"Ray task failed after one retry: {type(error).__name__}"
            log.warning("job %d: %s", job.key, reason)
            result = failed_result(job.params, self.evaluation.failure_penalty, reason, 0.0)
            return Outcome(job, result, "lost", time.monotonic() - started)

    def _overrun(self) -> Outcome | None:
        limit = self.evaluation.timeout_s + HARD_TIMEOUT_GRACE_S
        for ref, (job, started) in list(self._running.items()):
            if time.monotonic() - started > limit:
                self._ray.cancel(ref, force=True)
                del self._running[ref]
                reason = f"timed out after {self.evaluation.timeout_s:g} s (task cancelled)"
                result = failed_result(job.params, self.evaluation.failure_penalty, reason, 0.0)
                return Outcome(job, result, "lost", time.monotonic() - started)
        return None

    def close(self) -> None:
        for ref in self._running:
            self._ray.cancel(ref, force=True)
        self._running.clear()
        self._queue.clear()
        if self._owns_ray:
            self._ray.shutdown()


@registry.register("executor", "ray", schema=RayOptions)
def make_ray(options: RayOptions, evaluation: Evaluation) -> RayExecutor:
    """Ray tasks on a local instance or a cluster."""
    return RayExecutor(options, evaluation)
