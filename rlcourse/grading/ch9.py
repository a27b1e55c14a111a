"""Chapter 9, "From least squares to neural networks": the questions of its exercises.

==========================  ==================================================  ========================================
question                    the reader writes                                   expected answer from
==========================  ==================================================  ========================================
``ch9.forward``             ``relu_net_forward(weights, biases, X)`` -> ``y``    :func:`rlcourse.nn.predict` of an MLP with
                                                                                ReLU hidden layers and an identity output
``ch9.sigmoid_gradient``    ``sigmoid_unit_gradient(w, X, y)`` -> ``grad``        the chain rule for
                                                                                :math:`\\frac1N \\sum_i (\\sigma(x_i^\\top w) - y_i)^2`
``ch9.default_init_std``    ``answer_9_3``, a number                            :math:`1/\\sqrt{3 \\cdot 64}`, the standard
                                                                                deviation of PyTorch's ``nn.Linear`` default
==========================  ==================================================  ========================================

A network's output is a chain of matrix products, whose rounding depends on
the machine's BLAS, so both function questions are compared within ``1e-9``
relative to the size of the answer (their inputs are small and well scaled).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from rlcourse import nn
from rlcourse.grading._cases import pick_part
from rlcourse.grading.chapters import number_question
from rlcourse.grading.compare import close_to
from rlcourse.grading.questions import FACTORIES, Case, Mistake, Question, make_parts, register

__all__ = ["QUESTIONS"]


def _net(part: str, sizes: list[int], seed: int) -> Any:
    """The ``"weights"`` (a list of matrices), ``"biases"`` (a list of vectors) or inputs ``"X"`` of a random net."""
    rng = np.random.default_rng(seed)
    weights = [rng.normal(0.0, np.sqrt(2.0 / a), size=(a, b)) for a, b in zip(sizes[:-1], sizes[1:])]
    biases = [rng.normal(0.0, 0.1, size=b) for b in sizes[1:]]
    X = rng.normal(size=(7, sizes[0]))
    parts = {"weights": weights, "biases": biases, "X": X}
    return pick_part(parts, part)


def _unit(part: str, n: int, d: int, seed: int) -> np.ndarray:
    """The weights ``"w"``, inputs ``"X"`` or targets ``"y"`` of a random sigmoid-unit regression problem."""
    rng = np.random.default_rng(seed)
    parts = {"w": rng.normal(size=d), "X": rng.normal(size=(n, d)), "y": rng.uniform(0.0, 1.0, size=n)}
    return pick_part(parts, part)


FACTORIES.update({"chapter9_net": _net, "chapter9_unit": _unit})


# ----------------------------------------------------------------------
# Exercise 9.1: the forward pass
# ----------------------------------------------------------------------


def _forward(weights, biases, X, *, hidden: str = "relu", output: str = "identity", bias: bool = True):
    a = np.asarray(X, dtype=float)
    for layer, (W, b) in enumerate(zip(weights, biases)):
        z = a @ np.asarray(W, dtype=float) + (np.asarray(b, dtype=float) if bias else 0.0)
        a = nn.activation(hidden if layer < len(weights) - 1 else output, z)
    return a


def _y(x: Any) -> dict[str, Any]:
    return {"y": np.asarray(x, dtype=float)}


def _expected_forward(weights, biases, X):
    acts = ["relu"] * (len(weights) - 1) + ["identity"]
    net = nn.MLP([np.asarray(W, dtype=float) for W in weights], [np.asarray(b, dtype=float) for b in biases], acts)
    return _y(nn.predict(net, np.asarray(X, dtype=float)))


FORWARD = Question(
    id="ch9.forward",
    title="The forward pass of a ReLU network",
    function="relu_net_forward",
    returns=("y",),
    expected=_expected_forward,
    compare=close_to("y"),
    cases=(
        Case(
            "one hidden layer of 3 ReLUs, 2 inputs, 1 output, 2 samples",
            {
                **make_parts("chapter9_net", ("weights", "biases"), sizes=[2, 3, 1], seed=1),
                "X": [[1.0, -1.0], [0.5, 2.0]],
            },
        ),
        Case(
            "the lecture's shape, 1 -> 64 -> 64 -> 64 -> 1, 7 samples",
            {
                **make_parts("chapter9_net", ("weights", "biases", "X"), sizes=[1, 64, 64, 64, 1], seed=2),
            },
        ),
        Case(
            "3 inputs -> 5 -> 4 -> 2 outputs (one per action), 7 samples",
            {
                **make_parts("chapter9_net", ("weights", "biases", "X"), sizes=[3, 5, 4, 2], seed=3),
            },
        ),
    ),
    reference=("rlcourse.nn.predict", "rlcourse.nn.forward"),
    forbidden=("rlcourse.nn.fit", "rlcourse.nn.loss_and_gradients"),
    mistakes=(
        Mistake(
            "a ReLU on the output",
            "The output layer is linear (identity): a regression or a Q-value must be able to be "
            "negative. Apply the ReLU to the hidden layers only.",
            lambda **a: _y(_forward(**a, output="relu")),
        ),
        Mistake(
            "no ReLU",
            "Without the nonlinearity between the layers the network is one linear map: apply "
            "max(0, z) after every hidden layer.",
            lambda **a: _y(_forward(**a, hidden="identity")),
        ),
        Mistake(
            "the biases left out",
            "Each layer computes a W + b: add the layer's bias vector to every row.",
            lambda **a: _y(_forward(**a, bias=False)),
        ),
        Mistake(
            "sigmoids instead of ReLUs",
            "The hidden units here are rectified linear units, max(0, z), not sigmoids.",
            lambda **a: _y(_forward(**a, hidden="sigmoid")),
        ),
    ),
)


# ----------------------------------------------------------------------
# Exercise 9.2: the gradient of one sigmoid unit
# ----------------------------------------------------------------------


def _gradient(
    w, X, y, *, derivative: bool = True, mean: bool = True, sign: float = 1.0, factor: float = 2.0
) -> np.ndarray:
    w, X, y = (np.asarray(v, dtype=float) for v in (w, X, y))
    f = nn.sigmoid(X @ w)
    r = (f - y) * (f * (1 - f) if derivative else 1.0)
    g = sign * factor * (X * r[:, None]).sum(axis=0)
    return g / len(y) if mean else g


def _g(x: Any) -> dict[str, Any]:
    return {"grad": np.asarray(x, dtype=float)}


SIGMOID_GRADIENT = Question(
    id="ch9.sigmoid_gradient",
    title="The gradient of one sigmoid unit's mean squared error",
    function="sigmoid_unit_gradient",
    returns=("grad",),
    expected=lambda w, X, y: _g(_gradient(w, X, y)),
    compare=close_to("grad"),
    cases=(
        Case(
            "one weight, the chapter's kind of data (3 samples)",
            {"w": [2.5], "X": [[-1.0], [0.5], [2.0]], "y": [0.1, 0.7, 0.95]},
        ),
        Case(
            "3 inputs, 20 samples",
            {
                **make_parts("chapter9_unit", ("w", "X", "y"), n=20, d=3, seed=1),
            },
        ),
        Case(
            "5 inputs, 50 samples",
            {
                **make_parts("chapter9_unit", ("w", "X", "y"), n=50, d=5, seed=2),
            },
        ),
    ),
    reference=("rlcourse.nn.loss_and_gradients", "rlcourse.nn.backward", "rlcourse.nn.numerical_gradients"),
    mistakes=(
        Mistake(
            "the sigmoid's derivative forgotten",
            "By the chain rule each sample's term carries the sigmoid's derivative, "
            "f'(z) = f(z) (1 - f(z)) at z = x_i . w.",
            lambda **a: _g(_gradient(**a, derivative=False)),
        ),
        Mistake(
            "a sum instead of the mean",
            "The loss is the MEAN over the N samples, so its gradient has a factor 1/N.",
            lambda **a: _g(_gradient(**a, mean=False)) if len(a["y"]) > 1 else None,
        ),
        Mistake(
            "the sign of the error",
            "d/dw (f - y)^2 = 2 (f - y) f'(z) x: the error is prediction minus target. (The lecture's "
            "update adds 2 eta sum (y - f) df/dw: that is minus the gradient, the descent step.)",
            lambda **a: _g(_gradient(**a, sign=-1.0)),
        ),
        Mistake(
            "the factor 2 forgotten",
            "The derivative of the square (f - y)^2 is 2 (f - y) times the derivative of f.",
            lambda **a: _g(_gradient(**a, factor=1.0)),
        ),
    ),
)


# ----------------------------------------------------------------------
# Exercise 9.3: PyTorch's default initialisation
# ----------------------------------------------------------------------

DEFAULT_INIT_STD = number_question(
    "ch9.default_init_std",
    "The spread of nn.Linear's default weights",
    "answer_9_3",
    float(1 / np.sqrt(3 * 64)),
    atol=5e-4,
    mistakes=[
        (
            1 / 8,
            "1/sqrt(64) is the half-width of the uniform distribution, not its standard deviation: a "
            "uniform on [-a, a] has variance a^2 / 3.",
        ),
        (
            float(np.sqrt(2 / 64)),
            "That is He initialisation, sqrt(2 / n_in); nn.Linear's default is a uniform on +-1/sqrt(n_in).",
        ),
        (1 / (3 * 64), "That is the variance; the question asks for the standard deviation, its square root."),
    ],
)


QUESTIONS = (FORWARD, SIGMOID_GRADIENT, DEFAULT_INIT_STD)
register(*QUESTIONS)
