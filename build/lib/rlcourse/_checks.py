"""Argument checks shared by the environments and the walker study."""

from __future__ import annotations

import numbers
from typing import Any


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
