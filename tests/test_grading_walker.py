"""The walker mini-project: its questions judged in this process (answers written from scratch, each known mistake
and its hint), the re-implementations its mistakes are computed with (checked against the package), the behaviour
classifier of the learning question, and the project graded end to end."""

from __future__ import annotations

import functools
from pathlib import Path

import nbformat
import numpy as np
import pytest
from grading_cases import assert_all_pass, assert_hint, public, results
from grading_notebooks import answered, grade_submissions, points, solutions, standard_submissions

from rlcourse.envs.walker import (
    ACTIONS,
    START_ANGLES,
    START_BASE_X,
    SimpleWalker,
    can_change_base,
    is_illegal,
)
from rlcourse.envs.walker import forward_kinematics as package_fk
from rlcourse.grading import _cases
from rlcourse.grading import walker_project as wp
from rlcourse.grading.grade import GradeOptions
from rlcourse.grading.markers import parse_source
from rlcourse.grading.questions import build_args, get_question, make
from rlcourse.walker_study import CODE, WalkerConfig, greedy_walk, learn_walker_lanes

ROOT = Path(__file__).resolve().parents[1]
SOURCE = ROOT / "exercises" / "source"
EPS = 1e-9

# ----------------------------------------------------------------------
# Answers written from scratch
# ----------------------------------------------------------------------


def forward_kinematics(theta1, theta2):
    a, b = np.deg2rad(theta1), np.deg2rad(theta1 + theta2)
    return np.array([np.cos(a), np.sin(a)]), np.array([np.cos(a) + np.cos(b), np.sin(a) + np.sin(b)])


def base_change(theta1, theta2, base_x):
    return (180 - theta1) % 360, (360 - theta2) % 360, base_x + forward_kinematics(theta1, theta2)[1][0]


def kind(theta1, theta2, *, exact_contact=False, skip=()):
    (hx, hy), (fx, fy) = forward_kinematics(theta1, theta2)
    if (
        ("head" not in skip and not min(fx, 0) - EPS <= hx <= max(fx, 0) + EPS)
        or ("ground" not in skip and fy < -EPS)
        or ("above" not in skip and fy > hy + EPS)
    ):
        return "error"
    contact = fy == 0 if exact_contact else abs(fy) <= EPS
    if contact and np.hypot(fx, fy) > 1 + EPS and (fx > EPS or "ahead" in skip):
        return "newbase"
    return "other"


def reward_eq12(theta1, theta2):
    return {"error": -1.0, "newbase": 1.0, "other": 0.0}[kind(theta1, theta2)]


def reward_eq13(theta1, theta2):
    k = kind(theta1, theta2)
    if k != "other":
        return -1.0 if k == "error" else 1000.0
    return 100 / np.sqrt(2) * np.linalg.norm(forward_kinematics(theta1, theta2)[1])


def walk(actions, *, first_time=True, reset_record=False, step_rule=False, keep_illegal=False):
    t1, t2 = START_ANGLES
    base_x = START_BASE_X
    record = last = base_x + forward_kinematics(t1, t2)[1][0]
    out = []
    for a in np.asarray(actions).tolist():
        n1, n2 = (t1 + ACTIONS[a][0]) % 360, (t2 + ACTIONS[a][1]) % 360
        k = kind(n1, n2)
        if k == "error":
            out.append(-1.0)
            if keep_illegal:
                t1, t2 = n1, n2
            continue
        if k == "newbase":
            t1, t2, base_x = base_change(n1, n2, base_x)
            out.append(1000.0)
            if reset_record:
                record = base_x + forward_kinematics(t1, t2)[1][0]
            last = base_x + forward_kinematics(t1, t2)[1][0]
            continue
        t1, t2 = n1, n2
        x = base_x + forward_kinematics(t1, t2)[1][0]
        if not first_time or x > (last if step_rule else record):
            out.append(reward_eq13(t1, t2))
            record = max(record, x)
        else:
            out.append(0.0)
        last = x
    return np.array(out)


def episode_rewards(actions):
    return walk(actions)


def train_walkers(reward, seeds):
    config = WalkerConfig.code(reward=reward, episodes=3)
    return learn_walker_lanes([config] * len(seeds), [int(s) for s in seeds], progress=False).q


