"""Frozen results: the one helper every solver and learner uses to return its dataclass."""

from __future__ import annotations

from typing import TypeVar

import numpy as np

T = TypeVar("T")


def frozen_result(cls: type[T], **fields) -> T:
    """``cls(**fields)`` with every numpy array among the fields made read-only.

    The result dataclasses are frozen, which stops reassigning a field but
    not writing into an array field; this stops that too, so that a result
    cannot be changed by accident after it is returned (``result.v[0] = 1``
    raises ``ValueError: assignment destination is read-only``).

    >>> from dataclasses import dataclass
    >>> @dataclass(frozen=True)
    ... class Result:
    ...     v: np.ndarray
    >>> r = frozen_result(Result, v=np.zeros(2))
    >>> r.v.flags.writeable
    False
    """
    for value in fields.values():
        if isinstance(value, np.ndarray):
            value.flags.writeable = False
    return cls(**fields)
