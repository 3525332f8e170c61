//! Where the failing greedy episodes of a policy blob end: for looking at a trial whose
//! greedy success collapses. Runs `EPISODES` greedy episodes exactly as `pearl rollout` does
//! (same seed, same streams, `f32` arithmetic) and, for each episode that fails, prints its last
//! steps (state, leaf, action label, first parameter); then the leaves where the failing
//! episodes spent their last 300 steps, most visited first.
//!
//! ```sh
//! pearl train --domain office --variant flexible --first-trial 34 --trials 1 --out /tmp/t34
//! cargo run --release -p pearl-host --example greedy_trace -- /tmp/t34/trial_34/policy.bin 100
//! ```
//!
//! A failing episode whose last steps repeat one state, one leaf and one action is pinned: its
//! greedy action does not move the agent (e.g. it pushes into a wall), the reference's and
//! pearl's macro-action ends on the unchanged state, and the greedy choice repeats it until the
//! horizon.

use std::collections::BTreeMap;
use std::process::ExitCode;

use pearl_core::env::Env;
use pearl_core::policy::Arith;
use pearl_core::rng::Pcg32;

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [path, episodes] = args.as_slice() else {
        eprintln!("usage: greedy_trace POLICY.bin EPISODES");
        return ExitCode::from(2);
    };
    let (Ok(bytes), Ok(episodes)) = (std::fs::read(path), episodes.parse::<u32>()) else {
        eprintln!("greedy_trace: cannot read `{path}`, or EPISODES `{episodes}` is not a number");
        return ExitCode::from(2);
    };
    let (policy, mut env, _, _) = match pearl_host::rollout::open(&bytes) {
        Ok(x) => x,
        Err(e) => {
            eprintln!("greedy_trace: {path}: {e}");
            return ExitCode::from(2);
        }
    };
    // The streams of `pearl rollout --seed 1`.
    let mut env_rng = Pcg32::from_seed_stream(1, 4);
    let mut policy_rng = Pcg32::from_seed_stream(1, 3);
    let sampling = policy.sampling();
    let mut visits = BTreeMap::<usize, u32>::new();
    let mut failures = 0u32;
    for ep in 0..episodes {
        let mut obs = env.reset(&mut env_rng);
        let mut success = false;
        let mut trace = Vec::new();
        for _ in 0..policy.horizon() {
            let leaf = policy.leaf_of(&obs, Arith::F32);
            let a = policy.act_with(&obs, Arith::F32, sampling, Some(&mut policy_rng));
            trace.push((obs.to_vec(), leaf, a.label, a.params.first().copied()));
            let step = env.step(&a, &mut env_rng);
            success |= step.info.success;
            let done = step.done();
            obs = step.obs;
            if done {
                break;
            }
        }
        if success {
            continue;
        }
        failures += 1;
        for t in trace.iter().rev().take(300) {
            *visits.entry(t.1).or_default() += 1;
        }
        let last: Vec<String> = trace
            .iter()
            .rev()
            .take(4)
            .map(|(s, leaf, label, p)| {
                let s: Vec<String> = s.iter().map(|x| format!("{x:.3}")).collect();
                let p = p.map_or_else(String::new, |p| format!(" {p:.3}"));
                format!("[{}] leaf {leaf} a{label}{p}", s.join(","))
            })
            .collect();
        println!("episode {ep} fails; last steps: {}", last.join(" | "));
    }
    let mut v: Vec<(usize, u32)> = visits.into_iter().collect();
    v.sort_by_key(|&(leaf, n)| (std::cmp::Reverse(n), leaf));
    let top: Vec<String> = v.iter().take(8).map(|(l, n)| format!("{l}: {n}")).collect();
    println!(
        "{failures} of {episodes} episodes fail; their last 300 steps by leaf: {}",
        top.join(", ")
    );
    ExitCode::SUCCESS
}
