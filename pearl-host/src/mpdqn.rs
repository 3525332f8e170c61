//! `pearl train --algo mpdqn`: one MP-DQN trial (pearl-baselines' agent, training loop and
//! wrappers) under PEARL's protocol, for [`crate::runner::run`].
//!
//! The trial's seed is its index, as for PEARL. Its training episodes are those of
//! [`baselines::train::Runner::train_episode`] (the authors' loop); after every `eval_every`-th
//! one, `eval_episodes` greedy episodes run (no exploration, no learning) on the trial's own
//! evaluation stream ([`baselines::mpdqn::streams::EVAL`]), the schedule of PEARL's trials. The
//! records are PEARL's, with no abstract states or actions (0); the trial's one artifact is
//! [`NETWORKS_FILE`], the trained networks' weights.
//!
//! The environment is checked as PEARL's agent checks it ([`Guarded`]): a NaN or infinite
//! reward or observation value (HyAR's trials too, [`crate::hyar`]) stops the trial with the message of a PEARL trial
//! (`env.nonfinite = "error"`, the default), or is clamped and counted in `done.json`
//! (`"clamp"`), before the networks see it.

use baselines::mpdqn::{Mpdqn, streams};
use baselines::train::Runner;
use baselines::wrap::{Scaled, goal_features};
use envs::any::AnyEnv;
use envs::soccer::SoccerVariant;
use pearl_core::agent::{EnvFault, FaultPhase, FaultSource, InputCounts, NonFinite};
use pearl_core::env::{Env, StartError, Step};
use pearl_core::rng::Pcg32;
use pearl_core::space::{ActionSpace, Obs, StateSpace};

use crate::config::Config;
use crate::trial::{
    EpisodeRecord, EvalRecord, Progress, TrialError, TrialOutput, fault_message, make_env,
};

/// The file of a trial's trained networks (`trial_<k>/networks.json`): [`NetworksFile`].
pub const NETWORKS_FILE: &str = "networks.json";

/// The `format` of [`NETWORKS_FILE`].
pub const NETWORKS_FORMAT: &str = "pearl-mpdqn-networks/1";

/// One network of [`NetworksFile`]: a multilayer perceptron whose layer `l` computes
/// `act(x·Wₗᵀ + bₗ)`, ReLU (or `hidden`) between layers and `output` after the last.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct NetworkRecord {
    /// Layer widths: input, hidden…, output.
    pub sizes: Vec<usize>,
    /// Activation of the hidden layers (`relu`, `tanh`, `identity`).
    pub hidden: String,
    /// Activation of the output layer.
    pub output: String,
    /// Every parameter, layer by layer: `W` (`out × in`, row-major) then `b`.
    pub params: Vec<f32>,
}

impl NetworkRecord {
    /// The record of `net`: its sizes, activations and parameters.
    pub fn of(net: &baselines::nn::Mlp) -> Self {
        let (hidden, output) = net.activations();
        NetworkRecord {
            sizes: net.sizes().to_vec(),
            hidden: hidden.name().into(),
            output: output.name().into(),
            params: net.params.clone(),
        }
    }
}

/// What an MP-DQN trial leaves of its agent: the networks at the end of training, enough to
/// act greedily outside pearl (e.g. in PyTorch). The networks see the observation scaled to
/// `[−1, 1]` by the observation space's bounds (on gym-goal: the authors' 17 features, scaled
/// likewise). The parameters are `passthrough(s) + x(s)`, each action's scaled to `[−1, 1]`
/// by its bounds. The greedy action is the `argmax` over actions `a` of output `a` of `q`, fed
/// `[s, parameters]` with every other action's parameters set to 0 (MP-DQN's multi-pass), or
/// with all of them (P-DQN, `multipass = false`).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct NetworksFile {
    /// [`NETWORKS_FORMAT`].
    pub format: String,
    /// The domain's environment id.
    pub env: String,
    /// Inputs of both networks.
    pub obs_dim: usize,
    /// Each action's number of parameters, in action order.
    pub param_sizes: Vec<usize>,
    /// Training episodes behind these weights.
    pub episodes: u32,
    /// MP-DQN's multi-pass (`true`) or P-DQN's single pass.
    pub multipass: bool,
    /// The Q-network: input `[s, all actions' parameters]`, one Q-value per action.
    pub q: NetworkRecord,
    /// The parameter network: input `s`, all actions' parameters (before the passthrough).
    pub x: NetworkRecord,
    /// The frozen passthrough's `W` (`params × obs_dim`, row-major).
    pub passthrough_weight: Vec<f32>,
    /// The frozen passthrough's `b`.
    pub passthrough_bias: Vec<f32>,
}

