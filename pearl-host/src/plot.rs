//! Figures: learning curves of one or more runs, mean ± standard deviation over trials.
//!
//! Three panels (paper "Metrics"): the training return as the mean of each block of 100
//! episodes, the greedy success rate at every evaluation, and the number of abstract states at
//! each block's end (the blocks of [`crate::compact`], so a compact copy draws the same curves).
//! Each run is one colour: its mean as a line, ± one (population) standard deviation over trials
//! as a band, clipped to the metric's range (success rates to [0, 1], abstract states to ≥ 0);
//! the legend gives each run's number of trials and the figure's title says what the band is.
//! Written as PNG and SVG with plotters, with DejaVu Sans embedded in the binary
//! (`pearl-host/assets/DejaVuSans.ttf`), so no system font is needed.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::cli::PlotArgs;
use crate::compact;
use crate::error::HostError;
use crate::output::{self, Experiment};

/// The embedded font (DejaVu Sans 2.37, Bitstream Vera license: `assets/DejaVuSans-LICENSE.txt`).
const FONT: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");

/// Episodes per point of the training-return and abstract-states curves.
pub const RETURN_WINDOW: usize = crate::compact::BLOCK;

/// The range of a success rate; its bands are clipped to it.
pub const SUCCESS_RANGE: (f64, f64) = (0.0, 1.0);
/// The range of a count (abstract states); its bands are clipped to it.
pub const COUNT_RANGE: (f64, f64) = (0.0, f64::INFINITY);
/// The range of a return: unbounded.
pub const RETURN_RANGE: (f64, f64) = (f64::NEG_INFINITY, f64::INFINITY);

/// The title of a figure of curves over `n` trials (`None`: the curves differ in trials, the
/// legend says how many each has): what the lines and bands are.
pub fn band_caption(n: Option<usize>) -> String {
    match n {
        Some(n) => format!("mean ± 1 standard deviation over {n} trials"),
        None => "mean ± 1 standard deviation over the trials (n per curve in the legend)".into(),
    }
}

/// At most this many points per drawn curve (longer curves are thinned evenly).
const MAX_POINTS: usize = 1000;

/// Colours of the curves (matplotlib's tab10).
pub const COLOURS: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];

/// A curve: x values, mean and standard deviation over trials at each x.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Band {
    /// The x values (episodes).
    pub x: Vec<f64>,
    /// The mean over trials.
    pub mean: Vec<f64>,
    /// The population standard deviation over trials.
    pub std: Vec<f64>,
}

/// One run (possibly several shard directories): its label and its three curves.
#[derive(Clone, Debug, PartialEq)]
pub struct Series {
    /// The legend label.
    pub label: String,
    /// Number of trials in the curves.
    pub n_trials: usize,
    /// Training return, mean per block of 100 episodes (x: the block's last episode).
    pub ret: Band,
    /// Greedy success rate at each evaluation.
    pub success: Band,
    /// Abstract states at the end of each block of 100 episodes.
    pub states: Band,
}

impl Band {
    /// The lower and upper edges of the band, mean ∓ std, clipped to `range` (`lo`, `hi`):
    /// what [`draw_panel`] fills.
    pub fn edges(&self, range: (f64, f64)) -> (Vec<f64>, Vec<f64>) {
        let clip = |y: f64| y.max(range.0).min(range.1);
        let lower = self
            .mean
            .iter()
            .zip(&self.std)
            .map(|(m, s)| clip(m - s))
            .collect();
        let upper = self
            .mean
            .iter()
            .zip(&self.std)
            .map(|(m, s)| clip(m + s))
            .collect();
        (lower, upper)
    }
}

/// Mean and standard deviation over `rows` (one per trial) at each index, up to the shortest
/// row's length.
pub fn band(x: &[f64], rows: &[Vec<f64>]) -> Band {
    let n = rows.iter().map(Vec::len).min().unwrap_or(0).min(x.len());
    let mut b = Band {
        x: x[..n].to_vec(),
        mean: Vec::with_capacity(n),
        std: Vec::with_capacity(n),
    };
    let mut column = Vec::with_capacity(rows.len());
    for i in 0..n {
        column.clear();
        column.extend(rows.iter().map(|r| r[i]));
        let (m, s) = output::mean_std(&column).unwrap_or((f64::NAN, f64::NAN));
        b.mean.push(m);
        b.std.push(s);
    }
    b
}

