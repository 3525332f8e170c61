//! One type for all four domains, chosen at run time: [`Domain`] names a domain, [`AnyEnv`]
//! holds one and implements [`Env`] by dispatch (no heap, no trait objects), so the host and a
//! firmware can drive any domain through the same code.
//!
//! A policy blob (`pearl_core::policy`) names its domain by one byte, [`Domain::tag`], and the
//! options by [`SETTINGS_LEN`] bytes, [`DomainOptions::settings_bytes`]; [`Domain::from_tag`]
//! and [`DomainOptions::from_settings`] read them back. These four functions are the only place
//! the encoding is written down: the host's export and `pearl rollout` and the firmware use them.

use crate::office::{Office, OfficeConfig};
use crate::pinball::{CfgError, Pinball, PinballConfig};
use crate::soccer::{KickTo, Soccer, SoccerConfig, SoccerVariant};
use crate::transport::{Transport, TransportConfig};
use pearl_core::env::{Env, StartError, Step};
use pearl_core::rng::Pcg32;
use pearl_core::space::{Action, ActionSpace, Obs, StateSpace};

/// The four benchmark domains.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "kebab-case"))]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
pub enum Domain {
    /// Continuous OfficeWorld.
    Office,
    /// Pinball (`pinball_simple_single`).
    Pinball,
    /// Multi-city Transport.
    Transport,
    /// Robot Soccer Goal.
    Soccer,
}

impl Domain {
    /// All domains, in the paper's order.
    pub const ALL: [Domain; 4] = [
        Domain::Office,
        Domain::Pinball,
        Domain::Transport,
        Domain::Soccer,
    ];

    /// The lower-case name used on the command line and in files.
    pub const fn name(self) -> &'static str {
        match self {
            Domain::Office => "office",
            Domain::Pinball => "pinball",
            Domain::Transport => "transport",
            Domain::Soccer => "soccer",
        }
    }

    /// Number of state variables PEARL observes (Office `[x, y, coffee, mail]`, Pinball
    /// `[x, y, ẋ, ẏ]`, Transport `[x, y, package, city]`, Soccer the 17-value observation): the
    /// length of the domain's observation space.
    pub const fn state_dims(self) -> usize {
        match self {
            Domain::Office | Domain::Pinball | Domain::Transport => 4,
            Domain::Soccer => 17,
        }
    }

    /// The byte a policy blob names this domain by: its index in [`Domain::ALL`] (Office 0,
    /// Pinball 1, Transport 2, Soccer 3).
    pub const fn tag(self) -> u8 {
        match self {
            Domain::Office => 0,
            Domain::Pinball => 1,
            Domain::Transport => 2,
            Domain::Soccer => 3,
        }
    }

    /// The domain a policy blob's tag names (the inverse of [`Domain::tag`]); `None` for an
    /// unknown tag.
    pub const fn from_tag(tag: u8) -> Option<Domain> {
        match tag {
            0 => Some(Domain::Office),
            1 => Some(Domain::Pinball),
            2 => Some(Domain::Transport),
            3 => Some(Domain::Soccer),
            _ => None,
        }
    }

    /// The domain of a lower-case name.
    pub fn from_name(name: &str) -> Option<Domain> {
        Domain::ALL.into_iter().find(|d| d.name() == name)
    }

    /// The name of action `label` in this domain.
    pub fn action_name(self, label: u8) -> &'static str {
        match self {
            Domain::Office => crate::office::action_name(label),
            Domain::Pinball => Pinball::action_name(label),
            Domain::Transport => crate::transport::action_name(label),
            Domain::Soccer => crate::soccer::action_name(label),
        }
    }

    /// The name of action `label` as a map shows it: for the moves of Office and Transport (labels
    /// 0–3, same axes) the direction on the map ([`crate::office::map_direction`]), whose s0
    /// axis points right and s1 down; otherwise [`Domain::action_name`].
    pub fn map_action_name(self, label: u8) -> &'static str {
        match (self, label) {
            (Domain::Office | Domain::Transport, 0..=3) => crate::office::map_direction(label),
            _ => self.action_name(label),
        }
    }
}

