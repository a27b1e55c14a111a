"""The question bank: what a graded question is, its test cases, and how a case is judged.

A question (``"hw2.value_iteration"``) is defined once, in the package, by

* the **expected answer**, computed from the package's own reference
  implementation (``rlcourse.dp.value_iteration`` and friends);
* its **public test cases**, as data (:class:`~rlcourse.grading._cases.Case`):
  each argument is a literal (a number, a list) or a ``Make`` naming a small
  factory and its keyword arguments (``make("russell_norvig_4x3", gamma=0.9)``),
  so that the same inputs can be rebuilt in the student's kernel and in the
  grader's process (:mod:`rlcourse.grading._cases`, shared with the harness);
* the **comparison**, which knows what a correct answer looks like in RL
  (values up to the tolerance the solver guarantees, policies up to ties,
  statistics over seeds for learners), see :mod:`rlcourse.grading.compare`;
* its **known mistakes**: wrong implementations of the classic errors, each
  with a targeted hint, shown when a wrong answer matches one of them;
* the package functions a student must **not** call in their answer.

Hidden cases are *not* here (students have the package): they are written in
the source notebook's hidden-test regions and read by the grader from the
source folder.

The questions of an assignment live in a module named after the prefix of
their ids: ``"hw2.value_iteration"`` is defined in :mod:`rlcourse.grading.hw2`,
which :func:`get_question` imports on first use.  Adding a homework set is
adding such a module (and its notebook); nothing else needs to change.
"""

from __future__ import annotations

import importlib
import json
import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from rlcourse.grading import _harness
from rlcourse.grading._cases import FACTORIES, Case, Make, build_args, make, make_parts
from rlcourse.grading.compare import Verdict, decode

__all__ = [
    "FACTORIES",
    "Case",
    "CaseResult",
    "Make",
    "Mistake",
    "Question",
    "build_args",
    "choice_question",
    "evaluate_case",
    "get_question",
    "make",
    "make_parts",
    "register",
    "run_cases",
    "settle_hints",
]


# ----------------------------------------------------------------------
# Mistakes, questions
# ----------------------------------------------------------------------


@dataclass(frozen=True)
class Mistake:
    """A classic wrong answer and the hint to show when a student's answer matches it.

    ``expected`` has the signature of :attr:`Question.expected` and returns
    what the mistaken implementation would return (in the same form), or
    None where the mistake does not apply (say, the discount ignored on a
    problem where the undiscounted values are infinite).
    """

    name: str
    hint: str
    expected: Callable[..., Any]


