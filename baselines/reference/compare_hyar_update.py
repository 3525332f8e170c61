"""HyAR-TD3's updates in pearl-baselines against the authors' PyTorch code, unchanged.

Imports the authors' classes from RL_with_Action_Representation/HyAR/ of
TJU-DRL-LAB/self-supervised-rl (commit ece95621b8c4): Action_representation
(embedding/ActionRepresentation_vae.py) and TD3 (agents/P_TD3_relable.py), built with
HyAR_RL/main_embedding_goal_td3.py's Goal arguments. It copies in the Rust agent's weights and
the data written by

    cargo run --release -p pearl-baselines --example dump_hyar_update -- OUT.json

and then
  * runs the authors' `Action_representation.unsupervised_loss` (loss, a new Adam, one step)
    three times on the dumped batch, with the Rust reparameterisation draws injected;
  * reloads the initial VAE and runs the authors' `TD3.train` six times (three actor steps and
    soft updates with policy_freq 2), each on the minibatch the Rust update sampled and with
    every draw the Rust update made injected (relabelling noise, encoder draws, target-policy
    smoothing noise);
  * runs the authors' `evaluate` (HyAR_RL/main_embedding_goal_td3.py) for one episode on a
    stand-in environment that plays 16 dumped states, with the Rust actor after the sixth
    update, and compares the actions (labels and parameters) with the Rust agent's greedy ones;
  * reloads the initial VAE and runs the authors' `vae_train(train_step=12)` of that script
    (VAE steps until its stopping rule, then `get_c_rate` on 5000 samples) on the stored
    transitions, with the Rust indices and draws, and compares the steps run, the weights, the
    latent bounds and `recon_s`.
Each step it prints the loss values of both sides; the gradient the step used (read from
`.grad` when the optimiser's `step()` is called), relative to the torch one in L1; and, per
network, how far the weights are from the Rust ones after the same step, as the L1 norm of the
difference over the L1 norm of the move from the initial weights (a network that has not moved
must be equal bit for bit). For TD3 it also compares the relabelled latents the critics were
trained on and the relabelling rates (the Rust rates: the rows whose latents came out equal to
the stored ones).

    python3 compare_hyar_update.py OUT.json PATH/TO/self-supervised-rl/RL_with_Action_Representation/HyAR

(the second argument: that folder of a checkout at ece95621b8c4, e.g. extracted with `git
archive`).

Needs numpy and torch (CPU is enough); modules the authors' files import but that nothing run
here uses (matplotlib, gym, click, gym_goal, numba) are stubbed. The draws are injected by
replacing `torch.randn_like` (the only sampling call in the code run here) with a function that
returns the dumped draws in order and checks each call's shape; the replay buffers are
stand-ins whose `sample` returns the rows at the Rust indices. Losses, gradients and the
critics' inputs are observed by wrapping `torch.nn.functional.mse_loss`, the optimisers'
`step` and the critic's `forward` (each passes its arguments and result through unchanged).
Exits 1 if a relative difference exceeds 1e-4, if a relabelled latent or a greedy action's
parameter differs by more than 1e-4, or if the relabelling kept other rows, a greedy action
has another label, or vae_train ran another number of steps than the Rust code.
"""
import contextlib
import io
import json
import sys
import types
import warnings

import numpy as np
import torch
import torch.nn.functional as F

dump, repo = sys.argv[1], sys.argv[2]
sys.path.insert(0, repo)


class Stub(types.ModuleType):
    """A module whose every attribute is a new empty class."""

    def __getattr__(self, name):
        if name.startswith('__'):
            raise AttributeError(name)
        v = type(name, (), {})
        setattr(self, name, v)
        return v


# Imported at the top of the authors' files but not used by what runs here: matplotlib
# (embedding/Utils/utils.py, agents/pdqn.py), and for the Goal script's own module
# (HyAR_RL/main_embedding_goal_td3.py, for its vae_train and evaluate) gym, click, gym_goal
# and numba (agents/basis/fourier_basis.py decorates with numba.jit: the stub's jit returns
# the function unchanged).
for m in ('matplotlib', 'matplotlib.pyplot', 'gym', 'gym.spaces', 'click', 'gym_goal',
          'gym_goal.envs', 'gym_goal.envs.config', 'numba'):
    if m.split('.')[0] == 'matplotlib' or m not in sys.modules:
        sys.modules[m] = Stub(m)
sys.modules['numba'].jit = lambda *a, **k: (lambda fn: fn)
from embedding.ActionRepresentation_vae import Action_representation  # noqa: E402
from agents.P_TD3_relable import TD3  # noqa: E402
import HyAR_RL.main_embedding_goal_td3 as main  # noqa: E402

