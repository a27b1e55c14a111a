"""The compiled kernels of sparse MDPs (numba, the ``fast`` extra); imported by :mod:`rlcourse.dp_large` on first use only.

:func:`sweep` takes a CSR matrix of shape ``(S * A, S)`` (row ``s * A +
a``; index arrays as unsigned integers, so that no index is wrapped), the
constants ``b`` of size ``S * A`` (row order), ``gamma``, ``v`` and ``out``
of size ``S`` and the number of actions.  It writes ``out[s] = max_a
(b[s A + a] + gamma * sum_k data[k] v[indices[k]])`` over the state's rows,
the first action attaining the max into ``policy`` (of size ``S``, or None:
numba compiles the two cases separately, and the sweep without the argmax
is 8 % faster), and returns ``max_s |out[s] - v[s]|``.  A NaN among a
state's row values makes its value NaN and the returned change NaN (checked
once per state, through the sum of its row values, which is NaN then; also
if the values overflow to both infinities, which finite values cannot).
:func:`affine` is the same product for one policy, ``out = b + gamma * (M @ x)``.

Each row's sum starts from zero and adds the products in the row's order,
one rounding each, as scipy's CSR product does; then the sum is multiplied
by ``gamma`` and ``b`` added: no ``fastmath``, so no reassociation and no
fused multiply-add, and the values are the same bits as
:func:`rlcourse.dp.bellman_backup` on the same MDP.  Choices measured at 10^6 states
(1000 x 1000 grid world, ms per sweep, best of 12 in one process, against
the previous choice in the same process):

* the max over actions as a select, not a branch on the best action, which
  mispredicts on rough values (19 against 29);
* rows of three entries as straight-line code (3 successors per row is the
  common case); NaN checked per state, not per row (17.5 against 18.8);
* software prefetch (:func:`prefetch`, LLVM's ``llvm.prefetch``) of every
  array the sweep streams through, a few KiB ahead: 11 to 12 against 16
  to 17.  The hardware prefetchers stop at every 4 KiB page, and the sweep
  streams through seven arrays at once.

The row code is written out in place: a helper with numba's
``inline="always"`` made the loop eight times slower.
"""

from __future__ import annotations

import numba
import numpy as np
from llvmlite import ir
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic

ONE = np.uint64(1)
TWO = np.uint64(2)

#: How far ahead the sweep prefetches, in elements of each array: 4 KiB of ``data``, 2 KiB of
#: ``indices`` and of ``b``, 1 KiB of ``indptr``, ``v`` and ``out``.  Measured from 256 to 1024
#: elements for ``data``: within 2 % of each other.
AHEAD_ENTRIES = np.uint64(512)
AHEAD_ROWS = np.uint64(256)
AHEAD_STATES = 128


@intrinsic
def prefetch(typingctx, array, index):
    """Ask the CPU to bring ``array[index]`` into its caches (a hint: never faults, even past the end)."""
    sig = types.void(array, index)

    def codegen(context, builder, signature, args):
        array_type = signature.args[0]
        ary = context.make_array(array_type)(context, builder, args[0])
        # The address only: nothing is read, so an index past the end is harmless.
        ptr = builder.gep(ary.data, [args[1]])
        i8p, i32 = ir.IntType(8).as_pointer(), ir.IntType(32)
        fn = cgutils.get_or_insert_function(
            builder.module, ir.FunctionType(ir.VoidType(), [i8p, i32, i32, i32]), "llvm.prefetch.p0"
        )
        builder.call(fn, [builder.bitcast(ptr, i8p), i32(0), i32(3), i32(1)])  # read, keep, data
        return context.get_dummy_value()

    return sig, codegen