ANSWERS = {
    "walker_project.forward_kinematics": forward_kinematics,
    "walker_project.base_change": base_change,
    "walker_project.reward_eq12": reward_eq12,
    "walker_project.reward_eq13": reward_eq13,
    "walker_project.episode_rewards": episode_rewards,
    "walker_project.train_walkers": train_walkers,
}


#: The points of every question: what the source notebook declares and a full-marks submission gets.
FULL = {
    "walker_project.forward_kinematics": 5,
    "walker_project.base_change": 4,
    "walker_project.reward_eq12": 8,
    "walker_project.reward_eq13": 7,
    "walker_project.episode_rewards": 10,
    "walker_project.train_walkers": 8,
}


@pytest.fixture(scope="module")
def source():
    return parse_source(nbformat.read(SOURCE / "walker_project.ipynb", as_version=4), "walker_project.ipynb")


def test_the_source_notebook_declares_every_question_with_its_points(source) -> None:
    assert {q: qc.points for q, qc in source.questions.items()} == FULL
    assert [(c.id, c.points, len(c.rubric)) for c in source.written] == [("walker_project.reflection", 8.0, 4)]
    assert all(len(qc.hidden) >= 2 for qc in source.questions.values())


def test_every_public_and_hidden_case_accepts_the_answers_written_here(source) -> None:
    for qid, answer in ANSWERS.items():
        assert_all_pass(qid, answer, list(get_question(qid).cases) + list(source.questions[qid].hidden))


# ----------------------------------------------------------------------
# The re-implementations behind the mistakes agree with the package
# ----------------------------------------------------------------------


def test_the_pose_tests_agree_with_the_package_on_the_degree_grid() -> None:
    t1, t2 = np.meshgrid(np.arange(0, 360, 3), np.arange(0, 360, 3), indexing="ij")
    hip, foot = package_fk(t1, t2, degrees=True)
    illegal = is_illegal(hip, foot)
    new_base = ~illegal & can_change_base(foot)
    ours = np.array([[wp._pose_outcome(a, b) for a, b in zip(r1, r2)] for r1, r2 in zip(t1, t2)])
    assert np.array_equal(ours == "error", illegal) and np.array_equal(ours == "newbase", new_base)
    assert (ours == "newbase").sum() > 5 and (ours == "other").sum() > 100


def test_the_episode_simulator_agrees_with_the_environment() -> None:
    sequences = [_cases.walker_actions("random", steps=300, seed=s) for s in range(3)]
    sequences.append(_cases.walker_actions("walk", changes=3, pattern=[2, 6], steps=20))
    for actions in sequences:
        env = SimpleWalker(reward="eq13_first_time", rules="text")
        env.reset()
        expected = np.array([env.step(int(a))[1] for a in actions])
        np.testing.assert_array_equal(wp._simulate(actions), expected)
        env = SimpleWalker(reward="eq13", rules="text")
        env.reset()
        np.testing.assert_array_equal(wp._simulate(actions, first_time=False), [env.step(int(a))[1] for a in actions])


def test_the_shortest_walk_reaches_each_base_change_and_matches_the_case_study() -> None:
    first, _ = _cases.path_to_base_change(360 * START_ANGLES[0] + START_ANGLES[1])
    assert len(first) == 152  # the case study's breadth-first search: "first base change after >= 152 steps"
    actions = _cases.walker_actions("walk", changes=2, pattern=[4], steps=5)
    env = SimpleWalker(rules="text")
    env.reset()
    infos = [env.step(int(a))[4] for a in actions]
    assert infos[len(first) - 1]["base_changes"] == 1 and infos[-1]["base_changes"] == 2
    assert [info["state"] for info in infos].count("newbase") == 2


# ----------------------------------------------------------------------
# Each question's mistakes
# ----------------------------------------------------------------------


