"""Tests of rlcourse.trajopt: the shooting objective, the sampled gradient, descent, CEM, MPPI, LQR, the models."""

from __future__ import annotations

import functools

import gymnasium as gym
import numpy as np
import pytest

from rlcourse.envs import Pendulum
from rlcourse.trajopt import (
    _rollout_batch,
    cem,
    gym_pendulum_model,
    lqr,
    mppi,
    mppi_weights,
    pendulum_model,
    rollout,
    rollout_costs,
    sampled_gradient,
    shooting_cost,
    shooting_descent,
    simulator,
)

# ----------------------------------------------------------------------
# A linear-quadratic problem: the double integrator, 20 steps of 0.1 s
# ----------------------------------------------------------------------

DT = 0.1
N = 20
A = np.array([[1.0, DT], [0.0, 1.0]])
B = np.array([[0.0], [DT]])
Q = np.diag([1.0, 0.1])
R = np.array([[0.1]])
QF = np.diag([10.0, 1.0])
X0 = np.array([1.0, 0.0])


def f_lq(x, u):
    """x' = A x + B u written elementwise (no BLAS), for one state or a batch."""
    return np.stack([x[..., 0] + DT * x[..., 1], x[..., 1] + DT * u], axis=-1)


def f_one(x, u):
    """f_lq for one state (faster: no stacking)."""
    return np.array([x[0] + DT * x[1], x[1] + DT * u])


def cost_lq(x, u):
    return x[..., 0] * x[..., 0] + 0.1 * (x[..., 1] * x[..., 1]) + 0.1 * (u * u)


def final_lq(x):
    return 10.0 * (x[..., 0] * x[..., 0]) + x[..., 1] * x[..., 1]


def lq_problem(f=f_lq):
    """The LQ problem as the shooting methods take it: dynamics, stage and final cost, start, zero controls."""
    return f, cost_lq, final_lq, X0, np.zeros(N)


def mppi_lq(**changes):
    """A short MPPI run on the LQ problem, with ``changes`` to its arguments (for the tests of bad input)."""
    args = dict(horizon=5, n_samples=3, sigma=1.0, temperature=1.0, n_steps=1, rng=0) | changes
    return mppi(f_lq, cost_lq, X0, **args)


def riccati_optimum() -> float:
    return lqr(A, B, Q, R, QF, N).optimal_cost(X0)


def quadratic_form():
    """J(u) = u^T H u + 2 c^T u + const of the LQ problem, from the batch matrices (x = Phi x0 + Gamma u)."""
    Phi = np.array([np.linalg.matrix_power(A, n) for n in range(N + 1)])  # (N+1, 2, 2)
    Gamma = np.zeros((N + 1, 2, N))
    for n in range(1, N + 1):
        for k in range(n):
            Gamma[n, :, k] = (np.linalg.matrix_power(A, n - 1 - k) @ B)[:, 0]
    weights = [Q] * N + [QF]
    H = R[0, 0] * np.eye(N) + sum(G.T @ W @ G for G, W in zip(Gamma, weights))
    c = sum(G.T @ W @ (P @ X0) for G, P, W in zip(Gamma, Phi, weights))
    const = sum((P @ X0) @ W @ (P @ X0) for P, W in zip(Phi, weights))
    return H, c, const


# ----------------------------------------------------------------------
# rollout, shooting cost, LQR
# ----------------------------------------------------------------------


def test_rollout_of_the_double_integrator_is_the_closed_form():
    u = np.full(N, 2.0)  # constant acceleration: v_n = 2 n dt, p_n = 1 + dt^2 n (n - 1)
    states = rollout(f_lq, X0, u)
    n = np.arange(N + 1)
    np.testing.assert_allclose(states[:, 1], 2.0 * DT * n, atol=1e-12)
    np.testing.assert_allclose(states[:, 0], 1.0 + DT * DT * n * (n - 1), atol=1e-12)


def test_shooting_cost_is_the_quadratic_form():
    H, c, const = quadratic_form()
    u = np.random.default_rng(0).standard_normal(N)
    assert shooting_cost(f_lq, cost_lq, final_lq, X0, u) == pytest.approx(u @ H @ u + 2 * c @ u + const, rel=1e-12)


