r"""Dynamic programming on a :class:`~rlcourse.mdp.TabularMDP`.

One function per equation, so that a chapter can show each step of the
mathematics as one call:

=============================================  ===============================================
equation                                       function
=============================================  ===============================================
:math:`q = R + \gamma P v`                     :func:`bellman_backup`
:math:`\pi(s) = \arg\max_a q(s, a)`            :func:`greedy_policy`, :func:`optimal_actions`
:math:`P_\pi, r_\pi`                           :func:`policy_chain`
:math:`(I - \gamma P_\pi) v = r_\pi`           :func:`policy_evaluation_exact`
:math:`v \leftarrow r_\pi + \gamma P_\pi v`    :func:`policy_evaluation_iterative`
:math:`v \leftarrow \max_a q(v)`               :func:`value_iteration`
evaluate, improve, repeat                      :func:`policy_iteration`
improve, then ``k`` evaluation sweeps          :func:`modified_policy_iteration`
=============================================  ===============================================

Terminal states are handled in one place, :attr:`TabularMDP.P_cont`
(``P`` with the rows of terminal states set to zero): a terminal state
pays ``R[s, a]`` and nothing after it.

Policies are either deterministic, an integer array of shape ``(S,)``
holding one action index per state, or stochastic, an array of shape
``(S, A)`` whose rows are probability distributions over actions.

All solvers are pure functions; the iterative ones return frozen results.

Dense and sparse MDPs (see :class:`~rlcourse.mdp.TabularMDP`) are accepted
by every function, with the same results up to rounding.  Each sweep reads
``P`` once, into buffers allocated once per solve: for a dense MDP as one
matrix-vector product of the ``(S * A, S)`` view of the array; for a small
sparse one as one CSR product; for a large sparse one as one compiled loop
over the states (numba; :mod:`rlcourse._kernels`) that takes each state's
action values, their max and the change without storing the action
values, or, without numba, block by block over the states, so that a
block's action values are still in the CPU cache when their max over
actions and the change are taken.  All give the same values to the bit
(the sweeping solvers copy the CSR rows once, times ``gamma``, so that no
sweep rescales ``v``).  For a sparse MDP, :func:`policy_chain`
returns a sparse ``P_pi`` and exact evaluation is a sparse direct solve up
to :data:`DIRECT_SOLVE_MAX_STATES` states and a Krylov solve above (see
:func:`policy_evaluation_exact`).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from rlcourse._kernels import bellman_sweep, unsigned
from rlcourse._results import frozen_result
from rlcourse.mdp import PROBABILITY_ATOL, TabularMDP, format_label

#: scipy's CSR kernel ``y += A @ x`` into a caller's buffer (private scipy API), loaded on the
#: first sparse product so that dense-only users never import scipy; None if it is missing
#: (a future scipy), and then each product allocates one array.
_csr_matvec: Any = "not loaded"

__all__ = [
    "DIRECT_SOLVE_MAX_STATES",
    "TIE_RTOL",
    "ConvergenceWarning",
    "ModifiedPolicyIterationResult",
    "PolicyEvaluationResult",
    "PolicyIterationResult",
    "ValueIterationResult",
    "bellman_backup",
    "greedy_policy",
    "improper_states",
    "is_greedy",
    "modified_policy_iteration",
    "optimal_actions",
    "policy_chain",
    "policy_evaluation",
    "policy_evaluation_exact",
    "policy_evaluation_iterative",
    "policy_iteration",
    "proper_policy",
    "value_iteration",
]


class ConvergenceWarning(RuntimeWarning):
    """An iterative solver stopped at ``max_iter`` without meeting its tolerance."""


#: Exact evaluation of a *sparse* MDP uses a sparse direct solve (SuperLU,
#: :func:`scipy.sparse.linalg.spsolve`) up to this many states, and above it
#: iterative evaluation to a guaranteed sup-norm error (``gamma < 1``) or
#: restarted GMRES (``gamma == 1``).  Measured on grid worlds (gamma = 0.99)
#: on the course's machines: at 10^5 states the direct solve takes 1 s and
#: 0.13 GB, iterative evaluation to 1e-11 1 to 3 s and GMRES 2 to 6 s; at 10^6
#: states the direct solve takes 26 s and 1.7 GB of fill-in, more memory
#: than a laptop should spend.
DIRECT_SOLVE_MAX_STATES = 200_000


# ----------------------------------------------------------------------
# Results
# ----------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class ValueIterationResult:
    """Result of :func:`value_iteration`.

    Attributes
    ----------
    v : ndarray, shape (S,)
        The last iterate :math:`v_{k+1} = \\max_a q(\\cdot, a)`.
    q : ndarray, shape (S, A)
        The last backup, ``q = bellman_backup(mdp, v_k)``, so that
        ``v == q.max(axis=1)`` and ``policy == greedy_policy(q)``.
    policy : ndarray of int, shape (S,)
        The greedy policy with respect to ``q``.
    iterations : int
        Number of sweeps (backups) performed.
    converged : bool
        Whether the stopping rule was met before ``max_iter``.
    history : ndarray, shape (iterations,)
        :math:`\\|v_{k+1} - v_k\\|_\\infty` after each sweep.
    """

    v: np.ndarray
    q: np.ndarray
    policy: np.ndarray
    iterations: int
    converged: bool
    history: np.ndarray


@dataclass(frozen=True, eq=False)
class PolicyIterationResult:
    """Result of :func:`policy_iteration`.

    Attributes
    ----------
    v : ndarray, shape (S,)
        Exact value of ``policy``.
    q : ndarray, shape (S, A)
        ``bellman_backup(mdp, v)``.
    policy : ndarray of int, shape (S,)
        The last policy evaluated; optimal when ``converged``.
    iterations : int
        Number of evaluation-improvement rounds, including the last one,
        which changed nothing if ``converged``.
    converged : bool
        Whether the policy stopped changing before ``max_iter``.
    history : ndarray of int, shape (iterations,)
        Number of states whose action the improvement step changed, per
        round (the last entry is 0 when ``converged``).
    """

    v: np.ndarray
    q: np.ndarray
    policy: np.ndarray
    iterations: int
    converged: bool
    history: np.ndarray


@dataclass(frozen=True, eq=False)
class ModifiedPolicyIterationResult:
    """Result of :func:`modified_policy_iteration`.

    Attributes
    ----------
    v : ndarray, shape (S,)
        The last backup :math:`T v_n = \\max_a q(\\cdot, a)`.
    q : ndarray, shape (S, A)
        The last backup, ``q = bellman_backup(mdp, v_n)``, so that
        ``v == q.max(axis=1)`` and ``policy == greedy_policy(q)``.
    policy : ndarray of int, shape (S,)
        The greedy policy with respect to ``q``.
    iterations : int
        Number of improvement steps (backups of the optimality operator).
    converged : bool
        Whether the stopping rule was met before ``max_iter``.
    history : ndarray, shape (iterations,)
        :math:`\\|T v_n - v_n\\|_\\infty` at each improvement step.
    """

    v: np.ndarray
    q: np.ndarray
    policy: np.ndarray
    iterations: int
    converged: bool
    history: np.ndarray


@dataclass(frozen=True, eq=False)
class PolicyEvaluationResult:
    """Result of :func:`policy_evaluation_iterative`.

    Attributes
    ----------
    v : ndarray, shape (S,)
        The last iterate.
    iterations : int
        Number of sweeps performed.
    converged : bool
        Whether the stopping rule was met before ``max_iter``.
    history : ndarray, shape (iterations,)
        :math:`\\|v_{k+1} - v_k\\|_\\infty` after each sweep.
    """

    v: np.ndarray
    iterations: int
    converged: bool
    history: np.ndarray


# ----------------------------------------------------------------------
# One function per equation
# ----------------------------------------------------------------------


def bellman_backup(mdp: TabularMDP, v: np.ndarray) -> np.ndarray:
    r"""Action values of one Bellman backup: :math:`q = R + \gamma P_{\text{cont}} v`.

    .. math::

        q(s, a) = R(s, a) + \gamma \sum_{s'} P(s' \mid s, a)\, v(s')
        \quad\text{for non-terminal } s, \qquad q(s, a) = R(s, a)
        \quad\text{for terminal } s.

    Parameters
    ----------
    mdp : TabularMDP
    v : array_like, shape (S,)
        State values.

    Returns
    -------
    q : ndarray, shape (S, A)

    Examples
    --------
    >>> from rlcourse.examples import two_state
    >>> mdp = two_state(gamma=0.9)
    >>> bellman_backup(mdp, [0.0, 10.0]).tolist()   # rows A, B; columns stay, move
    [[0.0, 8.0], [10.0, 0.0]]

    The same backup on the sparse form, one CSR matrix-vector product:

    >>> bellman_backup(mdp.to_sparse(), [0.0, 10.0]).tolist()
    [[0.0, 8.0], [10.0, 0.0]]
    """
    v = _check_values(mdp, v, "v")
    q = np.empty((mdp.n_states, mdp.n_actions))
    return _backup(mdp, np.ascontiguousarray(v), q, np.empty(mdp.n_states))


#: Ties of :func:`greedy_policy`: actions whose values are within this much of the best, times
#: ``max(1, largest |best value|)``, count as tied.  Values that are equal in exact arithmetic come out of a BLAS
#: product or a sum a few ulps apart, in an order that depends on the CPU (its SIMD width, FMA and
#: BLAS kernel); an exact-tie rule would then pick a different action on another machine.
TIE_RTOL = 1e-12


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
    pi = _policy_matrix(policy, *mask.shape)
    return not bool(((pi > 0) & ~mask).any())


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
        pi = _policy_matrix(policy, mdp.n_states, mdp.n_actions, mdp.state_labels)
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
    reaches one eventually with probability 1.

    This is the starting point of :func:`policy_iteration` when
    ``gamma == 1``.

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
        return _proper_policy_sparse(mdp)
    support = mdp.P_cont > 0  # (S, A, S)
    step = support.any(axis=1)  # (S, S): some action can move s -> s'
    d = np.where(mdp.terminal, 0.0, np.inf)
    frontier = mdp.terminal.copy()
    k = 0
    while frontier.any():
        k += 1
        frontier = np.isinf(d) & step[:, frontier].any(axis=1)
        d[frontier] = k
    stuck = np.flatnonzero(np.isinf(d))
    if stuck.size:
        raise ValueError(
            f"no policy reaches a terminal state from {_state_list(mdp, stuck)}: there is no path to a terminal state"
        )
    closer = (support & (d[None, None, :] < d[:, None, None])).any(axis=2)  # (S, A)
    return np.argmax(closer, axis=1)


# ----------------------------------------------------------------------
# Policy evaluation
# ----------------------------------------------------------------------


def policy_evaluation_exact(
    mdp: TabularMDP,
    policy: np.ndarray,
    *,
    solver: Literal["auto", "direct", "iterative", "krylov"] = "auto",
    tol: float = 1e-10,
) -> np.ndarray:
    r"""Value of a policy by one linear solve: :math:`(I - \gamma P_\pi) v = r_\pi`.

    In the cost notation of the Righetti lecture this is
    :math:`(I - \alpha A) J_\mu = \bar g` with :math:`J = -v`.  For
    ``gamma < 1`` the matrix is always invertible.  For ``gamma == 1`` it
    is invertible exactly when the policy reaches a terminal state with
    probability 1 from every state; otherwise a ``ValueError`` lists the
    states from which it does not (see :func:`improper_states`).

    Solvers.  ``"direct"`` is an LU factorisation: :func:`numpy.linalg.solve`
    for a dense MDP, :func:`scipy.sparse.linalg.spsolve` for a sparse one.
    ``"iterative"`` repeats :math:`v \leftarrow r_\pi + \gamma P_\pi v` until
    the guarantee of :func:`policy_evaluation_iterative` gives an error of
    at most ``tol`` (``gamma < 1`` only): one sparse product per sweep,
    nothing else allocated.  ``"krylov"`` is restarted GMRES (:func:`scipy.sparse.linalg.gmres`,
    restart 20) with a Jacobi preconditioner, followed by a check of the
    residual
    :math:`\rho = r_\pi - (I - \gamma P_\pi) v` in the sup norm.  Since
    :math:`\|(I - \gamma P_\pi)^{-1}\|_\infty = 1 / (1 - \gamma)`, the error
    is at most :math:`\|\rho\|_\infty / (1 - \gamma)`; the solve is refined
    (the correction equation solved again) until this bound is at most
    ``tol``, and a :class:`ConvergenceWarning` is issued if it cannot be
    (for ``gamma == 1`` the bound is replaced by ``||rho|| <= tol``, which
    does not bound the error in general).  ``"auto"`` (the default) is
    ``"direct"`` for dense MDPs and for sparse ones with at most
    :data:`DIRECT_SOLVE_MAX_STATES` states; above it, ``"iterative"`` for
    ``gamma < 1`` and ``"krylov"`` for ``gamma == 1``.  (On grid-world
    policies with ``gamma = 0.99`` iterative evaluation was as fast as GMRES
    or faster, and scipy's BiCGSTAB and TFQMR broke down.)

    Parameters
    ----------
    mdp : TabularMDP
    policy : array_like, shape (S,) of int or (S, A) of probabilities
    solver : {"auto", "direct", "iterative", "krylov"}
        The linear solver (see above).
    tol : float
        Target sup-norm error of the iterative and Krylov solvers; unused
        by ``"direct"``.

    Returns
    -------
    v : ndarray, shape (S,)

    Examples
    --------
    >>> from rlcourse.examples import two_state
    >>> v = policy_evaluation_exact(two_state(gamma=0.9), [1, 0])   # move, stay
    >>> np.round(v, 10).tolist()   # -1 + 0.9 * 10 = 8 and 1 / (1 - 0.9) = 10
    [8.0, 10.0]

    A stochastic policy, half stay and half move in both states: the chain
    mixes A and B evenly, so the average value is that of the average
    reward, 0, and each state keeps its own expected reward, -0.5 or +0.5:

    >>> np.round(policy_evaluation_exact(two_state(gamma=0.9), np.full((2, 2), 0.5)), 10).tolist()
    [-0.5, 0.5]

    The Krylov solver on a sparse grid world, checked against the direct one:

    >>> from rlcourse.examples import grid_world
    >>> mdp = grid_world(30, 30, gamma=0.95)
    >>> up = np.zeros(mdp.n_states, dtype=int)
    >>> krylov = policy_evaluation_exact(mdp, up, solver="krylov", tol=1e-9)
    >>> bool(np.max(np.abs(krylov - policy_evaluation_exact(mdp, up, solver="direct"))) <= 1e-9)
    True
    """
    if solver not in ("auto", "direct", "iterative", "krylov"):
        raise ValueError(f"solver must be 'auto', 'direct', 'iterative' or 'krylov'; got {solver!r}")
    if solver == "iterative" and mdp.gamma == 1:
        raise ValueError("solver='iterative' needs gamma < 1 for its error guarantee; use 'direct' or 'krylov'")
    if not tol > 0:
        raise ValueError(f"tol must be positive; got {tol!r}")
    P_pi, r_pi = policy_chain(mdp, policy)
    _require_proper(mdp, P_pi)
    return _solve_chain(mdp, P_pi, r_pi, solver, tol, None)


def policy_evaluation_iterative(
    mdp: TabularMDP,
    policy: np.ndarray,
    *,
    tol: float = 1e-10,
    max_iter: int = 10_000,
    v0: np.ndarray | None = None,
) -> PolicyEvaluationResult:
    r"""Value of a policy by repeated backups: :math:`v_{k+1} = r_\pi + \gamma P_\pi v_k`.

    Stopping rule (the same theorem as for :func:`value_iteration`): for
    ``gamma < 1`` the map is a ``gamma``-contraction in the sup norm, so
    stopping when :math:`\|v_{k+1} - v_k\|_\infty \le tol (1-\gamma)/\gamma`
    guarantees :math:`\|v_{k+1} - v_\pi\|_\infty \le tol`.  For
    ``gamma == 1`` it stops when the change is at most ``tol``; the policy
    must be proper (checked, as in :func:`policy_evaluation_exact`), and
    then the iteration converges, but the size of the last change does not
    bound the error in general.

    Parameters
    ----------
    mdp : TabularMDP
    policy : array_like, shape (S,) of int or (S, A) of probabilities
    tol : float
        Target sup-norm error (see above).
    max_iter : int
        Maximum number of sweeps; reaching it gives ``converged=False``
        and a :class:`ConvergenceWarning`.
    v0 : array_like, shape (S,), optional
        Starting values (default zero).

    Returns
    -------
    PolicyEvaluationResult

    Examples
    --------
    >>> from rlcourse.examples import two_state
    >>> result = policy_evaluation_iterative(two_state(gamma=0.9), [1, 0], tol=1e-6)
    >>> np.round(result.v, 5).tolist(), result.converged, result.iterations
    ([8.0, 10.0], True, 153)
    """
    P_pi, r_pi = policy_chain(mdp, policy)
    _require_proper(mdp, P_pi)
    threshold = _threshold(tol, mdp.gamma)
    max_iter = _check_max_iter(max_iter)
    v = np.zeros(mdp.n_states) if v0 is None else _check_values(mdp, v0, "v0").copy()
    v_new, diff, scratch = np.empty_like(v), np.empty_like(v), np.empty_like(v)
    history = []
    converged = False
    for k in range(1, max_iter + 1):  # noqa: B007 (k is the count of sweeps)
        _affine(P_pi, v, mdp.gamma, r_pi, v_new, scratch)  # v_new = r_pi + gamma P_pi v
        history.append(_sup_distance(v_new, v, diff))
        v, v_new = v_new, v
        if history[-1] <= threshold:
            converged = True
            break
    if not converged:
        _warn("policy_evaluation_iterative", max_iter, history[-1], threshold)
    return frozen_result(PolicyEvaluationResult, v=v, iterations=k, converged=converged, history=np.array(history))


def policy_evaluation(
    mdp: TabularMDP,
    policy: np.ndarray,
    method: Literal["exact", "iterative"] = "exact",
    *,
    tol: float = 1e-10,
    max_iter: int = 10_000,
) -> np.ndarray:
    """Value of a deterministic or stochastic policy.

    Dispatches to :func:`policy_evaluation_exact` (``method="exact"``, a
    linear solve; ``max_iter`` is unused) or to
    :func:`policy_evaluation_iterative` (``method="iterative"``) and
    returns the values only.

    Parameters
    ----------
    mdp : TabularMDP
    policy : array_like, shape (S,) of int or (S, A) of probabilities
    method : {"exact", "iterative"}
    tol, max_iter
        Passed to :func:`policy_evaluation_iterative`; ``tol`` is also the
        target error of the Krylov solver that :func:`policy_evaluation_exact`
        uses for large sparse MDPs.

    Returns
    -------
    v : ndarray, shape (S,)

    Examples
    --------
    >>> from rlcourse.examples import russell_norvig_4x3
    >>> mdp = russell_norvig_4x3(gamma=0.9)
    >>> up = np.zeros(mdp.n_states, dtype=int)
    >>> exact = policy_evaluation(mdp, up)
    >>> bool(np.allclose(exact, policy_evaluation(mdp, up, method="iterative")))
    True
    """
    if method == "exact":
        return policy_evaluation_exact(mdp, policy, tol=tol)
    if method == "iterative":
        return policy_evaluation_iterative(mdp, policy, tol=tol, max_iter=max_iter).v
    raise ValueError(f"method must be 'exact' or 'iterative'; got {method!r}")


# ----------------------------------------------------------------------
# Control
# ----------------------------------------------------------------------


def value_iteration(
    mdp: TabularMDP,
    *,
    tol: float = 1e-8,
    max_iter: int = 10_000,
    v0: np.ndarray | None = None,
    progress: bool = False,
) -> ValueIterationResult:
    r"""Optimal values by repeated Bellman optimality backups.

    .. math::

        v_{k+1}(s) = \max_a \Big[ R(s, a) + \gamma \sum_{s'} P(s' \mid s, a)\, v_k(s') \Big]

    Stopping rule and what ``tol`` guarantees:

    * ``gamma < 1``.  The backup :math:`T` is a ``gamma``-contraction in the
      sup norm, :math:`\|Tu - Tw\|_\infty \le \gamma \|u - w\|_\infty`, so
      :math:`\|v_{k+1} - v^*\|_\infty \le \frac{\gamma}{1-\gamma}
      \|v_{k+1} - v_k\|_\infty`.  The iteration stops when
      :math:`\|v_{k+1} - v_k\|_\infty \le tol\,(1-\gamma)/\gamma`, which
      **guarantees** :math:`\|v_{k+1} - v^*\|_\infty \le tol`.  (With
      ``gamma == 0`` one sweep gives the exact answer.)
    * ``gamma == 1``.  There is no contraction.  The iteration stops when
      :math:`\|v_{k+1} - v_k\|_\infty \le tol`, which **guarantees nothing
      in general**.  For a stochastic shortest path problem in which some
      policy is proper and every improper policy has value minus infinity
      from some state (the 4x3 world with a negative living reward) the
      iterates do converge to :math:`v^*` from any start, but a small change
      in one sweep does not bound the remaining error.  If the values grow
      without bound (no terminal state, positive rewards) the iteration
      stops at ``max_iter``.

    The guarantee holds in exact arithmetic.  In floating point the change
    itself is computed with an error of order ``eps * max|v|`` (``eps``
    about 2e-16), which the factor :math:`\gamma/(1-\gamma)` amplifies, so
    tolerances below about ``1e-13 * max|v| / (1 - gamma)`` are not
    meaningful.

    If ``max_iter`` sweeps are done without meeting the rule, the result
    has ``converged=False`` and a :class:`ConvergenceWarning` is issued.

    Parameters
    ----------
    mdp : TabularMDP
    tol : float
        Target sup-norm error (see above).
    max_iter : int
        Maximum number of sweeps.
    v0 : array_like, shape (S,), optional
        Starting values (default zero).
    progress : bool
        Show a progress bar (tqdm) of the sweeps.

    Returns
    -------
    ValueIterationResult
        ``v`` is the last iterate, ``q`` the backup that produced it,
        ``policy`` greedy with respect to ``q``, ``history`` the sup-norm
        change of each sweep.

    Examples
    --------
    >>> from rlcourse.examples import two_state
    >>> result = value_iteration(two_state(gamma=0.9), tol=1e-6)
    >>> np.round(result.v, 5).tolist(), result.policy.tolist(), result.converged
    ([8.0, 10.0], [1, 0], True)
    >>> bool(np.max(np.abs(result.v - [8.0, 10.0])) <= 1e-6)   # the guarantee
    True
    """
    threshold = _threshold(tol, mdp.gamma)
    max_iter = _check_max_iter(max_iter)
    v = np.zeros(mdp.n_states) if v0 is None else _check_values(mdp, v0, "v0").copy()
    # All buffers are allocated here, none in the loop.
    sweep = _Sweeper(mdp)
    v_new = np.empty_like(v)
    history = []
    converged = False
    bar = _progress(progress, max_iter, "value iteration")
    for k in range(1, max_iter + 1):  # noqa: B007 (k is the count of sweeps)
        history.append(sweep.sweep(v, v_new))  # v_new = max_a q(v); the change max |v_new - v|
        v, v_new = v_new, v
        if bar is not None:
            bar.update()
            bar.set_postfix_str(f"change {history[-1]:.3g}", refresh=False)
        if history[-1] <= threshold:
            converged = True
            break
    if bar is not None:
        bar.close()
    if not converged:
        _warn("value_iteration", max_iter, history[-1], threshold)
    q = sweep.backup(v_new)  # the backup of the previous iterate, which produced v: the same bits again
    return frozen_result(
        ValueIterationResult,
        v=v,
        q=q,
        policy=greedy_policy(q),
        iterations=k,
        converged=converged,
        history=np.array(history),
    )


def policy_iteration(
    mdp: TabularMDP,
    policy: np.ndarray | None = None,
    *,
    max_iter: int = 1000,
    atol: float = 1e-10,
    eval_tol: float = 1e-11,
    progress: bool = False,
) -> PolicyIterationResult:
    r"""Optimal policy by alternating exact evaluation and greedy improvement.

    Each round evaluates the current policy exactly
    (:func:`policy_evaluation_exact`; for sparse MDPs with more than
    :data:`DIRECT_SOLVE_MAX_STATES` states, iteratively to within
    ``eval_tol``, starting from the previous round's values), computes
    ``q = bellman_backup(mdp, v)``, and switches each state to the greedy action, **except** that a
    state keeps its current action when that action is optimal within
    ``atol`` (this stops the iteration from cycling among tied actions).
    Every change strictly improves the policy, and there are finitely many
    policies, so it stops, with an optimal policy, when a round changes
    nothing.

    Parameters
    ----------
    mdp : TabularMDP
    policy : array_like of int, shape (S,), optional
        Initial deterministic policy.  Default: for ``gamma < 1`` the
        greedy policy of the immediate reward, ``greedy_policy(mdp.R)``;
        for ``gamma == 1`` the policy of :func:`proper_policy`, which
        reaches a terminal state with probability 1 (an improper initial
        policy has no finite value to start from).
    max_iter : int
        Maximum number of rounds; reaching it gives ``converged=False`` and
        a :class:`ConvergenceWarning`.
    atol : float
        Tolerance for keeping the current action (see above).
    eval_tol : float
        Target sup-norm error of each evaluation when it is done
        iteratively (sparse MDPs with more than
        :data:`DIRECT_SOLVE_MAX_STATES` states, see
        :func:`policy_evaluation_exact`); keep it below ``atol / 2``, so
        that evaluation errors cannot make a tied action look better.
        Each such evaluation starts from the previous policy's values.
    progress : bool
        Show a progress bar (tqdm) of the rounds.

    Returns
    -------
    PolicyIterationResult
        ``history[i]`` is the number of states changed in round ``i``.

    Notes
    -----
    With ``gamma == 1`` the improved policies stay proper when every
    improper policy has value minus infinity from some state (a stochastic
    shortest path problem).  If improper policies can have finite values
    (a cycle of zero rewards, as in FrozenLake), an improvement step can
    produce an improper policy; its evaluation then raises the
    ``ValueError`` of :func:`policy_evaluation_exact`.  Use ``gamma < 1``
    or :func:`value_iteration` for such problems.

    Examples
    --------
    >>> from rlcourse.examples import russell_norvig_4x3
    >>> mdp = russell_norvig_4x3()
    >>> result = policy_iteration(mdp)
    >>> result.converged, result.iterations, result.history.tolist()
    (True, 5, [6, 1, 1, 1, 0])
    >>> print(round(result.v[mdp.state_index((1, 1))], 4))
    0.7053
    """
    if policy is None:
        policy = greedy_policy(mdp.R) if mdp.gamma < 1 else proper_policy(mdp)
    policy = np.asarray(policy)
    if policy.ndim != 1:
        raise ValueError(f"policy_iteration needs a deterministic policy of shape (S,); got shape {policy.shape}")
    _check_policy(policy, mdp.n_states, mdp.n_actions, mdp.state_labels)  # validate
    policy = policy.astype(np.intp)
    max_iter = _check_max_iter(max_iter)
    rows = np.arange(mdp.n_states)
    q = np.empty((mdp.n_states, mdp.n_actions))
    scratch = np.empty(mdp.n_states)
    history = []
    converged = False
    v = None
    bar = _progress(progress, max_iter, "policy iteration")
    for k in range(1, max_iter + 1):
        P_pi, r_pi = policy_chain(mdp, policy)
        _require_proper(mdp, P_pi)
        # The last values start the Krylov solver (large sparse MDPs only).
        v = _solve_chain(mdp, P_pi, r_pi, "auto", eval_tol, v)
        del P_pi
        _backup(mdp, v, q, scratch)
        keep = optimal_actions(q, atol=atol)[rows, policy]
        improved = np.where(keep, policy, greedy_policy(q))
        history.append(int(np.count_nonzero(improved != policy)))
        if bar is not None:
            bar.update()
            bar.set_postfix_str(f"changed {history[-1]}", refresh=False)
        if history[-1] == 0:
            converged = True
            break
        if k < max_iter:
            policy = improved
    if bar is not None:
        bar.close()
    if not converged:
        _warn("policy_iteration", max_iter, history[-1], 0, what="states changed")
    return frozen_result(
        PolicyIterationResult,
        v=v,
        q=q,
        policy=policy,
        iterations=k,
        converged=converged,
        history=np.array(history, dtype=int),
    )


def modified_policy_iteration(
    mdp: TabularMDP,
    *,
    k: int = 20,
    tol: float = 1e-8,
    max_iter: int = 10_000,
    v0: np.ndarray | None = None,
    progress: bool = False,
) -> ModifiedPolicyIterationResult:
    r"""Optimal values by greedy improvement followed by ``k`` evaluation sweeps.

    Each iteration ``n`` computes the backup :math:`q = R + \gamma P v_n`,
    :math:`T v_n = \max_a q` and the greedy policy :math:`\pi_n`, and then
    applies the policy's own backup :math:`T_{\pi_n} u = r_{\pi_n} + \gamma
    P_{\pi_n} u` ``k`` times to :math:`T v_n` (Puterman, section 6.5):

    .. math::

        v_{n+1} = T_{\pi_n}^{\,k}\, T v_n = T_{\pi_n}^{\,k+1} v_n .

    With ``k = 0`` this is :func:`value_iteration`, sweep for sweep; as
    ``k -> inf`` the evaluation becomes exact and this is
    :func:`policy_iteration`.  In between, a sweep of :math:`T_\pi` reads
    only one action's rows of ``P`` (a ``1/A`` of them), so a few of them
    per improvement usually reach the optimum sooner than value iteration.

    Stopping rule and what ``tol`` guarantees (``gamma < 1``): for any
    ``v``, :math:`\|Tv - v^*\|_\infty \le \frac{\gamma}{1-\gamma}\|Tv -
    v\|_\infty`, because :math:`T` is a ``gamma``-contraction with fixed
    point :math:`v^*`.  The iteration stops at the first ``n`` with
    :math:`\|T v_n - v_n\|_\infty \le tol\,(1-\gamma)/\gamma` and returns
    ``v = T v_n``, which **guarantees** :math:`\|v - v^*\|_\infty \le tol`;
    the greedy policy then satisfies :math:`\|v_\pi - v^*\|_\infty \le 2\,tol`
    (as :math:`T_\pi v_n = T v_n`, the same argument bounds
    :math:`\|v_\pi - T v_n\|_\infty` by ``tol``).  This is the rule of
    :func:`value_iteration`, so ``k = 0`` gives exactly its result.  For
    ``gamma == 1`` it stops when the change is at most ``tol``, which
    guarantees nothing in general (see :func:`value_iteration`), and with
    improper greedy policies the evaluation sweeps may diverge.  Reaching
    ``max_iter`` gives ``converged=False`` and a :class:`ConvergenceWarning`.

    Parameters
    ----------
    mdp : TabularMDP
    k : int
        Evaluation sweeps per improvement (``k >= 0``).  The default, 20,
        is QuantEcon's.
    tol : float
        Target sup-norm error of ``v`` (see above).
    max_iter : int
        Maximum number of improvements.
    v0 : array_like, shape (S,), optional
        Starting values (default zero).
    progress : bool
        Show a progress bar (tqdm) of the improvements.

    Returns
    -------
    ModifiedPolicyIterationResult
        ``v`` is the last :math:`T v_n`, ``q`` the backup that produced it,
        ``policy`` greedy with respect to ``q``, ``history`` the values of
        :math:`\|T v_n - v_n\|_\infty`.

    Examples
    --------
    >>> from rlcourse.examples import russell_norvig_4x3
    >>> mdp = russell_norvig_4x3(gamma=0.99)
    >>> mpi = modified_policy_iteration(mdp, k=10, tol=1e-8)
    >>> vi = value_iteration(mdp, tol=1e-8)
    >>> mpi.iterations < vi.iterations, bool(np.max(np.abs(mpi.v - vi.v)) <= 2e-8)
    (True, True)
    >>> bool(np.array_equal(modified_policy_iteration(mdp, k=0).v, value_iteration(mdp).v))
    True
    """
    if isinstance(k, bool) or int(k) != k or k < 0:
        raise ValueError(f"k must be a non-negative integer; got {k!r}")
    k = int(k)
    threshold = _threshold(tol, mdp.gamma)
    max_iter = _check_max_iter(max_iter)
    S, A = mdp.n_states, mdp.n_actions
    v = np.zeros(S) if v0 is None else _check_values(mdp, v0, "v0").copy()
    sweep = _Sweeper(mdp)
    u, u_next, scratch = np.empty(S), np.empty(S), np.empty(S)
    policy = np.empty(S, dtype=np.intp)
    rows = np.arange(S)
    history = []
    converged = False
    bar = _progress(progress, max_iter, "modified policy iteration")
    for n in range(1, max_iter + 1):
        history.append(sweep.sweep(v, u, policy if k else None))  # u = T v, policy greedy for it
        if bar is not None:
            bar.update()
            bar.set_postfix_str(f"change {history[-1]:.3g}", refresh=False)
        if history[-1] <= threshold:
            converged = True
            break
        if n == max_iter:
            break
        if k:
            if mdp.is_sparse:
                P_pi = mdp.P_cont[rows * A + policy]
            else:
                P_pi = mdp.P_cont[rows, policy]
            r_pi = mdp.R[rows, policy]
            for _ in range(k):
                _affine(P_pi, u, mdp.gamma, r_pi, u_next, scratch)
                u, u_next = u_next, u
            del P_pi
        v, u = u, v
    if bar is not None:
        bar.close()
    if not converged:
        _warn("modified_policy_iteration", max_iter, history[-1], threshold)
    q = sweep.backup(v)  # the backup that produced u = T v: the same bits again
    return frozen_result(
        ModifiedPolicyIterationResult,
        v=u,
        q=q,
        policy=greedy_policy(q),
        iterations=n,
        converged=converged,
        history=np.array(history),
    )


# ----------------------------------------------------------------------
# Helpers
# ----------------------------------------------------------------------


def _policy_matrix(policy, S: int, A: int, labels: tuple | None = None) -> np.ndarray:
    """Validate a policy and return its (S, A) matrix of action probabilities."""
    pi = _check_policy(policy, S, A, labels)
    if pi.ndim == 1:
        matrix = np.zeros((S, A))
        matrix[np.arange(S), pi] = 1.0
        return matrix
    return pi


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


def _reaches(step: np.ndarray, targets: np.ndarray) -> np.ndarray:
    """States from which some target is reachable on the graph ``step[s, s']``."""
    reach = targets.copy()
    while True:
        grown = reach | step[:, reach].any(axis=1)
        if (grown == reach).all():
            return reach
        reach = grown


def _improper(step: np.ndarray, terminal: np.ndarray) -> np.ndarray:
    """Mask of states that can reach a state from which no terminal is reachable."""
    return _reaches(step, ~_reaches(step, terminal))


def _improper_mask(P_pi: Any, terminal: np.ndarray) -> np.ndarray:
    """Improper states of the chain ``P_pi`` (dense array or sparse matrix)."""
    if isinstance(P_pi, np.ndarray):
        return _improper(P_pi > 0, terminal)
    return _reaches_sparse(P_pi, ~_reaches_sparse(P_pi, terminal))


def _reaches_sparse(P_pi: Any, targets: np.ndarray) -> np.ndarray:
    """States from which some target is reachable on the support of the sparse ``P_pi``.

    One breadth-first search on the reversed graph from an extra node
    linked to every target, so linear in the number of nonzeros.
    """
    import scipy.sparse
    from scipy.sparse.csgraph import breadth_first_order

    S = P_pi.shape[0]
    coo = P_pi.tocoo()
    support = coo.data > 0
    goals = np.flatnonzero(targets)
    rows = np.concatenate([coo.col[support], np.full(goals.size, S)])  # reversed edges s' -> s
    cols = np.concatenate([coo.row[support], goals])
    graph = scipy.sparse.csr_array((np.ones(rows.size), (rows, cols)), shape=(S + 1, S + 1))
    order = breadth_first_order(graph, S, directed=True, return_predecessors=False)
    reach = np.zeros(S + 1, dtype=bool)
    reach[order] = True
    return reach[:S]


def _proper_policy_sparse(mdp: TabularMDP) -> np.ndarray:
    """:func:`proper_policy` for a sparse MDP: the graph distances by one breadth-first search."""
    import scipy.sparse
    from scipy.sparse.csgraph import shortest_path

    S, A = mdp.n_states, mdp.n_actions
    P = mdp.P_cont
    entry_row = np.repeat(np.arange(S * A), np.diff(P.indptr))  # row s * A + a of each nonzero
    support = P.data > 0
    goals = np.flatnonzero(mdp.terminal)
    # Reversed edges s' -> s for every s -> s' some action can take, plus an
    # extra node S linked to every terminal state: d(s) = distance from S - 1.
    rows = np.concatenate([P.indices[support], np.full(goals.size, S)])
    cols = np.concatenate([entry_row[support] // A, goals])
    graph = scipy.sparse.csr_array((np.ones(rows.size), (rows, cols)), shape=(S + 1, S + 1))
    d = shortest_path(graph, method="D", directed=True, unweighted=True, indices=S)[:S] - 1.0
    stuck = np.flatnonzero(np.isinf(d))
    if stuck.size:
        raise ValueError(
            f"no policy reaches a terminal state from {_state_list(mdp, stuck)}: there is no path to a terminal state"
        )
    closer = np.zeros(S * A, dtype=bool)
    nearer = support & (d[P.indices] < d[entry_row // A])
    closer[entry_row[nearer]] = True
    return np.argmax(closer.reshape(S, A), axis=1)


def _require_proper(mdp: TabularMDP, P_pi: Any) -> None:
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
# Kernels: every sweep goes through these
# ----------------------------------------------------------------------


def _affine(
    M: Any, x: np.ndarray, gamma: float, b: np.ndarray, out: np.ndarray, scratch: np.ndarray | None
) -> np.ndarray:
    """``out = b + gamma * (M @ x)`` into ``out``, reading ``M`` once.

    ``M`` is a C-contiguous 2-D array or a CSR matrix with ``M.shape[0] ==
    out.size``; ``out`` and ``b`` are flat (or flat views).  For a CSR
    matrix, scipy's own kernel accumulates ``out += M @ (gamma x)`` into
    ``out`` after ``out`` is set to ``b``, so nothing is allocated
    (``scratch``, of the size of ``x``, holds ``gamma x``; None will do when
    ``gamma`` is 1).  Without that
    kernel (a future scipy), one array of the size of ``out`` is allocated
    per call.
    """
    if isinstance(M, np.ndarray):
        np.matmul(M, x, out=out)
        out *= gamma
        out += b
        return out
    kernel = _sparse_kernel()
    if kernel is None:
        np.multiply(M @ x, gamma, out=out)
        out += b
        return out
    if gamma != 1.0:
        x = np.multiply(x, gamma, out=scratch)
    np.copyto(out, b)
    kernel(M.shape[0], M.shape[1], M.indptr, M.indices, M.data, x, out)
    return out


def _sparse_kernel():
    global _csr_matvec
    if isinstance(_csr_matvec, str):
        try:
            from scipy.sparse._sparsetools import csr_matvec
        except ImportError:  # pragma: no cover - private scipy API
            csr_matvec = None
        _csr_matvec = csr_matvec
    return _csr_matvec


def _backup(mdp: TabularMDP, v: np.ndarray, q: np.ndarray, scratch: np.ndarray) -> np.ndarray:
    """``q = R + gamma * P_cont @ v`` into the (S, A) buffer ``q``: one product of the (S * A, S) matrix."""
    S, A = mdp.n_states, mdp.n_actions
    M = mdp.P_cont if mdp.is_sparse else mdp.P_cont.reshape(S * A, S)  # a view: P_cont is C-contiguous
    _affine(M, v, mdp.gamma, mdp.R.reshape(S * A), q.reshape(S * A), scratch)
    return q


#: A sparse sweep whose action values ``q`` (``8 S A`` bytes) exceed this is the compiled sweep
#: (numba), which never stores ``q``, or without numba runs over the states block by block: for
#: each block, the product of the rows of all its state-action pairs, then the max over actions and
#: the change, while the block's ``q`` is still in the CPU's cache, so that ``q`` never goes to
#: main memory and back.  Smaller ``q`` stay in the last-level cache anyway, blocks only add calls
#: (see :class:`_Sweeper` for measurements), and the compiled sweep is not worth compiling (about a
#: second in a new process, before numba's disk cache has it).
_BLOCKED_MIN_BYTES = 8 << 20


def _large_sweeps(n_states: int, n_actions: int) -> bool:
    """Whether a sparse MDP of this size is swept by the compiled (or blocked) sweep.

    That is, when ``q`` is over :data:`_BLOCKED_MIN_BYTES`.
    """
    return 8 * n_states * n_actions > _BLOCKED_MIN_BYTES


#: A block spans about this many bytes of ``q`` and of ``P``'s rows: half of a 2 MiB L2 cache.
_BLOCK_BYTES = 1 << 20


class _Sweeper:
    """Bellman optimality sweeps ``out = max_a (R + gamma P_cont v)``, into buffers allocated once.

    A sparse MDP's rows of ``gamma * P_cont`` are copied once per solve (so
    that no sweep rescales ``v``; one more copy of ``P_cont`` for the
    duration of the solve): in ``P_cont``'s row order for the compiled
    sweep, in the orders described below for the others (and ``R`` with
    them).

    Large sparse MDPs (``q`` over :data:`_BLOCKED_MIN_BYTES`): the compiled
    sweep of :mod:`rlcourse._numba_sweeps` over the copy in ``P_cont``'s row
    order, one pass that never stores ``q`` (12 to 14 ms per sweep at 10^6
    states, against 22 to 32 ms for the blocked sweep below, depending on
    the machine's load; the same bits).  ``backup`` is one scipy product,
    which adds each row in the same order.

    Without numba (or with ``RLCOURSE_NUMBA=0``), with scipy's in-place CSR
    kernel: the copy is grouped in blocks of consecutive states
    (about :data:`_BLOCK_BYTES` each), action-major within a block (all
    the block's rows for action 0, then for action 1, ...).  A sweep then
    does, block by block: ``q = R`` (the block's rows), ``q += (gamma
    P_cont) v`` (one call of the kernel), ``out = max_a q`` (a reduction
    over contiguous rows), and the block's change ``max |out - v|``.  The
    block's ``q`` (170 KiB on a grid world) stays in the cache between the
    product and the max: per sweep only ``P``, ``R`` and the values cross
    the memory bus, not the ``S * A`` action values twice.  Measured per
    sweep against one product into a full ``q`` followed by full-length
    maxima (grid worlds, 2 MiB of L2 cache per core): 22.6 against 28.0 ms
    at 10^6 states (of which scipy's product: 15.8 and 16.9 ms), 10.8
    against 12.8 ms at 4.9 * 10^5, and within 6 % either way from 10^4 to
    2.5 * 10^5 states, where ``q`` (up to 7.6 MiB) stays in the last-level
    cache anyway.  The floating-point operations are the same and in the
    same order, so the results are the same bits.  The greedy actions that
    modified policy iteration needs are counted without branches (see
    :meth:`_first_max`).

    Otherwise one product per sweep into a full ``q``: for a dense MDP the
    ``(S * A, S)`` view of ``P_cont`` with ``q`` as ``(S, A)``; for a sparse
    one the action-major copy (row ``a * S + s``) with ``q`` as ``(A, S)``.
    """

    def __init__(self, mdp: TabularMDP) -> None:
        S, A = mdp.n_states, mdp.n_actions
        self.S, self.A = S, A
        self.kernel = _sparse_kernel() if mdp.is_sparse else None
        self.blocks = self.fused = None
        if self.kernel is not None and _large_sweeps(S, A):
            self.fused = bellman_sweep()
            if self.fused is not None:
                self.M = _scaled_rows(mdp.P_cont, None, mdp.gamma)
                self.b = np.ascontiguousarray(mdp.R).reshape(S * A)
                self.indptr, self.indices = unsigned(self.M.indptr), unsigned(self.M.indices)
            else:
                self._init_blocks(mdp)
            return
        self.gamma = mdp.gamma
        self.scratch, self.diff = np.empty(S), np.empty(S)
        self.action_major = mdp.is_sparse
        if self.action_major:
            order = np.arange(S * A).reshape(S, A).T.ravel()  # row a * S + s of the copy is row s * A + a
            self.M = _scaled_rows(mdp.P_cont, order, mdp.gamma)  # no scaling of v per sweep
            self.gamma = 1.0
            self.b = np.ascontiguousarray(mdp.R.T).ravel()
            self.q = np.empty((A, S))
        else:
            self.M = mdp.P_cont if mdp.is_sparse else mdp.P_cont.reshape(S * A, S)
            self.b = mdp.R.reshape(S * A)
            self.q = np.empty((S, A))
        self._columns = list(self.q) if self.action_major else [self.q[:, a] for a in range(A)]
        self._greedy_buffers(S)

    def _greedy_buffers(self, n: int) -> None:
        self.less, self.leading = np.empty(n, dtype=bool), np.empty(n, dtype=bool)
        self.count = np.empty(n, dtype=np.min_scalar_type(self.A))

    def _init_blocks(self, mdp: TabularMDP) -> None:
        S, A = self.S, self.A
        P = mdp.P_cont
        # Bytes per state of what a block keeps in the cache (q) and streams through it (P's rows).
        per_state = 8 * A + 12 * P.nnz / S + 4 * A
        size = int(min(S, max(1, _BLOCK_BYTES // per_state)))
        starts = np.arange(0, S, size)
        sizes = np.minimum(starts + size, S) - starts
        # Row s * A + a of P_cont goes to row A * start + a * n + (s - start) of the copy, for the
        # block (start, n) that holds s.
        s = np.arange(S)
        block = s // size
        position = (A * starts[block] + s - starts[block])[:, None] + np.arange(A) * sizes[block][:, None]
        order = np.empty(S * A, dtype=np.intp)
        order[position.ravel()] = np.arange(S * A)
        self.M = _scaled_rows(P, order, mdp.gamma)
        self.b = mdp.R.reshape(S * A)[order]
        q = np.empty(A * size)
        self.change = np.empty(starts.size)  # per block
        diff = np.empty(size)
        self._greedy_buffers(size)
        self.blocks = []
        for start, n in zip(starts.tolist(), sizes.tolist()):
            r0, r1 = A * start, A * (start + n)
            q_block = q[: r1 - r0]
            self.blocks.append(
                (start, start + n, r1 - r0, self.M.indptr[r0 : r1 + 1], self.b[r0:r1], q_block,
                 q_block.reshape(A, n), diff[:n])
            )  # fmt: skip

    def sweep(self, v: np.ndarray, out: np.ndarray, policy: np.ndarray | None = None) -> float:
        """``out = max_a q`` with ``q = R + gamma P_cont v``; returns ``max |out - v|``.

        If ``policy`` is given, the greedy actions of ``q`` (lowest index
        among ties) are written into it too.
        """
        if self.fused is not None:
            return float(self.fused(self.indptr, self.indices, self.M.data, self.b, v, out, self.A, policy))
        if self.blocks is None:
            _affine(self.M, v, self.gamma, self.b, self.q.reshape(-1), self.scratch)
            np.copyto(out, self._columns[0])
            for column in self._columns[1:]:
                np.maximum(out, column, out=out)
            if policy is not None:
                self._first_max(self._columns, out, policy)
            return _sup_distance(out, v, self.diff)
        kernel, S, indices, data, change = self.kernel, self.S, self.M.indices, self.M.data, self.change
        maximum = np.maximum.reduce  # np.max's Python wrapper would add a microsecond per call
        for i, (s0, s1, rows, indptr, b, q, q_a, diff) in enumerate(self.blocks):
            np.copyto(q, b)
            kernel(rows, S, indptr, indices, data, v, q)  # q += (gamma P_cont) v, the block's rows
            o = out[s0:s1]
            maximum(q_a, axis=0, out=o)
            if policy is not None:
                self._first_max(q_a, o, policy[s0:s1])
            np.subtract(o, v[s0:s1], out=diff)
            np.abs(diff, out=diff)
            change[i] = maximum(diff)
        return float(maximum(change))  # a NaN in any block propagates, as through one abs and max

    def _first_max(self, q_a, best: np.ndarray, out: np.ndarray) -> None:
        """``out = argmax_a q_a[a]`` (the lowest index among ties), for the ``A`` vectors ``q_a`` whose max is ``best``.

        The index of the first maximum is the number of leading actions
        below it, counted without branches: ``np.argmax`` over the short
        axis of ``q`` (one call per state), or a masked assignment per
        action, took 5 times as long.
        """
        n = best.size
        less, leading, count = self.less[:n], self.leading[:n], self.count[:n]
        np.less(q_a[0], best, out=leading)
        np.copyto(count, leading)
        for a in range(1, self.A - 1):
            np.less(q_a[a], best, out=less)
            np.logical_and(leading, less, out=leading)
            np.add(count, leading, out=count)
        np.copyto(out, count)

    def backup(self, v: np.ndarray) -> np.ndarray:
        """The backup ``q = R + gamma P_cont v`` as a new ``(S, A)`` array (the same bits as in a sweep)."""
        if self.fused is not None:  # scipy's kernel adds each row in the order the compiled sweep does
            q = np.empty((self.S, self.A))
            _affine(self.M, v, 1.0, self.b, q.reshape(-1), None)  # M is gamma P_cont already
            return q
        if self.blocks is None:
            _affine(self.M, v, self.gamma, self.b, self.q.reshape(-1), self.scratch)
            return np.ascontiguousarray(self.q.T) if self.action_major else self.q.copy()
        full = np.empty((self.S, self.A))
        for s0, s1, rows, indptr, b, q, q_a, _ in self.blocks:
            np.copyto(q, b)
            self.kernel(rows, self.S, indptr, self.M.indices, self.M.data, v, q)
            full[s0:s1] = q_a.T
        return full


def _scaled_rows(P: Any, order: np.ndarray | None, gamma: float) -> Any:
    """A CSR copy of the rows ``order`` of ``P`` (all, in their order, if None), times ``gamma``."""
    M = P.copy() if order is None else P[order]
    if not M.data.flags.writeable or np.shares_memory(M.data, P.data):
        M = M.copy()
    M.data *= gamma
    return M


def _sup_distance(a: np.ndarray, b: np.ndarray, scratch: np.ndarray) -> float:
    """``max |a - b|`` without allocating."""
    np.subtract(a, b, out=scratch)
    np.abs(scratch, out=scratch)
    return float(scratch.max())


def _solve_chain(mdp: TabularMDP, P_pi: Any, r_pi: np.ndarray, solver: str, tol: float, x0: np.ndarray | None):
    """Solve ``(I - gamma P_pi) v = r_pi`` (see :func:`policy_evaluation_exact`)."""
    S = mdp.n_states
    if solver == "auto":
        if isinstance(P_pi, np.ndarray) or S <= DIRECT_SOLVE_MAX_STATES:
            solver = "direct"
        else:
            solver = "iterative" if mdp.gamma < 1 else "krylov"
    if solver == "iterative":
        return _iterate_chain(P_pi, r_pi, mdp.gamma, tol, x0)
    if solver == "krylov":
        return _krylov(P_pi, r_pi, mdp.gamma, tol, x0)
    if isinstance(P_pi, np.ndarray):
        return np.linalg.solve(np.eye(S) - mdp.gamma * P_pi, r_pi)
    if S <= _DENSE_SOLVE_MAX_STATES:  # below this, scipy.sparse's overhead exceeds a dense LU
        return np.linalg.solve(np.eye(S) - mdp.gamma * P_pi.toarray(), r_pi)
    import scipy.sparse
    from scipy.sparse.linalg import spsolve

    # SuperLU with a minimum-degree ordering of A + A^T: I - gamma P_pi has the (near-symmetric)
    # pattern of the state graph, and on grid worlds this ordering factorises 1.5 times faster
    # than the default COLAMD.
    matrix = (scipy.sparse.eye_array(S, format="csr") - mdp.gamma * P_pi).tocsr()
    return np.asarray(spsolve(matrix, r_pi, permc_spec="MMD_AT_PLUS_A"), dtype=np.float64).reshape(S)


#: Iterative evaluation checks its stopping rule every this many sweeps.
_CHECK_EVERY = 8


def _iterate_chain(P_pi: Any, r_pi: np.ndarray, gamma: float, tol: float, x0: np.ndarray | None) -> np.ndarray:
    """``v <- r_pi + gamma P_pi v`` from ``x0`` until the contraction bound gives an error <= ``tol``.

    Consumes ``P_pi``: it is scaled by ``gamma`` in place, so that a sweep is
    one product and one copy.  The change ``||v_{k+1} - v_k||`` is checked
    every :data:`_CHECK_EVERY` sweeps (the bound holds at any sweep where it
    is met; at most that many sweeps more are done).
    """
    threshold = _threshold(tol, gamma)
    v = np.zeros(r_pi.size) if x0 is None else np.array(x0, dtype=np.float64)
    v_new, diff, scratch = np.empty_like(v), np.empty_like(v), np.empty_like(v)
    if isinstance(P_pi, np.ndarray):
        P_pi = P_pi if P_pi.flags.writeable else P_pi.copy()
        P_pi *= gamma
    else:
        P_pi = P_pi if P_pi.data.flags.writeable else P_pi.copy()
        P_pi.data *= gamma
    # Enough sweeps for the bound from any start within 1e6 of the answer.
    max_sweeps = int(np.ceil(np.log(1e6 / threshold) / -np.log(gamma))) + 10 if 0 < gamma < 1 else 1
    change = np.inf
    for k in range(1, max_sweeps + 1):
        _affine(P_pi, v, 1.0, r_pi, v_new, scratch)
        if k % _CHECK_EVERY == 0 or k == max_sweeps or gamma == 0:
            change = _sup_distance(v_new, v, diff)
        v, v_new = v_new, v
        if change <= threshold:
            return v
    warnings.warn(
        f"iterative policy evaluation did not reach the tolerance in {max_sweeps} sweeps "
        f"(last change {change:.3g}, needed <= {threshold:.3g})",
        ConvergenceWarning,
        stacklevel=4,
    )
    return v


#: The direct solve of a sparse MDP this small densifies ``P_pi`` first.
_DENSE_SOLVE_MAX_STATES = 300

#: Rounds of the Krylov solve and its refinements before giving up.
_KRYLOV_ROUNDS = 6


def _krylov(P_pi: Any, r_pi: np.ndarray, gamma: float, tol: float, x0: np.ndarray | None) -> np.ndarray:
    """GMRES for ``(I - gamma P_pi) v = r_pi`` with a sup-norm error bound of ``tol``.

    The error of ``v`` is at most ``||rho||_inf / (1 - gamma)``, ``rho`` the
    residual, because ``(I - gamma P_pi)^{-1} = sum_t gamma^t P_pi^t`` has
    sup norm ``1 / (1 - gamma)`` (``P_pi`` has rows summing to at most 1).
    GMRES stops on the 2-norm of the residual, which is at least its sup
    norm; it is asked for ``0.5 * tol * (1 - gamma) * sqrt(S)`` (the sup-norm
    target spread over all states, a level rounding can reach), then the
    residual is checked in the sup norm and the correction equation solved
    again with a ten times smaller target until the bound holds.

    GMRES rather than BiCGSTAB: on grid-world policies (nearly a shift along
    the policy's direction, a strongly non-normal matrix) scipy's BiCGSTAB
    was seen to break down and return garbage with ``info == 0``, while
    GMRES's residual cannot grow.
    """
    from scipy.sparse.linalg import LinearOperator, gmres

    S = r_pi.size
    target = tol * (1.0 - gamma) if gamma < 1 else tol
    diag = 1.0 - gamma * (P_pi.diagonal() if not isinstance(P_pi, np.ndarray) else np.diag(P_pi))
    inv_diag = 1.0 / diag
    buf = np.empty(S)

    def apply(x: np.ndarray) -> np.ndarray:  # (I - gamma P_pi) x
        y = np.asarray(P_pi @ x).reshape(S)
        y *= -gamma
        y += x
        return y

    A_op = LinearOperator((S, S), matvec=apply, dtype=np.float64)
    M_op = LinearOperator((S, S), matvec=lambda x: inv_diag * x.reshape(S), dtype=np.float64)
    v = np.zeros(S) if x0 is None else np.array(x0, dtype=np.float64)
    atol = 0.5 * target * np.sqrt(S)
    bound = np.inf
    for _ in range(_KRYLOV_ROUNDS):
        rho = r_pi - apply(v)
        np.abs(rho, out=buf)
        bound = float(buf.max())
        if bound <= target:
            return v
        delta, _info = gmres(A_op, rho, rtol=0.0, atol=atol, restart=20, maxiter=500, M=M_op)
        v += delta
        atol /= 10.0
    rho = r_pi - apply(v)
    bound = float(np.abs(rho).max())
    if bound > target:
        warnings.warn(
            f"the Krylov solve of the policy's values did not reach the tolerance: residual "
            f"{bound:.3g} > {target:.3g}; use solver='direct' or a larger tol",
            ConvergenceWarning,
            stacklevel=4,
        )
    return v


def _progress(enabled: bool, total: int, desc: str):
    if not enabled:
        return None
    from tqdm.auto import tqdm

    return tqdm(total=total, desc=desc, leave=False)


def _state_list(mdp: TabularMDP, states: np.ndarray, limit: int = 25) -> str:
    names = [format_label(mdp.state_labels[s]) for s in states[:limit]]
    more = f" and {states.size - limit} more" if states.size > limit else ""
    word = "state" if states.size == 1 else f"{states.size} states"
    return f"{word} " + ", ".join(names) + more


def _check_values(mdp: TabularMDP, v, name: str) -> np.ndarray:
    v = np.asarray(v, dtype=np.float64)
    if v.shape != (mdp.n_states,):
        raise ValueError(f"{name} must have shape (S,) = ({mdp.n_states},); got shape {v.shape}")
    return v


def _check_q(q) -> np.ndarray:
    q = np.asarray(q, dtype=np.float64)
    if q.ndim != 2 or q.shape[1] == 0:
        raise ValueError(f"q must have shape (S, A); got shape {q.shape}")
    return q


def _check_max_iter(max_iter: int) -> int:
    if int(max_iter) != max_iter or max_iter < 1:
        raise ValueError(f"max_iter must be a positive integer; got {max_iter!r}")
    return int(max_iter)


def _threshold(tol: float, gamma: float) -> float:
    """Stopping threshold on the sup-norm change that guarantees error <= tol."""
    if not tol > 0:
        raise ValueError(f"tol must be positive; got {tol!r}")
    if gamma == 0:
        return np.inf
    if gamma == 1:
        return tol
    return tol * (1 - gamma) / gamma


def _warn(solver: str, max_iter: int, last: float, threshold: float, what: str = "last change") -> None:
    warnings.warn(
        f"{solver} did not converge in max_iter={max_iter} iterations "
        f"({what} {last:.3g}, needed <= {threshold:.3g}); the result has converged=False",
        ConvergenceWarning,
        stacklevel=3,
    )
