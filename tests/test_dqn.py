"""Tests of rlcourse.dqn: the replay memory, the target network schedule, the TD target
and its gradient, bootstrapping through truncation, learning CartPole, reproducibility,
and every error path."""

from __future__ import annotations

import dataclasses

import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces

import rlcourse.envs  # noqa: F401  (registers rlcourse/Pendulum-v0)
from rlcourse import nn
from rlcourse.dqn import (
    DQNConfig,
    ReplayMemory,
    Transitions,
    check_env_spaces,
    dqn,
    evaluate,
    linear_epsilon,
    td_loss_and_gradients,
    td_targets,
)

# ----------------------------------------------------------------------
# Small environments with known answers
# ----------------------------------------------------------------------


class CountdownEnv(gym.Env):
    """Reward 1 on every step; the episode lasts ``horizon`` steps.

    ``ends="truncate"``: the process itself goes on forever (a constant
    observation, never terminated) and only a TimeLimit cuts it, so the true
    value of every action is ``1 / (1 - gamma)``.  ``ends="terminate"``: the
    observation is a one-hot of the steps left and the last step terminates,
    so with ``k`` steps left the value is ``(1 - gamma^k) / (1 - gamma)``.
    """

    metadata = {"render_modes": []}

    def __init__(self, horizon: int = 4, ends: str = "truncate") -> None:
        self.horizon, self.ends = horizon, ends
        self.observation_space = spaces.Box(0.0, 1.0, (horizon + 1,), np.float64)
        self.action_space = spaces.Discrete(2)

    def _obs(self) -> np.ndarray:
        obs = np.zeros(self.horizon + 1)
        if self.ends == "terminate":
            obs[self.left] = 1.0
        return obs

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.left = self.horizon
        return self._obs(), {}

    def step(self, action):
        self.left -= 1
        terminated = self.ends == "terminate" and self.left == 0
        return self._obs(), 1.0, terminated, False, {}


class BadObsEnv(gym.Env):
    """Declares a (3,) Box but returns observations of another shape, or NaN."""

    def __init__(self, shape=(2,), value=0.0) -> None:
        self.observation_space = spaces.Box(-1.0, 1.0, (3,), np.float64)
        self.action_space = spaces.Discrete(2)
        self.shape, self.value = shape, value

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        return np.zeros(3), {}

    def step(self, action):
        return np.full(self.shape, self.value), 0.0, False, False, {}


class ShiftedActionsEnv(gym.Env):
    """``Discrete(3, start=-1)``: actions -1, 0, 1; remembers what it received."""

    def __init__(self) -> None:
        self.observation_space = spaces.Box(-1.0, 1.0, (1,), np.float64)
        self.action_space = spaces.Discrete(3, start=-1)
        self.seen: set[int] = set()

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        return np.zeros(1), {}

    def step(self, action):
        assert self.action_space.contains(action), action
        self.seen.add(int(action))
        return np.zeros(1), float(action), False, False, {}


TINY = dict(hidden=(8,), batch_size=4, learning_starts=0, replay_capacity=100, epsilon_decay_steps=50)

# ----------------------------------------------------------------------
# Replay memory
# ----------------------------------------------------------------------


def fill(memory: ReplayMemory, n: int) -> None:
    for t in range(n):
        memory.add([t, -t], t % 3, float(t), [t + 1, -t - 1], t % 5 == 4)


def test_replay_memory_keeps_at_most_capacity_and_overwrites_the_oldest():
    memory = ReplayMemory(capacity=5, obs_dim=2)
    fill(memory, 3)
    assert len(memory) == 3 and memory.position == 3
    assert memory.rewards.tolist() == [0.0, 1.0, 2.0]
    fill(memory, 0)
    for t in range(3, 7):  # 7 transitions in a memory of 5: 0 and 1 are overwritten, in slots 0 and 1
        memory.add([t, -t], t % 3, float(t), [t + 1, -t - 1], t % 5 == 4)
    assert len(memory) == 5 and memory.position == 2
    assert memory.rewards.tolist() == [5.0, 6.0, 2.0, 3.0, 4.0]
    assert memory.obs[:, 0].tolist() == [5.0, 6.0, 2.0, 3.0, 4.0]
    assert memory.next_obs[:, 1].tolist() == [-6.0, -7.0, -3.0, -4.0, -5.0]
    assert memory.actions.tolist() == [2, 0, 2, 0, 1]
    assert memory.terminated.tolist() == [False, False, False, False, True]


