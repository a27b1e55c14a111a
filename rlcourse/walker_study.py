r"""The paper's learner for the simple walker, and its convergence study, vectorised.

The paper (*Learning robot control*, section 4.5) trains the walker of
:class:`~rlcourse.envs.walker.SimpleWalker` with a tabular learner over its
5 observed states and 9 actions, and studies how the total reward per
episode converges for four discount factors and four learning rates, 20
trials each, 600 episodes of 500 steps.

===================================  ================================================
piece                                what it is
===================================  ================================================
:class:`WalkerConfig`                environment variant + the learner's hyper-parameters
:func:`learn_walker`                 the learner, one run, a plain loop over the env
:func:`walker_tables`                the walker's outcomes precomputed on the degree grid
:func:`learn_walker_lanes`           many runs at once as array lanes (same results)
:func:`convergence_study`            the paper's two sweeps, all trials at once
:func:`convergence_studies`          several variants' studies in one batch
:func:`greedy_walk`                  a learned walker walking greedily (race, animation)
===================================  ================================================

The learner (the paper's appendix A.2)
--------------------------------------
``Q`` starts at zero; in every episode the walker is reset to its start
pose and takes ``steps = 500`` actions; the exploration rate starts at
``epsilon = 0.001`` and is multiplied by ``0.99`` after every episode.
An action is chosen epsilon-greedily: with probability ``epsilon`` a
random action, otherwise ``argmax_a Q(s, a)`` with ties broken by the
**first** index (MATLAB's ``max``; with ``Q = 0`` the walker therefore
starts with action 0, ``(-1, -1)``, and explores only when errors make
that action look worse than the untried ones).  Two updates:

* ``update="q_learning"`` (the text, algorithm 1):
  :math:`Q(s,a) \mathrel{+}= \alpha\,[r + \gamma \max_{a'} Q(s', a') - Q(s, a)]`,
  and the next action is chosen afterwards from the updated table;
* ``update="sarsa"`` (the code): the next action :math:`a'` is chosen
  epsilon-greedily *first*, and the update bootstraps on it,
  :math:`Q(s,a) \mathrel{+}= \alpha\,[r + \gamma Q(s', a') - Q(s, a)]`.

The random action is uniform over all 9 actions (``random_actions="all"``)
or, as the code's ``randint(1,1,length(env.s))+1`` does, over the first 5
(``"first5"``: the number of *states*, so the actions with
:math:`\Delta\theta_1 = +1` and ``(0, +1)`` are never explored at random).
Episodes never end before their 500 steps (the walker has no terminal
state): the last update of an episode bootstraps on ``Q(s', a')`` as every
other one (a time limit is a truncation, not a termination).

Randomness, the same in both implementations: one
``numpy.random.Generator`` per run, ``np.random.default_rng(seed)``; at the
start of every episode it draws ``steps + 1`` uniform numbers and then
``steps + 1`` random action indices; the ``k``-th action choice of the
episode is random if the ``k``-th uniform is at most ``epsilon`` (MATLAB:
``rand() > epsilon`` is greedy) and then takes the ``k``-th random index.
:func:`learn_walker` and lane ``i`` of :func:`learn_walker_lanes` with the
same seed therefore give bit-identical results (a test checks it).

Notation: ``gamma`` is the discount and ``alpha`` the step size, as in the
Tseng lecture and the paper; the Righetti lecture writes the discount as
``alpha`` and the step size as ``gamma``, and minimises the cost
:math:`g = -r`.
"""

from __future__ import annotations

import dataclasses
import functools
import numbers
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from rlcourse._checks import check_choice, check_count, check_real
from rlcourse._fast import compiled
from rlcourse._results import progress_bar
from rlcourse.envs.walker import (
    ACTIONS,
    EXACT,
    REWARDS,
    RULES,
    START_ANGLES,
    START_BASE_X,
    STATES,
    SimpleWalker,
    can_change_base,
    forward_kinematics,
    is_illegal,
    new_base_reward,
    shaping_reward,
)

__all__ = [
    "CODE",
    "TEXT",
    "StudyResult",
    "WalkerConfig",
    "WalkerLanes",
    "WalkerRun",
    "WalkerTables",
    "WalkerWalk",
    "convergence_studies",
    "convergence_study",
    "greedy_walk",
    "learn_walker",
    "learn_walker_lanes",
    "walker_tables",
]

N_STATES, N_ACTIONS = len(STATES), len(ACTIONS)
_N_POSES = 360 * 360
_ERROR, _NEWBASE = STATES.index("error"), STATES.index("newbase")


# ----------------------------------------------------------------------
# Helpers
# ----------------------------------------------------------------------


def _episodes(n: int, progress: bool, desc: str):
    return progress_bar(range(n), progress, desc, unit="episode", leave=False)


# ----------------------------------------------------------------------
# Configuration and results
# ----------------------------------------------------------------------