impl NetworksFile {
    /// The record of `agent` on `env` after `episodes` training episodes.
    pub fn of(agent: &Mpdqn, env: &Scaled<Guarded>, episodes: u32) -> Self {
        NetworksFile {
            format: NETWORKS_FORMAT.into(),
            env: env.env().id().into(),
            obs_dim: env.obs_dim(),
            param_sizes: env.param_sizes().to_vec(),
            episodes,
            multipass: agent.config().multipass,
            q: NetworkRecord::of(&agent.q),
            x: NetworkRecord::of(&agent.x),
            passthrough_weight: agent.passthrough.weight.clone(),
            passthrough_bias: agent.passthrough.bias.clone(),
        }
    }
}

/// The value a clamped infinity becomes: the `f32` range, as PEARL's agent bounds its inputs.
const CLAMP_LIMIT: f64 = f32::MAX as f64;

/// A domain whose rewards and observations are checked for NaN and infinities before a
/// baseline sees them, under `env.nonfinite`: the first such value ends the episode (the step
/// is marked terminated) and is kept as [`Guarded::fault`] (`"error"`), or it is clamped (NaN to
/// 0, ±∞ to ±`f32::MAX`) and counted in [`Guarded::clamped`] (`"clamp"`).
pub struct Guarded {
    env: AnyEnv,
    mode: NonFinite,
    /// The primitive step of the episode (0 at the reset).
    step: u32,
    /// The first non-finite value under `"error"`: step, source, value.
    pub fault: Option<(u32, FaultSource, f64)>,
    /// Values clamped under `"clamp"`.
    pub clamped: u64,
}

impl Guarded {
    /// `env` checked under `mode`.
    pub fn new(env: AnyEnv, mode: NonFinite) -> Self {
        Guarded {
            env,
            mode,
            step: 0,
            fault: None,
            clamped: 0,
        }
    }

    /// The domain.
    pub fn inner(&self) -> &AnyEnv {
        &self.env
    }

    /// `x` as the baseline takes it; `false` when it is a fault that ends the episode.
    fn check(&mut self, x: &mut f64, source: FaultSource) -> bool {
        if x.is_finite() {
            return true;
        }
        if self.mode == NonFinite::Error {
            if self.fault.is_none() {
                self.fault = Some((self.step, source, *x));
            }
            return false;
        }
        self.clamped = self.clamped.saturating_add(1);
        *x = if x.is_nan() {
            0.0
        } else {
            CLAMP_LIMIT.copysign(*x)
        };
        true
    }

    fn check_obs(&mut self, obs: &mut Obs) -> bool {
        let mut ok = true;
        for (i, v) in obs.iter_mut().enumerate() {
            ok &= self.check(v, FaultSource::Obs(i));
        }
        ok
    }
}

impl Env for Guarded {
    fn id(&self) -> &'static str {
        self.env.id()
    }

    fn observation_space(&self) -> &StateSpace {
        self.env.observation_space()
    }

    fn action_space(&self) -> &ActionSpace {
        self.env.action_space()
    }

    fn reset(&mut self, rng: &mut Pcg32) -> Obs {
        self.step = 0;
        let mut obs = self.env.reset(rng);
        // A fault at the reset is kept; the episode's first step then ends it.
        self.check_obs(&mut obs);
        obs
    }

    fn reset_from(&mut self, start: &[f64], rng: &mut Pcg32) -> Result<Obs, StartError> {
        self.step = 0;
        let mut obs = self.env.reset_from(start, rng)?;
        self.check_obs(&mut obs);
        Ok(obs)
    }

    fn step(&mut self, action: &pearl_core::space::Action, rng: &mut Pcg32) -> Step {
        self.step = self.step.saturating_add(1);
        let mut step = self.env.step(action, rng);
        let reward_ok = self.check(&mut step.reward, FaultSource::Reward);
        let obs_ok = self.check_obs(&mut step.obs);
        if !(reward_ok && obs_ok) || self.fault.is_some() {
            step.terminated = true;
        }
        step
    }
}

