//! State variables and action parameters: their kinds and bounds, and the concrete [`Action`].
//!
//! A state space is a box over at most [`MAX_STATE_VARS`] variables, each continuous, integer or
//! a flag. An action space is a set of at most [`MAX_ACTIONS`] labels, each with 0 to
//! [`MAX_PARAMS`] real or integer parameters (Robot Soccer's kick-to has two). Bounds are `f64`
//! because the environments simulate in `f64`; the abstraction trees store `f32` copies.

use heapless::Vec;

/// Most state variables a space can hold (Robot Soccer has 17).
pub const MAX_STATE_VARS: usize = 20;
/// Most action labels an action space can hold.
pub const MAX_ACTIONS: usize = 8;
/// Most parameters one action label can take.
pub const MAX_PARAMS: usize = 2;

/// An observation: one value per state variable, without a heap.
pub type Obs = Vec<f64, MAX_STATE_VARS>;

/// Builds an [`Obs`] from a slice, keeping at most [`MAX_STATE_VARS`] values.
pub fn obs_from(values: &[f64]) -> Obs {
    let mut obs = Obs::new();
    for &v in values.iter().take(MAX_STATE_VARS) {
        // Cannot fail: at most MAX_STATE_VARS values are taken.
        let _ = obs.push(v);
    }
    obs
}

/// The kind of a state variable.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum VarKind {
    /// A real-valued variable.
    Continuous,
    /// An integer-valued variable (e.g. Transport's city).
    Integer,
    /// A 0/1 flag (e.g. Office's has-coffee).
    Flag,
}

/// One state variable: its kind and its bounds `[low, high]` (both inclusive as a space).
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Var {
    /// What values the variable takes.
    pub kind: VarKind,
    /// Lower bound.
    pub low: f64,
    /// Upper bound.
    pub high: f64,
}

impl Var {
    /// A continuous variable on `[low, high]`.
    pub const fn continuous(low: f64, high: f64) -> Self {
        Var {
            kind: VarKind::Continuous,
            low,
            high,
        }
    }
    /// An integer variable on `[low, high]`.
    pub const fn integer(low: f64, high: f64) -> Self {
        Var {
            kind: VarKind::Integer,
            low,
            high,
        }
    }
    /// A 0/1 flag.
    pub const fn flag() -> Self {
        Var {
            kind: VarKind::Flag,
            low: 0.0,
            high: 1.0,
        }
    }
}

/// Errors building or checking a space, or a value against it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[non_exhaustive]
pub enum SpaceError {
    /// More variables than [`MAX_STATE_VARS`].
    TooManyVars,
    /// More action labels than [`MAX_ACTIONS`].
    TooManyActions,
    /// More parameters on one action than [`MAX_PARAMS`].
    TooManyParams,
    /// A bound pair is not finite or has `low > high`; the index of the variable or parameter.
    BadBounds(usize),
    /// An action label outside the action space.
    UnknownLabel(u8),
    /// A value is NaN or infinite; its index.
    NonFinite(usize),
    /// A vector has the wrong length.
    WrongLength {
        /// The length the space requires.
        expected: usize,
        /// The length given.
        got: usize,
    },
}

impl core::fmt::Display for SpaceError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            SpaceError::TooManyVars => write!(f, "more than {MAX_STATE_VARS} state variables"),
            SpaceError::TooManyActions => write!(f, "more than {MAX_ACTIONS} action labels"),
            SpaceError::TooManyParams => {
                write!(f, "more than {MAX_PARAMS} parameters on an action")
            }
            SpaceError::BadBounds(i) => write!(f, "bounds of entry {i} are not finite and ordered"),
            SpaceError::UnknownLabel(l) => write!(f, "action label {l} is not in the action space"),
            SpaceError::NonFinite(i) => write!(f, "value {i} is NaN or infinite"),
            SpaceError::WrongLength { expected, got } => {
                write!(f, "expected {expected} values, got {got}")
            }
        }
    }
}

