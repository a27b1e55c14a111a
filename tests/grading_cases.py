"""Running a question's cases against an answer in the tests of the homework modules."""

from __future__ import annotations

from rlcourse.grading.questions import get_question, run_cases


def results(question_id, answer, cases=None):
    """The case results of ``answer`` on the question's public cases (or on ``cases``)."""
    question = get_question(question_id)
    return run_cases(question, answer, question.cases if cases is None else cases)


def public(question_id, *indices):
    """Some of the question's public cases, by index."""
    cases = get_question(question_id).cases
    return [cases[i] for i in indices]


def assert_all_pass(question_id, answer, cases=None):
    out = results(question_id, answer, cases)
    assert [r.status for r in out] == ["passed"] * len(out), [(r.name, r.message) for r in out if not r.passed]


def assert_hint(question_id, answer, words, cases=None):
    """Every case fails, and with the hint that contains ``words``."""
    for r in results(question_id, answer, cases):
        assert r.status == "failed", (r.name, r.status, r.message)
        assert words in r.hint, (r.name, r.message, r.hint)
