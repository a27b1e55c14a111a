"""HW3: its questions judged in this process (correct answers, each known mistake and its hint), the comparisons
for stochastic learners added for it, and the homework graded end to end (source, blank, partial, mistakes).

The answers below are written from scratch, as a student would write them, with their own way of drawing
random numbers: the tests of the learners must accept them although they never reproduce the package's runs.
"""

from __future__ import annotations

import functools
import math
from pathlib import Path

import nbformat
import numpy as np
import pytest
from grading_cases import assert_all_pass, assert_hint, public, results
from grading_notebooks import answered, grade_submissions, points, question, solutions, standard_submissions

from rlcourse.grading import _cases, _harness, hw3
from rlcourse.grading.compare import close_in_enough_seeds, frequencies_match, means_agree_over_seeds
from rlcourse.grading.grade import GradeOptions
from rlcourse.grading.markers import MarkerError, parse_source
from rlcourse.grading.questions import Case, build_args, get_question, make

ROOT = Path(__file__).resolve().parents[1]
SOURCE = ROOT / "exercises" / "source"

# ----------------------------------------------------------------------
# Answers written from scratch
# ----------------------------------------------------------------------


def td_update(v, s, r, s_next, terminated, alpha, gamma):
    v = np.array(v, dtype=float)
    v[s] += alpha * ((r if terminated else r + gamma * v[s_next]) - v[s])
    return v


def td_loop(env, policy, n_episodes, alpha, gamma, seed, *, bootstrap=False, truncation=False, reseed=False):
    """TD(0) prediction, correct by default, or with one of the classic mistakes."""
    v = np.zeros(env.observation_space.n)
    for episode in range(n_episodes):
        s, _ = env.reset(seed=seed if (episode == 0 or reseed) else None)
        while True:
            s_next, r, terminated, truncated, _ = env.step(int(policy[s]))
            no_future = (terminated or truncated) if truncation else terminated
            target = r + gamma * v[s_next] if (bootstrap or not no_future) else r
            v[s] += alpha * (target - v[s])
            if terminated or truncated:
                break
            s = s_next
    return v


def td_prediction(env, policy, n_episodes, alpha, gamma, seed):
    return td_loop(env, policy, n_episodes, alpha, gamma, seed)


def epsilon_greedy(q_row, epsilon, rng):
    q_row = np.asarray(q_row, dtype=float)
    if rng.random() < epsilon:
        return int(rng.integers(len(q_row)))
    return int(rng.choice(np.flatnonzero(q_row == q_row.max())))


def q_update(q, s, a, r, s_next, terminated, alpha, gamma):
    q = np.array(q, dtype=float)
    q[s, a] += alpha * ((r if terminated else r + gamma * q[s_next].max()) - q[s, a])
    return q


def q_loop(env, n_episodes, alpha, gamma, epsilon, seed, *, sarsa=False, bootstrap=False, truncation=False):
    """Q-learning with plain Python lists, correct by default, or SARSA, or with a classic mistake."""
    rng = np.random.default_rng(seed)
    q = np.zeros((env.observation_space.n, env.action_space.n))
    for episode in range(n_episodes):
        s, _ = env.reset(seed=seed if episode == 0 else None)
        a = epsilon_greedy(q[s], epsilon, rng)
        while True:
            s_next, r, terminated, truncated, _ = env.step(a)
            if sarsa:  # the next action first, and the target bootstraps on it
                a_next = epsilon_greedy(q[s_next], epsilon, rng)
                future = q[s_next, a_next]
            else:
                future = q[s_next].max()
            no_future = (terminated or truncated) if truncation else terminated
            q[s, a] += alpha * ((r + gamma * future if (bootstrap or not no_future) else r) - q[s, a])
            if terminated or truncated:
                break
            s, a = s_next, (a_next if sarsa else epsilon_greedy(q[s_next], epsilon, rng))
    return q


def q_learning(env, n_episodes, alpha, gamma, epsilon, seed):
    return q_loop(env, n_episodes, alpha, gamma, epsilon, seed)


def coverage_features(x, y):
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    return np.stack([x**0, x, x**2, x**3, x * y, x * y**2, x**2 * y, y, y**2, y**3], axis=1)


def least_squares(X, y):
    return np.linalg.pinv(np.asarray(X, dtype=float)) @ np.asarray(y, dtype=float)


def ridge(X, y, lam):
    X = np.asarray(X, dtype=float)
    return np.linalg.solve(X.T @ X + lam * np.eye(X.shape[1]), X.T @ np.asarray(y, dtype=float))


def soft_threshold(z, kappa):
    z = np.asarray(z, dtype=float)
    return np.where(z > kappa, z - kappa, np.where(z < -kappa, z + kappa, 0.0))


