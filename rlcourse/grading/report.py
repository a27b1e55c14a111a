"""What ``rlcourse grade`` writes: a JSON report and a Gradescope ``results.json`` per submission,
the executed copy of the graded notebook, and the class gradebook (CSV).

``report.json`` (one per submission)::

    {"submission": "alice", "file": "hw2_mdp.ipynb", "sandbox": "bwrap", "assignment": "hw2_mdp", "status": "graded",
     "score": 21.0, "max_score": 25.0, "written_points": 3.0,
     "questions": [
        {"id": "hw2.value_iteration", "kind": "auto", "title": "Value iteration",
         "points": 5.0, "max_points": 6.0, "message": "", "flags": [],
         "cases": [{"name": "...", "visibility": "public" | "hidden", "points": 1.0, "max_points": 1.0,
                    "passed": true, "status": "passed", "message": "", "hint": "", "seconds": 0.002}, ...],
         "feedback": "the lines check would print, hidden cases included"},
        {"id": "hw2.why_left", "kind": "written", "points": 0.0, "max_points": 3.0,
         "message": "graded by hand", "rubric": ["1 point: ...", ...], "answer": "..."}],
     "flags": ["check cell 'hw2.value_iteration.check' edited (the grader used its own copy)", ...],
     "notes": [...], "errors": [...], "cells": [...], "timings": {"seconds": 3.1}}

``score`` counts the automatic points only; the written answers
(``written_points``) are graded by hand from the rubric.  Keys named
``seconds`` or ``timings`` are the only ones that differ between two runs
of the same submissions.

``gradebook.csv``: one row per submission, a column per question (empty for
written ones), then ``score``, ``max_score``, ``written_points``, ``flags``,
``sandbox`` and the SHA-256 of the submission's ``report.json`` and
``results.json`` as written (``report_sha256``, ``results_sha256``):
:func:`verify` (``rlcourse grade --verify OUT``) says which reports changed
after grading, and which rows of the gradebook no longer agree with them.
The grader prints the SHA-256 of ``gradebook.csv`` itself at the end: with
``--digest`` the check covers the gradebook too.

Every file is written to a temporary name in its folder and renamed, so
that a reader never sees half a file.

``results.json`` follows Gradescope's autograder format: ``score``,
``output``, and ``tests`` with ``name``, ``score``, ``max_score``,
``output`` and ``visibility`` (``visible`` for the public cases,
``after_published`` for the hidden ones).
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
import os
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from rlcourse.grading.questions import CaseResult, Question, format_points, total

__all__ = ["build", "failed", "gradescope", "summary_line", "verify", "write_gradebook", "write_submission"]

#: The columns after the questions' in ``gradebook.csv``.
TAIL = ["score", "max_score", "written_points", "flags", "sandbox", "report_sha256", "results_sha256"]


def auto_question(
    question: Question, cells: Any, results: Sequence[CaseResult], solution_runs: Sequence[Any], harness_run: Any = None
) -> dict:
    """The report of one automatically graded question."""
    from rlcourse.grading.check import format_results

    scored, possible = total(results)
    flags = []
    statuses = {r.status for r in results}
    message = ""
    if "reference" in statuses:
        reference = next(r for r in results if r.status == "reference")
        flags.append(reference.message.replace(f"`{question.function}` ", "", 1).replace("; write your own", ""))
        message = reference.message
    elif statuses == {"not_attempted"}:
        message = "not attempted yet"
    elif statuses == {"missing"}:
        message = results[0].message
    stopped = [r for r in results if r.status == "did_not_run"]
    if stopped:
        flags.append(f"{len(stopped)} of {len(results)} cases did not run: {stopped[0].message}")
    for run, role in solution_runs:
        where = f"the answer cell, {role.where()},"
        if run is None:
            flags.append(f"{where} did not run")
        elif run.status in ("error", "timeout", "dead"):
            flags.append(f"{where} {'raised ' if run.status == 'error' else ''}{run.error}")
    return {
        "id": question.id,
        "kind": "auto",
        "title": question.title,
        "points": scored,
        "max_points": possible,
        "message": message,
        "flags": flags,
        "cases": [r.to_json() for r in results],
        "feedback": "\n".join(format_results(list(results))),
        "seconds": None if harness_run is None else harness_run.seconds,
    }


def written_question(cell: Any, answer: str) -> dict:
    """A written answer: no automatic points; the rubric and the answer, for grading by hand."""
    return {
        "id": cell.id,
        "kind": "written",
        "title": "written answer",
        "points": 0.0,
        "max_points": float(cell.points),
        "message": "graded by hand",
        "flags": [] if answer.strip() and "YOUR ANSWER HERE" not in answer else ["no written answer"],
        "rubric": list(cell.rubric),
        "answer": answer,
    }


def build(
    base: dict,
    assignment: str,
    questions: list[dict],
    flags: list[str],
    notes: list[str],
    errors: list[str],
    cells: list[dict],
    seconds: float,
) -> dict:
    auto = [q for q in questions if q["kind"] == "auto"]
    all_flags = list(flags) + [
        f"{q['id']}: {flag}"
        for q in questions
        for flag in q["flags"]
        if not (q["kind"] == "written" and flag == "no written answer")
    ]
    return {
        **base,
        "assignment": assignment,
        "status": "graded",
        "score": float(sum(q["points"] for q in auto)),
        "max_score": float(sum(q["max_points"] for q in auto)),
        "written_points": float(sum(q["max_points"] for q in questions if q["kind"] == "written")),
        "questions": questions,
        "flags": all_flags,
        "notes": notes,
        "errors": errors,
        "cells": cells,
        "timings": {"seconds": seconds},
    }


def failed(base: dict, message: str) -> dict:
    """The report of a submission that could not be graded at all."""
    return {
        "sandbox": None,
        **base,
        "assignment": None,
        "status": "failed",
        "score": 0.0,
        "max_score": 0.0,
        "written_points": 0.0,
        "questions": [],
        "flags": [message],
        "notes": [],
        "errors": [message],
        "cells": [],
        "timings": {"seconds": 0.0},
    }


def gradescope(report: dict) -> dict:
    """The report in Gradescope's ``results.json`` format."""
    tests = []
    for q in report["questions"]:
        if q["kind"] == "written":
            rubric = "\n".join(f"- {item}" for item in q["rubric"])
            tests.append(
                {
                    "name": f"{q['id']} (written, {format_points(q['max_points'])} points, graded by hand)",
                    "score": 0.0,
                    "max_score": 0.0,
                    "output": f"Graded by hand. Rubric:\n{rubric}",
                    "visibility": "visible",
                }
            )
            continue
        for case in q["cases"]:
            output = (
                "passed"
                if case["passed"]
                else "\n".join(x for x in (case["message"], case["hint"] and "hint: " + case["hint"]) if x)
            )
            tests.append(
                {
                    "name": f"{q['id']}: {case['name']}",
                    "score": case["points"],
                    "max_score": case["max_points"],
                    "output": output,
                    "visibility": "visible" if case["visibility"] == "public" else "after_published",
                }
            )
    lines = [summary_line(report)]
    lines += [f"flag: {f}" for f in report["flags"]]
    return {"score": report["score"], "output": "\n".join(lines), "stdout_visibility": "hidden", "tests": tests}


