//! `pearl map`: a trial's learned abstract states drawn over a 2-D domain's map, coloured by
//! their greedy action, as the paper's Fig. 1 ("spacat1") and Fig. 3 ("visualization") show
//! them.
//!
//! The deployable policy (`trial_<k>/policy.bin`, [`Policy`]) is evaluated on a `grid × grid`
//! grid of cell centres over the position plane of one slice of the state space (Office: the
//! flag values; Transport: the city and the package flag; Pinball: a velocity). Each cell is
//! filled with the colour of its leaf's greedy label ([`Policy::leaf_action`]) and cells whose
//! right or lower neighbour lies in another leaf are drawn dark: the region boundaries. Walls,
//! obstacles and the domain's objects are drawn on top. For every region of at least
//! [`MIN_MARK_CELLS`] cells, the greedy action's parameter interval `[a, b)` is drawn from the
//! region's centre (mean of its cells) in the action's direction, at map scale: a solid segment
//! of length `a` and a dotted one of length `b − a` (Fig. 1's convention); for a negative
//! interval `[−b, −a)` the same lengths point the other way. Actions without a direction (fly,
//! Pinball's thrusts) get a text marker instead.
//!
//! The number of distinct leaves seen on the grid is returned and printed, with the policy's
//! total number of leaves: leaves narrower than a grid cell in the plane can be missed, and
//! leaves of other slices are not on this one.

use std::collections::BTreeMap;
use std::fs;
use std::path::{Path, PathBuf};

use envs::any::{AnyEnv, Domain};
use envs::pinball::{Pinball, PinballConfig};
use envs::{office, transport};
use pearl_core::env::Env;
use pearl_core::math;
use pearl_core::policy::{Arith, LeafAction, Policy};
use plotters::coord::Shift;
use plotters::prelude::*;

use crate::cli::MapArgs;
use crate::error::HostError;
use crate::output;
use crate::plot;
use crate::rollout;
use crate::trial::POLICY_FILE;

/// Regions with fewer grid cells get no parameter-interval marker (too small to read).
pub const MIN_MARK_CELLS: usize = 40;

/// Side of the map area in pixels.
const MAP_PX: u32 = 800;
/// Width of the legend column in pixels.
const LEGEND_PX: u32 = 300;
/// Height of the title row in pixels.
const TITLE_PX: u32 = 50;

/// The slice of the state space a map shows: the values of every variable but the two plane
/// variables 0 and 1, and the plane's ranges.
#[derive(Clone, Debug, PartialEq)]
pub struct Slice {
    /// The full state vector; entries 0 and 1 are replaced by the grid positions.
    pub base: Vec<f64>,
    /// Range of variable 0 (horizontal).
    pub x: (f64, f64),
    /// Range of variable 1 (vertical, growing downwards as in the domains' maps).
    pub y: (f64, f64),
    /// A human-readable description (`coffee=0, mail=0`).
    pub text: String,
}

