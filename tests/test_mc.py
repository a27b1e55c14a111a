"""Monte Carlo prediction: the lecture's three trials by hand, running means, and
convergence to the exact utilities of a policy."""

import gymnasium as gym
import numpy as np
import pytest

import rlcourse.envs  # noqa: F401  (registers rlcourse/GridWorld-v0)
from rlcourse.dp import policy_evaluation_exact, policy_iteration
from rlcourse.envs import GridWorld
from rlcourse.mc import (
    discounted_returns,
    mc_policy_evaluation,
    mc_prediction,
    mc_prediction_incremental,
    parse_trial,
    visit_returns,
)

# The three trials of the Tseng lecture, as printed on the slide.
TRIALS_TEXT = [
    "(1,1) -.04 -> (1,2) -.04 -> (1,3) -.04 -> (1,2) -.04 -> (1,3) -.04 -> (2,3) -.04 -> (3,3) -.04 -> (4,3) +1",
    "(1,1) -.04 -> (1,2) -.04 -> (1,3) -.04 -> (2,3) -.04 -> (3,3) -.04 -> (3,2) -.04 -> (3,3) -.04 -> (4,3) +1",
    "(1,1) -.04 -> (2,1) -.04 -> (3,1) -.04 -> (3,2) -.04 -> (4,2) -1",
]
TRIALS = [parse_trial(t) for t in TRIALS_TEXT]

# Returns after each step, by hand (gamma = 1): every step pays -0.04 until the exit.
#   trial 1: 0.72 0.76 0.80 0.84 0.88 0.92 0.96 1.00
#   trial 2: 0.72 0.76 0.80 0.84 0.88 0.92 0.96 1.00
#   trial 3: -1.16 -1.12 -1.08 -1.04 -1.00
FIRST_VISIT = {
    (1, 1): (0.72 + 0.72 - 1.16) / 3,  # 0.09333
    (1, 2): (0.76 + 0.76) / 2,
    (1, 3): (0.80 + 0.80) / 2,
    (2, 3): (0.92 + 0.84) / 2,  # trial 1 reaches (2,3) at step 5, trial 2 at step 3
    (3, 3): (0.96 + 0.88) / 2,
    (4, 3): 1.0,
    (3, 2): (0.92 - 1.04) / 2,  # -0.06
    (2, 1): -1.12,
    (3, 1): -1.08,
    (4, 2): -1.0,
}
EVERY_VISIT = {
    **FIRST_VISIT,
    (1, 2): (0.76 + 0.84 + 0.76) / 3,  # trial 1 visits (1,2) at steps 1 and 3
    (1, 3): (0.80 + 0.88 + 0.80) / 3,
    (3, 3): (0.96 + 0.88 + 0.96) / 3,  # trial 2 visits (3,3) at steps 4 and 6
}


def test_parse_trial_reads_the_slide():
    assert [len(t) for t in TRIALS] == [8, 8, 5]
    assert TRIALS[2] == [((1, 1), -0.04), ((2, 1), -0.04), ((3, 1), -0.04), ((3, 2), -0.04), ((4, 2), -1.0)]
    assert TRIALS[0][-1] == ((4, 3), 1.0)


def test_parse_trial_rejects_garbage():
    with pytest.raises(ValueError, match="no '\\(column,row\\) reward' pairs"):
        parse_trial("nothing here")
    with pytest.raises(ValueError, match="could not read"):
        parse_trial("(1,1) -.04 -> oops (1,2) -.04")


def test_returns_of_the_three_trials():
    assert discounted_returns([r for _, r in TRIALS[0]]) == pytest.approx(
        [0.72, 0.76, 0.80, 0.84, 0.88, 0.92, 0.96, 1.0]
    )
    assert discounted_returns([r for _, r in TRIALS[2]]) == pytest.approx([-1.16, -1.12, -1.08, -1.04, -1.0])


def test_discounted_returns_by_hand():
    # G_2 = 4, G_1 = 2 + 0.5 * 4 = 4, G_0 = 1 + 0.5 * 4 = 3
    assert discounted_returns([1.0, 2.0, 4.0], gamma=0.5) == pytest.approx([3.0, 4.0, 4.0])
    assert discounted_returns([]) == []


