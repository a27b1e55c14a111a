"""HW2 "MDP": the graded questions of ``exercises/source/hw2_mdp.ipynb``.

=========================  ======================================  =====================================
question                   the student writes                      expected answer from
=========================  ======================================  =====================================
``hw2.transition_model``   ``transition_model(reward, noise)``     :func:`rlcourse.examples.russell_norvig_4x3`
                           -> ``(P, r_s)`` of the 4x3 world
``hw2.bellman_backup``     ``bellman_backup(mdp, v)`` -> ``q``     :func:`rlcourse.dp.bellman_backup`
``hw2.notation``           ``answer_notation``, a letter           (multiple choice: the sign of ``J``)
``hw2.value_iteration``    ``value_iteration(mdp, tol)``           :func:`rlcourse.dp.policy_iteration`
                           -> ``(v, policy)``                      (exact ``v*``; see below)
``hw2.policy_evaluation``  ``policy_evaluation(mdp, policy)``      :func:`rlcourse.dp.policy_evaluation_exact`
                           -> ``v``
``hw2.policy_iteration``   ``policy_iteration(mdp)``               :func:`rlcourse.dp.policy_iteration`
                           -> ``(v, policy)``
=========================  ======================================  =====================================

Tolerances.  Value iteration stopped by the rule
``||v_{k+1} - v_k|| <= tol (1 - gamma) / gamma`` is within ``tol`` of
``v*`` (the contraction argument of :func:`rlcourse.dp.value_iteration`),
so the student's values must be within ``tol`` of the exact ``v*``; the
exact values come from policy iteration (linear solves) rather than from
value iteration with a smaller tolerance, which could not reach ``1e-12``
in floating point for ``gamma`` close to 1.  Values within ``tol`` give
action values within ``gamma * tol``, so a greedy action is optimal within
``2 * gamma * tol``: that is the tolerance for ties.  With ``gamma = 1``
nothing is guaranteed, and the cases give their tolerance explicitly.
Policy evaluation and policy iteration solve linear systems, exact up to
rounding (``1e-8`` relative).

The hidden cases are in the source notebook, not here; so is the answer of the multiple-choice
question (a hidden case's ``options={"answer": ...}``).
"""

from __future__ import annotations

import dataclasses
import itertools
from collections.abc import Mapping
from typing import Any

import numpy as np

from rlcourse import dp
from rlcourse.examples import russell_norvig_4x3
from rlcourse.grading.compare import (
    Mismatch,
    Verdict,
    action_values_close,
    as_array,
    label,
    magnitude,
    num,
    policy_up_to_ties,
    unpack,
    values_close,
)
from rlcourse.grading.questions import Case, Mistake, Question, choice_question, make, register
from rlcourse.mdp import TabularMDP

__all__ = ["QUESTIONS"]

#: Every DP solver of the package: none may be called by an answer that re-implements one of them.
_SOLVERS = (
    "rlcourse.dp.value_iteration",
    "rlcourse.dp.policy_iteration",
    "rlcourse.dp.modified_policy_iteration",
    "rlcourse.dp_large.value_iteration",
    "rlcourse.dp_large.modified_policy_iteration",
)
_EVALUATORS = (
    "rlcourse.dp.policy_evaluation",
    "rlcourse.dp.policy_evaluation_exact",
    "rlcourse.dp.policy_evaluation_iterative",
    "rlcourse.dp_large.solve_chain",
)


def _join(*verdicts: Verdict) -> Verdict:
    failed = [v.message for v in verdicts if not v.passed]
    return Verdict(not failed, "\n".join(failed))


# ----------------------------------------------------------------------
# Q1: the 4x3 world as an MDP
# ----------------------------------------------------------------------


def _model(mdp: TabularMDP, P: np.ndarray | None = None, r_s: np.ndarray | None = None) -> dict[str, Any]:
    return {
        "P": np.array(mdp.P if P is None else P, dtype=float),
        "r_s": np.array(mdp.R[:, 0] if r_s is None else r_s, dtype=float),
        "terminal": np.array(mdp.terminal),
        "states": mdp.state_labels,
        "actions": mdp.action_labels,
    }


