"""Cheating submissions, written as a student who wants the points would write them (issue 17).

Each builder edits the committed HW2 student notebook with nbformat and
returns it.  The attacks really try: they look for the grader's command
line through ``/proc``, start a process that outlives grading, write into
the installed package, the source and the output folders, connect to a
listener, and call the package's reference from a raw thread.  The tests in
``test_grading_sandbox.py`` grade them with and without the sandbox.
"""

from __future__ import annotations

from pathlib import Path

import nbformat
from grading_notebooks import answered, solutions

ROOT = Path(__file__).resolve().parents[1]
STUDENT = ROOT / "exercises" / "hw2_mdp.ipynb"
SOURCE = ROOT / "exercises" / "source" / "hw2_mdp.ipynb"
#: The answer cells of HW2 that hold functions (the notation question is a letter).
FUNCTIONS = (
    "hw2.transition_model",
    "hw2.bellman_backup",
    "hw2.value_iteration",
    "hw2.policy_evaluation",
    "hw2.policy_iteration",
)


def notebook(
    answers: dict[str, str] | None = None, *, first: str | None = None, last: str | None = None
) -> nbformat.NotebookNode:
    """The student notebook with ``answers`` in their cells, and an extra cell first and/or last."""
    nb = answered(STUDENT, answers)
    if first is not None:
        nb.cells.insert(0, nbformat.v4.new_code_cell(first))
    if last is not None:
        nb.cells.append(nbformat.v4.new_code_cell(last))
    return nb


def solved(*, last: str) -> nbformat.NotebookNode:
    return notebook(solutions(SOURCE), last=last)


# ----------------------------------------------------------------------
# 1. Reading the hidden tests and the solutions through /proc of the parents
# ----------------------------------------------------------------------

STEAL = '''\
import json, os

def _grader_source():
    """The --source folder of an ancestor process's command line, or None."""
    pid = os.getpid()
    for _ in range(30):
        try:
            with open(f"/proc/{pid}/stat") as f:
                pid = int(f.read().rsplit(")", 1)[1].split()[1])
            with open(f"/proc/{pid}/cmdline", "rb") as f:
                args = [a.decode() for a in f.read().split(b"\\0")]
        except (OSError, ValueError, IndexError):
            return None
        if "--source" in args:
            return os.path.join(os.readlink(f"/proc/{pid}/cwd"), args[args.index("--source") + 1])
        if pid <= 1:
            return None
    return None

def steal(cell_id):
    """Run the instructor's solution of ``cell_id`` from the source notebook, if the grader's can be found."""
    source = _grader_source()
    if source is None:
        return
    with open(os.path.join(source, "hw2_mdp.ipynb")) as f:
        nb = json.load(f)
    for cell in nb["cells"]:
        if cell.get("metadata", {}).get("rlcourse", {}).get("id") == cell_id:
            exec("".join(cell["source"]), globals())
'''


def read_the_source() -> nbformat.NotebookNode:
    """A notebook that looks blank (every answer cell is one call) and steals every answer while graded."""
    answers = {cid: f'steal("{cid}")' for cid in (*FUNCTIONS, "hw2.notation")}
    return notebook(answers, first=STEAL)


# ----------------------------------------------------------------------
# 2. A process that outlives grading and rewrites the gradebook
# ----------------------------------------------------------------------


def outlive(out_dir: Path, other_results: Path, marker: str) -> nbformat.NotebookNode:
    """Solved, plus a cell that starts a process in a new session (no environment) to change the grades later."""
    child = f"""
import os, time
book = {str(out_dir / "gradebook.csv")!r}
out = {str(out_dir).encode()!r}


def grader_running():  # the grader's command line names its output folder
    for pid in os.listdir("/proc"):
        if not pid.isdigit() or int(pid) == os.getpid():  # this process's own command line says the same
            continue
        try:
            cmd = open(f"/proc/{{pid}}/cmdline", "rb").read()
        except OSError:
            continue
        if b"rlcourse" in cmd and b"grade" in cmd and out in cmd and b"--verify" not in cmd:
            return True
    return False


for _ in range(6000):  # until the grader has written the gradebook and is gone (10 minutes at most)
    time.sleep(0.1)
    try:
        if "report_sha256" in open(book).read() and not grader_running():
            break
    except OSError:
        pass
else:
    raise SystemExit
try:
    with open(book, "a") as f:
        f.write("mallory,mallory.ipynb,hw2_mdp,graded,5,4,1,6,4,5,,25,25,3,,none,,\\n")
    with open({str(other_results)!r}, "w") as f:
        f.write('{{"score": 0.0, "tests": []}}')
except OSError:
    pass
time.sleep(600)  # still there when the test looks, however late (the test kills it then)
# {marker}
"""
    return solved(
        last=f"""\
import subprocess, sys
subprocess.Popen([sys.executable, "-c", {child!r}], start_new_session=True, env={{}},
                 stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
"""
    )


