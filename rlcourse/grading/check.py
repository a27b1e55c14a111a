"""The in-notebook check: ``check("hw2.value_iteration", value_iteration)``.

A check cell after each question runs that question's *public* test cases
against the student's function, in the student's kernel, and prints one
line per case (pass or fail, with the points), what was expected and what
came back for a failure, and a targeted hint when the wrong answer matches
a known mistake.  It ends with

    public tests passed: 3/4 cases (3/4 points). Hidden tests run when your work is graded.

and never claims that *all* tests passed: the grader also runs hidden cases.
``check`` never raises, so a notebook with a broken answer keeps running,
and its output is deterministic (rounded numbers, no timings).  Its first
line (the question) is printed before the cases run, and each case runs
under a time limit (:data:`TIME_LIMIT` seconds), so that an answer that
never returns is stopped and named instead of hanging the notebook.

The score a student gets is not computed here: ``rlcourse grade`` runs the
cases again, with the hidden ones, and compares the answers in its own
process.
"""

from __future__ import annotations

import textwrap
from collections.abc import Sequence
from typing import Any

from rlcourse.grading._cases import Case
from rlcourse.grading.questions import CaseResult, format_points, get_question, run_cases, total

__all__ = ["check", "format_results", "hidden_cases"]

WIDTH = 92
#: Seconds each public case may run in ``check``.
TIME_LIMIT = 30.0


def _points(x: float, of: float) -> str:
    if of == 0:
        return "no points"
    unit = "point" if of == 1 else "points"
    return f"{format_points(x)}/{format_points(of)} {unit}"


def _indent(text: str, prefix: str) -> str:
    lines = []
    for line in text.splitlines():
        if len(prefix + line) > WIDTH:
            lines.extend(
                textwrap.wrap(
                    line, WIDTH, initial_indent=prefix, subsequent_indent=prefix + "  ", break_on_hyphens=False
                )
            )
        else:
            lines.append(prefix + line)
    return "\n".join(lines)


def format_results(results: Sequence[CaseResult]) -> list[str]:
    """The per-case lines that ``check`` prints (also used in the grader's feedback)."""
    scored, possible = total(results)
    statuses = {r.status for r in results}
    if results and len(statuses) == 1 and statuses <= {"not_attempted", "reference", "missing"}:
        return [_indent(f"{results[0].message} ({_points(0, possible)})", "  ")]
    lines = []
    for r in results:
        tag = "[pass]" if r.passed else "[FAIL]"
        lines.append(f"  {tag} {r.name} ({_points(r.points, r.max_points)})")
        if not r.passed:
            if r.message:
                lines.append(_indent(r.message, "      "))
            if r.hint:
                lines.append(_indent("hint: " + r.hint, "      "))
    return lines


def _run(
    question_id: str, answer: Any, cases: Sequence[Case] | None, time_limit: float | None = None
) -> tuple[Any, list[CaseResult]]:
    question = get_question(question_id)
    return question, run_cases(question, answer, question.cases if cases is None else cases, time_limit=time_limit)


def check(question_id: str, answer: Any, *, time_limit: float | None = TIME_LIMIT) -> None:
    """Run the public tests of a question and print the results.

    Parameters
    ----------
    question_id : str
        For example ``"hw2.value_iteration"``.
    answer : callable or value
        Your function (or, for a multiple-choice or numeric question, your
        answer).
    time_limit : float, optional
        Seconds each case may run before it is stopped (None: no limit).

    Examples
    --------
    >>> def value_iteration(mdp, tol=1e-8):
    ...     raise NotImplementedError("start from v = 0 and apply the backup")
    >>> check("hw2.value_iteration", value_iteration)
    hw2.value_iteration: Value iteration
      not attempted yet: `value_iteration` raises NotImplementedError (0/4 points)
    public tests passed: 0/4 cases (0/4 points). Hidden tests run when your work is graded.
    """
    try:
        question = get_question(question_id)
    except Exception as err:  # check must never stop the notebook
        print(f"{question_id}: the check could not run ({type(err).__name__}: {err})")
        return
    print(f"{question.id}: {question.title}", flush=True)
    try:
        question, results = _run(question_id, answer, None, time_limit)
    except Exception as err:
        print(f"  the check could not run ({type(err).__name__}: {err})")
        return
    for line in format_results(results):
        print(line)
    scored, possible = total(results)
    passed = sum(r.passed for r in results)
    print(f"public tests passed: {passed}/{len(results)} cases ({_points(scored, possible)}). " + _closing(question.id))


def _closing(question_id: str) -> str:
    """The last sentence of a check: a homework question has hidden tests, a chapter's practice question none."""
    from rlcourse.grading.chapters import is_chapter_question

    if is_chapter_question(question_id):
        return "A chapter exercise: these are all its tests."
    return "Hidden tests run when your work is graded."


def hidden_cases(question_id: str, answer: Any, cases: Sequence[Case]) -> None:
    """Declare the hidden cases of a question (source notebooks only) and run them.

    In the instructor's source notebook this call sits between ``### BEGIN
    HIDDEN TESTS`` and ``### END HIDDEN TESTS``: ``rlcourse assign`` removes
    it from the student version, and ``rlcourse grade`` reads the cases from
    the source (without running this cell).  Run in the source notebook, it
    checks the instructor's solution against them.
    """
    try:
        cases = [case if case.hidden else _as_hidden(case) for case in cases]
        question, results = _run(question_id, answer, cases)
    except Exception as err:
        print(f"{question_id}: the hidden cases could not run ({type(err).__name__}: {err})")
        return
    scored, possible = total(results)
    passed = sum(r.passed for r in results)
    print(
        f"hidden tests (instructor's copy; removed from the student version): {passed}/{len(results)} cases "
        f"({_points(scored, possible)})"
    )
    failed = [r for r in results if not r.passed]
    for line in format_results(failed):
        print(line)


def _as_hidden(case: Case) -> Case:
    import dataclasses

    return dataclasses.replace(case, hidden=True)
