"""Tests of rlcourse.regression, organised by mathematical truth."""

from __future__ import annotations

import dataclasses
import warnings

import numpy as np
import pytest

from rlcourse.dp import ConvergenceWarning
from rlcourse.regression import (
    COVERAGE_TERMS,
    coverage_features,
    gradient_descent,
    lasso_ista,
    lasso_objective,
    lasso_optimality_violation,
    least_squares,
    lipschitz_constant,
    lms,
    polynomial_features,
    ridge,
    soft_threshold,
)


def random_problem(n: int = 60, d: int = 6, seed: int = 0, noise: float = 0.3):
    rng = np.random.default_rng(seed)
    X = rng.normal(size=(n, d))
    w_true = rng.normal(size=d)
    y = X @ w_true + noise * rng.normal(size=n)
    return X, y, w_true


def sparse_problem(seed: int = 3):
    """A problem whose lasso solution has both zero and non-zero weights."""
    rng = np.random.default_rng(seed)
    X = rng.normal(size=(80, 8))
    w_true = np.array([3.0, -2.0, 0.0, 0.0, 1.5, 0.0, 0.0, 0.0])
    y = X @ w_true + 0.5 * rng.normal(size=80)
    return X, y


# ----------------------------------------------------------------------
# Features
# ----------------------------------------------------------------------


def test_polynomial_features_are_powers():
    x = np.array([-1.5, 0.0, 0.5, 2.0])
    X = polynomial_features(x, 4)
    assert X.shape == (4, 5)
    for k in range(5):
        np.testing.assert_array_equal(X[:, k], x**k)
    np.testing.assert_array_equal(polynomial_features(x, 0), np.ones((4, 1)))


def test_polynomial_features_evaluate_the_polynomial():
    a = np.array([0.5, 1.0, -2.0])
    x = np.linspace(-1, 1, 7)
    np.testing.assert_allclose(polynomial_features(x, 2) @ a, 0.5 + x - 2 * x**2)


def test_coverage_features_follow_the_lecture_order():
    rng = np.random.default_rng(1)
    x, y = rng.uniform(-2, 2, 9), rng.uniform(-2, 2, 9)
    expected = {
        "1": np.ones_like(x),
        "x": x,
        "x^2": x**2,
        "x^3": x**3,
        "xy": x * y,
        "xy^2": x * y**2,
        "x^2y": x**2 * y,
        "y": y,
        "y^2": y**2,
        "y^3": y**3,
    }
    F = coverage_features(x, y)
    assert F.shape == (9, 10)
    assert COVERAGE_TERMS == tuple(expected)
    for j, name in enumerate(COVERAGE_TERMS):
        np.testing.assert_allclose(F[:, j], expected[name], err_msg=name)


def test_coverage_features_span_all_cubics():
    # Every monomial x^i y^j with i + j <= 3 appears exactly once: 10 of them.
    rng = np.random.default_rng(2)
    F = coverage_features(rng.uniform(-1, 1, 50), rng.uniform(-1, 1, 50))
    assert np.linalg.matrix_rank(F) == 10


# ----------------------------------------------------------------------
# Least squares
# ----------------------------------------------------------------------


@pytest.mark.parametrize("method", ["lstsq", "normal"])
def test_least_squares_matches_numpy_lstsq(method):
    X, y, _ = random_problem()
    expected, *_ = np.linalg.lstsq(X, y, rcond=None)
    np.testing.assert_allclose(least_squares(X, y, method=method), expected, rtol=1e-10, atol=1e-12)


def test_least_squares_residual_is_orthogonal_to_the_columns():
    # The normal equations: X^T (y - X w) = 0.
    X, y, _ = random_problem(seed=5)
    w = least_squares(X, y)
    np.testing.assert_allclose(X.T @ (y - X @ w), 0.0, atol=1e-10)


def test_least_squares_fits_a_quadratic_exactly():
    x = np.linspace(-1, 1, 11)
    w = least_squares(polynomial_features(x, 2), 0.5 + x - 2 * x**2)
    np.testing.assert_allclose(w, [0.5, 1.0, -2.0], atol=1e-12)


