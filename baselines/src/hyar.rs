//! HyAR-TD3 (Li, Tang, Hao et al., ICLR 2022), ported from the authors' code
//! (`TJU-DRL-LAB/self-supervised-rl`, folder `RL_with_Action_Representation/HyAR/`:
//! `HyAR_RL/main_embedding_goal_td3.py`, `agents/P_TD3_relable.py`,
//! `embedding/ActionRepresentation_vae.py`, `HyAR_RL/utils.py`).
//!
//! * [`Vae`]: the conditional VAE of hybrid actions. An embedding table gives each discrete
//!   action a vector (`tanh` of the table's row); the encoder maps the state, that embedding and
//!   the action's parameters (padded to the widest action) to a Gaussian latent; the decoder
//!   maps the state, the embedding and a latent to the parameters and to the state change. Loss
//!   `recon_s + 2·recon_c + 0.5·KL`. A discrete action is decoded as the nearest embedding.
//! * [`Hyar`]: TD3 in the latent space (an actor with two `tanh` heads, twin critics, target
//!   policy smoothing, delayed actor and soft updates), the latent bounds from percentiles of
//!   encoded samples (`c_rate`), the representation-shift relabelling of stored latents, the
//!   Gaussian exploration schedule, and the VAE's pre-training and periodic updates.
//! * [`HyarRunner`]: the authors' loops: random-policy warm-up episodes, training episodes
//!   (an update before the first step and after every step), greedy episodes.
//!
//! The authors' Goal script's behaviour is kept where it is unusual; each case is named where
//! it is implemented and in the crate README: a new Adam before every VAE step; the
//! relabelling's state-change test decoding the stored *normalised* latent; inverting gradients
//! on the actor's two heads; an update at each episode's start as well as after each step.
//!
//! All draws come from [`Pcg32`] streams of the trial's seed ([`streams`]).

use pearl_core::env::Env;
use pearl_core::rng::Pcg32;

use crate::hyar_config::HyarConfig;
use crate::mpdqn::AgentError;
use crate::nn::{Activation, Adam, Init, Mlp, Tape, clip_grad_norm, normal};
use crate::train::Episode;
use crate::wrap::Scaled;

/// The generator streams of one HyAR trial (with the trial's seed,
/// [`Pcg32::from_seed_stream`]).
pub mod streams {
    /// Network and embedding-table initialisation.
    pub const INIT: u64 = 0x6879_0001;
    /// The agent's draws: random warm-up actions, exploration noise, replay sampling, the
    /// VAE's reparameterisation, the relabelling and target-smoothing noise.
    pub const AGENT: u64 = 0x6879_0002;
    /// The training environment (warm-up and TD3 episodes).
    pub const ENV: u64 = 0x6879_0003;
    /// The evaluation environment.
    pub const EVAL: u64 = 0x6879_0004;
}

/// Every layer of `net` drawn as PyTorch's default `nn.Linear`.
fn torch_init(net: &mut Mlp, rng: &mut Pcg32) {
    for l in 0..net.layers() {
        net.init_layer(l, Init::TorchDefault, rng);
    }
}

/// Writes rows `[a_r, b_r]` of two row-major matrices (`rows × wa`, `rows × wb`) into `out`.
fn concat_rows(out: &mut [f32], a: &[f32], wa: usize, b: &[f32], wb: usize, rows: usize) {
    let w = wa + wb;
    for r in 0..rows {
        let row = &mut out[r * w..(r + 1) * w];
        row[..wa].copy_from_slice(&a[r * wa..(r + 1) * wa]);
        row[wa..].copy_from_slice(&b[r * wb..(r + 1) * wb]);
    }
}

/// Mean of `v` (0 for an empty slice).
fn mean(v: &[f64]) -> f64 {
    if v.is_empty() {
        0.0
    } else {
        v.iter().sum::<f64>() / v.len() as f64
    }
}

/// The three terms of the VAE's loss at the current weights, each as the authors weigh it in
/// the total: `total = recon_s + recon_c + kl`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VaeLosses {
    /// `mean((ŝ − Δs)²)`.
    pub recon_s: f64,
    /// `2 · mean((ĉ − c)²)`.
    pub recon_c: f64,
    /// `0.5 · KL`, with `KL = −0.5 · mean(1 + ln σ² − μ² − σ²)`.
    pub kl: f64,
    /// The sum.
    pub total: f64,
}

/// The conditional VAE of `ActionRepresentation_vae.py`: weights, tapes and buffers for batches
/// of at most `max_batch` rows (allocated once).
///
/// Shapes (`S` state, `E` embedding, `L` latent, `P` widest action's parameters, `H` hidden):
/// encoder `relu(e0_0[s, e]) ⊙ relu(e0_1 c)` then two ReLU layers and the linear heads `μ`,
/// `log σ` (clamped to `[−4, 15]`); decoder `relu(d0_0[s, e]) ⊙ relu(d0_1 z)` then two ReLU
/// layers to `v`, the parameter head `tanh(W v)` and the state head `tanh(W relu(d3 v))`.
#[derive(Clone, Debug)]
pub struct Vae {
    k: usize,
    s_dim: usize,
    e_dim: usize,
    l_dim: usize,
    p_dim: usize,
    h: usize,
    max_batch: usize,
    /// The embedding table, `K × E` (raw; an action's embedding is its row's `tanh`).
    pub emb: Vec<f32>,
    /// `e0_0`: `[s, e] → H`, ReLU.
    pub enc_se: Mlp,
    /// `e0_1`: `c → H`, ReLU.
    pub enc_p: Mlp,
    /// `e1`, `e2` (ReLU) and the heads `[μ, log σ]` (linear, `2L` outputs).
    pub enc: Mlp,
    /// `d0_0`: `[s, e] → H`, ReLU.
    pub dec_se: Mlp,
    /// `d0_1`: `z → H`, ReLU.
    pub dec_z: Mlp,
    /// `d1`, `d2`: ReLU, to `v`.
    pub dec: Mlp,
    /// The parameter head: `v → P`, `tanh`.
    pub dec_c: Mlp,
    /// `d3` (ReLU) and the state-change head (`tanh`).
    pub dec_s: Mlp,
    t_enc_se: Tape,
    t_enc_p: Tape,
    t_enc: Tape,
    t_dec_se: Tape,
    t_dec_z: Tape,
    t_dec: Tape,
    t_dec_c: Tape,
    t_dec_s: Tape,
    se: Vec<f32>,
    erows: Vec<f32>,
    h0: Vec<f32>,
    h1: Vec<f32>,
    zp: Vec<f32>,
    mu: Vec<f32>,
    ls_raw: Vec<f32>,
    sigma: Vec<f32>,
    z: Vec<f32>,
    g0: Vec<f32>,
    g1: Vec<f32>,
    vp: Vec<f32>,
    drs: Vec<f32>,
    drc: Vec<f32>,
    dv: Vec<f32>,
    dtmp: Vec<f32>,
    dz: Vec<f32>,
    denc: Vec<f32>,
    de_enc: Vec<f32>,
    de_dec: Vec<f32>,
    grads: [Vec<f32>; 9],
    adams: [Adam; 9],
}

