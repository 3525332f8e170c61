//! HyAR-TD3's configuration: every hyperparameter of the authors' `main_embedding_goal_td3.py`,
//! `agents/P_TD3_relable.py` and `embedding/ActionRepresentation_vae.py`
//! (`TJU-DRL-LAB/self-supervised-rl`, `RL_with_Action_Representation/HyAR/`) that changes what
//! is computed, with the authors' Goal defaults, read from TOML with unknown keys refused and
//! every value checked (errors name the key, `bad value for `hyar.gamma``).

use serde::{Deserialize, Serialize};

use crate::config::PresetEnv;

/// HyAR-TD3's hyperparameters. The defaults ([`HyarConfig::goal`]) are the authors' for Goal.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HyarConfig {
    /// Most TD3-phase episodes (the episode budget; the warm-up is not counted).
    pub episodes: u64,
    /// Most TD3-phase environment steps (`--max_timesteps`; checked at each episode's start, as
    /// the authors' `while` loop does; 0 = no step budget).
    pub train_steps: u64,
    /// Greedy episodes after training.
    pub eval_episodes: u64,
    /// Most actions per episode (the loops' `max_steps`).
    pub horizon: u32,
    /// Random-policy episodes that fill the embedding buffer before the VAE's pre-training.
    pub warmup_episodes: u64,
    /// VAE steps of the pre-training (`vae_train(train_step = 5000)`; the authors' loop may run
    /// up to 10 more until its convergence test passes).
    pub vae_initial_steps: u64,
    /// VAE steps of each periodic update (`train_step = 1`).
    pub vae_update_steps: u64,
    /// A periodic VAE update after every this many TD3-phase episodes (`internal`).
    pub vae_update_every: u64,
    /// The periodic VAE updates start at this TD3-phase episode (`t >= 1000`).
    pub vae_update_after: u64,
    /// VAE minibatch (`VAE_batch_size`).
    pub vae_batch: usize,
    /// VAE Adam step size (`embed_lr`).
    pub vae_lr: f64,
    /// Width of the VAE's hidden layers (`hidden_size`).
    pub vae_hidden: usize,
    /// Dimension of the discrete actions' embedding (`discrete_emb_dim`).
    pub discrete_emb_dim: usize,
    /// Dimension of the parameters' latent (`parameter_emb_dim`).
    pub parameter_emb_dim: usize,
    /// Samples drawn to set the latent bounds and `recon_s` (`get_c_rate(batch_size = 5000)`).
    pub c_rate_samples: usize,
    /// The bounds are this percentile and its complement (`range_rate`).
    pub c_rate_percent: f64,
    /// Capacity of the embedding buffer (every transition, warm-up included).
    pub vae_replay_size: usize,
    /// Hidden layer widths of the actor and of each critic.
    pub hidden: Vec<usize>,
    /// TD3 minibatch.
    pub batch_size: usize,
    /// TD3-phase steps before the first TD3 update (`--start_timesteps`).
    pub learning_starts: u64,
    /// Discount.
    pub gamma: f64,
    /// Polyak factor of the targets.
    pub tau: f64,
    /// Actor Adam step size.
    pub lr_actor: f64,
    /// Critics' Adam step size.
    pub lr_critic: f64,
    /// Std of the target policy's smoothing noise.
    pub policy_noise: f64,
    /// Bound of that noise.
    pub noise_clip: f64,
    /// One actor update (and soft update) every this many critic updates.
    pub policy_freq: u64,
    /// The actor's gradient-norm limit (`clip_grad_norm_(…, 10.)`; 0 = none).
    pub actor_clip_grad: f64,
    /// TD3 replay capacity.
    pub replay_size: usize,
    /// Gaussian exploration std at the start (`--expl_noise_initial`).
    pub expl_noise_start: f64,
    /// Exploration std after `expl_noise_episodes` episodes (`--expl_noise`).
    pub expl_noise_final: f64,
    /// Episodes of the linear anneal (`--epsilon_steps`).
    pub expl_noise_episodes: u64,
    /// Std of the noise on a relabelled discrete embedding (0.1 in `P_TD3_relable.py`).
    pub relabel_noise: f64,
    /// A stored parameter latent is kept while its predicted state change's error stays below
    /// this factor times `recon_s` (`recon_s_rate * 5.0`).
    pub relabel_factor: f64,
    /// Factor on the rewards the agent learns from (the authors' Goal script leaves its 1/50
    /// commented out: 1).
    pub reward_scale: f64,
    /// The authors' in-training evaluation every this many TD3-phase steps: the current
    /// episode is finished greedily (not stored), then `periodic_eval_episodes` greedy episodes
    /// run (`--eval_freq`; 0 = none, as under PEARL's protocol).
    pub periodic_eval_every: u64,
    /// Greedy episodes of each in-training evaluation.
    pub periodic_eval_episodes: u64,
}

