//! Multi-city Transport ("logistics"): fetch a package in one city and deliver it in another,
//! flying between cities from their airports.
//!
//! A port of `MulticityParamActionsEnv` (`environments/envs/logistics_param_actions.py`, maps
//! `environments/maps/city1.cfg`, `city2.cfg`, `city3.cfg` = cities 0, 1, 2) of the reference
//! implementation AAIR-lab/PEARL at `7c242fc`, with the positions of its
//! `yamls/logistics_*_0.yaml`.
//!
//! ## Description
//!
//! Three cities, each its own unit square of axis-aligned blocks separated by roads 0.1 or
//! 0.05 wide ([`walls`]). The agent starts at (0.2, 0.7) in city 0. The package is at
//! (0.2, 0.7) in city 1 ([`PACKAGE`]), the destination at (0.2, 0.7) in city 2
//! ([`DESTINATION`]). Each city has three airports ([`airports`]). "At / near" is the Chebyshev
//! box `|Δs0| ≤ 0.06 ∧ |Δs1| ≤ 0.06`; the package and destination count only in their city.
//! Same frame as [`crate::office`]: s0 horizontal, s1 vertical growing downwards.
//!
//! Facts of the maps (tested in `tests/transport.rs`): with the 0.03 end-point disc a 0.05
//! road cannot be used, so city 1's airport (0.2, 0.25) is an isolated pocket and its airport
//! (0.7, 0.25) lies on a block (every move from it is rejected; the agent can only fly out).
//!
//! ## Action Space
//!
//! | label | name  | parameter                 | effect                      |
//! |-------|-------|---------------------------|-----------------------------|
//! | 0     | up    | real `d` ∈ [−0.05, 0]     | s0 += d                     |
//! | 1     | down  | real `d` ∈ [0, 0.05]      | s0 += d                     |
//! | 2     | left  | real `d` ∈ [−0.05, 0]     | s1 += d                     |
//! | 3     | right | real `d` ∈ [0, 0.05]      | s1 += d                     |
//! | 4     | fly   | integer city ∈ [0, 2]     | fly to `floor(p)`, see below|
//!
//! Parameters are clipped to these bounds with [`ActionSpace::clip`] before use.
//!
//! **Fly's parameter box is [0, 2], the reference's is [0, 3].** The reference declares [0, 3]
//! and its learner draws `uniform(0, 3)` and truncates, a uniform draw over {0, 1, 2} (3 itself
//! would raise `KeyError`). pearl's learner draws integer parameters uniformly from the
//! integers of the box, so [0, 2] gives the same distribution. The destination is
//! `floor(p)` clipped to 0..=2.
//!
//! **Fly.** Only near one of the current city's airports: the city becomes the destination
//! and the agent lands at a uniformly random airport of it (`rng.below(3)`), reward −1, with no
//! collision, pickup or delivery check. Flying to the current city re-rolls the airport. Away
//! from an airport fly is a zero-length move through the normal move rules (usually −1;
//! −2 if the agent's own disc touches a block; it can pick up or deliver).
//!
//! **Slip**, as in Office: with probability [`TransportConfig::slip_prob`] a move is replaced by
//! a uniformly chosen perpendicular one with the same signed `d`. Fly never slips. Random draws
//! per step, in the reference's order: (1) the slip test `rng.bernoulli(slip_prob)`, for every
//! label including fly; (2) only on a slip, the choice among the label's alternatives,
//! `rng.below(2)` for a move, `rng.below(1)` for fly (the reference's `random.choice([4])`,
//! a draw without effect); (3) on a successful fly, the landing airport `rng.below(3)`.
//!
//! **Collisions** (stricter than Office): a move to `next` is rejected (−2) when `next` is
//! outside `[0, 1)²`, or the radius-0.03 polygonal disc around `next` (shapely's 64-gon
//! `buffer(0.03)`, see [`crate::geom::Buffer`]) meets a block of the current city, or the
//! closed segment current→next touches a block. The agent is a disc at the end point but a
//! point along the path.
//!
//! An unknown label (≥ 5) is a rejected no-op: reward −2, no random draw, the step counts.
//!
//! ## Observation Space
//!
//! `[s0, s1, has_package, city]`: s0, s1 continuous on [0, 1], has_package a [`Var::flag`],
//! city `Var::integer(0, 3)` as the reference declares it (only 0, 1, 2 occur).
//!
//! ## Rewards
//!
//! Accepted move: no package and at the package → has_package = 1, reward 0; elif holding it
//! and at the destination → +10000, success; else −1. Fly −1. Rejected −2.
//!
//! ## Starting State
//!
//! [`Env::reset`] always starts at (0.2, 0.7) in city 0 without the package; no randomness.
//! [`Env::reset_from`] takes `[s0, s1, has_package, city]`: s0, s1 finite in `[0, 1)`,
//! has_package exactly 0 or 1, city exactly 0, 1 or 2, the point not strictly inside a block of
//! that city (a point on a block's edge, such as the airport (0.7, 0.25) of city 1, is
//! accepted); it resets and then sets the flag and the city (docs/domains.md §8).
//!
//! ## Episode End
//!
//! - Termination: delivery (`terminated`, `info.success`).
//! - Truncation: the step counter, incremented at the start of every step, reaches
//!   [`TransportConfig::horizon`] (400), as the reference's `steps >= step_max`. Both flags are
//!   set when delivery happens on the last step. Stepping on after an end continues the
//!   dynamics (as the reference does).
//!
//! ## Arguments
//!
//! [`TransportConfig`]: `slip_prob` (0.1) and `horizon` (400).
//!
//! ## Version History
//!
//! - v0: port of the reference at `7c242fc`. Departures: parameters are clipped; fly's box is
//!   [0, 2] (same distribution under pearl's integer draws); the slip test is `u < p`; the
//!   environment sets `truncated` itself; unknown labels are rejected no-ops; draws come from
//!   pearl's PCG32.

