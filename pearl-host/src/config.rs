//! The experiment configuration: one [`Config`] per run, resolved from a preset plus overrides.
//!
//! Resolution order (later wins): the embedded preset ([`crate::presets`]), then `--config FILE`
//! (a partial TOML file with the same keys), then flags such as `--episodes`, then every
//! `--set key=value` in command-line order. Nested keys are written with a dot:
//! `--set compat.bootstrap=gamma-k`.
//!
//! Every preset holds every key, so a key that the preset does not have is unknown: it is an
//! error naming the key and where it came from (file and line, or the `--set` argument).
//! [`Config::validate`] then checks each value's range with one message per key.

use std::fmt;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

// The configuration's enums are pearl-core's and the envs' own types (their serde names are the
// file format, their clap names the command line's), re-exported here under the names the host
// has always used for them.
pub use envs::any::Domain;
pub use envs::soccer::{KickTo, SoccerVariant};
pub use pearl_core::agent::{
    BetaMode, Bootstrap, ClusterPoints, ClusterValue, ConcreteQ, Kernel, NonFinite, StuckTarget,
    Variant,
};
pub use pearl_core::apt::Sampling;
pub use pearl_core::cluster::NamedSchedule;
pub use pearl_core::refine::Dispersion;

/// The `[capacity]` table of a configuration: the user's choice of arena capacities, from
/// which [`crate::trial::capacity`] derives pearl-core's [`pearl_core::agent::Capacity`] (the
/// arena sizes). pearl-core has no heap, so every arena has a fixed capacity chosen here,
/// allocated once per trial. An exhausted arena stops refinement and is counted, never a crash.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CapacityTable {
    /// SPA-CAT nodes, internal and leaves (at most 65 535: `NodeId` is a `u16`).
    pub state_nodes: u32,
    /// Action-parameter-tree nodes over all abstract states.
    pub apt_nodes: u32,
    /// Flexible refinement: the reservoir's samples per abstract state (`compat.cluster_points
    /// = "reservoir"`), or the most distinct interval states one split clusters
    /// (`"interval-states"`; a uniform random subset beyond).
    pub samples_per_state: u32,
}

/// Reference-compatibility switches: where the reference code differs from the paper
/// (docs/algorithm.md §6). The `paper-tables` presets take the paper's side, the `reference` ones the code's.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Compat {
    /// Uniform refinement bisects one variable whatever `variables_to_split` says (reference bug).
    pub variables_to_split_bug: bool,
    /// Bootstrap discount after a k-step abstract action.
    pub bootstrap: Bootstrap,
    /// Dispersion of V̂ in the heterogeneity.
    pub value_dispersion: Dispersion,
    /// Dispersion of the TD errors in the heterogeneity.
    pub td_dispersion: Dispersion,
    /// The value that flexible refinement clusters.
    pub cluster_value: ClusterValue,
    /// Merge clusters whose J centroids are closer than 0.1 (and down to `max_clusters`) before
    /// the SVM, as the reference's `FlexibleRefinement.merge_clusters` does.
    pub merge_close_clusters: bool,
    /// The Ward cut's distance-threshold schedule (absent in run directories written before
    /// the key existed, which ran with `exact`).
    #[serde(default)]
    pub threshold_schedule: NamedSchedule,
    /// How the concrete Q table behind δ̂ is kept (absent in run directories written before the
    /// key existed, which ran with `live`).
    #[serde(default)]
    pub concrete_q: ConcreteQ,
    /// Which points a flexible split clusters: `reservoir` (pearl's sample reservoir) or
    /// `interval-states` (every distinct concrete state of the interval with its mean δ̂, as
    /// the reference). Written to `config.toml` only when not `reservoir`, so that
    /// configurations written before the key existed read (and fingerprint) the same.
    #[serde(default, skip_serializing_if = "ClusterPoints::is_default")]
    pub cluster_points: ClusterPoints,
    /// The environment's own time limit (Soccer's 100 macro-steps) is terminal: no bootstrap.
    pub timeout_is_terminal: bool,
}

/// Environment options.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EnvOptions {
    /// Stochasticity on: Office/Transport slip (p = 0.1), Soccer entity noise.
    pub noise: bool,
    /// Soccer only: which rules.
    pub soccer_variant: SoccerVariant,
    /// Soccer only: the kick-to target.
    pub kick_to: KickTo,
    /// A NaN or infinite reward or observation: an error (default) or clamped and counted.
    /// Written to `config.toml` only when not the default, so that configurations written
    /// before the key existed read (and fingerprint) the same.
    #[serde(default, skip_serializing_if = "NonFinite::is_default")]
    pub nonfinite: NonFinite,
}

