"""The old gym 0.10-style API that the baselines' published code (MP-DQN, P-DQN, HyAR's
gym-goal and gym-platform agents) expects, over pearl's Gymnasium environments.

Differences from Gymnasium that this adapter restores:

- ``reset()`` returns ``(obs, steps)`` (``steps`` 0) and takes no seed; ``seed(s)`` seeds the
  next reset (as gym 0.10's ``env.seed(s)``) and returns ``[s]``.
- ``step(action)`` takes ``(k, (p_0, …, p_{n−1}))``, the gym-goal / gym-platform form, or the
  flat ``(k, p_0, …, p_{n−1})``; it returns the 4-tuple ``((obs, steps), reward, done,
  info)``, ``done = terminated or truncated``, ``info["success"]`` and
  ``info["TimeLimit.truncated"]`` set.
- ``steps`` is what gym-goal reports: for Soccer the simulator ticks of the action (0 for the
  capped 100th action), for the other domains 1 (one action is one primitive step).
- ``action_space`` is ``Tuple((Discrete(n), Tuple((Box_0, …, Box_{n−1}))))`` with float32
  Boxes and ``observation_space`` is ``Tuple((Box, Discrete(200)))``, as gym-goal declares
  them.

Example (an MP-DQN-style loop)::

    from pearl_rs import compat
    env = compat.make("Goal-v0")          # or "Office-v0", "Pinball-v0", "Soccer-v0", ...
    env.seed(1)
    (state, _), done = env.reset(), False
    while not done:
        act, params = agent.act(state)     # params: one array per discrete action
        (state, steps), reward, done, info = env.step((act, params))
"""

from __future__ import annotations

from typing import Any, Optional

import numpy as np
from gymnasium import spaces

from .envs import GoalEnv, OfficeEnv, PearlEnv, PinballEnv, SoccerEnv, TransportEnv

__all__ = ["OldGymEnv", "make", "IDS"]

#: The ids :func:`make` knows (the gym-goal id for gym-goal's rules).
IDS = {
    "Office-v0": OfficeEnv,
    "Pinball-v0": PinballEnv,
    "Transport-v0": TransportEnv,
    "Soccer-v0": SoccerEnv,
    "Goal-v0": GoalEnv,
}


class OldGymEnv:
    """A pearl Gymnasium environment behind the gym 0.10 API (see the module documentation)."""

    def __init__(self, env: PearlEnv) -> None:
        if not isinstance(env, PearlEnv):
            raise TypeError(f"env: expected a pearl_rs.envs.PearlEnv, got {type(env).__name__}")
        self.env = env
        tup = env.action_space
        boxes = tuple(
            spaces.Box(low=b.low.astype(np.float32), high=b.high.astype(np.float32), dtype=np.float32)
            for b in tup.spaces[1:]
        )
        self.action_space = spaces.Tuple((tup.spaces[0], spaces.Tuple(boxes)))
        ob = env.observation_space
        self.observation_space = spaces.Tuple((
            spaces.Box(low=ob.low.astype(np.float32), high=ob.high.astype(np.float32), dtype=np.float32),
            spaces.Discrete(200),
        ))
        self._n = len(boxes)
        self._next_seed: Optional[int] = None
        self.metadata = env.metadata

    @property
    def unwrapped(self) -> PearlEnv:
        """The Gymnasium environment."""
        return self.env

    def seed(self, seed: Optional[int] = None) -> list:
        """Seeds the next reset (``pearl replay --seed``'s generator); returns ``[seed]``."""
        if seed is not None and (isinstance(seed, bool) or not isinstance(seed, (int, np.integer))):
            raise TypeError(f"seed: expected an int or None, got {type(seed).__name__}")
        self._next_seed = None if seed is None else int(seed)
        return [seed]

    def reset(self) -> tuple[np.ndarray, int]:
        """A new episode: ``(obs, 0)``."""
        seed, self._next_seed = self._next_seed, None
        obs, _ = self.env.reset(seed=seed)
        return obs, 0

    def step(self, action: Any) -> tuple[tuple[np.ndarray, int], float, bool, dict]:
        """One action; ``((obs, steps), reward, done, info)``."""
        try:
            k = action[0]
            rest = action[1:]
        except (TypeError, IndexError, KeyError):
            raise TypeError(
                f"action: expected (k, (params_0, …, params_{{n-1}})), got {type(action).__name__}"
            ) from None
        if len(rest) == 1 and self._n > 1:
            params = rest[0]
        elif len(rest) == self._n:
            params = rest
        else:
            raise ValueError(
                f"action: expected (k, params) with {self._n} parameter arrays, got {len(rest)} entries after k"
            )
        try:
            params = list(params)
        except TypeError:
            raise TypeError("action: the parameters must be a sequence of arrays, one per action") from None
        if len(params) != self._n:
            raise ValueError(f"action: expected {self._n} parameter arrays, got {len(params)}")
        obs, reward, terminated, truncated, info = self.env.step((k, *params))
        info = dict(info)
        info["TimeLimit.truncated"] = bool(truncated and not terminated)
        return (obs, self.env.last_ticks), float(reward), bool(terminated or truncated), info

    def render(self, mode: str = "rgb_array") -> Optional[np.ndarray]:
        """The frame (``rgb_array`` only, for domains with a map)."""
        if mode != "rgb_array":
            raise ValueError(f'mode: only "rgb_array" is supported, got {mode!r}')
        return self.env.render()

    def close(self) -> None:
        """Nothing to release."""
        self.env.close()


def make(env_id: str, **kwargs: Any) -> OldGymEnv:
    """The old-API environment of ``env_id`` (one of :data:`IDS`, with or without the
    ``pearl_rs/`` prefix); ``kwargs`` go to the environment (e.g. ``noise=False``)."""
    if not isinstance(env_id, str):
        raise TypeError(f"env_id: expected a str, got {type(env_id).__name__}")
    name = env_id.removeprefix("pearl_rs/") if hasattr(env_id, "removeprefix") else env_id
    cls = IDS.get(name)
    if cls is None:
        raise ValueError(f"env_id: unknown id {env_id!r}; choose one of {sorted(IDS)}")
    return OldGymEnv(cls(**kwargs))
