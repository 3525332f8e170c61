//! `train_env(...)`: PEARL on a user's own Python Gymnasium environment.
//!
//! [`PyEnv`] implements pearl-core's [`Env`] over a Python adapter object (made by
//! `pearl_rs.train_env` from the Gymnasium environment, its spaces already checked): every
//! `reset` and `step` calls into Python with the GIL held. The episode's randomness stays
//! pearl's: each reset passes the Python environment a seed drawn from the trial's
//! environment stream, so a trial is reproducible from its index as with pearl's own domains.
//!
//! A Python exception inside the environment cannot cross pearl-core's `Env` (it has no
//! error path): [`PyEnv`] keeps the first one, ends the episode with a NaN reward so that the
//! agent stops the trial ([`pearl_core::agent::EnvFault`]), and `train_env` raises it.

use pearl_core::agent::{Agent, Event};
use pearl_core::env::{Env, Info, StartError, Step};
use pearl_core::rng::Pcg32;
use pearl_core::space::{Action, ActionSpace, ActionSpec, Obs, Param, StateSpace, Var, obs_from};
use pearl_host::config::{Origin, Override, Variant};
use pearl_host::learner::{OwnedStorage, StorageSizes};
use pearl_host::{presets, trial};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::train::host_err;

/// A Python environment as pearl-core's [`Env`].
pub struct PyEnv<'py> {
    adapter: Bound<'py, PyAny>,
    obs_space: StateSpace,
    act_space: ActionSpace,
    /// The first Python exception the environment raised (then every call ends at once).
    error: Option<PyErr>,
    /// Reused argument list of the step call.
    params: Vec<f64>,
}

impl<'py> PyEnv<'py> {
    /// A step that ends the episode with a NaN reward, which stops the trial.
    fn failed(&self) -> Step {
        let obs: Vec<f64> = self.obs_space.vars().iter().map(|v| v.low).collect();
        Step {
            obs: obs_from(&obs),
            reward: f64::NAN,
            terminated: true,
            truncated: false,
            info: Info::default(),
        }
    }

    /// The observation `value` returned by the Python environment's `what`, checked for its
    /// length.
    fn obs_of(&self, value: &Bound<'py, PyAny>, what: &str) -> PyResult<Obs> {
        let v: Vec<f64> = value.extract()?;
        let n = self.obs_space.len();
        if v.len() != n {
            return Err(PyValueError::new_err(format!(
                "env.{what}: the observation has {} values, but observation_space has {n}",
                v.len()
            )));
        }
        Ok(obs_from(&v))
    }

    fn try_reset(&mut self, seed: u64) -> PyResult<Obs> {
        let r = self.adapter.call_method1("reset", (seed,))?;
        self.obs_of(&r, "reset")
    }

    fn try_step(&mut self, action: &Action) -> PyResult<Step> {
        let n = self
            .act_space
            .get(action.label)
            .map_or(0, |s| s.params.len());
        self.params.clear();
        self.params.extend_from_slice(&action.params[..n]);
        let r = self
            .adapter
            .call_method1("step", (action.label, self.params.clone()))?;
        let (obs, reward, terminated, truncated, success): (
            Bound<'py, PyAny>,
            f64,
            bool,
            bool,
            bool,
        ) = r.extract()?;
        Ok(Step {
            obs: self.obs_of(&obs, "step")?,
            reward,
            terminated,
            truncated,
            info: Info { success },
        })
    }
}

