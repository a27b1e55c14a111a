"""Tests of the pendulum: physics, the Gymnasium API, the discretised MDP, the swing-up."""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import rlcourse.envs  # noqa: F401  (registers the environments)
from rlcourse.dp import value_iteration
from rlcourse.envs import PENDULUM_ID
from rlcourse.envs.pendulum import (
    CONTROLS,
    Pendulum,
    TabularPendulum,
    animate,
    animation_html,
    cell_state,
    discretised_mdp,
    nearest_cell,
    omega_grid,
    pendulum_cost,
    pendulum_energy,
    pendulum_step,
    theta_grid,
)
from rlcourse.mdp import TabularMDP

G = 9.81


def simulate(theta, omega, n_steps, **kwargs):
    """Uncontrolled trajectory of pendulum_step (batched over the initial states)."""
    th, om = np.asarray(theta, float), np.asarray(omega, float)
    out = [(th, om)]
    for _ in range(n_steps):
        th, om = pendulum_step(th, om, 0.0, **kwargs)
        out.append((th, om))
    return np.array([o[0] for o in out]), np.array([o[1] for o in out])


def circular_difference(a, b):
    """a - b wrapped to [-pi, pi)."""
    return np.mod(np.asarray(a) - np.asarray(b) + np.pi, 2 * np.pi) - np.pi


# ----------------------------------------------------------------------
# Physics
# ----------------------------------------------------------------------

# Amplitudes whose speed stays below the 6 rad/s clip: E = g (1 - cos 2.5) = 17.67 < 18.
AMPLITUDES = np.array([0.5, 2.0, 2.5])


def test_energy_is_conserved_with_a_tiny_step():
    # h = dt / substeps = 1e-4 over 10 s (10 000 steps): relative error below 5e-4.
    th, om = simulate(AMPLITUDES, np.zeros(3), 10_000, dt=1e-3, substeps=10)
    E = pendulum_energy(th, om)
    E0 = G * (1 - np.cos(AMPLITUDES))
    assert np.max(np.abs(E - E0) / E0) < 5e-4


def test_energy_error_stays_bounded_at_the_default_step():
    # Symplectic Euler at h = 0.01: bounded (about 1.5 %) over 100 s, no drift.
    th, om = simulate(AMPLITUDES, np.zeros(3), 1000)
    E = pendulum_energy(th, om)
    E0 = G * (1 - np.cos(AMPLITUDES))
    rel = (E - E0) / E0
    assert np.max(np.abs(rel)) < 0.02
    assert np.all(np.abs(rel[-100:].mean(axis=0) - rel[:100].mean(axis=0)) < 0.005)


def test_explicit_euler_would_pump_energy():
    # The docstring's reason for the integrator: explicit Euler at the same
    # h = 0.01 gains more than 100 % of a small swing's energy in 10 s.
    th, om, h = 0.5, 0.0, 0.01
    for _ in range(1000):
        th, om = th + h * om, om - h * G * np.sin(th)
    E0 = G * (1 - np.cos(0.5))
    assert pendulum_energy(th, om) > 2 * E0
    th2, om2 = simulate(0.5, 0.0, 100)
    assert abs(pendulum_energy(th2[-1], om2[-1]) - E0) < 0.02 * E0


def test_small_oscillations_have_period_two_pi_over_root_g():
    # theta = 0 hangs down: a stable equilibrium with omega_0 = sqrt(g).
    th, _ = simulate(0.01, 0.0, 5000, dt=1e-3, substeps=10)  # 5 s, h = 1e-4
    d = circular_difference(th, 0.0)
    t = np.arange(len(d)) * 1e-3
    up = np.flatnonzero((d[:-1] < 0) & (d[1:] >= 0))  # upward zero crossings
    crossings = t[up] - d[up] * 1e-3 / (d[up + 1] - d[up])  # linear interpolation
    period = np.mean(np.diff(crossings))
    np.testing.assert_allclose(period, 2 * np.pi / np.sqrt(G), rtol=1e-3)


