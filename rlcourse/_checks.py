"""Argument checks: the one home of the checks that every module shares.

Each check returns the value in its plain Python form (``int``, ``float``, ``str``, a
Generator) or raises with a message that names the argument, says what it must be and
shows what it got.  The rule for the exception: a value of the wrong type (a float
where a count is needed, a string, ``True``) raises ``TypeError``; a value of the right
type outside its range raises ``ValueError``.  Checks of a domain object's shape (a
policy against its MDP, a network's inputs, an environment's observation) live with
that object.
"""

from __future__ import annotations

import math
import numbers
from typing import Any

import numpy as np


def check_count(value: Any, name: str, minimum: int = 1) -> int:
    """``value`` as an int of at least ``minimum`` (booleans are refused).

    >>> check_count(3, "steps")
    3
    >>> check_count(0, "steps")
    Traceback (most recent call last):
    ...
    ValueError: steps must be a positive integer; got 0
    >>> check_count(2.0, "n_episodes", minimum=0)
    Traceback (most recent call last):
    ...
    TypeError: n_episodes must be a non-negative integer; got 2.0
    """
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise TypeError(f"{name} must be {_count_words(minimum)}; got {value!r}")
    if value < minimum:
        raise ValueError(f"{name} must be {_count_words(minimum)}; got {value!r}")
    return int(value)


def _count_words(minimum: int) -> str:
    return {0: "a non-negative integer", 1: "a positive integer"}.get(minimum, f"an integer >= {minimum}")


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

    >>> check_real(0.5, "alpha", 0.0, 1.0, low_open=True)
    0.5
    >>> check_real(0.0, "alpha", 0.0, 1.0, low_open=True)
    Traceback (most recent call last):
    ...
    ValueError: alpha must be in (0, 1]; got 0.0
    >>> check_real(float("nan"), "q0")
    Traceback (most recent call last):
    ...
    ValueError: q0 must be finite; got nan
    """
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise TypeError(f"{name} must be a real number; got {value!r}")
    x = float(value)
    inside = (low < x if low_open else low <= x) and (x < high if high_open else x <= high)
    if not (inside and math.isfinite(x)):
        raise ValueError(f"{name} must be {_interval(low, high, low_open, high_open)}; got {value!r}")
    return x


def _interval(low: float, high: float, low_open: bool, high_open: bool) -> str:
    if math.isinf(low) and math.isinf(high):
        return "finite"
    if math.isinf(high):
        return f"{'>' if low_open else '>='} {low:g}"
    if math.isinf(low):
        return f"{'<' if high_open else '<='} {high:g}"
    return f"in {'(' if low_open else '['}{low:g}, {high:g}{')' if high_open else ']'}"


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


def check_tol(tol: Any, name: str = "tol") -> float:
    """A tolerance of an iterative solver: a finite number > 0."""
    return check_real(tol, name, 0.0, low_open=True)


def as_generator(seed: Any, name: str = "seed") -> np.random.Generator:
    """The run's random generator: ``seed`` itself if it is a Generator, else ``np.random.default_rng(seed)``.

    The seed must be a non-negative int (or a Generator); never the global ``np.random`` state.

    >>> as_generator(0).integers(10) == np.random.default_rng(0).integers(10)
    np.True_
    >>> as_generator(-1)
    Traceback (most recent call last):
    ...
    TypeError: seed must be a non-negative int or a numpy.random.Generator; got -1
    """
    if isinstance(seed, np.random.Generator):
        return seed
    if isinstance(seed, numbers.Integral) and not isinstance(seed, bool) and seed >= 0:
        return np.random.default_rng(int(seed))
    raise TypeError(f"{name} must be a non-negative int or a numpy.random.Generator; got {seed!r}")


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
