r"""Dynamic programming at scale: what makes :mod:`rlcourse.dp` fast on sparse MDPs.

:mod:`rlcourse.dp` is the lecture: each solver is a loop of a few lines around
:func:`~rlcourse.dp.bellman_backup`.  This module is the machinery the solvers hand a
sparse MDP over to (grid worlds of up to 10^6 states), each in one visible place:

=====================================================  ===================================================
in :mod:`rlcourse.dp`                                  hands over to
=====================================================  ===================================================
``value_iteration``, ``modified_policy_iteration``     :func:`value_iteration`,
                                                       :func:`modified_policy_iteration`, when
                                                       :func:`handles` the MDP (every sparse MDP)
``policy_evaluation_exact`` (and ``policy_iteration``)  :func:`solve_chain`, for a sparse ``P_pi`` or an
                                                       iterative or Krylov solve
``proper_policy``, ``improper_states``                 :func:`terminal_distances`, :func:`reaches`, for
                                                       a sparse MDP (graph searches of scipy)
=====================================================  ===================================================

Nothing here is needed to understand the algorithms, and nothing here changes their
results: every sweep computes the action values ``q = R + gamma * (P_cont @ v)`` with
the floating-point operations of :func:`rlcourse.dp.bellman_backup`, in the same order
(each row's products summed in the row's order from zero, as scipy's CSR product
does, then one multiplication by ``gamma`` and one addition of ``R``).  Value iteration
and modified policy iteration therefore return the same values, action values,
policies and histories **to the bit** as the plain loops of :mod:`rlcourse.dp` run on
the same sparse MDP (``tests/test_sparse.py`` runs both).

A sweep of the Bellman optimality operator, ``out = max_a q`` and the change
``max |out - v|``, is one of two (:class:`_Sweeps`):

* **compiled**, whenever numba is installed (the ``fast`` extra: ``pip install
  "rlcourse[fast]"``; switched off by the environment variable ``RLCOURSE_NUMBA=0``): one
  loop over the states in :mod:`rlcourse._numba_sweeps` that takes each state's action
  values, their max, the first action attaining it and the change, without storing ``q``,
  prefetching what it streams through: 12 to 14 ms per sweep at 10^6 states, 2.0 to 2.2
  times the time of reading ``P`` once at the memory bandwidth (``benchmarks/solvers.py``),
  and a few microseconds on small MDPs.  numba is imported on the first sparse solve (half a
  second and about 110 MB in a new process; the first compilation takes a few seconds and
  is cached on disk);
* **blocked**, without numba: the states in blocks of about :data:`BLOCK_BYTES`, the rows
  of each block copied once per solve in action-major order; a sweep is, block by block,
  one CSR product (public scipy), ``q *= gamma``, ``q += R``, the max over actions as a
  reduction over contiguous rows, and the block's change, while the block's ``q`` is still
  in the CPU's cache: 22 to 32 ms per sweep at 10^6 states, about half of QuantEcon's time.
  On small MDPs (10^2 states) each product pays scipy's call overhead of a few
  microseconds, about what QuantEcon pays too.

Which results are the same bits on every machine: those of the sweeps and of
:func:`solve_chain`'s iterative solver are sums in a fixed order with no BLAS, so the
same on every CPU (up to a compiler that fuses a multiplication and an addition, which
neither numba nor the scipy wheels of x86-64 do); the direct and Krylov solves go
through SuperLU and BLAS, which round differently on different CPUs.
"""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np

from rlcourse._fast import compiled
from rlcourse._results import ConvergenceWarning, progress_bar

__all__ = [
    "BLOCK_BYTES",
    "DIRECT_SOLVE_MAX_STATES",
    "compiled_kernels",
    "handles",
    "modified_policy_iteration",
    "reaches",
    "solve_chain",
    "terminal_distances",
    "value_iteration",
]

#: A block of the blocked sweep spans about this many bytes of ``q`` and of ``P``'s rows: half of
#: a 2 MiB L2 cache.  Measured per sweep against one product into a full ``q`` followed by
#: full-length maxima (grid worlds): 22.6 against 28.0 ms at 10^6 states, within 6 % either way
#: from 10^4 to 2.5 * 10^5 states, where ``q`` stays in the last-level cache anyway.
BLOCK_BYTES = 1 << 20

