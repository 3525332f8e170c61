//! Learning end to end through the host's trial runner (`pearl_host::trial::run_trial`, the
//! function `pearl train` calls): a seeded snapshot of a short run, thread-count independence,
//! and a learning check on Office.

use pearl_core::agent::ClusterPoints;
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
            format!("{}_uniform_trial1", domain.name()),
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
    // dispersion measures, its frozen concrete Q table) at its budget of 5 000 episodes, 2
    // trials: the greedy policy must reach the goal in most evaluation episodes. (Until the
    // frozen table joined the preset this ran 3 000 episodes; with it trial 1 is at 0.76 there,
    // and at 0.99 at 5 000. The reference code itself is at 0.74 on seed 1 at 1 500 episodes.)
    let cfg = config(Family::Reference, Domain::Office, Variant::Uniform);
    assert_eq!(cfg.episodes, 5_000);
    for trial in [1u64, 2] {
        let out = run(&cfg, trial);
        let last = out.evals.last().unwrap().success_rate;
        assert!(last >= 0.8, "trial {trial}: final greedy success {last}");
        assert!(out.abstract_states > 16, "refinement happened");
    }
}

#[test]
fn each_reference_switch_changes_a_flexible_run() {
    // The reference family turns on the four flexible-refinement switches of `[compat]`;
    // turning any one of them off must change what a seeded run does (so each is wired through
    // to the agent). The threshold schedule matters only when the reference's 0.01 steps
    // overshoot past a merge height (2 of the 40 reference fixture cases), which is rare: it is
    // checked on a 1 000-episode Pinball run (trial 4 differs; 1 000 episodes of Transport or
    // Soccer trial 4 happen not to), the others on 700 episodes of Office.
    let short = |domain, episodes| {
        let mut c = config(Family::Reference, domain, Variant::Flexible);
        c.episodes = episodes;
        c.eval_episodes = 10;
        c
    };
    let office = short(Domain::Office, 700);
    let pinball = short(Domain::Pinball, 1_000);
    for c in [&office, &pinball] {
        assert!(c.compat.merge_close_clusters);
        assert_eq!(
            c.compat.threshold_schedule,
            pearl_host::config::NamedSchedule::Reference
        );
        assert_eq!(c.compat.concrete_q, pearl_host::config::ConcreteQ::Frozen);
        assert_eq!(c.compat.cluster_points, ClusterPoints::IntervalStates);
    }
    let mut merge_off = office.clone();
    merge_off.compat.merge_close_clusters = false;
    let mut live_q = office.clone();
    live_q.compat.concrete_q = pearl_host::config::ConcreteQ::Live;
    let mut reservoir = office.clone();
    reservoir.compat.cluster_points = ClusterPoints::Reservoir;
    let mut exact_cut = pinball.clone();
    exact_cut.compat.threshold_schedule = pearl_host::config::NamedSchedule::Exact;
    for (name, base, changed) in [
        ("merge_close_clusters", &office, &merge_off),
        ("concrete_q", &office, &live_q),
        ("cluster_points", &office, &reservoir),
        ("threshold_schedule", &pinball, &exact_cut),
    ] {
        let (a, b) = (fingerprint(&run(base, 4)), fingerprint(&run(changed, 4)));
        assert!(a != b, "compat.{name} changed nothing");
    }
}

#[test]
fn seeded_flexible_office_run_learns_and_matches_its_snapshot() {
    // A flexible run that learns something (the short uniform snapshots above score 0 at every
    // evaluation): Office, reference preset, trial 1, 2 000 episodes. Its evaluations and sizes
    // are pinned exactly, its episodes by a hash; and it must have learned.
    let mut cfg = config(Family::Reference, Domain::Office, Variant::Flexible);
    cfg.episodes = 2_000;
    cfg.eval_episodes = 20;
    let out = run(&cfg, 1);
    let best = out
        .evals
        .iter()
        .map(|e| e.success_rate)
        .fold(0.0f64, f64::max);
    assert!(best >= 0.5, "greedy success never reached 0.5: {best}");
    let full = fingerprint(&out);
    let (episodes, rest): (Vec<&str>, Vec<&str>) = full
        .lines()
        .partition(|l| !l.starts_with("eval") && !l.starts_with("end"));
    let h = pearl_core::rng::fnv1a(pearl_core::rng::FNV_OFFSET, episodes.join("\n").as_bytes());
    insta::assert_snapshot!(
        "office_flexible_reference_trial1",
        format!("episodes fnv1a {h:016x}\n{}\n", rest.join("\n"))
    );
}
