"""Source notebooks: markers, metadata, hidden cases, and the student version (no kernels here)."""

from __future__ import annotations

import re

import nbformat
import pytest
from nbformat.v4 import new_code_cell, new_markdown_cell, new_notebook

from rlcourse.grading.markers import MarkerError, parse_source, student_notebook, student_source
from rlcourse.grading.questions import get_question

SOLUTION = '''def bellman_backup(mdp, v):
    """q = R + gamma P v."""
    ### BEGIN SOLUTION
    ### HINT: use mdp.P and mdp.R
    P = np.array(mdp.P)
    P[mdp.terminal] = 0
    return mdp.R + mdp.gamma * P @ v
    ### END SOLUTION'''

CHECK = """check("hw2.bellman_backup", bellman_backup)
### BEGIN HIDDEN TESTS
from rlcourse.grading import Case, hidden_cases, make
hidden_cases("hw2.bellman_backup", bellman_backup, [
    Case("a hidden one", {"mdp": make("two_state", gamma=0.5), "v": [1.0, -2.0]}, points=2),
])
### END HIDDEN TESTS"""


def code(source: str, **meta) -> nbformat.NotebookNode:
    cell = new_code_cell(source)
    if meta:
        cell.metadata["rlcourse"] = meta
    return cell


def md(source: str, **meta) -> nbformat.NotebookNode:
    cell = new_markdown_cell(source)
    if meta:
        cell.metadata["rlcourse"] = meta
    return cell


def source_nb(*cells) -> nbformat.NotebookNode:
    return new_notebook(cells=list(cells))


def good_cells() -> list:
    return [
        code("import numpy as np\nfrom rlcourse.grading import check", id="t.setup", kind="setup"),
        code(SOLUTION, id="hw2.bellman_backup", kind="solution"),
        code(CHECK, id="hw2.bellman_backup.check", kind="check", points=5),
        md("Why? Rubric:\n\n* 1 point: a reason"),
        md(
            "### BEGIN SOLUTION\nBecause.\n### END SOLUTION",
            id="t.why",
            kind="written",
            points=1,
            rubric=["1 point: a reason"],
        ),
    ]


def error(*cells) -> MarkerError:
    with pytest.raises(MarkerError) as info:
        parse_source(source_nb(*cells), "src/t.ipynb")
    return info.value


def test_a_good_source_is_parsed_with_its_hidden_cases() -> None:
    src = parse_source(source_nb(*good_cells()), "src/t.ipynb")
    assert src.name == "t"
    q = src.questions["hw2.bellman_backup"]
    assert (q.solution, q.check, q.function, q.points) == (
        "hw2.bellman_backup",
        "hw2.bellman_backup.check",
        "bellman_backup",
        5.0,
    )
    assert [(c.name, c.points, c.hidden) for c in q.hidden] == [("a hidden one", 2, True)]
    assert q.hidden[0].args["v"] == [1.0, -2.0]
    assert [c.id for c in src.written] == ["t.why"]
    assert src.written[0].rubric == ("1 point: a reason",)


def test_student_version_stubs_solutions_and_removes_hidden_tests() -> None:
    src = parse_source(source_nb(*good_cells()), "src/t.ipynb")
    nb = student_notebook(src)
    solution, check = nb.cells[1].source, nb.cells[2].source
    assert "### BEGIN" not in solution and "mdp.R + mdp.gamma" not in solution
    assert '    # YOUR CODE HERE\n    raise NotImplementedError("use mdp.P and mdp.R")' in solution
    assert solution.startswith('def bellman_backup(mdp, v):\n    """q = R + gamma P v."""')
    assert check == 'check("hw2.bellman_backup", bellman_backup)'
    assert "hidden" not in check and "a hidden one" not in nbformat.writes(nb)
    assert nb.cells[4].source == "YOUR ANSWER HERE"
    assert nb.metadata["rlcourse"] == {"assignment": "t"}
    # setup and check cells are marked read-only for Jupyter; solution cells are not
    assert nb.cells[0].metadata["editable"] is False and nb.cells[2].metadata["deletable"] is False
    assert "editable" not in nb.cells[1].metadata
    # the stub really raises NotImplementedError with the hint
    namespace: dict = {}
    exec(solution, namespace)
    with pytest.raises(NotImplementedError, match="use mdp.P and mdp.R"):
        namespace["bellman_backup"](None, None)


