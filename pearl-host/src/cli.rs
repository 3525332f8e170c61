//! The `pearl` command line: one clap `Args` struct per command (CleanRL style: every field's doc
//! comment is its help text). Each command lives in its own module (`train`, `plot`, `summary`,
//! ...); to add one, add a variant to [`Command`] with its `Args` here, a module, and a match arm
//! in `main.rs`.

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand};

use crate::config::{Domain, Variant};
use crate::presets::Family;

/// PEARL: reinforcement learning with parameterized actions through learned state and action
/// abstractions (AAAI 2026), in Rust.
#[derive(Debug, Parser)]
#[command(name = "pearl", version, about, long_about = None)]
pub struct Cli {
    /// The command to run.
    #[command(subcommand)]
    pub command: Command,
}

/// The commands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Run trials of one domain and variant; write CSV/JSON files, a summary and a plot.
    Train(TrainArgs),
    /// Draw learning curves of one or more runs (PNG and SVG).
    Plot(PlotArgs),
    /// Merge the shard directories of one experiment and print (or write) their summary.
    Summary(SummaryArgs),
    /// Run a fixed action sequence through a domain and print the trajectory as CSV.
    Replay(ReplayArgs),
    /// Time whole trials, split into acting/learning, evaluation and refinement.
    Bench(BenchArgs),
    /// Write the results report (Markdown, figures, tables beside the paper's) from run
    /// directories.
    Report(ReportArgs),
    /// Write a compact copy of run directories (per trial done.json, eval.csv and the episodes
    /// in blocks of 100) from which `pearl report` makes the same report.
    Compact(CompactArgs),
    /// Draw a trial's learned abstract states and greedy actions over a 2-D domain's map.
    Map(MapArgs),
    /// Write a trial's SPA-CAT with its APTs as a Graphviz DOT file.
    Tree(TreeArgs),
    /// Export a trial's deployable policy (or its full learned model) to a file.
    Export(ExportArgs),
    /// Run a policy blob greedily for seeded episodes; prints the same line as the firmware.
    Rollout(RolloutArgs),
    /// Continue a trial from a checkpoint (`pearl export --kind checkpoint`) to its last episode.
    Resume(ResumeArgs),
}

/// What `pearl export` writes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ExportKind {
    /// The deployable greedy policy (`policy.bin`: SPA-CAT, spaces, per-leaf action box).
    Policy,
    /// The full learned model (`model.bin`: every node, APT node and Q value).
    Model,
    /// A resumable learning state at the refinement boundary after `--episode B` (the trial is
    /// re-run deterministically up to B): `pearl resume` continues it exactly.
    Checkpoint,
}

/// `pearl export`.
#[derive(Debug, Args, Clone)]
pub struct ExportArgs {
    /// A run directory written by `pearl train`.
    pub run_dir: PathBuf,
    /// The trial to export.
    #[arg(long)]
    pub trial: u64,
    /// The output file.
    #[arg(long)]
    pub out: PathBuf,
    /// The policy (default), the full model, or a resumable checkpoint.
    #[arg(long, value_enum, default_value_t = ExportKind::Policy)]
    pub kind: ExportKind,
    /// With `--kind checkpoint`: the episode after which to checkpoint (a multiple of
    /// `n_refine` below the trial's episode count).
    #[arg(long)]
    pub episode: Option<u32>,
}

/// `pearl resume`.
#[derive(Debug, Args, Clone)]
pub struct ResumeArgs {
    /// The run directory the checkpoint belongs to (its `config.toml` is the configuration).
    pub run_dir: PathBuf,
    /// A checkpoint written by `pearl export --kind checkpoint`.
    #[arg(long)]
    pub checkpoint: PathBuf,
    /// Where to write the resumed trial's files (`episodes.csv` and `eval.csv` of the resumed
    /// episodes, `model.bin`, `policy.bin`).
    #[arg(long)]
    pub out: PathBuf,
}

