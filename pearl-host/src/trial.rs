//! One trial: the interface between the host (runner, files, plots) and the learner.
//!
//! [`run_trial`] is the only place that decides a trial's output: given the configuration and
//! the trial index (which is the seed, docs/algorithm.md §4), it returns the same [`TrialOutput`]
//! whatever runs beside it and on whichever thread.
//!
//! The learner is pearl-core's [`Agent`], on arenas from [`crate::learner`].

use std::fmt;
use std::ops::RangeInclusive;

use envs::any::{AnyEnv, DomainOptions};
use pearl_core::agent::{Agent, AgentConfig, EnvFault, Event, InputCounts, Streams, Variant};
use pearl_core::env::Env;

use crate::config::Config;
use crate::export::export_policy;
use crate::learner::{Capacity, OwnedStorage, StorageSizes};
use crate::model::ModelDump;

/// One training episode (docs/algorithm.md §4, "Per training episode").
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EpisodeRecord {
    /// 1-based training episode number.
    pub episode: u32,
    /// Undiscounted return of the episode (`episodic_return`).
    pub ret: f64,
    /// Whether the episode reached the goal.
    pub success: bool,
    /// Primitive steps taken (`episodic_length`).
    pub steps: u32,
    /// Abstract states (SPA-CAT leaves) at the end of the episode.
    pub abstract_states: u32,
    /// Abstract actions (APT leaves over all abstract states) at the end of the episode.
    pub abstract_actions: u32,
    /// ε used during the episode.
    pub epsilon: f64,
}

/// One greedy evaluation (docs/algorithm.md §4: every `eval_every` episodes, `eval_episodes` greedy
/// episodes with no learning).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EvalRecord {
    /// The training episode after which the evaluation ran.
    pub episode: u32,
    /// Fraction of greedy episodes that reached the goal.
    pub success_rate: f64,
    /// Mean undiscounted return of the greedy episodes.
    pub mean_return: f64,
}

/// Everything a trial produces.
#[derive(Clone, Debug, PartialEq)]
pub struct TrialOutput {
    /// One record per training episode, in order.
    pub episodes: Vec<EpisodeRecord>,
    /// One record per evaluation, in order.
    pub evals: Vec<EvalRecord>,
    /// Abstract states at the end of the trial.
    pub abstract_states: u32,
    /// Abstract actions at the end of the trial.
    pub abstract_actions: u32,
    /// How many refinements were refused because an arena was full.
    pub refine_full: u32,
    /// Rewards and observation values the learner clamped or saturated, and TD updates that
    /// saturated (all zero in a run of finite, in-range values).
    pub inputs: InputCounts,
    /// Flexible splits that clustered a random subset of their interval's states.
    pub splits_subsampled: u64,
    /// Visits the interval-state table had no room for.
    pub interval_states_dropped: u64,
    /// The evaluation of highest greedy success in this part of the trial (the first of equal
    /// ones), whose policy is the `policy_best.bin` artifact; `None` without an evaluation.
    pub best: Option<EvalRecord>,
    /// Files to write into the trial's directory beside the CSVs (name, bytes): the learned
    /// model (`model.bin`), the deployable policy (`policy.bin`) and the policy as it was at
    /// the best evaluation (`policy_best.bin`, when there was one).
    pub artifacts: Vec<(String, Vec<u8>)>,
}

/// What a trial reports while it runs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Progress {
    /// A training episode finished.
    Episode(EpisodeRecord),
    /// An evaluation finished.
    Eval(EvalRecord),
}

/// Why a trial could not finish.
#[derive(Clone, Debug, PartialEq)]
pub struct TrialError {
    /// What went wrong, for the user.
    pub message: String,
}

impl fmt::Display for TrialError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.message)
    }
}

impl std::error::Error for TrialError {}

/// The message of trial `trial` stopped by a non-finite reward or observation: the trial, the
/// episode, the step and the value, and what to do.
pub fn fault_message(trial: u64, fault: &EnvFault) -> String {
    format!(
        "trial {trial}: {fault}; the environment must return finite rewards and observations \
         (fix the domain, or set env.nonfinite = \"clamp\" to clamp such values to the f32 range \
         and count them in done.json)"
    )
}

