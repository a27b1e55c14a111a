"""Chapter 11, "Case study: learning to walk": the questions of its exercises.

===========================  =================================================  =========================================
question                     the reader writes                                  expected answer from
===========================  =================================================  =========================================
``ch11.potential_shaping``   ``potential_shaping(potentials, gamma)`` -> ``F``   :math:`F_t = \\gamma \\Phi_{t+1} - \\Phi_t`
                                                                                (Ng, Harada and Russell, 1999)
``ch11.q_recursion``         ``q_recursion(next_state, reward, gamma,             sweeps of the paper's equation (10),
                             n_sweeps)`` -> ``q``                                :math:`Q(s, a) = r(s, a) + \\gamma \\max_{a'} Q(\\delta(s, a), a')`
``ch11.random_choices``      ``answer_11_3``, a number                          :math:`\\sum_k 501 \\cdot 0.01 \\cdot 0.99^k`
===========================  =================================================  =========================================

The walker project of the homework asks for the kinematics, the base change
and the rewards; these exercises are about the parts of the chapter it does
not ask for.  Both function questions are exact computations, compared within
``1e-9`` relative to the size of the answer.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from rlcourse.grading._cases import pick_part
from rlcourse.grading.chapters import number_question
from rlcourse.grading.compare import Verdict, action_values_close, close_to, magnitude
from rlcourse.grading.questions import FACTORIES, Case, Mistake, Question, make, make_parts, register

__all__ = ["QUESTIONS"]


def _random(part: str, seed: int, n: int = 20, S: int = 6, A: int = 3) -> np.ndarray:
    """Random ``"potentials"`` (length ``n + 1``), or a deterministic model's ``"next_state"``/``"reward"``."""
    rng = np.random.default_rng(seed)
    parts = {
        "potentials": rng.normal(0.0, 10.0, size=n + 1),
        "next_state": rng.integers(S, size=(S, A)),
        "reward": rng.normal(size=(S, A)),
    }
    return pick_part(parts, part)


FACTORIES["chapter11_random"] = _random


# ----------------------------------------------------------------------
# Exercise 11.1: potential-based shaping
# ----------------------------------------------------------------------


def _shaping(potentials, gamma, *, form: str = "ng") -> dict[str, Any]:
    phi = np.asarray(potentials, dtype=float)
    F = {
        "ng": gamma * phi[1:] - phi[:-1],
        "undiscounted": phi[1:] - phi[:-1],
        "reversed": phi[:-1] - gamma * phi[1:],
        "gamma_on_now": phi[1:] - gamma * phi[:-1],
    }[form]
    return {"F": F}


POTENTIAL_SHAPING = Question(
    id="ch11.potential_shaping",
    title="Potential-based shaping along a trajectory",
    function="potential_shaping",
    returns=("F",),
    expected=lambda potentials, gamma: _shaping(potentials, gamma),
    compare=close_to("F"),
    cases=(
        Case("four states, gamma 0.9", {"potentials": [0.0, 1.0, 3.0, 2.0], "gamma": 0.9}),
        Case(
            "a shaking leg: the potential goes up and down, gamma 0.99",
            {"potentials": [70.0, 71.0, 70.0, 71.0, 70.0, 71.0], "gamma": 0.99},
        ),
        Case(
            "21 random potentials, gamma 0.5",
            {"potentials": make("chapter11_random", part="potentials", seed=1), "gamma": 0.5},
        ),
    ),
    mistakes=(
        Mistake(
            "no discount",
            "Ng, Harada and Russell's shaping reward is F = gamma * Phi(s') - Phi(s): the next state's "
            "potential is discounted like any later reward (with gamma = 1 the two agree).",
            lambda potentials, gamma: _shaping(potentials, gamma, form="undiscounted") if gamma < 1 else None,
        ),
        Mistake(
            "the sign reversed",
            "F rewards moving to higher potential: gamma * Phi(s_{t+1}) - Phi(s_t), not its negative.",
            lambda potentials, gamma: _shaping(potentials, gamma, form="reversed"),
        ),
        Mistake(
            "the discount on the wrong potential",
            "The discount belongs to the NEXT state's potential, gamma * Phi(s_{t+1}) - Phi(s_t); then the "
            "discounted sum telescopes to gamma^T Phi(s_T) - Phi(s_0).",
            lambda potentials, gamma: _shaping(potentials, gamma, form="gamma_on_now") if gamma < 1 else None,
        ),
    ),
)


