"""GridWorld: the Gymnasium API, the Russell & Norvig reward convention, and
agreement with the 4x3 MDP it shares its model with."""

import re
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils import seeding
from gymnasium.utils.env_checker import check_env

import rlcourse.envs
from rlcourse.dp import policy_evaluation_exact, value_iteration
from rlcourse.envs import GRIDWORLD_ID, GridWorld
from rlcourse.examples import russell_norvig_4x3

UP, RIGHT, DOWN, LEFT = range(4)


@pytest.mark.parametrize("render_mode", [None, "ansi", "rgb_array"])
def test_passes_gymnasium_env_checker(render_mode):
    env = gym.make(GRIDWORLD_ID, render_mode=render_mode)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the checker reports problems as warnings
        check_env(env.unwrapped)


def test_passes_env_checker_with_a_custom_layout():
    env = gym.make(
        GRIDWORLD_ID, layout=["S..#G", ".#...", "...X."], terminals={"G": 10.0, "X": -5.0}, reward=-1.0, noise=0.1
    )
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped)


def test_registration():
    env = gym.make(GRIDWORLD_ID)
    assert isinstance(env.unwrapped, GridWorld)
    assert env.spec.max_episode_steps == 100
    # Importing again (or reloading) does not register twice.
    import importlib

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        importlib.reload(rlcourse.envs)
    assert GRIDWORLD_ID in gym.registry


def test_time_limit_truncates():
    env = gym.make(GRIDWORLD_ID, noise=0.0)
    env.reset(seed=0)
    for t in range(1, 101):
        _, _, terminated, truncated, _ = env.step(LEFT)  # bump into the wall for ever
        assert not terminated
        assert truncated == (t == 100)


def test_spaces_labels_and_order_match_the_4x3_mdp():
    env = GridWorld()
    mdp = russell_norvig_4x3()
    assert env.observation_space == gym.spaces.Discrete(11)
    assert env.action_space == gym.spaces.Discrete(4)
    assert env.state_labels == env.coords == mdp.state_labels
    assert env.action_labels == mdp.action_labels == ("up", "right", "down", "left")


def test_to_mdp_equals_russell_norvig_4x3():
    mdp = GridWorld().to_mdp()
    reference = russell_norvig_4x3()
    np.testing.assert_array_equal(mdp.P, reference.P)
    np.testing.assert_allclose(mdp.R, reference.R, rtol=0, atol=1e-15)
    np.testing.assert_array_equal(mdp.terminal, reference.terminal)
    assert mdp.state_labels == reference.state_labels
    assert mdp.action_labels == reference.action_labels
    assert mdp.gamma == reference.gamma
    np.testing.assert_allclose(value_iteration(mdp).v, value_iteration(reference).v, atol=1e-12)


@pytest.mark.parametrize("reward,noise,gamma", [(-0.1, 0.0, 0.9), (0.0, 0.5, 0.99), (-1.0, 1.0, 1.0)])
def test_to_mdp_equals_russell_norvig_4x3_for_other_parameters(reward, noise, gamma):
    mdp = GridWorld(reward=reward, noise=noise).to_mdp(gamma)
    reference = russell_norvig_4x3(reward=reward, noise=noise, gamma=gamma)
    np.testing.assert_array_equal(mdp.P, reference.P)
    np.testing.assert_allclose(mdp.R, reference.R, rtol=0, atol=1e-15)
    assert mdp.gamma == gamma


def test_table_follows_the_reward_convention():
    env = GridWorld()
    s33, s43 = env.coords.index((3, 3)), env.coords.index((4, 3))
    # From (3,3), "right": 0.8 to the exit, 0.1 up (wall: stay), 0.1 down to (3,2); all pay R(3,3).
    outcomes = sorted(env.P[s33][RIGHT], key=lambda o: o[1])
    assert [(round(p, 10), env.coords[t], r, term) for p, t, r, term in outcomes] == [
        (0.1, (3, 2), -0.04, False),
        (0.1, (3, 3), -0.04, False),
        (0.8, (4, 3), -0.04, False),
    ]
    # From the exit, every action pays +1 and ends the episode.
    assert all(env.P[s43][a] == [(1.0, s43, 1.0, True)] for a in range(4))


