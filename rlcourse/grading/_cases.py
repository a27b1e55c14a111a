"""Test cases as data, and the factories that build their inputs (numpy and the standard library only).

A case names the keyword arguments of the student's function: each is a
literal (a number, a list) or a :class:`Make`, the name of a factory in
:data:`FACTORIES` and its keyword arguments (``make("russell_norvig_4x3",
gamma=0.9)``), so that the same inputs can be rebuilt in the student's
kernel and in the grader's process.

Both sides import this module: the question bank
(:mod:`rlcourse.grading.questions`) and the harness that runs in the graded
kernel (:mod:`rlcourse.grading._harness`).  It imports nothing of the
package at import time: the factories that need an MDP, an environment or
a data set import it when they are called.  The grader's kernel launcher
loads a private copy of this file before any student code runs (see
:mod:`rlcourse.grading._kernel`).
"""

from __future__ import annotations

import functools
import json
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

__all__ = [
    "COVERAGE_WEIGHTS",
    "FACTORIES",
    "Case",
    "Make",
    "args_from_json",
    "build_args",
    "check_jsonable",
    "make",
    "make_parts",
    "pick_part",
]


# ----------------------------------------------------------------------
# Inputs: literals and factories
# ----------------------------------------------------------------------


@dataclass(frozen=True)
class Make:
    """An input built by calling a named factory, e.g. ``Make("two_state", {"gamma": 0.5})``.

    Only the name and JSON-able keyword arguments are stored, so the input
    can be rebuilt identically in another process.  Write it with
    :func:`make`.
    """

    factory: str
    kwargs: Mapping[str, Any] = field(default_factory=dict)

    def __repr__(self) -> str:
        args = ", ".join(f"{k}={v!r}" for k, v in self.kwargs.items())
        return f"make({self.factory!r}{', ' if args else ''}{args})"


def make(factory: str, **kwargs: Any) -> Make:
    """An input built by ``FACTORIES[factory](**kwargs)`` wherever the case runs.

    Examples
    --------
    >>> spec = make("russell_norvig_4x3", gamma=0.9)
    >>> spec
    make('russell_norvig_4x3', gamma=0.9)
    >>> build_args({"mdp": spec})["mdp"]
    TabularMDP(n_states=11, n_actions=4, gamma=0.9, n_terminal=2)
    >>> make("nope")
    Traceback (most recent call last):
    ...
    ValueError: unknown factory 'nope'; known: ...gridworld, ...
    """
    if factory not in FACTORIES:
        raise ValueError(f"unknown factory {factory!r}; known: {', '.join(sorted(FACTORIES))}")
    check_jsonable(kwargs, f"make({factory!r}, ...)")
    return Make(factory, dict(kwargs))


def pick_part(parts: Mapping[str, Any], part: str) -> Any:
    """``parts[part]``: what a factory with a ``part=`` argument returns, or an error naming the parts it has.

    >>> pick_part({"x": 1, "y": 2}, "z")
    Traceback (most recent call last):
    ...
    ValueError: part must be one of ['x', 'y']; got 'z'
    """
    if part not in parts:
        raise ValueError(f"part must be one of {sorted(parts)}; got {part!r}")
    return parts[part]


def make_parts(factory: str, parts: tuple[str, ...], **kwargs: Any) -> dict[str, Make]:
    """``{part: make(factory, part=part, **kwargs)}`` for each of ``parts``: the inputs of a case that one factory builds.

    Examples
    --------
    >>> make_parts("random_values", ("a", "b"), S=2)
    {'a': make('random_values', part='a', S=2), 'b': make('random_values', part='b', S=2)}
    """
    return {part: make(factory, part=part, **kwargs) for part in parts}


def two_state(**kwargs: Any):
    """:func:`rlcourse.examples.two_state`."""
    from rlcourse.examples import two_state as build

    return build(**kwargs)


def russell_norvig_4x3(**kwargs: Any):
    """:func:`rlcourse.examples.russell_norvig_4x3`."""
    from rlcourse.examples import russell_norvig_4x3 as build

    return build(**kwargs)


def random_mdp(**kwargs: Any):
    """:func:`rlcourse.examples.random_mdp`."""
    from rlcourse.examples import random_mdp as build

    return build(**kwargs)


def random_values(S: int, seed: int, scale: float = 1.0) -> np.ndarray:
    """Standard normal values of ``S`` states, times ``scale``."""
    return scale * np.random.default_rng(seed).standard_normal(S)


def random_policy(S: int, A: int, seed: int) -> np.ndarray:
    """A deterministic policy drawn uniformly: one action index per state."""
    return np.random.default_rng(seed).integers(A, size=S)


def random_table(S: int, A: int, seed: int, scale: float = 1.0) -> np.ndarray:
    """An (S, A) table of standard normal values, times ``scale``."""
    return scale * np.random.default_rng(seed).standard_normal((S, A))


