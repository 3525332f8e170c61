//! Files of a run directory: writers, readers, the summary, and merging shard directories.
//!
//! ```text
//! DIR/config.toml             the resolved configuration
//! DIR/summary.json            per-trial records, mean/std over trials, git commit, command line
//! DIR/trial_<k>/episodes.csv  episode,return,success,steps,abstract_states,abstract_actions,epsilon
//! DIR/trial_<k>/eval.csv      episode,success_rate,mean_return
//! DIR/trial_<k>/done.json     written last: the trial is complete
//! ```
//!
//! Every file is written atomically ([`write_atomic`]): a temporary file in the same directory,
//! flushed, then renamed over the target, so a killed run never leaves a half-written file under
//! a final name.

use std::collections::BTreeMap;
use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use serde::{Deserialize, Serialize};

use pearl_core::math;

use crate::config::{Config, Domain, Origin, Variant};
use crate::error::HostError;
use crate::trial::{EpisodeRecord, EvalRecord, TrialOutput};

/// The columns of `episodes.csv`.
pub const EPISODES_HEADER: [&str; 7] = [
    "episode",
    "return",
    "success",
    "steps",
    "abstract_states",
    "abstract_actions",
    "epsilon",
];

/// The columns of `eval.csv`.
pub const EVAL_HEADER: [&str; 3] = ["episode", "success_rate", "mean_return"];

/// The resolved configuration's file name in a run directory.
pub const CONFIG_FILE: &str = "config.toml";
/// The summary's file name in a run directory.
pub const SUMMARY_FILE: &str = "summary.json";
/// The per-trial completion record's file name.
pub const DONE_FILE: &str = "done.json";
/// A HyAR trial's warm-up record, an artifact beside its CSVs; [`DoneRecord::from_output`]
/// copies it into `done.json`.
pub const WARMUP_FILE: &str = "warmup.json";

/// What a HyAR trial did before its first counted episode (`warmup.json`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Warmup {
    /// Random-policy warm-up episodes (not in the episode axis).
    pub warmup_episodes: u64,
    /// Their environment steps.
    pub warmup_steps: u64,
    /// VAE steps of the pre-training that followed.
    pub vae_pretrain_steps: u64,
}
/// The per-trial episode table's file name.
pub const EPISODES_FILE: &str = "episodes.csv";
/// The per-trial evaluation table's file name.
pub const EVAL_FILE: &str = "eval.csv";

static TEMP_COUNTER: AtomicU64 = AtomicU64::new(0);

/// Write `bytes` to `path` atomically: a temporary file in the same directory, synced, then
/// renamed over `path`.
///
/// # Errors
/// Creating, writing, syncing or renaming the file failed (the temporary file is removed).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), HostError> {
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let name = path
        .file_name()
        .map_or_else(|| "file".into(), |n| n.to_string_lossy().into_owned());
    let n = TEMP_COUNTER.fetch_add(1, Ordering::Relaxed);
    let tmp = dir.join(format!(".{name}.tmp-{}-{n}", std::process::id()));
    // Errors name `path`, the file the user asked for, not the hidden temporary file.
    let result = (|| {
        let mut f = fs::File::create(&tmp).map_err(|e| HostError::io("write", path, e))?;
        f.write_all(bytes)
            .map_err(|e| HostError::io("write", path, e))?;
        f.sync_all().map_err(|e| HostError::io("write", path, e))?;
        fs::rename(&tmp, path).map_err(|e| HostError::io("write", path, e))
    })();
    if result.is_err() {
        let _ = fs::remove_file(&tmp);
    }
    result
}

/// Checks, before any work is done, that the file `path` (given with the command-line flag
/// `flag`) can be written: its directory exists and `path` is not a directory.
///
/// # Errors
/// [`HostError::Usage`] naming the flag, the path and what to do.
pub fn check_out_file(path: &Path, flag: &str) -> Result<(), HostError> {
    if path.is_dir() {
        return Err(HostError::Usage(format!(
            "{flag} {}: is a directory; give a file name",
            path.display()
        )));
    }
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    if !dir.is_dir() {
        return Err(HostError::Usage(format!(
            "{flag} {}: the directory {} does not exist; create it first or choose another path",
            path.display(),
            dir.display()
        )));
    }
    Ok(())
}

