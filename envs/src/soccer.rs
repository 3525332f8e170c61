//! Robot Soccer Goal: a striker against a goalkeeper (Masson et al., AAAI 2016), as gym-goal
//! implements it, with PEARL's changes.
//!
//! This is a port of the reference implementation that the PEARL paper ran: the vendored copy of
//! `cycraig/gym-goal` (`environments/envs/gym_goal/gym_goal/envs/{goal_env.py,config.py,util.py}`)
//! behind `environments/envs/goal_param_actions.py` (`GoalWrapperEnv`, `GoalObservationWrapper`,
//! the latter identical to MP-DQN's `common/goal_domain.py` apart from the gym API). Every
//! function below names the reference function whose behaviour it reproduces; the arithmetic is
//! written in the same order as the Python so that an `f64` run matches it to about `1e-12`.
//!
//! # Description
//!
//! A half pitch `x ∈ [0, 20]`, `y ∈ [−15, 15]` with the goal line at `x = 20` and the goal mouth
//! `y ∈ [−7.01, 7.01]`. A striker starts at `(0, y₀)` with the ball just inside kicking range in
//! front of it, facing the goal centre; a scripted goalkeeper guards the goal and ends the
//! episode when it comes within 2.0 of the ball. The striker has three parameterized
//! macro-actions. Each macro-action is run as a loop of simulator ticks (`_update`) until it
//! settles, so one [`Env::step`] may take from one to a few hundred ticks
//! ([`Soccer::last_ticks`] tells how many).
//!
//! One tick (`GoalEnv._update`) is: (1) the player's action, (2) the goalie's move, (3) for
//! player, goalie and ball in that order `pos += vel; vel *= decay`, (4) one pass of collision
//! resolution over the pairs (player, goalie), (player, ball), (goalie, ball), (5) the terminal
//! check.
//!
//! # Action Space
//!
//! | label | name | parameters (clipped to these bounds) |
//! |---|---|---|
//! | 0 | `kick-to` | `x ∈ [0, 40]`, `y ∈ [−15, 15]` |
//! | 1 | `shoot-goal-left` | `y ∈ [−7.01, 0]` (gym-goal: `[−7.01, 7.01]`) |
//! | 2 | `shoot-goal-right` | `y ∈ [0, 7.01]` (gym-goal: `[−7.01, 7.01]`) |
//!
//! * **kick-to** kicks the ball towards a target if it is within 1.6 of the player, else
//!   chases it (turn towards it, or dash). The macro-step ends once the ball is kickable and
//!   moving at most 0.1 per tick, or when the episode ends. ⚠ In the reference the target is
//!   the point `(x, x)`: `_perform_action` passes only `parameters[0]` and numpy broadcasts it,
//!   so `y` has no effect. [`KickTo::UpstreamX`] reproduces this; [`KickTo::Corrected`] kicks to
//!   `(x, y)`.
//! * **shoot-goal** kicks towards `(20.4, y)` and runs until the episode ends (goal, catch or
//!   ball out), the player chasing and re-kicking the ball as needed. A shoot is therefore
//!   always the last action of an episode.
//!
//! Parameters are clipped with [`ActionSpace::clip`] (NaN goes to the lower bound, where numpy's
//! `clip` keeps the NaN). A label other than 0, 1, 2 is a programmer error; such a step is a
//! no-op that returns the current observation, reward 0, not terminated, and does not count
//! towards the 100-action cap (gym-goal raises a `KeyError`).
//!
//! # Observation Space
//!
//! 17 continuous values (`GoalObservationWrapper`), raw and unscaled:
//!
//! | index | value | bounds |
//! |---|---|---|
//! | 0, 1 | player position | `[0, 20] × [−15, 15]` |
//! | 2, 3 | player velocity | `[−1, 1]²` |
//! | 4 | player orientation | `[−π, π]` |
//! | 5–9 | goalie position, velocity, orientation | as the player |
//! | 10, 11 | ball position | `[0, 20] × [−15, 15]` |
//! | 12, 13 | ball velocity | `[−3, 3]²` |
//! | 14, 15 | `(ball − goalie)/‖ball − goalie‖` | `[−1, 1]²` |
//! | 16 | the goalie's projection onto the goal line | `[−7.01, 14.02]` |
//!
//! The projection is the `y` where the line from the ball through the goalie meets `x = 20`,
//! clipped to the asymmetric `[−7.01, 14.02]` copied from MP-DQN; when goalie and ball share
//! `x` it is `−7.01` if the goalie is below the ball, else `7.01`.
//!
//! Every observation lies inside the declared bounds:
//! * [`SoccerVariant::Pearl`] clips the 14 simulator values to their bounds **and writes them
//!   back** into the simulation after every macro-step and on reset (PEARL's `get_state`).
//!   Mostly this clips the orientation, which `turn` never normalises, to `[−π, π]`.
//! * [`SoccerVariant::GymGoal`] leaves the simulation unclipped, as upstream gym-goal does; only
//!   the reported observation is clipped (upstream reports the raw values, which can leave the
//!   declared box, e.g. an orientation past ±π).
//! * If ball and goalie coincide exactly, values 14, 15 are `(0, 0)` (the reference divides
//!   by zero and reports NaN). A NaN projection (possible only when `g_x − b_x` is subnormal)
//!   is reported as `−7.01`.
//!
//! # Rewards
//!
//! * The ball enters the net (`x ∈ [20, 22.44]`, `y ∈ [−7.01, 7.01]`, inclusive): **+200**
//!   (gym-goal: +50), `info.success`, terminated.
//! * The goalie catches the ball (distance < 2.0, probability 1), or the ball leaves
//!   `[0, 20] × [−15, 15]`: `−goal_distance`, terminated.
//! * The 100th macro-step: `−goal_distance`, terminated, without simulating.
//! * Otherwise 0.
//!
//! `goal_distance` (`Ball.goal_distance`) is the distance from the ball to the goal mouth in
//! front of the goal line; behind it (`x ≥ 20`) it is `y − 7.01` above the mouth, 0 inside it,
//! and ⚠ `7.01 − y` below it: the correct value would be `−7.01 − y`. The bug is reproduced.
//! A failed episode thus returns between about −25 and 0.
//!
//! # Starting State
//!
//! [`Env::reset`] draws the player's `y` from `U(−15, 15)` (one `rng.uniform` call) and puts the
//! player at `(0, y)`, facing `(20, 0)`. The ball is at player + `(1.6 − 1e−12)·(cos θ, sin θ)`:
//! just inside kicking range, so that the first kick-to is a kick. The goalie stands at
//! `_keeper_target(ball)`: `x = 14.5` on the line from the ball to `(20, 0)`, `y` clipped to
//! `±9.16`, facing the ball. Velocities are 0. [`Env::reset_from`] takes `[y]` instead of
//! drawing it.
//!
//! # Episode End
//!
//! * Terminated: goal, catch, ball out of the field, or the 100-action cap (`time == 100`, so at
//!   most 99 simulated actions). The reference treats the cap as `done`, and so does this port
//!   (`terminated`, not `truncated`: the cap pays `−goal_distance`).
//! * Never truncated by the environment; a host `TimeLimit` may truncate.
//!
//! # Arguments
//!
//! [`SoccerConfig`]: the variant (PEARL or upstream gym-goal), the kick-to target rule, whether
//! the simulator noise is on, and the action cap.
//!
//! # Randomness
//!
//! Every `np_random` call of the reference is one call on the lent [`Pcg32`], in the same order
//! (the bit streams differ from numpy's, so noisy runs are statistically, not bitwise, the
//! reference's). Per tick: each `Entity.accelerate` draws `uniform(−RAND, RAND)` for the angle,
//! then `uniform(−RAND·‖v‖, RAND·‖v‖)` for x and for y; the player accelerates (its own dash,
//! or the ball's kick) at most once, then the goalie once; then, unless the ball is in the
//! net, `Goalie.can_catch` draws one `random()`. With `noise: false` every `RAND` is 0 and the
//! draws still happen, so the stream's position is the same as with noise.
//!
//! # Version History
//!
//! * `Soccer-v0`: PEARL's gym-goal (goal reward 200, split shoot ranges, state clipping written
//!   back), with upstream's kick-to bug unless [`KickTo::Corrected`] is chosen.
//! * `SoccerGymGoal-v0`: upstream `cycraig/gym-goal` `Goal-v0` (reward 50, both shoot ranges
//!   `±7.01`, no state clipping) seen through MP-DQN's 17-value observation.
//!
//! Departures from gym-goal common to both: the observation is the 17-value wrapper state
//! (not `(state, steps)`), reported clipped as above; NaN parameters are clipped to the lower
//! bound; an unknown label is a no-op; a macro-step is cut after [`MAX_TICKS`] ticks (the
//! reference would loop forever; never reached in practice); the random draws come from
//! [`Pcg32`] instead of numpy.

