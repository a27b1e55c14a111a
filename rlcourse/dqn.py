r"""Q-learning with a neural network: the naive version and DQN (Mnih et al., 2015).

One function, :func:`dqn`, runs both.  Two switches of :class:`DQNConfig`
turn the naive algorithm of the cost lecture into DQN, one at a time:

================================  ====================  ========================
algorithm                         ``replay``            ``target_update``
================================  ====================  ========================
naive online Q-learning           ``False``             ``None``
+ replay memory                   ``True``              ``None``
+ target network                  ``False``             ``C``
DQN (Mnih et al., 2015)           ``True``              ``C``
================================  ====================  ========================

Every step the agent acts epsilon-greedily on the network's Q-values (one
output per action), stores the transition, and makes one gradient step on
the TD error

.. math::

    \delta = r + \gamma \, (1 - \text{terminated}) \max_{a'} \hat Q(x', a') - Q(x, a),

where :math:`\hat Q` is the *target network* (a copy of :math:`Q` refreshed
every ``C`` steps), or :math:`Q` itself with ``target_update=None``.  The
gradient step uses a mini-batch drawn uniformly from the replay memory, or
just the newest transition with ``replay=False``.

**The same run on every machine?**  Same seed, same run, bit for bit, on
one machine.  Across machines the network's matrix products (BLAS) round
differently, so the weights differ in their last bits
(:mod:`rlcourse.nn`); an action choice flips only where two Q-values are
within that rounding of each other.  Measured on the book's pendulum runs
(20,000 steps, OpenBLAS's Haswell against its Prescott kernels): weights
apart by about 1e-14, every episode return identical.  The DQN chapter
prints ranges over seeds in whole numbers.

Notation: the package maximises rewards with discount ``gamma``.  The cost
lecture writes the same target as :math:`y_t = g(x_t, u_t) + \alpha \min_a
\hat Q(x_{t+1}, a)` with cost :math:`g = -r` and :math:`\alpha` the discount.

Works with any Gymnasium environment whose observation space is a 1-D
``Box`` and whose action space is ``Discrete``: Gymnasium's CartPole-v1 and
the course's pendulum.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import gymnasium as gym
import numpy as np

from rlcourse import nn
from rlcourse._checks import check_choice, check_count, check_gamma, check_generator, check_real
from rlcourse._results import frozen_result, progress_bar

__all__ = [
    "DQNConfig",
    "DQNResult",
    "ReplayMemory",
    "Transitions",
    "check_env_spaces",
    "dqn",
    "evaluate",
    "linear_epsilon",
    "td_loss_and_gradients",
    "td_targets",
]


# ----------------------------------------------------------------------
# Configuration and result
# ----------------------------------------------------------------------


@dataclass(frozen=True)
class DQNConfig:
    """Hyperparameters of :func:`dqn`.  The defaults learn CartPole-v1.

    Examples
    --------
    >>> naive = DQNConfig(replay=False, target_update=None)
    >>> naive.replay, naive.target_update, naive.batch_size
    (False, None, 32)
    >>> DQNConfig(gamma=1.5)
    Traceback (most recent call last):
    ...
    ValueError: DQNConfig.gamma must be in [0, 1]; got 1.5
    """

    total_steps: int = 40_000
    """Number of environment steps to run (episodes are restarted as they end)."""
    gamma: float = 0.99
    """Discount factor (the cost lecture's alpha)."""
    hidden: tuple[int, ...] = (64, 64)
    """Widths of the hidden ReLU layers; the output layer has one unit per action."""
    lr: float = 1e-3
    """Learning rate of the optimiser."""
    optimizer: Literal["adam", "sgd"] = "adam"
    """``"adam"`` (:class:`rlcourse.nn.Adam`) or ``"sgd"`` (plain :class:`rlcourse.nn.SGD`)."""
    loss: Literal["huber", "mse"] = "mse"
    """TD loss: ``"huber"`` (gradient clipped to [-1, 1], as Mnih et al.) or ``"mse"`` (squared error)."""
    replay: bool = True
    """Switch 1. True: learn from mini-batches drawn uniformly from a replay memory.
    False: learn from the newest transition only (naive online Q-learning)."""
    replay_capacity: int = 50_000
    """Transitions kept in the replay memory (FIFO: the oldest is overwritten)."""
    batch_size: int = 32
    """Transitions per gradient step when ``replay`` is True (Mnih et al.: 32)."""
    target_update: int | None = 2_000
    """Switch 2. Copy the online network into the target network every this many
    steps; None: no target network, the online network bootstraps itself."""
    learning_starts: int = 1_000
    """Steps of pure data collection before the first gradient step."""
    train_every: int = 1
    """Make a gradient step every this many environment steps (Mnih et al.: 4)."""
    epsilon_start: float = 1.0
    """Exploration rate at step 0."""
    epsilon_end: float = 0.05
    """Exploration rate after ``epsilon_decay_steps`` steps, and from then on (Mnih et al.: 0.1)."""
    epsilon_decay_steps: int = 10_000
    """Steps over which epsilon falls linearly from ``epsilon_start`` to ``epsilon_end``."""

    def __post_init__(self) -> None:
        for name in ("total_steps", "replay_capacity", "batch_size", "train_every", "epsilon_decay_steps"):
            check_count(getattr(self, name), f"DQNConfig.{name}")
        check_count(self.learning_starts, "DQNConfig.learning_starts", minimum=0)
        if self.target_update is not None:
            check_count(self.target_update, "DQNConfig.target_update")
        check_gamma(self.gamma, "DQNConfig.gamma")
        check_real(self.lr, "DQNConfig.lr", 0, low_open=True)
        for name in ("epsilon_start", "epsilon_end"):
            check_real(getattr(self, name), f"DQNConfig.{name}", 0, 1)
        check_choice(self.optimizer, ("adam", "sgd"), "DQNConfig.optimizer")
        check_choice(self.loss, nn.LOSSES, "DQNConfig.loss")
        hidden = tuple(self.hidden)
        if any(not isinstance(h, (int, np.integer)) or isinstance(h, bool) or h < 1 for h in hidden):
            raise ValueError(f"DQNConfig.hidden must be positive integers; got {self.hidden!r}")
        object.__setattr__(self, "hidden", hidden)


@dataclass(frozen=True, eq=False)
class DQNResult:
    """Result of :func:`dqn`.

    Attributes
    ----------
    net : rlcourse.nn.MLP
        The trained Q-network: ``predict(net, obs[None])`` gives one Q-value per action.
    target_net : rlcourse.nn.MLP or None
        The target network at the end (None without one).
    episode_returns : ndarray, shape (episodes,)
        Undiscounted return of each finished episode (an unfinished last
        episode is not included).
    episode_lengths : ndarray of int, shape (episodes,)
    episode_ends : ndarray of int, shape (episodes,)
        Number of environment steps taken when each episode ended, to plot
        returns against steps.
    losses : ndarray, shape (updates,)
        TD loss of each gradient step (before the step).
    steps : int
        Environment steps taken (``config.total_steps``).
    config : DQNConfig
    """

    net: nn.MLP
    target_net: nn.MLP | None
    episode_returns: np.ndarray
    episode_lengths: np.ndarray
    episode_ends: np.ndarray
    losses: np.ndarray
    steps: int
    config: DQNConfig


# ----------------------------------------------------------------------
# Replay memory
# ----------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class Transitions:
    """A batch of transitions ``(x, a, r, x', terminated)``, one per row."""

    obs: np.ndarray
    actions: np.ndarray
    rewards: np.ndarray
    next_obs: np.ndarray
    terminated: np.ndarray

    def __len__(self) -> int:
        return len(self.actions)


class ReplayMemory:
    """A fixed-capacity FIFO store of transitions with uniform sampling.

    Arrays are preallocated; once full, each new transition overwrites the
    oldest.  :meth:`sample` draws indices uniformly **with replacement**
    from the run's generator.

    Parameters
    ----------
    capacity : int
        Maximum number of transitions kept.
    obs_dim : int
        Length of an observation vector.

    Examples
    --------
    >>> memory = ReplayMemory(capacity=3, obs_dim=1)
    >>> for t in range(5):
    ...     memory.add([t], 0, float(t), [t + 1], False)
    >>> len(memory), sorted(memory.rewards.tolist())    # 0 and 1 were overwritten
    (3, [2.0, 3.0, 4.0])
    >>> batch = memory.sample(4, np.random.default_rng(0))
    >>> batch.obs.shape, bool(np.all(batch.next_obs == batch.obs + 1))
    ((4, 1), True)
    """

    def __init__(self, capacity: int, obs_dim: int) -> None:
        check_count(capacity, "capacity")
        check_count(obs_dim, "obs_dim")
        self.capacity = int(capacity)
        self._obs = np.zeros((capacity, obs_dim))
        self._actions = np.zeros(capacity, dtype=np.int64)
        self._rewards = np.zeros(capacity)
        self._next_obs = np.zeros((capacity, obs_dim))
        self._terminated = np.zeros(capacity, dtype=bool)
        self.position = 0  # where the next transition goes
        self.size = 0

    def __len__(self) -> int:
        return self.size

    def add(self, obs, action: int, reward: float, next_obs, terminated: bool) -> None:
        """Store one transition, overwriting the oldest when full."""
        i = self.position
        self._obs[i] = obs
        self._actions[i] = action
        self._rewards[i] = reward
        self._next_obs[i] = next_obs
        self._terminated[i] = terminated
        self.position = (i + 1) % self.capacity
        self.size = min(self.size + 1, self.capacity)

    def sample(self, batch_size: int, rng: np.random.Generator) -> Transitions:
        """``batch_size`` transitions drawn uniformly with replacement (copies)."""
        if self.size == 0:
            raise ValueError("cannot sample from an empty replay memory")
        check_count(batch_size, "batch_size")
        idx = rng.integers(0, self.size, size=batch_size)
        return Transitions(
            self._obs[idx], self._actions[idx], self._rewards[idx], self._next_obs[idx], self._terminated[idx]
        )

    # Read-only views of the stored transitions, oldest slot first in memory order.
    @property
    def obs(self) -> np.ndarray:
        return self._readonly(self._obs)

    @property
    def actions(self) -> np.ndarray:
        return self._readonly(self._actions)

    @property
    def rewards(self) -> np.ndarray:
        return self._readonly(self._rewards)

    @property
    def next_obs(self) -> np.ndarray:
        return self._readonly(self._next_obs)

    @property
    def terminated(self) -> np.ndarray:
        return self._readonly(self._terminated)

    def _readonly(self, a: np.ndarray) -> np.ndarray:
        view = a[: self.size]
        view.flags.writeable = False
        return view


# ----------------------------------------------------------------------
# One function per equation
# ----------------------------------------------------------------------


def linear_epsilon(step: int, start: float, end: float, decay_steps: int) -> float:
    """Exploration rate falling linearly from ``start`` to ``end`` over ``decay_steps``, then flat.

    Examples
    --------
    >>> [round(linear_epsilon(t, 1.0, 0.1, 100), 3) for t in (0, 50, 100, 1000)]
    [1.0, 0.55, 0.1, 0.1]
    """
    fraction = min(step / decay_steps, 1.0)
    return start + fraction * (end - start)


def td_targets(rewards: np.ndarray, next_q: np.ndarray, terminated: np.ndarray, gamma: float) -> np.ndarray:
    r"""The Q-learning targets :math:`y = r + \gamma (1 - \text{terminated}) \max_{a'} Q(x', a')`.

    Only ``terminated`` stops the bootstrap: a transition cut by a time
    limit (``truncated``) is stored with ``terminated=False``, because the
    state it reached still has a future the time limit merely did not show.

    Examples
    --------
    >>> td_targets(np.array([1.0, 1.0]), np.array([[2.0, 5.0], [2.0, 5.0]]),
    ...            np.array([False, True]), gamma=0.5).tolist()
    [3.5, 1.0]
    """
    return rewards + gamma * np.where(terminated, 0.0, next_q.max(axis=1))


def td_loss_and_gradients(
    net: nn.MLP, target_net: nn.MLP, batch: Transitions, gamma: float, loss: str = "huber"
) -> tuple[float, nn.Gradients]:
    r"""TD loss of ``net`` on a batch and its gradient (the targets held fixed).

    The target :math:`y` is computed from ``target_net`` and treated as a
    constant (a *semi-gradient*: no gradient flows through :math:`y`).  Only
    the Q-value of the action taken, :math:`Q(x, a)`, enters the loss, so
    the gradient with respect to the network's output is zero for the
    other actions.

    Examples
    --------
    >>> net = nn.init_mlp([2, 8, 3], rng=0)
    >>> batch = Transitions(np.zeros((4, 2)), np.array([0, 1, 2, 0]), np.ones(4),
    ...                     np.ones((4, 2)), np.zeros(4, dtype=bool))
    >>> value, grads = td_loss_and_gradients(net, net.copy(), batch, gamma=0.9)
    >>> [g.shape for g in grads.weights]
    [(2, 8), (8, 3)]
    """
    next_q = nn.forward(target_net, batch.next_obs)[0]
    y = td_targets(batch.rewards, next_q, batch.terminated, gamma)
    q, cache = nn.forward(net, batch.obs)
    rows = np.arange(len(batch))
    value, grad_taken = (nn.huber_loss if loss == "huber" else nn.mse_loss)(q[rows, batch.actions], y)
    grad_q = np.zeros_like(q)
    grad_q[rows, batch.actions] = grad_taken
    return value, nn.backward(net, cache, grad_q)


# ----------------------------------------------------------------------
# Environment checks
# ----------------------------------------------------------------------


def check_env_spaces(env: gym.Env) -> tuple[int, int, int]:
    """Check that ``env`` has a 1-D Box observation and a Discrete action space.

    Returns ``(obs_dim, n_actions, first_action)``.  Raises TypeError for
    other kinds of spaces and ValueError for a Box that is not 1-D.
    """
    if not isinstance(env, gym.Env):
        raise TypeError(f"env must be a gymnasium.Env (e.g. gymnasium.make('CartPole-v1')); got {type(env).__name__}")
    obs_space, act_space = env.observation_space, env.action_space
    if not isinstance(obs_space, gym.spaces.Box):
        raise TypeError(
            f"DQN needs a Box observation space (a vector of real numbers); this env has {obs_space}. "
            "For a Discrete observation use tabular Q-learning or one-hot features."
        )
    if len(obs_space.shape) != 1:
        raise ValueError(
            f"DQN needs 1-D observations; this env's observation space has shape {obs_space.shape} "
            "(wrap it in gymnasium.wrappers.FlattenObservation)"
        )
    if not isinstance(act_space, gym.spaces.Discrete):
        raise TypeError(
            f"DQN needs a Discrete action space (one Q output per action); this env has {act_space}. "
            "A continuous action space needs a different method (see the DQN chapter)."
        )
    return int(obs_space.shape[0]), int(act_space.n), int(act_space.start)


def _check_obs(obs, obs_dim: int, where: str) -> np.ndarray:
    obs = np.asarray(obs, dtype=float)
    if obs.shape != (obs_dim,):
        raise ValueError(
            f"env.{where} returned an observation of shape {obs.shape}; its observation space says ({obs_dim},)"
        )
    if not np.isfinite(obs).all():
        raise ValueError(f"env.{where} returned a non-finite observation {obs.tolist()}")
    return obs


# ----------------------------------------------------------------------
# The algorithm
# ----------------------------------------------------------------------


def dqn(
    env: gym.Env,
    config: DQNConfig = DQNConfig(),
    *,
    seed: np.random.Generator | int,
    progress: bool = True,
) -> DQNResult:
    """Q-learning with a network on ``env``: naive, DQN, or anything between (see :class:`DQNConfig`).

    Parameters
    ----------
    env : gymnasium.Env
        A 1-D ``Box`` observation space and a ``Discrete`` action space.
        Use ``gymnasium.make``, so that the time limit truncates episodes.
    config : DQNConfig
    seed : numpy.random.Generator or int
        All randomness of the run: the network's initial weights, the
        environment's seed (drawn from it for the first ``reset``),
        exploration, and the replay samples.  Same seed, same run, bit for bit.
    progress : bool
        Show a tqdm progress bar over the steps.

    Returns
    -------
    DQNResult

    Examples
    --------
    >>> import gymnasium as gym
    >>> config = DQNConfig(total_steps=300, learning_starts=100, target_update=50)
    >>> result = dqn(gym.make("CartPole-v1"), config, seed=0, progress=False)
    >>> result.steps, bool(result.episode_ends[-1] <= 300), result.losses.shape
    (300, True, (200,))
    >>> nn.predict(result.net, np.zeros((1, 4))).shape     # one Q-value per action
    (1, 2)
    """
    obs_dim, n_actions, first_action = check_env_spaces(env)
    if not isinstance(config, DQNConfig):
        raise TypeError(f"config must be a DQNConfig; got {config!r}")
    c = config
    rng = check_generator(seed, "seed")

    net = nn.init_mlp([obs_dim, *c.hidden, n_actions], hidden="relu", output="identity", rng=rng)
    target_net = net.copy() if c.target_update is not None else None
    optimizer = nn.Adam(lr=c.lr) if c.optimizer == "adam" else nn.SGD(lr=c.lr)
    opt_state = nn.init_optimizer(optimizer, net)
    memory = ReplayMemory(c.replay_capacity, obs_dim) if c.replay else None

    returns: list[float] = []
    lengths: list[int] = []
    ends: list[int] = []
    losses: list[float] = []
    obs = _check_obs(env.reset(seed=int(rng.integers(2**31 - 1)))[0], obs_dim, "reset()")
    ep_return, ep_length = 0.0, 0

    steps = progress_bar(range(c.total_steps), progress, "dqn", leave=False)
    # The DQN chapter prints this loop (inspect.getsource): formatting it would change the chapter's
    # stored output, so it keeps its own layout.
    # fmt: off
    for t in steps:
        # 1. Act epsilon-greedily on the online network.
        epsilon = linear_epsilon(t, c.epsilon_start, c.epsilon_end, c.epsilon_decay_steps)
        if rng.random() < epsilon:
            action = int(rng.integers(n_actions))
        else:
            action = int(np.argmax(nn.forward(net, obs[None])[0][0]))
        next_obs, reward, terminated, truncated, _ = env.step(first_action + action)
        next_obs = _check_obs(next_obs, obs_dim, "step()")
        if not np.isfinite(reward):
            raise ValueError(f"env.step() returned a non-finite reward {reward!r}")
        ep_return += float(reward)
        ep_length += 1

        # 2. Store the transition.  Only `terminated` stops the bootstrap: when the
        #    time limit cuts the episode (`truncated`), next_obs still has a future,
        #    and the target must keep gamma * max Q(next_obs).  Do not store
        #    `terminated or truncated` here.
        if memory is not None:
            memory.add(obs, action, reward, next_obs, terminated)

        # 3. One gradient step on the TD error: a replayed mini-batch, or the newest transition.
        if t >= c.learning_starts and (t - c.learning_starts) % c.train_every == 0:
            if memory is not None:
                batch = memory.sample(c.batch_size, rng)
            else:
                batch = Transitions(obs[None], np.array([action]), np.array([float(reward)]),
                                    next_obs[None], np.array([terminated]))
            value, grads = td_loss_and_gradients(net, net if target_net is None else target_net, batch, c.gamma, c.loss)
            nn.optimizer_step(net, grads, optimizer, opt_state)
            losses.append(value)

        # 4. Every C steps the target network catches up with the online network.
        if target_net is not None and (t + 1) % c.target_update == 0:
            target_net = net.copy()

        # 5. Next step, or a new episode.
        if terminated or truncated:
            returns.append(ep_return)
            lengths.append(ep_length)
            ends.append(t + 1)
            obs = _check_obs(env.reset()[0], obs_dim, "reset()")
            ep_return, ep_length = 0.0, 0
        else:
            obs = next_obs

    return frozen_result(
        DQNResult,
        net=net,
        target_net=target_net,
        episode_returns=np.array(returns, dtype=float),
        episode_lengths=np.array(lengths, dtype=np.int64),
        episode_ends=np.array(ends, dtype=np.int64),
        losses=np.array(losses, dtype=float),
        steps=c.total_steps,
        config=c,
    )
    # fmt: on


def evaluate(
    env: gym.Env,
    net: nn.MLP,
    *,
    episodes: int = 10,
    seed: int = 0,
    epsilon: float = 0.0,
    max_steps: int = 100_000,
) -> np.ndarray:
    """Undiscounted returns of the greedy policy of ``net`` (epsilon-greedy if ``epsilon > 0``).

    Episode ``i`` starts from ``env.reset(seed=seed + i)``, so two networks
    evaluated with the same seed face the same initial states.  An episode
    ends when the env terminates or truncates it, or after ``max_steps``
    steps (a guard for environments without a time limit).

    Examples
    --------
    >>> import gymnasium as gym
    >>> env = gym.make("CartPole-v1")
    >>> net = nn.init_mlp([4, 16, 2], rng=0)
    >>> returns = evaluate(env, net, episodes=3, seed=0)
    >>> returns.shape, bool(np.array_equal(returns, evaluate(env, net, episodes=3, seed=0)))
    ((3,), True)
    """
    obs_dim, n_actions, first_action = check_env_spaces(env)
    if net.n_inputs != obs_dim or net.n_outputs != n_actions:
        raise ValueError(
            f"net maps {net.n_inputs} inputs to {net.n_outputs} outputs; the env needs {obs_dim} -> {n_actions}"
        )
    check_count(episodes, "episodes")
    rng = np.random.default_rng(seed)
    out = np.zeros(episodes)
    for i in range(episodes):
        obs = _check_obs(env.reset(seed=seed + i)[0], obs_dim, "reset()")
        done, steps = False, 0
        while not done and steps < max_steps:
            steps += 1
            if epsilon > 0 and rng.random() < epsilon:
                action = int(rng.integers(n_actions))
            else:
                action = int(np.argmax(nn.forward(net, obs[None])[0][0]))
            obs, reward, terminated, truncated, _ = env.step(first_action + action)
            obs = _check_obs(obs, obs_dim, "step()")
            out[i] += float(reward)
            done = terminated or truncated
    return out
