r"""The "simple walker" of the paper *Learning robot control*, as a Gymnasium environment.

The walker is a planar two-link arm, the SCARA manipulator of the paper's
DH table (``l1 = l2 = 1``, both joints revolute), standing on flat ground.
Its **base** (the stance foot) sits on the ground; link 1 goes from the
base up to the **hip** (the paper's "head"), link 2 from the hip down to
the swinging **foot**.  Angles: :math:`\theta_1` of link 1 against the
ground, :math:`\theta_2` of link 2 relative to link 1.  In the base frame
:math:`S_1` (equations (14) and (15) of the paper)

.. math::

    \mathbf h = (\cos\theta_1, \sin\theta_1), \qquad
    \mathbf f = (\cos\theta_1 + \cos(\theta_1 + \theta_2),\;
                 \sin\theta_1 + \sin(\theta_1 + \theta_2)),

and the world frame :math:`S_0` adds the base's displacement
:math:`\mathbf b`.  The walker starts at :math:`(\theta_1, \theta_2) =
(135^\circ, 90^\circ)` with the base at :math:`x = \sqrt 2`, so the foot
touches the ground behind it at :math:`x = 0`; it swings the foot forward
past the base and, when the foot lands in front, the two swap roles (a
**base change**): :math:`\theta \leftarrow (\pi - \theta_1, 2\pi -
\theta_2)`, :math:`\mathbf b \leftarrow \mathbf b + \mathbf f`.  At the end
pose :math:`(45^\circ, 270^\circ)` the foot is at :math:`x = 2\sqrt 2` and
the base change gives back the start pose, one step of :math:`\sqrt 2`
further on.

Pieces, from the bottom up (the pure functions are vectorised):

===================================  ==================================================
piece                                what it is
===================================  ==================================================
:func:`forward_kinematics`           hip and foot in the base frame, equations (14)-(15)
:func:`base_change`                  the paper's role swap of foot and base
:func:`is_illegal`                   assumptions I and II (the error condition)
:func:`can_change_base`              assumption III (contact, distance, foot past base)
:func:`shaping_reward`               the distance reward of equation (13), text or code
:class:`SimpleWalker`                the Gymnasium environment
:func:`animate`, :func:`animation_html`  an episode as a matplotlib / HTML animation
===================================  ==================================================

The learners and the paper's convergence study are in
:mod:`rlcourse.walker_study`.

Text and code
-------------
The paper describes the walker twice, in its text (section 4.4, equations
(12) and (13), algorithm 1) and in its MATLAB code (appendix A.2), and the
two disagree.  :class:`SimpleWalker` implements the **text** by default and
the code as an option (``rules="code"``, ``reward="matlab"``); the learners
of :mod:`rlcourse.walker_study` do the same for the update rule and the
random action.  Every difference (text / code / here):

- *Foot below the head*: error if :math:`f_y > h_y` / if :math:`f_y > h_y
  - 0.5` / ``rules="text"`` or ``"code"``.
- *Head between base and foot*: :math:`b_x \le h_x \le f_x` or reversed /
  the same with a tolerance of 0.001 / ``rules``.
- *Foot above the ground*: error if :math:`f_y < g_y` / if :math:`f_y <
  -0.001` / ``rules``.
- *Contact*: :math:`f_y = g_y` / :math:`|f_y - g_y| < 0.001` / ``rules``.
- *Distance for a base change*: :math:`\|f - b\| > 1` / :math:`\|f - b\|
  \ge \sqrt 2/2` / ``rules``.
- *After an illegal move*: not said (but the assumptions must hold
  "always") / the illegal pose is kept and the walker goes on from it /
  ``rules="text"`` refuses the move (the walker stays), ``"code"`` keeps it.
- *Standing, forward, backward*: not defined / by the sign of the shaping
  distance, so *standing* only with the foot exactly at the next base (a
  base-change pose: never) and *backward* never / ``rules="text"``
  classifies by the foot's horizontal motion in the step, ``"code"`` as
  the code.
- *Reward of a base change*: 1 in (12), 1000 in (13) / 1000 / ``reward``.
- *Other steps under (12)*: no case given / (not in the code) / 0.
- *Shaping reward*: :math:`100/\|b^* - b\| \cdot \|f - b\|`, the foot's
  distance to the base / :math:`100/(2\sqrt 2) \cdot \|b^* - f\|`, its
  distance to the next base / ``reward="eq13"``, ``"eq13_first_time"`` or
  ``"matlab"``.
- *"Reward only the first time"*: not detailed / the shaping reward only
  when the foot passes the largest :math:`x` it had so far in the episode,
  a record not reset at a base change / both first-time variants do that.
- *Random action*: epsilon-greedy over the actions / drawn among the
  first **5** of the 9 actions (``randint`` over the number of *states*) /
  learner option ``random_actions="all"`` or ``"first5"``.
- *Update*: Q-learning (algorithm 1) / SARSA, with the next
  epsilon-greedy action / learner option ``update="q_learning"`` or
  ``"sarsa"``.

Angles live on a grid of whole degrees: the start angles are whole degrees
and every action adds -1, 0 or +1 degree, so the pose is kept exactly as a
pair of integers modulo 360 (the MATLAB code accumulates radians in
floating point instead; the difference is below :math:`10^{-12}` rad).
Where a test of the paper holds with equality in exact arithmetic at a
grid pose (for example :math:`f_y = h_y - 0.5` at
:math:`\theta_1 + \theta_2 = 210^\circ`, or the head exactly above the base
at :math:`\theta_1 = 90^\circ`), floating-point rounding would decide it at
random; every comparison therefore has a slack of :data:`EXACT` =
:math:`10^{-9}`, so it is decided as exact arithmetic decides it (every other
grid comparison is more than :math:`10^{-6}` away from its threshold, and the
smallest non-zero move of the foot is :math:`4 \times 10^{-6}`).
"""

