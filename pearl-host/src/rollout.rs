//! `pearl rollout`: run an exported policy blob against its domain, exactly as the firmware
//! does, and compare the fixed-point policy with the `f32` one.
//!
//! [`rollout`] decodes the blob with [`Policy::from_bytes`], builds the domain the blob names and
//! calls [`pearl_core::policy::rollout`] — the same function, environment code and random
//! streams as the firmware, so the printed line ([`RolloutReport`]'s `Display`) is identical.

use envs::any::{AnyEnv, Domain, DomainOptions};
use pearl_core::env::Env;
use pearl_core::policy::{self, Arith, DecodeError, Policy};
use pearl_core::rng::Pcg32;
use pearl_core::space::VarKind;

pub use pearl_core::policy::RolloutReport;

/// Why a blob could not be rolled out.
#[derive(Debug)]
#[non_exhaustive]
pub enum RolloutError {
    /// The blob does not decode.
    Decode(DecodeError),
    /// The blob's domain tag or settings name no known domain.
    UnknownDomain(u8),
    /// The domain could not be built.
    Env(String),
    /// The blob's spaces are not the domain's.
    SpaceMismatch(Domain),
}

impl std::fmt::Display for RolloutError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            RolloutError::Decode(e) => write!(f, "policy blob: {e}"),
            RolloutError::UnknownDomain(t) => {
                write!(f, "policy blob: domain tag {t} or its settings are unknown")
            }
            RolloutError::Env(e) => write!(f, "domain: {e}"),
            RolloutError::SpaceMismatch(d) => {
                write!(f, "policy blob: its state or action space is not {d}'s")
            }
        }
    }
}

impl std::error::Error for RolloutError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            RolloutError::Decode(e) => Some(e),
            _ => None,
        }
    }
}

/// The decoded policy and the environment it names.
///
/// # Errors
/// [`RolloutError`].
pub fn open(bytes: &[u8]) -> Result<(Policy<'_>, AnyEnv, Domain, DomainOptions), RolloutError> {
    let policy = Policy::from_bytes(bytes).map_err(RolloutError::Decode)?;
    let (Some(domain), Some(opts)) = (
        Domain::from_tag(policy.domain()),
        DomainOptions::from_settings(policy.settings()),
    ) else {
        return Err(RolloutError::UnknownDomain(policy.domain()));
    };
    let env = AnyEnv::new(domain, &opts).map_err(|e| RolloutError::Env(e.to_string()))?;
    if !policy.matches(env.observation_space(), env.action_space()) {
        return Err(RolloutError::SpaceMismatch(domain));
    }
    Ok((policy, env, domain, opts))
}

/// `episodes` greedy episodes of the blob's policy from trial seed `seed`, in `f32` or (with
/// `fixed`) Q16.16 arithmetic.
///
/// # Errors
/// [`RolloutError`].
pub fn rollout(
    bytes: &[u8],
    episodes: u32,
    seed: u64,
    fixed: bool,
) -> Result<RolloutReport, RolloutError> {
    let (policy, mut env, _, _) = open(bytes)?;
    let arith = if fixed { Arith::Fixed } else { Arith::F32 };
    Ok(policy::rollout(&policy, &mut env, episodes, seed, arith))
}

/// [`rollout`] with its trace: the report (the same, to the bit) and every primitive step as a
/// CSV row, under the header `episode, step, leaf, escape, label, action, param_0 …, <state
/// variables>, reward, success, done` (the leaf is the blob's leaf index of the observation in
/// the rollout's arithmetic; `escape` is 1 when the step was the stuck escape's random action;
/// `param_<i>` is empty where the action's label has fewer parameters; the state variables are
/// named as `pearl tree` names them). Numbers are in Rust's shortest round-trip form.
///
/// # Errors
/// [`RolloutError`].
pub fn rollout_trace(
    bytes: &[u8],
    episodes: u32,
    seed: u64,
    fixed: bool,
) -> Result<(RolloutReport, Vec<u8>), RolloutError> {
    let (policy, mut env, domain, _) = open(bytes)?;
    let arith = if fixed { Arith::Fixed } else { Arith::F32 };
    let n_params: Vec<usize> = env
        .action_space()
        .actions()
        .iter()
        .map(|a| a.params.len())
        .collect();
    let width = n_params.iter().copied().max().unwrap_or(0);
    let vars = crate::tree_dot::var_names(domain.name(), env.observation_space().len());
    let mut header: Vec<String> = ["episode", "step", "leaf", "escape", "label", "action"]
        .iter()
        .map(|s| s.to_string())
        .collect();
    header.extend((0..width).map(|i| format!("param_{i}")));
    header.extend(vars);
    header.extend(["reward", "success", "done"].iter().map(|s| s.to_string()));
    let mut w = csv::Writer::from_writer(Vec::new());
    // Writing to memory cannot fail.
    let _ = w.write_record(&header);
    let report = policy::rollout_traced(&policy, &mut env, episodes, seed, arith, |st| {
        let label = st.action.label;
        let used = n_params.get(usize::from(label)).copied().unwrap_or(0);
        let mut row = vec![
            st.episode.to_string(),
            st.step.to_string(),
            policy.leaf_of(st.obs, arith).to_string(),
            u8::from(st.escape).to_string(),
            label.to_string(),
            domain.action_name(label).to_string(),
        ];
        row.extend((0..width).map(|i| match st.action.params.get(i) {
            Some(p) if i < used => p.to_string(),
            _ => String::new(),
        }));
        row.extend(st.obs.iter().map(|x| x.to_string()));
        row.push(st.reward.to_string());
        row.push(u8::from(st.success).to_string());
        row.push(u8::from(st.done).to_string());
        let _ = w.write_record(&row);
    });
    Ok((report, w.into_inner().unwrap_or_default()))
}

