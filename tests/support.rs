//! Shared helpers for the cross-crate integration tests in `tests/`.
//!
//! Each `*.rs` file beside this one is a test target listed in `tests/Cargo.toml`; this
//! library holds what several of them need (paths to reference data, small builders).

use std::path::PathBuf;

/// The workspace root (the folder holding the top-level `Cargo.toml`).
pub fn workspace_root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("tests/ lives inside the workspace root")
        .to_path_buf()
}
