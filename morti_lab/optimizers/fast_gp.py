"""scikit-optimize's GP regressor with a vectorised prediction for its default kernel.

``cook_estimator("GP")`` builds constant × Matern ν=2.5 (plus a white-noise term that is zero
at prediction). :class:`FastPredictionGP` computes the same mean, standard deviation and their
gradients as skopt's ``GaussianProcessRegressor.predict`` for that kernel with plain array
operations instead of sklearn's kernel objects (each call of skopt's acquisition optimiser
predicts one point, so the per-call bookkeeping dominated), and reuses the prediction of a
candidate batch that the ``gp_hedge`` acquisitions evaluate one after another. Any other kernel,
and ``return_cov``, go to skopt's own ``predict``. The kernel fit is sklearn's L-BFGS on the log
marginal likelihood; for that kernel the likelihood and its gradient are computed in one pass
with the same formulas as sklearn's (:meth:`FastPredictionGP.log_marginal_likelihood`) instead
of through the kernel objects, whose per-call bookkeeping was most of a fit's time.
"""

from __future__ import annotations

import warnings
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

import numpy as np
from scipy.linalg import cho_solve, cholesky
from scipy.spatial.distance import cdist, pdist, squareform
from scipy.special import ndtr
from sklearn.gaussian_process.kernels import (
    ConstantKernel,
    Matern,
    Product,
    Sum,
    WhiteKernel,
)
from skopt.learning import GaussianProcessRegressor

SQRT5 = np.sqrt(5.0)
SQRT_2PI = np.sqrt(2.0 * np.pi)


class StandardNormal:
    """``scipy.stats.norm``'s ``cdf`` and ``pdf`` of the standard normal, the same formulas
    (``ndtr``; ``exp(-x²/2) / sqrt(2π)``) without the distribution framework's argument
    handling, which cost more than the GP prediction in each acquisition call."""

    @staticmethod
    def cdf(x: Any) -> Any:
        return ndtr(x)

    @staticmethod
    def pdf(x: Any) -> Any:
        x = np.asarray(x, dtype=float)
        return np.exp(-(x**2) / 2.0) / SQRT_2PI


@contextmanager
def light_acquisitions() -> Iterator[None]:
    """While open, skopt's EI and PI acquisitions use :class:`StandardNormal` (the same values;
    anything else of ``skopt.acquisition.norm`` falls back to scipy's), and the acquisition
    skopt's L-BFGS minimises is :func:`acquisition_1d`."""
    from skopt import acquisition
    from skopt.optimizer import optimizer

    original = acquisition.norm
    original_1d = optimizer.gaussian_acquisition_1D
    acquisition.norm = _Normal(original)
    optimizer.gaussian_acquisition_1D = _OneDimensional(original_1d)
    try:
        yield
    finally:
        acquisition.norm = original
        optimizer.gaussian_acquisition_1D = original_1d


class _OneDimensional:
    """:func:`acquisition_1d`, with skopt's own function for what it does not cover."""

    def __init__(self, fallback: Any) -> None:
        self._fallback = fallback

    def __call__(self, X: Any, model: Any, y_opt: Any = None, acq_func: str = "LCB",
                 acq_func_kwargs: Any = None, return_grad: bool = True) -> Any:
        if (return_grad and acq_func in ("EI", "PI", "LCB") and isinstance(model, FastPredictionGP)
                and getattr(model, "_parts", None) is not None):
            return acquisition_1d(X, model, y_opt, acq_func, acq_func_kwargs or {})
        return self._fallback(X, model, y_opt, acq_func, acq_func_kwargs, return_grad)


def acquisition_1d(X: Any, model: FastPredictionGP, y_opt: float, acq_func: str,
                   kwargs: dict[str, Any]) -> tuple[np.ndarray, np.ndarray]:
    """skopt's ``gaussian_acquisition_1D`` with gradient for EI, PI and LCB on a fitted
    :class:`FastPredictionGP`: the value and gradient L-BFGS minimises (EI and PI negated), by
    skopt's formulas in skopt's order, without its argument checks and warning filters (most
    of each call's time once the prediction is vectorised)."""
    mu, std, mu_grad, std_grad = model.predict(
        np.expand_dims(X, axis=0), return_std=True, return_mean_grad=True, return_std_grad=True
    )
    if acq_func == "LCB":
        kappa = kwargs.get("kappa", 1.96)
        if kappa == "inf":
            return -std, -std_grad
        return mu - kappa * std, mu_grad - kappa * std_grad
    if not std[0] > 0:  # skopt: value and gradient 0 where the model is certain
        return -np.zeros_like(mu), -np.zeros_like(std_grad)
    improve = y_opt - kwargs.get("xi", 0.01) - mu
    scaled = improve / std
    pdf = StandardNormal.pdf(scaled)
    improve_grad = -mu_grad * std - std_grad * improve
    improve_grad /= std**2
    if acq_func == "PI":
        return -ndtr(scaled), -(improve_grad * pdf)
    cdf = ndtr(scaled)
    values = improve * cdf + std * pdf
    cdf_grad = improve_grad * pdf
    pdf_grad = -improve * cdf_grad
    grad = (-mu_grad * cdf - pdf_grad) + (std_grad * pdf + pdf_grad)
    return -values, -grad