use pearl_core::env::{Env, Info, StartError, Step};
use pearl_core::math;
use pearl_core::rng::Pcg32;
use pearl_core::space::{
    Action, ActionSpace, ActionSpec, MAX_STATE_VARS, Obs, Param, StateSpace, Var,
};

/// π, as `np.pi`.
const PI: f64 = core::f64::consts::PI;

// ---- config.py ---------------------------------------------------------------------------

/// `MINPOWER`.
const MIN_POWER: f64 = -100.0;
/// `MAXPOWER`.
const MAX_POWER: f64 = 100.0;
/// `KICKABLE = PLAYER_CONFIG['SIZE'] + 0.7`, computed as the reference does.
pub const KICKABLE: f64 = 0.9 + 0.7;
/// `CATCHABLE`: the goalie catches the ball closer than this.
pub const CATCHABLE: f64 = 2.0;
/// `CATCH_PROBABILITY`.
const CATCH_PROBABILITY: f64 = 1.0;
/// `INERTIA_MOMENT`.
const INERTIA_MOMENT: f64 = 5.0;
/// `PITCH_LENGTH` (the simulated field is its half).
const PITCH_LENGTH: f64 = 40.0;
/// `PITCH_WIDTH`.
const PITCH_WIDTH: f64 = 30.0;
/// `GOAL_AREA_LENGTH`.
const GOAL_AREA_LENGTH: f64 = 5.5;
/// `GOAL_AREA_WIDTH`.
const GOAL_AREA_WIDTH: f64 = 18.32;
/// `GOAL_WIDTH`.
const GOAL_WIDTH: f64 = 14.02;
/// `GOAL_DEPTH`.
const GOAL_DEPTH: f64 = 2.44;
/// `MACHINE_EPSILON` of `reset`: the ball starts this much inside kicking range.
const MACHINE_EPSILON: f64 = 1e-12;

/// The most simulator ticks one macro-step may take before it is cut (a safeguard the reference
/// lacks; its runs take at most a few hundred). A cut step returns reward 0, not terminated.
pub const MAX_TICKS: u32 = 10_000;