def summary_line(report: dict) -> str:
    """One line per submission, for the terminal and Gradescope."""
    if report["status"] == "failed":
        return f"{report['submission']}: not graded: {report['errors'][0]}"
    line = (
        f"{report['submission']} ({report['assignment']}): {format_points(report['score'])}/"
        f"{format_points(report['max_score'])} automatic points"
    )
    if report["written_points"]:
        line += f", {format_points(report['written_points'])} more graded by hand"
    if report["flags"]:
        line += f"; {len(report['flags'])} flag{'s' if len(report['flags']) > 1 else ''}"
    return line


def stored_copy(nb: Any, roles: Sequence[Any], output_limit: int) -> Any:
    """The executed notebook as stored for the instructor: harness sources shortened, outputs capped."""
    import copy

    import nbformat

    nb = copy.deepcopy(nb)
    for cell, role in zip(nb.cells, roles):
        if role.role == "harness":
            cell.source = (
                f"# rlcourse grader: the tests of {role.question} ran here "
                "(injected harness; see report.json for the results)"
            )
        if cell.cell_type != "code":
            continue
        kept, used = [], 0
        for out in cell.outputs:
            size = len(json.dumps(out))
            if used + size > output_limit:
                kept.append(
                    nbformat.v4.new_output(
                        "stream",
                        name="stderr",
                        text=f"[rlcourse grader: further output not stored ({output_limit} characters kept)]\n",
                    )
                )
                break
            kept.append(out)
            used += size
        cell.outputs = kept
    return nb


