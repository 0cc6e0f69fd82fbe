"""Executors: how a campaign runs its rollouts (kind ``executor``): serial, process, ray.

Importing this package registers them; Ray is imported only when ``executor=ray`` is built.
"""

from morti_lab.executors import process, ray_executor, serial  # noqa: F401
from morti_lab.executors.base import Evaluation, Executor, Job, Outcome, run_job
from morti_lab.executors.timeout import RolloutTimeout, stepping, times_stepping_only

__all__ = [
    "Evaluation",
    "Executor",
    "Job",
    "Outcome",
    "RolloutTimeout",
    "run_job",
    "stepping",
    "times_stepping_only",
]