def gridworld(layout: list[str] | None = None, noise: float = 0.2, reward: float = -0.04, time_limit: int = 100):
    """A :class:`rlcourse.envs.GridWorld` with a time limit (truncation after ``time_limit`` steps)."""
    from gymnasium.wrappers import TimeLimit

    from rlcourse.envs import GridWorld

    return TimeLimit(GridWorld(layout=layout, noise=noise, reward=reward), max_episode_steps=int(time_limit))


def optimal_policy(
    layout: list[str] | None = None, noise: float = 0.2, reward: float = -0.04, gamma: float = 1.0
) -> np.ndarray:
    """An optimal deterministic policy of that grid world (policy iteration)."""
    from rlcourse import dp
    from rlcourse.envs import GridWorld

    return np.array(dp.policy_iteration(GridWorld(layout=layout, noise=noise, reward=reward).to_mdp(gamma)).policy)


#: The sparse weights behind the "coverage" data: 5 of the lecture's 10 terms.
COVERAGE_WEIGHTS = (0.5, 0.0, -1.0, 0.0, 0.8, 0.0, 0.0, 0.6, 0.0, -0.4)


def regression(part: str, kind: str, n: int, seed: int, noise: float = 0.1, degree: int = 3) -> np.ndarray:
    """One part (``"X"``, ``"y"``, or the sample points ``"x"``, ``"x2"``) of a regression data set.

    ``kind="coverage"``: ``n`` points uniform in ``[-1, 1]^2``, the
    lecture's 10-term cubic basis, targets ``X @ COVERAGE_WEIGHTS`` plus
    noise.  ``kind="polynomial"``: ``n`` sorted points uniform in
    ``[0, 1]``, features ``1, x, ..., x^degree``, targets ``sin(2 pi x)``
    plus noise.  The parts of one ``(kind, n, seed, noise, degree)`` belong
    together.
    """
    from rlcourse.regression import coverage_features, polynomial_features

    rng = np.random.default_rng(seed)
    if kind == "coverage":
        x, x2 = rng.uniform(-1.0, 1.0, n), rng.uniform(-1.0, 1.0, n)
        X = coverage_features(x, x2)
        y = X @ np.array(COVERAGE_WEIGHTS) + noise * rng.standard_normal(n)
    elif kind == "polynomial":
        x = np.sort(rng.uniform(0.0, 1.0, n))
        x2 = np.zeros(n)
        X = polynomial_features(x, degree)
        y = np.sin(2 * np.pi * x) + noise * rng.standard_normal(n)
    else:
        raise ValueError(f"kind must be 'coverage' or 'polynomial'; got {kind!r}")
    parts = {"X": X, "y": y, "x": x, "x2": x2}
    return pick_part(parts, part)


@functools.cache
def path_to_base_change(start: int) -> tuple[tuple[int, ...], int]:
    """Shortest action sequence (text rules, only legal poses) from walker pose ``start`` to a base change.

    Returns the actions and the pose after the base change.
    """
    from rlcourse.walker_study import walker_tables

    tab = walker_tables("text", "eq13_first_time")
    moves = tab.attempt.reshape(-1, 9)
    parent = {start: (None, None)}
    frontier = [start]
    while frontier:
        nxt = []
        for pose in frontier:
            for a in range(9):
                target = int(moves[pose, a])
                if tab.illegal[target] or target in parent:
                    continue
                parent[target] = (pose, a)
                if tab.new_base[target]:
                    actions = []
                    node = target
                    while parent[node][0] is not None:
                        node, a_in = parent[node]
                        actions.append(a_in)
                    return tuple(reversed(actions)), int(tab.mirror[target])
                nxt.append(target)
        frontier = nxt
    raise ValueError("no base change reachable")  # pragma: no cover


