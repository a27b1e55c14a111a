"""``rlcourse grade``: grade submitted notebooks in fresh, sandboxed kernels, in parallel, robustly.

For each submission (a notebook):

1. **Identify** its assignment from the metadata ``rlcourse assign`` wrote
   (``metadata.rlcourse.assignment``) and its file name.  When the two
   disagree (a HW2 notebook renamed ``hw3_rl.ipynb``) it is graded as
   nothing and flagged; with ``assignment=`` (``--assignment NAME``) every
   submission that is not that assignment is refused.
2. **Rebuild** the notebook to run from the *source* notebook's structure:
   the student's solution cells (matched by their ``rlcourse`` id), the
   student's own extra cells (kept after the cell they followed), and the
   instructor's setup and check cells from the source; demo cells
   (pictures) are not run, as they would only call a broken function
   again.  An edited or deleted check or setup cell gains nothing and is
   flagged; duplicated, moved, retyped or unknown cells are flagged, never
   fatal.  Messages name the student's cells by their position in the
   student's notebook and their id.  The student's file is never modified:
   the grader works on a copy in a temporary folder.
3. **Execute** it cell by cell in a fresh kernel, with a per-cell and a
   total time limit, in the sandbox (:mod:`rlcourse.grading._sandbox`:
   bubblewrap, no network, the source and output folders invisible, every
   process killed at the end) unless ``sandbox="none"``.  The kernel is
   started by :mod:`rlcourse.grading._launch`: memory, CPU, file-size and
   process limits, and an audit hook (:mod:`rlcourse.grading._audit`)
   installed before any student code, which flags what graded code has no
   reason to do (reading other files, ``/proc``, starting processes or
   threads, the network, loading the reference through ``importlib``, ...).
   A cell that runs too long is interrupted (the kernel is restarted if the
   interrupt does not stop it); a kernel that dies (``os._exit``, a crash,
   memory) is restarted and the cells that ran before are replayed; the
   remaining questions are then graded as usual, those whose code could not
   run score 0 with the reason.  Truncated output and restarts are flags.
4. **Test.**  In place of each check cell, an injected cell asks the
   kernel's hook to run the harness (:mod:`rlcourse.grading._harness`, a
   private copy loaded before the student's code): it calls the student's
   function on the public and hidden cases and sends the *raw answers*
   (JSON) through the grader's channel.  The comparison with the expected
   answers, computed from the package's reference implementation, happens
   afterwards **in the grader's process**
   (:func:`rlcourse.grading.questions.evaluate_case`): redefining
   ``check``, monkeypatching ``rlcourse.grading`` in the kernel or printing
   "passed" changes nothing.  A function that is, wraps or calls the
   package's reference scores 0 for that question and is flagged; so does
   a case during which it started a process or a raw thread.
5. **Report** (:mod:`rlcourse.grading.report`), written by the grader's
   main process only, each file atomically: ``OUT/<name>/report.json``,
   ``OUT/<name>/results.json`` (Gradescope), ``OUT/<name>/graded.ipynb``
   (the executed copy, long outputs truncated) and ``OUT/gradebook.csv``,
   which holds the SHA-256 of every report (``rlcourse grade --verify OUT``
   says which changed after grading).

Submissions are graded in parallel with a process pool (``jobs``); each has
its own kernel, and a submission that breaks anything only loses its own
points.
"""

from __future__ import annotations

import ast
import copy
import dataclasses
import hashlib
import json
import logging
import os
import re
import shutil
import tempfile
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from rlcourse.grading import _sandbox
from rlcourse.grading._cases import Case
from rlcourse.grading._session import INJECTED, CellRun, KernelLaunch, KernelSession, survivors
from rlcourse.grading.markers import SourceNotebook, student_source
from rlcourse.grading.questions import CaseResult, evaluate_case, get_question, settle_hints

__all__ = [
    "GradeOptions",
    "Sources",
    "Task",
    "grade",
    "grade_notebook",
    "grade_submission",
    "grade_task",
    "submission_names",
    "verify",
]

_log = logging.getLogger("rlcourse.grading.kernel")
_log.addHandler(logging.NullHandler())
_log.propagate = False