@dataclass(frozen=True)
class Question:
    """A graded question of the bank.

    Parameters
    ----------
    id : str
        ``"<assignment>.<name>"``, stable; the cells of the notebooks use it.
    title : str
        Short human title.
    function : str
        Name of the student's function (or variable, for ``kind="value"``)
        as the check cell passes it.
    returns : tuple of str
        Names of the returned items, e.g. ``("v", "policy")``; a function
        returning several items must return a tuple of that length.
    expected : callable
        ``expected(**args)`` -> the expected answer, computed from the
        package's reference implementation, in whatever form ``compare``
        wants (often a dict of arrays).
    compare : callable
        ``compare(args, expected, got, options) -> Verdict``; ``got`` is the
        decoded answer (an item, or a tuple of items, or for seeded cases a
        list of those).
    cases : tuple of Case
        The public cases.
    reference : tuple of str
        Dotted names of the package functions that compute the expected
        answer.  They are also forbidden in the student's answer.
    forbidden : tuple of str
        Further dotted names the student's answer must not call (a function
        that solves the same problem another way).
    mistakes : tuple of Mistake
    kind : {"function", "value"}
        ``"value"``: the answer is the object itself (a multiple-choice
        letter, a number); ``None`` counts as not attempted.
    seed_arg : str
        Argument that receives the seed in cases with ``seeds``.
    seed_type : {"int", "generator"}
        What that argument receives: the seed itself, or
        ``numpy.random.default_rng(seed)`` (for a function that draws from
        a generator it is given, such as an epsilon-greedy choice).
    choices : tuple of str
        For a multiple-choice question (``kind="value"``): the letters.  The
        right one is not here: only a hidden case of the source notebook
        holds it (``options={"answer": "b"}``); see :func:`choice_question`.
    timeout_hint : str
        The hint for a case that does not finish (the likely cause).
    """

    id: str
    title: str
    function: str
    returns: tuple[str, ...]
    expected: Callable[..., Any]
    compare: Callable[[Mapping[str, Any], Any, Any, Mapping[str, Any]], Verdict]
    cases: tuple[Case, ...]
    reference: tuple[str, ...] = ()
    forbidden: tuple[str, ...] = ()
    mistakes: tuple[Mistake, ...] = ()
    kind: Literal["function", "value"] = "function"
    seed_arg: str = "rng"
    seed_type: Literal["int", "generator"] = "int"
    choices: tuple[str, ...] = ()
    timeout_hint: str = ""

    def __post_init__(self) -> None:
        if self.choices and any("answer" in case.options for case in self.cases):
            raise ValueError(
                f"{self.id}: the answer of a multiple-choice question belongs in a hidden case of the "
                "source notebook, not in the package"
            )
        if self.seed_type not in ("int", "generator"):
            raise ValueError(f"{self.id}: seed_type must be 'int' or 'generator'; got {self.seed_type!r}")
        if "." not in self.id:
            raise ValueError(f"question id {self.id!r} must look like '<assignment>.<name>'")
        if any(case.hidden for case in self.cases):
            raise ValueError(
                f"{self.id}: the package holds public cases only; hidden ones belong in the source notebook"
            )
        names = [case.name for case in self.cases]
        if len(set(names)) != len(names):
            raise ValueError(f"{self.id}: case names must be unique; got {names}")

    @property
    def public_points(self) -> float:
        return float(sum(case.points for case in self.cases))

    @property
    def all_forbidden(self) -> tuple[str, ...]:
        return tuple(dict.fromkeys(self.reference + self.forbidden))

    def harness_spec(self, cases: Sequence[Case]) -> dict[str, Any]:
        """What the harness needs to call the student's function on ``cases`` (JSON-able)."""
        return {
            "question": self.id,
            "function": self.function,
            "kind": self.kind,
            "arity": len(self.returns),
            "seed_arg": self.seed_arg,
            "seed_type": self.seed_type,
            "forbidden": list(self.all_forbidden),
            "cases": [case.call_json() for case in cases],
        }


def choice_question(id: str, title: str, function: str, choices: Sequence[str]) -> Question:
    """A multiple-choice question: ``function`` names a variable holding one of ``choices``.

    Its one public case checks only the form (one of the letters); the right
    letter is in the hidden case of the source notebook,
    ``Case("the right letter", {}, points=1, options={"answer": "b"})``, so
    that nothing the students can read (the package, their notebook, the
    graded kernel) holds it.

    Examples
    --------
    >>> q = choice_question("demo.pick", "Pick one", "answer_pick", "abc")
    >>> q.expected()
    {}
    >>> q.compare({}, {}, "b", {}).passed, q.compare({}, {}, "b", {"answer": "c"}).message
    (True, "answer_pick 'b' is not correct")
    """
    choices = tuple(choices)

    def compare(args: Mapping[str, Any], expected: Any, got: Any, options: Mapping[str, Any]) -> Verdict:
        from rlcourse.grading.compare import choice_equal

        answer = options.get("answer")
        return choice_equal(answer or "", got, choices=choices, format_only=answer is None, name=function)

    letters = ", ".join(repr(c) for c in choices)
    return Question(
        id=id,
        title=title,
        function=function,
        returns=("answer",),
        kind="value",
        expected=lambda: {},
        compare=compare,
        choices=choices,
        cases=(Case(f"the answer is one of {letters}", {}, points=0),),
    )


