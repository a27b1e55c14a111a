"""What ``rlcourse grade`` writes: a JSON report and a Gradescope ``results.json`` per submission,
the executed copy of the graded notebook, and the class gradebook (CSV).

``report.json`` (one per submission)::

    {"submission": "alice", "file": "hw2_mdp.ipynb", "assignment": "hw2_mdp", "status": "graded",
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
written ones), then ``score``, ``max_score``, ``written_points`` and
``flags``.

``results.json`` follows Gradescope's autograder format: ``score``,
``output``, and ``tests`` with ``name``, ``score``, ``max_score``,
``output`` and ``visibility`` (``visible`` for the public cases,
``after_published`` for the hidden ones).
"""

from __future__ import annotations

import csv
import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from rlcourse.grading.questions import CaseResult, Question, format_points, total

__all__ = ["build", "failed", "gradescope", "summary_line", "write_gradebook", "write_submission"]


def auto_question(question: Question, cells: Any, results: Sequence[CaseResult], solution_runs: Sequence[Any],
                  harness_run: Any = None) -> dict:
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
    for run in solution_runs:
        if run is None:
            flags.append("the answer cell did not run")
        elif run.status in ("error", "timeout", "dead"):
            flags.append(f"the answer cell {'raised ' if run.status == 'error' else ''}{run.error}")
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


def build(base: dict, assignment: str, questions: list[dict], flags: list[str], notes: list[str],
          errors: list[str], cells: list[dict], seconds: float) -> dict:
    auto = [q for q in questions if q["kind"] == "auto"]
    all_flags = list(flags) + [f"{q['id']}: {flag}" for q in questions for flag in q["flags"]
                               if not (q["kind"] == "written" and flag == "no written answer")]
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
    return {**base, "assignment": None, "status": "failed", "score": 0.0, "max_score": 0.0, "written_points": 0.0,
            "questions": [], "flags": [message], "notes": [], "errors": [message], "cells": [],
            "timings": {"seconds": 0.0}}


def gradescope(report: dict) -> dict:
    """The report in Gradescope's ``results.json`` format."""
    tests = []
    for q in report["questions"]:
        if q["kind"] == "written":
            rubric = "\n".join(f"- {item}" for item in q["rubric"])
            tests.append({"name": f"{q['id']} (written, {format_points(q['max_points'])} points, graded by hand)",
                          "score": 0.0, "max_score": 0.0, "output": f"Graded by hand. Rubric:\n{rubric}",
                          "visibility": "visible"})
            continue
        for case in q["cases"]:
            output = "passed" if case["passed"] else "\n".join(x for x in (case["message"], case["hint"] and
                                                                       "hint: " + case["hint"]) if x)
            tests.append({"name": f"{q['id']}: {case['name']}", "score": case["points"],
                          "max_score": case["max_points"], "output": output,
                          "visibility": "visible" if case["visibility"] == "public" else "after_published"})
    lines = [summary_line(report)]
    lines += [f"flag: {f}" for f in report["flags"]]
    return {"score": report["score"], "output": "\n".join(lines), "stdout_visibility": "hidden", "tests": tests}


def summary_line(report: dict) -> str:
    """One line per submission, for the terminal and Gradescope."""
    if report["status"] == "failed":
        return f"{report['submission']}: not graded: {report['errors'][0]}"
    line = (f"{report['submission']} ({report['assignment']}): {format_points(report['score'])}/"
            f"{format_points(report['max_score'])} automatic points")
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
            cell.source = (f"# rlcourse grader: the tests of {role.question} ran here "
                           "(injected harness; see report.json for the results)")
        if cell.cell_type != "code":
            continue
        kept, used = [], 0
        for out in cell.outputs:
            size = len(json.dumps(out))
            if used + size > output_limit:
                kept.append(nbformat.v4.new_output(
                    "stream", name="stderr",
                    text=f"[rlcourse grader: further output not stored ({output_limit} characters kept)]\n"))
                break
            kept.append(out)
            used += size
        cell.outputs = kept
    return nb


def write_submission(folder: Path, report: dict, stored: Any) -> None:
    """``report.json``, ``results.json`` and (when it ran) ``graded.ipynb`` in ``folder``."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "report.json").write_text(json.dumps(report, indent=1) + "\n", encoding="utf-8")
    (folder / "results.json").write_text(json.dumps(gradescope(report), indent=1) + "\n", encoding="utf-8")
    if stored is not None:
        import nbformat

        try:
            nbformat.write(stored, folder / "graded.ipynb")
        except Exception as err:  # the copy is for reading; the grades are in the reports
            (folder / "graded.ipynb").unlink(missing_ok=True)
            report["errors"].append(f"the executed copy could not be stored ({type(err).__name__}: {err})")
            (folder / "report.json").write_text(json.dumps(report, indent=1) + "\n", encoding="utf-8")


def write_gradebook(path: Path, reports: Sequence[dict]) -> None:
    """The class gradebook: a row per submission, a column per question."""
    columns: list[str] = []
    for report in reports:
        for q in report["questions"]:
            if q["id"] not in columns:
                columns.append(q["id"])
    with open(path, "w", newline="", encoding="utf-8") as f:
        writer = csv.writer(f)
        writer.writerow(["submission", "file", "assignment", "status", *columns, "score", "max_score",
                         "written_points", "flags"])
        for report in reports:
            points = {q["id"]: "" if q["kind"] == "written" else format_points(q["points"]) for q in report["questions"]}
            writer.writerow([report["submission"], report["file"], report["assignment"] or "", report["status"],
                             *[points.get(c, "") for c in columns], format_points(report["score"]),
                             format_points(report["max_score"]), format_points(report["written_points"]),
                             "; ".join(report["flags"])])
