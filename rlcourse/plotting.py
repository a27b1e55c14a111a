"""Plots for the chapters: value heat maps with policy arrows, convergence curves, learning curves over seeds.

Plain matplotlib.  Each function draws into ``ax`` when given one, and
otherwise into a new figure of the fixed size :data:`FIGSIZE` at 100 dpi
(so a notebook's text representation, ``<Figure size 640x480 with 2
Axes>``, does not change from run to run).  The figure is returned and
never shown.

A new figure is made with pyplot (so that notebooks know how to draw it)
and closed at once, so pyplot does not show it again at the end of the
cell: in a notebook it is displayed exactly once, when it is the value of
the cell (or through ``display(fig)``); ``fig = plot_...(...)`` displays
nothing.  In a script, ``fig.savefig(...)`` works; for ``plt.show()``, pass
your own ``ax``.
"""

from __future__ import annotations

from collections.abc import Hashable, Iterable, Sequence
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.colors import Colormap
from matplotlib.figure import Figure
from matplotlib.patches import Rectangle

from rlcourse.mdp import TabularMDP

__all__ = [
    "DIRECTIONS",
    "FIGSIZE",
    "moving_average",
    "plot_convergence",
    "plot_learning_curves",
    "plot_mdp_values",
    "plot_value_grid",
]

#: Size in inches (at 100 dpi) of the figures these functions create.
FIGSIZE = (6.4, 4.8)

#: Arrow direction ``(dx, dy)`` of each action name understood by the plots.
DIRECTIONS: dict[str, tuple[int, int]] = {
    "up": (0, 1),
    "right": (1, 0),
    "down": (0, -1),
    "left": (-1, 0),
    "north": (0, 1),
    "east": (1, 0),
    "south": (0, -1),
    "west": (-1, 0),
}

_WALL = "#5a5a5a"


def _new_axes(ax: Axes | None) -> tuple[Figure, Axes]:
    """The figure of ``ax``, or a new figure, closed in pyplot (see the module docstring)."""
    if ax is not None:
        return ax.figure, ax
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=FIGSIZE, dpi=100)
    plt.close(fig)
    return fig, ax