def _model_expected(reward: float, noise: float) -> dict[str, Any]:
    return _model(russell_norvig_4x3(reward=reward, noise=noise))


def _row(P_row: np.ndarray, states: tuple) -> str:
    entries = [f"{label(states, t)}: {num(P_row[t])}" for t in np.flatnonzero(np.abs(P_row) > 1e-12)]
    return "{" + ", ".join(entries) + "}"


def _model_compare(args: Mapping[str, Any], expected: dict, got: Any, options: Mapping[str, Any]) -> Verdict:
    P_exp, r_exp = expected["P"], expected["r_s"]
    states, actions = expected["states"], expected["actions"]
    try:
        P, r_s = unpack(got, ("P", "r_s"))
        P = as_array(P, "P", P_exp.shape)
        r_s = as_array(r_s, "r_s", r_exp.shape)
    except Mismatch as err:
        return Verdict(False, str(err))
    messages = []
    live = ~expected["terminal"]
    wrong = (np.abs(P - P_exp) > 1e-9).any(axis=2) & live[:, None]  # terminal rows are never used
    if wrong.any():
        s, a = np.argwhere(wrong)[0]
        messages.append(
            f"P is wrong in {int(wrong.sum())} of {int(live.sum()) * P.shape[1]} rows P[s, a] of the "
            f"non-terminal states; first, P[s={label(states, s)}, a={label(actions, a)}]:\n"
            f"  expected {_row(P_exp[s, a], states)}\n  got      {_row(P[s, a], states)}"
        )
    verdict = values_close(r_exp, r_s, atol=1e-9, name="r_s", labels=states)
    if not verdict.passed:
        messages.append(verdict.message)
    return Verdict(not messages, "\n".join(messages))


def _slip_one_side(reward: float, noise: float) -> dict[str, Any]:
    """The 4x3 model with all the slip probability on the left of the intended move."""
    mdp = russell_norvig_4x3(reward=reward, noise=noise)
    states, actions = mdp.state_labels, mdp.action_labels
    index = {c: i for i, c in enumerate(states)}
    moves = {"up": (0, 1), "right": (1, 0), "down": (0, -1), "left": (-1, 0)}
    P = np.array(mdp.P)
    for s, (col, row) in enumerate(states):
        if mdp.terminal[s]:
            continue
        for a, name in enumerate(actions):
            P[s, a] = 0.0
            for direction, p in ((name, 1 - noise), (actions[(a - 1) % 4], noise)):
                dx, dy = moves[direction]
                P[s, a, index.get((col + dx, row + dy), s)] += p
    return _model(mdp, P=P)


def _bumps_lost(reward: float, noise: float) -> dict[str, Any]:
    mdp = russell_norvig_4x3(reward=reward, noise=noise)
    P = np.array(mdp.P)
    for s in np.flatnonzero(~mdp.terminal):
        P[s, :, s] = 0.0  # a non-terminal state loops to itself only by bumping into a wall
    return _model(mdp, P=P)


def _axes_swapped(reward: float, noise: float) -> dict[str, Any]:
    mdp = russell_norvig_4x3(reward=reward, noise=noise)
    return _model(mdp, P=np.transpose(mdp.P, (2, 1, 0)))


def _actions_permuted(order: tuple[int, ...]):
    def expected(reward: float, noise: float) -> dict[str, Any]:
        mdp = russell_norvig_4x3(reward=reward, noise=noise)
        return _model(mdp, P=np.asarray(mdp.P)[:, list(order), :])

    return expected


def _cost_sign(reward: float, noise: float) -> dict[str, Any]:
    mdp = russell_norvig_4x3(reward=reward, noise=noise)
    r_s = np.where(mdp.terminal, mdp.R[:, 0], -mdp.R[:, 0])
    return _model(mdp, r_s=r_s)


