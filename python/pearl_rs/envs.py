"""pearl's domains as Gymnasium environments.

Every step is the Rust domain's own step (``pearl_rs._core.CoreEnv``, the ``envs`` crate);
this module only translates Gymnasium's spaces, arrays and seeding.

Spaces
    ``observation_space``: a ``Box`` (float64) with the domain's bounds.
    ``action_space``: ``Tuple(Discrete(n), Box_0, …, Box_{n−1})``, one ``Box`` (float64) per
    discrete action holding that action's parameters (shape ``(0,)`` for an action without
    one), the form MP-DQN and HyAR consume. ``step((k, p_0, …, p_{n−1}))`` reads only ``p_k``;
    the nested form ``(k, (p_0, …, p_{n−1}))`` is accepted too. Parameters outside their
    bounds are clipped by the domain.

Seeding
    ``reset(seed=s)`` gives the domain the generator of ``pearl replay --seed s``, so the same
    seed and actions give ``pearl replay``'s trajectory. ``reset(seed=s, options={"stream":
    k})`` gives it trial ``s``'s generator of purpose ``k`` instead (``k = 4`` is the one
    ``pearl rollout --seed s`` and the greedy evaluation use). A reset without a seed continues
    the stream. ``options={"start": [...]}`` starts from a given state (as ``pearl replay
    --start``).

``info["success"]`` is the domain's success flag of the step.
"""

from __future__ import annotations

from typing import Any, Optional, SupportsFloat

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from . import _core

__all__ = [
    "PearlEnv",
    "OfficeEnv",
    "PinballEnv",
    "TransportEnv",
    "SoccerEnv",
    "GoalEnv",
    "ENV_IDS",
    "register_envs",
]

#: The registered ids and their classes' constructors.
ENV_IDS = {
    "pearl_rs/Office-v0": "pearl_rs.envs:OfficeEnv",
    "pearl_rs/Pinball-v0": "pearl_rs.envs:PinballEnv",
    "pearl_rs/Transport-v0": "pearl_rs.envs:TransportEnv",
    "pearl_rs/Soccer-v0": "pearl_rs.envs:SoccerEnv",
    "pearl_rs/Goal-v0": "pearl_rs.envs:GoalEnv",
}

_OPTION_KEYS = frozenset({"stream", "start"})


