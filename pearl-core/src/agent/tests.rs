//! Unit tests of the agent: a corridor environment, seeded runs, storage sizes, resume.

use super::*;
use crate::cluster::{ClusterScratch, MergeStep};
use crate::env::{Info, StartError, Step};
use crate::math::Fix;
use crate::space::{Action, ActionSpace, ActionSpec, Obs, Param, StateSpace, Var, obs_from};
use crate::stats::StatePoint;
use crate::svm::SvmScratch;
use crate::tree::Node;
use std::vec;
use std::vec::Vec;

/// A corridor x ∈ [0, 1]: `move(d)`, d ∈ [−0.1, 0.1]; −1 a step, +10 and done at x ≥ 0.9;
/// a noisy start in [0, 0.2]; horizon 60.
struct Corridor {
    x: f64,
    t: u32,
    obs: StateSpace,
    act: ActionSpace,
}

impl Corridor {
    fn new() -> Self {
        Corridor {
            x: 0.0,
            t: 0,
            obs: StateSpace::new(&[Var::continuous(0.0, 1.0)]).unwrap(),
            act: ActionSpace::new(&[ActionSpec::new(&[Param::real(-0.1, 0.1)]).unwrap()]).unwrap(),
        }
    }
}

impl Env for Corridor {
    fn id(&self) -> &'static str {
        "Corridor-v0"
    }
    fn observation_space(&self) -> &StateSpace {
        &self.obs
    }
    fn action_space(&self) -> &ActionSpace {
        &self.act
    }
    fn reset(&mut self, rng: &mut Pcg32) -> Obs {
        self.x = rng.uniform(0.0, 0.2);
        self.t = 0;
        obs_from(&[self.x])
    }
    fn reset_from(&mut self, s: &[f64], _rng: &mut Pcg32) -> Result<Obs, StartError> {
        self.x = s[0];
        self.t = 0;
        Ok(obs_from(&[self.x]))
    }
    fn step(&mut self, a: &Action, _rng: &mut Pcg32) -> Step {
        let a = self.act.clip(a).unwrap();
        self.t += 1;
        self.x = (self.x + a.params[0]).clamp(0.0, 1.0);
        let goal = self.x >= 0.9;
        Step {
            obs: obs_from(&[self.x]),
            reward: if goal { 10.0 } else { -1.0 },
            terminated: goal,
            truncated: self.t >= 60,
            info: Info { success: goal },
        }
    }
}

/// Three bisections of x: 8 abstract states to start with.
const CORRIDOR_SPLIT: &[&[usize]] = &[&[0], &[0], &[0]];

/// Arenas for a uniform agent: `nodes` SPA-CAT nodes, `actions` APT nodes (and Q values),
/// 16 traces, 4096 memo slots, 64 candidates, nothing for flexible splits.
fn uniform_arenas<V: Value>(nodes: usize, actions: usize) -> OwnedStorage<V> {
    // Uniform, no frozen memo: only the variant and modes of a configuration decide the sizes.
    arenas_for(&AgentConfig::new(0.1, 0.9, 0.0, 0.9), nodes, actions)
}

/// [`uniform_arenas`] with the optional storage `cfg` needs (update counts, Q averages).
fn arenas_for<V: Value>(cfg: &AgentConfig, nodes: usize, actions: usize) -> OwnedStorage<V> {
    let cap = Capacity {
        nodes,
        classifiers: 0,
        actions,
        traces: 16,
        memo: 4096,
        samples_per_state: 0,
        sample_states: 0,
        interval_states: 0,
        candidates: 64,
    };
    OwnedStorage::new(&StorageSizes::new(cfg, &cap))
}

#[test]
fn storage_sizes_follow_the_configuration() {
    let cap = Capacity {
        nodes: 100_000,
        classifiers: 50,
        actions: 700,
        traces: 9,
        memo: 300,
        samples_per_state: 8,
        sample_states: 5,
        interval_states: 64,
        candidates: 11,
    };
    let mut cfg = config();
    // Uniform: no classifier, sample, interval-state or flexible working storage.
    let u = StorageSizes::new(&cfg, &cap);
    assert_eq!(u.nodes, crate::tree::MAX_NODES);
    assert_eq!((u.leaf_stats, u.sample_refs), (u.nodes, u.nodes));
    assert_eq!(
        (u.actions, u.q, u.snapshot, u.pair_stats),
        (700, 700, 700, 700)
    );
    assert_eq!((u.traces, u.memo, u.memo_frozen), (9, 300, 0));
    assert_eq!((u.state_candidates, u.action_candidates), (11, 11));
    assert_eq!(
        (u.classifiers, u.rff, u.samples, u.interval_states),
        (0, 0, 0, 0)
    );
    assert_eq!((u.flex_rows, u.flex_features, u.flex_steps), (0, 0, 0));
    // Flexible with the reservoir: the pool, and one flexible row per reservoir slot.
    cfg.variant = Variant::Flexible;
    let f = StorageSizes::new(&cfg, &cap);
    assert_eq!((f.classifiers, f.rff), (50, 50));
    assert_eq!(
        (f.samples, f.samples_per_state, f.interval_states),
        (40, 8, 0)
    );
    assert_eq!(f.flex_features, 8 * FEATURES_PER_SAMPLE);
    // Slices of these lengths let a split use every reservoir slot.
    let mut rows = vec![[0.0f32; MAX_STATE_VARS]; f.flex_rows];
    let mut values = vec![0.0f32; f.flex_values];
    let mut labels = vec![0u32; f.flex_labels];
    let mut cluster = vec![ClusterScratch::EMPTY; f.flex_cluster];
    let mut steps = vec![MergeStep::EMPTY; f.flex_steps];
    let mut svm = vec![SvmScratch::EMPTY; f.flex_svm];
    let mut features = vec![0.0f32; f.flex_features];
    let flex = FlexStorage {
        rows: &mut rows,
        values: &mut values,
        labels: &mut labels,
        cluster: &mut cluster,
        steps: &mut steps,
        svm: &mut svm,
        features: &mut features,
    };
    assert_eq!(flex.capacity(), 8);
    // Interval states replace the pool; the frozen memo doubles the memo.
    cfg.cluster_points = ClusterPoints::IntervalStates;
    cfg.concrete_q = ConcreteQ::Frozen;
    let i = StorageSizes::new(&cfg, &cap);
    assert_eq!((i.samples, i.interval_states, i.memo_frozen), (0, 64, 300));
    assert_eq!(i.flex_rows, 8);
    // Interval states mean nothing to the uniform variant.
    cfg.variant = Variant::Uniform;
    assert_eq!(StorageSizes::new(&cfg, &cap).interval_states, 0);
}

fn config() -> AgentConfig {
    let mut c = AgentConfig::new(0.1, 0.95, 0.5, 0.99);
    c.horizon = 60;
    c.n_refine = 20;
    c.eval_every = 20;
    c.eval_episodes = 20;
    c.k_cap = 4;
    c.k_cap_actions = 4;
    c.variables_to_split = 1;
    c
}

/// Runs `episodes` and returns every event's numbers, bit for bit, plus the final sizes.
fn trace<V: Value>(seed: u64, episodes: u32) -> (Vec<u64>, usize, usize, f64) {
    let mut env = Corridor::new();
    let mut arenas = uniform_arenas::<V>(256, 4096);
    let mut agent = Agent::new(config(), &env, arenas.lend(), CORRIDOR_SPLIT, 0, seed).unwrap();
    let mut streams = Streams::new(seed);
    let mut log = Vec::new();
    let mut last_eval = 0.0;
    agent
        .run(&mut env, &mut streams, episodes, |e, _| match e {
            Event::Episode(_, s) => {
                log.push(s.ret.to_bits());
                log.push(u64::from(s.steps));
            }
            Event::Eval(_, ev) => {
                log.push(ev.success_rate.to_bits());
                last_eval = ev.success_rate;
            }
            Event::Refine(_, r) => {
                log.push(u64::from(r.states_split) << 32 | u64::from(r.actions_split))
            }
        })
        .unwrap();
    let abs = agent.abstraction();
    (log, abs.num_states(), abs.num_actions(), last_eval)
}

#[test]
fn learns_the_corridor_and_refines() {
    let (_, states, actions, success) = trace::<f32>(3, 300);
    assert!(success >= 0.9, "greedy success {success}");
    assert!(states > 2, "states {states}");
    assert!(actions > states, "actions {actions}");
}

#[test]
fn fixed_point_agent_learns_too() {
    let (_, _, _, success) = trace::<Fix>(3, 300);
    assert!(success >= 0.9, "greedy success {success}");
}

#[test]
fn same_seed_same_run_other_seed_other_run() {
    let (a, ..) = trace::<f32>(7, 120);
    let (b, ..) = trace::<f32>(7, 120);
    let (c, ..) = trace::<f32>(8, 120);
    assert_eq!(a, b);
    assert_ne!(a, c);
}

#[test]
fn full_arena_is_reported_not_fatal() {
    let mut env = Corridor::new();
    // Room for the initial 2 states and a few splits only.
    let mut arenas = uniform_arenas::<f32>(20, 80);
    let mut agent = Agent::new(config(), &env, arenas.lend(), CORRIDOR_SPLIT, 0, 1).unwrap();
    let mut streams = Streams::new(1);
    let mut full = false;
    agent
        .run(&mut env, &mut streams, 200, |e, _| {
            if let Event::Refine(_, r) = e {
                full |= r.arena_full;
            }
        })
        .unwrap();
    assert!(full);
    assert!(agent.arena_full_events() > 0);
    assert!(agent.abstraction().num_states() <= 20);
    // Still acts: a greedy episode runs to an end.
    let ep = agent
        .greedy_episode(&mut env, &mut streams.eval_env, &mut streams.eval)
        .unwrap();
    assert!(ep.steps > 0);
}

#[test]
fn storage_too_small_is_an_error() {
    let env = Corridor::new();
    let mut arenas = uniform_arenas::<f32>(8, 64);
    arenas.traces.clear();
    assert_eq!(
        Agent::new(config(), &env, arenas.lend(), &[&[0]], 0, 1).err(),
        Some(AgentError::StorageTooSmall("traces"))
    );
    let mut arenas = uniform_arenas::<f32>(8, 64);
    arenas.snapshot.truncate(3);
    assert_eq!(
        Agent::new(config(), &env, arenas.lend(), &[&[0]], 0, 1).err(),
        Some(AgentError::StorageTooSmall("snapshot"))
    );
    let mut arenas = uniform_arenas::<f32>(0, 64);
    assert!(matches!(
        Agent::new(config(), &env, arenas.lend(), &[&[0]], 0, 1),
        Err(AgentError::New(_))
    ));
}