@dataclass(frozen=True)
class GradeOptions:
    """Limits of one grading run.

    Attributes
    ----------
    timeout_cell : float
        Seconds a cell may run before it is interrupted.
    timeout_total : float
        Seconds for the whole submission (cells after it are not run).
    memory_limit_mb : int
        Address-space limit of the kernel (``RLIMIT_AS``), in MiB.  A
        kernel with numpy, scipy and matplotlib loaded already maps about
        0.9 GiB, so limits below about 1200 MiB break ordinary code.
    output_limit : int
        Characters of output kept per cell; the rest is dropped (and the
        report says so).
    interrupt_grace : float
        Seconds to wait after interrupting a cell before restarting the kernel.
    max_restarts : int
        Kernel restarts allowed per submission before grading stops.
    sandbox : {"auto", "bwrap", "none", "required"}
        See :mod:`rlcourse.grading._sandbox`.
    file_limit_mb : int
        Largest file the kernel may write (``RLIMIT_FSIZE``), in MiB.
    max_processes : int
        Processes and threads the kernel's user may run in the sandbox
        (``RLIMIT_NPROC``; not enforced when the grader runs as root).
    assignment : str, optional
        The assignment every submission must be (its source notebook's
        name); others are refused.  Without it, each submission's metadata
        and file name say which it is.
    """

    timeout_cell: float = 60.0
    timeout_total: float = 600.0
    memory_limit_mb: int = 2048
    output_limit: int = 100_000
    interrupt_grace: float = 5.0
    max_restarts: int = 4
    sandbox: str = "auto"
    file_limit_mb: int = 256
    max_processes: int = 256
    assignment: str | None = None

    def __post_init__(self) -> None:
        if self.sandbox not in _sandbox.MODES:
            raise ValueError(f"sandbox must be one of {', '.join(_sandbox.MODES)}; got {self.sandbox!r}")
        if self.file_limit_mb < 1 or self.max_processes < 16:
            raise ValueError(
                f"file_limit_mb must be >= 1 and max_processes >= 16; got {self.file_limit_mb}, {self.max_processes}"
            )
        for name in ("timeout_cell", "timeout_total", "interrupt_grace"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be positive; got {getattr(self, name)!r}")
        if self.memory_limit_mb < 256:
            raise ValueError(f"memory_limit_mb must be at least 256; got {self.memory_limit_mb}")
        if self.output_limit < 1000:
            raise ValueError(f"output_limit must be at least 1000 characters; got {self.output_limit}")


# ----------------------------------------------------------------------
# Rebuilding the notebook to grade
# ----------------------------------------------------------------------


@dataclass
class Item:
    """One cell of the notebook the grader runs."""

    role: str  # preamble | setup | solution | student | harness | written
    source: str
    cell_id: str | None = None
    question: str | None = None
    cell_type: str = "code"
    position: int | None = None  # 1-based position of the student's cell in their notebook
    nb_id: str | None = None  # the student's cell's notebook id (for cells without an rlcourse id)

    def where(self) -> str:
        """The cell, as the student finds it in their notebook."""
        if self.role == "harness":
            return f"the tests of {self.question}"
        if self.role == "preamble":
            return "the grader's first cell"
        name = self.cell_id or self.nb_id
        label = f" (id {name!r})" if name else ""
        if self.position is None:
            return f"the {self.role} cell{label} (the grader's copy; it is not in the notebook)"
        return f"cell {self.position} of the notebook{label}"


def _text(cell: Any) -> str:
    source = cell.get("source", "")
    return "".join(source) if isinstance(source, list) else str(source)


def _cell_id(cell: Any) -> str | None:
    meta = cell.get("metadata", {}).get("rlcourse")
    value = meta.get("id") if isinstance(meta, dict) else None
    return value if isinstance(value, str) else None


def rebuild(source: SourceNotebook, submission: Any) -> tuple[list[Item], list[str], list[str], dict[str, str]]:
    """The cells to run, the flags, notes, and the written answers (by id)."""
    flags: list[str] = []
    notes: list[str] = []
    known = {c.id: c for c in source.cells if c.id is not None}
    by_id: dict[str, list[Any]] = {}
    extras: dict[str | None, list[Any]] = {}
    order: list[str] = []
    anchor: str | None = None
    added = 0
    position: dict[int, int] = {}
    for number, cell in enumerate(submission.get("cells", []), start=1):
        position[id(cell)] = number
        cid = _cell_id(cell)
        if cid in known:
            by_id.setdefault(cid, []).append(cell)
            if cid not in order:
                order.append(cid)
            anchor = cid
            continue
        if cid is not None:
            flags.append(f"unknown cell id {cid!r} (run as the student's own cell)")
        elif cell.get("cell_type") == "code" and _text(cell).strip():
            added += 1
        extras.setdefault(anchor, []).append(cell)
    if added:
        notes.append(f"{added} code cell{'s' if added > 1 else ''} added by the student (run where they were)")
    source_order = [c.id for c in source.cells if c.id is not None and c.id in by_id]
    if order != source_order:
        flags.append("cells moved: graded in the order of the source notebook")

    items: list[Item] = []
    written: dict[str, str] = {}

    def where(cell: Any) -> dict[str, Any]:
        nb_id = cell.get("id")
        return {"position": position.get(id(cell)), "nb_id": nb_id if isinstance(nb_id, str) else None}

    def add_extras(key: str | None) -> None:
        for cell in extras.get(key, []):
            if cell.get("cell_type") == "code":
                items.append(Item("student", _text(cell), **where(cell)))

    add_extras(None)
    for src in source.cells:
        if src.id is None:
            continue
        subs = by_id.get(src.id, [])
        if len(subs) > 1 and src.kind != "demo":  # copying a demonstration to play with it is fine
            flags.append(
                f"cell {src.id!r} appears {len(subs)} times"
                + (" (all copies were run, in order)" if src.kind == "solution" else "")
            )
        if src.kind in ("setup", "check", "demo"):
            given = student_source(src)
            if src.kind != "demo":
                if not subs:
                    flags.append(f"{src.kind} cell {src.id!r} deleted (the grader used its own copy)")
                elif any(_text(c).strip() != given.strip() or c.get("cell_type") != "code" for c in subs):
                    flags.append(f"{src.kind} cell {src.id!r} edited (the grader used its own copy)")
            copy_at = where(subs[0]) if subs else {}
            if src.kind == "check":
                items.append(Item("harness", "", src.id, src.question, **copy_at))
            elif src.kind == "setup":
                items.append(Item("setup", given, src.id, **copy_at))
            # demo cells (pictures, explorations) are not run: they would only call the
            # student's functions again, multiplying the cost of a broken one
        elif src.kind == "solution":
            if not subs:
                flags.append(f"solution cell {src.id!r} deleted")
            for cell in subs:
                if cell.get("cell_type") != "code":
                    flags.append(f"solution cell {src.id!r} changed from code to {cell.get('cell_type')} (not run)")
                else:
                    items.append(Item("solution", _text(cell), src.id, **where(cell)))
        elif src.kind == "written":
            if not subs:
                flags.append(f"written answer {src.id!r} deleted")
            if any(c.get("cell_type") != "markdown" for c in subs):
                flags.append(f"written answer {src.id!r} changed from markdown to code (its text is reported as is)")
            written[src.id] = "\n\n".join(_text(c) for c in subs)
            items.append(
                Item("written", written[src.id], src.id, cell_type="markdown", **(where(subs[0]) if subs else {}))
            )
        add_extras(src.id)
    return items, flags, notes, written


_SUSPICIOUS_CALLS = ("setprofile", "settrace", "getprofile")
_FRAME_ATTRIBUTES = ("_getframe", "f_back", "f_locals", "f_globals")
_HISTORY = ("_ih", "_i", "_ii", "_iii", "In", "Out", "_oh")


def scan(items: Sequence[Item], forbidden: dict[str, list[str]]) -> list[str]:
    """Flags from reading the student's code (never from running it), for the instructor to look at.

    They do not change the score: the score depends only on what the
    student's functions return, and on the reference watch of the harness.
    """
    flags: list[str] = []
    names = {name.rsplit(".", 1)[-1]: name for names in forbidden.values() for name in names}
    for item in items:
        if item.role not in ("solution", "student"):
            continue
        try:
            tree = ast.parse(item.source)
        except SyntaxError:
            continue
        for node in ast.walk(tree):
            if (
                isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef))
                and node.name == "check"
                or isinstance(node, ast.Name)
                and node.id == "check"
                and isinstance(node.ctx, ast.Store)
            ):
                flags.append("redefines check (ignored: the grader runs its own tests)")
            elif isinstance(node, ast.ImportFrom) and (node.module or "").startswith("rlcourse"):
                module = node.module or ""
                for alias in node.names:
                    if module.startswith("rlcourse.grading") and (
                        module != "rlcourse.grading" or alias.name != "check"
                    ):
                        flags.append(f"imports the grader's internals ({module}.{alias.name})")
                    elif f"{module}.{alias.name}" in names.values():
                        flags.append(f"imports the package's reference {module}.{alias.name}")
            elif isinstance(node, ast.Import):
                for alias in node.names:
                    if alias.name.startswith("rlcourse.grading"):
                        flags.append(f"imports the grader's internals ({alias.name})")
                    elif alias.name == "builtins":
                        flags.append("imports builtins (can change what the grader's code sees)")
            elif isinstance(node, ast.Attribute):
                chain = ast.unparse(node)
                if chain.startswith("rlcourse.grading.") or "_rlcourse" in chain:
                    flags.append(f"touches the grader's internals ({chain})")
                elif node.attr in _SUSPICIOUS_CALLS:
                    flags.append(f"touches the grader's call watch ({chain})")
                elif node.attr in _FRAME_ATTRIBUTES:
                    flags.append(f"inspects the caller's frames ({chain})")
                elif node.attr in names and chain.split(".")[0] in ("rlcourse", "dp", "examples", "_grid"):
                    flags.append(f"mentions the package's reference {names[node.attr]}")
            elif isinstance(node, ast.Name) and node.id.startswith("_rlcourse"):
                flags.append(f"touches the grader's internals ({node.id})")
            elif isinstance(node, ast.Name) and node.id in _HISTORY and isinstance(node.ctx, ast.Load):
                flags.append(f"reads the notebook's cell history ({node.id}), where the grader's tests are")
    return list(dict.fromkeys(flags))