@dataclass(frozen=True)
class WalkerConfig:
    """The walker's variant and the hyper-parameters of the paper's learner.

    The defaults are the paper's **text**; :data:`CODE` (or
    ``WalkerConfig.code()``) is its MATLAB code.  Change a field with
    ``dataclasses.replace(config, alpha=0.1)``.

    Examples
    --------
    >>> WalkerConfig().update, WalkerConfig.code().update
    ('q_learning', 'sarsa')
    >>> WalkerConfig.code(gamma=0.5).gamma
    0.5
    """

    #: Reward variant of :class:`~rlcourse.envs.walker.SimpleWalker`: ``"eq12"``, ``"eq13"``,
    #: ``"eq13_first_time"`` (the text's final reward) or ``"matlab"`` (the code's).
    reward: str = "eq13_first_time"
    #: Rule set of the walker: ``"text"`` (illegal moves refused) or ``"code"`` (kept).
    rules: str = "text"
    #: ``"q_learning"`` (algorithm 1 of the text) or ``"sarsa"`` (the code's update).
    update: str = "q_learning"
    #: Random actions among ``"all"`` 9 actions, or the ``"first5"`` as the code draws them.
    random_actions: str = "all"
    #: Step size (learning rate) :math:`\alpha \in (0, 1]`; the paper's best is 0.25.
    alpha: float = 0.25
    #: Discount factor :math:`\gamma \in [0, 1]`; the paper's best is 0.99.
    gamma: float = 0.99
    #: Number of episodes (the paper's study: 600).
    episodes: int = 600
    #: Steps per episode (the paper: 500).
    steps: int = 500
    #: Exploration rate of the first episode (the paper: 0.001).
    epsilon: float = 0.001
    #: Factor applied to ``epsilon`` after every episode (the paper: 0.99).
    epsilon_decay: float = 0.99

    def __post_init__(self) -> None:
        check_choice(self.reward, REWARDS, "reward")
        check_choice(self.rules, RULES, "rules")
        check_choice(self.update, ("q_learning", "sarsa"), "update")
        check_choice(self.random_actions, ("all", "first5"), "random_actions")
        check_real(self.alpha, "alpha", 0.0, 1.0, low_open=True)
        check_real(self.gamma, "gamma", 0.0, 1.0)
        check_count(self.episodes, "episodes")
        check_count(self.steps, "steps")
        check_real(self.epsilon, "epsilon", 0.0, 1.0)
        check_real(self.epsilon_decay, "epsilon_decay", 0.0, 1.0)

    @classmethod
    def text(cls, **changes: Any) -> WalkerConfig:
        """The paper's text: equation (13) with the first-time fix, refused illegal moves, Q-learning."""
        return cls(**changes)

    @classmethod
    def code(cls, **changes: Any) -> WalkerConfig:
        """The paper's MATLAB code: its reward and rules, SARSA, random actions among the first 5."""
        return cls(**{"reward": "matlab", "rules": "code", "update": "sarsa", "random_actions": "first5", **changes})

    @property
    def n_random(self) -> int:
        """How many actions a random choice draws among (9, or 5 as in the code)."""
        return N_ACTIONS if self.random_actions == "all" else 5


#: The paper's text (the default :class:`WalkerConfig`).
TEXT = WalkerConfig.text()
#: The paper's MATLAB code.
CODE = WalkerConfig.code()


@dataclass(frozen=True)
class WalkerRun:
    """One learning run of :func:`learn_walker`.

    Attributes
    ----------
    q : ndarray, shape (5, 9)
        The final action values.
    totals : ndarray, shape (episodes,)
        Total (undiscounted) reward of each episode.
    distances : ndarray, shape (episodes,)
        How far the hip moved forwards in each episode.
    base_changes : ndarray of int, shape (episodes,)
        Base changes (steps taken) in each episode.
    config : WalkerConfig
    """

    q: np.ndarray
    totals: np.ndarray
    distances: np.ndarray
    base_changes: np.ndarray
    config: WalkerConfig


@dataclass(frozen=True)
class WalkerLanes:
    """Many runs of :func:`learn_walker_lanes`, lane ``i`` being ``learn_walker(configs[i], seed=seeds[i])``.

    Attributes
    ----------
    q : ndarray, shape (L, 5, 9)
    totals, distances : ndarray, shape (L, episodes)
    base_changes : ndarray of int, shape (L, episodes)
    configs : tuple of WalkerConfig
    seeds : tuple of int
    """

    q: np.ndarray
    totals: np.ndarray
    distances: np.ndarray
    base_changes: np.ndarray
    configs: tuple[WalkerConfig, ...]
    seeds: tuple[int, ...]

    def run(self, i: int) -> WalkerRun:
        """Lane ``i`` as a :class:`WalkerRun`."""
        return WalkerRun(self.q[i], self.totals[i], self.distances[i], self.base_changes[i], self.configs[i])


# ----------------------------------------------------------------------
# The learner, one run: a plain loop over the environment
# ----------------------------------------------------------------------


