//! The arenas the agent borrows ([`AgentStorage`], [`FlexStorage`]), how to size them
//! ([`Capacity`], [`StorageSizes`]) and why building an agent over them can fail
//! ([`AgentError`]).

use crate::abstraction::Storage;
use crate::cluster::{ClusterScratch, MergeStep};
use crate::refine::{ActionCandidate, StateCandidate};
use crate::space::MAX_STATE_VARS;
use crate::stats::{BlockRef, LeafStat, MemoSlot, Sample, StatePoint, Welford};
use crate::svm::{MAX_RFF, SvmScratch};
use crate::td::TraceEntry;
use crate::tree::{NewError, RefineError, RestoreError};

use super::{AgentConfig, ClusterPoints, ConcreteQ, Variant};

/// Every arena the agent borrows. Size each from the domain (see [`crate::abstraction`] for the
/// abstraction's, and the field docs here).
pub struct AgentStorage<'a, V> {
    /// The abstraction's arenas.
    pub abstraction: Storage<'a, V>,
    /// The Q snapshot of the interval: as long as `abstraction.q`.
    pub snapshot: &'a mut [V],
    /// Eligibility traces (16 is plenty for λ ≤ 0.1).
    pub traces: &'a mut [TraceEntry<V>],
    /// TD-error statistics, one per APT slot (as long as `abstraction.actions`).
    pub pair_stats: &'a mut [Welford],
    /// Per-state statistics, one per SPA-CAT node (as long as `abstraction.nodes`).
    pub leaf_stats: &'a mut [LeafStat],
    /// The sample pool of flexible refinement (`blocks × samples_per_state` slots; may be empty
    /// for the uniform variant).
    pub samples: &'a mut [Sample],
    /// One reservoir handle per SPA-CAT node.
    pub sample_refs: &'a mut [BlockRef],
    /// Samples kept per abstract state and interval (the reservoir size; the pool holds
    /// `samples.len() / samples_per_state` states' reservoirs).
    pub samples_per_state: usize,
    /// The concrete Q memo (may be empty: every lookup then falls back to the abstract value).
    pub memo: &'a mut [MemoSlot],
    /// The memo's copy frozen at the start of each refinement interval: as long as `memo` with
    /// [`ConcreteQ::Frozen`], otherwise unused (may be empty).
    pub memo_frozen: &'a mut [MemoSlot],
    /// The distinct concrete states of the interval with [`ClusterPoints::IntervalStates`]
    /// (at least one slot per distinct (state, abstract action) pair of an interval, plus an
    /// eighth; pairs beyond are dropped and counted), otherwise unused (may be empty).
    pub interval_states: &'a mut [StatePoint],
    /// Selection buffer of candidate states (at least `k_cap`; larger keeps the exact top-k
    /// when many states are candidates).
    pub state_candidates: &'a mut [StateCandidate],
    /// Selection buffer of candidate actions (at least `k_cap_actions`).
    pub action_candidates: &'a mut [ActionCandidate],
    /// Working storage of flexible splits (empty slices for the uniform variant).
    pub flex: FlexStorage<'a>,
    /// Update counts, one per APT slot (as long as `abstraction.q`) with
    /// [`AgentConfig::alpha_visits`](super::AgentConfig::alpha_visits) or
    /// [`AgentConfig::explore_visits`](super::AgentConfig::explore_visits), otherwise unused
    /// (may be empty).
    pub visits: &'a mut [u32],
    /// The average `Q̄` of every APT slot (as long as `abstraction.q`) with
    /// [`AgentConfig::greedy_average`](super::AgentConfig::greedy_average), otherwise unused
    /// (may be empty). On [`Agent::restore`](super::Agent::restore) its first `used.actions`
    /// slots are the saved averages.
    pub q_average: &'a mut [V],
    /// The incumbent greedy policy's values, one per APT slot (as long as `abstraction.q`) with
    /// [`AgentConfig::guard_episodes`](super::AgentConfig::guard_episodes), otherwise unused
    /// (may be empty). On [`Agent::restore`](super::Agent::restore) its first `used.actions`
    /// slots are the saved values.
    pub q_guard: &'a mut [V],
}

/// SVM feature entries a flexible split needs per sample: `max(MAX_STATE_VARS, MAX_RFF)` (the
/// normalised state, or its random Fourier features). [`FlexStorage::features`] holds
/// `samples_per_state` times this.
pub const FEATURES_PER_SAMPLE: usize = if MAX_STATE_VARS > MAX_RFF {
    MAX_STATE_VARS
} else {
    MAX_RFF
};

