"""The Gymnasium environments: the checker, pearl replay's trajectories, seeding, errors."""

import csv
import io

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import pearl_rs
from conftest import run_pearl

IDS = sorted(pearl_rs.ENV_IDS)
# The four domains `pearl replay` runs (with PEARL's Soccer rules) and their env ids.
REPLAY = {"office": "pearl_rs/Office-v0", "pinball": "pearl_rs/Pinball-v0",
          "transport": "pearl_rs/Transport-v0", "soccer": "pearl_rs/Soccer-v0"}


@pytest.mark.parametrize("env_id", IDS)
def test_gymnasium_checker_passes(env_id):
    env = gym.make(env_id)
    check_env(env.unwrapped, skip_render_check=True)
    assert isinstance(env.action_space, gym.spaces.Tuple)
    n = env.action_space.spaces[0].n
    assert len(env.action_space.spaces) == n + 1
    assert all(isinstance(b, gym.spaces.Box) for b in env.action_space.spaces[1:])


@pytest.mark.parametrize("env_id", ["pearl_rs/Office-v0", "pearl_rs/Transport-v0", "pearl_rs/Pinball-v0"])
def test_checker_passes_with_rgb_array_and_frames_show_the_agent(env_id):
    env = gym.make(env_id, render_mode="rgb_array")
    check_env(env.unwrapped)
    env.reset(seed=0)
    a = env.render()
    assert a.shape == (400, 400, 3) and a.dtype == np.uint8
    # Walls or obstacles are drawn (dark pixels), and the agent (green) is somewhere.
    assert (a.sum(axis=2) < 100).any()
    green = (a[:, :, 1] > 140) & (a[:, :, 0] < 30) & (a[:, :, 2] < 30)
    assert green.any()
    # The agent moves: after some steps the frame differs.
    for _ in range(20):
        obs, *_ = env.step(env.action_space.sample())
    assert not np.array_equal(a, env.render())


def test_soccer_has_no_map():
    with pytest.raises(ValueError, match="render_mode"):
        gym.make("pearl_rs/Soccer-v0", render_mode="rgb_array")


def random_actions(env, rng, n):
    """n actions inside the bounds, as (label, params) with params a float64 array."""
    out = []
    for _ in range(n):
        k = int(rng.integers(env.action_space.spaces[0].n))
        box = env.action_space.spaces[1 + k]
        out.append((k, rng.uniform(box.low, box.high) if box.shape[0] else np.zeros(0)))
    return out


def actions_csv(actions):
    rows = ["label,p0,p1"]
    for k, p in actions:
        ps = [repr(float(x)) for x in p] + [""] * (2 - len(p))
        rows.append(f"{k},{ps[0]},{ps[1]}")
    return "\n".join(rows) + "\n"


def trajectory(env, actions, seed, options=None):
    """Rows (obs..., reward, terminated, success) as pearl replay prints them."""
    obs, _ = env.reset(seed=seed, options=options)
    rows = [(*obs, 0.0, False, False)]
    for k, p in actions:
        tup = [np.zeros(b.shape) for b in env.action_space.spaces[1:]]
        tup[k] = p
        obs, r, term, trunc, info = env.step((k, *tup))
        rows.append((*obs, r, term, info["success"]))
        if term or trunc:
            break
    return rows


def parse_replay(text):
    rows = list(csv.reader(io.StringIO(text)))
    assert rows[0][0] == "t" and rows[0][-3:] == ["reward", "terminated", "success"]
    return [(*map(float, r[1:-2]), r[-2] == "1", r[-1] == "1") for r in rows[1:]]


def assert_same(ours, theirs):
    assert len(ours) == len(theirs)
    for t, (a, b) in enumerate(zip(ours, theirs)):
        np.testing.assert_allclose(np.array(a[:-2], dtype=float), np.array(b[:-2], dtype=float),
                                   rtol=2e-8, atol=1e-12, err_msg=f"row {t}")
        assert a[-2:] == b[-2:], f"row {t}: terminated/success {a[-2:]} != {b[-2:]}"


@pytest.mark.parametrize("domain", sorted(REPLAY))
@pytest.mark.parametrize("seed,noise", [(0, True), (7, True), (3, False)])
def test_trajectory_equals_pearl_replay(pearl_bin, tmp_path, domain, seed, noise):
    env = gym.make(REPLAY[domain], noise=noise) if domain != "pinball" else gym.make(REPLAY[domain])
    rng = np.random.default_rng(seed)
    actions = random_actions(env, rng, 120)
    f = tmp_path / "actions.csv"
    f.write_text(actions_csv(actions))
    args = ["replay", "--domain", domain, "--actions", str(f), "--seed", str(seed)]
    if not noise:
        args.append("--no-noise")
    theirs = parse_replay(run_pearl(pearl_bin, *args))
    ours = trajectory(env, actions, seed)
    assert len(ours) > 1
    assert_same(ours, theirs)


@pytest.mark.parametrize("seed,noise", [(0, True), (3, False)])
def test_goal_trajectory_equals_pearl_replay_with_gym_goal_rules(pearl_bin, tmp_path, seed, noise):
    env = gym.make("pearl_rs/Goal-v0", noise=noise)
    actions = random_actions(env, np.random.default_rng(seed), 120)
    f = tmp_path / "actions.csv"
    f.write_text(actions_csv(actions))
    args = ["replay", "--domain", "soccer", "--soccer-variant", "gym-goal", "--actions", str(f),
            "--seed", str(seed)]
    if not noise:
        args.append("--no-noise")
    theirs = parse_replay(run_pearl(pearl_bin, *args))
    ours = trajectory(env, actions, seed)
    assert len(ours) > 1
    assert_same(ours, theirs)