class _Normal(StandardNormal):
    def __init__(self, fallback: Any) -> None:
        self._fallback = fallback

    def __getattr__(self, name: str) -> Any:
        return getattr(self._fallback, name)


def _constant_matern52(kernel: Any) -> bool:
    """Whether ``kernel`` is constant × Matern ν=2.5 (anisotropic or not)."""
    return (
        isinstance(kernel, Product)
        and isinstance(kernel.k1, ConstantKernel)
        and isinstance(kernel.k2, Matern)
        and kernel.k2.nu == 2.5
    )


def matern52_parts(kernel: Any) -> tuple[float, np.ndarray] | None:
    """``(constant, length scales)`` of constant × Matern ν=2.5 with an optional zero white
    term, the kernel skopt predicts with; None for any other kernel."""
    if isinstance(kernel, Sum) and isinstance(kernel.k2, WhiteKernel):
        if kernel.k2.noise_level != 0.0:
            return None
        kernel = kernel.k1
    if not _constant_matern52(kernel):
        return None
    constant, matern = kernel.k1, kernel.k2
    return float(constant.constant_value), np.atleast_1d(np.asarray(matern.length_scale, float))


def fit_structure(kernel: Any) -> bool:
    """True for constant × Matern ν=2.5 (anisotropic or not) + white noise with every
    hyperparameter free: the kernel skopt fits with ``noise="gaussian"``, whose theta is
    ``[log c, log l..., log σ²]``."""
    return (
        isinstance(kernel, Sum)
        and isinstance(kernel.k2, WhiteKernel)
        and _constant_matern52(kernel.k1)
        and not any(h.fixed for h in kernel.hyperparameters)
    )


