"""Chapter 8, "Swinging up a pendulum": the questions of its exercises.

=========================  ===================================================  =========================================
question                   the reader writes                                    expected answer from
=========================  ===================================================  =========================================
``ch8.euler_step``         ``pendulum_step_by_hand(theta, omega, u, dt,          :func:`rlcourse.envs.pendulum.pendulum_step`
                           substeps)`` -> ``(theta, omega)``
``ch8.nearest_cell``       ``cell_index(theta, omega, n_theta, n_omega)``        :func:`rlcourse.envs.pendulum.nearest_cell`
                           -> ``cells``
``ch8.holding_angle``      ``answer_8_3``, a number (degrees)                   :math:`\\arcsin(3 / 9.81)`
=========================  ===================================================  =========================================

The integrator is compared within ``1e-9`` (a few dozen floating-point
operations per sub-step, done in the same order by any correct answer);
cell indices exactly.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from rlcourse.envs.pendulum import nearest_cell, pendulum_step
from rlcourse.grading._cases import pick_part
from rlcourse.grading.chapters import number_question
from rlcourse.grading.compare import Mismatch, Verdict, array_close, describe, unpack
from rlcourse.grading.questions import FACTORIES, Case, Mistake, Question, make_parts, register

__all__ = ["QUESTIONS"]

GRAVITY, MAX_SPEED = 9.81, 6.0


def _states(part: str, n: int, seed: int) -> np.ndarray:
    """The ``"theta"``, ``"omega"`` or ``"u"`` parts of ``n`` random pendulum states and controls."""
    rng = np.random.default_rng(seed)
    parts = {
        "theta": rng.uniform(0.0, 2 * np.pi, n),
        "omega": rng.uniform(-6.5, 6.5, n),
        "u": rng.choice([-5.0, 0.0, 5.0], n),
    }
    return pick_part(parts, part)


FACTORIES["chapter8_states"] = _states


# ----------------------------------------------------------------------
# Exercise 8.1: the integrator
# ----------------------------------------------------------------------


def _step(
    theta, omega, u, dt, substeps, *, explicit: bool = False, clip: str = "every", wrap: bool = True, sign: float = -1.0
):
    theta, omega, u = (np.array(x, dtype=float) for x in (theta, omega, u))
    h = dt / substeps
    for _ in range(substeps):
        new_omega = omega + h * (u + sign * GRAVITY * np.sin(theta))
        if clip == "every":
            new_omega = np.clip(new_omega, -MAX_SPEED, MAX_SPEED)
        theta = theta + h * (omega if explicit else new_omega)
        omega = new_omega
    if clip == "end":
        omega = np.clip(omega, -MAX_SPEED, MAX_SPEED)
    if wrap:
        theta = np.mod(theta, 2 * np.pi)
    return theta, omega


def _state(theta: Any, omega: Any) -> dict[str, Any]:
    return {"theta": np.asarray(theta, dtype=float), "omega": np.asarray(omega, dtype=float)}


def _step_compare(args: Mapping[str, Any], expected: dict, got: Any, options: Mapping[str, Any]) -> Verdict:
    try:
        theta, omega = unpack(got, ("theta", "omega"))
    except Mismatch as err:
        return Verdict(False, str(err))
    for name, value in (("theta", theta), ("omega", omega)):
        if isinstance(value, (float, int)) and not isinstance(value, bool):
            value = np.asarray(value, dtype=float)
        verdict = array_close(expected[name], value, atol=1e-9, name=name)
        if not verdict.passed:
            return verdict
    return Verdict(True)


def _expected_step(theta, omega, u, dt, substeps):
    return _state(*pendulum_step(theta, omega, u, dt=dt, substeps=substeps))


EULER_STEP = Question(
    id="ch8.euler_step",
    title="One step of the pendulum, by semi-implicit Euler",
    function="pendulum_step_by_hand",
    returns=("theta", "omega"),
    expected=_expected_step,
    compare=_step_compare,
    cases=(
        Case(
            "from hanging still, u = 5, one step of 0.1 s in 10 sub-steps",
            {"theta": [0.0], "omega": [0.0], "u": [5.0], "dt": 0.1, "substeps": 10},
        ),
        Case(
            "a fast swing through the top (the velocity clip and the wrap), 10 sub-steps",
            {"theta": [3.0, 6.2], "omega": [5.9, 5.95], "u": [5.0, 5.0], "dt": 0.1, "substeps": 10},
        ),
        Case(
            "200 random states and controls, 0.1 s in 10 sub-steps",
            {
                **make_parts("chapter8_states", ("theta", "omega", "u"), n=200, seed=1),
                "dt": 0.1,
                "substeps": 10,
            },
        ),
        Case(
            "50 random states, 0.2 s in 4 sub-steps",
            {
                **make_parts("chapter8_states", ("theta", "omega", "u"), n=50, seed=2),
                "dt": 0.2,
                "substeps": 4,
            },
        ),
    ),
    reference=("rlcourse.envs.pendulum.pendulum_step",),
    forbidden=(
        "rlcourse.envs.pendulum.Pendulum.step",
        "rlcourse.envs.pendulum._step_scalar",
        "rlcourse.envs.pendulum.discretised_mdp",
    ),
    mistakes=(
        Mistake(
            "explicit Euler",
            "That is explicit Euler: the angle moved with the old velocity. The book's step updates the "
            "velocity first and then moves the angle with the NEW velocity (semi-implicit Euler), which "
            "keeps the energy of the free pendulum from growing.",
            lambda **a: _state(*_step(**a, explicit=True)),
        ),
        Mistake(
            "no velocity clip",
            "The velocity is clipped to [-6, 6] rad/s at every sub-step.",
            lambda **a: _state(*_step(**a, clip="none")),
        ),
        Mistake(
            "the clip at the end only",
            "Clip the velocity at every sub-step, before the angle moves with it, not once at the end.",
            lambda **a: _state(*_step(**a, clip="end")),
        ),
        Mistake(
            "no wrap",
            "Wrap the angle to [0, 2 pi) at the end of the step (np.mod(theta, 2 * np.pi)).",
            lambda **a: _state(*_step(**a, wrap=False)),
        ),
        Mistake(
            "gravity's sign",
            "With theta = 0 hanging down, gravity pulls back towards 0: the acceleration is u - g sin(theta).",
            lambda **a: _state(*_step(**a, sign=1.0)),
        ),
    ),
)


# ----------------------------------------------------------------------
# Exercise 8.2: the nearest cell
# ----------------------------------------------------------------------


def _cells(
    theta, omega, n_theta, n_omega, *, wrap: bool = True, rounding: str = "nearest", omega_major: bool = False
) -> np.ndarray:
    theta, omega = np.asarray(theta, dtype=float), np.asarray(omega, dtype=float)
    d_theta, d_omega = 2 * np.pi / n_theta, 2 * MAX_SPEED / (n_omega - 1)
    r = np.rint if rounding == "nearest" else np.floor
    i = r(np.mod(theta, 2 * np.pi) / d_theta).astype(np.int64)
    i = i % n_theta if wrap else np.minimum(i, n_theta - 1)
    j = np.clip(r((omega + MAX_SPEED) / d_omega), 0, n_omega - 1).astype(np.int64)
    return j * n_theta + i if omega_major else i * n_omega + j


def _c(x: Any) -> dict[str, Any]:
    return {"cells": np.asarray(x, dtype=float)}


def _cells_compare(args: Mapping[str, Any], expected: dict, got: Any, options: Mapping[str, Any]) -> Verdict:
    if (
        isinstance(got, np.ndarray)
        and got.dtype.kind == "f"
        and np.all(np.isfinite(got))
        and not np.all(got == np.round(got))
    ):
        return Verdict(False, f"cells should hold whole numbers (cell indices); got {describe(got)} with fractions")
    return array_close(expected["cells"], got, atol=0.0, name="cells")


NEAREST_CELL = Question(
    id="ch8.nearest_cell",
    title="The nearest cell of the grid",
    function="cell_index",
    returns=("cells",),
    expected=lambda theta, omega, n_theta, n_omega: _c(nearest_cell(theta, omega, n_theta, n_omega)),
    compare=_cells_compare,
    cases=(
        Case(
            "the project's example, theta = 0.23471 (50 x 50)",
            {"theta": [0.23471], "omega": [0.5], "n_theta": 50, "n_omega": 50},
        ),
        Case(
            "angles just below 2 pi and speeds beyond 6 (30 x 30)",
            {"theta": [6.27, 6.2, 3.1], "omega": [-6.4, 7.0, 0.1], "n_theta": 30, "n_omega": 30},
        ),
        Case(
            "100 random states, 30 x 20 cells",
            {
                **make_parts("chapter8_states", ("theta", "omega"), n=100, seed=3),
                "n_theta": 30,
                "n_omega": 20,
            },
        ),
    ),
    reference=("rlcourse.envs.pendulum.nearest_cell",),
    forbidden=("rlcourse.envs.pendulum.TabularPendulum.observation",),
    mistakes=(
        Mistake(
            "no wrap at 2 pi",
            "The angle is periodic: an angle just below 2 pi is nearest to the cell at 0 (the grid leaves "
            "2 pi out because it is the same angle as 0), not to the last cell.",
            lambda **a: _c(_cells(**a, wrap=False)),
        ),
        Mistake(
            "rounding down",
            "The nearest grid point is found by rounding to the nearest integer (np.rint), not by "
            "rounding down, which gives the grid point below.",
            lambda **a: _c(_cells(**a, rounding="floor")),
        ),
        Mistake(
            "the velocity as the slow index",
            "The cells are numbered i_theta * n_omega + i_omega: the angle is the slow index.",
            lambda **a: _c(_cells(**a, omega_major=True)),
        ),
    ),
)


# ----------------------------------------------------------------------
# Exercise 8.3: a weaker motor
# ----------------------------------------------------------------------

HOLDING_ANGLE = number_question(
    "ch8.holding_angle",
    "The largest angle a weaker motor can hold",
    "answer_8_3",
    float(np.degrees(np.arcsin(3.0 / GRAVITY))),
    atol=0.05,
    mistakes=[
        (float(np.arcsin(3.0 / GRAVITY)), "The question asks for degrees; that is the angle in radians."),
        (
            float(np.degrees(np.arccos(3.0 / GRAVITY))),
            "Gravity's torque is g sin(theta) (0 hanging down), "
            "so the motor holds the pendulum where |u| >= g sin(theta).",
        ),
        (
            float(np.degrees(np.arcsin(5.0 / GRAVITY))),
            "That is the angle for u = 5; the question is about controls of at most 3.",
        ),
    ],
)


QUESTIONS = (EULER_STEP, NEAREST_CELL, HOLDING_ANGLE)
register(*QUESTIONS)