/// The default action cap, gym-goal's `max_time`.
pub const DEFAULT_HORIZON: u32 = 100;

/// Number of simulator state values (`GoalEnv.get_state`).
pub const STATE_DIM: usize = 14;
/// Number of observation values (`GoalObservationWrapper`).
pub const OBS_DIM: usize = 17;

/// `LOW_VECTOR = −SHIFT_VECTOR` of `config.py`.
const LOW: [f64; STATE_DIM] = [
    0.0,
    -PITCH_WIDTH / 2.0,
    -1.0,
    -1.0,
    -PI,
    0.0,
    -PITCH_WIDTH / 2.0,
    -1.0,
    -1.0,
    -PI,
    0.0,
    -PITCH_WIDTH / 2.0,
    -3.0,
    -3.0,
];
/// `HIGH_VECTOR = SCALE_VECTOR − SHIFT_VECTOR` of `config.py` (`2π − π` is exactly π).
const HIGH: [f64; STATE_DIM] = [
    PITCH_LENGTH / 2.0,
    PITCH_WIDTH / 2.0,
    1.0,
    1.0,
    PI,
    PITCH_LENGTH / 2.0,
    PITCH_WIDTH / 2.0,
    1.0,
    1.0,
    PI,
    PITCH_LENGTH / 2.0,
    PITCH_WIDTH / 2.0,
    3.0,
    3.0,
];

/// The physical constants of one kind of entity (`PLAYER_CONFIG`, `BALL_CONFIG`).
#[derive(Clone, Copy, Debug, PartialEq)]
struct Kind {
    power_rate: f64,
    size: f64,
    rand: f64,
    accel_max: f64,
    speed_max: f64,
    decay: f64,
}

/// `PLAYER_CONFIG` (also the goalie's).
const PLAYER: Kind = Kind {
    power_rate: 0.006,
    size: 0.9,
    rand: 0.1,
    accel_max: 1.0,
    speed_max: 1.0,
    decay: 0.4,
};
/// `BALL_CONFIG`.
const BALL: Kind = Kind {
    power_rate: 0.027,
    size: 0.4,
    rand: 0.05,
    accel_max: 2.7,
    speed_max: 2.7,
    decay: 0.94,
};

// ---- configuration -----------------------------------------------------------------------

/// Which reference the environment follows.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "kebab-case"))]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
pub enum SoccerVariant {
    /// PEARL's vendored gym-goal: goal reward 200, shoot-left `y ∈ [−7.01, 0]`, shoot-right
    /// `y ∈ [0, 7.01]`, the 14 state values clipped and written back after every macro-step and
    /// on reset.
    #[default]
    Pearl,
    /// Upstream `cycraig/gym-goal`: goal reward 50, both shoot ranges `[−7.01, 7.01]`, no state
    /// clipping (upstream's `get_state` only reads the entities).
    GymGoal,
}

impl SoccerVariant {
    /// The reward of a goal: 200 in PEARL's copy, 50 upstream.
    pub const fn goal_reward(self) -> f64 {
        match self {
            SoccerVariant::Pearl => 200.0,
            SoccerVariant::GymGoal => 50.0,
        }
    }
}

/// Where kick-to aims.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "kebab-case"))]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
pub enum KickTo {
    /// The reference's bug: the target is `(x, x)` (numpy broadcasts the scalar `x`), `y` is
    /// ignored.
    #[default]
    UpstreamX,
    /// The intended target `(x, y)`.
    Corrected,
}

/// How a [`Soccer`] environment is built.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct SoccerConfig {
    /// PEARL's or upstream gym-goal's rules.
    pub variant: SoccerVariant,
    /// The kick-to target rule.
    pub kick_to: KickTo,
    /// Simulator noise; `false` sets `RAND = 0` for all entities (the draws still happen).
    pub noise: bool,
    /// The action cap: the macro-step that brings the clock to `horizon` returns
    /// `−goal_distance`, terminated, without simulating (gym-goal's `max_time`, 100). 0 never
    /// fires, as in the reference's `time == max_time` test.
    pub horizon: u32,
}

impl SoccerConfig {
    /// PEARL's environment as the paper ran it (`Soccer-v0`): noise on, upstream kick-to.
    pub const fn pearl() -> Self {
        SoccerConfig {
            variant: SoccerVariant::Pearl,
            kick_to: KickTo::UpstreamX,
            noise: true,
            horizon: DEFAULT_HORIZON,
        }
    }
    /// Upstream gym-goal's `Goal-v0` (`SoccerGymGoal-v0`): noise on, upstream kick-to.
    pub const fn gym_goal() -> Self {
        SoccerConfig {
            variant: SoccerVariant::GymGoal,
            ..Self::pearl()
        }
    }
}

impl Default for SoccerConfig {
    fn default() -> Self {
        Self::pearl()
    }
}

/// The name of an action label (`ACTION_LOOKUP`, with the two shoot directions told apart;
/// the PEARL wrapper's `['run', 'hop', 'leap']` mean nothing), `"unknown"` outside `0..3`.
pub fn action_name(label: u8) -> &'static str {
    match label {
        0 => "kick-to",
        1 => "shoot-goal-left",
        2 => "shoot-goal-right",
        _ => "unknown",
    }
}

// ---- util.py -----------------------------------------------------------------------------

/// `util.bound`: `lower` below, `upper` above, else the value (NaN stays NaN).
#[inline]
fn bound(value: f64, lower: f64, upper: f64) -> f64 {
    if value < lower {
        lower
    } else if value > upper {
        upper
    } else {
        value
    }
}

