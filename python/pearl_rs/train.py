"""The learner from Python: ``train`` (``pearl train``) and ``train_env`` (PEARL on your own
Gymnasium environment)."""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from typing import Any, Optional, Sequence, Union

import numpy as np

from . import _core

__all__ = ["TrainResult", "train", "train_env", "overrides_to_set"]

PathLike = Union[str, "os.PathLike[str]"]


@dataclass
class TrainResult:
    """What a run produced: one entry per finished trial, in trial order.

    ``final_success[i]`` is trial ``trials[i]``'s greedy success rate at its last evaluation
    (NaN without one). The curves are 2-D numpy arrays, one row per trial:
    ``eval_episode`` / ``eval_success`` / ``eval_return`` (one column per evaluation) and
    ``episode_return`` / ``episode_success`` / ``episode_steps`` (one column per training
    episode); trials of different lengths give float64 rows padded with NaN. ``out`` is the
    run directory (``None`` for :func:`train_env`, which writes none). ``algo`` is the learner
    (``"pearl"``, or a baseline such as ``"mpdqn"``, whose abstraction sizes are 0).
    """

    trials: np.ndarray
    final_success: np.ndarray
    eval_episode: np.ndarray
    eval_success: np.ndarray
    eval_return: np.ndarray
    episode_return: np.ndarray
    episode_success: np.ndarray
    episode_steps: np.ndarray
    abstract_states: np.ndarray
    abstract_actions: np.ndarray
    out: Optional[str] = None
    final_return: Optional[np.ndarray] = None
    summary_text: str = ""
    failed: list[tuple[int, str]] = field(default_factory=list)
    config: str = ""
    algo: str = "pearl"

    @classmethod
    def _from_dict(cls, d: dict[str, Any]) -> "TrainResult":
        def rows(key: str, dtype: Any) -> np.ndarray:
            vals = d[key]
            if not vals:
                return np.zeros((0, 0), dtype=dtype)
            width = max(len(r) for r in vals)
            if any(len(r) != width for r in vals):
                # Trials of different lengths (e.g. a directory resumed with other episodes):
                # float64 rows padded with NaN.
                out = np.full((len(vals), width), np.nan, dtype=np.float64)
                for i, r in enumerate(vals):
                    out[i, : len(r)] = r
                return out
            return np.asarray(vals, dtype=dtype).reshape(len(vals), width)

        return cls(
            trials=np.asarray(d["trials"], dtype=np.int64),
            final_success=np.asarray(d["final_success"], dtype=np.float64),
            eval_episode=rows("eval_episode", np.int64),
            eval_success=rows("eval_success", np.float64),
            eval_return=rows("eval_return", np.float64),
            episode_return=rows("episode_return", np.float64),
            episode_success=rows("episode_success", np.bool_),
            episode_steps=rows("episode_steps", np.int64),
            abstract_states=np.asarray(d["abstract_states"], dtype=np.int64),
            abstract_actions=np.asarray(d["abstract_actions"], dtype=np.int64),
            out=d.get("out"),
            final_return=None if "final_return" not in d else np.asarray(d["final_return"], dtype=np.float64),
            summary_text=d.get("summary_text", ""),
            failed=[(int(k), str(m)) for k, m in d.get("failed", [])],
            config=d.get("config", ""),
            algo=d.get("algo", "pearl"),
        )

    def to_pandas(self) -> Any:
        """The evaluations as a long ``pandas.DataFrame`` (columns ``trial``, ``episode``,
        ``success_rate``, ``mean_return``); needs pandas installed."""
        try:
            import pandas as pd
        except ImportError as e:  # pragma: no cover - depends on the environment
            raise ImportError("to_pandas needs pandas: pip install pandas") from e
        recs = []
        for i, t in enumerate(self.trials):
            for j in range(self.eval_episode.shape[1]):
                ep = self.eval_episode[i, j]
                if not np.isfinite(ep):
                    continue
                recs.append((int(t), int(ep), float(self.eval_success[i, j]), float(self.eval_return[i, j])))
        return pd.DataFrame(recs, columns=["trial", "episode", "success_rate", "mean_return"])

    def episodes_to_pandas(self) -> Any:
        """The training episodes as a long ``pandas.DataFrame`` (``trial``, ``episode``,
        ``return``, ``success``, ``steps``)."""
        import pandas as pd

        recs = []
        for i, t in enumerate(self.trials):
            for j in range(self.episode_return.shape[1]):
                recs.append((int(t), j + 1, float(self.episode_return[i, j]),
                             bool(self.episode_success[i, j]), int(self.episode_steps[i, j])))
        return pd.DataFrame(recs, columns=["trial", "episode", "return", "success", "steps"])


