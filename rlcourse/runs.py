"""How every learner starts a run: the environment, its table sizes, the seeding rule.

The pieces that the model-free learners (:mod:`rlcourse.mc`, :mod:`rlcourse.td`,
:mod:`rlcourse.control`, :mod:`rlcourse.linear_q`) share before their first episode:

* :func:`make_env`, an environment or the id of a registered one;
* :func:`tabular_sizes`, which checks that an environment has ``Discrete``
  observation and action spaces and returns ``(S, A)``;
* :func:`start_run`, the **seeding rule** of every learner: one
  ``numpy.random.Generator`` per run, ``rng = np.random.default_rng(seed)``;
  the environment is reset once with ``env.reset(seed=int(rng.integers(2**32)))``
  at the start of the run (later episodes call ``env.reset()`` and continue
  the environment's own generator); every random choice of the agent is
  drawn from ``rng``.  The same seed therefore reproduces a run bit for bit;
* :func:`generate_episode`, one episode of a fixed policy as ``(state,
  reward)`` pairs, the form of the lecture's trials.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from rlcourse._checks import check_count, check_gamma, check_generator, env_name
from rlcourse.policies import policy_sampler
from rlcourse.schedules import Schedule, as_schedule

__all__ = ["check_control_args", "generate_episode", "make_env", "play_episode", "start_run", "tabular_sizes"]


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
                f"{env_name(env)} has {space}"
            )
        if int(space.start) != 0:
            raise ValueError(f"env.{what} must start at 0; {env_name(env)} has {space}")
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
    rng = check_generator(seed, "seed")
    return rng, int(rng.integers(2**32))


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
        check_count(n_episodes, "n_episodes", minimum=0),
        as_schedule(alpha, "alpha", allow_zero=False),
        check_gamma(gamma),
        as_schedule(epsilon, "epsilon", allow_zero=True),
    )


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
