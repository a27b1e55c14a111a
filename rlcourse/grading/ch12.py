"""Chapter 12, "Trajectory optimisation by sampling": the questions of its exercises.

=========================  ====================================================  ==========================================
question                   the reader writes                                     expected answer from
=========================  ====================================================  ==========================================
``ch12.sampled_gradient``  ``sampled_gradient(cost_of_u, u_bar, n_samples,       :func:`rlcourse.trajopt.sampled_gradient`
                           sigma, rng)`` -> ``grad``                             with the same generator
``ch12.mppi_plan``         ``mppi_plan(samples, costs, temperature)``            :func:`rlcourse.trajopt.mppi_weights`,
                           -> ``plan``                                           then the weighted average of the samples
``ch12.riccati``           ``riccati_cost_to_go(A, B, Q, R, Qf, N)`` -> ``P0``   :func:`rlcourse.trajopt.lqr` (its ``P[0]``)
``ch12.step_bound``        ``answer_12_4``, a number                             ``2 / lambda_max`` of the Hessian of the
                                                                                 chapter's LQ shooting cost
=========================  ====================================================  ==========================================

The sampled gradient is random, but its directions come from the generator
the case passes in (``rng.standard_normal((n_samples, len(u_bar)))``, all at
once, as the package draws them): the expected answer is the package's
estimate from a copy of that generator, so the comparison is exact (within
``1e-9`` relative to the size of the answer).  The other two are exact
computations, compared the same way.
"""

from __future__ import annotations

import copy
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from rlcourse import trajopt
from rlcourse.grading.chapters import number_question
from rlcourse.grading.compare import Verdict, relatively_close
from rlcourse.grading.questions import FACTORIES, Case, Mistake, Question, make, make_parts, register

__all__ = ["QUESTIONS", "lq_problem"]


# ----------------------------------------------------------------------
# The chapter's problems
# ----------------------------------------------------------------------

DT = 0.1


def lq_problem() -> dict[str, Any]:
    """The chapter's linear-quadratic problem: a double integrator brought from position 1 to rest in 2 s.

    Returns the model ``f``, stage cost, final cost (elementwise, for one
    state or a batch), ``x0``, the horizon ``N`` and the matrices of
    :func:`rlcourse.trajopt.lqr`.

    >>> p = lq_problem()
    >>> round(trajopt.lqr(p["A"], p["B"], p["Q"], p["R"], p["Qf"], p["N"]).optimal_cost(p["x0"]), 2)
    9.53
    """

    def f(x, u):
        return np.stack([x[..., 0] + DT * x[..., 1], x[..., 1] + DT * u], axis=-1)

    def cost(x, u):
        return x[..., 0] * x[..., 0] + 0.1 * (x[..., 1] * x[..., 1]) + 0.1 * (u * u)

    def final(x):
        return 10.0 * (x[..., 0] * x[..., 0]) + x[..., 1] * x[..., 1]

    return {
        "f": f,
        "cost": cost,
        "final": final,
        "x0": np.array([1.0, 0.0]),
        "N": 20,
        "A": np.array([[1.0, DT], [0.0, 1.0]]),
        "B": np.array([[0.0], [DT]]),
        "Q": np.diag([1.0, 0.1]),
        "R": np.array([[0.1]]),
        "Qf": np.diag([10.0, 1.0]),
    }


_H3 = np.array([[3.0, 1.0, 0.0], [1.0, 2.0, 0.5], [0.0, 0.5, 1.0]])
_G3 = np.array([1.0, -1.0, 0.5])


def _cost_function(problem: str) -> Callable[[np.ndarray], float]:
    """``J(u)``: ``"quadratic"`` (3 controls), ``"double_integrator"`` (the LQ problem), ``"pendulum"`` (10 steps)."""
    if problem == "quadratic":
        return lambda u: float(0.5 * ((_H3 * u[None, :]).sum(axis=1) * u).sum() + (_G3 * u).sum())
    if problem == "double_integrator":
        p = lq_problem()
        return lambda u: trajopt.shooting_cost(p["f"], p["cost"], p["final"], p["x0"], u)
    if problem == "pendulum":
        f, cost = trajopt.pendulum_model()
        return lambda u: trajopt.shooting_cost(f, cost, None, [0.0, 0.0], u)
    raise ValueError(f"problem must be 'quadratic', 'double_integrator' or 'pendulum'; got {problem!r}")


