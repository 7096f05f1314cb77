//! The `constant-volume` experiment from the library: the constant-volume biaxial test
//! without fluid (mode 2, ε̇₁₁ = −ε̇₂₂), the thesis' comparison for the coupled test.
//!
//! `cargo run --release -p poredem --example constant_volume [-- [--particles N] [--strain S]
//! [--sample FILE] [--out DIR]]` (default `--out target/examples/constant_volume`); the config of
//! `poredem run docs/examples/constant-volume.toml` (output directory aside), built in code.

mod common;
mod experiment;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    experiment::run(
        poredem::config::ExperimentKind::ConstantVolume,
        "target/examples/constant_volume",
    )
}