def ista(X, y, lam, n_iter, *, step=1.0, threshold=1.0, two=2.0):
    X, y = np.asarray(X, dtype=float), np.asarray(y, dtype=float)
    t = step / (2.0 * np.linalg.norm(X, 2) ** 2)
    w = np.zeros(X.shape[1])
    for _ in range(n_iter):
        w = soft_threshold(w - two * t * X.T @ (X @ w - y), threshold * lam * t)
    return w


def lasso_ista(X, y, lam, n_iter):
    return ista(X, y, lam, n_iter)


def sweeps_needed(gamma, r_max, epsilon):
    k, bound = 0, r_max / (1 - gamma)
    while gamma**k * bound > epsilon:
        k += 1
    return k


def stopping_threshold(gamma, tol):
    return tol * (1 - gamma) / gamma


# ----------------------------------------------------------------------
# The source notebook: its hidden cases and points
# ----------------------------------------------------------------------


#: The points of every question: what the source notebook declares and a full-marks submission gets.
FULL = {
    "hw3.td_update": 5,
    "hw3.td_prediction": 9,
    "hw3.epsilon_greedy": 7,
    "hw3.q_update": 6,
    "hw3.q_learning": 13,
    "hw3.coverage_features": 5,
    "hw3.least_squares": 8,
    "hw3.ridge": 8,
    "hw3.soft_threshold": 6,
    "hw3.lasso_ista": 13,
    "hw3.sweeps": 5,
    "hw3.stopping": 3,
    "hw3.contraction": 2,
}


@functools.cache
def hw3_source():
    """The parsed source notebook (read once)."""
    return parse_source(nbformat.read(SOURCE / "hw3_rl.ipynb", as_version=4), "hw3_rl.ipynb")


def all_cases(question_id):
    """The public and the hidden cases of a HW3 question."""
    return list(get_question(question_id).cases) + list(hw3_source().questions[question_id].hidden)


def test_the_source_notebook_declares_every_question_with_its_points() -> None:
    source = hw3_source()
    points = {qid: qc.points for qid, qc in source.questions.items()}
    assert points == FULL
    assert sum(points[q] for q in list(points)[:5]) == 40  # problem 1
    assert sum(points[q] for q in list(points)[5:10]) == 40  # problem 2
    assert [c.points for c in source.written] == [10.0]  # problem 3: 10 by hand + 10 automatic
    assert all(qc.hidden for qc in source.questions.values())
    seeds = next(c for c in source.questions["hw3.epsilon_greedy"].hidden if c.seeds).seeds
    assert seeds == tuple(range(5000, 7000))  # seeds=range(...) in a hidden case


def test_every_public_and_hidden_case_accepts_the_answers_written_here() -> None:
    answers = {
        "hw3.td_update": td_update,
        "hw3.epsilon_greedy": epsilon_greedy,
        "hw3.q_update": q_update,
        "hw3.coverage_features": coverage_features,
        "hw3.least_squares": least_squares,
        "hw3.ridge": ridge,
        "hw3.soft_threshold": soft_threshold,
        "hw3.lasso_ista": lasso_ista,
        "hw3.sweeps": sweeps_needed,
        "hw3.stopping": stopping_threshold,
        "hw3.contraction": "c",
    }
    for qid, answer in answers.items():
        assert_all_pass(qid, answer, all_cases(qid))


# ----------------------------------------------------------------------
# P1: TD
# ----------------------------------------------------------------------


def test_td_update_reproduces_the_lecture_and_names_each_mistake() -> None:
    assert round(float(td_update(hw3.LECTURE_U, 2, -0.04, 5, False, 0.1, 1.0)[2]), 10) == 0.35
    assert_hint(
        "hw3.td_update",
        lambda v, s, r, s_next, terminated, alpha, gamma: td_update(v, s, r, s_next, terminated, gamma, alpha),
        "swapped",
        public("hw3.td_update", 0, 2),
    )
    assert_hint(
        "hw3.td_update",
        lambda v, s, r, s_next, terminated, alpha, gamma: td_update(v, s, r, s_next, False, alpha, gamma),
        "no future",
        public("hw3.td_update", 1),
    )

    def wrong_state(v, s, r, s_next, terminated, alpha, gamma):
        return td_update(v, s_next, r, s_next, terminated, alpha, gamma)

    assert_hint("hw3.td_update", wrong_state, "the state the step LEFT", public("hw3.td_update", 0))

    def wrong_sign(v, s, r, s_next, terminated, alpha, gamma):
        v = np.array(v, dtype=float)
        v[s] += alpha * (v[s] - (r if terminated else r + gamma * v[s_next]))
        return v

    assert_hint("hw3.td_update", wrong_sign, "target minus estimate", public("hw3.td_update", 0, 2))


