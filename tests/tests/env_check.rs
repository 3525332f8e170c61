//! Gymnasium's environment checker (`envs::check`) on all four domains: same seed → same
//! trajectory, different seeds differ where the domain is stochastic, observations inside their
//! declared bounds, no NaN, over thousands of random steps (with out-of-bounds parameters mixed
//! in to exercise clipping).

use envs::any::{AnyEnv, Domain, DomainOptions};
use envs::check::check_env;

fn check(domain: Domain, noise: bool, stochastic: bool) {
    let opts = DomainOptions {
        noise,
        ..DomainOptions::default()
    };
    let mut env = AnyEnv::new(domain, &opts).unwrap();
    for seed in [0u64, 1, 2] {
        let report = check_env(&mut env, seed, 5_000, stochastic)
            .unwrap_or_else(|e| panic!("{domain} (noise {noise}) seed {seed}: {e}"));
        assert_eq!(report.steps, 5_000);
        assert!(report.episodes >= 1);
    }
}

#[test]
fn office_passes_the_checker() {
    check(Domain::Office, true, true);
    check(Domain::Office, false, false);
}

#[test]
fn transport_passes_the_checker() {
    // Fly lands at a random airport even without slip, so both settings are stochastic.
    check(Domain::Transport, true, true);
    check(Domain::Transport, false, true);
}

#[test]
fn pinball_passes_the_checker() {
    check(Domain::Pinball, true, false);
}

#[test]
fn soccer_passes_the_checker() {
    // The reset draws the player's y, so Soccer is stochastic even without entity noise.
    check(Domain::Soccer, true, true);
    check(Domain::Soccer, false, true);
}

#[test]
fn pinball_is_deterministic_whatever_the_seed() {
    let mut env = AnyEnv::new(Domain::Pinball, &DomainOptions::default()).unwrap();
    let a = envs::check::run_checked(&mut env, 1, 9, 2_000).unwrap();
    let b = envs::check::run_checked(&mut env, 2, 9, 2_000).unwrap();
    assert_eq!(
        a, b,
        "Pinball has no noise: the environment seed must not matter"
    );
}
