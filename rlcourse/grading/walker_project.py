r"""The walker mini-project: the graded questions of ``exercises/source/walker_project.ipynb``.

The reward design of the paper *Learning robot control* (its simple
walker, section 4.4), rebuilt by the student piece by piece and compared
with :mod:`rlcourse.envs.walker`, then trained with the package's
vectorised learner (:func:`rlcourse.walker_study.learn_walker_lanes`).

======================================  ===============================================  ==========================================
question                                the student writes                               compared with
======================================  ===============================================  ==========================================
``walker_project.forward_kinematics``   ``forward_kinematics(theta1, theta2)`` (degrees)  :func:`rlcourse.envs.walker.forward_kinematics`
                                        -> ``(hip, foot)``
``walker_project.base_change``          ``base_change(theta1, theta2, base_x)``          :func:`rlcourse.envs.walker.base_change`
                                        -> ``(theta1, theta2, base_x)``                  (angles modulo 360)
``walker_project.reward_eq12``          ``reward_eq12(theta1, theta2)`` -> -1, 0 or 1     :func:`~rlcourse.envs.walker.is_illegal`,
                                                                                         :func:`~rlcourse.envs.walker.can_change_base`
``walker_project.reward_eq13``          ``reward_eq13(theta1, theta2)``                  the same and :func:`~rlcourse.envs.walker.shaping_reward`
``walker_project.episode_rewards``      ``episode_rewards(actions)``: (13) with the      :class:`~rlcourse.envs.walker.SimpleWalker`
                                        first-time fix along an episode                  (``reward="eq13_first_time"``)
``walker_project.train_walkers``        ``train_walkers(reward, seeds)`` -> ``Q`` tables  the walk of each learned walker
======================================  ===============================================  ==========================================

Every pose question is one case per hand-built pose, named after what the
pose is (the start pose, a foot below the ground, the text's first
base-change pose, ...), so a wrong answer says which test of the paper it
gets wrong; each known mistake (a test left out, the contact tested without
a slack, the code's distance in place of the text's, the record of the
first-time rule reset at a base change, ...) is recomputed on the case by
:func:`_pose_outcome` or :func:`_simulate`, small re-implementations with a
switch per mistake whose default settings the tests check against the
package.

The learning question is judged by behaviour, not by numbers: each learned
``Q`` table is walked greedily for 500 steps under the code's rules (the
reading of the paper in which the case study's walker walks; see
``book/walker_case_study.ipynb``), and the walker is classified as
**walking** (at least two base changes), **shaking** (no base change and
its foot changes direction at least 100 times) or **standing** (no base
change and the foot moves less than 0.1 in all).  A case asks for a
behaviour in at least ``min_ok`` of its seeds: reward (13) with the
first-time fix must walk, (13) without it must shake (the paper's figure
4(a)), (12) must stand.  With the paper's learner (``WalkerConfig.code``:
SARSA, ``epsilon = 0.001``) and 1 to 20 episodes, 40 of 40 seeds walk
under either first-time reward and stand under (12), and 38 of 40 shake
under (13) (seeds 21 and 25 are sent elsewhere by an early random action):
hence "at least 8 of 10", and seeds 0 to 9 for the public cases, where all
ten shake.
"""

from __future__ import annotations

import functools
from collections.abc import Mapping
from typing import Any

import numpy as np

from rlcourse.grading._cases import Case, make
from rlcourse.grading.compare import Mismatch, Verdict, as_array, describe, num, num_pair, unpack
from rlcourse.grading.questions import Mistake, Question, register

__all__ = ["QUESTIONS", "classify_walks"]

#: The slack of every comparison of the paper's tests (the package's ``EXACT``).
EPS = 1e-9

_KINEMATICS = ("rlcourse.envs.walker.forward_kinematics", "rlcourse.envs.walker.base_change")
_TESTS = (
    "rlcourse.envs.walker.is_illegal",
    "rlcourse.envs.walker.can_change_base",
    "rlcourse.envs.walker.shaping_reward",
    "rlcourse.envs.walker.new_base_reward",
)
_ENVIRONMENT = (
    "rlcourse.envs.walker.SimpleWalker.step",
    "rlcourse.envs.walker.SimpleWalker.reset",
    "rlcourse.walker_study.walker_tables",
    "rlcourse.walker_study.greedy_walk",
    "rlcourse.walker_study.learn_walker",
)


