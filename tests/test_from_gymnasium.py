"""TabularMDP.from_gymnasium on Gymnasium's toy-text environments, checked
against the environments themselves (rollouts) and known answers, and its errors."""

import re

import gymnasium as gym
import numpy as np
import pytest

from rlcourse.dp import policy_iteration, value_iteration
from rlcourse.mdp import TabularMDP

TAXI = "Taxi-v4" if "Taxi-v4" in gym.registry else "Taxi-v3"
LEFT, DOWN, RIGHT, UP = range(4)  # FrozenLake's action order


def rollout_return(env, policy, seed, max_steps=10_000):
    """Undiscounted return of one episode of ``policy`` in the real environment."""
    obs, _ = env.reset(seed=seed)
    total = 0.0
    for _ in range(max_steps):
        obs, reward, terminated, truncated, _ = env.step(int(policy[obs]))
        total += reward
        if terminated or truncated:
            return total
    raise AssertionError("episode did not end")


# ----------------------------------------------------------------------
# FrozenLake
# ----------------------------------------------------------------------


@pytest.mark.parametrize("map_name", ["4x4", "8x8"])
def test_frozen_lake_terminal_states_are_holes_and_goal(map_name):
    env = gym.make("FrozenLake-v1", map_name=map_name, is_slippery=True)
    mdp = TabularMDP.from_gymnasium(env, gamma=0.99)
    desc = env.unwrapped.desc.ravel()
    np.testing.assert_array_equal(mdp.terminal, np.isin(desc, [b"H", b"G"]))
    np.testing.assert_array_equal(mdp.R[mdp.terminal], 0.0)
    n = int(np.sqrt(desc.size))
    assert mdp.n_states == n * n and mdp.n_actions == 4
    # Reward 1 is paid on the transition into the goal (the last cell).
    goal = desc.size - 1
    np.testing.assert_allclose(mdp.R[~mdp.terminal], mdp.P[~mdp.terminal][:, :, goal])
    # The two solvers agree on the converted MDP.
    np.testing.assert_allclose(value_iteration(mdp, tol=1e-10).v, policy_iteration(mdp).v, atol=1e-9)


def test_frozen_lake_slippery_transitions():
    mdp = TabularMDP.from_gymnasium(gym.make("FrozenLake-v1", map_name="4x4", is_slippery=True), gamma=1.0)
    # From 14 (bottom row, next to the goal) "right" slips down (wall: stay), right (goal) or up.
    np.testing.assert_allclose(mdp.P[14, RIGHT, [10, 14, 15]], [1 / 3, 1 / 3, 1 / 3])
    assert mdp.R[14, RIGHT] == pytest.approx(1 / 3)
    # From the start, "left" bumps into the wall twice out of three.
    np.testing.assert_allclose(mdp.P[0, LEFT, [0, 4]], [2 / 3, 1 / 3])


def test_frozen_lake_deterministic_closed_form():
    """Without slipping, the goal is 6 moves away and pays 1 on the 6th: v*(start) = gamma^5."""
    mdp = TabularMDP.from_gymnasium(gym.make("FrozenLake-v1", map_name="4x4", is_slippery=False), gamma=0.9)
    assert value_iteration(mdp, tol=1e-12).v[0] == pytest.approx(0.9**5, abs=1e-12)


def test_frozen_lake_value_matches_monte_carlo():
    """At gamma = 1, v*(start) is the probability of reaching the goal; the env agrees."""
    env = gym.make("FrozenLake-v1", map_name="4x4", is_slippery=True, max_episode_steps=10_000)
    result = value_iteration(TabularMDP.from_gymnasium(env, gamma=1.0), tol=1e-12, max_iter=100_000)
    p = result.v[0]
    assert p == pytest.approx(0.8235, abs=1e-4)
    n = 1000
    rng = np.random.default_rng(2024)
    wins = [rollout_return(env, result.policy, seed=int(seed)) for seed in rng.integers(2**31, size=n)]
    assert abs(np.mean(wins) - p) < 4 * np.sqrt(p * (1 - p) / n)


# ----------------------------------------------------------------------
# CliffWalking: termination on arrival at the goal
# ----------------------------------------------------------------------


def test_cliff_walking():
    env = gym.make("CliffWalking-v1")
    mdp = TabularMDP.from_gymnasium(env, gamma=1.0)
    assert np.flatnonzero(mdp.terminal).tolist() == [47]
    np.testing.assert_array_equal(mdp.R[47], 0.0)
    np.testing.assert_array_equal(mdp.P[47, :, 47], 1.0)
    assert mdp.R[46, 1] == -1.0  # the step into the goal still pays -1
    assert mdp.R[36, 1] == -100.0  # stepping into the cliff
    result = value_iteration(mdp)
    assert result.v[36] == -13.0  # up, 11 times right, down
    assert rollout_return(env, result.policy, seed=0) == -13.0