/// The trial's error when `env` holds a fault from `phase` (PEARL's message, [`fault_message`]).
///
/// # Errors
/// The fault, when there is one.
pub fn stopped(env: &Scaled<Guarded>, trial: u64, phase: FaultPhase) -> Result<(), TrialError> {
    match env.env().fault {
        Some((step, source, value)) => Err(TrialError {
            message: fault_message(
                trial,
                &EnvFault {
                    phase,
                    step,
                    source,
                    value,
                },
            ),
        }),
        None => Ok(()),
    }
}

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

/// The domain of `cfg`, checked under `env.nonfinite` ([`Guarded`]), through the authors'
/// scaling wrappers, and whether it is gym-goal.
///
/// # Errors
/// As [`make_env`].
pub fn make_scaled_env(cfg: &Config) -> Result<(Scaled<Guarded>, bool), TrialError> {
    let env = make_env(cfg)?;
    let goal = is_gym_goal(&env);
    let guarded = Guarded::new(env, cfg.env.nonfinite);
    Ok((
        Scaled::with_features(guarded, |g: &Guarded, obs: &Obs| features(g.inner(), obs)),
        goal,
    ))
}

/// A baseline trial's output before its first episode: no abstraction, nothing recorded.
pub(crate) fn empty_output(cfg: &Config) -> TrialOutput {
    TrialOutput {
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
    }
}

/// Records a baseline's training episode `record` into `out` (and reports it), then, after
/// every `eval_every`-th one (PEARL's schedule), its evaluation: `play(k)` runs greedy episode
/// `k` (1-based) of `eval_episodes` and returns its success and return. The evaluation's
/// record is kept as the trial's best when its success rate is higher than every earlier one.
///
/// # Errors
/// The first error of `play`.
pub(crate) fn record_episode(
    cfg: &Config,
    out: &mut TrialOutput,
    progress: &mut dyn FnMut(Progress),
    record: EpisodeRecord,
    mut play: impl FnMut(u32) -> Result<(bool, f64), TrialError>,
) -> Result<(), TrialError> {
    out.episodes.push(record);
    progress(Progress::Episode(record));
    let episode = record.episode;
    if cfg.eval_every == 0 || !episode.is_multiple_of(cfg.eval_every) {
        return Ok(());
    }
    let (mut successes, mut total) = (0u32, 0.0f64);
    for k in 1..=cfg.eval_episodes {
        let (success, ret) = play(k)?;
        successes += u32::from(success);
        total += ret;
    }
    let n = f64::from(cfg.eval_episodes.max(1));
    let eval = EvalRecord {
        episode,
        success_rate: f64::from(successes) / n,
        mean_return: total / n,
    };
    out.evals.push(eval);
    if out.best.is_none_or(|b| eval.success_rate > b.success_rate) {
        out.best = Some(eval);
    }
    progress(Progress::Eval(eval));
    Ok(())
}