/// `pearl rollout`.
#[derive(Debug, Args, Clone)]
pub struct RolloutArgs {
    /// A policy blob (`pearl export`, or a trial's `policy.bin`).
    pub policy: PathBuf,
    /// Greedy episodes to run.
    #[arg(long, default_value_t = 100)]
    pub episodes: u32,
    /// The seed of the rollout's streams.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Evaluate the policy in Q16.16 fixed point (as the Cortex-M0 firmware does).
    #[arg(long)]
    pub fixed: bool,
    /// Also write every step of the rollout to this CSV file: episode, step, the policy's leaf,
    /// whether the step was the stuck escape's random action, the action (label, name,
    /// parameters), the observation it was chosen in, reward, success, done. The printed line
    /// is the same with or without it.
    #[arg(long, value_name = "CSV")]
    pub trace: Option<PathBuf>,
}

/// `pearl bench`.
#[derive(Debug, Args, Clone)]
pub struct BenchArgs {
    /// The learner: `pearl`, or the `mpdqn` or `hyar` baseline (then the report adds the median
    /// cost of one decision, its updates included; HyAR's warm-up is timed apart).
    #[arg(long, value_enum, default_value_t = crate::config::Algo::Pearl)]
    pub algo: crate::config::Algo,
    /// The domain.
    #[arg(long, value_enum, default_value_t = Domain::Office)]
    pub domain: Domain,
    /// The refinement variant.
    #[arg(long, value_enum, default_value_t = Variant::Uniform)]
    pub variant: Variant,
    /// The preset family: `paper-tables` (the paper's tables taken literally; the default here,
    /// as before the rename) or `reference`.
    #[arg(long, value_parser = crate::presets::parse_family, default_value = "paper-tables")]
    pub preset: Family,
    /// Training episodes (default: the preset's reference budget).
    #[arg(long)]
    pub episodes: Option<u32>,
    /// The trial index (seed) to time.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// How many times to run the trial; the medians are reported.
    #[arg(long, default_value_t = 5)]
    pub repeats: u32,
    /// Also write the report as JSON here.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Do not print each repeat.
    #[arg(long, short)]
    pub quiet: bool,
}

/// `pearl replay`.
#[derive(Debug, Args, Clone)]
#[command(after_long_help = REPLAY_FORMAT, after_help = REPLAY_FORMAT)]
pub struct ReplayArgs {
    /// The domain.
    #[arg(long, value_enum)]
    pub domain: Domain,
    /// A CSV file with the header `label,p0,p1`, one action per line (see the format below).
    #[arg(long)]
    pub actions: PathBuf,
    /// The initial state: the comma-separated state vector (Office, Transport, Pinball) or the
    /// player's y (Soccer).
    #[arg(long, allow_hyphen_values = true)]
    pub start: Option<String>,
    /// Switch the domain's noise off (slip probability 0; Soccer noise 0).
    #[arg(long)]
    pub no_noise: bool,
    /// Soccer only: PEARL's rules or upstream gym-goal's (`env.soccer_variant`).
    #[arg(long, value_enum, default_value = "pearl")]
    pub soccer_variant: envs::soccer::SoccerVariant,
    /// Soccer only: where kick-to aims (`env.kick_to`).
    #[arg(long, value_enum, default_value = "upstream-x")]
    pub kick_to: envs::soccer::KickTo,
    /// Seed of the environment's random stream.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Let parameters outside an action's bounds through (the domain clips them; the count is
    /// reported) instead of refusing the file.
    #[arg(long)]
    pub clip: bool,
}

/// The action file's format, shown by `pearl replay --help`.
const REPLAY_FORMAT: &str = "\
Action file (--actions): a CSV file whose first line is the header `label,p0,p1`, then one action
per line: the action's label (0, 1, ...) and its parameters, p1 left empty for an action with one
parameter, both empty for none. Every parameter must lie within its action's bounds (or pass
--clip).

  office     0..3 moves, one parameter d: 0 left on the map (s0 += d, d in [-0.05, 0]),
             1 right (s0 += d, [0, 0.05]), 2 up (s1 += d, [-0.05, 0]), 3 down (s1 += d, [0, 0.05])
  transport  0..3 moves as office; 4 fly, p0 the city (integer, 0..2)
  pinball    0 acc_x, 1 acc_y (p0 in [0, 1]), 2 dec_x, 3 dec_y (p0 in [-1, 0]), 4 acc_none (p0 0)
  soccer     0 kick-to (p0 = x, p1 = y), 1 shoot-goal-left (p0), 2 shoot-goal-right (p0)

