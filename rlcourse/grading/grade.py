"""``rlcourse grade``: grade submitted notebooks in fresh kernels, in parallel, robustly.

For each submission (a notebook):

1. **Identify** its assignment from the metadata ``rlcourse assign`` wrote
   (``metadata.rlcourse.assignment``), falling back to the file name.
2. **Rebuild** the notebook to run from the *source* notebook's structure:
   the student's solution cells (matched by their ``rlcourse`` id), the
   student's own extra cells (kept after the cell they followed), and the
   instructor's setup and check cells from the source; demo cells
   (pictures) are not run, as they would only call a broken function
   again.  An edited or deleted check or setup cell gains nothing and is
   flagged; duplicated, moved, retyped or unknown cells are flagged, never
   fatal.  The student's file is never modified: the grader works on a copy
   in a temporary folder.
3. **Execute** it cell by cell in a fresh kernel, with a per-cell and a
   total time limit.  The first cell, injected by the grader, sets a memory
   limit (``RLIMIT_AS``, soft and hard) and nothing else.  A cell that runs
   too long is interrupted (the kernel is restarted if the interrupt does
   not stop it); a kernel that dies (``os._exit``, a crash, memory) is
   restarted and the cells that ran before are replayed; the remaining
   questions are then graded as usual, those whose code could not run
   score 0 with the reason.
4. **Test.**  In place of each check cell, an injected harness cell (the
   source of :mod:`rlcourse.grading._harness`) calls the student's function
   on the public and hidden cases and appends the *raw answers* (JSON) to a
   file in the grader's temporary folder.  The comparison with the expected
   answers, computed from the package's reference implementation, happens
   afterwards **in the grader's process** (:func:`rlcourse.grading.
   questions.evaluate_case`): redefining ``check``, monkeypatching
   ``rlcourse.grading`` in the kernel or printing "passed" changes nothing.
   A function that is, wraps or calls the package's reference scores 0 for
   that question and is flagged.
5. **Report** (:mod:`rlcourse.grading.report`): ``OUT/<name>/report.json``,
   ``OUT/<name>/results.json`` (Gradescope), ``OUT/<name>/graded.ipynb`` (the
   executed copy, long outputs truncated) and ``OUT/gradebook.csv``.

Submissions are graded in parallel with a process pool (``jobs``); each has
its own kernel, and a submission that breaks anything only loses its own
points.  This is not a security sandbox: a submission runs with the
grader's user rights (file system, network), so grade untrusted work inside
a container or a throw-away account.
"""

from __future__ import annotations

import ast
import copy
import json
import logging
import math
import re
import shutil
import tempfile
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from rlcourse.grading.markers import SourceNotebook, student_source
from rlcourse.grading._cases import Case
from rlcourse.grading.questions import CaseResult, evaluate_case, get_question

__all__ = ["GradeOptions", "grade", "grade_submission", "submission_names"]

_log = logging.getLogger("rlcourse.grading.kernel")
_log.addHandler(logging.NullHandler())
_log.propagate = False

