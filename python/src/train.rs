//! `train(...)`: `pearl train` itself ([`pearl_host::train::run`] on the [`TrainArgs`] the
//! keyword arguments spell), with the GIL released while the trials run, and the run
//! directory's curves read back ([`pearl_host::output`]'s readers).

use std::path::PathBuf;

use clap::ValueEnum;
use pearl_host::cli::TrainArgs;
use pearl_host::config::{BetaMode, Variant};
use pearl_host::error::HostError;
use pearl_host::output;
use pearl_host::presets;
use pyo3::exceptions::{PyOSError, PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::env::parse_domain;

/// The Python exception of a [`HostError`]: configuration and usage errors are `ValueError`s,
/// file errors `OSError`s, failed trials `RuntimeError`s; the message is the CLI's.
pub fn host_err(e: HostError) -> PyErr {
    let msg = e.to_string();
    match e {
        HostError::Io { .. } => PyOSError::new_err(msg),
        HostError::TrialsFailed { .. } | HostError::Plot { .. } => PyRuntimeError::new_err(msg),
        _ => PyValueError::new_err(msg),
    }
}

/// A clap value of type `T` named `name`, or a `ValueError` naming the argument `arg` and
/// the choices.
fn parse_value<T: ValueEnum>(arg: &str, name: &str) -> PyResult<T> {
    T::from_str(name, false).map_err(|_| {
        let choices: Vec<String> = T::value_variants()
            .iter()
            .filter_map(|v| v.to_possible_value().map(|p| format!("{:?}", p.get_name())))
            .collect();
        PyValueError::new_err(format!(
            "{arg}: unknown value {name:?}; choose one of {}",
            choices.join(", ")
        ))
    })
}

/// Runs `pearl train` with these arguments (the CLI's flags, `set` its `--set KEY=VALUE`
/// list) and returns the run directory's results as a dict of lists (the Python wrapper
/// `pearl_rs.train` makes numpy arrays of them).
#[pyfunction]
#[pyo3(signature = (domain, variant, preset, trials, first_trial, episodes, out, threads, resume, beta, config, set, no_plot, quiet, algo))]
#[allow(clippy::too_many_arguments)]
pub fn train<'py>(
    py: Python<'py>,
    domain: &str,
    variant: Option<&str>,
    preset: &str,
    trials: u64,
    first_trial: u64,
    episodes: Option<u32>,
    out: Option<PathBuf>,
    threads: Option<usize>,
    resume: bool,
    beta: Option<&str>,
    config: Option<PathBuf>,
    set: Vec<String>,
    no_plot: bool,
    quiet: bool,
    algo: &str,
) -> PyResult<Bound<'py, PyDict>> {
    let args = TrainArgs {
        algo: parse_value::<pearl_host::config::Algo>("algo", algo)?,
        domain: parse_domain("domain", domain)?,
        variant: variant
            .map(|v| parse_value::<Variant>("variant", v))
            .transpose()?,
        trials,
        first_trial,
        episodes,
        out,
        threads,
        resume,
        preset: presets::parse_family(preset)
            .map_err(|e| PyValueError::new_err(format!("preset: {e}")))?,
        beta: beta
            .map(|b| parse_value::<BetaMode>("beta", b))
            .transpose()?,
        config,
        set,
        no_plot,
        quiet,
        // The CLI's default: a status line a minute when standard error is not a terminal (a
        // notebook's usually is not).
        log_every: 60,
    };
    // The run directory is decided before the run (the CLI's default uses the clock).
    let mut args = args;
    if args.out.is_none() && !args.resume {
        let cfg = pearl_host::train::resolve_config(&args).map_err(host_err)?;
        args.out = Some(pearl_host::train::default_out(&cfg));
    }
    let (result, out) = py.detach(|| {
        let r = pearl_host::train::run(&args);
        (r, args.out.clone().unwrap_or_default())
    });
    let (summary, failed) = match result {
        Ok(report) => (report.summary, Vec::new()),
        Err(HostError::TrialsFailed { failures, out }) => {
            // The finished trials' files are there; the caller sees the failures.
            let s = output::Experiment::open(&[out])
                .map(|x| x.summary(String::new()))
                .map_err(host_err)?;
            (s, failures)
        }
        Err(e) => return Err(host_err(e)),
    };
    let d = PyDict::new(py);
    d.set_item("out", out.display().to_string())?;
    d.set_item("domain", summary.domain.name())?;
    d.set_item("variant", summary.variant.to_string())?;
    d.set_item("algo", summary.algo.as_str())?;
    d.set_item("summary_text", summary.text())?;
    d.set_item("failed", failed)?;
    let mut trials = Vec::new();
    let mut final_success = Vec::new();
    let mut final_return = Vec::new();
    let mut states = Vec::new();
    let mut actions = Vec::new();
    let mut wall = Vec::new();
    let mut eval_episode = Vec::new();
    let mut eval_success = Vec::new();
    let mut eval_return = Vec::new();
    let mut ep_return = Vec::new();
    let mut ep_success = Vec::new();
    let mut ep_steps = Vec::new();
    let mut ep_states = Vec::new();
    for t in &summary.trials {
        let dir = output::trial_dir(&out, t.trial);
        let evals = output::read_evals(&dir.join(output::EVAL_FILE)).map_err(host_err)?;
        let eps = output::read_episodes(&dir.join(output::EPISODES_FILE)).map_err(host_err)?;
        trials.push(t.trial);
        final_success.push(t.final_success.unwrap_or(f64::NAN));
        final_return.push(t.final_return.unwrap_or(f64::NAN));
        states.push(t.abstract_states);
        actions.push(t.abstract_actions);
        wall.push(t.wall_s);
        eval_episode.push(evals.iter().map(|e| e.episode).collect::<Vec<_>>());
        eval_success.push(evals.iter().map(|e| e.success_rate).collect::<Vec<_>>());
        eval_return.push(evals.iter().map(|e| e.mean_return).collect::<Vec<_>>());
        ep_return.push(eps.iter().map(|e| e.ret).collect::<Vec<_>>());
        ep_success.push(eps.iter().map(|e| e.success).collect::<Vec<_>>());
        ep_steps.push(eps.iter().map(|e| e.steps).collect::<Vec<_>>());
        ep_states.push(eps.iter().map(|e| e.abstract_states).collect::<Vec<_>>());
    }
    d.set_item("trials", trials)?;
    d.set_item("final_success", final_success)?;
    d.set_item("final_return", final_return)?;
    d.set_item("abstract_states", states)?;
    d.set_item("abstract_actions", actions)?;
    d.set_item("wall_s", wall)?;
    d.set_item("eval_episode", eval_episode)?;
    d.set_item("eval_success", eval_success)?;
    d.set_item("eval_return", eval_return)?;
    d.set_item("episode_return", ep_return)?;
    d.set_item("episode_success", ep_success)?;
    d.set_item("episode_steps", ep_steps)?;
    d.set_item("episode_abstract_states", ep_states)?;
    Ok(d)
}