# ----------------------------------------------------------------------
# Reimplementations with a switch per mistake (defaults: the package)
# ----------------------------------------------------------------------


def _pose_outcome(
    theta1: float,
    theta2: float,
    *,
    head: bool = True,
    ground: bool = True,
    above: bool = True,
    exact_contact: bool = False,
    at_least_one: bool = False,
    ahead: bool = True,
) -> str:
    """``"error"``, ``"newbase"`` or ``"other"`` for the pose a move arrives at, under the text's tests."""
    from rlcourse.envs.walker import forward_kinematics

    hip, foot = forward_kinematics(theta1, theta2, degrees=True)
    (hx, hy), (fx, fy) = hip.tolist(), foot.tolist()
    lo, hi = min(fx, 0.0), max(fx, 0.0)
    illegal = (head and (hx < lo - EPS or hx > hi + EPS)) or (ground and fy < -EPS) or (above and fy > hy + EPS)
    if illegal:
        return "error"
    contact = fy == 0.0 if exact_contact else abs(fy) <= EPS
    dist = float(np.hypot(fx, fy))
    far = dist >= 1.0 - EPS if at_least_one else dist > 1.0 + EPS
    if contact and far and (fx > EPS or not ahead):
        return "newbase"
    return "other"


def _eq12(theta1, theta2, **mistake) -> dict[str, Any] | None:
    outcome = _pose_outcome(theta1, theta2, **mistake)
    r = {"error": -1.0, "newbase": 1.0, "other": 0.0}[outcome]
    if mistake and r == _eq12(theta1, theta2)["r"]:
        return None  # the mistake changes nothing on this pose
    return {"r": r}


def _shaping(theta1, theta2, distance: str = "text") -> float:
    from rlcourse.envs.walker import forward_kinematics, shaping_reward

    _, foot = forward_kinematics(theta1, theta2, degrees=True)
    if distance == "text":
        return float(shaping_reward(foot, reward="eq13"))
    if distance == "code":
        return float(shaping_reward(foot, reward="matlab"))
    if distance == "no_factor":
        return float(np.hypot(*foot))
    raise ValueError(distance)  # pragma: no cover


def _eq13(theta1, theta2, *, distance: str = "text", new_base: float = 1000.0, **tests) -> dict[str, Any] | None:
    outcome = _pose_outcome(theta1, theta2, **tests)
    r = {"error": -1.0, "newbase": new_base}.get(outcome)
    if r is None:
        r = _shaping(theta1, theta2, distance)
    if (distance != "text" or new_base != 1000.0 or tests) and np.isclose(r, _eq13(theta1, theta2)["r"]):
        return None
    return {"r": r}


def _simulate(
    actions,
    *,
    first_time: bool = True,
    reset_record: bool = False,
    relative: bool = False,
    step_rule: bool = False,
    keep_illegal: bool = False,
    at_least: bool = False,
) -> np.ndarray:
    """The rewards of an episode under the text's rules and (13), with the first-time fix or a mistaken one."""
    from rlcourse.envs.walker import (
        ACTIONS,
        START_ANGLES,
        START_BASE_X,
        base_change,
        can_change_base,
        forward_kinematics,
        is_illegal,
        shaping_reward,
    )

    t1, t2 = START_ANGLES
    base_x = START_BASE_X
    foot_world = base_x + float(forward_kinematics(t1, t2, degrees=True)[1][0])
    record = float(forward_kinematics(t1, t2, degrees=True)[1][0]) if relative else foot_world
    rewards = []
    for a in np.asarray(actions).tolist():
        d1, d2 = ACTIONS[int(a)]
        n1, n2 = (t1 + d1) % 360, (t2 + d2) % 360
        hip, foot = forward_kinematics(n1, n2, degrees=True)
        if is_illegal(hip, foot, rules="text"):
            rewards.append(-1.0)
            if keep_illegal:
                t1, t2 = n1, n2
                foot_world = base_x + float(foot[0])
            continue
        if can_change_base(foot, rules="text"):
            rewards.append(1000.0)
            b1, b2, base = base_change(n1, n2, (base_x, 0.0), foot, degrees=True)
            t1, t2, base_x = int(b1) % 360, int(b2) % 360, float(base[0])
            foot_world = base_x + float(forward_kinematics(t1, t2, degrees=True)[1][0])
            if reset_record:
                record = foot_world
            continue
        t1, t2 = n1, n2
        r = float(shaping_reward(foot, reward="eq13"))
        x = float(foot[0]) if relative else base_x + float(foot[0])
        if first_time:
            reference = foot_world if step_rule else record
            new_ground = x >= reference if at_least else x > reference
            if not new_ground:
                r = 0.0
            elif not step_rule:
                record = x
        foot_world = base_x + float(foot[0])
        rewards.append(r)
    return np.array(rewards)


