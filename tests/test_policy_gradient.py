"""Tests of rlcourse.policy_gradient: the exact gradient, REINFORCE's estimate, the learners, bad input."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.wrappers import TimeLimit
from tabular_env import Tabular

from rlcourse.dp import optimal_actions, policy_evaluation_exact, value_iteration
from rlcourse.envs import GridWorld
from rlcourse.examples import random_mdp, russell_norvig_4x3, two_state
from rlcourse.policy_gradient import (
    _sample,
    _softmax_row,
    actor_critic,
    episode_gradients,
    exact_policy_gradient,
    gaussian_reinforce,
    policy_value,
    reinforce,
    softmax_policy,
)


def one_state(terminates: bool) -> Tabular:
    """Reward 1 for ever in one state (or once, if the step terminates); two actions that do the same."""
    return Tabular({0: {a: [(1.0, 0, 1.0, terminates)] for a in range(2)}}, [1.0])


def bandit(rewards) -> Tabular:
    """One state; action a pays rewards[a] and ends the episode."""
    return Tabular({0: {a: [(1.0, 0, float(r), True)] for a, r in enumerate(rewards)}}, [1.0])


# ----------------------------------------------------------------------
# The softmax policy and the exact gradient
# ----------------------------------------------------------------------


def test_softmax_policy_is_normalised_and_shift_invariant():
    theta = np.random.default_rng(0).normal(0, 3, (5, 4))
    pi = softmax_policy(theta)
    np.testing.assert_allclose(pi.sum(axis=1), 1.0, atol=1e-15)
    np.testing.assert_allclose(softmax_policy(theta + np.arange(5)[:, None] * 100.0), pi, rtol=1e-12)
    assert np.all(np.isfinite(softmax_policy([[1000.0, 0.0]])))  # no overflow


def test_the_loop_softmax_and_sampler_agree_with_numpy():
    theta = np.random.default_rng(1).normal(0, 2, 6)
    np.testing.assert_allclose(_softmax_row(theta.tolist()), softmax_policy(theta[None])[0], rtol=1e-14)
    rng = np.random.default_rng(2)
    p = [0.1, 0.6, 0.3]
    counts = np.bincount([_sample(p, rng) for _ in range(20_000)], minlength=3) / 20_000
    np.testing.assert_allclose(counts, p, atol=0.015)
    assert _sample([0.0, 1.0], rng) == 1 and _sample([1.0, 0.0], rng) == 0


def finite_difference_gradient(mdp, theta, start, h=1e-5):
    grad = np.zeros_like(theta)
    for index in np.ndindex(theta.shape):
        e = np.zeros_like(theta)
        e[index] = h
        grad[index] = (policy_value(mdp, theta + e, start) - policy_value(mdp, theta - e, start)) / (2 * h)
    return grad


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_exact_gradient_equals_finite_differences_on_random_mdps(seed):
    rng = np.random.default_rng(seed)
    mdp = random_mdp(6, 3, rng, gamma=0.9)
    theta = rng.normal(0, 1, (6, 3))
    start = rng.dirichlet(np.ones(6))
    for mu in (start, None, 2):
        exact = exact_policy_gradient(mdp, theta, start=mu)
        np.testing.assert_allclose(exact, finite_difference_gradient(mdp, theta, mu), atol=1e-6, rtol=0)


def test_exact_gradient_with_terminal_states_and_gamma_1():
    mdp = russell_norvig_4x3()  # gamma = 1: every softmax policy reaches an exit
    theta = np.random.default_rng(3).normal(0, 1, (11, 4))
    exact = exact_policy_gradient(mdp, theta, start=0)
    np.testing.assert_allclose(exact, finite_difference_gradient(mdp, theta, 0), atol=1e-6, rtol=0)
    np.testing.assert_allclose(exact[mdp.terminal], 0.0, atol=1e-15)  # an exit pays the same for every action


def test_exact_gradient_on_a_sparse_mdp_is_the_dense_one():
    dense = random_mdp(8, 3, 4, gamma=0.8, n_successors=3)
    sparse = random_mdp(8, 3, 4, gamma=0.8, n_successors=3, sparse=True)
    theta = np.random.default_rng(5).normal(0, 1, (8, 3))
    np.testing.assert_allclose(exact_policy_gradient(sparse, theta), exact_policy_gradient(dense, theta), atol=1e-12)


def test_the_two_state_gradient_by_hand():
    # Uniform policy, gamma = 0.9, start in A.  v solves v = r_pi + 0.9 P_pi v with r_pi = (-0.5, 0.5)
    # and P_pi = all 0.5: v = (-0.5, 0.5) (the chain mixes evenly; see policy_evaluation_exact).
    mdp = two_state(gamma=0.9)
    grad = exact_policy_gradient(mdp, np.zeros((2, 2)), start=0)
    v = np.array([-0.5, 0.5])
    q = mdp.R + 0.9 * mdp.P @ v  # (S, A)
    d = np.linalg.solve(np.eye(2) - 0.9 * np.full((2, 2), 0.5).T, [1.0, 0.0])
    np.testing.assert_allclose(grad, d[:, None] * 0.5 * (q - v[:, None]), atol=1e-12)
    np.testing.assert_allclose(grad.sum(axis=1), 0.0, atol=1e-15)


def test_exact_gradient_ascent_finds_the_optimal_policy_of_the_4x3_world():
    mdp = russell_norvig_4x3(gamma=0.9)
    theta = np.zeros((11, 4))
    for _ in range(300):
        theta = theta + 20.0 * exact_policy_gradient(mdp, theta)
    best = optimal_actions(value_iteration(mdp).q, atol=1e-9)
    pi = softmax_policy(theta)
    assert all(best[s, pi[s].argmax()] for s in range(11))
    J_star = value_iteration(mdp).v.mean()
    assert policy_value(mdp, theta) == pytest.approx(J_star, abs=0.02)


# ----------------------------------------------------------------------
# REINFORCE's estimate: unbiased, and a baseline reduces its variance
# ----------------------------------------------------------------------

GAMMA = 0.9
THETA = np.random.default_rng(0).normal(0, 0.5, (11, 4))  # a policy that visits every state often


@pytest.fixture(scope="module")
def estimates():
    """REINFORCE's estimates at THETA from 1000 episodes of the 4x3 world, without and with the baseline v_pi."""
    env = GridWorld()  # no time limit: every episode ends in an exit
    mdp = env.to_mdp(gamma=GAMMA)
    v = policy_evaluation_exact(mdp, softmax_policy(THETA))
    exact = exact_policy_gradient(mdp, THETA, start=env.initial_state_distrib)
    plain = episode_gradients(env, THETA, 1000, gamma=GAMMA, seed=1)
    with_v = episode_gradients(env, THETA, 1000, gamma=GAMMA, seed=1, baseline=v)
    return exact, plain, with_v


