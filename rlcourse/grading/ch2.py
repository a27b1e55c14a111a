"""Chapter 2, "Monte Carlo policy evaluation": the questions of its exercises.

=========================  ==============================================  ==========================================
question                   the reader writes                               expected answer from
=========================  ==============================================  ==========================================
``ch2.returns``            ``returns_to_go(rewards, gamma)`` -> ``G``      :func:`rlcourse.mc.discounted_returns`
``ch2.first_visit``        ``first_visit_mc(episodes, n_states, gamma)``   :func:`rlcourse.mc.mc_prediction`
                           -> ``v`` (0 where a state was never visited)
``ch2.spread``             ``answer_2_3``, a number                        the stationary spread of a constant step
=========================  ==============================================  ==========================================

Episodes are lists of ``(state, reward)`` pairs with integer states, the
form of the lecture's trials (:func:`rlcourse.mc.parse_trial`) and of
:func:`rlcourse.policies.generate_episode`.  Both function questions are
exact (sums and means), compared within ``1e-9`` relative to the answer.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from rlcourse import mc
from rlcourse.grading.chapters import number_question
from rlcourse.grading.compare import Verdict, close_to, magnitude, values_close
from rlcourse.grading.questions import FACTORIES, Case, Mistake, Question, make, register

__all__ = ["QUESTIONS"]

#: The three trials of the Tseng lecture's Monte Carlo slide.
SLIDE_TRIALS = (
    "(1,1) -.04 ~> (1,2) -.04 ~> (1,3) -.04 ~> (1,2) -.04 ~> (1,3) -.04 ~> (2,3) -.04 ~> (3,3) -.04 ~> (4,3) +1",
    "(1,1) -.04 ~> (1,2) -.04 ~> (1,3) -.04 ~> (2,3) -.04 ~> (3,3) -.04 ~> (3,2) -.04 ~> (3,3) -.04 ~> (4,3) +1",
    "(1,1) -.04 ~> (2,1) -.04 ~> (3,1) -.04 ~> (3,2) -.04 ~> (4,2) -1",
)


def _episodes(kind: str, n: int = 0, seed: int = 0) -> list[list[tuple[int, float]]]:
    """Episodes of the 4x3 world as (state index, reward) pairs.

    ``kind="slide"``: the lecture's three trials.  ``kind="random"``: ``n``
    episodes of uniformly random actions in :class:`rlcourse.envs.GridWorld`
    (time limit 100), from one generator seeded with ``seed``.
    """
    from rlcourse.envs import GridWorld

    env = GridWorld()
    if kind == "slide":
        index = {label: s for s, label in enumerate(env.state_labels)}
        return [[(index[cell], r) for cell, r in mc.parse_trial(text)] for text in SLIDE_TRIALS]
    if kind != "random":
        raise ValueError(f"kind must be 'slide' or 'random'; got {kind!r}")
    from gymnasium.wrappers import TimeLimit

    from rlcourse.policies import generate_episode

    rng = np.random.default_rng(seed)
    limited = TimeLimit(env, max_episode_steps=100)
    uniform = np.full((env.observation_space.n, env.action_space.n), 1.0 / env.action_space.n)
    return [generate_episode(limited, uniform, rng, seed=int(rng.integers(2**31)))[0] for _ in range(n)]


def _rewards(n: int, seed: int) -> list[float]:
    """``n`` rewards of an episode: -0.04 a step and a last reward of +1 or -1 (the 4x3 world's form)."""
    rng = np.random.default_rng(seed)
    return [-0.04] * (n - 1) + [float(rng.choice([-1.0, 1.0]))]


FACTORIES.update({"chapter_mc_episodes": _episodes, "chapter_rewards": _rewards})


# ----------------------------------------------------------------------
# Exercise 2.1: returns to go
# ----------------------------------------------------------------------


def _returns_variant(rewards, gamma, *, absolute: bool = False, skip_now: bool = False) -> np.ndarray:
    r = np.asarray(rewards, dtype=float)
    T = len(r)
    out = np.zeros(T)
    for t in range(T):
        ks = np.arange(t + 1 if skip_now else t, T)
        powers = ks if absolute else ks - t - (1 if skip_now else 0)
        out[t] = float(sum(gamma ** float(p) * r[k] for p, k in zip(powers, ks)))
    return out


def _g(x: Any) -> dict[str, Any]:
    return {"G": np.asarray(x, dtype=float)}


RETURNS = Question(
    id="ch2.returns",
    title="The return after every step",
    function="returns_to_go",
    returns=("G",),
    expected=lambda rewards, gamma: _g(mc.discounted_returns(list(map(float, rewards)), gamma)),
    compare=close_to("G"),
    cases=(
        Case("the lecture's first trial, gamma 1", {"rewards": [-0.04] * 7 + [1.0], "gamma": 1.0}),
        Case("three rewards of 1, gamma 0.5", {"rewards": [1.0, 1.0, 1.0], "gamma": 0.5}),
        Case("an episode of 12 steps, gamma 0.9", {"rewards": make("chapter_rewards", n=12, seed=1), "gamma": 0.9}),
    ),
    reference=("rlcourse.mc.discounted_returns",),
    forbidden=("rlcourse.mc.visit_returns", "rlcourse.mc.mc_prediction", "rlcourse.mc._visits"),
    mistakes=(
        Mistake(
            "discounted from the start of the episode",
            "G_t discounts from step t on: G_t = r_t + gamma r_{t+1} + gamma^2 r_{t+2} + ..., the reward of "
            "step k weighted gamma^(k - t), not gamma^k.",
            lambda rewards, gamma: _g(_returns_variant(rewards, gamma, absolute=True)) if gamma < 1 else None,
        ),
        Mistake(
            "the reward of step t left out",
            "The return after step t includes the reward of step t itself: G_t = r_t + gamma G_{t+1}, "
            "and the last one is G_{T-1} = r_{T-1}.",
            lambda rewards, gamma: _g(_returns_variant(rewards, gamma, skip_now=True)),
        ),
        Mistake(
            "running sum from the start",
            "The return is what comes AFTER a step, to the end of the episode: sum backwards, "
            "G_t = r_t + gamma G_{t+1}, not forwards from the first step.",
            lambda rewards, gamma: _g(np.cumsum(np.asarray(rewards, dtype=float))),
        ),
        Mistake(
            "discount ignored",
            "Each later reward counts gamma times less: G_t = r_t + gamma G_{t+1}.",
            lambda rewards, gamma: _g(mc.discounted_returns(list(map(float, rewards)), 1.0)) if gamma < 1 else None,
        ),
    ),
)


# ----------------------------------------------------------------------
# Exercise 2.2: first-visit Monte Carlo on stored episodes
# ----------------------------------------------------------------------


def _estimates(episodes, n_states: int, gamma: float, first_visit: bool = True) -> np.ndarray:
    found = mc.mc_prediction(episodes, gamma=gamma, first_visit=first_visit)
    v = np.zeros(int(n_states))
    for s, value in found.items():
        v[int(s)] = value
    return v


def _from_start(episodes, n_states: int, gamma: float) -> np.ndarray:
    """Every state of an episode credited with the episode's whole return G_0."""
    sums, counts = np.zeros(int(n_states)), np.zeros(int(n_states))
    for episode in episodes:
        g0 = mc.discounted_returns([r for _, r in episode], gamma)[0]
        for s in {s for s, _ in episode}:
            sums[s] += g0
            counts[s] += 1
    return np.divide(sums, counts, out=np.zeros_like(sums), where=counts > 0)


def _per_episode(episodes, n_states: int, gamma: float) -> np.ndarray:
    """The sum of each state's first-visit returns divided by the number of episodes."""
    sums = np.zeros(int(n_states))
    for s, returns in mc.visit_returns(episodes, gamma=gamma, first_visit=True).items():
        sums[int(s)] = sum(returns)
    return sums / len(episodes)


def _v(x: Any) -> dict[str, Any]:
    return {"v": np.asarray(x, dtype=float)}


def _first_visit_compare(args: Mapping[str, Any], expected: dict, got: Any, options: Mapping[str, Any]) -> Verdict:
    from rlcourse.envs import GridWorld

    labels = GridWorld().state_labels if len(expected["v"]) == 11 else None
    return values_close(expected["v"], got, atol=1e-9 * magnitude(expected["v"]), labels=labels)


FIRST_VISIT = Question(
    id="ch2.first_visit",
    title="First-visit Monte Carlo on stored episodes",
    function="first_visit_mc",
    returns=("v",),
    expected=lambda episodes, n_states, gamma: _v(_estimates(episodes, n_states, gamma)),
    compare=_first_visit_compare,
    cases=(
        Case(
            "the lecture's three trials, gamma 1",
            {"episodes": make("chapter_mc_episodes", kind="slide"), "n_states": 11, "gamma": 1.0},
        ),
        Case(
            "20 episodes of random actions in the 4x3 world, gamma 0.9",
            {"episodes": make("chapter_mc_episodes", kind="random", n=20, seed=2), "n_states": 11, "gamma": 0.9},
        ),
    ),
    reference=("rlcourse.mc.mc_prediction", "rlcourse.mc.visit_returns", "rlcourse.mc.mc_prediction_incremental"),
    forbidden=("rlcourse.mc._visits", "rlcourse.mc.mc_policy_evaluation"),
    mistakes=(
        Mistake(
            "every visit counted",
            "First-visit Monte Carlo takes, in each episode, only the return after the FIRST visit of a state; "
            "a state visited again later in the same episode adds nothing more.",
            lambda episodes, n_states, gamma: _v(_estimates(episodes, n_states, gamma, first_visit=False)),
        ),
        Mistake(
            "the episode's whole return for every state",
            "Each state gets the return that FOLLOWS its first visit, G_t from that step on, not the return "
            "G_0 of the whole episode: the rewards collected before the visit are not its doing.",
            lambda episodes, n_states, gamma: _v(_from_start(episodes, n_states, gamma)),
        ),
        Mistake(
            "divided by the number of episodes",
            "The estimate is the mean over the episodes that VISITED the state: divide by the number of "
            "returns collected for it, not by the number of episodes.",
            lambda episodes, n_states, gamma: _v(_per_episode(episodes, n_states, gamma)),
        ),
        Mistake(
            "discount ignored",
            "The returns are discounted: G_t = r_t + gamma G_{t+1}.",
            lambda episodes, n_states, gamma: _v(_estimates(episodes, n_states, 1.0)) if gamma < 1 else None,
        ),
    ),
)


# ----------------------------------------------------------------------
# Exercise 2.3: the spread of a constant step size
# ----------------------------------------------------------------------

SIGMA, ALPHA = 0.234, 0.1

SPREAD = number_question(
    "ch2.spread",
    "The wobble of a constant step size",
    "answer_2_3",
    SIGMA * math.sqrt(ALPHA / (2 - ALPHA)),
    atol=1e-3,
    mistakes=[
        (
            SIGMA * ALPHA,
            "The stationary variance v solves v = (1 - alpha)^2 v + alpha^2 sigma^2; its square root "
            "is not sigma * alpha.",
        ),
        (
            SIGMA * math.sqrt(ALPHA),
            "Close: solve v = (1 - alpha)^2 v + alpha^2 sigma^2 for v exactly, "
            "(1 - (1 - alpha)^2) = alpha (2 - alpha).",
        ),
        (SIGMA**2 * ALPHA / (2 - ALPHA), "That is the variance; the question asks for the standard deviation."),
    ],
)

QUESTIONS = (RETURNS, FIRST_VISIT, SPREAD)
register(*QUESTIONS)
