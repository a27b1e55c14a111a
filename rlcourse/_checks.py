"""Argument checks: the one home of the checks that the modules share.

Each check returns the value in its plain form (``int``, ``float``, ``str``, a Generator, an
array) or raises with a message that names the argument, says what it must be and shows
what it got.  A number of the wrong type (a string, ``True``, an array) raises ``TypeError``,
a number out of range ``ValueError``; a count that is not an integer of at least its minimum
raises ``ValueError`` whatever it is.  Checks of a domain object's shape (a policy against its
MDP, a network's inputs, an environment's observation) live with that object.
"""

from __future__ import annotations

import math
import numbers
from typing import Any

import numpy as np


def check_count(value: Any, name: str, minimum: int = 1) -> int:
    """``value`` as an int of at least ``minimum``, or a ValueError naming it (booleans are refused).

    >>> check_count(3, "steps")
    3
    >>> check_count(0, "steps")
    Traceback (most recent call last):
    ...
    ValueError: steps must be an integer >= 1; got 0
    >>> check_count(2.5, "n_episodes", minimum=0)
    Traceback (most recent call last):
    ...
    ValueError: n_episodes must be a non-negative integer; got 2.5
    """
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < minimum:
        what = "a non-negative integer" if minimum == 0 else f"an integer >= {minimum}"
        raise ValueError(f"{name} must be {what}; got {value!r}")
    return int(value)


def check_real(
    value: Any,
    name: str,
    low: float = -math.inf,
    high: float = math.inf,
    *,
    low_open: bool = False,
    high_open: bool = False,
) -> float:
    """``value`` as a finite float in the interval from ``low`` to ``high`` (closed unless said open).

    >>> check_real(0.5, "alpha", 0, 1, low_open=True)
    0.5
    >>> check_real(0.0, "alpha", 0, 1, low_open=True)
    Traceback (most recent call last):
    ...
    ValueError: alpha must be in (0, 1]; got 0.0
    >>> check_real(float("nan"), "q0")
    Traceback (most recent call last):
    ...
    ValueError: q0 must be a finite number; got nan
    """
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise TypeError(f"{name} must be a number; got {value!r}")
    x = float(value)
    inside = (low < x if low_open else low <= x) and (x < high if high_open else x <= high)
    if not (inside and math.isfinite(x)):
        raise ValueError(f"{name} must be {_interval(low, high, low_open, high_open)}; got {value!r}")
    return x


def _interval(low: float, high: float, low_open: bool, high_open: bool) -> str:
    if math.isinf(low) and math.isinf(high):
        return "a finite number"
    if math.isinf(high):
        return f"a finite number {'>' if low_open else '>='} {low:g}"
    if math.isinf(low):
        return f"a finite number {'<' if high_open else '<='} {high:g}"
    return f"in {'(' if low_open else '['}{low:g}, {high:g}{')' if high_open else ']'}"


def check_positive(value: Any, name: str, *, allow_zero: bool = False) -> float:
    """``value`` as a finite float ``> 0`` (``>= 0`` with ``allow_zero``): :func:`check_real` from 0.

    >>> check_positive(0.5, "sigma")
    0.5
    >>> check_positive(0.0, "sigma")
    Traceback (most recent call last):
    ...
    ValueError: sigma must be a finite number > 0; got 0.0
    """
    return check_real(value, name, 0.0, low_open=not allow_zero)


def check_gamma(gamma: Any, name: str = "gamma") -> float:
    """A discount factor: a number in ``[0, 1]``.

    >>> check_gamma(1)
    1.0
    >>> check_gamma(1.5)
    Traceback (most recent call last):
    ...
    ValueError: gamma must be in [0, 1]; got 1.5
    """
    return check_real(gamma, name, 0.0, 1.0)


def check_choice(value: Any, choices: tuple[str, ...], name: str) -> str:
    """``value`` if it is one of ``choices``, or a ValueError listing them.

    >>> check_choice("sarsa", ("q_learning", "sarsa"), "update")
    'sarsa'
    """
    if value not in choices:
        raise ValueError(f"{name} must be one of {list(choices)}; got {value!r}")
    return str(value)


