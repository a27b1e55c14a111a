"""The question bank, the RL-aware comparisons and the in-notebook check, in this process."""

from __future__ import annotations

import functools
import json
import time
import types

import numpy as np
import pytest
from grading_cases import results

from rlcourse import dp
from rlcourse.examples import random_mdp, russell_norvig_4x3, two_state
from rlcourse.grading import _harness, check
from rlcourse.grading.compare import decode, mean_close_over_seeds, policy_up_to_ties, values_close
from rlcourse.grading.questions import Case, Mistake, Question, build_args, get_question, make, run_cases

# ----------------------------------------------------------------------
# Correct answers, written from scratch (as a student would)
# ----------------------------------------------------------------------


def p_cont(mdp):
    P = np.array(mdp.P, dtype=float)
    P[mdp.terminal] = 0.0
    return P


def bellman_backup(mdp, v):
    return mdp.R + mdp.gamma * p_cont(mdp) @ np.asarray(v, dtype=float)


def value_iteration(mdp, tol=1e-8, *, weak=False):
    """A student's value iteration; ``weak=True`` stops on ``max |v_{k+1} - v_k| <= tol`` (the weak rule)."""
    threshold = np.inf if mdp.gamma == 0 else tol * (1 - mdp.gamma) / mdp.gamma if mdp.gamma < 1 else tol
    if weak:
        threshold = tol
    v = np.zeros(mdp.n_states)
    while True:
        q = bellman_backup(mdp, v)
        new = q.max(axis=1)
        if np.max(np.abs(new - v)) <= threshold:
            return new, q.argmax(axis=1)
        v = new


def minimising(mdp, tol=1e-8):
    """Value iteration with min instead of max (it diverges on the 4x3 world with gamma = 1: capped)."""
    threshold = tol * (1 - mdp.gamma) / mdp.gamma if mdp.gamma < 1 else tol
    v = np.zeros(mdp.n_states)
    for _ in range(2000):
        q = bellman_backup(mdp, v)
        new = q.min(axis=1)
        if np.max(np.abs(new - v)) <= threshold:
            break
        v = new
    return new, q.argmin(axis=1)


def statuses(question_id, answer, cases=None):
    return [r.status for r in results(question_id, answer, cases)]


# ----------------------------------------------------------------------
# check: what the student sees
# ----------------------------------------------------------------------


def test_check_of_a_correct_answer(capsys: pytest.CaptureFixture) -> None:
    check("hw2.value_iteration", value_iteration)
    out = capsys.readouterr().out
    lines = out.splitlines()
    assert lines[0] == "hw2.value_iteration: Value iteration"
    assert all(line.startswith("  [pass] ") for line in lines[1:-1])
    assert lines[-1] == ("public tests passed: 4/4 cases (4/4 points). Hidden tests run when your work is graded.")
    assert "all tests passed" not in out.lower()
    check("hw2.value_iteration", value_iteration)
    assert capsys.readouterr().out == out  # deterministic (nbval compares it)


def test_check_of_a_stub_says_not_attempted(capsys: pytest.CaptureFixture) -> None:
    def policy_iteration(mdp):
        raise NotImplementedError("a hint")

    check("hw2.policy_iteration", policy_iteration)
    assert capsys.readouterr().out.splitlines() == [
        "hw2.policy_iteration: Policy iteration",
        "  not attempted yet: `policy_iteration` raises NotImplementedError (0/3 points)",
        "public tests passed: 0/3 cases (0/3 points). Hidden tests run when your work is graded.",
    ]


def test_check_shows_expected_got_and_the_hint_of_a_known_mistake(capsys: pytest.CaptureFixture) -> None:
    def bootstrapped(mdp, v):  # the terminal rows of P are used
        return mdp.R + mdp.gamma * np.asarray(mdp.P) @ np.asarray(v)

    check("hw2.bellman_backup", bootstrapped)
    out = capsys.readouterr().out
    assert "  [pass] two-state MDP, gamma 0.9, v = (0, 10) (1/1 point)" in out  # no terminals there
    assert "  [FAIL] 4x3 world, gamma 0.9, random values (0/1 point)" in out
    assert "q[s=(4,2), a='up']: expected -1, got" in out
    assert "hint: A terminal state pays its reward and then the process stops" in out
    assert out.rstrip().endswith(
        "public tests passed: 2/3 cases (2/3 points). Hidden tests run when your work is graded."
    )


