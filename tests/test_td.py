"""TD(0): the lecture's worked update, both notations, bootstrapping on terminated
but not on truncated, and convergence to the exact utilities of a policy."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces
from gymnasium.wrappers import TimeLimit

from rlcourse.dp import policy_evaluation_exact, policy_iteration
from rlcourse.envs import GridWorld
from rlcourse.td import td0_policy_evaluation, td_error, td_update


class OneState(gym.Env):
    """One state, one action, reward 1 per step; terminates every step only if asked to."""

    observation_space = spaces.Discrete(1)
    action_space = spaces.Discrete(1)

    def __init__(self, terminates: bool = False):
        self.terminates = terminates
        self.P = {0: {0: [(1.0, 0, 1.0, terminates)]}}
        self.initial_state_distrib = np.array([1.0])

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        return 0, {}

    def step(self, action):
        return 0, 1.0, self.terminates, False, {}


def test_the_worked_example_of_the_lecture():
    # s = (3,1), U(s) = 0.34; s' = (3,2), U(s') = 0.48; R(s) = -0.04; gamma = 1, alpha = 0.1
    assert td_update(0.34, -0.04, 0.48, alpha=0.1, gamma=1.0) == pytest.approx(0.35)
    assert td_update(0.34, -0.04, 0.48, 0.1, 1.0) == pytest.approx(0.34 + 0.1 * (-0.04 + 0.48 - 0.34))
    assert td_error(0.34, -0.04, 0.48, 1.0) == pytest.approx(0.1)


def test_no_change_when_the_td_error_is_zero():
    # "When R(s) + gamma U(s') - U(s) = 0, U(s) will not be updated."
    assert td_update(0.5, 0.1, 0.4, alpha=0.3, gamma=1.0) == pytest.approx(0.5)


def test_cost_notation_is_the_same_update():
    # Righetti: J(x) <- J(x) + step * (g + discount * J(x') - J(x)), with alpha = discount, gamma = step.
    J, g, J_next, alpha_discount, gamma_step = 2.0, 0.5, 1.0, 0.9, 0.2
    J_new = J + gamma_step * (g + alpha_discount * J_next - J)
    U_new = td_update(-J, -g, -J_next, alpha=gamma_step, gamma=alpha_discount)
    assert U_new == pytest.approx(-J_new)


def test_td_update_works_elementwise_on_arrays():
    new = td_update(np.array([0.0, 1.0]), np.array([1.0, 0.0]), np.array([1.0, 1.0]), alpha=0.5, gamma=0.5)
    np.testing.assert_allclose(new, [0.75, 0.75])


@pytest.mark.parametrize(
    ("alpha", "gamma", "message"),
    [
        (0.0, 1.0, "alpha must be in \\(0, 1\\]; got 0.0"),
        (1.5, 1.0, "alpha must be in \\(0, 1\\]; got 1.5"),
        (0.1, 1.1, "gamma must be in \\[0, 1\\]; got 1.1"),
    ],
)
def test_td_update_rejects_bad_step_sizes(alpha, gamma, message):
    with pytest.raises(ValueError, match=message):
        td_update(0.0, 0.0, 0.0, alpha, gamma)


def test_alpha_one_on_a_deterministic_path_gives_the_exact_returns():
    env = GridWorld(noise=0.0)
    up, right = 0, 1
    policy = np.array([up, right, right, up, up, up, up, right, right, right, up])
    # With alpha = 1 each update copies r + U(s'); the exit value +1 travels one state back per episode.
    result = td0_policy_evaluation(env, policy, 6, alpha=1.0, seed=0, progress=False)
    labels = env.state_labels
    expected = {(1, 1): 0.8, (1, 2): 0.84, (1, 3): 0.88, (2, 3): 0.92, (3, 3): 0.96, (4, 3): 1.0}
    for cell, value in expected.items():
        assert result.v[labels.index(cell)] == pytest.approx(value, abs=1e-12)
    # After the first episode only the exit itself is right: TD bootstraps on the zeros it started from.
    first = result.history[0]
    assert first[labels.index((4, 3))] == pytest.approx(1.0)
    assert first[labels.index((3, 3))] == pytest.approx(-0.04)


def test_converges_to_the_exact_utilities_of_the_optimal_policy():
    env = GridWorld()
    mdp = env.to_mdp(gamma=1.0)
    pi = policy_iteration(mdp).policy
    exact = policy_evaluation_exact(mdp, pi)
    result = td0_policy_evaluation(env, pi, 3000, alpha=0.02, seed=2, progress=False)
    visited = result.visits >= 1000
    assert visited[0] and np.max(np.abs(result.v - exact)[visited]) < 0.05
    # the average over the last 1000 episodes is closer still (constant alpha keeps fluctuating)
    assert np.max(np.abs(result.history[-1000:].mean(axis=0) - exact)[visited]) < 0.03


def test_bootstraps_through_truncation_but_not_through_termination():
    # Reward 1 for ever, cut after every single step by a time limit: the state has a future,
    # U = 1 / (1 - gamma) = 2.  If truncation were treated as termination, U would be 1.
    cut = TimeLimit(OneState(terminates=False), max_episode_steps=1)
    result = td0_policy_evaluation(cut, np.zeros(1, dtype=int), 200, alpha=0.5, gamma=0.5, seed=0, progress=False)
    assert result.v[0] == pytest.approx(2.0, abs=1e-9)
    assert result.n_truncated == 200
    ends = OneState(terminates=True)
    result = td0_policy_evaluation(ends, np.zeros(1, dtype=int), 200, alpha=0.5, gamma=0.5, seed=0, progress=False)
    assert result.v[0] == pytest.approx(1.0, abs=1e-9)
    assert result.n_truncated == 0


def test_visit_count_step_size_gives_running_averages_of_targets():
    # With alpha = 1/N(s) the terminal state's estimate is the mean of its exit rewards, exactly 1.
    env = GridWorld()
    pi = policy_iteration(env.to_mdp()).policy
    result = td0_policy_evaluation(env, pi, 200, alpha="1/N", seed=0, progress=False)
    assert result.v[env.state_labels.index((4, 3))] == 1.0


def test_same_seed_same_result():
    env = gym.make("FrozenLake-v1")
    random_policy = np.full((16, 4), 0.25)
    a = td0_policy_evaluation(env, random_policy, 100, alpha=0.1, gamma=0.9, seed=5, progress=False)
    b = td0_policy_evaluation(env, random_policy, 100, alpha=0.1, gamma=0.9, seed=5, progress=False)
    c = td0_policy_evaluation(env, random_policy, 100, alpha=0.1, gamma=0.9, seed=6, progress=False)
    assert np.array_equal(a.history, b.history) and np.array_equal(a.episode_lengths, b.episode_lengths)
    assert not np.array_equal(a.episode_lengths, c.episode_lengths)


def test_bad_arguments():
    env = GridWorld()
    pi = np.zeros(11, dtype=int)
    with pytest.raises(ValueError, match="alpha must be in \\(0, 1\\]; got 0"):
        td0_policy_evaluation(env, pi, 1, alpha=0, seed=0)
    with pytest.raises(ValueError, match="alpha: unknown schedule name 'harmonic'"):
        td0_policy_evaluation(env, pi, 1, alpha="harmonic", seed=0)
    with pytest.raises(ValueError, match="gamma must be in \\[0, 1\\]; got -0.5"):
        td0_policy_evaluation(env, pi, 1, alpha=0.1, gamma=-0.5, seed=0)
    with pytest.raises(ValueError, match="n_episodes must be a non-negative integer; got -3"):
        td0_policy_evaluation(env, pi, -3, alpha=0.1, seed=0)
    with pytest.raises(TypeError, match="seed must be a numpy.random.Generator or a non-negative int seed"):
        td0_policy_evaluation(env, pi, 1, alpha=0.1, seed="zero")
    with pytest.raises(TypeError, match="observation_space must be Discrete"):
        td0_policy_evaluation("CartPole-v1", np.zeros(1, dtype=int), 1, alpha=0.1, seed=0)