def _toml_value(key: str, v: Any) -> str:
    """A Python value as the TOML text ``--set KEY=VALUE`` reads."""
    if isinstance(v, (bool, np.bool_)):
        return "true" if v else "false"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        if not math.isfinite(float(v)):
            raise ValueError(f"{key}: must be a finite number, got {v}")
        return repr(float(v))
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(key, x) for x in v) + "]"
    raise TypeError(f"{key}: a value of type {type(v).__name__} cannot be a configuration value")


def overrides_to_set(overrides: dict[str, Any]) -> list[str]:
    """Keyword overrides as ``--set KEY=VALUE`` strings. A dict value is a table:
    ``compat={"bootstrap": "gamma-k"}`` is ``--set compat.bootstrap="gamma-k"``;
    ``compat__bootstrap="gamma-k"`` says the same."""
    out: list[str] = []

    def walk(prefix: str, value: Any) -> None:
        if isinstance(value, dict):
            for k, v in value.items():
                if not isinstance(k, str):
                    raise TypeError(f"{prefix}: table keys must be str, got {type(k).__name__}")
                walk(f"{prefix}.{k}", v)
        else:
            out.append(f"{prefix}={_toml_value(prefix, value)}")

    for key, value in overrides.items():
        walk(key.replace("__", "."), value)
    return out


def _int(name: str, v: Any, lo: int = 0, allow_none: bool = False, hi: int = 2**63 - 1) -> Optional[int]:
    if v is None and allow_none:
        return None
    if isinstance(v, (bool, np.bool_)) or not isinstance(v, (int, np.integer)):
        raise TypeError(f"{name}: expected an int, got {type(v).__name__}")
    if int(v) < lo:
        raise ValueError(f"{name}: must be at least {lo}, got {v}")
    if int(v) > hi:
        raise ValueError(f"{name}: must be at most {hi}, got {v}")
    return int(v)


def _str(name: str, v: Any, allow_none: bool = False) -> Optional[str]:
    if v is None and allow_none:
        return None
    if not isinstance(v, str):
        raise TypeError(f"{name}: expected a str, got {type(v).__name__}")
    return v


def _path(name: str, v: Any) -> Optional[str]:
    if v is None:
        return None
    if not isinstance(v, (str, os.PathLike)):
        raise TypeError(f"{name}: expected a path (str or os.PathLike), got {type(v).__name__}")
    return os.fspath(v)