def learn_walker(
    config: WalkerConfig = TEXT, *, seed: int | np.random.Generator | None = None, progress: bool = True
) -> WalkerRun:
    """Train the simple walker with the paper's learner (one run).

    A top-to-bottom loop over :class:`~rlcourse.envs.walker.SimpleWalker`;
    see the module docstring for the learner, the two updates and how the
    random numbers are drawn.

    Parameters
    ----------
    config : WalkerConfig
        Walker variant and hyper-parameters (default: the paper's text).
    seed : int, Generator or None
        Seed of the run's generator (or the generator itself).
    progress : bool
        Show a progress bar over the episodes.

    Returns
    -------
    WalkerRun

    Examples
    --------
    >>> run = learn_walker(WalkerConfig.code(episodes=3), seed=0, progress=False)
    >>> np.round(run.totals).tolist(), run.base_changes.tolist()
    ([14343.0, 16224.0, 16020.0], [4, 5, 5])
    """
    if not isinstance(config, WalkerConfig):
        raise TypeError(f"config must be a WalkerConfig; got {type(config).__name__}")
    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
    env = SimpleWalker(reward=config.reward, rules=config.rules)
    alpha, gamma, steps = config.alpha, config.gamma, config.steps
    q = np.zeros((N_STATES, N_ACTIONS))
    totals = np.zeros(config.episodes)
    distances = np.zeros(config.episodes)
    base_changes = np.zeros(config.episodes, dtype=np.int64)
    epsilon = config.epsilon

    for episode in _episodes(config.episodes, progress, "walker"):
        uniforms = rng.random(steps + 1)  # one per action choice of the episode
        random_actions = rng.integers(config.n_random, size=steps + 1)

        def choose(k: int, s: int) -> int:
            """Action choice number k: random with probability epsilon, else greedy (first index)."""
            return int(random_actions[k]) if uniforms[k] <= epsilon else int(np.argmax(q[s]))

        s, info = env.reset()
        a = choose(0, s)
        total = 0.0
        for k in range(steps):
            s_next, r, _terminated, _truncated, info = env.step(a)  # never terminated: no terminal state
            total += r
            if config.update == "sarsa":
                a_next = choose(k + 1, s_next)  # the code picks the next action first ...
                q[s, a] += alpha * (r + gamma * q[s_next, a_next] - q[s, a])  # ... and bootstraps on it
            else:
                q[s, a] += alpha * (r + gamma * q[s_next].max() - q[s, a])  # algorithm 1: the best next action
                a_next = choose(k + 1, s_next)  # then the next action from the updated table
            s, a = s_next, a_next
        totals[episode] = total
        distances[episode] = info["distance"]
        base_changes[episode] = info["base_changes"]
        epsilon *= config.epsilon_decay
    return WalkerRun(q, totals, distances, base_changes, config)


# ----------------------------------------------------------------------
# Lookup tables over the integer-degree grid
# ----------------------------------------------------------------------


@dataclass(frozen=True)
class WalkerTables:
    """Everything the walker's step needs, for all 360 x 360 integer poses of one variant.

    Pose ``(t1, t2)`` (degrees in ``[0, 360)``) has the index ``p = 360 *
    t1 + t2``, and the pair (pose ``p``, action ``a``) the index ``9 * p +
    a``.  Built by :func:`walker_tables` with the same pure functions the
    environment calls (:func:`~rlcourse.envs.walker.forward_kinematics`,
    :func:`~rlcourse.envs.walker.is_illegal`, ...), so a table lookup gives
    bit for bit what the environment computes.  Only the first-time rule
    depends on the episode's history (the foot's record) and is left to
    the caller.

    Attributes
    ----------
    attempt : ndarray of int32, shape (360 * 360 * 9,)
        ``attempt[9 * p + a]``: the pose the move tries to reach.
    mirror : ndarray of int32, shape (360 * 360,)
        The pose after a base change.
    hip_x, foot_x : ndarray, shape (360 * 360,)
        Hip and foot ``x`` relative to the base.
    illegal, new_base : ndarray of bool, shape (360 * 360,)
        The error test, and the base-change test of a legal pose, under ``rules``.
    shaping : ndarray, shape (360 * 360,)
        :func:`~rlcourse.envs.walker.shaping_reward` of ``reward``.
    step_reward : ndarray, shape (360 * 360,)
        The reward of a move that arrives at the pose: -1 if illegal, the
        new-base reward on a base change, else ``shaping``.
    first_time : ndarray of bool, shape (360 * 360,)
        Whether that reward is subject to the first-time rule (a legal move
        without a base change, under a first-time reward).
    advance : ndarray, shape (360 * 360,)
        How far the base moves when a move arrives at the pose: ``foot_x``
        on a base change, else 0.
    next_pose : ndarray of int32, shape (360 * 360 * 9,)
        The pose after action ``a`` from pose ``p``: the attempted pose, its
        ``mirror`` after a base change, or ``p`` itself when the text's rules
        refuse an illegal move.
    next_state : ndarray of int8, shape (360 * 360 * 9,)
        The observation after action ``a`` from pose ``p``.
    rules, reward : str
    """

    attempt: np.ndarray
    mirror: np.ndarray
    hip_x: np.ndarray
    foot_x: np.ndarray
    illegal: np.ndarray
    new_base: np.ndarray
    shaping: np.ndarray
    step_reward: np.ndarray
    first_time: np.ndarray
    advance: np.ndarray
    next_pose: np.ndarray
    next_state: np.ndarray
    rules: str
    reward: str

    @staticmethod
    def index(theta1: int, theta2: int) -> int:
        """The index of pose ``(theta1, theta2)`` in degrees."""
        return 360 * (int(theta1) % 360) + int(theta2) % 360