impl Vae {
    /// A VAE for `k` discrete actions, states of `s_dim`, parameter vectors of `p_dim` (the
    /// widest action's), embedding and latent widths from `cfg`, batches up to `max_batch`;
    /// every weight drawn as PyTorch draws it (the table `U(−1, 1)`, linear layers PyTorch's
    /// default) from `rng`.
    pub fn new(
        cfg: &HyarConfig,
        k: usize,
        s_dim: usize,
        p_dim: usize,
        max_batch: usize,
        rng: &mut Pcg32,
    ) -> Self {
        let (e, l, h) = (cfg.discrete_emb_dim, cfg.parameter_emb_dim, cfg.vae_hidden);
        let relu = Activation::Relu;
        let emb = (0..k * e)
            .map(|_| (rng.next_f64() * 2.0 - 1.0) as f32)
            .collect();
        let mut nets = [
            Mlp::new(&[s_dim + e, h], relu, relu),
            Mlp::new(&[p_dim, h], relu, relu),
            Mlp::new(&[h, h, h, 2 * l], relu, Activation::Identity),
            Mlp::new(&[s_dim + e, h], relu, relu),
            Mlp::new(&[l, h], relu, relu),
            Mlp::new(&[h, h, h], relu, relu),
            Mlp::new(&[h, p_dim], relu, Activation::Tanh),
            Mlp::new(&[h, h, s_dim], relu, Activation::Tanh),
        ];
        for n in &mut nets {
            torch_init(n, rng);
        }
        let [enc_se, enc_p, enc, dec_se, dec_z, dec, dec_c, dec_s] = nets;
        let lr = cfg.vae_lr as f32;
        let b = max_batch;
        let sizes = [
            k * e,
            enc_se.len(),
            enc_p.len(),
            enc.len(),
            dec_se.len(),
            dec_z.len(),
            dec.len(),
            dec_c.len(),
            dec_s.len(),
        ];
        Vae {
            k,
            s_dim,
            e_dim: e,
            l_dim: l,
            p_dim,
            h,
            max_batch,
            emb,
            t_enc_se: enc_se.tape(b),
            t_enc_p: enc_p.tape(b),
            t_enc: enc.tape(b),
            t_dec_se: dec_se.tape(b),
            t_dec_z: dec_z.tape(b),
            t_dec: dec.tape(b),
            t_dec_c: dec_c.tape(b),
            t_dec_s: dec_s.tape(b),
            se: vec![0.0; b * (s_dim + e)],
            erows: vec![0.0; b * e],
            h0: vec![0.0; b * h],
            h1: vec![0.0; b * h],
            zp: vec![0.0; b * h],
            mu: vec![0.0; b * l],
            ls_raw: vec![0.0; b * l],
            sigma: vec![0.0; b * l],
            z: vec![0.0; b * l],
            g0: vec![0.0; b * h],
            g1: vec![0.0; b * h],
            vp: vec![0.0; b * h],
            drs: vec![0.0; b * s_dim],
            drc: vec![0.0; b * p_dim],
            dv: vec![0.0; b * h],
            dtmp: vec![0.0; b * h],
            dz: vec![0.0; b * l],
            denc: vec![0.0; b * 2 * l],
            de_enc: vec![0.0; b * e],
            de_dec: vec![0.0; b * e],
            grads: sizes.map(|n| vec![0.0; n]),
            adams: sizes.map(|n| Adam::new(n, lr)),
            enc_se,
            enc_p,
            enc,
            dec_se,
            dec_z,
            dec,
            dec_c,
            dec_s,
        }
    }

    /// The largest batch.
    pub fn max_batch(&self) -> usize {
        self.max_batch
    }
    /// Number of discrete actions.
    pub fn num_actions(&self) -> usize {
        self.k
    }
    /// Embedding width `E`.
    pub fn emb_dim(&self) -> usize {
        self.e_dim
    }
    /// Latent width `L`.
    pub fn latent_dim(&self) -> usize {
        self.l_dim
    }
    /// Parameter width `P`.
    pub fn param_dim(&self) -> usize {
        self.p_dim
    }

    /// Action `a`'s embedding, `tanh` of its table row (`get_embedding`), into `out` (`E`).
    pub fn embedding(&self, a: usize, out: &mut [f32]) {
        let e = self.e_dim;
        for (o, &w) in out.iter_mut().zip(&self.emb[a * e..(a + 1) * e]) {
            *o = w.tanh();
        }
    }

    /// The discrete action whose embedding is nearest to `q` in Euclidean distance
    /// (`select_discrete_action`; the first on a tie).
    pub fn nearest(&self, q: &[f32]) -> usize {
        let e = self.e_dim;
        let mut best = (0, f32::INFINITY);
        for a in 0..self.k {
            let d: f32 = self.emb[a * e..(a + 1) * e]
                .iter()
                .zip(q)
                .map(|(&w, &x)| {
                    let t = w.tanh() - x;
                    t * t
                })
                .sum();
            if d < best.1 {
                best = (a, d);
            }
        }
        best.0
    }

    /// The encoder over `b` rows of states `s`, embeddings `e` and parameters `c`; then
    /// [`Vae::mean`] and [`Vae::std`] hold the latent's moments.
    pub fn encode(&mut self, s: &[f32], e: &[f32], c: &[f32], b: usize) {
        concat_rows(&mut self.se, s, self.s_dim, e, self.e_dim, b);
        self.encode_built(c, b);
    }

    fn encode_built(&mut self, c: &[f32], b: usize) {
        let (n, l, sw) = (b * self.h, self.l_dim, self.s_dim + self.e_dim);
        self.h0[..n].copy_from_slice(self.enc_se.forward(
            &self.se[..b * sw],
            b,
            &mut self.t_enc_se,
        ));
        self.h1[..n].copy_from_slice(self.enc_p.forward(
            &c[..b * self.p_dim],
            b,
            &mut self.t_enc_p,
        ));
        for ((z, &x), &y) in self.zp[..n].iter_mut().zip(&self.h0).zip(&self.h1) {
            *z = x * y;
        }
        let out = self.enc.forward(&self.zp[..n], b, &mut self.t_enc);
        for r in 0..b {
            for j in 0..l {
                let (m, raw) = (out[r * 2 * l + j], out[r * 2 * l + l + j]);
                self.mu[r * l + j] = m;
                self.ls_raw[r * l + j] = raw;
                self.sigma[r * l + j] = raw.clamp(-4.0, 15.0).exp();
            }
        }
    }

    /// The latent means of the last [`Vae::encode`] (`b × L`).
    pub fn mean(&self, b: usize) -> &[f32] {
        &self.mu[..b * self.l_dim]
    }
    /// The latent standard deviations of the last [`Vae::encode`] (`b × L`).
    pub fn std(&self, b: usize) -> &[f32] {
        &self.sigma[..b * self.l_dim]
    }

    /// The decoder over `b` rows of states `s`, embeddings `e` and latents `z`; then
    /// [`Vae::recon_c`] and [`Vae::recon_s`] hold its outputs.
    pub fn decode(&mut self, s: &[f32], e: &[f32], z: &[f32], b: usize) {
        concat_rows(&mut self.se, s, self.s_dim, e, self.e_dim, b);
        self.z[..b * self.l_dim].copy_from_slice(&z[..b * self.l_dim]);
        self.decode_built(b);
    }

    fn decode_built(&mut self, b: usize) {
        let (n, sw) = (b * self.h, self.s_dim + self.e_dim);
        self.g0[..n].copy_from_slice(self.dec_se.forward(
            &self.se[..b * sw],
            b,
            &mut self.t_dec_se,
        ));
        self.g1[..n].copy_from_slice(self.dec_z.forward(
            &self.z[..b * self.l_dim],
            b,
            &mut self.t_dec_z,
        ));
        for ((v, &x), &y) in self.vp[..n].iter_mut().zip(&self.g0).zip(&self.g1) {
            *v = x * y;
        }
        let v = self.dec.forward(&self.vp[..n], b, &mut self.t_dec);
        self.dec_c.forward(v, b, &mut self.t_dec_c);
        self.dec_s.forward(v, b, &mut self.t_dec_s);
    }

    /// The reconstructed parameters of the last [`Vae::decode`] (`b × P`, in `[−1, 1]`).
    pub fn recon_c(&self) -> &[f32] {
        self.dec_c.last_output(&self.t_dec_c)
    }
    /// The predicted state change of the last [`Vae::decode`] (`b × S`, in `[−1, 1]`).
    pub fn recon_s(&self) -> &[f32] {
        self.dec_s.last_output(&self.t_dec_s)
    }

    /// Writes the embeddings of `labels` into the row buffer.
    fn embed_labels(&mut self, labels: &[u8]) {
        let e = self.e_dim;
        for (r, &a) in labels.iter().enumerate() {
            let a = usize::from(a);
            for j in 0..e {
                self.erows[r * e + j] = self.emb[a * e + j].tanh();
            }
        }
    }

