"""The morti sweeper: Hydra sweep overrides → a morti-lab search space → ask/tell over jobs.

Every swept key becomes one real dimension of a :class:`~morti_lab.optimizers.space.SearchSpace`
(``interval`` as is, ``tag(log, ...)`` in log space, integers and ``choice``/``range`` lists by
flooring a relaxed interval), so every morti-lab optimiser drives any Hydra app that returns a
number. The best point and value are saved to ``optimization_results.yaml`` at the sweep root.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass
from importlib.resources import files
from pathlib import Path
from typing import Any

from hydra.core.override_parser.overrides_parser import OverridesParser
from hydra.core.override_parser.types import Override, Transformer
from hydra.core.plugins import Plugins
from hydra.core.utils import JobReturn
from hydra.plugins.sweeper import Sweeper
from hydra.types import HydraContext, TaskFunction
from omegaconf import DictConfig, OmegaConf

from morti_lab.config import Section, build_plugin_config, load_yaml
from morti_lab.optimizers.space import Dimension, SearchSpace

log = logging.getLogger(__name__)
RESULTS_FILE = "optimization_results.yaml"
DIRECTIONS = ("minimize", "maximize")


@dataclass(frozen=True)
class SweptKey:
    """One swept override: how a coordinate of its real dimension becomes an override value."""

    key: str
    low: float
    high: float
    kind: str
    """``float``, ``int``, ``log_float``, ``log_int`` or ``choice``."""
    choices: tuple[Any, ...] = ()
    """The listed values of a ``choice``/``range`` sweep."""
    choice_texts: tuple[str, ...] = ()
    """The same values as they are written in an override."""
    bounds: tuple[int, int] = (0, 0)
    """An integer interval's own ends (its dimension is widened to give each its share)."""

    def decode(self, coordinate: float) -> tuple[Any, str]:
        """The value for ``coordinate`` and its override text."""
        if self.kind == "choice":
            index = min(int(math.floor(coordinate)), len(self.choices) - 1)
            return self.choices[index], self.choice_texts[index]
        if self.kind in ("float", "log_float"):
            value = math.exp(coordinate) if self.kind == "log_float" else float(coordinate)
            return value, repr(value)
        raw = math.exp(coordinate) if self.kind == "log_int" else coordinate
        value = int(min(max(math.floor(raw), self.bounds[0]), self.bounds[1]))
        return value, str(value)


def swept_key(override: Override) -> SweptKey:
    """The dimension of one sweep override (interval, choice or range)."""
    key = override.get_key_element()
    if not override.is_interval_sweep():
        texts = tuple(override.sweep_string_iterator())
        values = tuple(override.sweep_iterator(transformer=Transformer.encode))
        if not texts:
            raise ValueError(f"{key}: the sweep lists no values")
        return SweptKey(key, 0.0, float(len(texts)), "choice", choices=values, choice_texts=texts)
    interval = override.value()
    start, end = interval.start, interval.end
    log_scale = "log" in interval.tags
    if log_scale and start <= 0:
        raise ValueError(f"{key}: tag(log, interval(a, b)) needs a > 0, got {start}")
    if isinstance(start, int) and isinstance(end, int):
        top = end + 1
        low, high = (math.log(start), math.log(top)) if log_scale else (start, top)
        kind = "log_int" if log_scale else "int"
        return SweptKey(key, float(low), float(high), kind, bounds=(start, end))
    low, high = (math.log(start), math.log(end)) if log_scale else (start, end)
    return SweptKey(key, float(low), float(high), "log_float" if log_scale else "float")


def search_space(lines: Sequence[str]) -> tuple[list[SweptKey], list[str]]:
    """The swept keys and the fixed override lines of ``lines`` (later lines win per key)."""
    by_key: dict[str, Override] = {}
    for override in OverridesParser.create().parse_overrides(list(lines)):
        by_key[override.get_key_element()] = override
    swept = [swept_key(o) for o in by_key.values() if o.is_sweep_override()]
    fixed = [o.input_line for o in by_key.values() if not o.is_sweep_override()]
    return swept, fixed


def job_value(job: JobReturn) -> float:
    """The job's return value as a finite float; raises the job's error or a ValueError."""
    value = job.return_value
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"the task function must return a number, got {value!r}") from None
    if isinstance(value, bool) or not math.isfinite(number):
        raise ValueError(f"the task function must return a finite number, got {value!r}")
    return number


def optimizer_section(name: str, options: Any) -> Section:
    """The optimiser ``name`` with its morti-lab preset's options, ``options`` on top."""
    preset = files("morti_lab.conf").joinpath("optimizer", f"{name}.yaml")
    values = load_yaml(preset) if preset.is_file() else {"name": name}
    values.update(OmegaConf.to_container(options) if OmegaConf.is_config(options) else options)
    return Section(*build_plugin_config("optimizer", values, "hydra.sweeper.optimizer_options"))


