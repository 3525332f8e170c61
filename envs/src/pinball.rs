//! Konidaris' Pinball with PEARL's parameterized thrusts, `pinball_simple_single` geometry.
//!
//! A port of the reference simulator that PEARL publishes (Bacon's `pinball.py`, as modified in
//! `environments/envs/pinball/pinball.py` of AAIR-lab/PEARL) together with its gym wrapper
//! (`environments/envs/pinball_param_actions.py`). The simulation is `f64` throughout and keeps
//! the reference's order of floating-point operations: over the reference traces in
//! `envs/tests/fixtures/pinball_reference_*.csv` (64 to 600 steps, bounces and corner hits
//! included) the states agree with it to within 1e-14. See [`Pinball`] for the domain itself and [`PinballConfig`] for
//! the geometry and its text format.
//!
//! All geometry (closest points, reflections, the point-in-polygon test of
//! [`Env::reset_from`]) lives in this file; every transcendental function goes through
//! [`pearl_core::math`].

use core::f64::consts::{PI, TAU};

use pearl_core::env::{Env, Info, StartError, Step};
use pearl_core::math;
use pearl_core::rng::Pcg32;
use pearl_core::space::{
    Action, ActionSpace, ActionSpec, Obs, Param, SpaceError, StateSpace, Var, obs_from,
};

/// Most polygons a configuration can hold (`pinball_hard_single` has 19).
pub const MAX_POLYGONS: usize = 24;
/// Most vertices one polygon can have (both Konidaris maps have at most 8).
pub const MAX_VERTICES: usize = 12;

/// Label of `acc_x(p)`, `p ∈ [0, 1]`: impulse `(p, 0)`.
pub const ACC_X: u8 = 0;
/// Label of `acc_y(p)`, `p ∈ [0, 1]`: impulse `(0, p)`.
pub const ACC_Y: u8 = 1;
/// Label of `dec_x(p)`, `p ∈ [−1, 0]`: impulse `(p, 0)`.
pub const DEC_X: u8 = 2;
/// Label of `dec_y(p)`, `p ∈ [−1, 0]`: impulse `(0, p)`.
pub const DEC_Y: u8 = 3;
/// Label of `acc_none`, parameter range `[0, 0]`: no impulse.
pub const ACC_NONE: u8 = 4;

/// Reward of a step that reaches the target (`END_EPISODE`).
pub const GOAL_REWARD: f64 = 10_000.0;
/// Reward of any other `acc_none` step (`STEP_PENALTY`).
pub const STEP_PENALTY: f64 = -1.0;
/// Reward of any other thrust step, whatever its parameter (`THRUST_PENALTY`).
pub const THRUST_PENALTY: f64 = -5.0;
/// Velocity factor applied once after the 20 sub-steps of an action (`BallModel.DRAG`).
pub const DRAG: f64 = 0.995;
/// Sub-steps per action (`PinballModel.take_action`).
pub const SUB_STEPS: usize = 20;
/// Bound of both velocity components, applied after each action (`state_ranges[2]`).
pub const MAX_SPEED: f64 = 2.0;

/// The reference configuration text, `environments/maps/pinball_simple.cfg` of AAIR-lab/PEARL,
/// which is Konidaris' `pinball_simple_single.cfg` unchanged. [`PinballConfig::default`] equals
/// `PinballConfig::from_cfg_str(PINBALL_SIMPLE_SINGLE_CFG)`.
pub const PINBALL_SIMPLE_SINGLE_CFG: &str = "ball 0.02
target 0.9 0.2 0.04
start 0.2 0.9

polygon 0.0 0.0 0.0 0.01 1.0 0.01 1.0 0.0
polygon 0.0 0.0 0.01 0.0 0.01 1.0 0.0 1.0
polygon 0.0 1.0 0.0 0.99 1.0 0.99 1.0 1.0
polygon 1.0 1.0 0.99 1.0 0.99 0.0 1.0 0.0

polygon 0.35 0.4 0.45 0.55 0.43 0.65 0.3 0.7 0.45 0.7 0.5 0.6 0.45 0.35
polygon 0.2 0.6 0.25 0.55 0.15 0.5 0.15 0.45 0.2 0.3 0.12 0.27 0.075 0.35 0.09 0.55
polygon 0.3 0.8 0.6 0.75 0.8 0.8 0.8 0.9 0.6 0.85 0.3 0.9
polygon 0.8 0.7 0.975 0.65 0.75 0.5 0.9 0.3 0.7 0.35 0.63 0.65
polygon 0.6 0.25 0.3 0.07 0.15 0.175 0.15 0.2 0.3 0.175 0.6 0.3
polygon 0.75 0.025 0.8 0.24 0.725 0.27 0.7 0.025
";

