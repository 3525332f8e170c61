//! HyAR-TD3: finite-difference gradient checks of the VAE's loss (every term, through the
//! reparameterisation, the embedding table included) and of TD3's critic and actor losses;
//! inverting gradients; the latent bounds; the relabelling on hand cases; determinism; and
//! learning a small task a random policy fails.
//!
//! Tolerance, as in `gradcheck.rs`: everything is `f32`; central differences with
//! `h = 1e−3` on losses below about 2 have a rounding error near `1e−4`; entries must agree
//! within `2e−3·max(|a|, |n|) + 2e−4`, and each check asserts that some gradient exceeds
//! `1e−2`, so that it cannot pass vacuously. The VAE's losses are summed in `f64`.

// Index loops mirror the formulas they check.
#![allow(clippy::needless_range_loop)]
use baselines::hyar::{
    Hyar, HyarRunner, Vae, actor_grad, critic_loss_grad, invert_gradients, percentile_bounds,
    streams,
};
use baselines::hyar_config::HyarConfig;
use baselines::nn::{Activation, Init, Mlp};
use baselines::train::Episode;
use baselines::wrap::{Scaled, gym_goal};
use pearl_core::env::{Env, Info, StartError, Step};
use pearl_core::rng::Pcg32;
use pearl_core::space::{Action, ActionSpace, ActionSpec, Obs, Param, StateSpace, Var, obs_from};

const H: f32 = 1e-3;

fn close(analytic: &[f32], numeric: &[f32], what: &str) {
    assert_eq!(analytic.len(), numeric.len());
    let mut big = 0.0f32;
    for (i, (&a, &n)) in analytic.iter().zip(numeric).enumerate() {
        let tol = 2e-3 * a.abs().max(n.abs()) + 2e-4;
        assert!(
            (a - n).abs() <= tol,
            "{what}[{i}]: analytic {a} vs numeric {n}"
        );
        big = big.max(a.abs());
    }
    assert!(
        big > 1e-2,
        "{what}: gradients all below 1e-2, the check says nothing"
    );
}

fn rand_vec(rng: &mut Pcg32, n: usize, lo: f64, hi: f64) -> Vec<f32> {
    (0..n).map(|_| rng.uniform(lo, hi) as f32).collect()
}

fn tiny_cfg() -> HyarConfig {
    let mut cfg = HyarConfig::goal();
    cfg.discrete_emb_dim = 3;
    cfg.parameter_emb_dim = 2;
    cfg.vae_hidden = 7;
    cfg.hidden = vec![6, 5];
    cfg.batch_size = 4;
    cfg.vae_batch = 4;
    cfg.c_rate_samples = 200;
    cfg.replay_size = 64;
    cfg.vae_replay_size = 64;
    cfg
}

#[test]
fn vae_loss_gradient_matches_finite_differences() {
    let (k, sd, p, b) = (3, 4, 2, 5);
    let cfg = tiny_cfg();
    let mut rng = Pcg32::new(31, 7);
    let mut vae = Vae::new(&cfg, k, sd, p, b, &mut rng);
    // Larger weights than PyTorch's default, so that every term matters.
    for part in vae.params_mut() {
        for w in part.iter_mut() {
            *w *= 2.5;
        }
    }
    let s = rand_vec(&mut rng, b * sd, -1.0, 1.0);
    let labels: Vec<u8> = (0..b).map(|i| (i % k) as u8).collect();
    let c = rand_vec(&mut rng, b * p, -1.0, 1.0);
    let ds = rand_vec(&mut rng, b * sd, -0.5, 0.5);
    let eps = rand_vec(&mut rng, b * cfg.parameter_emb_dim, -1.5, 1.5);
    let l = vae.loss_grad(&s, &labels, &c, &ds, &eps, b);
    // Every term is present and the total is their sum.
    assert!(
        l.recon_s > 1e-3 && l.recon_c > 1e-3 && l.kl.abs() > 1e-4,
        "{l:?}"
    );
    assert!((l.total - (l.recon_s + l.recon_c + l.kl)).abs() < 1e-12);
    let analytic: Vec<Vec<f32>> = vae.grads().iter().map(|g| g.to_vec()).collect();
    let names = [
        "emb", "enc_se", "enc_p", "enc", "dec_se", "dec_z", "dec", "dec_c", "dec_s",
    ];
    for part in 0..9 {
        let n = analytic[part].len();
        let mut numeric = vec![0.0f32; n];
        for i in 0..n {
            let v = vae.params_mut()[part][i];
            vae.params_mut()[part][i] = v + H;
            let up = vae.losses(&s, &labels, &c, &ds, &eps, b).total;
            vae.params_mut()[part][i] = v - H;
            let down = vae.losses(&s, &labels, &c, &ds, &eps, b).total;
            vae.params_mut()[part][i] = v;
            numeric[i] = ((up - down) / (2.0 * f64::from(H))) as f32;
        }
        close(&analytic[part], &numeric, names[part]);
    }
}

