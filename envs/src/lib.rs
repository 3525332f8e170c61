//! # pearl-envs
//!
//! The four benchmark domains of PEARL, `no_std`, implementing [`pearl_core::env::Env`]:
//!
//! - [`office`]: the continuous 3×3-room OfficeWorld (coffee, mail, office).
//! - [`pinball`]: Konidaris' Pinball, `pinball_simple_single` geometry.
//! - [`transport`]: Multi-city Transport (three cities, airports, `fly(city)`).
//! - [`soccer`]: Robot Soccer Goal (gym-goal) with PEARL's changes.
//! - [`check`]: a port of Gymnasium's environment checker.
//! - [`learn`]: the Office PEARL-uniform run a device learns, shared with the host.
//!
//! Every domain simulates in `f64`, as the Python reference does, so that trajectories match it
//! over hundreds of steps.
#![no_std]

// std only for tests, and for the clap derives of the `clap` feature (host-only).
#[cfg(any(test, feature = "clap"))]
extern crate std;

pub mod any;
pub mod check;
pub mod geom;
pub mod learn;
pub mod office;
pub mod pinball;
pub mod soccer;
pub mod transport;
