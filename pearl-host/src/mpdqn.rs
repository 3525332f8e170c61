//! `pearl train --algo mpdqn`: one MP-DQN trial (pearl-baselines' agent, training loop and
//! wrappers) under PEARL's protocol, for [`crate::runner::run`].
//!
//! The trial's seed is its index, as for PEARL. Its training episodes are those of
//! [`baselines::train::Runner::train_episode`] (the authors' loop); after every `eval_every`-th
//! one, `eval_episodes` greedy episodes run (no exploration, no learning) on the trial's own
//! evaluation stream ([`baselines::mpdqn::streams::EVAL`]), the schedule of PEARL's trials. The
//! records are PEARL's, with no abstract states or actions (0) and no artifacts.

use baselines::mpdqn::{Mpdqn, streams};
use baselines::train::Runner;
use baselines::wrap::{Scaled, goal_features};
use envs::any::AnyEnv;
use envs::soccer::SoccerVariant;
use pearl_core::agent::InputCounts;
use pearl_core::rng::Pcg32;
use pearl_core::space::Obs;

use crate::config::Config;
use crate::trial::{EpisodeRecord, EvalRecord, Progress, TrialError, TrialOutput, make_env};

/// gym-goal's Soccer (`env.soccer_variant = "gym-goal"`), where the authors' wrapper computes
/// its 17 features from the unclipped simulator state.
fn is_gym_goal(env: &AnyEnv) -> bool {
    matches!(env, AnyEnv::Soccer(s) if s.config().variant == SoccerVariant::GymGoal)
}

/// The observation MP-DQN's networks see (before scaling): gym-goal's features
/// ([`goal_features`]) on gym-goal, else the domain's observation.
fn features(env: &AnyEnv, obs: &Obs) -> Obs {
    match env {
        AnyEnv::Soccer(s) if s.config().variant == SoccerVariant::GymGoal => goal_features(s, obs),
        _ => obs.clone(),
    }
}

/// The domain of `cfg` through the authors' scaling wrappers, and whether it is gym-goal.
///
/// # Errors
/// As [`make_env`].
pub fn make_scaled_env(cfg: &Config) -> Result<(Scaled<AnyEnv>, bool), TrialError> {
    let env = make_env(cfg)?;
    let goal = is_gym_goal(&env);
    Ok((Scaled::with_features(env, features), goal))
}

/// Trial `trial`'s agent (seed `trial`) for its wrapped environment `env`.
///
/// # Errors
/// `cfg` has no `[mpdqn]` table, or the agent refuses it (an `init` the domain lacks).
pub fn make_agent(
    cfg: &Config,
    env: &Scaled<AnyEnv>,
    goal: bool,
    trial: u64,
) -> Result<Mpdqn, TrialError> {
    let mp = cfg.mpdqn.as_ref().ok_or_else(|| TrialError {
        message: "the configuration has no [mpdqn] table (run with --algo mpdqn)".into(),
    })?;
    Mpdqn::new(mp, env.obs_dim(), env.param_sizes(), goal, trial).map_err(|e| TrialError {
        message: format!("trial {trial}: {e}"),
    })
}

/// Runs one MP-DQN trial of `cfg`; calls `progress` after every episode and evaluation.
///
/// # Errors
/// See [`make_agent`].
pub fn run_mpdqn_trial(
    cfg: &Config,
    trial: u64,
    progress: &mut dyn FnMut(Progress),
) -> Result<TrialOutput, TrialError> {
    let (mut env, goal) = make_scaled_env(cfg)?;
    let mut agent = make_agent(cfg, &env, goal, trial)?;
    let mut runner = Runner::new(env.obs_dim(), agent.param_dim());
    let mut rng = Pcg32::from_seed_stream(trial, streams::ENV);
    let mut eval_rng = Pcg32::from_seed_stream(trial, streams::EVAL);
    let mut out = TrialOutput {
        episodes: Vec::with_capacity(cfg.episodes as usize),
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
    for episode in 1..=cfg.episodes {
        let epsilon = agent.epsilon();
        let ep = runner.train_episode(&mut agent, &mut env, &mut rng);
        let record = EpisodeRecord {
            episode,
            ret: ep.ret,
            success: ep.success,
            steps: ep.steps,
            abstract_states: 0,
            abstract_actions: 0,
            epsilon,
        };
        out.episodes.push(record);
        progress(Progress::Episode(record));
        if cfg.eval_every > 0 && episode % cfg.eval_every == 0 {
            let (mut successes, mut total) = (0u32, 0.0f64);
            for _ in 0..cfg.eval_episodes {
                let e = runner.eval_episode(&mut agent, &mut env, &mut eval_rng);
                successes += u32::from(e.success);
                total += e.ret;
            }
            let n = f64::from(cfg.eval_episodes.max(1));
            let record = EvalRecord {
                episode,
                success_rate: f64::from(successes) / n,
                mean_return: total / n,
            };
            out.evals.push(record);
            if out
                .best
                .is_none_or(|b| record.success_rate > b.success_rate)
            {
                out.best = Some(record);
            }
            progress(Progress::Eval(record));
        }
    }
    Ok(out)
}
