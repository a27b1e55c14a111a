"""Source notebooks: their cell metadata, solution and hidden-test markers, and the student version.

A source notebook (``exercises/source/hw2_mdp.ipynb``) is the instructor's
notebook, solutions included.  Its cells say what they are in their
metadata, under the key ``rlcourse``::

    {"id": "hw2.value_iteration", "kind": "solution"}
    {"id": "hw2.value_iteration.check", "kind": "check", "points": 5}
    {"id": "hw2.why_left", "kind": "written", "points": 3, "rubric": ["1 point: ...", ...]}

========== ====== =============================================================
kind       cell   what happens to it
========== ====== =============================================================
setup      code   given to students as is; re-inserted from the source when grading
demo       code   given as is (pictures, explorations); not run when grading
solution   code   ``### BEGIN SOLUTION`` ... ``### END SOLUTION`` regions become a
                  stub raising ``NotImplementedError`` with a hint (from a
                  ``### HINT: ...`` line in the region, or the cell's ``hint``
                  metadata), or the code of a ``### STUB: ...`` line
check      code   ``check("<question id>", <function>)``; ``### BEGIN HIDDEN TESTS``
                  ... ``### END HIDDEN TESTS`` regions (a ``hidden_cases(...)``
                  call) are removed; needs ``points`` = public + hidden points
written    md     the solution region becomes "YOUR ANSWER HERE"; needs ``points``
                  and a ``rubric`` that the students can see
========== ====== =============================================================

Every code cell needs an ``id`` and a ``kind``; ids are unique and stable
(the grader matches the student's cells to the source by id).  Markdown
cells without metadata are prose.  Every problem (an unclosed, nested or
misspelt marker, an END without BEGIN, a duplicate id, a check cell without
points, a marker in the wrong kind of cell) is a :class:`MarkerError` that
names the notebook, the cell (index and id) and the line.

The hidden cases are written as data, a literal ``hidden_cases`` call::

    ### BEGIN HIDDEN TESTS
    hidden_cases("hw2.value_iteration", value_iteration, [
        Case("random MDP, 10 states", {"mdp": make("random_mdp", S=10, A=3, rng=5), "tol": 1e-6}),
    ])
    ### END HIDDEN TESTS

and read by :func:`parse_source` without running any code.  Seeds of a
stochastic case may be written ``seeds=range(100, 120)``.  The answer of a
multiple-choice question lives here too, and only here (the package holds
none, so students cannot read it)::

    hidden_cases("hw2.notation", answer_notation, [
        Case("the right letter", {}, points=1, options={"answer": "b"}),
    ])
"""

from __future__ import annotations

import ast
import copy
import json
import re
import textwrap
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

__all__ = [
    "KINDS",
    "MarkerError",
    "QuestionCells",
    "SourceCell",
    "SourceNotebook",
    "parse_source",
    "student_notebook",
]

BEGIN_SOLUTION = "### BEGIN SOLUTION"
END_SOLUTION = "### END SOLUTION"
BEGIN_HIDDEN = "### BEGIN HIDDEN TESTS"
END_HIDDEN = "### END HIDDEN TESTS"
HINT = "### HINT:"
STUB = "### STUB:"
MARKERS = {
    BEGIN_SOLUTION: ("solution", "begin"),
    END_SOLUTION: ("solution", "end"),
    BEGIN_HIDDEN: ("hidden", "begin"),
    END_HIDDEN: ("hidden", "end"),
}
ANSWER_HERE = "YOUR ANSWER HERE"

KINDS = {"code": ("setup", "demo", "solution", "check"), "markdown": ("written",)}

_NEAR_MISS = re.compile(r"^\s*#+\s*(begin|end)\s+(solution|hidden\s*tests?)\b", re.IGNORECASE)
_NEAR_DIRECTIVE = re.compile(r"^\s*#+\s*(hint|stub)\s*:", re.IGNORECASE)


class MarkerError(ValueError):
    """A problem in a source notebook, located by notebook, cell and line."""

    def __init__(self, notebook: str, cell: int | None, cell_id: str | None, line: int | None, message: str):
        self.notebook, self.cell, self.cell_id, self.line = notebook, cell, cell_id, line
        where = [notebook]
        if cell is not None:
            where.append(f"cell {cell}" + (f" (id {cell_id!r})" if cell_id else ""))
        if line is not None:
            where.append(f"line {line}")
        super().__init__(", ".join(where) + ": " + message)


@dataclass(frozen=True)
class Region:
    kind: str  # "solution" or "hidden"
    begin: int  # 0-based line index of the BEGIN marker
    end: int  # 0-based line index of the END marker
    indent: str
    hint: str | None
    stub: list[str] | None