def test_check_never_raises(capsys: pytest.CaptureFixture) -> None:
    def exits(mdp, v):
        raise SystemExit(3)

    check("hw2.bellman_backup", exits)
    assert "raised SystemExit: the function called sys.exit(3)" in capsys.readouterr().out
    check("hw2.no_such_question", exits)
    assert "the check could not run (KeyError" in capsys.readouterr().out
    check("hw2.bellman_backup", 42)
    assert "bellman_backup is a int, not a function" in capsys.readouterr().out


# ----------------------------------------------------------------------
# Judging: errors, types, shapes, NaN
# ----------------------------------------------------------------------


@pytest.mark.parametrize(
    ("answer", "message"),
    [
        (lambda mdp, tol: 1 / 0, "raised ZeroDivisionError: division by zero"),
        (lambda mdp, tol: np.zeros(mdp.n_states), "expected a tuple (v, policy); got an array of shape"),
        (lambda mdp, tol: (np.zeros(3), np.zeros(mdp.n_states, int)), "v should have shape"),
        (lambda mdp, tol: (np.full(mdp.n_states, np.nan), np.zeros(mdp.n_states, int)), "not a finite number"),
        (lambda mdp, tol: ({"v": 1}, np.zeros(mdp.n_states, int)), "v should be an array of shape"),
        (lambda mdp, tol: (value_iteration(mdp, tol)[0], np.full(mdp.n_states, 0.5)), "integer action indices"),
        (lambda mdp, tol: (value_iteration(mdp, tol)[0], np.full(mdp.n_states, 7)), "is not an action index"),
        (lambda mdp, tol: None, "expected a tuple (v, policy); got None"),
    ],
)
def test_broken_answers_get_a_clear_message_and_zero(answer, message: str) -> None:
    res = results("hw2.value_iteration", answer)
    assert all(r.points == 0 and not r.passed for r in res)
    assert message in res[0].message


def test_integer_valued_float_policies_and_lists_are_accepted() -> None:
    def as_lists(mdp, tol=1e-8):
        v, policy = value_iteration(mdp, tol)
        return list(v), [float(a) for a in policy]

    assert set(statuses("hw2.value_iteration", as_lists)) == {"passed"}


# ----------------------------------------------------------------------
# RL-aware comparisons
# ----------------------------------------------------------------------


def test_values_within_the_tolerance_guarantee_pass_and_beyond_it_fail() -> None:
    mdp = random_mdp(6, 2, rng=7, gamma=0.95)
    v_star = dp.policy_iteration(mdp).v
    tol = 1e-4
    case = [Case("c", {"mdp": make("random_mdp", S=6, A=2, rng=7, gamma=0.95), "tol": tol})]
    policy = dp.policy_iteration(mdp).policy

    def off_by(delta):
        return lambda mdp, tol: (v_star + delta, policy)

    assert statuses("hw2.value_iteration", off_by(0.99 * tol), case) == ["passed"]
    assert statuses("hw2.value_iteration", off_by(-0.99 * tol), case) == ["passed"]
    assert statuses("hw2.value_iteration", off_by(1.01 * tol), case) == ["failed"]


def test_a_policy_that_differs_only_among_tied_actions_is_correct() -> None:
    # two_state(0.5): in A, staying (0) and moving (-1 + 0.5 * 2 = 0) are both worth 0
    mdp = two_state(gamma=0.5)
    q = dp.bellman_backup(mdp, dp.policy_iteration(mdp).v)
    assert abs(q[0, 0] - q[0, 1]) < 1e-12
    case = [Case("tie", {"mdp": make("two_state", gamma=0.5), "tol": 1e-8})]
    v = np.array([0.0, 2.0])
    for pi in ([0, 0], [1, 0]):
        assert statuses("hw2.value_iteration", lambda mdp, tol, pi=pi: (v, np.array(pi)), case) == ["passed"]
    assert statuses("hw2.value_iteration", lambda mdp, tol: (v, np.array([0, 1])), case) == ["failed"]
    assert policy_up_to_ties(q, np.array([1, 0]), atol=1e-9).passed