/// Trial `trial`'s agent (seed `trial`) for its wrapped environment `env`.
///
/// # Errors
/// `cfg` has no `[mpdqn]` table, or the agent refuses it (an `init` the domain lacks).
pub fn make_agent(
    cfg: &Config,
    env: &Scaled<Guarded>,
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
    let mut out = empty_output(cfg);
    for episode in 1..=cfg.episodes {
        let epsilon = agent.epsilon();
        let ep = runner.train_episode(&mut agent, &mut env, &mut rng);
        stopped(&env, trial, FaultPhase::Training { episode })?;
        let record = EpisodeRecord {
            episode,
            ret: ep.ret,
            success: ep.success,
            steps: ep.steps,
            abstract_states: 0,
            abstract_actions: 0,
            epsilon,
        };
        record_episode(cfg, &mut out, progress, record, |k| {
            let e = runner.eval_episode(&mut agent, &mut env, &mut eval_rng);
            stopped(
                &env,
                trial,
                FaultPhase::Evaluation {
                    after: episode,
                    episode: k,
                },
            )?;
            Ok((e.success, e.ret))
        })?;
    }
    out.inputs.nonfinite = env.env().clamped;
    let networks = NetworksFile::of(&agent, &env, cfg.episodes);
    let bytes = serde_json::to_vec(&networks).map_err(|e| TrialError {
        message: format!("trial {trial}: {NETWORKS_FILE}: {e}"),
    })?;
    out.artifacts.push((NETWORKS_FILE.to_string(), bytes));
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Domain;
    use crate::presets::{self, Family};
    use pearl_core::agent::Variant;

    fn office() -> AnyEnv {
        let cfg = presets::find(Family::Reference, Domain::Office, Variant::Flexible)
            .unwrap()
            .resolve(&[])
            .unwrap();
        make_env(&cfg).unwrap()
    }

    #[test]
    fn error_mode_keeps_the_first_fault_and_ends_the_episode() {
        let mut g = Guarded::new(office(), NonFinite::Error);
        let mut x = 1.5;
        assert!(g.check(&mut x, FaultSource::Reward));
        assert_eq!((x, g.fault), (1.5, None));
        g.step = 7;
        let mut obs = pearl_core::space::obs_from(&[0.1, f64::NAN, f64::INFINITY]);
        assert!(!g.check_obs(&mut obs));
        let (step, source, value) = g.fault.unwrap();
        assert_eq!((step, source), (7, FaultSource::Obs(1)));
        assert!(value.is_nan());
        assert_eq!(g.clamped, 0);
        // The trial's message is PEARL's: it names the value, the step, the episode and the fix.
        let env = Scaled::new(g);
        let e = stopped(&env, 3, FaultPhase::Training { episode: 12 }).unwrap_err();
        assert!(e.message.contains("trial 3"), "{}", e.message);
        assert!(
            e.message.contains("observation variable 1 = NaN"),
            "{}",
            e.message
        );
        assert!(
            e.message.contains("step 7 of training episode 12"),
            "{}",
            e.message
        );
        assert!(
            e.message.contains("env.nonfinite = \"clamp\""),
            "{}",
            e.message
        );
    }

    #[test]
    fn clamp_mode_clamps_and_counts() {
        let mut g = Guarded::new(office(), NonFinite::Clamp);
        let mut obs = pearl_core::space::obs_from(&[f64::NAN, f64::NEG_INFINITY, 2.0]);
        assert!(g.check_obs(&mut obs));
        assert_eq!(obs.as_slice(), &[0.0, -f64::from(f32::MAX), 2.0]);
        let mut r = f64::INFINITY;
        assert!(g.check(&mut r, FaultSource::Reward));
        assert_eq!(r, f64::from(f32::MAX));
        assert_eq!((g.clamped, g.fault), (3, None));
    }

    #[test]
    fn finite_episodes_pass_unchanged() {
        let mut plain = office();
        let mut g = Guarded::new(office(), NonFinite::Error);
        let (mut r1, mut r2) = (Pcg32::new(5, 1), Pcg32::new(5, 1));
        assert_eq!(plain.reset(&mut r1), g.reset(&mut r2));
        let a = pearl_core::space::Action::with1(0, 0.5);
        for _ in 0..20 {
            let (s1, s2) = (plain.step(&a, &mut r1), g.step(&a, &mut r2));
            assert_eq!(
                (s1.obs, s1.reward, s1.terminated),
                (s2.obs, s2.reward, s2.terminated)
            );
        }
        assert_eq!((g.fault, g.clamped), (None, 0));
    }
}