def test_forward_kinematics_mistakes() -> None:
    def radians(theta1, theta2):
        hip = np.array([np.cos(theta1), np.sin(theta1)])
        return hip, hip + np.array([np.cos(theta1 + theta2), np.sin(theta1 + theta2)])

    assert_hint("walker_project.forward_kinematics", radians, "convert them")

    def absolute(theta1, theta2):
        hip, _ = forward_kinematics(theta1, theta2)
        return hip, hip + np.array([np.cos(np.radians(theta2)), np.sin(np.radians(theta2))])

    assert_hint("walker_project.forward_kinematics", absolute, "measured from link 1")
    assert_hint(
        "walker_project.forward_kinematics",
        lambda theta1, theta2: forward_kinematics(theta1, theta2)[::-1],
        "in this order",
    )
    assert_hint(
        "walker_project.forward_kinematics",
        lambda theta1, theta2: (
            forward_kinematics(theta1, theta2)[0],
            forward_kinematics(theta1, theta2)[1] - forward_kinematics(theta1, theta2)[0],
        ),
        "the hip plus link 2",
    )
    (r,) = results(
        "walker_project.forward_kinematics",
        lambda theta1, theta2: np.zeros(2),
        public("walker_project.forward_kinematics", 0),
    )
    assert r.message.startswith("expected a tuple (hip, foot)")


def test_base_change_mistakes_and_angles_modulo_360() -> None:
    assert_all_pass(
        "walker_project.base_change",
        lambda theta1, theta2, base_x: (-180 - theta1, -theta2, base_change(theta1, theta2, base_x)[2]),
    )  # the same angles modulo 360
    assert_hint(
        "walker_project.base_change",
        lambda theta1, theta2, base_x: (theta1 - 180, theta2 - 360, base_change(theta1, theta2, base_x)[2]),
        "change sign",
    )
    assert_hint(
        "walker_project.base_change",
        lambda theta1, theta2, base_x: (360 - theta1, 180 - theta2, base_change(theta1, theta2, base_x)[2]),
        "in this order",
    )
    assert_hint(
        "walker_project.base_change",
        lambda theta1, theta2, base_x: (
            *base_change(theta1, theta2, base_x)[:2],
            forward_kinematics(theta1, theta2)[1][0],
        ),
        "in the WORLD",
        public("walker_project.base_change", 0),
    )
    assert_hint(
        "walker_project.base_change",
        lambda theta1, theta2, base_x: (
            *base_change(theta1, theta2, base_x)[:2],
            base_x + forward_kinematics(theta1, theta2)[0][0],
        ),
        "not the hip",
    )


EQ12_MISTAKES = [
    (dict(skip=("head",)), "Assumption I", 1),
    (dict(skip=("ground",)), "below the ground", 2),
    (dict(skip=("ahead",)), "in FRONT of the base", 0),
]


def test_reward_eq12_each_test_left_out_is_named() -> None:
    for options, words, case in EQ12_MISTAKES:

        def wrong(theta1, theta2, _o=options):
            return {"error": -1.0, "newbase": 1.0, "other": 0.0}[kind(theta1, theta2, **_o)]

        assert_hint("walker_project.reward_eq12", wrong, words, public("walker_project.reward_eq12", case))

    def at_least_one(theta1, theta2):
        (hx, hy), (fx, fy) = forward_kinematics(theta1, theta2)
        if kind(theta1, theta2) == "error":
            return -1.0
        return 1.0 if abs(fy) <= EPS and np.hypot(fx, fy) >= 1 - EPS and fx > EPS else 0.0

    assert_hint(
        "walker_project.reward_eq12", at_least_one, "strictly more than 1", public("walker_project.reward_eq12", 4)
    )


def test_reward_eq12_without_a_slack_fails_where_rounding_decides(source) -> None:
    def exact(theta1, theta2):
        return {"error": -1.0, "newbase": 1.0, "other": 0.0}[kind(theta1, theta2, exact_contact=True)]

    hidden = source.questions["walker_project.reward_eq12"].hidden
    out = results("walker_project.reward_eq12", exact, hidden)
    long_step = next(r for r in out if r.name.startswith("(40, 280)"))
    assert long_step.status == "failed" and "not f_y == 0" in long_step.hint

    def above(theta1, theta2):
        return {"error": -1.0, "newbase": 1.0, "other": 0.0}[kind(theta1, theta2, skip=("above",))]

    above_head = next(r for r in results("walker_project.reward_eq12", above, hidden) if "above the head" in r.name)
    assert above_head.status == "failed" and "below the head" in above_head.hint