def test_td_prediction_is_judged_by_its_distribution_not_by_the_package_s_random_numbers() -> None:
    assert_all_pass("hw3.td_prediction", td_prediction)


@pytest.mark.slow
def test_td_prediction_mistakes_get_their_hints() -> None:
    def swapped(env, policy, n_episodes, alpha, gamma, seed):
        return td_loop(env, policy, n_episodes, gamma, alpha, seed)

    assert_hint("hw3.td_prediction", swapped, "swapped", public("hw3.td_prediction", 0))
    for mistake, words, case in (
        ("bootstrap", "no future", 2),
        ("truncation", "time limit", 1),
        ("reseed", "Seed the environment once", 0),
    ):

        def wrong(env, policy, n_episodes, alpha, gamma, seed, _m=mistake):
            return td_loop(env, policy, n_episodes, alpha, gamma, seed, **{_m: True})

        assert_hint("hw3.td_prediction", wrong, words, public("hw3.td_prediction", case))


def test_a_learner_that_has_not_converged_is_not_compared_with_the_exact_values() -> None:
    # after 100 episodes the package's own TD(0) is far from v_pi at some states: a test against the exact
    # values would fail a correct answer, the two-sample test does not
    question = get_question("hw3.td_prediction")
    case = question.cases[0]
    expected = hw3._prediction_expected(**build_args(case.args))
    reference = expected["samples"]()
    assert reference.shape == (hw3.REFERENCE_RUNS, 11)
    assert np.max(np.abs(reference.mean(axis=0) - expected["truth"])) > 0.1
    assert means_agree_over_seeds(reference[:15], list(reference[15:])).passed


# ----------------------------------------------------------------------
# P1: epsilon-greedy, the Q-learning update, Q-learning
# ----------------------------------------------------------------------


def test_epsilon_greedy_gets_generators_and_each_wrong_convention_its_hint() -> None:
    seen = []

    def spy(q_row, epsilon, rng):
        seen.append(type(rng).__name__)
        return epsilon_greedy(q_row, epsilon, rng)

    assert_all_pass("hw3.epsilon_greedy", spy)
    assert set(seen) == {"Generator"} and len(seen) == 6000

    def others_only(q_row, epsilon, rng):
        q_row = np.asarray(q_row)
        best = np.flatnonzero(q_row == q_row.max())
        rest = np.flatnonzero(q_row != q_row.max())
        return int(rng.choice(rest if rng.random() < epsilon else best))

    assert_hint("hw3.epsilon_greedy", others_only, "the greedy one included", public("hw3.epsilon_greedy", 0, 1))
    assert_hint(
        "hw3.epsilon_greedy",
        lambda q_row, epsilon, rng: int(rng.choice(np.flatnonzero(np.asarray(q_row) == np.max(q_row)))),
        "whatever Q says",
        public("hw3.epsilon_greedy", 0, 1),
    )

    def first_index(q_row, epsilon, rng):
        return int(rng.integers(len(q_row))) if rng.random() < epsilon else int(np.argmax(q_row))

    assert_hint(
        "hw3.epsilon_greedy", first_index, "np.argmax always returns the first", public("hw3.epsilon_greedy", 1, 2)
    )
    assert_hint(
        "hw3.epsilon_greedy",
        lambda q_row, epsilon, rng: epsilon_greedy(-np.asarray(q_row), epsilon, rng),
        "argmax_a Q(s, a)",
        public("hw3.epsilon_greedy", 0, 1),
    )
    assert_hint(
        "hw3.epsilon_greedy",
        lambda q_row, epsilon, rng: epsilon_greedy(q_row, 1 - epsilon, rng),
        "probability of the RANDOM action",
        public("hw3.epsilon_greedy", 0, 1),
    )


def test_a_random_choice_returning_something_else_than_an_index_is_told_so() -> None:
    (r,) = results("hw3.epsilon_greedy", lambda q_row, epsilon, rng: [0.5], public("hw3.epsilon_greedy", 0))
    assert r.status == "failed" and "integer index" in r.message


def test_an_epsilon_greedy_that_returns_the_value_instead_of_the_action_is_told_so() -> None:
    # q = (0, 1, 0, 0): the values are 0.0 and 1.0, which used to pass for actions 0 and 1
    def value_not_action(q_row, epsilon, rng):
        q_row = np.asarray(q_row, dtype=float)
        a = int(rng.integers(q_row.size)) if rng.random() < epsilon else int(np.argmax(q_row))
        return q_row[a]

    for r in results("hw3.epsilon_greedy", value_not_action):
        assert r.status == "failed" and "a float" in r.message, r.message
        assert "return the index of the action" in r.hint and "not its value" in r.hint