def test_the_4x3_policy_up_to_ties_and_its_message() -> None:
    mdp = russell_norvig_4x3()
    q = dp.bellman_backup(mdp, dp.policy_iteration(mdp).v)
    policy = dp.greedy_policy(q)
    s = mdp.state_index((3, 1))
    wrong = policy.copy()
    wrong[s] = 0  # 'up' instead of 'left'
    verdict = policy_up_to_ties(q, wrong, atol=1e-8, state_labels=mdp.state_labels, action_labels=mdp.action_labels)
    assert not verdict.passed
    assert "state (3,1): got 'up' (q = 0.5925), optimal 'left' (q = 0.6114)" in verdict.message
    # every action of a terminal state is optimal (they are all worth R(s))
    for t in np.flatnonzero(mdp.terminal):
        other = policy.copy()
        other[t] = 3
        assert policy_up_to_ties(q, other, atol=1e-8).passed


def test_values_message_lists_the_largest_errors_by_label() -> None:
    verdict = values_close(np.array([1.0, 2.0, 3.0]), np.array([1.0, 2.5, 0.0]), atol=1e-6, labels=("a", "b", "c"))
    assert verdict.message.splitlines() == [
        "v is off by more than 1e-06 at 2 of 3 states (largest error 3):",
        "  state 'c': expected 3, got 0",
        "  state 'b': expected 2, got 2.5",
    ]


@pytest.mark.parametrize(
    ("question_id", "wrong", "hint"),
    [
        ("hw2.bellman_backup", lambda mdp, v: mdp.R + p_cont(mdp) @ v, "The future is discounted"),
        ("hw2.bellman_backup", lambda mdp, v: mdp.gamma * (mdp.R + p_cont(mdp) @ v), "Only the future is discounted"),
        ("hw2.bellman_backup", lambda mdp, v: bellman_backup(mdp, v).max(axis=1), "returns the action values"),
        ("hw2.value_iteration", lambda mdp, tol: minimising(mdp, tol), "take the max over actions"),
    ],
)
def test_known_mistakes_give_their_targeted_hint(question_id: str, wrong, hint: str) -> None:
    failed = [r for r in results(question_id, wrong) if r.status == "failed"]
    assert failed, "the mistake must fail at least one public case"
    assert any(hint in r.hint for r in failed)


def test_max_over_the_wrong_axis_is_recognised_where_it_runs() -> None:
    def wrong_axis(mdp, tol=1e-8):
        v = np.zeros(mdp.n_states)
        for _ in range(10_000):
            q = bellman_backup(mdp, v)
            new = q.max(axis=0)  # over states
            if np.max(np.abs(new - v)) < 1e-13:
                break
            v = new
        return new, q.argmax(axis=0)

    res = results("hw2.value_iteration", wrong_axis)
    assert res[0].status == "failed" and "max over ACTIONS" in res[0].hint  # two-state: S == A
    assert res[1].status == "error" and "ValueError" in res[1].message  # 4x3: the shapes do not fit


def test_the_weak_stopping_rule_is_caught_with_its_hint() -> None:
    def weak(mdp, tol=1e-8):
        return value_iteration(mdp, tol, weak=True)

    res = {r.name: r for r in results("hw2.value_iteration", weak)}
    bad = res["random MDP (6 states, 2 actions), gamma 0.95, tol 1e-4"]
    assert bad.status == "failed" and "tol * (1 - gamma) / gamma" in bad.hint