/// The slice `args` asks for in `domain`, whose observation space is `env`'s.
///
/// # Errors
/// [`HostError::Usage`]: a domain without a 2-D map (Soccer), a wrong number of flag or
/// velocity values, a flag other than 0/1, a city out of range.
pub fn slice(domain: Domain, env: &AnyEnv, args: &MapArgs) -> Result<Slice, HostError> {
    let vars = env.observation_space().vars();
    let range = |i: usize| vars.get(i).map_or((0.0, 1.0), |v| (v.low, v.high));
    let flag = |x: f64| {
        if x == 0.0 || x == 1.0 {
            Ok(x)
        } else {
            Err(HostError::Usage(format!(
                "--flags: a flag is 0 or 1, got {x}"
            )))
        }
    };
    let (base, text) = match domain {
        Domain::Office => {
            let f = match args.flags.as_slice() {
                [] => [0.0, 0.0],
                [c, m] => [flag(*c)?, flag(*m)?],
                other => {
                    return Err(HostError::Usage(format!(
                        "--flags: Office takes two flags `coffee,mail`, got {} value(s)",
                        other.len()
                    )));
                }
            };
            (
                vec![0.0, 0.0, f[0], f[1]],
                format!("coffee={}, mail={}", f[0], f[1]),
            )
        }
        Domain::Transport => {
            let p = match args.flags.as_slice() {
                [] => 0.0,
                [p] => flag(*p)?,
                other => {
                    return Err(HostError::Usage(format!(
                        "--flags: Transport takes one flag `has_package`, got {} value(s)",
                        other.len()
                    )));
                }
            };
            if args.city >= transport::CITIES {
                return Err(HostError::Usage(format!(
                    "--city: Transport has cities 0..{}, got {}",
                    transport::CITIES - 1,
                    args.city
                )));
            }
            (
                vec![0.0, 0.0, p, f64::from(args.city)],
                format!("city {}, package={p}", args.city),
            )
        }
        Domain::Pinball => {
            let [vx, vy] = args.velocity.as_slice() else {
                return Err(HostError::Usage(format!(
                    "--velocity takes `vx,vy`, got {} value(s)",
                    args.velocity.len()
                )));
            };
            (vec![0.0, 0.0, *vx, *vy], format!("velocity ({vx}, {vy})"))
        }
        Domain::Soccer => {
            return Err(HostError::Usage(
                "pearl map draws the 2-D domains (office, transport, pinball); soccer has no \
                 2-D map"
                    .into(),
            ));
        }
    };
    Ok(Slice {
        base,
        x: range(0),
        y: range(1),
        text,
    })
}

/// The leaf of every grid cell (row-major, row `j` at `y = y0 + (j + ½)·Δy`, column `i` at
/// `x = x0 + (i + ½)·Δx`), by [`Policy::leaf_of`] in `f32` arithmetic.
pub fn leaf_grid(policy: &Policy<'_>, slice: &Slice, grid: usize) -> Vec<usize> {
    let mut obs = slice.base.clone();
    let mut out = Vec::with_capacity(grid * grid);
    let (dx, dy) = (
        (slice.x.1 - slice.x.0) / grid as f64,
        (slice.y.1 - slice.y.0) / grid as f64,
    );
    for j in 0..grid {
        for i in 0..grid {
            obs[0] = slice.x.0 + (i as f64 + 0.5) * dx;
            obs[1] = slice.y.0 + (j as f64 + 0.5) * dy;
            out.push(policy.leaf_of(&obs, Arith::F32));
        }
    }
    out
}

/// What `pearl map` drew.
#[derive(Clone, Debug, PartialEq)]
pub struct MapReport {
    /// The image.
    pub path: PathBuf,
    /// The domain.
    pub domain: Domain,
    /// Distinct policy leaves seen on the grid (the regions drawn).
    pub regions: usize,
    /// Leaves of the whole policy.
    pub total_leaves: usize,
    /// Regions that got a parameter-interval marker.
    pub marked: usize,
    /// The slice.
    pub slice: Slice,
}

/// A region: its cells' count and centre, and its leaf's greedy action.
struct Region {
    cells: usize,
    cx: f64,
    cy: f64,
    action: Option<LeafAction>,
}

struct MapFigure<'a> {
    domain: Domain,
    title: String,
    slice: &'a Slice,
    grid: usize,
    leaves: &'a [usize],
    regions: &'a BTreeMap<usize, Region>,
    n_labels: usize,
    pinball: Option<Pinball>,
    city: u8,
}

/// The map axis (in map coordinates: s0 right, s1 down) that move `label` changes, for the
/// moves of Office and Transport (labels 0–3); `None` for other actions. The arrow drawn from a
/// region points along it with the sign of the move's parameter interval, so a label and its
/// arrow agree with [`envs::any::Domain::map_action_name`].
pub fn move_axis(domain: Domain, label: u8) -> Option<(f64, f64)> {
    match (domain, label) {
        (Domain::Office | Domain::Transport, 0 | 1) => Some((1.0, 0.0)),
        (Domain::Office | Domain::Transport, 2 | 3) => Some((0.0, 1.0)),
        _ => None,
    }
}