def test_reinforce_estimate_agrees_with_the_exact_gradient_within_4_standard_errors(estimates):
    exact, *runs = estimates
    for est in runs:
        se = est.std(axis=0, ddof=1) / np.sqrt(len(est))
        # entries of zero variance (the exits, with the exact baseline) must be exact
        assert np.all(np.abs(est.mean(axis=0) - exact) <= 4 * se + 1e-12)  # measured: 1.7 and 2.6 se at most


def test_a_baseline_reduces_the_variance_of_the_estimate(estimates):
    _, plain, with_v = estimates
    ratio = with_v.var(axis=0, ddof=1).sum() / plain.var(axis=0, ddof=1).sum()
    assert ratio < 0.5  # measured: 0.17 to 0.21 over seeds 1-10, a factor of 5


def test_the_estimate_refuses_truncated_episodes():
    with pytest.raises(ValueError, match="an episode was truncated"):
        episode_gradients(TimeLimit(GridWorld(), 2), np.zeros((11, 4)), 50, gamma=0.9, seed=0)


# ----------------------------------------------------------------------
# The learners
# ----------------------------------------------------------------------

EXPLORING_4X3 = ("...+", ".#.-", "....")  # the 4x3 world with every free cell a start


def greedy_run(env, policy, cap=100):
    """Return of the greedy policy from the start, and whether it reached a terminal state within cap steps."""
    s, _ = env.reset(seed=0)
    total = 0.0
    for _ in range(cap):
        s, r, terminated, truncated, _ = env.step(int(policy[s]))
        total += r
        if terminated:
            return total, True
    return total, False


