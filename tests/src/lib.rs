//! Cross-crate tests of pearl live in `tests/tests/`; this library holds their shared helpers.
#![forbid(unsafe_code)]
#![deny(missing_docs)]