/// Remove temporary files that a killed [`write_atomic`] left in `dir`.
///
/// # Errors
/// The directory cannot be listed.
pub fn remove_temp_files(dir: &Path) -> Result<Vec<PathBuf>, HostError> {
    remove_stale_temp_files(dir, std::time::Duration::ZERO)
}

/// How old a temporary file of a run directory must be before a run removes it: a live
/// [`write_atomic`] (of another shard writing into the same directory) renames its file within
/// milliseconds, so one older than this was left by a killed run.
pub const STALE_TEMP_AGE: std::time::Duration = std::time::Duration::from_secs(60);

/// Remove the temporary files of [`write_atomic`] in `dir` that were last modified at least
/// `age` ago; returns the files removed.
///
/// # Errors
/// The directory cannot be listed, or a stale temporary file cannot be removed.
pub fn remove_stale_temp_files(
    dir: &Path,
    age: std::time::Duration,
) -> Result<Vec<PathBuf>, HostError> {
    let entries = match fs::read_dir(dir) {
        Ok(e) => e,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(e) => return Err(HostError::io("list", dir, e)),
    };
    let mut removed = Vec::new();
    for entry in entries.flatten() {
        let name = entry.file_name().to_string_lossy().into_owned();
        if !(name.starts_with('.') && name.contains(".tmp-")) {
            continue;
        }
        let old_enough = age.is_zero()
            || entry
                .metadata()
                .and_then(|m| m.modified())
                .ok()
                .and_then(|t| t.elapsed().ok())
                .is_some_and(|elapsed| elapsed >= age);
        if old_enough {
            let path = entry.path();
            match fs::remove_file(&path) {
                Ok(()) => removed.push(path),
                Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
                Err(e) => {
                    return Err(HostError::io(
                        "remove the leftover temporary file",
                        &path,
                        e,
                    ));
                }
            }
        }
    }
    Ok(removed)
}

fn csv_bytes(header: &[&str], rows: impl Iterator<Item = Vec<String>>) -> Vec<u8> {
    let mut w = csv::Writer::from_writer(Vec::new());
    // Writing to memory cannot fail.
    let _ = w.write_record(header);
    for row in rows {
        let _ = w.write_record(&row);
    }
    w.into_inner().unwrap_or_default()
}

/// `episodes.csv` for `records` (success as 0/1; numbers in Rust's shortest round-trip form).
pub fn episodes_csv(records: &[EpisodeRecord]) -> Vec<u8> {
    csv_bytes(
        &EPISODES_HEADER,
        records.iter().map(|r| {
            vec![
                r.episode.to_string(),
                r.ret.to_string(),
                u8::from(r.success).to_string(),
                r.steps.to_string(),
                r.abstract_states.to_string(),
                r.abstract_actions.to_string(),
                r.epsilon.to_string(),
            ]
        }),
    )
}

/// `eval.csv` for `records`.
pub fn eval_csv(records: &[EvalRecord]) -> Vec<u8> {
    csv_bytes(
        &EVAL_HEADER,
        records.iter().map(|r| {
            vec![
                r.episode.to_string(),
                r.success_rate.to_string(),
                r.mean_return.to_string(),
            ]
        }),
    )
}

pub(crate) fn read_csv(
    path: &Path,
    header: &[&str],
) -> Result<Vec<(u64, csv::StringRecord)>, HostError> {
    let mut r = csv::Reader::from_path(path).map_err(|e| {
        let text = e.to_string();
        match e.into_kind() {
            csv::ErrorKind::Io(io) => HostError::io("read", path, io),
            _ => HostError::parse(path, None, text),
        }
    })?;
    let found = r
        .headers()
        .map_err(|e| HostError::parse(path, Some(1), e.to_string()))?
        .clone();
    if found.iter().ne(header.iter().copied()) {
        return Err(HostError::parse(
            path,
            Some(1),
            format!(
                "expected the header `{}`, found `{}`",
                header.join(","),
                found.iter().collect::<Vec<_>>().join(",")
            ),
        ));
    }
    let mut rows = Vec::new();
    for rec in r.records() {
        let rec = rec.map_err(|e| {
            let line = e.position().map(csv::Position::line);
            HostError::parse(path, line, e.to_string())
        })?;
        let line = rec.position().map_or(0, csv::Position::line);
        rows.push((line, rec));
    }
    Ok(rows)
}