/// The `[plus]` table: learning switches beyond the paper and the reference code (issue 15, the
/// `plus` preset family; docs/results/PLUS.md). Every default is the reference's behaviour, and
/// the table is written to `config.toml` only when some key differs from its default, so that
/// every other run directory reads (and fingerprints) as before the table existed. A preset
/// without the table has the defaults, and `--set plus.KEY=VALUE` works on every preset.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Plus {
    /// The Q value every abstract (state, action) pair starts with (default 0; pearl-core's
    /// [`pearl_core::agent::AgentConfig::q_init`]). Finite, within ±1e6.
    pub q_init: f64,
    /// The TD step size's decay per training episode: episode `e` (0-based) learns with
    /// `max(alpha · alpha_decay^e, alpha_min)` (default 1: constant `alpha`). In (0, 1].
    pub alpha_decay: f64,
    /// Floor of the decayed step size (default 0). In [0, alpha].
    pub alpha_min: f64,
    /// The TD target after a step that left the concrete state unchanged: `bootstrap` (default)
    /// or `repeat` (the value of repeating it for ever, r/(1 − γ); pearl-core's
    /// [`StuckTarget`]).
    pub stuck_target: StuckTarget,
    /// In greedy episodes, one uniformly random primitive action right after a step that left
    /// the concrete state unchanged (default `false`; pearl-core's
    /// [`pearl_core::agent::AgentConfig::stuck_escape`]). A table from before the key reads
    /// as `false`.
    #[serde(default)]
    pub stuck_escape: bool,
    /// In greedy episodes, the probability that a decision takes one uniformly random
    /// primitive action (default 0; pearl-core's
    /// [`pearl_core::agent::AgentConfig::eval_epsilon`]). In [0, 1]; a table from before the
    /// key reads as 0.
    #[serde(default)]
    pub eval_epsilon: f64,
    /// In greedy episodes, the loop breaker's window (default 0: off; pearl-core's
    /// [`pearl_core::agent::AgentConfig::loop_escape`]). At most 16; a table from before the key
    /// reads as 0.
    #[serde(default)]
    pub loop_escape: u8,
    /// In greedy episodes, the arg-max over the leaf's tried actions only (Q not `q_init`)
    /// when it has one (default `false`; pearl-core's
    /// [`pearl_core::agent::AgentConfig::greedy_tried`]); the exported policy stores that
    /// choice. Written to `config.toml` only when `true`, so that every `[plus]` table written
    /// before the key existed reads, and fingerprints, as before.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub greedy_tried: bool,
    /// Each abstract (state, action) pair's `n`-th TD update learns with `max(1/n, α)`
    /// (default `false`: the constant step; pearl-core's
    /// [`pearl_core::agent::AgentConfig::alpha_visits`]). Written to `config.toml` only when
    /// `true`, as `greedy_tried`.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub alpha_visits: bool,
    /// Training's exploratory decisions take, within a uniformly random label, an abstract
    /// action with the fewest updates (default `false`: uniformly random; pearl-core's
    /// [`pearl_core::agent::AgentConfig::explore_visits`]). Written to `config.toml` only
    /// when `true`, as `greedy_tried`.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub explore_visits: bool,
    /// Action parameters that no bisection cuts, as `[label, parameter]` pairs, e.g.
    /// `[[0, 1]]` for Soccer's kick-to `y`, which the environment ignores (default empty:
    /// every parameter is cut; pearl-core's
    /// [`pearl_core::agent::AgentConfig::frozen_params`]). Written to `config.toml` only when
    /// not empty, as `greedy_tried`.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub frozen_params: Vec<[u32; 2]>,
    /// An optimism bonus in the TD target as a share of the domain's goal reward `R`
    /// (envs' `DomainOptions::goal_reward`: Office 1 000, Pinball and Transport 10 000,
    /// Soccer 200, gym-goal Soccer 50): the target bootstraps from `max [Q + b·R/√n]` over
    /// the next state's pairs, `n` a pair's update count, untried pairs at their Q (default
    /// `0.0`: the plain `max Q`; pearl-core's
    /// [`pearl_core::agent::AgentConfig::bootstrap_bonus`], which takes `b·R`). Finite and
    /// in [0, 100]. Written to `config.toml` only when not 0, as `greedy_tried`.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub bootstrap_bonus: f64,
    /// Training episodes `[start, end]` over which `bootstrap_bonus` fades: the whole bonus up
    /// to episode `start` (0-based), then linearly down to 0 at episode `end`, 0 after
    /// (default empty: never fades; pearl-core's
    /// [`pearl_core::agent::AgentConfig::bootstrap_bonus_fade`]). Empty or two episode
    /// numbers with `start <= end`. Written to `config.toml` only when not empty, as
    /// `greedy_tried`.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub bootstrap_bonus_fade: Vec<u32>,
    /// Greedy episodes and the exported policy play the arg-max of an average of Q: after each
    /// training episode every pair's average moves this fraction of the way to its Q (an
    /// exponential moving average over about `1 / greedy_average` episodes; a split's new
    /// pairs start at their Q), while training still learns and acts on Q itself (default
    /// `0.0`: the greedy policy plays Q; pearl-core's
    /// [`pearl_core::agent::AgentConfig::greedy_average`]). In [0, 1]. Written to
    /// `config.toml` only when not 0, as `greedy_tried`.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub greedy_average: f64,
    /// Refinement phases split nothing until a training episode has succeeded (default
    /// `false`: refinement from the first phase on; pearl-core's
    /// [`pearl_core::agent::AgentConfig::refine_after_success`]). Written to `config.toml`
    /// only when `true`, as `greedy_tried`.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub refine_after_success: bool,
    /// Greedy episodes and the exported policy play a guarded policy: at each evaluation the
    /// current greedy policy (the candidate) and the incumbent each play this many validation
    /// episodes on the same draws, and the candidate replaces the incumbent only when it
    /// succeeds at least as often; the evaluation then plays the incumbent (default `0`: no
    /// guard; pearl-core's [`pearl_core::agent::AgentConfig::guard_episodes`]). The validation
    /// episodes, `2 · guard_episodes` per evaluation, learn nothing. At most
    /// [`MAX_GUARD_EPISODES`]. Written to `config.toml` only when not 0, as `greedy_tried`.
    #[serde(default, skip_serializing_if = "is_zero_u32")]
    pub guard_episodes: u32,
    /// Under [`Plus::guard_episodes`], the incumbent is judged by all its validation episodes
    /// since it became the incumbent: the candidate replaces it when the candidate's success
    /// rate is at least that pooled rate (default `false`: this evaluation's episodes against
    /// each other; pearl-core's [`pearl_core::agent::AgentConfig::guard_pool`]). No more
    /// episodes are played. Needs `guard_episodes` > 0. Written to `config.toml` only when
    /// `true`, as `greedy_tried`.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub guard_pool: bool,
}

/// The largest [`Plus::guard_episodes`].
pub const MAX_GUARD_EPISODES: u32 = 10_000;

/// `skip_serializing_if` of a count whose default is 0.
fn is_zero_u32(x: &u32) -> bool {
    *x == 0
}

/// `skip_serializing_if` of a key whose default is 0.
fn is_zero(x: &f64) -> bool {
    *x == 0.0
}

impl Default for Plus {
    fn default() -> Self {
        Plus {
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
            frozen_params: Vec::new(),
            bootstrap_bonus: 0.0,
            bootstrap_bonus_fade: Vec::new(),
            greedy_average: 0.0,
            refine_after_success: false,
            guard_episodes: 0,
            guard_pool: false,
        }
    }
}

impl Plus {
    /// [`Plus::frozen_params`] as pearl-core's per-label bit masks (valid pairs only; the
    /// configuration's validation refuses the others).
    pub fn frozen_masks(&self) -> [u8; pearl_core::space::MAX_ACTIONS] {
        let mut m = [0u8; pearl_core::space::MAX_ACTIONS];
        for &[label, param] in &self.frozen_params {
            if let Some(x) = m.get_mut(label as usize)
                && param < 8
            {
                *x |= 1 << param;
            }
        }
        m
    }