# ----------------------------------------------------------------------
# Q1 forward kinematics, Q2 the base change
# ----------------------------------------------------------------------


def _fk_expected(theta1, theta2, *, mistake: str | None = None) -> dict[str, Any] | None:
    from rlcourse.envs.walker import forward_kinematics

    t1, t2 = float(theta1), float(theta2)
    if mistake is None:
        hip, foot = forward_kinematics(t1, t2, degrees=True)
    elif mistake == "radians":
        hip, foot = forward_kinematics(t1, t2)
    elif mistake == "absolute":  # theta2 taken as the angle of link 2 against the ground
        hip, _ = forward_kinematics(t1, t2, degrees=True)
        foot = hip + np.array([np.cos(np.radians(t2)), np.sin(np.radians(t2))])
    elif mistake == "swapped":
        foot, hip = forward_kinematics(t1, t2, degrees=True)
    elif mistake == "link":  # the foot measured from the hip
        hip, foot = forward_kinematics(t1, t2, degrees=True)
        foot = foot - hip
    else:  # pragma: no cover
        raise ValueError(mistake)
    return {"hip": np.asarray(hip, dtype=float), "foot": np.asarray(foot, dtype=float)}


def _fk_compare(args: Mapping[str, Any], expected: dict, got: Any, options: Mapping[str, Any]) -> Verdict:
    try:
        hip, foot = unpack(got, ("hip", "foot"))
        hip, foot = as_array(hip, "hip", (2,)), as_array(foot, "foot", (2,))
    except Mismatch as err:
        return Verdict(False, str(err))
    lines = []
    for name, e, g in (("hip", expected["hip"], hip), ("foot", expected["foot"], foot)):
        if np.max(np.abs(e - g)) > 1e-12:
            lines.append(f"{name}: expected ({num(e[0])}, {num(e[1])}), got ({num(g[0])}, {num(g[1])})")
    return Verdict(not lines, "\n".join(lines))


FORWARD_KINEMATICS = Question(
    id="walker_project.forward_kinematics",
    title="Forward kinematics of the walker",
    function="forward_kinematics",
    returns=("hip", "foot"),
    expected=_fk_expected,
    compare=_fk_compare,
    cases=(
        Case("the start pose (135, 90): foot on the ground behind the base", {"theta1": 135, "theta2": 90}),
        Case("the end pose (45, 270): foot on the ground in front", {"theta1": 45, "theta2": 270}),
        Case("swinging, (95, 165)", {"theta1": 95, "theta2": 165}),
    ),
    reference=("rlcourse.envs.walker.forward_kinematics",),
    forbidden=_TESTS + _ENVIRONMENT,
    mistakes=(
        Mistake(
            "degrees used as radians",
            "The angles are in degrees: convert them (np.radians, or np.deg2rad) before np.cos and np.sin.",
            functools.partial(_fk_expected, mistake="radians"),
        ),
        Mistake(
            "theta2 taken as an absolute angle",
            "theta2 is measured from link 1, not from the ground: link 2 points at the angle theta1 + theta2, "
            "so foot = hip + (cos(theta1 + theta2), sin(theta1 + theta2)) (equation (14)).",
            functools.partial(_fk_expected, mistake="absolute"),
        ),
        Mistake(
            "hip and foot swapped",
            "Return (hip, foot) in this order: the hip is the end of link 1 (equation (15)), the foot the end of "
            "link 2 (equation (14)).",
            functools.partial(_fk_expected, mistake="swapped"),
        ),
        Mistake(
            "foot measured from the hip",
            "Both positions are in the base frame S1: the foot is the hip plus link 2, "
            "f = (cos t1 + cos(t1 + t2), sin t1 + sin(t1 + t2)).",
            functools.partial(_fk_expected, mistake="link"),
        ),
    ),
)


