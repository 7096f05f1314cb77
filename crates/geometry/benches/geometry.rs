//! Geometry benchmarks (written with criterion).

fn main() {}
