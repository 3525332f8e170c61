//! MP-DQN's configuration: every hyperparameter of the authors' `run_goal_pdqn.py` and
//! `agents/pdqn.py` that changes what is computed, with the authors' Goal defaults, read from
//! TOML with unknown keys refused and every value checked (errors name the key).

use serde::{Deserialize, Serialize};

/// How the frozen passthrough layer (state → action parameters) of the parameter network starts.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum InitMode {
    /// The authors' hand-crafted linear policy (`run_goal_pdqn.py`, `initialise_params = True`):
    /// gym-goal only.
    Authors,
    /// All zero (the authors' `ParamActor` before `set_action_parameter_passthrough_weights`).
    Zero,
    /// PyTorch's default `nn.Linear` draw, `U(−1/√in, 1/√in)` for weights and bias.
    Random,
}

impl InitMode {
    /// The name used in TOML.
    pub fn as_str(self) -> &'static str {
        match self {
            InitMode::Authors => "authors",
            InitMode::Zero => "zero",
            InitMode::Random => "random",
        }
    }
}

/// MP-DQN's hyperparameters (P-DQN with `multipass = false`). The defaults
/// ([`MpdqnConfig::goal`]) are the authors' for Goal.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MpdqnConfig {
    /// Multi-pass Q (MP-DQN) or one pass over all parameters (P-DQN).
    pub multipass: bool,
    /// Training episodes.
    pub episodes: u64,
    /// Greedy episodes after training.
    pub eval_episodes: u64,
    /// Most actions per episode (the training loop's `max_steps`).
    pub horizon: u32,
    /// Hidden layer widths of both networks.
    pub hidden: Vec<usize>,
    /// Minibatch size.
    pub batch_size: usize,
    /// Discount.
    pub gamma: f64,
    /// Adam step size of the Q-network (`learning_rate_actor`).
    pub lr_q: f64,
    /// Adam step size of the parameter network (`learning_rate_actor_param`).
    pub lr_param: f64,
    /// Polyak factor of the Q target (`tau_actor`).
    pub tau_q: f64,
    /// Polyak factor of the parameter target (`tau_actor_param`).
    pub tau_param: f64,
    /// Replay capacity in transitions.
    pub replay_size: usize,
    /// Transitions stored before the first update (`initial_memory_threshold`; the first update
    /// also waits for `batch_size` transitions).
    pub learning_starts: usize,
    /// Gradient-norm limit for both networks (`clip_grad`; 0 = no clipping).
    pub clip_grad: f64,
    /// Factor on the rewards the agent learns from.
    pub reward_scale: f64,
    /// ε at the start.
    pub epsilon_start: f64,
    /// ε after `epsilon_episodes` episodes.
    pub epsilon_final: f64,
    /// Episodes of the linear ε anneal (`epsilon_steps`).
    pub epsilon_episodes: u64,
    /// Ornstein–Uhlenbeck noise on the chosen parameters (`use_ornstein_noise`); when off, a
    /// random action takes uniform random parameters.
    pub ou_noise: bool,
    /// OU mean.
    pub ou_mu: f64,
    /// OU mean reversion.
    pub ou_theta: f64,
    /// OU scale.
    pub ou_sigma: f64,
    /// Std of the Q-network's output-layer weights (`output_layer_init_std`).
    pub q_output_std: f64,
    /// Std of the parameter network's output-layer weights.
    pub param_output_std: f64,
    /// The passthrough layer's start.
    pub init: InitMode,
}

impl MpdqnConfig {
    /// The authors' Goal defaults (`run_goal_pdqn.py`'s click defaults).
    pub fn goal() -> Self {
        MpdqnConfig {
            multipass: true,
            episodes: 20_000,
            eval_episodes: 1_000,
            horizon: 150,
            hidden: vec![256],
            batch_size: 128,
            gamma: 0.95,
            lr_q: 1e-3,
            lr_param: 1e-5,
            tau_q: 0.1,
            tau_param: 0.001,
            replay_size: 20_000,
            learning_starts: 128,
            clip_grad: 1.0,
            reward_scale: 1.0 / 50.0,
            epsilon_start: 1.0,
            epsilon_final: 0.01,
            epsilon_episodes: 1_000,
            ou_noise: true,
            ou_mu: 0.0,
            ou_theta: 0.15,
            ou_sigma: 0.0001,
            q_output_std: 1e-5,
            param_output_std: 1e-5,
            init: InitMode::Authors,
        }
    }

