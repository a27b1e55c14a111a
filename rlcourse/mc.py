r"""Monte Carlo prediction: estimate utilities by averaging the returns that follow each state.

The Tseng lecture's first model-free method: the utility of a state is the
expected (discounted) sum of rewards from it,
:math:`U^\pi(s) = E[\sum_t \gamma^t R(S_t) \mid S_0 = s]`, so the average of
the returns observed after visits to ``s`` estimates it, with no model of
the transitions.  The lecture's data are *trials* such as::

    (1,1) -.04 -> (1,2) -.04 -> (1,3) -.04 -> (2,3) -.04 -> (3,3) -.04 -> (4,3) +1

each a sequence of ``(state, reward)`` pairs, the reward being the one
collected in that state.  The return after step ``t`` is
:math:`G_t = r_t + \gamma r_{t+1} + \gamma^2 r_{t+2} + \dots`.

* **first-visit** MC averages, per episode, only the return after the
  *first* visit to ``s``: the samples are independent and the estimate is
  unbiased;
* **every-visit** MC averages the returns after *every* visit: more
  samples, correlated within an episode, biased for a finite number of
  episodes but consistent.

Functions:

=================================  =================================================================
function                           what it does
=================================  =================================================================
:func:`parse_trial`                the lecture's text form of a trial into ``(state, reward)`` pairs
:func:`discounted_returns`         :math:`G_t` for every step of one episode
:func:`visit_returns`              the returns that follow each state (first or every visit)
:func:`mc_prediction`              their averages: the batch estimate ``{state: U(state)}``
:func:`mc_prediction_incremental`  the same one episode at a time, running mean or constant step
:func:`mc_policy_evaluation`       run a policy in a Gymnasium environment and estimate its values
=================================  =================================================================

In the cost notation of the Righetti lecture the same estimate is the
average of the observed discounted costs, :math:`J_\mu(x) \approx
\frac{1}{n}\sum_i \sum_t \alpha^t g(x_t, \mu(x_t))` with ``alpha`` the
discount; with rewards ``R = -g`` it is minus the package's estimate.
"""

from __future__ import annotations

import re
from collections.abc import Hashable, Iterable, Sequence
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np
from tqdm.auto import trange

from rlcourse._checks import check_count, check_gamma
from rlcourse._results import frozen_result
from rlcourse.policies import policy_sampler
from rlcourse.runs import make_env, play_episode, start_run, tabular_sizes
from rlcourse.schedules import Schedule, as_schedule

__all__ = [
    "PredictionResult",
    "discounted_returns",
    "mc_policy_evaluation",
    "mc_prediction",
    "mc_prediction_incremental",
    "parse_trial",
    "visit_returns",
]

Episode = Sequence[tuple[Hashable, float]]

_PAIR = re.compile(r"\(\s*(-?\d+)\s*,\s*(-?\d+)\s*\)\s*([+-]?(?:\d+\.?\d*|\.\d+))")


def parse_trial(text: str) -> list[tuple[tuple[int, int], float]]:
    """Read a trial written as on the slides, ``"(1,1) -.04 -> (1,2) -.04 -> ... -> (4,3) +1"``.

    Each pair is a ``(column, row)`` cell followed by its reward; the
    separators between pairs (``->``, ``~>``, arrows) are ignored.

    Examples
    --------
    >>> parse_trial("(1,1) -.04 -> (2,1) -.04 -> (3,1) -.04 -> (3,2) -.04 -> (4,2) -1")
    [((1, 1), -0.04), ((2, 1), -0.04), ((3, 1), -0.04), ((3, 2), -0.04), ((4, 2), -1.0)]
    """
    pairs = [((int(c), int(r)), float(x)) for c, r, x in _PAIR.findall(text)]
    if not pairs:
        raise ValueError(f"no '(column,row) reward' pairs found in {text!r}")
    rest = _PAIR.sub("", text)
    if re.search(r"[0-9A-Za-z]", rest):
        raise ValueError(f"could not read {text!r}: expected '(column,row) reward' pairs separated by arrows")
    return pairs