def test_q_update_mistakes() -> None:
    assert_all_pass("hw3.q_update", q_update)
    assert_hint(
        "hw3.q_update",
        lambda q, s, a, r, s_next, terminated, alpha, gamma: q_update(q, s, a, r, s_next, terminated, gamma, alpha),
        "swapped",
        public("hw3.q_update", 0, 1, 2),
    )
    assert_hint(
        "hw3.q_update",
        lambda q, s, a, r, s_next, terminated, alpha, gamma: q_update(q, s, a, r, s_next, False, alpha, gamma),
        "no future",
        public("hw3.q_update", 1),
    )

    def same_action(q, s, a, r, s_next, terminated, alpha, gamma):
        q = np.array(q, dtype=float)
        q[s, a] += alpha * (r + gamma * q[s_next, a] - q[s, a])
        return q

    assert_hint("hw3.q_update", same_action, "BEST action at s'", public("hw3.q_update", 0, 2))

    def minimum(q, s, a, r, s_next, terminated, alpha, gamma):
        q = np.array(q, dtype=float)
        q[s, a] += alpha * (r + gamma * q[s_next].min() - q[s, a])
        return q

    assert_hint("hw3.q_update", minimum, "cost version", public("hw3.q_update", 0, 2))


def test_q_learning_with_its_own_random_numbers_passes_all_three_kinds_of_test() -> None:
    assert_all_pass("hw3.q_learning", q_learning)


@pytest.mark.slow
def test_q_learning_mistakes_get_their_hints() -> None:
    def sarsa(env, n_episodes, alpha, gamma, epsilon, seed):
        return q_loop(env, n_episodes, alpha, gamma, epsilon, seed, sarsa=True)

    assert_hint("hw3.q_learning", sarsa, "look like SARSA's", public("hw3.q_learning", 2))

    def swapped(env, n_episodes, alpha, gamma, epsilon, seed):
        return q_loop(env, n_episodes, gamma, alpha, epsilon, seed)

    assert_hint("hw3.q_learning", swapped, "swapped", public("hw3.q_learning", 0))

    def bootstrap(env, n_episodes, alpha, gamma, epsilon, seed):
        return q_loop(env, n_episodes, alpha, gamma, epsilon, seed, bootstrap=True)

    assert_hint("hw3.q_learning", bootstrap, "no future", public("hw3.q_learning", 0))

    def truncation(env, n_episodes, alpha, gamma, epsilon, seed):
        return q_loop(env, n_episodes, alpha, gamma, epsilon, seed, truncation=True)

    assert_hint("hw3.q_learning", truncation, "time limit", public("hw3.q_learning", 1))


def test_q_learning_that_calls_the_package_scores_zero() -> None:
    from rlcourse.control import q_learning as package_q_learning

    def lazy(env, n_episodes, alpha, gamma, epsilon, seed):
        return package_q_learning(
            env, n_episodes, alpha=alpha, gamma=gamma, epsilon=epsilon, seed=seed, progress=False
        ).q

    assert {r.status for r in results("hw3.q_learning", lazy, public("hw3.q_learning", 0))} == {"reference"}

    def borrowed_exploration(env, n_episodes, alpha, gamma, epsilon, seed):
        from rlcourse.policies import epsilon_greedy as package_choice

        rng = np.random.default_rng(seed)
        q = np.zeros((env.observation_space.n, env.action_space.n))
        s, _ = env.reset(seed=seed)
        package_choice(q[s], epsilon, rng)
        return q

    (r,) = results("hw3.q_learning", borrowed_exploration, public("hw3.q_learning", 0))
    assert r.status == "reference" and "rlcourse.policies.epsilon_greedy" in r.message


@pytest.mark.slow
def test_the_convergence_criterion_fails_a_correct_learner_with_negligible_probability() -> None:
    """The per-run success rate of the package's Q-learning on the convergence cases, measured on 200 runs, and
    the binomial probability that 10 such runs give fewer than 7 successes."""
    from rlcourse.control import q_learning as package_q_learning
    from rlcourse.control import run_seeds

    for case in public("hw3.q_learning", 0, 1):
        args = build_args(case.args)
        v_star = hw3._q_limit(args["env"], args["gamma"])
        live = ~np.array(args["env"].unwrapped.to_mdp(0.9).terminal)
        runs = run_seeds(
            package_q_learning,
            args["env"],
            list(range(1000, 1200)),
            args["n_episodes"],
            alpha=args["alpha"],
            gamma=args["gamma"],
            epsilon=args["epsilon"],
            progress=False,
        )
        errors = np.abs(np.array(runs.q).max(axis=2) - v_star)[:, live].max(axis=1)
        p = float(np.mean(errors <= case.options["atol"]))
        assert p >= 0.97, (case.name, p)
        n, k = len(case.seeds), case.options["min_ok"]
        fail = sum(math.comb(n, j) * p**j * (1 - p) ** (n - j) for j in range(k))
        assert fail < 1e-4, (case.name, p, fail)