torch.set_num_threads(1)
# The authors' loss calls F.mse_loss(..., size_average=True), which torch warns is deprecated
# (it still means reduction='mean').
warnings.filterwarnings('ignore', message='size_average and reduce args will be deprecated')
d = json.load(open(dump))
SD, K, P, E, L = d['s_dim'], d['k'], d['p_dim'], d['e_dim'], d['l_dim']
B, VB = d['batch'], d['vae_batch']
LIMIT = 1e-4


def f(k):
    return np.array(d[k], dtype=np.float32)


# main_embedding_goal_td3.py: Action_representation(state_dim, action_dim=3,
# parameter_action_dim=2, reduced_action_dim=6, reduce_parameter_action_dim=6) and
# TD3(state_dim, 6, 6, max_action=1.0, discount=0.99, tau=0.005, policy_noise=0.1,
# noise_clip=0.5, policy_freq=2); vae_train(..., embed_lr=1e-4).
with contextlib.redirect_stdout(io.StringIO()):  # the VAE prints its table when built
    action_rep = Action_representation(state_dim=SD, action_dim=K, parameter_action_dim=P,
                                       reduced_action_dim=E, reduce_parameter_action_dim=L)
policy = TD3(state_dim=SD, discrete_action_dim=E, parameter_action_dim=L, max_action=1.0,
             discount=0.99, tau=0.005, policy_noise=0.1, noise_clip=0.5, policy_freq=2)
EMBED_LR = 1e-4
vae = action_rep.vae


def lin(m):
    return [m.weight, m.bias]


def heads(a, b):
    # One Rust layer of two heads: rows of `a` then rows of `b`.
    return [(a.weight, b.weight), (a.bias, b.bias)]


# Each Rust network's parameter vector, in its order (per layer W row-major, then b), as a list
# of torch parameters (or pairs of parameters stacked by rows).
VAE_PARTS = {
    'emb': [vae.embeddings],
    'enc_se': lin(vae.e0_0), 'enc_p': lin(vae.e0_1),
    'enc': lin(vae.e1) + lin(vae.e2) + heads(vae.mean, vae.log_std),
    'dec_se': lin(vae.d0_0), 'dec_z': lin(vae.d0_1),
    'dec': lin(vae.d1) + lin(vae.d2),
    'dec_c': lin(vae.parameter_action_output),
    'dec_s': lin(vae.d3) + lin(vae.delta_state_output),
}


def actor_parts(a):
    return lin(a.l1) + lin(a.l2) + heads(a.l3_1, a.l3_2)


def critic_parts(c, q):
    return lin(c.l1) + lin(c.l2) + lin(c.l3) if q == 0 else lin(c.l4) + lin(c.l5) + lin(c.l6)


def load(parts, v):
    o = 0
    for p in parts:
        for x in (p if isinstance(p, tuple) else (p,)):
            n = x.numel()
            with torch.no_grad():
                x.copy_(torch.from_numpy(v[o:o + n].reshape(x.shape)))
            o += n
    assert o == len(v), (o, len(v))


def flat(parts, grad=False):
    out = []
    for p in parts:
        for x in (p if isinstance(p, tuple) else (p,)):
            out.append((x.grad if grad else x).detach().numpy().ravel().copy())
    return np.concatenate(out)


worst = 0.0
bad = []


def rel_report(what, t, r, o):
    """|torch − rust|₁ / |torch − initial|₁ (exact equality required if nothing moved)."""
    global worst
    moved = np.abs(t - o).sum()
    diff = np.abs(t - r).sum()
    if moved == 0:
        rel = 0.0 if diff == 0 else float('inf')
    else:
        rel = diff / moved
    worst = max(worst, rel)
    print(f"  {what:<22} moved {np.abs(t - o).max():.3e} (max), |torch - rust| max "
          f"{np.abs(t - r).max():.3e}, L1 relative to the move {rel:.2e}")


def grad_report(what, t, r):
    """|torch − rust|₁ / |torch|₁ of a gradient."""
    global worst
    rel = np.abs(t - r).sum() / np.abs(t).sum()
    worst = max(worst, rel)
    print(f"  {what:<22} max |torch| {np.abs(t).max():.3e}, |torch - rust| max "
          f"{np.abs(t - r).max():.3e}, L1 relative {rel:.2e}")


def loss_report(what, t, r):
    global worst
    rel = abs(t - r) / max(abs(t), 1e-30)
    worst = max(worst, rel)
    print(f"  {what:<22} torch {t:.8e}  rust {r:.8e}  relative {rel:.2e}")