use pearl_core::env::{Env, Info, StartError, Step};
use pearl_core::math;
use pearl_core::rng::Pcg32;
use pearl_core::space::{Action, ActionSpace, ActionSpec, Obs, Param, StateSpace, Var, obs_from};

use crate::geom::{self, Buffer, Rect};
use crate::office::{coord_value, flag_value, perpendicular};

/// The environment's versioned id.
pub const ID: &str = "Transport-v0";
/// Number of cities.
pub const CITIES: u8 = 3;
/// The fixed start position (in city [`START_CITY`]).
pub const START: [f64; 2] = [0.2, 0.7];
/// The start city.
pub const START_CITY: u8 = 0;
/// Where the package is (in city [`PACKAGE_CITY`]).
pub const PACKAGE: [f64; 2] = [0.2, 0.7];
/// The package's city.
pub const PACKAGE_CITY: u8 = 1;
/// Where the package must go (in city [`DESTINATION_CITY`]).
pub const DESTINATION: [f64; 2] = [0.2, 0.7];
/// The destination's city.
pub const DESTINATION_CITY: u8 = 2;
/// Half-width of the Chebyshev "at / near" box (`proximity_dist`).
pub const PROXIMITY: f64 = 0.06;
/// Radius of the agent's end-point disc (`Point.buffer(0.03)`).
pub const RADIUS: f64 = 0.03;
/// Largest move magnitude.
pub const MAX_STEP: f64 = 0.05;
/// The fly action's label.
pub const FLY: u8 = 4;
/// Reward of an accepted move or a fly (`move_cost`).
pub const MOVE_REWARD: f64 = -1.0;
/// Reward of a rejected move (`collision_cost`).
pub const COLLISION_REWARD: f64 = -2.0;
/// Reward of the delivery (`goal_reward`).
pub const GOAL_REWARD: f64 = 10_000.0;

const AIRPORTS: [[[f64; 2]; 3]; 3] = [
    [[0.35, 0.7], [0.9, 0.35], [0.9, 0.7]],
    [[0.2, 0.25], [0.5, 0.7], [0.7, 0.25]],
    [[0.4, 0.7], [0.7, 0.35], [0.75, 0.7]],
];