    /// The `[plus]` keys that `config.toml` leaves out when they are at their default (so that
    /// older configurations read and fingerprint as before), with those defaults: what
    /// [`Config::resolve`] writes out for `--set` to find, and what `pearl report` names for a
    /// run whose configuration lacks them.
    pub fn omitted_defaults() -> [(&'static str, toml::Value); 10] {
        [
            ("greedy_tried", toml::Value::Boolean(false)),
            ("alpha_visits", toml::Value::Boolean(false)),
            ("explore_visits", toml::Value::Boolean(false)),
            ("frozen_params", toml::Value::Array(Vec::new())),
            ("bootstrap_bonus", toml::Value::Float(0.0)),
            ("bootstrap_bonus_fade", toml::Value::Array(Vec::new())),
            ("greedy_average", toml::Value::Float(0.0)),
            ("refine_after_success", toml::Value::Boolean(false)),
            ("guard_episodes", toml::Value::Integer(0)),
            ("guard_pool", toml::Value::Boolean(false)),
        ]
    }

    /// `true` when every key has its default (the reference's behaviour).
    pub fn is_default(&self) -> bool {
        *self == Plus::default()
    }

    /// The `[plus]` table's checks of [`Config::validate`] (`alpha` is the top-level step size).
    fn validate(&self, alpha: f64) -> Result<(), ConfigError> {
        if !(self.q_init.is_finite() && (-1e6..=1e6).contains(&self.q_init)) {
            return Err(ConfigError::key(
                "plus.q_init",
                format!("must be finite and within ±1e6, got {}", self.q_init),
            ));
        }
        if !(self.alpha_decay > 0.0 && self.alpha_decay <= 1.0) {
            return Err(ConfigError::key(
                "plus.alpha_decay",
                format!("must be in (0, 1], got {}", self.alpha_decay),
            ));
        }
        if self.loop_escape > pearl_core::agent::MAX_LOOP_ESCAPE {
            return Err(ConfigError::key(
                "plus.loop_escape",
                format!(
                    "must be at most {}, got {}",
                    pearl_core::agent::MAX_LOOP_ESCAPE,
                    self.loop_escape
                ),
            ));
        }
        if !(self.bootstrap_bonus.is_finite() && (0.0..=100.0).contains(&self.bootstrap_bonus)) {
            return Err(ConfigError::key(
                "plus.bootstrap_bonus",
                format!(
                    "must be finite and in [0, 100] (a share of the goal reward), got {}",
                    self.bootstrap_bonus
                ),
            ));
        }
        if !(0.0..=1.0).contains(&self.greedy_average) {
            return Err(ConfigError::key(
                "plus.greedy_average",
                format!(
                    "must be in [0, 1] (the share of the way to Q an average moves after each \
                     training episode; 0 = off), got {}",
                    self.greedy_average
                ),
            ));
        }
        if self.guard_episodes > MAX_GUARD_EPISODES {
            return Err(ConfigError::key(
                "plus.guard_episodes",
                format!(
                    "must be at most {MAX_GUARD_EPISODES} (validation episodes per policy at each \
                     evaluation; 0 = off), got {}",
                    self.guard_episodes
                ),
            ));
        }
        if self.guard_pool && self.guard_episodes == 0 {
            return Err(ConfigError::key(
                "plus.guard_pool",
                "pools the guard's validation episodes, so it needs plus.guard_episodes > 0 \
                 (got 0); set plus.guard_episodes (the presets use 50) or leave guard_pool false"
                    .to_string(),
            ));
        }
        match self.bootstrap_bonus_fade[..] {
            [] => {}
            [start, end] if start <= end => {}
            [start, end] => {
                return Err(ConfigError::key(
                    "plus.bootstrap_bonus_fade",
                    format!(
                        "the fade must end no earlier than it starts ([start, end] with start <= end), got [{start}, {end}]"
                    ),
                ));
            }
            _ => {
                return Err(ConfigError::key(
                    "plus.bootstrap_bonus_fade",
                    format!(
                        "must be empty (no fade) or two training episodes [start, end], got {} values",
                        self.bootstrap_bonus_fade.len()
                    ),
                ));
            }
        }
        if !(0.0..=1.0).contains(&self.eval_epsilon) {
            return Err(ConfigError::key(
                "plus.eval_epsilon",
                format!("must be in [0, 1], got {}", self.eval_epsilon),
            ));
        }
        if !(self.alpha_min >= 0.0 && self.alpha_min <= alpha) {
            return Err(ConfigError::key(
                "plus.alpha_min",
                format!(
                    "must be in [0, alpha] (alpha is {alpha}), got {}",
                    self.alpha_min
                ),
            ));
        }
        Ok(())
    }
}

/// The learner a run trains (`pearl train --algo`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum Algo {
    /// PEARL (pearl-core's agent), the default.
    #[default]
    Pearl,
    /// The MP-DQN baseline (pearl-baselines), its hyperparameters in the `[mpdqn]` table.
    Mpdqn,
    /// The HyAR-TD3 baseline (pearl-baselines), its hyperparameters in the `[hyar]` table.
    Hyar,
}

impl Algo {
    /// Every learner, PEARL first, then the baselines in the paper's order.
    pub const ALL: [Algo; 3] = [Algo::Pearl, Algo::Mpdqn, Algo::Hyar];

    /// The name in reports, tables and figure legends (`PEARL`, `MP-DQN`, `HyAR`).
    pub fn display_name(self) -> &'static str {
        match self {
            Algo::Pearl => "PEARL",
            Algo::Mpdqn => "MP-DQN",
            Algo::Hyar => "HyAR",
        }
    }

    /// The name in `config.toml` and on the command line.
    pub fn as_str(self) -> &'static str {
        match self {
            Algo::Pearl => "pearl",
            Algo::Mpdqn => "mpdqn",
            Algo::Hyar => "hyar",
        }
    }

    /// PEARL, the default (then `algo` is not written to `config.toml`, so that PEARL's run
    /// directories read and fingerprint as before the key existed).
    pub fn is_pearl(&self) -> bool {
        *self == Algo::Pearl
    }
}

impl fmt::Display for Algo {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// The keys an MP-DQN run shares with PEARL's protocol: the top-level key and its twin in the
/// `[mpdqn]` table are always equal ([`Config::resolve`] sets both, [`Config::validate`] checks).
pub const MPDQN_SHARED_KEYS: [&str; 3] = ["episodes", "horizon", "eval_episodes"];

/// The keys a HyAR run shares with PEARL's protocol, as [`MPDQN_SHARED_KEYS`] for `[hyar]`.
pub const HYAR_SHARED_KEYS: [&str; 3] = ["episodes", "horizon", "eval_episodes"];

/// Everything one trial needs besides its seed. Written to `DIR/config.toml` by `pearl train`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Config {
    /// The learner (absent, and `pearl`, in PEARL's run directories).
    #[serde(default, skip_serializing_if = "Algo::is_pearl")]
    pub algo: Algo,
    /// The domain.
    pub domain: Domain,
    /// Uniform or flexible refinement.
    pub variant: Variant,
    /// Training episodes per trial.
    pub episodes: u32,
    /// Primitive-step cap per episode, h.
    pub horizon: u32,
    /// TD step size α.
    pub alpha: f64,
    /// Discount γ.
    pub gamma: f64,
    /// Trace decay λ.
    pub lambda: f64,
    /// Initial exploration rate ε.
    pub epsilon_start: f64,
    /// ε ← max(ε·epsilon_decay, epsilon_min) after every training episode.
    pub epsilon_decay: f64,
    /// Floor of ε.
    pub epsilon_min: f64,
    /// Greedy evaluation after every `eval_every`-th training episode (none when it exceeds
    /// `episodes`; the trial then has no final success rate).
    pub eval_every: u32,
    /// Greedy episodes per evaluation.
    pub eval_episodes: u32,
    /// A refinement phase every this many training episodes.
    pub n_refine: u32,
    /// How β evolves.
    pub beta_mode: BetaMode,
    /// Initial β (`td-to-v`).
    pub beta_start: f64,
    /// β decrease per refinement phase (`td-to-v`).
    pub beta_decay: f64,
    /// Floor of β (`td-to-v`).
    pub beta_min: f64,
    /// At most this many abstract states refined per phase.
    pub k_cap: u32,
    /// At most this many abstract actions refined per phase.
    pub k_cap_actions: u32,
    /// Flexible: at most this many clusters.
    pub max_clusters: u32,
    /// Uniform: variables bisected per refined state.
    pub variables_to_split: u32,
    /// Flexible: the classifier.
    pub kernel: Kernel,
    /// A continuous interval is refinable while wider than this.
    pub min_width: f64,
    /// How a concrete parameter is drawn inside an abstract action.
    pub sampling: Sampling,
    /// Initial state abstraction: stages of variable indices; each stage bisects its variables
    /// in every leaf (the reference's `initial_refinement_order`).
    pub initial_split: Vec<Vec<u32>>,
    /// Initial action abstraction: bisections of every parameter interval (Soccer: 3).
    pub initial_action_bisections: u32,
    /// Arena capacities.
    pub capacity: CapacityTable,
    /// Reference-compatibility switches.
    pub compat: Compat,
    /// Environment options.
    pub env: EnvOptions,
    /// Learning switches beyond the reference (the `plus` family); absent means the defaults.
    #[serde(default, skip_serializing_if = "Plus::is_default")]
    pub plus: Plus,
    /// `algo = "mpdqn"` only: MP-DQN's hyperparameters, pearl-baselines' own
    /// [`baselines::config::MpdqnConfig`] (its `episodes`, `horizon` and `eval_episodes` equal
    /// the top-level keys: the run follows PEARL's protocol; the PEARL keys such as `alpha` are
    /// then unused).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mpdqn: Option<baselines::config::MpdqnConfig>,
    /// `algo = "hyar"` only: HyAR-TD3's hyperparameters, pearl-baselines' own
    /// [`baselines::hyar_config::HyarConfig`] (its `episodes`, `horizon` and `eval_episodes`
    /// equal the top-level keys; its `train_steps` and `periodic_eval_every` are 0: PEARL's
    /// budget and evaluation schedule).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub hyar: Option<baselines::hyar_config::HyarConfig>,
}