class Draws:
    """Stands in for torch.randn_like: returns the queued draws in order, checking shapes."""

    def __init__(self):
        self.queue = []

    def __call__(self, like, *args, **kwargs):
        if not self.queue:
            raise RuntimeError('an unexpected torch.randn_like call')
        name, v = self.queue.pop(0)
        if tuple(like.shape) != v.shape:
            raise RuntimeError(f'draw {name}: shape {tuple(like.shape)}, dumped {v.shape}')
        return torch.from_numpy(v).to(like.dtype)


draws = Draws()
torch.randn_like = draws
mse_seen = []
_mse = F.mse_loss


def mse_recorder(*args, **kwargs):
    out = _mse(*args, **kwargs)
    mse_seen.append(float(out.detach()))
    return out


F.mse_loss = mse_recorder

# ---- The VAE: three steps of the authors' train_step on the dumped batch. ----
print("VAE (Action_representation.unsupervised_loss: loss, a new Adam, one step)")
for name, parts in VAE_PARTS.items():
    load(parts, f(f'vae0_{name}'))
vs, vc, vds = (torch.from_numpy(f(k).reshape(VB, -1)) for k in ('vae_s', 'vae_c', 'vae_ds'))
vlab = torch.from_numpy(f('vae_labels').astype(np.int64))
v0 = {n: f(f'vae0_{n}') for n in VAE_PARTS}
for step in range(1, 4):
    draws.queue = [('eps', f(f'vae_eps{step}').reshape(VB, L))]
    total, rs, rc, kl = action_rep.unsupervised_loss(vs, vlab, vc, vds, VB, EMBED_LR)
    assert not draws.queue
    print(f"step {step}")
    for what, key, t in (('loss', 'loss', total), ('recon_s', 'recon_s', rs),
                         ('2 recon_c', 'recon_c', rc), ('0.5 KL', 'kl', kl)):
        loss_report(what, float(t), d[f'vae_{key}{step}'])
    # The gradient the step used (the authors' train_step leaves it in .grad).
    g_t = np.concatenate([flat(parts, grad=True) for parts in VAE_PARTS.values()])
    g_r = np.concatenate([f(f'vae_g{step}_{n}') for n in VAE_PARTS])
    grad_report('gradient, all weights', g_t, g_r)
    grad_report('gradient, table', flat(VAE_PARTS['emb'], grad=True), f(f'vae_g{step}_emb'))
    t_all, r_all, o_all = [], [], []
    for name, parts in VAE_PARTS.items():
        t, r = flat(parts), f(f'vae{step}_{name}')
        rel_report(name, t, r, v0[name])
        t_all.append(t), r_all.append(r), o_all.append(v0[name])
    rel_report('VAE, all weights', np.concatenate(t_all), np.concatenate(r_all),
               np.concatenate(o_all))

# ---- TD3: six updates of the authors' TD3.train. ----
print("TD3 (P_TD3_relable.TD3.train: relabelling, critics, every 2nd update the actor and "
      "the soft updates)")
for name, parts in VAE_PARTS.items():
    load(parts, f(f'vae0_{name}'))
NETS = {
    'actor': (lambda: actor_parts(policy.actor), 'actor'),
    'critic Q1': (lambda: critic_parts(policy.critic, 0), 'critic0'),
    'critic Q2': (lambda: critic_parts(policy.critic, 1), 'critic1'),
    'target actor': (lambda: actor_parts(policy.actor_target), 'actor_t'),
    'target critic Q1': (lambda: critic_parts(policy.critic_target, 0), 'critic0_t'),
    'target critic Q2': (lambda: critic_parts(policy.critic_target, 1), 'critic1_t'),
}
for what, (parts, key) in NETS.items():
    load(parts(), f(f'td0_{key}'))
td0 = {key: f(f'td0_{key}') for _, key in NETS.values()}
S, S2, DS = (f(k).reshape(B, SD) for k in ('td_s', 'td_s2', 'td_ds'))
C, DE, PE = f('td_c').reshape(B, P), f('td_de').reshape(B, E), f('td_pe').reshape(B, L)
LAB, R, ND = f('td_labels').reshape(B, 1), f('td_r').reshape(B, 1), f('td_nd').reshape(B, 1)
cr = f('c_rate').reshape(L, 2)
# As get_c_rate returns them: per dimension [up, down], numpy float32; recon_s a float32 array.
c_rate = [[cr[j, 0], cr[j, 1]] for j in range(L)]
recon_s = np.array(d['recon_s'], dtype=np.float32)
print(f"(the stored latents' state-change errors nearest the relabelling limit are "
      f"{d['limit_margin']:.2e} apart relative to it)")


