//! Beam geometry: mount direction (eq. 5), footprint size, sub-ray layout.

use nalgebra::UnitQuaternion;
use serde::Serialize;

use crate::scene::{Sensor, Vec3};

/// Unit beam direction in body FRD for mount angles α (elevation, up positive)
/// and β (azimuth, right positive): the bracket of the paper's eq. (5) for D = 1.
pub fn mount_direction_body(alpha_rad: f64, beta_rad: f64) -> Vec3 {
    Vec3::new(
        alpha_rad.cos() * beta_rad.cos(),
        alpha_rad.cos() * beta_rad.sin(),
        -alpha_rad.sin(),
    )
}

/// The beam's origin (exit aperture) and unit direction in the world (NED).
///
/// origin = vehicle position + attitude · lever arm; direction = attitude ·
/// eq. (5) direction. `attitude` rotates body FRD into world NED (the paper's M_gk).
pub fn beam_ray(position: &Vec3, attitude: &UnitQuaternion<f64>, sensor: &Sensor) -> (Vec3, Vec3) {
    let origin = position + attitude * sensor.lever_arm_m;
    let dir = attitude * mount_direction_body(sensor.mount_alpha_rad, sensor.mount_beta_rad);
    (origin, dir.normalize())
}

/// World point at `range_m` along the beam: eq. (5) (eq. (6) when α = β = 0 and
/// the attitude has no bank), plus the lever arm.
pub fn range_to_world_point(
    position: &Vec3,
    attitude: &UnitQuaternion<f64>,
    sensor: &Sensor,
    range_m: f64,
) -> Vec3 {
    let (origin, dir) = beam_ray(position, attitude, sensor);
    origin + dir * range_m
}

/// Footprint diameter at range R: d(R) = √(a² + (R·θ)²), a = exit aperture, θ = full divergence.
///
/// The beam leaves the aperture at diameter a and its far field is the 0.5 mrad
/// cone of TAB. 1; the hyperbolic form joins both smoothly (a Gaussian beam's
/// waist law) and keeps the TAB. 1 numbers: with a = 5 mm, d(100 m) = 5.02 cm,
/// d(360 m) = 18.01 cm. θ here is 2·tan(θ/2) — identical to θ at 0.5 mrad.
pub fn footprint_diameter_m(sensor: &Sensor, range_m: f64) -> f64 {
    let spread = 2.0 * (sensor.divergence_rad * 0.5).tan() * range_m;
    (sensor.aperture_m * sensor.aperture_m + spread * spread).sqrt()
}

/// One sample of the footprint: its place on the unit disc and its share of the beam power.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SubRay {
    /// Radius on the unit footprint disc, 0–1 (1 = the 1/e² edge).
    pub rho: f64,
    /// Angle on the disc, radians.
    pub phi: f64,
    /// Share of the transmitted power; all weights of a layout sum to 1.
    pub weight: f64,
    /// ρ·cos φ (precomputed: a shot needs no trigonometry).
    pub u: f64,
    /// ρ·sin φ.
    pub v: f64,
}

/// Deterministic layout of `n` sub-rays (at least 1): a centre ray plus hexagonal
/// rings of 6k rays (1, 7, 19, 37, 61… fill whole rings; other counts leave the
/// outer ring partial), Gaussian weights w ∝ exp(−2ρ²)·(area the sample stands for).
///
/// Ring k of K sits at ρ = k/(K + ½) and stands for the annulus out to (k + ½)/(K + ½),
/// so the outer samples represent the disc up to its 1/e² edge.
pub fn sub_ray_layout(n: usize) -> Vec<SubRay> {
    let n = n.max(1);
    let mut rings = 0usize;
    while 1 + 3 * rings * (rings + 1) < n {
        rings += 1;
    }
    let scale = rings as f64 + 0.5;
    let mut out = Vec::with_capacity(n);
    // Centre: a disc of radius ½ (in ring units).
    out.push(SubRay {
        rho: 0.0,
        phi: 0.0,
        weight: std::f64::consts::PI * 0.25,
        u: 0.0,
        v: 0.0,
    });
    let mut left = n - 1;
    for k in 1..=rings {
        let count = (6 * k).min(left);
        if count == 0 {
            break;
        }
        left -= count;
        let rho = k as f64 / scale;
        // Annulus (k − ½ .. k + ½) has area 2πk (ring units).
        let area_each = 2.0 * std::f64::consts::PI * k as f64 / count as f64;
        let intensity = (-2.0 * rho * rho).exp();
        // Odd rings are rotated by half a step so rays do not line up radially.
        let offset = if k % 2 == 1 { 0.5 } else { 0.0 };
        for j in 0..count {
            let phi = std::f64::consts::TAU * (j as f64 + offset) / count as f64;
            out.push(SubRay {
                rho,
                phi,
                weight: intensity * area_each,
                u: rho * phi.cos(),
                v: rho * phi.sin(),
            });
        }
    }
    let total: f64 = out.iter().map(|s| s.weight).sum();
    for s in &mut out {
        s.weight /= total;
    }
    out
}

/// Two unit vectors completing `dir` (unit) to a right-handed orthonormal basis.
pub fn perpendicular_basis(dir: &Vec3) -> (Vec3, Vec3) {
    // Pick the world axis least aligned with the beam so the cross product is well conditioned.
    let a = dir.abs();
    let helper = if a.x <= a.y && a.x <= a.z {
        Vec3::x()
    } else if a.y <= a.z {
        Vec3::y()
    } else {
        Vec3::z()
    };
    let e1 = dir.cross(&helper).normalize();
    let e2 = dir.cross(&e1);
    (e1, e2)
}