pub(crate) fn field<T: std::str::FromStr>(
    path: &Path,
    line: u64,
    rec: &csv::StringRecord,
    header: &[&str],
    i: usize,
) -> Result<T, HostError> {
    let raw = rec.get(i).unwrap_or("");
    raw.trim().parse().map_err(|_| {
        HostError::parse(
            path,
            Some(line),
            format!(
                "column `{}`: cannot read `{raw}` as a number",
                header.get(i).copied().unwrap_or("?")
            ),
        )
    })
}

/// Read an `episodes.csv`.
///
/// # Errors
/// The file cannot be read, its header differs, or a value is not a number (the error names
/// the line and column).
pub fn read_episodes(path: &Path) -> Result<Vec<EpisodeRecord>, HostError> {
    let h = &EPISODES_HEADER;
    read_csv(path, h)?
        .into_iter()
        .map(|(line, rec)| {
            let success: u8 = match rec.get(2).map(str::trim) {
                Some("true") => 1,
                Some("false") => 0,
                _ => field(path, line, &rec, h, 2)?,
            };
            Ok(EpisodeRecord {
                episode: field(path, line, &rec, h, 0)?,
                ret: field(path, line, &rec, h, 1)?,
                success: success != 0,
                steps: field(path, line, &rec, h, 3)?,
                abstract_states: field(path, line, &rec, h, 4)?,
                abstract_actions: field(path, line, &rec, h, 5)?,
                epsilon: field(path, line, &rec, h, 6)?,
            })
        })
        .collect()
}

/// Read an `eval.csv`.
///
/// # Errors
/// As [`read_episodes`].
pub fn read_evals(path: &Path) -> Result<Vec<EvalRecord>, HostError> {
    let h = &EVAL_HEADER;
    read_csv(path, h)?
        .into_iter()
        .map(|(line, rec)| {
            Ok(EvalRecord {
                episode: field(path, line, &rec, h, 0)?,
                success_rate: field(path, line, &rec, h, 1)?,
                mean_return: field(path, line, &rec, h, 2)?,
            })
        })
        .collect()
}

/// A finished trial, as `trial_<k>/done.json` holds it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DoneRecord {
    /// The trial index.
    pub trial: u64,
    /// Its seed (equal to the trial index, docs/algorithm.md §4).
    pub seed: u64,
    /// Training episodes run.
    pub episodes: u32,
    /// Greedy success rate of the last evaluation (`None`: the trial had no evaluation).
    pub final_success: Option<f64>,
    /// Mean greedy return of the last evaluation.
    pub final_return: Option<f64>,
    /// Greedy success rate of the best evaluation (the one `policy_best.bin` holds); written
    /// when the trial had an evaluation (absent from records of earlier versions).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub best_success: Option<f64>,
    /// The training episode after which the best evaluation ran.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub best_episode: Option<u32>,
    /// Abstract states at the end.
    pub abstract_states: u32,
    /// Abstract actions at the end.
    pub abstract_actions: u32,
    /// Refinements refused because an arena was full.
    pub refine_full: u32,
    /// Wall time of the trial in seconds (the only field that differs between identical runs).
    pub wall_s: f64,
    /// NaN or infinite rewards and observation values clamped (`env.nonfinite = "clamp"`);
    /// written only when not zero.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub nonfinite_clamped: u64,
    /// Finite rewards and observation values beyond ±3.4e38 (the f32 range), saturated;
    /// written only when not zero.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub inputs_saturated: u64,
    /// TD updates whose reward, TD error or new Q value reached the f32 range's limit; written
    /// only when not zero.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub updates_saturated: u64,
    /// Flexible splits that clustered a random subset of their interval's distinct states,
    /// because there were more than `capacity.samples_per_state` (`compat.cluster_points =
    /// "interval-states"`); counted since the trial (or its last resume) started, written only
    /// when not zero.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub splits_subsampled: u64,
    /// Visits of new (state, action) pairs the interval-state table had no room for, counted
    /// as `splits_subsampled`; written only when not zero.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub interval_states_dropped: u64,
    /// HyAR only: the random-policy warm-up episodes before the counted ones (not in
    /// `episodes`); written only when not zero.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub warmup_episodes: u64,
    /// HyAR only: the warm-up's environment steps; written only when not zero.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub warmup_steps: u64,
}