def _controls(problem: str) -> np.ndarray:
    """The point ``u_bar`` of each problem of :func:`_cost_function`."""
    points = {
        "quadratic": np.array([1.0, -2.0, 0.5]),
        "double_integrator": np.zeros(20),
        "pendulum": np.linspace(-3.0, 3.0, 10),
    }
    if problem not in points:
        raise ValueError(f"problem must be one of {sorted(points)}; got {problem!r}")
    return points[problem]


def _generator(seed: int) -> np.random.Generator:
    return np.random.default_rng(seed)


def _mppi_batch(part: str, seed: int, n_samples: int, horizon: int) -> np.ndarray:
    """Plans sampled around zero as MPPI's first step on the package's pendulum, and their costs."""
    f, cost = trajopt.pendulum_model()
    rng = np.random.default_rng(seed)
    samples = np.clip(3.0 * rng.standard_normal((n_samples, horizon)), -5.0, 5.0)
    if part == "samples":
        return samples
    if part == "costs":
        return trajopt.rollout_costs(f, cost, None, [0.0, 0.0], samples, vectorised=True)
    raise ValueError(f"part must be 'samples' or 'costs'; got {part!r}")


def _lq_matrix(part: str, system: str) -> np.ndarray:
    """One matrix of an LQ problem: ``system`` is ``"double_integrator"`` or ``"random"`` (3 states, 2 controls)."""
    if system == "double_integrator":
        p = lq_problem()
    elif system == "random":
        rng = np.random.default_rng(12)
        M = rng.standard_normal((3, 3))
        p = {
            "A": np.eye(3) + 0.3 * rng.standard_normal((3, 3)),
            "B": rng.standard_normal((3, 2)),
            "Q": M @ M.T / 3,
            "R": np.diag([0.5, 2.0]),
            "Qf": np.eye(3),
        }
    else:
        raise ValueError(f"system must be 'double_integrator' or 'random'; got {system!r}")
    if part not in ("A", "B", "Q", "R", "Qf"):
        raise ValueError(f"part must be one of A, B, Q, R, Qf; got {part!r}")
    return np.array(p[part], dtype=np.float64)


FACTORIES.update(
    {
        "chapter_cost_function": _cost_function,
        "chapter_controls": _controls,
        "chapter_generator": _generator,
        "chapter_mppi_batch": _mppi_batch,
        "chapter_lq_matrix": _lq_matrix,
    }
)


# ----------------------------------------------------------------------
# Exercise 12.1: the lecture's sampled gradient, with the right sign and scale
# ----------------------------------------------------------------------


def _estimate(cost_of_u, u_bar, n_samples, sigma, rng, *, kind: str = "right") -> dict[str, Any]:
    """The estimate from a copy of ``rng`` (variants: the known mistakes)."""
    u = np.asarray(u_bar, dtype=np.float64)
    eps = copy.deepcopy(rng).standard_normal((int(n_samples), *u.shape))
    base = float(cost_of_u(u))
    total = np.zeros_like(u)
    for e in eps:
        step = e if kind == "unscaled" else sigma * e
        value = float(cost_of_u(u + step))
        diff = {"plus": value + base, "no_baseline": value}.get(kind, value - base)
        total += diff * e
    grad = total / (n_samples * sigma)
    grad = {"sigma2": grad / sigma, "ascent": -grad, "no_mean": grad * n_samples}.get(kind, grad)
    return {"grad": grad}


def _expected_gradient(cost_of_u, u_bar, n_samples, sigma, rng) -> dict[str, Any]:
    grad = trajopt.sampled_gradient(
        cost_of_u, u_bar, n_samples=int(n_samples), sigma=float(sigma), rng=copy.deepcopy(rng)
    )
    return {"grad": grad}


def _variant(kind: str):
    return lambda cost_of_u, u_bar, n_samples, sigma, rng: _estimate(cost_of_u, u_bar, n_samples, sigma, rng, kind=kind)