class MortiSweeperImpl(Sweeper):
    """Ask/tell over batches of Hydra jobs; see :class:`~.config.MortiSweeperConf` for options."""

    def __init__(
        self,
        optimizer: str,
        optimizer_options: dict[str, Any],
        n_trials: int,
        batch_size: int,
        seed: int,
        initial_random: int,
        direction: str,
        max_failure_rate: float,
        params: dict[str, str] | None,
    ) -> None:
        if direction not in DIRECTIONS:
            raise ValueError(f"hydra.sweeper.direction={direction}: must be one of {DIRECTIONS}")
        if n_trials < 1 or batch_size < 1:
            raise ValueError("hydra.sweeper.n_trials and hydra.sweeper.batch_size must be >= 1")
        if not 0.0 <= max_failure_rate <= 1.0:
            raise ValueError(f"hydra.sweeper.max_failure_rate={max_failure_rate}: not in [0, 1]")
        self.optimizer = optimizer_section(optimizer, optimizer_options)
        self.n_trials = n_trials
        self.batch_size = batch_size
        self.seed = seed
        self.initial_random = initial_random
        self.sign = 1.0 if direction == "minimize" else -1.0
        self.max_failure_rate = max_failure_rate
        self.params = dict(params or {})
        self.job_idx = 0

    def setup(
        self, *, hydra_context: HydraContext, task_function: TaskFunction, config: DictConfig
    ) -> None:
        self.config = config
        self.launcher = Plugins.instance().instantiate_launcher(
            hydra_context=hydra_context, task_function=task_function, config=config
        )
        self.job_idx = 0

    def sweep(self, arguments: list[str]) -> list[Any]:
        lines = [f"{key}={value}" for key, value in self.params.items()] + list(arguments)
        swept, fixed = search_space(lines)
        if not swept:
            raise ValueError(
                "hydra/sweeper=morti needs a search space: a sweep override such as "
                "'x=interval(0,1)' or hydra.sweeper.params"
            )
        space = SearchSpace(tuple(Dimension(s.key, s.low, s.high) for s in swept))
        optimizer = self.optimizer.create(space, self.seed, self.initial_random)
        log.info(
            "morti sweeper: %s over %s, %d trials", self.optimizer.name, space.names, self.n_trials
        )
        trials: list[tuple[float, dict[str, Any]]] = []
        while self.job_idx < self.n_trials:
            points = optimizer.ask(min(self.batch_size, self.n_trials - self.job_idx))
            told_points, costs, finished = self._run_batch(swept, fixed, points)
            optimizer.tell(told_points, costs)
            trials += finished
        best = min(trials, key=lambda trial: self.sign * trial[0], default=None)
        self._save(best)
        return [value for value, _ in trials]

    def _run_batch(
        self, swept: list[SweptKey], fixed: list[str], points: list[dict[str, float]]
    ) -> tuple[list[dict[str, float]], list[float], list[tuple[float, dict[str, Any]]]]:
        """Launch one job per point; the points to tell, their costs, and (value, params) of
        each finished job. Raises when more jobs failed than ``max_failure_rate`` allows."""
        decoded = [{s.key: s.decode(point[s.key]) for s in swept} for point in points]
        batch = [[*fixed, *(f"{k}={text}" for k, (_, text) in d.items())] for d in decoded]
        jobs = self.launcher.launch(batch, initial_job_idx=self.job_idx)
        self.job_idx += len(jobs)
        told_points, costs, finished, failures = [], [], [], []
        for point, chosen, job in zip(points, decoded, jobs, strict=True):
            values = {key: value for key, (value, _) in chosen.items()}
            try:
                value = job_value(job)
            except Exception as error:  # a failed job is reported, then left out
                log.warning("job %s failed: %s", values, error)
                failures.append(job)
                continue
            told_points.append(point)
            costs.append(self.sign * value)
            finished.append((value, values))
        self._check_failures(failures, len(jobs))
        return told_points, costs, finished

    def _check_failures(self, failures: list[JobReturn], n_jobs: int) -> None:
        if failures and len(failures) / n_jobs > self.max_failure_rate:
            log.error(
                "%d of %d jobs failed (max_failure_rate=%s)",
                len(failures), n_jobs, self.max_failure_rate,
            )
            job_value(failures[0])

    def _save(self, best: tuple[float, dict[str, Any]] | None) -> None:
        results: dict[str, Any] = {
            "name": "morti",
            "optimizer": self.optimizer.name,
            "n_trials": self.job_idx,
            "best_params": None if best is None else best[1],
            "best_value": None if best is None else best[0],
        }
        path = Path(self.config.hydra.sweep.dir) / RESULTS_FILE
        path.parent.mkdir(parents=True, exist_ok=True)
        OmegaConf.save(OmegaConf.create(results), path)
        log.info("best value %s at %s (%s)", results["best_value"], results["best_params"], path)
