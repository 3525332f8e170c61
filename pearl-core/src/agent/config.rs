//! The agent's configuration: [`AgentConfig`] (paper tables 1–2; docs/algorithm.md §5) and the
//! enums of its choices.

use crate::apt::Sampling;
use crate::cluster::ThresholdSchedule;
use crate::refine::Dispersion;
use crate::space::MAX_ACTIONS;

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

impl BetaMode {
    /// The three schedules.
    pub const ALL: [BetaMode; 3] = [BetaMode::TdToV, BetaMode::Td, BetaMode::V];

    /// The name used in files and on the command line (the serde and clap name).
    pub const fn name(self) -> &'static str {
        match self {
            BetaMode::TdToV => "td-to-v",
            BetaMode::Td => "td",
            BetaMode::V => "v",
        }
    }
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
    /// ([`crate::stats::IntervalStates`]). Needs [`AgentStorage::interval_states`](super::AgentStorage::interval_states).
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
    /// table goes on learning. Needs [`AgentStorage::memo_frozen`](super::AgentStorage::memo_frozen) as long as the memo.
    Frozen,
}

/// What the agent does with a NaN or infinite reward or observation value from the environment.
///
/// Whatever the choice, a *finite* reward or observation value beyond ±[`f32::MAX`] (the `f32`
/// range, about 3.4e38) is saturated to it and counted in [`InputCounts::saturated`](super::InputCounts::saturated), and the
/// TD arithmetic saturates at the value type's range ([`Value`](crate::math::Value)), counted in
/// [`InputCounts::saturated_updates`](super::InputCounts::saturated_updates); so the learner never holds an infinite or NaN Q value.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "kebab-case"))]
pub enum NonFinite {
    /// The episode stops and the call returns an [`EnvFault`](super::EnvFault) naming the episode, the step and
    /// the value (default).
    #[default]
    Error,
    /// The value is clamped (±∞ to ±[`f32::MAX`], NaN to 0) and counted in
    /// [`InputCounts::nonfinite`](super::InputCounts::nonfinite).
    Clamp,
}

impl NonFinite {
    /// `true` for the default ([`NonFinite::Error`]).
    pub fn is_default(&self) -> bool {
        *self == NonFinite::Error
    }
}