def _gradient_args(problem: str, n_samples: int, sigma: float, seed: int) -> dict[str, Any]:
    return {
        "cost_of_u": make("chapter_cost_function", problem=problem),
        "u_bar": make("chapter_controls", problem=problem),
        "n_samples": n_samples,
        "sigma": sigma,
        "rng": make("chapter_generator", seed=seed),
    }


SAMPLED_GRADIENT = Question(
    id="ch12.sampled_gradient",
    title="The lecture's sampled gradient, with the right sign and scale",
    function="sampled_gradient",
    returns=("grad",),
    expected=_expected_gradient,
    compare=lambda args, expected, got, options: relatively_close(expected["grad"], got, "grad"),
    cases=(
        Case("a quadratic in 3 controls, 4 directions, sigma 0.1", _gradient_args("quadratic", 4, 0.1, 3)),
        Case(
            "the double integrator's shooting cost (20 controls), 10 directions, sigma 0.1",
            _gradient_args("double_integrator", 10, 0.1, 4),
        ),
        Case(
            "the pendulum's shooting cost (10 steps from hanging down), 5 directions, sigma 0.5",
            _gradient_args("pendulum", 5, 0.5, 5),
        ),
    ),
    reference=("rlcourse.trajopt.sampled_gradient",),
    forbidden=("rlcourse.trajopt.shooting_descent",),
    mistakes=(
        Mistake(
            "the slide's lost minus sign",
            "The difference is J(u_bar + sigma eps) MINUS J(u_bar) (the slide's text lost the minus). With a "
            "plus the estimate still has the right mean, but J(u_bar) no longer cancels: each term carries "
            "2 J(u_bar) eps / sigma of pure noise.",
            _variant("plus"),
        ),
        Mistake(
            "no baseline",
            "Subtract J(u_bar) from every perturbed cost: J(u_bar + sigma eps) - J(u_bar). Without it the mean "
            "is the same, but the noise J(u_bar) eps / sigma is huge for small sigma.",
            _variant("no_baseline"),
        ),
        Mistake(
            "minus the gradient",
            "Return the gradient of the cost itself, (1 / (K sigma)) sum (J(u_bar + sigma eps_k) - J(u_bar)) "
            "eps_k; the minus sign belongs in the descent step u_bar <- u_bar - alpha grad.",
            _variant("ascent"),
        ),
        Mistake(
            "sigma squared",
            "Divide by K sigma, once: the perturbation sigma eps changes J by about sigma eps . grad, and "
            "E[eps eps^T] = I, so one factor sigma is left to divide out.",
            _variant("sigma2"),
        ),
        Mistake(
            "unscaled perturbation",
            "Perturb by sigma * eps, not eps (the slide samples u_bar + eps_n but divides by sigma): "
            "evaluate J(u_bar + sigma * eps_k).",
            _variant("unscaled"),
        ),
        Mistake(
            "a sum, not a mean",
            "Average over the K directions: divide the sum by K sigma, not by sigma.",
            _variant("no_mean"),
        ),
    ),
)


# ----------------------------------------------------------------------
# Exercise 12.2: MPPI's weighted average
# ----------------------------------------------------------------------


def _plan(samples, costs, temperature, *, kind: str = "right") -> dict[str, Any] | None:
    V = np.asarray(samples, dtype=np.float64)
    J = np.asarray(costs, dtype=np.float64)
    lam = float(temperature)
    if kind == "times" and lam == 1.0:
        return None  # multiplying by 1 is dividing by 1: no mistake to recognise
    if kind == "right":
        w = trajopt.mppi_weights(J, lam)
    elif kind == "best":
        return {"plan": V[int(np.argmin(J))].copy()}
    elif kind == "mean":
        return {"plan": V.mean(axis=0)}
    elif kind == "no_shift":
        with np.errstate(all="ignore"):
            e = np.exp(-J / lam)
            w = e / e.sum()
        if np.all(np.isfinite(w)):
            return None  # the same answer as the right one: no mistake to recognise
        return {"plan": None, "not_finite": True}
    else:
        with np.errstate(all="ignore"):
            exponent = {"plus": (J - J.max()) / lam, "times": -(J - J.min()) * lam}.get(kind, -(J - J.min()) / lam)
            w = np.exp(exponent)
        if kind != "unnormalised":
            w = w / w.sum()
    return {"plan": (w[:, None] * V).sum(axis=0)}