#[test]
fn vae_kl_term_is_the_gaussian_kl_and_log_std_is_clamped() {
    let (k, sd, p, b) = (2, 3, 1, 2);
    let cfg = tiny_cfg();
    let mut rng = Pcg32::new(4, 4);
    let mut vae = Vae::new(&cfg, k, sd, p, b, &mut rng);
    let l = cfg.parameter_emb_dim;
    // Heads: μ = 0.5 for every row, log σ = −10 (clamped to −4).
    let last = vae.enc.layers() - 1;
    let (w, bias) = (vae.enc.weight_range(last), vae.enc.bias_range(last));
    vae.enc.params[w].fill(0.0);
    for j in 0..l {
        vae.enc.params[bias.start + j] = 0.5;
        vae.enc.params[bias.start + l + j] = -10.0;
    }
    let s = vec![0.1; b * sd];
    let c = vec![0.2; b * p];
    vae.encode(&s, &[0.0; 2 * 3], &c, b);
    assert!(vae.mean(b).iter().all(|&m| (m - 0.5).abs() < 1e-6));
    assert!(
        vae.std(b)
            .iter()
            .all(|&x| (x - (-4.0f32).exp()).abs() < 1e-7)
    );
    let eps = vec![0.0; b * l];
    let loss = vae.losses(&s, &[0, 1], &c, &vec![0.0; b * sd], &eps, b);
    // 0.5 · (−0.5) · mean(1 + 2·(−4) − 0.25 − e^{−8}).
    let want = 0.5 * -0.5 * (1.0 - 8.0 - 0.25 - (-8.0f64).exp());
    assert!((loss.kl - want).abs() < 1e-6, "{} vs {want}", loss.kl);
    // Beyond the clamp, log σ's head gets no gradient.
    vae.loss_grad(&s, &[0, 1], &c, &vec![0.0; b * sd], &eps, b);
    let g = vae.grads()[3];
    for j in 0..l {
        assert_eq!(g[bias.start + l + j], 0.0);
        assert!(g[bias.start + j].abs() > 1e-3);
    }
}

#[test]
fn critic_loss_gradient_matches_finite_differences() {
    let mut rng = Pcg32::new(8, 1);
    let mut critic = Mlp::new(&[5, 6, 6, 1], Activation::Relu, Activation::Identity);
    for l in 0..critic.layers() {
        critic.init_layer(l, Init::TorchDefault, &mut rng);
    }
    let b = 6;
    let x = rand_vec(&mut rng, b * 5, -1.0, 1.0);
    let y = rand_vec(&mut rng, b, -1.0, 1.0);
    let mut tape = critic.tape(b);
    let mut dq = vec![0.0; b];
    let mut grad = vec![0.0; critic.len()];
    let loss = critic_loss_grad(&critic, &mut tape, &x, &y, b, &mut dq, &mut grad);
    assert!(loss > 0.01);
    let mut numeric = vec![0.0; critic.len()];
    let mut g2 = vec![0.0; critic.len()];
    for i in 0..critic.len() {
        let v = critic.params[i];
        critic.params[i] = v + H;
        let up = critic_loss_grad(&critic, &mut tape, &x, &y, b, &mut dq, &mut g2);
        critic.params[i] = v - H;
        let down = critic_loss_grad(&critic, &mut tape, &x, &y, b, &mut dq, &mut g2);
        critic.params[i] = v;
        numeric[i] = ((up - down) / (2.0 * f64::from(H))) as f32;
    }
    close(&grad, &numeric, "critic");
}

