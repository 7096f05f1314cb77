//! Support shared by the driver's fuzz tests: the proptest settings whose case count
//! the environment can raise for a longer run. Test-only; not part of the crate's API.

use proptest::test_runner::Config;

/// Proptest settings for a property: `POREDEM_FUZZ_CASES` cases if that variable holds a
/// whole number, else `default` (sized so the file runs in seconds in release mode); no
/// failure persistence, so a run writes no regression files into the tree.
pub fn fuzz_config(default: u32) -> Config {
    let cases = std::env::var("POREDEM_FUZZ_CASES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(default);
    Config {
        cases,
        failure_persistence: None,
        ..Config::default()
    }
}
