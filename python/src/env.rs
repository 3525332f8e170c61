//! `CoreEnv`: one of pearl's domains ([`AnyEnv`]) and the seeded generator it draws from, as
//! a Python object. The Gymnasium classes of `pearl_rs.envs` hold one and add the spaces,
//! numpy arrays and the episode bookkeeping Gymnasium asks for; every step is the domain's own
//! [`Env::step`].

use envs::any::{AnyEnv, Domain, DomainOptions};
use envs::soccer::{KickTo, SoccerVariant};
use pearl_core::env::Env;
use pearl_core::rng::Pcg32;
use pearl_core::space::{Action, MAX_PARAMS, ParamKind, VarKind};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyBytes;

use crate::args::int_arg;
use crate::render;

/// The kebab-case name of a state variable's kind.
fn var_kind(kind: VarKind) -> &'static str {
    match kind {
        VarKind::Continuous => "continuous",
        VarKind::Integer => "integer",
        VarKind::Flag => "flag",
    }
}

/// The domain named `name` (`office`, `pinball`, `transport`, `soccer`), or a `ValueError`
/// naming the argument `arg` and the choices.
pub fn parse_domain(arg: &str, name: &str) -> PyResult<Domain> {
    Domain::from_name(name).ok_or_else(|| {
        PyValueError::new_err(format!(
            "{arg}: unknown domain {name:?}; choose one of \"office\", \"pinball\", \"transport\", \"soccer\""
        ))
    })
}

/// Soccer's rules by name (`pearl` or `gym-goal`).
fn parse_soccer_variant(name: &str) -> PyResult<SoccerVariant> {
    match name {
        "pearl" => Ok(SoccerVariant::Pearl),
        "gym-goal" => Ok(SoccerVariant::GymGoal),
        _ => Err(PyValueError::new_err(format!(
            "soccer_variant: unknown value {name:?}; choose \"pearl\" or \"gym-goal\""
        ))),
    }
}

/// Soccer's kick-to target by name (`upstream-x` or `corrected`).
fn parse_kick_to(name: &str) -> PyResult<KickTo> {
    match name {
        "upstream-x" => Ok(KickTo::UpstreamX),
        "corrected" => Ok(KickTo::Corrected),
        _ => Err(PyValueError::new_err(format!(
            "kick_to: unknown value {name:?}; choose \"upstream-x\" or \"corrected\""
        ))),
    }
}

/// One of pearl's domains and the generator every random draw of its episodes comes from.
///
/// `CoreEnv(domain, noise=True, soccer_variant="pearl", kick_to="upstream-x")`. The generator
/// is set by `seed(seed, stream=None)`: without a stream it is `pearl replay --seed SEED`'s
/// (`Pcg32::new(seed, 0)`); with stream `k` it is the trial generator of purpose `k` of trial
/// `seed` (`Pcg32::from_seed_stream(seed, k)`; `pearl rollout` and the greedy evaluation use
/// `k = 4`). Resets without a new seed continue the stream.
#[pyclass(module = "pearl_rs._core")]
pub struct CoreEnv {
    env: AnyEnv,
    rng: Pcg32,
    /// The last observation (what `render` draws).
    obs: Vec<f64>,
    /// Steps the last call ran: 0 after a reset, 1 after a step (Soccer: its simulator ticks).
    ticks: u32,
}

#[pymethods]
impl CoreEnv {
    #[new]
    #[pyo3(signature = (domain, noise = true, soccer_variant = "pearl", kick_to = "upstream-x"))]
    fn new(domain: &str, noise: bool, soccer_variant: &str, kick_to: &str) -> PyResult<Self> {
        let domain = parse_domain("domain", domain)?;
        let opts = DomainOptions {
            noise,
            soccer_variant: parse_soccer_variant(soccer_variant)?,
            kick_to: parse_kick_to(kick_to)?,
        };
        let env = AnyEnv::new(domain, &opts)
            .map_err(|e| PyRuntimeError::new_err(format!("{domain}: {e}")))?;
        Ok(CoreEnv {
            env,
            rng: Pcg32::new(0, 0),
            obs: Vec::new(),
            ticks: 0,
        })
    }