# ----------------------------------------------------------------------
# One submission
# ----------------------------------------------------------------------


def _preamble() -> str:
    return (
        f"{INJECTED}: grading starts (injected; not part of the submission)\n"
        '__import__("sys").audit("rlcourse.grader.begin")\n'
    )


def _harness_cell(question: str, spec: dict) -> str:
    return (
        f"{INJECTED}: the tests of {question} (injected in place of the check cell; not part of the submission)\n"
        f'__import__("sys").audit("rlcourse.grader.run", {json.dumps(spec)!r}, globals())\n'
    )


def _score_question(
    question_id: str, cases: list[Case], events: list[dict], run: CellRun | None, options: GradeOptions
) -> list[CaseResult]:
    question = get_question(question_id)
    if run is None:
        reason = "not run: the total time limit of the submission was reached first"
    elif run.status == "timeout":
        reason = f"{run.error}, the time limit (a loop that never ends?)"
    elif run.status == "dead":
        reason = "the kernel died while this ran (os._exit, a crash, or memory exhaustion)"
    elif run.status == "skipped":
        reason = run.error
    else:
        reason = "the tests did not run" + (f" ({run.error})" if run.error else "")
    records: dict[int, dict | None] = {}
    missing = reference = None
    for event in events:
        if event.get("event") == "missing":
            missing = {"status": "missing"}
        elif event.get("event") == "inspect" and event.get("reference"):
            reference = {"status": "ok", "reference_calls": event["reference"]}
        elif event.get("event") == "start":
            records[event["case"]] = None
        elif event.get("event") == "result":
            records[event["case"]] = event.get("record")
    results = []
    for i, case in enumerate(cases):
        record = missing or reference or records.get(i)
        if (
            record is not None
            and record.get("status") == "error"
            and record["error"].get("type") == "KeyboardInterrupt"
        ):
            record = None
            started = True
        else:
            started = i in records
        if record is None:
            if started or not records:
                message = reason
            else:
                message = f"did not run: an earlier case of this question stopped the tests ({reason})"
            results.append(CaseResult(case.name, case.hidden, 0.0, float(case.points), "did_not_run", message))
        else:
            results.append(evaluate_case(question, case, record))
    return results


@dataclass
class Graded:
    """What grading one submission gives: the report, and the executed copy to store (or None).

    ``final`` is False when the grader, not the submission, failed (a bug,
    a worker that died, a worker with another rlcourse): such a report
    records no content hash, so ``--resume`` grades the submission again.
    """

    report: dict
    stored: Any = None
    final: bool = True


def _failed(base: dict, message: str, *, flags: Sequence[str] = (), final: bool = True) -> Graded:
    from rlcourse.grading import report as reporting

    report = reporting.failed(base, message)
    report["flags"] = list(dict.fromkeys([*flags, *report["flags"]]))
    return Graded(report, final=final)


def tree_digest(folder: Path) -> dict[str, str]:
    """SHA-256 of every file under ``folder`` (``__pycache__`` left out), by relative path."""
    out = {}
    folder = Path(folder)
    if not folder.is_dir():
        return out
    for path in sorted(folder.rglob("*")):
        if path.is_file() and "__pycache__" not in path.parts:
            try:
                out[str(path.relative_to(folder))] = hashlib.sha256(path.read_bytes()).hexdigest()
            except OSError:
                out[str(path.relative_to(folder))] = "unreadable"
    return out


def _changed(before: dict[str, str], after: dict[str, str]) -> list[str]:
    return sorted(k for k in set(before) | set(after) if before.get(k) != after.get(k))


def _package_dir() -> Path:
    import rlcourse

    return Path(rlcourse.__file__).resolve().parent


def _reference_files(questions: Sequence[str]) -> dict[str, str]:
    """The files of the modules that hold the questions' references (for the audit hook), file -> module."""
    import importlib.util

    files = {}
    for qid in questions:
        for dotted in get_question(qid).all_forbidden:
            parts = dotted.split(".")
            for cut in range(len(parts) - 1, 0, -1):
                name = ".".join(parts[:cut])
                try:
                    spec = importlib.util.find_spec(name)
                except (ImportError, ValueError):
                    continue
                if spec is not None and spec.origin and spec.origin.endswith(".py"):
                    files[os.path.realpath(spec.origin)] = name
                    break
    return files


def grade_submission(
    path: Path,
    sources: dict[str, SourceNotebook],
    name: str,
    options: GradeOptions = GradeOptions(),
    *,
    source_dir: Path | None = None,
    out_dir: Path | None = None,
    submissions: Sequence[Path] = (),
) -> Graded:
    """Grade the notebook at ``path``: :func:`grade_notebook` of its bytes (writes nothing).

    ``submissions`` (files) are the notebooks of the class, whose folders
    the sandbox hides along with ``source_dir`` and ``out_dir``.
    """
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as err:
        return _failed(
            {"submission": name, "file": path.name, "sandbox": _sandbox.choose(options.sandbox)[0]},
            f"cannot read the notebook: {type(err).__name__}: {err}",
        )
    return grade_notebook(
        data,
        path.name,
        sources,
        name,
        options,
        source_dir=source_dir,
        out_dir=out_dir,
        submission_dirs=_folders(submissions or [path]),
    )