@dataclass
class SourceCell:
    """One cell of a source notebook and what it is."""

    index: int
    cell: dict
    id: str | None
    kind: str | None  # None: markdown prose (or a raw cell)
    points: float | None = None
    rubric: tuple[str, ...] = ()
    regions: list[Region] = field(default_factory=list)
    question: str | None = None  # check cells: the question id they check
    function: str | None = None  # check cells: the name passed to check


@dataclass
class QuestionCells:
    """The cells of one auto-graded question in a source notebook."""

    id: str
    solution: str  # id of the solution cell
    check: str  # id of the check cell
    function: str
    points: float
    hidden: list = field(default_factory=list)  # Case objects


@dataclass
class SourceNotebook:
    """A parsed and validated source notebook."""

    path: str
    name: str  # the assignment name: the file name without .ipynb
    nb: Any
    cells: list[SourceCell]
    questions: dict[str, QuestionCells]

    def cell(self, cell_id: str) -> SourceCell:
        for c in self.cells:
            if c.id == cell_id:
                return c
        raise KeyError(cell_id)

    @property
    def written(self) -> list[SourceCell]:
        return [c for c in self.cells if c.kind == "written"]


# ----------------------------------------------------------------------
# Regions
# ----------------------------------------------------------------------


def _lines(source: Any) -> list[str]:
    text = "".join(source) if isinstance(source, list) else str(source)
    return text.split("\n")


def find_regions(lines: list[str], fail) -> list[Region]:
    """The marked regions of a cell; ``fail(line_index, message)`` raises."""
    regions: list[Region] = []
    open_kind, open_at, indent, hint, stub = None, None, "", None, None
    for i, line in enumerate(lines):
        text = line.strip()
        marker = MARKERS.get(text)
        if marker is None and _NEAR_MISS.match(line):
            fail(i, f"{text!r} looks like a marker but is not exactly one of {', '.join(repr(m) for m in MARKERS)}")
        if marker is None:
            if text.startswith(HINT) or text.startswith(STUB):
                if open_kind != "solution":
                    fail(i, f"{text.split(':')[0]}: lines belong inside a {BEGIN_SOLUTION} region")
                if text.startswith(HINT):
                    hint = text[len(HINT) :].strip()
                else:
                    stub = (stub or []) + [text[len(STUB) :].strip()]
            elif _NEAR_DIRECTIVE.match(line):
                fail(i, f"{text!r} looks like a directive but is not exactly '{HINT} ...' or '{STUB} ...'")
            continue
        kind, edge = marker
        if edge == "begin":
            if open_kind is not None:
                fail(i, f"{text} inside the region opened on line {open_at + 1}: regions cannot be nested")
            open_kind, open_at, indent, hint, stub = kind, i, line[: len(line) - len(line.lstrip())], None, None
        else:
            if open_kind is None:
                fail(i, f"{text} without a matching BEGIN")
            if open_kind != kind:
                fail(i, f"{text} closes the {open_kind} region opened on line {open_at + 1}")
            regions.append(Region(kind, open_at, i, indent, hint, stub))
            open_kind = None
    if open_kind is not None:
        fail(open_at, f"{lines[open_at].strip()} is never closed")
    return regions


def _strip(lines: list[str], regions: list[Region], replace) -> str:
    out: list[str] = []
    position = 0
    for region in regions:
        out.extend(lines[position : region.begin])
        out.extend(replace(region))
        position = region.end + 1
    out.extend(lines[position:])
    return "\n".join(out)


def _code_stub(region: Region, default_hint: str | None) -> list[str]:
    if region.kind == "hidden":
        return []
    if region.stub is not None:
        return [region.indent + "# YOUR CODE HERE"] + [region.indent + line for line in region.stub]
    hint = region.hint or default_hint or "write your code here"
    lines = [region.indent + "# YOUR CODE HERE"]
    one_line = region.indent + f"raise NotImplementedError({json.dumps(hint, ensure_ascii=False)})"
    if len(one_line) <= 100:
        return lines + [one_line]
    chunks = textwrap.wrap(
        hint, 96 - len(region.indent), break_long_words=False, break_on_hyphens=False, drop_whitespace=False
    )
    lines.append(region.indent + "raise NotImplementedError(")
    lines += [region.indent + "    " + json.dumps(chunk, ensure_ascii=False) for chunk in chunks]
    return lines + [region.indent + ")"]


def _trim(text: str) -> str:
    return "\n".join(line.rstrip() for line in text.rstrip().split("\n"))


# ----------------------------------------------------------------------
# Hidden cases: literal data, read without running code
# ----------------------------------------------------------------------


