"""``executor=ray``: rollouts as Ray tasks, on a local Ray instance or a cluster (``address``).

Ray is an optional extra (``pip install 'morti-lab[ray]'``), imported when the executor is
built. Rollouts run in ``workers`` Ray actors that live for the campaign (each keeps its built
simulator), like the process executor's workers: an actor that dies is replaced and its job
retried once, then recorded as failed; one that overruns the time-out by
``HARD_TIMEOUT_GRACE_S``, or whose rollout timed out or raised outside the rollout, is killed
and replaced. Every node needs morti-lab (and the evaluator's module) installed.
"""

from __future__ import annotations

import logging
import re
import time
from collections import deque
from dataclasses import dataclass, replace
from typing import Any

from morti_lab import registry
from morti_lab.config import RangeError, check_range, defaults_from
from morti_lab.executors.base import (
    Evaluation,
    Executor,
    Job,
    Outcome,
    exclusive_workers,
    run_job,
    warm_up,
)
from morti_lab.executors.process import HARD_TIMEOUT_GRACE_S
from morti_lab.extras import require
from morti_lab.results.result import RolloutResult

log = logging.getLogger(__name__)

RAYLET_LOGGER = "morti_lab.raylet"
"""Where the raylet's messages to the driver go: the run's log only, not the terminal."""
raylet_log = logging.getLogger(RAYLET_LOGGER)
raylet_log.propagate = False
_ANSI = re.compile(r"\x1b\[[0-9;]*m")


@dataclass(frozen=True)
@defaults_from("executor/ray.yaml")
class RayOptions:
    address: str | None  # cluster to join ("auto", "ray://head:10001"); None: start a local one
    workers: int | None  # rollouts in flight (None: the cluster's CPUs / cpus_per_rollout)
    cpus_per_rollout: float  # CPUs Ray reserves for each rollout task
    queued_ahead: int  # proposals waiting beyond the running rollouts (0: none)

    def __post_init__(self) -> None:
        check_range(self, "workers", 1)
        check_range(self, "queued_ahead", 0)
        if self.cpus_per_rollout <= 0:
            raise RangeError("cpus_per_rollout", self.cpus_per_rollout, "must be > 0")


class _RolloutWorker:
    """A Ray actor that runs one rollout at a time and keeps its process's caches. It loads and
    prepares the evaluator as it starts (as a process worker does), so that a job's time-out,
    counted once the actor is up, does not include the imports of a fresh process."""

    def __init__(self, evaluation: Evaluation) -> None:
        warm_up(evaluation)

    def run(self, evaluation: Evaluation, job: Job) -> Outcome:
        return run_job(evaluation, job)


@dataclass
class _Slot:
    actor: Any
    ready: Any  # the actor's ``__ray_ready__`` call: done once it is up and prepared
    ref: Any = None
    job: Job | None = None
    started: float = 0.0


