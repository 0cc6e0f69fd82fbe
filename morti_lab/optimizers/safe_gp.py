"""``optimizer=skopt_gp_safe``: the walking cost and the falls modelled apart (EI with
constraints, Gelbart et al. 2014).

Two GPs of ``cook_estimator("GP")`` (constant × Matern ν=2.5 plus learnt noise) on the unit
cube: a regression of the (optionally log1p) cost of the rollouts that walked, and a classifier
of falling fitted to every told point, a GP on the label (+1 fell, −1 walked) read as
``P(fall) = Φ(μ / √(σ² + σ_noise²))``, with one length scale for every parameter
(``fall_kernel``) of at most ``fall_length_scale_max`` and the prior mean of the random
rollouts' labels: beyond that length from every rollout a gait falls as often as a random one.
A told cost at or above ``failure_cost`` is a fall; proposals the CPG rejects are told at the
penalty, so they count as falls too. The acquisition (EI, PI or LCB on the cost GP) is
multiplied by ``P(walk) = 1 − P(fall)`` (EI and PI, with ``weight_by_walk``) and restricted to
candidates with ``P(fall) ≤ max_fall_probability``: the best of ``n_points`` uniform candidates
and ``local_points`` beside walking rollouts, refined by L-BFGS on the analytic gradient. Points
in flight are told to the cost GP at the best modelled cost (constant liar ``cl_min``).

The state is a function of the told points alone, so a campaign rebuilt from its journal
proposes what an uninterrupted one does: the kernels' hyperparameters are fitted on the first
``m`` points told, ``m`` the last count of the schedule (each count up to ``initial_random``,
then every ``hyperparameter_refit_every``-th), and the random draws of each proposal come from
the told points and costs (from the seed before the first is told). Proposals the CPG rejected
are told again after the journal's rows on a resume; where they fall before a refit's count, the
resumed kernels are fitted on other points than the uninterrupted run's.
"""

from __future__ import annotations

import copy
import hashlib
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.optimize import fmin_l_bfgs_b
from scipy.special import ndtr

from morti_lab import registry
from morti_lab.config import check_choice, check_range, defaults_from
from morti_lab.extras import require
from morti_lab.optimizers.base import Optimizer
from morti_lab.optimizers.skopt_gp import check_gp_options
from morti_lab.optimizers.space import SearchSpace

SQRT_2PI = np.sqrt(2.0 * np.pi)


@dataclass(frozen=True)
@defaults_from("optimizer/skopt_gp_safe.yaml")
class SafeGpOptions:
    acq_func: str  # acquisition on the walking cost: EI, PI or LCB
    weight_by_walk: bool  # EI and PI multiplied by the predicted probability of walking
    max_fall_probability: float  # proposals predicted to fall more likely than this are not made
    n_points: int  # random candidates the acquisition is evaluated at
    local_points: int  # more candidates, each beside a walking rollout drawn at random
    local_scale: float  # their standard deviation from it per parameter, in the unit cube
    n_restarts_optimizer: int  # L-BFGS runs from the best candidates (0: none)
    xi: float  # EI/PI improvement margin, in modelled cost units
    kappa: float  # LCB exploration weight
    noise: str | float  # noise of both GPs: gaussian (learnt) or a fixed variance
    fall_kernel: str  # the classifier's Matern: one length scale (isotropic) or one per parameter
    fall_length_scale_max: float  # the classifier's longest length scale, in the unit cube
    hyperparameter_refit_every: int  # fit the kernels every k-th rollout after the random ones
    cost_transform: str  # what the cost GP models: the cost (none) or log(1 + cost) (log1p)
    failure_cost: float  # a told cost at or above this is a fall (the cost's failure_penalty)

    def __post_init__(self) -> None:
        check_choice(self, "acq_func", ("EI", "PI", "LCB"))
        check_range(self, "max_fall_probability", 0.0, 1.0)
        check_range(self, "n_points", 1)
        check_range(self, "local_points", 0)
        check_range(self, "local_scale", 0.0)
        check_range(self, "n_restarts_optimizer", 0)
        check_choice(self, "fall_kernel", ("isotropic", "anisotropic"))
        check_range(self, "fall_length_scale_max", 0.01)
        check_gp_options(self)