from __future__ import annotations

import numbers
from collections.abc import Sequence
from typing import Any, Literal

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from rlcourse._checks import check_choice, check_count, check_finite

__all__ = [
    "ACTIONS",
    "EXACT",
    "REWARDS",
    "RULES",
    "START_ANGLES",
    "START_BASE_X",
    "STATES",
    "STEP_LENGTH",
    "SimpleWalker",
    "animate",
    "animation_html",
    "base_change",
    "can_change_base",
    "forward_kinematics",
    "is_illegal",
    "new_base_reward",
    "shaping_reward",
]

#: The observed states, in the paper's (and the code's) order.
STATES: tuple[str, ...] = ("standing", "forward", "backward", "error", "newbase")
STANDING, FORWARD, BACKWARD, ERROR, NEWBASE = range(5)

#: The 9 actions: joint increments ``(d theta1, d theta2)`` in degrees, in the code's order.
ACTIONS: tuple[tuple[int, int], ...] = tuple((d1, d2) for d1 in (-1, 0, 1) for d2 in (-1, 0, 1))

#: Start pose ``(theta1, theta2)`` in degrees: :math:`(3\pi/4, \pi/2)`.
START_ANGLES: tuple[int, int] = (135, 90)
#: Start position of the base on the ground, :math:`x = \sqrt 2`, so that the foot is at ``x = 0``.
START_BASE_X: float = float(np.sqrt(2.0))
#: Distance :math:`\|b^* - b\|` from the base to the next planned base (the length of a full step).
STEP_LENGTH: float = float(np.sqrt(2.0))

#: Slack of every comparison, so that grid poses on a threshold are decided as in exact arithmetic.
EXACT: float = 1e-9

#: Names of the reward variants, see :class:`SimpleWalker`.
REWARDS: tuple[str, ...] = ("eq12", "eq13", "eq13_first_time", "matlab")
#: Names of the rule sets: the paper's text or its MATLAB code.
RULES: tuple[str, ...] = ("text", "code")

# Tolerances and margins of the MATLAB code.
_CODE_TOL = 0.001  # head interval, ground, contact
_CODE_HEAD_MARGIN = 0.5  # foot at least 0.5 below the head
_CODE_MIN_STEP = float(np.sqrt(2.0) / 2.0)  # ||f - b|| >= sqrt(2)/2 for a base change
_TEXT_MIN_STEP = 1.0  # ||f - b|| > 1 for a base change

RewardName = Literal["eq12", "eq13", "eq13_first_time", "matlab"]
RulesName = Literal["text", "code"]


# ----------------------------------------------------------------------
# Kinematics and the paper's tests: pure, vectorised functions
# ----------------------------------------------------------------------


def forward_kinematics(theta1: Any, theta2: Any, *, degrees: bool = False) -> tuple[np.ndarray, np.ndarray]:
    r"""Hip and foot of the walker in its base frame, equations (14) and (15) with ``l1 = l2 = 1``.

    .. math::

        \mathbf h = (\cos\theta_1, \sin\theta_1), \qquad
        \mathbf f = \mathbf h + (\cos(\theta_1 + \theta_2), \sin(\theta_1 + \theta_2)).

    These are the translation columns of the DH transforms :math:`T_1^2`
    and :math:`T_1^3` of the paper's SCARA table (both links of length 1,
    no offsets, no twists).

    Parameters
    ----------
    theta1, theta2 : array_like
        Joint angles, broadcast together; radians unless ``degrees=True``.
    degrees : bool
        Angles in degrees (the environment's integer grid).

    Returns
    -------
    hip, foot : ndarray, shape ``(..., 2)``
        ``(x, y)`` positions relative to the base.

    Examples
    --------
    >>> hip, foot = forward_kinematics(3 * np.pi / 4, np.pi / 2)   # the start pose
    >>> np.round(hip, 4).tolist(), np.round(foot, 4).tolist()
    ([-0.7071, 0.7071], [-1.4142, 0.0])
    >>> hip, foot = forward_kinematics([135, 45], [90, 270], degrees=True)   # start and end pose
    >>> np.round(foot, 4).tolist()
    [[-1.4142, 0.0], [1.4142, -0.0]]
    """
    t1 = check_finite(theta1, "theta1")
    t2 = check_finite(theta2, "theta2")
    try:
        t1, t2 = np.broadcast_arrays(t1, t2)
    except ValueError:
        raise ValueError(f"theta1 and theta2 must broadcast together; got shapes {t1.shape} and {t2.shape}") from None
    if degrees:
        t1, t2 = np.radians(t1), np.radians(t2)
    hip = np.stack([np.cos(t1), np.sin(t1)], axis=-1)
    t12 = t1 + t2
    foot = hip + np.stack([np.cos(t12), np.sin(t12)], axis=-1)
    return hip, foot