def discounted_returns(rewards: Sequence[float], gamma: float = 1.0) -> list[float]:
    """The return :math:`G_t = \\sum_{k \\ge t} \\gamma^{k-t} r_k` after every step, computed backwards.

    Examples
    --------
    >>> [round(g, 2) for g in discounted_returns([-0.04, -0.04, 1.0])]
    [0.92, 0.96, 1.0]
    >>> discounted_returns([1.0, 1.0, 1.0], gamma=0.5)
    [1.75, 1.5, 1.0]
    """
    gamma = check_gamma(gamma)
    out = [0.0] * len(rewards)
    g = 0.0
    for t in range(len(rewards) - 1, -1, -1):
        g = rewards[t] + gamma * g
        out[t] = g
    return out


def _check_episodes(episodes: Iterable[Episode]) -> list[list[tuple[Hashable, float]]]:
    if isinstance(episodes, (str, bytes)):
        raise TypeError("episodes must be a list of episodes, each a sequence of (state, reward) pairs; got a string")
    checked = []
    for i, episode in enumerate(episodes):
        if isinstance(episode, (str, bytes)):
            raise TypeError(f"episode {i} is a string; use parse_trial() to read the lecture's text form")
        pairs = []
        for t, pair in enumerate(episode):
            try:
                state, reward = pair
            except (TypeError, ValueError):
                raise ValueError(f"episode {i}, step {t}: expected a (state, reward) pair; got {pair!r}") from None
            try:
                hash(state)
            except TypeError:
                raise TypeError(f"episode {i}, step {t}: state {state!r} is not hashable") from None
            if isinstance(reward, bool) or not isinstance(reward, (int, float, np.integer, np.floating)):
                raise TypeError(f"episode {i}, step {t}: reward must be a number; got {reward!r}")
            if not np.isfinite(reward):
                raise ValueError(f"episode {i}, step {t}: reward {reward!r} is not finite")
            pairs.append((state, float(reward)))
        checked.append(pairs)
    return checked


def _visits(episode: list[tuple[Hashable, float]], gamma: float, first_visit: bool) -> list[tuple[Hashable, float]]:
    """(state, return) of the visits that count, in time order."""
    returns = discounted_returns([r for _, r in episode], gamma)
    seen: set = set()
    out = []
    for (state, _), g in zip(episode, returns):
        if first_visit and state in seen:
            continue
        seen.add(state)
        out.append((state, g))
    return out


def visit_returns(
    episodes: Iterable[Episode], gamma: float = 1.0, first_visit: bool = True
) -> dict[Hashable, list[float]]:
    """The returns that follow each state, first visits only or every visit.

    Parameters
    ----------
    episodes : iterable of sequences of (state, reward)
        States may be any hashable labels.
    gamma : float
        Discount factor in ``[0, 1]``.
    first_visit : bool
        Only the first visit of each state in each episode (True), or every visit.

    Returns
    -------
    dict
        ``{state: [returns, in episode and time order]}``, states in order of first appearance.

    Examples
    --------
    >>> trial = [("A", 0.0), ("B", 1.0), ("A", 0.0), ("C", 2.0)]
    >>> visit_returns([trial])
    {'A': [3.0], 'B': [3.0], 'C': [2.0]}
    >>> visit_returns([trial], first_visit=False)
    {'A': [3.0, 2.0], 'B': [3.0], 'C': [2.0]}
    """
    gamma = check_gamma(gamma)
    out: dict[Hashable, list[float]] = {}
    for episode in _check_episodes(episodes):
        for state, g in _visits(episode, gamma, first_visit):
            out.setdefault(state, []).append(g)
    return out