def test_stub_directive_and_metadata_hint() -> None:
    cells = good_cells()
    cells[1] = code(
        SOLUTION.replace("    ### HINT: use mdp.P and mdp.R\n", ""),
        id="hw2.bellman_backup",
        kind="solution",
        hint="from the metadata",
    )
    cells.insert(
        3,
        code(
            '### BEGIN SOLUTION\n### STUB: answer_notation = None\nanswer_notation = "b"\n### END SOLUTION',
            id="hw2.notation",
            kind="solution",
        ),
    )
    cells.insert(
        4,
        code(
            'check("hw2.notation", answer_notation)\n### BEGIN HIDDEN TESTS\n'
            'hidden_cases("hw2.notation", answer_notation, [Case("right", {}, points=1, options={"answer": "b"})])\n'
            "### END HIDDEN TESTS",
            id="hw2.notation.check",
            kind="check",
            points=1,
        ),
    )
    src = parse_source(source_nb(*cells), "t.ipynb")
    assert 'raise NotImplementedError("from the metadata")' in student_source(src.cells[1])
    assert student_source(src.cells[3]) == "# YOUR CODE HERE\nanswer_notation = None"


def test_a_long_hint_is_wrapped_into_a_valid_statement() -> None:
    hint = "word " * 60
    cells = good_cells()
    cells[1] = code(SOLUTION.replace("use mdp.P and mdp.R", hint.strip()), id="hw2.bellman_backup", kind="solution")
    stub = student_source(parse_source(source_nb(*cells), "t.ipynb").cells[1])
    assert max(len(line) for line in stub.splitlines()) <= 100
    namespace: dict = {}
    exec(stub, namespace)
    with pytest.raises(NotImplementedError) as info:
        namespace["bellman_backup"](None, None)
    assert str(info.value) == hint.strip()


@pytest.mark.parametrize(
    ("source", "line", "message"),
    [
        ("x = 1\n### BEGIN SOLUTION\nx = 2", 2, "is never closed"),
        ("### BEGIN SOLUTION\n### BEGIN SOLUTION\n### END SOLUTION\n### END SOLUTION", 2, "cannot be nested"),
        ("x = 1\n### END SOLUTION", 2, "without a matching BEGIN"),
        ("### BEGIN SOLUTION\nx = 1\n### END HIDDEN TESTS", 3, "closes the solution region opened on line 1"),
        ("## BEGIN SOLUTION\nx = 1\n### END SOLUTION", 1, "looks like a marker"),
        ("### begin solution\nx = 1\n### END SOLUTION", 1, "looks like a marker"),
        ("### HINT: outside\n### BEGIN SOLUTION\nx = 1\n### END SOLUTION", 1, "belong inside"),
        ("### BEGIN SOLUTION\n### Hint: typo\nx = 1\n### END SOLUTION", 2, "looks like a directive"),
    ],
)
def test_bad_markers_name_the_notebook_cell_and_line(source: str, line: int, message: str) -> None:
    cells = good_cells()
    cells[1] = code(source, id="hw2.bellman_backup", kind="solution")
    err = error(*cells)
    assert (err.notebook, err.cell, err.cell_id, err.line) == ("src/t.ipynb", 1, "hw2.bellman_backup", line)
    assert message in str(err)
    assert str(err).startswith(f"src/t.ipynb, cell 1 (id 'hw2.bellman_backup'), line {line}: ")


def test_duplicate_ids_name_both_cells() -> None:
    cells = good_cells()
    cells.insert(1, code("y = 1", id="t.setup", kind="setup"))
    err = error(*cells)
    assert (err.cell, err.cell_id) == (1, "t.setup")
    assert "is also used by cell 0" in str(err)


def test_a_check_cell_without_points() -> None:
    cells = good_cells()
    cells[2] = code(CHECK, id="hw2.bellman_backup.check", kind="check")
    err = error(*cells)
    assert err.cell == 2 and "needs points" in str(err)


def test_check_points_must_equal_the_cases_points() -> None:
    cells = good_cells()
    cells[2] = code(CHECK, id="hw2.bellman_backup.check", kind="check", points=4)
    assert "worth 3 public + 2 hidden = 5" in str(error(*cells))


