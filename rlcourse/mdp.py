"""Finite Markov decision processes as plain arrays.

A :class:`TabularMDP` is a small frozen dataclass around three arrays,
always with the same axis order:

============  =============  =====================================================
name          shape          meaning
============  =============  =====================================================
``P``         ``(S, A, S)``  ``P[s, a, s']``, probability of moving to ``s'``
``R``         ``(S, A)``     ``R[s, a]``, expected reward of taking ``a`` in ``s``
``terminal``  ``(S,)``       boolean mask of terminal (absorbing) states
============  =============  =====================================================

This is the order of QuantEcon's ``DiscreteDP`` and of the nesting of
Gymnasium's ``env.P[s][a]`` tables, so the Bellman backup
``R + gamma * P @ v`` has shape ``(S, A)`` with no transposes.

Large problems store ``P`` sparse instead: a :mod:`scipy.sparse` matrix of
shape ``(S * A, S)`` whose row ``s * A + a`` is ``P[s, a, :]`` (the dense
array reshaped, and QuantEcon's state-action-pair form).  A dense ``P``
needs ``8 S^2 A`` bytes, 32 TB for a 1000 x 1000 grid world; the sparse one
needs 12 bytes per nonzero, 150 MB for the same grid.  Both forms are
validated the same way and accepted by every solver in :mod:`rlcourse.dp`;
:attr:`TabularMDP.is_sparse` tells them apart, and
:meth:`TabularMDP.to_sparse` and :meth:`TabularMDP.to_dense` convert.

The course uses two notations; the package always stores the first one.

===============  ==============================  ================================
quantity         reward notation (Tseng)         cost notation (Righetti)
===============  ==============================  ================================
per-step signal  reward ``R(s)`` or ``R(s, a)``  cost ``g(x, u)``
objective        maximise                        minimise
discount factor  ``gamma``                       ``alpha``
step size        ``alpha``                       ``gamma``
value            ``U(s)`` or ``v(s)``            ``J(x)``
package fields   ``R``, ``gamma``                ``R = -g``, ``gamma = alpha``
===============  ==============================  ================================

Terminal states follow Russell & Norvig: a terminal state pays its reward
once and nothing is collected after it, so its value is ``max_a R[s, a]``
(in the 4x3 world, ``U(4,3) = +1``).  The one place where this convention
is implemented is :attr:`TabularMDP.P_cont`, the transition array with the
rows of terminal states set to zero; every solver in :mod:`rlcourse.dp`
uses it.
"""

from __future__ import annotations

import sys
from collections.abc import Hashable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from rlcourse._checks import check_gamma, env_name

__all__ = ["PROBABILITY_ATOL", "TabularMDP", "format_label"]

#: Rows of ``P`` (and of stochastic policies) must sum to 1 within this.
PROBABILITY_ATOL = 1e-8


def format_label(label: Hashable) -> str:
    """Format a state or action label for an error message.

    Tuples are printed without spaces, strings with quotes, everything else
    with ``str``.

    Examples
    --------
    >>> format_label((1, 2)), format_label("up"), format_label(3)
    ('(1,2)', "'up'", '3')
    """
    if isinstance(label, tuple):
        return "(" + ",".join(format_label(x) for x in label) + ")"
    if isinstance(label, str):
        return repr(label)
    if isinstance(label, np.generic):
        return str(label.item())
    return str(label)


def _labels(labels: Sequence[Hashable] | None, n: int, what: str) -> tuple:
    """Validate a label sequence of length ``n`` (None -> 0..n-1)."""
    if labels is None:
        return tuple(range(n))
    labels = tuple(
        tuple(x.tolist()) if isinstance(x, np.ndarray) else x.item() if isinstance(x, np.generic) else x for x in labels
    )
    if len(labels) != n:
        raise ValueError(f"{what}_labels has {len(labels)} entries, but there are {n} {what}s")
    seen: set = set()
    for x in labels:
        try:
            if x in seen:
                raise ValueError(f"{what}_labels contains {format_label(x)} more than once")
        except TypeError:
            raise ValueError(f"{what}_labels must be hashable; got {x!r}") from None
        seen.add(x)
    return labels


