"""RL-aware comparisons of a student's answer with the expected one.

Every comparison returns a :class:`Verdict`: passed or not, and a short
message a student can act on (what was expected and what came back, at the
first few states that differ, by their labels).  None of them uses exact
floating-point equality where the mathematics does not give it:

* :func:`values_close`: values within an absolute tolerance, which the
  question derives from the solver's guarantee (value iteration stopped by
  the rule of :func:`rlcourse.dp.value_iteration` is within ``tol`` of
  ``v*`` in the sup norm);
* :func:`policy_up_to_ties`: a policy is correct when every action it takes
  is optimal within a tolerance (see :func:`rlcourse.dp.optimal_actions`),
  so a policy that breaks ties differently is correct;
* :func:`mean_close_over_seeds`: a stochastic estimate is correct when its
  mean over seeds is within a few standard errors of the truth;
* :func:`means_agree_over_seeds`: a learner that has not converged is
  correct when its estimates have the distribution of the reference
  learner's (two-sample test of the means over seeds, entry by entry);
* :func:`close_in_enough_seeds`: a learner that converges is correct when
  it is within a tolerance of the exact answer in enough of its seeds;
* :func:`frequencies_match`: a random choice (epsilon-greedy) is correct
  when its frequencies over many seeds match its probabilities;
* :func:`array_close`, :func:`choice_equal`: plain arrays and answers.

Decoding.  The harness sends answers as JSON (see
:mod:`rlcourse.grading._harness`); :func:`decode` turns them back into
numpy arrays and Python scalars, and anything else into :class:`Opaque` or
:class:`WrongArity`, which the comparisons report as a wrong type.
"""

from __future__ import annotations

from collections.abc import Callable, Hashable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = [
    "Mismatch",
    "Opaque",
    "Verdict",
    "WrongArity",
    "array_close",
    "as_array",
    "choice_equal",
    "close_in_enough_seeds",
    "decode",
    "frequencies_match",
    "mean_close_over_seeds",
    "means_agree_over_seeds",
    "num",
    "policy_up_to_ties",
    "seed_arrays",
    "values_close",
]

#: How many differing entries a message lists.
SHOW = 3


@dataclass(frozen=True)
class Verdict:
    """Whether an answer is correct, what to tell the student, and (optionally) a hint."""

    passed: bool
    message: str = ""
    hint: str = ""


class Mismatch(Exception):
    """Raised by the helpers below; the message is the verdict's."""


@dataclass(frozen=True)
class Opaque:
    """A returned object that is not a number, string or numeric array."""

    type: str
    text: str

    def describe(self) -> str:
        return f"a {self.type} ({self.text})" if self.text else f"a {self.type}"


@dataclass(frozen=True)
class WrongArity:
    """A function that should return a tuple returned something else."""

    type: str
    length: int | None
    arity: int
    item: str | None = None  # what the answer was, when it was not a tuple or list


_DTYPES = {
    "bool",
    "int8",
    "int16",
    "int32",
    "int64",
    "uint8",
    "uint16",
    "uint32",
    "uint64",
    "float16",
    "float32",
    "float64",
    "longdouble",
}


def decode(data: Mapping[str, Any]) -> Any:
    """Turn the harness's JSON back into arrays and scalars.

    Examples
    --------
    >>> decode({"kind": "array", "dtype": "int64", "shape": [2], "data": [1, 0]}).tolist()
    [1, 0]
    >>> decode({"kind": "other", "type": "dict", "repr": "{}"})
    Opaque(type='dict', text='{}')
    """
    kind = data.get("kind")
    if kind == "none":
        return None
    if kind == "str":
        return str(data["value"])
    if kind == "scalar":
        if data["dtype"] not in _DTYPES:
            raise ValueError(f"unknown dtype {data['dtype']!r}")
        return np.asarray(data["value"], dtype=data["dtype"])[()]
    if kind == "array":
        if data["dtype"] not in _DTYPES:
            raise ValueError(f"unknown dtype {data['dtype']!r}")
        shape = tuple(int(n) for n in data["shape"])
        flat = np.array(data["data"], dtype=data["dtype"])
        if flat.ndim != 1 or flat.size != int(np.prod(shape, dtype=np.int64)):
            raise ValueError(f"{flat.size} numbers do not fill shape {shape}")
        return flat.reshape(shape)
    if kind == "tuple":
        return tuple(decode(item) for item in data["items"])
    if kind == "list":
        return [decode(item) for item in data["items"]]
    if kind == "wrong_arity":
        item = data.get("item")
        return WrongArity(
            str(data["type"]),
            data.get("length"),
            int(data["arity"]),
            describe(decode(item)) if isinstance(item, dict) else None,
        )
    if kind == "other":
        return Opaque(str(data["type"]), str(data.get("repr", "")))
    raise ValueError(f"unknown answer kind {kind!r}")


