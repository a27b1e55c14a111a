"""Chapter 3, "Temporal-difference learning": the questions of its exercises.

=========================  ===================================================  =====================================
question                   the reader writes                                    expected answer from
=========================  ===================================================  =====================================
``ch3.td_errors``          ``td_errors(v, states, rewards, gamma, terminated)``  :func:`rlcourse.td.td_error`, step
                           -> ``delta``                                         by step
``ch3.td_replay``          ``td_replay(episodes, n_states, alpha, gamma,         :func:`rlcourse.td.td_update` on the
                           n_passes)`` -> ``v``                                 stored episodes, in order
``ch3.telescoping``        ``answer_3_3``, a number                             the sum of the TD errors of a trial
=========================  ===================================================  =====================================

Replaying stored episodes makes TD(0) deterministic, so both function
questions are compared exactly (within ``1e-9`` relative to the answer).
The episodes are lists of ``(state, reward)`` pairs, as in chapter 2
(:mod:`rlcourse.grading.ch2`): each ends with the step that terminated it.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from rlcourse import td
from rlcourse.grading import ch2  # noqa: F401  (its episode factory)
from rlcourse.grading.chapters import number_question
from rlcourse.grading.compare import Verdict, close_to, magnitude, values_close
from rlcourse.grading.questions import FACTORIES, Case, Mistake, Question, make, make_parts, register

__all__ = ["QUESTIONS", "TSENG_TABLE"]

#: The utilities printed on the Tseng lecture's TD slide, in the state order of the 4x3 world.
TSENG_TABLE = (0.29, 0.25, 0.34, 0.12, 0.39, 0.48, -1.0, 0.51, 0.64, 0.80, 1.0)


def _episode_part(part: str, seed: int, time_limit: int = 100, gamma: float = 0.9) -> Any:
    """One part (``"states"``, ``"rewards"``, ``"terminated"``) of an episode of random actions in the 4x3 world.

    ``states`` has one entry more than ``rewards``: the state reached after
    the last step (Gymnasium returns one also when the episode terminated).
    """
    from gymnasium.wrappers import TimeLimit

    from rlcourse.envs import GridWorld

    env = TimeLimit(GridWorld(), max_episode_steps=int(time_limit))
    rng = np.random.default_rng(seed)
    s, _ = env.reset(seed=int(rng.integers(2**31)))
    states, rewards = [int(s)], []
    while True:
        s, r, terminated, truncated, _ = env.step(int(rng.integers(4)))
        states.append(int(s))
        rewards.append(float(r))
        if terminated or truncated:
            break
    parts = {"states": states, "rewards": rewards, "terminated": bool(terminated)}
    return parts[part]


def _tseng_values() -> np.ndarray:
    return np.array(TSENG_TABLE)


FACTORIES.update({"chapter_td_episode": _episode_part, "chapter_tseng_values": _tseng_values})


# ----------------------------------------------------------------------
# Exercise 3.1: the TD errors of an episode
# ----------------------------------------------------------------------


def _errors(
    v,
    states,
    rewards,
    gamma,
    terminated,
    *,
    bootstrap_end: bool | None = None,
    sign: float = 1.0,
    discount: float | None = None,
) -> np.ndarray:
    v = np.asarray(v, dtype=float)
    states = [int(s) for s in states]
    g = gamma if discount is None else discount
    end = (not terminated) if bootstrap_end is None else bootstrap_end
    out = []
    for t, r in enumerate(rewards):
        last = t == len(rewards) - 1
        next_value = v[states[t + 1]] if (not last or end) else 0.0
        out.append(sign * td.td_error(v[states[t]], float(r), next_value, g))
    return np.array(out)


def _d(x: Any) -> dict[str, Any]:
    return {"delta": np.asarray(x, dtype=float)}


TRIAL_3 = [0, 1, 2, 5, 6, 6]  # (1,1) (2,1) (3,1) (3,2) (4,2), and the state the exit step returns

TD_ERRORS = Question(
    id="ch3.td_errors",
    title="The TD errors of an episode",
    function="td_errors",
    returns=("delta",),
    expected=lambda v, states, rewards, gamma, terminated: _d(_errors(v, states, rewards, gamma, terminated)),
    compare=close_to("delta"),
    cases=(
        Case(
            "the slide's third trial, the slide's utilities, gamma 1",
            {
                "v": make("chapter_tseng_values"),
                "states": TRIAL_3,
                "rewards": [-0.04] * 4 + [-1.0],
                "gamma": 1.0,
                "terminated": True,
            },
        ),
        Case(
            "an episode of random actions, random values, gamma 0.9",
            {
                "v": make("random_values", S=11, seed=7),
                **make_parts("chapter_td_episode", ("states", "rewards"), seed=3),
                "gamma": 0.9,
                "terminated": make("chapter_td_episode", part="terminated", seed=3),
            },
        ),
        Case(
            "an episode cut by a time limit of 6 steps, random values, gamma 0.9",
            {
                "v": make("random_values", S=11, seed=8),
                **make_parts("chapter_td_episode", ("states", "rewards"), seed=4, time_limit=6),
                "gamma": 0.9,
                "terminated": make("chapter_td_episode", part="terminated", seed=4, time_limit=6),
            },
        ),
    ),
    reference=("rlcourse.td.td_error", "rlcourse.td.td_update"),
    mistakes=(
        Mistake(
            "terminal state bootstrapped",
            "When the last step TERMINATED the episode there is no future: its target is the reward alone, "
            "delta = r - v(s). Only a truncated episode bootstraps on the state it ended in.",
            lambda v, states, rewards, gamma, terminated: (
                _d(_errors(v, states, rewards, gamma, terminated, bootstrap_end=True)) if terminated else None
            ),
        ),
        Mistake(
            "time limit treated as an exit",
            "The episode was cut by a time limit (terminated is False): the state it ended in still has a "
            "future, so the last target is r + gamma v(s_T), as at every other step.",
            lambda v, states, rewards, gamma, terminated: (
                None if terminated else _d(_errors(v, states, rewards, gamma, terminated, bootstrap_end=False))
            ),
        ),
        Mistake(
            "sign reversed",
            "The TD error is target minus estimate, delta = r + gamma v(s') - v(s): positive when the step "
            "went better than the estimate expected.",
            lambda v, states, rewards, gamma, terminated: _d(_errors(v, states, rewards, gamma, terminated, sign=-1.0)),
        ),
        Mistake(
            "discount ignored",
            "The next state's value is discounted: delta = r + gamma v(s') - v(s).",
            lambda v, states, rewards, gamma, terminated: (
                _d(_errors(v, states, rewards, gamma, terminated, discount=1.0)) if gamma < 1 else None
            ),
        ),
    ),
)


# ----------------------------------------------------------------------
# Exercise 3.2: TD(0) on stored episodes
# ----------------------------------------------------------------------


def _replay(
    episodes, n_states, alpha, gamma, n_passes, *, bootstrap_end=False, swap=False, own_state=False
) -> np.ndarray:
    a, g = (gamma, alpha) if swap else (alpha, gamma)
    v = np.zeros(int(n_states))
    for _ in range(int(n_passes)):
        for episode in episodes:
            for t, (s, r) in enumerate(episode):
                last = t == len(episode) - 1
                if own_state:
                    next_value = v[s]
                elif last:
                    next_value = v[s] if bootstrap_end else 0.0
                else:
                    next_value = v[episode[t + 1][0]]
                v[s] = td.td_update(v[s], float(r), next_value, a, g)
    return v


def _v(x: Any) -> dict[str, Any] | None:
    return None if x is None else {"v": np.asarray(x, dtype=float)}


def _replay_compare(args: Mapping[str, Any], expected: dict, got: Any, options: Mapping[str, Any]) -> Verdict:
    from rlcourse.envs import GridWorld

    return values_close(expected["v"], got, atol=1e-9 * magnitude(expected["v"]), labels=GridWorld().state_labels)


TD_REPLAY = Question(
    id="ch3.td_replay",
    title="TD(0) on stored episodes",
    function="td_replay",
    returns=("v",),
    expected=lambda episodes, n_states, alpha, gamma, n_passes: _v(_replay(episodes, n_states, alpha, gamma, n_passes)),
    compare=_replay_compare,
    cases=(
        Case(
            "the lecture's three trials once, alpha 0.1, gamma 1",
            {
                "episodes": make("chapter_mc_episodes", kind="slide"),
                "n_states": 11,
                "alpha": 0.1,
                "gamma": 1.0,
                "n_passes": 1,
            },
        ),
        Case(
            "the lecture's three trials, 300 passes, alpha 0.1, gamma 1",
            {
                "episodes": make("chapter_mc_episodes", kind="slide"),
                "n_states": 11,
                "alpha": 0.1,
                "gamma": 1.0,
                "n_passes": 300,
            },
        ),
        Case(
            "20 episodes of random actions, 3 passes, alpha 0.05, gamma 0.9",
            {
                "episodes": make("chapter_mc_episodes", kind="random", n=20, seed=5),
                "n_states": 11,
                "alpha": 0.05,
                "gamma": 0.9,
                "n_passes": 3,
            },
        ),
    ),
    reference=("rlcourse.td.td_update", "rlcourse.td.td_error", "rlcourse.td.td0_policy_evaluation"),
    mistakes=(
        Mistake(
            "last step bootstrapped",
            "The last pair of an episode is the step that ended it: its target is the reward alone, "
            "r, with no gamma * v term.",
            lambda episodes, n_states, alpha, gamma, n_passes: _v(
                _replay(episodes, n_states, alpha, gamma, n_passes, bootstrap_end=True)
            ),
        ),
        Mistake(
            "step size and discount swapped",
            "In the package's (and Tseng's) letters alpha is the step size and gamma the discount: "
            "v(s) <- v(s) + alpha (r + gamma v(s') - v(s)). (The Righetti lecture uses them the other way round.)",
            lambda episodes, n_states, alpha, gamma, n_passes: (
                _v(_replay(episodes, n_states, alpha, gamma, n_passes, swap=True))
                if 0 < gamma <= 1 and alpha != gamma
                else None
            ),
        ),
        Mistake(
            "bootstrapped on the same state",
            "The target uses the estimate of the NEXT state, v(s_{t+1}), the state of the following pair, "
            "not v(s_t) itself.",
            lambda episodes, n_states, alpha, gamma, n_passes: _v(
                _replay(episodes, n_states, alpha, gamma, n_passes, own_state=True)
            ),
        ),
    ),
)


# ----------------------------------------------------------------------
# Exercise 3.3: the TD errors add up to the Monte Carlo error
# ----------------------------------------------------------------------

TELESCOPING = number_question(
    "ch3.telescoping",
    "The TD errors of a trial add up",
    "answer_3_3",
    float(_errors(_tseng_values(), TRIAL_3, [-0.04] * 4 + [-1.0], 1.0, True).sum()),
    atol=5e-3,
    mistakes=[
        (
            -1.16,
            "That is the return G_0 of the trial; the sum of the TD errors is G_0 minus the estimate "
            "U(1,1) = 0.29 it started from.",
        ),
        (
            1.45,
            "Mind the sign: each TD error is target minus estimate, and the trial went worse than the "
            "estimates expected.",
        ),
    ],
)

QUESTIONS = (TD_ERRORS, TD_REPLAY, TELESCOPING)
register(*QUESTIONS)