/// The legend's text for `label`: the direction on the map and, where it differs, the
/// reference's name (`0: left ("up" in the reference)`).
pub fn legend_label(domain: Domain, label: u8) -> String {
    let map = domain.map_action_name(label);
    let reference = domain.action_name(label);
    if map == reference {
        format!("{label}: {map}")
    } else {
        format!("{label}: {map} (ref. \"{reference}\")")
    }
}

/// The colour of a label: for Office and Transport moves the paper's Fig. 3 colours (up red,
/// down green, left blue, right yellow), fly purple; otherwise the curve palette.
fn label_colour(domain: Domain, label: u8) -> RGBColor {
    match (domain, label) {
        (Domain::Office | Domain::Transport, 0) => RGBColor(214, 39, 40),
        (Domain::Office | Domain::Transport, 1) => RGBColor(44, 160, 44),
        (Domain::Office | Domain::Transport, 2) => RGBColor(31, 119, 180),
        (Domain::Office | Domain::Transport, 3) => RGBColor(240, 200, 0),
        (Domain::Transport, 4) => RGBColor(148, 103, 189),
        _ => plot::colour(usize::from(label)),
    }
}

fn light(c: RGBColor) -> RGBColor {
    let m = |x: u8| (f64::from(x) * 0.45 + 255.0 * 0.55) as u8;
    RGBColor(m(c.0), m(c.1), m(c.2))
}

