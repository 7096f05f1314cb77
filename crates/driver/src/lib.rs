//! # poredem (driver)
//!
//! The thin layer that composes the crates into experiments: typed configs, the coupled
//! particle–fluid schedule, and the outputs a researcher reads.

#![warn(missing_docs)]

pub mod allocator;
pub mod checkpoint;
pub mod config;
pub mod coupling;
mod error;
pub mod experiment;
pub mod guard;
pub mod hydraulics;
pub mod output;
pub mod poroelastic;
pub mod run;
pub mod scaling;
pub mod suite;

pub use error::DriverError;
