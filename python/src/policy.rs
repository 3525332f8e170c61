//! `Policy`: a validated policy blob (`policy.bin`, [`pearl_core::policy::Policy`]) held with
//! its bytes, its greedy action, and `pearl rollout`'s rollout of it.

use pearl_core::apt::Sampling;
use pearl_core::policy::{self as core_policy, Arith};
use pearl_core::rng::Pcg32;
use pearl_host::rollout;
use pyo3::exceptions::{PyOSError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyBytes;

use crate::args::int_arg;

self_cell::self_cell!(
    /// The blob's bytes and the zero-copy view that borrows them.
    struct Blob {
        owner: Vec<u8>,
        #[covariant]
        dependent: CorePolicy,
    }
);

/// pearl-core's policy view, with the lifetime `self_cell` needs named.
type CorePolicy<'a> = core_policy::Policy<'a>;

/// A deployable PEARL policy: the SPA-CAT and, per abstract state, its greedy abstract action.
///
/// `Policy.load(path)` or `Policy.from_bytes(data)`; `act(obs)` is the greedy action, as
/// `(label, params)`. Where the policy was trained with `sampling = "uniform"` the parameters
/// are drawn inside the abstract action's box from the policy's generator, seeded by
/// `seed(seed)` as `pearl rollout --seed SEED` seeds its parameter draws
/// (`Pcg32::from_seed_stream(seed, 3)`; seed 1 before any call); with `sampling = "midpoint"`
/// the action is deterministic.
#[pyclass(module = "pearl_rs._core")]
pub struct Policy {
    blob: Blob,
    rng: Pcg32,
}

/// The blob's domain name, from its tag.
fn domain_name(p: &CorePolicy<'_>) -> Option<&'static str> {
    envs::any::Domain::from_tag(p.domain()).map(envs::any::Domain::name)
}

#[pymethods]
impl Policy {
    /// Reads and validates a policy blob file (a trial's `policy.bin` or `pearl export`'s).
    #[staticmethod]
    fn load(path: std::path::PathBuf) -> PyResult<Self> {
        let bytes = std::fs::read(&path).map_err(|e| {
            PyOSError::new_err(format!("path: cannot read {}: {e}", path.display()))
        })?;
        Self::decode(bytes, &path.display().to_string())
    }

    /// Validates a policy blob given as bytes.
    #[staticmethod]
    fn from_bytes(data: Vec<u8>) -> PyResult<Self> {
        Self::decode(data, "data")
    }

    /// The blob's bytes.
    fn to_bytes<'py>(&self, py: Python<'py>) -> Bound<'py, PyBytes> {
        PyBytes::new(py, self.blob.borrow_owner())
    }

    /// The domain the policy was trained on (`office`, …), or `None` for an unknown tag.
    #[getter]
    fn domain(&self) -> Option<&'static str> {
        domain_name(self.blob.borrow_dependent())
    }

    /// The domain options the blob records: `(noise, soccer_variant, kick_to)`, or `None`.
    #[getter]
    fn options(&self) -> Option<(bool, &'static str, &'static str)> {
        let o = envs::any::DomainOptions::from_settings(self.blob.borrow_dependent().settings())?;
        Some((
            o.noise,
            match o.soccer_variant {
                envs::soccer::SoccerVariant::Pearl => "pearl",
                envs::soccer::SoccerVariant::GymGoal => "gym-goal",
            },
            match o.kick_to {
                envs::soccer::KickTo::UpstreamX => "upstream-x",
                envs::soccer::KickTo::Corrected => "corrected",
            },
        ))
    }

    /// `"uniform"` or `"midpoint"`: how a parameter is drawn inside the abstract action.
    #[getter]
    fn sampling(&self) -> &'static str {
        match self.blob.borrow_dependent().sampling() {
            Sampling::Uniform => "uniform",
            Sampling::Midpoint => "midpoint",
        }
    }

    /// Whether the policy's rollout escapes a stuck step (format version 4): after a step that
    /// left the observation unchanged, one uniformly random action. `rollout` plays it; `act`,
    /// which sees one observation, does not.
    #[getter]
    fn stuck_escape(&self) -> bool {
        self.blob.borrow_dependent().stuck_escape()
    }

    /// The step cap of one episode the policy was trained with.
    #[getter]
    fn horizon(&self) -> u32 {
        self.blob.borrow_dependent().horizon()
    }

    /// Abstract states (SPA-CAT leaves).
    #[getter]
    fn num_leaves(&self) -> usize {
        self.blob.borrow_dependent().num_leaves()
    }

    /// Number of state variables an observation has.
    #[getter]
    fn n_vars(&self) -> usize {
        self.blob.borrow_dependent().n_vars()
    }

    /// Seeds the parameter draws as `pearl rollout --seed SEED` does.
    fn seed(&mut self, seed: &Bound<'_, PyAny>) -> PyResult<()> {
        let seed: u64 = int_arg(seed, "seed", "0..2**64")?;
        self.rng = Pcg32::from_seed_stream(seed, 3);
        Ok(())
    }

    /// The greedy action for `obs`: `(label, params)`, `params` as many as the label takes.
    /// `fixed=True` evaluates in Q16.16 as the Cortex-M0 firmware does.
    #[pyo3(signature = (obs, fixed = false))]
    fn act(&mut self, obs: Vec<f64>, fixed: bool) -> PyResult<(u8, Vec<f64>)> {
        let p = self.blob.borrow_dependent();
        if obs.len() != p.n_vars() {
            return Err(PyValueError::new_err(format!(
                "obs: the policy takes {} state variables, got {}",
                p.n_vars(),
                obs.len()
            )));
        }
        if let Some(i) = obs.iter().position(|x| !x.is_finite()) {
            return Err(PyValueError::new_err(format!(
                "obs: value {i} is {}, not a finite number",
                obs[i]
            )));
        }
        let arith = if fixed { Arith::Fixed } else { Arith::F32 };
        let a = p.act_with(&obs, arith, p.sampling(), Some(&mut self.rng));
        let n = p
            .leaf_action(p.leaf_of(&obs, arith))
            .map_or(0, |l| usize::from(l.n));
        Ok((a.label, a.params[..n.min(a.params.len())].to_vec()))
    }

    /// `pearl rollout POLICY --episodes N --seed S [--fixed]`: `(episodes, successes, steps,
    /// checksum)`, the numbers of its printed line (the checksum as an integer).
    /// `episodes` defaults to 100 and `seed` to 1, as the CLI's.
    #[pyo3(signature = (episodes = None, seed = None, fixed = false))]
    fn rollout(
        &self,
        episodes: Option<&Bound<'_, PyAny>>,
        seed: Option<&Bound<'_, PyAny>>,
        fixed: bool,
    ) -> PyResult<(u32, u32, u64, u64)> {
        let episodes: u32 = episodes.map_or(Ok(100), |e| int_arg(e, "episodes", "1..2**32"))?;
        let seed: u64 = seed.map_or(Ok(1), |s| int_arg(s, "seed", "0..2**64"))?;
        if episodes == 0 {
            return Err(PyValueError::new_err(
                "episodes: a rollout needs at least 1 episode",
            ));
        }
        let r = rollout::rollout(self.blob.borrow_owner(), episodes, seed, fixed)
            .map_err(|e| PyValueError::new_err(e.to_string()))?;
        Ok((r.episodes, r.successes, r.steps, r.checksum))
    }

    fn __repr__(&self) -> String {
        let p = self.blob.borrow_dependent();
        format!(
            "Policy(domain={:?}, leaves={}, sampling={:?}, {} bytes)",
            domain_name(p).unwrap_or("unknown"),
            p.num_leaves(),
            self.sampling(),
            self.blob.borrow_owner().len()
        )
    }
}

impl Policy {
    /// Validates `bytes` (named `what` in the error).
    fn decode(bytes: Vec<u8>, what: &str) -> PyResult<Self> {
        let blob = Blob::try_new(bytes, |b| CorePolicy::from_bytes(b))
            .map_err(|e| PyValueError::new_err(format!("{what}: not a valid policy blob: {e}")))?;
        Ok(Policy {
            blob,
            rng: Pcg32::from_seed_stream(1, 3),
        })
    }
}