/// The TD target of an abstract transition whose last primitive step left the concrete state
/// unchanged (a move into a wall: the macro-action stops there, and a greedy policy, which
/// decides on the abstract state alone, repeats it until the horizon).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "kebab-case"))]
pub enum StuckTarget {
    /// The ordinary target R̄ + γ·max Q(s̄', ·) (paper and reference; default).
    #[default]
    Bootstrap,
    /// The value of repeating the stuck step for ever: R̄ + γ_boot·r/(1 − γ), with `r` the stuck
    /// step's reward and no bootstrap from Q (what the greedy policy earns there; with γ = 1 the
    /// ordinary target).
    Repeat,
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
    /// The Q value every abstract (state, action) pair starts with (default 0, the paper's and
    /// the reference's). Children of a split copy their parent's values whatever this is. A
    /// value below the returns an untried action would earn keeps the greedy choice off untried
    /// actions (with 0, every untried action beats every tried one whose returns are negative).
    pub q_init: f64,
    /// The TD step size's decay per training episode: training episode `e` (0-based) learns
    /// with `max(alpha · alpha_decay^e, alpha_min)` (default 1: the constant `alpha`). The
    /// statistics' concrete one-step table (δ̂, paper eq. 2) keeps the constant `alpha`.
    pub alpha_decay: f64,
    /// Floor of the decayed step size (unused while `alpha_decay` is 1).
    pub alpha_min: f64,
    /// The TD target after a step that left the concrete state unchanged (default
    /// [`StuckTarget::Bootstrap`]).
    pub stuck_target: StuckTarget,
    /// In greedy episodes (evaluation), the decision right after a step that left the concrete
    /// state unchanged takes one uniformly random primitive action instead of the leaf's greedy
    /// one: a label uniform over the action space, each of its parameters uniform in its bounds
    /// (an integer parameter uniform over the integers in them), drawn from the policy stream;
    /// then the agent decides again (default `false`: the reference's greedy policy, which
    /// decides on the abstract state alone and repeats a move into a wall until the horizon).
    /// Training episodes themselves are unchanged; the evaluation's success rate, which sets
    /// the next refinement's fraction, is the one measured with the escape.
    pub stuck_escape: bool,
    /// In greedy episodes (evaluation), the probability that a decision takes one uniformly
    /// random primitive action (as [`AgentConfig::stuck_escape`]'s) instead of the leaf's
    /// greedy one, the evaluation ε of DQN's Atari protocol; drawn from the policy stream only
    /// when above 0 (default 0: the reference's greedy policy). Training episodes themselves are
    /// unchanged (the evaluation's success rate still sets the next refinement's fraction).
    pub eval_epsilon: f64,
    /// In greedy episodes (evaluation), a loop breaker: a greedy decision in an abstract state
    /// that was one of the last `loop_escape` greedy decisions' states takes one uniformly
    /// random primitive action instead (as [`AgentConfig::stuck_escape`]'s) and forgets those
    /// states; at most [`MAX_LOOP_ESCAPE`] (default 0: off, the reference's greedy policy).
    /// Training episodes themselves are unchanged.
    pub loop_escape: u8,
    /// In greedy episodes (evaluation), the arg-max ranges over the leaf's *tried* abstract
    /// actions only, those whose Q differs from [`AgentConfig::q_init`], when the leaf has one;
    /// a leaf with none keeps the plain arg-max ([`crate::abstraction::Abstraction::greedy_tried`]).
    /// Training's ε-greedy is unchanged, so an optimistic `q_init` still drives exploration, but
    /// the evaluated (and exported) policy plays what it has evidence for instead of an
    /// untried action that only the optimism makes look best. "Tried" is read off the value:
    /// a pair updated by exactly nothing, and an action child that copied an untried parent,
    /// count as untried (default `false`: the reference's greedy policy).
    pub greedy_tried: bool,
    /// The TD step size of each abstract (state, action) pair falls with its own updates: the
    /// `n`-th update of a pair learns with `max(1/n, α)`, α the episode's step size
    /// ([`AgentConfig::alpha_at`]), so a pair's first updates average its targets (the first
    /// one replaces the initial value) before the constant step takes over. A pair made by a
    /// split starts its count afresh (its Q is still copied from the parent). With λ > 0 every
    /// traced pair learns with its own step, `min(step · e, 1)` of the TD error for trace `e`
    /// ([`crate::td::Traces::step_each`]). Needs
    /// [`AgentStorage::visits`](super::AgentStorage::visits) as long as the Q values
    /// (default `false`: the constant step of the paper and the reference).
    pub alpha_visits: bool,
    /// Training's exploratory decisions (probability ε) take a uniformly random label, then
    /// among that label's abstract actions of the state one with the fewest updates (uniform
    /// among ties) instead of a uniformly random one: every pair is tried before any is tried
    /// twice. Counts the updates as [`AgentConfig::alpha_visits`] does, in
    /// [`AgentStorage::visits`](super::AgentStorage::visits) (default `false`: uniform
    /// exploration, the paper's and the reference's).
    pub explore_visits: bool,
    /// Action parameters that no bisection cuts, initial or refining: bit `j` of entry `l`
    /// freezes parameter `j` of label `l` (the agent's [`crate::tree::SplitRule::frozen_params`],
    /// [`crate::apt::AptForest::freeze_params`]). Meant
    /// for a parameter the environment ignores (Soccer's kick-to `y`, which upstream
    /// gym-goal's `kick_to` never reads), whose bisections would only multiply identical
    /// abstract actions (default all zero: every parameter is cut, as in the paper and the
    /// reference).
    pub frozen_params: [u8; MAX_ACTIONS],
    /// An optimism bonus in the TD target, in reward units: the bootstrap is
    /// `max_ā′ [Q(s̄′, ā′) + bootstrap_bonus / √n(s̄′, ā′)]` over the next state's abstract
    /// actions, `n` a pair's update count; a pair not updated yet (`n = 0`) counts with its Q
    /// alone. So a successor's value is read optimistically while its pairs have few updates,
    /// and the reading tends to the plain `max Q` as they accumulate. Only the TD target
    /// changes: the greedy choice and the refinement statistics (δ̂ against the snapshot) do
    /// not. Counts the updates as [`AgentConfig::alpha_visits`] does, in
    /// [`AgentStorage::visits`](super::AgentStorage::visits) (default `0.0`: the plain
    /// `max Q` of the paper and the reference). Meant to be finite and not negative; the host
    /// validates it. [`AgentConfig::bootstrap_bonus_fade`] can fade it out over training.
    pub bootstrap_bonus: f64,
    /// Training episodes `[start, end]` (0-based) over which [`AgentConfig::bootstrap_bonus`]
    /// fades: the whole bonus up to episode `start`, then falling linearly to 0 at episode
    /// `end`, and 0 from there on ([`AgentConfig::bootstrap_bonus_at`]). A bonus that helps
    /// early keeps biasing the values of a long run, whose new split children count their
    /// updates afresh; the fade ends that (default `[u32::MAX, u32::MAX]`: never fades).
    pub bootstrap_bonus_fade: [u32; 2],
    /// Greedy episodes play the arg-max of an average of Q instead of Q itself: after every
    /// training episode each pair's average `Q̄` moves by this fraction of the way to its Q,
    /// `Q̄ ← Q̄ + greedy_average · (Q − Q̄)` (an exponential moving average over about
    /// `1 / greedy_average` episodes, Polyak–Ruppert averaging of the iterates), and a pair a
    /// split makes starts at its Q. Training, its ε-greedy choices and the TD targets still use
    /// Q; [`Agent::evaluate`](super::Agent::evaluate),
    /// [`Agent::greedy_episode`](super::Agent::greedy_episode) and an exported policy
    /// ([`Agent::greedy_values`](super::Agent::greedy_values)) use `Q̄`, so a few
    /// late TD updates can no longer flip a leaf's greedy choice. Kept in
    /// [`AgentStorage::q_average`](super::AgentStorage::q_average) (default `0.0`: the greedy
    /// policy is the arg-max of Q, the paper's and the reference's). Meant to be in `(0, 1]`
    /// when on (`1` keeps `Q̄ = Q` after each episode); the host validates it.
    pub greedy_average: f64,
    /// A refinement phase splits nothing, no state and no action, until a training episode has
    /// succeeded ([`AgentState::succeeded`](super::AgentState::succeeded)); the rest of the
    /// phase (β schedule, statistics emptied, new snapshot) happens as usual. Before the first
    /// success the TD errors carry no news of the task, only of step costs and walls, and the
    /// splits they select crowd the states the agent happens to visit (in Office, around the
    /// start), which shortens each macro-action and keeps the random walk there (default
    /// `false`: refinement from the first phase on, the paper's and the reference's).
    pub refine_after_success: bool,
    /// Greedy episodes play a guarded policy: the incumbent, values per APT slot kept in
    /// [`AgentStorage::q_guard`](super::AgentStorage::q_guard), which a new candidate replaces
    /// only when it does at least as well. At each [`Agent::evaluate`](super::Agent::evaluate)
    /// the candidate (the values the greedy policy would play without the guard: `Q̄` under
    /// [`AgentConfig::greedy_average`], Q otherwise) and the incumbent each play
    /// `guard_episodes` greedy validation episodes from the same draws (two streams seeded by
    /// one draw from the evaluation's policy stream; no learning); the candidate becomes the
    /// incumbent when it succeeds in at least as many, and the evaluation's episodes then play
    /// the incumbent. The first evaluation's candidate is the first incumbent. A split's new
    /// pairs take the incumbent values of the pairs they copy, so a split leaves the incumbent
    /// policy, as a map from states to actions, as it was. [`Agent::greedy_episode`](super::Agent::greedy_episode)
    /// and an exported policy ([`Agent::greedy_values`](super::Agent::greedy_values)) play the
    /// incumbent once there is one. The validation episodes are environment interaction that
    /// no learning sees: `2 · guard_episodes` greedy episodes per evaluation (default `0`: no
    /// guard, the greedy policy is the current one, the paper's and the reference's).
    pub guard_episodes: u32,
    /// Under [`AgentConfig::guard_episodes`], judge the incumbent by all its validation
    /// episodes since it became the incumbent, not by this evaluation's alone: its validation
    /// episodes at every evaluation are added to a record
    /// ([`AgentState::guard_record`](super::AgentState::guard_record)), and the candidate
    /// becomes the incumbent when its success rate over its `guard_episodes` validation episodes
    /// is at least the record's (then the record starts afresh with the candidate's episodes).
    /// The incumbent does not change between evaluations (a split leaves it as it was), so its
    /// record estimates one success rate, and it grows more precise with every evaluation the
    /// incumbent survives; a comparison of 50 episodes against 50 lets a worse candidate through
    /// whenever the incumbent's 50 happen to be low. No more episodes are played (default
    /// `false`: this evaluation's episodes against each other).
    pub guard_pool: bool,
}