def test_upright_is_an_unstable_equilibrium():
    th, _ = simulate(np.pi + 1e-3, 0.0, 30)  # 3 s
    assert np.max(np.abs(circular_difference(th, np.pi))) > 1.0
    th, _ = simulate(1e-3, 0.0, 30)
    assert np.max(np.abs(circular_difference(th, 0.0))) < 1.01e-3


def test_positive_control_accelerates_positively():
    th, om = pendulum_step(0.0, 0.0, 5.0)
    assert om > 0 and 0 < th < 0.1
    th, om = pendulum_step(0.0, 0.0, -5.0)
    assert om < 0 and th > 2 * np.pi - 0.1


def test_controls_are_weaker_than_gravity():
    # u = 5 < g: constant full push from hanging down never gets above horizontal.
    th, om = 0.0, 0.0
    for _ in range(100):
        th, om = pendulum_step(th, om, 5.0)
        assert np.cos(th) > -0.35 or abs(circular_difference(th, np.pi)) > 1.0
    env_energy = [pendulum_energy(*pendulum_step(0.0, 0.0, 5.0))]
    assert env_energy[0] < 2 * G


def test_theta_is_wrapped_to_zero_two_pi():
    th, _ = pendulum_step(6.2, 5.0, 0.0)  # crosses 2 pi upwards
    assert 0 <= th < 0.5
    th, _ = pendulum_step(0.05, -5.0, 0.0)  # crosses 0 downwards
    assert 2 * np.pi - 0.5 < th < 2 * np.pi
    th, _ = pendulum_step(12.0, 0.0, 0.0, dt=1e-9, substeps=1)  # far outside
    np.testing.assert_allclose(th, 12.0 - 2 * np.pi, rtol=1e-9)
    # np.mod(-1e-17, 2 pi) rounds to 2 pi itself; the wrap must still be < 2 pi
    th, _ = pendulum_step(-1e-17, 0.0, 0.0, dt=1e-30, substeps=1)
    assert 0 <= th < 2 * np.pi


def test_omega_is_clipped_to_six():
    # at theta = 3 pi / 2 gravity and u = +5 push the same way: 14.8 rad/s^2
    th, om = pendulum_step(1.5 * np.pi, 5.5, 5.0)
    assert om == 6.0
    th, om = pendulum_step(0.5 * np.pi, -5.5, -5.0)
    assert om == -6.0
    env = Pendulum()
    env.reset(options={"state": (1.5 * np.pi, 5.9)})
    for _ in range(50):
        obs, *_ = env.step(2)
        assert abs(obs[1]) <= 6.0 and env.observation_space.contains(obs)


def test_step_is_vectorised_and_broadcasts():
    rng = np.random.default_rng(0)
    th, om = rng.uniform(0, 2 * np.pi, 7), rng.uniform(-6, 6, 7)
    u = np.array(CONTROLS)[:, None]  # (3, 1) against (7,): (3, 7)
    th_b, om_b = pendulum_step(th, om, u)
    assert th_b.shape == om_b.shape == (3, 7)
    for a in range(3):
        for i in range(7):
            th1, om1 = pendulum_step(th[i], om[i], CONTROLS[a])
            assert th_b[a, i] == th1 and om_b[a, i] == om1


def test_cost_is_quadratic_around_upright():
    assert pendulum_cost(np.pi, 0.0, 0.0) == 0.0
    np.testing.assert_allclose(pendulum_cost(0.0, 0.0, 0.0), np.pi**2)
    np.testing.assert_allclose(pendulum_cost(np.pi + 0.3, 2.0, -5.0), 0.09 + 0.01 * 4 + 1e-4 * 25)
    # continuous across the wrap 2 pi == 0
    np.testing.assert_allclose(pendulum_cost(2 * np.pi - 1e-9, 0, 0), pendulum_cost(0.0, 0, 0), rtol=1e-8)


# ----------------------------------------------------------------------
# The Gymnasium environment
# ----------------------------------------------------------------------


def test_check_env_passes():
    # through gymnasium.make (with a spec, so render modes are checked too), warnings as errors
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(gym.make(PENDULUM_ID, render_mode="rgb_array").unwrapped)
        check_env(gym.make(PENDULUM_ID, controls=(-3.0, 0.0, 3.0)).unwrapped)