def _atomic_write(path: Path, data: bytes) -> str:
    """Write ``data`` to ``path`` through a temporary file and a rename; return its SHA-256."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return hashlib.sha256(data).hexdigest()


def _json_bytes(value: Any) -> bytes:
    return (json.dumps(value, indent=1) + "\n").encode("utf-8")


def write_submission(folder: Path, report: dict, stored: Any) -> dict[str, str]:
    """``report.json``, ``results.json`` and (when it ran) ``graded.ipynb`` in ``folder``; their SHA-256.

    Each file is written and renamed, and ``report.json`` last: a folder with a report holds all of
    the submission's files, however the run was stopped (``--resume`` keeps such a folder).
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    if stored is not None:
        import nbformat

        try:
            _atomic_write(folder / "graded.ipynb", nbformat.writes(stored).encode("utf-8"))
        except Exception as err:  # the copy is for reading; the grades are in the reports
            (folder / "graded.ipynb").unlink(missing_ok=True)
            report["errors"].append(f"the executed copy could not be stored ({type(err).__name__}: {err})")
    else:
        (folder / "graded.ipynb").unlink(missing_ok=True)  # not a copy of an earlier run
    results = _atomic_write(folder / "results.json", _json_bytes(gradescope(report)))
    return {"report": _atomic_write(folder / "report.json", _json_bytes(report)), "results": results}


def _gradebook_rows(reports: Sequence[dict], digests: Sequence[dict[str, str]]) -> tuple[list[str], list[list[str]]]:
    columns: list[str] = []
    for report in reports:
        for q in report["questions"]:
            if q["id"] not in columns:
                columns.append(q["id"])
    rows = []
    for report, digest in zip(reports, digests):
        points = {q["id"]: "" if q["kind"] == "written" else format_points(q["points"]) for q in report["questions"]}
        rows.append(
            [
                report["submission"],
                report["file"],
                report["assignment"] or "",
                report["status"],
                *[points.get(c, "") for c in columns],
                format_points(report["score"]),
                format_points(report["max_score"]),
                format_points(report["written_points"]),
                "; ".join(report["flags"]),
                report.get("sandbox") or "",
                digest.get("report", ""),
                digest.get("results", ""),
            ]
        )
    return ["submission", "file", "assignment", "status", *columns, *TAIL], rows


def write_gradebook(path: Path, reports: Sequence[dict], digests: Sequence[dict[str, str]] | None = None) -> str:
    """The class gradebook: a row per submission, a column per question; returns its SHA-256."""
    header, rows = _gradebook_rows(reports, digests if digests is not None else [{}] * len(reports))
    text = io.StringIO(newline="")
    writer = csv.writer(text)
    writer.writerow(header)
    writer.writerows(rows)
    return _atomic_write(Path(path), text.getvalue().encode("utf-8"))


def verify(out_dir: Path, digest: str | None = None) -> list[str]:
    """What changed in a grading output folder since it was written; an empty list when nothing did.

    Checks the SHA-256 of each submission's ``report.json`` and
    ``results.json`` against the gradebook, that each row of the gradebook
    still says what its report says, and (with ``digest``, as the grader
    printed it) the gradebook itself.
    """
    out_dir = Path(out_dir)
    book = out_dir / "gradebook.csv"
    if not book.is_file():
        return [f"{book}: no gradebook (is {out_dir} the --out folder of rlcourse grade?)"]
    data = book.read_bytes()
    problems = []
    if digest is not None and hashlib.sha256(data).hexdigest() != digest.strip().lower():
        problems.append(f"{book}: changed since grading (its SHA-256 is not {digest})")
    rows = list(csv.DictReader(io.StringIO(data.decode("utf-8"), newline="")))
    if rows and "report_sha256" not in rows[0]:
        return problems + [f"{book}: no report digests (written by an older rlcourse)"]
    for row in rows:
        name = row["submission"]
        folder = out_dir / name
        for key, file in (("report_sha256", "report.json"), ("results_sha256", "results.json")):
            path = folder / file
            if not path.is_file():
                problems.append(f"{name}: {file} is missing")
            elif hashlib.sha256(path.read_bytes()).hexdigest() != row[key]:
                problems.append(f"{name}: {file} changed after grading")
        try:
            report = json.loads((folder / "report.json").read_text(encoding="utf-8"))
        except (OSError, ValueError):
            continue
        expected = _gradebook_rows([report], [{"report": row["report_sha256"], "results": row["results_sha256"]}])
        said = dict(zip(expected[0], expected[1][0]))
        differ = [
            k
            for k in ("status", "score", "max_score", "flags", *[c for c in said if "." in c])
            if k in row and row[k] != said.get(k, "")
        ]
        if differ:
            problems.append(f"{name}: the gradebook's row does not match report.json ({', '.join(differ)})")
    return problems
