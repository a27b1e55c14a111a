"""Graded homework: question bank, in-notebook checks, assignment generation and batch grading.

Students use one function, in the check cell after each question::

    from rlcourse.grading import check
    check("hw2.value_iteration", value_iteration)

Instructors use the command line (see :mod:`rlcourse.cli`)::

    rlcourse assign exercises/source --out exercises
    rlcourse grade submissions/*.ipynb --source exercises/source --out graded --jobs 2

Modules
-------
_cases
    :class:`Case` and :func:`make`: test cases as data, and the factories
    that build their inputs (numpy only; shared with the harness).
questions
    :class:`~rlcourse.grading.questions.Question`: what a graded question
    is; the bank, by id.
compare
    RL-aware comparisons (values up to the solver's guarantee, policies up
    to ties, statistics over seeds).
check
    :func:`check` and :func:`hidden_cases`, run in the notebook.
markers
    The solution / hidden-test markers of the source notebooks.
assign
    Source notebooks -> student notebooks.
grade, report
    Batch grading in fresh kernels; JSON reports, CSV gradebook, Gradescope.
hw2
    The questions of homework 2 ("MDP").

``assign`` and ``grade`` need the optional ``grade`` extra
(``pip install "rlcourse[grade]"``: nbformat, nbclient, ipykernel); the rest
needs numpy only.
"""

from __future__ import annotations

from rlcourse.grading.check import check, hidden_cases
from rlcourse.grading._cases import Case, Make, make
from rlcourse.grading.questions import Question, get_question

__all__ = ["Case", "Make", "Question", "check", "get_question", "hidden_cases", "make"]
