"""Gymnasium environments of the course.

Importing this module registers them with Gymnasium:

====================================  ==========================================
id                                    environment
====================================  ==========================================
``"rlcourse/GridWorld-v0"``           :class:`GridWorld`, time limit 100 steps
``"rlcourse/Pendulum-v0"``            :class:`Pendulum`, time limit 100 steps
``"rlcourse/SimpleWalker-v0"``        :class:`SimpleWalker`, time limit 500 steps
====================================  ==========================================

Examples
--------
>>> import gymnasium as gym
>>> import rlcourse.envs
>>> env = gym.make("rlcourse/GridWorld-v0")
>>> env.spec.max_episode_steps
100
>>> env.unwrapped.state_labels[:3]
((1, 1), (2, 1), (3, 1))
"""

from __future__ import annotations

from gymnasium.envs.registration import register, registry

from rlcourse.envs.gridworld import GridWorld
from rlcourse.envs.pendulum import Pendulum, TabularPendulum
from rlcourse.envs.walker import SimpleWalker

__all__ = ["GRIDWORLD_ID", "PENDULUM_ID", "WALKER_ID", "GridWorld", "Pendulum", "SimpleWalker", "TabularPendulum"]

GRIDWORLD_ID = "rlcourse/GridWorld-v0"
PENDULUM_ID = "rlcourse/Pendulum-v0"
WALKER_ID = "rlcourse/SimpleWalker-v0"

if GRIDWORLD_ID not in registry:  # importing twice (or reloading) must not register twice
    register(id=GRIDWORLD_ID, entry_point="rlcourse.envs.gridworld:GridWorld", max_episode_steps=100)
if PENDULUM_ID not in registry:
    register(id=PENDULUM_ID, entry_point="rlcourse.envs.pendulum:Pendulum", max_episode_steps=100)
if WALKER_ID not in registry:  # the paper's 500 steps per episode
    register(id=WALKER_ID, entry_point="rlcourse.envs.walker:SimpleWalker", max_episode_steps=500)