#[allow(clippy::trivially_copy_pass_by_ref)]
fn is_zero(x: &u64) -> bool {
    *x == 0
}

impl DoneRecord {
    /// The record of trial `trial` (seed `trial`) from its output.
    pub fn from_output(trial: u64, out: &TrialOutput, wall_s: f64) -> Self {
        let last = out.evals.last();
        let warmup = out
            .artifacts
            .iter()
            .find(|(name, _)| name == WARMUP_FILE)
            .and_then(|(_, bytes)| serde_json::from_slice::<Warmup>(bytes).ok());
        DoneRecord {
            trial,
            seed: trial,
            episodes: u32::try_from(out.episodes.len()).unwrap_or(u32::MAX),
            final_success: last.map(|e| e.success_rate),
            final_return: last.map(|e| e.mean_return),
            best_success: out.best.map(|e| e.success_rate),
            best_episode: out.best.map(|e| e.episode),
            abstract_states: out.abstract_states,
            abstract_actions: out.abstract_actions,
            refine_full: out.refine_full,
            wall_s,
            nonfinite_clamped: out.inputs.nonfinite,
            inputs_saturated: out.inputs.saturated,
            updates_saturated: out.inputs.saturated_updates,
            splits_subsampled: out.splits_subsampled,
            interval_states_dropped: out.interval_states_dropped,
            warmup_episodes: warmup.map_or(0, |w| w.warmup_episodes),
            warmup_steps: warmup.map_or(0, |w| w.warmup_steps),
        }
    }
}

/// `serde_json` bytes, pretty, with a final newline.
pub fn json_bytes<T: Serialize>(value: &T) -> Vec<u8> {
    let mut v = serde_json::to_vec_pretty(value).unwrap_or_default();
    v.push(b'\n');
    v
}

/// Read a `done.json`.
///
/// # Errors
/// The file cannot be read or is not a done record (the error names the line).
pub fn read_done(path: &Path) -> Result<DoneRecord, HostError> {
    let text = fs::read_to_string(path).map_err(|e| HostError::io("read", path, e))?;
    serde_json::from_str(&text)
        .map_err(|e| HostError::parse(path, Some(e.line() as u64), e.to_string()))
}

/// Mean and population standard deviation (ddof = 0, as numpy's `std`) of `xs`; `None` when
/// empty.
pub fn mean_std(xs: &[f64]) -> Option<(f64, f64)> {
    if xs.is_empty() {
        return None;
    }
    let n = xs.len() as f64;
    let mean = xs.iter().sum::<f64>() / n;
    let var = xs.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / n;
    Some((mean, math::sqrt(var)))
}

/// `summary.json`: every finished trial and the statistics over trials.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// The learner (absent, and `pearl`, in PEARL's summaries).
    #[serde(default, skip_serializing_if = "crate::config::Algo::is_pearl")]
    pub algo: crate::config::Algo,
    /// The domain.
    pub domain: Domain,
    /// The variant.
    pub variant: Variant,
    /// Number of finished trials.
    pub n_trials: usize,
    /// Mean over trials of the final greedy success rate.
    pub final_success_mean: Option<f64>,
    /// Standard deviation (population) over trials of the final greedy success rate.
    pub final_success_std: Option<f64>,
    /// Mean over trials of the final greedy return.
    pub final_return_mean: Option<f64>,
    /// Standard deviation over trials of the final greedy return.
    pub final_return_std: Option<f64>,
    /// Mean over trials of the best evaluation's greedy success (trials that record it).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub best_success_mean: Option<f64>,
    /// Standard deviation (population) over trials of the best evaluation's greedy success.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub best_success_std: Option<f64>,
    /// Mean over trials of the final number of abstract states (`None` for a baseline).
    pub abstract_states_mean: Option<f64>,
    /// Mean over trials of the final number of abstract actions (`None` for a baseline).
    pub abstract_actions_mean: Option<f64>,
    /// Mean wall time per trial in seconds.
    pub wall_s_mean: Option<f64>,
    /// `git rev-parse HEAD` of the source the binary was built from, or "unknown"; for merged
    /// shards, their commits joined by ",".
    pub git_commit: String,
    /// Whether that work tree had uncommitted changes (`None`: unknown).
    pub git_dirty: Option<bool>,
    /// The command line that wrote this summary.
    pub command: String,
    /// The finished trials, by trial index.
    pub trials: Vec<DoneRecord>,
}