# ----------------------------------------------------------------------
# P2: supervised learning
# ----------------------------------------------------------------------


def test_coverage_features_mistakes() -> None:
    def by_degree(x, y):
        x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
        return np.stack([x**0, x, y, x**2, x * y, y**2, x**3, x**2 * y, x * y**2, y**3], axis=1)

    assert_hint("hw3.coverage_features", by_degree, "lecture's order of the weights")
    assert_hint(
        "hw3.coverage_features",
        lambda x, y: coverage_features(x, y)[:, [0, 1, 2, 3, 4, 6, 5, 7, 8, 9]],
        "xy^2 then x^2y",
        public("hw3.coverage_features", 1),
    )
    assert_hint("hw3.coverage_features", lambda x, y: coverage_features(x, y)[:, 1:], "constant 1")
    assert_hint(
        "hw3.coverage_features",
        lambda x, y: coverage_features(x, y).T,
        "One ROW per sample",
        public("hw3.coverage_features", 1),
    )
    (r,) = results(
        "hw3.coverage_features",
        lambda x, y: coverage_features(x, y) * np.array([1] * 9 + [2]),
        public("hw3.coverage_features", 0),
    )
    assert "column 9 should be y^3" in r.message


def test_least_squares_by_the_normal_equations_fails_only_the_ill_conditioned_case_and_says_why() -> None:
    def normal_equations(X, y):
        X, y = np.asarray(X, dtype=float), np.asarray(y, dtype=float)
        return np.linalg.inv(X.T @ X) @ X.T @ y

    out = results("hw3.least_squares", normal_equations)
    assert [r.status for r in out] == ["passed", "passed", "passed", "failed"]
    assert "forming X^T X squares it" in out[3].message and "np.linalg.lstsq" in out[3].message
    (r,) = results("hw3.least_squares", lambda X, y: np.zeros(3), public("hw3.least_squares", 0))
    assert r.message == "w should have shape (2,); got shape (3,)"


def test_ridge_mistakes() -> None:
    assert_hint("hw3.ridge", lambda X, y, lam: ridge(X, y, lam / 2), "no 1/2 on either term")
    assert_hint("hw3.ridge", lambda X, y, lam: ridge(X, y, 2 * lam), "the 2s cancel")
    assert_hint(
        "hw3.ridge",
        lambda X, y, lam: np.linalg.solve(np.asarray(X).T @ np.asarray(X) + lam, np.asarray(X).T @ np.asarray(y)),
        "EVERY entry",
        public("hw3.ridge", 1, 2),
    )

    def free_intercept(X, y, lam):
        X = np.asarray(X, dtype=float)
        penalty = lam * np.eye(X.shape[1])
        penalty[0, 0] = 0.0
        return np.linalg.solve(X.T @ X + penalty, X.T @ np.asarray(y))

    assert_hint("hw3.ridge", free_intercept, "the constant's too", public("hw3.ridge", 1, 2))


def test_soft_threshold_mistakes() -> None:
    for wrong, words in (
        (lambda z, kappa: np.where(np.abs(z) > kappa, z, 0.0), "hard threshold"),
        (lambda z, kappa: np.maximum(np.asarray(z) - kappa, 0.0), "Negative values shrink"),
        (lambda z, kappa: np.maximum(np.abs(z) - kappa, 0.0), "keeps the sign"),
        (lambda z, kappa: np.clip(z, -kappa, kappa), "Clipping"),
    ):
        assert_hint("hw3.soft_threshold", wrong, words)