def plot_value_grid(
    v: Sequence[float] | np.ndarray,
    labels: Sequence[tuple[int, int]],
    *,
    policy: Sequence[int] | np.ndarray | None = None,
    action_labels: Sequence[Hashable] | None = None,
    terminal: Sequence[bool] | np.ndarray | None = None,
    blocked: Iterable[tuple[int, int]] | None = None,
    ax: Axes | None = None,
    title: str | None = None,
    fmt: str = ".2f",
    cmap: str | Colormap = "viridis",
) -> Figure:
    """Heat map of state values on a grid, with the value and a policy arrow in each cell.

    Parameters
    ----------
    v : array_like, shape (S,)
        Value of each state.
    labels : sequence of (int, int)
        ``(column, row)`` of each state, counted from 1 at the bottom left,
        as in :attr:`TabularMDP.state_labels` of the grid worlds.
    policy : array_like of int, shape (S,), optional
        Action of each state, drawn as an arrow (not in terminal states).
    action_labels : sequence, optional
        Name of each action, each a key of :data:`DIRECTIONS` such as
        ``"up"``.  Default: ``("up", "right", "down", "left")``, the order
        of :func:`~rlcourse.examples.russell_norvig_4x3`.
    terminal : array_like of bool, shape (S,), optional
        Terminal states, drawn with a thick border and no arrow.
    blocked : iterable of (int, int), optional
        Cells drawn as walls.  Default: every cell of the bounding box
        that has no state; when given, other cells without a state are
        left blank.
    ax : matplotlib.axes.Axes, optional
        Where to draw; default a new figure.
    title : str, optional
    fmt : str
        Format of the numbers, e.g. ``".3f"``.
    cmap : str or Colormap
        Colour map of the values.

    Returns
    -------
    matplotlib.figure.Figure

    See Also
    --------
    plot_mdp_values : the same, taking labels, actions and terminals from an MDP.

    Examples
    --------
    >>> from rlcourse.dp import value_iteration
    >>> from rlcourse.examples import russell_norvig_4x3
    >>> mdp = russell_norvig_4x3()
    >>> result = value_iteration(mdp)
    >>> plot_value_grid(result.v, mdp.state_labels, policy=result.policy, terminal=mdp.terminal)
    <Figure size 640x480 with 2 Axes>
    """
    v = np.asarray(v, dtype=np.float64)
    labels = [tuple(int(x) for x in label) for label in labels]
    if v.ndim != 1 or len(labels) != v.size:
        raise ValueError(f"v must have one value per label; got shape {v.shape} and {len(labels)} labels")
    if any(len(label) != 2 or min(label) < 1 for label in labels):
        raise ValueError("labels must be (column, row) cells counted from 1, e.g. (1, 1) at the bottom left")
    terminal = np.zeros(v.size, dtype=bool) if terminal is None else np.asarray(terminal, dtype=bool)
    width = max(col for col, _ in labels)
    height = max(row for _, row in labels)

    grid = np.full((height, width), np.nan)
    for (col, row), value in zip(labels, v):
        grid[row - 1, col - 1] = value
    fig, ax = _new_axes(ax)
    image = ax.imshow(
        np.ma.masked_invalid(grid),
        origin="lower",
        extent=(0.5, width + 0.5, 0.5, height + 0.5),
        cmap=cmap,
    )
    fig.colorbar(image, ax=ax, label="value")

    occupied = set(labels)
    walls = (
        {(c, r) for c in range(1, width + 1) for r in range(1, height + 1)} - occupied
        if blocked is None
        else {tuple(cell) for cell in blocked}
    )
    for col, row in sorted(walls):
        ax.add_patch(Rectangle((col - 0.5, row - 0.5), 1, 1, facecolor=_WALL, edgecolor="none"))
    for s, (col, row) in enumerate(labels):
        if terminal[s]:
            ax.add_patch(Rectangle((col - 0.47, row - 0.47), 0.94, 0.94, fill=False, edgecolor="black", lw=2.5))

    rgba = image.cmap(image.norm(v))
    light = rgba[:, :3] @ np.array([0.299, 0.587, 0.114]) > 0.5
    show_arrow = np.zeros(v.size, dtype=bool)
    if policy is not None:
        policy = np.asarray(policy)
        if policy.shape != v.shape:
            raise ValueError(f"policy must have shape {v.shape}; got {policy.shape}")
        names = ("up", "right", "down", "left") if action_labels is None else tuple(action_labels)
        if policy.dtype.kind not in "iu" or policy.min() < 0 or policy.max() >= len(names):
            raise ValueError(f"policy must hold action indices in 0..{len(names) - 1}")
        unknown = {names[a] for a in policy if names[a] not in DIRECTIONS}
        if unknown:
            raise ValueError(f"no arrow direction for actions {sorted(map(str, unknown))}; known: {sorted(DIRECTIONS)}")
        show_arrow = ~terminal
        x, y, dx, dy = [], [], [], []
        for s in np.flatnonzero(show_arrow):
            col, row = labels[s]
            ux, uy = DIRECTIONS[names[policy[s]]]
            x.append(col)
            y.append(row - 0.18)
            dx.append(0.35 * ux)
            dy.append(0.35 * uy)
        colors = ["black" if light[s] else "white" for s in np.flatnonzero(show_arrow)]
        ax.quiver(
            x, y, dx, dy, color=colors, angles="xy", scale_units="xy", scale=1, pivot="middle", width=0.012, headwidth=4
        )
    for s, (col, row) in enumerate(labels):
        ax.text(
            col,
            row + (0.2 if show_arrow[s] else 0.0),
            format(v[s], fmt),
            ha="center",
            va="center",
            color="black" if light[s] else "white",
            fontsize=11,
        )

    ax.set_xticks(range(1, width + 1))
    ax.set_yticks(range(1, height + 1))
    ax.set_xlabel("column")
    ax.set_ylabel("row")
    ax.set_xlim(0.5, width + 0.5)
    ax.set_ylim(0.5, height + 0.5)
    ax.set_aspect("equal")
    if title is not None:
        ax.set_title(title)
    return fig


