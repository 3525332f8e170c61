//! How precise a Soccer plan must be, and where learned Soccer policies score: the measurements
//! behind docs/results/PLUS.md, "Action resolution".
//!
//! ```sh
//! # success of kick-to X1, kick-to X2, then a shoot, from the start with the player at y = Y
//! cargo run --release -p pearl-host --example soccer_plans -- plan Y X1 X2
//! # the same over a grid of X1 (rows) and X2 (columns), the best fixed shoot per cell
//! cargo run --release -p pearl-host --example soccer_plans -- grid Y
//! # greedy success by start y of exported policies (40 episodes per y, 30 values of y)
//! cargo run --release -p pearl-host --example soccer_plans -- starts RUN/trial_*/policy.bin
//! # by start y: a policy's own success, and that of the best fixed first kick-to followed by it
//! cargo run --release -p pearl-host --example soccer_plans -- first RUN/trial_*/policy.bin
//! ```
//!
//! The environment is PEARL's Soccer (`Soccer-v0`, noise on). A kick-to `X` aims at `(X, X)`:
//! upstream gym-goal's `kick_to` reads the first parameter twice, so the second is ignored. The
//! shoots are the 16 interval midpoints of the reference's 3 initial bisections (8 per shoot
//! label). `plan` reports two numbers over 200 episodes: "closed", the mean over the episodes
//! of the best shoot for the state reached after the two kicks (each shoot tried 40 times from
//! that state: an upper estimate, as it takes a maximum of noisy means), and "open", the best
//! single shoot played after every pair of kicks (a fixed three-action plan, an honest
//! estimate). `grid` prints "open" over 40 episodes per cell. All draws come from fixed
//! [`Pcg32`] streams, so the output is the same on every run.

use std::process::ExitCode;

use envs::soccer::{Soccer, SoccerConfig};
use pearl_core::env::Env;
use pearl_core::policy::Arith;
use pearl_core::rng::Pcg32;
use pearl_core::space::Action;

/// One action of `label` with parameters `p`.
fn act(label: u8, p: &[f64]) -> Action {
    let mut a = Action::new(label);
    for (slot, v) in a.params.iter_mut().zip(p) {
        *slot = *v;
    }
    a
}

/// The 16 shoot midpoints of 3 bisections: 8 of shoot-left `[−7.01, 0]`, 8 of shoot-right.
fn shoots(env: &Soccer) -> Vec<Action> {
    let mut out = Vec::new();
    for label in [1u8, 2] {
        let Some(p) = env.action_space().get(label).and_then(|s| s.params.first()) else {
            continue;
        };
        for i in 0..8 {
            let v = p.low + (p.high - p.low) * (f64::from(i) + 0.5) / 8.0;
            out.push(act(label, &[v]));
        }
    }
    out
}

/// Resets to the start at `y` and plays kick-to `x1`, kick-to `x2`; `Err(success)` when the
/// episode ended on the way.
fn two_kicks(env: &mut Soccer, y: f64, x1: f64, x2: f64, rng: &mut Pcg32) -> Result<(), bool> {
    if env.reset_from(&[y], rng).is_err() {
        return Err(false);
    }
    for x in [x1, x2] {
        let step = env.step(&act(0, &[x, 0.0]), rng);
        if step.done() {
            return Err(step.info.success);
        }
    }
    Ok(())
}

/// (closed, open) success of kick `x1`, kick `x2`, shoot, from `y`, over `m` episodes with `k`
/// tries of each shoot per reached state (`closed` needs `k > 1`; `k = 1` gives `open` alone).
fn plan(y: f64, x1: f64, x2: f64, m: usize, k: usize, rng: &mut Pcg32) -> (f64, f64) {
    let env0 = Soccer::new(SoccerConfig::pearl());
    let shoots = shoots(&env0);
    let mut closed = 0.0;
    let mut open = vec![0usize; shoots.len()];
    for _ in 0..m {
        let mut env = env0.clone();
        match two_kicks(&mut env, y, x1, x2, rng) {
            Err(success) => {
                let s = usize::from(success);
                closed += s as f64;
                open.iter_mut().for_each(|o| *o += s * k);
            }
            Ok(()) => {
                let mut best = 0usize;
                for (j, s) in shoots.iter().enumerate() {
                    let goals = (0..k)
                        .filter(|_| env.clone().step(s, rng).info.success)
                        .count();
                    open[j] += goals;
                    best = best.max(goals);
                }
                closed += best as f64 / k as f64;
            }
        }
    }
    let best_open = open.iter().copied().max().unwrap_or(0);
    (closed / m as f64, best_open as f64 / (m * k) as f64)
}

/// Greedy success by start `y` of the policies in `paths`, averaged over them.
fn starts(paths: &[String]) -> Result<(), String> {
    const N_Y: usize = 30;
    const EPISODES: u32 = 40;
    let mut goals = [0u32; N_Y];
    for path in paths {
        let bytes = std::fs::read(path).map_err(|e| format!("{path}: {e}"))?;
        let (policy, mut env, _, _) =
            pearl_host::rollout::open(&bytes).map_err(|e| format!("{path}: {e}"))?;
        // The streams of `pearl rollout --seed 1`.
        let mut env_rng = Pcg32::from_seed_stream(1, 4);
        let mut policy_rng = Pcg32::from_seed_stream(1, 3);
        for (i, g) in goals.iter_mut().enumerate() {
            let y = -15.0 + 30.0 * (i as f64 + 0.5) / N_Y as f64;
            *g += goals_from(
                &policy,
                &mut env,
                y,
                None,
                EPISODES,
                &mut env_rng,
                &mut policy_rng,
            )
            .map_err(|e| format!("{path}: {e}"))?;
        }
    }
    // Every policy plays EPISODES episodes from every start.
    let episodes = EPISODES.saturating_mul(u32::try_from(paths.len()).unwrap_or(u32::MAX));
    println!("start_y,greedy_success");
    for (i, g) in goals.iter().enumerate() {
        let y = -15.0 + 30.0 * (i as f64 + 0.5) / N_Y as f64;
        println!("{y:.1},{:.3}", rate(*g, episodes));
    }
    Ok(())
}

