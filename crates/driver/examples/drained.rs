//! The `drained` experiment from the library: the drained biaxial test without fluid (mode
//! 3, constant lateral stress).
//!
//! `cargo run --release -p poredem --example drained [-- [--particles N] [--strain S]
//! [--sample FILE] [--out DIR]]` (default `--out target/examples/drained`); the config of
//! `poredem run docs/examples/drained.toml` (output directory aside), built in code.

mod common;
mod experiment;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    experiment::run(
        poredem::config::ExperimentKind::Drained,
        "target/examples/drained",
    )
}
