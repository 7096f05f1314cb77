//! The ring boundary of the thesis (4.2.1, 3.4): `N_b` hinged segments whose vertices
//! start on a circle and move affinely, `x_β = c + F (X_β − c)`, with a diagonal
//! deformation map `F = diag(F_x, F_y)` accumulated from the strain rates of the active
//! control mode.
//!
//! Sign conventions (SPEC §1): stresses and strain rates are compression positive, so a
//! positive rate shortens that axis: `ẋ_β = −ε̇ (x_β − c)`. Index 1 = x = lateral,
//! 2 = y = vertical. The servo law of eq 3.48 becomes
//! `ε̇_ii = g (σ^target_ii − σ_ii)/σ^target_ii`, clamped to `±ε̇_max`, with the vertices
//! moving by `ẋ = −ε̇ (x − c)`: too little stress compresses, too much relieves. (Eq 3.48
//! taken literally, `ẋ = +g (σ^target − σ)(x − c)/σ^target` with compression-positive
//! stresses, would expand the ring when the stress is too low and never converge.)
//!
//! Invariants: vertices are recomputed from the reference vertices and `F` each step (no
//! drift of individual vertices); `F` is updated by exact exponentials, so the
//! constant-volume mode `ε̇_11 = −ε̇_22` keeps `det F` at 1 to rounding; vertex velocities
//! are the exact displacement over the step divided by Δt.

use glam::DVec2;
use serde::{Deserialize, Serialize};

use super::{AffineVelocity, Boundary, BoundaryReading, WallSet};
use crate::params::check_positive;
use crate::{DemError, Tensor2};

/// Settings of a stress servo (mode 1, and the lateral stress of mode 3): a proportional–
/// integral law on the relative stress error `e = (σ^target − σ)/σ^target`,
/// `ε̇ = clamp(g e + I, ±ε̇_max)`, `İ = g e / T_i`.
///
/// The proportional part is eq 3.48. The integral part is what lets mode 3 hold σ11 while
/// the sample dilates at a steady rate: a purely proportional servo needs a standing error
/// `ε̇_lateral / g` to move the wall at all, which at practical loading rates is tens of
/// percent. The integral is clamped to `±ε̇_max`, and [`AntiWindup`] says when it may
/// accumulate.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ServoSettings {
    /// Proportional gain `g` (1/s), > 0.
    pub gain: f64,
    /// Integral time `T_i` (s), > 0; `f64::INFINITY` turns the integral part off.
    pub integral_time: f64,
    /// Cap on the servo's strain rate magnitude (1/s), > 0.
    pub max_strain_rate: f64,
    /// When the integral may accumulate ([`ServoSettings::new`]: the error band).
    pub anti_windup: AntiWindup,
}

/// When a servo's integral accumulates (its guard against wind-up).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AntiWindup {
    /// Only while `|e| < 0.5`. Made for an approach from far away (mode 1 from a loose
    /// state, `e ≈ 1` for a long time), where any integral gathered on the way overshoots.
    /// Its weakness: a servo thrown out of the band (a start-up overshoot past 50 %) is
    /// proportional only from then on, and if the rate it must follow exceeds `0.5 g` it
    /// never returns: it holds the standing error `ε̇ / g`.
    #[default]
    ErrorBand,
    /// Conditional integration: always, except while the unclamped output `g e + I`
    /// lies at or beyond `±ε̇_max` (the integral is itself clamped to `±ε̇_max`, so that
    /// is when the error pushes the output past the cap). A servo that must follow a
    /// steady rate below its cap (mode 3's lateral wall) reaches zero error from any start.
    Saturation,
}

/// Errors larger than this do not feed the integral of an [`AntiWindup::ErrorBand`] servo.
const INTEGRAL_BAND: f64 = 0.5;

impl ServoSettings {
    /// Servo with gain `gain` (1/s), integral time `integral_time` (s, may be infinite)
    /// and rate cap `max_strain_rate` (1/s).
    ///
    /// # Errors
    /// [`DemError::InvalidParameter`] naming `servo.gain`, `servo.integral_time` or
    /// `servo.max_strain_rate`.
    pub fn new(gain: f64, integral_time: f64, max_strain_rate: f64) -> Result<Self, DemError> {
        let servo = Self {
            gain,
            integral_time,
            max_strain_rate,
            anti_windup: AntiWindup::ErrorBand,
        };
        servo.validate()?;
        Ok(servo)
    }