def test_lqr_controls_minimise_the_shooting_cost_and_cost_x0_P0_x0():
    result = lqr(A, B, Q, R, QF, N)
    states, us = result.controls(X0, A, B)
    H, c, const = quadratic_form()
    u_star = -np.linalg.solve(H, c)  # the minimiser of the quadratic, by another route
    np.testing.assert_allclose(us[:, 0], u_star, atol=1e-10)
    J = shooting_cost(f_lq, cost_lq, final_lq, X0, us[:, 0])
    assert J == pytest.approx(result.optimal_cost(X0), rel=1e-12)
    assert J == pytest.approx(const + c @ u_star, rel=1e-12)
    np.testing.assert_allclose(states, rollout(f_lq, X0, us[:, 0]), atol=1e-12)
    assert result.K.shape == (N, 1, 2) and result.P.shape == (N + 1, 2, 2)
    np.testing.assert_array_equal(result.P[-1], QF)


def test_lqr_scalar_one_step_closed_form():
    # min_u q x^2 + r u^2 + qf (a x + b u)^2: u = -qf a b x / (r + qf b^2)
    q, r, qf, a, b = 2.0, 0.5, 3.0, 1.5, 0.7
    result = lqr([[a]], [[b]], [[q]], [[r]], [[qf]], 1)
    assert result.K[0, 0, 0] == pytest.approx(qf * a * b / (r + qf * b * b), rel=1e-14)
    assert result.P[0, 0, 0] == pytest.approx(q + qf * a * a * r / (r + qf * b * b), rel=1e-14)


# ----------------------------------------------------------------------
# The sampled gradient
# ----------------------------------------------------------------------

D = 6
_rng = np.random.default_rng(42)
_M = _rng.standard_normal((D, D))
H_QUAD = _M @ _M.T / D + np.eye(D)  # eigenvalues of order 1 to 4
U_QUAD = _rng.uniform(-1.0, 1.0, D)
G_QUAD = np.sign(_rng.standard_normal(D)) * 2.0 - H_QUAD @ U_QUAD  # so that H u + g = (+-2, ..., +-2)
TRUE_GRAD = H_QUAD @ U_QUAD + G_QUAD


def quadratic(u):
    return float(0.5 * u @ H_QUAD @ u + G_QUAD @ u)


