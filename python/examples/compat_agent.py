"""Run a baseline-style agent (the gym 0.10 API of MP-DQN / P-DQN's published code) on pearl's
Robot Soccer Goal with gym-goal's rules, through pearl_rs.compat.

    python python/examples/compat_agent.py

The agent here draws uniformly (what those agents do while exploring); put the baseline's own
agent in its place: it sees the same `action_space` / `observation_space` and the same
`reset()` / `step()` forms as with `gym.make("Goal-v0")` from gym-goal.
"""

import numpy as np

from pearl_rs import compat

env = compat.make("Goal-v0")
n = env.action_space.spaces[0].n
param_spaces = env.action_space.spaces[1].spaces
rng = np.random.default_rng(0)
returns = []
for episode in range(20):
    env.seed(episode)
    (state, _), done, total = env.reset(), False, 0.0
    while not done:
        act = int(rng.integers(n))
        params = [np.zeros(s.shape, dtype=np.float32) for s in param_spaces]
        params[act] = rng.uniform(param_spaces[act].low, param_spaces[act].high).astype(np.float32)
        (state, steps), reward, done, info = env.step((act, params))
        total += reward
    returns.append(total)
print(f"20 random episodes: mean return {np.mean(returns):.2f}")