def test_actor_critic_on_cliff_walking_reaches_the_goal_in_every_seed():
    env = gym.make("CliffWalking-v1")
    results = [
        greedy_run(env, actor_critic(env, 150, alpha_actor=0.1, alpha_critic=0.2, gamma=1.0, seed=seed).policy)
        for seed in range(20)
    ]
    returns = np.array([r for r, _ in results])
    assert all(reached for _, reached in results)  # measured: 20 / 20 (and 60 / 60 over seeds 0-59)
    assert (returns >= -17).sum() >= 15  # measured: 20 / 20 (60 / 60); the optimal path scores -13


def test_actor_critic_on_the_4x3_world_is_optimal_in_at_least_18_of_20_seeds():
    env = GridWorld(layout=EXPLORING_4X3)
    best = optimal_actions(value_iteration(env.to_mdp(gamma=0.9), tol=1e-12).q, atol=1e-9)
    optimal = [
        all(
            best[s, a]
            for s, a in enumerate(
                actor_critic(env, 500, alpha_actor=0.5, alpha_critic=0.1, gamma=0.9, seed=seed).policy
            )
        )
        for seed in range(20)
    ]
    assert sum(optimal) >= 18  # measured: 20 / 20 for seeds 0-19 and 40-59, 19 / 20 for 20-39


def test_reinforce_improves_the_policy_value_of_the_4x3_world():
    env = GridWorld()
    mdp = env.to_mdp(gamma=GAMMA)
    mu = env.initial_state_distrib
    J0 = policy_value(mdp, np.zeros((11, 4)), mu)
    J_star = value_iteration(mdp).v @ mu
    for baseline in (False, True):
        result = reinforce(env, 300, alpha=1.0, gamma=GAMMA, baseline=baseline, seed=0)
        J = policy_value(mdp, result.theta, mu)
        assert J0 < J <= J_star
        assert J > J0 + 0.8 * (J_star - J0)
        assert (result.v is None) == (not baseline)


def test_reinforce_on_a_bandit_prefers_the_best_arm():
    result = reinforce(bandit([0.0, 1.0, 0.5]), 300, alpha=0.5, gamma=1.0, baseline=True, seed=0)
    assert result.policy.tolist() == [1] and result.probabilities[0, 1] > 0.9
    assert result.v[0] == pytest.approx(result.episode_returns[-50:].mean(), abs=0.1)


@pytest.mark.parametrize("learner", ["reinforce", "actor_critic"])
def test_a_time_limit_is_not_a_terminal_state(learner):
    # Reward 1 for ever, cut after every step: v = 1 / (1 - gamma) = 2 with the bootstrap, 1 without.
    def run(env):
        if learner == "reinforce":
            return reinforce(env, 300, alpha=0.1, gamma=0.5, baseline=True, alpha_baseline=0.5, seed=0)
        return actor_critic(env, 300, alpha_actor=0.1, alpha_critic=0.5, gamma=0.5, seed=0)

    cut = run(TimeLimit(one_state(terminates=False), max_episode_steps=1))
    assert cut.v[0] == pytest.approx(2.0, abs=1e-9)
    assert cut.episode_lengths.tolist() == [1] * 300
    ends = run(one_state(terminates=True))
    assert ends.v[0] == pytest.approx(1.0, abs=1e-9)