/// How the fixed-point policy compares with the `f32` one (see [`compare_fixed`]).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct FixedComparison {
    /// States compared.
    pub states: u64,
    /// States whose leaf (abstract state, hence greedy abstract action) differs.
    pub leaf_differs: u64,
    /// States whose action label differs.
    pub label_differs: u64,
    /// Largest |parameter difference| of the midpoint actions where the leaves agree.
    pub max_param_diff: f64,
}

/// Compares [`Arith::Fixed`] with [`Arith::F32`] on `samples` states drawn uniformly from the
/// blob's state space (integers and flags uniform over their integers) with `Pcg32` seed
/// `seed`, plus every state visited by `episodes` f32 rollout episodes (the states the policy
/// meets).
///
/// # Errors
/// [`RolloutError`].
pub fn compare_fixed(
    bytes: &[u8],
    samples: u64,
    episodes: u32,
    seed: u64,
) -> Result<FixedComparison, RolloutError> {
    let (policy, mut env, _, _) = open(bytes)?;
    let space = env.observation_space().clone();
    let mut out = FixedComparison::default();
    let compare = |obs: &[f64], out: &mut FixedComparison| {
        out.states += 1;
        let lf = policy.leaf_of(obs, Arith::F32);
        let lx = policy.leaf_of(obs, Arith::Fixed);
        let af = policy.act_with(obs, Arith::F32, pearl_core::apt::Sampling::Midpoint, None);
        let ax = policy.act_with(obs, Arith::Fixed, pearl_core::apt::Sampling::Midpoint, None);
        if lf != lx {
            out.leaf_differs += 1;
        }
        if af.label != ax.label {
            out.label_differs += 1;
        } else if lf == lx {
            for (p, q) in af.params.iter().zip(ax.params.iter()) {
                out.max_param_diff = out.max_param_diff.max((p - q).abs());
            }
        }
    };
    let mut rng = Pcg32::new(seed, 11);
    let mut obs = Vec::with_capacity(space.len());
    for _ in 0..samples {
        obs.clear();
        for v in space.vars() {
            obs.push(match v.kind {
                VarKind::Continuous => rng.uniform(v.low, v.high),
                VarKind::Integer | VarKind::Flag => {
                    let n = (v.high - v.low) as u32 + 1;
                    v.low + f64::from(rng.below(n))
                }
            });
        }
        compare(&obs, &mut out);
    }
    let mut env_rng = Pcg32::from_seed_stream(seed, 4);
    for _ in 0..episodes {
        let mut o = env.reset(&mut env_rng);
        for _ in 0..policy.horizon() {
            compare(&o, &mut out);
            let a = policy.act(&o);
            let step = env.step(&a, &mut env_rng);
            let done = step.done();
            o = step.obs;
            if done {
                break;
            }
        }
    }
    Ok(out)
}

/// `pearl rollout`: prints the rollout's report line (the firmware prints the same).
///
/// # Errors
/// A [`crate::error::HostError`] for an unreadable file or an invalid policy.
pub fn run(args: &crate::cli::RolloutArgs) -> Result<(), crate::error::HostError> {
    use crate::error::HostError;
    if args.episodes == 0 {
        return Err(HostError::Usage(
            "--episodes 0: a rollout needs at least 1 episode (a success rate of no episodes is \
             undefined)"
                .into(),
        ));
    }
    if let Some(path) = &args.trace {
        crate::output::check_out_file(path, "--trace")?;
    }
    let bytes = std::fs::read(&args.policy).map_err(|e| HostError::io("read", &args.policy, e))?;
    let parse = |e: RolloutError| HostError::parse(&args.policy, None, e.to_string());
    match &args.trace {
        None => {
            let report = rollout(&bytes, args.episodes, args.seed, args.fixed).map_err(parse)?;
            println!("{report}");
        }
        Some(path) => {
            let (report, csv) =
                rollout_trace(&bytes, args.episodes, args.seed, args.fixed).map_err(parse)?;
            crate::output::write_atomic(path, &csv)?;
            println!("{report}");
            eprintln!(
                "trace: {} steps written to {}",
                report.steps,
                path.display()
            );
        }
    }
    Ok(())
}
