//! The embedded presets: `pearl-host/presets/<family>/<domain>_<variant>.toml` (inside the
//! `pearl-host` package, so that its `cargo package` holds them), compiled into the binary with
//! `include_str!` so that `pearl` stands alone.
//!
//! - family `reference` (the default of `pearl train`): the values of the reference code's YAML
//!   files (`yamls/<domain>_<variant>_0.yaml`) and the reference code's side of docs/algorithm.md §6,
//!   the settings that reproduce the paper's results;
//! - family `paper-tables`: the paper's tables 1 (flexible) and 2 (uniform) taken literally
//!   (docs/algorithm.md §5), the paper's side of every difference in docs/algorithm.md §6. It was called
//!   `paper` before; that name is refused with a message naming the new one ([`parse_family`]);
//! - family `plus`: the `reference` family with the `[plus]` table of learning switches beyond
//!   the paper (issue 15; [`crate::config::Plus`]), each set away from its default only where 50
//!   paired trials showed that it helps, except `plus.guard_pool`, on in Office and Transport
//!   after a diagnosis without a significant test (and in Pinball, measured together with the
//!   guard); Office flexible's also sets
//!   `compat.timeout_is_terminal = false`, Soccer's `initial_action_bisections = 5` and
//!   `capacity.apt_nodes = 524288` (docs/results/PLUS.md).
//!
//! A run directory's `config.toml` holds the resolved configuration, not the family's name, so
//! run directories written under the old name read as before.

use std::fmt;

use crate::config::{Config, ConfigError, Domain, Origin, Override, Variant};

/// A preset family.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Family {
    /// The paper's hyperparameter tables taken literally (`paper-tables`).
    PaperTables,
    /// The reference code's YAML files and behaviour (`reference`), the default.
    Reference,
    /// `reference` plus the measured `[plus]` switches (`plus`; docs/results/PLUS.md).
    Plus,
}

impl Family {
    /// Every family.
    pub const ALL: [Family; 3] = [Family::Reference, Family::PaperTables, Family::Plus];

    /// The directory name under `pearl-host/presets/`, and the name on the command line.
    pub fn as_str(self) -> &'static str {
        match self {
            Family::PaperTables => "paper-tables",
            Family::Reference => "reference",
            Family::Plus => "plus",
        }
    }
}

/// Parse a family name as given to `--preset`: `reference`, `paper-tables` or `plus`. The old name
/// `paper` is refused with a message that names `paper-tables`.
///
/// # Errors
/// An unknown name (the message lists the families).
pub fn parse_family(name: &str) -> Result<Family, String> {
    if let Some(f) = Family::ALL.iter().find(|f| f.as_str() == name) {
        return Ok(*f);
    }
    if name == "paper" {
        return Err(
            "the preset family `paper` is now called `paper-tables` (the paper's \
                    tables 1 and 2 taken literally); use `--preset paper-tables`, or leave \
                    `--preset` out for `reference`, the settings that reproduce the paper's \
                    results"
                .into(),
        );
    }
    Err(format!(
        "unknown preset family `{name}`; the families are `reference` (the default), \
         `paper-tables` and `plus`"
    ))
}

impl std::str::FromStr for Family {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        parse_family(s)
    }
}

impl fmt::Display for Family {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// One embedded preset file.
#[derive(Clone, Copy, Debug)]
pub struct Preset {
    /// Its family.
    pub family: Family,
    /// Its domain.
    pub domain: Domain,
    /// Its variant.
    pub variant: Variant,
    /// The TOML text, as in `pearl-host/presets/<family>/<domain>_<variant>.toml`.
    pub text: &'static str,
}

impl Preset {
    /// `<family>/<domain>_<variant>`, as in error messages.
    pub fn name(&self) -> String {
        format!("{}/{}_{}", self.family, self.domain, self.variant)
    }

