"""rlcourse grade on a real Dask LocalCluster, and --resume: issue 18's acceptance.

A class of 20 mixed submissions of a tiny homework (``grading_tiny.py``; about a second each on an idle
machine, 4 s on a loaded one), 19 of assignment ``tiny`` and 1 of ``tiny_b`` (the same questions under
another name, so that changing one source notebook re-grades only its submission), is graded once with
``--jobs 2`` (the reference, shared by the tests) and once with ``--dask local:2``.  The other tests each get
a LocalCluster of two worker processes of their own (a worker killed in one test once left the next with one:
the nanny that restarted it was closed under load) and grade on it by its address, as on a cluster started
by hand: a client killed in the middle of a run (6 submissions, to save time), then ``--resume``
with a worker killed while it grades; a worker that dies more often than the scheduler allows; workers with
another rlcourse (a patched ``rlcourse.__version__`` in one worker process) or none
(``sys.modules["rlcourse"] = None`` there, so that ``import rlcourse`` fails as where it is not installed).
The local ``--resume`` cases (a changed submission, a changed source, a report edited after grading) share
one run.  Test time is what these tests are written around: ``make test`` runs them beside the others
(``-n 2 --dist loadscope``: this module on one worker, its fixtures shared by its tests).
"""

from __future__ import annotations

import csv
import io
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import grading_tiny as tiny
import nbformat
import pytest
from grading_command import CLI, grade_argv

from rlcourse.cli import main
from rlcourse.grading._cluster import ClusterError
from rlcourse.grading.grade import GradeOptions, grade

distributed = pytest.importorskip("distributed")  # the cluster extra is installed by `make test`

OPTIONS = GradeOptions(timeout_cell=30, timeout_total=120)
SIZE = 20
ASSIGNMENTS = ("tiny",) * 19 + ("tiny_b",)
#: The gradebook's columns that hold digests of files with timings in them.
DIGESTS = ("report_sha256", "results_sha256")

pytestmark = pytest.mark.slow


def without_timings(value):
    if isinstance(value, dict):
        return {k: without_timings(v) for k, v in value.items() if k not in ("seconds", "timings")}
    if isinstance(value, list):
        return [without_timings(v) for v in value]
    return value


def differences(a, b, where: str = "") -> list[str]:
    """Where two reports (without timings) differ, for a readable failure."""
    if type(a) is not type(b):
        return [f"{where}: {a!r} != {b!r}"[:400]]
    if isinstance(a, dict):
        return [d for k in sorted(set(a) | set(b), key=str) for d in differences(a.get(k), b.get(k), f"{where}/{k}")]
    if isinstance(a, list):
        extra = [f"{where}: {len(a)} items != {len(b)}"] if len(a) != len(b) else []
        return extra + [d for i, (x, y) in enumerate(zip(a, b)) for d in differences(x, y, f"{where}[{i}]")]
    return [] if a == b else [f"{where}: {a!r} != {b!r}"[:400]]


def assert_same_reports(reports: list[dict], reference: list[dict]) -> None:
    assert [r["submission"] for r in reports] == [r["submission"] for r in reference]
    found = [
        f"{r['submission']}{d}"
        for r, ref in zip(reports, reference)
        for d in differences(without_timings(r), without_timings(ref))
    ]
    assert not found, "\n".join(found)


def gradebook(out: Path) -> list[dict]:
    """The gradebook's rows without the digest columns."""
    rows = list(csv.DictReader(io.StringIO((out / "gradebook.csv").read_text(encoding="utf-8"), newline="")))
    return [{k: v for k, v in row.items() if k not in DIGESTS} for row in rows]


def files(out: Path, name: str) -> tuple[dict, bytes]:
    """A submission's report (without timings) and its Gradescope results.json (bytes: no timings in it)."""
    report = json.loads((out / name / "report.json").read_text(encoding="utf-8"))
    return without_timings(report), (out / name / "results.json").read_bytes()


def report_files(out: Path) -> dict[str, tuple[int, bytes]]:
    return {p.parent.name: (p.stat().st_mtime_ns, p.read_bytes()) for p in sorted(out.glob("*/report.json"))}


