//! Writes what `reference/compare_update.py` needs to check one MP-DQN update against the
//! authors' PyTorch code: the agent's initial weights (Goal's shapes and defaults, seed 0, the
//! hand-crafted passthrough), a fixed batch of 128 transitions, and, after each of six updates
//! on that batch, both networks' weights and the gradients of the last update.
//!
//! `cargo run --release -p pearl-baselines --example dump_update -- OUT.json`

use std::fmt::Write;

use baselines::config::MpdqnConfig;
use baselines::mpdqn::Mpdqn;
use baselines::replay::Batch;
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

fn main() {
    let Some(path) = std::env::args().nth(1) else {
        eprintln!("usage: dump_update OUT.json");
        std::process::exit(2)
    };
    let cfg = MpdqnConfig::goal();
    let Ok(mut agent) = Mpdqn::new(&cfg, 17, &[2, 1, 1], true, 0) else {
        eprintln!("the gym-goal agent could not be built");
        std::process::exit(1)
    };
    let mut rng = Pcg32::new(42, 7);
    let mut r = |n: usize, lo: f64, hi: f64| -> Vec<f32> {
        (0..n).map(|_| rng.uniform(lo, hi) as f32).collect()
    };
    let mut b = Batch::new(128, 17, 4);
    b.states = r(128 * 17, -1.0, 1.0);
    b.next_states = r(128 * 17, -1.0, 1.0);
    b.params = r(128 * 4, -1.0, 1.0);
    b.rewards = r(128, -0.5, 1.0);
    b.actions = (0..128).map(|i| ((i * 7) % 3) as u8).collect();
    b.terminals = (0..128)
        .map(|i| if i % 5 == 0 { 1.0 } else { 0.0 })
        .collect();
    let mut s = String::from("{\n");
    arr("q0", &agent.q.params, &mut s);
    arr("x0", &agent.x.params, &mut s);
    arr("pw", &agent.passthrough.weight, &mut s);
    arr("pb", &agent.passthrough.bias, &mut s);
    arr("states", &b.states, &mut s);
    arr("next_states", &b.next_states, &mut s);
    arr("params", &b.params, &mut s);
    arr("rewards", &b.rewards, &mut s);
    arr("terminals", &b.terminals, &mut s);
    let acts: Vec<f32> = b.actions.iter().map(|&a| f32::from(a)).collect();
    arr("actions", &acts, &mut s);
    for k in 1..=6 {
        agent.update_on(&b);
        arr(&format!("q{k}"), &agent.q.params, &mut s);
        arr(&format!("x{k}"), &agent.x.params, &mut s);
        // The gradients as the update used them (after clipping).
        arr(&format!("gq{k}"), agent.q_grad(), &mut s);
        arr(&format!("gx{k}"), agent.param_grad(), &mut s);
    }
    s.push_str("\"updates\": 6}\n");
    if let Err(e) = std::fs::write(&path, s) {
        eprintln!("cannot write {path}: {e}");
        std::process::exit(1)
    }
}