impl core::error::Error for SpaceError {}

fn check_bounds(i: usize, low: f64, high: f64) -> Result<(), SpaceError> {
    if low.is_finite() && high.is_finite() && low <= high {
        Ok(())
    } else {
        Err(SpaceError::BadBounds(i))
    }
}

/// A box over the state variables.
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct StateSpace {
    vars: Vec<Var, MAX_STATE_VARS>,
}

impl StateSpace {
    /// A state space over `vars`.
    ///
    /// # Errors
    /// [`SpaceError::TooManyVars`] or [`SpaceError::BadBounds`].
    pub fn new(vars: &[Var]) -> Result<Self, SpaceError> {
        let mut v = Vec::new();
        for (i, var) in vars.iter().enumerate() {
            check_bounds(i, var.low, var.high)?;
            v.push(*var).map_err(|_| SpaceError::TooManyVars)?;
        }
        Ok(StateSpace { vars: v })
    }
    /// The variables.
    pub fn vars(&self) -> &[Var] {
        &self.vars
    }
    /// Number of variables.
    pub fn len(&self) -> usize {
        self.vars.len()
    }
    /// `true` when the space has no variable.
    pub fn is_empty(&self) -> bool {
        self.vars.is_empty()
    }
    /// Whether `obs` has the right length, is finite and lies inside the bounds (inclusive).
    pub fn contains(&self, obs: &[f64]) -> bool {
        obs.len() == self.vars.len()
            && obs
                .iter()
                .zip(self.vars.iter())
                .all(|(&x, v)| x.is_finite() && x >= v.low && x <= v.high)
    }
}

/// The kind of an action parameter.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum ParamKind {
    /// A real-valued parameter.
    Real,
    /// An integer-valued parameter (e.g. Transport's destination city); the environment
    /// truncates the value it is given.
    Integer,
}

/// One action parameter: its kind and bounds `[low, high]`.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Param {
    /// Real or integer.
    pub kind: ParamKind,
    /// Lower bound.
    pub low: f64,
    /// Upper bound.
    pub high: f64,
}

impl Param {
    /// A real parameter on `[low, high]`.
    pub const fn real(low: f64, high: f64) -> Self {
        Param {
            kind: ParamKind::Real,
            low,
            high,
        }
    }
    /// An integer parameter on `[low, high]`.
    pub const fn integer(low: f64, high: f64) -> Self {
        Param {
            kind: ParamKind::Integer,
            low,
            high,
        }
    }
}

/// The parameters of one action label.
#[derive(Clone, Debug, PartialEq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct ActionSpec {
    /// The parameters, in order.
    pub params: Vec<Param, MAX_PARAMS>,
}

impl ActionSpec {
    /// An action with the given parameters.
    ///
    /// # Errors
    /// [`SpaceError::TooManyParams`] or [`SpaceError::BadBounds`].
    pub fn new(params: &[Param]) -> Result<Self, SpaceError> {
        let mut v = Vec::new();
        for (i, p) in params.iter().enumerate() {
            check_bounds(i, p.low, p.high)?;
            v.push(*p).map_err(|_| SpaceError::TooManyParams)?;
        }
        Ok(ActionSpec { params: v })
    }
}

/// A parameterized action space: labels `0..len()`, each with its own parameters.
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct ActionSpace {
    actions: Vec<ActionSpec, MAX_ACTIONS>,
}