HARNESS_FILE = Path(__file__).with_name("_harness.py")
INJECTED = "# rlcourse grader"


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
    """

    timeout_cell: float = 60.0
    timeout_total: float = 600.0
    memory_limit_mb: int = 2048
    output_limit: int = 100_000
    interrupt_grace: float = 5.0
    max_restarts: int = 4

    def __post_init__(self) -> None:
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
    for cell in submission.get("cells", []):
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

    def add_extras(key: str | None) -> None:
        for cell in extras.get(key, []):
            if cell.get("cell_type") == "code":
                items.append(Item("student", _text(cell)))

    add_extras(None)
    for src in source.cells:
        if src.id is None:
            continue
        subs = by_id.get(src.id, [])
        if len(subs) > 1 and src.kind != "demo":  # copying a demonstration to play with it is fine
            flags.append(f"cell {src.id!r} appears {len(subs)} times"
                         + (" (all copies were run, in order)" if src.kind == "solution" else ""))
        if src.kind in ("setup", "check", "demo"):
            given = student_source(src)
            if src.kind != "demo":
                if not subs:
                    flags.append(f"{src.kind} cell {src.id!r} deleted (the grader used its own copy)")
                elif any(_text(c).strip() != given.strip() or c.get("cell_type") != "code" for c in subs):
                    flags.append(f"{src.kind} cell {src.id!r} edited (the grader used its own copy)")
            if src.kind == "check":
                items.append(Item("harness", "", src.id, src.question))
            elif src.kind == "setup":
                items.append(Item("setup", given, src.id))
            # demo cells (pictures, explorations) are not run: they would only call the
            # student's functions again, multiplying the cost of a broken one
        elif src.kind == "solution":
            if not subs:
                flags.append(f"solution cell {src.id!r} deleted")
            for cell in subs:
                if cell.get("cell_type") != "code":
                    flags.append(f"solution cell {src.id!r} changed from code to {cell.get('cell_type')} (not run)")
                else:
                    items.append(Item("solution", _text(cell), src.id))
        elif src.kind == "written":
            if not subs:
                flags.append(f"written answer {src.id!r} deleted")
            if any(c.get("cell_type") != "markdown" for c in subs):
                flags.append(f"written answer {src.id!r} changed from markdown to code (its text is reported as is)")
            written[src.id] = "\n\n".join(_text(c) for c in subs)
            items.append(Item("written", written[src.id], src.id, cell_type="markdown"))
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
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)) and node.name == "check" \
                    or isinstance(node, ast.Name) and node.id == "check" and isinstance(node.ctx, ast.Store):
                flags.append("redefines check (ignored: the grader runs its own tests)")
            elif isinstance(node, ast.ImportFrom) and (node.module or "").startswith("rlcourse"):
                module = node.module or ""
                for alias in node.names:
                    if module.startswith("rlcourse.grading") and (module != "rlcourse.grading" or alias.name != "check"):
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
# Running cells
# ----------------------------------------------------------------------


@dataclass
class CellRun:
    status: str  # ok | error | timeout | dead | skipped
    seconds: float = 0.0
    error: str = ""
    restarted: bool = False
    truncated: bool = False


class KernelSession:
    """A kernel driven cell by cell through nbclient, with time and output limits."""

    def __init__(self, nb: Any, cwd: Path, options: GradeOptions, log_path: Path) -> None:
        from rlcourse.grading._kernel import install_nbclient_stall_fix

        install_nbclient_stall_fix()
        self.nb, self.cwd, self.options, self.log_path = nb, cwd, options, log_path
        self.client: Any = None
        self.restarts = 0
        self.reply: dict | None = None

    def _executed(self, cell: Any, cell_index: int, execute_reply: dict) -> None:
        self.reply = execute_reply.get("content", {})

    def start(self) -> None:
        from rlcourse.grading._kernel import retry_kernel_start

        client = _client_class()(
            self.nb,
            timeout=int(math.ceil(self.options.timeout_cell)),
            kernel_name="python3",
            resources={"metadata": {"path": str(self.cwd)}},
            allow_errors=True,
            record_timing=False,
            shutdown_kernel="immediate",
            interrupt_on_timeout=False,
            log=_log,
        )
        client.output_limit = self.options.output_limit
        client.on_cell_executed = self._executed

        def boot() -> None:
            with open(self.log_path, "ab") as log:
                client.km = client.create_kernel_manager()
                client.start_new_kernel(stdout=log, stderr=log)
                client.start_new_kernel_client()

        retry_kernel_start(boot)()
        self.client = client

    def close(self) -> None:
        if self.client is not None:
            try:
                self.client._cleanup_kernel()
            except Exception:  # the kernel may be gone already
                pass
            self.client = None

    def restart(self) -> None:
        self.restarts += 1
        self.close()
        self.start()

    def run(self, index: int, timeout: float) -> CellRun:
        """Execute cell ``index`` of the notebook; never raises for the submission's faults."""
        from jupyter_core.utils import run_sync
        from nbclient.exceptions import CellTimeoutError, DeadKernelError

        client = self.client
        cell = self.nb.cells[index]
        client.timeout = max(1, int(math.ceil(timeout)))
        client.reset_output_count(index)
        self.reply = None
        start = time.perf_counter()
        try:
            client.execute_cell(cell, index)
        except CellTimeoutError:
            run = CellRun("timeout", error=f"did not finish within {client.timeout} s")
            try:
                run_sync(client.km.interrupt_kernel)()
                stopped = run_sync(self._wait_for_reply)(self.options.interrupt_grace)
            except Exception:
                stopped = False
            if not stopped:
                self.restart()
                run.restarted = True
        except DeadKernelError:
            run = CellRun("dead", error="the kernel died", restarted=True)
            self.restart()
        except Exception as err:  # the connection to the kernel broke some other way: start afresh
            run = CellRun("dead", error=f"the kernel stopped answering ({type(err).__name__})", restarted=True)
            self.restart()
        else:
            reply = self.reply or {}
            if reply.get("status") == "error":
                run = CellRun("error", error=f"{reply.get('ename', '?')}: {reply.get('evalue', '')}"[:300])
            else:
                run = CellRun("ok")
        run.seconds = time.perf_counter() - start
        run.truncated = index in client.truncated
        return run

    async def _wait_for_reply(self, grace: float) -> bool:
        """After an interrupt: wait for the interrupted cell's reply (the kernel is responsive again)."""
        deadline = time.monotonic() + grace
        while time.monotonic() < deadline:
            try:
                msg = await self.client.kc.shell_channel.get_msg(timeout=max(0.05, deadline - time.monotonic()))
            except Exception:
                return False
            if msg.get("msg_type") == "execute_reply":
                return True
        return False