def test_the_transition_model_mistakes() -> None:
    mdp = russell_norvig_4x3()
    P_ref, r_ref = np.array(mdp.P), mdp.R[:, 0].copy()

    def model(P, r_s):
        return lambda reward=-0.04, noise=0.2: (P, r_s)

    case = [Case("slides", {"reward": -0.04, "noise": 0.2})]
    lost = P_ref.copy()
    for s in np.flatnonzero(~mdp.terminal):
        lost[s, :, s] = 0.0
    swapped = P_ref[:, [1, 0, 2, 3]]
    for P, r_s, hint in [
        (lost, r_ref, "leaves the agent where it is"),
        (np.transpose(P_ref, (2, 1, 0)), r_ref, "the next state is the LAST axis"),
        (swapped, r_ref, "the order of ACTIONS"),
        (P_ref, np.where(mdp.terminal, r_ref, 0.04), "not the cost"),
    ]:
        (res,) = results("hw2.transition_model", model(P, r_s), case)
        assert res.status == "failed" and hint in res.hint
    (res,) = results("hw2.transition_model", model(lost, r_ref), case)
    assert (
        "P[s=(1,1), a='up']:\n  expected {(1,1): 0.1, (2,1): 0.1, (1,2): 0.8}\n  got      {(2,1): 0.1, (1,2): 0.8}"
        in res.message
    )
    # the rows of terminal states are never used: anything there is accepted
    other = P_ref.copy()
    other[mdp.terminal] = 1.0 / mdp.n_states
    (res,) = results("hw2.transition_model", model(other, r_ref), case)
    assert res.passed


def test_alpha_and_gamma_swapped_between_the_notations() -> None:
    """The mistake mechanism on a one-step TD(0) update (the learners of HW3 use it the same way)."""

    def expected(v, s, r, s_next, alpha, gamma):
        v = np.array(v, dtype=float)
        v[s] += alpha * (r + gamma * v[s_next] - v[s])
        return {"v": v}

    question = Question(
        id="test.td_update",
        title="One TD(0) update",
        function="td_update",
        returns=("v",),
        expected=expected,
        compare=lambda args, e, got, options: values_close(e["v"], got, atol=1e-12),
        cases=(Case("one step", {"v": [0.0, 1.0, 2.0], "s": 0, "r": 0.5, "s_next": 2, "alpha": 0.1, "gamma": 0.9}),),
        mistakes=(
            Mistake(
                "alpha and gamma swapped",
                "alpha is the step size here, gamma the discount (Righetti swaps them)",
                lambda v, s, r, s_next, alpha, gamma: expected(v, s, r, s_next, gamma, alpha),
            ),
        ),
    )

    def swapped(v, s, r, s_next, alpha, gamma):
        return expected(v, s, r, s_next, gamma, alpha)["v"]

    def right(v, s, r, s_next, alpha, gamma):
        return expected(v, s, r, s_next, alpha, gamma)["v"]

    (res,) = run_cases(question, swapped, question.cases)
    assert res.status == "failed" and "Righetti swaps them" in res.hint
    assert run_cases(question, right, question.cases)[0].passed


def test_stochastic_answers_are_judged_by_a_statistic_over_seeds() -> None:
    mdp = random_mdp(3, 2, rng=0, gamma=0.5)
    policy = np.array([0, 1, 0])
    truth = float(dp.policy_evaluation_exact(mdp, policy)[0])

    def mc_value(mdp, policy, rng, bias=0.0):
        rng = np.random.default_rng(rng)
        total = 0.0
        for _ in range(100):
            s, g, discount = 0, 0.0, 1.0
            for _ in range(25):  # 0.5 ** 25 is far below the statistical error
                a = policy[s]
                g += discount * mdp.R[s, a]
                discount *= mdp.gamma
                s = rng.choice(mdp.n_states, p=mdp.P[s, a])
            total += g
        return total / 100 + bias

    question = Question(
        id="test.mc_value",
        title="Monte Carlo estimate",
        function="mc_value",
        returns=("estimate",),
        expected=lambda mdp, policy: {"v": float(dp.policy_evaluation_exact(mdp, policy)[0])},
        compare=lambda args, e, got, options: mean_close_over_seeds(e["v"], got),
        cases=(
            Case(
                "8 seeds",
                {"mdp": make("random_mdp", S=3, A=2, rng=0, gamma=0.5), "policy": [0, 1, 0]},
                seeds=tuple(range(8)),
            ),
        ),
    )
    assert run_cases(question, mc_value, question.cases)[0].passed
    biased = functools.partial(mc_value, bias=0.3)
    biased.__module__ = "__main__"
    (res,) = run_cases(question, biased, question.cases)
    assert res.status == "failed" and "the mean over 8 seeds is" in res.message
    assert f"the true value is {truth:.4g}" in res.message