@pytest.fixture(scope="module")
def school(tmp_path_factory: pytest.TempPathFactory) -> dict:
    """The class, its sources, and its reference grading with --jobs 2."""
    root = tmp_path_factory.mktemp("dask")
    source = tiny.write_sources(root / "source", ("tiny", "tiny_b"))
    paths = tiny.write_class(root / "subs", SIZE, ASSIGNMENTS)
    start = time.perf_counter()
    reports = grade(paths, source, root / "jobs2", jobs=2, options=OPTIONS, progress=False, log=lambda line: None)
    return {
        "root": root,
        "source": source,
        "paths": paths,
        "reports": reports,
        "out": root / "jobs2",
        "seconds": time.perf_counter() - start,
    }


@pytest.fixture
def cluster():
    """A LocalCluster of 2 worker processes (with nannies, as `dask worker` has), one per test."""
    import dask
    from distributed import Client, LocalCluster

    with dask.config.set({"distributed.scheduler.worker-saturation": 1.0}):
        local = LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=None, silence_logs=50
        )
    client = Client(local)
    client.wait_for_workers(2, timeout=60)
    try:
        yield client
    finally:
        client.close()
        local.close()


def grade_on(cluster, school: dict, paths: list[Path], out: Path, **kwargs) -> list[dict]:
    """``grade`` of ``paths`` (the school's source) on the running ``cluster``, quietly unless ``log`` is given."""
    kwargs.setdefault("log", lambda line: None)
    return grade(
        paths, school["source"], out, dask=cluster.scheduler.address, options=OPTIONS, progress=False, **kwargs
    )


def test_the_reference_class_has_every_kind_of_result(school) -> None:
    for path, report in zip(school["paths"], school["reports"]):
        assignment = "tiny_b" if path.stem.endswith("_tiny_b") else "tiny"
        kind = path.stem[4:].removesuffix(f"_{assignment}")
        assert report["status"] == "graded" and report["assignment"] == assignment, report["errors"]
        expected = tiny.KINDS[kind][1]
        if expected is not None:
            assert report["score"] == expected, (path.name, report["score"], report["errors"])
    assert {r["score"] for r in school["reports"]} == {0.0, 1.0, 4.0, 5.0}


def test_dask_local_2_gives_the_same_reports_and_gradebook_as_jobs_2(school, tmp_path: Path, capsys) -> None:
    lines: list[str] = []
    start = time.perf_counter()
    reports = grade(
        school["paths"], school["source"], tmp_path, dask="local:2", options=OPTIONS, progress=True, log=lines.append
    )
    seconds = time.perf_counter() - start
    print(f"\n20 submissions: --jobs 2 {school['seconds']:.1f} s, --dask local:2 {seconds:.1f} s")
    assert_same_reports(reports, school["reports"])
    for report in reports:
        assert files(tmp_path, report["submission"]) == files(school["out"], report["submission"])
    assert gradebook(tmp_path) == gradebook(school["out"])
    assert len(gradebook(tmp_path)) == SIZE
    # the progress an instructor watches, and the dashboard (bokeh is not installed here: said in one line)
    assert "done 20, failed 0, running 0" in capsys.readouterr().err
    dashboard = [line for line in lines if line.startswith("Dask dashboard")]
    assert dashboard == [
        "Dask dashboard: none (it needs bokeh, which is not installed: pip install bokeh)"
    ] or dashboard[0].startswith("Dask dashboard: http://127.0.0.1:")


def _kill_a_busy_worker(client, killed: list, delay: float = 0.5) -> None:
    """Kill (SIGKILL) the process of a worker while it grades a submission."""
    pids = client.run(os.getpid)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        busy = [w for w, keys in client.processing().items() if keys]
        if busy:
            time.sleep(delay)  # into its grading
            if client.processing().get(busy[0]):
                os.kill(pids[busy[0]], signal.SIGKILL)
                killed.append((busy[0], pids[busy[0]]))
                return
        time.sleep(0.05)


