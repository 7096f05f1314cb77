//! The plain-data input: [`ContactRecord`] (one contact) and [`Assembly`] (particle count,
//! area, thickness).
//!
//! Invariants a valid record keeps (checked by the analysis, which returns a typed
//! [`MicroError`](crate::MicroError) otherwise): every number is finite, `normal` is a unit
//! vector pointing from particle A towards particle B, `branch · normal > 0`, particle indices
//! are below `Assembly::particle_count` and the two ends differ.

use glam::DVec2;
use serde::{Deserialize, Serialize};

use crate::MicroError;

/// One contact, as any DEM can export it.
///
/// Sign conventions (the crate's whole contract rests on them):
///
/// * `normal` **n** is the unit contact normal pointing from particle A towards body B;
///   the tangent is **t** = (−n_y, n_x) (**n** turned a quarter turn anticlockwise).
/// * The contact force is the force exerted **by A on B**:
///   **f** = `normal_force`·**n** + `tangential_force`·**t**. A positive `normal_force` pushes
///   B away from A: it is positive in compression. The force on A is −**f**.
/// * `branch` **d** is the vector from the centre of A to the centre of B. It equals
///   **l**_A − **l**_B, where **l**_A and **l**_B are the contact vectors from each centre to
///   the contact point, so using **d** once is exactly the same as summing both particles'
///   contact vectors with their opposite forces ([`ContactRecord::from_contact_vectors`] does
///   that subtraction). For a contact with a boundary body (`particle_b = None`) that is not one
///   of the assembly's particles, `branch` is **l**_A, the vector from A's centre to the contact
///   point: only A's end of the contact lies inside the averaging area.
///
/// Swapping A and B (negating `normal` and `branch`, keeping both force numbers) describes the
/// same contact and gives identical descriptors.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ContactRecord {
    /// Index of particle A in `0..Assembly::particle_count`.
    pub particle_a: usize,
    /// Index of particle B, or `None` when B is a boundary body (wall or membrane segment).
    pub particle_b: Option<usize>,
    /// Unit normal from A towards B.
    pub normal: DVec2,
    /// Branch vector from A's centre to B's centre (m); for a boundary contact, from A's centre
    /// to the contact point.
    pub branch: DVec2,
    /// Normal force on B from A (N), positive in compression.
    pub normal_force: f64,
    /// Tangential force on B from A along **t** = (−n_y, n_x) (N).
    pub tangential_force: f64,
}

impl ContactRecord {
    /// A contact between particles `a` and `b` from its branch vector (centre of `a` to centre
    /// of `b`).
    pub fn between(
        a: usize,
        b: usize,
        normal: DVec2,
        branch: DVec2,
        normal_force: f64,
        tangential_force: f64,
    ) -> Self {
        Self {
            particle_a: a,
            particle_b: Some(b),
            normal,
            branch,
            normal_force,
            tangential_force,
        }
    }

    /// A contact between particles `a` and `b` from the two contact vectors
    /// **l**_A = x_c − c_A and **l**_B = x_c − c_B; the branch vector is **l**_A − **l**_B.
    pub fn from_contact_vectors(
        a: usize,
        b: usize,
        normal: DVec2,
        contact_vector_a: DVec2,
        contact_vector_b: DVec2,
        normal_force: f64,
        tangential_force: f64,
    ) -> Self {
        Self::between(
            a,
            b,
            normal,
            contact_vector_a - contact_vector_b,
            normal_force,
            tangential_force,
        )
    }

    /// A contact between particle `a` and a boundary body, from **l**_A (A's centre to the
    /// contact point).
    pub fn with_boundary(
        a: usize,
        normal: DVec2,
        contact_vector_a: DVec2,
        normal_force: f64,
        tangential_force: f64,
    ) -> Self {
        Self {
            particle_a: a,
            particle_b: None,
            normal,
            branch: contact_vector_a,
            normal_force,
            tangential_force,
        }
    }

    /// A contact from the force vector on B (split into normal and tangential parts).
    pub fn from_force_vector(
        a: usize,
        b: Option<usize>,
        normal: DVec2,
        branch: DVec2,
        force_on_b: DVec2,
    ) -> Self {
        Self {
            particle_a: a,
            particle_b: b,
            normal,
            branch,
            normal_force: force_on_b.dot(normal),
            tangential_force: force_on_b.dot(normal.perp()),
        }
    }

