"""The vectorised GP of ``optimizer.fast_prediction``: the same fit, predictions and gradients
as scikit-optimize's code, and the same proposals."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import require
from toy_evaluators import shifted_sphere

require("skopt", "all")

from skopt.learning import GaussianProcessRegressor as SkoptGP  # noqa: E402
from skopt.learning.gaussian_process.kernels import RBF, WhiteKernel  # noqa: E402
from skopt.space import Real  # noqa: E402
from skopt.utils import cook_estimator, normalize_dimensions  # noqa: E402

from morti_lab import registry  # noqa: E402
from morti_lab.config import build  # noqa: E402
from morti_lab.optimizers import SearchSpace  # noqa: E402
from morti_lab.optimizers.fast_gp import FastPredictionGP, matern52_parts  # noqa: E402
from morti_lab.tasks.campaign import CampaignOptions  # noqa: E402

SPACE = SearchSpace.from_config(CampaignOptions().space)


def data(n: int = 40, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.RandomState(seed)
    X = rng.rand(n, 6)
    return X, np.sin(3 * X.sum(axis=1)) + 0.05 * rng.randn(n)


def pair(**params: object) -> tuple[SkoptGP, FastPredictionGP]:
    dimensions = normalize_dimensions([Real(0.0, 1.0)] * 6)
    skopt = cook_estimator("GP", space=dimensions, random_state=0, noise="gaussian")
    skopt.set_params(**params)
    return skopt, FastPredictionGP(**skopt.get_params(deep=False))


def assert_same_predictions(fast: FastPredictionGP, rng) -> None:
    """``fast.predict`` against skopt's ``predict`` run on the same fitted model."""
    def skopt(X, **flags):
        return SkoptGP.predict(fast, X, **flags)

    batch = rng.rand(300, 6)
    for theirs, ours in zip(skopt(batch, return_std=True), fast.predict(batch, return_std=True),
                            strict=True):
        np.testing.assert_allclose(ours, theirs, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(fast.predict(batch), skopt(batch), rtol=1e-9, atol=1e-12)
    for point in rng.rand(5, 1, 6):
        flags = {"return_std": True, "return_mean_grad": True, "return_std_grad": True}
        for theirs, ours in zip(skopt(point, **flags), fast.predict(point, **flags), strict=True):
            assert np.shape(ours) == np.shape(theirs)
            np.testing.assert_allclose(ours, theirs, rtol=1e-9, atol=1e-12)
        theirs = skopt(point, return_mean_grad=True)
        ours = fast.predict(point, return_mean_grad=True)
        np.testing.assert_allclose(ours[1], theirs[1], rtol=1e-9, atol=1e-12)


def test_predictions_and_gradients_are_skopts_for_a_fitted_kernel():
    skopt, fast = pair(n_restarts_optimizer=0)
    X, y = data()
    skopt.fit(X, y)
    fast.fit(X, y)
    assert matern52_parts(fast.kernel_) is not None
    # the same optimum of the same likelihood; L-BFGS's path differs by rounding only
    np.testing.assert_allclose(fast.kernel_.theta, skopt.kernel_.theta, rtol=1e-6)
    assert abs(fast.noise_ - skopt.noise_) <= 1e-6 * skopt.noise_
    assert_same_predictions(fast, np.random.RandomState(1))


@pytest.mark.parametrize("isotropic", [False, True])
@pytest.mark.slow
def test_the_likelihood_and_its_gradient_are_sklearns(isotropic):
    """The kernel fit's objective, at thetas around the optimum and far from it, with the
    20 % of outliers at 30 a campaign's failure penalty makes."""
    from sklearn.gaussian_process.kernels import ConstantKernel, Matern

    rng = np.random.RandomState(4)
    for n in (3, 40, 120):
        X, y = data(n, seed=n)
        y = y + 30.0 * (rng.rand(n) < 0.2)
        params = {"n_restarts_optimizer": 0}
        if isotropic:
            params["kernel"] = ConstantKernel(1.0) * Matern(length_scale=1.0, nu=2.5)
        skopt, fast = pair(**params)
        fast.fit(X, y)
        for scale in (0.1, 1.0, 3.0):
            theta = fast.kernel_.theta.copy()
            theta[-1] = np.log(1e-3)
            theta += scale * rng.randn(theta.size)
            ours = fast.log_marginal_likelihood(theta, eval_gradient=True)
            theirs = SkoptGP.log_marginal_likelihood(fast, theta, eval_gradient=True)
            np.testing.assert_allclose(ours[0], theirs[0], rtol=1e-12)
            np.testing.assert_allclose(ours[1], theirs[1], rtol=1e-9,
                                       atol=1e-12 * np.abs(theirs[1]).max())
            assert fast.log_marginal_likelihood(theta) == pytest.approx(theirs[0], rel=1e-12)


@pytest.mark.slow
def test_a_kernel_with_a_fixed_hyperparameter_is_fitted_by_sklearns_code():
    from morti_lab.optimizers.fast_gp import fit_structure

    skopt, fast = pair(n_restarts_optimizer=0)
    X, y = data(seed=5)
    fast.fit(X, y)
    assert fit_structure(fast.kernel_.clone_with_theta(fast.kernel_.theta).set_params(
        k2=WhiteKernel(noise_level=0.1)))
    fixed = fast.kernel_.clone_with_theta(fast.kernel_.theta).set_params(
        k2=WhiteKernel(noise_level=0.1, noise_level_bounds="fixed"))
    assert not fit_structure(fixed)
    skopt, fast = pair(kernel=fixed, n_restarts_optimizer=0)
    skopt.fit(X, y)
    fast.fit(X, y)
    np.testing.assert_array_equal(fast.kernel_.theta, skopt.kernel_.theta)


@pytest.mark.slow
def test_predictions_are_skopts_for_a_kernel_held_fixed():
    fitted, _ = pair(n_restarts_optimizer=0)
    X, y = data(seed=2)
    fitted.fit(X, y)
    kernel = fitted.kernel_.clone_with_theta(fitted.kernel_.theta)
    kernel.set_params(k2=WhiteKernel(noise_level=0.02))
    skopt, fast = pair(kernel=kernel, optimizer=None)
    skopt.fit(X, y)
    fast.fit(X, y)
    assert_same_predictions(fast, np.random.RandomState(3))
    np.testing.assert_allclose(fast.predict(X[:7]), skopt.predict(X[:7]), rtol=1e-9)


@pytest.mark.slow
def test_another_kernel_is_left_to_skopt():
    X, y = data(seed=6)
    kwargs = {"kernel": RBF(np.ones(6)), "normalize_y": True, "noise": "gaussian"}
    fast = FastPredictionGP(**kwargs)
    fast.fit(X, y)
    assert matern52_parts(fast.kernel_) is None
    assert_same_predictions(fast, np.random.RandomState(7))


def proposals(fast: bool, seed: int) -> list[list[float]]:
    plugin = registry.get("optimizer", "skopt_gp")
    values = {"n_points": 300, "gp_restarts": 0, "hyperparameter_refit_every": 1,
              "n_restarts_optimizer": 1, "acq_optimizer": "lbfgs", "fast_prediction": fast}
    optimizer = plugin.factory(build(plugin.schema, values, "optimizer"), SPACE, seed, 5)
    asked = []
    for _ in range(8):
        point = optimizer.ask(1)[0]
        optimizer.tell([point], [shifted_sphere(SPACE, point)])
        asked.append(list(point.values()))
    return asked


@pytest.mark.slow
def test_fast_prediction_proposes_the_points_skopt_proposes():
    """The first model-based proposals agree; later ones drift apart from rounding (the
    acquisition's L-BFGS amplifies differences of 1e-15)."""
    np.testing.assert_allclose(proposals(True, seed=3), proposals(False, seed=3), atol=1e-6)


@pytest.mark.slow
def test_the_acquisition_lbfgs_minimises_is_skopts():
    """EI, PI and LCB (kappa finite and inf) with their gradients, at random points and at a
    training point of a noise-free model (std 0), equal skopt's; another model goes to skopt."""
    from skopt.acquisition import gaussian_acquisition_1D
    from skopt.optimizer import optimizer

    from morti_lab.optimizers.fast_gp import light_acquisitions

    _, fast = pair(n_restarts_optimizer=0)
    X, y = data(seed=8)
    fast.fit(X, y)
    exact, _ = pair(noise=None, n_restarts_optimizer=0, alpha=0.0)
    exact = FastPredictionGP(**exact.get_params(deep=False))
    exact.fit(X[:10], y[:10])
    points = [*np.random.RandomState(9).rand(6, 6), X[3]]
    cases = [(fast, p) for p in points] + [(exact, X[3])]
    settings = [("EI", {"xi": 0.01}), ("PI", {"xi": 0.05}), ("LCB", {"kappa": 1.96}),
                ("LCB", {"kappa": "inf"})]
    with light_acquisitions():
        light = optimizer.gaussian_acquisition_1D
        assert light is not gaussian_acquisition_1D
        for model, point in cases:
            for acq, kwargs in settings:
                ours = light(point, model, float(np.min(y)), acq, kwargs)
                theirs = gaussian_acquisition_1D(point, model, float(np.min(y)), acq, kwargs)
                for a, b in zip(ours, theirs, strict=True):
                    np.testing.assert_array_equal(a, b)
        other = SkoptGP(kernel=RBF(np.ones(6)), normalize_y=True).fit(X, y)
        np.testing.assert_array_equal(light(points[0], other, 0.0, "EI", {})[1],
                                      gaussian_acquisition_1D(points[0], other, 0.0, "EI", {})[1])
    assert optimizer.gaussian_acquisition_1D is gaussian_acquisition_1D


def test_the_light_normal_gives_scipys_values_and_is_undone_afterwards():
    from scipy.stats import norm
    from skopt import acquisition

    from morti_lab.optimizers.fast_gp import light_acquisitions

    z = np.linspace(-40.0, 40.0, 2001)
    with light_acquisitions():
        assert acquisition.norm is not norm
        np.testing.assert_array_equal(acquisition.norm.cdf(z), norm.cdf(z))
        np.testing.assert_array_equal(acquisition.norm.pdf(z), norm.pdf(z))
        assert acquisition.norm.logcdf(0.3) == norm.logcdf(0.3)
    assert acquisition.norm is norm


def test_the_array_space_draws_and_scales_skopts_values():
    """ArraySpace's rows and their transform equal skopt's Space's value for value, from the
    same random state; it leaves the random state where skopt's leaves it."""
    from skopt.space import Space

    from morti_lab.optimizers.fast_space import ArraySpace, Rows

    dimensions = normalize_dimensions([Real(d.low, d.high) for d in SPACE.dimensions])
    theirs, ours = Space(dimensions), ArraySpace(dimensions)
    for n in (1, 7, 1000):
        a, b = np.random.RandomState(n), np.random.RandomState(n)
        rows_theirs, rows_ours = theirs.rvs(n, random_state=a), ours.rvs(n, random_state=b)
        assert isinstance(rows_ours, Rows) and len(rows_ours) == n
        assert rows_ours == rows_theirs and list(rows_ours) == rows_theirs
        assert rows_ours[0] == rows_theirs[0] and rows_ours[-2:] == rows_theirs[-2:]
        assert all(type(v) is float for v in rows_ours[0])
        np.testing.assert_array_equal(ours.transform(rows_ours), theirs.transform(rows_theirs))
        np.testing.assert_array_equal(ours.transform(rows_theirs), theirs.transform(rows_theirs))
        assert a.randint(1 << 30) == b.randint(1 << 30)


def test_the_array_space_leaves_what_it_does_not_cover_to_skopt():
    """A value out of the box gets skopt's error; a constraint or another dimension type is
    sampled by skopt's code."""
    from skopt.space import Integer, Space

    from morti_lab.optimizers.fast_space import ArraySpace, Rows

    dimensions = normalize_dimensions([Real(0.0, 2.0), Real(-1.0, 1.0)])
    with pytest.raises(ValueError, match="less than 2.0"):
        ArraySpace(dimensions).transform([[2.5, 0.0]])
    constrained = ArraySpace(dimensions, constraint=lambda row: row[0] < 1.0)
    rows = constrained.rvs(20, random_state=0)
    assert not isinstance(rows, Rows) and all(row[0] < 1.0 for row in rows)
    mixed = normalize_dimensions([Real(0.0, 2.0), Integer(0, 5)])
    assert ArraySpace(mixed).rvs(5, random_state=1) == Space(mixed).rvs(5, random_state=1)
