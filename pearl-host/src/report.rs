//! `pearl report`: the paper's results section from finished run directories — a Markdown
//! report (`OUT/README.md`) with the learning-curve figure (paper Fig. "result_supp"), the β
//! ablation figure (Fig. "results_ablation"), the final abstraction sizes beside the paper's
//! table "Abstraction sizes" (`tab:abstraction_sizes`), the wall time per trial beside the
//! paper's "Runtime comparison" (`tab:runtimes`), and the episodes needed to reach greedy
//! success 0.5 and 0.9.
//!
//! Run directories are grouped by `(domain, variant, beta_mode)` as read from their
//! `config.toml`; the directories of one group are shards of one experiment and are merged by
//! trial index with [`Experiment::open`] (which refuses shards whose configurations differ).
//! Whatever is missing — a domain without runs, an ablation not run — is said in the report,
//! never filled in.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::fs;
use std::path::{Path, PathBuf};

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::cli::ReportArgs;
use crate::config::{BetaMode, Domain, Variant};
use crate::error::HostError;
use crate::output::{self, Experiment};
use crate::plot::{self, Curve, Figure, Series};
use crate::trial::EvalRecord;

/// The paper's table "Abstraction sizes across domains and PEARL-flexible variants"
/// (`tab:abstraction_sizes`, appendix "Additional Evaluations"): per domain the final
/// abstraction size of PEARL-flexible with β annealed from TD to V, TD only (β = 1) and V only
/// (β = 0). The paper does not say whether the size counts abstract states or abstract actions;
/// the report puts it beside the abstract states.
pub const PAPER_ABSTRACTION_SIZES: [(Domain, [u32; 3]); 4] = [
    (Domain::Office, [480, 475, 232]),
    (Domain::Pinball, [1768, 1752, 1102]),
    (Domain::Transport, [254, 248, 196]),
    (Domain::Soccer, [544, 532, 521]),
];

/// The paper's table "Runtime comparison across methods" (`tab:runtimes`): time in seconds of
/// PEARL-flexible, PEARL-uniform, MP-DQN and HyAR per domain (the baselines as printed, with
/// their "> " bounds). The paper does not say whether a time is per trial or for all 50 trials,
/// nor on which CPU.
pub const PAPER_RUNTIMES: [(Domain, f64, f64, &str, &str); 4] = [
    (Domain::Office, 3411.12, 3764.67, "> 345600.0", "> 345600.0"),
    (Domain::Pinball, 7851.85, 6558.59, "> 345600.0", "335715.66"),
    (
        Domain::Transport,
        2691.96,
        2943.12,
        "> 345600.0",
        "> 345600.0",
    ),
    (Domain::Soccer, 1354.66, 4090.35, "17844.40", "155729.82"),
];

/// The number of trials of the paper's experiments.
pub const PAPER_TRIALS: usize = 50;

/// The greedy success rates whose first crossing the report tabulates.
pub const SUCCESS_THRESHOLDS: [f64; 2] = [0.5, 0.9];

/// The identity of an experiment in the report.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct GroupKey {
    /// The domain.
    pub domain: Domain,
    /// The variant.
    pub variant: Variant,
    /// How β evolves (the ablation).
    pub beta: BetaMode,
}

fn domain_rank(d: Domain) -> usize {
    Domain::ALL
        .iter()
        .position(|x| *x == d)
        .unwrap_or(usize::MAX)
}

fn beta_rank(b: BetaMode) -> usize {
    match b {
        BetaMode::TdToV => 0,
        BetaMode::Td => 1,
        BetaMode::V => 2,
    }
}

fn variant_rank(v: Variant) -> usize {
    match v {
        Variant::Flexible => 0,
        Variant::Uniform => 1,
    }
}

impl GroupKey {
    /// Sort key: paper order of domains, then β (TD-to-V, TD, V), then flexible before uniform.
    fn rank(&self) -> (usize, usize, usize) {
        (
            domain_rank(self.domain),
            beta_rank(self.beta),
            variant_rank(self.variant),
        )
    }
}

impl PartialOrd for GroupKey {
    fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}

impl Ord for GroupKey {
    fn cmp(&self, other: &Self) -> std::cmp::Ordering {
        self.rank().cmp(&other.rank())
    }
}

