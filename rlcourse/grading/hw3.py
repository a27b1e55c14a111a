r"""HW3 "reinforcement learning": the graded questions of ``exercises/source/hw3_rl.ipynb``.

The Tseng lecture's HW3 has three problems, weighted 40 / 40 / 20: an RL
problem, a supervised learning problem and an RL proof.

==============================  ==================================================  ==========================================
question                        the student writes                                  compared with
==============================  ==================================================  ==========================================
**P1, an RL problem**
``hw3.td_update``               ``td_update(v, s, r, s_next, terminated, alpha,     :func:`rlcourse.td.td_update`
                                gamma)`` -> ``v``
``hw3.td_prediction``           ``td_prediction(env, policy, n_episodes, alpha,     runs of :func:`rlcourse.td.td0_policy_evaluation`
                                gamma, seed)`` -> ``v``                             (two-sample test over seeds)
``hw3.epsilon_greedy``          ``epsilon_greedy(q_row, epsilon, rng)`` -> ``a``    :func:`rlcourse.policies.epsilon_greedy_probabilities`
                                                                                    (frequencies over 2000 generators)
``hw3.q_update``                ``q_update(q, s, a, r, s_next, terminated, alpha,   :func:`rlcourse.td.td_update` on ``Q(s, a)``
                                gamma)`` -> ``q``                                   with the max of ``Q(s', .)``
``hw3.q_learning``              ``q_learning(env, n_episodes, alpha, gamma,         ``Q*`` (value iteration) or runs of
                                epsilon, seed)`` -> ``q``                           :func:`rlcourse.control.run_seeds`
**P2, supervised learning**
``hw3.coverage_features``       ``coverage_features(x, y)`` -> ``X``                :func:`rlcourse.regression.coverage_features`
``hw3.least_squares``           ``least_squares(X, y)`` -> ``w``                    :func:`rlcourse.regression.least_squares`
``hw3.ridge``                   ``ridge(X, y, lam)`` -> ``w``                       :func:`rlcourse.regression.ridge`
``hw3.soft_threshold``          ``soft_threshold(z, kappa)`` -> array               :func:`rlcourse.regression.soft_threshold`
``hw3.lasso_ista``              ``lasso_ista(X, y, lam, n_iter)`` -> ``w``          :func:`rlcourse.regression.lasso_ista`
                                                                                    (the same iterate, step ``1/L``)
**P3, an RL proof**
``hw3.sweeps``                  ``sweeps_needed(gamma, r_max, epsilon)`` -> int     the contraction bound
``hw3.stopping``                ``stopping_threshold(gamma, tol)`` -> float         ``tol (1 - gamma) / gamma``
``hw3.contraction``             ``answer_contraction``, a letter                    (multiple choice)
(written)                       ``hw3.proof``: the Bellman operator is a            graded by hand, rubric in the notebook
                                contraction
==============================  ==================================================  ==========================================

Stochastic learners.  ``td_prediction`` and ``q_learning`` are called once
per seed of a case (``seed`` is their last argument) and judged on all the
runs together, never on one run and never with exact equality:

* *not converged* (TD(0) after 100 episodes, Q-learning on the noisy 4x3
  world): the student's runs must have the distribution of the package's
  learner, run with :data:`REFERENCE_RUNS` other seeds:
  :func:`~rlcourse.grading.compare.means_agree_over_seeds`, a two-sample
  test of the mean estimate of every state, 5 standard errors wide;
* *converged* (Q-learning with a constant step on a deterministic world,
  where it converges to ``Q*``): ``max_a Q(s, a)`` must be within ``atol``
  of ``V*(s)`` at every non-terminal state in at least ``min_ok`` of the
  runs: :func:`~rlcourse.grading.compare.close_in_enough_seeds`.  The
  package's learner succeeds in 99.8 % and 98.8 % of its runs on the two
  public cases (400 runs each measured), so that a correct learner fails
  "7 of 10" with a probability of about ``1e-8`` and ``4e-6``
  (``tests/test_grading_hw3.py`` measures the rates again).

Known mistakes of the learners are recognised the same way: the answer is
compared with runs of the package's learner made to commit the mistake
(the step size and the discount swapped; a wrapper that makes the episode
end without ``terminated``, so that the learner bootstraps at the exits;
one that turns the time limit into a termination; SARSA in place of
Q-learning; an environment reseeded at every episode), or with the exact
limit of the mistaken learner where it has one.

The hidden cases are in the source notebook, not here; so is the answer of the multiple-choice
question (a hidden case's ``options={"answer": ...}``).
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from rlcourse.grading._cases import COVERAGE_WEIGHTS, Case, make
from rlcourse.grading.compare import (
    Mismatch,
    Verdict,
    action_values_close,
    array_close,
    as_array,
    close_in_enough_seeds,
    describe,
    frequencies_match,
    magnitude,
    means_agree_over_seeds,
    num,
    num_pair,
    seed_arrays,
    values_close,
)
from rlcourse.grading.questions import Mistake, Question, choice_question, register

__all__ = ["COVERAGE_WEIGHTS", "QUESTIONS", "REFERENCE_RUNS", "REFERENCE_SEED"]

#: Runs of the reference learner behind each stochastic case.
REFERENCE_RUNS = 30
#: Their seeds are ``REFERENCE_SEED + i``: never the seeds of a case.
REFERENCE_SEED = 10_000

#: The 4x3 world with no start cell: episodes start in any non-terminal cell.
EVERY_START = ["...+", ".#.-", "...."]


# ----------------------------------------------------------------------
# Helpers
# ----------------------------------------------------------------------


def _join(*verdicts: Verdict) -> Verdict:
    failed = [v.message for v in verdicts if not v.passed]
    return Verdict(not failed, "\n".join(failed))


def _lazy(fn: Callable[[], Any]) -> Callable[[], Any]:
    """A zero-argument function computed on its first call only (reference runs cost time)."""
    return functools.cache(fn)


def _swappable(alpha: float, gamma: float) -> bool:
    """Whether the package's learners accept the step size and the discount swapped."""
    return 0.0 < gamma <= 1.0 and 0.0 <= alpha <= 1.0 and not math.isclose(alpha, gamma)


def _grid(env):
    return env.unwrapped


def _mdp(env, gamma: float, *, terminal: bool = True):
    mdp = _grid(env).to_mdp(gamma)
    if not terminal:
        mdp = dataclasses.replace(mdp, terminal=np.zeros(mdp.n_states, dtype=bool))
    return mdp


def _time_limit(env) -> int | None:
    from gymnasium.wrappers import TimeLimit

    layer = env
    while hasattr(layer, "env"):
        if isinstance(layer, TimeLimit):
            return int(layer._max_episode_steps)
        layer = layer.env
    return None


# Wrappers that make the package's learners commit a classic mistake.  The learners bootstrap
# on `terminated` only; these change what they see.


