"""Chapter 6, "Linear regression and regularisation": the questions of its exercises.

=========================  ===================================================  =========================================
question                   the reader writes                                    expected answer from
=========================  ===================================================  =========================================
``ch6.lms_epoch``          ``lms_epoch(X, y, w, alpha, order)`` -> ``w``         the LMS rule of :func:`rlcourse.regression.lms`,
                                                                                one sample at a time in ``order``
``ch6.fourier_2d``         ``fourier_features_2d(x, y, order)`` -> ``F``         :math:`\\cos(\\pi (c_1 x + c_2 y))` for
                                                                                ``c1, c2 = 0..order``
``ch6.surface_shape``      ``answer_6_3``, a letter                             the signs of the Hessian's eigenvalues
=========================  ===================================================  =========================================

Both function questions are exact computations, compared within ``1e-9``
relative to the size of the answer.  (The homework's problem 2 asks for least
squares, ridge, the soft threshold and ISTA; these exercises are the parts of
the chapter that the homework does not ask for.)
"""

from __future__ import annotations

from typing import Any

import numpy as np

from rlcourse.grading._cases import pick_part
from rlcourse.grading.chapters import choice_question
from rlcourse.grading.compare import close_to
from rlcourse.grading.questions import FACTORIES, Case, Mistake, Question, make, make_parts, register

__all__ = ["QUESTIONS"]


def _data(part: str, n: int, d: int, seed: int) -> np.ndarray:
    """One part (``"X"``, ``"y"``, ``"w"`` or ``"order"``) of a small random regression problem."""
    rng = np.random.default_rng(seed)
    X = rng.normal(size=(n, d))
    y = X @ rng.normal(size=d) + 0.1 * rng.normal(size=n)
    parts = {"X": X, "y": y, "w": rng.normal(size=d), "order": rng.permutation(n)}
    return pick_part(parts, part)


def _points(part: str, n: int, seed: int) -> np.ndarray:
    """The ``"x"`` or ``"y"`` coordinates of ``n`` random points of the unit square."""
    rng = np.random.default_rng(seed)
    xy = rng.uniform(0.0, 1.0, size=(n, 2))
    return xy[:, {"x": 0, "y": 1}[part]]


FACTORIES.update({"chapter6_data": _data, "chapter6_points": _points})


# ----------------------------------------------------------------------
# Exercise 6.1: one epoch of LMS
# ----------------------------------------------------------------------


def _lms_epoch(
    X,
    y,
    w,
    alpha,
    order,
    *,
    batch: bool = False,
    sign: float = 1.0,
    factor: float = 1.0,
    feature: bool = True,
    in_order: bool = False,
) -> np.ndarray:
    """One pass of ``w <- w + alpha (y_i - x_i . w) x_i`` (variants for the known mistakes)."""
    X, y = np.asarray(X, dtype=float), np.asarray(y, dtype=float)
    w = np.array(w, dtype=float)
    visit = np.arange(len(y)) if in_order else np.asarray(order, dtype=int)
    if batch:
        r = y[visit] - (X[visit] * w).sum(axis=1)
        return w + sign * factor * alpha * (X[visit] * r[:, None]).sum(axis=0)
    for i in visit:
        error = y[i] - (X[i] * w).sum()
        w = w + sign * factor * alpha * error * (X[i] if feature else 1.0)
    return w


def _w(x: Any) -> dict[str, Any]:
    return {"w": np.asarray(x, dtype=float)}


def _if_reordered(order) -> bool:
    order = np.asarray(order, dtype=int)
    return bool(np.any(order != np.arange(order.size)))


LMS_EPOCH = Question(
    id="ch6.lms_epoch",
    title="One epoch of LMS, in a given order",
    function="lms_epoch",
    returns=("w",),
    expected=lambda X, y, w, alpha, order: _w(_lms_epoch(X, y, w, alpha, order)),
    compare=close_to("w"),
    cases=(
        Case(
            "three samples of y = 1 + 2x, w = 0, alpha = 0.5, order (2, 0, 1)",
            {
                "X": [[1.0, 0.0], [1.0, 0.5], [1.0, 1.0]],
                "y": [1.0, 2.0, 3.0],
                "w": [0.0, 0.0],
                "alpha": 0.5,
                "order": [2, 0, 1],
            },
        ),
        Case(
            "20 random samples, 3 features, a random start and order, alpha = 0.05",
            {
                **make_parts("chapter6_data", ("X", "y", "w"), n=20, d=3, seed=1),
                "alpha": 0.05,
                "order": make("chapter6_data", part="order", n=20, d=3, seed=1),
            },
        ),
        Case(
            "50 random samples, 5 features, alpha = 0.02",
            {
                **make_parts("chapter6_data", ("X", "y", "w"), n=50, d=5, seed=2),
                "alpha": 0.02,
                "order": make("chapter6_data", part="order", n=50, d=5, seed=2),
            },
        ),
    ),
    reference=("rlcourse.regression.lms",),
    forbidden=("rlcourse.regression.gradient_descent", "rlcourse.regression.least_squares"),
    mistakes=(
        Mistake(
            "a batch step",
            "LMS is online: after each sample the weights change, and the next sample's error "
            "y_i - x_i . w is computed with the new weights. Computing all errors with the starting w "
            "and adding them up is one step of batch gradient descent.",
            lambda X, y, w, alpha, order: _w(_lms_epoch(X, y, w, alpha, order, batch=True)),
        ),
        Mistake(
            "the wrong sign",
            "The error is e = y_i - x_i . w, and the step goes towards the target: w + alpha e x_i. "
            "With w - alpha e x_i every step makes the fit worse.",
            lambda X, y, w, alpha, order: _w(_lms_epoch(X, y, w, alpha, order, sign=-1.0)),
        ),
        Mistake(
            "no feature factor",
            "Each weight moves in proportion to its own feature: w_j + alpha e x_ij (the gradient of "
            "e^2 / 2 with respect to w_j is -e x_ij), not the same amount alpha e for every weight.",
            lambda X, y, w, alpha, order: _w(_lms_epoch(X, y, w, alpha, order, feature=False)),
        ),
        Mistake(
            "the order ignored",
            "Visit the samples in the order given by `order` (sample order[0] first): with a constant "
            "step the result depends on the order.",
            lambda X, y, w, alpha, order: (
                _w(_lms_epoch(X, y, w, alpha, order, in_order=True)) if _if_reordered(order) else None
            ),
        ),
        Mistake(
            "a factor 2",
            "The step is alpha (y_i - x_i . w) x_i, the gradient of (y_i - x_i . w)^2 / 2; the chapter's "
            "alpha already absorbs the 2 of the squared error (alpha = 2t).",
            lambda X, y, w, alpha, order: _w(_lms_epoch(X, y, w, alpha, order, factor=2.0)),
        ),
    ),
)