def _bc_expected(theta1, theta2, base_x, *, mistake: str | None = None) -> dict[str, Any] | None:
    from rlcourse.envs.walker import base_change, forward_kinematics

    t1, t2, bx = float(theta1), float(theta2), float(base_x)
    hip, foot = forward_kinematics(t1, t2, degrees=True)
    n1, n2, base = base_change(t1, t2, (bx, 0.0), foot, degrees=True)
    n1, n2, new_x = float(n1), float(n2), float(base[0])
    if mistake == "minus":
        n1, n2 = t1 - 180.0, t2 - 360.0
    elif mistake == "exchanged":
        n1, n2 = 360.0 - t1, 180.0 - t2
    elif mistake == "offset":
        new_x = float(foot[0])
    elif mistake == "hip":
        new_x = bx + float(hip[0])
    return {"angles": np.array([n1, n2]), "base_x": new_x}


def _angle_gap(a: float, b: float) -> float:
    return abs((a - b + 180.0) % 360.0 - 180.0)


def _bc_compare(args: Mapping[str, Any], expected: dict, got: Any, options: Mapping[str, Any]) -> Verdict:
    try:
        t1, t2, bx = unpack(got, ("theta1", "theta2", "base_x"))
        values = [float(as_array(x, name, ())) for x, name in ((t1, "theta1"), (t2, "theta2"), (bx, "base_x"))]
    except Mismatch as err:
        return Verdict(False, str(err))
    lines = []
    for name, e, g in zip(("theta1", "theta2"), expected["angles"], values[:2]):
        if _angle_gap(e, g) > 1e-9:
            lines.append(f"{name}: expected {num(e % 360)} degrees (modulo 360), got {num(g)}")
    if abs(values[2] - expected["base_x"]) > 1e-12 * max(1.0, abs(expected["base_x"])):
        e, g = num_pair(expected["base_x"], values[2])
        lines.append(f"base_x: expected {e}, got {g}")
    return Verdict(not lines, "\n".join(lines))


BASE_CHANGE = Question(
    id="walker_project.base_change",
    title="The base change",
    function="base_change",
    returns=("theta1", "theta2", "base_x"),
    expected=_bc_expected,
    compare=_bc_compare,
    cases=(
        Case(
            "the end pose (45, 270) with the base at sqrt(2): back to the start pose, one step on",
            {"theta1": 45, "theta2": 270, "base_x": 1.4142135623730951},
        ),
        Case("the text's first base-change pose (59, 242), base at 0", {"theta1": 59, "theta2": 242, "base_x": 0.0}),
    ),
    reference=("rlcourse.envs.walker.base_change",),
    forbidden=_TESTS + _ENVIRONMENT + ("rlcourse.envs.walker.forward_kinematics",),
    mistakes=(
        Mistake(
            "angles minus 180 and 360",
            "The paper's new angles are pi - theta1 and 2 pi - theta2 (180 - theta1 and 360 - theta2 in "
            "degrees): the angles change sign, they are not shifted.",
            functools.partial(_bc_expected, mistake="minus"),
        ),
        Mistake(
            "pi and 2 pi exchanged",
            "theta1_new = pi - theta1 (180 - theta1) and theta2_new = 2 pi - theta2 (360 - theta2), in this order.",
            functools.partial(_bc_expected, mistake="exchanged"),
        ),
        Mistake(
            "new base at the foot's offset",
            "The new base is where the foot is in the WORLD: b_new = b_old + f, the old base plus the foot's "
            "position relative to it.",
            functools.partial(_bc_expected, mistake="offset"),
        ),
        Mistake(
            "new base at the hip",
            "The foot, not the hip, becomes the new base: b_new = b_old + f.",
            functools.partial(_bc_expected, mistake="hip"),
        ),
    ),
)