impl HyarConfig {
    /// The authors' Goal defaults (`main_embedding_goal_td3.py` and the files it imports).
    pub fn goal() -> Self {
        HyarConfig {
            episodes: 50_000,
            train_steps: 300_000,
            eval_episodes: 1_000,
            horizon: 150,
            warmup_episodes: 20_000,
            vae_initial_steps: 5_000,
            vae_update_steps: 1,
            vae_update_every: 10,
            vae_update_after: 1_000,
            vae_batch: 64,
            vae_lr: 1e-4,
            vae_hidden: 256,
            discrete_emb_dim: 6,
            parameter_emb_dim: 6,
            c_rate_samples: 5_000,
            c_rate_percent: 2.0,
            vae_replay_size: 2_000_000,
            hidden: vec![256, 256],
            batch_size: 128,
            learning_starts: 128,
            gamma: 0.99,
            tau: 0.005,
            lr_actor: 3e-4,
            lr_critic: 3e-4,
            policy_noise: 0.1,
            noise_clip: 0.5,
            policy_freq: 2,
            actor_clip_grad: 10.0,
            replay_size: 100_000,
            expl_noise_start: 1.0,
            expl_noise_final: 0.1,
            expl_noise_episodes: 1_000,
            relabel_noise: 0.1,
            relabel_factor: 5.0,
            reward_scale: 1.0,
            periodic_eval_every: 500,
            periodic_eval_episodes: 100,
        }
    }

    /// The latent bounds' border index in a sorted sample: `⌊percent · samples / 100⌋`.
    pub fn c_rate_border(&self) -> usize {
        // Cannot truncate meaningfully: both are checked (percent < 50, samples ≤ 1e6).
        (self.c_rate_percent * (self.c_rate_samples as f64 / 100.0)) as usize
    }

    /// Checks every value.
    ///
    /// # Errors
    /// [`HyarConfigError::Invalid`] naming the first bad key.
    pub fn validate(&self) -> Result<(), HyarConfigError> {
        let bad =
            |key: &'static str, message: String| Err(HyarConfigError::Invalid { key, message });
        let unit = |key: &'static str, v: f64| {
            if v.is_finite() && (0.0..=1.0).contains(&v) {
                Ok(())
            } else {
                bad(key, format!("{v} is not in [0, 1]"))
            }
        };
        let positive = |key: &'static str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                bad(key, format!("{v} is not a finite number above 0"))
            }
        };
        let nonneg = |key: &'static str, v: f64| {
            if v.is_finite() && v >= 0.0 {
                Ok(())
            } else {
                bad(key, format!("{v} is not a finite number at least 0"))
            }
        };
        let count = |key: &'static str, v: usize, lo: usize, hi: usize| {
            if (lo..=hi).contains(&v) {
                Ok(())
            } else {
                bad(key, format!("{v} is not in {lo}..={hi}"))
            }
        };
        if self.horizon == 0 {
            return bad("horizon", "must be at least 1".into());
        }
        if self.vae_initial_steps == 0 {
            return bad(
                "vae_initial_steps",
                "must be at least 1 (the latent bounds need a trained VAE)".into(),
            );
        }
        if self.vae_update_every == 0 {
            return bad(
                "vae_update_every",
                "must be at least 1 (set vae_update_steps = 0 for no periodic update)".into(),
            );
        }
        if self.vae_update_steps > 1_000_000 {
            return bad(
                "vae_update_steps",
                format!("{} is above 1000000", self.vae_update_steps),
            );
        }
        if self.vae_initial_steps > 100_000_000 {
            return bad(
                "vae_initial_steps",
                format!("{} is above 100000000", self.vae_initial_steps),
            );
        }
        count("vae_batch", self.vae_batch, 1, 65_536)?;
        positive("vae_lr", self.vae_lr)?;
        count("vae_hidden", self.vae_hidden, 1, 8192)?;
        count("discrete_emb_dim", self.discrete_emb_dim, 1, 256)?;
        count("parameter_emb_dim", self.parameter_emb_dim, 1, 256)?;
        count("c_rate_samples", self.c_rate_samples, 2, 1_000_000)?;
        if !(self.c_rate_percent.is_finite() && (0.0..50.0).contains(&self.c_rate_percent)) {
            return bad(
                "c_rate_percent",
                format!("{} is not in [0, 50)", self.c_rate_percent),
            );
        }
        if 2 * self.c_rate_border() >= self.c_rate_samples {
            return bad(
                "c_rate_percent",
                format!(
                    "{}% of {} samples leaves no sample between the bounds",
                    self.c_rate_percent, self.c_rate_samples
                ),
            );
        }
        count("vae_replay_size", self.vae_replay_size, 1, 100_000_000)?;
        if self.hidden.is_empty()
            || self.hidden.len() > 8
            || self.hidden.iter().any(|&h| h == 0 || h > 8192)
        {
            return bad(
                "hidden",
                format!("{:?}: give one to eight widths in 1..=8192", self.hidden),
            );
        }
        count("batch_size", self.batch_size, 1, 65_536)?;
        unit("gamma", self.gamma)?;
        unit("tau", self.tau)?;
        positive("lr_actor", self.lr_actor)?;
        positive("lr_critic", self.lr_critic)?;
        nonneg("policy_noise", self.policy_noise)?;
        nonneg("noise_clip", self.noise_clip)?;
        if self.policy_freq == 0 || self.policy_freq > 1_000_000 {
            return bad(
                "policy_freq",
                format!("{} is not in 1..=1000000", self.policy_freq),
            );
        }
        nonneg("actor_clip_grad", self.actor_clip_grad)?;
        if self.replay_size < self.batch_size || self.replay_size > 100_000_000 {
            return bad(
                "replay_size",
                format!(
                    "{} must be at least batch_size ({}) and at most 100000000",
                    self.replay_size, self.batch_size
                ),
            );
        }
        nonneg("expl_noise_start", self.expl_noise_start)?;
        nonneg("expl_noise_final", self.expl_noise_final)?;
        nonneg("relabel_noise", self.relabel_noise)?;
        nonneg("relabel_factor", self.relabel_factor)?;
        if !self.reward_scale.is_finite() {
            return bad(
                "reward_scale",
                format!("{} is not finite", self.reward_scale),
            );
        }
        Ok(())
    }
}