    /// The loss (`Action_representation.loss`) on `b` rows: states `s`, action labels `labels`,
    /// parameters `c` (`b × P`), state changes `ds` (`b × S`), with the reparameterisation's
    /// standard normal draws `eps` (`b × L`): `z = μ + σ·eps`.
    pub fn losses(
        &mut self,
        s: &[f32],
        labels: &[u8],
        c: &[f32],
        ds: &[f32],
        eps: &[f32],
        b: usize,
    ) -> VaeLosses {
        let (sd, e, l, p) = (self.s_dim, self.e_dim, self.l_dim, self.p_dim);
        self.embed_labels(&labels[..b]);
        concat_rows(&mut self.se, s, sd, &self.erows, e, b);
        self.encode_built(c, b);
        for (((z, &m), &sg), &e) in self.z[..b * l]
            .iter_mut()
            .zip(&self.mu)
            .zip(&self.sigma)
            .zip(eps)
        {
            *z = m + sg * e;
        }
        self.decode_built(b);
        let rs = self.dec_s.last_output(&self.t_dec_s);
        let rc = self.dec_c.last_output(&self.t_dec_c);
        let sq = |x: &[f32], y: &[f32]| {
            x.iter()
                .zip(y)
                .map(|(&a, &b)| {
                    let d = f64::from(a) - f64::from(b);
                    d * d
                })
                .sum::<f64>()
        };
        let recon_s = sq(rs, &ds[..b * sd]) / (b * sd) as f64;
        let recon_c = 2.0 * sq(rc, &c[..b * p]) / (b * p) as f64;
        let mut kl = 0.0;
        for i in 0..b * l {
            let (m, ls) = (
                f64::from(self.mu[i]),
                f64::from(self.ls_raw[i]).clamp(-4.0, 15.0),
            );
            let var = (2.0 * ls).exp();
            kl += 1.0 + 2.0 * ls - m * m - var;
        }
        let kl = 0.5 * (-0.5 * kl / (b * l) as f64);
        VaeLosses {
            recon_s,
            recon_c,
            kl,
            total: recon_s + recon_c + kl,
        }
    }

    /// [`Vae::losses`] and its gradient with respect to every weight and the embedding table
    /// ([`Vae::grads`]; through the reparameterisation, with `eps` fixed).
    pub fn loss_grad(
        &mut self,
        s: &[f32],
        labels: &[u8],
        c: &[f32],
        ds: &[f32],
        eps: &[f32],
        b: usize,
    ) -> VaeLosses {
        let losses = self.losses(s, labels, c, ds, eps, b);
        let (sd, e, l, p, n) = (self.s_dim, self.e_dim, self.l_dim, self.p_dim, b * self.h);
        for g in &mut self.grads {
            g.fill(0.0);
        }
        let [
            g_emb,
            g_enc_se,
            g_enc_p,
            g_enc,
            g_dec_se,
            g_dec_z,
            g_dec,
            g_dec_c,
            g_dec_s,
        ] = &mut self.grads;
        // State head: d mean((ŝ − Δs)²) / dŝ.
        let rs = self.dec_s.last_output(&self.t_dec_s);
        let ks = 2.0 / (b * sd) as f32;
        for ((d, &y), &t) in self.drs[..b * sd].iter_mut().zip(rs).zip(ds) {
            *d = ks * (y - t);
        }
        let rc = self.dec_c.last_output(&self.t_dec_c);
        let kc = 4.0 / (b * p) as f32;
        for ((d, &y), &t) in self.drc[..b * p].iter_mut().zip(rc).zip(c) {
            *d = kc * (y - t);
        }
        self.dec_s.backward(
            &mut self.t_dec_s,
            &self.drs[..b * sd],
            Some(&mut g_dec_s[..]),
            Some(&mut self.dv[..n]),
        );
        self.dec_c.backward(
            &mut self.t_dec_c,
            &self.drc[..b * p],
            Some(&mut g_dec_c[..]),
            Some(&mut self.dtmp[..n]),
        );
        for (d, &t) in self.dv[..n].iter_mut().zip(&self.dtmp) {
            *d += t;
        }
        self.dec.backward(
            &mut self.t_dec,
            &self.dv[..n],
            Some(&mut g_dec[..]),
            Some(&mut self.dtmp[..n]),
        );
        // v = g0 ⊙ g1: dg0 = dv·g1 (into dv), dg1 = dv·g0 (into dtmp).
        for i in 0..n {
            let d = self.dtmp[i];
            self.dv[i] = d * self.g1[i];
            self.dtmp[i] = d * self.g0[i];
        }
        self.dec_z.backward(
            &mut self.t_dec_z,
            &self.dtmp[..n],
            Some(&mut g_dec_z[..]),
            Some(&mut self.dz[..b * l]),
        );
        self.dec_se.backward_cols(
            &mut self.t_dec_se,
            &self.dv[..n],
            Some(&mut g_dec_se[..]),
            Some((&mut self.de_dec[..b * e], sd..sd + e)),
        );
        // The encoder's heads: through z = μ + σ·eps and 0.5·KL; log σ's clamp passes the
        // gradient inside [−4, 15] only (torch.clamp).
        let kk = 0.5 / (b * l) as f32;
        for r in 0..b {
            for j in 0..l {
                let i = r * l + j;
                let (m, sg, raw) = (self.mu[i], self.sigma[i], self.ls_raw[i]);
                self.denc[r * 2 * l + j] = self.dz[i] + kk * m;
                self.denc[r * 2 * l + l + j] = if (-4.0..=15.0).contains(&raw) {
                    self.dz[i] * sg * eps[i] + kk * (sg * sg - 1.0)
                } else {
                    0.0
                };
            }
        }
        self.enc.backward(
            &mut self.t_enc,
            &self.denc[..b * 2 * l],
            Some(&mut g_enc[..]),
            Some(&mut self.dtmp[..n]),
        );
        for i in 0..n {
            let d = self.dtmp[i];
            self.dv[i] = d * self.h1[i];
            self.dtmp[i] = d * self.h0[i];
        }
        self.enc_p.backward(
            &mut self.t_enc_p,
            &self.dtmp[..n],
            Some(&mut g_enc_p[..]),
            None,
        );
        self.enc_se.backward_cols(
            &mut self.t_enc_se,
            &self.dv[..n],
            Some(&mut g_enc_se[..]),
            Some((&mut self.de_enc[..b * e], sd..sd + e)),
        );
        // The table rows, through tanh.
        for (r, &a) in labels[..b].iter().enumerate() {
            let a = usize::from(a);
            for j in 0..e {
                let y = self.erows[r * e + j];
                let d = self.de_enc[r * e + j] + self.de_dec[r * e + j];
                g_emb[a * e + j] += d * (1.0 - y * y);
            }
        }
        losses
    }

    /// The gradient of the last [`Vae::loss_grad`], part by part: the table, then `enc_se`,
    /// `enc_p`, `enc`, `dec_se`, `dec_z`, `dec`, `dec_c`, `dec_s`.
    pub fn grads(&self) -> [&[f32]; 9] {
        self.grads.each_ref().map(|g| &g[..])
    }

    /// The weights, in the order of [`Vae::grads`].
    pub fn params_mut(&mut self) -> [&mut [f32]; 9] {
        [
            &mut self.emb[..],
            &mut self.enc_se.params[..],
            &mut self.enc_p.params[..],
            &mut self.enc.params[..],
            &mut self.dec_se.params[..],
            &mut self.dec_z.params[..],
            &mut self.dec.params[..],
            &mut self.dec_c.params[..],
            &mut self.dec_s.params[..],
        ]
    }

    /// One Adam step along [`Vae::grads`] with a new optimiser, as the authors' `train_step`
    /// builds `torch.optim.Adam` afresh before each step: each weight then moves by
    /// `lr · g / (|g| + ε)` (the first step of a new Adam).
    pub fn adam_step(&mut self) {
        let mut adams = core::mem::replace(&mut self.adams, [(); 9].map(|_| Adam::new(0, 0.0)));
        let grads = core::mem::take(&mut self.grads);
        for ((adam, p), g) in adams.iter_mut().zip(self.params_mut()).zip(&grads) {
            adam.reset();
            adam.step(p, g);
        }
        self.adams = adams;
        self.grads = grads;
    }
}

/// A replay ring of fixed-width `f32` rows and a label each, sampled uniformly with
/// replacement (`HyAR_RL/utils.py`'s `ReplayBuffer`: `np.random.randint(0, size)`). Its
/// storage is reserved once for the capacity; the memory is touched as rows arrive.
#[derive(Clone, Debug)]
pub struct RowRing {
    width: usize,
    cap: usize,
    len: usize,
    next: usize,
    data: Vec<f32>,
    labels: Vec<u8>,
}