def test_registration_gives_episodes_of_100_steps():
    env = gym.make(PENDULUM_ID)
    assert env.spec.max_episode_steps == 100
    obs, info = env.reset(seed=0)
    np.testing.assert_array_equal(obs, [0.0, 0.0])  # hanging still
    for t in range(1, 101):
        obs, reward, terminated, truncated, info = env.step(1)
        assert not terminated
        assert truncated == (t == 100)


def test_reward_is_minus_the_cost_of_the_current_state():
    env = Pendulum()
    env.reset(options={"state": (2.0, -1.0)})
    obs, reward, terminated, truncated, info = env.step(0)
    expected = pendulum_cost(2.0, -1.0, -5.0)
    np.testing.assert_allclose(reward, -expected)
    np.testing.assert_allclose(info["cost"], expected)
    assert info["u"] == -5.0
    np.testing.assert_array_equal(obs, np.array(pendulum_step(2.0, -1.0, -5.0)))


def test_hanging_still_costs_pi_squared_per_step():
    env = gym.make(PENDULUM_ID)
    env.reset(seed=0)
    total = sum(env.step(1)[1] for _ in range(100))
    np.testing.assert_allclose(total, -100 * np.pi**2)


def test_same_seed_same_rollout():
    def rollout(seed):
        env = gym.make(PENDULUM_ID)
        obs, _ = env.reset(seed=seed, options={"noise": 0.1})
        actions = np.random.default_rng(seed).integers(0, 3, 100)
        states = [obs]
        for a in actions:
            states.append(env.step(int(a))[0])
        return np.array(states)

    a, b, c = rollout(3), rollout(3), rollout(4)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)


def test_reset_options():
    env = Pendulum()
    obs, _ = env.reset(seed=1, options={"noise": 0.1})
    assert circular_difference(obs[0], 0.0) != 0 and abs(circular_difference(obs[0], 0.0)) <= 0.1
    assert abs(obs[1]) <= 0.1 and env.observation_space.contains(obs)
    obs, _ = env.reset(options={"state": (-0.5, 3.0)})
    np.testing.assert_allclose(obs, [2 * np.pi - 0.5, 3.0])
    obs, _ = env.reset()
    np.testing.assert_array_equal(obs, [0.0, 0.0])


def test_custom_controls_and_constants():
    env = Pendulum(controls=(-3, 3))
    assert env.action_space.n == 2 and env.controls == (-3.0, 3.0)
    env.reset()
    assert env.step(1)[4]["u"] == 3.0
    env.dt = 0.05
    env.reset()
    obs, *_ = env.step(1)
    np.testing.assert_array_equal(obs, np.array(pendulum_step(0.0, 0.0, 3.0, dt=0.05)))


def test_env_step_is_the_array_functions_to_the_bit():
    # Pendulum.step does pendulum_step's and pendulum_cost's arithmetic on floats: same bits,
    # including states at the velocity bound and angles just below 2 pi (the wrap).
    rng = np.random.default_rng(7)
    thetas = np.concatenate([rng.uniform(0, 2 * np.pi, 2000), [0.0, np.pi, 2 * np.pi - 1e-15, 6.2831853]])
    omegas = np.concatenate([rng.uniform(-6, 6, 2000), [6.0, -6.0, 0.0, -5.999999]])
    env = Pendulum(controls=(-5.0, 0.0, 5.0, 2.5))
    env.reset(seed=0)
    for k, (th, om) in enumerate(zip(thetas, omegas)):
        a = k % 4
        env.state = np.array([th, om])
        obs, reward, *_ = env.step(a)
        th_ref, om_ref = pendulum_step(th, om, env.controls[a])
        assert obs[0] == th_ref and obs[1] == om_ref, (th, om, a)
        assert -reward == pendulum_cost(th, om, env.controls[a]), (th, om, a)