# ----------------------------------------------------------------------
# Formatting
# ----------------------------------------------------------------------


def num(x: Any) -> str:
    """A number rounded for a message: 4 significant digits.

    Examples
    --------
    >>> num(0.70530), num(8.0), num(-1e-7), num(float("nan")), num(3)
    ('0.7053', '8', '-1e-07', 'nan', '3')
    """
    x = float(x)
    if x == 0:
        return "0"
    return f"{x:.4g}"


def num_pair(expected: Any, got: Any) -> tuple[str, str]:
    """Two numbers with enough digits to show that they differ.

    Examples
    --------
    >>> num_pair(8.0, 7.0), num_pair(8.0, 8.0000004), num_pair(0.5, float("nan"))
    (('8', '7'), ('8', '8.0000004'), ('0.5', 'nan'))
    """
    e, g = float(expected), float(got)
    if not (np.isfinite(e) and np.isfinite(g)) or e == g:
        return num(e), num(g)
    digits = 4
    while digits < 17 and f"{e:.{digits}g}" == f"{g:.{digits}g}":
        digits += 1
    return f"{e:.{digits}g}", f"{g:.{digits}g}"


def label(labels: Sequence[Hashable] | None, i: int) -> str:
    from rlcourse.mdp import format_label

    if labels is None:
        return str(i)
    return format_label(labels[i])


def describe(got: Any) -> str:
    """What an answer is, for a type error."""
    if isinstance(got, Opaque):
        return got.describe()
    if isinstance(got, WrongArity):
        if got.length is None and got.item is not None:
            return got.item
        return f"a {got.type}" + (f" of length {got.length}" if got.length is not None else "")
    if got is None:
        return "None"
    if isinstance(got, str):
        return f"the string {got!r}"
    if isinstance(got, np.ndarray):
        return f"an array of shape {got.shape} and dtype {got.dtype}" if got.ndim else f"the number {num(got)}"
    if isinstance(got, np.generic):
        return f"the number {num(got)}" if got.dtype.kind in "iuf" else f"the value {got!r}"
    if isinstance(got, (tuple, list)):
        return f"a {type(got).__name__} of length {len(got)}"
    return f"a {type(got).__name__}"


def unpack(got: Any, names: Sequence[str]) -> tuple:
    """Split a tuple answer into its items, or raise :class:`Mismatch`."""
    if len(names) == 1:
        return (got,)
    if isinstance(got, tuple) and len(got) == len(names):
        return got
    return_names = ", ".join(names)
    raise Mismatch(f"expected a tuple ({return_names}); got {describe(got)}")


def as_array(got: Any, name: str, shape: tuple[int, ...], *, integer: bool = False) -> np.ndarray:
    """``got`` as a finite float (or integer) array of ``shape``, or raise :class:`Mismatch`."""
    if isinstance(got, np.generic):
        got = np.asarray(got)
    if not isinstance(got, np.ndarray):
        raise Mismatch(f"{name} should be an array of shape {shape}; got {describe(got)}")
    if got.shape != tuple(shape):
        raise Mismatch(f"{name} should have shape {tuple(shape)}; got shape {got.shape}")
    if integer:
        if got.dtype.kind == "f" and np.all(np.isfinite(got)) and np.all(got == np.round(got)):
            got = got.astype(np.int64)
        if got.dtype.kind not in "iu":
            raise Mismatch(f"{name} should hold integer action indices; got dtype {got.dtype}")
        return got
    if got.dtype.kind not in "biuf":
        raise Mismatch(f"{name} should be numeric; got dtype {got.dtype}")
    got = got.astype(np.float64)
    bad = np.flatnonzero(~np.isfinite(got.ravel()))
    if bad.size:
        index = np.unravel_index(bad[0], got.shape)
        where = ", ".join(str(int(i)) for i in index)
        raise Mismatch(
            f"{name} contains {got[index]} (not a finite number) at [{where}]"
            + (f" and {bad.size - 1} more entries" if bad.size > 1 else "")
        )
    return got