/// Split a `pearl plot` argument into its label and directories: `[LABEL=]DIR[,DIR...]`.
pub fn parse_run_arg(arg: &str) -> (Option<String>, Vec<PathBuf>) {
    let (label, dirs) = match arg.split_once('=') {
        Some((l, d)) if !l.is_empty() && !l.contains(['/', ',']) => (Some(l.to_string()), d),
        _ => (None, arg),
    };
    let dirs = dirs
        .split(',')
        .filter(|d| !d.is_empty())
        .map(PathBuf::from)
        .collect();
    (label, dirs)
}

impl Series {
    /// Load the curves of the run in `dirs` (shards of one experiment, merged by trial index).
    ///
    /// # Errors
    /// See [`Experiment::open`]; a trial's CSV file is missing or malformed.
    pub fn load(label: Option<String>, dirs: &[PathBuf]) -> Result<Self, HostError> {
        let exp = Experiment::open(dirs)?;
        let mut returns = Vec::new();
        let mut states = Vec::new();
        let mut success = Vec::new();
        let mut eval_x: Option<Vec<f64>> = None;
        let mut ep_x: Option<Vec<f64>> = None;
        for (_, tdir) in &exp.trials {
            let blocks = compact::read_trial_curve(tdir)?;
            let evals = output::read_evals(&tdir.join(output::EVAL_FILE))?;
            returns.push(blocks.iter().map(|b| b.return_mean).collect());
            states.push(
                blocks
                    .iter()
                    .map(|b| f64::from(b.abstract_states))
                    .collect(),
            );
            success.push(evals.iter().map(|e| e.success_rate).collect());
            let ex: Vec<f64> = blocks.iter().map(|b| f64::from(b.episode)).collect();
            if ep_x.as_ref().is_none_or(|x| ex.len() > x.len()) {
                ep_x = Some(ex);
            }
            let vx: Vec<f64> = evals.iter().map(|e| f64::from(e.episode)).collect();
            if eval_x.as_ref().is_none_or(|x| vx.len() > x.len()) {
                eval_x = Some(vx);
            }
        }
        let ep_x = ep_x.unwrap_or_default();
        let eval_x = eval_x.unwrap_or_default();
        let label = label.unwrap_or_else(|| {
            let first = exp
                .dirs
                .first()
                .and_then(|d| d.file_name())
                .map_or_else(|| "run".into(), |n| n.to_string_lossy().into_owned());
            if exp.dirs.len() > 1 {
                format!("{first} (+{} shards)", exp.dirs.len() - 1)
            } else {
                first
            }
        });
        Ok(Series {
            label: format!("{label} (n={})", exp.trials.len()),
            n_trials: exp.trials.len(),
            ret: band(&ep_x, &returns),
            success: band(&eval_x, &success),
            states: band(&ep_x, &states),
        })
    }
}

fn font() {
    static ONCE: OnceLock<bool> = OnceLock::new();
    ONCE.get_or_init(|| {
        plotters::style::register_font("sans-serif", FontStyle::Normal, FONT).is_ok()
    });
}

/// Indices of at most [`MAX_POINTS`] evenly spread points of `n`, always with the last.
fn thin(n: usize) -> Vec<usize> {
    if n <= MAX_POINTS {
        return (0..n).collect();
    }
    let step = n.div_ceil(MAX_POINTS);
    let mut idx: Vec<usize> = (0..n).step_by(step).collect();
    if idx.last() != Some(&(n - 1)) {
        idx.push(n - 1);
    }
    idx
}

type Panel<'a> = (&'a str, &'a str, fn(&Series) -> &Band, (f64, f64));

/// Register the embedded font as plotters' `"sans-serif"` (once per process; later calls do
/// nothing). Every figure of pearl calls it before drawing text.
pub fn register_font() {
    font();
}

/// Colour `i` of the curve palette (matplotlib's tab10, cycling).
pub fn colour(i: usize) -> RGBColor {
    COLOURS[i % COLOURS.len()]
}

/// `c` mixed with white: shade 0 is `c` itself, and each further shade moves 40 % of the
/// remaining way towards white (shade 1: 40 % white, 2: 64 %, …), so the shades of one colour
/// stay apart from each other and keep its hue.
pub fn tint(c: RGBColor, shade: usize) -> RGBColor {
    let keep = 0.6f64.powi(i32::try_from(shade).unwrap_or(i32::MAX));
    let mix = |x: u8| (255.0 - (255.0 - f64::from(x)) * keep).round() as u8;
    RGBColor(mix(c.0), mix(c.1), mix(c.2))
}

