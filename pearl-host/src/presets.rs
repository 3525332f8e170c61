//! The embedded presets: `presets/<family>/<domain>_<variant>.toml` at the repository root,
//! compiled into the binary with `include_str!` so that `pearl` stands alone.
//!
//! - family `paper`: the paper's tables 1 (flexible) and 2 (uniform) (algorithm.md §5), the
//!   paper's side of every difference in algorithm.md §6;
//! - family `reference`: the values of the reference code's YAML files
//!   (`yamls/<domain>_<variant>_0.yaml`) and the reference code's side of algorithm.md §6.

use std::fmt;

use crate::config::{Config, ConfigError, Domain, Origin, Override, Variant};

/// A preset family.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, clap::ValueEnum)]
pub enum Family {
    /// The paper's hyperparameter tables.
    Paper,
    /// The reference code's YAML files and behaviour.
    Reference,
}

impl Family {
    /// The directory name under `presets/`.
    pub fn as_str(self) -> &'static str {
        match self {
            Family::Paper => "paper",
            Family::Reference => "reference",
        }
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
    /// The TOML text, as in `presets/<family>/<domain>_<variant>.toml`.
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
        family: Family::Paper,
        domain: Domain::Office,
        variant: Variant::Uniform,
        text: include_str!("../../presets/paper/office_uniform.toml"),
    },
    Preset {
        family: Family::Paper,
        domain: Domain::Office,
        variant: Variant::Flexible,
        text: include_str!("../../presets/paper/office_flexible.toml"),
    },
    Preset {
        family: Family::Paper,
        domain: Domain::Pinball,
        variant: Variant::Uniform,
        text: include_str!("../../presets/paper/pinball_uniform.toml"),
    },
    Preset {
        family: Family::Paper,
        domain: Domain::Pinball,
        variant: Variant::Flexible,
        text: include_str!("../../presets/paper/pinball_flexible.toml"),
    },
    Preset {
        family: Family::Paper,
        domain: Domain::Transport,
        variant: Variant::Uniform,
        text: include_str!("../../presets/paper/transport_uniform.toml"),
    },
    Preset {
        family: Family::Paper,
        domain: Domain::Transport,
        variant: Variant::Flexible,
        text: include_str!("../../presets/paper/transport_flexible.toml"),
    },
    Preset {
        family: Family::Paper,
        domain: Domain::Soccer,
        variant: Variant::Uniform,
        text: include_str!("../../presets/paper/soccer_uniform.toml"),
    },
    Preset {
        family: Family::Paper,
        domain: Domain::Soccer,
        variant: Variant::Flexible,
        text: include_str!("../../presets/paper/soccer_flexible.toml"),
    },
    Preset {
        family: Family::Reference,
        domain: Domain::Office,
        variant: Variant::Uniform,
        text: include_str!("../../presets/reference/office_uniform.toml"),
    },
    Preset {
        family: Family::Reference,
        domain: Domain::Office,
        variant: Variant::Flexible,
        text: include_str!("../../presets/reference/office_flexible.toml"),
    },
    Preset {
        family: Family::Reference,
        domain: Domain::Pinball,
        variant: Variant::Uniform,
        text: include_str!("../../presets/reference/pinball_uniform.toml"),
    },
    Preset {
        family: Family::Reference,
        domain: Domain::Pinball,
        variant: Variant::Flexible,
        text: include_str!("../../presets/reference/pinball_flexible.toml"),
    },
    Preset {
        family: Family::Reference,
        domain: Domain::Transport,
        variant: Variant::Uniform,
        text: include_str!("../../presets/reference/transport_uniform.toml"),
    },
    Preset {
        family: Family::Reference,
        domain: Domain::Transport,
        variant: Variant::Flexible,
        text: include_str!("../../presets/reference/transport_flexible.toml"),
    },
    Preset {
        family: Family::Reference,
        domain: Domain::Soccer,
        variant: Variant::Uniform,
        text: include_str!("../../presets/reference/soccer_uniform.toml"),
    },
    Preset {
        family: Family::Reference,
        domain: Domain::Soccer,
        variant: Variant::Flexible,
        text: include_str!("../../presets/reference/soccer_flexible.toml"),
    },
];

/// The preset of `family` for `domain` and `variant`, if there is one.
pub fn find(family: Family, domain: Domain, variant: Variant) -> Option<&'static Preset> {
    PRESETS
        .iter()
        .find(|p| p.family == family && p.domain == domain && p.variant == variant)
}