/// How much a trial's arenas hold: the sizes chosen for a run, from which [`StorageSizes::new`]
/// derives the length of every slice of [`AgentStorage`].
///
/// An exhausted arena is not an error while learning: refinement stops there and is counted
/// ([`Agent::arena_full_events`](super::Agent::arena_full_events)); only an arena too small for the initial abstraction fails
/// [`Agent::new`](super::Agent::new).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Capacity {
    /// SPA-CAT node slots, internal and leaves (at most [`crate::tree::MAX_NODES`]: `NodeId` is
    /// a `u16`; more are not used).
    pub nodes: usize,
    /// Classifier slots of flexible splits (linear and, with [`Kernel::Rff`](super::Kernel::Rff), RFF ones).
    pub classifiers: usize,
    /// APT node slots over all abstract states (and as many Q values).
    pub actions: usize,
    /// Eligibility-trace slots.
    pub traces: usize,
    /// Concrete-memo slots.
    pub memo: usize,
    /// Reservoir size per abstract state (flexible refinement), and the most points one
    /// flexible split clusters.
    pub samples_per_state: usize,
    /// Abstract states that can hold a reservoir in one interval.
    pub sample_states: usize,
    /// Slots of the interval-state table ([`ClusterPoints::IntervalStates`]).
    pub interval_states: usize,
    /// Candidate buffer size of the selection (states and actions each).
    pub candidates: usize,
}

impl Capacity {
    /// The host's defaults for a quick run: 8192 nodes, 2048 classifiers, 262 144 APT nodes,
    /// 64 traces, 2^18 memo slots, reservoirs of 1000 samples for 1024 states, no interval-state
    /// table, 4096 candidates.
    pub const DEFAULT: Capacity = Capacity {
        nodes: 8_192,
        classifiers: 2_048,
        actions: 262_144,
        traces: 64,
        memo: 1 << 18,
        samples_per_state: 1_000,
        sample_states: 1_024,
        interval_states: 0,
        candidates: 4_096,
    };
}

impl Default for Capacity {
    fn default() -> Self {
        Capacity::DEFAULT
    }
}

/// The length of every slice of an [`AgentStorage`] for one configuration: the one place where
/// a [`Capacity`] and an [`AgentConfig`] become arena sizes, so that the host's heap-allocated
/// storage and a firmware's `static` arrays are sized by the same rules.
///
/// [`StorageSizes::new`] is a `const fn`, so on a device
///
/// ```
/// use pearl_core::agent::{AgentConfig, Capacity, StorageSizes};
/// const CFG: AgentConfig = AgentConfig::new(0.05, 0.99, 0.1, 0.9989);
/// const CAP: Capacity = Capacity { nodes: 256, actions: 2048, memo: 1024, ..Capacity::DEFAULT };
/// const SIZES: StorageSizes = StorageSizes::new(&CFG, &CAP);
/// static NODES: [pearl_core::tree::Node; SIZES.nodes] = [pearl_core::tree::Node::EMPTY; SIZES.nodes];
/// assert_eq!(NODES.len(), 256);
/// assert_eq!(SIZES.samples, 0); // uniform refinement keeps no samples
/// ```
///
/// The rules: the uniform variant gets no classifier, sample, interval-state or flexible
/// working storage; the flexible one gets `samples_per_state × sample_states` pooled samples
/// with [`ClusterPoints::Reservoir`], or `interval_states` table slots (and no pool) with
/// [`ClusterPoints::IntervalStates`], and one row of every [`FlexStorage`] slice per reservoir
/// slot ([`FEATURES_PER_SAMPLE`] feature entries each); the frozen memo is as long as the memo
/// with [`ConcreteQ::Frozen`], empty otherwise; the update counts as long as the APT arena with
/// [`AgentConfig::counts_visits`], empty otherwise; the Q averages as long as the APT arena with
/// [`AgentConfig::averages_q`], empty otherwise; the Q values, their snapshot and the TD
/// statistics are as long as the APT arena, the leaf statistics and reservoir handles as the
/// SPA-CAT arena.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct StorageSizes {
    /// [`Storage::nodes`] (at most [`crate::tree::MAX_NODES`]).
    pub nodes: usize,
    /// [`Storage::classifiers`].
    pub classifiers: usize,
    /// [`Storage::actions`].
    pub actions: usize,
    /// [`Storage::q`].
    pub q: usize,
    /// [`AgentStorage::snapshot`].
    pub snapshot: usize,
    /// [`AgentStorage::traces`].
    pub traces: usize,
    /// [`AgentStorage::pair_stats`].
    pub pair_stats: usize,
    /// [`AgentStorage::leaf_stats`].
    pub leaf_stats: usize,
    /// [`AgentStorage::samples`] (the sample pool).
    pub samples: usize,
    /// [`AgentStorage::sample_refs`].
    pub sample_refs: usize,
    /// [`AgentStorage::samples_per_state`] (a count, not a slice).
    pub samples_per_state: usize,
    /// [`AgentStorage::memo`].
    pub memo: usize,
    /// [`AgentStorage::memo_frozen`].
    pub memo_frozen: usize,
    /// [`AgentStorage::interval_states`].
    pub interval_states: usize,
    /// [`AgentStorage::state_candidates`].
    pub state_candidates: usize,
    /// [`AgentStorage::action_candidates`].
    pub action_candidates: usize,
    /// [`FlexStorage::rows`].
    pub flex_rows: usize,
    /// [`FlexStorage::values`].
    pub flex_values: usize,
    /// [`FlexStorage::labels`].
    pub flex_labels: usize,
    /// [`FlexStorage::cluster`].
    pub flex_cluster: usize,
    /// [`FlexStorage::steps`].
    pub flex_steps: usize,
    /// [`FlexStorage::svm`].
    pub flex_svm: usize,
    /// [`FlexStorage::features`].
    pub flex_features: usize,
    /// [`Storage::rff`](crate::abstraction::Storage::rff).
    pub rff: usize,
    /// [`AgentStorage::visits`].
    pub visits: usize,
    /// [`AgentStorage::q_average`].
    pub q_average: usize,
    /// [`AgentStorage::q_guard`].
    pub q_guard: usize,
}

