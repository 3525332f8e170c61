//! MP-DQN (Bester, James and Konidaris 2019) and P-DQN (Xiong et al. 2018) as the authors'
//! `agents/pdqn.py` and `agents/pdqn_multipass.py` compute them.
//!
//! Two networks (the authors call the Q-network `actor` and the parameter network
//! `actor_param`):
//! * the parameter network `x(s)` gives every action's parameters at once, plus a frozen linear
//!   *passthrough* from the state ([`InitMode`]);
//! * the Q-network `Q(s, x)` takes the state and the parameters and gives one value per action.
//!   With `multipass` the batch is stacked `K` times; copy `k` keeps only action `k`'s
//!   parameters (the others 0) and only `Q_k` of copy `k` is read: one forward of `K·B` rows.
//!   Here the copies share the state's part of the first layer, computed once, and only
//!   `Q_k` of copy `k` is computed in the output layer (exact in real arithmetic,
//!   checked against the stacked computation by the tests).
//!
//! One update per stored transition once `max(batch, learning_starts)` are stored:
//! 1. target `y = r + γ(1 − terminal)·maxₐ Q′(s′, x′(s′))`; MSE of `Q(s, x_stored)` at the taken
//!    action; Adam on the Q-network after gradient-norm clipping;
//! 2. with the updated Q-network, `δ = ∂/∂x [mean_b Σₐ Q(s, x(s))]`, scaled by *inverting
//!    gradients* (Hausknecht and Stone 2016): a component pointing up is multiplied by
//!    `(1 − x)/2`, one pointing down by `(x + 1)/2` (parameters live in `[−1, 1]`); the
//!    parameter network descends `−δ·∂x/∂θ`, clipped, with Adam;
//! 3. Polyak updates of both targets.
//!
//! Exploration: ε-greedy over the actions (linear over episodes) with Ornstein–Uhlenbeck noise
//! added to the chosen action's parameters (or uniform parameters for a random action without
//! OU noise). The agent's generator draws, in order: per decision one uniform for ε, then the
//! random action, then the OU normals; per update the batch indices.

use pearl_core::rng::Pcg32;

use crate::config::{InitMode, MpdqnConfig};
use crate::gemm::{Mat, gemm};
use crate::nn::{Activation, Adam, Init, Mlp, Tape, clip_grad_norm};
use crate::noise::{OuNoise, epsilon};
use crate::replay::{Batch, Replay};

/// The frozen passthrough layer `x₀(s) = W·s + b` (`action_parameters_passthrough_layer`).
#[derive(Clone, Debug, PartialEq)]
pub struct Passthrough {
    /// `param_dim × obs_dim`, row-major.
    pub weight: Vec<f32>,
    /// `param_dim`.
    pub bias: Vec<f32>,
}

impl Passthrough {
    /// All zero.
    pub fn zero(obs_dim: usize, param_dim: usize) -> Self {
        Passthrough {
            weight: vec![0.0; obs_dim * param_dim],
            bias: vec![0.0; param_dim],
        }
    }

    /// The authors' hand-crafted Goal policy in the scaled spaces (`run_goal_pdqn.py` with
    /// `scale_actions = True`): kick-to's `x` from the ball's `x` and the keeper-ball vector's
    /// `x`, kick-to's `y` from the ball's `y` and that vector's `y`; each shoot a constant aim.
    pub fn goal_authors() -> Self {
        let mut p = Passthrough::zero(17, 4);
        let kick = [
            [-0.375, 0.5, 0.0, 0.0625, 0.0],
            [0.0, 0.0, 0.833_333_3, 0.0, 0.111_111_11],
        ];
        for (row, k) in kick.iter().enumerate() {
            for (j, &col) in [10, 11, 14, 15].iter().enumerate() {
                p.weight[row * 17 + col] = k[j + 1];
            }
            p.bias[row] = k[0];
        }
        // shoot_goal_left_weights[1] and shoot_goal_right_weights[1] are 0: bias only.
        p.bias[2] = 0.857_346_65;
        p.bias[3] = -0.857_346_65;
        p
    }