impl Env for PyEnv<'_> {
    fn id(&self) -> &'static str {
        "python-env"
    }
    fn observation_space(&self) -> &StateSpace {
        &self.obs_space
    }
    fn action_space(&self) -> &ActionSpace {
        &self.act_space
    }
    fn reset(&mut self, rng: &mut Pcg32) -> Obs {
        // Gymnasium seeds are non-negative and below 2^63 for numpy's generators.
        let seed = rng.next_u64() >> 1;
        if self.error.is_some() {
            return self.failed().obs;
        }
        match self.try_reset(seed) {
            Ok(o) => o,
            Err(e) => {
                self.error = Some(e);
                // A NaN observation stops the trial at once.
                let mut o = self.failed().obs;
                if let Some(x) = o.first_mut() {
                    *x = f64::NAN;
                }
                o
            }
        }
    }
    fn reset_from(&mut self, start: &[f64], _rng: &mut Pcg32) -> Result<Obs, StartError> {
        // A Python environment has no given start.
        Err(StartError::WrongLength {
            expected: 0,
            got: start.len(),
        })
    }
    fn step(&mut self, action: &Action, _rng: &mut Pcg32) -> Step {
        if self.error.is_some() {
            return self.failed();
        }
        match self.try_step(action) {
            Ok(s) => s,
            Err(e) => {
                self.error = Some(e);
                self.failed()
            }
        }
    }
}

