//! Office: the continuous 3×3-room OfficeWorld of PEARL ("get coffee and mail, then go to
//! the office").
//!
//! A port of `OfficeParamActionsEnv` (`environments/envs/office_param_actions.py`, map
//! `environments/maps/office.cfg`) of the reference implementation AAIR-lab/PEARL at
//! `7c242fc`, as used by its `yamls/office_*_0.yaml`.
//!
//! ## Description
//!
//! A point robot moves in the unit square, divided by 0.01-thick walls into a 3×3 grid of
//! rooms with a door about 0.1 wide between every two adjacent rooms. It starts in the
//! top-left room at (0.05, 0.05), picks up coffee at (0.1, 0.8) and mail at (0.54, 0.55)
//! automatically on arrival, and must then reach the office at (0.95, 0.95). "At X" is the
//! Chebyshev box `|s0 − X0| ≤ 0.06 ∧ |s1 − X1| ≤ 0.06`.
//!
//! Coordinates follow the map file: s0 is the horizontal axis, s1 the vertical one, origin at
//! the top-left, s1 growing downwards. Walls: [`walls`].
//!
//! ## Action Space
//!
//! Four labels, one real parameter `d` each. [`action_name`] gives the reference's names, which
//! do not match the map; [`map_direction`] gives the direction of the move on the map (s0 to
//! the right, s1 downwards), which `pearl map` uses:
//!
//! | label | reference name | on the map | `d`           | effect    |
//! |-------|----------------|------------|---------------|-----------|
//! | 0     | up             | left       | [−0.05, 0]    | s0 += d   |
//! | 1     | down           | right      | [0, 0.05]     | s0 += d   |
//! | 2     | left           | up         | [−0.05, 0]    | s1 += d   |
//! | 3     | right          | down       | [0, 0.05]     | s1 += d   |
//!
//! Parameters are clipped to these bounds with [`ActionSpace::clip`] before use (the reference
//! uses them unclipped; its learner only draws in-range values).
//!
//! **Slip.** With probability [`OfficeConfig::slip_prob`] (0.1) the label is replaced by a
//! uniformly chosen perpendicular one ({0,1} → {2,3}, {2,3} → {0,1}) and the *same signed `d`*
//! is applied on the other axis; both perpendicular labels have the same effect. Random draws
//! per step, in the reference's order: (1) the slip test, `rng.bernoulli(slip_prob)`; (2) only
//! on a slip, the perpendicular choice, `rng.below(2)`. The reference slips when
//! `uniform(0,1) > 0.9`; pearl slips when `u < slip_prob`, the same probability, exact at 0
//! and 1. `slip_prob = 0.0` switches noise off (the draw still happens).
//!
//! **Moves and collisions.** The robot is a point. The move to `next = current + d·axis` is
//! rejected (the robot stays) when `next` is outside `[0, 1)²`, or the closed segment
//! current→next touches any wall (boundary included, as shapely `intersects`). The
//! reference's separate "next strictly inside a wall" test is implied by the segment test and
//! is not repeated. There is no sliding.
//!
//! An unknown label (≥ 4) is a rejected no-op: reward −2, no random draw, the step counts.
//!
//! ## Observation Space
//!
//! `[s0, s1, has_coffee, has_mail]`: s0, s1 continuous on [0, 1] (positions reached are in
//! `[0, 1)`), the two items as [`Var::flag`]s.
//!
//! ## Rewards
//!
//! A rejected move gives −2. An accepted move gives, in the reference's `elif` order:
//! no coffee yet and at the coffee → has_coffee = 1, reward 0; elif no mail yet and at the mail
//! → has_mail = 1, reward 0; elif at the office with both → +1000 and the episode ends in
//! success; else −1. There are no pickup or drop actions.
//!
//! ## Starting State
//!
//! [`Env::reset`] always starts at (0.05, 0.05) with no items and uses no randomness.
//! [`Env::reset_from`] takes the full state `[s0, s1, has_coffee, has_mail]`: s0, s1 finite in
//! `[0, 1)`, flags exactly 0 or 1, the point not strictly inside a wall; it resets and then sets
//! the flags (docs/domains.md §8).
//!
//! ## Episode End
//!
//! - Termination: the office is reached with both items (`terminated`, `info.success`).
//! - Truncation: the step counter, incremented at the start of every step, reaches
//!   [`OfficeConfig::horizon`] (400): `truncated` on step 400, as the reference's
//!   `steps >= step_max` after the increment. Both flags are set when the goal is reached on
//!   the last step. Stepping on after an end continues the dynamics (as the reference does);
//!   the caller should reset.
//!
//! ## Arguments
//!
//! [`OfficeConfig`]: `slip_prob` (0.1) and `horizon` (400).
//!
//! ## Version History
//!
//! - v0: port of the reference at `7c242fc`. Departures: parameters are clipped; the slip test
//!   is `u < p` instead of `u > 1 − p`; the environment sets `truncated` itself (the reference
//!   returns a single `done`); unknown labels are rejected no-ops (the reference would raise);
//!   random draws come from pearl's PCG32, so trajectories with slip on match the reference's
//!   only in distribution.

