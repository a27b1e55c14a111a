"""Chapter 7, "Feature-based Q-learning": the questions of its exercises.

=========================  ===================================================  =========================================
question                   the reader writes                                    expected answer from
=========================  ===================================================  =========================================
``ch7.linear_q_update``    ``linear_q_update(w, f_sa, f_next, reward,            one step of
                           terminated, alpha, gamma)`` -> ``w``                  :func:`rlcourse.linear_q.linear_q_learning`'s
                                                                                update
``ch7.pacman_features``    ``pacman_features(pacman, ghost, dots, action)``      the lecture's Pac-Man features at the square
                           -> ``f``                                             the action leads to
``ch7.effective_step``     ``answer_7_3``, a number                             ``1 / max ||f(s, a)||^2`` of the 4x3 world's
                                                                                next-cell features
=========================  ===================================================  =========================================

Both function questions are exact computations, compared within ``1e-9``
relative to the size of the answer.  The action values of the update are
summed in a fixed order (``(f * w).sum()``), as in the package.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from rlcourse.grading._cases import pick_part
from rlcourse.grading.chapters import number_question
from rlcourse.grading.compare import close_to
from rlcourse.grading.questions import FACTORIES, Case, Mistake, Question, make_parts, register

__all__ = ["QUESTIONS", "MOVES"]

#: The displacement of each of Pac-Man's actions (x to the right, y up), as in the chapter.
MOVES = {"up": (0, 1), "right": (1, 0), "down": (0, -1), "left": (-1, 0)}


def _transition(part: str, d: int, A: int, seed: int) -> Any:
    """One part of a random transition for a linear Q: ``"w"``, ``"f_sa"``, ``"f_next"`` or ``"reward"``."""
    rng = np.random.default_rng(seed)
    parts = {
        "w": rng.normal(size=d),
        "f_sa": rng.uniform(-1.0, 1.0, size=d),
        "f_next": rng.uniform(-1.0, 1.0, size=(A, d)),
        "reward": float(rng.normal()),
    }
    return pick_part(parts, part)


FACTORIES["chapter7_transition"] = _transition


# ----------------------------------------------------------------------
# Exercise 7.1: one semi-gradient update
# ----------------------------------------------------------------------


def _update(
    w,
    f_sa,
    f_next,
    reward,
    terminated,
    alpha,
    gamma,
    *,
    bootstrap_terminal: bool = False,
    feature: bool = True,
    best: str = "max",
    direction: str = "f_sa",
) -> np.ndarray | None:
    """One step of linear Q-learning (variants for the known mistakes)."""
    w, f_sa, f_next = (np.asarray(x, dtype=float) for x in (w, f_sa, f_next))
    q_next = (f_next * w).sum(axis=1)
    a_star = int(np.argmax(q_next))
    future = {"max": q_next.max(), "min": q_next.min(), "mean": q_next.mean()}[best]
    target = reward if (terminated and not bootstrap_terminal) else reward + gamma * future
    delta = target - (f_sa * w).sum()
    if direction == "f_sa":
        step = f_sa if feature else np.ones_like(w)
    elif direction == "residual":
        if terminated:
            return None
        step = f_sa - gamma * f_next[a_star]
    else:  # the next state's features
        step = f_next[a_star]
    return w + alpha * delta * step


def _w(x: Any) -> dict[str, Any] | None:
    return None if x is None else {"w": np.asarray(x, dtype=float)}


_TSENG = {
    "w": [0.0, 0.1, 0.2],
    "f_sa": [1.0, 3.0, 1.0],
    "f_next": [[1.0, 3.0, 2.0]] * 4,
    "reward": -0.04,
    "terminated": False,
    "alpha": 0.1,
    "gamma": 1.0,
}

LINEAR_Q_UPDATE = Question(
    id="ch7.linear_q_update",
    title="One update of linear Q-learning",
    function="linear_q_update",
    returns=("w",),
    expected=lambda **args: _w(_update(**args)),
    compare=close_to("w"),
    cases=(
        Case("the lecture's w0, w1, w2: (3,1) up to (3,2), R = -0.04, gamma 1, alpha 0.1", dict(_TSENG)),
        Case(
            "a step into an exit (terminated), 4 features, gamma 0.9",
            {
                "w": [0.5, -0.2, 0.1, 0.3],
                "f_sa": [1.0, 4.0, 2.0, 1.0],
                "f_next": [[1.0, 4.0, 2.0, 1.0]] * 4,
                "reward": -1.0,
                "terminated": True,
                "alpha": 0.05,
                "gamma": 0.9,
            },
        ),
        Case(
            "random features of 5 actions, 6 weights, gamma 0.9",
            {
                **make_parts("chapter7_transition", ("w", "f_sa", "f_next", "reward"), d=6, A=5, seed=1),
                "terminated": False,
                "alpha": 0.2,
                "gamma": 0.9,
            },
        ),
        Case(
            "random features of 3 actions, 4 weights, gamma 0.5",
            {
                **make_parts("chapter7_transition", ("w", "f_sa", "f_next", "reward"), d=4, A=3, seed=2),
                "terminated": False,
                "alpha": 0.5,
                "gamma": 0.5,
            },
        ),
    ),
    reference=("rlcourse.linear_q.linear_q_learning",),
    mistakes=(
        Mistake(
            "a bootstrap at the exit",
            "When the step terminated the episode there is no next state to bootstrap from: the target is "
            "the reward alone (a truncated step, by contrast, keeps gamma * max Q(s', .)).",
            lambda **a: _w(_update(**a, bootstrap_terminal=True)) if a["terminated"] else None,
        ),
        Mistake(
            "no feature factor",
            "The step moves each weight in proportion to its own feature, w_i + alpha * delta * f_i(s, a): "
            "dQ(s, a)/dw_i = f_i(s, a). Adding alpha * delta to every weight is not the gradient.",
            lambda **a: _w(_update(**a, feature=False)),
        ),
        Mistake(
            "min instead of max",
            "In the reward notation the target takes the best next action, max over a' of Q(s', a') "
            "(the cost notation's min applies to costs, not to these rewards).",
            lambda **a: _w(_update(**a, best="min")) if not a["terminated"] else None,
        ),
        Mistake(
            "the residual gradient",
            "That is the full gradient of delta^2 / 2, including the target's dependence on w "
            "(f(s, a) - gamma f(s', a*)): a residual-gradient method. The lecture's (semi-gradient) rule "
            "differentiates Q(s, a) only: w + alpha * delta * f(s, a).",
            lambda **a: _w(_update(**a, direction="residual")),
        ),
        Mistake(
            "the next state's features",
            "The weights move along the features of the pair that was updated, f(s, a), not along those "
            "of the next state's best action.",
            lambda **a: _w(_update(**a, direction="next")),
        ),
        Mistake(
            "the mean over next actions",
            "Q-learning bootstraps on the best next action, max over a' of Q(s', a'), not on the average.",
            lambda **a: _w(_update(**a, best="mean")) if not a["terminated"] else None,
        ),
    ),
)


# ----------------------------------------------------------------------
# Exercise 7.2: Pac-Man's features
# ----------------------------------------------------------------------


def _pacman(
    pacman, ghost, dots, action, *, after_move: bool = True, metric: str = "euclid", which: str = "closest", up: int = 1
) -> np.ndarray:
    p = np.asarray(pacman, dtype=float)
    if after_move:
        dx, dy = MOVES[action]
        p = p + np.array([dx, up * dy], dtype=float)
    g, dots = np.asarray(ghost, dtype=float), np.asarray(dots, dtype=float).reshape(-1, 2)

    def dist(a, b):
        return np.abs(a - b).sum(axis=-1) if metric == "manhattan" else np.sqrt(((a - b) ** 2).sum(axis=-1))

    d_dots = dist(dots, p)
    d_dot = d_dots.min() if which == "closest" else d_dots[0]
    return np.array([1.0, dist(g, p), d_dot, 1.0 / (1.0 + d_dot**2)])


def _f(x: Any) -> dict[str, Any]:
    return {"f": np.asarray(x, dtype=float)}


_BOARD = {"pacman": [2, 2], "ghost": [4, 3], "dots": [[2, 1], [5, 1], [1, 4]]}

PACMAN_FEATURES = Question(
    id="ch7.pacman_features",
    title="Pac-Man's features after a move",
    function="pacman_features",
    returns=("f",),
    expected=lambda pacman, ghost, dots, action: _f(_pacman(pacman, ghost, dots, action)),
    compare=close_to("f"),
    cases=(
        Case("the chapter's board, action up", {**_BOARD, "action": "up"}),
        Case("the chapter's board, action down (onto a dot)", {**_BOARD, "action": "down"}),
        Case(
            "another board, action left",
            {"pacman": [5, 3], "ghost": [1, 1], "dots": [[3, 3], [6, 6], [4, 1], [2, 5]], "action": "left"},
        ),
        Case(
            "another board, action right",
            {"pacman": [0, 0], "ghost": [2, 1], "dots": [[4, 0], [0, 3]], "action": "right"},
        ),
    ),
    mistakes=(
        Mistake(
            "the features of the current square",
            "Features of Pac-Man's position alone are the same for every action, so Q could not rank the "
            "actions: evaluate them at the square the action leads to (up is y + 1, right is x + 1).",
            lambda **a: _f(_pacman(**a, after_move=False)),
        ),
        Mistake(
            "Manhattan distances",
            "The lecture's distances are Euclidean, sqrt((x - x_g)^2 + (y - y_g)^2).",
            lambda **a: _f(_pacman(**a, metric="manhattan")),
        ),
        Mistake(
            "the first dot instead of the closest",
            "The feature is the distance to the closest dot: the minimum over all dots.",
            lambda **a: _f(_pacman(**a, which="first")),
        ),
        Mistake(
            "y pointing down",
            "On this board y grows upwards: 'up' adds 1 to y, 'down' subtracts 1.",
            lambda **a: _f(_pacman(**a, up=-1)) if MOVES[a["action"]][1] else None,
        ),
    ),
)


# ----------------------------------------------------------------------
# Exercise 7.3: the effective step size
# ----------------------------------------------------------------------


def _largest_safe_alpha() -> float:
    from rlcourse.envs import GridWorld
    from rlcourse.features import grid_features

    F = grid_features(GridWorld()).matrix
    return float(1.0 / np.max((F**2).sum(axis=1)))


EFFECTIVE_STEP = number_question(
    "ch7.effective_step",
    "The largest step size that never overshoots",
    "answer_7_3",
    _largest_safe_alpha(),
    atol=2e-4,
    mistakes=[
        (
            2 / 26,
            "alpha * ||f||^2 < 2 is where the updates start to diverge; they overshoot the target "
            "already once alpha * ||f||^2 > 1.",
        ),
        (
            0.1,
            "0.1 is a good step size for a table, where ||f||^2 = 1; with these features one update moves "
            "Q(s, a) by alpha * delta * ||f(s, a)||^2.",
        ),
        (
            1 / 16,
            "That is 1 / ||f||^2 for the features of (1,1); the bound must hold for every pair, so take "
            "the largest ||f(s, a)||^2.",
        ),
        (1 / np.sqrt(26), "The update moves Q(s, a) by alpha * delta * ||f||^2, the squared norm."),
    ],
)


QUESTIONS = (LINEAR_Q_UPDATE, PACMAN_FEATURES, EFFECTIVE_STEP)
register(*QUESTIONS)
