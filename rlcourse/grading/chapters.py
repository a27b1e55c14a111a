"""The exercises of the book's chapters: the question bank's practice questions.

Every chapter of the book ends with an "Exercises" section.  Its autograded
exercises are questions of the same bank as the homework: a check cell calls

    check("ch1.finite_horizon", finite_horizon_values)

and :func:`rlcourse.grading.check` prints the same feedback as in the
homework (per case: passed or failed, what was expected and what came back,
and a hint when the wrong answer matches a known mistake).  Chapter
questions are practice, not graded work: the public cases are all there is,
and the worked solutions are in the book, in a collapsed drop-down after each
check cell (``tests/test_chapter_exercises.py`` runs every solution through
its check and asserts full marks, so that the two cannot drift apart).

One module per chapter.  The questions of chapter ``N`` (its number in the
table of contents) have ids ``ch<N>.<name>`` and live in
``rlcourse/grading/ch<N>.py``, found by
:func:`rlcourse.grading.questions.get_question` from the prefix of the id,
exactly as ``hw2.*`` is found in ``hw2.py``.  Nothing is registered by hand:
adding a chapter's questions is adding its module.  One module per chapter,
rather than one for the whole book, because

* a chapter and its questions change together, and each is owned by the
  editor of that chapter (two people write chapters at once): separate files
  never conflict;
* a check cell imports only its own chapter's questions (and their input
  factories), not every chapter's: the first check of a page stays fast and
  a broken question in one chapter cannot break the checks of another;
* it is the rule the homework already follows (``hw2.py``, ``hw3.py``), so
  there is one rule for the whole bank.

This module holds what the chapter modules share: numerical and
multiple-choice questions (:func:`number_question`, :func:`choice_question`),
and input factories for the environments the chapters use
(``"chapter_gym_mdp"``, ``"chapter_optimal_policy"``,
``"chapter_stochastic_policy"``).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from rlcourse.grading.compare import Verdict, describe, num
from rlcourse.grading.questions import FACTORIES, Case, Mistake, Question

__all__ = ["choice_question", "is_chapter_question", "number_question"]


def is_chapter_question(question_id: str) -> bool:
    """Whether an id names a chapter exercise (``ch<N>.<name>``) rather than a homework question.

    >>> is_chapter_question("ch1.finite_horizon"), is_chapter_question("hw2.value_iteration")
    (True, False)
    """
    prefix = question_id.split(".", 1)[0]
    return prefix.startswith("ch") and prefix[2:].isdigit()


# ----------------------------------------------------------------------
# Input factories shared by the chapters
# ----------------------------------------------------------------------


def _gym_mdp(env_id: str, gamma: float, **kwargs: Any):
    """``TabularMDP.from_gymnasium(gymnasium.make(env_id, **kwargs), gamma)``."""
    import gymnasium as gym

    from rlcourse.mdp import TabularMDP

    if env_id.startswith("rlcourse/"):
        import rlcourse.envs  # noqa: F401  (registers the package's ids)
    return TabularMDP.from_gymnasium(gym.make(env_id, **kwargs), gamma=gamma)


def _optimal_policy(env_id: str, gamma: float, **kwargs: Any) -> np.ndarray:
    """An optimal deterministic policy of that environment's MDP (value iteration to 1e-12)."""
    from rlcourse.dp import value_iteration

    return np.array(value_iteration(_gym_mdp(env_id, gamma, **kwargs), tol=1e-12, max_iter=100_000).policy)


def _stochastic_policy(S: int, A: int, seed: int) -> np.ndarray:
    """A random stochastic policy: row ``s`` holds the probabilities of the ``A`` actions."""
    return np.random.default_rng(seed).dirichlet(np.ones(A), size=S)


FACTORIES.update(
    {
        "chapter_gym_mdp": _gym_mdp,
        "chapter_optimal_policy": _optimal_policy,
        "chapter_stochastic_policy": _stochastic_policy,
    }
)


# ----------------------------------------------------------------------
# Numerical and multiple-choice questions
# ----------------------------------------------------------------------


