r"""Trajectory optimisation by sampling: single shooting, the sampled gradient, MPPI, CEM, and LQR.

The Righetti lecture's objective: choose the controls :math:`u_0, \dots,
u_{N-1}` that minimise

.. math::

    J(u) = \sum_{n=0}^{N-1} l(x_n, u_n) + l_N(x_N), \qquad x_{n+1} = f(x_n, u_n),

where :math:`f` may be any simulator.  *Single shooting* treats :math:`J` as
a function of the controls alone (the states follow from :math:`x_0`), and
"trajectory optimisation can also be sampling based": perturb the control
sequence, measure the cost, move.  In the reward notation of the Tseng
lecture the same problem maximises :math:`\sum_n r(x_n, u_n)` with
:math:`r = -l`; this module speaks in costs, like the lecture it follows.

==========================================  ==========================================================
piece                                       what it is
==========================================  ==========================================================
:func:`rollout`                             the states :math:`x_0, \dots, x_N` of a control sequence
:func:`shooting_cost`                       :math:`J(u)`, the single-shooting objective
:func:`rollout_costs`                       :math:`J` of each of ``K`` sampled sequences (loop, or batch)
:func:`sampled_gradient`                    the lecture's estimate of :math:`\nabla J` from ``K`` perturbations
:func:`shooting_descent`                    :math:`\bar u \leftarrow \bar u - \alpha \hat\nabla J(\bar u)`, repeated
:func:`cem`                                 the cross-entropy method: refit a Gaussian to the best samples
:func:`mppi`                                model predictive path integral control (receding horizon)
:func:`mppi_weights`                        its weights :math:`w_k \propto e^{-J_k/\lambda}` of the sampled sequences
:func:`lqr`                                 finite-horizon Riccati recursion, the exact answer for LQ problems
:func:`pendulum_model`                      the package's pendulum as ``f(x, u)`` and ``l(x, u)``
:func:`simulator`                           a Gymnasium env whose state can be set, as ``f`` and ``l``
:func:`gym_pendulum_model`                  Gymnasium's ``Pendulum-v1`` equations, vectorised
==========================================  ==========================================================

**Shapes.**  A state is a vector ``x`` of shape ``(n,)``; a control sequence
``u`` has shape ``(N,)`` (one number per step, as for the pendulum) or
``(N, m)``; ``f(x, u[n])`` returns the next state, ``l(x, u[n])`` a number,
``l_N(x)`` a number (``final_cost=None`` means :math:`l_N = 0`).

**The fast path.**  MPPI and CEM evaluate hundreds of sampled sequences per
step.  :func:`rollout_costs` is where the choice is made: by default a
Python loop over the samples, each one a :func:`shooting_cost`; with
``vectorised=True`` the private twin ``_rollout_batch`` calls ``f`` and
``l`` once per time step on all samples at once (they must then accept a
leading batch axis: ``f(X, U)`` with ``X`` of shape ``(K, n)``).  The two
perform the same floating-point operations in the same order, so with the
elementwise models of this module they give the same bits (a test checks
it); ``python -m benchmarks.trajopt`` measures the speed-up.

**What is portable.**  :func:`rollout`, :func:`shooting_cost` and the
batch twin add the stage costs in time order and use only the operations
of ``f`` and ``l``; the models here use elementwise arithmetic, ``sin``,
``clip`` and ``mod``, which give the same bits on every machine except that
float64 ``sin`` and ``exp`` may differ in the last bit on CPUs with
AVX-512.  :func:`mppi`'s weights use ``exp``; its weighted average and
:func:`cem`'s refit are elementwise sums in a fixed order (no BLAS).
:func:`lqr` solves small linear systems (LAPACK) and is exact only to
rounding.  A swing-up is chaotic, so a last-bit difference can change a
long MPPI run visibly: chapters show what is robust (the angle reached,
returns over seeds), not one run's digits.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from rlcourse._checks import check_array, check_callable, check_count, check_generator, check_positive
from rlcourse._results import frozen_result

__all__ = [
    "LQRResult",
    "MPPIResult",
    "TrajectoryResult",
    "cem",
    "gym_pendulum_model",
    "lqr",
    "mppi",
    "mppi_weights",
    "pendulum_model",
    "rollout",
    "rollout_costs",
    "sampled_gradient",
    "shooting_cost",
    "shooting_descent",
    "simulator",
]

#: A simulator ``f(x, u) -> x'`` or a stage cost ``l(x, u) -> float``.
Model = Callable[[np.ndarray, Any], Any]

_F = "a function f(x, u) -> x' (the dynamics, or a simulator)"
_COST = "a function cost(x, u) -> float (the stage cost l)"
_FINAL = "a function final_cost(x) -> float (the final cost l_N) or None"


# ----------------------------------------------------------------------
# The single-shooting objective
# ----------------------------------------------------------------------


def rollout(f: Model, x0: Any, u: Any) -> np.ndarray:
    r"""The states of a control sequence: :math:`x_{n+1} = f(x_n, u_n)` from :math:`x_0`.

    Parameters
    ----------
    f : callable
        ``f(x, u_n) -> x'``, the dynamics or any simulator.
    x0 : array_like, shape (n,)
        The initial state.
    u : array_like, shape (N,) or (N, m)
        The controls, one per step.

    Returns
    -------
    states : ndarray, shape (N + 1, n)
        :math:`x_0, \dots, x_N`.

    Examples
    --------
    A double integrator (position, velocity) pushed for two steps of 0.1 s:

    >>> f = lambda x, u: np.array([x[0] + 0.1 * x[1], x[1] + 0.1 * u])
    >>> rollout(f, [0.0, 0.0], [1.0, 1.0]).round(3).tolist()
    [[0.0, 0.0], [0.0, 0.1], [0.01, 0.2]]
    """
    f = check_callable(f, "f", _F)
    x0, u = _check_x0(x0), _check_u(u, "u")
    states = np.empty((len(u) + 1, x0.size))
    states[0] = x0
    for n in range(len(u)):
        states[n + 1] = _next_state(f, states[n], u[n])
    return states


def shooting_cost(f: Model, cost: Model, final_cost: Callable[[np.ndarray], Any] | None, x0: Any, u: Any) -> float:
    r"""The single-shooting objective :math:`J(u) = \sum_{n=0}^{N-1} l(x_n, u_n) + l_N(x_N)`.

    The states come from :func:`rollout`; the stage costs are added in time
    order, then the final cost.

    Parameters
    ----------
    f : callable
        ``f(x, u_n) -> x'``.
    cost : callable
        ``cost(x, u_n) -> float``, the stage cost :math:`l`.
    final_cost : callable or None
        ``final_cost(x) -> float``, the final cost :math:`l_N`; None for none.
    x0 : array_like, shape (n,)
    u : array_like, shape (N,) or (N, m)

    Returns
    -------
    float

    Examples
    --------
    >>> f = lambda x, u: np.array([x[0] + 0.1 * x[1], x[1] + 0.1 * u])
    >>> cost = lambda x, u: u * u                  # effort
    >>> final = lambda x: 100.0 * (x[0] - 1.0) ** 2  # be at position 1 at the end
    >>> round(shooting_cost(f, cost, final, [0.0, 0.0], [1.0, 1.0]), 4)   # 1 + 1 + 100 * 0.99**2
    100.01
    """
    cost = check_callable(cost, "cost", _COST)
    _check_final(final_cost)
    u = _check_u(u, "u")
    states = rollout(f, x0, u)
    total = 0.0
    for n in range(len(u)):
        total += _number(cost(states[n], u[n]), "cost(x, u)")
    if final_cost is not None:
        total += _number(final_cost(states[-1]), "final_cost(x)")
    return total


def rollout_costs(
    f: Model,
    cost: Model,
    final_cost: Callable[[np.ndarray], Any] | None,
    x0: Any,
    samples: Any,
    *,
    vectorised: bool = False,
) -> np.ndarray:
    r"""The shooting cost :math:`J(v_k)` of each of ``K`` control sequences, all from ``x0``.

    This is the one place where MPPI and CEM choose between the plain loop
    and the fast path.

    Parameters
    ----------
    f, cost, final_cost
        As for :func:`shooting_cost`.
    x0 : array_like, shape (n,)
    samples : array_like, shape (K, N) or (K, N, m)
        ``K`` control sequences.
    vectorised : bool
        False (the default): a loop over the samples, one
        :func:`shooting_cost` each.  True: one call of ``f``, ``cost`` and
        ``final_cost`` per time step on all ``K`` samples at once (states of
        shape ``(K, n)``, controls of shape ``(K,)`` or ``(K, m)``); they must
        accept that leading batch axis, as numpy code usually does.  Both
        give the same bits when ``f`` and ``cost`` are elementwise.

    Returns
    -------
    ndarray, shape (K,)

    Examples
    --------
    >>> f, cost = pendulum_model()
    >>> V = np.random.default_rng(0).uniform(-5, 5, size=(8, 20))    # 8 sequences of 20 controls
    >>> loop = rollout_costs(f, cost, None, [0.0, 0.0], V)
    >>> bool(np.array_equal(loop, rollout_costs(f, cost, None, [0.0, 0.0], V, vectorised=True)))
    True
    """
    f = check_callable(f, "f", _F)
    cost = check_callable(cost, "cost", _COST)
    _check_final(final_cost)
    x0 = _check_x0(x0)
    samples = check_array(samples, "samples", ndim=(2, 3), what="K control sequences, shape (K, N) or (K, N, m)")
    if vectorised:
        return _rollout_batch(f, cost, final_cost, x0, samples)[1]
    return np.array([shooting_cost(f, cost, final_cost, x0, v) for v in samples])


def _rollout_batch(f: Model, cost: Model, final_cost, x0: np.ndarray, samples: np.ndarray):
    """Fast twin of :func:`rollout` and :func:`shooting_cost` over ``K`` samples: ``(states (K, N+1, n), costs (K,))``.

    The same operations as the loop, in the same order (stage costs added in
    time order into a float64 array, then the final cost), so elementwise
    models give the same bits.
    """
    K, N = samples.shape[:2]
    states = np.empty((K, N + 1, x0.size))
    states[:, 0] = x0
    total = np.zeros(K)
    for n in range(N):
        x, u = states[:, n], samples[:, n]
        total += _batch_values(cost(x, u), K, "cost(X, U)")
        x_next = np.asarray(f(x, u), dtype=np.float64)
        if x_next.shape != (K, x0.size):
            raise ValueError(
                f"with vectorised=True, f(X, U) must return the K next states, shape {(K, x0.size)}; "
                f"got shape {x_next.shape}"
            )
        states[:, n + 1] = x_next
    if final_cost is not None:
        total += _batch_values(final_cost(states[:, N]), K, "final_cost(X)")
    return states, total


# ----------------------------------------------------------------------
# The sampled gradient and descent
# ----------------------------------------------------------------------


def sampled_gradient(
    cost_of_u: Callable[[np.ndarray], Any],
    u_bar: Any,
    *,
    n_samples: int,
    sigma: float,
    rng: np.random.Generator | int,
    antithetic: bool = False,
) -> np.ndarray:
    r"""The lecture's sampling estimate of :math:`\nabla J(\bar u)`, with the correct sign and scale.

    .. math::

        \hat\nabla J(\bar u) = \frac{1}{K\sigma} \sum_{k=1}^{K}
        \big(J(\bar u + \sigma\epsilon_k) - J(\bar u)\big)\,\epsilon_k,
        \qquad \epsilon_k \sim \mathcal N(0, I).

    Why it works: :math:`J(\bar u + \sigma\epsilon) - J(\bar u) = \sigma
    \epsilon^\top \nabla J + \tfrac{\sigma^2}{2}\epsilon^\top H \epsilon +
    O(\sigma^3)` and :math:`E[\epsilon\epsilon^\top] = I`, while the odd
    moments of :math:`\epsilon` vanish; so the estimate is unbiased up to
    :math:`O(\sigma^2)` (exactly unbiased for a quadratic :math:`J`).  Its
    variance has a part that does not shrink with :math:`\sigma`
    (:math:`\epsilon\epsilon^\top\nabla J`, of order :math:`\dim(u)\,
    \|\nabla J\|^2 / K`) and, without antithetic samples, a part of order
    :math:`\sigma^2`.

    With ``antithetic=True`` each direction is used twice, :math:`\pm\epsilon_k`:

    .. math::

        \hat\nabla J(\bar u) = \frac{1}{K\sigma} \sum_{k=1}^{K}
        \frac{J(\bar u + \sigma\epsilon_k) - J(\bar u - \sigma\epsilon_k)}{2}\,\epsilon_k,

    a central difference: the :math:`\sigma^2` term cancels, so for a
    quadratic the only noise left is that of :math:`\epsilon\epsilon^\top`,
    which vanishes at the optimum.  It costs ``2 K`` evaluations of ``J``
    (the plain estimate costs ``K + 1``).

    **What the slide gets wrong.**  It samples :math:`\bar u + \epsilon_n`
    with :math:`\epsilon \sim \mathcal N(0, I)` but divides by :math:`N\sigma`
    (the perturbation must be :math:`\sigma\epsilon_n`), its text lost the
    minus sign of the difference :math:`J(\bar u + \sigma\epsilon_n) -
    J(\bar u)`, and it steps :math:`\bar u \leftarrow \bar u + \alpha
    \nabla`, which climbs the cost; :func:`shooting_descent` subtracts.

    Parameters
    ----------
    cost_of_u : callable
        ``J(u) -> float`` for a control sequence shaped like ``u_bar``
        (for a shooting problem, ``lambda u: shooting_cost(f, l, l_N, x0, u)``).
    u_bar : array_like
        The point :math:`\bar u` (any shape, e.g. ``(N,)`` or ``(N, m)``).
    n_samples : int
        The number ``K >= 1`` of directions :math:`\epsilon_k`.
    sigma : float
        The size :math:`\sigma > 0` of the perturbations.
    rng : numpy.random.Generator or int
        Draws the :math:`\epsilon_k` (``rng.standard_normal((K, *u_bar.shape))``).
    antithetic : bool
        Use the pairs :math:`\pm\epsilon_k` (see above).

    Returns
    -------
    ndarray, the shape of ``u_bar``

    Examples
    --------
    On :math:`J(u) = \|u\|^2`, whose gradient at ``(1, -2)`` is ``(2, -4)``,
    the mean of many estimates is close to it:

    >>> J = lambda u: float(u @ u)
    >>> rng = np.random.default_rng(0)
    >>> estimates = [sampled_gradient(J, [1.0, -2.0], n_samples=10, sigma=0.1, rng=rng) for _ in range(2000)]
    >>> np.mean(estimates, axis=0).round(1).tolist()
    [2.0, -4.0]
    """
    cost_of_u = check_callable(cost_of_u, "cost_of_u", "a function cost_of_u(u) -> float")
    u_bar = check_array(u_bar, "u_bar", ndim=(1, 2), what="a control sequence of shape (N,) or (N, m)")
    n_samples = check_count(n_samples, "n_samples")
    sigma = check_positive(sigma, "sigma")
    rng = check_generator(rng)
    if not isinstance(antithetic, bool):
        raise TypeError(f"antithetic must be True or False; got {antithetic!r}")
    eps = rng.standard_normal((n_samples, *u_bar.shape))
    grad = np.zeros_like(u_bar)
    if antithetic:
        for e in eps:
            plus = _number(cost_of_u(u_bar + sigma * e), "cost_of_u(u)")
            minus = _number(cost_of_u(u_bar - sigma * e), "cost_of_u(u)")
            grad += 0.5 * (plus - minus) * e
    else:
        base = _number(cost_of_u(u_bar), "cost_of_u(u)")
        for e in eps:
            grad += (_number(cost_of_u(u_bar + sigma * e), "cost_of_u(u)") - base) * e
    return grad / (n_samples * sigma)


@dataclass(frozen=True, eq=False)
class TrajectoryResult:
    """Result of :func:`shooting_descent` and :func:`cem`.

    Attributes
    ----------
    u : ndarray, shape (N,) or (N, m)
        The control sequence found (for CEM, the mean of the last Gaussian).
    states : ndarray, shape (N + 1, n)
        Its rollout from ``x0``.
    cost : float
        Its shooting cost :math:`J(u)`.
    cost_history : ndarray, shape (iterations + 1,)
        :math:`J` of the iterate before the first iteration and after each one.
    iterations : int
        Number of iterations performed.
    """

    u: np.ndarray
    states: np.ndarray
    cost: float
    cost_history: np.ndarray
    iterations: int


def _trajectory_result(f: Model, x0: np.ndarray, u: np.ndarray, history: list[float]) -> TrajectoryResult:
    """The result of a run whose last control sequence is ``u``, with the costs ``history`` (one per iterate)."""
    return frozen_result(
        TrajectoryResult,
        u=u,
        states=rollout(f, x0, u),
        cost=history[-1],
        cost_history=np.array(history),
        iterations=len(history) - 1,
    )


def shooting_descent(
    f: Model,
    cost: Model,
    final_cost: Callable[[np.ndarray], Any] | None,
    x0: Any,
    u0: Any,
    *,
    alpha: float,
    n_iters: int,
    n_samples: int,
    sigma: float,
    rng: np.random.Generator | int,
    antithetic: bool = False,
) -> TrajectoryResult:
    r"""Single shooting by sampled gradient descent: :math:`\bar u \leftarrow \bar u - \alpha\,\hat\nabla J(\bar u)`.

    The lecture's algorithm: start with a control guess :math:`\bar u`, then
    repeat: sample ``n_samples`` perturbed sequences, estimate the gradient
    with :func:`sampled_gradient`, step *down* the cost.  Only the
    simulator ``f`` is ever called, never a derivative of it.

    Parameters
    ----------
    f, cost, final_cost
        The shooting problem (see :func:`shooting_cost`).
    x0 : array_like, shape (n,)
    u0 : array_like, shape (N,) or (N, m)
        The initial guess.
    alpha : float
        Step size :math:`> 0`.  For a quadratic :math:`J` with Hessian
        :math:`H` plain gradient descent needs :math:`\alpha < 2 /
        \lambda_{\max}(H)`; the noise of the estimate asks for less.
    n_iters : int
        Number of steps, ``>= 0``.
    n_samples, sigma, antithetic
        Passed to :func:`sampled_gradient`.
    rng : numpy.random.Generator or int

    Returns
    -------
    TrajectoryResult

    Examples
    --------
    A double integrator (position, velocity; steps of 0.1 s) brought from
    position 1 to rest at 0, against the Riccati optimum:

    >>> dt = 0.1
    >>> def f(x, u):
    ...     return np.stack([x[..., 0] + dt * x[..., 1], x[..., 1] + dt * u], axis=-1)
    >>> def cost(x, u):
    ...     return x[..., 0] * x[..., 0] + 0.1 * x[..., 1] * x[..., 1] + 0.1 * u * u
    >>> def final(x):
    ...     return 10.0 * x[..., 0] * x[..., 0] + x[..., 1] * x[..., 1]
    >>> result = shooting_descent(f, cost, final, [1.0, 0.0], np.zeros(20), alpha=0.2, n_iters=50,
    ...                           n_samples=10, sigma=0.1, rng=0, antithetic=True)
    >>> best = lqr([[1, dt], [0, 1]], [[0], [dt]], np.diag([1, 0.1]), [[0.1]], np.diag([10, 1.0]), 20)
    >>> J_star = best.optimal_cost([1.0, 0.0])
    >>> round(J_star, 2), round(float(result.cost_history[0]), 2), bool(result.cost < 1.01 * J_star)
    (9.53, 30.0, True)
    """
    f = check_callable(f, "f", _F)
    x0, u = _check_x0(x0), _check_u(u0, "u0")
    alpha = check_positive(alpha, "alpha")
    n_iters = check_count(n_iters, "n_iters", minimum=0)
    n_samples = check_count(n_samples, "n_samples")
    sigma = check_positive(sigma, "sigma")
    rng = check_generator(rng)

    def cost_of_u(v: np.ndarray) -> float:
        return shooting_cost(f, cost, final_cost, x0, v)

    history = [cost_of_u(u)]
    for _ in range(n_iters):
        grad = sampled_gradient(cost_of_u, u, n_samples=n_samples, sigma=sigma, rng=rng, antithetic=antithetic)
        u = u - alpha * grad  # down the cost (the slide's "+" would climb it)
        history.append(cost_of_u(u))
    return _trajectory_result(f, x0, u, history)


def cem(
    f: Model,
    cost: Model,
    final_cost: Callable[[np.ndarray], Any] | None,
    x0: Any,
    u0: Any,
    *,
    n_samples: int,
    n_elite: int,
    sigma: float,
    n_iters: int,
    rng: np.random.Generator | int,
    u_min: float | None = None,
    u_max: float | None = None,
    vectorised: bool = False,
) -> TrajectoryResult:
    r"""The cross-entropy method on the shooting cost: sample, keep the best, refit, repeat.

    Keep a Gaussian over control sequences, mean :math:`\mu` (start
    ``u0``) and per-entry standard deviation :math:`s` (start ``sigma``).
    Each iteration draws ``n_samples`` sequences :math:`v_k = \mu + s \odot
    \epsilon_k` (clipped to the control bounds), computes their costs
    :math:`J(v_k)` (:func:`rollout_costs`), and sets :math:`\mu` and
    :math:`s` to the mean and standard deviation of the ``n_elite``
    cheapest ones.  No gradient, no step size: where the shooting gradient
    averages *all* samples weighted by their cost differences, CEM keeps
    the best ones; :func:`mppi` sits between the two, weighting every sample
    by :math:`e^{-J/\lambda}`.

    Parameters
    ----------
    f, cost, final_cost, x0
        The shooting problem (see :func:`shooting_cost`).
    u0 : array_like, shape (N,) or (N, m)
        The initial mean.
    n_samples : int
        Sequences drawn per iteration.
    n_elite : int
        How many of the cheapest are kept, ``1 <= n_elite <= n_samples``
        (ties in cost are broken by sample order).
    sigma : float
        Initial standard deviation of every control.
    n_iters : int
        Number of iterations, ``>= 0``.
    rng : numpy.random.Generator or int
    u_min, u_max : float, optional
        Bounds on every control (the samples are clipped).
    vectorised : bool
        Passed to :func:`rollout_costs`.

    Returns
    -------
    TrajectoryResult
        With ``u`` the last mean and ``cost_history`` the cost of the mean.

    Examples
    --------
    The double integrator of :func:`shooting_descent`, 200 samples of which
    the best 20 are kept, evaluated as a batch:

    >>> dt = 0.1
    >>> def f(x, u):
    ...     return np.stack([x[..., 0] + dt * x[..., 1], x[..., 1] + dt * u], axis=-1)
    >>> def cost(x, u):
    ...     return x[..., 0] * x[..., 0] + 0.1 * x[..., 1] * x[..., 1] + 0.1 * u * u
    >>> def final(x):
    ...     return 10.0 * x[..., 0] * x[..., 0] + x[..., 1] * x[..., 1]
    >>> result = cem(f, cost, final, [1.0, 0.0], np.zeros(20), n_samples=200, n_elite=20, sigma=2.0,
    ...              n_iters=50, rng=0, vectorised=True)
    >>> round(result.cost, 2), result.cost_history.shape   # the Riccati optimum is 9.53
    (9.53, (51,))
    """
    f = check_callable(f, "f", _F)
    cost = check_callable(cost, "cost", _COST)
    _check_final(final_cost)
    x0, mean = _check_x0(x0), _check_u(u0, "u0")
    n_samples = check_count(n_samples, "n_samples")
    n_elite = check_count(n_elite, "n_elite")
    if n_elite > n_samples:
        raise ValueError(f"n_elite must be at most n_samples = {n_samples}; got {n_elite}")
    std = np.full_like(mean, check_positive(sigma, "sigma"))
    n_iters = check_count(n_iters, "n_iters", minimum=0)
    rng = check_generator(rng)
    u_min, u_max = _check_bounds(u_min, u_max)

    history = [shooting_cost(f, cost, final_cost, x0, mean)]
    for _ in range(n_iters):
        samples = np.clip(mean + std * rng.standard_normal((n_samples, *mean.shape)), u_min, u_max)
        costs = rollout_costs(f, cost, final_cost, x0, samples, vectorised=vectorised)
        elite = samples[np.argsort(costs, kind="stable")[:n_elite]]
        mean, std = elite.mean(axis=0), elite.std(axis=0)
        history.append(shooting_cost(f, cost, final_cost, x0, mean))
    return _trajectory_result(f, x0, mean, history)


# ----------------------------------------------------------------------
# MPPI
# ----------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class MPPIResult:
    """Result of :func:`mppi`: the closed-loop run.

    Attributes
    ----------
    states : ndarray, shape (n_steps + 1, n)
        The states visited, :math:`x_0` first.
    controls : ndarray, shape (n_steps,) or (n_steps, m)
        The control applied at each step (the first of that step's plan).
    costs : ndarray, shape (n_steps,)
        The stage cost :math:`l(x_t, u_t)` of each step.
    total_cost : float
        ``math.fsum(costs)``, the cost of the run (the final cost, if any,
        is a planning device and is not added).
    plan : ndarray, shape (horizon,) or (horizon, m)
        The plan after the last step (already shifted).
    effective_samples : ndarray, shape (n_steps,)
        :math:`1 / \\sum_k w_k^2` at each step, between 1 (one sample takes all
        the weight: the temperature is low) and ``n_samples`` (all weigh the same).
    """

    states: np.ndarray
    controls: np.ndarray
    costs: np.ndarray
    total_cost: float
    plan: np.ndarray
    effective_samples: np.ndarray


def mppi_weights(costs: Any, temperature: float) -> np.ndarray:
    r"""MPPI's weights of ``K`` sampled sequences: :math:`w_k \propto \exp(-(J_k - \min_j J_j) / \lambda)`, summing to 1.

    The cheapest sample gets the largest weight; the temperature
    :math:`\lambda` sets how much larger.  Subtracting the smallest cost
    changes nothing after the normalisation (it multiplies every
    :math:`e^{-J_k/\lambda}` by the same :math:`e^{\min_j J_j / \lambda}`), but
    without it the exponentials of costs above about :math:`745\,\lambda`
    all underflow to 0 and the weights become ``0 / 0``.

    Parameters
    ----------
    costs : array_like, shape (K,)
        The shooting costs :math:`J_k`; ``+inf`` (a rollout to avoid at all
        costs) gets weight 0, but at least one must be finite.
    temperature : float
        :math:`\lambda > 0`.

    Returns
    -------
    ndarray, shape (K,)
        Non-negative weights that sum to 1 (up to rounding).

    Examples
    --------
    >>> mppi_weights([1.0, 1.0 + np.log(3.0)], 1.0).round(6).tolist()   # e^0 : e^-log 3 = 3 : 1
    [0.75, 0.25]
    >>> mppi_weights([1001.0, 1001.0 + np.log(3.0)], 1.0).round(6).tolist()   # a shift changes nothing
    [0.75, 0.25]
    """
    try:
        J = np.array(costs, dtype=np.float64)
    except (TypeError, ValueError):
        raise TypeError(f"costs must be the K costs of the samples, numbers of shape (K,); got {costs!r}") from None
    if J.ndim != 1 or J.size == 0:
        raise ValueError(f"costs must be the K costs of the samples, shape (K,); got shape {J.shape}")
    if np.isnan(J).any() or (J == -np.inf).any() or not np.isfinite(J.min()):
        raise ValueError("costs must be numbers or +inf, with at least one finite (no NaN, no -inf)")
    temperature = check_positive(temperature, "temperature")
    w = np.exp(-(J - J.min()) / temperature)
    return w / w.sum()


def mppi(
    f: Model,
    cost: Model,
    x0: Any,
    *,
    horizon: int,
    n_samples: int,
    sigma: float,
    temperature: float,
    n_steps: int,
    rng: np.random.Generator | int,
    final_cost: Callable[[np.ndarray], Any] | None = None,
    u_init: Any = None,
    u_min: float | None = None,
    u_max: float | None = None,
    plant: Model | None = None,
    vectorised: bool = False,
) -> MPPIResult:
    r"""Model predictive path integral control (Williams et al.): plan by sampling, act, shift, repeat.

    At every step, from the current state :math:`x`:

    1. sample ``n_samples`` control sequences of length ``horizon`` around
       the current plan :math:`U`, :math:`v_k = U + \sigma\epsilon_k`
       (clipped to the bounds);
    2. compute their shooting costs :math:`J_k` with the model ``f``
       (:func:`rollout_costs`);
    3. weight them by :math:`w_k \propto \exp(-(J_k - \min_j J_j) /
       \lambda)` (:func:`mppi_weights`; subtracting the minimum changes
       nothing after normalisation but keeps the exponentials from
       underflowing) and set the plan to the weighted average
       :math:`U = \sum_k w_k v_k`;
    4. apply the first control :math:`U_0` to the plant (``plant``, by
       default the model itself) and move to the next state;
    5. shift the plan by one step (repeating its last control) to warm-start
       the next step.

    The temperature :math:`\lambda` sets how greedy the average is: as
    :math:`\lambda \to 0` the plan jumps to the best sample (random search),
    as :math:`\lambda \to \infty` it becomes the plain mean of the samples,
    i.e. no change on average.  Information-theoretic MPPI also adds a
    control-cost term :math:`\lambda\, U^\top\Sigma^{-1}\epsilon_k` to
    :math:`J_k`; it is left out here (the stage cost may penalise controls
    itself).

    Parameters
    ----------
    f : callable
        The model ``f(x, u) -> x'`` used for planning.
    cost : callable
        The stage cost ``cost(x, u) -> float``.
    x0 : array_like, shape (n,)
    horizon : int
        Length of the plans, in steps.
    n_samples : int
        Sequences sampled per step, ``>= 1``.
    sigma : float
        Standard deviation of the perturbations, ``> 0``.
    temperature : float
        :math:`\lambda > 0`.
    n_steps : int
        Number of closed-loop steps, ``>= 0``.
    rng : numpy.random.Generator or int
    final_cost : callable, optional
        ``final_cost(x)`` at the end of each plan.
    u_init : array_like, shape (horizon,) or (horizon, m), optional
        The first plan (default zeros of shape ``(horizon,)``: one control
        per step).
    u_min, u_max : float, optional
        Bounds on every control.
    plant : callable, optional
        The system the controls are applied to, ``plant(x, u) -> x'``
        (default ``f``: the model is exact).  Its state is observed exactly.
    vectorised : bool
        Passed to :func:`rollout_costs`: ``f`` and ``cost`` accept a batch.

    Returns
    -------
    MPPIResult

    Examples
    --------
    The package's pendulum, from hanging down, controls in [-5, 5]; after
    6 s it is upright:

    >>> f, cost = pendulum_model()
    >>> run = mppi(f, cost, [0.0, 0.0], horizon=20, n_samples=100, sigma=3.0, temperature=1.0,
    ...            n_steps=60, rng=0, u_min=-5.0, u_max=5.0, vectorised=True)
    >>> bool(abs(run.states[-1, 0] - np.pi) < 0.2)
    True
    """
    f = check_callable(f, "f", _F)
    cost = check_callable(cost, "cost", _COST)
    _check_final(final_cost)
    plant = f if plant is None else check_callable(plant, "plant", "a function plant(x, u) -> x' or None")
    x = _check_x0(x0)
    horizon = check_count(horizon, "horizon")
    n_samples = check_count(n_samples, "n_samples")
    sigma = check_positive(sigma, "sigma")
    temperature = check_positive(temperature, "temperature")
    n_steps = check_count(n_steps, "n_steps", minimum=0)
    rng = check_generator(rng)
    u_min, u_max = _check_bounds(u_min, u_max)
    plan = np.zeros(horizon) if u_init is None else _check_u(u_init, "u_init")
    if len(plan) != horizon:
        raise ValueError(f"u_init must have horizon = {horizon} rows, one control per step; got shape {plan.shape}")
    plan = np.clip(plan, u_min, u_max)

    states, controls, costs, effective = [x], [], [], []
    for _ in range(n_steps):
        samples = np.clip(plan + sigma * rng.standard_normal((n_samples, *plan.shape)), u_min, u_max)
        J = rollout_costs(f, cost, final_cost, x, samples, vectorised=vectorised)
        w = mppi_weights(J, temperature)
        plan = (w.reshape(-1, *[1] * plan.ndim) * samples).sum(axis=0)  # sum_k w_k v_k, no BLAS
        effective.append(1.0 / (w * w).sum())

        u = plan[0]
        costs.append(_number(cost(x, u), "cost(x, u)"))
        x = _next_state(plant, x, u, "plant")
        states.append(x)
        controls.append(u)
        plan = np.concatenate([plan[1:], plan[-1:]])  # shift: warm start for the next step

    return frozen_result(
        MPPIResult,
        states=np.array(states),
        controls=np.array(controls).reshape(n_steps, *plan.shape[1:]),
        costs=np.array(costs),
        total_cost=math.fsum(costs),
        plan=plan,
        effective_samples=np.array(effective),
    )


# ----------------------------------------------------------------------
# LQR: the exact reference
# ----------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class LQRResult:
    r"""Result of :func:`lqr`.

    Attributes
    ----------
    K : ndarray, shape (N, m, n)
        The feedback gains: the optimal control is :math:`u_n = -K_n x_n`.
    P : ndarray, shape (N + 1, n, n)
        The cost-to-go matrices: from state :math:`x` at step :math:`n` the
        optimal remaining cost is :math:`x^\top P_n x` (:math:`P_N = Q_f`).
    """

    K: np.ndarray
    P: np.ndarray

    def optimal_cost(self, x0: Any) -> float:
        r"""The optimal cost :math:`x_0^\top P_0 x_0` from ``x0``."""
        x0 = _check_x0(x0)
        if x0.size != self.P.shape[1]:
            raise ValueError(f"x0 must have {self.P.shape[1]} entries; got {x0.size}")
        return float(x0 @ self.P[0] @ x0)

    def controls(self, x0: Any, A: Any, B: Any) -> tuple[np.ndarray, np.ndarray]:
        """The optimal states and controls from ``x0`` under ``x' = A x + B u``: ``(states (N+1, n), u (N, m))``."""
        x = _check_x0(x0)
        A, B = np.asarray(A, dtype=np.float64), np.asarray(B, dtype=np.float64)
        states, us = [x], []
        for K in self.K:
            u = -K @ x
            x = A @ x + B @ u
            states.append(x)
            us.append(u)
        return np.array(states), np.array(us)


def lqr(A: Any, B: Any, Q: Any, R: Any, Qf: Any, N: int) -> LQRResult:
    r"""Finite-horizon LQR by the Riccati recursion.

    For :math:`x_{n+1} = A x_n + B u_n` and the cost

    .. math::

        J = \sum_{n=0}^{N-1} \big(x_n^\top Q x_n + u_n^\top R u_n\big) + x_N^\top Q_f x_N,

    dynamic programming backwards from :math:`P_N = Q_f` gives

    .. math::

        K_n = (R + B^\top P_{n+1} B)^{-1} B^\top P_{n+1} A, \qquad
        P_n = Q + A^\top P_{n+1} (A - B K_n),

    the optimal control :math:`u_n = -K_n x_n` and the optimal cost
    :math:`x_0^\top P_0 x_0`.  It is the exact answer against which the
    sampling methods of this module are measured on linear-quadratic
    problems (there, :math:`J` is a quadratic function of the control
    sequence and single shooting is a convex problem).

    Parameters
    ----------
    A : array_like, shape (n, n)
    B : array_like, shape (n, m)
    Q : array_like, shape (n, n)
        Symmetric positive semi-definite.
    R : array_like, shape (m, m)
        Symmetric positive definite.
    Qf : array_like, shape (n, n)
        Symmetric positive semi-definite.
    N : int
        Horizon, ``>= 1``.

    Returns
    -------
    LQRResult

    Examples
    --------
    A scalar system :math:`x' = x + u` with :math:`Q = R = Q_f = 1` and one
    step: :math:`\min_u x^2 + u^2 + (x + u)^2` is at :math:`u = -x/2`, cost
    :math:`1.5 x^2`:

    >>> result = lqr([[1.0]], [[1.0]], [[1.0]], [[1.0]], [[1.0]], 1)
    >>> result.K.tolist(), result.optimal_cost([2.0])
    ([[[0.5]]], 6.0)
    """
    A = _matrix(A, "A")
    n = A.shape[0]
    if A.shape != (n, n):
        raise ValueError(f"A must be square, shape (n, n); got shape {A.shape}")
    B = _matrix(B, "B")
    if B.shape[0] != n:
        raise ValueError(f"B must have n = {n} rows to match A; got shape {B.shape}")
    m = B.shape[1]
    Q, R, Qf = _matrix(Q, "Q"), _matrix(R, "R"), _matrix(Qf, "Qf")
    for M, name, k in ((Q, "Q", n), (R, "R", m), (Qf, "Qf", n)):
        if M.shape != (k, k):
            raise ValueError(f"{name} must have shape {(k, k)}; got shape {M.shape}")
        if not np.allclose(M, M.T, rtol=1e-12, atol=1e-12):
            raise ValueError(f"{name} must be symmetric")
    if np.linalg.eigvalsh(R).min() <= 0:
        raise ValueError("R must be positive definite (every control must cost something)")
    N = check_count(N, "N")
    P = Qf
    Ks, Ps = [], [P]
    for _ in range(N):  # backwards: n = N-1, ..., 0
        K = np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A)
        P = Q + A.T @ P @ (A - B @ K)
        P = 0.5 * (P + P.T)  # symmetric up to rounding; keep it exactly so
        Ks.append(K)
        Ps.append(P)
    return frozen_result(LQRResult, K=np.array(Ks[::-1]), P=np.array(Ps[::-1]))