/// One curve of a [`draw_panel`]: a legend label, a band, the metric's range and its colour.
#[derive(Clone, Copy, Debug)]
pub struct Curve<'a> {
    /// The legend label.
    pub label: &'a str,
    /// Mean ± std to draw.
    pub band: &'a Band,
    /// The metric's range ([`SUCCESS_RANGE`], [`COUNT_RANGE`], [`RETURN_RANGE`]): the band is
    /// clipped to it.
    pub range: (f64, f64),
    /// Line and band colour.
    pub colour: RGBColor,
}

/// Draw one panel of learning curves into `area`: each curve's mean as a line and ± one
/// standard deviation as a band clipped to the curve's range ([`Band::edges`]), x from 0 to
/// `x_max` (episodes). `unit_y` fixes the y range
/// to [−0.02, 1.02] (success rates); otherwise it covers every band with 5 % padding. With
/// `legend`, the curves' labels are drawn in the lower right corner. A panel without curves
/// says "no runs".
///
/// # Errors
/// The backend's drawing errors.
pub fn draw_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    title: &str,
    ylabel: &str,
    curves: &[Curve<'_>],
    x_max: f64,
    unit_y: bool,
    legend: bool,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    let mut y_min = f64::INFINITY;
    let mut y_max = f64::NEG_INFINITY;
    for c in curves {
        let b = c.band;
        let (lower, upper) = b.edges(c.range);
        for i in 0..b.x.len() {
            if b.mean[i].is_finite() {
                y_min = y_min.min(lower[i]);
                y_max = y_max.max(upper[i]);
            }
        }
    }
    if unit_y || !y_min.is_finite() || !y_max.is_finite() {
        (y_min, y_max) = (0.0, 1.0);
    }
    if y_max - y_min < 1e-9 {
        y_min -= 1.0;
        y_max += 1.0;
    }
    let pad = 0.05 * (y_max - y_min);
    let (y_lo, y_hi) = if unit_y {
        (-0.02, 1.02)
    } else {
        (y_min - pad, y_max + pad)
    };
    let mut chart = ChartBuilder::on(area)
        .caption(title, ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(45)
        .y_label_area_size(65)
        .build_cartesian_2d(0f64..x_max, y_lo..y_hi)?;
    let y_fmt = |y: &f64| {
        if y_hi - y_lo >= 20.0 {
            format!("{y:.0}")
        } else {
            format!("{y:.2}")
        }
    };
    chart
        .configure_mesh()
        .x_label_formatter(&|x| format!("{x:.0}"))
        .y_label_formatter(&y_fmt)
        .x_desc("episode")
        .y_desc(ylabel)
        .label_style(("sans-serif", 14))
        .axis_desc_style(("sans-serif", 16))
        .light_line_style(WHITE.mix(0.0))
        .draw()?;
    if curves.is_empty() {
        chart.draw_series(std::iter::once(Text::new(
            "no runs",
            (0.4 * x_max, 0.5 * (y_lo + y_hi)),
            ("sans-serif", 20).into_font().color(&BLACK.mix(0.6)),
        )))?;
    }
    for c in curves {
        let colour = c.colour;
        let b = c.band;
        let idx: Vec<usize> = thin(b.x.len())
            .into_iter()
            .filter(|&j| b.mean[j].is_finite())
            .collect();
        if idx.is_empty() {
            continue;
        }
        let (lower, upper) = b.edges(c.range);
        let mut outline: Vec<(f64, f64)> = idx.iter().map(|&j| (b.x[j], upper[j])).collect();
        outline.extend(idx.iter().rev().map(|&j| (b.x[j], lower[j])));
        chart.draw_series(std::iter::once(Polygon::new(
            outline,
            colour.mix(0.2).filled(),
        )))?;
        let line = chart.draw_series(LineSeries::new(
            idx.iter().map(|&j| (b.x[j], b.mean[j])),
            colour.stroke_width(2),
        ))?;
        if legend {
            line.label(c.label.to_string()).legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(3))
            });
        }
    }
    if legend && !curves.is_empty() {
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::LowerRight)
            .label_font(("sans-serif", 14))
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK.mix(0.5))
            .draw()?;
    }
    Ok(())
}

/// A figure that can be drawn on any plotters backend (so one drawing code gives the PNG and
/// the SVG, see [`render`]).
pub trait Figure {
    /// Draw the figure on `root` (the whole canvas).
    ///
    /// # Errors
    /// The backend's drawing errors.
    fn draw_on<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
    ) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>>;
}

