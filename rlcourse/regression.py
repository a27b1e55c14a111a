r"""Linear regression and regularisation: the toolkit of function approximation.

Both lectures move from tables to functions that are *linear in their
weights*, :math:`\hat y = \sum_i w_i f_i(x)`.  Stack the features of ``n``
samples as the rows of a design matrix ``X`` (shape ``(n, d)``) and the
targets as ``y`` (shape ``(n,)``); every function here then works on the
pair ``(X, y)`` and returns weights ``w`` (shape ``(d,)``) with
``X @ w`` the fitted values.

====================================================  ==============================
problem                                               function
====================================================  ==============================
features :math:`1, x, \dots, x^K`                     :func:`polynomial_features`
the lecture's cubic "coverage" basis in ``(x, y)``    :func:`coverage_features`
:math:`\min_w \|Xw - y\|^2`                           :func:`least_squares`
the same by gradient descent                          :func:`gradient_descent`
the same one sample at a time (LMS)                   :func:`lms`
:math:`\min_w \|Xw - y\|^2 + \lambda \|w\|_2^2`       :func:`ridge`
:math:`\min_w \|Xw - y\|^2 + \lambda \|w\|_1`         :func:`lasso_ista`
====================================================  ==============================

Notation.  The package writes ``X w ~ y``.  The Tseng lecture writes the
features as ``F`` and the weights as ``W`` (``W = (F^T F)^{-1} F^T Y``),
the Righetti lecture writes ``X a = Y`` with polynomial coefficients
``a``; all three are the same equation.

The objectives are *sums* of squares, not means, exactly as the lectures
write them, so a regularisation weight ``lam`` is measured against a loss
that grows with the number of samples: the same ``lam`` regularises less
when there is more data.

The iterative solvers return a frozen :class:`IterativeResult` with the
weights, the number of iterations, whether the stopping rule was met, and
the objective at every iterate.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
import scipy.linalg
import scipy.linalg.lapack

from rlcourse._checks import check_count, check_generator, check_real
from rlcourse._results import ConvergenceWarning, frozen_result

__all__ = [
    "COVERAGE_TERMS",
    "IterativeResult",
    "coverage_features",
    "gradient_descent",
    "lasso_ista",
    "lasso_objective",
    "lasso_optimality_violation",
    "least_squares",
    "lipschitz_constant",
    "lms",
    "polynomial_features",
    "ridge",
    "soft_threshold",
]

#: Names of the columns of :func:`coverage_features`, in the lecture's order
#: ``w0 .. w9``.
COVERAGE_TERMS: tuple[str, ...] = ("1", "x", "x^2", "x^3", "xy", "xy^2", "x^2y", "y", "y^2", "y^3")


@dataclass(frozen=True, eq=False)
class IterativeResult:
    """Result of :func:`gradient_descent`, :func:`lasso_ista` and :func:`lms`.

    Attributes
    ----------
    w : ndarray, shape (d,)
        The last iterate.
    iterations : int
        Number of updates performed: gradient steps for
        :func:`gradient_descent` and :func:`lasso_ista`, *epochs* (passes
        over the data) for :func:`lms`.
    converged : bool
        Whether the solver's stopping rule was met (see each solver).
    objective : ndarray, shape (iterations + 1,)
        The objective at every iterate, starting with the initial weights:
        ``objective[0]`` is the value at ``w0`` and ``objective[-1]`` the
        value at ``w``.
    step : float
        The step size used (``alpha`` for :func:`lms`).
    """

    w: np.ndarray
    iterations: int
    converged: bool
    objective: np.ndarray
    step: float


# ----------------------------------------------------------------------
# Features
# ----------------------------------------------------------------------


def polynomial_features(x: Any, degree: int) -> np.ndarray:
    r"""The polynomial design matrix with columns :math:`1, x, x^2, \dots, x^K`.

    Row ``i`` is :math:`[1, x_i, x_i^2, \dots, x_i^K]`, the matrix of the
    Righetti lecture (a Vandermonde matrix with increasing powers), so that
    ``polynomial_features(x, K) @ a`` evaluates
    :math:`\sum_{k=0}^K a_k x_i^k`.

    Parameters
    ----------
    x : array_like, shape (n,)
        Sample points.
    degree : int
        Highest power ``K >= 0``; the result has ``K + 1`` columns.

    Returns
    -------
    ndarray, shape (n, degree + 1)

    Examples
    --------
    >>> polynomial_features([1.0, 2.0, 3.0], 2).tolist()
    [[1.0, 1.0, 1.0], [1.0, 2.0, 4.0], [1.0, 3.0, 9.0]]
    """
    x = _as_vector(x, "x")
    degree = check_count(degree, "degree", minimum=0)
    return np.vander(x, degree + 1, increasing=True)


def coverage_features(x: Any, y: Any) -> np.ndarray:
    r"""The 10-term cubic basis of the lecture's coverage example.

    The Tseng lecture fits a "coverage function" over a 2-D area with

    .. math::

        Y = w_0 + w_1 x + w_2 x^2 + w_3 x^3 + w_4 xy + w_5 xy^2 + w_6 x^2 y
            + w_7 y + w_8 y^2 + w_9 y^3,

    so the columns are, in this order (also :data:`COVERAGE_TERMS`):
    ``1, x, x^2, x^3, xy, xy^2, x^2y, y, y^2, y^3``.  These are all the
    monomials :math:`x^i y^j` with :math:`i + j \le 3`.

    Parameters
    ----------
    x, y : array_like, shape (n,)
        Coordinates of the sample points.

    Returns
    -------
    ndarray, shape (n, 10)

    Examples
    --------
    >>> coverage_features([2.0], [3.0]).tolist()
    [[1.0, 2.0, 4.0, 8.0, 6.0, 18.0, 12.0, 3.0, 9.0, 27.0]]
    >>> dict(zip(COVERAGE_TERMS, coverage_features([2.0], [3.0])[0].tolist()))["x^2y"]
    12.0
    """
    x = _as_vector(x, "x")
    y = _as_vector(y, "y")
    if x.shape != y.shape:
        raise ValueError(f"x and y must have the same length; got {x.size} and {y.size}")
    one = np.ones_like(x)
    return np.column_stack([one, x, x**2, x**3, x * y, x * y**2, x**2 * y, y, y**2, y**3])


# ----------------------------------------------------------------------
# Closed forms
# ----------------------------------------------------------------------


def least_squares(X: Any, y: Any, method: Literal["lstsq", "normal"] = "lstsq") -> np.ndarray:
    r"""Weights minimising :math:`\|Xw - y\|^2`.

    Setting the gradient :math:`2 X^\top X w - 2 X^\top y` to zero gives the
    *normal equations* :math:`X^\top X w = X^\top y`, i.e. the lectures'
    pseudo-inverse solution :math:`w = (X^\top X)^{-1} X^\top y`.

    Parameters
    ----------
    X : array_like, shape (n, d)
        Design matrix.
    y : array_like, shape (n,)
        Targets.
    method : {"lstsq", "normal"}
        How to solve:

        ``"lstsq"`` (default)
            :func:`numpy.linalg.lstsq`, an SVD of ``X`` itself.  Its error
            grows with the condition number :math:`\kappa(X)`.  It works for
            any ``X``: if the columns are linearly dependent it returns the
            minimum-norm solution :math:`X^+ y` (the Moore-Penrose
            pseudo-inverse).  Use it unless you have a reason not to.
        ``"normal"``
            Form :math:`X^\top X` and solve the normal equations with a
            Cholesky factorisation.  Cheaper when ``n >> d`` (one pass over
            the data, then a ``d x d`` solve), and fine for well-conditioned
            features, but :math:`\kappa(X^\top X) = \kappa(X)^2`: forming
            the product *squares the condition number*, so about twice as
            many digits are lost.  With :math:`\kappa(X) \approx 7 \cdot 10^5`
            (a degree-8 polynomial at 200 points of ``[0, 1]``) the stable
            solver recovers the coefficients to about eleven digits, the
            normal equations to about five; at degree 12 the Cholesky
            factorisation fails altogether.  Requires linearly independent
            columns.

    Returns
    -------
    w : ndarray, shape (d,)

    Raises
    ------
    ValueError
        For mismatched shapes, non-finite data, an unknown ``method``, or
        (``"normal"``) a matrix :math:`X^\top X` that is not numerically
        positive definite.

    Examples
    --------
    Three points on the line ``y = 1 + 2x``:

    >>> X = polynomial_features([0.0, 1.0, 2.0], 1)
    >>> np.round(least_squares(X, [1.0, 3.0, 5.0]), 10).tolist()
    [1.0, 2.0]
    >>> np.round(least_squares(X, [1.0, 3.0, 5.0], method="normal"), 10).tolist()
    [1.0, 2.0]
    """
    X, y = _check_data(X, y)
    if method == "lstsq":
        w, *_ = np.linalg.lstsq(X, y, rcond=None)
        return w
    if method == "normal":
        return _spd_solve(
            X.T @ X,
            X.T @ y,
            "X^T X",
            "the columns of X are linearly dependent (or nearly so); use method='lstsq' or ridge",
        )
    raise ValueError(f"method must be 'lstsq' or 'normal'; got {method!r}")


def ridge(X: Any, y: Any, lam: float) -> np.ndarray:
    r"""Ridge regression (L2 regularisation): minimise :math:`\|Xw - y\|^2 + \lambda \|w\|_2^2`.

    The closed form :math:`w = (X^\top X + \lambda I)^{-1} X^\top y`, solved
    with a Cholesky factorisation.  For ``lam > 0`` the matrix is positive
    definite, so ridge has a unique solution even when the columns of
    ``X`` are dependent.

    **Every weight is penalised, including the one of a constant column**
    (the intercept), as in the lecture's :math:`\min (Y - WX)^2 + \lambda
    |W|^2`.  A penalised intercept pulls the mean prediction towards zero.
    To leave it free, centre the data: drop the constant column, subtract
    the column means from ``X`` and the mean from ``y``, fit, and set the
    intercept to ``mean(y) - mean(X, axis=0) @ w``.

    Parameters
    ----------
    X : array_like, shape (n, d)
        Design matrix.
    y : array_like, shape (n,)
        Targets.
    lam : float
        Regularisation weight :math:`\lambda \ge 0`.  ``lam = 0`` is
        least squares by the normal equations.

    Returns
    -------
    w : ndarray, shape (d,)

    Examples
    --------
    One feature, one sample: :math:`w = x y / (x^2 + \lambda)`:

    >>> ridge([[2.0]], [4.0], lam=4.0).tolist()   # 2 * 4 / (4 + 4)
    [1.0]
    >>> ridge([[2.0]], [4.0], lam=0.0).tolist()   # least squares
    [2.0]
    """
    X, y = _check_data(X, y)
    lam = check_real(lam, "lam", 0)
    A = X.T @ X + lam * np.eye(X.shape[1])
    return _spd_solve(
        A,
        X.T @ y,
        "X^T X + lam I",
        "with lam = 0 the columns of X must be linearly independent; use lam > 0 or least_squares",
    )


# ----------------------------------------------------------------------
# The pieces of ISTA
# ----------------------------------------------------------------------


def soft_threshold(z: Any, threshold: float) -> np.ndarray:
    r"""The soft-thresholding (shrinkage) operator :math:`\tau_\kappa(z)`.

    .. math::

        \tau_\kappa(z) = \operatorname{sign}(z) \max(|z| - \kappa, 0),

    applied elementwise: values within :math:`\kappa` of zero become exactly
    zero, the others move :math:`\kappa` towards zero.  It is the proximal
    operator of :math:`\kappa \|w\|_1`, i.e. the minimiser of
    :math:`\tfrac12 \|w - z\|^2 + \kappa \|w\|_1`.

    Examples
    --------
    >>> soft_threshold([-3.0, -0.5, 0.0, 0.5, 3.0], 1.0).tolist()
    [-2.0, 0.0, 0.0, 0.0, 2.0]
    """
    z = np.asarray(z, dtype=float)
    threshold = check_real(threshold, "threshold", 0)
    return np.sign(z) * np.maximum(np.abs(z) - threshold, 0.0)


def lasso_objective(X: Any, y: Any, w: Any, lam: float) -> float:
    r"""The lasso objective :math:`F(w) = \|Xw - y\|^2 + \lambda \|w\|_1`.

    Examples
    --------
    >>> lasso_objective([[1.0, 0.0], [0.0, 1.0]], [1.0, 2.0], [1.0, 0.0], lam=0.5)
    4.5
    """
    X, y = _check_data(X, y)
    w = _check_weights(w, X.shape[1], "w")
    lam = check_real(lam, "lam", 0)
    r = X @ w - y
    return float(r @ r + lam * np.abs(w).sum())


def lipschitz_constant(X: Any) -> float:
    r"""Lipschitz constant :math:`L = 2 \sigma_{\max}(X)^2` of the gradient of :math:`\|Xw - y\|^2`.

    The gradient :math:`\nabla f(w) = 2 X^\top (Xw - y)` changes by
    :math:`2 X^\top X (w - w')`, whose norm is at most
    :math:`2 \sigma_{\max}(X)^2 \|w - w'\|`, with equality along the top
    right singular vector.  A gradient step of size ``t <= 1/L`` then never
    increases the objective.

    Examples
    --------
    >>> lipschitz_constant([[3.0, 0.0], [0.0, 1.0]])   # sigma_max = 3
    18.0
    """
    X = _as_design(X)
    return float(2.0 * np.linalg.norm(X, 2) ** 2)


def lasso_optimality_violation(X: Any, y: Any, w: Any, lam: float) -> np.ndarray:
    r"""How far ``w`` is from satisfying the lasso optimality conditions, per coordinate.

    ``w`` minimises :math:`F(w) = \|Xw - y\|^2 + \lambda \|w\|_1` exactly
    when :math:`0 \in \partial F(w)`, i.e. with :math:`g = 2 X^\top (Xw - y)`:

    * :math:`g_j = -\lambda \operatorname{sign}(w_j)` where :math:`w_j \ne 0`
      (equivalently :math:`2 x_j^\top (y - Xw) = \lambda \operatorname{sign}(w_j)`);
    * :math:`|g_j| \le \lambda` where :math:`w_j = 0`.

    The returned entry ``j`` is the distance from 0 to the ``j``-th
    component of the subdifferential: :math:`|g_j + \lambda
    \operatorname{sign}(w_j)|` if :math:`w_j \ne 0`, and
    :math:`\max(|g_j| - \lambda, 0)` if :math:`w_j = 0`.  Its maximum is
    :math:`\min_{s \in \partial F(w)} \|s\|_\infty`, the stopping quantity
    of :func:`lasso_ista`.  With ``lam = 0`` it is :math:`|\nabla f(w)|`.

    Returns
    -------
    ndarray, shape (d,)

    Examples
    --------
    With orthonormal columns the lasso solution is the soft-thresholded
    least-squares solution, :math:`w = \tau_{\lambda/2}(X^\top y)`:

    >>> X, y = np.eye(2), np.array([3.0, 0.2])
    >>> w = soft_threshold(X.T @ y, 0.5)            # lam = 1
    >>> w.tolist(), lasso_optimality_violation(X, y, w, lam=1.0).tolist()
    ([2.5, 0.0], [0.0, 0.0])
    >>> lasso_optimality_violation(X, y, [3.0, 0.2], lam=1.0).tolist()
    [1.0, 1.0]
    """
    X, y = _check_data(X, y)
    w = _check_weights(w, X.shape[1], "w")
    lam = check_real(lam, "lam", 0)
    return _violation(w, 2.0 * X.T @ (X @ w - y), lam)


def _violation(w: np.ndarray, grad: np.ndarray, lam: float) -> np.ndarray:
    return np.where(w != 0.0, np.abs(grad + lam * np.sign(w)), np.maximum(np.abs(grad) - lam, 0.0))


# ----------------------------------------------------------------------
# Iterative solvers
# ----------------------------------------------------------------------


def lasso_ista(
    X: Any,
    y: Any,
    lam: float,
    step: float | None = None,
    tol: float = 1e-6,
    max_iter: int = 100_000,
    *,
    w0: Any = None,
) -> IterativeResult:
    r"""Lasso (L1 regularisation) by ISTA, the Iterative Shrinkage-Thresholding Algorithm.

    Minimises :math:`F(w) = \|Xw - y\|^2 + \lambda \|w\|_1` with the
    iteration exactly as the Tseng lecture writes it:

    .. math::

        w_{k+1} = \tau_{\lambda t}\big(w_k - 2t X^\top (X w_k - y)\big),

    a gradient step on the smooth part :math:`\|Xw - y\|^2` (gradient
    :math:`2 X^\top (Xw - y)`) followed by the soft threshold
    :func:`soft_threshold` at level :math:`\lambda t`.  The threshold sets
    small weights to exactly zero, which is why the L1 penalty *selects
    features*.

    Step size.  By default :math:`t = 1/L` with
    :math:`L = 2 \sigma_{\max}(X)^2` (:func:`lipschitz_constant`).  For any
    :math:`t \le 1/L` every iteration minimises a quadratic upper bound of
    ``F``, so **the objective never increases**, and
    :math:`F(w_k) - F^* \le \|w_0 - w^*\|^2 / (2tk)` (Beck & Teboulle,
    2009); for :math:`t > 2/L` the iteration can diverge.

    Stopping rule and what ``tol`` guarantees.  At every iterate the
    violation of the optimality conditions,
    ``max(lasso_optimality_violation(X, y, w, lam))``, is computed (it
    needs only the gradient, which the next step uses anyway).  The
    iteration stops as soon as it is ``<= tol``.  Then some subgradient
    :math:`s \in \partial F(w)` has :math:`\|s\|_\infty \le tol`, so for
    every minimiser :math:`w^*`, by convexity,
    :math:`F(w) - F^* \le tol \cdot \|w - w^*\|_1`.  ``tol`` is absolute,
    in the units of the gradient :math:`2X^\top(Xw - y)`.

    The penalty applies to *every* weight, including the intercept (see
    :func:`ridge` for how to centre the data instead).

    Parameters
    ----------
    X : array_like, shape (n, d)
        Design matrix.
    y : array_like, shape (n,)
        Targets.
    lam : float
        Regularisation weight :math:`\lambda \ge 0`.  ``lam = 0`` is
        :func:`gradient_descent`.  For :math:`\lambda \ge 2\|X^\top y\|_\infty`
        the solution is ``w = 0``.
    step : float, optional
        Step size ``t > 0``; default ``1 / lipschitz_constant(X)``.
    tol : float
        Tolerance of the stopping rule (see above), ``>= 0``.
    max_iter : int
        Maximum number of iterations.  If the rule is not met within it,
        the result has ``converged=False`` and a
        :class:`~rlcourse.dp.ConvergenceWarning` is issued.
    w0 : array_like, shape (d,), optional
        Starting weights (default zero); pass the solution for a nearby
        ``lam`` to follow a regularisation path quickly ("warm start").

    Returns
    -------
    IterativeResult
        ``objective[k]`` is :math:`F(w_k)`, from ``w0`` to the returned
        ``w``.

    Raises
    ------
    ValueError
        For bad input (shapes, non-finite data, negative ``lam``,
        non-positive ``step``), or if the iteration diverges because
        ``step`` is too large.

    Examples
    --------
    Orthonormal columns: the solution is :math:`\tau_{\lambda/2}(X^\top y)`,
    reached in one step of size 1/2 (here ``1/L``):

    >>> X, y = np.eye(3), np.array([3.0, -0.2, 1.0])
    >>> result = lasso_ista(X, y, lam=1.0)
    >>> result.w.tolist(), result.iterations, result.converged, result.step
    ([2.5, 0.0, 0.5], 1, True, 0.5)
    >>> result.objective.tolist()   # F(0) = 10.04, F(w) = 0.25 + 0.04 + 0.25 + 3
    [10.04, 3.54]
    """
    X, y = _check_data(X, y)
    lam = check_real(lam, "lam", 0)
    return _proximal_gradient(X, y, lam, step, tol, max_iter, w0, "lasso_ista")


def gradient_descent(
    X: Any,
    y: Any,
    step: float | None = None,
    tol: float = 1e-6,
    max_iter: int = 100_000,
    *,
    w0: Any = None,
) -> IterativeResult:
    r"""Least squares by batch gradient descent: :math:`w \leftarrow w - 2t X^\top (Xw - y)`.

    Each step moves against the gradient of :math:`\|Xw - y\|^2`, summed
    over all samples.  The lectures write the same iteration for
    :math:`E = \tfrac12 \|y - Xw\|^2`, :math:`w \leftarrow w - \alpha
    \nabla E = w + \alpha X^\top (y - Xw)` (Tseng) and
    :math:`\omega \leftarrow \omega + 2\eta \sum_i (y_i - f(x_i, \omega))
    \partial f / \partial \omega` (Righetti): the factor 2 is only a
    rescaling of the step, :math:`\alpha = 2t`, :math:`\eta = t`.

    This is :func:`lasso_ista` with ``lam = 0`` (the soft threshold at 0 is
    the identity), with the same default step :math:`t = 1/L`, the same
    monotone decrease of the objective, and the same stopping rule: stop
    when :math:`\|2X^\top(Xw - y)\|_\infty \le tol`.  For a full-rank ``X``
    this bounds the distance to the solution:
    :math:`\|w - w^*\|_2 \le \sqrt{d}\, tol / (2\sigma_{\min}(X)^2)`.
    The iterates converge linearly, with rate
    :math:`1 - \sigma_{\min}^2/\sigma_{\max}^2` per step at ``t = 1/L``:
    gradient descent is slow on ill-conditioned features.

    Parameters
    ----------
    X, y, step, tol, max_iter, w0
        As for :func:`lasso_ista`.

    Returns
    -------
    IterativeResult
        ``objective[k]`` is :math:`\|Xw_k - y\|^2`.

    Examples
    --------
    >>> X = polynomial_features([0.0, 1.0, 2.0], 1)
    >>> result = gradient_descent(X, [1.0, 3.0, 5.0], tol=1e-10)
    >>> np.round(result.w, 8).tolist(), result.converged
    ([1.0, 2.0], True)
    """
    X, y = _check_data(X, y)
    return _proximal_gradient(X, y, 0.0, step, tol, max_iter, w0, "gradient_descent")


def _proximal_gradient(
    X: np.ndarray,
    y: np.ndarray,
    lam: float,
    step: float | None,
    tol: float,
    max_iter: int,
    w0: Any,
    name: str,
) -> IterativeResult:
    """The shared loop of ISTA and gradient descent (``lam = 0``)."""
    d = X.shape[1]
    if step is None:
        L = lipschitz_constant(X)
        t = 1.0 / L if L > 0 else 1.0  # X == 0: any step is exact
    else:
        t = check_real(step, "step", 0, low_open=True)
    tol = check_real(tol, "tol", 0)
    max_iter = check_count(max_iter, "max_iter", minimum=1)
    w = np.zeros(d) if w0 is None else _check_weights(w0, d, "w0").copy()

    r = X @ w - y
    grad = 2.0 * (X.T @ r)
    objective = [float(r @ r + lam * np.abs(w).sum())]
    converged = False
    k = 0
    while True:
        if _violation(w, grad, lam).max() <= tol:
            converged = True
            break
        if k == max_iter:
            break
        z = w - t * grad
        w = np.sign(z) * np.maximum(np.abs(z) - lam * t, 0.0)
        r = X @ w - y
        grad = 2.0 * (X.T @ r)
        objective.append(float(r @ r + lam * np.abs(w).sum()))
        k += 1
        if not np.isfinite(objective[-1]):
            raise ValueError(
                f"{name} diverged after {k} iterations: step={t:g} is too large "
                f"(a step <= 1/L = {1.0 / lipschitz_constant(X):.6g} never increases the objective)"
            )
    if not converged:
        warnings.warn(
            f"{name} stopped after max_iter={max_iter} iterations; the optimality violation is "
            f"{_violation(w, grad, lam).max():.3g} > tol={tol:g}",
            ConvergenceWarning,
            stacklevel=3,
        )
    return _result(w, k, converged, objective, t)


def lms(
    X: Any,
    y: Any,
    alpha: float,
    n_epochs: int,
    rng: np.random.Generator | int,
    *,
    w0: Any = None,
    tol: float = 1e-10,
) -> IterativeResult:
    r"""Online least squares: the least-mean-squares (LMS, Widrow-Hoff) rule.

    Visits the samples one at a time and, for each, takes a gradient step
    on its own squared error :math:`\tfrac12 (y_i - x_i^\top w)^2`:

    .. math::

        w \leftarrow w + \alpha\, (y_i - x_i^\top w)\, x_i .

    This is the lecture's "online approach: gradient descent (online
    least-squares)", and the update that feature-based Q-learning applies
    with the TD target in place of :math:`y_i`.

    Order.  Each epoch visits every sample once, in the order
    ``rng.permutation(n)`` (a fresh permutation per epoch, drawn from
    ``rng``), so the same seed gives the same run.

    Convergence.  On *consistent* data (some ``w*`` with ``X w* = y``) and
    with :math:`0 < \alpha \|x_i\|^2 < 2` for every sample, each update
    moves ``w`` towards the hyperplane :math:`x_i^\top w = y_i` without
    moving away from ``w*``, and ``w`` converges to ``w*`` (to the
    solution nearest ``w0`` if there are several).  On noisy data a
    constant step does **not** converge to the least-squares solution:
    the iterate keeps fluctuating in a neighbourhood whose size shrinks
    with :math:`\alpha` (a decreasing step would be needed), so
    ``converged=False`` is normal there and no warning is issued.

    Stopping rule.  The run stops early when one whole epoch changes no
    weight by more than ``tol`` (sup norm); ``converged`` says whether that
    happened.  A small change per epoch indicates, but does not prove,
    closeness to the limit.

    Parameters
    ----------
    X : array_like, shape (n, d)
        Design matrix (row ``i`` is :math:`x_i`).
    y : array_like, shape (n,)
        Targets.
    alpha : float
        Step size (learning rate) ``> 0``.
    n_epochs : int
        Maximum number of passes over the data, ``>= 1``.
    rng : numpy.random.Generator or int
        Source of the visiting order (an int is a seed).
    w0 : array_like, shape (d,), optional
        Starting weights (default zero).
    tol : float
        Early-stopping threshold on the change of ``w`` over an epoch.

    Returns
    -------
    IterativeResult
        ``iterations`` counts epochs; ``objective[k]`` is
        :math:`\|Xw - y\|^2` after ``k`` epochs; ``step`` is ``alpha``.

    Raises
    ------
    ValueError
        For bad input, or if the weights overflow (``alpha`` too large).

    Examples
    --------
    Consistent data on the line ``y = 1 + 2x``:

    >>> X = polynomial_features([0.0, 0.5, 1.0], 1)
    >>> result = lms(X, X @ [1.0, 2.0], alpha=0.5, n_epochs=500, rng=0)
    >>> np.round(result.w, 6).tolist(), result.converged
    ([1.0, 2.0], True)
    """
    X, y = _check_data(X, y)
    alpha = check_real(alpha, "alpha", 0, low_open=True)
    n_epochs = check_count(n_epochs, "n_epochs", minimum=1)
    rng = check_generator(rng)
    tol = check_real(tol, "tol", 0)
    n, d = X.shape
    w = np.zeros(d) if w0 is None else _check_weights(w0, d, "w0").copy()

    def sse(w: np.ndarray) -> float:
        r = X @ w - y
        return float(r @ r)

    objective = [sse(w)]
    converged = False
    epochs = 0
    with np.errstate(over="ignore", invalid="ignore"):
        for epochs in range(1, n_epochs + 1):
            before = w.copy()
            for i in rng.permutation(n):
                w += alpha * (y[i] - X[i] @ w) * X[i]
            objective.append(sse(w))
            if not np.all(np.isfinite(w)) or not np.isfinite(objective[-1]):
                worst = float(alpha * np.max(np.sum(X**2, axis=1)))
                raise ValueError(
                    f"lms diverged in epoch {epochs}: alpha={alpha:g} is too large "
                    f"(alpha * max_i ||x_i||^2 = {worst:.3g}; it must be below 2)"
                )
            if np.max(np.abs(w - before)) <= tol:
                converged = True
                break
    return _result(w, epochs, converged, objective, alpha)


def _result(w: np.ndarray, k: int, converged: bool, objective: list[float], step: float) -> IterativeResult:
    return frozen_result(
        IterativeResult, w=w, iterations=k, converged=converged, objective=np.array(objective), step=float(step)
    )


# ----------------------------------------------------------------------
# Validation
# ----------------------------------------------------------------------


def _as_float(x: Any, name: str) -> np.ndarray:
    try:
        return np.array(x, dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise ValueError(f"{name} must be a numeric array: {err}") from None


def _first_bad(a: np.ndarray, name: str) -> None:
    bad = np.argwhere(~np.isfinite(a))
    if bad.size:
        where = ", ".join(str(int(i)) for i in bad[0])
        raise ValueError(f"{name} contains NaN or infinite values (first at {name}[{where}] = {a[tuple(bad[0])]})")


def _as_vector(x: Any, name: str) -> np.ndarray:
    x = _as_float(x, name)
    if x.ndim != 1:
        raise ValueError(f"{name} must be a 1-D array; got shape {x.shape}")
    _first_bad(x, name)
    return x


def _as_design(X: Any) -> np.ndarray:
    X = _as_float(X, "X")
    if X.ndim != 2 or X.shape[0] == 0 or X.shape[1] == 0:
        raise ValueError(f"X must be a 2-D array of shape (n_samples, n_features) with n, d >= 1; got shape {X.shape}")
    _first_bad(X, "X")
    return X


def _check_data(X: Any, y: Any) -> tuple[np.ndarray, np.ndarray]:
    X = _as_design(X)
    y = _as_float(y, "y")
    if y.ndim != 1:
        raise ValueError(f"y must be a 1-D array of targets; got shape {y.shape}")
    if y.shape[0] != X.shape[0]:
        raise ValueError(f"X and y do not match: X has {X.shape[0]} rows (samples), y has {y.shape[0]} entries")
    _first_bad(y, "y")
    return X, y


def _check_weights(w: Any, d: int, name: str) -> np.ndarray:
    w = _as_float(w, name)
    if w.shape != (d,):
        raise ValueError(f"{name} must have shape ({d},), one weight per column of X; got shape {w.shape}")
    _first_bad(w, name)
    return w


def _spd_solve(A: np.ndarray, b: np.ndarray, what: str, hint: str) -> np.ndarray:
    """Solve ``A x = b`` for symmetric positive definite ``A`` by Cholesky.

    Refuses a matrix whose Cholesky factorisation fails or whose estimated
    reciprocal condition number (LAPACK ``dpocon``) is below machine
    epsilon: its solution would have no correct digits.
    """
    try:
        c, lower = scipy.linalg.cho_factor(A, lower=True, check_finite=False)
    except np.linalg.LinAlgError:
        raise ValueError(f"{what} is not (numerically) positive definite: {hint}") from None
    rcond, info = scipy.linalg.lapack.dpocon(c, np.linalg.norm(A, 1), uplo="L")
    if info != 0 or rcond < np.finfo(float).eps:
        raise ValueError(
            f"{what} is not (numerically) positive definite (reciprocal condition number "
            f"{rcond:.1e} < machine epsilon): {hint}"
        )
    return scipy.linalg.cho_solve((c, lower), b, check_finite=False)
