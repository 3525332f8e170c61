//! `pearl_rs._core`: the native half of the `pearl_rs` Python package (PyO3).
//!
//! Everything here is a thin layer over pearl's own library code, so that Python sees exactly
//! the domains and the learner the `pearl` command line runs:
//!
//! - [`env`]: `CoreEnv`, one of the `envs` crate's domains ([`envs::any::AnyEnv`]) with its
//!   seeded generator; the Gymnasium classes of `pearl_rs.envs` wrap it.
//! - [`render`]: an RGB picture of a 2-D domain's map and its agent (`render_mode="rgb_array"`).
//! - [`train`]: `train(...)`, `pearl train` itself ([`pearl_host::train::run`]) with the GIL
//!   released, and the curves read back from the run directory.
//! - [`pyenv`]: `train_env(...)`, PEARL ([`pearl_core::agent::Agent`]) on a Python Gymnasium
//!   environment through an [`pearl_core::env::Env`] over the Python object.
//! - [`policy`]: `Policy`, a validated policy blob ([`pearl_core::policy::Policy`]) and its
//!   greedy action, and `pearl rollout`'s rollout.

#![forbid(unsafe_code)]

use pyo3::prelude::*;

pub mod args;
pub mod env;
pub mod policy;
pub mod pyenv;
pub mod render;
pub mod train;

/// The native module of `pearl_rs` (import `pearl_rs`, not this).
#[pymodule]
#[pyo3(name = "_core")]
fn core_module(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<env::CoreEnv>()?;
    m.add_class::<policy::Policy>()?;
    m.add_function(wrap_pyfunction!(train::train, m)?)?;
    m.add_function(wrap_pyfunction!(pyenv::train_env, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
