"""``optimizer=tpe|cmaes|gp|nsga2``: Optuna samplers behind the ask/tell interface.

Each proposal is an Optuna trial asked with the search space as fixed float distributions;
telling a proposed point completes its trial, telling an unknown one (a journal row) adds a
finished trial. The first ``initial_random`` trials are sampled independently at random.
``gp`` (Optuna's GPSampler) needs torch, an optional extra: ``pip install 'morti-lab[gp]'``.
``tpe`` and ``nsga2`` (Optuna's NSGA-II) are multi-objective too (``task.objectives``): the
study then has one minimised value per objective and a failed rollout is a failed trial.
``tpe``, ``nsga2`` and ``gp`` take ``constraints: [fall]``: a trial told at or above
``failure_cost`` (a fall, or a proposal the CPG rejected; a failed trial too) carries the
constraint ``fall`` = 1 (infeasible), any other −1 (Optuna's ``Trial.set_constraint``, which
replaces the samplers' ``constraints_func`` since Optuna 5), so the sampler models the falls
apart from the cost instead of reading the penalty as a cost.
"""

from __future__ import annotations

import importlib.util
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from morti_lab import registry
from morti_lab.config import RangeError, check_range, defaults_from, did_you_mean
from morti_lab.extras import require
from morti_lab.optimizers.base import Optimizer
from morti_lab.optimizers.space import SearchSpace

TORCH_HINT = (
    "Optuna's GPSampler needs torch: install the extra with pip install 'morti-lab[gp]' "
    "(a CPU-only wheel is enough), or choose optimizer=skopt_gp"
)
CONSTRAINTS = ("fall",)
"""The constraints a sampler can be given (``optimizer.constraints``)."""


def fall_cost(constraints: Sequence[str], failure_cost: float) -> float | None:
    """The told cost at or above which a trial falls when ``constraints`` holds ``fall``
    (None: no constraint)."""
    return failure_cost if "fall" in constraints else None


def check_constraints(options: Any) -> None:
    """Each of ``options.constraints`` is known; ``failure_cost`` is not negative."""
    unknown = [name for name in options.constraints if name not in CONSTRAINTS]
    if unknown:
        raise RangeError(
            "constraints", list(options.constraints),
            f"{unknown[0]!r} is not a constraint; each must be one of {', '.join(CONSTRAINTS)}"
            f"{did_you_mean(unknown[0], CONSTRAINTS)}",
        )
    check_range(options, "failure_cost", 0.0)