@functools.cache
def _grid() -> tuple[np.ndarray, ...]:
    t1, t2 = np.divmod(np.arange(_N_POSES), 360)
    hip, foot = forward_kinematics(t1, t2, degrees=True)
    d1 = np.array([a[0] for a in ACTIONS])
    d2 = np.array([a[1] for a in ACTIONS])
    attempt = (360 * ((t1[:, None] + d1) % 360) + (t2[:, None] + d2) % 360).astype(np.int32).ravel()
    mirror = (360 * ((180 - t1) % 360) + (360 - t2) % 360).astype(np.int32)
    return attempt, mirror, hip, foot


@functools.cache
def _moves(rules: str) -> tuple[np.ndarray, ...]:
    """Pose tests and the (pose, action) transition tables of a rule set."""
    attempt, mirror, hip, foot = _grid()
    illegal = is_illegal(hip, foot, rules=rules)
    new_base = ~illegal & can_change_base(foot, rules=rules)
    if rules == "code":  # the sign of the code's distance to the next base: standing only exactly there
        other = np.where(shaping_reward(foot, reward="matlab") <= EXACT, 0, 1)[attempt]
    else:  # the text: forward / backward / standing as the foot moves in the step
        moved = foot[attempt, 0] - np.repeat(foot[:, 0], N_ACTIONS)
        other = np.where(moved > EXACT, 1, np.where(moved < -EXACT, 2, 0))
    next_state = np.where(illegal[attempt], _ERROR, np.where(new_base[attempt], _NEWBASE, other)).astype(np.int8)
    stay = np.repeat(np.arange(_N_POSES, dtype=np.int32), N_ACTIONS)
    next_pose = np.where(new_base[attempt], mirror[attempt], attempt)
    if rules == "text":  # illegal moves are refused
        next_pose = np.where(illegal[attempt], stay, next_pose)
    return illegal, new_base, next_pose.astype(np.int32), next_state


@functools.cache
def walker_tables(rules: str = "text", reward: str = "eq13_first_time") -> WalkerTables:
    """The walker's pose outcomes on the integer-degree grid (cached).

    Since the walker starts at whole degrees and moves by whole degrees,
    only the 129 600 integer poses ever occur, and every test of the
    paper is a function of the pose relative to the base (the ground is
    flat).  :func:`learn_walker_lanes` steps many walkers at once by
    looking these tables up.

    Examples
    --------
    >>> tab = walker_tables("code", "matlab")
    >>> p = tab.index(69, 222)          # the code's first base-change pose on the way forward
    >>> bool(tab.new_base[p]), round(float(tab.foot_x[p]), 4), int(tab.mirror[p]) == tab.index(111, 138)
    (True, 0.7167, True)
    >>> k = 9 * tab.index(70, 221) + 2   # action (-1, +1) from (70, 221) lands there
    >>> int(tab.next_pose[k]) == tab.index(111, 138), STATES[tab.next_state[k]]
    (True, 'newbase')
    >>> int(walker_tables("text").illegal.sum()), int(walker_tables("code").illegal.sum())
    (121229, 125811)
    """
    rules = check_choice(rules, RULES, "rules")
    reward = check_choice(reward, REWARDS, "reward")
    attempt, mirror, hip, foot = _grid()
    illegal, new_base, next_pose, next_state = _moves(rules)
    hip_x, foot_x = hip[:, 0].copy(), foot[:, 0].copy()
    shaping = shaping_reward(foot, reward=reward)
    step_reward = np.where(illegal, -1.0, np.where(new_base, new_base_reward(reward), shaping))
    first_time = ~illegal & ~new_base & (reward in ("eq13_first_time", "matlab"))
    advance = np.where(new_base, foot_x, 0.0)
    arrays = [
        attempt,
        mirror,
        hip_x,
        foot_x,
        illegal,
        new_base,
        shaping,
        step_reward,
        first_time,
        advance,
        next_pose,
        next_state,
    ]
    for arr in arrays:
        arr.flags.writeable = False
    return WalkerTables(*arrays, rules=rules, reward=reward)


# ----------------------------------------------------------------------
# Many runs at once
# ----------------------------------------------------------------------