def test_normal_equations_agree_on_well_conditioned_data():
    X, y, _ = random_problem(n=200, d=5, seed=7)
    assert np.linalg.cond(X) < 10
    np.testing.assert_allclose(least_squares(X, y, "normal"), least_squares(X, y, "lstsq"), rtol=1e-12)


def test_normal_equations_square_the_condition_number():
    X = polynomial_features(np.linspace(0, 1, 200), 6)
    kappa = np.linalg.cond(X)
    np.testing.assert_allclose(np.linalg.cond(X.T @ X), kappa**2, rtol=1e-3)


def test_normal_equations_lose_digits_on_ill_conditioned_data():
    # The docstring's claim: kappa(X) ~ 7e5 for degree 8 on [0, 1]; the
    # stable solver keeps ~11 digits, the normal equations ~5.
    X = polynomial_features(np.linspace(0, 1, 200), 8)
    assert 1e5 < np.linalg.cond(X) < 1e6
    w_true = np.random.default_rng(0).normal(size=9)
    y = X @ w_true
    err_stable = np.max(np.abs(least_squares(X, y, "lstsq") - w_true)) / np.max(np.abs(w_true))
    err_normal = np.max(np.abs(least_squares(X, y, "normal") - w_true)) / np.max(np.abs(w_true))
    assert err_stable < 1e-9
    assert 1e-8 < err_normal < 1e-3
    assert err_normal > 1e3 * err_stable


def test_normal_equations_refuse_a_numerically_singular_gram_matrix():
    X = polynomial_features(np.linspace(0, 1, 200), 12)
    with pytest.raises(ValueError, match="X\\^T X is not .*positive definite.*lstsq"):
        least_squares(X, X @ np.ones(13), "normal")
    # ... while the stable solver still fits the data.
    w = least_squares(X, X @ np.ones(13), "lstsq")
    np.testing.assert_allclose(X @ w, X @ np.ones(13), atol=1e-8)


def test_lstsq_gives_the_minimum_norm_solution_for_dependent_columns():
    X, y, _ = random_problem(d=3)
    X = np.column_stack([X, X[:, 0] + X[:, 1]])  # rank 3, 4 columns
    w = least_squares(X, y)
    np.testing.assert_allclose(w, np.linalg.pinv(X) @ y, atol=1e-10)
    with pytest.raises(ValueError, match="linearly dependent"):
        least_squares(X, y, "normal")


# ----------------------------------------------------------------------
# Ridge
# ----------------------------------------------------------------------


@pytest.mark.parametrize("lam", [0.0, 0.1, 3.0, 100.0])
def test_ridge_matches_its_closed_form(lam):
    X, y, _ = random_problem(seed=11)
    expected = np.linalg.inv(X.T @ X + lam * np.eye(X.shape[1])) @ X.T @ y
    np.testing.assert_allclose(ridge(X, y, lam), expected, rtol=1e-10)


@pytest.mark.parametrize("lam", [0.1, 3.0, 100.0])
def test_ridge_is_least_squares_on_augmented_data(lam):
    # ||Xw - y||^2 + lam ||w||^2 = ||[X; sqrt(lam) I] w - [y; 0]||^2
    X, y, _ = random_problem(seed=12)
    d = X.shape[1]
    X_aug = np.vstack([X, np.sqrt(lam) * np.eye(d)])
    y_aug = np.concatenate([y, np.zeros(d)])
    expected, *_ = np.linalg.lstsq(X_aug, y_aug, rcond=None)
    np.testing.assert_allclose(ridge(X, y, lam), expected, rtol=1e-10)


def test_ridge_gradient_vanishes_and_intercept_is_penalised():
    X, y, _ = random_problem(seed=13)
    X = np.column_stack([np.ones(len(y)), X])
    y = y + 10.0  # a large intercept
    lam = 50.0
    w = ridge(X, y, lam)
    np.testing.assert_allclose(2 * X.T @ (X @ w - y) + 2 * lam * w, 0.0, atol=1e-9)
    # The documented convention: the intercept is shrunk too.
    assert abs(w[0]) < abs(least_squares(X, y)[0])


def test_ridge_shrinks_monotonically_and_to_zero():
    X, y, _ = random_problem(seed=14)
    norms = [np.linalg.norm(ridge(X, y, lam)) for lam in [0.0, 0.1, 1.0, 10.0, 100.0, 1e4]]
    assert np.all(np.diff(norms) < 0)
    assert np.linalg.norm(ridge(X, y, 1e12)) < 1e-8