/// Stops a corridor trial at the refinement boundary after episode 40, copies the used
/// arenas and the memo into fresh ones, restores and runs on: the same events and the same
/// final abstraction as the uninterrupted trial.
#[test]
fn restore_at_a_boundary_resumes_exactly() {
    fn log_event(log: &mut Vec<u64>, e: Event) {
        match e {
            Event::Episode(_, s) => log.extend([s.ret.to_bits(), u64::from(s.steps)]),
            Event::Eval(_, ev) => log.push(ev.mean_return.to_bits()),
            Event::Refine(_, r) => {
                log.push(u64::from(r.states_split) << 32 | u64::from(r.actions_split))
            }
        }
    }
    let (seed, total) = (5, 100);
    let mut env = Corridor::new();
    let mut full_arenas = uniform_arenas::<f32>(256, 4096);
    let mut full_log = Vec::new();
    let mut agent =
        Agent::new(config(), &env, full_arenas.lend(), CORRIDOR_SPLIT, 0, seed).unwrap();
    let mut streams = Streams::new(seed);
    agent
        .run(&mut env, &mut streams, total, |e, _| {
            log_event(&mut full_log, e)
        })
        .unwrap();
    let full_q = agent.abstraction().q_values().to_vec();
    let full_state = agent.state();

    let mut a1 = uniform_arenas::<f32>(256, 4096);
    let mut log = Vec::new();
    let mut agent = Agent::new(config(), &env, a1.lend(), CORRIDOR_SPLIT, 0, seed).unwrap();
    let mut streams = Streams::new(seed);
    agent
        .run_from(&mut env, &mut streams, 1, 40, total, |e, _| {
            log_event(&mut log, e)
        })
        .unwrap();
    let state = agent.state();
    assert!(state.at_boundary);
    let used = UsedCounts {
        nodes: agent.abstraction().tree().len(),
        classifiers: 0,
        actions: agent.abstraction().apts().len(),
        rff: 0,
    };
    let states_then = agent.abstraction().num_states();

    let mut a2 = uniform_arenas::<f32>(256, 4096);
    a2.nodes[..used.nodes].copy_from_slice(&a1.nodes[..used.nodes]);
    a2.actions[..used.actions].copy_from_slice(&a1.actions[..used.actions]);
    a2.q[..used.actions].copy_from_slice(&a1.q[..used.actions]);
    a2.memo.copy_from_slice(&a1.memo);
    assert!(a2.memo.iter().any(|m| *m != MemoSlot::EMPTY));
    let mut agent = Agent::restore(config(), &env, a2.lend(), used, &state).unwrap();
    assert_eq!(agent.abstraction().num_states(), states_then);
    agent
        .run_from(&mut env, &mut streams, 41, total, total, |e, _| {
            log_event(&mut log, e)
        })
        .unwrap();
    assert_eq!(log, full_log);
    assert_eq!(agent.abstraction().q_values(), &full_q[..]);
    assert_eq!(agent.state(), full_state);

    // Not at a boundary: refused.
    let mut a3 = uniform_arenas::<f32>(256, 4096);
    let mut bad = state.clone();
    bad.at_boundary = false;
    assert_eq!(
        Agent::restore(config(), &env, a3.lend(), used, &bad).err(),
        Some(AgentError::Restore(RestoreError::NotAtBoundary))
    );
    // A corrupted node: an error, not a wrong tree.
    let mut a4 = uniform_arenas::<f32>(256, 4096);
    a4.nodes[..used.nodes].copy_from_slice(&a1.nodes[..used.nodes]);
    a4.actions[..used.actions].copy_from_slice(&a1.actions[..used.actions]);
    a4.nodes[1] = Node::Leaf {
        parent: NodeId(1),
        data: crate::tree::LeafData::EMPTY,
    };
    // (Found at the root, whose first child no longer names it.)
    assert_eq!(
        Agent::restore(config(), &env, a4.lend(), used, &state).err(),
        Some(AgentError::Restore(RestoreError::Node(0)))
    );
}

#[test]
fn beta_follows_its_schedule_in_each_mode() {
    // TD-to-V: 1, 0.98, … down by beta_decay per refinement phase to beta_min, then flat;
    // TD-only stays at 1 and V-only at 0 whatever the configured start and decay.
    for (mode, expect) in [
        (BetaMode::TdToV, None),
        (BetaMode::Td, Some(1.0)),
        (BetaMode::V, Some(0.0)),
    ] {
        let env = Corridor::new();
        let mut arenas = uniform_arenas::<f32>(256, 4096);
        let mut cfg = config();
        cfg.beta_mode = mode;
        cfg.beta_start = 0.5;
        cfg.beta_decay = 0.1;
        cfg.beta_min = 0.15;
        let mut agent = Agent::new(cfg, &env, arenas.lend(), CORRIDOR_SPLIT, 0, 3).unwrap();
        let mut seen = std::vec::Vec::new();
        for _ in 0..6 {
            seen.push(agent.beta());
            let report = agent.refine();
            assert_eq!(
                report.beta,
                *seen.last().unwrap(),
                "the phase uses the current β"
            );
        }
        seen.push(agent.beta());
        match expect {
            Some(b) => assert!(seen.iter().all(|&x| x == b), "{mode:?}: {seen:?}"),
            None => {
                let want = [0.5, 0.4, 0.3, 0.2, 0.15, 0.15, 0.15];
                for (got, w) in seen.iter().zip(want) {
                    assert!((got - w).abs() < 1e-12, "{seen:?}");
                }
            }
        }
    }
}

#[test]
fn frozen_concrete_q_needs_its_storage() {
    let env = Corridor::new();
    let mut arenas = uniform_arenas::<f32>(256, 4096);
    let mut cfg = config();
    cfg.concrete_q = ConcreteQ::Frozen;
    assert_eq!(
        Agent::new(cfg, &env, arenas.lend(), CORRIDOR_SPLIT, 0, 1).err(),
        Some(AgentError::StorageTooSmall("memo_frozen"))
    );
    let mut frozen = vec![MemoSlot::EMPTY; 4096];
    let mut storage = arenas.lend();
    storage.memo_frozen = &mut frozen;
    let mut agent = Agent::new(cfg, &env, storage, CORRIDOR_SPLIT, 0, 1).unwrap();
    let mut env = Corridor::new();
    let mut streams = Streams::new(1);
    agent.run(&mut env, &mut streams, 60, |_, _| {}).unwrap();
    assert!(!agent.memo_slots().iter().all(|m| *m == MemoSlot::EMPTY));
}

#[test]
fn interval_state_points_need_their_storage_when_flexible() {
    let env = Corridor::new();
    let mut arenas = uniform_arenas::<f32>(256, 4096);
    let mut cfg = config();
    cfg.cluster_points = ClusterPoints::IntervalStates;
    // Uniform refinement never clusters: no table needed.
    assert!(Agent::new(cfg, &env, arenas.lend(), CORRIDOR_SPLIT, 0, 1).is_ok());
    cfg.variant = Variant::Flexible;
    assert_eq!(
        Agent::new(cfg, &env, arenas.lend(), CORRIDOR_SPLIT, 0, 1).err(),
        Some(AgentError::StorageTooSmall("interval_states"))
    );
    let mut table = vec![StatePoint::EMPTY; 64];
    let mut storage = arenas.lend();
    storage.interval_states = &mut table;
    assert!(Agent::new(cfg, &env, storage, CORRIDOR_SPLIT, 0, 1).is_ok());
}

#[test]
fn evaluation_does_not_learn() {
    let mut env = Corridor::new();
    let mut arenas = uniform_arenas::<f32>(64, 512);
    let mut agent = Agent::new(config(), &env, arenas.lend(), &[&[0]], 0, 2).unwrap();
    let mut streams = Streams::new(2);
    for _ in 0..30 {
        agent.train_episode(&mut env, &mut streams.env).unwrap();
    }
    let before: Vec<f32> = agent.abstraction().q_values().to_vec();
    let eps = agent.epsilon();
    agent
        .evaluate(&mut env, &mut streams.eval_env, &mut streams.eval, 10)
        .unwrap();
    assert_eq!(agent.abstraction().q_values(), &before[..]);
    assert_eq!(agent.epsilon(), eps);
    assert_eq!(agent.episodes(), 30);
}

// ---------------------------------------------------------------- plus switches (issue 15)

#[test]
fn q_init_sets_every_initial_q_value_and_the_default_is_zero() {
    let env = Corridor::new();
    let mut arenas = uniform_arenas::<f32>(256, 4096);
    let agent = Agent::new(config(), &env, arenas.lend(), CORRIDOR_SPLIT, 1, 3).unwrap();
    assert!(agent.abstraction().q_values().iter().all(|&q| q == 0.0));
    let mut cfg = config();
    cfg.q_init = -7.5;
    let mut arenas = uniform_arenas::<f32>(256, 4096);
    let agent = Agent::new(cfg, &env, arenas.lend(), CORRIDOR_SPLIT, 1, 3).unwrap();
    let q = agent.abstraction().q_values();
    // 8 states, one label bisected once: at least 3 APT nodes each (and the copies the
    // initial splits left behind).
    assert!(q.len() >= 24);
    assert!(q.iter().all(|&v| v == -7.5));
    // Under Fix arithmetic too.
    let mut arenas = uniform_arenas::<Fix>(256, 4096);
    let agent = Agent::new(cfg, &env, arenas.lend(), CORRIDOR_SPLIT, 0, 3).unwrap();
    assert!(
        agent
            .abstraction()
            .q_values()
            .iter()
            .all(|&v| v == Fix::from_f64(-7.5))
    );
}

