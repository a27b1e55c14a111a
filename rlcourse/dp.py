r"""Dynamic programming on a :class:`~rlcourse.mdp.TabularMDP`: the lecture, one function per equation.

=============================================  ===============================================
equation                                       function
=============================================  ===============================================
:math:`q = R + \gamma P v`                     :func:`bellman_backup`
:math:`\pi(s) = \arg\max_a q(s, a)`            ``greedy_policy``, ``optimal_actions`` (policies)
:math:`P_\pi, r_\pi`                           ``policy_chain`` (:mod:`rlcourse.policies`)
:math:`(I - \gamma P_\pi) v = r_\pi`           :func:`policy_evaluation_exact`
:math:`v \leftarrow r_\pi + \gamma P_\pi v`    :func:`policy_evaluation_iterative`
:math:`v \leftarrow \max_a q(v)`               :func:`value_iteration`
evaluate, improve, repeat                      :func:`policy_iteration`
improve, then ``k`` evaluation sweeps          :func:`modified_policy_iteration`
=============================================  ===============================================

Each solver is a loop of a few lines around these functions, so a chapter can show its
source; the functions of :mod:`rlcourse.policies` are importable from here too.  Terminal
states are handled in one place, :attr:`TabularMDP.P_cont` (``P`` with the rows of terminal
states set to zero): a terminal state pays ``R[s, a]`` and nothing after it.  All solvers
are pure functions; the iterative ones return frozen results.

**Large MDPs.**  Dense and sparse MDPs are accepted by every function.  For a sparse MDP
(grid worlds of up to 10^6 states), value iteration and modified policy iteration hand over
to :mod:`rlcourse.dp_large`, in one line: the same floating-point operations, to the bit, in
sweeps that reuse their buffers (and, with numba, never store ``q``).  Exact evaluation of a
sparse chain is :func:`rlcourse.dp_large.solve_chain`.

**The same bits on every machine?**  The backup of a dense MDP is a BLAS product and the
exact evaluation an LU solve, whose last bits depend on the CPU; a sparse MDP's
backups are sums in a fixed order, the same everywhere.  Decisions never hinge on
those bits: :func:`greedy_policy` counts values within :data:`TIE_RTOL` of the best as
tied, and policy iteration keeps an action that is optimal within ``atol``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from rlcourse import dp_large
from rlcourse._checks import check_count, check_tol
from rlcourse._results import ConvergenceWarning, frozen_result, progress_bar, warn_not_converged
from rlcourse.mdp import TabularMDP
from rlcourse.policies import (
    TIE_RTOL,
    greedy_policy,
    improper_states,
    is_greedy,
    optimal_actions,
    policy_chain,
    policy_matrix,
    proper_policy,
    require_proper,
)

__all__ = [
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
    "policy_matrix",
    "proper_policy",
    "stopping_threshold",
    "value_iteration",
]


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
class ModifiedPolicyIterationResult:
    """Result of :func:`modified_policy_iteration`.

    Attributes
    ----------
    v : ndarray, shape (S,)
        The last backup :math:`T v_n = \\max_a q(\\cdot, a)`.
    q : ndarray, shape (S, A)
        ``bellman_backup(mdp, v_n)``, so that ``v == q.max(axis=1)`` and ``policy == greedy_policy(q)``.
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

    ``P_cont @ v`` is one matrix-vector product of the ``(S * A, S)`` rows of ``P``:
    BLAS for a dense MDP, scipy's CSR product for a sparse one.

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
    >>> bellman_backup(mdp.to_sparse(), [0.0, 10.0]).tolist()   # the same on the sparse form
    [[0.0, 8.0], [10.0, 0.0]]
    """
    v = _check_values(mdp, v, "v")
    S, A = mdp.n_states, mdp.n_actions
    P = mdp.P_cont if mdp.is_sparse else mdp.P_cont.reshape(S * A, S)  # rows s * A + a
    return mdp.R + mdp.gamma * (P @ v).reshape(S, A)


# ----------------------------------------------------------------------
# Policy evaluation
# ----------------------------------------------------------------------


def policy_evaluation_exact(
    mdp: TabularMDP,
    policy: np.ndarray,
    *,
    solver: Literal["auto", "direct", "iterative", "krylov"] = "auto",
    tol: float = 1e-10,
    v0: np.ndarray | None = None,
) -> np.ndarray:
    r"""Value of a policy by one linear solve: :math:`(I - \gamma P_\pi) v = r_\pi`.

    In the cost notation of the Righetti lecture this is
    :math:`(I - \alpha A) J_\mu = \bar g` with :math:`J = -v`.  For
    ``gamma < 1`` the matrix is always invertible.  For ``gamma == 1`` it
    is invertible exactly when the policy reaches a terminal state with
    probability 1 from every state; otherwise a ``ValueError`` lists the
    states from which it does not (see :func:`improper_states`).

    Solvers.  ``"direct"`` is an LU factorisation, :func:`numpy.linalg.solve` for a dense MDP.
    For a sparse MDP, and for the ``"iterative"`` and ``"krylov"`` solvers, the solve is
    :func:`rlcourse.dp_large.solve_chain`: a sparse LU, iterative evaluation to a sup-norm
    error of ``tol`` (``gamma < 1``), or GMRES with the bound
    :math:`\|v - v_\pi\|_\infty \le \|r_\pi - (I - \gamma P_\pi) v\|_\infty / (1 - \gamma)`
    checked (a :class:`ConvergenceWarning` if it cannot be met).  ``"auto"`` (the default) is
    ``"direct"``, except for sparse MDPs with more than
    :data:`rlcourse.dp_large.DIRECT_SOLVE_MAX_STATES` states: ``"iterative"`` for ``gamma < 1``,
    ``"krylov"`` for ``gamma == 1``.

    Parameters
    ----------
    mdp : TabularMDP
    policy : array_like, shape (S,) of int or (S, A) of probabilities
    solver : {"auto", "direct", "iterative", "krylov"}
        The linear solver (see above).
    tol : float
        Target sup-norm error of the iterative and Krylov solvers; unused by ``"direct"``.
    v0 : array_like, shape (S,), optional
        Starting values of the iterative and Krylov solvers (default zero).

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
    tol = check_tol(tol)
    v0 = None if v0 is None else _check_values(mdp, v0, "v0")
    P_pi, r_pi = policy_chain(mdp, policy)
    require_proper(mdp, P_pi)
    if mdp.is_sparse or solver in ("iterative", "krylov"):  # sparse or large: rlcourse.dp_large
        return dp_large.solve_chain(P_pi, r_pi, mdp.gamma, solver, tol, v0)
    return np.linalg.solve(np.eye(mdp.n_states) - mdp.gamma * P_pi, r_pi)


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
    require_proper(mdp, P_pi)
    threshold = stopping_threshold(tol, mdp.gamma)
    max_iter = check_count(max_iter, "max_iter")
    v = _initial_values(mdp, v0)
    history = []
    for _ in range(max_iter):
        v_new = r_pi + mdp.gamma * (P_pi @ v)  # one backup of the policy's chain
        history.append(float(np.max(np.abs(v_new - v))))
        v = v_new
        if history[-1] <= threshold:
            break
    converged = history[-1] <= threshold
    if not converged:
        warn_not_converged("policy_evaluation_iterative", max_iter, history[-1], threshold)
    return frozen_result(
        PolicyEvaluationResult, v=v, iterations=len(history), converged=converged, history=np.array(history)
    )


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


