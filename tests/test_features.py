"""Features of (s, a) and linear Q-learning: the lecture's grid features by their formula, the
intended moves against the noise-free model, one-hot linear Q-learning equal to tabular
Q-learning after every single update, the semi-gradient update against a replay of the same
transitions, bootstrapping through truncation in closed form, a realisable Q*, and every
bad-input error."""

import sys

import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces
from gymnasium.wrappers import TimeLimit

import rlcourse.envs  # noqa: F401  (registers the ids)
from rlcourse.control import q_learning
from rlcourse.dp import optimal_actions, value_iteration
from rlcourse.envs import GridWorld, Pendulum
from rlcourse.examples import russell_norvig_4x3
from rlcourse.features import (
    Features,
    check_weights,
    cross_actions,
    grid_cell_features,
    grid_features,
    intended_cells,
    one_hot_features,
)
from rlcourse.linear_q import linear_q_learning
from rlcourse.regression import least_squares
from rlcourse.schedules import exponential

LABELS_4X3 = [(1, 1), (2, 1), (3, 1), (4, 1), (1, 2), (3, 2), (4, 2), (1, 3), (2, 3), (3, 3), (4, 3)]


# ----------------------------------------------------------------------
# Small environments with answers in closed form
# ----------------------------------------------------------------------


class OneState(gym.Env):
    """One state, one action, reward 1 per step; the step terminates or not."""

    observation_space = spaces.Discrete(1)
    action_space = spaces.Discrete(1)

    def __init__(self, terminates: bool):
        self.terminates = terminates

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        return 0, {}

    def step(self, action):
        return 0, 1.0, self.terminates, False, {}


class Recorder(gym.Wrapper):
    """Records every transition, and the learner's Q *before* each step (read from the caller's frame).

    The learner calls ``env.step`` from its own loop, so ``sys._getframe(1)`` is the learner's
    frame: ``q`` is the table of ``control.q_learning``, ``w`` the weights of ``linear_q_learning``.
    """

    def __init__(self, env, q_of: str | Features | None = None):
        super().__init__(env)
        self.q_of = q_of  # "q": the caller's table; a Features: F @ (the caller's w); None: no Q
        self.transitions = []
        self.q_before = []

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        self.s = int(obs)
        return obs, info

    def step(self, action):
        if self.q_of is not None:
            caller = sys._getframe(1).f_locals
            q = caller["q"] if isinstance(self.q_of, str) else self.q_of.q(caller["w"])
            self.q_before.append(np.array(q, copy=True))
        obs, r, terminated, truncated, info = self.env.step(action)
        self.transitions.append((self.s, int(action), float(r), int(obs), bool(terminated), bool(truncated)))
        self.s = int(obs)
        return obs, r, terminated, truncated, info


# ----------------------------------------------------------------------
# Features
# ----------------------------------------------------------------------


def test_q_is_the_feature_array_times_the_weights():
    rng = np.random.default_rng(0)
    F = rng.standard_normal((5, 3, 4))
    w = rng.standard_normal(4)
    features = Features(F, ("a", "b", "c", "d"))
    np.testing.assert_allclose(features.q(w), np.einsum("sad,d->sa", F, w), rtol=1e-14)
    # the design matrix has its rows in the order of q.ravel()
    np.testing.assert_allclose(features.matrix @ w, features.q(w).ravel(), rtol=1e-14)
    assert np.array_equal(features(3, 2), F[3, 2])
    assert not features.F.flags.writeable
    F[0, 0, 0] = 99.0  # the Features holds its own copy
    assert features.F[0, 0, 0] != 99.0


def test_one_hot_features_are_the_table():
    features = one_hot_features(4, 3)
    assert features.F.shape == (4, 3, 12)
    assert (features.F.sum(axis=2) == 1).all()
    w = np.arange(12.0) - 5
    assert np.array_equal(features.q(w), w.reshape(4, 3))
    # least squares in the one-hot span reproduces any table exactly
    q = np.random.default_rng(1).standard_normal((4, 3))
    np.testing.assert_allclose(features.q(least_squares(features.matrix, q.ravel())), q, atol=1e-12)


