//! The PEARL loop (paper Alg. 1; docs/algorithm.md §2–4): act, execute an abstract action until the
//! abstract state changes, learn with TD(λ), gather statistics, refine every `n_refine`
//! episodes, evaluate greedily.
//!
//! The [`Agent`] owns nothing but borrowed arenas ([`AgentStorage`]), its configuration and its
//! generators, so it runs on a device as well as on the host. A trial is
//!
//! ```text
//! for episode in 1..=E:
//!     train_episode            (ε-greedy, TD(λ), statistics; ε decays)
//!     if episode % eval_every == 0:  evaluate (100 greedy episodes, own streams, no learning)
//!     if episode % n_refine == 0 and episode < E:  refine (β decays, statistics cleared)
//! ```
//!
//! which [`Agent::run`] performs; the host calls the same three methods itself to time them.
//!
//! Random streams (all [`Pcg32`], seeded from the trial's seed by [`Streams::new`]): the
//! policy and parameter draws of training, the environment during training, the statistics'
//! reservoir sampling, and — never touching the others — the policy and the environment of
//! evaluation. So an evaluation does not change what training does next.

use crate::apt::{ActionId, Sampling};
use crate::cluster::{
    ClusterScratch, MERGE_THRESHOLD, MergeStep, ThresholdSchedule, cluster_values,
    effective_max_clusters, merge_close_clusters,
};
use crate::env::Env;
use crate::math::{self, Value};
use crate::q::{Abstraction, Storage};
use crate::refine::{self, ActionCandidate, Dispersion, SelectConfig, Selection, StateCandidate};
use crate::rng::Pcg32;
use crate::space::MAX_STATE_VARS;
use crate::stats::{
    BlockRef, ConcreteMemo, IntervalStates, LeafStat, LeafStats, MemoSlot, PairStats, Sample,
    SamplePool, StatePoint, Welford, reference_concrete_step, state_key,
};
use crate::svm::{
    Gamma, LinearClassifier, MAX_RFF, RffClassifier, RffConfig, SvmConfig, SvmError, SvmScratch,
    train_linear, train_rff,
};
use crate::td::{TraceEntry, Traces};
use crate::tree::{
    Children, MAX_AXIS_VARS, Midpoint, NewError, NodeId, RefineError, RestoreError, SplitRule,
};

/// Which refinement paradigm splits abstract states.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "kebab-case"))]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
pub enum Variant {
    /// Bisection of the variables of largest spread (PEARL-uniform).
    Uniform,
    /// Clustering plus a linear SVM boundary (PEARL-flexible).
    Flexible,
}

impl Variant {
    /// Both variants.
    pub const ALL: [Variant; 2] = [Variant::Uniform, Variant::Flexible];

    /// The name used in files, presets and on the command line (the serde and clap name).
    pub const fn name(self) -> &'static str {
        match self {
            Variant::Uniform => "uniform",
            Variant::Flexible => "flexible",
        }
    }
}

impl core::fmt::Display for Variant {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(self.name())
    }
}

/// The β schedule of the heterogeneity (docs/algorithm.md §3.7).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "kebab-case"))]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
pub enum BetaMode {
    /// β annealed from `beta_start` by `beta_decay` per phase down to `beta_min` (default).
    TdToV,
    /// β = 1 always: TD-error dispersion only.
    Td,
    /// β = 0 always: value dispersion only.
    V,
}

/// The discount applied to the bootstrap after a k-step abstract action.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "kebab-case"))]
pub enum Bootstrap {
    /// γ, whatever k (paper and reference; default).
    Gamma,
    /// γ^k (semi-MDP).
    GammaK,
}

/// The classifier of flexible refinement (docs/algorithm.md §6, "SVM kernel on Pinball").
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "kebab-case"))]
pub enum Kernel {
    /// A linear SVM on the normalised state variables (default).
    Linear,
    /// Random Fourier features (32, γ = sklearn's "scale") followed by the linear SVM, which
    /// approximates the RBF kernel the paper uses on Pinball.
    Rff,
}

/// What flexible refinement clusters (docs/algorithm.md §3.4).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "kebab-case"))]
pub enum ClusterValue {
    /// J(s) = β·δ̂(s) + (1−β)·V̂(s) (paper eq. 4; default).
    Paper,
    /// δ̂(s) only (the reference).
    TdOnly,
}

/// Where a flexible split's points come from (docs/algorithm.md §3.4).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "kebab-case"))]
pub enum ClusterPoints {
    /// pearl's own (default): the state's reservoir of [`crate::stats::Sample`]s
    /// ([`crate::stats::SamplePool`]), one per sampled visit, each with its own δ̂ and V̂; a
    /// state visited twice can appear twice.
    #[default]
    Reservoir,
    /// The reference's (`Abstraction.find_flexible_refinement`) and the paper's "the concrete
    /// states contained within s̄": every distinct concrete state visited in the interval under
    /// ā*, once, with the mean of its δ̂ (and of its V̂) over its visits
    /// ([`crate::stats::IntervalStates`]). Needs [`AgentStorage::interval_states`].
    IntervalStates,
}

impl ClusterPoints {
    /// `true` for the default ([`ClusterPoints::Reservoir`]).
    pub fn is_default(&self) -> bool {
        *self == ClusterPoints::Reservoir
    }
}

/// How the concrete one-step Q table Q_c(s, ā) behind δ̂ and V̂ (paper eq. 2) is kept.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "kebab-case"))]
pub enum ConcreteQ {
    /// pearl's own (default): entries keyed by the state and the abstract action's slot; an
    /// entry not held reads as the abstract value Q̄(s̄, ā) of the interval's snapshot; δ̂ is
    /// taken against the live table, updated by the steps before it.
    #[default]
    Live,
    /// The reference's (`AbstractTDlambdaAgent.add_measure_to_concrete_tderror`): entries keyed
    /// by the state and the abstract action's label and parameter box (so they survive a split
    /// of the abstract state, whose children copy the parent's boxes); an entry not held reads
    /// as 0, the reference's initial value; δ̂ and V̂ are taken against a copy of the table
    /// frozen at the start of the refinement interval (`_frozen_qtable_s_absa`), while the live
    /// table goes on learning. Needs [`AgentStorage::memo_frozen`] as long as the memo.
    Frozen,
}

/// What the agent does with a NaN or infinite reward or observation value from the environment.
///
/// Whatever the choice, a *finite* reward or observation value beyond ±[`f32::MAX`] (the `f32`
/// range, about 3.4e38) is saturated to it and counted in [`InputCounts::saturated`], and the
/// TD arithmetic saturates at the value type's range ([`Value`]), counted in
/// [`InputCounts::saturated_updates`]; so the learner never holds an infinite or NaN Q value.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "kebab-case"))]
pub enum NonFinite {
    /// The episode stops and the call returns an [`EnvFault`] naming the episode, the step and
    /// the value (default).
    #[default]
    Error,
    /// The value is clamped (±∞ to ±[`f32::MAX`], NaN to 0) and counted in
    /// [`InputCounts::nonfinite`].
    Clamp,
}

impl NonFinite {
    /// `true` for the default ([`NonFinite::Error`]).
    pub fn is_default(&self) -> bool {
        *self == NonFinite::Error
    }
}

/// Which value of a step was not finite.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum FaultSource {
    /// The step's reward.
    Reward,
    /// The observation's variable of this index.
    Obs(usize),
}

/// In which kind of episode a fault happened.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum FaultPhase {
    /// Training episode `episode` (1-based, counted over the trial).
    Training {
        /// The training episode's number.
        episode: u32,
    },
    /// Greedy episode `episode` (1-based; 0 for a lone [`Agent::greedy_episode`]) of the
    /// evaluation after `after` training episodes.
    Evaluation {
        /// Training episodes before the evaluation.
        after: u32,
        /// The greedy episode's number within the evaluation.
        episode: u32,
    },
}

/// A NaN or infinite reward or observation value from the environment, under
/// [`NonFinite::Error`]: where it came from and what it was. The episode stopped there.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct EnvFault {
    /// The episode.
    pub phase: FaultPhase,
    /// The primitive step of the episode (1-based); 0 is the observation of the reset.
    pub step: u32,
    /// Which value.
    pub source: FaultSource,
    /// The value (NaN, +∞ or −∞).
    pub value: f64,
}

