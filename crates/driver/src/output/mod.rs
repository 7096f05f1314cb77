//! Everything a run writes: durable files, the CSV time series, VTK snapshots and figures.
//!
//! Invariant shared by every writer here: a file a user can see is complete — written to
//! a temporary sibling, synced, then renamed into place (`atomic`), or, for the growing
//! time series, appended and synced in whole rows (`timeseries`).

pub mod atomic;
pub mod plots;
pub mod progress;
pub mod timeseries;
pub mod vtk;
