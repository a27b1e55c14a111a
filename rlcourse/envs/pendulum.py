r"""The torque-limited pendulum of the Righetti course, as a Gymnasium environment.

The model is :math:`\ddot\theta = u - g \sin\theta` (unit mass and length,
so ``u`` is an angular acceleration), with :math:`\theta = 0` hanging down
and :math:`\theta = \pi` upright.  The controls (default
:math:`u \in \{-5, 0, 5\}`) are weaker than gravity (:math:`g = 9.81`),
so the pendulum cannot be lifted straight up: it has to swing back and
forth to gain energy first.

Pieces, from the bottom up (all pure functions are vectorised):

==========================================  ====================================================
piece                                       what it is
==========================================  ====================================================
:func:`pendulum_step`                       one step ``dt`` of the dynamics (semi-implicit Euler)
:func:`pendulum_cost`                       the quadratic cost ``g(x, u)`` around upright
:func:`pendulum_energy`                     :math:`\tfrac12\omega^2 + g(1 - \cos\theta)`
:class:`Pendulum`                           the Gymnasium environment (reward = -cost)
:func:`theta_grid`, :func:`omega_grid`      the grids of a tabular discretisation
:func:`nearest_cell`, :func:`cell_state`    continuous state <-> cell index
:func:`discretised_mdp`                     a :class:`~rlcourse.mdp.TabularMDP` built from the model
:class:`TabularPendulum`                    the environment seen through the grid (``Discrete`` obs)
:func:`animate`, :func:`animation_html`     a swing-up as a matplotlib / HTML animation
==========================================  ====================================================

Cell indices are row-major over ``(theta, omega)``:
``index = i_theta * n_omega + i_omega``, so a vector of values over the
cells reshapes to an image with ``values.reshape(n_theta, n_omega)``.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, Literal

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from rlcourse._checks import check_count, check_finite, check_real
from rlcourse.mdp import TabularMDP

__all__ = [
    "CONTROLS",
    "Pendulum",
    "TabularPendulum",
    "animate",
    "animation_html",
    "cell_state",
    "discretised_mdp",
    "nearest_cell",
    "omega_grid",
    "pendulum_cost",
    "pendulum_energy",
    "pendulum_step",
    "theta_grid",
]

TWO_PI = 2.0 * np.pi

#: Default control set of the course's pendulum project, :math:`u \in \{-5, 0, 5\}`.
CONTROLS: tuple[float, ...] = (-5.0, 0.0, 5.0)

# Defaults of the pure functions; the environment copies them into class
# attributes (documented there, with units) that can be changed per instance.
_GRAVITY = 9.81
_DT = 0.1
_SUBSTEPS = 10
_MAX_SPEED = 6.0
_COST_OMEGA = 0.01
_COST_U = 1e-4


# ----------------------------------------------------------------------
# The model: pure, vectorised functions
# ----------------------------------------------------------------------


def pendulum_step(
    theta: Any,
    omega: Any,
    u: Any,
    *,
    gravity: float = _GRAVITY,
    dt: float = _DT,
    substeps: int = _SUBSTEPS,
    max_speed: float = _MAX_SPEED,
) -> tuple[np.ndarray, np.ndarray]:
    r"""One step of length ``dt`` of :math:`\ddot\theta = u - g\sin\theta`.

    The step is split into ``substeps`` sub-steps of :math:`h =
    dt/\text{substeps}`, each a **semi-implicit (symplectic) Euler** step,
    velocity first and then angle with the *new* velocity:

    .. math::

        \omega \leftarrow \operatorname{clip}\big(\omega + h\,(u - g \sin\theta),
        \; -\omega_{\max}, \omega_{\max}\big), \qquad
        \theta \leftarrow \theta + h\,\omega .

    Why this integrator: without control the pendulum conserves its energy
    :math:`E = \tfrac12\omega^2 + g(1 - \cos\theta)`
    (:func:`pendulum_energy`).  Semi-implicit Euler is symplectic, so its
    energy error stays bounded, of order :math:`h`, for all time
    (about 1.5% at the default :math:`h = 0.01`).  Explicit Euler (angle
    updated with the *old* velocity) instead gains energy at every step:
    at :math:`h = 0.01` a small swing gains about 150% of its energy in
    10 s, so an uncontrolled pendulum would slowly "swing itself up",
    which is fatal for a swing-up task.  (The course's own ``pendulum.py``
    uses explicit Euler with the same ``h``.)

    The velocity is clipped to :math:`[-\omega_{\max}, \omega_{\max}]` at
    every sub-step, and the angle is wrapped to :math:`[0, 2\pi)` at the
    end of the step.

    Parameters
    ----------
    theta, omega, u : array_like
        Angle [rad] (0 = hanging down), angular velocity [rad/s] and
        control [rad/s^2]; any shapes that broadcast together (batches of
        states, or of controls).
    gravity : float
        :math:`g` [m/s^2] (with unit length, [1/s^2]).
    dt : float
        Duration of the step [s].
    substeps : int
        Number of Euler sub-steps per step.
    max_speed : float
        :math:`\omega_{\max}` [rad/s].

    Returns
    -------
    theta, omega : ndarray
        The state after ``dt``, with the broadcast shape of the inputs.

    Examples
    --------
    >>> th, om = pendulum_step(0.0, 0.0, 5.0)   # push from hanging down
    >>> round(float(th), 4), round(float(om), 4)
    (0.0273, 0.4919)
    >>> th, om = pendulum_step([0.0, np.pi], [0.0, 0.0], 0.0)   # two equilibria
    >>> np.round(th, 6).tolist(), bool(np.all(np.abs(om) < 1e-12))
    ([0.0, 3.141593], True)
    """
    theta, omega, u = _broadcast_state(theta, omega, u)
    gravity = check_real(gravity, "gravity", 0)
    dt = check_real(dt, "dt", 0, low_open=True)
    substeps = check_count(substeps, "substeps")
    max_speed = check_real(max_speed, "max_speed", 0, low_open=True)
    h = dt / substeps
    for _ in range(substeps):
        omega = np.clip(omega + h * (u - gravity * np.sin(theta)), -max_speed, max_speed)
        theta = theta + h * omega
    return _wrap(theta), omega


def _step_scalar(
    theta: float, omega: float, u: float, gravity: float, h: float, substeps: int, max_speed: float
) -> tuple[float, float]:
    """:func:`pendulum_step` for one validated state, on Python floats: the same operations in the same order.

    ``min(max(x, lo), hi)`` is ``np.clip`` for finite ``x``; the sine and the
    wrap are numpy's own, so the result is the same to the bit.
    """
    sin, mod = np.sin, np.mod
    for _ in range(substeps):
        omega = min(max(omega + h * (u - gravity * float(sin(theta))), -max_speed), max_speed)
        theta = theta + h * omega
    theta = float(mod(theta, TWO_PI))
    return (0.0 if theta >= TWO_PI else theta), omega


def pendulum_cost(
    theta: Any, omega: Any, u: Any, *, cost_omega: float = _COST_OMEGA, cost_u: float = _COST_U
) -> np.ndarray:
    r"""The cost :math:`g(x, u) = (\theta - \pi)^2 + c_\omega \omega^2 + c_u u^2`.

    Quadratic around the upright position :math:`(\theta, \omega) = (\pi,
    0)`.  For :math:`\theta \in [0, 2\pi)`, :math:`|\theta - \pi|` is the
    angular distance to upright, so the cost is continuous across the wrap
    at :math:`\theta = 0 \equiv 2\pi` (both sides cost :math:`\pi^2`).
    The default weights :math:`c_\omega = 0.01`, :math:`c_u = 10^{-4}` are
    those of the course's pendulum project (Righetti, ROB-GY 6323): the
    angle dominates, velocity and control matter a little.

    Examples
    --------
    >>> float(pendulum_cost(np.pi, 0.0, 0.0)), round(float(pendulum_cost(0.0, 0.0, 5.0)), 6)
    (0.0, 9.872104)
    """
    theta, omega, u = _broadcast_state(theta, omega, u)
    return (theta - np.pi) ** 2 + cost_omega * omega**2 + cost_u * u**2


def _cost_scalar(theta: float, omega: float, u: float, cost_omega: float, cost_u: float) -> float:
    """:func:`pendulum_cost` of one state on Python floats, to the bit.

    The squares are taken as ``pendulum_cost`` takes them of one state:
    ``theta - pi`` is a numpy scalar there (its ``** 2`` is libm's pow),
    ``omega`` and ``u`` are 0-d arrays (numpy's power loop); ``x * x`` and
    the two pows can differ in the last bit.
    """
    return (
        float(np.float64(theta - np.pi) ** 2)
        + cost_omega * float(np.power(omega, 2.0))
        + cost_u * float(np.power(u, 2.0))
    )


def pendulum_energy(theta: Any, omega: Any, *, gravity: float = _GRAVITY) -> np.ndarray:
    r"""Mechanical energy per unit mass and squared length, :math:`\tfrac12\omega^2 + g(1 - \cos\theta)`.

    Zero hanging still, :math:`2g = 19.62` upright at rest.  It is conserved
    by the uncontrolled dynamics; a swing-up has to raise it from 0 to
    :math:`2g` with controls weaker than gravity.

    Examples
    --------
    >>> round(float(pendulum_energy(np.pi, 0.0)), 2)
    19.62
    """
    theta, omega, _ = _broadcast_state(theta, omega, 0.0)
    return 0.5 * omega**2 + gravity * (1.0 - np.cos(theta))


def _wrap(theta: np.ndarray) -> np.ndarray:
    """Wrap to [0, 2 pi); ``np.mod`` can round a tiny negative angle up to 2 pi itself."""
    theta = np.mod(theta, TWO_PI)
    return np.where(theta >= TWO_PI, 0.0, theta)


# ----------------------------------------------------------------------
# The environment
# ----------------------------------------------------------------------


class Pendulum(gym.Env):
    r"""Swing a torque-limited pendulum up from hanging down and balance it.

    ## Description
    A rigid pendulum of unit mass and length turns about a fixed pivot
    under gravity, :math:`\ddot\theta = u - g\sin\theta`.  The angle
    :math:`\theta` is measured from the hanging position: :math:`\theta =
    0` hangs down, :math:`\theta = \pi` points straight up.  This matches
    the Righetti lecture, whose Q-table has columns :math:`x = 0, 0.1,
    \dots, 6.2`: the angle lives in :math:`[0, 2\pi)` (6.2 is the last
    multiple of 0.1 below :math:`2\pi`), and the course's pendulum project
    starts at :math:`x = [0, 0]` and asks for the inverted position
    :math:`\theta = \pi`.  The controls are weaker than gravity, so the
    pendulum must swing back and forth a few times to get up.

    Each step lasts ``dt = 0.1`` s and is integrated by
    :func:`pendulum_step` in 10 semi-implicit Euler sub-steps; the angular
    velocity is clipped to :math:`[-6, 6]` rad/s and the angle wrapped to
    :math:`[0, 2\pi)`.

    ## Action Space
    ``Discrete(n)``: the index of a control in :attr:`controls`
    (default ``(-5.0, 0.0, 5.0)``):

    - 0: :math:`u = -5` (accelerate towards decreasing :math:`\theta`)
    - 1: :math:`u = 0`
    - 2: :math:`u = +5`

    ## Observation Space
    ``Box([0, -6], [2 pi, 6], (2,), float64)``: the state
    ``(theta, omega)``, angle in :math:`[0, 2\pi)` and angular velocity
    in :math:`[-6, 6]`.  :class:`TabularPendulum` turns it into the index
    of a grid cell.

    ## Starting State
    Hanging still, ``(theta, omega) = (0, 0)``.  With
    ``reset(options={"noise": s})`` the angle and velocity are drawn
    uniformly from :math:`[-s, s]` around it (angle wrapped); with
    ``reset(options={"state": (theta, omega)})`` the episode starts there.

    ## Reward
    The course minimises a cost, Gymnasium maximises a reward, so the
    environment speaks Gymnasium's language: **reward = -cost**, with the
    cost of the state the action is taken in,
    :math:`g(x_n, u_n) = (\theta_n - \pi)^2 + 0.01\,\omega_n^2 +
    10^{-4} u_n^2` (:func:`pendulum_cost`).  The cost itself is also in
    ``info["cost"]``.  The return of an episode is
    :math:`-\sum_n g(x_n, u_n)`; its best value is 0 (upright and still
    from the start), hanging still costs :math:`\pi^2 \approx 9.87` per step.

    ## Episode End
    - Termination: never (there is no terminal state).
    - Truncation: ``gymnasium.make("rlcourse/Pendulum-v0")`` adds a time
      limit of 100 steps (10 s), the episode length of the course.

    ## Information
    ``reset`` returns ``{}``; ``step`` returns ``{"u": u, "cost": g(x, u)}``.

    ## Arguments
    ```python
    import gymnasium as gym
    import rlcourse.envs  # registers the environment
    gym.make("rlcourse/Pendulum-v0", controls=(-5.0, 0.0, 5.0), render_mode=None)
    ```

    - ``controls``: the control values the actions select.
    - ``render_mode``: ``"rgb_array"`` (a numpy image) or ``None``.

    The physical constants are class attributes and can be changed on an
    instance, e.g. ``env.unwrapped.dt = 0.05`` (as for Gymnasium's
    Acrobot); :func:`discretised_mdp` with ``pendulum=env.unwrapped`` uses
    the same values.

    Examples
    --------
    >>> env = Pendulum()
    >>> obs, info = env.reset(seed=0)
    >>> obs.tolist()
    [0.0, 0.0]
    >>> obs, reward, terminated, truncated, info = env.step(2)   # u = +5
    >>> np.round(obs, 4).tolist(), round(reward, 4), info["u"], terminated
    ([0.0273, 0.4919], -9.8721, 5.0, False)
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    #: Gravitational acceleration :math:`g` [m/s^2]; with unit length the
    #: equation reads :math:`\ddot\theta = u - g\sin\theta` [rad/s^2].
    gravity: float = _GRAVITY
    #: Duration of one environment step [s].
    dt: float = _DT
    #: Semi-implicit Euler sub-steps per environment step (sub-step 0.01 s).
    substeps: int = _SUBSTEPS
    #: Bound on the angular velocity, :math:`|\omega| \le 6` [rad/s].
    max_speed: float = _MAX_SPEED
    #: Weight :math:`c_\omega` of :math:`\omega^2` in the cost [s^2], so that
    #: :math:`c_\omega \omega^2` is in [rad^2] like :math:`(\theta - \pi)^2`.
    cost_omega: float = _COST_OMEGA
    #: Weight :math:`c_u` of :math:`u^2` in the cost [s^4] (``u`` is in [rad/s^2]).
    cost_u: float = _COST_U
    #: Side of ``rgb_array`` renders [pixels].
    screen_size: int = 200

    def __init__(self, controls: Sequence[float] = CONTROLS, render_mode: str | None = None) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']} or None; got {render_mode!r}")
        self.controls: tuple[float, ...] = _check_controls(controls)
        self.render_mode = render_mode
        self.action_space = spaces.Discrete(len(self.controls))
        self.observation_space = spaces.Box(
            low=np.array([0.0, -self.max_speed]),
            high=np.array([TWO_PI, self.max_speed]),
            dtype=np.float64,
        )
        self.state: np.ndarray | None = None
        self._last_u: float | None = None
        self._constants_key: tuple | None = None  # the constants last validated by _constants()

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        options = {} if options is None else dict(options)
        unknown = set(options) - {"state", "noise"}
        if unknown:
            raise ValueError(f"unknown reset option(s) {sorted(unknown)}; use 'state' or 'noise'")
        if "state" in options and "noise" in options:
            raise ValueError("pass either options['state'] or options['noise'], not both")
        if "state" in options:
            theta, omega = _check_state(options["state"], "options['state']")
            if abs(omega) > self.max_speed:
                raise ValueError(f"options['state'] has omega = {omega}, outside [-{self.max_speed}, {self.max_speed}]")
            theta = float(_wrap(np.float64(theta)))
        else:
            noise = check_real(options.get("noise", 0.0), "options['noise']", 0)
            if noise > self.max_speed:
                raise ValueError(f"options['noise'] must be at most max_speed = {self.max_speed}; got {noise}")
            theta, omega = 0.0, 0.0
            if noise > 0:
                theta, omega = self.np_random.uniform(-noise, noise, size=2)
                theta = float(_wrap(np.float64(theta)))
        self.state = np.array([theta, omega], dtype=np.float64)
        self._last_u = None
        return self.state.copy(), {}

    def step(self, action: int):
        if self.state is None:
            raise RuntimeError("call reset() before step()")
        # a plain int checked first: gymnasium's Discrete.contains builds np.iinfo at every call
        if not (type(action) is int and 0 <= action < self.action_space.n) and not self.action_space.contains(action):
            raise ValueError(
                f"action must be an integer in 0..{self.action_space.n - 1} "
                f"(an index into controls {self.controls}); got {action!r}"
            )
        u = self.controls[int(action)]
        gravity, h, substeps, max_speed, cost_omega, cost_u = self._constants()
        theta, omega = float(self.state[0]), float(self.state[1])
        # pendulum_cost and pendulum_step on Python floats: the same bits in a tenth of the time
        # (those functions validate and broadcast arrays at every call).
        cost = _cost_scalar(theta, omega, u, cost_omega, cost_u)
        theta, omega = _step_scalar(theta, omega, u, gravity, h, substeps, max_speed)
        self.state = np.array([theta, omega], dtype=np.float64)
        self._last_u = u
        # Reward = -cost; truncated=False: the time limit is added by gymnasium.make.
        return self.state.copy(), -cost, False, False, {"u": u, "cost": cost}

    def _constants(self) -> tuple[float, float, int, float, float, float]:
        """``(gravity, h, substeps, max_speed, cost_omega, cost_u)``, validated again only when one has changed."""
        key = (self.gravity, self.dt, self.substeps, self.max_speed, self.cost_omega, self.cost_u)
        if key != self._constants_key:
            gravity = check_real(self.gravity, "gravity", 0)
            dt = check_real(self.dt, "dt", 0, low_open=True)
            substeps = check_count(self.substeps, "substeps")
            max_speed = check_real(self.max_speed, "max_speed", 0, low_open=True)
            cost_omega = check_real(self.cost_omega, "cost_omega", 0)
            cost_u = check_real(self.cost_u, "cost_u", 0)
            self._constants_value = (gravity, dt / substeps, substeps, max_speed, cost_omega, cost_u)
            self._constants_key = key
        return self._constants_value

    def to_mdp(
        self,
        n_theta: int = 50,
        n_omega: int = 50,
        gamma: float = 0.99,
        *,
        method: Literal["barycentric", "nearest"] = "barycentric",
        sparse: bool = True,
    ) -> TabularMDP:
        """:func:`discretised_mdp` with this pendulum's controls and constants."""
        return discretised_mdp(n_theta, n_omega, self.controls, gamma, method=method, pendulum=self, sparse=sparse)

    # ------------------------------------------------------------------
    # Rendering
    # ------------------------------------------------------------------

    def render(self) -> np.ndarray | None:
        if self.render_mode is None:
            gym.logger.warn(
                "You are calling render method without specifying any render mode, "
                'e.g. Pendulum(render_mode="rgb_array") or gym.make("rlcourse/Pendulum-v0", render_mode="rgb_array")'
            )
            return None
        return _draw(self.state if self.state is not None else np.zeros(2), self._last_u, self.screen_size)


def _draw(state: np.ndarray, u: float | None, size: int) -> np.ndarray:
    """An RGB image of the pendulum, drawn with numpy (no extra dependency)."""
    theta = float(state[0])
    image = np.full((size, size, 3), 255, dtype=np.uint8)
    yy, xx = np.mgrid[0:size, 0:size] + 0.5
    c = size / 2
    scale = 0.38 * size
    # image coordinates: x to the right, y downwards; theta = 0 hangs down.
    bob = np.array([c + scale * np.sin(theta), c + scale * np.cos(theta)])
    # the circle the bob moves on, and a marker at the top (the goal)
    r = np.hypot(xx - c, yy - c)
    image[np.abs(r - scale) < 0.6] = (210, 210, 210)
    image[np.hypot(xx - c, yy - (c - scale)) < 0.04 * size] = (95, 175, 95)
    # the rod: pixels within a small distance of the segment pivot-bob
    px, py = xx - c, yy - c
    dx, dy = bob[0] - c, bob[1] - c
    t = np.clip((px * dx + py * dy) / (dx * dx + dy * dy), 0.0, 1.0)
    dist = np.hypot(px - t * dx, py - t * dy)
    image[dist < 0.02 * size] = (60, 60, 60)
    image[np.hypot(xx - bob[0], yy - bob[1]) < 0.06 * size] = (40, 90, 200)
    image[np.hypot(xx - c, yy - c) < 0.025 * size] = (0, 0, 0)
    if u:  # a bar at the bottom: left for u < 0, right for u > 0
        y0 = int(0.92 * size)
        length = int(0.3 * size)
        x0, x1 = (int(c) - length, int(c)) if u < 0 else (int(c), int(c) + length)
        image[y0 : y0 + max(2, size // 50), x0:x1] = (205, 85, 85)
    return image


# ----------------------------------------------------------------------
# Discretisation
# ----------------------------------------------------------------------


def theta_grid(n_theta: int) -> np.ndarray:
    r"""``n_theta`` equally spaced angles on :math:`[0, 2\pi)`, starting at 0.

    :math:`2\pi` itself is left out: it is the same angle as 0 (the course's
    project grid, ``np.linspace(0, 2 pi, 50, endpoint=False)``).

    Examples
    --------
    >>> np.round(theta_grid(4), 4).tolist()
    [0.0, 1.5708, 3.1416, 4.7124]
    """
    n_theta = check_count(n_theta, "n_theta", minimum=3)
    return np.linspace(0.0, TWO_PI, n_theta, endpoint=False)


def omega_grid(n_omega: int, max_speed: float = _MAX_SPEED) -> np.ndarray:
    r"""``n_omega`` equally spaced velocities on :math:`[-\omega_{\max}, \omega_{\max}]`, both ends included.

    Examples
    --------
    >>> omega_grid(5).tolist()
    [-6.0, -3.0, 0.0, 3.0, 6.0]
    """
    n_omega = check_count(n_omega, "n_omega", minimum=2)
    max_speed = check_real(max_speed, "max_speed", 0, low_open=True)
    return np.linspace(-max_speed, max_speed, n_omega)


def nearest_cell(theta: Any, omega: Any, n_theta: int, n_omega: int, max_speed: float = _MAX_SPEED) -> np.ndarray:
    r"""Index of the grid cell nearest to ``(theta, omega)``: ``i_theta * n_omega + i_omega``.

    The angle is periodic: an angle just below :math:`2\pi` is nearest to
    the cell at 0, not to the last cell.  Velocities beyond the grid go to
    the first or last velocity cell.

    Parameters
    ----------
    theta, omega : array_like
        States (any shapes that broadcast).
    n_theta, n_omega : int
        Grid sizes (:func:`theta_grid`, :func:`omega_grid`).
    max_speed : float
        Half-width of the velocity grid.

    Returns
    -------
    ndarray of int
        Cell indices in ``0 .. n_theta * n_omega - 1``.

    Examples
    --------
    >>> nearest_cell(0.23471, 0.0, 50, 50).tolist()   # theta cell 2, omega cell 24 or 25
    124
    >>> nearest_cell(6.27, -6.0, 50, 50).tolist()      # wraps to theta cell 0
    0
    """
    theta, omega, _ = _broadcast_state(theta, omega, 0.0)
    n_theta = check_count(n_theta, "n_theta", minimum=3)
    omegas = omega_grid(n_omega, max_speed)
    d_theta = TWO_PI / n_theta
    d_omega = omegas[1] - omegas[0]
    i = np.rint(np.mod(theta, TWO_PI) / d_theta).astype(np.int64) % n_theta
    j = np.clip(np.rint((omega + max_speed) / d_omega), 0, n_omega - 1).astype(np.int64)
    return i * n_omega + j


def cell_state(index: Any, n_theta: int, n_omega: int, max_speed: float = _MAX_SPEED) -> tuple[np.ndarray, np.ndarray]:
    """The ``(theta, omega)`` at the centre of cell(s) ``index``; the inverse of :func:`nearest_cell`.

    Examples
    --------
    >>> th, om = cell_state(124, 50, 50)
    >>> round(float(th), 4), round(float(om), 4)
    (0.2513, -0.1224)
    """
    thetas = theta_grid(n_theta)
    omegas = omega_grid(n_omega, max_speed)
    index = np.asarray(index)
    if not np.issubdtype(index.dtype, np.integer) or np.any(index < 0) or np.any(index >= n_theta * n_omega):
        raise ValueError(f"index must hold integers in 0..{n_theta * n_omega - 1}; got {index!r}")
    return thetas[index // n_omega], omegas[index % n_omega]


def discretised_mdp(
    n_theta: int = 50,
    n_omega: int = 50,
    controls: Sequence[float] | None = None,
    gamma: float = 0.99,
    *,
    method: Literal["barycentric", "nearest"] = "barycentric",
    pendulum: Pendulum | None = None,
    sparse: bool = True,
) -> TabularMDP:
    r"""A finite MDP that approximates the pendulum on a grid of cells.

    States are the cells of the grid ``theta_grid(n_theta) x
    omega_grid(n_omega)`` (index ``i_theta * n_omega + i_omega``), actions
    the controls.  From the centre :math:`x_s` of every cell and for every
    control the model gives the true next state :math:`x' =
    f(x_s, u)` (:func:`pendulum_step`), which in general lies between grid
    points.  Two ways to turn it into transition probabilities:

    ``"barycentric"`` (default)
        Split :math:`x'` among the four cells around it with bilinear
        (barycentric) weights, e.g. a next angle 30% of the way from grid
        angle ``i`` to ``i + 1`` gives probability 0.7 and 0.3 (times the
        same split in velocity).  The *expected* next grid state is then
        exactly :math:`x'` (the angle modulo :math:`2\pi`), so slow motions
        that stay within one cell for a step are not lost.  This is the
        interpolation of Munos & Moore's variable-resolution dynamic
        programming.
    ``"nearest"``
        Move deterministically to the cell nearest to :math:`x'`
        (:func:`nearest_cell`), which is what a tabular learner sees
        through :class:`TabularPendulum`.  Coarse: from a cell whose
        motion is smaller than half a cell the model stays put.

    The reward is ``R[s, a] = -pendulum_cost(x_s, u_a)``, so the values of
    :func:`rlcourse.dp.value_iteration` are the negatives of the lecture's
    costs-to-go, :math:`J = -v` (see :meth:`TabularMDP.from_costs
    <rlcourse.mdp.TabularMDP.from_costs>`), and ``gamma`` is the lecture's
    discount :math:`\alpha` (0.99 in the course's project).

    Everything is built with array operations.  Every row ``P[s, a]`` has
    at most four nonzeros, so by default ``P`` is stored sparse, as a
    ``(S * A, S)`` CSR matrix whose row ``s * A + a`` is ``P[s, a, :]``
    (see :class:`~rlcourse.mdp.TabularMDP`; every solver of
    :mod:`rlcourse.dp` accepts it): for the course's 50 x 50 grid with 3
    controls it takes about 0.5 MB and builds in milliseconds, and value
    iteration is two orders of magnitude faster than on the dense form.
    ``sparse=False`` gives the dense ``P[s, a, s']`` array, convenient to
    index but ``8 S^2 A`` bytes (150 MB for that grid); dense grids whose
    ``P`` would exceed 2 GiB are refused.  ``mdp.to_dense()`` converts.

    Parameters
    ----------
    n_theta, n_omega : int
        Grid sizes (at least 3 and 2).
    controls : sequence of float, optional
        Control values (the actions); default the pendulum's controls,
        ``(-5.0, 0.0, 5.0)``.
    gamma : float
        Discount factor in ``[0, 1]``.
    method : {"barycentric", "nearest"}
        How the continuous next state is mapped to cells (see above).
    pendulum : Pendulum, optional
        Take the physical constants, cost weights and (if ``controls`` is
        not given) controls from this environment instead of the defaults.
    sparse : bool
        Store ``P`` as a sparse ``(S * A, S)`` matrix (row ``s * A + a``,
        the default) or as a dense ``(S, A, S)`` array.

    Returns
    -------
    TabularMDP
        With ``state_labels`` the ``(theta, omega)`` cell centres (rounded
        to 6 digits) and ``action_labels`` the controls.

    Examples
    --------
    >>> mdp = discretised_mdp(20, 15, gamma=0.9)
    >>> mdp
    TabularMDP(n_states=300, n_actions=3, gamma=0.9, n_terminal=0)
    >>> mdp.is_sparse, mdp.P.shape, mdp.action_labels, mdp.state_labels[0]
    (True, (900, 300), (-5.0, 0.0, 5.0), (0.0, -6.0))
    >>> s = int(nearest_cell(np.pi, 0.0, 20, 15))   # upright and still, u = 0:
    >>> P = mdp.to_dense().P                          # costs nothing and stays put
    >>> float(mdp.R[s, 1]), round(float(P[s, 1, s]), 12)
    (0.0, 1.0)
    """
    env = pendulum if pendulum is not None else Pendulum  # the class holds the default constants
    if controls is None:
        controls = pendulum.controls if pendulum is not None else CONTROLS
    controls = _check_controls(controls)
    if method not in ("barycentric", "nearest"):
        raise ValueError(f"method must be 'barycentric' or 'nearest'; got {method!r}")
    thetas = theta_grid(n_theta)
    omegas = omega_grid(n_omega, env.max_speed)
    S, A = n_theta * n_omega, len(controls)
    if not isinstance(sparse, bool):
        raise ValueError(f"sparse must be True or False; got {sparse!r}")
    if not sparse and 8 * S * S * A > 2**31:
        raise ValueError(
            f"a {n_theta} x {n_omega} grid with {A} controls needs a dense P of "
            f"{8 * S * S * A / 2**30:.1f} GiB; use sparse=True or a coarser grid"
        )
    theta_s = np.repeat(thetas, n_omega)  # centre of cell s
    omega_s = np.tile(omegas, n_theta)
    rows, cols, probs = [], [], []  # triplets (s * A + a, s', p)
    R = np.empty((S, A))
    d_theta = TWO_PI / n_theta
    d_omega = omegas[1] - omegas[0]
    for a, u in enumerate(controls):
        R[:, a] = -pendulum_cost(theta_s, omega_s, u, cost_omega=env.cost_omega, cost_u=env.cost_u)
        theta_n, omega_n = pendulum_step(
            theta_s, omega_s, u, gravity=env.gravity, dt=env.dt, substeps=env.substeps, max_speed=env.max_speed
        )
        pair = np.arange(S) * A + a
        if method == "nearest":
            rows.append(pair)
            cols.append(nearest_cell(theta_n, omega_n, n_theta, n_omega, env.max_speed))
            probs.append(np.ones(S))
            continue
        # bilinear weights; the angle is periodic, the velocity lies in the grid's range
        ft = theta_n / d_theta
        i0 = np.floor(ft).astype(np.int64)
        wt = ft - i0
        i0 %= n_theta
        i1 = (i0 + 1) % n_theta
        fw = (omega_n + env.max_speed) / d_omega
        j0 = np.clip(np.floor(fw).astype(np.int64), 0, n_omega - 2)
        ww = np.clip(fw - j0, 0.0, 1.0)
        j1 = j0 + 1
        for i, pi in ((i0, 1.0 - wt), (i1, wt)):
            for j, pj in ((j0, 1.0 - ww), (j1, ww)):
                rows.append(pair)
                cols.append(i * n_omega + j)
                probs.append(pi * pj)
    rows, cols, probs = np.concatenate(rows), np.concatenate(cols), np.concatenate(probs)
    if sparse:
        import scipy.sparse

        P = scipy.sparse.csr_array((probs, (rows, cols)), shape=(S * A, S))  # duplicates are summed
    else:
        P = np.zeros((S * A, S))
        np.add.at(P, (rows, cols), probs)
        P = P.reshape(S, A, S)
    labels = [(round(float(t), 6), round(float(w), 6)) for t, w in zip(theta_s, omega_s)]
    return TabularMDP(P, R, gamma, state_labels=labels, action_labels=controls)


class TabularPendulum(gym.ObservationWrapper):
    r"""The pendulum seen through a grid: observations are cell indices.

    Wraps a :class:`Pendulum` (or ``gymnasium.make("rlcourse/Pendulum-v0")``,
    time limit and all) and replaces each observation ``(theta, omega)``
    by :func:`nearest_cell`, so tabular learners can run on it: the
    observation space is ``Discrete(n_theta * n_omega)``.  The dynamics,
    rewards and episode ends are those of the wrapped environment; the
    true continuous state stays available as ``env.unwrapped.state``.

    This is the tabular problem of the course's Q-learning project
    (50 x 50 cells by default).  Note that the process seen through the
    grid is *not* exactly Markov: two states in the same cell can move to
    different cells.  :func:`discretised_mdp` is a model of it.

    Examples
    --------
    >>> env = TabularPendulum(Pendulum(), n_theta=50, n_omega=50)
    >>> obs, info = env.reset(seed=0)
    >>> env.observation_space, obs        # hanging still: theta cell 0, omega cell 24
    (Discrete(2500), 24)
    >>> obs, reward, *_ = env.step(2)
    >>> obs, env.unwrapped.state.round(4).tolist()
    (27, [0.0273, 0.4919])
    """

    def __init__(self, env: gym.Env, n_theta: int = 50, n_omega: int = 50) -> None:
        super().__init__(env)
        if not isinstance(env.unwrapped, Pendulum):
            raise TypeError(f"TabularPendulum wraps a Pendulum environment; got {type(env.unwrapped).__name__}")
        self.n_theta = check_count(n_theta, "n_theta", minimum=3)
        self.n_omega = check_count(n_omega, "n_omega", minimum=2)
        self.observation_space = spaces.Discrete(self.n_theta * self.n_omega)
        self._spacing_key: float | None = None  # the max_speed the cell spacings were computed for

    def observation(self, observation: np.ndarray) -> int:
        # nearest_cell's arithmetic on floats (the same cell, a fifth of the time); the grid's
        # spacings are recomputed only if the pendulum's max_speed changes.
        max_speed = self.env.unwrapped.max_speed
        if max_speed != self._spacing_key:
            omegas = omega_grid(self.n_omega, max_speed)
            self._spacing = (TWO_PI / self.n_theta, float(omegas[1] - omegas[0]), float(max_speed))
            self._spacing_key = max_speed
        d_theta, d_omega, max_speed = self._spacing
        theta, omega = float(observation[0]), float(observation[1])
        i = int(np.rint(float(np.mod(theta, TWO_PI)) / d_theta)) % self.n_theta
        j = min(max(int(np.rint((omega + max_speed) / d_omega)), 0), self.n_omega - 1)
        return i * self.n_omega + j


# ----------------------------------------------------------------------
# Animation
# ----------------------------------------------------------------------


def animate(
    states: Any,
    *,
    dt: float = _DT,
    controls: Sequence[float] | None = None,
    figsize: float = 2.6,
    dpi: int = 60,
):
    r"""A matplotlib animation of a pendulum trajectory.

    Parameters
    ----------
    states : array_like, shape (T, 2)
        The ``(theta, omega)`` of each frame, e.g. the observations of an
        episode (including the one returned by ``reset``).
    dt : float
        Time between frames [s]; the animation plays in real time.
    controls : sequence of float, optional
        The control applied in each frame (length ``T`` or ``T - 1``),
        shown as text.
    figsize : float
        Side of the square figure [inches].
    dpi : int
        Resolution of the figure (the HTML of :func:`animation_html` grows
        with ``(figsize * dpi)^2`` per frame).

    Returns
    -------
    matplotlib.animation.FuncAnimation
        Its figure is closed (not shown as a still image in a notebook);
        call ``.to_jshtml()``, or use :func:`animation_html`.
    """
    import matplotlib.pyplot as plt
    from matplotlib.animation import FuncAnimation

    states = _as_states(states)
    dt = check_real(dt, "dt", 0, low_open=True)
    if controls is not None:
        controls = np.asarray(controls, dtype=float)
        if controls.ndim != 1 or len(controls) not in (len(states), len(states) - 1):
            raise ValueError(
                f"controls must have length {len(states)} or {len(states) - 1}; got shape {controls.shape}"
            )
    fig, ax = plt.subplots(figsize=(figsize, figsize), dpi=dpi)
    ax.set_xlim(-1.25, 1.25)
    ax.set_ylim(-1.25, 1.25)
    ax.set_aspect("equal")
    ax.axis("off")
    circle = np.linspace(0, TWO_PI, 200)
    ax.plot(np.cos(circle), np.sin(circle), color="0.85", lw=1)
    ax.plot([0], [1], "o", color="tab:green", ms=6)  # the goal, upright
    (rod,) = ax.plot([], [], "-", color="0.25", lw=3)
    (bob,) = ax.plot([], [], "o", color="tab:blue", ms=12)
    ax.plot([0], [0], "ko", ms=4)
    label = ax.text(-1.2, -1.2, "", fontsize=9, family="monospace")
    fig.tight_layout()

    def draw(k: int):
        theta = states[k, 0]
        x, y = np.sin(theta), -np.cos(theta)
        rod.set_data([0.0, x], [0.0, y])
        bob.set_data([x], [y])
        text = f"t = {k * dt:4.1f} s"
        if controls is not None and k < len(controls):
            text += f"   u = {controls[k]:+.1f}"
        label.set_text(text)
        return rod, bob, label

    anim = FuncAnimation(fig, draw, frames=len(states), interval=1000 * dt, blit=True)
    plt.close(fig)
    return anim


def animation_html(
    states: Any, *, dt: float = _DT, controls: Sequence[float] | None = None, figsize: float = 2.6, dpi: int = 60
) -> str:
    """The animation of :func:`animate` as offline HTML (:func:`rlcourse.plotting.offline_jshtml`), which plays
    in a static page without a kernel: ``IPython.display.HTML(animation_html(states))``.

    Parameters
    ----------
    states, dt, controls, figsize, dpi
        As for :func:`animate`.
    """
    from rlcourse.plotting import offline_jshtml

    return offline_jshtml(animate(states, dt=dt, controls=controls, figsize=figsize, dpi=dpi), dpi=dpi)


# ----------------------------------------------------------------------
# Validation
# ----------------------------------------------------------------------


def _broadcast_state(theta: Any, omega: Any, u: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    arrays = [check_finite(theta, "theta"), check_finite(omega, "omega"), check_finite(u, "u")]
    try:
        return tuple(np.broadcast_arrays(*arrays))
    except ValueError:
        raise ValueError(
            "theta, omega and u must have shapes that broadcast together; got "
            f"{arrays[0].shape}, {arrays[1].shape} and {arrays[2].shape}"
        ) from None


def _check_state(state: Any, name: str) -> tuple[float, float]:
    try:
        a = np.asarray(state, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a pair (theta, omega) of numbers; got {state!r}") from None
    if a.shape != (2,):
        raise ValueError(f"{name} must be a pair (theta, omega), shape (2,); got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} contains NaN or infinite values: {a.tolist()}")
    return float(a[0]), float(a[1])


def _as_states(states: Any) -> np.ndarray:
    try:
        a = np.asarray(states, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError("states must be a numeric array of shape (T, 2)") from None
    if a.ndim != 2 or a.shape[1] != 2 or a.shape[0] == 0:
        raise ValueError(f"states must have shape (T, 2), one (theta, omega) per frame; got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError("states contains NaN or infinite values")
    return a


def _check_controls(controls: Any) -> tuple[float, ...]:
    try:
        a = np.asarray(controls, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"controls must be a sequence of numbers; got {controls!r}") from None
    if a.ndim != 1 or a.size == 0:
        raise ValueError(f"controls must be a non-empty 1-D sequence of numbers; got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"controls must be finite; got {a.tolist()}")
    if len(set(a.tolist())) != a.size:
        raise ValueError(f"controls must be distinct; got {a.tolist()}")
    return tuple(float(x) for x in a)