def _wrapper_classes():
    import gymnasium as gym

    class BootstrapAtExit(gym.Wrapper):
        """The episode still ends at an exit, but as a truncation: the learner bootstraps there."""

        def step(self, action):
            s, r, terminated, truncated, info = self.env.step(action)
            return s, r, False, terminated or truncated, info

    class TruncationAsTermination(gym.Wrapper):
        """The time limit reported as a termination: the learner does not bootstrap there."""

        def step(self, action):
            s, r, terminated, truncated, info = self.env.step(action)
            return s, r, terminated or truncated, False, info

    class ReseedEveryEpisode(gym.Wrapper):
        """Every reset uses the run's first seed again: all episodes of a run are the same."""

        first_seed = None

        def reset(self, *, seed=None, options=None):
            if seed is not None:
                self.first_seed = seed
            return self.env.reset(seed=self.first_seed if seed is None else seed, options=options)

    return {"bootstrap": BootstrapAtExit, "truncation": TruncationAsTermination, "reseed": ReseedEveryEpisode}


def _wrap(env, kind: str | None):
    return env if kind is None else _wrapper_classes()[kind](env)


def _reference_seeds() -> list[int]:
    return [REFERENCE_SEED + i for i in range(REFERENCE_RUNS)]


# ----------------------------------------------------------------------
# P1 Q1: the TD(0) update
# ----------------------------------------------------------------------

#: The utilities of the lecture's TD example (the slide's table), in the package's state order.
LECTURE_U = [0.29, 0.25, 0.34, 0.12, 0.39, 0.48, -1.0, 0.51, 0.64, 0.80, 1.0]


def _td_expected(
    v, s, r, s_next, terminated, alpha, gamma, *, swap=False, bootstrap=False, wrong_state=False, sign=1.0
) -> dict[str, Any] | None:
    from rlcourse.td import td_update

    v = np.array(v, dtype=float)
    s, s_next = int(s), int(s_next)
    if swap:
        if not _swappable(alpha, gamma):
            return None
        alpha, gamma = gamma, alpha
    if bootstrap and not terminated:
        return None
    next_value = v[s_next] if (bootstrap or not terminated) else 0.0
    out = v.copy()
    where = s_next if wrong_state else s
    if sign > 0:
        out[where] = td_update(v[where], r, next_value, alpha, gamma)
    else:  # the TD error with the wrong sign
        out[where] = v[where] - alpha * (r + gamma * next_value - v[where])
    return {"v": out}


def _td_update_compare(args: Mapping[str, Any], expected: dict, got: Any, options: Mapping[str, Any]) -> Verdict:
    return values_close(expected["v"], got, atol=1e-12 * magnitude(expected["v"]), name="v")


_SWAP_HINT = (
    "Step size and discount are swapped. In the reward notation (Tseng, and this package) alpha is the "
    "step size and gamma the discount: U(s) <- U(s) + alpha [R(s) + gamma U(s') - U(s)]. Righetti's "
    "cost lecture uses the opposite letters, J <- J + gamma [g + alpha J' - J]."
)
_TERMINAL_HINT = (
    "A step that terminates the episode has no future: its target is the reward alone, r, without "
    "gamma * V(s'). Bootstrap only when terminated is False."
)

TD_UPDATE = Question(
    id="hw3.td_update",
    title="The TD(0) update",
    function="td_update",
    returns=("v",),
    expected=_td_expected,
    compare=_td_update_compare,
    cases=(
        Case(
            "the lecture's example: U(3,1) = 0.34 becomes 0.35 (gamma 1, alpha 0.1)",
            {"v": LECTURE_U, "s": 2, "r": -0.04, "s_next": 5, "terminated": False, "alpha": 0.1, "gamma": 1.0},
        ),
        Case(
            "the exit step from (4,3): terminated, gamma 0.9, alpha 0.5",
            {"v": [0.0] * 10 + [0.2], "s": 10, "r": 1.0, "s_next": 10, "terminated": True, "alpha": 0.5, "gamma": 0.9},
        ),
        Case(
            "random values, gamma 0.8, alpha 0.25",
            {
                "v": make("random_values", S=6, seed=4),
                "s": 1,
                "r": 2.0,
                "s_next": 4,
                "terminated": False,
                "alpha": 0.25,
                "gamma": 0.8,
            },
        ),
    ),
    reference=("rlcourse.td.td_update",),
    forbidden=("rlcourse.td.td_error",),
    mistakes=(
        Mistake("alpha and gamma swapped", _SWAP_HINT, functools.partial(_td_expected, swap=True)),
        Mistake("terminal state bootstrapped", _TERMINAL_HINT, functools.partial(_td_expected, bootstrap=True)),
        Mistake(
            "the next state updated",
            "The update changes the value of the state the step LEFT, v[s], towards the target "
            "r + gamma * v[s_next]; v[s_next] stays as it is.",
            functools.partial(_td_expected, wrong_state=True),
        ),
        Mistake(
            "TD error with the wrong sign",
            "The TD error is target minus estimate, delta = r + gamma * v[s'] - v[s]; adding alpha * delta "
            "moves v[s] towards the target.",
            functools.partial(_td_expected, sign=-1.0),
        ),
    ),
)


# ----------------------------------------------------------------------
# P1 Q2: TD(0) prediction
# ----------------------------------------------------------------------


def _exact_policy_values(env, policy, gamma: float) -> np.ndarray | None:
    from rlcourse import dp

    try:
        return np.array(dp.policy_evaluation(_mdp(env, gamma), np.asarray(policy)))
    except ValueError:  # an improper policy with gamma = 1: no finite values
        return None


def _td_runs(env, policy, n_episodes: int, alpha: float, gamma: float) -> np.ndarray:
    from rlcourse.td import td0_policy_evaluation

    return np.array(
        [
            td0_policy_evaluation(
                env, np.asarray(policy), int(n_episodes), alpha=alpha, gamma=gamma, seed=seed, progress=False
            ).v
            for seed in _reference_seeds()
        ]
    )


def _prediction_expected(env, policy, n_episodes, alpha, gamma, *, mistake: str | None = None) -> dict[str, Any] | None:
    if mistake == "swap":
        if not _swappable(alpha, gamma):
            return None
        alpha, gamma = gamma, alpha
    if mistake == "truncation" and _time_limit(env) is None:
        return None
    wrapped = _wrap(env, mistake if mistake in ("bootstrap", "truncation", "reseed") else None)
    return {
        "samples": _lazy(lambda: _td_runs(wrapped, policy, n_episodes, alpha, gamma)),
        "truth": _exact_policy_values(env, policy, gamma) if mistake is None else None,
        "labels": _grid(env).state_labels,
        "n_states": int(env.observation_space.n),
    }


def _prediction_compare(args: Mapping[str, Any], expected: dict, got: Any, options: Mapping[str, Any]) -> Verdict:
    return means_agree_over_seeds(
        expected["samples"](),
        got,
        z=float(options.get("z", 5.0)),
        atol=float(options.get("atol", 0.02)),
        name="v",
        labels=expected["labels"],
        truth=expected["truth"],
    )


def _prediction_case(description: str, gamma: float, layout: list[str] | None, **world: Any) -> Case:
    """A case of TD prediction on a 4x3 world (``layout``, or the slides' if None) and its optimal policy:
    100 episodes, alpha 0.1, 20 seeds, 2 points; ``world``: more arguments of the grid world."""
    where = {} if layout is None else {"layout": layout}
    return Case(
        description,
        {
            "env": make("gridworld", **where, **world),
            "policy": make("optimal_policy", **where, gamma=gamma),
            "n_episodes": 100,
            "alpha": 0.1,
            "gamma": gamma,
        },
        points=2,
        seeds=tuple(range(20)),
    )


