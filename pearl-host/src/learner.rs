//! Heap-allocated arenas for the agent and one trial of learning on the host.
//!
//! pearl-core borrows every arena; here they are `Vec`s of the lengths pearl-core's
//! [`StorageSizes`] gives for a configuration and a [`Capacity`], lent to the [`Agent`] for the
//! length of a trial.

use envs::any::{AnyEnv, Domain};
use pearl_core::abstraction::Storage;
use pearl_core::agent::{
    Agent, AgentConfig, AgentError, AgentStorage, EnvFault, Event, FlexStorage,
};
use pearl_core::apt::AptNode;
use pearl_core::cluster::{ClusterScratch, MergeStep};
use pearl_core::math::Value;
use pearl_core::refine::{ActionCandidate, StateCandidate};
use pearl_core::space::MAX_STATE_VARS;
use pearl_core::stats::{BlockRef, LeafStat, MemoSlot, Sample, StatePoint, Welford};
use pearl_core::svm::LinearClassifier;
use pearl_core::svm::{RffClassifier, SvmScratch};
use pearl_core::td::TraceEntry;
use pearl_core::tree::Node;

pub use pearl_core::agent::{Capacity, StorageSizes};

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
    sizes: StorageSizes,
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
    rff: Vec<RffClassifier>,
}

impl<V: Value> OwnedStorage<V> {
    /// Allocates arenas of the given sizes.
    pub fn new(sizes: &StorageSizes) -> Self {
        let z = sizes;
        OwnedStorage {
            sizes: *sizes,
            nodes: vec![Node::EMPTY; z.nodes],
            classifiers: vec![LinearClassifier::EMPTY; z.classifiers],
            actions: vec![AptNode::EMPTY; z.actions],
            q: vec![V::ZERO; z.q],
            snapshot: vec![V::ZERO; z.snapshot],
            traces: vec![TraceEntry::EMPTY; z.traces],
            pair_stats: vec![Welford::EMPTY; z.pair_stats],
            leaf_stats: vec![LeafStat::EMPTY; z.leaf_stats],
            samples: vec![Sample::EMPTY; z.samples],
            sample_refs: vec![BlockRef::EMPTY; z.sample_refs],
            samples_per_state: z.samples_per_state,
            memo: vec![MemoSlot::EMPTY; z.memo],
            memo_frozen: vec![MemoSlot::EMPTY; z.memo_frozen],
            interval_states: vec![StatePoint::EMPTY; z.interval_states],
            state_candidates: vec![StateCandidate::EMPTY; z.state_candidates],
            action_candidates: vec![ActionCandidate::EMPTY; z.action_candidates],
            flex_rows: vec![[0.0; MAX_STATE_VARS]; z.flex_rows],
            flex_values: vec![0.0; z.flex_values],
            flex_labels: vec![0; z.flex_labels],
            flex_cluster: vec![ClusterScratch::EMPTY; z.flex_cluster],
            flex_steps: vec![MergeStep::EMPTY; z.flex_steps],
            flex_svm: vec![SvmScratch::EMPTY; z.flex_svm],
            flex_features: vec![0.0; z.flex_features],
            rff: vec![RffClassifier::EMPTY; z.rff],
        }
    }

    /// The sizes the arenas were allocated with.
    pub fn sizes(&self) -> &StorageSizes {
        &self.sizes
    }

    /// Lends every arena.
    pub fn lend(&mut self) -> AgentStorage<'_, V> {
        AgentStorage {
            abstraction: Storage {
                nodes: &mut self.nodes,
                classifiers: &mut self.classifiers,
                actions: &mut self.actions,
                q: &mut self.q,
                rff: &mut self.rff,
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
            },
        }
    }
}

/// The learner-side facts of a domain that are not hyperparameters (docs/algorithm.md §5): the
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
    let mut storage = OwnedStorage::<V>::new(&StorageSizes::new(&cfg, cap));
    let (split, bisections) = initial_abstraction(domain);
    let (mut agent, mut streams) =
        Agent::new_trial(cfg, env, storage.lend(), split, bisections, seed)
            .map_err(RunError::Agent)?;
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Variant;
    use crate::presets::{Family, find};

    #[test]
    fn owned_storage_lends_the_sizes_it_was_given() {
        let preset = find(Family::Reference, Domain::Office, Variant::Flexible).unwrap();
        let cfg = preset.resolve(&[]).unwrap();
        let z = crate::trial::storage_sizes(&cfg);
        assert!(z.interval_states > 0 && z.memo_frozen == z.memo && z.flex_rows > 0);
        let mut owned = OwnedStorage::<f32>::new(&z);
        assert_eq!(owned.sizes(), &z);
        let st = owned.lend();
        let got = StorageSizes {
            nodes: st.abstraction.nodes.len(),
            classifiers: st.abstraction.classifiers.len(),
            actions: st.abstraction.actions.len(),
            q: st.abstraction.q.len(),
            snapshot: st.snapshot.len(),
            traces: st.traces.len(),
            pair_stats: st.pair_stats.len(),
            leaf_stats: st.leaf_stats.len(),
            samples: st.samples.len(),
            sample_refs: st.sample_refs.len(),
            samples_per_state: st.samples_per_state,
            memo: st.memo.len(),
            memo_frozen: st.memo_frozen.len(),
            interval_states: st.interval_states.len(),
            state_candidates: st.state_candidates.len(),
            action_candidates: st.action_candidates.len(),
            flex_rows: st.flex.rows.len(),
            flex_values: st.flex.values.len(),
            flex_labels: st.flex.labels.len(),
            flex_cluster: st.flex.cluster.len(),
            flex_steps: st.flex.steps.len(),
            flex_svm: st.flex.svm.len(),
            flex_features: st.flex.features.len(),
            rff: st.abstraction.rff.len(),
        };
        assert_eq!(got, z);
    }
}
