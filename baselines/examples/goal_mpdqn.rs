//! MP-DQN on gym-goal with the authors' defaults and hand-crafted passthrough (their
//! `run_goal_pdqn.py`): trains, then reports P(goal) over greedy episodes.
//!
//! `cargo run --release -p pearl-baselines --example goal_mpdqn -- [SEED] [EPISODES] [EVAL]`
//! (defaults 0, 20000, 1000). Prints, every 100 episodes, the mean return and the fraction of
//! goals so far (as the authors' script does), then the greedy P(goal).

use std::time::Instant;

use baselines::config::{GYM_GOAL_PRESET, Preset};
use baselines::mpdqn::{Mpdqn, streams};
use baselines::train::Runner;
use baselines::wrap::gym_goal;
use pearl_core::rng::Pcg32;

fn arg(i: usize, default: u64) -> u64 {
    match std::env::args().nth(i) {
        Some(s) => s.parse().unwrap_or_else(|_| {
            eprintln!("argument {i} `{s}` is not a whole number; usage: goal_mpdqn [SEED] [EPISODES] [EVAL]");
            std::process::exit(2)
        }),
        None => default,
    }
}

/// This thread's time on a CPU so far, from Linux's `/proc/thread-self/schedstat` (its first
/// field, in ns); `None` elsewhere. Wall time on a shared machine counts the other processes too.
fn cpu_seconds() -> Option<f64> {
    let s = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
    let ns: f64 = s.split_whitespace().next()?.parse().ok()?;
    Some(ns * 1e-9)
}

fn main() {
    let seed = arg(1, 0);
    let preset = Preset::from_toml(GYM_GOAL_PRESET).unwrap_or_else(|e| {
        eprintln!("preset: {e}");
        std::process::exit(1)
    });
    let mut cfg = preset.mpdqn;
    cfg.episodes = arg(2, cfg.episodes);
    cfg.eval_episodes = arg(3, cfg.eval_episodes);
    let mut env = gym_goal();
    let mut agent =
        Mpdqn::new(&cfg, env.obs_dim(), env.param_sizes(), true, seed).unwrap_or_else(|e| {
            eprintln!("{e}");
            std::process::exit(1)
        });
    let mut runner = Runner::new(env.obs_dim(), agent.param_dim());
    let mut rng = Pcg32::from_seed_stream(seed, streams::ENV);
    let start = Instant::now();
    let cpu0 = cpu_seconds();
    let (mut total, mut goals, mut decisions) = (0.0, 0u64, 0u64);
    for i in 0..cfg.episodes {
        let ep = runner.train_episode(&mut agent, &mut env, &mut rng);
        total += ep.ret;
        goals += u64::from(ep.success);
        decisions += u64::from(ep.steps);
        if (i + 1) % 100 == 0 {
            println!(
                "{:5} R:{:.5} P(S):{:.4} ({:.1} s)",
                i + 1,
                total / (i + 1) as f64,
                goals as f64 / (i + 1) as f64,
                start.elapsed().as_secs_f64()
            );
        }
    }
    let secs = start.elapsed().as_secs_f64();
    println!(
        "Training took {secs:.2} s: {decisions} decisions, {} updates, {:.3} ms per decision",
        agent.updates(),
        1e3 * secs / decisions.max(1) as f64
    );
    if let (Some(a), Some(b)) = (cpu0, cpu_seconds()) {
        println!(
            "CPU time {:.2} s: {:.3} ms per decision (environment included)",
            b - a,
            1e3 * (b - a) / decisions.max(1) as f64
        );
    }
    let mut eval_rng = Pcg32::from_seed_stream(seed, streams::EVAL);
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