def test_lasso_ista_each_wrong_step_or_threshold_is_recognised() -> None:
    early = public("hw3.lasso_ista", 1)  # 5 iterations: every variant is still visibly different
    assert_hint("hw3.lasso_ista", lambda X, y, lam, n_iter: ista(X, y, lam, n_iter, threshold=0.5), "lam t / 2", early)
    assert_hint(
        "hw3.lasso_ista", lambda X, y, lam, n_iter: ista(X, y, lam, n_iter, two=1.0), "is 2 X^T (Xw - y)", early
    )
    assert_hint("hw3.lasso_ista", lambda X, y, lam, n_iter: ista(X, y, lam, n_iter, step=2.0), "L = 2 sigma_max", early)

    def frobenius(X, y, lam, n_iter):
        X = np.asarray(X, dtype=float)
        t = 1.0 / (2.0 * np.linalg.norm(X) ** 2)
        w = np.zeros(X.shape[1])
        for _ in range(n_iter):
            w = soft_threshold(w - 2 * t * X.T @ (X @ w - y), lam * t)
        return w

    assert_hint("hw3.lasso_ista", frobenius, "spectral norm", early)

    def threshold_lam(X, y, lam, n_iter):
        X = np.asarray(X, dtype=float)
        t = 1.0 / (2.0 * np.linalg.norm(X, 2) ** 2)
        w = np.zeros(X.shape[1])
        for _ in range(n_iter):
            w = soft_threshold(w - 2 * t * X.T @ (X @ w - y), lam)
        return w

    assert_hint("hw3.lasso_ista", threshold_lam, "the penalty's weight times the step size", early)
    assert_hint("hw3.lasso_ista", lambda X, y, lam, n_iter: ista(X, y, 0.0, n_iter), "plain gradient descent", early)
    # the converged case: the lasso of lam / 2 is another (sparse) solution
    (r,) = results(
        "hw3.lasso_ista", lambda X, y, lam, n_iter: ista(X, y, lam, n_iter, threshold=0.5), public("hw3.lasso_ista", 2)
    )
    assert r.status == "failed" and "lam t / 2" in r.hint


def test_the_converged_lasso_keeps_only_terms_of_the_truth() -> None:
    args = build_args(public("hw3.lasso_ista", 2)[0].args)
    w = lasso_ista(**args)
    # 1, x^2, xy, y survive; y^3 goes too: on [-1, 1] it is 0.92-correlated with y, and the L1 penalty keeps one
    assert np.flatnonzero(w).tolist() == [0, 2, 4, 7]
    assert set(np.flatnonzero(w)) < set(np.flatnonzero(hw3.COVERAGE_WEIGHTS))
    assert np.max(np.abs(w - ista(*args.values()))) == 0.0


# ----------------------------------------------------------------------
# P3: the contraction in numbers
# ----------------------------------------------------------------------


def test_sweeps_are_the_smallest_k_of_the_bound_and_the_classic_slips_are_named() -> None:
    assert_all_pass("hw3.sweeps", sweeps_needed)
    assert sweeps_needed(0.9, 1.0, 1e-3) == 88  # 0.9^88 * 10 = 9.4e-4 <= 1e-3 < 0.9^87 * 10
    assert_hint("hw3.sweeps", lambda gamma, r_max, epsilon: sweeps_needed(gamma, r_max, epsilon) - 1, "round")

    def no_horizon(gamma, r_max, epsilon):
        return math.ceil(math.log(epsilon / r_max) / math.log(gamma))

    # on every case, hidden ones included, though on (0.5, 2, 0.01) it is also one sweep short (8 for 9):
    # the hint is that of the mistake that explains every case
    cases = [c for c in all_cases("hw3.sweeps") if c.args["r_max"] / (1 - c.args["gamma"]) > c.args["epsilon"]]
    assert len(cases) == 4
    assert_hint("hw3.sweeps", no_horizon, "R_max / (1 - gamma), not R_max", cases)
    (within,) = [c for c in all_cases("hw3.sweeps") if c not in cases]
    assert_hint("hw3.sweeps", no_horizon, "never negative", [within])  # log(epsilon / R_max) > 0 there
    (r,) = results("hw3.sweeps", lambda gamma, r_max, epsilon: 87.5, public("hw3.sweeps", 0))
    assert "whole number" in r.message


def test_stopping_threshold_mistakes() -> None:
    # every case, the hidden one included, tells the mistakes apart (at gamma = 0.5 the right threshold, the
    # inverted ratio and tol itself are all equal: the hidden case used to be that one)
    cases = all_cases("hw3.stopping")
    assert len(cases) == 3
    assert_hint("hw3.stopping", lambda gamma, tol: tol * (1 - gamma), "gains a factor gamma", cases)
    assert_hint("hw3.stopping", lambda gamma, tol: tol * gamma / (1 - gamma), "Solve gamma", cases)
    assert_hint("hw3.stopping", lambda gamma, tol: tol, "guarantees only", cases)
    (r,) = results("hw3.stopping", lambda gamma, tol: "small", public("hw3.stopping", 0))
    assert r.message == "delta should be a number; got the string 'small'"


# ----------------------------------------------------------------------
# The machinery added for HW3
# ----------------------------------------------------------------------


