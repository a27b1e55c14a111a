"""A tabular Gymnasium environment from a table, for tests with answers in closed form."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium import spaces


class Tabular(gym.Env):
    """A tabular env from a table P[s][a] = [(p, s', r, terminated)], stepping like Gymnasium's toy text."""

    def __init__(self, P, initial):
        self.P = P
        self.initial_state_distrib = np.asarray(initial, dtype=float)
        self.observation_space = spaces.Discrete(len(P))
        self.action_space = spaces.Discrete(len(P[0]))

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.s = int(self.np_random.choice(len(self.P), p=self.initial_state_distrib))
        return self.s, {}

    def step(self, action):
        outcomes = self.P[self.s][int(action)]
        p, s, r, term = outcomes[int(self.np_random.choice(len(outcomes), p=[o[0] for o in outcomes]))]
        self.s = s
        return s, r, term, False, {}
