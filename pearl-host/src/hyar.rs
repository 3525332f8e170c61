//! `pearl train --algo hyar`: one HyAR-TD3 trial (pearl-baselines' agent, loops and
//! wrappers) under PEARL's protocol, for [`crate::runner::run`], and its embedded presets
//! `pearl-host/presets/hyar/<domain>.toml`.
//!
//! The trial's seed is its index, as for PEARL. First the warm-up: `hyar.warmup_episodes`
//! random-policy episodes fill the VAE's buffer and the VAE pre-trains
//! ([`baselines::hyar::Hyar::pretrain_vae`]). The warm-up is not counted in the episode axis
//! (the PEARL paper's protocol): `episodes.csv` and `eval.csv` hold the TD3 phase's episodes
//! 1..=`episodes` only, and the warm-up's episodes and steps go to `done.json`
//! (`warmup_episodes`, `warmup_steps`, from the trial's `warmup.json`). Then the training
//! episodes of [`baselines::hyar::HyarRunner::train_episode`] (the authors' loop); after every
//! `eval_every`-th one, `eval_episodes` greedy episodes run on the trial's own evaluation
//! stream ([`baselines::hyar::streams::EVAL`]), the schedule of PEARL's trials. The authors'
//! own in-training evaluation is off (`hyar.periodic_eval_every = 0`, checked) and there is no
//! step budget (`hyar.train_steps = 0`): the budget is PEARL's, in episodes. The `epsilon`
//! column holds the exploration noise's standard deviation. The trial's artifacts are
//! `warmup.json` and [`NETWORKS_FILE`] ([`HyarNetworksFile`]), the trained policy's weights.

use baselines::hyar::{Hyar, HyarRunner, streams};
use pearl_core::agent::FaultPhase;
use pearl_core::env::Env;
use pearl_core::rng::Pcg32;

use crate::config::{Config, ConfigError, Domain};
use crate::mpdqn::{Guarded, NETWORKS_FILE, NetworkRecord, stopped};
use crate::output::{WARMUP_FILE, Warmup, json_bytes};
use crate::presets::Preset;
use crate::trial::{EpisodeRecord, Progress, TrialError, TrialOutput};
use baselines::wrap::Scaled;

/// One embedded HyAR preset, `pearl-host/presets/hyar/<domain>.toml`: the `[hyar]` table of
/// pearl-baselines' [`baselines::hyar_config::HyarConfig`] without the keys it shares with
/// PEARL's protocol ([`crate::config::HYAR_SHARED_KEYS`]). A HyAR run's configuration is the
/// domain's PEARL preset with `algo = "hyar"` and this table ([`HyarPreset::over`]).
#[derive(Clone, Copy, Debug)]
pub struct HyarPreset {
    /// Its domain.
    pub domain: Domain,
    /// The TOML text.
    pub text: &'static str,
}

/// Every embedded HyAR preset.
pub const HYAR_PRESETS: &[HyarPreset] = &[
    HyarPreset {
        domain: Domain::Office,
        text: include_str!("../presets/hyar/office.toml"),
    },
    HyarPreset {
        domain: Domain::Pinball,
        text: include_str!("../presets/hyar/pinball.toml"),
    },
    HyarPreset {
        domain: Domain::Transport,
        text: include_str!("../presets/hyar/transport.toml"),
    },
    HyarPreset {
        domain: Domain::Soccer,
        text: include_str!("../presets/hyar/soccer.toml"),
    },
];

/// The HyAR preset of `domain`.
pub fn find_preset(domain: Domain) -> Option<&'static HyarPreset> {
    HYAR_PRESETS.iter().find(|p| p.domain == domain)
}

impl HyarPreset {
    /// `hyar/<domain>`, as in error messages.
    pub fn name(&self) -> String {
        format!("hyar/{}", self.domain)
    }