fn tiny_actor_critic(rng: &mut Pcg32) -> (Mlp, Mlp) {
    let mut actor = Mlp::new(&[3, 6, 5, 4], Activation::Relu, Activation::Tanh);
    let mut critic = Mlp::new(&[7, 6, 5, 1], Activation::Relu, Activation::Identity);
    for l in 0..3 {
        actor.init_layer(l, Init::Normal(0.9), rng);
        critic.init_layer(l, Init::Normal(0.9), rng);
    }
    (actor, critic)
}

fn mean_q(actor: &Mlp, critic: &Mlp, s: &[f32], b: usize) -> f64 {
    let mut ta = actor.tape(b);
    let mut tc = critic.tape(b);
    let a = actor.forward(s, b, &mut ta).to_vec();
    let mut x = vec![0.0; b * 7];
    for r in 0..b {
        x[r * 7..r * 7 + 3].copy_from_slice(&s[r * 3..r * 3 + 3]);
        x[r * 7 + 3..r * 7 + 7].copy_from_slice(&a[r * 4..r * 4 + 4]);
    }
    critic
        .forward(&x, b, &mut tc)
        .iter()
        .map(|&q| f64::from(q))
        .sum::<f64>()
        / b as f64
}

#[test]
fn actor_gradient_matches_finite_differences_with_and_without_inversion() {
    let mut rng = Pcg32::new(12, 5);
    let (mut actor, critic) = tiny_actor_critic(&mut rng);
    let b = 5;
    let s = rand_vec(&mut rng, b * 3, -1.0, 1.0);
    let (mut ta, mut tc) = (actor.tape(b), critic.tape(b));
    let (mut q_in, mut dout, mut da) = (vec![0.0; b * 7], vec![0.0; b], vec![0.0; b * 4]);
    // Without inversion: the gradient of −mean Q₁(s, π(s)).
    let mut grad = vec![0.0; actor.len()];
    let q = actor_grad(
        &actor, &mut ta, &critic, &mut tc, &s, b, &mut q_in, &mut dout, &mut da, &mut grad, false,
    );
    assert!((q - mean_q(&actor, &critic, &s, b)).abs() < 1e-6);
    let mut numeric = vec![0.0; actor.len()];
    for i in 0..actor.len() {
        let v = actor.params[i];
        actor.params[i] = v + H;
        let up = -mean_q(&actor, &critic, &s, b);
        actor.params[i] = v - H;
        let down = -mean_q(&actor, &critic, &s, b);
        actor.params[i] = v;
        numeric[i] = ((up - down) / (2.0 * f64::from(H))) as f32;
    }
    close(&grad, &numeric, "actor");
    // With inversion: the numeric ∂ mean Q / ∂a, inverted by hand against a = π(s), then
    // the numeric gradient of θ ↦ −Σ g·π_θ(s) with g held fixed.
    let a = actor.forward(&s, b, &mut ta).to_vec();
    let mut g = vec![0.0f32; b * 4];
    for r in 0..b {
        for j in 0..4 {
            let f = |delta: f32| {
                let mut x = vec![0.0; b * 7];
                for rr in 0..b {
                    x[rr * 7..rr * 7 + 3].copy_from_slice(&s[rr * 3..rr * 3 + 3]);
                    x[rr * 7 + 3..rr * 7 + 7].copy_from_slice(&a[rr * 4..rr * 4 + 4]);
                }
                x[r * 7 + 3 + j] += delta;
                let mut t = critic.tape(b);
                critic
                    .forward(&x, b, &mut t)
                    .iter()
                    .map(|&q| f64::from(q))
                    .sum::<f64>()
                    / b as f64
            };
            let d = ((f(H) - f(-H)) / (2.0 * f64::from(H))) as f32;
            let v = a[r * 4 + j];
            g[r * 4 + j] = if d > 0.0 {
                d * (1.0 - v) / 2.0
            } else {
                d * (v + 1.0) / 2.0
            };
        }
    }
    let mut grad = vec![0.0; actor.len()];
    actor_grad(
        &actor, &mut ta, &critic, &mut tc, &s, b, &mut q_in, &mut dout, &mut da, &mut grad, true,
    );
    let lin = |actor: &Mlp| -> f64 {
        let mut t = actor.tape(b);
        -actor
            .forward(&s, b, &mut t)
            .iter()
            .zip(&g)
            .map(|(&y, &g)| f64::from(y) * f64::from(g))
            .sum::<f64>()
    };
    for i in 0..actor.len() {
        let v = actor.params[i];
        actor.params[i] = v + H;
        let up = lin(&actor);
        actor.params[i] = v - H;
        let down = lin(&actor);
        actor.params[i] = v;
        numeric[i] = ((up - down) / (2.0 * f64::from(H))) as f32;
    }
    close(&grad, &numeric, "actor, inverted");
}

