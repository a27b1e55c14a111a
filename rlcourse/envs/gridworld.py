"""Noisy grid worlds in the style of Russell & Norvig, as a Gymnasium environment."""

from __future__ import annotations

from bisect import bisect_right
from collections.abc import Mapping, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from rlcourse._grid import ACTIONS, RUSSELL_NORVIG_LAYOUT, RUSSELL_NORVIG_TERMINALS, grid_model
from rlcourse.mdp import TabularMDP

__all__ = ["GridWorld"]


class GridWorld(gym.Env):
    """A grid world with noisy moves; by default the 4x3 world of Russell & Norvig and the Tseng lecture.

    ## Description

    The agent walks on a rectangular grid of cells labelled ``(column,
    row)``, counted from 1 at the bottom left.  Some cells are blocked,
    some are terminal exits with a reward.  The default layout is the 4x3
    world of Russell & Norvig (figure 17.1), which the Tseng lecture uses
    for all its examples (the Righetti lecture does not use it)::

        row 3   .    .    .   +1
        row 2   .   ###   .   -1
        row 1   S    .    .    .
              col1 col2 col3 col4

    An action moves the agent in the intended direction with probability
    ``1 - noise`` (0.8) and at right angles to it with probability
    ``noise / 2`` (0.1) each.  Moving off the grid or into a blocked cell
    leaves the agent where it is.

    ## Action Space

    ``Discrete(4)``, in the order of :attr:`action_labels`:

    - 0: up
    - 1: right
    - 2: down
    - 3: left

    ## Observation Space

    ``Discrete(S)``, the index of the agent's cell among the non-blocked
    cells, in row-major order from the bottom left, skipping blocked cells.
    :attr:`state_labels` (also :attr:`coords`) gives the ``(column, row)``
    of each index.  For the default layout the order is that of
    :func:`rlcourse.examples.russell_norvig_4x3`: ``(1,1), (2,1), (3,1),
    (4,1), (1,2), (3,2), (4,2), (1,3), (2,3), (3,3), (4,3)``.

    ## Starting State

    Uniformly among the cells marked ``'S'`` (the default layout has one,
    (1,1)), or among all non-terminal cells when there is none.

    ## Reward

    Russell & Norvig's state reward ``R(s)``: a step taken **from** a
    non-terminal cell pays the living reward ``reward`` (default -0.04),
    wherever it leads.  A step taken from a terminal cell pays that
    cell's reward (+1 or -1 by default) and ends the episode.  An episode
    therefore reads exactly like the Tseng lecture's trials,
    ``(1,1) -.04 -> (1,2) -.04 -> ... -> (3,3) -.04 -> (4,3) +1``,
    and its undiscounted return is the utility being estimated.

    ## Episode End

    - Termination: the step taken from a terminal cell (the agent stays
      there and ``terminated=True``).  Arriving in a terminal cell does
      not terminate yet: the next step collects the exit reward.
    - Truncation: ``gymnasium.make("rlcourse/GridWorld-v0")`` adds a time
      limit of 100 steps.

    ## Information

    ``reset`` and ``step`` return ``{"label": (column, row)}`` of the
    agent's cell, and ``step`` also ``"prob"``, the probability of the
    transition that happened.

    ## Transition table

    :attr:`P` is Gymnasium's tabular format, ``P[s][a] = [(p, s', r,
    terminated), ...]``, built from the same model as
    :func:`~rlcourse.examples.russell_norvig_4x3`; :meth:`to_mdp` converts
    it with :meth:`TabularMDP.from_gymnasium
    <rlcourse.mdp.TabularMDP.from_gymnasium>`.

    ## Arguments

    ::

        import gymnasium as gym
        import rlcourse.envs  # registers the environment
        gym.make("rlcourse/GridWorld-v0", layout=None, terminals=None,
                 reward=-0.04, noise=0.2, render_mode=None)

    - ``layout``: rows of the grid as strings, **top row first**; ``'.'``
      free, ``'S'`` start, ``'#'`` blocked, any key of ``terminals`` an
      exit.  Default: the 4x3 world above (``"...+", ".#.-", "S..."``).
    - ``terminals``: reward of each exit character.  Default
      ``{"+": 1.0, "-": -1.0}``.
    - ``reward``: living reward of every non-terminal cell.
    - ``noise``: probability of slipping sideways.
    - ``render_mode``: ``"ansi"`` (text) or ``"rgb_array"`` (an image).

    Examples
    --------
    >>> env = GridWorld(noise=0.0)
    >>> obs, info = env.reset(seed=0)
    >>> info["label"]
    (1, 1)
    >>> trial = []
    >>> for action in [0, 0, 1, 1, 1, 1]:   # up, up, right, right, right, then exit
    ...     obs, r, terminated, truncated, info = env.step(action)
    ...     trial.append((info["label"], r, terminated))
    >>> trial[-2:]
    [((4, 3), -0.04, False), ((4, 3), 1.0, True)]
    >>> env = GridWorld(render_mode="ansi")
    >>> _ = env.reset(seed=0)
    >>> print(env.render())
    . . . +
    . # . -
    @ . . .
    <BLANKLINE>
    """

    metadata = {"render_modes": ["ansi", "rgb_array"], "render_fps": 4}

    #: Pixels per cell in ``rgb_array`` renders.
    cell_pixels = 48
    #: RGB colours of ``rgb_array`` renders.
    colors = {
        "free": (236, 236, 236),
        "blocked": (90, 90, 90),
        "good": (95, 175, 95),
        "bad": (205, 85, 85),
        "grid": (160, 160, 160),
        "agent": (40, 90, 200),
    }

    def __init__(
        self,
        layout: Sequence[str] | None = None,
        terminals: Mapping[str, float] | None = None,
        reward: float = -0.04,
        noise: float = 0.2,
        render_mode: str | None = None,
    ) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']} or None; got {render_mode!r}")
        self.layout = tuple(RUSSELL_NORVIG_LAYOUT if layout is None else layout)
        self.terminals = dict(RUSSELL_NORVIG_TERMINALS if terminals is None else terminals)
        self.reward = float(reward)
        self.noise = float(noise)
        self.render_mode = render_mode
        self._model = model = grid_model(self.layout, self.terminals, self.reward, self.noise)

        S = len(model.coords)
        self.observation_space = spaces.Discrete(S)
        self.action_space = spaces.Discrete(len(ACTIONS))
        self.state_labels: tuple[tuple[int, int], ...] = model.coords
        self.coords = model.coords
        self.action_labels: tuple[str, ...] = ACTIONS
        self.initial_state_distrib = model.initial.copy()
        self.P: dict[int, dict[int, list[tuple[float, int, float, bool]]]] = {
            s: {
                a: (
                    [(1.0, s, float(model.r_s[s]), True)]
                    if model.terminal[s]
                    else [(float(p), int(t), float(model.r_s[s]), False) for t, p in enumerate(model.P[s, a]) if p > 0]
                )
                for a in range(len(ACTIONS))
            }
            for s in range(S)
        }
        # What Generator.choice(n, p=p) builds from p on every call, built once: the same draw is then
        # one uniform number and a search (the step costs a third as much; test_gridworld checks the bits).
        self._start_cdf = _cdf(model.initial)
        self._outcome_cdfs = {
            (s, a): _cdf([o[0] for o in outs]) for s, acts in self.P.items() for a, outs in acts.items()
        }
        self.s: int | None = None

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        self.s = _choose(self.np_random, self._start_cdf)
        return self.s, {"label": self.coords[self.s]}

    def step(self, action: int):
        if self.s is None:
            raise RuntimeError("call reset() before step()")
        if not (type(action) is int and 0 <= action < self.action_space.n) and not self.action_space.contains(action):
            raise ValueError(f"action must be an integer in 0..{self.action_space.n - 1}; got {action!r}")
        outcomes = self.P[self.s][int(action)]
        i = _choose(self.np_random, self._outcome_cdfs[self.s, int(action)]) if len(outcomes) > 1 else 0
        p, s_next, reward, terminated = outcomes[i]
        self.s = s_next
        # truncated=False: the time limit is added by gymnasium.make.
        return s_next, reward, terminated, False, {"label": self.coords[s_next], "prob": p}

    def to_mdp(self, gamma: float = 1.0) -> TabularMDP:
        """The MDP of this grid, converted from :attr:`P` by ``TabularMDP.from_gymnasium``.

        For the default layout this is :func:`rlcourse.examples.russell_norvig_4x3`.

        Examples
        --------
        >>> GridWorld().to_mdp()
        TabularMDP(n_states=11, n_actions=4, gamma=1, n_terminal=2)
        """
        return TabularMDP.from_gymnasium(self, gamma)

    # ------------------------------------------------------------------
    # Rendering
    # ------------------------------------------------------------------

    def render(self) -> str | np.ndarray | None:
        if self.render_mode is None:
            gym.logger.warn(
                "You are calling render method without specifying any render mode, "
                'e.g. GridWorld(render_mode="ansi") or gym.make("rlcourse/GridWorld-v0", render_mode="rgb_array")'
            )
            return None
        if self.render_mode == "ansi":
            return self._render_text()
        return self._render_rgb()

    def _cell_chars(self) -> list[list[str]]:
        """Characters of the grid, top row first, with the agent as '@'."""
        model = self._model
        grid = [list(line.replace("S", ".")) for line in self.layout]
        if self.s is not None:
            col, row = self.coords[self.s]
            grid[model.height - row][col - 1] = "@"
        return grid

    def _render_text(self) -> str:
        return "".join(" ".join(line) + "\n" for line in self._cell_chars())

    def _render_rgb(self) -> np.ndarray:
        model, c = self._model, self.cell_pixels
        image = np.empty((model.height * c, model.width * c, 3), dtype=np.uint8)
        image[:] = self.colors["free"]
        for char_row, line in enumerate(self.layout):
            for char_col, char in enumerate(line):
                if char == "#":
                    color = self.colors["blocked"]
                elif char in self.terminals:
                    color = self.colors["good" if self.terminals[char] >= 0 else "bad"]
                else:
                    continue
                image[char_row * c : (char_row + 1) * c, char_col * c : (char_col + 1) * c] = color
        image[::c, :] = self.colors["grid"]
        image[:, ::c] = self.colors["grid"]
        image[-1, :] = self.colors["grid"]
        image[:, -1] = self.colors["grid"]
        if self.s is not None:
            col, row = self.coords[self.s]
            y0, x0 = (model.height - row) * c, (col - 1) * c
            yy, xx = np.mgrid[0:c, 0:c]
            disc = (yy - c / 2 + 0.5) ** 2 + (xx - c / 2 + 0.5) ** 2 <= (0.3 * c) ** 2
            image[y0 : y0 + c, x0 : x0 + c][disc] = self.colors["agent"]
        return image


def _cdf(p: Sequence[float]) -> tuple[float, ...]:
    """The cumulative distribution ``Generator.choice`` computes from ``p``: a cumulative sum, divided by its end."""
    cdf = np.asarray(p, dtype=float).cumsum()
    cdf /= cdf[-1]
    return tuple(cdf.tolist())


def _choose(rng: np.random.Generator, cdf: tuple[float, ...]) -> int:
    """``rng.choice(len(cdf), p=p)`` from ``p``'s cumulative distribution: one uniform, the same index, the same bits."""
    return bisect_right(cdf, rng.random())
