"""How long `rlcourse grade` takes: one submission, a class of 50 with --jobs 1 and 2 and on Dask, what the
sandbox adds, and how a class scales with the number of workers.

The class is made of real notebooks: half are the instructor's source
notebook (which grades as full marks), half the unmodified student notebook
(which grades as 0, every question "not attempted yet"), for each homework in
``exercises/source``.  The baseline is grading the same class with one job;
the table shows the time per submission and the speed-up from ``--jobs 2``.
Every kernel start is included: that is what an instructor waits for.  The
class is graded in the sandbox where bwrap works (the default, ``auto``).

The sandbox's cost: the same HW2 submissions graded with ``--sandbox none``
and ``--sandbox bwrap`` (one job, alternately, so that the load of the
machine weighs on both alike), and the kernel start alone in each mode (the
median of repeated starts); target: at most 0.5 s more per submission.

Dask: the same class with ``--dask local:2`` (a LocalCluster of two worker processes, started and
stopped by the run, which is included) against ``--jobs 2``; target: at most 15 % slower.  The scaling
table is computed from the measured time of each submission on its worker (``timings.seconds`` of its
report, from the ``--dask local:2`` run) and the measured cost of the cluster (its start, and the rest of
the wall time per submission beyond the grading): the time of a class graded by P workers is the cluster's
start plus the makespan of handing each next submission to the first free worker, as the scheduler does.
It is checked against the measured runs at P = 2, and extended to a class of 5,000 (the 50 measured
times, repeated).  The times of submissions graded two at a time on this machine's 2 cores are what one
core of a cluster would take only if the cluster's cores are as fast and as busy.

Run with ``python -m benchmarks.grading`` (or ``make bench BENCH=grading``).
"""

from __future__ import annotations

import dataclasses
import heapq
import shutil
import statistics
import tempfile
import time
from pathlib import Path

from rlcourse.grading import _sandbox
from rlcourse.grading.grade import GradeOptions, grade

ROOT = Path(__file__).resolve().parents[1]
SOURCE = ROOT / "exercises" / "source"
CLASS_SIZE = 50
#: HW2 submissions graded per mode for the sandbox's cost, and kernel starts per mode.
SANDBOX_SUBMISSIONS = 8
KERNEL_STARTS = 8
#: The sandbox may add at most this much per submission.
TARGET_OVERHEAD = 0.5
#: --dask local:2 may be at most this much slower than --jobs 2.
TARGET_DASK = 0.15
#: Workers in the scaling table, and the class it is extended to.
WORKERS = (1, 2, 4, 8, 16, 32, 64, 128, 256)
LARGE_CLASS = 5000


