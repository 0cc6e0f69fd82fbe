"""Executors: how a campaign runs its rollouts (kind ``executor``): serial, process, ray.

Each module is imported when its executor is first looked up in the registry; Ray is imported only
when ``executor=ray`` is built.
"""

from morti_lab.executors.base import Evaluation, Executor, Job, Outcome, prepares_with, run_job
from morti_lab.executors.timeout import RolloutTimeout, stepping, times_stepping_only

__all__ = [
    "Evaluation",
    "Executor",
    "Job",
    "Outcome",
    "RolloutTimeout",
    "prepares_with",
    "run_job",
    "stepping",
    "times_stepping_only",
]