def test_ridge_solves_rank_deficient_problems_for_positive_lam():
    X, y, _ = random_problem(d=3)
    X = np.column_stack([X, X[:, 0]])  # duplicate column
    w = ridge(X, y, 1.0)
    np.testing.assert_allclose(w[0], w[3], rtol=1e-10)  # symmetric in the duplicates
    with pytest.raises(ValueError, match="lam = 0"):
        ridge(X, y, 0.0)


# ----------------------------------------------------------------------
# Soft threshold and the lasso
# ----------------------------------------------------------------------


def test_soft_threshold_is_the_prox_of_the_l1_norm():
    # tau_k(z) = argmin_w 0.5 (w - z)^2 + k |w|, checked on a fine grid.
    grid = np.linspace(-5, 5, 200001)
    for z in [-3.0, -0.7, 0.0, 0.4, 2.5]:
        for k in [0.0, 0.5, 1.0]:
            best = grid[np.argmin(0.5 * (grid - z) ** 2 + k * np.abs(grid))]
            assert abs(soft_threshold(z, k) - best) <= 1e-4


def test_lipschitz_constant_bounds_the_gradient_change():
    X, y, _ = random_problem(seed=21)
    L = lipschitz_constant(X)
    np.testing.assert_allclose(L, 2 * np.max(np.linalg.eigvalsh(X.T @ X)), rtol=1e-10)
    rng = np.random.default_rng(0)
    for _ in range(20):
        u, v = rng.normal(size=(2, X.shape[1]))
        change = np.linalg.norm(2 * X.T @ (X @ u - y) - 2 * X.T @ (X @ v - y))
        assert change <= L * np.linalg.norm(u - v) * (1 + 1e-12)


@pytest.mark.parametrize("lam", [1.0, 10.0, 50.0, 150.0])
def test_lasso_satisfies_the_subgradient_conditions(lam):
    X, y = sparse_problem()
    tol = 1e-7
    result = lasso_ista(X, y, lam, tol=tol)
    assert result.converged
    w = result.w
    c = 2 * X.T @ (y - X @ w)  # 2 x_j^T (y - X w)
    nz = w != 0
    np.testing.assert_allclose(c[nz], lam * np.sign(w[nz]), atol=tol)
    assert np.all(np.abs(c[~nz]) <= lam + tol)
    np.testing.assert_allclose(lasso_optimality_violation(X, y, w, lam), 0.0, atol=tol)


def test_lasso_selects_features():
    X, y = sparse_problem()
    w = lasso_ista(X, y, 50.0, tol=1e-8).w
    # the three true features survive, the five irrelevant ones are exactly zero
    assert np.flatnonzero(w).tolist() == [0, 1, 4]
    assert np.all(least_squares(X, y) != 0)


def test_lasso_with_orthonormal_columns_is_soft_thresholded_least_squares():
    rng = np.random.default_rng(8)
    Q, _ = np.linalg.qr(rng.normal(size=(40, 5)))
    y = rng.normal(size=40) * 3
    for lam in [0.0, 0.5, 2.0, 6.0]:
        expected = soft_threshold(Q.T @ y, lam / 2)
        np.testing.assert_allclose(lasso_ista(Q, y, lam, tol=1e-12).w, expected, atol=1e-12)


def test_lasso_with_lam_zero_is_least_squares_and_gradient_descent():
    X, y, _ = random_problem(seed=31)
    ista = lasso_ista(X, y, 0.0, tol=1e-10)
    np.testing.assert_allclose(ista.w, least_squares(X, y), atol=1e-10)
    gd = gradient_descent(X, y, tol=1e-10)
    np.testing.assert_array_equal(ista.w, gd.w)
    np.testing.assert_array_equal(ista.objective, gd.objective)


def test_lasso_is_zero_exactly_from_lam_max():
    X, y = sparse_problem()
    lam_max = 2 * np.max(np.abs(X.T @ y))
    at = lasso_ista(X, y, lam_max)
    assert at.converged and at.iterations == 0
    np.testing.assert_array_equal(at.w, 0.0)
    # from another start it still goes to exactly zero
    away = lasso_ista(X, y, 1.5 * lam_max, w0=np.ones(X.shape[1]))
    assert away.converged
    np.testing.assert_array_equal(away.w, 0.0)
    # just below lam_max the solution is not zero
    assert np.any(lasso_ista(X, y, 0.99 * lam_max, tol=1e-9).w != 0)


