//! `pearl replay`: run a fixed action sequence through a domain and print the trajectory as CSV.
//!
//! The action file is a CSV with the header `label,p0,p1` (`p1` empty for one-parameter actions,
//! both empty for none). The output has the header `t,o0,o1,…,reward,terminated,success`: row 0
//! is the observation after the reset (reward 0), then one row per action until the episode
//! ends (terminated or truncated) or the actions run out. Floats are printed with 9 significant
//! digits; booleans as 0/1.

use crate::error::HostError;
use envs::any::{AnyEnv, Domain, DomainOptions};
use pearl_core::env::Env;
use pearl_core::rng::Pcg32;
use pearl_core::space::{Action, MAX_PARAMS};
use std::fmt::Write as _;

/// Why a replay failed. Every message names the line or the value at fault.
#[derive(Debug, Clone, PartialEq)]
pub enum ReplayError {
    /// The action file's first line is not `label,p0,p1`.
    BadHeader(String),
    /// A line of the action file could not be read; 1-based line number and the reason.
    BadLine {
        /// 1-based line number in the action file.
        line: usize,
        /// What is wrong.
        reason: String,
    },
    /// The `--start` values are malformed or refused by the domain.
    BadStart(String),
    /// The domain could not be built.
    Domain(String),
}

impl std::fmt::Display for ReplayError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ReplayError::BadHeader(h) => {
                write!(
                    f,
                    "action file line 1: expected the header `label,p0,p1`, found `{h}`"
                )
            }
            ReplayError::BadLine { line, reason } => write!(f, "action file line {line}: {reason}"),
            ReplayError::BadStart(why) => write!(f, "--start: {why}"),
            ReplayError::Domain(why) => write!(f, "domain: {why}"),
        }
    }
}

impl std::error::Error for ReplayError {}

/// Formats `x` with 9 significant digits, like C's `%.9g`.
pub fn fmt_g9(x: f64) -> String {
    if x == 0.0 {
        return "0".to_string();
    }
    if !x.is_finite() {
        return format!("{x}");
    }
    // The exponent after rounding to 9 digits (9.9999999996 -> 1.00000000e1).
    let sci = format!("{x:.8e}");
    let (mantissa, e) = sci.split_once('e').unwrap_or((&sci, "0"));
    let e: i32 = e.parse().unwrap_or(0);
    if (-5..9).contains(&e) {
        let decimals = (8 - e).max(0) as usize;
        let s = format!("{x:.decimals$}");
        trim_zeros(&s)
    } else {
        let m = trim_zeros(mantissa);
        format!("{m}e{}{:02}", if e < 0 { '-' } else { '+' }, e.abs())
    }
}

fn trim_zeros(s: &str) -> String {
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s.to_string()
    }
}

/// Parses the action file text into actions.
///
/// # Errors
/// [`ReplayError::BadHeader`] or [`ReplayError::BadLine`] naming the line.
pub fn parse_actions(text: &str) -> Result<Vec<Action>, ReplayError> {
    Ok(parse_rows(text)?.into_iter().map(|r| r.action).collect())
}

/// One line of the action file: its 1-based number, the action, which parameters it gives.
struct Row {
    line: usize,
    action: Action,
    given: [bool; MAX_PARAMS],
}

fn parse_rows(text: &str) -> Result<Vec<Row>, ReplayError> {
    let mut lines = text.lines().enumerate();
    let header = lines.next().map(|(_, h)| h.trim()).unwrap_or("");
    let cols: Vec<&str> = header.split(',').map(str::trim).collect();
    if cols != ["label", "p0", "p1"] {
        return Err(ReplayError::BadHeader(header.to_string()));
    }
    let mut out = Vec::new();
    for (i, line) in lines {
        let n = i + 1;
        let line = line.trim();
        if line.is_empty() {
            continue;
        }
        let fields: Vec<&str> = line.split(',').map(str::trim).collect();
        if fields.is_empty() || fields.len() > 1 + MAX_PARAMS {
            return Err(ReplayError::BadLine {
                line: n,
                reason: format!(
                    "expected 1 to 3 fields (label,p0,p1), found {}",
                    fields.len()
                ),
            });
        }
        let label: u8 = fields[0].parse().map_err(|_| ReplayError::BadLine {
            line: n,
            reason: format!("label `{}` is not a small non-negative integer", fields[0]),
        })?;
        let mut action = Action::new(label);
        let mut given = [false; MAX_PARAMS];
        for (j, f) in fields[1..].iter().enumerate() {
            if f.is_empty() {
                continue;
            }
            if let Some(g) = given.get_mut(j) {
                *g = true;
            }
            let v: f64 = f.parse().map_err(|_| ReplayError::BadLine {
                line: n,
                reason: format!("p{j} `{f}` is not a number"),
            })?;
            if !v.is_finite() {
                return Err(ReplayError::BadLine {
                    line: n,
                    reason: format!("p{j} `{f}` is not finite"),
                });
            }
            action.params[j] = v;
        }
        out.push(Row {
            line: n,
            action,
            given,
        });
    }
    Ok(out)
}