def test_reward_eq13_mistakes() -> None:
    def code_distance(theta1, theta2):
        k = kind(theta1, theta2)
        if k != "other":
            return -1.0 if k == "error" else 1000.0
        next_base = np.array([np.sqrt(2), 0.0])
        return 100 / (2 * np.sqrt(2)) * np.linalg.norm(next_base - forward_kinematics(theta1, theta2)[1])

    assert_hint(
        "walker_project.reward_eq13",
        code_distance,
        "MATLAB listing's distance",
        public("walker_project.reward_eq13", 1),
    )
    assert_hint(
        "walker_project.reward_eq13",
        lambda theta1, theta2: (
            reward_eq13(theta1, theta2) * np.sqrt(2) / 100
            if kind(theta1, theta2) == "other"
            else reward_eq13(theta1, theta2)
        ),
        "scales the distance",
        public("walker_project.reward_eq13", 0, 1),
    )
    assert_hint(
        "walker_project.reward_eq13",
        lambda theta1, theta2: 1.0 if kind(theta1, theta2) == "newbase" else reward_eq13(theta1, theta2),
        "pays 1000",
        public("walker_project.reward_eq13", 2),
    )
    (r,) = results("walker_project.reward_eq13", lambda theta1, theta2: "far", public("walker_project.reward_eq13", 0))
    assert r.message == "the reward should be a number; got the string 'far'"


def test_episode_rewards_mistakes() -> None:
    assert_hint(
        "walker_project.episode_rewards",
        lambda actions: walk(actions, first_time=False),
        "paid at every step",
        public("walker_project.episode_rewards", 1, 2),
    )
    assert_hint(
        "walker_project.episode_rewards",
        lambda actions: walk(actions, reset_record=True),
        "across base changes",
        public("walker_project.episode_rewards", 2),
    )
    assert_hint(
        "walker_project.episode_rewards",
        lambda actions: walk(actions, step_rule=True),
        "Compare with the RECORD",
        public("walker_project.episode_rewards", 1),
    )
    (r,) = results(
        "walker_project.episode_rewards",
        lambda actions: walk(actions)[:-1],
        public("walker_project.episode_rewards", 0),
    )
    assert r.message == "rewards should have shape (20,); got shape (19,)"


def test_an_episode_with_illegal_moves_carried_out_is_named(source) -> None:
    hidden = source.questions["walker_project.episode_rewards"].hidden
    (r, _) = results("walker_project.episode_rewards", lambda actions: walk(actions, keep_illegal=True), hidden)
    assert r.status == "failed" and "is refused" in r.hint


# ----------------------------------------------------------------------
# The learning question: behaviour
# ----------------------------------------------------------------------


def test_the_fast_walk_is_the_package_s_greedy_walk() -> None:
    rng = np.random.default_rng(0)
    tables = [train_walkers(reward, [0])[0] for reward in ("eq12", "eq13", "matlab")] + [
        rng.standard_normal((5, 9)) for _ in range(3)
    ]
    stats = wp.classify_walks(np.array(tables))
    for i, q in enumerate(tables):
        w = greedy_walk(q, CODE)
        foot_x = w.positions[:, 2, 0]
        assert stats["base_changes"][i] == w.base_changes[-1]
        assert abs(stats["distance"][i] - w.distances[-1]) < 1e-9
        assert abs(stats["path"][i] - np.abs(np.diff(foot_x)).sum()) < 1e-9
    assert stats["behaviour"][:3].tolist() == ["stands", "shakes", "walks"]


def test_train_walkers_is_judged_by_what_the_walkers_do() -> None:
    assert_all_pass("walker_project.train_walkers", train_walkers)

    def ignores_reward(reward, seeds):
        return train_walkers("eq13", seeds)

    assert_hint(
        "walker_project.train_walkers",
        ignores_reward,
        "learned the shaking leg",
        public("walker_project.train_walkers", 0),
    )

    def always_fixed(reward, seeds):
        return train_walkers("eq13_first_time", seeds)

    assert_hint(
        "walker_project.train_walkers", always_fixed, "should not teach them", public("walker_project.train_walkers", 1)
    )
    (r,) = results(
        "walker_project.train_walkers",
        lambda reward, seeds: train_walkers("eq12", seeds),
        public("walker_project.train_walkers", 0),
    )
    assert "0 of 10 walkers walk" in r.message and "it stands still" in r.message and "stand still" in r.hint
    (r,) = results(
        "walker_project.train_walkers",
        lambda reward, seeds: np.zeros((5, 9)),
        public("walker_project.train_walkers", 0),
    )
    assert r.message == "q (one Q table per seed) should have shape (10, 5, 9); got shape (5, 9)"