def test_the_same_seed_reproduces_the_run_bit_for_bit():
    for learner, kwargs in (
        (reinforce, dict(alpha=0.5, baseline=True)),
        (actor_critic, dict(alpha_actor=0.5, alpha_critic=0.1)),
    ):
        a = learner(GridWorld(), 100, gamma=0.9, seed=7, **kwargs)
        b = learner(GridWorld(), 100, gamma=0.9, seed=np.random.default_rng(7), **kwargs)
        c = learner(GridWorld(), 100, gamma=0.9, seed=8, **kwargs)
        np.testing.assert_array_equal(a.theta, b.theta)
        np.testing.assert_array_equal(a.episode_returns, b.episode_returns)
        assert not np.array_equal(a.theta, c.theta)
        assert a.n_steps == a.episode_lengths.sum()
        with pytest.raises(ValueError, match="read-only"):
            a.theta[0, 0] = 1.0


# ----------------------------------------------------------------------
# A continuous action: the linear-Gaussian policy on Pendulum-v1
# ----------------------------------------------------------------------

UPRIGHT = {"x_init": 0.5, "y_init": 0.2}  # Pendulum-v1 has 0 upright; starts within 0.5 rad and 0.2 rad/s


def pendulum_features(obs):
    return obs[1], obs[2] / 8  # sin(theta), theta_dot / max_speed: near upright, w . phi is a PD controller


def baseline_features(obs):
    return 1.0, obs[1] * obs[1], obs[2] * obs[2] / 64, 1.0 - obs[0]


def deterministic_return(env, w, seeds=range(100, 110)):
    returns = []
    for seed in seeds:
        obs, _ = env.reset(seed=seed, options=UPRIGHT)
        total, done = 0.0, False
        while not done:
            phi = pendulum_features(obs)
            obs, r, terminated, truncated, _ = env.step(np.array([w[0] * phi[0] + w[1] * phi[1]]))
            total += r
            done = terminated or truncated
        returns.append(total)
    return float(np.mean(returns))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_gaussian_reinforce_learns_to_balance_the_pendulum(seed):
    # gravity halved: the torque limit 2 holds the pendulum up to 0.8 rad (at g = 10, 0.4 rad)
    env = gym.make("Pendulum-v1", max_episode_steps=30, g=5.0)
    result = gaussian_reinforce(
        env,
        100,
        features=pendulum_features,
        alpha=0.03,
        gamma=0.95,
        sigma=0.5,
        seed=seed,
        alpha_baseline=0.5,
        baseline_features=baseline_features,
        reset_options=UPRIGHT,
    )
    assert result.w_history.shape == (101, 2) and result.episode_returns.shape == (100,)
    zero = deterministic_return(env, [0.0, 0.0])  # falls over
    learned = deterministic_return(env, result.w)
    assert zero < -100 and learned > -20  # measured: -110 and -1.4 to -4.6 in 29 of seeds 0-29 (-175 in one)
    assert result.w[0] < -3  # push against the angle (measured -4 to -7.5)


def test_gaussian_reinforce_reports_a_divergence():
    env = gym.make("Pendulum-v1", max_episode_steps=30)
    with pytest.raises(RuntimeError, match="the weights diverged in episode"):
        gaussian_reinforce(env, 50, features=lambda o: (o[1], o[2]), alpha=1e306, gamma=0.95, sigma=0.5, seed=0)


# ----------------------------------------------------------------------
# Bad input
# ----------------------------------------------------------------------


