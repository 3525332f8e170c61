"""pearl_rs.compat: the gym 0.10-style API, driven by a small stand-in of the baselines' agents."""

import gymnasium as gym
import numpy as np
import pytest

from pearl_rs import compat


class StandInAgent:
    """What MP-DQN's and P-DQN's training loops take from an environment: the number of
    discrete actions and each one's parameter Box from the nested action space, the state from
    the (state, steps) observation; acts by drawing uniformly (as their ε-greedy exploration)."""

    def __init__(self, observation_space, action_space, seed):
        self.state_dim = observation_space.spaces[0].shape[0]
        self.n = action_space.spaces[0].n
        self.param_spaces = action_space.spaces[1].spaces
        self.rng = np.random.default_rng(seed)

    def act(self, state):
        assert state.shape == (self.state_dim,)
        k = int(self.rng.integers(self.n))
        params = [np.zeros(s.shape, dtype=np.float32) for s in self.param_spaces]
        params[k] = self.rng.uniform(self.param_spaces[k].low, self.param_spaces[k].high).astype(np.float32)
        return k, params


def run_episode(env, agent, seed):
    """MP-DQN's run_goal.py episode loop, as published (its `np.array(state, dtype=np.float32,
    copy=False)` written `np.asarray`, as numpy 2 needs)."""
    env.seed(seed)
    state, _ = env.reset()
    state = np.asarray(state, dtype=np.float32)
    total, steps_seen, trace = 0.0, [], []
    for _ in range(1000):
        act, params = agent.act(state)
        (state, steps), reward, terminal, info = env.step((act, params))
        state = np.asarray(state, dtype=np.float32)
        total += reward
        steps_seen.append(steps)
        trace.append((act, state.copy(), reward))
        if terminal:
            return total, steps_seen, trace, info
    raise AssertionError("no episode end in 1000 steps")


@pytest.mark.parametrize("env_id", sorted(compat.IDS))
def test_a_baseline_style_agent_runs(env_id):
    env = compat.make(env_id)
    agent = StandInAgent(env.observation_space, env.action_space, 0)
    total, steps, trace, info = run_episode(env, agent, 3)
    assert isinstance(total, float) and "success" in info
    assert all(isinstance(s, int) for s in steps)
    if env_id in ("Goal-v0", "Soccer-v0"):
        assert max(steps) > 1  # the simulator ticks of a macro action, as gym-goal reports
    else:
        assert set(steps) == {1}
    # Seeded: the same seed and agent give the same episode.
    again = run_episode(compat.make(env_id), StandInAgent(env.observation_space, env.action_space, 0), 3)
    assert [t[0] for t in trace] == [t[0] for t in again[2]] and total == again[0]


def test_same_trajectory_as_the_gymnasium_env():
    old, new = compat.make("pearl_rs/Goal-v0"), gym.make("pearl_rs/Goal-v0")
    old.seed(9)
    s_old, t0 = old.reset()
    s_new, _ = new.reset(seed=9)
    assert t0 == 0
    np.testing.assert_array_equal(s_old, s_new)
    rng = np.random.default_rng(1)
    for _ in range(40):
        k = int(rng.integers(3))
        p = [rng.uniform(b.low, b.high) for b in new.action_space.spaces[1:]]
        (a, _), r1, d1, _ = old.step((k, p))
        b, r2, term, trunc, _ = new.step((k, *p))
        np.testing.assert_array_equal(a, b)
        assert r1 == r2 and d1 == (term or trunc)
        if d1:
            break


def test_errors_name_the_argument():
    env = compat.make("Office-v0", noise=False)
    env.reset()
    with pytest.raises(ValueError, match="env_id"):
        compat.make("Chess-v0")
    with pytest.raises(TypeError, match="action"):
        env.step(7)
    with pytest.raises(ValueError, match="parameter arrays"):
        env.step((0, [np.zeros(1)]))
    with pytest.raises(TypeError, match="seed"):
        env.seed("x")
    with pytest.raises(TypeError, match="env"):
        compat.OldGymEnv(object())