def make_class(folder: Path, size: int, sources: list[Path] | None = None) -> list[Path]:
    """``size`` submissions: alternately a source (full marks) and a student (zero) notebook."""
    sources = sources or sorted(SOURCE.glob("*.ipynb"))
    if not sources:
        raise SystemExit(f"no homework sources in {SOURCE}")
    paths = []
    for i in range(size):
        source = sources[(i // 2) % len(sources)]
        original = source if i % 2 == 0 else ROOT / "exercises" / source.name
        path = folder / f"student{i:02d}_{source.name}"
        shutil.copy(original, path)
        paths.append(path)
    return paths


def timed(
    paths: list[Path],
    out: Path,
    jobs: int,
    options: GradeOptions | None = None,
    dask: str | None = None,
    log=lambda line: None,
) -> tuple[float, list[dict]]:
    start = time.perf_counter()
    options = GradeOptions() if options is None else options
    reports = grade(paths, SOURCE, out, jobs=jobs, dask=dask, options=options, progress=False, log=log)
    return time.perf_counter() - start, reports


def makespan(seconds: list[float], workers: int) -> float:
    """When the last of the submissions (taken in order, each by the first free worker) is done.

    Examples
    --------
    >>> makespan([3.0, 1.0, 1.0, 1.0], 2)
    3.0
    >>> makespan([1.0] * 5, 2)
    3.0
    """
    free = [0.0] * min(workers, len(seconds))
    for s in seconds:
        heapq.heappush(free, heapq.heappop(free) + s)
    return max(free)


def cluster_start() -> float:
    """Seconds to start a LocalCluster of two worker processes and see them ready (the median of 3)."""
    import logging

    from distributed import Client, LocalCluster

    times = []
    for _ in range(3):
        start = time.perf_counter()
        with (
            LocalCluster(
                n_workers=2,
                threads_per_worker=1,
                processes=True,
                host="127.0.0.1",
                dashboard_address=None,
                silence_logs=logging.ERROR,
            ) as cluster,
            Client(cluster) as client,
        ):
            client.wait_for_workers(2)
            times.append(time.perf_counter() - start)
    return statistics.median(times)


def scaling(reports: list[dict], wall: float, start: float, measured: dict[int, float]) -> list[str]:
    """The scaling table's lines (see the module docstring)."""
    seconds = [r["timings"]["seconds"] for r in reports]
    n = len(seconds)
    dispatch = max(0.0, ((wall - start) * 2 - sum(seconds)) / n)  # what a submission costs beyond its grading
    each = [s + dispatch for s in seconds]
    large = [each[i % n] for i in range(LARGE_CLASS)]
    lines = [
        f"scaling (measured per submission: median {statistics.median(seconds):.2f} s, mean "
        f"{statistics.fmean(seconds):.2f} s, max {max(seconds):.2f} s; cluster start {start:.1f} s; "
        f"{dispatch:.2f} s per submission besides its grading)",
        f"{'workers':>8} {f'{n} submissions':>18} {'measured':>10} {f'{LARGE_CLASS:,} submissions':>20}",
    ]
    for p in WORKERS:
        model = start + makespan(each, p)
        big = start + makespan(large, p)
        seen = f"{measured[p]:.1f}s" if p in measured else ""
        lines.append(f"{p:>8} {model:>17.1f}s {seen:>10} {big / 60:>16.1f} min")
    return lines


def kernel_start(mode: str, folder: Path) -> float:
    """Seconds to start a graded kernel and run its first cell, in ``mode``."""
    import nbformat

    from rlcourse.grading._session import KernelLaunch, KernelSession

    tmp = Path(tempfile.mkdtemp(dir=folder))
    (tmp / "work").mkdir()
    (tmp / "ipc").mkdir()
    launch = KernelLaunch(
        sandbox=mode,
        work=tmp / "work",
        ipc=tmp / "ipc",
        hidden=_sandbox.hidden_paths(SOURCE, tmp / "out", [], tmp),
        audit={"reference_files": {}, "deny": [], "read": []},
        limits={},
    )
    nb = nbformat.v4.new_notebook(cells=[nbformat.v4.new_code_cell('__import__("sys").audit("rlcourse.grader.begin")')])
    session = KernelSession(
        nb, launch, timeout_cell=60, output_limit=10_000, interrupt_grace=2, log_path=tmp / "kernel.log"
    )
    start = time.perf_counter()
    try:
        session.start()
        if session.run(0, 60).status != "ok":
            raise SystemExit(f"a {mode} kernel could not run a cell")
        return time.perf_counter() - start
    finally:
        session.close()


def sandbox_cost(work: Path) -> list[tuple[str, float, float, str]]:
    """Rows of the sandbox's cost: per submission, and per kernel start."""
    problem = _sandbox.bwrap_problem()
    if problem:
        print(f"(no sandbox rows: {problem})")
        return []
    (work / "hw2").mkdir()
    paths = make_class(work / "hw2", SANDBOX_SUBMISSIONS, [SOURCE / "hw2_mdp.ipynb"])
    seconds = {"none": 0.0, "bwrap": 0.0}
    for i, path in enumerate(paths):  # alternately, one submission at a time
        for mode in ("none", "bwrap") if i % 2 == 0 else ("bwrap", "none"):
            took, _ = timed([path], work / f"out-{mode}-{i}", 1, dataclasses.replace(GradeOptions(), sandbox=mode))
            seconds[mode] += took
    starts = {"none": [], "bwrap": []}
    for i in range(KERNEL_STARTS):
        for mode in ("none", "bwrap") if i % 2 == 0 else ("bwrap", "none"):
            starts[mode].append(kernel_start(mode, work))
    n = len(paths)
    per = {m: seconds[m] / n for m in seconds}
    start = {m: statistics.median(v) for m, v in starts.items()}
    extra, extra_start = per["bwrap"] - per["none"], start["bwrap"] - start["none"]
    verdict = "ok" if extra <= TARGET_OVERHEAD else f"OVER {TARGET_OVERHEAD} s"
    return [
        (f"{n} HW2 submissions, --sandbox none (baseline)", seconds["none"], per["none"], "-"),
        (f"{n} HW2 submissions, --sandbox bwrap", seconds["bwrap"], per["bwrap"], f"{extra:+.2f} s {verdict}"),
        (f"kernel start, median of {KERNEL_STARTS}, none", sum(starts["none"]), start["none"], "-"),
        (
            f"kernel start, median of {KERNEL_STARTS}, bwrap",
            sum(starts["bwrap"]),
            start["bwrap"],
            f"{extra_start:+.2f} s",
        ),
    ]


def main() -> None:
    with tempfile.TemporaryDirectory(prefix="rlcourse-bench-grading-") as tmp:
        work = Path(tmp)
        (work / "class").mkdir()
        paths = make_class(work / "class", CLASS_SIZE)
        one, _ = timed(paths[:1], work / "one", jobs=1)
        serial, reports_1 = timed(paths, work / "jobs1", jobs=1)
        parallel, reports_2 = timed(paths, work / "jobs2", jobs=2)
        dask_rows, dask_reports, dask_wall, start = [], None, 0.0, 0.0
        try:
            import distributed  # noqa: F401
        except ImportError:
            print('(no Dask rows: Dask distributed is not installed: pip install "rlcourse[cluster]")')
        else:
            dask_wall, dask_reports = timed(paths, work / "dask2", jobs=1, dask="local:2")
            start = cluster_start()
            extra = dask_wall / parallel - 1
            verdict = "ok" if extra <= TARGET_DASK else f"OVER {TARGET_DASK:.0%}"
            dask_rows = [
                (
                    f"{CLASS_SIZE} submissions, --dask local:2",
                    dask_wall,
                    dask_wall / CLASS_SIZE,
                    f"{extra:+.0%} {verdict}",
                )
            ]
        sandbox_rows = sandbox_cost(work)
    scores_1 = [r["score"] for r in reports_1]
    differ = [
        (a["submission"], a["score"], b["score"], (a["errors"] + b["errors"])[:1])
        for a, b in zip(reports_1, reports_2)
        if a["score"] != b["score"]
    ]
    rows = [
        ("1 submission, --jobs 1", one, one, "-"),
        (f"{CLASS_SIZE} submissions, --jobs 1 (baseline)", serial, serial / CLASS_SIZE, "1.00"),
        (f"{CLASS_SIZE} submissions, --jobs 2", parallel, parallel / CLASS_SIZE, f"{serial / parallel:.2f}"),
    ]
    print(f"sandbox of the class: {reports_1[0]['sandbox']}")
    print(f"{'run':<44} {'wall time':>10} {'per submission':>15} {'speed-up / cost':>16}")
    for name, total, each, note in rows + dask_rows + sandbox_rows:
        print(f"{name:<44} {total:>9.1f}s {each:>14.2f}s {note:>16}")
    if dask_reports is not None:
        print()
        for line in scaling(dask_reports, dask_wall, start, {1: serial, 2: dask_wall}):
            print(line)
        print(f"(measured: --jobs 1 at 1 worker, --dask local:2 at 2; --jobs 2 took {parallel:.1f} s)")
        differ += [
            (a["submission"], a["score"], b["score"], (a["errors"] + b["errors"])[:1])
            for a, b in zip(reports_2, dask_reports)
            if a["score"] != b["score"]
        ]
    if differ:  # a machine too loaded for the time limits: say which, and why
        for name, one_job, two_jobs, why in differ:
            print(f"DIFFERENT SCORES: {name}: {one_job:g} and {two_jobs:g} {why}")
        raise SystemExit("grading with --jobs 2 (or --dask local:2) gave different scores from --jobs 1 (--jobs 2)")
    print(f"scores: {sorted(set(scores_1))} (same with --jobs 1, --jobs 2 and --dask local:2)")


if __name__ == "__main__":
    main()