Example (office):
  label,p0,p1
  1,0.05,
  3,0.04,

The output is the trajectory as CSV: `t,o0,o1,...,reward,terminated,success`, row 0 the
observation after the reset.";

/// `pearl train`.
#[derive(Debug, Args, Clone)]
pub struct TrainArgs {
    /// The learner: `pearl`, or the `mpdqn` baseline (MP-DQN, its hyperparameters from
    /// `pearl-host/presets/mpdqn/<domain>.toml` over the PEARL preset's protocol; `--set
    /// mpdqn.KEY=VALUE` overrides them), or the `hyar` baseline (HyAR-TD3, the same way from
    /// `pearl-host/presets/hyar/<domain>.toml` and `--set hyar.KEY=VALUE`; its random warm-up
    /// episodes are not counted in `episodes`, done.json records them).
    #[arg(long, value_enum, default_value_t = crate::config::Algo::Pearl)]
    pub algo: crate::config::Algo,
    /// The domain.
    #[arg(long, value_enum, default_value_t = Domain::Office)]
    pub domain: Domain,
    /// The refinement variant (default: flexible where the domain has a flexible preset, else
    /// uniform).
    #[arg(long, value_enum)]
    pub variant: Option<Variant>,
    /// How many trials to run.
    #[arg(long, default_value_t = 10)]
    pub trials: u64,
    /// The first trial's index; trial k has seed k. With --trials N this runs the shard
    /// K..K+N of a larger experiment.
    #[arg(long, default_value_t = 0)]
    pub first_trial: u64,
    /// Training episodes per trial (overrides the preset's `episodes`).
    #[arg(long)]
    pub episodes: Option<u32>,
    /// The run directory (default: `runs/<domain>__<variant>__<unix_time>`).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Worker threads (default: the number of CPUs).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Continue a run in --out: keep trials that have a done.json, rerun the others.
    #[arg(long)]
    pub resume: bool,
    /// The preset family: `reference` (the reference code's YAML values and behaviour, which
    /// reproduce the paper's results), `paper-tables` (the paper's hyperparameter tables taken
    /// literally; formerly `paper`) or `plus` (`reference` with the measured `[plus]` switches,
    /// docs/results/PLUS.md).
    #[arg(long, value_parser = crate::presets::parse_family, default_value = "reference")]
    pub preset: Family,
    /// The β schedule of the heterogeneity (the paper's ablations): `td-to-v` anneals β from 1
    /// (the default), `td` fixes β = 1, `v` fixes β = 0. Overrides the preset's `beta_mode`.
    #[arg(long, value_enum)]
    pub beta: Option<crate::config::BetaMode>,
    /// A TOML file whose keys override the preset (any subset of the preset's keys).
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Override one key, e.g. --set alpha=0.1 or --set compat.bootstrap=gamma-k; repeatable,
    /// applied in order after --config and --episodes.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Draw no plot at the end.
    #[arg(long)]
    pub no_plot: bool,
    /// No progress bar.
    #[arg(long, short)]
    pub quiet: bool,
    /// When standard error is not a terminal (a log file, a batch job), progress comes as plain
    /// lines: one per finished trial, and a status line at most every SECONDS between.
    #[arg(long, value_name = "SECONDS", default_value_t = 60)]
    pub log_every: u64,
}

