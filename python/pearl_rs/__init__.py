"""pearl from Python: PEARL's domains as Gymnasium environments and the Rust learner.

- ``gymnasium.make("pearl_rs/Office-v0")`` (also ``Pinball-v0``, ``Transport-v0``,
  ``Soccer-v0`` with PEARL's rules and ``Goal-v0`` with gym-goal's): see :mod:`pearl_rs.envs`.
- :func:`train`: ``pearl train`` with keyword arguments; returns a :class:`TrainResult`.
- :func:`train_env`: PEARL on your own Gymnasium environment.
- :class:`Policy`: a trained policy (``policy.bin``), ``Policy.load(path).act(obs)``.
- :mod:`pearl_rs.compat`: the old gym 0.10-style API the baselines' published code expects.

Install: ``pip install ./python`` (a Rust toolchain builds the extension); import name
``pearl_rs`` (the name ``pearl-rl`` is taken on the package index).
"""

from . import _core
from ._core import CoreEnv, Policy
from .envs import ENV_IDS, GoalEnv, OfficeEnv, PearlEnv, PinballEnv, SoccerEnv, TransportEnv, register_envs
from .train import TrainResult, train, train_env

__version__: str = _core.__version__

__all__ = [
    "CoreEnv",
    "ENV_IDS",
    "GoalEnv",
    "OfficeEnv",
    "PearlEnv",
    "PinballEnv",
    "Policy",
    "SoccerEnv",
    "TrainResult",
    "TransportEnv",
    "register_envs",
    "train",
    "train_env",
]

register_envs()