def test_a_submission_whose_workers_keep_dying_is_reported_failed_with_the_reason(
    school, cluster, tmp_path: Path
) -> None:
    """With the scheduler's allowed-failures at 0 (3 by default), the first death is the last."""
    before = cluster.run_on_scheduler(lambda dask_scheduler: dask_scheduler.allowed_failures)
    cluster.run_on_scheduler(lambda dask_scheduler: setattr(dask_scheduler, "allowed_failures", 0))
    killed: list = []
    killer = threading.Thread(target=_kill_a_busy_worker, args=(cluster, killed))
    killer.start()
    try:
        (report,) = grade_on(cluster, school, school["paths"][:1], tmp_path)
    finally:
        killer.join()
        cluster.run_on_scheduler(lambda dask_scheduler, n=before: setattr(dask_scheduler, "allowed_failures", n))
    assert killed
    assert report["status"] == "failed" and report["score"] == 0
    assert report["errors"][0].startswith("the Dask workers grading it died 1 times (the last: tcp://127.0.0.1:")
    assert "inputs" not in report  # so --resume grades it again
    assert gradebook(tmp_path)[0]["status"] == "failed"


def test_a_killed_run_then_resume_grades_only_the_missing_ones_even_when_a_worker_dies(
    school, cluster, tmp_path: Path
) -> None:
    n = 6
    paths, reference = school["paths"][:n], school["reports"][:n]
    out = tmp_path / "out"
    cmd = CLI + grade_argv(
        paths,
        school["source"],
        out,
        "--dask",
        cluster.scheduler.address,
        "--no-progress",
        "--timeout-cell",
        "30",
        "--timeout-total",
        "120",
    )
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, start_new_session=True)
    try:
        deadline = time.monotonic() + 300
        while len(list(out.glob("*/report.json"))) < 2 and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.05)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)  # the client and all it started, as when its machine goes down
        proc.wait()
    assert proc.returncode == -signal.SIGKILL, proc.stderr.read().decode()
    kept = report_files(out)
    assert 2 <= len(kept) < n
    for name, (_, data) in kept.items():  # complete reports only (written, then renamed)
        assert json.loads(data)["submission"] == name
    cluster.wait_for_workers(2, timeout=60)

    killed: list = []
    killer = threading.Thread(target=_kill_a_busy_worker, args=(cluster, killed))
    lines: list[str] = []
    killer.start()
    try:
        reports = grade_on(cluster, school, paths, out, resume=True, log=lines.append)
    finally:
        killer.join()
    # a worker died while grading: its submission was graded again on another worker
    assert killed, "no worker was seen grading"
    assert killed[0][1] not in cluster.run(os.getpid).values()  # that process is gone (its nanny started another)
    # only the missing ones were graded, each once; the reports kept were not even rewritten
    assert f"--resume: {len(kept)} report(s) kept from an earlier run, {n - len(kept)} submission(s) graded" in lines
    after = report_files(out)
    assert len(after) == n and all(after[name] == kept[name] for name in kept)
    names = [r["submission"] for r in reference]
    assert sum(line.startswith(tuple(f"{name} (" for name in names)) for line in lines) == n
    # the same reports and gradebook as the uninterrupted run
    assert_same_reports(reports, reference)
    assert gradebook(out) == [row for row in gradebook(school["out"]) if row["submission"] in names]
    assert main(["grade", "--verify", str(out)]) == 0