def test_tabular_observation_is_nearest_cell_to_the_bit():
    env = TabularPendulum(Pendulum(), n_theta=37, n_omega=29)
    rng = np.random.default_rng(3)
    d = 2 * np.pi / 37
    edges = np.concatenate([(np.arange(37) + 0.5) * d, [0.0, 2 * np.pi - 1e-12]])  # halfway between cells
    thetas = np.concatenate([rng.uniform(0, 2 * np.pi, 3000), edges])
    omegas = np.concatenate([rng.uniform(-6.5, 6.5, 3000), np.linspace(-6, 6, edges.size)])
    for th, om in zip(thetas, omegas):
        assert env.observation(np.array([th, om])) == nearest_cell(th, om, 37, 29), (th, om)
    env.unwrapped.max_speed = 8.0  # a changed bound moves the velocity cells
    assert env.observation(np.array([0.0, 7.9])) == nearest_cell(0.0, 7.9, 37, 29, max_speed=8.0) == 28


@pytest.mark.parametrize(
    ("name", "value"), [("dt", -0.1), ("substeps", 0), ("gravity", float("nan")), ("max_speed", 0.0), ("cost_u", -1.0)]
)
def test_a_bad_constant_set_on_the_instance_is_rejected_at_the_next_step(name, value):
    env = Pendulum()
    env.reset()
    env.step(0)
    setattr(env, name, value)
    with pytest.raises(ValueError, match=name):
        env.step(0)


def test_render_draws_the_pendulum_where_it_is():
    env = Pendulum(render_mode="rgb_array")
    size = env.screen_size
    for theta in [0.0, 1.0, np.pi, 4.0]:
        env.reset(options={"state": (theta, 0.0)})
        image = env.render()
        assert image.shape == (size, size, 3) and image.dtype == np.uint8
        ys, xs = np.nonzero(np.all(image == (40, 90, 200), axis=2))  # the bob
        c, scale = size / 2, 0.38 * size
        np.testing.assert_allclose(
            [xs.mean() + 0.5, ys.mean() + 0.5], [c + scale * np.sin(theta), c + scale * np.cos(theta)], atol=1.5
        )


def test_render_without_mode_warns():
    env = Pendulum()
    env.reset()
    with pytest.warns(UserWarning, match="render_mode"):
        assert env.render() is None


# ----------------------------------------------------------------------
# Discretisation
# ----------------------------------------------------------------------


def test_grids():
    np.testing.assert_allclose(theta_grid(50), np.linspace(0, 2 * np.pi, 50, endpoint=False))
    np.testing.assert_allclose(omega_grid(50), np.linspace(-6, 6, 50))
    # the lecture's table has x = 0, 0.1, ..., 6.2: the last multiple of 0.1 below 2 pi
    assert np.arange(0, 2 * np.pi, 0.1)[-1].round(10) == 6.2


def test_nearest_cell_and_cell_state_are_inverse():
    n_theta, n_omega = 12, 7
    idx = np.arange(n_theta * n_omega)
    th, om = cell_state(idx, n_theta, n_omega)
    np.testing.assert_array_equal(nearest_cell(th, om, n_theta, n_omega), idx)
    # row-major over (theta, omega)
    np.testing.assert_array_equal(th.reshape(n_theta, n_omega)[:, 0], theta_grid(n_theta))
    np.testing.assert_array_equal(om.reshape(n_theta, n_omega)[0], omega_grid(n_omega))


def test_nearest_cell_is_nearest_and_periodic():
    rng = np.random.default_rng(5)
    th, om = rng.uniform(0, 2 * np.pi, 1000), rng.uniform(-6, 6, 1000)
    n_theta, n_omega = 20, 15
    cth, com = cell_state(nearest_cell(th, om, n_theta, n_omega), n_theta, n_omega)
    assert np.all(np.abs(circular_difference(cth, th)) <= np.pi / n_theta + 1e-12)
    assert np.all(np.abs(com - om) <= 6 / (n_omega - 1) + 1e-12)
    assert nearest_cell(2 * np.pi - 0.01, 0.0, 20, 15) == nearest_cell(0.0, 0.0, 20, 15)
    assert nearest_cell(0.0, 100.0, 20, 15) == n_omega - 1  # beyond the grid: last cell


def dense_P(n_theta, n_omega, **kwargs):
    mdp = discretised_mdp(n_theta, n_omega, **kwargs)
    assert mdp.is_sparse  # the default
    return mdp.to_dense().P