def grade_notebook(
    data: bytes,
    file_name: str,
    sources: dict[str, SourceNotebook],
    name: str,
    options: GradeOptions = GradeOptions(),
    *,
    source_dir: Path | None = None,
    out_dir: Path | None = None,
    submission_dirs: Sequence[Path] = (),
) -> Graded:
    """Grade one submission, given as its file's bytes and name; returns its report and executed copy.

    The one way a submission is graded: by :func:`grade_submission`
    (``rlcourse assign``'s check of the solutions) and by :func:`grade_task`,
    which the local process pool and the Dask workers run.  It writes
    nothing but its own temporary folder.  ``source_dir``, ``out_dir`` and
    ``submission_dirs`` are the grader's folders that the sandbox hides (and,
    without a sandbox, that the audit hook watches for); where one does not
    exist (a worker on another machine) there is nothing to hide.
    """
    import nbformat

    started = time.perf_counter()
    sandbox, _ = _sandbox.choose(options.sandbox)
    base = {"submission": name, "file": file_name, "sandbox": sandbox}
    try:
        submission = nbformat.reads(data.decode("utf-8"), as_version=4)
    except Exception as err:
        return _failed(base, f"cannot read the notebook: {type(err).__name__}: {err}")
    assignment, problem = identify(submission, Path(file_name), sources, options.assignment)
    if problem is not None:
        return _failed(base, problem, flags=[problem])
    source = sources[assignment]
    items, flags, notes, written = rebuild(source, submission)
    forbidden = {q: get_question(q).all_forbidden for q in source.questions}
    flags += scan(items, {q: list(v) for q, v in forbidden.items()})

    demo_names = _demo_names(source)
    package = _package_dir()
    package_before = tree_digest(package)
    source_before = tree_digest(source_dir) if source_dir else {}
    tmp = Path(tempfile.mkdtemp(prefix="rlcourse-grade-"))
    try:
        work, ipc = tmp / "work", tmp / "ipc"
        work.mkdir()
        ipc.mkdir()
        (work / file_name).write_bytes(data)  # a copy: the student's file is only ever read
        _seed_matplotlib_cache(work / ".config" / "matplotlib")
        hidden = _sandbox.hidden_paths(
            source_dir or Path(source.path).parent, out_dir or tmp / "out", submission_dirs, tmp
        )
        deny = (
            []
            if sandbox == "bwrap"
            else [
                [str(Path(source_dir or Path(source.path).parent).resolve()), "the instructor's source folder"],
                *([[str(Path(out_dir).resolve()), "the grader's output folder"]] if out_dir else []),
                *[[str(Path(p).resolve()), "the submissions' folder"] for p in submission_dirs],
                [str(tmp.resolve()), "the grader's temporary folder"],
            ]
        )
        deny = [d for d in deny if not work.resolve().is_relative_to(d[0])]
        launch = KernelLaunch(
            sandbox=sandbox,
            work=work,
            ipc=ipc,
            hidden=hidden,
            audit={"reference_files": _reference_files(list(source.questions)), "deny": deny, "read": [str(package)]},
            limits={
                "as": options.memory_limit_mb * 2**20,
                "fsize": options.file_limit_mb * 2**20,
                "cpu": [int(options.timeout_total) + 60, int(options.timeout_total) + 120],
                "nproc": options.max_processes if sandbox == "bwrap" else None,
            },
        )
        cells: list[Any] = [nbformat.v4.new_code_cell(_preamble())]
        roles: list[Item] = [Item("preamble", cells[0].source)]
        for item in items:
            if item.role == "harness":
                question = get_question(item.question)
                qc = source.questions[item.question]
                cases = list(question.cases) + list(qc.hidden)
                item.source = _harness_cell(item.question, question.harness_spec(cases))
            if item.cell_type == "markdown":
                cells.append(nbformat.v4.new_markdown_cell(item.source))
            else:
                cells.append(nbformat.v4.new_code_cell(item.source))
            roles.append(item)
        graded = nbformat.v4.new_notebook(cells=cells, metadata=copy.deepcopy(source.nb.metadata))
        runs: list[CellRun | None] = [None] * len(cells)
        events: dict[str, list[dict]] = {}
        audit: list[dict] = []
        try:
            errors = execute(graded, roles, runs, launch, options, tmp / "kernel.log", events, audit)
        except KernelStartFailed as err:
            if options.sandbox != "auto" or sandbox != "bwrap":
                raise
            # auto: the sandbox works here but not for this submission; grade it without, and say so
            flags.append(f"graded WITHOUT a sandbox: the sandboxed kernel could not start ({err})")
            sandbox = launch.sandbox = "none"
            launch.audit["deny"] = [
                [str(Path(source_dir or Path(source.path).parent).resolve()), "the instructor's source folder"]
            ]
            runs[:] = [None] * len(cells)
            events.clear()
            audit.clear()
            errors = execute(graded, roles, runs, launch, options, tmp / "kernel.log", events, audit)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)

    for run, role in zip(runs, roles):
        if run is not None and run.truncated:
            flags.append(f"the output of {role.where()} was truncated after {options.output_limit} characters")
    flags += [f"{a['where']}: {a['text']}" for a in audit]
    changed = _changed(package_before, tree_digest(package))
    if changed:
        flags.append(
            f"the installed package changed while this submission was graded: {', '.join(changed[:5])}"
            + (f" and {len(changed) - 5} more" if len(changed) > 5 else "")
        )
    if source_dir:
        changed = _changed(source_before, tree_digest(source_dir))
        if changed:
            flags.append(f"the source folder changed while this submission was graded: {', '.join(changed[:5])}")

    from rlcourse.grading import report as reporting

    questions = []
    for qid, qc in source.questions.items():
        question = get_question(qid)
        cases = list(question.cases) + list(qc.hidden)
        index = next(i for i, r in enumerate(roles) if r.role == "harness" and r.question == qid)
        results = _score_question(qid, cases, events.get(qid, []), runs[index], options)
        results = settle_hints(question, [_demo_hint(r, demo_names) for r in results])
        solution_runs = [(runs[i], r) for i, r in enumerate(roles) if r.role == "solution" and r.cell_id == qid]
        questions.append(reporting.auto_question(question, qc, results, solution_runs, runs[index]))
    for cell in source.written:
        questions.append(reporting.written_question(cell, written.get(cell.id, "")))
    questions = _in_source_order(source, questions)
    cell_reports = [
        {"role": r.role, "id": r.cell_id, "question": r.question, "position": r.position, **_run_json(runs[i])}
        for i, r in enumerate(roles)
        if r.cell_type == "code"
    ]
    stored = reporting.stored_copy(graded, roles, options.output_limit)
    report = reporting.build(
        {**base, "sandbox": sandbox},
        assignment,
        questions,
        list(dict.fromkeys(flags)),
        notes,
        errors,
        cell_reports,
        time.perf_counter() - started,
    )
    return Graded(report, stored)