def _number_compare(name: str):
    def compare(args: Mapping[str, Any], expected: dict, got: Any, options: Mapping[str, Any]) -> Verdict:
        atol = float(expected["atol"])
        if isinstance(got, np.ndarray) and got.ndim == 0:
            got = got[()]
        if not isinstance(got, (np.integer, np.floating)) or isinstance(got, np.bool_):
            return Verdict(False, f"{name} should be a number; got {describe(got)}")
        value = float(got)
        if not np.isfinite(value):
            return Verdict(False, f"{name} should be a finite number; got {value}")
        if abs(value - expected["value"]) <= atol:
            return Verdict(True)
        return Verdict(
            False, f"{name} = {num(value)} is not correct (answers within {num(atol)} of the right value are accepted)"
        )

    return compare


def number_question(
    id: str, title: str, variable: str, value: float, *, atol: float, mistakes: Sequence[tuple[float, str]] = ()
) -> Question:
    """A numerical question: the student sets ``variable`` to a number.

    Parameters
    ----------
    id, title : str
        As for :class:`~rlcourse.grading.questions.Question`.
    variable : str
        The name the student sets (``answer_1_3``); ``None`` is "not attempted yet".
    value : float
        The right answer; any number within ``atol`` of it passes.
    mistakes : sequence of (float, str)
        Wrong values a known mistake gives, each with its hint (shown when the
        answer is within ``atol`` of that value).

    Examples
    --------
    >>> from rlcourse.grading.questions import run_cases
    >>> q = number_question("chx.sum", "A sum", "answer_x", 0.3, atol=1e-3,
    ...                     mistakes=[(0.03, "mind the decimal point")])
    >>> [(r.status, r.hint) for r in run_cases(q, 0.03, q.cases)]
    [('failed', 'mind the decimal point')]
    >>> [r.status for r in run_cases(q, 0.3004, q.cases)]
    ['passed']
    """

    def expected_of(x: float):
        return lambda: {"value": float(x), "atol": float(atol)}

    return Question(
        id=id,
        title=title,
        function=variable,
        returns=("answer",),
        kind="value",
        expected=expected_of(value),
        compare=_number_compare(variable),
        cases=(Case(f"{variable} is within {atol:g} of the answer", {}),),
        mistakes=tuple(Mistake(f"gives {v:g}", hint, expected_of(v)) for v, hint in mistakes),
    )


def _choice_compare(name: str, choices: tuple[str, ...]):
    def compare(args: Mapping[str, Any], expected: dict, got: Any, options: Mapping[str, Any]) -> Verdict:
        listed = ", ".join(repr(c) for c in choices)
        if not isinstance(got, str) or got.strip().lower() not in choices:
            return Verdict(False, f"{name} should be one of {listed} (a string); got {describe(got)}")
        if got.strip().lower() == expected["answer"]:
            return Verdict(True)
        return Verdict(False, f"{name} = {got.strip().lower()!r} is not the right choice")

    return compare


def choice_question(
    id: str, title: str, variable: str, answer: str, *, choices: str = "abcd", hints: Mapping[str, str] | None = None
) -> Question:
    """A multiple-choice question: the student sets ``variable`` to a letter.

    Unlike the homework's multiple-choice questions, whose public test checks
    only the form of the answer, a chapter's check says whether the choice is
    right, and ``hints`` (a hint per wrong letter) say why a wrong one is wrong.

    Examples
    --------
    >>> from rlcourse.grading.questions import run_cases
    >>> q = choice_question("chx.pick", "Pick one", "answer_x", "b", hints={"a": "a is the other lecture's"})
    >>> [(r.status, r.hint) for r in run_cases(q, "A", q.cases)]
    [('failed', "a is the other lecture's")]
    >>> [r.status for r in run_cases(q, " b", q.cases)]
    ['passed']
    """
    options = tuple(choices)
    hints = dict(hints or {})
    unknown = set(hints) - set(options) | ({answer} & set(hints))
    if answer not in options or unknown:
        raise ValueError(
            f"{id}: the answer must be one of {options} and hints only for wrong choices; "
            f"got answer {answer!r}, hints for {sorted(hints)}"
        )

    def expected_of(letter: str):
        return lambda: {"answer": letter}

    return Question(
        id=id,
        title=title,
        function=variable,
        returns=("answer",),
        kind="value",
        expected=expected_of(answer),
        compare=_choice_compare(variable, options),
        cases=(Case(f"{variable} is the right choice", {}),),
        mistakes=tuple(Mistake(f"choice {letter}", hint, expected_of(letter)) for letter, hint in hints.items()),
    )
