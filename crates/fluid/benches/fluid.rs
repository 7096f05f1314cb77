//! Benchmarks of poredem-fluid (being written).
fn main() {}
