//! `rollout` and `compare_fixed` on the committed firmware blobs and on freshly trained
//! policies of all four domains.

use envs::any::{AnyEnv, Domain, DomainOptions};
use pearl_core::agent::AgentConfig;
use pearl_core::apt::Sampling;
use pearl_core::env::Env;
use pearl_host::export::export_policy;
use pearl_host::learner::{Capacity, run_agent};
use pearl_host::rollout::{RolloutError, compare_fixed, rollout};

const OFFICE: &[u8] = include_bytes!("../../firmware/policies/office.bin");

#[test]
fn office_blob_rolls_out_deterministically() {
    let a = rollout(OFFICE, 50, 1, false).unwrap();
    assert_eq!(a, rollout(OFFICE, 50, 1, false).unwrap());
    assert_eq!(a.episodes, 50);
    // The committed policy is the trained one (its last evaluation succeeded 94 %).
    assert!(a.successes >= 40, "{a}");
    let x = rollout(OFFICE, 50, 1, true).unwrap();
    assert!(x.successes >= 40, "{x}");
    assert_ne!(a.checksum, rollout(OFFICE, 50, 2, false).unwrap().checksum);
    let line = a.to_string();
    assert!(line.starts_with("episodes=50 successes="), "{line}");
    assert!(line.contains(&format!("checksum={:016x}", a.checksum)));
}

#[test]
fn bad_blobs_are_errors() {
    let mut v = OFFICE.to_vec();
    v[0] ^= 1;
    assert!(matches!(
        rollout(&v, 1, 1, false),
        Err(RolloutError::Decode(_))
    ));
    // A changed byte under an intact checksum is refused by the checksum (format 3).
    let mut v = OFFICE.to_vec();
    v[5] = 1;
    assert!(matches!(
        rollout(&v, 1, 1, false),
        Err(RolloutError::Decode(_))
    ));
    // Tag 1 (Pinball) on an Office policy, checksum recomputed: the spaces differ.
    reseal(&mut v);
    assert!(matches!(
        rollout(&v, 1, 1, false),
        Err(RolloutError::SpaceMismatch(Domain::Pinball))
    ));
    let mut v = OFFICE.to_vec();
    v[5] = 9;
    reseal(&mut v);
    assert!(matches!(
        rollout(&v, 1, 1, false),
        Err(RolloutError::UnknownDomain(9))
    ));
}

/// The fixed-point policy picks the same leaf as the `f32` one on nearly every state of every
/// domain (it can differ only within Q16.16 rounding, 2⁻¹⁶, of a threshold).
#[test]
fn fixed_point_agrees_with_f32_on_all_domains() {
    for domain in Domain::ALL {
        let opts = DomainOptions::default();
        let mut env = AnyEnv::new(domain, &opts).unwrap();
        let state = env.observation_space().clone();
        let actions = env.action_space().clone();
        let mut cfg = AgentConfig::new(0.05, 0.99, 0.1, 0.995);
        cfg.eval_every = 0;
        if matches!(domain, Domain::Pinball | Domain::Soccer) {
            cfg.sampling = Sampling::Midpoint;
        }
        let cap = Capacity {
            actions: 1 << 17,
            memo: 1 << 14,
            ..Capacity::default()
        };
        let blob = run_agent::<f32, _>(
            &mut env,
            cfg,
            &cap,
            2,
            300,
            |_, _| {},
            |agent| export_policy(agent, domain, &opts, &state, &actions).unwrap(),
        )
        .unwrap();
        let c = compare_fixed(&blob, 20_000, 5, 1).unwrap();
        eprintln!(
            "{domain}: {} states, leaf differs {} ({:.4} %), label differs {}, max param diff {:.2e}",
            c.states,
            c.leaf_differs,
            100.0 * c.leaf_differs as f64 / c.states as f64,
            c.label_differs,
            c.max_param_diff
        );
        assert!(c.states >= 20_000);
        assert!(c.leaf_differs * 100 < c.states, "{domain}: {c:?}");
        assert!(c.max_param_diff < 1e-3, "{domain}: {c:?}");
    }
}

/// Recomputes a policy blob's CRC-32 trailer after an edit (format version 3).
fn reseal(v: &mut [u8]) {
    let n = v.len() - pearl_core::checksum::CRC_BYTES;
    let t = pearl_core::checksum::trailer(&v[..n]);
    v[n..].copy_from_slice(&t);
}
