//! The PEARL paper's baselines in Rust: MP-DQN (Bester, James and Konidaris 2019) and P-DQN
//! (its `multipass = false`), ported from the authors' code (`cycraig/MP-DQN`), over small
//! hand-written multilayer perceptrons.
//!
//! * [`nn`]: MLPs with explicit backpropagation, Adam, gradient-norm clipping and Polyak
//!   averaging, every buffer allocated once ([`gemm`] is the one matrix product);
//! * [`mpdqn`]: the agent; [`config`]: its hyperparameters and presets;
//! * [`replay`], [`noise`]: the replay ring, the Ornstein–Uhlenbeck process and the ε schedule;
//! * [`wrap`]: the authors' observation and parameter scalings over a pearl
//!   [`Env`](pearl_core::env::Env), and gym-goal's 17 features;
//! * [`train`]: the authors' training and greedy-evaluation loops.
//!
//! The crate is `std` (it allocates its buffers once per agent); pearl-core stays `no_std`.

pub mod config;
pub mod gemm;
pub mod hyar;
pub mod hyar_config;
pub mod mpdqn;
pub mod nn;
pub mod noise;
pub mod replay;
pub mod train;
pub mod wrap;