TD_PREDICTION = Question(
    id="hw3.td_prediction",
    title="TD(0) prediction on the grid world",
    function="td_prediction",
    returns=("v",),
    expected=_prediction_expected,
    compare=_prediction_compare,
    seed_arg="seed",
    cases=(
        _prediction_case(
            "4x3 world, every start cell, the optimal policy, gamma 0.9, alpha 0.1, 100 episodes", 0.9, EVERY_START
        ),
        _prediction_case("the same, episodes cut (truncated) after 6 steps", 0.9, EVERY_START, time_limit=6),
        _prediction_case(
            "the slides' 4x3 world from (1,1), the optimal policy, gamma 1, alpha 0.1, 100 episodes", 1.0, None
        ),
    ),
    reference=("rlcourse.td.td0_policy_evaluation",),
    forbidden=(
        "rlcourse.td.td_update",
        "rlcourse.td.td_error",
        "rlcourse.mc.mc_policy_evaluation",
        "rlcourse.dp.policy_evaluation",
        "rlcourse.dp.policy_evaluation_exact",
    ),
    mistakes=(
        Mistake("alpha and gamma swapped", _SWAP_HINT, functools.partial(_prediction_expected, mistake="swap")),
        Mistake(
            "terminal states bootstrapped", _TERMINAL_HINT, functools.partial(_prediction_expected, mistake="bootstrap")
        ),
        Mistake(
            "truncation treated as termination",
            "A time limit cuts the episode (truncated=True), but the state it stops in still has a future: "
            "bootstrap with gamma * v[s'] there. Only terminated=True means there is no future; stop the "
            "episode on terminated or truncated, but drop the bootstrap on terminated alone.",
            functools.partial(_prediction_expected, mistake="truncation"),
        ),
        Mistake(
            "environment reseeded at every episode",
            "Seed the environment once, at the first reset of the run (env.reset(seed=seed)), then call "
            "env.reset() without a seed: reseeding every episode replays the same random outcomes, so all "
            "episodes of a run are the same one.",
            functools.partial(_prediction_expected, mistake="reseed"),
        ),
    ),
)


# ----------------------------------------------------------------------
# P1 Q3: epsilon-greedy
# ----------------------------------------------------------------------


def _greedy_set(q: np.ndarray) -> np.ndarray:
    return q == q.max()


def _eps_probabilities(q_row, epsilon, *, rule: str = "course") -> dict[str, Any] | None:
    from rlcourse.policies import epsilon_greedy_probabilities

    q = np.asarray(q_row, dtype=float)
    A = q.size
    best = _greedy_set(q)
    if rule == "course":
        p = epsilon_greedy_probabilities(q, epsilon)
    elif rule == "others_only":  # exploration among the non-greedy actions
        if best.all() or epsilon == 0:
            return None
        p = (1 - epsilon) * best / best.sum() + epsilon * ~best / (~best).sum()
    elif rule == "never":
        if epsilon == 0:
            return None
        p = best / best.sum()
    elif rule == "first":
        if best.sum() == 1:
            return None
        first = np.zeros(A)
        first[int(np.argmax(q))] = 1.0
        p = epsilon / A + (1 - epsilon) * first
    elif rule == "argmin":
        if np.all(q == q[0]):
            return None
        p = epsilon_greedy_probabilities(-q, epsilon)
    elif rule == "swapped":
        if epsilon == 0.5:
            return None
        p = epsilon_greedy_probabilities(q, 1 - epsilon)
    else:  # pragma: no cover
        raise ValueError(rule)
    return {"p": np.asarray(p, dtype=float)}


def _eps_compare(args: Mapping[str, Any], expected: dict, got: Any, options: Mapping[str, Any]) -> Verdict:
    return frequencies_match(expected["p"], got, z=float(options.get("z", 5.0)), name="action")


EPSILON_GREEDY = Question(
    id="hw3.epsilon_greedy",
    title="Epsilon-greedy action choice",
    function="epsilon_greedy",
    returns=("action",),
    expected=_eps_probabilities,
    compare=_eps_compare,
    seed_arg="rng",
    seed_type="generator",
    cases=(
        Case(
            "q = (0, 1, 0, 0), epsilon 0.3: action 1 with probability 0.775, each other 0.075",
            {"q_row": [0.0, 1.0, 0.0, 0.0], "epsilon": 0.3},
            points=2,
            seeds=tuple(range(2000)),
        ),
        Case(
            "a tie, q = (1, 0, 1, 0), epsilon 0.2: actions 0 and 2 with probability 0.45 each",
            {"q_row": [1.0, 0.0, 1.0, 0.0], "epsilon": 0.2},
            points=2,
            seeds=tuple(range(2000)),
        ),
        Case(
            "epsilon 0, q = (2, 2, 1): always greedy, the tie broken at random",
            {"q_row": [2.0, 2.0, 1.0], "epsilon": 0.0},
            points=1,
            seeds=tuple(range(2000)),
        ),
    ),
    reference=("rlcourse.policies.epsilon_greedy",),
    forbidden=(
        "rlcourse.policies.greedy_action",
        "rlcourse.policies.epsilon_greedy_probabilities",
        "rlcourse.control._eps_greedy_many",
    ),
    mistakes=(
        Mistake(
            "explores among the other actions only",
            "The course's epsilon-greedy draws the random action uniformly from ALL actions, the greedy one "
            "included: the greedy action has probability 1 - epsilon + epsilon / A.",
            functools.partial(_eps_probabilities, rule="others_only"),
        ),
        Mistake(
            "never explores",
            "With probability epsilon the action must be random (rng.random() < epsilon decides), whatever Q says.",
            functools.partial(_eps_probabilities, rule="never"),
        ),
        Mistake(
            "ties go to the first action",
            "Among actions of equal value pick one at random (np.argmax always returns the first): otherwise a "
            "table of zeros always tries action 0 first.",
            functools.partial(_eps_probabilities, rule="first"),
        ),
        Mistake(
            "argmin instead of argmax",
            "Q holds rewards to be maximised: the greedy action is argmax_a Q(s, a). Only in the cost notation "
            "of the Righetti lecture, where Q holds costs, is it argmin_u Q(x, u).",
            functools.partial(_eps_probabilities, rule="argmin"),
        ),
        Mistake(
            "greedy with probability epsilon",
            "epsilon is the probability of the RANDOM action: explore when rng.random() < epsilon, "
            "otherwise be greedy.",
            functools.partial(_eps_probabilities, rule="swapped"),
        ),
    ),
)


# ----------------------------------------------------------------------
# P1 Q4: the Q-learning update
# ----------------------------------------------------------------------


def _q_expected(q, s, a, r, s_next, terminated, alpha, gamma, *, mistake: str | None = None) -> dict[str, Any] | None:
    from rlcourse.td import td_update

    q = np.array(q, dtype=float)
    s, a, s_next = int(s), int(a), int(s_next)
    if mistake == "swap":
        if not _swappable(alpha, gamma):
            return None
        alpha, gamma = gamma, alpha
    if mistake == "bootstrap" and not terminated:
        return None
    future = {
        None: lambda: q[s_next].max(),
        "swap": lambda: q[s_next].max(),
        "bootstrap": lambda: q[s_next].max(),
        "same_action": lambda: q[s_next, a],
        "min": lambda: q[s_next].min(),
        "current": lambda: q[s].max(),
    }[mistake]()
    if mistake in ("same_action", "min", "current") and terminated:
        return None  # the target is r whatever the mistake
    next_value = future if (mistake == "bootstrap" or not terminated) else 0.0
    out = q.copy()
    out[s, a] = td_update(q[s, a], r, next_value, alpha, gamma)
    return {"q": out}


