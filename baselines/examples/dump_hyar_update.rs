//! Writes what `reference/compare_hyar_update.py` needs to check HyAR-TD3's updates step by
//! step against the authors' PyTorch code: the gym-goal agent (17 state features, 3 actions
//! with parameter sizes [2, 1, 1], the reference preset's defaults, seed 0), then
//!
//! * **VAE**: its initial weights; a fixed batch of `vae_batch` (64) transitions; for each of
//!   three steps the reparameterisation draws `eps` (what `Hyar::vae_train` draws before each
//!   `Vae::loss_grad`), the loss terms and the gradient before the step, and every weight
//!   after `Vae::adam_step`. The steps run on a copy of the VAE; TD3 below uses the initial one.
//! * **TD3**: the actor's and both critics' initial weights (the targets start equal to them;
//!   checked here); 128 stored transitions; the latent bounds and `recon_s` (set so that about
//!   half the stored latents pass the relabelling's state-change test, and half do not); for
//!   each of six `Hyar::train_step`s (three with an actor step and soft updates, policy_freq
//!   2) every draw it makes, replayed on a clone of the agent's generator: the 128 replay
//!   indices, the discrete relabelling noise (128 × 6), the encoder draws of the parameter
//!   relabelling (128 × 6) and the target-smoothing noise (128 × 12); then the critics'
//!   losses and gradients (and the actor's, at its steps), the relabelled latents, and the
//!   weights of the actor, the critics and their targets after the update.
//! * **Greedy actions** of the updated agent (`Hyar::act` without exploration, which draws
//!   nothing) on 16 states: labels and parameters.
//! * **`Hyar::vae_train(12)` then `Hyar::update_c_rate`** (what the VAE schedule runs) on the
//!   embedding buffer, which holds the 128 transitions above, from the initial VAE: the steps
//!   it ran (the stopping rule decides), its draws replayed as above (per step 64 indices and
//!   64 × 6 reparameterisation draws; then the bounds sample's 5 000 indices and, per row and
//!   latent, the sampled latent's draw and the decoded latent's), the VAE's weights, the
//!   bounds and `recon_s`.
//!
//! Each replay is checked here: after the call, the agent's generator must equal the clone
//! that replayed its draws (and a wrong order would fail the comparison: the smoothing noise
//! enters every critic's target).
//!
//! `cargo run --release -p pearl-baselines --example dump_hyar_update -- OUT.json`

use std::fmt::Write;

use baselines::hyar::Hyar;
use baselines::hyar_config::{GYM_GOAL_HYAR_PRESET, HyarPreset};
use baselines::nn::normal;
use pearl_core::rng::Pcg32;

fn arr(name: &str, v: &[f32], out: &mut String) {
    let _ = write!(out, "\"{name}\": [");
    for (i, x) in v.iter().enumerate() {
        if i > 0 {
            out.push(',');
        }
        // `{:e}` prints the shortest digits that read back as the same f32.
        let _ = write!(out, "{x:e}");
    }
    out.push_str("],\n");
}

fn num(name: &str, x: f64, out: &mut String) {
    let _ = writeln!(out, "\"{name}\": {x:e},");
}

const VAE_PARTS: [&str; 9] = [
    "emb", "enc_se", "enc_p", "enc", "dec_se", "dec_z", "dec", "dec_c", "dec_s",
];

fn vae_params(agent_vae: &mut baselines::hyar::Vae, tag: &str, out: &mut String) {
    for (name, p) in VAE_PARTS.iter().zip(agent_vae.params_mut()) {
        arr(&format!("{tag}_{name}"), p, out);
    }
}

fn td3_params(agent: &Hyar, tag: &str, out: &mut String) {
    arr(&format!("{tag}_actor"), &agent.actor.params, out);
    arr(&format!("{tag}_critic0"), &agent.critics[0].params, out);
    arr(&format!("{tag}_critic1"), &agent.critics[1].params, out);
    arr(&format!("{tag}_actor_t"), &agent.actor_target().params, out);
    arr(
        &format!("{tag}_critic0_t"),
        &agent.critic_targets()[0].params,
        out,
    );
    arr(
        &format!("{tag}_critic1_t"),
        &agent.critic_targets()[1].params,
        out,
    );
}

fn fail(msg: &str) -> ! {
    eprintln!("{msg}");
    std::process::exit(1)
}