#[test]
fn q_init_is_carried_to_the_children_of_a_refinement() {
    let mut env = Corridor::new();
    let mut cfg = config();
    cfg.q_init = -3.0;
    cfg.alpha = 1e-9; // learning barely moves the values: the children inherit -3
    let mut arenas = uniform_arenas::<f32>(256, 4096);
    let mut agent = Agent::new(cfg, &env, arenas.lend(), CORRIDOR_SPLIT, 0, 5).unwrap();
    let mut streams = Streams::new(5);
    let before = agent.abstraction().num_states();
    agent.run(&mut env, &mut streams, 41, |_, _| {}).unwrap();
    assert!(agent.abstraction().num_states() > before);
    assert!(
        agent
            .abstraction()
            .q_values()
            .iter()
            .all(|&v| (v - -3.0).abs() < 1e-3)
    );
}

#[test]
fn alpha_at_is_constant_by_default_then_decays_to_its_floor() {
    let mut cfg = config();
    assert_eq!(cfg.alpha_at(0), cfg.alpha);
    assert_eq!(cfg.alpha_at(1_000_000), cfg.alpha);
    cfg.alpha_decay = 0.5;
    cfg.alpha_min = 0.01;
    assert_eq!(cfg.alpha_at(0), 0.1);
    assert!((cfg.alpha_at(1) - 0.05).abs() < 1e-15);
    assert!((cfg.alpha_at(3) - 0.0125).abs() < 1e-15);
    assert_eq!(cfg.alpha_at(4), 0.01);
    assert_eq!(cfg.alpha_at(u32::MAX), 0.01);
}

#[test]
fn a_decayed_alpha_stops_learning_after_the_first_episode() {
    let mut env = Corridor::new();
    let mut cfg = config();
    cfg.alpha = 0.5;
    cfg.alpha_decay = 1e-300; // episode 0 learns with 0.5, every later one with 0 (in f32)
    cfg.alpha_min = 0.0;
    let mut arenas = uniform_arenas::<f32>(256, 4096);
    let mut agent = Agent::new(cfg, &env, arenas.lend(), CORRIDOR_SPLIT, 0, 9).unwrap();
    let mut streams = Streams::new(9);
    agent.train_episode(&mut env, &mut streams.env).unwrap();
    let after_first: Vec<f32> = agent.abstraction().q_values().to_vec();
    assert!(after_first.iter().any(|&v| v != 0.0));
    for _ in 0..5 {
        agent.train_episode(&mut env, &mut streams.env).unwrap();
    }
    assert_eq!(agent.abstraction().q_values(), after_first.as_slice());
    // With the default (constant alpha) the same later episodes do change the values.
    let mut arenas = uniform_arenas::<f32>(256, 4096);
    cfg.alpha_decay = 1.0;
    let mut agent = Agent::new(cfg, &env, arenas.lend(), CORRIDOR_SPLIT, 0, 9).unwrap();
    let mut streams = Streams::new(9);
    agent.train_episode(&mut env, &mut streams.env).unwrap();
    let first: Vec<f32> = agent.abstraction().q_values().to_vec();
    assert_eq!(first, after_first);
    for _ in 0..5 {
        agent.train_episode(&mut env, &mut streams.env).unwrap();
    }
    assert_ne!(agent.abstraction().q_values(), first.as_slice());
}

/// A wall at x = 0: the one action moves left by d ∈ [−0.1, 0] from x = 0, so every step leaves
/// the state unchanged; −1 a step, horizon 60.
struct Wall {
    t: u32,
    obs: StateSpace,
    act: ActionSpace,
}

impl Env for Wall {
    fn id(&self) -> &'static str {
        "Wall-v0"
    }
    fn observation_space(&self) -> &StateSpace {
        &self.obs
    }
    fn action_space(&self) -> &ActionSpace {
        &self.act
    }
    fn reset(&mut self, _rng: &mut Pcg32) -> Obs {
        self.t = 0;
        obs_from(&[0.0])
    }
    fn reset_from(&mut self, _s: &[f64], rng: &mut Pcg32) -> Result<Obs, StartError> {
        Ok(self.reset(rng))
    }
    fn step(&mut self, _a: &Action, _rng: &mut Pcg32) -> Step {
        self.t += 1;
        Step {
            obs: obs_from(&[0.0]),
            reward: -1.0,
            terminated: false,
            truncated: self.t >= 60,
            info: Info { success: false },
        }
    }
}

/// Q of the one action at x = 0 after one training episode of [`Wall`] with α = 1, γ = 0.95;
/// the time limit bootstraps unless `timeout_terminal`.
fn wall_q_with(stuck: StuckTarget, timeout_terminal: bool) -> f32 {
    let mut env = Wall {
        t: 0,
        obs: StateSpace::new(&[Var::continuous(0.0, 1.0)]).unwrap(),
        act: ActionSpace::new(&[ActionSpec::new(&[Param::real(-0.1, 0.0)]).unwrap()]).unwrap(),
    };
    let mut cfg = config();
    cfg.alpha = 1.0;
    cfg.gamma = 0.95;
    cfg.lambda = 0.0;
    cfg.stuck_target = stuck;
    cfg.timeout_terminal = timeout_terminal;
    let mut arenas = uniform_arenas::<f32>(256, 4096);
    let mut agent = Agent::new(cfg, &env, arenas.lend(), CORRIDOR_SPLIT, 0, 1).unwrap();
    let mut streams = Streams::new(1);
    let ep = agent.train_episode(&mut env, &mut streams.env).unwrap();
    // Every step is its own abstract decision: the macro-action stops on the unchanged state.
    assert_eq!((ep.steps, ep.decisions), (60, 60));
    let abs = agent.abstraction();
    let leaf = abs.state_of(&[0.0]);
    let a = abs.actions(leaf).next().unwrap();
    abs.q(a)
}

/// [`wall_q_with`] with the time limit bootstrapping.
fn wall_q(stuck: StuckTarget) -> f32 {
    wall_q_with(stuck, false)
}

#[test]
fn a_terminal_time_limit_cuts_the_last_bootstrap() {
    // α = 1: Q is the last target. With the time limit terminal (the reference's rule, the
    // default), the 60th step's target is its reward alone; bootstrapped there, it is
    // −20·(1 − 0.95^60) (the next test).
    assert!(AgentConfig::new(0.1, 0.9, 0.0, 0.9).timeout_terminal);
    assert_eq!(wall_q_with(StuckTarget::Bootstrap, true), -1.0);
}

#[test]
fn stuck_target_repeat_values_a_stuck_step_as_repeated_for_ever() {
    // Repeat: every target is −1 + 0.95·(−1/0.05) = −20, whatever Q is.
    assert!((wall_q(StuckTarget::Repeat) - -20.0).abs() < 1e-4);
    // Bootstrap (the default): Q_n = −1 + 0.95·Q_{n−1} from 0 over 60 updates (the time limit
    // bootstraps here), −20·(1 − 0.95^60) ≈ −19.08.
    assert_eq!(
        AgentConfig::new(0.1, 0.9, 0.0, 0.9).stuck_target,
        StuckTarget::Bootstrap
    );
    let q = f64::from(wall_q(StuckTarget::Bootstrap));
    let expected = -20.0 * (1.0 - libm::pow(0.95, 60.0));
    assert!((q - expected).abs() < 1e-3, "{q} vs {expected}");
}

/// A pin at x = 0: label 0 (`push`, d ∈ [−0.1, 0]) leaves the state unchanged; label 1 (`jump`,
/// an integer parameter in [0, 3]) reaches the goal (+10, done). −1 a push; horizon 60.
struct Pin {
    t: u32,
    obs: StateSpace,
    act: ActionSpace,
    labels: Vec<u8>,
}

impl Pin {
    fn new() -> Self {
        Pin {
            t: 0,
            obs: StateSpace::new(&[Var::continuous(0.0, 1.0)]).unwrap(),
            act: ActionSpace::new(&[
                ActionSpec::new(&[Param::real(-0.1, 0.0)]).unwrap(),
                ActionSpec::new(&[Param::integer(0.0, 3.0)]).unwrap(),
            ])
            .unwrap(),
            labels: Vec::new(),
        }
    }
}

impl Env for Pin {
    fn id(&self) -> &'static str {
        "Pin-v0"
    }
    fn observation_space(&self) -> &StateSpace {
        &self.obs
    }
    fn action_space(&self) -> &ActionSpace {
        &self.act
    }
    fn reset(&mut self, _rng: &mut Pcg32) -> Obs {
        self.t = 0;
        obs_from(&[0.0])
    }
    fn reset_from(&mut self, _s: &[f64], rng: &mut Pcg32) -> Result<Obs, StartError> {
        Ok(self.reset(rng))
    }
    fn step(&mut self, a: &Action, _rng: &mut Pcg32) -> Step {
        self.t += 1;
        self.labels.push(a.label);
        let goal = a.label == 1;
        Step {
            obs: obs_from(&[if goal { 1.0 } else { 0.0 }]),
            reward: if goal { 10.0 } else { -1.0 },
            terminated: goal,
            truncated: self.t >= 60,
            info: Info { success: goal },
        }
    }
}

/// Greedy episodes of [`Pin`] with the leaf at x = 0 preferring `push` (its Q 0, `jump`'s −5):
/// (successes, steps, every label played) over `episodes` episodes.
fn pin_greedy(stuck_escape: bool, eval_epsilon: f64, episodes: u32) -> (u32, u32, Vec<u8>) {
    let mut env = Pin::new();
    let mut cfg = config();
    cfg.stuck_escape = stuck_escape;
    cfg.eval_epsilon = eval_epsilon;
    let mut arenas = uniform_arenas::<f32>(256, 4096);
    let mut agent = Agent::new(cfg, &env, arenas.lend(), CORRIDOR_SPLIT, 0, 3).unwrap();
    let leaf = agent.abs.state_of(&[0.0]);
    assert!(demote(&mut agent, leaf, 1) > 0);
    let (successes, steps) = greedy_tally(&mut agent, &mut env, episodes);
    (successes, steps, env.labels)
}

/// Sets Q of every abstract action of `label` in `leaf` to −5, below the others' 0, so that
/// the greedy choice avoids them; returns how many there are.
fn demote(agent: &mut Agent<'_, f32>, leaf: NodeId, label: u8) -> usize {
    let low: Vec<ActionId> = agent
        .abs
        .actions(leaf)
        .filter(|&a| agent.abs.apts().param_box(a).unwrap().label == label)
        .collect();
    for a in &low {
        agent.abs.q_values_mut()[a.index()] = -5.0;
    }
    low.len()
}