#[test]
fn inverted_gradients_vanish_at_the_bound_they_point_to() {
    let mut g = [2.0, -2.0, 2.0, -2.0];
    invert_gradients(&mut g, &[1.0, -1.0, -1.0, 1.0]);
    assert_eq!(g, [0.0, 0.0, 2.0, -2.0]);
}

#[test]
fn latent_bounds_are_the_2nd_and_98th_percentiles() {
    // 0..5000 shuffled: with border ⌊2·5000/100⌋ = 100 the bounds are 4899 and 100.
    let cfg = HyarConfig::goal();
    let border = cfg.c_rate_border();
    assert_eq!(border, 100);
    let mut rng = Pcg32::new(1, 2);
    let mut col: Vec<f32> = (0..5000).map(|i| i as f32).collect();
    for i in (1..col.len()).rev() {
        col.swap(i, rng.below(i as u32 + 1) as usize);
    }
    assert_eq!(percentile_bounds(&mut col, border), [4899.0, 100.0]);
    // Through the agent: an encoder whose latent is N(μ_j, 1) for every input gives bounds
    // near μ_j ± 2.054 (the normal's 98th percentile; the estimate's sd at n = 5000 is about
    // 0.04, the tolerance 5 sd).
    let mut cfg = tiny_cfg();
    cfg.c_rate_samples = 5000;
    let mut agent = Hyar::new(&cfg, 3, &[2, 1], 1).unwrap();
    let l = cfg.parameter_emb_dim;
    let last = agent.vae.enc.layers() - 1;
    let (w, bias) = (
        agent.vae.enc.weight_range(last),
        agent.vae.enc.bias_range(last),
    );
    agent.vae.enc.params[w].fill(0.0);
    let mus = [0.7f32, -1.2];
    for j in 0..l {
        agent.vae.enc.params[bias.start + j] = mus[j];
        agent.vae.enc.params[bias.start + l + j] = 0.0;
    }
    for i in 0..50 {
        let s = [0.1 * i as f32, 0.0, 0.3];
        agent.random_action();
        agent.observe_warmup(&s, &[0.0, 0.1, 0.2]);
    }
    agent.update_c_rate();
    for j in 0..l {
        let [up, down] = agent.c_rate()[j];
        assert!((up - (mus[j] + 2.054)).abs() < 0.2, "dim {j}: up {up}");
        assert!(
            (down - (mus[j] - 2.054)).abs() < 0.2,
            "dim {j}: down {down}"
        );
    }
    assert!(agent.recon_s() > 0.0);
    // The map from the actor's [−1, 1] to the bounds: −1 → down, 1 → up.
    let mut z = [0.0; 2];
    agent.to_vae_latent(&[-1.0, 1.0], &mut z);
    assert!((z[0] - agent.c_rate()[0][1]).abs() < 1e-6);
    assert!((z[1] - agent.c_rate()[1][0]).abs() < 1e-6);
}

