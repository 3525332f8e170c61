//! `pearl bench`: the cost of whole trials, split into acting and learning (training episodes),
//! greedy evaluation, and refinement.
//!
//! Each repeat runs trial `seed` of the resolved configuration through [`pearl_core::agent::Agent::run`] on one
//! thread and attributes the time between consecutive events to the phase the event closes (a
//! training episode, an evaluation, a refinement). The report gives the median over repeats of
//! each part; the same seed is used every time, so the work is identical and only the machine's
//! noise varies.
//!
//! `--algo mpdqn` times an MP-DQN trial ([`crate::mpdqn`]) the same way (training episodes and
//! greedy evaluations; no refinement) and adds the cost of one decision: the training
//! episodes' time over their decisions (an action choice, the environment's step, the store
//! and the update that follows). `--algo hyar` times a HyAR trial ([`crate::hyar`]) so, the
//! warm-up and the VAE's pre-training apart (`warmup_s`); its cost per decision is that of a
//! TD3-phase step with its updates.

use std::time::Instant;

use pearl_core::agent::Event;
use serde::Serialize;

use crate::cli::BenchArgs;
use crate::config::{Algo, Config, Origin};
use crate::error::HostError;
use crate::output::write_atomic;
use crate::presets;
use crate::trial::{self, with_agent};

/// One repeat's times, in seconds.
#[derive(Clone, Copy, Debug, Serialize, PartialEq)]
pub struct BenchTimes {
    /// The whole trial.
    pub total_s: f64,
    /// Training episodes: acting, TD(λ) and statistics.
    pub act_learn_s: f64,
    /// Greedy evaluations.
    pub eval_s: f64,
    /// Refinement phases.
    pub refine_s: f64,
}

/// What `pearl bench` measured.
#[derive(Clone, Debug, Serialize)]
pub struct BenchReport {
    /// Domain name.
    pub domain: String,
    /// The learner.
    pub algo: String,
    /// Variant name.
    pub variant: String,
    /// Preset family.
    pub preset: String,
    /// Training episodes per trial.
    pub episodes: u32,
    /// The trial index (seed).
    pub seed: u64,
    /// Primitive training steps per trial.
    pub train_steps: u64,
    /// Final abstract states.
    pub abstract_states: usize,
    /// Final abstract actions.
    pub abstract_actions: usize,
    /// Every repeat.
    pub repeats: Vec<BenchTimes>,
    /// The per-part medians over repeats.
    pub median: BenchTimes,
    /// `--algo mpdqn`: the median over repeats of the training time per decision, in
    /// milliseconds (an action choice, the step, the store and the update).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub decision_ms: Option<f64>,
    /// `--algo hyar`: the median over repeats of the warm-up and the VAE's pre-training, in
    /// seconds (inside `total_s`, outside the other parts).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub warmup_s: Option<f64>,
}

fn median(mut xs: Vec<f64>) -> f64 {
    xs.sort_by(f64::total_cmp);
    let n = xs.len();
    if n == 0 {
        0.0
    } else if n % 2 == 1 {
        xs[n / 2]
    } else {
        0.5 * (xs[n / 2 - 1] + xs[n / 2])
    }
}