/// A bad HyAR configuration.
#[derive(Clone, Debug, PartialEq)]
pub enum HyarConfigError {
    /// The TOML did not parse, or a key is unknown, missing or of the wrong type (the message is
    /// the parser's, naming the key and position).
    Parse(String),
    /// A value out of its range.
    Invalid {
        /// The key.
        key: &'static str,
        /// What is wrong and what is allowed.
        message: String,
    },
}

impl core::fmt::Display for HyarConfigError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            HyarConfigError::Parse(m) => write!(f, "{m}"),
            HyarConfigError::Invalid { key, message } => {
                write!(f, "bad value for `hyar.{key}`: {message}")
            }
        }
    }
}

impl std::error::Error for HyarConfigError {}

/// A HyAR preset file: the environment and the `[hyar]` table.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HyarPreset {
    /// Always `"hyar"`.
    pub algo: String,
    /// The environment.
    pub env: PresetEnv,
    /// The hyperparameters.
    pub hyar: HyarConfig,
}

impl HyarPreset {
    /// Parses and checks a preset.
    ///
    /// # Errors
    /// [`HyarConfigError`] naming the key.
    pub fn from_toml(text: &str) -> Result<Self, HyarConfigError> {
        let p: HyarPreset =
            toml::from_str(text).map_err(|e| HyarConfigError::Parse(e.to_string()))?;
        if p.algo != "hyar" {
            return Err(HyarConfigError::Parse(format!(
                "`algo = \"{}\"`: this preset reader takes `algo = \"hyar\"`",
                p.algo
            )));
        }
        p.hyar.validate()?;
        Ok(p)
    }
}

/// The preset of the gym-goal validation, `presets/reference/soccer_gym_goal_hyar.toml`.
pub const GYM_GOAL_HYAR_PRESET: &str =
    include_str!("../presets/reference/soccer_gym_goal_hyar.toml");

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_gym_goal_preset_is_the_authors_defaults() {
        let p = HyarPreset::from_toml(GYM_GOAL_HYAR_PRESET).unwrap();
        assert_eq!(p.env, PresetEnv::GymGoal);
        assert_eq!(p.hyar, HyarConfig::goal());
        assert_eq!(p.hyar.c_rate_border(), 100);
    }

    #[test]
    fn bad_keys_and_values_are_named() {
        let text = GYM_GOAL_HYAR_PRESET;
        let unknown = text.replace("gamma = 0.99", "gamma = 0.99\ngama = 1");
        let e = HyarPreset::from_toml(&unknown).unwrap_err().to_string();
        assert!(e.contains("gama"), "{e}");
        let missing = text.replace("gamma = 0.99", "");
        let e = HyarPreset::from_toml(&missing).unwrap_err().to_string();
        assert!(e.contains("gamma"), "{e}");
        let wrong = text.replace("gamma = 0.99", "gamma = 1.5");
        let e = HyarPreset::from_toml(&wrong).unwrap_err().to_string();
        assert!(e.contains("hyar.gamma") && e.contains("1.5"), "{e}");
        let pct = text.replace("c_rate_percent = 2.0", "c_rate_percent = 50.0");
        let e = HyarPreset::from_toml(&pct).unwrap_err().to_string();
        assert!(e.contains("hyar.c_rate_percent"), "{e}");
        let freq = text.replace("policy_freq = 2", "policy_freq = 0");
        let e = HyarPreset::from_toml(&freq).unwrap_err().to_string();
        assert!(e.contains("hyar.policy_freq"), "{e}");
        let small = text.replace("replay_size = 100000", "replay_size = 10");
        let e = HyarPreset::from_toml(&small).unwrap_err().to_string();
        assert!(e.contains("hyar.replay_size"), "{e}");
        let lr = text.replace("vae_lr = 0.0001", "vae_lr = -1.0");
        let e = HyarPreset::from_toml(&lr).unwrap_err().to_string();
        assert!(e.contains("hyar.vae_lr"), "{e}");
        let algo = text.replace("algo = \"hyar\"", "algo = \"mpdqn\"");
        let e = HyarPreset::from_toml(&algo).unwrap_err().to_string();
        assert!(e.contains("algo"), "{e}");
    }
}
