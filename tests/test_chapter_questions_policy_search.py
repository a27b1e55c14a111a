"""The questions of chapters 12 and 13 (policy search): their expected answers are the package's, and every
known mistake is recognised by its hint and distinct from the right answer on every case where it applies."""

from __future__ import annotations

import numpy as np
import pytest

from rlcourse.envs import GridWorld
from rlcourse.grading import ch12, ch13
from rlcourse.grading.questions import build_args, expected_for, get_question, mistake_expected_for, run_cases
from rlcourse.policy_gradient import episode_gradients
from rlcourse.trajopt import lqr, sampled_gradient

FUNCTION_QUESTIONS = [
    "ch12.sampled_gradient",
    "ch12.mppi_plan",
    "ch12.riccati",
    "ch13.score",
    "ch13.reinforce_estimate",
]


@pytest.mark.parametrize("question_id", FUNCTION_QUESTIONS)
def test_every_mistake_differs_from_the_right_answer(question_id: str) -> None:
    question = get_question(question_id)
    for case in question.cases:
        args = build_args(case.args)
        right = expected_for(question, case, args)
        for mistake in question.mistakes:
            wrong = mistake_expected_for(question, mistake, case, args)
            if wrong is None or wrong.get("not_finite"):
                continue
            got = next(iter(wrong.values()))
            verdict = question.compare(args, right, got, case.options)
            assert not verdict.passed, f"{question_id}, {case.name}: the mistake {mistake.name!r} passes"


def test_every_mistake_applies_to_some_case() -> None:
    for question_id in FUNCTION_QUESTIONS:
        question = get_question(question_id)
        for mistake in question.mistakes:
            applies = [
                mistake_expected_for(question, mistake, case, build_args(case.args)) is not None
                for case in question.cases
            ]
            assert any(applies), f"{question_id}: the mistake {mistake.name!r} applies to no case"


def test_the_sampled_gradient_mirror_is_the_package() -> None:
    # ch12's variants start from the same formula as trajopt.sampled_gradient: the 'right' one is the package's
    for problem, K, sigma, seed in [("quadratic", 4, 0.1, 3), ("pendulum", 5, 0.5, 5)]:
        J, u = ch12._cost_function(problem), ch12._controls(problem)
        mine = ch12._estimate(J, u, K, sigma, np.random.default_rng(seed))["grad"]
        np.testing.assert_allclose(mine, sampled_gradient(J, u, n_samples=K, sigma=sigma, rng=seed), rtol=1e-12)


def test_the_step_bound_is_two_over_the_largest_eigenvalue_of_the_closed_form_hessian() -> None:
    # J(u) = sum_n x_n^T Q x_n + u_n^T R u_n + x_N^T Qf x_N with x_n = A^n x0 + sum_k A^(n-1-k) B u_k:
    # the Hessian in u is 2 (sum_n G_n^T Q G_n + R I + G_N^T Qf G_N), G_n the rows of the stacked prediction.
    p = ch12.lq_problem()
    A, B, Q, R, Qf, N = p["A"], p["B"], p["Q"], p["R"], p["Qf"], p["N"]
    G = np.zeros((N + 1, 2, N))
    for n in range(1, N + 1):
        G[n] = A @ G[n - 1]
        G[n][:, n - 1] += B[:, 0]
    H = 2 * (sum(G[n].T @ Q @ G[n] for n in range(N)) + R[0, 0] * np.eye(N) + G[N].T @ Qf @ G[N])
    np.testing.assert_allclose(ch12._lq_hessian(), H, rtol=1e-9, atol=1e-9)
    assert get_question("ch12.step_bound").expected()["value"] == pytest.approx(2 / np.linalg.eigvalsh(H).max())
    # and descent with the exact gradient H u + g diverges just above it, converges just below
    u_star = lqr(A, B, Q, R, Qf, N).controls(p["x0"], A, B)[1][:, 0]
    for factor, diverges in [(0.95, False), (1.05, True)]:
        alpha = factor * ch12._BOUND
        e = -u_star  # the error of u = 0
        for _ in range(2000):
            e = e - alpha * H @ e
        assert (np.linalg.norm(e) > 1e3) == diverges


@pytest.mark.parametrize(
    ("seed", "theta_seed", "gamma", "scale"), [(3, 1, 0.9, 0.5), (4, 2, 0.9, 0.5), (5, 0, 1.0, 0.0)]
)
def test_the_reinforce_reference_is_episode_gradients(seed, theta_seed, gamma, scale) -> None:
    b = ch13._policy_values(theta_seed, gamma, scale)
    theta = ch13._preferences(theta_seed, scale)
    reference = episode_gradients(GridWorld(), theta, 1, gamma=gamma, seed=seed, baseline=b)[0]
    episode = [ch13._episode(part, seed, theta_seed, scale) for part in ("states", "actions", "rewards")]
    np.testing.assert_allclose(ch13.reinforce_gradient(*episode, theta, gamma, b), reference, rtol=0, atol=1e-12)


def test_overflowing_exponentials_are_recognised() -> None:
    def naive_plan(samples, costs, temperature):
        w = np.exp(-costs / temperature)
        return (w[:, None] * samples).sum(axis=0) / w.sum()

    def naive_score(prefs, a):
        p = np.exp(prefs) / np.exp(prefs).sum()
        s = -p
        s[a] += 1
        return s

    with np.errstate(all="ignore"):
        plan = run_cases(get_question("ch12.mppi_plan"), naive_plan, get_question("ch12.mppi_plan").cases)
        score = run_cases(get_question("ch13.score"), naive_score, get_question("ch13.score").cases)
    # the second case of ch12.mppi_plan has costs near 1000, the third of ch13.score a preference of 800
    for results, overflowing in ((plan, 1), (score, 2)):
        assert [r.passed for r in results] == [k != overflowing for k in range(3)]
        assert "Subtract the" in results[overflowing].hint