_CLIENT_CLASS = None


def _client_class():
    """NotebookClient that keeps at most ``output_limit`` characters of output per cell."""
    global _CLIENT_CLASS
    if _CLIENT_CLASS is not None:
        return _CLIENT_CLASS
    import nbformat
    from nbclient import NotebookClient

    class CappedClient(NotebookClient):
        output_limit = 100_000

        def reset_output_count(self, index: int) -> None:
            if not hasattr(self, "_used"):
                self._used, self.truncated = {}, set()
            self._used[index] = 0
            self.truncated.discard(index)

        def output(self, outs, msg, display_id, cell_index):  # noqa: ANN001
            content = msg.get("content", {})
            size = len(content.get("text", "")) + sum(len(str(v)) for v in content.get("data", {}).values()) \
                + sum(len(line) for line in content.get("traceback", []))
            used = self._used.get(cell_index, 0) + size
            self._used[cell_index] = used
            if used > self.output_limit:
                if cell_index not in self.truncated:
                    self.truncated.add(cell_index)
                    outs.append(nbformat.v4.new_output(
                        "stream", name="stderr",
                        text=f"\n[{INJECTED}: output truncated after {self.output_limit} characters]\n"))
                return None
            return super().output(outs, msg, display_id, cell_index)

    _CLIENT_CLASS = CappedClient
    return CappedClient


# ----------------------------------------------------------------------
# One submission
# ----------------------------------------------------------------------


def _preamble(options: GradeOptions) -> str:
    limit = options.memory_limit_mb * 1024 * 1024
    return (
        f"{INJECTED}: a memory limit for this kernel (injected; not part of the submission)\n"
        "import resource as _rlcourse_resource\n"
        f"_rlcourse_resource.setrlimit(_rlcourse_resource.RLIMIT_AS, ({limit}, {limit}))\n"
        "del _rlcourse_resource\n"
    )


def _harness_cell(question: str, spec: dict, results: Path) -> str:
    return (
        f"{INJECTED}: the tests of {question} (injected in place of the check cell; not part of the submission)\n"
        "_rlcourse_harness = {'__name__': 'rlcourse_harness'}\n"
        f"exec(compile({HARNESS_FILE.read_text(encoding='utf-8')!r}, '<rlcourse harness>', 'exec'), _rlcourse_harness)\n"
        f"_rlcourse_harness['run'](globals(), {json.dumps(spec)!r}, {str(results)!r})\n"
        "del _rlcourse_harness\n"
    )