/// The paper's name of a β setting (Fig. "results_ablation": TD+V, TD, V; table "Abstraction
/// sizes": TD-to-V, TD, V).
pub fn beta_name(b: BetaMode) -> &'static str {
    match b {
        BetaMode::TdToV => "TD-to-V",
        BetaMode::Td => "TD",
        BetaMode::V => "V",
    }
}

impl GroupKey {
    /// `office flexible TD-to-V`.
    pub fn name(&self) -> String {
        format!("{} {} {}", self.domain, self.variant, beta_name(self.beta))
    }
}

/// Mean, population standard deviation and count of a statistic over trials.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Stat {
    /// Mean.
    pub mean: f64,
    /// Population standard deviation (ddof = 0, as [`output::mean_std`]).
    pub std: f64,
    /// How many values.
    pub n: usize,
}

impl Stat {
    /// The statistic of `xs`, `None` when empty.
    pub fn of(xs: &[f64]) -> Option<Stat> {
        output::mean_std(xs).map(|(mean, std)| Stat {
            mean,
            std,
            n: xs.len(),
        })
    }
}

/// How many trials reached a greedy success rate, and when.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Reach {
    /// The success rate threshold.
    pub threshold: f64,
    /// Episodes (the evaluation's episode number) at the first evaluation with success rate
    /// ≥ threshold, over the trials that reach it.
    pub episodes: Option<Stat>,
    /// Trials that reach it.
    pub reached: usize,
    /// Trials in the group.
    pub trials: usize,
}

/// One experiment of the report: its key, directories, curves and statistics over trials.
#[derive(Clone, Debug)]
pub struct Group {
    /// Domain, variant, β.
    pub key: GroupKey,
    /// The merged experiment.
    pub exp: Experiment,
    /// Its learning curves (mean ± std over trials).
    pub series: Series,
    /// Final abstract states (`done.json`).
    pub states: Option<Stat>,
    /// Final abstract actions.
    pub actions: Option<Stat>,
    /// Wall time per trial in seconds.
    pub wall_s: Option<Stat>,
    /// Final greedy success rate.
    pub final_success: Option<Stat>,
    /// Per [`SUCCESS_THRESHOLDS`], when it is reached.
    pub reach: Vec<Reach>,
}

/// The episode of the first evaluation in `evals` whose success rate is at least `threshold`.
pub fn episodes_to_reach(evals: &[EvalRecord], threshold: f64) -> Option<u32> {
    evals
        .iter()
        .find(|e| e.success_rate >= threshold)
        .map(|e| e.episode)
}

impl Group {
    /// Load the experiment in `dirs` (shards of one experiment).
    ///
    /// # Errors
    /// See [`Experiment::open`]; a trial's CSV file is missing or malformed.
    pub fn load(dirs: &[PathBuf]) -> Result<Group, HostError> {
        let exp = Experiment::open(dirs)?;
        let key = GroupKey {
            domain: exp.config.domain,
            variant: exp.config.variant,
            beta: exp.config.beta_mode,
        };
        let label = match key.variant {
            Variant::Flexible => format!("PEARL-flexible {}", beta_name(key.beta)),
            Variant::Uniform if key.beta == BetaMode::TdToV => "PEARL-uniform".to_string(),
            Variant::Uniform => format!("PEARL-uniform {}", beta_name(key.beta)),
        };
        let series = Series::load(Some(label), dirs)?;
        let recs: Vec<&output::DoneRecord> = exp.trials.iter().map(|(r, _)| r).collect();
        let f = |g: fn(&output::DoneRecord) -> Option<f64>| {
            Stat::of(&recs.iter().filter_map(|r| g(r)).collect::<Vec<_>>())
        };
        let mut first: Vec<Vec<f64>> = vec![Vec::new(); SUCCESS_THRESHOLDS.len()];
        for (_, tdir) in &exp.trials {
            let evals = output::read_evals(&tdir.join(output::EVAL_FILE))?;
            for (i, &t) in SUCCESS_THRESHOLDS.iter().enumerate() {
                if let Some(e) = episodes_to_reach(&evals, t) {
                    first[i].push(f64::from(e));
                }
            }
        }
        let reach = SUCCESS_THRESHOLDS
            .iter()
            .zip(&first)
            .map(|(&threshold, xs)| Reach {
                threshold,
                episodes: Stat::of(xs),
                reached: xs.len(),
                trials: exp.trials.len(),
            })
            .collect();
        Ok(Group {
            key,
            states: f(|r| Some(f64::from(r.abstract_states))),
            actions: f(|r| Some(f64::from(r.abstract_actions))),
            wall_s: f(|r| Some(r.wall_s)),
            final_success: f(|r| r.final_success),
            reach,
            exp,
            series,
        })
    }
}

