//! # poredem (driver)
//!
//! The thin layer that composes the crates into experiments: typed configs, the coupled
//! particle–fluid schedule, and the outputs a researcher reads.

#![warn(missing_docs)]

pub mod checkpoint;
pub mod config;
mod error;
pub mod output;

pub use error::DriverError;
