//! Every arena of an [`Agent`](super::Agent), owned: `Vec`s of the lengths [`StorageSizes`]
//! gives, lent as an [`AgentStorage`] for the length of a trial. For the host, and for tests;
//! a device lends statics instead (feature `alloc`).

use alloc::vec;
use alloc::vec::Vec;

use super::{AgentStorage, FlexStorage, StorageSizes};
use crate::abstraction::Storage;
use crate::apt::AptNode;
use crate::cluster::{ClusterScratch, MergeStep};
use crate::math::Value;
use crate::refine::{ActionCandidate, StateCandidate};
use crate::space::MAX_STATE_VARS;
use crate::stats::{BlockRef, LeafStat, MemoSlot, Sample, StatePoint, Welford};
use crate::svm::{LinearClassifier, RffClassifier, SvmScratch};
use crate::td::TraceEntry;
use crate::tree::Node;

/// Every arena of an [`Agent`](super::Agent), owned.
pub struct OwnedStorage<V> {
    pub(crate) sizes: StorageSizes,
    pub(crate) nodes: Vec<Node>,
    pub(crate) classifiers: Vec<LinearClassifier>,
    pub(crate) actions: Vec<AptNode>,
    pub(crate) q: Vec<V>,
    pub(crate) snapshot: Vec<V>,
    pub(crate) traces: Vec<TraceEntry<V>>,
    pub(crate) pair_stats: Vec<Welford>,
    pub(crate) leaf_stats: Vec<LeafStat>,
    pub(crate) samples: Vec<Sample>,
    pub(crate) sample_refs: Vec<BlockRef>,
    pub(crate) samples_per_state: usize,
    pub(crate) memo: Vec<MemoSlot>,
    pub(crate) memo_frozen: Vec<MemoSlot>,
    pub(crate) interval_states: Vec<StatePoint>,
    pub(crate) state_candidates: Vec<StateCandidate>,
    pub(crate) action_candidates: Vec<ActionCandidate>,
    pub(crate) flex_rows: Vec<[f32; MAX_STATE_VARS]>,
    pub(crate) flex_values: Vec<f32>,
    pub(crate) flex_labels: Vec<u32>,
    pub(crate) flex_cluster: Vec<ClusterScratch<1>>,
    pub(crate) flex_steps: Vec<MergeStep>,
    pub(crate) flex_svm: Vec<SvmScratch>,
    pub(crate) flex_features: Vec<f32>,
    pub(crate) rff: Vec<RffClassifier>,
    pub(crate) visits: Vec<u32>,
    pub(crate) q_average: Vec<V>,
    pub(crate) q_guard: Vec<V>,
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
            visits: vec![0; z.visits],
            q_average: vec![V::ZERO; z.q_average],
            q_guard: vec![V::ZERO; z.q_guard],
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
            visits: &mut self.visits,
            q_average: &mut self.q_average,
            q_guard: &mut self.q_guard,
        }
    }
}