/// Where a configuration value came from, for error messages.
#[derive(Clone, Debug, PartialEq)]
pub enum Origin {
    /// An embedded preset, e.g. `paper-tables/office_flexible`.
    Preset(String),
    /// A TOML file, with the 1-based line of the key when known.
    File {
        /// The file.
        path: PathBuf,
        /// The 1-based line.
        line: Option<usize>,
    },
    /// A dedicated command-line flag such as `--episodes`.
    Flag(String),
    /// A `--set key=value` argument (the whole argument).
    Set(String),
}

impl fmt::Display for Origin {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Origin::Preset(name) => write!(f, "preset {name}"),
            Origin::File {
                path,
                line: Some(line),
            } => write!(f, "{}: line {line}", path.display()),
            Origin::File { path, line: None } => write!(f, "{}", path.display()),
            Origin::Flag(flag) => write!(f, "{flag}"),
            Origin::Set(arg) => write!(f, "--set {arg}"),
        }
    }
}

/// A configuration error: the key at fault (dotted, e.g. `compat.bootstrap`), where its value
/// came from, and what is wrong.
#[derive(Clone, Debug, PartialEq)]
pub struct ConfigError {
    /// The dotted key, when the error concerns one key.
    pub key: Option<String>,
    /// Where the offending value came from, when known.
    pub origin: Option<Origin>,
    /// What is wrong.
    pub message: String,
}

impl ConfigError {
    fn key(key: &str, message: impl Into<String>) -> Self {
        ConfigError {
            key: Some(key.to_string()),
            origin: None,
            message: message.into(),
        }
    }
}

impl fmt::Display for ConfigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if let Some(origin) = &self.origin {
            write!(f, "{origin}: ")?;
        }
        if let Some(key) = &self.key {
            write!(f, "key `{key}`: ")?;
        }
        f.write_str(&self.message)
    }
}

impl std::error::Error for ConfigError {}

/// One override of one (dotted) key.
#[derive(Clone, Debug, PartialEq)]
pub struct Override {
    /// The dotted key, e.g. `alpha` or `capacity.state_nodes`.
    pub key: String,
    /// The new value.
    pub value: toml::Value,
    /// Where it came from.
    pub origin: Origin,
}

impl Override {
    /// An override from a `--set key=value` argument. The value is read as a TOML value
    /// (`0.1`, `true`, `[[0, 1]]`, `"linear"`); anything that is not valid TOML is taken as a
    /// string, so `--set kernel=rff` needs no quotes.
    ///
    /// # Errors
    /// The argument has no `=` or an empty key.
    pub fn from_set(arg: &str) -> Result<Self, ConfigError> {
        let origin = Origin::Set(arg.to_string());
        let Some((key, raw)) = arg.split_once('=') else {
            return Err(ConfigError {
                key: None,
                origin: Some(origin),
                message: "expected KEY=VALUE, e.g. --set alpha=0.1".into(),
            });
        };
        let key = key.trim();
        if key.is_empty() {
            return Err(ConfigError {
                key: None,
                origin: Some(origin),
                message: "empty key before `=`".into(),
            });
        }
        let raw = raw.trim();
        let value = match toml::from_str::<toml::Table>(&format!("v = {raw}")) {
            Ok(mut t) => t
                .remove("v")
                .unwrap_or_else(|| toml::Value::String(raw.into())),
            Err(_) => toml::Value::String(raw.to_string()),
        };
        Ok(Override {
            key: key.to_string(),
            value,
            origin,
        })
    }

    /// The overrides a partial TOML file makes: one per leaf key (arrays are leaves), each
    /// with its line in the file.
    ///
    /// # Errors
    /// The text is not valid TOML (the message gives the line and column).
    pub fn from_file_text(path: &Path, text: &str) -> Result<Vec<Self>, ConfigError> {
        let table: toml::Table = toml::from_str(text).map_err(|e| ConfigError {
            key: None,
            origin: Some(Origin::File {
                path: path.to_path_buf(),
                line: e.span().map(|s| line_of(text, s.start)),
            }),
            message: e.message().to_string(),
        })?;
        let mut leaves = Vec::new();
        flatten("", &table, &mut leaves);
        let spans = key_lines(text);
        Ok(leaves
            .into_iter()
            .map(|(key, value)| {
                let line = spans.iter().find(|(k, _)| *k == key).map(|&(_, line)| line);
                Override {
                    origin: Origin::File {
                        path: path.to_path_buf(),
                        line,
                    },
                    key,
                    value,
                }
            })
            .collect())
    }
}

/// The 1-based line of byte `offset` in `text`.
fn line_of(text: &str, offset: usize) -> usize {
    text.as_bytes()
        .iter()
        .take(offset)
        .filter(|&&b| b == b'\n')
        .count()
        + 1
}

/// Every leaf key of a TOML document with the line where it is written.
fn key_lines(text: &str) -> Vec<(String, usize)> {
    fn walk(
        prefix: &str,
        table: &toml::de::DeTable<'_>,
        text: &str,
        out: &mut Vec<(String, usize)>,
    ) {
        for (key, value) in table {
            let name = join(prefix, key.get_ref());
            match value.get_ref() {
                toml::de::DeValue::Table(sub) => walk(&name, sub, text, out),
                _ => out.push((name, line_of(text, key.span().start))),
            }
        }
    }
    let mut out = Vec::new();
    if let Ok(doc) = toml::de::DeTable::parse(text) {
        walk("", doc.get_ref(), text, &mut out);
    }
    out
}

fn join(prefix: &str, key: &str) -> String {
    if prefix.is_empty() {
        key.to_string()
    } else {
        format!("{prefix}.{key}")
    }
}

/// Flatten a table to `(dotted key, leaf value)` pairs, in the table's order.
fn flatten(prefix: &str, table: &toml::Table, out: &mut Vec<(String, toml::Value)>) {
    for (key, value) in table {
        let name = join(prefix, key);
        match value {
            toml::Value::Table(sub) => flatten(&name, sub, out),
            other => out.push((name, other.clone())),
        }
    }
}

/// Writes every `[plus]` key into `table`: `plus` as the `[plus]` table when `table` has none,
/// then each of [`Plus::omitted_defaults`] that the table leaves out.
fn write_plus_keys(table: &mut toml::Table, plus: &Plus) {
    if !table.contains_key("plus")
        && let Ok(value) = toml::Value::try_from(plus)
    {
        table.insert("plus".into(), value);
    }
    if let Some(toml::Value::Table(t)) = table.get_mut("plus") {
        for (key, value) in Plus::omitted_defaults() {
            t.entry(key).or_insert(value);
        }
    }
}