def learn_walker_lanes(configs: Sequence[WalkerConfig], seeds: Sequence[int], *, progress: bool = True) -> WalkerLanes:
    """Many runs of :func:`learn_walker` at once, as lanes of numpy arrays.

    Lane ``i`` is ``learn_walker(configs[i], seed=seeds[i])``, bit for bit
    (same random numbers, same floating-point operations).  The configs
    may differ in everything but ``episodes`` and ``steps``: the variant,
    the update, the random actions, ``alpha``, ``gamma`` and the
    exploration schedule can all vary from lane to lane.  Each step of all
    lanes is a few dozen array operations on the tables of
    :func:`walker_tables` (``Q`` is one flat array of ``L * 5 * 9``
    values, the pose of each lane an index into the degree grid), so the
    time per step grows slowly with the number of lanes.  With numba (the
    ``fast`` extra) each episode is one compiled call instead
    (:mod:`rlcourse._numba_walker`, the same floats, 4 times faster on the
    chapter's study); ``RLCOURSE_NUMBA=0`` keeps the numpy lockstep.

    Parameters
    ----------
    configs : sequence of WalkerConfig
        One per lane.
    seeds : sequence of int
        One per lane.
    progress : bool
        Show a progress bar over the episodes.

    Returns
    -------
    WalkerLanes

    Examples
    --------
    >>> cfg = WalkerConfig.code(episodes=3)
    >>> lanes = learn_walker_lanes([cfg, WalkerConfig(episodes=3)], [0, 1], progress=False)
    >>> bool(np.array_equal(lanes.totals[0], learn_walker(cfg, seed=0, progress=False).totals))
    True
    """
    configs = tuple(configs)
    seeds = tuple(seeds)
    if not configs or not all(isinstance(c, WalkerConfig) for c in configs):
        raise TypeError("configs must be a non-empty sequence of WalkerConfig")
    if len(seeds) != len(configs):
        raise ValueError(f"seeds must have one seed per config: {len(configs)} configs, {len(seeds)} seeds")
    for s in seeds:
        if isinstance(s, bool) or not isinstance(s, numbers.Integral) or s < 0:
            raise ValueError(f"seeds must be non-negative integers; got {s!r}")
    episodes, steps = configs[0].episodes, configs[0].steps
    for c in configs:
        if (c.episodes, c.steps) != (episodes, steps):
            raise ValueError(
                "all lanes must have the same episodes and steps; got "
                f"({episodes}, {steps}) and ({c.episodes}, {c.steps})"
            )

    L = len(configs)
    # The tables of every variant in use, stacked: lane i reads pose tables at pose_off[i] + pose
    # and (pose, action) tables at move_off[i] + 9 * pose + action.
    kinds = sorted({(c.rules, c.reward) for c in configs})
    tabs = [walker_tables(*kind) for kind in kinds]
    kind_of = np.array([kinds.index((c.rules, c.reward)) for c in configs])
    pose_off = kind_of * _N_POSES
    move_off = kind_of * (_N_POSES * N_ACTIONS)

    def stack(name: str) -> np.ndarray:
        return np.concatenate([getattr(t, name) for t in tabs])

    step_reward, first_time, advance = stack("step_reward"), stack("first_time"), stack("advance")
    next_pose, next_state = stack("next_pose"), stack("next_state").astype(np.int64)
    attempt, hip_x, foot_x = tabs[0].attempt, tabs[0].hip_x, tabs[0].foot_x
    sarsa = np.array([c.update == "sarsa" for c in configs])
    alpha = np.array([c.alpha for c in configs])
    gamma = np.array([c.gamma for c in configs])
    decay = np.array([c.epsilon_decay for c in configs])
    epsilon = np.array([c.epsilon for c in configs])
    n_random = [c.n_random for c in configs]
    rngs = [np.random.default_rng(int(s)) for s in seeds]

    # Q as one flat array: entry (lane, s, a) at 45 * lane + 9 * s + a; row (lane, s) of q2 at 5 * lane + s.
    q = np.zeros(L * N_STATES * N_ACTIONS)
    q2 = q.reshape(L * N_STATES, N_ACTIONS)
    row0 = N_STATES * np.arange(L)
    start = WalkerTables.index(*START_ANGLES)
    start_hip_x = START_BASE_X + hip_x[start]
    totals = np.zeros((L, episodes))
    distances = np.zeros((L, episodes))
    base_changes = np.zeros((L, episodes), dtype=np.int64)
    uniforms = np.empty((L, steps + 1))  # one row per lane, filled by that lane's generator
    random_actions = np.empty((L, steps + 1), dtype=np.int64)

    tables = (attempt, step_reward, first_time, advance, next_pose, next_state, foot_x)
    offsets = (pose_off, move_off, row0)
    out = (np.empty(L), np.empty(L), np.empty(L, dtype=np.int64), np.empty(L, dtype=np.int64))
    play = _compiled_episode() or _lanes_episode  # the same floats; compiled where numba is installed
    for episode in _episodes(episodes, progress, f"walker x{L}"):
        for i, rng in enumerate(rngs):  # the same draws, in the same order, as learn_walker
            rng.random(out=uniforms[i])
            random_actions[i] = rng.integers(n_random[i], size=steps + 1)
        explore = (uniforms <= epsilon[:, None]).T  # (steps + 1, L): which choices are random
        play(q2, explore, random_actions.T, tables, offsets, sarsa, alpha, gamma, start, START_BASE_X, _NEWBASE, out)
        total, base, pose, changes = out
        totals[:, episode] = total
        distances[:, episode] = (base + hip_x[pose]) - start_hip_x
        base_changes[:, episode] = changes
        epsilon = epsilon * decay
    return WalkerLanes(q.reshape(L, N_STATES, N_ACTIONS), totals, distances, base_changes, configs, seeds)


