"""Argument checks shared by the environments, the walker study, trajectory optimisation and policy gradient."""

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
    """
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < minimum:
        raise ValueError(f"{name} must be an integer >= {minimum}; got {value!r}")
    return int(value)


def check_choice(value: Any, choices: tuple[str, ...], name: str) -> str:
    """``value`` if it is one of ``choices``, or a ValueError listing them.

    >>> check_choice("sarsa", ("q_learning", "sarsa"), "update")
    'sarsa'
    """
    if value not in choices:
        raise ValueError(f"{name} must be one of {list(choices)}; got {value!r}")
    return str(value)


def check_positive(value: Any, name: str, *, allow_zero: bool = False) -> float:
    """``value`` as a finite float ``> 0`` (``>= 0`` with ``allow_zero``), or an error naming it.

    A non-number (a string, a boolean, an array) is a TypeError; a number out of
    range, NaN or infinite is a ValueError.

    >>> check_positive(0.5, "sigma")
    0.5
    >>> check_positive(0.0, "sigma")
    Traceback (most recent call last):
    ...
    ValueError: sigma must be a finite number > 0; got 0.0
    """
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise TypeError(f"{name} must be a number; got {value!r}")
    if not math.isfinite(value) or value < 0 or (value == 0 and not allow_zero):
        raise ValueError(f"{name} must be a finite number {'>= 0' if allow_zero else '> 0'}; got {value!r}")
    return float(value)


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


def check_generator(rng: Any, name: str = "rng") -> Any:
    """A ``numpy.random.Generator``: ``rng`` itself, or ``np.random.default_rng(rng)`` for an int seed.

    >>> check_generator(0).random() == np.random.default_rng(0).random()
    True
    >>> check_generator(np.random)
    Traceback (most recent call last):
    ...
    TypeError: rng must be a numpy.random.Generator or a non-negative int seed (never the global np.random); got module
    """
    if isinstance(rng, np.random.Generator):
        return rng
    if isinstance(rng, numbers.Integral) and not isinstance(rng, bool) and rng >= 0:
        return np.random.default_rng(int(rng))
    raise TypeError(
        f"{name} must be a numpy.random.Generator or a non-negative int seed (never the global np.random); "
        f"got {type(rng).__name__}"
    )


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
