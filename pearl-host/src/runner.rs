//! Trials in parallel: seeds, progress, atomic files, resume, shards.
//!
//! Trial `k` has seed `k` (an experiment of `n` trials from `start` uses the seeds
//! `start..start+n`). Only
//! `trial_fn(cfg, k)` decides trial `k`'s output, and each trial writes only its own directory,
//! so the files do not depend on the thread count or on which trials run beside it. The summary
//! is rebuilt at the end from every `done.json` in the directory, sorted by trial index.
//!
//! A trial's `done.json` is written last, after its CSV files: a trial directory without one is
//! unfinished, and `--resume` reruns it from scratch. A failing (or panicking) trial is reported
//! and the others' files are kept.

use std::collections::BTreeMap;
use std::fmt::Display;
use std::fs;
use std::io::IsTerminal;
use std::panic::{self, AssertUnwindSafe};
use std::path::PathBuf;
use std::sync::Mutex;
use std::time::{Duration, Instant};

use indicatif::{ProgressBar, ProgressStyle};
use rayon::prelude::*;

use crate::config::Config;
use crate::error::HostError;
use crate::output::{self, DoneRecord, Summary};
use crate::trial::{Progress, TrialOutput};

/// What to run and where.
#[derive(Clone, Debug)]
pub struct Plan {
    /// The run directory.
    pub out: PathBuf,
    /// The first trial index (its seed).
    pub first_trial: u64,
    /// How many trials: `first_trial .. first_trial + trials`.
    pub trials: u64,
    /// Worker threads (at least 1).
    pub threads: usize,
    /// Keep trials whose `done.json` exists instead of refusing to run.
    pub resume: bool,
    /// The command line, recorded in `summary.json`.
    pub command: String,
    /// Show progress on standard error: a bar when it is a terminal; when it is not (a log
    /// file, a batch job), plain lines instead, one per finished trial and a status line at most
    /// every [`Plan::log_every`].
    pub progress: bool,
    /// How often the plain-line progress (standard error not a terminal) prints a status line
    /// between trial ends (`pearl train --log-every`).
    pub log_every: Duration,
}

/// What a run did.
#[derive(Clone, Debug)]
pub struct RunReport {
    /// Trials run now, by index.
    pub ran: Vec<u64>,
    /// Trials kept from an earlier run (`--resume`), by index.
    pub skipped: Vec<u64>,
    /// Trials that failed, with their messages.
    pub failed: Vec<(u64, String)>,
    /// The summary written to `summary.json` (every finished trial in the directory).
    pub summary: Summary,
}

