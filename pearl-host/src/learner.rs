//! Heap-allocated arenas for the agent and one trial of learning on the host.
//!
//! pearl-core borrows every arena; here they are `Vec`s sized from a [`Capacity`], lent to the
//! [`Agent`] for the length of a trial.

use envs::any::{AnyEnv, Domain};
use pearl_core::agent::{
    Agent, AgentConfig, AgentError, AgentStorage, EnvFault, Event, FlexStorage, Streams,
};
use pearl_core::apt::AptNode;
use pearl_core::cluster::{ClusterScratch, MergeStep};
use pearl_core::math::Value;
use pearl_core::q::Storage;
use pearl_core::refine::{ActionCandidate, StateCandidate};
use pearl_core::space::MAX_STATE_VARS;
use pearl_core::stats::{BlockRef, LeafStat, MemoSlot, Sample, StatePoint, Welford};
use pearl_core::svm::LinearClassifier;
use pearl_core::svm::{MAX_RFF, RffClassifier, SvmScratch};
use pearl_core::td::TraceEntry;
use pearl_core::tree::Node;

/// Arena sizes of one trial.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Capacity {
    /// SPA-CAT nodes (at most 65 535).
    pub nodes: usize,
    /// Classifier slots of flexible splits.
    pub classifiers: usize,
    /// APT nodes (and Q values).
    pub actions: usize,
    /// Eligibility-trace slots.
    pub traces: usize,
    /// Concrete-memo slots.
    pub memo: usize,
    /// Also allocate the memo's frozen copy (`compat.concrete_q = "frozen"`).
    pub memo_frozen: bool,
    /// Reservoir size per abstract state (flexible refinement), and the most points one
    /// flexible split clusters.
    pub samples_per_state: usize,
    /// Slots of the interval-state table (`compat.cluster_points = "interval-states"`; 0
    /// otherwise, and then no reservoir is needed either way).
    #[serde(default)]
    pub interval_states: usize,
    /// Abstract states that can hold a reservoir in one interval.
    pub sample_states: usize,
    /// Candidate buffer size of the selection.
    pub candidates: usize,
}

impl Default for Capacity {
    fn default() -> Self {
        Capacity {
            nodes: 8_192,
            classifiers: 2_048,
            actions: 262_144,
            traces: 64,
            memo: 1 << 18,
            memo_frozen: false,
            samples_per_state: 1_000,
            interval_states: 0,
            sample_states: 1_024,
            candidates: 4_096,
        }
    }
}

/// Bytes one APT slot takes: the node, its Q value and snapshot, its TD statistics.
pub const BYTES_PER_APT_NODE: usize = core::mem::size_of::<AptNode>()
    + 2 * core::mem::size_of::<f32>()
    + core::mem::size_of::<Welford>();

/// Bytes one slot of a state's reservoir takes (flexible refinement): the pooled sample in
/// every reservoir; the split's working rows, values, labels, clusterer, dendrogram, SVM
/// scratch and features are per reservoir slot but allocated once and not counted here.
pub const BYTES_PER_SAMPLE: usize = core::mem::size_of::<Sample>();

/// Abstract states that can hold a reservoir in one interval for `nodes` SPA-CAT nodes (as
/// [`crate::trial::capacity`] sizes it).
pub fn sample_states(nodes: usize) -> usize {
    nodes.min(2_048)
}

/// Every arena of an [`Agent`], owned.
pub struct OwnedStorage<V> {
    nodes: Vec<Node>,
    classifiers: Vec<LinearClassifier>,
    actions: Vec<AptNode>,
    q: Vec<V>,
    snapshot: Vec<V>,
    traces: Vec<TraceEntry<V>>,
    pair_stats: Vec<Welford>,
    leaf_stats: Vec<LeafStat>,
    samples: Vec<Sample>,
    sample_refs: Vec<BlockRef>,
    samples_per_state: usize,
    memo: Vec<MemoSlot>,
    memo_frozen: Vec<MemoSlot>,
    interval_states: Vec<StatePoint>,
    state_candidates: Vec<StateCandidate>,
    action_candidates: Vec<ActionCandidate>,
    flex_rows: Vec<[f32; MAX_STATE_VARS]>,
    flex_values: Vec<f32>,
    flex_labels: Vec<u32>,
    flex_cluster: Vec<ClusterScratch<1>>,
    flex_steps: Vec<MergeStep>,
    flex_svm: Vec<SvmScratch>,
    flex_features: Vec<f32>,
    flex_rff: Vec<RffClassifier>,
}

