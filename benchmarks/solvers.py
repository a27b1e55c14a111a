"""Value, policy and modified policy iteration: rlcourse against QuantEcon and pymdptoolbox, and the bandwidth bound.

Problems: noisy grid worlds (:func:`rlcourse.examples.grid_world`, the 4x3
world's rules, +1 and -1 exits in the top-right corner, living reward
-0.04, noise 0.2) with 10^2, 10^4 and 10^6 states, and FrozenLake 8x8
(slippery, via :meth:`TabularMDP.from_gymnasium`); 4 actions, gamma = 0.99
everywhere.  Every solver gets the same problem:

* rlcourse: the sparse ``(S * A, S)`` CSR form (and, for the small
  problems, the dense form too), which :mod:`rlcourse.dp` hands over to
  :mod:`rlcourse.dp_large`.  With numba (the ``fast`` extra) its sweeps are
  one compiled loop (:mod:`rlcourse._numba_sweeps`); rows ``rlcourse-scipy``
  time the same solve with ``RLCOURSE_NUMBA=0``, the blocked scipy sweep
  rlcourse has without numba (same values, to the bit).
* QuantEcon ``DiscreteDP`` in its sparse state-action-pair form
  (``s_indices``, ``a_indices``, ``R`` of shape ``(L,)``, ``Q`` a CSR
  matrix of shape ``(L, S + 1)``): the rows ``s * A + a`` of rlcourse's
  ``P``, except that terminal states move to one extra absorbing state with
  a single action and reward 0 (``DiscreteDP`` demands stochastic rows).
  The values on the original states are the same as with rlcourse's
  convention (a terminal state pays its reward once).
* pymdptoolbox: one scipy CSR matrix per action, with the same extra
  absorbing state (its input check demands stochastic rows too).

Stopping rules, set so that every value iteration stops under the same
guarantee, ``||v - v*||_inf <= tol`` with ``tol = 1e-6``, starting from
``v = 0``:

* rlcourse stops when ``||v_{k+1} - v_k|| <= tol (1 - gamma) / gamma``.
* QuantEcon stops when ``||v_{k+1} - v_k|| < epsilon (1 - beta) / (2 beta)``
  (which guarantees ``epsilon / 2``), so it gets ``epsilon = 2 tol`` and
  ``v_init = 0``.
* pymdptoolbox's ``ValueIteration`` stops on the *span* of the change
  (a different guarantee: an epsilon-optimal policy, not epsilon-accurate
  values) and before that computes an iteration bound with a Python loop
  over the states that extracts a column of every ``P[a]`` (hours at 10^6
  states).  The benchmark therefore runs a subclass whose ``run`` is
  pymdptoolbox's own loop (its ``_bellmanOperator``, unchanged) with the
  sup-norm rule and threshold above, and skips the bound; and it skips
  pymdptoolbox's input check, which compares the sparse matrices with 0
  (``P >= 0``), densifying them (it would need terabytes at 10^6 states;
  the problems are validated by rlcourse anyway).  These patches live in
  this file only.

Policy iteration runs to a policy that no longer changes in all three,
starting from the greedy policy of ``R`` (rlcourse's default for
``gamma < 1``; QuantEcon's from ``v_init = 0``; pymdptoolbox's default).
pymdptoolbox evaluates each policy with a dense ``S x S`` matrix (800 MB at
10^4 states, 8 TB at 10^6), so it is not run at 10^6 states.  QuantEcon's
stops only when the greedy policy repeats exactly; on the grid worlds
hundreds of states keep flipping among actions tied to rounding, so it
never stops; it is then timed again for rlcourse's number of rounds
(row ``quantecon[Nr]``).  At 10^6 states a full policy iteration takes
hundreds of rounds in every package (over an hour), so there all of them
are timed on their first ``LARGE_PI_ROUNDS`` rounds (rows ``pi*``).

Modified policy iteration (rows ``mpi``) does ``MPI_K = 20`` evaluation
sweeps of the greedy policy per improvement in both packages that have it,
starting from ``v = 0``, under the same guarantee ``||v - v*||_inf <= tol``:
rlcourse's ``modified_policy_iteration(k=20, tol)`` stops when
``||T v - v|| <= tol (1 - gamma) / gamma`` and returns ``T v``; QuantEcon's
``DiscreteDP.modified_policy_iteration(k=20, epsilon=2 tol)`` stops when
``span(T v - v) < epsilon (1 - beta) / beta`` and returns ``T v`` shifted by
the midrange of ``T v - v`` times ``beta / (1 - beta)``, which it documents
(and the MacQueen bounds give) as within ``epsilon / 2``.  pymdptoolbox's
``PolicyIterationModified`` has no fixed ``k`` (it evaluates each policy
to a tolerance) and a span rule without a bound on the values, so it is
not run.

Each measurement runs in its own process (so that its peak RSS is its own
and a hopeless one can be stopped at the time budget), twice, interleaved
with the other packages' (so that a change of the machine's load hits all
of them alike), single-threaded
(``OPENBLAS_NUM_THREADS=1`` etc.: the machine has 2 cores shared with other
people, and none of the peers' solvers is multi-threaded), repeated and the
best time kept.  Only the solve is timed, not building the problem (nor
the numba compilation of QuantEcon's functions and of rlcourse's sweep,
done on a tiny problem first).

The bandwidth bound is the time to read ``P`` once per sweep at the memory
bandwidth measured by a large ``numpy.copyto`` (512 MiB into an array whose
pages are already mapped, counted as bytes read plus bytes written, the
STREAM convention; best of 5, measured before the first problem and again
before each problem, and every bound uses the best figure measured so far,
so a slow moment of the machine cannot loosen it):
``sweeps * bytes(P_cont) / bandwidth`` for value iteration (``bytes`` = CSR
data, column indices and row pointers: what rlcourse's sweep reads of
``P``; it also reads ``R`` and ``v``, which the bound leaves out),
``rounds * (bytes(P_cont) + bytes(P_pi)) / bandwidth`` for policy iteration,
a loose lower bound (each round reads ``P`` for the improvement and
``P_pi`` at least once for the evaluation), and ``(n * bytes(P_cont) +
(n - 1) * k * bytes(P_pi)) / bandwidth`` for ``n`` improvements of modified
policy iteration, with ``bytes(P_pi) = bytes(P_cont) / A``.  For context the
header also prints how fast one core merely *reads* a large array
(``np.dot`` of two 256 MiB arrays): on the course's 2-core machines that is
about 14 GB/s against a copy figure of 22 to 25 GB/s, so merely reading
``P`` takes one core 1.6 to 1.8 times the bound, and numpy merely summing
everything a sweep reads (``P``, ``R``, ``v``: 208 MB at 10^6 states)
2.2 to 2.5 times: rlcourse's compiled sweep gets below that by
prefetching (1.8 times the bound at 10^6 states, 11.7 ms per sweep; the
blocked scipy sweep 3.7 times).  The same code in a new process varies by
up to 20 % per sweep on these shared machines, which is why every figure
is the best of two processes.

Run with ``python -m benchmarks.solvers`` (about 25 minutes, most of it in
the 10^6-state problem and in the peers' hopeless policy iterations, cut at
the time budget); ``--quick`` leaves out the 10^6-state grid.
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import resource  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
import warnings  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

GAMMA = 0.99
TOL = 1e-6
BUDGET_SECONDS = 120.0  # per process (all its repeats); past it the process is stopped
REPEAT_SECONDS = 20.0  # a process stops repeating once this much has been spent
LARGE_PI_ROUNDS = 3  # policy iteration rounds timed at 10^6 states
MPI_K = 20  # evaluation sweeps per improvement in modified policy iteration (QuantEcon's default)
METHODS = ("vi", "pi", "mpi")

PROBLEMS = {
    "grid 10x10": ("grid", 10),
    "grid 100x100": ("grid", 100),
    "grid 1000x1000": ("grid", 1000),
    "FrozenLake 8x8": ("frozenlake", 8),
}
PEERS = ("quantecon", "pymdptoolbox")


# ----------------------------------------------------------------------
# Problems in each package's form
# ----------------------------------------------------------------------


def build_mdp(kind: str, size: int):
    from rlcourse.examples import grid_world
    from rlcourse.mdp import TabularMDP

    if kind == "grid":
        return grid_world(size, size, gamma=GAMMA)
    import gymnasium as gym

    return TabularMDP.from_gymnasium(gym.make("FrozenLake-v1", map_name=f"{size}x{size}"), gamma=GAMMA).to_sparse()


def quantecon_problem(mdp):
    """The state-action-pair form: rows s * A + a of P_cont, then one absorbing state S with one action."""
    import scipy.sparse
    from quantecon.markov import DiscreteDP

    S, A = mdp.n_states, mdp.n_actions
    s_indices = np.append(np.repeat(np.arange(S), A), S)
    a_indices = np.append(np.tile(np.arange(A), S), 0)
    P = mdp.P_cont.tocoo()
    done_rows = (np.flatnonzero(mdp.terminal)[:, None] * A + np.arange(A)).ravel()
    rows = np.concatenate([P.row, done_rows, [S * A]])
    cols = np.concatenate([P.col, np.full(done_rows.size + 1, S)])
    vals = np.concatenate([P.data, np.ones(done_rows.size + 1)])
    Q = scipy.sparse.csr_matrix((vals, (rows, cols)), shape=(S * A + 1, S + 1))
    return DiscreteDP(np.append(mdp.R.ravel(), 0.0), Q, mdp.gamma, s_indices, a_indices)


def pymdptoolbox_problem(mdp):
    """Per-action CSR matrices with one absorbing state S after the terminal states."""
    import scipy.sparse

    S, A = mdp.n_states, mdp.n_actions
    P = mdp.P_cont.tocoo()
    s, a = np.divmod(P.row, A)
    done = np.flatnonzero(mdp.terminal)
    matrices = []
    for action in range(A):
        keep = a == action
        rows = np.concatenate([s[keep], done, [S]])
        cols = np.concatenate([P.col[keep], np.full(done.size + 1, S)])
        vals = np.concatenate([P.data[keep], np.ones(done.size + 1)])
        matrices.append(scipy.sparse.csr_matrix((vals, (rows, cols)), shape=(S + 1, S + 1)))
    R = np.vstack([mdp.R, np.zeros((1, A))])
    return matrices, R


def _patched_mdptoolbox():
    """pymdptoolbox with the two patches described in the module docstring."""
    import mdptoolbox.mdp as mdp_module
    import mdptoolbox.util as util

    util.check = lambda P, R: None  # densifies sparse input (P >= 0); the problem is valid

    class SupNormValueIteration(mdp_module.ValueIteration):
        """pymdptoolbox's value iteration with the sup-norm rule and no iteration bound."""

        def __init__(self, transitions, reward, discount, tol, max_iter):
            mdp_module.MDP.__init__(self, transitions, reward, discount, None, max_iter)
            self.V = np.zeros(self.S)
            self.thresh = tol * (1 - self.discount) / self.discount

        def run(self):
            self.time = time.time()
            while True:
                self.iter += 1
                Vprev = self.V.copy()
                self.policy, self.V = self._bellmanOperator()
                if np.abs(self.V - Vprev).max() <= self.thresh or self.iter == self.max_iter:
                    break
            self.time = time.time() - self.time

    return mdp_module, SupNormValueIteration