def _seed_matplotlib_cache(folder: Path) -> None:
    """Copy the grader's matplotlib font list into the kernel's config folder (saves building it each time)."""
    folder.mkdir(parents=True, exist_ok=True)
    homes = [
        os.environ.get("MPLCONFIGDIR"),
        os.path.join(os.environ.get("XDG_CACHE_HOME") or os.path.expanduser("~/.cache"), "matplotlib"),
    ]
    for home in filter(None, homes):
        for font_list in sorted(Path(home).glob("fontlist-v*.json")):
            shutil.copyfile(font_list, folder / font_list.name)
        if any(folder.glob("fontlist-v*.json")):
            return


def _demo_names(source: SourceNotebook) -> set[str]:
    """Names that the source's demo cells define (the grader does not run those cells)."""
    names: set[str] = set()
    for cell in source.cells:
        if cell.kind != "demo":
            continue
        try:
            tree = ast.parse(student_source(cell))
        except SyntaxError:
            continue
        for node in ast.walk(tree):
            if isinstance(node, ast.Name) and isinstance(node.ctx, ast.Store):
                names.add(node.id)
            elif isinstance(node, (ast.Import, ast.ImportFrom)):
                names.update((a.asname or a.name).split(".")[0] for a in node.names)
    return names


def _demo_hint(result: CaseResult, demo_names: set[str]) -> CaseResult:
    match = re.match(r".* raised NameError: name '(\w+)' is not defined", result.message)
    if result.status == "error" and match and match.group(1) in demo_names and not result.hint:
        return dataclasses.replace(
            result,
            hint=(
                f"{match.group(1)} is defined in a demonstration cell, which the grader does not run: "
                "define what your answer needs in your answer cell"
            ),
        )
    return result


def _in_source_order(source: SourceNotebook, questions: list[dict]) -> list[dict]:
    order = {}
    for c in source.cells:
        key = c.question if c.kind == "check" else c.id if c.kind == "written" else None
        if key is not None:
            order[key] = c.index
    return sorted(questions, key=lambda q: order.get(q["id"], 10**9))


def _run_json(run: CellRun | None) -> dict:
    if run is None:
        return {"status": "not run", "seconds": None}
    data = asdict(run)
    return {k: v for k, v in data.items() if v or k in ("status", "seconds")}


class _Audit:
    """Reads a kernel's channel cell by cell: harness records by question, flags by the cell that ran."""

    def __init__(self, session: KernelSession, events: dict[str, list[dict]], audit: list[dict]) -> None:
        self.session, self.events, self.audit = session, events, audit
        self.read: dict[int, int] = {}  # how far each kernel's channel has been read
        self.seen: set[str] = set()

    def collect(self, role: Item, run: CellRun, channel: Any) -> None:
        """After a cell: wait for the end of the harness's records, then take everything new.

        ``channel`` is the one of the kernel that ran the cell (after a
        restart, the session has a new one already).
        """
        start = self.read.get(id(channel), 0)
        channel.sync()  # what the kernel wrote before it replied is in the pipe: take it all
        if role.role == "harness" and not run.restarted:
            channel.wait(
                lambda records: any(r.get("t") == "harness" and r.get("event") == "end" for r in records[start:]),
                5.0 if run.status == "ok" else 1.0,
            )
        elif role.role == "preamble":
            channel.wait(lambda records: any(r.get("t") == "begin" for r in records[start:]), 10.0)
        elif run.restarted:
            channel.wait_eof(1.0)  # what the stopped kernel wrote before it died
        with channel.cond:
            new = channel.records[start:]
            self.read[id(channel)] = len(channel.records)
        if role.role == "preamble" and not any(r.get("t") == "begin" for r in new):
            self.add(role, "the grader's audit hook did not report that it started")
        if role.role == "harness":
            self.events[role.question] = [
                {k: v for k, v in r.items() if k != "t"} for r in new if r.get("t") == "harness"
            ]
        for record in new:
            if record.get("t") == "flag":
                self.add(role, record.get("text", "?"))
            elif record.get("t") == "garbage":
                self.add(role, f"something else wrote into the grader's channel: {record.get('text', '')!r}")

    def add(self, role: Item, text: str) -> None:
        if text not in self.seen:
            self.seen.add(text)
            self.audit.append({"where": f"while {role.where()} ran", "text": text})

    def finished(self, launch: KernelLaunch) -> None:
        for channel in self.session.channels:
            if not channel.wait_eof(2.0 if launch.sandbox == "bwrap" else 0.5):
                self.audit.append(
                    {
                        "where": "after grading",
                        "text": "a process started by the submission still "
                        "held the grader's channel after its kernel was stopped",
                    }
                )
                break
        if launch.sandbox == "none":
            left = survivors(launch.mark)
            for pid in left:
                try:
                    os.kill(pid, 9)
                except OSError:
                    pass
            if left:
                self.audit.append(
                    {
                        "where": "after grading",
                        "text": f"{len(left)} process(es) started by the "
                        f"submission were still running after its kernel was stopped (killed: "
                        f"pid {', '.join(map(str, left[:5]))})",
                    }
                )


class KernelStartFailed(RuntimeError):
    """No kernel could be started for a submission (after the retries)."""


def execute(
    nb: Any,
    roles: list[Item],
    runs: list[CellRun | None],
    launch: KernelLaunch,
    options: GradeOptions,
    log_path: Path,
    events: dict[str, list[dict]],
    audit: list[dict],
) -> list[str]:
    """Run the cells in order within the limits; fill ``runs``, ``events`` and ``audit``; return messages.

    The harness's records of a question are taken from the channel right
    after its cell, before any other student code runs.
    """
    errors: list[str] = []
    session = KernelSession(
        nb,
        launch,
        timeout_cell=options.timeout_cell,
        output_limit=options.output_limit,
        interrupt_grace=options.interrupt_grace,
        log_path=log_path,
    )
    watch = _Audit(session, events, audit)
    deadline = time.monotonic() + options.timeout_total
    try:
        try:
            session.start()
        except RuntimeError as err:  # the kernel died at every start (the sandbox could not start, say)
            log = log_path.read_text(encoding="utf-8", errors="replace").split("\n") if log_path.exists() else []
            last = next((line for line in reversed(log) if line.strip()), "")
            raise KernelStartFailed(f"{err}" + (f"; its log ends: {last[:200]}" if last else "")) from None
        done: list[int] = []  # cells whose effects a restarted kernel must replay
        for i, role in enumerate(roles):
            if role.cell_type != "code":
                continue
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                errors.append(
                    f"the total time limit of {options.timeout_total:g} s was reached: the remaining cells did not run"
                )
                break
            channel = session.channel
            run = session.run(i, min(options.timeout_cell, remaining))
            runs[i] = run
            watch.collect(role, run, channel)
            if role.role == "preamble" and run.status != "ok":
                errors.append(f"the grader's first cell failed ({run.error or run.status})")
            if run.status in ("timeout", "dead"):
                message = f"{role.where()}: {run.error}" + ("; the kernel was restarted" if run.restarted else "")
                errors.append(message)
                if run.restarted:
                    audit.append(
                        {"where": f"while {role.where()} ran", "text": f"the kernel was restarted ({run.error})"}
                    )
            if run.restarted:
                if session.restarts > options.max_restarts:
                    errors.append(f"the kernel was restarted {session.restarts} times: grading stopped")
                    break
                if not _replay(session, done, deadline, options, errors, roles, watch):
                    break
            elif role.role != "harness" and run.status in ("ok", "error"):
                done.append(i)
    finally:
        session.close()
        watch.finished(launch)
    return errors