def train(
    domain: str = "office",
    variant: Optional[str] = None,
    preset: str = "reference",
    trials: int = 10,
    first_trial: int = 0,
    episodes: Optional[int] = None,
    out: Optional[PathLike] = None,
    threads: Optional[int] = None,
    resume: bool = False,
    beta: Optional[str] = None,
    config: Optional[PathLike] = None,
    no_plot: bool = False,
    quiet: bool = False,
    algo: str = "pearl",
    **overrides: Any,
) -> TrainResult:
    """Runs ``pearl train`` from Python and returns the results.

    The keyword arguments are the CLI's flags (``--domain``, ``--variant``, ``--preset``,
    ``--trials``, ``--first-trial``, ``--episodes``, ``--out``, ``--threads``, ``--resume``,
    ``--beta``, ``--config``, ``--no-plot``, ``--quiet``, ``--algo``: ``"pearl"`` or a
    baseline, e.g. ``"mpdqn"``, under PEARL's protocol); every other keyword is a ``--set``
    key (``alpha=0.1``, ``compat={"bootstrap": "gamma-k"}`` or ``compat__bootstrap=...``;
    a baseline's ``mpdqn={"gamma": 0.9}``).
    The run directory is the CLI's, file for file (default ``runs/<domain>__<variant>__<time>``).
    The GIL is released while the trials run (on ``threads`` worker threads).

    Raises:
        TypeError: an argument of the wrong type (the message names it).
        ValueError: an unknown domain, variant, preset or key, a value out of range.
        OSError: the run directory cannot be written.
        RuntimeError: some trials failed (the others' files are written).
    """
    for name, flag in (("resume", resume), ("no_plot", no_plot), ("quiet", quiet)):
        if not isinstance(flag, (bool, np.bool_)):
            raise TypeError(f"{name}: expected a bool, got {type(flag).__name__}")
    if resume and out is None:
        raise ValueError("out: resume=True needs out=, the run directory to continue")
    d = _core.train(
        _str("domain", domain),
        _str("variant", variant, allow_none=True),
        _str("preset", preset),
        _int("trials", trials, lo=1, hi=2**32),
        _int("first_trial", first_trial),
        _int("episodes", episodes, lo=1, allow_none=True, hi=2**32 - 1),
        _path("out", out),
        _int("threads", threads, lo=1, allow_none=True),
        bool(resume),
        _str("beta", beta, allow_none=True),
        _path("config", config),
        overrides_to_set(overrides),
        bool(no_plot),
        bool(quiet),
        _str("algo", algo),
    )
    result = TrainResult._from_dict(d)
    if result.failed:
        msgs = "; ".join(f"trial {k}: {m}" for k, m in result.failed)
        raise RuntimeError(f"{len(result.failed)} trial(s) failed ({msgs}); the others are in {result.out}")
    return result


def _box_bounds(space: Any, what: str) -> tuple[list[float], list[float]]:
    from gymnasium import spaces

    if not isinstance(space, spaces.Box):
        raise TypeError(f"{what}: expected a gymnasium.spaces.Box, got {type(space).__name__}")
    if len(space.shape) != 1:
        raise TypeError(f"{what}: expected a 1-D Box, got shape {space.shape}")
    low = np.asarray(space.low, dtype=np.float64)
    high = np.asarray(space.high, dtype=np.float64)
    if not (np.all(np.isfinite(low)) and np.all(np.isfinite(high))):
        raise TypeError(f"{what}: PEARL needs finite bounds on every variable, got low={low}, high={high}")
    return low.tolist(), high.tolist()


class _Adapter:
    """The calls the Rust side makes on a Gymnasium environment (reset with a seed; step with
    a label and its parameters), in the Tuple action form."""

    def __init__(self, env: Any, n_params: list[int], dtypes: list[Any]) -> None:
        self.env = env
        self.n = len(n_params)
        self.zeros = [np.zeros(k, dtype=dt) for k, dt in zip(n_params, dtypes)]

    def reset(self, seed: int) -> list[float]:
        obs, _info = self.env.reset(seed=seed)
        return np.asarray(obs, dtype=np.float64).reshape(-1).tolist()

    def step(self, label: int, params: list[float]) -> tuple[list[float], float, bool, bool, bool]:
        action = list(self.zeros)
        action[label] = np.asarray(params, dtype=self.zeros[label].dtype)
        obs, reward, terminated, truncated, info = self.env.step((label, *action))
        success = bool(info.get("success", False)) if isinstance(info, dict) else False
        return (np.asarray(obs, dtype=np.float64).reshape(-1).tolist(), float(reward),
                bool(terminated), bool(truncated), success)