impl Summary {
    /// The summary of `trials` (sorted here by index).
    pub fn new(
        config: &Config,
        mut trials: Vec<DoneRecord>,
        git: (String, Option<bool>),
        command: String,
    ) -> Self {
        trials.sort_by_key(|t| t.trial);
        let stat = |f: fn(&DoneRecord) -> Option<f64>| {
            let xs: Vec<f64> = trials.iter().filter_map(f).collect();
            mean_std(&xs)
        };
        let success = stat(|t| t.final_success);
        let ret = stat(|t| t.final_return);
        let best = stat(|t| t.best_success);
        Summary {
            algo: config.algo,
            domain: config.domain,
            variant: config.variant,
            n_trials: trials.len(),
            final_success_mean: success.map(|s| s.0),
            final_success_std: success.map(|s| s.1),
            final_return_mean: ret.map(|s| s.0),
            final_return_std: ret.map(|s| s.1),
            best_success_mean: best.map(|s| s.0),
            best_success_std: best.map(|s| s.1),
            // A baseline has no abstraction (its records hold zeros): no mean.
            abstract_states_mean: stat(|t| Some(f64::from(t.abstract_states)))
                .filter(|_| config.algo.is_pearl())
                .map(|s| s.0),
            abstract_actions_mean: stat(|t| Some(f64::from(t.abstract_actions)))
                .filter(|_| config.algo.is_pearl())
                .map(|s| s.0),
            wall_s_mean: stat(|t| Some(t.wall_s)).map(|s| s.0),
            git_commit: git.0,
            git_dirty: git.1,
            command,
            trials,
        }
    }

    /// A few human-readable lines.
    pub fn text(&self) -> String {
        let f = |x: Option<f64>| x.map_or_else(|| "-".into(), |x| format!("{x:.3}"));
        let list: Vec<String> = self.trials.iter().map(|t| t.trial.to_string()).collect();
        format!(
            "{} {}: {} trial(s) [{}]\n  final greedy success {} ± {}{}\n  final greedy return  {} ± {}\n  {}wall {} s per trial\n  git {}{}",
            self.domain,
            match self.algo {
                crate::config::Algo::Pearl => self.variant.to_string(),
                baseline => baseline.display_name().into(),
            },
            self.n_trials,
            list.join(" "),
            f(self.final_success_mean),
            f(self.final_success_std),
            match (self.best_success_mean, self.best_success_std) {
                (Some(m), Some(sd)) => format!(" (best evaluation {m:.3} ± {sd:.3})"),
                _ => String::new(),
            },
            f(self.final_return_mean),
            f(self.final_return_std),
            // A baseline has no abstraction: its records hold zeros, which are not sizes.
            if self.algo.is_pearl() {
                format!(
                    "abstract states {}, abstract actions {}, ",
                    f(self.abstract_states_mean),
                    f(self.abstract_actions_mean)
                )
            } else {
                String::new()
            },
            f(self.wall_s_mean),
            self.git_commit,
            match self.git_dirty {
                Some(true) => " (uncommitted changes)",
                _ => "",
            }
        ) + &self.bounded_text()
    }

    /// A line on the rewards and observations the learner had to bound (empty when none).
    fn bounded_text(&self) -> String {
        let sum = |f: fn(&DoneRecord) -> u64| self.trials.iter().map(f).sum::<u64>();
        let clamped = sum(|t| t.nonfinite_clamped);
        let saturated = sum(|t| t.inputs_saturated);
        let updates = sum(|t| t.updates_saturated);
        if clamped == 0 && saturated == 0 && updates == 0 {
            return String::new();
        }
        format!(
            "\n  bounded values (see done.json): {clamped} non-finite reward/observation value(s) clamped, {saturated} beyond the f32 range saturated, {updates} saturated TD update(s)"
        )
    }
}