/// `episodes` greedy episodes on the evaluation streams of seed 3: (successes, steps).
fn greedy_tally<E: Env>(agent: &mut Agent<'_, f32>, env: &mut E, episodes: u32) -> (u32, u32) {
    let mut streams = Streams::new(3);
    let (mut successes, mut steps) = (0, 0);
    for _ in 0..episodes {
        let ep = agent
            .greedy_episode(env, &mut streams.eval_env, &mut streams.eval)
            .unwrap();
        successes += u32::from(ep.success);
        steps += ep.steps;
    }
    (successes, steps)
}

#[test]
fn stuck_escape_takes_a_random_primitive_action_after_a_stuck_step() {
    // The reference's greedy policy pushes into the pin until the horizon.
    assert!(!AgentConfig::new(0.1, 0.9, 0.0, 0.9).stuck_escape);
    let (successes, steps, labels) = pin_greedy(false, 0.0, 20);
    assert_eq!((successes, steps), (0, 20 * 60));
    assert!(labels.iter().all(|&l| l == 0));
    // With the escape every decision after a stuck push is a uniform label: each episode
    // starts with the greedy push and ends at the first escape that jumps.
    let (successes, steps, labels) = pin_greedy(true, 0.0, 200);
    assert_eq!(successes, 200);
    let mut pos = 0;
    let mut lengths = Vec::new();
    for _ in 0..200 {
        let n = labels[pos..].iter().position(|&l| l == 1).unwrap() + 1;
        assert_eq!(labels[pos], 0, "the first decision is the greedy push");
        lengths.push(n);
        pos += n;
    }
    assert_eq!(pos, labels.len());
    assert_eq!(steps as usize, labels.len());
    // Escapes until the first jump: geometric with p = 1/2, mean 2 (plus the greedy push).
    let mean = lengths.iter().sum::<usize>() as f64 / 200.0;
    assert!((2.6..3.4).contains(&mean), "mean episode length {mean}");
}

#[test]
fn eval_epsilon_takes_random_actions_at_that_rate_and_zero_is_greedy() {
    let (successes, steps, _) = pin_greedy(false, 0.0, 5);
    assert_eq!((successes, steps), (0, 5 * 60));
    // ε = 1: every decision is a uniform label, so the first one jumps half the time.
    let (_, _, labels) = pin_greedy(false, 1.0, 400);
    let mut firsts = 0;
    let mut episodes = 0;
    let mut first = true;
    for &l in &labels {
        if first {
            episodes += 1;
            firsts += u32::from(l == 1);
        }
        first = l == 1;
    }
    assert_eq!(episodes, 400);
    assert!((160..240).contains(&firsts), "{firsts} first jumps of 400");
    // ε = 0.1 without the escape: a pushing episode jumps at rate 0.1 · 1/2 a step, so it
    // succeeds within the 60 steps with probability 1 − 0.95^60 ≈ 0.954, in about
    // (1 − 0.95^60)/0.05 ≈ 19.1 steps on average.
    let (successes, steps, _) = pin_greedy(false, 0.1, 400);
    assert!((360..=397).contains(&successes), "{successes} of 400");
    let mean = f64::from(steps) / 400.0;
    assert!((16.0..22.5).contains(&mean), "mean episode length {mean}");
}

/// A shuttle between x = 0.1 and x = 0.3 (two abstract states of [`CORRIDOR_SPLIT`]): `toggle`
/// moves to the other point, `jump` succeeds and ends the episode; −1 a step, horizon 60. A
/// greedy policy that prefers `toggle` in both states loops without ever being stuck.
struct Shuttle {
    x: f64,
    t: u32,
    obs: StateSpace,
    act: ActionSpace,
    labels: Vec<u8>,
}

impl Env for Shuttle {
    fn id(&self) -> &'static str {
        "Shuttle-v0"
    }
    fn observation_space(&self) -> &StateSpace {
        &self.obs
    }
    fn action_space(&self) -> &ActionSpace {
        &self.act
    }
    fn reset(&mut self, _rng: &mut Pcg32) -> Obs {
        self.t = 0;
        self.x = 0.1;
        obs_from(&[self.x])
    }
    fn reset_from(&mut self, _s: &[f64], rng: &mut Pcg32) -> Result<Obs, StartError> {
        Ok(self.reset(rng))
    }
    fn step(&mut self, a: &Action, _rng: &mut Pcg32) -> Step {
        self.t += 1;
        self.labels.push(a.label);
        let goal = a.label == 1;
        if !goal {
            self.x = if self.x < 0.2 { 0.3 } else { 0.1 };
        }
        Step {
            obs: obs_from(&[self.x]),
            reward: if goal { 10.0 } else { -1.0 },
            terminated: goal,
            truncated: self.t >= 60,
            info: Info { success: goal },
        }
    }
}

/// Greedy episodes of [`Shuttle`] with both states preferring `toggle` (`jump`'s Q −5):
/// (successes, steps, every label played).
fn shuttle_greedy(stuck_escape: bool, loop_escape: u8, episodes: u32) -> (u32, u32, Vec<u8>) {
    let mut env = Shuttle {
        x: 0.1,
        t: 0,
        obs: StateSpace::new(&[Var::continuous(0.0, 1.0)]).unwrap(),
        act: ActionSpace::new(&[
            ActionSpec::new(&[Param::real(0.0, 1.0)]).unwrap(),
            ActionSpec::new(&[Param::real(0.0, 1.0)]).unwrap(),
        ])
        .unwrap(),
        labels: Vec::new(),
    };
    let mut cfg = config();
    cfg.stuck_escape = stuck_escape;
    cfg.loop_escape = loop_escape;
    let mut arenas = uniform_arenas::<f32>(256, 4096);
    let mut agent = Agent::new(cfg, &env, arenas.lend(), CORRIDOR_SPLIT, 0, 3).unwrap();
    let (a, b) = (agent.abs.state_of(&[0.1]), agent.abs.state_of(&[0.3]));
    assert_ne!(a, b);
    for leaf in [a, b] {
        assert!(demote(&mut agent, leaf, 1) > 0);
    }
    let (successes, steps) = greedy_tally(&mut agent, &mut env, episodes);
    (successes, steps, env.labels)
}

#[test]
fn loop_escape_breaks_a_loop_that_the_stuck_escape_does_not_see() {
    assert_eq!(AgentConfig::new(0.1, 0.9, 0.0, 0.9).loop_escape, 0);
    // Off, and with the stuck escape alone (no step is stuck): toggles to the horizon.
    for stuck in [false, true] {
        let (successes, steps, labels) = shuttle_greedy(stuck, 0, 10);
        assert_eq!((successes, steps), (0, 10 * 60));
        assert!(labels.iter().all(|&l| l == 0));
    }
    // A window of 1 sees only a decision repeated in the same state, which a toggle never is.
    assert_eq!(shuttle_greedy(false, 1, 10).0, 0);
    // A window of 2: decisions in A, B, then A again is a loop: one random action (a jump half
    // the time), and the window starts afresh. Episodes are cycles of two greedy toggles and a
    // random action until the first jump: 3 × 2 = 6 steps on average.
    let (successes, steps, labels) = shuttle_greedy(false, 2, 200);
    assert_eq!(successes, 200);
    let mut pos = 0;
    for _ in 0..200 {
        let n = labels[pos..].iter().position(|&l| l == 1).unwrap() + 1;
        assert_eq!(n % 3, 0, "a jump only as every third decision");
        pos += n;
    }
    assert_eq!(pos, labels.len());
    let mean = f64::from(steps) / 200.0;
    assert!((5.0..7.0).contains(&mean), "mean episode length {mean}");
    // The window is capped at MAX_LOOP_ESCAPE.
    assert_eq!(
        shuttle_greedy(false, 200, 50),
        shuttle_greedy(false, MAX_LOOP_ESCAPE, 50)
    );
}

#[test]
fn the_greedy_switches_leave_training_unchanged() {
    let run = |escape: bool, eps: f64| {
        let mut env = Corridor::new();
        let mut cfg = config();
        cfg.stuck_escape = escape;
        cfg.eval_epsilon = eps;
        cfg.loop_escape = if escape { 8 } else { 0 };
        cfg.greedy_tried = escape;
        let mut arenas = uniform_arenas::<f32>(256, 4096);
        let mut agent = Agent::new(cfg, &env, arenas.lend(), CORRIDOR_SPLIT, 0, 5).unwrap();
        let mut streams = Streams::new(5);
        let mut out = Vec::new();
        for _ in 0..30 {
            let ep = agent.train_episode(&mut env, &mut streams.env).unwrap();
            out.push((ep.ret.to_bits(), ep.steps));
        }
        (out, agent.abstraction().q_values().to_vec())
    };
    let reference = run(false, 0.0);
    assert_eq!(run(true, 0.3), reference);
}

#[test]
fn uniform_action_covers_the_labels_and_bounds() {
    let space = Pin::new().act;
    let mut rng = Pcg32::new(11, 2);
    let mut counts = [0u32; 2];
    let mut ints = [0u32; 4];
    for _ in 0..4000 {
        let a = uniform_action(&space, &mut rng);
        counts[usize::from(a.label)] += 1;
        let p = a.params[0];
        if a.label == 0 {
            assert!((-0.1..0.0).contains(&p), "{p}");
        } else {
            assert_eq!(p, libm::floor(p), "integer parameter {p}");
            ints[p as usize] += 1;
        }
        assert!(a.params[1..].iter().all(|&x| x == 0.0));
    }
    assert!(
        counts.iter().all(|&c| (1800..2200).contains(&c)),
        "{counts:?}"
    );
    assert!(ints.iter().all(|&c| (400..600).contains(&c)), "{ints:?}");
}

/// One state, one parameterless action, one step: the reward is drawn at the start, uniform
/// in [1, 3).
struct Bandit {
    r: f64,
    obs: StateSpace,
    act: ActionSpace,
}

impl Bandit {
    fn new() -> Self {
        Bandit {
            r: 0.0,
            obs: StateSpace::new(&[Var::continuous(0.0, 1.0)]).unwrap(),
            act: ActionSpace::new(&[ActionSpec::new(&[]).unwrap()]).unwrap(),
        }
    }
}

