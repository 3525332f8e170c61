//! `policy_best.bin`: the policy as it was at a trial's best greedy evaluation (the first of
//! equal success), recorded in `done.json` as `best_success` / `best_episode`. Checked against
//! a re-run of the same trial cut at that evaluation's episode, whose final policy must be the
//! same bytes (an evaluation reads the abstraction as it is after that episode, before the
//! refinement that follows it).

use pearl_host::config::{Config, Domain, Variant};
use pearl_host::output::DoneRecord;
use pearl_host::presets::{self, Family};
use pearl_host::trial::{POLICY_BEST_FILE, POLICY_FILE, TrialOutput, run_trial};

/// Office uniform (reference), 400 episodes, an evaluation of 10 episodes every 40.
fn config(episodes: u32) -> Config {
    let mut cfg = presets::find(Family::Reference, Domain::Office, Variant::Uniform)
        .expect("preset")
        .resolve(&[])
        .expect("valid preset");
    cfg.episodes = episodes;
    cfg.eval_every = 40;
    cfg.eval_episodes = 10;
    cfg
}

fn artifact<'a>(out: &'a TrialOutput, name: &str) -> Option<&'a [u8]> {
    out.artifacts
        .iter()
        .find(|(n, _)| n == name)
        .map(|(_, b)| b.as_slice())
}

#[test]
fn the_best_policy_is_the_policy_at_the_first_best_evaluation() {
    let mut earlier_than_last = 0;
    for trial in 0..4 {
        let full = run_trial(&config(400), trial, &mut |_| {}).expect("trial");
        let top = full
            .evals
            .iter()
            .map(|e| e.success_rate)
            .fold(f64::NEG_INFINITY, f64::max);
        let first_top = full
            .evals
            .iter()
            .find(|e| e.success_rate == top)
            .copied()
            .expect("evaluations");
        assert_eq!(full.best, Some(first_top), "trial {trial}");
        let done = DoneRecord::from_output(trial, &full, 0.0);
        assert_eq!(
            (done.best_success, done.best_episode),
            (Some(first_top.success_rate), Some(first_top.episode))
        );
        let best = artifact(&full, POLICY_BEST_FILE).expect("policy_best.bin");
        let cut = run_trial(&config(first_top.episode), trial, &mut |_| {}).expect("cut trial");
        assert_eq!(
            Some(best),
            artifact(&cut, POLICY_FILE),
            "trial {trial}: policy_best.bin is not the policy after episode {}",
            first_top.episode
        );
        if first_top.episode < full.evals.last().expect("evaluations").episode {
            earlier_than_last += 1;
            assert_ne!(Some(best), artifact(&full, POLICY_FILE), "trial {trial}");
        }
    }
    // Otherwise the test would only show that the last policy is the last policy.
    assert!(
        earlier_than_last > 0,
        "every trial's best evaluation was its last"
    );
}

#[test]
fn a_trial_without_evaluations_has_no_best_policy() {
    let mut cfg = config(50);
    cfg.eval_every = 0;
    let out = run_trial(&cfg, 0, &mut |_| {}).expect("trial");
    assert_eq!(out.best, None);
    assert!(artifact(&out, POLICY_BEST_FILE).is_none());
    assert!(artifact(&out, POLICY_FILE).is_some());
}
