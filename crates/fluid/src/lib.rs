//! poredem-fluid (work in progress header; full docs below once the API settles).

mod conduit;
mod error;
pub mod io;
mod loads;
mod network;
mod steady;
mod system;
pub mod terzaghi;
mod transient;

pub use conduit::{ConduitLaw, ConduitSize, pipe_conductance, slit_conductance};
pub use error::{FluidError, Result};
pub use loads::{
    ExposedArc, FluidStiffness, SmallestPore, fluid_stiffness, pressure_loads,
    pressure_loads_closed,
};
pub use network::{Conduit, Network};
pub use poredem_geometry::ArcLoad;
pub use steady::{DarcyTest, Permeability, SteadyFlow, SteadySolver};
pub use transient::{
    Fluid, FluidParams, LinearSolver, PatternChange, SolverOptions, StepReport, TimeScheme,
};
