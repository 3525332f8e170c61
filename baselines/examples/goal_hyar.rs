//! HyAR-TD3 on gym-goal with the authors' defaults (their `main_embedding_goal_td3.py`):
//! random-policy warm-up, the VAE's pre-training, TD3 for a budget of environment steps with
//! the authors' in-training evaluation, then P(goal) over greedy episodes.
//!
//! `cargo run --release -p pearl-baselines --example goal_hyar -- [SEED] [STEPS] [EVAL]
//! [WARMUP]` (defaults 0, 300000, 1000, 20000). The TD3 phase runs until STEPS environment
//! steps, however many episodes that takes, as the authors' loop does (the preset's `episodes`
//! bounds it only with STEPS = 0). Prints the warm-up's and the pre-training's
//! summary, each in-training evaluation (every 500 steps, 100 greedy episodes), every 100
//! episodes the mean return and the fraction of goals so far, then the greedy P(goal), the
//! steps, and the CPU time of the TD3 phase per step.

use std::time::Instant;

use baselines::hyar::{Hyar, HyarRunner, streams};
use baselines::hyar_config::{GYM_GOAL_HYAR_PRESET, HyarPreset};
use baselines::wrap::gym_goal;
use pearl_core::rng::Pcg32;

fn arg(i: usize, default: u64) -> u64 {
    match std::env::args().nth(i) {
        Some(s) => s.parse().unwrap_or_else(|_| {
            eprintln!(
                "argument {i} `{s}` is not a whole number; usage: goal_hyar [SEED] [STEPS] [EVAL] [WARMUP]"
            );
            std::process::exit(2)
        }),
        None => default,
    }
}

/// This thread's time on a CPU so far, from Linux's `/proc/thread-self/schedstat` (its first
/// field, in ns); `None` elsewhere.
fn cpu_seconds() -> Option<f64> {
    let s = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
    let ns: f64 = s.split_whitespace().next()?.parse().ok()?;
    Some(ns * 1e-9)
}

fn main() {
    let seed = arg(1, 0);
    let preset = HyarPreset::from_toml(GYM_GOAL_HYAR_PRESET).unwrap_or_else(|e| {
        eprintln!("preset: {e}");
        std::process::exit(1)
    });
    let mut cfg = preset.hyar;
    cfg.train_steps = arg(2, cfg.train_steps);
    cfg.eval_episodes = arg(3, cfg.eval_episodes);
    cfg.warmup_episodes = arg(4, cfg.warmup_episodes);
    if let Err(e) = cfg.validate() {
        eprintln!("{e}");
        std::process::exit(1)
    }
    let mut env = gym_goal();
    let mut agent = Hyar::new(&cfg, env.obs_dim(), env.param_sizes(), seed).unwrap_or_else(|e| {
        eprintln!("{e}");
        std::process::exit(1)
    });
    let mut runner = HyarRunner::new(env.obs_dim());
    let mut rng = Pcg32::from_seed_stream(seed, streams::ENV);
    let mut eval_rng = Pcg32::from_seed_stream(seed, streams::EVAL);
    let start = Instant::now();
    let cpu0 = cpu_seconds();
    let (mut wsteps, mut wgoals) = (0u64, 0u64);
    for _ in 0..cfg.warmup_episodes {
        let ep = runner.warmup_episode(&mut agent, &mut env, &mut rng);
        wsteps += u64::from(ep.steps);
        wgoals += u64::from(ep.success);
    }
    println!(
        "warm-up: {} random episodes, {wsteps} steps, P(goal) {:.4} ({:.1} s)",
        cfg.warmup_episodes,
        wgoals as f64 / cfg.warmup_episodes.max(1) as f64,
        start.elapsed().as_secs_f64()
    );
    let n = agent.pretrain_vae();
    println!(
        "VAE pre-training: {n} steps, recon_s {:.5}, c_rate {:?} ({:.1} s)",
        agent.recon_s(),
        agent.c_rate(),
        start.elapsed().as_secs_f64()
    );
    let cpu1 = cpu_seconds();
    let t1 = Instant::now();
    let (mut total, mut goals, mut episodes) = (0.0, 0u64, 0u64);
    let mut last_evals: Vec<f64> = Vec::new();
    // The authors' loop is bounded by the step budget alone (`while total_timesteps <
    // max_timesteps`); `episodes` bounds it only without one (STEPS = 0).
    while if cfg.train_steps > 0 {
        agent.steps() < cfg.train_steps
    } else {
        episodes < cfg.episodes
    } {
        let te = runner.train_episode(&mut agent, &mut env, &mut rng);
        episodes += 1;
        total += te.episode.ret;
        goals += u64::from(te.episode.success);
        if te.eval_due {
            let (mut ok, mut ret) = (0u64, 0.0);
            for _ in 0..cfg.periodic_eval_episodes {
                let e = runner.eval_episode(&mut agent, &mut env, &mut eval_rng);
                ok += u64::from(e.success);
                ret += e.ret;
            }
            let m = cfg.periodic_eval_episodes.max(1) as f64;
            last_evals.push(ok as f64 / m);
            if agent.steps().is_multiple_of(10_000) {
                println!(
                    "{:6} steps: evaluation over {} episodes: return {:.3} success {:.3}",
                    agent.steps(),
                    cfg.periodic_eval_episodes,
                    ret / m,
                    ok as f64 / m
                );
            }
        }
        agent.end_episode();
        if episodes.is_multiple_of(1000) {
            println!(
                "{episodes:6} episodes {:6} steps R:{:.4} P(S):{:.4} noise {:.3} ({:.1} s)",
                agent.steps(),
                total / episodes as f64,
                goals as f64 / episodes as f64,
                agent.expl_noise(),
                start.elapsed().as_secs_f64()
            );
        }
    }
    let secs = t1.elapsed().as_secs_f64();
    let steps = agent.steps();
    println!(
        "TD3 phase took {secs:.2} s: {episodes} episodes, {steps} steps, {} TD3 updates, {} VAE steps in all, {:.3} ms per step (wall)",
        agent.updates(),
        agent.vae_steps(),
        1e3 * secs / steps.max(1) as f64
    );
    if let (Some(a), Some(b), Some(c)) = (cpu0, cpu1, cpu_seconds()) {
        println!(
            "CPU time {:.2} s in all (warm-up and pre-training {:.2} s); TD3 phase {:.2} s: {:.3} ms per step (updates, periodic evaluations and environment included)",
            c - a,
            b - a,
            c - b,
            1e3 * (c - b) / steps.max(1) as f64
        );
    }
    let k = last_evals.len().min(10);
    if k > 0 {
        let tail = &last_evals[last_evals.len() - k..];
        println!(
            "Mean success of the last {k} in-training evaluations: {:.4}",
            tail.iter().sum::<f64>() / k as f64
        );
    }
    let (mut ret, mut ok) = (0.0, 0u64);
    for _ in 0..cfg.eval_episodes {
        let ep = runner.eval_episode(&mut agent, &mut env, &mut eval_rng);
        ret += ep.ret;
        ok += u64::from(ep.success);
    }
    let n = cfg.eval_episodes.max(1) as f64;
    println!("Ave. evaluation return = {}", ret / n);
    println!("Ave. evaluation prob. = {}", ok as f64 / n);
}