class Batch:
    """The replay buffer: sample() returns the rows the Rust update drew."""
    idx = None

    def sample(self, batch_size):
        assert batch_size == B
        i = self.idx
        t = torch.FloatTensor
        # state, discrete_action, parameter_action, all_parameter_action (unused by train),
        # discrete_emb, parameter_emb, next_state, state_next_state, reward, not_done
        return (t(S[i]), t(LAB[i]), t(C[i]), t(C[i]), t(DE[i]), t(PE[i]), t(S2[i]), t(DS[i]),
                t(R[i]), t(ND[i]))


batch = Batch()
critic_inputs = []
_critic_forward = policy.critic.forward


def critic_recorder(state, de, pe):
    critic_inputs.append((de.detach().numpy().copy(), pe.detach().numpy().copy()))
    return _critic_forward(state, de, pe)


policy.critic.forward = critic_recorder
# The gradients each optimiser steps along, read when its step() is called.
grads_seen = {}


def step_recorder(opt, name, parts):
    step = opt.step

    def recorded(*args, **kwargs):
        grads_seen[name] = parts()
        return step(*args, **kwargs)
    opt.step = recorded


step_recorder(policy.critic_optimizer, 'critic',
              lambda: (flat(critic_parts(policy.critic, 0), grad=True),
                       flat(critic_parts(policy.critic, 1), grad=True)))
step_recorder(policy.actor_optimizer, 'actor', lambda: flat(actor_parts(policy.actor), grad=True))
for u in range(1, 7):
    batch.idx = f(f'idx{u}').astype(np.int64)
    sm = f(f'smooth{u}').reshape(B, E + L)
    draws.queue = [('discrete relabelling noise', f(f'd_noise{u}').reshape(B, E)),
                   # Action_representation.vae's forward draws its own latent to decode; train
                   # uses only its mean and std, so any value serves (the Rust code draws none).
                   ('VAE forward latent (unused)', np.zeros((B, L), dtype=np.float32)),
                   ('parameter relabelling encoder draw', f(f'z_noise{u}').reshape(B, L)),
                   ('smoothing noise, discrete', np.ascontiguousarray(sm[:, :E])),
                   ('smoothing noise, parameter', np.ascontiguousarray(sm[:, E:]))]
    mse_seen.clear(), critic_inputs.clear(), grads_seen.clear()
    d_rate, p_rate = policy.train(batch, action_rep, c_rate, recon_s, B)
    assert not draws.queue and len(mse_seen) == 2 and len(critic_inputs) == 1
    print(f"update {u}" + (" (actor step and soft updates)" if u % 2 == 0 else ""))
    de_t, pe_t = critic_inputs[0]
    de_r, pe_r = f(f'de2_{u}').reshape(B, E), f(f'pe2_{u}').reshape(B, L)
    i = batch.idx
    r_d = np.all(de_r == DE[i], axis=1).mean()
    r_p = np.all(pe_r == PE[i], axis=1).mean()
    print(f"  stored latents kept: discrete torch {d_rate:.4f} rust {r_d:.4f}, "
          f"parameter torch {p_rate:.4f} rust {r_p:.4f}")
    if abs(d_rate - r_d) > 0 or abs(p_rate - r_p) > 0:
        bad.append(f"update {u}: the relabelling kept other rows")
    for what, t, r in (('relabelled e', de_t, de_r), ('relabelled z', pe_t, pe_r)):
        dm = np.abs(t - r).max()
        print(f"  {what:<22} |torch - rust| max {dm:.3e}")
        if dm > LIMIT:
            bad.append(f"update {u}: {what} differs by {dm:.3e}")
    loss_report('critic Q1 loss', mse_seen[0], d[f'critic_loss1_{u}'])
    loss_report('critic Q2 loss', mse_seen[1], d[f'critic_loss2_{u}'])
    grad_report('critic Q1 gradient', grads_seen['critic'][0], f(f'g_critic0_{u}'))
    grad_report('critic Q2 gradient', grads_seen['critic'][1], f(f'g_critic1_{u}'))
    if u % 2 == 0:
        grad_report('actor gradient', grads_seen['actor'], f(f'g_actor_{u}'))
    elif 'actor' in grads_seen:
        bad.append(f"update {u}: the authors' code took an actor step")
    for what, (parts, key) in NETS.items():
        rel_report(what, flat(parts()), f(f'td{u}_{key}'), td0[key])