fn main() {
    let Some(path) = std::env::args().nth(1) else {
        eprintln!("usage: dump_hyar_update OUT.json");
        std::process::exit(2)
    };
    let cfg = match HyarPreset::from_toml(GYM_GOAL_HYAR_PRESET) {
        Ok(p) => p.hyar,
        Err(e) => fail(&format!("the reference preset does not load: {e}")),
    };
    let (sd, k, p) = (17, 3, 2);
    let sizes = [2, 1, 1];
    let Ok(mut agent) = Hyar::new(&cfg, sd, &sizes, 0) else {
        fail("the gym-goal agent could not be built")
    };
    let (e, l) = (cfg.discrete_emb_dim, cfg.parameter_emb_dim);
    let mut rng = Pcg32::new(42, 7);
    let mut r = |n: usize, lo: f64, hi: f64| -> Vec<f32> {
        (0..n).map(|_| rng.uniform(lo, hi) as f32).collect()
    };
    let mut s = String::from("{\n");
    let _ = writeln!(
        s,
        "\"s_dim\": {sd}, \"k\": {k}, \"p_dim\": {p}, \"e_dim\": {e}, \"l_dim\": {l}, \
         \"batch\": {}, \"vae_batch\": {},",
        cfg.batch_size, cfg.vae_batch
    );

    // ---- The VAE: three steps on one batch, on a copy. ----
    let vb = cfg.vae_batch;
    let mut vae = agent.vae.clone();
    vae_params(&mut vae, "vae0", &mut s);
    let v_s = r(vb * sd, -1.0, 1.0);
    let v_labels: Vec<u8> = (0..vb).map(|i| ((i * 5 + 1) % k) as u8).collect();
    // Padded parameters: a one-parameter action's second column is 0, as the authors store it.
    let mut v_c = r(vb * p, -1.0, 1.0);
    for (i, &a) in v_labels.iter().enumerate() {
        if sizes[usize::from(a)] == 1 {
            v_c[i * p + 1] = 0.0;
        }
    }
    let v_ds = r(vb * sd, -0.3, 0.3);
    arr("vae_s", &v_s, &mut s);
    arr(
        "vae_labels",
        &v_labels.iter().map(|&a| f32::from(a)).collect::<Vec<_>>(),
        &mut s,
    );
    arr("vae_c", &v_c, &mut s);
    arr("vae_ds", &v_ds, &mut s);
    let mut noise = Pcg32::new(43, 9);
    for step in 1..=3 {
        let eps: Vec<f32> = (0..vb * l).map(|_| normal(&mut noise) as f32).collect();
        let losses = vae.loss_grad(&v_s, &v_labels, &v_c, &v_ds, &eps, vb);
        for (name, g) in VAE_PARTS.iter().zip(vae.grads()) {
            arr(&format!("vae_g{step}_{name}"), g, &mut s);
        }
        vae.adam_step();
        arr(&format!("vae_eps{step}"), &eps, &mut s);
        num(&format!("vae_loss{step}"), losses.total, &mut s);
        num(&format!("vae_recon_s{step}"), losses.recon_s, &mut s);
        num(&format!("vae_recon_c{step}"), losses.recon_c, &mut s);
        num(&format!("vae_kl{step}"), losses.kl, &mut s);
        vae_params(&mut vae, &format!("vae{step}"), &mut s);
    }

    // ---- TD3: six updates from 128 stored transitions. ----
    if agent.actor_target().params != agent.actor.params
        || agent.critic_targets()[0].params != agent.critics[0].params
        || agent.critic_targets()[1].params != agent.critics[1].params
    {
        fail("the targets do not start equal to their networks");
    }
    td3_params(&agent, "td0", &mut s);
    let n = cfg.batch_size;
    let t_s = r(n * sd, -1.0, 1.0);
    let t_labels: Vec<u8> = (0..n).map(|i| ((i * 7) % k) as u8).collect();
    let mut t_c = r(n * p, -1.0, 1.0);
    for (i, &a) in t_labels.iter().enumerate() {
        if sizes[usize::from(a)] == 1 {
            t_c[i * p + 1] = 0.0;
        }
    }
    let t_de = r(n * e, -1.0, 1.0);
    let t_pe = r(n * l, -1.0, 1.0);
    let step = r(n * sd, -0.3, 0.3);
    let t_s2: Vec<f32> = t_s.iter().zip(&step).map(|(&a, &d)| a + d).collect();
    let t_r = r(n, -0.5, 1.0);
    let t_term: Vec<bool> = (0..n).map(|i| i % 5 == 0).collect();
    for i in 0..n {
        agent.store(
            &t_s[i * sd..(i + 1) * sd],
            t_labels[i],
            &t_c[i * p..(i + 1) * p],
            &t_de[i * e..(i + 1) * e],
            &t_pe[i * l..(i + 1) * l],
            t_r[i],
            &t_s2[i * sd..(i + 1) * sd],
            t_term[i],
        );
    }
    // The state change as `Hyar::store` computes it.
    let t_ds: Vec<f32> = t_s2.iter().zip(&t_s).map(|(&b, &a)| b - a).collect();
    arr("td_s", &t_s, &mut s);
    arr(
        "td_labels",
        &t_labels.iter().map(|&a| f32::from(a)).collect::<Vec<_>>(),
        &mut s,
    );
    arr("td_c", &t_c, &mut s);
    arr("td_de", &t_de, &mut s);
    arr("td_pe", &t_pe, &mut s);
    arr("td_s2", &t_s2, &mut s);
    arr("td_ds", &t_ds, &mut s);
    arr("td_r", &t_r, &mut s);
    let nd: Vec<f32> = t_term.iter().map(|&t| if t { 0.0 } else { 1.0 }).collect();
    arr("td_nd", &nd, &mut s);
    // Latent bounds `[up, down]` per dimension, and `recon_s` between two consecutive sorted
    // state-change errors of the stored latents near the median (the test is `err < 5·recon_s`;
    // the VAE does not change during TD3 updates, so the errors are those of every update).
    let c_rate: Vec<[f32; 2]> = (0..l)
        .map(|j| {
            let up = 0.8 + 0.15 * j as f32;
            [up, -up - 0.3 + 0.1 * j as f32]
        })
        .collect();
    let mut emb = vec![0.0f32; n * e];
    for (i, &a) in t_labels.iter().enumerate() {
        agent
            .vae
            .embedding(usize::from(a), &mut emb[i * e..(i + 1) * e]);
    }
    agent.vae.decode(&t_s, &emb, &t_pe, n);
    let mut errs: Vec<f64> = (0..n)
        .map(|i| {
            agent.vae.recon_s()[i * sd..(i + 1) * sd]
                .iter()
                .zip(&t_ds[i * sd..(i + 1) * sd])
                .map(|(&y, &t)| {
                    let d = f64::from(y) - f64::from(t);
                    d * d
                })
                .sum::<f64>()
                / sd as f64
        })
        .collect();
    errs.sort_by(f64::total_cmp);
    let (lo, hi) = (errs[n / 2 - 1], errs[n / 2]);
    let recon_s = ((lo + hi) / 2.0 / cfg.relabel_factor) as f32;
    agent.set_bounds(&c_rate, recon_s);
    let flat: Vec<f32> = c_rate.iter().flatten().copied().collect();
    arr("c_rate", &flat, &mut s);
    num("recon_s", f64::from(recon_s), &mut s);
    // How far the nearest errors are from the limit, relative to it (ties would make the
    // kept/relabelled split depend on rounding).
    num("limit_margin", (hi - lo) / (hi + lo), &mut s);

    let tw_draws = |g: &mut Pcg32, m: usize| -> Vec<f32> {
        (0..m).map(|_| normal(g) as f32).collect::<Vec<_>>()
    };
    for u in 1..=6 {
        // The draws of `train_step`, in its order: the replay indices, then per row the
        // discrete relabelling noise, then the encoder draws, then the smoothing noise.
        let mut g = agent.rng().clone();
        // Cannot truncate: 128 stored rows.
        let idx: Vec<f32> = (0..n).map(|_| g.below(n as u32) as f32).collect();
        let d_noise = tw_draws(&mut g, n * e);
        let z_noise = tw_draws(&mut g, n * l);
        let smooth = tw_draws(&mut g, n * (e + l));
        agent.train_step();
        if agent.rng() != &g {
            fail("the replayed draws are not all the update made");
        }
        arr(&format!("idx{u}"), &idx, &mut s);
        arr(&format!("d_noise{u}"), &d_noise, &mut s);
        arr(&format!("z_noise{u}"), &z_noise, &mut s);
        arr(&format!("smooth{u}"), &smooth, &mut s);
        let [l1, l2] = agent.critic_losses();
        num(&format!("critic_loss1_{u}"), l1, &mut s);
        num(&format!("critic_loss2_{u}"), l2, &mut s);
        let [g1, g2] = agent.last_critic_grads();
        arr(&format!("g_critic0_{u}"), g1, &mut s);
        arr(&format!("g_critic1_{u}"), g2, &mut s);
        if u % 2 == 0 {
            arr(&format!("g_actor_{u}"), agent.last_actor_grad(), &mut s);
        }
        let (de2, pe2) = agent.relabelled();
        arr(&format!("de2_{u}"), de2, &mut s);
        arr(&format!("pe2_{u}"), pe2, &mut s);
        td3_params(&agent, &format!("td{u}"), &mut s);
    }

    // ---- Greedy actions of the updated agent (no draws), with the bounds set above. ----
    let n_act = 16;
    let a_s = r(n_act * sd, -1.0, 1.0);
    let mut a_labels = Vec::with_capacity(n_act);
    let mut a_params = vec![0.0f32; n_act * p];
    for i in 0..n_act {
        let a = agent.act(&a_s[i * sd..(i + 1) * sd], false);
        a_labels.push(f32::from(a));
        let ps = agent.action_params();
        a_params[i * p..i * p + ps.len()].copy_from_slice(ps);
    }
    arr("act_s", &a_s, &mut s);
    arr("act_labels", &a_labels, &mut s);
    arr("act_params", &a_params, &mut s);

    // ---- `vae_train` then `update_c_rate` (the VAE schedule's pair) on the embedding buffer
    // (the 128 transitions stored above), with every draw replayed: per step 64 indices and
    // 64 × 6 reparameterisation draws; then per chunk of at most 128 rows the indices and, per
    // row and latent, a draw for the bounds' sample and one for the decoded latent. ----
    let vae_steps = 12u64;
    let mut g = agent.rng().clone();
    let m = agent.embedding_buffer_len();
    // Cannot truncate: 128 stored rows.
    let below = |g: &mut Pcg32, k: usize| -> Vec<f32> {
        (0..k).map(|_| g.below(m as u32) as f32).collect()
    };
    let (mut v_idx, mut v_eps, mut after) = (Vec::new(), Vec::new(), Vec::new());
    for _ in 0..vae_steps + 10 {
        v_idx.push(below(&mut g, vb));
        v_eps.push(tw_draws(&mut g, vb * l));
        after.push(g.clone());
    }
    let run = agent.vae_train(vae_steps);
    if run == 0 || agent.rng() != &after[run as usize - 1] {
        fail("the replayed draws of vae_train are not the ones it made");
    }
    let mut g = agent.rng().clone();
    let (ns, chunk) = (cfg.c_rate_samples, agent.vae.max_batch());
    let (mut c_idx, mut c_z, mut c_dec) = (Vec::new(), Vec::new(), Vec::new());
    let mut done = 0;
    while done < ns {
        let k = chunk.min(ns - done);
        c_idx.extend(below(&mut g, k));
        for _ in 0..k * l {
            c_z.push(normal(&mut g) as f32);
            c_dec.push(normal(&mut g) as f32);
        }
        done += k;
    }
    agent.update_c_rate();
    if agent.rng() != &g {
        fail("the replayed draws of update_c_rate are not the ones it made");
    }
    let _ = writeln!(s, "\"vt_steps\": {vae_steps}, \"vt_run\": {run},");
    // Cannot truncate: `run` is at most vae_steps + 10.
    let run = run as usize;
    arr("vt_idx", &v_idx[..run].concat(), &mut s);
    arr("vt_eps", &v_eps[..run].concat(), &mut s);
    vae_params(&mut agent.vae, "vt", &mut s);
    arr("cr_idx", &c_idx, &mut s);
    arr("cr_z", &c_z, &mut s);
    arr("cr_dec", &c_dec, &mut s);
    let flat: Vec<f32> = agent.c_rate().iter().flatten().copied().collect();
    arr("cr_c_rate", &flat, &mut s);
    num("cr_recon_s", f64::from(agent.recon_s()), &mut s);
    s.push_str("\"updates\": 6}\n");
    if let Err(e) = std::fs::write(&path, s) {
        fail(&format!("cannot write {path}: {e}"))
    }
}