/// An agent with one stored transition (label 0) whose latents are `de`, `pe` and whose state
/// change is the VAE's own prediction from `pe` plus `shift`.
fn one_transition(de_of: usize, shift: f32) -> (Hyar, Vec<f32>, Vec<f32>) {
    let mut cfg = tiny_cfg();
    cfg.relabel_noise = 0.0;
    let mut agent = Hyar::new(&cfg, 3, &[2, 1], 9).unwrap();
    let (e, l) = (cfg.discrete_emb_dim, cfg.parameter_emb_dim);
    let mut emb0 = vec![0.0; e];
    agent.vae.embedding(0, &mut emb0);
    let mut de = vec![0.0; e];
    agent.vae.embedding(de_of, &mut de);
    assert_eq!(agent.vae.nearest(&de), de_of);
    let pe = vec![0.3, -0.2];
    let s = vec![0.5, -0.5, 0.25];
    agent.vae.decode(&s, &emb0, &pe, 1);
    let s2: Vec<f32> = s
        .iter()
        .zip(agent.vae.recon_s())
        .map(|(&a, &d)| a + d + shift)
        .collect();
    agent.store(&s, 0, &[0.4, -0.6], &de, &pe, 1.0, &s2, false);
    assert_eq!(l, 2);
    (agent, de, pe)
}

#[test]
fn relabelling_keeps_latents_that_still_fit() {
    let (mut agent, de, pe) = one_transition(0, 0.0);
    agent.set_bounds(&[[1.0, -1.0], [1.0, -1.0]], 0.01);
    agent.sample_batch();
    agent.relabel_batch();
    let (de2, pe2) = agent.relabelled();
    for r in 0..4 {
        assert_eq!(&de2[r * 3..r * 3 + 3], &de[..]);
        assert_eq!(&pe2[r * 2..r * 2 + 2], &pe[..]);
    }
}

#[test]
fn relabelling_replaces_latents_the_representation_no_longer_gives() {
    // The stored embedding decodes to action 1, not the stored action 0: it becomes action 0's
    // embedding (noise 0 here). The stored state change is 1 off the VAE's prediction on
    // every coordinate (error 1 against 5·recon_s = 0.05): the latent is drawn again from the
    // encoder, here μ = (2.5, 1.5) with σ = e⁻⁴, and normalised by bounds [1, 3] (median 1,
    // offset 2): about (0.5, −0.5).
    let (mut agent, _, _) = one_transition(1, 1.0);
    let l = 2;
    let last = agent.vae.enc.layers() - 1;
    let (w, bias) = (
        agent.vae.enc.weight_range(last),
        agent.vae.enc.bias_range(last),
    );
    agent.vae.enc.params[w].fill(0.0);
    for (j, mu) in [2.5f32, 1.5].into_iter().enumerate() {
        agent.vae.enc.params[bias.start + j] = mu;
        agent.vae.enc.params[bias.start + l + j] = -4.0;
    }
    agent.set_bounds(&[[3.0, 1.0], [3.0, 1.0]], 0.01);
    agent.sample_batch();
    agent.relabel_batch();
    let mut emb0 = vec![0.0; 3];
    agent.vae.embedding(0, &mut emb0);
    let (de2, pe2) = agent.relabelled();
    let sigma = (-4.0f32).exp();
    for r in 0..4 {
        assert_eq!(&de2[r * 3..r * 3 + 3], &emb0[..]);
        assert!((pe2[r * 2] - 0.5).abs() < 5.0 * sigma, "{pe2:?}");
        assert!((pe2[r * 2 + 1] + 0.5).abs() < 5.0 * sigma, "{pe2:?}");
    }
    // Draws differ row to row: the latent is sampled, not the mean.
    assert!(pe2[0] != pe2[2] || pe2[2] != pe2[4]);
}