    /// `InitMode::Random`: PyTorch's default `nn.Linear` draw.
    pub fn random(obs_dim: usize, param_dim: usize, rng: &mut Pcg32) -> Self {
        let mut net = Mlp::new(
            &[obs_dim, param_dim.max(1)],
            Activation::Identity,
            Activation::Identity,
        );
        net.init_layer(0, Init::TorchDefault, rng);
        let w = net.params[net.weight_range(0)].to_vec();
        let b = net.params[net.bias_range(0)].to_vec();
        Passthrough {
            weight: w[..obs_dim * param_dim].to_vec(),
            bias: b[..param_dim].to_vec(),
        }
    }

    /// `out[b] += W·s[b] + bias` over `batch` rows.
    fn add(&self, s: &[f32], obs_dim: usize, out: &mut [f32]) {
        let p = self.bias.len();
        if p == 0 {
            return;
        }
        for (row, srow) in out.chunks_exact_mut(p).zip(s.chunks_exact(obs_dim)) {
            for (j, o) in row.iter_mut().enumerate() {
                let w = &self.weight[j * obs_dim..(j + 1) * obs_dim];
                let mut acc = self.bias[j];
                for (&wi, &si) in w.iter().zip(srow) {
                    acc += wi * si;
                }
                *o += acc;
            }
        }
    }
}

/// Why an agent cannot be built.
#[derive(Clone, Debug, PartialEq)]
pub enum AgentError {
    /// The configuration's `init` needs a domain it is not given (`"authors"` exists for gym-goal
    /// only).
    Init(String),
    /// The action space has no action.
    NoActions,
}

impl core::fmt::Display for AgentError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            AgentError::Init(m) => write!(f, "{m}"),
            AgentError::NoActions => write!(f, "the action space has no action"),
        }
    }
}

impl std::error::Error for AgentError {}

/// The generator streams of one trial (with the trial's seed, [`Pcg32::from_seed_stream`]).
pub mod streams {
    /// Network and passthrough initialisation.
    pub const INIT: u64 = 0x6d70_0001;
    /// The agent's exploration and replay sampling.
    pub const AGENT: u64 = 0x6d70_0002;
    /// The training environment.
    pub const ENV: u64 = 0x6d70_0003;
    /// The evaluation environment.
    pub const EVAL: u64 = 0x6d70_0004;
}

/// An MP-DQN / P-DQN agent with every buffer it needs.
#[derive(Clone, Debug)]
pub struct Mpdqn {
    cfg: MpdqnConfig,
    obs_dim: usize,
    param_sizes: Vec<usize>,
    /// `offsets[a]..offsets[a + 1]` are action `a`'s parameters.
    offsets: Vec<usize>,
    param_dim: usize,
    /// The Q-network.
    pub q: Mlp,
    q_target: Mlp,
    /// The parameter network (without the passthrough).
    pub x: Mlp,
    x_target: Mlp,
    /// The frozen passthrough.
    pub passthrough: Passthrough,
    q_adam: Adam,
    x_adam: Adam,
    q_grad: Vec<f32>,
    x_grad: Vec<f32>,
    q_tape: Tape,
    x_tape: Tape,
    qt_tape: Tape,
    xt_tape: Tape,
    act_q_tape: Tape,
    act_x_tape: Tape,
    batch: Batch,
    q_in: Vec<f32>,
    xs: Vec<f32>,
    dq: Vec<f32>,
    dq_in: Vec<f32>,
    dx: Vec<f32>,
    targets: Vec<f32>,
    act_params: Vec<f32>,
    act_q_in: Vec<f32>,
    mp: MpLayer0,
    replay: Replay,
    noise: OuNoise,
    rng: Pcg32,
    epsilon: f64,
    episodes_done: u64,
    steps: u64,
    updates: u64,
}

/// The result of [`Mpdqn::losses`]: the two losses of one update at the current weights.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Losses {
    /// The Q-network's MSE.
    pub q: f32,
    /// `−mean_b Σₐ Q(s, x(s))`.
    pub param: f32,
}