def plot_mdp_values(
    mdp: TabularMDP,
    v: Sequence[float] | np.ndarray,
    *,
    policy: Sequence[int] | np.ndarray | None = None,
    ax: Axes | None = None,
    title: str | None = None,
    fmt: str = ".2f",
    cmap: str | Colormap = "viridis",
) -> Figure:
    """:func:`plot_value_grid` for a grid-world MDP, reading labels, actions and terminals from it.

    ``mdp.state_labels`` must be ``(column, row)`` cells and
    ``mdp.action_labels`` names in :data:`DIRECTIONS`, as for
    :func:`~rlcourse.examples.russell_norvig_4x3` and
    :meth:`rlcourse.envs.GridWorld.to_mdp`.

    Examples
    --------
    >>> from rlcourse.dp import policy_iteration
    >>> from rlcourse.examples import russell_norvig_4x3
    >>> mdp = russell_norvig_4x3()
    >>> result = policy_iteration(mdp)
    >>> plot_mdp_values(mdp, result.v, policy=result.policy, title="R(s) = -0.04", fmt=".3f")
    <Figure size 640x480 with 2 Axes>
    """
    if not all(isinstance(label, tuple) and len(label) == 2 for label in mdp.state_labels):
        raise ValueError("plot_mdp_values needs state labels that are (column, row) cells")
    return plot_value_grid(
        v,
        mdp.state_labels,
        policy=policy,
        action_labels=mdp.action_labels,
        terminal=mdp.terminal,
        ax=ax,
        title=title,
        fmt=fmt,
        cmap=cmap,
    )


def plot_convergence(
    history: Sequence[float] | np.ndarray,
    *,
    ax: Axes | None = None,
    log: bool = True,
    label: str | None = None,
    ylabel: str = r"$\|v_{k+1} - v_k\|_\infty$",
) -> Figure:
    """Plot a per-iteration history, e.g. ``value_iteration(...).history``.

    Call it again with the same ``ax`` to overlay several curves; each
    ``label`` goes into the legend.

    Parameters
    ----------
    history : array_like, or a result with a ``history`` attribute
        One number per iteration, plotted against the iteration 1, 2, ...
    ax : matplotlib.axes.Axes, optional
        Where to draw; default a new figure.
    log : bool
        Logarithmic y axis (entries that are not positive, such as a final
        0, are left out).
    label : str, optional
        Legend entry.
    ylabel : str
        Label of the y axis; the default suits value iteration.  For the
        history of policy iteration use e.g. ``"states changed"`` and
        ``log=False``.

    Returns
    -------
    matplotlib.figure.Figure

    Examples
    --------
    >>> from rlcourse.dp import value_iteration
    >>> from rlcourse.examples import russell_norvig_4x3
    >>> fig = plot_convergence(value_iteration(russell_norvig_4x3(gamma=0.9)), label="gamma = 0.9")
    >>> fig = plot_convergence(value_iteration(russell_norvig_4x3(gamma=0.99)), ax=fig.axes[0],
    ...                        label="gamma = 0.99")
    >>> fig
    <Figure size 640x480 with 1 Axes>
    """
    history = np.asarray(getattr(history, "history", history), dtype=np.float64)
    if history.ndim != 1:
        raise ValueError(f"history must be one-dimensional; got shape {history.shape}")
    fig, ax = _new_axes(ax)
    k = np.arange(1, history.size + 1)
    y = np.where(history > 0, history, np.nan) if log else history
    ax.plot(k, y, marker="." if history.size <= 50 else None, label=label)
    if log:
        ax.set_yscale("log")
    ax.set_xlabel("iteration $k$")
    ax.set_ylabel(ylabel)
    if label is not None:
        ax.legend()
    ax.grid(True, alpha=0.3)
    return fig