/// What `examples/dump_hyar_update.rs` relies on: a TD3 update draws, from the agent's
/// generator, `b` replay indices then `b·E` discrete relabelling draws, `b·L` encoder draws and
/// `b·(E + L)` smoothing draws, and nothing else; the targets move only at actor steps, by
/// `θ' ← τθ + (1 − τ)θ'`; the losses and gradients read back are those of the last update.
#[test]
fn an_update_makes_the_draws_the_step_by_step_check_replays() {
    let (mut agent, _, _) = one_transition(1, 0.0);
    agent.set_bounds(&[[1.0, -1.0], [1.0, -1.0]], 0.01);
    let cfg = agent.config().clone();
    let (b, e, l) = (cfg.batch_size, cfg.discrete_emb_dim, cfg.parameter_emb_dim);
    assert_eq!(agent.critic_losses(), [0.0, 0.0]);
    let (a0, c0) = (agent.actor_target().clone(), agent.critic_targets().clone());
    assert_eq!(a0, agent.actor);
    assert_eq!(c0, agent.critics);
    for u in 1..=2u64 {
        let mut g = agent.rng().clone();
        for _ in 0..b {
            g.below(1);
        }
        for _ in 0..b * (e + l + e + l) {
            baselines::nn::normal(&mut g);
        }
        let (net, crit) = (agent.actor.clone(), agent.critics.clone());
        let (ta, tc) = (agent.actor_target().clone(), agent.critic_targets().clone());
        agent.train_step();
        assert_eq!(agent.rng(), &g, "update {u} drew other than the replay");
        assert!(agent.critic_losses().iter().all(|&x| x > 0.0));
        assert!(
            agent
                .last_critic_grads()
                .iter()
                .all(|g| g.iter().any(|&x| x != 0.0))
        );
        if u == 1 {
            // No actor step: the actor and every target are untouched.
            assert_eq!(agent.actor, net);
            assert_eq!(agent.actor_target(), &ta);
            assert_eq!(agent.critic_targets(), &tc);
            assert!(agent.last_actor_grad().iter().all(|&x| x == 0.0));
        } else {
            assert_ne!(agent.actor, net);
            assert!(agent.last_actor_grad().iter().any(|&x| x != 0.0));
            let tau = cfg.tau as f32;
            let moved = |t: &Mlp, old: &Mlp, src: &Mlp| {
                t.params
                    .iter()
                    .zip(&old.params)
                    .zip(&src.params)
                    .all(|((&t, &o), &s)| t == tau * s + (1.0 - tau) * o)
            };
            assert!(moved(agent.actor_target(), &ta, &agent.actor));
            for i in 0..2 {
                assert_ne!(agent.critics[i], crit[i]);
                assert!(moved(&agent.critic_targets()[i], &tc[i], &agent.critics[i]));
            }
        }
    }
}

fn small_goal_cfg() -> HyarConfig {
    let mut cfg = HyarConfig::goal();
    cfg.vae_hidden = 16;
    cfg.hidden = vec![16, 16];
    cfg.batch_size = 16;
    cfg.vae_batch = 16;
    cfg.learning_starts = 16;
    cfg.c_rate_samples = 300;
    cfg.warmup_episodes = 60;
    cfg.vae_initial_steps = 30;
    cfg.vae_update_after = 10;
    cfg.vae_update_every = 5;
    cfg.periodic_eval_every = 40;
    cfg.periodic_eval_episodes = 3;
    cfg
}

/// A short gym-goal run: warm-up, pre-training, 40 TD3 episodes with their periodic
/// evaluations; the episode trace and the final actor weights.
fn goal_trace(seed: u64) -> (Vec<Episode>, Vec<f32>, Vec<[f32; 2]>) {
    let cfg = small_goal_cfg();
    let mut env = gym_goal();
    let mut agent = Hyar::new(&cfg, env.obs_dim(), env.param_sizes(), seed).unwrap();
    let mut runner = HyarRunner::new(env.obs_dim());
    let mut rng = Pcg32::from_seed_stream(seed, streams::ENV);
    let mut eval_rng = Pcg32::from_seed_stream(seed, streams::EVAL);
    let mut trace = Vec::new();
    for _ in 0..cfg.warmup_episodes {
        trace.push(runner.warmup_episode(&mut agent, &mut env, &mut rng));
    }
    agent.pretrain_vae();
    let mut evals = 0;
    for _ in 0..40 {
        let te = runner.train_episode(&mut agent, &mut env, &mut rng);
        trace.push(te.episode);
        if te.eval_due {
            evals += 1;
            for _ in 0..cfg.periodic_eval_episodes {
                trace.push(runner.eval_episode(&mut agent, &mut env, &mut eval_rng));
            }
        }
        agent.end_episode();
    }
    assert!(agent.updates() > 0 && evals > 0);
    (trace, agent.actor.params.clone(), agent.c_rate().to_vec())
}