@pytest.mark.parametrize(
    ("index", "cell", "message"),
    [
        (
            0,
            code("### BEGIN SOLUTION\nx = 1\n### END SOLUTION", id="t.setup", kind="setup"),
            "in a setup cell: only solution and written cells have these regions",
        ),
        (
            1,
            code("### BEGIN HIDDEN TESTS\nx = 1\n### END HIDDEN TESTS", id="hw2.bellman_backup", kind="solution"),
            "### BEGIN HIDDEN TESTS in a solution cell",
        ),
        (0, code("x = 1"), "needs metadata"),
        (0, md("### BEGIN SOLUTION\nx\n### END SOLUTION"), "without rlcourse metadata"),
        (0, md("text", id="t.x", kind="setup"), "a markdown cell cannot have kind 'setup'"),
        (0, code("x = 1", id="t.x", kind="written"), "a code cell cannot have kind 'written'"),
        (
            1,
            code("def bellman_backup(mdp, v):\n    pass", id="hw2.bellman_backup", kind="solution"),
            "needs a ### BEGIN SOLUTION",
        ),
        (0, code("x = 1", id="has space", kind="setup"), "the id must be"),
    ],
)
def test_markers_and_metadata_in_the_wrong_kind_of_cell(index: int, cell, message: str) -> None:
    cells = good_cells()
    cells[index] = cell
    err = error(*cells)
    assert err.cell == index and message in str(err)


def test_hidden_cases_must_be_literal_data() -> None:
    cells = good_cells()
    cells[2] = code(CHECK.replace("[1.0, -2.0]", "np.ones(2)"), id="hw2.bellman_backup.check", kind="check", points=5)
    err = error(*cells)
    assert err.line == 5 and "must be literal data" in str(err) and "np.ones(2)" in str(err)


def test_hidden_cases_must_match_the_check() -> None:
    cells = good_cells()
    cells[2] = code(
        CHECK.replace(
            'hidden_cases("hw2.bellman_backup", bellman_backup', 'hidden_cases("hw2.value_iteration", bellman_backup'
        ),
        id="hw2.bellman_backup.check",
        kind="check",
        points=5,
    )
    assert "for the question this cell checks" in str(error(*cells))


def test_check_cell_problems() -> None:
    cells = good_cells()
    cells[2] = code('check("hw2.bellman_backup", value_iteration)', id="c", kind="check", points=3)
    assert "checks 'bellman_backup'" in str(error(*cells))
    cells[2] = code('check("hw2.nonexistent", bellman_backup)', id="c", kind="check", points=3)
    assert "no question 'hw2.nonexistent'" in str(error(*cells))
    cells[2] = code("print(1)", id="c", kind="check", points=3)
    assert "exactly once" in str(error(*cells))
    cells[1] = code("### BEGIN SOLUTION\nx = 1\n### END SOLUTION", id="other", kind="solution")
    cells[2] = code('check("hw2.bellman_backup", bellman_backup)', id="c", kind="check", points=3)
    assert "no solution cell with id 'hw2.bellman_backup'" in str(error(*cells))


def test_written_cells_need_points_and_a_visible_rubric() -> None:
    cells = good_cells()
    cells[4] = md("### BEGIN SOLUTION\nA\n### END SOLUTION", id="t.why", kind="written", rubric=["r"])
    assert "needs points" in str(error(*cells))
    cells[4] = md("### BEGIN SOLUTION\nA\n### END SOLUTION", id="t.why", kind="written", points=1)
    assert "needs a rubric" in str(error(*cells))
    cells[4] = md(
        "### BEGIN SOLUTION\nA\n### END SOLUTION",
        id="t.why",
        kind="written",
        points=1,
        rubric=["1 point: something never shown"],
    )
    assert "is not shown to students" in str(error(*cells))


def test_case_names_are_unique_across_public_and_hidden() -> None:
    public = get_question("hw2.bellman_backup").cases[0].name
    cells = good_cells()
    cells[2] = code(CHECK.replace("a hidden one", public), id="hw2.bellman_backup.check", kind="check", points=5)
    assert "case names must be unique" in str(error(*cells))


def test_the_committed_source_notebook_is_valid() -> None:
    nb = nbformat.read("exercises/source/hw2_mdp.ipynb", as_version=4)
    src = parse_source(nb, "exercises/source/hw2_mdp.ipynb")
    assert len(src.questions) >= 3
    assert all(q.hidden for q in src.questions.values()), "every question has hidden cases"
    ids = [c.id for c in src.cells if c.id]
    assert all(re.fullmatch(r"hw2\.[a-z_0-9.]+", i) for i in ids)