/// The border strips every city has.
const fn border() -> [Rect; 4] {
    [
        Rect::new(0.0, 1.0, 0.0, 0.01),
        Rect::new(0.0, 0.01, 0.0, 1.0),
        Rect::new(0.0, 1.0, 0.99, 1.0),
        Rect::new(0.99, 1.0, 0.0, 1.0),
    ]
}

const fn with_border<const N: usize, const M: usize>(blocks: [Rect; N]) -> [Rect; M] {
    let b = border();
    let mut out = [Rect::new(0.0, 0.0, 0.0, 0.0); M];
    let mut i = 0;
    while i < M {
        out[i] = if i < 4 { b[i] } else { blocks[i - 4] };
        i += 1;
    }
    out
}

/// City 0, `city1.cfg`.
const CITY0: [Rect; 13] = with_border([
    Rect::new(0.0, 0.4, 0.0, 0.3),
    Rect::new(0.45, 0.7, 0.0, 0.3),
    Rect::new(0.8, 1.0, 0.0, 0.3),
    Rect::new(0.0, 0.5, 0.4, 0.65),
    Rect::new(0.55, 0.7, 0.4, 0.65),
    Rect::new(0.8, 1.0, 0.4, 0.65),
    Rect::new(0.0, 0.35, 0.75, 1.0),
    Rect::new(0.45, 0.6, 0.75, 1.0),
    Rect::new(0.7, 1.0, 0.75, 1.0),
]);

/// City 1, `city2.cfg`.
const CITY1: [Rect; 15] = with_border([
    Rect::new(0.0, 0.3, 0.0, 0.2),
    Rect::new(0.35, 0.7, 0.0, 0.3),
    Rect::new(0.8, 1.0, 0.0, 0.2),
    Rect::new(0.0, 0.3, 0.3, 0.65),
    Rect::new(0.35, 0.7, 0.4, 0.5),
    Rect::new(0.35, 0.7, 0.55, 0.65),
    Rect::new(0.8, 1.0, 0.3, 0.65),
    Rect::new(0.0, 0.15, 0.75, 1.0),
    Rect::new(0.25, 0.6, 0.75, 1.0),
    Rect::new(0.7, 0.85, 0.75, 1.0),
    Rect::new(0.9, 1.0, 0.75, 1.0),
]);

/// City 2, `city3.cfg`.
const CITY2: [Rect; 14] = with_border([
    Rect::new(0.0, 0.3, 0.0, 0.6),
    Rect::new(0.35, 0.7, 0.0, 0.3),
    Rect::new(0.8, 1.0, 0.1, 0.2),
    Rect::new(0.0, 0.3, 0.3, 0.65),
    Rect::new(0.35, 0.7, 0.45, 0.55),
    Rect::new(0.55, 0.7, 0.4, 0.65),
    Rect::new(0.8, 1.0, 0.3, 0.65),
    Rect::new(0.0, 0.35, 0.75, 1.0),
    Rect::new(0.45, 0.6, 0.75, 1.0),
    Rect::new(0.7, 1.0, 0.75, 1.0),
]);

/// The block rectangles of `city` (border strips first, then the map's blocks in file order);
/// empty for a city ≥ [`CITIES`].
pub fn walls(city: u8) -> &'static [Rect] {
    match city {
        0 => &CITY0,
        1 => &CITY1,
        2 => &CITY2,
        _ => &[],
    }
}

/// The three airports of `city`, in the reference's order (the landing draw indexes them);
/// empty for a city ≥ [`CITIES`].
pub fn airports(city: u8) -> &'static [[f64; 2]] {
    match AIRPORTS.get(usize::from(city)) {
        Some(a) => a,
        None => &[],
    }
}

