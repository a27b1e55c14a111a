r"""Temporal-difference learning of state values: the TD(0) update and TD(0) prediction.

Monte Carlo waits for the end of an episode to learn from its return; TD
learns after **every step**, from the reward and its own estimate of the
next state (it *bootstraps*).  The update of both lectures, side by side:

=====================  ==============================================================  ===============================================================
                       reward notation (Tseng)                                         cost notation (Righetti)
=====================  ==============================================================  ===============================================================
TD error               :math:`\delta = R(s) + \gamma U(s') - U(s)`                     :math:`\delta_t = g(x_t, \mu(x_t)) + \alpha J_\mu(x_{t+1}) - J_\mu(x_t)`
update                 :math:`U(s) \leftarrow U(s) + \alpha\,\delta`                   :math:`J_\mu(x_t) \leftarrow J_\mu(x_t) + \gamma\,\delta_t`
discount / step size   :math:`\gamma` / :math:`\alpha`                                 :math:`\alpha` / :math:`\gamma`
=====================  ==============================================================  ===============================================================

The package always calls the discount ``gamma`` and the step size
``alpha``: :func:`td_update` ``(value, reward, next_value, alpha, gamma)``
is the left column; for the right one pass the cost's negative as the
reward (``J = -U``), the lecture's ``alpha`` as ``gamma`` and its ``gamma``
as ``alpha``.

Only the observed transition ``s -> s'`` enters the update, never the
transition probabilities: TD needs no model.

**Terminated versus truncated.**  When a step ends the episode because the
agent reached a terminal state (``terminated``), there is no future and
the target is the reward alone.  When a time limit cuts the episode
(``truncated``), the state reached still has a future: the target keeps
``gamma * U(s')``.  :func:`td0_policy_evaluation` bootstraps on
``terminated`` only.
"""  # noqa: E501 (the table of the two notations is wider than a line)

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from tqdm.auto import trange

from rlcourse._checks import check_count, check_gamma, check_real
from rlcourse._results import frozen_result
from rlcourse.mc import PredictionResult
from rlcourse.policies import policy_sampler
from rlcourse.runs import make_env, start_run, tabular_sizes
from rlcourse.schedules import Schedule, as_schedule

__all__ = ["PredictionResult", "td0_policy_evaluation", "td_error", "td_update"]


def td_error(value: float, reward: float, next_value: float, gamma: float) -> float:
    r"""The TD error :math:`\delta = r + \gamma U(s') - U(s)`.

    Examples
    --------
    >>> round(td_error(0.34, -0.04, 0.48, 1.0), 10)
    0.1
    """
    check_gamma(gamma)
    return reward + gamma * next_value - value


def td_update(value: float, reward: float, next_value: float, alpha: float, gamma: float) -> float:
    r"""One TD(0) update: :math:`U(s) + \alpha\,(r + \gamma U(s') - U(s))`.

    Parameters
    ----------
    value : float
        The current estimate :math:`U(s)`.
    reward : float
        The reward of the step, :math:`R(s)` in the Tseng lecture.
    next_value : float
        The estimate :math:`U(s')` of the state reached; pass 0 when the
        step *terminated* the episode (but not when it was only truncated).
    alpha : float
        Step size in ``(0, 1]`` (the Righetti lecture's :math:`\gamma`).
    gamma : float
        Discount factor in ``[0, 1]`` (the Righetti lecture's :math:`\alpha`).

    Returns
    -------
    float
        The new estimate of :math:`U(s)`.  Numpy arrays work too, elementwise.

    Examples
    --------
    The worked example of the Tseng lecture: ``s = (3,1)`` with
    ``U(s) = 0.34``, ``s' = (3,2)`` with ``U(s') = 0.48``, ``R(s) = -0.04``,
    ``gamma = 1``, ``alpha = 0.1``:

    >>> round(td_update(0.34, -0.04, 0.48, alpha=0.1, gamma=1.0), 10)   # 0.34 + 0.1 * 0.1
    0.35
    >>> td_update(0.34, -0.04, 0.48, alpha=0.0, gamma=1.0)
    Traceback (most recent call last):
    ...
    ValueError: alpha must be in (0, 1]; got 0.0
    """
    check_real(alpha, "alpha", 0, 1, low_open=True)
    check_gamma(gamma)
    return value + alpha * (reward + gamma * next_value - value)


