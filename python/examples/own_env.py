"""PEARL on your own Gymnasium environment (pearl_rs.train_env): a point on a line that must
reach x >= 0.9, with one parameterized action (move by d in [-0.1, 0.1]) and one without
parameters (wait).

    python python/examples/own_env.py
"""

import gymnasium as gym
import numpy as np
from gymnasium import spaces

import pearl_rs


class Corridor(gym.Env):
    def __init__(self):
        self.observation_space = spaces.Box(0.0, 1.0, shape=(1,), dtype=np.float64)
        self.action_space = spaces.Tuple((
            spaces.Discrete(2),
            spaces.Box(-0.1, 0.1, shape=(1,), dtype=np.float32),  # move(d)
            spaces.Box(0.0, 0.0, shape=(0,), dtype=np.float32),   # wait
        ))

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.x, self.t = 0.1, 0
        return np.array([self.x]), {}

    def step(self, action):
        if action[0] == 0:
            self.x = float(np.clip(self.x + action[1][0], 0.0, 1.0))
        self.t += 1
        goal = self.x >= 0.9
        return np.array([self.x]), (50.0 if goal else -1.0), goal, self.t >= 60, {"success": goal}


result = pearl_rs.train_env(Corridor(), episodes=400, horizon=60, eval_every=50, eval_episodes=20, n_refine=50)
print("greedy success at each evaluation:", result.eval_success[0])
