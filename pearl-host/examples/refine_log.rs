//! One trial with a line for every greedy evaluation and every refinement phase: what the phase
//! selected, split and skipped, and why flexible splits were skipped. For looking inside a
//! trial (a collapse, a trial that never learns); the trial is the one `pearl train` runs.
//!
//! ```sh
//! cargo run --release -p pearl-host --example refine_log -- FAMILY DOMAIN VARIANT TRIAL [KEY=VALUE...]
//! cargo run --release -p pearl-host --example refine_log -- reference office flexible 6 > t6.csv
//! ```
//!
//! Output (CSV on standard output): `kind,episode,...` with `kind` one of `eval`
//! (`success_rate,mean_return,abstract_states,abstract_actions`) and `refine` (`beta,fraction,
//! state_candidates,states_selected,states_split,states_skipped,action_candidates,
//! actions_selected,actions_split,arena_full,flex_split,flex_too_few_samples,
//! flex_constant_values,flex_one_cluster,flex_one_class_predicted,flex_failed,points_splits,
//! points_min,points_max,points_total,abstract_states,abstract_actions`; the `flex_*` counts are
//! this phase's, not the trial's running totals; `points_*` are the points this phase's flexible
//! splits gathered to cluster: splits attempted, fewest and most of one split, and the sum).

use std::process::ExitCode;

use pearl_core::agent::{Event, FlexReport};
use pearl_host::config::{Domain, Override, Variant};
use pearl_host::presets::{self, parse_family};
use pearl_host::trial::with_agent;

fn main() -> ExitCode {
    match run() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("refine_log: {e}");
            eprintln!("usage: refine_log FAMILY DOMAIN VARIANT TRIAL [KEY=VALUE...]");
            ExitCode::from(2)
        }
    }
}

fn run() -> Result<(), String> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [family, domain, variant, trial, sets @ ..] = args.as_slice() else {
        return Err("four arguments needed".into());
    };
    let family = parse_family(family)?;
    let domain: Domain = serde_plain(domain)?;
    let variant: Variant = serde_plain(variant)?;
    let trial: u64 = trial
        .parse()
        .map_err(|_| format!("TRIAL `{trial}` is not a number"))?;
    let overrides = sets
        .iter()
        .map(|s| Override::from_set(s).map_err(|e| e.to_string()))
        .collect::<Result<Vec<_>, _>>()?;
    let preset = presets::find(family, domain, variant)
        .ok_or_else(|| format!("no preset for {domain:?} {variant:?}"))?;
    let cfg = preset.resolve(&overrides).map_err(|e| e.to_string())?;
    let episodes = cfg.episodes;
    println!("kind,episode,values...");
    with_agent(&cfg, trial, |agent, env, streams| {
        let mut last = FlexReport::default();
        agent.run(env, streams, episodes, |e, a| match e {
            Event::Episode(..) => {}
            Event::Eval(ep, ev) => {
                let (s, n) = sizes(a);
                println!("eval,{ep},{},{},{s},{n}", ev.success_rate, ev.mean_return);
            }
            Event::Refine(ep, r) => {
                let f = r.flexible;
                let (s, n) = sizes(a);
                println!(
                    "refine,{ep},{:.4},{:.4},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{s},{n}",
                    r.beta,
                    r.fraction,
                    r.selection.state_candidates,
                    r.selection.states,
                    r.states_split,
                    r.states_skipped,
                    r.selection.action_candidates,
                    r.selection.actions,
                    r.actions_split,
                    u8::from(r.arena_full),
                    f.split - last.split,
                    f.too_few_samples - last.too_few_samples,
                    f.constant_values - last.constant_values,
                    f.one_cluster - last.one_cluster,
                    f.one_class_predicted - last.one_class_predicted,
                    f.failed - last.failed,
                    r.points.splits,
                    r.points.min,
                    r.points.max,
                    r.points.total,
                );
                last = f;
            }
        })
    })
    .map_err(|e| e.to_string())?
    .map_err(|e| format!("trial {trial}: {e}"))
}

fn sizes(a: &pearl_core::agent::Agent<'_, f32>) -> (usize, usize) {
    let abs = a.abstraction();
    (abs.num_states(), abs.num_actions())
}

fn serde_plain<T: serde::de::DeserializeOwned>(s: &str) -> Result<T, String> {
    serde_json::from_value(serde_json::Value::String(s.to_owned()))
        .map_err(|_| format!("`{s}` is not a known name"))
}
