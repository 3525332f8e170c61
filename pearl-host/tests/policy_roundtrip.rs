//! Export → load → act gives the learner's greedy action: for agents trained on all four domains
//! (uniform and flexible variants, and flexible with RFF splits on Office and Pinball) and for a
//! hand-built abstraction with classifier splits.

use envs::any::{AnyEnv, Domain, DomainOptions};
use pearl_core::abstraction::{Abstraction, Storage};
use pearl_core::agent::{AgentConfig, Kernel, Variant};
use pearl_core::apt::{AptNode, Sampling};
use pearl_core::env::Env;
use pearl_core::math::Value;
use pearl_core::policy::{Arith, Policy};
use pearl_core::rng::Pcg32;
use pearl_core::space::{StateSpace, VarKind};
use pearl_core::svm::LinearClassifier;
use pearl_core::tree::{Node, NodeId};
use pearl_host::export::{PolicyDraft, export_policy};
use pearl_host::learner::{Capacity, run_agent};

/// A state drawn uniformly from `space` (integers and flags over their integers), sometimes
/// pushed out of the bounds or set to NaN to exercise clamping.
fn sample_state(space: &StateSpace, rng: &mut Pcg32) -> Vec<f64> {
    space
        .vars()
        .iter()
        .map(|v| {
            let r = rng.below(100);
            match (v.kind, r) {
                (_, 0) => f64::NAN,
                (_, 1) => v.high + 1.0,
                (_, 2) => v.low - 1.0,
                (_, 3) => v.high,
                (VarKind::Continuous, _) => rng.uniform(v.low, v.high),
                _ => v.low + f64::from(rng.below((v.high - v.low) as u32 + 1)),
            }
        })
        .collect()
}

#[derive(Debug, Default)]
struct Tally {
    states: u32,
    unique: u32,
    tied: u32,
}

/// Checks the decoded policy against the abstraction on `obs`: same leaf structure, and the
/// concrete action (midpoint, and a uniform draw from equal generators) equal to the one the
/// learner's greedy choice gives — exactly when the arg-max is unique, and one of the tied
/// maxima otherwise.
fn check_state<V: Value>(
    abs: &Abstraction<'_, V>,
    policy: &Policy<'_>,
    obs: &[f64],
    t: &mut Tally,
) {
    t.states += 1;
    let leaf = abs.state_of_f64(obs);
    let best = abs.max_q(leaf);
    let tied: Vec<_> = abs.actions(leaf).filter(|&a| abs.q(a) == best).collect();
    assert!(!tied.is_empty());
    let chosen = if tied.len() == 1 {
        t.unique += 1;
        // The learner's own greedy choice.
        let mut rng = Pcg32::new(7, 7);
        abs.greedy(leaf, &mut rng).unwrap()
    } else {
        t.tied += 1;
        tied[0]
    };
    assert!(tied.contains(&chosen));
    let mid = abs
        .sample(chosen, Sampling::Midpoint, &mut Pcg32::new(1, 1))
        .unwrap();
    assert_eq!(policy.act(obs), mid, "midpoint action at {obs:?}");
    let mut r1 = Pcg32::new(obs.len() as u64, 3);
    let mut r2 = r1.clone();
    let uni = abs.sample(chosen, Sampling::Uniform, &mut r1).unwrap();
    assert_eq!(
        policy.act_with(obs, Arith::F32, Sampling::Uniform, Some(&mut r2)),
        uni,
        "uniform action at {obs:?}"
    );
    assert_eq!(r1, r2, "the same number of draws");
    let b = abs.action_box(chosen).unwrap();
    let la = policy.leaf_action(policy.leaf_of(obs, Arith::F32)).unwrap();
    assert_eq!((la.label, la.n), (b.label, b.n));
    assert_eq!(la.lo, b.lo);
    assert_eq!(la.hi, b.hi);
}

fn config(domain: Domain) -> (AgentConfig, u32) {
    match domain {
        Domain::Office => {
            let mut c = AgentConfig::new(0.05, 0.99, 0.1, 0.9989);
            c.variables_to_split = 1;
            (c, 600)
        }
        Domain::Pinball => {
            let mut c = AgentConfig::new(0.1, 0.999, 0.1, 0.9997);
            c.k_cap = 40;
            c.k_cap_actions = 15;
            c.horizon = 600;
            c.sampling = Sampling::Midpoint;
            (c, 250)
        }
        Domain::Transport => (AgentConfig::new(0.05, 0.99, 0.1, 0.998), 400),
        Domain::Soccer => {
            let mut c = AgentConfig::new(0.1, 0.99, 0.1, 0.99);
            c.sampling = Sampling::Midpoint;
            (c, 1_500)
        }
    }
}