def train_env(
    env: Any,
    episodes: int = 1000,
    trials: int = 1,
    first_trial: int = 0,
    variant: str = "uniform",
    preset: str = "reference",
    horizon: Optional[int] = None,
    initial_split: Optional[Sequence[Sequence[int]]] = None,
    initial_action_bisections: int = 0,
    variables_to_split: int = 1,
    **overrides: Any,
) -> TrainResult:
    """PEARL on your own Gymnasium environment.

    ``env`` must have a 1-D ``Box`` observation space with finite bounds and the action space
    ``Tuple(Discrete(n), Box_0, …, Box_{n−1})`` (``Box_k`` 1-D with at most 2 finite-bounded
    parameters, ``n`` at most 8); ``info["success"]`` is read as the goal flag. Every step
    calls into Python (slower than pearl's own domains). Each episode's ``reset`` gets a seed
    drawn from the trial's own stream, so a trial is reproducible from its index.

    Hyperparameters are those of the ``preset`` family's Office preset of ``variant``,
    overridden by ``**overrides`` (``--set`` keys, as in :func:`train`); ``horizon`` (default:
    ``env.spec.max_episode_steps``), ``initial_split`` (stages of variable indices bisected
    first; default: every variable once) and ``variables_to_split`` are the environment's.

    Raises:
        TypeError: an unsupported observation or action space (the message says which).
        ValueError: a bad argument (named).
        Whatever the environment raises, unchanged.
    """
    from gymnasium import spaces

    obs_space = getattr(env, "observation_space", None)
    act_space = getattr(env, "action_space", None)
    if obs_space is None or act_space is None or not hasattr(env, "reset") or not hasattr(env, "step"):
        raise TypeError("env: expected a Gymnasium environment (reset, step, observation_space, action_space)")
    low, high = _box_bounds(obs_space, "env.observation_space")
    if not isinstance(act_space, spaces.Tuple) or len(act_space.spaces) < 2 \
            or not isinstance(act_space.spaces[0], spaces.Discrete):
        raise TypeError(
            "env.action_space: expected Tuple(Discrete(n), Box_0, …, Box_{n-1}), got "
            f"{act_space!r}"
        )
    n = int(act_space.spaces[0].n)
    boxes = act_space.spaces[1:]
    if len(boxes) != n:
        raise TypeError(
            f"env.action_space: Discrete({n}) needs {n} parameter Boxes after it, got {len(boxes)}"
        )
    actions = []
    for k, b in enumerate(boxes):
        lo, hi = _box_bounds(b, f"env.action_space[{k + 1}]")
        actions.append(list(zip(lo, hi)))
    if horizon is None:
        spec = getattr(env, "spec", None)
        horizon = getattr(spec, "max_episode_steps", None) if spec is not None else None
        if horizon is None:
            raise ValueError("horizon: the environment has no spec.max_episode_steps; pass horizon=")
    if initial_split is None:
        initial_split = [list(range(len(low)))]
    try:
        split = [[_int("initial_split", v) for v in stage] for stage in initial_split]
    except TypeError:
        raise TypeError("initial_split: expected a list of lists of variable indices") from None
    adapter = _Adapter(env, [len(a) for a in actions], [b.dtype for b in boxes])
    d = _core.train_env(
        adapter,
        low,
        high,
        actions,
        _str("variant", variant),
        _str("preset", preset),
        _int("episodes", episodes, lo=1, hi=2**32 - 1),
        _int("trials", trials, lo=1, hi=2**32),
        _int("first_trial", first_trial),
        _int("horizon", horizon, lo=1, hi=2**32 - 1),
        split,
        _int("initial_action_bisections", initial_action_bisections, hi=10),
        _int("variables_to_split", variables_to_split, lo=1, hi=255),
        overrides_to_set(overrides),
    )
    return TrainResult._from_dict(d)