impl core::fmt::Display for EnvFault {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str("the environment returned ")?;
        match self.source {
            FaultSource::Reward => write!(f, "reward = {}", self.value)?,
            FaultSource::Obs(i) => write!(f, "observation variable {i} = {}", self.value)?,
        }
        if self.step == 0 {
            f.write_str(" at the reset of ")?;
        } else {
            write!(f, " at step {} of ", self.step)?;
        }
        match self.phase {
            FaultPhase::Training { episode } => write!(f, "training episode {episode}"),
            FaultPhase::Evaluation { after, episode } => write!(
                f,
                "greedy episode {episode} of the evaluation after {after} training episodes"
            ),
        }
    }
}

impl core::error::Error for EnvFault {}

/// Reward and observation values the agent had to bound, and TD updates that saturated, since
/// the agent was built or restored (they are not part of [`AgentState`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct InputCounts {
    /// NaN or infinite rewards and observation values clamped ([`NonFinite::Clamp`]).
    pub nonfinite: u64,
    /// Finite rewards and observation values beyond ±[`f32::MAX`], saturated to it.
    pub saturated: u64,
    /// TD updates in which the reward R̄, the TD error or the updated Q value reached the value
    /// type's limit ([`Value::is_saturated`]).
    pub saturated_updates: u64,
}

/// The agent's hyperparameters (paper tables 1–2; docs/algorithm.md §5). Build with
/// [`AgentConfig::new`] and change fields.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[non_exhaustive]
pub struct AgentConfig {
    /// Step size α.
    pub alpha: f64,
    /// Discount γ.
    pub gamma: f64,
    /// Trace decay λ.
    pub lambda: f64,
    /// ε at the first episode.
    pub epsilon_start: f64,
    /// ε ← max(ε·decay, ε_min) after every training episode.
    pub epsilon_decay: f64,
    /// Floor of ε.
    pub epsilon_min: f64,
    /// Most primitive steps in an episode (the learner's `h`).
    pub horizon: u32,
    /// Episodes between refinement phases.
    pub n_refine: u32,
    /// Episodes between greedy evaluations.
    pub eval_every: u32,
    /// Greedy episodes per evaluation.
    pub eval_episodes: u32,
    /// β at the start.
    pub beta_start: f64,
    /// β decrease per refinement phase.
    pub beta_decay: f64,
    /// Floor of β.
    pub beta_min: f64,
    /// The β schedule.
    pub beta_mode: BetaMode,
    /// Most states refined per phase.
    pub k_cap: u32,
    /// Most abstract actions refined per phase.
    pub k_cap_actions: u32,
    /// Variables a uniform state refinement bisects.
    pub variables_to_split: u8,
    /// Uniform or flexible state refinement.
    pub variant: Variant,
    /// Most clusters of a flexible split.
    pub max_clusters: u8,
    /// How concrete parameters are drawn from an abstract action.
    pub sampling: Sampling,
    /// Treat an episode cut by the horizon (`truncated`) as terminal in the TD target, as the
    /// reference does (default `true`).
    pub timeout_terminal: bool,
    /// Bootstrap discount after a k-step abstract action.
    pub bootstrap: Bootstrap,
    /// TD-error dispersion measure.
    pub td_dispersion: Dispersion,
    /// Value dispersion measure.
    pub value_dispersion: Dispersion,
    /// What a flexible split clusters.
    pub cluster_value: ClusterValue,
    /// Which points a flexible split clusters (default [`ClusterPoints::Reservoir`]).
    pub cluster_points: ClusterPoints,
    /// Refine abstract actions too (default `true`).
    pub refine_actions: bool,
    /// A real interval stays refinable while wider than this (docs/algorithm.md §1: 0.001).
    pub min_width: f64,
    /// The classifier of flexible splits.
    pub kernel: Kernel,
    /// Merge clusters whose J centroids are closer than [`crate::cluster::MERGE_THRESHOLD`]
    /// (and down to `max_clusters`) before the SVM, as the reference does (default `false`).
    pub merge_close_clusters: bool,
    /// The distance-threshold schedule of the Ward cut (default [`ThresholdSchedule::EXACT`];
    /// the reference's is [`ThresholdSchedule::REFERENCE`]).
    pub threshold_schedule: ThresholdSchedule,
    /// How the concrete Q table behind δ̂ is kept (default [`ConcreteQ::Live`]).
    pub concrete_q: ConcreteQ,
    /// What a NaN or infinite reward or observation from the environment does (default
    /// [`NonFinite::Error`]).
    pub nonfinite: NonFinite,
}

impl AgentConfig {
    /// The paper's shared defaults with the given α, γ, λ and ε decay: ε 1 → 0.05,
    /// n_refine 100, evaluations of 100 episodes every 100, β 1 → 0.15 by 0.02, uniform, k caps
    /// 5/5, 2 variables per split, 3 clusters, uniform parameter draws, horizon 400.
    pub const fn new(alpha: f64, gamma: f64, lambda: f64, epsilon_decay: f64) -> Self {
        AgentConfig {
            alpha,
            gamma,
            lambda,
            epsilon_start: 1.0,
            epsilon_decay,
            epsilon_min: 0.05,
            horizon: 400,
            n_refine: 100,
            eval_every: 100,
            eval_episodes: 100,
            beta_start: 1.0,
            beta_decay: 0.02,
            beta_min: 0.15,
            beta_mode: BetaMode::TdToV,
            k_cap: 5,
            k_cap_actions: 5,
            variables_to_split: 2,
            variant: Variant::Uniform,
            max_clusters: 3,
            sampling: Sampling::Uniform,
            timeout_terminal: true,
            bootstrap: Bootstrap::Gamma,
            td_dispersion: Dispersion::Sd,
            value_dispersion: Dispersion::Sd,
            cluster_value: ClusterValue::Paper,
            cluster_points: ClusterPoints::Reservoir,
            refine_actions: true,
            min_width: 0.001,
            kernel: Kernel::Linear,
            merge_close_clusters: false,
            threshold_schedule: ThresholdSchedule::EXACT,
            concrete_q: ConcreteQ::Live,
            nonfinite: NonFinite::Error,
        }
    }
}

/// Every arena the agent borrows. Size each from the domain (see [`crate::q`] for the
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
/// ([`Agent::arena_full_events`]); only an arena too small for the initial abstraction fails
/// [`Agent::new`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Capacity {
    /// SPA-CAT node slots, internal and leaves (at most [`crate::tree::MAX_NODES`]: `NodeId` is
    /// a `u16`; more are not used).
    pub nodes: usize,
    /// Classifier slots of flexible splits (linear and, with [`Kernel::Rff`], RFF ones).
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
/// with [`ConcreteQ::Frozen`], empty otherwise; the Q values, their snapshot and the TD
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
    /// [`FlexStorage::rff`].
    pub rff: usize,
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
    /// The arena of RFF classifiers the tree keeps (used with [`Kernel::Rff`] only).
    pub rff: &'a mut [RffClassifier],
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
            rff: &mut [],
        }
    }

    /// How many samples a split can use.
    fn capacity(&self) -> usize {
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

/// Why an [`Agent`] could not be built.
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
    /// Saved learning state could not be restored ([`Agent::restore`]).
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

/// The generators of one trial, each its own PCG32 stream of the trial's seed. Part of the saved
/// learning state: a resumed trial continues them where they were.
#[derive(Clone, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Streams {
    /// Training: the environment's draws.
    pub env: Pcg32,
    /// Evaluation: the policy's tie-breaks and parameter draws.
    pub eval: Pcg32,
    /// Evaluation: the environment's draws.
    pub eval_env: Pcg32,
}

impl Streams {
    /// Stream numbers: 0 training policy (inside the agent), 1 training environment,
    /// 2 statistics (inside the agent), 3 evaluation policy, 4 evaluation environment.
    pub const fn new(seed: u64) -> Self {
        Streams {
            env: Pcg32::from_seed_stream(seed, 1),
            eval: Pcg32::from_seed_stream(seed, 3),
            eval_env: Pcg32::from_seed_stream(seed, 4),
        }
    }
}