# ----------------------------------------------------------------------
# Q3, Q4: rewards (12) and (13) of one pose
# ----------------------------------------------------------------------


def _reward_compare(args: Mapping[str, Any], expected: dict, got: Any, options: Mapping[str, Any]) -> Verdict:
    if isinstance(got, np.ndarray) and got.ndim == 0:
        got = got[()]
    if not isinstance(got, (np.integer, np.floating)) or isinstance(got, np.bool_) or not np.isfinite(got):
        return Verdict(False, f"the reward should be a number; got {describe(got)}")
    r = float(got)
    if abs(r - expected["r"]) <= 1e-9 * max(1.0, abs(expected["r"])):
        return Verdict(True)
    e, g = num_pair(expected["r"], r)
    return Verdict(False, f"r: expected {e}, got {g}")


_EQ12_MISTAKES = (
    Mistake(
        "the head test left out",
        "Assumption I: the head (hip) must be between base and foot in x, b_x <= h_x <= f_x or b_x >= h_x >= f_x "
        "(the paper's function h); a pose breaking it is an error, -1.",
        functools.partial(_eq12, head=False),
    ),
    Mistake(
        "the ground test left out",
        "Assumption II: the foot may not go below the ground, f_y < g_y is an error (-1).",
        functools.partial(_eq12, ground=False),
    ),
    Mistake(
        "the foot above the head allowed",
        "Assumption II also keeps the foot below the head: f_y > h_y is an error (-1).",
        functools.partial(_eq12, above=False),
    ),
    Mistake(
        "contact tested without a slack",
        "The foot's height is computed with rounding errors (sin 280 degrees is not exactly -sin 80 degrees in "
        "floating point): 'touches the ground' means |f_y| <= 1e-9, not f_y == 0.",
        functools.partial(_eq12, exact_contact=True),
    ),
    Mistake(
        "distance at least 1",
        "The text asks for ||f - b|| > 1, strictly more than 1 (with the slack: > 1 + 1e-9); a step of exactly 1 "
        "does not change the base.",
        functools.partial(_eq12, at_least_one=True),
    ),
    Mistake(
        "the foot in front of the base not required",
        "Assumption III needs the foot in FRONT of the base, f_x > b_x: at the start pose the foot touches the "
        "ground sqrt(2) behind the base, which is no base change.",
        functools.partial(_eq12, ahead=False),
    ),
)

REWARD_EQ12 = Question(
    id="walker_project.reward_eq12",
    title="Reward (12)",
    function="reward_eq12",
    returns=("r",),
    expected=_eq12,
    compare=_reward_compare,
    cases=(
        Case("the start pose (135, 90): foot on the ground, behind the base", {"theta1": 135, "theta2": 90}),
        Case("(100, 200): the head behind the base, the foot in front", {"theta1": 100, "theta2": 200}),
        Case("(135, 100): the foot below the ground", {"theta1": 135, "theta2": 100}),
        Case("(59, 242): the text's first base-change pose", {"theta1": 59, "theta2": 242}),
        Case("(60, 240): the foot on the ground exactly 1 in front", {"theta1": 60, "theta2": 240}),
    ),
    reference=("rlcourse.envs.walker.is_illegal", "rlcourse.envs.walker.can_change_base"),
    forbidden=_KINEMATICS + _TESTS + _ENVIRONMENT,
    mistakes=_EQ12_MISTAKES,
)

