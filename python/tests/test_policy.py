"""pearl_rs.Policy: load and act equal `pearl rollout`."""

import struct

import gymnasium as gym
import pytest

import pearl_rs
from conftest import run_pearl

FNV_OFFSET, FNV_PRIME = 0xCBF29CE484222325, 0x100000001B3


def fnv(h, data):
    for b in data:
        h = ((h ^ b) * FNV_PRIME) & 0xFFFFFFFFFFFFFFFF
    return h


def rollout_line(pearl_bin, path, episodes, seed, fixed=False):
    args = ["rollout", str(path), "--episodes", str(episodes), "--seed", str(seed)]
    line = run_pearl(pearl_bin, *(args + (["--fixed"] if fixed else []))).strip()
    fields = dict(kv.split("=") for kv in line.split())
    return int(fields["episodes"]), int(fields["successes"]), int(fields["steps"]), int(fields["checksum"], 16)


@pytest.fixture(scope="module", params=[("office", "flexible", 1500), ("soccer", "uniform", 300),
                                        ("pinball", "uniform", 200)])
def trained(request, tmp_path_factory):
    domain, variant, episodes = request.param
    out = tmp_path_factory.mktemp(domain) / "run"
    pearl_rs.train(domain=domain, variant=variant, trials=1, episodes=episodes, out=out,
                   threads=1, no_plot=True, quiet=True)
    return domain, out / "trial_0" / "policy.bin"


def python_rollout(policy, episodes, seed, fixed=False):
    """pearl rollout's loop, written with the Gymnasium environment and Policy.act."""
    noise, variant, kick = policy.options
    env_id = {"office": "Office", "pinball": "Pinball", "transport": "Transport"}.get(policy.domain)
    if env_id is None:
        env = gym.make("pearl_rs/Soccer-v0" if variant == "pearl" else "pearl_rs/Goal-v0", noise=noise, kick_to=kick)
    elif env_id == "Pinball":
        env = gym.make("pearl_rs/Pinball-v0")
    else:
        env = gym.make(f"pearl_rs/{env_id}-v0", noise=noise)
    n = env.action_space.spaces[0].n
    policy.seed(seed)
    h, successes, steps = FNV_OFFSET, 0, 0
    for e in range(episodes):
        # The first reset starts rollout's environment stream; the others continue it.
        obs, _ = env.reset(seed=seed, options={"stream": 4}) if e == 0 else env.reset()
        success = False
        for _ in range(policy.horizon):
            label, params = policy.act(obs.tolist(), fixed=fixed)
            h = fnv(h, bytes([label]) + b"".join(struct.pack("<d", p) for p in params))
            tup = [b.low.copy() for b in env.action_space.spaces[1:]]
            tup[label] = params
            obs, _, term, trunc, info = env.step((label, *tup))
            steps += 1
            success |= info["success"]
            if term or trunc:
                break
        successes += success
    assert n >= 1
    return episodes, successes, steps, h


@pytest.mark.parametrize("fixed", [False, True])
def test_act_equals_pearl_rollout(pearl_bin, trained, fixed):
    domain, path = trained
    policy = pearl_rs.Policy.load(path)
    assert policy.domain == domain
    cli = rollout_line(pearl_bin, path, 30, 2, fixed)
    assert policy.rollout(30, 2, fixed) == cli
    assert python_rollout(policy, 30, 2, fixed) == cli


def test_policy_round_trips_and_refuses_bad_input(trained, tmp_path):
    _, path = trained
    p = pearl_rs.Policy.load(path)
    q = pearl_rs.Policy.from_bytes(p.to_bytes())
    assert p.to_bytes() == path.read_bytes() == q.to_bytes()
    assert "Policy(" in repr(p) and p.num_leaves >= 1
    # Trained without plus.stuck_escape: a version-3 blob whose rollout is the plain greedy one.
    assert p.stuck_escape is False
    with pytest.raises(OSError, match="path"):
        pearl_rs.Policy.load(tmp_path / "missing.bin")
    with pytest.raises(ValueError, match="not a valid policy blob"):
        pearl_rs.Policy.from_bytes(b"PRLP not really")
    flipped = bytearray(path.read_bytes())
    flipped[len(flipped) // 2] ^= 0x10
    with pytest.raises(ValueError, match="not a valid policy blob"):
        pearl_rs.Policy.from_bytes(bytes(flipped))
    with pytest.raises(ValueError, match="obs"):
        p.act([0.1])
    with pytest.raises(ValueError, match="obs"):
        p.act([float("nan")] * p.n_vars)
    with pytest.raises(TypeError):
        p.act("abcd")
    with pytest.raises(ValueError, match="episodes"):
        p.rollout(0)
    with pytest.raises(ValueError, match="episodes"):
        p.rollout(-3)
    with pytest.raises(TypeError, match="episodes"):
        p.rollout("ten")
    with pytest.raises(ValueError, match="seed"):
        p.seed(-1)
    with pytest.raises(TypeError, match="seed"):
        p.seed(1.5)
    with pytest.raises(ValueError, match="seed"):
        p.rollout(5, 2**64)
