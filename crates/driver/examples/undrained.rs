//! The `undrained` experiment from the library: the fluid-coupled undrained biaxial test
//! (mode 3, the pore fluid computed pore by pore in the closed ring): sample A liquefies.
//!
//! `cargo run --release -p poredem --example undrained [-- [--particles N] [--strain S]
//! [--sample FILE] [--out DIR]]` (default `--out target/examples/undrained`); the config of
//! `poredem run docs/examples/undrained.toml` (output directory aside), built in code.

mod common;
mod experiment;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    experiment::run(
        poredem::config::ExperimentKind::Undrained,
        "target/examples/undrained",
    )
}