    /// The complete configuration text of a HyAR run on `base`, the domain's PEARL preset:
    /// `base`'s keys, `algo = "hyar"`, and the `[hyar]` table of this preset with `episodes`,
    /// `horizon` and `eval_episodes` copied from `base`.
    ///
    /// # Errors
    /// Either text is not TOML; this preset has no `[hyar]` table, has other tables or keys
    /// beside it, or sets a shared key itself.
    pub fn over(&self, base: &Preset) -> Result<String, ConfigError> {
        crate::presets::baseline_over(
            base,
            self.text,
            &self.name(),
            crate::config::Algo::Hyar,
            "a HyAR",
            &crate::config::HYAR_SHARED_KEYS,
        )
    }
}

/// The `format` of a HyAR trial's [`NETWORKS_FILE`] ([`HyarNetworksFile`]).
pub const HYAR_NETWORKS_FORMAT: &str = "pearl-hyar-networks/1";

/// What a HyAR trial leaves of its agent (`trial_<k>/networks.json`): the networks that choose
/// a greedy action at the end of training, enough to act outside pearl (e.g. in PyTorch). It
/// is a policy, not a checkpoint: the critics, the VAE's encoder and state head, the optimisers
/// and the buffers are not kept.
///
/// A greedy action for an observation, scaled to `[−1, 1]` by the observation space's bounds
/// (on gym-goal: the authors' 17 features, scaled likewise), is:
/// 1. `[e, z] = actor(s)`: the first `emb_dim` outputs are `e`, the next `latent_dim` are `z`;
/// 2. the action `a` whose embedding `tanh(embedding row a)` is nearest to `e` (Euclidean; the
///    first on a tie);
/// 3. the latent mapped into the VAE's range by `latent_bounds`: for each `j` with
///    `[up, down] = latent_bounds[j]`, `m = (up − down)/2`, `zᵥ = z·m + (up − m)`;
/// 4. the decoder: `v = dec(relu(dec_se([s, tanh(row a)])) ⊙ relu(dec_z(zᵥ)))` (`dec_se` and
///    `dec_z` end in ReLU, the product is elementwise), the parameters `dec_c(v)`; action `a`
///    takes the first `param_sizes[a]` of them, each scaled to `[−1, 1]` by its bounds.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct HyarNetworksFile {
    /// [`HYAR_NETWORKS_FORMAT`].
    pub format: String,
    /// The domain's environment id.
    pub env: String,
    /// The actor's and the decoder's state inputs.
    pub obs_dim: usize,
    /// Each action's number of parameters, in action order.
    pub param_sizes: Vec<usize>,
    /// TD3-phase training episodes behind these weights (the warm-up not counted).
    pub episodes: u32,
    /// Width of an action's embedding, `E`.
    pub emb_dim: usize,
    /// Width of the parameter latent, `L`.
    pub latent_dim: usize,
    /// The embedding table, `K × E` row-major, before the `tanh`.
    pub embedding: Vec<f32>,
    /// Per latent variable `[up, down]`, the bounds the normalised latent maps between.
    pub latent_bounds: Vec<[f32; 2]>,
    /// The actor: `s → [e, z]`.
    pub actor: NetworkRecord,
    /// The decoder's state-and-embedding layer: `[s, e] → H`.
    pub dec_se: NetworkRecord,
    /// The decoder's latent layer: `zᵥ → H`.
    pub dec_z: NetworkRecord,
    /// The decoder's trunk: `H → H`, to `v`.
    pub dec: NetworkRecord,
    /// The parameter head: `v →` the widest action's parameters (`tanh`).
    pub dec_c: NetworkRecord,
}

impl HyarNetworksFile {
    /// The record of `agent` on `env` after `episodes` training episodes.
    pub fn of(agent: &Hyar, env: &Scaled<Guarded>, episodes: u32) -> Self {
        let vae = &agent.vae;
        HyarNetworksFile {
            format: HYAR_NETWORKS_FORMAT.into(),
            env: env.env().id().into(),
            obs_dim: env.obs_dim(),
            param_sizes: env.param_sizes().to_vec(),
            episodes,
            emb_dim: vae.emb_dim(),
            latent_dim: vae.latent_dim(),
            embedding: vae.emb.clone(),
            latent_bounds: agent.c_rate().to_vec(),
            actor: NetworkRecord::of(&agent.actor),
            dec_se: NetworkRecord::of(&vae.dec_se),
            dec_z: NetworkRecord::of(&vae.dec_z),
            dec: NetworkRecord::of(&vae.dec),
            dec_c: NetworkRecord::of(&vae.dec_c),
        }
    }
}

