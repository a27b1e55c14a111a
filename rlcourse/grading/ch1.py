"""Chapter 1, "Markov decision processes and dynamic programming": the questions of its exercises.

=========================  =============================================  ==============================================
question                   the reader writes                              expected answer from
=========================  =============================================  ==============================================
``ch1.finite_horizon``     ``finite_horizon_values(mdp, policy,           ``n_steps`` sweeps of
                           n_steps)`` -> ``v``                            :func:`rlcourse.dp.policy_chain`'s chain
``ch1.cost_to_go``         ``cost_to_go(P, g, alpha, mu, terminal)``      :func:`rlcourse.dp.policy_evaluation_exact` of
                           -> ``J``                                       :meth:`rlcourse.mdp.TabularMDP.from_costs`
``ch1.backup_by_hand``     ``answer_1_3``, a number                       two sweeps of :func:`rlcourse.dp.bellman_backup`
=========================  =============================================  ==============================================

Both function questions are exact computations (a fixed number of sweeps, a
linear solve), compared within ``1e-9`` relative to the size of the answer.
See :mod:`rlcourse.grading.chapters` for why each chapter has its own module.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from rlcourse import dp
from rlcourse.grading._cases import pick_part
from rlcourse.grading.chapters import number_question
from rlcourse.grading.compare import Verdict, magnitude, values_close
from rlcourse.grading.questions import FACTORIES, Case, Mistake, Question, make, make_parts, register
from rlcourse.mdp import TabularMDP

__all__ = ["QUESTIONS"]

_EVALUATORS = (
    "rlcourse.dp.policy_evaluation",
    "rlcourse.dp.policy_evaluation_exact",
    "rlcourse.dp.policy_evaluation_iterative",
    "rlcourse.dp.value_iteration",
    "rlcourse.dp.policy_iteration",
    "rlcourse.dp.modified_policy_iteration",
)


def _values(v: Any, mdp_or_labels: Any = None) -> dict[str, Any] | None:
    if v is None:
        return None
    labels = getattr(mdp_or_labels, "state_labels", mdp_or_labels)
    return {"v": np.asarray(v, dtype=float), "states": labels}


def _compare(args: Mapping[str, Any], expected: dict, got: Any, options: Mapping[str, Any]) -> Verdict:
    name = options.get("name", "v")
    return values_close(expected["v"], got, atol=1e-9 * magnitude(expected["v"]), name=name, labels=expected["states"])


# ----------------------------------------------------------------------
# Exercise 1.1: n steps of a policy
# ----------------------------------------------------------------------


def _sweeps(
    mdp: TabularMDP, policy: Any, n: int, *, terminal: bool = True, gamma: float | None = None, in_place: bool = False
) -> np.ndarray:
    """``n`` sweeps of ``v <- r_pi + gamma P_pi v`` from zero (variants for the known mistakes)."""
    P_pi, r_pi = dp.policy_chain(mdp, policy)
    P_pi = np.asarray(P_pi.toarray() if hasattr(P_pi, "toarray") else P_pi, dtype=float)
    if not terminal:  # the terminal rows as the full model has them, instead of zero
        S = mdp.n_states
        P = np.asarray(mdp.P, dtype=float).reshape(S, mdp.n_actions, S)
        P_pi = P[np.arange(S), np.asarray(policy, dtype=int)]
    g = mdp.gamma if gamma is None else gamma
    v = np.zeros(mdp.n_states)
    for _ in range(max(n, 0)):
        if in_place:
            for s in range(mdp.n_states):
                v[s] = r_pi[s] + g * (P_pi[s] * v).sum()
        else:
            v = r_pi + g * (P_pi * v).sum(axis=1)
    return v


def _optimal_sweeps(mdp: TabularMDP, policy: Any, n_steps: int) -> np.ndarray:
    v = np.zeros(mdp.n_states)
    for _ in range(n_steps):
        v = dp.bellman_backup(mdp, v).max(axis=1)
    return v


FINITE_HORIZON = Question(
    id="ch1.finite_horizon",
    title="What a policy collects in its first n steps",
    function="finite_horizon_values",
    returns=("v",),
    expected=lambda mdp, policy, n_steps: _values(_sweeps(mdp, policy, n_steps), mdp),
    compare=_compare,
    cases=(
        Case(
            "two-state MDP, gamma 0.9, policy (move, stay), 3 steps",
            {"mdp": make("two_state", gamma=0.9), "policy": [1, 0], "n_steps": 3},
        ),
        Case(
            "4x3 world, gamma 0.9, a random policy, 6 steps",
            {
                "mdp": make("russell_norvig_4x3", gamma=0.9),
                "policy": make("random_policy", S=11, A=4, seed=5),
                "n_steps": 6,
            },
        ),
        Case(
            "FrozenLake 4x4, gamma 1, the optimal policy, 100 steps",
            {
                "mdp": make("chapter_gym_mdp", env_id="FrozenLake-v1", gamma=1.0, map_name="4x4"),
                "policy": make("chapter_optimal_policy", env_id="FrozenLake-v1", gamma=1.0, map_name="4x4"),
                "n_steps": 100,
            },
        ),
    ),
    reference=_EVALUATORS,
    mistakes=(
        Mistake(
            "one sweep too many",
            "v_0 = 0 is what 0 steps collect, and each sweep adds one step: n_steps sweeps from zero, not n_steps + 1.",
            lambda mdp, policy, n_steps: _values(_sweeps(mdp, policy, n_steps + 1), mdp),
        ),
        Mistake(
            "one sweep too few",
            "v_0 = 0 is what 0 steps collect, and each sweep adds one step: n_steps sweeps from zero, not n_steps - 1.",
            lambda mdp, policy, n_steps: _values(_sweeps(mdp, policy, n_steps - 1), mdp),
        ),
        Mistake(
            "in-place sweeps",
            "Each sweep must compute the new values of all states from the previous sweep's "
            "(v = r_pi + gamma * P_pi @ v). Overwriting v[s] one state at a time lets later states use "
            "values that already look one step further ahead (that is Gauss-Seidel, a fine way to reach "
            "the limit, but not the n-step values).",
            lambda mdp, policy, n_steps: _values(_sweeps(mdp, policy, n_steps, in_place=True), mdp),
        ),
        Mistake(
            "terminal states bootstrapped",
            "A terminal state pays its reward once and the process stops: its row of P_pi must be zero "
            "(use mdp.P_cont, or rlcourse.dp.policy_chain), or the exit's reward is collected again at "
            "every later step.",
            lambda mdp, policy, n_steps: (
                _values(_sweeps(mdp, policy, n_steps, terminal=False), mdp) if mdp.terminal.any() else None
            ),
        ),
        Mistake(
            "max over actions",
            "These are the values of the given policy: use the action policy[s] in every state. Taking "
            "the best action in each sweep gives the optimal n-step values (value iteration) instead.",
            lambda mdp, policy, n_steps: _values(_optimal_sweeps(mdp, policy, n_steps), mdp),
        ),
        Mistake(
            "discount ignored",
            "Each later step counts gamma times less: v_{k+1} = r_pi + gamma * P_pi v_k.",
            lambda mdp, policy, n_steps: (
                _values(_sweeps(mdp, policy, n_steps, gamma=1.0), mdp) if mdp.gamma < 1 else None
            ),
        ),
    ),
)


# ----------------------------------------------------------------------
# Exercise 1.2: the cost lecture's Algorithm II for a stochastic policy
# ----------------------------------------------------------------------


def _cost_model(part: str, world: str, seed: int = 0) -> np.ndarray:
    """One part (``"P"``, ``"g"`` or ``"terminal"``) of a problem in the cost notation (``g = -R``)."""
    from rlcourse.examples import random_mdp, russell_norvig_4x3

    mdp = russell_norvig_4x3() if world == "4x3" else random_mdp(S=5, A=3, rng=seed, gamma=0.5)
    parts = {
        "P": np.array(mdp.P, dtype=float),
        "g": -np.array(mdp.R, dtype=float),
        "terminal": np.array(mdp.terminal, dtype=bool),
    }
    return pick_part(parts, part)


FACTORIES["chapter_cost_model"] = _cost_model


def _cost_to_go(
    P,
    g,
    alpha,
    mu,
    terminal,
    *,
    transpose: bool = False,
    discount: float | None = None,
    bootstrap_terminal: bool = False,
) -> np.ndarray | None:
    """``J`` solving ``(I - alpha A) J = g_bar`` (variants for the known mistakes), None if singular."""
    P, g, mu = (np.asarray(x, dtype=float) for x in (P, g, mu))
    terminal = np.asarray(terminal, dtype=bool)
    A = np.einsum("xu,xuy->xy", mu, P)
    if not bootstrap_terminal:
        A[terminal] = 0.0
    g_bar = (mu * g).sum(axis=1)
    M = np.eye(len(g_bar)) - (alpha if discount is None else discount) * A
    if np.linalg.cond(M) > 1e12:
        return None
    return np.linalg.solve(M.T if transpose else M, g_bar)


def _cost_expected(P, g, alpha, mu, terminal) -> dict[str, Any]:
    mdp = TabularMDP.from_costs(P, g, alpha=alpha, terminal=terminal)
    return {"v": -dp.policy_evaluation_exact(mdp, mu), "states": None}


def _labelled(J):
    return None if J is None else {"v": J, "states": None}


def _neg(J):
    return None if J is None else -J


COST_TO_GO = Question(
    id="ch1.cost_to_go",
    title="Righetti's Algorithm II for a stochastic policy",
    function="cost_to_go",
    returns=("J",),
    expected=_cost_expected,
    compare=lambda args, expected, got, options: _compare(args, expected, got, {"name": "J"}),
    cases=(
        Case(
            "4x3 world in costs (g = 0.04 a step), alpha 0.9, actions uniformly at random",
            {
                **make_parts("chapter_cost_model", ("P", "g"), world="4x3"),
                "alpha": 0.9,
                "mu": [[0.25] * 4] * 11,
                "terminal": make("chapter_cost_model", part="terminal", world="4x3"),
            },
        ),
        Case(
            "4x3 world in costs, alpha 1, actions uniformly at random",
            {
                **make_parts("chapter_cost_model", ("P", "g"), world="4x3"),
                "alpha": 1.0,
                "mu": [[0.25] * 4] * 11,
                "terminal": make("chapter_cost_model", part="terminal", world="4x3"),
            },
        ),
        Case(
            "random MDP (5 states, 3 actions, no terminal state), alpha 0.8, a random stochastic policy",
            {
                **make_parts("chapter_cost_model", ("P", "g"), world="random", seed=3),
                "alpha": 0.8,
                "mu": make("chapter_stochastic_policy", S=5, A=3, seed=4),
                "terminal": make("chapter_cost_model", part="terminal", world="random", seed=3),
            },
        ),
    ),
    reference=_EVALUATORS + ("rlcourse.dp.policy_chain",),
    mistakes=(
        Mistake(
            "reward sign",
            "J is a cost-to-go: it solves (I - alpha A) J = g_bar with the costs g as given (positive for "
            "a price paid). Your answer is -J, the reward-form value v of the package.",
            lambda P, g, alpha, mu, terminal: _labelled(_neg(_cost_to_go(P, g, alpha, mu, terminal))),
        ),
        Mistake(
            "discount ignored",
            "In the cost notation alpha is the DISCOUNT: J = g_bar + alpha A J, so solve "
            "(I - alpha A) J = g_bar (it is the step size only in the other lecture's letters).",
            lambda P, g, alpha, mu, terminal: (
                _labelled(_cost_to_go(P, g, alpha, mu, terminal, discount=1.0)) if alpha < 1 else None
            ),
        ),
        Mistake(
            "terminal states bootstrapped",
            "Nothing is paid after an exit: the rows of A of the terminal states must be zero, so that "
            "J(x) = g_bar(x) there.",
            lambda P, g, alpha, mu, terminal: (
                _labelled(_cost_to_go(P, g, alpha, mu, terminal, bootstrap_terminal=True)) if np.any(terminal) else None
            ),
        ),
        Mistake(
            "system transposed",
            "Row x of A is the distribution of the next state from x, A[x, x'] = sum_u mu[x, u] P[x, u, x'] "
            "(np.einsum('xu,xuy->xy', mu, P)); solve (I - alpha A) J = g_bar, not its transpose.",
            lambda P, g, alpha, mu, terminal: _labelled(_cost_to_go(P, g, alpha, mu, terminal, transpose=True)),
        ),
    ),
)


# ----------------------------------------------------------------------
# Exercise 1.3: two sweeps of value iteration by hand
# ----------------------------------------------------------------------


def _two_sweeps_at_33() -> float:
    from rlcourse.examples import russell_norvig_4x3

    mdp = russell_norvig_4x3()
    v = np.zeros(mdp.n_states)
    for _ in range(2):
        v = dp.bellman_backup(mdp, v).max(axis=1)
    return float(v[mdp.state_index((3, 3))])


BACKUP_BY_HAND = number_question(
    "ch1.backup_by_hand",
    "Two sweeps of value iteration, by hand",
    "answer_1_3",
    _two_sweeps_at_33(),
    atol=5e-4,
    mistakes=[
        (0.792, "(3,3) pays its living reward R(s) = -0.04 in every sweep, also in the second."),
        (
            0.76,
            "The move to the right succeeds with probability 0.8 only; the slips (0.1 each) reach cells "
            "whose value after one sweep is v_1 = -0.04, and they count too.",
        ),
        (0.96, "The moves are noisy: 'right' from (3,3) reaches (4,3) with probability 0.8, not 1."),
        (-0.048, "After one sweep the exit (4,3) is worth v_1(4,3) = +1 (its reward, with no future), not 0."),
    ],
)


QUESTIONS = (FINITE_HORIZON, COST_TO_GO, BACKUP_BY_HAND)
register(*QUESTIONS)
