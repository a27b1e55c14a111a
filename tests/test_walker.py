"""Tests of the simple walker (rlcourse.envs.walker) and its learners (rlcourse.walker_study)."""

from __future__ import annotations

import dataclasses
import importlib.util
import os

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import rlcourse.envs  # noqa: F401  (registers the ids)
import rlcourse.walker_study as ws
from rlcourse.envs.walker import (
    ACTIONS,
    EXACT,
    START_ANGLES,
    START_BASE_X,
    STATES,
    SimpleWalker,
    animate,
    animation_html,
    base_change,
    can_change_base,
    forward_kinematics,
    is_illegal,
    new_base_reward,
    shaping_reward,
)
from rlcourse.walker_study import (
    CODE,
    TEXT,
    WalkerConfig,
    convergence_studies,
    convergence_study,
    greedy_walk,
    learn_walker,
    learn_walker_lanes,
    walker_tables,
)

SQRT2 = np.sqrt(2.0)
STANDING, FORWARD, BACKWARD, ERROR, NEWBASE = range(5)
A = {d: i for i, d in enumerate(ACTIONS)}  # action index of an increment


def dh(theta: float, a: float) -> np.ndarray:
    """A standard Denavit-Hartenberg transform with d = 0 and alpha = 0 (the paper's SCARA table)."""
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[c, -s, 0, a * c], [s, c, 0, a * s], [0, 0, 1, 0], [0, 0, 0, 1.0]])


# ----------------------------------------------------------------------
# Kinematics and base change
# ----------------------------------------------------------------------


