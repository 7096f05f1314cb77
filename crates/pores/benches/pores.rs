//! Pore-network benchmarks (criterion).

fn main() {}
