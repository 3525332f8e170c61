"""One MP-DQN update of pearl-baselines against the authors' PyTorch code, unchanged.

Loads the authors' MultiPassPDQNAgent (agents/pdqn_multipass.py of cycraig/MP-DQN at commit
eec13eb9b4e2) with run_goal_pdqn.py's Goal defaults. It copies in the Rust agent's initial
weights and the batch written by `cargo run --release -p pearl-baselines --example
dump_update -- OUT.json`, then runs the authors' `_optimize_td_loss` six times on that batch.
Each time it prints how far the weights are from the Rust agent's after the same update,
measured against how far the update moved them. It also compares the gradients the sixth
update used: the parameter network's, read from the authors' agent, and the Q-network's,
recomputed with the first lines of `_optimize_td_loss`.

    python3 compare_update.py OUT.json PATH/TO/MP-DQN

Needs numpy and torch (CPU is enough). Exits 1 if a relative difference exceeds 1e-4.
"""
import json
import sys

import numpy as np
import torch
import torch.nn.functional as F

dump, repo = sys.argv[1], sys.argv[2]
sys.path.insert(0, repo)
from agents.pdqn_multipass import MultiPassPDQNAgent  # noqa: E402

torch.set_num_threads(1)
d = json.load(open(dump))


class Box:
    def __init__(s, n):
        s.shape = (n,)
        s.high = np.ones(n, dtype=np.float32)
        s.low = -np.ones(n, dtype=np.float32)


class Disc:
    def __init__(s, n):
        s.n = n


class Tup:
    def __init__(s, sp):
        s.spaces = sp


# The scaled spaces of run_goal_pdqn.py: 17 features, kick-to (2) and two shoots (1 each).
agent = MultiPassPDQNAgent(
    observation_space=Box(17), action_space=Tup([Disc(3), Box(2), Box(1), Box(1)]),
    batch_size=128, learning_rate_actor=1e-3, learning_rate_actor_param=1e-5,
    epsilon_steps=1000, epsilon_final=0.01, gamma=0.95, clip_grad=1., tau_actor=0.1,
    tau_actor_param=0.001, initial_memory_threshold=128, use_ornstein_noise=True,
    replay_memory_size=20000, inverting_gradients=True,
    actor_kwargs={'hidden_layers': (256,), 'output_layer_init_std': 1e-5, 'action_input_layer': 0},
    actor_param_kwargs={'hidden_layers': (256,), 'output_layer_init_std': 1e-5,
                        'squashing_function': False},
    seed=0, device='cpu')


def f(k):
    return np.array(d[k], dtype=np.float32)


def split(v, shapes):
    out, o = [], 0
    for sh in shapes:
        n = int(np.prod(sh))
        out.append(torch.tensor(v[o:o + n].reshape(sh)))
        o += n
    assert o == len(v)
    return out


Q_SHAPES = [(256, 21), (256,), (3, 256), (3,)]
X_SHAPES = [(256, 17), (256,), (4, 256), (4,)]


def q_params(net):
    return [net.layers[0].weight, net.layers[0].bias, net.layers[1].weight, net.layers[1].bias]


def x_params(net):
    o = net.action_parameters_output_layer
    return [net.layers[0].weight, net.layers[0].bias, o.weight, o.bias]


for net in (agent.actor, agent.actor_target):
    for p, v in zip(q_params(net), split(f('q0'), Q_SHAPES)):
        p.data.copy_(v)
for net in (agent.actor_param, agent.actor_param_target):
    for p, v in zip(x_params(net), split(f('x0'), X_SHAPES)):
        p.data.copy_(v)
    pt = net.action_parameters_passthrough_layer
    pt.weight.data.copy_(torch.tensor(f('pw').reshape(4, 17)))
    pt.bias.data.copy_(torch.tensor(f('pb')))

S, S2 = f('states').reshape(128, 17), f('next_states').reshape(128, 17)
P, A = f('params').reshape(128, 4), f('actions').reshape(128, 1)
R, T = f('rewards').reshape(128, 1), f('terminals').reshape(128, 1)
agent.replay_memory.sample = lambda batch_size, random_machine=None: (
    S, np.concatenate([A, P], 1), R, S2, T)
agent._step = 10 ** 6


def flat(ps, grad=False):
    return np.concatenate([(p.grad if grad else p.data).numpy().ravel() for p in ps])


worst = 0.0
q0, x0 = f('q0'), f('x0')
for k in range(1, 7):
    if k == 6:
        # The Q-network's gradient at this update: the first lines of _optimize_td_loss.
        states, next_states = torch.from_numpy(S), torch.from_numpy(S2)
        actions = torch.from_numpy(A[:, 0]).long()
        rewards, terminals = torch.from_numpy(R).squeeze(), torch.from_numpy(T).squeeze()
        with torch.no_grad():
            pred = agent.actor_target(next_states, agent.actor_param_target.forward(next_states))
            target = rewards + (1 - terminals) * agent.gamma * torch.max(pred, 1, keepdim=True)[0].squeeze()
        y = agent.actor(states, torch.from_numpy(P)).gather(1, actions.view(-1, 1)).squeeze()
        agent.actor_optimiser.zero_grad()
        F.mse_loss(y, target).backward()
        torch.nn.utils.clip_grad_norm_(agent.actor.parameters(), agent.clip_grad)
        gq = flat(q_params(agent.actor), grad=True)
    agent._optimize_td_loss()
    for name, t, r, o in (('Q', flat(q_params(agent.actor)), f(f'q{k}'), q0),
                          ('parameter', flat(x_params(agent.actor_param)), f(f'x{k}'), x0)):
        rel = np.abs(t - r).sum() / np.abs(t - o).sum()
        worst = max(worst, rel)
        print(f"update {k}, {name} network: moved by {np.abs(t - o).max():.3e} (max), "
              f"|torch - rust| max {np.abs(t - r).max():.3e}, L1 relative to the move {rel:.2e}")
for name, t, r in (('Q', gq, f('gq6')), ('parameter', flat(x_params(agent.actor_param), grad=True), f('gx6'))):
    rel = np.abs(t - r).sum() / np.abs(t).sum()
    worst = max(worst, rel)
    print(f"update 6, {name} gradient (clipped): max |torch| {np.abs(t).max():.3e}, "
          f"|torch - rust| max {np.abs(t - r).max():.3e}, L1 relative {rel:.2e}")
print(f"worst relative difference {worst:.2e}")
sys.exit(0 if worst < 1e-4 else 1)