/// The reference's name of action `label` (`"up"`, `"down"`, `"left"`, `"right"`, `"fly"`),
/// or `"unknown"`.
pub fn action_name(label: u8) -> &'static str {
    match label {
        0 => "up",
        1 => "down",
        2 => "left",
        3 => "right",
        FLY => "fly",
        _ => "unknown",
    }
}

/// The arguments of [`Transport`]; `Default` is the reference.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct TransportConfig {
    /// Probability that a move slips to a perpendicular direction (reference 0.1; 0 = off).
    pub slip_prob: f64,
    /// Primitive steps after which the episode is truncated (reference `step_max` 400).
    pub horizon: u32,
}

impl Default for TransportConfig {
    fn default() -> Self {
        TransportConfig {
            slip_prob: 0.1,
            horizon: 400,
        }
    }
}

/// The Multi-city Transport environment (see the [module documentation](self)).
#[derive(Clone, Debug)]
pub struct Transport {
    config: TransportConfig,
    observation_space: StateSpace,
    action_space: ActionSpace,
    disc: Buffer,
    pos: [f64; 2],
    city: u8,
    has_package: bool,
    steps: u32,
}

impl Transport {
    /// An environment with `config`, in its initial state.
    ///
    /// # Panics
    /// Never: the spaces are fixed and within pearl-core's capacities (a test builds them).
    pub fn new(config: TransportConfig) -> Self {
        let observation_space = StateSpace::new(&[
            Var::continuous(0.0, 1.0),
            Var::continuous(0.0, 1.0),
            Var::flag(),
            Var::integer(0.0, 3.0),
        ])
        .expect("static Transport state space");
        let neg = ActionSpec::new(&[Param::real(-MAX_STEP, 0.0)]).expect("static parameter");
        let pos = ActionSpec::new(&[Param::real(0.0, MAX_STEP)]).expect("static parameter");
        let fly = ActionSpec::new(&[Param::integer(0.0, f64::from(CITIES - 1))])
            .expect("static parameter");
        let action_space = ActionSpace::new(&[neg.clone(), pos.clone(), neg, pos, fly])
            .expect("static Transport action space");
        Transport {
            config,
            observation_space,
            action_space,
            disc: Buffer::new(RADIUS),
            pos: START,
            city: START_CITY,
            has_package: false,
            steps: 0,
        }
    }

    /// The configuration.
    pub fn config(&self) -> &TransportConfig {
        &self.config
    }

    /// The agent's position `[s0, s1]` in its current city.
    pub fn position(&self) -> [f64; 2] {
        self.pos
    }

    /// The current city.
    pub fn city(&self) -> u8 {
        self.city
    }

    /// Steps taken in the current episode.
    pub fn steps(&self) -> u32 {
        self.steps
    }

    /// The end-point test (the reference's `collision_point`): the 64-gon of radius
    /// [`RADIUS`] around `p` meets a block of `city`.
    pub fn disc_blocked(&self, city: u8, p: [f64; 2]) -> bool {
        walls(city).iter().any(|w| self.disc.intersects_rect(p, w))
    }

    /// The reference's rejection rule for a move `from → to` in `city`: `to` outside
    /// `[0, 1)²`, or the disc at `to` meeting a block, or the closed segment touching one
    /// (`within_bounds`, `collision_point`, `colliding`).
    pub fn move_rejected(&self, city: u8, from: [f64; 2], to: [f64; 2]) -> bool {
        !geom::in_unit_square(to)
            || self.disc_blocked(city, to)
            || walls(city).iter().any(|w| w.intersects_segment(from, to))
    }

    /// Near one of the current city's airports (`_near_airpot`).
    fn near_airport(&self) -> bool {
        airports(self.city)
            .iter()
            .any(|&a| geom::near(self.pos, a, PROXIMITY))
    }