def stopping_threshold(tol: float, gamma: float) -> float:
    r"""The change :math:`\|v_{k+1} - v_k\|_\infty` below which an iteration with a ``gamma``-contraction stops.

    :math:`tol\,(1-\gamma)/\gamma`, which guarantees a sup-norm error of at most ``tol``
    (see :func:`value_iteration`); ``inf`` for ``gamma == 0`` (one sweep is exact) and
    ``tol`` itself for ``gamma == 1`` (no guarantee).

    >>> print(f"{stopping_threshold(1e-6, 0.9):.4g}")   # 1e-6 * 0.1 / 0.9
    1.111e-07
    """
    tol = check_tol(tol)
    if gamma == 0:
        return np.inf
    if gamma == 1:
        return tol
    return tol * (1 - gamma) / gamma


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
    meaningful.  If ``max_iter`` sweeps are done without meeting the rule, the
    result has ``converged=False`` and a :class:`ConvergenceWarning` is issued.

    A sparse MDP is handed over to :func:`rlcourse.dp_large.value_iteration`: the same
    sweeps, the same floats, in buffers allocated once per solve.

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
    threshold = stopping_threshold(tol, mdp.gamma)
    max_iter = check_count(max_iter, "max_iter")
    v = _initial_values(mdp, v0)
    if dp_large.handles(mdp):  # a sparse MDP: the same sweeps in rlcourse.dp_large, to the bit
        v, v_before, history = dp_large.value_iteration(mdp, v, threshold, max_iter, progress)
        q = bellman_backup(mdp, v_before)  # the backup that produced v
    else:
        history = []
        for _ in progress_bar(range(max_iter), progress, "value iteration"):
            q = bellman_backup(mdp, v)  # q(s, a) = R(s, a) + gamma sum_s' P(s' | s, a) v(s')
            v_new = q.max(axis=1)  # v_{k+1}(s) = max_a q(s, a)
            history.append(float(np.max(np.abs(v_new - v))))
            v = v_new
            if history[-1] <= threshold:
                break
    return _optimal_result(ValueIterationResult, "value_iteration", v, q, history, threshold, max_iter)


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
    :data:`rlcourse.dp_large.DIRECT_SOLVE_MAX_STATES` states, iteratively to within
    ``eval_tol``, starting from the previous round's values), computes
    ``q = bellman_backup(mdp, v)``, and switches each state to the greedy action,
    **except** that a state keeps its current action when that action is optimal
    within ``atol`` (this stops the iteration from cycling among tied actions).
    Every change strictly improves the policy, and there are finitely many
    policies, so it stops, with an optimal policy, when a round changes nothing.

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
        Target sup-norm error of each evaluation when it is done iteratively (see
        :func:`policy_evaluation_exact`); keep it below ``atol / 2``, so that
        evaluation errors cannot make a tied action look better.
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
    policy = _initial_policy(mdp, policy)
    max_iter = check_count(max_iter, "max_iter")
    states = np.arange(mdp.n_states)
    history, v = [], None
    for k in progress_bar(range(1, max_iter + 1), progress, "policy iteration"):
        v = policy_evaluation_exact(mdp, policy, tol=eval_tol, v0=v)  # v_pi; the last v starts an iterative solve
        q = bellman_backup(mdp, v)
        keep = optimal_actions(q, atol=atol)[states, policy]  # the current action is still optimal
        improved = np.where(keep, policy, greedy_policy(q))
        history.append(int(np.count_nonzero(improved != policy)))
        if history[-1] == 0:
            break
        if k < max_iter:  # at max_iter, return the policy that v and q belong to
            policy = improved
    converged = history[-1] == 0
    if not converged:
        warn_not_converged("policy_iteration", max_iter, history[-1], 0, what="states changed")
    return frozen_result(
        PolicyIterationResult,
        v=v,
        q=q,
        policy=policy,
        iterations=len(history),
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
    r"""Optimal values by greedy improvement followed by ``k`` evaluation sweeps (Puterman, section 6.5).

    Each iteration ``n`` computes the backup :math:`q = R + \gamma P v_n`, :math:`T v_n =
    \max_a q` and the greedy policy :math:`\pi_n` (exact ties to the lowest index), and then
    applies the policy's own backup :math:`T_{\pi_n} u = r_{\pi_n} + \gamma P_{\pi_n} u`
    ``k`` times: :math:`v_{n+1} = T_{\pi_n}^{\,k}\, T v_n`.  With ``k = 0`` this is
    :func:`value_iteration`, sweep for sweep; as ``k -> inf`` it becomes
    :func:`policy_iteration`.  A sweep of :math:`T_\pi` reads only one action's rows of
    ``P``, so a few of them per improvement usually reach the optimum sooner.

    Stopping rule (``gamma < 1``): for any ``v``, :math:`\|Tv - v^*\|_\infty \le
    \frac{\gamma}{1-\gamma}\|Tv - v\|_\infty`.  The iteration stops at the first ``n`` with
    :math:`\|T v_n - v_n\|_\infty \le tol\,(1-\gamma)/\gamma` and returns ``v = T v_n``,
    which **guarantees** :math:`\|v - v^*\|_\infty \le tol`; the greedy policy then satisfies
    :math:`\|v_\pi - v^*\|_\infty \le 2\,tol`.  For ``gamma == 1`` it stops when the change is
    at most ``tol``, which guarantees nothing in general, and with improper greedy policies the
    evaluation sweeps may diverge.  Reaching ``max_iter`` gives ``converged=False`` and a
    :class:`ConvergenceWarning`.  A sparse MDP is handed over to
    :func:`rlcourse.dp_large.modified_policy_iteration` (the same floats).

    Parameters
    ----------
    mdp : TabularMDP
    k : int
        Evaluation sweeps per improvement (``k >= 0``; the default, 20, is QuantEcon's).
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
    k = check_count(k, "k", minimum=0)
    threshold = stopping_threshold(tol, mdp.gamma)
    max_iter = check_count(max_iter, "max_iter")
    v = _initial_values(mdp, v0)
    if dp_large.handles(mdp):  # a sparse MDP: the same sweeps in rlcourse.dp_large, to the bit
        T_v, v, history = dp_large.modified_policy_iteration(mdp, v, k, threshold, max_iter, progress)
        q = bellman_backup(mdp, v)
    else:
        history = []
        for _ in progress_bar(range(max_iter), progress, "modified policy iteration"):
            q = bellman_backup(mdp, v)
            T_v = q.max(axis=1)
            history.append(float(np.max(np.abs(T_v - v))))
            if history[-1] <= threshold or len(history) == max_iter:
                break
            u = T_v
            if k:
                P_pi, r_pi = policy_chain(mdp, np.argmax(q, axis=1))
                for _ in range(k):
                    u = r_pi + mdp.gamma * (P_pi @ u)  # T_pi u
            v = u
    return _optimal_result(
        ModifiedPolicyIterationResult, "modified_policy_iteration", T_v, q, history, threshold, max_iter
    )


# ----------------------------------------------------------------------
# Helpers
# ----------------------------------------------------------------------


def _optimal_result(cls: type, solver: str, v, q, history, threshold: float, max_iter: int):
    """The frozen result of value iteration or modified policy iteration, with the warning if it stopped at max_iter."""
    converged = bool(history[-1] <= threshold)
    if not converged:
        warn_not_converged(solver, max_iter, history[-1], threshold)
    return frozen_result(
        cls,
        v=v,
        q=q,
        policy=greedy_policy(q),
        iterations=len(history),
        converged=converged,
        history=np.array(history),
    )


def _initial_policy(mdp: TabularMDP, policy) -> np.ndarray:
    """Policy iteration's start: a copy of ``policy``, checked (deterministic, shape (S,)), or its default."""
    if policy is None:
        return greedy_policy(mdp.R) if mdp.gamma < 1 else proper_policy(mdp)
    policy = np.asarray(policy)
    if policy.ndim != 1:
        raise ValueError(f"policy_iteration needs a deterministic policy of shape (S,); got shape {policy.shape}")
    policy_matrix(policy, mdp.n_states, mdp.n_actions, mdp.state_labels)  # checks it, naming a bad state
    return policy.astype(np.intp)


def _check_values(mdp: TabularMDP, v, name: str) -> np.ndarray:
    v = np.asarray(v, dtype=np.float64)
    if v.shape != (mdp.n_states,):
        raise ValueError(f"{name} must have shape (S,) = ({mdp.n_states},); got shape {v.shape}")
    return v


def _initial_values(mdp: TabularMDP, v0) -> np.ndarray:
    """The starting values of an iteration, a new array: zero, or a checked copy of ``v0``."""
    return np.zeros(mdp.n_states) if v0 is None else _check_values(mdp, v0, "v0").copy()