impl ActionSpace {
    /// An action space over `actions` (label `i` is `actions[i]`).
    ///
    /// # Errors
    /// [`SpaceError::TooManyActions`].
    pub fn new(actions: &[ActionSpec]) -> Result<Self, SpaceError> {
        let mut v = Vec::new();
        for a in actions {
            v.push(a.clone()).map_err(|_| SpaceError::TooManyActions)?;
        }
        Ok(ActionSpace { actions: v })
    }
    /// The actions.
    pub fn actions(&self) -> &[ActionSpec] {
        &self.actions
    }
    /// Number of labels.
    pub fn len(&self) -> usize {
        self.actions.len()
    }
    /// `true` when there is no label.
    pub fn is_empty(&self) -> bool {
        self.actions.is_empty()
    }
    /// The parameters of `label`, if it exists.
    pub fn get(&self, label: u8) -> Option<&ActionSpec> {
        self.actions.get(usize::from(label))
    }
    /// `action` with every parameter clipped to its bounds (NaN goes to the lower bound) and the
    /// unused parameter slots set to 0.
    ///
    /// # Errors
    /// [`SpaceError::UnknownLabel`] for a label outside the space.
    pub fn clip(&self, action: &Action) -> Result<Action, SpaceError> {
        let spec = self
            .get(action.label)
            .ok_or(SpaceError::UnknownLabel(action.label))?;
        let mut out = Action {
            label: action.label,
            params: [0.0; MAX_PARAMS],
        };
        for (i, p) in spec.params.iter().enumerate() {
            out.params[i] = crate::math::clamp(action.params[i], p.low, p.high);
        }
        Ok(out)
    }
}

/// A concrete parameterized action: a label and its parameter values.
///
/// Only the first `k` entries of `params` are used, `k` being the label's parameter count;
/// the rest are ignored.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Action {
    /// The action label, an index into the [`ActionSpace`].
    pub label: u8,
    /// Parameter values.
    pub params: [f64; MAX_PARAMS],
}

impl Action {
    /// An action with no parameters.
    pub const fn new(label: u8) -> Self {
        Action {
            label,
            params: [0.0; MAX_PARAMS],
        }
    }
    /// An action with one parameter.
    pub const fn with1(label: u8, p0: f64) -> Self {
        Action {
            label,
            params: [p0, 0.0],
        }
    }
    /// An action with two parameters.
    pub const fn with2(label: u8, p0: f64, p1: f64) -> Self {
        Action {
            label,
            params: [p0, p1],
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clip_and_errors() {
        let space = ActionSpace::new(&[
            ActionSpec::new(&[Param::real(-0.05, 0.0)]).unwrap(),
            ActionSpec::new(&[Param::real(0.0, 40.0), Param::real(-15.0, 15.0)]).unwrap(),
        ])
        .unwrap();
        let a = space.clip(&Action::with1(0, 3.0)).unwrap();
        assert_eq!(a.params, [0.0, 0.0]);
        let a = space.clip(&Action::with2(1, f64::NAN, 99.0)).unwrap();
        assert_eq!(a.params, [0.0, 15.0]);
        assert_eq!(
            space.clip(&Action::new(2)),
            Err(SpaceError::UnknownLabel(2))
        );
        assert_eq!(
            ActionSpec::new(&[Param::real(1.0, 0.0)]),
            Err(SpaceError::BadBounds(0))
        );
        let too_many = [Param::real(0.0, 1.0); 3];
        assert_eq!(ActionSpec::new(&too_many), Err(SpaceError::TooManyParams));
    }

    #[test]
    fn state_space_contains() {
        let s = StateSpace::new(&[Var::continuous(0.0, 1.0), Var::flag()]).unwrap();
        assert!(s.contains(&[1.0, 0.0]));
        assert!(!s.contains(&[1.0]));
        assert!(!s.contains(&[f64::NAN, 0.0]));
        assert!(!s.contains(&[1.1, 0.0]));
        assert_eq!(
            StateSpace::new(&[Var::continuous(0.0, f64::INFINITY)]),
            Err(SpaceError::BadBounds(0))
        );
        assert_eq!(
            StateSpace::new(&[Var::flag(); MAX_STATE_VARS + 1]),
            Err(SpaceError::TooManyVars)
        );
        assert_eq!(obs_from(&[1.0; 30]).len(), MAX_STATE_VARS);
    }
}