/// `DIR/trial_<k>`.
pub fn trial_dir(out: &Path, trial: u64) -> PathBuf {
    out.join(format!("trial_{trial}"))
}

/// The commit of the source tree the binary was built from (`git rev-parse HEAD` at build time,
/// recorded by `build.rs`), or "unknown" when it was not built in a git checkout; and whether
/// tracked files of the crates, presets or manifests had changes then.
pub fn git_commit() -> (String, Option<bool>) {
    let commit = option_env!("PEARL_GIT_COMMIT")
        .unwrap_or("unknown")
        .to_string();
    let dirty = match option_env!("PEARL_GIT_DIRTY") {
        Some("true") => Some(true),
        Some("false") => Some(false),
        _ => None,
    };
    (commit, dirty)
}

/// The process's command line, arguments quoted where needed.
pub fn command_line() -> String {
    std::env::args()
        .map(|a| {
            if a.is_empty() || a.contains(|c: char| c.is_whitespace() || c == '\'' || c == '"') {
                format!("'{}'", a.replace('\'', "'\\''"))
            } else {
                a
            }
        })
        .collect::<Vec<_>>()
        .join(" ")
}

/// Read `DIR/config.toml`.
///
/// # Errors
/// Missing (then `dir` is not a run directory) or invalid.
pub fn read_config(dir: &Path) -> Result<Config, HostError> {
    let path = dir.join(CONFIG_FILE);
    let text = fs::read_to_string(&path).map_err(|e| {
        if e.kind() == std::io::ErrorKind::NotFound {
            HostError::Usage(format!(
                "{} is not a pearl run directory: it has no {CONFIG_FILE}",
                dir.display()
            ))
        } else {
            HostError::io("read", &path, e)
        }
    })?;
    Ok(Config::from_toml_str(
        &text,
        Origin::File { path, line: None },
    )?)
}

/// The trial directories of a run directory, by index.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TrialDirs {
    /// `(index, trial directory)` of every `trial_<k>` that holds a `done.json`.
    pub done: Vec<(u64, PathBuf)>,
    /// Indices of trial directories without a `done.json` (unfinished).
    pub unfinished: Vec<u64>,
}

/// The trial directories in a run directory, finished and unfinished.
///
/// # Errors
/// The directory cannot be listed.
pub fn list_trials(dir: &Path) -> Result<TrialDirs, HostError> {
    let mut done = Vec::new();
    let mut partial = Vec::new();
    let entries = fs::read_dir(dir).map_err(|e| HostError::io("list", dir, e))?;
    for entry in entries {
        let entry = entry.map_err(|e| HostError::io("list", dir, e))?;
        let name = entry.file_name().to_string_lossy().into_owned();
        let Some(k) = name
            .strip_prefix("trial_")
            .and_then(|k| k.parse::<u64>().ok())
        else {
            continue;
        };
        if entry.path().join(DONE_FILE).is_file() {
            done.push((k, entry.path()));
        } else {
            partial.push(k);
        }
    }
    done.sort();
    partial.sort_unstable();
    Ok(TrialDirs {
        done,
        unfinished: partial,
    })
}

/// One experiment, possibly spread over several shard directories.
#[derive(Clone, Debug)]
pub struct Experiment {
    /// The directories, in the order given (duplicates removed).
    pub dirs: Vec<PathBuf>,
    /// The configuration all of them share.
    pub config: Config,
    /// Every finished trial: its record and its directory, by trial index.
    pub trials: Vec<(DoneRecord, PathBuf)>,
    /// Trial directories without `done.json` (unfinished), as `(dir, index)`.
    pub unfinished: Vec<(PathBuf, u64)>,
}

