"""``optimizer=skopt_gp``: scikit-optimize's GP optimiser built exactly as ``gp_minimize`` does.

The space is normalised to the unit cube and the estimator is ``cook_estimator("GP")``
(constant × Matern ν=2.5 kernel plus learnt Gaussian noise, ``normalize_y``); the first
``initial_random`` points are uniform random, then ``acq_func`` (``gp_hedge``: a probabilistic
choice of LCB, EI and PI) picks each point (III-E). Points in flight are handled with the
constant liar ``cl_min``: they are told at the best cost seen so far before the next proposal.
BLAS runs single-threaded inside ask/tell: the GP's matrices are small and extra threads only
compete with the rollout workers for the cores (on a loaded machine they slow the fits down).
With ``fast_prediction`` the fitted model predicts through :mod:`morti_lab.optimizers.fast_gp`
and the acquisition candidates are drawn through :mod:`morti_lab.optimizers.fast_space` (the
same values, a fraction of the time).
"""

from __future__ import annotations

import copy
from contextlib import AbstractContextManager, nullcontext
from dataclasses import dataclass
from typing import Any

import numpy as np

from morti_lab import registry
from morti_lab.config import check_choice, check_range, defaults_from
from morti_lab.extras import require
from morti_lab.optimizers.base import Optimizer
from morti_lab.optimizers.space import SearchSpace


@dataclass(frozen=True)
@defaults_from("optimizer/skopt_gp.yaml")
class SkoptGpOptions:
    acq_func: str  # acquisition function: gp_hedge, LCB, EI or PI (gp_minimize: gp_hedge)
    acq_optimizer: str  # acquisition minimiser: sampling, lbfgs, auto (= lbfgs for a GP)
    n_points: int  # random candidates the acquisition is evaluated at (gp_minimize: 10000)
    n_restarts_optimizer: int  # lbfgs runs from the best candidates (gp_minimize: 5)
    xi: float  # EI/PI improvement margin (gp_minimize: 0.01)
    kappa: float  # LCB exploration weight (gp_minimize: 1.96)
    hedge_eta: float  # gp_hedge's softmax weight of the acquisitions' gains (gp_minimize: 1.0)
    noise: str | float  # GP noise: gaussian (learnt) or a fixed variance
    gp_restarts: int  # extra random starts of the GP hyperparameter fit (gp_minimize: 2)
    hyperparameter_refit_every: int  # fit kernel hyperparameters every k-th model update
    cost_transform: str  # what the GP models: the cost (none) or log(1 + cost) (log1p)
    failures: str  # what the GP is told for a failure: the penalty, or the worst walking cost
    failure_cost: float  # a told cost at or above this is a failure (the cost's failure_penalty)
    fast_prediction: bool  # vectorised GP prediction, same values (skopt's own: false)

    def __post_init__(self) -> None:
        check_choice(self, "acq_func", ("gp_hedge", "LCB", "EI", "PI"))
        check_choice(self, "acq_optimizer", ("auto", "sampling", "lbfgs"))
        check_range(self, "n_points", 1)
        check_range(self, "n_restarts_optimizer", 1)
        check_range(self, "hedge_eta", 0.0)
        check_range(self, "gp_restarts", 0)
        check_choice(self, "failures", ("penalty", "worst"))
        check_gp_options(self)


def check_gp_options(options: Any) -> None:
    """The checks of the keys every GP optimiser has (this one's and ``skopt_gp_safe``'s): the
    acquisitions' ``xi`` and ``kappa``, the refit period, the cost transform, the failure cost
    and the noise."""
    check_range(options, "xi", 0.0)
    check_range(options, "kappa", 0.0)
    check_range(options, "hyperparameter_refit_every", 1)
    check_choice(options, "cost_transform", ("none", "log1p"))
    check_range(options, "failure_cost", 0.0)
    if isinstance(options.noise, str):
        check_choice(options, "noise", ("gaussian",))
    else:
        check_range(options, "noise", 0.0)


