r"""Features of state-action pairs, for linear action values :math:`Q(s, a) = \sum_i w_i f_i(s, a)`.

The Tseng lecture replaces the Q-table by a weighted sum of hand-made
features, ``Q(s, a) = w . f(s, a)``: instead of ``|S| |A|`` table entries
only the ``d`` weights ``w`` are learned (and stored).  For a tabular
problem all features fit in one array ``F`` of shape ``(S, A, d)``, the
row ``F[s, a]`` being the feature vector of the pair, and the whole
Q-table is one product, ``Q = F @ w`` of shape ``(S, A)``.  A
:class:`Features` object is that array with a name for each column;
:func:`rlcourse.linear_q.linear_q_learning` learns ``w`` from experience.

==================================  ===============================================
features                            function
==================================  ===============================================
one indicator per ``(s, a)``        :func:`one_hot_features` (the Q-table itself)
state features, one copy per action :func:`cross_actions`
the lecture's grid features         :func:`grid_features` (constant, x, y, distance
                                    to the goal; optionally a pit indicator)
==================================  ===============================================

**Features must depend on the action.**  The lecture writes the grid
features as functions of the agent's position only, ``Q(s, a) = w_0 + w_1 x
+ w_2 y + w_3 \sqrt{(x - x_g)^2 + (y - y_g)^2}``.  Taken literally, the
right-hand side is the same for every action, so the greedy policy has
nothing to choose from (every action ties in every state).  Two standard
ways to bring the action in:

* evaluate the features at the cell the action *intends* to reach (the
  cell one step away in the chosen direction, or the same cell when a wall
  is in the way): ``f(s, a) = phi(next(s, a))``.  ``Q`` then scores where
  the agent tries to go, which is what the distance to the goal is meant
  to capture, and the lecture's four weights stay four weights.  This is
  :func:`grid_features`' default, ``kind="next_cell"``;
* give every action its own copy of the state features, ``f(s, a) =
  phi(s) \otimes e_a`` (the features in the block of action ``a``, zeros
  elsewhere): each action gets its own linear function of the position,
  ``Q(s, a) = w_a . phi(s)``, with ``d = k |A|`` weights.  This is
  ``kind="per_action"`` and, for any state features, :func:`cross_actions`.

With one-hot features (a single 1 at position ``s * A + a``),
``Q = F @ w`` *is* a table: ``w`` reshaped to ``(S, A)``, and linear
Q-learning is exactly tabular Q-learning.

**Same bits on every machine.**  :func:`action_values` (and
:meth:`Features.q`) compute ``w . f(s, a)`` as elementwise products summed
along the feature axis in a fixed order, not with ``@``: a BLAS dot product
rounds differently on each CPU (SIMD width, FMA, kernel family), and in a
learner one last-bit difference can flip a greedy choice and send the whole
run elsewhere.  Elementwise products and numpy's sum along one contiguous
axis are the same IEEE operations in the same order everywhere.
"""

from __future__ import annotations

from collections.abc import Hashable, Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from rlcourse._checks import check_count
from rlcourse.mdp import TabularMDP

__all__ = [
    "GRID_MOVES",
    "Features",
    "action_values",
    "check_weights",
    "cross_actions",
    "grid_cell_features",
    "grid_features",
    "intended_cells",
    "one_hot_features",
]

#: The displacement ``(d_column, d_row)`` of each action name of the grid worlds.
GRID_MOVES: dict[str, tuple[int, int]] = {"up": (0, 1), "right": (1, 0), "down": (0, -1), "left": (-1, 0)}