def mc_prediction(episodes: Iterable[Episode], gamma: float = 1.0, first_visit: bool = True) -> dict[Hashable, float]:
    """Monte Carlo estimates of the utilities: the average return after each state.

    .. math::

        \\hat U(s) = \\frac{1}{n(s)} \\sum_{i=1}^{n(s)} G^{(i)}(s),

    where :math:`G^{(i)}(s)` are the returns listed by :func:`visit_returns`.

    Parameters
    ----------
    episodes : iterable of sequences of (state, reward)
        States may be any hashable labels, e.g. ``(column, row)`` tuples.
    gamma : float
        Discount factor in ``[0, 1]`` (the lecture's trials use 1).
    first_visit : bool
        First-visit (True) or every-visit (False) Monte Carlo.

    Returns
    -------
    dict
        ``{state: estimate}`` for every state that occurs, in order of first appearance.

    Examples
    --------
    The three trials of the Tseng lecture.  Each step pays -0.04 except the
    exits, so the first two trials return 7 x (-0.04) + 1 = 0.72 from
    (1,1) and the third 4 x (-0.04) - 1 = -1.16:

    >>> trials = [parse_trial(t) for t in [
    ...     "(1,1) -.04 (1,2) -.04 (1,3) -.04 (1,2) -.04 (1,3) -.04 (2,3) -.04 (3,3) -.04 (4,3) +1",
    ...     "(1,1) -.04 (1,2) -.04 (1,3) -.04 (2,3) -.04 (3,3) -.04 (3,2) -.04 (3,3) -.04 (4,3) +1",
    ...     "(1,1) -.04 (2,1) -.04 (3,1) -.04 (3,2) -.04 (4,2) -1"]]
    >>> u = mc_prediction(trials)
    >>> round(u[(1, 1)], 4)   # (0.72 + 0.72 - 1.16) / 3
    0.0933
    >>> round(mc_prediction(trials, first_visit=False)[(1, 2)], 4)   # (0.76 + 0.84 + 0.76) / 3
    0.7867
    """
    return {state: float(np.mean(gs)) for state, gs in visit_returns(episodes, gamma, first_visit).items()}


def mc_prediction_incremental(
    episodes: Iterable[Episode],
    gamma: float = 1.0,
    first_visit: bool = True,
    *,
    alpha: float | str | Schedule | None = None,
    v0: float = 0.0,
) -> dict[Hashable, float]:
    """Monte Carlo prediction one return at a time: :math:`U(s) \\leftarrow U(s) + \\alpha (G - U(s))`.

    The returns are used in episode order and, within an episode, in time
    order.  With ``alpha=None`` the step is ``1/n`` at the ``n``-th return
    of ``s`` (the running mean): the result equals :func:`mc_prediction`
    up to rounding, without storing any return.  With a constant ``alpha``
    recent returns weigh more (an exponential moving average that starts
    from ``v0``), which is what one wants when the policy changes.

    Parameters
    ----------
    episodes, gamma, first_visit
        As for :func:`mc_prediction`.
    alpha : None, float, str or Schedule
        Step size: None for the running mean, a number in ``(0, 1]``, or a
        :class:`~rlcourse.schedules.Schedule` (its episode clock is the
        episode index, its visit clock the number of returns of ``s`` so
        far).
    v0 : float
        Initial estimate of every state.

    Examples
    --------
    >>> episodes = [[("s", 1.0)], [("s", 0.0)], [("s", 2.0)]]
    >>> mc_prediction_incremental(episodes)   # the mean, 1.0
    {'s': 1.0}
    >>> mc_prediction_incremental(episodes, alpha=0.5)   # 0 -> 0.5 -> 0.25 -> 1.125
    {'s': 1.125}
    """
    gamma = check_gamma(gamma)
    step = as_schedule("1/N" if alpha is None else alpha, "alpha", allow_zero=False)
    v: dict[Hashable, float] = {}
    n: dict[Hashable, int] = {}
    for k, episode in enumerate(_check_episodes(episodes)):
        for state, g in _visits(episode, gamma, first_visit):
            n[state] = n.get(state, 0) + 1
            old = v.get(state, float(v0))
            v[state] = old + step.value(k, n[state]) * (g - old)
    return v