def test_replay_memory_is_preallocated():
    memory = ReplayMemory(capacity=1000, obs_dim=4)
    memory.add(np.ones(4), 0, 1.0, np.ones(4), False)
    first = memory.obs
    for _ in range(1500):
        memory.add(np.ones(4), 1, 1.0, np.ones(4), False)
    assert np.shares_memory(first, memory.obs)  # the same buffer, written in place
    assert memory.obs.shape == (1000, 4)
    with pytest.raises(ValueError):
        memory.obs[0, 0] = 5.0  # read-only views


def test_replay_sampling_is_uniform():
    memory = ReplayMemory(capacity=10, obs_dim=2)
    fill(memory, 10)
    rng = np.random.default_rng(0)
    counts = np.zeros(10)
    for _ in range(2000):
        batch = memory.sample(32, rng)
        np.add.at(counts, batch.rewards.astype(int), 1)
    expected = counts.sum() / 10
    chi2 = ((counts - expected) ** 2 / expected).sum()
    assert chi2 < 27.88  # the 0.999 quantile of chi-square with 9 degrees of freedom


def test_replay_sampling_draws_only_stored_transitions_and_keeps_rows_together():
    memory = ReplayMemory(capacity=100, obs_dim=2)
    fill(memory, 7)
    batch = memory.sample(500, np.random.default_rng(1))
    assert set(batch.rewards.tolist()) == set(range(7))  # all seven seen, nothing from empty slots
    t = batch.rewards
    np.testing.assert_array_equal(batch.obs, np.column_stack([t, -t]))
    np.testing.assert_array_equal(batch.next_obs, np.column_stack([t + 1, -t - 1]))
    np.testing.assert_array_equal(batch.actions, t.astype(int) % 3)
    np.testing.assert_array_equal(batch.terminated, t.astype(int) % 5 == 4)
    batch.obs[0, 0] = 99.0  # samples are copies
    assert 99.0 not in memory.obs


def test_replay_sampling_is_reproducible_from_the_seed():
    memory = ReplayMemory(capacity=50, obs_dim=2)
    fill(memory, 50)
    a = memory.sample(16, np.random.default_rng(3))
    b = memory.sample(16, np.random.default_rng(3))
    c = memory.sample(16, np.random.default_rng(4))
    assert np.array_equal(a.rewards, b.rewards)
    assert not np.array_equal(a.rewards, c.rewards)


# ----------------------------------------------------------------------
# One function per equation
# ----------------------------------------------------------------------


def test_linear_epsilon_schedule():
    assert linear_epsilon(0, 1.0, 0.1, 1000) == 1.0
    assert linear_epsilon(250, 1.0, 0.1, 1000) == pytest.approx(0.775)
    assert linear_epsilon(1000, 1.0, 0.1, 1000) == pytest.approx(0.1)
    assert linear_epsilon(10**6, 1.0, 0.1, 1000) == pytest.approx(0.1)  # the floor


def test_epsilon_one_gives_uniformly_random_actions():
    env = ShiftedActionsEnv()
    config = DQNConfig(total_steps=300, epsilon_start=1.0, epsilon_end=1.0, **TINY)
    dqn(gym.wrappers.TimeLimit(env, 10), config, seed=0, progress=False)
    assert env.seen == {-1, 0, 1}  # and the Discrete start offset is respected


def test_td_targets_bootstrap_only_when_not_terminated():
    rewards = np.array([1.0, -2.0, 0.5])
    next_q = np.array([[3.0, 4.0], [10.0, -1.0], [7.0, 7.0]])
    terminated = np.array([False, False, True])
    np.testing.assert_allclose(td_targets(rewards, next_q, terminated, 0.9), [1 + 3.6, -2 + 9.0, 0.5])
    np.testing.assert_allclose(td_targets(rewards, next_q, terminated, 0.0), rewards)


