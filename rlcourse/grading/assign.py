"""``rlcourse assign``: source notebooks -> student notebooks, executed, never over a student's work.

For each ``SOURCE_DIR/<name>.ipynb``:

1. parse and validate it (:func:`rlcourse.grading.markers.parse_source`);
   every notebook is checked before anything is written;
2. build the student version (solutions stubbed, hidden tests removed);
3. execute it in a fresh kernel, as ``tools/execute_notebooks.py`` does
   (same kernel, stall fix and retried start from :mod:`rlcourse.grading._kernel`,
   no timing metadata, stable widget ids, consecutive prints to the same
   stream merged into one output, since how the kernel cuts printed text
   into messages depends on timing), so the stored outputs are what a
   student sees on opening it and the file is byte-for-byte reproducible;
4. record in its metadata the SHA-256 of what was generated
   (``metadata.rlcourse.generated_sha256``), and write ``OUT/<name>.ipynb``.

Before anything is written, every source notebook is graded as if it were
a submission (``rlcourse grade``, in the sandbox where there is one): its
solutions must score full marks on every public and hidden case of every
question.  Otherwise :func:`assign` refuses with :class:`SolutionsFail`,
naming each question and case that failed (``rlcourse assign`` exits with
status 2): a wrong instructor solution, or a hidden case that no solution
passes, is caught before students see the homework.

A notebook already at the target whose content no longer matches its
recorded hash has been edited (by a student, say): it is **not**
overwritten; the new version goes beside it as ``<name>.new.ipynb`` and
the result says so.  A file at the target that assign did not write (no
recorded hash) is treated the same way.
"""

from __future__ import annotations

import copy
import hashlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

from rlcourse.grading.markers import SourceNotebook, parse_source, student_notebook

__all__ = [
    "AssignResult",
    "SolutionsFail",
    "assign",
    "check_solutions",
    "content_hash",
    "execute_notebook",
    "is_unmodified",
    "load_sources",
    "merge_streams",
    "need_grade_extra",
    "source_paths",
]

HASH_KEY = "generated_sha256"


def need_grade_extra() -> None:
    """Import nbformat and nbclient, or fail with the command that installs them."""
    try:
        import nbclient  # noqa: F401
        import nbformat  # noqa: F401
    except ImportError as err:
        raise SystemExit(
            f"rlcourse assign/grade need nbformat, nbclient and ipykernel ({err.name} is missing): "
            'pip install "rlcourse[grade]"'
        ) from None


@dataclass(frozen=True)
class AssignResult:
    """What happened to one student notebook."""

    source: Path
    target: Path
    written: Path
    status: Literal["written", "unchanged", "kept-edited"]

    @property
    def message(self) -> str:
        if self.status == "kept-edited":
            return (
                f"{self.target} has been edited since `rlcourse assign` wrote it (or was not written by it): "
                f"NOT overwritten; the new version is in {self.written}"
            )
        return f"{self.target}: {self.status}"


class SolutionsFail(RuntimeError):
    """The instructor's solutions do not score full marks on their own cases."""


def check_solutions(sources: list[SourceNotebook], *, timeout: int = 600, sandbox: str = "auto", log=print) -> None:
    """Grade each source notebook as a submission; raise :class:`SolutionsFail` unless all score full marks."""
    from rlcourse.grading.grade import GradeOptions, grade_submission

    by_name = {s.name: s for s in sources}
    options = GradeOptions(timeout_cell=timeout, timeout_total=max(600.0, 20.0 * timeout), sandbox=sandbox)
    problems = []
    for source in sources:
        report = grade_submission(
            Path(source.path), by_name, source.name, options, source_dir=Path(source.path).parent
        ).report
        for question in report["questions"]:
            for case in question.get("cases", []):
                if not case["passed"]:
                    detail = " ".join(line.strip() for line in (case["message"] or case["status"]).splitlines()[:2])
                    problems.append(
                        f"{source.name}: {question['id']}, {case['visibility']} case {case['name']!r}: {detail}"
                    )
        if report["status"] != "graded":
            problems.append(f"{source.name}: not graded: {report['errors'][0]}")
        problems += [f"{source.name}: {e}" for e in report["errors"]]
        log(f"{source.path}: solutions score {report['score']:g}/{report['max_score']:g}")
    if problems:
        raise SolutionsFail(
            "the instructor's solutions do not score full marks on their own cases, so nothing "
            "was written:\n  " + "\n  ".join(problems)
        )


def source_paths(source_dir: Path) -> list[Path]:
    """The source notebooks: every ``*.ipynb`` directly in ``source_dir`` (sorted by name)."""
    source_dir = Path(source_dir)
    if not source_dir.is_dir():
        raise FileNotFoundError(f"{source_dir}: no such source folder")
    paths = sorted(p for p in source_dir.glob("*.ipynb") if not p.name.endswith(".new.ipynb"))
    if not paths:
        raise FileNotFoundError(f"{source_dir}: no source notebooks (*.ipynb)")
    return paths