impl RowRing {
    /// An empty ring of `cap` rows (at least 1) of `width` values.
    pub fn new(cap: usize, width: usize) -> Self {
        let cap = cap.max(1);
        RowRing {
            width,
            cap,
            len: 0,
            next: 0,
            data: Vec::with_capacity(cap * width),
            labels: Vec::with_capacity(cap),
        }
    }
    /// Rows stored.
    pub fn len(&self) -> usize {
        self.len
    }
    /// `true` when nothing is stored.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
    /// Appends a row (the concatenation of `parts`, `width` values in all), overwriting the
    /// oldest when full.
    ///
    /// # Panics
    /// Parts of the wrong total width.
    pub fn push(&mut self, label: u8, parts: &[&[f32]]) {
        assert_eq!(
            parts.iter().map(|p| p.len()).sum::<usize>(),
            self.width,
            "RowRing::push: bad width"
        );
        if self.labels.len() < self.cap {
            self.labels.push(label);
            for p in parts {
                self.data.extend_from_slice(p);
            }
        } else {
            self.labels[self.next] = label;
            let mut o = self.next * self.width;
            for p in parts {
                self.data[o..o + p.len()].copy_from_slice(p);
                o += p.len();
            }
        }
        self.next = (self.next + 1) % self.cap;
        self.len = (self.len + 1).min(self.cap);
    }
    /// Fills `labels.len()` rows of `rows` with rows drawn uniformly with replacement (one
    /// `rng.below(len)` each); nothing is drawn from an empty ring.
    pub fn sample(&self, rng: &mut Pcg32, rows: &mut [f32], labels: &mut [u8]) {
        if self.len == 0 {
            return;
        }
        let w = self.width;
        // Cannot truncate: the capacity is a configured size of at most 1e8 rows.
        let n = self.len as u32;
        for (b, l) in labels.iter_mut().enumerate() {
            let i = rng.below(n) as usize;
            rows[b * w..(b + 1) * w].copy_from_slice(&self.data[i * w..(i + 1) * w]);
            *l = self.labels[i];
        }
    }
}

/// `z_range`'s bounds of one latent dimension's sample: sorted, `[up, down]` =
/// `[col[n − border − 1], col[border]]` (`col` is left sorted).
///
/// # Panics
/// `2·border >= col.len()` (the configuration's check rules it out).
pub fn percentile_bounds(col: &mut [f32], border: usize) -> [f32; 2] {
    col.sort_by(f32::total_cmp);
    [col[col.len() - border - 1], col[border]]
}

/// `_invert_gradients` for bounds `[−1, 1]` (range 2): a positive gradient is scaled by
/// `(1 − v)/2`, any other by `(v + 1)/2`, where `v` is the value it applies to.
pub fn invert_gradients(grad: &mut [f32], vals: &[f32]) {
    for (g, &v) in grad.iter_mut().zip(vals) {
        *g *= if *g > 0.0 {
            (1.0 - v) / 2.0
        } else {
            (v + 1.0) / 2.0
        };
    }
}

/// The critic's MSE on `b` rows of inputs `x` and targets `y`: forward, `dq` the output
/// gradient, the parameter gradient added to `grad`; returns the loss
/// (`F.mse_loss(Q, y)`).
pub fn critic_loss_grad(
    critic: &Mlp,
    tape: &mut Tape,
    x: &[f32],
    y: &[f32],
    b: usize,
    dq: &mut [f32],
    grad: &mut [f32],
) -> f64 {
    let q = critic.forward(&x[..b * critic.input()], b, tape);
    let k = 2.0 / b as f32;
    let mut loss = 0.0;
    for ((d, &q), &t) in dq[..b].iter_mut().zip(q).zip(y) {
        let e = q - t;
        loss += f64::from(e) * f64::from(e);
        *d = k * e;
    }
    critic.backward(tape, &dq[..b], Some(grad), None);
    loss / b as f64
}

/// The actor's gradient of `P_TD3_relable.py`: `a = π(s)` on `b` states; `g = ∂ mean Q₁(s, a)
/// / ∂a` through the critic (`q_in` holds `[s, a]`, `da` gets `g`); when `invert`, `g` is
/// passed through [`invert_gradients`] against `a`; the actor's parameter gradient of
/// `−g·a` is added to `grad` (`dout`: `b` values of scratch). Returns `mean Q₁(s, π(s))`. Without `invert` this is the
/// gradient of `−mean Q₁(s, π(s))`.
#[allow(clippy::too_many_arguments)]
pub fn actor_grad(
    actor: &Mlp,
    t_actor: &mut Tape,
    critic: &Mlp,
    t_critic: &mut Tape,
    s: &[f32],
    b: usize,
    q_in: &mut [f32],
    dout: &mut [f32],
    da: &mut [f32],
    grad: &mut [f32],
    invert: bool,
) -> f64 {
    let (sd, w) = (actor.input(), actor.output());
    let a = actor.forward(&s[..b * sd], b, t_actor);
    concat_rows(q_in, s, sd, a, w, b);
    let q = critic.forward(&q_in[..b * (sd + w)], b, t_critic);
    let mean_q = q.iter().map(|&v| f64::from(v)).sum::<f64>() / b as f64;
    dout[..b].fill(1.0 / b as f32);
    critic.backward_cols(
        t_critic,
        &dout[..b],
        None,
        Some((&mut da[..b * w], sd..sd + w)),
    );
    let a = actor.last_output(t_actor);
    if invert {
        invert_gradients(&mut da[..b * w], a);
    }
    for d in &mut da[..b * w] {
        *d = -*d;
    }
    actor.backward(t_actor, &da[..b * w], Some(grad), None);
    mean_q
}

/// A HyAR-TD3 agent: the VAE, TD3's networks, both replay buffers, the latent bounds, and every
/// buffer its updates need.
#[derive(Clone, Debug)]
pub struct Hyar {
    cfg: HyarConfig,
    s_dim: usize,
    param_sizes: Vec<usize>,
    e_dim: usize,
    l_dim: usize,
    p_dim: usize,
    /// The action representation.
    pub vae: Vae,
    /// The actor: `s → [e, z]`, two `tanh` heads (one `tanh` layer of `E + L` outputs).
    pub actor: Mlp,
    actor_target: Mlp,
    /// The twin critics: `[s, e, z] → Q`.
    pub critics: [Mlp; 2],
    critic_targets: [Mlp; 2],
    critic_losses: [f64; 2],
    actor_adam: Adam,
    critic_adams: [Adam; 2],
    actor_grad: Vec<f32>,
    critic_grads: [Vec<f32>; 2],
    t_actor: Tape,
    t_actor_target: Tape,
    t_critics: [Tape; 2],
    t_critic_targets: [Tape; 2],
    t_act: Tape,
    rows: Vec<f32>,
    labels: Vec<u8>,
    bs: Vec<f32>,
    bc: Vec<f32>,
    bde: Vec<f32>,
    bpe: Vec<f32>,
    bs2: Vec<f32>,
    bds: Vec<f32>,
    br: Vec<f32>,
    bnd: Vec<f32>,
    etab: Vec<f32>,
    de2: Vec<f32>,
    pe2: Vec<f32>,
    keep_pe: Vec<bool>,
    q_in: Vec<f32>,
    next_a: Vec<f32>,
    y: Vec<f32>,
    dq: Vec<f32>,
    da: Vec<f32>,
    vrows: Vec<f32>,
    vlabels: Vec<u8>,
    vs: Vec<f32>,
    vc: Vec<f32>,
    vds: Vec<f32>,
    eps: Vec<f32>,
    zs: Vec<f32>,
    replay: RowRing,
    embed: RowRing,
    c_rate: Vec<[f32; 2]>,
    recon_s: f32,
    rng: Pcg32,
    episodes_done: u64,
    steps: u64,
    updates: u64,
    vae_steps: u64,
    act_label: u8,
    act_de: Vec<f32>,
    act_pe: Vec<f32>,
    act_z: Vec<f32>,
    act_e: Vec<f32>,
    act_params: Vec<f32>,
    draw: Vec<f32>,
    ds_buf: Vec<f32>,
    ce: Vec<f32>,
}