/// Group run directories by `(domain, variant, beta_mode)` of their `config.toml` and load
/// each group (its directories merged as shards of one experiment).
///
/// # Errors
/// A directory is not a run directory; the directories of one group are not shards of one
/// experiment (their configurations differ in another key: the error names them); a file is
/// malformed.
pub fn load_groups(dirs: &[PathBuf]) -> Result<Vec<Group>, HostError> {
    let mut by_key: BTreeMap<GroupKey, Vec<PathBuf>> = BTreeMap::new();
    for d in dirs {
        let c = output::read_config(d)?;
        let key = GroupKey {
            domain: c.domain,
            variant: c.variant,
            beta: c.beta_mode,
        };
        by_key.entry(key).or_default().push(d.clone());
    }
    by_key.values().map(|d| Group::load(d)).collect()
}

/// The machine the report is written on: CPU model (`/proc/cpuinfo`) and logical cores.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Machine {
    /// The `model name` of `/proc/cpuinfo`, or "unknown".
    pub cpu: String,
    /// Logical processors in `/proc/cpuinfo` (or `available_parallelism`).
    pub cores: usize,
}

/// Read [`Machine`] from `/proc/cpuinfo`.
pub fn machine() -> Machine {
    let text = fs::read_to_string("/proc/cpuinfo").unwrap_or_default();
    let mut cpu = None;
    let mut cores = 0;
    for line in text.lines() {
        let Some((k, v)) = line.split_once(':') else {
            continue;
        };
        match k.trim() {
            "model name" if cpu.is_none() => cpu = Some(v.trim().to_string()),
            "processor" => cores += 1,
            _ => {}
        }
    }
    if cores == 0 {
        cores = std::thread::available_parallelism().map_or(0, usize::from);
    }
    Machine {
        cpu: cpu.unwrap_or_else(|| "unknown".into()),
        cores,
    }
}

// ------------------------------------------------------------------------------ figures

/// File stem of the learning-curve figure in the output directory.
pub const CURVES_FIGURE: &str = "learning_curves";
/// File stem of the β-ablation figure.
pub const ABLATION_FIGURE: &str = "beta_ablation";

/// A grid of panels: one column per domain, rows training return and greedy success; each
/// panel's curves are the groups listed for its domain.
struct CurvesFigure<'a> {
    title: &'a str,
    columns: Vec<(Domain, Vec<&'a Group>)>,
}

const ROWS: [(&str, &str, bool); 2] = [
    ("training return (100-ep. moving avg.)", "return", false),
    ("greedy success rate", "success rate", true),
];

impl Figure for CurvesFigure<'_> {
    fn draw_on<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
    ) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
        root.fill(&WHITE)?;
        let root = root.titled(self.title, ("sans-serif", 24))?;
        let n = self.columns.len().max(1);
        let areas = root.split_evenly((ROWS.len(), n));
        let span = |groups: &[&Group]| {
            groups
                .iter()
                .flat_map(|g| g.series.ret.x.iter().chain(&g.series.success.x))
                .copied()
                .fold(1.0f64, f64::max)
        };
        // Panels without runs get the widest x range of the figure.
        let widest = self
            .columns
            .iter()
            .map(|(_, g)| span(g))
            .fold(1.0f64, f64::max);
        for (c, (domain, groups)) in self.columns.iter().enumerate() {
            let x_max = if groups.is_empty() {
                widest
            } else {
                span(groups)
            };
            for (r, (what, ylabel, unit)) in ROWS.iter().enumerate() {
                let curves: Vec<Curve<'_>> = groups
                    .iter()
                    .map(|g| Curve {
                        label: &g.series.label,
                        band: if *unit {
                            &g.series.success
                        } else {
                            &g.series.ret
                        },
                        colour: plot::colour(curve_colour(g.key)),
                    })
                    .collect();
                let Some(area) = areas.get(r * n + c) else {
                    continue;
                };
                let title = format!("{domain}: {what}");
                plot::draw_panel(area, &title, ylabel, &curves, x_max, *unit, *unit)?;
            }
        }
        Ok(())
    }
}

