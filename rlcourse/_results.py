"""How solvers and learners report: frozen results, the convergence warning, the progress bar."""

from __future__ import annotations

import warnings
from collections.abc import Iterable
from typing import TypeVar

import numpy as np

T = TypeVar("T")


class ConvergenceWarning(RuntimeWarning):
    """An iterative solver stopped at ``max_iter`` without meeting its tolerance."""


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


def warn_not_converged(solver: str, max_iter: int, last: float, needed: float, what: str = "last change") -> None:
    """The :class:`ConvergenceWarning` of a solver that stopped at ``max_iter``, pointing at its caller."""
    warnings.warn(
        f"{solver} did not converge in max_iter={max_iter} iterations "
        f"({what} {last:.3g}, needed <= {needed:.3g}); the result has converged=False",
        ConvergenceWarning,
        stacklevel=3,
    )


def progress_bar(iterable: Iterable[T], progress: bool, desc: str, **tqdm_options) -> Iterable[T]:
    """``iterable`` itself, or wrapped in a tqdm bar (a widget in a notebook) when ``progress`` is true.

    The progress convention of every learner and solver: a ``progress`` argument, a
    bar only when it is true, and a default of true only where a run with the default
    arguments takes long enough to need one (see CONTRIBUTING.md).  tqdm is imported
    only when a bar is shown.

    >>> list(progress_bar(range(3), False, "sweeps"))
    [0, 1, 2]
    """
    if not progress:
        return iterable
    from tqdm.auto import tqdm

    return tqdm(iterable, desc=desc, **tqdm_options)