/// Runs PEARL on the Python environment behind `adapter` (see the module documentation):
/// trials `first_trial .. first_trial + trials` of `episodes` episodes, hyperparameters from
/// the `preset` family's Office preset of `variant` with the `set` overrides (`KEY=VALUE`, as
/// `pearl train --set`), the state and action spaces, horizon and initial abstraction given.
/// Returns the curves as a dict of lists.
#[pyfunction]
#[pyo3(signature = (adapter, obs_low, obs_high, actions, variant, preset, episodes, trials, first_trial, horizon, initial_split, initial_action_bisections, variables_to_split, set))]
#[allow(clippy::too_many_arguments)]
pub fn train_env<'py>(
    py: Python<'py>,
    adapter: Bound<'py, PyAny>,
    obs_low: Vec<f64>,
    obs_high: Vec<f64>,
    actions: Vec<Vec<(f64, f64)>>,
    variant: &str,
    preset: &str,
    episodes: u32,
    trials: u64,
    first_trial: u64,
    horizon: u32,
    initial_split: Vec<Vec<usize>>,
    initial_action_bisections: u8,
    variables_to_split: u8,
    set: Vec<String>,
) -> PyResult<Bound<'py, PyDict>> {
    let space_err = |what: &str, e: pearl_core::space::SpaceError| {
        PyValueError::new_err(format!("env.{what}: {e}"))
    };
    if obs_low.len() != obs_high.len() {
        return Err(PyValueError::new_err(
            "env.observation_space: low and high differ in length",
        ));
    }
    let vars: Vec<Var> = obs_low
        .iter()
        .zip(&obs_high)
        .map(|(&l, &h)| Var::continuous(l, h))
        .collect();
    let obs_space = StateSpace::new(&vars).map_err(|e| space_err("observation_space", e))?;
    let mut specs = Vec::new();
    for a in &actions {
        let params: Vec<Param> = a.iter().map(|&(l, h)| Param::real(l, h)).collect();
        specs.push(ActionSpec::new(&params).map_err(|e| space_err("action_space", e))?);
    }
    let act_space = ActionSpace::new(&specs).map_err(|e| space_err("action_space", e))?;
    let n_vars = obs_space.len();
    for (s, stage) in initial_split.iter().enumerate() {
        if let Some(v) = stage.iter().find(|&&v| v >= n_vars) {
            return Err(PyValueError::new_err(format!(
                "initial_split: stage {s} names variable {v}, but the environment has variables 0..{n_vars}"
            )));
        }
        if stage.is_empty() {
            return Err(PyValueError::new_err(format!(
                "initial_split: stage {s} is empty; remove it or name variables"
            )));
        }
    }
    if horizon == 0 {
        return Err(PyValueError::new_err("horizon: must be at least 1"));
    }
    if trials == 0 {
        return Err(PyValueError::new_err("trials: must be at least 1"));
    }
    if episodes == 0 {
        return Err(PyValueError::new_err("episodes: must be at least 1"));
    }
    let variant = match variant {
        "uniform" => Variant::Uniform,
        "flexible" => Variant::Flexible,
        v => {
            return Err(PyValueError::new_err(format!(
                "variant: unknown value {v:?}; choose \"uniform\" or \"flexible\""
            )));
        }
    };
    let family =
        presets::parse_family(preset).map_err(|e| PyValueError::new_err(format!("preset: {e}")))?;
    let base = presets::find(family, envs::any::Domain::Office, variant).ok_or_else(|| {
        PyValueError::new_err(format!("preset: there is no {preset} preset of {variant}"))
    })?;
    let mut overrides = vec![Override {
        key: "episodes".into(),
        value: toml::Value::Integer(i64::from(episodes)),
        origin: Origin::Flag(format!("episodes={episodes}")),
    }];
    for s in &set {
        overrides.push(Override::from_set(s).map_err(|e| PyValueError::new_err(e.to_string()))?);
    }
    let mut cfg = base
        .resolve(&overrides)
        .map_err(|e| host_err(pearl_host::error::HostError::Config(e)))?;
    cfg.horizon = horizon;
    let mut acfg = trial::agent_config(&cfg);
    acfg.variables_to_split = variables_to_split.clamp(1, u8::try_from(n_vars).unwrap_or(u8::MAX));
    let cap = trial::capacity(&cfg);
    let rounds: Vec<&[usize]> = initial_split.iter().map(Vec::as_slice).collect();

    let d = PyDict::new(py);
    let mut final_success = Vec::new();
    let mut eval_episode = Vec::new();
    let mut eval_success = Vec::new();
    let mut eval_return = Vec::new();
    let mut ep_return = Vec::new();
    let mut ep_success = Vec::new();
    let mut ep_steps = Vec::new();
    let mut states = Vec::new();
    let mut n_actions = Vec::new();
    let trial_ids: Vec<u64> = (first_trial..first_trial.saturating_add(trials)).collect();
    for &seed in &trial_ids {
        let mut env = PyEnv {
            adapter: adapter.clone(),
            obs_space: obs_space.clone(),
            act_space: act_space.clone(),
            error: None,
            params: Vec::with_capacity(2),
        };
        let mut storage = OwnedStorage::<f32>::new(&StorageSizes::new(&acfg, &cap));
        let (mut agent, mut streams) = Agent::new_trial(
            acfg,
            &env,
            storage.lend(),
            &rounds,
            initial_action_bisections,
            seed,
        )
        .map_err(|e| PyValueError::new_err(format!("trial {seed}: {e}")))?;
        let (mut ev_e, mut ev_s, mut ev_r) = (Vec::new(), Vec::new(), Vec::new());
        let (mut e_r, mut e_s, mut e_n) = (Vec::new(), Vec::new(), Vec::new());
        let result = agent.run(
            &mut env,
            &mut streams,
            cfg.episodes,
            |event, _| match event {
                Event::Episode(_, s) => {
                    e_r.push(s.ret);
                    e_s.push(s.success);
                    e_n.push(s.steps);
                }
                Event::Eval(ep, e) => {
                    ev_e.push(ep);
                    ev_s.push(e.success_rate);
                    ev_r.push(e.mean_return);
                }
                Event::Refine(..) => {}
            },
        );
        if let Some(e) = env.error.take() {
            return Err(e);
        }
        result.map_err(|f| PyRuntimeError::new_err(trial::fault_message(seed, &f)))?;
        final_success.push(ev_s.last().copied().unwrap_or(f64::NAN));
        let abs = agent.abstraction();
        states.push(abs.num_states());
        n_actions.push(abs.num_actions());
        eval_episode.push(ev_e);
        eval_success.push(ev_s);
        eval_return.push(ev_r);
        ep_return.push(e_r);
        ep_success.push(e_s);
        ep_steps.push(e_n);
    }
    d.set_item("trials", trial_ids)?;
    d.set_item("final_success", final_success)?;
    d.set_item("abstract_states", states)?;
    d.set_item("abstract_actions", n_actions)?;
    d.set_item("eval_episode", eval_episode)?;
    d.set_item("eval_success", eval_success)?;
    d.set_item("eval_return", eval_return)?;
    d.set_item("episode_return", ep_return)?;
    d.set_item("episode_success", ep_success)?;
    d.set_item("episode_steps", ep_steps)?;
    d.set_item("config", cfg.to_toml())?;
    Ok(d)
}