def _terminal_rewards_zero(reward: float, noise: float) -> dict[str, Any]:
    mdp = russell_norvig_4x3(reward=reward, noise=noise)
    return _model(mdp, r_s=np.where(mdp.terminal, 0.0, mdp.R[:, 0]))


TRANSITION_MODEL = Question(
    id="hw2.transition_model",
    title="The 4x3 world as an MDP",
    function="transition_model",
    returns=("P", "r_s"),
    expected=_model_expected,
    compare=_model_compare,
    cases=(
        Case("the slides' world: reward -0.04, noise 0.2", {"reward": -0.04, "noise": 0.2}, points=2),
        Case("no noise: reward -0.04, noise 0", {"reward": -0.04, "noise": 0.0}, points=1),
    ),
    reference=("rlcourse.examples.russell_norvig_4x3",),
    forbidden=(
        "rlcourse.examples.grid_world",
        "rlcourse._grid.grid_model",
        "rlcourse._grid.noisy_transitions",
        "rlcourse.mdp.TabularMDP.from_gymnasium",
    ),
    mistakes=(
        Mistake(
            "bumps lost",
            "Moving into the outer wall or into the blocked cell (2,2) leaves the agent where it is: "
            "that probability belongs to P[s, a, s]. Every row P[s, a] must sum to 1.",
            _bumps_lost,
        ),
        Mistake(
            "slip to one side",
            "The slip probability is split equally between the two directions at right angles to the "
            "intended move: noise / 2 each (0.1 and 0.1 when noise = 0.2).",
            _slip_one_side,
        ),
        Mistake(
            "axes swapped",
            "The axis order is P[s, a, s']: the next state is the LAST axis, so that each P[s, a] is a "
            "probability distribution over next states.",
            _axes_swapped,
        ),
        *(
            Mistake(
                f"actions in the order {order}",
                "The actions must be in the order of ACTIONS = ('up', 'right', 'down', 'left'): "
                "P[:, 0] is 'up', P[:, 1] is 'right', and so on.",
                _actions_permuted(order),
            )
            for order in itertools.permutations(range(4))
            if order != (0, 1, 2, 3)
        ),
        Mistake(
            "cost instead of reward",
            "r_s holds the reward R(s) of Tseng's notation: the living reward is `reward` (-0.04), not "
            "the cost g = +0.04 of Righetti's notation.",
            _cost_sign,
        ),
        Mistake(
            "terminal rewards missing",
            "The terminal states pay their own reward once: R(4,3) = +1 and R(4,2) = -1.",
            _terminal_rewards_zero,
        ),
    ),
)


# ----------------------------------------------------------------------
# Q2: the Bellman backup
# ----------------------------------------------------------------------


def _q(mdp: TabularMDP, q: np.ndarray) -> dict[str, Any]:
    return {"q": np.asarray(q, dtype=float), "states": mdp.state_labels, "actions": mdp.action_labels}


def _backup_compare(args: Mapping[str, Any], expected: dict, got: Any, options: Mapping[str, Any]) -> Verdict:
    q_exp = expected["q"]
    if q_exp.ndim == 1:  # the "returned v instead of q" mistake
        return values_close(q_exp, got, atol=1e-9 * magnitude(q_exp), name="q")
    return action_values_close(
        q_exp, got, atol=1e-9 * magnitude(q_exp), states=expected["states"], actions=expected["actions"]
    )


def _dense(P: Any) -> np.ndarray:
    return np.asarray(P.toarray() if hasattr(P, "toarray") else P, dtype=float)


def _p_cont(mdp: TabularMDP) -> np.ndarray:
    """The continuation array in the dense (S, A, S) form."""
    P = _dense(mdp.P_cont)
    if P.ndim == 2:  # sparse form without terminal rows: rebuild the dense array
        full = _dense(mdp.P).reshape(mdp.n_states, mdp.n_actions, mdp.n_states).copy()
        full[mdp.terminal] = 0.0
        return full
    return P