/// Set `key` (dotted) in `table` to `value`, where `table` is a complete configuration.
fn set_key(table: &mut toml::Table, key: &str, value: toml::Value) -> Result<(), String> {
    let parts: Vec<&str> = key.split('.').collect();
    let mut current = table;
    let mut walked = String::new();
    for (i, part) in parts.iter().enumerate() {
        let Some(slot) = current.get(*part) else {
            let place = if walked.is_empty() {
                "at the top level".to_string()
            } else {
                format!("in [{walked}]")
            };
            let mut names: Vec<&str> = current.keys().map(String::as_str).collect();
            names.sort_unstable();
            let close = names
                .iter()
                .map(|n| (edit_distance(n, part), *n))
                .filter(|&(d, _)| d <= 2)
                .min();
            return Err(match close {
                Some((_, n)) => format!("unknown key; did you mean `{}`?", join(&walked, n)),
                None => format!("unknown key; known keys {place}: {}", names.join(", ")),
            });
        };
        let last = i + 1 == parts.len();
        match (slot.is_table(), last) {
            (true, true) => {
                return Err(format!(
                    "`{key}` is a table; set one of its keys, e.g. {key}.{}",
                    slot.as_table()
                        .and_then(|t| t.keys().next())
                        .map_or("KEY", String::as_str)
                ));
            }
            (false, false) => return Err(format!("unknown key; `{walked}{part}` is not a table")),
            (false, true) => {
                // An integer where the preset has a float is that float (`alpha = 1`).
                let value = match (slot, value) {
                    (toml::Value::Float(_), toml::Value::Integer(i)) => {
                        toml::Value::Float(i as f64)
                    }
                    (_, v) => v,
                };
                current.insert((*part).to_string(), value);
                return Ok(());
            }
            (true, false) => {
                walked = join(&walked, part);
                match current.get_mut(*part).and_then(toml::Value::as_table_mut) {
                    Some(t) => current = t,
                    None => return Err("unknown key".into()),
                }
            }
        }
    }
    Err("empty key".into())
}

impl Config {
    /// `plus.frozen_params` names labels and parameters of the domain's actions, each once.
    fn validate_frozen_params(&self) -> Result<(), ConfigError> {
        use pearl_core::env::Env;
        let pairs = &self.plus.frozen_params;
        if pairs.is_empty() {
            return Ok(());
        }
        let key = "plus.frozen_params";
        let env = envs::any::AnyEnv::new(self.domain, &envs::any::DomainOptions::default())
            .map_err(|e| ConfigError::key(key, format!("cannot build {}: {e}", self.domain)))?;
        let space = env.action_space();
        for (i, &[label, param]) in pairs.iter().enumerate() {
            let spec = u8::try_from(label).ok().and_then(|l| space.get(l));
            let Some(spec) = spec else {
                return Err(ConfigError::key(
                    key,
                    format!(
                        "entry {i} names label {label}, but {} has labels 0..{}",
                        self.domain,
                        space.len()
                    ),
                ));
            };
            if param as usize >= spec.params.len() {
                return Err(ConfigError::key(
                    key,
                    format!(
                        "entry {i} names parameter {param} of label {label}, which has \
                         parameters 0..{}",
                        spec.params.len()
                    ),
                ));
            }
            if pairs[..i].contains(&[label, param]) {
                return Err(ConfigError::key(
                    key,
                    format!("entry {i} repeats [{label}, {param}]"),
                ));
            }
        }
        Ok(())
    }

    /// The `algo` and `[mpdqn]` checks of [`Config::validate`].
    fn validate_mpdqn(&self) -> Result<(), ConfigError> {
        let mp = match (self.algo, &self.mpdqn) {
            (Algo::Pearl | Algo::Hyar, None) => return Ok(()),
            (Algo::Pearl | Algo::Hyar, Some(_)) => {
                return Err(ConfigError::key(
                    "mpdqn",
                    "the [mpdqn] table is MP-DQN's; it needs algo = \"mpdqn\" (pearl train --algo mpdqn)",
                ));
            }
            (Algo::Mpdqn, None) => {
                return Err(ConfigError::key(
                    "mpdqn",
                    "algo = \"mpdqn\" needs the [mpdqn] table of MP-DQN's hyperparameters (pearl train --algo mpdqn writes it from its preset)",
                ));
            }
            (Algo::Mpdqn, Some(mp)) => mp,
        };
        mp.validate().map_err(|e| match e {
            baselines::config::ConfigError::Invalid { key, message } => {
                ConfigError::key(&format!("mpdqn.{key}"), message)
            }
            baselines::config::ConfigError::Parse(m) => ConfigError::key("mpdqn", m),
        })?;
        for (key, top, twin) in [
            ("episodes", u64::from(self.episodes), mp.episodes),
            ("horizon", u64::from(self.horizon), u64::from(mp.horizon)),
            (
                "eval_episodes",
                u64::from(self.eval_episodes),
                mp.eval_episodes,
            ),
        ] {
            if top != twin {
                return Err(ConfigError::key(
                    &format!("mpdqn.{key}"),
                    format!(
                        "must equal `{key}` ({top}), got {twin}: MP-DQN runs PEARL's protocol; \
                         `--set {key}=N` sets both"
                    ),
                ));
            }
        }
        let gym_goal =
            self.domain == Domain::Soccer && self.env.soccer_variant == SoccerVariant::GymGoal;
        if mp.init == baselines::config::InitMode::Authors && !gym_goal {
            return Err(ConfigError::key(
                "mpdqn.init",
                "\"authors\" is the authors' hand-crafted passthrough for gym-goal only \
                 (domain soccer with env.soccer_variant = \"gym-goal\"); use \"zero\" or \"random\"",
            ));
        }
        Ok(())
    }
}

impl Config {
    /// The `algo` and `[hyar]` checks of [`Config::validate`].
    fn validate_hyar(&self) -> Result<(), ConfigError> {
        let hy = match (self.algo, &self.hyar) {
            (Algo::Pearl | Algo::Mpdqn, None) => return Ok(()),
            (Algo::Pearl | Algo::Mpdqn, Some(_)) => {
                return Err(ConfigError::key(
                    "hyar",
                    "the [hyar] table is HyAR's; it needs algo = \"hyar\" (pearl train --algo hyar)",
                ));
            }
            (Algo::Hyar, None) => {
                return Err(ConfigError::key(
                    "hyar",
                    "algo = \"hyar\" needs the [hyar] table of HyAR's hyperparameters (pearl train --algo hyar writes it from its preset)",
                ));
            }
            (Algo::Hyar, Some(hy)) => hy,
        };
        hy.validate().map_err(|e| match e {
            baselines::hyar_config::HyarConfigError::Invalid { key, message } => {
                ConfigError::key(&format!("hyar.{key}"), message)
            }
            baselines::hyar_config::HyarConfigError::Parse(m) => ConfigError::key("hyar", m),
        })?;
        for (key, top, twin) in [
            ("episodes", u64::from(self.episodes), hy.episodes),
            ("horizon", u64::from(self.horizon), u64::from(hy.horizon)),
            (
                "eval_episodes",
                u64::from(self.eval_episodes),
                hy.eval_episodes,
            ),
        ] {
            if top != twin {
                return Err(ConfigError::key(
                    &format!("hyar.{key}"),
                    format!(
                        "must equal `{key}` ({top}), got {twin}: HyAR runs PEARL's protocol; \
                         `--set {key}=N` sets both"
                    ),
                ));
            }
        }
        for (key, v, why) in [
            (
                "train_steps",
                hy.train_steps,
                "the budget is PEARL's `episodes`",
            ),
            (
                "periodic_eval_every",
                hy.periodic_eval_every,
                "the evaluation is PEARL's (`eval_every`, `eval_episodes`)",
            ),
        ] {
            if v != 0 {
                return Err(ConfigError::key(
                    &format!("hyar.{key}"),
                    format!("must be 0 in pearl train, got {v}: {why}"),
                ));
            }
        }
        Ok(())
    }
}