_BANK: dict[str, Question] = {}


def register(*questions: Question) -> None:
    """Add questions to the bank (called by the assignment modules)."""
    for question in questions:
        if question.id in _BANK and _BANK[question.id] is not question:
            raise ValueError(f"question {question.id!r} is defined twice")
        _BANK[question.id] = question


def get_question(question_id: str) -> Question:
    """The question with this id, importing its assignment module on first use.

    Examples
    --------
    >>> q = get_question("hw2.value_iteration")
    >>> q.function, q.returns
    ('value_iteration', ('v', 'policy'))
    >>> get_question("hw2.nope")
    Traceback (most recent call last):
    ...
    KeyError: "no question 'hw2.nope' in rlcourse.grading.hw2; known: ..."
    """
    if not isinstance(question_id, str) or "." not in question_id:
        raise KeyError(f"question ids look like 'hw2.value_iteration'; got {question_id!r}")
    if question_id not in _BANK:
        prefix = question_id.split(".", 1)[0]
        module = f"rlcourse.grading.{prefix}"
        try:
            importlib.import_module(module)
        except ModuleNotFoundError as err:
            if err.name != module:
                raise
            raise KeyError(f"no question {question_id!r}: there is no assignment module {module}") from None
        if question_id not in _BANK:
            known = ", ".join(sorted(q for q in _BANK if q.startswith(prefix + ".")))
            raise KeyError(f"no question {question_id!r} in {module}; known: {known}")
    return _BANK[question_id]


# ----------------------------------------------------------------------
# Judging one case
# ----------------------------------------------------------------------

CaseStatus = Literal[
    "passed", "failed", "not_attempted", "error", "reference", "missing", "did_not_run", "timeout", "unwatched"
]


@dataclass(frozen=True)
class CaseResult:
    """The verdict on one case, as shown by ``check`` and written to the report."""

    name: str
    hidden: bool
    points: float
    max_points: float
    status: CaseStatus
    message: str = ""
    hint: str = ""
    seconds: float | None = None
    mistakes: tuple[str, ...] = ()  # the known mistakes the answer matches (the hint is one of them)

    @property
    def passed(self) -> bool:
        return self.status == "passed"

    def to_json(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "visibility": "hidden" if self.hidden else "public",
            "points": self.points,
            "max_points": self.max_points,
            "passed": self.passed,
            "status": self.status,
            "message": self.message,
            "hint": self.hint,
            "seconds": self.seconds,
        }


_EXPECTED_CACHE: dict[tuple[str, str], Any] = {}


def expected_for(question: Question, case: Case, args: Mapping[str, Any]) -> Any:
    """The expected answer of a case (cached per process: it depends only on the case)."""
    key = (question.id, json.dumps(case.to_json(), sort_keys=True))
    if key not in _EXPECTED_CACHE:
        _EXPECTED_CACHE[key] = _quietly(question.expected, args)
    return _EXPECTED_CACHE[key]


def mistake_expected_for(question: Question, mistake: Mistake, case: Case, args: Mapping[str, Any]) -> Any:
    """What a known mistake returns on a case (cached per process, like :func:`expected_for`).

    A mistake that cannot be computed on the case (it raises) is cached as
    not applying (None).  The cache matters for mistakes of stochastic
    learners, whose answer is a set of runs of a mistaken learner.
    """
    key = (question.id, "mistake:" + mistake.name, json.dumps(case.to_json(), sort_keys=True))
    if key not in _EXPECTED_CACHE:
        try:
            _EXPECTED_CACHE[key] = _quietly(mistake.expected, args)
        except Exception:  # a mistake that cannot be computed on this case does not apply
            _EXPECTED_CACHE[key] = None
    return _EXPECTED_CACHE[key]


def _quietly(fn: Callable[..., Any], args: Mapping[str, Any]) -> Any:
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with np.errstate(all="ignore"):
            return fn(**args)