#[test]
fn trained_policies_round_trip_on_all_domains() {
    let settings = Domain::ALL
        .into_iter()
        .flat_map(|d| {
            [
                (d, Variant::Uniform, Kernel::Linear),
                (d, Variant::Flexible, Kernel::Linear),
            ]
        })
        .chain([
            (Domain::Office, Variant::Flexible, Kernel::Rff),
            (Domain::Pinball, Variant::Flexible, Kernel::Rff),
        ]);
    for (domain, variant, kernel) in settings {
        let opts = DomainOptions::default();
        let mut env = AnyEnv::new(domain, &opts).unwrap();
        let state = env.observation_space().clone();
        let actions = env.action_space().clone();
        let (mut cfg, episodes) = config(domain);
        cfg.eval_every = 0;
        cfg.variant = variant;
        cfg.kernel = kernel;
        let cap = Capacity {
            actions: 1 << 17,
            memo: 1 << 14,
            ..Capacity::default()
        };
        let tally = run_agent::<f32, _>(
            &mut env,
            cfg,
            &cap,
            3,
            episodes,
            |_, _| {},
            |agent| {
                let abs = agent.abstraction();
                let blob = export_policy(agent, domain, &opts, &state, &actions).unwrap();
                let policy = Policy::from_bytes(&blob).unwrap();
                assert_eq!(policy.num_leaves(), abs.num_states(), "{domain}");
                assert_eq!(policy.num_nodes(), abs.tree().len(), "{domain}");
                assert_eq!(policy.horizon(), cfg.horizon);
                assert_eq!(policy.sampling(), cfg.sampling);
                assert_eq!(Domain::from_tag(policy.domain()), Some(domain));
                assert_eq!(DomainOptions::from_settings(policy.settings()), Some(opts));
                assert!(policy.matches(&state, &actions));
                if kernel == Kernel::Rff {
                    assert!(
                        policy.num_rff_classifiers() > 0,
                        "{domain}: no RFF split to test"
                    );
                    assert_eq!(
                        policy.num_rff_classifiers(),
                        abs.tree().rff_classifiers().len(),
                        "{domain} rff"
                    );
                    assert_eq!(
                        policy.version(),
                        3,
                        "policies are written as format version 3"
                    );
                    eprintln!(
                        "{domain} flexible rff: {} RFF splits, {} linear",
                        policy.num_rff_classifiers(),
                        policy.num_classifiers()
                    );
                } else if variant == Variant::Flexible {
                    assert_eq!(
                        policy.version(),
                        3,
                        "policies are written as format version 3"
                    );
                    assert!(
                        policy.num_classifiers() > 0,
                        "{domain}: no classifier split to test"
                    );
                    assert_eq!(
                        policy.num_classifiers(),
                        abs.tree().classifiers().len(),
                        "{domain} flexible"
                    );
                    eprintln!(
                        "{domain} flexible: {} classifier splits",
                        policy.num_classifiers()
                    );
                }
                assert!(
                    abs.num_states() > 4,
                    "{domain}: training refined the abstraction"
                );
                let mut rng = Pcg32::new(42, 0);
                let mut t = Tally::default();
                for _ in 0..3_000 {
                    let obs = sample_state(&state, &mut rng);
                    check_state(abs, &policy, &obs, &mut t);
                }
                // And the states the policy itself visits.
                let mut env2 = AnyEnv::new(domain, &opts).unwrap();
                let mut erng = Pcg32::new(5, 4);
                for _ in 0..5 {
                    let mut obs = env2.reset(&mut erng);
                    for _ in 0..cfg.horizon {
                        check_state(abs, &policy, &obs, &mut t);
                        let step = env2.step(&policy.act(&obs), &mut erng);
                        if step.done() {
                            break;
                        }
                        obs = step.obs;
                    }
                }
                t
            },
        )
        .unwrap();
        eprintln!("{domain} {variant:?} {kernel:?}: {tally:?}");
        // Soccer's leaves share Q values after the initial action bisections (copied values),
        // so most of its states have tied maxima; every domain still has many unique ones.
        assert!(tally.unique >= 50, "{domain}: {tally:?}");
    }
}