use pearl_core::env::{Env, Info, StartError, Step};
use pearl_core::rng::Pcg32;
use pearl_core::space::{Action, ActionSpace, ActionSpec, Obs, Param, StateSpace, Var, obs_from};

use crate::geom::{self, Rect};

/// The environment's versioned id.
pub const ID: &str = "Office-v0";
/// The fixed start position (the reference's `start_pos`).
pub const START: [f64; 2] = [0.05, 0.05];
/// Where the coffee is.
pub const COFFEE: [f64; 2] = [0.1, 0.8];
/// Where the mail is.
pub const MAIL: [f64; 2] = [0.54, 0.55];
/// The office (target).
pub const OFFICE: [f64; 2] = [0.95, 0.95];
/// Half-width of the Chebyshev "at" box (`proximity_dist`).
pub const PROXIMITY: f64 = 0.06;
/// Largest move magnitude (the parameter bound).
pub const MAX_STEP: f64 = 0.05;
/// Reward of an accepted move that is not a pickup or the goal (`move_cost`).
pub const MOVE_REWARD: f64 = -1.0;
/// Reward of a rejected move (`collision_cost`).
pub const COLLISION_REWARD: f64 = -2.0;
/// Reward of reaching the office with both items (`goal_reward`).
pub const GOAL_REWARD: f64 = 1000.0;

/// The 20 wall rectangles of `office.cfg` (s0-range × s1-range): 4 border strips, then the
/// walls at s1 ∈ [0.32, 0.33] and [0.66, 0.67], then those at s0 ∈ [0.32, 0.33] and
/// [0.66, 0.67]. Note the door edge 0.44 (not 0.45) of the second row.
const WALLS: [Rect; 20] = [
    Rect::new(0.0, 1.0, 0.0, 0.01),
    Rect::new(0.0, 0.01, 0.0, 1.0),
    Rect::new(0.0, 1.0, 0.99, 1.0),
    Rect::new(0.99, 1.0, 0.0, 1.0),
    Rect::new(0.0, 0.1, 0.32, 0.33),
    Rect::new(0.2, 0.45, 0.32, 0.33),
    Rect::new(0.55, 0.8, 0.32, 0.33),
    Rect::new(0.9, 1.0, 0.32, 0.33),
    Rect::new(0.0, 0.1, 0.66, 0.67),
    Rect::new(0.2, 0.44, 0.66, 0.67),
    Rect::new(0.55, 0.8, 0.66, 0.67),
    Rect::new(0.9, 1.0, 0.66, 0.67),
    Rect::new(0.32, 0.33, 0.0, 0.1),
    Rect::new(0.32, 0.33, 0.2, 0.45),
    Rect::new(0.32, 0.33, 0.55, 0.8),
    Rect::new(0.32, 0.33, 0.9, 1.0),
    Rect::new(0.66, 0.67, 0.0, 0.1),
    Rect::new(0.66, 0.67, 0.2, 0.45),
    Rect::new(0.66, 0.67, 0.55, 0.8),
    Rect::new(0.66, 0.67, 0.9, 1.0),
];

/// The wall rectangles of the map, for collision tests and drawing.
pub fn walls() -> &'static [Rect] {
    &WALLS
}

