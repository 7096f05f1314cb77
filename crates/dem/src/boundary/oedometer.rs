//! The oedometer: a closed rectangle with a fixed bottom and fixed side walls, and a rigid
//! top platen that moves vertically under a prescribed total stress (a servo, as the
//! ring's mode 1) or at a prescribed rate. It reports the platen's stress and its
//! settlement.
//!
//! Walls (segment indices): 0 = bottom, 1 = right side, 2 = platen (top), 3 = left side,
//! counter-clockwise with the interior on the left of each. The polygon has six vertices:
//! the top ends of the side walls and the ends of the platen are distinct vertices at the
//! same point, so the platen slides along the side walls — a side wall's material never
//! moves (its vertex velocities are zero, only its top end follows the platen), while the
//! platen translates rigidly. The enclosed area is exactly `width · height` (the
//! coincident vertices add nothing to the shoelace sum).
//!
//! Signs: stresses compression positive; the platen stress is `σ_p = F_y / (W t)` with
//! `F` the force of the particles (and of external loads) on the platen, which pushes it
//! up; settlement `s = H_ref − H` is positive downwards; the vertical strain
//! `ε = s / H_ref`. The servo works like the ring's: `ε̇ = servo(σ^target, σ_p)`, the
//! platen moving at `−ε̇ H` (too little stress lowers it). The height follows the
//! accumulated logarithmic strain, `H = H_0 exp(−∫ε̇ dt)`, so it is exact for a constant
//! rate; the platen velocity is the exact displacement over the step divided by Δt.

use glam::DVec2;
use serde::{Deserialize, Serialize};

use super::{Boundary, BoundaryReading, WallSet};
use crate::params::check_positive;
use crate::{DemError, ServoSettings, Tensor2};

/// Segment index of the bottom wall.
pub const OEDOMETER_BOTTOM: usize = 0;
/// Segment index of the right side wall.
pub const OEDOMETER_RIGHT: usize = 1;
/// Segment index of the platen.
pub const OEDOMETER_PLATEN: usize = 2;
/// Segment index of the left side wall.
pub const OEDOMETER_LEFT: usize = 3;

/// How the platen moves.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "snake_case")]
pub enum PlatenControl {
    /// No motion.
    Fixed,
    /// Servo the platen's total stress to `stress` (Pa, compression positive).
    StressServo {
        /// Target platen stress.
        stress: f64,
        /// Servo gain, integral time and rate cap.
        servo: ServoSettings,
    },
    /// Constant compression-positive vertical strain rate (1/s): the platen moves at
    /// `−rate · H`.
    StrainRate {
        /// ε̇, compression positive.
        rate: f64,
    },
}

impl PlatenControl {
    /// Check the mode's values.
    ///
    /// # Errors
    /// [`DemError::InvalidParameter`] naming the field.
    pub fn validate(&self) -> Result<(), DemError> {
        match *self {
            Self::Fixed => Ok(()),
            Self::StressServo { stress, servo } => {
                check_positive("platen.stress", stress)?;
                servo.validate()
            }
            Self::StrainRate { rate } => {
                if rate.is_finite() {
                    Ok(())
                } else {
                    Err(DemError::InvalidParameter {
                        field: "platen.rate",
                        value: rate,
                        allowed: "finite",
                    })
                }
            }
        }
    }
}

/// The oedometer boundary. See the module docs.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct Oedometer {
    walls: WallSet,
    lower_left: DVec2,
    width: f64,
    initial_height: f64,
    /// `ln(H/H_0)`.
    log_height: f64,
    height: f64,
    reference_height: f64,
    control: PlatenControl,
    servo_integral: f64,
    rate: f64,
    platen_force: DVec2,
    side_forces: [DVec2; 2],
    bottom_force: DVec2,
    platen_stress: f64,
    lateral_stress: f64,
    total_stress: Tensor2,
    scratch_vertices: Vec<DVec2>,
    scratch_velocities: Vec<DVec2>,
}

impl Oedometer {
    /// A `width × height` box (m) with its lower-left corner at `lower_left`, wall
    /// friction `friction` (0 for the smooth walls of an ideal oedometer), held
    /// [`PlatenControl::Fixed`].
    ///
    /// # Errors
    /// [`DemError::InvalidParameter`] naming `oedometer.width`, `oedometer.height`,
    /// `oedometer.lower_left` or `boundary.friction`.
    pub fn new(
        lower_left: DVec2,
        width: f64,
        height: f64,
        friction: f64,
    ) -> Result<Self, DemError> {
        check_positive("oedometer.width", width)?;
        check_positive("oedometer.height", height)?;
        if !lower_left.is_finite() {
            return Err(DemError::InvalidParameter {
                field: "oedometer.lower_left",
                value: if lower_left.x.is_finite() {
                    lower_left.y
                } else {
                    lower_left.x
                },
                allowed: "finite",
            });
        }
        let vertices = Self::vertices_at(lower_left, width, height);
        // Segments skip the coincident pairs (2, 3) and (5, 0)… see the module docs.
        let segments = vec![[0, 1], [1, 2], [3, 4], [5, 0]];
        let walls = WallSet::from_parts(vertices.to_vec(), segments, true, friction)?;
        Ok(Self {
            walls,
            lower_left,
            width,
            initial_height: height,
            log_height: 0.0,
            height,
            reference_height: height,
            control: PlatenControl::Fixed,
            servo_integral: 0.0,
            rate: 0.0,
            platen_force: DVec2::ZERO,
            side_forces: [DVec2::ZERO; 2],
            bottom_force: DVec2::ZERO,
            platen_stress: 0.0,
            lateral_stress: 0.0,
            total_stress: Tensor2::ZERO,
            scratch_vertices: Vec::with_capacity(6),
            scratch_velocities: Vec::with_capacity(6),
        })
    }