/// The Q-network's first layer under multi-pass, computed once for the state and per copy for
/// the parameters: copy `a` of row `b` has pre-activation
/// `W_s·s_b + b + Σ_{j ∈ a} x_bj·W_j` (`W_s` the state's columns, `W_j` parameter `j`'s column),
/// the same value as the stacked `K·B × (S + P)` product with zeros (exact in real arithmetic;
/// in `f32` the sums are ordered differently), at about a `K`-th of its cost.
#[derive(Clone, Debug)]
struct MpLayer0 {
    /// `B × H`: `W_s·s + b`.
    base: Vec<f32>,
    /// `P × H`: the parameter columns of `W`, contiguous.
    wx: Vec<f32>,
    /// `B × H`: the layer's output gradient summed over the copies.
    dsum: Vec<f32>,
    /// `H × S`: the gradient of `W_s`.
    gws: Vec<f32>,
    /// `H`: one parameter column's gradient.
    gcol: Vec<f32>,
    /// `B × K`: `Q_a` of copy `a`, row by row (one pass: the network's output).
    qout: Vec<f32>,
    /// `K·B × H_last`: the loss gradient at the last hidden activation.
    dh: Vec<f32>,
}

impl MpLayer0 {
    fn new(
        batch: usize,
        obs_dim: usize,
        param_dim: usize,
        hidden: usize,
        last: usize,
        k: usize,
    ) -> Self {
        MpLayer0 {
            qout: vec![0.0; batch * k],
            dh: vec![0.0; k * batch * last],
            base: vec![0.0; batch * hidden],
            wx: vec![0.0; param_dim * hidden],
            dsum: vec![0.0; batch * hidden],
            gws: vec![0.0; hidden * obs_dim],
            gcol: vec![0.0; hidden],
        }
    }
}

/// The Q-values (`n × K`, row `b` holding `Q_a(s_b, ·)` for each `a`) over `n` states `s` with
/// all parameters `x`: multi-pass (`K·n` rows, copy `a` seeing only action `a`'s parameters,
/// and only its output `a` computed) or one pass (`n` rows, `qin` the input buffer).
#[allow(clippy::too_many_arguments)]
fn q_forward<'m>(
    net: &Mlp,
    tape: &mut Tape,
    mp: &'m mut MpLayer0,
    qin: &mut [f32],
    multipass: bool,
    s: &[f32],
    x: &[f32],
    n: usize,
    o: usize,
    offsets: &[usize],
) -> &'m [f32] {
    let k = offsets.len() - 1;
    let p = offsets[k];
    let w_in = o + p;
    if !multipass {
        for b in 0..n {
            let row = &mut qin[b * w_in..(b + 1) * w_in];
            row[..o].copy_from_slice(&s[b * o..(b + 1) * o]);
            row[o..].copy_from_slice(&x[b * p..(b + 1) * p]);
        }
        mp.qout[..n * k].copy_from_slice(net.forward(&qin[..n * w_in], n, tape));
        return &mp.qout[..n * k];
    }
    let h = net.sizes()[1];
    let w = &net.params[net.weight_range(0)];
    let bias = &net.params[net.bias_range(0)];
    let base = &mut mp.base[..n * h];
    for row in base.chunks_exact_mut(h) {
        row.copy_from_slice(bias);
    }
    gemm(
        n,
        o,
        h,
        1.0,
        Mat::N(&s[..n * o]),
        Mat::TCols(w, w_in, 0),
        1.0,
        base,
    );
    for j in 0..p {
        for (r, v) in mp.wx[j * h..(j + 1) * h].iter_mut().enumerate() {
            *v = w[r * w_in + o + j];
        }
    }
    let pre = net.layer0_preactivation(tape, k * n);
    for a in 0..k {
        for b in 0..n {
            let row = &mut pre[(a * n + b) * h..(a * n + b + 1) * h];
            let base = &mp.base[b * h..(b + 1) * h];
            let (j0, j1) = (offsets[a], offsets[a + 1]);
            if j0 == j1 {
                row.copy_from_slice(base);
                continue;
            }
            // The first parameter's term fused with the copy of the state's part.
            let xv = x[b * p + j0];
            for ((r, &u), &wv) in row.iter_mut().zip(base).zip(&mp.wx[j0 * h..(j0 + 1) * h]) {
                *r = u + xv * wv;
            }
            for j in j0 + 1..j1 {
                let xv = x[b * p + j];
                for (r, &wv) in row.iter_mut().zip(&mp.wx[j * h..(j + 1) * h]) {
                    *r += xv * wv;
                }
            }
        }
    }
    // The output layer: only Q_a of copy a.
    let last = net.layers() - 1;
    let hl = net.sizes()[last];
    let hidden = net.forward_hidden_after_layer0(tape);
    let (wl, bl) = (
        &net.params[net.weight_range(last)],
        &net.params[net.bias_range(last)],
    );
    for a in 0..k {
        let wa = &wl[a * hl..(a + 1) * hl];
        for b in 0..n {
            mp.qout[b * k + a] = dot(&hidden[(a * n + b) * hl..(a * n + b + 1) * hl], wa) + bl[a];
        }
    }
    &mp.qout[..n * k]
}