def test_an_episode_reads_like_the_lecture_trial():
    """(1,1) -.04 -> (1,2) -.04 -> (1,3) -.04 -> (2,3) -.04 -> (3,3) -.04 -> (4,3) +1."""
    env = GridWorld(noise=0.0)
    obs, info = env.reset(seed=0)
    visited, rewards = [info["label"]], []
    for action in [UP, UP, RIGHT, RIGHT, RIGHT, UP]:
        obs, reward, terminated, truncated, info = env.step(action)
        rewards.append(reward)
        if terminated:
            break
        visited.append(info["label"])
    assert visited == [(1, 1), (1, 2), (1, 3), (2, 3), (3, 3), (4, 3)]
    assert rewards == [-0.04] * 5 + [1.0]
    assert terminated and not truncated
    assert sum(rewards) == pytest.approx(0.8)


def test_same_seed_same_rollout():
    def rollout(seed):
        env = gym.make(GRIDWORLD_ID)
        env.action_space.seed(seed)
        obs, _ = env.reset(seed=seed)
        trace = [obs]
        for _ in range(60):
            obs, reward, terminated, truncated, _ = env.step(env.action_space.sample())
            trace.append((obs, reward, terminated))
            if terminated or truncated:
                obs, _ = env.reset()
                trace.append(obs)
        return trace

    assert rollout(7) == rollout(7)
    assert rollout(7) != rollout(8)


def test_reset_uses_only_the_env_generator():
    np.random.seed(0)  # noqa: NPY002 (the global state, which must not matter)
    env = GridWorld(layout=["S.S", "S.S"])
    first = [env.reset(seed=3)[0]] + [env.reset()[0] for _ in range(20)]
    np.random.seed(1)  # noqa: NPY002 (the global state is irrelevant)
    second = [env.reset(seed=3)[0]] + [env.reset()[0] for _ in range(20)]
    assert first == second
    assert set(first) == {env.coords.index(c) for c in [(1, 1), (3, 1), (1, 2), (3, 2)]}


def test_monte_carlo_return_estimates_the_utility():
    """The mean return of the optimal policy from (1,1) is U(1,1) = 0.705 (Russell & Norvig)."""
    env = GridWorld()
    mdp = env.to_mdp()
    policy = value_iteration(mdp).policy
    u11 = policy_evaluation_exact(mdp, policy)[0]
    returns = []
    env.reset(seed=123)
    for _ in range(1000):
        obs, _ = env.reset()
        total, terminated = 0.0, False
        while not terminated:
            obs, reward, terminated, _, _ = env.step(int(policy[obs]))
            total += reward
        returns.append(total)
    standard_error = np.std(returns) / np.sqrt(len(returns))
    assert abs(np.mean(returns) - u11) < 4 * standard_error
    assert u11 == pytest.approx(0.705, abs=5e-4)


def test_custom_layout():
    env = GridWorld(layout=["..G", "S#."], terminals={"G": 5.0}, reward=-1.0, noise=0.0)
    assert env.coords == ((1, 1), (3, 1), (1, 2), (2, 2), (3, 2))
    mdp = env.to_mdp(gamma=1.0)
    v = value_iteration(mdp).v
    # From S: up, right, right to G, then the exit pays 5: -1 - 1 - 1 + 5.
    assert v[0] == pytest.approx(2.0)
    assert env.reset(seed=0)[0] == 0


def test_without_start_cell_starts_anywhere_non_terminal():
    env = GridWorld(layout=["..+", "..-"])
    starts = {env.reset(seed=s)[0] for s in range(50)}
    assert starts == {i for i, c in enumerate(env.coords) if c not in [(3, 2), (3, 1)]}