def test_cross_actions_gives_each_action_its_own_weights():
    phi = np.array([[1.0, 2.0, -1.0], [1.0, 0.5, 3.0]])
    features = cross_actions(phi, 2, names=("1", "x", "y"), action_labels=("left", "right"))
    assert features.names == ("1 | left", "x | left", "y | left", "1 | right", "x | right", "y | right")
    w = np.array([1.0, 2.0, 3.0, -1.0, 0.0, 4.0])
    expected = np.stack([phi @ w[:3], phi @ w[3:]], axis=1)
    np.testing.assert_allclose(features.q(w), expected)


def test_the_lecture_grid_features_by_their_formula():
    phi, names = grid_cell_features(LABELS_4X3)
    assert names == ("1", "x", "y", "distance to goal")
    for (x, y), row in zip(LABELS_4X3, phi):
        np.testing.assert_allclose(row, [1.0, x, y, np.sqrt((x - 4) ** 2 + (y - 3) ** 2)], rtol=1e-15)
    assert phi[10, 3] == 0.0  # the goal (4,3) itself
    phi, names = grid_cell_features(LABELS_4X3, goal=(1, 1), pit=(4, 2))
    assert names[-1] == "pit" and phi[:, 4].tolist() == [0.0] * 6 + [1.0] + [0.0] * 4
    np.testing.assert_allclose(phi[10, 3], np.sqrt(13))


def test_intended_cells_agree_with_the_noise_free_model():
    # Without noise every move is deterministic: the model's successor is the intended cell.
    mdp = russell_norvig_4x3(noise=0.0)
    cells = intended_cells(mdp.state_labels, mdp.action_labels, mdp.terminal)
    P = mdp.to_dense().P
    for s in np.flatnonzero(~mdp.terminal):
        assert cells[s].tolist() == np.argmax(P[s], axis=1).tolist()
    assert (cells[mdp.terminal] == np.flatnonzero(mdp.terminal)[:, None]).all()
    # walls: from (1,2) "right" runs into the blocked (2,2); from (3,1) "down" into the edge
    s12, s31 = mdp.state_index((1, 2)), mdp.state_index((3, 1))
    assert cells[s12, mdp.action_labels.index("right")] == s12
    assert cells[s31, mdp.action_labels.index("down")] == s31


@pytest.mark.parametrize("pit", [None, (4, 2)])
def test_grid_features_of_each_kind(pit):
    env = GridWorld()
    mdp = russell_norvig_4x3()
    phi, names = grid_cell_features(mdp.state_labels, pit=pit)
    k = len(names)
    nxt = intended_cells(mdp.state_labels, mdp.action_labels, mdp.terminal)

    f = grid_features(env, pit=pit)
    assert f.names == names and np.array_equal(f.F, phi[nxt])
    # the same from the MDP and through gymnasium's wrappers
    assert np.array_equal(grid_features(mdp, pit=pit).F, f.F)
    assert np.array_equal(grid_features(gym.make("rlcourse/GridWorld-v0"), pit=pit).F, f.F)

    per_action = grid_features(env, kind="per_action", pit=pit)
    assert per_action.dim == 4 * k and per_action.names[k] == f"1 | {mdp.action_labels[1]}"
    w = np.arange(4.0 * k)
    np.testing.assert_allclose(per_action.q(w), np.stack([phi @ w[a * k : (a + 1) * k] for a in range(4)], axis=1))

    state = grid_features(env, kind="state", pit=pit)
    q = state.q(np.arange(1.0, k + 1))
    assert optimal_actions(q).all()  # the lecture's formula taken literally: every action ties


def test_least_squares_in_the_feature_span_is_the_best_possible_fit():
    # The projection of Q* onto the span of the features beats any other weights, and a
    # richer span (the pit indicator added) fits at least as well.
    mdp = russell_norvig_4x3()
    q_star = value_iteration(mdp, tol=1e-12).q
    rng = np.random.default_rng(0)
    errors = []
    for pit in (None, (4, 2)):
        f = grid_features(mdp, pit=pit)
        w = least_squares(f.matrix, q_star.ravel())
        best = np.sum((f.q(w) - q_star) ** 2)
        for _ in range(20):
            assert np.sum((f.q(w + 0.01 * rng.standard_normal(f.dim)) - q_star) ** 2) > best
        # the residual is orthogonal to every feature (normal equations)
        np.testing.assert_allclose(f.matrix.T @ (f.q(w) - q_star).ravel(), 0.0, atol=1e-10)
        errors.append(best)
    assert errors[1] < errors[0]