# ----------------------------------------------------------------------
# One measurement (runs in a child process)
# ----------------------------------------------------------------------


def worker(spec: dict) -> dict:
    kind, size = PROBLEMS[spec["problem"]]
    package, method, repeat = spec["package"], spec["method"], spec["repeat"]
    rounds = spec.get("rounds")  # policy iteration: stop after this many rounds (None: until it converges)
    mdp = build_mdp(kind, size)
    S = mdp.n_states

    if package.startswith("rlcourse"):
        if package == "rlcourse-scipy":
            os.environ["RLCOURSE_NUMBA"] = "0"  # the blocked scipy sweep instead of the compiled one
        from rlcourse import dp_large
        from rlcourse.dp import modified_policy_iteration, policy_iteration, value_iteration

        if package == "rlcourse-dense":
            mdp = mdp.to_dense()
        if package == "rlcourse" and dp_large.compiled_kernels() is not None:
            # Compile (or load from numba's disk cache) the kernels of sparse MDPs before timing,
            # with and without greedy actions, as QuantEcon's numba functions are below.
            tiny = build_mdp("grid", 3)
            value_iteration(tiny, tol=1e-3)
            modified_policy_iteration(tiny, k=2, tol=1e-3)

        def solve():
            if method == "vi":
                r = value_iteration(mdp, tol=TOL, max_iter=1_000_000)
            elif method == "mpi":
                r = modified_policy_iteration(mdp, k=MPI_K, tol=TOL, max_iter=1_000_000)
            else:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore" if rounds else "error")
                    r = policy_iteration(mdp, max_iter=rounds or 100_000)
            assert r.converged or rounds
            return np.asarray(r.v), r.iterations

    elif package == "quantecon":
        ddp = quantecon_problem(mdp)
        warm = quantecon_problem(build_mdp("grid", 3))  # compile its numba functions before timing
        warm.value_iteration(v_init=np.zeros(warm.num_states), epsilon=1e-3, max_iter=100)
        warm.policy_iteration(v_init=np.zeros(warm.num_states), max_iter=100)
        warm.modified_policy_iteration(v_init=np.zeros(warm.num_states), epsilon=1e-3, max_iter=100, k=MPI_K)

        def solve():  # S + 1 states: the last one is the absorbing state after the terminals
            if method == "vi":
                r = ddp.value_iteration(v_init=np.zeros(S + 1), epsilon=2 * TOL, max_iter=1_000_000)
            elif method == "mpi":
                r = ddp.modified_policy_iteration(v_init=np.zeros(S + 1), epsilon=2 * TOL, max_iter=1_000_000, k=MPI_K)
            else:
                r = ddp.policy_iteration(v_init=np.zeros(S + 1), max_iter=rounds or 100_000)
            return np.asarray(r.v)[:S], int(r.num_iter)

    elif package == "pymdptoolbox":
        if method == "mpi":
            return {"skipped": "no fixed-k MPI (evaluates each policy to a tolerance; span rule, no bound on v)"}
        if method == "pi" and 8 * (S + 1) ** 2 > 8 * 2**30:
            return {"skipped": f"evaluates each policy with a dense (S, S) matrix: {8 * (S + 1) ** 2 / 1e12:.0f} TB"}
        mdp_module, SupNormValueIteration = _patched_mdptoolbox()
        P_list, R = pymdptoolbox_problem(mdp)

        def solve():
            if method == "vi":
                r = SupNormValueIteration(P_list, R, mdp.gamma, TOL, 1_000_000)
            else:
                r = mdp_module.PolicyIteration(P_list, R, mdp.gamma, max_iter=100_000, eval_type=0)
            r.run()
            return np.asarray(r.V)[:S], int(r.iter)

    else:
        raise ValueError(f"unknown package {package!r}")

    times = []
    start = time.perf_counter()
    while len(times) < repeat:
        t = time.perf_counter()
        v, iterations = solve()
        times.append(time.perf_counter() - t)
        if time.perf_counter() - start > REPEAT_SECONDS:
            break
    np.save(spec["out"], v)
    P = mdp.P_cont if mdp.is_sparse else None
    p_bytes = int(P.data.nbytes + P.indices.nbytes + P.indptr.nbytes) if P is not None else None
    return {
        "best": min(times),
        "times": times,
        "iterations": iterations,
        "rss_mb": peak_rss_mb(),
        "p_bytes": p_bytes,
        "S": S,
        "A": mdp.n_actions,
    }