/// A fixed colour per (variant, β), so that one setting has one colour in every figure.
fn curve_colour(k: GroupKey) -> usize {
    match (k.variant, k.beta) {
        (Variant::Flexible, BetaMode::TdToV) => 0,
        (Variant::Uniform, BetaMode::TdToV) => 1,
        (Variant::Flexible, BetaMode::Td) => 2,
        (Variant::Flexible, BetaMode::V) => 3,
        (Variant::Uniform, BetaMode::Td) => 4,
        (Variant::Uniform, BetaMode::V) => 5,
    }
}

// ------------------------------------------------------------------------------ Markdown

fn pm(s: Option<Stat>, digits: usize) -> String {
    match s {
        Some(s) => format!("{:.*} ± {:.*}", digits, s.mean, digits, s.std),
        None => "—".into(),
    }
}

fn find(groups: &[Group], domain: Domain, variant: Variant, beta: BetaMode) -> Option<&Group> {
    groups.iter().find(|g| {
        g.key
            == GroupKey {
                domain,
                variant,
                beta,
            }
    })
}

/// What `pearl report` wrote.
#[derive(Clone, Debug)]
pub struct ReportOutput {
    /// `OUT/README.md`.
    pub markdown: PathBuf,
    /// The figures written (PNG and SVG of each).
    pub figures: Vec<PathBuf>,
    /// The experiments of the report.
    pub groups: Vec<GroupKey>,
    /// The `(domain, variant, β)` settings of the full experiment (`scripts/sweep.sh`) that
    /// have no run.
    pub missing: Vec<GroupKey>,
}

/// The settings of the full experiment: every domain flexible and uniform, and the β
/// ablations TD and V of flexible (`scripts/sweep.sh`).
pub fn expected_groups() -> Vec<GroupKey> {
    let mut out = Vec::new();
    for domain in Domain::ALL {
        for (variant, beta) in [
            (Variant::Flexible, BetaMode::TdToV),
            (Variant::Uniform, BetaMode::TdToV),
            (Variant::Flexible, BetaMode::Td),
            (Variant::Flexible, BetaMode::V),
        ] {
            out.push(GroupKey {
                domain,
                variant,
                beta,
            });
        }
    }
    out
}