/// The backward pass of the last [`q_forward`] for the gradient `dout` of its Q-values
/// (`n × K`, as [`q_forward`] returns them): adds the
/// parameter gradient to `grads` when given and writes `∂/∂x` (`n × P`, each action's
/// parameters from the rows that carry them) to `dx` when given.
#[allow(clippy::too_many_arguments)]
fn q_backward(
    net: &Mlp,
    tape: &mut Tape,
    mp: &mut MpLayer0,
    multipass: bool,
    dout: &[f32],
    s: &[f32],
    x: &[f32],
    n: usize,
    o: usize,
    offsets: &[usize],
    mut grads: Option<&mut [f32]>,
    dx: Option<&mut [f32]>,
) {
    let k = offsets.len() - 1;
    let p = offsets[k];
    let w_in = o + p;
    if !multipass {
        net.backward_cols(tape, dout, grads, dx.map(|d| (d, o..w_in)));
        return;
    }
    let h = net.sizes()[1];
    // The output layer: dout (n × K) reaches only output a of copy a.
    let last = net.layers() - 1;
    let hl = net.sizes()[last];
    let (wr_l, br_l) = (net.weight_range(last), net.bias_range(last));
    let wl = &net.params[wr_l.clone()];
    if let Some(g) = grads.as_deref_mut() {
        let hidden = net.last_hidden(&*tape);
        for a in 0..k {
            let hrow = a * n;
            let mut gb = 0.0;
            let gw = &mut g[wr_l.start + a * hl..wr_l.start + (a + 1) * hl];
            for b in 0..n {
                let d = dout[b * k + a];
                for (u, &v) in gw
                    .iter_mut()
                    .zip(&hidden[(hrow + b) * hl..(hrow + b + 1) * hl])
                {
                    *u += d * v;
                }
                gb += d;
            }
            g[br_l.start + a] += gb;
        }
    }
    for a in 0..k {
        let wa = &wl[a * hl..(a + 1) * hl];
        for b in 0..n {
            let d = dout[b * k + a];
            for (u, &v) in mp.dh[(a * n + b) * hl..(a * n + b + 1) * hl]
                .iter_mut()
                .zip(wa)
            {
                *u = d * v;
            }
        }
    }
    let d0 = net.backward_hidden_to_layer0(tape, &mp.dh[..k * n * hl], grads.as_deref_mut());
    if let Some(g) = grads {
        let (wr, br) = (net.weight_range(0), net.bias_range(0));
        let dsum = &mut mp.dsum[..n * h];
        dsum.copy_from_slice(&d0[..n * h]);
        for a in 1..k {
            for (u, &v) in dsum.iter_mut().zip(&d0[a * n * h..(a + 1) * n * h]) {
                *u += v;
            }
        }
        gemm(
            h,
            n,
            o,
            1.0,
            Mat::T(dsum),
            Mat::N(&s[..n * o]),
            0.0,
            &mut mp.gws,
        );
        let gw = &mut g[wr];
        for r in 0..h {
            for (u, &v) in gw[r * w_in..r * w_in + o]
                .iter_mut()
                .zip(&mp.gws[r * o..(r + 1) * o])
            {
                *u += v;
            }
        }
        for a in 0..k {
            for j in offsets[a]..offsets[a + 1] {
                mp.gcol.fill(0.0);
                for b in 0..n {
                    let xv = x[b * p + j];
                    let d = &d0[(a * n + b) * h..(a * n + b + 1) * h];
                    for (u, &v) in mp.gcol.iter_mut().zip(d) {
                        *u += v * xv;
                    }
                }
                for (r, &v) in mp.gcol.iter().enumerate() {
                    gw[r * w_in + o + j] += v;
                }
            }
        }
        let gb = &mut g[br];
        for row in mp.dsum[..n * h].chunks_exact(h) {
            for (u, &v) in gb.iter_mut().zip(row) {
                *u += v;
            }
        }
    }
    if let Some(dx) = dx {
        for a in 0..k {
            for j in offsets[a]..offsets[a + 1] {
                let wj = &mp.wx[j * h..(j + 1) * h];
                for b in 0..n {
                    let d = &d0[(a * n + b) * h..(a * n + b + 1) * h];
                    dx[b * p + j] = dot(d, wj);
                }
            }
        }
    }
}

