"""The morti sweeper: Hydra sweep overrides → a search space → ask/tell over batches of jobs.

A morti-lab optimiser proposes each point in the relaxed real space of :mod:`._space`; with
several directions (or ``optimizer=nsga2``) an Optuna sampler proposes in the study itself.
Every trial is recorded in an Optuna study (:mod:`._study`), in memory or in ``storage``, which
makes a sweep resumable. The best point (or the Pareto front) goes to
``optimization_results.yaml`` at the sweep root.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import optuna
from hydra.core.override_parser.overrides_parser import OverridesParser
from hydra.core.plugins import Plugins
from hydra.core.utils import JobReturn
from hydra.plugins.sweeper import Sweeper
from hydra.types import HydraContext, TaskFunction
from hydra.utils import get_method
from hydra_plugins.morti_sweeper._checks import (
    check_options,
    directions_of,
    nsga2_options,
    optimizer_section,
    search_space_of,
)
from hydra_plugins.morti_sweeper._space import SweptKey
from hydra_plugins.morti_sweeper._study import (
    JOB_ATTR,
    check_resumable,
    open_study,
    resume,
    space_description,
)
from omegaconf import DictConfig, ListConfig, OmegaConf
from optuna.trial import TrialState

from morti_lab.optimizers import Optimizer
from morti_lab.optimizers.space import Dimension, SearchSpace

log = logging.getLogger(__name__)
RESULTS_FILE = "optimization_results.yaml"


def finite(value: Any) -> float:
    """``value`` as a finite float, or a ValueError naming it."""
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"the task function must return a number, got {value!r}") from None
    if isinstance(value, bool) or not math.isfinite(number):
        raise ValueError(f"the task function must return a finite number, got {value!r}")
    return number


def job_values(job: JobReturn, n_objectives: int) -> list[float]:
    """The job's ``n_objectives`` return values (one number, or a list or tuple of them);
    raises the job's error or a ValueError."""
    values = job.return_value
    if n_objectives == 1:
        return [finite(values)]
    if not isinstance(values, list | tuple | ListConfig) or len(values) != n_objectives:
        raise ValueError(
            f"the task function must return a list or tuple of {n_objectives} numbers "
            f"(one per hydra.sweeper.direction), got {values!r}"
        )
    return [finite(value) for value in values]


def study_sampler(name: str, options: Any, initial_random: int) -> Callable[[int], Any]:
    """A factory ``seed -> Optuna sampler`` for an optimiser that proposes in the study."""
    if name == "nsga2":
        nsga2 = nsga2_options(options)
        return lambda seed: optuna.samplers.NSGAIISampler(
            population_size=nsga2.population_size,
            mutation_prob=nsga2.mutation_prob,
            crossover_prob=nsga2.crossover_prob,
            swapping_prob=nsga2.swapping_prob,
            seed=seed,
        )
    section = optimizer_section(name, options)
    if name == "random":
        return lambda seed: optuna.samplers.RandomSampler(seed=seed)
    tpe = section.options
    return lambda seed: optuna.samplers.TPESampler(
        n_startup_trials=initial_random,
        n_ei_candidates=tpe.n_ei_candidates,
        multivariate=tpe.multivariate,
        constant_liar=tpe.constant_liar,
        seed=seed,
    )


def extender_sampler(initial_random: int) -> Callable[[int], Any]:
    """The study's sampler beside a morti-lab optimiser: it draws only the parameters that
    ``custom_search_space`` adds (the optimiser's are fixed in each trial)."""
    return lambda seed: optuna.samplers.TPESampler(
        n_startup_trials=initial_random,
        multivariate=False,
        seed=seed,
    )