class SafeGp(Optimizer):
    """ask/tell with a cost GP of the walking rollouts and a GP classifier of the falls."""

    def __init__(
        self, options: SafeGpOptions, space: SearchSpace, seed: int, initial_random: int
    ) -> None:
        require("skopt", "optimizer=skopt_gp_safe")
        from skopt.space import Real
        from skopt.utils import cook_estimator, normalize_dimensions
        from threadpoolctl import ThreadpoolController

        from morti_lab.optimizers.fast_gp import FastPredictionGP

        super().__init__(space, seed, initial_random)
        self.options = options
        self._lows = np.asarray(space.lows, dtype=float)
        self._spans = np.asarray(space.highs, dtype=float) - self._lows
        unit = normalize_dimensions([Real(0.0, 1.0) for _ in space.dimensions])
        template = cook_estimator("GP", space=unit, random_state=seed % 2**31, noise=options.noise)
        template.set_params(n_restarts_optimizer=0)
        self._cost_template = FastPredictionGP(**template.get_params(deep=False))
        self._fall_template = copy.copy(self._cost_template).set_params(normalize_y=False)
        self._fall_template.set_params(kernel=fall_kernel(
            template.kernel, options.fall_kernel == "isotropic", options.fall_length_scale_max
        ))
        self._threads = ThreadpoolController()
        self._told: list[np.ndarray] = []  # told points in the unit cube, in the order told
        self._costs: list[float] = []  # told costs, as told
        self._pending: list[np.ndarray] = []
        self._kernels: dict[tuple[str, int], Any] = {}  # (model, m) -> kernel fitted on told[:m]
        self._classifier: tuple[int, Any] | None = None  # (points told, fitted classifier)

    def _ask(self, n: int) -> list[list[float]]:
        with self._threads.limit(limits=1), warnings.catch_warnings():
            warnings.simplefilter("ignore")  # the kernels' bound warnings, on every fit
            values = []
            for _ in range(n):
                unit = self._propose(self._rng())
                value = self.space.to_values(self.space.to_point(self._lows + unit * self._spans))
                self._pending.append(self._to_unit(value))
                values.append(value)
            return values

    def _tell(self, values: list[list[float]], costs: list[float]) -> None:
        if self.options.cost_transform == "log1p" and min(costs) < 0.0:
            raise ValueError(
                f"optimizer.cost_transform=log1p models log(1 + cost) and needs costs >= 0, "
                f"got {min(costs)!r}: use optimizer.cost_transform=none for this objective"
            )
        for value, cost in zip(values, costs, strict=True):
            unit = self._to_unit(value)
            for i, pending in enumerate(self._pending):
                if np.array_equal(pending, unit):
                    del self._pending[i]
                    break
            self._told.append(unit)
            self._costs.append(cost)

    def fall_probability(self, points: Sequence[Mapping[str, float]]) -> list[float] | None:
        """P(fall) of each point from the classifier of every point told (None: none told)."""
        if not self._told:
            return None
        units = np.array([self._to_unit(self.space.to_values(p)) for p in points])
        with self._timed(), self._threads.limit(limits=1), warnings.catch_warnings():
            warnings.simplefilter("ignore")
            probability = fall_probability(self._fitted_classifier(), units)
        return [float(p) for p in probability]

    def _rng(self) -> np.random.Generator:
        """The random state of the next proposal: from the seed while nothing is told, then
        from the points and costs told and the points in flight (as sets: the order they were
        told in does not matter). A resumed campaign, whose optimiser gets another seed, so
        draws what the uninterrupted one would."""
        if not self._told:
            return np.random.default_rng([self.seed % 2**32, len(self._pending)])
        told = np.column_stack([np.array(self._told), np.asarray(self._costs)])
        pending = np.array(self._pending).reshape(-1, len(self._lows))
        digest = hashlib.sha256(_sorted_rows(told).tobytes() + b"|"
                                + _sorted_rows(pending).tobytes()).digest()
        return np.random.default_rng(np.frombuffer(digest, dtype=np.uint32))

    def _to_unit(self, value: Sequence[float]) -> np.ndarray:
        return (np.asarray(value, dtype=float) - self._lows) / self._spans

    def _propose(self, rng: np.random.Generator) -> np.ndarray:
        """The next point in the unit cube: random while fewer than ``initial_random`` are
        told or in flight, or while fewer than two rollouts walked; else the acquisition's."""
        dims = len(self._lows)
        if len(self._told) + len(self._pending) < self.initial_random:
            return rng.random(dims)
        cost_model = self._cost_model()
        if cost_model is None:
            return rng.random(dims)
        classifier = self._fitted_classifier()
        return self._best_of(self._candidates(rng), cost_model, classifier)

    def _candidates(self, rng: np.random.Generator) -> np.ndarray:
        """``n_points`` uniform in the unit cube and, once a fall has been told, ``local_points``
        beside walking rollouts: the gaits the classifier then allows lie near them, and a
        uniform draw in six dimensions rarely lands there. (Without falls nothing is restricted,
        and the local candidates only pull EI towards the data: on a sphere, seeds 0–2 of
        ``tests/test_optimizers.py``, best 1.40 against 0.60 after 25 evaluations.)"""
        options = self.options
        uniform = rng.random((options.n_points, len(self._lows)))
        if not options.local_points or not self._falls(self._costs).any():
            return uniform
        walking = self._walking(len(self._told))[0]
        centres = walking[rng.integers(len(walking), size=options.local_points)]
        local = centres + options.local_scale * rng.standard_normal(centres.shape)
        return np.vstack([uniform, np.clip(local, 0.0, 1.0)])

    def _best_of(self, candidates: np.ndarray, cost_model: Any, classifier: Any) -> np.ndarray:
        """The candidate of the best acquisition among those allowed (the least likely to fall
        when none is), refined by L-BFGS where the refined point is allowed and better."""
        options = self.options
        fall = fall_probability(classifier, candidates)
        allowed = fall <= options.max_fall_probability
        if not allowed.any():
            return candidates[int(np.argmin(fall))]
        candidates, fall = candidates[allowed], fall[allowed]  # the cost GP predicts only these
        y_opt = self._best_modelled()
        score = batch_acquisition(cost_model, candidates, y_opt, options)
        if options.weight_by_walk and options.acq_func != "LCB":
            score = score * (1.0 - fall)
        order = np.argsort(-score, kind="stable")
        best, best_score = candidates[order[0]], score[order[0]]
        for start in candidates[order[: options.n_restarts_optimizer]]:
            point, value = self._refine(start, cost_model, classifier, y_opt)
            fall_there = fall_probability(classifier, point[None, :])[0]
            if -value > best_score and fall_there <= options.max_fall_probability:
                best, best_score = point, -value
        return best

    def _refine(self, start: np.ndarray, cost_model: Any, classifier: Any,
                y_opt: float) -> tuple[np.ndarray, float]:
        """L-BFGS on the negated (weighted) acquisition from ``start``, inside the unit cube."""
        options = self.options
        weighted = options.weight_by_walk and options.acq_func != "LCB"

        def objective(x: np.ndarray) -> tuple[float, np.ndarray]:
            value, grad = single_acquisition(cost_model, x, y_opt, options)
            if not weighted:
                return value, grad
            walk, walk_grad = walk_probability_with_gradient(classifier, x)
            return value * walk, grad * walk + value * walk_grad

        bounds = [(0.0, 1.0)] * len(start)
        point, value, _ = fmin_l_bfgs_b(objective, start, bounds=bounds)
        return np.clip(point, 0.0, 1.0), float(value)

    def _schedule(self, n: int) -> int:
        """The count of told points the kernels are fitted on when ``n`` are told."""
        first, every = self.initial_random, self.options.hyperparameter_refit_every
        return n if n <= first else first + ((n - first) // every) * every

    def _falls(self, costs: Sequence[float]) -> np.ndarray:
        return np.asarray(costs, dtype=float) >= self.options.failure_cost

    def _modelled(self, costs: np.ndarray) -> np.ndarray:
        return np.log1p(costs) if self.options.cost_transform == "log1p" else costs

    def _walking(self, n: int) -> tuple[np.ndarray, np.ndarray]:
        """The unit points and modelled costs of the walking rollouts among the first ``n``."""
        costs = np.asarray(self._costs[:n], dtype=float)
        walked = ~self._falls(costs)
        points = np.array(self._told[:n]).reshape(n, len(self._lows))
        return points[walked], self._modelled(costs[walked])

    def _best_modelled(self) -> float:
        return float(np.min(self._walking(len(self._told))[1]))

    def _kernel(self, model: str, m: int) -> Any:
        """The kernel of ``model`` (cost or fall) fitted on the first ``m`` told points (None:
        fewer than two walking rollouts among them, for the cost model)."""
        key = (model, m)
        if key not in self._kernels:
            if model == "cost":
                X, y = self._walking(m)
                template = self._cost_template
            else:
                X = np.array(self._told[:m])
                y = self._labels(m)
                template = self._fall_template
            self._kernels[key] = None if len(y) < 2 else fitted_kernel(template, X, y)
        return self._kernels[key]

    def _cost_model(self) -> Any:
        """The cost GP on every walking rollout and the pending points at the best modelled
        cost, with the kernel of the schedule (None: fewer than two walked)."""
        n = len(self._told)
        kernel = self._kernel("cost", self._schedule(n))
        if kernel is None:
            return None
        X, y = self._walking(n)
        if self._pending:
            X = np.vstack([X, np.array(self._pending)])
            y = np.concatenate([y, np.full(len(self._pending), np.min(y))])
        return fixed_fit(self._cost_template, kernel, X, y)

    def _fitted_classifier(self) -> Any:
        """The fall classifier on every told point (one fit per count told)."""
        n = len(self._told)
        if self._classifier is None or self._classifier[0] != n:
            labels = self._labels(n)
            X = np.array(self._told)
            kernel = self._kernel("fall", self._schedule(n)) if n >= 2 else None
            model = (fitted_kernel(self._fall_template, X, labels, keep_model=True)
                     if kernel is None else fixed_fit(self._fall_template, kernel, X, labels))
            model.fall_prior_ = self._fall_prior()
            self._classifier = (n, model)
        return self._classifier[1]

    def _fall_prior(self) -> float:
        """The classifier's prior mean: the mean label (+1 fell, −1 walked) of the first
        ``initial_random`` points told, the box's fall rate as the random rollouts saw it, so
        that a gait far from every rollout is as likely to fall as a random one."""
        first = self._falls(self._costs[: self.initial_random])
        return float(np.mean(np.where(first, 1.0, -1.0))) if first.size else 0.0

    def _labels(self, n: int) -> np.ndarray:
        """The first ``n`` points' labels about the prior mean: +1 fell, −1 walked."""
        return np.where(self._falls(self._costs[:n]), 1.0, -1.0) - self._fall_prior()


def _sorted_rows(array: np.ndarray) -> np.ndarray:
    """The rows of ``array`` in lexicographic order."""
    if not array.size:
        return array
    return array[np.lexsort(array.T[::-1])]


def fall_kernel(kernel: Any, isotropic: bool, longest: float) -> Any:
    """``cook_estimator``'s constant × Matern ν=2.5 for the classifier: one length scale for
    every parameter where ``isotropic``, each at most ``longest`` (and started there where the
    cost kernel starts beyond it)."""
    from sklearn.base import clone

    matern = kernel.k2
    shortest = float(np.atleast_2d(matern.length_scale_bounds)[0][0])
    start = np.minimum(np.atleast_1d(np.asarray(matern.length_scale, dtype=float)), longest)
    return type(kernel)(
        clone(kernel.k1),
        type(matern)(
            length_scale=float(np.mean(start)) if isotropic else start,
            length_scale_bounds=(shortest, max(longest, shortest)),
            nu=matern.nu,
        ),
    )


def fitted_kernel(template: Any, X: np.ndarray, y: np.ndarray, keep_model: bool = False) -> Any:
    """The kernel a hyperparameter fit of ``template`` on ``(X, y)`` finds, its learnt noise put
    back in its white term (skopt zeroes it for prediction); the model with ``keep_model``."""
    from sklearn.base import clone
    from skopt.learning.gaussian_process.gpr import _param_for_white_kernel_in_Sum
    from skopt.learning.gaussian_process.kernels import WhiteKernel

    model = clone(template).fit(X, y)
    if keep_model:
        return model
    kernel = clone(model.kernel_)
    present, white = _param_for_white_kernel_in_Sum(kernel)
    if present and model.noise_ is not None:
        kernel.set_params(**{white: WhiteKernel(noise_level=model.noise_)})
    return kernel


def fixed_fit(template: Any, kernel: Any, X: np.ndarray, y: np.ndarray) -> Any:
    """``template`` fitted on ``(X, y)`` with ``kernel``'s hyperparameters held fixed."""
    model = copy.copy(template).set_params(kernel=kernel, optimizer=None)
    return model.fit(X, y)


def _label_noise(classifier: Any) -> float:
    noise = getattr(classifier, "noise_", None)
    return float(noise) if noise else 0.0


def fall_probability(classifier: Any, X: np.ndarray) -> np.ndarray:
    """``Φ(μ / √(σ² + σ_noise²))`` of the fall classifier at each row of ``X``."""
    mean, std = classifier.predict(X, return_std=True)
    mean = np.asarray(mean) + classifier.fall_prior_
    scale = np.sqrt(np.asarray(std) ** 2 + _label_noise(classifier))
    with np.errstate(divide="ignore", invalid="ignore"):
        z = np.where(scale > 0, np.asarray(mean) / scale, np.sign(mean) * np.inf)
    return ndtr(z)


def walk_probability_with_gradient(classifier: Any, x: np.ndarray) -> tuple[float, np.ndarray]:
    """``P(walk) = Φ(−z)`` at ``x`` (one point) and its gradient, ``z = μ / √(σ² + σ_noise²)``."""
    mean, std, mean_grad, std_grad = classifier.predict(
        x[None, :], return_std=True, return_mean_grad=True, return_std_grad=True
    )
    mean, std = float(np.ravel(mean)[0]) + classifier.fall_prior_, float(np.ravel(std)[0])
    scale = np.sqrt(std**2 + _label_noise(classifier))
    if scale <= 0:
        return (0.0 if mean > 0 else 1.0), np.zeros_like(x)
    z = mean / scale
    scale_grad = std * np.ravel(std_grad) / scale
    z_grad = (np.ravel(mean_grad) * scale - mean * scale_grad) / scale**2
    density = np.exp(-(z**2) / 2.0) / SQRT_2PI
    return float(ndtr(-z)), -density * z_grad


def batch_acquisition(model: Any, X: np.ndarray, y_opt: float,
                      options: SafeGpOptions) -> np.ndarray:
    """EI or PI (to maximise) or −LCB at each row of ``X``, by skopt's formulas."""
    mean, std = model.predict(X, return_std=True)
    if options.acq_func == "LCB":
        return -(mean - options.kappa * std)
    improve = y_opt - options.xi - mean
    with np.errstate(divide="ignore", invalid="ignore"):
        scaled = np.where(std > 0, improve / std, 0.0)
    if options.acq_func == "PI":
        return np.where(std > 0, ndtr(scaled), 0.0)
    density = np.exp(-(scaled**2) / 2.0) / SQRT_2PI
    return np.where(std > 0, improve * ndtr(scaled) + std * density, 0.0)


def single_acquisition(model: Any, x: np.ndarray, y_opt: float,
                       options: SafeGpOptions) -> tuple[float, np.ndarray]:
    """The value L-BFGS minimises at ``x`` (−EI, −PI or LCB) and its gradient."""
    from morti_lab.optimizers.fast_gp import acquisition_1d

    value, grad = acquisition_1d(
        x, model, y_opt, options.acq_func, {"xi": options.xi, "kappa": options.kappa}
    )
    return float(np.ravel(value)[0]), np.ravel(grad).astype(float)


@registry.register("optimizer", "skopt_gp_safe", schema=SafeGpOptions)
def make_skopt_gp_safe(
    options: SafeGpOptions, space: SearchSpace, seed: int, initial_random: int
) -> SafeGp:
    """A cost GP of the walking rollouts, a GP classifier of falls, EI weighted by P(walk)."""
    return SafeGp(options, space, seed, initial_random)