/// The largest [`AgentConfig::loop_escape`] window.
pub const MAX_LOOP_ESCAPE: u8 = 16;

impl AgentConfig {
    /// Whether the agent counts each pair's updates in
    /// [`AgentStorage::visits`](super::AgentStorage::visits):
    /// [`AgentConfig::alpha_visits`], [`AgentConfig::explore_visits`] or a positive
    /// [`AgentConfig::bootstrap_bonus`].
    pub const fn counts_visits(&self) -> bool {
        self.alpha_visits || self.explore_visits || self.bootstrap_bonus > 0.0
    }

    /// Whether the agent keeps the average `Q̄` of [`AgentConfig::greedy_average`] in
    /// [`AgentStorage::q_average`](super::AgentStorage::q_average): a positive
    /// `greedy_average`.
    pub const fn averages_q(&self) -> bool {
        self.greedy_average > 0.0
    }

    /// Whether the greedy policy is guarded ([`AgentConfig::guard_episodes`] positive): the
    /// agent keeps the incumbent's values in
    /// [`AgentStorage::q_guard`](super::AgentStorage::q_guard).
    pub const fn guards_policy(&self) -> bool {
        self.guard_episodes > 0
    }

    /// The bootstrap bonus of training episode `episode` (0-based;
    /// [`AgentConfig::bootstrap_bonus_fade`]): exactly `bootstrap_bonus` up to episode `start`,
    /// `bootstrap_bonus · (end − episode) / (end − start)` between, 0 from episode `end` on.
    pub fn bootstrap_bonus_at(&self, episode: u32) -> f64 {
        let [start, end] = self.bootstrap_bonus_fade;
        if episode <= start {
            self.bootstrap_bonus
        } else if episode >= end {
            0.0
        } else {
            // start < episode < end: neither difference is 0 or wraps.
            self.bootstrap_bonus * (f64::from(end - episode) / f64::from(end - start))
        }
    }