def _read_events(path: Path) -> list[dict]:
    if not path.exists():
        return []
    events = []
    for line in path.read_text(encoding="utf-8", errors="replace").splitlines():
        try:
            events.append(json.loads(line))
        except json.JSONDecodeError:
            break  # a line cut short by a crash
    return events


def _score_question(question_id: str, cases: list[Case], events: list[dict], run: CellRun | None,
                    options: GradeOptions) -> list[CaseResult]:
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
        if record is not None and record.get("status") == "error" and record["error"].get("type") == "KeyboardInterrupt":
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


def grade_submission(path: Path, sources: dict[str, SourceNotebook], out_dir: Path, name: str,
                     options: GradeOptions = GradeOptions()) -> dict:
    """Grade one submission and write ``out_dir/name/``; returns the report (see :mod:`report`)."""
    import nbformat

    from rlcourse.grading import report as reporting

    started = time.perf_counter()
    path = Path(path)
    base = {"submission": name, "file": path.name}
    try:
        text = path.read_text(encoding="utf-8")
        submission = nbformat.reads(text, as_version=4)
    except Exception as err:
        report = reporting.failed(base, f"cannot read the notebook: {type(err).__name__}: {err}")
        reporting.write_submission(out_dir / name, report, None)
        return report
    assignment = identify(submission, path, sources)
    if assignment is None:
        known = ", ".join(sorted(sources))
        report = reporting.failed(base, f"cannot tell which assignment this is (known: {known}); "
                                        "the notebook's metadata has no rlcourse.assignment and the file name "
                                        "names none")
        reporting.write_submission(out_dir / name, report, None)
        return report
    source = sources[assignment]
    items, flags, notes, written = rebuild(source, submission)
    forbidden = {q: get_question(q).all_forbidden for q in source.questions}
    flags += scan(items, {q: list(v) for q, v in forbidden.items()})

    demo_names = _demo_names(source)
    with tempfile.TemporaryDirectory(prefix="rlcourse-grade-") as tmp:
        tmp = Path(tmp)
        work, results_dir = tmp / "work", tmp / "results"
        work.mkdir()
        results_dir.mkdir()
        shutil.copyfile(path, work / path.name)  # the student's file is only ever read
        cells: list[Any] = [nbformat.v4.new_code_cell(_preamble(options))]
        roles: list[Item] = [Item("preamble", cells[0].source)]
        result_files: dict[str, Path] = {}
        for item in items:
            if item.role == "harness":
                question = get_question(item.question)
                qc = source.questions[item.question]
                cases = list(question.cases) + list(qc.hidden)
                result_files[item.question] = results_dir / f"{item.question}.jsonl"
                item.source = _harness_cell(item.question, question.harness_spec(cases), result_files[item.question])
            if item.cell_type == "markdown":
                cells.append(nbformat.v4.new_markdown_cell(item.source))
            else:
                cells.append(nbformat.v4.new_code_cell(item.source))
            roles.append(item)
        graded = nbformat.v4.new_notebook(cells=cells, metadata=copy.deepcopy(source.nb.metadata))
        runs: list[CellRun | None] = [None] * len(cells)
        events: dict[str, list[dict]] = {}
        errors = execute(graded, roles, runs, work, options, tmp / "kernel.log", result_files, events)

        questions = []
        for qid, qc in source.questions.items():
            question = get_question(qid)
            cases = list(question.cases) + list(qc.hidden)
            index = next(i for i, r in enumerate(roles) if r.role == "harness" and r.question == qid)
            results = _score_question(qid, cases, events.get(qid, []), runs[index], options)
            results = [_demo_hint(r, demo_names) for r in results]
            solution_runs = [runs[i] for i, r in enumerate(roles) if r.role == "solution" and r.cell_id == qid]
            questions.append(reporting.auto_question(question, qc, results, solution_runs, runs[index]))
        for cell in source.written:
            questions.append(reporting.written_question(cell, written.get(cell.id, "")))
        questions = _in_source_order(source, questions)
        cell_reports = [
            {"role": r.role, "id": r.cell_id, "question": r.question, **_run_json(runs[i])}
            for i, r in enumerate(roles) if r.cell_type == "code"
        ]
        stored = reporting.stored_copy(graded, roles, options.output_limit)
    report = reporting.build(base, assignment, questions, flags, notes, errors, cell_reports,
                             time.perf_counter() - started)
    reporting.write_submission(out_dir / name, report, stored)
    return report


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
        import dataclasses

        return dataclasses.replace(result, hint=(
            f"{match.group(1)} is defined in a demonstration cell, which the grader does not run: "
            "define what your answer needs in your answer cell"))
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


