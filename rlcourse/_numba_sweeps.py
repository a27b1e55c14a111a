"""The compiled Bellman optimality sweep (numba); imported by :mod:`rlcourse._kernels` on first use only.

:func:`sweep` takes a CSR matrix of shape ``(S * A, S)`` (row ``s * A +
a``; index arrays as unsigned integers, so that no index is wrapped), the
constants ``b`` of shape ``(S, A)`` and ``v`` and ``out`` of size ``S``.
It writes ``out[s] = max_a (b[s, a] + sum_k data[k] v[indices[k]])`` over
the state's rows, the first action attaining the max into ``policy`` (of
size ``S``, or None: numba compiles the two cases separately, and the
sweep without the argmax is 8 % faster), and returns ``max_s |out[s] - v[s]|``.  A
NaN among a state's row values makes its value NaN and the returned change
NaN (checked once per state, through the sum of its row values, which is
NaN then; also if the values overflow to both infinities, which finite
values cannot).

Each row's sum starts from ``b`` and adds the products in the row's order,
one rounding each, as scipy's ``csr_matvec`` does: no ``fastmath``, so no
reassociation and no fused multiply-add, and the values are the same bits
as :mod:`rlcourse.dp`'s scipy sweep.  Choices measured at 10^6 states
(1000 x 1000 grid world, ms per sweep, best of 12, same process): the max
over actions as a select, not a branch on the best action (which
mispredicts on rough values: 29 against 19); rows of three entries as
straight-line code (3 successors per row is the common case); NaN checked
per state, not per row (17.5 against 18.8).  The row code is written out
in place: a helper with numba's ``inline="always"`` made the loop eight
times slower.
"""

from __future__ import annotations

import numba
import numpy as np

ONE = np.uint64(1)
TWO = np.uint64(2)


@numba.njit(cache=True, nogil=True, boundscheck=False)
def sweep(indptr, indices, data, b, v, out, policy):  # pragma: no cover - compiled; tested through rlcourse.dp
    n_actions = b.shape[1]
    change = 0.0
    nan = False
    k = np.uint64(indptr[0])
    r = np.uint64(0)
    for s in range(out.size):
        best = -np.inf
        best_a = 0
        total = 0.0  # NaN if any of the state's row values is
        for a in range(n_actions):
            end = np.uint64(indptr[r + ONE])
            acc = b[s, a]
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