def _q_update_compare(args: Mapping[str, Any], expected: dict, got: Any, options: Mapping[str, Any]) -> Verdict:
    q_exp = expected["q"]
    return action_values_close(q_exp, got, atol=1e-12 * magnitude(q_exp))


Q_UPDATE = Question(
    id="hw3.q_update",
    title="The Q-learning update",
    function="q_update",
    returns=("q",),
    expected=_q_expected,
    compare=_q_update_compare,
    cases=(
        Case(
            "4x3 world, random table: 'up' from (3,1) to (3,2), gamma 0.9, alpha 0.5",
            {
                "q": make("random_table", S=11, A=4, seed=1),
                "s": 2,
                "a": 0,
                "r": -0.04,
                "s_next": 5,
                "terminated": False,
                "alpha": 0.5,
                "gamma": 0.9,
            },
        ),
        Case(
            "the exit step from (4,3): terminated, gamma 0.9, alpha 0.5",
            {
                "q": make("random_table", S=11, A=4, seed=2),
                "s": 10,
                "a": 1,
                "r": 1.0,
                "s_next": 10,
                "terminated": True,
                "alpha": 0.5,
                "gamma": 0.9,
            },
        ),
        Case(
            "a bump into the wall: s' = s = (1,1), gamma 0.8, alpha 0.2",
            {
                "q": make("random_table", S=11, A=4, seed=3),
                "s": 0,
                "a": 3,
                "r": -0.04,
                "s_next": 0,
                "terminated": False,
                "alpha": 0.2,
                "gamma": 0.8,
            },
        ),
    ),
    reference=("rlcourse.td.td_update",),
    mistakes=(
        Mistake("alpha and gamma swapped", _SWAP_HINT, functools.partial(_q_expected, mistake="swap")),
        Mistake("terminal state bootstrapped", _TERMINAL_HINT, functools.partial(_q_expected, mistake="bootstrap")),
        Mistake(
            "the same action at s' instead of the max",
            "Q-learning bootstraps on the BEST action at s', max_a' Q(s', a'), whatever action will be taken "
            "there (that is what makes it off-policy); SARSA uses the next action actually taken.",
            functools.partial(_q_expected, mistake="same_action"),
        ),
        Mistake(
            "min instead of max",
            "Q holds rewards: the target is r + gamma * max_a' Q(s', a'). Righetti's cost version takes the min "
            "because its Q holds costs.",
            functools.partial(_q_expected, mistake="min"),
        ),
        Mistake(
            "the max at s instead of s'",
            "The target looks one step ahead: r + gamma * max_a' Q(s_next, a'), the best value of the state REACHED.",
            functools.partial(_q_expected, mistake="current"),
        ),
    ),
)


# ----------------------------------------------------------------------
# P1 Q5: Q-learning
# ----------------------------------------------------------------------


def _q_limit(env, gamma: float, *, terminal: bool = True) -> np.ndarray | None:
    """``V*(s) = max_a Q*(s, a)``, the limit of a (possibly mistaken) Q-learner, or None where it is not finite."""
    from rlcourse import dp

    mdp = _mdp(env, gamma, terminal=terminal)
    if mdp.gamma >= 1:
        return None
    return np.array(dp.value_iteration(mdp, tol=1e-12).v)


def _q_runs(learner: str, env, n_episodes: int, alpha: float, gamma: float, epsilon: float) -> np.ndarray:
    """``max_a Q(s, a)`` of the package's learner, one row per reference run."""
    from rlcourse.control import q_learning, run_seeds, sarsa

    runs = run_seeds(
        q_learning if learner == "q_learning" else sarsa,
        env,
        _reference_seeds(),
        int(n_episodes),
        alpha=alpha,
        gamma=gamma,
        epsilon=epsilon,
        progress=False,
    )
    return np.array(runs.q).max(axis=2)


def _qlearning_expected(env, n_episodes, alpha, gamma, epsilon, *, mistake: str | None = None) -> dict[str, Any] | None:
    learner, wrapper, limit = "q_learning", None, None
    if mistake is None:
        limit = _q_limit(env, gamma)
    elif mistake == "swap":
        if not _swappable(alpha, gamma):
            return None
        alpha, gamma = gamma, alpha
        limit = _q_limit(env, gamma)
    elif mistake == "bootstrap":
        wrapper, limit = "bootstrap", _q_limit(env, gamma, terminal=False)
    elif mistake == "truncation":
        if _time_limit(env) is None:
            return None
        wrapper = "truncation"
    elif mistake == "sarsa":
        learner = "sarsa"
    wrapped = _wrap(env, wrapper)
    mdp = _mdp(env, 0.9)
    return {
        "limit": limit,
        "samples": _lazy(lambda: _q_runs(learner, wrapped, n_episodes, alpha, gamma, epsilon)),
        "truth": _q_limit(env, gamma) if mistake is None else None,
        "labels": mdp.state_labels,
        "terminal": np.array(mdp.terminal),
        "shape": (mdp.n_states, mdp.n_actions),
    }


def _qlearning_compare(args: Mapping[str, Any], expected: dict, got: Any, options: Mapping[str, Any]) -> Verdict:
    try:
        q = seed_arrays(got, "q", expected["shape"])
    except Mismatch as err:
        return Verdict(False, str(err))
    v = q.max(axis=2)
    labels = expected["labels"]
    if options.get("criterion") == "converges" and expected["limit"] is not None:
        live = ~expected["terminal"]
        return close_in_enough_seeds(
            expected["limit"][live],
            list(v[:, live]),
            atol=float(options["atol"]),
            min_ok=int(options["min_ok"]),
            name="max_a Q(s, a)",
            labels=[lab for lab, keep in zip(labels, live) if keep],
        )
    if expected["samples"] is None:
        return Verdict(False, "no reference runs for this comparison")
    return means_agree_over_seeds(
        expected["samples"](),
        list(v),
        z=float(options.get("z", 5.0)),
        atol=float(options.get("atol", 0.02)),
        name="max_a Q(s, a)",
        labels=labels,
        truth=expected["truth"],
    )


_CONVERGES = {"criterion": "converges", "atol": 0.01, "min_ok": 7}