    /// Check every field.
    ///
    /// # Errors
    /// [`DemError::InvalidParameter`] naming the field.
    pub fn validate(&self) -> Result<(), DemError> {
        check_positive("servo.gain", self.gain)?;
        if self.integral_time.is_nan() || self.integral_time <= 0.0 {
            return Err(DemError::InvalidParameter {
                field: "servo.integral_time",
                value: self.integral_time,
                allowed: "> 0 (infinite: no integral action)",
            });
        }
        check_positive("servo.max_strain_rate", self.max_strain_rate)
    }

    /// Compression-positive strain rate at stress `current` for target `target > 0`,
    /// advancing the integral state `integral` (1/s) over `time_step`.
    #[inline]
    pub fn rate(&self, target: f64, current: f64, integral: &mut f64, time_step: f64) -> f64 {
        let error = (target - current) / target;
        let integrates = match self.anti_windup {
            AntiWindup::ErrorBand => error.abs() < INTEGRAL_BAND,
            // |I| ≤ ε̇_max, so an unclamped output beyond the cap is the error's doing.
            AntiWindup::Saturation => (self.gain * error + *integral).abs() < self.max_strain_rate,
        };
        if integrates && self.integral_time.is_finite() {
            *integral = (*integral + self.gain * error * time_step / self.integral_time)
                .clamp(-self.max_strain_rate, self.max_strain_rate);
        }
        (self.gain * error + *integral).clamp(-self.max_strain_rate, self.max_strain_rate)
    }

    /// The same servo with anti-wind-up rule `anti_windup`.
    #[must_use]
    pub fn with_anti_windup(self, anti_windup: AntiWindup) -> Self {
        Self {
            anti_windup,
            ..self
        }
    }
}

/// How the ring moves (the thesis' modes 1–3, plus "held still").
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "snake_case")]
pub enum RingControl {
    /// No motion.
    Fixed,
    /// Mode 1 (eq 3.48): servo both normal stresses to targets (Pa, compression positive).
    StressServo {
        /// Target σ11 (lateral).
        lateral_stress: f64,
        /// Target σ22 (vertical).
        vertical_stress: f64,
        /// Servo gain and cap.
        servo: ServoSettings,
    },
    /// Mode 2 (eq 3.46): constant compression-positive strain rates (1/s).
    /// [`RingControl::constant_volume`] gives `ε̇_11 = −ε̇_22` (eq 3.47).
    StrainRate {
        /// ε̇_11 (lateral).
        lateral_rate: f64,
        /// ε̇_22 (vertical).
        vertical_rate: f64,
    },
    /// Mode 3: prescribed vertical rate ε̇_22 (1/s), servoed lateral stress σ11 (Pa).
    Biaxial {
        /// ε̇_22, compression positive.
        vertical_rate: f64,
        /// Target σ11.
        lateral_stress: f64,
        /// Servo gain and cap for σ11.
        servo: ServoSettings,
    },
}

impl RingControl {
    /// Mode 1 with the same target in both directions.
    pub fn isotropic(stress: f64, servo: ServoSettings) -> Self {
        Self::StressServo {
            lateral_stress: stress,
            vertical_stress: stress,
            servo,
        }
    }

    /// Mode 2 with the same compression-positive strain rate (1/s) in both directions.
    pub fn isotropic_strain_rate(rate: f64) -> Self {
        Self::StrainRate {
            lateral_rate: rate,
            vertical_rate: rate,
        }
    }

    /// The constant-volume method: mode 2 with `ε̇_11 = −ε̇_22` (eq 3.47).
    pub fn constant_volume(vertical_rate: f64) -> Self {
        Self::StrainRate {
            lateral_rate: -vertical_rate,
            vertical_rate,
        }
    }