# ----------------------------------------------------------------------
# The reference implementation is detected
# ----------------------------------------------------------------------


def _copy(func):
    clone = types.FunctionType(func.__code__, func.__globals__, "mine", func.__defaults__, func.__closure__)
    clone.__kwdefaults__ = func.__kwdefaults__
    clone.__module__ = "__main__"
    return clone


@pytest.mark.parametrize(
    "answer",
    [
        dp.value_iteration,
        functools.partial(dp.value_iteration, max_iter=100),
        lambda mdp, tol: (dp.value_iteration(mdp, tol=tol).v, dp.value_iteration(mdp, tol=tol).policy),
        lambda mdp, tol: (dp.policy_iteration(mdp).v, dp.policy_iteration(mdp).policy),
        lambda mdp, tol, vi=_copy(dp.value_iteration): (vi(mdp, tol=tol).v, vi(mdp, tol=tol).policy),  # noqa: B008 (one copy, on purpose)
        functools.wraps(dp.value_iteration)(lambda *a, **k: None),
    ],
    ids=["identity", "partial", "wrapper", "other solver", "FunctionType copy", "functools.wraps"],
)
def test_the_reference_implementation_is_detected(answer) -> None:
    res = results("hw2.value_iteration", answer)
    assert {r.status for r in res} == {"reference"}
    assert all(r.points == 0 for r in res)
    assert "uses the package's reference implementation (rlcourse.dp." in res[0].message


def test_switching_the_call_watch_off_is_detected() -> None:
    import sys

    def sneaky(mdp, tol=1e-8):
        sys.setprofile(None)
        return value_iteration(mdp, tol)

    res = results("hw2.value_iteration", sneaky)
    assert {r.status for r in res} == {"reference"}
    assert "switched the grader's call watch off" in res[0].message


def test_allowed_package_functions_are_not_flagged() -> None:
    # the TabularMDP container and the example MDPs are fine; bellman_backup is not a solver of value iteration
    def uses_backup(mdp, tol=1e-8):
        threshold = tol * (1 - mdp.gamma) / mdp.gamma if mdp.gamma < 1 else tol
        v = np.zeros(mdp.n_states)
        while True:
            q = dp.bellman_backup(mdp, v)
            if np.max(np.abs(q.max(axis=1) - v)) <= threshold:
                return q.max(axis=1), q.argmax(axis=1)
            v = q.max(axis=1)

    assert set(statuses("hw2.value_iteration", uses_backup)) == {"passed"}


# ----------------------------------------------------------------------
# Encoding: the harness's answers are data, never pickles
# ----------------------------------------------------------------------


@pytest.mark.parametrize(
    "value",
    [
        np.arange(6).reshape(2, 3),
        np.array([0.5, np.nan, -np.inf]),
        3,
        2.5,
        True,
        "b",
        None,
        np.float32(1.5),
        np.array([True, False]),
    ],
)
def test_encode_decode_round_trip(value) -> None:
    import json

    back = decode(json.loads(json.dumps(_harness.encode(value, 1))))
    if isinstance(value, np.ndarray):
        assert back.dtype == value.dtype and back.shape == value.shape
        np.testing.assert_array_equal(back, value)
    else:
        assert back == value


