//! The device learner (`envs::learn`, the firmware's `learn` build) on the host: its
//! configuration is the reference preset's, its run is `pearl train`'s trial when no arena fills,
//! a capacity too small is refused naming the shortfall, and its files are read by the host's
//! readers. pearl-core's allocation-free policy writer (the device's) writes the host export's
//! bytes.

use envs::any::{AnyEnv, Domain, DomainOptions};
use envs::learn::{
    self, DEVICE_CAPACITY, OFFICE_ACTION_BISECTIONS, OFFICE_INITIAL_ACTIONS, OFFICE_INITIAL_NODES,
    OFFICE_INITIAL_SPLIT, OFFICE_UNIFORM, Shortfall,
};
use envs::office::{Office, OfficeConfig};
use pearl_core::agent::{Agent, AgentConfig, AgentError, Capacity, StorageSizes};
use pearl_core::apt::Sampling;
use pearl_core::env::Env;
use pearl_core::policy::{BlobHeader, Policy, WriteError, write_policy};
use pearl_core::tree::{Arena, NodeId, RefineError};
use pearl_host::config::Variant;
use pearl_host::device_learn::learn;
use pearl_host::export::export_policy;
use pearl_host::learner::{OwnedStorage, run_agent};
use pearl_host::model::ModelDump;
use pearl_host::presets::{Family, find};

fn reference_office_uniform() -> pearl_host::config::Config {
    find(Family::Reference, Domain::Office, Variant::Uniform)
        .unwrap()
        .resolve(&[])
        .unwrap()
}

#[test]
fn the_device_configuration_is_the_reference_preset() {
    let cfg = reference_office_uniform();
    assert_eq!(pearl_host::trial::agent_config(&cfg), OFFICE_UNIFORM);
    let (split, bisections) = pearl_host::learner::initial_abstraction(Domain::Office);
    assert_eq!(split, OFFICE_INITIAL_SPLIT);
    assert_eq!(bisections, OFFICE_ACTION_BISECTIONS);
    assert_eq!(
        pearl_host::trial::domain_options(&cfg),
        envs::learn::OFFICE_OPTIONS
    );
}

/// With arenas that never fill, the device's run is `pearl train`'s trial: the same
/// evaluations, bit for bit (the device's smaller memo and selection buffers change nothing
/// on these seeds).
#[test]
fn the_device_run_is_the_reference_trial_when_no_arena_fills() {
    let mut cfg = reference_office_uniform();
    cfg.episodes = 600;
    for seed in [1u64, 4] {
        let trial = pearl_host::trial::run_trial(&cfg, seed, &mut |_| {}).unwrap();
        let run = learn(600, seed, &DEVICE_CAPACITY).unwrap();
        assert_eq!(run.summary.refine_full, 0);
        let evals: Vec<String> = trial
            .evals
            .iter()
            .map(|e| {
                learn::Line::Eval {
                    episode: e.episode,
                    success_rate: e.success_rate,
                    mean_return: e.mean_return,
                }
                .to_string()
            })
            .collect();
        assert_eq!(evals.len(), 6);
        assert_eq!(&run.lines[..6], &evals[..], "seed {seed}");
        assert_eq!(run.summary.states, trial.abstract_states);
        assert_eq!(run.summary.actions, trial.abstract_actions);
    }
}

#[test]
fn a_run_is_deterministic_and_its_files_read_back() {
    let a = learn(200, 3, &DEVICE_CAPACITY).unwrap();
    let b = learn(200, 3, &DEVICE_CAPACITY).unwrap();
    assert_eq!(a, b);
    assert_ne!(
        learn(200, 4, &DEVICE_CAPACITY).unwrap().summary.checksum,
        a.summary.checksum
    );
    assert_eq!(a.lines.len(), 3);
    assert!(a.lines[0].starts_with("eval episode=100 success_rate="));
    assert!(a.lines[2].starts_with("learned episodes=200 states="));
    assert!(a.lines[2].ends_with(&format!("checksum={:016x}", a.summary.checksum)));
    let policy = Policy::from_bytes(&a.policy).unwrap();
    assert_eq!(policy.num_leaves(), a.summary.states as usize);
    let model = ModelDump::from_bytes(&a.model).unwrap();
    assert_eq!(model.trial, 3);
    assert_eq!(model.episodes, 200);
    assert_eq!(model.nodes.len(), a.summary.nodes as usize);
    assert_eq!(model.apt.len(), a.summary.apt_nodes as usize);
    assert_eq!(
        model.config_fingerprint,
        pearl_host::device_learn::DEVICE_FINGERPRINT
    );
    assert_eq!(model.arenas.actions, DEVICE_CAPACITY.actions as u64);
}