impl Env for Bandit {
    fn id(&self) -> &'static str {
        "Bandit-v0"
    }
    fn observation_space(&self) -> &StateSpace {
        &self.obs
    }
    fn action_space(&self) -> &ActionSpace {
        &self.act
    }
    fn reset(&mut self, rng: &mut Pcg32) -> Obs {
        self.r = rng.uniform(1.0, 3.0);
        obs_from(&[0.5])
    }
    fn reset_from(&mut self, _s: &[f64], rng: &mut Pcg32) -> Result<Obs, StartError> {
        Ok(self.reset(rng))
    }
    fn step(&mut self, _a: &Action, _rng: &mut Pcg32) -> Step {
        Step {
            obs: obs_from(&[0.5]),
            reward: self.r,
            terminated: true,
            truncated: false,
            info: Info { success: false },
        }
    }
}

/// 40 training episodes of [`Bandit`] with α = 0.01: the returns, the one pair's Q value and
/// the agent's update counts.
fn bandit_run(alpha_visits: bool) -> (Vec<f64>, f32, Vec<u32>) {
    let mut env = Bandit::new();
    let mut cfg = config();
    cfg.alpha = 0.01;
    cfg.lambda = 0.0;
    cfg.n_refine = 1_000;
    cfg.eval_every = 1_000;
    cfg.alpha_visits = alpha_visits;
    let mut arenas = uniform_arenas::<f32>(16, 64);
    if alpha_visits {
        // Stale counts in the arena: a new agent starts them at 0.
        arenas.visits = vec![7; arenas.q.len()];
    }
    let mut agent = Agent::new(cfg, &env, arenas.lend(), &[], 0, 3).unwrap();
    let mut streams = Streams::new(3);
    let rets = (0..40)
        .map(|_| agent.train_episode(&mut env, &mut streams.env).unwrap().ret)
        .collect();
    let abs = agent.abstraction();
    let mut actions = abs.actions(abs.state_of(&[0.5]));
    let a = actions.next().unwrap();
    assert!(actions.next().is_none());
    (rets, abs.q(a), agent.visits().to_vec())
}

#[test]
fn alpha_visits_averages_the_first_targets_of_a_pair() {
    let (rets, q, visits) = bandit_run(true);
    let mean = rets.iter().sum::<f64>() / rets.len() as f64;
    // Steps 1, 1/2, …, 1/40 (all above α = 0.01): Q is the mean of the 40 rewards.
    assert!((f64::from(q) - mean).abs() < 1e-5, "Q {q}, mean {mean}");
    assert_eq!(visits.iter().sum::<u32>(), 40);
    assert!(visits.contains(&40));
    // The constant step of the reference has moved Q only part of the way from 0.
    let (rets_const, q_const, visits_const) = bandit_run(false);
    assert_eq!(rets_const, rets);
    assert!(visits_const.is_empty());
    assert!(mean - f64::from(q_const) > 1.0, "Q {q_const}, mean {mean}");
}

#[test]
fn alpha_visits_falls_to_alpha_and_needs_its_storage() {
    // With α = 0.25 the steps are 1, 1/2, 1/3, 1/4, then 1/4 for ever: after the 4th update
    // Q is the 4-reward mean, and later ones follow the constant-step rule.
    let mut env = Bandit::new();
    let mut cfg = config();
    cfg.alpha = 0.25;
    cfg.lambda = 0.0;
    cfg.n_refine = 1_000;
    cfg.eval_every = 1_000;
    cfg.alpha_visits = true;
    let mut arenas = uniform_arenas::<f32>(16, 64);
    arenas.visits = vec![0; arenas.q.len()];
    let mut agent = Agent::new(cfg, &env, arenas.lend(), &[], 0, 8).unwrap();
    let mut streams = Streams::new(8);
    let mut expect = 0.0f64;
    for n in 1..=10u32 {
        let r = agent.train_episode(&mut env, &mut streams.env).unwrap().ret;
        let step = (1.0 / f64::from(n)).max(0.25);
        expect += step * (r - expect);
    }
    let abs = agent.abstraction();
    let a = abs.actions(abs.state_of(&[0.5])).next().unwrap();
    assert!((f64::from(abs.q(a)) - expect).abs() < 1e-5);
    // The sizes: one count per APT slot with the switch, none without.
    let cap = Capacity {
        actions: 700,
        ..Capacity::DEFAULT
    };
    assert_eq!(StorageSizes::new(&cfg, &cap).visits, 700);
    assert_eq!(StorageSizes::new(&config(), &cap).visits, 0);
    // Without the counts: an error naming them.
    let mut arenas = uniform_arenas::<f32>(16, 64);
    assert_eq!(
        Agent::new(cfg, &env, arenas.lend(), &[], 0, 8).err(),
        Some(AgentError::StorageTooSmall("visits"))
    );
}

/// [`Bandit`] with one real parameter: its action space bisected 3 times gives 8 abstract
/// actions of one label in the one state.
fn spread_run(explore_visits: bool, episodes: u32) -> Vec<u32> {
    let mut env = Bandit::new();
    env.act = ActionSpace::new(&[ActionSpec::new(&[Param::real(0.0, 1.0)]).unwrap()]).unwrap();
    let mut cfg = config();
    cfg.epsilon_start = 1.0;
    cfg.epsilon_decay = 1.0;
    cfg.lambda = 0.0;
    cfg.n_refine = 1_000;
    cfg.eval_every = 1_000;
    // Count the updates in both runs (alpha_visits), so only the exploration differs.
    cfg.alpha_visits = true;
    cfg.explore_visits = explore_visits;
    let mut arenas = uniform_arenas::<f32>(16, 64);
    arenas.visits = vec![0; arenas.q.len()];
    let mut agent = Agent::new(cfg, &env, arenas.lend(), &[], 3, 4).unwrap();
    let mut streams = Streams::new(4);
    for _ in 0..episodes {
        agent.train_episode(&mut env, &mut streams.env).unwrap();
    }
    let abs = agent.abstraction();
    let leaf = abs.state_of(&[0.5]);
    abs.actions(leaf)
        .map(|a| agent.visits()[a.index()])
        .collect()
}

#[test]
fn explore_visits_tries_every_action_before_any_twice() {
    // ε = 1: every decision explores. Least-visited: after 8 episodes each of the 8 actions
    // once, after 20 each 2 or 3 times.
    assert_eq!(spread_run(true, 8), vec![1; 8]);
    let spread = spread_run(true, 20);
    assert_eq!(spread.iter().sum::<u32>(), 20);
    assert!(spread.iter().all(|&n| n == 2 || n == 3), "{spread:?}");
    // Uniform exploration (the default) on the same seed leaves some action untried after 8.
    let uniform = spread_run(false, 8);
    assert_eq!((uniform.len(), uniform.iter().sum::<u32>()), (8, 8));
    assert!(uniform.contains(&0), "{uniform:?}");
    // The counts need their storage with explore_visits alone too.
    let mut cfg = config();
    cfg.explore_visits = true;
    assert!(cfg.counts_visits());
    let mut arenas = uniform_arenas::<f32>(16, 64);
    assert_eq!(
        Agent::new(cfg, &Bandit::new(), arenas.lend(), &[], 0, 4).err(),
        Some(AgentError::StorageTooSmall("visits"))
    );
}

/// Two decisions: from x = 0.25 one step to x = 0.75 (reward −1), from there one step that
/// ends the episode (reward 5). With one bisection of x each decision has its own abstract
/// state, with one parameterless action.
struct TwoStep {
    x: f64,
    obs: StateSpace,
    act: ActionSpace,
}

impl TwoStep {
    fn new() -> Self {
        TwoStep {
            x: 0.25,
            obs: StateSpace::new(&[Var::continuous(0.0, 1.0)]).unwrap(),
            act: ActionSpace::new(&[ActionSpec::new(&[]).unwrap()]).unwrap(),
        }
    }
}

impl Env for TwoStep {
    fn id(&self) -> &'static str {
        "TwoStep-v0"
    }
    fn observation_space(&self) -> &StateSpace {
        &self.obs
    }
    fn action_space(&self) -> &ActionSpace {
        &self.act
    }
    fn reset(&mut self, _rng: &mut Pcg32) -> Obs {
        self.x = 0.25;
        obs_from(&[self.x])
    }
    fn reset_from(&mut self, _s: &[f64], rng: &mut Pcg32) -> Result<Obs, StartError> {
        Ok(self.reset(rng))
    }
    fn step(&mut self, _a: &Action, _rng: &mut Pcg32) -> Step {
        let first = self.x < 0.5;
        self.x = 0.75;
        Step {
            obs: obs_from(&[self.x]),
            reward: if first { -1.0 } else { 5.0 },
            terminated: !first,
            truncated: false,
            info: Info { success: !first },
        }
    }
}

/// Three training episodes of [`TwoStep`] under `alpha_visits` with `bootstrap_bonus`
/// (never fading): the first and second pair's Q values, and the counts.
fn two_step_run(bonus: f64) -> (f64, f64, Vec<u32>) {
    two_step_run_fading(bonus, [u32::MAX, u32::MAX])
}

/// [`two_step_run`] with `bootstrap_bonus_fade = fade`.
fn two_step_run_fading(bonus: f64, fade: [u32; 2]) -> (f64, f64, Vec<u32>) {
    let mut env = TwoStep::new();
    let mut cfg = config();
    cfg.lambda = 0.0;
    cfg.n_refine = 1_000;
    cfg.eval_every = 1_000;
    cfg.alpha_visits = true;
    cfg.bootstrap_bonus = bonus;
    cfg.bootstrap_bonus_fade = fade;
    let mut arenas = uniform_arenas::<f32>(16, 64);
    arenas.visits = vec![0; arenas.q.len()];
    let mut agent = Agent::new(cfg, &env, arenas.lend(), &[&[0]], 0, 5).unwrap();
    let mut streams = Streams::new(5);
    for _ in 0..3 {
        agent.train_episode(&mut env, &mut streams.env).unwrap();
    }
    let abs = agent.abstraction();
    let q_of = |x: f32| {
        let mut it = abs.actions(abs.state_of(&[x]));
        let a = it.next().unwrap();
        assert!(it.next().is_none());
        f64::from(abs.q(a))
    };
    (q_of(0.25), q_of(0.75), agent.visits().to_vec())
}