impl core::fmt::Display for Domain {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(self.name())
    }
}

/// The settings shared by the domains that a run may change.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct DomainOptions {
    /// Noise on (slip probability 0.1 in Office and Transport, entity noise in Soccer); Pinball
    /// has none.
    pub noise: bool,
    /// Robot Soccer's rules: PEARL's (default) or upstream gym-goal's.
    pub soccer_variant: SoccerVariant,
    /// Robot Soccer's kick-to: upstream (only x is used, the default) or corrected (x, y).
    pub kick_to: KickTo,
}

/// Length of [`DomainOptions::settings_bytes`].
pub const SETTINGS_LEN: usize = 3;

impl DomainOptions {
    /// The reward of reaching the goal of `domain` under these options: Office 1 000, Pinball
    /// and Transport 10 000, Soccer its variant's goal reward (200, or 50 for gym-goal). The
    /// scale that reward-relative settings (pearl-host's `plus.bootstrap_bonus`) multiply.
    pub const fn goal_reward(&self, domain: Domain) -> f64 {
        match domain {
            Domain::Office => crate::office::GOAL_REWARD,
            Domain::Pinball => crate::pinball::GOAL_REWARD,
            Domain::Transport => crate::transport::GOAL_REWARD,
            Domain::Soccer => self.soccer_variant.goal_reward(),
        }
    }

    /// The settings bytes a policy blob records these options by: `[noise, soccer variant,
    /// kick-to]`, each 0 or 1 (noise 1 = on; variant 0 = PEARL, 1 = gym-goal; kick-to 0 =
    /// upstream x, 1 = corrected).
    pub const fn settings_bytes(&self) -> [u8; SETTINGS_LEN] {
        [
            self.noise as u8,
            match self.soccer_variant {
                SoccerVariant::Pearl => 0,
                SoccerVariant::GymGoal => 1,
            },
            match self.kick_to {
                KickTo::UpstreamX => 0,
                KickTo::Corrected => 1,
            },
        ]
    }

    /// The options a policy blob's settings bytes record (the inverse of
    /// [`DomainOptions::settings_bytes`]); `None` unless `settings` is [`SETTINGS_LEN`] bytes,
    /// each 0 or 1.
    pub const fn from_settings(settings: &[u8]) -> Option<DomainOptions> {
        let &[noise, variant, kick] = settings else {
            return None;
        };
        let noise = match noise {
            0 => false,
            1 => true,
            _ => return None,
        };
        let soccer_variant = match variant {
            0 => SoccerVariant::Pearl,
            1 => SoccerVariant::GymGoal,
            _ => return None,
        };
        let kick_to = match kick {
            0 => KickTo::UpstreamX,
            1 => KickTo::Corrected,
            _ => return None,
        };
        Some(DomainOptions {
            noise,
            soccer_variant,
            kick_to,
        })
    }
}

impl Default for DomainOptions {
    fn default() -> Self {
        DomainOptions {
            noise: true,
            soccer_variant: SoccerVariant::Pearl,
            kick_to: KickTo::UpstreamX,
        }
    }
}

/// Any of the four domains.
#[allow(clippy::large_enum_variant)]
pub enum AnyEnv {
    /// Office.
    Office(Office),
    /// Pinball.
    Pinball(Pinball),
    /// Transport.
    Transport(Transport),
    /// Robot Soccer Goal.
    Soccer(Soccer),
}

impl AnyEnv {
    /// The domain with the given options and otherwise the reference settings.
    ///
    /// # Errors
    /// Only Pinball can fail, if its embedded configuration does not parse (a build defect).
    pub fn new(domain: Domain, opts: &DomainOptions) -> Result<AnyEnv, CfgError> {
        Ok(match domain {
            Domain::Office => {
                let mut cfg = OfficeConfig::default();
                if !opts.noise {
                    cfg.slip_prob = 0.0;
                }
                AnyEnv::Office(Office::new(cfg))
            }
            Domain::Pinball => AnyEnv::Pinball(Pinball::new(PinballConfig::default())?),
            Domain::Transport => {
                let mut cfg = TransportConfig::default();
                if !opts.noise {
                    cfg.slip_prob = 0.0;
                }
                AnyEnv::Transport(Transport::new(cfg))
            }
            Domain::Soccer => {
                let cfg = SoccerConfig {
                    variant: opts.soccer_variant,
                    kick_to: opts.kick_to,
                    noise: opts.noise,
                    ..SoccerConfig::default()
                };
                AnyEnv::Soccer(Soccer::new(cfg))
            }
        })
    }