#[test]
fn a_capacity_too_small_is_refused_naming_the_shortfall() {
    let short = |cap: Capacity| learn(10, 1, &cap).unwrap_err();
    let e = short(Capacity {
        nodes: 20,
        ..DEVICE_CAPACITY
    });
    assert_eq!(
        e,
        "capacity `nodes` is 20, the device learner needs at least 21 (1 short)"
    );
    let e = short(Capacity {
        actions: 80,
        ..DEVICE_CAPACITY
    });
    assert_eq!(
        e,
        "capacity `actions` is 80, the device learner needs at least 84 (4 short)"
    );
    let e = short(Capacity {
        traces: 0,
        ..DEVICE_CAPACITY
    });
    assert!(e.starts_with("capacity `traces` is 0"), "{e}");
    let e = short(Capacity {
        candidates: 4,
        ..DEVICE_CAPACITY
    });
    assert!(e.starts_with("capacity `candidates` is 4"), "{e}");
    // The const message (the firmware build's) names the arena too.
    let s = learn::check_capacity(&Capacity {
        nodes: 3,
        ..DEVICE_CAPACITY
    })
    .unwrap_err();
    assert_eq!(
        s,
        Shortfall {
            arena: "nodes",
            needed: 21,
            given: 3
        }
    );
    assert!(s.message().starts_with("capacity `nodes` is below the 21"));
    assert!(learn::check_capacity(&DEVICE_CAPACITY).is_ok());
}

/// The minimum `check_capacity` demands is exactly what the agent needs for the initial Office
/// abstraction: one slot less in either arena and `Agent::new` fails on that arena.
#[test]
fn the_checked_minimum_is_the_agents() {
    let env = Office::new(OfficeConfig::default());
    let build = |nodes: usize, actions: usize| {
        let cap = Capacity {
            nodes,
            actions,
            ..DEVICE_CAPACITY
        };
        let mut storage = OwnedStorage::<f32>::new(&StorageSizes::new(&OFFICE_UNIFORM, &cap));
        Agent::new(
            OFFICE_UNIFORM,
            &env,
            storage.lend(),
            OFFICE_INITIAL_SPLIT,
            OFFICE_ACTION_BISECTIONS,
            1,
        )
        .map(|a| (a.abstraction().tree().len(), a.abstraction().apts().len()))
    };
    assert_eq!(
        build(OFFICE_INITIAL_NODES, OFFICE_INITIAL_ACTIONS),
        Ok((OFFICE_INITIAL_NODES, OFFICE_INITIAL_ACTIONS))
    );
    assert!(
        learn::check_capacity(&Capacity {
            nodes: OFFICE_INITIAL_NODES,
            actions: OFFICE_INITIAL_ACTIONS,
            ..DEVICE_CAPACITY
        })
        .is_ok()
    );
    let nodes_short = build(OFFICE_INITIAL_NODES - 1, OFFICE_INITIAL_ACTIONS).unwrap_err();
    assert_eq!(
        nodes_short,
        AgentError::Initial(RefineError::Full(Arena::Nodes))
    );
    let actions_short = build(OFFICE_INITIAL_NODES, OFFICE_INITIAL_ACTIONS - 1).unwrap_err();
    assert_eq!(
        actions_short,
        AgentError::Initial(RefineError::Full(Arena::Actions))
    );
}