/// Trial `trial`'s agent (seed `trial`) for its wrapped environment `env`.
///
/// # Errors
/// `cfg` has no `[hyar]` table, or the agent refuses the action space.
pub fn make_agent(cfg: &Config, env: &Scaled<Guarded>, trial: u64) -> Result<Hyar, TrialError> {
    let hc = cfg.hyar.as_ref().ok_or_else(|| TrialError {
        message: "the configuration has no [hyar] table (run with --algo hyar)".into(),
    })?;
    Hyar::new(hc, env.obs_dim(), env.param_sizes(), trial).map_err(|e| TrialError {
        message: format!("trial {trial}: {e}"),
    })
}

/// Runs one HyAR trial of `cfg`; calls `progress` after every episode and evaluation of the
/// TD3 phase.
///
/// # Errors
/// See [`make_agent`].
pub fn run_hyar_trial(
    cfg: &Config,
    trial: u64,
    progress: &mut dyn FnMut(Progress),
) -> Result<TrialOutput, TrialError> {
    run_hyar_trial_with(cfg, trial, &mut |_| {}, progress)
}

/// [`run_hyar_trial`], calling `warmup_done` once the warm-up and the VAE's pre-training are
/// over, before the first TD3 episode (`pearl bench` times the phases apart).
///
/// # Errors
/// See [`make_agent`].
pub fn run_hyar_trial_with(
    cfg: &Config,
    trial: u64,
    warmup_done: &mut dyn FnMut(&Warmup),
    progress: &mut dyn FnMut(Progress),
) -> Result<TrialOutput, TrialError> {
    let (mut env, _) = crate::mpdqn::make_scaled_env(cfg)?;
    let mut agent = make_agent(cfg, &env, trial)?;
    let mut runner = HyarRunner::new(env.obs_dim());
    let mut rng = Pcg32::from_seed_stream(trial, streams::ENV);
    let mut eval_rng = Pcg32::from_seed_stream(trial, streams::EVAL);
    let mut warmup = Warmup {
        warmup_episodes: agent.config().warmup_episodes,
        warmup_steps: 0,
        vae_pretrain_steps: 0,
    };
    for k in 1..=warmup.warmup_episodes {
        let k = u32::try_from(k).unwrap_or(u32::MAX);
        let ep = runner.warmup_episode(&mut agent, &mut env, &mut rng);
        warmup.warmup_steps += u64::from(ep.steps);
        stopped(&env, trial, FaultPhase::Training { episode: k }).map_err(|e| TrialError {
            message: format!(
                "{} (an episode of HyAR's random-policy warm-up, not of the episode axis)",
                e.message
            ),
        })?;
    }
    warmup.vae_pretrain_steps = agent.pretrain_vae();
    warmup_done(&warmup);
    let mut out = crate::mpdqn::empty_output(cfg);
    for episode in 1..=cfg.episodes {
        let epsilon = agent.expl_noise();
        let te = runner.train_episode(&mut agent, &mut env, &mut rng);
        stopped(&env, trial, FaultPhase::Training { episode })?;
        agent.end_episode();
        let ep = te.episode;
        let record = EpisodeRecord {
            episode,
            ret: ep.ret,
            success: ep.success,
            steps: ep.steps,
            abstract_states: 0,
            abstract_actions: 0,
            epsilon,
        };
        crate::mpdqn::record_episode(cfg, &mut out, progress, record, |k| {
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
    out.artifacts
        .push((WARMUP_FILE.to_string(), json_bytes(&warmup)));
    let networks = HyarNetworksFile::of(&agent, &env, cfg.episodes);
    let bytes = serde_json::to_vec(&networks).map_err(|e| TrialError {
        message: format!("trial {trial}: {NETWORKS_FILE}: {e}"),
    })?;
    out.artifacts.push((NETWORKS_FILE.to_string(), bytes));
    Ok(out)
}