/// The Markdown text of the report on `groups`. `figures` says which figures exist
/// (learning curves, ablation).
pub fn markdown(
    groups: &[Group],
    machine: &Machine,
    figures: (bool, bool),
    command: &str,
) -> String {
    let mut md = String::new();
    let w = &mut md;
    let _ = writeln!(w, "# PEARL in Rust: results\n");
    let _ = writeln!(
        w,
        "Generated by `{command}` from the run directories listed below; the paper's numbers \
         (AAAI 2026, section \"Empirical Results\" and appendix \"Additional Evaluations\") are \
         copied beside ours. Means ± population standard deviations over trials.\n"
    );
    // Runs.
    let _ = writeln!(w, "## Runs\n");
    let _ = writeln!(
        w,
        "| domain | variant | β | trials | episodes | unfinished | git commit | directories |"
    );
    let _ = writeln!(w, "|---|---|---|---:|---:|---:|---|---|");
    for g in groups {
        let commits: Vec<String> = g
            .exp
            .dirs
            .iter()
            .filter_map(|d| {
                let text = fs::read_to_string(d.join(output::SUMMARY_FILE)).ok()?;
                let s: output::Summary = serde_json::from_str(&text).ok()?;
                let short: String = s.git_commit.chars().take(10).collect();
                Some(if s.git_dirty == Some(true) {
                    format!("{short} (dirty)")
                } else {
                    short
                })
            })
            .collect::<std::collections::BTreeSet<_>>()
            .into_iter()
            .collect();
        let dirs: Vec<String> = g
            .exp
            .dirs
            .iter()
            .map(|d| format!("`{}`", d.display()))
            .collect();
        let _ = writeln!(
            w,
            "| {} | {} | {} | {} | {} | {} | {} | {} |",
            g.key.domain,
            g.key.variant,
            beta_name(g.key.beta),
            g.exp.trials.len(),
            g.exp.config.episodes,
            g.exp.unfinished.len(),
            if commits.is_empty() {
                "unknown".into()
            } else {
                commits.join(", ")
            },
            dirs.join(", ")
        );
    }
    if groups.is_empty() {
        let _ = writeln!(w, "\nNo finished runs were given.");
    }
    let few: Vec<String> = groups
        .iter()
        .filter(|g| g.exp.trials.len() < PAPER_TRIALS)
        .map(|g| format!("{} ({})", g.key.name(), g.exp.trials.len()))
        .collect();
    if !few.is_empty() {
        let _ = writeln!(
            w,
            "\nThe paper averages over {PAPER_TRIALS} trials; these experiments have fewer: {}. \
             Their statistics are not comparable in precision.",
            few.join(", ")
        );
    }
    let missing: Vec<String> = expected_groups()
        .into_iter()
        .filter(|k| !groups.iter().any(|g| g.key == *k))
        .map(|k| k.name())
        .collect();
    if !missing.is_empty() {
        let _ = writeln!(
            w,
            "\n**Missing:** no runs for {}. Nothing below stands in for them.",
            missing.join(", ")
        );
    }

    // Learning curves.
    let _ = writeln!(w, "\n## Learning curves (paper: main results figure)\n");
    if figures.0 {
        let _ = writeln!(
            w,
            "Training return (100-episode moving average) and greedy success rate, PEARL-flexible \
             vs PEARL-uniform, mean ± std over trials. The paper's figure also shows MP-DQN and \
             HyAR, which are not part of this port.\n"
        );
        let _ = writeln!(
            w,
            "![learning curves]({CURVES_FIGURE}.png) ([SVG]({CURVES_FIGURE}.svg))"
        );
    }
    let no_main: Vec<&str> = Domain::ALL
        .iter()
        .filter(|d| {
            find(groups, **d, Variant::Flexible, BetaMode::TdToV).is_none()
                && find(groups, **d, Variant::Uniform, BetaMode::TdToV).is_none()
        })
        .map(|d| d.as_str())
        .collect();
    if !no_main.is_empty() {
        let _ = writeln!(
            w,
            "\nNo flexible or uniform runs for: {} (their panels say \"no runs\").",
            no_main.join(", ")
        );
    }

    // Ablation.
    let _ = writeln!(w, "\n## β ablation (paper: ablation figure)\n");
    if figures.1 {
        let _ = writeln!(
            w,
            "PEARL-flexible with β annealed from TD to V (TD-to-V; the paper's \"TD+V\": β = 1 \
             falling by 0.02 per refinement), TD only (β = 1) and V only (β = 0), for the \
             domains that have ablation runs.\n"
        );
        let _ = writeln!(
            w,
            "![beta ablation]({ABLATION_FIGURE}.png) ([SVG]({ABLATION_FIGURE}.svg))"
        );
    } else {
        let _ = writeln!(w, "No ablation runs (β = TD or V) were given.");
    }

    // Sizes.
    let _ = writeln!(
        w,
        "\n## Final abstraction sizes (paper: table \"Abstraction sizes\")\n"
    );
    let _ = writeln!(
        w,
        "Abstract states (SPA-CAT leaves) and abstract actions (APT leaves over all abstract \
         states) at the end of training. The paper's table lists one size per PEARL-flexible \
         setting without saying what it counts; it is shown beside the abstract states.\n"
    );
    let _ = writeln!(
        w,
        "| domain | variant | β | trials | abstract states | abstract actions | paper |"
    );
    let _ = writeln!(w, "|---|---|---|---:|---:|---:|---:|");
    // Every experiment given, and every PEARL-flexible setting of the paper's table.
    let mut keys: Vec<GroupKey> = groups.iter().map(|g| g.key).collect();
    for (domain, _) in PAPER_ABSTRACTION_SIZES {
        for beta in [BetaMode::TdToV, BetaMode::Td, BetaMode::V] {
            let k = GroupKey {
                domain,
                variant: Variant::Flexible,
                beta,
            };
            if !keys.contains(&k) {
                keys.push(k);
            }
        }
    }
    keys.sort();
    for k in keys {
        let paper = PAPER_ABSTRACTION_SIZES
            .iter()
            .find(|(d, _)| *d == k.domain)
            .filter(|_| k.variant == Variant::Flexible)
            .map_or_else(
                || "— (not in the paper)".to_string(),
                |(_, v)| v[beta_rank(k.beta)].to_string(),
            );
        let g = find(groups, k.domain, k.variant, k.beta);
        let _ = writeln!(
            w,
            "| {} | {} | {} | {} | {} | {} | {} |",
            k.domain,
            k.variant,
            beta_name(k.beta),
            g.map_or(0, |g| g.exp.trials.len()),
            g.map_or_else(|| "no runs".into(), |g| pm(g.states, 1)),
            g.map_or_else(|| "no runs".into(), |g| pm(g.actions, 1)),
            paper
        );
    }

    // Wall time.
    let _ = writeln!(
        w,
        "\n## Wall time per trial (paper: table \"Runtime comparison\")\n"
    );
    let _ = writeln!(
        w,
        "Ours: `wall_s` of each trial's `done.json` (one trial on one thread; trials of a run \
         may have run in parallel and shared the machine, which the run directory does not \
         record). Machine of this report (the runs do not record theirs; assumed the same): \
         **{}**, {} logical cores. The paper's times are as printed, on a machine it does not \
         name, without saying whether they are per trial or per 50 trials.\n",
        machine.cpu, machine.cores
    );
    let _ = writeln!(
        w,
        "| domain | variant | β | trials | episodes | ours: s per trial | paper: PEARL (s) | paper: MP-DQN (s) | paper: HyAR (s) |"
    );
    let _ = writeln!(w, "|---|---|---|---:|---:|---:|---:|---:|---:|");
    for g in groups {
        let paper = PAPER_RUNTIMES
            .iter()
            .find(|r| r.0 == g.key.domain)
            .filter(|_| g.key.beta == BetaMode::TdToV);
        let (p, mp, hy) = match paper {
            Some(r) => (
                format!(
                    "{:.2}",
                    if g.key.variant == Variant::Flexible {
                        r.1
                    } else {
                        r.2
                    }
                ),
                r.3.to_string(),
                r.4.to_string(),
            ),
            None => ("—".into(), "—".into(), "—".into()),
        };
        let _ = writeln!(
            w,
            "| {} | {} | {} | {} | {} | {} | {p} | {mp} | {hy} |",
            g.key.domain,
            g.key.variant,
            beta_name(g.key.beta),
            g.exp.trials.len(),
            g.exp.config.episodes,
            pm(g.wall_s, 2),
        );
    }

    // Success.
    let _ = writeln!(w, "\n## Greedy success\n");
    let _ = writeln!(
        w,
        "Final greedy success rate (last evaluation), and the training episodes at the first \
         evaluation whose greedy success rate reaches 0.5 and 0.9: mean ± std over the trials \
         that reach it, and how many do. The paper reports these only as curves.\n"
    );
    let _ = writeln!(
        w,
        "| domain | variant | β | trials | final success | episodes to 0.5 | reached 0.5 | episodes to 0.9 | reached 0.9 |"
    );
    let _ = writeln!(w, "|---|---|---|---:|---:|---:|---:|---:|---:|");
    for g in groups {
        let mut cells = Vec::new();
        for r in &g.reach {
            cells.push(pm(r.episodes, 0));
            cells.push(format!("{}/{}", r.reached, r.trials));
        }
        let _ = writeln!(
            w,
            "| {} | {} | {} | {} | {} | {} |",
            g.key.domain,
            g.key.variant,
            beta_name(g.key.beta),
            g.exp.trials.len(),
            pm(g.final_success, 3),
            cells.join(" | ")
        );
    }
    md
}