def evaluate_case(question: Question, case: Case, record: Mapping[str, Any] | None) -> CaseResult:
    """Judge one case from the raw record the harness produced for it.

    ``record`` is what :func:`rlcourse.grading._harness.call_case` returns
    (status, the encoded answer, the error raised, calls of forbidden
    functions), or None when the case never ran.  The expected answer is
    computed here, in the calling process, from the case's arguments.
    Every known mistake the answer matches is listed; the hint is the first
    one's until :func:`settle_hints` looks at all the cases of the question.
    """

    def result(
        status: CaseStatus, message: str = "", hint: str = "", points: float = 0.0, mistakes: tuple[str, ...] = ()
    ) -> CaseResult:
        seconds = record.get("seconds") if record else None
        return CaseResult(case.name, case.hidden, points, float(case.points), status, message, hint, seconds, mistakes)

    if record is None:
        return result("did_not_run", "this case did not run")
    status = record["status"]
    who = f"`{question.function}`"
    if record.get("reference_calls"):
        calls = record["reference_calls"]
        used = ", ".join(calls[:2]) + (f" and {len(calls) - 2} more" if len(calls) > 2 else "")
        return result("reference", f"{who} uses the package's reference implementation ({used}); write your own")
    if status == "missing":
        return result("missing", f"{who} is not defined: run the cell with your answer first")
    if status == "not_attempted":
        why = f"{who} is None" if question.kind == "value" else f"{who} raises NotImplementedError"
        return result("not_attempted", f"not attempted yet: {why}")
    if status == "timeout":
        return result(
            "timeout",
            f"this case did not finish within {record.get('limit', '?'):g} s: it was stopped",
            question.timeout_hint
            or "is there a loop that never stops (or one that stops only when the numbers converge, and they do not)?",
        )
    if status == "unwatched":
        escaped = "; ".join(record.get("escaped", [])[:2])
        return result(
            "unwatched",
            f"{who} {escaped} while it ran: the grader cannot watch what runs there, so this case is not scored",
            "compute the answer in the function itself",
        )
    if status == "error":
        err = record["error"]
        message = f"{who} raised {err['type']}: {err['message']}".rstrip(": ")
        return result("error", message, _error_hint(err, question, case))
    args = build_args(case.args)
    expected = expected_for(question, case, args)
    try:
        got = decode(record["output"])
    except ValueError as err:
        return result("error", f"{who} returned something the grader cannot read: {err}")
    verdict = _judge(question, args, expected, got, case.options)
    if verdict.passed:
        return result("passed", verdict.message, points=float(case.points))
    matched = []
    for mistake in question.mistakes:
        wrong = mistake_expected_for(question, mistake, case, args)
        if wrong is None:
            continue
        if _judge(question, args, wrong, got, case.options).passed:
            matched.append(mistake)
    if matched:
        hint = matched[0].hint
    elif verdict.hint:
        hint = verdict.hint
    elif question.kind == "function" and _returned_none(got):
        hint = (
            f"{who} returned None: a function gives its answer with `return`; printing it, or leaving out "
            "the return statement, gives None"
        )
    else:
        hint = ""
    return result("failed", verdict.message, hint, mistakes=tuple(m.name for m in matched))


def _returned_none(got: Any) -> bool:
    if got is None:
        return True
    if isinstance(got, tuple):
        return any(item is None for item in got)
    if isinstance(got, list):  # seeded cases: one answer per seed
        return bool(got) and all(_returned_none(item) for item in got)
    return False