class FastPredictionGP(GaussianProcessRegressor):
    """skopt's ``GaussianProcessRegressor`` whose ``predict`` is vectorised for the Matern 5/2
    kernel of ``cook_estimator("GP")`` (same values; other kernels use skopt's code)."""

    def fit(self, X: Any, y: Any) -> FastPredictionGP:
        super().fit(X, y)
        parts = matern52_parts(self.kernel_)
        self._parts = parts
        self._batch: tuple[np.ndarray, tuple[np.ndarray, np.ndarray]] | None = None
        if parts is not None:
            self._scaled_train = self.X_train_ / parts[1]
        return self

    def log_marginal_likelihood(
        self, theta: Any = None, eval_gradient: bool = False, clone_kernel: bool = True
    ) -> Any:
        """sklearn's log marginal likelihood (Rasmussen & Williams, Alg. 2.1 and Eq. 5.9) for
        :func:`fit_structure`'s kernel, from theta directly; any other kernel, or theta None,
        goes to sklearn's code. The kernel object is left as it is: ``fit`` sets the optimum
        on it afterwards."""
        kernel = getattr(self, "kernel_", None)
        fast = kernel is not None and self._fits_fast(kernel) and self.y_train_.ndim == 1
        if theta is None or not fast:
            return super().log_marginal_likelihood(theta, eval_gradient, clone_kernel)
        X = self.X_train_
        y = self.y_train_
        theta = np.asarray(theta, dtype=float)
        constant = np.exp(theta[0])
        length_scale = np.exp(theta[1:-1])
        if length_scale.size == 1:
            length_scale = length_scale[0]
        noise = np.exp(theta[-1])
        # Matern ν=2.5 as sklearn's Matern.__call__ computes it; root = √5·r
        root = squareform(np.sqrt(5.0) * pdist(X / length_scale, metric="euclidean"))
        decay = np.exp(-root)
        matern = (1.0 + root + root**2 / 3.0) * decay
        np.fill_diagonal(matern, 1)
        K = constant * matern
        K[np.diag_indices_from(K)] += noise
        K[np.diag_indices_from(K)] += self.alpha
        try:
            L = cholesky(K, lower=True, check_finite=False)
        except np.linalg.LinAlgError:
            return (-np.inf, np.zeros_like(theta)) if eval_gradient else -np.inf
        alpha = cho_solve((L, True), y, check_finite=False)
        likelihood = -0.5 * float(y @ alpha) - np.log(np.diag(L)).sum()
        likelihood -= K.shape[0] / 2 * np.log(2 * np.pi)
        if not eval_gradient:
            return likelihood
        # 0.5 trace((α αᵀ − K⁻¹) dK/dθ) for each θ (Eq. 5.9); all matrices are symmetric
        inner = np.outer(alpha, alpha)
        inner -= cho_solve((L, True), np.eye(K.shape[0]), check_finite=False)
        # dK/dlog l_k = c·5/3·(x_ik − x_jk)²/l_k²·(1 + √5 r)·exp(−√5 r)
        weights = inner * (constant * (5.0 / 3.0) * (root + 1) * decay)
        differences = self._squared_differences(X)
        length_grad = (weights.ravel() @ differences) / length_scale**2
        gradient = np.empty(theta.size)
        gradient[0] = np.sum(inner * (constant * matern))  # dK/dlog c = c·M
        gradient[1:-1] = length_grad.sum() if np.ndim(length_scale) == 0 else length_grad
        gradient[-1] = noise * np.trace(inner)  # dK/dlog σ² = σ²·I
        return likelihood, 0.5 * gradient

    def _fits_fast(self, kernel: Any) -> bool:
        """:func:`fit_structure` of ``kernel``, remembered for the kernel object."""
        cached = getattr(self, "_structure", None)
        if cached is None or cached[0] is not kernel:
            cached = self._structure = (kernel, fit_structure(kernel))
        return cached[1]

    def _squared_differences(self, X: np.ndarray) -> np.ndarray:
        """(x_i − x_j)² per dimension of the training inputs as an (n², d) array, computed
        once per fit."""
        cached = getattr(self, "_differences", None)
        if cached is None or cached[0] is not X:
            differences = (X[:, np.newaxis, :] - X[np.newaxis, :, :]) ** 2
            cached = self._differences = (X, differences.reshape(-1, X.shape[1]))
        return cached[1]

    def predict(
        self,
        X: Any,
        return_std: bool = False,
        return_cov: bool = False,
        return_mean_grad: bool = False,
        return_std_grad: bool = False,
    ) -> Any:
        parts = getattr(self, "_parts", None)
        if parts is None or return_cov or (return_std_grad and not return_std):
            return super().predict(X, return_std, return_cov, return_mean_grad, return_std_grad)
        X = np.asarray(X, dtype=float)
        if X.ndim != 2 or (X.shape[0] != 1 and (return_mean_grad or return_std_grad)):
            return super().predict(X, return_std, return_cov, return_mean_grad, return_std_grad)
        if X.shape[0] > 1:
            mean, std = self._batch_prediction(X)
            return (mean, std) if return_std else mean
        constant, length_scale = parts
        scaled = (X[0] - self.X_train_) / length_scale
        distance = np.sqrt(np.einsum("ij,ij->i", scaled, scaled))
        decay = np.exp(-SQRT5 * distance)
        k_trans = constant * (1.0 + SQRT5 * distance + (5.0 / 3.0) * distance**2) * decay
        y_std_train = self.y_train_std_
        mean = y_std_train * (k_trans @ self.alpha_) + self.y_train_mean_
        k_trans = k_trans[None, :]
        mean = np.atleast_1d(mean)
        if not return_std and not return_mean_grad:
            return mean
        if return_std:
            std, k_inv_k = self._std(k_trans, constant)
        if not return_mean_grad:
            return mean, std
        # d k(x, x_i) / dx = -(5/3) c (1 + sqrt5 d) exp(-sqrt5 d) (x - x_i) / l^2
        factor = -(5.0 / 3.0) * constant * (1.0 + SQRT5 * distance) * decay
        grad = (factor[:, None] * scaled) / length_scale
        grad_mean = (grad.T @ self.alpha_) * y_std_train
        if not return_std:
            return mean, grad_mean
        if not return_std_grad:
            return mean, std, grad_mean
        grad_std = np.zeros(X.shape[1])
        if std[0] > 1e-8:  # skopt: not np.allclose(std, 0)
            grad_std = -(k_inv_k[0] @ grad) / std * y_std_train**2
        return mean, std, grad_mean, grad_std

    def _std(self, k_trans: np.ndarray, constant: float) -> tuple[np.ndarray, np.ndarray]:
        """Predictive standard deviations, and K(x, X) K⁻¹ for the gradient."""
        k_inv_k = k_trans @ self.K_inv_
        variance = constant - np.sum(k_inv_k * k_trans, axis=1)
        negative = variance < 0
        if np.any(negative):
            warnings.warn(
                "Predicted variances smaller than 0. Setting those variances to 0.", stacklevel=3
            )
            variance[negative] = 0.0
        return np.sqrt(variance * self.y_train_std_**2), k_inv_k

    def _batch_prediction(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Mean and standard deviation of a candidate batch; the last batch's are reused."""
        if self._batch is not None and np.array_equal(self._batch[0], X):
            mean, std = self._batch[1]
            return mean.copy(), std.copy()
        constant, length_scale = self._parts
        # constant·(1 + √5 d + 5/3 d²)·exp(−√5 d), in place: one pass per operation
        root = cdist(X / length_scale, self._scaled_train)
        root *= SQRT5
        k_trans = root * root
        k_trans /= 3.0
        k_trans += root
        k_trans += 1.0
        np.negative(root, out=root)
        k_trans *= np.exp(root, out=root)
        k_trans *= constant
        mean = self.y_train_std_ * (k_trans @ self.alpha_) + self.y_train_mean_
        std = self._std(k_trans, constant)[0]
        self._batch = (X.copy(), (mean.copy(), std.copy()))
        return mean, std
