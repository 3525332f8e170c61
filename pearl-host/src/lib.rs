//! # pearl-host
//!
//! The desktop side of pearl: the `pearl` command line, experiments, files and plots.
//!
//! - [`cli`]: the clap `Args` of every command.
//! - [`config`]: the experiment [`config::Config`], overrides and validation; [`presets`]: the
//!   embedded `pearl-host/presets/<family>/<domain>_<variant>.toml` files.
//! - [`trial`]: the interface to the learner, `run_trial(cfg, trial, progress)`.
//! - [`runner`]: trials in parallel (rayon), progress bar, resume, shards.
//! - [`output`]: the files of a run directory, the summary, merging shard directories.
//! - [`plot`]: learning-curve figures (plotters with an embedded font).
//! - [`compact`]: the compact per-trial copy of run directories that the report is made from;
//!   [`stats`]: the Wilcoxon signed-rank test of the report's paired comparisons.
//! - one module per command: [`train`], [`plot`], [`summary`].
//! - [`error`]: [`error::HostError`], whose messages name the file, line, key or value at fault.

pub mod bench;
pub mod cli;
pub mod compact;
pub mod config;
pub mod error;
pub mod export;
pub mod learner;
pub mod map;
pub mod model;
pub mod output;
pub mod plot;
pub mod presets;
pub mod replay;
pub mod report;
pub mod rollout;
pub mod runner;
pub mod stats;
pub mod summary;
pub mod train;
pub mod tree_dot;
pub mod trial;