/// What one episode did.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct EpisodeStats {
    /// The undiscounted return (sum of primitive rewards).
    pub ret: f64,
    /// The goal was reached.
    pub success: bool,
    /// Primitive steps.
    pub steps: u32,
    /// Abstract actions executed (macro steps).
    pub decisions: u32,
}

/// What a greedy evaluation measured.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct EvalStats {
    /// Fraction of episodes that reached the goal.
    pub success_rate: f64,
    /// Mean undiscounted return.
    pub mean_return: f64,
}

/// What one refinement phase did.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct RefineReport {
    /// The selection.
    pub selection: Selection,
    /// States actually split.
    pub states_split: u32,
    /// Abstract actions actually bisected (children of split states counted each).
    pub actions_split: u32,
    /// Selected states left alone (nothing to cut, or a flexible split skipped).
    pub states_skipped: u32,
    /// A split did not fit an arena: refinement stopped there.
    pub arena_full: bool,
    /// β used in this phase.
    pub beta: f64,
    /// The refinement fraction used.
    pub fraction: f64,
    /// What flexible splits did in this phase.
    pub flexible: FlexReport,
    /// How many points this phase's flexible splits gathered to cluster.
    pub points: PointCounts,
}

/// The points the flexible splits of one refinement phase gathered (after the per-split cap
/// of the split's storage): for comparing with the reference's split sizes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct PointCounts {
    /// Flexible splits attempted (each gathered its points; skipped ones included).
    pub splits: u32,
    /// Points over all of them.
    pub total: u64,
    /// Fewest points of one split (0 when `splits` is 0).
    pub min: u32,
    /// Most points of one split.
    pub max: u32,
}

impl PointCounts {
    fn add(&mut self, n: usize) {
        let n = u32::try_from(n).unwrap_or(u32::MAX);
        self.min = if self.splits == 0 { n } else { self.min.min(n) };
        self.max = self.max.max(n);
        self.splits = self.splits.saturating_add(1);
        self.total = self.total.saturating_add(u64::from(n));
    }
}

/// Outcomes of the flexible splits of one refinement phase (docs/algorithm.md §3.4). The counts
/// accumulate over the trial.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct FlexReport {
    /// Splits made.
    pub split: u32,
    /// Skipped: fewer samples of ā* than `max_clusters`.
    pub too_few_samples: u32,
    /// Skipped: all J values equal.
    pub constant_values: u32,
    /// Skipped: the clustering gave one cluster (also when merging close clusters left one).
    pub one_cluster: u32,
    /// Skipped: the SVM predicts fewer than two classes on its training points.
    pub one_class_predicted: u32,
    /// Skipped: clustering or SVM training failed otherwise (storage, non-finite data).
    pub failed: u32,
    /// SVM fits that hit the iteration cap (the split is still made).
    pub svm_capped: u32,
}

/// The agent's own scalars and generators: with the abstraction (SPA-CAT, classifiers, APTs,
/// Q values), the concrete-Q memo and the trial's [`Streams`], everything a trial needs to
/// resume exactly at a refinement boundary ([`Agent::state`], [`Agent::restore`]).
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct AgentState {
    /// Current ε (the one the next training episode uses).
    pub epsilon: f64,
    /// Current β.
    pub beta: f64,
    /// Success rate of the last evaluation (for the next refinement fraction).
    pub last_success: f64,
    /// Training episodes run.
    pub episodes: u32,
    /// Refinement phases that hit a full arena.
    pub full_events: u32,
    /// Flexible-split outcomes so far.
    pub flex_report: FlexReport,
    /// The training policy's generator (stream 0).
    pub rng: Pcg32,
    /// The statistics' and SVM's generator (stream 2).
    pub stats_rng: Pcg32,
    /// No training episode since the agent was built or last refined: the statistics are empty
    /// and the snapshot equals the Q values, so they need not be saved.
    pub at_boundary: bool,
}

pub use crate::q::UsedCounts;

/// The PEARL agent over value type `V` (`f32` or [`crate::math::Fix`]).
pub struct Agent<'a, V: Value> {
    cfg: AgentConfig,
    abs: Abstraction<'a, V>,
    snapshot: &'a mut [V],
    traces: Traces<'a, V>,
    pairs: PairStats<'a>,
    leaves: LeafStats<'a>,
    pool: SamplePool<'a>,
    memo: ConcreteMemo<'a>,
    memo_frozen: ConcreteMemo<'a>,
    points: IntervalStates<'a>,
    state_sel: &'a mut [StateCandidate],
    action_sel: &'a mut [ActionCandidate],
    flex: FlexStorage<'a>,
    clf: LinearClassifier,
    rff_clf: RffClassifier,
    flex_report: FlexReport,
    rng: Pcg32,
    stats_rng: Pcg32,
    epsilon: f64,
    beta: f64,
    last_success: f64,
    episodes: u32,
    full_events: u32,
    at_boundary: bool,
    inputs: InputCounts,
    splits_subsampled: u32,
    points_dropped: u64,
}

/// The largest reward or observation magnitude that enters the learner (the `f32` range).
const INPUT_LIMIT: f64 = f32::MAX as f64;

/// The concrete state as `f32`, and how many variables it has.
fn to_f32(obs: &[f64]) -> ([f32; MAX_STATE_VARS], usize) {
    let mut s = [0.0f32; MAX_STATE_VARS];
    let n = obs.len().min(MAX_STATE_VARS);
    for (d, &x) in s.iter_mut().zip(obs.iter()) {
        *d = x as f32;
    }
    (s, n)
}