/// Write the report on the runs in `dirs` into `out` (created): `README.md` and the figures.
///
/// # Errors
/// Loading a group fails (see [`load_groups`]); writing a file or drawing fails.
pub fn write_report(
    dirs: &[PathBuf],
    out: &Path,
    command: &str,
) -> Result<ReportOutput, HostError> {
    let groups = load_groups(dirs)?;
    fs::create_dir_all(out).map_err(|e| HostError::io("create directory", out, e))?;
    let mut figures = Vec::new();
    let has = |d: Domain, v: Variant, b: BetaMode| find(&groups, d, v, b);
    // Learning curves: all four domains, flexible and uniform.
    let curves = CurvesFigure {
        title: "PEARL-flexible vs PEARL-uniform (mean ± std over trials)",
        columns: Domain::ALL
            .iter()
            .map(|&d| {
                let gs = [Variant::Flexible, Variant::Uniform]
                    .into_iter()
                    .filter_map(|v| has(d, v, BetaMode::TdToV))
                    .collect();
                (d, gs)
            })
            .collect(),
    };
    let have_curves = curves.columns.iter().any(|(_, g)| !g.is_empty());
    if have_curves {
        let stem = out.join(CURVES_FIGURE);
        plot::render(&curves, &stem, (1800, 860))?;
        figures.push(stem.with_extension("png"));
        figures.push(stem.with_extension("svg"));
    }
    // Ablation: the domains with a TD or V run.
    let columns: Vec<(Domain, Vec<&Group>)> = Domain::ALL
        .iter()
        .filter(|&&d| {
            has(d, Variant::Flexible, BetaMode::Td).is_some()
                || has(d, Variant::Flexible, BetaMode::V).is_some()
        })
        .map(|&d| {
            let gs = [BetaMode::TdToV, BetaMode::Td, BetaMode::V]
                .into_iter()
                .filter_map(|b| has(d, Variant::Flexible, b))
                .collect();
            (d, gs)
        })
        .collect();
    let have_ablation = !columns.is_empty();
    if have_ablation {
        let n = columns.len() as u32;
        let ablation = CurvesFigure {
            title: "PEARL-flexible, β ablation: TD-to-V, TD (β = 1), V (β = 0)",
            columns,
        };
        let stem = out.join(ABLATION_FIGURE);
        plot::render(&ablation, &stem, ((450 * n).max(900), 860))?;
        figures.push(stem.with_extension("png"));
        figures.push(stem.with_extension("svg"));
    }
    let md = markdown(&groups, &machine(), (have_curves, have_ablation), command);
    let path = out.join("README.md");
    output::write_atomic(&path, md.as_bytes())?;
    let missing = expected_groups()
        .into_iter()
        .filter(|k| !groups.iter().any(|g| g.key == *k))
        .collect();
    Ok(ReportOutput {
        markdown: path,
        figures,
        groups: groups.iter().map(|g| g.key).collect(),
        missing,
    })
}