impl Hyar {
    /// An agent for scaled observations of `s_dim` values and actions with `param_sizes[a]`
    /// parameters each (scaled to `[−1, 1]`), initialised from stream [`streams::INIT`] and
    /// drawing from [`streams::AGENT`] of `seed`.
    ///
    /// # Errors
    /// [`AgentError::NoActions`] for an empty action space.
    pub fn new(
        cfg: &HyarConfig,
        s_dim: usize,
        param_sizes: &[usize],
        seed: u64,
    ) -> Result<Self, AgentError> {
        if param_sizes.is_empty() || param_sizes.len() > pearl_core::space::MAX_ACTIONS {
            return Err(AgentError::NoActions);
        }
        let k = param_sizes.len();
        // The VAE sees every action's parameters padded to the widest; a domain without
        // parameters gets one always-zero column so that the layer exists.
        let p_dim = param_sizes.iter().copied().max().unwrap_or(0).max(1);
        let (e, l) = (cfg.discrete_emb_dim, cfg.parameter_emb_dim);
        let mut rng = Pcg32::from_seed_stream(seed, streams::INIT);
        let b = cfg.batch_size;
        let vb = cfg.vae_batch.max(b);
        let vae = Vae::new(cfg, k, s_dim, p_dim, vb, &mut rng);
        let mut sizes = vec![s_dim];
        sizes.extend_from_slice(&cfg.hidden);
        sizes.push(e + l);
        let mut actor = Mlp::new(&sizes, Activation::Relu, Activation::Tanh);
        torch_init(&mut actor, &mut rng);
        let mut csizes = vec![s_dim + e + l];
        csizes.extend_from_slice(&cfg.hidden);
        csizes.push(1);
        let mut c1 = Mlp::new(&csizes, Activation::Relu, Activation::Identity);
        torch_init(&mut c1, &mut rng);
        let mut c2 = c1.clone();
        torch_init(&mut c2, &mut rng);
        let tw = 2 * s_dim + p_dim + e + l + s_dim + 2;
        let vw = 2 * s_dim + p_dim;
        let (la, lc) = (cfg.lr_actor as f32, cfg.lr_critic as f32);
        Ok(Hyar {
            s_dim,
            param_sizes: param_sizes.to_vec(),
            e_dim: e,
            l_dim: l,
            p_dim,
            actor_target: actor.clone(),
            critic_targets: [c1.clone(), c2.clone()],
            critic_losses: [0.0; 2],
            actor_adam: Adam::new(actor.len(), la),
            critic_adams: [Adam::new(c1.len(), lc), Adam::new(c2.len(), lc)],
            actor_grad: vec![0.0; actor.len()],
            critic_grads: [vec![0.0; c1.len()], vec![0.0; c2.len()]],
            t_actor: actor.tape(b),
            t_actor_target: actor.tape(b),
            t_critics: [c1.tape(b), c2.tape(b)],
            t_critic_targets: [c1.tape(b), c2.tape(b)],
            t_act: actor.tape(1),
            rows: vec![0.0; b * tw],
            labels: vec![0; b],
            bs: vec![0.0; b * s_dim],
            bc: vec![0.0; b * p_dim],
            bde: vec![0.0; b * e],
            bpe: vec![0.0; b * l],
            bs2: vec![0.0; b * s_dim],
            bds: vec![0.0; b * s_dim],
            br: vec![0.0; b],
            bnd: vec![0.0; b],
            etab: vec![0.0; b * e],
            de2: vec![0.0; b * e],
            pe2: vec![0.0; b * l],
            keep_pe: vec![false; b],
            q_in: vec![0.0; b * (s_dim + e + l)],
            next_a: vec![0.0; b * (e + l)],
            y: vec![0.0; b],
            dq: vec![0.0; b],
            da: vec![0.0; b * (e + l)],
            vrows: vec![0.0; vb * vw],
            vlabels: vec![0; vb],
            vs: vec![0.0; vb * s_dim],
            vc: vec![0.0; vb * p_dim],
            vds: vec![0.0; vb * s_dim],
            eps: vec![0.0; vb * l],
            zs: vec![0.0; cfg.c_rate_samples * l],
            replay: RowRing::new(cfg.replay_size, tw),
            embed: RowRing::new(cfg.vae_replay_size, vw),
            c_rate: vec![[1.0, -1.0]; l],
            recon_s: 0.0,
            rng: Pcg32::from_seed_stream(seed, streams::AGENT),
            episodes_done: 0,
            steps: 0,
            updates: 0,
            vae_steps: 0,
            act_label: 0,
            act_de: vec![0.0; e],
            act_pe: vec![0.0; l],
            act_z: vec![0.0; l],
            act_e: vec![0.0; e],
            act_params: vec![0.0; p_dim],
            draw: vec![0.0; param_sizes.iter().sum::<usize>()],
            ds_buf: vec![0.0; s_dim],
            ce: vec![0.0; vb * e],
            vae,
            actor,
            critics: [c1, c2],
            cfg: cfg.clone(),
        })
    }

    /// The configuration.
    pub fn config(&self) -> &HyarConfig {
        &self.cfg
    }
    /// Number of discrete actions.
    pub fn num_actions(&self) -> usize {
        self.param_sizes.len()
    }
    /// Width of the padded parameter vector (the widest action's, at least 1).
    pub fn param_dim(&self) -> usize {
        self.p_dim
    }
    /// TD3-phase episodes ended.
    pub fn episodes(&self) -> u64 {
        self.episodes_done
    }
    /// TD3-phase transitions observed.
    pub fn steps(&self) -> u64 {
        self.steps
    }
    /// TD3 updates (`total_it`).
    pub fn updates(&self) -> u64 {
        self.updates
    }
    /// VAE steps taken.
    pub fn vae_steps(&self) -> u64 {
        self.vae_steps
    }
    /// Transitions in the embedding buffer.
    pub fn embedding_buffer_len(&self) -> usize {
        self.embed.len()
    }
    /// The latent bounds `[up, down]` per latent dimension (`c_rate`).
    pub fn c_rate(&self) -> &[[f32; 2]] {
        &self.c_rate
    }
    /// The VAE's state-change error on the last bounds sample (`recon_s`).
    pub fn recon_s(&self) -> f32 {
        self.recon_s
    }
    /// The target actor (moved towards [`Hyar::actor`] by the soft updates).
    pub fn actor_target(&self) -> &Mlp {
        &self.actor_target
    }
    /// The target critics (moved towards [`Hyar::critics`] by the soft updates).
    pub fn critic_targets(&self) -> &[Mlp; 2] {
        &self.critic_targets
    }
    /// The twin critics' MSE losses at the last TD3 update, before its step (0 before the
    /// first); the authors' `critic_loss` is their sum.
    pub fn critic_losses(&self) -> [f64; 2] {
        self.critic_losses
    }
    /// The actor's gradient at the last update with an actor step, as that step used it
    /// (inverted and clipped).
    pub fn last_actor_grad(&self) -> &[f32] {
        &self.actor_grad
    }
    /// The twin critics' gradients at the last TD3 update.
    pub fn last_critic_grads(&self) -> [&[f32]; 2] {
        [&self.critic_grads[0], &self.critic_grads[1]]
    }
    /// The agent's generator, read-only: a test hook for `examples/dump_hyar_update.rs`, which
    /// replays on a clone the draws the next update will make (replay indices, relabelling and
    /// smoothing noise) so that `reference/compare_hyar_update.py` can feed the same draws to
    /// the authors' code. Reading it changes nothing.
    #[doc(hidden)]
    pub fn rng(&self) -> &Pcg32 {
        &self.rng
    }

    /// The exploration std after the episodes done so far (`expl_noise_initial` annealed
    /// linearly to `expl_noise` over `epsilon_steps` episodes).
    pub fn expl_noise(&self) -> f64 {
        let (a, z, n) = (
            self.cfg.expl_noise_start,
            self.cfg.expl_noise_final,
            self.cfg.expl_noise_episodes,
        );
        if self.episodes_done < n {
            a - (a - z) * (self.episodes_done as f64 / n as f64)
        } else {
            z
        }
    }