class SkoptGp(Optimizer):
    """ask/tell over ``skopt.Optimizer``; asked-but-untold points are kept as pending."""

    def __init__(
        self, options: SkoptGpOptions, space: SearchSpace, seed: int, initial_random: int
    ) -> None:
        require("skopt", "optimizer=skopt_gp")
        from skopt import Optimizer as SkoptOptimizer
        from skopt.space import Real
        from skopt.utils import cook_estimator, normalize_dimensions
        from threadpoolctl import ThreadpoolController

        super().__init__(space, seed, initial_random)
        self.options = options
        rng = np.random.RandomState(seed)
        dimensions = normalize_dimensions(
            [Real(d.low, d.high, name=d.name) for d in space.dimensions]
        )
        estimator = cook_estimator(
            "GP",
            space=dimensions,
            random_state=rng.randint(0, np.iinfo(np.int32).max),
            noise=options.noise,
        )
        estimator.set_params(n_restarts_optimizer=options.gp_restarts)
        if options.fast_prediction:
            from morti_lab.optimizers.fast_gp import FastPredictionGP

            estimator = FastPredictionGP(**estimator.get_params(deep=False))
        self._estimator = estimator
        self._opt = SkoptOptimizer(
            dimensions,
            estimator,
            n_initial_points=initial_random,
            initial_point_generator="random",
            acq_func=options.acq_func,
            acq_optimizer=options.acq_optimizer,
            random_state=rng,
            model_queue_size=1,
            acq_optimizer_kwargs={
                "n_points": options.n_points,
                "n_restarts_optimizer": options.n_restarts_optimizer,
                "n_jobs": 1,
            },
            acq_func_kwargs={"xi": options.xi, "kappa": options.kappa, "eta": options.hedge_eta},
        )
        if options.fast_prediction:
            from morti_lab.optimizers.fast_space import ArraySpace

            self._opt.space = ArraySpace.of(self._opt.space)
        self._threads = ThreadpoolController()
        self._pending: list[list[float]] = []
        self._fits = 0
        self._last_model: Any = None
        self._last_kernel: Any = None
        self._told: list[float] = []  # every told cost, as told, in the order of opt.yi

    def _ask(self, n: int) -> list[list[float]]:
        with self._threads.limit(limits=1), self._acquisitions():
            return self._propose(n)

    def _propose(self, n: int) -> list[list[float]]:
        opt = self._opt
        if not self._pending:
            raw = opt.ask(n_points=n, strategy="cl_min") if n > 1 else [opt.ask()]
        elif len(opt.yi) + len(self._pending) + n <= self.initial_random:
            raw = opt.space.rvs(n_samples=n, random_state=opt.rng)
        else:
            raw = self._ask_with_lies(n)
        values = [self.space.to_values(self.space.to_point(v)) for v in raw]
        self._pending.extend(values)
        return values

    def _ask_with_lies(self, n: int) -> list[list[float]]:
        """Tell a copy the pending points at the best cost so far (cl_min), then ask it."""
        opt = self._opt
        liar = _copy_for_lies(opt)
        lie = float(np.min(opt.yi)) if opt.yi else 0.0
        self._prepare_fit(liar, len(self._pending))
        liar.tell(list(self._pending), [lie] * len(self._pending))
        self._after_fit(liar)
        raw = liar.ask(n_points=n, strategy="cl_min") if n > 1 else [liar.ask()]
        opt.rng = liar.rng
        if hasattr(liar, "next_xs_"):
            opt.gains_ = np.copy(liar.gains_)
            opt.next_xs_ = list(liar.next_xs_)
        return raw

    def _tell(self, values: list[list[float]], costs: list[float]) -> None:
        if self.options.cost_transform == "log1p" and min(costs) < 0.0:
            raise ValueError(
                f"optimizer.cost_transform=log1p models log(1 + cost) and needs costs >= 0, "
                f"got {min(costs)!r}: use optimizer.cost_transform=none for this objective"
            )
        with self._threads.limit(limits=1), self._acquisitions():
            self._record(values, costs)

    def _acquisitions(self) -> AbstractContextManager[None]:
        """With ``fast_prediction``, skopt's acquisitions without scipy.stats' overhead."""
        if not self.options.fast_prediction:
            return nullcontext()
        from morti_lab.optimizers.fast_gp import light_acquisitions

        return light_acquisitions()

    def _record(self, values: list[list[float]], costs: list[float]) -> None:
        for value in values:
            if value in self._pending:
                self._pending.remove(value)
        fit = not self._pending
        if fit:
            self._prepare_fit(self._opt, len(values))
        self._told.extend(costs)
        modelled = self._modelled(self._told)
        self._opt.yi[:] = modelled[: len(self._opt.yi)]
        self._opt.tell(values, modelled[len(self._opt.yi):], fit=fit)
        if fit:
            self._after_fit(self._opt)

    def _modelled(self, costs: list[float]) -> list[float]:
        """What the GP models for the told ``costs``: with ``failures: worst`` each failure is
        the highest cost of the rollouts that did not fail (the penalty while none has), then
        ``cost_transform``. A new worst cost raises the earlier failures' values with it."""
        options = self.options
        out = list(costs)
        if options.failures == "worst":
            walking = [c for c in costs if c < options.failure_cost]
            if walking:
                worst = max(walking)
                out = [worst if c >= options.failure_cost else c for c in costs]
        if options.cost_transform == "log1p":
            out = [float(np.log1p(c)) for c in out]
        return out

    def _prepare_fit(self, opt: Any, n_new: int) -> None:
        """Choose the estimator of the next model update: a hyperparameter fit (from the
        initial kernel, as gp_minimize does) at each of the first ``initial_random`` model
        updates, while few points make the kernel change fast, and then every
        ``hyperparameter_refit_every`` updates; otherwise the last fitted kernel, held fixed."""
        if len(opt.yi) + n_new < self.initial_random:
            return
        refit = (
            self._last_kernel is None
            or self._fits < self.initial_random
            or self._fits % self.options.hyperparameter_refit_every == 0
        )
        if refit:
            opt.base_estimator_ = self._estimator
        else:
            opt.base_estimator_ = copy.copy(self._estimator).set_params(
                kernel=self._last_kernel, optimizer=None
            )
        self._fits += 1

    def _after_fit(self, opt: Any) -> None:
        """Remember the fitted kernel, noise included, for updates that skip the refit."""
        if not opt.models or opt.models[-1] is self._last_model:
            return
        from sklearn.base import clone
        from skopt.learning.gaussian_process.gpr import _param_for_white_kernel_in_Sum
        from skopt.learning.gaussian_process.kernels import WhiteKernel

        model = opt.models[-1]
        self._last_model = model
        kernel = clone(model.kernel_)
        present, white = _param_for_white_kernel_in_Sum(kernel)
        if present and model.noise_ is not None:
            kernel.set_params(**{white: WhiteKernel(noise_level=model.noise_)})
        self._last_kernel = kernel


def _copy_for_lies(opt: Any) -> Any:
    """A copy of ``skopt.Optimizer`` that can be told and asked without changing ``opt``: the
    containers ``tell`` changes in place (points, costs, models, the hedge gains, the random
    state) are copied, everything else (space, fitted models) is shared, as ``tell`` only
    replaces it. As good as ``copy.deepcopy`` for that and a fraction of its time."""
    liar = copy.copy(opt)
    liar.Xi = list(opt.Xi)
    liar.yi = list(opt.yi)
    liar.models = list(opt.models)
    liar.rng = copy.deepcopy(opt.rng)
    if hasattr(opt, "gains_"):
        liar.gains_ = np.copy(opt.gains_)
    if hasattr(opt, "next_xs_"):
        liar.next_xs_ = list(opt.next_xs_)
    return liar


@registry.register("optimizer", "skopt_gp", schema=SkoptGpOptions)
def make_skopt_gp(
    options: SkoptGpOptions, space: SearchSpace, seed: int, initial_random: int
) -> SkoptGp:
    """scikit-optimize GP with gp_hedge, as gp_minimize builds it (the paper's optimiser)."""
    return SkoptGp(options, space, seed, initial_random)
