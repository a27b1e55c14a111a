"""The transition model of noisy grid worlds, shared by
:func:`rlcourse.examples.russell_norvig_4x3` and
:class:`rlcourse.envs.GridWorld`, so the 4x3 world is written once.

Conventions (those of Russell & Norvig and of the lecture slides):

* cells are labelled ``(column, row)``, counted from 1 at the bottom left;
* states are the non-blocked cells in row-major order from the bottom
  left: ``(1,1), (2,1), ..., (W,1), (1,2), ...``, skipping blocked cells;
* actions are ``("up", "right", "down", "left")``, indices 0 to 3 (the
  order of Gymnasium's CliffWalking);
* an action moves in the intended direction with probability
  ``1 - noise`` and to each perpendicular direction with ``noise / 2``;
  moving off the grid or into a blocked cell leaves the agent in place;
* every step from a non-terminal cell pays the living reward ``R(s)``;
  a terminal cell pays its own reward and then the process stops.

The model is computed with array operations over all cells at once
(:func:`grid_moves`, :func:`noisy_transitions`), so the same code builds the
4x3 world, the layouts of :class:`rlcourse.envs.GridWorld` and grids of a
million cells (:func:`rlcourse.examples.grid_world`), dense or sparse.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from rlcourse._checks import check_real

ACTIONS: tuple[str, ...] = ("up", "right", "down", "left")
MOVES: dict[str, tuple[int, int]] = {"up": (0, 1), "right": (1, 0), "down": (0, -1), "left": (-1, 0)}

FREE, START, BLOCKED = ".", "S", "#"

#: The 4x3 world, top row first, as it is drawn on the slides.
RUSSELL_NORVIG_LAYOUT: tuple[str, ...] = (
    "...+",
    ".#.-",
    "S...",
)
RUSSELL_NORVIG_TERMINALS: dict[str, float] = {"+": 1.0, "-": -1.0}


@dataclass(frozen=True, eq=False)
class GridModel:
    """A parsed grid world and its transition model (see module docstring)."""

    width: int
    height: int
    coords: tuple[tuple[int, int], ...]
    """``(column, row)`` of each state, in state order."""
    blocked: tuple[tuple[int, int], ...]
    """``(column, row)`` of the blocked cells."""
    cells: tuple[str, ...]
    """Layout character of each state."""
    P: np.ndarray
    """``P[s, a, s']``; terminal states loop to themselves."""
    r_s: np.ndarray
    """State reward ``R(s)``: the living reward, or the terminal's reward."""
    terminal: np.ndarray
    """Boolean mask of terminal states."""
    initial: np.ndarray
    """Start distribution: uniform over the 'S' cells, else over non-terminal cells."""


def grid_model(
    layout: Sequence[str],
    terminals: Mapping[str, float],
    reward: float,
    noise: float,
) -> GridModel:
    """Parse ``layout`` and build the noisy-move transition model.

    Parameters
    ----------
    layout : sequence of str
        One string per row, top row first.  ``'.'`` is a free cell,
        ``'S'`` a free start cell, ``'#'`` a blocked cell, and every
        character that is a key of ``terminals`` a terminal cell.
    terminals : mapping of str to float
        Reward of each terminal character.
    reward : float
        Living reward ``R(s)`` of every non-terminal cell.
    noise : float
        Probability of slipping, split equally between the two
        perpendicular directions.

    Examples
    --------
    >>> m = grid_model(RUSSELL_NORVIG_LAYOUT, RUSSELL_NORVIG_TERMINALS, -0.04, 0.2)
    >>> m.coords[:5], m.blocked
    (((1, 1), (2, 1), (3, 1), (4, 1), (1, 2)), ((2, 2),))
    >>> m.P[0, ACTIONS.index("up")].round(3).tolist()  # from (1,1)
    [0.1, 0.1, 0.0, 0.0, 0.8, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    """
    rows = [str(line) for line in layout]
    if not rows or not rows[0]:
        raise ValueError("layout must have at least one row and one column")
    width, height = len(rows[0]), len(rows)
    for i, line in enumerate(rows):
        if len(line) != width:
            raise ValueError(f"layout row {i} (from the top) has {len(line)} cells, the first row has {width}")
    for char in terminals:
        if len(char) != 1 or char in (FREE, START, BLOCKED):
            raise ValueError(f"terminal keys must be single characters other than '.', 'S', '#'; got {char!r}")
    reward = check_real(reward, "reward")
    noise = check_real(noise, "noise", 0, 1)

    coords, cells, blocked = [], [], []
    for row in range(1, height + 1):
        line = rows[height - row]
        for col, char in enumerate(line, start=1):
            if char == BLOCKED:
                blocked.append((col, row))
            elif char in (FREE, START) or char in terminals:
                coords.append((col, row))
                cells.append(char)
            else:
                raise ValueError(
                    f"layout cell ({col},{row}) is {char!r}: use '.', 'S', '#' or a key of terminals "
                    f"{sorted(terminals)}"
                )
    if not coords:
        raise ValueError("layout has no free cells")
    terminal = np.array([c in terminals for c in cells])
    r_s = np.array([float(terminals[c]) if c in terminals else float(reward) for c in cells])
    free = np.ones((height, width), dtype=bool)
    for col, row in blocked:
        free[row - 1, col - 1] = False
    P = dense_transitions(*noisy_transitions(grid_moves(free), terminal, noise))

    starts = np.array([c == START for c in cells])
    if not starts.any():
        starts = ~terminal
    if not starts.any():
        raise ValueError("layout has no non-terminal cell to start from")
    initial = starts / starts.sum()
    return GridModel(width, height, tuple(coords), tuple(blocked), tuple(cells), P, r_s, terminal, initial)


def grid_moves(free: np.ndarray) -> np.ndarray:
    """Where each move leads, for every state at once.

    Parameters
    ----------
    free : ndarray of bool, shape (height, width)
        ``free[row - 1, col - 1]`` is True for the cells that are states
        (bottom row first); states are numbered in row-major order over
        the free cells, as in the module docstring.

    Returns
    -------
    ndarray of int, shape (S, 4)
        ``moves[s, d]`` is the state reached from ``s`` by a deterministic
        step in direction ``ACTIONS[d]``; ``s`` itself when the step would
        leave the grid or enter a blocked cell.

    Examples
    --------
    >>> free = np.array([[True, True], [True, False]])   # (2,2) blocked
    >>> grid_moves(free).tolist()   # states (1,1), (2,1), (1,2); up, right, down, left
    [[2, 1, 0, 0], [1, 1, 1, 0], [2, 2, 0, 2]]
    """
    height, width = free.shape
    flat = np.flatnonzero(free.ravel())
    state_of = np.full(height * width, -1, dtype=np.intp)
    state_of[flat] = np.arange(flat.size)
    row, col = np.divmod(flat, width)
    moves = np.empty((flat.size, len(ACTIONS)), dtype=np.intp)
    for d, name in enumerate(ACTIONS):
        dx, dy = MOVES[name]
        c, r = col + dx, row + dy
        inside = (c >= 0) & (c < width) & (r >= 0) & (r < height)
        target = np.where(inside, r * width + c, 0)
        ok = inside & free.ravel()[target]
        moves[:, d] = np.where(ok, state_of[target], np.arange(flat.size))
    return moves


def noisy_transitions(moves: np.ndarray, terminal: np.ndarray, noise: float) -> tuple[np.ndarray, np.ndarray]:
    """The three outcomes of every (state, action): intended move and the two perpendicular slips.

    Outcome 0 is the intended direction ``a`` (probability ``1 - noise``),
    outcome 1 the direction ``a - 1`` and outcome 2 the direction ``a + 1``
    in the cyclic order of ``ACTIONS`` (``noise / 2`` each).  Outcomes that
    land in the same state are merged into the first of them, adding the
    probabilities in this order (so a dense array built from them is equal,
    bit for bit, to one built by adding the three moves one after the
    other), and the merged ones get probability 0.  Terminal states loop to
    themselves with probability 1.

    Parameters
    ----------
    moves : ndarray of int, shape (S, 4)
        Output of :func:`grid_moves`.
    terminal : ndarray of bool, shape (S,)
    noise : float

    Returns
    -------
    targets : ndarray of int, shape (S, A, 3)
    probs : ndarray of float, shape (S, A, 3)

    Examples
    --------
    >>> moves = np.array([[0, 1, 0, 0], [1, 1, 1, 0]])   # a 2 x 1 corridor
    >>> targets, probs = noisy_transitions(moves, np.array([False, True]), 0.2)
    >>> targets[0, 0].tolist(), probs[0, 0].round(3).tolist()   # up from the left cell
    ([0, 0, 1], [0.9, 0.0, 0.1])
    >>> targets[1, 3].tolist(), probs[1, 3].tolist()   # the terminal loops
    ([1, 1, 1], [1.0, 0.0, 0.0])
    """
    S, A = moves.shape[0], len(ACTIONS)
    intended = np.arange(A)
    targets = np.stack([moves[:, intended], moves[:, (intended - 1) % A], moves[:, (intended + 1) % A]], axis=2)
    targets[terminal] = np.arange(S)[terminal, None, None]
    t0, t1, t2 = targets[..., 0], targets[..., 1], targets[..., 2]
    p0, p1, p2 = 1.0 - noise, noise / 2, noise / 2
    probs = np.empty((S, A, 3))
    # Adding 0.0 is exact, so these are the sums p0 + p1 + p2 of the
    # outcomes that coincide, taken in the order 0, 1, 2.
    probs[..., 0] = (p0 + np.where(t1 == t0, p1, 0.0)) + np.where(t2 == t0, p2, 0.0)
    probs[..., 1] = np.where(t1 == t0, 0.0, p1 + np.where(t2 == t1, p2, 0.0))
    probs[..., 2] = np.where((t2 == t0) | (t2 == t1), 0.0, p2)
    probs[terminal] = (1.0, 0.0, 0.0)
    return targets, probs


def dense_transitions(targets: np.ndarray, probs: np.ndarray) -> np.ndarray:
    """``P[s, a, s']`` as a dense array from :func:`noisy_transitions`."""
    S, A, K = targets.shape
    P = np.zeros((S, A, S))
    s, a = np.meshgrid(np.arange(S), np.arange(A), indexing="ij")
    for k in range(K):  # within one outcome, the (s, a, s') are distinct
        P[s, a, targets[..., k]] += probs[..., k]
    return P


def sparse_transitions(targets: np.ndarray, probs: np.ndarray):
    """``P`` as a canonical ``scipy.sparse.csr_array`` of shape (S * A, S), row ``s * A + a``.

    Built directly from the outcome arrays: the (at most three) entries of
    each row are sorted by next state and the zero ones left out, so no
    dense array and no duplicate entries are ever made.

    Examples
    --------
    >>> targets, probs = noisy_transitions(np.array([[0, 1, 0, 0], [1, 1, 1, 0]]), np.array([False, True]), 0.2)
    >>> P = sparse_transitions(targets, probs)
    >>> P.shape, P.nnz, bool((P.toarray().reshape(2, 4, 2) == dense_transitions(targets, probs)).all())
    ((8, 2), 11, True)
    """
    import scipy.sparse

    S, A, K = targets.shape
    if K != 3:
        raise ValueError(f"expected three outcomes per (state, action); got {K}")
    index_dtype = np.int32 if S * A * K < 2**31 - 1 else np.int64
    cols = [targets[..., k].reshape(S * A).astype(index_dtype) for k in range(K)]
    vals = [probs[..., k].reshape(S * A) for k in range(K)]
    for i, j in ((0, 1), (1, 2), (0, 1)):  # a sorting network for three entries per row
        swap = cols[i] > cols[j]
        cols[i], cols[j] = np.where(swap, cols[j], cols[i]), np.where(swap, cols[i], cols[j])
        vals[i], vals[j] = np.where(swap, vals[j], vals[i]), np.where(swap, vals[i], vals[j])
    cols, vals = np.stack(cols, axis=1), np.stack(vals, axis=1)
    keep = vals > 0
    indptr = np.zeros(S * A + 1, dtype=index_dtype)
    np.cumsum(np.count_nonzero(keep, axis=1), out=indptr[1:])
    P = scipy.sparse.csr_array((vals[keep], cols[keep], indptr), shape=(S * A, S))
    P.has_canonical_format = True
    return P