impl<V: Value> OwnedStorage<V> {
    /// Allocates arenas of the given sizes (`samples` only when `flexible`).
    pub fn new(cap: &Capacity, flexible: bool) -> Self {
        let nodes = cap.nodes.min(usize::from(u16::MAX));
        // The interval-state table replaces the reservoirs.
        let sample_slots = if flexible && cap.interval_states == 0 {
            cap.samples_per_state * cap.sample_states
        } else {
            0
        };
        let flex_n = if flexible { cap.samples_per_state } else { 0 };
        OwnedStorage {
            nodes: vec![Node::EMPTY; nodes],
            classifiers: vec![LinearClassifier::EMPTY; if flexible { cap.classifiers } else { 0 }],
            actions: vec![AptNode::EMPTY; cap.actions],
            q: vec![V::ZERO; cap.actions],
            snapshot: vec![V::ZERO; cap.actions],
            traces: vec![TraceEntry::EMPTY; cap.traces],
            pair_stats: vec![Welford::EMPTY; cap.actions],
            leaf_stats: vec![LeafStat::EMPTY; nodes],
            samples: vec![Sample::EMPTY; sample_slots],
            sample_refs: vec![BlockRef::EMPTY; nodes],
            samples_per_state: cap.samples_per_state,
            memo: vec![MemoSlot::EMPTY; cap.memo],
            memo_frozen: vec![MemoSlot::EMPTY; if cap.memo_frozen { cap.memo } else { 0 }],
            interval_states: vec![
                StatePoint::EMPTY;
                if flexible { cap.interval_states } else { 0 }
            ],
            state_candidates: vec![StateCandidate::EMPTY; cap.candidates],
            action_candidates: vec![ActionCandidate::EMPTY; cap.candidates],
            flex_rows: vec![[0.0; MAX_STATE_VARS]; flex_n],
            flex_values: vec![0.0; flex_n],
            flex_labels: vec![0; flex_n],
            flex_cluster: vec![ClusterScratch::EMPTY; flex_n],
            flex_steps: vec![MergeStep::EMPTY; flex_n],
            flex_svm: vec![SvmScratch::EMPTY; flex_n],
            flex_features: vec![0.0; flex_n * MAX_STATE_VARS.max(MAX_RFF)],
            flex_rff: vec![RffClassifier::EMPTY; if flexible { cap.classifiers } else { 0 }],
        }
    }

    /// Lends every arena.
    pub fn lend(&mut self) -> AgentStorage<'_, V> {
        AgentStorage {
            abstraction: Storage {
                nodes: &mut self.nodes,
                classifiers: &mut self.classifiers,
                actions: &mut self.actions,
                q: &mut self.q,
            },
            snapshot: &mut self.snapshot,
            traces: &mut self.traces,
            pair_stats: &mut self.pair_stats,
            leaf_stats: &mut self.leaf_stats,
            samples: &mut self.samples,
            sample_refs: &mut self.sample_refs,
            samples_per_state: self.samples_per_state,
            memo: &mut self.memo,
            memo_frozen: &mut self.memo_frozen,
            interval_states: &mut self.interval_states,
            state_candidates: &mut self.state_candidates,
            action_candidates: &mut self.action_candidates,
            flex: FlexStorage {
                rows: &mut self.flex_rows,
                values: &mut self.flex_values,
                labels: &mut self.flex_labels,
                cluster: &mut self.flex_cluster,
                steps: &mut self.flex_steps,
                svm: &mut self.flex_svm,
                features: &mut self.flex_features,
                rff: &mut self.flex_rff,
            },
        }
    }
}

/// The learner-side facts of a domain that are not hyperparameters (algorithm.md §5): the
/// initial split rounds and the initial action bisections.
pub fn initial_abstraction(domain: Domain) -> (&'static [&'static [usize]], u8) {
    match domain {
        Domain::Office => (&[&[0, 1], &[2, 3]], 0),
        Domain::Transport => (&[&[0, 1, 2, 3], &[3]], 0),
        Domain::Pinball => (&[&[0, 1, 2, 3]], 0),
        Domain::Soccer => (&[&[0, 1, 2, 3, 4, 10, 11, 12, 13]], 3),
    }
}

/// Runs `episodes` training episodes of trial `seed`, calling `on_event` as [`Agent::run`]
/// does, then `on_end` with the trained agent; returns what `on_end` returns.
///
/// # Errors
/// [`RunError::Agent`] when the arenas are too small for the initial abstraction;
/// [`RunError::Env`] when the environment returned a NaN or infinite reward or observation
/// (under `NonFinite::Error`).
pub fn run_agent<V: Value, R>(
    env: &mut AnyEnv,
    cfg: AgentConfig,
    cap: &Capacity,
    seed: u64,
    episodes: u32,
    mut on_event: impl FnMut(Event, &Agent<'_, V>),
    on_end: impl FnOnce(&Agent<'_, V>) -> R,
) -> Result<R, RunError> {
    let domain = env.domain();
    let flexible = cfg.variant == pearl_core::agent::Variant::Flexible;
    let mut storage = OwnedStorage::<V>::new(cap, flexible);
    let (split, bisections) = initial_abstraction(domain);
    let mut agent =
        Agent::new(cfg, env, storage.lend(), split, bisections, seed).map_err(RunError::Agent)?;
    let mut streams = Streams::new(seed);
    agent
        .run(env, &mut streams, episodes, |e, a| on_event(e, a))
        .map_err(RunError::Env)?;
    Ok(on_end(&agent))
}

/// Why [`run_agent`] stopped.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum RunError {
    /// The agent could not be built.
    Agent(AgentError),
    /// The environment returned a non-finite value.
    Env(EnvFault),
}

impl std::fmt::Display for RunError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            RunError::Agent(e) => write!(f, "{e}"),
            RunError::Env(e) => write!(f, "{e}"),
        }
    }
}

impl std::error::Error for RunError {}