/// A dot product in eight lanes (so that it vectorises), the lanes summed pairwise.
fn dot(a: &[f32], b: &[f32]) -> f32 {
    let mut acc = [0.0f32; 8];
    let (ca, cb) = (a.chunks_exact(8), b.chunks_exact(8));
    let tail: f32 = ca
        .remainder()
        .iter()
        .zip(cb.remainder())
        .map(|(x, y)| x * y)
        .sum();
    for (x, y) in ca.zip(cb) {
        for l in 0..8 {
            acc[l] += x[l] * y[l];
        }
    }
    ((acc[0] + acc[4]) + (acc[1] + acc[5])) + ((acc[2] + acc[6]) + (acc[3] + acc[7])) + tail
}

impl Mpdqn {
    /// An agent for observations of `obs_dim` values (scaled to `[−1, 1]`) and actions with
    /// `param_sizes[a]` parameters each, initialised from generator stream
    /// [`streams::INIT`] and exploring from [`streams::AGENT`] of `seed`. `goal` says whether the
    /// domain is gym-goal (which `init = "authors"` needs).
    ///
    /// # Errors
    /// [`AgentError`] for an `init` the domain lacks, or no action.
    pub fn new(
        cfg: &MpdqnConfig,
        obs_dim: usize,
        param_sizes: &[usize],
        goal: bool,
        seed: u64,
    ) -> Result<Self, AgentError> {
        if param_sizes.is_empty() {
            return Err(AgentError::NoActions);
        }
        let k = param_sizes.len();
        let mut offsets = vec![0];
        for &s in param_sizes {
            offsets.push(offsets[offsets.len() - 1] + s);
        }
        let param_dim = offsets[k];
        let mut init_rng = Pcg32::from_seed_stream(seed, streams::INIT);
        let mut qs = vec![obs_dim + param_dim];
        qs.extend_from_slice(&cfg.hidden);
        qs.push(k);
        let mut q = Mlp::new(&qs, Activation::Relu, Activation::Identity);
        q.init(Some(cfg.q_output_std as f32), &mut init_rng);
        let mut xs_sizes = vec![obs_dim];
        xs_sizes.extend_from_slice(&cfg.hidden);
        // A domain without parameters still gets a one-wide output so that the layer exists;
        // nothing reads it.
        xs_sizes.push(param_dim.max(1));
        let mut x = Mlp::new(&xs_sizes, Activation::Relu, Activation::Identity);
        x.init(Some(cfg.param_output_std as f32), &mut init_rng);
        let passthrough = match cfg.init {
            InitMode::Authors if goal && obs_dim == 17 && param_sizes == [2, 1, 1] => {
                Passthrough::goal_authors()
            }
            InitMode::Authors => {
                return Err(AgentError::Init(
                    "`init = \"authors\"` is the authors' hand-crafted passthrough for gym-goal \
                     only; use `init = \"zero\"` or `\"random\"` (the PEARL paper's protocol)"
                        .into(),
                ));
            }
            InitMode::Zero => Passthrough::zero(obs_dim, param_dim),
            InitMode::Random => Passthrough::random(obs_dim, param_dim, &mut init_rng),
        };
        let b = cfg.batch_size;
        let kb = if cfg.multipass { k * b } else { b };
        let ka = if cfg.multipass { k } else { 1 };
        let qin_w = obs_dim + param_dim;
        Ok(Mpdqn {
            obs_dim,
            param_sizes: param_sizes.to_vec(),
            offsets,
            param_dim,
            q_target: q.clone(),
            x_target: x.clone(),
            q_adam: Adam::new(q.len(), cfg.lr_q as f32),
            x_adam: Adam::new(x.len(), cfg.lr_param as f32),
            q_grad: vec![0.0; q.len()],
            x_grad: vec![0.0; x.len()],
            q_tape: q.tape(kb),
            x_tape: x.tape(b),
            qt_tape: q.tape(kb),
            xt_tape: x.tape(b),
            act_q_tape: q.tape(ka),
            act_x_tape: x.tape(1),
            batch: Batch::new(b, obs_dim, param_dim),
            q_in: vec![0.0; b * qin_w],
            xs: vec![0.0; b * param_dim],
            dq: vec![0.0; kb * k],
            dq_in: vec![0.0; b * param_dim],
            dx: vec![0.0; b * param_dim.max(1)],
            targets: vec![0.0; b],
            act_params: vec![0.0; param_dim],
            act_q_in: vec![0.0; ka * qin_w],
            mp: MpLayer0::new(
                b,
                obs_dim,
                param_dim,
                cfg.hidden[0],
                cfg.hidden[cfg.hidden.len() - 1],
                k,
            ),
            replay: Replay::new(cfg.replay_size, obs_dim, param_dim),
            noise: OuNoise::new(param_dim, cfg.ou_mu, cfg.ou_theta, cfg.ou_sigma),
            rng: Pcg32::from_seed_stream(seed, streams::AGENT),
            epsilon: cfg.epsilon_start,
            episodes_done: 0,
            steps: 0,
            updates: 0,
            q,
            x,
            passthrough,
            cfg: cfg.clone(),
        })
    }