def state_errors(
    name: str,
    expected: np.ndarray,
    got: np.ndarray,
    atol: float,
    labels: Sequence[Hashable] | None,
    tol_text: str | None = None,
) -> str:
    """A message listing the states where ``|got - expected| > atol``, largest errors first."""
    err = np.abs(got - expected)
    bad = np.flatnonzero(err > atol)
    order = bad[np.argsort(-err[bad], kind="stable")][:SHOW]
    tol_text = num(atol) if tol_text is None else tol_text
    lines = [
        f"{name} is off by more than {tol_text} at {bad.size} of {expected.size} states "
        f"(largest error {num(err.max())}):"
    ]
    for s in order:
        e, g = num_pair(expected[s], got[s])
        lines.append(f"  state {label(labels, s)}: expected {e}, got {g}")
    return "\n".join(lines)


# ----------------------------------------------------------------------
# Comparisons
# ----------------------------------------------------------------------


def values_close(
    expected: np.ndarray,
    got: Any,
    *,
    atol: float,
    name: str = "v",
    labels: Sequence[Hashable] | None = None,
    tol_text: str | None = None,
) -> Verdict:
    """State values within ``atol`` of the expected ones in the sup norm.

    ``tol_text`` is the tolerance as the message states it (default:
    ``atol`` rounded), for when ``atol`` includes an allowance for rounding.

    Examples
    --------
    >>> values_close(np.array([8.0, 10.0]), np.array([8.0, 10.0 + 1e-7]), atol=1e-6)
    Verdict(passed=True, message='', hint='')
    >>> print(values_close(np.array([8.0, 10.0]), np.array([7.0, 10.0]), atol=1e-6,
    ...                    labels=("A", "B")).message)
    v is off by more than 1e-06 at 1 of 2 states (largest error 1):
      state 'A': expected 8, got 7
    """
    expected = np.asarray(expected, dtype=np.float64)
    try:
        got = as_array(got, name, expected.shape)
    except Mismatch as err:
        return Verdict(False, str(err))
    if np.max(np.abs(got - expected), initial=0.0) <= atol:
        return Verdict(True)
    return Verdict(False, state_errors(name, expected, got, atol, labels, tol_text))


def policy_up_to_ties(
    q: np.ndarray,
    got: Any,
    *,
    atol: float,
    name: str = "policy",
    state_labels: Sequence[Hashable] | None = None,
    action_labels: Sequence[Hashable] | None = None,
) -> Verdict:
    """A deterministic policy that takes, in every state, an action optimal within ``atol``.

    ``q`` holds the true action values (for example ``bellman_backup(mdp,
    v_star)``); an action ``a`` is optimal in ``s`` when ``q[s, a] >=
    max_b q[s, b] - atol``, as in :func:`rlcourse.dp.optimal_actions`, so
    any tie-breaking is accepted.

    Examples
    --------
    >>> q = np.array([[0.0, 0.0], [2.0, 1.0]])       # a tie in the first state
    >>> policy_up_to_ties(q, np.array([1, 0]), atol=1e-9).passed
    True
    >>> print(policy_up_to_ties(q, np.array([0, 1]), atol=1e-9, action_labels=("stay", "move")).message)
    policy takes a non-optimal action in 1 of 2 states:
      state 1: got 'move' (q = 1), optimal 'stay' (q = 2)
    """
    from rlcourse.dp import optimal_actions

    q = np.asarray(q, dtype=np.float64)
    S, A = q.shape
    try:
        got = as_array(got, name, (S,), integer=True)
    except Mismatch as err:
        return Verdict(False, str(err))
    out = np.flatnonzero((got < 0) | (got >= A))
    if out.size:
        s = out[0]
        return Verdict(False, f"{name}[{label(state_labels, s)}] = {int(got[s])} is not an action index in 0..{A - 1}")
    ok = optimal_actions(q, atol=atol)
    bad = np.flatnonzero(~ok[np.arange(S), got])
    if not bad.size:
        return Verdict(True)
    lines = [f"{name} takes a non-optimal action in {bad.size} of {S} states:"]
    for s in bad[:SHOW]:
        best = np.flatnonzero(ok[s])
        names = " or ".join(label(action_labels, a) for a in best)
        lines.append(
            f"  state {label(state_labels, s)}: got {label(action_labels, got[s])} "
            f"(q = {num(q[s, got[s]])}), optimal {names} (q = {num(q[s, best[0]])})"
        )
    return Verdict(False, "\n".join(lines))


