//! The real beam of the RS400: cone, sub-rays, return power, detection, noise.
//!
//! A shot samples the footprint (d(R) = √(a² + (Rθ)²), see
//! [`geometry::footprint_diameter_m`]) with `Sensor::sub_rays` skew sub-rays
//! over a Gaussian profile, casts them all against the world
//! ([`crate::world::query::cast_sub_rays`]), gives each hit a return
//! power w·ρ·|cos i|/R², groups the hits in range gates, turns each group into a
//! (possibly stretched) pulse with a peak SNR, and detects it with the probability
//! of a threshold receiver in Gaussian noise ([`receiver`]); the first detected
//! echo (or an earlier false alarm) is reported, with range noise from its SNR.
//! Every constant and its source is in `docs/beam-model.md`.
//!
//! The two halves meet in one type: [`footprint`] casts the footprint and yields a
//! [`Footprint`] (weighted samples that met a surface), [`detect`] turns a
//! `Footprint` into an [`Echo`]. `Beam::fire` adds jitter and range noise around them.

mod detect;
mod footprint;
mod geometry;
pub mod receiver;

use nalgebra::UnitQuaternion;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;
use std::sync::Arc;

pub use crate::world::query::{Bundle, CastMethod, SubHit, SubHits};
pub use receiver::Receiver;

pub use geometry::{
    RS400_APERTURE_M, RS400_DIVERGENCE_MRAD, RS400_FOOTPRINT_M, RS400_FOOTPRINT_RANGE_M, SubRay,
    beam_ray, beam_ray_from_mount, divergence_for_footprint, footprint_diameter_m,
    mount_direction_body, range_to_world_point, sub_ray_layout,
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
/// P(detect) of the reference echo (ρ_ref filling the footprint, normal incidence)
/// at `max_range_m` (ASSUMPTION: data sheets quote the maximum range at a detection
/// probability; 0.9 is the usual figure for "reliably ranges to", and it keeps a
/// bright target at 350 m detected in nine shots out of ten, not one in two).
pub const PD_AT_MAX_RANGE: f64 = 0.9;
/// Per-shot false-alarm probability the threshold is set for, and injected
/// (ASSUMPTION: one phantom range in 10⁴ shots, ≈ one a quarter hour at 10 Hz;
/// small pulsed receivers are designed for 10⁻⁴–10⁻⁶ and the RS400 publishes none).
pub const FALSE_ALARM_RATE: f64 = 1.0e-4;
/// Range-noise floor of a strong echo, metres (ASSUMPTION: timing-clock and
/// walk-correction residue ≈ 0.3 ns; the data sheet gives only the ±1 m bound).
pub const RANGE_SIGMA_FLOOR_M: f64 = 0.05;
/// Constant fraction of the leading-edge discriminator: the echo is timed where its
/// rising edge reaches half its peak (ASSUMPTION: the usual CFD/half-maximum choice).
pub const CFD_FRACTION: f64 = 0.5;
/// The most echoes (range groups) of one shot the detector considers, nearest first.
pub const MAX_ECHOES: usize = 8;

/// How an echo is declared detected.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Default)]
pub enum Detection {
    /// A threshold receiver in Gaussian noise: P_d = Φ(SNR − T), drawn per shot; the
    /// echo is a stretched pulse timed by its leading edge (the default).
    #[default]
    Probabilistic,
    /// The old deterministic step: detected iff the echo's power reaches the
    /// reference power; its range is the power-weighted mean of its hits. Kept for
    /// tests of the grouping itself.
    Threshold,
}

/// Tunable constants of the beam model (defaults: the constants above).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct BeamParams {
    /// See [`REF_BRIGHT`].
    pub ref_reflectivity: f64,
    /// See [`RANGE_GATE_M`].
    pub range_gate_m: f64,
    /// See [`POINTING_JITTER_RAD`].
    pub pointing_jitter_rad: f64,
    /// How echoes are detected.
    pub detection: Detection,
    /// Per-shot probability of a false alarm injected by `fire` (the receiver's
    /// threshold stays set for [`FALSE_ALARM_RATE`]; 0 switches false alarms off).
    pub false_alarm_rate: f64,
    /// See [`PD_AT_MAX_RANGE`].
    pub pd_at_max_range: f64,
    /// See [`RANGE_SIGMA_FLOOR_M`].
    pub range_sigma_floor_m: f64,
    /// How the sub-rays are cast.
    #[serde(skip)]
    pub method: CastMethod,
    /// Sub-samples per side of a refined footprint cell (0: no refinement); see
    /// [`footprint::REFINE_SPLIT`].
    pub refine_split: usize,
    /// Whether `cast` and `fire` integrate a footprint that lies wholly inside one
    /// triangle (most terrain shots) on its plane, in f64, instead of detecting the
    /// f32 hits of its sub-rays: the same model, without its rounding, and no lanes
    /// cast. `false` makes every echo bit-identical to `detect(footprint)`.
    #[serde(skip)]
    pub plane_shortcut: bool,
}

