"""A tiny homework for the tests of ``rlcourse assign`` and of grading at scale (Dask, --resume, Gradescope):
each submission grades in about a second.

Two questions of HW2's bank (the Bellman backup, 4 points with a hidden case; the notation letter, 1 point,
its answer in the hidden region), written as a source notebook; :func:`write_class` makes a class of
mixed submissions from it.
"""

from __future__ import annotations

from pathlib import Path

import nbformat
from nbformat.v4 import new_code_cell, new_markdown_cell, new_notebook

from rlcourse.grading.markers import parse_source, student_notebook

FULL = 5.0  # 4 points for the backup (3 public, 1 hidden) and 1 for the letter

SOLVED_BACKUP = "def bellman_backup(mdp, v):\n    P = np.array(mdp.P)\n    P[mdp.terminal] = 0\n    return mdp.R + mdp.gamma * P @ v"  # noqa: E501
#: The known mistake "bootstraps on terminal states": the public case that has a terminal state fails.
WRONG_BACKUP = "def bellman_backup(mdp, v):\n    return mdp.R + mdp.gamma * np.array(mdp.P) @ v"


def source(name: str = "tiny", *, notation: bool = True) -> nbformat.NotebookNode:
    """The source notebook (solutions and hidden tests); ``notation=False``: the Bellman backup alone."""
    cells = [
        new_markdown_cell(f"# {name}: a tiny homework"),
        new_code_cell("import numpy as np\nfrom rlcourse.grading import check"),
        new_code_cell(
            "def bellman_backup(mdp, v):\n    ### BEGIN SOLUTION\n    ### HINT: R + gamma P v\n"
            "    P = np.array(mdp.P)\n    P[mdp.terminal] = 0\n    return mdp.R + mdp.gamma * P @ v\n"
            "    ### END SOLUTION"
        ),
        new_code_cell(
            'check("hw2.bellman_backup", bellman_backup)\n### BEGIN HIDDEN TESTS\n'
            "from rlcourse.grading import Case, hidden_cases, make\n"
            'hidden_cases("hw2.bellman_backup", bellman_backup, [Case("secret", {"mdp": make("two_state"), '
            '"v": [1.0, 2.0]})])\n### END HIDDEN TESTS'
        ),
    ]
    metas = [
        {"id": "t.setup", "kind": "setup"},
        {"id": "hw2.bellman_backup", "kind": "solution"},
        {"id": "hw2.bellman_backup.check", "kind": "check", "points": 4},
    ]
    if notation:
        cells += [
            new_code_cell(
                '### BEGIN SOLUTION\n### STUB: answer_notation = None  # "a", "b", "c" or "d"\n'
                'answer_notation = "b"\n### END SOLUTION'
            ),
            new_code_cell(
                'check("hw2.notation", answer_notation)\n### BEGIN HIDDEN TESTS\n'
                "from rlcourse.grading import Case, hidden_cases\n"
                'hidden_cases("hw2.notation", answer_notation, [Case("the right letter", {}, points=1, '
                'options={"answer": "b"})])\n### END HIDDEN TESTS'
            ),
        ]
        metas += [
            {"id": "hw2.notation", "kind": "solution"},
            {"id": "hw2.notation.check", "kind": "check", "points": 1},
        ]
    for cell, meta in zip(cells[1:], metas):
        cell.metadata["rlcourse"] = meta
    for i, cell in enumerate(cells):
        cell["id"] = f"cell-{i}"
    nb = new_notebook(cells=cells)
    nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3", "language": "python"}
    return nb


def student(name: str = "tiny") -> nbformat.NotebookNode:
    """The blank student notebook (what ``rlcourse assign`` writes, without its outputs)."""
    return student_notebook(parse_source(source(name), f"{name}.ipynb"))


def answered(
    name: str = "tiny", backup: str | None = None, letter: str | None = None, extra: str | None = None
) -> nbformat.NotebookNode:
    """The student notebook with these answers (None: left blank) and an extra code cell at the end."""
    nb = student(name)
    for cell in nb.cells:
        cid = cell.metadata.get("rlcourse", {}).get("id")
        if cid == "hw2.bellman_backup" and backup is not None:
            cell.source = backup
        elif cid == "hw2.notation" and letter is not None:
            cell.source = f"answer_notation = {letter!r}"
    if extra is not None:
        nb.cells.append(new_code_cell(extra))
    return nb


#: Kinds of submission and their automatic points.
KINDS = {
    "solved": (dict(backup=SOLVED_BACKUP, letter="b"), FULL),
    "blank": ({}, 0.0),
    "backup_only": (dict(backup=SOLVED_BACKUP), 4.0),
    "letter_only": (dict(letter="b"), 1.0),
    "wrong_letter": (dict(backup=SOLVED_BACKUP, letter="c"), 4.0),
    "mistake": (dict(backup=WRONG_BACKUP, letter="b"), None),  # the terminal-state case fails
    "raises": (dict(backup="def bellman_backup(mdp, v):\n    return v[99]", letter="b"), 1.0),
}


def write_sources(folder: Path, names: tuple[str, ...] = ("tiny",)) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    for name in names:
        nbformat.write(source(name), folder / f"{name}.ipynb")
    return folder


def write_class(folder: Path, size: int, assignments: tuple[str, ...] = ("tiny",)) -> list[Path]:
    """``size`` submissions cycling through :data:`KINDS` (and through ``assignments``)."""
    folder.mkdir(parents=True, exist_ok=True)
    kinds = list(KINDS)
    paths = []
    for i in range(size):
        kind = kinds[i % len(kinds)]
        assignment = assignments[i % len(assignments)]
        path = folder / f"s{i:02d}_{kind}_{assignment}.ipynb"
        nbformat.write(answered(assignment, **KINDS[kind][0]), path)
        paths.append(path)
    return paths