# ---- Greedy actions: the authors' evaluate() on a stand-in environment. ----
print("greedy actions (main_embedding_goal_td3.evaluate: actor, bounds, nearest embedding, "
      "decoder)")
load(actor_parts(policy.actor), f('td6_actor'))
AS = f('act_s').reshape(-1, SD)


class Env:
    """Plays the dumped states in turn and records the actions it is given."""

    def __init__(self):
        self.t, self.actions = 0, []

    def reset(self):
        self.t = 0
        return AS[0], 0

    def step(self, action):
        self.actions.append(action)
        self.t += 1
        done = self.t == len(AS)
        return (AS[min(self.t, len(AS) - 1)], self.t), 0.0, done, {}


env = Env()
with contextlib.redirect_stdout(io.StringIO()):
    main.evaluate(env, policy, action_rep, c_rate, episodes=1)
lab_r, par_r = f('act_labels').astype(int), f('act_params').reshape(-1, P)
lab_t = np.array([int(a) for a, _ in env.actions])
par_t = np.zeros_like(par_r)
for i, (a, ps) in enumerate(env.actions):
    v = np.atleast_1d(np.asarray(ps[int(a)], dtype=np.float32))
    par_t[i, :len(v)] = v
same = int((lab_t == lab_r).sum())
print(f"  labels equal in {same} of {len(AS)} states (labels used: {sorted(set(lab_r.tolist()))}); "
      f"parameters |torch - rust| max {np.abs(par_t - par_r).max():.3e}")
if same != len(AS):
    bad.append("greedy actions: other labels")
if np.abs(par_t - par_r).max() > LIMIT:
    bad.append("greedy actions: other parameters")

# ---- The authors' vae_train (steps with the stopping rule, then get_c_rate). ----
print("main_embedding_goal_td3.vae_train(train_step=%d): VAE steps until the stopping rule, "
      "then get_c_rate on 5000 samples" % d['vt_steps'])
for name, parts in VAE_PARTS.items():
    load(parts, f(f'vae0_{name}'))
run = d['vt_run']
VI, VE = f('vt_idx').astype(np.int64).reshape(run, VB), f('vt_eps').reshape(run, VB, L)
CI = f('cr_idx').astype(np.int64)


class Buffer:
    """The embedding buffer: the stored rows, sampled at the Rust indices."""

    def __init__(self):
        self.steps = 0

    def sample(self, batch_size):
        if batch_size == VB:
            if self.steps == run:
                raise RuntimeError(f'the authors\' vae_train runs more than {run} steps')
            i = VI[self.steps]
            self.steps += 1
            draws.queue.append(('reparameterisation', VE[self.steps - 1]))
        else:
            assert batch_size == len(CI)
            i = CI
            # get_c_rate: the VAE forward's latent (decoded, for recon_s), then the sample.
            draws.queue += [('get_c_rate forward latent', f('cr_dec').reshape(-1, L)),
                            ('get_c_rate latent sample', f('cr_z').reshape(-1, L))]
        t = torch.FloatTensor
        return (t(S[i]), t(LAB[i]), t(C[i]), t(C[i]), t(DE[i]), t(PE[i]), t(S2[i]), t(DS[i]),
                t(R[i]), t(ND[i]))


buf = Buffer()
draws.queue = []
with contextlib.redirect_stdout(io.StringIO()):
    c_t, rs_t = main.vae_train(action_rep=action_rep, train_step=d['vt_steps'],
                               replay_buffer=buf, batch_size=VB, save_dir=None,
                               vae_save_model=False, embed_lr=EMBED_LR)
assert not draws.queue
print(f"  steps run: torch {buf.steps}, rust {run}")
if buf.steps != run:
    bad.append("vae_train: another number of steps")
t_all = np.concatenate([flat(parts) for parts in VAE_PARTS.values()])
rel_report('VAE, all weights', t_all, np.concatenate([f(f'vt_{n}') for n in VAE_PARTS]),
           np.concatenate([v0[n] for n in VAE_PARTS]))
c_t = np.array(c_t, dtype=np.float64)
c_r = f('cr_c_rate').reshape(L, 2).astype(np.float64)
rel = np.abs(c_t - c_r).max() / (c_t[:, 0] - c_t[:, 1]).min()
worst = max(worst, rel)
print(f"  c_rate (up, down) |torch - rust| max {np.abs(c_t - c_r).max():.3e}, relative to the "
      f"narrowest range {rel:.2e}")
loss_report('recon_s', float(rs_t), d['cr_recon_s'])

print(f"worst relative difference {worst:.2e}")
for b in bad:
    print(b)
sys.exit(0 if worst < LIMIT and not bad else 1)
