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
    Source notebooks -> student notebooks (the solutions graded first).
grade, report
    Batch grading in fresh, sandboxed kernels; JSON reports, CSV gradebook
    with report digests (``--verify``), Gradescope.
hw2, hw3, walker_project
    The questions of each homework.

The machinery of a graded kernel, private: ``_harness`` (runs the cases in
the kernel), ``_launch`` (starts the kernel: limits, audit hook),
``_audit`` (the hook and its flags), ``_sandbox`` (bubblewrap),
``_session`` (drives the kernel, reads its channel) and ``_kernel`` (the
nbclient fixes shared with the book build and nbval).

``assign`` and ``grade`` need the optional ``grade`` extra
(``pip install "rlcourse[grade]"``: nbformat, nbclient, ipykernel); the rest
needs numpy only.
"""

from __future__ import annotations

from rlcourse.grading._cases import Case, Make, make
from rlcourse.grading.check import check, hidden_cases
from rlcourse.grading.questions import Question, get_question

__all__ = ["Case", "Make", "Question", "check", "get_question", "hidden_cases", "make"]