/// The agent configuration a host [`Config`] describes.
pub fn agent_config(cfg: &Config) -> AgentConfig {
    let mut a = AgentConfig::new(cfg.alpha, cfg.gamma, cfg.lambda, cfg.epsilon_decay);
    a.epsilon_start = cfg.epsilon_start;
    a.epsilon_min = cfg.epsilon_min;
    a.horizon = cfg.horizon;
    a.n_refine = cfg.n_refine;
    a.eval_every = cfg.eval_every;
    a.eval_episodes = cfg.eval_episodes;
    a.beta_start = cfg.beta_start;
    a.beta_decay = cfg.beta_decay;
    a.beta_min = cfg.beta_min;
    a.beta_mode = cfg.beta_mode;
    a.k_cap = cfg.k_cap;
    a.k_cap_actions = cfg.k_cap_actions;
    a.variables_to_split = if cfg.compat.variables_to_split_bug {
        1
    } else {
        cfg.variables_to_split.min(u32::from(u8::MAX)) as u8
    };
    a.variant = cfg.variant;
    a.max_clusters = cfg.max_clusters.min(u32::from(u8::MAX)) as u8;
    a.sampling = cfg.sampling;
    a.timeout_terminal = cfg.compat.timeout_is_terminal;
    a.bootstrap = cfg.compat.bootstrap;
    a.td_dispersion = cfg.compat.td_dispersion;
    a.value_dispersion = cfg.compat.value_dispersion;
    a.cluster_value = cfg.compat.cluster_value;
    a.merge_close_clusters = cfg.compat.merge_close_clusters;
    a.threshold_schedule = cfg.compat.threshold_schedule.schedule();
    a.concrete_q = cfg.compat.concrete_q;
    a.cluster_points = cfg.compat.cluster_points;
    a.min_width = cfg.min_width;
    a.kernel = cfg.kernel;
    a.nonfinite = cfg.env.nonfinite;
    a.q_init = cfg.plus.q_init;
    a.alpha_decay = cfg.plus.alpha_decay;
    a.alpha_min = cfg.plus.alpha_min;
    a.stuck_target = cfg.plus.stuck_target;
    a.stuck_escape = cfg.plus.stuck_escape;
    a.eval_epsilon = cfg.plus.eval_epsilon;
    a.loop_escape = cfg.plus.loop_escape;
    a.greedy_tried = cfg.plus.greedy_tried;
    a.alpha_visits = cfg.plus.alpha_visits;
    a.explore_visits = cfg.plus.explore_visits;
    a.frozen_params = cfg.plus.frozen_masks();
    a.bootstrap_bonus = cfg.plus.bootstrap_bonus * domain_options(cfg).goal_reward(cfg.domain);
    if let [start, end] = cfg.plus.bootstrap_bonus_fade[..] {
        a.bootstrap_bonus_fade = [start, end];
    }
    a.greedy_average = cfg.plus.greedy_average;
    a.refine_after_success = cfg.plus.refine_after_success;
    a.guard_episodes = cfg.plus.guard_episodes;
    a.guard_pool = cfg.plus.guard_pool;
    a
}

/// The environment a host [`Config`] describes.
///
/// # Errors
/// A [`TrialError`] if the domain cannot be built (Pinball's embedded map failing to parse).
pub fn make_env(cfg: &Config) -> Result<AnyEnv, TrialError> {
    AnyEnv::new(cfg.domain, &domain_options(cfg)).map_err(|e| TrialError {
        message: format!("{}: {e}", cfg.domain),
    })
}

/// The domain options a host [`Config`] describes.
pub fn domain_options(cfg: &Config) -> DomainOptions {
    DomainOptions {
        noise: cfg.env.noise,
        soccer_variant: cfg.env.soccer_variant,
        kick_to: cfg.env.kick_to,
    }
}

/// Slots of the interval-state table for a flexible run with `compat.cluster_points =
/// "interval-states"` (0 otherwise): room for every primitive step of an interval
/// (`n_refine × horizon` distinct pairs at most) at the table's 7/8 load limit, rounded up to a
/// power of two and capped at 2^20 slots (beyond, new pairs are dropped and counted).
pub fn interval_state_slots(cfg: &Config) -> usize {
    if cfg.variant != Variant::Flexible
        || cfg.compat.cluster_points != pearl_core::agent::ClusterPoints::IntervalStates
    {
        return 0;
    }
    let steps = (cfg.n_refine as usize).saturating_mul(cfg.horizon as usize);
    steps
        .saturating_add(steps / 7 + 1)
        .checked_next_power_of_two()
        .unwrap_or(1 << 20)
        .min(1 << 20)
}

/// The capacity a host [`Config`] asks for: its `[capacity]` table, the interval-state
/// table's slots ([`interval_state_slots`]) and the host's defaults for the rest.
pub fn capacity(cfg: &Config) -> Capacity {
    let nodes = cfg.capacity.state_nodes as usize;
    Capacity {
        nodes,
        classifiers: nodes,
        actions: cfg.capacity.apt_nodes as usize,
        samples_per_state: cfg.capacity.samples_per_state as usize,
        sample_states: crate::learner::sample_states(nodes),
        interval_states: interval_state_slots(cfg),
        ..Capacity::DEFAULT
    }
}