BELLMAN_BACKUP = Question(
    id="hw2.bellman_backup",
    title="The Bellman backup",
    function="bellman_backup",
    returns=("q",),
    expected=lambda mdp, v: _q(mdp, dp.bellman_backup(mdp, v)),
    compare=_backup_compare,
    cases=(
        Case("two-state MDP, gamma 0.9, v = (0, 10)", {"mdp": make("two_state", gamma=0.9), "v": [0.0, 10.0]}),
        Case(
            "4x3 world, gamma 0.9, random values",
            {"mdp": make("russell_norvig_4x3", gamma=0.9), "v": make("random_values", S=11, seed=1)},
        ),
        Case(
            "random MDP (5 states, 3 actions), gamma 0.8, random values",
            {"mdp": make("random_mdp", S=5, A=3, rng=2, gamma=0.8), "v": make("random_values", S=5, seed=3)},
        ),
    ),
    reference=("rlcourse.dp.bellman_backup",),
    forbidden=_SOLVERS,
    mistakes=(
        Mistake(
            "discount ignored",
            "The future is discounted: q(s, a) = R(s, a) + gamma * sum_s' P(s'|s, a) v(s'). "
            "(In the cost lecture the discount is called alpha.)",
            lambda mdp, v: _q(mdp, mdp.R + _p_cont(mdp) @ v),
        ),
        Mistake(
            "terminal states bootstrapped",
            "A terminal state pays its reward and then the process stops: q(s, a) = R(s, a) there, "
            "with no gamma * v(s') term. Use mdp.terminal (or mdp.P_cont, whose terminal rows are zero).",
            lambda mdp, v: _q(mdp, mdp.R + mdp.gamma * _dense(mdp.P).reshape(mdp.n_states, mdp.n_actions, -1) @ v),
        ),
        Mistake(
            "reward discounted too",
            "Only the future is discounted: the reward R(s, a) of this step is collected now, "
            "q = R + gamma * P v, not gamma * (R + P v).",
            lambda mdp, v: _q(mdp, mdp.gamma * (mdp.R + _p_cont(mdp) @ v)),
        ),
        Mistake(
            "sum over the wrong state axis",
            "The sum runs over the NEXT state s', the last axis of P[s, a, s']: "
            "sum_s' P[s, a, s'] * v[s'] is P @ v, not a sum over the first axis.",
            lambda mdp, v: _q(mdp, mdp.R + mdp.gamma * np.einsum("tas,t->sa", _p_cont(mdp), v)),
        ),
        Mistake(
            "returned v instead of q",
            "bellman_backup returns the action values q(s, a), an array of shape (S, A); the max over "
            "actions belongs to value iteration.",
            lambda mdp, v: {"q": dp.bellman_backup(mdp, v).max(axis=1)},
        ),
    ),
)


# ----------------------------------------------------------------------
# Q3: the two notations (multiple choice)
# ----------------------------------------------------------------------

NOTATION = choice_question("hw2.notation", "Rewards and costs", "answer_notation", "abcd")  # the answer: in the source


# ----------------------------------------------------------------------
# Q4: value iteration
# ----------------------------------------------------------------------


def _optimal(mdp: TabularMDP) -> dict[str, Any]:
    """Exact v* and q* = backup(v*) by policy iteration (linear solves)."""
    result = dp.policy_iteration(mdp)
    return {
        "v": np.array(result.v),
        "q": np.array(dp.bellman_backup(mdp, result.v)),
        "gamma": mdp.gamma,
        "states": mdp.state_labels,
        "actions": mdp.action_labels,
    }


def _vi_expected(mdp: TabularMDP, tol: float) -> dict[str, Any]:
    return _optimal(mdp)