def _literal(node: ast.AST, fail) -> Any:
    from rlcourse.grading._cases import Case, make

    if isinstance(node, ast.Constant):
        return node.value
    if (
        isinstance(node, ast.UnaryOp)
        and isinstance(node.op, (ast.USub, ast.UAdd))
        and isinstance(node.operand, ast.Constant)
        and isinstance(node.operand.value, (int, float))
    ):
        return -node.operand.value if isinstance(node.op, ast.USub) else node.operand.value
    if isinstance(node, (ast.List, ast.Tuple)):
        return [_literal(x, fail) for x in node.elts]
    if (
        isinstance(node, ast.BinOp)
        and isinstance(node.op, ast.Mult)
        and isinstance(node.left, ast.List)
        and isinstance(node.right, ast.Constant)
        and type(node.right.value) is int
    ):
        return _literal(node.left, fail) * node.right.value  # [0] * 11
    if (
        isinstance(node, ast.Call)
        and isinstance(node.func, ast.Name)
        and node.func.id == "range"
        and not node.keywords
        and 1 <= len(node.args) <= 3
    ):
        bounds = [_literal(a, fail) for a in node.args]
        if not all(type(b) is int for b in bounds):
            fail(node, "range(...) in hidden cases takes integer literals")
        return list(range(*bounds))  # seeds=range(100, 120)
    if isinstance(node, ast.Dict):
        if any(k is None or not isinstance(k, ast.Constant) for k in node.keys):
            fail(node, "dictionary keys must be strings")
        return {k.value: _literal(v, fail) for k, v in zip(node.keys, node.values)}
    if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id in ("Case", "make"):
        args = [_literal(a, fail) for a in node.args]
        kwargs = {kw.arg: _literal(kw.value, fail) for kw in node.keywords if kw.arg is not None}
        if len(kwargs) != len(node.keywords):
            fail(node, "no **kwargs in hidden cases")
        try:
            if node.func.id == "make":
                return make(*args, **kwargs)
            if "seeds" in kwargs and kwargs["seeds"] is not None:
                kwargs["seeds"] = tuple(kwargs["seeds"])
            kwargs["hidden"] = True
            return Case(*args, **kwargs)
        except (TypeError, ValueError) as err:
            fail(node, f"{node.func.id}(...): {err}")
    fail(
        node,
        f"hidden cases must be literal data (numbers, strings, lists, dicts, range(...), Case(...), make(...)); "
        f"found {ast.unparse(node)[:60]!r}",
    )


def _call(tree: ast.Module, name: str) -> list[ast.Call]:
    return [
        n.value
        for n in tree.body
        if isinstance(n, ast.Expr)
        and isinstance(n.value, ast.Call)
        and isinstance(n.value.func, ast.Name)
        and n.value.func.id == name
    ]


# ----------------------------------------------------------------------
# The notebook
# ----------------------------------------------------------------------