    /// The domain's versioned id, e.g. `"Office-v0"`.
    #[getter]
    fn id(&self) -> &'static str {
        self.env.id()
    }

    /// The domain's lower-case name (`office`, `pinball`, `transport`, `soccer`).
    #[getter]
    fn domain(&self) -> &'static str {
        self.env.domain().name()
    }

    /// The observation space: `(low, high, kinds)`, one entry per state variable, each kind
    /// `"continuous"`, `"integer"` or `"flag"`.
    fn observation_space(&self) -> (Vec<f64>, Vec<f64>, Vec<&'static str>) {
        let vars = self.env.observation_space().vars();
        (
            vars.iter().map(|v| v.low).collect(),
            vars.iter().map(|v| v.high).collect(),
            vars.iter().map(|v| var_kind(v.kind)).collect(),
        )
    }

    /// The parameterized action space: per action label, its parameters as `(low, high,
    /// integer)`.
    fn action_space(&self) -> Vec<Vec<(f64, f64, bool)>> {
        self.env
            .action_space()
            .actions()
            .iter()
            .map(|a| {
                a.params
                    .iter()
                    .map(|p| (p.low, p.high, p.kind == ParamKind::Integer))
                    .collect()
            })
            .collect()
    }

    /// The name of action `label` (e.g. `"move_right"`).
    fn action_name(&self, label: u8) -> PyResult<&'static str> {
        self.check_label(i64::from(label))?;
        Ok(self.env.domain().action_name(label))
    }

    /// Sets the generator: `Pcg32::new(seed, 0)` without `stream` (as `pearl replay --seed`),
    /// `Pcg32::from_seed_stream(seed, stream)` with one.
    #[pyo3(signature = (seed, stream = None))]
    fn seed(&mut self, seed: &Bound<'_, PyAny>, stream: Option<&Bound<'_, PyAny>>) -> PyResult<()> {
        let seed: u64 = int_arg(seed, "seed", "0..2**64")?;
        let stream: Option<u64> = stream
            .map(|k| int_arg(k, "stream", "0..2**64"))
            .transpose()?;
        self.rng = match stream {
            None => Pcg32::new(seed, 0),
            Some(k) => Pcg32::from_seed_stream(seed, k),
        };
        Ok(())
    }

    /// Starts an episode from the domain's own start distribution; the first observation.
    fn reset(&mut self) -> Vec<f64> {
        let obs = self.env.reset(&mut self.rng);
        self.obs = obs.to_vec();
        self.ticks = 0;
        self.obs.clone()
    }

    /// Starts an episode from `start` (the state vector; Soccer: the player's y, as
    /// `pearl replay --start`); a `ValueError` saying what is wrong with it otherwise.
    fn reset_from(&mut self, start: Vec<f64>) -> PyResult<Vec<f64>> {
        let obs = self
            .env
            .reset_from(&start, &mut self.rng)
            .map_err(|e| PyValueError::new_err(format!("options[\"start\"]: {e}")))?;
        self.obs = obs.to_vec();
        self.ticks = 0;
        Ok(self.obs.clone())
    }

    /// One primitive step of action `label` with parameters `p0`, `p1` (those the label does
    /// not take are ignored; values outside the bounds are clipped by the domain):
    /// `(obs, reward, terminated, truncated, success)`.
    #[pyo3(signature = (label, p0 = 0.0, p1 = 0.0))]
    fn step(
        &mut self,
        label: i64,
        p0: f64,
        p1: f64,
    ) -> PyResult<(Vec<f64>, f64, bool, bool, bool)> {
        let label = self.check_label(label)?;
        let n = self.env.action_space().actions()[usize::from(label)]
            .params
            .len();
        let params = [p0, p1];
        if let Some(j) = params
            .iter()
            .take(n.min(MAX_PARAMS))
            .position(|p| !p.is_finite())
        {
            return Err(PyValueError::new_err(format!(
                "action: parameter {j} of action {label} is {}, not a finite number",
                params[j]
            )));
        }
        let step = self.env.step(&Action::with2(label, p0, p1), &mut self.rng);
        self.obs = step.obs.to_vec();
        self.ticks = match &self.env {
            AnyEnv::Soccer(s) => s.last_ticks(),
            _ => 1,
        };
        Ok((
            self.obs.clone(),
            step.reward,
            step.terminated,
            step.truncated,
            step.info.success,
        ))
    }

    /// Steps the last call ran: 0 after a reset, 1 after a step; Soccer: the simulator ticks
    /// of the last action (gym-goal's `steps`, 0 for the capped 100th action).
    #[getter]
    fn last_ticks(&self) -> u32 {
        self.ticks
    }

    /// Whether this domain has a map to draw (Office, Transport, Pinball).
    #[getter]
    fn has_map(&self) -> bool {
        render::has_map(self.env.domain())
    }

    /// The map with the agent at the last observation, as `width × height × 3` RGB bytes
    /// (row-major); a `ValueError` for a domain without a map or a size out of 16..=2048.
    #[pyo3(signature = (width = 400, height = 400))]
    fn render<'py>(
        &self,
        py: Python<'py>,
        width: u32,
        height: u32,
    ) -> PyResult<Bound<'py, PyBytes>> {
        if !(16..=2048).contains(&width) || !(16..=2048).contains(&height) {
            return Err(PyValueError::new_err(format!(
                "width, height: must be in 16..=2048, got {width} × {height}"
            )));
        }
        let pixels =
            render::draw(&self.env, &self.obs, width, height).map_err(PyValueError::new_err)?;
        Ok(PyBytes::new(py, &pixels))
    }
}

impl CoreEnv {
    /// `label` as a label of this domain, or a `ValueError` naming the action and the range.
    fn check_label(&self, label: i64) -> PyResult<u8> {
        let n = self.env.action_space().len();
        match u8::try_from(label) {
            Ok(l) if usize::from(l) < n => Ok(l),
            _ => Err(PyValueError::new_err(format!(
                "action: label {label} is not an action of {} (labels 0..{n})",
                self.env.id()
            ))),
        }
    }
}
