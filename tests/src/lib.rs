//! Cross-crate tests of pearl live in `tests/tests/`:
//!
//! - `env_check.rs`: Gymnasium's environment checker on all four domains;
//! - `learning.rs`: learning end to end through the host's trial runner (snapshots, thread
//!   independence, Office learns).