Q_LEARNING = Question(
    id="hw3.q_learning",
    title="Q-learning with epsilon-greedy exploration",
    function="q_learning",
    returns=("q",),
    expected=_qlearning_expected,
    compare=_qlearning_compare,
    seed_arg="seed",
    cases=(
        Case(
            "4x3 world without noise, every start cell, gamma 0.9, alpha 0.5, epsilon 0.5, 300 episodes: "
            "converges to Q*",
            {
                "env": make("gridworld", layout=EVERY_START, noise=0.0),
                "n_episodes": 300,
                "alpha": 0.5,
                "gamma": 0.9,
                "epsilon": 0.5,
            },
            points=3,
            seeds=tuple(range(10)),
            options=_CONVERGES,
        ),
        Case(
            "the same, episodes cut (truncated) after 3 steps: converges to Q*",
            {
                "env": make("gridworld", layout=EVERY_START, noise=0.0, time_limit=3),
                "n_episodes": 300,
                "alpha": 0.5,
                "gamma": 0.9,
                "epsilon": 0.5,
            },
            points=3,
            seeds=tuple(range(10)),
            options=_CONVERGES,
        ),
        Case(
            "the slides' 4x3 world (noise 0.2) from (1,1), gamma 0.9, alpha 0.2, epsilon 0.3, 200 episodes: "
            "like the package's Q-learning",
            {"env": make("gridworld"), "n_episodes": 200, "alpha": 0.2, "gamma": 0.9, "epsilon": 0.3},
            points=3,
            seeds=tuple(range(12)),
            options={"criterion": "reference", "z": 5.0, "atol": 0.02},
        ),
    ),
    reference=("rlcourse.control.q_learning",),
    forbidden=(
        "rlcourse.control.sarsa",
        "rlcourse.control.run_seeds",
        "rlcourse.control._learn_vectorised",
        "rlcourse.policies.epsilon_greedy",
        "rlcourse.policies.greedy_action",
        "rlcourse.td.td_update",
        "rlcourse.dp.value_iteration",
        "rlcourse.dp.policy_iteration",
    ),
    mistakes=(
        Mistake("alpha and gamma swapped", _SWAP_HINT, functools.partial(_qlearning_expected, mistake="swap")),
        Mistake(
            "terminal states bootstrapped", _TERMINAL_HINT, functools.partial(_qlearning_expected, mistake="bootstrap")
        ),
        Mistake(
            "truncation treated as termination",
            "A time limit cuts the episode (truncated=True), but the state it stops in still has a future: "
            "the target there is r + gamma * max_a' Q(s', a'). Only terminated=True drops the future.",
            functools.partial(_qlearning_expected, mistake="truncation"),
        ),
        Mistake(
            "SARSA instead of Q-learning",
            "Your values look like SARSA's: Q-learning bootstraps on max_a' Q(s', a'), the best action at s', "
            "not on the epsilon-greedy action you will take there; so it learns the values of the greedy "
            "policy while it explores.",
            functools.partial(_qlearning_expected, mistake="sarsa"),
        ),
    ),
)


# ----------------------------------------------------------------------
# P2 Q1: the coverage features
# ----------------------------------------------------------------------

_COVERAGE_TERMS = ("1", "x", "x^2", "x^3", "xy", "xy^2", "x^2y", "y", "y^2", "y^3")


def _coverage_expected(x, y, *, mistake: str | None = None) -> dict[str, Any] | None:
    from rlcourse.regression import coverage_features

    F = coverage_features(x, y)
    if mistake == "swap":  # xy^2 and x^2y exchanged
        F = F[:, [0, 1, 2, 3, 4, 6, 5, 7, 8, 9]]
    elif mistake == "graded":  # the monomials by degree: 1, x, y, x^2, xy, y^2, x^3, x^2y, xy^2, y^3
        F = F[:, [0, 1, 7, 2, 4, 8, 3, 6, 5, 9]]
    elif mistake == "no_constant":
        F = F[:, 1:]
    elif mistake == "transposed":
        F = F.T
    return {"X": F}


def _coverage_compare(args: Mapping[str, Any], expected: dict, got: Any, options: Mapping[str, Any]) -> Verdict:
    F = expected["X"]
    try:
        X = as_array(got, "X", F.shape)
    except Mismatch as err:
        return Verdict(False, str(err))
    wrong = np.flatnonzero((np.abs(X - F) > 1e-12 * magnitude(F)).any(axis=0))
    if not wrong.size:
        return Verdict(True)
    if F.shape[1] != 10:
        return array_close(F, X, atol=1e-12 * magnitude(F), name="X")
    lines = [f"{wrong.size} of the 10 columns are wrong (the lecture's order is {', '.join(_COVERAGE_TERMS)}):"]
    for j in wrong[:3]:
        i = int(np.argmax(np.abs(X[:, j] - F[:, j])))
        e, g = num_pair(F[i, j], X[i, j])
        lines.append(f"  column {j} should be {_COVERAGE_TERMS[j]}: at sample {i} expected {e}, got {g}")
    return Verdict(False, "\n".join(lines))


COVERAGE_FEATURES = Question(
    id="hw3.coverage_features",
    title="The lecture's coverage basis",
    function="coverage_features",
    returns=("X",),
    expected=_coverage_expected,
    compare=_coverage_compare,
    cases=(
        Case("one point, (x, y) = (2, 3)", {"x": [2.0], "y": [3.0]}),
        Case("three points", {"x": [0.5, -1.0, 2.0], "y": [1.5, 0.25, -0.5]}, points=2),
    ),
    reference=("rlcourse.regression.coverage_features",),
    forbidden=("rlcourse.regression.polynomial_features", "rlcourse.features.polynomial_features"),
    mistakes=(
        Mistake(
            "xy^2 and x^2y swapped",
            "Columns 5 and 6 are xy^2 then x^2y, in the lecture's order w5 x y^2 + w6 x^2 y.",
            functools.partial(_coverage_expected, mistake="swap"),
        ),
        Mistake(
            "monomials by degree",
            "Keep the lecture's order of the weights w0 .. w9: 1, x, x^2, x^3, xy, xy^2, x^2y, y, y^2, y^3 "
            "(first the powers of x, then the mixed terms, then the powers of y).",
            functools.partial(_coverage_expected, mistake="graded"),
        ),
        Mistake(
            "no constant column",
            "The basis starts with the constant 1 (the weight w0): 10 columns in all.",
            functools.partial(_coverage_expected, mistake="no_constant"),
        ),
        Mistake(
            "transposed",
            "One ROW per sample and one column per feature: shape (n, 10), so that X @ w gives the n fitted values.",
            functools.partial(_coverage_expected, mistake="transposed"),
        ),
    ),
)


# ----------------------------------------------------------------------
# P2 Q2: least squares
# ----------------------------------------------------------------------


def _sample(kind: str, **kwargs: Any) -> dict[str, Any]:
    """``X`` and ``y`` of one sample of the ``regression`` factory: both parts with the same kind, size and seed."""
    return {part: make("regression", part=part, kind=kind, **kwargs) for part in ("X", "y")}


def _ls_expected(X, y) -> dict[str, Any]:
    from rlcourse.regression import least_squares

    X, y = np.asarray(X, dtype=float), np.asarray(y, dtype=float)
    w = least_squares(X, y)
    r = X @ w - y
    return {"w": w, "X": X, "y": y, "sse": float(r @ r), "cond": float(np.linalg.cond(X))}


def _sse(X: np.ndarray, y: np.ndarray, w: np.ndarray) -> float:
    r = X @ w - y
    return float(r @ r)