def execute(nb: Any, roles: list[Item], runs: list[CellRun | None], cwd: Path, options: GradeOptions,
            log_path: Path, result_files: dict[str, Path], events: dict[str, list[dict]]) -> list[str]:
    """Run the cells in order within the limits; fill ``runs`` and ``events``; return messages about the run.

    The results file of a harness cell is created fresh just before the cell
    and read (then deleted) just after it, before any other student code
    runs, so that code elsewhere in the submission cannot write to it.
    """
    errors: list[str] = []
    session = KernelSession(nb, cwd, options, log_path)
    deadline = time.monotonic() + options.timeout_total
    try:
        session.start()
        done: list[int] = []  # cells whose effects a restarted kernel must replay
        for i, role in enumerate(roles):
            if role.cell_type != "code":
                continue
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                errors.append(f"the total time limit of {options.timeout_total:g} s was reached: "
                              "the remaining cells did not run")
                break
            if role.role == "harness":
                result_files[role.question].unlink(missing_ok=True)
            run = session.run(i, min(options.timeout_cell, remaining))
            runs[i] = run
            if role.role == "harness":
                events[role.question] = _read_events(result_files[role.question])
                result_files[role.question].unlink(missing_ok=True)
            if role.role == "preamble" and run.status != "ok":
                errors.append(f"the memory limit could not be set ({run.error or run.status})")
            if run.status in ("timeout", "dead"):
                what = f"cell {i}" + (f" ({role.cell_id})" if role.cell_id else "")
                errors.append(f"{what}: {run.error}" + ("; the kernel was restarted" if run.restarted else ""))
            if run.restarted:
                if session.restarts > options.max_restarts:
                    errors.append(f"the kernel was restarted {session.restarts} times: grading stopped")
                    break
                if not _replay(session, done, deadline, options, errors):
                    break
            elif role.role != "harness" and run.status in ("ok", "error"):
                done.append(i)
    finally:
        session.close()
    return errors


def _replay(session: KernelSession, done: list[int], deadline: float, options: GradeOptions,
            errors: list[str]) -> bool:
    """Re-run the cells that had run before a restart (outputs are kept from the first run)."""
    nb = session.nb
    for i in done:
        original = copy.deepcopy(nb.cells[i])
        remaining = deadline - time.monotonic()
        if remaining <= 0:
            errors.append("the total time limit was reached while replaying cells after a restart")
            return False
        run = session.run(i, min(options.timeout_cell, remaining))
        nb.cells[i] = original
        if run.status in ("timeout", "dead"):
            errors.append(f"replaying cell {i} after a restart failed ({run.error}): grading stopped")
            return False
    return True


def identify(nb: Any, path: Path, sources: dict[str, SourceNotebook]) -> str | None:
    """The assignment of a submission: its metadata, else the longest source name in its file name."""
    meta = nb.get("metadata", {}).get("rlcourse", {})
    name = meta.get("assignment") if isinstance(meta, dict) else None
    if isinstance(name, str) and name in sources:
        return name
    stem = path.name.lower()
    matches = sorted((s for s in sources if s.lower() in stem), key=len, reverse=True)
    return matches[0] if matches else None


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

_SOURCES: dict[str, dict[str, SourceNotebook]] = {}