def test_cliff_walking_slippery_converts_and_solvers_agree():
    mdp = TabularMDP.from_gymnasium(gym.make("CliffWalkingSlippery-v1"), gamma=0.95)
    assert np.flatnonzero(mdp.terminal).tolist() == [47]
    np.testing.assert_allclose(value_iteration(mdp, tol=1e-10).v, policy_iteration(mdp).v, atol=1e-9)


# ----------------------------------------------------------------------
# Taxi: termination on a successful drop-off
# ----------------------------------------------------------------------


@pytest.fixture(scope="module")
def taxi():
    env = gym.make(TAXI)
    return env, TabularMDP.from_gymnasium(env, gamma=1.0)


def test_taxi_terminal_states_are_the_delivered_passenger(taxi):
    env, mdp = taxi
    assert (mdp.n_states, mdp.n_actions) == (500, 6)
    locs = env.unwrapped.locs
    delivered = [
        s
        for s in range(500)
        for row, col, passenger, dest in [env.unwrapped.decode(s)]
        if passenger == dest and (row, col) == locs[dest]
    ]
    assert np.flatnonzero(mdp.terminal).tolist() == delivered
    assert len(delivered) == 4


def test_taxi_optimal_returns_match_rollouts(taxi):
    """Taxi is deterministic: following the optimal policy returns exactly v*(start)."""
    env, mdp = taxi
    result = value_iteration(mdp)
    assert result.converged
    for seed in range(20):
        start, _ = env.reset(seed=seed)
        assert rollout_return(env, result.policy, seed=seed) == result.v[start]
    np.testing.assert_allclose(policy_iteration(mdp).v, result.v)


# ----------------------------------------------------------------------
# Wrapped or not, labels
# ----------------------------------------------------------------------


def test_wrapped_and_unwrapped_give_the_same_mdp():
    env = gym.make("FrozenLake-v1")
    assert env is not env.unwrapped
    a = TabularMDP.from_gymnasium(env, 0.9)
    b = TabularMDP.from_gymnasium(env.unwrapped, 0.9)
    np.testing.assert_array_equal(a.P, b.P)
    np.testing.assert_array_equal(a.R, b.R)
    assert a.state_labels == tuple(range(16)) and a.action_labels == (0, 1, 2, 3)


# ----------------------------------------------------------------------
# Errors
# ----------------------------------------------------------------------


class TableEnv:
    """The least an environment needs for from_gymnasium: a P table."""

    def __init__(self, P, initial=None):
        self.P = P
        if initial is not None:
            self.initial_state_distrib = np.asarray(initial, dtype=float)


def test_env_without_a_table_is_refused_by_name():
    with pytest.raises(TypeError, match="environment 'CartPole-v1' has no transition table"):
        TabularMDP.from_gymnasium(gym.make("CartPole-v1"), gamma=0.9)
    with pytest.raises(TypeError, match="environment object has no transition table"):
        TabularMDP.from_gymnasium(object(), gamma=0.9)


def test_malformed_entry():
    with pytest.raises(
        ValueError, match=re.escape("TableEnv.P[0][1] contains (1.0, 0); expected (p, s', r, terminated)")
    ):
        TabularMDP.from_gymnasium(TableEnv({0: {0: [(1.0, 0, 0, False)], 1: [(1.0, 0)]}}), 0.9)


def test_empty_action():
    with pytest.raises(ValueError, match=re.escape("TableEnv.P[0][1] is empty")):
        TabularMDP.from_gymnasium(TableEnv({0: {0: [(1.0, 0, 0, False)], 1: []}}), 0.9)


def test_next_state_out_of_range():
    with pytest.raises(ValueError, match=re.escape("TableEnv.P[0][0] leads to state 5, outside 0..0")):
        TabularMDP.from_gymnasium(TableEnv({0: {0: [(1.0, 5, 0, False)]}}), 0.9)


def test_states_must_have_the_same_actions():
    table = {0: {0: [(1.0, 1, 0, False)], 1: [(1.0, 1, 0, False)]}, 1: {0: [(1.0, 1, 0, False)]}}
    with pytest.raises(ValueError, match=re.escape("TableEnv.P[1] has 1 actions, P[0] has 2")):
        TabularMDP.from_gymnasium(TableEnv(table), 0.9)