@dataclass(frozen=True, eq=False)
class Features:
    """A feature vector for every state-action pair of a tabular problem.

    Attributes
    ----------
    F : ndarray, shape (S, A, d)
        ``F[s, a]`` is the feature vector :math:`f(s, a)`.  Stored as a
        read-only float64 copy; every entry must be finite.
    names : tuple of str, length d
        A name for each feature (each column of ``F``).

    Examples
    --------
    Two states, two actions, features ``(1, s + a)``:

    >>> F = [[[1.0, 0.0], [1.0, 1.0]], [[1.0, 1.0], [1.0, 2.0]]]
    >>> features = Features(F, names=("1", "s + a"))
    >>> features.n_states, features.n_actions, features.dim
    (2, 2, 2)
    >>> features.q([0.5, 2.0]).tolist()        # Q = F @ w
    [[0.5, 2.5], [2.5, 4.5]]
    >>> features.matrix.shape                   # rows in the order of q.ravel()
    (4, 2)
    >>> Features([[[1.0, np.nan]]], names=("1", "x"))
    Traceback (most recent call last):
    ...
    ValueError: features must be finite; F[0, 0, 1] (state 0, action 0, feature 'x') is nan
    """

    F: np.ndarray
    names: tuple[str, ...]

    def __post_init__(self) -> None:
        try:
            F = np.array(self.F, dtype=np.float64)
        except (TypeError, ValueError):
            raise ValueError("F must be a numeric array of shape (S, A, d)") from None
        if F.ndim != 3 or 0 in F.shape:
            raise ValueError(f"F must have shape (S, A, d) with S, A, d >= 1; got shape {F.shape}")
        names = tuple(str(n) for n in self.names) if not isinstance(self.names, str) else None
        if names is None or len(names) != F.shape[2]:
            raise ValueError(f"names must give one name per feature: {F.shape[2]} names; got {self.names!r}")
        bad = np.argwhere(~np.isfinite(F))
        if bad.size:
            s, a, i = (int(x) for x in bad[0])
            raise ValueError(
                f"features must be finite; F[{s}, {a}, {i}] (state {s}, action {a}, feature {names[i]!r}) "
                f"is {F[s, a, i]}"
            )
        F.flags.writeable = False
        object.__setattr__(self, "F", F)
        object.__setattr__(self, "names", names)

    @property
    def n_states(self) -> int:
        """``S``."""
        return self.F.shape[0]

    @property
    def n_actions(self) -> int:
        """``A``."""
        return self.F.shape[1]

    @property
    def dim(self) -> int:
        """``d``, the number of features (and of weights)."""
        return self.F.shape[2]

    @property
    def matrix(self) -> np.ndarray:
        """``F`` as an ``(S * A, d)`` design matrix, row ``s * A + a`` = ``F[s, a]``.

        Its rows are in the order of ``q.ravel()`` for a table ``q`` of shape
        ``(S, A)``, so the best weights for a given table, in the
        least-squares sense, are ``rlcourse.regression.least_squares(features.matrix, q.ravel())``.
        """
        return self.F.reshape(-1, self.dim)

    def q(self, w: Any) -> np.ndarray:
        """The action values ``Q = F @ w``, shape ``(S, A)`` (by :func:`action_values`)."""
        return action_values(self.F, check_weights(w, self.dim))

    def __call__(self, s: int, a: int) -> np.ndarray:
        """The feature vector ``f(s, a) = F[s, a]``."""
        return self.F[s, a]


def action_values(F: np.ndarray, w: np.ndarray) -> np.ndarray:
    """``F @ w`` over the last axis, summed in a fixed order: the same bits on every machine.

    ``F`` has shape ``(..., d)`` (one feature vector, the ``(A, d)`` rows of
    one state, or the whole ``(S, A, d)`` array) and ``w`` shape ``(d,)``.
    The products ``F[..., i] * w[i]`` are exact IEEE operations and their
    sum along the last (contiguous) axis is done in one fixed order, so,
    unlike ``F @ w`` (a BLAS call whose rounding depends on the CPU), the
    result does not depend on the machine.  Within rounding it equals
    ``F @ w``.

    Examples
    --------
    >>> F = np.array([[1.0, 2.0, 0.5], [0.0, 1.0, 1.0]])
    >>> action_values(F, np.array([0.1, 0.2, 0.3])).tolist()
    [0.65, 0.5]
    """
    return (np.asarray(F) * w).sum(axis=-1)