# ----------------------------------------------------------------------
# Linear Q-learning with one-hot features is tabular Q-learning
# ----------------------------------------------------------------------


def _env_cases():
    return [
        ("rlcourse/GridWorld-v0", dict(alpha=0.3, gamma=1.0, epsilon=0.2), 0.0, 60),
        ("rlcourse/GridWorld-v0", dict(alpha="1/N", gamma=0.9, epsilon="1/t"), 0.5, 60),
        ("FrozenLake-v1", dict(alpha=0.1, gamma=0.99, epsilon=exponential(1.0, 0.97, 0.05)), 0.0, 150),
        ("CliffWalking-v1", dict(alpha=0.5, gamma=0.95, epsilon=0.1), -1.0, 20),
    ]


@pytest.mark.parametrize(("env_id", "kwargs", "q0", "n_episodes"), _env_cases())
def test_one_hot_linear_q_learning_equals_tabular_q_learning_after_every_update(env_id, kwargs, q0, n_episodes):
    tab_env = Recorder(gym.make(env_id), "q")
    S, A = tab_env.observation_space.n, tab_env.action_space.n
    features = one_hot_features(S, A)
    lin_env = Recorder(gym.make(env_id), features)
    tab = q_learning(tab_env, n_episodes, seed=7, q0=q0, progress=False, **kwargs)
    lin = linear_q_learning(lin_env, features, n_episodes, seed=7, w0=q0, progress=False, **kwargs)

    # the same transitions, and Q identical (bit for bit) before every step and at the end
    assert lin_env.transitions == tab_env.transitions
    assert len(tab_env.q_before) == tab.n_steps > n_episodes
    for t, (q_tab, q_lin) in enumerate(zip(tab_env.q_before, lin_env.q_before)):
        assert np.array_equal(q_tab, q_lin), f"Q differs before step {t}"
    assert np.array_equal(lin.q, tab.q) and np.array_equal(lin.w.reshape(S, A), tab.q)
    assert np.array_equal(lin.policy, tab.policy) and np.array_equal(lin.visits, tab.visits)
    assert np.array_equal(lin.episode_returns, tab.episode_returns)
    assert np.array_equal(lin.episode_lengths, tab.episode_lengths) and lin.n_steps == tab.n_steps


def test_one_hot_runs_agree_for_every_episode_count():
    kwargs = dict(alpha=0.2, gamma=0.95, epsilon=0.3, seed=3, progress=False)
    features = one_hot_features(16, 4)
    for n in range(0, 25, 4):
        assert np.array_equal(
            linear_q_learning("FrozenLake-v1", features, n, **kwargs).q, q_learning("FrozenLake-v1", n, **kwargs).q
        )


# ----------------------------------------------------------------------
# The semi-gradient update
# ----------------------------------------------------------------------


def _replay(transitions, F, alpha, gamma, w0=0.0):
    """The semi-gradient update written out from scratch, over recorded transitions."""
    w = np.full(F.shape[2], w0)
    for s, a, r, s_next, terminated, _truncated in transitions:
        target = r if terminated else r + gamma * np.max(F[s_next] @ w)
        w = w + alpha * (target - F[s, a] @ w) * F[s, a]
    return w


