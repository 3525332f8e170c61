//! # pearl-host
//!
//! The desktop side of pearl: the `pearl` command line, experiments, files and plots. Its
//! modules, by layer (each a flat file; see the end for why):
//!
//! **The learner on the host**
//! - [`config`]: the experiment [`config::Config`] (pearl-core's and the envs' types used
//!   directly), overrides and validation; [`presets`]: the embedded
//!   `pearl-host/presets/<family>/<domain>_<variant>.toml` files.
//! - [`trial`]: one trial, `run_trial(cfg, trial, progress)`, and the configuration's
//!   [`pearl_core::agent::StorageSizes`]; [`learner`]: the heap-owned arenas lent to the agent.
//! - [`runner`]: trials in parallel (rayon), the progress bar, resume, shards.
//! - [`mpdqn`]: `pearl train --algo mpdqn`, one trial of the MP-DQN baseline (pearl-baselines)
//!   under PEARL's protocol (episode budget, greedy-evaluation schedule, seeds, files), run by
//!   the same [`runner`]; its hyperparameters are the `[mpdqn]` table of [`config::Config`]
//!   (pearl-baselines' `MpdqnConfig`), its presets `pearl-host/presets/mpdqn/<domain>.toml`;
//!   [`hyar`]: `pearl train --algo hyar`, the HyAR-TD3 baseline the same way (`[hyar]`,
//!   `pearl-host/presets/hyar/<domain>.toml`).
//! - [`device_learn`]: the host twin of the firmware's `learn` build (Office uniform with the
//!   device's capacities, the device's lines and files).
//!
//! **The files of a run directory**
//! - [`output`]: `config.toml`, `episodes.csv`, `eval.csv`, `done.json`, the summary, merging
//!   shard directories; [`summary`]: `summary.json` and the printed summary.
//! - [`model`]: `model.bin`, the learned model and resumable checkpoint (format, validation);
//!   [`export`]: `policy.bin` and `pearl export`; [`resume`]: `pearl resume`, a trial
//!   continued from a checkpoint to the run's last episode.
//! - [`compact`]: the compact per-trial copy the committed reports are made from.
//!
//! **Figures and reports**
//! - [`plot`]: learning curves (plotters, embedded font); [`map`]: a trial's abstract states
//!   over a 2-D domain map; [`tree_dot`]: the SPA-CAT and APTs as Graphviz DOT.
//! - [`report`]: the results report beside the paper's numbers; [`stats`]: its Wilcoxon
//!   signed-rank test.
//!
//! **The other commands**
//! - [`cli`]: the clap `Args` of every command; [`train`]: `pearl train`; [`bench`](mod@bench): timed
//!   trials (PEARL or MP-DQN, `--algo`); [`replay`]: a fixed action sequence through a domain; [`rollout`]: greedy episodes
//!   of a policy blob, as the firmware runs them.
//! - [`error`]: [`error::HostError`], whose messages name the file, line, key or value at fault.
//!
//! Why flat: every module is part of the crate's public API (the examples, the integration
//! tests and the fuzz targets use `pearl_host::<module>` paths), the layers above are documented
//! here and in the README's layout section, and no module is large enough to need sub-modules of
//! its own; folders would only lengthen the paths.

pub mod bench;
pub mod cli;
pub mod compact;
pub mod config;
pub mod device_learn;
pub mod error;
pub mod export;
pub mod hyar;
pub mod learner;
pub mod map;
pub mod model;
pub mod mpdqn;
pub mod output;
pub mod plot;
pub mod presets;
pub mod replay;
pub mod report;
pub mod resume;
pub mod rollout;
pub mod runner;
pub mod stats;
pub mod summary;
pub mod train;
pub mod tree_dot;
pub mod trial;
