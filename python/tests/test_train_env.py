"""pearl_rs.train_env: PEARL on a small pure-Python Gymnasium environment."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces

import pearl_rs


class Corridor(gym.Env):
    """A point on [0, 1] starting near 0.1 must reach x ≥ 0.9. Action 0 moves by d ∈ [−0.1,
    0.1] (plus a little noise from the seeded generator), action 1 waits. −1 per step, +50 at
    the goal; 60 steps truncate."""

    def __init__(self):
        self.observation_space = spaces.Box(0.0, 1.0, shape=(1,), dtype=np.float64)
        self.action_space = spaces.Tuple((
            spaces.Discrete(2),
            spaces.Box(-0.1, 0.1, shape=(1,), dtype=np.float32),
            spaces.Box(0.0, 0.0, shape=(0,), dtype=np.float32),
        ))
        self.spec = gym.envs.registration.EnvSpec("Corridor-v0", max_episode_steps=60)
        self.resets = 0

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.resets += 1
        self.x, self.t = 0.1 + self.np_random.uniform(-0.05, 0.05), 0
        return np.array([self.x]), {}

    def step(self, action):
        k = action[0]
        if k == 0:
            d = float(np.clip(action[1][0], -0.1, 0.1))
            self.x = float(np.clip(self.x + d + self.np_random.normal(0, 0.005), 0.0, 1.0))
        self.t += 1
        goal = self.x >= 0.9
        return np.array([self.x]), 50.0 if goal else -1.0, goal, self.t >= 60, {"success": goal}


def test_pearl_learns_a_python_environment():
    env = Corridor()
    r = pearl_rs.train_env(env, episodes=400, trials=2, first_trial=1, variant="uniform",
                           eval_every=50, eval_episodes=20, n_refine=50)
    assert r.trials.tolist() == [1, 2]
    assert r.eval_episode.shape == (2, 8)
    # Untrained the greedy point does not reach the goal in most trials' first evaluation; at
    # the end it does in every evaluation episode of both trials.
    assert (r.final_success >= 0.9).all(), r.eval_success
    assert r.episode_return.shape == (2, 400)
    assert env.resets >= 2 * 400
    assert "eval_every = 50" in r.config


def test_train_env_is_deterministic_by_trial():
    a = pearl_rs.train_env(Corridor(), episodes=60, trials=1, first_trial=5, eval_every=20, eval_episodes=5)
    b = pearl_rs.train_env(Corridor(), episodes=60, trials=1, first_trial=5, eval_every=20, eval_episodes=5)
    c = pearl_rs.train_env(Corridor(), episodes=60, trials=1, first_trial=6, eval_every=20, eval_episodes=5)
    np.testing.assert_array_equal(a.episode_return, b.episode_return)
    assert not np.array_equal(a.episode_return, c.episode_return)


class Boom(Exception):
    pass


class Exploding(Corridor):
    def step(self, action):
        if self.t == 3:
            raise Boom("the environment broke")
        return super().step(action)


def test_an_exception_in_the_environment_propagates():
    with pytest.raises(Boom, match="broke"):
        pearl_rs.train_env(Exploding(), episodes=5)


def test_unsupported_spaces_raise_type_error():
    env = Corridor()
    env.observation_space = spaces.Discrete(5)
    with pytest.raises(TypeError, match="observation_space"):
        pearl_rs.train_env(env, episodes=5)
    env = Corridor()
    env.observation_space = spaces.Box(-np.inf, np.inf, shape=(1,))
    with pytest.raises(TypeError, match="finite bounds"):
        pearl_rs.train_env(env, episodes=5)
    env = Corridor()
    env.action_space = spaces.Box(-1, 1, shape=(2,))
    with pytest.raises(TypeError, match="action_space"):
        pearl_rs.train_env(env, episodes=5)
    env = Corridor()
    env.action_space = spaces.Tuple((spaces.Discrete(3), spaces.Box(-1, 1, shape=(1,))))
    with pytest.raises(TypeError, match="needs 3 parameter Boxes"):
        pearl_rs.train_env(env, episodes=5)
    env = Corridor()
    env.action_space = spaces.Tuple((spaces.Discrete(1), spaces.Box(-1, 1, shape=(3,))))
    with pytest.raises(ValueError, match="action_space"):
        pearl_rs.train_env(env, episodes=5)
    with pytest.raises(TypeError, match="env"):
        pearl_rs.train_env(object(), episodes=5)


def test_bad_arguments_raise_naming_them():
    env = Corridor()
    with pytest.raises(ValueError, match="initial_split"):
        pearl_rs.train_env(env, episodes=5, initial_split=[[3]])
    with pytest.raises(ValueError, match="episodes"):
        pearl_rs.train_env(env, episodes=0)
    with pytest.raises(TypeError, match="episodes"):
        pearl_rs.train_env(env, episodes=2.5)
    with pytest.raises(ValueError, match="variant"):
        pearl_rs.train_env(env, episodes=5, variant="both")
    with pytest.raises(ValueError, match="not_a_key"):
        pearl_rs.train_env(env, episodes=5, not_a_key=3)
    env.spec = None
    with pytest.raises(ValueError, match="horizon"):
        pearl_rs.train_env(env, episodes=5)