    /// The preset as a configuration, with `overrides` applied in order and validated.
    ///
    /// # Errors
    /// See [`Config::resolve`].
    pub fn resolve(&self, overrides: &[Override]) -> Result<Config, ConfigError> {
        Config::resolve(self.text, Origin::Preset(self.name()), overrides)
    }
}

/// Every embedded preset.
pub const PRESETS: &[Preset] = &[
    Preset {
        family: Family::PaperTables,
        domain: Domain::Office,
        variant: Variant::Uniform,
        text: include_str!("../presets/paper-tables/office_uniform.toml"),
    },
    Preset {
        family: Family::PaperTables,
        domain: Domain::Office,
        variant: Variant::Flexible,
        text: include_str!("../presets/paper-tables/office_flexible.toml"),
    },
    Preset {
        family: Family::PaperTables,
        domain: Domain::Pinball,
        variant: Variant::Uniform,
        text: include_str!("../presets/paper-tables/pinball_uniform.toml"),
    },
    Preset {
        family: Family::PaperTables,
        domain: Domain::Pinball,
        variant: Variant::Flexible,
        text: include_str!("../presets/paper-tables/pinball_flexible.toml"),
    },
    Preset {
        family: Family::PaperTables,
        domain: Domain::Transport,
        variant: Variant::Uniform,
        text: include_str!("../presets/paper-tables/transport_uniform.toml"),
    },
    Preset {
        family: Family::PaperTables,
        domain: Domain::Transport,
        variant: Variant::Flexible,
        text: include_str!("../presets/paper-tables/transport_flexible.toml"),
    },
    Preset {
        family: Family::PaperTables,
        domain: Domain::Soccer,
        variant: Variant::Uniform,
        text: include_str!("../presets/paper-tables/soccer_uniform.toml"),
    },
    Preset {
        family: Family::PaperTables,
        domain: Domain::Soccer,
        variant: Variant::Flexible,
        text: include_str!("../presets/paper-tables/soccer_flexible.toml"),
    },
    Preset {
        family: Family::Reference,
        domain: Domain::Office,
        variant: Variant::Uniform,
        text: include_str!("../presets/reference/office_uniform.toml"),
    },
    Preset {
        family: Family::Reference,
        domain: Domain::Office,
        variant: Variant::Flexible,
        text: include_str!("../presets/reference/office_flexible.toml"),
    },
    Preset {
        family: Family::Reference,
        domain: Domain::Pinball,
        variant: Variant::Uniform,
        text: include_str!("../presets/reference/pinball_uniform.toml"),
    },
    Preset {
        family: Family::Reference,
        domain: Domain::Pinball,
        variant: Variant::Flexible,
        text: include_str!("../presets/reference/pinball_flexible.toml"),
    },
    Preset {
        family: Family::Reference,
        domain: Domain::Transport,
        variant: Variant::Uniform,
        text: include_str!("../presets/reference/transport_uniform.toml"),
    },
    Preset {
        family: Family::Reference,
        domain: Domain::Transport,
        variant: Variant::Flexible,
        text: include_str!("../presets/reference/transport_flexible.toml"),
    },
    Preset {
        family: Family::Reference,
        domain: Domain::Soccer,
        variant: Variant::Uniform,
        text: include_str!("../presets/reference/soccer_uniform.toml"),
    },
    Preset {
        family: Family::Reference,
        domain: Domain::Soccer,
        variant: Variant::Flexible,
        text: include_str!("../presets/reference/soccer_flexible.toml"),
    },
    Preset {
        family: Family::Plus,
        domain: Domain::Office,
        variant: Variant::Uniform,
        text: include_str!("../presets/plus/office_uniform.toml"),
    },
    Preset {
        family: Family::Plus,
        domain: Domain::Office,
        variant: Variant::Flexible,
        text: include_str!("../presets/plus/office_flexible.toml"),
    },
    Preset {
        family: Family::Plus,
        domain: Domain::Pinball,
        variant: Variant::Uniform,
        text: include_str!("../presets/plus/pinball_uniform.toml"),
    },
    Preset {
        family: Family::Plus,
        domain: Domain::Pinball,
        variant: Variant::Flexible,
        text: include_str!("../presets/plus/pinball_flexible.toml"),
    },
    Preset {
        family: Family::Plus,
        domain: Domain::Transport,
        variant: Variant::Uniform,
        text: include_str!("../presets/plus/transport_uniform.toml"),
    },
    Preset {
        family: Family::Plus,
        domain: Domain::Transport,
        variant: Variant::Flexible,
        text: include_str!("../presets/plus/transport_flexible.toml"),
    },
    Preset {
        family: Family::Plus,
        domain: Domain::Soccer,
        variant: Variant::Uniform,
        text: include_str!("../presets/plus/soccer_uniform.toml"),
    },
    Preset {
        family: Family::Plus,
        domain: Domain::Soccer,
        variant: Variant::Flexible,
        text: include_str!("../presets/plus/soccer_flexible.toml"),
    },
];

/// The preset of `family` for `domain` and `variant`, if there is one.
pub fn find(family: Family, domain: Domain, variant: Variant) -> Option<&'static Preset> {
    PRESETS
        .iter()
        .find(|p| p.family == family && p.domain == domain && p.variant == variant)
}

