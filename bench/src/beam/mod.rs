//! The real beam of the RS400: cone, sub-rays, return power, detection, noise.
//!
//! A shot samples the footprint (d(R) = √(a² + (Rθ)²), see
//! [`geometry::footprint_diameter_m`]) with `Sensor::sub_rays` skew sub-rays
//! over a Gaussian profile, casts them all against the world
//! ([`crate::world::query::cast_sub_rays`]), gives each hit a return
//! power w·ρ·|cos i|/R², groups the hits in range gates and reports the first
//! group whose power crosses the threshold, with the range noise of the scene.
//! Every constant and its source is in `docs/beam-model.md`.
//!
//! The two halves meet in one type: [`footprint`] casts the footprint and yields a
//! [`Footprint`] (weighted samples that met a surface), [`detect`] turns a
//! `Footprint` into an [`Echo`]. `Beam::fire` adds jitter and range noise around them.

mod detect;
mod footprint;
mod geometry;

use nalgebra::UnitQuaternion;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::Serialize;

pub use crate::world::query::{Bundle, CastMethod, SubHit};
pub use geometry::{
    RS400_APERTURE_M, RS400_DIVERGENCE_MRAD, RS400_FOOTPRINT_M, RS400_FOOTPRINT_RANGE_M, SubRay,
    beam_ray, divergence_for_footprint, footprint_diameter_m, mount_direction_body,
    range_to_world_point, sub_ray_layout,
};

use crate::scene::{RangeNoise, Sensor, Vec3};
use crate::world::World;

/// Errors of the beam model, naming the sensor field at fault.
#[derive(Debug, thiserror::Error)]
pub enum BeamError {
    /// A sensor or beam parameter is out of its physical range.
    #[error("beam: {field} = {value}: {why}")]
    BadParameter {
        /// Field name.
        field: &'static str,
        /// The value given.
        value: f64,
        /// What it must be.
        why: &'static str,
    },
}

/// Reflectivity of the reference target that is detected exactly out to `max_range_m`
/// when it fills the footprint at normal incidence (ASSUMPTION: the data sheet's
/// 360 m is taken as the range to a bright, 90 % diffuse target).
pub const REF_BRIGHT: f64 = 0.9;
/// Range gate: hits closer together than this form one echo, metres (ASSUMPTION:
/// ≈ a 10 ns pulse, c·τ/2 = 1.5 m, typical of small pulsed 905 nm diodes).
pub const RANGE_GATE_M: f64 = 1.5;
/// Standard deviation of the per-shot pointing jitter per axis, radians
/// (ASSUMPTION: airframe vibration and mount compliance, ⅕ of the divergence).
pub const POINTING_JITTER_RAD: f64 = 1.0e-4;
/// Ranges below this count as this in the 1/R² power law, metres (the receiver saturates).
pub const MIN_POWER_RANGE_M: f64 = 1.0;

/// Tunable constants of the beam model (defaults: the constants above).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct BeamParams {
    /// See [`REF_BRIGHT`].
    pub ref_reflectivity: f64,
    /// See [`RANGE_GATE_M`].
    pub range_gate_m: f64,
    /// See [`POINTING_JITTER_RAD`].
    pub pointing_jitter_rad: f64,
    /// How the sub-rays are cast.
    #[serde(skip)]
    pub method: CastMethod,
    /// Sub-samples per side of a refined footprint cell (0: no refinement); see
    /// [`footprint::REFINE_SPLIT`].
    pub refine_split: usize,
}

impl Default for BeamParams {
    fn default() -> Self {
        Self {
            ref_reflectivity: REF_BRIGHT,
            range_gate_m: RANGE_GATE_M,
            pointing_jitter_rad: POINTING_JITTER_RAD,
            method: CastMethod::Candidates,
            refine_split: footprint::REFINE_SPLIT,
        }
    }
}

/// What the beam physically met in one shot (kept even when nothing was detected).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ShotTruth {
    /// Power-weighted true range of the echo, metres.
    pub range_m: f64,
    /// Power-weighted mean hit point of the echo, world NED.
    pub hit_point: Vec3,
    /// Obstacle index returning most of the echo's power.
    pub obstacle: usize,
    /// Its name.
    pub obstacle_name: String,
    /// Fraction of the footprint's weight on that obstacle within the echo, 0–1.
    pub coverage: f64,
    /// Echo power relative to the detection threshold (≥ 1 ⇒ detected).
    pub return_power: f64,
    /// Whether this echo crossed the threshold.
    pub detected: bool,
}