/// Levenshtein distance between two keys, for "did you mean" hints.
fn edit_distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut row: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut diag = row[0];
        row[0] = i + 1;
        for (j, &cb) in b.iter().enumerate() {
            let up = row[j + 1];
            row[j + 1] = (up + 1).min(row[j] + 1).min(diag + usize::from(ca != cb));
            diag = up;
        }
    }
    row[b.len()]
}

/// A toml deserialisation error's message without its position (the caller names the key).
fn short_message(e: &toml::de::Error) -> String {
    e.message().trim().to_string()
}

impl Config {
    /// Read a complete configuration (a preset or a run directory's `config.toml`).
    ///
    /// # Errors
    /// Invalid TOML, an unknown or missing key, a wrong type, or a value out of range; the
    /// error names `origin`, the line and the key.
    pub fn from_toml_str(text: &str, origin: Origin) -> Result<Self, ConfigError> {
        let cfg: Config = toml::from_str(text).map_err(|e| {
            let origin = match &origin {
                Origin::File { path, .. } => Origin::File {
                    path: path.clone(),
                    line: e.span().map(|s| line_of(text, s.start)),
                },
                other => other.clone(),
            };
            ConfigError {
                key: None,
                origin: Some(origin),
                message: short_message(&e),
            }
        })?;
        cfg.validate().map_err(|mut e| {
            e.origin = Some(origin.clone());
            e
        })?;
        Ok(cfg)
    }

    /// Resolve a configuration: the complete `base` text (a preset) with `overrides` applied in
    /// order, then validated.
    ///
    /// # Errors
    /// The base does not parse; an override names an unknown key or gives a value of the wrong
    /// type; or the result is out of range. The error names the key and the override's origin.
    pub fn resolve(
        base: &str,
        base_origin: Origin,
        overrides: &[Override],
    ) -> Result<Self, ConfigError> {
        let mut table: toml::Table = toml::from_str(base).map_err(|e| ConfigError {
            key: None,
            origin: Some(base_origin.clone()),
            message: e.to_string(),
        })?;
        // A base without the `[plus]` table has its defaults, and `config.toml` leaves some
        // keys out at their default: all written out so that `--set plus.KEY=VALUE` finds them.
        write_plus_keys(&mut table, &Plus::default());
        // The base alone must be a complete, well-typed configuration.
        Config::deserialize(table.clone()).map_err(|e| ConfigError {
            key: None,
            origin: Some(base_origin.clone()),
            message: e.to_string(),
        })?;
        for o in overrides {
            set_key(&mut table, &o.key, o.value.clone()).map_err(|message| ConfigError {
                key: Some(o.key.clone()),
                origin: Some(o.origin.clone()),
                message,
            })?;
            // An MP-DQN (HyAR) run: a shared key and its `[mpdqn]` (`[hyar]`) twin change
            // together.
            for (name, shared) in [("mpdqn", MPDQN_SHARED_KEYS), ("hyar", HYAR_SHARED_KEYS)] {
                if !table.contains_key(name) {
                    continue;
                }
                let prefix = format!("{name}.");
                let bare = o.key.strip_prefix(&prefix).unwrap_or(&o.key);
                if shared.contains(&bare) {
                    let twin = if bare == o.key {
                        format!("{name}.{bare}")
                    } else {
                        bare.to_string()
                    };
                    set_key(&mut table, &twin, o.value.clone()).map_err(|message| ConfigError {
                        key: Some(twin.clone()),
                        origin: Some(o.origin.clone()),
                        message,
                    })?;
                }
            }
            // Deserialise after every override so that a type error names its key.
            Config::deserialize(table.clone()).map_err(|e| ConfigError {
                key: Some(o.key.clone()),
                origin: Some(o.origin.clone()),
                message: short_message(&e),
            })?;
        }
        let cfg = Config::deserialize(table).map_err(|e| ConfigError {
            key: None,
            origin: Some(base_origin.clone()),
            message: e.to_string(),
        })?;
        cfg.validate().map_err(|mut e| {
            // Blame the last override of that key, else the base.
            let origin = e
                .key
                .as_ref()
                .and_then(|k| overrides.iter().rev().find(|o| &o.key == k))
                .map_or(base_origin, |o| o.origin.clone());
            e.origin = Some(origin);
            e
        })?;
        Ok(cfg)
    }

    /// The configuration as a TOML document (every key), as `config.toml` holds it.
    pub fn to_toml(&self) -> String {
        let body = toml::to_string(self).unwrap_or_else(|e| format!("# not serialisable: {e}\n"));
        let algo = match self.algo {
            Algo::Pearl => "",
            Algo::Mpdqn => {
                "# algo = \"mpdqn\": MP-DQN reads [mpdqn], the protocol (episodes, horizon, eval_every,\n\
                 # eval_episodes) and [env]; PEARL's learning keys are recorded but unused.\n"
            }
            Algo::Hyar => {
                "# algo = \"hyar\": HyAR reads [hyar], the protocol (episodes, horizon, eval_every,\n\
                 # eval_episodes) and [env]; PEARL's learning keys are recorded but unused.\n"
            }
        };
        format!(
            "# The resolved configuration of this run, written by `pearl train`.\n\
             # `pearl train --config config.toml` runs it again.\n{algo}\n{body}"
        )
    }

    /// The configuration as a TOML table with every key present: `config.toml` leaves out the
    /// whole `[plus]` table when it is at its defaults, some of its keys when they are
    /// ([`Plus::omitted_defaults`]), and `env.nonfinite` and `compat.cluster_points` at theirs;
    /// here they are written out, so two equal configurations give equal tables whatever was
    /// left out.
    pub fn complete_table(&self) -> toml::Table {
        let mut t = match toml::Value::try_from(self) {
            Ok(toml::Value::Table(t)) => t,
            _ => toml::Table::new(),
        };
        write_plus_keys(&mut t, &self.plus);
        // The other keys written only when not at their default.
        let others = [
            (
                "env",
                "nonfinite",
                toml::Value::try_from(self.env.nonfinite),
            ),
            (
                "compat",
                "cluster_points",
                toml::Value::try_from(self.compat.cluster_points),
            ),
        ];
        for (section, key, value) in others {
            if let (Some(toml::Value::Table(table)), Ok(value)) = (t.get_mut(section), value) {
                table.entry(key).or_insert(value);
            }
        }
        t
    }

    /// The dotted keys whose values differ between `self` and `other` (empty when equal).
    pub fn diff(&self, other: &Config) -> Vec<String> {
        let flat = |c: &Config| {
            let mut out = Vec::new();
            flatten("", &c.complete_table(), &mut out);
            out
        };
        let a = flat(self);
        let b = flat(other);
        let mut keys: Vec<String> = a
            .iter()
            .filter(|(k, v)| b.iter().find(|(k2, _)| k2 == k).map(|(_, v2)| v2) != Some(v))
            .map(|(k, _)| k.clone())
            .collect();
        for (k, _) in &b {
            if !a.iter().any(|(k2, _)| k2 == k) {
                keys.push(k.clone());
            }
        }
        keys
    }