impl StorageSizes {
    /// The slice lengths for `cfg` (its variant, cluster points and concrete-Q mode) and `cap`
    /// (see the type's documentation for the rules).
    pub const fn new(cfg: &AgentConfig, cap: &Capacity) -> Self {
        let flexible = matches!(cfg.variant, Variant::Flexible);
        let interval = flexible && matches!(cfg.cluster_points, ClusterPoints::IntervalStates);
        let nodes = if cap.nodes < crate::tree::MAX_NODES {
            cap.nodes
        } else {
            crate::tree::MAX_NODES
        };
        let classifiers = if flexible { cap.classifiers } else { 0 };
        let flex = if flexible { cap.samples_per_state } else { 0 };
        StorageSizes {
            nodes,
            classifiers,
            actions: cap.actions,
            q: cap.actions,
            snapshot: cap.actions,
            traces: cap.traces,
            pair_stats: cap.actions,
            leaf_stats: nodes,
            samples: if flexible && !interval {
                cap.samples_per_state.saturating_mul(cap.sample_states)
            } else {
                0
            },
            sample_refs: nodes,
            samples_per_state: cap.samples_per_state,
            memo: cap.memo,
            memo_frozen: if matches!(cfg.concrete_q, ConcreteQ::Frozen) {
                cap.memo
            } else {
                0
            },
            interval_states: if interval { cap.interval_states } else { 0 },
            state_candidates: cap.candidates,
            action_candidates: cap.candidates,
            flex_rows: flex,
            flex_values: flex,
            flex_labels: flex,
            flex_cluster: flex,
            flex_steps: flex,
            flex_svm: flex,
            flex_features: flex.saturating_mul(FEATURES_PER_SAMPLE),
            rff: classifiers,
            visits: if cfg.counts_visits() { cap.actions } else { 0 },
            q_average: if cfg.averages_q() { cap.actions } else { 0 },
            q_guard: if cfg.guards_policy() { cap.actions } else { 0 },
        }
    }
}

/// Working storage of one flexible split (clustering and SVM training), reused for every split.
/// Each slice needs one entry per sample of a state's reservoir (`samples_per_state`), and
/// `features` `samples_per_state ×` [`FEATURES_PER_SAMPLE`] entries; shorter slices cap the
/// samples used ([`StorageSizes`] sizes them).
pub struct FlexStorage<'a> {
    /// The concrete states of the split's samples.
    pub rows: &'a mut [[f32; MAX_STATE_VARS]],
    /// Their J values (paper eq. 4).
    pub values: &'a mut [f32],
    /// Their cluster labels.
    pub labels: &'a mut [u32],
    /// The clusterer's workspace.
    pub cluster: &'a mut [ClusterScratch<1>],
    /// The dendrogram.
    pub steps: &'a mut [MergeStep],
    /// The SVM trainer's workspace.
    pub svm: &'a mut [SvmScratch],
    /// The SVM's features: `samples_per_state ×` [`FEATURES_PER_SAMPLE`] entries.
    pub features: &'a mut [f32],
}