/// `util.bound_vector`.
#[inline]
fn bound_vector(v: [f64; 2], maximum: f64) -> [f64; 2] {
    [
        bound(v[0], -maximum, maximum),
        bound(v[1], -maximum, maximum),
    ]
}

/// `util.norm_angle`: into `[−π, π]` by whole turns. A non-finite angle is returned unchanged
/// (the reference would loop forever on an infinity).
#[inline]
fn norm_angle(mut angle: f64) -> f64 {
    if !angle.is_finite() {
        return angle;
    }
    while angle > PI {
        angle -= 2.0 * PI;
    }
    while angle < -PI {
        angle += 2.0 * PI;
    }
    angle
}

/// `util.angle_difference`.
#[inline]
fn angle_difference(a1: f64, a2: f64) -> f64 {
    norm_angle(a1 - a2)
}

/// `util.angle_close`: within π/8.
#[inline]
fn angle_close(a1: f64, a2: f64) -> bool {
    math::abs(angle_difference(a1, a2)) < PI / 8.0
}

/// `util.angle_between`: the angle of `p2 − p1`.
#[inline]
fn angle_between(p1: [f64; 2], p2: [f64; 2]) -> f64 {
    math::atan2(p2[1] - p1[1], p2[0] - p1[0])
}

/// `util.angle_position`: the unit vector at `theta`.
#[inline]
fn angle_position(theta: f64) -> [f64; 2] {
    [math::cos(theta), math::sin(theta)]
}

/// `goal_env.norm`: `sqrt(x² + y²)` (not `hypot`, to round as the reference does).
#[inline]
fn norm(v: [f64; 2]) -> f64 {
    math::sqrt(v[0] * v[0] + v[1] * v[1])
}

#[inline]
fn sub(a: [f64; 2], b: [f64; 2]) -> [f64; 2] {
    [a[0] - b[0], a[1] - b[1]]
}

// ---- entities ----------------------------------------------------------------------------

/// A moving body (`goal_env.Entity`, with `Player`'s orientation; the ball ignores it).
#[derive(Clone, Copy, Debug, PartialEq)]
struct Body {
    kind: Kind,
    pos: [f64; 2],
    vel: [f64; 2],
    orientation: f64,
}

impl Body {
    fn new(kind: Kind, pos: [f64; 2], orientation: f64) -> Self {
        Body {
            kind,
            pos,
            vel: [0.0, 0.0],
            orientation,
        }
    }

    /// `Entity.update`.
    fn update(&mut self) {
        self.pos[0] += self.vel[0];
        self.pos[1] += self.vel[1];
        self.vel[0] *= self.kind.decay;
        self.vel[1] *= self.kind.decay;
    }

    /// `Entity.accelerate`: multiplicative angle noise, additive per-component noise scaled by
    /// the speed, both accelerations and velocity clipped per component. Three draws.
    fn accelerate(&mut self, power: f64, theta: f64, rng: &mut Pcg32) {
        let rand = self.kind.rand;
        let rrand = rng.uniform(-rand, rand);
        let theta = (1.0 + rrand) * theta;
        let rmax = rand * norm(self.vel);
        let noise = [rng.uniform(-rmax, rmax), rng.uniform(-rmax, rmax)];
        let rate = power * self.kind.power_rate;
        let dir = angle_position(theta);
        let accel = bound_vector(
            [rate * dir[0] + noise[0], rate * dir[1] + noise[1]],
            self.kind.accel_max,
        );
        self.vel[0] += accel[0];
        self.vel[1] += accel[1];
        self.vel = bound_vector(self.vel, self.kind.speed_max);
    }

    /// `Entity.distance`.
    fn distance(&self, other: &Body) -> f64 {
        norm(sub(self.pos, other.pos))
    }

    /// `Entity.colliding`.
    fn colliding(&self, other: &Body) -> bool {
        self.distance(other) < self.kind.size + other.kind.size
    }

    /// `Entity.decollide`: each is pushed half the overlap away from the other, and both
    /// velocities are negated.
    fn decollide(&mut self, other: &mut Body) {
        let overlap = (self.kind.size + other.kind.size - self.distance(other)) / 2.0;
        let theta1 = angle_between(self.pos, other.pos);
        let theta2 = angle_between(other.pos, self.pos);
        let d2 = angle_position(theta2);
        let d1 = angle_position(theta1);
        self.pos[0] += overlap * d2[0];
        self.pos[1] += overlap * d2[1];
        other.pos[0] += overlap * d1[0];
        other.pos[1] += overlap * d1[1];
        self.vel = [-self.vel[0], -self.vel[1]];
        other.vel = [-other.vel[0], -other.vel[1]];
    }

    /// `Entity.in_area` (inclusive).
    fn in_area(&self, left: f64, right: f64, bot: f64, top: f64) -> bool {
        let [x, y] = self.pos;
        left <= x && x <= right && bot <= y && y <= top
    }

    // ---- Player ----

    /// `Player.can_kick`.
    fn can_kick(&self, ball: &Body) -> bool {
        self.distance(ball) <= KICKABLE
    }

    /// `Player.kick_power`: 1 less a quarter for the ball straight behind and a quarter for
    /// the ball at the kick range.
    fn kick_power(&self, ball: &Body) -> f64 {
        let angle = angle_between(self.pos, ball.pos);
        let dir_diff = math::abs(angle_difference(angle, self.orientation));
        let dist = self.distance(ball);
        1.0 - 0.25 * dir_diff / PI - 0.25 * dist / KICKABLE
    }