def _plan_variant(kind: str):
    return lambda samples, costs, temperature: _plan(samples, costs, temperature, kind=kind)


def _plan_compare(args: Mapping[str, Any], expected: dict, got: Any, options: Mapping[str, Any]) -> Verdict:
    if expected.get("not_finite"):  # the mistake of the overflowing exponentials: any NaN or inf in the answer
        g = np.asarray(got, dtype=np.float64) if isinstance(got, np.ndarray) else None
        return Verdict(g is not None and not np.all(np.isfinite(g)))
    return relatively_close(expected["plan"], got, "plan")


_SMALL = {"samples": [[1.0, 0.0, -1.0], [2.0, 1.0, 0.0], [0.0, 0.0, 0.0], [-1.0, 3.0, 1.0]]}


MPPI_PLAN = Question(
    id="ch12.mppi_plan",
    title="MPPI's weighted average of the sampled plans",
    function="mppi_plan",
    returns=("plan",),
    expected=_plan_variant("right"),
    compare=_plan_compare,
    cases=(
        Case(
            "four plans of three controls, costs (3, 1, 2, 5), temperature 1",
            {**_SMALL, "costs": [3.0, 1.0, 2.0, 5.0], "temperature": 1.0},
        ),
        Case(
            "the same plans, every cost 1000 higher (as a pendulum episode's)",
            {**_SMALL, "costs": [1003.0, 1001.0, 1002.0, 1005.0], "temperature": 1.0},
        ),
        Case(
            "100 pendulum plans of 15 steps from hanging down, temperature 10",
            {
                **make_parts("chapter_mppi_batch", ("samples", "costs"), seed=0, n_samples=100, horizon=15),
                "temperature": 10.0,
            },
        ),
    ),
    reference=("rlcourse.trajopt.mppi_weights", "rlcourse.trajopt.mppi"),
    mistakes=(
        Mistake(
            "overflowing exponentials",
            "exp(-J / temperature) is 0 in floating point for every J above about 745 * temperature, and 0 / 0 "
            "is NaN. Subtract the smallest cost first, exp(-(J - J.min()) / temperature): it multiplies every "
            "weight by the same number, which the normalisation removes.",
            _plan_variant("no_shift"),
        ),
        Mistake(
            "weights favour the expensive plans",
            "The weight of a plan must fall with its cost: w_k proportional to exp(-(J_k - min J) / temperature), "
            "with a minus sign.",
            _plan_variant("plus"),
        ),
        Mistake(
            "temperature multiplies",
            "Divide the costs by the temperature: a high temperature flattens the weights (towards the plain "
            "mean), a low one concentrates them on the cheapest plan.",
            _plan_variant("times"),
        ),
        Mistake(
            "weights not normalised",
            "Divide the weights by their sum, so that the new plan is an average of the samples.",
            _plan_variant("unnormalised"),
        ),
        Mistake(
            "the cheapest plan only",
            "Taking the cheapest sample is MPPI's limit for temperature -> 0 (random search). At a finite "
            "temperature every plan counts, with the weight exp(-(J_k - min J) / temperature), normalised.",
            _plan_variant("best"),
        ),
        Mistake(
            "the plain mean",
            "The plain mean is MPPI's limit for temperature -> infinity, where the costs no longer matter. "
            "Weight each plan by exp(-(J_k - min J) / temperature), normalised.",
            _plan_variant("mean"),
        ),
    ),
)


# ----------------------------------------------------------------------
# Exercise 12.3: the Riccati recursion
# ----------------------------------------------------------------------


def _riccati(A, B, Q, R, Qf, N, *, steps: int | None = None, final: str = "Qf") -> dict[str, Any] | None:
    """``P_0`` after ``steps`` backward steps (default ``N``) from ``P_N`` = Qf, Q or 0 (the known mistakes)."""
    A, B, Q, R, Qf = (np.asarray(M, dtype=np.float64) for M in (A, B, Q, R, Qf))
    n = int(N) if steps is None else steps
    if n < 0:
        return None
    P = {"Qf": Qf, "Q": Q, "zero": np.zeros_like(Qf)}[final]
    for _ in range(n):
        K = np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A)
        P = Q + A.T @ P @ (A - B @ K)
    return {"P0": P}