@pytest.mark.parametrize("loss", ["mse", "huber"])
def test_td_gradient_matches_finite_differences_with_the_target_held_fixed(loss):
    rng = np.random.default_rng(0)
    net = nn.init_mlp([3, 6, 4], rng=1)
    target = nn.init_mlp([3, 6, 4], rng=2)
    batch = Transitions(
        rng.normal(size=(5, 3)),
        rng.integers(0, 4, 5),
        3 * rng.normal(size=5),
        rng.normal(size=(5, 3)),
        np.array([False, True, False, False, True]),
    )
    _, grads = td_loss_and_gradients(net, target, batch, 0.9, loss)
    theta = net.flat_params()
    numeric = np.zeros_like(theta)
    eps = 1e-6
    for j in range(theta.size):
        saved = theta[j]
        theta[j] = saved + eps
        plus = td_loss_and_gradients(net, target, batch, 0.9, loss)[0]
        theta[j] = saved - eps
        minus = td_loss_and_gradients(net, target, batch, 0.9, loss)[0]
        theta[j] = saved
        numeric[j] = (plus - minus) / (2 * eps)
    exact = grads.flat()
    assert np.linalg.norm(exact - numeric) / (np.linalg.norm(exact) + np.linalg.norm(numeric)) < 1e-6
    # Only the actions taken get a gradient at the output: the columns of the last bias
    # for actions that never occur in the batch are zero.
    unused = sorted(set(range(4)) - set(batch.actions.tolist()))
    assert np.all(grads.biases[-1][unused] == 0)


# ----------------------------------------------------------------------
# Target network
# ----------------------------------------------------------------------


def test_target_network_changes_only_every_C_steps():
    C = 4
    config = dict(TINY, target_update=C)
    env = gym.make("CartPole-v1")
    runs = [dqn(env, DQNConfig(total_steps=t, **config), seed=0, progress=False) for t in range(1, 3 * C + 2)]
    initial = nn.init_mlp([4, 8, 2], rng=np.random.default_rng(0))  # what dqn draws first from the seed
    for t, run in enumerate(runs, start=1):
        target, online = run.target_net.flat_params(), run.net.flat_params()
        if t % C == 0:
            assert np.array_equal(target, online), t  # just copied
        previous = runs[t - 2].target_net.flat_params() if t > 1 else initial.flat_params()
        if t % C != 0:
            assert np.array_equal(target, previous), t  # unchanged between copies
            assert not np.array_equal(target, online), t  # while the online network keeps learning
        else:
            assert not np.array_equal(target, previous), t
        if t > 1:
            assert not np.array_equal(online, runs[t - 2].net.flat_params()), t  # one update per step


def test_without_target_network_there_is_none():
    result = dqn(gym.make("CartPole-v1"), DQNConfig(total_steps=20, target_update=None, **TINY), seed=0, progress=False)
    assert result.target_net is None


# ----------------------------------------------------------------------
# Bootstrap on terminated, never on truncated
# ----------------------------------------------------------------------

BOOTSTRAP = dict(
    total_steps=3000,
    gamma=0.5,
    hidden=(16,),
    lr=3e-3,
    learning_starts=100,
    target_update=100,
    epsilon_decay_steps=100,
    epsilon_end=0.5,
    replay_capacity=1000,
)  # off-policy: try both actions often


@pytest.mark.parametrize("replay", [True, False])
def test_time_limit_truncation_is_bootstrapped_through(replay):
    # Reward 1 forever, cut every 4 steps by a TimeLimit: Q = 1 / (1 - 0.5) = 2 for both actions.
    # Treating the cut as a termination would learn 1 + 0.5 (3/4) Q, i.e. Q = 1.6.
    env = gym.wrappers.TimeLimit(CountdownEnv(4, "truncate"), max_episode_steps=4)
    result = dqn(env, DQNConfig(replay=replay, **BOOTSTRAP), seed=0, progress=False)
    assert (result.episode_lengths == 4).all()
    q = nn.predict(result.net, np.zeros((1, 5)))[0]
    np.testing.assert_allclose(q, [2.0, 2.0], atol=0.05)


@pytest.mark.parametrize("replay", [True, False])
def test_termination_stops_the_bootstrap(replay):
    # k steps left, then the episode terminates: Q = (1 - 0.5^k) / (1 - 0.5) = 1.875, 1.75, 1.5, 1.
    env = gym.wrappers.TimeLimit(CountdownEnv(4, "terminate"), max_episode_steps=100)
    result = dqn(env, DQNConfig(replay=replay, **BOOTSTRAP), seed=0, progress=False)
    q = nn.predict(result.net, np.eye(5)[[4, 3, 2, 1]])
    expected = np.array([1.875, 1.75, 1.5, 1.0])
    np.testing.assert_allclose(q, np.column_stack([expected, expected]), atol=0.05)