def test_the_harness_passes_a_generator_or_the_seed() -> None:
    spec = get_question("hw3.epsilon_greedy").harness_spec(
        [Case("c", {"q_row": [1.0, 0.0], "epsilon": 0.0}, seeds=(3,))]
    )
    assert spec["seed_type"] == "generator" and spec["seed_arg"] == "rng"
    assert isinstance(_harness._seed_value(3, "generator"), np.random.Generator)
    assert _harness._seed_value(3, "int") == 3
    assert get_question("hw3.q_learning").harness_spec([])["seed_type"] == "int"


def test_range_in_hidden_cases_and_its_limits() -> None:
    import ast

    from rlcourse.grading.markers import _literal

    def fail(node, message):
        raise MarkerError("x.ipynb", 0, "c", 1, message)

    assert _literal(ast.parse("range(3, 6)", mode="eval").body, fail) == [3, 4, 5]
    with pytest.raises(MarkerError, match="integer literals"):
        _literal(ast.parse("range(0.5, 2)", mode="eval").body, fail)
    with pytest.raises(MarkerError, match="literal data"):
        _literal(ast.parse("range(n)", mode="eval").body, fail)


def test_a_mistake_of_a_stochastic_learner_is_computed_once_per_case() -> None:
    from rlcourse.grading.questions import Mistake, Question, mistake_expected_for

    calls = []
    question = Question("hw3x.q", "q", "f", ("x",), lambda x: {"x": x}, lambda *a: None, ())
    mistake = Mistake("m", "hint", lambda x: calls.append(x) or {"x": -x})
    case = Case("one", {"x": 2.0})
    for _ in range(3):
        assert mistake_expected_for(question, mistake, case, {"x": 2.0}) == {"x": -2.0}
    assert calls == [2.0]
    broken = Mistake("broken", "hint", lambda x: 1 / 0)
    assert mistake_expected_for(question, broken, case, {"x": 2.0}) is None


def test_the_comparisons_for_stochastic_answers_refuse_bad_answers_clearly() -> None:
    reference = np.ones((5, 2))
    assert "need at least two runs" in means_agree_over_seeds(reference, [np.ones(2)]).message
    assert means_agree_over_seeds(reference, [np.ones(3)] * 3).message == (
        "estimate (run 1 of 3) should have shape (2,); got shape (3,)"
    )
    assert "not a finite number" in means_agree_over_seeds(reference, [np.array([1.0, np.nan])] * 3).message
    assert close_in_enough_seeds(np.zeros(2), [np.zeros(2)] * 3, atol=0.1, min_ok=3).passed
    assert (
        "in 2 of 3 runs (at least 3 needed); run 3"
        in close_in_enough_seeds(np.zeros(2), [np.zeros(2), np.zeros(2), np.ones(2)], atol=0.1, min_ok=3).message
    )
    assert frequencies_match([0.5, 0.5], [0, 1] * 50).passed
    assert "index in 0..1; call 2 returned 5" in frequencies_match([0.5, 0.5], [0, 5]).message
    assert frequencies_match([1.0, 0.0], [0] * 99 + [1]).message.startswith("action frequencies over 100 calls")


def test_the_factories_build_what_the_cases_say() -> None:
    env = build_args({"env": make("gridworld", layout=hw3.EVERY_START, noise=0.0, time_limit=3)})["env"]
    assert env.unwrapped.initial_state_distrib.tolist().count(0.0) == 2  # every non-terminal start
    for seed in range(5):
        env.reset(seed=seed)
        for steps in range(1, 10):  # noqa: B007 (checked after the loop)
            _, _, terminated, truncated, _ = env.step(1)
            if terminated or truncated:
                break
        assert steps <= 3 and (terminated or truncated)
    from rlcourse import dp
    from rlcourse.envs import GridWorld

    policy = build_args({"p": make("optimal_policy", gamma=0.9)})["p"]
    assert dp.is_greedy(policy, dp.value_iteration(GridWorld().to_mdp(0.9), tol=1e-12).q, atol=1e-9)
    X = _cases.regression("X", "coverage", 30, seed=4, noise=0.0)
    y = _cases.regression("y", "coverage", 30, seed=4, noise=0.0)
    np.testing.assert_allclose(X @ np.array(hw3.COVERAGE_WEIGHTS), y, atol=1e-12)
    np.testing.assert_allclose(
        coverage_features(
            _cases.regression("x", "coverage", 30, seed=4), _cases.regression("x2", "coverage", 30, seed=4)
        ),
        X,
    )
    with pytest.raises(ValueError, match="kind must be"):
        _cases.regression("X", "cubic", 3, seed=0)


# ----------------------------------------------------------------------
# End to end: the grader on real submissions
# ----------------------------------------------------------------------