def check_callable(value: Any, name: str, what: str) -> Any:
    """``value`` if it can be called, else a TypeError saying what ``name`` should be.

    >>> check_callable(len, "f", "a function f(x, u) -> x'") is len
    True
    >>> check_callable(3, "f", "a function f(x, u) -> x'")
    Traceback (most recent call last):
    ...
    TypeError: f must be a function f(x, u) -> x'; got 3 (int)
    """
    if not callable(value):
        raise TypeError(f"{name} must be {what}; got {value!r} ({type(value).__name__})")
    return value


def check_generator(rng: Any, name: str = "rng") -> np.random.Generator:
    """The run's random generator: ``rng`` itself if it is a Generator, else ``np.random.default_rng(rng)``.

    The seed must be a non-negative int (or a Generator); never the global ``np.random`` state.

    >>> check_generator(0).random() == np.random.default_rng(0).random()
    True
    >>> check_generator(np.random)
    Traceback (most recent call last):
    ...
    TypeError: rng must be a numpy.random.Generator or a non-negative int seed (never the global np.random); got module
    >>> check_generator(-1, "seed")
    Traceback (most recent call last):
    ...
    TypeError: seed must be a numpy.random.Generator or a non-negative int seed (never the global np.random); got -1
    """
    if isinstance(rng, np.random.Generator):
        return rng
    if isinstance(rng, numbers.Integral) and not isinstance(rng, bool) and rng >= 0:
        return np.random.default_rng(int(rng))
    shown = repr(rng) if rng is None or isinstance(rng, (numbers.Number, str)) else type(rng).__name__
    raise TypeError(
        f"{name} must be a numpy.random.Generator or a non-negative int seed (never the global np.random); got {shown}"
    )


def check_finite(value: Any, name: str) -> np.ndarray:
    """``value`` as a float64 array of any shape, every entry a finite number.

    >>> check_finite([0.5, float("inf")], "theta")
    Traceback (most recent call last):
    ...
    ValueError: theta contains NaN or infinite values
    >>> check_finite("up", "theta")
    Traceback (most recent call last):
    ...
    ValueError: theta must be numeric; got 'up'
    """
    try:
        a = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be numeric; got {value!r}") from None
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} contains NaN or infinite values")
    return a


def check_array(value: Any, name: str, *, ndim: tuple[int, ...], what: str) -> np.ndarray:
    """``value`` as a finite float64 array with one of the numbers of dimensions ``ndim``.

    ``what`` describes the expected shape in the message ("a control sequence of shape (N,) or (N, m)").

    >>> check_array([[1.0, 2.0]], "x0", ndim=(1,), what="a state vector of shape (n,)")
    Traceback (most recent call last):
    ...
    ValueError: x0 must be a state vector of shape (n,); got shape (1, 2)
    """
    try:
        a = np.array(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise TypeError(f"{name} must be {what}, of numbers; got {value!r}") from None
    if a.ndim not in ndim or 0 in a.shape:
        raise ValueError(f"{name} must be {what}; got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} contains NaN or infinite values")
    return a


def check_tol(tol: Any, name: str = "tol") -> float:
    """A tolerance of an iterative solver: a finite number > 0."""
    return check_positive(tol, name)


def check_snapshots(snapshots: Any, n_episodes: int) -> tuple[int, ...]:
    """Episode counts after which a learner copies its estimate, sorted and checked against ``n_episodes``."""
    try:
        episodes = sorted({int(k) for k in snapshots})
    except (TypeError, ValueError):
        raise TypeError(f"snapshots must be a sequence of episode counts; got {snapshots!r}") from None
    bad = [k for k in episodes if not 0 <= k <= n_episodes]
    if bad:
        raise ValueError(f"snapshots must be episode counts in 0..n_episodes = {n_episodes}; got {bad}")
    return tuple(episodes)


def env_name(env: Any) -> str:
    """How an error message names an environment: its registered id, else its class."""
    spec = getattr(env, "spec", None)
    if spec is not None and getattr(spec, "id", None):
        return f"environment {spec.id!r}"
    return f"environment {type(getattr(env, 'unwrapped', env)).__name__}"