/// The ten obstacles of `pinball_simple_single` (four border walls 0.01 thick, six islands).
const SIMPLE_POLYGONS: [&[[f64; 2]]; 10] = [
    &[[0.0, 0.0], [0.0, 0.01], [1.0, 0.01], [1.0, 0.0]],
    &[[0.0, 0.0], [0.01, 0.0], [0.01, 1.0], [0.0, 1.0]],
    &[[0.0, 1.0], [0.0, 0.99], [1.0, 0.99], [1.0, 1.0]],
    &[[1.0, 1.0], [0.99, 1.0], [0.99, 0.0], [1.0, 0.0]],
    &[
        [0.35, 0.4],
        [0.45, 0.55],
        [0.43, 0.65],
        [0.3, 0.7],
        [0.45, 0.7],
        [0.5, 0.6],
        [0.45, 0.35],
    ],
    &[
        [0.2, 0.6],
        [0.25, 0.55],
        [0.15, 0.5],
        [0.15, 0.45],
        [0.2, 0.3],
        [0.12, 0.27],
        [0.075, 0.35],
        [0.09, 0.55],
    ],
    &[
        [0.3, 0.8],
        [0.6, 0.75],
        [0.8, 0.8],
        [0.8, 0.9],
        [0.6, 0.85],
        [0.3, 0.9],
    ],
    &[
        [0.8, 0.7],
        [0.975, 0.65],
        [0.75, 0.5],
        [0.9, 0.3],
        [0.7, 0.35],
        [0.63, 0.65],
    ],
    &[
        [0.6, 0.25],
        [0.3, 0.07],
        [0.15, 0.175],
        [0.15, 0.2],
        [0.3, 0.175],
        [0.6, 0.3],
    ],
    &[[0.75, 0.025], [0.8, 0.24], [0.725, 0.27], [0.7, 0.025]],
];

/// Why a configuration was refused, by [`PinballConfig::from_cfg_str`], [`Polygon::new`],
/// [`Polygons::push`] or [`Pinball::new`]. Line numbers count from 1.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum CfgError {
    /// A line starts with a keyword other than `ball`, `target`, `start`, `polygon` (or `#`).
    UnknownKeyword(usize),
    /// A token on this line is not a finite number.
    BadNumber(usize),
    /// This line holds the wrong number of values for its keyword.
    WrongCount(usize),
    /// More than [`MAX_POLYGONS`] polygons.
    TooManyPolygons,
    /// A polygon with more than [`MAX_VERTICES`] vertices.
    TooManyVertices,
    /// A polygon with fewer than 3 vertices, or a non-finite vertex.
    BadPolygon,
    /// The text has no `target` line.
    MissingTarget,
    /// The text has no `start` line.
    MissingStart,
    /// The ball or target radius is not finite and positive, or the target is not finite.
    BadRadius,
    /// The horizon is zero.
    ZeroHorizon,
    /// The start lies outside the unit square, or the ball there overlaps an obstacle.
    BadStart,
    /// Building the fixed observation or action space failed (cannot happen: they are
    /// constants within the space limits; kept so that construction never panics).
    Space(SpaceError),
}

impl core::fmt::Display for CfgError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            CfgError::UnknownKeyword(l) => write!(f, "line {l}: unknown keyword"),
            CfgError::BadNumber(l) => write!(f, "line {l}: not a finite number"),
            CfgError::WrongCount(l) => write!(f, "line {l}: wrong number of values"),
            CfgError::TooManyPolygons => write!(f, "more than {MAX_POLYGONS} polygons"),
            CfgError::TooManyVertices => {
                write!(f, "a polygon has more than {MAX_VERTICES} vertices")
            }
            CfgError::BadPolygon => {
                write!(f, "a polygon has fewer than 3 vertices or a non-finite one")
            }
            CfgError::MissingTarget => write!(f, "no target line"),
            CfgError::MissingStart => write!(f, "no start line"),
            CfgError::BadRadius => write!(f, "ball or target radius not finite and positive"),
            CfgError::ZeroHorizon => write!(f, "the horizon is zero"),
            CfgError::BadStart => write!(f, "the start is outside the square or blocked"),
            CfgError::Space(e) => write!(f, "building the spaces failed: {e}"),
        }
    }
}

impl core::error::Error for CfgError {}

/// One obstacle: a closed polygon (the last vertex joins the first), 3 to [`MAX_VERTICES`]
/// vertices in the order the configuration lists them.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Polygon {
    vertices: [[f64; 2]; MAX_VERTICES],
    len: usize,
}

impl Polygon {
    /// A placeholder with no vertex (fills unused slots of [`Polygons`]).
    pub const EMPTY: Polygon = Polygon {
        vertices: [[0.0; 2]; MAX_VERTICES],
        len: 0,
    };

    /// A polygon through `vertices`, `(x, y)` pairs.
    ///
    /// # Errors
    /// [`CfgError::TooManyVertices`] beyond [`MAX_VERTICES`]; [`CfgError::BadPolygon`] for fewer
    /// than 3 vertices or a non-finite coordinate.
    pub fn new(vertices: &[[f64; 2]]) -> Result<Self, CfgError> {
        if vertices.len() > MAX_VERTICES {
            return Err(CfgError::TooManyVertices);
        }
        if vertices.len() < 3 || !vertices.iter().flatten().all(|c| c.is_finite()) {
            return Err(CfgError::BadPolygon);
        }
        let mut p = Polygon::EMPTY;
        for (slot, v) in p.vertices.iter_mut().zip(vertices) {
            *slot = *v;
        }
        p.len = vertices.len();
        Ok(p)
    }

    /// The vertices, `(x, y)` pairs (y grows downwards when drawn).
    pub fn vertices(&self) -> &[[f64; 2]] {
        &self.vertices[..self.len.min(MAX_VERTICES)]
    }