# ----------------------------------------------------------------------
# Learning, reproducibility
# ----------------------------------------------------------------------


@pytest.mark.slow  # 20,000 steps of training: about 15 s
def test_dqn_learns_cartpole():
    # The default configuration but half its 40 000 steps (exploration still decays over the first
    # 10 000), seed 0: the greedy policy balances for 172 steps on average over 10 evaluation
    # episodes, the last 20 training episodes for 200. A random policy lasts about 22 steps; the
    # untrained network about 9. (With all 40 000 steps: 226; seeds 1-3: 256, 229, 282.)
    env = gym.make("CartPole-v1")
    result = dqn(env, DQNConfig(total_steps=20_000), seed=0, progress=False)
    greedy = evaluate(env, result.net, episodes=10, seed=100)
    untrained = evaluate(env, nn.init_mlp([4, 64, 64, 2], rng=0), episodes=10, seed=100)
    assert greedy.mean() >= 150
    assert untrained.mean() < 30
    assert result.episode_returns[-20:].mean() >= 100  # training episodes too (epsilon = 0.05)
    assert result.steps == 20_000 and result.episode_ends[-1] <= 20_000
    assert result.episode_lengths.sum() == result.episode_ends[-1]
    np.testing.assert_array_equal(result.episode_returns, result.episode_lengths)  # reward 1 per step


def test_same_seed_same_run_bit_for_bit():
    config = DQNConfig(total_steps=1500, learning_starts=200, target_update=100)
    a = dqn(gym.make("CartPole-v1"), config, seed=11, progress=False)
    b = dqn(gym.make("CartPole-v1"), config, seed=np.random.default_rng(11), progress=False)
    c = dqn(gym.make("CartPole-v1"), config, seed=12, progress=False)
    assert np.array_equal(a.net.flat_params(), b.net.flat_params())
    assert np.array_equal(a.target_net.flat_params(), b.target_net.flat_params())
    for field in ("episode_returns", "episode_lengths", "episode_ends", "losses"):
        assert np.array_equal(getattr(a, field), getattr(b, field)), field
    assert not np.array_equal(a.net.flat_params(), c.net.flat_params())


def test_progress_bar_does_not_change_the_run():
    config = DQNConfig(total_steps=200, **TINY)
    a = dqn(gym.make("CartPole-v1"), config, seed=0, progress=False)
    b = dqn(gym.make("CartPole-v1"), config, seed=0, progress=True)
    assert np.array_equal(a.net.flat_params(), b.net.flat_params())


def test_runs_on_the_course_pendulum_with_sgd():
    env = gym.make("rlcourse/Pendulum-v0")
    config = DQNConfig(total_steps=250, optimizer="sgd", loss="huber", lr=1e-4, **TINY)
    result = dqn(env, config, seed=0, progress=False)
    assert result.net.sizes == (2, 8, 3)
    assert result.episode_lengths.tolist() == [100, 100]  # never terminates: truncated at 100
    assert np.all(result.episode_returns < 0)  # reward = -cost
    assert len(result.losses) == 250


def test_result_arrays_are_frozen():
    result = dqn(gym.make("CartPole-v1"), DQNConfig(total_steps=100, **TINY), seed=0, progress=False)
    with pytest.raises(ValueError):
        result.losses[0] = 0.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        result.steps = 3


def test_evaluate_is_reproducible_and_greedy():
    env = gym.make("CartPole-v1")
    net = nn.init_mlp([4, 16, 2], rng=0)
    a = evaluate(env, net, episodes=4, seed=5)
    assert np.array_equal(a, evaluate(env, net, episodes=4, seed=5))
    # A network whose Q strongly prefers action 0 everywhere: always pushing left fails fast.
    left = nn.MLP([np.zeros((4, 2))], [np.array([1.0, 0.0])], ["identity"])
    assert evaluate(env, left, episodes=3, seed=0).max() < 15


# ----------------------------------------------------------------------
# Bad input
# ----------------------------------------------------------------------


def test_non_box_observation_space_is_a_type_error():
    with pytest.raises(TypeError, match="needs a Box observation space.*Discrete"):
        dqn(gym.make("FrozenLake-v1"), seed=0, progress=False)
    with pytest.raises(TypeError, match="needs a Box observation space"):
        dqn(gym.make("rlcourse/GridWorld-v0"), seed=0, progress=False)