REWARD_EQ13 = Question(
    id="walker_project.reward_eq13",
    title="Reward (13)",
    function="reward_eq13",
    returns=("r",),
    expected=_eq13,
    compare=_reward_compare,
    cases=(
        Case("the start pose (135, 90): the foot sqrt(2) from the base", {"theta1": 135, "theta2": 90}),
        Case("swinging, (95, 165): the foot near the base", {"theta1": 95, "theta2": 165}),
        Case("(59, 242): a base change", {"theta1": 59, "theta2": 242}),
        Case("(135, 100): the foot below the ground", {"theta1": 135, "theta2": 100}),
    ),
    reference=("rlcourse.envs.walker.shaping_reward", "rlcourse.envs.walker.new_base_reward"),
    forbidden=_KINEMATICS + _TESTS + _ENVIRONMENT,
    mistakes=(
        Mistake(
            "the code's distance",
            "That is the MATLAB listing's distance, 100 / (2 sqrt 2) * ||b* - f||, from the foot to the NEXT base. "
            "Equation (13) of the text pays 100 / ||b* - b|| * ||f - b||, the foot's distance to the base, with "
            "||b* - b|| = sqrt(2).",
            functools.partial(_eq13, distance="code"),
        ),
        Mistake(
            "the factor 100 / ||b* - b|| left out",
            "Equation (13) scales the distance: 100 / ||b* - b|| * ||f - b|| with ||b* - b|| = sqrt(2), so that "
            "the start pose pays 100.",
            functools.partial(_eq13, distance="no_factor"),
        ),
        Mistake(
            "the base change paid 1",
            "In equation (13) a base change pays 1000 (it was 1 in equation (12)).",
            functools.partial(_eq13, new_base=1.0),
        ),
        *(Mistake(m.name, m.hint, functools.partial(_eq13, **m.expected.keywords)) for m in _EQ12_MISTAKES),
    ),
)


# ----------------------------------------------------------------------
# Q5: the first-time fix along an episode
# ----------------------------------------------------------------------


def _episode_expected(actions, *, mistake: str | None = None) -> dict[str, Any] | None:
    from rlcourse.envs.walker import SimpleWalker

    actions = np.asarray(actions, dtype=np.int64)
    if mistake is None:
        env = SimpleWalker(reward="eq13_first_time", rules="text")
        env.reset()
        return {"rewards": np.array([env.step(int(a))[1] for a in actions.tolist()])}
    flags = {
        "no_fix": {"first_time": False},
        "reset": {"reset_record": True},
        "relative": {"relative": True},
        "step": {"step_rule": True},
        "illegal": {"keep_illegal": True},
        "at_least": {"at_least": True},
    }[mistake]
    rewards = _simulate(actions, **flags)
    if np.allclose(rewards, _simulate(actions)):
        return None
    return {"rewards": rewards}


def _episode_compare(args: Mapping[str, Any], expected: dict, got: Any, options: Mapping[str, Any]) -> Verdict:
    exp = expected["rewards"]
    try:
        r = as_array(got, "rewards", exp.shape)
    except Mismatch as err:
        return Verdict(False, str(err))
    bad = np.flatnonzero(np.abs(r - exp) > 1e-9 * np.maximum(1.0, np.abs(exp)))
    if not bad.size:
        return Verdict(True)
    actions = np.asarray(args["actions"]).tolist()
    lines = [f"the rewards differ at {bad.size} of {exp.size} steps; first:"]
    for t in bad[:3]:
        e, g = num_pair(exp[t], r[t])
        lines.append(f"  step {t + 1} (action {actions[t]}): expected {e}, got {g}")
    return Verdict(False, "\n".join(lines))