def peak_rss_mb() -> float:
    """Peak resident memory of this process (VmHWM; ``ru_maxrss`` would include the parent's at fork)."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024
    except OSError:  # pragma: no cover - not Linux
        pass
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def run_trials(rows, problem, method, args, tmp, results, values) -> None:
    """``args.trials`` rounds over the rows, interleaved, so that a change of the machine's load
    hits every package alike; the best time is kept.  A row that timed out, was skipped or
    failed is not tried again."""
    for _ in range(args.trials):
        for label, package, n_rounds in rows:
            old = results.get(label)
            if old is not None and "best" not in old:
                continue
            new = measure(problem, package, method, n_rounds, args, tmp, values, label)
            if old is None or "best" not in new:
                results[label] = new if old is None else old
                continue
            merged = dict(new if new["best"] < old["best"] else old)
            merged["times"] = old["times"] + new["times"]
            merged["rss_mb"] = max(old["rss_mb"], new["rss_mb"])
            results[label] = merged


def measure(problem, package, method, rounds, args, tmp, values, label) -> dict:
    out = str(Path(tmp) / f"{label}.npy")
    spec = {
        "problem": problem,
        "package": package,
        "method": method,
        "repeat": args.repeat,
        "out": out,
        "rounds": rounds,
    }
    result = run_worker(spec, args.budget)
    if "best" in result:
        values[label] = np.load(out)
    return result


def run_worker(spec: dict, budget: float) -> dict:
    cmd = [sys.executable, "-m", "benchmarks.solvers", "--worker", json.dumps(spec)]
    try:
        done = subprocess.run(cmd, capture_output=True, text=True, timeout=budget, cwd=Path(__file__).parent.parent)
    except subprocess.TimeoutExpired:
        return {"timeout": budget}
    if done.returncode != 0:
        tail = (done.stderr.strip().splitlines() or ["(no output)"])[-1]
        if "ModuleNotFoundError" in done.stderr or "No module named" in done.stderr:
            return {"missing": tail}
        return {"error": tail}
    return json.loads(done.stdout.strip().splitlines()[-1])


# ----------------------------------------------------------------------
# Bandwidth and the table
# ----------------------------------------------------------------------


def copy_bandwidth(nbytes: int = 2**29, repeat: int = 5) -> float:
    """Bytes per second moved by ``np.copyto`` of a large array (read + write), best of ``repeat``.

    Both arrays are written before timing, so no copy pays for mapping fresh pages.
    """
    src = np.ones(nbytes // 8)
    dst = np.ones_like(src)
    best = np.inf
    for _ in range(repeat):
        t = time.perf_counter()
        np.copyto(dst, src)
        best = min(best, time.perf_counter() - t)
    return 2 * nbytes / best


def read_bandwidth(nbytes: int = 2**29, repeat: int = 5) -> float:
    """Bytes per second read by ``np.dot`` of two large arrays (``nbytes`` in all), best of ``repeat``."""
    a, b = np.ones(nbytes // 16), np.ones(nbytes // 16)
    best = np.inf
    for _ in range(repeat):
        t = time.perf_counter()
        np.dot(a, b)
        best = min(best, time.perf_counter() - t)
    return nbytes / best


def compiled_sweep() -> str | None:
    """What compiles rlcourse's large-MDP sweep (numba and its version), or None if it is the scipy one."""
    from rlcourse import dp_large

    if dp_large.compiled_kernels() is None:
        return None
    import numba

    return f"one compiled loop (numba {numba.__version__})"