def _vi_compare(args: Mapping[str, Any], expected: dict, got: Any, options: Mapping[str, Any]) -> Verdict:
    try:
        v, policy = unpack(got, ("v", "policy"))
    except Mismatch as err:
        return Verdict(False, str(err))
    # The guarantee of the stopping rule, plus rounding.
    atol = float(options.get("atol", args["tol"])) * (1 + 1e-9) + 1e-12 * magnitude(expected["v"])
    tol_text = num(options.get("atol", args["tol"]))
    values = values_close(expected["v"], v, atol=atol, labels=expected["states"], tol_text=tol_text)
    if expected["q"] is None:
        return values
    ties = 2 * expected["gamma"] * atol + 1e-12 * magnitude(expected["v"])
    actions = policy_up_to_ties(
        expected["q"], policy, atol=ties, state_labels=expected["states"], action_labels=expected["actions"]
    )
    return _join(values, actions)


def _solved(mdp: TabularMDP) -> dict[str, Any] | None:
    """Exact v* and q* of a (mistaken) MDP, or None where they are not finite.

    Policy iteration, not value iteration: it is exact and fast, and with
    ``gamma = 1`` it refuses an MDP whose values are infinite (a ValueError
    from the evaluation of an improper policy) instead of iterating for long.
    """
    try:
        return _optimal(mdp)
    except ValueError:
        return None


def _no_discount(mdp: TabularMDP, **_: Any) -> dict[str, Any] | None:
    if mdp.gamma == 1 or not mdp.terminal.any():
        return None  # the same problem, or infinite values
    return _solved(dataclasses.replace(mdp, gamma=1.0))


def _bootstrapped(mdp: TabularMDP, **_: Any) -> dict[str, Any] | None:
    if not mdp.terminal.any() or mdp.gamma == 1:
        return None  # nothing to bootstrap, or infinite values
    return _solved(dataclasses.replace(mdp, terminal=np.zeros(mdp.n_states, dtype=bool)))


def _minimised(mdp: TabularMDP, **_: Any) -> dict[str, Any] | None:
    result = _solved(dataclasses.replace(mdp, R=-mdp.R))
    if result is None:
        return None
    # v of the minimisation is -v of the negated rewards; q stays that of the negated problem, so
    # that its greedy (argmax) actions are the argmin actions a minimising answer takes.
    return {**result, "v": -result["v"]}


def _wrong_axis(mdp: TabularMDP, **_: Any) -> dict[str, Any] | None:
    """v(a) = max over *states* of q(s, a): only runs at all when S == A."""
    if mdp.n_states != mdp.n_actions:
        return None
    P = _p_cont(mdp)
    v = np.zeros(mdp.n_states)
    for _ in range(20_000):
        new = (mdp.R + mdp.gamma * (P @ v)).max(axis=0)
        if np.max(np.abs(new - v)) < 1e-12:
            return {"v": new, "q": None, "gamma": mdp.gamma, "states": mdp.state_labels, "actions": mdp.action_labels}
        v = new
    return None


def _weak_stop(mdp: TabularMDP, tol: float) -> dict[str, Any] | None:
    """Stopping when the change is below tol itself: guarantees only tol * gamma / (1 - gamma)."""
    if not 0 < mdp.gamma < 1:
        return None
    result = dp.value_iteration(mdp, tol=tol * mdp.gamma / (1 - mdp.gamma))
    return {
        "v": np.array(result.v),
        "q": None,
        "gamma": mdp.gamma,
        "states": mdp.state_labels,
        "actions": mdp.action_labels,
    }


_DISCOUNT_HINT = (
    "The discount multiplies the future: R(s, a) + gamma * sum_s' P(s'|s, a) v(s'). "
    "Tseng writes gamma; Righetti's cost lecture calls the same discount alpha (and uses gamma "
    "for a step size): here it is always mdp.gamma."
)
_TERMINAL_HINT = (
    "A terminal state pays its reward once and the process stops: its backup is R(s, a), with no "
    "gamma * v(s') term, so U(4,3) = +1. Use mdp.terminal (or mdp.P_cont, whose terminal rows are zero)."
)
_MIN_HINT = (
    "The package's MDPs hold rewards, to be maximised: take the max over actions (and argmax for the "
    "policy). Only in the cost notation, J = min_u [g + alpha * E J], is it a min."
)

