"""A compiled Bellman optimality sweep for large sparse MDPs (numba), loaded on first use.

Why it exists: with scipy, a sweep of a sparse MDP is a CSR product into
the action values ``q``, then numpy's max over actions and the change
``max |v_new - v|``: several passes and calls, and scipy's product alone
took 2.4 to 2.7 times the time of reading ``P`` once at copy bandwidth
(1000 x 1000 grid world, 10^6 states), the whole sweep 3.5 times.  The
compiled sweep (:mod:`rlcourse._numba_sweeps`) is one loop over the
states that does all of it and never stores ``q``, with the same
floating-point operations in the same order, so the same values to the
bit, and prefetches what it streams through: 12 to 14 ms per sweep at
10^6 states against 22 to 32 for the scipy sweep, 2.0 to 2.2 times the
bandwidth bound (``benchmarks/solvers.py``).

``numba`` is imported only when a large sparse MDP is first solved (about
half a second) and the sweep is compiled then (about a second, cached on
disk by numba after the first run).  Without numba, or with the
environment variable ``RLCOURSE_NUMBA=0``, :func:`bellman_sweep` returns
None and :mod:`rlcourse.dp` uses its scipy sweep instead.
"""

from __future__ import annotations

import os
from typing import Any

import numpy as np

_sweep: Any = "not loaded"


def bellman_sweep():
    """The compiled ``sweep(indptr, indices, data, b, v, out, n_actions, policy) -> change``, or None.

    See :mod:`rlcourse._numba_sweeps`.
    """
    global _sweep
    if isinstance(_sweep, str):
        _sweep = None
        if os.environ.get("RLCOURSE_NUMBA", "1") != "0":
            try:
                from rlcourse._numba_sweeps import sweep
            except ImportError:  # rlcourse depends on numba; an install without it still solves, with scipy
                pass
            else:
                _sweep = sweep
    return _sweep


def unsigned(index: np.ndarray) -> np.ndarray:
    """A CSR index array viewed as unsigned integers of the same size (no copy), so that no index is wrapped."""
    return index.view(np.uint32 if index.itemsize == 4 else np.uint64)
