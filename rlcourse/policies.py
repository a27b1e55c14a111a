r"""Policies: what to do in each state, given action values or a model.

A policy is deterministic, an integer array of shape ``(S,)`` holding one action index
per state, or stochastic, an array of shape ``(S, A)`` whose rows are probability
distributions over actions (:func:`policy_matrix` turns either into the second form).

* :func:`greedy_policy`, :math:`\pi(s) = \arg\max_a q(s, a)` for a whole table, with
  ties up to rounding broken to the lowest index (the same on every machine), and
  :func:`optimal_actions` / :func:`is_greedy`, the tie-aware comparisons;
* :func:`greedy_action` and :func:`epsilon_greedy`, the action choices of the
  learners, with the **tie-break** documented: among actions of exactly equal value,
  one is drawn uniformly at random from the run's generator (so a table of zeros does
  not always pick action 0, which would make the agent walk into the same wall for
  ever); :func:`epsilon_greedy_probabilities` gives the resulting action
  probabilities, and :func:`policy_sampler` draws from any policy;
* :func:`policy_chain`, the Markov chain :math:`P_\pi, r_\pi` a policy makes of an MDP,
  and, for ``gamma == 1``, :func:`improper_states` and :func:`proper_policy`: a policy
  must reach a terminal state with probability 1 for its values to be finite.

Epsilon-greedy, in both lectures' words: with probability ``epsilon`` a
random action (uniform over **all** ``A`` actions, the greedy one
included), otherwise the greedy action, ``argmax_a Q(s, a)`` in the reward
notation (Tseng) and ``argmin_u Q(x, u)`` of the costs in the cost notation
(Righetti; the package stores rewards ``R = -g``, so it always takes the
argmax).  The greedy action is therefore taken with probability
``1 - epsilon + epsilon / A`` when it is unique.

:mod:`rlcourse.dp` imports the functions of the first and third items, so that
``from rlcourse.dp import greedy_policy, policy_chain`` works as well.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from rlcourse import dp_large
from rlcourse.mdp import PROBABILITY_ATOL, TabularMDP, format_label

__all__ = [
    "TIE_RTOL",
    "epsilon_greedy",
    "epsilon_greedy_probabilities",
    "greedy_action",
    "greedy_policy",
    "improper_states",
    "is_greedy",
    "optimal_actions",
    "policy_chain",
    "policy_matrix",
    "policy_sampler",
    "proper_policy",
    "require_proper",
]


# ----------------------------------------------------------------------
# Greedy policies of a table of action values
# ----------------------------------------------------------------------


#: Ties of :func:`greedy_policy`: actions whose values are within this much of the best, times
#: ``max(1, largest |best value|)``, count as tied.  Values that are equal in exact arithmetic come out of a BLAS
#: product or a sum a few ulps apart, in an order that depends on the CPU (its SIMD width, FMA and BLAS kernel);
#: an exact-tie rule would then pick a different action on another machine.  The tolerance is a few dozen ulps:
#: large enough for the rounding of the short rows of the course's MDPs, small enough to keep real differences
#: (value iteration on FrozenLake 8x8 with gamma = 1 separates its cautious actions by 5e-14 and more).
TIE_RTOL = 1e-14


def greedy_policy(q: np.ndarray, *, rtol: float = TIE_RTOL) -> np.ndarray:
    """The greedy policy :math:`\\pi(s) = \\arg\\max_a q(s, a)`, the same on every machine.

    Ties are broken deterministically in favour of the **lowest action
    index**, and values within ``rtol * max(1, max_s |max_a q(s, a)|)`` of a state's best
    count as tied: two actions whose values are equal in exact arithmetic
    differ by rounding only, and which of them rounds higher depends on the
    CPU.  Use :func:`optimal_actions` to compare policies up to a looser
    tolerance.

    Parameters
    ----------
    q : array_like, shape (S, A)
    rtol : float
        Relative tie tolerance (default :data:`TIE_RTOL`); 0 for exact ties only.

    Returns
    -------
    policy : ndarray of int, shape (S,)

    Examples
    --------
    >>> greedy_policy([[1.0, 2.0, 2.0], [3.0, 3.0, 0.0]]).tolist()
    [1, 0]
    >>> greedy_policy([[0.3, 0.1 + 0.2]]).tolist()   # 0.30000000000000004: a tie up to rounding
    [0]
    >>> greedy_policy([[0.3, 0.1 + 0.2]], rtol=0).tolist()
    [1]
    """
    q = _check_q(q)
    if not (isinstance(rtol, (int, float, np.floating)) and 0 <= rtol < 1):
        raise ValueError(f"rtol must be a number in [0, 1); got {rtol!r}")
    best = q.max(axis=1, keepdims=True)
    if rtol == 0 or q.size == 0:
        return np.argmax(q, axis=1)
    finite = np.abs(best[np.isfinite(best)])
    scale = max(1.0, float(finite.max(initial=0.0)))
    return np.argmax(q >= best - rtol * scale, axis=1)


def optimal_actions(q: np.ndarray, *, atol: float = 1e-8) -> np.ndarray:
    """All actions within ``atol`` of the best one, per state.

    Parameters
    ----------
    q : array_like, shape (S, A)
    atol : float
        Absolute tolerance: ``a`` is optimal in ``s`` when
        ``q[s, a] >= max_b q[s, b] - atol``.

    Returns
    -------
    mask : ndarray of bool, shape (S, A)

    Examples
    --------
    >>> optimal_actions([[1.0, 2.0, 2.0 - 1e-12], [3.0, 0.0, 0.0]]).tolist()
    [[False, True, True], [True, False, False]]
    """
    q = _check_q(q)
    return q >= q.max(axis=1, keepdims=True) - atol


def is_greedy(policy: np.ndarray, q: np.ndarray, *, atol: float = 1e-8) -> bool:
    """Whether ``policy`` only ever takes optimal actions (tie-aware).

    Parameters
    ----------
    policy : array_like, shape (S,) of int or (S, A) of probabilities
    q : array_like, shape (S, A)
        Action values, or directly a boolean mask such as the output of
        :func:`optimal_actions`.
    atol : float
        Tolerance passed to :func:`optimal_actions` when ``q`` is not a mask.

    Examples
    --------
    >>> q = [[1.0, 2.0, 2.0], [3.0, 0.0, 0.0]]
    >>> is_greedy([2, 0], q), is_greedy([0, 0], q)
    (True, False)
    >>> is_greedy([[0.0, 0.5, 0.5], [1.0, 0.0, 0.0]], q)
    True
    """
    q = np.asarray(q)
    mask = q if q.dtype == bool else optimal_actions(q, atol=atol)
    pi = policy_matrix(policy, *mask.shape)
    return not bool(((pi > 0) & ~mask).any())


# ----------------------------------------------------------------------
# The action choices of the learners
# ----------------------------------------------------------------------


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
# A policy as a matrix, a sampler, a Markov chain
# ----------------------------------------------------------------------


def policy_matrix(policy: np.ndarray, S: int, A: int, labels: tuple | None = None) -> np.ndarray:
    """The ``(S, A)`` matrix of action probabilities :math:`\\pi(a \\mid s)` of a policy, checked.

    A deterministic policy (one action index per state) becomes its one-hot matrix; a
    stochastic one is checked (probabilities that sum to 1 in every state) and returned.
    Errors name the state, by its label if ``labels`` are given.

    Examples
    --------
    >>> policy_matrix([1, 0], 2, 2).tolist()
    [[0.0, 1.0], [1.0, 0.0]]
    """
    pi = _check_policy(policy, S, A, labels)
    if pi.ndim == 1:
        matrix = np.zeros((S, A))
        matrix[np.arange(S), pi] = 1.0
        return matrix
    return pi


def policy_sampler(policy: Any, S: int, A: int):
    """A function ``(s, rng) -> a`` for a deterministic ``(S,)`` or stochastic ``(S, A)`` policy.

    A deterministic policy draws nothing; a stochastic one draws one
    ``rng.random()`` per action (inverse transform on the row's cumulative sum).
    """
    pi = np.asarray(policy)
    matrix = policy_matrix(pi, S, A)  # validates, naming the bad state
    if pi.ndim == 1:
        actions = pi.astype(int).tolist()
        return lambda s, rng: actions[s]
    cum = np.cumsum(matrix, axis=1)
    cum[:, -1] = np.inf  # rounding can leave the last cumulative sum just below 1

    def sample(s: int, rng: np.random.Generator) -> int:
        return int(np.searchsorted(cum[s], rng.random(), side="right"))

    return sample


def policy_chain(mdp: TabularMDP, policy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    r"""The Markov chain of a policy: :math:`P_\pi` and :math:`r_\pi`.

    .. math::

        P_\pi(s, s') = \sum_a \pi(a \mid s)\, P_{\text{cont}}(s, a, s'), \qquad
        r_\pi(s) = \sum_a \pi(a \mid s)\, R(s, a).

    ``P_pi`` uses the continuation array, so its rows for terminal states
    are zero (the lecture's matrix ``A`` with ``g_bar = -r_pi``).

    Parameters
    ----------
    mdp : TabularMDP
    policy : array_like, shape (S,) of int or (S, A) of probabilities

    Returns
    -------
    P_pi : ndarray, shape (S, S), or scipy.sparse.csr_array for a sparse MDP
    r_pi : ndarray, shape (S,)

    Examples
    --------
    >>> from rlcourse.examples import two_state
    >>> P_pi, r_pi = policy_chain(two_state(), [1, 0])   # A: move, B: stay
    >>> P_pi.tolist(), r_pi.tolist()
    ([[0.0, 1.0], [0.0, 1.0]], [-1.0, 1.0])
    >>> P_pi, r_pi = policy_chain(two_state().to_sparse(), [1, 0])
    >>> type(P_pi).__name__, P_pi.toarray().tolist()
    ('csr_array', [[0.0, 1.0], [0.0, 1.0]])
    """
    if not mdp.is_sparse:
        pi = policy_matrix(policy, mdp.n_states, mdp.n_actions, mdp.state_labels)
        P_pi = np.einsum("sa,sat->st", pi, mdp.P_cont)
        r_pi = np.einsum("sa,sa->s", pi, mdp.R)
        return P_pi, r_pi
    import scipy.sparse

    S, A = mdp.n_states, mdp.n_actions
    pi = _check_policy(policy, S, A, mdp.state_labels)
    if pi.ndim == 1:  # gather one row per state: rows s * A + pi[s]
        P_pi = mdp.P_cont[np.arange(S) * A + pi]
        r_pi = mdp.R[np.arange(S), pi]
    else:  # P_pi = M @ P_cont with M[s, s * A + a] = pi[s, a]
        M = scipy.sparse.csr_array((pi.ravel(), np.arange(S * A), np.arange(0, S * A + 1, A)), shape=(S, S * A))
        P_pi = (M @ mdp.P_cont).tocsr()
        P_pi.eliminate_zeros()
        r_pi = np.einsum("sa,sa->s", pi, mdp.R)
    P_pi.sum_duplicates()
    return P_pi, r_pi


def improper_states(mdp: TabularMDP, policy: np.ndarray) -> np.ndarray:
    """States from which ``policy`` does not reach a terminal state with probability 1.

    A state ``s`` is *proper* under the policy when every state that can
    be reached from ``s`` (on the support of :math:`P_\\pi`) can itself
    reach a terminal state: in a finite chain, a terminal state is then
    reached with probability 1.  With ``gamma == 1`` the value of an
    improper state is not determined by the Bellman equation (it is
    infinite unless the rewards on its cycles are zero), so the
    evaluators refuse it.

    Parameters
    ----------
    mdp : TabularMDP
    policy : array_like, shape (S,) of int or (S, A) of probabilities
        The policy whose chain :math:`P_\\pi` is searched (:func:`policy_chain`).

    Returns
    -------
    ndarray of int
        Indices of the improper states, in increasing order.

    Examples
    --------
    In the 4x3 world without noise, always going "right" ends the bottom
    row pushing against the wall at (4,1), and (1,2) pushing against the
    blocked cell; only the top row and (3,2) get out:

    >>> from rlcourse.examples import russell_norvig_4x3
    >>> mdp = russell_norvig_4x3(noise=0.0)
    >>> right = np.full(mdp.n_states, 1)
    >>> [mdp.state_labels[s] for s in improper_states(mdp, right)]
    [(1, 1), (2, 1), (3, 1), (4, 1), (1, 2)]

    With the usual noise every state can slip towards an exit, so the
    same policy is proper:

    >>> improper_states(russell_norvig_4x3(), right).tolist()
    []
    """
    P_pi, _ = policy_chain(mdp, policy)
    return np.flatnonzero(_improper_mask(P_pi, mdp.terminal))


def proper_policy(mdp: TabularMDP) -> np.ndarray:
    """A deterministic policy that reaches a terminal state with probability 1.

    Let ``d(s)`` be the graph distance from ``s`` to the nearest terminal
    state, counting a step ``s -> s'`` when some action moves there with
    positive probability.  In every non-terminal state the policy takes
    the lowest-index action that has a positive probability of reaching a
    state with smaller ``d``; in terminal states it takes action 0.  From
    every state, the policy then reaches a terminal state within
    ``max d`` steps with probability at least ``p_min ** max d > 0``, so it
    reaches one eventually with probability 1.  This is the starting point of
    :func:`policy_iteration` when ``gamma == 1``.

    Raises
    ------
    ValueError
        Listing the states from which no terminal state can be reached.

    Examples
    --------
    The 4x3 world without noise; each state heads for the nearest exit:

    >>> from rlcourse.examples import russell_norvig_4x3
    >>> mdp = russell_norvig_4x3(noise=0.0)
    >>> pi = proper_policy(mdp)
    >>> [(mdp.state_labels[s], mdp.action_labels[pi[s]]) for s in range(4)]
    [((1, 1), 'right'), ((2, 1), 'right'), ((3, 1), 'up'), ((4, 1), 'up')]
    >>> improper_states(mdp, pi).tolist()
    []
    """
    if mdp.is_sparse:
        d, closer = dp_large.terminal_distances(mdp)  # one breadth-first search of scipy
    else:
        support = mdp.P_cont > 0  # (S, A, S)
        step = support.any(axis=1)  # (S, S): some action can move s -> s'
        d = np.where(mdp.terminal, 0.0, np.inf)
        frontier, k = mdp.terminal.copy(), 0
        while frontier.any():
            k += 1
            frontier = np.isinf(d) & step[:, frontier].any(axis=1)
            d[frontier] = k
        closer = (support & (d[None, None, :] < d[:, None, None])).any(axis=2)  # (S, A)
    stuck = np.flatnonzero(np.isinf(d))
    if stuck.size:
        raise ValueError(
            f"no policy reaches a terminal state from {_state_list(mdp, stuck)}: there is no path to a terminal state"
        )
    return np.argmax(closer, axis=1)


def require_proper(mdp: TabularMDP, P_pi: Any) -> None:
    """With ``gamma == 1``, a ValueError naming the states from which the chain ``P_pi`` does not reach a terminal state."""
    if mdp.gamma < 1:
        return
    bad = np.flatnonzero(_improper_mask(P_pi, mdp.terminal))
    if bad.size:
        raise ValueError(
            f"with gamma = 1 the policy does not reach a terminal state with probability 1 from "
            f"{_state_list(mdp, bad)}; their values are not determined by the Bellman equation "
            "(unbounded unless the rewards on their cycles are zero). "
            "Use a proper policy or gamma < 1."
        )


# ----------------------------------------------------------------------
# Helpers
# ----------------------------------------------------------------------


def _check_policy(policy, S: int, A: int, labels: tuple | None = None) -> np.ndarray:
    """Validate a policy: integer actions of shape (S,) or a float (S, A) matrix of probabilities."""
    labels = tuple(range(S)) if labels is None else labels
    pi = np.asarray(policy)
    if pi.ndim == 1:
        if pi.shape != (S,):
            raise ValueError(f"a deterministic policy must have shape (S,) = ({S},); got shape {pi.shape}")
        if pi.dtype.kind not in "iu":
            raise ValueError(f"a deterministic policy must hold integer action indices; got dtype {pi.dtype}")
        bad = np.flatnonzero((pi < 0) | (pi >= A))
        if bad.size:
            s = bad[0]
            raise ValueError(f"policy[s={format_label(labels[s])}] = {pi[s]} is not an action index in 0..{A - 1}")
        return pi.astype(np.intp, copy=False)
    if pi.ndim == 2:
        if pi.shape != (S, A):
            raise ValueError(f"a stochastic policy must have shape (S, A) = {(S, A)}; got shape {pi.shape}")
        pi = pi.astype(np.float64)
        bad = np.argwhere(~np.isfinite(pi) | (pi < 0))
        if bad.size:
            s, a = bad[0]
            raise ValueError(f"policy[s={format_label(labels[s])}, a={a}] = {pi[s, a]} is not a probability")
        sums = pi.sum(axis=1)
        bad = np.flatnonzero(np.abs(sums - 1.0) > PROBABILITY_ATOL)
        if bad.size:
            s = bad[0]
            raise ValueError(
                f"policy[s={format_label(labels[s])}] sums to {sums[s]:.10g}, not 1 (tolerance {PROBABILITY_ATOL:g})"
            )
        return pi
    raise ValueError(f"a policy must have shape (S,) (action indices) or (S, A) (probabilities); got shape {pi.shape}")


def _check_q(q) -> np.ndarray:
    q = np.asarray(q, dtype=np.float64)
    if q.ndim != 2 or q.shape[1] == 0:
        raise ValueError(f"q must have shape (S, A); got shape {q.shape}")
    return q


def _improper_mask(P_pi: Any, terminal: np.ndarray) -> np.ndarray:
    """Mask of the states that can reach a state from which no terminal state is reachable."""
    return _reaches(P_pi, ~_reaches(P_pi, terminal))


def _reaches(P_pi: Any, targets: np.ndarray) -> np.ndarray:
    """States from which some target is reachable on the support of ``P_pi``."""
    if not isinstance(P_pi, np.ndarray):
        return dp_large.reaches(P_pi, targets)  # one breadth-first search of scipy
    step = P_pi > 0
    reach = targets.copy()
    while True:
        grown = reach | step[:, reach].any(axis=1)
        if (grown == reach).all():
            return reach
        reach = grown


def _state_list(mdp: TabularMDP, states: np.ndarray, limit: int = 25) -> str:
    names = [format_label(mdp.state_labels[s]) for s in states[:limit]]
    more = f" and {states.size - limit} more" if states.size > limit else ""
    word = "state" if states.size == 1 else f"{states.size} states"
    return f"{word} " + ", ".join(names) + more


def __getattr__(name: str) -> Any:
    # start_run and generate_episode used to live here; they are in rlcourse.runs now (with
    # gymnasium, which this module does not import).  The TD chapter and the grading questions
    # (grading/ch2.py, grading/ch13.py) still import them from here: remove this when they import
    # them from rlcourse.runs.
    if name in ("start_run", "generate_episode"):
        from rlcourse import runs

        return getattr(runs, name)
    raise AttributeError(f"module 'rlcourse.policies' has no attribute {name!r}")
