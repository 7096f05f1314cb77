//! Shared by the `consolidation`, `equalization` and `permeability` examples and by
//! `tests/rectangular_assembly.rs`: the assembly ([`assembly`]), the experiments on it
//! ([`experiments`]) and the command line, tables and charts ([`output`]).
//!
//! Each example uses only part of it, hence the `dead_code` allowance on its `mod`.

pub mod assembly;
pub mod experiments;
pub mod output;
