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
//!
//! # Layout of this module
//!
//! - `config`: [`AgentConfig`] and the enums of its choices ([`Variant`], [`BetaMode`],
//!   [`Bootstrap`], [`Kernel`], [`ClusterValue`], [`ClusterPoints`], [`ConcreteQ`],
//!   [`NonFinite`]).
//! - `storage`: the borrowed arenas ([`AgentStorage`], [`FlexStorage`]), their sizes from a
//!   configuration ([`Capacity`], [`StorageSizes`], [`FEATURES_PER_SAMPLE`]) and
//!   [`AgentError`].
//! - `report`: what the loop hands out and saves: [`EpisodeStats`], [`EvalStats`],
//!   [`RefineReport`], [`FlexReport`], [`PointCounts`], [`Event`], [`EnvFault`],
//!   [`InputCounts`], the trial's [`Streams`] and the resumable [`AgentState`] (with the
//!   guard's [`GuardRecord`]).
//! - this file: the [`Agent`] itself: construction and restore, the episode loop (acting,
//!   TD(λ), statistics), evaluation, the refinement phase and [`Agent::run`].
//! - `flexible`: the flexible split of one state (docs/algorithm.md §3.4): its points and their
//!   J values, the Ward cut and merge, the SVM, the split; an `impl Agent` block, since it works
//!   on the agent's private arenas, statistics stream and counters.

mod config;
mod flexible;
#[cfg(any(test, feature = "alloc"))]
mod owned;
mod report;
mod storage;
#[cfg(test)]
mod tests;

pub use config::{
    AgentConfig, BetaMode, Bootstrap, ClusterPoints, ClusterValue, ConcreteQ, Kernel,
    MAX_LOOP_ESCAPE, NonFinite, StuckTarget, Variant,
};
#[cfg(any(test, feature = "alloc"))]
pub use owned::OwnedStorage;
pub use report::{
    AgentState, EnvFault, EpisodeStats, EvalStats, Event, FaultPhase, FaultSource, FlexReport,
    GuardRecord, InputCounts, PointCounts, RefineReport, Streams,
};
pub use storage::{
    AgentError, AgentStorage, Capacity, FEATURES_PER_SAMPLE, FlexStorage, StorageSizes,
};
use storage::{check_optional_storage, check_per_slot, check_stat_sizes};

use crate::abstraction::{Abstraction, Storage};
use crate::apt::ActionId;
use crate::env::Env;
use crate::math::{self, Value};
use crate::refine::{self, ActionCandidate, SelectConfig, StateCandidate};
use crate::rng::Pcg32;
use crate::space::{Action, ActionSpace, MAX_STATE_VARS, ParamKind};
use crate::stats::{
    ConcreteMemo, IntervalStates, LeafStats, MemoSlot, PairStats, Sample, SamplePool,
    reference_concrete_step, state_key,
};
use crate::svm::{LinearClassifier, RffClassifier};
use crate::td::Traces;
use crate::tree::{
    Children, MAX_AXIS_VARS, Midpoint, NodeId, RefineError, RestoreError, SplitRule,
};

pub use crate::abstraction::UsedCounts;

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
    visits: &'a mut [u32],
    /// [`AgentConfig::greedy_average`]: the average `Q̄` of each used APT slot (slots are
    /// only added, by construction and refinement, which fill them).
    q_average: &'a mut [V],
    /// A training episode has succeeded (AgentConfig::refine_after_success).
    succeeded: bool,
    /// [`AgentConfig::guard_episodes`]: the incumbent greedy policy's value of each used APT
    /// slot, once `guard_set`.
    q_guard: &'a mut [V],
    /// The guard has an incumbent (an evaluation has run).
    guard_set: bool,
    /// [`AgentConfig::guard_pool`]: the incumbent's validation episodes so far.
    guard_record: GuardRecord,
}

/// The largest reward or observation magnitude that enters the learner (the `f32` range).
const INPUT_LIMIT: f64 = f32::MAX as f64;

/// The entries of a per-slot buffer (`values`, indexed by [`ActionId`]) for the used APT slots
/// of `abs`; empty when the buffer is shorter.
fn used_slots<'s, V: Value>(abs: &Abstraction<'_, V>, values: &'s [V]) -> &'s [V] {
    values.get(..abs.apts().len()).unwrap_or_default()
}