/// A hand-built Office abstraction with axis and classifier splits (the flexible variant's
/// node kind), random Q values: the policy walks classifier nodes exactly as the SPA-CAT does.
#[test]
fn hand_built_classifier_splits_round_trip() {
    let env = AnyEnv::new(Domain::Office, &DomainOptions::default()).unwrap();
    let state = env.observation_space().clone();
    let actions = env.action_space().clone();
    let mut nodes = vec![Node::EMPTY; 256];
    let mut classifiers = vec![LinearClassifier::EMPTY; 8];
    let mut apt = vec![AptNode::EMPTY; 4096];
    let mut q = vec![0.0f32; 4096];
    let mut abs = Abstraction::new(
        &state,
        &actions,
        Storage {
            nodes: &mut nodes,
            classifiers: &mut classifiers,
            actions: &mut apt,
            q: &mut q,
            rff: &mut [],
        },
    )
    .unwrap();
    let ch = abs.bisect_state(NodeId::ROOT, &[0, 2]).unwrap();
    // A 3-class classifier on (x, y, coffee) in child 1, a 2-class one on y in child 2.
    let mut c3 = LinearClassifier::EMPTY;
    c3.n_features = 3;
    c3.n_classes = 3;
    c3.vars[..3].copy_from_slice(&[0, 1, 3]);
    c3.offset[..3].copy_from_slice(&[0.5, 0.1, 0.0]);
    c3.scale[..3].copy_from_slice(&[2.0, 1.25, 1.0]);
    c3.weights[0][..3].copy_from_slice(&[1.0, -0.5, 0.25]);
    c3.weights[1][..3].copy_from_slice(&[-1.0, 0.75, 0.0]);
    c3.weights[2][..3].copy_from_slice(&[0.1, 0.1, -2.0]);
    c3.bias[..3].copy_from_slice(&[0.0, 0.1, 0.2]);
    let first = ch.first;
    let k3 = abs
        .split_state_classifier(NodeId(first.0 + 1), &c3)
        .unwrap();
    let mut c2 = LinearClassifier::EMPTY;
    c2.n_features = 1;
    c2.n_classes = 2;
    c2.vars[0] = 1;
    c2.offset[0] = 0.0;
    c2.scale[0] = 1.0;
    c2.weights[0][0] = 1.0;
    c2.weights[1][0] = -1.0;
    c2.bias[..2].copy_from_slice(&[-0.3, 0.3]);
    abs.split_state_classifier(NodeId(first.0 + 2), &c2)
        .unwrap();
    // Refine below a classifier child and bisect some actions.
    let deep = abs.bisect_state(k3.first, &[1]).unwrap();
    for leaf in [deep.first, NodeId(first.0 + 3)] {
        let acts: Vec<_> = abs.actions(leaf).collect();
        for a in acts {
            let _ = abs.bisect_action(a);
        }
    }
    let mut rng = Pcg32::new(9, 9);
    for v in abs.q_values_mut() {
        *v = rng.next_f32() * 10.0 - 5.0;
    }
    let draft = PolicyDraft::from_abstraction(
        &abs,
        &state,
        &actions,
        Domain::Office.tag(),
        DomainOptions::default().settings_bytes().to_vec(),
        400,
        Sampling::Uniform,
    )
    .unwrap();
    let blob = draft.to_bytes().unwrap();
    let policy = Policy::from_bytes(&blob).unwrap();
    assert_eq!(policy.num_classifiers(), 2);
    assert_eq!(policy.num_leaves(), abs.num_states());
    let mut t = Tally::default();
    let mut seen = std::collections::HashSet::new();
    for _ in 0..20_000 {
        let obs = sample_state(&state, &mut rng);
        seen.insert(abs.state_of_f64(&obs));
        check_state(&abs, &policy, &obs, &mut t);
    }
    assert_eq!(t.tied, 0, "random Q values have no ties");
    // Every leaf, including all classifier children, was reached.
    assert_eq!(seen.len(), abs.num_states());
}