class RayExecutor(Executor):
    """``workers`` Ray actors, one rollout each at a time; the rest wait in a local queue.

    Ray's own warnings go to the ``ray`` logger (the campaign's log), not to the terminal, and
    worker output is not forwarded to the driver; Ray's session directory keeps its raw logs.
    """

    loggers = (RAYLET_LOGGER,)

    def __init__(self, options: RayOptions, evaluation: Evaluation) -> None:
        ray = require("ray", "executor=ray")
        super().__init__(evaluation)
        self._ray = ray
        self._owns_ray = not ray.is_initialized()
        if self._owns_ray:
            local = {"num_cpus": options.workers} if options.address is None else {}
            context = ray.init(
                address=options.address,
                include_dashboard=False,
                logging_level=logging.WARNING,
                log_to_driver=False,
                **local,
            )
            log.info("Ray's own logs: %s", _session_logs(context))
        self._printer = _divert_raylet_messages()
        cpus = ray.cluster_resources().get("CPU", 1.0)
        self.workers = exclusive_workers(
            evaluation.cfg, options.workers, max(1, int(cpus // options.cpus_per_rollout))
        )
        self.queued_ahead = options.queued_ahead
        self._actor_class = ray.remote(num_cpus=options.cpus_per_rollout, max_restarts=0)(
            _RolloutWorker
        )
        self._evaluation_ref = ray.put(evaluation)
        self._queue: deque[Job] = deque()
        self._slots = [self._new_slot() for _ in range(self.workers)]

    def submit(self, job: Job) -> None:
        self._queue.append(job)
        self._dispatch()

    @property
    def pending(self) -> int:
        return len(self._queue) + sum(slot.job is not None for slot in self._slots)

    def _dispatch(self) -> None:
        for slot in self._slots:
            if not self._queue:
                return
            if slot.job is None:
                slot.job = self._queue.popleft()
                slot.ref = slot.actor.run.remote(self._evaluation_ref, slot.job)
                slot.started = time.monotonic()

    def next_done(self) -> Outcome:
        if not self.pending:
            raise RuntimeError("next_done() with no job submitted")
        while True:
            self._dispatch()
            busy = {slot.ref: slot for slot in self._slots if slot.job is not None}
            ready, _ = self._ray.wait(list(busy), num_returns=1, timeout=self._wait_s())
            outcome = self._collect(busy[ready[0]]) if ready else self._overrun()
            if outcome is not None:
                self._dispatch()  # a freed actor starts a queued job at once
                return outcome

    def _wait_s(self) -> float | None:
        if self.evaluation.timeout_s is None:
            return None
        limit = self.evaluation.timeout_s + HARD_TIMEOUT_GRACE_S
        first = min(slot.started for slot in self._slots if slot.job is not None)
        return max(0.0, first + limit - time.monotonic())

    def _collect(self, slot: _Slot) -> Outcome | None:
        """The slot's outcome; ``None`` when its actor died and the job was queued again."""
        job, started = slot.job, slot.started
        try:
            outcome: Outcome = self._ray.get(slot.ref)
        except self._ray.exceptions.RayActorError as error:
            self._replace(slot)
            if job.attempt == 0:
                log.warning("Ray worker died in job %d; retrying it once", job.key)
                self._queue.appendleft(replace(job, attempt=1))
                return None
            reason = f"Ray worker died twice ({type(error).__name__})"
        except self._ray.exceptions.RayError as error:
            self._replace(slot)
            reason = f"Ray task failed: {type(error).__name__}"
        else:
            if outcome.replace_worker:
                log.info("job %d left its Ray worker unusable; starting another", job.key)
                self._replace(slot)
            else:
                slot.job = slot.ref = None
            return outcome
        log.warning("job %d: %s", job.key, reason)
        return self._failed(job, reason, started)

    def _overrun(self) -> Outcome | None:
        """A failed outcome for a job past its time-out and grace; the clock of a job starts
        once its actor is up and has prepared the evaluator (starting one on a busy cluster
        can take a while)."""
        limit = self.evaluation.timeout_s + HARD_TIMEOUT_GRACE_S
        for slot in self._slots:
            if slot.job is None:
                continue
            if slot.ready is not None:
                if not self._ray.wait([slot.ready], timeout=0)[0]:
                    slot.started = time.monotonic()
                    continue
                slot.ready = None
            if time.monotonic() - slot.started > limit:
                job, started = slot.job, slot.started
                log.warning("job %d overran its time-out; killing its Ray worker", job.key)
                self._replace(slot)
                reason = f"timed out after {self.evaluation.timeout_s:g} s (worker killed)"
                return self._failed(job, reason, started)
        return None

    def _failed(self, job: Job, reason: str, started: float) -> Outcome:
        result = RolloutResult.failure(job.params, self.evaluation.failure_penalty, reason)
        return Outcome(job, result, "lost", time.monotonic() - started)

    def _new_slot(self) -> _Slot:
        actor = self._actor_class.remote(self._evaluation_ref)
        return _Slot(actor, actor.__ray_ready__.remote())

    def _replace(self, slot: _Slot) -> None:
        self._ray.kill(slot.actor, no_restart=True)
        fresh = self._new_slot()
        slot.actor, slot.ready, slot.ref, slot.job = fresh.actor, fresh.ready, None, None

    def close(self) -> None:
        for slot in self._slots:
            self._ray.kill(slot.actor, no_restart=True)
        self._slots.clear()
        self._queue.clear()
        if self._owns_ray:
            self._ray.shutdown()
        _restore_raylet_messages(self._printer)


def _divert_raylet_messages() -> Any:
    """Send the messages Ray's driver prints for the raylet ("(raylet) A worker died ...",
    coloured) to :data:`RAYLET_LOGGER` instead; returns what to restore. Ray has no public
    hook for this, so a Ray without the private function prints as before."""
    try:
        from ray._private import worker
    except ImportError:
        return None
    original = getattr(worker, "print_to_stdstream", None)
    if original is None:
        return None

    def to_log(data: dict[str, Any], ignore_prefix: bool) -> None:
        for line in data.get("lines", []):
            raylet_log.warning("(%s) %s", data.get("pid", "ray"), _ANSI.sub("", str(line)))

    worker.print_to_stdstream = to_log
    return original


def _restore_raylet_messages(original: Any) -> None:
    if original is not None:
        from ray._private import worker

        worker.print_to_stdstream = original


def _session_logs(context: Any) -> str:
    """Where the Ray session ``ray.init`` returned writes the raylet's and workers' logs."""
    info = getattr(context, "address_info", None) or {}
    session = info.get("session_dir") if isinstance(info, dict) else None
    return f"{session}/logs" if session else "the Ray session directory"


@registry.register("executor", "ray", schema=RayOptions)
def make_ray(options: RayOptions, evaluation: Evaluation) -> RayExecutor:
    """Ray tasks on a local instance or a cluster."""
    return RayExecutor(options, evaluation)