    /// The edges `(from, to)`, the closing edge last (as the reference's `vstack` with the first
    /// point appended).
    pub fn edges(&self) -> impl Iterator<Item = ([f64; 2], [f64; 2])> + '_ {
        let v = self.vertices();
        v.iter()
            .zip(v.iter().skip(1).chain(v.first()))
            .map(|(a, b)| (*a, *b))
    }

    /// `[min_x, max_x, min_y, max_y]` over the vertices (`PinballObstacle.__init__`).
    pub fn bounding_box(&self) -> [f64; 4] {
        let mut b = [
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
        ];
        for v in self.vertices() {
            b[0] = b[0].min(v[0]);
            b[1] = b[1].max(v[0]);
            b[2] = b[2].min(v[1]);
            b[3] = b[3].max(v[1]);
        }
        b
    }

    /// Whether `p` lies strictly inside the polygon (even–odd ray casting; boundary points may go
    /// either way).
    pub fn contains(&self, p: [f64; 2]) -> bool {
        let mut inside = false;
        for (a, b) in self.edges() {
            if (a[1] > p[1]) != (b[1] > p[1]) {
                let x = a[0] + (p[1] - a[1]) * (b[0] - a[0]) / (b[1] - a[1]);
                if p[0] < x {
                    inside = !inside;
                }
            }
        }
        inside
    }

    /// Squared distance from `p` to the nearest point of the polygon's boundary.
    pub fn boundary_distance_sq(&self, p: [f64; 2]) -> f64 {
        self.edges()
            .map(|(a, b)| {
                let c = closest_point(a, b, p);
                let o = [p[0] - c[0], p[1] - c[1]];
                o[0] * o[0] + o[1] * o[1]
            })
            .fold(f64::INFINITY, f64::min)
    }

    /// Whether a ball of radius `r` centred at `p` overlaps the polygon: the centre is inside, or
    /// closer than `r` to the boundary (touching is not overlapping).
    pub fn overlaps_ball(&self, p: [f64; 2], r: f64) -> bool {
        self.contains(p) || self.boundary_distance_sq(p) < r * r
    }
}

/// A fixed-capacity list of at most [`MAX_POLYGONS`] polygons.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Polygons {
    items: [Polygon; MAX_POLYGONS],
    len: usize,
}

impl Default for Polygons {
    fn default() -> Self {
        Self::new()
    }
}

impl Polygons {
    /// An empty list.
    pub const fn new() -> Self {
        Polygons {
            items: [Polygon::EMPTY; MAX_POLYGONS],
            len: 0,
        }
    }
    /// Appends `p`.
    ///
    /// # Errors
    /// [`CfgError::TooManyPolygons`] when the list already holds [`MAX_POLYGONS`].
    pub fn push(&mut self, p: Polygon) -> Result<(), CfgError> {
        let slot = self
            .items
            .get_mut(self.len)
            .ok_or(CfgError::TooManyPolygons)?;
        *slot = p;
        self.len += 1;
        Ok(())
    }
    /// The polygons, in configuration order (the order collisions are summed in).
    pub fn as_slice(&self) -> &[Polygon] {
        &self.items[..self.len.min(MAX_POLYGONS)]
    }
    /// Number of polygons.
    pub fn len(&self) -> usize {
        self.as_slice().len()
    }
    /// `true` when there is no polygon.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// The domain's arguments: geometry (as in a Konidaris `.cfg` file) and horizon.
///
/// `Default` is the reference: `pinball_simple_single` ([`PINBALL_SIMPLE_SINGLE_CFG`]) with
/// horizon 600 (`step_max` of `yamls/pinball_*_0.yaml`).
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct PinballConfig {
    /// Ball radius (`ball` line; the reference's default without one is 0.01).
    pub ball_radius: f64,
    /// Target centre `(x, y)` (`target` line).
    pub target: [f64; 2],
    /// Target radius: the goal is reached when the ball's centre is closer than this.
    pub target_radius: f64,
    /// Start position `(x, y)`; every episode starts there at rest (`start` line).
    pub start: [f64; 2],
    /// The obstacles, border walls included.
    pub polygons: Polygons,
    /// Actions per episode before `truncated` (`step_max`).
    pub horizon: u32,
}

impl Default for PinballConfig {
    fn default() -> Self {
        let mut polygons = Polygons::new();
        for vs in SIMPLE_POLYGONS {
            let mut p = Polygon::EMPTY;
            for (slot, v) in p.vertices.iter_mut().zip(vs) {
                *slot = *v;
            }
            p.len = vs.len();
            // Ten polygons always fit in MAX_POLYGONS.
            let _ = polygons.push(p);
        }
        PinballConfig {
            ball_radius: 0.02,
            target: [0.9, 0.2],
            target_radius: 0.04,
            start: [0.2, 0.9],
            polygons,
            horizon: 600,
        }
    }
}

impl PinballConfig {
    /// Parses the text format of Konidaris' configuration files (`PinballModel.__init__`):
    /// one item per line, blank lines skipped,
    /// `ball r`, `target x y r`, `start x y [x y …]`, `polygon x1 y1 x2 y2 …`.
    /// A later `ball`, `target` or `start` line replaces an earlier one. The horizon is 600.
    ///
    /// Departures from the reference, which is lenient: an unknown keyword is an error rather
    /// than ignored (lines starting with `#` are comments); every line must hold exactly the
    /// values its keyword takes; and of several start pairs the first is used (the reference
    /// draws one at random from an unseeded generator, once per process, so every episode of a
    /// run starts from the same one). A missing `ball` line gives the reference default 0.01.
    ///
    /// # Errors
    /// [`CfgError`] naming the line or the missing item; the result is also checked as
    /// [`Pinball::new`] does.
    pub fn from_cfg_str(text: &str) -> Result<Self, CfgError> {
        let mut cfg = PinballConfig {
            ball_radius: 0.01,
            target: [0.0; 2],
            target_radius: 0.01,
            start: [0.0; 2],
            polygons: Polygons::new(),
            horizon: 600,
        };
        let (mut have_target, mut have_start) = (false, false);
        for (idx, raw) in text.lines().enumerate() {
            let line = idx + 1;
            let mut tokens = raw.split_whitespace();
            let Some(keyword) = tokens.next() else {
                continue;
            };
            if keyword.starts_with('#') {
                continue;
            }
            // Up to 2 * MAX_VERTICES numbers, one more to detect overflow.
            let mut values = [0.0_f64; 2 * MAX_VERTICES + 1];
            let mut n = 0;
            for tok in tokens {
                let v: f64 = tok.parse().map_err(|_| CfgError::BadNumber(line))?;
                if !v.is_finite() {
                    return Err(CfgError::BadNumber(line));
                }
                if let Some(slot) = values.get_mut(n) {
                    *slot = v;
                }
                n += 1;
            }
            let vals = &values[..n.min(values.len())];
            match keyword {
                "ball" => match vals {
                    [r] => cfg.ball_radius = *r,
                    _ => return Err(CfgError::WrongCount(line)),
                },
                "target" => match vals {
                    [x, y, r] => {
                        cfg.target = [*x, *y];
                        cfg.target_radius = *r;
                        have_target = true;
                    }
                    _ => return Err(CfgError::WrongCount(line)),
                },
                "start" => {
                    if n < 2 || n % 2 != 0 {
                        return Err(CfgError::WrongCount(line));
                    }
                    cfg.start = [vals[0], vals[1]];
                    have_start = true;
                }
                "polygon" => {
                    if n % 2 != 0 {
                        return Err(CfgError::WrongCount(line));
                    }
                    if n > 2 * MAX_VERTICES {
                        return Err(CfgError::TooManyVertices);
                    }
                    let mut pts = [[0.0; 2]; MAX_VERTICES];
                    for (p, xy) in pts.iter_mut().zip(vals.chunks_exact(2)) {
                        *p = [xy[0], xy[1]];
                    }
                    cfg.polygons.push(Polygon::new(&pts[..n / 2])?)?;
                }
                _ => return Err(CfgError::UnknownKeyword(line)),
            }
        }
        if !have_target {
            return Err(CfgError::MissingTarget);
        }
        if !have_start {
            return Err(CfgError::MissingStart);
        }
        cfg.validate()?;
        Ok(cfg)
    }