# ----------------------------------------------------------------------
# Models: the package's pendulum, and Gymnasium environments
# ----------------------------------------------------------------------


def pendulum_model(pendulum: Any = None) -> tuple[Model, Model]:
    r"""The package's pendulum as a model ``f(x, u)`` and a stage cost ``l(x, u)``, with continuous ``u``.

    ``x = (theta, omega)`` (0 hanging down, :math:`\pi` upright), ``u`` the
    angular acceleration; ``f`` is :func:`rlcourse.envs.pendulum.pendulum_step`
    and ``l`` is :func:`rlcourse.envs.pendulum.pendulum_cost`,
    :math:`(\theta - \pi)^2 + 0.01\,\omega^2 + 10^{-4} u^2`.  The
    environment :class:`rlcourse.envs.Pendulum` offers only the controls
    ``(-5, 0, 5)``; here any ``u`` is allowed (pass ``u_min=-5, u_max=5`` to
    the optimisers for the course's bound).

    Both accept a batch: ``x`` of shape ``(..., 2)`` and ``u`` of shape
    ``(...)``.  A single state goes through the same numpy array loops as a
    batch (a length-1 axis is kept), so one sample and a batch give the
    same bits: the square of a numpy *scalar* is libm's ``pow``, which
    differs from the array loop's ``x * x`` in the last bit for about one
    number in a thousand.

    Parameters
    ----------
    pendulum : rlcourse.envs.Pendulum, optional
        Take the physical constants and cost weights from this environment
        (default: the class defaults).

    Returns
    -------
    f, cost : callable

    Examples
    --------
    >>> f, cost = pendulum_model()
    >>> f(np.array([0.0, 0.0]), 5.0).round(4).tolist()        # as Pendulum().step(2)
    [0.0273, 0.4919]
    >>> f(np.zeros((3, 2)), np.array([-5.0, 0.0, 5.0])).shape  # a batch
    (3, 2)
    >>> float(cost(np.array([np.pi, 0.0]), 0.0))
    0.0
    """
    from rlcourse.envs.pendulum import Pendulum, pendulum_cost, pendulum_step

    if pendulum is None:
        env: Any = Pendulum  # the class holds the defaults
    elif isinstance(getattr(pendulum, "unwrapped", None), Pendulum):
        env = pendulum.unwrapped
    else:
        raise TypeError(f"pendulum must be an rlcourse.envs.Pendulum or None; got {type(pendulum).__name__}")
    constants = dict(gravity=env.gravity, dt=env.dt, substeps=env.substeps, max_speed=env.max_speed)
    weights = dict(cost_omega=env.cost_omega, cost_u=env.cost_u)

    def f(x: Any, u: Any) -> np.ndarray:
        x = np.asarray(x, dtype=np.float64)
        theta, omega = pendulum_step(x[..., :1], x[..., 1:2], np.asarray(u, dtype=np.float64)[..., None], **constants)
        return np.concatenate([theta, omega], axis=-1)

    def cost(x: Any, u: Any) -> np.ndarray:
        x = np.asarray(x, dtype=np.float64)
        return pendulum_cost(x[..., :1], x[..., 1:2], np.asarray(u, dtype=np.float64)[..., None], **weights)[..., 0]

    return f, cost