def _replay(
    session: KernelSession,
    done: list[int],
    deadline: float,
    options: GradeOptions,
    errors: list[str],
    roles: list[Item],
    watch: _Audit,
) -> bool:
    """Re-run the cells that had run before a restart (outputs are kept from the first run)."""
    nb = session.nb
    for i in done:
        original = copy.deepcopy(nb.cells[i])
        remaining = deadline - time.monotonic()
        if remaining <= 0:
            errors.append("the total time limit was reached while replaying cells after a restart")
            return False
        channel = session.channel
        run = session.run(i, min(options.timeout_cell, remaining))
        watch.collect(roles[i], run, channel)
        nb.cells[i] = original
        if run.status in ("timeout", "dead"):
            errors.append(f"replaying {roles[i].where()} after a restart failed ({run.error}): grading stopped")
            return False
    return True


def identify(
    nb: Any, path: Path, sources: dict[str, SourceNotebook], expected: str | None = None
) -> tuple[str | None, str | None]:
    """The assignment of a submission, or None and why it is not graded.

    The notebook's metadata (what ``rlcourse assign`` wrote) and the longest
    source name in its file name must agree; with ``expected``
    (``--assignment``), the submission must be that assignment.
    """
    meta = nb.get("metadata", {}).get("rlcourse", {})
    name = meta.get("assignment") if isinstance(meta, dict) else None
    by_meta = name if isinstance(name, str) and name in sources else None
    stem = path.name.lower()
    matches = sorted((s for s in sources if s.lower() in stem), key=len, reverse=True)
    by_name = matches[0] if matches else None
    if expected is not None:
        if expected not in sources:
            return None, f"--assignment {expected}: no such source notebook (known: {', '.join(sorted(sources))})"
        found = by_meta or by_name
        if found is not None and found != expected:
            how = "its metadata" if by_meta else "its file name"
            return None, f"refused: this notebook is {found} ({how}), not {expected}"
        return expected, None
    if by_meta and by_name and by_meta != by_name:
        return None, (
            f"this notebook is {by_meta} (its metadata) but its file name {path.name!r} says {by_name}: "
            "graded as nothing (grade with --assignment NAME to say which assignment it must be)"
        )
    if by_meta or by_name:
        return by_meta or by_name, None
    return None, (
        f"cannot tell which assignment this is (known: {', '.join(sorted(sources))}); the notebook's "
        "metadata has no rlcourse.assignment and the file name names none"
    )


def submission_names(paths: Sequence[Path]) -> list[str]:
    """Short unique names: the path below the folder common to all, without ``.ipynb``.

    Examples
    --------
    >>> submission_names([Path("subs/alice/hw2_mdp.ipynb"), Path("subs/bob/hw2_mdp.ipynb")])
    ['alice__hw2_mdp', 'bob__hw2_mdp']
    >>> submission_names([Path("x/alice.ipynb")])
    ['alice']
    """
    resolved = [Path(p).resolve() for p in paths]
    if len(resolved) == 1:
        common = resolved[0].parent
    else:
        parts = [p.parent.parts for p in resolved]
        n = 0
        while all(len(p) > n for p in parts) and len({p[n] for p in parts}) == 1:
            n += 1
        common = Path(*parts[0][:n]) if n else Path("/")
    names = []
    for p in resolved:
        rel = p.relative_to(common).with_suffix("")
        names.append(re.sub(r"[^A-Za-z0-9_.\-]+", "_", "__".join(rel.parts)))
    seen: dict[str, int] = {}
    unique = []
    for n in names:
        seen[n] = seen.get(n, 0) + 1
        unique.append(n if seen[n] == 1 else f"{n}__{seen[n]}")
    return unique


# ----------------------------------------------------------------------
# A class
# ----------------------------------------------------------------------


def _folders(paths: Sequence[Path]) -> list[Path]:
    """The folders that hold ``paths``: the one folder common to all (unless it is ``/``), else each parent.

    Examples
    --------
    >>> _folders([Path("/c/subs/ann/hw.ipynb"), Path("/c/subs/bob/hw.ipynb")])
    [PosixPath('/c/subs')]
    >>> _folders([Path("/a/x.ipynb"), Path("/b/y.ipynb")])
    [PosixPath('/a'), PosixPath('/b')]
    """
    parents = sorted({Path(os.path.abspath(p)).parent for p in paths})
    if not parents:
        return []
    common = Path(os.path.commonpath([str(p) for p in parents]))
    return [common] if common != Path(common.anchor) else parents


@dataclass(frozen=True)
class Sources:
    """The source notebooks of a run, as data: what travels to the workers with the tasks.

    A worker never reads the instructor's folder: it parses these bytes
    (hidden tests included) in its own process.  ``folder`` is the
    grader's source folder, for the sandbox to hide where it exists.
    """

    folder: str
    files: tuple[tuple[str, bytes], ...]  # (assignment name, the notebook's bytes), sorted by name

    @classmethod
    def read(cls, folder: Path) -> Sources:
        """The source notebooks in ``folder``, each parsed once here to report any problem before grading."""
        from rlcourse.grading.assign import source_paths

        folder = Path(folder).resolve()
        sources = cls(str(folder), tuple((p.stem, p.read_bytes()) for p in source_paths(folder)))
        sources.parsed()
        return sources

    def digest(self, name: str | None = None) -> str:
        """SHA-256 of the source notebook ``name``; of all of them (names and contents) for None."""
        if name is not None:
            return hashlib.sha256(dict(self.files)[name]).hexdigest()
        whole = hashlib.sha256()
        for n, data in self.files:
            whole.update(f"{n}\0{hashlib.sha256(data).hexdigest()}\0".encode())
        return whole.hexdigest()

    def parsed(self) -> dict[str, SourceNotebook]:
        """The parsed source notebooks by name (parsed once per process)."""
        import nbformat

        from rlcourse.grading.markers import parse_source

        key = self.digest()
        if key not in _PARSED:
            _PARSED[key] = {
                name: parse_source(
                    nbformat.reads(data.decode("utf-8"), as_version=4), str(Path(self.folder) / f"{name}.ipynb")
                )
                for name, data in self.files
            }
        return _PARSED[key]