def test_trajectory_from_a_start_equals_pearl_replay(pearl_bin, tmp_path):
    env = gym.make("pearl_rs/Office-v0")
    actions = random_actions(env, np.random.default_rng(1), 50)
    f = tmp_path / "a.csv"
    f.write_text(actions_csv(actions))
    theirs = parse_replay(run_pearl(pearl_bin, "replay", "--domain", "office", "--actions", str(f),
                                    "--seed", "5", "--start", "0.5,0.3,1,0"))
    ours = trajectory(env, actions, 5, options={"start": [0.5, 0.3, 1, 0]})
    assert_same(ours, theirs)


@pytest.mark.parametrize("env_id", IDS)
def test_same_seed_same_trajectory_other_seed_other(env_id):
    env = gym.make(env_id)
    actions = random_actions(env, np.random.default_rng(0), 80)
    a = trajectory(env, actions, 11)
    b = trajectory(env, actions, 11)
    assert a == b
    if env_id != "pearl_rs/Pinball-v0":  # Pinball is deterministic: its start is fixed
        c = trajectory(env, actions, 12)
        assert a != c


def test_reset_without_seed_continues_the_stream():
    env = gym.make("pearl_rs/Office-v0")
    actions = random_actions(env, np.random.default_rng(0), 30)
    env.reset(seed=4)
    first = [env.step((k, *[p] * 4))[0] for k, p in actions]
    second = trajectory(env, actions, None)
    env.reset(seed=4)
    again = [env.step((k, *[p] * 4))[0] for k, p in actions]
    np.testing.assert_array_equal(np.array(first), np.array(again))
    assert second != trajectory(gym.make("pearl_rs/Office-v0"), actions, 4)
    # A reset without a seed continues the generator: not the seed-4 episode again.
    env.reset(seed=4)
    for k, p in actions:
        env.step((k, *[p] * 4))
    assert trajectory(env, actions, None) == second


def test_goal_is_gym_goals_rules():
    pearl, goal = gym.make("pearl_rs/Soccer-v0"), gym.make("pearl_rs/Goal-v0")
    # gym-goal's shoot parameters span the whole goal mouth; PEARL splits them.
    assert goal.action_space.spaces[2].low[0] == -goal.action_space.spaces[2].high[0]
    assert pearl.action_space.spaces[2].high[0] == 0.0
    assert goal.unwrapped.domain == pearl.unwrapped.domain == "soccer"


def test_nested_action_form_equals_flat():
    env = gym.make("pearl_rs/Soccer-v0")
    acts = random_actions(env, np.random.default_rng(2), 30)
    env.reset(seed=1)
    flat = []
    for k, p in acts:
        tup = [np.zeros(b.shape) for b in env.action_space.spaces[1:]]
        tup[k] = p
        flat.append(env.step((k, *tup))[:3])
        if flat[-1][2]:
            break
    env.reset(seed=1)
    nested = []
    for k, p in acts[: len(flat)]:
        tup = [np.zeros(b.shape) for b in env.action_space.spaces[1:]]
        tup[k] = p
        nested.append(env.step((k, tuple(tup)))[:3])
    for a, b in zip(flat, nested):
        np.testing.assert_array_equal(a[0], b[0])
        assert a[1:] == b[1:]


def test_bad_arguments_raise_naming_them():
    env = gym.make("pearl_rs/Office-v0").unwrapped
    env.reset(seed=0)
    z = np.zeros(1)
    with pytest.raises(ValueError, match="action: label 9"):
        env.step((9, z, z, z, z))
    with pytest.raises(ValueError, match="action: label -1"):
        env.step((-1, z, z, z, z))
    with pytest.raises(TypeError, match="action"):
        env.step(3)
    with pytest.raises(TypeError, match="label"):
        env.step((0.5, z, z, z, z))
    with pytest.raises(ValueError, match="takes 1 parameter"):
        env.step((1, z, np.zeros(2), z, z))
    with pytest.raises(ValueError, match="not a finite number"):
        env.step((1, z, np.array([np.nan]), z, z))
    with pytest.raises(ValueError, match="expected 5 entries"):
        env.step((1, z, z))
    with pytest.raises(TypeError, match="seed"):
        env.reset(seed="1")
    with pytest.raises(ValueError, match="seed"):
        env.reset(seed=-1)
    with pytest.raises(ValueError, match="options"):
        env.reset(seed=0, options={"nope": 1})
    with pytest.raises(ValueError, match="stream"):
        env.reset(seed=0, options={"stream": -2})
    with pytest.raises(ValueError, match="start"):
        env.reset(seed=0, options={"start": [0.5]})
    with pytest.raises(ValueError, match="domain"):
        pearl_rs.PearlEnv("chess")
    with pytest.raises(TypeError, match="domain"):
        pearl_rs.PearlEnv(3)
    with pytest.raises(ValueError, match="soccer_variant"):
        pearl_rs.PearlEnv("soccer", soccer_variant="fifa")
    with pytest.raises(ValueError, match="render_mode"):
        pearl_rs.PearlEnv("office", render_mode="human")
    # The environment still works after the refusals.
    obs, *_ = env.step((1, z, np.array([0.05]), z, z))
    assert obs.shape == (4,)