    /// `Player.turn`: the normalised turn, damped by the speed; the orientation itself is not
    /// normalised.
    fn turn(&mut self, angle: f64) {
        let moment = norm_angle(angle);
        let speed = norm(self.vel);
        let angle = moment / (1.0 + INERTIA_MOMENT * speed);
        self.orientation += angle;
    }

    /// `Player.dash`.
    fn dash(&mut self, power: f64, rng: &mut Pcg32) {
        let power = bound(power, MIN_POWER, MAX_POWER);
        let orientation = self.orientation;
        self.accelerate(power, orientation, rng);
    }

    /// `Player.to_ball` (renamed: clippy reads `to_` as a conversion): turn towards the ball unless within π/8 of it, else dash (10) unless
    /// already in kicking range.
    fn chase_ball(&mut self, ball: &Body, rng: &mut Pcg32) {
        let theta = angle_between(self.pos, ball.pos);
        if !angle_close(self.orientation, theta) {
            // face_ball -> face_angle
            self.turn(theta - self.orientation);
        } else if !self.can_kick(ball) {
            self.dash(10.0, rng);
        }
    }

    /// `Player.kick_to`, through `kick_towards` and `kick_ball`: the kick that brings the
    /// ball to rest at `target` (ball travel is `v/(1 − decay)`), measured from the player.
    fn kick_to(&mut self, ball: &mut Body, target: [f64; 2], rng: &mut Pcg32) {
        if !self.can_kick(ball) {
            self.chase_ball(ball, rng);
            return;
        }
        let k = 1.0 - ball.kind.decay;
        let accel = [
            k * (target[0] - self.pos[0]) - ball.vel[0],
            k * (target[1] - self.pos[1]) - ball.vel[1],
        ];
        let power = norm(accel) / (self.kick_power(ball) * ball.kind.power_rate);
        let theta = math::atan2(accel[1], accel[0]);
        // kick_towards(ball, power, theta) -> kick_ball(ball, power, theta - orientation)
        let direction = theta - self.orientation;
        if self.can_kick(ball) {
            let power = bound(power, MIN_POWER, MAX_POWER) * self.kick_power(ball);
            ball.accelerate(power, self.orientation + direction, rng);
        }
    }

    /// `Player.shoot_goal`: kick-to `(20 + ball size, y)`.
    fn shoot_goal(&mut self, ball: &mut Body, y: f64, rng: &mut Pcg32) {
        let y = bound(y, -GOAL_WIDTH / 2.0, GOAL_WIDTH / 2.0);
        let target = [PITCH_LENGTH / 2.0 + ball.kind.size, y];
        self.kick_to(ball, target, rng);
    }

    // ---- Goalie ----

    /// `Goalie.move`: intercept the ball's path at power 20 when it heads for the goal mouth
    /// (±2 catch range), else walk at power 8 towards where the ball will stop; face the target.
    fn goalie_move(&mut self, ball: &Body, rng: &mut Pcg32) {
        let k = 1.0 - ball.kind.decay;
        let ball_end = [ball.pos[0] + ball.vel[0] / k, ball.pos[1] + ball.vel[1] / k];
        let diff = sub(ball_end, ball.pos);
        let grad = if diff[0] != 0.0 {
            diff[1] / diff[0]
        } else {
            0.0
        };
        let yint = ball.pos[1] - grad * ball.pos[0];
        let goal_y = grad * PITCH_LENGTH / 2.0 + yint;
        let half = GOAL_WIDTH / 2.0;
        if ball_end[0] > PITCH_LENGTH / 2.0
            && -half - CATCHABLE <= goal_y
            && goal_y <= half + CATCHABLE
            && grad != 0.0
        {
            let grad2 = -1.0 / grad;
            let yint2 = self.pos[1] - grad2 * self.pos[0];
            let ballx = (yint2 - yint) / (grad - grad2);
            let bally = grad * ballx + yint;
            let target = [ballx, bally];
            self.move_towards(20.0, target, rng);
            self.orientation = angle_between(self.pos, target);
        } else {
            self.orientation = angle_between(self.pos, ball_end);
            self.move_towards(8.0, ball_end, rng);
        }
    }

    /// `Goalie.move_towards`.
    fn move_towards(&mut self, power: f64, target: [f64; 2], rng: &mut Pcg32) {
        let theta = angle_between(self.pos, target);
        self.accelerate(power, theta, rng);
    }

    // ---- Ball ----

    /// `Ball.goal_distance`, with the upstream `7.01 − y` below the mouth behind the line.
    fn goal_distance(&self) -> f64 {
        let [x, y] = self.pos;
        let half = GOAL_WIDTH / 2.0;
        if x < PITCH_LENGTH / 2.0 {
            if y < -half {
                norm(sub(self.pos, [PITCH_LENGTH / 2.0, -half]))
            } else if y > half {
                norm(sub(self.pos, [PITCH_LENGTH / 2.0, half]))
            } else {
                PITCH_LENGTH / 2.0 - x
            }
        } else if y < -half {
            // Upstream bug, kept: the correct distance is -half - y.
            half - y
        } else if y > half {
            y - half
        } else {
            0.0
        }
    }

    /// `Ball.in_field`.
    fn in_field(&self) -> bool {
        self.in_area(
            0.0,
            PITCH_LENGTH / 2.0,
            -PITCH_WIDTH / 2.0,
            PITCH_WIDTH / 2.0,
        )
    }