#[test]
fn same_seed_gives_a_bit_identical_run_alone_or_two_at_once() {
    let a = goal_trace(5);
    let b = goal_trace(5);
    assert!(a == b, "same seed, different runs");
    let (c, d) = std::thread::scope(|sc| {
        let h1 = sc.spawn(|| goal_trace(5));
        let h2 = sc.spawn(|| goal_trace(5));
        (h1.join().unwrap(), h2.join().unwrap())
    });
    assert!(c == a && d == a, "two at once differ from alone");
    let other = goal_trace(6);
    assert!(other.1 != a.1, "another seed, same weights");
}

/// A task a random policy fails (as in `agent.rs`): the state is a target `t ∈ [−1, 1]`;
/// `aim(p)` pays `1 − |p − t|` and succeeds when `|p − t| < 0.1`; `pass` pays 0.6. One action
/// per episode. Uniformly random play succeeds in about 5% of episodes.
struct Aim {
    target: f64,
    obs: StateSpace,
    act: ActionSpace,
}

impl Aim {
    fn new() -> Self {
        Aim {
            target: 0.0,
            obs: StateSpace::new(&[Var::continuous(-1.0, 1.0)]).unwrap(),
            act: ActionSpace::new(&[
                ActionSpec::new(&[Param::real(-1.0, 1.0)]).unwrap(),
                ActionSpec::new(&[]).unwrap(),
            ])
            .unwrap(),
        }
    }
}

impl Env for Aim {
    fn id(&self) -> &'static str {
        "Aim-v0"
    }
    fn observation_space(&self) -> &StateSpace {
        &self.obs
    }
    fn action_space(&self) -> &ActionSpace {
        &self.act
    }
    fn reset(&mut self, rng: &mut Pcg32) -> Obs {
        self.target = rng.uniform(-1.0, 1.0);
        obs_from(&[self.target])
    }
    fn reset_from(&mut self, start: &[f64], _rng: &mut Pcg32) -> Result<Obs, StartError> {
        self.target = start[0];
        Ok(obs_from(start))
    }
    fn step(&mut self, action: &Action, _rng: &mut Pcg32) -> Step {
        let a = self.act.clip(action).unwrap();
        let (reward, success) = if a.label == 0 {
            let e = (a.params[0] - self.target).abs();
            (1.0 - e, e < 0.1)
        } else {
            (0.6, false)
        };
        Step {
            obs: obs_from(&[self.target]),
            reward,
            terminated: true,
            truncated: false,
            info: Info { success },
        }
    }
}

#[test]
fn hyar_learns_a_task_that_random_play_fails() {
    let mut cfg = HyarConfig::goal();
    cfg.horizon = 1;
    cfg.vae_hidden = 32;
    cfg.hidden = vec![32, 32];
    cfg.batch_size = 32;
    cfg.vae_batch = 32;
    cfg.learning_starts = 32;
    cfg.c_rate_samples = 1000;
    cfg.warmup_episodes = 2000;
    cfg.vae_initial_steps = 3000;
    cfg.vae_lr = 1e-3;
    cfg.vae_update_after = 100;
    cfg.expl_noise_episodes = 500;
    cfg.lr_actor = 1e-3;
    cfg.lr_critic = 1e-3;
    cfg.periodic_eval_every = 0;
    let mut env = Scaled::new(Aim::new());
    let mut agent = Hyar::new(&cfg, 1, env.param_sizes(), 1).unwrap();
    let mut runner = HyarRunner::new(1);
    let mut rng = Pcg32::new(2, 2);
    let mut eval_rng = Pcg32::new(3, 3);
    // Uniformly random play (the warm-up's policy) fails.
    let mut random_ok = 0;
    for _ in 0..cfg.warmup_episodes {
        random_ok += u32::from(
            runner
                .warmup_episode(&mut agent, &mut env, &mut rng)
                .success,
        );
    }
    assert!(
        f64::from(random_ok) < 0.08 * cfg.warmup_episodes as f64,
        "random play succeeded {random_ok}/{}",
        cfg.warmup_episodes
    );
    agent.pretrain_vae();
    for _ in 0..3000 {
        runner.train_episode(&mut agent, &mut env, &mut rng);
        agent.end_episode();
    }
    let r = (0..500)
        .filter(|_| {
            runner
                .eval_episode(&mut agent, &mut env, &mut eval_rng)
                .success
        })
        .count() as f64
        / 500.0;
    assert!(r > 0.8, "greedy success {r}");
}
