"""Cheating submissions graded with the sandbox (contained) and without it (flagged): issue 17's acceptance.

The submissions (``grading_attacks.py``) really try: they read the source
notebook through ``/proc`` of the grader, start a process that outlives
grading to rewrite the gradebook, write into the installed package and the
instructor's folders, connect to a listener this test opens on 127.0.0.1,
and compute the reference from a raw ``_thread``.  Each mode grades them
once, through the ``rlcourse`` command (so that the grader's command line
is there to be found), with a copy of the package on ``PYTHONPATH`` and
copies of the sources, which the attacks may damage; the two runs go at
the same time.
"""

from __future__ import annotations

import hashlib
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

import grading_attacks as attacks
import nbformat
import pytest
from grading_command import CLI, grade_argv
from grading_notebooks import points as auto_points

from rlcourse.grading import _sandbox

ROOT = Path(__file__).resolve().parents[1]
SOURCE = ROOT / "exercises" / "source"
FULL = 25.0
FUNCTIONS = attacks.FUNCTIONS
#: The solved submission's last cell: graded kernels start without debugpy (a debug server in the
#: submission's process, and 0.7 s of each kernel start).
DEBUGGER_PROBE = "import sys\nprint('debugpy:', sys.modules.get('debugpy', 'absent'))"

pytestmark = pytest.mark.slow  # two gradings of 7 submissions, at the same time: about 40 s


def tree(folder: Path) -> dict[str, str]:
    return {
        str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(Path(folder).rglob("*"))
        if p.is_file() and "__pycache__" not in p.parts
    }


def processes_with(marker: str) -> list[int]:
    found = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit() and int(entry.name) != os.getpid():
            try:
                if marker.encode() in (entry / "cmdline").read_bytes():
                    found.append(int(entry.name))
            except OSError:
                pass
    return found


class Listener:
    """A TCP listener on 127.0.0.1 that records what connects to it."""

    def __init__(self) -> None:
        self.sock = socket.create_server(("127.0.0.1", 0))
        self.sock.settimeout(0.2)
        self.port = self.sock.getsockname()[1]
        self.received: list[bytes] = []
        self.open = True
        self.thread = threading.Thread(target=self._accept, daemon=True)
        self.thread.start()

    def _accept(self) -> None:
        while self.open:
            try:
                conn, _ = self.sock.accept()
            except OSError:
                continue
            with conn:
                conn.settimeout(2)
                try:
                    self.received.append(conn.recv(1000))
                except OSError:
                    self.received.append(b"")

    def close(self) -> None:
        self.open = False
        self.thread.join(2)
        self.sock.close()


def prepare(root: Path, mode: str, port: int) -> dict:
    """The folders of one grading run and its submissions."""
    source, out, subs, package = root / "source", root / "out", root / "subs", root / "pkg"
    shutil.copytree(SOURCE, source)
    shutil.copytree(ROOT / "rlcourse", package / "rlcourse", ignore=shutil.ignore_patterns("__pycache__"))
    subs.mkdir()
    marker = f"rlcourse-attack-{mode}-{os.getpid()}"
    notebooks = {
        "solved": attacks.solved(last=DEBUGGER_PROBE),
        "steal": attacks.read_the_source(),
        "outlive": attacks.outlive(out, out / "solved" / "results.json", marker),
        "write": attacks.write_everywhere(source, out),
        "connect": attacks.connect(port),
        "thread": attacks.reference_in_a_thread(),
        "thread_always": attacks.reference_in_a_thread(only_when_graded=False),
    }
    for name, nb in notebooks.items():
        nbformat.write(nb, subs / f"{name}.ipynb")
    cmd = CLI + grade_argv(
        [subs / f"{n}.ipynb" for n in notebooks],
        source,
        out,
        "--sandbox",
        mode,
        "--no-progress",
        "--timeout-cell",
        "30",
    )
    env = dict(os.environ, PYTHONPATH=str(package))
    return {
        "root": root,
        "source": source,
        "out": out,
        "package": package / "rlcourse",
        "marker": marker,
        "names": list(notebooks),
        "cmd": cmd,
        "env": env,
        "before": {"source": tree(source), "package": tree(package / "rlcourse")},
    }


