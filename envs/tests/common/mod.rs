//! Fixture parsing shared by the domain tests (each test file includes this module).

/// The data rows of a fixture: comment lines (`#`) and empty lines dropped, the header
/// skipped, fields split on commas.
pub fn rows(text: &str) -> Vec<Vec<&str>> {
    text.lines()
        .filter(|l| !l.starts_with('#') && !l.is_empty())
        .skip(1)
        .map(|l| l.split(',').collect())
        .collect()
}

/// A fixture number; panics naming the field when it does not parse.
#[allow(dead_code)] // not every test file reads numbers this way
pub fn num(s: &str) -> f64 {
    s.parse().unwrap_or_else(|_| panic!("bad number {s:?}"))
}
