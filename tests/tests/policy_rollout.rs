//! `rollout` and `compare_fixed` on the committed firmware blobs and on freshly trained
//! policies of all four domains.

use envs::any::{AnyEnv, Domain, DomainOptions};
use pearl_core::agent::AgentConfig;
use pearl_core::apt::Sampling;
use pearl_core::env::Env;
use pearl_host::export::export_policy;
use pearl_host::learner::{Capacity, run_agent};
use pearl_host::rollout::{RolloutError, compare_fixed, rollout, rollout_trace};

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

/// `pearl rollout --trace`'s CSV: one row per step of the same rollout, the blob's leaf of each
/// observation, the action's parameters where its label has them.
#[test]
fn the_trace_csv_has_a_row_per_step_with_its_leaf() {
    use pearl_core::policy::{Arith, Policy};
    let (report, csv) = rollout_trace(OFFICE, 5, 1, false).unwrap();
    assert_eq!(report, rollout(OFFICE, 5, 1, false).unwrap());
    let mut r = csv::Reader::from_reader(csv.as_slice());
    let header: Vec<String> = r.headers().unwrap().iter().map(String::from).collect();
    assert_eq!(
        header,
        [
            "episode", "step", "leaf", "escape", "label", "action", "param_0", "s0", "s1",
            "coffee", "mail", "reward", "success", "done"
        ]
    );
    let policy = Policy::from_bytes(OFFICE).unwrap();
    let rows: Vec<csv::StringRecord> = r.records().map(|x| x.unwrap()).collect();
    assert_eq!(rows.len() as u64, report.steps);
    let mut successes = 0;
    for row in &rows {
        let obs: Vec<f64> = (7..11).map(|i| row[i].parse().unwrap()).collect();
        assert_eq!(
            row[2].parse::<usize>().unwrap(),
            policy.leaf_of(&obs, Arith::F32)
        );
        // Office's moves have one parameter, a finite step.
        assert!(row[6].parse::<f64>().unwrap().is_finite(), "{row:?}");
        successes += u32::from(&row[12] == "1");
    }
    assert_eq!(successes, report.successes);
    assert_eq!(rows.iter().filter(|r| &r[13] == "1").count(), 5);
    assert!(rollout_trace(&OFFICE[..10], 1, 1, false).is_err());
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

/// A default-options environment of `domain`, its spaces, and the agent configuration the
/// tests here train with (no evaluations; Pinball and Soccer sample the interval midpoint).
fn setup(
    domain: Domain,
) -> (
    AnyEnv,
    pearl_core::space::StateSpace,
    pearl_core::space::ActionSpace,
    AgentConfig,
) {
    let env = AnyEnv::new(domain, &DomainOptions::default()).unwrap();
    let state = env.observation_space().clone();
    let actions = env.action_space().clone();
    let mut cfg = AgentConfig::new(0.05, 0.99, 0.1, 0.995);
    cfg.eval_every = 0;
    if matches!(domain, Domain::Pinball | Domain::Soccer) {
        cfg.sampling = Sampling::Midpoint;
    }
    (env, state, actions, cfg)
}

/// The fixed-point policy picks the same leaf as the `f32` one on nearly every state of every
/// domain (it can differ only within Q16.16 rounding, 2⁻¹⁶, of a threshold).
#[test]
fn fixed_point_agrees_with_f32_on_all_domains() {
    for domain in Domain::ALL {
        let opts = DomainOptions::default();
        let (mut env, state, actions, cfg) = setup(domain);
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

/// A corridor x ∈ [0, 1] with a wall at 0 and the start there: `move(d)`, d ∈ [−1, 1];
/// success (and done) at x ≥ 0.5.
struct WallCorridor {
    x: f64,
    obs: pearl_core::space::StateSpace,
    act: pearl_core::space::ActionSpace,
}

impl WallCorridor {
    fn new() -> Self {
        use pearl_core::space::{ActionSpace, ActionSpec, Param, StateSpace, Var};
        WallCorridor {
            x: 0.0,
            obs: StateSpace::new(&[Var::continuous(0.0, 1.0)]).unwrap(),
            act: ActionSpace::new(&[ActionSpec::new(&[Param::real(-1.0, 1.0)]).unwrap()]).unwrap(),
        }
    }
}

impl Env for WallCorridor {
    fn id(&self) -> &'static str {
        "WallCorridor-v0"
    }
    fn observation_space(&self) -> &pearl_core::space::StateSpace {
        &self.obs
    }
    fn action_space(&self) -> &pearl_core::space::ActionSpace {
        &self.act
    }
    fn reset(&mut self, _rng: &mut pearl_core::rng::Pcg32) -> pearl_core::space::Obs {
        self.x = 0.0;
        pearl_core::space::obs_from(&[self.x])
    }
    fn reset_from(
        &mut self,
        _s: &[f64],
        rng: &mut pearl_core::rng::Pcg32,
    ) -> Result<pearl_core::space::Obs, pearl_core::env::StartError> {
        Ok(self.reset(rng))
    }
    fn step(
        &mut self,
        a: &pearl_core::space::Action,
        _rng: &mut pearl_core::rng::Pcg32,
    ) -> pearl_core::env::Step {
        self.x = (self.x + a.params[0]).clamp(0.0, 1.0);
        let goal = self.x >= 0.5;
        pearl_core::env::Step {
            obs: pearl_core::space::obs_from(&[self.x]),
            reward: if goal { 1.0 } else { 0.0 },
            terminated: goal,
            truncated: false,
            info: pearl_core::env::Info { success: goal },
        }
    }
}

/// A one-leaf policy over [`WallCorridor`] that always moves by `d ∈ [lo, hi)`.
fn corridor_policy(lo: f32, hi: f32, stuck_escape: bool) -> Vec<u8> {
    use pearl_core::space::{ParamKind, VarKind};
    use pearl_host::export::{DraftNode, PolicyDraft};
    PolicyDraft {
        domain: 0,
        settings: vec![],
        horizon: 40,
        sampling: Sampling::Uniform,
        vars: vec![(VarKind::Continuous, 0.0, 1.0)],
        actions: vec![vec![(ParamKind::Real, -1.0, 1.0)]],
        nodes: vec![DraftNode::Leaf {
            label: 0,
            lo: vec![lo],
            hi: vec![hi],
            closed: vec![false],
        }],
        classifiers: vec![],
        rff: vec![],
        stuck_escape,
    }
    .to_bytes()
    .unwrap()
}

#[test]
fn a_version_4_policy_escapes_the_wall_and_a_version_3_one_stays() {
    use pearl_core::policy::{Arith, Policy, rollout};
    // Into the wall: the plain policy never moves; with the escape, a random move after each
    // stuck step reaches x ≥ 0.5 with probability 1/4.
    let plain = corridor_policy(-1.0, -0.9, false);
    let escape = corridor_policy(-1.0, -0.9, true);
    let plain = Policy::from_bytes(&plain).unwrap();
    let escape = Policy::from_bytes(&escape).unwrap();
    assert_eq!((plain.version(), escape.version()), (3, 4));
    for arith in [Arith::F32, Arith::Fixed] {
        let a = rollout(&plain, &mut WallCorridor::new(), 20, 7, arith);
        assert_eq!((a.successes, a.steps), (0, 20 * 40), "{arith:?}");
        let b = rollout(&escape, &mut WallCorridor::new(), 20, 7, arith);
        assert!(b.successes >= 15, "{arith:?}: {b}");
        assert!(b.steps < 20 * 40, "{arith:?}: {b}");
        assert_eq!(b, rollout(&escape, &mut WallCorridor::new(), 20, 7, arith));
    }
    // Away from the wall nothing is ever stuck, and the escape changes nothing (same draws).
    let plain = corridor_policy(0.9, 1.0, false);
    let escape = corridor_policy(0.9, 1.0, true);
    let (plain, escape) = (
        Policy::from_bytes(&plain).unwrap(),
        Policy::from_bytes(&escape).unwrap(),
    );
    let a = rollout(&plain, &mut WallCorridor::new(), 20, 7, Arith::F32);
    assert_eq!(a.successes, 20);
    assert_eq!(
        a,
        rollout(&escape, &mut WallCorridor::new(), 20, 7, Arith::F32)
    );
}

/// `rollout_traced` reports every step of the rollout it runs: its report is `rollout`'s, the
/// steps fold to the report's checksum, step counts and successes, and the stuck escape's
/// random steps are flagged (exactly the steps after one that left the state unchanged).
#[test]
fn a_traced_rollout_reports_each_step_of_the_same_rollout() {
    use pearl_core::policy::{Arith, FNV_OFFSET, Policy, checksum_action, rollout_traced};
    for (lo, hi, escape) in [(-1.0, -0.9, true), (-1.0, -0.9, false), (0.1, 0.3, true)] {
        let blob = corridor_policy(lo, hi, escape);
        let policy = Policy::from_bytes(&blob).unwrap();
        let plain =
            pearl_core::policy::rollout(&policy, &mut WallCorridor::new(), 20, 7, Arith::F32);
        let mut steps = Vec::new();
        let traced = rollout_traced(&policy, &mut WallCorridor::new(), 20, 7, Arith::F32, |st| {
            steps.push((
                st.episode, st.step, st.obs[0], st.escape, *st.action, st.success, st.done,
            ));
        });
        assert_eq!(traced, plain, "({lo}, {hi}, {escape})");
        assert_eq!(steps.len() as u64, plain.steps);
        let checksum = steps
            .iter()
            .fold(FNV_OFFSET, |h, s| checksum_action(h, &s.4, 1));
        assert_eq!(checksum, plain.checksum);
        // Each episode's steps are numbered from 0 and the last one, only it, is done.
        let mut successes = 0;
        for ep in 0..20 {
            let e: Vec<_> = steps.iter().filter(|s| s.0 == ep).collect();
            assert!(!e.is_empty());
            assert!(e.iter().enumerate().all(|(i, s)| s.1 == i as u32));
            assert!(e.last().unwrap().6 && e.iter().rev().skip(1).all(|s| !s.6));
            successes += u32::from(e.iter().any(|s| s.5));
            // An escape step follows a step that left x where it was (the wall at 0).
            for w in e.windows(2) {
                assert_eq!(w[1].3, escape && w[1].2 == w[0].2, "{w:?}");
            }
        }
        assert_eq!(successes, plain.successes);
        if escape && lo < 0.0 {
            assert!(steps.iter().any(|s| s.3), "the wall policy escapes");
        }
    }
}

#[test]
fn an_agent_trained_with_the_stuck_escape_exports_it() {
    use pearl_core::policy::Policy;
    let domain = Domain::Office;
    let opts = DomainOptions::default();
    for escape in [false, true] {
        let (mut env, state, actions, mut cfg) = setup(domain);
        cfg.stuck_escape = escape;
        let blob = run_agent::<f32, _>(
            &mut env,
            cfg,
            &Capacity::default(),
            1,
            50,
            |_, _| {},
            |agent| export_policy(agent, domain, &opts, &state, &actions).unwrap(),
        )
        .unwrap();
        let p = Policy::from_bytes(&blob).unwrap();
        assert_eq!(
            (p.version(), p.stuck_escape()),
            (if escape { 4 } else { 3 }, escape)
        );
    }
}

/// `greedy_tried` (docs/results/PLUS.md): the exported leaves play their best tried action,
/// checked leaf by leaf against the agent's values; a short Soccer run leaves untried actions
/// (Q = 0) above tried ones (negative returns), so the choice differs from the plain arg-max.
/// The draft of `agent`'s plain greedy policy, the first maximum of Q in every leaf (what the
/// switches below rewrite).
fn draft_of_q(
    agent: &pearl_core::agent::Agent<'_, f32>,
    domain: Domain,
    opts: &DomainOptions,
    state: &pearl_core::space::StateSpace,
    actions: &pearl_core::space::ActionSpace,
) -> pearl_host::export::PolicyDraft {
    let c = agent.config();
    pearl_host::export::PolicyDraft::from_abstraction(
        agent.abstraction(),
        state,
        actions,
        domain.tag(),
        opts.settings_bytes().to_vec(),
        c.horizon,
        c.sampling,
    )
    .unwrap()
}

#[test]
fn an_agent_with_greedy_tried_exports_its_best_tried_actions() {
    use pearl_host::export::DraftNode;
    use std::collections::VecDeque;
    let domain = Domain::Soccer;
    let opts = DomainOptions::default();
    let (mut env, state, actions, mut cfg) = setup(domain);
    cfg.greedy_tried = true;
    let (blob, plain, tried, leaves, differ) = run_agent::<f32, _>(
        &mut env,
        cfg,
        &Capacity::default(),
        1,
        300,
        |_, _| {},
        |agent| {
            let abs = agent.abstraction();
            let plain = draft_of_q(agent, domain, &opts, &state, &actions);
            let tried = plain.clone().with_tried_leaves(abs, 0.0).unwrap();
            // Breadth-first, as the draft's nodes.
            let mut order = Vec::new();
            let mut queue = VecDeque::from([pearl_core::tree::NodeId::ROOT]);
            while let Some(id) = queue.pop_front() {
                order.push(id);
                if let Some(ch) = abs.tree().children(id) {
                    queue.extend(ch.iter());
                }
            }
            let (mut leaves, mut differ) = (0, 0);
            for (node, &id) in tried.nodes.iter().zip(&order) {
                let DraftNode::Leaf { label, lo, .. } = node else {
                    continue;
                };
                leaves += 1;
                let qs: Vec<(pearl_core::apt::ActionId, f32)> =
                    abs.actions(id).map(|a| (a, abs.q(a))).collect();
                let tried_q: Vec<f32> = qs.iter().map(|x| x.1).filter(|&v| v != 0.0).collect();
                let want = if tried_q.is_empty() {
                    qs.iter().map(|x| x.1).fold(f32::NEG_INFINITY, f32::max)
                } else {
                    tried_q.iter().copied().fold(f32::NEG_INFINITY, f32::max)
                };
                // The first action (in order) with that value, among the tried ones if any.
                let (a, _) = *qs
                    .iter()
                    .find(|x| x.1 == want && (tried_q.is_empty() || x.1 != 0.0))
                    .unwrap();
                let b = abs.action_box(a).unwrap();
                assert_eq!(
                    (*label, lo.as_slice()),
                    (b.label, &b.lo[..usize::from(b.n)])
                );
                if !tried_q.is_empty() && qs.iter().any(|x| x.1 > want) {
                    differ += 1;
                }
            }
            let blob = export_policy(agent, domain, &opts, &state, &actions).unwrap();
            (blob, plain, tried, leaves, differ)
        },
    )
    .unwrap();
    assert_eq!(blob, tried.to_bytes().unwrap());
    assert_ne!(plain, tried);
    assert!(
        leaves >= 100 && differ >= 10,
        "{leaves} leaves, {differ} differ"
    );
}

/// With `greedy_average`, the exported leaves play the first maximum of the averages, not of
/// Q: leaf by leaf, the draft from Q rewritten with the agent's greedy values is the blob, and
/// after 300 Soccer episodes it differs from the draft of Q (in one leaf with this seed).
#[test]
fn an_agent_with_greedy_average_exports_the_arg_max_of_its_averages() {
    use pearl_host::export::DraftNode;
    let domain = Domain::Soccer;
    let opts = DomainOptions::default();
    let (mut env, state, actions, mut cfg) = setup(domain);
    cfg.greedy_average = 0.01;
    let (blob, plain, averaged, differ) = run_agent::<f32, _>(
        &mut env,
        cfg,
        &Capacity::default(),
        1,
        300,
        |_, _| {},
        |agent| {
            let abs = agent.abstraction();
            let plain = draft_of_q(agent, domain, &opts, &state, &actions);
            let avg = agent.q_average();
            assert_eq!(agent.greedy_values(), avg);
            assert_eq!(avg.len(), abs.apts().len());
            let averaged = plain.clone().with_leaves_by(abs, avg, None).unwrap();
            let differ = plain
                .nodes
                .iter()
                .zip(&averaged.nodes)
                .filter(|(p, a)| matches!(p, DraftNode::Leaf { .. }) && p != a)
                .count();
            let blob = export_policy(agent, domain, &opts, &state, &actions).unwrap();
            (blob, plain, averaged, differ)
        },
    )
    .unwrap();
    assert_eq!(blob, averaged.to_bytes().unwrap());
    assert_ne!(blob, plain.to_bytes().unwrap());
    assert!(differ > 0, "{differ} leaves differ");
}

/// Under `guard_episodes` (with the average `greedy_average` when it is positive), the exported
/// leaves are the arg-max of the incumbent's values, not of the values the agent has moved on
/// to since its last evaluation: the average, or Q without it.
fn a_guarded_agent_exports_its_incumbent(greedy_average: f64) {
    use pearl_host::export::DraftNode;
    let domain = Domain::Office;
    let opts = DomainOptions::default();
    let (mut env, state, actions, mut cfg) = setup(domain);
    cfg.greedy_average = greedy_average;
    cfg.guard_episodes = 5;
    cfg.eval_every = 100;
    let (blob, guarded, candidate, differ) = run_agent::<f32, _>(
        &mut env,
        cfg,
        &Capacity::default(),
        1,
        250,
        |_, _| {},
        |agent| {
            let abs = agent.abstraction();
            assert!(agent.state().guard_set);
            let guard = agent.q_guard();
            assert_eq!(agent.greedy_values(), guard);
            assert_eq!(guard.len(), abs.apts().len());
            let plain = draft_of_q(agent, domain, &opts, &state, &actions);
            let guarded = plain.clone().with_leaves_by(abs, guard, None).unwrap();
            let candidate = if greedy_average > 0.0 {
                plain.with_leaves_by(abs, agent.q_average(), None).unwrap()
            } else {
                plain
            };
            let differ = guarded
                .nodes
                .iter()
                .zip(&candidate.nodes)
                .filter(|(g, c)| matches!(g, DraftNode::Leaf { .. }) && g != c)
                .count();
            let blob = export_policy(agent, domain, &opts, &state, &actions).unwrap();
            (blob, guarded, candidate, differ)
        },
    )
    .unwrap();
    assert_eq!(blob, guarded.to_bytes().unwrap());
    assert!(differ > 0, "{differ} leaves differ");
    assert_ne!(blob, candidate.to_bytes().unwrap());
}

#[test]
fn an_agent_with_the_guard_exports_its_incumbent() {
    a_guarded_agent_exports_its_incumbent(0.05);
}

/// The guard without the average: the Office-uniform and Transport-uniform `plus` presets.
#[test]
fn an_agent_with_the_guard_alone_exports_its_incumbent() {
    a_guarded_agent_exports_its_incumbent(0.0);
}