def magnitude(x: np.ndarray) -> float:
    """``max(1, max |x|)``: the scale that relative tolerances of answers are taken against."""
    return max(1.0, float(np.max(np.abs(x), initial=0.0)))


def close_to(name: str, rtol: float = 1e-9) -> Callable[..., Verdict]:
    """A question's ``compare``: the answer within ``rtol`` times the magnitude of ``expected[name]`` of it.

    Examples
    --------
    >>> compare = close_to("w")
    >>> compare({}, {"w": np.array([1.0, 2.0])}, np.array([1.0, 2.0 + 1e-12]), {}).passed
    True
    >>> print(compare({}, {"w": np.array([1.0, 2.0])}, np.array([1.0, 2.5]), {}).message)
    w differs at 1 of 2 entries; first: [1] expected 2, got 2.5
    """

    def compare(args: Mapping[str, Any], expected: dict, got: Any, options: Mapping[str, Any]) -> Verdict:
        return relatively_close(expected[name], got, name, rtol)

    return compare


def relatively_close(expected: np.ndarray, got: Any, name: str, rtol: float = 1e-9) -> Verdict:
    """``got`` equal to ``expected`` entry by entry within ``rtol`` times its magnitude (:func:`magnitude`).

    >>> relatively_close(np.array([1e6, 0.0]), np.array([1e6 + 1e-4, 1e-4]), "v").passed
    True
    """
    return array_close(expected, got, atol=rtol * magnitude(expected), name=name)


def action_values_close(
    expected: np.ndarray,
    got: Any,
    *,
    atol: float,
    name: str = "q",
    states: Sequence[Hashable] | None = None,
    actions: Sequence[Hashable] | None = None,
) -> Verdict:
    """A table of action values ``(S, A)``, entry by entry within ``atol``; the message names states and actions.

    Examples
    --------
    >>> q = np.array([[1.0, 2.0], [3.0, 4.0]])
    >>> print(action_values_close(q, q + [[0, 0], [0.5, 0]], atol=1e-9, states=("A", "B")).message)
    q is wrong in 1 of 4 entries; first:
      q[s='B', a=0]: expected 3, got 3.5
    """
    expected = np.asarray(expected, dtype=np.float64)
    try:
        got = as_array(got, name, expected.shape)
    except Mismatch as err:
        return Verdict(False, str(err))
    bad = np.argwhere(np.abs(got - expected) > atol)
    if not len(bad):
        return Verdict(True)
    lines = [f"{name} is wrong in {len(bad)} of {got.size} entries; first:"]
    for s, a in bad[:SHOW]:
        e, g = num_pair(expected[s, a], got[s, a])
        lines.append(f"  {name}[s={label(states, s)}, a={label(actions, a)}]: expected {e}, got {g}")
    return Verdict(False, "\n".join(lines))


def array_close(expected: np.ndarray, got: Any, *, atol: float, rtol: float = 0.0, name: str = "answer") -> Verdict:
    """Any array, entry by entry, within ``atol + rtol * |expected|``.

    Examples
    --------
    >>> print(array_close(np.eye(2), np.zeros((2, 2)), atol=1e-9, name="A").message)
    A differs at 2 of 4 entries; first: [0, 0] expected 1, got 0
    """
    expected = np.asarray(expected, dtype=np.float64)
    try:
        got = as_array(got, name, expected.shape)
    except Mismatch as err:
        return Verdict(False, str(err))
    bad = np.argwhere(np.abs(got - expected) > atol + rtol * np.abs(expected))
    if not len(bad):
        return Verdict(True)
    index = tuple(int(i) for i in bad[0])
    where = ", ".join(map(str, index))
    e, g = num_pair(expected[index], got[index])
    return Verdict(
        False, f"{name} differs at {len(bad)} of {expected.size} entries; first: [{where}] expected {e}, got {g}"
    )