@pytest.mark.parametrize("sparse", [True, False])
def test_discretised_mdp_is_a_valid_tabular_mdp(sparse):
    n_theta, n_omega = 16, 11
    for method in ["barycentric", "nearest"]:
        mdp = discretised_mdp(n_theta, n_omega, gamma=0.9, method=method, sparse=sparse)
        assert isinstance(mdp, TabularMDP) and mdp.is_sparse == sparse
        assert mdp.P.shape == ((528, 176) if sparse else (176, 3, 176)) and mdp.gamma == 0.9
        mdp = mdp.to_dense()
        np.testing.assert_allclose(mdp.P.sum(axis=2), 1.0, atol=1e-12)
        assert np.all(mdp.P >= 0)
        th, om = cell_state(np.arange(176), n_theta, n_omega)
        for a, u in enumerate(CONTROLS):
            np.testing.assert_allclose(mdp.R[:, a], -pendulum_cost(th, om, u))
        assert mdp.action_labels == CONTROLS
        assert mdp.state_labels[n_omega] == (round(2 * np.pi / n_theta, 6), -6.0)
        if method == "nearest":
            assert np.all(np.count_nonzero(mdp.P, axis=2) == 1)


def exact_steps(n_theta: int, n_omega: int):
    """For each action ``a``: the cells' centres ``th, om`` and the exact next states ``th_next, om_next`` from them."""
    th, om = cell_state(np.arange(n_theta * n_omega), n_theta, n_omega)
    for a, u in enumerate(CONTROLS):
        yield (a, th, om, *pendulum_step(th, om, u))


def test_barycentric_transitions_reproduce_the_next_state_on_average():
    n_theta, n_omega = 16, 11
    P3 = dense_P(n_theta, n_omega, method="barycentric")
    for a, th, om, th_next, om_next in exact_steps(n_theta, n_omega):
        P = P3[:, a, :]
        np.testing.assert_allclose(P @ om, om_next, atol=1e-12)  # E[omega'] = omega'
        # E[theta'] = theta' measured on the circle, and only neighbouring cells are used
        d = circular_difference(th[None, :], th_next[:, None])  # (s, s')
        np.testing.assert_allclose(np.sum(P * d, axis=1), 0.0, atol=1e-12)
        assert np.all(np.abs(d[P > 0]) < 2 * np.pi / n_theta + 1e-12)
        assert np.all(np.count_nonzero(P, axis=1) <= 4)


def test_nearest_transitions_go_to_the_nearest_cell():
    n_theta, n_omega = 16, 11
    P3 = dense_P(n_theta, n_omega, method="nearest")
    for a, _, _, th_next, om_next in exact_steps(n_theta, n_omega):
        np.testing.assert_array_equal(P3[:, a, :].argmax(axis=1), nearest_cell(th_next, om_next, n_theta, n_omega))


@pytest.mark.parametrize("method", ["barycentric", "nearest"])
def test_sparse_and_dense_forms_agree(method):
    sparse = discretised_mdp(20, 15, gamma=0.95, method=method)
    dense = discretised_mdp(20, 15, gamma=0.95, method=method, sparse=False)
    np.testing.assert_allclose(sparse.to_dense().P, dense.P, rtol=0, atol=1e-15)
    np.testing.assert_array_equal(sparse.R, dense.R)
    vs, vd = value_iteration(sparse, tol=1e-8), value_iteration(dense, tol=1e-8)
    np.testing.assert_allclose(vs.v, vd.v, atol=1e-8)
    np.testing.assert_array_equal(vs.policy, vd.policy)


def test_discretised_mdp_uses_the_pendulum_it_is_given():
    env = Pendulum(controls=(-3.0, 3.0))
    env.gravity = 5.0
    mdp = env.to_mdp(10, 9, gamma=0.5, method="nearest", sparse=False)
    assert mdp.action_labels == (-3.0, 3.0)
    th, om = cell_state(np.arange(90), 10, 9)
    expected = nearest_cell(*pendulum_step(th, om, 3.0, gravity=5.0), 10, 9)
    np.testing.assert_array_equal(mdp.P[:, 1, :].argmax(axis=1), expected)