class OptunaOptimizer(Optimizer):
    """An Optuna study driven through ``ask``/``tell``; running trials are the pending points."""

    def __init__(
        self,
        make_sampler: Callable[[], Any],
        space: SearchSpace,
        seed: int,
        initial_random: int,
        multi_objective: bool = False,
        fall_cost: float | None = None,
    ) -> None:
        optuna = require("optuna", "an Optuna optimiser")

        super().__init__(space, seed, initial_random)
        self.multi_objective = multi_objective
        self._make_sampler = make_sampler
        self._fall_cost = fall_cost
        optuna.logging.set_verbosity(optuna.logging.WARNING)
        self._optuna = optuna
        self._distributions = {
            d.name: optuna.distributions.FloatDistribution(d.low, d.high) for d in space.dimensions
        }
        self._study = optuna.create_study(direction="minimize", sampler=make_sampler())
        self._running: dict[tuple[float, ...], list[Any]] = {}
        self._replayed_generation = (0, 0)  # NSGA-II: (generation, trials completed in it)

    def _ask(self, n: int) -> list[list[float]]:
        values = []
        for _ in range(n):
            trial = self._study.ask(self._distributions)
            point = self.space.to_values(self.space.to_point(self.space.to_values(trial.params)))
            self._running.setdefault(tuple(point), []).append(trial)
            values.append(point)
        return values

    def _tell(self, values: list[list[float]], costs: list[float]) -> None:
        for value, cost in zip(values, costs, strict=True):
            trials = self._running.get(tuple(value))
            if trials:
                self._mark_fall(trials[0], [cost])
                self._study.tell(trials.pop(0), cost)
                if not trials:
                    del self._running[tuple(value)]
                continue
            self._study.add_trial(
                self._optuna.trial.create_trial(
                    params=dict(zip(self.space.names, value, strict=True)),
                    distributions=self._distributions,
                    value=cost,
                    constraints=self._constraints([cost]),
                )
            )

    reads_study = True

    def sampler_attrs(self, point: Mapping[str, float]) -> dict[str, Any]:
        trials = self._running.get(tuple(self.space.to_values(point)))
        if not trials:
            return {}
        # Optuna's Trial no longer exposes its system attributes; the storage holds them.
        return dict(self._study._storage.get_trial_system_attrs(trials[0]._trial_id))

    def resume_from_study(self, told: Sequence[Any]) -> None:
        """Add the stored trials to the study with their sampler attributes, as finished
        (told with values) or failed trials."""
        if self.n_told:
            raise ValueError("resume_from_study must come before anything is told")
        TrialState = self._optuna.trial.TrialState
        start = time.perf_counter()
        self._study.add_trials(
            [
                self._optuna.trial.create_trial(
                    params=self.space.to_point(self.space.to_values(trial.point)),
                    distributions=self._distributions,
                    values=trial.values,
                    state=TrialState.FAIL if trial.values is None else TrialState.COMPLETE,
                    system_attrs=trial.system_attrs or self._replayed_attrs(trial.values is None),
                    constraints=self._constraints(trial.values),
                )
                for trial in told
            ]
        )
        self.overhead_s += time.perf_counter() - start
        self.n_told += len(told)

    def _use_objectives(self, n: int) -> None:
        self._study = self._optuna.create_study(
            directions=["minimize"] * n, sampler=self._make_sampler()
        )

    def _tell_vectors(self, values: list[list[float]], vectors: list[list[float] | None]) -> None:
        fail = self._optuna.trial.TrialState.FAIL
        for value, vector in zip(values, vectors, strict=True):
            trials = self._running.get(tuple(value))
            if trials:
                trial = trials.pop(0)
                if not trials:
                    del self._running[tuple(value)]
                self._mark_fall(trial, vector)
                if vector is None:
                    self._study.tell(trial, state=fail)
                else:
                    self._study.tell(trial, vector)
                continue
            self._study.add_trial(
                self._optuna.trial.create_trial(
                    params=dict(zip(self.space.names, value, strict=True)),
                    distributions=self._distributions,
                    values=vector,
                    state=fail if vector is None else self._optuna.trial.TrialState.COMPLETE,
                    system_attrs=self._replayed_attrs(vector is None),
                    constraints=self._constraints(vector),
                )
            )

    def _constraints(self, values: Sequence[float] | None) -> dict[str, float] | None:
        """The constraint values of a trial with objective ``values`` (None: failed), or None
        without ``constraints: [fall]``: ``fall`` is 1 (infeasible) where the trial failed or
        its single value is at or above the failure cost, else −1."""
        if self._fall_cost is None:
            return None
        fell = values is None or (len(values) == 1 and values[0] >= self._fall_cost)
        return {"fall": 1.0 if fell else -1.0}

    def _mark_fall(self, trial: Any, values: Sequence[float] | None) -> None:
        """Set a running trial's constraints before it is told."""
        for key, value in (self._constraints(values) or {}).items():
            trial.set_constraint(key, value)

    def _replayed_attrs(self, failed: bool) -> dict[str, Any]:
        """System attributes of a trial rebuilt from a journal row. NSGA-II: its generation,
        counted as a serial run counts it (a generation is full once ``population_size`` of its
        trials completed; failed ones do not count)."""
        sampler = self._study.sampler
        population = getattr(sampler, "population_size", None)
        key_of = getattr(sampler, "_get_generation_key", None)
        if not isinstance(sampler, self._optuna.samplers.NSGAIISampler) or not population \
                or key_of is None:
            return {}
        generation, completed = self._replayed_generation
        if not failed:
            completed += 1
        self._replayed_generation = (
            (generation + 1, 0) if completed >= population else (generation, completed)
        )
        return {key_of(): generation}


@dataclass(frozen=True)
@defaults_from("optimizer/tpe.yaml")
class TpeOptions:
    n_ei_candidates: int  # candidates scored by expected improvement per proposal
    multivariate: bool  # model the parameters jointly instead of one by one
    constant_liar: bool  # treat running trials as bad so parallel workers spread out
    constraints: tuple[str, ...]  # fall: a trial told at or above failure_cost is infeasible
    failure_cost: float  # a told cost at or above this is a fall (the cost's failure_penalty)

    def __post_init__(self) -> None:
        check_range(self, "n_ei_candidates", 1)
        check_constraints(self)