/// The per-slot buffers are as long as the arenas they shadow: the Q snapshot as the Q values,
/// the TD statistics as the usable APT slots, the leaf statistics as the SPA-CAT nodes.
fn check_stat_sizes<V>(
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

impl<'a, V: Value> Agent<'a, V> {
    /// An agent with the initial abstraction: the state variables of `initial_split` bisected
    /// once (each inner slice one round, docs/algorithm.md §5) and every abstract action bisected
    /// `action_bisections` times.
    ///
    /// # Errors
    /// [`AgentError`] when an arena is too small.
    pub fn new<E: Env>(
        cfg: AgentConfig,
        env: &E,
        storage: AgentStorage<'a, V>,
        initial_split: &[&[usize]],
        action_bisections: u8,
        seed: u64,
    ) -> Result<Self, AgentError> {
        let AgentStorage {
            abstraction,
            snapshot,
            traces,
            pair_stats,
            leaf_stats,
            samples,
            sample_refs,
            samples_per_state,
            memo,
            memo_frozen,
            interval_states,
            state_candidates,
            action_candidates,
            flex,
        } = storage;
        if cfg.concrete_q == ConcreteQ::Frozen && memo_frozen.len() != memo.len() {
            return Err(AgentError::StorageTooSmall("memo_frozen"));
        }
        if cfg.cluster_points == ClusterPoints::IntervalStates
            && cfg.variant == Variant::Flexible
            && interval_states.is_empty()
        {
            return Err(AgentError::StorageTooSmall("interval_states"));
        }
        check_stat_sizes(
            &abstraction,
            snapshot.len(),
            pair_stats.len(),
            leaf_stats.len(),
        )?;
        let rule = SplitRule::new(cfg.min_width as f32, Midpoint::Exact);
        let mut abs = Abstraction::with_rule(
            env.observation_space(),
            env.action_space(),
            abstraction,
            rule,
        )
        .map_err(AgentError::New)?;
        let mut flex = flex;
        abs.set_rff_storage(core::mem::take(&mut flex.rff));
        abs.initial_split(initial_split, action_bisections)
            .map_err(AgentError::Initial)?;
        let traces = Traces::new(traces, V::from_f32(crate::td::F32_THRESHOLD))
            .map_err(|_| AgentError::StorageTooSmall("traces"))?;
        let per_leaf = samples_per_state.min(samples.len());
        let mut agent = Agent {
            cfg,
            abs,
            snapshot,
            traces,
            pairs: PairStats::new(pair_stats),
            leaves: LeafStats::new(leaf_stats),
            pool: SamplePool::new(samples, sample_refs, per_leaf),
            memo: ConcreteMemo::new(memo),
            memo_frozen: ConcreteMemo::new(memo_frozen),
            points: IntervalStates::new(interval_states),
            state_sel: state_candidates,
            action_sel: action_candidates,
            flex,
            clf: LinearClassifier::EMPTY,
            rff_clf: RffClassifier::EMPTY,
            flex_report: FlexReport::default(),
            rng: Pcg32::from_seed_stream(seed, 0),
            stats_rng: Pcg32::from_seed_stream(seed, 2),
            epsilon: cfg.epsilon_start,
            beta: match cfg.beta_mode {
                BetaMode::TdToV => cfg.beta_start,
                BetaMode::Td => 1.0,
                BetaMode::V => 0.0,
            },
            last_success: 0.0,
            episodes: 0,
            full_events: 0,
            at_boundary: true,
            inputs: InputCounts::default(),
            splits_subsampled: 0,
            points_dropped: 0,
        };
        agent.take_snapshot();
        Ok(agent)
    }

    /// A trial's start from its one seed: [`Agent::new`] with `seed` (its training-policy and
    /// statistics streams) and the trial's [`Streams`] of the same seed (environment and
    /// evaluation streams), which the caller passes to [`Agent::run`] or [`Agent::run_from`].
    ///
    /// # Errors
    /// As [`Agent::new`].
    pub fn new_trial<E: Env>(
        cfg: AgentConfig,
        env: &E,
        storage: AgentStorage<'a, V>,
        initial_split: &[&[usize]],
        action_bisections: u8,
        seed: u64,
    ) -> Result<(Self, Streams), AgentError> {
        let agent = Agent::new(cfg, env, storage, initial_split, action_bisections, seed)?;
        Ok((agent, Streams::new(seed)))
    }

    /// The agent's saveable scalars and generators (see [`AgentState`]). With
    /// [`Agent::abstraction`]'s arenas, [`Agent::memo_slots`] and the trial's [`Streams`] this
    /// is the full learning state; it is complete only at a refinement boundary
    /// (`at_boundary`), where [`Agent::restore`] accepts it.
    pub fn state(&self) -> AgentState {
        AgentState {
            epsilon: self.epsilon,
            beta: self.beta,
            last_success: self.last_success,
            episodes: self.episodes,
            full_events: self.full_events,
            flex_report: self.flex_report,
            rng: self.rng.clone(),
            stats_rng: self.stats_rng.clone(),
            at_boundary: self.at_boundary,
        }
    }

    /// The concrete-Q memo's slots (they persist across refinement intervals: save them with
    /// the state and lend them back, same count, to [`Agent::restore`]).
    pub fn memo_slots(&self) -> &[MemoSlot] {
        self.memo.slots()
    }

    /// An agent around restored arenas: `storage.abstraction` holds the saved SPA-CAT nodes,
    /// classifiers, APT nodes and Q values in its first `used` slots, and `storage.memo` the
    /// saved memo slots; `state` is what [`Agent::state`] returned.
    ///
    /// Restore is defined only at a refinement boundary (right after [`Agent::new`] or
    /// [`Agent::refine`], before the next training episode): there the statistics (TD errors,
    /// per-state spreads, the sample pool) are empty and the Q snapshot equals the Q values, so
    /// they are rebuilt here (cleared, snapshot taken) instead of saved. The traces are cleared
    /// at every episode start anyway, and the SVM's output buffer is reset by every fit. With
    /// the trial's [`Streams`] as they were, [`Agent::run_from`] then continues the trial bit
    /// for bit as if it had never stopped, given the same `cfg` and arena sizes (the arena
    /// sizes decide when refinement finds an arena full, and the memo's size where its entries
    /// live).
    ///
    /// # Errors
    /// [`AgentError::Restore`] when the saved abstraction is inconsistent (see
    /// [`Abstraction::from_parts`]), a scalar is not finite or out of range, or `state` was
    /// not taken at a boundary; [`AgentError::StorageTooSmall`] as for [`Agent::new`].
    pub fn restore<E: Env>(
        cfg: AgentConfig,
        env: &E,
        storage: AgentStorage<'a, V>,
        used: UsedCounts,
        state: &AgentState,
    ) -> Result<Self, AgentError> {
        let AgentStorage {
            abstraction,
            snapshot,
            traces,
            pair_stats,
            leaf_stats,
            samples,
            sample_refs,
            samples_per_state,
            memo,
            memo_frozen,
            interval_states,
            state_candidates,
            action_candidates,
            flex,
        } = storage;
        if cfg.concrete_q == ConcreteQ::Frozen && memo_frozen.len() != memo.len() {
            return Err(AgentError::StorageTooSmall("memo_frozen"));
        }
        if cfg.cluster_points == ClusterPoints::IntervalStates
            && cfg.variant == Variant::Flexible
            && interval_states.is_empty()
        {
            return Err(AgentError::StorageTooSmall("interval_states"));
        }
        if !state.at_boundary {
            return Err(AgentError::Restore(RestoreError::NotAtBoundary));
        }
        let unit = |x: f64| x.is_finite() && (0.0..=1.0).contains(&x);
        if !state.epsilon.is_finite() {
            return Err(AgentError::Restore(RestoreError::Value("epsilon")));
        }
        if !state.beta.is_finite() {
            return Err(AgentError::Restore(RestoreError::Value("beta")));
        }
        if !unit(state.last_success) {
            return Err(AgentError::Restore(RestoreError::Value("last_success")));
        }
        check_stat_sizes(
            &abstraction,
            snapshot.len(),
            pair_stats.len(),
            leaf_stats.len(),
        )?;
        let rule = SplitRule::new(cfg.min_width as f32, Midpoint::Exact);
        let mut flex = flex;
        let abs = Abstraction::from_parts_with_rff(
            env.observation_space(),
            env.action_space(),
            abstraction,
            core::mem::take(&mut flex.rff),
            used,
            rule,
        )
        .map_err(AgentError::Restore)?;
        let traces = Traces::new(traces, V::from_f32(crate::td::F32_THRESHOLD))
            .map_err(|_| AgentError::StorageTooSmall("traces"))?;
        let per_leaf = samples_per_state.min(samples.len());
        let mut agent = Agent {
            cfg,
            abs,
            snapshot,
            traces,
            pairs: PairStats::new(pair_stats),
            leaves: LeafStats::new(leaf_stats),
            pool: SamplePool::new(samples, sample_refs, per_leaf),
            memo: ConcreteMemo::from_slots(memo),
            memo_frozen: ConcreteMemo::new(memo_frozen),
            points: IntervalStates::new(interval_states),
            state_sel: state_candidates,
            action_sel: action_candidates,
            flex,
            clf: LinearClassifier::EMPTY,
            rff_clf: RffClassifier::EMPTY,
            flex_report: state.flex_report,
            rng: state.rng.clone(),
            stats_rng: state.stats_rng.clone(),
            epsilon: state.epsilon,
            beta: state.beta,
            last_success: state.last_success,
            episodes: state.episodes,
            full_events: state.full_events,
            at_boundary: true,
            inputs: InputCounts::default(),
            splits_subsampled: 0,
            points_dropped: 0,
        };
        agent.take_snapshot();
        Ok(agent)
    }

    /// The configuration.
    pub fn config(&self) -> &AgentConfig {
        &self.cfg
    }
    /// The abstraction learned so far.
    pub fn abstraction(&self) -> &Abstraction<'a, V> {
        &self.abs
    }
    /// Current ε.
    pub fn epsilon(&self) -> f64 {
        self.epsilon
    }
    /// Current β.
    pub fn beta(&self) -> f64 {
        self.beta
    }
    /// Training episodes run so far.
    pub fn episodes(&self) -> u32 {
        self.episodes
    }
    /// How many refinement phases hit a full arena.
    pub fn arena_full_events(&self) -> u32 {
        self.full_events
    }
    /// Rewards and observation values bounded, and TD updates saturated, so far (see
    /// [`NonFinite`]).
    pub fn input_counts(&self) -> InputCounts {
        self.inputs
    }
    /// Samples the statistics' pool refused for lack of blocks in the current interval.
    pub fn samples_dropped(&self) -> u32 {
        self.pool.dropped()
    }
    /// Visits of new (state, action) pairs the interval-state table refused for lack of slots
    /// ([`ClusterPoints::IntervalStates`]), over the intervals since the agent was built or
    /// restored.
    pub fn interval_states_dropped(&self) -> u64 {
        self.points_dropped + u64::from(self.points.dropped())
    }
    /// Flexible splits since the agent was built or restored whose interval held more
    /// distinct states of ā* than the split's storage takes, so that a uniform random subset
    /// of them was clustered ([`ClusterPoints::IntervalStates`]).
    pub fn splits_subsampled(&self) -> u32 {
        self.splits_subsampled
    }

    fn take_snapshot(&mut self) {
        let q = self.abs.q_values();
        for (d, &v) in self.snapshot.iter_mut().zip(q.iter()) {
            *d = v;
        }
        if self.cfg.concrete_q == ConcreteQ::Frozen {
            self.memo_frozen.copy_from(&self.memo);
        }
    }

    /// The reference's memo key of (state, abstract action): the state's key mixed with the
    /// action's label and parameter box, so that the children of a split state, which copy the
    /// parent's boxes, find the parent's entries.
    fn box_key(&self, state: u64, a: ActionId) -> (u64, u32) {
        let Some(b) = self.abs.apts().param_box(a) else {
            return (state, u32::MAX);
        };
        let mut h = crate::rng::FNV_OFFSET;
        let n = usize::from(b.n);
        for (lo, hi) in b.lo.iter().zip(b.hi.iter()).take(n) {
            h = crate::rng::fnv1a(h, &lo.to_bits().to_le_bytes());
            h = crate::rng::fnv1a(h, &hi.to_bits().to_le_bytes());
        }
        (state ^ crate::rng::splitmix64(h), u32::from(b.label))
    }

    fn snap(&self, a: ActionId) -> V {
        self.snapshot.get(a.index()).copied().unwrap_or(V::ZERO)
    }

    fn snap_max(&self, leaf: NodeId) -> V {
        let mut best: Option<V> = None;
        for a in self.abs.actions(leaf) {
            let v = self.snap(a);
            if best.is_none_or(|b| v > b) {
                best = Some(v);
            }
        }
        best.unwrap_or(V::ZERO)
    }

    /// Records one primitive step for refinement (paper eq. 2): δ̂(s, ā) against the snapshot,
    /// the concrete memo's one-step update, V̂(s), the state's spread, and a reservoir sample.
    fn record_primitive(
        &mut self,
        s: &[f32],
        leaf: NodeId,
        a: ActionId,
        r: f64,
        next_leaf: NodeId,
        terminal: bool,
    ) {
        let gamma = self.cfg.gamma;
        let alpha = self.cfg.alpha;
        let boot_snap = if terminal {
            0.0
        } else {
            f64::from(self.snap_max(next_leaf).to_f32())
        };
        // The memo's own update bootstraps from the live abstract values (reference
        // `estimate_concrete_qvalue`).
        let boot_live = if terminal {
            0.0
        } else {
            f64::from(self.abs.max_q(next_leaf).to_f32())
        };
        let (qc, delta_hat) = match self.cfg.concrete_q {
            ConcreteQ::Live => {
                let key = state_key(s);
                let snap_a = f64::from(self.snap(a).to_f32());
                let qc = self.memo.get(key, a.0).map_or(snap_a, f64::from);
                let qc_new = qc + alpha * (r + gamma * boot_live - qc);
                self.memo.set(key, a.0, qc_new as f32);
                (qc, r + gamma * boot_snap - qc)
            }
            ConcreteQ::Frozen => {
                let (key, act) = self.box_key(state_key(s), a);
                reference_concrete_step(
                    &mut self.memo,
                    &self.memo_frozen,
                    key,
                    act,
                    r,
                    boot_live,
                    boot_snap,
                    alpha,
                    gamma,
                )
            }
        };
        // V̂(s) = max_ā [Q(s, ā) + α·δ̂(s, ā)]: the taken action's estimate against the other
        // actions' snapshot values (their δ̂ at s is unobserved, i.e. taken as 0).
        let mut v_hat = qc + alpha * delta_hat;
        for b in self.abs.actions(leaf) {
            if b != a {
                let v = f64::from(self.snap(b).to_f32());
                if v > v_hat {
                    v_hat = v;
                }
            }
        }
        self.leaves.record_state(leaf.index(), s);
        self.leaves.record_v_hat(leaf.index(), v_hat);
        if self.cfg.variant == Variant::Flexible
            && self.cfg.cluster_points == ClusterPoints::IntervalStates
        {
            let key = state_key(s);
            // NodeId is a u16 index.
            self.points.record(s, key, a.0, leaf.0, delta_hat, v_hat);
        } else if self.cfg.variant == Variant::Flexible {
            let mut state = [0.0f32; MAX_STATE_VARS];
            for (d, &x) in state.iter_mut().zip(s.iter()) {
                *d = x;
            }
            let sample = Sample {
                state,
                action: a.0,
                delta_hat: delta_hat as f32,
                v_hat: v_hat as f32,
            };
            self.pool.offer(leaf.index(), &sample, &mut self.stats_rng);
        }
    }

    /// A reward or observation value from the environment as the learner takes it: a NaN or
    /// an infinity is an [`EnvFault`] or clamped ([`NonFinite`]), a finite value beyond
    /// ±[`INPUT_LIMIT`] saturated; both counted. A value in range is returned unchanged.
    fn bound_input(
        &mut self,
        x: f64,
        learn: bool,
        step: u32,
        source: FaultSource,
    ) -> Result<f64, EnvFault> {
        if x.is_nan() || x.is_infinite() {
            if self.cfg.nonfinite == NonFinite::Error {
                let phase = if learn {
                    FaultPhase::Training {
                        episode: self.episodes.saturating_add(1),
                    }
                } else {
                    FaultPhase::Evaluation {
                        after: self.episodes,
                        episode: 0,
                    }
                };
                return Err(EnvFault {
                    phase,
                    step,
                    source,
                    value: x,
                });
            }
            self.inputs.nonfinite = self.inputs.nonfinite.saturating_add(1);
            return Ok(if x.is_nan() {
                0.0
            } else if x > 0.0 {
                INPUT_LIMIT
            } else {
                -INPUT_LIMIT
            });
        }
        if !(-INPUT_LIMIT..=INPUT_LIMIT).contains(&x) {
            self.inputs.saturated = self.inputs.saturated.saturating_add(1);
            return Ok(if x > 0.0 { INPUT_LIMIT } else { -INPUT_LIMIT });
        }
        Ok(x)
    }

    /// An observation as the learner takes it ([`Agent::bound_input`] on every value), as `f32`
    /// with its length.
    fn observe(
        &mut self,
        obs: &[f64],
        learn: bool,
        step: u32,
    ) -> Result<([f32; MAX_STATE_VARS], usize), EnvFault> {
        if obs.iter().all(|x| (-INPUT_LIMIT..=INPUT_LIMIT).contains(x)) {
            return Ok(to_f32(obs));
        }
        let mut bounded = [0.0f64; MAX_STATE_VARS];
        let n = obs.len().min(MAX_STATE_VARS);
        for (i, (d, &x)) in bounded.iter_mut().zip(obs.iter()).enumerate() {
            *d = self.bound_input(x, learn, step, FaultSource::Obs(i))?;
        }
        Ok(to_f32(bounded.get(..n).unwrap_or_default()))
    }

    /// One episode. With `learn`, ε-greedy on the agent's own stream with TD(λ) and statistics;
    /// without, greedy on `policy_rng` (ties, parameter draws) and nothing changes.
    ///
    /// A NaN or infinite reward or observation value stops the episode with an [`EnvFault`]
    /// under [`NonFinite::Error`] (the values learned before it stay learned).
    fn episode<E: Env>(
        &mut self,
        env: &mut E,
        env_rng: &mut Pcg32,
        mut policy_rng: Option<&mut Pcg32>,
    ) -> Result<EpisodeStats, EnvFault> {
        let learn = policy_rng.is_none();
        let mut out = EpisodeStats::default();
        if learn {
            self.traces.clear();
            self.at_boundary = false;
        }
        let obs = env.reset(env_rng);
        let (mut s, n) = self.observe(&obs, learn, 0)?;
        let mut leaf = self.abs.state_of(s.get(..n).unwrap_or_default());
        let gamma = V::from_f64(self.cfg.gamma);
        let alpha = V::from_f64(self.cfg.alpha);
        let gl = V::from_f64(self.cfg.gamma * self.cfg.lambda);
        let horizon = self.cfg.horizon;
        let mut done = false;
        while !done && out.steps < horizon {
            // ---- choose an abstract action
            let chosen = match policy_rng.as_deref_mut() {
                Some(prng) => self.abs.greedy(leaf, prng),
                None => {
                    if self.rng.next_f64() < self.epsilon {
                        self.abs.random_action(leaf, &mut self.rng)
                    } else {
                        self.abs.greedy(leaf, &mut self.rng)
                    }
                }
            };
            let Some(a) = chosen else { break };
            out.decisions += 1;
            // ---- execute it until the abstract state changes
            let mut r_disc = 0.0f64;
            let mut r_total = 0.0f64;
            let mut disc = 1.0f64;
            let mut k = 0u32;
            let mut terminal = false;
            let mut next_leaf = leaf;
            loop {
                let rng = match policy_rng.as_deref_mut() {
                    Some(prng) => prng,
                    None => &mut self.rng,
                };
                let Some(action) = self.abs.sample(a, self.cfg.sampling, rng) else {
                    done = true;
                    break;
                };
                let step = env.step(&action, env_rng);
                let r = self.bound_input(
                    step.reward,
                    learn,
                    out.steps.saturating_add(1),
                    FaultSource::Reward,
                )?;
                let (s2, n2) = self.observe(&step.obs, learn, out.steps.saturating_add(1))?;
                next_leaf = self.abs.state_of(s2.get(..n2).unwrap_or_default());
                r_total += r;
                r_disc += disc * r;
                disc *= self.cfg.gamma;
                k += 1;
                out.steps += 1;
                out.ret += r;
                out.success |= step.info.success;
                done = step.done();
                terminal = step.terminated || (step.truncated && self.cfg.timeout_terminal);
                if learn {
                    self.record_primitive(
                        s.get(..n).unwrap_or_default(),
                        leaf,
                        a,
                        r,
                        next_leaf,
                        terminal,
                    );
                }
                let unchanged = state_key(s.get(..n).unwrap_or_default())
                    == state_key(s2.get(..n2).unwrap_or_default());
                s = s2;
                if done || out.steps >= horizon || unchanged || next_leaf != leaf {
                    break;
                }
            }
            // ---- learn from the abstract transition
            if learn {
                let r_bar = if r_disc != 0.0 { r_disc } else { r_total };
                let g_boot = match self.cfg.bootstrap {
                    Bootstrap::Gamma => gamma,
                    Bootstrap::GammaK => V::from_f64(math::pow(self.cfg.gamma, f64::from(k))),
                };
                let rb = V::from_f64(r_bar);
                let delta = crate::td::td_error(
                    rb,
                    g_boot,
                    self.abs.max_q(next_leaf),
                    self.abs.q(a),
                    terminal,
                );
                self.traces
                    .step(self.abs.q_values_mut(), a, delta, alpha, gl);
                if rb.is_saturated() || delta.is_saturated() || self.abs.q(a).is_saturated() {
                    self.inputs.saturated_updates = self.inputs.saturated_updates.saturating_add(1);
                }
                // Statistics: δ against the interval's snapshot (paper eq. 1).
                let g = match self.cfg.bootstrap {
                    Bootstrap::Gamma => self.cfg.gamma,
                    Bootstrap::GammaK => math::pow(self.cfg.gamma, f64::from(k)),
                };
                let boot = if terminal {
                    0.0
                } else {
                    f64::from(self.snap_max(next_leaf).to_f32())
                };
                let d_snap = r_bar + g * boot - f64::from(self.snap(a).to_f32());
                self.pairs.record(a.index(), d_snap);
            }
            leaf = next_leaf;
        }
        if learn {
            self.episodes += 1;
            let e = self.epsilon * self.cfg.epsilon_decay;
            self.epsilon = if e > self.cfg.epsilon_min {
                e
            } else {
                self.cfg.epsilon_min
            };
        }
        Ok(out)
    }

    /// One training episode: ε-greedy, TD(λ), statistics; ε decays at the end.
    ///
    /// # Errors
    /// [`EnvFault`] when the environment returns a NaN or infinite reward or observation value
    /// under [`NonFinite::Error`]; the episode stops there.
    pub fn train_episode<E: Env>(
        &mut self,
        env: &mut E,
        env_rng: &mut Pcg32,
    ) -> Result<EpisodeStats, EnvFault> {
        self.episode(env, env_rng, None)
    }

    /// One greedy episode without learning; ties and parameter draws from `policy_rng`.
    ///
    /// # Errors
    /// As [`Agent::train_episode`].
    pub fn greedy_episode<E: Env>(
        &mut self,
        env: &mut E,
        env_rng: &mut Pcg32,
        policy_rng: &mut Pcg32,
    ) -> Result<EpisodeStats, EnvFault> {
        self.episode(env, env_rng, Some(policy_rng))
    }

    /// `episodes` greedy episodes (docs/algorithm.md §4); remembers the success rate for the next
    /// refinement fraction.
    ///
    /// # Errors
    /// As [`Agent::train_episode`], naming the greedy episode; the evaluation stops there.
    pub fn evaluate<E: Env>(
        &mut self,
        env: &mut E,
        env_rng: &mut Pcg32,
        policy_rng: &mut Pcg32,
        episodes: u32,
    ) -> Result<EvalStats, EnvFault> {
        let mut succ = 0u32;
        let mut total = 0.0f64;
        for i in 0..episodes {
            let ep = self
                .greedy_episode(env, env_rng, policy_rng)
                .map_err(|mut f| {
                    if let FaultPhase::Evaluation { episode, .. } = &mut f.phase {
                        *episode = i.saturating_add(1);
                    }
                    f
                })?;
            succ += u32::from(ep.success);
            total += ep.ret;
        }
        let n = f64::from(episodes.max(1));
        let out = EvalStats {
            success_rate: f64::from(succ) / n,
            mean_return: total / n,
        };
        self.last_success = out.success_rate;
        Ok(out)
    }

    /// One refinement phase (docs/algorithm.md §3): select, split states, bisect actions, carry values
    /// over; then β decays, the statistics are emptied and a new snapshot is taken.
    pub fn refine(&mut self) -> RefineReport {
        let fraction = refine::refinement_fraction(self.epsilon, self.last_success);
        let sel_cfg = SelectConfig {
            beta: self.beta,
            fraction,
            k_cap: self.cfg.k_cap as usize,
            k_cap_actions: self.cfg.k_cap_actions as usize,
            td_dispersion: self.cfg.td_dispersion,
            value_dispersion: self.cfg.value_dispersion,
        };
        let selection = refine::select(
            &self.abs,
            &self.pairs,
            &self.leaves,
            &sel_cfg,
            self.state_sel,
            self.action_sel,
        );
        let mut report = RefineReport {
            selection,
            beta: self.beta,
            fraction,
            ..RefineReport::default()
        };
        // States, in increasing index order as the reference does.
        let ns = selection.states.min(self.state_sel.len());
        if let Some(sel) = self.state_sel.get_mut(..ns) {
            sel.sort_unstable_by_key(|c| c.leaf.0);
        }
        let mut split_children: [(NodeId, Option<Children>); 64] = [(NodeId::NONE, None); 64];
        let mut n_split = 0usize;
        'states: for i in 0..ns {
            let Some(&cand) = self.state_sel.get(i) else {
                break;
            };
            let result = match self.cfg.variant {
                Variant::Uniform => {
                    let mut vars = [0usize; MAX_AXIS_VARS];
                    let m = refine::uniform_vars(
                        &self.abs,
                        &self.leaves,
                        cand.leaf,
                        usize::from(self.cfg.variables_to_split),
                        &mut vars,
                    );
                    if m == 0 {
                        Err(RefineError::NotRefinable)
                    } else {
                        self.abs
                            .bisect_state(cand.leaf, vars.get(..m).unwrap_or_default())
                    }
                }
                Variant::Flexible => self.flexible_split(&cand, &mut report.points),
            };
            match result {
                Ok(children) => {
                    report.states_split += 1;
                    if let Some(slot) = split_children.get_mut(n_split) {
                        *slot = (cand.leaf, Some(children));
                        n_split += 1;
                    }
                }
                Err(RefineError::Full(_)) => {
                    report.arena_full = true;
                    break 'states;
                }
                Err(_) => report.states_skipped += 1,
            }
        }
        // Actions: in the state itself, or in each child of a state split above.
        if self.cfg.refine_actions && !report.arena_full {
            let na = selection.actions.min(self.action_sel.len());
            'actions: for i in 0..na {
                let Some(&cand) = self.action_sel.get(i) else {
                    break;
                };
                let owner = self.abs.apts().node(cand.action).map(|n| n.owner());
                let children = split_children
                    .get(..n_split)
                    .unwrap_or_default()
                    .iter()
                    .find(|(p, _)| Some(*p) == owner)
                    .and_then(|(_, c)| *c);
                let mut targets = [ActionId::NONE; 1 << MAX_AXIS_VARS];
                let mut nt = 0usize;
                match children {
                    Some(ch) => {
                        for c in ch.iter() {
                            if let Some(t) = self.abs.translate_action(cand.action, c)
                                && let Some(slot) = targets.get_mut(nt)
                            {
                                *slot = t;
                                nt += 1;
                            }
                        }
                    }
                    None => {
                        targets[0] = cand.action;
                        nt = 1;
                    }
                }
                for &t in targets.get(..nt).unwrap_or_default() {
                    match self.abs.bisect_action(t) {
                        Ok(_) => report.actions_split += 1,
                        Err(RefineError::Full(_)) => {
                            report.arena_full = true;
                            break 'actions;
                        }
                        Err(_) => {}
                    }
                }
            }
        }
        if report.arena_full {
            self.full_events += 1;
        }
        report.flexible = self.flex_report;
        // β schedule, statistics emptied, new snapshot (docs/algorithm.md §3.7–3.8).
        if self.cfg.beta_mode == BetaMode::TdToV {
            let b = self.beta - self.cfg.beta_decay;
            self.beta = if b > self.cfg.beta_min {
                b
            } else {
                self.cfg.beta_min
            };
        }
        self.pairs.clear();
        self.leaves.clear();
        self.pool.clear();
        self.points_dropped += u64::from(self.points.dropped());
        self.points.clear();
        self.take_snapshot();
        self.at_boundary = true;
        report
    }

    /// J of one point (paper eq. 4, or δ̂ alone).
    fn j_value(&self, beta: f32, delta_hat: f32, v_hat: f32) -> f32 {
        match self.cfg.cluster_value {
            ClusterValue::Paper => beta * delta_hat + (1.0 - beta) * v_hat,
            ClusterValue::TdOnly => delta_hat,
        }
    }

    /// The reservoir samples of `cand`'s state taken under its action into the split's rows
    /// and values (at most `cap`); their count.
    fn gather_reservoir(&mut self, cand: &StateCandidate, cap: usize, beta: f32) -> usize {
        let mut n = 0usize;
        for smp in self.pool.samples(cand.leaf.index()) {
            if smp.action != cand.action.0 || n >= cap {
                continue;
            }
            let j = self.j_value(beta, smp.delta_hat, smp.v_hat);
            if let (Some(row), Some(v)) = (self.flex.rows.get_mut(n), self.flex.values.get_mut(n)) {
                *row = smp.state;
                *v = j;
                n += 1;
            }
        }
        n
    }

    /// Every distinct concrete state of the interval in `cand`'s state under its action, with
    /// its mean δ̂ (and V̂), into the split's rows and values; their count. When there are
    /// more than `cap`, a uniform random subset of `cap` (algorithm R, statistics stream).
    fn gather_interval_states(&mut self, cand: &StateCandidate, cap: usize, beta: f32) -> usize {
        let mut n = 0usize;
        let mut seen = 0u32;
        for p in self.points.points() {
            if p.leaf != cand.leaf.0 || p.action != cand.action.0 {
                continue;
            }
            seen = seen.saturating_add(1);
            let j = match self.cfg.cluster_value {
                ClusterValue::Paper => {
                    f64::from(beta) * p.mean_delta() + (1.0 - f64::from(beta)) * p.mean_v()
                }
                ClusterValue::TdOnly => p.mean_delta(),
            } as f32;
            let slot = if n < cap {
                n += 1;
                Some(n - 1)
            } else {
                let r = self.stats_rng.below(seen) as usize;
                (r < cap).then_some(r)
            };
            if let Some(i) = slot
                && let (Some(row), Some(v)) =
                    (self.flex.rows.get_mut(i), self.flex.values.get_mut(i))
            {
                *row = p.state;
                *v = j;
            }
        }
        if seen as usize > cap {
            self.splits_subsampled = self.splits_subsampled.saturating_add(1);
        }
        n.min(self.flex.rows.len()).min(self.flex.values.len())
    }

    /// Flexible refinement of one state (docs/algorithm.md §3.4; paper "Learning flexible
    /// refinements", eq. 4): the points of `s̄` taken under ā* ([`ClusterPoints`]), their
    /// J(s) = β·δ̂(s) + (1−β)·V̂(s) min–max normalised, Ward clustering cut exactly from the
    /// dendrogram at most `max_clusters` clusters (2 for ≤ 20 points), a linear SVM on the
    /// normalised non-constant state variables, one child per class the SVM predicts.
    fn flexible_split(
        &mut self,
        cand: &StateCandidate,
        points: &mut PointCounts,
    ) -> Result<Children, RefineError> {
        let cap = self.flex.capacity();
        let max_clusters = usize::from(self.cfg.max_clusters.max(2));
        let beta = self.beta as f32;
        let n = match self.cfg.cluster_points {
            ClusterPoints::Reservoir => self.gather_reservoir(cand, cap, beta),
            ClusterPoints::IntervalStates => self.gather_interval_states(cand, cap, beta),
        };
        points.add(n);
        if n < max_clusters || n < 2 {
            self.flex_report.too_few_samples += 1;
            return Err(RefineError::NotRefinable);
        }
        let values = self.flex.values.get_mut(..n).unwrap_or_default();
        let (mut lo, mut hi) = (f32::INFINITY, f32::NEG_INFINITY);
        for &v in values.iter() {
            lo = if v < lo { v } else { lo };
            hi = if v > hi { v } else { hi };
        }
        let spread = hi - lo;
        if spread.is_nan() || spread <= 0.0 || !spread.is_finite() {
            self.flex_report.constant_values += 1;
            return Err(RefineError::NotRefinable);
        }
        for v in values.iter_mut() {
            *v = (*v - lo) / (hi - lo);
        }
        // The Ward cut, then (reference) close clusters merged. The reference merges after a
        // first SVM fit that it then discards, so merging before the only fit gives the same
        // classifier; a merge down to one cluster would make the reference's fit fail.
        let clusters = cluster_values(
            values,
            max_clusters,
            &self.cfg.threshold_schedule,
            self.flex.cluster,
            self.flex.steps,
            self.flex.labels,
        )
        .and_then(|cut| {
            if self.cfg.merge_close_clusters && cut.n_clusters >= 2 {
                let labels = self.flex.labels.get_mut(..n).unwrap_or_default();
                merge_close_clusters(
                    values,
                    labels,
                    MERGE_THRESHOLD,
                    effective_max_clusters(n, max_clusters),
                )
            } else {
                Ok(cut.n_clusters)
            }
        });
        match clusters {
            Ok(k) if k >= 2 => {}
            Ok(_) => {
                self.flex_report.one_cluster += 1;
                return Err(RefineError::NotRefinable);
            }
            Err(_) => {
                self.flex_report.failed += 1;
                return Err(RefineError::NotRefinable);
            }
        }
        let rows = self.flex.rows.get(..n).unwrap_or_default();
        let labels = self.flex.labels.get(..n).unwrap_or_default();
        let n_vars = self.abs.tree().n_vars();
        let trained = match self.cfg.kernel {
            Kernel::Linear => train_linear(
                rows,
                n_vars,
                labels,
                &SvmConfig::new(),
                self.flex.svm,
                self.flex.features,
                &mut self.stats_rng,
                &mut self.clf,
            ),
            Kernel::Rff => train_rff(
                rows,
                n_vars,
                labels,
                &SvmConfig::new(),
                &RffConfig {
                    components: MAX_RFF as u8,
                    gamma: Gamma::Scale,
                },
                self.flex.svm,
                self.flex.features,
                &mut self.stats_rng,
                &mut self.rff_clf,
            ),
        };
        match trained {
            Ok(rep) => {
                if rep.outcome == crate::svm::SolveOutcome::IterationCap {
                    self.flex_report.svm_capped += 1;
                }
            }
            Err(SvmError::OneClassPredicted) => {
                self.flex_report.one_class_predicted += 1;
                return Err(RefineError::NotRefinable);
            }
            Err(_) => {
                self.flex_report.failed += 1;
                return Err(RefineError::NotRefinable);
            }
        }
        let children = match self.cfg.kernel {
            Kernel::Linear => self.abs.split_state_classifier(cand.leaf, &self.clf)?,
            Kernel::Rff => self.abs.split_state_rff(cand.leaf, &self.rff_clf)?,
        };
        self.flex_report.split += 1;
        Ok(children)
    }

    /// A whole trial of `episodes` training episodes (see the module docs), calling `on_event`
    /// after each training episode, evaluation and refinement.
    ///
    /// # Errors
    /// [`EnvFault`] as [`Agent::train_episode`]; the trial stops there.
    pub fn run<E: Env>(
        &mut self,
        env: &mut E,
        streams: &mut Streams,
        episodes: u32,
        on_event: impl FnMut(Event, &Self),
    ) -> Result<(), EnvFault> {
        self.run_from(env, streams, 1, episodes, episodes, on_event)
    }

    /// Episodes `first_episode ..= last_episode` of a trial of `total_episodes` (as
    /// [`Agent::run`] does them: evaluation every `eval_every`, refinement every `n_refine`
    /// unless the episode is the trial's last). `run_from(…, 1, K, E, …)` then, after saving and
    /// restoring at the refinement boundary after episode `K` ([`Agent::restore`]),
    /// `run_from(…, K + 1, E, E, …)` is the same trial as `run(…, E, …)`.
    ///
    /// # Errors
    /// [`EnvFault`] as [`Agent::train_episode`]; the trial stops there.
    pub fn run_from<E: Env>(
        &mut self,
        env: &mut E,
        streams: &mut Streams,
        first_episode: u32,
        last_episode: u32,
        total_episodes: u32,
        mut on_event: impl FnMut(Event, &Self),
    ) -> Result<(), EnvFault> {
        let episodes = total_episodes;
        for ep in first_episode.max(1)..=last_episode {
            let stats = self.train_episode(env, &mut streams.env)?;
            on_event(Event::Episode(ep, stats), self);
            if self.cfg.eval_every > 0 && ep % self.cfg.eval_every == 0 {
                let ev = self.evaluate(
                    env,
                    &mut streams.eval_env,
                    &mut streams.eval,
                    self.cfg.eval_episodes,
                )?;
                on_event(Event::Eval(ep, ev), self);
            }
            if self.cfg.n_refine > 0 && ep % self.cfg.n_refine == 0 && ep < episodes {
                let rep = self.refine();
                on_event(Event::Refine(ep, rep), self);
            }
        }
        Ok(())
    }
}

