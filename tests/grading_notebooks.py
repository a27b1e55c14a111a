"""Submissions made from the committed notebooks, and what the grading tests read in the reports."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import nbformat

#: The marker lines of a source notebook, which an instructor's answer leaves out.
MARKERS = ("### BEGIN SOLUTION", "### END SOLUTION", "### HINT:", "### STUB:")


def cell_id(cell) -> str | None:
    """The question (or check, or setup) id of a cell: its ``rlcourse`` metadata."""
    return cell.metadata.get("rlcourse", {}).get("id")


def solutions(source: Path) -> dict[str, str]:
    """The instructor's answers in the source notebook at ``source``, marker lines removed, by question id."""
    out = {}
    for cell in nbformat.read(source, as_version=4).cells:
        meta = cell.metadata.get("rlcourse", {})
        if meta.get("kind") in ("solution", "written"):
            out[meta["id"]] = "\n".join(
                line for line in cell.source.split("\n") if not line.strip().startswith(MARKERS)
            )
    return out


def answered(student: Path, answers: Mapping[str, str] | None = None) -> nbformat.NotebookNode:
    """The student notebook at ``student`` with ``answers`` (by question id) in their cells."""
    nb = nbformat.read(student, as_version=4)
    for cell in nb.cells:
        if answers and cell_id(cell) in answers:
            cell.source = answers[cell_id(cell)]
    return nb


def points(report: dict) -> dict[str, float]:
    """A report's automatic points, by question id."""
    return {q["id"]: q["points"] for q in report["questions"] if q["kind"] == "auto"}


def question(report: dict, qid: str) -> dict:
    """A report's entry for question ``qid``."""
    return next(q for q in report["questions"] if q["id"] == qid)