    /// Checks the configuration as [`Pinball::new`] does.
    ///
    /// # Errors
    /// [`CfgError::BadRadius`], [`CfgError::ZeroHorizon`], [`CfgError::BadPolygon`] or
    /// [`CfgError::BadStart`].
    pub fn validate(&self) -> Result<(), CfgError> {
        let positive = |r: f64| r.is_finite() && r > 0.0;
        if !positive(self.ball_radius)
            || !positive(self.target_radius)
            || !self.target.iter().all(|c| c.is_finite())
        {
            return Err(CfgError::BadRadius);
        }
        if self.horizon == 0 {
            return Err(CfgError::ZeroHorizon);
        }
        for p in self.polygons.as_slice() {
            if p.vertices().len() < 3 || !p.vertices().iter().flatten().all(|c| c.is_finite()) {
                return Err(CfgError::BadPolygon);
            }
        }
        let [x, y] = self.start;
        let in_square = (0.0..=1.0).contains(&x) && (0.0..=1.0).contains(&y);
        if !in_square || blocked(self.polygons.as_slice(), self.start, self.ball_radius) {
            return Err(CfgError::BadStart);
        }
        Ok(())
    }
}

/// Whether a ball of radius `r` at `p` overlaps any of `polygons`.
fn blocked(polygons: &[Polygon], p: [f64; 2], r: f64) -> bool {
    polygons.iter().any(|poly| poly.overlaps_ball(p, r))
}

/// Bacon's `PinballObstacle._angle(v1, v2)`: `atan2(v1.x, v1.y) − atan2(v2.x, v2.y)`, plus 2π
/// when negative (note the reference's argument order, x before y).
fn angle(v1: [f64; 2], v2: [f64; 2]) -> f64 {
    let mut d = math::atan2(v1[0], v1[1]) - math::atan2(v2[0], v2[1]);
    if d < 0.0 {
        d += TAU;
    }
    d
}

/// The closest point to `p` on the segment `a`–`b` (`_intercept_edge`'s projection, clamped).
fn closest_point(a: [f64; 2], b: [f64; 2], p: [f64; 2]) -> [f64; 2] {
    let e = [b[0] - a[0], b[1] - a[1]];
    let d = [p[0] - a[0], p[1] - a[1]];
    // `f64::clamp` keeps a NaN and a −0.0, as the reference's two `if`s do.
    let s = ((d[0] * e[0] + d[1] * e[1]) / (e[0] * e[0] + e[1] * e[1])).clamp(0.0, 1.0);
    [a[0] + e[0] * s, a[1] + e[1] * s]
}

/// `PinballObstacle._intercept_edge`: the ball (centre `pos`, velocity `v`, radius `r`) hits the
/// edge `a`–`b` when the closest point is within `r` (squared distance ≤ r²) and the angle
/// between (closest − centre) and `v` is at most π/1.99, i.e. the ball moves towards the edge.
fn edge_hit(a: [f64; 2], b: [f64; 2], pos: [f64; 2], v: [f64; 2], r: f64) -> bool {
    let c = closest_point(a, b, pos);
    let o = [pos[0] - c[0], pos[1] - c[1]];
    let dist = o[0] * o[0] + o[1] * o[1];
    if dist <= r * r {
        let to_edge = [c[0] - pos[0], c[1] - pos[1]];
        let mut ang = angle(to_edge, v);
        if ang > PI {
            ang = TAU - ang;
        }
        // Written as the reference's rejection test (`angle > π/1.99` → no hit).
        #[allow(clippy::neg_cmp_op_on_partial_ord)]
        let towards = !(ang > PI / 1.99);
        towards
    } else {
        false
    }
}

/// `PinballObstacle.collision_effect` for a single edge `a`–`b`: Bacon's angle construction,
/// which is a mirror reflection of `v` about the edge line with the speed kept (elasticity 1).
/// Kept in Bacon's form, not as the mirror formula, to follow the reference's rounding.
fn reflect(a: [f64; 2], b: [f64; 2], v: [f64; 2]) -> [f64; 2] {
    let mut edge = [b[0] - a[0], b[1] - a[1]];
    if edge[0] < 0.0 {
        edge = [a[0] - b[0], a[1] - b[1]];
    }
    let mut theta = angle(v, edge) - PI;
    if theta < 0.0 {
        theta += TAU;
    }
    theta += angle([-1.0, 0.0], edge);
    if theta > TAU {
        theta -= TAU;
    }
    let speed = math::sqrt(v[0] * v[0] + v[1] * v[1]);
    [speed * math::cos(theta), speed * math::sin(theta)]
}

/// What one polygon does to the ball in a sub-step (`PinballObstacle.collision`).
#[derive(Clone, Copy, Debug, PartialEq)]
enum Hit {
    /// No edge hit (or the bounding box, grown by `r`, does not reach the ball).
    None,
    /// Exactly one edge hit: its endpoints.
    Edge([f64; 2], [f64; 2]),
    /// Two or more edges hit at once: a corner, whose effect is `v → −v`.
    Corner,
}

/// `PinballObstacle.collision`: the bounding-box reject, then every edge in order.
fn polygon_hit(poly: &Polygon, bbox: &[f64; 4], pos: [f64; 2], v: [f64; 2], r: f64) -> Hit {
    if pos[0] - r > bbox[1] || pos[0] + r < bbox[0] || pos[1] - r > bbox[3] || pos[1] + r < bbox[2]
    {
        return Hit::None;
    }
    let mut hit = Hit::None;
    for (a, b) in poly.edges() {
        if edge_hit(a, b, pos, v, r) {
            hit = match hit {
                Hit::None => Hit::Edge(a, b),
                _ => Hit::Corner,
            };
        }
    }
    hit
}

/// Konidaris' Pinball domain with PEARL's parameterized thrusts (`Pinball-v0`).
///
/// ## Description
///
/// A ball of radius 0.02 moves in the unit square among ten polygonal obstacles (the four
/// border walls and six islands of `pinball_simple_single`) and must reach a circular target
/// at (0.9, 0.2), radius 0.04, from the start (0.2, 0.9). Each action gives the ball an
/// impulse and then simulates 20 sub-steps; collisions are perfectly elastic. The dynamics are
/// deterministic: the [`Pcg32`] handed to [`Env::reset`] and [`Env::step`] is never drawn from.
///
/// One action (`PinballModel.take_action` and the wrapper's `step`):
/// 1. impulse: `xdot += Δx / 5`, `ydot += Δy / 5` (see the action table);
/// 2. 20 sub-steps, `i = 0..19`, each: move `x += xdot·r/20`, `y += ydot·r/20`; then for every
///    polygon in order, a bounding-box reject (grown by `r`), and a hit on each edge whose
///    closest point is within `r` (squared distance ≤ r²) while the ball moves towards it
///    (angle ≤ π/1.99). Two or more edges of one polygon hit: a corner, effect `−v`; one edge:
///    effect the mirror reflection of `v` about it. If exactly one polygon is hit, `v` becomes
///    its effect and, at `i == 19`, the ball moves once more; if more than one polygon is hit,
///    `v → −v`. Then, if ‖centre − target‖ < 0.04, the action ends at once with the goal;
/// 3. drag `v *= 0.995`, and the position bounds: a coordinate above 1 is set to 0.95, below 0
///    to 0.05 (both skipped when the goal was reached);
/// 4. both velocity components clipped to [−2, 2] (also after the goal).
///
/// So the speed may exceed 2 inside an action; only the observation is clipped.
///
/// ## Action Space
///
/// Five labels, each with one real parameter `p` (clipped to its range):
///
/// | label | name | `p` range | impulse `(Δx, Δy)` |
/// |---|---|---|---|
/// | 0 | `acc_x` | [0, 1] | (p, 0) |
/// | 1 | `acc_y` | [0, 1] | (0, p) |
/// | 2 | `dec_x` | [−1, 0] | (p, 0) |
/// | 3 | `dec_y` | [−1, 0] | (0, p) |
/// | 4 | `acc_none` | [0, 0] | (0, 0) |
///
/// A label outside `0..5` is a no-op: the ball stays put, the reward is 0, nothing advances
/// (the reference raises a `KeyError`; pearl never panics on input, as the other domains).
///
/// ## Observation Space
///
/// `[x, y, xdot, ydot]`, all continuous: x, y ∈ [0, 1] (y grows downwards when drawn),
/// xdot, ydot ∈ [−2, 2]. Raw values, no normalisation.
///
/// ## Rewards
///
/// +10 000 on the step that reaches the target; otherwise −1 for `acc_none` and −5 for any
/// thrust (labels 0–3), whatever `p` is, even `p = 0`. A successful episode returns
/// 10 000 − 5·thrusts − no-ops; a failed one (600 steps) lies in [−3000, −600].
///
/// ## Starting State
///
/// [`Env::reset`]: the configuration's start (0.2, 0.9) at rest. [`Env::reset_from`] takes the
/// full state `[x, y, xdot, ydot]`, each value finite and within the observation bounds, and
/// the ball there must not overlap an obstacle ([`StartError::Blocked`]).
///
/// ## Episode End
///
/// - Termination: the ball's centre comes within 0.04 of the target, checked after every
///   sub-step (`info.success` is set).
/// - Truncation: the 600th action (`horizon`) since the reset, whether or not it also
///   terminates, as Gymnasium's `TimeLimit` does. Stepping on after the end keeps simulating.
///
/// ## Arguments
///
/// [`PinballConfig`]: the geometry (ball and target radii, target, start, polygons) and the
/// horizon; [`PinballConfig::from_cfg_str`] reads Konidaris' `.cfg` text format.
///
/// ## Version History
///
/// - v0: port of AAIR-lab/PEARL at 7c242fc9 (`pinball.py`, `pinball_param_actions.py`,
///   `pinball_simple.cfg`). Departures from Bacon's original simulator that the reference makes
///   and this port keeps: the impulse is not clipped to [−1, 1] (the reference calls `_clip` but
///   discards its result), no 10% random action, thrust magnitudes are the parameter `p`, and
///   the velocity is clipped to [−2, 2] after every action. Departures from the reference:
///   the corner-edge selection (`_select_edge`) is not ported, because its result is never used
///   (a corner's effect is `−v`); dot products are evaluated as `a·c + b·d` where numpy's
///   OpenBLAS kernel may fuse the last multiply-add (a difference of an ulp); and the
///   configuration parser is stricter (see [`PinballConfig::from_cfg_str`]). The reference is
///   matched as run with numpy 1.26 (its `requirements.txt`); under numpy ≥ 2 the wrapper's
///   velocity clip stores an `np.float32(±2.0)` that turns the ball's state into `float32` until
///   the next collision, which this `f64` port does not imitate.
#[derive(Clone, Debug)]
pub struct Pinball {
    config: PinballConfig,
    bboxes: [[f64; 4]; MAX_POLYGONS],
    observation_space: StateSpace,
    action_space: ActionSpace,
    /// `[x, y, xdot, ydot]`.
    state: [f64; 4],
    steps: u32,
}

impl Pinball {
    /// The domain with geometry and horizon `config`, at its start.
    ///
    /// # Errors
    /// [`CfgError`] from [`PinballConfig::validate`].
    pub fn new(config: PinballConfig) -> Result<Self, CfgError> {
        config.validate()?;
        let mut bboxes = [[0.0; 4]; MAX_POLYGONS];
        for (b, p) in bboxes.iter_mut().zip(config.polygons.as_slice()) {
            *b = p.bounding_box();
        }
        // The spaces are constants within the space limits, so these never fail; the error is
        // still passed on rather than unwrapped.
        let observation_space = StateSpace::new(&[
            Var::continuous(0.0, 1.0),
            Var::continuous(0.0, 1.0),
            Var::continuous(-MAX_SPEED, MAX_SPEED),
            Var::continuous(-MAX_SPEED, MAX_SPEED),
        ])
        .map_err(CfgError::Space)?;
        let spec = |lo, hi| ActionSpec::new(&[Param::real(lo, hi)]);
        let actions = [
            spec(0.0, 1.0),
            spec(0.0, 1.0),
            spec(-1.0, 0.0),
            spec(-1.0, 0.0),
            spec(0.0, 0.0),
        ];
        let mut specs: [ActionSpec; 5] = Default::default();
        for (s, a) in specs.iter_mut().zip(actions) {
            *s = a.map_err(CfgError::Space)?;
        }
        let action_space = ActionSpace::new(&specs).map_err(CfgError::Space)?;
        let [x, y] = config.start;
        Ok(Pinball {
            config,
            bboxes,
            observation_space,
            action_space,
            state: [x, y, 0.0, 0.0],
            steps: 0,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &PinballConfig {
        &self.config
    }
    /// The obstacles, border walls included, for drawing.
    pub fn polygons(&self) -> &[Polygon] {
        self.config.polygons.as_slice()
    }
    /// The ball's radius.
    pub fn ball_radius(&self) -> f64 {
        self.config.ball_radius
    }
    /// The target `(x, y, radius)`.
    pub fn target(&self) -> (f64, f64, f64) {
        let [x, y] = self.config.target;
        (x, y, self.config.target_radius)
    }
    /// The current state `[x, y, xdot, ydot]`.
    pub fn state(&self) -> [f64; 4] {
        self.state
    }
    /// Actions taken since the last reset.
    pub fn steps(&self) -> u32 {
        self.steps
    }
    /// The reference's name of action `label` (`acc_x`, `acc_y`, `dec_x`, `dec_y`,
    /// `acc_none`), or `"unknown"` outside `0..5`.
    pub fn action_name(label: u8) -> &'static str {
        match label {
            ACC_X => "acc_x",
            ACC_Y => "acc_y",
            DEC_X => "dec_x",
            DEC_Y => "dec_y",
            ACC_NONE => "acc_none",
            _ => "unknown",
        }
    }

    /// `BallModel.step`: one sub-step move, `x += xdot·r/20` (that order of operations).
    fn advance(&mut self) {
        let r = self.config.ball_radius;
        self.state[0] += self.state[2] * r / 20.0;
        self.state[1] += self.state[3] * r / 20.0;
    }

    /// `PinballModel.episode_ended`: ‖centre − target‖ < target radius.
    fn at_target(&self) -> bool {
        let dx = self.state[0] - self.config.target[0];
        let dy = self.state[1] - self.config.target[1];
        math::sqrt(dx * dx + dy * dy) < self.config.target_radius
    }

    /// `PinballModel.take_action` after the impulse: the 20 sub-steps, drag and position
    /// bounds. Returns whether the target was reached.
    fn simulate(&mut self) -> bool {
        let r = self.config.ball_radius;
        for i in 0..SUB_STEPS {
            self.advance();
            let pos = [self.state[0], self.state[1]];
            let v = [self.state[2], self.state[3]];
            // The effects are summed onto an integer zero array in the reference; `0.0 + e`
            // keeps its turning of −0.0 into +0.0.
            let mut n = 0usize;
            let mut sum = [0.0_f64; 2];
            for (poly, bbox) in self.config.polygons.as_slice().iter().zip(&self.bboxes) {
                let effect = match polygon_hit(poly, bbox, pos, v, r) {
                    Hit::None => continue,
                    Hit::Edge(a, b) => reflect(a, b, v),
                    Hit::Corner => [-v[0], -v[1]],
                };
                sum = [sum[0] + effect[0], sum[1] + effect[1]];
                n += 1;
            }
            if n == 1 {
                self.state[2] = sum[0];
                self.state[3] = sum[1];
                if i == SUB_STEPS - 1 {
                    self.advance();
                }
            } else if n > 1 {
                self.state[2] = -self.state[2];
                self.state[3] = -self.state[3];
            }
            if self.at_target() {
                return true;
            }
        }
        self.state[2] *= DRAG;
        self.state[3] *= DRAG;
        for c in &mut self.state[..2] {
            if *c > 1.0 {
                *c = 0.95;
            }
            if *c < 0.0 {
                *c = 0.05;
            }
        }
        false
    }
}

impl Env for Pinball {
    fn id(&self) -> &'static str {
        "Pinball-v0"
    }
    fn observation_space(&self) -> &StateSpace {
        &self.observation_space
    }
    fn action_space(&self) -> &ActionSpace {
        &self.action_space
    }
    /// Back to the configuration's start, at rest; the step count restarts.
    fn reset(&mut self, _rng: &mut Pcg32) -> Obs {
        let [x, y] = self.config.start;
        self.state = [x, y, 0.0, 0.0];
        self.steps = 0;
        obs_from(&self.state)
    }
    /// `start` is the full state `[x, y, xdot, ydot]`.
    fn reset_from(&mut self, start: &[f64], _rng: &mut Pcg32) -> Result<Obs, StartError> {
        let s: [f64; 4] = start.try_into().map_err(|_| StartError::WrongLength {
            expected: 4,
            got: start.len(),
        })?;
        for (i, (x, var)) in s.iter().zip(self.observation_space.vars()).enumerate() {
            if !(x.is_finite() && *x >= var.low && *x <= var.high) {
                return Err(StartError::OutOfBounds(i));
            }
        }
        if blocked(self.polygons(), [s[0], s[1]], self.config.ball_radius) {
            return Err(StartError::Blocked);
        }
        self.state = s;
        self.steps = 0;
        Ok(obs_from(&self.state))
    }
    /// One action: impulse, 20 sub-steps, drag, bounds, velocity clip (see [`Pinball`]). A
    /// label outside `0..5` is a no-op (reward 0, no step counted).
    fn step(&mut self, action: &Action, _rng: &mut Pcg32) -> Step {
        let Ok(a) = self.action_space.clip(action) else {
            return Step {
                obs: obs_from(&self.state),
                reward: 0.0,
                terminated: false,
                truncated: false,
                info: Info::default(),
            };
        };
        let p = a.params[0];
        // The wrapper writes p into `action_effects[label]`; the other component stays an
        // integer 0, and `acc_none` is always (0, 0).
        let (dx, dy) = match a.label {
            ACC_X | DEC_X => (p, 0.0),
            ACC_Y | DEC_Y => (0.0, p),
            _ => (0.0, 0.0),
        };
        self.state[2] += dx / 5.0;
        self.state[3] += dy / 5.0;
        let goal = self.simulate();
        // `_check_bounds_velocity`, after every action (the goal step included).
        // `f64::clamp` equals its two `if`s, NaN included.
        for c in &mut self.state[2..] {
            *c = c.clamp(-MAX_SPEED, MAX_SPEED);
        }
        self.steps = self.steps.saturating_add(1);
        let reward = if goal {
            GOAL_REWARD
        } else if a.label == ACC_NONE {
            STEP_PENALTY
        } else {
            THRUST_PENALTY
        };
        Step {
            obs: obs_from(&self.state),
            reward,
            terminated: goal,
            truncated: self.steps >= self.config.horizon,
            info: Info { success: goal },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The textbook mirror of `v` about the line through `a`–`b`: `v − 2 (v·n) n`.
    fn mirror(a: [f64; 2], b: [f64; 2], v: [f64; 2]) -> [f64; 2] {
        let e = [b[0] - a[0], b[1] - a[1]];
        let len = math::sqrt(e[0] * e[0] + e[1] * e[1]);
        let n = [-e[1] / len, e[0] / len];
        let d = v[0] * n[0] + v[1] * n[1];
        [v[0] - 2.0 * d * n[0], v[1] - 2.0 * d * n[1]]
    }

    #[test]
    fn bacon_reflection_is_the_mirror() {
        let mut worst = 0.0_f64;
        for i in 0..36 {
            let edge_angle = f64::from(i) * TAU / 36.0 + 0.01;
            let b = [
                0.5 + 0.1 * math::cos(edge_angle),
                0.5 + 0.1 * math::sin(edge_angle),
            ];
            for j in 0..36 {
                let va = f64::from(j) * TAU / 36.0 + 0.02;
                let speed = 0.3 + 0.05 * f64::from(j);
                let v = [speed * math::cos(va), speed * math::sin(va)];
                let got = reflect([0.5, 0.5], b, v);
                let want = mirror([0.5, 0.5], b, v);
                worst = worst.max(math::abs(got[0] - want[0]).max(math::abs(got[1] - want[1])));
            }
        }
        assert!(worst < 1e-14, "{worst:e}");
    }

    #[test]
    fn edge_hit_needs_contact_and_motion_towards_the_edge() {
        let (a, b, r) = ([0.0, 0.0], [1.0, 0.0], 0.02);
        // Within r of the edge y = 0.
        let pos = [0.5, 0.015];
        assert!(edge_hit(a, b, pos, [0.0, -1.0], r), "towards");
        assert!(edge_hit(a, b, pos, [1.0, -0.2], r), "obliquely towards");
        assert!(!edge_hit(a, b, pos, [0.0, 1.0], r), "away");
        assert!(!edge_hit(a, b, pos, [1.0, 0.2], r), "obliquely away");
        // Parallel motion is at π/2 < π/1.99 from the edge direction: still a hit.
        assert!(edge_hit(a, b, pos, [1.0, 0.0], r), "parallel");
        // A touching ball (distance exactly r, squared-distance test ≤ r²) is a hit.
        assert!(edge_hit(a, b, [0.5, 0.015625], [0.0, -1.0], 0.015625));
        // Out of reach, or beyond the segment's end (closest point is the endpoint).
        assert!(!edge_hit(a, b, [0.5, 0.025], [0.0, -1.0], r));
        assert!(!edge_hit(a, b, [1.03, 0.0], [-1.0, 0.0], r));
        assert!(edge_hit(a, b, [1.015, 0.0], [-1.0, 0.0], r));
    }

    #[test]
    fn polygon_hit_kinds() {
        let sq = Polygon::new(&[[0.4, 0.4], [0.6, 0.4], [0.6, 0.6], [0.4, 0.6]]).unwrap();
        let bb = sq.bounding_box();
        assert_eq!(bb, [0.4, 0.6, 0.4, 0.6]);
        let r = 0.02;
        // Facing the bottom edge (y = 0.4) from below: that edge.
        assert_eq!(
            polygon_hit(&sq, &bb, [0.5, 0.385], [0.0, 1.0], r),
            Hit::Edge([0.4, 0.4], [0.6, 0.4])
        );
        // Diagonally below-left of the corner: both edges, a corner.
        assert_eq!(
            polygon_hit(&sq, &bb, [0.39, 0.39], [1.0, 1.0], r),
            Hit::Corner
        );
        // Outside the grown bounding box.
        assert_eq!(
            polygon_hit(&sq, &bb, [0.5, 0.379], [0.0, 1.0], r),
            Hit::None
        );
    }

    #[test]
    fn angle_follows_bacon() {
        // atan2(x, y) order: (0, 1) has angle 0, (1, 0) has angle π/2.
        assert_eq!(angle([1.0, 0.0], [0.0, 1.0]), PI / 2.0);
        assert_eq!(angle([0.0, 1.0], [1.0, 0.0]), 3.0 * PI / 2.0);
        assert_eq!(angle([0.0, 0.0], [0.0, 0.0]), 0.0);
    }

    #[test]
    fn contains_and_overlap() {
        let tri = Polygon::new(&[[0.4, 0.6], [0.6, 0.4], [0.6, 0.6]]).unwrap();
        assert!(tri.contains([0.55, 0.55]));
        assert!(!tri.contains([0.45, 0.45]));
        assert!(tri.overlaps_ball([0.49, 0.49], 0.02));
        assert!(!tri.overlaps_ball([0.47, 0.47], 0.02));
        assert_eq!(tri.edges().count(), 3);
        assert_eq!(tri.edges().last(), Some(([0.6, 0.6], [0.4, 0.6])));
    }
}