@pytest.mark.parametrize("scale", [1.0, 0.5, 0.1])
def test_ista_objective_never_increases(scale):
    X, y = sparse_problem()
    step = scale / lipschitz_constant(X)
    result = lasso_ista(X, y, 20.0, step=step, tol=1e-8)
    obj = result.objective
    assert len(obj) == result.iterations + 1
    assert np.all(np.diff(obj) <= 1e-12 * obj[0])
    np.testing.assert_allclose(obj[-1], lasso_objective(X, y, result.w, 20.0), rtol=1e-14)


def test_ista_meets_the_beck_teboulle_rate():
    # F(w_k) - F* <= L ||w0 - w*||^2 / (2k) with t = 1/L.
    X, y = sparse_problem()
    lam = 20.0
    w_star = lasso_ista(X, y, lam, tol=1e-11).w
    f_star = lasso_objective(X, y, w_star, lam)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)
        run = lasso_ista(X, y, lam, tol=0.0, max_iter=200)  # exactly 200 steps
    assert run.iterations == 200
    L = lipschitz_constant(X)
    k = np.arange(1, 201)
    bound = L * np.sum(w_star**2) / (2 * k)
    assert np.all(run.objective[1:] - f_star <= bound + 1e-9)


def test_ista_stopping_rule_bounds_the_suboptimality():
    # The documented guarantee: F(w) - F* <= tol * ||w - w*||_1.
    X, y = sparse_problem()
    lam = 20.0
    w_star = lasso_ista(X, y, lam, tol=1e-11).w
    f_star = lasso_objective(X, y, w_star, lam)
    for tol in [10.0, 1.0, 1e-1, 1e-2]:
        result = lasso_ista(X, y, lam, tol=tol)
        assert result.converged
        assert np.max(lasso_optimality_violation(X, y, result.w, lam)) <= tol
        gap = lasso_objective(X, y, result.w, lam) - f_star
        assert gap <= tol * np.sum(np.abs(result.w - w_star)) + 1e-9


def test_ista_warns_when_it_runs_out_of_iterations():
    X, y = sparse_problem()
    with pytest.warns(ConvergenceWarning, match="lasso_ista stopped after max_iter=3"):
        result = lasso_ista(X, y, 1.0, max_iter=3)
    assert not result.converged and result.iterations == 3 and len(result.objective) == 4


def test_ista_diverges_with_a_too_large_step():
    X, y = sparse_problem()
    with pytest.raises(ValueError, match="step=.* is too large"):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            lasso_ista(X, y, 1.0, step=10.0 / lipschitz_constant(X), max_iter=5000)


def test_warm_start_finds_the_same_solution_faster():
    X, y = sparse_problem()
    cold = lasso_ista(X, y, 10.0, tol=1e-9)
    warm = lasso_ista(X, y, 10.0, tol=1e-9, w0=lasso_ista(X, y, 12.0, tol=1e-9).w)
    np.testing.assert_allclose(warm.w, cold.w, atol=1e-9)
    assert warm.iterations < cold.iterations


# ----------------------------------------------------------------------
# Gradient descent and LMS
# ----------------------------------------------------------------------


def test_gradient_descent_converges_to_least_squares_within_its_bound():
    X, y, _ = random_problem(seed=41)
    tol = 1e-6
    result = gradient_descent(X, y, tol=tol)
    assert result.converged
    sigma_min = np.linalg.svd(X, compute_uv=False).min()
    bound = np.sqrt(X.shape[1]) * tol / (2 * sigma_min**2)
    assert np.linalg.norm(result.w - least_squares(X, y)) <= bound
    assert np.all(np.diff(result.objective) <= 1e-12 * result.objective[0])


