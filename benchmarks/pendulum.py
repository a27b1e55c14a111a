"""Building and solving the discretised pendulum: sparse transitions against the dense array.

:func:`rlcourse.envs.pendulum.discretised_mdp` turns the pendulum on an
``n x n`` grid of ``(theta, omega)`` cells into a finite MDP with three
controls, and :func:`rlcourse.dp.value_iteration` solves it (discount
0.99, the course's project; default tolerance).  Every row ``P[s, a, :]``
of the barycentric model has at most four nonzeros, so the package stores
``P`` as a sparse ``(S * A, S)`` matrix by default (``sparse=True``).

The baseline is the same model built with ``sparse=False``, a dense
``(S, A, S)`` array of ``8 S^2 A`` bytes, and solved by the same
``value_iteration``, at the same grid size in the same run.  Dense grids
whose ``P`` would need more than 1 GB are skipped (a 100 x 100 grid needs
2.4 GB).  Each row reports the build time, the value-iteration time and
its number of sweeps, and the largest difference between the values of the
two forms (they solve the same equations, so it is at the level of the
stopping tolerance).  Sparse timings are the best of three repeats, dense
ones a single run (one dense solve of the 50 x 50 grid takes tens of
seconds).

Run with ``python -m benchmarks.pendulum`` (one to two minutes, nearly all
of it the dense baselines) on a quiet machine: the numbers are wall-clock
times.
"""

from __future__ import annotations

import time

import numpy as np

from rlcourse.dp import value_iteration
from rlcourse.envs.pendulum import CONTROLS, discretised_mdp

GAMMA = 0.99
SIZES = (20, 35, 50, 100, 200)
DENSE_LIMIT_BYTES = 1e9


def build_and_solve(n: int, sparse: bool) -> tuple[float, float, int, np.ndarray, int]:
    """Seconds to build and to solve the ``n x n`` model, sweeps, values, and bytes of ``P``."""
    start = time.perf_counter()
    mdp = discretised_mdp(n, n, gamma=GAMMA, sparse=sparse)
    built = time.perf_counter()
    result = value_iteration(mdp)
    solved = time.perf_counter()
    P = mdp.P
    size = P.nbytes if isinstance(P, np.ndarray) else P.data.nbytes + P.indices.nbytes + P.indptr.nbytes
    return built - start, solved - built, result.iterations, result.v, size


def best_of(n: int, sparse: bool, repeats: int) -> tuple[float, float, int, np.ndarray, int]:
    runs = [build_and_solve(n, sparse) for _ in range(repeats)]
    return min(r[0] for r in runs), min(r[1] for r in runs), *runs[0][2:]


def dense_bytes(n: int) -> float:
    S = n * n
    return 8.0 * S * S * len(CONTROLS)


def megabytes(size: float) -> str:
    return f"{size / 1e9:6.1f} GB" if size >= 1e9 else f"{size / 1e6:6.1f} MB"


def main() -> None:
    print(f"discretised pendulum, {len(CONTROLS)} controls, gamma = {GAMMA}; value_iteration with its default tol")
    header = (
        f"  {'grid':>9}  {'S':>6}  {'P form':<7}  {'P size':>9}  {'build [s]':>9}  {'VI [s]':>8}  "
        f"{'sweeps':>6}  {'total [s]':>9}  {'vs dense':>8}  {'max |v_sparse - v_dense|':>24}"
    )
    print(header)
    for n in SIZES:
        S = n * n
        build, solve, sweeps, v_sparse, size = best_of(n, sparse=True, repeats=3)
        grid = f"{n} x {n}"
        if dense_bytes(n) > DENSE_LIMIT_BYTES:
            print(f"  {grid:>9}  {S:>6}  {'dense':<7}  {megabytes(dense_bytes(n)):>9}  skipped (over 1 GB)")
        else:
            d_build, d_solve, d_sweeps, v_dense, d_size = build_and_solve(n, sparse=False)
            dense_total = d_build + d_solve
            print(
                f"  {grid:>9}  {S:>6}  {'dense':<7}  {megabytes(d_size):>9}  {d_build:>9.3f}  {d_solve:>8.3f}  "
                f"{d_sweeps:>6}  {dense_total:>9.3f}  {'1x':>8}  {'(baseline)':>24}"
            )
        if dense_bytes(n) > DENSE_LIMIT_BYTES:
            speedup, diff = "", ""
        else:
            speedup = f"{dense_total / (build + solve):.0f}x"
            diff = f"{np.max(np.abs(v_sparse - v_dense)):.1e}"
        print(
            f"  {'':>9}  {S:>6}  {'sparse':<7}  {megabytes(size):>9}  {build:>9.3f}  {solve:>8.3f}  "
            f"{sweeps:>6}  {build + solve:>9.3f}  {speedup:>8}  {diff:>24}",
            flush=True,
        )


if __name__ == "__main__":
    main()
