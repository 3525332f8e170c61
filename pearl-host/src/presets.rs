//! The embedded presets: `pearl-host/presets/<family>/<domain>_<variant>.toml` (inside the
//! `pearl-host` package, so that its `cargo package` holds them), compiled into the binary with
//! `include_str!` so that `pearl` stands alone.
//!
//! - family `reference` (the default of `pearl train`): the values of the reference code's YAML
//!   files (`yamls/<domain>_<variant>_0.yaml`) and the reference code's side of docs/algorithm.md §6,
//!   the settings that reproduce the paper's results;
//! - family `paper-tables`: the paper's tables 1 (flexible) and 2 (uniform) taken literally
//!   (docs/algorithm.md §5), the paper's side of every difference in docs/algorithm.md §6. It was called
//!   `paper` before; that name is refused with a message naming the new one ([`parse_family`]).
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
}

impl Family {
    /// Every family.
    pub const ALL: [Family; 2] = [Family::Reference, Family::PaperTables];

    /// The directory name under `pearl-host/presets/`, and the name on the command line.
    pub fn as_str(self) -> &'static str {
        match self {
            Family::PaperTables => "paper-tables",
            Family::Reference => "reference",
        }
    }
}

/// Parse a family name as given to `--preset`: `reference` or `paper-tables`. The old name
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
        "unknown preset family `{name}`; the families are `reference` (the default) and \
         `paper-tables`"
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
];

/// The preset of `family` for `domain` and `variant`, if there is one.
pub fn find(family: Family, domain: Domain, variant: Variant) -> Option<&'static Preset> {
    PRESETS
        .iter()
        .find(|p| p.family == family && p.domain == domain && p.variant == variant)
}