def simulator(env: Any) -> tuple[Model, Model]:
    r"""A Gymnasium environment as a simulator ``f(x, u) -> x'`` and a stage cost ``l(x, u) = -reward``.

    The thin adapter the lecture's "replace the dynamics f() by a simulator"
    needs: each call sets ``env.unwrapped.state = x``, calls
    ``env.unwrapped.step(u)`` and reads the new state (and the reward).  So
    it works for environments whose whole state is the attribute
    ``state`` and whose ``step`` depends on nothing else (Gymnasium's
    ``Pendulum-v1``, ``MountainCarContinuous-v0``), with a ``Box`` action
    space.  Time limits are ignored (the unwrapped environment is used),
    and every call changes the environment's state: give the simulator an
    environment of its own, not the one being controlled.

    The adapter calls the environment once per sample and step, which is
    slow; for ``Pendulum-v1``, :func:`gym_pendulum_model` is the same model
    vectorised.

    Parameters
    ----------
    env : gymnasium.Env
        Wrapped or not.

    Returns
    -------
    f, cost : callable
        ``f(x, u)`` the next state (float64, shape of ``state``) and
        ``cost(x, u)`` minus the reward of that step.

    Examples
    --------
    >>> import gymnasium as gym
    >>> f, cost = simulator(gym.make("Pendulum-v1"))
    >>> x = np.array([np.pi, 0.0])          # hanging down (Pendulum-v1 has 0 upright)
    >>> f(x, 2.0).round(4).tolist(), round(cost(x, 2.0), 4)
    ([3.1566, 0.3], 9.8736)
    """
    import gymnasium as gym
    from gymnasium import spaces

    if not isinstance(env, gym.Env):
        raise TypeError(f"env must be a gymnasium.Env; got {type(env).__name__}")
    base = env.unwrapped
    if getattr(base, "state", None) is None:
        env.reset(seed=0)  # environments make their state attribute in reset()
    if getattr(base, "state", None) is None:
        raise TypeError(
            f"env must keep its whole state in env.unwrapped.state for the simulator to set it; "
            f"{type(base).__name__} has no attribute 'state'"
        )
    if not isinstance(env.action_space, spaces.Box):
        raise TypeError(f"env.action_space must be a Box (continuous controls); got {env.action_space}")
    shape = env.action_space.shape

    def step(x: Any, u: Any) -> tuple[np.ndarray, float]:
        base.state = np.array(x, dtype=np.float64)
        _, reward, *_ = base.step(np.reshape(np.asarray(u, dtype=np.float64), shape))
        return np.array(base.state, dtype=np.float64), float(reward)

    def f(x: Any, u: Any) -> np.ndarray:
        return step(x, u)[0]

    def cost(x: Any, u: Any) -> float:
        return -step(x, u)[1]

    return f, cost