    /// `Ball.in_net`.
    fn in_net(&self) -> bool {
        self.in_area(
            PITCH_LENGTH / 2.0,
            PITCH_LENGTH / 2.0 + GOAL_DEPTH,
            -GOAL_WIDTH / 2.0,
            GOAL_WIDTH / 2.0,
        )
    }
}

/// `GoalEnv._keeper_target`: where the keeper stands for a ball at `ball`.
fn keeper_target(ball: [f64; 2]) -> [f64; 2] {
    // _keeper_line
    let grad = -ball[1] / (PITCH_LENGTH / 2.0 - ball[0]);
    let yint = ball[1] - grad * ball[0];
    let half = GOAL_AREA_WIDTH / 2.0;
    let xval = if ball[0] < PITCH_LENGTH / 2.0 - GOAL_AREA_LENGTH {
        ball[0]
    } else if ball[1] < -half {
        (-half - yint) / grad
    } else {
        (half - yint) / grad
    };
    let xval = bound(
        xval,
        PITCH_LENGTH / 2.0 - GOAL_AREA_LENGTH,
        PITCH_LENGTH / 2.0,
    );
    let yval = bound(grad * xval + yint, -half, half);
    [xval, yval]
}

/// Which macro-action a step runs (`ACTION_LOOKUP`).
#[derive(Clone, Copy, Debug, PartialEq)]
enum Macro {
    KickTo([f64; 2]),
    Shoot(f64),
}

/// What one tick ended with (`_terminal_check`).
#[derive(Clone, Copy, Debug, PartialEq)]
struct TickEnd {
    reward: f64,
    done: bool,
    success: bool,
}

// ---- the environment ---------------------------------------------------------------------

/// Robot Soccer Goal; see the [module documentation](self).
#[derive(Clone, Debug, PartialEq)]
pub struct Soccer {
    config: SoccerConfig,
    obs_space: StateSpace,
    act_space: ActionSpace,
    player: Body,
    goalie: Body,
    ball: Body,
    time: u32,
    last_ticks: u32,
}

impl Soccer {
    /// A Soccer environment with the given configuration, already reset to the player at
    /// `(0, 0)` (call [`Env::reset`] or [`Env::reset_from`] to start an episode).
    pub fn new(config: SoccerConfig) -> Self {
        let mut env = Soccer {
            config,
            obs_space: observation_space(),
            act_space: action_space(config.variant),
            player: Body::new(PLAYER, [0.0, 0.0], 0.0),
            goalie: Body::new(PLAYER, [0.0, 0.0], 0.0),
            ball: Body::new(BALL, [0.0, 0.0], 0.0),
            time: 0,
            last_ticks: 0,
        };
        env.start(0.0);
        env
    }

    /// The configuration.
    pub fn config(&self) -> &SoccerConfig {
        &self.config
    }

    /// How many simulator ticks the last [`Env::step`] ran (0 for the capped 100th action, for
    /// an unknown label, and after a reset).
    pub fn last_ticks(&self) -> u32 {
        self.last_ticks
    }

    /// Macro-steps taken in this episode (gym-goal's `time`).
    pub fn time(&self) -> u32 {
        self.time
    }

    /// The 14 simulator values as they stand (player pos, vel, orientation; goalie the same;
    /// ball pos, vel), not clipped: in the [`SoccerVariant::GymGoal`] variant they can leave the
    /// observation bounds.
    pub fn raw_state(&self) -> [f64; STATE_DIM] {
        let (p, g, b) = (&self.player, &self.goalie, &self.ball);
        [
            p.pos[0],
            p.pos[1],
            p.vel[0],
            p.vel[1],
            p.orientation,
            g.pos[0],
            g.pos[1],
            g.vel[0],
            g.vel[1],
            g.orientation,
            b.pos[0],
            b.pos[1],
            b.vel[0],
            b.vel[1],
        ]
    }

    /// The current observation (17 values, inside [`Env::observation_space`]).
    pub fn observation(&self) -> Obs {
        let s = self.raw_state();
        let mut out = [0.0; OBS_DIM];
        out[..STATE_DIM].copy_from_slice(&s);
        // GoalObservationWrapper.ball_features
        let d = [s[10] - s[5], s[11] - s[6]];
        let n = math::sqrt(d[0] * d[0] + d[1] * d[1]);
        if n > 0.0 {
            out[14] = d[0] / n;
            out[15] = d[1] / n;
        }
        out[16] = keeper_projection(&s);
        for (i, v) in out.iter_mut().enumerate() {
            let (lo, hi) = obs_bounds(i);
            *v = math::clamp(*v, lo, hi);
        }
        let mut obs = Obs::new();
        for v in out {
            // Cannot fail: OBS_DIM <= MAX_STATE_VARS.
            let _ = obs.push(v);
        }
        obs
    }