#: Greedy actions of a block of at most this many states come from one ``np.argmax`` (measured on grid
#: worlds of 4 actions: 3 against 11 us at 100 states, 12 against 9 us at 900).
_ARGMAX_MAX_STATES = 400

#: Modified policy iteration's evaluation sweeps of a sparse MDP of at most this many rows (``S * A``)
#: multiply all of ``P``, not the policy's rows taken out of it, without numba (see ``_policy_sweeps``).
_FULL_PRODUCT_MAX_ROWS = 2000

#: Exact evaluation of a *sparse* chain uses a sparse direct solve (SuperLU,
#: :func:`scipy.sparse.linalg.spsolve`) up to this many states, and above it iterative
#: evaluation to a guaranteed sup-norm error (``gamma < 1``) or restarted GMRES
#: (``gamma == 1``).  Measured on grid worlds (gamma = 0.99): at 10^5 states the direct solve
#: takes 1 s and 0.13 GB, iterative evaluation to 1e-11 1 to 3 s and GMRES 2 to 6 s; at 10^6
#: states the direct solve takes 26 s and 1.7 GB of fill-in, more memory than a laptop should spend.
DIRECT_SOLVE_MAX_STATES = 200_000

#: The direct solve of a sparse chain this small densifies ``P_pi`` first (below, scipy.sparse's
#: overhead exceeds a dense LU).
_DENSE_SOLVE_MAX_STATES = 300

#: Iterative evaluation checks its stopping rule every this many sweeps.
_CHECK_EVERY = 8

#: Rounds of the Krylov solve and its refinements before giving up.
_KRYLOV_ROUNDS = 6


def handles(mdp: Any) -> bool:
    """Whether :mod:`rlcourse.dp` hands this MDP's value iteration and modified policy iteration over.

    Every sparse MDP: on them the plain loop of :mod:`rlcourse.dp` spends most of its time
    in scipy's product and in numpy's max over the short axis of ``q``, while the sweeps
    here reuse their buffers (and, with numba, never store ``q``).  Dense MDPs are small by
    construction (``8 S^2 A`` bytes) and run the plain loop.

    >>> from rlcourse.examples import grid_world
    >>> handles(grid_world(3, 3)), handles(grid_world(3, 3).to_dense())
    (True, False)
    """
    return mdp.is_sparse


def compiled_kernels() -> Any:
    """The module of compiled kernels (:mod:`rlcourse._numba_sweeps`), or None.

    None without numba (install the ``fast`` extra) or with ``RLCOURSE_NUMBA=0``; then every
    sweep and product here is scipy's.  Looked up once, by :func:`rlcourse._fast.compiled`.
    """
    return compiled("_numba_sweeps")


def unsigned(index: np.ndarray) -> np.ndarray:
    """A CSR index array viewed as unsigned integers of the same size (no copy), so that no index is wrapped."""
    return index.view(np.uint32 if index.itemsize == 4 else np.uint64)


# ----------------------------------------------------------------------
# Sweeps of the Bellman optimality operator
# ----------------------------------------------------------------------