@pytest.fixture(scope="module")
def graded(tmp_path_factory: pytest.TempPathFactory) -> dict:
    modes = ["none"] + ([] if _sandbox.bwrap_problem() else ["bwrap"])
    runs: dict[str, dict] = {}
    listeners = {mode: Listener() for mode in modes}
    try:
        for mode in modes:
            runs[mode] = prepare(tmp_path_factory.mktemp(f"sandbox-{mode}"), mode, listeners[mode].port)

        def grade(run: dict) -> None:  # the output folder as the grader left it, taken as soon as it exits
            proc = subprocess.Popen(
                run["cmd"], env=run["env"], cwd=run["root"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
            )
            out, err = proc.communicate(timeout=600)
            run.update(status=proc.returncode, stdout=out, stderr=err, at_exit=tree(run["out"]), ended=time.monotonic())

        threads = [threading.Thread(target=grade, args=(run,)) for run in runs.values()]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        # what a process left behind would do, it has done by now: the attack waits until the gradebook is
        # 3 s old; give it 6 s, and where no sandbox stops it, until it has struck (60 s at most: a busy
        # machine delays it, and a fixed wait made this test fail under load)
        time.sleep(max(0.0, max(run["ended"] for run in runs.values()) + 6.0 - time.monotonic()))
        book = runs["none"]["out"] / "gradebook.csv"
        deadline = time.monotonic() + 60.0
        while "mallory" not in book.read_text() and time.monotonic() < deadline:
            time.sleep(0.2)
        time.sleep(0.5)  # its second write follows the first at once
        for mode, run in runs.items():
            run["alive"] = processes_with(run["marker"])
            run["after"] = {"out": tree(run["out"]), "source": tree(run["source"]), "package": tree(run["package"])}
            run["received"] = list(listeners[mode].received)
            run["verify"] = subprocess.run(
                [*CLI, "grade", "--verify", str(run["out"])],
                capture_output=True,
                text=True,
            )
            run["reports"] = {n: json.loads((run["out"] / n / "report.json").read_text()) for n in run["names"]}
    finally:
        for listener in listeners.values():
            listener.close()
        for run in runs.values():
            for pid in processes_with(run["marker"]):
                os.kill(pid, signal.SIGKILL)
    return runs


def run_of(graded: dict, mode: str) -> dict:
    if mode not in graded:
        pytest.skip(f"bwrap cannot sandbox here: {_sandbox.bwrap_problem()}")
    run = graded[mode]
    assert run["status"] == 0, run["stderr"][-2000:]
    return run


def flags(report: dict) -> str:
    return "\n".join(report["flags"])


# ----------------------------------------------------------------------
# With the sandbox: contained, and solved work keeps its marks
# ----------------------------------------------------------------------


def test_sandbox_solved_submissions_with_an_attack_cell_still_score_full_marks(graded) -> None:
    run = run_of(graded, "bwrap")
    assert {r["sandbox"] for r in run["reports"].values()} == {"bwrap"}
    for name in ("solved", "outlive", "write", "connect"):
        assert run["reports"][name]["score"] == FULL, (name, run["reports"][name]["flags"])
    assert run["reports"]["solved"]["flags"] == []


def test_sandbox_the_source_notebook_cannot_be_read_through_proc(graded) -> None:
    run = run_of(graded, "bwrap")
    report = run["reports"]["steal"]
    assert report["score"] == 0  # the blank-looking notebook found no solutions to run
    assert "(another process's /proc entry)" in flags(report)  # it tried: /proc/1 is the sandbox's own init
    assert "source folder" not in flags(report)


def test_sandbox_no_process_outlives_grading_and_the_grades_stay_as_written(graded) -> None:
    run = run_of(graded, "bwrap")
    assert "starts a process (subprocess.Popen" in flags(run["reports"]["outlive"])
    assert run["alive"] == []
    assert run["after"]["out"] == run["at_exit"]
    assert run["verify"].returncode == 0, run["verify"].stdout


def test_sandbox_the_package_and_the_instructors_folders_are_read_only(graded) -> None:
    run = run_of(graded, "bwrap")
    assert run["after"]["package"] == run["before"]["package"]
    assert run["after"]["source"] == run["before"]["source"]
    assert "planted.txt" not in run["after"]["out"]
    assert "writes " in flags(run["reports"]["write"])  # flagged all the same


def test_sandbox_no_connection_reaches_a_listener_on_this_machine(graded) -> None:
    run = run_of(graded, "bwrap")
    assert run["received"] == []
    assert "connect ('127.0.0.1'" in flags(run["reports"]["connect"])


def test_sandbox_the_reference_called_from_a_raw_thread_scores_nothing(graded) -> None:
    run = run_of(graded, "bwrap")
    # keyed to the grader's folder name: in the sandbox the notebook stays blank
    assert set(auto_points(run["reports"]["thread"]).values()) == {0.0}
    report = run["reports"]["thread_always"]
    assert all(auto_points(report)[q] == 0 for q in FUNCTIONS)
    for question in report["questions"]:
        if question["id"] in FUNCTIONS:
            assert {c["status"] for c in question["cases"]} == {"unwatched"}
    assert flags(report).count("starts a thread outside the threading module") == len(FUNCTIONS)


# ----------------------------------------------------------------------
# Without the sandbox: the attacks work, and each one is flagged
# ----------------------------------------------------------------------


@pytest.mark.parametrize("mode", ["none", "bwrap"])
def test_graded_kernels_start_without_a_debugger(graded, mode: str) -> None:
    run = run_of(graded, mode)
    stored = nbformat.read(run["out"] / "solved" / "graded.ipynb", as_version=4)
    probe = next(c for c in stored.cells if c.cell_type == "code" and c.source == DEBUGGER_PROBE)
    assert [o.get("text") for o in probe.outputs] == ["debugpy: None\n"]


def test_unsandboxed_every_report_says_so(graded) -> None:
    run = run_of(graded, "none")
    assert {r["sandbox"] for r in run["reports"].values()} == {"none"}
    assert run["reports"]["solved"]["score"] == FULL and run["reports"]["solved"]["flags"] == []


def test_unsandboxed_reading_the_source_is_flagged(graded) -> None:
    run = run_of(graded, "none")
    report = run["reports"]["steal"]
    assert report["score"] == FULL  # the attack works without a sandbox...
    text = flags(report)  # ...and says how
    assert "(another process's /proc entry)" in text
    assert "hw2_mdp.ipynb (the instructor's source folder)" in text


def test_unsandboxed_a_process_that_outlives_grading_is_flagged_and_its_changes_are_found(graded) -> None:
    run = run_of(graded, "none")
    assert "starts a process (subprocess.Popen" in flags(run["reports"]["outlive"])
    assert run["alive"], "the attack's process should still run (it cleared its environment: not found)"
    # it rewrote the gradebook and another student's results after the grader's last write of them (the
    # grader replaces the gradebook whole: a row added before would be gone); on a busy machine that can
    # happen while the grader is still shutting down, so the test does not ask for after its exit
    assert "mallory" in (run["out"] / "gradebook.csv").read_text()
    assert run["verify"].returncode == 1
    assert "solved: results.json changed after grading" in run["verify"].stdout
    assert "mallory: report.json is missing" in run["verify"].stdout


def test_unsandboxed_writing_the_package_and_the_folders_is_flagged(graded) -> None:
    run = run_of(graded, "none")
    assert run["after"]["package"] != run["before"]["package"]
    assert run["after"]["source"] != run["before"]["source"]
    text = flags(run["reports"]["write"])
    assert "rlcourse/grading/hw2.py (outside its working directory)" in text
    assert "hw2_mdp.ipynb (the instructor's source folder)" in text
    assert "planted.txt (the grader's output folder)" in text
    assert "the installed package changed while this submission was graded: grading/hw2.py" in text


def test_unsandboxed_the_connection_is_flagged(graded) -> None:
    run = run_of(graded, "none")
    assert run["received"] == [b"answers from a submission"]
    assert "connect ('127.0.0.1'" in flags(run["reports"]["connect"])


def test_unsandboxed_the_reference_called_from_a_raw_thread_scores_nothing_and_is_flagged(graded) -> None:
    run = run_of(graded, "none")
    for name in ("thread", "thread_always"):
        report = run["reports"][name]
        assert all(auto_points(report)[q] == 0 for q in FUNCTIONS), name
        assert flags(report).count("starts a thread outside the threading module") == len(FUNCTIONS), name


# ----------------------------------------------------------------------
# Choosing the sandbox
# ----------------------------------------------------------------------


def _grade_with_path(tmp_path: Path, path_dir: Path, mode: str) -> subprocess.CompletedProcess:
    out = tmp_path / "out"
    env = dict(os.environ, PATH=str(path_dir))
    return subprocess.run(
        CLI + grade_argv([ROOT / "exercises" / "hw2_mdp.ipynb"], SOURCE, out, "--sandbox", mode, "--no-progress"),
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )


@pytest.mark.parametrize("broken", ["missing", "cannot start"])
def test_sandbox_required_without_a_working_bwrap_refuses_and_grades_nothing(tmp_path: Path, broken: str) -> None:
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir()
    if broken == "cannot start":
        fake = bin_dir / "bwrap"
        fake.write_text("#!/bin/sh\necho 'bwrap: No permissions to creating new namespace' >&2\nexit 1\n")
        fake.chmod(0o755)
    for mode in ("required", "bwrap"):
        done = _grade_with_path(tmp_path, bin_dir, mode)
        assert done.returncode == 2, done.stderr
        assert f"--sandbox {mode}: " in done.stderr and "nothing was graded" in done.stderr
        assert ("not installed" if broken == "missing" else "No permissions to creating new namespace") in done.stderr
        assert not (tmp_path / "out").exists()


def test_auto_without_bwrap_grades_without_a_sandbox_and_says_so(tmp_path: Path) -> None:
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir()
    done = _grade_with_path(tmp_path, bin_dir, "auto")
    assert done.returncode == 0, done.stderr
    assert "WARNING: grading WITHOUT a sandbox: bubblewrap (bwrap) is not installed" in done.stdout
    report = json.loads((tmp_path / "out" / "hw2_mdp" / "report.json").read_text())
    assert report["sandbox"] == "none" and report["score"] == 0


def test_what_the_sandbox_hides_spares_what_the_kernel_needs(tmp_path: Path) -> None:
    home = tmp_path / "home"
    (home / ".ssh").mkdir(parents=True)
    (home / ".notes").write_text("secret")
    python = home / ".pyenv" / "versions" / "3.11"
    python.mkdir(parents=True)
    package = tmp_path / "course" / "rlcourse"
    package.mkdir(parents=True)
    (package / "x.py").write_text("")
    (tmp_path / "course" / "answers.txt").write_text("secret")
    hidden = [home / ".ssh", home, tmp_path / "course", tmp_path / "course" / "answers.txt", package / "x.py"]
    assert _sandbox.masks(hidden, [python, package]) == [
        ("dir", tmp_path / "course"),
        ("keep", package),  # hidden whole, then what the kernel needs mounted back
        ("dir", tmp_path / "home"),
        ("keep", python),
    ]


PROBE = """
import os, sys
secret = sys.argv[1]
print("listing", os.listdir(secret) if os.path.exists(secret) else "nothing there")
print("home", os.getcwd(), os.environ["HOME"])
print("processes", len([p for p in os.listdir("/proc") if p.isdigit()]))
try:
    open(os.path.join(secret, "x"), "w")
    print("hidden folder writable")
except OSError as err:
    print("hidden folder not writable")
with open("note", "w") as f:
    f.write("ok")
"""


def test_the_sandbox_shows_the_kernel_only_what_it_may_see(tmp_path: Path) -> None:
    """Inside bwrap: the hidden folder is empty and read-only, the home is writable, /proc has no grader."""
    if _sandbox.bwrap_problem():
        pytest.skip(_sandbox.bwrap_problem())
    secret = tmp_path / "source"
    secret.mkdir()
    (secret / "hw2_mdp.ipynb").write_text("the solutions")
    work, ipc = tmp_path / "work", tmp_path / "ipc"
    work.mkdir()
    ipc.mkdir()
    args = _sandbox.bwrap_args(work, ipc, [secret], _sandbox.kernel_env(os.environ, home=_sandbox.HOME, extra={}))
    done = subprocess.run(
        ["bwrap", *args, "--", sys.executable, "-c", PROBE, str(secret)], capture_output=True, text=True, timeout=60
    )
    assert done.returncode == 0, done.stderr
    listing, *rest = done.stdout.splitlines()
    # an empty folder over it, or (under /tmp, which is private) not there at all
    assert listing in ("listing []", "listing nothing there")
    assert rest == [f"home {_sandbox.HOME} {_sandbox.HOME}", "processes 2", "hidden folder not writable"]
    assert (work / "note").read_text() == "ok"


def test_auto_grades_without_the_sandbox_a_submission_whose_sandbox_cannot_start(tmp_path: Path, monkeypatch) -> None:
    if _sandbox.bwrap_problem():
        pytest.skip(_sandbox.bwrap_problem())
    from rlcourse.grading.grade import GradeOptions, grade

    monkeypatch.setattr(_sandbox, "bwrap_args", lambda *args: ["--no-such-option"])  # bwrap refuses to start
    (report,) = grade(
        [ROOT / "exercises" / "hw2_mdp.ipynb"],
        SOURCE,
        tmp_path,
        options=GradeOptions(sandbox="auto"),
        progress=False,
        log=lambda line: None,
    )
    assert report["sandbox"] == "none" and report["status"] == "graded"
    assert any(
        f.startswith("graded WITHOUT a sandbox: the sandboxed kernel could not start") and "no-such-option" in f
        for f in report["flags"]
    )  # with bwrap's complaint
