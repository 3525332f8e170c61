//! Trains Office and Pinball (uniform variant, seed 1, 5 000 episodes) with
//! `learner::run_agent` and writes each trained agent's greedy policy as a blob:
//!
//! ```text
//! cargo run --release -p pearl-host --example train_and_export -- firmware/policies
//! ```
//!
//! writes `office.bin` and `pinball.bin` into the given directory (default
//! `firmware/policies`) and prints, per domain, the training's last greedy evaluation and the
//! blob's size and shape. The configurations are those of the lead's presets (issue 6).
//!
//! Until the `pearl rollout` subcommand is wired, the same example also runs a blob:
//!
//! ```text
//! cargo run --release -p pearl-host --example train_and_export -- \
//!     rollout firmware/policies/office.bin --episodes 100 --seed 1 [--fixed]
//! cargo run --release -p pearl-host --example train_and_export -- \
//!     compare-fixed firmware/policies/office.bin
//! ```
//!
//! and rewrites blobs of policy format versions 1 and 2 (no checksum) in place as version 3
//! with the same content (`pearl_host::export::upgrade_policy`; how the committed blobs got
//! their CRC-32 trailer):
//!
//! ```text
//! cargo run --release -p pearl-host --example train_and_export -- \
//!     upgrade firmware/policies/office.bin firmware/policies/pinball.bin
//! ```

use std::path::PathBuf;

use envs::any::{AnyEnv, Domain, DomainOptions};
use pearl_core::agent::{AgentConfig, Event};
use pearl_core::apt::Sampling;
use pearl_core::env::Env;
use pearl_core::policy::Policy;
use pearl_host::export::export_policy;
use pearl_host::learner::{Capacity, run_agent};

/// The issue's Office configuration.
fn office_config() -> AgentConfig {
    let mut cfg = AgentConfig::new(0.05, 0.99, 0.1, 0.9989);
    cfg.k_cap = 5;
    cfg.k_cap_actions = 5;
    cfg.variables_to_split = 1;
    cfg
}

/// Pinball as the reference preset (`pearl-host/presets/reference/pinball_uniform.toml`) has it: ε decay
/// 0.999 and one variable per uniform split, the setting that reaches the hole (10 of 10
/// trials of the reference preset do).
fn pinball_config() -> AgentConfig {
    let mut cfg = AgentConfig::new(0.1, 0.999, 0.1, 0.999);
    cfg.k_cap = 40;
    cfg.k_cap_actions = 15;
    cfg.variables_to_split = 1;
    cfg.horizon = 600;
    cfg.sampling = Sampling::Midpoint;
    cfg
}

/// `rollout FILE --episodes N --seed S [--fixed]` and `compare-fixed FILE`.
fn run_blob(args: &[String]) -> Result<(), Box<dyn std::error::Error>> {
    let file = args.get(1).ok_or("missing policy file")?;
    let bytes = std::fs::read(file)?;
    let flag = |name: &str, default: u64| -> Result<u64, Box<dyn std::error::Error>> {
        match args.iter().position(|a| a == name) {
            Some(i) => Ok(args.get(i + 1).ok_or("missing value")?.parse()?),
            None => Ok(default),
        }
    };
    if args[0] == "bench-act" {
        // Per-decision cost on the host: run under
        // `valgrind --tool=callgrind --toggle-collect='*Policy*act_with*'` and divide the
        // instruction count by the number of calls.
        let policy = pearl_core::policy::Policy::from_bytes(&bytes)?;
        let arith = if args.iter().any(|a| a == "--fixed") {
            pearl_core::policy::Arith::Fixed
        } else {
            pearl_core::policy::Arith::F32
        };
        let n = flag("--decisions", 10_000)?;
        let mut rng = pearl_core::rng::Pcg32::new(99, 1);
        let mut sink = 0u64;
        for _ in 0..n {
            let obs: Vec<f64> = (0..policy.n_vars()).map(|_| rng.next_f64()).collect();
            let a = policy.act_with(&obs, arith, Sampling::Midpoint, None);
            sink = sink.wrapping_add(u64::from(a.label));
        }
        println!("{n} decisions, label sum {sink}");
    } else if args[0] == "rollout" {
        let fixed = args.iter().any(|a| a == "--fixed");
        let report = pearl_host::rollout::rollout(
            &bytes,
            flag("--episodes", 100)? as u32,
            flag("--seed", 1)?,
            fixed,
        )?;
        println!("{report}");
    } else {
        let c = pearl_host::rollout::compare_fixed(&bytes, flag("--samples", 100_000)?, 100, 1)?;
        println!(
            "states={} leaf_differs={} ({:.4} %) label_differs={} max_param_diff={:.3e}",
            c.states,
            c.leaf_differs,
            100.0 * c.leaf_differs as f64 / c.states as f64,
            c.label_differs,
            c.max_param_diff
        );
    }
    Ok(())
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.first().map(String::as_str) == Some("upgrade") {
        for file in &args[1..] {
            let old = std::fs::read(file)?;
            let new =
                pearl_host::export::upgrade_policy(&old).map_err(|e| format!("{file}: {e}"))?;
            std::fs::write(file, &new)?;
            println!(
                "{file}: {} -> {} bytes, format version 3",
                old.len(),
                new.len()
            );
        }
        return Ok(());
    }
    if matches!(
        args.first().map(String::as_str),
        Some("rollout" | "compare-fixed" | "bench-act")
    ) {
        return run_blob(&args);
    }
    let dir = PathBuf::from(
        args.first()
            .cloned()
            .unwrap_or_else(|| "firmware/policies".into()),
    );
    std::fs::create_dir_all(&dir)?;
    let (seed, episodes) = (1u64, 5_000u32);
    for (domain, cfg) in [
        (Domain::Office, office_config()),
        (Domain::Pinball, pinball_config()),
    ] {
        let opts = DomainOptions::default();
        let mut env = AnyEnv::new(domain, &opts)?;
        let state = env.observation_space().clone();
        let actions = env.action_space().clone();
        let t = std::time::Instant::now();
        let mut last_eval = None;
        let blob = run_agent::<f32, _>(
            &mut env,
            cfg,
            &Capacity::default(),
            seed,
            episodes,
            |e, _| {
                if let Event::Eval(_, stats) = e {
                    last_eval = Some(stats.success_rate);
                }
            },
            |agent| export_policy(agent, domain, &opts, &state, &actions),
        )??;
        let policy = Policy::from_bytes(&blob)?;
        let path = dir.join(format!("{}.bin", domain.name()));
        std::fs::write(&path, &blob)?;
        println!(
            "{domain}: trained {episodes} episodes (seed {seed}) in {:.1?}, last greedy success \
             rate {:?}; {} bytes, {} nodes, {} leaves, depth {} -> {}",
            t.elapsed(),
            last_eval,
            blob.len(),
            policy.num_nodes(),
            policy.num_leaves(),
            policy.depth(),
            path.display()
        );
    }
    Ok(())
}