def z_scores(estimates: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """(mean - truth) / standard error, per coordinate."""
    se = estimates.std(axis=0, ddof=1) / np.sqrt(len(estimates))
    return (estimates.mean(axis=0) - truth) / se


def within_3_standard_errors(estimates: np.ndarray, truth: np.ndarray) -> bool:
    return bool(np.all(np.abs(z_scores(estimates, truth)) <= 3.0))


def estimates_of(estimator, seed: int, sigma: float = 0.5, n_samples: int = 10, n_estimates: int = 200):
    rng = np.random.default_rng(seed)
    return np.array(
        [estimator(quadratic, U_QUAD, n_samples=n_samples, sigma=sigma, rng=rng) for _ in range(n_estimates)]
    )


def slide_sign(cost_of_u, u_bar, *, n_samples, sigma, rng):
    """The slide's text as extracted: the difference lost its minus sign (J(u + s e) + J(u))."""
    eps = rng.standard_normal((n_samples, *u_bar.shape))
    return sum((cost_of_u(u_bar + sigma * e) + cost_of_u(u_bar)) * e for e in eps) / (n_samples * sigma)


def climbing(cost_of_u, u_bar, *, n_samples, sigma, rng):
    """The right estimate with the wrong sign (what the slide's '+' step would follow downhill)."""
    return -sampled_gradient(cost_of_u, u_bar, n_samples=n_samples, sigma=sigma, rng=rng)


def scale_sigma_squared(cost_of_u, u_bar, *, n_samples, sigma, rng):
    """Divides by N sigma^2 (the perturbation counted twice)."""
    return sampled_gradient(cost_of_u, u_bar, n_samples=n_samples, sigma=sigma, rng=rng) / sigma


def unscaled_perturbation(cost_of_u, u_bar, *, n_samples, sigma, rng):
    """Samples u + eps as the slide writes, but divides by N sigma."""
    eps = rng.standard_normal((n_samples, *u_bar.shape))
    base = cost_of_u(u_bar)
    return sum((cost_of_u(u_bar + e) - base) * e for e in eps) / (n_samples * sigma)


def test_sampled_gradient_mean_is_within_3_standard_errors_of_H_u_plus_g():
    for antithetic in (False, True):
        est = estimates_of(functools.partial(sampled_gradient, antithetic=antithetic), seed=1)
        assert within_3_standard_errors(est, TRUE_GRAD), (antithetic, z_scores(est, TRUE_GRAD))


@pytest.mark.parametrize("wrong", [climbing, scale_sigma_squared, unscaled_perturbation])
def test_a_wrong_sign_or_scale_fails_the_same_check(wrong):
    est = estimates_of(wrong, seed=1)
    assert not within_3_standard_errors(est, TRUE_GRAD)


def test_the_slides_lost_minus_sign_keeps_the_mean_but_multiplies_the_variance():
    # (J(u + s e) + J(u)) e: the extra 2 J(u) e / s has mean zero, so the check passes,
    # but J(u) acts as a control variate only with the minus sign.
    right = estimates_of(sampled_gradient, seed=1)
    wrong = estimates_of(slide_sign, seed=1)
    ratio = wrong.var(axis=0, ddof=1).sum() / right.var(axis=0, ddof=1).sum()
    assert ratio > 2  # measured 4.6 here


def test_antithetic_samples_reduce_the_variance():
    plain = estimates_of(sampled_gradient, seed=2)
    anti = estimates_of(lambda *a, **k: sampled_gradient(*a, **k, antithetic=True), seed=2)
    ratio = anti.var(axis=0, ddof=1).sum() / plain.var(axis=0, ddof=1).sum()
    assert ratio < 0.8  # measured 0.5 at sigma = 0.5 (the sigma^2 term of the plain estimate is gone)


def test_antithetic_estimate_is_exact_on_a_linear_cost():
    # J(u) = g . u: (J(u + s e) - J(u - s e)) / 2 = s g . e, so the estimate is (1/K) sum e e^T g
    rng = np.random.default_rng(3)
    est = sampled_gradient(lambda u: float(G_QUAD @ u), U_QUAD, n_samples=4, sigma=0.3, rng=rng, antithetic=True)
    eps = np.random.default_rng(3).standard_normal((4, D))
    np.testing.assert_allclose(est, eps.T @ eps @ G_QUAD / 4, rtol=1e-12)


# ----------------------------------------------------------------------
# Descent and CEM against the Riccati optimum
# ----------------------------------------------------------------------


def test_shooting_descent_reaches_the_riccati_optimum_within_1_percent():
    J_star = riccati_optimum()
    # the lecture's estimator (no antithetic samples); a small sigma keeps its sigma^2 noise small
    result = shooting_descent(*lq_problem(f_one), alpha=0.1, n_iters=100, n_samples=10, sigma=0.01, rng=0)
    assert result.cost <= 1.01 * J_star  # measured over 20 seeds: 0.14 % above it (median), at most 0.44 %
    assert result.cost >= J_star * (1 - 1e-12)  # nothing beats the optimum
    assert result.cost_history.shape == (101,) and result.cost_history[0] == pytest.approx(30.0)


def test_antithetic_descent_converges_to_the_optimum():
    J_star = riccati_optimum()
    result = shooting_descent(
        *lq_problem(f_one), alpha=0.2, n_iters=100, n_samples=10, sigma=0.1, rng=0, antithetic=True
    )
    assert result.cost <= 1.01 * J_star  # measured: 0.013 % above (median of 20 seeds; at most 0.28 %)
    # J(u) - J* = (u - u*)^T H (u - u*): the flat directions of H are where u is still off
    H, _, _ = quadratic_form()
    du = result.u - lqr(A, B, Q, R, QF, N).controls(X0, A, B)[1][:, 0]
    assert result.cost - J_star == pytest.approx(du @ H @ du, rel=1e-6)


def test_cem_reaches_the_riccati_optimum_within_1_percent():
    J_star = riccati_optimum()
    result = cem(*lq_problem(), n_samples=200, n_elite=20, sigma=2.0, n_iters=40, rng=0, vectorised=True)
    assert J_star * (1 - 1e-12) <= result.cost <= 1.01 * J_star


# ----------------------------------------------------------------------
# The fast path: the batch rollout is the loop, bit for bit
# ----------------------------------------------------------------------


def test_batch_rollout_equals_the_loop_bit_for_bit_on_the_pendulum():
    f, cost = pendulum_model()

    def final(x):
        return 2.0 * cost(x, 0.0)

    samples = np.random.default_rng(0).uniform(-5, 5, size=(16, 20))
    x0 = np.array([0.3, -1.0])
    states, costs = _rollout_batch(f, cost, final, x0, samples)
    for k in range(len(samples)):
        np.testing.assert_array_equal(states[k], rollout(f, x0, samples[k]))
        assert costs[k] == shooting_cost(f, cost, final, x0, samples[k])
    np.testing.assert_array_equal(costs, rollout_costs(f, cost, final, x0, samples))
    np.testing.assert_array_equal(costs, rollout_costs(f, cost, final, x0, samples, vectorised=True))


def test_batch_rollout_equals_the_loop_with_vector_controls():
    def f(x, u):  # x' = x + dt * (u_0, u_1 * x_0)
        return np.stack([x[..., 0] + DT * u[..., 0], x[..., 1] + DT * u[..., 1] * x[..., 0]], axis=-1)

    def cost(x, u):
        return (x * x).sum(axis=-1) + (u * u).sum(axis=-1)

    samples = np.random.default_rng(1).standard_normal((16, 10, 2))
    loop = rollout_costs(f, cost, None, X0, samples)
    np.testing.assert_array_equal(loop, rollout_costs(f, cost, None, X0, samples, vectorised=True))


def test_mppi_vectorised_is_the_plain_mppi_bit_for_bit():
    f, cost = pendulum_model()
    kwargs = dict(horizon=10, n_samples=20, sigma=3.0, temperature=1.0, n_steps=8, u_min=-5.0, u_max=5.0)
    plain = mppi(f, cost, [0.0, 0.0], rng=5, **kwargs)
    fast = mppi(f, cost, [0.0, 0.0], rng=5, vectorised=True, **kwargs)
    np.testing.assert_array_equal(plain.states, fast.states)
    np.testing.assert_array_equal(plain.controls, fast.controls)


def test_mppi_weights_are_the_normalised_exponentials_and_ignore_a_shift():
    J = np.array([3.0, 1.0, 2.0, 5.0])
    w = mppi_weights(J, 2.0)
    e = np.exp(-J / 2.0)
    np.testing.assert_allclose(w, e / e.sum(), rtol=1e-14)
    # costs of a whole pendulum episode (about 1000): exp(-J) alone underflows to 0 for every sample
    with np.errstate(all="ignore"):
        naive = np.exp(-(J + 1000.0)) / np.exp(-(J + 1000.0)).sum()
    assert np.isnan(naive).all()
    np.testing.assert_allclose(mppi_weights(J + 1000.0, 2.0), w, rtol=1e-12)


def test_mppi_weights_limits_of_the_temperature():
    J = np.array([3.0, 1.0, 2.0, 1.0 + 1e-3])
    cold = mppi_weights(J, 1e-6)  # lambda -> 0: all the weight on the cheapest sample
    assert cold[1] == pytest.approx(1.0) and cold[[0, 2, 3]].max() < 1e-100
    hot = mppi_weights(J, 1e9)  # lambda -> infinity: the plain mean
    np.testing.assert_allclose(hot, 0.25, rtol=1e-8)
    assert mppi_weights([2.0, np.inf], 1.0).tolist() == [1.0, 0.0]  # an infinite cost gets no weight


def test_mppi_weights_check_their_input():
    with pytest.raises(ValueError, match=r"costs must be the K costs of the samples, shape \(K,\); got shape \(2, 2\)"):
        mppi_weights(np.zeros((2, 2)), 1.0)
    with pytest.raises(ValueError, match=r"at least one finite \(no NaN, no -inf\)"):
        mppi_weights([1.0, np.nan], 1.0)
    with pytest.raises(ValueError, match=r"at least one finite"):
        mppi_weights([np.inf, np.inf], 1.0)
    with pytest.raises(TypeError, match=r"costs must be the K costs of the samples"):
        mppi_weights(["a", 1.0], 1.0)
    with pytest.raises(ValueError, match=r"temperature must be a finite number > 0"):
        mppi_weights([1.0, 2.0], 0.0)


# ----------------------------------------------------------------------
# MPPI swings up the pendulums
# ----------------------------------------------------------------------


def test_mppi_swings_the_package_pendulum_up_and_holds_it():
    f, cost = pendulum_model()
    run = mppi(
        f,
        cost,
        [0.0, 0.0],
        horizon=15,
        n_samples=100,
        sigma=3.0,
        temperature=1.0,
        n_steps=100,
        rng=0,
        u_min=-5.0,
        u_max=5.0,
        vectorised=True,
    )
    error = np.abs(run.states[:, 0] - np.pi)  # angles are in [0, 2 pi): |theta - pi| is the distance to upright
    assert error[0] == pytest.approx(np.pi)
    up = int(np.argmax(error < 0.2))
    assert 0 < up <= 40  # up within 4 s (measured: 2.5 to 2.8 s over 20 seeds)
    assert error[50:].max() < 0.2  # and kept there for the last 5 s
    assert np.all(np.abs(run.controls) <= 5.0)
    assert run.costs.shape == (100,) and run.total_cost == pytest.approx(run.costs.sum())


def test_mppi_on_gymnasium_pendulum_v1_scores_at_least_minus_200():
    model_f, model_cost = gym_pendulum_model()
    returns = []
    for seed in range(10):
        env = gym.make("Pendulum-v1")  # the system controlled, stepped by the simulator adapter
        env.reset(seed=seed)
        plant, _ = simulator(env)
        run = mppi(
            model_f,
            model_cost,
            env.unwrapped.state.copy(),
            horizon=20,
            n_samples=50,
            sigma=1.0,
            temperature=1.0,
            n_steps=200,
            rng=seed,
            u_min=-2.0,
            u_max=2.0,
            plant=plant,
            vectorised=True,
        )
        # Replay the controls on a fresh copy through the Gymnasium API: the same states, the env's return.
        replay = gym.make("Pendulum-v1")
        replay.reset(seed=seed)
        rewards, states = [], []
        for u in run.controls:
            _, r, terminated, truncated, _ = replay.step(np.array([u]))
            rewards.append(r)
            states.append(replay.unwrapped.state)
        np.testing.assert_array_equal(states, run.states[1:])
        assert truncated and not terminated  # the 200-step time limit of Pendulum-v1
        assert sum(rewards) == pytest.approx(-run.total_cost, rel=1e-12)
        returns.append(sum(rewards))
    assert np.mean(returns) >= -200  # measured -135 (a good controller scores about -150)


# ----------------------------------------------------------------------
# The models
# ----------------------------------------------------------------------


def test_pendulum_model_is_the_environment_step_bit_for_bit():
    env = Pendulum()
    env.reset(seed=0, options={"noise": 3.0})
    f, cost = pendulum_model(env)
    rng = np.random.default_rng(0)
    for _ in range(200):
        action = int(rng.integers(3))
        x = env.unwrapped.state.copy()
        _, reward, *_ = env.step(action)
        u = env.controls[action]
        np.testing.assert_array_equal(f(x, u), env.unwrapped.state)
        assert float(cost(x, u)) == -reward


def test_pendulum_model_one_state_and_a_batch_give_the_same_bits():
    f, cost = pendulum_model()
    rng = np.random.default_rng(1)
    X = np.column_stack([rng.uniform(0, 2 * np.pi, 500), rng.uniform(-6, 6, 500)])
    U = rng.uniform(-5, 5, 500)
    np.testing.assert_array_equal(f(X, U), np.array([f(x, u) for x, u in zip(X, U)]))
    np.testing.assert_array_equal(cost(X, U), np.array([cost(x, u) for x, u in zip(X, U)]))


def test_gym_pendulum_model_is_the_environment_step():
    f_env, cost_env = simulator(gym.make("Pendulum-v1"))
    f, cost = gym_pendulum_model()
    rng = np.random.default_rng(2)
    X = np.column_stack([rng.uniform(-10, 10, 2000), rng.uniform(-9, 9, 2000)])  # beyond the clips too
    U = rng.uniform(-3, 3, 2000)
    np.testing.assert_array_equal(f(X, U), np.array([f_env(x, u) for x, u in zip(X, U)]))
    # the environment squares numpy scalars with libm's pow: equal to the last bit or so
    np.testing.assert_allclose(cost(X, U), np.array([cost_env(x, u) for x, u in zip(X, U)]), rtol=1e-15, atol=0)


# ----------------------------------------------------------------------
# Bad input: errors that name the argument and what was expected
# ----------------------------------------------------------------------


def test_non_callable_f_is_refused():
    with pytest.raises(TypeError, match=r"f must be a function f\(x, u\) -> x'"):
        rollout("pendulum", X0, np.zeros(3))
    with pytest.raises(TypeError, match="f must be a function"):
        mppi(None, cost_lq, X0, horizon=5, n_samples=3, sigma=1.0, temperature=1.0, n_steps=1, rng=0)
    with pytest.raises(TypeError, match="cost must be a function"):
        shooting_cost(f_lq, 3.0, None, X0, np.zeros(3))
    with pytest.raises(TypeError, match="final_cost must be a function"):
        shooting_cost(f_lq, cost_lq, "none", X0, np.zeros(3))
    with pytest.raises(TypeError, match="cost_of_u must be a function"):
        sampled_gradient([1.0], np.zeros(3), n_samples=2, sigma=0.1, rng=0)
    with pytest.raises(TypeError, match="plant must be a function"):
        mppi_lq(plant=1)


def test_wrong_shapes_of_u_and_x0_are_refused():
    with pytest.raises(ValueError, match=r"x0 must be a state vector of shape \(n,\); got shape \(1, 2\)"):
        rollout(f_lq, [[1.0, 0.0]], np.zeros(3))
    with pytest.raises(ValueError, match=r"x0 must be a state vector of shape \(n,\); got shape \(\)"):
        rollout(f_lq, 1.0, np.zeros(3))
    with pytest.raises(ValueError, match=r"u must be a control sequence of shape \(N,\) or \(N, m\).*got shape \(\)"):
        rollout(f_lq, X0, 1.0)
    with pytest.raises(ValueError, match=r"u must be a control sequence.*got shape \(2, 3, 4\)"):
        shooting_cost(f_lq, cost_lq, None, X0, np.zeros((2, 3, 4)))
    with pytest.raises(ValueError, match=r"u0 must be a control sequence.*got shape \(0,\)"):
        shooting_descent(f_lq, cost_lq, None, X0, [], alpha=0.1, n_iters=1, n_samples=1, sigma=0.1, rng=0)
    with pytest.raises(ValueError, match=r"u_bar must be a control sequence"):
        sampled_gradient(quadratic, 1.0, n_samples=2, sigma=0.1, rng=0)
    with pytest.raises(ValueError, match=r"u_init must have horizon = 5 rows"):
        mppi_lq(u_init=np.zeros(4))
    with pytest.raises(ValueError, match="x0 contains NaN"):
        rollout(f_lq, [np.nan, 0.0], np.zeros(3))
    with pytest.raises(TypeError, match="u must be a control sequence.*of numbers"):
        rollout(f_lq, X0, ["a", "b"])


def test_a_model_returning_the_wrong_shape_is_named():
    with pytest.raises(ValueError, match=r"f\(x, u\) must return the next state, shape \(2,\) like x0; got shape \(3,"):
        rollout(lambda x, u: np.zeros(3), X0, np.zeros(2))
    with pytest.raises(ValueError, match=r"cost\(x, u\) must return one number; got shape \(2,\)"):
        shooting_cost(f_lq, lambda x, u: x, None, X0, np.zeros(2))
    with pytest.raises(ValueError, match=r"with vectorised=True, f\(X, U\) must return the K next states"):
        rollout_costs(lambda x, u: x[0], cost_lq, None, X0, np.zeros((4, 3)), vectorised=True)
    with pytest.raises(ValueError, match=r"with vectorised=True, cost\(X, U\) must return K = 4 numbers"):
        rollout_costs(f_lq, lambda x, u: 1.0, None, X0, np.zeros((4, 3)), vectorised=True)


@pytest.mark.parametrize("sigma", [0.0, -1.0, np.inf, np.nan])
def test_sigma_must_be_positive(sigma):
    with pytest.raises(ValueError, match=r"sigma must be a finite number > 0"):
        sampled_gradient(quadratic, U_QUAD, n_samples=2, sigma=sigma, rng=0)
    with pytest.raises(ValueError, match=r"sigma must be a finite number > 0"):
        mppi_lq(sigma=sigma)
    with pytest.raises(ValueError, match=r"sigma must be a finite number > 0"):
        cem(f_lq, cost_lq, None, X0, np.zeros(3), n_samples=3, n_elite=1, sigma=sigma, n_iters=1, rng=0)


@pytest.mark.parametrize("temperature", [0.0, -0.5])
def test_temperature_must_be_positive(temperature):
    with pytest.raises(ValueError, match=r"temperature must be a finite number > 0; got"):
        mppi_lq(temperature=temperature)


def test_sigma_and_temperature_must_be_numbers():
    with pytest.raises(TypeError, match="sigma must be a number; got '1'"):
        sampled_gradient(quadratic, U_QUAD, n_samples=2, sigma="1", rng=0)
    with pytest.raises(TypeError, match="temperature must be a number; got True"):
        mppi_lq(temperature=True)


@pytest.mark.parametrize("n_samples", [0, -3, 2.5, True])
def test_n_samples_must_be_at_least_1(n_samples):
    with pytest.raises(ValueError, match=r"n_samples must be an integer >= 1"):
        sampled_gradient(quadratic, U_QUAD, n_samples=n_samples, sigma=0.1, rng=0)
    with pytest.raises(ValueError, match=r"n_samples must be an integer >= 1"):
        mppi_lq(n_samples=n_samples)


def test_other_counts_and_bounds_are_checked():
    with pytest.raises(ValueError, match=r"horizon must be an integer >= 1; got 0"):
        mppi_lq(horizon=0)
    with pytest.raises(ValueError, match=r"n_elite must be at most n_samples = 3; got 4"):
        cem(f_lq, cost_lq, None, X0, np.zeros(3), n_samples=3, n_elite=4, sigma=1.0, n_iters=1, rng=0)
    with pytest.raises(ValueError, match=r"u_min must be below u_max"):
        mppi_lq(u_min=1.0, u_max=-1.0)
    with pytest.raises(ValueError, match=r"alpha must be a finite number > 0"):
        shooting_descent(f_lq, cost_lq, None, X0, np.zeros(3), alpha=0.0, n_iters=1, n_samples=1, sigma=0.1, rng=0)
    with pytest.raises(TypeError, match="rng must be a numpy.random.Generator or a non-negative int seed"):
        sampled_gradient(quadratic, U_QUAD, n_samples=2, sigma=0.1, rng=np.random)
    with pytest.raises(TypeError, match="antithetic must be True or False"):
        sampled_gradient(quadratic, U_QUAD, n_samples=2, sigma=0.1, rng=0, antithetic="yes")


def test_lqr_checks_its_matrices():
    with pytest.raises(ValueError, match=r"A must be square"):
        lqr(np.zeros((2, 3)), B, Q, R, QF, 5)
    with pytest.raises(ValueError, match=r"B must have n = 2 rows to match A"):
        lqr(A, np.zeros((3, 1)), Q, R, QF, 5)
    with pytest.raises(ValueError, match=r"R must have shape \(1, 1\)"):
        lqr(A, B, Q, np.eye(2), QF, 5)
    with pytest.raises(ValueError, match="Q must be symmetric"):
        lqr(A, B, np.array([[1.0, 1.0], [0.0, 1.0]]), R, QF, 5)
    with pytest.raises(ValueError, match="R must be positive definite"):
        lqr(A, B, Q, [[0.0]], QF, 5)
    with pytest.raises(ValueError, match=r"N must be an integer >= 1"):
        lqr(A, B, Q, R, QF, 0)


def test_simulator_needs_a_settable_state_and_a_box_action_space():
    with pytest.raises(TypeError, match="env must be a gymnasium.Env"):
        simulator("Pendulum-v1")
    with pytest.raises(TypeError, match=r"env.action_space must be a Box \(continuous controls\)"):
        simulator(gym.make("CartPole-v1"))
    with pytest.raises(TypeError, match="env must keep its whole state in env.unwrapped.state"):
        simulator(gym.make("FrozenLake-v1"))
    with pytest.raises(TypeError, match="env must be Gymnasium's Pendulum-v1; got CartPoleEnv"):
        gym_pendulum_model(gym.make("CartPole-v1"))
    with pytest.raises(TypeError, match="pendulum must be an rlcourse.envs.Pendulum or None"):
        pendulum_model(gym.make("Pendulum-v1"))