    /// The label of the last chosen action.
    pub fn label(&self) -> u8 {
        self.act_label
    }
    /// The last chosen action's own parameters (in `[−1, 1]`).
    pub fn action_params(&self) -> &[f32] {
        &self.act_params[..self.param_sizes[usize::from(self.act_label)]]
    }
    /// The last chosen action's latents `(e, z)` as the actor chose them (with exploration
    /// noise, clipped to `[−1, 1]`; `z` before the bounds map).
    pub fn latents(&self) -> (&[f32], &[f32]) {
        (&self.act_de, &self.act_pe)
    }

    /// Maps a normalised parameter latent in `[−1, 1]` to the VAE's latent space between the
    /// bounds (`true_parameter_action`: `z·median + offset`, `median = (up − down)/2`,
    /// `offset = up − median`).
    pub fn to_vae_latent(&self, z: &[f32], out: &mut [f32]) {
        for ((o, &x), c) in out.iter_mut().zip(z).zip(&self.c_rate) {
            let median = (c[0] - c[1]) / 2.0;
            *o = x * median + (c[0] - median);
        }
    }

    /// A uniformly random action (`PDQNAgent.act` with its hard-coded `rnd < 1.0`): a uniform
    /// label and every parameter uniform in `[−1, 1]`; the chosen action's are kept.
    pub fn random_action(&mut self) -> u8 {
        let k = self.num_actions();
        // Cannot truncate: k <= MAX_ACTIONS.
        let a = self.rng.below(k as u32) as usize;
        for d in &mut self.draw {
            *d = self.rng.uniform(-1.0, 1.0) as f32;
        }
        let off: usize = self.param_sizes[..a].iter().sum();
        self.act_params.fill(0.0);
        let n = self.param_sizes[a];
        self.act_params[..n].copy_from_slice(&self.draw[off..off + n]);
        self.act_de.fill(0.0);
        self.act_pe.fill(0.0);
        // Cannot truncate: a < k <= MAX_ACTIONS.
        self.act_label = a as u8;
        self.act_label
    }

    /// Chooses an action for the scaled state `s`: the actor's latents (plus Gaussian noise of
    /// the current std, clipped to `[−1, 1]`, when `explore`), the nearest embedding's action,
    /// and its parameters decoded from the state, that embedding and the mapped latent. Returns
    /// the label. Without `explore` nothing is drawn.
    pub fn act(&mut self, s: &[f32], explore: bool) -> u8 {
        let (e, l) = (self.e_dim, self.l_dim);
        let out = self.actor.forward(&s[..self.s_dim], 1, &mut self.t_act);
        self.act_de.copy_from_slice(&out[..e]);
        self.act_pe.copy_from_slice(&out[e..e + l]);
        if explore {
            let sd = self.expl_noise();
            for x in self.act_de.iter_mut().chain(self.act_pe.iter_mut()) {
                *x = (f64::from(*x) + sd * normal(&mut self.rng)).clamp(-1.0, 1.0) as f32;
            }
        }
        let a = self.vae.nearest(&self.act_de);
        let mut z = core::mem::take(&mut self.act_z);
        self.to_vae_latent(&self.act_pe, &mut z);
        self.act_z = z;
        self.vae.embedding(a, &mut self.act_e);
        self.vae
            .decode(&s[..self.s_dim], &self.act_e, &self.act_z, 1);
        let n = self.param_sizes[a];
        self.act_params.fill(0.0);
        self.act_params[..n].copy_from_slice(&self.vae.recon_c()[..n]);
        // Cannot truncate: a < K <= MAX_ACTIONS.
        self.act_label = a as u8;
        self.act_label
    }

    /// Stores a warm-up transition of the last [`Hyar::random_action`] in the embedding buffer.
    pub fn observe_warmup(&mut self, s: &[f32], s2: &[f32]) {
        for ((d, &b), &a) in self.ds_buf.iter_mut().zip(s2).zip(s) {
            *d = b - a;
        }
        self.embed
            .push(self.act_label, &[s, &self.act_params[..], &self.ds_buf[..]]);
    }

    /// Stores a TD3-phase transition of the last [`Hyar::act`] (its label, parameters and
    /// latents; reward already scaled) in both buffers.
    pub fn observe(&mut self, s: &[f32], r: f32, s2: &[f32], terminal: bool) {
        let (de, pe, params) = (
            core::mem::take(&mut self.act_de),
            core::mem::take(&mut self.act_pe),
            core::mem::take(&mut self.act_params),
        );
        self.store(s, self.act_label, &params, &de, &pe, r, s2, terminal);
        (self.act_de, self.act_pe, self.act_params) = (de, pe, params);
    }

    /// Stores a TD3-phase transition in both buffers: state `s`, label, padded parameters
    /// (`P` values), the latents `de` (`E`) and `pe` (`L`) as the actor chose them, the
    /// (scaled) reward and the next state.
    #[allow(clippy::too_many_arguments)]
    pub fn store(
        &mut self,
        s: &[f32],
        label: u8,
        params: &[f32],
        de: &[f32],
        pe: &[f32],
        r: f32,
        s2: &[f32],
        terminal: bool,
    ) {
        self.steps += 1;
        for ((d, &b), &a) in self.ds_buf.iter_mut().zip(s2).zip(s) {
            *d = b - a;
        }
        let tail = [r, if terminal { 0.0 } else { 1.0 }];
        self.replay
            .push(label, &[s, params, de, pe, s2, &self.ds_buf[..], &tail[..]]);
        self.embed.push(label, &[s, params, &self.ds_buf[..]]);
    }

    /// One TD3 update once `learning_starts` TD3-phase transitions are stored
    /// (`cur_step >= start_timesteps`).
    pub fn maybe_train(&mut self) {
        if self.steps >= self.cfg.learning_starts && !self.replay.is_empty() {
            self.train_step();
        }
    }

    /// Ends a TD3-phase episode: the exploration schedule advances, and every
    /// `vae_update_every` episodes from `vae_update_after` on, the VAE trains for
    /// `vae_update_steps` steps and the latent bounds are drawn again.
    pub fn end_episode(&mut self) {
        self.episodes_done += 1;
        let t = self.episodes_done;
        if self.cfg.vae_update_steps > 0
            && t.is_multiple_of(self.cfg.vae_update_every)
            && t >= self.cfg.vae_update_after
        {
            self.vae_train(self.cfg.vae_update_steps);
            self.update_c_rate();
        }
    }

    /// The VAE's pre-training on the warm-up transitions (`vae_initial_steps`), then the first
    /// latent bounds. Returns the VAE steps run. Nothing happens on an empty buffer.
    pub fn pretrain_vae(&mut self) -> u64 {
        if self.embed.is_empty() {
            return 0;
        }
        let n = self.vae_train(self.cfg.vae_initial_steps);
        self.update_c_rate();
        n
    }

    /// `vae_train`: VAE steps on minibatches of the embedding buffer, at least `steps` and at
    /// most `steps + 10`, stopping once `steps` are done and the mean of the last 5 losses
    /// plus 1e-5 is not below the mean of the last 10. Returns the steps run.
    pub fn vae_train(&mut self, steps: u64) -> u64 {
        if self.embed.is_empty() {
            return 0;
        }
        let (b, sd, p, l) = (self.cfg.vae_batch, self.s_dim, self.p_dim, self.l_dim);
        let vw = 2 * sd + p;
        let mut last = [0.0f64; 10];
        let mut run = 0u64;
        for counter in 0..steps.saturating_add(10) {
            self.embed.sample(
                &mut self.rng,
                &mut self.vrows[..b * vw],
                &mut self.vlabels[..b],
            );
            for r in 0..b {
                let row = &self.vrows[r * vw..(r + 1) * vw];
                self.vs[r * sd..(r + 1) * sd].copy_from_slice(&row[..sd]);
                self.vc[r * p..(r + 1) * p].copy_from_slice(&row[sd..sd + p]);
                self.vds[r * sd..(r + 1) * sd].copy_from_slice(&row[sd + p..]);
            }
            for x in &mut self.eps[..b * l] {
                *x = normal(&mut self.rng) as f32;
            }
            let loss = self
                .vae
                .loss_grad(&self.vs, &self.vlabels, &self.vc, &self.vds, &self.eps, b)
                .total;
            self.vae.adam_step();
            run += 1;
            last.rotate_left(1);
            last[9] = loss;
            let have = (counter + 1).min(10) as usize;
            let recent = &last[10 - have..];
            if counter + 1 >= steps
                && mean(&recent[have.saturating_sub(5)..]) + 1e-5 >= mean(recent)
            {
                break;
            }
        }
        self.vae_steps += run;
        run
    }