    /// Check the mode's values.
    ///
    /// # Errors
    /// [`DemError::InvalidParameter`] naming the field.
    pub fn validate(&self) -> Result<(), DemError> {
        let finite = |field: &'static str, value: f64| {
            if value.is_finite() {
                Ok(())
            } else {
                Err(DemError::InvalidParameter {
                    field,
                    value,
                    allowed: "finite",
                })
            }
        };
        match *self {
            Self::Fixed => Ok(()),
            Self::StressServo {
                lateral_stress,
                vertical_stress,
                servo,
            } => {
                check_positive("control.lateral_stress", lateral_stress)?;
                check_positive("control.vertical_stress", vertical_stress)?;
                servo.validate()
            }
            Self::StrainRate {
                lateral_rate,
                vertical_rate,
            } => {
                finite("control.lateral_rate", lateral_rate)?;
                finite("control.vertical_rate", vertical_rate)
            }
            Self::Biaxial {
                vertical_rate,
                lateral_stress,
                servo,
            } => {
                finite("control.vertical_rate", vertical_rate)?;
                check_positive("control.lateral_stress", lateral_stress)?;
                servo.validate()
            }
        }
    }

    /// What this mode servos: the lateral and the vertical stress targets with their
    /// servo settings, `None` for a direction moved at a prescribed rate or held.
    fn servoed(&self) -> [Option<(f64, ServoSettings)>; 2] {
        match *self {
            Self::Fixed | Self::StrainRate { .. } => [None, None],
            Self::StressServo {
                lateral_stress,
                vertical_stress,
                servo,
            } => [
                Some((lateral_stress, servo)),
                Some((vertical_stress, servo)),
            ],
            Self::Biaxial {
                lateral_stress,
                servo,
                ..
            } => [Some((lateral_stress, servo)), None],
        }
    }

    /// Compression-positive strain rates `(ε̇_11, ε̇_22)` this mode asks for at total stress
    /// `stress`, advancing the servo integrals `integral` over `time_step`.
    pub fn rates(&self, stress: &Tensor2, integral: &mut DVec2, time_step: f64) -> DVec2 {
        match *self {
            Self::Fixed => DVec2::ZERO,
            Self::StressServo {
                lateral_stress,
                vertical_stress,
                servo,
            } => DVec2::new(
                servo.rate(lateral_stress, stress.xx, &mut integral.x, time_step),
                servo.rate(vertical_stress, stress.yy, &mut integral.y, time_step),
            ),
            Self::StrainRate {
                lateral_rate,
                vertical_rate,
            } => DVec2::new(lateral_rate, vertical_rate),
            Self::Biaxial {
                vertical_rate,
                lateral_stress,
                servo,
            } => DVec2::new(
                servo.rate(lateral_stress, stress.xx, &mut integral.x, time_step),
                vertical_rate,
            ),
        }
    }
}

/// Engineering strains from the ring map, compression positive, relative to the strain
/// reference ([`Ring::reset_strain_reference`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct RingStrain {
    /// ε_11 = 1 − F_x/F_x,ref (lateral).
    pub lateral: f64,
    /// ε_22 = ε_a = 1 − F_y/F_y,ref (vertical, axial).
    pub vertical: f64,
    /// ε_v = 1 − A/A_ref = 1 − det F/det F_ref (area contraction positive).
    pub volumetric: f64,
}

/// The ring: `N_b` hinged segments moved affinely by a [`RingControl`].
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct Ring {
    walls: WallSet,
    centre: DVec2,
    radius: f64,
    reference_offsets: Vec<DVec2>,
    /// `ln F_x, ln F_y`: summing logarithmic increments keeps `ε̇_11 = −ε̇_22` exactly
    /// area-preserving (the two sums are exact negatives of each other).
    log_stretch: DVec2,
    stretch: DVec2,
    /// `log_stretch` at the strain reference.
    strain_reference: DVec2,
    rates: DVec2,
    servo_integral: DVec2,
    control: RingControl,
    last_stress: Tensor2,
    scratch_vertices: Vec<DVec2>,
    scratch_velocities: Vec<DVec2>,
}

/// Number of ring segments in the thesis (4.2.1).
pub const THESIS_RING_SEGMENTS: usize = 278;