impl Experiment {
    /// Open the shard directories of one experiment and merge them by trial index.
    ///
    /// # Errors
    /// A directory is not a run directory; the configurations differ (the error names both
    /// directories and the differing keys); a trial index is in two directories; a `done.json`
    /// is unreadable or names another trial.
    pub fn open(dirs: &[PathBuf]) -> Result<Self, HostError> {
        let mut unique: Vec<PathBuf> = Vec::new();
        let mut seen = Vec::new();
        for d in dirs {
            let canon = fs::canonicalize(d).map_err(|e| HostError::io("open", d, e))?;
            if !seen.contains(&canon) {
                seen.push(canon);
                unique.push(d.clone());
            }
        }
        let Some(first) = unique.first() else {
            return Err(HostError::Usage("no run directory given".into()));
        };
        let config = read_config(first)?;
        let mut by_index: BTreeMap<u64, (DoneRecord, PathBuf)> = BTreeMap::new();
        let mut unfinished = Vec::new();
        for d in &unique {
            let c = read_config(d)?;
            let diff = config.diff(&c);
            if !diff.is_empty() {
                return Err(HostError::Mismatch {
                    message: format!(
                        "{} and {} are not shards of one experiment: their {CONFIG_FILE} differ in {}",
                        first.display(),
                        d.display(),
                        diff.join(", ")
                    ),
                });
            }
            let TrialDirs {
                done,
                unfinished: partial,
            } = list_trials(d)?;
            for (k, tdir) in done {
                let path = tdir.join(DONE_FILE);
                let rec = read_done(&path)?;
                if rec.trial != k {
                    return Err(HostError::parse(
                        &path,
                        None,
                        format!("records trial {} but lies in trial_{k}", rec.trial),
                    ));
                }
                if let Some((_, other)) = by_index.get(&k) {
                    return Err(HostError::Mismatch {
                        message: format!(
                            "trial {k} is in two directories: {} and {}; give each trial once",
                            other.display(),
                            tdir.display()
                        ),
                    });
                }
                by_index.insert(k, (rec, tdir));
            }
            unfinished.extend(partial.into_iter().map(|k| (d.clone(), k)));
        }
        Ok(Experiment {
            dirs: unique,
            config,
            trials: by_index.into_values().collect(),
            unfinished,
        })
    }

    /// The merged summary. The git commit is the shards' (from their `summary.json`), joined by
    /// "," when they differ; `command` is the command that merges them.
    pub fn summary(&self, command: String) -> Summary {
        let mut commits: Vec<String> = Vec::new();
        let mut dirty = Some(false);
        for d in &self.dirs {
            let s = fs::read_to_string(d.join(SUMMARY_FILE))
                .ok()
                .and_then(|t| serde_json::from_str::<Summary>(&t).ok());
            match s {
                Some(s) => {
                    if !commits.contains(&s.git_commit) {
                        commits.push(s.git_commit);
                    }
                    dirty = match (dirty, s.git_dirty) {
                        (Some(a), Some(b)) => Some(a || b),
                        _ => None,
                    };
                }
                None => dirty = None,
            }
        }
        let commit = if commits.is_empty() {
            "unknown".to_string()
        } else {
            commits.join(",")
        };
        Summary::new(
            &self.config,
            self.trials.iter().map(|(r, _)| r.clone()).collect(),
            (commit, dirty),
            command,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("pearl-output-{}-{name}", std::process::id()));
        let _ = fs::remove_dir_all(&dir);
        fs::create_dir_all(&dir).unwrap();
        dir
    }

    #[test]
    fn atomic_write_replaces_and_leaves_no_temp_file() {
        let dir = scratch("atomic");
        let f = dir.join("a.json");
        write_atomic(&f, b"one").unwrap();
        write_atomic(&f, b"two").unwrap();
        assert_eq!(fs::read(&f).unwrap(), b"two");
        let names: Vec<_> = fs::read_dir(&dir).unwrap().flatten().collect();
        assert_eq!(names.len(), 1);
        fs::write(dir.join(".a.json.tmp-1-2"), b"x").unwrap();
        remove_temp_files(&dir).unwrap();
        assert_eq!(fs::read_dir(&dir).unwrap().count(), 1);
        let _ = fs::remove_dir_all(&dir);
    }

    #[test]
    fn a_failed_atomic_write_names_the_file_asked_for_and_what_to_do() {
        let dir = scratch("nodir");
        let target = dir.join("nodir").join("p.bin");
        let e = write_atomic(&target, b"x").unwrap_err().to_string();
        assert!(
            e.starts_with(&format!("cannot write {}: ", target.display())),
            "{e}"
        );
        assert!(!e.contains(".tmp-") && !e.contains("Os {"), "{e}");
        assert!(e.contains("create it first or choose another path"), "{e}");
        let _ = fs::remove_dir_all(&dir);
    }

