//! What the agent reports and saves: per-episode, evaluation and refinement reports, the
//! [`Event`]s of a run, environment faults, the trial's [`Streams`] and the resumable
//! [`AgentState`].

use crate::refine::Selection;
use crate::rng::Pcg32;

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
    /// Greedy episode `episode` (1-based; 0 for a lone [`Agent::greedy_episode`](super::Agent::greedy_episode)) of the
    /// evaluation after `after` training episodes.
    Evaluation {
        /// Training episodes before the evaluation.
        after: u32,
        /// The greedy episode's number within the evaluation.
        episode: u32,
    },
}

/// A NaN or infinite reward or observation value from the environment, under
/// [`NonFinite::Error`](super::NonFinite::Error): where it came from and what it was. The episode stopped there.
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
    /// NaN or infinite rewards and observation values clamped ([`NonFinite::Clamp`](super::NonFinite::Clamp)).
    pub nonfinite: u64,
    /// Finite rewards and observation values beyond ±[`f32::MAX`], saturated to it.
    pub saturated: u64,
    /// TD updates in which the reward R̄, the TD error or the updated Q value reached the value
    /// type's limit ([`Value::is_saturated`](crate::math::Value::is_saturated)).
    pub saturated_updates: u64,
}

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
    pub(super) fn add(&mut self, n: usize) {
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
/// resume exactly at a refinement boundary ([`Agent::state`](super::Agent::state), [`Agent::restore`](super::Agent::restore)).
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
    /// A training episode has succeeded ([`AgentConfig::refine_after_success`](super::AgentConfig::refine_after_success)
    /// refines nothing before). Not in the serde form, so that files holding that form from
    /// before the field read as before: a host that saves the state with serde saves this
    /// beside it (pearl-host's model format version 6) and reads `false` from older files.
    #[cfg_attr(feature = "serde", serde(skip))]
    pub succeeded: bool,
    /// The guard has an incumbent ([`AgentConfig::guard_episodes`](super::AgentConfig::guard_episodes):
    /// an evaluation has run). Not in the serde form, as [`AgentState::succeeded`]: pearl-host's
    /// model format version 7 saves it beside the incumbent's values.
    #[cfg_attr(feature = "serde", serde(skip))]
    pub guard_set: bool,
    /// The incumbent's validation episodes since it became the incumbent
    /// ([`AgentConfig::guard_pool`](super::AgentConfig::guard_pool); zero otherwise). Not in
    /// the serde form, as [`AgentState::succeeded`]: pearl-host's model format version 8 saves
    /// it beside the incumbent.
    #[cfg_attr(feature = "serde", serde(skip))]
    pub guard_record: GuardRecord,
}

/// Validation episodes of the guard's incumbent, pooled over the evaluations since it became
/// the incumbent ([`AgentConfig::guard_pool`](super::AgentConfig::guard_pool)).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct GuardRecord {
    /// Validation episodes that succeeded.
    pub successes: u32,
    /// Validation episodes played (at least `successes`; both saturate at `u32::MAX`).
    pub episodes: u32,
}

impl GuardRecord {
    /// Adds `successes` of `episodes` more validation episodes.
    pub fn add(&mut self, successes: u32, episodes: u32) {
        self.successes = self.successes.saturating_add(successes);
        self.episodes = self.episodes.saturating_add(episodes);
    }

    /// Whether `successes` of `episodes` is a success rate at least this record's (true for an
    /// empty record); exact, in integers.
    pub fn is_matched_by(&self, successes: u32, episodes: u32) -> bool {
        u64::from(successes) * u64::from(self.episodes)
            >= u64::from(self.successes) * u64::from(episodes)
    }

    /// Whether the record is possible: no more successes than episodes.
    pub fn is_valid(&self) -> bool {
        self.successes <= self.episodes
    }
}

/// What [`Agent::run`](super::Agent::run) reports.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Event {
    /// A training episode ended (its 1-based number).
    Episode(u32, EpisodeStats),
    /// A greedy evaluation after that many training episodes.
    Eval(u32, EvalStats),
    /// A refinement phase after that many training episodes.
    Refine(u32, RefineReport),
}