def test_lms_converges_to_least_squares_on_consistent_data():
    X, _, w_true = random_problem(n=50, d=4, seed=51)
    y = X @ w_true
    alpha = 0.5 / np.max(np.sum(X**2, axis=1))
    result = lms(X, y, alpha, n_epochs=2000, rng=0)
    assert result.converged
    np.testing.assert_allclose(result.w, least_squares(X, y), atol=1e-8)
    np.testing.assert_allclose(result.w, w_true, atol=1e-8)
    assert result.step == alpha and len(result.objective) == result.iterations + 1


def test_lms_hovers_near_least_squares_on_noisy_data():
    X, y, _ = random_problem(n=200, d=3, seed=52, noise=0.5)
    w_ls = least_squares(X, y)
    errors = []
    for alpha in [0.02, 0.002]:
        result = lms(X, y, alpha, n_epochs=300, rng=1)
        assert not result.converged  # constant step: no convergence to a point
        errors.append(np.linalg.norm(result.w - w_ls))
    assert errors[0] < 0.2 and errors[1] < errors[0]  # closer with a smaller step


def test_lms_visits_samples_in_the_documented_order():
    X, y, _ = random_problem(n=7, d=2, seed=53)
    alpha = 0.05
    w = np.zeros(2)
    rng = np.random.default_rng(123)
    for _ in range(3):
        for i in rng.permutation(7):
            w = w + alpha * (y[i] - X[i] @ w) * X[i]
    result = lms(X, y, alpha, n_epochs=3, rng=np.random.default_rng(123), tol=0.0)
    np.testing.assert_allclose(result.w, w, rtol=1e-14)


def test_lms_same_seed_same_run():
    X, y, _ = random_problem(seed=54)
    a = lms(X, y, 0.01, n_epochs=5, rng=7)
    b = lms(X, y, 0.01, n_epochs=5, rng=np.random.default_rng(7))
    c = lms(X, y, 0.01, n_epochs=5, rng=8)
    np.testing.assert_array_equal(a.w, b.w)
    np.testing.assert_array_equal(a.objective, b.objective)
    assert not np.array_equal(a.w, c.w)


def test_lms_diverges_with_a_too_large_step():
    X, y, _ = random_problem(seed=55)
    with pytest.raises(ValueError, match="alpha=.* is too large"):
        lms(X, y, 100.0, n_epochs=50, rng=0)


def test_results_are_frozen():
    X, y, _ = random_problem()
    result = lasso_ista(X, y, 1.0)
    with pytest.raises(dataclasses.FrozenInstanceError):
        result.w = np.zeros(3)
    with pytest.raises(ValueError):
        result.w[0] = 1.0
    with pytest.raises(ValueError):
        result.objective[0] = 1.0


# ----------------------------------------------------------------------
# Error paths: one test per bad input
# ----------------------------------------------------------------------

X0, Y0, _ = random_problem(n=10, d=3)


@pytest.mark.parametrize(
    "call, match",
    [
        (lambda: least_squares(X0, Y0[:-1]), "X and y do not match"),
        (lambda: ridge(X0, Y0[:-1], 1.0), "X and y do not match"),
        (lambda: lasso_ista(X0, Y0[:-1], 1.0), "X and y do not match"),
        (lambda: lms(X0, Y0[:-1], 0.1, 1, 0), "X and y do not match"),
        (lambda: least_squares(X0[:, 0], Y0), "X must be a 2-D array"),
        (lambda: least_squares(np.zeros((0, 3)), []), "X must be a 2-D array"),
        (lambda: least_squares(X0, Y0[:, None]), "y must be a 1-D array"),
        (lambda: least_squares([["a", "b"]], [1.0]), "X must be a numeric array"),
    ],
)
def test_shape_errors(call, match):
    with pytest.raises(ValueError, match=match):
        call()


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_data_is_rejected(bad):
    Xb = X0.copy()
    Xb[2, 1] = bad
    with pytest.raises(ValueError, match=r"X contains NaN or infinite values \(first at X\[2, 1\]"):
        least_squares(Xb, Y0)
    yb = Y0.copy()
    yb[4] = bad
    with pytest.raises(ValueError, match=r"y contains NaN or infinite values \(first at y\[4\]"):
        lasso_ista(X0, yb, 1.0)
    with pytest.raises(ValueError, match="x contains NaN"):
        polynomial_features([0.0, bad], 2)
    with pytest.raises(ValueError, match="w0 contains NaN"):
        gradient_descent(X0, Y0, w0=[0.0, bad, 0.0])