class MortiSweeperImpl(Sweeper):
    """Ask/tell over batches of Hydra jobs; see :class:`~.config.MortiSweeperConf` for options."""

    def __init__(self, **options: Any) -> None:
        conf = check_options(options)
        self.directions = directions_of(conf.direction)
        self.optimizer_name = conf.optimizer
        self.in_study = len(self.directions) > 1 or conf.optimizer == "nsga2"
        if self.in_study:
            self.optimizer = None
            options = conf.optimizer_options
            self.sampler = study_sampler(conf.optimizer, options, conf.initial_random)
        else:
            self.optimizer = optimizer_section(conf.optimizer, conf.optimizer_options)
            self.sampler = extender_sampler(conf.initial_random)
        self.n_trials = conf.n_trials
        self.n_jobs = conf.n_jobs if conf.batch_size is None else conf.batch_size
        self.seed = conf.seed
        self.initial_random = conf.initial_random
        self.sign = 1.0 if self.directions[0] == "minimize" else -1.0
        self.storage = conf.storage
        self.study_name = conf.study_name
        self.max_failure_rate = conf.max_failure_rate
        self.params = dict(conf.params or {})
        self.custom_search_space = custom = conf.custom_search_space
        self.extend_space = get_method(custom) if custom else None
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
        swept, fixed = search_space_of(self.params, arguments)
        if self.storage is not None and self.study_name is None:
            log.warning(
                "hydra.sweeper.storage without hydra.sweeper.study_name: a new study on every "
                "run; name the study to resume the sweep"
            )
        study = open_study(self.storage, self.study_name, self.directions, self.sampler(self.seed))
        check_resumable(study, self.directions, space_description(swept, self.custom_search_space))
        state = resume(study)
        seed = self.seed
        if state.done:  # a resumed sweep draws new points instead of repeating the first run's
            seed = int(np.random.SeedSequence([self.seed, len(state.done)]).generate_state(1)[0])
            study.sampler = self.sampler(seed)
        optimizer = self._rebuilt_optimizer(swept, study, seed)
        self.job_idx = state.next_job
        n_done, retry = len(state.done), state.retry
        log.info(
            "morti sweeper: %s over %s, study %r, %d of %d trials done",
            self.optimizer_name,
            [s.key for s in swept],
            study.study_name,
            n_done,
            self.n_trials,
        )
        returns: list[Any] = []
        while n_done < self.n_trials:
            n = min(self.n_jobs, self.n_trials - n_done)
            proposals, retry = retry[:n], retry[n:]
            returns += self._run_batch(study, optimizer, swept, fixed, proposals, n)
            n_done += n
        self._save(study, n_done)
        return returns

    def _rebuilt_optimizer(self, swept: list[SweptKey], study: Any, seed: int) -> Optimizer | None:
        """The morti-lab optimiser, told every completed trial of a resumed study."""
        if self.optimizer is None:
            return None
        space = SearchSpace(tuple(Dimension(s.key, s.low, s.high) for s in swept))
        optimizer = self.optimizer.create(space, seed, self.initial_random)
        completed = study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))
        optimizer.tell(
            [{s.key: s.encode(t.params[s.key]) for s in swept} for t in completed],
            [self.sign * t.value for t in completed],
        )
        return optimizer

    def _run_batch(
        self,
        study: Any,
        optimizer: Optimizer | None,
        swept: list[SweptKey],
        fixed: list[str],
        proposals: list[dict[str, Any]],
        n: int,
    ) -> list[Any]:
        """Propose ``n`` trials (``proposals`` first), launch them, tell the study and the
        optimiser; the finished jobs' values. Raises when more jobs failed than
        ``max_failure_rate`` allows."""
        points: list[dict[str, float] | None] = [None] * n
        if optimizer is not None:
            points = [{s.key: s.encode(p[s.key]) for s in swept} for p in proposals]
            if n > len(proposals):
                asked = optimizer.ask(n - len(proposals))
                points += asked
                proposals += [{s.key: s.study_value(p[s.key]) for s in swept} for p in asked]
        fixed_values = {
            o.get_key_element(): o.get_value_element_as_str()
            for o in OverridesParser.create().parse_overrides(fixed)
        }
        trials = [
            self._trial(
                study,
                swept,
                {**fixed_values, JOB_ATTR: self.job_idx + i},
                proposals[i] if i < len(proposals) else None,
            )
            for i in range(n)
        ]
        batch = [self._overrides(trial, swept, fixed) for trial in trials]
        jobs = self.launcher.launch(batch, initial_job_idx=self.job_idx)
        self.job_idx += len(jobs)
        told_points, costs, returns, failures = [], [], [], []
        for trial, point, job in zip(trials, points, jobs, strict=True):
            try:
                values = job_values(job, len(self.directions))
            except Exception as error:  # a failed job is recorded, then left out
                log.warning("job %d %s failed: %s", trial.user_attrs[JOB_ATTR], trial.params, error)
                study.tell(trial, state=TrialState.FAIL)
                failures.append(job)
                continue
            study.tell(trial, values)
            returns.append(values[0] if len(values) == 1 else values)
            if optimizer is not None:
                told_points.append(point)
                costs.append(self.sign * values[0])
        if optimizer is not None:
            optimizer.tell(told_points, costs)
        self._check_failures(failures, len(jobs))
        return returns

    def _trial(
        self,
        study: Any,
        swept: list[SweptKey],
        attrs: dict[str, Any],
        proposal: dict[str, Any] | None,
    ) -> Any:
        """A running trial of the study with ``proposal``'s values (None: the sampler's), then
        the parameters ``custom_search_space`` adds; ``attrs`` become its user attributes."""
        if proposal is not None:
            study.enqueue_trial(proposal, user_attrs=attrs)
        trial = study.ask({s.key: s.distribution() for s in swept})
        if proposal is None:
            for name, value in attrs.items():
                trial.set_user_attr(name, value)
        if self.extend_space is not None:
            self.extend_space(self.config, trial)
        overlap = sorted(trial.params.keys() & attrs.keys())
        if overlap:
            raise ValueError(
                f"{', '.join(overlap)}: both fixed and in the search space (custom_search_space)"
            )
        return trial

    @staticmethod
    def _overrides(trial: Any, swept: Sequence[SweptKey], fixed: list[str]) -> list[str]:
        by_key = {s.key: s for s in swept}
        return [*fixed] + [
            f"{key}={by_key[key].text(value) if key in by_key else value}"
            for key, value in trial.params.items()
        ]

    def _check_failures(self, failures: list[JobReturn], n_jobs: int) -> None:
        if failures and len(failures) / n_jobs > self.max_failure_rate:
            log.error(
                "%d of %d jobs failed (max_failure_rate=%s)",
                len(failures),
                n_jobs,
                self.max_failure_rate,
            )
            job_values(failures[0], len(self.directions))

    def _save(self, study: Any, n_done: int) -> None:
        completed = study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))
        results: dict[str, Any] = {
            "name": "morti",
            "optimizer": self.optimizer_name,
            "study_name": study.study_name,
            "n_trials": n_done,
        }
        if len(self.directions) == 1:
            best = study.best_trial if completed else None
            results["best_params"] = None if best is None else dict(best.params)
            results["best_value"] = None if best is None else best.value
            log.info("best value %s at %s", results["best_value"], results["best_params"])
        else:
            results["best_trials"] = [
                {"job": t.user_attrs[JOB_ATTR], "params": dict(t.params), "values": t.values}
                for t in (study.best_trials if completed else [])
            ]
            log.info("%d trials on the Pareto front", len(results["best_trials"]))
        path = Path(self.config.hydra.sweep.dir) / RESULTS_FILE
        path.parent.mkdir(parents=True, exist_ok=True)
        OmegaConf.save(OmegaConf.create(results), path)