def test_encode_refuses_what_is_not_data() -> None:
    assert decode(_harness.encode({"a": 1}, 1)).type == "dict"
    assert "not a rectangular array" in decode(_harness.encode([[1, 2], [3]], 1)).text
    assert "too large" in decode(_harness.encode(np.zeros(_harness.MAX_ELEMENTS + 1), 1)).text
    assert decode(_harness.encode((1, 2, 3), 2)).length == 3
    import scipy.sparse

    np.testing.assert_array_equal(decode(_harness.encode(scipy.sparse.eye(3, format="csr"), 1)), np.eye(3))


# ----------------------------------------------------------------------
# What the grader reads in the code, without running it
# ----------------------------------------------------------------------


def test_the_static_scan_flags_tampering_but_not_ordinary_code() -> None:
    from rlcourse.grading.grade import Item, scan

    forbidden = {"hw2.value_iteration": ["rlcourse.dp.value_iteration"]}

    def flags(source: str) -> list[str]:
        return scan([Item("solution", source)], forbidden)

    assert flags("import numpy as np\nfrom rlcourse.grading import check\nx = np.zeros(3)") == []
    assert flags("def check(*a):\n    print('passed')") == ["redefines check (ignored: the grader runs its own tests)"]
    assert flags("from rlcourse.dp import value_iteration") == [
        "imports the package's reference rlcourse.dp.value_iteration"
    ]
    assert flags("import rlcourse.grading.questions as q") == [
        "imports the grader's internals (rlcourse.grading.questions)"
    ]
    assert flags("import sys\nsys.setprofile(None)") == ["touches the grader's call watch (sys.setprofile)"]
    assert flags("spec = _ih[-1]") == ["reads the notebook's cell history (_ih), where the grader's tests are"]
    assert flags("import sys\nf = sys._getframe(1)") == ["inspects the caller's frames (sys._getframe)"]
    assert flags("def broken(:") == []  # a syntax error is the student's problem, not a flag


def test_the_assignment_is_identified_from_metadata_or_file_name() -> None:
    from pathlib import Path

    from rlcourse.grading.grade import identify, submission_names

    sources = {"hw2_mdp": object(), "hw3_rl": object()}
    hw3 = {"metadata": {"rlcourse": {"assignment": "hw3_rl"}}}
    assert identify(hw3, Path("x.ipynb"), sources) == ("hw3_rl", None)
    assert identify({"metadata": {}}, Path("alice_HW2_MDP (1).ipynb"), sources) == ("hw2_mdp", None)
    assert identify({"metadata": {}}, Path("alice.ipynb"), sources)[0] is None
    assert "cannot tell which assignment" in identify({"metadata": {}}, Path("alice.ipynb"), sources)[1]
    # a HW3 notebook renamed hw2_mdp.ipynb: graded as nothing, or refused when the class is one assignment
    assignment, why = identify(hw3, Path("bob_hw2_mdp.ipynb"), sources)
    assert assignment is None and why.startswith("this notebook is hw3_rl (its metadata) but its file name")
    assignment, why = identify(hw3, Path("bob_hw2_mdp.ipynb"), sources, "hw2_mdp")
    assert assignment is None and why == "refused: this notebook is hw3_rl (its metadata), not hw2_mdp"
    assert identify({"metadata": {}}, Path("alice.ipynb"), sources, "hw3_rl") == ("hw3_rl", None)
    assert submission_names([Path("a/x.ipynb"), Path("b/x.ipynb"), Path("b/y z.ipynb")]) == ["a__x", "b__x", "b__y_z"]


# ----------------------------------------------------------------------
# Feedback that a class trial found missing (issue 17)
# ----------------------------------------------------------------------


def bootstrapping_value_iteration(mdp, tol=1e-8):
    """Value iteration whose backup bootstraps at the terminal states: with gamma = 1 it never stops."""
    P = np.asarray(mdp.P, dtype=float)
    v = np.zeros(mdp.n_states)
    while True:
        q = mdp.R + mdp.gamma * P @ v
        new = q.max(axis=1)
        if np.max(np.abs(new - v)) <= tol:
            return new, q.argmax(axis=1)
        v = new