def td0_policy_evaluation(
    env: gym.Env | str,
    policy: Any,
    n_episodes: int,
    *,
    alpha: float | str | Schedule,
    gamma: float = 1.0,
    v0: float = 0.0,
    seed: int | np.random.Generator,
    progress: bool = False,
) -> PredictionResult:
    """TD(0) prediction: estimate the values of a fixed policy, updating after every step.

    The algorithm of the Righetti lecture ("TD(0) learning for estimating
    J_mu"), in the reward notation: for each episode, from the start state,
    repeat: take ``a = policy(s)``, observe ``r, s'``, update
    ``v[s] = td_update(v[s], r, v[s'], alpha, gamma)``, move to ``s'``.

    Parameters
    ----------
    env : gymnasium.Env or str
        An environment with ``Discrete`` spaces, or its id.
    policy : array_like, shape (S,) of int or (S, A) of probabilities
        The policy to evaluate.
    n_episodes : int
        Number of episodes, ``>= 0``.
    alpha : float, str or Schedule
        Step size in ``(0, 1]``.  A :class:`~rlcourse.schedules.Schedule`
        sees the episode index and ``N(s)``, the number of updates of the
        state so far; ``"1/N"`` makes each estimate the running average of
        its targets.
    gamma : float
        Discount factor in ``[0, 1]``.
    v0 : float
        Initial estimate of every state.
    seed : int or numpy.random.Generator
        Seeds the run as described in :func:`rlcourse.runs.start_run`.
    progress : bool
        Show a progress bar (tqdm) over the episodes.

    Returns
    -------
    PredictionResult

    Examples
    --------
    >>> from rlcourse.dp import policy_iteration
    >>> from rlcourse.envs import GridWorld
    >>> env = GridWorld()
    >>> pi = policy_iteration(env.to_mdp()).policy
    >>> result = td0_policy_evaluation(env, pi, 2000, alpha=0.05, seed=0)
    >>> print(round(result.v[0], 1))   # exact: 0.7053
    0.7
    """
    env = make_env(env)
    S, A = tabular_sizes(env)
    act = policy_sampler(policy, S, A)
    n_episodes = check_count(n_episodes, "n_episodes", minimum=0)
    gamma = check_gamma(gamma)
    step = as_schedule(alpha, "alpha", allow_zero=False)
    rng, env_seed = start_run(seed)

    v = np.full(S, float(v0))
    visits = np.zeros(S, dtype=np.int64)
    history = np.empty((n_episodes, S))
    returns = np.zeros(n_episodes)
    lengths = np.zeros(n_episodes, dtype=np.int64)
    n_truncated = 0
    for k in trange(n_episodes, disable=not progress, desc="TD(0)"):
        s, _ = env.reset(seed=env_seed if k == 0 else None)
        s = int(s)
        while True:
            s_next, r, terminated, truncated, _ = env.step(act(s, rng))
            s_next = int(s_next)
            visits[s] += 1
            # Bootstrap on `terminated` only: a terminal state has no future
            # (target = r), but a state where a time limit cut the episode
            # (`truncated`) does.
            next_value = 0.0 if terminated else v[s_next]
            v[s] = td_update(v[s], r, next_value, step.value(k, visits[s]), gamma)
            returns[k] += r
            lengths[k] += 1
            if terminated or truncated:
                break
            s = s_next
        n_truncated += not terminated
        history[k] = v
    return frozen_result(
        PredictionResult,
        v=v,
        visits=visits,
        history=history,
        episode_returns=returns,
        episode_lengths=lengths,
        n_steps=int(lengths.sum()),
        n_truncated=n_truncated,
    )