EPISODE_REWARDS = Question(
    id="walker_project.episode_rewards",
    title="Reward (13), paid only the first time",
    function="episode_rewards",
    returns=("rewards",),
    expected=_episode_expected,
    compare=_episode_compare,
    cases=(
        Case(
            "swinging the foot forward for 20 steps (action 2 each time)",
            {"actions": make("walker_actions", kind="repeat", pattern=[2], steps=20)},
            points=2,
        ),
        Case(
            "the shaking leg: forward and back, 30 steps (actions 2, 6, 2, 6, ...)",
            {"actions": make("walker_actions", kind="repeat", pattern=[2, 6], steps=30)},
            points=2,
        ),
        Case(
            "the shortest walk to the first base change, then 15 steps forward and back",
            {"actions": make("walker_actions", kind="walk", changes=1, pattern=[2, 6], steps=15)},
            points=2,
        ),
    ),
    reference=("rlcourse.envs.walker.SimpleWalker.step",),
    forbidden=_KINEMATICS + _TESTS + _ENVIRONMENT,
    mistakes=(
        Mistake(
            "no first-time rule",
            "That is reward (13) paid at every step, the reward that makes the leg shake. The fix pays the "
            "distance reward only when the foot reaches ground it has not reached before in this episode: its "
            "world x must beat the largest x so far (its record), and then the record moves up.",
            functools.partial(_episode_expected, mistake="no_fix"),
        ),
        Mistake(
            "record reset at the base change",
            "Keep the foot's record for the whole episode, across base changes (as the paper's code does): after "
            "a base change the foot starts behind, and earns nothing until it passes the ground already covered.",
            functools.partial(_episode_expected, mistake="reset"),
        ),
        Mistake(
            "record kept in the base frame",
            "Compare WORLD positions, base_x + f_x: the foot's x relative to the base jumps back at every base change.",
            functools.partial(_episode_expected, mistake="relative"),
        ),
        Mistake(
            "paid whenever the foot moves forward",
            "Paying each forward move (x greater than at the last step) still pays a shaking leg on every "
            "forward half of the shake. Compare with the RECORD, the largest x reached so far in the episode.",
            functools.partial(_episode_expected, mistake="step"),
        ),
        Mistake(
            "illegal moves carried out",
            "Under the text's rules an illegal move is refused: reward -1 and the walker stays where it was "
            "(the paper's MATLAB code applies it anyway; the text says the assumptions hold always).",
            functools.partial(_episode_expected, mistake="illegal"),
        ),
        Mistake(
            "paid at the record itself",
            "New ground means STRICTLY beyond the record (x > record): a foot that comes back to where it "
            "has been, or does not move, earns nothing.",
            functools.partial(_episode_expected, mistake="at_least"),
        ),
    ),
)


# ----------------------------------------------------------------------
# Q6: training, judged by behaviour
# ----------------------------------------------------------------------

BEHAVIOURS = ("walks", "shakes", "stands")
#: What each reward should teach the paper's learner.
EXPECTED_BEHAVIOUR = {"eq13_first_time": "walks", "matlab": "walks", "eq13": "shakes", "eq12": "stands"}


def classify_walks(q: Any, steps: int = 500) -> dict[str, np.ndarray]:
    """Walk learned walkers greedily under the code's rules; their base changes, distance, reversals, path.

    ``q`` has shape ``(n, 5, 9)``.  Each walker starts at the start pose and
    takes ``argmax_a Q(s, a)`` (first index on ties) for ``steps`` steps,
    as :func:`rlcourse.walker_study.greedy_walk` does (the tests check that
    they agree), all walkers at once with the lookup tables of
    :func:`rlcourse.walker_study.walker_tables`.

    Returns
    -------
    dict with ``base_changes``, ``distance`` (of the hip), ``reversals``
    (how often the foot's horizontal motion changed direction), ``path``
    (total horizontal distance the foot travelled) and ``behaviour``
    (``"walks"``, ``"shakes"``, ``"stands"`` or ``"other"``), each an array of
    length ``n``.
    """
    from rlcourse.envs.walker import START_ANGLES, START_BASE_X, STATES
    from rlcourse.walker_study import WalkerTables, walker_tables

    q = np.asarray(q, dtype=np.float64)
    tab = walker_tables("code", "matlab")
    n = q.shape[0]
    lanes = np.arange(n)
    pose = np.full(n, WalkerTables.index(*START_ANGLES))
    base = np.full(n, START_BASE_X)
    state = np.zeros(n, dtype=np.int64)
    changes = np.zeros(n, dtype=np.int64)
    reversals = np.zeros(n, dtype=np.int64)
    path = np.zeros(n)
    direction = np.zeros(n)
    foot = base + tab.foot_x[pose]
    start_hip = START_BASE_X + tab.hip_x[pose]
    newbase = STATES.index("newbase")
    for _ in range(steps):
        a = q[lanes, state].argmax(axis=1)
        move = 9 * pose + a
        base = base + tab.advance[tab.attempt[move]]
        state = tab.next_state[move].astype(np.int64)
        pose = tab.next_pose[move]
        changes += state == newbase
        new_foot = base + tab.foot_x[pose]
        step = new_foot - foot
        moving = np.abs(step) > EPS
        sign = np.sign(step)
        reversals += moving & (direction != 0) & (sign != direction)
        direction = np.where(moving, sign, direction)
        path += np.abs(step)
        foot = new_foot
    distance = base + tab.hip_x[pose] - start_hip
    behaviour = np.where(
        changes >= 2,
        "walks",
        np.where(
            (changes == 0) & (reversals >= 100), "shakes", np.where((changes == 0) & (path < 0.1), "stands", "other")
        ),
    )
    return {"base_changes": changes, "distance": distance, "reversals": reversals, "path": path, "behaviour": behaviour}