def choice_equal(
    expected: str, got: Any, *, choices: Sequence[str], format_only: bool = False, name: str = "answer"
) -> Verdict:
    """A multiple-choice answer: one of ``choices`` (case and spaces ignored), equal to ``expected``.

    With ``format_only`` only the form is checked (the public test of a
    multiple-choice question must not give the answer away).

    Examples
    --------
    >>> choice_equal("b", " B", choices="abcd").passed
    True
    >>> print(choice_equal("b", "e", choices="abcd").message)
    answer should be one of 'a', 'b', 'c', 'd'; got the string 'e'
    """
    options = ", ".join(repr(c) for c in choices)
    if not isinstance(got, str) or got.strip().lower() not in choices:
        return Verdict(False, f"{name} should be one of {options}; got {describe(got)}")
    if format_only or got.strip().lower() == expected:
        return Verdict(True)
    return Verdict(False, f"{name} {got.strip().lower()!r} is not correct")


def mean_close_over_seeds(
    truth: float, samples: Sequence[Any], *, z: float = 4.0, atol: float = 0.0, name: str = "estimate"
) -> Verdict:
    """A stochastic estimate, correct when its mean over seeds is within ``z`` standard errors.

    With ``n`` seeds giving estimates ``x_i``, the test passes when
    ``|mean(x) - truth| <= z * std(x, ddof=1) / sqrt(n) + atol``: an
    unbiased estimator fails it with probability about ``2 * (1 - Phi(z))``
    (6e-5 for ``z = 4``), while a biased one fails it once its bias exceeds
    a few standard errors.  A single fixed seed would instead compare one
    random number with another.

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> mean_close_over_seeds(1.0, list(1.0 + 0.1 * rng.standard_normal(20))).passed
    True
    >>> print(mean_close_over_seeds(1.0, [1.5, 1.6, 1.4, 1.5]).message)
    estimate: the mean over 4 seeds is 1.5, but the true value is 1 (allowed: 0.1633, that is 4 standard errors)
    """
    values = []
    for i, x in enumerate(samples):
        try:
            if isinstance(x, (int, float, np.generic)) and not isinstance(x, bool):
                x = np.asarray(x, dtype=float)
            values.append(float(as_array(x, f"{name} (seed {i})", ())))
        except Mismatch as err:
            return Verdict(False, str(err))
    if len(values) < 2:
        return Verdict(False, f"{name}: need at least two seeds, got {len(values)}")
    x = np.array(values)
    se = float(np.std(x, ddof=1) / np.sqrt(x.size))
    allowed = z * se + atol
    if abs(float(x.mean()) - truth) <= allowed:
        return Verdict(True)
    return Verdict(
        False,
        f"{name}: the mean over {x.size} seeds is {num(x.mean())}, but the true value is "
        f"{num(truth)} (allowed: {num(allowed)}, that is {z:g} standard errors)",
    )


def seed_arrays(samples: Sequence[Any], name: str, shape: tuple[int, ...]) -> np.ndarray:
    """The answers of a seeded case as one float array of shape ``(n,) + shape``, or raise :class:`Mismatch`."""
    if not isinstance(samples, (list, tuple)):
        raise Mismatch(f"{name}: expected one answer per seed; got {describe(samples)}")
    rows = []
    for i, x in enumerate(samples):
        if isinstance(x, (int, float, np.generic)) and not isinstance(x, bool):
            x = np.asarray(x, dtype=float)
        rows.append(as_array(x, f"{name} (run {i + 1} of {len(samples)})", shape))
    return np.array(rows).reshape((len(rows),) + tuple(shape))