/// `pearl plot`.
#[derive(Debug, Args, Clone)]
pub struct PlotArgs {
    /// Runs to draw, one curve each: `DIR`, or the shard directories of one run joined by
    /// commas (`DIR1,DIR2`), optionally labelled (`LABEL=DIR1,DIR2`).
    #[arg(required = true, value_name = "RUN")]
    pub runs: Vec<String>,
    /// The figure file; both FILE.png and FILE.svg are written (default: the single run's
    /// DIR/plot, or ./pearl-plot for several runs).
    #[arg(long, value_name = "FILE")]
    pub out: Option<PathBuf>,
}

/// `pearl summary`.
#[derive(Debug, Args, Clone)]
pub struct SummaryArgs {
    /// The shard directories of one experiment (merged by trial index; their configurations
    /// must be equal).
    #[arg(required = true, value_name = "DIR")]
    pub dirs: Vec<PathBuf>,
    /// Also write the merged summary as JSON to this file.
    #[arg(long, value_name = "FILE")]
    pub out: Option<PathBuf>,
}

/// `pearl report`.
#[derive(Debug, Args, Clone)]
pub struct ReportArgs {
    /// Run directories, or compact copies of them (`pearl compact`); grouped by their full
    /// config.toml (directories with equal configurations are shards of one experiment and are
    /// merged), each group labelled by what its configuration changes.
    #[arg(required = true, value_name = "RUN_DIR")]
    pub runs: Vec<PathBuf>,
    /// The output directory: README.md and the figures (PNG and SVG). Required: the report is
    /// written nowhere unless told where (e.g. `--out RUN_DIR/report`).
    #[arg(long, required = true, value_name = "DIR")]
    pub out: PathBuf,
}

/// `pearl compact`.
#[derive(Debug, Args, Clone)]
pub struct CompactArgs {
    /// Finished run directories (shards of one experiment are merged into one setting).
    #[arg(required = true, value_name = "RUN_DIR")]
    pub runs: Vec<PathBuf>,
    /// The output directory: one `<setting>/` per experiment, named after its first run
    /// directory (config.toml, summary.json, and per trial done.json, eval.csv and curve.csv,
    /// the episodes in blocks of 100). Required.
    #[arg(long, required = true, value_name = "DIR")]
    pub out: PathBuf,
}

/// `pearl map`.
#[derive(Debug, Args, Clone)]
pub struct MapArgs {
    /// The run directory.
    #[arg(value_name = "RUN_DIR")]
    pub run: PathBuf,
    /// The trial whose policy.bin is drawn.
    #[arg(long, default_value_t = 0)]
    pub trial: u64,
    /// The image file (PNG).
    #[arg(long, default_value = "map.png")]
    pub out: PathBuf,
    /// The flag values of the slice: Office `coffee,mail` (default 0,0), Transport
    /// `has_package` (default 0).
    #[arg(long, value_delimiter = ',')]
    pub flags: Vec<f64>,
    /// Transport: the city (0, 1 or 2).
    #[arg(long, default_value_t = 0)]
    pub city: u8,
    /// Pinball: the velocity `vx,vy` of the slice.
    #[arg(
        long,
        value_delimiter = ',',
        allow_hyphen_values = true,
        default_value = "0,0"
    )]
    pub velocity: Vec<f64>,
    /// Grid cells per side sampled with the policy's leaf lookup.
    #[arg(long, default_value_t = 400)]
    pub grid: usize,
}

/// `pearl tree`.
#[derive(Debug, Args, Clone)]
pub struct TreeArgs {
    /// The run directory.
    #[arg(value_name = "RUN_DIR")]
    pub run: PathBuf,
    /// The trial whose model.bin is drawn.
    #[arg(long, default_value_t = 0)]
    pub trial: u64,
    /// The DOT file.
    #[arg(long, default_value = "tree.dot")]
    pub out: PathBuf,
    /// Keep only the first N SPA-CAT leaves by node id (and the nodes above them).
    #[arg(long)]
    pub max_leaves: Option<usize>,
    /// Keep only SPA-CAT nodes down to this depth (the root is 0); deeper subtrees are cut.
    #[arg(long)]
    pub max_depth: Option<usize>,
}
