//! One trial: the interface between the host (runner, files, plots) and the learner.
//!
//! [`run_trial`] is the only place that decides a trial's output: given the configuration and
//! the trial index (which is the seed, algorithm.md §4), it returns the same [`TrialOutput`]
//! whatever runs beside it and on whichever thread.
//!
//! STAND-IN: the body of [`run_trial`] below fakes learning and is replaced by the real agent
//! (pearl-core's `agent`). The types and the signature are the interface and stay.

use std::fmt;

use pearl_core::math;
use pearl_core::rng::Pcg32;

use crate::config::Config;

/// One training episode (algorithm.md §4, "Per training episode").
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

/// One greedy evaluation (algorithm.md §4: every `eval_every` episodes, `eval_episodes` greedy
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

/// Runs one trial; calls `progress` after every episode (and after every evaluation).
///
/// The trial's seed is `trial` (algorithm.md §4: seed = trial index).
///
/// # Errors
/// A [`TrialError`] when the trial cannot run (e.g. a configuration the learner rejects).
pub fn run_trial(
    cfg: &Config,
    trial: u64,
    progress: &mut dyn FnMut(Progress),
) -> Result<TrialOutput, TrialError> {
    // STAND-IN: replaced by the real agent. Everything below fakes learning as a deterministic
    // function of (cfg, trial) so that the host can be built and tested before the agent exists.
    // It runs no environment and learns nothing.
    stand_in(cfg, trial, progress)
}

// STAND-IN: replaced by the real agent.
fn stand_in(
    cfg: &Config,
    trial: u64,
    progress: &mut dyn FnMut(Progress),
) -> Result<TrialOutput, TrialError> {
    let mut train_rng = Pcg32::from_seed_stream(trial, 0);
    let mut eval_rng = Pcg32::from_seed_stream(trial, 1);
    let episodes = cfg.episodes;
    // A per-trial "learning speed" and ceiling, so trials differ.
    let speed = 0.15 + 0.35 * train_rng.next_f64();
    let ceiling = 0.8 + 0.2 * train_rng.next_f64();
    let greedy_p = |ep: u32| {
        ceiling * (1.0 - math::exp(-f64::from(ep) / (speed * f64::from(episodes.max(1)))))
    };
    let initial: u32 = cfg
        .initial_split
        .iter()
        .map(|stage| 1u32 << stage.len().min(16))
        .product();
    let mut states = initial.max(1);
    let mut actions = states * 4 * (1 << cfg.initial_action_bisections.min(8));
    let mut refine_full = 0;
    let mut epsilon = cfg.epsilon_start;
    let mut out = TrialOutput {
        episodes: Vec::with_capacity(episodes as usize),
        evals: Vec::new(),
        abstract_states: 0,
        abstract_actions: 0,
        refine_full: 0,
    };
    let reward = |success: bool, steps: u32| {
        if success {
            1000.0 - f64::from(steps)
        } else {
            -f64::from(steps)
        }
    };
    for episode in 1..=episodes {
        let p = (1.0 - epsilon) * greedy_p(episode) + epsilon * 0.05;
        let success = train_rng.bernoulli(p);
        let steps = if success {
            50 + train_rng.below(cfg.horizon.max(51) - 50)
        } else {
            cfg.horizon
        };
        let record = EpisodeRecord {
            episode,
            ret: reward(success, steps),
            success,
            steps,
            abstract_states: states,
            abstract_actions: actions,
            epsilon,
        };
        out.episodes.push(record);
        progress(Progress::Episode(record));
        epsilon = (epsilon * cfg.epsilon_decay).max(cfg.epsilon_min);
        if episode % cfg.n_refine == 0 {
            let new_states = train_rng.below(cfg.k_cap + 1);
            let new_actions = train_rng.below(cfg.k_cap_actions + 1) * 3;
            if states + new_states > cfg.capacity.state_nodes
                || actions + new_actions > cfg.capacity.apt_nodes
            {
                refine_full += 1;
            } else {
                states += new_states;
                actions += new_actions + 4 * new_states;
            }
        }
        if episode % cfg.eval_every == 0 {
            let p = greedy_p(episode);
            let mut wins = 0u32;
            let mut total = 0.0;
            for _ in 0..cfg.eval_episodes {
                let success = eval_rng.bernoulli(p);
                wins += u32::from(success);
                total += reward(success, if success { 60 } else { cfg.horizon });
            }
            let n = f64::from(cfg.eval_episodes.max(1));
            let eval = EvalRecord {
                episode,
                success_rate: f64::from(wins) / n,
                mean_return: total / n,
            };
            out.evals.push(eval);
            progress(Progress::Eval(eval));
        }
    }
    out.abstract_states = states;
    out.abstract_actions = actions;
    out.refine_full = refine_full;
    Ok(out)
}