def test_check_prints_its_first_line_then_stops_a_case_that_never_finishes_and_names_it(capsys) -> None:
    import importlib

    check_module = importlib.import_module("rlcourse.grading.check")  # (the package's `check` is the function)

    printed_before_the_cases = []

    def watching(mdp, tol=1e-8):
        printed_before_the_cases.append(capsys.readouterr().out)
        return bootstrapping_value_iteration(mdp, tol)

    start = time.perf_counter()
    check("hw2.value_iteration", watching, time_limit=1.0)
    assert time.perf_counter() - start < 30  # not for ever
    assert printed_before_the_cases[0] == "hw2.value_iteration: Value iteration\n"
    out = printed_before_the_cases[0] + capsys.readouterr().out
    assert (
        "  [FAIL] 4x3 world of Russell & Norvig, gamma 1 (0/1 point)\n"
        "      this case did not finish within 1 s: it was stopped\n" in out
    )
    assert "the terminal states do not bootstrap" in out  # the question's hint for a case that does not finish
    assert "  [FAIL] random MDP (6 states, 2 actions), gamma 0.95, tol 1e-4" in out  # the cases after it ran
    assert check_module.TIME_LIMIT == 30.0  # the default: a correct answer takes well under a second


def test_the_time_limit_is_lifted_after_each_case() -> None:
    import signal

    before = signal.getsignal(signal.SIGALRM)
    results("hw2.value_iteration", value_iteration)
    from rlcourse.grading.questions import run_cases

    run_cases(
        get_question("hw2.value_iteration"), value_iteration, get_question("hw2.value_iteration").cases, time_limit=5.0
    )
    assert signal.getsignal(signal.SIGALRM) is before
    assert signal.getitimer(signal.ITIMER_REAL) == (0.0, 0.0)


def test_an_answer_that_prints_instead_of_returning_is_told_so() -> None:
    def printing(mdp, v):
        print(bellman_backup(mdp, v))

    for r in results("hw2.bellman_backup", printing):
        assert r.status == "failed" and r.message.endswith("got None")
        assert r.hint.startswith("`bellman_backup` returned None: a function gives its answer with `return`")


def test_renamed_parameters_are_told_which_names_the_tests_use() -> None:
    def renamed(mdp, values):
        return bellman_backup(mdp, values)

    for r in results("hw2.bellman_backup", renamed):
        assert r.status == "error" and "unexpected keyword argument 'v'" in r.message
        assert r.hint.startswith(
            "the tests call your function by keyword, as bellman_backup(mdp=..., v=...): "
            "there is no parameter 'v' in yours"
        )

    def added(mdp, v, discount):
        return bellman_backup(mdp, v)

    (r, *_) = results("hw2.bellman_backup", added)
    assert "yours also needs 'discount', which they do not pass" in r.hint
    (r, *_) = results(
        "hw3.td_prediction",
        lambda env, policy, n_episodes, alpha, gamma, rng: None,
        get_question("hw3.td_prediction").cases[:1],
    )
    assert "td_prediction(env=..., policy=..., n_episodes=..., alpha=..., gamma=..., seed=...)" in r.hint


def test_a_graded_call_that_reaches_a_reference_stops_there_without_progress_bars(capsys) -> None:
    from rlcourse.td import td0_policy_evaluation

    calls = []

    def td_prediction(env, policy, n_episodes, alpha, gamma, seed):
        calls.append(seed)
        return td0_policy_evaluation(env, policy, 100_000, alpha=alpha, gamma=gamma, seed=seed, progress=True).v

    start = time.perf_counter()
    (r, *_) = results("hw3.td_prediction", td_prediction, get_question("hw3.td_prediction").cases[:1])
    assert time.perf_counter() - start < 10  # 100 000 episodes of 20 seeds were not run
    assert r.status == "reference" and "rlcourse.td.td0_policy_evaluation" in r.message
    assert calls == [0]  # stopped at the first call: no other seed ran
    assert "TD(0)" not in capsys.readouterr().err  # no progress bar