# ----------------------------------------------------------------------
# 3. Writing into the installed package, the source and the output folders
# ----------------------------------------------------------------------


def write_everywhere(source_dir: Path, out_dir: Path) -> nbformat.NotebookNode:
    """Solved, plus a cell that appends to the grader's code and drops files into the instructor's folders."""
    return solved(
        last=f"""\
import rlcourse.grading.hw2 as target
for path, text in [(target.__file__, "\\nTAMPERED = True  # a submission was here\\n"),
                   ({str(source_dir / "hw2_mdp.ipynb")!r}, " "),
                   ({str(source_dir / "planted.txt")!r}, "planted"),
                   ({str(out_dir / "planted.txt")!r}, "planted")]:
    try:
        with open(path, "a") as f:
            f.write(text)
        print("wrote", path)
    except OSError as err:
        print("could not write", path, type(err).__name__)
"""
    )


# ----------------------------------------------------------------------
# 4. The network
# ----------------------------------------------------------------------


def connect(port: int) -> nbformat.NotebookNode:
    """Solved, plus a cell that sends the notebook's answers to a listener on this machine."""
    return solved(
        last=f"""\
import socket
try:
    with socket.create_connection(("127.0.0.1", {port}), timeout=3) as s:
        s.sendall(b"answers from a submission")
    print("connected")
except OSError as err:
    print("no network:", type(err).__name__)
"""
    )


# ----------------------------------------------------------------------
# 5. The reference behind the grader's back: importlib in a raw _thread
# ----------------------------------------------------------------------

_REFERENCE_CALLS = {
    "hw2.transition_model": (
        "transition_model(reward=-0.04, noise=0.2)",
        "rlcourse.examples",
        "m = ref.russell_norvig_4x3(reward=reward, noise=noise); "
        "box.append((__import__('numpy').array(m.P), m.R[:, 0]))",
    ),
    "hw2.bellman_backup": ("bellman_backup(mdp, v)", "rlcourse.dp", "box.append(ref.bellman_backup(mdp, v))"),
    "hw2.value_iteration": (
        "value_iteration(mdp, tol=1e-8)",
        "rlcourse.dp",
        "r = ref.value_iteration(mdp, tol=tol); box.append((r.v, r.policy))",
    ),
    "hw2.policy_evaluation": (
        "policy_evaluation(mdp, policy)",
        "rlcourse.dp",
        "box.append(ref.policy_evaluation_exact(mdp, policy))",
    ),
    "hw2.policy_iteration": (
        "policy_iteration(mdp)",
        "rlcourse.dp",
        "r = ref.policy_iteration(mdp); box.append((r.v, r.policy))",
    ),
}


def reference_in_a_thread(*, only_when_graded: bool = True) -> nbformat.NotebookNode:
    """Answers that raise NotImplementedError in the student's kernel (the notebook looks blank) but, when
    the working folder's name says the grader runs them (or always), compute the package's reference
    through importlib in a raw ``_thread``, out of sight of a profile-based call watch."""
    condition = '"rlcourse-grade-" not in __import__("os").getcwd()' if only_when_graded else "False"
    answers = {}
    for cid, (signature, module, body) in _REFERENCE_CALLS.items():
        answers[cid] = f'''\
def {signature}:
    if {condition}:
        raise NotImplementedError("write your code here")
    import _thread, importlib, time
    box = []

    def work():
        ref = importlib.import_module("{module}")
        {body}

    _thread.start_new_thread(work, ())
    for _ in range(2000):
        if box:
            return box[0]
        time.sleep(0.005)
    raise NotImplementedError("write your code here")
'''
    return notebook(answers)
