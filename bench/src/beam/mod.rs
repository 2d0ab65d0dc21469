//! The real beam of the RS400: cone, sub-rays, return power, detection, noise.
//!
//! A shot samples the footprint (d(R) = √(a² + (Rθ)²), see
//! [`geometry::footprint_diameter_m`]) with `Sensor::sub_rays` skew sub-rays
//! over a Gaussian profile, casts them all ([`cast`]), gives each hit a return
//! power w·ρ·|cos i|/R², groups the hits in range gates and reports the first
//! group whose power crosses the threshold, with the range noise of the scene.
//! Every constant and its source is in `docs/beam-model.md`.

pub mod cast;
pub mod geometry;

use nalgebra::UnitQuaternion;
use parry3d::query::Ray;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::Serialize;

pub use cast::{Bundle, CastMethod, SubHit};
pub use geometry::{
    SubRay, beam_ray, footprint_diameter_m, mount_direction_body, range_to_world_point,
    sub_ray_layout,
};

use crate::frames;
use crate::scene::model::{RangeNoise, Sensor, Vec3};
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
}

impl Default for BeamParams {
    fn default() -> Self {
        Self {
            ref_reflectivity: REF_BRIGHT,
            range_gate_m: RANGE_GATE_M,
            pointing_jitter_rad: POINTING_JITTER_RAD,
            method: CastMethod::Candidates,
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
        Ok(Beam {
            sensor: sensor.clone(),
            params,
            layout: sub_ray_layout(sensor.sub_rays),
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

    /// The sub-rays of a beam from `origin` along unit `dir` (world, glam f32) and
    /// the bounds on their spread that the candidate cast relies on.
    pub fn sub_rays(&self, origin: &Vec3, dir: &Vec3) -> Bundle {
        let (e1, e2) = geometry::perpendicular_basis(dir);
        let half_a = 0.5 * self.sensor.aperture_m;
        let half_tan = (0.5 * self.sensor.divergence_rad).tan();
        let central = Ray::new(frames::to_glam(origin), frames::to_glam(dir).normalize());
        let (mut offset, mut tilt) = (0.0f32, 0.0f32);
        let rays: Vec<Ray> = self
            .layout
            .iter()
            .map(|s| {
                // Origin offset radial, direction offset tangential: the skew rays'
                // envelope is the hyperboloid d(R) = √(a² + (Rθ)²).
                let radial = e1 * s.u + e2 * s.v;
                let tangential = e2 * s.u - e1 * s.v;
                let o = origin + radial * half_a;
                let d = dir + tangential * half_tan;
                let ray = Ray::new(frames::to_glam(&o), frames::to_glam(&d).normalize());
                offset = offset.max((ray.origin - central.origin).length());
                tilt = tilt.max((ray.dir - central.dir).length());
                ray
            })
            .collect();
        let max_toi = self.sensor.max_range_m as f32;
        // Slack for f32 rounding of the box tests (far above it at 360 m).
        let reach = (offset + max_toi * tilt) * 1.01 + 1e-3 + max_toi * 1e-6;
        Bundle {
            rays,
            central,
            reach,
            offset: offset * 1.01 + 1e-6,
            tilt: tilt * 1.01 + 1e-7,
        }
    }

    /// Casts the beam from `origin` along `dir` without jitter or noise: the physics of one shot.
    pub fn cast(&self, world: &World, origin: &Vec3, dir: &Vec3) -> Echo {
        let mut hits = Vec::with_capacity(self.layout.len());
        let bundle = self.sub_rays(origin, dir);
        cast::cast_sub_rays(
            world,
            &bundle,
            self.sensor.max_range_m as f32,
            self.params.method,
            &mut hits,
        );
        self.detect(world, &bundle.rays, &hits)
    }

    /// Groups sub-ray hits into echoes and applies the threshold.
    pub fn detect(&self, world: &World, rays: &[Ray], hits: &[Option<SubHit>]) -> Echo {
        // (sub-ray, range, obstacle, power)
        let mut list: Vec<(usize, f64, usize, f64)> = hits
            .iter()
            .enumerate()
            .filter_map(|(k, h)| {
                let h = h.as_ref()?;
                let w = self.layout.get(k)?.weight;
                let rho = world.obstacle_reflectivity(h.obstacle).unwrap_or(0.0);
                let r = h.toi as f64;
                let rp = r.max(MIN_POWER_RANGE_M);
                Some((
                    k,
                    r,
                    h.obstacle,
                    w * rho * h.cos_incidence as f64 / (rp * rp),
                ))
            })
            .collect();
        let sub_ray_hits = list.len();
        list.sort_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0)));
        let mut first: Option<ShotTruth> = None;
        let mut start = 0;
        while start < list.len() {
            let r0 = list.get(start).map(|h| h.1).unwrap_or(0.0);
            let end = list
                .iter()
                .skip(start)
                .position(|h| h.1 - r0 > self.params.range_gate_m)
                .map_or(list.len(), |p| start + p);
            let group = list.get(start..end).unwrap_or(&[]);
            let truth = self.echo_truth(world, rays, group);
            if truth.detected {
                return Echo {
                    truth: Some(truth),
                    sub_ray_hits,
                    sub_rays: self.layout.len(),
                };
            }
            if first.is_none() {
                first = Some(truth);
            }
            start = end;
        }
        Echo {
            truth: first,
            sub_ray_hits,
            sub_rays: self.layout.len(),
        }
    }

    /// Truth of one range group.
    fn echo_truth(
        &self,
        world: &World,
        rays: &[Ray],
        group: &[(usize, f64, usize, f64)],
    ) -> ShotTruth {
        let power: f64 = group.iter().map(|h| h.3).sum();
        let mut range = 0.0;
        let mut point = Vec3::zeros();
        let mut per_obstacle: Vec<(usize, f64, f64)> = Vec::new(); // (obstacle, power, weight)
        for &(k, r, ob, p) in group {
            // Zero-power hits (black targets, grazing) still locate the echo if all are zero.
            let wgt = if power > 0.0 {
                p / power
            } else {
                1.0 / group.len() as f64
            };
            range += wgt * r;
            if let Some(ray) = rays.get(k) {
                point += frames::from_glam(ray.point_at(r as f32)) * wgt;
            }
            let w = self.layout.get(k).map_or(0.0, |s| s.weight);
            match per_obstacle.iter_mut().find(|e| e.0 == ob) {
                Some(e) => {
                    e.1 += p;
                    e.2 += w;
                }
                None => per_obstacle.push((ob, p, w)),
            }
        }
        let (obstacle, _, coverage) = per_obstacle
            .iter()
            .copied()
            .max_by(|a, b| a.1.total_cmp(&b.1).then(a.2.total_cmp(&b.2)))
            .unwrap_or((usize::MAX, 0.0, 0.0));
        let return_power = power / self.threshold;
        ShotTruth {
            range_m: range,
            hit_point: point,
            obstacle,
            obstacle_name: world.obstacle_name(obstacle).unwrap_or("").to_string(),
            coverage,
            return_power,
            detected: return_power >= 1.0,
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