def _ls_compare(args: Mapping[str, Any], expected: dict, got: Any, options: Mapping[str, Any]) -> Verdict:
    X, y, w_star = expected["X"], expected["y"], expected["w"]
    try:
        w = as_array(got, "w", w_star.shape)
    except Mismatch as err:
        return Verdict(False, str(err))
    sse, best = _sse(X, y, w), expected["sse"]
    # A backward-stable solver reaches the minimum up to rounding; 1e-9 relative is far above that.
    if sse <= best * (1 + 1e-9) + 1e-12 * max(1.0, float(y @ y)):
        return Verdict(True)
    message = (
        f"your w does not minimise the sum of squares: ||Xw - y||^2 = {num_pair(best, sse)[1]}, the minimum "
        f"is {num_pair(best, sse)[0]}; largest weight error {num(np.max(np.abs(w - w_star)))}"
    )
    kappa = expected["cond"]
    if kappa**2 * np.finfo(float).eps > 1e-6:
        message += (
            f"\n  X is ill-conditioned (condition number {kappa:.2g}): forming X^T X squares it to about "
            f"{kappa**2:.1g}, and the normal equations lose that many digits. Compute the pseudo-inverse "
            "from X itself: np.linalg.lstsq(X, y, rcond=None) or np.linalg.pinv(X) @ y."
        )
    return Verdict(False, message)


LEAST_SQUARES = Question(
    id="hw3.least_squares",
    title="Least squares by the pseudo-inverse",
    function="least_squares",
    returns=("w",),
    expected=_ls_expected,
    compare=_ls_compare,
    cases=(
        Case("three points on the line y = 1 + 2x", {"X": [[1.0, 0.0], [1.0, 1.0], [1.0, 2.0]], "y": [1.0, 3.0, 5.0]}),
        Case(
            "the coverage basis: 40 noisy samples of a sparse cubic",
            _sample("coverage", n=40, seed=1),
            points=2,
        ),
        Case(
            "a cubic polynomial fitted to 30 noisy samples of sin(2 pi x)",
            _sample("polynomial", n=30, seed=2, degree=3),
        ),
        Case(
            "a degree-11 polynomial on 60 points: condition number about 1e8",
            _sample("polynomial", n=60, seed=3, degree=11),
            points=2,
        ),
    ),
    reference=("rlcourse.regression.least_squares",),
    forbidden=(
        "rlcourse.regression.ridge",
        "rlcourse.regression.gradient_descent",
        "rlcourse.regression.lasso_ista",
        "rlcourse.regression.lms",
    ),
)


# ----------------------------------------------------------------------
# P2 Q3: ridge
# ----------------------------------------------------------------------


def _ridge_expected(X, y, lam, *, mistake: str | None = None) -> dict[str, Any] | None:
    from rlcourse.regression import ridge

    X, y = np.asarray(X, dtype=float), np.asarray(y, dtype=float)
    d = X.shape[1]
    if mistake is None:
        w = ridge(X, y, lam)
    elif lam == 0:
        return None
    elif mistake == "half":
        w = ridge(X, y, lam / 2)
    elif mistake == "double":
        w = ridge(X, y, 2 * lam)
    elif mistake == "every_entry":  # X^T X + lam: lam added to every entry, not only the diagonal
        w = np.linalg.solve(X.T @ X + lam, X.T @ y)
    elif mistake == "intercept":  # the first (constant) weight left unpenalised
        if not np.allclose(X[:, 0], 1.0):
            return None
        penalty = lam * np.eye(d)
        penalty[0, 0] = 0.0
        w = np.linalg.solve(X.T @ X + penalty, X.T @ y)
    else:  # pragma: no cover
        raise ValueError(mistake)
    return {"w": w}


def _ridge_compare(args: Mapping[str, Any], expected: dict, got: Any, options: Mapping[str, Any]) -> Verdict:
    w_star = expected["w"]
    try:
        w = as_array(got, "w", w_star.shape)
    except Mismatch as err:
        return Verdict(False, str(err))
    atol = 1e-7 * magnitude(w_star)
    bad = np.flatnonzero(np.abs(w - w_star) > atol)
    if not bad.size:
        return Verdict(True)
    lines = [f"w differs from the ridge solution at {bad.size} of {w.size} weights:"]
    for j in bad[:3]:
        e, g = num_pair(w_star[j], w[j])
        lines.append(f"  w[{j}]: expected {e}, got {g}")
    return Verdict(False, "\n".join(lines))


RIDGE = Question(
    id="hw3.ridge",
    title="Ridge regression (L2)",
    function="ridge",
    returns=("w",),
    expected=_ridge_expected,
    compare=_ridge_compare,
    cases=(
        Case("one feature, one sample: w = x y / (x^2 + lam)", {"X": [[2.0]], "y": [4.0], "lam": 4.0}),
        Case(
            "the coverage basis, lam 0.5",
            {**_sample("coverage", n=40, seed=1), "lam": 0.5},
            points=2,
        ),
        Case(
            "a degree-9 polynomial on 20 points, lam 1e-3",
            {**_sample("polynomial", n=20, seed=4, degree=9), "lam": 1e-3},
            points=2,
        ),
    ),
    reference=("rlcourse.regression.ridge",),
    forbidden=(
        "rlcourse.regression.least_squares",
        "rlcourse.regression.gradient_descent",
        "rlcourse.regression.lasso_ista",
        "rlcourse.regression.lms",
    ),
    mistakes=(
        Mistake(
            "penalty lam / 2",
            "The objective is ||Xw - y||^2 + lam ||w||^2 (no 1/2 on either term): its gradient "
            "2 X^T (Xw - y) + 2 lam w vanishes at (X^T X + lam I) w = X^T y.",
            functools.partial(_ridge_expected, mistake="half"),
        ),
        Mistake(
            "penalty 2 lam",
            "Setting the gradient 2 X^T (Xw - y) + 2 lam w to zero, the 2s cancel: (X^T X + lam I) w = X^T y.",
            functools.partial(_ridge_expected, mistake="double"),
        ),
        Mistake(
            "lam added to every entry",
            "X.T @ X + lam adds lam to EVERY entry of the matrix (numpy broadcasts a number); the penalty adds "
            "it to the diagonal only: X.T @ X + lam * np.eye(d).",
            functools.partial(_ridge_expected, mistake="every_entry"),
        ),
        Mistake(
            "intercept not penalised",
            "Here every weight is penalised, the constant's too, as in the lecture's min (Y - WX)^2 + lam |W|^2.",
            functools.partial(_ridge_expected, mistake="intercept"),
        ),
    ),
)


# ----------------------------------------------------------------------
# P2 Q4: the soft threshold
# ----------------------------------------------------------------------


def _soft_expected(z, kappa, *, mistake: str | None = None) -> dict[str, Any] | None:
    from rlcourse.regression import soft_threshold

    z = np.asarray(z, dtype=float)
    if mistake is None:
        out = soft_threshold(z, kappa)
    elif kappa == 0:
        return None
    elif mistake == "hard":
        out = np.where(np.abs(z) > kappa, z, 0.0)
    elif mistake == "one_sided":
        out = np.maximum(z - kappa, 0.0)
    elif mistake == "magnitude":
        out = np.maximum(np.abs(z) - kappa, 0.0)
    elif mistake == "clip":
        out = np.clip(z, -kappa, kappa)
    else:  # pragma: no cover
        raise ValueError(mistake)
    return {"out": out}