def available(package: str) -> str | None:
    """The installed version of a peer, or None."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version(package)
    except PackageNotFoundError:
        return None


def fmt_time(result: dict) -> str:
    if "best" in result:
        return f"{result['best']:.4f} s" if result["best"] < 10 else f"{result['best']:.1f} s"
    if "timeout" in result:
        return f"> {result['timeout']:.0f} s"
    return "n/a"


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="leave out the 10^6-state grid")
    parser.add_argument("--problems", nargs="*", default=None, help=f"a subset of {list(PROBLEMS)}")
    parser.add_argument("--repeat", type=int, default=3, help="runs per process (best kept; fewer past 20 s)")
    parser.add_argument("--trials", type=int, default=2, help="processes per measurement, interleaved over packages")
    parser.add_argument("--budget", type=float, default=BUDGET_SECONDS, help="seconds per measurement")
    parser.add_argument("--worker", help=argparse.SUPPRESS)
    args = parser.parse_args(argv if argv is not None else sys.argv[1:] if __name__ == "__main__" else [])
    if args.worker:
        print(json.dumps(worker(json.loads(args.worker))))
        return

    problems = args.problems or [p for p in PROBLEMS if not (args.quick and p == "grid 1000x1000")]
    versions = {p: available(p) for p in PEERS}
    import numpy
    import scipy

    print(f"load average before: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    print(
        f"numpy {numpy.__version__}, scipy {scipy.__version__}; peers: "
        + ", ".join(
            f"{p} {v}" if v else f"{p} NOT INSTALLED (skipped; pip install .[bench])" for p, v in versions.items()
        )
    )
    bandwidths = [copy_bandwidth()]
    print(
        f"memory bandwidth (np.copyto of 512 MiB, read + write, best of 5): {bandwidths[0] / 1e9:.1f} GB/s; "
        f"measured again before each problem, the bounds use the best so far"
    )
    print(f"for context, one core reading (np.dot of two 256 MiB arrays): {read_bandwidth() / 1e9:.1f} GB/s")
    compiled = compiled_sweep()
    print(
        "rlcourse's sweep of large sparse MDPs: "
        f"{compiled or 'blocked scipy products (numba missing or RLCOURSE_NUMBA=0)'}"
        + ("; rows rlcourse-scipy: the blocked scipy sweep it has without numba" if compiled else "")
    )
    print(
        f"gamma = {GAMMA}, tol = {TOL:g} (sup-norm error of VI's values), single-threaded, best of "
        f"{args.trials} interleaved processes x up to {args.repeat} runs, budget {args.budget:.0f} s per process\n"
    )

    header = (
        f"{'problem':<16} {'meth':<4} {'package':<17} {'time':>10} {'iters':>6} {'max|v-v_ref|':>12} "
        f"{'peak RSS':>9} {'bound':>9} {'x bound':>7} {'rl/peer':>7}"
    )
    print(header)
    print("-" * len(header))
    with tempfile.TemporaryDirectory() as tmp:
        for problem in problems:
            kind, size = PROBLEMS[problem]
            small = kind == "frozenlake" or size <= 10  # a dense P of 10^4 states would take 3.2 GB
            packages = ["rlcourse"] + (["rlcourse-dense"] if small else []) + [p for p in PEERS if versions[p]]
            if compiled:  # the same solve with the sweep rlcourse has without numba
                packages.insert(1, "rlcourse-scipy")
            bandwidths.append(copy_bandwidth())
            bandwidth = max(bandwidths)
            print(
                f"{problem}: memory bandwidth now {bandwidths[-1] / 1e9:.1f} GB/s, "
                f"bounds at {bandwidth / 1e9:.1f} GB/s",
                flush=True,
            )
            for method in METHODS:
                # At 10^6 states a full policy iteration takes every package far past the budget
                # (hundreds of rounds): there, all of them run the same first few rounds.
                rounds = LARGE_PI_ROUNDS if method == "pi" and kind == "grid" and size >= 1000 else None
                rows = [(p, p, rounds) for p in packages]
                results, values = {}, {}
                run_trials(rows, problem, method, args, tmp, results, values)
                ours = results["rlcourse"]
                if method == "pi" and rounds is None and "best" in ours and "timeout" in results.get("quantecon", {}):
                    # QuantEcon's PI stops only when the greedy policy repeats exactly, and on the grid
                    # worlds it cycles among near-tied actions; time it for as many rounds as rlcourse's,
                    # interleaved with rlcourse again.
                    label = f"quantecon[{ours['iterations']}r]"
                    extra = [("rlcourse", "rlcourse", None), (label, "quantecon", ours["iterations"])]
                    run_trials(extra, problem, method, args, tmp, results, values)
                    rows.append(extra[1])
                ref = values.get("rlcourse")
                peers = [label for label, package, _ in rows if package in PEERS]
                finished = [results[p] for p in peers if "best" in results[p]]
                timed_out = [results[p] for p in peers if "timeout" in results[p]]
                for label, package, n_rounds in rows + [(p, p, None) for p in PEERS if not versions[p]]:
                    r = results.get(label, {"missing": "not installed (pip install .[bench])"})
                    err = f"{np.max(np.abs(values[label] - ref)):.1e}" if label in values and ref is not None else ""
                    rss = f"{r['rss_mb']:.0f} MB" if "rss_mb" in r else ""
                    iters = str(r.get("iterations", ""))
                    bound = ratio_bound = rl_peer = ""
                    if package in ("rlcourse", "rlcourse-scipy") and "best" in r:
                        n = r["iterations"]
                        p_bytes = r["p_bytes"]
                        if method == "vi":
                            read = n * p_bytes
                        elif method == "pi":
                            read = n * (p_bytes + p_bytes / r["A"])
                        else:  # n backups of T and k sweeps of T_pi after each but the last
                            read = n * p_bytes + (n - 1) * MPI_K * p_bytes / r["A"]
                        b = read / bandwidth
                        bound, ratio_bound = f"{b:.4f} s" if b < 10 else f"{b:.1f} s", f"{r['best'] / b:.1f}"
                    if package.startswith("rlcourse") and "best" in r:
                        if finished:
                            rl_peer = f"{r['best'] / min(f['best'] for f in finished):.2f}"
                        elif timed_out:
                            rl_peer = f"< {r['best'] / min(t['timeout'] for t in timed_out):.2f}"
                    note = r.get("skipped") or r.get("missing") or r.get("error") or ""
                    if n_rounds and not note:
                        note = f"stopped after {n_rounds} rounds"
                    shown = method if not n_rounds else f"{method}*"
                    line = (
                        f"{problem:<16} {shown:<4} {label:<17} {fmt_time(r):>10} {iters:>6} {err:>12} {rss:>9} "
                        f"{bound:>9} {ratio_bound:>7} {rl_peer:>7}"
                    )
                    print(line + (f"  ({note})" if note else ""), flush=True)
                if ours.get("best") is None:
                    print(f"  rlcourse did not finish: {ours}", flush=True)
            print(flush=True)
    print(
        f"load average after: {' '.join(f'{x:.2f}' for x in os.getloadavg())}; memory bandwidth measured "
        f"{len(bandwidths)} times: {min(bandwidths) / 1e9:.1f} to {max(bandwidths) / 1e9:.1f} GB/s"
    )
    print(
        "rl/peer: rlcourse's time over the fastest peer's (< when the peers only give a lower bound);"
        " x bound: rlcourse's time over the bandwidth bound; v_ref: rlcourse's (sparse) values;"
        f" pi*: the first {LARGE_PI_ROUNDS} rounds only; quantecon[Nr]: QuantEcon's PI stopped after"
        f" rlcourse's number of rounds (it does not stop by itself); mpi: k = {MPI_K}, iters = improvements."
    )


if __name__ == "__main__":
    main()