impl Ring {
    /// A ring of `segment_count` segments whose vertices lie on the circle of radius
    /// `radius` (m) about `centre`, vertex `k` at polar angle `2πk/segment_count`
    /// (counter-clockwise), wall friction `friction`, held [`RingControl::Fixed`].
    ///
    /// # Errors
    /// [`DemError::InvalidCount`] for fewer than 3 segments; [`DemError::InvalidParameter`]
    /// for a non-positive radius or negative friction.
    pub fn new(
        centre: DVec2,
        radius: f64,
        segment_count: usize,
        friction: f64,
    ) -> Result<Self, DemError> {
        check_positive("ring.radius", radius)?;
        if segment_count < 3 {
            return Err(DemError::InvalidCount {
                field: "ring.segment_count",
                value: segment_count,
                allowed: ">= 3",
            });
        }
        if !centre.is_finite() {
            return Err(DemError::InvalidParameter {
                field: "ring.centre",
                value: if centre.x.is_finite() {
                    centre.y
                } else {
                    centre.x
                },
                allowed: "finite",
            });
        }
        let reference_offsets: Vec<DVec2> = (0..segment_count)
            .map(|k| {
                radius * DVec2::from_angle(std::f64::consts::TAU * k as f64 / segment_count as f64)
            })
            .collect();
        let vertices = reference_offsets.iter().map(|&x| centre + x).collect();
        let walls = WallSet::closed_polygon(vertices, friction)?;
        Ok(Self {
            walls,
            centre,
            radius,
            scratch_vertices: Vec::with_capacity(segment_count),
            scratch_velocities: Vec::with_capacity(segment_count),
            reference_offsets,
            log_stretch: DVec2::ZERO,
            stretch: DVec2::ONE,
            strain_reference: DVec2::ZERO,
            rates: DVec2::ZERO,
            servo_integral: DVec2::ZERO,
            control: RingControl::Fixed,
            last_stress: Tensor2::ZERO,
        })
    }

    /// The thesis ring: 278 segments.
    ///
    /// # Errors
    /// As [`Ring::new`].
    pub fn thesis(centre: DVec2, radius: f64, friction: f64) -> Result<Self, DemError> {
        Self::new(centre, radius, THESIS_RING_SEGMENTS, friction)
    }

    /// The active control mode.
    pub fn control(&self) -> &RingControl {
        &self.control
    }

    /// Switch the control mode (takes effect at the next step). The servo integrals are
    /// kept when the new mode servos the same stresses to the same targets with the same
    /// settings (say mode 3 with another axial rate, as a ramp sets it), so such a switch
    /// is seamless, and reset otherwise.
    ///
    /// # Errors
    /// [`DemError::InvalidParameter`] from [`RingControl::validate`].
    pub fn set_control(&mut self, control: RingControl) -> Result<(), DemError> {
        control.validate()?;
        if control.servoed() != self.control.servoed() {
            self.servo_integral = DVec2::ZERO;
        }
        self.control = control;
        Ok(())
    }

    /// The servos' integral parts (compression-positive strain rates, 1/s; x lateral,
    /// y vertical).
    pub fn servo_integral(&self) -> DVec2 {
        self.servo_integral
    }

    /// Start the servos' integral parts at `rates` (compression-positive strain rates,
    /// 1/s; x lateral, y vertical), as if they had already been following those rates,
    /// instead of at rest. Call it after [`Ring::set_control`], which resets them. A
    /// servo that must follow a known rate from its first step (mode 3's lateral wall in
    /// an undrained test: about −ε̇22) then starts without the lag that its proportional
    /// part alone would need, `e = ε̇/g`.
    ///
    /// # Errors
    /// [`DemError::InvalidParameter`] naming `servo_integral` if a rate is not finite.
    pub fn preset_servo_integral(&mut self, rates: DVec2) -> Result<(), DemError> {
        for value in [rates.x, rates.y] {
            if !value.is_finite() {
                return Err(DemError::InvalidParameter {
                    field: "servo_integral",
                    value,
                    allowed: "finite",
                });
            }
        }
        self.servo_integral = rates;
        Ok(())
    }

    /// Centre `c` of the affine map (fixed).
    pub fn centre(&self) -> DVec2 {
        self.centre
    }

    /// Radius of the circle the vertices started on (m).
    pub fn initial_radius(&self) -> f64 {
        self.radius
    }

    /// Current diagonal of the deformation map `(F_x, F_y)` from the initial circle.
    pub fn stretch(&self) -> DVec2 {
        self.stretch
    }

    /// The ring's segments as a wall set (also [`Boundary::walls`]).
    pub fn walls(&self) -> &WallSet {
        &self.walls
    }