def _compiled_episode() -> Any:
    """:func:`rlcourse._numba_walker.episode`, or None without numba (the ``fast`` extra) or with ``RLCOURSE_NUMBA=0``."""
    kernels = compiled("_numba_walker")
    return None if kernels is None else kernels.episode


def _lanes_episode(
    q2: np.ndarray,
    explore: np.ndarray,
    random_choice: np.ndarray,
    tables: tuple,
    offsets: tuple,
    sarsa: np.ndarray,
    alpha: np.ndarray,
    gamma: np.ndarray,
    start: int,
    start_base: float,
    newbase: int,
    out: tuple,
) -> None:
    """One episode of every lane of :func:`learn_walker_lanes`, all lanes at once (numpy); ``q2`` is updated.

    ``explore`` and ``random_choice`` (shape ``(steps + 1, L)``) say which choices are random and
    what they are; ``out`` receives each lane's total reward, base, pose and base changes.
    """
    attempt, step_reward, first_time, advance, next_pose, next_state, foot_x = tables
    pose_off, move_off, row0 = offsets
    steps, L = explore.shape[0] - 1, row0.size
    lanes = np.arange(L)
    any_first = bool(first_time.any())
    any_sarsa, any_q = bool(sarsa.any()), bool((~sarsa).any())
    explore_any = explore.any(axis=1).tolist()

    def choose(k: int, row: np.ndarray) -> np.ndarray:
        greedy = q2[row].argmax(axis=1)  # first index on ties, as MATLAB's max
        return np.where(explore[k], random_choice[k], greedy) if explore_any[k] else greedy

    pose = np.full(L, start)
    base = np.full(L, start_base)
    max_foot = base + foot_x[start]
    changes = np.zeros(L, dtype=np.int64)
    total = np.zeros(L)
    row = row0.copy()  # state 0, standing
    a = choose(0, row)
    for k in range(steps):
        # -- the environment step, all lanes at once ---------------
        move = 9 * pose + a
        tried = attempt[move]
        at = pose_off + tried
        r = step_reward[at]
        if any_first:  # the shaping reward only when the foot reaches new ground
            foot_world = base + foot_x[tried]
            counted = first_time[at]
            new_ground = foot_world > max_foot
            r = np.where(counted > new_ground, 0.0, r)  # counted, but not new ground
            max_foot = np.where(counted & new_ground, foot_world, max_foot)
        move += move_off
        s_next = next_state[move]
        pose = next_pose[move]
        base = base + advance[at]
        changes += s_next == newbase
        total += r
        # -- the learner ------------------------------------------
        row_next = row0 + s_next
        values = q2[row_next]  # Q(s', .) of every lane, before the update
        if any_sarsa:
            a_sarsa = values.argmax(axis=1)  # chosen before the update, as the code does
            if explore_any[k + 1]:
                a_sarsa = np.where(explore[k + 1], random_choice[k + 1], a_sarsa)
            target = values[lanes, a_sarsa]
            if any_q:
                target = np.where(sarsa, target, values.max(axis=1))
        else:
            target = values.max(axis=1)
        e = N_ACTIONS * row + a
        q2.reshape(-1)[e] += alpha * (r + gamma * target - q2.reshape(-1)[e])
        if not any_q:
            a = a_sarsa
        elif not any_sarsa:
            a = choose(k + 1, row_next)
        else:
            a = np.where(sarsa, a_sarsa, choose(k + 1, row_next))
        row = row_next
    for buffer, value in zip(out, (total, base, pose, changes)):
        buffer[:] = value


# ----------------------------------------------------------------------
# The paper's convergence study
# ----------------------------------------------------------------------