def means_agree_over_seeds(
    reference: Any,
    samples: Sequence[Any],
    *,
    z: float = 5.0,
    atol: float = 0.0,
    name: str = "estimate",
    labels: Sequence[Hashable] | None = None,
    truth: Any = None,
    what: str = "state",
) -> Verdict:
    r"""A stochastic learner whose estimates have the distribution of the reference learner's.

    Before a learner has converged its estimates are not close to the true
    values, and a correct implementation that draws its random numbers in
    another order gives other numbers than the reference: neither a fixed
    value nor a fixed seed can judge it.  What a correct implementation
    shares with the reference is the *distribution* of its estimates.
    With the student's ``n`` runs ``x_i`` and the reference's ``m`` runs
    ``y_j`` (independent seeds), entry ``k`` passes when

    .. math::

        |\bar x_k - \bar y_k| \le z \sqrt{s_{x,k}^2 / n + s_{y,k}^2 / m} + \text{atol},

    Welch's two-sample test of the means.  For two samples of the same
    distribution a difference of ``z = 5`` standard errors has a
    probability of order ``1e-5`` per entry (somewhat more for small
    samples, whose t-distribution has heavier tails); a mistaken learner
    (a swapped step size and discount, a missing max) differs by tens or
    hundreds of standard errors.  ``atol`` covers entries that hardly vary
    (a state never visited keeps its initial value in every run).

    Parameters
    ----------
    reference : array_like, shape (m, K) or (m,)
        The reference learner's estimates, one row per run.
    samples : sequence of array_like, each of shape (K,) (or scalars)
        The student's estimates, one per seed.
    z, atol : float
    name : str
    labels : sequence, optional
        Names of the ``K`` entries (state labels), for the message.
    truth : array_like, shape (K,), optional
        The exact values, shown in the message (not used in the test).
    what : str
        What an entry is, for the message.

    Examples
    --------
    >>> reference = np.array([0.9, 1.1] * 15)            # 30 runs of a scalar estimate
    >>> means_agree_over_seeds(reference, [0.95, 1.1] * 10).passed
    True
    >>> print(means_agree_over_seeds(reference, [1.5, 1.7] * 10, labels=("A",), truth=[1.0]).message)
    estimate: the mean over your 20 runs differs from the reference learner's (30 runs) by more than 5 standard errors at 1 of 1 states:
      state 'A': your mean 1.6 (sd 0.1026), the reference's 1 (sd 0.1017), allowed difference 0.1476; exact value 1
    """
    ref = np.asarray(reference, dtype=np.float64)
    if ref.ndim == 1:
        ref = ref[:, None]
    m, K = ref.shape
    shape = (K,) if np.ndim(reference) == 2 else ()
    try:
        x = seed_arrays(samples, name, shape).reshape(-1, K)
    except Mismatch as err:
        return Verdict(False, str(err))
    n = x.shape[0]
    if n < 2 or m < 2:
        return Verdict(False, f"{name}: need at least two runs on each side (got {n} and {m})")
    se = np.sqrt(x.var(axis=0, ddof=1) / n + ref.var(axis=0, ddof=1) / m)
    diff = np.abs(x.mean(axis=0) - ref.mean(axis=0))
    allowed = z * se + atol
    bad = np.flatnonzero(diff > allowed)
    if not bad.size:
        return Verdict(True)
    order = bad[np.argsort(-(diff[bad] - allowed[bad]), kind="stable")][:SHOW]
    lines = [
        f"{name}: the mean over your {n} runs differs from the reference learner's ({m} runs) by more "
        f"than {z:g} standard errors at {bad.size} of {K} {what}s:"
    ]
    exact = None if truth is None else np.asarray(truth, dtype=float).reshape(-1)
    for k in order:
        line = (
            f"  {what} {label(labels, k)}: your mean {num(x[:, k].mean())} (sd {num(x[:, k].std(ddof=1))}), "
            f"the reference's {num(ref[:, k].mean())} (sd {num(ref[:, k].std(ddof=1))}), "
            f"allowed difference {num(allowed[k])}"
        )
        if exact is not None:
            line += f"; exact value {num(exact[k])}"
        lines.append(line)
    return Verdict(False, "\n".join(lines))


