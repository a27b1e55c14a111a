r"""Policy gradient: a softmax policy, its exact gradient, REINFORCE, actor-critic, and a Gaussian policy.

Most modern RL algorithms optimise a *policy* directly: a parametrised
:math:`\pi_\theta(a \mid s)` whose parameters climb the expected return
:math:`J(\theta) = E[G_0] = \sum_s \mu(s)\, v_{\pi_\theta}(s)` (``mu`` the
start distribution).  The tabular case, one preference :math:`\theta(s, a)`
per state and action, uses the **softmax policy**

.. math::

    \pi_\theta(a \mid s) = \frac{e^{\theta(s, a)}}{\sum_b e^{\theta(s, b)}}, \qquad
    \frac{\partial \log \pi_\theta(a \mid s)}{\partial \theta(s, b)} = [a = b] - \pi_\theta(b \mid s).

The **policy gradient theorem** gives the gradient from quantities of the
model:

.. math::

    \frac{\partial J}{\partial \theta(s, b)} = d_\pi(s)\, \pi(b \mid s)\, \big(q_\pi(s, b) - v_\pi(s)\big),
    \qquad d_\pi^\top = \mu^\top (I - \gamma P_\pi)^{-1},

with :math:`d_\pi(s) = \sum_t \gamma^t \Pr(s_t = s)` the discounted visits
(:func:`exact_policy_gradient`, built on :mod:`rlcourse.dp`).  Without a
model, each episode gives an unbiased sample of it,
:math:`\sum_t \gamma^t (G_t - b(s_t))\, \nabla \log \pi(a_t \mid s_t)`, for
any baseline :math:`b` that does not depend on the action
(:func:`episode_gradients`); **REINFORCE** (:func:`reinforce`) steps along
it after every episode, and **actor-critic** (:func:`actor_critic`) replaces
:math:`G_t - b(s_t)` by the TD error :math:`\delta_t = r + \gamma v(s') -
v(s)` of a learned critic and steps after every transition.

In the cost notation of the Righetti lecture (cost :math:`g = -r`, discount
:math:`\alpha`, step size :math:`\gamma`) the same methods *descend*
:math:`E[\sum_t \alpha^t g_t]`: :math:`\theta \leftarrow \theta - \gamma\,
\hat\nabla`.  Like the sampled gradient of :mod:`rlcourse.trajopt`, they
improve by trying and measuring; there the unknowns are the controls of one
trajectory, here the parameters of a policy that acts in every state.

**Conventions** are those of :func:`rlcourse.control.q_learning`: environments
with ``Discrete`` spaces (or their id), one generator per run
(:func:`rlcourse.runs.start_run`), frozen results with
``episode_returns``, ``episode_lengths`` and the greedy ``policy``, and the
signpost: **bootstrap on terminated, never on truncated** (a state where the
time limit cut the episode still has a future, which the critic or the
baseline estimates).  The learners take constant step sizes, which may
exceed 1 (a preference is not a probability).

**Portable decisions.**  Inside the learning loops the softmax is computed
on Python floats in a fixed order (``math.exp`` of the preferences minus
their maximum, summed left to right) and the action is drawn by comparing
one ``rng.random()`` with the cumulative sums; the powers :math:`\gamma^t`
are products, not ``gamma ** t`` (libm's ``pow``); nothing goes through BLAS.
A different ``exp`` in the last bit (libm differs between systems) changes
an action only if the uniform draw falls within about ``1e-16`` of a
boundary.  :func:`softmax_policy`, :func:`exact_policy_gradient` and
:func:`policy_value` use numpy and linear solves (exact to rounding, not to
the bit).  The Gaussian learner on continuous actions computes its mean as
an elementwise product summed in a fixed order.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np
from tqdm.auto import trange

from rlcourse._checks import check_array, check_callable, check_count, check_gamma, check_positive
from rlcourse._results import frozen_result
from rlcourse.dp import bellman_backup, greedy_policy, policy_chain, policy_evaluation_exact
from rlcourse.mdp import TabularMDP
from rlcourse.runs import make_env, start_run, tabular_sizes

__all__ = [
    "GaussianPolicyResult",
    "PolicyGradientResult",
    "actor_critic",
    "episode_gradients",
    "exact_policy_gradient",
    "gaussian_reinforce",
    "policy_value",
    "reinforce",
    "softmax_policy",
]


# ----------------------------------------------------------------------
# The softmax policy and its exact gradient
# ----------------------------------------------------------------------


def softmax_policy(theta: Any) -> np.ndarray:
    r"""The softmax policy of a table of preferences, :math:`\pi(a \mid s) \propto e^{\theta(s, a)}`.

    The maximum of each row is subtracted before the exponential (which
    changes nothing but keeps it from overflowing).

    Parameters
    ----------
    theta : array_like, shape (S, A)

    Returns
    -------
    ndarray, shape (S, A)
        Rows are probability distributions over actions.

    Examples
    --------
    >>> softmax_policy([[0.0, 0.0], [np.log(3.0), 0.0]]).tolist()
    [[0.5, 0.5], [0.75, 0.25]]
    """
    theta = _check_theta(theta)
    e = np.exp(theta - theta.max(axis=1, keepdims=True))
    return e / e.sum(axis=1, keepdims=True)


def policy_value(mdp: TabularMDP, theta: Any, start: Any = None) -> float:
    r"""The objective :math:`J(\theta) = \sum_s \mu(s)\, v_{\pi_\theta}(s)` of the softmax policy, from the model.

    The values come from :func:`rlcourse.dp.policy_evaluation_exact` of
    :func:`softmax_policy` ``(theta)``.

    Parameters
    ----------
    mdp : TabularMDP
    theta : array_like, shape (S, A)
    start : int, array_like of shape (S,), or None
        The start distribution :math:`\mu`: a state index, a distribution,
        or None for uniform over all states.

    Examples
    --------
    >>> from rlcourse.examples import two_state
    >>> mdp = two_state(gamma=0.9)
    >>> round(policy_value(mdp, np.zeros((2, 2)), start=0), 10)   # uniform policy: v(A) = -0.5
    -0.5
    """
    mu = _start_distribution(mdp, start)
    return float(mu @ policy_evaluation_exact(mdp, softmax_policy(theta)))


def exact_policy_gradient(mdp: TabularMDP, theta: Any, start: Any = None) -> np.ndarray:
    r"""The gradient :math:`\partial J / \partial \theta(s, a)` of the softmax policy, by the policy gradient theorem.

    .. math::

        \frac{\partial J}{\partial \theta(s, a)} = d_\pi(s)\, \pi(a \mid s)\, \big(q_\pi(s, a) - v_\pi(s)\big),
        \qquad d_\pi^\top (I - \gamma P_\pi) = \mu^\top,

    with :math:`v_\pi` by exact policy evaluation, :math:`q_\pi` by one
    Bellman backup of it, and :math:`P_\pi` from
    :func:`rlcourse.dp.policy_chain` (zero rows at terminal states: a
    terminal state is visited, pays, and the process stops).  The sum of
    each row is zero: adding a constant to a state's preferences does not
    change the policy.

    Parameters
    ----------
    mdp : TabularMDP
        With ``gamma < 1``, or with terminal states that every policy reaches
        (a softmax policy tries every action, so it is proper whenever some
        policy is).
    theta : array_like, shape (S, A)
    start : int, array_like of shape (S,), or None
        The start distribution :math:`\mu` (see :func:`policy_value`).

    Returns
    -------
    ndarray, shape (S, A)

    Examples
    --------
    In the two-state MDP, moving from A costs 1 and staying in B pays 1; at
    the uniform policy the gradient says: in A stay, in B stay:

    >>> from rlcourse.examples import two_state
    >>> grad = exact_policy_gradient(two_state(gamma=0.9), np.zeros((2, 2)), start=0)
    >>> (grad[:, 0] > 0).tolist(), np.abs(grad.sum(axis=1)).max() < 1e-12
    ([True, True], np.True_)
    """
    if not isinstance(mdp, TabularMDP):
        raise TypeError(f"mdp must be a TabularMDP; got {type(mdp).__name__}")
    mu = _start_distribution(mdp, start)
    pi = softmax_policy(theta)
    if pi.shape != (mdp.n_states, mdp.n_actions):
        raise ValueError(f"theta must have shape (S, A) = {(mdp.n_states, mdp.n_actions)}; got {pi.shape}")
    v = policy_evaluation_exact(mdp, pi)
    q = bellman_backup(mdp, v)
    P_pi, _ = policy_chain(mdp, pi)
    d = _discounted_visits(P_pi, mdp.gamma, mu)
    return d[:, None] * pi * (q - v[:, None])


def _discounted_visits(P_pi: Any, gamma: float, mu: np.ndarray) -> np.ndarray:
    """``d`` with ``d^T (I - gamma P_pi) = mu^T``, dense or sparse ``P_pi``."""
    S = mu.size
    if isinstance(P_pi, np.ndarray):
        return np.linalg.solve((np.eye(S) - gamma * P_pi).T, mu)
    import scipy.sparse
    import scipy.sparse.linalg

    return scipy.sparse.linalg.spsolve((scipy.sparse.identity(S, format="csr") - gamma * P_pi).T.tocsc(), mu)


# ----------------------------------------------------------------------
# Acting with a softmax policy (Python floats, fixed order)
# ----------------------------------------------------------------------


def _softmax_row(prefs: list[float]) -> list[float]:
    """Softmax of one row of preferences on Python floats, summed left to right."""
    top = max(prefs)
    e = [math.exp(p - top) for p in prefs]
    total = 0.0
    for x in e:
        total += x
    return [x / total for x in e]


def _sample(probs: list[float], rng: np.random.Generator) -> int:
    """An action drawn from ``probs``: the first whose cumulative sum exceeds one ``rng.random()``."""
    u = rng.random()
    c = 0.0
    for a in range(len(probs) - 1):
        c += probs[a]
        if u < c:
            return a
    return len(probs) - 1  # the last action takes what rounding leaves of the sum


def _powers(gamma: float, n: int) -> list[float]:
    """``[1, gamma, gamma^2, ..., gamma^(n-1)]`` by repeated multiplication (``**`` is libm's pow, not portable)."""
    out = [1.0] * n
    for t in range(1, n):
        out[t] = out[t - 1] * gamma
    return out


def _run_episode(env: gym.Env, theta: list[list[float]], rng: np.random.Generator, seed: int | None):
    """One episode of the softmax policy: states, actions, rewards, the probabilities used, and how it ended."""
    s, _ = env.reset(seed=seed)
    s = int(s)
    states, actions, rewards, probs = [], [], [], []
    while True:
        p = _softmax_row(theta[s])
        a = _sample(p, rng)
        s_next, r, terminated, truncated, _ = env.step(a)
        states.append(s)
        actions.append(a)
        rewards.append(float(r))
        probs.append(p)
        if terminated or truncated:
            return states, actions, rewards, probs, bool(terminated), int(s_next)
        s = int(s_next)


# ----------------------------------------------------------------------
# Monte Carlo: the REINFORCE estimate and REINFORCE
# ----------------------------------------------------------------------


def episode_gradients(
    env: gym.Env | str,
    theta: Any,
    n_episodes: int,
    *,
    gamma: float,
    seed: int | np.random.Generator,
    baseline: Any = None,
) -> np.ndarray:
    r"""REINFORCE's estimate of :math:`\nabla J(\theta)` from each of ``n_episodes`` episodes, ``theta`` held fixed.

    .. math::

        \hat g = \sum_{t=0}^{T-1} \gamma^t \big(G_t - b(s_t)\big)\, \nabla_\theta \log \pi_\theta(a_t \mid s_t),
        \qquad G_t = \sum_{k \ge t} \gamma^{k-t} r_{k+1}.

    Each estimate is unbiased for :func:`exact_policy_gradient` with the
    environment's start distribution, for every baseline ``b`` that does not
    depend on the action (its term has expectation
    :math:`b(s) \sum_a \nabla \pi(a \mid s) = 0`); a good baseline
    (:math:`b \approx v_\pi`) reduces the variance.  For these tests and
    pictures the episodes must terminate: a truncated episode's return is
    incomplete, and it is refused here.

    Parameters
    ----------
    env : gymnasium.Env or str
        ``Discrete`` spaces; no time limit that cuts episodes.
    theta : array_like, shape (S, A)
    n_episodes : int
    gamma : float
    seed : int or numpy.random.Generator
    baseline : array_like of shape (S,), optional
        :math:`b(s)`, e.g. the exact :math:`v_\pi`.

    Returns
    -------
    ndarray, shape (n_episodes, S, A)

    Examples
    --------
    >>> from rlcourse.envs import GridWorld
    >>> g = episode_gradients(GridWorld(), np.zeros((11, 4)), 5, gamma=1.0, seed=0)
    >>> g.shape, bool(np.allclose(g.sum(axis=2), 0.0))   # each row of a softmax gradient sums to 0
    ((5, 11, 4), True)
    """
    env = make_env(env)
    S, A = tabular_sizes(env)
    theta = _check_theta(theta, (S, A)).tolist()
    n_episodes = check_count(n_episodes, "n_episodes", minimum=0)
    gamma = check_gamma(gamma)
    what = f"values b(s), shape ({S},)"
    b = np.zeros(S) if baseline is None else check_array(baseline, "baseline", ndim=(1,), what=what)
    if b.shape != (S,):
        raise ValueError(f"baseline must have shape ({S},), one value per state; got {b.shape}")
    b = b.tolist()
    rng, env_seed = start_run(seed)
    out = np.zeros((n_episodes, S, A))
    for k in range(n_episodes):
        states, actions, rewards, probs, terminated, _ = _run_episode(env, theta, rng, env_seed if k == 0 else None)
        if not terminated:
            raise ValueError("an episode was truncated: episode_gradients needs episodes that terminate")
        G = 0.0
        discount = _powers(gamma, len(states))
        for t in reversed(range(len(states))):
            G = rewards[t] + gamma * G
            s, a, p = states[t], actions[t], probs[t]
            scale = discount[t] * (G - b[s])
            for c in range(A):  # d log pi(a|s) / d theta(s, c) = [a = c] - pi(c|s)
                out[k, s, c] += scale * ((c == a) - p[c])
    return out


@dataclass(frozen=True, eq=False)
class PolicyGradientResult:
    """Result of :func:`reinforce` and :func:`actor_critic`.

    Attributes
    ----------
    theta : ndarray, shape (S, A)
        The learned preferences.
    probabilities : ndarray, shape (S, A)
        The softmax policy of ``theta`` (:func:`softmax_policy`): the policy learned.
    policy : ndarray of int, shape (S,)
        Its greedy version, the most probable action of each state
        (``rlcourse.dp.greedy_policy(theta)``: exact ties, such as the
        zeros of a state never visited, go to action 0).
    v : ndarray, shape (S,), or None
        The critic (actor-critic) or the learned baseline (REINFORCE with
        ``baseline=True``); None for REINFORCE without baseline.
    episode_returns : ndarray, shape (n_episodes,)
        Undiscounted sum of the rewards of each episode.
    episode_lengths : ndarray of int, shape (n_episodes,)
    n_steps : int
        Total number of environment steps.
    """

    theta: np.ndarray
    probabilities: np.ndarray
    policy: np.ndarray
    v: np.ndarray | None
    episode_returns: np.ndarray
    episode_lengths: np.ndarray
    n_steps: int


def _result(theta, v, returns, lengths) -> PolicyGradientResult:
    theta = np.array(theta, dtype=np.float64)
    return frozen_result(
        PolicyGradientResult,
        theta=theta,
        probabilities=softmax_policy(theta),
        policy=greedy_policy(theta),
        v=None if v is None else np.array(v, dtype=np.float64),
        episode_returns=returns,
        episode_lengths=lengths,
        n_steps=int(lengths.sum()),
    )


def reinforce(
    env: gym.Env | str,
    n_episodes: int,
    *,
    alpha: float,
    gamma: float,
    baseline: bool,
    seed: int | np.random.Generator,
    alpha_baseline: float = 0.1,
    progress: bool = False,
) -> PolicyGradientResult:
    r"""REINFORCE (Williams 1992) with a softmax policy, with or without a learned baseline.

    After each episode :math:`s_0, a_0, r_1, \dots, s_T`, for
    :math:`t = 0, \dots, T-1`:

    .. math::

        G_t = \sum_{k \ge t} \gamma^{k-t} r_{k+1}, \qquad
        \theta(s_t, \cdot) \leftarrow \theta(s_t, \cdot) + \alpha\, \gamma^t \big(G_t - b(s_t)\big)
        \nabla_{\theta(s_t, \cdot)} \log \pi(a_t \mid s_t),

    with the gradient of the softmax, :math:`[a_t = c] - \pi(c \mid s_t)`,
    taken at the policy that played the episode (the preferences change
    only once the episode is over, so the step is the episode's sample of
    :math:`\nabla J`, :func:`episode_gradients`).  With ``baseline=True``
    the baseline is a table :math:`b(s)` learned alongside, by the Monte
    Carlo update :math:`b(s_t) \leftarrow b(s_t) + \alpha_b (G_t -
    b(s_t))` (Sutton and Barto's "REINFORCE with baseline"); without, :math:`b = 0`.

    The step-size advice of :func:`actor_critic` applies: scale ``alpha`` to
    the size of the returns.

    **Truncated episodes.**  REINFORCE needs the return; when a time limit
    cuts an episode (``truncated=True``), the state reached is not terminal
    and the missing tail is not zero: with a baseline, the return is
    completed with :math:`\gamma^{T-t} b(s_T)`; without one it is cut
    short (a bias).  Only ``terminated`` means "no future".

    Parameters
    ----------
    env : gymnasium.Env or str
        An environment with ``Discrete`` observation and action spaces, or its id.
    n_episodes : int
    alpha : float
        Step size of the preferences, ``> 0``.
    gamma : float
        Discount factor in ``[0, 1]``.
    baseline : bool
        Learn and subtract a state-value baseline.
    seed : int or numpy.random.Generator
        Seeds the run (as for :func:`rlcourse.control.q_learning`).
    alpha_baseline : float
        Step size of the baseline, ``> 0``.
    progress : bool
        Show a progress bar over episodes.

    Returns
    -------
    PolicyGradientResult

    Examples
    --------
    >>> from rlcourse.envs import GridWorld
    >>> result = reinforce(GridWorld(), 300, alpha=0.5, gamma=1.0, baseline=True, seed=0)
    >>> bool(result.episode_returns[-100:].mean() > result.episode_returns[:100].mean())
    True
    """
    env, S, A, n_episodes, gamma = _setup(env, n_episodes, gamma)
    alpha = check_positive(alpha, "alpha")
    if not isinstance(baseline, bool):
        raise TypeError(f"baseline must be True or False; got {baseline!r}")
    alpha_b = check_positive(alpha_baseline, "alpha_baseline")
    rng, env_seed = start_run(seed)
    theta = [[0.0] * A for _ in range(S)]  # preferences theta[s][a] as Python floats
    b = [0.0] * S  # the baseline b(s) (stays 0 without baseline)
    returns = np.zeros(n_episodes)
    lengths = np.zeros(n_episodes, dtype=np.int64)

    # The policy-gradient chapter prints this loop (inspect.getsource): formatting it would change the
    # chapter's stored output, so it keeps its own layout.
    # fmt: off
    for k in trange(n_episodes, disable=not progress, desc="REINFORCE"):
        states, actions, rewards, probs, terminated, s_last = _run_episode(
            env, theta, rng, env_seed if k == 0 else None)
        # Bootstrap on `terminated` only: a cut episode still has a future, estimated by b.
        G = 0.0 if terminated or not baseline else b[s_last]
        discount = _powers(gamma, len(states))  # gamma^t
        for t in reversed(range(len(states))):
            G = rewards[t] + gamma * G
            s, a, p = states[t], actions[t], probs[t]
            delta = G - b[s]
            if baseline:
                b[s] += alpha_b * delta
            step = alpha * discount[t] * delta
            for c in range(A):
                theta[s][c] += step * ((c == a) - p[c])
        returns[k] = math.fsum(rewards)
        lengths[k] = len(rewards)

    return _result(theta, b if baseline else None, returns, lengths)
    # fmt: on


# ----------------------------------------------------------------------
# Actor-critic
# ----------------------------------------------------------------------


def actor_critic(
    env: gym.Env | str,
    n_episodes: int,
    *,
    alpha_actor: float,
    alpha_critic: float,
    gamma: float,
    seed: int | np.random.Generator,
    progress: bool = False,
) -> PolicyGradientResult:
    r"""One-step actor-critic with a softmax actor and a TD(0) critic (Sutton and Barto, section 13.5).

    After every transition :math:`(s, a, r, s')`:

    .. math::

        \delta = r + \gamma\, v(s') - v(s) \quad (\delta = r - v(s) \text{ if } s' \text{ is terminal}),

        v(s) \leftarrow v(s) + \alpha_c\, \delta, \qquad
        \theta(s, \cdot) \leftarrow \theta(s, \cdot)
        + \alpha_a\, I\, \delta\, \nabla_{\theta(s, \cdot)} \log \pi(a \mid s),

    with :math:`I = \gamma^t` at the ``t``-th step of the episode.  The
    critic's TD error replaces REINFORCE's :math:`G_t - b(s_t)`: it is
    available at once (no need to wait for the end of the episode) and has
    less variance, at the price of the critic's bias.

    Same conventions as :func:`rlcourse.control.q_learning`: seeding, result,
    and the target bootstraps on ``terminated`` only, never on ``truncated``.

    **Step sizes and rewards.**  The preferences move by about
    :math:`\alpha_a |\delta|` per step, and a TD error can be as large as the
    largest reward (-100 for CliffWalking's cliff).  Once the preferences of
    a state differ by more than about 37, its largest probability rounds to
    exactly 1 (the others are below ``1e-16``), the factor :math:`1 - \pi(a
    \mid s)` of the update is 0, and the policy there stops changing; if that action leads nowhere (into a wall)
    and the environment has no time limit, the episode never ends.  Scale
    :math:`\alpha_a` to the rewards (0.1 for CliffWalking), or add a time
    limit (``gymnasium.make(..., max_episode_steps=...)``).

    Parameters
    ----------
    env : gymnasium.Env or str
        ``Discrete`` observation and action spaces.
    n_episodes : int
    alpha_actor : float
        Step size of the preferences, ``> 0``.
    alpha_critic : float
        Step size of the critic, ``> 0``.
    gamma : float
        Discount factor in ``[0, 1]``.
    seed : int or numpy.random.Generator
    progress : bool
        Show a progress bar over episodes.

    Returns
    -------
    PolicyGradientResult
        ``v`` is the critic.

    Examples
    --------
    The 4x3 world with a start in every free cell (an on-policy learner only
    learns where its policy goes; from (1,1) alone it rarely sees the bottom
    row): the greedy policy learned is the optimal one of value iteration:

    >>> from rlcourse.dp import is_greedy, value_iteration
    >>> from rlcourse.envs import GridWorld
    >>> env = GridWorld(layout=("...+", ".#.-", "...."))
    >>> result = actor_critic(env, 500, alpha_actor=0.5, alpha_critic=0.1, gamma=0.9, seed=0)
    >>> is_greedy(result.policy, value_iteration(env.to_mdp(gamma=0.9)).q, atol=1e-9)
    True
    """
    env, S, A, n_episodes, gamma = _setup(env, n_episodes, gamma)
    alpha_a = check_positive(alpha_actor, "alpha_actor")
    alpha_c = check_positive(alpha_critic, "alpha_critic")
    rng, env_seed = start_run(seed)
    theta = [[0.0] * A for _ in range(S)]
    v = [0.0] * S
    returns = np.zeros(n_episodes)
    lengths = np.zeros(n_episodes, dtype=np.int64)

    for k in trange(n_episodes, disable=not progress, desc="actor-critic"):
        s, _ = env.reset(seed=env_seed if k == 0 else None)
        s = int(s)
        discount = 1.0  # I = gamma^t
        while True:
            p = _softmax_row(theta[s])
            a = _sample(p, rng)
            s_next, r, terminated, truncated, _ = env.step(a)
            s_next = int(s_next)

            # Bootstrap on `terminated` only: a terminal state has no future, but a
            # state where the time limit cut the episode (`truncated`) does.
            target = r if terminated else r + gamma * v[s_next]
            delta = target - v[s]
            v[s] += alpha_c * delta
            step = alpha_a * discount * delta
            for c in range(A):
                theta[s][c] += step * ((c == a) - p[c])

            returns[k] += r
            lengths[k] += 1
            if terminated or truncated:
                break
            discount *= gamma
            s = s_next

    return _result(theta, v, returns, lengths)


# ----------------------------------------------------------------------
# Continuous actions: a linear-Gaussian policy
# ----------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class GaussianPolicyResult:
    r"""Result of :func:`gaussian_reinforce`.

    Attributes
    ----------
    w : ndarray, shape (d,)
        The weights of the mean action :math:`\mu(x) = w \cdot \phi(x)`.
    baseline_w : ndarray, shape (d,)
        The weights of the linear baseline :math:`b(x) = w_b \cdot \phi(x)`.
    sigma : float
        The standard deviation of the actions (fixed).
    episode_returns : ndarray, shape (n_episodes,)
    episode_lengths : ndarray of int, shape (n_episodes,)
    w_history : ndarray, shape (n_episodes + 1, d)
        ``w`` before the first episode and after each.
    """

    w: np.ndarray
    baseline_w: np.ndarray
    sigma: float
    episode_returns: np.ndarray
    episode_lengths: np.ndarray
    w_history: np.ndarray


def gaussian_reinforce(
    env: gym.Env | str,
    n_episodes: int,
    *,
    features: Callable[[np.ndarray], Any],
    alpha: float,
    gamma: float,
    sigma: float,
    seed: int | np.random.Generator,
    alpha_baseline: float = 0.01,
    baseline_features: Callable[[np.ndarray], Any] | None = None,
    w0: Sequence[float] | None = None,
    reset_options: dict | None = None,
    progress: bool = False,
) -> GaussianPolicyResult:
    r"""REINFORCE with a baseline for one continuous action: :math:`a \sim \mathcal N(w \cdot \phi(x), \sigma^2)`.

    A table of Q-values needs finitely many actions to take a max over;
    a policy gradient needs only :math:`\nabla \log \pi`, which for a
    Gaussian is

    .. math::

        \nabla_w \log \pi(a \mid x) = \frac{a - w \cdot \phi(x)}{\sigma^2}\, \phi(x),

    so the same update as :func:`reinforce` works for a continuous action:
    after each episode, for every step ``t``,
    :math:`w \leftarrow w + \alpha \gamma^t (G_t - b(x_t))
    \nabla_w \log \pi(a_t \mid x_t)` (summed over the episode, at the
    weights that played it), with the baseline :math:`b(x) = w_b \cdot
    \psi(x)` learned by normalised least mean squares, :math:`w_b
    \leftarrow w_b + \alpha_b (G_t - b(x_t))\, \psi(x_t) / \|\psi(x_t)\|^2`
    (stable for any :math:`\alpha_b < 2`, whatever the scale of the
    features).  The action sent to the environment is the sample itself
    (the environment clips it to its bounds); ``sigma`` stays fixed.
    Truncation is handled as in :func:`reinforce`: the return of a cut
    episode is completed with the baseline of the last state.

    **A trap: a linear mean and a bounded actuator.**  Where :math:`|w \cdot
    \phi(x)|` is far beyond the action bound, the environment applies the
    bound whatever the noise, so the term :math:`(a - \mu)/\sigma^2` of
    that step carries no information: it is zero-mean noise, and if it is
    so in every state visited the weights random-walk away.  Scale the
    features (so that one step cannot throw the mean far past the bound)
    and keep ``alpha`` small; the weights are checked after each episode
    and a divergence is reported.

    Parameters
    ----------
    env : gymnasium.Env or str
        An environment with a ``Box`` action space of one number, e.g.
        ``gymnasium.make("Pendulum-v1", max_episode_steps=30)``.
    n_episodes : int
    features : callable
        :math:`\phi(x)`, observation to a vector of ``d`` numbers (the policy's features).
    alpha, alpha_baseline : float
        Step sizes, ``> 0`` (``alpha_baseline < 2``).
    gamma : float
    sigma : float
        Standard deviation of the actions, ``> 0``.
    seed : int or numpy.random.Generator
    baseline_features : callable, optional
        :math:`\psi(x)` for the baseline (default ``features``); the return
        usually grows with the distance to the goal, so squares of the
        policy's features fit it better than the features themselves.
    w0 : sequence of float, optional
        Initial weights (default zeros).
    reset_options : dict, optional
        Passed to every ``env.reset`` (``Pendulum-v1`` takes
        ``{"x_init": ..., "y_init": ...}``, the bounds of the initial angle
        and velocity).
    progress : bool

    Returns
    -------
    GaussianPolicyResult

    Raises
    ------
    RuntimeError
        If the weights stop being finite (the step size is too large).

    Examples
    --------
    Balancing Gymnasium's pendulum (0 is upright there) with gravity halved,
    so that the torque limit of 2 can hold it from 0.8 rad, from starts
    within 0.5 rad: a PD controller :math:`u = w_1 \sin\theta + w_2
    \dot\theta/8` is learned from scratch:

    >>> import gymnasium as gym
    >>> env = gym.make("Pendulum-v1", max_episode_steps=30, g=5.0)
    >>> result = gaussian_reinforce(
    ...     env, 100, features=lambda o: (o[1], o[2] / 8), alpha=0.03, gamma=0.95, sigma=0.5, seed=0,
    ...     alpha_baseline=0.5, baseline_features=lambda o: (1.0, o[1] * o[1], o[2] * o[2] / 64, 1.0 - o[0]),
    ...     reset_options={"x_init": 0.5, "y_init": 0.2})
    >>> bool(result.w[0] < -3), result.w_history.shape   # push against the angle
    (True, (101, 2))
    """
    from gymnasium import spaces

    env = make_env(env)
    if not isinstance(env.action_space, spaces.Box) or env.action_space.shape not in ((), (1,)):
        raise TypeError(f"env.action_space must be a Box of one number (a continuous action); got {env.action_space}")
    n_episodes = check_count(n_episodes, "n_episodes", minimum=0)
    features = check_callable(features, "features", "a function features(x) -> vector of d numbers")
    alpha = check_positive(alpha, "alpha")
    alpha_b = check_positive(alpha_baseline, "alpha_baseline")
    if alpha_b >= 2:
        raise ValueError(f"alpha_baseline must be below 2 (normalised LMS); got {alpha_baseline!r}")
    gamma = check_gamma(gamma)
    sigma = check_positive(sigma, "sigma")
    rng, env_seed = start_run(seed)
    shape = env.action_space.shape

    psi_f = (
        features
        if baseline_features is None
        else check_callable(
            baseline_features, "baseline_features", "a function baseline_features(x) -> vector of numbers, or None"
        )
    )

    def phi(x: Any) -> list[float]:
        return np.asarray(features(x), dtype=np.float64).ravel().tolist()

    def psi(x: Any) -> list[float]:
        return np.asarray(psi_f(x), dtype=np.float64).ravel().tolist()

    obs, _ = env.reset(seed=env_seed, options=reset_options)
    d = len(phi(obs))
    d_b = len(psi(obs))
    w = [0.0] * d if w0 is None else check_array(w0, "w0", ndim=(1,), what=f"weights, shape ({d},)").tolist()
    if len(w) != d:
        raise ValueError(f"w0 must have d = {d} entries, one per feature; got {len(w)}")
    wb = [0.0] * d_b
    returns = np.zeros(n_episodes)
    lengths = np.zeros(n_episodes, dtype=np.int64)
    history = [list(w)]

    for k in trange(n_episodes, disable=not progress, desc="Gaussian REINFORCE"):
        if k > 0:
            obs, _ = env.reset(options=reset_options)
        xs, ys, acts, rewards = [], [], [], []
        while True:
            f = phi(obs)
            mean = math.fsum(wi * fi for wi, fi in zip(w, f))  # w . phi(x), no BLAS
            a = mean + sigma * float(rng.standard_normal())
            xs.append(f)
            ys.append(psi(obs))
            obs, r, terminated, truncated, _ = env.step(np.full(shape, a))
            acts.append((a, mean))
            rewards.append(float(r))
            if terminated or truncated:
                break
        # Bootstrap on `terminated` only: a cut episode is completed by the baseline.
        G = 0.0 if terminated else math.fsum(wi * yi for wi, yi in zip(wb, psi(obs)))
        grad = [0.0] * d
        discount = _powers(gamma, len(rewards))
        for t in reversed(range(len(rewards))):
            G = rewards[t] + gamma * G
            f, y = xs[t], ys[t]
            a, mean = acts[t]
            delta = G - math.fsum(wi * yi for wi, yi in zip(wb, y))
            norm = math.fsum(yi * yi for yi in y)
            if norm > 0:  # normalised LMS: stable for any alpha_baseline < 2
                for i in range(d_b):
                    wb[i] += alpha_b * delta * y[i] / norm
            scale = discount[t] * delta * (a - mean) / (sigma * sigma)
            for i in range(d):
                grad[i] += scale * f[i]
        for i in range(d):
            w[i] += alpha * grad[i]
        if not all(math.isfinite(x) for x in w + wb):
            raise RuntimeError(
                f"the weights diverged in episode {k}: reduce alpha (or alpha_baseline), or scale the features"
            )
        returns[k] = math.fsum(rewards)
        lengths[k] = len(rewards)
        history.append(list(w))

    return frozen_result(
        GaussianPolicyResult,
        w=np.array(w),
        baseline_w=np.array(wb),
        sigma=sigma,
        episode_returns=returns,
        episode_lengths=lengths,
        w_history=np.array(history),
    )


# ----------------------------------------------------------------------
# Checks
# ----------------------------------------------------------------------


def _setup(env: Any, n_episodes: Any, gamma: Any) -> tuple[gym.Env, int, int, int, float]:
    env = make_env(env)
    S, A = tabular_sizes(env)
    return env, S, A, check_count(n_episodes, "n_episodes", minimum=0), check_gamma(gamma)


def _check_theta(theta: Any, shape: tuple[int, int] | None = None) -> np.ndarray:
    theta = check_array(theta, "theta", ndim=(2,), what="a table of preferences theta[s, a], shape (S, A)")
    if shape is not None and theta.shape != shape:
        raise ValueError(f"theta must have shape (S, A) = {shape}; got {theta.shape}")
    return theta


def _start_distribution(mdp: TabularMDP, start: Any) -> np.ndarray:
    S = mdp.n_states
    if start is None:
        return np.full(S, 1.0 / S)
    if isinstance(start, (int, np.integer)) and not isinstance(start, bool):
        if not 0 <= start < S:
            raise ValueError(f"start must be a state index in 0..{S - 1}; got {start}")
        mu = np.zeros(S)
        mu[int(start)] = 1.0
        return mu
    mu = check_array(start, "start", ndim=(1,), what=f"a state index or a distribution over the {S} states")
    if mu.shape != (S,) or np.any(mu < 0) or abs(mu.sum() - 1.0) > 1e-9:
        raise ValueError(f"start must be a probability distribution of shape ({S},); got {mu.tolist()}")
    return mu