SOFT_THRESHOLD = Question(
    id="hw3.soft_threshold",
    title="The soft threshold (shrinkage)",
    function="soft_threshold",
    returns=("out",),
    expected=_soft_expected,
    compare=lambda args, expected, got, options: array_close(expected["out"], got, atol=1e-12, name="tau(z)"),
    cases=(
        Case("z = (-3, -0.5, 0, 0.5, 3), kappa 1", {"z": [-3.0, -0.5, 0.0, 0.5, 3.0], "kappa": 1.0}),
        Case("random z, kappa 0.3", {"z": make("random_values", S=8, seed=6), "kappa": 0.3}, points=2),
    ),
    reference=("rlcourse.regression.soft_threshold",),
    forbidden=("rlcourse.regression.lasso_ista",),
    mistakes=(
        Mistake(
            "hard threshold",
            "The SOFT threshold also moves the surviving values kappa towards zero: "
            "sign(z) * max(|z| - kappa, 0). Keeping them unchanged is the hard threshold.",
            functools.partial(_soft_expected, mistake="hard"),
        ),
        Mistake(
            "negative values lost",
            "Negative values shrink towards zero too: sign(z) * max(|z| - kappa, 0), not max(z - kappa, 0).",
            functools.partial(_soft_expected, mistake="one_sided"),
        ),
        Mistake(
            "the sign lost",
            "Multiply by sign(z): the threshold shrinks |z|, and the result keeps the sign of z.",
            functools.partial(_soft_expected, mistake="magnitude"),
        ),
        Mistake(
            "clipped",
            "Clipping to [-kappa, kappa] is not shrinkage: values within kappa of zero become 0, the others "
            "move kappa towards zero.",
            functools.partial(_soft_expected, mistake="clip"),
        ),
    ),
)


# ----------------------------------------------------------------------
# P2 Q5: lasso by ISTA
# ----------------------------------------------------------------------


def _ista(
    X,
    y,
    lam,
    n_iter,
    *,
    step_scale: float = 1.0,
    lam_scale: float = 1.0,
    step: str = "spectral",
    threshold_lam: bool = False,
) -> np.ndarray:
    """The package's ISTA iterate after exactly ``n_iter`` steps (``tol = 0``), with a changed step or penalty."""
    from rlcourse.regression import lasso_ista, lipschitz_constant

    X, y = np.asarray(X, dtype=float), np.asarray(y, dtype=float)
    if int(n_iter) == 0:
        return np.zeros(X.shape[1])
    L = lipschitz_constant(X)
    t = {"spectral": 1.0 / L, "frobenius": 1.0 / (2.0 * np.linalg.norm(X) ** 2)}[step] * step_scale
    lam_used = lam / t if threshold_lam else lam * lam_scale
    return np.array(lasso_ista(X, y, lam_used, step=t, tol=0.0, max_iter=int(n_iter)).w)


def _lasso_expected(X, y, lam, n_iter, *, mistake: str | None = None) -> dict[str, Any] | None:
    if mistake is None:
        return {"w": _ista(X, y, lam, n_iter)}
    if lam == 0 and mistake in ("half", "no_two", "threshold_lam", "no_threshold"):
        return None
    kwargs = {
        "half": {"lam_scale": 0.5},  # threshold lam t / 2: the lasso of lam / 2
        "no_two": {"lam_scale": 2.0, "step_scale": 0.5},  # w - t X^T(Xw - y): step t/2 and lam 2 lam
        "lipschitz": {"step_scale": 2.0},  # t = 1 / sigma_max^2 = 2 / L
        "frobenius": {"step": "frobenius"},
        "threshold_lam": {"threshold_lam": True},  # tau_lam instead of tau_{lam t}
        "no_threshold": {"lam_scale": 0.0},
    }[mistake]
    return {"w": _ista(X, y, lam, n_iter, **kwargs)}


def _lasso_compare(args: Mapping[str, Any], expected: dict, got: Any, options: Mapping[str, Any]) -> Verdict:
    w_star = expected["w"]
    try:
        w = as_array(got, "w", w_star.shape)
    except Mismatch as err:
        return Verdict(False, str(err))
    atol = 1e-8 * magnitude(w_star)
    bad = np.flatnonzero(np.abs(w - w_star) > atol)
    if not bad.size:
        return Verdict(True)
    n = int(args["n_iter"])
    lines = [
        f"w after {n} iteration{'s' if n != 1 else ''} differs from the ISTA iterate at {bad.size} of {w.size} weights:"
    ]
    for j in bad[:3]:
        e, g = num_pair(w_star[j], w[j])
        lines.append(f"  w[{j}]: expected {e}, got {g}")
    zeros_expected, zeros_got = int(np.sum(w_star == 0)), int(np.sum(w == 0))
    if zeros_expected != zeros_got:
        lines.append(
            f"  the ISTA iterate has {zeros_expected} weight{'s' if zeros_expected != 1 else ''} exactly 0, "
            f"yours {zeros_got}"
        )
    return Verdict(False, "\n".join(lines))


LASSO_ISTA = Question(
    id="hw3.lasso_ista",
    title="Lasso (L1) by ISTA",
    function="lasso_ista",
    returns=("w",),
    expected=_lasso_expected,
    compare=_lasso_compare,
    cases=(
        Case(
            "orthonormal columns, lam 1, one iteration: the soft-thresholded least squares",
            {"X": [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]], "y": [3.0, -0.2, 1.0], "lam": 1.0, "n_iter": 1},
        ),
        Case(
            "the coverage basis, lam 2, 5 iterations",
            {**_sample("coverage", n=40, seed=1), "lam": 2.0, "n_iter": 5},
            points=3,
        ),
        Case(
            "the coverage basis, lam 2, 2000 iterations (converged: a sparse w)",
            {**_sample("coverage", n=40, seed=1), "lam": 2.0, "n_iter": 2000},
            points=3,
        ),
        Case(
            "a cubic on 30 points, lam 0.1, 50 iterations",
            {**_sample("polynomial", n=30, seed=2, degree=3), "lam": 0.1, "n_iter": 50},
            points=2,
        ),
    ),
    reference=("rlcourse.regression.lasso_ista",),
    forbidden=(
        "rlcourse.regression.gradient_descent",
        "rlcourse.regression._proximal_gradient",
        "rlcourse.regression.soft_threshold",
        "rlcourse.regression.least_squares",
        "rlcourse.regression.ridge",
    ),
    mistakes=(
        Mistake(
            "threshold lam t / 2 (the penalty lam / 2)",
            "The shrinkage after the step 2t X^T (Xw - y) is tau_{lam t}, with threshold lam * t: that is what "
            "minimises ||Xw - y||^2 + lam ||w||_1. A threshold lam t / 2 solves the lasso of lam / 2.",
            functools.partial(_lasso_expected, mistake="half"),
        ),
        Mistake(
            "the factor 2 of the gradient forgotten",
            "The gradient of ||Xw - y||^2 is 2 X^T (Xw - y): the step is w - 2t X^T (Xw - y), as in the "
            "lecture's iteration.",
            functools.partial(_lasso_expected, mistake="no_two"),
        ),
        Mistake(
            "step from the wrong Lipschitz constant",
            "The gradient 2 X^T (Xw - y) is Lipschitz with L = 2 sigma_max(X)^2 (twice the largest eigenvalue "
            "of X^T X): t = 1 / L = 1 / (2 * np.linalg.norm(X, 2)**2).",
            functools.partial(_lasso_expected, mistake="lipschitz"),
        ),
        Mistake(
            "step from the Frobenius norm",
            "Use the spectral norm, np.linalg.norm(X, 2) (the largest singular value), not np.linalg.norm(X), "
            "the Frobenius norm: t = 1 / (2 sigma_max(X)^2).",
            functools.partial(_lasso_expected, mistake="frobenius"),
        ),
        Mistake(
            "threshold lam instead of lam t",
            "The threshold is lam * t, the penalty's weight times the step size.",
            functools.partial(_lasso_expected, mistake="threshold_lam"),
        ),
        Mistake(
            "no shrinkage",
            "Each gradient step is followed by the soft threshold tau_{lam t}: without it, this is plain "
            "gradient descent on the least-squares error.",
            functools.partial(_lasso_expected, mistake="no_threshold"),
        ),
    ),
)