#[test]
fn bootstrap_bonus_reads_a_tried_successor_optimistically() {
    let gamma = config().gamma;
    for bonus in [0.0, 2.0] {
        let (q1, q2, visits) = two_step_run(bonus);
        // Episode 1: the successor is untried (its Q alone, 0): Q1 = −1. Episodes 2 and 3:
        // it has 1 and 2 updates, Q2 = 5, so the targets are −1 + γ·(5 + bonus/√n).
        let mut expect = -1.0;
        for (k, n) in [(2.0, 1.0f64), (3.0, 2.0)] {
            let target = -1.0 + gamma * (5.0 + bonus / n.sqrt());
            expect += (target - expect) / k;
        }
        assert!(
            (q1 - expect).abs() < 1e-5,
            "bonus {bonus}: Q1 {q1}, expected {expect}"
        );
        // The terminal pair has no bootstrap: its value is its reward, bonus or not.
        assert!((q2 - 5.0).abs() < 1e-6, "bonus {bonus}: Q2 {q2}");
        assert_eq!(visits.iter().sum::<u32>(), 6);
    }
    // The bonus moves the first pair's value by γ·2·(1/2)·(2/3) (episode 2's target, then
    // weighted 2/3 by episode 3's step) plus γ·(2/√2)/3 (episode 3's).
    let (plain, _, _) = two_step_run(0.0);
    let (bonused, _, _) = two_step_run(2.0);
    let lift = gamma * (2.0 / 3.0 + 2.0 / 2f64.sqrt() / 3.0);
    assert!(
        ((bonused - plain) - lift).abs() < 1e-5,
        "{bonused} − {plain} vs {lift}"
    );
}

#[test]
fn bootstrap_bonus_at_is_whole_then_fades_linearly_to_zero() {
    let mut cfg = config();
    cfg.bootstrap_bonus = 6.0;
    // The default never fades.
    assert_eq!(cfg.bootstrap_bonus_fade, [u32::MAX, u32::MAX]);
    for e in [0, 1, 5_000, u32::MAX - 1, u32::MAX] {
        assert_eq!(cfg.bootstrap_bonus_at(e), 6.0, "episode {e}");
    }
    cfg.bootstrap_bonus_fade = [100, 400];
    assert_eq!(cfg.bootstrap_bonus_at(0), 6.0);
    assert_eq!(cfg.bootstrap_bonus_at(100), 6.0);
    assert_eq!(cfg.bootstrap_bonus_at(101), 6.0 * (299.0 / 300.0));
    assert_eq!(cfg.bootstrap_bonus_at(250), 3.0);
    assert_eq!(cfg.bootstrap_bonus_at(399), 6.0 * (1.0 / 300.0));
    assert_eq!(cfg.bootstrap_bonus_at(400), 0.0);
    assert_eq!(cfg.bootstrap_bonus_at(u32::MAX), 0.0);
    // A fade that starts and ends at once is a step; one that ends before it starts (the host
    // refuses it) steps at its start and never panics.
    cfg.bootstrap_bonus_fade = [7, 7];
    assert_eq!(cfg.bootstrap_bonus_at(7), 6.0);
    assert_eq!(cfg.bootstrap_bonus_at(8), 0.0);
    cfg.bootstrap_bonus_fade = [9, 3];
    assert_eq!(cfg.bootstrap_bonus_at(9), 6.0);
    assert_eq!(cfg.bootstrap_bonus_at(10), 0.0);
}

#[test]
fn a_fading_bootstrap_bonus_bonuses_each_episode_by_its_share() {
    let gamma = config().gamma;
    let bonus = 2.0;
    // Fade over episodes [0, 2]: episode 0 the whole bonus (its successor is untried anyway),
    // episode 1 half of it, episode 2 none.
    let (q1, q2, _) = two_step_run_fading(bonus, [0, 2]);
    let mut expect = -1.0;
    for (k, n, share) in [(2.0, 1.0f64, 0.5), (3.0, 2.0, 0.0)] {
        let target = -1.0 + gamma * (5.0 + share * bonus / n.sqrt());
        expect += (target - expect) / k;
    }
    assert!((q1 - expect).abs() < 1e-5, "Q1 {q1}, expected {expect}");
    assert!((q2 - 5.0).abs() < 1e-6, "Q2 {q2}");
    // It lies strictly between no bonus and the bonus that never fades.
    let (plain, _, _) = two_step_run(0.0);
    let (whole, _, _) = two_step_run(bonus);
    assert!(plain < q1 && q1 < whole, "{plain} < {q1} < {whole}");
    // A fade that starts after the run is the bonus that never fades, bit for bit.
    assert_eq!(two_step_run_fading(bonus, [3, 10]).0, whole);
}

#[test]
fn bootstrap_bonus_takes_the_best_bonused_action_and_needs_the_counts() {
    // One state, 8 actions of one label (3 bisections of one parameter).
    let mut env = Bandit::new();
    env.act = ActionSpace::new(&[ActionSpec::new(&[Param::real(0.0, 1.0)]).unwrap()]).unwrap();
    let mut cfg = config();
    cfg.bootstrap_bonus = 3.0;
    let mut arenas = uniform_arenas::<f32>(16, 64);
    arenas.visits = vec![0; arenas.q.len()];
    let mut agent = Agent::new(cfg, &env, arenas.lend(), &[], 3, 4).unwrap();
    let leaf = agent.abs.state_of(&[0.5]);
    let acts: Vec<ActionId> = agent.abs.actions(leaf).collect();
    assert_eq!(acts.len(), 8);
    // Q −2 for all; one untried pair at −0.5, one pair at −1 with 9 updates (−1 + 3/3 = 0),
    // one at −2 with 1 update (−2 + 3 = 1): the last wins although its Q is the lowest.
    for &a in &acts {
        agent.abs.q_values_mut()[a.index()] = -2.0;
        agent.visits[a.index()] = 4;
    }
    agent.abs.q_values_mut()[acts[1].index()] = -0.5;
    agent.visits[acts[1].index()] = 0;
    agent.abs.q_values_mut()[acts[2].index()] = -1.0;
    agent.visits[acts[2].index()] = 9;
    agent.visits[acts[5].index()] = 1;
    let v = optimistic_max(&agent.abs, agent.visits, leaf, 3.0);
    assert!((v - 1.0).abs() < 1e-6, "{v}");
    // Without the bonus: the plain max Q, the untried pair's −0.5.
    assert_eq!(optimistic_max(&agent.abs, agent.visits, leaf, 0.0), -0.5);
    assert_eq!(agent.abs.max_q(leaf), -0.5);
    // With pair 5 at 16 updates, −2 + 3/4 = −1.25 and −2 + 3/2 = −0.5 elsewhere: the best is
    // the tie at −0.5 (pair 1 untried, the pairs at 4 updates), and pair 2's 0 beats it.
    agent.visits[acts[5].index()] = 16;
    let v = optimistic_max(&agent.abs, agent.visits, leaf, 3.0);
    assert!(v.abs() < 1e-6, "{v}");
    // The counts are needed: sizes follow the switch, and an agent without them is refused.
    let cap = Capacity {
        actions: 700,
        ..Capacity::DEFAULT
    };
    assert_eq!(StorageSizes::new(&cfg, &cap).visits, 700);
    let mut bare = uniform_arenas::<f32>(16, 64);
    assert_eq!(
        Agent::new(cfg, &env, bare.lend(), &[], 3, 4).err(),
        Some(AgentError::StorageTooSmall("visits"))
    );
}

/// 12 training episodes of [`Bandit`] with α = 0.25 and `greedy_average = tau`: after each,
/// the one pair's Q and its average, as the agent reports them.
fn averaged_bandit(tau: f64) -> Vec<(f32, f32)> {
    let mut env = Bandit::new();
    let mut cfg = config();
    cfg.alpha = 0.25;
    cfg.lambda = 0.0;
    cfg.n_refine = 1_000;
    cfg.eval_every = 1_000;
    cfg.greedy_average = tau;
    let mut arenas = arenas_for::<f32>(&cfg, 16, 64);
    // Stale values in the arena: a new agent starts every average at its Q.
    arenas.q_average.fill(7.0);
    let mut agent = Agent::new(cfg, &env, arenas.lend(), &[], 0, 4).unwrap();
    let a = {
        let abs = agent.abstraction();
        abs.actions(abs.state_of(&[0.5])).next().unwrap()
    };
    let mut streams = Streams::new(4);
    (0..12)
        .map(|_| {
            agent.train_episode(&mut env, &mut streams.env).unwrap();
            let q = agent.abstraction().q(a);
            let avg = agent.greedy_values()[a.index()];
            (q, avg)
        })
        .collect()
}

#[test]
fn greedy_average_moves_by_its_share_towards_q_after_each_training_episode() {
    let tau = 0.2f32;
    let run = averaged_bandit(f64::from(tau));
    // Q̄ starts at Q = 0 and follows Q̄ ← Q̄ + τ (Q − Q̄) after every episode, in the agent's f32.
    let mut expect = 0.0f32;
    for &(q, avg) in &run {
        expect += tau * (q - expect);
        assert_eq!(avg, expect, "{run:?}");
    }
    // It lags: Q has reached the rewards (1..3) while the average is still on its way up.
    let (q, avg) = run[run.len() - 1];
    assert!(q > 1.0 && avg < q - 0.1, "Q {q}, average {avg}");
    // Off: the greedy values are Q itself, and the training is the same.
    let off = averaged_bandit(0.0);
    assert!(off.iter().zip(&run).all(|(o, r)| o.0 == r.0 && o.1 == o.0));
    // τ = 1: the average is Q after every episode.
    assert!(averaged_bandit(1.0).iter().all(|&(q, avg)| q == avg));
}

#[test]
fn greedy_average_needs_its_storage_and_is_empty_when_off() {
    let env = Bandit::new();
    let mut cfg = config();
    cfg.greedy_average = 0.05;
    let cap = Capacity {
        actions: 700,
        ..Capacity::DEFAULT
    };
    assert_eq!(StorageSizes::new(&cfg, &cap).q_average, 700);
    assert_eq!(StorageSizes::new(&config(), &cap).q_average, 0);
    let mut arenas = uniform_arenas::<f32>(16, 64);
    assert_eq!(
        Agent::new(cfg, &env, arenas.lend(), &[], 0, 8).err(),
        Some(AgentError::StorageTooSmall("q_average"))
    );
    let mut arenas = uniform_arenas::<f32>(16, 64);
    let agent = Agent::new(config(), &env, arenas.lend(), &[], 0, 8).unwrap();
    assert!(agent.q_average().is_empty());
    assert_eq!(agent.greedy_values(), agent.abstraction().q_values());
}