impl MapFigure<'_> {
    /// Pixel of a state-space point in the map area.
    fn px(&self, x: f64, y: f64) -> (i32, i32) {
        let s = f64::from(MAP_PX);
        (
            ((x - self.slice.x.0) / (self.slice.x.1 - self.slice.x.0) * s) as i32,
            ((y - self.slice.y.0) / (self.slice.y.1 - self.slice.y.0) * s) as i32,
        )
    }

    fn scale(&self) -> f64 {
        f64::from(MAP_PX) / (self.slice.x.1 - self.slice.x.0)
    }

    fn draw_on<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
    ) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
        root.fill(&WHITE)?;
        let (title, rest) = root.split_vertically(TITLE_PX);
        title.draw(&Text::new(
            self.title.clone(),
            (12, 14),
            ("sans-serif", 20).into_font(),
        ))?;
        let (map, legend) = rest.split_horizontally(MAP_PX);
        // Cells.
        let g = self.grid;
        let cell = f64::from(MAP_PX) / g as f64;
        for j in 0..g {
            for i in 0..g {
                let k = j * g + i;
                let leaf = self.leaves[k];
                let boundary = (i + 1 < g && self.leaves[k + 1] != leaf)
                    || (j + 1 < g && self.leaves[k + g] != leaf);
                let colour = if boundary {
                    RGBColor(60, 60, 60)
                } else {
                    self.regions
                        .get(&leaf)
                        .and_then(|r| r.action)
                        .map_or(RGBColor(230, 230, 230), |a| {
                            light(label_colour(self.domain, a.label))
                        })
                };
                let (x0, y0) = ((i as f64 * cell) as i32, (j as f64 * cell) as i32);
                let (x1, y1) = (
                    ((i + 1) as f64 * cell) as i32,
                    ((j + 1) as f64 * cell) as i32,
                );
                map.draw(&Rectangle::new([(x0, y0), (x1, y1)], colour.filled()))?;
            }
        }
        // Obstacles.
        let walls: &[envs::geom::Rect] = match self.domain {
            Domain::Office => office::walls(),
            Domain::Transport => transport::walls(self.city),
            _ => &[],
        };
        for w in walls {
            let a = self.px(w.x0, w.y0);
            let b = self.px(w.x1, w.y1);
            map.draw(&Rectangle::new([a, b], BLACK.filled()))?;
        }
        if let Some(p) = &self.pinball {
            for poly in p.polygons() {
                let pts: Vec<(i32, i32)> = poly
                    .vertices()
                    .iter()
                    .map(|v| self.px(v[0], v[1]))
                    .collect();
                map.draw(&Polygon::new(pts, BLACK.mix(0.85).filled()))?;
            }
        }
        // Interval markers.
        let font = ("sans-serif", 13).into_font();
        let scale = self.scale();
        for r in self.regions.values() {
            let Some(a) = r.action else { continue };
            if r.cells < MIN_MARK_CELLS {
                continue;
            }
            let c = self.px(r.cx, r.cy);
            let dir = move_axis(self.domain, a.label);
            let colour = RGBColor(20, 20, 20);
            match dir {
                Some((ux, uy)) if a.n >= 1 => {
                    let (lo, hi) = (f64::from(a.lo[0]), f64::from(a.hi[0]));
                    // Signed interval [lo, hi): magnitudes [a, b) and the direction's sign.
                    let (sign, near, far) = if hi <= 0.0 {
                        (-1.0, -hi, -lo)
                    } else {
                        (1.0, lo.max(0.0), hi)
                    };
                    let at = |d: f64| {
                        (
                            c.0 + (sign * ux * d * scale) as i32,
                            c.1 + (sign * uy * d * scale) as i32,
                        )
                    };
                    map.draw(&Circle::new(c, 3, colour.filled()))?;
                    map.draw(&PathElement::new(vec![c, at(near)], colour.stroke_width(3)))?;
                    // Dotted: short dashes over [near, far).
                    let steps = math::ceil((far - near) * scale / 4.0) as usize;
                    for s in (0..steps).step_by(2) {
                        let d0 = near + (far - near) * s as f64 / steps as f64;
                        let d1 = near + (far - near) * ((s + 1) as f64 / steps as f64).min(1.0);
                        map.draw(&PathElement::new(
                            vec![at(d0), at(d1)],
                            colour.stroke_width(2),
                        ))?;
                    }
                    // Arrow head at the far end.
                    let tip = at(far);
                    let (px, py) = (-uy, ux);
                    let back = |d: f64, off: f64| {
                        (
                            tip.0 - (sign * ux * d) as i32 + (px * off) as i32,
                            tip.1 - (sign * uy * d) as i32 + (py * off) as i32,
                        )
                    };
                    map.draw(&Polygon::new(
                        vec![tip, back(7.0, 4.0), back(7.0, -4.0)],
                        colour.filled(),
                    ))?;
                }
                _ => {
                    let name = self.domain.action_name(a.label);
                    let params: Vec<String> = (0..usize::from(a.n))
                        .map(|j| format!("[{:.2}, {:.2})", a.lo[j], a.hi[j]))
                        .collect();
                    let text = if params.is_empty() {
                        name.to_string()
                    } else {
                        format!("{name} {}", params.join(" "))
                    };
                    // On a white box, so that the text stays readable over obstacles.
                    let w = (6 * text.chars().count()) as i32;
                    map.draw(&Rectangle::new(
                        [(c.0 + 3, c.1 - 8), (c.0 + 9 + w, c.1 + 9)],
                        WHITE.mix(0.8).filled(),
                    ))?;
                    map.draw(&Circle::new(c, 3, colour.filled()))?;
                    map.draw(&Text::new(
                        text,
                        (c.0 + 6, c.1 - 6),
                        font.clone().color(&colour),
                    ))?;
                }
            }
        }
        // Objects.
        let mut objects: Vec<(&str, [f64; 2], RGBColor)> = Vec::new();
        match self.domain {
            Domain::Office => {
                objects.push(("coffee", office::COFFEE, RGBColor(120, 60, 0)));
                objects.push(("mail", office::MAIL, RGBColor(0, 90, 160)));
                objects.push(("office", office::OFFICE, RGBColor(200, 0, 0)));
                objects.push(("start", office::START, RGBColor(0, 130, 0)));
            }
            Domain::Transport => {
                for a in transport::airports(self.city) {
                    objects.push(("airport", *a, RGBColor(90, 0, 140)));
                }
                if self.city == transport::PACKAGE_CITY {
                    objects.push(("package", transport::PACKAGE, RGBColor(0, 90, 200)));
                }
                if self.city == transport::DESTINATION_CITY {
                    objects.push(("destination", transport::DESTINATION, RGBColor(200, 0, 0)));
                }
                if self.city == transport::START_CITY {
                    objects.push(("start", transport::START, RGBColor(0, 130, 0)));
                }
            }
            _ => {}
        }
        let bold = ("sans-serif", 15).into_font();
        for (name, p, colour) in &objects {
            let c = self.px(p[0], p[1]);
            map.draw(&Circle::new(c, 7, colour.filled()))?;
            map.draw(&Circle::new(c, 7, WHITE.stroke_width(2)))?;
            // Names of objects near the right edge go to their left.
            let x = if p[0] > self.slice.x.0 + 0.8 * (self.slice.x.1 - self.slice.x.0) {
                c.0 - 10 - 9 * name.len() as i32
            } else {
                c.0 + 9
            };
            map.draw(&Text::new(
                name.to_string(),
                (x, c.1 + 4),
                bold.clone().color(colour),
            ))?;
        }
        if let Some(p) = &self.pinball {
            let (x, y, r) = p.target();
            let c = self.px(x, y);
            let rp = ((r * self.scale()) as u32).max(4);
            map.draw(&Circle::new(c, rp, RGBColor(220, 0, 0).filled()))?;
            map.draw(&Text::new(
                "target",
                (c.0 - 22, c.1 - rp as i32 - 20),
                bold.clone().color(&RGBColor(220, 0, 0)),
            ))?;
            let [sx, sy] = p.config().start;
            let c = self.px(sx, sy);
            map.draw(&Circle::new(c, 6, RGBColor(0, 130, 0).filled()))?;
            map.draw(&Text::new(
                "start",
                (c.0 + 8, c.1 + 4),
                bold.clone().color(&RGBColor(0, 130, 0)),
            ))?;
        }
        // Legend.
        let lfont = ("sans-serif", 16).into_font();
        let mut y = 20;
        legend.draw(&Text::new("greedy action", (16, y), lfont.clone()))?;
        y += 28;
        for l in 0..self.n_labels {
            let l = l as u8;
            legend.draw(&Rectangle::new(
                [(16, y), (40, y + 18)],
                light(label_colour(self.domain, l)).filled(),
            ))?;
            legend.draw(&Rectangle::new(
                [(16, y), (40, y + 18)],
                BLACK.stroke_width(1),
            ))?;
            legend.draw(&Text::new(
                legend_label(self.domain, l),
                (50, y + 2),
                lfont.clone(),
            ))?;
            y += 26;
        }
        y += 12;
        legend.draw(&Rectangle::new(
            [(16, y + 7), (40, y + 10)],
            RGBColor(60, 60, 60).filled(),
        ))?;
        legend.draw(&Text::new("region boundary", (50, y), lfont.clone()))?;
        y += 26;
        legend.draw(&Rectangle::new([(16, y), (40, y + 18)], BLACK.filled()))?;
        legend.draw(&Text::new("wall / obstacle", (50, y + 2), lfont.clone()))?;
        y += 40;
        let small = ("sans-serif", 13).into_font();
        let notes: &[&str] = match self.domain {
            Domain::Office | Domain::Transport => &[
                "From a region's centre:",
                "solid = lower bound |a| of the",
                "move interval, dotted = width",
                "b − a, at map scale (Fig. 1).",
                "s0 points right, s1 down;",
                "labels name the direction on",
                "the map, the reference's",
                "names in parentheses.",
            ],
            _ => &["Marker: greedy action and", "its parameter interval."],
        };
        for n in notes {
            legend.draw(&Text::new(n.to_string(), (16, y), small.clone()))?;
            y += 18;
        }
        legend.draw(&Text::new(
            format!("Markers on regions ≥ {MIN_MARK_CELLS} cells."),
            (16, y + 6),
            small.clone(),
        ))?;
        Ok(())
    }
}