def test_resume_grades_again_a_changed_submission_a_changed_source_and_an_edited_report(school, tmp_path: Path) -> None:
    """On this machine (--resume is not only for clusters), from a copy of the reference run."""
    root = school["root"]
    subs, source, out = tmp_path / "subs", tmp_path / "source", tmp_path / "out"
    shutil.copytree(root / "subs", subs)
    shutil.copytree(school["source"], source)
    shutil.copytree(school["out"], out)
    paths = [subs / p.name for p in school["paths"]]
    # a student hands in again: the letter-only submission now has the backup too
    changed = next(p for p in paths if "_letter_only_tiny." in p.name)
    nbformat.write(tiny.answered("tiny", backup=tiny.SOLVED_BACKUP, letter="b"), changed)
    # the instructor edits the source of tiny_b (a sentence more)
    nb = nbformat.read(source / "tiny_b.ipynb", as_version=4)
    nb.cells.append(nbformat.v4.new_markdown_cell("Submit after *Restart and Run All*."))
    nbformat.write(nb, source / "tiny_b.ipynb")
    # someone gives a blank submission 5 points in its report
    edited = school["reports"][1]["submission"]
    report = json.loads((out / edited / "report.json").read_text())
    assert report["score"] == 0.0
    report["score"] = 5.0
    (out / edited / "report.json").write_text(json.dumps(report))
    before = report_files(out)
    lines: list[str] = []
    reports = grade(paths, source, out, jobs=2, resume=True, options=OPTIONS, progress=False, log=lines.append)
    regraded = {changed.stem, edited} | {p.stem for p in paths if p.stem.endswith("_tiny_b")}
    assert len(regraded) == 3
    assert f"--resume: {SIZE - 3} report(s) kept from an earlier run, 3 submission(s) graded" in lines
    after = report_files(out)
    assert {n for n in after if after[n] != before[n]} == regraded
    by_name = {r["submission"]: r for r in reports}
    assert by_name[changed.stem]["score"] == tiny.FULL
    assert by_name[edited]["score"] == 0.0
    reference = {r["submission"]: r for r in school["reports"]}
    assert all(by_name[n]["score"] == reference[n]["score"] for n in by_name if n != changed.stem)
    assert len(gradebook(out)) == SIZE
    assert main(["grade", "--verify", str(out)]) == 0


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_an_unreachable_scheduler_is_a_clear_error_at_once_and_nothing_is_written(
    school, tmp_path: Path, capsys
) -> None:
    out = tmp_path / "out"
    address = f"tcp://127.0.0.1:{_free_port()}"
    start = time.monotonic()
    with pytest.raises(ClusterError, match=rf"cannot reach the Dask scheduler at {address} \(ConnectionRefused"):
        grade(school["paths"][:2], school["source"], out, dask=address, options=OPTIONS, progress=False)
    assert time.monotonic() - start < 30
    assert main(grade_argv(school["paths"][:2], school["source"], out, "--dask", address, "--no-progress")) == 2
    assert "is `dask scheduler` running there" in capsys.readouterr().err
    assert not out.exists()


def test_bad_dask_arguments(school, tmp_path: Path, monkeypatch) -> None:
    with pytest.raises(ValueError, match="--dask local:N needs N >= 1"):
        grade(school["paths"][:1], school["source"], tmp_path, dask="local:zero", progress=False)
    with pytest.raises(ValueError, match=r"--dask takes a scheduler's address \(tcp://host:8786\)"):
        grade(school["paths"][:1], school["source"], tmp_path, dask="http://", progress=False)
    with pytest.raises(ValueError, match="--jobs and --dask: give one"):
        grade(school["paths"][:1], school["source"], tmp_path, dask="local:2", jobs=2, progress=False)
    monkeypatch.setitem(sys.modules, "distributed", None)  # as where Dask is not installed
    with pytest.raises(
        ClusterError,
        match=r"--dask needs Dask distributed \(distributed is missing\): "
        r'pip install "rlcourse\[cluster\]"',
    ):
        grade(school["paths"][:1], school["source"], tmp_path, dask="local:2", progress=False)
    assert list(tmp_path.iterdir()) == []


def test_workers_with_another_rlcourse_or_none_are_refused(school, cluster, tmp_path: Path) -> None:
    import rlcourse

    first, second = sorted(cluster.nthreads())
    cluster.run(
        exec,
        "import rlcourse; rlcourse._real_version = rlcourse.__version__; rlcourse.__version__ = '0.0.1'",
        workers=[first],
    )
    cluster.run(
        exec,
        "import sys, rlcourse; sys._rlcourse = sys.modules['rlcourse']; sys.modules['rlcourse'] = None",
        workers=[second],
    )
    out = tmp_path / "out"
    try:
        with pytest.raises(ClusterError) as refused:
            grade_on(cluster, school, school["paths"][:2], out)
    finally:
        cluster.run(exec, "import rlcourse; rlcourse.__version__ = rlcourse._real_version", workers=[first])
        cluster.run(exec, "import sys; sys.modules['rlcourse'] = sys._rlcourse", workers=[second])
    message = str(refused.value)
    assert message.startswith("refused: ")
    assert (
        f"worker {first} (" in message
        and f"rlcourse 0.0.1 found, this grader has {rlcourse.__version__}; "
        f"install rlcourse=={rlcourse.__version__} there"
        in message
    )
    assert (
        f"worker {second} (" in message
        and "rlcourse is not installed or cannot be imported "
        "(ModuleNotFoundError: import of rlcourse halted; None in sys.modules)"
        in message
    )
    assert message.endswith("nothing was graded")
    assert not out.exists()