/// The reference's name of action `label` (`"up"`, `"down"`, `"left"`, `"right"`), or
/// `"unknown"`.
pub fn action_name(label: u8) -> &'static str {
    match label {
        0 => "up",
        1 => "down",
        2 => "left",
        3 => "right",
        _ => "unknown",
    }
}

/// The direction move `label` takes the robot on the map, whose s0 axis points right and s1
/// axis down (the map file's and `pearl map`'s orientation): `"left"` (0: s0 decreases),
/// `"right"` (1), `"up"` (2: s1 decreases), `"down"` (3), or `"unknown"`. The reference's names
/// ([`action_name`]) call these up, down, left and right.
pub fn map_direction(label: u8) -> &'static str {
    match label {
        0 => "left",
        1 => "right",
        2 => "up",
        3 => "down",
        _ => "unknown",
    }
}

/// The reference's rejection rule for a move `from → to`: `to` outside `[0, 1)²` or the closed
/// segment touching a wall (`within_bounds`, `collision_point`, `colliding`).
pub fn move_rejected(from: [f64; 2], to: [f64; 2]) -> bool {
    !geom::in_unit_square(to) || WALLS.iter().any(|w| w.intersects_segment(from, to))
}

/// The label a slip turns `label` into: a uniform choice among the perpendicular labels
/// (the reference's `_action_probs`), one `rng.below(2)` draw.
pub(crate) fn perpendicular(label: u8, rng: &mut Pcg32) -> u8 {
    let base = if label < 2 { 2 } else { 0 };
    // below(2) is 0 or 1, so the sum stays a move label
    base + (rng.below(2) as u8)
}

/// The arguments of [`Office`]; `Default` is the reference.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct OfficeConfig {
    /// Probability that a move slips to a perpendicular direction (reference 0.1; 0 = off).
    pub slip_prob: f64,
    /// Primitive steps after which the episode is truncated (reference `step_max` 400).
    pub horizon: u32,
}

impl Default for OfficeConfig {
    fn default() -> Self {
        OfficeConfig {
            slip_prob: 0.1,
            horizon: 400,
        }
    }
}

/// The Office environment (see the [module documentation](self)).
#[derive(Clone, Debug)]
pub struct Office {
    config: OfficeConfig,
    observation_space: StateSpace,
    action_space: ActionSpace,
    pos: [f64; 2],
    has_coffee: bool,
    has_mail: bool,
    steps: u32,
}

impl Office {
    /// An environment with `config`, in its initial state.
    ///
    /// # Panics
    /// Never: the spaces are fixed and within pearl-core's capacities (a test builds them).
    pub fn new(config: OfficeConfig) -> Self {
        let observation_space = StateSpace::new(&[
            Var::continuous(0.0, 1.0),
            Var::continuous(0.0, 1.0),
            Var::flag(),
            Var::flag(),
        ])
        .expect("static Office state space");
        let neg = ActionSpec::new(&[Param::real(-MAX_STEP, 0.0)]).expect("static parameter");
        let pos = ActionSpec::new(&[Param::real(0.0, MAX_STEP)]).expect("static parameter");
        let action_space = ActionSpace::new(&[neg.clone(), pos.clone(), neg, pos])
            .expect("static Office action space");
        Office {
            config,
            observation_space,
            action_space,
            pos: START,
            has_coffee: false,
            has_mail: false,
            steps: 0,
        }
    }

    /// The configuration.
    pub fn config(&self) -> &OfficeConfig {
        &self.config
    }

    /// The robot's position `[s0, s1]`.
    pub fn position(&self) -> [f64; 2] {
        self.pos
    }

    /// Steps taken in the current episode.
    pub fn steps(&self) -> u32 {
        self.steps
    }

    fn obs(&self) -> Obs {
        obs_from(&[
            self.pos[0],
            self.pos[1],
            f64::from(u8::from(self.has_coffee)),
            f64::from(u8::from(self.has_mail)),
        ])
    }

    /// The step's outcome once the reward and success are known (horizon check after the
    /// increment, as the reference).
    fn finish(&self, reward: f64, success: bool) -> Step {
        Step {
            obs: self.obs(),
            reward,
            terminated: success,
            truncated: self.steps >= self.config.horizon,
            info: Info { success },
        }
    }
}