def test_the_walker_actions_factory() -> None:
    assert build_args({"a": make("walker_actions", kind="repeat", pattern=[2, 6], steps=5)})["a"].tolist() == [
        2,
        6,
        2,
        6,
        2,
    ]
    random = _cases.walker_actions("random", steps=50, seed=1)
    assert random.min() >= 0 and random.max() <= 8 and len(random) == 50
    with pytest.raises(ValueError, match="kind must be"):
        _cases.walker_actions("dance")
    with pytest.raises(ValueError, match="pattern"):
        _cases.walker_actions("repeat", steps=3)


# ----------------------------------------------------------------------
# End to end
# ----------------------------------------------------------------------

OPTIONS = GradeOptions(timeout_cell=60, timeout_total=300, memory_limit_mb=1536, output_limit=20_000)
PARTIAL = (
    "walker_project.forward_kinematics",
    "walker_project.base_change",
    "walker_project.reward_eq12",
    "walker_project.reward_eq13",
)


submission = functools.partial(answered, ROOT / "exercises" / "walker_project.ipynb")  # the student notebook, answered


@pytest.fixture(scope="module")
def graded(tmp_path_factory: pytest.TempPathFactory) -> dict:
    root = tmp_path_factory.mktemp("walker")
    sol = solutions(SOURCE / "walker_project.ipynb")
    no_fix = sol["walker_project.episode_rewards"].replace("        if foot_x > record:", "        if True:")
    assert no_fix != sol["walker_project.episode_rewards"]
    subs = {
        **standard_submissions("walker_project", {k: v for k, v in sol.items() if k in PARTIAL}),
        "mistake": submission({**sol, "walker_project.episode_rewards": no_fix}),
    }
    return grade_submissions(subs, "walker_project", root, OPTIONS)


@pytest.mark.slow
def test_the_source_graded_as_a_submission_gets_full_marks(graded) -> None:
    rep = graded["source"]
    assert rep["assignment"] == "walker_project" and rep["errors"] == []
    assert (rep["score"], rep["max_score"], rep["written_points"]) == (42.0, 42.0, 8.0)
    hidden = [c for q in rep["questions"] if q["kind"] == "auto" for c in q["cases"] if c["visibility"] == "hidden"]
    assert len(hidden) == 14 and all(c["passed"] for c in hidden)


@pytest.mark.slow
def test_the_blank_project_gets_zero(graded) -> None:
    rep = graded["blank"]
    assert rep["score"] == 0 and rep["flags"] == []
    assert {q["message"] for q in rep["questions"] if q["kind"] == "auto"} == {"not attempted yet"}


@pytest.mark.slow
def test_a_partial_project_gets_the_kinematics_and_the_pose_rewards(graded) -> None:
    assert points(graded["partial"]) == {q: (p if q in PARTIAL else 0.0) for q, p in FULL.items()}
    assert graded["partial"]["score"] == 24


@pytest.mark.slow
def test_reward_13_without_the_fix_gets_the_hint_of_the_shaking_leg(graded) -> None:
    rep = graded["mistake"]
    # swinging forward only ever reaches new ground, so the first case is right by luck; the random
    # actions of the hidden case too turn out to pay only on new ground
    got = points(rep)
    assert {q: p for q, p in got.items() if q != "walker_project.episode_rewards"} == {
        q: p for q, p in FULL.items() if q != "walker_project.episode_rewards"
    }
    cases = next(q for q in rep["questions"] if q["id"] == "walker_project.episode_rewards")["cases"]
    failed = [c for c in cases if not c["passed"]]
    assert got["walker_project.episode_rewards"] == 10 - sum(c["max_points"] for c in failed)
    assert {c["name"] for c in failed} >= {"the shaking leg: forward and back, 30 steps (actions 2, 6, 2, 6, ...)"}
    assert all("makes the leg shake" in c["hint"] for c in failed)