def moving_average(x: Sequence[float] | np.ndarray, window: int) -> np.ndarray:
    """The mean of every ``window`` consecutive entries along the last axis (``n - window + 1`` of them).

    Entry ``k`` of the result is the mean of ``x[..., k:k + window]``: the value
    reached at episode ``k + window`` (counted from 1) of a learning curve.

    Examples
    --------
    >>> moving_average([1.0, 2.0, 3.0, 4.0], 2).tolist()
    [1.5, 2.5, 3.5]
    >>> moving_average([[0.0, 2.0, 4.0], [1.0, 1.0, 1.0]], 3).tolist()
    [[2.0], [1.0]]
    """
    x = np.asarray(x, dtype=np.float64)
    if x.ndim == 0 or x.shape[-1] == 0:
        raise ValueError(f"x must have at least one entry along its last axis; got shape {x.shape}")
    if isinstance(window, bool) or not isinstance(window, (int, np.integer)) or not 1 <= window <= x.shape[-1]:
        raise ValueError(f"window must be an integer from 1 to {x.shape[-1]} (the length of the curve); got {window!r}")
    c = np.cumsum(x, axis=-1)
    c = np.concatenate([np.zeros((*x.shape[:-1], 1)), c], axis=-1)
    return (c[..., window:] - c[..., :-window]) / window


def plot_learning_curves(
    curves: dict[str, Any],
    *,
    ax: Axes | None = None,
    window: int = 1,
    centre: str = "median",
    band: tuple[float, float] | str | None = (0.1, 0.9),
    colors: Sequence[str] | None = None,
    xlabel: str = "episode",
    ylabel: str = "return",
    title: str | None = None,
) -> Figure:
    """Learning curves over seeds: for each learner a centre line and a band over its runs.

    Parameters
    ----------
    curves : dict of name -> array_like, shape (n_seeds, n_episodes)
        One row per run (seed) of a learner, one number per episode (for
        example ``run_seeds(...).episode_returns``, or the stacked
        ``episode_returns`` of single runs); the names go into the legend.
    ax : matplotlib.axes.Axes, optional
        Where to draw; default a new figure.
    window : int
        Each run is first smoothed by a :func:`moving_average` of this many
        episodes, plotted at the last episode of its window.
    centre : {"median", "mean"}
        The line drawn for each learner.
    band : (float, float), "range" or None
        The quantiles of the runs between which the band is filled (default
        10 % to 90 %), ``"range"`` for the minimum to the maximum, None for
        no band.
    colors : sequence of str, optional
        One colour per learner (default: matplotlib's cycle).
    xlabel, ylabel, title : str

    Returns
    -------
    matplotlib.figure.Figure

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> fig = plot_learning_curves({"a": rng.normal(size=(5, 50)), "b": 1 + rng.normal(size=(5, 50))}, window=10)
    >>> fig
    <Figure size 640x480 with 1 Axes>
    >>> [line.get_label() for line in fig.axes[0].lines]
    ['a: median of 5 runs', 'b: median of 5 runs']
    """
    if not isinstance(curves, dict) or not curves:
        raise TypeError("curves must be a non-empty dict of name -> array of shape (n_seeds, n_episodes)")
    if centre not in ("median", "mean"):
        raise ValueError(f"centre must be 'median' or 'mean'; got {centre!r}")
    if band is not None and band != "range":
        if (
            not isinstance(band, (tuple, list))
            or len(band) != 2
            or not all(isinstance(q, (int, float)) and 0 <= q <= 1 for q in band)
            or not band[0] < band[1]
        ):
            raise ValueError(
                f"band must be two quantiles (lo, hi) with 0 <= lo < hi <= 1, 'range', or None; got {band!r}"
            )
    if colors is not None and len(colors) < len(curves):
        raise ValueError(f"colors must give one colour per learner ({len(curves)}); got {len(colors)}")
    arrays = {}
    for name, values in curves.items():
        a = np.asarray(values, dtype=np.float64)
        if a.ndim != 2 or 0 in a.shape:
            raise ValueError(f"curves[{name!r}] must have shape (n_seeds, n_episodes); got shape {a.shape}")
        arrays[name] = moving_average(a, window)
    fig, ax = _new_axes(ax)
    for i, (name, smooth) in enumerate(arrays.items()):
        color = colors[i] if colors is not None else f"C{i}"
        k = np.arange(smooth.shape[1]) + window
        line = np.median(smooth, axis=0) if centre == "median" else smooth.mean(axis=0)
        ax.plot(k, line, color=color, label=f"{name}: {centre} of {smooth.shape[0]} runs")
        if band == "range":
            ax.fill_between(k, smooth.min(axis=0), smooth.max(axis=0), color=color, alpha=0.2, lw=0)
        elif band is not None:
            ax.fill_between(
                k,
                np.quantile(smooth, band[0], axis=0),
                np.quantile(smooth, band[1], axis=0),
                color=color,
                alpha=0.2,
                lw=0,
            )
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel if window == 1 else f"{ylabel} (moving average of {window})")
    if title is not None:
        ax.set_title(title)
    ax.legend(fontsize=8)
    ax.grid(True, alpha=0.3)
    return fig