@numba.njit(cache=True, nogil=True, boundscheck=False)
def sweep(indptr, indices, data, b, gamma, v, out, n_actions, policy):  # pragma: no cover - compiled
    change = 0.0
    nan = False
    k = np.uint64(indptr[0])
    r = np.uint64(0)
    for s in range(out.size):
        prefetch(data, k + AHEAD_ENTRIES)
        prefetch(data, k + AHEAD_ENTRIES + np.uint64(8))  # a state reads about 12 entries: 1.5 lines
        prefetch(indices, k + AHEAD_ENTRIES)
        prefetch(indptr, r + AHEAD_ROWS)
        prefetch(b, r + AHEAD_ROWS)
        prefetch(v, s + AHEAD_STATES)
        prefetch(out, s + AHEAD_STATES)
        best = -np.inf
        best_a = 0
        total = 0.0  # NaN if any of the state's row values is
        for a in range(n_actions):
            end = np.uint64(indptr[r + ONE])
            acc = 0.0
            n = end - k
            if n == 3:
                acc += data[k] * v[np.uint64(indices[k])]
                acc += data[k + ONE] * v[np.uint64(indices[k + ONE])]
                acc += data[k + TWO] * v[np.uint64(indices[k + TWO])]
            else:
                while k < end:
                    acc += data[k] * v[np.uint64(indices[k])]
                    k += ONE
            k = end
            acc = b[r] + gamma * acc
            r += ONE
            better = acc > best
            if policy is not None:  # resolved when compiled: one machine code each with and without
                best_a = a if better else best_a
            best = acc if better else best
            total += acc
        if total != total:
            best = np.nan
            nan = True
        out[s] = best
        if policy is not None:
            policy[s] = best_a
        d = abs(best - v[s])
        change = d if d > change else change
    return np.nan if nan else change


@numba.njit(cache=True, nogil=True, boundscheck=False)
def affine(indptr, indices, data, b, gamma, x, out):  # pragma: no cover - compiled; tested through rlcourse.dp
    """``out = b + gamma * (M @ x)`` for the CSR matrix ``M`` (the backup of one policy), prefetching as :func:`sweep`."""
    k = np.uint64(indptr[0])
    for i in range(out.size):
        prefetch(data, k + AHEAD_ENTRIES)
        prefetch(indices, k + AHEAD_ENTRIES)
        prefetch(indptr, i + AHEAD_STATES)
        prefetch(b, i + AHEAD_STATES)
        prefetch(out, i + AHEAD_STATES)
        end = np.uint64(indptr[i + 1])
        acc = 0.0
        while k < end:
            acc += data[k] * x[np.uint64(indices[k])]
            k += ONE
        out[i] = b[i] + gamma * acc


@numba.njit(cache=True, nogil=True, boundscheck=False)
def policy_sweeps(indptr, indices, data, b, gamma, n_actions, policy, u, k):  # pragma: no cover - compiled
    """``k`` backups of one policy from ``u``: ``u <- b_pi + gamma * (P_pi @ u)``, returned as a new array.

    ``P_pi`` and ``b_pi`` are the rows ``s * n_actions + policy[s]`` of the CSR matrix and of ``b``,
    gathered once into contiguous arrays (a ``1/n_actions`` of the matrix), so that each of the
    ``k`` sweeps streams through them as :func:`affine` does; ``u`` is only read.  One call per
    improvement of modified policy iteration, where scipy's row indexing and a call per sweep
    cost as much as the sweeps on small MDPs.
    """
    S = policy.size
    rows = np.empty(S, dtype=np.uint64)
    ptr = np.empty(S + 1, dtype=np.uint64)
    ptr[0] = 0
    for s in range(S):
        r = np.uint64(s) * np.uint64(n_actions) + np.uint64(policy[s])
        rows[s] = r
        ptr[s + 1] = ptr[s] + (np.uint64(indptr[r + ONE]) - np.uint64(indptr[r]))
    P_indices = np.empty(ptr[S], dtype=indices.dtype)
    P_data = np.empty(ptr[S])
    b_pi = np.empty(S)
    for s in range(S):
        r = rows[s]
        k0 = np.uint64(indptr[r])
        o = ptr[s]
        j = np.uint64(0)
        while o + j < ptr[s + ONE]:
            P_indices[o + j] = indices[k0 + j]
            P_data[o + j] = data[k0 + j]
            j += ONE
        b_pi[s] = b[r]
    x, y = np.empty(S), np.empty(S)
    affine(ptr, P_indices, P_data, b_pi, gamma, u, x)
    for _ in range(k - 1):
        affine(ptr, P_indices, P_data, b_pi, gamma, x, y)
        x, y = y, x
    return x