    /// [`Env::step`] that also calls `on_tick` with the raw simulator state (see
    /// [`Soccer::raw_state`]) after every tick, before the end-of-step clipping (for rendering
    /// and for comparing with the reference tick by tick).
    pub fn step_with<F: FnMut(&[f64; STATE_DIM])>(
        &mut self,
        action: &Action,
        rng: &mut Pcg32,
        mut on_tick: F,
    ) -> Step {
        self.last_ticks = 0;
        let Ok(a) = self.act_space.clip(action) else {
            return Step {
                obs: self.observation(),
                reward: 0.0,
                terminated: false,
                truncated: false,
                info: Info::default(),
            };
        };
        let m = match a.label {
            0 => Macro::KickTo(match self.config.kick_to {
                KickTo::UpstreamX => [a.params[0], a.params[0]],
                KickTo::Corrected => [a.params[0], a.params[1]],
            }),
            _ => Macro::Shoot(a.params[0]),
        };
        // GoalEnv.step
        self.time = self.time.wrapping_add(1);
        if self.time == self.config.horizon {
            let reward = -self.ball.goal_distance();
            self.write_back();
            return Step {
                obs: self.observation(),
                reward,
                terminated: true,
                truncated: false,
                info: Info::default(),
            };
        }
        let mut end = TickEnd {
            reward: 0.0,
            done: false,
            success: false,
        };
        while self.last_ticks < MAX_TICKS {
            self.last_ticks += 1;
            end = self.tick(m, rng);
            on_tick(&self.raw_state());
            if end.done {
                break;
            }
            let mut run = !self.player.can_kick(&self.ball);
            match m {
                Macro::KickTo(_) => run = norm(self.ball.vel) > 0.1 || run,
                Macro::Shoot(_) => run = true,
            }
            if !run {
                break;
            }
        }
        self.write_back();
        Step {
            obs: self.observation(),
            reward: end.reward,
            terminated: end.done,
            truncated: false,
            info: Info {
                success: end.success,
            },
        }
    }

    /// `GoalEnv._update`: one simulator tick.
    fn tick(&mut self, m: Macro, rng: &mut Pcg32) -> TickEnd {
        // 1. the player's action (_perform_action)
        match m {
            Macro::KickTo(target) => self.player.kick_to(&mut self.ball, target, rng),
            Macro::Shoot(y) => self.player.shoot_goal(&mut self.ball, y, rng),
        }
        // 2. the goalie
        self.goalie.goalie_move(&self.ball, rng);
        // 3. motion, in entity order
        self.player.update();
        self.goalie.update();
        self.ball.update();
        // 4. one pass of collisions (_resolve_collisions)
        if self.player.colliding(&self.goalie) {
            self.player.decollide(&mut self.goalie);
        }
        if self.player.colliding(&self.ball) {
            self.player.decollide(&mut self.ball);
        }
        if self.goalie.colliding(&self.ball) {
            self.goalie.decollide(&mut self.ball);
        }
        // 5. _terminal_check
        if self.ball.in_net() {
            return TickEnd {
                reward: self.goal_reward(),
                done: true,
                success: true,
            };
        }
        // Goalie.can_catch: one random() draw whether or not the ball is in range.
        let in_range = self.goalie.distance(&self.ball) < CATCHABLE;
        let caught = rng.next_f64() <= CATCH_PROBABILITY && in_range;
        if caught || !self.ball.in_field() {
            TickEnd {
                reward: -self.ball.goal_distance(),
                done: true,
                success: false,
            }
        } else {
            TickEnd {
                reward: 0.0,
                done: false,
                success: false,
            }
        }
    }

    fn goal_reward(&self) -> f64 {
        self.config.variant.goal_reward()
    }

    /// PEARL's `get_state`: the 14 values clipped to `[LOW, HIGH]` and loaded back into the
    /// entities (`_load_from_state`). Upstream gym-goal does neither.
    fn write_back(&mut self) {
        if self.config.variant != SoccerVariant::Pearl {
            return;
        }
        // np.minimum(np.maximum(s, LOW), HIGH): NaN stays NaN, as `bound` does.
        let s = self.raw_state();
        let mut c = [0.0; STATE_DIM];
        for (i, (out, v)) in c.iter_mut().zip(s).enumerate() {
            *out = bound(v, LOW[i], HIGH[i]);
        }
        let [px, py, pvx, pvy, po, gx, gy, gvx, gvy, go, bx, by, bvx, bvy] = c;
        self.player.pos = [px, py];
        self.player.vel = [pvx, pvy];
        self.player.orientation = po;
        self.goalie.pos = [gx, gy];
        self.goalie.vel = [gvx, gvy];
        self.goalie.orientation = go;
        self.ball.pos = [bx, by];
        self.ball.vel = [bvx, bvy];
    }

    /// `GoalEnv.reset` from the player's `y`.
    fn start(&mut self, y: f64) {
        let player_pos = [0.0, y];
        let angle = angle_between(player_pos, [PITCH_LENGTH / 2.0, 0.0]);
        self.player = Body::new(PLAYER, player_pos, angle);
        let dir = angle_position(angle);
        let reach = KICKABLE - MACHINE_EPSILON;
        let ball_pos = [
            player_pos[0] + reach * dir[0],
            player_pos[1] + reach * dir[1],
        ];
        self.ball = Body::new(BALL, ball_pos, 0.0);
        let goalie_pos = keeper_target(ball_pos);
        self.goalie = Body::new(PLAYER, goalie_pos, angle_between(goalie_pos, ball_pos));
        if !self.config.noise {
            self.player.kind.rand = 0.0;
            self.goalie.kind.rand = 0.0;
            self.ball.kind.rand = 0.0;
        }
        self.time = 0;
        self.last_ticks = 0;
        self.write_back();
    }
}

/// `GoalObservationWrapper.keeper_projection`.
fn keeper_projection(s: &[f64; STATE_DIM]) -> f64 {
    let half = GOAL_WIDTH / 2.0;
    if s[5] == s[10] {
        return if s[6] < s[11] { -half } else { half };
    }
    let grad = (s[6] - s[11]) / (s[5] - s[10]);
    let y_int = s[11] - grad * s[10];
    let pos = grad * PITCH_LENGTH / 2.0 + y_int;
    math::clamp(pos, -half, GOAL_WIDTH)
}