class PearlEnv(gym.Env):
    """One of pearl's domains as a Gymnasium environment (see the module documentation).

    Args:
        domain: ``"office"``, ``"pinball"``, ``"transport"`` or ``"soccer"``.
        noise: the domain's stochasticity (Office/Transport slip 0.1, Soccer entity noise).
        soccer_variant: Soccer's rules, ``"pearl"`` (PEARL's) or ``"gym-goal"`` (upstream).
        kick_to: Soccer's kick-to target, ``"upstream-x"`` or ``"corrected"``.
        render_mode: ``None`` or ``"rgb_array"`` (Office, Transport, Pinball).
        render_size: ``(width, height)`` of a rendered frame in pixels.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 30}

    def __init__(
        self,
        domain: str,
        noise: bool = True,
        soccer_variant: str = "pearl",
        kick_to: str = "upstream-x",
        render_mode: Optional[str] = None,
        render_size: tuple[int, int] = (400, 400),
    ) -> None:
        for name, value in (("domain", domain), ("soccer_variant", soccer_variant), ("kick_to", kick_to)):
            if not isinstance(value, str):
                raise TypeError(f"{name}: expected a str, got {type(value).__name__}")
        if not isinstance(noise, (bool, np.bool_)):
            raise TypeError(f"noise: expected a bool, got {type(noise).__name__}")
        self._core = _core.CoreEnv(domain, bool(noise), soccer_variant, kick_to)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f'render_mode: unknown value {render_mode!r}; choose None or "rgb_array"')
        if render_mode == "rgb_array" and not self._core.has_map:
            raise ValueError(
                f"render_mode: {self._core.id} has no map to draw; "
                '"rgb_array" is for Office, Transport and Pinball'
            )
        self.render_mode = render_mode
        self.render_size = (int(render_size[0]), int(render_size[1]))
        low, high, kinds = self._core.observation_space()
        self.variable_kinds: tuple[str, ...] = tuple(kinds)
        self.observation_space = spaces.Box(
            low=np.asarray(low, dtype=np.float64),
            high=np.asarray(high, dtype=np.float64),
            dtype=np.float64,
        )
        specs = self._core.action_space()
        self._n_params = [len(s) for s in specs]
        boxes = [
            spaces.Box(
                low=np.asarray([p[0] for p in s], dtype=np.float64),
                high=np.asarray([p[1] for p in s], dtype=np.float64),
                shape=(len(s),),
                dtype=np.float64,
            )
            for s in specs
        ]
        self.action_space = spaces.Tuple((spaces.Discrete(len(specs)), *boxes))
        self.action_names: tuple[str, ...] = tuple(self._core.action_name(k) for k in range(len(specs)))
        self._seeded = False

    @property
    def domain(self) -> str:
        """The domain's name (``office``, ``pinball``, ``transport``, ``soccer``)."""
        return self._core.domain

    @property
    def last_ticks(self) -> int:
        """Steps the last call ran: 0 after a reset, 1 after a step; Soccer: the simulator
        ticks of the last action (gym-goal's ``steps``)."""
        return self._core.last_ticks

    def reset(
        self, *, seed: Optional[int] = None, options: Optional[dict[str, Any]] = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Starts an episode; see the module documentation for ``seed`` and ``options``."""
        if seed is not None and (isinstance(seed, bool) or not isinstance(seed, (int, np.integer))):
            raise TypeError(f"seed: expected an int or None, got {type(seed).__name__}")
        if seed is not None and not 0 <= int(seed) < 2**64:
            raise ValueError(f"seed: must be in 0..2**64, got {seed}")
        super().reset(seed=None if seed is None else int(seed) % 2**63)
        options = {} if options is None else options
        if not isinstance(options, dict):
            raise TypeError(f"options: expected a dict or None, got {type(options).__name__}")
        unknown = set(options) - _OPTION_KEYS
        if unknown:
            raise ValueError(f"options: unknown key(s) {sorted(unknown)}; the keys are 'stream' and 'start'")
        stream = options.get("stream")
        if stream is not None and (isinstance(stream, bool) or not isinstance(stream, (int, np.integer)) or stream < 0):
            raise ValueError(f"options['stream']: expected a non-negative int, got {stream!r}")
        if seed is not None:
            self._core.seed(int(seed), None if stream is None else int(stream))
            self._seeded = True
        elif not self._seeded:
            self._core.seed(int(self.np_random.integers(0, 2**63 - 1)), None if stream is None else int(stream))
            self._seeded = True
        start = options.get("start")
        if start is None:
            obs = self._core.reset()
        else:
            try:
                values = [float(x) for x in np.asarray(start, dtype=np.float64).reshape(-1)]
            except (TypeError, ValueError) as e:
                raise TypeError(f"options['start']: expected a sequence of numbers ({e})") from None
            obs = self._core.reset_from(values)
        return np.asarray(obs, dtype=np.float64), {}

    def _label(self, label: Any) -> int:
        """``action[0]`` as an int (numpy integers and 0-d integer arrays included)."""
        if isinstance(label, (bool, np.bool_)):
            raise TypeError("action: the label (action[0]) must be an int, got bool")
        if isinstance(label, (int, np.integer)):
            return int(label)
        if isinstance(label, np.ndarray) and label.shape == () and np.issubdtype(label.dtype, np.integer):
            return int(label)
        raise TypeError(f"action: the label (action[0]) must be an int, got {type(label).__name__}")

    def step(self, action: Any) -> tuple[np.ndarray, SupportsFloat, bool, bool, dict[str, Any]]:
        """One action; ``(obs, reward, terminated, truncated, {"success": bool})``."""
        try:
            label = action[0]
            entries = len(action)
        except (TypeError, IndexError, KeyError):
            raise TypeError(
                "action: expected a tuple (label, params_0, …, params_{n-1}), "
                f"got {type(action).__name__}"
            ) from None
        if type(label) is not int:
            label = self._label(label)
        n = len(self._n_params)
        if not 0 <= label < n:
            raise ValueError(f"action: label {label} is not an action of {self._core.id} (labels 0..{n})")
        if entries == n + 1:
            params = action[1 + label]
        elif entries == 2 and n > 1:
            params = action[1][label]  # nested: (label, (params_0, …))
        else:
            raise ValueError(
                f"action: expected {n + 1} entries (label, params_0, …, params_{n - 1}) or "
                f"(label, params), got {entries}"
            )
        k = self._n_params[label]
        if k == 0:
            r = self._core.step(label)
        else:
            if not (isinstance(params, np.ndarray) and params.ndim == 1) and not isinstance(params, (list, tuple)):
                params = np.asarray(params, dtype=np.float64).reshape(-1)
            if len(params) != k:
                raise ValueError(f"action: action {label} takes {k} parameter(s), got {len(params)}")
            try:
                if k == 1:
                    r = self._core.step(label, float(params[0]))
                else:
                    r = self._core.step(label, float(params[0]), float(params[1]))
            except TypeError:
                raise TypeError(f"action: the parameters of action {label} must be numbers") from None
        return np.array(r[0]), r[1], r[2], r[3], {"success": r[4]}

    def render(self) -> Optional[np.ndarray]:
        """With ``render_mode="rgb_array"``: the map and the agent as an ``(h, w, 3)`` uint8
        array; otherwise ``None``."""
        if self.render_mode != "rgb_array":
            return None
        w, h = self.render_size
        data = self._core.render(w, h)
        return np.frombuffer(data, dtype=np.uint8).reshape(h, w, 3).copy()


class OfficeEnv(PearlEnv):
    """Continuous OfficeWorld (``pearl_rs/Office-v0``)."""

    def __init__(self, noise: bool = True, render_mode: Optional[str] = None, **kwargs: Any) -> None:
        super().__init__("office", noise=noise, render_mode=render_mode, **kwargs)


class PinballEnv(PearlEnv):
    """Pinball, ``pinball_simple_single`` (``pearl_rs/Pinball-v0``)."""

    def __init__(self, render_mode: Optional[str] = None, **kwargs: Any) -> None:
        super().__init__("pinball", render_mode=render_mode, **kwargs)


class TransportEnv(PearlEnv):
    """Multi-city Transport (``pearl_rs/Transport-v0``)."""

    def __init__(self, noise: bool = True, render_mode: Optional[str] = None, **kwargs: Any) -> None:
        super().__init__("transport", noise=noise, render_mode=render_mode, **kwargs)


class SoccerEnv(PearlEnv):
    """Robot Soccer Goal with PEARL's rules (``pearl_rs/Soccer-v0``)."""

    metadata = {"render_modes": [], "render_fps": 30}

    def __init__(self, noise: bool = True, kick_to: str = "upstream-x", **kwargs: Any) -> None:
        super().__init__("soccer", noise=noise, soccer_variant="pearl", kick_to=kick_to, **kwargs)


class GoalEnv(PearlEnv):
    """Robot Soccer Goal with gym-goal's own rules (``pearl_rs/Goal-v0``)."""

    metadata = {"render_modes": [], "render_fps": 30}

    def __init__(self, noise: bool = True, kick_to: str = "upstream-x", **kwargs: Any) -> None:
        super().__init__("soccer", noise=noise, soccer_variant="gym-goal", kick_to=kick_to, **kwargs)


def register_envs() -> None:
    """Registers the ids of :data:`ENV_IDS` with Gymnasium (done on ``import pearl_rs``)."""
    for env_id, entry in ENV_IDS.items():
        if env_id not in gym.registry:
            gym.register(id=env_id, entry_point=entry, disable_env_checker=False)