    /// Vertices counter-clockwise: bottom-left, bottom-right, right wall top, platen
    /// right, platen left, left wall top.
    fn vertices_at(lower_left: DVec2, width: f64, height: f64) -> [DVec2; 6] {
        let (x0, y0) = (lower_left.x, lower_left.y);
        let (x1, y1) = (x0 + width, y0 + height);
        [
            DVec2::new(x0, y0),
            DVec2::new(x1, y0),
            DVec2::new(x1, y1),
            DVec2::new(x1, y1),
            DVec2::new(x0, y1),
            DVec2::new(x0, y1),
        ]
    }

    /// The active control.
    pub fn control(&self) -> &PlatenControl {
        &self.control
    }

    /// Switch the platen control (from the next step). The servo integral is kept when
    /// the control does not change, reset otherwise.
    ///
    /// # Errors
    /// [`DemError::InvalidParameter`] from [`PlatenControl::validate`].
    pub fn set_control(&mut self, control: PlatenControl) -> Result<(), DemError> {
        control.validate()?;
        if control != self.control {
            self.servo_integral = 0.0;
        }
        self.control = control;
        Ok(())
    }

    /// Inner width W (m), fixed.
    pub fn width(&self) -> f64 {
        self.width
    }

    /// Current inner height H (m): bottom to platen.
    pub fn height(&self) -> f64 {
        self.height
    }

    /// Height the box was built with (m).
    pub fn initial_height(&self) -> f64 {
        self.initial_height
    }

    /// Lower-left inner corner.
    pub fn lower_left(&self) -> DVec2 {
        self.lower_left
    }

    /// Enclosed area `W · H` (m²).
    pub fn area(&self) -> f64 {
        self.width * self.height
    }

    /// Platen settlement since the reference, `H_ref − H` (m, positive downwards).
    pub fn settlement(&self) -> f64 {
        self.reference_height - self.height
    }

    /// Vertical strain since the reference, `settlement / H_ref` (compression positive).
    pub fn vertical_strain(&self) -> f64 {
        self.settlement() / self.reference_height
    }

    /// Make the current height the zero of [`Oedometer::settlement`].
    pub fn reset_settlement_reference(&mut self) {
        self.reference_height = self.height;
    }

    /// Compression-positive vertical strain rate applied over the last step (1/s).
    pub fn strain_rate(&self) -> f64 {
        self.rate
    }

    /// Force on the platen at the last step (N): contacts and external loads.
    pub fn platen_force(&self) -> DVec2 {
        self.platen_force
    }

    /// Total stress the platen carried at the last step, `F_y / (W t)` (Pa, compression
    /// positive) — what the servo reads.
    pub fn platen_stress(&self) -> f64 {
        self.platen_stress
    }

    /// Mean total stress on the two side walls at the last step,
    /// `(F_right,x − F_left,x) / (2 H t)` (Pa, compression positive).
    pub fn lateral_stress(&self) -> f64 {
        self.lateral_stress
    }

    /// Force on each side wall at the last step, `[right, left]` (N).
    pub fn side_forces(&self) -> [DVec2; 2] {
        self.side_forces
    }

    /// Force on the bottom at the last step (N).
    pub fn bottom_force(&self) -> DVec2 {
        self.bottom_force
    }

    /// Total boundary stress of the last step (eq 2.12 over all four walls, Pa).
    pub fn total_stress(&self) -> Tensor2 {
        self.total_stress
    }

    /// The walls (also [`Boundary::walls`]).
    pub fn walls(&self) -> &WallSet {
        &self.walls
    }

    fn place(&mut self, velocity: f64) -> Result<(), DemError> {
        let vertices = Self::vertices_at(self.lower_left, self.width, self.height);
        self.scratch_vertices.clear();
        self.scratch_vertices.extend_from_slice(&vertices);
        self.scratch_velocities.clear();
        self.scratch_velocities.resize(6, DVec2::ZERO);
        // Only the platen's vertices move as material; the side walls' top ends follow
        // the platen in position but their material stays at rest.
        self.scratch_velocities[3] = DVec2::new(0.0, velocity);
        self.scratch_velocities[4] = DVec2::new(0.0, velocity);
        self.walls
            .set_vertices(&self.scratch_vertices, &self.scratch_velocities)
    }
}

impl Boundary for Oedometer {
    fn walls(&self) -> &WallSet {
        &self.walls
    }

    fn advance(&mut self, reading: &BoundaryReading<'_>, time_step: f64) -> Result<(), DemError> {
        self.total_stress = reading.total_stress;
        let force = |k: usize| {
            reading
                .segment_forces
                .get(k)
                .copied()
                .unwrap_or(DVec2::ZERO)
        };
        self.platen_force = force(OEDOMETER_PLATEN);
        self.side_forces = [force(OEDOMETER_RIGHT), force(OEDOMETER_LEFT)];
        self.bottom_force = force(OEDOMETER_BOTTOM);
        let t = reading.thickness;
        self.platen_stress = self.platen_force.y / (self.width * t);
        let [right, left] = self.side_forces;
        self.lateral_stress = 0.5 * (right.x - left.x) / (self.height * t);
        let rate = match self.control {
            PlatenControl::Fixed => 0.0,
            PlatenControl::StrainRate { rate } => rate,
            PlatenControl::StressServo { stress, servo } => servo.rate(
                stress,
                self.platen_stress,
                &mut self.servo_integral,
                time_step,
            ),
        };
        self.rate = rate;
        let old = self.height;
        self.log_height -= rate * time_step;
        self.height = self.initial_height * self.log_height.exp();
        let velocity = if rate == 0.0 {
            0.0
        } else {
            (self.height - old) / time_step
        };
        self.place(velocity)
    }
}