def _sources(source_dir: str) -> dict[str, SourceNotebook]:
    from rlcourse.grading.assign import load_sources

    if source_dir not in _SOURCES:
        _SOURCES[source_dir] = {s.name: s for s in load_sources(Path(source_dir))}
    return _SOURCES[source_dir]


def _grade_task(path: str, name: str, source_dir: str, out_dir: str, options: GradeOptions) -> dict:
    """One submission, in a worker process or in this one; never raises."""
    from rlcourse.grading import report as reporting

    try:
        return grade_submission(Path(path), _sources(source_dir), Path(out_dir), name, options)
    except Exception as err:  # a grader bug must not lose the other submissions
        import traceback

        where = traceback.extract_tb(err.__traceback__)[-1]
        report = reporting.failed({"submission": name, "file": Path(path).name},
                                  f"the grader failed on this submission: {type(err).__name__}: {err} "
                                  f"({Path(where.filename).name}, line {where.lineno})")
        _log.error("grading %s failed", name, exc_info=err)
        reporting.write_submission(Path(out_dir) / name, report, None)
        return report


def grade(paths: Sequence[Path], source_dir: Path, out_dir: Path, *, jobs: int = 1,
          options: GradeOptions = GradeOptions(), progress: bool = True,
          log: Callable[[str], None] = print) -> list[dict]:
    """Grade submissions (in parallel with ``jobs`` worker processes) and write the class reports.

    Returns the reports, in the order of ``paths``.  ``out_dir/gradebook.csv``
    has one row per submission.  The workers are started with the "spawn"
    method (a fresh interpreter each, no state inherited): a script that
    calls ``grade(..., jobs=2)`` must do so under ``if __name__ == "__main__":``.
    """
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
    source_dir = str(Path(source_dir).resolve())
    _sources(source_dir)  # validate the sources before grading anything
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    names = submission_names(paths)
    tasks = [(str(p.resolve()), n, source_dir, str(out_dir.resolve()), options) for p, n in zip(paths, names)]
    reports: dict[int, dict] = {}
    bar = _progress(len(tasks), progress)
    try:
        if jobs == 1:
            for i, task in enumerate(tasks):
                reports[i] = _grade_task(*task)
                bar.update(1)
        else:
            _run_pool(tasks, jobs, reports, bar)
    finally:
        bar.close()
    ordered = [reports[i] for i in range(len(tasks))]
    reporting.write_gradebook(out_dir / "gradebook.csv", ordered)
    for r in ordered:
        log(reporting.summary_line(r))
    return ordered


def _run_pool(tasks: list[tuple], jobs: int, reports: dict[int, dict], bar: Any) -> None:
    """Grade in a process pool.  A worker that dies breaks the pool and fails every unfinished
    task of it: those are graded again, each in a pool of its own, so that only a submission
    that kills its worker twice is reported as failed."""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor, as_completed
    from concurrent.futures.process import BrokenProcessPool

    context = multiprocessing.get_context("spawn")

    def run(indices: list[int], workers: int) -> list[int]:
        broken = []
        with ProcessPoolExecutor(max_workers=workers, mp_context=context) as pool:
            futures = {pool.submit(_grade_task, *tasks[i]): i for i in indices}
            for future in as_completed(futures):
                i = futures[future]
                try:
                    reports[i] = future.result()
                    bar.update(1)
                except BrokenProcessPool:
                    broken.append(i)
        return sorted(broken)

    for i in run(list(range(len(tasks))), min(jobs, len(tasks))):
        if run([i], 1):
            reports[i] = _grade_failed(tasks[i], "the grader's worker process died on this submission")
            bar.update(1)


def _grade_failed(task: tuple, message: str) -> dict:
    from rlcourse.grading import report as reporting

    path, name, _, out_dir, _ = task
    report = reporting.failed({"submission": name, "file": Path(path).name}, message)
    reporting.write_submission(Path(out_dir) / name, report, None)
    return report


def _progress(total: int, enabled: bool) -> Any:
    from tqdm.auto import tqdm

    return tqdm(total=total, desc="grading", unit="submission", disable=not enabled)