    /// The TD step size of training episode `episode` (0-based; [`AgentConfig::alpha_decay`]):
    /// exactly `alpha` while `alpha_decay` is 1, else `max(alpha · alpha_decay^episode,
    /// alpha_min)`.
    pub fn alpha_at(&self, episode: u32) -> f64 {
        if self.alpha_decay == 1.0 {
            return self.alpha;
        }
        let a = self.alpha * crate::math::pow(self.alpha_decay, f64::from(episode));
        if a > self.alpha_min {
            a
        } else {
            self.alpha_min
        }
    }

    /// The paper's shared defaults with the given α, γ, λ and ε decay: ε 1 → 0.05,
    /// n_refine 100, evaluations of 100 episodes every 100, β 1 → 0.15 by 0.02, uniform, k caps
    /// 5/5, 2 variables per split, 3 clusters, uniform parameter draws, horizon 400; Q starts
    /// at 0 and α is constant.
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
            q_init: 0.0,
            alpha_decay: 1.0,
            alpha_min: 0.0,
            stuck_target: StuckTarget::Bootstrap,
            stuck_escape: false,
            eval_epsilon: 0.0,
            loop_escape: 0,
            greedy_tried: false,
            alpha_visits: false,
            explore_visits: false,
            bootstrap_bonus: 0.0,
            bootstrap_bonus_fade: [u32::MAX, u32::MAX],
            greedy_average: 0.0,
            refine_after_success: false,
            guard_episodes: 0,
            guard_pool: false,
            frozen_params: [0; MAX_ACTIONS],
        }
    }
}
