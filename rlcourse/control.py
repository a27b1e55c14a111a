r"""Tabular model-free control: Q-learning and SARSA, one run or many seeds at once.

Both learn the action values ``Q(s, a)`` of a Gymnasium environment with
``Discrete`` observation and action spaces (the package's GridWorld,
Gymnasium's FrozenLake, CliffWalking, Taxi, ...) while acting
epsilon-greedily with respect to them.  They differ in one word of the
target of the update :math:`Q(s, a) \leftarrow Q(s, a) + \alpha\,(\text{target} - Q(s, a))`:

==========  =================================================  =========================================
method      target                                             learns the values of
==========  =================================================  =========================================
Q-learning  :math:`r + \gamma \max_{a'} Q(s', a')`             the greedy policy (off-policy)
SARSA       :math:`r + \gamma Q(s', a')`, :math:`a'` the next  the epsilon-greedy policy it follows
            action actually chosen (epsilon-greedy)            (on-policy)
==========  =================================================  =========================================

In the cost notation of the Righetti lecture Q-learning reads
:math:`\delta_t = g(x_t, u_t) + \alpha \min_u Q(x_{t+1}, u) - Q(x_t, u_t)`,
:math:`Q(x_t, u_t) \leftarrow Q(x_t, u_t) + \gamma\,\delta_t` (``alpha``
the discount, ``gamma`` the step size); with rewards ``R = -g`` it is the
same algorithm with the package's names.

**Terminated versus truncated.**  A step that reaches a terminal state
(``terminated=True``) has the target ``r``: there is no future.  A step cut
by a time limit (``truncated=True``) is *not* terminal: the target keeps
``gamma * Q(s', .)``, otherwise the agent would learn that the states where
time ran out are dead ends.

**Seeding.**  One generator per run, ``rng = np.random.default_rng(seed)``;
the environment is reset with ``seed=int(rng.integers(2**32))`` once, at
the first episode; every random choice of the agent (exploration, ties)
comes from ``rng`` (see :func:`rlcourse.runs.start_run`).  The same seed
reproduces a run bit for bit.

**Many seeds.**  :func:`run_seeds` runs a learner over many seeds and
summarises the learning curves.  For environments with a transition table
``P`` (all of the above) it simulates all copies at once with numpy, which
is much faster than a loop over seeds; see its docstring for what is and is
not identical to the single-run learner.

Step sizes and exploration rates are numbers or schedules
(:mod:`rlcourse.schedules`: constant, exponential or ``1/t`` decay per
episode, ``1/N(s, a)``), and the module docstring of
:mod:`rlcourse.schedules` states the conditions under which Q-learning
converges.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import gymnasium as gym
import numpy as np
from gymnasium.wrappers import OrderEnforcing, PassiveEnvChecker, TimeLimit
from tqdm.auto import tqdm, trange

from rlcourse._checks import check_real, check_snapshots
from rlcourse._results import frozen_result
from rlcourse.policies import epsilon_greedy, greedy_policy
from rlcourse.runs import check_control_args, start_run, tabular_sizes
from rlcourse.schedules import Schedule

__all__ = ["QUANTILE_LEVELS", "LearningResult", "SeedRuns", "q_learning", "run_seeds", "sarsa"]

#: Levels of :attr:`SeedRuns.quantiles`.
QUANTILE_LEVELS = (0.05, 0.25, 0.5, 0.75, 0.95)


@dataclass(frozen=True, eq=False)
class LearningResult:
    """Result of :func:`q_learning` and :func:`sarsa`.

    Attributes
    ----------
    q : ndarray, shape (S, A)
        The learned action values.
    policy : ndarray of int, shape (S,)
        The greedy policy of ``q``, ``rlcourse.dp.greedy_policy(q)`` (exact
        ties go to the lowest action index; states never visited keep all
        values at ``q0`` and get action 0).
    visits : ndarray of int, shape (S, A)
        ``N(s, a)``, the number of updates of each entry.
    episode_returns : ndarray, shape (n_episodes,)
        Sum of the (undiscounted) rewards collected in each episode: the
        *online* return of the behaviour policy, exploration included.
    episode_lengths : ndarray of int, shape (n_episodes,)
        Number of steps of each episode.
    n_steps : int
        Total number of environment steps, ``episode_lengths.sum()``.
    snapshot_episodes : tuple of int
        The ``snapshots`` argument, sorted: numbers of completed episodes.
    q_snapshots : ndarray, shape (len(snapshot_episodes), S, A)
        A copy of ``Q`` after each of those numbers of episodes (after 0:
        the initial table), for learning curves of ``Q`` itself.
    """

    q: np.ndarray
    policy: np.ndarray
    visits: np.ndarray
    episode_returns: np.ndarray
    episode_lengths: np.ndarray
    n_steps: int
    snapshot_episodes: tuple[int, ...] = ()
    q_snapshots: np.ndarray | None = None


def _learning_result(q, n_sa, returns, lengths, snapshots, q_snapshots) -> LearningResult:
    """The :class:`LearningResult` of a single run whose ``Q`` and counts are lists of lists."""
    q = np.array(q, dtype=np.float64)
    return frozen_result(
        LearningResult,
        q=q,
        policy=greedy_policy(q),
        visits=np.array(n_sa, dtype=np.int64),
        episode_returns=returns,
        episode_lengths=lengths,
        n_steps=int(lengths.sum()),
        snapshot_episodes=snapshots,
        q_snapshots=q_snapshots,
    )


def _setup(env, n_episodes, alpha, gamma, epsilon, q0):
    return (*check_control_args(env, n_episodes, alpha, gamma, epsilon), check_real(q0, "q0"))


def q_learning(
    env: gym.Env | str,
    n_episodes: int,
    *,
    alpha: float | str | Schedule,
    gamma: float,
    epsilon: float | str | Schedule,
    seed: int | np.random.Generator,
    q0: float = 0.0,
    snapshots: Sequence[int] = (),
    progress: bool = False,
) -> LearningResult:
    r"""Tabular Q-learning (Watkins 1989) with epsilon-greedy exploration.

    .. math::

        Q(s, a) \leftarrow Q(s, a) + \alpha \big(r + \gamma \max_{a'} Q(s', a') - Q(s, a)\big)

    after every step, with target ``r`` alone when the step terminated the
    episode.  The agent acts epsilon-greedily (see
    :func:`rlcourse.policies.epsilon_greedy`: random action with probability
    ``epsilon``, else the greedy one, exact ties broken uniformly at random
    from the run's generator), but the target uses the greedy value, so the
    learned ``Q`` is that of the greedy policy: Q-learning is *off-policy*.

    Parameters
    ----------
    env : gymnasium.Env or str
        An environment with ``Discrete`` observation and action spaces, or
        its id (``"rlcourse/GridWorld-v0"``, ``"FrozenLake-v1"``,
        ``"CliffWalking-v1"``, ``"Taxi-v4"``, ...).  Time limits come from
        the environment (``gymnasium.make`` adds them as truncation).
    n_episodes : int
        Number of episodes, ``>= 0``.
    alpha : float, str or Schedule
        Step size (learning rate) in ``(0, 1]``: the Tseng lecture's
        ``alpha``, the Righetti lecture's ``gamma``.  A number is a
        constant; ``"1/N"`` is ``1 / N(s, a)``, the schedule of the
        convergence theorem; any :class:`~rlcourse.schedules.Schedule`
        (its visit clock is ``N(s, a)`` including the current update).
    gamma : float
        Discount factor in ``[0, 1]``: the Tseng lecture's ``gamma``, the
        Righetti lecture's ``alpha``.
    epsilon : float, str or Schedule
        Exploration rate in ``[0, 1]``.  A schedule's visit clock is
        ``N(s)``, the number of actions chosen in the state so far.
    seed : int or numpy.random.Generator
        Seeds the run (see the module docstring).
    q0 : float
        Initial value of every entry of ``Q`` (a large ``q0`` is
        "optimism in the face of uncertainty": it drives exploration).
    snapshots : sequence of int
        Numbers of completed episodes after which to keep a copy of ``Q``
        (in ``result.q_snapshots``); 0 means the initial table.
    progress : bool
        Show a progress bar (tqdm) over the episodes.

    Returns
    -------
    LearningResult

    Examples
    --------
    The 4x3 world with a 1/N(s, a) step size; the greedy policy learned is
    optimal (compared up to ties with the one of value iteration):

    >>> from rlcourse.dp import is_greedy, value_iteration
    >>> from rlcourse.envs import GridWorld
    >>> env = GridWorld()
    >>> result = q_learning(env, 3000, alpha="1/N", gamma=0.9, epsilon=0.3, seed=0)
    >>> is_greedy(result.policy, value_iteration(env.to_mdp(gamma=0.9)).q, atol=1e-9)
    True
    >>> result.q.shape, int(result.visits.sum()) == result.n_steps
    ((11, 4), True)
    """
    env, S, A, n_episodes, alpha, gamma, epsilon, q0 = _setup(env, n_episodes, alpha, gamma, epsilon, q0)
    snapshots = check_snapshots(snapshots, n_episodes)
    rng, env_seed = start_run(seed)
    # Q[s][a] and the counts as plain Python lists: for one entry at a time they are
    # faster than numpy arrays.  They become arrays in the result.
    q = [[q0] * A for _ in range(S)]
    q_snapshots = np.empty((len(snapshots), S, A))
    keep = {k: i for i, k in enumerate(snapshots)}  # episodes done -> snapshot slot
    if 0 in keep:
        q_snapshots[keep[0]] = q
    n_sa = [[0] * A for _ in range(S)]  # N(s, a): updates of each entry
    n_s = [0] * S  # N(s): actions chosen in each state
    returns = np.zeros(n_episodes)
    lengths = np.zeros(n_episodes, dtype=np.int64)

    for k in trange(n_episodes, disable=not progress, desc="Q-learning"):
        s, _ = env.reset(seed=env_seed if k == 0 else None)
        s = int(s)
        while True:
            # Act epsilon-greedily with respect to the current Q.
            n_s[s] += 1
            a = epsilon_greedy(q[s], epsilon.value(k, n_s[s]), rng)
            s_next, r, terminated, truncated, _ = env.step(a)
            s_next = int(s_next)

            # Bootstrap on `terminated` only: a terminal state has no future, but a
            # state where the time limit cut the episode (`truncated`) does.
            target = r if terminated else r + gamma * max(q[s_next])
            n_sa[s][a] += 1
            q[s][a] += alpha.value(k, n_sa[s][a]) * (target - q[s][a])

            returns[k] += r
            lengths[k] += 1
            if terminated or truncated:
                break
            s = s_next
        if k + 1 in keep:
            q_snapshots[keep[k + 1]] = q

    return _learning_result(q, n_sa, returns, lengths, snapshots, q_snapshots)


def sarsa(
    env: gym.Env | str,
    n_episodes: int,
    *,
    alpha: float | str | Schedule,
    gamma: float,
    epsilon: float | str | Schedule,
    seed: int | np.random.Generator,
    q0: float = 0.0,
    snapshots: Sequence[int] = (),
    progress: bool = False,
) -> LearningResult:
    r"""Tabular SARSA (Rummery and Niranjan 1994), on-policy TD control.

    .. math::

        Q(s, a) \leftarrow Q(s, a) + \alpha \big(r + \gamma Q(s', a') - Q(s, a)\big)

    where :math:`a'` is the action the epsilon-greedy policy chooses in
    :math:`s'` (and then takes): the quintuple :math:`(s, a, r, s', a')`
    gives the name.  The target follows the behaviour policy, exploration
    included, so SARSA learns the values of the epsilon-greedy policy it
    follows (on-policy).  This is the update of the walker paper's MATLAB
    code, although its text calls it Q-learning.

    Same arguments, seeding, tie-break and result as :func:`q_learning`.
    When the episode terminates, the target is ``r`` and no next action is
    chosen; when it is truncated, ``a'`` is chosen (and counted in
    ``N(s')``) for the target but never taken.

    Examples
    --------
    >>> from rlcourse.envs import GridWorld
    >>> result = sarsa(GridWorld(), 300, alpha=0.1, gamma=1.0, epsilon=0.1, seed=0)
    >>> result.episode_returns.shape, bool(result.episode_returns[-100:].mean() > 0.5)
    ((300,), True)
    """
    env, S, A, n_episodes, alpha, gamma, epsilon, q0 = _setup(env, n_episodes, alpha, gamma, epsilon, q0)
    snapshots = check_snapshots(snapshots, n_episodes)
    rng, env_seed = start_run(seed)
    # Q[s][a] and the counts as plain Python lists: for one entry at a time they are
    # faster than numpy arrays.  They become arrays in the result.
    q = [[q0] * A for _ in range(S)]
    q_snapshots = np.empty((len(snapshots), S, A))
    keep = {k: i for i, k in enumerate(snapshots)}  # episodes done -> snapshot slot
    if 0 in keep:
        q_snapshots[keep[0]] = q
    n_sa = [[0] * A for _ in range(S)]
    n_s = [0] * S
    returns = np.zeros(n_episodes)
    lengths = np.zeros(n_episodes, dtype=np.int64)

    for k in trange(n_episodes, disable=not progress, desc="SARSA"):
        s, _ = env.reset(seed=env_seed if k == 0 else None)
        s = int(s)
        n_s[s] += 1
        a = epsilon_greedy(q[s], epsilon.value(k, n_s[s]), rng)
        while True:
            s_next, r, terminated, truncated, _ = env.step(a)
            s_next = int(s_next)

            # Bootstrap on `terminated` only (see q_learning).  The next action is
            # chosen from the current Q before the update, as in the algorithm.
            if terminated:
                target = r
            else:
                n_s[s_next] += 1
                a_next = epsilon_greedy(q[s_next], epsilon.value(k, n_s[s_next]), rng)
                target = r + gamma * q[s_next][a_next]
            n_sa[s][a] += 1
            q[s][a] += alpha.value(k, n_sa[s][a]) * (target - q[s][a])

            returns[k] += r
            lengths[k] += 1
            if terminated or truncated:
                break
            s, a = s_next, a_next
        if k + 1 in keep:
            q_snapshots[keep[k + 1]] = q

    return _learning_result(q, n_sa, returns, lengths, snapshots, q_snapshots)


# ----------------------------------------------------------------------
# Many seeds
# ----------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class SeedRuns:
    """Result of :func:`run_seeds`: ``N`` independent runs and their learning curves.

    Attributes
    ----------
    seeds : tuple of int
        The seeds, one per run.
    vectorised : bool
        Whether the runs were simulated together (see :func:`run_seeds`).
    q : ndarray, shape (N, S, A)
    policy : ndarray of int, shape (N, S)
        Greedy policy of each run (lowest index on exact ties).
    visits : ndarray of int, shape (N, S, A)
    episode_returns : ndarray, shape (N, n_episodes)
        Online (undiscounted) return of each episode of each run.
    episode_lengths : ndarray of int, shape (N, n_episodes)
    n_steps : ndarray of int, shape (N,)
    mean : ndarray, shape (n_episodes,)
        Mean return over the runs, per episode: the learning curve.
    std : ndarray, shape (n_episodes,)
        Sample standard deviation over the runs (``ddof=1``; zeros for ``N = 1``).
    quantiles : ndarray, shape (len(QUANTILE_LEVELS), n_episodes)
        Quantiles of the return over the runs, at :data:`QUANTILE_LEVELS`
        ``(0.05, 0.25, 0.5, 0.75, 0.95)``.
    snapshot_episodes : tuple of int
    q_snapshots : ndarray, shape (N, len(snapshot_episodes), S, A)
        As in :class:`LearningResult`, for each run.
    """

    seeds: tuple[int, ...]
    vectorised: bool
    q: np.ndarray
    policy: np.ndarray
    visits: np.ndarray
    episode_returns: np.ndarray
    episode_lengths: np.ndarray
    n_steps: np.ndarray
    mean: np.ndarray
    std: np.ndarray
    quantiles: np.ndarray
    snapshot_episodes: tuple[int, ...] = ()
    q_snapshots: np.ndarray | None = None

    @property
    def n_runs(self) -> int:
        """Number of runs ``N``."""
        return len(self.seeds)

    @property
    def sem(self) -> np.ndarray:
        """Standard error of :attr:`mean`, ``std / sqrt(N)``."""
        return self.std / np.sqrt(self.n_runs)

    def quantile(self, level: float) -> np.ndarray:
        """The row of :attr:`quantiles` at ``level`` (one of :data:`QUANTILE_LEVELS`)."""
        if level not in QUANTILE_LEVELS:
            raise ValueError(f"level must be one of {QUANTILE_LEVELS}; got {level!r}")
        return self.quantiles[QUANTILE_LEVELS.index(level)]


_LEARNERS: dict[str, Callable[..., LearningResult]] = {"q_learning": q_learning, "sarsa": sarsa}

#: Wrappers that do not change what ``step`` returns (apart from truncation by TimeLimit).
_TRANSPARENT_WRAPPERS = (TimeLimit, OrderEnforcing, PassiveEnvChecker)


def run_seeds(
    learner: Callable[..., LearningResult] | str,
    env: gym.Env | str | Callable[[], gym.Env],
    seeds: int | Sequence[int],
    n_episodes: int,
    *,
    alpha: float | str | Schedule,
    gamma: float,
    epsilon: float | str | Schedule,
    q0: float = 0.0,
    snapshots: Sequence[int] = (),
    vectorised: bool | None = None,
    progress: bool = False,
) -> SeedRuns:
    """Run :func:`q_learning` or :func:`sarsa` over many seeds; mean and spread of the learning curve.

    Parameters
    ----------
    learner : q_learning, sarsa, "q_learning" or "sarsa"
    env : gymnasium.Env, str or callable
        The environment, its id, or a function that makes it.  One instance
        is used for all runs (each run reseeds it).
    seeds : int or sequence of int
        The seeds, or their number ``N`` for ``range(N)``.
    n_episodes : int
        Episodes per run.
    alpha, gamma, epsilon, q0, snapshots
        As for :func:`q_learning`.
    vectorised : bool or None
        True: simulate all runs together (an error if the environment does
        not allow it); False: call ``learner`` once per seed; None (the
        default): vectorise when possible.
    progress : bool
        Show a progress bar (tqdm) over the seeds or, vectorised, the episodes.

    Returns
    -------
    SeedRuns

    Notes
    -----
    **The vectorised simulation.**  When the unwrapped environment has a
    transition table ``P[s][a] = [(p, s', r, terminated), ...]`` and an
    ``initial_state_distrib`` (Gymnasium's toy-text environments and
    :class:`rlcourse.envs.GridWorld` have both), and only wrappers that do
    not change ``step`` are around it (``TimeLimit``, ``OrderEnforcing``,
    ``PassiveEnvChecker``), the ``N`` runs are simulated at once: ``Q`` has
    shape ``(N, S, A)``, and each step advances every unfinished run by
    one environment step, with the same algorithm as the single-run
    learner: the same epsilon-greedy choice with a uniform random
    tie-break, the same update, next states drawn from the table with
    the inverse-CDF rule of Gymnasium's ``categorical_sample``, new
    episodes started from ``initial_state_distrib``, and the environment's
    time limit (the smallest ``TimeLimit``) applied as *truncation*,
    bootstrapping through it.  Each run ends after its own
    ``n_episodes`` episodes.

    The runs therefore have **the same distribution** as single runs (the
    test suite checks this statistically), but they are **not bit-identical**
    to ``learner(env, seed=s)``, not even for ``N = 1``: the single-run
    learner lets the environment draw its transitions from its own
    generator and draws its actions one at a time, while the vectorised one
    draws everything from one generator,
    ``np.random.default_rng(list(seeds))``, in blocks.  The vectorised
    result is reproducible bit for bit from the same ``seeds``.

    One lockstep step costs about the same for 10 runs as for 100 (it is a
    few dozen numpy calls on arrays of length ``N``), so more seeds are
    nearly free; the simulation lasts as long as the run with the most
    steps.  ``python -m benchmarks.learners`` measures the speed-up.

    With ``vectorised=False`` (or when the environment has no table, or
    has other wrappers, or is Taxi with ``fickle_passenger=True``, whose
    ``step`` departs from its table) run ``i`` is exactly
    ``learner(env, n_episodes, seed=seeds[i], ...)``.

    Examples
    --------
    >>> runs = run_seeds(q_learning, "FrozenLake-v1", 20, 200, alpha=0.1, gamma=0.99,
    ...                  epsilon=0.1)
    >>> runs.episode_returns.shape, runs.mean.shape, runs.vectorised
    ((20, 200), (200,), True)
    >>> looped = run_seeds("q_learning", "FrozenLake-v1", [3, 4], 5, alpha=0.1, gamma=0.99,
    ...                    epsilon=0.1, vectorised=False)
    >>> bool(np.array_equal(looped.q[1], q_learning("FrozenLake-v1", 5, alpha=0.1, gamma=0.99,
    ...                     epsilon=0.1, seed=4).q))
    True
    """
    if isinstance(learner, str):
        if learner not in _LEARNERS:
            raise ValueError(f"learner must be one of {sorted(_LEARNERS)} (or the function); got {learner!r}")
        learner = _LEARNERS[learner]
    if learner not in _LEARNERS.values():
        raise ValueError(f"learner must be rlcourse.control.q_learning or sarsa; got {learner!r}")
    if isinstance(seeds, (int, np.integer)) and not isinstance(seeds, bool):
        if seeds < 1:
            raise ValueError(f"seeds must be a positive number of runs or a sequence of seeds; got {seeds}")
        seeds = range(int(seeds))
    seeds = tuple(int(s) for s in seeds)
    if not seeds or any(s < 0 for s in seeds):
        raise ValueError(f"seeds must be a non-empty sequence of non-negative ints; got {seeds!r}")
    if callable(env) and not isinstance(env, gym.Env):
        env = env()
    env, S, A, n_episodes, alpha_s, gamma, epsilon_s, q0 = _setup(env, n_episodes, alpha, gamma, epsilon, q0)
    snapshots = check_snapshots(snapshots, n_episodes)

    table, reason = _transition_table(env)
    if vectorised is None:
        vectorised = table is not None
    elif vectorised and table is None:
        raise ValueError(f"vectorised=True is not possible: {reason}; use vectorised=False")

    if vectorised:
        q, visits, returns, lengths, q_snapshots = _learn_vectorised(
            learner is sarsa,
            table,
            len(seeds),
            n_episodes,
            alpha_s,
            gamma,
            epsilon_s,
            q0,
            snapshots,
            np.random.default_rng(list(seeds)),
            progress,
        )
    else:
        runs = [
            learner(env, n_episodes, alpha=alpha_s, gamma=gamma, epsilon=epsilon_s, seed=s, q0=q0, snapshots=snapshots)
            for s in tqdm(seeds, disable=not progress, desc=learner.__name__)
        ]
        q = np.stack([r.q for r in runs])
        visits = np.stack([r.visits for r in runs])
        returns = np.stack([r.episode_returns for r in runs])
        lengths = np.stack([r.episode_lengths for r in runs])
        q_snapshots = np.stack([r.q_snapshots for r in runs])

    N = len(seeds)
    std = returns.std(axis=0, ddof=1) if N > 1 else np.zeros(n_episodes)
    quantiles = np.quantile(returns, QUANTILE_LEVELS, axis=0) if n_episodes else np.zeros((len(QUANTILE_LEVELS), 0))
    return frozen_result(
        SeedRuns,
        seeds=seeds,
        vectorised=bool(vectorised),
        q=q,
        policy=np.argmax(q, axis=2),
        visits=visits,
        episode_returns=returns,
        episode_lengths=lengths,
        n_steps=lengths.sum(axis=1),
        mean=returns.mean(axis=0),
        std=std,
        quantiles=quantiles,
        snapshot_episodes=snapshots,
        q_snapshots=q_snapshots,
    )


@dataclass(frozen=True, eq=False)
class _Table:
    """Outcomes of every (s, a), padded to K outcomes, and the start distribution."""

    cum: np.ndarray  # (S, A, K) cumulative probabilities; the last real one and padding are +inf
    next_state: np.ndarray  # (S, A, K) int
    reward: np.ndarray  # (S, A, K)
    terminated: np.ndarray  # (S, A, K) bool
    init_cum: np.ndarray  # (S,) cumulative start distribution, last entry +inf
    time_limit: int | None


def _transition_table(env: gym.Env) -> tuple[_Table | None, str]:
    """The table of a tabular environment for vectorised simulation, or None and the reason."""
    limits = []
    layer = env
    while isinstance(layer, gym.Wrapper):
        if not isinstance(layer, _TRANSPARENT_WRAPPERS):
            return None, f"the wrapper {type(layer).__name__} may change what step() returns"
        if isinstance(layer, TimeLimit):
            limits.append(int(layer._max_episode_steps))  # gymnasium's TimeLimit keeps it here
        layer = layer.env
    base = layer
    S, A = tabular_sizes(env)
    P = getattr(base, "P", None)
    init = getattr(base, "initial_state_distrib", None)
    if P is None or init is None:
        return None, f"{type(base).__name__} has no transition table P and initial_state_distrib"
    if getattr(base, "fickle_passenger", False):
        return None, "Taxi with fickle_passenger=True changes the destination outside its table P"
    init = np.asarray(init, dtype=np.float64)
    if init.shape != (S,) or abs(init.sum() - 1.0) > 1e-8 or (init < 0).any():
        return None, "initial_state_distrib is not a distribution over the states"
    try:
        rows = [[list(P[s][a]) for a in range(A)] for s in range(S)]
    except (KeyError, IndexError, TypeError):
        return None, f"{type(base).__name__}.P is not a table P[s][a] for every state and action"
    K = max(len(outcomes) for row in rows for outcomes in row)
    cum = np.full((S, A, K), np.inf)
    next_state = np.zeros((S, A, K), dtype=np.intp)
    reward = np.zeros((S, A, K))
    terminated = np.zeros((S, A, K), dtype=bool)
    for s in range(S):
        for a in range(A):
            outcomes = rows[s][a]
            if not outcomes:
                return None, f"P[{s}][{a}] is empty"
            c = 0.0
            for j, (p, s_next, r, term) in enumerate(outcomes):
                c += p
                cum[s, a, j] = c
                next_state[s, a, j] = s_next
                reward[s, a, j] = r
                terminated[s, a, j] = term
            cum[s, a, len(outcomes) - 1] = np.inf  # rounding must never skip the last outcome
    init_cum = np.cumsum(init)
    init_cum[-1] = np.inf
    return _Table(cum, next_state, reward, terminated, init_cum, min(limits) if limits else None), ""


def _eps_greedy_many(q_rows: np.ndarray, eps: float | np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Epsilon-greedy actions for M rows of Q at once, exact ties broken uniformly at random.

    One block of uniforms ``u`` of shape (M, A + 1): ``u[:, 0] < eps`` decides to
    explore; the action is then the argmax of ``u[:, 1:]`` over the allowed actions
    (all of them when exploring, the tied greedy ones otherwise), which is uniform
    over the allowed set.
    """
    M, A = q_rows.shape
    u = rng.random((M, A + 1))
    explore = u[:, 0] < eps  # eps: a float, or one value per row
    allowed = (q_rows == q_rows.max(axis=1, keepdims=True)) | explore[:, None]
    return np.argmax(np.where(allowed, u[:, 1:], -1.0), axis=1)


def _schedule_values(schedule: Schedule, episodes: np.ndarray, visits: Callable[[], np.ndarray]):
    """A schedule's values for many runs; a plain float for a constant (cheaper)."""
    if schedule.kind == "constant":
        return schedule.initial
    return schedule.value(episodes, visits() if schedule.uses_visits else 1)


def _learn_vectorised(
    is_sarsa: bool,
    table: _Table,
    N: int,
    n_episodes: int,
    alpha: Schedule,
    gamma: float,
    epsilon: Schedule,
    q0: float,
    snapshots: tuple[int, ...],
    rng: np.random.Generator,
    progress: bool,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """N independent runs of Q-learning or SARSA in lockstep (see run_seeds).

    Tables are indexed flat for speed: row ``i * S + s`` of ``q_rows`` is
    ``Q_i(s, .)`` and entry ``(i * S + s) * A + a`` of ``q_flat`` is ``Q_i(s, a)``.
    """
    S, A, _ = table.cum.shape
    E = n_episodes
    q = np.full((N, S, A), q0)
    n_sa = np.zeros((N, S, A), dtype=np.int64)
    n_s = np.zeros(N * S, dtype=np.int64)  # N_i(s): actions chosen, for visit-count epsilons
    returns = np.zeros((N, E))
    lengths = np.zeros((N, E), dtype=np.int64)
    q_snapshots = np.empty((N, len(snapshots), S, A))
    slot = np.full(E + 1, -1)  # episodes done -> snapshot slot, or -1
    slot[list(snapshots)] = np.arange(len(snapshots))
    if 0 in snapshots:
        q_snapshots[:, slot[0]] = q
    if E == 0:
        return q, n_sa, returns, lengths, q_snapshots
    q_rows, q_flat, n_flat = q.reshape(N * S, A), q.reshape(-1), n_sa.reshape(-1)
    returns_flat, lengths_flat = returns.reshape(-1), lengths.reshape(-1)

    def start_states(m: int) -> np.ndarray:
        return np.searchsorted(table.init_cum, rng.random(m), side="right")

    def choose(rows: np.ndarray, episodes: np.ndarray, counted: np.ndarray | None = None) -> np.ndarray:
        """Epsilon-greedy actions in the states ``rows`` (= run * S + state)."""

        def visits():
            n_s[rows if counted is None else rows[counted]] += 1
            return np.maximum(n_s[rows], 1)  # rows not counted (SARSA at a terminal step) are unused

        eps = _schedule_values(epsilon, episodes, visits)
        return _eps_greedy_many(q_rows[rows], eps, rng)

    episode = np.zeros(N, dtype=np.int64)  # current episode of each run
    t = np.zeros(N, dtype=np.int64)  # steps taken in the current episode
    state = start_states(N)
    action = np.zeros(N, dtype=np.intp)
    live = np.arange(N)  # runs that still have episodes to play
    if is_sarsa:
        action[:] = choose(live * S + state, episode)
    limit = table.time_limit
    bar = tqdm(total=N * E, disable=not progress, desc=("SARSA" if is_sarsa else "Q-learning") + f" x {N}")
    while live.size:
        s, k = state[live], episode[live]
        base = live * S
        a = action[live] if is_sarsa else choose(base + s, k)
        # One environment step for every live run, drawn from the table.
        j = (table.cum[s, a] <= rng.random(live.size)[:, None]).sum(axis=1)
        s_next = table.next_state[s, a, j]
        r = table.reward[s, a, j]
        terminated = table.terminated[s, a, j]
        t[live] += 1
        truncated = ~terminated & (t[live] >= limit) if limit is not None else np.zeros(live.size, dtype=bool)

        # Bootstrap on `terminated` only, never on `truncated`.
        next_rows = base + s_next
        if is_sarsa:
            # a' is chosen (and counted) only when the episode goes on, as in sarsa().
            a_next = choose(next_rows, k, counted=~terminated)
            future = q_flat[next_rows * A + a_next]
        else:
            future = q_rows[next_rows].max(axis=1)
        target = r + gamma * np.where(terminated, 0.0, future)
        entry = (base + s) * A + a
        n_flat[entry] += 1
        step = _schedule_values(alpha, k, lambda: n_flat[entry])  # noqa: B023 (called right here)
        current = q_flat[entry]
        q_flat[entry] = current + step * (target - current)

        cell = live * E + k
        returns_flat[cell] += r
        lengths_flat[cell] += 1
        state[live] = s_next
        if is_sarsa:
            action[live] = a_next

        done = terminated | truncated
        if done.any():
            ended = live[done]
            episode[ended] += 1
            t[ended] = 0
            j = slot[episode[ended]]
            if (j >= 0).any():
                q_snapshots[ended[j >= 0], j[j >= 0]] = q[ended[j >= 0]]
            bar.update(ended.size)
            live = live[episode[live] < E]
            restart = ended[episode[ended] < E]
            state[restart] = start_states(restart.size)
            if is_sarsa and restart.size:
                action[restart] = choose(restart * S + state[restart], episode[restart])
    bar.close()
    return q, n_sa, returns, lengths, q_snapshots