def test_start_and_end_pose_put_the_foot_on_the_ground_at_0_and_2_sqrt2():
    hip, foot = forward_kinematics(3 * np.pi / 4, np.pi / 2)
    base = np.array([SQRT2, 0.0])
    np.testing.assert_allclose(base + foot, [0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(base + hip, [SQRT2 / 2, SQRT2 / 2], atol=1e-12)
    hip, foot = forward_kinematics(np.pi / 4, 3 * np.pi / 2)
    np.testing.assert_allclose(base + foot, [2 * SQRT2, 0.0], atol=1e-12)
    np.testing.assert_allclose(base + hip, [3 * SQRT2 / 2, SQRT2 / 2], atol=1e-12)


def test_forward_kinematics_equals_the_product_of_the_dh_transforms():
    rng = np.random.default_rng(0)
    t1, t2 = rng.uniform(-2 * np.pi, 2 * np.pi, size=(2, 50))
    hip, foot = forward_kinematics(t1, t2)
    for k in range(50):
        T12 = dh(t1[k], 1.0)  # equation (15)
        T13 = T12 @ dh(t2[k], 1.0)  # equation (14)
        np.testing.assert_allclose(hip[k], T12[:2, 3], atol=1e-12)
        np.testing.assert_allclose(foot[k], T13[:2, 3], atol=1e-12)


def test_forward_kinematics_in_degrees_matches_radians_and_broadcasts():
    hip_d, foot_d = forward_kinematics(np.arange(0, 360, 15)[:, None], [0, 90, 225], degrees=True)
    hip_r, foot_r = forward_kinematics(np.radians(np.arange(0, 360, 15))[:, None], np.radians([0, 90, 225]))
    assert foot_d.shape == (24, 3, 2) and hip_d.shape == (24, 3, 2)
    np.testing.assert_allclose(foot_d, foot_r, atol=1e-12)
    np.testing.assert_allclose(hip_d, hip_r, atol=1e-12)


def test_base_change_from_the_end_pose_gives_the_start_pose_one_step_on():
    _, foot = forward_kinematics(45, 270, degrees=True)
    t1, t2, base = base_change(45, 270, [SQRT2, 0.0], foot, degrees=True)
    assert (float(t1), float(t2)) == (135.0, 90.0)
    np.testing.assert_allclose(base, [2 * SQRT2, 0.0], atol=1e-12)
    # radians give the same, in the paper's own form
    _, foot = forward_kinematics(np.pi / 4, 3 * np.pi / 2)
    t1, t2, base = base_change(np.pi / 4, 3 * np.pi / 2, [SQRT2, 0.0], foot)
    np.testing.assert_allclose([t1, t2], [3 * np.pi / 4, np.pi / 2])


def test_base_change_round_trip_keeps_the_physical_pose_of_every_two_footed_stance():
    t1 = np.arange(1, 180)
    t2 = (360 - 2 * t1) % 360  # both ends on the ground
    base = np.stack([np.linspace(-3, 3, t1.size), np.zeros(t1.size)], axis=-1)
    hip, foot = forward_kinematics(t1, t2, degrees=True)
    n1, n2, nbase = base_change(t1, t2, base, foot, degrees=True)
    nhip, nfoot = forward_kinematics(n1, n2, degrees=True)
    np.testing.assert_allclose(nbase + nhip, base + hip, atol=1e-12)  # the hip does not jump
    np.testing.assert_allclose(nbase + nfoot, base, atol=1e-12)  # the new foot is the old base
    m1, m2, mbase = base_change(n1, n2, nbase, nfoot, degrees=True)  # and back again
    np.testing.assert_allclose(m1, t1)
    np.testing.assert_allclose(m2, t2)
    np.testing.assert_allclose(mbase, base, atol=1e-12)


# ----------------------------------------------------------------------
# The paper's tests and rewards
# ----------------------------------------------------------------------


@pytest.mark.parametrize(
    ("theta", "text", "code"),
    [
        ((135, 90), False, False),  # start pose
        ((45, 270), False, False),  # end pose
        ((135, 100), True, True),  # foot under the ground
        ((100, 200), True, True),  # head behind the base, foot in front
        ((135, 60), False, True),  # foot only 0.26 below the head: the code's 0.5 margin
        ((90, 180), False, False),  # foot on the base, head right above it (a tie decided exactly)
        ((90, 90), False, True),  # foot level with the head: a tie, legal in the text, not in the code
        ((160, 10), True, True),  # foot above the head
    ],
)
def test_is_illegal_on_hand_built_poses(theta, text, code):
    hip, foot = forward_kinematics(*theta, degrees=True)
    assert bool(is_illegal(hip, foot, rules="text")) is text
    assert bool(is_illegal(hip, foot, rules="code")) is code


def test_code_legal_poses_are_text_legal_but_for_the_codes_tolerances():
    tab_text, tab_code = walker_tables("text"), walker_tables("code")
    legal_text, legal_code = ~tab_text.illegal, ~tab_code.illegal
    assert legal_code.sum() == 3789 and legal_text.sum() == 8371
    # the code is stricter (foot 0.5 below the head) except where its 0.001 tolerances admit a
    # pose the text forbids: the foot just under the ground, or the head just outside the interval
    _, _, hip, foot = ws._grid()
    only_code = legal_code & ~legal_text
    hx, fx, fy = hip[only_code, 0], foot[only_code, 0], foot[only_code, 1]
    lo, hi = np.minimum(fx, 0), np.maximum(fx, 0)
    assert only_code.sum() > 0
    assert np.all((fy < 0) | (hx < lo) | (hx > hi))
    assert np.all((fy >= -0.001) & (hx >= lo - 0.001) & (hx <= hi + 0.001))


@pytest.mark.parametrize(
    ("theta", "text", "code"),
    [
        ((60, 240), False, True),  # a step of exactly 1: the text wants more than 1
        ((59, 242), True, True),  # a step of 1.03
        ((69, 222), False, True),  # a step of 0.717 >= sqrt(2)/2
        ((70, 220), False, False),  # a step of 0.684 < sqrt(2)/2
        ((135, 90), False, False),  # on the ground but behind the base
        ((45, 260), False, False),  # in front but in the air
    ],
)
def test_can_change_base_on_hand_built_poses(theta, text, code):
    _, foot = forward_kinematics(*theta, degrees=True)
    assert bool(can_change_base(foot, rules="text")) is text
    assert bool(can_change_base(foot, rules="code")) is code


def test_shaping_rewards_text_and_code_at_start_middle_and_end():
    _, foot = forward_kinematics([135, 90, 45], [90, 180, 270], degrees=True)
    np.testing.assert_allclose(shaping_reward(foot, reward="eq13"), [100, 0, 100], atol=1e-9)
    np.testing.assert_allclose(shaping_reward(foot, reward="eq13_first_time"), [100, 0, 100], atol=1e-9)
    np.testing.assert_allclose(shaping_reward(foot, reward="matlab"), [100, 50, 0], atol=1e-9)
    np.testing.assert_allclose(shaping_reward(foot, reward="eq12"), [0, 0, 0])
    assert new_base_reward("eq12") == 1.0
    assert new_base_reward("eq13") == new_base_reward("eq13_first_time") == new_base_reward("matlab") == 1000.0


def test_no_grid_pose_is_near_a_threshold_except_exact_ties():
    """The claim behind EXACT: every comparison on the degree grid is an exact tie or clear by 1e-6."""
    _, _, hip, foot = ws._grid()
    attempt = ws._grid()[0].reshape(-1, 9)
    hx, hy, fx, fy = hip[:, 0], hip[:, 1], foot[:, 0], foot[:, 1]
    lo, hi = np.minimum(fx, 0), np.maximum(fx, 0)
    dist = np.hypot(fx, fy)
    moved = fx[attempt] - fx[:, None]
    gaps = [
        hx - lo,
        hx - hi,
        fy,
        fy - hy,
        dist - 1.0,
        moved,  # the text's comparisons
        hx - lo + 0.001,
        hx - hi - 0.001,
        fy + 0.001,
        fy - hy + 0.5,
        np.abs(fy) - 0.001,  # the code's
        dist - SQRT2 / 2,
        np.hypot(SQRT2 - fx, fy),
    ]
    for g in gaps:
        g = np.abs(np.ravel(g))
        assert np.all((g < 1e-12) | (g > 1e-6))
    assert EXACT == 1e-9


# ----------------------------------------------------------------------
# The environment
# ----------------------------------------------------------------------


@pytest.mark.parametrize("rules", ["text", "code"])
@pytest.mark.parametrize("reward", ["eq12", "eq13", "eq13_first_time", "matlab"])
def test_check_env(rules, reward):
    env = gym.make("rlcourse/SimpleWalker-v0", reward=reward, rules=rules, render_mode="rgb_array")
    check_env(env.unwrapped)


def test_registered_with_the_papers_500_steps():
    env = gym.make("rlcourse/SimpleWalker-v0")
    assert env.spec.max_episode_steps == 500
    env.reset(seed=0)
    for k in range(500):
        _, _, terminated, truncated, _ = env.step(4)
        assert not terminated
        assert truncated == (k == 499)


def test_reset_info_and_spaces():
    env = SimpleWalker()
    obs, info = env.reset(seed=3)
    assert obs == STANDING and env.observation_space.n == 5 and env.action_space.n == 9
    assert info["theta"] == START_ANGLES and info["state"] == "standing"
    np.testing.assert_allclose(info["foot"], [0, 0], atol=1e-12)
    np.testing.assert_allclose(info["base"], [START_BASE_X, 0])
    assert info["distance"] == 0.0 and info["base_changes"] == 0


def test_illegal_move_gives_the_error_state_text_refuses_code_keeps():
    for rules, expected in (("text", (135, 90)), ("code", (136, 91))):
        env = SimpleWalker(rules=rules, reward="matlab")
        env.reset()
        obs, r, _, _, info = env.step(A[(1, 1)])  # foot into the ground
        assert (obs, r, info["state"]) == (ERROR, -1.0, "error")
        assert env.theta == expected


def test_new_base_reward_and_the_base_change_in_the_env():
    for reward, value in (("eq12", 1.0), ("eq13", 1000.0), ("eq13_first_time", 1000.0)):
        env = SimpleWalker(reward=reward)
        env.reset(options={"theta": (59, 243)})
        obs, r, _, _, info = env.step(A[(0, -1)])  # lands at (59, 242): a step of 2 cos 59 = 1.03
        assert (obs, r) == (NEWBASE, value)
        assert info["theta"] == (121, 118) and info["base_changes"] == 1
        np.testing.assert_allclose(info["base"][0], SQRT2 + 2 * np.cos(np.radians(59)))
        np.testing.assert_allclose(info["foot"], [SQRT2, 0.0], atol=1e-12)  # the old base


def test_eq13_pays_every_step_first_time_variants_only_on_new_ground():
    env = SimpleWalker(reward="eq13")
    env.reset()
    steps = [env.step(A[(0, 0)]) for _ in range(3)]
    assert [s[1] for s in steps] == pytest.approx([100.0] * 3)  # standing still pays 100 a step
    assert [s[0] for s in steps] == [STANDING] * 3

    env = SimpleWalker(reward="eq13_first_time")
    env.reset()
    assert env.step(A[(0, 0)])[:2] == (STANDING, 0.0)
    obs, r, *_ = env.step(A[(-1, 1)])  # forward onto new ground
    assert obs == FORWARD and r == pytest.approx(100 / SQRT2 * np.hypot(*forward_kinematics(134, 91, degrees=True)[1]))
    assert env.step(A[(1, -1)])[:2] == (BACKWARD, 0.0)  # back again
    assert env.step(A[(-1, 1)])[:2] == (FORWARD, 0.0)  # forward, but onto ground already reached


def test_matlab_reward_is_the_distance_to_the_next_base_and_never_backward():
    env = SimpleWalker(reward="matlab", rules="code")
    env.reset()
    obs, r, *_ = env.step(A[(-1, 1)])
    _, foot = forward_kinematics(134, 91, degrees=True)
    assert obs == FORWARD and r == pytest.approx(100 / (2 * SQRT2) * np.hypot(SQRT2 - foot[0], foot[1]))
    obs, r, *_ = env.step(A[(1, -1)])  # the foot goes back: the code still says "forward"
    assert (obs, r) == (FORWARD, 0.0)
    obs, r, *_ = env.step(A[(0, 0)])
    assert (obs, r) == (FORWARD, 0.0)


def test_first_time_record_is_not_reset_at_a_base_change():
    for reward, paid in (("eq13_first_time", False), ("eq13", True)):
        env = SimpleWalker(reward=reward)
        env.reset(options={"theta": (59, 243)})  # foot 1.045 ahead of the base
        env.step(A[(0, -1)])  # base change: the new foot is the old base, behind the record
        obs, r, *_ = env.step(A[(-1, 1)])
        assert obs == FORWARD and (r > 0) is paid


def test_same_actions_same_episode_and_reset_starts_over():
    rng = np.random.default_rng(5)
    actions = rng.integers(9, size=300)
    runs = []
    for _ in range(2):
        env = SimpleWalker(rules="code", reward="matlab")
        env.reset(seed=1)
        runs.append([(o, r, i["theta"], tuple(i["hip"])) for o, r, _, _, i in (env.step(int(a)) for a in actions)])
    assert runs[0] == runs[1]
    env.reset()
    assert env.theta == START_ANGLES and env.base_changes == 0


def test_env_step_agrees_with_the_tables_bit_for_bit():
    rng = np.random.default_rng(2)
    for rules, reward in (("text", "eq13_first_time"), ("code", "matlab"), ("text", "eq12"), ("code", "eq13")):
        tab = walker_tables(rules, reward)
        legal = np.flatnonzero(~tab.illegal)
        poses = rng.choice(legal if rules == "text" else np.arange(360 * 360), size=150)
        poses[:20] = rng.choice(np.flatnonzero(tab.new_base), size=20)  # near a base change too
        for p in poses:
            a = int(rng.integers(9))
            env = SimpleWalker(rules=rules, reward=reward)
            env.reset(options={"theta": divmod(int(p), 360)})
            before = env.max_foot_x
            obs, r, *_ = env.step(a)
            q = tab.attempt[9 * p + a]
            expected_r = tab.step_reward[q]
            if tab.first_time[q] and not START_BASE_X + tab.foot_x[q] > before:
                expected_r = 0.0
            assert r == expected_r
            assert obs == tab.next_state[9 * p + a]
            assert tab.index(*env.theta) == tab.next_pose[9 * p + a]
            assert env.base_x == START_BASE_X + tab.advance[q]


def test_render_rgb_array_and_the_warning_without_a_mode():
    env = SimpleWalker(render_mode="rgb_array")
    env.reset()
    img = env.render()
    assert img.dtype == np.uint8 and img.shape == (90, 480, 3)
    # the hip is drawn black at its place: x = sqrt(2)/2 + 0.5 units from the left, y = 1.25 - sqrt(2)/2 from the top
    col, row = int((SQRT2 / 2 + 0.5) * 60), int((1.25 - SQRT2 / 2) * 60)
    assert tuple(img[row, col]) == (0, 0, 0)
    assert tuple(img[-1, 5]) != (255, 255, 255)  # the ground
    with pytest.warns(UserWarning):
        assert SimpleWalker().render() is None


def test_animation_html_is_deterministic_and_plays_without_a_kernel():
    walk = greedy_walk(np.zeros((5, 9)), CODE, steps=12)
    html1 = animation_html(walk.positions, every=4, dpi=30)
    html2 = animation_html(walk.positions, every=4, dpi=30)
    assert html1 == html2 and "<img" in html1 and "anim" in html1
    anim = animate(np.stack([walk.positions, walk.positions]), labels=["a", "b"], every=6)
    assert len(list(anim.new_frame_seq())) == 3  # frames 0, 6 and the last (12)


# ----------------------------------------------------------------------
# Learners
# ----------------------------------------------------------------------


# numba installed, and not switched off for this run (RLCOURSE_NUMBA=0: the numpy paths only)
HAS_NUMBA = importlib.util.find_spec("numba") is not None and os.environ.get("RLCOURSE_NUMBA", "1") != "0"


@pytest.mark.parametrize(
    "compiled", [pytest.param(True, marks=pytest.mark.skipif(not HAS_NUMBA, reason="numba (the fast extra)")), False]
)
def test_the_lanes_learner_agrees_with_the_single_env_learner_bit_for_bit(monkeypatch, compiled):
    """Both episodes of the lanes, numpy's lockstep and the compiled one, play learn_walker's floats."""
    if not compiled:
        monkeypatch.setattr(ws, "_compiled_episode", lambda: None)
    assert (ws._compiled_episode() is not None) == compiled
    configs = [
        WalkerConfig.code(episodes=6),
        WalkerConfig.text(episodes=6),
        WalkerConfig(episodes=6, reward="eq12", epsilon=0.2, epsilon_decay=0.9),
        WalkerConfig(episodes=6, reward="eq13", update="sarsa", epsilon=0.1),
        WalkerConfig.code(episodes=6, update="q_learning", random_actions="all", epsilon=0.3, alpha=0.5, gamma=0.5),
        WalkerConfig.code(episodes=6, reward="eq13_first_time", epsilon=0.05, random_actions="first5"),
    ]
    seeds = [11, 12, 13, 14, 15, 16]
    lanes = learn_walker_lanes(configs, seeds, progress=False)
    for i, (config, seed) in enumerate(zip(configs, seeds)):
        run = learn_walker(config, seed=seed, progress=False)
        np.testing.assert_array_equal(run.totals, lanes.totals[i])
        np.testing.assert_array_equal(run.q, lanes.q[i])
        np.testing.assert_array_equal(run.distances, lanes.distances[i])
        np.testing.assert_array_equal(run.base_changes, lanes.base_changes[i])
        assert lanes.run(i).config == config


def test_same_seed_same_run_different_seed_different_run():
    config = WalkerConfig(episodes=4, steps=200, epsilon=0.2)
    a = learn_walker(config, seed=7, progress=False)
    b = learn_walker(config, seed=7, progress=False)
    c = learn_walker(config, seed=8, progress=False)
    np.testing.assert_array_equal(a.totals, b.totals)
    np.testing.assert_array_equal(a.q, b.q)
    assert not np.array_equal(a.totals, c.totals)
    d = learn_walker(config, seed=np.random.default_rng(7), progress=False)  # a Generator works too
    np.testing.assert_array_equal(a.totals, d.totals)


def test_sarsa_and_q_learning_differ():
    sarsa = learn_walker(WalkerConfig.code(episodes=3, steps=200), seed=0, progress=False)
    qlearn = learn_walker(WalkerConfig.code(episodes=3, steps=200, update="q_learning"), seed=0, progress=False)
    assert not np.array_equal(sarsa.q, qlearn.q)


def test_first5_random_actions_never_draw_the_last_four(monkeypatch):
    taken = []

    class Recording(SimpleWalker):
        def step(self, action):
            taken.append(action)
            return super().step(action)

    monkeypatch.setattr(ws, "SimpleWalker", Recording)
    learn_walker(WalkerConfig.code(episodes=2, epsilon=1.0, epsilon_decay=1.0), seed=0, progress=False)
    assert set(taken) == {0, 1, 2, 3, 4}
    taken.clear()
    learn_walker(WalkerConfig(episodes=2, epsilon=1.0, epsilon_decay=1.0), seed=0, progress=False)
    assert set(taken) == set(range(9))


def test_untrained_greedy_walker_takes_action_0_first_index_tie_break():
    walk = greedy_walk(np.zeros((5, 9)), CODE, steps=20)
    assert set(walk.actions.tolist()) == {0}


@pytest.mark.parametrize("config", [CODE, TEXT])
def test_a_short_learning_run_makes_progress(config):
    untrained = greedy_walk(np.zeros((5, 9)), config)
    run = learn_walker(dataclasses.replace(config, episodes=20), seed=0, progress=False)
    trained = greedy_walk(run.q, config)
    assert trained.distances[-1] > untrained.distances[-1] + 0.5
    assert trained.total > untrained.total


def test_convergence_study_shapes_and_lane_layout():
    code, text = convergence_studies(
        [WalkerConfig.code(episodes=2, steps=50), WalkerConfig(episodes=2, steps=50)],
        gammas=(0.5, 0.99),
        alphas=(0.1, 0.25),
        trials=3,
        progress=False,
    )
    assert code.settings == ((0.25, 0.5), (0.25, 0.99), (0.1, 0.99))
    assert code.discount_totals.shape == (2, 3, 2) and code.rate_totals.shape == (2, 3, 2)
    np.testing.assert_array_equal(code.discount_totals[1], code.rate_totals[1])  # the shared setting
    np.testing.assert_array_equal(code.totals(0.1, 0.99), code.rate_totals[0])
    i = code.lane(0.25, 0.5, 2)
    assert code.lanes.configs[i].gamma == 0.5 and code.lanes.configs[i].rules == "code"
    assert text.lanes.configs[0].rules == "text"
    alone = convergence_study(
        WalkerConfig.code(episodes=2, steps=50), gammas=(0.5, 0.99), alphas=(0.1, 0.25), trials=3, progress=False
    )
    np.testing.assert_array_equal(alone.discount_totals, code.discount_totals)
    # common random numbers: trial t of every setting has the same seed
    assert code.lanes.seeds[code.lane(0.25, 0.5, 1)] == code.lanes.seeds[code.lane(0.1, 0.99, 1)]


# ----------------------------------------------------------------------
# Error paths
# ----------------------------------------------------------------------


def test_bad_env_arguments():
    with pytest.raises(ValueError, match="reward"):
        SimpleWalker(reward="eq14")
    with pytest.raises(ValueError, match="rules"):
        SimpleWalker(rules="paper")
    with pytest.raises(ValueError, match="render_mode"):
        SimpleWalker(render_mode="human")
    env = SimpleWalker()
    with pytest.raises(RuntimeError, match="reset"):
        env.step(0)
    env.reset()
    with pytest.raises(ValueError, match="action"):
        env.step(9)
    with pytest.raises(ValueError, match="unknown reset option"):
        env.reset(options={"pose": (1, 2)})
    with pytest.raises(ValueError, match="integer degrees"):
        env.reset(options={"theta": (135.5, 90)})
    with pytest.raises(ValueError, match="illegal pose"):
        env.reset(options={"theta": (135, 100)})
    with pytest.raises(ValueError, match="base_x"):
        env.reset(options={"base_x": float("nan")})
    SimpleWalker(rules="code").reset(options={"theta": (135, 100)})  # the code allows illegal poses


def test_bad_function_arguments():
    with pytest.raises(ValueError, match="theta1"):
        forward_kinematics("a", 1.0)
    with pytest.raises(ValueError, match="broadcast"):
        forward_kinematics([1.0, 2.0], [1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match="foot"):
        base_change(0.0, 0.0, [0.0, 0.0], [1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match="hip"):
        is_illegal([1.0], [0.0, 0.0])
    with pytest.raises(ValueError, match="rules"):
        can_change_base([1.0, 0.0], rules="x")
    with pytest.raises(ValueError, match="reward"):
        shaping_reward([1.0, 0.0], reward="x")
    with pytest.raises(ValueError, match="positions"):
        animate(np.zeros((5, 2, 2)))
    with pytest.raises(ValueError, match="labels"):
        animate(np.zeros((5, 3, 2)), labels=["a", "b"])


def test_bad_learner_arguments():
    for field, value in (
        ("alpha", 0.0),
        ("alpha", 1.5),
        ("gamma", -0.1),
        ("update", "td"),
        ("random_actions", "some"),
        ("episodes", 0),
        ("epsilon", 2.0),
        ("reward", "x"),
    ):
        with pytest.raises(ValueError, match=field):
            WalkerConfig(**{field: value})
    with pytest.raises(TypeError, match="config"):
        learn_walker({"alpha": 0.1})
    with pytest.raises(ValueError, match="one seed per config"):
        learn_walker_lanes([TEXT, TEXT], [1])
    with pytest.raises(ValueError, match="same episodes and steps"):
        learn_walker_lanes([TEXT, WalkerConfig(episodes=5)], [1, 2])
    with pytest.raises(ValueError, match="seeds"):
        learn_walker_lanes([TEXT], [-1])
    with pytest.raises(TypeError, match="configs"):
        learn_walker_lanes([], [])
    with pytest.raises(ValueError, match="q must have shape"):
        greedy_walk(np.zeros((9, 5)))
    with pytest.raises(ValueError, match="gammas and alphas"):
        convergence_study(CODE, gammas=(), progress=False)
    with pytest.raises(ValueError, match="trials"):
        convergence_study(CODE, trials=0, progress=False)
    assert STATES[ERROR] == "error"