/// Parses `--start` values (comma-separated numbers).
///
/// # Errors
/// [`ReplayError::BadStart`] naming the value.
pub fn parse_start(text: &str) -> Result<Vec<f64>, ReplayError> {
    text.split(',')
        .map(str::trim)
        .enumerate()
        .map(|(i, s)| {
            s.parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| {
                    ReplayError::BadStart(format!("value {i} `{s}` is not a finite number"))
                })
        })
        .collect()
}

/// Replays `actions` in `domain` and returns the CSV text.
///
/// The environment's randomness comes from `Pcg32::new(seed, 0)`.
///
/// # Errors
/// [`ReplayError`] for an unknown label (naming the action's line) or a refused start.
pub fn replay(
    domain: Domain,
    actions_text: &str,
    start: Option<&str>,
    no_noise: bool,
    seed: u64,
) -> Result<String, ReplayError> {
    let opts = DomainOptions {
        noise: !no_noise,
        ..DomainOptions::default()
    };
    replay_with(domain, actions_text, start, &opts, seed, false).map(|(csv, _)| csv)
}

/// [`replay`] with every domain option (`opts`: noise, Soccer's rules and kick-to), where
/// `clip` lets parameters outside an action's bounds through (the domain clips them,
/// [`pearl_core::space::ActionSpace::clip`]) instead of refusing the file; returns the CSV text
/// and how many parameters were outside their bounds.
///
/// # Errors
/// As [`replay`]; without `clip` also a parameter outside its bounds (naming the line, the
/// value and the bounds).
pub fn replay_with(
    domain: Domain,
    actions_text: &str,
    start: Option<&str>,
    opts: &DomainOptions,
    seed: u64,
    clip: bool,
) -> Result<(String, usize), ReplayError> {
    let mut outside = 0usize;
    let rows = parse_rows(actions_text)?;
    let mut env = AnyEnv::new(domain, opts).map_err(|e| ReplayError::Domain(e.to_string()))?;
    let n_labels = env.action_space().len();
    for r in &rows {
        let a = &r.action;
        let bad = |reason: String| ReplayError::BadLine {
            line: r.line,
            reason,
        };
        let Some(spec) = env.action_space().get(a.label) else {
            return Err(bad(format!(
                "label {} is not an action of {} (0..{})",
                a.label,
                env.id(),
                n_labels
            )));
        };
        let n = spec.params.len();
        for (j, &given) in r.given.iter().enumerate() {
            match spec.params.get(j) {
                Some(_) if !given => {
                    return Err(bad(format!(
                        "action {} of {} takes {n} parameter(s); p{j} is missing",
                        a.label,
                        env.id()
                    )));
                }
                Some(p) if !(p.low..=p.high).contains(&a.params[j]) => {
                    if clip {
                        outside += 1;
                        continue;
                    }
                    return Err(bad(format!(
                        "p{j} = {} is outside [{}, {}], the range of parameter {j} of action {} of {}; \
                         fix the value, or pass --clip to let the domain clip it",
                        a.params[j],
                        p.low,
                        p.high,
                        a.label,
                        env.id()
                    )));
                }
                None if given => {
                    return Err(bad(format!(
                        "action {} of {} takes {n} parameter(s), but p{j} is given; leave it empty",
                        a.label,
                        env.id()
                    )));
                }
                _ => {}
            }
        }
    }
    let actions: Vec<Action> = rows.into_iter().map(|r| r.action).collect();
    let mut rng = Pcg32::new(seed, 0);
    let obs = match start {
        Some(s) => {
            let values = parse_start(s)?;
            env.reset_from(&values, &mut rng)
                .map_err(|e| ReplayError::BadStart(e.to_string()))?
        }
        None => env.reset(&mut rng),
    };
    let mut out = String::from("t");
    for i in 0..obs.len() {
        let _ = write!(out, ",o{i}");
    }
    out.push_str(",reward,terminated,success\n");
    let row = |out: &mut String, t: usize, obs: &[f64], r: f64, term: bool, succ: bool| {
        let _ = write!(out, "{t}");
        for &x in obs {
            let _ = write!(out, ",{}", fmt_g9(x));
        }
        let _ = writeln!(out, ",{},{},{}", fmt_g9(r), u8::from(term), u8::from(succ));
    };
    row(&mut out, 0, &obs, 0.0, false, false);
    for (t, a) in actions.iter().enumerate() {
        let step = env.step(a, &mut rng);
        row(
            &mut out,
            t + 1,
            &step.obs,
            step.reward,
            step.terminated,
            step.info.success,
        );
        if step.done() {
            break;
        }
    }
    Ok((out, outside))
}