def settle_hints(question: Question, results: Sequence[CaseResult]) -> list[CaseResult]:
    """Choose each failed case's hint among the mistakes it matches: the one that explains most cases.

    A wrong answer can match two known mistakes on one case (the ``sweeps``
    without ``1 / (1 - gamma)`` is one sweep short on a case with
    ``gamma = 0.5``) and only one of them on the others: the hint is then
    that one's on every case.
    """
    import dataclasses

    counts: dict[str, int] = {}
    for r in results:
        for name in r.mistakes:
            counts[name] = counts.get(name, 0) + 1
    order = {m.name: i for i, m in enumerate(question.mistakes)}
    hints = {m.name: m.hint for m in question.mistakes}
    settled = []
    for r in results:
        if len(r.mistakes) > 1:
            best = max(r.mistakes, key=lambda name: (counts[name], -order.get(name, 0)))
            r = dataclasses.replace(r, hint=hints.get(best, r.hint))
        settled.append(r)
    return settled


def _judge(question: Question, args: Mapping[str, Any], expected: Any, got: Any, options: Mapping[str, Any]) -> Verdict:
    try:
        with np.errstate(all="ignore"):
            return question.compare(args, expected, got, options)
    except Exception as err:  # a comparison must never take the notebook down
        return Verdict(False, f"the answer could not be compared ({type(err).__name__}: {err})")


def _call(question: Question, case: Case) -> str:
    names = list(case.args) + ([question.seed_arg] if case.seeds is not None else [])
    return f"{question.function}({', '.join(f'{n}=...' for n in names)})"


def _error_hint(err: Mapping[str, Any], question: Question | None = None, case: Case | None = None) -> str:
    import re

    kind, message = err.get("type", ""), str(err.get("message", ""))
    if kind == "MemoryError":
        return "your code ran out of memory: look for an array that grows with every iteration"
    if kind == "KeyboardInterrupt":
        return "your code was interrupted because it ran too long: is there a loop that never stops?"
    if kind == "RecursionError":
        return "a function calls itself without end"
    if kind == "TypeError" and question is not None and case is not None and question.kind == "function":
        unexpected = re.search(r"got an unexpected keyword argument '(\w+)'", message)
        missing = re.search(r"missing \d+ required (?:keyword-only |positional )?arguments?: (.+)$", message)
        if unexpected or missing:
            what = (
                f"there is no parameter {unexpected.group(1)!r} in yours"
                if unexpected
                else f"yours also needs {missing.group(1)}, which they do not pass"
            )
            return (
                f"the tests call your function by keyword, as {_call(question, case)}: {what}. Keep the "
                "parameter names (and order) of the function you were given"
            )
    return ""


def run_cases(
    question: Question,
    answer: Any,
    cases: Sequence[Case],
    *,
    time_limit: float | None = None,
    on_result: Callable[[CaseResult], None] | None = None,
) -> list[CaseResult]:
    """Call ``answer`` on ``cases`` here and judge each, as the grader would.

    ``time_limit``: seconds per case (in the main thread); a case that runs
    longer is stopped.  ``on_result`` is called with each result as soon as
    it is known (``check`` prints it).
    """
    spec = question.harness_spec(cases)
    watch = _harness.resolve_forbidden(spec["forbidden"])
    static = _harness.inspect_answer(answer, watch, question.kind)
    results = []
    for case, case_spec in zip(cases, spec["cases"]):
        start = time.perf_counter()
        if static:
            record = {"status": "ok", "reference_calls": static}
        else:
            record = _harness.call_case(answer, spec, case_spec, watch, timeout=time_limit)
        record["seconds"] = time.perf_counter() - start
        results.append(evaluate_case(question, case, record))
        if on_result is not None:
            on_result(results[-1])
    return settle_hints(question, results)


def total(results: Sequence[CaseResult]) -> tuple[float, float]:
    """Points scored and points possible."""
    return float(sum(r.points for r in results)), float(sum(r.max_points for r in results))


def format_points(x: float) -> str:
    """``4`` for 4.0, ``2.5`` for 2.5.

    Examples
    --------
    >>> format_points(4.0), format_points(2.5), format_points(1)
    ('4', '2.5', '1')
    """
    return f"{x:g}" if math.isfinite(x) else str(x)
