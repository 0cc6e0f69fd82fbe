"""``executor=serial``: rollouts one after another in the campaign's own process.

No parallelism and no crash isolation (a rollout that kills its process ends the campaign);
the per-rollout time-out works through SIGALRM. Useful for debugging and profiling.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

from morti_lab import registry
from morti_lab.config import defaults_from
from morti_lab.executors.base import Evaluation, Executor, Job, Outcome, run_job


@dataclass(frozen=True)
@defaults_from("executor/serial.yaml")
class SerialOptions:
    """The serial executor has no options: it runs one rollout at a time."""


class SerialExecutor(Executor):
    """Runs each queued job when its outcome is asked for."""

    workers = 1

    def __init__(self, evaluation: Evaluation) -> None:
        super().__init__(evaluation)
        self._queue: deque[Job] = deque()

    def submit(self, job: Job) -> None:
        self._queue.append(job)

    def next_done(self) -> Outcome:
        if not self._queue:
            raise RuntimeError("next_done() with no job submitted")
        return run_job(self.evaluation, self._queue.popleft())

    @property
    def pending(self) -> int:
        return len(self._queue)

    def close(self) -> None:
        self._queue.clear()


@registry.register("executor", "serial", schema=SerialOptions)
def make_serial(options: SerialOptions, evaluation: Evaluation) -> SerialExecutor:
    """One rollout at a time in the campaign's process."""
    return SerialExecutor(evaluation)