@pytest.mark.parametrize(
    "lam,error",
    [
        (-1.0, ValueError),
        (-1e-12, ValueError),
        (np.nan, ValueError),
        (np.inf, ValueError),
        ("1", TypeError),
        (None, TypeError),
        (True, TypeError),
    ],
)
def test_bad_lam_is_rejected(lam, error):
    message = "lam must be a finite number >= 0" if error is ValueError else "lam must be a number"
    for call in (ridge, lasso_ista):
        with pytest.raises(error, match=message):
            call(X0, Y0, lam)
    with pytest.raises(error, match=message):
        lasso_objective(X0, Y0, np.zeros(3), lam)
    with pytest.raises(error, match=message):
        lasso_optimality_violation(X0, Y0, np.zeros(3), lam)


def test_negative_threshold_is_rejected():
    with pytest.raises(ValueError, match="threshold must be a finite number >= 0"):
        soft_threshold([1.0], -0.1)


@pytest.mark.parametrize("step", [0.0, -0.1, np.nan, np.inf])
def test_non_positive_step_is_rejected(step):
    with pytest.raises(ValueError, match="step must be"):
        lasso_ista(X0, Y0, 1.0, step=step)
    with pytest.raises(ValueError, match="step must be"):
        gradient_descent(X0, Y0, step=step)


@pytest.mark.parametrize("alpha", [0.0, -0.5, np.nan])
def test_non_positive_alpha_is_rejected(alpha):
    with pytest.raises(ValueError, match="alpha must be"):
        lms(X0, Y0, alpha, 10, 0)


def test_bad_method_is_rejected():
    with pytest.raises(ValueError, match="method must be 'lstsq' or 'normal'; got 'qr'"):
        least_squares(X0, Y0, method="qr")


@pytest.mark.parametrize("degree,error", [(-1, ValueError), (2.5, ValueError), ("3", ValueError), (True, ValueError)])
def test_bad_degree_is_rejected(degree, error):
    with pytest.raises(error, match=f"degree must be a non-negative integer; got {degree!r}"):
        polynomial_features([0.0, 1.0], degree)


def test_bad_feature_inputs_are_rejected():
    with pytest.raises(ValueError, match="x must be a 1-D array"):
        polynomial_features([[0.0, 1.0]], 2)
    with pytest.raises(ValueError, match="x and y must have the same length; got 3 and 2"):
        coverage_features([0.0, 1.0, 2.0], [0.0, 1.0])
    with pytest.raises(ValueError, match="y must be a 1-D array"):
        coverage_features([0.0], [[0.0]])


def test_bad_iteration_controls_are_rejected():
    with pytest.raises(ValueError, match="w0 must have shape \\(3,\\)"):
        lasso_ista(X0, Y0, 1.0, w0=np.zeros(4))
    with pytest.raises(ValueError, match="w must have shape \\(3,\\)"):
        lasso_objective(X0, Y0, np.zeros(2), 1.0)
    with pytest.raises(ValueError, match="max_iter must be an integer >= 1; got 0"):
        lasso_ista(X0, Y0, 1.0, max_iter=0)
    with pytest.raises(ValueError, match="max_iter must be an integer >= 1; got 10.5"):
        gradient_descent(X0, Y0, max_iter=10.5)
    with pytest.raises(ValueError, match="tol must be a finite number >= 0"):
        lasso_ista(X0, Y0, 1.0, tol=-1.0)
    with pytest.raises(ValueError, match="tol must be a finite number >= 0"):
        lms(X0, Y0, 0.1, 5, 0, tol=-1.0)
    with pytest.raises(ValueError, match="n_epochs must be an integer >= 1; got 0"):
        lms(X0, Y0, 0.1, 0, 0)
    with pytest.raises(ValueError, match="w0 must have shape"):
        lms(X0, Y0, 0.1, 5, 0, w0=[1.0])


@pytest.mark.parametrize("rng", [None, 1.5, "seed", True, -1])
def test_bad_rng_is_rejected(rng):
    with pytest.raises(TypeError, match="rng must be a numpy.random.Generator or a non-negative int seed"):
        lms(X0, Y0, 0.1, 5, rng)