/// The device's writer against the host's export, on agents of every domain trained with
/// uniform refinement (one to four parameters per label, integer and real, flags).
#[test]
fn the_allocation_free_writer_writes_the_exports_bytes() {
    let domains: [(Domain, AgentConfig, u32); 4] = [
        (Domain::Office, OFFICE_UNIFORM, 400),
        (Domain::Pinball, pinball(), 60),
        (Domain::Transport, transport(), 200),
        (Domain::Soccer, soccer(), 200),
    ];
    for (domain, cfg, episodes) in domains {
        let opts = DomainOptions::default();
        let mut env = AnyEnv::new(domain, &opts).unwrap();
        let (state, actions) = (env.observation_space().clone(), env.action_space().clone());
        let cap = Capacity {
            nodes: 4_096,
            actions: 65_536,
            memo: 1 << 12,
            ..Capacity::DEFAULT
        };
        let (host, mine, short, leaves) = run_agent::<f32, _>(
            &mut env,
            cfg,
            &cap,
            2,
            episodes,
            |_, _| {},
            |agent| {
                let host = export_policy(agent, domain, &opts, &state, &actions).unwrap();
                let abs = agent.abstraction();
                let settings = opts.settings_bytes();
                let header = BlobHeader {
                    domain: domain.tag(),
                    settings: &settings,
                    horizon: cfg.horizon,
                    sampling: cfg.sampling,
                };
                let mut order = vec![NodeId::NONE; abs.tree().len()];
                let mut mine = Vec::new();
                let n = write_policy(abs, &state, &actions, &header, &mut order, &mut |b| {
                    mine.extend_from_slice(b)
                })
                .unwrap();
                assert_eq!(n, mine.len());
                let mut small = vec![NodeId::NONE; abs.tree().len() - 1];
                let short = write_policy(abs, &state, &actions, &header, &mut small, &mut |_| {});
                (host, mine, short, abs.num_states())
            },
        )
        .unwrap();
        assert!(leaves > 16, "{domain}: {leaves} abstract states");
        assert_eq!(mine, host, "{domain}");
        assert!(
            matches!(short, Err(WriteError::ScratchTooSmall(_))),
            "{domain}"
        );
    }
}

fn pinball() -> AgentConfig {
    let mut cfg = AgentConfig::new(0.1, 0.999, 0.1, 0.999);
    cfg.k_cap = 40;
    cfg.k_cap_actions = 15;
    cfg.variables_to_split = 1;
    cfg.horizon = 600;
    cfg.sampling = Sampling::Midpoint;
    cfg.n_refine = 10;
    cfg
}

fn transport() -> AgentConfig {
    let mut cfg = AgentConfig::new(0.1, 0.99, 0.1, 0.995);
    cfg.k_cap = 10;
    cfg.n_refine = 20;
    cfg
}

fn soccer() -> AgentConfig {
    let mut cfg = AgentConfig::new(0.1, 0.99, 0.1, 0.995);
    cfg.k_cap = 10;
    cfg.horizon = 100;
    cfg.n_refine = 20;
    cfg
}

/// A tree with classifier splits (flexible refinement) is refused before a byte is written.
#[test]
fn the_allocation_free_writer_refuses_classifier_splits() {
    let opts = DomainOptions::default();
    let mut env = AnyEnv::new(Domain::Office, &opts).unwrap();
    let (state, actions) = (env.observation_space().clone(), env.action_space().clone());
    let mut cfg = OFFICE_UNIFORM;
    cfg.variant = pearl_core::agent::Variant::Flexible;
    cfg.n_refine = 20;
    let cap = Capacity {
        nodes: 2_048,
        classifiers: 512,
        actions: 16_384,
        samples_per_state: 128,
        sample_states: 512,
        ..Capacity::DEFAULT
    };
    let (result, written, classifiers) = run_agent::<f32, _>(
        &mut env,
        cfg,
        &cap,
        1,
        200,
        |_, _| {},
        |agent| {
            let abs = agent.abstraction();
            let settings = opts.settings_bytes();
            let header = BlobHeader {
                domain: Domain::Office.tag(),
                settings: &settings,
                horizon: cfg.horizon,
                sampling: cfg.sampling,
            };
            let mut order = vec![NodeId::NONE; abs.tree().len()];
            let mut written = 0usize;
            let r = write_policy(abs, &state, &actions, &header, &mut order, &mut |b| {
                written += b.len()
            });
            (r, written, abs.tree().classifiers_used().0)
        },
    )
    .unwrap();
    assert!(
        classifiers > 0,
        "the flexible agent made no classifier split"
    );
    assert!(
        matches!(result, Err(WriteError::ClassifierSplit(_))),
        "{result:?}"
    );
    assert_eq!(written, 0);
}