    /// `get_c_rate`: encodes `c_rate_samples` transitions drawn from the embedding buffer,
    /// draws a latent for each, and sets each dimension's bounds to the sorted sample's entries
    /// `border` and `n − border − 1` (`border = ⌊percent·n/100⌋`); `recon_s` is the state head's
    /// MSE on the same sample (decoding another draw, as the authors' VAE forward does).
    pub fn update_c_rate(&mut self) {
        if self.embed.is_empty() {
            return;
        }
        let (sd, p, l) = (self.s_dim, self.p_dim, self.l_dim);
        let vw = 2 * sd + p;
        let n = self.cfg.c_rate_samples;
        let chunk = self.vae.max_batch();
        let (mut err, mut done) = (0.0f64, 0);
        while done < n {
            let m = chunk.min(n - done);
            self.embed.sample(
                &mut self.rng,
                &mut self.vrows[..m * vw],
                &mut self.vlabels[..m],
            );
            for r in 0..m {
                let row = &self.vrows[r * vw..(r + 1) * vw];
                self.vs[r * sd..(r + 1) * sd].copy_from_slice(&row[..sd]);
                self.vc[r * p..(r + 1) * p].copy_from_slice(&row[sd..sd + p]);
                self.vds[r * sd..(r + 1) * sd].copy_from_slice(&row[sd + p..]);
                let a = usize::from(self.vlabels[r]);
                self.vae
                    .embedding(a, &mut self.ce[r * self.e_dim..(r + 1) * self.e_dim]);
            }
            self.vae.encode(&self.vs, &self.ce, &self.vc, m);
            for r in 0..m {
                for j in 0..l {
                    let i = r * l + j;
                    let (mu, sg) = (self.vae.mean(m)[i], self.vae.std(m)[i]);
                    self.zs[j * n + done + r] = mu + sg * normal(&mut self.rng) as f32;
                    self.eps[i] = mu + sg * normal(&mut self.rng) as f32;
                }
            }
            self.vae.decode(&self.vs, &self.ce, &self.eps, m);
            for (&y, &t) in self.vae.recon_s().iter().zip(&self.vds[..m * sd]) {
                let d = f64::from(y) - f64::from(t);
                err += d * d;
            }
            done += m;
        }
        let border = self.cfg.c_rate_border();
        for j in 0..l {
            self.c_rate[j] = percentile_bounds(&mut self.zs[j * n..(j + 1) * n], border);
        }
        self.recon_s = (err / (n * sd) as f64) as f32;
    }

    /// One TD3 update (`P_TD3_relable.TD3.train`): a minibatch from the TD3 buffer, its latents
    /// relabelled against the current representation, the twin critics' step towards the
    /// smoothed target, and every `policy_freq`-th update the actor's step (inverting
    /// gradients, norm clipping) and the soft updates.
    pub fn train_step(&mut self) {
        self.updates += 1;
        self.sample_batch();
        self.relabel_batch();
        self.td3_step();
    }

    /// Draws a TD3 minibatch from the TD3 buffer into the update's buffers.
    pub fn sample_batch(&mut self) {
        let (b, sd, p, e, l) = (
            self.cfg.batch_size,
            self.s_dim,
            self.p_dim,
            self.e_dim,
            self.l_dim,
        );
        let tw = 2 * sd + p + e + l + sd + 2;
        self.replay.sample(
            &mut self.rng,
            &mut self.rows[..b * tw],
            &mut self.labels[..b],
        );
        for r in 0..b {
            let row = &self.rows[r * tw..(r + 1) * tw];
            let mut o = 0;
            let mut take = |dst: &mut [f32], w: usize| {
                dst[r * w..(r + 1) * w].copy_from_slice(&row[o..o + w]);
                o += w;
            };
            take(&mut self.bs, sd);
            take(&mut self.bc, p);
            take(&mut self.bde, e);
            take(&mut self.bpe, l);
            take(&mut self.bs2, sd);
            take(&mut self.bds, sd);
            take(&mut self.br, 1);
            take(&mut self.bnd, 1);
        }
    }

    /// The relabelled latents of the sampled minibatch, `(e, z)` (`b × E`, `b × L`), after
    /// [`Hyar::relabel_batch`].
    pub fn relabelled(&self) -> (&[f32], &[f32]) {
        (&self.de2, &self.pe2)
    }

    /// Sets the latent bounds and `recon_s` (normally [`Hyar::update_c_rate`]'s; for tests).
    pub fn set_bounds(&mut self, c_rate: &[[f32; 2]], recon_s: f32) {
        self.c_rate.copy_from_slice(c_rate);
        self.recon_s = recon_s;
    }

    /// The representation-shift relabelling of the sampled minibatch (the first block of
    /// `P_TD3_relable.TD3.train`).
    pub fn relabel_batch(&mut self) {
        let cfg = &self.cfg;
        let (b, sd, e, l) = (cfg.batch_size, self.s_dim, self.e_dim, self.l_dim);
        let (noise_clip, relabel_noise) = (cfg.noise_clip, cfg.relabel_noise);
        // Discrete relabelling: a stored embedding that no longer decodes to its action is
        // replaced by the action's current embedding plus clipped noise.
        for r in 0..b {
            let a = usize::from(self.labels[r]);
            self.vae.embedding(a, &mut self.etab[r * e..(r + 1) * e]);
            let keep = self.vae.nearest(&self.bde[r * e..(r + 1) * e]) == a;
            for j in 0..e {
                let i = r * e + j;
                let n = (normal(&mut self.rng) * relabel_noise).clamp(-noise_clip, noise_clip);
                let fresh = (f64::from(self.etab[i]) + n).clamp(-1.0, 1.0) as f32;
                self.de2[i] = if keep { self.bde[i] } else { fresh }.clamp(-1.0, 1.0);
            }
        }
        // Parameter relabelling: the state change predicted from the stored latent (the
        // authors decode the stored *normalised* latent here, unmapped) against the observed
        // one; where the error reaches factor·recon_s the latent is drawn again from the
        // encoder and normalised by the bounds.
        self.vae.decode(&self.bs, &self.etab, &self.bpe, b);
        let limit = f64::from(self.recon_s) * self.cfg.relabel_factor;
        {
            let rs = self.vae.recon_s();
            for r in 0..b {
                let err = rs[r * sd..(r + 1) * sd]
                    .iter()
                    .zip(&self.bds[r * sd..(r + 1) * sd])
                    .map(|(&y, &t)| {
                        let d = f64::from(y) - f64::from(t);
                        d * d
                    })
                    .sum::<f64>()
                    / sd as f64;
                self.keep_pe[r] = err < limit;
            }
        }
        self.vae.encode(&self.bs, &self.etab, &self.bc, b);
        for r in 0..b {
            for j in 0..l {
                let i = r * l + j;
                let z = self.vae.mean(b)[i] + self.vae.std(b)[i] * normal(&mut self.rng) as f32;
                let c = self.c_rate[j];
                let median = (c[0] - c[1]) / 2.0;
                let fresh = (z - (c[0] - median)) / median;
                let v = if self.keep_pe[r] { self.bpe[i] } else { fresh };
                self.pe2[i] = v.clamp(-1.0, 1.0);
            }
        }
    }