def _readonly(a: Any) -> Any:
    if _is_sparse(a):
        for arr in (a.data, a.indices, a.indptr):
            arr.flags.writeable = False
    else:
        a.flags.writeable = False
    return a


def _is_sparse(x: Any) -> bool:
    """Whether ``x`` is a scipy.sparse matrix or array.

    scipy.sparse is only looked at if it is already imported: an object
    cannot be a sparse matrix otherwise, and the dense path then does not
    pay for importing scipy.
    """
    sparse = sys.modules.get("scipy.sparse")
    return sparse is not None and sparse.issparse(x)


@dataclass(frozen=True, eq=False)
class TabularMDP:
    """A finite MDP ``(P, R, gamma)`` with optional terminal states and labels.

    Parameters
    ----------
    P : array_like, shape (S, A, S), or scipy.sparse matrix, shape (S * A, S)
        Transition probabilities ``P[s, a, s']``.  Every row ``P[s, a]``
        must be non-negative and sum to 1 (within ``1e-8``).  The rows of
        terminal states are stored as given but never used: terminal
        states are absorbing (see :attr:`P_cont`).  A sparse matrix (any
        :mod:`scipy.sparse` format) holds ``P[s, a, s']`` in row
        ``s * A + a`` and column ``s'``; it is stored as a canonical
        ``scipy.sparse.csr_array`` (float64, duplicate entries summed,
        column indices sorted, explicit zeros removed).
    R : array_like, shape (S, A)
        Expected reward ``R[s, a]`` collected when taking ``a`` in ``s``.
    gamma : float
        Discount factor in ``[0, 1]``.
    terminal : array_like of bool, shape (S,), optional
        Terminal states.  A terminal state pays ``R[s, a]`` for the action
        taken in it and then the process stops, so its optimal value is
        ``max_a R[s, a]`` (Russell & Norvig's convention: ``U(4,3) = +1``).
        Default: no terminal states.
    state_labels, action_labels : sequence of hashable, optional
        Names used in error messages and plots, e.g. ``(column, row)``
        tuples for grid worlds.  Default: the indices ``0, 1, ...``.

    Attributes
    ----------
    P_cont : ndarray, shape (S, A, S), or scipy.sparse.csr_array, shape (S * A, S)
        The *continuation* transition array: ``P`` with the rows of
        terminal states set to zero (removed, in the sparse form), in the
        same form as ``P``.  The Bellman backup is
        ``q = R + gamma * P_cont @ v``.  This is the only place where the
        terminal-state convention is implemented.
    is_sparse : bool
        Whether ``P`` is stored sparse.

    Notes
    -----
    All arrays are stored as read-only float64 (bool for ``terminal``)
    copies, so an MDP cannot be changed after it is validated; for the
    sparse form the ``data``, ``indices`` and ``indptr`` arrays of the
    matrices are read-only.  Use :func:`dataclasses.replace` for a
    modified copy, e.g. ``dataclasses.replace(mdp, gamma=0.9)``.

    Two other conventions of the course have their own constructors:
    :meth:`from_state_rewards` for a state reward ``R(s)`` and
    :meth:`from_costs` for a cost ``g(x, u)``.  Gymnasium's tabular
    environments are converted by :meth:`from_gymnasium`.

    Examples
    --------
    A coin that pays 1 on heads, flipped forever with discount 0.5:

    >>> mdp = TabularMDP(P=[[[0.5, 0.5]], [[0.5, 0.5]]], R=[[1.0], [0.0]], gamma=0.5,
    ...                  state_labels=["heads", "tails"], action_labels=["flip"])
    >>> mdp
    TabularMDP(n_states=2, n_actions=1, gamma=0.5, n_terminal=0)
    >>> mdp.P[0, 0].tolist(), mdp.R[:, 0].tolist()
    ([0.5, 0.5], [1.0, 0.0])

    Invalid input is rejected with a message that names the state and action:

    >>> TabularMDP(P=[[[0.5, 0.4]], [[0.5, 0.5]]], R=[[1.0], [0.0]], gamma=0.5,
    ...            state_labels=["heads", "tails"], action_labels=["flip"])
    Traceback (most recent call last):
    ...
    ValueError: P[s='heads', a='flip'] sums to 0.9, not 1 (tolerance 1e-08)

    The same coin in the sparse form, one row per ``(s, a)`` pair:

    >>> import scipy.sparse
    >>> sparse = TabularMDP(P=scipy.sparse.csr_array([[0.5, 0.5], [0.5, 0.5]]), R=[[1.0], [0.0]],
    ...                     gamma=0.5)
    >>> sparse.is_sparse, sparse.P.shape, sparse.n_states, sparse.n_actions
    (True, (2, 2), 2, 1)
    >>> bool((sparse.to_dense().P == mdp.P).all())
    True
    """

    P: Any = field(repr=False)
    R: np.ndarray = field(repr=False)
    gamma: float
    terminal: np.ndarray | None = field(default=None, repr=False)
    state_labels: tuple | None = field(default=None, repr=False)
    action_labels: tuple | None = field(default=None, repr=False)
    P_cont: Any = field(init=False, repr=False)

    def __post_init__(self) -> None:
        sparse = _is_sparse(self.P)
        if sparse:
            P = _as_csr(self.P)
            S, SA = P.shape[1], P.shape[0]
            if S == 0 or SA == 0:
                raise ValueError(f"P has shape {P.shape}: an MDP needs at least one state and one action")
            if SA % S:
                raise ValueError(
                    f"a sparse P must have shape (S * A, S), row s * A + a holding P[s, a, :]; "
                    f"got shape {P.shape}, and {SA} rows are not a multiple of S = {S}"
                )
            A = SA // S
        else:
            P = _as_float_array(self.P, "P")
            if P.ndim != 3:
                raise ValueError(f"P must be a 3-D array P[s, a, s'] of shape (S, A, S); got shape {P.shape}")
            S, A, S2 = P.shape
            if S2 != S:
                raise ValueError(f"P has shape {P.shape}: the last axis (next state s') must have S = {S} entries")
            if S == 0 or A == 0:
                raise ValueError(f"P has shape {P.shape}: an MDP needs at least one state and one action")
        R = _as_float_array(self.R, "R")
        if R.shape != (S, A):
            raise ValueError(f"R must have shape (S, A) = {(S, A)} to match P; got shape {R.shape}")
        gamma = check_gamma(self.gamma)
        if self.terminal is None:
            terminal = np.zeros(S, dtype=bool)
        else:
            terminal = np.array(self.terminal)
            if terminal.shape != (S,) or terminal.dtype != bool:
                raise ValueError(
                    f"terminal must be a boolean mask of shape (S,) = ({S},); "
                    f"got shape {terminal.shape} and dtype {terminal.dtype}"
                )
        states = _labels(self.state_labels, S, "state")
        actions = _labels(self.action_labels, A, "action")

        def where(*index: int) -> str:
            names = ("s", "a", "s'")
            labels = (states, actions, states)
            return ", ".join(f"{n}={format_label(lab[i])}" for n, lab, i in zip(names, labels, index))

        if sparse:
            # Vectorised over the nonzeros; positions are converted to
            # (s, a, s') only for the first bad entry.
            def entry(k: int) -> tuple[int, int, int]:
                row = int(np.searchsorted(P.indptr, k, side="right")) - 1
                return row // A, row % A, int(P.indices[k])

            if not np.isfinite(P.data).all():
                k = int(np.flatnonzero(~np.isfinite(P.data))[0])
                raise ValueError(f"P[{where(*entry(k))}] = {P.data[k]} is not finite")
            if (P.data < 0).any():
                k = int(np.flatnonzero(P.data < 0)[0])
                raise ValueError(f"P[{where(*entry(k))}] = {P.data[k]:.10g} is negative")
            sums = (P @ np.ones(S)).reshape(S, A)
        else:
            bad = np.argwhere(~np.isfinite(P))
            if bad.size:
                s, a, t = bad[0]
                raise ValueError(f"P[{where(s, a, t)}] = {P[s, a, t]} is not finite")
            bad = np.argwhere(P < 0)
            if bad.size:
                s, a, t = bad[0]
                raise ValueError(f"P[{where(s, a, t)}] = {P[s, a, t]:.10g} is negative")
            sums = P.sum(axis=2)
        bad = np.argwhere(np.abs(sums - 1.0) > PROBABILITY_ATOL)
        if bad.size:
            s, a = bad[0]
            raise ValueError(f"P[{where(s, a)}] sums to {sums[s, a]:.10g}, not 1 (tolerance {PROBABILITY_ATOL:g})")
        bad = np.argwhere(~np.isfinite(R))
        if bad.size:
            s, a = bad[0]
            raise ValueError(f"R[{where(s, a)}] = {R[s, a]} is not finite")

        if sparse:
            P.eliminate_zeros()
            P_cont = _without_rows(P, np.repeat(terminal, A)) if terminal.any() else P
        else:
            P_cont = P.copy()
            P_cont[terminal] = 0.0
        for name, value in [
            ("P", _readonly(P)),
            ("R", _readonly(R)),
            ("gamma", gamma),
            ("terminal", _readonly(terminal)),
            ("state_labels", states),
            ("action_labels", actions),
            ("P_cont", _readonly(P_cont)),
        ]:
            object.__setattr__(self, name, value)

    def __repr__(self) -> str:
        return (
            f"TabularMDP(n_states={self.n_states}, n_actions={self.n_actions}, "
            f"gamma={self.gamma:g}, n_terminal={int(self.terminal.sum())})"
        )

    @property
    def n_states(self) -> int:
        """Number of states ``S``."""
        return self.R.shape[0]

    @property
    def n_actions(self) -> int:
        """Number of actions ``A``."""
        return self.R.shape[1]

    @property
    def is_sparse(self) -> bool:
        """Whether ``P`` is stored as a sparse ``(S * A, S)`` matrix."""
        return _is_sparse(self.P)

    def to_sparse(self) -> TabularMDP:
        """The same MDP with ``P`` stored sparse, shape ``(S * A, S)``.

        Returns ``self`` if it is sparse already.

        Examples
        --------
        >>> from rlcourse.examples import russell_norvig_4x3
        >>> mdp = russell_norvig_4x3().to_sparse()
        >>> mdp.is_sparse, mdp.P.shape, mdp.P.nnz   # 36 rows of 2 or 3 successors, 8 self-loops
        (True, (44, 11), 104)
        >>> mdp.P_cont.nnz   # the terminal rows are empty
        96
        """
        if self.is_sparse:
            return self
        import scipy.sparse

        S, A = self.n_states, self.n_actions
        P = scipy.sparse.csr_array(self.P.reshape(S * A, S))
        return TabularMDP(P, self.R, self.gamma, self.terminal, self.state_labels, self.action_labels)

    def to_dense(self) -> TabularMDP:
        """The same MDP with ``P`` stored as a dense ``(S, A, S)`` array.

        Returns ``self`` if it is dense already.  Refuses (``ValueError``)
        when the dense array would exceed 2 GiB.

        Examples
        --------
        >>> from rlcourse.examples import grid_world
        >>> grid_world(3, 4).to_dense().P.shape
        (12, 4, 12)
        """
        if not self.is_sparse:
            return self
        S, A = self.n_states, self.n_actions
        if 8 * S * S * A > 2**31:
            raise ValueError(
                f"a dense P for {S} states and {A} actions needs {8 * S * S * A / 2**30:.1f} GiB; keep this MDP sparse"
            )
        P = self.P.toarray().reshape(S, A, S)
        return TabularMDP(P, self.R, self.gamma, self.terminal, self.state_labels, self.action_labels)

    def state_index(self, label: Hashable) -> int:
        """Index of the state called ``label``.

        Examples
        --------
        >>> from rlcourse.examples import russell_norvig_4x3
        >>> russell_norvig_4x3().state_index((1, 3))
        7
        """
        try:
            return self.state_labels.index(label)
        except ValueError:
            raise KeyError(f"no state labelled {format_label(label)}") from None

    # ------------------------------------------------------------------
    # Constructors for the other conventions of the course
    # ------------------------------------------------------------------

    @classmethod
    def from_state_rewards(
        cls,
        P: Any,
        r_s: Any,
        gamma: float,
        terminal: Any = None,
        state_labels: Sequence[Hashable] | None = None,
        action_labels: Sequence[Hashable] | None = None,
    ) -> TabularMDP:
        """An MDP whose reward depends on the state only: ``R[s, a] = R(s)``.

        This is the notation of the Tseng lecture and of Russell & Norvig,
        ``U(s) = R(s) + gamma * max_a sum_s' P(s'|s, a) U(s')``: the reward
        ``R(s)`` is collected in ``s`` whatever the action.

        Parameters
        ----------
        P : array_like, shape (S, A, S), or scipy.sparse matrix, shape (S * A, S)
            Transition probabilities ``P[s, a, s']`` (see :class:`TabularMDP`).
        r_s : array_like, shape (S,)
            Reward ``R(s)`` of each state.
        gamma : float
            Discount factor in ``[0, 1]``.
        terminal, state_labels, action_labels
            As for :class:`TabularMDP`.

        Examples
        --------
        >>> mdp = TabularMDP.from_state_rewards(
        ...     P=[[[0.0, 1.0]], [[0.0, 1.0]]], r_s=[-0.04, 1.0], gamma=1.0,
        ...     terminal=[False, True])
        >>> mdp.R.tolist()
        [[-0.04], [1.0]]
        """
        r_s = _as_float_array(r_s, "r_s")
        if _is_sparse(P):
            S = P.shape[1]
            if r_s.shape != (S,) or S == 0 or P.shape[0] % S:
                raise ValueError(
                    f"r_s must have shape (S,) with S = P.shape[1] for a sparse P of shape (S * A, S); "
                    f"got r_s of shape {r_s.shape} and P of shape {P.shape}"
                )
            A = P.shape[0] // S
        else:
            P = _as_float_array(P, "P")
            if P.ndim != 3 or r_s.shape != (P.shape[0],):
                raise ValueError(
                    f"r_s must have shape (S,) with S = P.shape[0]; got r_s of shape {r_s.shape} "
                    f"and P of shape {P.shape}"
                )
            A = P.shape[1]
        R = np.repeat(r_s[:, None], A, axis=1)
        return cls(P, R, gamma, terminal, state_labels, action_labels)

    @classmethod
    def from_costs(
        cls,
        P: Any,
        g: Any,
        alpha: float | None = None,
        terminal: Any = None,
        state_labels: Sequence[Hashable] | None = None,
        action_labels: Sequence[Hashable] | None = None,
        *,
        discount: float | None = None,
    ) -> TabularMDP:
        """An MDP given in the cost notation of the Righetti lecture.

        The discount is given as ``discount=`` (the clearest name) or as
        ``alpha``, the lecture's letter for it; exactly one of the two.

        The lecture minimises the discounted cost
        ``J(x) = min_u g(x, u) + alpha * E[J(x')]`` with discount ``alpha``
        (and uses ``gamma`` for a step size).  Minimising a cost is
        maximising its negative, so the MDP stored is
        ``R = -g`` and ``gamma = alpha``, and every value computed by
        :mod:`rlcourse.dp` is the negative of the lecture's: ``J = -v``.
        The greedy (argmax) policy of ``-g`` is the argmin policy of ``g``.

        ==================  ===================  ===================
        quantity            reward notation      cost notation
        ==================  ===================  ===================
        per-step signal     reward ``R(s, a)``   cost ``g(x, u)``
        discount factor     ``gamma``            ``alpha``
        step size           ``alpha``            ``gamma``
        value               ``v = max ...``      ``J = min ... = -v``
        ==================  ===================  ===================

        Parameters
        ----------
        P : array_like, shape (S, A, S)
            Transition probabilities ``P[x, u, x']``.
        g : array_like, shape (S, A)
            Expected cost ``g(x, u)``.
        alpha : float, optional
            Discount factor in ``[0, 1]`` under the lecture's letter ``alpha``
            (not a step size: in the cost notation the step size is ``gamma``).
        discount : float, optional
            The same discount factor, by name; give ``alpha`` or ``discount``.
        terminal, state_labels, action_labels
            As for :class:`TabularMDP`; a terminal state costs
            ``min_u g(x, u)``.

        Examples
        --------
        >>> from rlcourse.dp import value_iteration
        >>> mdp = TabularMDP.from_costs(P=[[[1.0], [1.0]]], g=[[1.0, 3.0]], alpha=0.5)
        >>> mdp.R.tolist(), mdp.gamma
        ([[-1.0, -3.0]], 0.5)
        >>> J = -value_iteration(mdp).v   # J = 1 + 0.5 * J, so J = 2
        >>> print(round(J[0], 6))
        2.0
        >>> TabularMDP.from_costs(P=[[[1.0], [1.0]]], g=[[1.0, 3.0]], discount=0.5).gamma
        0.5
        """
        if alpha is None and discount is None:
            raise TypeError("from_costs needs the discount: discount=... (or alpha=..., the cost lecture's letter)")
        if alpha is not None and discount is not None and alpha != discount:
            raise ValueError(
                f"from_costs got two discounts, alpha={alpha!r} and discount={discount!r}: "
                "they are the same quantity (the cost lecture calls the discount alpha); give one"
            )
        g = _as_float_array(g, "g")
        return cls(P, -g, discount if alpha is None else alpha, terminal, state_labels, action_labels)

    @classmethod
    def from_gymnasium(cls, env: Any, gamma: float) -> TabularMDP:
        """Convert a tabular Gymnasium environment into a :class:`TabularMDP`.

        Works with any environment whose unwrapped version exposes the
        table ``env.unwrapped.P[s][a] = [(p, s', r, terminated), ...]``:
        Gymnasium's ``FrozenLake-v1``, ``CliffWalking-v1``, ``Taxi-v4``
        (as returned by ``gymnasium.make``, wrappers and all) and
        :class:`rlcourse.envs.GridWorld`.  Probabilities of repeated
        ``(s, a, s')`` entries are added and ``R[s, a] = sum p * r``.

        Parameters
        ----------
        env : gymnasium.Env
            The environment, wrapped or not.
        gamma : float
            Discount factor in ``[0, 1]``.

        Returns
        -------
        TabularMDP
            With the environment's ``state_labels`` and ``action_labels``
            when it has them (GridWorld does), else indices.

        Raises
        ------
        TypeError
            If the environment has no ``P`` table.
        ValueError
            If the table is malformed, or its termination flags cannot be
            expressed with terminal states (see Notes).

        Notes
        -----
        Gymnasium marks termination on *transitions*; this package marks
        it on *states*.  Two patterns occur and both are translated:

        * **(B)** Every transition out of ``s``, for every action, has
          ``terminated=True`` (FrozenLake's holes and goal, GridWorld's
          exits).  Then ``s`` is terminal here, with ``R[s, a]`` the
          expected reward of those transitions: its value is
          ``max_a R[s, a]``, as in Russell & Norvig.
        * **(A)** A transition from a non-terminal state into ``s'`` has
          ``terminated=True`` (CliffWalking's goal, Taxi's drop-off).
          The episode ends on arrival, so ``s'`` is terminal with value
          0: ``terminal[s'] = True``, ``R[s', :] = 0`` and ``s'`` loops
          to itself.  The reward of the transition itself stays in
          ``R[s, a]`` of the source.

        This is faithful only if arriving in ``s'`` *always* ends the
        episode.  A ``ValueError`` naming the states is raised if a state
        of kind (A) is also entered by a transition that does not
        terminate, from a state the episode can actually visit, or if it
        is also of kind (B) with a nonzero reward (whose reward would then
        never be collected).  The states the episode can visit are those
        reachable, without terminating, from the support of
        ``env.unwrapped.initial_state_distrib`` when the environment has
        one (Gymnasium's toy-text environments do) and from every
        non-terminal state otherwise.  (In Taxi, the states with the
        passenger already at the destination and the taxi elsewhere can
        only be reached after a drop-off, so they are never visited; they
        stay non-terminal here, with values nobody will observe.)

        Every terminal state gets a self-loop in ``P``, whatever the
        environment's table says (the rows of terminal states are not used
        by the solvers anyway).

        Examples
        --------
        >>> import gymnasium as gym
        >>> env = gym.make("FrozenLake-v1", map_name="4x4", is_slippery=True)
        >>> mdp = TabularMDP.from_gymnasium(env, gamma=1.0)
        >>> mdp
        TabularMDP(n_states=16, n_actions=4, gamma=1, n_terminal=5)
        >>> np.flatnonzero(mdp.terminal).tolist()  # four holes and the goal
        [5, 7, 11, 12, 15]
        """
        base = getattr(env, "unwrapped", env)
        name = env_name(env)
        table = getattr(base, "P", None)
        if table is None:
            raise TypeError(
                f"{name} has no transition table: from_gymnasium needs "
                "env.unwrapped.P[s][a] = [(p, s', r, terminated), ...] "
                "(as in FrozenLake, CliffWalking, Taxi or rlcourse's GridWorld)"
            )
        if isinstance(table, Mapping):
            keys = sorted(table)
            if keys != list(range(len(keys))):
                raise ValueError(f"{name}.P must be indexed by the states 0..S-1")
        try:
            S = len(table)
            A = len(table[0])
        except (TypeError, KeyError, IndexError):
            raise ValueError(f"{name}.P must be a table P[s][a] of transition lists") from None
        P = np.zeros((S, A, S))
        R = np.zeros((S, A))
        ends = np.zeros((S, A, S))  # probability of terminated transitions
        goes_on = np.zeros((S, A, S))  # probability of non-terminated transitions
        for s in range(S):
            if len(table[s]) != A:
                raise ValueError(f"{name}.P[{s}] has {len(table[s])} actions, P[0] has {A}")
            for a in range(A):
                entries = table[s][a]
                if len(entries) == 0:
                    raise ValueError(f"{name}.P[{s}][{a}] is empty: every action needs an outcome")
                for entry in entries:
                    try:
                        p, s2, r, term = entry
                        s2 = int(s2)
                    except (TypeError, ValueError):
                        raise ValueError(
                            f"{name}.P[{s}][{a}] contains {entry!r}; expected (p, s', r, terminated)"
                        ) from None
                    if not 0 <= s2 < S:
                        raise ValueError(f"{name}.P[{s}][{a}] leads to state {s2}, outside 0..{S - 1}")
                    P[s, a, s2] += p
                    R[s, a] += p * r
                    if p > 0:
                        (ends if term else goes_on)[s, a, s2] += p

        states = _labels(_env_labels(base, "state_labels", S), S, "state")
        actions = _labels(_env_labels(base, "action_labels", A), A, "action")
        fmt = [format_label(x) for x in states]

        # (B): every transition out of s terminates.
        kind_b = ~(goes_on > 0).any(axis=(1, 2))
        # (A): entered by a terminating transition from a non-(B) state.
        kind_a = (ends[~kind_b] > 0).any(axis=(0, 1))
        terminal = kind_a | kind_b

        both = np.flatnonzero(kind_a & kind_b & (R != 0).any(axis=1))
        if both.size:
            t = both[0]
            src = np.flatnonzero((ends[:, :, t] > 0).any(axis=1) & ~kind_b)[0]
            raise ValueError(
                f"{name}: state {fmt[t]} ends the episode on arrival (from state {fmt[src]}), "
                f"but also pays a nonzero reward on every step taken from it, which would never "
                "be collected; this cannot be expressed with terminal states"
            )

        init = getattr(base, "initial_state_distrib", None)
        if init is not None and np.shape(init) == (S,):
            live = np.asarray(init) > 0
            start = np.flatnonzero(live & kind_a)
            if start.size:
                raise ValueError(
                    f"{name}: state {fmt[start[0]]} can start an episode but also ends an episode "
                    "on arrival; this cannot be expressed with terminal states"
                )
        else:
            live = ~terminal
        step = (goes_on > 0).any(axis=1) & ~terminal[:, None]  # s -> s' without ending
        while True:
            grown = live | step[live].any(axis=0)
            if (grown == live).all():
                break
            live = grown
        clash = step & live[:, None] & kind_a[None, :]
        if clash.any():
            s, t = np.argwhere(clash)[0]
            a = int(np.flatnonzero(goes_on[s, :, t] > 0)[0])
            raise ValueError(
                f"{name}: termination depends on the transition, not on the state: "
                f"entering state {fmt[t]} ends the episode from some states, but not from "
                f"state {fmt[s]} with action {format_label(actions[a])}; "
                "this cannot be expressed with terminal states"
            )

        R[kind_a] = 0.0
        P[terminal] = 0.0
        idx = np.flatnonzero(terminal)
        P[idx, :, idx] = 1.0
        return cls(P, R, gamma, terminal, states, actions)