/// Goals of `n` greedy episodes of `policy` from start `y`, its first action replaced by
/// kick-to `first` when given.
fn goals_from(
    policy: &pearl_core::policy::Policy<'_>,
    env: &mut envs::any::AnyEnv,
    y: f64,
    first: Option<f64>,
    n: u32,
    env_rng: &mut Pcg32,
    policy_rng: &mut Pcg32,
) -> Result<u32, String> {
    let mut goals = 0u32;
    for _ in 0..n {
        let mut obs = env
            .reset_from(&[y], env_rng)
            .map_err(|e| format!("{e:?}"))?;
        for t in 0..policy.horizon() {
            let a = match (t, first) {
                (0, Some(x)) => act(0, &[x, 0.0]),
                _ => policy.act_with(&obs, Arith::F32, policy.sampling(), Some(&mut *policy_rng)),
            };
            let step = env.step(&a, env_rng);
            goals += u32::from(step.info.success);
            let done = step.done();
            obs = step.obs;
            if done {
                break;
            }
        }
    }
    Ok(goals)
}

/// `goals` of `n` episodes as a success rate.
fn rate(goals: u32, n: u32) -> f64 {
    f64::from(goals) / f64::from(n.max(1))
}

/// For each policy in `paths` and 15 start values of `y`: the policy's leaf of the start, its greedy success (100
/// episodes), and that of the best fixed first kick-to followed by the policy. The best of the
/// 32 kick-to midpoints of 5 bisections of `[0, 40]` is chosen on 25 episodes each and measured
/// again on 100 fresh ones, so the second number is not a maximum of noisy means.
fn first(paths: &[String]) -> Result<(), String> {
    println!("policy,start_y,start_leaf,policy_success,best_first_x,best_first_success");
    for path in paths {
        let bytes = std::fs::read(path).map_err(|e| format!("{path}: {e}"))?;
        let (policy, mut env, _, _) =
            pearl_host::rollout::open(&bytes).map_err(|e| format!("{path}: {e}"))?;
        let mut env_rng = Pcg32::from_seed_stream(7, 4);
        let mut policy_rng = Pcg32::from_seed_stream(7, 3);
        let (e, p) = (&mut env_rng, &mut policy_rng);
        for i in 0..15 {
            let y = -15.0 + 30.0 * (f64::from(i) + 0.5) / 15.0;
            // The leaf of a start at y (the start's noise moves it little).
            let start = env.reset_from(&[y], e).map_err(|err| format!("{err:?}"))?;
            let leaf = policy.leaf_of(&start, Arith::F32);
            let own = rate(goals_from(&policy, &mut env, y, None, 100, e, p)?, 100);
            let mut best = (0.0, -1.0);
            for k in 0..32 {
                let x = 1.25 * (f64::from(k) + 0.5);
                let s = rate(goals_from(&policy, &mut env, y, Some(x), 25, e, p)?, 25);
                if s > best.1 {
                    best = (x, s);
                }
            }
            let again = rate(
                goals_from(&policy, &mut env, y, Some(best.0), 100, e, p)?,
                100,
            );
            println!("{path},{y:.1},{leaf},{own:.3},{:.3},{again:.3}", best.0);
        }
    }
    Ok(())
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let num = |i: usize| args.get(i).and_then(|s| s.parse::<f64>().ok());
    let result = match args.first().map(String::as_str) {
        Some("plan") => match (num(1), num(2), num(3)) {
            (Some(y), Some(x1), Some(x2)) => {
                let mut rng = Pcg32::from_seed_stream(7, 11);
                let (closed, open) = plan(y, x1, x2, 200, 40, &mut rng);
                println!("y {y} x1 {x1} x2 {x2}: closed {closed:.3} open {open:.3}");
                Ok(())
            }
            _ => Err("plan needs Y X1 X2 (numbers)".to_string()),
        },
        Some("grid") => match num(1) {
            Some(y) => {
                let mut rng = Pcg32::from_seed_stream(7, 12);
                let xs: Vec<f64> = (0..20).map(|i| f64::from(i) * 0.5).collect();
                let header: Vec<String> = xs[..16].iter().map(|x| format!("{x:.1}")).collect();
                println!("x1\\x2,{}", header.join(","));
                for &x1 in &xs {
                    let row: Vec<String> = xs[..16]
                        .iter()
                        .map(|&x2| format!("{:.2}", plan(y, x1, x2, 40, 1, &mut rng).1))
                        .collect();
                    println!("{x1:.1},{}", row.join(","));
                }
                Ok(())
            }
            None => Err("grid needs Y (a number)".to_string()),
        },
        Some("starts") if args.len() > 1 => starts(&args[1..]),
        Some("first") if args.len() > 1 => first(&args[1..]),
        _ => Err(
            "usage: soccer_plans plan Y X1 X2 | grid Y | starts POLICY.bin... | first POLICY.bin..."
                .to_string(),
        ),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("soccer_plans: {e}");
            ExitCode::from(2)
        }
    }
}