    /// Exact vertices, counter-clockwise; segment `k` joins vertex `k` to `k + 1` (mod n).
    pub fn vertices(&self) -> &[DVec2] {
        self.walls.vertices()
    }

    /// Enclosed area (m²).
    pub fn area(&self) -> f64 {
        self.walls.signed_area()
    }

    /// Compression-positive strain rates `(ε̇_11, ε̇_22)` applied over the last step (1/s).
    pub fn strain_rates(&self) -> DVec2 {
        self.rates
    }

    /// Total boundary stress read at the last step (Pa, compression positive).
    pub fn total_stress(&self) -> Tensor2 {
        self.last_stress
    }

    /// Strain since the strain reference.
    pub fn strain(&self) -> RingStrain {
        let log_ratio = self.log_stretch - self.strain_reference;
        RingStrain {
            lateral: -log_ratio.x.exp_m1(),
            vertical: -log_ratio.y.exp_m1(),
            volumetric: -(log_ratio.x + log_ratio.y).exp_m1(),
        }
    }

    /// Make the current pose the zero of [`Ring::strain`] (e.g. at the start of shearing).
    pub fn reset_strain_reference(&mut self) {
        self.strain_reference = self.log_stretch;
    }

    /// Scale the ring about its centre by `factor` in both directions instantly (used to
    /// place a ring around an existing packing). Velocities are zero afterwards.
    ///
    /// # Errors
    /// [`DemError::InvalidParameter`] naming `ring.scale` unless finite and > 0.
    pub fn scale(&mut self, factor: f64) -> Result<(), DemError> {
        check_positive("ring.scale", factor)?;
        self.log_stretch += DVec2::splat(factor.ln());
        self.stretch = DVec2::new(self.log_stretch.x.exp(), self.log_stretch.y.exp());
        self.place(DVec2::ZERO, 1.0)
    }

    fn place(&mut self, rates: DVec2, time_step: f64) -> Result<(), DemError> {
        self.scratch_vertices.clear();
        self.scratch_velocities.clear();
        for (k, &offset) in self.reference_offsets.iter().enumerate() {
            let x = self.centre + self.stretch * offset;
            self.scratch_vertices.push(x);
            let old = self.walls.vertices()[k];
            self.scratch_velocities.push(if rates == DVec2::ZERO {
                DVec2::ZERO
            } else {
                (x - old) / time_step
            });
        }
        self.walls
            .set_vertices(&self.scratch_vertices, &self.scratch_velocities)
    }
}

impl Boundary for Ring {
    fn walls(&self) -> &WallSet {
        &self.walls
    }

    fn advance(&mut self, reading: &BoundaryReading<'_>, time_step: f64) -> Result<(), DemError> {
        self.last_stress = reading.total_stress;
        let rates = self
            .control
            .rates(&reading.total_stress, &mut self.servo_integral, time_step);
        self.rates = rates;
        self.log_stretch -= rates * time_step;
        self.stretch = DVec2::new(self.log_stretch.x.exp(), self.log_stretch.y.exp());
        self.place(rates, time_step)
    }