/// Draw `fig` into `stem.png` and `stem.svg` (any extension of `stem` is replaced), `size`
/// pixels, with the embedded font.
///
/// # Errors
/// [`HostError::Plot`] when the backend fails (e.g. the directory is not writable).
pub fn render<F: Figure>(fig: &F, stem: &Path, size: (u32, u32)) -> Result<(), HostError> {
    font();
    let png = stem.with_extension("png");
    let svg = stem.with_extension("svg");
    let plot_err = |path: &Path, e: String| HostError::Plot {
        path: path.to_path_buf(),
        message: e,
    };
    check_figure_dir(&png)?;
    {
        let root = BitMapBackend::new(&png, size).into_drawing_area();
        fig.draw_on(&root)
            .and_then(|()| root.present())
            .map_err(|e| plot_err(&png, backend_message(&e)))?;
    }
    {
        let root = SVGBackend::new(&svg, size).into_drawing_area();
        fig.draw_on(&root)
            .and_then(|()| root.present())
            .map_err(|e| plot_err(&svg, backend_message(&e)))?;
    }
    Ok(())
}

/// Checks, before drawing, that the directory of the figure file `path` exists.
///
/// # Errors
/// [`HostError::Plot`] naming the path and what to do.
pub fn check_figure_dir(path: &Path) -> Result<(), HostError> {
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    if dir.is_dir() {
        Ok(())
    } else {
        Err(HostError::Plot {
            path: path.to_path_buf(),
            message: format!(
                "the directory {} does not exist; create it first or choose another path",
                dir.display()
            ),
        })
    }
}

/// A plotting backend's error as a sentence: the operating system's message for an I/O
/// error (with what to do), never the backend's debug structures.
pub fn backend_message<E>(e: &DrawingAreaErrorKind<E>) -> String
where
    E: std::error::Error + Send + Sync + 'static,
{
    use plotters_backend::DrawingErrorKind;
    fn io_text(e: &std::io::Error) -> String {
        let hint = match e.kind() {
            std::io::ErrorKind::NotFound => {
                "; its directory does not exist: create it first or choose another path"
            }
            std::io::ErrorKind::PermissionDenied => {
                "; choose a path you can write to, or change its permissions"
            }
            std::io::ErrorKind::IsADirectory => "; give a file name, not a directory",
            _ => "",
        };
        format!("{e}{hint}")
    }
    match e {
        DrawingAreaErrorKind::BackendError(DrawingErrorKind::DrawingError(inner)) => {
            let any = inner as &dyn std::any::Any;
            if let Some(io) = any.downcast_ref::<std::io::Error>() {
                return io_text(io);
            }
            match any.downcast_ref::<plotters_bitmap::BitMapBackendError>() {
                Some(plotters_bitmap::BitMapBackendError::IOError(io)) => io_text(io),
                Some(plotters_bitmap::BitMapBackendError::ImageError(img)) => {
                    match std::error::Error::source(img)
                        .and_then(|s| s.downcast_ref::<std::io::Error>())
                    {
                        Some(io) => io_text(io),
                        None => format!("cannot encode the image: {img}"),
                    }
                }
                Some(plotters_bitmap::BitMapBackendError::InvalidBuffer) => {
                    "the image buffer has the wrong size".to_string()
                }
                _ => inner.to_string(),
            }
        }
        DrawingAreaErrorKind::BackendError(DrawingErrorKind::FontError(f)) => {
            format!("font: {f}")
        }
        other => other.to_string(),
    }
}

/// The three-panel figure of `pearl plot`.
struct SeriesFigure<'a>(&'a [Series]);

impl Figure for SeriesFigure<'_> {
    fn draw_on<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
    ) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
        draw_on(root, self.0)
    }
}

fn draw_on<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    series: &[Series],
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    root.fill(&WHITE)?;
    let first = series.first().map(|s| s.n_trials);
    let same = series.iter().all(|s| Some(s.n_trials) == first);
    let root = root.titled(&band_caption(first.filter(|_| same)), ("sans-serif", 20))?;
    let panels: [Panel; 3] = [
        (
            "Training return (mean per 100-episode block)",
            "return",
            |s| &s.ret,
            RETURN_RANGE,
        ),
        (
            "Greedy success rate",
            "success rate",
            |s| &s.success,
            SUCCESS_RANGE,
        ),
        (
            "Abstract states (at each block's end)",
            "abstract states",
            |s| &s.states,
            COUNT_RANGE,
        ),
    ];
    let areas = root.split_evenly((1, 3));
    // One x range for the three panels: the longest run.
    let x_max = series
        .iter()
        .flat_map(|s| [&s.ret, &s.success, &s.states])
        .flat_map(|b| b.x.iter().copied())
        .fold(1.0f64, f64::max);
    // The legend goes where there is a curve: the success panel, else the return panel.
    let legend = if series.iter().any(|s| !s.success.x.is_empty()) {
        1
    } else {
        0
    };
    for (p, ((title, ylabel, get, range), area)) in panels.iter().zip(areas.iter()).enumerate() {
        let curves: Vec<Curve<'_>> = series
            .iter()
            .enumerate()
            .map(|(i, s)| Curve {
                label: &s.label,
                band: get(s),
                range: *range,
                colour: colour(i),
            })
            .collect();
        draw_panel(area, title, ylabel, &curves, x_max, p == 1, p == legend)?;
    }
    Ok(())
}