    /// Check every value's range. One message per key; the first failure is returned.
    ///
    /// # Errors
    /// A [`ConfigError`] naming the key and the allowed range.
    pub fn validate(&self) -> Result<(), ConfigError> {
        fn unit(key: &str, x: f64) -> Result<(), ConfigError> {
            if (0.0..=1.0).contains(&x) {
                Ok(())
            } else {
                Err(ConfigError::key(key, format!("must be in [0, 1], got {x}")))
            }
        }
        fn open_unit(key: &str, x: f64) -> Result<(), ConfigError> {
            if x > 0.0 && x <= 1.0 {
                Ok(())
            } else {
                Err(ConfigError::key(key, format!("must be in (0, 1], got {x}")))
            }
        }
        fn at_most(key: &str, x: u32, max: u32, what: &str) -> Result<(), ConfigError> {
            if x <= max {
                Ok(())
            } else {
                Err(ConfigError::key(
                    key,
                    format!("must be at most {max} ({what}), got {x}"),
                ))
            }
        }
        fn at_least(key: &str, x: u32, min: u32) -> Result<(), ConfigError> {
            if x >= min {
                Ok(())
            } else {
                Err(ConfigError::key(
                    key,
                    format!("must be at least {min}, got {x}"),
                ))
            }
        }
        at_least("episodes", self.episodes, 1)?;
        at_most(
            "episodes",
            self.episodes,
            MAX_EPISODES,
            "training episodes per trial",
        )?;
        at_least("horizon", self.horizon, 1)?;
        at_most(
            "horizon",
            self.horizon,
            MAX_HORIZON,
            "primitive steps per episode",
        )?;
        open_unit("alpha", self.alpha)?;
        unit("gamma", self.gamma)?;
        unit("lambda", self.lambda)?;
        unit("epsilon_start", self.epsilon_start)?;
        open_unit("epsilon_decay", self.epsilon_decay)?;
        unit("epsilon_min", self.epsilon_min)?;
        if self.epsilon_min > self.epsilon_start {
            return Err(ConfigError::key(
                "epsilon_min",
                format!(
                    "must not exceed epsilon_start ({}), got {}",
                    self.epsilon_start, self.epsilon_min
                ),
            ));
        }
        at_least("eval_every", self.eval_every, 1)?;
        at_least("eval_episodes", self.eval_episodes, 1)?;
        at_most(
            "eval_episodes",
            self.eval_episodes,
            MAX_EVAL_EPISODES,
            "greedy episodes per evaluation",
        )?;
        at_least("n_refine", self.n_refine, 1)?;
        unit("beta_start", self.beta_start)?;
        unit("beta_decay", self.beta_decay)?;
        unit("beta_min", self.beta_min)?;
        if self.beta_min > self.beta_start {
            return Err(ConfigError::key(
                "beta_min",
                format!(
                    "must not exceed beta_start ({}), got {}",
                    self.beta_start, self.beta_min
                ),
            ));
        }
        at_least("max_clusters", self.max_clusters, 2)?;
        at_most(
            "max_clusters",
            self.max_clusters,
            u32::from(u8::MAX),
            "the clusterer counts clusters in a byte",
        )?;
        at_most(
            "k_cap",
            self.k_cap,
            MAX_NODES,
            "there are at most 65535 abstract states",
        )?;
        at_most(
            "k_cap_actions",
            self.k_cap_actions,
            MAX_APT_NODES,
            "the bound of capacity.apt_nodes",
        )?;
        let dims = self.domain.state_dims();
        if self.variables_to_split < 1 || self.variables_to_split as usize > dims {
            return Err(ConfigError::key(
                "variables_to_split",
                format!(
                    "must be in 1..={dims} ({} has {dims} state variables), got {}",
                    self.domain, self.variables_to_split
                ),
            ));
        }
        if !(self.min_width > 0.0 && self.min_width.is_finite()) {
            return Err(ConfigError::key(
                "min_width",
                format!("must be a positive finite number, got {}", self.min_width),
            ));
        }
        for (s, stage) in self.initial_split.iter().enumerate() {
            if stage.is_empty() {
                return Err(ConfigError::key(
                    "initial_split",
                    format!("stage {s} is empty; remove it or name variables"),
                ));
            }
            for (i, &v) in stage.iter().enumerate() {
                if v as usize >= dims {
                    return Err(ConfigError::key(
                        "initial_split",
                        format!(
                            "stage {s} names variable {v}, but {} has variables 0..{dims}",
                            self.domain
                        ),
                    ));
                }
                if stage[..i].contains(&v) {
                    return Err(ConfigError::key(
                        "initial_split",
                        format!("stage {s} names variable {v} twice"),
                    ));
                }
            }
        }
        if self.initial_action_bisections > 10 {
            return Err(ConfigError::key(
                "initial_action_bisections",
                format!(
                    "must be at most 10 (2^10 intervals per parameter), got {}",
                    self.initial_action_bisections
                ),
            ));
        }
        let c = &self.capacity;
        if !(1..=65_535).contains(&c.state_nodes) {
            return Err(ConfigError::key(
                "capacity.state_nodes",
                format!(
                    "must be in 1..=65535 (node handles are u16), got {}",
                    c.state_nodes
                ),
            ));
        }
        at_least("capacity.apt_nodes", c.apt_nodes, 1)?;
        if c.apt_nodes > MAX_APT_NODES {
            let per = crate::learner::BYTES_PER_APT_NODE as u64;
            return Err(ConfigError::key(
                "capacity.apt_nodes",
                format!(
                    "must be at most {MAX_APT_NODES} ({} of arenas at {per} bytes per APT node), got {} ({} would be allocated)",
                    bytes(u64::from(MAX_APT_NODES) * per),
                    c.apt_nodes,
                    bytes(u64::from(c.apt_nodes) * per),
                ),
            ));
        }
        self.validate_mpdqn()?;
        self.validate_hyar()?;
        self.plus.validate(self.alpha)?;
        self.validate_frozen_params()?;
        at_least("capacity.samples_per_state", c.samples_per_state, 2)?;
        if c.samples_per_state > MAX_SAMPLES_PER_STATE {
            let states = crate::learner::sample_states(c.state_nodes as usize) as u64;
            let per = crate::learner::BYTES_PER_SAMPLE as u64;
            let at = |n: u64| bytes(n * states * per);
            return Err(ConfigError::key(
                "capacity.samples_per_state",
                format!(
                    "must be at most {MAX_SAMPLES_PER_STATE} ({} of sample storage for {states} abstract states at {per} bytes per sample), got {} ({} would be allocated)",
                    at(u64::from(MAX_SAMPLES_PER_STATE)),
                    c.samples_per_state,
                    at(u64::from(c.samples_per_state)),
                ),
            ));
        }
        Ok(())
    }
}

/// Most SPA-CAT nodes (`capacity.state_nodes`; node handles are `u16`).
pub const MAX_NODES: u32 = 65_535;
/// Most APT nodes (`capacity.apt_nodes`): 16 times the largest preset's.
pub const MAX_APT_NODES: u32 = 1 << 22;
/// Most samples kept per abstract state (`capacity.samples_per_state`): 16 times the presets'.
pub const MAX_SAMPLES_PER_STATE: u32 = 4_096;
/// Most training episodes per trial (`episodes`): 2000 times the presets'.
pub const MAX_EPISODES: u32 = 10_000_000;
/// Most primitive steps per episode (`horizon`).
pub const MAX_HORIZON: u32 = 1_000_000;
/// Most greedy episodes per evaluation (`eval_episodes`): 1000 times the presets'.
pub const MAX_EVAL_EPISODES: u32 = 100_000;

