"""Tiny MDPs used by the tests, the docstrings and the chapters.

* :func:`two_state` -- two states, two actions, an answer in closed form
  that depends on the discount.
* :func:`russell_norvig_4x3` -- the 4x3 grid world of Russell & Norvig,
  chapter 17, and of the Tseng lecture.
* :func:`grid_world` -- noisy grid worlds of any size (a million cells in
  a few seconds), built directly in sparse form.
* :func:`random_mdp` -- random instances for agreement tests.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping

import numpy as np

from rlcourse._checks import check_count, check_generator, check_real
from rlcourse._grid import (
    ACTIONS,
    RUSSELL_NORVIG_LAYOUT,
    RUSSELL_NORVIG_TERMINALS,
    dense_transitions,
    grid_model,
    grid_moves,
    noisy_transitions,
    sparse_transitions,
)
from rlcourse.mdp import TabularMDP

__all__ = ["grid_world", "random_mdp", "russell_norvig_4x3", "two_state"]


def two_state(gamma: float = 0.9) -> TabularMDP:
    r"""Two states, "stay" or "move", with an answer in closed form.

    States ``("A", "B")``, actions ``("stay", "move")``, all deterministic:

    ==========  ============  =============
    state       "stay"        "move"
    ==========  ============  =============
    ``A``       stay, +0      go to B, -1
    ``B``       stay, +1      go to A, +0
    ==========  ============  =============

    Derivation.  In ``B``, staying earns 1 forever, worth
    :math:`\sum_t \gamma^t = 1/(1-\gamma)`; moving earns nothing now and
    leads to ``A``, which is worth at most ``v*(B)`` minus the fee of
    coming back, so staying is optimal: :math:`v^*(B) = 1/(1-\gamma)`.
    In ``A`` there are two candidates: stay forever (value 0) or pay 1 and
    move to ``B`` (value :math:`-1 + \gamma/(1-\gamma)`).  Moving is
    better exactly when :math:`\gamma/(1-\gamma) > 1`, i.e.
    :math:`\gamma > 1/2`:

    .. math::

        v^*(A) = \max\left(0,\ \frac{2\gamma - 1}{1 - \gamma}\right), \qquad
        v^*(B) = \frac{1}{1-\gamma},

    and the optimal policy is (move, stay) for :math:`\gamma > 1/2`,
    (stay, stay) for :math:`\gamma < 1/2` (both are optimal at 1/2).
    With ``gamma = 1`` the value of ``B`` is infinite: there are no
    terminal states, and value iteration cannot converge.

    Parameters
    ----------
    gamma : float
        Discount factor in ``[0, 1]``.

    Examples
    --------
    >>> from rlcourse.dp import value_iteration
    >>> result = value_iteration(two_state(gamma=0.9))
    >>> np.round(result.v, 6).tolist(), result.policy.tolist()   # (8, 10); move, stay
    ([8.0, 10.0], [1, 0])
    >>> value_iteration(two_state(gamma=0.25)).policy.tolist()   # stay, stay
    [0, 0]
    """
    P = np.zeros((2, 2, 2))
    P[0, 0, 0] = 1.0  # A, stay -> A
    P[0, 1, 1] = 1.0  # A, move -> B
    P[1, 0, 1] = 1.0  # B, stay -> B
    P[1, 1, 0] = 1.0  # B, move -> A
    R = np.array([[0.0, -1.0], [1.0, 0.0]])
    return TabularMDP(P, R, gamma, state_labels=("A", "B"), action_labels=("stay", "move"))


def russell_norvig_4x3(reward: float = -0.04, gamma: float = 1.0, noise: float = 0.2) -> TabularMDP:
    """The 4x3 grid world of Russell & Norvig (figure 17.1) and the Tseng lecture.

    ::

        row 3   .    .    .   +1
        row 2   .   ###   .   -1
        row 1   S    .    .    .
              col1 col2 col3 col4

    Each action moves in the intended direction with probability
    ``1 - noise`` (0.8) and at right angles with ``noise / 2`` (0.1) each;
    bumping into the outer wall or the blocked cell (2,2) leaves the agent
    in place.  Every non-terminal state pays the living reward ``R(s) =
    reward``; the terminals (4,3) and (4,2) pay +1 and -1 and end the
    process, so ``U(4,3) = +1`` and ``U(4,2) = -1``.

    States are labelled ``(column, row)`` counted from 1 at the bottom left,
    as on the slides, in row-major order from the bottom left, skipping
    (2,2)::

        index: 0      1      2      3      4      5      6      7      8      9      10
        label: (1,1)  (2,1)  (3,1)  (4,1)  (1,2)  (3,2)  (4,2)  (1,3)  (2,3)  (3,3)  (4,3)

    Actions are ``("up", "right", "down", "left")`` (indices 0 to 3), the
    order of Gymnasium's CliffWalking.  The same model, built by the same
    code, drives :class:`rlcourse.envs.GridWorld`.

    Parameters
    ----------
    reward : float
        Living reward ``R(s)`` of the nine non-terminal states.
    gamma : float
        Discount factor.  Russell & Norvig use 1; every policy that is
        not proper then has value minus infinity when ``reward < 0``.
    noise : float
        Probability of slipping sideways.

    Examples
    --------
    The utilities of figure 17.3 of Russell & Norvig:

    >>> from rlcourse.dp import value_iteration
    >>> mdp = russell_norvig_4x3()
    >>> v = value_iteration(mdp).v
    >>> print(np.round(v, 3).tolist())
    [0.705, 0.655, 0.611, 0.388, 0.762, 0.66, -1.0, 0.812, 0.868, 0.918, 1.0]
    """
    model = grid_model(RUSSELL_NORVIG_LAYOUT, RUSSELL_NORVIG_TERMINALS, reward, noise)
    return TabularMDP.from_state_rewards(
        model.P, model.r_s, gamma, terminal=model.terminal, state_labels=model.coords, action_labels=ACTIONS
    )


def grid_world(
    n_rows: int,
    n_cols: int,
    *,
    walls: Iterable[tuple[int, int]] | None = None,
    terminals: Mapping[tuple[int, int], float] | None = None,
    reward: float = -0.04,
    noise: float = 0.2,
    gamma: float = 0.99,
    sparse: bool = True,
) -> TabularMDP:
    """A noisy grid world of any size: the 4x3 world's rules on an ``n_cols`` x ``n_rows`` grid.

    The model is that of :func:`russell_norvig_4x3` (built by the same
    code): cells ``(column, row)`` counted from 1 at the bottom left, states
    in row-major order from the bottom left skipping walls, actions ``("up",
    "right", "down", "left")``, the intended move with probability ``1 -
    noise`` and each perpendicular one with ``noise / 2`` (three successors
    per action), bumping into the edge or a wall leaves the agent in place,
    the living reward ``reward`` in every non-terminal state and the
    terminals' own rewards once.  ``grid_world(3, 4, walls=[(2, 2)],
    gamma=1.0)`` is the 4x3 world.

    Everything is computed with array operations over all cells, and with
    ``sparse=True`` (the default) ``P`` is built directly as a
    ``(S * A, S)`` CSR matrix, about 12 bytes per nonzero: a 1000 x 1000
    grid (10^6 states, 1.2 x 10^7 nonzeros) takes about 150 MB and a few
    seconds, where a dense ``P`` would take 32 TB.

    Parameters
    ----------
    n_rows, n_cols : int
        Grid size (at least 1 x 2).
    walls : iterable of (column, row), optional
        Blocked cells.  Default: none.
    terminals : mapping of (column, row) to float, optional
        Terminal cells and their rewards.  Default: as in the 4x3 world,
        ``+1`` in the top-right corner and ``-1`` just below it (only the
        ``+1`` when there is a single row).
    reward : float
        Living reward ``R(s)`` of the non-terminal states.
    noise : float
        Probability of slipping sideways.
    gamma : float
        Discount factor.  The default, 0.99, suits large grids, where
        ``gamma = 1`` makes value iteration need thousands of sweeps just
        to carry the exit's value across the grid.
    sparse : bool
        Store ``P`` sparse (default) or dense.

    Returns
    -------
    TabularMDP
        With ``(column, row)`` state labels and the action names.

    Examples
    --------
    >>> mdp = grid_world(3, 4, walls=[(2, 2)], gamma=1.0)
    >>> mdp, mdp.is_sparse
    (TabularMDP(n_states=11, n_actions=4, gamma=1, n_terminal=2), True)
    >>> bool((mdp.P.toarray().reshape(11, 4, 11) == russell_norvig_4x3().P).all())
    True
    >>> big = grid_world(200, 300)
    >>> big.n_states, big.P.nnz   # 3 successors per action, fewer at the edges
    (60000, 719978)
    """
    n_rows, n_cols = check_count(n_rows, "n_rows"), check_count(n_cols, "n_cols")
    if n_rows * n_cols < 2:
        raise ValueError("a grid world needs at least two cells")
    reward = check_real(reward, "reward")
    noise = check_real(noise, "noise", 0, 1)
    if terminals is None:
        terminals = {(n_cols, n_rows): 1.0}
        if n_rows >= 2:
            terminals[(n_cols, n_rows - 1)] = -1.0

    def cell_index(cells: np.ndarray, what: str) -> np.ndarray:
        cells = np.asarray(cells, dtype=np.int64).reshape(-1, 2)
        col, row = cells[:, 0], cells[:, 1]
        bad = np.flatnonzero((col < 1) | (col > n_cols) | (row < 1) | (row > n_rows))
        if bad.size:
            raise ValueError(
                f"{what} cell ({col[bad[0]]},{row[bad[0]]}) is outside the {n_cols} x {n_rows} grid "
                f"(columns 1..{n_cols}, rows 1..{n_rows})"
            )
        return (row - 1) * n_cols + (col - 1)

    free = np.ones(n_rows * n_cols, dtype=bool)
    if walls is not None:
        free[cell_index(list(walls), "wall")] = False
    term_cells = cell_index(list(terminals.keys()), "terminal")
    clash = np.flatnonzero(~free[term_cells])
    if clash.size:
        raise ValueError(f"terminal cell {list(terminals)[clash[0]]} is also a wall")
    flat = np.flatnonzero(free)
    if flat.size == 0:
        raise ValueError("the grid has no free cell")
    state_of = np.full(n_rows * n_cols, -1, dtype=np.intp)
    state_of[flat] = np.arange(flat.size)
    terminal = np.zeros(flat.size, dtype=bool)
    terminal[state_of[term_cells]] = True
    r_s = np.full(flat.size, float(reward))
    r_s[state_of[term_cells]] = np.array(list(terminals.values()), dtype=np.float64)

    targets, probs = noisy_transitions(grid_moves(free.reshape(n_rows, n_cols)), terminal, noise)
    P = sparse_transitions(targets, probs) if sparse else dense_transitions(targets, probs)
    del targets, probs
    row, col = np.divmod(flat, n_cols)
    labels = list(zip((col + 1).tolist(), (row + 1).tolist()))
    return TabularMDP.from_state_rewards(P, r_s, gamma, terminal=terminal, state_labels=labels, action_labels=ACTIONS)


def random_mdp(
    S: int,
    A: int,
    rng: np.random.Generator | int,
    *,
    gamma: float = 0.9,
    n_successors: int | None = None,
    sparse: bool = False,
) -> TabularMDP:
    """A random MDP for agreement tests.

    Each row ``P[s, a]`` is a Dirichlet(1, ..., 1) distribution over
    ``n_successors`` distinct next states drawn uniformly (all ``S`` states
    if None); rewards are standard normal.  There are no terminal states.

    Parameters
    ----------
    S, A : int
        Number of states and actions.
    rng : numpy.random.Generator or int
        Source of randomness, or a seed for :func:`numpy.random.default_rng`.
        The global ``np.random`` state is never used.
    gamma : float
        Discount factor.
    n_successors : int, optional
        Size of the support of each row of ``P``, between 1 and ``S``.
    sparse : bool
        Store ``P`` sparse, shape ``(S * A, S)``.  The same seed gives the
        same MDP in both forms (the random draws are the same), and the
        sparse form never makes the dense array.

    Examples
    --------
    >>> mdp = random_mdp(5, 3, rng=0, n_successors=2)
    >>> mdp
    TabularMDP(n_states=5, n_actions=3, gamma=0.9, n_terminal=0)
    >>> bool(((mdp.P > 0).sum(axis=2) == 2).all())
    True
    >>> bool(np.array_equal(random_mdp(5, 3, rng=0).P, random_mdp(5, 3, rng=0).P))
    True
    >>> sparse = random_mdp(5, 3, rng=0, n_successors=2, sparse=True)
    >>> sparse.P.shape, sparse.P.nnz, bool((sparse.P.toarray().reshape(5, 3, 5) == mdp.P).all())
    ((15, 5), 30, True)
    """
    rng = check_generator(rng)
    if S < 1 or A < 1:
        raise ValueError(f"need S >= 1 and A >= 1; got S={S}, A={A}")
    k = S if n_successors is None else n_successors
    if not 1 <= k <= S:
        raise ValueError(f"n_successors must be between 1 and S = {S}; got {n_successors}")
    if sparse:
        import scipy.sparse

        cols = np.empty((S * A, k), dtype=np.int64)
        vals = np.empty((S * A, k))
        for row in range(S * A):  # row s * A + a, in the order of the dense loop below
            cols[row] = rng.choice(S, size=k, replace=False)
            vals[row] = rng.dirichlet(np.ones(k))
        P = scipy.sparse.csr_array((vals.ravel(), cols.ravel(), np.arange(0, S * A * k + 1, k)), shape=(S * A, S))
    else:
        P = np.zeros((S, A, S))
        for s in range(S):
            for a in range(A):
                successors = rng.choice(S, size=k, replace=False)
                P[s, a, successors] = rng.dirichlet(np.ones(k))
    R = rng.standard_normal((S, A))
    return TabularMDP(P, R, gamma)