# ----------------------------------------------------------------------
# Prediction by running a policy in an environment
# ----------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class PredictionResult:
    """Result of :func:`mc_policy_evaluation` and :func:`rlcourse.td.td0_policy_evaluation`.

    Attributes
    ----------
    v : ndarray, shape (S,)
        The estimates after the last episode (``v0`` for states never updated).
    visits : ndarray of int, shape (S,)
        Number of updates of each state.
    history : ndarray, shape (n_episodes, S)
        The estimates after each episode, ``history[-1] == v``.
    episode_returns : ndarray, shape (n_episodes,)
        Sum of the (undiscounted) rewards of each episode.
    episode_lengths : ndarray of int, shape (n_episodes,)
        Number of steps of each episode.
    n_steps : int
        Total number of environment steps.
    n_truncated : int
        Episodes cut by a time limit rather than terminated.  Monte Carlo
        uses their (shortened) returns as they are, which biases the
        estimates; TD keeps bootstrapping through the cut.
    """

    v: np.ndarray
    visits: np.ndarray
    history: np.ndarray
    episode_returns: np.ndarray
    episode_lengths: np.ndarray
    n_steps: int
    n_truncated: int


def mc_policy_evaluation(
    env: gym.Env | str,
    policy: Any,
    n_episodes: int,
    *,
    gamma: float = 1.0,
    first_visit: bool = True,
    alpha: float | str | Schedule | None = None,
    v0: float = 0.0,
    seed: int | np.random.Generator,
    progress: bool = False,
) -> PredictionResult:
    """Estimate the values of a fixed policy by Monte Carlo, running it in an environment.

    Each episode is played to its end (as in
    :func:`rlcourse.runs.generate_episode`), then every counted visit
    (first or every) moves the estimate of its state towards the return
    that followed:
    ``v[s] += alpha_n * (G - v[s])``.  With ``alpha=None`` (the running
    mean, ``alpha_n = 1/n``) the estimate is the plain average of the
    returns, as in :func:`mc_prediction`.

    Parameters
    ----------
    env : gymnasium.Env or str
        An environment with ``Discrete`` spaces, or its id.
    policy : array_like, shape (S,) of int or (S, A) of probabilities
        The policy to evaluate.
    n_episodes : int
        Number of episodes, ``>= 0``.
    gamma : float
        Discount factor in ``[0, 1]``.
    first_visit : bool
        First-visit (True) or every-visit (False) Monte Carlo.
    alpha : None, float, str or Schedule
        Step size; None for the running mean (see
        :func:`mc_prediction_incremental`).
    v0 : float
        Initial estimate.
    seed : int or numpy.random.Generator
        Seeds the run as described in :func:`rlcourse.runs.start_run`.
    progress : bool
        Show a progress bar (tqdm) over the episodes.

    Returns
    -------
    PredictionResult

    Examples
    --------
    The optimal policy of the 4x3 world, whose exact value at (1,1) is 0.7053:

    >>> from rlcourse.dp import policy_iteration
    >>> from rlcourse.envs import GridWorld
    >>> env = GridWorld()
    >>> pi = policy_iteration(env.to_mdp()).policy
    >>> result = mc_policy_evaluation(env, pi, 2000, seed=0)
    >>> print(round(result.v[0], 2), result.n_truncated)
    0.7 0
    """
    env = make_env(env)
    S, A = tabular_sizes(env)
    act = policy_sampler(policy, S, A)
    n_episodes = check_count(n_episodes, "n_episodes", minimum=0)
    gamma = check_gamma(gamma)
    step = as_schedule("1/N" if alpha is None else alpha, "alpha", allow_zero=False)
    rng, env_seed = start_run(seed)

    v = np.full(S, float(v0))
    visits = np.zeros(S, dtype=np.int64)
    history = np.empty((n_episodes, S))
    returns = np.empty(n_episodes)
    lengths = np.empty(n_episodes, dtype=np.int64)
    n_truncated = 0
    for k in trange(n_episodes, disable=not progress, desc="Monte Carlo"):
        # 1. Play one whole episode with the fixed policy.
        episode, terminated = play_episode(env, act, rng, seed=env_seed if k == 0 else None)
        n_truncated += not terminated
        # 2. Move each counted visit's estimate towards the return that followed it.
        for state, g in _visits(episode, gamma, first_visit):
            visits[state] += 1
            v[state] += step.value(k, visits[state]) * (g - v[state])
        history[k] = v
        returns[k] = sum(r for _, r in episode)
        lengths[k] = len(episode)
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