/// Run `pearl report`.
///
/// # Errors
/// See [`write_report`].
pub fn run(args: &ReportArgs) -> Result<ReportOutput, HostError> {
    let report = write_report(&args.runs, &args.out, &output::command_line())?;
    println!("wrote {}", report.markdown.display());
    for f in &report.figures {
        println!("wrote {}", f.display());
    }
    if !report.missing.is_empty() {
        let names: Vec<String> = report.missing.iter().map(GroupKey::name).collect();
        eprintln!("note: no runs for {}", names.join(", "));
    }
    Ok(report)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reach_is_first_crossing() {
        let e = |episode, success_rate| EvalRecord {
            episode,
            success_rate,
            mean_return: 0.0,
        };
        let evals = [e(100, 0.2), e(200, 0.5), e(300, 0.4), e(400, 0.95)];
        assert_eq!(episodes_to_reach(&evals, 0.5), Some(200));
        assert_eq!(episodes_to_reach(&evals, 0.9), Some(400));
        assert_eq!(episodes_to_reach(&evals, 0.99), None);
    }

    #[test]
    fn keys_sort_in_paper_order() {
        let mut k = expected_groups();
        k.reverse();
        k.sort();
        assert_eq!(k, expected_groups());
        assert_eq!(k[0].domain, Domain::Office);
        assert_eq!(k[0].variant, Variant::Flexible);
    }
}