def test_states_must_be_numbered_from_zero():
    with pytest.raises(ValueError, match=re.escape("TableEnv.P must be indexed by the states 0..S-1")):
        TabularMDP.from_gymnasium(TableEnv({1: {0: [(1.0, 1, 0, False)]}}), 0.9)


def test_probabilities_are_validated_by_the_mdp():
    table = {0: {0: [(0.5, 0, 0, False), (0.4, 1, 0, False)]}, 1: {0: [(1.0, 1, 0, False)]}}
    with pytest.raises(ValueError, match=re.escape("P[s=0, a=0] sums to 0.9, not 1")):
        TabularMDP.from_gymnasium(TableEnv(table), 0.9)


def test_duplicate_entries_are_added():
    table = {
        0: {0: [(0.25, 1, 4.0, False), (0.25, 1, 0.0, False), (0.5, 0, 2.0, False)]},
        1: {0: [(1.0, 1, 0.0, False)]},
    }
    mdp = TabularMDP.from_gymnasium(TableEnv(table), 0.9)
    assert mdp.P[0, 0].tolist() == [0.5, 0.5]
    assert mdp.R[0, 0] == 0.25 * 4.0 + 0.5 * 2.0


def test_termination_that_depends_on_the_transition_is_refused():
    # Entering 2 ends the episode from 0 but not from 1.
    table = {
        0: {0: [(1.0, 2, 1.0, True)], 1: [(1.0, 0, 0.0, False)]},
        1: {0: [(1.0, 2, 1.0, False)], 1: [(1.0, 0, 0.0, False)]},
        2: {0: [(1.0, 0, 0.0, False)], 1: [(1.0, 2, 0.0, False)]},
    }
    message = re.escape(
        "TableEnv: termination depends on the transition, not on the state: entering state 2 ends the "
        "episode from some states, but not from state 1 with action 0"
    )
    with pytest.raises(ValueError, match=message):
        TabularMDP.from_gymnasium(TableEnv(table), 0.9)
    # ...unless state 1 can never be visited (episodes start in 0, which
    # never leads to 1): then it is harmless.
    mdp = TabularMDP.from_gymnasium(TableEnv(table, initial=[1.0, 0.0, 0.0]), 0.9)
    assert mdp.terminal.tolist() == [False, False, True]
    # Episodes starting in 1 do visit it:
    with pytest.raises(ValueError, match=message):
        TabularMDP.from_gymnasium(TableEnv(table, initial=[0.0, 1.0, 0.0]), 0.9)


def test_reward_that_would_never_be_collected_is_refused():
    # Arriving in 1 ends the episode, but every step from 1 pays 5 and terminates.
    table = {
        0: {0: [(1.0, 1, 0.0, True)], 1: [(1.0, 0, 0.0, False)]},
        1: {0: [(1.0, 1, 5.0, True)], 1: [(1.0, 1, 5.0, True)]},
    }
    with pytest.raises(ValueError, match=re.escape("TableEnv: state 1 ends the episode on arrival (from state 0)")):
        TabularMDP.from_gymnasium(TableEnv(table), 0.9)


def test_start_state_that_ends_episodes_is_refused():
    table = {
        0: {0: [(1.0, 1, 0.0, True)], 1: [(1.0, 0, 0.0, False)]},
        1: {0: [(1.0, 0, 0.0, False)], 1: [(1.0, 0, 0.0, False)]},
    }
    with pytest.raises(ValueError, match=re.escape("TableEnv: state 1 can start an episode but also ends")):
        TabularMDP.from_gymnasium(TableEnv(table, initial=[0.5, 0.5]), 0.9)


def test_absorbing_exit_with_reward_is_a_terminal_state():
    """Kind (B): every step from 1 terminates and pays 2; its value is 2, as in R&N."""
    table = {0: {0: [(1.0, 1, -1.0, False)]}, 1: {0: [(1.0, 1, 2.0, True)]}}
    mdp = TabularMDP.from_gymnasium(TableEnv(table), 1.0)
    assert mdp.terminal.tolist() == [False, True]
    np.testing.assert_allclose(value_iteration(mdp).v, [1.0, 2.0])


def test_zero_probability_entries_do_not_decide_termination():
    table = {
        0: {0: [(1.0, 1, 0.0, False), (0.0, 1, 0.0, True)]},
        1: {0: [(1.0, 0, 0.0, False)]},
    }
    assert not TabularMDP.from_gymnasium(TableEnv(table), 0.9).terminal.any()