    /// The configuration.
    pub fn config(&self) -> &MpdqnConfig {
        &self.cfg
    }
    /// Number of actions `K`.
    pub fn num_actions(&self) -> usize {
        self.param_sizes.len()
    }
    /// Width of the parameter vector (all actions).
    pub fn param_dim(&self) -> usize {
        self.param_dim
    }
    /// Action `a`'s slice of the parameter vector.
    pub fn param_range(&self, a: usize) -> core::ops::Range<usize> {
        self.offsets[a]..self.offsets[a + 1]
    }
    /// The current ε.
    pub fn epsilon(&self) -> f64 {
        self.epsilon
    }
    /// Gradient updates done.
    pub fn updates(&self) -> u64 {
        self.updates
    }
    /// Transitions observed.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// Q-values of every action for one state given all parameters (the greedy choice's
    /// input), written to `out` (`K` values).
    pub fn q_values(&mut self, s: &[f32], params: &[f32], out: &mut [f32]) {
        let mp = self.cfg.multipass;
        let q = q_forward(
            &self.q,
            &mut self.act_q_tape,
            &mut self.mp,
            &mut self.act_q_in,
            mp,
            s,
            params,
            1,
            self.obs_dim,
            &self.offsets,
        );
        out.copy_from_slice(&q[..out.len()]);
    }

    /// Chooses an action for the scaled state `s`; returns its label. Every action's parameters
    /// (the chosen one's with exploration noise when `explore`) are then in
    /// [`Mpdqn::action_params`]. Without `explore` the choice is greedy and draws nothing.
    pub fn act(&mut self, s: &[f32], explore: bool) -> u8 {
        let mut params = core::mem::take(&mut self.act_params);
        params.copy_from_slice(&self.x.forward(s, 1, &mut self.act_x_tape)[..self.param_dim]);
        self.passthrough.add(s, self.obs_dim, &mut params);
        let k = self.num_actions();
        let mut action = None;
        if explore && self.rng.next_f64() < self.epsilon {
            // Cannot truncate: at most MAX_ACTIONS labels.
            action = Some(self.rng.below(k as u32) as usize);
            if !self.cfg.ou_noise {
                for p in params.iter_mut() {
                    *p = self.rng.uniform(-1.0, 1.0) as f32;
                }
            }
        }
        let a = match action {
            Some(a) => a,
            None => {
                let mut q = [0.0f32; pearl_core::space::MAX_ACTIONS];
                self.q_values(s, &params, &mut q[..k]);
                // np.argmax: the first maximum.
                let mut best = 0;
                for i in 1..k {
                    if q[i] > q[best] {
                        best = i;
                    }
                }
                best
            }
        };
        if explore && self.cfg.ou_noise {
            let r = self.param_range(a);
            let n = self.noise.sample(&mut self.rng);
            for j in r {
                params[j] += n[j] as f32;
            }
        }
        self.act_params = params;
        // Cannot truncate: a < K <= MAX_ACTIONS.
        a as u8
    }