def _as_float_array(x: Any, name: str) -> np.ndarray:
    try:
        return np.array(x, dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise ValueError(f"{name} must be a numeric array: {err}") from None


def _as_csr(P: Any) -> Any:
    """A canonical float64 CSR copy of a sparse matrix (duplicates summed, indices sorted)."""
    import scipy.sparse

    if P.ndim != 2:
        raise ValueError(f"a sparse P must be 2-D, of shape (S * A, S); got shape {P.shape}")
    if P.dtype.kind not in "biuf":
        raise ValueError(f"P must be a numeric array: got a sparse matrix of dtype {P.dtype}")
    csr = scipy.sparse.csr_array(P, dtype=np.float64, copy=True)
    csr.sum_duplicates()  # also sorts the column indices
    return csr


def _without_rows(P: Any, drop: np.ndarray) -> Any:
    """A CSR copy of ``P`` whose rows ``drop`` (boolean mask) have no entries."""
    import scipy.sparse

    counts = np.diff(P.indptr)
    keep = np.repeat(~drop, counts)
    indptr = np.zeros_like(P.indptr)
    np.cumsum(np.where(drop, 0, counts), out=indptr[1:])
    out = scipy.sparse.csr_array((P.data[keep], P.indices[keep], indptr), shape=P.shape)
    out.has_canonical_format = True
    return out


def _env_labels(env: Any, attr: str, n: int) -> Sequence[Hashable] | None:
    """The environment's labels if it has ``n`` of them, else None."""
    value = getattr(env, attr, None)
    return value if value is not None and len(value) == n else None
