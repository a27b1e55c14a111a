r"""Semi-gradient Q-learning with a linear action-value function :math:`Q_w(s, a) = w \cdot f(s, a)`.

The Tseng lecture's feature-based Q-learning: after each step
:math:`(s, a, r, s')`,

.. math::

    \delta = r + \gamma \max_{a'} Q_w(s', a') - Q_w(s, a), \qquad
    w_i \leftarrow w_i + \alpha\, \delta\, f_i(s, a) \quad (i = 1, \dots, d),

the lecture's :math:`w_i \leftarrow w_i + \alpha [R + \gamma \max_{a'}
Q(s', a') - Q(s, a)]\, \partial Q(s, a) / \partial w_i`, since
:math:`\partial Q_w(s, a) / \partial w_i = f_i(s, a)` for a linear
:math:`Q_w`.  In the cost notation of the Righetti lecture (cost
:math:`g = -r`, discount :math:`\alpha`, step size :math:`\gamma`) the same
step reads :math:`\delta_t = g(x_t, u_t) + \alpha \min_u Q(x_{t+1}, u) -
Q(x_t, u_t)`, :math:`w \leftarrow w + \gamma\, \delta_t\, f(x_t, u_t)`.

**Why "semi-gradient".**  It is the least-mean-squares step
(:func:`rlcourse.regression.lms`) towards the target :math:`y = r + \gamma
\max_{a'} Q_w(s', a')`, but the target itself depends on ``w`` and the
update ignores that dependence: it is not the gradient of any fixed error.
Hence the caveats of the theory: with features that cannot represent
:math:`Q^*`, the weights need not converge to the best fit of
:math:`Q^*` in the span of the features (the least-squares projection),
and off-policy updates with function approximation can even diverge
(Baird's counterexample; Sutton and Barto, section 11.2).  With one-hot
features it is tabular Q-learning, and the tabular convergence theorem
applies.

Conventions are those of :func:`rlcourse.control.q_learning` (which this
learner reproduces exactly with :func:`rlcourse.features.one_hot_features`):
the same seeding (:func:`rlcourse.runs.start_run`), the same
epsilon-greedy choice with a random tie-break
(:func:`rlcourse.policies.epsilon_greedy`) applied to the row
``Q_w(s, .)``, the same schedules and visit clocks (``N(s, a)`` for
``alpha``, ``N(s)`` for ``epsilon``), and the target bootstraps on
``terminated`` only, never on ``truncated``.

**Same bits on every machine.**  Every quantity the learner decides on is
computed with elementwise IEEE operations in a fixed order: ``Q_w(s, .)``
by :func:`rlcourse.features.action_values` (not ``f @ w``, a BLAS product
whose last bits depend on the CPU), the TD error and the update
``w += alpha delta f``.  So :func:`linear_q_learning` takes the same path
and returns the same weights, to the bit, on every CPU for the same seed
(given features computed the same way; a feature *function* that uses
``@`` or transcendental numpy functions inside may not be).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np
from tqdm.auto import trange

from rlcourse._checks import check_snapshots
from rlcourse._results import frozen_result
from rlcourse.features import Features, action_values, check_weights
from rlcourse.policies import epsilon_greedy, greedy_policy
from rlcourse.runs import check_control_args, start_run
from rlcourse.schedules import Schedule

__all__ = ["LinearQResult", "linear_q_learning"]

#: A feature function ``phi(s, a) -> ndarray of shape (d,)``.
FeatureFunction = Callable[[int, int], Any]


@dataclass(frozen=True, eq=False)
class LinearQResult:
    """Result of :func:`linear_q_learning`.

    Attributes
    ----------
    w : ndarray, shape (d,)
        The learned weights.
    q : ndarray, shape (S, A)
        The action values :math:`Q_w(s, a) = w \\cdot f(s, a)` of every
        state-action pair (``F @ w`` by :func:`rlcourse.features.action_values`,
        the same bits on every machine), computed once at the end.
    policy : ndarray of int, shape (S,)
        The greedy policy of ``q`` (``rlcourse.dp.greedy_policy``: exact
        ties go to the lowest action index).
    visits : ndarray of int, shape (S, A)
        ``N(s, a)``, the number of updates made from each pair.
    episode_returns : ndarray, shape (n_episodes,)
        Undiscounted sum of the rewards of each episode (the online return
        of the epsilon-greedy behaviour policy).
    episode_lengths : ndarray of int, shape (n_episodes,)
    n_steps : int
        Total number of environment steps.
    snapshot_episodes : tuple of int
        The ``snapshots`` argument, sorted: numbers of completed episodes.
    w_snapshots : ndarray, shape (len(snapshot_episodes), d)
        A copy of the weights after each of those numbers of episodes
        (after 0: the initial weights).
    q_snapshots : ndarray, shape (len(snapshot_episodes), S, A)
        The action values ``F @ w`` of those weights (the convention of
        :class:`rlcourse.control.LearningResult`).
    """

    w: np.ndarray
    q: np.ndarray
    policy: np.ndarray
    visits: np.ndarray
    episode_returns: np.ndarray
    episode_lengths: np.ndarray
    n_steps: int
    snapshot_episodes: tuple[int, ...] = ()
    w_snapshots: np.ndarray | None = None
    q_snapshots: np.ndarray | None = None


def linear_q_learning(
    env: gym.Env | str,
    features: Features | np.ndarray | FeatureFunction,
    n_episodes: int,
    *,
    alpha: float | str | Schedule,
    gamma: float,
    epsilon: float | str | Schedule,
    seed: int | np.random.Generator,
    w0: float | np.ndarray = 0.0,
    snapshots: Sequence[int] = (),
    progress: bool = False,
) -> LinearQResult:
    r"""Q-learning with :math:`Q_w(s, a) = w \cdot f(s, a)`: the lecture's feature-based Q-learning.

    Each step: choose ``a`` epsilon-greedily from the row
    :math:`Q_w(s, \cdot)`, observe ``r, s'``, and update

    .. math::

        w \leftarrow w + \alpha \big(\text{target} - Q_w(s, a)\big) f(s, a), \qquad
        \text{target} = \begin{cases} r & \text{if the step terminated the episode,} \\
        r + \gamma \max_{a'} Q_w(s', a') & \text{otherwise (also when it was truncated).} \end{cases}

    Parameters
    ----------
    env : gymnasium.Env or str
        An environment with ``Discrete`` observation and action spaces, or
        its id.
    features : Features, array_like of shape (S, A, d), or callable
        The features :math:`f(s, a)`: a :class:`~rlcourse.features.Features`,
        a precomputed array ``F`` with ``F[s, a]`` the feature vector, or
        a function ``phi(s, a)`` returning a vector of length ``d`` (called
        on the fly, twice ``A`` times per step, and once per pair at the
        end for :attr:`LinearQResult.q`; ``d`` is the length of
        ``phi(0, 0)``).  Every feature must be finite.
    n_episodes : int
    alpha : float, str or Schedule
        Step size, the Tseng lecture's :math:`\alpha` (the Righetti
        lecture's :math:`\gamma`); as for :func:`rlcourse.control.q_learning`.
        The effective step on ``Q_w(s, a)`` itself is
        :math:`\alpha \|f(s, a)\|^2`, so large features need a small ``alpha``.
    gamma : float
        Discount factor in ``[0, 1]``.
    epsilon : float, str or Schedule
        Exploration rate in ``[0, 1]``.
    seed : int or numpy.random.Generator
    w0 : float or array_like of shape (d,)
        Initial weights (a number: every weight).  With one-hot features,
        ``w0 = q0`` starts from the table ``q0`` of ``q_learning``.
    snapshots : sequence of int
        Numbers of completed episodes after which to keep a copy of the
        weights (``result.w_snapshots``) and of ``Q`` (``result.q_snapshots``);
        0 means the initial weights.
    progress : bool
        Show a progress bar (tqdm) over the episodes.

    Returns
    -------
    LinearQResult

    Raises
    ------
    TypeError
        If a space of ``env`` is not ``Discrete``.
    ValueError
        If the features do not match the environment's numbers of states
        and actions, have the wrong length or non-finite entries (the
        message names the state and action), or ``w0`` has the wrong shape.
    FloatingPointError
        If the weights diverge (the TD error overflows): the step size is
        too large for the scale of the features.

    Examples
    --------
    The lecture's features with the pit indicator, on the 4x3 world with a
    time limit; the learned greedy policy walks from (1,1) to the +1 exit:

    >>> import gymnasium as gym
    >>> import rlcourse.envs
    >>> from rlcourse.features import grid_features
    >>> env = gym.make("rlcourse/GridWorld-v0")
    >>> features = grid_features(env, pit=(4, 2))
    >>> result = linear_q_learning(env, features, 500, alpha=0.01, gamma=1.0, epsilon=0.2,
    ...                            seed=0)
    >>> result.w.shape, result.q.shape
    ((5,), (11, 4))
    >>> [env.unwrapped.action_labels[a] for a in result.policy[[0, 4, 7, 8, 9]]]
    ['up', 'up', 'right', 'right', 'right']
    """
    env, S, A, n_episodes, alpha, gamma, epsilon = check_control_args(env, n_episodes, alpha, gamma, epsilon)
    rows, d = _feature_rows(features, S, A)
    w = _initial_weights(w0, d)
    snapshots = check_snapshots(snapshots, n_episodes)

    rng, env_seed = start_run(seed)
    n_sa = np.zeros((S, A), dtype=np.int64)  # N(s, a): updates made from each pair
    n_s = np.zeros(S, dtype=np.int64)  # N(s): actions chosen in each state
    returns = np.zeros(n_episodes)
    lengths = np.zeros(n_episodes, dtype=np.int64)
    w_snapshots = np.empty((len(snapshots), d))
    keep = {k: i for i, k in enumerate(snapshots)}  # episodes done -> snapshot slot
    if 0 in keep:
        w_snapshots[keep[0]] = w

    # Overflow is reported below as a FloatingPointError naming the episode, not as numpy warnings.
    with np.errstate(over="ignore", invalid="ignore"):
        for k in trange(n_episodes, disable=not progress, desc="linear Q-learning"):
            s, _ = env.reset(seed=env_seed if k == 0 else None)
            s = int(s)
            f_s = rows(s)  # (A, d): the features of (s, a) for every action a
            while True:
                # Act epsilon-greedily with respect to Q_w(s, .) = f(s, .) . w, summed in a fixed
                # order (action_values) so that no CPU's rounding flips a greedy choice.
                q_s = action_values(f_s, w)
                n_s[s] += 1
                a = epsilon_greedy(q_s, epsilon.value(k, n_s[s]), rng)
                s_next, r, terminated, truncated, _ = env.step(a)
                s_next = int(s_next)

                # Bootstrap on `terminated` only: a truncated episode's last state still has a future.
                f_next = rows(s_next)
                target = r if terminated else r + gamma * float(action_values(f_next, w).max())
                delta = target - float(q_s[a])
                if not math.isfinite(delta):
                    raise FloatingPointError(
                        f"linear Q-learning diverged in episode {k}: the TD error is {delta} "
                        f"(largest |w| = {np.max(np.abs(w)):.3g}); use a smaller alpha or smaller features"
                    )
                n_sa[s, a] += 1
                # The semi-gradient step: dQ_w(s, a)/dw = f(s, a).
                w += (alpha.value(k, n_sa[s, a]) * delta) * f_s[a]

                returns[k] += r
                lengths[k] += 1
                if terminated or truncated:
                    break
                s, f_s = s_next, f_next
            if k + 1 in keep:
                w_snapshots[keep[k + 1]] = w

    if not np.all(np.isfinite(w)):
        raise FloatingPointError("linear Q-learning diverged: the weights are not finite; use a smaller alpha")
    all_rows = np.stack([rows(s) for s in range(S)])  # (S, A, d)
    q = action_values(all_rows, w)
    return frozen_result(
        LinearQResult,
        w=w,
        q=q,
        policy=greedy_policy(q),
        visits=n_sa,
        episode_returns=returns,
        episode_lengths=lengths,
        n_steps=int(lengths.sum()),
        snapshot_episodes=snapshots,
        w_snapshots=w_snapshots,
        q_snapshots=action_values(all_rows, w_snapshots[:, None, None, :]),
    )


def _feature_rows(features: Any, S: int, A: int) -> tuple[Callable[[int], np.ndarray], int]:
    """A function ``s -> (A, d)`` array of the features of ``(s, a)`` for all ``a``, and ``d``."""
    if callable(features) and not isinstance(features, Features):
        return _function_rows(features, S, A)
    if not isinstance(features, Features):
        try:
            F = np.asarray(features, dtype=np.float64)
        except (TypeError, ValueError):
            raise ValueError(
                "features must be a Features, an array of shape (S, A, d) or a function phi(s, a)"
            ) from None
        if F.ndim != 3:
            raise ValueError(f"features must have shape (S, A, d) = ({S}, {A}, d); got shape {F.shape}")
        features = Features(F, tuple(f"f{i}" for i in range(F.shape[2])))  # validates: finite
    if features.F.shape[:2] != (S, A):
        raise ValueError(
            f"features have shape {features.F.shape} but the environment has {S} states and {A} actions: "
            f"need (S, A, d) = ({S}, {A}, d)"
        )
    F = features.F
    return (lambda s: F[s]), features.dim


def _function_rows(phi: FeatureFunction, S: int, A: int) -> tuple[Callable[[int], np.ndarray], int]:
    first = _evaluate(phi, 0, 0, None)
    d = first.size

    def rows(s: int) -> np.ndarray:
        return np.stack([_evaluate(phi, s, a, d) for a in range(A)])

    return rows, d


def _evaluate(phi: FeatureFunction, s: int, a: int, d: int | None) -> np.ndarray:
    try:
        f = np.asarray(phi(s, a), dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"features(s={s}, a={a}) must return a numeric vector; {exc}") from None
    if f.ndim != 1 or f.size == 0 or (d is not None and f.size != d):
        want = (
            "a vector of length d >= 1" if d is None else f"a vector of length d = {d} (the length of features(0, 0))"
        )
        raise ValueError(f"features(s={s}, a={a}) must return {want}; got shape {f.shape}")
    if not np.all(np.isfinite(f)):
        raise ValueError(f"features(s={s}, a={a}) must be finite; got {f.tolist()}")
    return f


def _initial_weights(w0: Any, d: int) -> np.ndarray:
    if isinstance(w0, (int, float, np.integer, np.floating)) and not isinstance(w0, bool):
        if not math.isfinite(w0):
            raise ValueError(f"w0 must be finite; got {w0!r}")
        return np.full(d, float(w0))
    return check_weights(w0, d, "w0").copy()
