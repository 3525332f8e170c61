//! # pearl-core
//!
//! The heap-free, `no_std` core of PEARL, the reinforcement-learning method of "Context-Sensitive
//! Abstractions for Reinforcement Learning with Parameterized Actions" (AAAI 2026).
//!
//! ## A tour, top down
//!
//! - [`env`](mod@env): the [`env::Env`] trait a domain implements (reset, step, spaces).
//! - [`space`]: state variables and action parameters, their kinds and bounds; [`space::Action`].
//! - [`tree`]: the SPA-CAT, a tree over the state space whose leaves are abstract states (files:
//!   the arena and lookup in `mod.rs`, `node`, `region`, `split`, `restore`).
//! - [`apt`]: the action parameter trees each abstract state owns, one per action label.
//! - [`abstraction`]: the whole learned abstraction: the SPA-CAT, its APTs and the Q-table over
//!   (abstract state, abstract action).
//! - [`td`]: TD(λ) with accumulating traces.
//! - [`stats`]: the statistics refinement needs, in bounded memory.
//! - [`refine`]: heterogeneity, selection, uniform refinement.
//! - [`cluster`], [`svm`]: the small learners of flexible refinement (svm files: `model`,
//!   `config`, `error`, `classes`, `solver`, `cv`, `train`, `rff`).
//! - [`agent`]: the PEARL loop (paper Alg. 1): acting, learning, refinement phases, greedy
//!   evaluation, and the resumable state at a refinement boundary (files: `config`, `storage`,
//!   `report`, `flexible`, the agent itself in `mod.rs`).
//! - [`policy`]: the deployable greedy policy: a validated, zero-copy reader of exported blobs,
//!   evaluated in `f32` or Q16.16 from `f64` or `f32` observations, and the rollout the host
//!   and the firmware share (files: `format`, `decode`, `arith`, `act`).
//! - [`checksum`]: the CRC-32 trailer of every blob pearl writes (policy, model, checkpoint).
//! - [`rng`]: the seeded PCG32 generator every random draw comes from.
//! - [`math`]: the only module that calls `libm`; the [`math::Value`] number type (f32 or Q16.16).
//!
//! Nothing here allocates: every arena is storage that the caller lends, and a full arena is an
//! ordinary error the caller sees.
//!
//! ## Cargo features (all off by default)
//!
//! - `serde`: serde derives on the public data types (trees, spaces, configurations).
//! - `defmt`: `defmt::Format` derives, for logging on a device.
//! - `policy-rff`: [`policy::Policy`] reads policies with RFF splits (format version 2); about
//!   1.2 KB more flash on a Cortex-M0.
//! - `clap`: `clap::ValueEnum` derives on [`agent::Variant`] and [`agent::BetaMode`], so that a
//!   command line takes the same names as the serde form (needs std: for a host, never a device).
#![doc = include_str!("../README.md")]
#![no_std]
#![cfg_attr(
    not(test),
    deny(clippy::unwrap_used, clippy::expect_used, clippy::panic)
)]

// std only for tests, and for the clap derives of the `clap` feature (host-only).
#[cfg(any(test, feature = "clap"))]
extern crate std;

// alloc only for tests and the `alloc` feature's owned storage (host-side).
#[cfg(any(test, feature = "alloc"))]
extern crate alloc;

pub mod abstraction;
pub mod agent;
pub mod apt;
pub mod checksum;
pub mod cluster;
pub mod env;
pub mod math;
pub mod policy;
pub mod refine;
pub mod rng;
pub mod space;
pub mod stats;
pub mod svm;
pub mod td;
pub mod tree;
