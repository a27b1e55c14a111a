"""rlcourse: the Python package of a course on reinforcement learning and optimal control.

Read it next to the book: each chapter runs a few functions of one or two modules, and each
algorithm is one plain function that reads like the lecture (the faster twins some of them
have are private, and tested to give the same answer; see CONTRIBUTING.md).

Reading map: chapter, then the module and the functions to open
----------------------------------------------------------------
MDPs and dynamic programming
    :mod:`~rlcourse.mdp` (``TabularMDP``), :mod:`~rlcourse.dp` (``bellman_backup``,
    ``value_iteration``, ``policy_evaluation_iterative``, ``policy_evaluation_exact``,
    ``policy_iteration``), :mod:`~rlcourse.policies` (``greedy_policy``, ``policy_chain``,
    ``proper_policy``).  :mod:`~rlcourse.dp_large` is what ``dp`` hands large sparse MDPs over
    to: the same numbers, faster; no chapter needs it.
Monte Carlo; temporal-difference learning
    :mod:`~rlcourse.mc` (``mc_prediction``, ``mc_policy_evaluation``), :mod:`~rlcourse.td`
    (``td_update``, ``td0_policy_evaluation``), :mod:`~rlcourse.runs` (``start_run``, the
    seeding rule of every learner).
Q-learning; SARSA and Q-learning
    :mod:`~rlcourse.control` (``q_learning``, ``sarsa``; ``run_seeds`` for many seeds),
    :mod:`~rlcourse.policies` (``epsilon_greedy``), :mod:`~rlcourse.schedules`.
Linear regression; feature-based Q-learning
    :mod:`~rlcourse.regression` (``least_squares``, ``ridge``, ``lasso_ista``, ``lms``),
    :mod:`~rlcourse.features`, :mod:`~rlcourse.linear_q` (``linear_q_learning``).
Swinging up a pendulum
    :mod:`rlcourse.envs.pendulum` (``pendulum_step``, ``Pendulum``, ``discretised_mdp``).
Neural networks; deep Q-networks
    :mod:`~rlcourse.nn` (``forward``, ``backward``, ``fit``), :mod:`~rlcourse.dqn`
    (``td_targets``, ``ReplayMemory``, ``dqn``).
Learning to walk
    :mod:`rlcourse.envs.walker` (``SimpleWalker``), :mod:`~rlcourse.walker_study`
    (``learn_walker``, ``convergence_study``).
Trajectory optimisation; policy gradient
    :mod:`~rlcourse.trajopt` (``rollout``, ``sampled_gradient``, ``cem``, ``mppi``, ``lqr``),
    :mod:`~rlcourse.policy_gradient` (``softmax_policy``, ``exact_policy_gradient``,
    ``reinforce``, ``actor_critic``).

The rest: :mod:`~rlcourse.examples` (``two_state``, ``russell_norvig_4x3``, ``random_mdp``,
``grid_world``), :mod:`~rlcourse.envs` (importing it registers ``rlcourse/GridWorld-v0``,
``rlcourse/Pendulum-v0`` and ``rlcourse/SimpleWalker-v0``), :mod:`~rlcourse.plotting`, and
:mod:`~rlcourse.grading` (the homework: question bank, ``check``, ``rlcourse assign`` and
``rlcourse grade``).

``mdp``, ``dp`` and ``examples`` need only numpy and are imported with the package; the others
are imported on first use (``rlcourse.plotting``, ``import rlcourse.envs``,
``from rlcourse.control import q_learning``).  numba is optional (``pip install
"rlcourse[fast]"``) and imported only when a sparse MDP is first swept by value iteration.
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
    "dp_large",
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
    "runs",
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
