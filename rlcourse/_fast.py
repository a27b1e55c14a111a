"""The one place where the package looks for its optional compiled kernels.

A fast path with a compiled twin (numba, the ``fast`` extra: ``pip install "rlcourse[fast]"``) asks
:func:`compiled` for the module that holds it, and gets None without numba or where the environment
says ``RLCOURSE_NUMBA=0``; it then runs its numpy version, which gives the same numbers (each twin is
tested against it). numba is imported on the first call only, never by ``import rlcourse``.
"""

from __future__ import annotations

import functools
import importlib
import os
from types import ModuleType

#: The packages whose absence means "no compiled kernels" rather than a broken install.
_OPTIONAL = ("numba", "llvmlite")


@functools.cache
def compiled(module: str) -> ModuleType | None:
    """The module ``rlcourse.<module>`` of compiled kernels, or None (numba missing, or ``RLCOURSE_NUMBA=0``).

    The answer is kept for the process; ``compiled.cache_clear()`` looks again.  Any other
    import error (a broken kernel module) is raised, not taken for a missing numba.

    >>> compiled("_no_such_kernels") is None  # a kernel module that is not there: the numpy path
    True
    """
    if os.environ.get("RLCOURSE_NUMBA", "1") == "0":
        return None
    name = f"rlcourse.{module}"
    try:
        return importlib.import_module(name)
    except ModuleNotFoundError as err:
        if err.name == name or (err.name or "").split(".")[0] in _OPTIONAL:
            return None
        raise