def base_change(
    theta1: Any, theta2: Any, base: Any, foot: Any, *, degrees: bool = False
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    r"""The paper's role swap: the foot becomes the base and the base the foot.

    .. math::

        \theta_{\text{new}} = (\pi - \theta_1,\; 2\pi - \theta_2), \qquad
        \mathbf b_{\text{new}} = \mathbf b + \mathbf f,

    with :math:`\mathbf f` the foot relative to the old base.  When both
    ends are on the ground (:math:`\theta_2 \equiv -2\theta_1`, the only
    way the foot touches level ground away from the base), the new angles
    describe the *same* physical pose seen from the other end, so the
    walker does not jump; from the end pose :math:`(45^\circ, 270^\circ)`
    it gives the start pose :math:`(135^\circ, 90^\circ)`.  Angles are
    returned as the formula gives them, not wrapped.

    Parameters
    ----------
    theta1, theta2 : array_like
        Joint angles before the change (radians, or degrees with ``degrees=True``).
    base : array_like, shape ``(..., 2)``
        The base in the world frame.
    foot : array_like, shape ``(..., 2)``
        The foot **relative to the base** (as returned by :func:`forward_kinematics`).
    degrees : bool
        Angles in degrees (then :math:`\pi` is 180 and :math:`2\pi` is 360).

    Returns
    -------
    theta1_new, theta2_new : ndarray
    base_new : ndarray, shape ``(..., 2)``

    Examples
    --------
    >>> _, foot = forward_kinematics(45, 270, degrees=True)
    >>> t1, t2, b = base_change(45, 270, [np.sqrt(2), 0.0], foot, degrees=True)
    >>> float(t1), float(t2), np.round(b, 4).tolist()
    (135.0, 90.0, [2.8284, 0.0])
    """
    t1 = check_finite(theta1, "theta1")
    t2 = check_finite(theta2, "theta2")
    base = _as_points(base, "base")
    foot = _as_points(foot, "foot")
    half, full = (180.0, 360.0) if degrees else (np.pi, 2.0 * np.pi)
    return half - t1, full - t2, base + foot


def is_illegal(hip: Any, foot: Any, *, rules: RulesName = "text") -> np.ndarray:
    r"""Whether a pose breaks assumption I or II of the paper: the *error* condition.

    In the base frame, with the ground at the base's height (:math:`g_y =
    b_y = 0`):

    * ``rules="text"`` (equation (12)): the head is not between base and
      foot in :math:`x` (the paper's function :math:`h = 1`), or
      :math:`f_y < g_y` (foot below the ground), or :math:`f_y > h_y`
      (foot above the head);
    * ``rules="code"`` (the MATLAB ``action``): :math:`f_y > h_y - 0.5`,
      or the head outside :math:`[\min(b_x, f_x) - 0.001, \max(b_x, f_x)
      + 0.001]`, or :math:`f_y < -0.001`.

    Every comparison has the slack :data:`EXACT` (decided as in exact arithmetic).

    Parameters
    ----------
    hip, foot : array_like, shape ``(..., 2)``
        Positions relative to the base, as from :func:`forward_kinematics`.
    rules : {"text", "code"}

    Returns
    -------
    ndarray of bool, shape ``(...)``

    Examples
    --------
    >>> hip, foot = forward_kinematics([135, 135, 100], [90, 100, 200], degrees=True)
    >>> is_illegal(hip, foot).tolist()    # start pose; foot under the ground; head behind, foot ahead
    [False, True, True]
    >>> hip, foot = forward_kinematics(135, 60, degrees=True)   # foot 0.26 below the head
    >>> is_illegal(hip, foot, rules="text").tolist(), is_illegal(hip, foot, rules="code").tolist()
    (False, True)
    """
    rules = check_choice(rules, RULES, "rules")
    hip = _as_points(hip, "hip")
    foot = _as_points(foot, "foot")
    hx, hy = hip[..., 0], hip[..., 1]
    fx, fy = foot[..., 0], foot[..., 1]
    lo, hi = np.minimum(fx, 0.0), np.maximum(fx, 0.0)
    if rules == "text":
        head_outside = (hx < lo - EXACT) | (hx > hi + EXACT)
        return head_outside | (fy < -EXACT) | (fy > hy + EXACT)
    head_outside = (hx < lo - _CODE_TOL - EXACT) | (hx > hi + _CODE_TOL + EXACT)
    return (fy > hy - _CODE_HEAD_MARGIN + EXACT) | head_outside | (fy < -_CODE_TOL - EXACT)


def can_change_base(foot: Any, *, rules: RulesName = "text") -> np.ndarray:
    r"""Assumption III: the foot touches the ground far enough in front of the base.

    * ``rules="text"`` (equations (12), (13)): :math:`f_y = g_y` (the
      contact function :math:`c = 1`), :math:`\|\mathbf f - \mathbf b\| > 1`
      and :math:`f_x > b_x`;
    * ``rules="code"``: :math:`|f_y - g_y| < 0.001`, :math:`\|\mathbf f -
      \mathbf b\| \ge \sqrt 2/2` and :math:`f_x > b_x`.

    A base change also needs a legal pose (:func:`is_illegal` is checked
    first, in the text as in the code).  With the foot on the ground at
    :math:`\theta_2 = 360^\circ - 2\theta_1`, the step is :math:`\|\mathbf
    f\| = 2\cos\theta_1`: the text changes base from :math:`\theta_1 \le
    59^\circ` (a step of at least 1.03), the code from :math:`\theta_1 \le
    69^\circ` (a step of at least 0.717).

    Parameters
    ----------
    foot : array_like, shape ``(..., 2)``
        The foot relative to the base.
    rules : {"text", "code"}

    Examples
    --------
    >>> _, foot = forward_kinematics([60, 59, 69, 70], [240, 242, 222, 220], degrees=True)
    >>> can_change_base(foot, rules="text").tolist(), can_change_base(foot, rules="code").tolist()
    ([False, True, False, False], [True, True, True, False])
    """
    rules = check_choice(rules, RULES, "rules")
    foot = _as_points(foot, "foot")
    fx, fy = foot[..., 0], foot[..., 1]
    dist = np.hypot(fx, fy)
    if rules == "text":
        return (np.abs(fy) <= EXACT) & (dist > _TEXT_MIN_STEP + EXACT) & (fx > EXACT)
    return (np.abs(fy) < _CODE_TOL - EXACT) & (dist >= _CODE_MIN_STEP - EXACT) & (fx > EXACT)


def shaping_reward(foot: Any, *, reward: RewardName = "eq13_first_time") -> np.ndarray:
    r"""The distance reward of equation (13), as the text writes it or as the code computes it.

    * ``"eq13"``, ``"eq13_first_time"`` (the text):
      :math:`\frac{100}{\|\mathbf b^* - \mathbf b\|}\|\mathbf f - \mathbf b\|`
      with :math:`\|\mathbf b^* - \mathbf b\| = \sqrt 2`, the distance from
      the foot to the **base**: 100 at the start, 0 when the foot passes
      under the hip onto the base, 100 again at the end pose;
    * ``"matlab"`` (the code): :math:`\frac{100}{2\sqrt2}\|\mathbf b^* -
      \mathbf f\|` with :math:`\mathbf b^* = \mathbf b + (\sqrt 2, 0)`, the
      distance from the foot to the **next base**: 100 at the start,
      falling to 0 at the end pose;
    * ``"eq12"``: 0 (equation (12) has no such term).

    Both are norms, never negative.  Whether a step is paid this reward
    (every step, or only when the foot reaches new ground) is decided by
    :class:`SimpleWalker`.

    Parameters
    ----------
    foot : array_like, shape ``(..., 2)``
        The foot relative to the base.
    reward : {"eq12", "eq13", "eq13_first_time", "matlab"}

    Examples
    --------
    >>> _, foot = forward_kinematics([135, 90, 45], [90, 180, 270], degrees=True)
    >>> np.round(shaping_reward(foot, reward="eq13"), 2).tolist()       # start, foot on base, end
    [100.0, 0.0, 100.0]
    >>> np.round(shaping_reward(foot, reward="matlab"), 2).tolist()
    [100.0, 50.0, 0.0]
    """
    reward = check_choice(reward, REWARDS, "reward")
    foot = _as_points(foot, "foot")
    fx, fy = foot[..., 0], foot[..., 1]
    if reward == "eq12":
        return np.zeros(fx.shape)
    if reward == "matlab":
        return 100.0 / (2.0 * np.sqrt(2.0)) * np.hypot(STEP_LENGTH - fx, fy)
    return 100.0 / STEP_LENGTH * np.hypot(fx, fy)


def new_base_reward(reward: RewardName) -> float:
    """The reward of a base change: 1 in equation (12), 1000 in (13) and in the code.

    Examples
    --------
    >>> new_base_reward("eq12"), new_base_reward("matlab")
    (1.0, 1000.0)
    """
    return 1.0 if check_choice(reward, REWARDS, "reward") == "eq12" else 1000.0


# ----------------------------------------------------------------------
# The environment
# ----------------------------------------------------------------------


class SimpleWalker(gym.Env):
    r"""The paper's two-link simple walker learning to walk on flat ground.

    ## Description
    A planar two-link walker (the SCARA arm of the paper, links of length
    1) stands with its base on the ground; each action turns the two joints
    by whole degrees.  It walks by swinging its foot from behind the base
    to in front of it and, when the foot lands far enough ahead, swapping
    the roles of foot and base (:func:`base_change`).  The geometry is in
    the module docstring; the pose is a pair of integer angles in degrees,
    modulo 360.

    The walker is a kinematic model, not a dynamic one: there is no
    gravity, no momentum, no falling; the paper's three assumptions decide
    which poses are legal.

    ## Action Space
    ``Discrete(9)``: the joint increments ``(d theta1, d theta2)`` in
    degrees of :data:`ACTIONS`, in the MATLAB code's order:

    - 0: (-1, -1), 1: (-1, 0), 2: (-1, +1),
    - 3: (0, -1),  4: (0, 0),  5: (0, +1),
    - 6: (+1, -1), 7: (+1, 0), 8: (+1, +1).

    ## Observation Space
    ``Discrete(5)``, :data:`STATES`: the **outcome of the last step**, not
    the pose (the paper's 5-state MDP):

    - 0: standing, 1: forward, 2: backward, 3: error, 4: newbase.

    *error*: the move broke assumption I or II (:func:`is_illegal`).
    *newbase*: the foot landed as assumption III demands
    (:func:`can_change_base`) and the base was changed.  Otherwise, with
    ``rules="text"``, *forward*, *backward* or *standing* as the foot moved
    forwards, backwards or not at all in the step (its horizontal position
    changed by more than :data:`EXACT`, less than -EXACT, or neither); with
    ``rules="code"``, as the MATLAB code: *standing* if the foot is exactly
    at the next base (which is a base-change pose, so it never happens),
    else *forward*; *backward* never happens.  ``reset`` returns
    *standing*.

    The observation is not Markov: the same state stands for many poses
    (the paper notices that "the function r produce different rewards for
    the same state").  So there is no ``P`` table for this environment.

    ## Starting State
    :data:`START_ANGLES` = (135, 90) degrees with the base at
    :data:`START_BASE_X` = :math:`\sqrt 2`: the foot on the ground at
    ``x = 0``, the hip above ``x = sqrt(2)/2``.  ``reset(options={"theta":
    (t1, t2), "base_x": x})`` starts elsewhere (integer degrees; with
    ``rules="text"`` the pose must be legal).

    ## Reward
    Selected by ``reward``:

    - ``"eq12"``: equation (12): -1 on *error*, +1 on *newbase*, 0 otherwise;
    - ``"eq13"``: equation (13): -1 on *error*, 1000 on *newbase*, else
      :func:`shaping_reward` (the text's :math:`100/\sqrt2 \cdot \|f - b\|`)
      at every step;
    - ``"eq13_first_time"`` (default): as ``"eq13"`` but the shaping reward
      is paid only when the foot reaches new ground: its world ``x``
      exceeds the largest ``x`` it had so far in the episode (which starts
      at the initial foot, ``x = 0``, and is *not* reset at a base
      change, so after a base change the foot earns nothing until it has
      passed the new base); 0 otherwise;
    - ``"matlab"``: the code's reward: the same first-time rule, with the
      code's distance :math:`100/(2\sqrt2) \cdot \|b^* - f\|` from the foot
      to the next base.

    ## Rules
    ``rules="text"`` (default) or ``"code"`` choose the tests of
    :func:`is_illegal` and :func:`can_change_base`, the classification
    above, and what an illegal move does: the text says the assumptions
    hold *always*, so the move is refused and the walker stays where it
    was; the code applies the move anyway and the walker goes on from the
    illegal pose.  The paper's MATLAB environment is ``SimpleWalker(
    reward="matlab", rules="code")``.  The module docstring lists every
    difference between the paper's text and its code.

    ## Episode End
    - Termination: never (the walker has no goal and cannot fall).
    - Truncation: ``gymnasium.make("rlcourse/SimpleWalker-v0")`` adds the
      paper's limit of 500 steps per episode.

    ## Information
    ``reset`` and ``step`` return ``info`` with ``"theta"`` (the pose in
    integer degrees), ``"hip"``, ``"foot"``, ``"base"`` (world ``(x, y)``),
    ``"distance"`` (how far the hip has moved forwards since the reset),
    ``"base_changes"`` and ``"state"`` (the observation's name).

    ## Arguments
    ```python
    import gymnasium as gym
    import rlcourse.envs  # registers the environment
    gym.make("rlcourse/SimpleWalker-v0", reward="eq13_first_time", rules="text", render_mode=None)
    ```

    Examples
    --------
    >>> env = SimpleWalker()
    >>> obs, info = env.reset(seed=0)
    >>> STATES[obs], info["theta"], np.round(info["foot"], 4).tolist()
    ('standing', (135, 90), [0.0, 0.0])
    >>> obs, reward, terminated, truncated, info = env.step(2)   # (-1, +1): swing the foot forward
    >>> STATES[obs], round(reward, 2), info["theta"], terminated
    ('forward', 99.12, (134, 91), False)
    >>> obs, reward, *_ = env.step(8)   # (+1, +1) would push the foot into the ground: refused
    >>> STATES[obs], reward, env.theta
    ('error', -1.0, (134, 91))
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 20}

    #: Pixels per unit length in ``rgb_array`` renders.
    pixels_per_unit: int = 60
    #: World window of ``rgb_array`` renders, ``(x_min, x_max, y_min, y_max)``; it pages forward
    #: by ``x_max - x_min - 2`` when the hip leaves it.
    view: tuple[float, float, float, float] = (-0.5, 7.5, -0.25, 1.25)

    def __init__(
        self, reward: RewardName = "eq13_first_time", rules: RulesName = "text", render_mode: str | None = None
    ) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']} or None; got {render_mode!r}")
        self.reward_name: str = check_choice(reward, REWARDS, "reward")
        self.rules: str = check_choice(rules, RULES, "rules")
        self.render_mode = render_mode
        self.action_space = spaces.Discrete(len(ACTIONS))
        self.observation_space = spaces.Discrete(len(STATES))
        self.first_time = self.reward_name in ("eq13_first_time", "matlab")
        self.theta: tuple[int, int] | None = None  # pose, integer degrees in [0, 360)
        self.base_x = START_BASE_X  # the base's world x (the ground is y = 0)
        self.max_foot_x = 0.0  # largest world x of the foot so far (the first-time rule)
        self.base_changes = 0
        self._bases: list[float] = []  # every base of the episode, for rendering
        self._start_hip_x = 0.0

    # -- the two Gymnasium methods ------------------------------------

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)  # the walker is deterministic; np_random is seeded but unused
        options = {} if options is None else dict(options)
        unknown = set(options) - {"theta", "base_x"}
        if unknown:
            raise ValueError(f"unknown reset option(s) {sorted(unknown)}; use 'theta' and/or 'base_x'")
        theta = _check_pose(options.get("theta", START_ANGLES), "options['theta']")
        base_x = options.get("base_x", START_BASE_X)
        if isinstance(base_x, bool) or not isinstance(base_x, numbers.Real) or not np.isfinite(base_x):
            raise ValueError(f"options['base_x'] must be a finite number; got {base_x!r}")
        hip, foot = forward_kinematics(*theta, degrees=True)
        if self.rules == "text" and is_illegal(hip, foot, rules="text"):
            raise ValueError(f"options['theta'] = {theta} is an illegal pose under the text's rules (see is_illegal)")
        self.theta = theta
        self.base_x = float(base_x)
        self.max_foot_x = self.base_x + float(foot[0])
        self.base_changes = 0
        self._bases = [self.base_x]
        self._start_hip_x = self.base_x + float(hip[0])
        return STANDING, self._info(STANDING)

    # The walker chapter prints this method (inspect.getsource): it keeps its own layout.
    # fmt: off
    def step(self, action: int):
        if self.theta is None:
            raise RuntimeError("call reset() before step()")
        if not self.action_space.contains(action):
            raise ValueError(f"action must be an integer in 0..{len(ACTIONS) - 1} (an index into ACTIONS); got {action!r}")
        d1, d2 = ACTIONS[int(action)]
        old_foot_x = float(forward_kinematics(*self.theta, degrees=True)[1][0])
        theta = ((self.theta[0] + d1) % 360, (self.theta[1] + d2) % 360)
        hip, foot = forward_kinematics(*theta, degrees=True)

        if is_illegal(hip, foot, rules=self.rules):  # assumptions I and II
            obs, reward = ERROR, -1.0
            if self.rules == "code":  # the code keeps the illegal pose; the text refuses the move
                self.theta = theta
        elif can_change_base(foot, rules=self.rules):  # assumption III: the foot becomes the base
            obs, reward = NEWBASE, new_base_reward(self.reward_name)
            t1, t2, base = base_change(*theta, (self.base_x, 0.0), foot, degrees=True)
            self.theta = (int(t1) % 360, int(t2) % 360)
            self.base_x = float(base[0])
            self.base_changes += 1
            self._bases.append(self.base_x)
        else:
            self.theta = theta
            obs = self._classify(old_foot_x, foot)
            reward = float(shaping_reward(foot, reward=self.reward_name))
            if self.first_time:  # pay only when the foot reaches new ground
                foot_x = self.base_x + float(foot[0])
                if foot_x > self.max_foot_x:
                    self.max_foot_x = foot_x
                else:
                    reward = 0.0
        # terminated=False: the walker never reaches a terminal state; truncated=False: the
        # time limit is added by gymnasium.make.
        return obs, reward, False, False, self._info(obs)
    # fmt: on

    # -- helpers --------------------------------------------------------

    def _classify(self, old_foot_x: float, foot: np.ndarray) -> int:
        """standing / forward / backward of a legal step that did not change the base."""
        if self.rules == "code":  # the sign of the code's distance to the next base: never negative
            return STANDING if float(shaping_reward(foot, reward="matlab")) <= EXACT else FORWARD
        moved = float(foot[0]) - old_foot_x
        if moved > EXACT:
            return FORWARD
        if moved < -EXACT:
            return BACKWARD
        return STANDING

    def positions(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """World positions ``(base, hip, foot)`` of the current pose, each an ``(x, y)`` array."""
        if self.theta is None:
            raise RuntimeError("call reset() first")
        hip, foot = forward_kinematics(*self.theta, degrees=True)
        base = np.array([self.base_x, 0.0])
        return base, base + hip, base + foot

    def _info(self, obs: int) -> dict[str, Any]:
        base, hip, foot = self.positions()
        return {
            "theta": self.theta,
            "hip": hip,
            "foot": foot,
            "base": base,
            "distance": float(hip[0]) - self._start_hip_x,
            "base_changes": self.base_changes,
            "state": STATES[obs],
        }

    # -- rendering ------------------------------------------------------

    def render(self) -> np.ndarray | None:
        if self.render_mode is None:
            gym.logger.warn(
                "You are calling render method without specifying any render mode, "
                'e.g. SimpleWalker(render_mode="rgb_array") or '
                'gym.make("rlcourse/SimpleWalker-v0", render_mode="rgb_array")'
            )
            return None
        if self.theta is None:
            raise RuntimeError("call reset() before render()")
        base, hip, foot = self.positions()
        return _draw(base, hip, foot, self._bases, self.view, self.pixels_per_unit)


def _draw(
    base: np.ndarray,
    hip: np.ndarray,
    foot: np.ndarray,
    bases: Sequence[float],
    view: tuple[float, float, float, float],
    ppu: int,
) -> np.ndarray:
    """An RGB image of the walker, drawn with numpy: ground, base marks, the two legs, the hip."""
    x0, x1, y0, y1 = view
    width = x1 - x0
    page = width - 2.0
    shift = max(0.0, np.floor((hip[0] - (x1 - 1.0)) / page) + 1.0) * page if hip[0] > x1 - 1.0 else 0.0
    x0, x1 = x0 + shift, x1 + shift
    w, h = int(round(width * ppu)), int(round((y1 - y0) * ppu))
    image = np.full((h, w, 3), 255, dtype=np.uint8)
    xx = x0 + (np.arange(w) + 0.5) / ppu
    yy = y1 - (np.arange(h) + 0.5) / ppu
    X, Y = np.meshgrid(xx, yy)
    image[Y < 0.0] = (225, 215, 195)  # the ground
    for k in np.arange(np.ceil(x0), x1):  # a tick every unit length
        image[(np.abs(X - k) < 0.6 / ppu) & (Y < 0.0) & (Y > -0.08)] = (120, 110, 90)
    for bx in bases:  # every base of the episode: a small triangle under the ground line
        tri = (Y < 0.0) & (Y > -0.12) & (np.abs(X - bx) < 0.6 * (Y + 0.12))
        image[tri] = (205, 85, 85)

    def segment(p: np.ndarray, q: np.ndarray, radius: float, color: tuple[int, int, int]) -> None:
        d = q - p
        t = np.clip(((X - p[0]) * d[0] + (Y - p[1]) * d[1]) / max(float(d @ d), 1e-12), 0.0, 1.0)
        image[np.hypot(X - p[0] - t * d[0], Y - p[1] - t * d[1]) < radius] = color

    segment(base, hip, 0.035, (60, 60, 60))  # link 1: stance leg
    segment(hip, foot, 0.035, (40, 90, 200))  # link 2: swing leg
    image[np.hypot(X - hip[0], Y - hip[1]) < 0.07] = (0, 0, 0)  # the hip ("head")
    image[np.hypot(X - foot[0], Y - foot[1]) < 0.045] = (40, 90, 200)
    return image


# ----------------------------------------------------------------------
# Animation
# ----------------------------------------------------------------------


def animate(
    positions: Any,
    *,
    every: int = 5,
    labels: Sequence[str] | None = None,
    xlim: tuple[float, float] | None = None,
    width: float = 7.0,
    dpi: int = 65,
    interval: int = 100,
):
    """A matplotlib animation of one or more walkers over an episode.

    Parameters
    ----------
    positions : array_like, shape ``(T, 3, 2)`` or ``(W, T, 3, 2)``
        World positions ``(base, hip, foot)`` of each frame, e.g. from
        :func:`rlcourse.walker_study.greedy_walk`; ``W`` walkers are drawn
        one above the other (a race).
    every : int
        Draw every ``every``-th frame (and always the last), to keep the
        animation small.
    labels : sequence of str, optional
        A name per walker.
    xlim : (float, float), optional
        The horizontal range; by default all positions with a margin.
    width, dpi : float, int
        Figure width [inches] and resolution; the height follows from the
        ranges (equal scales on both axes).  The HTML of
        :func:`animation_html` grows with the number of pixels per frame.
    interval : int
        Milliseconds between frames.

    Returns
    -------
    matplotlib.animation.FuncAnimation
        Play it with ``.to_jshtml()`` or :func:`animation_html`.  (Its figure is closed, so that a
        notebook does not also show it as a still image.)
    """
    import matplotlib.pyplot as plt
    from matplotlib.animation import FuncAnimation

    pos = _as_trajectories(positions)
    every = check_count(every, "every")
    W, T = pos.shape[:2]
    if labels is not None and len(labels) != W:
        raise ValueError(f"labels must name each of the {W} walker(s); got {len(labels)}")
    frames = list(range(0, T, every))
    if frames[-1] != T - 1:
        frames.append(T - 1)
    if xlim is None:
        xlim = (float(pos[..., 0].min()) - 0.3, float(pos[..., 0].max()) + 0.3)
    y_range = (-0.2, 1.15)
    axes_width = width - 0.6  # inches left for the axes, next to the tick labels
    height = axes_width * (y_range[1] - y_range[0]) / (xlim[1] - xlim[0]) + 0.55  # + title and ticks
    fig, axes = plt.subplots(W, 1, figsize=(width, height * W), dpi=dpi, squeeze=False)
    artists = []
    for w, ax in enumerate(axes[:, 0]):
        ax.set_xlim(*xlim)
        ax.set_ylim(*y_range)
        ax.set_aspect("equal")
        ax.set_yticks([])
        ax.axhspan(-0.2, 0.0, color="#e1d7c3", lw=0)
        if labels is not None:
            ax.set_title(labels[w], fontsize=8, loc="left")
        (marks,) = ax.plot([], [], "v", color="tab:red", ms=5)
        (stance,) = ax.plot([], [], "-", color="0.25", lw=3)
        (swing,) = ax.plot([], [], "-", color="tab:blue", lw=3)
        (head,) = ax.plot([], [], "o", color="k", ms=6)
        text = ax.text(0.99, 0.88, "", transform=ax.transAxes, ha="right", fontsize=8, family="monospace")
        artists.append((marks, stance, swing, head, text))
    fig.tight_layout()

    def draw(k: int):
        out = []
        for w, (marks, stance, swing, head, text) in enumerate(artists):
            base, hip, foot = pos[w, k]
            seen = np.unique(np.round(pos[w, : k + 1, 0, 0], 9))
            marks.set_data(seen, np.full(seen.shape, -0.05))
            stance.set_data([base[0], hip[0]], [base[1], hip[1]])
            swing.set_data([hip[0], foot[0]], [hip[1], foot[1]])
            head.set_data([hip[0]], [hip[1]])
            text.set_text(f"step {k:3d}  hip x = {hip[0]:5.2f}")
            out += [marks, stance, swing, head, text]
        return out

    anim = FuncAnimation(fig, draw, frames=frames, interval=interval, blit=True)
    plt.close(fig)
    return anim


def animation_html(positions: Any, **kwargs: Any) -> str:
    """The animation of :func:`animate` (``kwargs`` go to it) as offline HTML
    (:func:`rlcourse.plotting.offline_jshtml`), which plays in a static page without a kernel:
    ``IPython.display.HTML(animation_html(positions))``.
    """
    from rlcourse.plotting import offline_jshtml

    return offline_jshtml(animate(positions, **kwargs), dpi=kwargs.get("dpi", 65))


# ----------------------------------------------------------------------
# Validation
# ----------------------------------------------------------------------


def _as_points(value: Any, name: str) -> np.ndarray:
    try:
        a = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a numeric array of (x, y) points; got {value!r}") from None
    if a.ndim == 0 or a.shape[-1] != 2:
        raise ValueError(f"{name} must have shape (..., 2), (x, y) in the last axis; got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} contains NaN or infinite values")
    return a


def _as_trajectories(positions: Any) -> np.ndarray:
    try:
        a = np.asarray(positions, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError("positions must be a numeric array of shape (T, 3, 2) or (W, T, 3, 2)") from None
    if a.ndim == 3:
        a = a[None]
    if a.ndim != 4 or a.shape[2:] != (3, 2) or a.shape[1] == 0:
        raise ValueError(
            f"positions must have shape (T, 3, 2) or (W, T, 3, 2): (base, hip, foot) per frame; "
            f"got {np.shape(positions)}"
        )
    if not np.all(np.isfinite(a)):
        raise ValueError("positions contains NaN or infinite values")
    return a


def _check_pose(theta: Any, name: str) -> tuple[int, int]:
    try:
        t1, t2 = theta
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a pair (theta1, theta2) of integer degrees; got {theta!r}") from None
    out = []
    for t in (t1, t2):
        if isinstance(t, bool) or not isinstance(t, numbers.Integral):
            raise ValueError(
                f"{name} must be a pair of integer degrees (the pose lives on a 1-degree grid); got {theta!r}"
            )
        out.append(int(t) % 360)
    return out[0], out[1]