def test_first_visit_estimates_of_the_three_trials():
    u = mc_prediction(TRIALS, first_visit=True)
    assert set(u) == set(FIRST_VISIT)
    for state, expected in FIRST_VISIT.items():
        assert u[state] == pytest.approx(expected, abs=1e-12), state
    assert u[(1, 1)] == pytest.approx(0.0933333333, abs=1e-9)


def test_every_visit_estimates_of_the_three_trials():
    u = mc_prediction(TRIALS, first_visit=False)
    for state, expected in EVERY_VISIT.items():
        assert u[state] == pytest.approx(expected, abs=1e-12), state
    assert u[(1, 2)] == pytest.approx(0.7866666667, abs=1e-9)
    assert u[(3, 3)] == pytest.approx(0.9333333333, abs=1e-9)


def test_visit_returns_lists_the_samples():
    first = visit_returns(TRIALS)
    every = visit_returns(TRIALS, first_visit=False)
    assert first[(1, 1)] == pytest.approx([0.72, 0.72, -1.16])
    assert every[(1, 2)] == pytest.approx([0.76, 0.84, 0.76])
    assert list(first)[:3] == [(1, 1), (1, 2), (1, 3)]  # order of first appearance


def test_labels_can_be_anything_hashable():
    episodes = [[("start", 0.0), (frozenset({1}), 1.0)], [(None, 2.0)]]
    assert mc_prediction(episodes) == {"start": 1.0, frozenset({1}): 1.0, None: 2.0}


def test_discount_by_hand():
    episode = [("a", 1.0), ("b", 0.0), ("a", 2.0)]
    # gamma = 0.5: G_0 = 1 + 0 + 0.25 * 2 = 1.5, G_1 = 1.0, G_2 = 2.0
    assert mc_prediction([episode], gamma=0.5) == pytest.approx({"a": 1.5, "b": 1.0})
    assert mc_prediction([episode], gamma=0.5, first_visit=False) == pytest.approx({"a": 1.75, "b": 1.0})


@pytest.mark.parametrize("first_visit", [True, False])
def test_running_mean_equals_the_batch_average(first_visit):
    incremental = mc_prediction_incremental(TRIALS, first_visit=first_visit)
    batch = mc_prediction(TRIALS, first_visit=first_visit)
    assert incremental.keys() == batch.keys()
    for state in batch:
        assert incremental[state] == pytest.approx(batch[state], abs=1e-12)


def test_constant_step_size_is_an_exponential_average():
    # alpha = 0.5 from v0 = 0 on the first-visit returns of (1,1): 0.72, 0.72, -1.16
    # 0 -> 0.36 -> 0.54 -> (0.54 - 1.16) / 2 = -0.31
    u = mc_prediction_incremental(TRIALS, alpha=0.5)
    assert u[(1, 1)] == pytest.approx(-0.31, abs=1e-12)
    assert mc_prediction_incremental(TRIALS, alpha=0.5, v0=1.0)[(4, 2)] == pytest.approx(0.0)  # 1 + 0.5 (-1 - 1)


def test_monte_carlo_on_a_deterministic_path_is_exact():
    env = GridWorld(noise=0.0)
    up, right = 0, 1
    policy = np.array([up, right, right, up, up, up, up, right, right, right, up])  # (1,1) up, up, right x 3
    result = mc_policy_evaluation(env, policy, 3, seed=0, progress=False)
    # (1,1) -> (1,2) -> (1,3) -> (2,3) -> (3,3) -> (4,3): 5 steps of -0.04, then +1
    labels = env.state_labels
    expected = {(1, 1): 0.8, (1, 2): 0.84, (1, 3): 0.88, (2, 3): 0.92, (3, 3): 0.96, (4, 3): 1.0}
    for cell, value in expected.items():
        assert result.v[labels.index(cell)] == pytest.approx(value, abs=1e-12)
    assert result.visits[labels.index((2, 1))] == 0 and result.v[labels.index((2, 1))] == 0.0
    assert result.episode_lengths.tolist() == [6, 6, 6]
    assert result.episode_returns == pytest.approx([0.8] * 3)
    assert result.n_steps == 18 and result.n_truncated == 0
    np.testing.assert_allclose(result.history[-1], result.v)