def walker_actions(
    kind: str, steps: int = 0, pattern: list[int] | None = None, seed: int = 0, changes: int = 1
) -> np.ndarray:
    """An action sequence for :class:`~rlcourse.envs.walker.SimpleWalker`.

    ``kind="repeat"``: ``pattern`` repeated for ``steps`` actions;
    ``kind="random"``: ``steps`` uniform actions from ``seed``;
    ``kind="walk"``: the shortest walk (text rules) through ``changes`` base
    changes from the start pose, then ``pattern`` repeated for ``steps``
    more actions.
    """
    from rlcourse.envs.walker import START_ANGLES
    from rlcourse.walker_study import WalkerTables

    def repeated(n: int) -> list[int]:
        if n <= 0:
            return []
        if not pattern:
            raise ValueError("a pattern of actions is needed")
        return (list(pattern) * (n // len(pattern) + 1))[:n]

    if kind == "repeat":
        return np.array(repeated(int(steps)), dtype=np.int64)
    if kind == "random":
        return np.random.default_rng(seed).integers(9, size=int(steps))
    if kind == "walk":
        actions: list[int] = []
        pose = WalkerTables.index(*START_ANGLES)
        for _ in range(int(changes)):
            path, pose = path_to_base_change(pose)
            actions += path
        return np.array(actions + repeated(int(steps)), dtype=np.int64)
    raise ValueError(f"kind must be 'repeat', 'random' or 'walk'; got {kind!r}")


#: Input factories by name.  They import the package lazily, so that this
#: module (and the harness) needs numpy only until a case is built.
FACTORIES: dict[str, Callable[..., Any]] = {
    "two_state": two_state,
    "russell_norvig_4x3": russell_norvig_4x3,
    "random_mdp": random_mdp,
    "random_values": random_values,
    "random_policy": random_policy,
    "random_table": random_table,
    "gridworld": gridworld,
    "optimal_policy": optimal_policy,
    "regression": regression,
    "walker_actions": walker_actions,
}


def build_args(args: Mapping[str, Any]) -> dict[str, Any]:
    """Build the call arguments of a case: factories are called, lists become arrays.

    Examples
    --------
    >>> built = build_args({"v": [0.0, 10.0], "tol": 1e-6})
    >>> built["v"].tolist(), built["tol"]
    ([0.0, 10.0], 1e-06)
    """
    out: dict[str, Any] = {}
    for name, spec in args.items():
        if isinstance(spec, Make):
            out[name] = FACTORIES[spec.factory](**spec.kwargs)
        elif isinstance(spec, (list, tuple)):
            out[name] = np.array(spec)
        else:
            out[name] = spec
    return out


def args_from_json(args: Mapping[str, Any]) -> dict[str, Any]:
    """The arguments of a case from their JSON form (:meth:`Case.to_json`): factories become :class:`Make`."""
    return {
        k: Make(v["__make__"], dict(v["kwargs"])) if isinstance(v, Mapping) and "__make__" in v else v
        for k, v in args.items()
    }


def check_jsonable(value: Any, where: str) -> None:
    """Raise ValueError (naming ``where``) unless ``value`` is plain JSON data."""
    try:
        json.dumps(value, allow_nan=False)
    except (TypeError, ValueError) as err:
        raise ValueError(f"{where}: arguments must be plain numbers, strings and lists ({err})") from None


# ----------------------------------------------------------------------
# Cases
# ----------------------------------------------------------------------


@dataclass(frozen=True)
class Case:
    """One test case of a question.

    Parameters
    ----------
    name : str
        What the case is, as the student sees it ("4x3 world, gamma = 0.9").
    args : mapping
        Keyword arguments of the student's function: literals or :class:`Make`.
        Empty for questions whose answer is a value.
    points : float
        Points for passing the case (all or nothing).
    hidden : bool
        Hidden cases come from the source notebook only.
    options : mapping
        Passed to the question's comparison (for example ``{"atol": 1e-6}``
        where the solver's guarantee does not give a tolerance, or
        ``{"answer": "b"}``, the answer of a multiple-choice question, which
        only a hidden case of the source notebook holds).
    seeds : tuple of int, optional
        For stochastic answers: the function is called once per seed, with
        the seed as its ``Question.seed_arg`` argument, and the comparison
        receives the list of answers.
    """

    name: str
    args: Mapping[str, Any] = field(default_factory=dict)
    points: float = 1.0
    hidden: bool = False
    options: Mapping[str, Any] = field(default_factory=dict)
    seeds: tuple[int, ...] | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise ValueError(f"a case needs a non-empty name; got {self.name!r}")
        if not isinstance(self.points, (int, float)) or isinstance(self.points, bool) or self.points < 0:
            raise ValueError(f"case {self.name!r}: points must be a number >= 0; got {self.points!r}")
        for key, spec in self.args.items():
            if not isinstance(spec, Make):
                check_jsonable(spec, f"case {self.name!r}, argument {key!r}")
        check_jsonable(dict(self.options), f"case {self.name!r}, options")
        if self.seeds is not None:
            object.__setattr__(self, "seeds", tuple(int(s) for s in self.seeds))
            if not self.seeds:
                raise ValueError(f"case {self.name!r}: seeds must not be empty")

    def call_json(self) -> dict[str, Any]:
        """What the harness needs to call the function: the arguments and the seeds (no name, points or options).

        The options stay with the grader: they may hold what a hidden case
        expects (a multiple-choice answer), which never goes into the
        graded kernel.
        """
        full = self.to_json()
        return {"args": full["args"], "seeds": full["seeds"]}

    def to_json(self) -> dict[str, Any]:
        """A JSON-able description that :meth:`from_json` turns back into the case."""
        args = {
            k: {"__make__": v.factory, "kwargs": dict(v.kwargs)} if isinstance(v, Make) else v
            for k, v in self.args.items()
        }
        return {
            "name": self.name,
            "args": args,
            "points": self.points,
            "hidden": self.hidden,
            "options": dict(self.options),
            "seeds": list(self.seeds) if self.seeds is not None else None,
        }

    @classmethod
    def from_json(cls, data: Mapping[str, Any]) -> Case:
        """The case that :meth:`to_json` described."""
        args = args_from_json(data["args"])
        seeds = data.get("seeds")
        return cls(
            name=data["name"],
            args=args,
            points=data["points"],
            hidden=bool(data.get("hidden", False)),
            options=dict(data.get("options", {})),
            seeds=tuple(seeds) if seeds is not None else None,
        )