@dataclass(frozen=True)
class StudyResult:
    """The two sweeps of :func:`convergence_study`.

    Attributes
    ----------
    gammas : tuple of float
        Discount factors of the first sweep (at ``alpha = fixed_alpha``).
    alphas : tuple of float
        Step sizes of the second sweep (at ``gamma = fixed_gamma``).
    fixed_alpha, fixed_gamma : float
    discount_totals : ndarray, shape (len(gammas), trials, episodes)
        Total reward per episode of the first sweep.
    rate_totals : ndarray, shape (len(alphas), trials, episodes)
        Total reward per episode of the second sweep.
    lanes : WalkerLanes
        Every run, one lane per distinct ``(alpha, gamma)`` and trial.
    settings : tuple of (alpha, gamma)
        The distinct settings, in lane order (lane ``j * trials + t`` is
        trial ``t`` of setting ``j``).
    trials : int
    config : WalkerConfig
        The variant and the hyper-parameters other than ``alpha`` and ``gamma``.
    """

    gammas: tuple[float, ...]
    alphas: tuple[float, ...]
    fixed_alpha: float
    fixed_gamma: float
    discount_totals: np.ndarray
    rate_totals: np.ndarray
    lanes: WalkerLanes = field(repr=False)
    settings: tuple[tuple[float, float], ...]
    trials: int
    config: WalkerConfig

    def lane(self, alpha: float, gamma: float, trial: int) -> int:
        """The lane index of a trial of a setting."""
        return self.settings.index((float(alpha), float(gamma))) * self.trials + int(trial)

    def totals(self, alpha: float, gamma: float) -> np.ndarray:
        """Totals of all trials of one setting, shape ``(trials, episodes)``."""
        j = self.settings.index((float(alpha), float(gamma)))
        return self.lanes.totals[j * self.trials : (j + 1) * self.trials]


def convergence_study(
    config: WalkerConfig = CODE,
    *,
    gammas: Sequence[float] = (0.5, 0.7, 0.9, 0.99),
    alphas: Sequence[float] = (0.05, 0.1, 0.25, 0.5),
    fixed_alpha: float = 0.25,
    fixed_gamma: float = 0.99,
    trials: int = 20,
    seed: int = 0,
    progress: bool = True,
) -> StudyResult:
    """The paper's two sweeps: discount factors at a fixed step size, step sizes at a fixed discount.

    Every distinct ``(alpha, gamma)`` of the two sweeps runs ``trials``
    times (the setting of both sweeps, ``(fixed_alpha, fixed_gamma)``, runs
    once and is shared), all in one call of :func:`learn_walker_lanes`.
    Trial ``t`` of every setting uses the same seed (common random numbers,
    so settings differ by their parameters, not by their luck); the seeds
    are ``np.random.SeedSequence(seed).generate_state(trials)``.

    The paper's figure captions do not survive in the text extraction, so
    its four values per sweep are unknown; the defaults are spread around
    its best setting ``gamma = 0.99``, ``alpha = 0.25``.

    Parameters
    ----------
    config : WalkerConfig
        Variant and other hyper-parameters (default: the paper's code).
    gammas, alphas : sequence of float
    fixed_alpha, fixed_gamma : float
    trials : int
    seed : int
    progress : bool

    Returns
    -------
    StudyResult

    Examples
    --------
    >>> study = convergence_study(WalkerConfig.code(episodes=2), gammas=(0.5, 0.99), alphas=(0.25,),
    ...                           trials=2, progress=False)
    >>> study.discount_totals.shape, study.rate_totals.shape, study.settings
    ((2, 2, 2), (1, 2, 2), ((0.25, 0.5), (0.25, 0.99)))
    """
    return convergence_studies(
        [config],
        gammas=gammas,
        alphas=alphas,
        fixed_alpha=fixed_alpha,
        fixed_gamma=fixed_gamma,
        trials=trials,
        seed=seed,
        progress=progress,
    )[0]