def _train_expected(reward, seeds, *, behaviour: str | None = None) -> dict[str, Any] | None:
    wanted = EXPECTED_BEHAVIOUR.get(str(reward))
    if wanted is None:
        raise ValueError(f"reward must be one of {sorted(EXPECTED_BEHAVIOUR)}; got {reward!r}")
    if behaviour is not None:
        return None if behaviour == wanted else {"behaviour": behaviour}
    return {"behaviour": wanted}


def _describe_walker(stats: Mapping[str, np.ndarray], i: int) -> str:
    kind = stats["behaviour"][i]
    what = {"walks": "it walks", "shakes": "it shakes", "stands": "it stands still", "other": "none of the three"}[kind]
    return (
        f"{int(stats['base_changes'][i])} base changes, hip moved {num(stats['distance'][i])}, foot changed "
        f"direction {int(stats['reversals'][i])} times and travelled {num(stats['path'][i])}: {what}"
    )


def _train_compare(args: Mapping[str, Any], expected: dict, got: Any, options: Mapping[str, Any]) -> Verdict:
    n = len(np.asarray(args["seeds"]).tolist())
    try:
        q = as_array(got, "q (one Q table per seed)", (n, 5, 9))
    except Mismatch as err:
        return Verdict(False, str(err))
    stats = classify_walks(q)
    wanted = expected["behaviour"]
    ok = stats["behaviour"] == wanted
    min_ok = int(options.get("min_ok", n))
    if int(ok.sum()) >= min_ok:
        return Verdict(True)
    first = int(np.flatnonzero(~ok)[0])
    verb = {"walks": "walk", "shakes": "shake", "stands": "stand"}[wanted]
    return Verdict(
        False,
        f"{int(ok.sum())} of {n} walkers {verb} (at least {min_ok} needed); walker {first + 1}: "
        + _describe_walker(stats, first),
    )


TRAIN_WALKERS = Question(
    id="walker_project.train_walkers",
    title="Train walkers and watch what they learn",
    function="train_walkers",
    returns=("q",),
    expected=_train_expected,
    compare=_train_compare,
    cases=(
        Case(
            "reward (13) with the first-time fix: the walkers walk (at least 8 of 10)",
            {"reward": "eq13_first_time", "seeds": list(range(10))},
            points=2,
            options={"min_ok": 8},
        ),
        Case(
            "reward (13) without the fix: the leg shakes (at least 8 of 10)",
            {"reward": "eq13", "seeds": list(range(10))},
            points=2,
            options={"min_ok": 8},
        ),
    ),
    reference=("rlcourse.walker_study.learn_walker",),
    forbidden=("rlcourse.walker_study.greedy_walk",),
    mistakes=(
        Mistake(
            "shaking walkers",
            "Your walkers have learned the shaking leg: they are paid the distance reward at every step, so a "
            "foot going back and forth earns more than walking. Pass the first-time reward to the learner "
            "(WalkerConfig(reward=reward, ...)).",
            functools.partial(_train_expected, behaviour="shakes"),
        ),
        Mistake(
            "standing walkers",
            "Your walkers stand still: with reward (12) the only signal before the first base change, more "
            "than a hundred steps away, is -1 for errors, and not moving avoids them. Is the learner given the "
            "`reward` argument?",
            functools.partial(_train_expected, behaviour="stands"),
        ),
        Mistake(
            "walking walkers",
            "Your walkers walk, but this reward should not teach them to: is the learner given the `reward` "
            "argument? With (13) and no fix the paper's learner finds the shaking leg within an episode.",
            functools.partial(_train_expected, behaviour="walks"),
        ),
    ),
)


QUESTIONS = (FORWARD_KINEMATICS, BASE_CHANGE, REWARD_EQ12, REWARD_EQ13, EPISODE_REWARDS, TRAIN_WALKERS)
register(*QUESTIONS)