@pytest.mark.parametrize("kind", ["next_cell", "per_action"])
def test_the_update_matches_a_replay_of_the_same_transitions(kind):
    # A short time limit makes both kinds of episode end occur: exits (terminated) and cuts
    # (truncated, bootstrapped).
    env = Recorder(TimeLimit(GridWorld(), max_episode_steps=6))
    features = grid_features(env, kind=kind, pit=(4, 2))
    result = linear_q_learning(env, features, 200, alpha=0.01, gamma=0.9, epsilon=0.3, seed=1, progress=False)
    ends = [t[4:] for t in env.transitions]
    assert (True, False) in ends and (False, True) in ends
    np.testing.assert_allclose(result.w, _replay(env.transitions, features.F, 0.01, 0.9), rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(result.q, features.q(result.w), rtol=1e-15)
    # ... and not a replay that (wrongly) stops bootstrapping at a time limit
    cut_as_end = [(s, a, r, s2, term or trunc, trunc) for s, a, r, s2, term, trunc in env.transitions]
    assert not np.allclose(result.w, _replay(cut_as_end, features.F, 0.01, 0.9))


def test_a_time_limit_is_not_a_terminal_state():
    # One feature f = 2, reward 1 for ever.  Each episode is one update of Q = 2w:
    # terminated: Q <- Q + 4 alpha (1 - Q),             Q_n = 1 - (1 - 4 alpha)^n
    # truncated:  Q <- Q + 4 alpha (1 + (gamma - 1) Q), Q_n = (1 - (1 - 4 alpha (1 - gamma))^n) / (1 - gamma)
    alpha, gamma, n = 0.05, 0.5, 30
    F = np.full((1, 1, 1), 2.0)
    ended = linear_q_learning(OneState(True), F, n, alpha=alpha, gamma=gamma, epsilon=0.0, seed=0, progress=False)
    assert ended.q[0, 0] == pytest.approx(1 - (1 - 4 * alpha) ** n, rel=1e-12)
    cut = TimeLimit(OneState(False), max_episode_steps=1)
    cut_result = linear_q_learning(cut, F, n, alpha=alpha, gamma=gamma, epsilon=0.0, seed=0, progress=False)
    assert cut_result.q[0, 0] == pytest.approx((1 - (1 - 4 * alpha * (1 - gamma)) ** n) / (1 - gamma), rel=1e-12)
    assert cut_result.episode_lengths.tolist() == [1] * n


def test_a_feature_set_that_contains_q_star_learns_q_star():
    # The single feature f(s, a) = Q*(s, a): Q_w = w Q* satisfies the Bellman optimality equation
    # exactly at w = 1, and the expected semi-gradient step pulls w towards it.
    env = gym.make("rlcourse/GridWorld-v0")
    q_star = value_iteration(env.unwrapped.to_mdp(gamma=0.9), tol=1e-12).q
    result = linear_q_learning(
        env, q_star[:, :, None], 3000, alpha=0.05, gamma=0.9, epsilon=0.3, seed=0, progress=False
    )
    assert result.w[0] == pytest.approx(1.0, abs=0.03)
    np.testing.assert_array_equal(result.policy, np.argmax(q_star, axis=1))


def test_the_lecture_features_with_the_pit_learn_the_way_to_the_exit():
    env = gym.make("rlcourse/GridWorld-v0")
    features = grid_features(env, pit=(4, 2))
    result = linear_q_learning(env, features, 1000, alpha=0.002, gamma=1.0, epsilon=0.2, seed=0, progress=False)
    up, right = 0, 1
    route = [(1, 1), (1, 2), (1, 3), (2, 3), (3, 3)]
    expected = [up, up, right, right, right]
    labels = env.unwrapped.state_labels
    assert [int(result.policy[labels.index(c)]) for c in route] == expected
    assert result.w[4] < 0  # the pit indicator has learned a negative weight


def test_function_features_give_the_same_run_as_the_array():
    env_kwargs = dict(alpha=0.01, gamma=0.9, epsilon=0.2, seed=4, progress=False)
    features = grid_features(GridWorld(), kind="per_action")
    from_array = linear_q_learning(gym.make("rlcourse/GridWorld-v0"), features, 50, **env_kwargs)
    calls = []

    def phi(s, a):
        calls.append((s, a))
        return features.F[s, a].tolist()

    from_function = linear_q_learning(gym.make("rlcourse/GridWorld-v0"), phi, 50, **env_kwargs)
    assert np.array_equal(from_function.w, from_array.w)
    assert np.array_equal(from_function.q, from_array.q)
    assert len(calls) > 2 * from_array.n_steps  # evaluated on the fly


def test_snapshots_and_frozen_result():
    env = gym.make("rlcourse/GridWorld-v0")
    features = grid_features(env)
    kw = dict(alpha=0.01, gamma=1.0, epsilon=0.2, seed=0, progress=False)
    result = linear_q_learning(env, features, 30, snapshots=[30, 0, 10], **kw)
    assert result.snapshot_episodes == (0, 10, 30) and result.w_snapshots.shape == (3, 4)
    assert (result.w_snapshots[0] == 0).all() and np.array_equal(result.w_snapshots[2], result.w)
    assert np.array_equal(result.w_snapshots[1], linear_q_learning(env, features, 10, **kw).w)
    np.testing.assert_allclose(result.q_snapshots[1], features.q(result.w_snapshots[1]), rtol=1e-15)
    assert np.array_equal(result.q_snapshots[2], result.q)
    for array in (result.w, result.q, result.policy, result.visits, result.episode_returns, result.w_snapshots):
        assert not array.flags.writeable
    with pytest.raises(ValueError, match="snapshots must be episode counts in 0..n_episodes = 30; got \\[31\\]"):
        linear_q_learning(env, features, 30, snapshots=[31], **kw)


def test_divergence_is_reported():
    # Q = 100 w with alpha = 1: each update multiplies the error by 1 - 10^4.
    F = np.full((1, 1, 1), 100.0)
    with pytest.raises(FloatingPointError, match="diverged in episode .*smaller alpha"):
        linear_q_learning(
            TimeLimit(OneState(False), 1), F, 500, alpha=1.0, gamma=0.9, epsilon=0.0, seed=0, progress=False
        )


# ----------------------------------------------------------------------
# Bad input
# ----------------------------------------------------------------------


def test_bad_features_are_named():
    with pytest.raises(ValueError, match=r"F\[1, 0, 2\] \(state 1, action 0, feature 'c'\) is inf"):
        F = np.zeros((2, 2, 3))
        F[1, 0, 2] = np.inf
        Features(F, ("a", "b", "c"))
    with pytest.raises(ValueError, match=r"F must have shape \(S, A, d\).*got shape \(2, 3\)"):
        Features(np.zeros((2, 3)), ("a",))
    with pytest.raises(ValueError, match="F must be a numeric array"):
        Features([[["x"]]], ("a",))
    with pytest.raises(ValueError, match="names must give one name per feature: 3 names"):
        Features(np.zeros((1, 1, 3)), ("a", "b"))
    with pytest.raises(ValueError, match="names must give one name per feature"):
        Features(np.zeros((1, 1, 3)), "abc")
    with pytest.raises(ValueError, match=r"w must have shape \(3,\), one weight per feature; got shape \(2,\)"):
        Features(np.zeros((1, 1, 3)), ("a", "b", "c")).q([1.0, 2.0])
    with pytest.raises(ValueError, match="w must be finite"):
        check_weights([1.0, np.nan], 2)
    with pytest.raises(ValueError, match="n_states must be an integer >= 1; got 0"):
        one_hot_features(0, 2)
    with pytest.raises(ValueError, match="n_actions must be an integer >= 1; got 2.5"):
        one_hot_features(2, 2.5)
    with pytest.raises(ValueError, match=r"phi must have shape \(S, k\)"):
        cross_actions(np.zeros(3), 2)
    with pytest.raises(ValueError, match=r"names must have one name per state feature \(2\); got 1"):
        cross_actions(np.zeros((3, 2)), 2, names=("a",))
    with pytest.raises(ValueError, match="action_labels must have 2 entries; got 3"):
        cross_actions(np.zeros((3, 2)), 2, action_labels=("a", "b", "c"))


def test_bad_grid_input_is_named():
    with pytest.raises(ValueError, match=r"pit \(2, 2\) is not one of the cells"):
        grid_cell_features(LABELS_4X3, pit=(2, 2))  # the blocked cell
    with pytest.raises(ValueError, match="goal must be a pair of finite numbers"):
        grid_cell_features(LABELS_4X3, goal=(4, np.nan))
    with pytest.raises(ValueError, match="labels must be \\(column, row\\) pairs of integers"):
        grid_cell_features([(1.5, 2.0)])
    with pytest.raises(ValueError, match="action_labels must be directions"):
        intended_cells(LABELS_4X3, ("up", "jump"))
    with pytest.raises(ValueError, match=r"terminal must have shape \(11,\)"):
        intended_cells(LABELS_4X3, ("up",), terminal=[True])
    with pytest.raises(ValueError, match="kind must be 'next_cell', 'per_action' or 'state'; got 'afterstate'"):
        grid_features(GridWorld(), kind="afterstate")
    with pytest.raises(TypeError, match="world must be a grid world .* got Pendulum"):
        grid_features(Pendulum())
    with pytest.raises(ValueError, match="world must have \\(column, row\\) state labels"):
        grid_features(_frozen_lake_mdp())


def _frozen_lake_mdp():
    from rlcourse.mdp import TabularMDP

    return TabularMDP.from_gymnasium(gym.make("FrozenLake-v1"), 0.9)


class BoxActions(gym.Env):
    observation_space = spaces.Discrete(2)
    action_space = spaces.Box(-1.0, 1.0, (1,))


@pytest.mark.parametrize(
    ("env", "features", "error", "message"),
    [
        (Pendulum(), np.zeros((1, 3, 2)), TypeError, "observation_space must be Discrete"),
        (BoxActions(), np.zeros((2, 1, 2)), TypeError, "action_space must be Discrete"),
        (
            GridWorld(),
            np.zeros((11, 3, 2)),
            ValueError,
            r"features have shape \(11, 3, 2\) but the environment has 11 states and 4 actions",
        ),
        (GridWorld(), np.zeros((11, 4)), ValueError, r"features must have shape \(S, A, d\) = \(11, 4, d\)"),
        (GridWorld(), np.full((11, 4, 2), np.nan), ValueError, r"features must be finite; F\[0, 0, 0\]"),
        (GridWorld(), "features", ValueError, "features must be a Features, an array of shape"),
        (
            GridWorld(),
            lambda s, a: [1.0] * (1 + (s + a) % 2),
            ValueError,
            r"features\(s=0, a=1\) must return a vector of length d = 1 \(the length of features\(0, 0\)\)",
        ),
        (
            GridWorld(),
            lambda s, a: [1.0, np.nan if a == 2 else 0.0],
            ValueError,
            r"features\(s=0, a=2\) must be finite",
        ),
        (GridWorld(), lambda s, a: "ab", ValueError, r"features\(s=0, a=0\) must return a numeric vector"),
        (GridWorld(), lambda s, a: [[1.0]], ValueError, r"must return a vector of length d >= 1; got shape \(1, 1\)"),
    ],
)
def test_bad_learner_input_is_named(env, features, error, message):
    with pytest.raises(error, match=message):
        linear_q_learning(env, features, 2, alpha=0.1, gamma=0.9, epsilon=0.1, seed=0, progress=False)


def test_bad_learner_arguments_are_named():
    features = grid_features(GridWorld())
    kw = dict(alpha=0.1, gamma=0.9, epsilon=0.1, seed=0, progress=False)
    with pytest.raises(ValueError, match=r"w0 must have shape \(4,\), one weight per feature; got shape \(3,\)"):
        linear_q_learning(GridWorld(), features, 2, w0=[0.0, 0.0, 0.0], **kw)
    with pytest.raises(ValueError, match="w0 must be finite"):
        linear_q_learning(GridWorld(), features, 2, w0=np.inf, **kw)
    with pytest.raises(ValueError, match="alpha must be in \\(0, 1\\]; got 0"):
        linear_q_learning(GridWorld(), features, 2, **{**kw, "alpha": 0})
    with pytest.raises(ValueError, match="gamma must be in \\[0, 1\\]"):
        linear_q_learning(GridWorld(), features, 2, **{**kw, "gamma": 1.5})
    with pytest.raises(ValueError, match="n_episodes must be a non-negative integer"):
        linear_q_learning(GridWorld(), features, -1, **kw)
    with pytest.raises(TypeError, match="seed must be a numpy.random.Generator or a non-negative int seed"):
        linear_q_learning(GridWorld(), features, 2, **{**kw, "seed": -1})