def _expected_riccati(A, B, Q, R, Qf, N) -> dict[str, Any]:
    return {"P0": trajopt.lqr(A, B, Q, R, Qf, int(N)).P[0]}


def _lq_args(system: str, N: int) -> dict[str, Any]:
    return {name: make("chapter_lq_matrix", part=name, system=system) for name in ("A", "B", "Q", "R", "Qf")} | {"N": N}


RICCATI = Question(
    id="ch12.riccati",
    title="The Riccati recursion: the optimal cost-to-go of an LQ problem",
    function="riccati_cost_to_go",
    returns=("P0",),
    expected=_expected_riccati,
    compare=lambda args, expected, got, options: relatively_close(expected["P0"], got, "P0"),
    cases=(
        Case(
            "x' = x + u, Q = R = Qf = 1, one step (P0 = 1.5 by hand)",
            {"A": [[1.0]], "B": [[1.0]], "Q": [[1.0]], "R": [[1.0]], "Qf": [[1.0]], "N": 1},
        ),
        Case("the double integrator of the chapter, 20 steps", _lq_args("double_integrator", 20)),
        Case("a random system with 3 states and 2 controls, 5 steps", _lq_args("random", 5)),
    ),
    reference=("rlcourse.trajopt.lqr",),
    mistakes=(
        Mistake(
            "one step too few",
            "P_N = Qf is the cost-to-go with no step left; each backward step adds one: N steps from P_N to "
            "P_0, not N - 1.",
            lambda A, B, Q, R, Qf, N: _riccati(A, B, Q, R, Qf, N, steps=int(N) - 1),
        ),
        Mistake(
            "one step too many",
            "P_N = Qf is the cost-to-go with no step left; each backward step adds one: N steps from P_N to "
            "P_0, not N + 1.",
            lambda A, B, Q, R, Qf, N: _riccati(A, B, Q, R, Qf, N, steps=int(N) + 1),
        ),
        Mistake(
            "final cost forgotten",
            "Start the recursion from the final cost, P_N = Qf, not from zero.",
            lambda A, B, Q, R, Qf, N: _riccati(A, B, Q, R, Qf, N, final="zero"),
        ),
        Mistake(
            "Q for the final cost",
            "The recursion starts from the final cost's own matrix, P_N = Qf (here different from Q).",
            lambda A, B, Q, R, Qf, N: (
                _riccati(A, B, Q, R, Qf, N, final="Q")
                if not np.allclose(np.asarray(Q, dtype=float), np.asarray(Qf, dtype=float))
                else None
            ),
        ),
    ),
)


# ----------------------------------------------------------------------
# Exercise 12.4: how large may the step of shooting descent be?
# ----------------------------------------------------------------------


def _lq_hessian() -> np.ndarray:
    """The Hessian of the chapter's LQ shooting cost in the controls, from J alone (exact: J is quadratic)."""
    J = _cost_function("double_integrator")
    n = lq_problem()["N"]
    E = np.eye(n)
    j0 = J(np.zeros(n))
    single = [J(E[i]) for i in range(n)]
    H = np.empty((n, n))
    for i in range(n):
        for k in range(i, n):
            H[i, k] = H[k, i] = J(E[i] + E[k]) - single[i] - single[k] + j0
    return H


def _step_bound() -> float:
    return 2.0 / float(np.linalg.eigvalsh(_lq_hessian()).max())


_BOUND = _step_bound()

STEP_BOUND = number_question(
    "ch12.step_bound",
    "The largest step size of descent on the LQ problem",
    "answer_12_4",
    _BOUND,
    atol=2e-3,
    mistakes=[
        (
            _BOUND / 2,
            "1 / lambda_max is the step that converges fastest along the steepest direction; the "
            "iteration still converges up to twice that, 2 / lambda_max.",
        ),
        (
            2 * _BOUND,
            "Writing J = u^T M u + ..., the Hessian is 2 M, not M: use the eigenvalues of the "
            "Hessian, the matrix of second derivatives.",
        ),
    ],
)


QUESTIONS = (SAMPLED_GRADIENT, MPPI_PLAN, RICCATI, STEP_BOUND)
register(*QUESTIONS)
