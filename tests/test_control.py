"""Q-learning and SARSA: convergence to the value-iteration policy, the on-/off-policy
targets, the documented exploration, bootstrapping through truncation, reproducibility,
schedules, the vectorised multi-seed learner against the single-run one, and every
bad-input error."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces
from gymnasium.wrappers import TimeLimit, TransformReward
from tabular_env import Tabular

import rlcourse.envs  # noqa: F401  (registers rlcourse/GridWorld-v0)
from rlcourse.control import QUANTILE_LEVELS, q_learning, run_seeds, sarsa
from rlcourse.dp import is_greedy, optimal_actions, value_iteration
from rlcourse.policies import epsilon_greedy, epsilon_greedy_probabilities, greedy_action
from rlcourse.runs import start_run
from rlcourse.schedules import Schedule, as_schedule, constant, exponential, inverse_time, visit_count

LEARNERS = [q_learning, sarsa]


# ----------------------------------------------------------------------
# Small environments with answers in closed form
# ----------------------------------------------------------------------


def one_state(terminates: bool) -> Tabular:
    """Reward 1 for ever in one state (or once, if the step terminates)."""
    return Tabular({0: {0: [(1.0, 0, 1.0, terminates)]}}, [1.0])


def bandit(rewards) -> Tabular:
    """One state; action a pays rewards[a] and ends the episode."""
    return Tabular({0: {a: [(1.0, 0, float(r), True)] for a, r in enumerate(rewards)}}, [1.0])


def fork() -> Tabular:
    """start --(any action, r = 0)--> fork --(action 0: +1, action 1: -1)--> end."""
    return Tabular(
        {
            0: {0: [(1.0, 1, 0.0, False)], 1: [(1.0, 1, 0.0, False)]},
            1: {0: [(1.0, 2, 1.0, True)], 1: [(1.0, 2, -1.0, True)]},
            2: {0: [(1.0, 2, 0.0, True)], 1: [(1.0, 2, 0.0, True)]},
        },
        [1.0, 0.0, 0.0],
    )


# ----------------------------------------------------------------------
# What the learners converge to
# ----------------------------------------------------------------------


def test_q_learning_with_visit_count_steps_reaches_the_value_iteration_policy():
    # gamma = 0.9 (not 1): with gamma = 1, 1/N(s, a) step sizes average in the early, badly
    # wrong bootstrap targets for so long that 3000 episodes are not enough (see the chapter).
    env = gym.make("rlcourse/GridWorld-v0")
    optimal = value_iteration(env.unwrapped.to_mdp(gamma=0.9), tol=1e-12).q
    result = q_learning(env, 3000, alpha="1/N", gamma=0.9, epsilon=0.3, seed=0, progress=False)
    assert is_greedy(result.policy, optimal, atol=1e-9)
    non_terminal = ~env.unwrapped.to_mdp().terminal
    assert (result.visits[non_terminal] > 20).all()  # every pair was tried, many times
    # the greedy policy is right although Q is still some way from Q*
    assert np.abs(result.q - optimal).max() < 0.3


def test_sarsa_learns_the_epsilon_greedy_values_and_q_learning_the_greedy_ones():
    # In the fork, Q*(start, .) = gamma * 1.  SARSA's target follows the epsilon-greedy action at
    # the fork, worth (1 - eps/2) * 1 + (eps/2) * (-1) = 1 - eps, so Q(start, .) -> gamma * (1 - eps).
    gamma, eps = 0.9, 0.5
    q_result = q_learning(fork(), 4000, alpha="1/N", gamma=gamma, epsilon=eps, seed=3, progress=False)
    s_result = sarsa(fork(), 4000, alpha="1/N", gamma=gamma, epsilon=eps, seed=3, progress=False)
    np.testing.assert_allclose(q_result.q[1], [1.0, -1.0])
    np.testing.assert_allclose(s_result.q[1], [1.0, -1.0])
    assert q_result.q[0] == pytest.approx([gamma, gamma], abs=0.01)
    # SARSA's Q(start, a) averages ~2000 targets of +-gamma: standard error ~0.9 * 0.87 / 45 = 0.018
    assert s_result.q[0] == pytest.approx([gamma * (1 - eps)] * 2, abs=4 * 0.018)


@pytest.mark.parametrize("learner", LEARNERS)
def test_visit_count_step_size_makes_q_the_average_of_its_targets(learner):
    # One action, one step per episode, reward drawn at random: Q is the sample mean of the rewards.
    env = Tabular({0: {0: [(0.5, 0, 0.0, True), (0.3, 0, 1.0, True), (0.2, 0, 5.0, True)]}}, [1.0])
    result = learner(env, 500, alpha="1/N", gamma=0.9, epsilon=0.1, seed=0, progress=False)
    assert result.q[0, 0] == pytest.approx(result.episode_returns.mean(), abs=1e-12)
    assert result.visits[0, 0] == 500 == result.n_steps


# ----------------------------------------------------------------------
# Exploration and the tie-break
# ----------------------------------------------------------------------


def _binomial_ok(count: int, n: int, p: float, z: float = 4.0) -> bool:
    return abs(count - n * p) <= z * np.sqrt(n * p * (1 - p))


@pytest.mark.parametrize("learner", LEARNERS)
@pytest.mark.parametrize("eps", [0.1, 0.4])
def test_the_greedy_action_is_taken_with_probability_one_minus_eps_plus_eps_over_a(learner, eps):
    # Action 0 pays 1, the three others 0: once it has been tried it is the unique greedy action.
    n = 4000
    result = learner(bandit([1.0, 0.0, 0.0, 0.0]), n, alpha=0.5, gamma=0.9, epsilon=eps, seed=11, progress=False)
    assert _binomial_ok(int(result.visits[0, 0]), n, 1 - eps + eps / 4)


@pytest.mark.parametrize("learner", LEARNERS)
def test_ties_are_broken_uniformly_at_random(learner):
    # All actions pay 0, so Q stays all zeros and every greedy choice is a four-way tie.
    n = 4000
    result = learner(bandit([0.0] * 4), n, alpha=0.5, gamma=0.9, epsilon=0.0, seed=5, progress=False)
    assert all(_binomial_ok(int(c), n, 0.25) for c in result.visits[0])


def test_epsilon_greedy_frequencies_match_the_documented_probabilities():
    rng = np.random.default_rng(0)
    q = np.array([1.0, 3.0, 3.0, 0.0])
    p = epsilon_greedy_probabilities(q, 0.3)
    np.testing.assert_allclose(p, [0.075, 0.425, 0.425, 0.075])
    n = 20_000
    counts = np.bincount([epsilon_greedy(q, 0.3, rng) for _ in range(n)], minlength=4)
    assert all(_binomial_ok(int(c), n, pa) for c, pa in zip(counts, p))
    assert {greedy_action(np.array([2.0, 1.0, 2.0]), rng) for _ in range(200)} == {0, 2}
    assert greedy_action(np.array([0.0, 5.0, 1.0]), rng) == 1


def test_epsilon_greedy_probabilities_form_a_policy():
    q = np.random.default_rng(1).standard_normal((5, 3)).round(0)  # rounding makes ties
    p = epsilon_greedy_probabilities(q, 0.2)
    np.testing.assert_allclose(p.sum(axis=1), 1.0)
    assert is_greedy(epsilon_greedy_probabilities(q, 0.0), optimal_actions(q))


# ----------------------------------------------------------------------
# Terminated versus truncated
# ----------------------------------------------------------------------


@pytest.mark.parametrize("learner", LEARNERS)
def test_a_time_limit_is_not_a_terminal_state(learner):
    # Reward 1 for ever, cut after each step by a time limit: Q = 1 / (1 - gamma) = 2, not 1.
    cut = TimeLimit(one_state(terminates=False), max_episode_steps=1)
    result = learner(cut, 200, alpha=0.5, gamma=0.5, epsilon=0.0, seed=0, progress=False)
    assert result.q[0, 0] == pytest.approx(2.0, abs=1e-9)
    assert result.episode_lengths.tolist() == [1] * 200
    result = learner(one_state(terminates=True), 200, alpha=0.5, gamma=0.5, epsilon=0.0, seed=0, progress=False)
    assert result.q[0, 0] == pytest.approx(1.0, abs=1e-9)


@pytest.mark.parametrize("learner", ["q_learning", "sarsa"])
def test_the_vectorised_learner_also_bootstraps_through_time_limits(learner):
    runs = run_seeds(
        learner,
        lambda: TimeLimit(one_state(False), max_episode_steps=3),
        4,
        100,
        alpha=0.5,
        gamma=0.5,
        epsilon=0.0,
        progress=False,
    )
    assert runs.vectorised
    np.testing.assert_allclose(runs.q[:, 0, 0], 2.0, atol=1e-9)
    assert (runs.episode_lengths == 3).all() and (runs.episode_returns == 3.0).all()


# ----------------------------------------------------------------------
# Reproducibility and environments
# ----------------------------------------------------------------------


@pytest.mark.parametrize("learner", LEARNERS)
def test_the_same_seed_reproduces_the_run_bit_for_bit(learner):
    kwargs = dict(alpha=0.2, gamma=0.95, epsilon=0.2, progress=False)
    a = learner("FrozenLake-v1", 200, seed=42, **kwargs)
    b = learner(gym.make("FrozenLake-v1"), 200, seed=42, **kwargs)
    c = learner("FrozenLake-v1", 200, seed=43, **kwargs)
    assert np.array_equal(a.q, b.q) and np.array_equal(a.episode_lengths, b.episode_lengths)
    assert np.array_equal(a.episode_returns, b.episode_returns) and a.n_steps == b.n_steps
    assert not np.array_equal(a.episode_lengths, c.episode_lengths)
    # the seeding rule: default_rng(seed) makes the generator, its first draw seeds the environment
    d = learner("FrozenLake-v1", 200, seed=np.random.default_rng(42), **kwargs)
    assert np.array_equal(a.q, d.q)
    assert start_run(42)[1] == int(np.random.default_rng(42).integers(2**32))


def test_the_vectorised_learner_is_reproducible_from_its_seeds():
    kwargs = dict(alpha=0.2, gamma=0.95, epsilon=0.2, progress=False)
    a = run_seeds(sarsa, "FrozenLake-v1", [1, 2, 3], 100, **kwargs)
    b = run_seeds(sarsa, "FrozenLake-v1", [1, 2, 3], 100, **kwargs)
    c = run_seeds(sarsa, "FrozenLake-v1", [1, 2, 4], 100, **kwargs)
    assert np.array_equal(a.q, b.q) and np.array_equal(a.episode_lengths, b.episode_lengths)
    assert not np.array_equal(a.episode_lengths, c.episode_lengths)


@pytest.mark.parametrize(
    ("env_id", "kwargs", "S", "A"),
    [
        ("rlcourse/GridWorld-v0", {}, 11, 4),
        ("FrozenLake-v1", {"map_name": "8x8"}, 64, 4),
        ("CliffWalking-v1", {}, 48, 4),
        ("Taxi-v4", {}, 500, 6),
    ],
)
def test_works_on_the_tabular_environments(env_id, kwargs, S, A):
    env = gym.make(env_id, **kwargs)
    for learner in LEARNERS:
        result = learner(env, 3, alpha=0.5, gamma=0.99, epsilon=0.1, seed=0, progress=False)
        assert result.q.shape == (S, A) and result.policy.shape == (S,)
        assert result.visits.sum() == result.n_steps == result.episode_lengths.sum()
    runs = run_seeds(q_learning, env, 3, 3, alpha=0.5, gamma=0.99, epsilon=0.1, progress=False)
    assert runs.vectorised and runs.q.shape == (3, S, A)
    limit = env.spec.max_episode_steps
    if limit is not None:
        assert runs.episode_lengths.max() <= limit


def test_loop_mode_runs_are_exactly_the_single_runs():
    kwargs = dict(alpha=0.3, gamma=0.9, epsilon=0.2, progress=False)
    runs = run_seeds(sarsa, "rlcourse/GridWorld-v0", [5, 9], 20, vectorised=False, **kwargs)
    assert not runs.vectorised
    for i, seed in enumerate([5, 9]):
        single = sarsa("rlcourse/GridWorld-v0", 20, seed=seed, **kwargs)
        assert np.array_equal(runs.q[i], single.q)
        assert np.array_equal(runs.episode_returns[i], single.episode_returns)


def test_seed_run_statistics():
    runs = run_seeds(q_learning, "FrozenLake-v1", 10, 30, alpha=0.5, gamma=0.9, epsilon=0.5, progress=False)
    np.testing.assert_allclose(runs.mean, runs.episode_returns.mean(axis=0))
    np.testing.assert_allclose(runs.std, runs.episode_returns.std(axis=0, ddof=1))
    np.testing.assert_allclose(runs.sem, runs.std / np.sqrt(10))
    np.testing.assert_allclose(runs.quantile(0.5), np.median(runs.episode_returns, axis=0))
    assert runs.quantiles.shape == (len(QUANTILE_LEVELS), 30)
    np.testing.assert_array_equal(runs.n_steps, runs.episode_lengths.sum(axis=1))
    assert runs.seeds == tuple(range(10)) and runs.n_runs == 10
    with pytest.raises(ValueError, match="level must be one of"):
        runs.quantile(0.3)


def test_other_wrappers_fall_back_to_a_loop():
    make = lambda: TransformReward(gym.make("FrozenLake-v1"), lambda r: 2 * r)  # noqa: E731
    runs = run_seeds(q_learning, make, 2, 5, alpha=0.5, gamma=0.9, epsilon=0.5, progress=False)
    assert not runs.vectorised
    with pytest.raises(ValueError, match="vectorised=True is not possible: the wrapper TransformReward"):
        run_seeds(q_learning, make, 2, 5, alpha=0.5, gamma=0.9, epsilon=0.5, vectorised=True)


# ----------------------------------------------------------------------
# The vectorised learner has the distribution of the single-run learner
# ----------------------------------------------------------------------


def _z(a: np.ndarray, b: np.ndarray) -> float:
    """Two-sample z statistic of the means of a and b (independent samples)."""
    return (a.mean() - b.mean()) / np.sqrt(a.var(ddof=1) / a.size + b.var(ddof=1) / b.size)


@pytest.mark.parametrize("learner", LEARNERS)
def test_vectorised_and_single_runs_agree_in_distribution(learner):
    # Not bit-identical (different random streams, see run_seeds), so compare statistics of
    # many runs: 1000 vectorised runs against 100 single runs, within 4 standard errors.
    env = gym.make("rlcourse/GridWorld-v0")
    kwargs = dict(alpha=0.2, gamma=0.9, epsilon=0.2, progress=False)
    fast = run_seeds(learner, env, range(1000, 2000), 20, **kwargs)
    slow = run_seeds(learner, env, 100, 20, vectorised=False, **kwargs)
    assert fast.vectorised and not slow.vectorised
    for block in range(2):  # the learning curve, in blocks of 10 episodes
        cols = slice(10 * block, 10 * block + 10)
        assert abs(_z(fast.episode_returns[:, cols].mean(1), slow.episode_returns[:, cols].mean(1))) < 4
        assert abs(_z(fast.episode_lengths[:, cols].mean(1), slow.episode_lengths[:, cols].mean(1))) < 4
    assert abs(_z(fast.q.max(axis=2).mean(1), slow.q.max(axis=2).mean(1))) < 4  # the values learned
    assert abs(_z(fast.visits[:, 0, 0] * 1.0, slow.visits[:, 0, 0] * 1.0)) < 4  # exploration of (1,1), up


def test_vectorised_learner_on_the_fork_has_the_on_and_off_policy_limits():
    gamma, eps = 0.9, 0.5
    kw = dict(alpha="1/N", gamma=gamma, epsilon=eps, progress=False)
    q_runs = run_seeds(q_learning, fork(), 100, 2000, **kw)
    s_runs = run_seeds(sarsa, fork(), 100, 2000, **kw)
    assert q_runs.vectorised and s_runs.vectorised
    assert q_runs.q[:, 0].mean() == pytest.approx(gamma, abs=0.005)
    # 100 runs x ~1000 targets per entry: standard error ~0.002; the first targets, taken
    # before Q(fork, .) is known, bias the average down by ~0.008 after 2000 episodes.
    assert s_runs.q[:, 0].mean() == pytest.approx(gamma * (1 - eps), abs=0.015)


# ----------------------------------------------------------------------
# Schedules
# ----------------------------------------------------------------------


def test_schedule_values_by_hand():
    assert constant(0.3).value(5, 9) == 0.3
    assert exponential(1.0, 0.5).value(3, 1) == 0.125
    assert exponential(1.0, 0.5, minimum=0.2).value(3, 1) == 0.2
    assert inverse_time(0.5, 2.0).value(2, 1) == 0.1  # 0.5 / (1 + 2 * 2)
    assert visit_count().value(0, 8) == 0.125
    assert visit_count(power=0.5).value(0, 16) == 0.25
    np.testing.assert_allclose(visit_count().value(0, np.array([1, 2, 3])), [1.0, 0.5, 1 / 3])
    np.testing.assert_allclose(constant(0.1).value(np.arange(3), 1), [0.1] * 3)
    assert as_schedule("1/N", "alpha", allow_zero=False) == visit_count()
    assert as_schedule("1/t", "epsilon", allow_zero=True).value(3, 1) == 0.25


def test_robbins_monro_partial_sums():
    # 1/N: the sum of steps grows like log n (diverges), the sum of squares stays below pi^2/6.
    n = np.arange(1, 100_001)
    steps = visit_count().value(0, n)
    assert steps.sum() > np.log(n[-1]) and (steps**2).sum() < np.pi**2 / 6
    # an exponential decay has a finite total: initial / (1 - decay)
    assert exponential(1.0, 0.9).value(np.arange(10_000), 1).sum() == pytest.approx(10.0)


def test_an_exponential_epsilon_schedule_reduces_exploration_per_episode():
    # epsilon_k = 0.9 ** k: in the bandit the non-greedy actions are taken only early on.
    result = q_learning(
        bandit([1.0, 0.0, 0.0]), 300, alpha=0.5, gamma=0.9, epsilon=exponential(1.0, 0.9), seed=0, progress=False
    )
    expected_random = sum(0.9**k * 2 / 3 for k in range(300))  # ~6.7 non-greedy choices
    assert result.visits[0, 1:].sum() < expected_random + 4 * np.sqrt(expected_random) + 3


# ----------------------------------------------------------------------
# Bad input
# ----------------------------------------------------------------------


class BoxAction(gym.Env):
    observation_space = spaces.Discrete(2)
    action_space = spaces.Box(-1.0, 1.0, shape=(1,))


GOOD = dict(alpha=0.1, gamma=0.9, epsilon=0.1, seed=0)


@pytest.mark.parametrize("learner", LEARNERS)
@pytest.mark.parametrize(
    ("env", "change", "error", "message"),
    [
        ("Pendulum-v1", {}, TypeError, "env.observation_space must be Discrete .* has Box"),
        (BoxAction(), {}, TypeError, "env.action_space must be Discrete \\(integer actions"),
        ("FrozenLake-v1", {"alpha": 0.0}, ValueError, "alpha must be in \\(0, 1\\]; got 0.0"),
        ("FrozenLake-v1", {"alpha": 1.01}, ValueError, "alpha must be in \\(0, 1\\]; got 1.01"),
        ("FrozenLake-v1", {"alpha": "1/n"}, ValueError, "alpha: unknown schedule name '1/n'"),
        ("FrozenLake-v1", {"alpha": exponential(2.0, 0.9)}, ValueError, "alpha must be in \\(0, 1\\]; the schedule"),
        ("FrozenLake-v1", {"alpha": None}, TypeError, "alpha must be a number in \\(0, 1\\], a Schedule"),
        ("FrozenLake-v1", {"epsilon": -0.1}, ValueError, "epsilon must be in \\[0, 1\\]; got -0.1"),
        ("FrozenLake-v1", {"epsilon": 1.5}, ValueError, "epsilon must be in \\[0, 1\\]; got 1.5"),
        ("FrozenLake-v1", {"epsilon": "greedy"}, ValueError, "epsilon: unknown schedule name 'greedy'"),
        ("FrozenLake-v1", {"gamma": 1.2}, ValueError, "gamma must be in \\[0, 1\\]; got 1.2"),
        ("FrozenLake-v1", {"seed": -1}, TypeError, "seed must be a numpy.random.Generator or a non-negative int seed"),
        ("FrozenLake-v1", {"q0": float("nan")}, ValueError, "q0 must be a finite number; got nan"),
        ("FrozenLake-v1", {"q0": "0"}, TypeError, "q0 must be a number; got '0'"),
        ("NoSuchEnv-v0", {}, gym.error.NameNotFound, "NoSuchEnv"),
        (3, {}, TypeError, "env must be a gymnasium.Env or an environment id"),
    ],
)
def test_bad_input_is_named(learner, env, change, error, message):
    with pytest.raises(error, match=message):
        learner(env, 1, **{**GOOD, **change})


@pytest.mark.parametrize("learner", LEARNERS)
def test_a_negative_episode_count_is_named(learner):
    with pytest.raises(ValueError, match="n_episodes must be a non-negative integer; got -5"):
        learner("FrozenLake-v1", -5, **GOOD)
    with pytest.raises(ValueError, match="n_episodes must be a non-negative integer; got 2.5"):
        learner("FrozenLake-v1", 2.5, **GOOD)
    assert learner("FrozenLake-v1", 0, **GOOD).episode_returns.shape == (0,)


def test_bad_run_seeds_arguments():
    good = dict(alpha=0.1, gamma=0.9, epsilon=0.1, progress=False)
    with pytest.raises(ValueError, match="learner must be one of \\['q_learning', 'sarsa'\\]"):
        run_seeds("expected_sarsa", "FrozenLake-v1", 2, 1, **good)
    with pytest.raises(ValueError, match="learner must be rlcourse.control.q_learning or sarsa"):
        run_seeds(print, "FrozenLake-v1", 2, 1, **good)
    with pytest.raises(ValueError, match="seeds must be a positive number of runs"):
        run_seeds(q_learning, "FrozenLake-v1", 0, 1, **good)
    with pytest.raises(ValueError, match="seeds must be a non-empty sequence of non-negative ints"):
        run_seeds(q_learning, "FrozenLake-v1", [], 1, **good)
    with pytest.raises(ValueError, match="n_episodes must be a non-negative integer; got -1"):
        run_seeds(q_learning, "FrozenLake-v1", 2, -1, **good)
    with pytest.raises(ValueError, match="epsilon must be in \\[0, 1\\]; got 2"):
        run_seeds(sarsa, "FrozenLake-v1", 2, 1, alpha=0.1, gamma=0.9, epsilon=2)


def test_bad_schedules_are_named():
    with pytest.raises(ValueError, match="unknown schedule kind 'linear'"):
        Schedule("linear", 1.0)
    with pytest.raises(ValueError, match="needs 0 < decay <= 1"):
        exponential(1.0, 1.5)
    with pytest.raises(ValueError, match="needs power > 0"):
        visit_count(power=0.0)
    with pytest.raises(ValueError, match="needs 0 <= minimum <= initial"):
        inverse_time(0.5, minimum=0.8)
    with pytest.raises(TypeError, match="Schedule initial must be a number"):
        Schedule("constant", "0.1")


@pytest.mark.parametrize("epsilon", [exponential(1.0, 0.9), "1/N"])
def test_vectorised_and_single_runs_agree_with_decaying_exploration(epsilon):
    # In the bandit, action 0 (reward 1) is greedy once tried; count the other choices.  Until
    # it is first tried all values are tied at 0 and every choice is uniform (2 wrong ones
    # expected, ~3 steps); after that each step explores with probability epsilon_n and then
    # picks a wrong action 2 times in 3.  Both implementations must give the same mean.
    kw = dict(alpha=0.5, gamma=0.9, epsilon=epsilon, progress=False)
    fast = run_seeds(q_learning, bandit([1.0, 0.0, 0.0]), 400, 300, **kw)
    slow = run_seeds(q_learning, bandit([1.0, 0.0, 0.0]), 100, 300, vectorised=False, **kw)
    a = fast.visits[:, 0, 1:].sum(axis=1) * 1.0
    b = slow.visits[:, 0, 1:].sum(axis=1) * 1.0
    assert abs(_z(a, b)) < 4
    n = np.arange(4, 301)  # steps after the (about 3) tied ones
    eps_n = 0.9 ** (n - 1) if isinstance(epsilon, Schedule) else 1 / n
    expected = 2 + 2 / 3 * eps_n.sum()
    assert abs(a.mean() - expected) < 0.15 * expected


@pytest.mark.parametrize("learner", LEARNERS)
def test_snapshots_of_q(learner):
    kw = dict(alpha=0.5, gamma=0.9, epsilon=0.3, progress=False)
    full = learner("FrozenLake-v1", 40, seed=2, snapshots=[40, 0, 15], **kw)
    assert full.snapshot_episodes == (0, 15, 40)
    assert (full.q_snapshots[0] == 0.0).all()
    assert np.array_equal(full.q_snapshots[1], learner("FrozenLake-v1", 15, seed=2, **kw).q)
    assert np.array_equal(full.q_snapshots[2], full.q)
    runs = run_seeds(learner, "FrozenLake-v1", 6, 40, snapshots=[0, 15, 40], **kw)
    assert runs.q_snapshots.shape == (6, 3, 16, 4)
    assert np.array_equal(runs.q_snapshots[:, 2], runs.q) and (runs.q_snapshots[:, 0] == 0).all()
    with pytest.raises(ValueError, match="snapshots must be episode counts in 0..n_episodes = 40; got \\[41\\]"):
        learner("FrozenLake-v1", 40, seed=2, snapshots=[41], **kw)