/// `pearl replay`: reads the action file, replays it, prints the CSV to stdout.
///
/// # Errors
/// A [`HostError`] naming the file, line or value at fault.
pub fn run(args: &crate::cli::ReplayArgs) -> Result<(), HostError> {
    let text = std::fs::read_to_string(&args.actions)
        .map_err(|e| HostError::io("read", &args.actions, e))?;
    let opts = DomainOptions {
        noise: !args.no_noise,
        soccer_variant: args.soccer_variant,
        kick_to: args.kick_to,
    };
    let (csv, outside) = replay_with(
        args.domain,
        &text,
        args.start.as_deref(),
        &opts,
        args.seed,
        args.clip,
    )
    .map_err(|e| match &e {
        ReplayError::BadLine { line, reason } => {
            HostError::parse(&args.actions, Some(*line as u64), reason.clone())
        }
        ReplayError::BadHeader(_) => HostError::parse(&args.actions, Some(1), e.to_string()),
        _ => HostError::Usage(e.to_string()),
    })?;
    print!("{csv}");
    if outside > 0 {
        eprintln!(
            "pearl replay: {outside} parameter(s) of {} were outside their action's bounds and clipped by the domain (--clip)",
            args.actions.display()
        );
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn g9_formatting() {
        assert_eq!(fmt_g9(0.0), "0");
        assert_eq!(fmt_g9(0.2), "0.2");
        assert_eq!(fmt_g9(-0.199), "-0.199");
        assert_eq!(fmt_g9(1.0 / 3.0), "0.333333333");
        assert_eq!(fmt_g9(10000.0), "10000");
        assert_eq!(fmt_g9(123456789.4), "123456789");
        assert_eq!(fmt_g9(1.5e-7), "1.5e-07");
        assert_eq!(fmt_g9(9.9999999996), "10");
        assert_eq!(fmt_g9(2.0e12), "2e+12");
    }

    #[test]
    fn parse_errors_name_the_line() {
        assert!(matches!(
            parse_actions("a,b\n"),
            Err(ReplayError::BadHeader(_))
        ));
        let e = parse_actions("label,p0,p1\n0,0.1,\n1,abc,\n").unwrap_err();
        assert_eq!(
            e,
            ReplayError::BadLine {
                line: 3,
                reason: "p0 `abc` is not a number".into()
            }
        );
        assert!(e.to_string().contains("line 3"));
        let e = parse_actions("label,p0,p1\n-1,0,\n").unwrap_err();
        assert!(matches!(e, ReplayError::BadLine { line: 2, .. }));
        assert_eq!(
            parse_actions("label,p0,p1\n0,0.5,\n\n2,1,2\n")
                .unwrap()
                .len(),
            2
        );
        assert!(parse_start("0.1, x").is_err());
        assert_eq!(parse_start("0.1,0.2").unwrap(), vec![0.1, 0.2]);
    }
}