# generous limits: the Q-learning question runs 54 learners, which on a loaded machine takes over a minute
OPTIONS = GradeOptions(timeout_cell=240, timeout_total=900, memory_limit_mb=1536, output_limit=20_000)
PARTIAL = (
    "hw3.coverage_features",
    "hw3.least_squares",
    "hw3.ridge",
    "hw3.soft_threshold",
    "hw3.lasso_ista",
    "hw3.sweeps",
    "hw3.stopping",
    "hw3.contraction",
)


submission = functools.partial(answered, ROOT / "exercises" / "hw3_rl.ipynb")  # the student notebook, answered


@pytest.fixture(scope="module")
def graded(tmp_path_factory: pytest.TempPathFactory) -> dict:
    root = tmp_path_factory.mktemp("hw3")
    sol = solutions(SOURCE / "hw3_rl.ipynb")
    subs = {
        **standard_submissions("hw3_rl", {k: v for k, v in sol.items() if k in PARTIAL}),
        # ridge with lam added to every entry of X^T X (no other answer uses ridge), and SARSA's target in the
        # Q-learning loop
        "mistake": submission(
            {
                **sol,
                "hw3.ridge": sol["hw3.ridge"].replace("lam * np.eye(X.shape[1])", "lam"),
                "hw3.q_learning": sol["hw3.q_learning"]
                .replace("            a = epsilon_greedy(q[s], epsilon, rng)\n", "")
                .replace(
                    "        s, _ = env.reset(seed=seed if episode == 0 else None)\n",
                    "        s, _ = env.reset(seed=seed if episode == 0 else None)\n"
                    "        a = epsilon_greedy(q[s], epsilon, rng)\n",
                )
                .replace(
                    "            q = q_update(q, s, a, r, s_next, terminated, alpha, gamma)\n",
                    "            a_next = epsilon_greedy(q[s_next], epsilon, rng)\n"
                    "            target = r if terminated else r + gamma * q[s_next, a_next]\n"
                    "            q[s, a] += alpha * (target - q[s, a])\n",
                )
                .replace("            s = s_next\n", "            s, a = s_next, a_next\n"),
            },
        ),
    }
    assert (
        "a_next"
        in subs["mistake"]
        .cells[[c.metadata.get("rlcourse", {}).get("id") for c in subs["mistake"].cells].index("hw3.q_learning")]
        .source
    )
    return grade_submissions(subs, "hw3_rl", root, OPTIONS)


@pytest.mark.slow
def test_the_source_notebook_graded_as_a_submission_gets_full_marks(graded) -> None:
    rep = graded["source"]
    assert rep["assignment"] == "hw3_rl" and rep["errors"] == []
    assert (rep["score"], rep["max_score"], rep["written_points"]) == (90.0, 90.0, 10.0)
    assert points(rep) == FULL
    hidden = [c for q in rep["questions"] if q["kind"] == "auto" for c in q["cases"] if c["visibility"] == "hidden"]
    assert len(hidden) == 27 and all(c["passed"] for c in hidden)
    proof = question(rep, "hw3.proof")
    assert proof["message"] == "graded by hand" and "Banach" in proof["answer"]


@pytest.mark.slow
def test_the_blank_student_notebook_gets_zero_not_attempted(graded) -> None:
    rep = graded["blank"]
    assert rep["score"] == 0 and rep["max_score"] == 90 and rep["flags"] == []
    assert {q["message"] for q in rep["questions"] if q["kind"] == "auto"} == {"not attempted yet"}


@pytest.mark.slow
def test_a_partial_submission_gets_problems_2_and_3(graded) -> None:
    rep = graded["partial"]
    assert points(rep) == {q: (p if q in PARTIAL else 0.0) for q, p in FULL.items()}
    assert rep["score"] == 50


@pytest.mark.slow
def test_known_mistakes_lose_their_points_with_the_targeted_hints(graded) -> None:
    rep = graded["mistake"]
    # one feature and lam = 0 are right by luck: X^T X + lam equals X^T X + lam I there
    assert points(rep) == {**FULL, "hw3.ridge": 2.0, "hw3.q_learning": 0.0}
    ridge_cases = [c for c in question(rep, "hw3.ridge")["cases"] if not c["passed"]]
    assert len(ridge_cases) == 4 and all("EVERY entry" in c["hint"] for c in ridge_cases)
    q_cases = question(rep, "hw3.q_learning")["cases"]
    assert all(c["status"] == "failed" for c in q_cases)
    reference_cases = [c for c in q_cases if "like the package" in c["name"]]
    assert len(reference_cases) == 2 and all("look like SARSA's" in c["hint"] for c in reference_cases)