/// One sample of a shot's footprint that met a surface: all the detector sees of it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FootprintHit {
    /// Share of the transmitted power the sample stands for (a footprint's samples sum to 1).
    pub weight: f64,
    /// Distance along the sample's ray from its origin to the surface, metres.
    pub range_m: f64,
    /// Obstacle index.
    pub obstacle: usize,
    /// |cos| of the angle between the sample's ray and the surface normal.
    pub cos_incidence: f64,
    /// Where it met the surface, world NED.
    pub point: Vec3,
}

/// What one shot's footprint met: the samples that hit, and how many were cast.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Footprint {
    /// The samples that met a surface within the maximum range.
    pub hits: Vec<FootprintHit>,
    /// Samples cast (hit or not).
    pub samples: usize,
}

/// The physical outcome of casting a beam: the echo and how many sub-rays hit.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Echo {
    /// The detected echo, or the nearest undetected one, or none if nothing was hit.
    pub truth: Option<ShotTruth>,
    /// Sub-rays that hit anything within the maximum range.
    pub sub_ray_hits: usize,
    /// Sub-rays cast.
    pub sub_rays: usize,
}

/// One measurement of the range finder with its truth.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Shot {
    /// Beam origin (exit aperture), world NED.
    pub origin: Vec3,
    /// Nominal unit beam direction (before pointing jitter), world NED.
    pub direction: Vec3,
    /// What the device prints: metres with two decimals, or `None` (no target).
    pub reported_range_m: Option<f64>,
    /// What the beam met.
    pub truth: Option<ShotTruth>,
    /// Sub-rays that hit anything.
    pub sub_ray_hits: usize,
    /// Sub-rays cast.
    pub sub_rays: usize,
}

/// The RS400 beam: layout, constants and the seeded noise stream of one shot sequence.
#[derive(Debug, Clone)]
pub struct Beam {
    sensor: Sensor,
    params: BeamParams,
    layout: Vec<SubRay>,
    /// 1/|dir + tangential·tan(θ/2)| per sub-ray (the tangential offset is ⟂ dir, of length ρ).
    dir_scale: Vec<f32>,
    /// How the footprint's cells are refined near silhouettes.
    refinement: footprint::Refinement,
    rng: ChaCha8Rng,
    /// Echo power (w·ρ·cos/R²) at the detection threshold.
    threshold: f64,
}

impl Beam {
    /// A beam for `sensor` with the default constants, its noise seeded by `seed`.
    pub fn new(sensor: &Sensor, seed: u64) -> Result<Beam, BeamError> {
        Self::with_params(sensor, BeamParams::default(), seed)
    }

