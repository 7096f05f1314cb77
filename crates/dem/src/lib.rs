//! poredem-dem (crate docs written below).

#![warn(missing_docs)]

pub mod boundary;
mod contacts;
mod error;
mod params;
mod particles;
mod simulation;
mod tensor;

pub use boundary::{
    Boundary, BoundaryReading, FixedWalls, Ring, RingControl, RingStrain, ServoSettings, WallSet,
};
pub use contacts::{Body, ContactPair, ContactSet, ContactView};
pub use error::DemError;
pub use params::{
    ContactDamping, ContactParameters, DEFAULT_DENSITY, DEFAULT_THICKNESS, DEFAULT_YOUNGS_MODULUS,
    DemParameters,
};
pub use particles::ParticleSet;
pub use simulation::{
    Coordination, EquilibriumMeasures, Observer, ObserverAction, Simulation, Stage, StageTimers,
};
pub use tensor::Tensor2;