@pytest.mark.parametrize("first_visit", [True, False])
def test_converges_to_the_exact_utilities_of_the_optimal_policy(first_visit):
    env = GridWorld()
    mdp = env.to_mdp(gamma=1.0)
    pi = policy_iteration(mdp).policy
    exact = policy_evaluation_exact(mdp, pi)
    result = mc_policy_evaluation(env, pi, 3000, first_visit=first_visit, seed=1, progress=False)
    visited = result.visits >= 300
    # (1,1), where every episode starts, has 3000 independent returns of standard deviation ~0.4
    assert abs(result.v[0] - exact[0]) < 4 * 0.4 / np.sqrt(3000)
    assert np.max(np.abs(result.v - exact)[visited]) < 0.05
    if first_visit:  # the estimate at (1,1), where episodes start, is the mean of the episodes' returns
        assert result.v[0] == pytest.approx(result.episode_returns.mean(), abs=1e-12)
    else:  # every-visit also counts the returns after slipping back into (1,1), which are shorter
        assert result.v[0] != pytest.approx(result.episode_returns.mean(), abs=1e-6)


def test_truncated_episodes_are_counted_and_their_returns_are_cut():
    env = gym.make("rlcourse/GridWorld-v0", noise=0.0)  # time limit 100
    left = np.full(11, 3)
    result = mc_policy_evaluation(env, left, 2, seed=0, progress=False)
    assert result.n_truncated == 2
    assert result.v[0] == pytest.approx(100 * -0.04)  # pushes against the wall for 100 steps


def test_same_seed_same_result():
    env = GridWorld()
    pi = policy_iteration(env.to_mdp()).policy
    a = mc_policy_evaluation(env, np.full((11, 4), 0.25), 50, seed=7, progress=False)
    b = mc_policy_evaluation(env, np.full((11, 4), 0.25), 50, seed=7, progress=False)
    c = mc_policy_evaluation(env, np.full((11, 4), 0.25), 50, seed=8, progress=False)
    assert np.array_equal(a.history, b.history) and np.array_equal(a.episode_lengths, b.episode_lengths)
    assert not np.array_equal(a.history, c.history)
    assert mc_policy_evaluation(env, pi, 5, seed=np.random.default_rng(3), progress=False).v.shape == (11,)


def test_bad_episodes():
    with pytest.raises(TypeError, match="got a string"):
        mc_prediction("(1,1) -.04")
    with pytest.raises(TypeError, match="use parse_trial"):
        mc_prediction([TRIALS_TEXT[0]])
    with pytest.raises(ValueError, match="episode 0, step 1: expected a \\(state, reward\\) pair"):
        mc_prediction([[("a", 1.0), ("b",)]])
    with pytest.raises(TypeError, match="episode 1, step 0: state \\['a'\\] is not hashable"):
        mc_prediction([[("a", 1.0)], [(["a"], 1.0)]])
    with pytest.raises(TypeError, match="episode 0, step 0: reward must be a number"):
        mc_prediction([[("a", "1")]])
    with pytest.raises(ValueError, match="not finite"):
        mc_prediction([[("a", float("nan"))]])


def test_bad_arguments():
    with pytest.raises(ValueError, match="gamma must be in \\[0, 1\\]"):
        mc_prediction(TRIALS, gamma=1.5)
    with pytest.raises(ValueError, match="alpha must be in \\(0, 1\\]"):
        mc_prediction_incremental(TRIALS, alpha=0.0)
    env = GridWorld()
    with pytest.raises(ValueError, match="n_episodes must be a non-negative integer; got -1"):
        mc_policy_evaluation(env, np.zeros(11, dtype=int), -1, seed=0)
    with pytest.raises(ValueError, match="policy\\[s=3\\] = 7 is not an action index"):
        mc_policy_evaluation(env, np.array([0, 0, 0, 7] + [0] * 7), 1, seed=0)
    with pytest.raises(TypeError, match="observation_space must be Discrete"):
        mc_policy_evaluation(gym.make("Pendulum-v1"), np.zeros(1, dtype=int), 1, seed=0)