def convergence_studies(
    configs: Sequence[WalkerConfig],
    *,
    gammas: Sequence[float] = (0.5, 0.7, 0.9, 0.99),
    alphas: Sequence[float] = (0.05, 0.1, 0.25, 0.5),
    fixed_alpha: float = 0.25,
    fixed_gamma: float = 0.99,
    trials: int = 20,
    seed: int = 0,
    progress: bool = True,
) -> tuple[StudyResult, ...]:
    """:func:`convergence_study` of several variants (e.g. ``[CODE, TEXT]``) in one batch of lanes.

    The variants must share ``episodes`` and ``steps``; each result is the
    one :func:`convergence_study` gives for its config, but all lanes run
    together, which costs little more time than one study.

    Examples
    --------
    >>> code, text = convergence_studies([WalkerConfig.code(episodes=2), WalkerConfig(episodes=2)],
    ...                                  gammas=(0.99,), alphas=(0.25,), trials=2, progress=False)
    >>> code.config.rules, text.config.rules, code.discount_totals.shape
    ('code', 'text', (1, 2, 2))
    """
    configs = tuple(configs)
    if not configs or not all(isinstance(c, WalkerConfig) for c in configs):
        raise TypeError("configs must be a non-empty sequence of WalkerConfig")
    trials = check_count(trials, "trials")
    gammas = tuple(check_real(g, "gammas", 0.0, 1.0) for g in gammas)
    alphas = tuple(check_real(a, "alphas", 0.0, 1.0, low_open=True) for a in alphas)
    if not gammas or not alphas:
        raise ValueError("gammas and alphas must each hold at least one value")
    fixed_alpha = check_real(fixed_alpha, "fixed_alpha", 0.0, 1.0, low_open=True)
    fixed_gamma = check_real(fixed_gamma, "fixed_gamma", 0.0, 1.0)
    settings: list[tuple[float, float]] = []
    for pair in [(fixed_alpha, g) for g in gammas] + [(a, fixed_gamma) for a in alphas]:
        if pair not in settings:
            settings.append(pair)
    trial_seeds = [int(x) for x in np.random.SeedSequence(seed).generate_state(trials)]
    lane_configs = [
        dataclasses.replace(c, alpha=a, gamma=g) for c in configs for a, g in settings for _ in range(trials)
    ]
    lanes = learn_walker_lanes(lane_configs, trial_seeds * (len(settings) * len(configs)), progress=progress)
    per_study = len(settings) * trials
    results = []
    for v, config in enumerate(configs):
        sl = slice(v * per_study, (v + 1) * per_study)
        part = WalkerLanes(
            lanes.q[sl],
            lanes.totals[sl],
            lanes.distances[sl],
            lanes.base_changes[sl],
            lanes.configs[sl],
            lanes.seeds[sl],
        )
        by_setting = part.totals.reshape(len(settings), trials, -1)
        discount = np.stack([by_setting[settings.index((fixed_alpha, g))] for g in gammas])
        rate = np.stack([by_setting[settings.index((a, fixed_gamma))] for a in alphas])
        results.append(
            StudyResult(gammas, alphas, fixed_alpha, fixed_gamma, discount, rate, part, tuple(settings), trials, config)
        )
    return tuple(results)


# ----------------------------------------------------------------------
# A learned walker walking
# ----------------------------------------------------------------------


@dataclass(frozen=True)
class WalkerWalk:
    """One greedy episode of :func:`greedy_walk`.

    Attributes
    ----------
    positions : ndarray, shape (steps + 1, 3, 2)
        World ``(base, hip, foot)`` after the reset and after every step
        (for :func:`~rlcourse.envs.walker.animate`).
    poses : ndarray of int, shape (steps + 1, 2)
        The pose ``(theta1, theta2)`` in degrees after the reset and after every step.
    states, actions : ndarray of int, shape (steps,)
        The observation after each step, and the action of each step.
    rewards : ndarray, shape (steps,)
    distances : ndarray, shape (steps + 1,)
        How far the hip has moved forwards.
    base_changes : ndarray of int, shape (steps + 1,)
    """

    positions: np.ndarray
    poses: np.ndarray
    states: np.ndarray
    actions: np.ndarray
    rewards: np.ndarray
    distances: np.ndarray
    base_changes: np.ndarray

    @property
    def total(self) -> float:
        """The episode's total reward."""
        return float(self.rewards.sum())


def greedy_walk(q: Any, config: WalkerConfig = TEXT, *, steps: int | None = None) -> WalkerWalk:
    """Let a learned walker walk: ``argmax Q`` (first index on ties) from the start pose.

    Parameters
    ----------
    q : array_like, shape (5, 9)
        Action values, e.g. ``learn_walker(...).q``.
    config : WalkerConfig
        The walker variant (``reward``, ``rules``); ``steps`` defaults to
        ``config.steps``.
    steps : int, optional

    Examples
    --------
    >>> walk = greedy_walk(np.zeros((5, 9)), WalkerConfig.code(), steps=3)   # always (-1, -1)
    >>> walk.actions.tolist(), [STATES[s] for s in walk.states]
    ([0, 0, 0], ['forward', 'forward', 'forward'])
    """
    q = np.asarray(q, dtype=np.float64)
    if q.shape != (N_STATES, N_ACTIONS):
        raise ValueError(f"q must have shape ({N_STATES}, {N_ACTIONS}); got {q.shape}")
    if not isinstance(config, WalkerConfig):
        raise TypeError(f"config must be a WalkerConfig; got {type(config).__name__}")
    steps = config.steps if steps is None else check_count(steps, "steps")
    env = SimpleWalker(reward=config.reward, rules=config.rules)
    s, info = env.reset()
    positions = [np.stack([info["base"], info["hip"], info["foot"]])]
    poses = [info["theta"]]
    distances, changes = [info["distance"]], [info["base_changes"]]
    states, actions, rewards = [], [], []
    for _ in range(steps):
        a = int(np.argmax(q[s]))
        s, r, _, _, info = env.step(a)
        states.append(s)
        actions.append(a)
        rewards.append(r)
        positions.append(np.stack([info["base"], info["hip"], info["foot"]]))
        poses.append(info["theta"])
        distances.append(info["distance"])
        changes.append(info["base_changes"])
    return WalkerWalk(
        np.array(positions),
        np.array(poses),
        np.array(states),
        np.array(actions),
        np.array(rewards),
        np.array(distances),
        np.array(changes),
    )