    fn obs(&self) -> Obs {
        obs_from(&[
            self.pos[0],
            self.pos[1],
            f64::from(u8::from(self.has_package)),
            f64::from(self.city),
        ])
    }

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

impl Default for Transport {
    fn default() -> Self {
        Transport::new(TransportConfig::default())
    }
}

/// The destination city of a (clipped) fly parameter: `floor(p)` clipped to `0..=2`.
fn destination(p: f64) -> u8 {
    let c = math::clamp(math::floor(p), 0.0, f64::from(CITIES - 1));
    // c is one of 0.0, 1.0, 2.0 (NaN clamps to 0), so the cast is exact
    c as u8
}

impl Env for Transport {
    fn id(&self) -> &'static str {
        ID
    }

    fn observation_space(&self) -> &StateSpace {
        &self.observation_space
    }

    fn action_space(&self) -> &ActionSpace {
        &self.action_space
    }

    /// The reference's `reset`: (0.2, 0.7) in city 0, no package, step counter 0. No random
    /// draw.
    fn reset(&mut self, _rng: &mut Pcg32) -> Obs {
        self.pos = START;
        self.city = START_CITY;
        self.has_package = false;
        self.steps = 0;
        self.obs()
    }

    /// Starts from `start = [s0, s1, has_package, city]` (see Starting State). No random draw.
    fn reset_from(&mut self, start: &[f64], rng: &mut Pcg32) -> Result<Obs, StartError> {
        let &[s0, s1, package, city] = start else {
            return Err(StartError::WrongLength {
                expected: 4,
                got: start.len(),
            });
        };
        let p = [coord_value(s0, 0)?, coord_value(s1, 1)?];
        let has_package = flag_value(package, 2)?;
        let city = match city {
            0.0 => 0,
            1.0 => 1,
            2.0 => 2,
            _ => return Err(StartError::OutOfBounds(3)),
        };
        if walls(city).iter().any(|w| w.contains_strict(p)) {
            return Err(StartError::Blocked);
        }
        self.reset(rng);
        self.pos = p;
        self.has_package = has_package;
        self.city = city;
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
            label = if label == FLY {
                // the reference draws random.choice([4]): one draw, no effect
                let _ = rng.below(1);
                FLY
            } else {
                perpendicular(label, rng)
            };
        }
        let p = action.params[0];
        let next = match label {
            0 | 1 => [self.pos[0] + p, self.pos[1]],
            2 | 3 => [self.pos[0], self.pos[1] + p],
            _ if self.near_airport() => {
                self.city = destination(p);
                let landing = rng.below(u32::from(CITIES)) as usize;
                if let Some(&a) = airports(self.city).get(landing) {
                    self.pos = a;
                }
                return self.finish(MOVE_REWARD, false);
            }
            _ => self.pos,
        };
        if self.move_rejected(self.city, self.pos, next) {
            return self.finish(COLLISION_REWARD, false);
        }
        self.pos = next;
        let (reward, success) = if !self.has_package
            && self.city == PACKAGE_CITY
            && geom::near(self.pos, PACKAGE, PROXIMITY)
        {
            self.has_package = true;
            (0.0, false)
        } else if self.has_package
            && self.city == DESTINATION_CITY
            && geom::near(self.pos, DESTINATION, PROXIMITY)
        {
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
    fn spaces_and_maps_build() {
        let env = Transport::default();
        assert_eq!(env.observation_space().len(), 4);
        assert_eq!(env.action_space().len(), 5);
        assert_eq!(walls(0).len(), 13);
        assert_eq!(walls(1).len(), 15);
        assert_eq!(walls(2).len(), 14);
        assert!(walls(3).is_empty() && airports(3).is_empty());
        assert_eq!(walls(1)[0], Rect::new(0.0, 1.0, 0.0, 0.01));
        assert_eq!(walls(1)[14], Rect::new(0.9, 1.0, 0.75, 1.0));
    }

    #[test]
    fn destination_truncates_and_clips() {
        assert_eq!(destination(0.0), 0);
        assert_eq!(destination(0.999), 0);
        assert_eq!(destination(1.7), 1);
        assert_eq!(destination(2.0), 2);
        assert_eq!(destination(3.0), 2);
        assert_eq!(destination(-1.0), 0);
        assert_eq!(destination(f64::NAN), 0);
    }
}