/// The length of every arena of a trial of `cfg` (pearl-core's [`StorageSizes`] of
/// [`agent_config`] and [`capacity`]): what [`OwnedStorage::new`] allocates.
pub fn storage_sizes(cfg: &Config) -> StorageSizes {
    StorageSizes::new(&agent_config(cfg), &capacity(cfg))
}

/// The initial split rounds of a host [`Config`], as pearl-core takes them.
fn initial_split(cfg: &Config) -> Vec<Vec<usize>> {
    cfg.initial_split
        .iter()
        .map(|round| round.iter().map(|&v| v as usize).collect())
        .collect()
}

/// Builds trial `trial`'s environment, agent and streams (seed = `trial`, given once:
/// [`Agent::new_trial`]) on fresh arenas and hands them to `f`; returns what `f` returns.
///
/// # Errors
/// A [`TrialError`] when the arenas are too small for the initial abstraction.
pub fn with_agent<R>(
    cfg: &Config,
    trial: u64,
    f: impl FnOnce(&mut Agent<'_, f32>, &mut AnyEnv, &mut Streams) -> R,
) -> Result<R, TrialError> {
    let mut env = make_env(cfg)?;
    let acfg = agent_config(cfg);
    let rounds = initial_split(cfg);
    let round_refs: Vec<&[usize]> = rounds.iter().map(Vec::as_slice).collect();
    let bisections = cfg.initial_action_bisections.min(u32::from(u8::MAX)) as u8;
    let mut storage = OwnedStorage::<f32>::new(&StorageSizes::new(&acfg, &capacity(cfg)));
    let (mut agent, mut streams) =
        Agent::new_trial(acfg, &env, storage.lend(), &round_refs, bisections, trial).map_err(
            |e| TrialError {
                message: format!("trial {trial}: {e}"),
            },
        )?;
    Ok(f(&mut agent, &mut env, &mut streams))
}

/// Runs one trial; calls `progress` after every episode (and after every evaluation).
///
/// The trial's seed is `trial` (docs/algorithm.md §4: seed = trial index). Only `(cfg, trial)`
/// decides the output: every random draw comes from the trial's own PCG32 streams.
///
/// # Errors
/// A [`TrialError`] when the trial cannot run (an arena too small for the initial abstraction).
pub fn run_trial(
    cfg: &Config,
    trial: u64,
    progress: &mut dyn FnMut(Progress),
) -> Result<TrialOutput, TrialError> {
    with_agent(cfg, trial, |agent, env, streams| {
        drive(cfg, trial, agent, env, streams, 1..=cfg.episodes, progress)
    })?
}

/// Runs episodes `1 ..= stop_after` of trial `trial` of `cfg` (a trial of `cfg.episodes`
/// episodes: the refinement after episode `stop_after` happens when `stop_after <
/// cfg.episodes`), and returns those episodes' records with the artifacts as [`run_trial`]
/// makes them. When `stop_after` is a multiple of `n_refine` below `cfg.episodes`, the model
/// is saved at a refinement boundary, and [`resume_trial`] continues from it exactly.
///
/// # Errors
/// As [`run_trial`].
pub fn run_trial_until(
    cfg: &Config,
    trial: u64,
    stop_after: u32,
    progress: &mut dyn FnMut(Progress),
) -> Result<TrialOutput, TrialError> {
    with_agent(cfg, trial, |agent, env, streams| {
        let last = stop_after.min(cfg.episodes);
        drive(cfg, trial, agent, env, streams, 1..=last, progress)
    })?
}

/// Resumes trial `trial` of `cfg` from its saved model (`model.bin` bytes, format version 2,
/// saved after `episodes_done` training episodes at a refinement boundary): restores the agent
/// and the trial's streams on fresh arenas and runs episodes `episodes_done + 1 ..=
/// cfg.episodes`. The returned records are those of the resumed episodes; the artifacts are the
/// end-of-trial model and policy. Together with the records of the first part the result is bit
/// for bit that of an uninterrupted [`run_trial`].
///
/// # Errors
/// A [`TrialError`] when the bytes are not a model of this configuration, the saved
/// state is corrupt or not at a refinement boundary, or `episodes_done` disagrees with it.
pub fn resume_trial(
    cfg: &Config,
    trial: u64,
    model_bytes: &[u8],
    episodes_done: u32,
    progress: &mut dyn FnMut(Progress),
) -> Result<TrialOutput, TrialError> {
    let err = |m: String| TrialError {
        message: format!("trial {trial}: resume: {m}"),
    };
    let model = ModelDump::from_bytes(model_bytes).map_err(err)?;
    if model.trial != trial {
        return Err(err(format!("the model is of trial {}", model.trial)));
    }
    if model.episodes != episodes_done {
        return Err(err(format!(
            "the model was saved after {} episodes, not {episodes_done}",
            model.episodes
        )));
    }
    let mut env = make_env(cfg)?;
    let mut storage = OwnedStorage::<f32>::new(&storage_sizes(cfg));
    let (mut agent, mut streams) = model.restore(cfg, &env, &mut storage).map_err(err)?;
    drive(
        cfg,
        trial,
        &mut agent,
        &mut env,
        &mut streams,
        episodes_done.saturating_add(1)..=cfg.episodes,
        progress,
    )
}

/// Runs `episodes` (`first ..= last`) of a trial of `cfg.episodes` episodes and collects the
/// records and the artifacts (model with the streams as they are at the end, and policy).
fn drive(
    cfg: &Config,
    trial: u64,
    agent: &mut Agent<'_, f32>,
    env: &mut AnyEnv,
    streams: &mut Streams,
    episodes: RangeInclusive<u32>,
    progress: &mut dyn FnMut(Progress),
) -> Result<TrialOutput, TrialError> {
    let (first, last) = (*episodes.start(), *episodes.end());
    let mut out = TrialOutput {
        episodes: Vec::with_capacity(last.saturating_sub(first).saturating_add(1) as usize),
        evals: Vec::new(),
        abstract_states: 0,
        abstract_actions: 0,
        refine_full: 0,
        inputs: InputCounts::default(),
        splits_subsampled: 0,
        interval_states_dropped: 0,
        best: None,
        artifacts: Vec::new(),
    };
    let (state, actions) = (env.observation_space().clone(), env.action_space().clone());
    let opts = domain_options(cfg);
    // The policy at the best evaluation so far (exported when an evaluation beats it: a
    // greedy evaluation reads the abstraction as it is, so its policy is this export).
    let mut best_policy: Option<Result<Vec<u8>, String>> = None;
    // ε used during an episode: the agent decays it at the episode's end.
    let mut epsilon = agent.epsilon();
    let result = agent.run_from(
        env,
        streams,
        first,
        last,
        cfg.episodes,
        |event, agent| match event {
            Event::Episode(episode, s) => {
                let abs = agent.abstraction();
                let record = EpisodeRecord {
                    episode,
                    ret: s.ret,
                    success: s.success,
                    steps: s.steps,
                    abstract_states: abs.num_states() as u32,
                    abstract_actions: abs.num_actions() as u32,
                    epsilon,
                };
                epsilon = agent.epsilon();
                out.episodes.push(record);
                progress(Progress::Episode(record));
            }
            Event::Eval(episode, e) => {
                let record = EvalRecord {
                    episode,
                    success_rate: e.success_rate,
                    mean_return: e.mean_return,
                };
                out.evals.push(record);
                if out
                    .best
                    .is_none_or(|b| record.success_rate > b.success_rate)
                {
                    out.best = Some(record);
                    best_policy = Some(
                        export_policy(agent, cfg.domain, &opts, &state, &actions)
                            .map_err(|e| e.to_string()),
                    );
                }
                progress(Progress::Eval(record));
            }
            Event::Refine(..) => {}
        },
    );
    result.map_err(|fault| TrialError {
        message: fault_message(trial, &fault),
    })?;
    let abs = agent.abstraction();
    out.abstract_states = abs.num_states() as u32;
    out.abstract_actions = abs.num_actions() as u32;
    out.refine_full = agent.arena_full_events();
    out.inputs = agent.input_counts();
    out.splits_subsampled = u64::from(agent.splits_subsampled());
    out.interval_states_dropped = agent.interval_states_dropped();
    let model = ModelDump::from_agent(agent, streams, env, cfg, trial);
    let model = model.to_bytes().map_err(|e| TrialError {
        message: e.to_string(),
    })?;
    out.artifacts.push((MODEL_FILE.to_string(), model));
    let policy =
        export_policy(agent, cfg.domain, &opts, &state, &actions).map_err(|e| TrialError {
            message: format!("trial {trial}: policy export: {e}"),
        })?;
    out.artifacts.push((POLICY_FILE.to_string(), policy));
    if let Some(best) = best_policy {
        let best = best.map_err(|e| TrialError {
            message: format!("trial {trial}: policy export (best evaluation): {e}"),
        })?;
        out.artifacts.push((POLICY_BEST_FILE.to_string(), best));
    }
    Ok(out)
}

/// The file of a trial's learned model ([`ModelDump`]).
pub const MODEL_FILE: &str = "model.bin";
/// The file of a trial's deployable policy ([`crate::export`]).
pub const POLICY_FILE: &str = "policy.bin";
/// The file of a trial's policy as it was at its best greedy evaluation (the first of equal
/// success), the habit of Stable-Baselines3's evaluation callback; same format as
/// [`POLICY_FILE`].
pub const POLICY_BEST_FILE: &str = "policy_best.bin";
