"""Chapter 5, "On-policy and off-policy: SARSA and Q-learning": the questions of its exercises.

==========================  ====================================================  ==========================================
question                    the reader writes                                     expected answer from
==========================  ====================================================  ==========================================
``ch5.expected_target``     ``expected_sarsa_target(q, r, s_next, terminated,     :func:`rlcourse.policies.epsilon_greedy_probabilities`
                            epsilon, gamma)`` -> a number                         of ``q[s_next]``
``ch5.epsilon_fixed_point`` ``epsilon_greedy_values(mdp, epsilon, tol)``          the epsilon-greedy backup, iterated with
                            -> ``q``                                              :func:`rlcourse.dp.bellman_backup`
``ch5.walker_code``         ``answer_5_3``, a letter                              (multiple choice)
==========================  ====================================================  ==========================================

``ch5.epsilon_fixed_point`` is SARSA's limit with a fixed epsilon: the
action values of the best policy among those that act epsilon-greedily with
respect to their own values.  The reference iterates the backup to a change
below ``1e-12``; the reader's answer, stopped at ``tol = 1e-10``, must be
within ``1e-6`` (relative) of it.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from rlcourse import dp
from rlcourse.grading.chapters import choice_question
from rlcourse.grading.compare import Mismatch, Verdict, action_values_close, as_array, magnitude, num_pair
from rlcourse.grading.questions import FACTORIES, Case, Mistake, Question, make, register
from rlcourse.policies import epsilon_greedy_probabilities

__all__ = ["QUESTIONS"]


def _random_table(S: int, A: int, seed: int, scale: float = 1.0) -> np.ndarray:
    """An (S, A) table of standard normal values, times ``scale``."""
    return scale * np.random.default_rng(seed).standard_normal((S, A))


FACTORIES["chapter_random_table"] = _random_table


# ----------------------------------------------------------------------
# Exercise 5.1: the expected SARSA target
# ----------------------------------------------------------------------


def _target(q, r, s_next, terminated, epsilon, gamma, *, how: str = "epsilon") -> float:
    if terminated and how != "bootstrap":
        return float(r)
    row = np.asarray(q, dtype=float)[int(s_next)]
    if how == "max":
        future = row.max()
    elif how == "mean":
        future = row.mean()
    elif how == "first":
        p = np.full(row.size, epsilon / row.size)
        p[int(np.argmax(row))] += 1 - epsilon
        future = float((p * row).sum())
    else:
        future = float((epsilon_greedy_probabilities(row, epsilon) * row).sum())
    return float(r) + gamma * float(future)


def _t(x: float) -> dict[str, Any]:
    return {"target": float(x)}


def _target_compare(args: Mapping[str, Any], expected: dict, got: Any, options: Mapping[str, Any]) -> Verdict:
    try:
        value = float(as_array(got, "the target", ()))
    except Mismatch as err:
        return Verdict(False, str(err))
    e = expected["target"]
    if abs(value - e) <= 1e-9 * max(1.0, abs(e)):
        return Verdict(True)
    shown_e, shown_g = num_pair(e, value)
    return Verdict(False, f"the target is wrong: expected {shown_e}, got {shown_g}")


EXPECTED_TARGET = Question(
    id="ch5.expected_target",
    title="The expected SARSA target",
    function="expected_sarsa_target",
    returns=("target",),
    expected=lambda **kw: _t(_target(**kw)),
    compare=_target_compare,
    cases=(
        Case(
            "a unique best action, epsilon 0.1, gamma 0.9",
            {
                "q": [[0.0, 0.0, 0.0, 0.0], [1.0, 2.0, 0.0, -1.0]],
                "r": -1.0,
                "s_next": 1,
                "terminated": False,
                "epsilon": 0.1,
                "gamma": 0.9,
            },
        ),
        Case(
            "two tied best actions, epsilon 0.2, gamma 1",
            {
                "q": [[3.0, 1.0, 3.0, 0.0], [0.0, 0.0, 0.0, 0.0]],
                "r": 0.5,
                "s_next": 0,
                "terminated": False,
                "epsilon": 0.2,
                "gamma": 1.0,
            },
        ),
        Case(
            "a terminating step, epsilon 0.1, gamma 0.9",
            {"q": [[5.0, 1.0], [2.0, 4.0]], "r": -100.0, "s_next": 1, "terminated": True, "epsilon": 0.1, "gamma": 0.9},
        ),
        Case(
            "a random table (48 states, 4 actions), epsilon 0.1, gamma 1",
            {
                "q": make("chapter_random_table", S=48, A=4, seed=6, scale=10.0),
                "r": -1.0,
                "s_next": 17,
                "terminated": False,
                "epsilon": 0.1,
                "gamma": 1.0,
            },
        ),
    ),
    reference=("rlcourse.policies.epsilon_greedy_probabilities",),
    mistakes=(
        Mistake(
            "max instead of the expectation",
            "That is Q-learning's target, r + gamma max_a' Q(s', a'). Expected SARSA averages Q(s', a') over "
            "the epsilon-greedy probabilities of the next action: epsilon / |A| for each action, plus "
            "1 - epsilon shared by the best ones.",
            lambda **kw: _t(_target(**kw, how="max")),
        ),
        Mistake(
            "plain mean",
            "A plain mean over the actions is the target of epsilon = 1 (acting at random); with epsilon-greedy "
            "the best actions weigh 1 - epsilon more.",
            lambda **kw: _t(_target(**kw, how="mean")),
        ),
        Mistake(
            "ties not shared",
            "Where several actions share the best value, the greedy part 1 - epsilon is shared among them equally.",
            lambda **kw: _t(_target(**kw, how="first")),
        ),
        Mistake(
            "terminal state bootstrapped",
            "A terminating step has no next action: the target is the reward alone.",
            lambda **kw: _t(_target(**kw, how="bootstrap")) if kw["terminated"] else None,
        ),
    ),
)


# ----------------------------------------------------------------------
# Exercise 5.2: SARSA's limit, by dynamic programming
# ----------------------------------------------------------------------


def _fixed_point(mdp, epsilon: float, tol: float = 1e-12, *, how: str = "epsilon") -> np.ndarray:
    q = np.zeros((mdp.n_states, mdp.n_actions))
    for _ in range(100_000):
        if how == "max":
            v = q.max(axis=1)
        elif how == "others":
            best = q == q.max(axis=1, keepdims=True)
            n_other = np.maximum((~best).sum(axis=1), 1)
            v = (1 - epsilon) * q.max(axis=1) + epsilon * np.where(best, 0.0, q).sum(axis=1) / n_other
        else:
            v = (epsilon_greedy_probabilities(q, epsilon) * q).sum(axis=1)
        q_next = dp.bellman_backup(mdp, v)
        if np.abs(q_next - q).max() < tol:
            return q_next
        q = q_next
    raise RuntimeError("the epsilon-greedy backup did not settle")


def _fp_compare(args: Mapping[str, Any], expected: dict, got: Any, options: Mapping[str, Any]) -> Verdict:
    mdp = args["mdp"]
    return action_values_close(
        expected["q"], got, atol=1e-6 * magnitude(expected["q"]), states=mdp.state_labels, actions=mdp.action_labels
    )


EPSILON_FIXED_POINT = Question(
    id="ch5.epsilon_fixed_point",
    title="SARSA's limit, by dynamic programming",
    function="epsilon_greedy_values",
    returns=("q",),
    expected=lambda mdp, epsilon, tol: {"q": _fixed_point(mdp, epsilon)},
    compare=_fp_compare,
    cases=(
        Case(
            "CliffWalking, gamma 1, epsilon 0.1",
            {"mdp": make("chapter_gym_mdp", env_id="CliffWalking-v1", gamma=1.0), "epsilon": 0.1, "tol": 1e-10},
        ),
        Case(
            "4x3 world, gamma 0.9, epsilon 0.2",
            {"mdp": make("russell_norvig_4x3", gamma=0.9), "epsilon": 0.2, "tol": 1e-10},
        ),
    ),
    reference=("rlcourse.dp.value_iteration", "rlcourse.dp.policy_iteration", "rlcourse.dp.modified_policy_iteration"),
    mistakes=(
        Mistake(
            "greedy backup",
            "That is Q*, the fixed point of the greedy backup (Q-learning's limit). SARSA's uses the value of "
            "the epsilon-greedy next action: v(s') = sum_a' pi(a'|s') Q(s', a'), with pi epsilon-greedy in Q.",
            lambda mdp, epsilon, tol: {"q": _fixed_point(mdp, 0.0)},
        ),
        Mistake(
            "random action never the greedy one",
            "The package's epsilon-greedy draws its random action from ALL actions: each gets epsilon / |A|, "
            "and the best ones share 1 - epsilon on top (rlcourse.policies.epsilon_greedy_probabilities).",
            lambda mdp, epsilon, tol: {"q": _fixed_point(mdp, epsilon, how="others")},
        ),
    ),
)


# ----------------------------------------------------------------------
# Exercise 5.3: what the walker paper's code does
# ----------------------------------------------------------------------

WALKER_CODE = choice_question(
    "ch5.walker_code",
    "What the walker paper's code does",
    "answer_5_3",
    "b",
    hints={
        "a": "Q-learning's target uses max_a' Q(s', a'). The code's target is Q(s_new, n_new), the value of the "
        "action n_new that epsilon-greedy has just chosen for s_new and that the agent then takes.",
        "c": "Expected SARSA averages Q(s', a') over the policy's probabilities; the code uses one sampled "
        "action's value.",
        "d": "Monte Carlo waits for the return of the episode; the code updates after every step from one "
        "reward and one estimate (it bootstraps).",
    },
)

QUESTIONS = (EXPECTED_TARGET, EPSILON_FIXED_POINT, WALKER_CODE)
register(*QUESTIONS)
