"""``optimizer=tpe|cmaes|gp``: Optuna samplers behind the ask/tell interface.

Each proposal is an Optuna trial asked with the search space as fixed float distributions;
telling a proposed point completes its trial, telling an unknown one (a journal row) adds a
finished trial. The first ``initial_random`` trials are sampled independently at random.
``gp`` (Optuna's GPSampler) needs torch, an optional extra: ``pip install 'morti-lab[gp]'``.
"""

from __future__ import annotations

import importlib.util
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from morti_lab import registry
from morti_lab.config import RangeError, check_range
from morti_lab.optimizers.base import Optimizer
from morti_lab.optimizers.space import SearchSpace

TORCH_HINT = (
    "Optuna's GPSampler needs torch: install the extra with pip install 'morti-lab[gp]' "
    "(a CPU-only wheel is enough), or choose optimizer=skopt_gp"
)


class OptunaOptimizer(Optimizer):
    """An Optuna study driven through ``ask``/``tell``; running trials are the pending points."""

    def __init__(
        self, make_sampler: Callable[[], Any], space: SearchSpace, seed: int, initial_random: int
    ) -> None:
        import optuna

        super().__init__(space, seed, initial_random)
        optuna.logging.set_verbosity(optuna.logging.WARNING)
        self._optuna = optuna
        self._distributions = {
            d.name: optuna.distributions.FloatDistribution(d.low, d.high) for d in space.dimensions
        }
        self._study = optuna.create_study(direction="minimize", sampler=make_sampler())
        self._running: dict[tuple[float, ...], list[Any]] = {}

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
                self._study.tell(trials.pop(0), cost)
                if not trials:
                    del self._running[tuple(value)]
                continue
            self._study.add_trial(
                self._optuna.trial.create_trial(
                    params=dict(zip(self.space.names, value, strict=True)),
                    distributions=self._distributions,
                    value=cost,
                )
            )


@dataclass(frozen=True)
class TpeOptions:
    n_ei_candidates: int = 24  # candidates scored by expected improvement per proposal
    multivariate: bool = True  # model the parameters jointly instead of one by one
    constant_liar: bool = True  # treat running trials as bad so parallel workers spread out

    def __post_init__(self) -> None:
        check_range(self, "n_ei_candidates", 1)


@dataclass(frozen=True)
class CmaesOptions:
    sigma0: float | None = None  # initial step size in the unit box (None: Optuna's choice)
    popsize: int | None = None  # population size (None: 4 + 3 ln(dimensions))

    def __post_init__(self) -> None:
        check_range(self, "sigma0", 0.0)
        check_range(self, "popsize", 2)


@dataclass(frozen=True)
class GpOptions:
    deterministic_objective: bool = False  # true: no noise term in the GP (repeatable rollouts)

    def __post_init__(self) -> None:
        if importlib.util.find_spec("torch") is None:
            raise RangeError("name", "gp", TORCH_HINT)


@registry.register("optimizer", "tpe", schema=TpeOptions)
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

    return OptunaOptimizer(sampler, space, seed, initial_random)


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

    return OptunaOptimizer(sampler, space, seed, initial_random)