/// One embedded MP-DQN preset, `pearl-host/presets/mpdqn/<domain>.toml`: the `[mpdqn]` table
/// of pearl-baselines' [`baselines::config::MpdqnConfig`] without the keys it shares with
/// PEARL's protocol ([`crate::config::MPDQN_SHARED_KEYS`]). An MP-DQN run's configuration is
/// the domain's PEARL preset (the protocol: episodes, horizon, evaluation schedule, `[env]`)
/// with `algo = "mpdqn"` and this table ([`MpdqnPreset::over`]).
#[derive(Clone, Copy, Debug)]
pub struct MpdqnPreset {
    /// Its domain.
    pub domain: Domain,
    /// The TOML text.
    pub text: &'static str,
}

/// Every embedded MP-DQN preset.
pub const MPDQN_PRESETS: &[MpdqnPreset] = &[
    MpdqnPreset {
        domain: Domain::Office,
        text: include_str!("../presets/mpdqn/office.toml"),
    },
    MpdqnPreset {
        domain: Domain::Pinball,
        text: include_str!("../presets/mpdqn/pinball.toml"),
    },
    MpdqnPreset {
        domain: Domain::Transport,
        text: include_str!("../presets/mpdqn/transport.toml"),
    },
    MpdqnPreset {
        domain: Domain::Soccer,
        text: include_str!("../presets/mpdqn/soccer.toml"),
    },
];

/// The MP-DQN preset of `domain`.
pub fn find_mpdqn(domain: Domain) -> Option<&'static MpdqnPreset> {
    MPDQN_PRESETS.iter().find(|p| p.domain == domain)
}

impl MpdqnPreset {
    /// `mpdqn/<domain>`, as in error messages.
    pub fn name(&self) -> String {
        format!("mpdqn/{}", self.domain)
    }

    /// The complete configuration text of an MP-DQN run on `base`, the domain's PEARL preset:
    /// `base`'s keys, `algo = "mpdqn"`, and the `[mpdqn]` table of this preset with
    /// `episodes`, `horizon` and `eval_episodes` copied from `base`.
    ///
    /// # Errors
    /// Either text is not TOML; this preset has no `[mpdqn]` table, has other tables or keys
    /// beside it, or sets a shared key itself.
    pub fn over(&self, base: &Preset) -> Result<String, ConfigError> {
        baseline_over(
            base,
            self.text,
            &self.name(),
            crate::config::Algo::Mpdqn,
            "an MP-DQN",
            &crate::config::MPDQN_SHARED_KEYS,
        )
    }
}

/// The complete configuration text of a baseline's run on `base`, the domain's PEARL preset
/// (what [`MpdqnPreset::over`] and [`crate::hyar::HyarPreset::over`] return): `base`'s keys,
/// `algo`, and the baseline preset `own`'s one table, named after `algo`, with the `shared`
/// keys copied from `base`. `name` is the baseline preset's name in errors, `article` its
/// learner with its article (`an MP-DQN`).
///
/// # Errors
/// Either text is not TOML; `own` has no such table, has other tables or keys beside it, or
/// sets a shared key itself.
pub(crate) fn baseline_over(
    base: &Preset,
    own: &str,
    name: &str,
    algo: crate::config::Algo,
    article: &str,
    shared: &[&str],
) -> Result<String, ConfigError> {
    let err = |key: Option<&str>, message: String| ConfigError {
        key: key.map(str::to_string),
        origin: Some(Origin::Preset(name.to_string())),
        message,
    };
    let t = algo.as_str();
    let mut table: toml::Table =
        toml::from_str(base.text).map_err(|e| err(None, format!("{}: {e}", base.name())))?;
    let mut own: toml::Table = toml::from_str(own).map_err(|e| err(None, e.to_string()))?;
    let Some(toml::Value::Table(mut hyper)) = own.remove(t) else {
        return Err(err(Some(t), format!("the preset has no [{t}] table")));
    };
    if let Some(k) = own.keys().next() {
        return Err(err(
            Some(k),
            format!("{article} preset holds the [{t}] table only"),
        ));
    }
    for key in shared {
        if hyper.contains_key(*key) {
            return Err(err(
                Some(&format!("{t}.{key}")),
                format!("taken from PEARL's preset `{key}`; remove it here"),
            ));
        }
        if let Some(v) = table.get(*key) {
            hyper.insert((*key).to_string(), v.clone());
        }
    }
    table.insert("algo".into(), toml::Value::String(t.into()));
    table.insert(t.into(), toml::Value::Table(hyper));
    toml::to_string(&table).map_err(|e| err(None, e.to_string()))
}
