//! poredem-dem (crate docs written below).

#![warn(missing_docs)]

mod biaxial;
pub mod boundary;
mod contacts;
mod error;
mod gradation;
mod params;
mod particles;
pub mod preparation;
mod simulation;
mod tensor;
mod voids;

pub use biaxial::{BiaxialRecord, BiaxialSettings, drained_biaxial};
pub use boundary::{
    Boundary, BoundaryReading, FixedWalls, Ring, RingControl, RingStrain, ServoSettings, WallSet,
};
pub use contacts::{Body, ContactPair, ContactSet, ContactView};
pub use error::DemError;
pub use gradation::Gradation;
pub use params::{
    ContactDamping, ContactParameters, DEFAULT_DENSITY, DEFAULT_THICKNESS, DEFAULT_YOUNGS_MODULUS,
    DemParameters,
};
pub use particles::ParticleSet;
pub use preparation::{
    CompactionSettings, EquilibriumCriterion, EquilibriumReport, FloaterRemoval,
    MoistTampingReport, MoistTampingSettings, PluviationReport, PluviationSettings, SampleSpec,
    generate_sample, isotropic_compaction, moist_tamping, pluviation, settle,
};
pub use simulation::{
    Coordination, EquilibriumMeasures, Observer, ObserverAction, Simulation, Stage, StageTimers,
};
pub use tensor::Tensor2;
pub use voids::floater_voids;
