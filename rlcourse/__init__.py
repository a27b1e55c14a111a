"""rlcourse: the Python package of a course on reinforcement learning and optimal control.

Submodules
----------
mdp
    :class:`~rlcourse.mdp.TabularMDP`, finite MDPs as plain arrays.
dp
    Dynamic programming: Bellman backup, policy evaluation, value and
    policy iteration.
examples
    Tiny MDPs: ``two_state``, ``russell_norvig_4x3``, ``random_mdp``.
envs
    Gymnasium environments: ``GridWorld``, ``Pendulum`` (and its tabular
    wrapper), ``SimpleWalker``; importing it registers ``rlcourse/GridWorld-v0``,
    ``rlcourse/Pendulum-v0`` and ``rlcourse/SimpleWalker-v0``.
plotting
    Value heat maps with policy arrows, convergence plots, offline animations.
schedules, policies
    Step-size and exploration schedules; epsilon-greedy with random tie-break,
    episode generation, argument checks shared by the learners.
mc, td, control
    Monte Carlo and TD(0) prediction; Q-learning, SARSA and ``run_seeds``
    (many seeds at once, vectorised for tabular environments).
regression, features, linear_q
    Least squares, ridge, lasso by ISTA, LMS; features of (s, a) and
    semi-gradient linear Q-learning.
nn, dqn
    A small multilayer perceptron in numpy and deep Q-networks.
trajopt
    Trajectory optimisation by sampling: single shooting with the sampled
    gradient, the cross-entropy method, MPPI, and finite-horizon LQR as the
    exact reference; the pendulums as simulators ``f(x, u)``.
policy_gradient
    The softmax policy and its exact gradient (policy gradient theorem),
    REINFORCE with and without baseline, one-step actor-critic, and a
    linear-Gaussian policy for continuous actions.
walker_study
    The learner and the convergence study of the simple-walker paper.
grading
    Homework: question bank, in-notebook ``check``, ``rlcourse assign`` and
    ``rlcourse grade``.

``mdp``, ``dp`` and ``examples`` need only numpy and are imported with the
package; the others are imported on first use (``rlcourse.plotting``,
``import rlcourse.envs``, ``from rlcourse.control import q_learning``).
"""

from __future__ import annotations

import importlib
from importlib.metadata import PackageNotFoundError, version

from rlcourse import dp, examples, mdp

try:
    __version__ = version("rlcourse")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0.0.0+unknown"

_LAZY = (
    "control",
    "dqn",
    "envs",
    "features",
    "grading",
    "linear_q",
    "mc",
    "nn",
    "plotting",
    "policies",
    "policy_gradient",
    "regression",
    "schedules",
    "td",
    "trajopt",
    "walker_study",
)

__all__ = ["__version__", "dp", "examples", "mdp", *_LAZY]


def __getattr__(name: str):
    if name in _LAZY:
        return importlib.import_module(f"rlcourse.{name}")
    raise AttributeError(f"module 'rlcourse' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))