def load_sources(source_dir: Path) -> list[SourceNotebook]:
    """Parse every source notebook in ``source_dir`` (:func:`source_paths`)."""
    import nbformat

    return [parse_source(nbformat.read(p, as_version=4), str(p)) for p in source_paths(source_dir)]


def content_hash(nb: Any) -> str:
    """SHA-256 of the notebook's content, with the recorded hash itself left out."""
    import nbformat

    nb = copy.deepcopy(nb)
    nb.metadata.setdefault("rlcourse", {})[HASH_KEY] = ""
    return hashlib.sha256(nbformat.writes(nb).encode("utf-8")).hexdigest()


def is_unmodified(path: Path) -> bool:
    """Whether ``path`` is a notebook exactly as ``rlcourse assign`` wrote it."""
    import nbformat

    try:
        nb = nbformat.read(path, as_version=4)
    except Exception:
        return False
    recorded = nb.metadata.get("rlcourse", {}).get(HASH_KEY)
    return bool(recorded) and recorded == content_hash(nb)


def execute_notebook(nb: Any, cwd: Path, *, timeout: int = 600) -> Any:
    """Execute a notebook top to bottom in a fresh kernel, reproducibly (see the module docstring)."""
    from nbclient import NotebookClient
    from nbclient.exceptions import CellExecutionError

    from rlcourse.grading._kernel import install_nbclient_stall_fix, retry_kernel_start, stabilise_widget_ids

    install_nbclient_stall_fix()

    def run() -> Any:
        client = NotebookClient(
            copy.deepcopy(nb),
            timeout=timeout,
            kernel_name="python3",
            resources={"metadata": {"path": str(cwd)}},
            record_timing=False,
            shutdown_kernel="immediate",
        )
        return client.execute()

    try:
        executed = retry_kernel_start(run)()
    except CellExecutionError as exc:
        raise RuntimeError(f"a cell of the student version failed:\n{exc}") from None
    for cell in executed.cells:
        cell.metadata.pop("execution", None)
        if cell.get("outputs"):
            cell.outputs = merge_streams(cell.outputs)
    return stabilise_widget_ids(executed)


def merge_streams(outputs: list) -> list:
    """Consecutive stream outputs of the same stream joined into one.

    A cell that prints, computes for a while, then prints again stores two
    outputs or one depending on whether the kernel flushed in between;
    merging makes the file depend only on the printed text.

    Examples
    --------
    >>> import nbformat
    >>> parts = [nbformat.v4.new_output("stream", name="stdout", text=t) for t in ("a\\n", "b\\n")]
    >>> [o["text"] for o in merge_streams(parts)]
    ['a\\nb\\n']
    """
    merged: list = []
    for output in outputs:
        last = merged[-1] if merged else None
        if (
            last is not None
            and output.get("output_type") == "stream"
            and last.get("output_type") == "stream"
            and last.get("name") == output.get("name")
        ):
            last["text"] = last["text"] + output["text"]
        else:
            merged.append(output)
    return merged


def build(source: SourceNotebook, out_dir: Path, *, timeout: int = 600) -> str:
    """The student notebook of ``source``, executed, hash recorded, as text."""
    import nbformat

    nb = nbformat.from_dict(student_notebook(source))
    nb = execute_notebook(nb, out_dir, timeout=timeout)
    nb.metadata["rlcourse"] = {"assignment": source.name, HASH_KEY: ""}
    nb.metadata["rlcourse"][HASH_KEY] = content_hash(nb)
    return nbformat.writes(nb) + "\n"


def assign(
    source_dir: Path, out_dir: Path, *, timeout: int = 600, log=print, verify: bool = True, sandbox: str = "auto"
) -> list[AssignResult]:
    """Generate the student notebooks of every source notebook in ``source_dir`` into ``out_dir``.

    Returns one :class:`AssignResult` per notebook; an edited notebook at
    the target is never overwritten (see the module docstring).  With
    ``verify`` (the default) the solutions are graded first and must score
    full marks (:func:`check_solutions`).
    """
    need_grade_extra()
    sources = load_sources(source_dir)  # all validated before anything is written
    if verify:
        check_solutions(sources, timeout=timeout, sandbox=sandbox, log=log)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    results = []
    for source in sources:
        text = build(source, out_dir, timeout=timeout)
        target = out_dir / f"{source.name}.ipynb"
        written = target
        if target.exists() and not is_unmodified(target):
            written = out_dir / f"{source.name}.new.ipynb"
            status = "kept-edited"
        elif target.exists() and target.read_text(encoding="utf-8") == text:
            status = "unchanged"
        else:
            status = "written"
        if status != "unchanged":
            written.write_text(text, encoding="utf-8")
        result = AssignResult(Path(source.path), target, written, status)
        log(result.message)
        results.append(result)
    return results