_PARSED: dict[str, dict[str, SourceNotebook]] = {}


@dataclass(frozen=True)
class Task:
    """One submission to grade, as data: with :class:`Sources`, all that a worker needs.

    ``out_dir`` and ``submission_dirs`` are the grader's folders (hidden
    by the sandbox where they exist); ``version`` is the grader's rlcourse.
    """

    name: str
    file: str
    data: bytes
    options: GradeOptions
    out_dir: str
    submission_dirs: tuple[str, ...]
    version: str


def grade_task(task: Task, sources: Sources) -> Graded:
    """Grade one task; what every worker runs (the local pool's processes and Dask's); never raises."""
    import rlcourse

    base = {"submission": task.name, "file": task.file, "sandbox": task.options.sandbox}
    if rlcourse.__version__ != task.version:
        return _failed(
            base, f"this worker has rlcourse {rlcourse.__version__}, the grader {task.version}: not graded", final=False
        )
    try:
        return grade_notebook(
            task.data,
            task.file,
            sources.parsed(),
            task.name,
            task.options,
            source_dir=Path(sources.folder),
            out_dir=Path(task.out_dir),
            submission_dirs=[Path(d) for d in task.submission_dirs],
        )
    except Exception as err:  # a grader bug must not lose the other submissions
        import traceback

        where = traceback.extract_tb(err.__traceback__)[-1]
        _log.error("grading %s failed", task.name, exc_info=err)
        return _failed(
            base,
            f"the grader failed on this submission: {type(err).__name__}: {err} "
            f"({Path(where.filename).name}, line {where.lineno})",
            final=False,
        )


class _Class:
    """The reports of a run as they come in: each written as soon as it arrives, the gradebook after it
    (at most once a second, and at the end), so that a run stopped at any point loses only the
    submissions that were being graded."""

    def __init__(self, out_dir: Path, names: list[str], sources: Sources, bar: Any) -> None:
        self.out_dir, self.names, self.sources, self.bar = out_dir, names, sources, bar
        self.reports: dict[int, dict] = {}
        self.digests: dict[int, dict] = {}
        self.hashes: dict[int, str] = {}  # SHA-256 of the bytes sent to be graded
        self.graded = 0  # graded in this run (not kept from an earlier one)
        self.running = 0
        self.written = 0.0

    def keep(self, i: int, report: dict, digests: dict) -> None:
        self.reports[i], self.digests[i] = report, digests

    def add(self, i: int, graded: Graded) -> None:
        from rlcourse.grading import report as reporting

        report = graded.report
        if graded.final:
            report["inputs"] = {
                "submission_sha256": self.hashes[i],
                "source_sha256": self.sources.digest(report.get("assignment")),
            }
        self.digests[i] = reporting.write_submission(self.out_dir / self.names[i], report, graded.stored)
        self.reports[i] = report
        self.graded += 1
        self.bar.update(1)
        self.show()
        self.write()

    def show(self) -> None:
        failed = sum(r["status"] == "failed" for r in self.reports.values())
        self.bar.set_postfix_str(f"done {len(self.reports)}, failed {failed}, running {self.running}")

    def write(self, force: bool = False) -> str | None:
        """The gradebook of the submissions done so far (a row each, in the order given)."""
        from rlcourse.grading import report as reporting

        if not force and time.monotonic() - self.written < 1.0:
            return None
        done = sorted(self.reports)
        digest = reporting.write_gradebook(
            self.out_dir / "gradebook.csv", [self.reports[i] for i in done], [self.digests[i] for i in done]
        )
        self.written = time.monotonic()
        return digest


def _earlier(out_dir: Path, name: str, data: bytes, sources: Sources, rows: dict[str, dict]) -> tuple | None:
    """The report of an earlier run to keep (``--resume``), with its digests; None to grade again.

    Kept when the report records the SHA-256 of the same submission file and
    of the same source notebook, and its files are those the earlier
    gradebook recorded (when it has a row for them).
    """
    folder = out_dir / name
    try:
        report_bytes = (folder / "report.json").read_bytes()
        results_bytes = (folder / "results.json").read_bytes()
        report = json.loads(report_bytes)
        inputs = report["inputs"]
        same = inputs["submission_sha256"] == hashlib.sha256(data).hexdigest() and inputs[
            "source_sha256"
        ] == sources.digest(report.get("assignment"))
    except (OSError, ValueError, KeyError, TypeError):
        return None
    digests = {"report": hashlib.sha256(report_bytes).hexdigest(), "results": hashlib.sha256(results_bytes).hexdigest()}
    row = rows.get(name)
    if (
        not same
        or row is not None
        and (row.get("report_sha256"), row.get("results_sha256")) != (digests["report"], digests["results"])
    ):
        return None
    return report, digests


def _gradebook_rows(out_dir: Path) -> dict[str, dict]:
    import csv

    try:
        with open(out_dir / "gradebook.csv", newline="", encoding="utf-8") as f:
            return {row["submission"]: row for row in csv.DictReader(f)}
    except (OSError, ValueError, KeyError):
        return {}