    /// Checks every value.
    ///
    /// # Errors
    /// [`ConfigError::Invalid`] naming the first bad key.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let bad = |key: &'static str, message: String| Err(ConfigError::Invalid { key, message });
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
        let finite_nonneg = |key: &'static str, v: f64| {
            if v.is_finite() && v >= 0.0 {
                Ok(())
            } else {
                bad(key, format!("{v} is not a finite number at least 0"))
            }
        };
        if self.horizon == 0 {
            return bad("horizon", "must be at least 1".into());
        }
        if self.hidden.is_empty()
            || self.hidden.contains(&0)
            || self.hidden.iter().any(|&h| h > 8192)
        {
            return bad(
                "hidden",
                format!("{:?}: give one to eight widths in 1..=8192", self.hidden),
            );
        }
        if self.hidden.len() > 8 {
            return bad("hidden", format!("{} layers; at most 8", self.hidden.len()));
        }
        if !(1..=65_536).contains(&self.batch_size) {
            return bad(
                "batch_size",
                format!("{} is not in 1..=65536", self.batch_size),
            );
        }
        unit("gamma", self.gamma)?;
        positive("lr_q", self.lr_q)?;
        positive("lr_param", self.lr_param)?;
        unit("tau_q", self.tau_q)?;
        unit("tau_param", self.tau_param)?;
        if self.replay_size < self.batch_size || self.replay_size > 100_000_000 {
            return bad(
                "replay_size",
                format!(
                    "{} must be at least batch_size ({}) and at most 100000000",
                    self.replay_size, self.batch_size
                ),
            );
        }
        finite_nonneg("clip_grad", self.clip_grad)?;
        if !self.reward_scale.is_finite() {
            return bad(
                "reward_scale",
                format!("{} is not finite", self.reward_scale),
            );
        }
        unit("epsilon_start", self.epsilon_start)?;
        unit("epsilon_final", self.epsilon_final)?;
        if !self.ou_mu.is_finite() {
            return bad("ou_mu", format!("{} is not finite", self.ou_mu));
        }
        unit("ou_theta", self.ou_theta)?;
        finite_nonneg("ou_sigma", self.ou_sigma)?;
        finite_nonneg("q_output_std", self.q_output_std)?;
        finite_nonneg("param_output_std", self.param_output_std)?;
        Ok(())
    }
}

/// A bad configuration.
#[derive(Clone, Debug, PartialEq)]
pub enum ConfigError {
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

impl core::fmt::Display for ConfigError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            ConfigError::Parse(m) => write!(f, "{m}"),
            ConfigError::Invalid { key, message } => {
                write!(f, "bad value for `mpdqn.{key}`: {message}")
            }
        }
    }
}

impl std::error::Error for ConfigError {}

/// The domain a preset trains on.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PresetEnv {
    /// gym-goal's `Goal-v0` (pearl's Soccer, `soccer_variant = "gym-goal"`), through the
    /// authors' wrappers.
    GymGoal,
}

/// A preset file: the environment and the `[mpdqn]` table.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Preset {
    /// Always `"mpdqn"`.
    pub algo: String,
    /// The environment.
    pub env: PresetEnv,
    /// The hyperparameters.
    pub mpdqn: MpdqnConfig,
}

impl Preset {
    /// Parses and checks a preset.
    ///
    /// # Errors
    /// [`ConfigError`] naming the key.
    pub fn from_toml(text: &str) -> Result<Self, ConfigError> {
        let p: Preset = toml::from_str(text).map_err(|e| ConfigError::Parse(e.to_string()))?;
        if p.algo != "mpdqn" {
            return Err(ConfigError::Parse(format!(
                "`algo = \"{}\"`: this preset reader takes `algo = \"mpdqn\"`",
                p.algo
            )));
        }
        p.mpdqn.validate()?;
        Ok(p)
    }
}

/// The preset of the gym-goal validation, `presets/reference/soccer_gym_goal_mpdqn.toml`.
pub const GYM_GOAL_PRESET: &str = include_str!("../presets/reference/soccer_gym_goal_mpdqn.toml");

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_gym_goal_preset_is_the_authors_defaults() {
        let p = Preset::from_toml(GYM_GOAL_PRESET).unwrap();
        assert_eq!(p.env, PresetEnv::GymGoal);
        assert_eq!(p.mpdqn, MpdqnConfig::goal());
    }

    #[test]
    fn bad_keys_and_values_are_named() {
        let unknown = GYM_GOAL_PRESET.replace("gamma = 0.95", "gamma = 0.95\ngama = 1");
        let e = Preset::from_toml(&unknown).unwrap_err().to_string();
        assert!(e.contains("gama"), "{e}");
        let missing = GYM_GOAL_PRESET.replace("gamma = 0.95", "");
        let e = Preset::from_toml(&missing).unwrap_err().to_string();
        assert!(e.contains("gamma"), "{e}");
        let wrong = GYM_GOAL_PRESET.replace("gamma = 0.95", "gamma = 1.5");
        let e = Preset::from_toml(&wrong).unwrap_err().to_string();
        assert!(e.contains("mpdqn.gamma") && e.contains("1.5"), "{e}");
        let init = GYM_GOAL_PRESET.replace("init = \"authors\"", "init = \"kaiming\"");
        let e = Preset::from_toml(&init).unwrap_err().to_string();
        assert!(e.contains("kaiming") && e.contains("init"), "{e}");
        let small = GYM_GOAL_PRESET.replace("replay_size = 20000", "replay_size = 10");
        let e = Preset::from_toml(&small).unwrap_err().to_string();
        assert!(e.contains("mpdqn.replay_size"), "{e}");
    }
}