    /// A beam with explicit constants.
    pub fn with_params(sensor: &Sensor, params: BeamParams, seed: u64) -> Result<Beam, BeamError> {
        let check = |field, value: f64, ok: bool, why| {
            if ok && value.is_finite() {
                Ok(())
            } else {
                Err(BeamError::BadParameter { field, value, why })
            }
        };
        check(
            "sensor.max_range_m",
            sensor.max_range_m,
            sensor.max_range_m > 0.0,
            "must be positive",
        )?;
        check(
            "sensor.divergence_rad",
            sensor.divergence_rad,
            sensor.divergence_rad >= 0.0 && sensor.divergence_rad < 0.1,
            "must be in [0, 0.1) rad",
        )?;
        check(
            "sensor.aperture_m",
            sensor.aperture_m,
            sensor.aperture_m >= 0.0 && sensor.aperture_m < 1.0,
            "must be in [0, 1) m",
        )?;
        check(
            "sensor.accuracy_m",
            sensor.accuracy_m,
            sensor.accuracy_m >= 0.0,
            "must be non-negative",
        )?;
        check(
            "sensor.sub_rays",
            sensor.sub_rays as f64,
            (1..=4096).contains(&sensor.sub_rays),
            "must be 1–4096",
        )?;
        if let RangeNoise::Gaussian { sigma_m } = sensor.noise {
            check(
                "sensor.noise.sigma_m",
                sigma_m,
                sigma_m >= 0.0,
                "must be non-negative",
            )?;
        }
        check(
            "ref_reflectivity",
            params.ref_reflectivity,
            params.ref_reflectivity > 0.0 && params.ref_reflectivity <= 1.0,
            "must be in (0, 1]",
        )?;
        check(
            "range_gate_m",
            params.range_gate_m,
            params.range_gate_m >= 0.0,
            "must be non-negative",
        )?;
        check(
            "pointing_jitter_rad",
            params.pointing_jitter_rad,
            params.pointing_jitter_rad >= 0.0,
            "must be non-negative",
        )?;
        let threshold = params.ref_reflectivity / (sensor.max_range_m * sensor.max_range_m);
        let layout = sub_ray_layout(sensor.sub_rays);
        let half_tan = (0.5 * sensor.divergence_rad).tan();
        let dir_scale = layout
            .iter()
            .map(|s| (1.0 / (1.0 + (s.rho * half_tan).powi(2)).sqrt()) as f32)
            .collect();
        check(
            "refine_split",
            params.refine_split as f64,
            params.refine_split <= footprint::MAX_REFINE_SPLIT,
            "must be at most 32",
        )?;
        let refinement = footprint::Refinement::new(&layout, half_tan, params.refine_split);
        Ok(Beam {
            sensor: sensor.clone(),
            params,
            layout,
            dir_scale,
            refinement,
            rng: ChaCha8Rng::seed_from_u64(seed),
            threshold,
        })
    }

    /// The sensor this beam models.
    pub fn sensor(&self) -> &Sensor {
        &self.sensor
    }

    /// The constants in use.
    pub fn params(&self) -> &BeamParams {
        &self.params
    }

    /// The sub-ray layout (weights sum to 1).
    pub fn layout(&self) -> &[SubRay] {
        &self.layout
    }

    /// Fires one shot from a vehicle pose: pointing jitter, cast, detection, range noise.
    /// Each shot draws exactly four numbers from the stream, hit or not.
    pub fn fire(&mut self, world: &World, position: &Vec3, attitude: &UnitQuaternion<f64>) -> Shot {
        let (origin, direction) = beam_ray(position, attitude, &self.sensor);
        let jx: f64 = StandardNormal.sample(&mut self.rng);
        let jy: f64 = StandardNormal.sample(&mut self.rng);
        let z: f64 = StandardNormal.sample(&mut self.rng);
        let u: f64 = self.rng.random::<f64>();
        let (e1, e2) = geometry::perpendicular_basis(&direction);
        let sigma = self.params.pointing_jitter_rad;
        let aimed = (direction + (e1 * jx + e2 * jy) * sigma).normalize();
        let echo = self.cast(world, &origin, &aimed);
        let acc = self.sensor.accuracy_m;
        let noise = match self.sensor.noise {
            RangeNoise::None => 0.0,
            RangeNoise::Gaussian { sigma_m } => (z * sigma_m).clamp(-acc, acc),
            RangeNoise::Uniform => (2.0 * u - 1.0) * acc,
        };
        let reported_range_m = echo
            .truth
            .as_ref()
            .filter(|t| t.detected)
            .map(|t| quantise_cm((t.range_m + noise).clamp(0.0, self.sensor.max_range_m)));
        Shot {
            origin,
            direction,
            reported_range_m,
            truth: echo.truth,
            sub_ray_hits: echo.sub_ray_hits,
            sub_rays: echo.sub_rays,
        }
    }

    /// Maximum detection range of a target of reflectivity `rho` filling the footprint at
    /// normal incidence: R_max·√(ρ/ρ_ref), never beyond R_max.
    pub fn max_range_for(&self, rho: f64) -> f64 {
        (self.sensor.max_range_m * (rho.max(0.0) / self.params.ref_reflectivity).sqrt())
            .min(self.sensor.max_range_m)
    }
}

/// Rounds to centimetres, as the device prints two decimals.
pub fn quantise_cm(r: f64) -> f64 {
    (r * 100.0).round() / 100.0
}