# ----------------------------------------------------------------------
# Exercise 11.2: the deterministic recursion (10)
# ----------------------------------------------------------------------


def _recursion(
    next_state, reward, gamma, n_sweeps, *, in_place: bool = False, best: str = "max", extra: int = 0
) -> dict[str, Any] | None:
    delta = np.asarray(next_state, dtype=int)
    r = np.asarray(reward, dtype=float)
    n = int(n_sweeps) + extra
    if n < 0:
        return None
    q = np.zeros_like(r)
    pick = np.max if best == "max" else np.min
    for _ in range(n):
        if in_place:
            for s in range(r.shape[0]):
                for a in range(r.shape[1]):
                    q[s, a] = r[s, a] + gamma * pick(q[delta[s, a]])
        else:
            q = r + gamma * pick(q[delta], axis=2)
    return {"q": q}


def _q_compare(args: Mapping[str, Any], expected: dict, got: Any, options: Mapping[str, Any]) -> Verdict:
    return action_values_close(expected["q"], got, atol=1e-9 * magnitude(expected["q"]), name="q")


Q_RECURSION = Question(
    id="ch11.q_recursion",
    title="Sweeps of the paper's recursion (10)",
    function="q_recursion",
    returns=("q",),
    expected=lambda next_state, reward, gamma, n_sweeps: _recursion(next_state, reward, gamma, n_sweeps),
    compare=_q_compare,
    cases=(
        Case(
            "two states, two actions, gamma 0.5, 3 sweeps",
            {"next_state": [[0, 1], [1, 0]], "reward": [[0.0, 1.0], [2.0, 0.0]], "gamma": 0.5, "n_sweeps": 3},
        ),
        Case(
            "6 states, 3 actions, a random deterministic model, gamma 0.9, 10 sweeps",
            {
                **make_parts("chapter11_random", ("next_state", "reward"), seed=2),
                "gamma": 0.9,
                "n_sweeps": 10,
            },
        ),
        Case(
            "8 states, 4 actions, gamma 0.99, 50 sweeps",
            {
                **make_parts("chapter11_random", ("next_state", "reward"), seed=3, S=8, A=4),
                "gamma": 0.99,
                "n_sweeps": 50,
            },
        ),
    ),
    reference=("rlcourse.dp.value_iteration", "rlcourse.dp.bellman_backup"),
    forbidden=("rlcourse.dp.policy_iteration", "rlcourse.td.td_update"),
    mistakes=(
        Mistake(
            "in-place sweeps",
            "Each sweep computes every new Q(s, a) from the previous sweep's table: "
            "q = reward + gamma * q[next_state].max(axis=2). Overwriting entries one by one lets later "
            "entries use values that already look further ahead.",
            lambda **a: _recursion(**a, in_place=True),
        ),
        Mistake(
            "one sweep too many",
            "Start from Q = 0 and apply the recursion n_sweeps times (Q after 0 sweeps is 0).",
            lambda **a: _recursion(**a, extra=1),
        ),
        Mistake(
            "one sweep too few",
            "Start from Q = 0 and apply the recursion n_sweeps times (Q after 0 sweeps is 0).",
            lambda **a: _recursion(**a, extra=-1),
        ),
        Mistake(
            "min instead of max",
            "The paper maximises rewards: the best next action is the max over a' of Q(delta(s, a), a').",
            lambda **a: _recursion(**a, best="min"),
        ),
    ),
)


# ----------------------------------------------------------------------
# Exercise 11.3: ten times the exploration
# ----------------------------------------------------------------------


def _expected_choices(epsilon0: float = 0.01) -> float:
    return float(sum(501 * epsilon0 * 0.99**k for k in range(600)))


RANDOM_CHOICES = number_question(
    "ch11.random_choices",
    "Random choices with ten times the paper's exploration",
    "answer_11_3",
    _expected_choices(),
    atol=0.5,
    mistakes=[
        (_expected_choices(0.001), "That is the paper's epsilon = 0.001; the question starts from 0.01."),
        (
            600 * 501 * 0.01,
            "Epsilon is multiplied by 0.99 after every episode: sum 501 * 0.01 * 0.99^k over the episodes k = 0..599.",
        ),
        (501 * 0.01, "That is the first episode only; add up all 600 episodes, each with its own epsilon."),
    ],
)


QUESTIONS = (POTENTIAL_SHAPING, Q_RECURSION, RANDOM_CHOICES)
register(*QUESTIONS)