impl Default for BeamParams {
    fn default() -> Self {
        Self {
            ref_reflectivity: REF_BRIGHT,
            range_gate_m: RANGE_GATE_M,
            pointing_jitter_rad: POINTING_JITTER_RAD,
            detection: Detection::Probabilistic,
            false_alarm_rate: FALSE_ALARM_RATE,
            pd_at_max_range: PD_AT_MAX_RANGE,
            range_sigma_floor_m: RANGE_SIGMA_FLOOR_M,
            method: CastMethod::Candidates,
            refine_split: footprint::REFINE_SPLIT,
            plane_shortcut: true,
        }
    }
}

/// What the beam physically met in one shot (kept even when nothing was detected).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ShotTruth {
    /// True range of the surface the detector times, metres: the leading edge of the
    /// echo's pulse, walk-corrected (probabilistic detection), or the power-weighted
    /// mean range of the echo (threshold detection).
    pub range_m: f64,
    /// Power-weighted mean hit point of that surface within the echo, world NED.
    pub hit_point: Vec3,
    /// Obstacle index of that surface (threshold detection: the one with most power).
    pub obstacle: usize,
    /// Its name (shared with the world's name table: cloning it allocates nothing).
    #[serde(serialize_with = "serialize_name")]
    pub obstacle_name: Arc<str>,
    /// Fraction of the footprint's weight on that obstacle within the echo, 0–1.
    pub coverage: f64,
    /// Echo energy relative to the reference echo (ρ_ref filling the footprint at R_max).
    pub return_power: f64,
    /// Peak amplitude signal-to-noise ratio of the echo's (stretched) pulse.
    pub snr: f64,
    /// Probability that the receiver detects this echo, 0–1.
    pub p_detect: f64,
    /// Whether this echo was detected.
    pub detected: bool,
}

fn serialize_name<S: serde::Serializer>(name: &Arc<str>, s: S) -> Result<S::Ok, S::Error> {
    s.serialize_str(name)
}

/// One echo (range group) of a footprint, as the detector sees it: no names, no heap.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct EchoGroup {
    /// Range the detector times, metres (see [`ShotTruth::range_m`]).
    pub range_m: f64,
    /// Power-weighted mean hit point of the timed surface, world NED.
    pub hit_point: Vec3,
    /// Obstacle index of the timed surface.
    pub obstacle: usize,
    /// Footprint weight on that obstacle within the echo.
    pub coverage: f64,
    /// Echo energy relative to the reference echo.
    pub return_power: f64,
    /// RMS range spread of the echo's hits (what stretches its pulse), metres.
    pub spread_m: f64,
    /// Peak SNR of the echo's pulse.
    pub snr: f64,
    /// P(detect) of the echo.
    pub p_detect: f64,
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
    /// Without a random draw (`Beam::cast`): the first echo more likely seen than
    /// not (P_d ≥ ½, or over threshold), else the nearest one, or none if nothing was hit.
    pub truth: Option<ShotTruth>,
    /// Sub-rays that hit anything within the maximum range.
    pub sub_ray_hits: usize,
    /// Sub-rays cast.
    pub sub_rays: usize,
    /// Every echo of the footprint, nearest first (at most [`MAX_ECHOES`]).
    #[serde(skip)]
    pub groups: EchoGroups,
}

/// The echoes of one footprint in a fixed array (no allocation per shot).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct EchoGroups {
    items: [EchoGroup; MAX_ECHOES],
    len: usize,
}

impl EchoGroups {
    /// The echoes, nearest first.
    pub fn as_slice(&self) -> &[EchoGroup] {
        &self.items[..self.len]
    }