    /// Every action's parameters as the last [`Mpdqn::act`] chose them (in `[−1, 1]` up to the
    /// noise and the network's range).
    pub fn action_params(&self) -> &[f32] {
        &self.act_params
    }

    /// Stores a transition (the reward already scaled) and, once enough are stored, runs one
    /// update (the authors' `PDQNAgent.step`).
    pub fn observe(
        &mut self,
        s: &[f32],
        a: u8,
        params: &[f32],
        r: f32,
        s2: &[f32],
        terminal: bool,
    ) {
        self.steps += 1;
        self.replay.push(s, a, params, r, s2, terminal);
        let need = self.cfg.batch_size.max(self.cfg.learning_starts) as u64;
        if self.steps >= need {
            self.update();
            self.updates += 1;
        }
    }

    /// Ends a training episode: the ε schedule advances.
    pub fn end_episode(&mut self) {
        self.episodes_done += 1;
        self.epsilon = epsilon(
            self.episodes_done,
            self.cfg.epsilon_start,
            self.cfg.epsilon_final,
            self.cfg.epsilon_episodes,
        );
    }

    /// Parameter network plus passthrough over `batch` rows of `s` into `out`.
    fn params_of(
        net: &Mlp,
        pass: &Passthrough,
        s: &[f32],
        batch: usize,
        tape: &mut Tape,
        obs_dim: usize,
        out: &mut [f32],
    ) {
        let p = out.len() / batch.max(1);
        let y = net.forward(s, batch, tape);
        let w = net.output();
        for b in 0..batch {
            out[b * p..(b + 1) * p].copy_from_slice(&y[b * w..b * w + p]);
        }
        pass.add(s, obs_dim, out);
    }

    /// One update on a fresh minibatch.
    fn update(&mut self) {
        let mut batch = core::mem::take(&mut self.batch);
        self.replay.sample(&mut self.rng, &mut batch);
        self.update_on(&batch);
        self.batch = batch;
    }

    /// The Q-network's TD targets for `batch` into `self.targets`.
    fn td_targets(&mut self, batch: &Batch) {
        let n = batch.len();
        let (o, p, k) = (self.obs_dim, self.param_dim, self.num_actions());
        Self::params_of(
            &self.x_target,
            &self.passthrough,
            &batch.next_states,
            n,
            &mut self.xt_tape,
            o,
            &mut self.xs[..n * p],
        );
        let out = q_forward(
            &self.q_target,
            &mut self.qt_tape,
            &mut self.mp,
            &mut self.q_in,
            self.cfg.multipass,
            &batch.next_states,
            &self.xs,
            n,
            o,
            &self.offsets,
        );
        let gamma = self.cfg.gamma as f32;
        for b in 0..n {
            let mut m = f32::NEG_INFINITY;
            for a in 0..k {
                let i = b * k + a;
                m = m.max(out[i]);
            }
            self.targets[b] = batch.rewards[b] + (1.0 - batch.terminals[b]) * gamma * m;
        }
    }

    /// The Q-network's loss gradient (into `self.q_grad`, zeroed first); returns the MSE.
    fn q_loss_grad(&mut self, batch: &Batch) -> f32 {
        let n = batch.len();
        let (o, k) = (self.obs_dim, self.num_actions());
        let out = q_forward(
            &self.q,
            &mut self.q_tape,
            &mut self.mp,
            &mut self.q_in,
            self.cfg.multipass,
            &batch.states,
            &batch.params,
            n,
            o,
            &self.offsets,
        );
        let dq = &mut self.dq[..n * k];
        dq.fill(0.0);
        let mut loss = 0.0;
        for b in 0..n {
            let a = usize::from(batch.actions[b]);
            let i = b * k + a;
            let e = out[i] - self.targets[b];
            loss += e * e;
            dq[i] = 2.0 * e / n as f32;
        }
        self.q_grad.fill(0.0);
        q_backward(
            &self.q,
            &mut self.q_tape,
            &mut self.mp,
            self.cfg.multipass,
            &self.dq[..n * k],
            &batch.states,
            &batch.params,
            n,
            o,
            &self.offsets,
            Some(&mut self.q_grad),
            None,
        );
        loss / n as f32
    }