def close_in_enough_seeds(
    truth: Any,
    samples: Sequence[Any],
    *,
    atol: float,
    min_ok: int,
    name: str = "estimate",
    labels: Sequence[Hashable] | None = None,
) -> Verdict:
    """A converging learner: within ``atol`` of the exact answer (sup norm) in at least ``min_ok`` seeds.

    For a learner that converges to the exact answer (Q-learning with a
    constant step size on a deterministic problem, say), closeness is a
    property of each run; a run can still miss through bad luck (a state
    explored too little), so the criterion asks for enough runs, not all.
    ``min_ok`` is chosen so that the reference learner, whose success rate
    per run is measured, fails it with a negligible probability.

    Examples
    --------
    >>> truth = np.array([1.0, 2.0])
    >>> close_in_enough_seeds(truth, [truth, truth + 0.5, truth], atol=0.01, min_ok=2).passed
    True
    >>> print(close_in_enough_seeds(truth, [truth + 0.5, truth, truth + [0.0, 0.1]], atol=0.01, min_ok=2,
    ...                             name="v", labels=("A", "B")).message)
    v was within 0.01 of the exact values everywhere in 1 of 3 runs (at least 2 needed); run 1:
      v is off by more than 0.01 at 2 of 2 states (largest error 0.5):
        state 'A': expected 1, got 1.5
        state 'B': expected 2, got 2.5
    """
    exact = np.asarray(truth, dtype=np.float64)
    try:
        x = seed_arrays(samples, name, exact.shape)
    except Mismatch as err:
        return Verdict(False, str(err))
    errors = np.abs(x - exact).reshape(len(x), -1).max(axis=1, initial=0.0)
    ok = errors <= atol
    if int(ok.sum()) >= min_ok:
        return Verdict(True)
    first = int(np.flatnonzero(~ok)[0])
    detail = state_errors(name, exact.reshape(-1), x[first].reshape(-1), atol, labels)
    return Verdict(
        False,
        f"{name} was within {num(atol)} of the exact values everywhere in {int(ok.sum())} of "
        f"{len(x)} runs (at least {min_ok} needed); run {first + 1}:\n"
        + "\n".join("  " + line for line in detail.splitlines()),
    )


def frequencies_match(
    probabilities: Any,
    samples: Sequence[Any],
    *,
    z: float = 5.0,
    name: str = "action",
    labels: Sequence[Hashable] | None = None,
) -> Verdict:
    r"""A random choice whose frequencies over many seeds match its probabilities.

    Each sample must be an integer index in ``0 .. K-1`` (an ``int`` or a
    numpy integer: a float, even ``1.0``, is refused, as it is most likely a
    value of ``Q`` returned in place of an action).  With ``n`` samples, the
    frequency ``f_k`` of index ``k`` passes when ``|f_k - p_k| \le z
    \sqrt{p_k (1 - p_k) / n}``: a binomial test per index (an index of
    probability 0 or 1 must have frequency exactly 0 or 1).

    Examples
    --------
    >>> p = np.array([0.85, 0.05, 0.05, 0.05])
    >>> frequencies_match(p, [0] * 3400 + [1] * 200 + [2] * 200 + [3] * 200).passed
    True
    >>> print(frequencies_match(p, [0] * 3800 + [1] * 200).message)
    action frequencies over 4000 calls do not match the probabilities:
      action 0: probability 0.85, frequency 0.95 (allowed difference 0.02823)
      action 2: probability 0.05, frequency 0 (allowed difference 0.01723)
      action 3: probability 0.05, frequency 0 (allowed difference 0.01723)
    """
    p = np.asarray(probabilities, dtype=np.float64)
    K = p.size
    values = []
    for i, x in enumerate(samples):
        if isinstance(x, np.ndarray) and x.ndim == 0:
            x = x[()]
        if isinstance(x, (float, np.floating)):
            return Verdict(
                False,
                f"{name} should be an integer index in 0..{K - 1}; call {i + 1} returned {describe(x)}, a float",
                hint=f"return the index of the action (an int, as np.argmax or rng.integers give), "
                f"not its value: a float such as {num(x)} looks like a value Q(s, a)",
            )
        if not isinstance(x, (int, np.integer)) or isinstance(x, (bool, np.bool_)):
            return Verdict(
                False, f"{name} should be an integer index in 0..{K - 1}; call {i + 1} returned {describe(x)}"
            )
        if not 0 <= int(x) < K:
            return Verdict(False, f"{name} should be an index in 0..{K - 1}; call {i + 1} returned {int(x)}")
        values.append(int(x))
    n = len(values)
    if n == 0:
        return Verdict(False, f"{name}: no samples")
    freq = np.bincount(values, minlength=K) / n
    allowed = z * np.sqrt(p * (1.0 - p) / n) + 1e-12
    bad = np.flatnonzero(np.abs(freq - p) > allowed)
    if not bad.size:
        return Verdict(True)
    lines = [f"{name} frequencies over {n} calls do not match the probabilities:"]
    for k in bad[:4]:
        lines.append(
            f"  {name} {label(labels, k)}: probability {num(p[k])}, frequency {num(freq[k])} "
            f"(allowed difference {num(allowed[k])})"
        )
    return Verdict(False, "\n".join(lines))
