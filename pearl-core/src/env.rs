//! The environment interface, in the Gymnasium spirit, that the four domains implement.
//!
//! It lives in pearl-core so that both the host and a firmware can drive an environment. An
//! environment never owns randomness: every stochastic draw comes from the [`Pcg32`] that the
//! caller lends to [`Env::reset`] and [`Env::step`], so a seeded caller gets a reproducible
//! trajectory.
//!
//! Episode ends: `terminated` is a true end of the task (goal, catch, ball out, Soccer's
//! 100-action cap that pays a reward); `truncated` is the domain's horizon (Office 400, Pinball
//! 600, Transport 400 primitive steps). The reference learner treats both as terminal in its TD
//! target; the agent's configuration says what pearl does.

use crate::rng::Pcg32;
use crate::space::{Action, ActionSpace, Obs, StateSpace};

/// What a step reports beside the reward.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Info {
    /// The task's goal was reached on this step.
    pub success: bool,
}

/// The outcome of one primitive step.
#[derive(Clone, Debug, PartialEq)]
pub struct Step {
    /// The observation after the step.
    pub obs: Obs,
    /// The step's reward.
    pub reward: f64,
    /// The episode ended by the task's own rule (goal, failure, Soccer's action cap).
    pub terminated: bool,
    /// The episode ended by the horizon.
    pub truncated: bool,
    /// Success flag and friends.
    pub info: Info,
}

impl Step {
    /// `terminated || truncated`.
    pub fn done(&self) -> bool {
        self.terminated || self.truncated
    }
}

/// Why a given start state was refused by [`Env::reset_from`].
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[non_exhaustive]
pub enum StartError {
    /// The start vector has the wrong length.
    WrongLength {
        /// The number of values the domain's start takes.
        expected: usize,
        /// The number given.
        got: usize,
    },
    /// A value is NaN or infinite, or outside its bounds; the index of the value.
    OutOfBounds(usize),
    /// The start position lies inside an obstacle.
    Blocked,
}

impl core::fmt::Display for StartError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            StartError::WrongLength { expected, got } => {
                write!(f, "the start takes {expected} values, got {got}")
            }
            StartError::OutOfBounds(i) => {
                write!(f, "start value {i} is not finite or out of bounds")
            }
            StartError::Blocked => write!(f, "the start position lies inside an obstacle"),
        }
    }
}

impl core::error::Error for StartError {}

/// A parameterized-action environment.
///
/// Parameters outside their declared bounds are clipped to them (see [`ActionSpace::clip`]);
/// an unknown label is a programmer error that each domain documents.
pub trait Env {
    /// A short versioned id, e.g. `"Office-v0"`.
    fn id(&self) -> &'static str;
    /// The observation (state) space.
    fn observation_space(&self) -> &StateSpace;
    /// The parameterized action space.
    fn action_space(&self) -> &ActionSpace;
    /// Starts a new episode and returns the first observation.
    fn reset(&mut self, rng: &mut Pcg32) -> Obs;
    /// Starts a new episode from a given start (the state vector for most domains, the player's
    /// y for Soccer; each domain documents its form).
    ///
    /// # Errors
    /// [`StartError`] naming what is wrong with `start`; the environment is then unchanged.
    fn reset_from(&mut self, start: &[f64], rng: &mut Pcg32) -> Result<Obs, StartError>;
    /// Applies one concrete action.
    fn step(&mut self, action: &Action, rng: &mut Pcg32) -> Step;
}