# ----------------------------------------------------------------------
# Exercise 6.2: the Fourier basis in two dimensions
# ----------------------------------------------------------------------


def _fourier_2d(x, y, order, *, product: bool = False, c2_major: bool = False, freq: float = np.pi) -> np.ndarray:
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    columns = []
    pairs = [(c1, c2) for c1 in range(order + 1) for c2 in range(order + 1)]
    if c2_major:
        pairs = [(c1, c2) for c2 in range(order + 1) for c1 in range(order + 1)]
    for c1, c2 in pairs:
        if product:
            columns.append(np.cos(freq * c1 * x) * np.cos(freq * c2 * y))
        else:
            columns.append(np.cos(freq * (c1 * x + c2 * y)))
    return np.column_stack(columns)


def _F(x: Any) -> dict[str, Any]:
    return {"F": np.asarray(x, dtype=float)}


FOURIER_2D = Question(
    id="ch6.fourier_2d",
    title="The Fourier basis in two dimensions",
    function="fourier_features_2d",
    returns=("F",),
    expected=lambda x, y, order: _F(_fourier_2d(x, y, order)),
    compare=close_to("F"),
    cases=(
        Case("three points, order 1 (4 features)", {"x": [0.0, 0.5, 1.0], "y": [0.0, 0.25, 1.0], "order": 1}),
        Case(
            "ten random points of the unit square, order 2 (9 features)",
            {
                **make_parts("chapter6_points", ("x", "y"), n=10, seed=3),
                "order": 2,
            },
        ),
        Case(
            "40 random points, order 3 (16 features)",
            {
                **make_parts("chapter6_points", ("x", "y"), n=40, seed=4),
                "order": 3,
            },
        ),
    ),
    mistakes=(
        Mistake(
            "a product of cosines",
            "The Fourier basis uses the cosine of a sum, cos(pi (c1 x + c2 y)), one frequency vector "
            "c = (c1, c2) per feature; the product cos(pi c1 x) cos(pi c2 y) is another basis.",
            lambda x, y, order: _F(_fourier_2d(x, y, order, product=True)) if order > 0 else None,
        ),
        Mistake(
            "the columns in the other order",
            "Column c1 * (order + 1) + c2 holds the feature of c = (c1, c2): c1 is the slow index "
            "(c = (0, 0), (0, 1), ..., (0, order), (1, 0), ...).",
            lambda x, y, order: _F(_fourier_2d(x, y, order, c2_major=True)) if order > 0 else None,
        ),
        Mistake(
            "frequency 2 pi",
            "The Fourier basis on [0, 1] is cos(pi c . s): with 2 pi the odd frequencies are missing and "
            "every feature is symmetric about the middle of the square.",
            lambda x, y, order: _F(_fourier_2d(x, y, order, freq=2 * np.pi)) if order > 0 else None,
        ),
    ),
)


# ----------------------------------------------------------------------
# Exercise 6.3: the shape of the four-term lasso fit
# ----------------------------------------------------------------------

SURFACE_SHAPE = choice_question(
    "ch6.surface_shape",
    "The shape of the lasso's four-term surface",
    "answer_6_3",
    "c",
    hints={
        "a": "A saddle needs eigenvalues of opposite signs, that is det H = 4ac - b^2 < 0; here "
        "4ac - b^2 = 4 (-0.113)(-0.334) - 0.327^2 is positive.",
        "b": "A bowl needs both eigenvalues of H positive (a > 0 and det H > 0); here a and c are negative.",
        "d": "A trough (flat along one direction) needs an eigenvalue 0, that is det H = 0; here det H is "
        "about 0.044, not 0.",
    },
)


QUESTIONS = (LMS_EPOCH, FOURIER_2D, SURFACE_SHAPE)
register(*QUESTIONS)