# ----------------------------------------------------------------------
# P3: the contraction, in numbers
# ----------------------------------------------------------------------


def _sweeps(gamma: float, r_max: float, epsilon: float, *, mistake: str | None = None) -> int | None:
    """The fewest sweeps k with gamma^k * bound <= epsilon, from v0 = 0 (bound = r_max / (1 - gamma))."""
    bound = r_max / (1.0 - gamma) if mistake != "no_horizon" else r_max
    if bound <= epsilon:
        k = 0
    else:
        k = max(0, math.ceil(math.log(epsilon / bound) / math.log(gamma)))
        while gamma**k * bound > epsilon:  # guard against rounding in the logarithms
            k += 1
        while k > 0 and gamma ** (k - 1) * bound <= epsilon:
            k -= 1
    if mistake == "floor":
        return k - 1 if k > 0 else None
    return k


def _sweeps_compare(args: Mapping[str, Any], expected: dict, got: Any, options: Mapping[str, Any]) -> Verdict:
    k = expected["k"]
    if isinstance(got, np.generic) and got.dtype.kind in "iuf" and float(got).is_integer():
        if int(got) == k:
            return Verdict(True)
        hint = (
            (
                "a number of sweeps is never negative: where the first error bound R_max / (1 - gamma) is "
                "already within epsilon, no sweep is needed (k = 0)"
            )
            if int(got) < 0
            else ""
        )
        return Verdict(False, f"sweeps: expected {k}, got {int(got)}", hint)
    return Verdict(False, f"sweeps should be a whole number of sweeps; got {describe(got)}")


def _sweeps_expected(gamma, r_max, epsilon, *, mistake: str | None = None) -> dict[str, Any] | None:
    k = _sweeps(gamma, r_max, epsilon, mistake=mistake)
    if k is None or (mistake is not None and k == _sweeps(gamma, r_max, epsilon)):
        return None
    return {"k": k}


SWEEPS = Question(
    id="hw3.sweeps",
    title="How many sweeps of value iteration",
    function="sweeps_needed",
    returns=("k",),
    expected=_sweeps_expected,
    compare=_sweeps_compare,
    cases=(
        Case("gamma 0.9, |R| <= 1, epsilon 1e-3", {"gamma": 0.9, "r_max": 1.0, "epsilon": 1e-3}),
        Case("gamma 0.5, |R| <= 2, epsilon 0.01", {"gamma": 0.5, "r_max": 2.0, "epsilon": 0.01}),
    ),
    mistakes=(
        Mistake(
            "one sweep short",
            "k must be a whole number with gamma^k * R_max / (1 - gamma) <= epsilon: round the logarithm's "
            "ratio UP (ceil); rounding down leaves the bound above epsilon.",
            functools.partial(_sweeps_expected, mistake="floor"),
        ),
        Mistake(
            "the horizon 1 / (1 - gamma) forgotten",
            "From v0 = 0 the first error is ||v0 - v*|| = ||v*||, and |v*(s)| <= R_max (1 + gamma + gamma^2 + "
            "...) = R_max / (1 - gamma), not R_max.",
            functools.partial(_sweeps_expected, mistake="no_horizon"),
        ),
    ),
)


def _number(got: Any) -> float | None:
    """A returned finite real number as a float, or None."""
    if isinstance(got, np.ndarray) and got.ndim == 0:
        got = got[()]
    if isinstance(got, (np.integer, np.floating)) and not isinstance(got, np.bool_) and np.isfinite(got):
        return float(got)
    return None


def _scalar_close(expected: float, got: Any, *, rtol: float, name: str) -> Verdict:
    """One number, within a relative tolerance."""
    value = _number(got)
    if value is None:
        return Verdict(False, f"{name} should be a number; got {describe(got)}")
    if abs(value - expected) <= rtol * abs(expected) + 1e-300:
        return Verdict(True)
    e, g = num_pair(expected, value)
    return Verdict(False, f"{name}: expected {e}, got {g}")


def _stopping_expected(gamma, tol, *, mistake: str | None = None) -> dict[str, Any] | None:
    value = {
        None: tol * (1 - gamma) / gamma,
        "v_k": tol * (1 - gamma),
        "inverted": tol * gamma / (1 - gamma),
        "tol": tol,
    }[mistake]
    return {"delta": value}


STOPPING = Question(
    id="hw3.stopping",
    title="The stopping rule of value iteration",
    function="stopping_threshold",
    returns=("delta",),
    expected=_stopping_expected,
    compare=lambda args, expected, got, options: _scalar_close(expected["delta"], got, rtol=1e-9, name="delta"),
    cases=(
        Case("gamma 0.9, tol 1e-3", {"gamma": 0.9, "tol": 1e-3}),
        Case("gamma 0.99, tol 1e-6", {"gamma": 0.99, "tol": 1e-6}),
    ),
    mistakes=(
        Mistake(
            "the bound of v_k",
            "||v_{k+1} - v*|| <= gamma ||v_k - v*|| <= gamma (||v_{k+1} - v_k|| + ||v_{k+1} - v*||), so "
            "||v_{k+1} - v*|| <= gamma / (1 - gamma) ||v_{k+1} - v_k||: the new iterate gains a factor gamma "
            "over the bound of v_k.",
            functools.partial(_stopping_expected, mistake="v_k"),
        ),
        Mistake(
            "the ratio inverted",
            "Solve gamma / (1 - gamma) * delta <= tol for delta: delta = tol * (1 - gamma) / gamma.",
            functools.partial(_stopping_expected, mistake="inverted"),
        ),
        Mistake(
            "stopping at tol itself",
            "A change below tol guarantees only ||v_{k+1} - v*|| <= tol * gamma / (1 - gamma): ten times tol "
            "for gamma = 0.9.",
            functools.partial(_stopping_expected, mistake="tol"),
        ),
    ),
)

CONTRACTION = choice_question("hw3.contraction", "What the contraction gives", "answer_contraction", "abcd")


QUESTIONS = (
    TD_UPDATE,
    TD_PREDICTION,
    EPSILON_GREEDY,
    Q_UPDATE,
    Q_LEARNING,
    COVERAGE_FEATURES,
    LEAST_SQUARES,
    RIDGE,
    SOFT_THRESHOLD,
    LASSO_ISTA,
    SWEEPS,
    STOPPING,
    CONTRACTION,
)
register(*QUESTIONS)