impl Default for Office {
    fn default() -> Self {
        Office::new(OfficeConfig::default())
    }
}

/// A flag of a start vector: exactly 0 or 1.
pub(crate) fn flag_value(x: f64, index: usize) -> Result<bool, StartError> {
    if x == 0.0 {
        Ok(false)
    } else if x == 1.0 {
        Ok(true)
    } else {
        Err(StartError::OutOfBounds(index))
    }
}

/// A start coordinate: finite in `[0, 1)` (the positions the reference can reach).
pub(crate) fn coord_value(x: f64, index: usize) -> Result<f64, StartError> {
    if (0.0..1.0).contains(&x) {
        Ok(x)
    } else {
        Err(StartError::OutOfBounds(index))
    }
}

impl Env for Office {
    fn id(&self) -> &'static str {
        ID
    }

    fn observation_space(&self) -> &StateSpace {
        &self.observation_space
    }

    fn action_space(&self) -> &ActionSpace {
        &self.action_space
    }

    /// The reference's `reset`: (0.05, 0.05), no items, step counter 0. No random draw.
    fn reset(&mut self, _rng: &mut Pcg32) -> Obs {
        self.pos = START;
        self.has_coffee = false;
        self.has_mail = false;
        self.steps = 0;
        self.obs()
    }

    /// Starts from `start = [s0, s1, has_coffee, has_mail]` (see Starting State). No random
    /// draw.
    fn reset_from(&mut self, start: &[f64], rng: &mut Pcg32) -> Result<Obs, StartError> {
        let &[s0, s1, coffee, mail] = start else {
            return Err(StartError::WrongLength {
                expected: 4,
                got: start.len(),
            });
        };
        let p = [coord_value(s0, 0)?, coord_value(s1, 1)?];
        let has_coffee = flag_value(coffee, 2)?;
        let has_mail = flag_value(mail, 3)?;
        if WALLS.iter().any(|w| w.contains_strict(p)) {
            return Err(StartError::Blocked);
        }
        self.reset(rng);
        self.pos = p;
        self.has_coffee = has_coffee;
        self.has_mail = has_mail;
        Ok(self.obs())
    }

    /// One primitive step of the reference's `step` (see the module documentation).
    fn step(&mut self, action: &Action, rng: &mut Pcg32) -> Step {
        self.steps = self.steps.saturating_add(1);
        let Ok(action) = self.action_space.clip(action) else {
            return self.finish(COLLISION_REWARD, false);
        };
        let mut label = action.label;
        if rng.bernoulli(self.config.slip_prob) {
            label = perpendicular(label, rng);
        }
        let d = action.params[0];
        let next = if label < 2 {
            [self.pos[0] + d, self.pos[1]]
        } else {
            [self.pos[0], self.pos[1] + d]
        };
        if move_rejected(self.pos, next) {
            return self.finish(COLLISION_REWARD, false);
        }
        self.pos = next;
        let (reward, success) = if !self.has_coffee && geom::near(self.pos, COFFEE, PROXIMITY) {
            self.has_coffee = true;
            (0.0, false)
        } else if !self.has_mail && geom::near(self.pos, MAIL, PROXIMITY) {
            self.has_mail = true;
            (0.0, false)
        } else if self.has_coffee && self.has_mail && geom::near(self.pos, OFFICE, PROXIMITY) {
            (GOAL_REWARD, true)
        } else {
            (MOVE_REWARD, false)
        };
        self.finish(reward, success)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spaces_build() {
        let env = Office::default();
        assert_eq!(env.observation_space().len(), 4);
        assert_eq!(env.action_space().len(), 4);
        assert_eq!(env.id(), "Office-v0");
    }

    #[test]
    fn perpendicular_labels() {
        let mut rng = Pcg32::new(1, 2);
        for _ in 0..100 {
            assert!(matches!(perpendicular(0, &mut rng), 2 | 3));
            assert!(matches!(perpendicular(1, &mut rng), 2 | 3));
            assert!(matches!(perpendicular(2, &mut rng), 0 | 1));
            assert!(matches!(perpendicular(3, &mut rng), 0 | 1));
        }
    }
}