    #[test]
    fn records_round_trip_exactly() {
        let dir = scratch("roundtrip");
        // 0.1 + 0.2 and 1/3 need 17 digits: serde_json's `float_roundtrip` must be on.
        let rec = DoneRecord {
            trial: 3,
            seed: 3,
            episodes: 10,
            final_success: Some(0.1 + 0.2),
            final_return: Some(-1.0 / 3.0),
            best_success: Some(0.7),
            best_episode: Some(200),
            abstract_states: 5,
            abstract_actions: 9,
            refine_full: 1,
            wall_s: 0.9199999999999999,
            nonfinite_clamped: 0,
            inputs_saturated: 0,
            updates_saturated: 0,
            splits_subsampled: 2,
            interval_states_dropped: 0,
            warmup_episodes: 0,
            warmup_steps: 0,
        };
        let p = dir.join(DONE_FILE);
        write_atomic(&p, &json_bytes(&rec)).unwrap();
        assert_eq!(read_done(&p).unwrap(), rec);
        // Zero counts are not written (a done.json of a finite run is as before); others are.
        let text = fs::read_to_string(&p).unwrap();
        assert!(!text.contains("nonfinite_clamped"), "{text}");
        let counted = DoneRecord {
            nonfinite_clamped: 4,
            updates_saturated: 2,
            ..rec.clone()
        };
        write_atomic(&p, &json_bytes(&counted)).unwrap();
        let text = fs::read_to_string(&p).unwrap();
        assert!(text.contains("\"nonfinite_clamped\": 4"), "{text}");
        assert_eq!(read_done(&p).unwrap(), counted);
        // The summary says so; a summary without such counts does not mention them.
        let cfg = crate::presets::PRESETS[0].resolve(&[]).unwrap();
        let git = ("x".to_string(), None);
        let s = Summary::new(&cfg, vec![rec.clone(), counted], git.clone(), "c".into());
        assert!(
            s.text().contains("4 non-finite reward/observation value(s) clamped, 0 beyond the f32 range saturated, 2 saturated TD update(s)"),
            "{}",
            s.text()
        );
        let s = Summary::new(&cfg, vec![rec.clone()], git, "c".into());
        assert!(!s.text().contains("bounded values"), "{}", s.text());
        let eps = vec![EpisodeRecord {
            episode: 1,
            ret: -0.1 - 0.2,
            success: true,
            steps: 7,
            abstract_states: 2,
            abstract_actions: 3,
            epsilon: 0.9989f64 * 0.9989,
        }];
        let p = dir.join(EPISODES_FILE);
        write_atomic(&p, &episodes_csv(&eps)).unwrap();
        assert_eq!(read_episodes(&p).unwrap(), eps);
        let ev = vec![EvalRecord {
            episode: 100,
            success_rate: 0.07,
            mean_return: 1.0 / 7.0,
        }];
        let p = dir.join(EVAL_FILE);
        write_atomic(&p, &eval_csv(&ev)).unwrap();
        assert_eq!(read_evals(&p).unwrap(), ev);
        let _ = fs::remove_dir_all(&dir);
    }

    #[test]
    fn malformed_csv_names_line_and_column() {
        let dir = scratch("malformed");
        let p = dir.join(EVAL_FILE);
        fs::write(
            &p,
            "episode,success_rate,mean_return\n100,0.5,1\n200,half,2\n",
        )
        .unwrap();
        let e = read_evals(&p).unwrap_err().to_string();
        assert!(
            e.contains("line 3") && e.contains("success_rate") && e.contains("half"),
            "{e}"
        );
        fs::write(&p, "ep,success_rate,mean_return\n").unwrap();
        let e = read_evals(&p).unwrap_err().to_string();
        assert!(
            e.contains("line 1") && e.contains("expected the header"),
            "{e}"
        );
        let _ = fs::remove_dir_all(&dir);
    }

    #[test]
    fn mean_std_is_population() {
        assert_eq!(mean_std(&[]), None);
        assert_eq!(mean_std(&[1.0, 3.0]), Some((2.0, 1.0)));
    }
}