    /// The unit tangent **t** = (−n_y, n_x).
    pub fn tangent(&self) -> DVec2 {
        self.normal.perp()
    }

    /// The force vector on B from A, **f** = f_n **n** + f_t **t** (N).
    pub fn force(&self) -> DVec2 {
        self.normal * self.normal_force + self.normal.perp() * self.tangential_force
    }

    /// Whether both ends are particles of the assembly (counted in M, the fabric and the
    /// force distributions).
    pub fn is_particle_contact(&self) -> bool {
        self.particle_b.is_some()
    }

    /// Checks the record's invariants; `index` is its position, reported in errors.
    #[inline]
    pub(crate) fn validate(&self, index: usize, particle_count: usize) -> Result<(), MicroError> {
        // One sum is finite exactly when every term is (NaN and ±∞ propagate; an overflow of
        // finite terms only sends us to the exact check below), so the valid path costs one
        // comparison.
        let sum = self.normal.x
            + self.normal.y
            + self.branch.x
            + self.branch.y
            + self.normal_force
            + self.tangential_force;
        if !sum.is_finite() {
            let fields = [
                ("normal.x", self.normal.x),
                ("normal.y", self.normal.y),
                ("branch.x", self.branch.x),
                ("branch.y", self.branch.y),
                ("normal_force", self.normal_force),
                ("tangential_force", self.tangential_force),
            ];
            if let Some((field, value)) = fields.into_iter().find(|(_, v)| !v.is_finite()) {
                return Err(MicroError::NonFiniteContact {
                    contact: index,
                    field,
                    value,
                });
            }
        }
        let length_squared = self.normal.length_squared();
        if (length_squared - 1.0).abs() > 2e-6 {
            return Err(MicroError::NormalNotUnit {
                contact: index,
                length: length_squared.sqrt(),
            });
        }
        let dot = self.branch.dot(self.normal);
        if dot <= 0.0 {
            return Err(MicroError::BranchAgainstNormal {
                contact: index,
                dot,
            });
        }
        if self.particle_a >= particle_count {
            return Err(MicroError::ParticleOutOfRange {
                contact: index,
                particle: self.particle_a,
                particle_count,
            });
        }
        if let Some(b) = self.particle_b {
            if b >= particle_count {
                return Err(MicroError::ParticleOutOfRange {
                    contact: index,
                    particle: b,
                    particle_count,
                });
            }
            if b == self.particle_a {
                return Err(MicroError::SelfContact {
                    contact: index,
                    particle: b,
                });
            }
        }
        Ok(())
    }
}

/// Largest supported `Assembly::particle_count` (particles are tallied with 32-bit numbers).
pub const MAX_PARTICLES: usize = u32::MAX as usize - 1;

/// The assembly the contacts belong to.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Assembly {
    /// N: the number of particles inside the boundary (boundary bodies excluded), at most
    /// [`MAX_PARTICLES`]. Contact records index particles in `0..particle_count`; particles
    /// that appear in no record are floaters.
    pub particle_count: usize,
    /// A: the averaging area (m²), normally the area inside the boundary.
    pub area: f64,
    /// t: out-of-plane thickness (m) that turns forces (N) into stresses (Pa); use 1 when the
    /// forces are already per unit thickness (N/m).
    pub thickness: f64,
}

impl Assembly {
    /// An assembly of `particle_count` particles in `area` (m²) with unit thickness.
    pub fn new(particle_count: usize, area: f64) -> Self {
        Self {
            particle_count,
            area,
            thickness: 1.0,
        }
    }

    /// The same assembly with the given thickness (m).
    pub fn with_thickness(self, thickness: f64) -> Self {
        Self { thickness, ..self }
    }

    pub(crate) fn validate(&self) -> Result<(), MicroError> {
        if self.particle_count > MAX_PARTICLES {
            return Err(MicroError::TooManyParticles {
                particle_count: self.particle_count,
                max: MAX_PARTICLES,
            });
        }
        if !(self.area.is_finite() && self.area > 0.0) {
            return Err(MicroError::InvalidArea { area: self.area });
        }
        if !(self.thickness.is_finite() && self.thickness > 0.0) {
            return Err(MicroError::InvalidThickness {
                thickness: self.thickness,
            });
        }
        Ok(())
    }
}
