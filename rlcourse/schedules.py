r"""Schedules for the step size ``alpha`` and the exploration rate ``epsilon``.

The tabular learners (:mod:`rlcourse.td`, :mod:`rlcourse.mc`,
:mod:`rlcourse.control`) accept, for ``alpha`` and ``epsilon``, either a
number (a constant) or a :class:`Schedule`.  A schedule gives a value from
two clocks, whichever it uses:

* ``episode`` -- the index of the current episode, ``k = 0, 1, 2, ...``;
* ``visits`` -- a visit count, including the current visit (so ``1`` on the
  first visit).  For a step size it is ``N(s, a)``, the number of updates
  of that entry of ``Q`` so far (``N(s)`` in state-value prediction); for
  an exploration rate it is ``N(s)``, the number of actions chosen in the
  current state so far.

====================  ===========================================  =============  ============================
constructor           value                                        clock          Robbins-Monro (see below)
====================  ===========================================  =============  ============================
:func:`constant`      ``c``                                        none           no
:func:`exponential`   ``max(minimum, initial * decay**k)``         episode ``k``  no
:func:`inverse_time`  ``max(minimum, initial / (1 + decay * k))``  episode ``k``  not in general
:func:`visit_count`   ``max(minimum, initial / n**power)``         visits ``n``   yes, if ``0.5 < power <= 1``
====================  ===========================================  =============  ============================

Two names are accepted as shorthands wherever a schedule is: ``"1/N"`` is
``visit_count()`` (``1 / N(s, a)`` as a step size: ``Q(s, a)`` becomes the
running average of its targets) and ``"1/t"`` is ``inverse_time()``
(``1 / (k + 1)`` in episode ``k``).

**When does tabular Q-learning converge?**  Watkins and Dayan (1992),
Jaakkola, Jordan and Singh (1994) and Tsitsiklis (1994): with bounded
rewards and ``gamma < 1`` (or ``gamma = 1`` in a stochastic shortest path
problem whose policies all end, Bertsekas and Tsitsiklis 1996), ``Q``
converges to ``Q*`` with probability 1 if, for every pair ``(s, a)``, the
step sizes used on that pair satisfy the Robbins-Monro conditions

.. math::

    \sum_{n=1}^\infty \alpha_n(s, a) = \infty, \qquad
    \sum_{n=1}^\infty \alpha_n(s, a)^2 < \infty,

and **every pair is updated infinitely often** (the behaviour policy keeps
exploring: ``epsilon > 0`` in every state for ever).  ``1/N(s, a)``
satisfies both (the harmonic series diverges, the sum of ``1/n**2`` is
``pi**2 / 6``), as does ``1/N**power`` for ``0.5 < power <= 1``.  A
constant step size violates the second condition: ``Q`` keeps fluctuating
around ``Q*`` with a spread that shrinks with ``alpha``, which is what one
wants when the world may change.  An exponential decay violates the first:
the steps add up to a finite total and learning stops, possibly short of
``Q*``.  A per-*episode* ``1/t`` is not tied to the visits of a pair: a
pair visited only in episodes ``1, 4, 9, 16, ...`` gets steps summing to
``sum 1/j**2 < infinity``, so the conditions can fail.

SARSA needs in addition exploration that is greedy in the limit with
infinite exploration (GLIE, Singh, Jaakkola, Littman and Szepesvari 2000),
for example ``epsilon = visit_count(power=1.0)``, ``1/N(s)``; with a
constant ``epsilon`` it converges to the best epsilon-greedy policy's
values instead, not to ``Q*``.

All schedules are non-increasing, so a schedule's range is
``[minimum, initial]``: :func:`as_schedule` checks it against the range of
the argument it is used for (``(0, 1]`` for ``alpha``, ``[0, 1]`` for
``epsilon``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

__all__ = [
    "KINDS",
    "NAMES",
    "Schedule",
    "as_schedule",
    "constant",
    "exponential",
    "inverse_time",
    "visit_count",
]

#: The kinds of :class:`Schedule`.
KINDS = ("constant", "exponential", "inverse_time", "visit_count")


@dataclass(frozen=True)
class Schedule:
    """A non-increasing schedule, evaluated by :meth:`value`.

    Build one with :func:`constant`, :func:`exponential`,
    :func:`inverse_time` or :func:`visit_count` rather than directly.

    Attributes
    ----------
    kind : {"constant", "exponential", "inverse_time", "visit_count"}
        The formula (see the module docstring).
    initial : float
        The value at episode 0 or on the first visit.
    decay : float
        ``exponential``: factor per episode, in ``(0, 1]``.
        ``inverse_time``: slope per episode, ``>= 0``.  Unused otherwise.
    power : float
        ``visit_count``: exponent of the visit count, ``> 0``.  Unused otherwise.
    minimum : float
        A floor, ``0 <= minimum <= initial`` (unused by ``constant``).

    Examples
    --------
    >>> visit_count().value(episode=0, visits=np.array([1, 2, 4])).tolist()
    [1.0, 0.5, 0.25]
    >>> exponential(1.0, 0.5, minimum=0.2).value(episode=np.arange(4), visits=1).tolist()
    [1.0, 0.5, 0.25, 0.2]
    >>> Schedule("linear", 1.0)
    Traceback (most recent call last):
    ...
    ValueError: unknown schedule kind 'linear'; use one of 'constant', 'exponential', 'inverse_time', 'visit_count'
    """

    kind: Literal["constant", "exponential", "inverse_time", "visit_count"]
    initial: float
    decay: float = 1.0
    power: float = 1.0
    minimum: float = 0.0

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"unknown schedule kind {self.kind!r}; use one of " + ", ".join(repr(k) for k in KINDS))
        for name in ("initial", "decay", "power", "minimum"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
                raise TypeError(f"Schedule {name} must be a number; got {value!r}")
            if not np.isfinite(value):
                raise ValueError(f"Schedule {name} must be finite; got {value!r}")
            object.__setattr__(self, name, float(value))
        if self.kind == "exponential" and not 0.0 < self.decay <= 1.0:
            raise ValueError(f"an exponential schedule needs 0 < decay <= 1; got decay={self.decay:g}")
        if self.kind == "inverse_time" and self.decay < 0.0:
            raise ValueError(f"an inverse_time schedule needs decay >= 0; got decay={self.decay:g}")
        if self.kind == "visit_count" and self.power <= 0.0:
            raise ValueError(f"a visit_count schedule needs power > 0; got power={self.power:g}")
        if self.kind != "constant" and not 0.0 <= self.minimum <= self.initial:
            raise ValueError(
                f"a schedule needs 0 <= minimum <= initial; got minimum={self.minimum:g}, initial={self.initial:g}"
            )

    def value(self, episode: int | np.ndarray, visits: int | np.ndarray) -> float | np.ndarray:
        """The value in episode ``episode`` (from 0) at visit number ``visits`` (from 1).

        Each argument is a number or a numpy array (arrays broadcast, and
        the result is then an array).  Clocks that the kind does not use
        are ignored.
        """
        if not isinstance(episode, np.ndarray) and not isinstance(visits, np.ndarray):
            # Scalars: plain float arithmetic (the single-run learners call this every step).
            if self.kind == "constant":
                return self.initial
            if self.kind == "exponential":
                raw = self.initial * self.decay ** float(episode)
            elif self.kind == "inverse_time":
                raw = self.initial / (1.0 + self.decay * float(episode))
            else:
                raw = self.initial / float(visits) ** self.power
            return max(raw, self.minimum)
        shape = np.broadcast(episode, visits).shape
        if self.kind == "constant":
            return np.full(shape, self.initial)
        if self.kind == "exponential":
            raw = self.initial * self.decay ** np.asarray(episode, dtype=np.float64)
        elif self.kind == "inverse_time":
            raw = self.initial / (1.0 + self.decay * np.asarray(episode, dtype=np.float64))
        else:
            raw = self.initial / np.asarray(visits, dtype=np.float64) ** self.power
        return np.broadcast_to(np.maximum(raw, self.minimum), shape).astype(np.float64)

    @property
    def uses_visits(self) -> bool:
        """Whether the value depends on the visit count (only ``visit_count``)."""
        return self.kind == "visit_count"

    def __str__(self) -> str:
        if self.kind == "constant":
            return f"{self.initial:g}"
        floor = f", min {self.minimum:g}" if self.minimum > 0 else ""
        if self.kind == "exponential":
            return f"{self.initial:g} * {self.decay:g}^k{floor}"
        if self.kind == "inverse_time":
            return f"{self.initial:g} / (1 + {self.decay:g} k){floor}"
        power = "" if self.power == 1 else f"^{self.power:g}"
        return f"{self.initial:g} / N{power}{floor}"


def constant(value: float) -> Schedule:
    """The same value for ever.

    Examples
    --------
    >>> constant(0.1).value(episode=100, visits=7)
    0.1
    """
    return Schedule("constant", value)


def exponential(initial: float, decay: float, minimum: float = 0.0) -> Schedule:
    """``max(minimum, initial * decay**k)`` in episode ``k``.

    The walker paper's MATLAB code decays its exploration rate this way,
    ``epsilon <- 0.99 * epsilon`` after each episode:
    ``exponential(0.001, 0.99)``.

    Examples
    --------
    >>> s = exponential(0.5, 0.9)
    >>> round(s.value(episode=10, visits=1), 6)   # 0.5 * 0.9**10
    0.174339
    """
    return Schedule("exponential", initial, decay=decay, minimum=minimum)


def inverse_time(initial: float = 1.0, decay: float = 1.0, minimum: float = 0.0) -> Schedule:
    """``max(minimum, initial / (1 + decay * k))`` in episode ``k`` ("1/t" by default).

    Examples
    --------
    >>> [inverse_time().value(episode=k, visits=1) for k in range(4)]
    [1.0, 0.5, 0.3333333333333333, 0.25]
    """
    return Schedule("inverse_time", initial, decay=decay, minimum=minimum)


def visit_count(initial: float = 1.0, power: float = 1.0, minimum: float = 0.0) -> Schedule:
    """``max(minimum, initial / n**power)`` at the ``n``-th visit ("1/N" by default).

    As a step size with the defaults, ``1 / N(s, a)``: the ``n``-th update
    of an entry moves it ``1/n`` of the way to its target, so the entry is
    the plain average of all the targets it has seen.  With ``minimum = 0``
    and ``0.5 < power <= 1`` it satisfies the Robbins-Monro conditions of
    the module docstring.

    Examples
    --------
    >>> visit_count(power=0.5).value(episode=0, visits=4)
    0.5
    """
    return Schedule("visit_count", initial, power=power, minimum=minimum)


#: The shorthand names accepted by :func:`as_schedule`.
NAMES: dict[str, Schedule] = {"1/N": visit_count(), "1/t": inverse_time()}


def as_schedule(spec: float | str | Schedule, name: str, *, allow_zero: bool) -> Schedule:
    """Turn a learner's ``alpha`` or ``epsilon`` argument into a checked :class:`Schedule`.

    Parameters
    ----------
    spec : float, str or Schedule
        A number (a constant), one of the names in :data:`NAMES`, or a schedule.
    name : str
        The argument's name, used in error messages.
    allow_zero : bool
        Whether 0 is allowed: the range is ``[0, 1]`` if True (``epsilon``)
        and ``(0, 1]`` if False (``alpha``).

    Raises
    ------
    ValueError
        For an unknown name, or values outside the range.
    TypeError
        For anything else.

    Examples
    --------
    >>> as_schedule(0.1, "alpha", allow_zero=False)
    Schedule(kind='constant', initial=0.1, decay=1.0, power=1.0, minimum=0.0)
    >>> print(as_schedule("1/N", "alpha", allow_zero=False))
    1 / N
    >>> as_schedule(1.5, "alpha", allow_zero=False)
    Traceback (most recent call last):
    ...
    ValueError: alpha must be in (0, 1]; got 1.5
    >>> as_schedule("1/n", "epsilon", allow_zero=True)
    Traceback (most recent call last):
    ...
    ValueError: epsilon: unknown schedule name '1/n'; use a number, a Schedule, or one of '1/N', '1/t'
    """
    interval = "[0, 1]" if allow_zero else "(0, 1]"
    if isinstance(spec, str):
        if spec not in NAMES:
            raise ValueError(
                f"{name}: unknown schedule name {spec!r}; use a number, a Schedule, or one of "
                + ", ".join(repr(n) for n in NAMES)
            )
        return NAMES[spec]
    if isinstance(spec, Schedule):
        low = spec.initial if spec.kind == "constant" else spec.minimum
        top = spec.initial
        # Decaying schedules approach `minimum` but stay above it, so a floor of 0 is fine for alpha.
        if top > 1.0 or low < 0.0 or (not allow_zero and top <= 0.0):
            raise ValueError(f"{name} must be in {interval}; the schedule {spec} takes values in [{low:g}, {top:g}]")
        return spec
    if isinstance(spec, bool) or not isinstance(spec, (int, float, np.integer, np.floating)):
        raise TypeError(f"{name} must be a number in {interval}, a Schedule or a schedule name; got {spec!r}")
    value = float(spec)
    ok = 0.0 <= value <= 1.0 if allow_zero else 0.0 < value <= 1.0
    if not ok:
        raise ValueError(f"{name} must be in {interval}; got {spec!r}")
    return constant(value)