/// Runs the benchmark and prints (and optionally writes) the report.
///
/// # Errors
/// A [`HostError`] for a bad configuration or an unwritable output file.
pub fn run(args: &BenchArgs) -> Result<BenchReport, HostError> {
    // Arguments first: nothing is timed for an output that cannot be written.
    if args.repeats == 0 {
        return Err(HostError::Usage(
            "--repeats 0: the benchmark needs at least 1 repeat".into(),
        ));
    }
    if let Some(out) = &args.out {
        crate::output::check_out_file(out, "--out")?;
    }
    let variant = args.variant;
    let preset = presets::find(args.preset, args.domain, variant).ok_or_else(|| {
        HostError::Usage(format!(
            "no {} preset for {} {}",
            args.preset.as_str(),
            args.domain.name(),
            variant.name()
        ))
    })?;
    let mut cfg = match args.algo {
        Algo::Pearl => preset.resolve(&[]).map_err(HostError::Config)?,
        Algo::Mpdqn => {
            let mp = presets::find_mpdqn(args.domain).ok_or_else(|| {
                HostError::Usage(format!("no MP-DQN preset for {}", args.domain.name()))
            })?;
            let text = mp.over(preset).map_err(HostError::Config)?;
            Config::resolve(&text, Origin::Preset(mp.name()), &[]).map_err(HostError::Config)?
        }
        Algo::Hyar => {
            let hp = crate::hyar::find_preset(args.domain).ok_or_else(|| {
                HostError::Usage(format!("no HyAR preset for {}", args.domain.name()))
            })?;
            let text = hp.over(preset).map_err(HostError::Config)?;
            Config::resolve(&text, Origin::Preset(hp.name()), &[]).map_err(HostError::Config)?
        }
    };
    if let Some(e) = args.episodes {
        cfg.episodes = e;
        if let Some(mp) = &mut cfg.mpdqn {
            mp.episodes = u64::from(e);
        }
        if let Some(hy) = &mut cfg.hyar {
            hy.episodes = u64::from(e);
        }
    }
    cfg.validate().map_err(HostError::Config)?;
    if args.algo != Algo::Pearl {
        return finish(args, &cfg, baseline_repeats(args, &cfg)?);
    }
    let mut repeats = Vec::new();
    let mut train_steps = 0u64;
    let mut sizes = (0, 0);
    for r in 0..args.repeats {
        let times = with_agent(&cfg, args.seed, |agent, env, streams| {
            let mut t = BenchTimes {
                total_s: 0.0,
                act_learn_s: 0.0,
                eval_s: 0.0,
                refine_s: 0.0,
            };
            let mut steps = 0u64;
            let start = Instant::now();
            let mut last = start;
            let result = agent.run(env, streams, cfg.episodes, |event, _| {
                let now = Instant::now();
                let dt = now.duration_since(last).as_secs_f64();
                last = now;
                match event {
                    Event::Episode(_, s) => {
                        t.act_learn_s += dt;
                        steps += u64::from(s.steps);
                    }
                    Event::Eval(..) => t.eval_s += dt,
                    Event::Refine(..) => t.refine_s += dt,
                }
            });
            t.total_s = start.elapsed().as_secs_f64();
            let abs = agent.abstraction();
            result
                .map(|()| (t, steps, (abs.num_states(), abs.num_actions())))
                .map_err(|fault| trial::fault_message(args.seed, &fault))
        })
        .map_err(|e| HostError::Usage(e.to_string()))?
        .map_err(HostError::Usage)?;
        if !args.quiet {
            eprintln!(
                "repeat {}: total {:.3} s (act+learn {:.3}, eval {:.3}, refine {:.3})",
                r + 1,
                times.0.total_s,
                times.0.act_learn_s,
                times.0.eval_s,
                times.0.refine_s
            );
        }
        repeats.push(times.0);
        train_steps = times.1;
        sizes = times.2;
    }
    finish(
        args,
        &cfg,
        Repeats {
            times: repeats,
            train_steps,
            sizes,
            warmup: Vec::new(),
        },
    )
}

/// What the repeats measured.
struct Repeats {
    times: Vec<BenchTimes>,
    train_steps: u64,
    sizes: (usize, usize),
    /// HyAR: each repeat's warm-up and pre-training, in seconds.
    warmup: Vec<f64>,
}