/// Exchanges Q and `values` (a per-slot buffer) in the used APT slots of `abs`: a second call
/// undoes the first. Nothing when the buffer is shorter.
fn exchange_with_q<V: Value>(abs: &mut Abstraction<'_, V>, values: &mut [V]) {
    let n = abs.apts().len();
    if let (Some(q), Some(v)) = (abs.q_values_mut().get_mut(..n), values.get_mut(..n)) {
        q.swap_with_slice(v);
    }
}

/// The update count of pair `a` (0 beyond the counts).
fn count_of(visits: &[u32], a: ActionId) -> u32 {
    visits.get(a.index()).copied().unwrap_or(0)
}

/// [`AgentConfig::alpha_visits`]: the step of pair `a` after `visits[a]` updates,
/// `max(1/n, alpha)` (`alpha` for a pair not counted yet or beyond the counts).
fn visit_step<V: Value>(visits: &[u32], a: ActionId, alpha: f64) -> V {
    let n = count_of(visits, a);
    let inv = if n == 0 { 0.0 } else { 1.0 / f64::from(n) };
    V::from_f64(if inv > alpha { inv } else { alpha })
}

/// [`AgentConfig::bootstrap_bonus`]: the bootstrap of a TD target into `leaf`,
/// `max_ā [Q(ā) + bonus / √n(ā)]` over its abstract actions, `n(ā)` the update count of
/// `visits` (a pair with none counts with its Q alone); [`Abstraction::max_q`]'s 0 when `leaf`
/// has no actions.
fn optimistic_max<V: Value>(
    abs: &Abstraction<'_, V>,
    visits: &[u32],
    leaf: NodeId,
    bonus: f64,
) -> V {
    let mut best: Option<f64> = None;
    for a in abs.actions(leaf) {
        let n = count_of(visits, a);
        let q = f64::from(abs.q(a).to_f32());
        let v = if n == 0 {
            q
        } else {
            q + bonus / math::sqrt(f64::from(n))
        };
        if best.is_none_or(|b| v > b) {
            best = Some(v);
        }
    }
    best.map_or(V::ZERO, V::from_f64)
}

/// [`AgentConfig::explore_visits`]: a uniformly random label, then among that label's abstract
/// actions of `leaf` one with the fewest updates (uniform among ties): one draw for the label
/// and one for the tie, as [`Abstraction::random_action`] draws.
fn least_visited_action<V: Value>(
    abs: &Abstraction<'_, V>,
    visits: &[u32],
    leaf: NodeId,
    rng: &mut Pcg32,
) -> Option<ActionId> {
    if !abs.tree().is_leaf(leaf) {
        return None;
    }
    let label = rng.below(abs.num_labels() as u32) as u8;
    let (mut fewest, mut ties) = (u32::MAX, 0u32);
    for a in abs.actions_of_label(leaf, label) {
        let n = count_of(visits, a);
        if n < fewest {
            (fewest, ties) = (n, 1);
        } else if n == fewest {
            ties += 1;
        }
    }
    if ties == 0 {
        return None;
    }
    let k = rng.below(ties);
    abs.actions_of_label(leaf, label)
        .filter(|&a| count_of(visits, a) == fewest)
        .nth(k as usize)
}

/// The concrete state as `f32`, and how many variables it has.
pub(crate) fn to_f32(obs: &[f64]) -> ([f32; MAX_STATE_VARS], usize) {
    let mut s = [0.0f32; MAX_STATE_VARS];
    let n = obs.len().min(MAX_STATE_VARS);
    for (d, &x) in s.iter_mut().zip(obs.iter()) {
        *d = x as f32;
    }
    (s, n)
}