def check_weights(w: Any, d: int, name: str = "w") -> np.ndarray:
    """``w`` as a finite float64 vector of length ``d``, or a ValueError naming ``name``."""
    try:
        w = np.asarray(w, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a numeric vector of length {d}") from None
    if w.shape != (d,):
        raise ValueError(f"{name} must have shape ({d},), one weight per feature; got shape {w.shape}")
    if not np.all(np.isfinite(w)):
        raise ValueError(f"{name} must be finite; got {w.tolist()}")
    return w


def one_hot_features(n_states: int, n_actions: int) -> Features:
    """One indicator feature per state-action pair: ``F[s, a] = e_{s * A + a}``.

    Then ``Q = F @ w`` is the table ``w.reshape(S, A)``, and the update of
    linear Q-learning changes exactly one weight, the entry ``(s, a)``, by
    exactly the amount tabular Q-learning changes ``Q[s, a]``: the two are
    the same algorithm (``tests/test_features.py`` checks it step by step).
    ``d = S * A``: no saving in storage, and no generalisation from one
    pair to another.

    Examples
    --------
    >>> features = one_hot_features(2, 3)
    >>> features.dim, features.names[:2]
    (6, ('[s=0, a=0]', '[s=0, a=1]'))
    >>> w = np.arange(6.0)
    >>> bool(np.array_equal(features.q(w), w.reshape(2, 3)))
    True
    """
    S = check_count(n_states, "n_states")
    A = check_count(n_actions, "n_actions")
    F = np.eye(S * A).reshape(S, A, S * A)
    names = tuple(f"[s={s}, a={a}]" for s in range(S) for a in range(A))
    return Features(F, names)


def cross_actions(
    phi: Any,
    n_actions: int,
    *,
    names: Sequence[str] | None = None,
    action_labels: Sequence[Hashable] | None = None,
) -> Features:
    r"""State features with one copy per action: :math:`f(s, a) = \phi(s) \otimes e_a`.

    ``F[s, a]`` holds :math:`\phi(s)` in block ``a`` (columns ``a * k`` to
    ``a * k + k - 1``) and zeros elsewhere, so ``Q(s, a) = w_a . phi(s)``
    with a separate weight vector ``w_a`` for each action: ``d = k A``.

    Parameters
    ----------
    phi : array_like, shape (S, k)
        Features of each state.
    n_actions : int
    names : sequence of str, length k, optional
        Names of the state features (default ``"phi0"``, ``"phi1"``, ...).
    action_labels : sequence, length A, optional
        Names of the actions, used in the feature names ``"x | up"``.

    Examples
    --------
    >>> features = cross_actions([[1.0, 2.0], [1.0, 3.0]], 2, names=("1", "x"), action_labels=("L", "R"))
    >>> features.names
    ('1 | L', 'x | L', '1 | R', 'x | R')
    >>> features.F[1].tolist()
    [[1.0, 3.0, 0.0, 0.0], [0.0, 0.0, 1.0, 3.0]]
    """
    phi = _as_state_features(phi)
    A = check_count(n_actions, "n_actions")
    S, k = phi.shape
    names = tuple(f"phi{i}" for i in range(k)) if names is None else tuple(names)
    if len(names) != k:
        raise ValueError(f"names must have one name per state feature ({k}); got {len(names)}")
    actions = tuple(range(A)) if action_labels is None else tuple(action_labels)
    if len(actions) != A:
        raise ValueError(f"action_labels must have {A} entries; got {len(actions)}")
    F = np.zeros((S, A, k * A))
    for a in range(A):
        F[:, a, a * k : (a + 1) * k] = phi
    return Features(F, tuple(f"{n} | {actions[a]}" for a in range(A) for n in names))


def grid_cell_features(
    labels: Sequence[tuple[int, int]],
    *,
    goal: tuple[float, float] = (4, 3),
    pit: tuple[int, int] | None = None,
) -> tuple[np.ndarray, tuple[str, ...]]:
    r"""The lecture's features of grid cells: constant, ``x``, ``y`` and the distance to the goal.

    For a cell ``(x, y) = (column, row)`` the features are

    .. math::

        \phi(x, y) = \big(1,\; x,\; y,\; \sqrt{(x - x_g)^2 + (y - y_g)^2}\big),

    and, with ``pit`` given, a fifth one, the indicator ``[(x, y) = pit]``
    (domain knowledge the lecture's features lack: in the 4x3 world the
    -1 exit (4,2) is right next to the +1 exit (4,3), so "close to the
    goal" is not the same as "good").

    Parameters
    ----------
    labels : sequence of (int, int)
        ``(column, row)`` of each cell, counted from 1 at the bottom left.
    goal : (float, float)
        ``(x_g, y_g)``; the lecture's goal is (4,3).
    pit : (int, int), optional
        A cell to mark with its own indicator feature.

    Returns
    -------
    phi : ndarray, shape (len(labels), 4 or 5)
    names : tuple of str

    Examples
    --------
    >>> phi, names = grid_cell_features([(1, 1), (4, 3), (4, 2)], pit=(4, 2))
    >>> names
    ('1', 'x', 'y', 'distance to goal', 'pit')
    >>> np.round(phi, 4).tolist()
    [[1.0, 1.0, 1.0, 3.6056, 0.0], [1.0, 4.0, 3.0, 0.0, 0.0], [1.0, 4.0, 2.0, 1.0, 1.0]]
    """
    cells = _as_cells(labels, "labels")
    goal = _as_point(goal, "goal")
    x, y = cells[:, 0].astype(np.float64), cells[:, 1].astype(np.float64)
    columns = [np.ones_like(x), x, y, np.hypot(x - goal[0], y - goal[1])]
    names = ("1", "x", "y", "distance to goal")
    if pit is not None:
        pit = tuple(int(v) for v in _as_cells([pit], "pit")[0])
        if pit not in {tuple(c) for c in cells.tolist()}:
            raise ValueError(f"pit {pit} is not one of the cells")
        columns.append(np.all(cells == pit, axis=1).astype(np.float64))
        names += ("pit",)
    return np.stack(columns, axis=1), names


def intended_cells(
    labels: Sequence[tuple[int, int]],
    action_labels: Sequence[str],
    terminal: Any = None,
) -> np.ndarray:
    """The state each action *tries* to reach: one step in its direction, or no move at a wall.

    Parameters
    ----------
    labels : sequence of (int, int)
        ``(column, row)`` of each state; a step to a cell that is not in
        ``labels`` (off the grid, or a blocked cell) stays put.
    action_labels : sequence of str
        Directions, keys of :data:`GRID_MOVES` (``"up"``, ``"right"``, ...).
    terminal : array_like of bool, shape (S,), optional
        Terminal states, whose every action "leads" to the state itself
        (the episode ends there).

    Returns
    -------
    ndarray of int, shape (S, A)

    Examples
    --------
    The 4x3 world's (1,1): up to (1,2) (state 4), right to (2,1) (state 1),
    down and left into the wall (stay in state 0):

    >>> from rlcourse.examples import russell_norvig_4x3
    >>> mdp = russell_norvig_4x3()
    >>> cells = intended_cells(mdp.state_labels, mdp.action_labels, mdp.terminal)
    >>> cells[0].tolist(), cells[10].tolist()       # (1,1), and the terminal (4,3)
    ([4, 1, 0, 0], [10, 10, 10, 10])
    """
    cells = _as_cells(labels, "labels")
    S = len(cells)
    index = {tuple(c): s for s, c in enumerate(cells.tolist())}
    unknown = [a for a in action_labels if a not in GRID_MOVES]
    if unknown:
        raise ValueError(f"action_labels must be directions {sorted(GRID_MOVES)}; got {unknown}")
    terminal = np.zeros(S, dtype=bool) if terminal is None else np.asarray(terminal, dtype=bool)
    if terminal.shape != (S,):
        raise ValueError(f"terminal must have shape ({S},); got {terminal.shape}")
    out = np.empty((S, len(action_labels)), dtype=np.intp)
    for s, (col, row) in enumerate(cells.tolist()):
        for a, name in enumerate(action_labels):
            dx, dy = GRID_MOVES[name]
            out[s, a] = s if terminal[s] else index.get((col + dx, row + dy), s)
    return out


def grid_features(
    world: Any,
    *,
    kind: Literal["next_cell", "per_action", "state"] = "next_cell",
    goal: tuple[float, float] = (4, 3),
    pit: tuple[int, int] | None = None,
) -> Features:
    r"""The lecture's features (constant, x, y, distance to the goal) as features of ``(s, a)``.

    The cell features are those of :func:`grid_cell_features`; ``kind``
    says how the action enters (see the module docstring for why it must):

    ``"next_cell"`` (default)
        :math:`f(s, a) = \phi(\text{next}(s, a))`, the features of the cell
        the action intends to reach (:func:`intended_cells`; a terminal
        state's own cell).  ``d = 4`` (5 with ``pit``), the lecture's four
        weights.  The greedy action is the move to the neighbour that
        ``w . phi`` scores highest, so with a negative weight on the
        distance it heads for the goal.  Noise is ignored: the features do
        not know that a move slips sideways one time in five.
    ``"per_action"``
        :math:`f(s, a) = \phi(s) \otimes e_a` (:func:`cross_actions`): a
        separate plane ``w_a . phi(s)`` for each action, ``d = 16`` (20).
    ``"state"``
        :math:`f(s, a) = \phi(s)`, the lecture's formula read literally.
        ``Q(s, a)`` is the same for all actions: useless for control
        (every greedy choice is a tie), but it shows why the action must
        enter the features.

    Parameters
    ----------
    world : GridWorld (possibly wrapped) or TabularMDP
        A grid world whose state labels are ``(column, row)`` cells and
        whose actions are directions (``rlcourse.envs.GridWorld``,
        ``rlcourse.examples.russell_norvig_4x3()``).
    kind : {"next_cell", "per_action", "state"}
    goal : (float, float)
        The goal of the distance feature, the lecture's (4,3).
    pit : (int, int), optional
        Add the indicator feature of this cell, e.g. ``(4, 2)``, the -1 exit.

    Returns
    -------
    Features

    Examples
    --------
    >>> from rlcourse.envs import GridWorld
    >>> features = grid_features(GridWorld())
    >>> features.F.shape, features.names
    ((11, 4, 4), ('1', 'x', 'y', 'distance to goal'))
    >>> np.round(features(0, 1), 4).tolist()     # (1,1), right: the features of (2,1)
    [1.0, 2.0, 1.0, 2.8284]
    >>> grid_features(GridWorld(), kind="per_action", pit=(4, 2)).dim
    20
    """
    labels, action_labels, terminal = _grid_description(world)
    phi, names = grid_cell_features(labels, goal=goal, pit=pit)
    A = len(action_labels)
    if kind == "next_cell":
        return Features(phi[intended_cells(labels, action_labels, terminal)], names)
    if kind == "per_action":
        return cross_actions(phi, A, names=names, action_labels=action_labels)
    if kind == "state":
        return Features(np.repeat(phi[:, None, :], A, axis=1), names)
    raise ValueError(f"kind must be 'next_cell', 'per_action' or 'state'; got {kind!r}")


# ----------------------------------------------------------------------
# Validation
# ----------------------------------------------------------------------


def _grid_description(world: Any) -> tuple[tuple, tuple, np.ndarray]:
    """Labels, action labels and terminal mask of a grid-world env or MDP."""
    if isinstance(world, TabularMDP):
        mdp = world
    else:
        base = getattr(world, "unwrapped", world)
        to_mdp = getattr(base, "to_mdp", None)
        if to_mdp is None or not hasattr(base, "state_labels"):
            raise TypeError(
                f"world must be a grid world (rlcourse.envs.GridWorld or a TabularMDP with (column, row) "
                f"state labels); got {type(world).__name__}"
            )
        mdp = to_mdp()
    labels = mdp.state_labels
    if not all(isinstance(c, tuple) and len(c) == 2 for c in labels):
        raise ValueError("world must have (column, row) state labels, like the grid worlds of rlcourse")
    return labels, tuple(mdp.action_labels), np.asarray(mdp.terminal)


def _as_cells(labels: Any, name: str) -> np.ndarray:
    try:
        cells = np.array([tuple(c) for c in labels])
    except TypeError:
        raise ValueError(f"{name} must be (column, row) pairs of integers; got {labels!r}") from None
    if cells.ndim != 2 or cells.shape[1] != 2 or cells.shape[0] == 0 or cells.dtype.kind not in "iu":
        raise ValueError(f"{name} must be (column, row) pairs of integers; got {labels!r}")
    return cells


def _as_point(point: Any, name: str) -> tuple[float, float]:
    try:
        p = np.asarray(point, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a pair of numbers (x, y); got {point!r}") from None
    if p.shape != (2,) or not np.all(np.isfinite(p)):
        raise ValueError(f"{name} must be a pair of finite numbers (x, y); got {point!r}")
    return float(p[0]), float(p[1])


def _as_state_features(phi: Any) -> np.ndarray:
    try:
        phi = np.asarray(phi, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError("phi must be a numeric array of shape (S, k)") from None
    if phi.ndim != 2 or 0 in phi.shape:
        raise ValueError(f"phi must have shape (S, k) with S, k >= 1; got shape {phi.shape}")
    return phi