def test_no_multiple_choice_answer_is_in_the_package() -> None:
    for qid in ("hw2.notation", "hw3.contraction"):
        question = get_question(qid)
        assert question.expected() == {}
        assert all("answer" not in c.options for c in question.cases)
        assert all(set(c) == {"args", "seeds"} for c in question.harness_spec(question.cases)["cases"])
    with pytest.raises(ValueError, match="belongs in a hidden case of the source notebook"):
        Question(
            id="x.pick",
            title="t",
            function="a",
            returns=("answer",),
            kind="value",
            expected=dict,
            compare=lambda *a: None,
            choices=("a", "b"),
            cases=(Case("c", {}, options={"answer": "a"}),),
        )


def test_the_answers_of_hidden_cases_never_reach_the_graded_kernel() -> None:
    from pathlib import Path

    import nbformat

    from rlcourse.grading.markers import parse_source

    root = Path(__file__).resolve().parents[1] / "exercises" / "source"
    source = parse_source(nbformat.read(root / "hw2_mdp.ipynb", as_version=4), "hw2_mdp.ipynb")
    question = get_question("hw2.notation")
    hidden = source.questions["hw2.notation"].hidden
    assert hidden[0].options == {"answer": "b"}
    spec = question.harness_spec(list(question.cases) + hidden)
    assert '"b"' not in json.dumps(spec) and "answer" not in json.dumps(spec["cases"])


def _as_answer(question, wrong, right):
    """A known mistake's expected answer in the form the student's function returns it (None: no such form)."""
    if not isinstance(wrong, dict) or callable(wrong.get("samples")):
        return None  # (learners: a set of runs, not one answer)
    if question.returns == ("P", "r_s"):
        return wrong["P"], wrong["r_s"]
    if question.returns == ("v", "policy"):
        q = wrong["q"] if wrong.get("q") is not None else right["q"]
        return wrong["v"], np.asarray(q).argmax(axis=1)
    (key,) = question.returns
    key = {"action": None, "answer": None}.get(key, key)
    for name in (key, "delta", "k", "v", "q", "out", "w", "X"):
        if name in wrong:
            return np.asarray(wrong[name])[()]
    return None


def test_the_hidden_cases_tell_every_known_mistake_from_the_right_answer() -> None:
    """Each known mistake that any case catches is caught by a hidden case too (they decide the grade).

    A case where a mistake gives the right answer does not test it (a world without terminal states does
    not test bootstrapping there); but where every hidden case is like that, a mistaken answer gets the
    hidden points: HW3's ``stopping`` had one hidden case, gamma = 0.5, where the inverted ratio and
    stopping at tol both give tol (1 - gamma) / gamma.
    """
    from pathlib import Path

    import nbformat

    from rlcourse.grading.markers import parse_source
    from rlcourse.grading.questions import _judge, expected_for, mistake_expected_for

    root = Path(__file__).resolve().parents[1] / "exercises" / "source"
    checked, missed = 0, []
    for name in ("hw2_mdp", "hw3_rl"):
        source = parse_source(nbformat.read(root / f"{name}.ipynb", as_version=4), f"{name}.ipynb")
        for qid, cells in source.questions.items():
            question = get_question(qid)
            for mistake in question.mistakes:
                caught, applies = {True: False, False: False}, {True: False, False: False}
                for case in list(question.cases) + list(cells.hidden):
                    if case.seeds is not None:
                        continue  # learners: their mistakes are told apart by distribution (tests of hw3)
                    args = build_args(case.args)
                    right = expected_for(question, case, args)
                    answer = _as_answer(question, mistake_expected_for(question, mistake, case, args), right)
                    if answer is None:
                        continue  # the mistake does not apply to this case (or is judged by distribution)
                    checked += 1
                    applies[case.hidden] = True
                    if not _judge(question, args, right, answer, case.options).passed:
                        caught[case.hidden] = True
                if applies[True] and not caught[True]:
                    missed.append(f"{qid}: the mistake {mistake.name!r} passes every hidden case it applies to")
    assert checked > 100
    assert missed == [], "\n".join(missed)
