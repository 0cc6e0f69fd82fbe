"""Hydra callbacks of morti-lab (configured under ``hydra.callbacks`` in ``conf/config.yaml``).

:class:`SweepSummary` leaves ``summary.csv`` at the root of every multirun: each job writes its
``job.json`` (number, status, overrides, return value, wall time) when it ends, wherever the
launcher ran it, and the summary is built from the job directories when the multirun ends.
"""

from __future__ import annotations

import json
import logging
import math
import time
from pathlib import Path
from typing import Any

from hydra.core.utils import JobReturn
from hydra.experimental.callback import Callback
from hydra.types import RunMode
from omegaconf import DictConfig, OmegaConf

log = logging.getLogger(__name__)


class SweepSummary(Callback):
    """Writes ``job.json`` per job and ``summary.csv`` at the sweep root of a multirun.

    A failed job also refreshes the summary at once, because Hydra's basic sweeper stops a
    multirun with the job's error and never reaches ``on_multirun_end``; once such a partial
    summary exists every later job refreshes it too.
    """

    def __init__(self, filename: str = "summary.csv") -> None:
        self.filename = filename
        self._job_started = time.perf_counter()

    def on_job_start(self, config: DictConfig, **kwargs: Any) -> None:
        self._job_started = time.perf_counter()

    def on_job_end(self, config: DictConfig, job_return: JobReturn, **kwargs: Any) -> None:
        if not _is_multirun(config) or job_return.hydra_cfg is None:
            return
        from morti_lab.results.summary import JOB_FILE, write_summary

        hydra_cfg = job_return.hydra_cfg.hydra
        job_dir = Path(hydra_cfg.runtime.output_dir)
        value, error = None, None
        try:
            value = job_return.return_value
        except Exception as raised:  # a failed job's return value re-raises its error
            error = _error_line(raised)
        record = {
            "num": int(hydra_cfg.job.num),
            "status": job_return.status.name.lower(),
            "overrides": [str(o) for o in job_return.overrides or []],
            "return_value": _finite_float(value),
            "error": error,
            "wall_time_s": time.perf_counter() - self._job_started,
        }
        (job_dir / JOB_FILE).write_text(json.dumps(record, indent=2) + "\n")
        sweep_dir = Path(hydra_cfg.sweep.dir)
        if error is not None or (sweep_dir / self.filename).exists():
            write_summary(sweep_dir, self.filename)

    def on_multirun_start(self, config: DictConfig, **kwargs: Any) -> None:
        stale = Path(config.hydra.sweep.dir) / self.filename
        stale.unlink(missing_ok=True)

    def on_multirun_end(self, config: DictConfig, **kwargs: Any) -> None:
        from morti_lab.results.summary import write_summary

        written = write_summary(Path(config.hydra.sweep.dir), self.filename)
        if written is not None:
            log.info("sweep summary: %s", written)


def _is_multirun(config: DictConfig) -> bool:
    mode = OmegaConf.select(config, "hydra.mode", default=None)
    return mode == RunMode.MULTIRUN


def _finite_float(value: Any) -> float | None:
    if isinstance(value, bool):
        return None
    try:
        number = float(value)
    except (TypeError, ValueError):
        return None
    return number if math.isfinite(number) else None


def _error_line(error: Any) -> str:
    text = str(error).strip().splitlines()
    return f"{type(error).__name__}: {text[0] if text else ''}"