def test_non_discrete_action_space_is_a_type_error():
    with pytest.raises(TypeError, match=r"needs a Discrete action space.*Box\(-2.0, 2.0, \(1,\)"):
        dqn(gym.make("Pendulum-v1"), seed=0, progress=False)  # Gymnasium's pendulum: continuous torque


def test_multidimensional_box_is_a_value_error():
    env = CountdownEnv()
    env.observation_space = spaces.Box(0.0, 1.0, (2, 3), np.float64)
    with pytest.raises(ValueError, match=r"needs 1-D observations.*shape \(2, 3\).*FlattenObservation"):
        check_env_spaces(env)


def test_wrong_observation_shape_from_the_env_is_a_value_error():
    with pytest.raises(
        ValueError, match=r"env.step\(\) returned an observation of shape \(2,\); its observation space says \(3,\)"
    ):
        dqn(BadObsEnv(shape=(2,)), DQNConfig(total_steps=5, **TINY), seed=0, progress=False)


def test_non_finite_observation_is_a_value_error():
    with pytest.raises(ValueError, match="returned a non-finite observation"):
        dqn(BadObsEnv(shape=(3,), value=np.nan), DQNConfig(total_steps=5, **TINY), seed=0, progress=False)


def test_not_an_env_config_or_seed():
    with pytest.raises(TypeError, match="env must be a gymnasium.Env"):
        dqn("CartPole-v1", seed=0)
    with pytest.raises(TypeError, match="config must be a DQNConfig"):
        dqn(gym.make("CartPole-v1"), {"gamma": 0.9}, seed=0)
    with pytest.raises(
        TypeError, match="seed must be a numpy.random.Generator or a non-negative int seed .*; got 'zero'"
    ):
        dqn(gym.make("CartPole-v1"), DQNConfig(total_steps=5), seed="zero")


@pytest.mark.parametrize(
    ("field", "value", "error", "message"),
    [
        ("gamma", 1.5, ValueError, r"gamma must be in \[0, 1\]; got 1.5"),
        ("lr", 0.0, ValueError, "lr must be a finite number > 0; got 0.0"),
        ("total_steps", 0, ValueError, "total_steps must be an integer >= 1; got 0"),
        ("batch_size", 0, ValueError, "batch_size must be an integer >= 1"),
        ("replay_capacity", -1, ValueError, "replay_capacity must be an integer >= 1"),
        ("target_update", 0, ValueError, "target_update must be an integer >= 1"),
        ("learning_starts", -1, ValueError, "learning_starts must be a non-negative integer; got -1"),
        ("train_every", 2.5, ValueError, "train_every must be an integer >= 1; got 2.5"),
        ("epsilon_end", 1.2, ValueError, r"epsilon_end must be in \[0, 1\]"),
        ("epsilon_decay_steps", 0, ValueError, "epsilon_decay_steps must be an integer >= 1"),
        ("loss", "l1", ValueError, r"loss must be one of \['mse', 'huber'\]; got 'l1'"),
        ("optimizer", "rmsprop", ValueError, r"optimizer must be one of \['adam', 'sgd'\]; got 'rmsprop'"),
        ("hidden", (64, 0), ValueError, "hidden must be positive integers"),
    ],
)
def test_bad_config_values_are_named(field, value, error, message):
    with pytest.raises(error, match=f"DQNConfig.{message}"):
        DQNConfig(**{field: value})


def test_replay_memory_errors():
    with pytest.raises(ValueError, match="capacity must be an integer >= 1"):
        ReplayMemory(0, 2)
    with pytest.raises(ValueError, match="obs_dim must be an integer >= 1"):
        ReplayMemory(10, 0)
    memory = ReplayMemory(10, 2)
    with pytest.raises(ValueError, match="cannot sample from an empty replay memory"):
        memory.sample(4, np.random.default_rng(0))
    fill(memory, 3)
    with pytest.raises(ValueError, match="batch_size must be an integer >= 1"):
        memory.sample(0, np.random.default_rng(0))


def test_evaluate_rejects_a_network_of_the_wrong_shape():
    with pytest.raises(ValueError, match="net maps 3 inputs to 2 outputs; the env needs 4 -> 2"):
        evaluate(gym.make("CartPole-v1"), nn.init_mlp([3, 4, 2], rng=0))
    with pytest.raises(ValueError, match="episodes must be an integer >= 1"):
        evaluate(gym.make("CartPole-v1"), nn.init_mlp([4, 4, 2], rng=0), episodes=0)