    /// `v = −diag(ε̇_11, ε̇_22)·(x − c)`: compression-positive rates shrink the map.
    fn affine_velocity(&self) -> Option<AffineVelocity> {
        Some(AffineVelocity {
            origin: self.centre,
            gradient: [[-self.rates.x, 0.0], [0.0, -self.rates.y]],
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn reading(stress: Tensor2) -> BoundaryReading<'static> {
        BoundaryReading {
            total_stress: stress,
            segment_forces: &[],
            area: 0.0,
            thickness: 1.0,
        }
    }

    #[test]
    fn vertices_start_on_the_circle_counter_clockwise() {
        let ring = Ring::thesis(DVec2::new(1.0, 2.0), 0.02, 0.5).unwrap();
        assert_eq!(ring.vertices().len(), 278);
        for v in ring.vertices() {
            assert!((v.distance(DVec2::new(1.0, 2.0)) - 0.02).abs() < 1e-15);
        }
        let n = 278.0;
        let polygon = 0.5 * n * 0.02f64.powi(2) * (std::f64::consts::TAU / n).sin();
        assert!((ring.area() / polygon - 1.0).abs() < 1e-12);
    }

    #[test]
    fn constant_volume_keeps_the_area_exactly() {
        let mut ring = Ring::thesis(DVec2::ZERO, 0.02, 0.5).unwrap();
        let area = ring.area();
        ring.set_control(RingControl::constant_volume(50.0))
            .unwrap();
        for _ in 0..10_000 {
            ring.advance(&reading(Tensor2::ZERO), 1e-6).unwrap();
        }
        let strain = ring.strain();
        // ε_a = 1 − exp(−ε̇ t) at t = 1e-2 s.
        assert!((strain.vertical - (1.0 - (-0.5f64).exp())).abs() < 1e-12);
        assert!(strain.volumetric.abs() < 1e-15, "{}", strain.volumetric);
        assert!((ring.area() / area - 1.0).abs() < 1e-12);
        // Vertices follow the map exactly: the top vertex sits at y = F_y R.
        let top = ring.vertices()[278 / 4 + 1];
        let expected = ring.stretch().y * 0.02 * (std::f64::consts::TAU * 70.0 / 278.0).sin();
        assert!((top.y - expected).abs() < 1e-17);
    }

    #[test]
    fn servo_compresses_when_stress_is_low_and_relieves_when_high() {
        let servo = ServoSettings::new(10.0, f64::INFINITY, 1.0).unwrap();
        let mut ring = Ring::thesis(DVec2::ZERO, 0.02, 0.5).unwrap();
        ring.set_control(RingControl::isotropic(1e5, servo))
            .unwrap();
        ring.advance(&reading(Tensor2::isotropic(0.5e5)), 1e-3)
            .unwrap();
        assert!(ring.strain_rates().x > 0.0 && ring.strain_rates().y > 0.0);
        assert!(ring.area() < 0.5 * 278.0 * 4e-4 * (std::f64::consts::TAU / 278.0).sin());
        ring.advance(&reading(Tensor2::isotropic(2e5)), 1e-3)
            .unwrap();
        assert!(ring.strain_rates().x < 0.0);
        // The rate is capped.
        ring.advance(&reading(Tensor2::isotropic(0.0)), 1e-3)
            .unwrap();
        assert_eq!(ring.strain_rates(), DVec2::splat(1.0));
    }

    #[test]
    fn invalid_ring_and_control_values_are_named() {
        assert!(matches!(
            Ring::new(DVec2::ZERO, -1.0, 278, 0.5),
            Err(DemError::InvalidParameter {
                field: "ring.radius",
                ..
            })
        ));
        assert!(matches!(
            Ring::new(DVec2::ZERO, 1.0, 2, 0.5),
            Err(DemError::InvalidCount { .. })
        ));
        let mut ring = Ring::thesis(DVec2::ZERO, 1.0, 0.5).unwrap();
        let bad = RingControl::isotropic(-5.0, ServoSettings::new(1.0, 1.0, 1.0).unwrap());
        assert!(matches!(
            ring.set_control(bad),
            Err(DemError::InvalidParameter {
                field: "control.lateral_stress",
                ..
            })
        ));
        assert!(ServoSettings::new(0.0, 1.0, 1.0).is_err());
        assert!(ServoSettings::new(1.0, 0.0, 1.0).is_err());
    }

    /// A servo against a linear sample that keeps loading it, `dσ/dt = K σ_c (ε̇ + d)`:
    /// holding σ_c needs `ε̇ = −d`. Starts at relative error `start_error` with no
    /// integral; returns the relative error and the integral after `steps` steps of
    /// 1e-4 s (`K g Δt = 0.1`, and the closed loop is overdamped: `ζ = 1.6`).
    fn follow_drift(
        anti_windup: AntiWindup,
        drift: f64,
        start_error: f64,
        steps: usize,
    ) -> (f64, f64) {
        let (target, stiffness, time_step) = (1e5, 50.0, 1e-4);
        let servo = ServoSettings::new(20.0, 1e-2, 4.0 * drift)
            .unwrap()
            .with_anti_windup(anti_windup);
        let mut stress = target * (1.0 - start_error);
        let mut integral = 0.0;
        for _ in 0..steps {
            let rate = servo.rate(target, stress, &mut integral, time_step);
            stress += stiffness * target * (rate + drift) * time_step;
        }
        ((target - stress) / target, integral)
    }

    #[test]
    fn a_band_servo_thrown_out_of_its_band_holds_the_proportional_standing_error() {
        // d = 0.64 g: the 10,000-disc case whose σ11 stayed 60 % above σ_c.
        let drift = 0.64 * 20.0;
        let (error, integral) = follow_drift(AntiWindup::ErrorBand, drift, -0.6, 2000);
        assert_eq!(integral, 0.0);
        assert!((error + drift / 20.0).abs() < 1e-9, "error {error}");
    }

    #[test]
    fn a_conditionally_integrating_servo_reaches_zero_error_from_the_same_start() {
        let drift = 0.64 * 20.0;
        let (error, integral) = follow_drift(AntiWindup::Saturation, drift, -0.6, 2000);
        // Slowest pole 113/s: after 0.2 s the start's error has decayed by e^-22.
        assert!(error.abs() < 1e-8, "error {error}");
        assert!(
            (integral + drift).abs() < 1e-6 * drift,
            "integral {integral}"
        );
        // A servo that stays inside the band and below its cap integrates by both rules,
        // to the same bits.
        let gentle = 0.2 * 20.0;
        let (error, integral) = follow_drift(AntiWindup::ErrorBand, gentle, -0.1, 2000);
        assert!(error.abs() < 1e-8, "error {error}");
        assert_eq!(
            follow_drift(AntiWindup::Saturation, gentle, -0.1, 2000),
            (error, integral)
        );
    }

    #[test]
    fn a_preset_integral_moves_the_wall_at_the_target_and_survives_a_change_of_axial_rate() {
        let servo = ServoSettings::new(20.0, 1e-2, 5.0)
            .unwrap()
            .with_anti_windup(AntiWindup::Saturation);
        let mut ring = Ring::thesis(DVec2::ZERO, 0.02, 0.5).unwrap();
        let biaxial = |vertical_rate, lateral_stress| RingControl::Biaxial {
            vertical_rate,
            lateral_stress,
            servo,
        };
        let control = biaxial(1.0, 1e5);
        ring.set_control(control).unwrap();
        assert!(matches!(
            ring.preset_servo_integral(DVec2::new(f64::NAN, 0.0)),
            Err(DemError::InvalidParameter {
                field: "servo_integral",
                ..
            })
        ));
        ring.preset_servo_integral(DVec2::new(-1.0, 0.0)).unwrap();
        let at_target = Tensor2 {
            xx: 1e5,
            ..Tensor2::ZERO
        };
        ring.advance(&reading(at_target), 1e-4).unwrap();
        assert_eq!(ring.strain_rates(), DVec2::new(-1.0, 1.0));
        // Another axial rate servos the same stress the same way: the integral stays.
        ring.set_control(biaxial(2.0, 1e5)).unwrap();
        ring.advance(&reading(at_target), 1e-4).unwrap();
        assert_eq!(ring.strain_rates(), DVec2::new(-1.0, 2.0));
        // Another target, or another mode in between, starts it at rest again.
        ring.set_control(biaxial(2.0, 2e5)).unwrap();
        assert_eq!(ring.servo_integral(), DVec2::ZERO);
        ring.preset_servo_integral(DVec2::new(-1.0, 0.0)).unwrap();
        ring.set_control(RingControl::Fixed).unwrap();
        ring.set_control(control).unwrap();
        ring.advance(&reading(at_target), 1e-4).unwrap();
        assert_eq!(ring.strain_rates(), DVec2::new(0.0, 1.0));
    }

    #[test]
    fn a_conditionally_integrating_servo_gathers_nothing_while_its_output_is_capped() {
        let servo = ServoSettings::new(20.0, 1e-2, 5.0)
            .unwrap()
            .with_anti_windup(AntiWindup::Saturation);
        // Far from the target (no stress yet): g e = 20 > 5, the output is capped.
        let mut integral = 0.0;
        assert_eq!(servo.rate(1e5, 0.0, &mut integral, 1e-4), 5.0);
        assert_eq!(integral, 0.0);
        // Below the cap it integrates: İ = g e / T_i.
        let rate = servo.rate(1e5, 0.9e5, &mut integral, 1e-4);
        assert!((integral - 20.0 * 0.1 * 1e-4 / 1e-2).abs() < 1e-15);
        assert!((rate - (2.0 + integral)).abs() < 1e-15);
    }
}