def test_the_course_grid_builds_in_both_forms():
    mdp = discretised_mdp(50, 50, sparse=False)  # 2500 states, 150 MB dense
    assert mdp.n_states == 2500 and mdp.n_actions == 3 and not mdp.is_sparse
    sparse = discretised_mdp(50, 50)
    assert sparse.P.shape == (7500, 2500) and sparse.P.nnz <= 4 * 7500


def test_tabular_pendulum_observes_cell_indices():
    env = TabularPendulum(gym.make(PENDULUM_ID), n_theta=20, n_omega=15)
    assert env.observation_space == gym.spaces.Discrete(300)
    obs, _ = env.reset(seed=0, options={"noise": 0.5})
    rng = np.random.default_rng(0)
    for _ in range(30):
        th, om = env.unwrapped.state
        assert obs == nearest_cell(th, om, 20, 15) and env.observation_space.contains(obs)
        obs, *_ = env.step(int(rng.integers(3)))


def greedy_swing_up(n, gamma, method):
    mdp = discretised_mdp(n, n, gamma=gamma, method=method)
    result = value_iteration(mdp, tol=1e-3)
    env = TabularPendulum(gym.make(PENDULUM_ID), n_theta=n, n_omega=n)
    obs, _ = env.reset(seed=0)
    states = [env.unwrapped.state.copy()]
    truncated = False
    while not truncated:
        obs, _, terminated, truncated, _ = env.step(int(result.policy[obs]))
        assert not terminated
        states.append(env.unwrapped.state.copy())
    return result, np.array(states)


@pytest.mark.parametrize(
    "n, gamma, method",
    [(30, 0.99, "nearest"), (30, 0.99, "barycentric"), (50, 0.99, "nearest"), (50, 0.99, "barycentric")],
)
def test_value_iteration_policy_swings_the_real_pendulum_up(n, gamma, method):
    # 50 x 50 cells and discount 0.99 are the settings of the course's project.
    # The greedy policy of value iteration on the discretised model, run on
    # the continuous pendulum from hanging down (seen through the grid):
    # within 100 steps it gets within 0.2 rad of upright, and over the last
    # 20 steps (2 s) it stays within 0.3 rad of upright with |omega| <= 1.5.
    result, states = greedy_swing_up(n, gamma, method)
    assert result.converged
    assert len(states) == 101
    distance = np.abs(circular_difference(states[:, 0], np.pi))
    assert np.any(distance <= 0.2)
    assert np.all(distance[-20:] <= 0.3)
    assert np.all(np.abs(states[-20:, 1]) <= 1.5)
    # it needed to swing: it went back and forth before getting up
    first_up = np.argmax(distance <= 0.2)
    assert np.any(states[:first_up, 1] > 1) and np.any(states[:first_up, 1] < -1)


def test_a_too_coarse_nearest_grid_fails_to_swing_up():
    # The weakness documented for "nearest": at 25 x 25 the model is too coarse.
    _, states = greedy_swing_up(25, 0.99, "nearest")
    assert np.all(np.abs(circular_difference(states[:, 0], np.pi)) > 0.2)


# ----------------------------------------------------------------------
# Animation
# ----------------------------------------------------------------------


def test_animation_has_one_frame_per_state_and_stable_html():
    states = np.array([[0.0, 0.0], [0.5, 1.0], [1.0, 2.0], [2.0, 1.0]])
    anim = animate(states, controls=[5.0, 5.0, 0.0])
    assert len(list(anim.new_frame_seq())) == 4
    html = animation_html(states, controls=[5.0, 5.0, 0.0])
    assert html == animation_html(states, controls=[5.0, 5.0, 0.0])  # deterministic
    assert html.count("data:image/png;base64") == 4
    assert html != animation_html(states[::-1])
    # nothing is loaded from the network (the book is read offline), no icon font is needed
    assert "https://" not in html and "http://" not in html
    assert "fa fa-" not in html and "\u25b6" in html


# ----------------------------------------------------------------------
# Error paths
# ----------------------------------------------------------------------


