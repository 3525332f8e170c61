//! `pearl train`: resolve the configuration, run the trials, write the summary and a plot.

use std::path::{Path, PathBuf};
use std::time::{SystemTime, UNIX_EPOCH};

use crate::cli::TrainArgs;
use crate::config::{Algo, Config, Origin, Override, Variant};
use crate::error::HostError;
use crate::hyar;
use crate::mpdqn;
use crate::output;
use crate::plot;
use crate::presets;
use crate::runner::{self, Plan, RunReport};
use crate::trial;

/// The configuration `args` ask for: the preset, then `--config`, `--episodes`, `--set`.
///
/// # Errors
/// No preset for the domain and variant; the `--config` file is unreadable; an override names
/// an unknown key or an out-of-range value.
pub fn resolve_config(args: &TrainArgs) -> Result<Config, HostError> {
    let variant = match args.variant {
        Some(v) => v,
        None if presets::find(args.preset, args.domain, Variant::Flexible).is_some() => {
            Variant::Flexible
        }
        None => Variant::Uniform,
    };
    let preset = presets::find(args.preset, args.domain, variant).ok_or_else(|| {
        HostError::Usage(format!(
            "there is no {} preset for {} {variant}",
            args.preset, args.domain
        ))
    })?;
    let mut overrides = Vec::new();
    if let Some(path) = &args.config {
        let text = std::fs::read_to_string(path).map_err(|e| HostError::io("read", path, e))?;
        overrides.extend(Override::from_file_text(path, &text)?);
    }
    if let Some(e) = args.episodes {
        overrides.push(Override {
            key: "episodes".into(),
            value: toml::Value::Integer(i64::from(e)),
            origin: Origin::Flag(format!("--episodes {e}")),
        });
    }
    if let Some(b) = args.beta {
        let name = b.name();
        overrides.push(Override {
            key: "beta_mode".into(),
            value: toml::Value::String(name.into()),
            origin: Origin::Flag(format!("--beta {name}")),
        });
    }
    for s in &args.set {
        overrides.push(Override::from_set(s)?);
    }
    // The learner is --algo's: an `algo` key (a run's config.toml given to --config) must agree.
    let mut kept = Vec::with_capacity(overrides.len());
    for o in overrides {
        if o.key == "algo" {
            if o.value.as_str() != Some(args.algo.as_str()) {
                return Err(HostError::Usage(format!(
                    "{}: key `algo` is {}, but the run trains {} (--algo {}); pass --algo instead",
                    o.origin, o.value, args.algo, args.algo
                )));
            }
            continue;
        }
        if args.algo != Algo::Mpdqn && (o.key == "mpdqn" || o.key.starts_with("mpdqn.")) {
            return Err(HostError::Usage(format!(
                "{}: key `{}` is MP-DQN's; pass --algo mpdqn",
                o.origin, o.key
            )));
        }
        if args.algo != Algo::Hyar && (o.key == "hyar" || o.key.starts_with("hyar.")) {
            return Err(HostError::Usage(format!(
                "{}: key `{}` is HyAR's; pass --algo hyar",
                o.origin, o.key
            )));
        }
        kept.push(o);
    }
    let overrides = kept;
    let cfg = match args.algo {
        Algo::Pearl => preset.resolve(&overrides)?,
        Algo::Mpdqn => {
            let mp = presets::find_mpdqn(args.domain).ok_or_else(|| {
                HostError::Usage(format!("there is no MP-DQN preset for {}", args.domain))
            })?;
            let text = mp.over(preset)?;
            Config::resolve(
                &text,
                Origin::Preset(format!("{} + {}", preset.name(), mp.name())),
                &overrides,
            )?
        }
        Algo::Hyar => {
            let hp = hyar::find_preset(args.domain).ok_or_else(|| {
                HostError::Usage(format!("there is no HyAR preset for {}", args.domain))
            })?;
            let text = hp.over(preset)?;
            Config::resolve(
                &text,
                Origin::Preset(format!("{} + {}", preset.name(), hp.name())),
                &overrides,
            )?
        }
    };
    // The domain and variant chosen on the command line stay those of the run.
    for (key, differs) in [
        ("domain", cfg.domain != args.domain),
        ("variant", cfg.variant != variant),
    ] {
        if differs {
            return Err(HostError::Usage(format!(
                "key `{key}` is overridden to another value than --domain/--variant ({} {variant}); use --domain/--variant instead",
                args.domain
            )));
        }
    }
    Ok(cfg)
}