/// What [`Agent::run`] reports.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Event {
    /// A training episode ended (its 1-based number).
    Episode(u32, EpisodeStats),
    /// A greedy evaluation after that many training episodes.
    Eval(u32, EvalStats),
    /// A refinement phase after that many training episodes.
    Refine(u32, RefineReport),
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::apt::AptNode;
    use crate::env::{Info, StartError, Step};
    use crate::math::Fix;
    use crate::space::{Action, ActionSpace, ActionSpec, Obs, Param, StateSpace, Var, obs_from};
    use crate::svm::LinearClassifier;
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
                act: ActionSpace::new(&[ActionSpec::new(&[Param::real(-0.1, 0.1)]).unwrap()])
                    .unwrap(),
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

    struct Arenas<V> {
        nodes: Vec<Node>,
        clfs: Vec<LinearClassifier>,
        apt: Vec<AptNode>,
        q: Vec<V>,
        snap: Vec<V>,
        traces: Vec<TraceEntry<V>>,
        pairs: Vec<Welford>,
        leaves: Vec<LeafStat>,
        refs: Vec<BlockRef>,
        memo: Vec<MemoSlot>,
        sc: Vec<StateCandidate>,
        ac: Vec<ActionCandidate>,
    }

    impl<V: Value> Arenas<V> {
        fn new(nodes: usize, actions: usize) -> Self {
            Arenas {
                nodes: vec![Node::EMPTY; nodes],
                clfs: vec![],
                apt: vec![AptNode::EMPTY; actions],
                q: vec![V::ZERO; actions],
                snap: vec![V::ZERO; actions],
                traces: vec![TraceEntry::EMPTY; 16],
                pairs: vec![Welford::EMPTY; actions],
                leaves: vec![LeafStat::EMPTY; nodes],
                refs: vec![BlockRef::EMPTY; nodes],
                memo: vec![MemoSlot::EMPTY; 4096],
                sc: vec![StateCandidate::EMPTY; 64],
                ac: vec![ActionCandidate::EMPTY; 64],
            }
        }
        fn lend(&mut self) -> AgentStorage<'_, V> {
            AgentStorage {
                abstraction: Storage {
                    nodes: &mut self.nodes,
                    classifiers: &mut self.clfs,
                    actions: &mut self.apt,
                    q: &mut self.q,
                },
                snapshot: &mut self.snap,
                traces: &mut self.traces,
                pair_stats: &mut self.pairs,
                leaf_stats: &mut self.leaves,
                samples: &mut [],
                sample_refs: &mut self.refs,
                samples_per_state: 0,
                memo: &mut self.memo,
                memo_frozen: &mut [],
                interval_states: &mut [],
                state_candidates: &mut self.sc,
                action_candidates: &mut self.ac,
                flex: FlexStorage::none(),
            }
        }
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
            rff: &mut [],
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
        let mut arenas = Arenas::<V>::new(256, 4096);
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
        let mut arenas = Arenas::<f32>::new(20, 80);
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
        let mut arenas = Arenas::<f32>::new(8, 64);
        arenas.traces.clear();
        assert_eq!(
            Agent::new(config(), &env, arenas.lend(), &[&[0]], 0, 1).err(),
            Some(AgentError::StorageTooSmall("traces"))
        );
        let mut arenas = Arenas::<f32>::new(8, 64);
        arenas.snap.truncate(3);
        assert_eq!(
            Agent::new(config(), &env, arenas.lend(), &[&[0]], 0, 1).err(),
            Some(AgentError::StorageTooSmall("snapshot"))
        );
        let mut arenas = Arenas::<f32>::new(0, 64);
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
        let mut full_arenas = Arenas::<f32>::new(256, 4096);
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

        let mut a1 = Arenas::<f32>::new(256, 4096);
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

        let mut a2 = Arenas::<f32>::new(256, 4096);
        a2.nodes[..used.nodes].copy_from_slice(&a1.nodes[..used.nodes]);
        a2.apt[..used.actions].copy_from_slice(&a1.apt[..used.actions]);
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
        let mut a3 = Arenas::<f32>::new(256, 4096);
        let mut bad = state.clone();
        bad.at_boundary = false;
        assert_eq!(
            Agent::restore(config(), &env, a3.lend(), used, &bad).err(),
            Some(AgentError::Restore(RestoreError::NotAtBoundary))
        );
        // A corrupted node: an error, not a wrong tree.
        let mut a4 = Arenas::<f32>::new(256, 4096);
        a4.nodes[..used.nodes].copy_from_slice(&a1.nodes[..used.nodes]);
        a4.apt[..used.actions].copy_from_slice(&a1.apt[..used.actions]);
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
            let mut arenas = Arenas::<f32>::new(256, 4096);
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
        let mut arenas = Arenas::<f32>::new(256, 4096);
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
        let mut arenas = Arenas::<f32>::new(256, 4096);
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
        let mut arenas = Arenas::<f32>::new(64, 512);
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
}