/// A uniformly random primitive action of `space` ([`AgentConfig::stuck_escape`]): the label
/// uniform, then each of its parameters in order, a real one uniform in `[low, high)`, an integer
/// one uniform over the integers in `[low, high]` (the lower bound when there is none).
pub fn uniform_action(space: &ActionSpace, rng: &mut Pcg32) -> Action {
    let k = u32::try_from(space.len()).unwrap_or(u32::MAX).max(1);
    // Cannot truncate: below(k) < k <= MAX_ACTIONS <= 256.
    let label = rng.below(k) as u8;
    let mut out = Action::new(label);
    if let Some(spec) = space.get(label) {
        for (d, p) in out.params.iter_mut().zip(spec.params.iter()) {
            *d = match p.kind {
                ParamKind::Real => rng.uniform(p.low, p.high),
                ParamKind::Integer => {
                    let first = math::ceil(p.low);
                    let last = math::floor(p.high);
                    if last > first {
                        // Cannot truncate: the count is clamped to 2^31.
                        let count = (last - first + 1.0).min(2_147_483_648.0) as u32;
                        first + f64::from(rng.below(count))
                    } else {
                        first.min(p.high).max(p.low)
                    }
                }
            };
        }
    }
    out
}

impl<'a, V: Value> Agent<'a, V> {
    /// An agent with the initial abstraction: the state variables of `initial_split` bisected
    /// once (each inner slice one round, docs/algorithm.md §5) and every abstract action bisected
    /// `action_bisections` times; every Q value is [`AgentConfig::q_init`].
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
        let start = AgentState {
            epsilon: cfg.epsilon_start,
            beta: match cfg.beta_mode {
                BetaMode::TdToV => cfg.beta_start,
                BetaMode::Td => 1.0,
                BetaMode::V => 0.0,
            },
            last_success: 0.0,
            episodes: 0,
            full_events: 0,
            flex_report: FlexReport::default(),
            rng: Pcg32::from_seed_stream(seed, 0),
            stats_rng: Pcg32::from_seed_stream(seed, 2),
            at_boundary: true,
            succeeded: false,
            guard_set: false,
            guard_record: GuardRecord::default(),
        };
        let q_init = cfg.q_init;
        Self::assemble(cfg, storage, start, false, |abstraction, rule| {
            let mut abs = Abstraction::with_rule(
                env.observation_space(),
                env.action_space(),
                abstraction,
                rule,
            )
            .map_err(AgentError::New)?;
            abs.initial_split(initial_split, action_bisections)
                .map_err(AgentError::Initial)?;
            if q_init != 0.0 {
                let v = V::from_f64(q_init);
                for q in abs.q_values_mut() {
                    *q = v;
                }
            }
            Ok(abs)
        })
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
            succeeded: self.succeeded,
            guard_set: self.guard_set,
            guard_record: self.guard_record,
        }
    }

    /// The concrete-Q memo's slots (they persist across refinement intervals: save them with
    /// the state and lend them back, same count, to [`Agent::restore`]).
    pub fn memo_slots(&self) -> &[MemoSlot] {
        self.memo.slots()
    }

    /// The update count of every APT slot when the configuration counts them
    /// ([`AgentConfig::counts_visits`]; empty otherwise): save them with the state and lend
    /// them back to [`Agent::restore`].
    pub fn visits(&self) -> &[u32] {
        if self.cfg.counts_visits() {
            self.visits
        } else {
            &[]
        }
    }

    /// An agent around restored arenas: `storage.abstraction` holds the saved SPA-CAT nodes,
    /// classifiers, APT nodes and Q values in its first `used` slots, `storage.memo` the
    /// saved memo slots and `storage.visits` the saved update counts
    /// ([`AgentConfig::counts_visits`]); `state` is what [`Agent::state`] returned.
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
        if !state.guard_record.is_valid() {
            return Err(AgentError::Restore(RestoreError::Value("guard_record")));
        }
        Self::assemble(cfg, storage, state.clone(), true, |abstraction, rule| {
            Abstraction::from_parts(
                env.observation_space(),
                env.action_space(),
                abstraction,
                used,
                rule,
            )
            .map_err(AgentError::Restore)
        })
    }

    /// The one place an agent is put together, for [`Agent::new`] and [`Agent::restore`]:
    /// checks the storage against `cfg`, builds the abstraction with `build` (under the
    /// configuration's split rule), and starts from `state`'s scalars and generators with
    /// empty statistics and a fresh Q snapshot. `restored` keeps the memo's saved slots
    /// (otherwise they are cleared).
    fn assemble(
        cfg: AgentConfig,
        storage: AgentStorage<'a, V>,
        state: AgentState,
        restored: bool,
        build: impl FnOnce(Storage<'a, V>, SplitRule) -> Result<Abstraction<'a, V>, AgentError>,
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
            visits,
            q_average,
            q_guard,
        } = storage;
        check_optional_storage(&cfg, memo.len(), memo_frozen.len(), interval_states.len())?;
        check_per_slot(cfg.counts_visits(), &abstraction, visits.len(), "visits")?;
        check_per_slot(cfg.averages_q(), &abstraction, q_average.len(), "q_average")?;
        check_per_slot(cfg.guards_policy(), &abstraction, q_guard.len(), "q_guard")?;
        if !restored {
            visits.fill(0);
        }
        check_stat_sizes(
            &abstraction,
            snapshot.len(),
            pair_stats.len(),
            leaf_stats.len(),
        )?;
        let rule = SplitRule::new(cfg.min_width as f32, Midpoint::Exact)
            .with_frozen_params(cfg.frozen_params);
        let abs = build(abstraction, rule)?;
        let traces = Traces::new(traces, V::from_f32(crate::td::F32_THRESHOLD))
            .map_err(|_| AgentError::StorageTooSmall("traces"))?;
        let per_leaf = samples_per_state.min(samples.len());
        let AgentState {
            epsilon,
            beta,
            last_success,
            episodes,
            full_events,
            flex_report,
            rng,
            stats_rng,
            at_boundary: _,
            succeeded,
            guard_set,
            guard_record,
        } = state;
        let mut agent = Agent {
            cfg,
            abs,
            snapshot,
            traces,
            pairs: PairStats::new(pair_stats),
            leaves: LeafStats::new(leaf_stats),
            pool: SamplePool::new(samples, sample_refs, per_leaf),
            memo: if restored {
                ConcreteMemo::from_slots(memo)
            } else {
                ConcreteMemo::new(memo)
            },
            memo_frozen: ConcreteMemo::new(memo_frozen),
            points: IntervalStates::new(interval_states),
            state_sel: state_candidates,
            action_sel: action_candidates,
            flex,
            clf: LinearClassifier::EMPTY,
            rff_clf: RffClassifier::EMPTY,
            flex_report,
            rng,
            stats_rng,
            epsilon,
            beta,
            last_success,
            episodes,
            full_events,
            at_boundary: true,
            inputs: InputCounts::default(),
            splits_subsampled: 0,
            points_dropped: 0,
            visits,
            q_average,
            succeeded,
            q_guard,
            guard_set,
            guard_record,
        };
        if !restored {
            // A restored agent's storage holds the saved averages of its used slots.
            agent.fill_q_average(0);
        }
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

    /// [`AgentConfig::greedy_average`]: the used slots from `first` on (a split's new pairs,
    /// or every pair of a new agent) start their average at their Q.
    fn fill_q_average(&mut self, first: usize) {
        if !self.cfg.averages_q() {
            return;
        }
        let used = self.abs.apts().len();
        if let (Some(dst), Some(src)) = (
            self.q_average.get_mut(first..used),
            self.abs.q_values().get(first..used),
        ) {
            dst.copy_from_slice(src);
        }
    }

    /// [`AgentConfig::greedy_average`], after a training episode: `Q̄ ← Q̄ + τ · (Q − Q̄)`.
    /// Nothing when the agent does not average.
    fn update_q_average(&mut self) {
        if !self.cfg.averages_q() {
            return;
        }
        let tau = V::from_f64(self.cfg.greedy_average);
        let used = self.abs.apts().len();
        let q = self.abs.q_values();
        for (avg, &v) in self.q_average.iter_mut().zip(q.iter()).take(used) {
            *avg = avg.add(tau.mul(v.sub(*avg)));
        }
    }

    /// Exchanges Q and its average `Q̄` in the used slots ([`AgentConfig::greedy_average`]);
    /// a second call undoes the first. Nothing when the agent does not average.
    fn swap_q_average(&mut self) {
        if self.cfg.averages_q() {
            exchange_with_q(&mut self.abs, self.q_average);
        }
    }

    /// The average `Q̄` of every used APT slot when the configuration keeps one
    /// ([`AgentConfig::greedy_average`]; empty otherwise): save it with the state and lend it
    /// back to [`Agent::restore`] in [`AgentStorage::q_average`].
    pub fn q_average(&self) -> &[V] {
        if self.cfg.averages_q() {
            used_slots(&self.abs, self.q_average)
        } else {
            &[]
        }
    }

    /// The values the greedy policy plays, one per used APT slot: the incumbent's under
    /// [`AgentConfig::guard_episodes`] once there is one ([`Agent::q_guard`]), else the average
    /// `Q̄` under [`AgentConfig::greedy_average`], else Q itself. For whatever reads the greedy
    /// choice off the agent (an exported policy: [`Abstraction::greedy_first_in`]).
    pub fn greedy_values(&self) -> &[V] {
        if self.plays_incumbent() {
            self.q_guard()
        } else {
            self.candidate_values()
        }
    }

    /// The values the greedy policy would play without [`AgentConfig::guard_episodes`]: `Q̄`
    /// under [`AgentConfig::greedy_average`], Q otherwise (the guard's candidate).
    fn candidate_values(&self) -> &[V] {
        if self.cfg.averages_q() {
            self.q_average()
        } else {
            self.abs.q_values()
        }
    }

    /// The incumbent greedy policy's value of every used APT slot under
    /// [`AgentConfig::guard_episodes`] (empty otherwise; meaningful once
    /// [`AgentState::guard_set`]): save it with the state and lend it back to
    /// [`Agent::restore`] in [`AgentStorage::q_guard`].
    pub fn q_guard(&self) -> &[V] {
        if self.cfg.guards_policy() {
            used_slots(&self.abs, self.q_guard)
        } else {
            &[]
        }
    }

    /// The greedy policy plays the incumbent ([`AgentConfig::guard_episodes`], and an
    /// evaluation has set one).
    fn plays_incumbent(&self) -> bool {
        self.guard_set && self.cfg.guards_policy()
    }

    /// Exchanges Q and the incumbent's values in the used slots
    /// ([`AgentConfig::guard_episodes`]); a second call undoes the first.
    fn swap_q_guard(&mut self) {
        exchange_with_q(&mut self.abs, self.q_guard);
    }

    /// Puts the values the greedy policy plays into Q (the incumbent once the guard has one,
    /// else `Q̄` when averaging); a second call undoes the first.
    fn swap_greedy(&mut self) {
        if self.plays_incumbent() {
            self.swap_q_guard();
        } else {
            self.swap_q_average();
        }
    }

    /// The guard's candidate (the values [`Agent::candidate_values`]) becomes the incumbent.
    fn adopt_candidate(&mut self) {
        let n = self.abs.apts().len();
        let src = if self.cfg.averages_q() {
            self.q_average.get(..n)
        } else {
            self.abs.q_values().get(..n)
        };
        if let (Some(dst), Some(src)) = (self.q_guard.get_mut(..n), src) {
            dst.copy_from_slice(src);
        }
    }

    /// [`AgentConfig::guard_episodes`] greedy validation episodes of the values now in Q,
    /// from fresh generators seeded by `seed` (the same draws for the candidate and the
    /// incumbent); the successes. A fault ends the validation (its episodes so far count).
    fn validate<E: Env>(&mut self, env: &mut E, seed: u64) -> u32 {
        let mut env_rng = Pcg32::from_seed_stream(seed, 0);
        let mut policy_rng = Pcg32::from_seed_stream(seed, 1);
        let mut succ = 0u32;
        for _ in 0..self.cfg.guard_episodes {
            match self.episode(env, &mut env_rng, Some(&mut policy_rng)) {
                Ok(ep) => succ += u32::from(ep.success),
                Err(_) => break,
            }
        }
        succ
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

    /// One primitive step of `action`: the environment's step, its reward and observation as
    /// the learner takes them ([`Agent::bound_input`], [`Agent::observe`]), counted into `out`
    /// (steps, return, success).
    fn primitive_step<E: Env>(
        &mut self,
        env: &mut E,
        action: &Action,
        env_rng: &mut Pcg32,
        learn: bool,
        out: &mut EpisodeStats,
    ) -> Result<(crate::env::Step, f64, [f32; MAX_STATE_VARS], usize), EnvFault> {
        let step = env.step(action, env_rng);
        let at = out.steps.saturating_add(1);
        let r = self.bound_input(step.reward, learn, at, FaultSource::Reward)?;
        let (s2, n2) = self.observe(&step.obs, learn, at)?;
        out.steps += 1;
        out.ret += r;
        out.success |= step.info.success;
        Ok((step, r, s2, n2))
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
        let alpha_f = self.cfg.alpha_at(self.episodes);
        let alpha = V::from_f64(alpha_f);
        let gl = V::from_f64(self.cfg.gamma * self.cfg.lambda);
        let horizon = self.cfg.horizon;
        let mut done = false;
        // The last macro-action ended on a step that left the concrete state unchanged.
        let mut stuck = false;
        // The abstract states of the last greedy decisions (AgentConfig::loop_escape).
        let window = usize::from(self.cfg.loop_escape.min(MAX_LOOP_ESCAPE));
        let mut recent = [NodeId(u16::MAX); MAX_LOOP_ESCAPE as usize];
        let mut n_recent = 0usize;
        let mut next_recent = 0usize;
        while !done && out.steps < horizon {
            let mut looped = false;
            if window > 0 && !learn {
                if recent[..n_recent].contains(&leaf) {
                    looped = true;
                    n_recent = 0;
                    next_recent = 0;
                } else {
                    recent[next_recent] = leaf;
                    next_recent = (next_recent + 1) % window;
                    n_recent = (n_recent + 1).min(window);
                }
            }
            // ---- a greedy episode's escape from a stuck step (AgentConfig::stuck_escape)
            let eval_epsilon = self.cfg.eval_epsilon;
            if let Some(prng) = policy_rng.as_deref_mut()
                && (looped
                    || (stuck && self.cfg.stuck_escape)
                    || (eval_epsilon > 0.0 && prng.next_f64() < eval_epsilon))
            {
                let action = uniform_action(env.action_space(), prng);
                out.decisions += 1;
                let (step, _, s2, n2) =
                    self.primitive_step(env, &action, env_rng, learn, &mut out)?;
                done = step.done();
                stuck = !done
                    && state_key(s.get(..n).unwrap_or_default())
                        == state_key(s2.get(..n2).unwrap_or_default());
                s = s2;
                leaf = self.abs.state_of(s.get(..n).unwrap_or_default());
                continue;
            }
            // ---- choose an abstract action
            let chosen = match policy_rng.as_deref_mut() {
                Some(prng) if self.cfg.greedy_tried => {
                    self.abs
                        .greedy_tried(leaf, prng, V::from_f64(self.cfg.q_init))
                }
                Some(prng) => self.abs.greedy(leaf, prng),
                None => {
                    if self.rng.next_f64() < self.epsilon {
                        if self.cfg.explore_visits {
                            least_visited_action(&self.abs, self.visits, leaf, &mut self.rng)
                        } else {
                            self.abs.random_action(leaf, &mut self.rng)
                        }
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
            let mut stuck_reward: Option<f64> = None;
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
                let (step, r, s2, n2) =
                    self.primitive_step(env, &action, env_rng, learn, &mut out)?;
                next_leaf = self.abs.state_of(s2.get(..n2).unwrap_or_default());
                r_total += r;
                r_disc += disc * r;
                disc *= self.cfg.gamma;
                k += 1;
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
                if unchanged && !done {
                    stuck_reward = Some(r);
                }
                if done || out.steps >= horizon || unchanged || next_leaf != leaf {
                    break;
                }
            }
            stuck = stuck_reward.is_some();
            // ---- learn from the abstract transition
            if learn {
                let r_bar = if r_disc != 0.0 { r_disc } else { r_total };
                let g_boot = match self.cfg.bootstrap {
                    Bootstrap::Gamma => gamma,
                    Bootstrap::GammaK => V::from_f64(math::pow(self.cfg.gamma, f64::from(k))),
                };
                let rb = V::from_f64(r_bar);
                let delta = match stuck_reward {
                    Some(r_stuck)
                        if self.cfg.stuck_target == StuckTarget::Repeat
                            && !terminal
                            && self.cfg.gamma < 1.0 =>
                    {
                        // The greedy policy repeats the stuck step: its value is r/(1 − γ).
                        let repeat = V::from_f64(r_stuck / (1.0 - self.cfg.gamma));
                        crate::td::td_error(rb, g_boot, repeat, self.abs.q(a), false)
                    }
                    _ => {
                        let bonus = self.cfg.bootstrap_bonus_at(self.episodes);
                        let max_next = if bonus > 0.0 {
                            optimistic_max(&self.abs, self.visits, next_leaf, bonus)
                        } else {
                            self.abs.max_q(next_leaf)
                        };
                        crate::td::td_error(rb, g_boot, max_next, self.abs.q(a), terminal)
                    }
                };
                if self.cfg.counts_visits()
                    && let Some(n) = self.visits.get_mut(a.index())
                {
                    *n = n.saturating_add(1);
                }
                if self.cfg.alpha_visits {
                    let visits = &*self.visits;
                    self.traces
                        .step_each(self.abs.q_values_mut(), a, delta, gl, |x| {
                            visit_step(visits, x, alpha_f)
                        });
                } else {
                    self.traces
                        .step(self.abs.q_values_mut(), a, delta, alpha, gl);
                }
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
            self.succeeded |= out.success;
            self.update_q_average();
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

    /// One greedy episode without learning; ties and parameter draws from `policy_rng`. It
    /// plays the arg-max of `Q̄` under [`AgentConfig::greedy_average`], of Q otherwise.
    ///
    /// # Errors
    /// As [`Agent::train_episode`].
    pub fn greedy_episode<E: Env>(
        &mut self,
        env: &mut E,
        env_rng: &mut Pcg32,
        policy_rng: &mut Pcg32,
    ) -> Result<EpisodeStats, EnvFault> {
        self.swap_greedy();
        let out = self.episode(env, env_rng, Some(policy_rng));
        self.swap_greedy();
        out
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
        if self.cfg.guards_policy() {
            // AgentConfig::guard_episodes: the candidate against the incumbent, on the same
            // draws; the candidate is adopted when it succeeds at least as often.
            if !self.guard_set {
                self.adopt_candidate();
                self.guard_set = true;
            }
            let seed = policy_rng.next_u64();
            self.swap_q_average();
            let candidate = self.validate(env, seed);
            self.swap_q_average();
            self.swap_q_guard();
            let incumbent = self.validate(env, seed);
            self.swap_q_guard();
            let n = self.cfg.guard_episodes;
            let adopt = if self.cfg.guard_pool {
                // AgentConfig::guard_pool: against all the incumbent's validation episodes.
                self.guard_record.add(incumbent, n);
                self.guard_record.is_matched_by(candidate, n)
            } else {
                candidate >= incumbent
            };
            if adopt {
                self.adopt_candidate();
                if self.cfg.guard_pool {
                    self.guard_record = GuardRecord {
                        successes: candidate,
                        episodes: n,
                    };
                }
            }
        }
        // One exchange of Q and the values the greedy policy plays (Q̄ or the incumbent) for the
        // whole evaluation, undone before returning, a fault included.
        self.swap_greedy();
        let mut fault = None;
        for i in 0..episodes {
            match self.episode(env, env_rng, Some(&mut *policy_rng)) {
                Ok(ep) => {
                    succ += u32::from(ep.success);
                    total += ep.ret;
                }
                Err(mut f) => {
                    if let FaultPhase::Evaluation { episode, .. } = &mut f.phase {
                        *episode = i.saturating_add(1);
                    }
                    fault = Some(f);
                    break;
                }
            }
        }
        self.swap_greedy();
        if let Some(f) = fault {
            return Err(f);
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
    /// over; then β decays, the statistics are emptied and a new snapshot is taken. Under
    /// [`AgentConfig::refine_after_success`], before the first successful training episode,
    /// the refinement fraction is 0: nothing is selected or split.
    pub fn refine(&mut self) -> RefineReport {
        // The APT slots added from here on are this phase's new pairs.
        let apts_before = self.abs.apts().len();
        // AgentConfig::guard_episodes: the splits copy the incumbent's values with Q.
        if self.cfg.guards_policy() {
            let guard = core::mem::take(&mut self.q_guard);
            self.abs.lend_carried(guard);
        }
        let fraction = if self.cfg.refine_after_success && !self.succeeded {
            // AgentConfig::refine_after_success: nothing is selected before the first success.
            0.0
        } else {
            refine::refinement_fraction(self.epsilon, self.last_success)
        };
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
        self.fill_q_average(apts_before);
        if self.cfg.guards_policy() {
            self.q_guard = self.abs.take_carried();
        }
        self.at_boundary = true;
        report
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