    /// The TD3 step on the relabelled minibatch: the critics' step, and every
    /// `policy_freq`-th update the actor's step and the soft updates.
    fn td3_step(&mut self) {
        let (b, sd, e, l) = (self.cfg.batch_size, self.s_dim, self.e_dim, self.l_dim);
        let noise_clip = self.cfg.noise_clip;
        // The target: smoothed target policy, the smaller target critic.
        let w = e + l;
        let (pn, gamma) = (self.cfg.policy_noise, self.cfg.gamma as f32);
        {
            let na = self
                .actor_target
                .forward(&self.bs2, b, &mut self.t_actor_target);
            for (o, &v) in self.next_a[..b * w].iter_mut().zip(na) {
                let n = (normal(&mut self.rng) * pn).clamp(-noise_clip, noise_clip);
                *o = (f64::from(v) + n).clamp(-1.0, 1.0) as f32;
            }
        }
        concat_rows(&mut self.q_in, &self.bs2, sd, &self.next_a, w, b);
        let q1 = self.critic_targets[0].forward(&self.q_in, b, &mut self.t_critic_targets[0]);
        self.y[..b].copy_from_slice(q1);
        let q2 = self.critic_targets[1].forward(&self.q_in, b, &mut self.t_critic_targets[1]);
        for (((y, &r), &nd), &q2) in self.y[..b].iter_mut().zip(&self.br).zip(&self.bnd).zip(q2) {
            *y = r + nd * gamma * y.min(q2);
        }
        // The critics' step on the relabelled latents.
        for r in 0..b {
            let row = &mut self.q_in[r * (sd + w)..(r + 1) * (sd + w)];
            row[..sd].copy_from_slice(&self.bs[r * sd..(r + 1) * sd]);
            row[sd..sd + e].copy_from_slice(&self.de2[r * e..(r + 1) * e]);
            row[sd + e..].copy_from_slice(&self.pe2[r * l..(r + 1) * l]);
        }
        for i in 0..2 {
            self.critic_grads[i].fill(0.0);
            self.critic_losses[i] = critic_loss_grad(
                &self.critics[i],
                &mut self.t_critics[i],
                &self.q_in,
                &self.y,
                b,
                &mut self.dq,
                &mut self.critic_grads[i],
            );
            self.critic_adams[i].step(&mut self.critics[i].params, &self.critic_grads[i]);
        }
        if self.updates.is_multiple_of(self.cfg.policy_freq) {
            self.actor_grad.fill(0.0);
            actor_grad(
                &self.actor,
                &mut self.t_actor,
                &self.critics[0],
                &mut self.t_critics[0],
                &self.bs,
                b,
                &mut self.q_in,
                &mut self.dq,
                &mut self.da,
                &mut self.actor_grad,
                true,
            );
            clip_grad_norm(&mut self.actor_grad, self.cfg.actor_clip_grad as f32);
            self.actor_adam
                .step(&mut self.actor.params, &self.actor_grad);
            let tau = self.cfg.tau as f32;
            for i in 0..2 {
                self.critic_targets[i].soft_update(&self.critics[i], tau);
            }
            self.actor_target.soft_update(&self.actor, tau);
        }
    }

    /// Makes every target network equal to its network (for tests).
    pub fn sync_targets(&mut self) {
        self.actor_target = self.actor.clone();
        self.critic_targets = self.critics.clone();
    }
}

/// The outcome of one [`HyarRunner::train_episode`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TrainEpisode {
    /// The exploring part (the transitions stored).
    pub episode: Episode,
    /// The step count reached a multiple of `periodic_eval_every`: the episode was finished
    /// greedily (nothing stored), and the authors evaluate now, before
    /// [`Hyar::end_episode`].
    pub eval_due: bool,
}

/// The observation buffers of the authors' loops (allocated once).
#[derive(Clone, Debug)]
pub struct HyarRunner {
    s: Vec<f32>,
    s2: Vec<f32>,
}

impl HyarRunner {
    /// Buffers for observations of `obs_dim` values.
    pub fn new(obs_dim: usize) -> Self {
        HyarRunner {
            s: vec![0.0; obs_dim],
            s2: vec![0.0; obs_dim],
        }
    }

    /// One random-policy warm-up episode; its transitions go to the embedding buffer only.
    pub fn warmup_episode<E: Env>(
        &mut self,
        agent: &mut Hyar,
        env: &mut Scaled<E>,
        rng: &mut Pcg32,
    ) -> Episode {
        let horizon = agent.config().horizon;
        env.reset(rng, &mut self.s);
        agent.random_action();
        let mut ep = Episode {
            ret: 0.0,
            success: false,
            steps: 0,
        };
        for _ in 0..horizon {
            let out = env.step(agent.label(), agent.action_params(), rng, &mut self.s2);
            ep.steps += 1;
            ep.ret += out.reward;
            ep.success |= out.success;
            agent.observe_warmup(&self.s, &self.s2);
            agent.random_action();
            core::mem::swap(&mut self.s, &mut self.s2);
            if out.terminated || out.truncated {
                break;
            }
        }
        ep
    }

    /// One TD3-phase training episode as the authors' loop runs it: choose (with noise),
    /// update, then per step: act, store, choose the next action, update. When the TD3 step
    /// count reaches a multiple of `periodic_eval_every` the rest of the episode is played
    /// greedily without storing (at most to the horizon) and `eval_due` is set. The caller
    /// then evaluates if due, and calls [`Hyar::end_episode`].
    pub fn train_episode<E: Env>(
        &mut self,
        agent: &mut Hyar,
        env: &mut Scaled<E>,
        rng: &mut Pcg32,
    ) -> TrainEpisode {
        let horizon = agent.config().horizon;
        let scale = agent.config().reward_scale;
        let every = agent.config().periodic_eval_every;
        env.reset(rng, &mut self.s);
        agent.act(&self.s, true);
        agent.maybe_train();
        let mut ep = Episode {
            ret: 0.0,
            success: false,
            steps: 0,
        };
        let mut eval_due = false;
        for _ in 0..horizon {
            let out = env.step(agent.label(), agent.action_params(), rng, &mut self.s2);
            ep.steps += 1;
            ep.ret += out.reward;
            ep.success |= out.success;
            agent.observe(
                &self.s,
                (out.reward * scale) as f32,
                &self.s2,
                out.terminated,
            );
            agent.act(&self.s2, true);
            core::mem::swap(&mut self.s, &mut self.s2);
            agent.maybe_train();
            let mut done = out.terminated || out.truncated;
            if every > 0 && agent.steps().is_multiple_of(every) {
                let mut n = ep.steps;
                while !done && n < horizon {
                    agent.act(&self.s, false);
                    let o = env.step(agent.label(), agent.action_params(), rng, &mut self.s2);
                    core::mem::swap(&mut self.s, &mut self.s2);
                    done = o.terminated || o.truncated;
                    n += 1;
                }
                eval_due = true;
                done = true;
            }
            if done {
                break;
            }
        }
        TrainEpisode {
            episode: ep,
            eval_due,
        }
    }

    /// One greedy episode (no exploration, no learning, no draw from the agent's generator).
    pub fn eval_episode<E: Env>(
        &mut self,
        agent: &mut Hyar,
        env: &mut Scaled<E>,
        rng: &mut Pcg32,
    ) -> Episode {
        let horizon = agent.config().horizon;
        env.reset(rng, &mut self.s);
        let mut ep = Episode {
            ret: 0.0,
            success: false,
            steps: 0,
        };
        for _ in 0..horizon {
            agent.act(&self.s, false);
            let out = env.step(agent.label(), agent.action_params(), rng, &mut self.s2);
            ep.steps += 1;
            ep.ret += out.reward;
            ep.success |= out.success;
            core::mem::swap(&mut self.s, &mut self.s2);
            if out.terminated || out.truncated {
                break;
            }
        }
        ep
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn row_ring_overwrites_the_oldest() {
        let mut r = RowRing::new(2, 2);
        for k in 0..3u8 {
            let v = f32::from(k);
            r.push(k, &[&[v], &[v + 0.5]]);
        }
        assert_eq!(r.len(), 2);
        let mut rows = vec![0.0; 200];
        let mut labels = vec![0u8; 100];
        r.sample(&mut Pcg32::new(1, 1), &mut rows, &mut labels);
        let mut seen = [false; 3];
        for (b, &k) in labels.iter().enumerate() {
            seen[usize::from(k)] = true;
            assert_eq!(rows[2 * b], f32::from(k));
            assert_eq!(rows[2 * b + 1], f32::from(k) + 0.5);
        }
        assert_eq!(seen, [false, true, true]);
    }

    #[test]
    fn inverting_gradients_scales_by_the_distance_to_the_bound_pointed_at() {
        let mut g = [1.0, 1.0, -1.0, -2.0, 0.0];
        invert_gradients(&mut g, &[0.5, -1.0, 0.5, -0.5, 0.3]);
        assert_eq!(g, [0.25, 1.0, -0.75, -0.5, 0.0]);
    }
}