/// One state, two parameterless actions, one step: label 0 succeeds (reward 1), label 1 does
/// not (reward 0).
struct Choice {
    obs: StateSpace,
    act: ActionSpace,
}

impl Choice {
    fn new() -> Self {
        Choice {
            obs: StateSpace::new(&[Var::continuous(0.0, 1.0)]).unwrap(),
            act: ActionSpace::new(&[ActionSpec::new(&[]).unwrap(), ActionSpec::new(&[]).unwrap()])
                .unwrap(),
        }
    }
}

impl Env for Choice {
    fn id(&self) -> &'static str {
        "Choice-v0"
    }
    fn observation_space(&self) -> &StateSpace {
        &self.obs
    }
    fn action_space(&self) -> &ActionSpace {
        &self.act
    }
    fn reset(&mut self, _rng: &mut Pcg32) -> Obs {
        obs_from(&[0.5])
    }
    fn reset_from(&mut self, _s: &[f64], rng: &mut Pcg32) -> Result<Obs, StartError> {
        Ok(self.reset(rng))
    }
    fn step(&mut self, a: &Action, _rng: &mut Pcg32) -> Step {
        Step {
            obs: obs_from(&[0.5]),
            reward: if a.label == 0 { 1.0 } else { 0.0 },
            terminated: true,
            truncated: false,
            info: Info {
                success: a.label == 0,
            },
        }
    }
}

#[test]
fn greedy_episodes_play_the_average_and_leave_q_as_it_was() {
    let mut env = Choice::new();
    let mut cfg = config();
    cfg.greedy_average = 0.5;
    let mut arenas = arenas_for::<f32>(&cfg, 16, 64);
    let mut agent = Agent::new(cfg, &env, arenas.lend(), &[], 0, 2).unwrap();
    let leaf = agent.abstraction().state_of(&[0.5]);
    let acts: Vec<ActionId> = agent.abstraction().actions(leaf).collect();
    let (good, bad) = (acts[0], acts[1]);
    assert_eq!(agent.abstraction().action_box(good).unwrap().label, 0);
    // Q prefers the good action, its average the bad one (a late update that the average has
    // not followed yet).
    agent.abs.q_values_mut()[good.index()] = 1.0;
    agent.abs.q_values_mut()[bad.index()] = 0.0;
    agent.q_average[good.index()] = 0.0;
    agent.q_average[bad.index()] = 1.0;
    let q_before = agent.abstraction().q_values().to_vec();
    let mut streams = Streams::new(2);
    let ev = agent
        .evaluate(&mut env, &mut streams.eval_env, &mut streams.eval, 10)
        .unwrap();
    assert_eq!(ev.success_rate, 0.0);
    let ep = agent
        .greedy_episode(&mut env, &mut streams.eval_env, &mut streams.eval)
        .unwrap();
    assert!(!ep.success);
    // Nothing changed, and the exported choice is the average's.
    assert_eq!(agent.abstraction().q_values(), &q_before[..]);
    assert_eq!(agent.q_average()[bad.index()], 1.0);
    let abs = agent.abstraction();
    assert_eq!(abs.greedy_first(leaf, None), Some(good));
    assert_eq!(
        abs.greedy_first_in(leaf, agent.greedy_values(), None),
        Some(bad)
    );
    // Training still acts on Q: greedy training decisions (ε = 0) take the good action.
    agent.epsilon = 0.0;
    let ep = agent.train_episode(&mut env, &mut streams.env).unwrap();
    assert!(ep.success);
}

#[test]
fn a_split_starts_the_averages_of_its_new_pairs_at_their_q() {
    let mut env = Corridor::new();
    let mut cfg = config();
    cfg.greedy_average = 0.01;
    let mut arenas = arenas_for::<f32>(&cfg, 256, 4096);
    let mut agent = Agent::new(cfg, &env, arenas.lend(), CORRIDOR_SPLIT, 0, 5).unwrap();
    let mut streams = Streams::new(5);
    for _ in 0..20 {
        agent.train_episode(&mut env, &mut streams.env).unwrap();
    }
    let before = agent.abstraction().apts().len();
    let old = agent.q_average().to_vec();
    assert_eq!(old.len(), before);
    // After 20 episodes with τ = 0.01 the averages lag Q.
    assert_ne!(&old[..], &agent.abstraction().q_values()[..before]);
    let rep = agent.refine();
    assert!(rep.states_split + rep.actions_split > 0, "{rep:?}");
    let after = agent.abstraction().apts().len();
    assert!(after > before);
    let avg = agent.q_average();
    assert_eq!(avg.len(), after);
    // The old slots keep their averages, the new ones start at their (copied) Q.
    assert_eq!(&avg[..before], &old[..]);
    assert_eq!(
        &avg[before..],
        &agent.abstraction().q_values()[before..after]
    );
}

/// [`Corridor`] without success: the goal pays as before but neither ends the episode nor
/// counts as a success (episodes end at the horizon).
struct NoGoal(Corridor);

impl Env for NoGoal {
    fn id(&self) -> &'static str {
        "NoGoal-v0"
    }
    fn observation_space(&self) -> &StateSpace {
        self.0.observation_space()
    }
    fn action_space(&self) -> &ActionSpace {
        self.0.action_space()
    }
    fn reset(&mut self, rng: &mut Pcg32) -> Obs {
        self.0.reset(rng)
    }
    fn reset_from(&mut self, s: &[f64], rng: &mut Pcg32) -> Result<Obs, StartError> {
        self.0.reset_from(s, rng)
    }
    fn step(&mut self, a: &Action, rng: &mut Pcg32) -> Step {
        let mut step = self.0.step(a, rng);
        step.terminated = false;
        step.info.success = false;
        step
    }
}

#[test]
fn refine_after_success_splits_nothing_until_a_training_episode_succeeds() {
    // No episode succeeds, and the TD errors give the phase candidates to split.
    let phase = |gate: bool, succeeded: bool| {
        let mut env = NoGoal(Corridor::new());
        let mut cfg = config();
        cfg.refine_after_success = gate;
        let mut arenas = uniform_arenas::<f32>(256, 4096);
        let mut agent = Agent::new(cfg, &env, arenas.lend(), CORRIDOR_SPLIT, 0, 6).unwrap();
        let mut streams = Streams::new(6);
        for _ in 0..10 {
            let ep = agent.train_episode(&mut env, &mut streams.env).unwrap();
            assert!(!ep.success);
        }
        assert!(!agent.state().succeeded);
        agent.succeeded = succeeded;
        let rep = agent.refine();
        (
            rep.fraction,
            rep.states_split + rep.actions_split,
            agent.state(),
        )
    };
    let (f_off, split_off, _) = phase(false, false);
    assert!(f_off > 0.0 && split_off > 0, "{f_off} {split_off}");
    // Gated before a success: nothing selected, nothing split, but the phase ran (β decayed,
    // the agent is at a boundary).
    let (f, split, st) = phase(true, false);
    assert_eq!((f, split), (0.0, 0));
    assert!(st.at_boundary && st.beta < 1.0, "{st:?}");
    // After a success the gated agent refines as the ungated one.
    let (f_on, split_on, _) = phase(true, true);
    assert_eq!((f_on, split_on), (f_off, split_off));
    // A successful training episode sets the flag, and the state carries it.
    let mut env = Choice::new();
    let mut cfg = config();
    cfg.refine_after_success = true;
    let mut arenas = uniform_arenas::<f32>(16, 64);
    let mut agent = Agent::new(cfg, &env, arenas.lend(), &[], 0, 1).unwrap();
    let mut streams = Streams::new(1);
    let mut any = false;
    for _ in 0..20 {
        any |= agent
            .train_episode(&mut env, &mut streams.env)
            .unwrap()
            .success;
        assert_eq!(agent.state().succeeded, any);
    }
    assert!(any);
}

#[test]
fn the_guard_needs_its_storage_and_is_empty_when_off() {
    let env = Bandit::new();
    let mut cfg = config();
    cfg.guard_episodes = 10;
    let cap = Capacity {
        actions: 700,
        ..Capacity::DEFAULT
    };
    assert_eq!(StorageSizes::new(&cfg, &cap).q_guard, 700);
    assert_eq!(StorageSizes::new(&config(), &cap).q_guard, 0);
    let mut arenas = uniform_arenas::<f32>(16, 64);
    assert_eq!(
        Agent::new(cfg, &env, arenas.lend(), &[], 0, 8).err(),
        Some(AgentError::StorageTooSmall("q_guard"))
    );
    let mut arenas = uniform_arenas::<f32>(16, 64);
    let agent = Agent::new(config(), &env, arenas.lend(), &[], 0, 8).unwrap();
    assert!(agent.q_guard().is_empty());
    assert!(!agent.state().guard_set);
}