    /// Which domain this is.
    pub fn domain(&self) -> Domain {
        match self {
            AnyEnv::Office(_) => Domain::Office,
            AnyEnv::Pinball(_) => Domain::Pinball,
            AnyEnv::Transport(_) => Domain::Transport,
            AnyEnv::Soccer(_) => Domain::Soccer,
        }
    }
}

macro_rules! dispatch {
    ($self:ident, $e:ident => $body:expr) => {
        match $self {
            AnyEnv::Office($e) => $body,
            AnyEnv::Pinball($e) => $body,
            AnyEnv::Transport($e) => $body,
            AnyEnv::Soccer($e) => $body,
        }
    };
}

impl Env for AnyEnv {
    fn id(&self) -> &'static str {
        dispatch!(self, e => e.id())
    }
    fn observation_space(&self) -> &StateSpace {
        dispatch!(self, e => e.observation_space())
    }
    fn action_space(&self) -> &ActionSpace {
        dispatch!(self, e => e.action_space())
    }
    fn reset(&mut self, rng: &mut Pcg32) -> Obs {
        dispatch!(self, e => e.reset(rng))
    }
    fn reset_from(&mut self, start: &[f64], rng: &mut Pcg32) -> Result<Obs, StartError> {
        dispatch!(self, e => e.reset_from(start, rng))
    }
    fn step(&mut self, action: &Action, rng: &mut Pcg32) -> Step {
        dispatch!(self, e => e.step(action, rng))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every combination of the options.
    fn all_options() -> impl Iterator<Item = DomainOptions> {
        [false, true].into_iter().flat_map(|noise| {
            [SoccerVariant::Pearl, SoccerVariant::GymGoal]
                .into_iter()
                .flat_map(move |soccer_variant| {
                    [KickTo::UpstreamX, KickTo::Corrected]
                        .into_iter()
                        .map(move |kick_to| DomainOptions {
                            noise,
                            soccer_variant,
                            kick_to,
                        })
                })
        })
    }

    #[test]
    fn every_domain_round_trips_through_its_tag() {
        for (i, d) in Domain::ALL.into_iter().enumerate() {
            assert_eq!(usize::from(d.tag()), i, "{d}: the tag is its index in ALL");
            assert_eq!(Domain::from_tag(d.tag()), Some(d));
        }
        for tag in 4..=u8::MAX {
            assert_eq!(Domain::from_tag(tag), None, "tag {tag}");
        }
    }

    #[test]
    fn every_option_round_trips_through_its_settings_bytes() {
        let mut seen = std::vec::Vec::new();
        for opts in all_options() {
            let bytes = opts.settings_bytes();
            assert!(bytes.iter().all(|&b| b <= 1), "{bytes:?}");
            assert_eq!(DomainOptions::from_settings(&bytes), Some(opts));
            assert!(!seen.contains(&bytes), "two options share {bytes:?}");
            seen.push(bytes);
        }
        assert_eq!(seen.len(), 8);
        // The values spelled out (the blob format is a contract).
        assert_eq!(DomainOptions::default().settings_bytes(), [1, 0, 0]);
        let other = DomainOptions {
            noise: false,
            soccer_variant: SoccerVariant::GymGoal,
            kick_to: KickTo::Corrected,
        };
        assert_eq!(other.settings_bytes(), [0, 1, 1]);
    }

    #[test]
    fn malformed_settings_are_refused() {
        for bad in [
            &[][..],
            &[1, 0][..],
            &[1, 0, 0, 0][..],
            &[2, 0, 0][..],
            &[1, 2, 0][..],
            &[1, 0, 2][..],
            &[0xff, 0xff, 0xff][..],
        ] {
            assert_eq!(DomainOptions::from_settings(bad), None, "{bad:?}");
        }
    }
}