@dataclass(frozen=True)
@defaults_from("optimizer/cmaes.yaml")
class CmaesOptions:
    sigma0: float | None  # initial step size in the unit box (None: Optuna's choice)
    popsize: int | None  # population size (None: 4 + 3 ln(dimensions))

    def __post_init__(self) -> None:
        check_range(self, "sigma0", 0.0)
        check_range(self, "popsize", 2)


@dataclass(frozen=True)
@defaults_from("optimizer/nsga2.yaml")
class Nsga2Options:
    population_size: int | None  # trials per generation (None: task.initial_random)
    mutation_prob: float | None  # per-parameter mutation probability (None: 1/dimensions)
    crossover_prob: float  # probability that a child is a crossover of two parents
    swapping_prob: float  # uniform crossover: probability of taking each gene from a parent
    constraints: tuple[str, ...]  # fall: a trial told at or above failure_cost is infeasible
    failure_cost: float  # a told cost at or above this is a fall (the cost's failure_penalty)

    def __post_init__(self) -> None:
        check_constraints(self)
        check_range(self, "population_size", 2)
        check_range(self, "mutation_prob", 0.0, 1.0)
        check_range(self, "crossover_prob", 0.0, 1.0)
        check_range(self, "swapping_prob", 0.0, 1.0)


@dataclass(frozen=True)
@defaults_from("optimizer/gp.yaml")
class GpOptions:
    deterministic_objective: bool  # true: no noise term in the GP (repeatable rollouts)
    constraints: tuple[str, ...]  # fall: a trial told at or above failure_cost is infeasible
    failure_cost: float  # a told cost at or above this is a fall (the cost's failure_penalty)

    def __post_init__(self) -> None:
        check_constraints(self)
        if importlib.util.find_spec("torch") is None:
            raise RangeError("name", "gp", TORCH_HINT)


@registry.register("optimizer", "tpe", schema=TpeOptions, multi_objective=True)
def make_tpe(
    options: TpeOptions, space: SearchSpace, seed: int, initial_random: int
) -> OptunaOptimizer:
    """Optuna's tree-structured Parzen estimator."""
    import optuna

    def sampler() -> Any:
        return optuna.samplers.TPESampler(
            n_startup_trials=initial_random,
            n_ei_candidates=options.n_ei_candidates,
            multivariate=options.multivariate,
            constant_liar=options.constant_liar,
            seed=seed,
        )

    return OptunaOptimizer(sampler, space, seed, initial_random, multi_objective=True,
                           fall_cost=fall_cost(options.constraints, options.failure_cost))


@registry.register("optimizer", "nsga2", schema=Nsga2Options, multi_objective=True)
def make_nsga2(
    options: Nsga2Options, space: SearchSpace, seed: int, initial_random: int
) -> OptunaOptimizer:
    """Optuna's NSGA-II, a multi-objective genetic algorithm (the first generation random)."""
    import optuna

    population = options.population_size or max(initial_random, 2)
    def sampler() -> Any:
        return optuna.samplers.NSGAIISampler(
            population_size=population,
            mutation_prob=options.mutation_prob,
            crossover_prob=options.crossover_prob,
            swapping_prob=options.swapping_prob,
            seed=seed,
        )

    return OptunaOptimizer(sampler, space, seed, initial_random, multi_objective=True,
                           fall_cost=fall_cost(options.constraints, options.failure_cost))


@registry.register("optimizer", "cmaes", schema=CmaesOptions)
def make_cmaes(
    options: CmaesOptions, space: SearchSpace, seed: int, initial_random: int
) -> OptunaOptimizer:
    """Optuna's CMA-ES sampler (needs the ``cmaes`` package)."""
    import optuna

    def sampler() -> Any:
        return optuna.samplers.CmaEsSampler(
            sigma0=options.sigma0,
            popsize=options.popsize,
            n_startup_trials=initial_random,
            seed=seed,
            warn_independent_sampling=False,
        )

    return OptunaOptimizer(sampler, space, seed, initial_random)


@registry.register("optimizer", "gp", schema=GpOptions)
def make_gp(
    options: GpOptions, space: SearchSpace, seed: int, initial_random: int
) -> OptunaOptimizer:
    """Optuna's Gaussian-process sampler (needs torch: the ``gp`` extra)."""
    import optuna

    def sampler() -> Any:
        return optuna.samplers.GPSampler(
            n_startup_trials=initial_random,
            deterministic_objective=options.deterministic_objective,
            seed=seed,
            warn_independent_sampling=False,
        )

    return OptunaOptimizer(sampler, space, seed, initial_random,
                           fall_cost=fall_cost(options.constraints, options.failure_cost))