    /// Appends an echo; false (and nothing stored) when full.
    pub(super) fn push(&mut self, g: EchoGroup) -> bool {
        match self.items.get_mut(self.len) {
            Some(slot) => {
                *slot = g;
                self.len += 1;
                true
            }
            None => false,
        }
    }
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
    /// What the beam met: the detected echo, else the nearest one touched.
    pub truth: Option<ShotTruth>,
    /// The reported range is noise crossing the threshold, not an echo (the truth,
    /// if any, is then an undetected echo or one beyond the phantom).
    pub false_alarm: bool,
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
    /// The layout's samples packed for the bundle: place on the disc and
    /// 1/|dir + tangential·tan(θ/2)| per sub-ray (the tangential offset is ⟂ dir, of length ρ).
    samples: footprint::SampleQuads,
    /// How the footprint's cells are refined near silhouettes.
    refinement: footprint::Refinement,
    /// The layout's samples in f64, for footprints integrated on a plane.
    plane_samples: detect::PlaneSamples,
    rng: ChaCha8Rng,
    /// Echo power (w·ρ·cos/R²) of the reference echo (the threshold of `Detection::Threshold`).
    threshold: f64,
    /// Threshold, reference SNR and range-noise law of the receiver.
    receiver: Receiver,
    /// tan(θ/2) of the sensor's divergence θ (fixed: not worked out again a shot).
    half_tan: f64,
    /// The beam's unit direction in the body frame, eq. (5) (fixed: no trigonometry a shot).
    mount_body: Vec3,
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
        check(
            "sensor.rate_hz",
            sensor.rate_hz,
            sensor.rate_hz > 0.0,
            "must be positive",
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
        check(
            "false_alarm_rate",
            params.false_alarm_rate,
            (0.0..1.0).contains(&params.false_alarm_rate),
            "must be in [0, 1)",
        )?;
        check(
            "pd_at_max_range",
            params.pd_at_max_range,
            params.pd_at_max_range > 0.0 && params.pd_at_max_range < 1.0,
            "must be in (0, 1)",
        )?;
        check(
            "range_sigma_floor_m",
            params.range_sigma_floor_m,
            params.range_sigma_floor_m >= 0.0,
            "must be non-negative",
        )?;
        let threshold = params.ref_reflectivity / (sensor.max_range_m * sensor.max_range_m);
        // Independent range cells in the listening window: (2·R_max/c) / τ, with the
        // pulse width τ = 2·gate/c (the gate is c·τ/2), i.e. R_max / gate.
        let cells = sensor.max_range_m / params.range_gate_m.max(1e-3);
        // ±accuracy is 3σ of the weakest rated echo: the reference echo at R_max.
        let receiver = Receiver::calibrate(
            FALSE_ALARM_RATE,
            cells,
            params.pd_at_max_range,
            sensor.accuracy_m / 3.0,
            params.range_sigma_floor_m,
        );
        let layout = sub_ray_layout(sensor.sub_rays);
        let half_tan = (0.5 * sensor.divergence_rad).tan();
        let samples = footprint::SampleQuads::new(&layout, half_tan);
        check(
            "refine_split",
            params.refine_split as f64,
            params.refine_split <= footprint::MAX_REFINE_SPLIT,
            "must be at most 32",
        )?;
        let refinement = footprint::Refinement::new(&layout, half_tan, params.refine_split);
        let plane_samples = detect::PlaneSamples::new(&layout, half_tan);
        Ok(Beam {
            sensor: sensor.clone(),
            params,
            layout,
            samples,
            refinement,
            plane_samples,
            rng: ChaCha8Rng::seed_from_u64(seed),
            threshold,
            receiver,
            half_tan,
            mount_body: mount_direction_body(sensor.mount_alpha_rad, sensor.mount_beta_rad),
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

    /// The receiver's calibration (threshold, reference SNR, range-noise law).
    pub fn receiver(&self) -> &Receiver {
        &self.receiver
    }

    /// The sub-ray layout (weights sum to 1).
    pub fn layout(&self) -> &[SubRay] {
        &self.layout
    }

    /// Fires one shot from a vehicle pose: pointing jitter, cast, detection, false
    /// alarm, range noise. Each shot draws exactly five uniforms from the stream, hit
    /// or not: two for the jitter (Box–Muller), one for the detection of the echoes,
    /// one for the false alarm, one for the range noise.
    pub fn fire(&mut self, world: &World, position: &Vec3, attitude: &UnitQuaternion<f64>) -> Shot {
        let (origin, direction) = beam_ray_from_mount(
            position,
            attitude,
            &self.sensor.lever_arm_m,
            &self.mount_body,
        );
        let u: [f64; 5] = std::array::from_fn(|_| self.rng.random::<f64>());
        // Box–Muller: two normals from two uniforms, a fixed cost in draws.
        let radius = (-2.0 * (1.0 - u[0]).ln()).sqrt();
        let (sin, cos) = (std::f64::consts::TAU * u[1]).sin_cos();
        let (jx, jy) = (radius * cos, radius * sin);
        let (e1, e2) = geometry::perpendicular_basis(&direction);
        let sigma = self.params.pointing_jitter_rad;
        let aimed = (direction + (e1 * jx + e2 * jy) * sigma).normalize();
        // This thread's footprint buffer: a shot allocates nothing until its truth.
        let mut groups = EchoGroups::default();
        let (sub_ray_hits, sub_rays) = footprint::with_footprint(|footprint| {
            self.echoes_into(world, &origin, &aimed, footprint, &mut groups)
        });
        let echoes = groups.as_slice();
        let detected = self.draw_detection(echoes, u[2]);
        let max_r = self.sensor.max_range_m;
        // Noise alone crosses the threshold at a uniform time of the window with
        // probability P_fa; the receiver reports it if it comes before the echo.
        let pfa = self.params.false_alarm_rate;
        let phantom = (u[3] < pfa)
            .then(|| max_r * u[3] / pfa)
            .filter(|&r| detected.is_none_or(|k| r < echoes[k].range_m));
        let acc = self.sensor.accuracy_m;
        // Truncated half a print quantum inside ±accuracy: the printed error stays
        // strictly inside the band after rounding to centimetres.
        let band = (acc - 0.005).max(0.0);
        let noise = |snr: f64| match self.sensor.noise {
            RangeNoise::None => 0.0,
            RangeNoise::Gaussian { sigma_m } => receiver::truncated_normal(sigma_m, band, u[4]),
            RangeNoise::Uniform => (2.0 * u[4] - 1.0) * band,
            RangeNoise::Signal => {
                receiver::truncated_normal(self.receiver.range_sigma_m(snr), band, u[4])
            }
        };
        let reported_range_m = match (phantom, detected) {
            (Some(r), _) => Some(quantise_cm(r.clamp(0.0, max_r))),
            (None, Some(k)) => {
                let g = &echoes[k];
                Some(quantise_cm((g.range_m + noise(g.snr)).clamp(0.0, max_r)))
            }
            (None, None) => None,
        };
        let shown = detected.or((!echoes.is_empty()).then_some(0));
        // A phantom before the echo is what the first-return receiver reports: the
        // echo behind it was not (so a false alarm never carries a detected truth).
        let reported = detected.filter(|_| phantom.is_none());
        let truth = shown.map(|k| self.truth_of(world, &echoes[k], reported == Some(k)));
        Shot {
            origin,
            direction,
            reported_range_m,
            truth,
            false_alarm: phantom.is_some(),
            sub_ray_hits,
            sub_rays,
        }
    }

    /// Which echo (nearest first) the receiver detects, from one uniform `u`:
    /// each echo is detected independently with its P_d, and the rescaled remainder
    /// of `u` decides the next one (exact for independent echoes, one draw in all).
    fn draw_detection(&self, echoes: &[EchoGroup], mut u: f64) -> Option<usize> {
        for (k, g) in echoes.iter().enumerate() {
            let p = g.p_detect;
            if u < p {
                return Some(k);
            }
            if p >= 1.0 {
                return None;
            }
            u = ((u - p) / (1.0 - p)).clamp(0.0, 1.0);
        }
        None
    }

    /// Range at which a target of reflectivity `rho` filling the footprint at normal
    /// incidence is detected with P_d = `pd_at_max_range` (0.9): R_max·√(ρ/ρ_ref),
    /// never beyond R_max (the P_d ½ range is √(SNR_ref/T) ≈ 1.12 times farther).
    pub fn max_range_for(&self, rho: f64) -> f64 {
        (self.sensor.max_range_m * (rho.max(0.0) / self.params.ref_reflectivity).sqrt())
            .min(self.sensor.max_range_m)
    }
}

/// Rounds to centimetres, as the device prints two decimals.
pub fn quantise_cm(r: f64) -> f64 {
    (r * 100.0).round() / 100.0
}
