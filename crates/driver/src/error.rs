//! The driver's one error type: every failure a user can meet, each naming what to fix.

use std::path::PathBuf;

/// Errors from configuring, running and writing experiments.
#[derive(Debug, thiserror::Error)]
pub enum DriverError {
    /// The config file is not valid TOML or does not match the schema.
    #[error("{file}: {message}")]
    ConfigSyntax {
        /// Config file.
        file: String,
        /// What is wrong and where (line and column).
        message: String,
    },
    /// A key the schema does not know.
    #[error("{file}: unknown key `{key}`{suggestion}")]
    UnknownKey {
        /// Config file.
        file: String,
        /// The key as written (with its table path).
        key: String,
        /// " — did you mean `…`?" and the allowed keys, or empty.
        suggestion: String,
    },
    /// One or more values outside their allowed range.
    #[error("{file}: invalid configuration:\n{}", .problems.iter().map(|p| format!("  - {p}")).collect::<Vec<_>>().join("\n"))]
    InvalidConfig {
        /// Config file.
        file: String,
        /// One line per offending key: key, value, allowed range.
        problems: Vec<String>,
    },
    /// An I/O failure on a named path.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file or directory.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// A checkpoint that cannot be used.
    #[error("checkpoint {}: {reason}", path.display())]
    Checkpoint {
        /// The checkpoint file.
        path: PathBuf,
        /// Why it was refused.
        reason: String,
    },
    /// `resume` on a run directory whose run is already finished.
    #[error("{}: the run is finished (run.json says so); nothing to resume", dir.display())]
    NothingToResume {
        /// The run directory.
        dir: PathBuf,
    },
    /// The simulation became unphysical; the run stopped with a diagnosis.
    #[error(
        "run diverged at step {step}: {diagnosis}\n  last good checkpoint: {}\n  failing state written to: {}",
        checkpoint.as_ref().map(|p| p.display().to_string()).unwrap_or_else(|| "none".into()),
        snapshot.as_ref().map(|p| p.display().to_string()).unwrap_or_else(|| "none".into())
    )]
    Diverged {
        /// Step at which the check failed.
        step: u64,
        /// What failed, naming the particle or pore and the quantity.
        diagnosis: String,
        /// The last good checkpoint, if one was written.
        checkpoint: Option<PathBuf>,
        /// VTK snapshot of the failing state.
        snapshot: Option<PathBuf>,
    },
    /// The mechanics failed (bad parameter, divergence of the particle state, …).
    #[error("mechanics: {0}")]
    Dem(#[from] poredem_dem::DemError),
    /// The pore network could not be built or updated.
    #[error("pore network: {0}")]
    Pores(#[from] poredem_pores::PoreError),
    /// The pore fluid could not be set up or advanced.
    #[error("pore fluid: {0}")]
    Fluid(#[from] poredem_fluid::FluidError),
    /// A failure inside one of the simulation crates.
    #[error("{stage}: {message}")]
    Simulation {
        /// Which stage failed (sample preparation, pore network, fluid, …).
        stage: &'static str,
        /// The crate's error message.
        message: String,
    },
}

impl DriverError {
    /// Wrap an I/O error with the path it concerns.
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Self::Io {
            path: path.into(),
            source,
        }
    }
}