class _Sweeps:
    """``out = max_a (R + gamma P_cont v)`` of one sparse MDP, compiled or blocked, into buffers allocated once.

    :meth:`sweep` also writes the greedy actions (the lowest index among equal maxima,
    as ``np.argmax``) when asked, and returns the change ``max |out - v|``; a NaN in any
    state's action values makes the change NaN, as ``np.max`` of the whole would.
    """

    def __init__(self, mdp: Any) -> None:
        S, A = mdp.n_states, mdp.n_actions
        self.S, self.A, self.gamma = S, A, mdp.gamma
        P = mdp.P_cont
        kernels = compiled_kernels()
        self.compiled = None if kernels is None else kernels.sweep
        self.blocks: list[tuple] | None = None
        if self.compiled is not None:  # P_cont itself, in its row order; no copy
            self.args = (unsigned(P.indptr), unsigned(P.indices), P.data, np.ascontiguousarray(mdp.R).reshape(S * A))
            return
        # Bytes per state of what a block keeps in the cache (q) and streams through it (P's rows).
        per_state = 8 * A + 12 * P.nnz / S + 4 * A
        size = int(min(S, max(1, BLOCK_BYTES // per_state)))
        self.blocks = []
        for start in range(0, S, size):
            stop = min(start + size, S)
            rows = np.arange(start, stop)[None, :] * A + np.arange(A)[:, None]  # (A, n): action-major
            self.blocks.append((start, stop, P[rows.ravel()], mdp.R[start:stop].T.ravel()))
        self.change = np.empty(len(self.blocks))
        self.diff = np.empty(size)
        self.less, self.leading = np.empty(size, dtype=bool), np.empty(size, dtype=bool)
        self.count = np.empty(size, dtype=np.min_scalar_type(A))

    def sweep(self, v: np.ndarray, out: np.ndarray, policy: np.ndarray | None = None) -> float:
        """``out = max_a q`` with ``q = R + gamma P_cont v``; returns ``max |out - v|``.

        If ``policy`` is given, the greedy actions of ``q`` (lowest index among ties) are
        written into it too.
        """
        if self.compiled is not None:
            indptr, indices, data, b = self.args
            return float(self.compiled(indptr, indices, data, b, self.gamma, v, out, self.A, policy))
        if len(self.blocks) == 1:  # a small MDP: one block of all the states, no slices (a fifth of its sweep)
            _, _, M, b = self.blocks[0]
            return float(self._block(M, b, v, v, out, self.diff, policy))
        for i, (s0, s1, M, b) in enumerate(self.blocks):
            part = None if policy is None else policy[s0:s1]
            self.change[i] = self._block(M, b, v, v[s0:s1], out[s0:s1], self.diff[: s1 - s0], part)
        return float(np.maximum.reduce(self.change))  # a NaN in any block propagates

    def _block(self, M: Any, b, v, v_block, out, diff, policy: np.ndarray | None) -> float:
        """One block of states: ``out = max_a (b + gamma M v)`` (``M``'s rows action-major), its greedy actions
        into ``policy`` if given; returns ``max |out - v_block|``.  All but ``M`` are float arrays.

        ``np.maximum.reduce`` rather than ``np.max``, whose Python wrapper would add a microsecond per call.
        """
        q = M @ v  # the block's rows: each row's products summed in its order
        q *= self.gamma
        q += b
        q_a = q.reshape(self.A, out.size)
        np.maximum.reduce(q_a, axis=0, out=out)
        if policy is not None:
            self._first_max(q_a, out, policy)
        np.subtract(out, v_block, out=diff)
        np.abs(diff, out=diff)
        return np.maximum.reduce(diff)

    def _first_max(self, q_a: np.ndarray, best: np.ndarray, out: np.ndarray) -> None:
        """``out = argmax_a q_a[a]`` (the lowest index among ties), for the ``A`` rows ``q_a`` whose max is ``best``.

        The index of the first maximum is the number of leading actions below it, counted
        without branches: ``np.argmax`` over the short axis of ``q`` (one call per state),
        or a masked assignment per action, took 5 times as long, except on blocks of at most
        :data:`_ARGMAX_MAX_STATES` states (where a NaN in ``q_a`` may give another action).
        """
        n = best.size
        if n <= _ARGMAX_MAX_STATES:  # one call of np.argmax is faster here (measured: 3 against 11 us at 100 states)
            np.argmax(q_a, axis=0, out=out)
            return
        less, leading, count = self.less[:n], self.leading[:n], self.count[:n]
        np.less(q_a[0], best, out=leading)
        np.copyto(count, leading)
        for a in range(1, self.A - 1):
            np.less(q_a[a], best, out=less)
            np.logical_and(leading, less, out=leading)
            np.add(count, leading, out=count)
        np.copyto(out, count)


def _affine(M: Any, x: np.ndarray, gamma: float, b: np.ndarray) -> np.ndarray:
    """``b + gamma * (M @ x)`` as a new array: the backup of one policy, in the operations of the lecture's code.

    ``M`` is a CSR matrix (compiled when numba is there) or a 2-D array.
    """
    kernels = None if isinstance(M, np.ndarray) else compiled_kernels()
    if kernels is not None:
        out = np.empty(M.shape[0])
        kernels.affine(unsigned(M.indptr), unsigned(M.indices), M.data, b, gamma, x, out)
        return out
    y = M @ x
    y *= gamma
    y += b
    return y


def value_iteration(
    mdp: Any, v: np.ndarray, threshold: float, max_iter: int, progress: bool
) -> tuple[np.ndarray, np.ndarray, list[float]]:
    """The sweeps of :func:`rlcourse.dp.value_iteration` for a sparse MDP.

    Starts from ``v`` (overwritten) and returns ``(v_{k+1}, v_k, history)``: the last iterate,
    the one before it (whose backup produced it) and the change of every sweep.
    """
    sweeps = _Sweeps(mdp)
    v_new = np.empty_like(v)
    history = []
    for _ in progress_bar(range(max_iter), progress, "value iteration"):
        history.append(sweeps.sweep(v, v_new))  # v_new = max_a q(v); the change max |v_new - v|
        v, v_new = v_new, v
        if history[-1] <= threshold:
            break
    return v, v_new, history


def modified_policy_iteration(
    mdp: Any, v: np.ndarray, k: int, threshold: float, max_iter: int, progress: bool
) -> tuple[np.ndarray, np.ndarray, list[float]]:
    """The sweeps of :func:`rlcourse.dp.modified_policy_iteration` for a sparse MDP.

    Starts from ``v`` (overwritten) and returns ``(T v_n, v_n, history)``.  The ``k``
    evaluation sweeps of each greedy policy read only its rows of ``P`` (a ``1/A`` of them).
    """
    S = mdp.n_states
    sweeps = _Sweeps(mdp)
    T_v = np.empty(S)
    policy = np.empty(S, dtype=np.intp)
    history = []
    for n in progress_bar(range(1, max_iter + 1), progress, "modified policy iteration"):
        history.append(sweeps.sweep(v, T_v, policy if k else None))  # T v, and its greedy policy
        if history[-1] <= threshold or n == max_iter:
            break
        u = _policy_sweeps(mdp, policy, T_v, k) if k else T_v  # T_pi applied k times
        v, T_v = u, v
    return T_v, v, history


def _policy_sweeps(mdp: Any, policy: np.ndarray, u: np.ndarray, k: int) -> np.ndarray:
    """``k`` evaluation sweeps of ``policy`` from ``u`` (only read): ``u <- r_pi + gamma P_pi u``, on its rows of ``P`` only."""
    S, A = mdp.n_states, mdp.n_actions
    P = mdp.P_cont
    kernels = compiled_kernels()
    if kernels is not None:  # gathered and swept in one compiled call
        b = np.ascontiguousarray(mdp.R).reshape(S * A)
        return kernels.policy_sweeps(unsigned(P.indptr), unsigned(P.indices), P.data, b, mdp.gamma, A, policy, u, k)
    rows = np.arange(S) * A + policy
    r_pi = mdp.R.reshape(S * A)[rows]
    # _affine's operations (without its look for compiled kernels each time) on the policy's rows of P:
    # on a small MDP the whole product and a gather of those rows, faster than taking them out of P first
    # (measured: P[rows] took 81 us at 400 rows, as long as 20 products)
    P_pi = P if S * A <= _FULL_PRODUCT_MAX_ROWS else P[rows]
    for _ in range(k):
        u = P_pi @ u
        if P_pi is P:
            u = u[rows]
        u *= mdp.gamma
        u += r_pi
    return u


# ----------------------------------------------------------------------
# Linear solves of a policy's chain
# ----------------------------------------------------------------------


def solve_chain(
    P_pi: Any,
    r_pi: np.ndarray,
    gamma: float,
    solver: str = "auto",
    tol: float = 1e-10,
    v0: np.ndarray | None = None,
) -> np.ndarray:
    r"""Solve :math:`(I - \gamma P_\pi) v = r_\pi` for a sparse ``P_pi``, or iteratively for any.

    The solvers of :func:`rlcourse.dp.policy_evaluation_exact`:

    * ``"direct"``: SuperLU (:func:`scipy.sparse.linalg.spsolve`); a chain of at most
      300 states is densified and solved by :func:`numpy.linalg.solve`;
    * ``"iterative"`` (``gamma < 1``): :math:`v \leftarrow r_\pi + \gamma P_\pi v` from
      ``v0`` until the contraction bound guarantees a sup-norm error of at most ``tol``
      (the change is checked every :data:`_CHECK_EVERY` sweeps);
    * ``"krylov"``: restarted GMRES with a Jacobi preconditioner and a residual check in
      the sup norm (see :func:`_krylov`);
    * ``"auto"``: ``"direct"`` up to :data:`DIRECT_SOLVE_MAX_STATES` states, above it
      ``"iterative"`` for ``gamma < 1`` and ``"krylov"`` for ``gamma == 1``.

    Examples
    --------
    >>> import scipy.sparse
    >>> P_pi = scipy.sparse.csr_array([[0.0, 1.0], [0.0, 1.0]])   # both states go to state 1
    >>> solve_chain(P_pi, np.array([-1.0, 1.0]), 0.9).round(10).tolist()   # -1 + 0.9 * 10, 1 / 0.1
    [8.0, 10.0]
    >>> solve_chain(P_pi, np.array([-1.0, 1.0]), 0.9, "iterative", tol=1e-9).round(6).tolist()
    [8.0, 10.0]
    """
    S = r_pi.size
    if solver == "auto":
        if S <= DIRECT_SOLVE_MAX_STATES:
            solver = "direct"
        else:
            solver = "iterative" if gamma < 1 else "krylov"
    if solver == "iterative":
        return _iterate_chain(P_pi, r_pi, gamma, tol, v0)
    if solver == "krylov":
        return _krylov(P_pi, r_pi, gamma, tol, v0)
    if S <= _DENSE_SOLVE_MAX_STATES:
        return np.linalg.solve(np.eye(S) - gamma * P_pi.toarray(), r_pi)
    import scipy.sparse
    from scipy.sparse.linalg import spsolve

    # SuperLU with a minimum-degree ordering of A + A^T: I - gamma P_pi has the (near-symmetric)
    # pattern of the state graph, and on grid worlds this ordering factorises 1.5 times faster
    # than the default COLAMD.
    matrix = (scipy.sparse.eye_array(S, format="csr") - gamma * P_pi).tocsr()
    return np.asarray(spsolve(matrix, r_pi, permc_spec="MMD_AT_PLUS_A"), dtype=np.float64).reshape(S)


def _iterate_chain(P_pi: Any, r_pi: np.ndarray, gamma: float, tol: float, v0: np.ndarray | None) -> np.ndarray:
    """``v <- r_pi + gamma P_pi v`` from ``v0`` until the contraction bound gives an error <= ``tol``.

    The change ``||v_{k+1} - v_k||`` is checked every :data:`_CHECK_EVERY` sweeps (the bound
    holds at any sweep where it is met; at most that many sweeps more are done).
    """
    threshold = np.inf if gamma == 0 else tol * (1 - gamma) / gamma
    v = np.zeros(r_pi.size) if v0 is None else np.array(v0, dtype=np.float64)
    diff = np.empty_like(v)
    # Enough sweeps for the bound from any start within 1e6 of the answer.
    max_sweeps = int(np.ceil(np.log(1e6 / threshold) / -np.log(gamma))) + 10 if 0 < gamma < 1 else 1
    change = np.inf
    for k in range(1, max_sweeps + 1):
        v_new = _affine(P_pi, v, gamma, r_pi)
        if k % _CHECK_EVERY == 0 or k == max_sweeps or gamma == 0:
            np.subtract(v_new, v, out=diff)
            change = float(np.abs(diff, out=diff).max())
        v = v_new
        if change <= threshold:
            return v
    warnings.warn(
        f"iterative policy evaluation did not reach the tolerance in {max_sweeps} sweeps "
        f"(last change {change:.3g}, needed <= {threshold:.3g})",
        ConvergenceWarning,
        stacklevel=4,
    )
    return v


def _krylov(P_pi: Any, r_pi: np.ndarray, gamma: float, tol: float, v0: np.ndarray | None) -> np.ndarray:
    """GMRES for ``(I - gamma P_pi) v = r_pi`` with a sup-norm error bound of ``tol``.

    The error of ``v`` is at most ``||rho||_inf / (1 - gamma)``, ``rho`` the residual,
    because ``(I - gamma P_pi)^{-1} = sum_t gamma^t P_pi^t`` has sup norm ``1 / (1 - gamma)``
    (``P_pi`` has rows summing to at most 1).  GMRES stops on the 2-norm of the residual,
    which is at least its sup norm; it is asked for ``0.5 * tol * (1 - gamma) * sqrt(S)``
    (the sup-norm target spread over all states, a level rounding can reach), then the
    residual is checked in the sup norm and the correction equation solved again with a ten
    times smaller target until the bound holds.  For ``gamma == 1`` the bound is replaced by
    ``||rho|| <= tol``, which does not bound the error in general.

    GMRES rather than BiCGSTAB: on grid-world policies (nearly a shift along the policy's
    direction, a strongly non-normal matrix) scipy's BiCGSTAB was seen to break down and
    return garbage with ``info == 0``, while GMRES's residual cannot grow.
    """
    from scipy.sparse.linalg import LinearOperator, gmres

    S = r_pi.size
    target = tol * (1.0 - gamma) if gamma < 1 else tol
    diag = 1.0 - gamma * (P_pi.diagonal() if not isinstance(P_pi, np.ndarray) else np.diag(P_pi))
    inv_diag = 1.0 / diag

    def apply(x: np.ndarray) -> np.ndarray:  # (I - gamma P_pi) x
        y = np.asarray(P_pi @ x).reshape(S)
        y *= -gamma
        y += x
        return y

    A_op = LinearOperator((S, S), matvec=apply, dtype=np.float64)
    M_op = LinearOperator((S, S), matvec=lambda x: inv_diag * x.reshape(S), dtype=np.float64)
    v = np.zeros(S) if v0 is None else np.array(v0, dtype=np.float64)
    atol = 0.5 * target * np.sqrt(S)
    for _ in range(_KRYLOV_ROUNDS):
        rho = r_pi - apply(v)
        if float(np.abs(rho).max()) <= target:
            return v
        delta, _info = gmres(A_op, rho, rtol=0.0, atol=atol, restart=20, maxiter=500, M=M_op)
        v += delta
        atol /= 10.0
    bound = float(np.abs(r_pi - apply(v)).max())
    if bound > target:
        warnings.warn(
            f"the Krylov solve of the policy's values did not reach the tolerance: residual "
            f"{bound:.3g} > {target:.3g}; use solver='direct' or a larger tol",
            ConvergenceWarning,
            stacklevel=4,
        )
    return v


# ----------------------------------------------------------------------
# Graph searches on the support of a sparse P
# ----------------------------------------------------------------------


def reaches(P_pi: Any, targets: np.ndarray) -> np.ndarray:
    """States from which some target is reachable on the support of the sparse ``P_pi``.

    One breadth-first search on the reversed graph from an extra node linked to every
    target, so linear in the number of nonzeros.

    Examples
    --------
    >>> import scipy.sparse
    >>> P_pi = scipy.sparse.csr_array([[0.0, 1.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    >>> reaches(P_pi, np.array([False, True, False])).tolist()   # 0 -> 1; 2 loops for ever
    [True, True, False]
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


def terminal_distances(mdp: Any) -> tuple[np.ndarray, np.ndarray]:
    """For a sparse MDP: ``d[s]``, the fewest steps to a terminal state, and ``closer[s, a]``.

    A step ``s -> s'`` counts when some action moves there with positive probability;
    ``closer[s, a]`` is whether action ``a`` can move from ``s`` to a state with smaller
    ``d``.  One breadth-first search (``d`` is ``inf`` where no terminal state is reachable).
    :func:`rlcourse.dp.proper_policy` computes the same for a dense MDP.
    """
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
    closer = np.zeros(S * A, dtype=bool)
    nearer = support & (d[P.indices] < d[entry_row // A])
    closer[entry_row[nearer]] = True
    return d, closer.reshape(S, A)
