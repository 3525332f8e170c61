//! # pearl-host
//!
//! The desktop side of pearl: the `pearl` command line, experiments, files and plots.
#![forbid(unsafe_code)]
#![deny(missing_docs)]