/// Draw `series` into `stem.png` (1800×560) and `stem.svg` (any extension of `stem` is
/// replaced).
///
/// # Errors
/// [`HostError::Plot`] when the backend fails (e.g. the directory is not writable).
pub fn draw(series: &[Series], stem: &Path) -> Result<(), HostError> {
    render(&SeriesFigure(series), stem, (1800, 560))
}

/// Run `pearl plot`.
///
/// # Errors
/// A run cannot be loaded, or drawing fails.
pub fn run(args: &PlotArgs) -> Result<PathBuf, HostError> {
    let mut series = Vec::new();
    let mut first_dir = None;
    for arg in &args.runs {
        let (label, dirs) = parse_run_arg(arg);
        if dirs.is_empty() {
            return Err(HostError::Usage(format!("`{arg}` names no directory")));
        }
        if first_dir.is_none() {
            first_dir = dirs.first().cloned();
        }
        series.push(Series::load(label, &dirs)?);
    }
    let stem = match (&args.out, series.len(), first_dir) {
        (Some(out), _, _) => out.clone(),
        (None, 1, Some(dir)) => dir.join("plot"),
        _ => PathBuf::from("pearl-plot"),
    };
    draw(&series, &stem)?;
    println!(
        "wrote {} and {}",
        stem.with_extension("png").display(),
        stem.with_extension("svg").display()
    );
    Ok(stem)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tints_keep_the_colour_at_shade_0_and_move_towards_white() {
        let c = colour(0);
        assert_eq!(tint(c, 0), c);
        assert_eq!(tint(RGBColor(0, 0, 0), 1), RGBColor(102, 102, 102));
        assert_eq!(tint(RGBColor(0, 0, 0), 2), RGBColor(163, 163, 163));
        assert_eq!(tint(RGBColor(255, 255, 255), 3), RGBColor(255, 255, 255));
        // No tint of a palette colour is another palette colour.
        for i in 0..COLOURS.len() {
            for shade in 1..4 {
                assert!(!COLOURS.contains(&tint(colour(i), shade)), "{i} {shade}");
            }
        }
    }

    #[test]
    fn band_edges_are_clipped_to_the_range() {
        let b = Band {
            x: vec![100.0, 200.0, 300.0],
            mean: vec![0.1, 0.5, 0.95],
            std: vec![0.3, 0.2, 0.1],
        };
        let (lo, hi) = b.edges(SUCCESS_RANGE);
        assert_eq!(lo, vec![0.0, 0.3, 0.85]);
        assert_eq!(hi[0], 0.1 + 0.3);
        assert_eq!(hi[1], 0.5 + 0.2);
        assert_eq!(hi[2], 1.0);
        let (lo, _) = b.edges(COUNT_RANGE);
        assert_eq!(lo[0], 0.0);
        let (lo, hi) = b.edges(RETURN_RANGE);
        assert_eq!(lo[0], 0.1 - 0.3);
        assert!(lo[0] < 0.0);
        assert_eq!(hi[2], 0.95 + 0.1);
    }

    #[test]
    fn band_truncates_to_shortest() {
        let b = band(&[1.0, 2.0, 3.0], &[vec![0.0, 2.0, 4.0], vec![2.0, 4.0]]);
        assert_eq!(b.x, vec![1.0, 2.0]);
        assert_eq!(b.mean, vec![1.0, 3.0]);
        assert_eq!(b.std, vec![1.0, 1.0]);
    }

    #[test]
    fn run_args() {
        assert_eq!(parse_run_arg("a/b"), (None, vec![PathBuf::from("a/b")]));
        assert_eq!(
            parse_run_arg("U=a,b"),
            (
                Some("U".into()),
                vec![PathBuf::from("a"), PathBuf::from("b")]
            )
        );
        assert_eq!(parse_run_arg("x/y=z").0, None);
    }

    #[test]
    fn thinning_keeps_ends() {
        let t = thin(5000);
        assert!(t.len() <= MAX_POINTS + 1);
        assert_eq!(t.first(), Some(&0));
        assert_eq!(t.last(), Some(&4999));
    }
}
