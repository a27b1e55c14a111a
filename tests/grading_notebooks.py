"""Submissions made from the committed notebooks, and what the grading tests read in the reports."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import nbformat

#: The course's homework: the student notebooks, and their sources in ``source/``.
EXERCISES = Path(__file__).resolve().parents[1] / "exercises"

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


def standard_submissions(homework: str, answers: Mapping[str, str]) -> dict[str, nbformat.NotebookNode]:
    """The submissions every homework's grading test starts from: its source notebook (``source``, full marks),
    the student notebook as handed out (``blank``), and that one with ``answers`` filled in (``partial``)."""
    return {
        "source": nbformat.read(EXERCISES / "source" / f"{homework}.ipynb", as_version=4),
        "blank": nbformat.read(EXERCISES / f"{homework}.ipynb", as_version=4),
        "partial": answered(EXERCISES / f"{homework}.ipynb", answers),
    }


def grade_submissions(submissions: Mapping[str, nbformat.NotebookNode], homework: str, folder: Path, options) -> dict:
    """Grade ``submissions`` (written as ``<name>_<homework>.ipynb`` into ``folder``) with ``options`` on 2 jobs,
    against the sources in ``exercises/source``: their reports by name."""
    from rlcourse.grading.grade import grade

    paths = []
    for name, nb in submissions.items():
        paths.append(folder / f"{name}_{homework}.ipynb")
        nbformat.write(nb, paths[-1])
    reports = grade(
        paths, EXERCISES / "source", folder / "out", jobs=2, options=options, progress=False, log=lambda line: None
    )
    return {r["submission"].split("_")[0]: r for r in reports}


def points(report: dict) -> dict[str, float]:
    """A report's automatic points, by question id."""
    return {q["id"]: q["points"] for q in report["questions"] if q["kind"] == "auto"}


def question(report: dict, qid: str) -> dict:
    """A report's entry for question ``qid``."""
    return next(q for q in report["questions"] if q["id"] == qid)