def test_a_continuous_env_is_refused_by_the_tabular_methods():
    for call in (
        lambda: reinforce("Pendulum-v1", 1, alpha=0.1, gamma=0.9, baseline=False, seed=0),
        lambda: actor_critic("Pendulum-v1", 1, alpha_actor=0.1, alpha_critic=0.1, gamma=0.9, seed=0),
        lambda: episode_gradients("Pendulum-v1", np.zeros((1, 1)), 1, gamma=0.9, seed=0),
    ):
        with pytest.raises(TypeError, match=r"env.observation_space must be Discrete .* for a tabular method"):
            call()


def test_a_discrete_action_env_is_refused_by_the_gaussian_learner():
    with pytest.raises(TypeError, match=r"env.action_space must be a Box of one number"):
        gaussian_reinforce("CartPole-v1", 1, features=lambda o: o, alpha=0.1, gamma=0.9, sigma=1.0, seed=0)


def test_step_sizes_discounts_and_flags_are_checked():
    env = GridWorld()
    with pytest.raises(ValueError, match=r"alpha must be a finite number > 0; got 0"):
        reinforce(env, 1, alpha=0, gamma=0.9, baseline=False, seed=0)
    with pytest.raises(ValueError, match=r"alpha_critic must be a finite number > 0; got -0.1"):
        actor_critic(env, 1, alpha_actor=0.1, alpha_critic=-0.1, gamma=0.9, seed=0)
    with pytest.raises(ValueError, match=r"gamma must be in \[0, 1\]; got 1.5"):
        actor_critic(env, 1, alpha_actor=0.1, alpha_critic=0.1, gamma=1.5, seed=0)
    with pytest.raises(TypeError, match="baseline must be True or False"):
        reinforce(env, 1, alpha=0.1, gamma=0.9, baseline="v", seed=0)
    with pytest.raises(ValueError, match="n_episodes must be a non-negative integer"):
        reinforce(env, -1, alpha=0.1, gamma=0.9, baseline=False, seed=0)
    with pytest.raises(TypeError, match="seed must be a numpy.random.Generator or a non-negative int seed"):
        actor_critic(env, 1, alpha_actor=0.1, alpha_critic=0.1, gamma=0.9, seed="zero")
    with pytest.raises(ValueError, match=r"sigma must be a finite number > 0"):
        gaussian_reinforce("Pendulum-v1", 1, features=lambda o: o, alpha=0.1, gamma=0.9, sigma=0.0, seed=0)
    with pytest.raises(TypeError, match="features must be a function"):
        gaussian_reinforce("Pendulum-v1", 1, features=None, alpha=0.1, gamma=0.9, sigma=1.0, seed=0)


def test_theta_start_and_baseline_shapes_are_checked():
    mdp = two_state()
    with pytest.raises(ValueError, match=r"theta must have shape \(S, A\) = \(2, 2\); got \(2, 3\)"):
        exact_policy_gradient(mdp, np.zeros((2, 3)))
    with pytest.raises(ValueError, match=r"theta must be a table of preferences theta\[s, a\], shape \(S, A\)"):
        softmax_policy(np.zeros(3))
    with pytest.raises(ValueError, match=r"start must be a state index in 0..1; got 5"):
        policy_value(mdp, np.zeros((2, 2)), start=5)
    with pytest.raises(ValueError, match=r"start must be a probability distribution of shape \(2,\)"):
        exact_policy_gradient(mdp, np.zeros((2, 2)), start=[0.5, 0.6])
    with pytest.raises(TypeError, match="mdp must be a TabularMDP"):
        exact_policy_gradient(GridWorld(), np.zeros((11, 4)))
    with pytest.raises(ValueError, match=r"baseline must have shape \(11,\), one value per state"):
        episode_gradients(GridWorld(), np.zeros((11, 4)), 1, gamma=0.9, seed=0, baseline=np.zeros(3))
    with pytest.raises(ValueError, match=r"theta must have shape \(S, A\) = \(11, 4\)"):
        episode_gradients(GridWorld(), np.zeros((4, 11)), 1, gamma=0.9, seed=0)