/// The bounds of observation value `i`.
fn obs_bounds(i: usize) -> (f64, f64) {
    match i {
        0..STATE_DIM => (LOW[i], HIGH[i]),
        14 | 15 => (-1.0, 1.0),
        _ => (-GOAL_WIDTH / 2.0, GOAL_WIDTH),
    }
}

fn observation_space() -> StateSpace {
    let vars: [Var; OBS_DIM] = core::array::from_fn(|i| {
        let (lo, hi) = obs_bounds(i);
        Var::continuous(lo, hi)
    });
    const { assert!(OBS_DIM <= MAX_STATE_VARS) };
    // Cannot fail: 17 variables with finite ordered bounds.
    StateSpace::new(&vars).unwrap_or_else(|_| unreachable_space())
}

fn action_space(variant: SoccerVariant) -> ActionSpace {
    let half = GOAL_WIDTH / 2.0;
    let (left, right) = match variant {
        SoccerVariant::Pearl => (Param::real(-half, 0.0), Param::real(0.0, half)),
        SoccerVariant::GymGoal => (Param::real(-half, half), Param::real(-half, half)),
    };
    let kick = [
        Param::real(0.0, PITCH_LENGTH),
        Param::real(-PITCH_WIDTH / 2.0, PITCH_WIDTH / 2.0),
    ];
    let specs = [
        ActionSpec::new(&kick).unwrap_or_default(),
        ActionSpec::new(&[left]).unwrap_or_default(),
        ActionSpec::new(&[right]).unwrap_or_default(),
    ];
    // Cannot fail: 3 labels with at most 2 finite ordered parameters each.
    ActionSpace::new(&specs).unwrap_or_else(|_| unreachable_actions())
}

#[cold]
fn unreachable_space() -> StateSpace {
    // Only reachable if the constant bounds above were invalid; an empty space then fails
    // every `contains` check loudly in the tests.
    StateSpace::new(&[]).unwrap_or_else(|_| unreachable_space())
}

#[cold]
fn unreachable_actions() -> ActionSpace {
    ActionSpace::new(&[]).unwrap_or_else(|_| unreachable_actions())
}

impl Env for Soccer {
    fn id(&self) -> &'static str {
        match self.config.variant {
            SoccerVariant::Pearl => "Soccer-v0",
            SoccerVariant::GymGoal => "SoccerGymGoal-v0",
        }
    }

    fn observation_space(&self) -> &StateSpace {
        &self.obs_space
    }

    fn action_space(&self) -> &ActionSpace {
        &self.act_space
    }

    /// Draws the player's `y` from `U(−15, 15)` (one draw) and starts the episode there.
    fn reset(&mut self, rng: &mut Pcg32) -> Obs {
        let y = rng.uniform(-PITCH_WIDTH / 2.0, PITCH_WIDTH / 2.0);
        self.start(y);
        self.observation()
    }

    /// Starts from `start = [y]`, the player's `y`, without drawing.
    ///
    /// # Errors
    /// [`StartError::WrongLength`] unless exactly one value is given;
    /// [`StartError::OutOfBounds`]`(0)` if it is not finite or outside `[−15, 15]`.
    fn reset_from(&mut self, start: &[f64], _rng: &mut Pcg32) -> Result<Obs, StartError> {
        let &[y] = start else {
            return Err(StartError::WrongLength {
                expected: 1,
                got: start.len(),
            });
        };
        if !(y.is_finite() && (-PITCH_WIDTH / 2.0..=PITCH_WIDTH / 2.0).contains(&y)) {
            return Err(StartError::OutOfBounds(0));
        }
        self.start(y);
        Ok(self.observation())
    }

    fn step(&mut self, action: &Action, rng: &mut Pcg32) -> Step {
        self.step_with(action, rng, |_| {})
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn norm_angle_and_bound_follow_util() {
        assert_eq!(norm_angle(3.0 * PI), 3.0 * PI - 2.0 * PI);
        assert_eq!(norm_angle(-PI), -PI);
        assert_eq!(norm_angle(PI), PI);
        assert!(norm_angle(f64::INFINITY).is_infinite());
        assert!(bound(f64::NAN, 0.0, 1.0).is_nan());
        assert_eq!(bound(2.0, 0.0, 1.0), 1.0);
    }

    #[test]
    fn goal_distance_keeps_the_upstream_bug() {
        let mut b = Body::new(BALL, [21.0, -8.0], 0.0);
        assert_eq!(b.goal_distance(), 7.01 + 8.0);
        b.pos = [21.0, 8.0];
        assert!((b.goal_distance() - 0.99).abs() < 1e-12);
        b.pos = [19.0, 0.0];
        assert_eq!(b.goal_distance(), 1.0);
        b.pos = [17.0, 11.01];
        assert!((b.goal_distance() - 5.0).abs() < 1e-12);
    }

    #[test]
    fn keeper_target_at_reset() {
        // Ball in front of the goal centre: the keeper stands at (14.5, 0).
        assert_eq!(keeper_target([1.6, 0.0]), [14.5, 0.0]);
        // Deep ball beyond the goal area's side: y is clipped to the area.
        let t = keeper_target([18.0, -14.0]);
        assert!(t[0] >= 14.5 && t[0] <= 20.0 && t[1] >= -9.16);
    }
}