/// Times `args.repeats` MP-DQN or HyAR trials of `cfg`.
fn baseline_repeats(args: &BenchArgs, cfg: &Config) -> Result<Repeats, HostError> {
    let mut times = Vec::new();
    let mut warmup = Vec::new();
    let mut train_steps = 0u64;
    for r in 0..args.repeats {
        let mut t = BenchTimes {
            total_s: 0.0,
            act_learn_s: 0.0,
            eval_s: 0.0,
            refine_s: 0.0,
        };
        let mut steps = 0u64;
        let start = Instant::now();
        let last = std::cell::Cell::new(start);
        let mut on_progress = |p| {
            let now = Instant::now();
            let dt = now.duration_since(last.get()).as_secs_f64();
            last.set(now);
            match p {
                crate::trial::Progress::Episode(e) => {
                    t.act_learn_s += dt;
                    steps += u64::from(e.steps);
                }
                crate::trial::Progress::Eval(_) => t.eval_s += dt,
            }
        };
        let result = if cfg.algo == Algo::Hyar {
            let mut on_warmup = |_: &crate::output::Warmup| {
                let now = Instant::now();
                warmup.push(now.duration_since(start).as_secs_f64());
                last.set(now);
            };
            crate::hyar::run_hyar_trial_with(cfg, args.seed, &mut on_warmup, &mut on_progress)
        } else {
            crate::mpdqn::run_mpdqn_trial(cfg, args.seed, &mut on_progress)
        };
        result.map_err(|e| HostError::Usage(e.to_string()))?;
        t.total_s = start.elapsed().as_secs_f64();
        if !args.quiet {
            eprintln!(
                "repeat {}: total {:.3} s (act+learn {:.3}, eval {:.3}), {:.3} ms per decision",
                r + 1,
                t.total_s,
                t.act_learn_s,
                t.eval_s,
                1e3 * t.act_learn_s / steps.max(1) as f64
            );
        }
        times.push(t);
        train_steps = steps;
    }
    Ok(Repeats {
        times,
        train_steps,
        sizes: (0, 0),
        warmup,
    })
}

/// The report of `measured`: printed, and written to `--out`.
fn finish(args: &BenchArgs, cfg: &Config, measured: Repeats) -> Result<BenchReport, HostError> {
    let Repeats {
        times: repeats,
        train_steps,
        sizes,
        warmup,
    } = measured;
    let warmup_s = (cfg.algo == Algo::Hyar).then(|| median(warmup));
    let pick = |f: fn(&BenchTimes) -> f64| median(repeats.iter().map(f).collect());
    let decision_ms = (!cfg.algo.is_pearl()).then(|| {
        median(
            repeats
                .iter()
                .map(|t| 1e3 * t.act_learn_s / train_steps.max(1) as f64)
                .collect(),
        )
    });
    let report = BenchReport {
        domain: args.domain.name().to_string(),
        algo: cfg.algo.to_string(),
        variant: args.variant.name().to_string(),
        preset: args.preset.as_str().to_string(),
        episodes: cfg.episodes,
        seed: args.seed,
        train_steps,
        abstract_states: sizes.0,
        abstract_actions: sizes.1,
        median: BenchTimes {
            total_s: pick(|t| t.total_s),
            act_learn_s: pick(|t| t.act_learn_s),
            eval_s: pick(|t| t.eval_s),
            refine_s: pick(|t| t.refine_s),
        },
        repeats,
        decision_ms,
        warmup_s,
    };
    let m = &report.median;
    println!(
        "{} {} ({} preset), trial {}, {} episodes, {} training steps, {} states / {} actions at the end",
        report.domain,
        match cfg.algo {
            Algo::Pearl => report.variant.as_str(),
            Algo::Mpdqn => "MP-DQN",
            Algo::Hyar => "HyAR",
        },
        report.preset,
        report.seed,
        report.episodes,
        report.train_steps,
        report.abstract_states,
        report.abstract_actions
    );
    println!(
        "median of {}: total {:.3} s = act+learn {:.3} s + evaluation {:.3} s + refinement {:.3} s; {:.0} training episodes/s",
        report.repeats.len(),
        m.total_s,
        m.act_learn_s,
        m.eval_s,
        m.refine_s,
        f64::from(report.episodes) / m.total_s.max(1e-12)
    );
    match (report.decision_ms, report.warmup_s) {
        (Some(ms), None) => println!(
            "MP-DQN: median {ms:.3} ms per decision (action choice, step, store and update; wall time)"
        ),
        (Some(ms), Some(w)) => println!(
            "HyAR: median {ms:.3} ms per TD3-phase step (action choice, step, store and updates; wall time); warm-up and VAE pre-training {w:.3} s (in the total)"
        ),
        _ => {}
    }
    if let Some(out) = &args.out {
        let json = serde_json::to_string_pretty(&report)
            .map_err(|e| HostError::Usage(format!("bench report: {e}")))?;
        write_atomic(out, json.as_bytes())?;
    }
    Ok(report)
}