/// The guard on [`Choice`] (candidate = Q, no average): the first evaluation's candidate is the
/// first incumbent; a candidate that fails its validation episodes is not adopted, and the
/// evaluation, greedy episodes and the exported choice play the incumbent; a candidate that
/// validates at least as well (a tie included) is adopted. Validation learns nothing and
/// leaves the training stream alone.
#[test]
fn the_guard_adopts_a_candidate_only_when_it_validates_at_least_as_well() {
    let mut env = Choice::new();
    let mut cfg = config();
    cfg.guard_episodes = 5;
    let mut arenas = arenas_for::<f32>(&cfg, 16, 64);
    let mut agent = Agent::new(cfg, &env, arenas.lend(), &[], 0, 2).unwrap();
    let leaf = agent.abstraction().state_of(&[0.5]);
    let acts: Vec<ActionId> = agent.abstraction().actions(leaf).collect();
    let (good, bad) = (acts[0], acts[1]);
    let set_q = |agent: &mut Agent<'_, f32>, g: f32, b: f32| {
        agent.abs.q_values_mut()[good.index()] = g;
        agent.abs.q_values_mut()[bad.index()] = b;
    };
    let mut streams = Streams::new(2);
    let eval = |agent: &mut Agent<'_, f32>, env: &mut Choice, streams: &mut Streams| {
        agent
            .evaluate(env, &mut streams.eval_env, &mut streams.eval, 10)
            .unwrap()
            .success_rate
    };
    // First evaluation: the candidate (good) is the incumbent.
    set_q(&mut agent, 1.0, 0.0);
    assert_eq!(eval(&mut agent, &mut env, &mut streams), 1.0);
    assert!(agent.state().guard_set);
    assert_eq!(agent.q_guard()[good.index()], 1.0);
    // Q now prefers the bad action: its 5 validation episodes all fail, the incumbent's all
    // succeed; the incumbent stays and is what every greedy use of the agent plays.
    set_q(&mut agent, 0.0, 1.0);
    let q_before = agent.abstraction().q_values().to_vec();
    let rng_before = agent.state().rng;
    assert_eq!(eval(&mut agent, &mut env, &mut streams), 1.0);
    assert_eq!(agent.q_guard()[good.index()], 1.0);
    assert_eq!(agent.q_guard()[bad.index()], 0.0);
    assert_eq!(agent.abstraction().q_values(), &q_before[..]);
    assert_eq!(agent.state().rng, rng_before);
    let abs = agent.abstraction();
    assert_eq!(abs.greedy_first(leaf, None), Some(bad));
    assert_eq!(
        abs.greedy_first_in(leaf, agent.greedy_values(), None),
        Some(good)
    );
    let ep = agent
        .greedy_episode(&mut env, &mut streams.eval_env, &mut streams.eval)
        .unwrap();
    assert!(ep.success);
    assert_eq!(agent.abstraction().q_values(), &q_before[..]);
    // A tie (both succeed every time) adopts the candidate: its values become the incumbent's.
    set_q(&mut agent, 2.0, 0.5);
    assert_eq!(eval(&mut agent, &mut env, &mut streams), 1.0);
    assert_eq!(agent.q_guard()[good.index()], 2.0);
    assert_eq!(agent.q_guard()[bad.index()], 0.5);
    // An incumbent that fails is replaced by a candidate that succeeds.
    agent.q_guard[good.index()] = 0.0;
    agent.q_guard[bad.index()] = 1.0;
    set_q(&mut agent, 1.0, 0.0);
    assert_eq!(eval(&mut agent, &mut env, &mut streams), 1.0);
    assert_eq!(agent.q_guard()[good.index()], 1.0);
    // Training still acts on Q (ε = 0: greedy on Q).
    set_q(&mut agent, 0.0, 1.0);
    agent.epsilon = 0.0;
    assert!(
        !agent
            .train_episode(&mut env, &mut streams.env)
            .unwrap()
            .success
    );
}

#[test]
fn a_guard_record_compares_success_rates_exactly() {
    let empty = GuardRecord::default();
    assert!(empty.is_matched_by(0, 50));
    let mut r = GuardRecord::default();
    r.add(46, 50);
    r.add(45, 50);
    assert_eq!(
        r,
        GuardRecord {
            successes: 91,
            episodes: 100
        }
    );
    // 91 % pooled: 46 of 50 (92 %) matches it, 45 of 50 (90 %) does not.
    assert!(r.is_matched_by(46, 50));
    assert!(!r.is_matched_by(45, 50));
    assert!(r.is_valid());
    assert!(
        !GuardRecord {
            successes: 3,
            episodes: 2
        }
        .is_valid()
    );
    let mut full = GuardRecord {
        successes: u32::MAX - 1,
        episodes: u32::MAX - 1,
    };
    full.add(5, 5);
    assert_eq!(full.episodes, u32::MAX);
    assert!(full.is_matched_by(1, 1));
}

/// One state, two parameterless actions, one step: label 0 succeeds with probability 0.9,
/// label 1 with 0.7 (the environment's draw).
struct Coin {
    inner: Choice,
}

impl Env for Coin {
    fn id(&self) -> &'static str {
        "Coin-v0"
    }
    fn observation_space(&self) -> &StateSpace {
        self.inner.observation_space()
    }
    fn action_space(&self) -> &ActionSpace {
        self.inner.action_space()
    }
    fn reset(&mut self, rng: &mut Pcg32) -> Obs {
        self.inner.reset(rng)
    }
    fn reset_from(&mut self, s: &[f64], rng: &mut Pcg32) -> Result<Obs, StartError> {
        self.inner.reset_from(s, rng)
    }
    fn step(&mut self, a: &Action, rng: &mut Pcg32) -> Step {
        // One draw u: label 0 succeeds for u < 0.9, label 1 for u > 0.3, so that on the same
        // draws (the guard's validation) the two actions' outcomes are not nested.
        let u = rng.next_f64();
        let success = if a.label == 0 { u < 0.9 } else { u > 0.3 };
        Step {
            obs: obs_from(&[0.5]),
            reward: f64::from(u8::from(success)),
            terminated: true,
            truncated: false,
            info: Info { success },
        }
    }
}

/// The worse candidate (0.7 against 0.9) against the better incumbent over 40 evaluations
/// of 20 validation episodes each: how many times it was adopted, and the last record.
fn worse_candidate_adoptions(pool: bool) -> (u32, GuardRecord) {
    let mut env = Coin {
        inner: Choice::new(),
    };
    let mut cfg = config();
    cfg.guard_episodes = 20;
    cfg.guard_pool = pool;
    let mut arenas = arenas_for::<f32>(&cfg, 16, 64);
    let mut agent = Agent::new(cfg, &env, arenas.lend(), &[], 0, 3).unwrap();
    let leaf = agent.abstraction().state_of(&[0.5]);
    let acts: Vec<ActionId> = agent.abstraction().actions(leaf).collect();
    let (good, bad) = (acts[0], acts[1]);
    let mut streams = Streams::new(3);
    agent.abs.q_values_mut()[good.index()] = 1.0;
    agent.abs.q_values_mut()[bad.index()] = 0.0;
    agent
        .evaluate(&mut env, &mut streams.eval_env, &mut streams.eval, 1)
        .unwrap();
    let first = agent.state().guard_record;
    if pool {
        // The first incumbent's record: the candidate's own 20 episodes (it was adopted).
        assert_eq!(first.episodes, 20);
    } else {
        assert_eq!(first, GuardRecord::default());
    }
    let mut adopted = 0;
    for _ in 0..40 {
        // Every candidate prefers the worse action; the incumbent is restored to the better
        // one after an adoption, so that each evaluation is the same contest.
        agent.abs.q_values_mut()[good.index()] = 0.0;
        agent.abs.q_values_mut()[bad.index()] = 1.0;
        let before = agent.state().guard_record;
        agent
            .evaluate(&mut env, &mut streams.eval_env, &mut streams.eval, 1)
            .unwrap();
        if agent.q_guard()[bad.index()] == 1.0 {
            adopted += 1;
            agent.q_guard[good.index()] = 1.0;
            agent.q_guard[bad.index()] = 0.0;
            if pool {
                // Adopted: the record starts afresh with the candidate's 20 episodes.
                assert_eq!(agent.state().guard_record.episodes, 20);
            }
        } else if pool {
            // Kept: the incumbent's 20 episodes join its record.
            let after = agent.state().guard_record;
            assert_eq!(after.episodes, before.episodes + 20);
            assert!(after.successes >= before.successes);
        }
    }
    (adopted, agent.state().guard_record)
}

#[test]
fn a_pooled_guard_lets_fewer_worse_candidates_through() {
    let (plain, plain_record) = worse_candidate_adoptions(false);
    let (pooled, record) = worse_candidate_adoptions(true);
    // Without the pool the worse candidate wins whenever the incumbent's 20 episodes happen
    // to be as low as its own; with it, it must match the incumbent's record.
    assert!(
        plain >= 3,
        "plain guard adopted the worse candidate {plain} times"
    );
    assert!(pooled < plain, "pooled {pooled} against plain {plain}");
    assert_eq!(plain_record, GuardRecord::default());
    assert!(record.is_valid() && record.episodes >= 20);
}

/// With the guard, a split's new pairs take the incumbent values of the pairs they copy: the
/// incumbent policy, as a map from states to (label, parameter interval, value), is the same
/// after a refinement as before (its chosen actions may now be sub-intervals of the old ones).
#[test]
fn a_split_leaves_the_incumbent_policy_as_it_was() {
    let mut env = Corridor::new();
    let mut cfg = config();
    cfg.guard_episodes = 3;
    let mut arenas = arenas_for::<f32>(&cfg, 256, 4096);
    let mut agent = Agent::new(cfg, &env, arenas.lend(), CORRIDOR_SPLIT, 0, 5).unwrap();
    let mut streams = Streams::new(5);
    for _ in 0..20 {
        agent.train_episode(&mut env, &mut streams.env).unwrap();
    }
    agent
        .evaluate(&mut env, &mut streams.eval_env, &mut streams.eval, 2)
        .unwrap();
    // Make the incumbent differ from Q everywhere, so that a copy of Q would show.
    let n = agent.abstraction().apts().len();
    for i in 0..n {
        agent.q_guard[i] = -(i as f32) * 0.25;
    }
    let choice = |agent: &Agent<'_, f32>, x: f64| {
        let abs = agent.abstraction();
        let leaf = abs.state_of(&[x as f32]);
        let a = abs
            .greedy_first_in(leaf, agent.greedy_values(), None)
            .unwrap();
        (abs.action_box(a).unwrap(), agent.greedy_values()[a.index()])
    };
    let xs: Vec<f64> = (0..50).map(|i| f64::from(i) / 50.0 + 0.01).collect();
    let before: Vec<_> = xs.iter().map(|&x| choice(&agent, x)).collect();
    for _ in 0..20 {
        agent.train_episode(&mut env, &mut streams.env).unwrap();
    }
    let rep = agent.refine();
    assert!(rep.states_split + rep.actions_split > 0, "{rep:?}");
    assert!(agent.abstraction().apts().len() > n);
    for (&x, (b, v)) in xs.iter().zip(&before) {
        let (a, w) = choice(&agent, x);
        assert_eq!(w, *v, "x = {x}");
        assert_eq!(a.label, b.label, "x = {x}");
        assert!(
            a.lo[0] >= b.lo[0] && a.hi[0] <= b.hi[0],
            "x = {x}: {a:?} in {b:?}"
        );
    }
}