/// Run the trials of `plan` with `trial_fn` (the binary passes [`crate::trial::run_trial`]).
///
/// # Errors
/// The run directory cannot be created or written; its `config.toml` holds another
/// configuration; a trial of the plan is already finished and `resume` is off; the thread pool
/// cannot start. Failing trials are not an error here: they are listed in
/// [`RunReport::failed`], after the other trials' files and the summary are written.
pub fn run<F, E>(cfg: &Config, plan: &Plan, trial_fn: F) -> Result<RunReport, HostError>
where
    F: Fn(&Config, u64, &mut dyn FnMut(Progress)) -> Result<TrialOutput, E> + Sync,
    E: Display,
{
    if plan.trials == 0 {
        return Err(HostError::Usage("--trials must be at least 1".into()));
    }
    let last = plan
        .first_trial
        .checked_add(plan.trials)
        .ok_or_else(|| HostError::Usage("--first-trial + --trials overflows".into()))?;
    let out = &plan.out;
    fs::create_dir_all(out).map_err(|e| HostError::io("create directory", out, e))?;
    // Temporary files a killed run left in DIR (e.g. `.config.toml.tmp-*`) go; younger ones
    // are left alone: another shard may be writing there now.
    output::remove_stale_temp_files(out, output::STALE_TEMP_AGE)?;

    // FIXED: one configuration per directory.
    let config_path = out.join(output::CONFIG_FILE);
    if config_path.exists() {
        let existing = output::read_config(out)?;
        let diff = existing.diff(cfg);
        if !diff.is_empty() {
            return Err(HostError::Mismatch {
                message: format!(
                    "{} holds another configuration (keys {} differ); choose another --out",
                    config_path.display(),
                    diff.join(", ")
                ),
            });
        }
    } else {
        output::write_atomic(&config_path, cfg.to_toml().as_bytes())?;
    }

    // Which trials are done already.
    let mut skipped = Vec::new();
    let mut to_run = Vec::new();
    for k in plan.first_trial..last {
        let done = output::trial_dir(out, k).join(output::DONE_FILE);
        if done.is_file() {
            if !plan.resume {
                return Err(HostError::Usage(format!(
                    "trial {k} is already finished in {} ({}); pass --resume to keep it, or choose another --out",
                    out.display(),
                    done.display()
                )));
            }
            let rec = output::read_done(&done)?;
            if rec.trial != k {
                return Err(HostError::parse(
                    &done,
                    None,
                    format!("records trial {} but lies in trial_{k}", rec.trial),
                ));
            }
            // A kept trial's directory belongs to this run: no temporary file stays there.
            output::remove_temp_files(&output::trial_dir(out, k))?;
            skipped.push(k);
        } else {
            to_run.push(k);
        }
    }

    // Progress: one bar over all episodes still to run.
    let total_episodes = to_run.len() as u64 * u64::from(cfg.episodes);
    let bar = if plan.progress {
        ProgressBar::new(total_episodes)
    } else {
        ProgressBar::hidden()
    };
    bar.set_style(
        ProgressStyle::with_template(
            "[{elapsed_precise}] {wide_bar} {pos}/{len} episodes, {rate} ep/s, {msg}",
        )
        .map(|style| {
            style.with_key(
                "rate",
                |state: &indicatif::ProgressState, w: &mut dyn std::fmt::Write| {
                    let _ = write!(w, "{:.0}", state.per_sec());
                },
            )
        })
        .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let shown = ProgressShared {
        total: plan.trials as usize,
        done: Mutex::new((skipped.len(), BTreeMap::new())),
    };
    bar.set_message(shown.message());
    // indicatif draws nothing when standard error is not a terminal: plain lines there.
    let log = (plan.progress && !std::io::stderr().is_terminal())
        .then(|| LogLines::new(plan.log_every, total_episodes));

    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(plan.threads.max(1))
        .build()
        .map_err(|e| HostError::Usage(format!("cannot start {} threads: {e}", plan.threads)))?;

    // ALGO LOGIC: every trial independently; only trial_fn(cfg, k) decides its output.
    let results: Vec<(u64, Result<DoneRecord, String>)> = pool.install(|| {
        to_run
            .par_iter()
            .map(|&k| {
                let result = run_one(cfg, k, plan, &trial_fn, &mut |p| match p {
                    Progress::Episode(_) => {
                        bar.inc(1);
                        if let Some(log) = &log {
                            log.tick(bar.position(), &shown);
                        }
                    }
                    Progress::Eval(e) => {
                        shown.eval(k, e.success_rate);
                        bar.set_message(shown.message());
                    }
                });
                shown.finish();
                bar.set_message(shown.message());
                if let Some(log) = &log {
                    log.trial_end(k, &result, &shown);
                }
                (k, result)
            })
            .collect()
    });
    finish_bar(&bar, &mut std::io::stderr());

    let mut ran = Vec::new();
    let mut failed = Vec::new();
    for (k, r) in results {
        match r {
            Ok(_) => ran.push(k),
            Err(m) => failed.push((k, m)),
        }
    }

    let summary = write_summary(out, cfg, plan.command.clone())?;
    Ok(RunReport {
        ran,
        skipped,
        failed,
        summary,
    })
}

/// Ends a progress bar: finished (its last state stays on screen) and its line closed with a
/// newline written to `term` (the bar's terminal), so that what is printed next starts on a
/// line of its own. A hidden bar (no terminal) writes nothing.
pub fn finish_bar(bar: &ProgressBar, term: &mut dyn std::io::Write) {
    bar.finish();
    if !bar.is_hidden() {
        let _ = writeln!(term);
        let _ = term.flush();
    }
}

/// Rebuild `DIR/summary.json` from every `done.json` in `DIR` and write it.
///
/// # Errors
/// A `done.json` is unreadable, or writing fails.
pub fn write_summary(
    out: &std::path::Path,
    cfg: &Config,
    command: String,
) -> Result<Summary, HostError> {
    let done = output::list_trials(out)?.done;
    let mut records = Vec::with_capacity(done.len());
    for (_, dir) in done {
        records.push(output::read_done(&dir.join(output::DONE_FILE))?);
    }
    let summary = Summary::new(cfg, records, output::git_commit(), command);
    output::write_atomic(
        &out.join(output::SUMMARY_FILE),
        &output::json_bytes(&summary),
    )?;
    Ok(summary)
}

/// Run trial `k` and write its files; the error is the message for the user.
fn run_one<F, E>(
    cfg: &Config,
    k: u64,
    plan: &Plan,
    trial_fn: &F,
    progress: &mut dyn FnMut(Progress),
) -> Result<DoneRecord, String>
where
    F: Fn(&Config, u64, &mut dyn FnMut(Progress)) -> Result<TrialOutput, E> + Sync,
    E: Display,
{
    let dir = output::trial_dir(&plan.out, k);
    fs::create_dir_all(&dir).map_err(|e| HostError::io("create directory", &dir, e).to_string())?;
    // FIXED: rerun from scratch. Old CSVs are overwritten; temporary files of a killed run go
    // (this trial's directory belongs to this process alone).
    output::remove_temp_files(&dir).map_err(|e| e.to_string())?;
    let start = Instant::now();
    let outcome = panic::catch_unwind(AssertUnwindSafe(|| trial_fn(cfg, k, progress)));
    let wall_s = start.elapsed().as_secs_f64();
    let out = match outcome {
        Ok(Ok(out)) => out,
        Ok(Err(e)) => return Err(e.to_string()),
        Err(payload) => {
            let what = payload
                .downcast_ref::<&str>()
                .map(|s| (*s).to_string())
                .or_else(|| payload.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "unknown panic".into());
            return Err(format!("panicked: {what}"));
        }
    };
    let write = || -> Result<DoneRecord, HostError> {
        output::write_atomic(
            &dir.join(output::EPISODES_FILE),
            &output::episodes_csv(&out.episodes),
        )?;
        output::write_atomic(&dir.join(output::EVAL_FILE), &output::eval_csv(&out.evals))?;
        for (name, bytes) in &out.artifacts {
            output::write_atomic(&dir.join(name), bytes)?;
        }
        let rec = DoneRecord::from_output(k, &out, wall_s);
        // Written last: the trial is complete.
        output::write_atomic(&dir.join(output::DONE_FILE), &output::json_bytes(&rec))?;
        Ok(rec)
    };
    write().map_err(|e| e.to_string())
}

/// Progress as plain lines on standard error, for when it is not a terminal: one line per
/// finished trial and, between those, a status line at most every `every`.
struct LogLines {
    start: Instant,
    every: Duration,
    total: u64,
    /// When the next status line is due (time since `start`).
    next: Mutex<Duration>,
}

impl LogLines {
    fn new(every: Duration, total: u64) -> LogLines {
        LogLines {
            start: Instant::now(),
            every,
            total,
            next: Mutex::new(every),
        }
    }

    /// One episode ended (in any trial); `done` episodes have run (the bar's position).
    fn tick(&self, done: u64, shown: &ProgressShared) {
        let Ok(mut next) = self.next.lock() else {
            return;
        };
        let now = self.start.elapsed();
        if now >= *next {
            *next = now + self.every;
            eprintln!(
                "[{}] {done}/{} episodes, {}",
                clock(now),
                self.total,
                shown.message()
            );
        }
    }

    /// Trial `k` ended with `result`.
    fn trial_end(&self, k: u64, result: &Result<DoneRecord, String>, shown: &ProgressShared) {
        let now = clock(self.start.elapsed());
        match result {
            Ok(rec) => {
                let success = rec
                    .final_success
                    .map_or_else(|| "-".to_string(), |s| format!("{s:.3}"));
                eprintln!(
                    "[{now}] trial {k} finished in {:.1} s, final greedy success {success}; {}",
                    rec.wall_s,
                    shown.message()
                );
            }
            Err(m) => eprintln!("[{now}] trial {k} failed: {m}; {}", shown.message()),
        }
    }
}

/// `d` as `HH:MM:SS`, as the progress bar's `elapsed_precise`.
fn clock(d: Duration) -> String {
    let s = d.as_secs();
    format!("{:02}:{:02}:{:02}", s / 3600, s / 60 % 60, s % 60)
}

/// What the progress bar's message shows.
struct ProgressShared {
    total: usize,
    /// Trials finished, and each running or finished trial's latest greedy success rate.
    done: Mutex<(usize, BTreeMap<u64, f64>)>,
}

impl ProgressShared {
    fn eval(&self, k: u64, success: f64) {
        if let Ok(mut g) = self.done.lock() {
            g.1.insert(k, success);
        }
    }

    fn finish(&self) {
        if let Ok(mut g) = self.done.lock() {
            g.0 += 1;
        }
    }

    fn message(&self) -> String {
        let Ok(g) = self.done.lock() else {
            return String::new();
        };
        let success = if g.1.is_empty() {
            "-".to_string()
        } else {
            format!("{:.2}", g.1.values().sum::<f64>() / g.1.len() as f64)
        };
        format!("trials {}/{} · greedy success {success}", g.0, self.total)
    }
}