def gym_pendulum_model(env: Any = None) -> tuple[Model, Model]:
    r"""Gymnasium's ``Pendulum-v1`` as a vectorised model ``f(x, u)`` and cost ``l(x, u) = -reward``.

    ``x = (theta, theta_dot)`` with :math:`\theta = 0` **upright** (unlike
    the package's pendulum), ``u`` the torque, clipped to
    ``[-max_torque, max_torque]``:

    .. math::

        \dot\theta' = \operatorname{clip}\Big(\dot\theta + \big(\tfrac{3g}{2l}\sin\theta
        + \tfrac{3}{ml^2} u\big)\,dt, \pm 8\Big), \qquad \theta' = \theta + \dot\theta'\,dt,

    cost :math:`\bar\theta^2 + 0.1\,\dot\theta^2 + 0.001\,u^2` with
    :math:`\bar\theta` the angle wrapped to :math:`[-\pi, \pi)`.  These are the
    equations of Gymnasium 1.x's ``PendulumEnv.step``, written for batches
    ``x`` of shape ``(..., 2)`` and ``u`` of shape ``(...)``, with the
    constants read from ``env``.  A test checks them against
    :func:`simulator` of the environment itself: the states agree to the
    bit; the costs to the last bit or so (the environment squares numpy
    scalars with libm's ``pow``, this model multiplies).

    Parameters
    ----------
    env : gymnasium.Env, optional
        A ``Pendulum-v1`` (wrapped or not); default ``gymnasium.make("Pendulum-v1")``.

    Returns
    -------
    f, cost : callable

    Examples
    --------
    >>> f, cost = gym_pendulum_model()
    >>> x = np.array([np.pi, 0.0])
    >>> f(x, 2.0).round(4).tolist(), round(float(cost(x, 2.0)), 4)
    ([3.1566, 0.3], 9.8736)
    """
    import gymnasium as gym
    from gymnasium.envs.classic_control.pendulum import PendulumEnv

    env = gym.make("Pendulum-v1") if env is None else env
    base = getattr(env, "unwrapped", None)
    if not isinstance(base, PendulumEnv):
        raise TypeError(f"env must be Gymnasium's Pendulum-v1; got {type(base if base is not None else env).__name__}")
    g, m, l, dt = float(base.g), float(base.m), float(base.l), float(base.dt)
    max_speed, max_torque = float(base.max_speed), float(base.max_torque)

    def f(x: Any, u: Any) -> np.ndarray:
        x = np.asarray(x, dtype=np.float64)
        th, thdot = x[..., 0], x[..., 1]
        u = np.minimum(np.maximum(u, -max_torque), max_torque)  # np.clip, without its call overhead
        # the environment's expression, in its order of operations
        newthdot = thdot + (3 * g / (2 * l) * np.sin(th) + 3.0 / (m * l**2) * u) * dt
        newthdot = np.minimum(np.maximum(newthdot, -max_speed), max_speed)
        out = np.empty(x.shape)
        out[..., 0] = th + newthdot * dt
        out[..., 1] = newthdot
        return out

    def cost(x: Any, u: Any) -> np.ndarray:
        x = np.asarray(x, dtype=np.float64)
        th = ((x[..., 0] + np.pi) % (2 * np.pi)) - np.pi
        thdot = x[..., 1]
        u = np.minimum(np.maximum(u, -max_torque), max_torque)
        return th * th + 0.1 * (thdot * thdot) + 0.001 * (u * u)

    return f, cost