#: Unicode stand-ins for the Font Awesome icons of matplotlib's player buttons.
_BUTTON_SYMBOLS = {
    "fa fa-minus": "\u2212",  # slower
    "fa fa-fast-backward": "|\u25c0",  # first frame
    "fa fa-step-backward": "\u25c1",  # previous frame
    "fa fa-play fa-flip-horizontal": "\u25c0",  # play backwards
    "fa fa-pause": "\u275a\u275a",  # pause
    "fa fa-play": "\u25b6",  # play
    "fa fa-step-forward": "\u25b7",  # next frame
    "fa fa-fast-forward": "\u25b6|",  # last frame
    "fa fa-plus": "+",  # faster
}


def offline_jshtml(anim: Any, *, dpi: int) -> str:
    """A matplotlib animation as self-contained, reproducible, offline HTML.

    ``to_jshtml`` embeds the frames as PNG images with JavaScript controls, so
    the animation plays in a static page without a kernel.  Two changes make
    its output fit an offline book with committed outputs:

    * the player's random id is replaced by a hash of the content, so the
      same frames always give the same HTML (stable notebook outputs);
    * the stylesheet link to a web font (Font Awesome, on a CDN) is removed
      and the button icons are replaced by plain Unicode symbols, so the page
      loads nothing from the network.

    Display the result with ``IPython.display.HTML(...)``.

    Parameters
    ----------
    anim
        A ``matplotlib.animation.Animation``.
    dpi
        Resolution of the embedded frames.
    """
    import hashlib
    import re

    import matplotlib as mpl

    with mpl.rc_context({"savefig.dpi": dpi, "animation.embed_limit": 50.0}):
        html = anim.to_jshtml(default_mode="once")
    html = re.sub(r"<link[^>]*font-awesome[^>]*>\s*", "", html)
    for icon, symbol in _BUTTON_SYMBOLS.items():
        html = html.replace(f'<i class="{icon}"></i>', symbol)
    ids = set(re.findall(r"_anim_img([0-9a-f]{32})", html))
    content = html
    for old in ids:
        content = content.replace(old, "")
    digest = hashlib.sha1(content.encode()).hexdigest()[:32]
    for old in ids:
        html = html.replace(old, digest)
    return html