def test_ansi_render():
    env = GridWorld(render_mode="ansi", noise=0.0)
    env.reset(seed=0)
    env.step(RIGHT)
    assert env.render() == ". . . +\n. # . -\n. @ . .\n"


def test_rgb_render():
    env = GridWorld(render_mode="rgb_array")
    env.reset(seed=0)
    image = env.render()
    c = GridWorld.cell_pixels
    assert image.shape == (3 * c, 4 * c, 3) and image.dtype == np.uint8
    centre = lambda col, row: tuple(image[(3 - row) * c + c // 2, (col - 1) * c + c // 2])  # noqa: E731
    assert centre(1, 1) == GridWorld.colors["agent"]
    assert centre(2, 2) == GridWorld.colors["blocked"]
    assert centre(4, 3) == GridWorld.colors["good"]
    assert centre(4, 2) == GridWorld.colors["bad"]
    assert centre(3, 1) == GridWorld.colors["free"]


def test_render_without_mode_warns_and_returns_none():
    env = GridWorld()
    env.reset(seed=0)
    with pytest.warns(UserWarning, match="without specifying any render mode"):
        assert env.render() is None


def test_draws_are_the_draws_of_generator_choice():
    """The env samples from cumulative distributions built once; a twin generator calling
    ``choice(n, p=...)`` on the env's own table finds the same states, and both end in the same state."""
    env = GridWorld(layout=["S..+", ".#S-", "S..."], noise=0.3)
    twin, _ = seeding.np_random(11)  # the generator reset(seed=11) makes
    n_starts = len(env.initial_state_distrib)
    env.reset(seed=11)
    assert env.s == twin.choice(n_starts, p=env.initial_state_distrib)
    actions = np.random.default_rng(0).integers(4, size=5000)
    for k, a in enumerate(actions):
        outcomes = env.P[env.s][int(a)]
        i = twin.choice(len(outcomes), p=[o[0] for o in outcomes]) if len(outcomes) > 1 else 0
        s_next, reward, terminated, _, info = env.step(a if k % 2 else int(a))  # numpy and Python integers
        assert (s_next, reward, terminated, info["prob"]) == outcomes[i][1:2] + outcomes[i][2:4] + outcomes[i][:1]
        if terminated:
            env.reset()
            assert env.s == twin.choice(n_starts, p=env.initial_state_distrib)
    assert env.np_random.bit_generator.state == twin.bit_generator.state


def test_errors():
    with pytest.raises(ValueError, match="render_mode must be one of"):
        GridWorld(render_mode="human")
    env = GridWorld()
    with pytest.raises(RuntimeError, match=re.escape("call reset() before step()")):
        env.step(0)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action must be an integer in 0..3; got 4"):
        env.step(4)
    for bad in (-1, 1.0, "1", np.int64(4), None):
        with pytest.raises(ValueError, match="action must be an integer in 0..3"):
            env.step(bad)


@pytest.mark.parametrize(
    "kwargs,message",
    [
        (dict(layout=["...", ".."]), "layout row 1 (from the top) has 2 cells, the first row has 3"),
        (dict(layout=["..x", "S.+"]), "layout cell (3,2) is 'x': use '.', 'S', '#' or a key of terminals"),
        (dict(layout=["##", "##"]), "layout has no free cells"),
        (dict(layout=["++"]), "layout has no non-terminal cell to start from"),
        (dict(layout=[]), "layout must have at least one row"),
        (dict(terminals={"S": 1.0}), "terminal keys must be single characters other than"),
        (dict(noise=1.5), "noise must be in [0, 1]; got 1.5"),
        (dict(reward=float("nan")), "reward must be a finite number"),
    ],
)
def test_layout_errors(kwargs, message):
    with pytest.raises(ValueError, match=re.escape(message)):
        GridWorld(**kwargs)
