r"""Acting in tabular Gymnasium environments: greedy and epsilon-greedy choices, episodes, seeding.

The pieces that the model-free learners (:mod:`rlcourse.mc`,
:mod:`rlcourse.td`, :mod:`rlcourse.control`) share:

* :func:`greedy_action` and :func:`epsilon_greedy`, the action choices, with
  the **tie-break** documented: among actions of exactly equal value, one is
  drawn uniformly at random from the run's generator (so a table of zeros
  does not always pick action 0, which would make the agent walk into the
  same wall for ever); :func:`epsilon_greedy_probabilities` gives the
  resulting action probabilities;
* :func:`tabular_sizes`, which checks that an environment has ``Discrete``
  observation and action spaces;
* :func:`start_run`, the **seeding rule** of every learner: one
  ``numpy.random.Generator`` per run, ``rng = np.random.default_rng(seed)``;
  the environment is reset once with ``env.reset(seed=int(rng.integers(2**32)))``
  at the start of the run (later episodes call ``env.reset()`` and continue
  the environment's own generator); every random choice of the agent is
  drawn from ``rng``.  The same seed therefore reproduces a run bit for bit;
* :func:`generate_episode`, one episode of a fixed policy as ``(state,
  reward)`` pairs, the form of the lecture's trials.

Epsilon-greedy, in both lectures' words: with probability ``epsilon`` a
random action (uniform over **all** ``A`` actions, the greedy one
included), otherwise the greedy action, ``argmax_a Q(s, a)`` in the reward
notation (Tseng) and ``argmin_u Q(x, u)`` of the costs in the cost notation
(Righetti; the package stores rewards ``R = -g``, so it always takes the
argmax).  The greedy action is therefore taken with probability
``1 - epsilon + epsilon / A`` when it is unique.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from rlcourse.dp import _policy_matrix
from rlcourse.mdp import _env_name
from rlcourse.schedules import Schedule, as_schedule

__all__ = [
    "check_control_args",
    "check_gamma",
    "check_n_episodes",
    "epsilon_greedy",
    "epsilon_greedy_probabilities",
    "generate_episode",
    "greedy_action",
    "make_env",
    "play_episode",
    "policy_sampler",
    "start_run",
    "tabular_sizes",
]


def greedy_action(q_row: np.ndarray | list[float], rng: np.random.Generator) -> int:
    """The action of largest value, ties broken uniformly at random.

    Only exact ties count.  The generator is used only when there is a tie,
    so a run that never meets one draws nothing here.

    Parameters
    ----------
    q_row : ndarray or list, shape (A,)
        Action values ``Q(s, .)`` of one state.
    rng : numpy.random.Generator

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> greedy_action(np.array([0.0, 2.0, 1.0]), rng)
    1
    >>> sorted({greedy_action(np.array([1.0, 0.0, 1.0]), rng) for _ in range(50)})
    [0, 2]
    """
    row = q_row.tolist() if isinstance(q_row, np.ndarray) else q_row  # plain floats are faster here
    top = max(row)
    best = [a for a, value in enumerate(row) if value == top]
    if len(best) == 1:
        return best[0]
    return best[int(rng.integers(len(best)))]


def epsilon_greedy(q_row: np.ndarray | list[float], epsilon: float, rng: np.random.Generator) -> int:
    """With probability ``epsilon`` a uniformly random action, else :func:`greedy_action`.

    One ``rng.random()`` decides; a random action then costs one
    ``rng.integers(A)``, a greedy one draws only to break a tie.

    Parameters
    ----------
    q_row : ndarray or list, shape (A,)
    epsilon : float
        Exploration rate in ``[0, 1]``.
    rng : numpy.random.Generator

    Examples
    --------
    >>> rng = np.random.default_rng(1)
    >>> q = np.array([0.0, 1.0, 0.0, 0.0])
    >>> actions = [epsilon_greedy(q, 0.2, rng) for _ in range(10_000)]
    >>> round(actions.count(1) / 10_000, 2)   # 1 - 0.2 + 0.2 / 4 = 0.85
    0.85
    """
    if rng.random() < epsilon:
        return int(rng.integers(len(q_row)))
    return greedy_action(q_row, rng)


def epsilon_greedy_probabilities(q: np.ndarray, epsilon: float) -> np.ndarray:
    """Action probabilities of the epsilon-greedy policy of ``q``, ties shared equally.

    .. math::

        \\pi(a \\mid s) = \\frac{\\epsilon}{A} + (1 - \\epsilon)
        \\frac{[a \\in B(s)]}{|B(s)|}, \\qquad B(s) = \\arg\\max_b Q(s, b).

    Parameters
    ----------
    q : array_like, shape (S, A) or (A,)
    epsilon : float

    Returns
    -------
    ndarray, the shape of ``q``
        A stochastic policy, usable with :func:`rlcourse.dp.policy_evaluation`.

    Examples
    --------
    >>> epsilon_greedy_probabilities([[1.0, 0.0, 1.0, 0.0]], 0.2).tolist()
    [[0.45, 0.05, 0.45, 0.05]]
    """
    q = np.asarray(q, dtype=np.float64)
    best = q == q.max(axis=-1, keepdims=True)
    return epsilon / q.shape[-1] + (1.0 - epsilon) * best / best.sum(axis=-1, keepdims=True)


# ----------------------------------------------------------------------
# Environments, checks and seeding
# ----------------------------------------------------------------------


def make_env(env: gym.Env | str, **kwargs: Any) -> gym.Env:
    """``env`` itself, or ``gymnasium.make(env, **kwargs)`` for an id string.

    Ids of the package (``"rlcourse/GridWorld-v0"``) are registered on the way.
    """
    if isinstance(env, str):
        if env.startswith("rlcourse/"):
            import rlcourse.envs  # noqa: F401  (registers the ids)
        return gym.make(env, **kwargs)
    if kwargs:
        raise TypeError(f"environment keyword arguments {sorted(kwargs)} need an id string, not an environment")
    if not isinstance(env, gym.Env):
        raise TypeError(f"env must be a gymnasium.Env or an environment id; got {env!r}")
    return env


def tabular_sizes(env: gym.Env) -> tuple[int, int]:
    """Number of states and actions ``(S, A)`` of an environment with ``Discrete`` spaces.

    Raises
    ------
    TypeError
        If the observation space or the action space is not ``Discrete``
        (a continuous ``Box`` observation, a ``MultiDiscrete`` action, ...):
        a table ``Q[s, a]`` needs finitely many states and integer actions.
    ValueError
        If a ``Discrete`` space does not start at 0.

    Examples
    --------
    >>> tabular_sizes(gym.make("FrozenLake-v1", map_name="8x8"))
    (64, 4)
    >>> tabular_sizes(gym.make("Pendulum-v1"))
    Traceback (most recent call last):
    ...
    TypeError: env.observation_space must be Discrete (states numbered 0..S-1) for a tabular method; ...Box(...)
    """
    for what, space in (("observation_space", env.observation_space), ("action_space", env.action_space)):
        things = "states" if what == "observation_space" else "integer actions"
        letter = "S" if what == "observation_space" else "A"
        if not isinstance(space, spaces.Discrete):
            raise TypeError(
                f"env.{what} must be Discrete ({things} numbered 0..{letter}-1) for a tabular method; "
                f"{_env_name(env)} has {space}"
            )
        if int(space.start) != 0:
            raise ValueError(f"env.{what} must start at 0; {_env_name(env)} has {space}")
    return int(env.observation_space.n), int(env.action_space.n)


def start_run(seed: int | np.random.Generator) -> tuple[np.random.Generator, int]:
    """The run's generator and the seed for its first ``env.reset``.

    ``rng = np.random.default_rng(seed)`` (a Generator passed in is used
    as it is), then ``env_seed = int(rng.integers(2**32))``: the first draw
    of the run seeds the environment, every later draw is the agent's.

    Examples
    --------
    >>> rng, env_seed = start_run(0)
    >>> env_seed == int(np.random.default_rng(0).integers(2**32))
    True
    """
    if isinstance(seed, np.random.Generator):
        rng = seed
    elif isinstance(seed, (int, np.integer)) and not isinstance(seed, bool) and seed >= 0:
        rng = np.random.default_rng(int(seed))
    else:
        raise TypeError(f"seed must be a non-negative int or a numpy.random.Generator; got {seed!r}")
    return rng, int(rng.integers(2**32))


def check_n_episodes(n_episodes: Any) -> int:
    """``n_episodes`` as an int, or a ValueError naming it."""
    if isinstance(n_episodes, bool) or not isinstance(n_episodes, (int, np.integer)):
        raise TypeError(f"n_episodes must be a non-negative integer; got {n_episodes!r}")
    if n_episodes < 0:
        raise ValueError(f"n_episodes must be a non-negative integer; got {n_episodes}")
    return int(n_episodes)


def check_control_args(
    env: Any, n_episodes: Any, alpha: Any, gamma: Any, epsilon: Any
) -> tuple[gym.Env, int, int, int, Schedule, float, Schedule]:
    """The arguments every epsilon-greedy control learner takes, checked.

    Returns ``(env, S, A, n_episodes, alpha, gamma, epsilon)``: the env made
    (:func:`make_env`), its sizes (:func:`tabular_sizes`), and the step size
    (never 0) and exploration rate (0 allowed) as schedules.
    """
    env = make_env(env)
    S, A = tabular_sizes(env)
    return (
        env,
        S,
        A,
        check_n_episodes(n_episodes),
        as_schedule(alpha, "alpha", allow_zero=False),
        check_gamma(gamma),
        as_schedule(epsilon, "epsilon", allow_zero=True),
    )


def check_snapshots(snapshots: Any, n_episodes: int) -> tuple[int, ...]:
    """Episode counts after which a learner copies its estimate, sorted and checked against ``n_episodes``."""
    try:
        episodes = sorted({int(k) for k in snapshots})
    except (TypeError, ValueError):
        raise TypeError(f"snapshots must be a sequence of episode counts; got {snapshots!r}") from None
    bad = [k for k in episodes if not 0 <= k <= n_episodes]
    if bad:
        raise ValueError(f"snapshots must be episode counts in 0..n_episodes = {n_episodes}; got {bad}")
    return tuple(episodes)


def check_gamma(gamma: Any) -> float:
    """``gamma`` as a float in ``[0, 1]``, or a ValueError naming it."""
    if isinstance(gamma, bool) or not isinstance(gamma, (int, float, np.integer, np.floating)):
        raise TypeError(f"gamma must be a number in [0, 1]; got {gamma!r}")
    if not 0.0 <= float(gamma) <= 1.0:
        raise ValueError(f"gamma must be in [0, 1]; got {gamma!r}")
    return float(gamma)


def policy_sampler(policy: Any, S: int, A: int):
    """A function ``(s, rng) -> a`` for a deterministic ``(S,)`` or stochastic ``(S, A)`` policy.

    A deterministic policy draws nothing; a stochastic one draws one
    ``rng.random()`` per action (inverse transform on the row's cumulative sum).
    """
    pi = np.asarray(policy)
    matrix = _policy_matrix(pi, S, A)  # validates, naming the bad state
    if pi.ndim == 1:
        actions = pi.astype(int).tolist()
        return lambda s, rng: actions[s]
    cum = np.cumsum(matrix, axis=1)
    cum[:, -1] = np.inf  # rounding can leave the last cumulative sum just below 1

    def sample(s: int, rng: np.random.Generator) -> int:
        return int(np.searchsorted(cum[s], rng.random(), side="right"))

    return sample


def generate_episode(
    env: gym.Env,
    policy: Any,
    rng: np.random.Generator,
    *,
    seed: int | None = None,
) -> tuple[list[tuple[int, float]], bool]:
    """Run one episode of a fixed policy; return its ``(state, reward)`` pairs.

    The pairs are in the form of the lecture's trials,
    ``(1,1) -.04 -> (1,2) -.04 -> ... -> (4,3) +1``: each state with the
    reward of the step taken from it (with :class:`rlcourse.envs.GridWorld`
    that is ``R(s)``, and the last pair is the terminal state with its exit
    reward).

    Parameters
    ----------
    env : gymnasium.Env
        With ``Discrete`` spaces.
    policy : array_like, shape (S,) of int or (S, A) of probabilities
    rng : numpy.random.Generator
        Draws the actions of a stochastic policy.
    seed : int, optional
        Passed to ``env.reset``.

    Returns
    -------
    pairs : list of (int, float)
    terminated : bool
        True if the episode reached a terminal state, False if it was
        truncated (by a time limit).

    Examples
    --------
    >>> from rlcourse.envs import GridWorld
    >>> env = GridWorld(noise=0.0)
    >>> up, right = 0, 1
    >>> policy = [up, right, right, up, up, up, up, right, right, right, up]
    >>> pairs, terminated = generate_episode(env, policy, np.random.default_rng(0), seed=0)
    >>> [(env.state_labels[s], r) for s, r in pairs][-2:], terminated
    ([((3, 3), -0.04), ((4, 3), 1.0)], True)
    """
    S, A = tabular_sizes(env)
    return play_episode(env, policy_sampler(policy, S, A), rng, seed=seed)


def play_episode(
    env: gym.Env, act, rng: np.random.Generator, *, seed: int | None = None
) -> tuple[list[tuple[int, float]], bool]:
    """:func:`generate_episode` with the policy given as a function ``act(s, rng) -> a``."""
    s, _ = env.reset(seed=seed)
    s = int(s)
    pairs = []
    while True:
        s_next, r, terminated, truncated, _ = env.step(act(s, rng))
        pairs.append((s, float(r)))
        if terminated or truncated:
            return pairs, bool(terminated)
        s = int(s_next)