def parse_source(nb: Any, path: str) -> SourceNotebook:
    """Validate a source notebook and describe its cells and questions.

    Parameters
    ----------
    nb : nbformat.NotebookNode or dict
        The notebook, as read by ``nbformat.read(path, as_version=4)``.
    path : str
        Its path, for messages; its file name (without ``.ipynb``) is the
        assignment's name.

    Raises
    ------
    MarkerError
        Naming the notebook, the cell (index and id) and the line.
    """
    from pathlib import PurePath

    from rlcourse.grading.questions import get_question

    name = PurePath(path).name.removesuffix(".ipynb")
    cells: list[SourceCell] = []
    seen: dict[str, int] = {}
    questions: dict[str, QuestionCells] = {}
    solutions: set[str] = set()

    for index, cell in enumerate(nb["cells"]):
        meta = cell.get("metadata", {}).get("rlcourse")
        cell_type = cell["cell_type"]
        cell_id = meta.get("id") if isinstance(meta, Mapping) else None

        def fail(line: int | None, message: str, _index=index, _id=cell_id) -> None:
            raise MarkerError(path, _index, _id, None if line is None else line + 1, message)

        lines = _lines(cell.get("source", ""))
        if meta is None:
            if cell_type == "code":
                fail(
                    None,
                    'every code cell of a source notebook needs metadata {"rlcourse": {"id": ..., '
                    '"kind": "setup" | "demo" | "solution" | "check"}}',
                )
            for i, line in enumerate(lines):
                if MARKERS.get(line.strip()) or _NEAR_MISS.match(line):
                    fail(
                        i,
                        f"{line.strip()!r} in a {cell_type} cell without rlcourse metadata: "
                        "only solution, check and written cells have markers",
                    )
            cells.append(SourceCell(index, cell, None, None))
            continue
        if not isinstance(meta, Mapping):
            fail(None, f"rlcourse metadata must be a mapping; got {meta!r}")
        kind = meta.get("kind")
        if cell_type not in KINDS or kind not in KINDS[cell_type]:
            allowed = KINDS.get(cell_type, ())
            fail(
                None,
                f"a {cell_type} cell cannot have kind {kind!r}; "
                + (f"allowed: {', '.join(allowed)}" if allowed else "only code and markdown cells are graded"),
            )
        if not isinstance(cell_id, str) or not re.fullmatch(r"[A-Za-z0-9_.\-]+", cell_id):
            fail(None, f"the id must be a non-empty string of letters, digits, '.', '_' and '-'; got {cell_id!r}")
        if cell_id in seen:
            fail(None, f"id {cell_id!r} is also used by cell {seen[cell_id]}: ids must be unique")
        seen[cell_id] = index
        points = meta.get("points")
        if points is not None and (isinstance(points, bool) or not isinstance(points, (int, float)) or points < 0):
            fail(None, f"points must be a number >= 0; got {points!r}")
        regions = find_regions(lines, fail)
        allowed_regions = {"solution": {"solution"}, "written": {"solution"}, "check": {"hidden"}}.get(kind, set())
        for region in regions:
            if region.kind not in allowed_regions:
                marker = BEGIN_SOLUTION if region.kind == "solution" else BEGIN_HIDDEN
                where = {"solution": "solution and written", "hidden": "check"}[region.kind]
                fail(region.begin, f"{marker} in a {kind} cell: only {where} cells have these regions")
        if kind in ("solution", "written") and not any(r.kind == "solution" for r in regions):
            fail(None, f"a {kind} cell needs a {BEGIN_SOLUTION} ... {END_SOLUTION} region")
        source_cell = SourceCell(index, cell, cell_id, kind, None if points is None else float(points), regions=regions)

        if kind == "solution":
            solutions.add(cell_id)
        if kind == "written":
            if points is None:
                fail(None, "a written cell needs points")
            rubric = meta.get("rubric")
            if isinstance(rubric, str):
                rubric = [rubric]
            if not rubric or not all(isinstance(r, str) and r.strip() for r in rubric):
                fail(None, "a written cell needs a rubric: a list of strings (shown to students)")
            source_cell.rubric = tuple(rubric)
            shown = _normal(_strip(lines, regions, lambda r: [ANSWER_HERE]))
            if cells and cells[-1].cell["cell_type"] == "markdown":
                shown += " " + _normal("".join(cells[-1].cell.get("source", "")))
            for item in rubric:
                if _normal(item) not in shown:
                    fail(
                        None,
                        f"rubric item {item!r} is not shown to students: write it in this cell "
                        "(outside the solution region) or in the markdown cell just before it",
                    )
        if kind == "check":
            if points is None:
                fail(None, "a check cell needs points (the question's public + hidden points)")
            _parse_check(source_cell, lines, path, questions, solutions, get_question)
        cells.append(source_cell)

    return SourceNotebook(path, name, nb, cells, questions)


def _normal(text: str) -> str:
    return " ".join(text.split())