impl FlexStorage<'_> {
    /// No storage: flexible splits are skipped (for the uniform variant).
    pub fn none() -> FlexStorage<'static> {
        FlexStorage {
            rows: &mut [],
            values: &mut [],
            labels: &mut [],
            cluster: &mut [],
            steps: &mut [],
            svm: &mut [],
            features: &mut [],
        }
    }

    /// How many samples a split can use.
    pub(super) fn capacity(&self) -> usize {
        self.rows
            .len()
            .min(self.values.len())
            .min(self.labels.len())
            .min(self.cluster.len())
            .min(self.steps.len() + 1)
            .min(self.svm.len())
            .min(self.features.len() / FEATURES_PER_SAMPLE)
    }
}

/// Why an [`Agent`](super::Agent) could not be built.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[non_exhaustive]
pub enum AgentError {
    /// An arena was too small for the initial abstraction.
    New(NewError),
    /// The initial split did not fit or named a bad variable.
    Initial(RefineError),
    /// The snapshot, statistics or trace storage is shorter than required (the name).
    StorageTooSmall(&'static str),
    /// Saved learning state could not be restored ([`Agent::restore`](super::Agent::restore)).
    Restore(RestoreError),
}

impl core::fmt::Display for AgentError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            AgentError::New(e) => write!(f, "initial abstraction: {e}"),
            AgentError::Initial(e) => write!(f, "initial split: {e}"),
            AgentError::StorageTooSmall(what) => write!(f, "storage `{what}` is too small"),
            AgentError::Restore(e) => write!(f, "restore: {e}"),
        }
    }
}

impl core::error::Error for AgentError {}

/// The storage that only some configurations need is there when they need it: the frozen memo
/// as long as the memo ([`ConcreteQ::Frozen`]), and an interval-state table for a flexible
/// agent with [`ClusterPoints::IntervalStates`]. (The update counts of
/// [`AgentConfig::counts_visits`], the averages of [`AgentConfig::averages_q`] and the
/// incumbent values of [`AgentConfig::guards_policy`] are checked against the Q values by
/// [`check_per_slot`].)
pub(super) fn check_optional_storage(
    cfg: &AgentConfig,
    memo: usize,
    memo_frozen: usize,
    interval_states: usize,
) -> Result<(), AgentError> {
    if cfg.concrete_q == ConcreteQ::Frozen && memo_frozen != memo {
        return Err(AgentError::StorageTooSmall("memo_frozen"));
    }
    if cfg.cluster_points == ClusterPoints::IntervalStates
        && cfg.variant == Variant::Flexible
        && interval_states == 0
    {
        return Err(AgentError::StorageTooSmall("interval_states"));
    }
    Ok(())
}

/// A buffer with one entry per APT slot, which a switch of the configuration needs: when `on`,
/// it must hold at least as many entries (`len`) as there are Q values, or the error names it
/// (`name`, the [`AgentStorage`] field). Used for the update counts of
/// [`AgentConfig::counts_visits`], the averages of [`AgentConfig::averages_q`] and the
/// incumbent values of [`AgentConfig::guards_policy`].
pub(super) fn check_per_slot<V>(
    on: bool,
    abstraction: &Storage<'_, V>,
    len: usize,
    name: &'static str,
) -> Result<(), AgentError> {
    if on && len < abstraction.q.len() {
        return Err(AgentError::StorageTooSmall(name));
    }
    Ok(())
}

/// The per-slot buffers are as long as the arenas they shadow: the Q snapshot as the Q values,
/// the TD statistics as the usable APT slots, the leaf statistics as the SPA-CAT nodes.
pub(super) fn check_stat_sizes<V>(
    abstraction: &Storage<'_, V>,
    snapshot: usize,
    pair_stats: usize,
    leaf_stats: usize,
) -> Result<(), AgentError> {
    if snapshot < abstraction.q.len() {
        return Err(AgentError::StorageTooSmall("snapshot"));
    }
    if pair_stats < abstraction.actions.len().min(abstraction.q.len()) {
        return Err(AgentError::StorageTooSmall("pair_stats"));
    }
    if leaf_stats < abstraction.nodes.len() {
        return Err(AgentError::StorageTooSmall("leaf_stats"));
    }
    Ok(())
}
