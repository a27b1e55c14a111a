"""Chapter 4, "Q-learning": the questions of its exercises.

=========================  ===================================================  ===========================================
question                   the reader writes                                    expected answer from
=========================  ===================================================  ===========================================
``ch4.probabilities``      ``epsilon_greedy_probs(q_row, epsilon)`` -> ``p``     :func:`rlcourse.policies.epsilon_greedy_probabilities`
``ch4.q_replay``           ``q_replay(transitions, n_states, n_actions,         :func:`rlcourse.td.td_update` on ``Q(s, a)``
                           alpha, gamma, n_passes)`` -> ``q``                   with the max of ``Q(s', .)``, in order
``ch4.forgetting``         ``answer_4_3``, a whole number                       ``ceil(log 0.01 / log 0.95)``
=========================  ===================================================  ===========================================

Replaying a fixed list of transitions makes Q-learning deterministic, so it
is compared exactly (within ``1e-9`` relative to the answer).  A transition
is a row ``(s, a, r, s_next, terminated)`` of a float array.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from rlcourse import td
from rlcourse.grading.chapters import number_question
from rlcourse.grading.compare import Verdict, action_values_close, array_close, magnitude
from rlcourse.grading.questions import FACTORIES, Case, Mistake, Question, make, register
from rlcourse.policies import epsilon_greedy_probabilities

__all__ = ["QUESTIONS"]


def _transitions(n: int, seed: int, noise: float = 0.2) -> np.ndarray:
    """``n`` transitions ``(s, a, r, s_next, terminated)`` of uniformly random actions in the 4x3 world."""
    from rlcourse.envs import GridWorld

    env = GridWorld(noise=noise)
    rng = np.random.default_rng(seed)
    rows = []
    s, _ = env.reset(seed=int(rng.integers(2**31)))
    while len(rows) < n:
        a = int(rng.integers(4))
        s_next, r, terminated, truncated, _ = env.step(a)
        rows.append((s, a, r, s_next, float(terminated)))
        s = s_next
        if terminated or truncated:
            s, _ = env.reset()
    return np.array(rows, dtype=float)


FACTORIES["chapter_transitions"] = _transitions


# ----------------------------------------------------------------------
# Exercise 4.1: the probabilities of epsilon-greedy
# ----------------------------------------------------------------------


def _p(x: Any) -> dict[str, Any]:
    return {"p": np.asarray(x, dtype=float)}


def _first_best(q_row, epsilon):
    q = np.asarray(q_row, dtype=float)
    p = np.full(q.size, epsilon / q.size)
    p[int(np.argmax(q))] += 1 - epsilon
    return p


def _others_only(q_row, epsilon):
    q = np.asarray(q_row, dtype=float)
    best = q == q.max()
    if best.all():
        return None
    return np.where(best, (1 - epsilon) / best.sum(), epsilon / (~best).sum())


def _probabilities_compare(args: Mapping[str, Any], expected: dict, got: Any, options: Mapping[str, Any]) -> Verdict:
    return array_close(expected["p"], got, atol=1e-12, name="p")


PROBABILITIES = Question(
    id="ch4.probabilities",
    title="The action probabilities of epsilon-greedy",
    function="epsilon_greedy_probs",
    returns=("p",),
    expected=lambda q_row, epsilon: _p(epsilon_greedy_probabilities(q_row, epsilon)),
    compare=_probabilities_compare,
    cases=(
        Case("Q*((3,1), .) with gamma 0.9, epsilon 0.1", {"q_row": [0.3448, 0.1284, 0.2428, 0.2177], "epsilon": 0.1}),
        Case("two tied best actions, epsilon 0.2", {"q_row": [1.0, 0.0, 1.0, 0.0], "epsilon": 0.2}),
        Case("an all-zero row (every action tied), epsilon 0.3", {"q_row": [0.0, 0.0, 0.0], "epsilon": 0.3}),
        Case("three actions, epsilon 0 (greedy)", {"q_row": [-1.0, 2.0, 0.5], "epsilon": 0.0}),
    ),
    reference=("rlcourse.policies.epsilon_greedy_probabilities",),
    forbidden=("rlcourse.policies.epsilon_greedy", "rlcourse.policies.greedy_action"),
    mistakes=(
        Mistake(
            "ties not shared",
            "When several actions share the best value, the greedy choice is any one of them at random: "
            "they share the 1 - epsilon equally (as the package's random tie-break does); argmax alone "
            "always picks the first.",
            lambda q_row, epsilon: _p(_first_best(q_row, epsilon)),
        ),
        Mistake(
            "random action never the greedy one",
            "The package's random action is drawn from ALL actions, the greedy one included: every action "
            "gets epsilon / |A|, and the greedy one 1 - epsilon on top.",
            lambda q_row, epsilon: None if (r := _others_only(q_row, epsilon)) is None else _p(r),
        ),
    ),
)


# ----------------------------------------------------------------------
# Exercise 4.2: Q-learning on a fixed batch of transitions
# ----------------------------------------------------------------------


def _replay(
    transitions,
    n_states,
    n_actions,
    alpha,
    gamma,
    n_passes,
    *,
    bootstrap_terminal: bool = False,
    swap: bool = False,
    mean: bool = False,
    discount: float | None = None,
) -> np.ndarray:
    a_, g_ = (gamma, alpha) if swap else (alpha, gamma)
    if discount is not None:
        g_ = discount
    q = np.zeros((int(n_states), int(n_actions)))
    rows = np.asarray(transitions, dtype=float)
    for _ in range(int(n_passes)):
        for s, a, r, s_next, terminated in rows:
            s, a, s_next = int(s), int(a), int(s_next)
            future = q[s_next].mean() if mean else q[s_next].max()
            next_value = future if (bootstrap_terminal or not terminated) else 0.0
            q[s, a] = td.td_update(q[s, a], float(r), next_value, a_, g_)
    return q


def _q(x: Any) -> dict[str, Any] | None:
    return None if x is None else {"q": np.asarray(x, dtype=float)}


def _q_compare(args: Mapping[str, Any], expected: dict, got: Any, options: Mapping[str, Any]) -> Verdict:
    from rlcourse.envs import GridWorld

    env = GridWorld()
    return action_values_close(
        expected["q"],
        got,
        atol=1e-9 * magnitude(expected["q"]),
        states=env.state_labels if expected["q"].shape[0] == 11 else None,
        actions=env.action_labels if expected["q"].shape[1] == 4 else None,
    )


def _args(n: int, seed: int, alpha: float, gamma: float, passes: int) -> dict[str, Any]:
    return {
        "transitions": make("chapter_transitions", n=n, seed=seed),
        "n_states": 11,
        "n_actions": 4,
        "alpha": alpha,
        "gamma": gamma,
        "n_passes": passes,
    }


Q_REPLAY = Question(
    id="ch4.q_replay",
    title="Q-learning on a fixed batch of transitions",
    function="q_replay",
    returns=("q",),
    expected=lambda **kw: _q(_replay(**kw)),
    compare=_q_compare,
    cases=(
        Case(
            "two transitions by hand, alpha 0.5, gamma 0.9",
            {
                "transitions": [[0, 0, -0.04, 4, 0], [4, 0, -0.04, 7, 0]],
                "n_states": 11,
                "n_actions": 4,
                "alpha": 0.5,
                "gamma": 0.9,
                "n_passes": 2,
            },
        ),
        Case("300 transitions of random actions, once, alpha 0.1, gamma 0.9", _args(300, 1, 0.1, 0.9, 1)),
        Case("2000 transitions of random actions, 10 passes, alpha 0.1, gamma 0.9", _args(2000, 2, 0.1, 0.9, 10)),
    ),
    reference=(
        "rlcourse.td.td_update",
        "rlcourse.control.q_learning",
        "rlcourse.control.sarsa",
        "rlcourse.control.run_seeds",
    ),
    mistakes=(
        Mistake(
            "terminal states bootstrapped",
            "A transition with terminated = 1 ended the episode: its target is r alone, no gamma * max Q(s', .).",
            lambda **kw: _q(_replay(**kw, bootstrap_terminal=True)),
        ),
        Mistake(
            "step size and discount swapped",
            "alpha is the step size and gamma the discount: Q(s, a) <- Q(s, a) + alpha (r + gamma max_a' "
            "Q(s', a') - Q(s, a)), the same as (1 - alpha) Q(s, a) + alpha (r + gamma max_a' Q(s', a')).",
            lambda **kw: _q(_replay(**kw, swap=True)) if 0 < kw["gamma"] <= 1 and kw["alpha"] != kw["gamma"] else None,
        ),
        Mistake(
            "mean instead of max",
            "Q-learning's target takes the BEST next action, max_a' Q(s', a'), whatever the data did next; "
            "the mean over actions is the target of an agent that acts at random.",
            lambda **kw: _q(_replay(**kw, mean=True)),
        ),
        Mistake(
            "discount ignored",
            "The next state's value is discounted: r + gamma max_a' Q(s', a').",
            lambda **kw: _q(_replay(**kw, discount=1.0)) if kw["gamma"] < 1 else None,
        ),
    ),
)


# ----------------------------------------------------------------------
# Exercise 4.3: how fast a constant step forgets
# ----------------------------------------------------------------------

FORGETTING = number_question(
    "ch4.forgetting",
    "How fast a constant step forgets",
    "answer_4_3",
    float(math.ceil(math.log(0.01) / math.log(0.95))),
    atol=0.5,
    mistakes=[
        (20.0, "1/alpha = 20 updates is the time constant, after which (1 - alpha)^n is about 1/e = 0.37, not 0.01."),
        (89.0, "After 89 updates (1 - 0.05)^89 is still a little above 0.01: round up."),
        (100.0, "Solve (1 - alpha)^n <= 0.01 for the smallest whole n: n >= log(0.01) / log(0.95)."),
    ],
)

QUESTIONS = (PROBABILITIES, Q_REPLAY, FORGETTING)
register(*QUESTIONS)
