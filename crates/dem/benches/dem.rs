//! DEM benchmarks (in progress).

fn main() {}