    /// The parameter network's loss gradient through the Q-network with inverted gradients
    /// (into `self.x_grad`, zeroed first); returns `−mean_b Σₐ Q(s, x(s))`.
    fn param_loss_grad(&mut self, batch: &Batch) -> f32 {
        let n = batch.len();
        let (o, p, k) = (self.obs_dim, self.param_dim, self.num_actions());
        Self::params_of(
            &self.x,
            &self.passthrough,
            &batch.states,
            n,
            &mut self.x_tape,
            o,
            &mut self.xs[..n * p],
        );
        let out = q_forward(
            &self.q,
            &mut self.q_tape,
            &mut self.mp,
            &mut self.q_in,
            self.cfg.multipass,
            &batch.states,
            &self.xs,
            n,
            o,
            &self.offsets,
        );
        let dq = &mut self.dq[..n * k];
        dq.fill(0.0);
        let mut total = 0.0;
        for b in 0..n {
            for a in 0..k {
                let i = b * k + a;
                total += out[i];
                dq[i] = 1.0 / n as f32;
            }
        }
        q_backward(
            &self.q,
            &mut self.q_tape,
            &mut self.mp,
            self.cfg.multipass,
            &self.dq[..n * k],
            &batch.states,
            &self.xs,
            n,
            o,
            &self.offsets,
            None,
            Some(&mut self.dq_in[..n * p]),
        );
        // −δ with inverted gradients (_invert_gradients over [−1, 1]: range 2).
        let dxw = self.x.output();
        let dx = &mut self.dx[..n * dxw];
        dx.fill(0.0);
        for b in 0..n {
            for j in 0..p {
                let g = self.dq_in[b * p + j];
                let v = self.xs[b * p + j];
                let g = if g > 0.0 {
                    g * ((1.0 - v) / 2.0)
                } else {
                    g * ((v - -1.0) / 2.0)
                };
                dx[b * dxw + j] = -g;
            }
        }
        self.x_grad.fill(0.0);
        self.x.backward(
            &mut self.x_tape,
            &self.dx[..n * dxw],
            Some(&mut self.x_grad),
            None,
        );
        -total / n as f32
    }

    /// One update on `batch` (the authors' `_optimize_td_loss`).
    pub fn update_on(&mut self, batch: &Batch) {
        self.td_targets(batch);
        self.q_loss_grad(batch);
        clip_grad_norm(&mut self.q_grad, self.cfg.clip_grad as f32);
        self.q_adam.step(&mut self.q.params, &self.q_grad);
        self.param_loss_grad(batch);
        clip_grad_norm(&mut self.x_grad, self.cfg.clip_grad as f32);
        self.x_adam.step(&mut self.x.params, &self.x_grad);
        self.q_target.soft_update(&self.q, self.cfg.tau_q as f32);
        self.x_target
            .soft_update(&self.x, self.cfg.tau_param as f32);
    }

    /// Both losses of an update on `batch` at the current weights and their gradients, without
    /// stepping: the Q loss first (TD targets from the target networks), then the parameter
    /// loss through the same Q-network. The gradients are then in [`Mpdqn::q_grad`] and
    /// [`Mpdqn::param_grad`] (unclipped; the parameter gradient is the inverted one, which is not
    /// the gradient of the returned loss). For gradient checks.
    pub fn losses(&mut self, batch: &Batch) -> Losses {
        self.td_targets(batch);
        let q = self.q_loss_grad(batch);
        let param = self.param_loss_grad(batch);
        Losses { q, param }
    }

    /// The Q-network's gradient of the last [`Mpdqn::losses`].
    pub fn q_grad(&self) -> &[f32] {
        &self.q_grad
    }
    /// The parameter network's gradient of the last [`Mpdqn::losses`].
    pub fn param_grad(&self) -> &[f32] {
        &self.x_grad
    }
    /// The parameter vectors `x(s)` (network plus passthrough) for `batch` rows of `s`.
    pub fn params_for(&mut self, s: &[f32], batch: usize, out: &mut [f32]) {
        let mut tape = self.x.tape(batch);
        Self::params_of(
            &self.x,
            &self.passthrough,
            s,
            batch,
            &mut tape,
            self.obs_dim,
            out,
        );
    }
    /// Makes the target networks equal to the online ones (as at construction).
    pub fn sync_targets(&mut self) {
        self.q_target = self.q.clone();
        self.x_target = self.x.clone();
    }
}