def _parse_check(cell: SourceCell, lines: list[str], path: str, questions: dict, solutions: set, get_question) -> None:
    def fail(line: int | None, message: str) -> None:
        raise MarkerError(path, cell.index, cell.id, None if line is None else line + 1, message)

    hidden_lines = set()
    for region in cell.regions:
        hidden_lines.update(range(region.begin, region.end + 1))
    visible = "\n".join("" if i in hidden_lines else line for i, line in enumerate(lines))
    try:
        tree = ast.parse(visible)
    except SyntaxError as err:
        fail((err.lineno or 1) - 1, f"syntax error: {err.msg}")
    calls = _call(tree, "check")
    if len(calls) != 1:
        fail(
            None,
            f'a check cell calls check("<question id>", <function>) exactly once (outside hidden '
            f"regions); found {len(calls)} calls",
        )
    call = calls[0]
    if (
        len(call.args) != 2
        or call.keywords
        or not isinstance(call.args[0], ast.Constant)
        or not isinstance(call.args[0].value, str)
        or not isinstance(call.args[1], ast.Name)
    ):
        fail(call.lineno - 1, 'write the check as check("<question id>", <name of the function or variable>)')
    qid, function = call.args[0].value, call.args[1].id
    try:
        question = get_question(qid)
    except KeyError as err:
        fail(call.lineno - 1, str(err).strip('"'))
    if function != question.function:
        fail(
            call.lineno - 1, f"{qid} checks {question.function!r} (see rlcourse.grading); this cell passes {function!r}"
        )
    if qid in questions:
        fail(call.lineno - 1, f"{qid} is already checked by cell {questions[qid].check!r}")
    if qid not in solutions:
        fail(call.lineno - 1, f"no solution cell with id {qid!r} comes before this check cell")

    hidden = []
    for region in cell.regions:
        body = lines[region.begin + 1 : region.end]
        indent = min((len(x) - len(x.lstrip()) for x in body if x.strip()), default=0)
        text = "\n".join(x[indent:] for x in body)

        def fail_at(node: ast.AST, message: str, _offset=region.begin + 1) -> None:
            fail(_offset + getattr(node, "lineno", 1) - 1, message)

        try:
            tree = ast.parse(text)
        except SyntaxError as err:
            fail(region.begin + (err.lineno or 1), f"syntax error in the hidden tests: {err.msg}")
        calls = _call(tree, "hidden_cases")
        others = [n for n in tree.body if not isinstance(n, (ast.Import, ast.ImportFrom))]
        if len(calls) != 1 or len(others) != 1:
            fail(region.begin, 'a hidden-test region holds one call hidden_cases("<question id>", <function>, [...])')
        call = calls[0]
        if (
            len(call.args) != 3
            or call.keywords
            or not isinstance(call.args[0], ast.Constant)
            or call.args[0].value != qid
            or not isinstance(call.args[1], ast.Name)
            or call.args[1].id != function
        ):
            fail_at(
                call, f'write hidden_cases("{qid}", {function}, [Case(...), ...]) for the question this cell checks'
            )
        cases = _literal(call.args[2], fail_at)
        if not isinstance(cases, list) or not all(type(c).__name__ == "Case" for c in cases):
            fail_at(call.args[2], "the third argument of hidden_cases is a list of Case(...)")
        hidden.extend(cases)
    if question.choices:
        letters = ", ".join(repr(c) for c in question.choices)
        for case in hidden:
            answer = case.options.get("answer")
            if not isinstance(answer, str) or answer not in question.choices:
                fail(
                    None,
                    f"{qid} is multiple choice: its hidden case {case.name!r} must give the right letter, "
                    f"options={{'answer': ...}} with one of {letters}; got {answer!r}",
                )
        if not hidden:
            fail(
                None,
                f"{qid} is multiple choice: a hidden case must give the right letter "
                "(Case('the right letter', {}, points=1, options={'answer': ...}))",
            )
    names = [c.name for c in question.cases] + [c.name for c in hidden]
    duplicates = sorted({n for n in names if names.count(n) > 1})
    if duplicates:
        fail(None, f"case names must be unique within {qid}; repeated: {duplicates}")
    public, secret = question.public_points, float(sum(c.points for c in hidden))
    if abs(public + secret - cell.points) > 1e-9:
        fail(
            None,
            f"points is {cell.points:g}, but the cases of {qid} are worth {public:g} public + "
            f"{secret:g} hidden = {public + secret:g}",
        )
    cell.question, cell.function = qid, function
    questions[qid] = QuestionCells(qid, qid, cell.id, function, cell.points, hidden)


# ----------------------------------------------------------------------
# The student version
# ----------------------------------------------------------------------


def student_source(cell: SourceCell) -> str:
    """The source of a cell as students get it (solutions stubbed, hidden tests removed)."""
    lines = _lines(cell.cell.get("source", ""))
    if not cell.regions:
        return (
            "".join(cell.cell.get("source", ""))
            if isinstance(cell.cell.get("source"), list)
            else str(cell.cell.get("source", ""))
        )
    if cell.kind == "written":
        return _trim(_strip(lines, cell.regions, lambda r: [ANSWER_HERE]))
    default_hint = cell.cell.get("metadata", {}).get("rlcourse", {}).get("hint")
    return _trim(_strip(lines, cell.regions, lambda r: _code_stub(r, default_hint)))


def student_notebook(source: SourceNotebook) -> Any:
    """The student version of a source notebook, without outputs (see :func:`student_source`)."""
    nb = copy.deepcopy(source.nb)
    for cell, src in zip(nb["cells"], source.cells):
        cell["source"] = student_source(src)
        if cell["cell_type"] == "code":
            cell["outputs"] = []
            cell["execution_count"] = None
        meta = cell.setdefault("metadata", {})
        meta.pop("execution", None)
        if src.kind in ("setup", "check"):
            meta["editable"] = False
            meta["deletable"] = False
    nb["metadata"].setdefault("rlcourse", {})
    nb["metadata"]["rlcourse"] = {"assignment": source.name}
    return nb