/// Where the configuration of `args` comes from, in the order it is applied: the preset, then
/// `--config FILE`, `--episodes`, `--beta` and every `--set` (e.g. `preset reference/office_flexible
/// + --config run/config.toml + --set alpha=0.1`).
pub fn config_sources(args: &TrainArgs) -> String {
    let variant = args.variant.unwrap_or_else(|| {
        if presets::find(args.preset, args.domain, Variant::Flexible).is_some() {
            Variant::Flexible
        } else {
            Variant::Uniform
        }
    });
    let mut parts = vec![match presets::find(args.preset, args.domain, variant) {
        Some(p) => format!("preset {}", p.name()),
        None => format!("{} preset", args.preset),
    }];
    if args.algo == Algo::Mpdqn {
        parts.push(format!("preset mpdqn/{}", args.domain));
    }
    if args.algo == Algo::Hyar {
        parts.push(format!("preset hyar/{}", args.domain));
    }
    if let Some(path) = &args.config {
        parts.push(format!("--config {}", path.display()));
    }
    if let Some(e) = args.episodes {
        parts.push(format!("--episodes {e}"));
    }
    if let Some(b) = args.beta {
        parts.push(format!("--beta {}", b.name()));
    }
    parts.extend(args.set.iter().map(|s| format!("--set {s}")));
    parts.join(" + ")
}

/// The default run directory, `runs/<domain>__<variant>__<unix_time>` (MP-DQN, HyAR:
/// `runs/<domain>__mpdqn__<unix_time>`, `runs/<domain>__hyar__<unix_time>`).
pub fn default_out(cfg: &Config) -> PathBuf {
    let t = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    let kind = match cfg.algo {
        Algo::Pearl => cfg.variant.to_string(),
        Algo::Mpdqn | Algo::Hyar => cfg.algo.to_string(),
    };
    Path::new("runs").join(format!("{}__{kind}__{t}", cfg.domain))
}

/// Run `pearl train`.
///
/// # Errors
/// Configuration and file errors; [`HostError::TrialsFailed`] when some trials failed (after
/// the others' files, the summary and the plot are written).
pub fn run(args: &TrainArgs) -> Result<RunReport, HostError> {
    let cfg = resolve_config(args)?;
    let out = match (&args.out, args.resume) {
        (Some(out), _) => out.clone(),
        (None, true) => {
            return Err(HostError::Usage(
                "--resume needs --out DIR, the run directory to continue".into(),
            ));
        }
        (None, false) => default_out(&cfg),
    };
    let threads = args.threads.unwrap_or_else(|| {
        std::thread::available_parallelism().map_or(1, std::num::NonZeroUsize::get)
    });
    if threads == 0 {
        return Err(HostError::Usage("--threads must be at least 1".into()));
    }
    let plan = Plan {
        out: out.clone(),
        first_trial: args.first_trial,
        trials: args.trials,
        threads,
        resume: args.resume,
        command: output::command_line(),
        progress: !args.quiet,
        log_every: std::time::Duration::from_secs(args.log_every),
    };
    let learner = match cfg.algo {
        Algo::Pearl => cfg.variant.to_string(),
        Algo::Mpdqn => "MP-DQN".to_string(),
        Algo::Hyar => "HyAR".to_string(),
    };
    eprintln!(
        "pearl train: {} {learner} ({}), trials {}..{}, {} episodes each, {threads} thread(s), into {}",
        cfg.domain,
        config_sources(args),
        args.first_trial,
        args.first_trial.saturating_add(args.trials),
        cfg.episodes,
        out.display()
    );
    let report = match cfg.algo {
        Algo::Pearl => runner::run(&cfg, &plan, trial::run_trial)?,
        Algo::Mpdqn => runner::run(&cfg, &plan, mpdqn::run_mpdqn_trial)?,
        Algo::Hyar => runner::run(&cfg, &plan, hyar::run_hyar_trial)?,
    };
    if !report.skipped.is_empty() {
        eprintln!(
            "kept {} finished trial(s) from the earlier run",
            report.skipped.len()
        );
    }
    println!("{}", report.summary.text());
    if !args.no_plot && report.summary.n_trials > 0 {
        let figure = out.join("plot");
        let series = vec![plot::Series::load(None, std::slice::from_ref(&out))?];
        plot::draw(&series, &figure)?;
        println!(
            "wrote {} and {}",
            figure.with_extension("png").display(),
            figure.with_extension("svg").display()
        );
    }
    println!("run directory: {}", out.display());
    if !report.failed.is_empty() {
        return Err(HostError::TrialsFailed {
            failures: report.failed.clone(),
            out,
        });
    }
    Ok(report)
}
