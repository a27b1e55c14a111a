"""Chapter 13, "Policy gradient and actor-critic": the questions of its exercises.

===========================  ===================================================  ==========================================
question                     the reader writes                                    expected answer from
===========================  ===================================================  ==========================================
``ch13.score``               ``softmax_score(prefs, a)`` -> ``score``             :func:`rlcourse.policy_gradient.softmax_policy`:
                                                                                  ``[a = b] - pi(b)``
``ch13.reinforce_estimate``  ``reinforce_estimate(states, actions, rewards,       :func:`reinforce_gradient` below, the sum of
                             theta, gamma, baseline)`` -> ``grad``                :func:`rlcourse.policy_gradient.episode_gradients`
``ch13.cliff_path``          ``answer_13_3``, a letter                            (multiple choice)
===========================  ===================================================  ==========================================

The episodes of ``ch13.reinforce_estimate`` are played by the softmax policy
in the 4x3 world exactly as :func:`rlcourse.policy_gradient.episode_gradients`
plays its first episode from the same seed, so that the expected answer is
that function's estimate (``tests/test_chapter_questions_policy_search.py``
checks that :func:`reinforce_gradient` reproduces it).  Both are exact
computations on given data, compared within ``1e-9`` relative to the size of
the answer.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from rlcourse.grading._cases import pick_part
from rlcourse.grading.chapters import choice_question
from rlcourse.grading.compare import Verdict, relatively_close
from rlcourse.grading.questions import FACTORIES, Case, Mistake, Question, make, register
from rlcourse.policy_gradient import softmax_policy

__all__ = ["QUESTIONS", "reinforce_gradient"]


# ----------------------------------------------------------------------
# Exercise 13.1: the score of the softmax policy
# ----------------------------------------------------------------------


def _score(prefs, a, *, kind: str = "right") -> dict[str, Any] | None:
    prefs = np.asarray(prefs, dtype=np.float64)
    a = int(a)
    onehot = np.zeros(prefs.size)
    onehot[a] = 1.0
    if kind == "overflow":
        with np.errstate(all="ignore"):
            e = np.exp(prefs)
            pi = e / e.sum()
        if np.all(np.isfinite(pi)):
            return None  # no overflow here: the same answer as the right one
        return {"not_finite": True}
    pi = softmax_policy(prefs[None, :])[0]
    score = {"onehot": onehot, "sign": pi - onehot, "of_pi": pi[a] * (onehot - pi)}.get(kind, onehot - pi)
    return {"score": score}


def _score_variant(kind: str):
    return lambda prefs, a: _score(prefs, a, kind=kind)


def _score_compare(args: Mapping[str, Any], expected: dict, got: Any, options: Mapping[str, Any]) -> Verdict:
    if expected.get("not_finite"):
        g = np.asarray(got, dtype=np.float64) if isinstance(got, np.ndarray) else None
        return Verdict(g is not None and not np.all(np.isfinite(g)))
    return relatively_close(expected["score"], got, "score")


SCORE = Question(
    id="ch13.score",
    title="The score of the softmax policy",
    function="softmax_score",
    returns=("score",),
    expected=_score_variant("right"),
    compare=_score_compare,
    cases=(
        Case("four equal preferences (the uniform policy), action 1", {"prefs": [0.0, 0.0, 0.0, 0.0], "a": 1}),
        Case(
            "preferences (log 3, 0): probabilities (0.75, 0.25), action 1", {"prefs": [1.0986122886681098, 0.0], "a": 1}
        ),
        Case("preferences (800, 0, 1): a nearly deterministic policy, action 2", {"prefs": [800.0, 0.0, 1.0], "a": 2}),
    ),
    reference=("rlcourse.policy_gradient.softmax_policy",),
    mistakes=(
        Mistake(
            "overflowing exponentials",
            "exp(800) is inf in floating point, and inf / inf is NaN. Subtract the largest preference before "
            "the exponential, exp(prefs - prefs.max()): the probabilities do not change.",
            _score_variant("overflow"),
        ),
        Mistake(
            "the one-hot vector only",
            "log pi(a) = theta(a) - log sum_b exp(theta(b)): the second term depends on every preference, and "
            "its derivative is -pi(b). The score is [a = b] - pi(b), one entry per action b.",
            _score_variant("onehot"),
        ),
        Mistake(
            "sign reversed",
            "The score is the gradient of log pi(a): [a = b] - pi(b), positive for the action taken (raising "
            "its preference makes it more likely).",
            _score_variant("sign"),
        ),
        Mistake(
            "the gradient of pi, not of log pi",
            "That is the gradient of pi(a) itself, pi(a) ([a = b] - pi(b)). REINFORCE needs the gradient of "
            "log pi(a), which is that divided by pi(a): [a = b] - pi(b).",
            _score_variant("of_pi"),
        ),
    ),
)


# ----------------------------------------------------------------------
# Exercise 13.2: REINFORCE's estimate from one episode
# ----------------------------------------------------------------------


def reinforce_gradient(states, actions, rewards, theta, gamma, baseline, *, kind: str = "right") -> np.ndarray:
    r"""REINFORCE's estimate :math:`\sum_t \gamma^t (G_t - b(s_t)) \nabla \log \pi(a_t \mid s_t)` of one episode.

    ``rewards[t]`` is :math:`r_{t+1}`, the reward of the step from ``states[t]``
    with ``actions[t]``; the episode terminated after its last step.
    ``kind`` selects a known mistake instead of the right formula (for the
    hints of ``ch13.reinforce_estimate``).

    Examples
    --------
    One step, two actions, uniform policy, reward 1, no baseline: the score
    of action 0 is ``(1/2, -1/2)``:

    >>> reinforce_gradient([0], [0], [1.0], np.zeros((1, 2)), 0.9, np.zeros(1)).tolist()
    [[0.5, -0.5]]
    """
    theta = np.asarray(theta, dtype=np.float64)
    b = np.zeros(theta.shape[0]) if kind == "no_baseline" else np.asarray(baseline, dtype=np.float64)
    pi = softmax_policy(theta)
    T = len(rewards)
    returns = np.zeros(T)
    G = 0.0
    for t in reversed(range(T)):
        G = float(rewards[t]) + (1.0 if kind == "undiscounted_returns" else gamma) * G
        returns[t] = G
    if kind == "total_return":
        returns[:] = returns[0]
    grad = np.zeros_like(theta)
    discount = 1.0
    for t in range(T):
        s, a = int(states[t]), int(actions[t])
        score = -pi[s].copy()
        score[a] += 1.0
        if kind == "score_sign":
            score = -score
        weight = 1.0 if kind == "no_discount_factor" else discount
        grad[s] += weight * (returns[t] - b[s]) * score
        discount *= gamma
    return grad


def _expected_estimate(states, actions, rewards, theta, gamma, baseline) -> dict[str, Any]:
    return {"grad": reinforce_gradient(states, actions, rewards, theta, gamma, baseline)}


def _estimate_variant(kind: str, *, needs_discount: bool = False, needs_baseline: bool = False):
    def expected(states, actions, rewards, theta, gamma, baseline):
        if needs_discount and gamma == 1.0:
            return None
        if needs_baseline and not np.any(np.asarray(baseline, dtype=float)):
            return None
        return {"grad": reinforce_gradient(states, actions, rewards, theta, gamma, baseline, kind=kind)}

    return expected


def _preferences(seed: int, scale: float = 0.5) -> np.ndarray:
    """Random preferences ``theta`` of the 4x3 world, shape (11, 4)."""
    return scale * np.random.default_rng(seed).standard_normal((11, 4))


def _episode(part: str, seed: int, theta_seed: int, scale: float = 0.5) -> list:
    """One episode of the softmax policy of :func:`_preferences` in the 4x3 world, as ``episode_gradients`` plays it."""
    from rlcourse.envs import GridWorld
    from rlcourse.policies import start_run
    from rlcourse.policy_gradient import _run_episode

    rng, env_seed = start_run(seed)
    states, actions, rewards, _, terminated, _ = _run_episode(
        GridWorld(), _preferences(theta_seed, scale).tolist(), rng, env_seed
    )
    assert terminated
    parts = {"states": states, "actions": actions, "rewards": rewards}
    return pick_part(parts, part)


def _policy_values(theta_seed: int, gamma: float, scale: float = 0.5) -> np.ndarray:
    """The exact values v_pi of the softmax policy of :func:`_preferences` in the 4x3 world (a good baseline)."""
    from rlcourse.dp import policy_evaluation_exact
    from rlcourse.envs import GridWorld

    return policy_evaluation_exact(GridWorld().to_mdp(gamma=gamma), softmax_policy(_preferences(theta_seed, scale)))


FACTORIES.update(
    {
        "chapter_preferences": _preferences,
        "chapter_episode": _episode,
        "chapter_policy_values": _policy_values,
    }
)


def _episode_args(seed: int, theta_seed: int, gamma: float, baseline: Any, scale: float = 0.5) -> dict[str, Any]:
    return {
        **{
            part: make("chapter_episode", part=part, seed=seed, theta_seed=theta_seed, scale=scale)
            for part in ("states", "actions", "rewards")
        },
        "theta": make("chapter_preferences", seed=theta_seed, scale=scale),
        "gamma": gamma,
        "baseline": baseline,
    }


REINFORCE_ESTIMATE = Question(
    id="ch13.reinforce_estimate",
    title="REINFORCE's gradient estimate from one episode",
    function="reinforce_estimate",
    returns=("grad",),
    expected=_expected_estimate,
    compare=lambda args, expected, got, options: relatively_close(expected["grad"], got, "grad"),
    cases=(
        Case(
            "4x3 world, gamma 0.9, random preferences, no baseline (zeros)",
            _episode_args(seed=3, theta_seed=1, gamma=0.9, baseline=[0.0] * 11),
        ),
        Case(
            "4x3 world, gamma 0.9, random preferences, the exact v_pi as baseline",
            _episode_args(
                seed=4, theta_seed=2, gamma=0.9, baseline=make("chapter_policy_values", theta_seed=2, gamma=0.9)
            ),
        ),
        Case(
            "4x3 world, gamma 1, the uniform policy (theta = 0), the exact v_pi as baseline",
            _episode_args(
                seed=5,
                theta_seed=0,
                gamma=1.0,
                scale=0.0,
                baseline=make("chapter_policy_values", theta_seed=0, gamma=1.0, scale=0.0),
            ),
        ),
    ),
    reference=("rlcourse.policy_gradient.episode_gradients", "rlcourse.grading.ch13.reinforce_gradient"),
    forbidden=("rlcourse.policy_gradient.reinforce",),
    mistakes=(
        Mistake(
            "no gamma^t",
            "The policy gradient theorem weights step t by gamma^t (a state visited later counts less in J = "
            "v(s_0)): add gamma^t (G_t - b(s_t)) times the score. Many implementations drop it; they then "
            "follow another direction than the gradient of the discounted objective.",
            _estimate_variant("no_discount_factor", needs_discount=True),
        ),
        Mistake(
            "the whole return at every step",
            "An action cannot change the rewards that came before it: use the return from step t on, "
            "G_t = r_{t+1} + gamma G_{t+1}, not the return G_0 of the whole episode (that is unbiased too, but "
            "much noisier, and not this estimate).",
            _estimate_variant("total_return"),
        ),
        Mistake(
            "returns not discounted",
            "G_t is the discounted return from step t, G_t = r_{t+1} + gamma * G_{t+1}, computed backwards "
            "from the end of the episode.",
            _estimate_variant("undiscounted_returns", needs_discount=True),
        ),
        Mistake(
            "baseline not subtracted",
            "Subtract the baseline of the state, G_t - b(s_t): it leaves the mean unchanged and reduces the variance.",
            _estimate_variant("no_baseline", needs_baseline=True),
        ),
        Mistake(
            "score sign reversed",
            "The score of the softmax is [a_t = b] - pi(b | s_t): positive for the action taken.",
            _estimate_variant("score_sign"),
        ),
    ),
)


# ----------------------------------------------------------------------
# Exercise 13.3: why actor-critic walks the safe path on CliffWalking
# ----------------------------------------------------------------------

CLIFF_PATH = choice_question(
    "ch13.cliff_path",
    "Why actor-critic takes the safe path on CliffWalking",
    "answer_13_3",
    "b",
    hints={
        "a": "With gamma = 1 every step counts -1, so the 13-step path along the edge is strictly better than the "
        "17-step safe path for a policy that never slips: the discount does not make them equal.",
        "c": "The critic's bias slows learning and can distort it, but an unbiased policy gradient would face "
        "the same choice: the reason lies in what an on-policy learner optimises, the return of the "
        "stochastic policy it follows.",
        "d": "Actor-critic is on-policy, like SARSA: it improves the policy it follows. Q-learning, off-policy, "
        "is the one whose greedy policy walks along the edge.",
    },
)


QUESTIONS = (SCORE, REINFORCE_ESTIMATE, CLIFF_PATH)
register(*QUESTIONS)