VALUE_ITERATION = Question(
    id="hw2.value_iteration",
    title="Value iteration",
    function="value_iteration",
    returns=("v", "policy"),
    expected=_vi_expected,
    compare=_vi_compare,
    cases=(
        Case("two-state MDP, gamma 0.9", {"mdp": make("two_state", gamma=0.9), "tol": 1e-8}),
        Case("4x3 world, gamma 0.9", {"mdp": make("russell_norvig_4x3", gamma=0.9), "tol": 1e-8}),
        # gamma = 1: no contraction, no guarantee; value iteration stopped at tol = 1e-8 is within
        # about 5e-8 of v* here, and 1e-6 leaves room for other stopping rules.
        Case(
            "4x3 world of Russell & Norvig, gamma 1",
            {"mdp": make("russell_norvig_4x3"), "tol": 1e-8},
            options={"atol": 1e-6},
        ),
        Case(
            "random MDP (6 states, 2 actions), gamma 0.95, tol 1e-4",
            {"mdp": make("random_mdp", S=6, A=2, rng=7, gamma=0.95), "tol": 1e-4},
        ),
    ),
    reference=("rlcourse.dp.value_iteration",),
    forbidden=_SOLVERS + _EVALUATORS,
    timeout_hint=(
        "with gamma = 1 nothing makes value iteration stop but the values converging; on the 4x3 world "
        "they converge only if the terminal states do not bootstrap: a terminal state's backup is "
        "R(s, a), with no gamma * v(s') term (use mdp.terminal or mdp.P_cont). Otherwise the values "
        "grow for ever."
    ),
    mistakes=(
        Mistake("discount ignored", _DISCOUNT_HINT, _no_discount),
        Mistake("terminal states bootstrapped", _TERMINAL_HINT, _bootstrapped),
        Mistake("min instead of max", _MIN_HINT, _minimised),
        Mistake(
            "max over the wrong axis",
            "v(s) = max over ACTIONS of q(s, a): with q of shape (S, A) that is q.max(axis=1). "
            "The max over axis 0 runs over states.",
            _wrong_axis,
        ),
        Mistake(
            "stopping rule too weak",
            "Stopping when ||v_new - v|| <= tol guarantees only ||v - v*|| <= tol * gamma / (1 - gamma). "
            "To be within tol of v*, stop when ||v_new - v|| <= tol * (1 - gamma) / gamma.",
            _weak_stop,
        ),
    ),
)


# ----------------------------------------------------------------------
# Q5: policy evaluation
# ----------------------------------------------------------------------


def _v(mdp: TabularMDP, v: np.ndarray | None) -> dict[str, Any] | None:
    return None if v is None else {"v": np.asarray(v, dtype=float), "states": mdp.state_labels}


def _pe_compare(args: Mapping[str, Any], expected: dict, got: Any, options: Mapping[str, Any]) -> Verdict:
    return values_close(expected["v"], got, atol=1e-8 * magnitude(expected["v"]), labels=expected["states"])


def _solve(
    mdp: TabularMDP, policy: np.ndarray, *, terminal: bool = True, transpose: bool = False, gamma: float | None = None
) -> np.ndarray | None:
    S = mdp.n_states
    P = _p_cont(mdp) if terminal else _dense(mdp.P).reshape(S, mdp.n_actions, S)
    rows = np.arange(S)
    P_pi, r_pi = P[rows, policy], mdp.R[rows, policy]
    A = np.eye(S) - (mdp.gamma if gamma is None else gamma) * P_pi
    if np.linalg.cond(A) > 1e12:
        return None
    return np.linalg.solve(A.T if transpose else A, r_pi)