# ----------------------------------------------------------------------
# Checks
# ----------------------------------------------------------------------


def _check_x0(x0: Any) -> np.ndarray:
    return check_array(x0, "x0", ndim=(1,), what="a state vector of shape (n,)")


def _check_u(u: Any, name: str) -> np.ndarray:
    return check_array(u, name, ndim=(1, 2), what="a control sequence of shape (N,) or (N, m), one row per step")


def _check_final(final_cost: Any) -> None:
    if final_cost is not None:
        check_callable(final_cost, "final_cost", _FINAL)


def _check_bounds(u_min: Any, u_max: Any) -> tuple[float, float]:
    lo = -np.inf if u_min is None else _real(u_min, "u_min")
    hi = np.inf if u_max is None else _real(u_max, "u_max")
    if not lo < hi:
        raise ValueError(f"u_min must be below u_max; got u_min={u_min!r}, u_max={u_max!r}")
    return lo, hi


def _real(value: Any, name: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise TypeError(f"{name} must be a finite number or None; got {value!r}")
    if not np.isfinite(value):
        raise ValueError(f"{name} must be a finite number or None; got {value!r}")
    return float(value)


def _matrix(M: Any, name: str) -> np.ndarray:
    a = check_array(M, name, ndim=(2,), what="a 2-D matrix")
    return a


def _next_state(f: Model, x: np.ndarray, u: Any, name: str = "f") -> np.ndarray:
    x_next = np.asarray(f(x, u), dtype=np.float64)
    if x_next.shape != x.shape:
        raise ValueError(f"{name}(x, u) must return the next state, shape {x.shape} like x0; got shape {x_next.shape}")
    return x_next


def _number(value: Any, what: str) -> float:
    if isinstance(value, (float, np.floating)):  # the common case, without building an array
        return float(value)
    a = np.asarray(value, dtype=np.float64)
    if a.size != 1:
        raise ValueError(f"{what} must return one number; got shape {a.shape}")
    return float(a.reshape(()))


def _batch_values(value: Any, K: int, what: str) -> np.ndarray:
    a = np.asarray(value, dtype=np.float64)
    if a.shape != (K,):
        raise ValueError(f"with vectorised=True, {what} must return K = {K} numbers, shape ({K},); got shape {a.shape}")
    return a