@pytest.mark.parametrize("action", [3, -1, 1.5, "0", None, np.array([1])])
def test_unknown_action_is_rejected(action):
    env = Pendulum()
    env.reset()
    with pytest.raises(ValueError, match="action must be an integer in 0..2"):
        env.step(action)


def test_step_before_reset_is_rejected():
    with pytest.raises(RuntimeError, match="reset"):
        Pendulum().step(0)


@pytest.mark.parametrize("state", [(1.0,), (1.0, 2.0, 3.0), [[1.0, 2.0]], "up", (np.nan, 0.0)])
def test_wrong_shaped_start_state_is_rejected(state):
    with pytest.raises(ValueError, match="options\\['state'\\]"):
        Pendulum().reset(options={"state": state})


def test_bad_reset_options_are_rejected():
    env = Pendulum()
    with pytest.raises(ValueError, match="omega = 7.0, outside"):
        env.reset(options={"state": (0.0, 7.0)})
    with pytest.raises(ValueError, match="unknown reset option"):
        env.reset(options={"speed": 1.0})
    with pytest.raises(ValueError, match="either"):
        env.reset(options={"state": (0.0, 0.0), "noise": 0.1})
    with pytest.raises(ValueError, match="options\\['noise'\\] must be a finite number >= 0"):
        env.reset(options={"noise": -0.1})


def test_bad_dynamics_input_is_rejected():
    with pytest.raises(ValueError, match="broadcast"):
        pendulum_step(np.zeros(3), np.zeros(2), 0.0)
    with pytest.raises(ValueError, match="omega contains NaN"):
        pendulum_step(0.0, np.nan, 0.0)
    with pytest.raises(ValueError, match="dt must be a finite number > 0"):
        pendulum_step(0.0, 0.0, 0.0, dt=0.0)
    with pytest.raises(ValueError, match="substeps must be an integer >= 1; got 0"):
        pendulum_step(0.0, 0.0, 0.0, substeps=0)
    with pytest.raises(ValueError, match="u must be numeric"):
        pendulum_step(0.0, 0.0, "push")


@pytest.mark.parametrize(
    "controls, match", [((), "non-empty"), ((1.0, 1.0), "distinct"), ((0.0, np.inf), "finite"), ([[1.0, 2.0]], "1-D")]
)
def test_bad_controls_are_rejected(controls, match):
    with pytest.raises(ValueError, match=match):
        Pendulum(controls=controls)
    with pytest.raises(ValueError, match=match):
        discretised_mdp(5, 5, controls)


def test_bad_discretisation_input_is_rejected():
    with pytest.raises(ValueError, match="n_theta must be an integer >= 3"):
        discretised_mdp(2, 5)
    with pytest.raises(ValueError, match="n_omega must be an integer >= 2"):
        nearest_cell(0.0, 0.0, 10, 1)
    with pytest.raises(ValueError, match="method must be 'barycentric' or 'nearest'"):
        discretised_mdp(5, 5, method="linear")
    with pytest.raises(ValueError, match="GiB; use sparse=True"):
        discretised_mdp(200, 200, sparse=False)
    with pytest.raises(ValueError, match="sparse must be True or False"):
        discretised_mdp(5, 5, sparse="yes")
    with pytest.raises(ValueError, match="gamma"):
        discretised_mdp(5, 5, gamma=1.5)
    with pytest.raises(ValueError, match="index must hold integers in 0..24"):
        cell_state(25, 5, 5)
    with pytest.raises(ValueError, match="index must hold integers"):
        cell_state(1.5, 5, 5)


def test_bad_environment_arguments_are_rejected():
    with pytest.raises(ValueError, match="render_mode"):
        Pendulum(render_mode="human")
    with pytest.raises(TypeError, match="TabularPendulum wraps a Pendulum"):
        TabularPendulum(gym.make("CliffWalking-v1"))
    with pytest.raises(ValueError, match="states must have shape \\(T, 2\\)"):
        animate(np.zeros((5, 3)))
    with pytest.raises(ValueError, match="controls must have length 3 or 2"):
        animate(np.zeros((3, 2)), controls=[1.0])