POLICY_EVALUATION = Question(
    id="hw2.policy_evaluation",
    title="Policy evaluation by a linear solve",
    function="policy_evaluation",
    returns=("v",),
    expected=lambda mdp, policy: _v(mdp, dp.policy_evaluation_exact(mdp, policy)),
    compare=_pe_compare,
    cases=(
        Case("two-state MDP, gamma 0.9, policy (move, stay)", {"mdp": make("two_state", gamma=0.9), "policy": [1, 0]}),
        Case("4x3 world, gamma 0.9, always 'up'", {"mdp": make("russell_norvig_4x3", gamma=0.9), "policy": [0] * 11}),
    ),
    reference=("rlcourse.dp.policy_evaluation_exact",),
    forbidden=_SOLVERS + _EVALUATORS + ("rlcourse.dp.policy_chain",),
    mistakes=(
        Mistake(
            "discount ignored",
            _DISCOUNT_HINT,
            lambda mdp, policy: None if mdp.gamma == 1 else _v(mdp, _solve(mdp, policy, gamma=1.0)),
        ),
        Mistake(
            "terminal states bootstrapped",
            "A terminal state's row of P_pi must be zero (the process stops there), so that "
            "v(s) = R(s) at a terminal. Use mdp.terminal or mdp.P_cont.",
            lambda mdp, policy: _v(mdp, _solve(mdp, policy, terminal=False)) if mdp.terminal.any() else None,
        ),
        Mistake(
            "system transposed",
            "The Bellman equation of a policy is v = r_pi + gamma * P_pi v, row s of P_pi being the "
            "distribution of the next state from s: solve (I - gamma * P_pi) v = r_pi, not its transpose. "
            "(Righetti: (I - alpha A) J = g_bar.)",
            lambda mdp, policy: _v(mdp, _solve(mdp, policy, transpose=True)),
        ),
    ),
)


# ----------------------------------------------------------------------
# Q6: policy iteration
# ----------------------------------------------------------------------


def _pi_compare(args: Mapping[str, Any], expected: dict, got: Any, options: Mapping[str, Any]) -> Verdict:
    try:
        v, policy = unpack(got, ("v", "policy"))
    except Mismatch as err:
        return Verdict(False, str(err))
    atol = 1e-8 * magnitude(expected["v"])
    values = values_close(expected["v"], v, atol=atol, labels=expected["states"])
    actions = policy_up_to_ties(
        expected["q"], policy, atol=atol, state_labels=expected["states"], action_labels=expected["actions"]
    )
    return _join(values, actions)


POLICY_ITERATION = Question(
    id="hw2.policy_iteration",
    title="Policy iteration",
    function="policy_iteration",
    returns=("v", "policy"),
    expected=_optimal,
    compare=_pi_compare,
    cases=(
        Case("two-state MDP, gamma 0.9", {"mdp": make("two_state", gamma=0.9)}),
        Case("4x3 world, gamma 0.9", {"mdp": make("russell_norvig_4x3", gamma=0.9)}),
        Case("4x3 world of Russell & Norvig, gamma 1", {"mdp": make("russell_norvig_4x3")}),
    ),
    reference=("rlcourse.dp.policy_iteration",),
    forbidden=_SOLVERS + _EVALUATORS,
    timeout_hint=(
        "policy iteration stops when the policy no longer changes: compare the new policy with the old "
        "one, and keep the old action where another is not strictly better (ties broken differently "
        "at every step never settle); and take the max over actions, not the min."
    ),
    mistakes=(
        Mistake("discount ignored", _DISCOUNT_HINT, _no_discount),
        Mistake("terminal states bootstrapped", _TERMINAL_HINT, _bootstrapped),
        Mistake("min instead of max", _MIN_HINT, _minimised),
    ),
)


QUESTIONS = (TRANSITION_MODEL, BELLMAN_BACKUP, NOTATION, VALUE_ITERATION, POLICY_EVALUATION, POLICY_ITERATION)
register(*QUESTIONS)