/// Draw the map of `RUN/trial_<trial>/policy.bin` for `args` into `args.out` (PNG).
///
/// # Errors
/// The policy cannot be read or decoded; the slice is invalid ([`slice()`]); drawing fails.
pub fn draw_map(args: &MapArgs) -> Result<MapReport, HostError> {
    plot::check_figure_dir(&args.out.with_extension("png"))?;
    if args.grid < 2 {
        return Err(HostError::Usage(format!(
            "--grid must be ≥ 2, got {}",
            args.grid
        )));
    }
    let path = output::trial_dir(&args.run, args.trial).join(POLICY_FILE);
    let bytes = fs::read(&path).map_err(|e| HostError::io("read", &path, e))?;
    let (policy, env, domain, _opts) =
        rollout::open(&bytes).map_err(|e| HostError::parse(&path, None, e.to_string()))?;
    let slice = slice(domain, &env, args)?;
    let leaves = leaf_grid(&policy, &slice, args.grid);
    let mut regions: BTreeMap<usize, Region> = BTreeMap::new();
    let g = args.grid;
    let (dx, dy) = (
        (slice.x.1 - slice.x.0) / g as f64,
        (slice.y.1 - slice.y.0) / g as f64,
    );
    for (k, &leaf) in leaves.iter().enumerate() {
        let (i, j) = (k % g, k / g);
        let r = regions.entry(leaf).or_insert_with(|| Region {
            cells: 0,
            cx: 0.0,
            cy: 0.0,
            action: policy.leaf_action(leaf),
        });
        r.cells += 1;
        r.cx += slice.x.0 + (i as f64 + 0.5) * dx;
        r.cy += slice.y.0 + (j as f64 + 0.5) * dy;
    }
    for r in regions.values_mut() {
        r.cx /= r.cells as f64;
        r.cy /= r.cells as f64;
    }
    let marked = regions
        .values()
        .filter(|r| r.action.is_some() && r.cells >= MIN_MARK_CELLS)
        .count();
    let pinball = match domain {
        Domain::Pinball => Some(
            Pinball::new(PinballConfig::default())
                .map_err(|e| HostError::Usage(format!("pinball geometry: {e}")))?,
        ),
        _ => None,
    };
    let run_name = args.run.file_name().map_or_else(
        || args.run.display().to_string(),
        |n| n.to_string_lossy().into(),
    );
    let fig = MapFigure {
        domain,
        title: format!(
            "{run_name}, trial {}: {} — {} of {} abstract states on this slice",
            args.trial,
            slice.text,
            regions.len(),
            policy.num_leaves()
        ),
        slice: &slice,
        grid: g,
        leaves: &leaves,
        regions: &regions,
        n_labels: policy.n_labels(),
        pinball,
        city: args.city,
    };
    plot::register_font();
    let out = args.out.with_extension("png");
    {
        let root =
            BitMapBackend::new(&out, (MAP_PX + LEGEND_PX, MAP_PX + TITLE_PX)).into_drawing_area();
        fig.draw_on(&root)
            .and_then(|()| root.present())
            .map_err(|e| HostError::Plot {
                path: out.clone(),
                message: plot::backend_message(&e),
            })?;
    }
    Ok(MapReport {
        path: out,
        domain,
        regions: regions.len(),
        total_leaves: policy.num_leaves(),
        marked,
        slice,
    })
}

/// Run `pearl map`: draw the map and print the region count.
///
/// # Errors
/// See [`draw_map`].
pub fn run(args: &MapArgs) -> Result<MapReport, HostError> {
    let r = draw_map(args)?;
    println!(
        "wrote {}: {} regions (distinct leaves on the {}×{} grid of {}), {} leaves in the policy",
        r.path.display(),
        r.regions,
        args.grid,
        args.grid,
        r.slice.text,
        r.total_leaves
    );
    Ok(r)
}

/// `true` if `path` has a PNG signature (for callers and tests).
pub fn is_png(path: &Path) -> bool {
    fs::read(path).is_ok_and(|b| b.starts_with(b"\x89PNG\r\n\x1a\n"))
}