/// `n` bytes for a message: `12.3 MB`, `1.5 GB`.
fn bytes(n: u64) -> String {
    let n = n as f64;
    if n >= 1e9 {
        format!("{:.1} GB", n / 1e9)
    } else if n >= 1e6 {
        format!("{:.1} MB", n / 1e6)
    } else {
        format!("{:.1} kB", n / 1e3)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const BASE: &str = include_str!("../presets/paper-tables/office_flexible.toml");

    fn base() -> Origin {
        Origin::Preset("paper-tables/office_flexible".into())
    }

    #[test]
    fn set_parses_values_and_bare_strings() {
        let o = Override::from_set("alpha=0.2").unwrap();
        assert_eq!(o.value, toml::Value::Float(0.2));
        let o = Override::from_set("kernel=rff").unwrap();
        assert_eq!(o.value, toml::Value::String("rff".into()));
        let o = Override::from_set("initial_split=[[0,1]]").unwrap();
        assert!(o.value.is_array());
        assert!(Override::from_set("alpha").is_err());
        assert!(Override::from_set("=1").is_err());
    }

    #[test]
    fn integer_for_float_is_accepted() {
        let o = Override::from_set("epsilon_start=1").unwrap();
        let cfg = Config::resolve(BASE, base(), &[o]).unwrap();
        assert_eq!(cfg.epsilon_start, 1.0);
    }

    #[test]
    fn nested_keys_and_tables() {
        let o = Override::from_set("compat.bootstrap=gamma-k").unwrap();
        let cfg = Config::resolve(BASE, base(), &[o]).unwrap();
        assert_eq!(cfg.compat.bootstrap, Bootstrap::GammaK);
        let o = Override::from_set("compat=1").unwrap();
        let e = Config::resolve(BASE, base(), &[o]).unwrap_err();
        assert_eq!(e.key.as_deref(), Some("compat"));
        assert!(e.message.contains("is a table"), "{e}");
    }

    #[test]
    fn wrong_type_names_key() {
        let o = Override::from_set("kernel=rbf").unwrap();
        let e = Config::resolve(BASE, base(), &[o]).unwrap_err();
        assert_eq!(e.key.as_deref(), Some("kernel"));
        assert!(e.to_string().contains("--set kernel=rbf"), "{e}");
        assert!(e.message.contains("unknown variant `rbf`"), "{e}");
    }

    #[test]
    fn file_overrides_carry_lines() {
        let text = "alpha = 0.2\n\n[compat]\nbootstrap = \"gamma-k\"\n";
        let o = Override::from_file_text(Path::new("x.toml"), text).unwrap();
        assert_eq!(o.len(), 2);
        assert_eq!(
            o[1].origin,
            Origin::File {
                path: "x.toml".into(),
                line: Some(4)
            }
        );
        assert_eq!(o[1].key, "compat.bootstrap");
    }

    #[test]
    fn diff_names_keys() {
        let a = Config::from_toml_str(BASE, base()).unwrap();
        let mut b = a.clone();
        assert!(a.diff(&b).is_empty());
        b.alpha = 0.3;
        b.capacity.apt_nodes = 7;
        assert_eq!(a.diff(&b), vec!["alpha", "capacity.apt_nodes"]);
    }

    /// The JSON (and TOML) name of a unit variant.
    fn name<T: Serialize>(x: T) -> String {
        match serde_json::to_value(x) {
            Ok(serde_json::Value::String(s)) => s,
            other => panic!("not a string: {other:?}"),
        }
    }

    #[test]
    fn enum_names_are_the_file_format() {
        // The names config.toml files, presets and fingerprints have always used (the host's
        // own enums before they became pearl-core's and the envs').
        let cases = [
            (name(Domain::Office), "office"),
            (name(Domain::Pinball), "pinball"),
            (name(Domain::Transport), "transport"),
            (name(Domain::Soccer), "soccer"),
            (name(Variant::Uniform), "uniform"),
            (name(Variant::Flexible), "flexible"),
            (name(BetaMode::TdToV), "td-to-v"),
            (name(BetaMode::Td), "td"),
            (name(BetaMode::V), "v"),
            (name(Kernel::Linear), "linear"),
            (name(Kernel::Rff), "rff"),
            (name(Sampling::Uniform), "uniform"),
            (name(Sampling::Midpoint), "midpoint"),
            (name(Bootstrap::Gamma), "gamma"),
            (name(Bootstrap::GammaK), "gamma-k"),
            (name(Dispersion::Sd), "sd"),
            (name(Dispersion::Reference), "reference"),
            (name(ClusterValue::Paper), "paper"),
            (name(ClusterValue::TdOnly), "td-only"),
            (name(ClusterPoints::Reservoir), "reservoir"),
            (name(ClusterPoints::IntervalStates), "interval-states"),
            (name(NamedSchedule::Exact), "exact"),
            (name(NamedSchedule::Reference), "reference"),
            (name(NamedSchedule::Paper), "paper"),
            (name(ConcreteQ::Live), "live"),
            (name(ConcreteQ::Frozen), "frozen"),
            (name(NonFinite::Error), "error"),
            (name(NonFinite::Clamp), "clamp"),
            (name(SoccerVariant::Pearl), "pearl"),
            (name(SoccerVariant::GymGoal), "gym-goal"),
            (name(KickTo::UpstreamX), "upstream-x"),
            (name(KickTo::Corrected), "corrected"),
        ];
        for (got, want) in cases {
            assert_eq!(got, want);
        }
        // The defaults of keys that older files lack.
        assert_eq!(NamedSchedule::default(), NamedSchedule::Exact);
        assert_eq!(ConcreteQ::default(), ConcreteQ::Live);
        assert_eq!(NonFinite::default(), NonFinite::Error);
    }

    #[test]
    fn command_line_names_are_the_file_names() {
        use clap::ValueEnum;
        fn check<T: ValueEnum + Serialize + Clone>(what: &str) {
            assert!(!T::value_variants().is_empty());
            for v in T::value_variants() {
                let clap_name = v.to_possible_value().map(|p| p.get_name().to_string());
                assert_eq!(clap_name, Some(name(v.clone())), "{what}");
            }
        }
        check::<Domain>("domain");
        check::<Variant>("variant");
        check::<BetaMode>("beta");
        for d in Domain::ALL {
            assert_eq!(d.name(), name(d));
        }
        for v in Variant::ALL {
            assert_eq!(v.name(), name(v));
        }
        for b in BetaMode::ALL {
            assert_eq!(b.name(), name(b));
        }
    }

    #[test]
    fn state_dims_are_the_observation_lengths() {
        use pearl_core::env::Env;
        for d in Domain::ALL {
            let env = envs::any::AnyEnv::new(d, &envs::any::DomainOptions::default()).unwrap();
            assert_eq!(env.observation_space().len(), d.state_dims(), "{d}");
        }
    }

    #[test]
    fn round_trips_through_toml() {
        let a = Config::from_toml_str(BASE, base()).unwrap();
        let b = Config::from_toml_str(&a.to_toml(), Origin::Preset("x".into())).unwrap();
        assert_eq!(a, b);
    }
}