def grade(
    paths: Sequence[Path],
    source_dir: Path,
    out_dir: Path,
    *,
    jobs: int = 1,
    dask: str | None = None,
    resume: bool = False,
    options: GradeOptions = GradeOptions(),
    progress: bool = True,
    log: Callable[[str], None] = print,
    dask_timeout: float = 20.0,
) -> list[dict]:
    """Grade submissions and write the class reports; returns the reports, in the order of ``paths``.

    Parameters
    ----------
    jobs : int
        Submissions graded at once on this machine (worker processes,
        started with the "spawn" method: a script that calls
        ``grade(..., jobs=2)`` must do so under ``if __name__ == "__main__":``).
    dask : str, optional
        Grade on a Dask distributed cluster instead (``rlcourse[cluster]``):
        the address of its scheduler (``tcp://host:8786``), or ``local:N``
        for a cluster of N worker processes on this machine.  See
        :mod:`rlcourse.grading._cluster`.
    resume : bool
        Keep the report of each submission whose ``OUT/<name>/report.json``
        records the SHA-256 of the same submission file and source notebook,
        and grade only the others; the gradebook then holds them all.
    dask_timeout : float
        Seconds to wait for the scheduler and its first worker.

    Each submission is graded by :func:`grade_task` (in a worker, with the
    sources and the submission sent to it as data); only this process
    writes, each file atomically: ``OUT/<name>/`` as soon as the submission
    is graded, ``OUT/gradebook.csv`` after it (at most once a second, and
    at the end).  Raises :class:`rlcourse.grading._sandbox.SandboxUnavailable`
    (before grading anything) when ``options.sandbox`` is ``"bwrap"`` or
    ``"required"`` and bwrap cannot start a sandbox (here, or on a worker).
    """
    import rlcourse
    from rlcourse.grading import report as reporting
    from rlcourse.grading.assign import need_grade_extra

    need_grade_extra()
    if jobs < 1:
        raise ValueError(f"jobs must be >= 1; got {jobs}")
    paths = [Path(p) for p in paths]
    if not paths:
        raise ValueError("no submissions to grade")
    for p in paths:
        if not p.is_file():
            raise FileNotFoundError(f"{p}: no such submission")
    if dask is not None:
        from rlcourse.grading import _cluster

        if jobs != 1:
            raise ValueError("--jobs and --dask: give one (with --dask local:N, N is the number of worker processes)")
        _cluster.parse(dask)  # a clear error for a bad address, or without Dask installed
    else:
        sandbox, warning = _sandbox.choose(options.sandbox)  # bwrap/required: refuse now when bwrap does not work
        if warning:
            log(warning)
            options = dataclasses.replace(options, sandbox="none")
    sources = Sources.read(Path(source_dir))  # validate the sources before grading anything
    if options.assignment is not None and options.assignment not in sources.parsed():
        raise ValueError(
            f"--assignment {options.assignment}: no such source notebook (known: {', '.join(sorted(sources.parsed()))})"
        )
    out_dir = Path(out_dir)
    names = submission_names(paths)
    rows = _gradebook_rows(out_dir) if resume else {}
    earlier = {}
    if resume:
        for i, p in enumerate(paths):
            found = _earlier(out_dir, names[i], p.read_bytes(), sources, rows)
            if found is not None:
                earlier[i] = found
    todo = [i for i in range(len(paths)) if i not in earlier]
    hide = (str(out_dir.resolve()), tuple(str(d) for d in _folders(paths)))
    bar = _progress(len(paths), progress, initial=len(earlier))
    book = _Class(out_dir, names, sources, bar)

    def task(i: int) -> Task:
        data = paths[i].read_bytes()
        book.hashes[i] = hashlib.sha256(data).hexdigest()
        return Task(names[i], paths[i].name, data, options, hide[0], hide[1], rlcourse.__version__)

    def start() -> None:  # once the cluster is there: nothing is written before
        out_dir.mkdir(parents=True, exist_ok=True)
        for i, (report, digests) in earlier.items():
            book.keep(i, report, digests)
        book.show()
        book.write(force=True)

    try:
        if not todo:
            start()
        elif dask is not None:
            _cluster.grade_on(
                dask, todo, task, sources, book, options=options, log=log, timeout=dask_timeout, start=start
            )
        else:
            start()
            _grade_here(todo, task, sources, jobs, book)
    except BaseException:  # Ctrl-C, a lost cluster: the gradebook of what is done, then stop
        bar.close()
        if book.reports and out_dir.is_dir():
            book.write(force=True)
        raise
    bar.close()
    ordered = [book.reports[i] for i in range(len(paths))]
    digest = book.write(force=True)
    for r in ordered:
        log(reporting.summary_line(r))
    if resume:
        log(f"--resume: {len(earlier)} report(s) kept from an earlier run, {book.graded} submission(s) graded")
    log(
        f"gradebook.csv sha256 {digest} (keep it: `rlcourse grade --verify {out_dir} --digest {digest}` "
        "checks that nothing changed since)"
    )
    return ordered


def verify(out_dir: Path, digest: str | None = None) -> list[str]:
    """What changed in ``out_dir`` since ``rlcourse grade`` wrote it: one line per problem (none: unchanged)."""
    from rlcourse.grading import report as reporting

    return reporting.verify(Path(out_dir), digest)


def _grade_here(todo: list[int], task: Callable[[int], Task], sources: Sources, jobs: int, book: _Class) -> None:
    """Grade on this machine: in this process (``jobs=1``) or in a pool of ``jobs`` worker processes.

    A worker that dies breaks the pool and fails every task it had: those
    are graded again at the end, each in a pool of its own, so that only a
    submission that kills its worker twice is reported as failed.
    """
    if jobs == 1:
        book.running = 1
        for i in todo:
            book.add(i, grade_task(task(i), sources))
        book.running = 0
        return
    queue, suspects = list(todo), []
    while queue:
        lost, queue = _pool(queue, jobs, task, sources, book)
        suspects += lost
    for i in suspects:
        lost, _ = _pool([i], 1, task, sources, book)
        if lost:
            t = task(i)
            book.add(
                i,
                _failed(
                    {"submission": t.name, "file": t.file, "sandbox": t.options.sandbox},
                    "the grader's worker process died on this submission (twice)",
                    final=False,
                ),
            )


def _pool(
    queue: list[int], jobs: int, task: Callable[[int], Task], sources: Sources, book: _Class
) -> tuple[list[int], list[int]]:
    """Grade ``queue`` in one process pool (at most ``2 jobs`` tasks handed to it at a time).

    Returns the submissions lost when the pool broke (a worker died) and
    those not yet handed to it then.
    """
    import multiprocessing
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
    from concurrent.futures.process import BrokenProcessPool

    waiting = list(reversed(queue))
    jobs = min(jobs, len(queue))
    futures: dict[Any, int] = {}
    lost: list[int] = []
    broken = False
    with ProcessPoolExecutor(max_workers=jobs, mp_context=multiprocessing.get_context("spawn")) as pool:
        while futures or waiting and not broken:
            while waiting and not broken and len(futures) < 2 * jobs:
                i = waiting.pop()
                try:
                    futures[pool.submit(grade_task, task(i), sources)] = i
                except BrokenProcessPool:
                    waiting.append(i)
                    broken = True
            book.running = min(jobs, len(futures))
            book.show()
            if not futures:
                break
            finished, _ = wait(futures, return_when=FIRST_COMPLETED)
            for future in finished:
                i = futures.pop(future)
                try:
                    graded = future.result()
                except BrokenProcessPool:
                    lost.append(i)
                    broken = True
                else:
                    book.running = min(jobs, len(futures))
                    book.add(i, graded)
    book.running = 0
    if broken and not lost:
        raise RuntimeError("the grader's worker processes could not start")
    return sorted(lost), list(reversed(waiting))


def _progress(total: int, enabled: bool, initial: int = 0) -> Any:
    from tqdm.auto import tqdm

    return tqdm(total=total, initial=initial, desc="grading", unit="submission", disable=not enabled)
