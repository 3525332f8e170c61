//! Learning end to end through the host's trial runner (`pearl_host::trial::run_trial`, the
//! function `pearl train` calls): a seeded snapshot of a short run, thread-count independence,
//! and a learning check on Office.

use pearl_host::config::{Domain, Variant};
use pearl_host::presets::{self, Family};
use pearl_host::trial::{Progress, TrialOutput, run_trial};

fn config(family: Family, domain: Domain, variant: Variant) -> pearl_host::config::Config {
    presets::find(family, domain, variant)
        .expect("preset")
        .resolve(&[])
        .expect("valid preset")
}

fn run(cfg: &pearl_host::config::Config, trial: u64) -> TrialOutput {
    run_trial(cfg, trial, &mut |_: Progress| {}).expect("trial runs")
}

/// A compact, exact fingerprint of a trial: every episode's numbers and every evaluation.
fn fingerprint(out: &TrialOutput) -> String {
    let mut s = String::new();
    for e in &out.episodes {
        s.push_str(&format!(
            "{} {} {} {} {} {} {:.6}\n",
            e.episode,
            e.ret,
            u8::from(e.success),
            e.steps,
            e.abstract_states,
            e.abstract_actions,
            e.epsilon
        ));
    }
    for e in &out.evals {
        s.push_str(&format!(
            "eval {} {} {}\n",
            e.episode, e.success_rate, e.mean_return
        ));
    }
    s.push_str(&format!(
        "end {} {} {}\n",
        out.abstract_states, out.abstract_actions, out.refine_full
    ));
    s
}

#[test]
fn seeded_short_runs_match_their_snapshots() {
    // Any unintended change of behaviour (environment, agent, refinement, RNG) shows up here.
    for (domain, episodes) in [
        (Domain::Office, 300),
        (Domain::Pinball, 200),
        (Domain::Transport, 300),
        (Domain::Soccer, 200),
    ] {
        let mut cfg = config(Family::PaperTables, domain, Variant::Uniform);
        cfg.episodes = episodes;
        cfg.eval_every = 100;
        cfg.eval_episodes = 10;
        let out = run(&cfg, 1);
        insta::assert_snapshot!(
            format!("{}_uniform_trial1", domain.as_str()),
            fingerprint(&out)
        );
    }
}

#[test]
fn a_trial_does_not_depend_on_its_neighbours_or_threads() {
    let mut cfg = config(Family::Reference, Domain::Office, Variant::Uniform);
    cfg.episodes = 400;
    cfg.eval_episodes = 10;
    let alone = fingerprint(&run(&cfg, 5));
    // The same trial computed on a worker thread while other trials run on another thread.
    let (beside, _) = std::thread::scope(|s| {
        let a = s.spawn(|| fingerprint(&run(&cfg, 5)));
        let b = s.spawn(|| fingerprint(&run(&cfg, 6)));
        (a.join().unwrap(), b.join().unwrap())
    });
    assert_eq!(alone, beside);
    assert_ne!(alone, fingerprint(&run(&cfg, 6)));
}

#[test]
fn uniform_pearl_learns_office() {
    // The reference preset (variables_to_split = 1 as the reference code effectively runs, its
    // dispersion measures) at a reduced budget of 3 000 episodes, 2 trials: the greedy policy
    // must reach the goal in most evaluation episodes. The full 10×5 000 experiment is in the
    // README and the closing note of the issue.
    let mut cfg = config(Family::Reference, Domain::Office, Variant::Uniform);
    cfg.episodes = 3_000;
    for trial in [1u64, 2] {
        let out = run(&cfg, trial);
        let last = out.evals.last().unwrap().success_rate;
        assert!(last >= 0.8, "trial {trial}: final greedy success {last}");
        assert!(out.abstract_states > 16, "refinement happened");
    }
}
