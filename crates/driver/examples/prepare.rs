//! The `prepare` experiment from the library: a moist-tamped sample A (400 discs, every
//! floater removed) prepared under σ_c = 100 kPa; writes sample.bin, which the other three
//! examples take with --sample.
//!
//! `cargo run --release -p poredem --example prepare [-- [--particles N] [--strain S]
//! [--sample FILE] [--out DIR]]` (default `--out target/examples/prepare`); the config of
//! `poredem run docs/examples/prepare.toml` (output directory aside), built in code.

mod common;
mod experiment;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    experiment::run(
        poredem::config::ExperimentKind::Prepare,
        "target/examples/prepare",
    )
}
