"""Chapter 10, "Deep Q-networks": the questions of its exercises.

==========================  ==================================================  ========================================
question                    the reader writes                                   expected answer from
==========================  ==================================================  ========================================
``ch10.td_step``            ``td_step(W, W_target, obs, actions, rewards,        :func:`rlcourse.dqn.td_loss_and_gradients`
                            next_obs, terminated, gamma, lr)`` -> ``W``          for the linear network ``Q(x) = x W``, and
                                                                                one SGD step
``ch10.double_targets``     ``double_dqn_targets(rewards, next_q_online,         Double DQN: the online network chooses,
                            next_q_target, terminated, gamma)`` -> ``y``         the target network evaluates
``ch10.random_actions``     ``answer_10_3``, a number                           the sum of :func:`rlcourse.dqn.linear_epsilon`
                                                                                over the first 10 000 steps
==========================  ==================================================  ========================================

Both function questions are small exact computations, compared within
``1e-9`` relative to the size of the answer.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from rlcourse import nn
from rlcourse.dqn import Transitions, linear_epsilon, td_loss_and_gradients
from rlcourse.grading._cases import pick_part
from rlcourse.grading.chapters import number_question
from rlcourse.grading.compare import close_to
from rlcourse.grading.questions import FACTORIES, Case, Mistake, Question, make, register

__all__ = ["QUESTIONS"]


def _batch(part: str, B: int, d: int, A: int, seed: int, p_terminal: float = 0.25) -> Any:
    """One part of a random mini-batch and linear Q-networks (``"W"``, ``"W_target"``, ``"obs"``, ...)."""
    rng = np.random.default_rng(seed)
    parts = {
        "W": rng.normal(0.0, 0.5, size=(d, A)),
        "W_target": rng.normal(0.0, 0.5, size=(d, A)),
        "obs": rng.normal(size=(B, d)),
        "actions": rng.integers(A, size=B),
        "rewards": rng.normal(size=B),
        "next_obs": rng.normal(size=(B, d)),
        "terminated": rng.random(B) < p_terminal,
        "next_q_online": rng.normal(size=(B, A)),
        "next_q_target": rng.normal(size=(B, A)),
    }
    return pick_part(parts, part)


FACTORIES["chapter10_batch"] = _batch


def _args(B: int, d: int, A: int, seed: int, *names: str) -> dict[str, Any]:
    return {n: make("chapter10_batch", part=n, B=B, d=d, A=A, seed=seed) for n in names}


# ----------------------------------------------------------------------
# Exercise 10.1: one gradient step of a linear Q-network
# ----------------------------------------------------------------------


def _expected_step(W, W_target, obs, actions, rewards, next_obs, terminated, gamma, lr):
    W, W_target = np.asarray(W, dtype=float), np.asarray(W_target, dtype=float)
    d, A = W.shape
    net = nn.MLP([W.copy()], [np.zeros(A)], ["identity"])
    target = nn.MLP([W_target.copy()], [np.zeros(A)], ["identity"])
    batch = Transitions(
        np.asarray(obs, dtype=float),
        np.asarray(actions, dtype=int),
        np.asarray(rewards, dtype=float),
        np.asarray(next_obs, dtype=float),
        np.asarray(terminated, dtype=bool),
    )
    _, grads = td_loss_and_gradients(net, target, batch, gamma, loss="mse")
    return {"W": W - lr * grads.weights[0]}


def _step(
    W,
    W_target,
    obs,
    actions,
    rewards,
    next_obs,
    terminated,
    gamma,
    lr,
    *,
    target_from_online: bool = False,
    all_actions: bool = False,
    mean: bool = True,
    bootstrap_terminal: bool = False,
    sign: float = 1.0,
):
    W, W_target, obs, next_obs = (np.asarray(x, dtype=float) for x in (W, W_target, obs, next_obs))
    actions, rewards = np.asarray(actions, dtype=int), np.asarray(rewards, dtype=float)
    terminated = np.asarray(terminated, dtype=bool) & (not bootstrap_terminal)
    B = len(rewards)
    next_q = next_obs @ (W if target_from_online else W_target)
    y = rewards + gamma * np.where(terminated, 0.0, next_q.max(axis=1))
    q = obs @ W
    error = q[np.arange(B), actions] - y
    grad_q = np.zeros_like(q)
    if all_actions:
        grad_q[:] = error[:, None]
    else:
        grad_q[np.arange(B), actions] = error
    grad = 2.0 * obs.T @ grad_q / (B if mean else 1)
    return {"W": W - sign * lr * grad}


_STEP_NAMES = ("W", "W_target", "obs", "actions", "rewards", "next_obs", "terminated")

TD_STEP = Question(
    id="ch10.td_step",
    title="One gradient step of a linear Q-network with a target network",
    function="td_step",
    returns=("W",),
    expected=_expected_step,
    compare=close_to("W"),
    cases=(
        Case(
            "one transition, 2 inputs, 2 actions, not terminated",
            {
                "W": [[0.5, -0.5], [1.0, 0.0]],
                "W_target": [[0.0, 1.0], [0.5, 0.5]],
                "obs": [[1.0, 2.0]],
                "actions": [1],
                "rewards": [-1.0],
                "next_obs": [[0.0, 1.0]],
                "terminated": [False],
                "gamma": 0.9,
                "lr": 0.1,
            },
        ),
        Case(
            "a batch of 8, 3 inputs, 3 actions, some terminated, gamma 0.99",
            {**_args(8, 3, 3, 1, *_STEP_NAMES), "gamma": 0.99, "lr": 0.05},
        ),
        Case(
            "a batch of 32, 4 inputs, 2 actions, gamma 0.9",
            {**_args(32, 4, 2, 2, *_STEP_NAMES), "gamma": 0.9, "lr": 0.01},
        ),
    ),
    reference=("rlcourse.dqn.td_loss_and_gradients", "rlcourse.dqn.td_targets"),
    forbidden=("rlcourse.nn.backward", "rlcourse.nn.loss_and_gradients", "rlcourse.nn.optimizer_step"),
    mistakes=(
        Mistake(
            "targets from the online network",
            "The targets y = r + gamma max_a Q(x', a) must use the TARGET network's weights W_target "
            "(the lecture's slide writes theta there by mistake; its own comment says 'here we use the "
            "target network').",
            lambda **a: _step(**a, target_from_online=True),
        ),
        Mistake(
            "every action's output moved",
            "Only Q(x_k, u_k), the output of the action taken, is in the loss: the gradient is zero for "
            "the other actions' columns of W.",
            lambda **a: _step(**a, all_actions=True),
        ),
        Mistake(
            "a sum instead of the mean",
            "The loss is the mean over the batch, (1/B) sum_k (Q(x_k, u_k) - y_k)^2: divide the gradient "
            "by the batch size.",
            lambda **a: _step(**a, mean=False) if len(a["rewards"]) > 1 else None,
        ),
        Mistake(
            "a bootstrap at terminal transitions",
            "For a transition that terminated the episode the target is the reward alone: no "
            "gamma max_a Q(x', a) term.",
            lambda **a: _step(**a, bootstrap_terminal=True) if np.any(a["terminated"]) else None,
        ),
        Mistake(
            "a step up the gradient",
            "Gradient DESCENT: W <- W - lr * gradient of the loss.",
            lambda **a: _step(**a, sign=-1.0),
        ),
    ),
)


# ----------------------------------------------------------------------
# Exercise 10.2: Double DQN targets
# ----------------------------------------------------------------------


def _double(
    rewards,
    next_q_online,
    next_q_target,
    terminated,
    gamma,
    *,
    chooser: str = "online",
    evaluator: str = "target",
    bootstrap_terminal: bool = False,
) -> dict[str, Any]:
    r, qo, qt = (np.asarray(x, dtype=float) for x in (rewards, next_q_online, next_q_target))
    terminated = np.asarray(terminated, dtype=bool) & (not bootstrap_terminal)
    choose = qo if chooser == "online" else qt
    value = qt if evaluator == "target" else qo
    best = value[np.arange(len(r)), np.argmax(choose, axis=1)]
    return {"y": r + gamma * np.where(terminated, 0.0, best)}


_DOUBLE_NAMES = ("rewards", "next_q_online", "next_q_target", "terminated")

DOUBLE_TARGETS = Question(
    id="ch10.double_targets",
    title="The targets of Double DQN",
    function="double_dqn_targets",
    returns=("y",),
    expected=lambda **a: _double(**a),
    compare=close_to("y"),
    cases=(
        Case(
            "two transitions, 3 actions, one terminated",
            {
                "rewards": [1.0, -1.0],
                "next_q_online": [[1.0, 3.0, 2.0], [0.0, 1.0, 5.0]],
                "next_q_target": [[2.0, 1.0, 4.0], [3.0, 0.5, 1.0]],
                "terminated": [False, True],
                "gamma": 0.5,
            },
        ),
        Case("a batch of 16, 3 actions, gamma 0.99", {**_args(16, 2, 3, 3, *_DOUBLE_NAMES), "gamma": 0.99}),
        Case("a batch of 32, 5 actions, gamma 0.9", {**_args(32, 2, 5, 4, *_DOUBLE_NAMES), "gamma": 0.9}),
    ),
    reference=("rlcourse.dqn.td_targets",),
    mistakes=(
        Mistake(
            "the DQN target",
            "That is DQN's target, the maximum of the target network's values. Double DQN lets the online "
            "network CHOOSE the action, a* = argmax_a Q_online(x', a), and the target network EVALUATE it, "
            "Q_target(x', a*).",
            lambda **a: _double(**a, chooser="target"),
        ),
        Mistake(
            "the online network's maximum",
            "The chosen action's value comes from the target network, Q_target(x', a*); using the online "
            "network's own maximum brings back the overestimation Double DQN removes.",
            lambda **a: _double(**a, evaluator="online"),
        ),
        Mistake(
            "the roles swapped",
            "The online network chooses (argmax), the target network evaluates: not the other way round.",
            lambda **a: _double(**a, chooser="target", evaluator="online"),
        ),
        Mistake(
            "a bootstrap at terminal transitions",
            "A transition that terminated the episode has target y = r: no future term.",
            lambda **a: _double(**a, bootstrap_terminal=True) if np.any(a["terminated"]) else None,
        ),
    ),
)


# ----------------------------------------------------------------------
# Exercise 10.3: how many random actions?
# ----------------------------------------------------------------------


def _expected_random(steps: int = 10_000) -> float:
    return float(sum(linear_epsilon(t, 1.0, 0.05, 10_000) for t in range(steps)))


RANDOM_ACTIONS = number_question(
    "ch10.random_actions",
    "How many random actions in the first 10 000 steps?",
    "answer_10_3",
    _expected_random(),
    atol=1.0,
    mistakes=[
        (10_000.0, "Epsilon starts at 1 but falls linearly: add up epsilon_t = 1 - 0.95 t / 10000 over the steps."),
        (500.0, "Epsilon reaches its floor 0.05 only at step 10 000; before that it is larger."),
        (
            _expected_random() * 2 / 3,
            "The question counts random choices, including those that happen to pick "
            "the greedy action (one in three of them).",
        ),
    ],
)


QUESTIONS = (TD_STEP, DOUBLE_TARGETS, RANDOM_ACTIONS)
register(*QUESTIONS)
