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
    let mount = mount_direction_body(sensor.mount_alpha_rad, sensor.mount_beta_rad);
    beam_ray_from_mount(position, attitude, &sensor.lever_arm_m, &mount)
}

/// [`beam_ray`] with the body-frame mount direction `mount` (eq. (5)) already worked
/// out, for a caller that fires many shots from one mount.
pub fn beam_ray_from_mount(
    position: &Vec3,
    attitude: &UnitQuaternion<f64>,
    lever_arm_m: &Vec3,
    mount: &Vec3,
) -> (Vec3, Vec3) {
    let origin = position + attitude * lever_arm_m;
    (origin, (attitude * mount).normalize())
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

/// Footprint diameter of the RS400 at [`RS400_FOOTPRINT_RANGE_M`], metres (TAB. 1: 5 × 5 cm at 100 m).
pub const RS400_FOOTPRINT_M: f64 = 0.05;
/// The range TAB. 1's footprint is given at, metres.
pub const RS400_FOOTPRINT_RANGE_M: f64 = 100.0;
/// Default beam diameter at the exit aperture, metres (ASSUMPTION: not published;
/// 5 mm is the collimated beam of a small 905 nm pulsed-diode module, and it keeps
/// the near field from collapsing to a point).
pub const RS400_APERTURE_M: f64 = 0.005;
/// Default full divergence, milliradians: the angle θ for which
/// d(100 m) = √(a² + (100 m·θ)²) = 5.00 cm with a = [`RS400_APERTURE_M`], i.e.
/// [`divergence_for_footprint`]`(0.05, 100, 0.005)` = 0.497 494 mrad
/// (`default_divergence_gives_tab1_footprint` checks the literal).
pub const RS400_DIVERGENCE_MRAD: f64 = 0.497_493_708_292_502_4;

/// Full divergence θ (radians) giving footprint diameter `diameter_m` at `range_m`
/// from an exit aperture `aperture_m`: the inverse of [`footprint_diameter_m`]
/// (2·atan(√(d² − a²)/(2R)); NaN when d < a or R ≤ 0).
pub fn divergence_for_footprint(diameter_m: f64, range_m: f64, aperture_m: f64) -> f64 {
    let spread = (diameter_m * diameter_m - aperture_m * aperture_m).sqrt();
    if range_m > 0.0 {
        2.0 * (spread / (2.0 * range_m)).atan()
    } else {
        f64::NAN
    }
}

/// Footprint diameter at range R: d(R) = √(a² + (R·θ)²), a = exit aperture, θ = full divergence.
///
/// The beam leaves the aperture at diameter a and its far field is the cone of
/// TAB. 1; the hyperbolic form joins both smoothly (a Gaussian beam's waist law).
/// The defaults ([`RS400_APERTURE_M`], [`RS400_DIVERGENCE_MRAD`]) give exactly
/// TAB. 1's 5.00 cm at 100 m, and 18.0 cm at 360 m. θ here is 2·tan(θ/2).
pub fn footprint_diameter_m(sensor: &Sensor, range_m: f64) -> f64 {
    let spread = 2.0 * (sensor.divergence_rad * 0.5).tan() * range_m;
    (sensor.aperture_m * sensor.aperture_m + spread * spread).sqrt()
}

/// One sample of the footprint: its place on the unit disc, the cell of the disc
/// it stands for, and that cell's share of the beam power.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SubRay {
    /// Radius on the unit footprint disc, 0–1 (1 = the 1/e² edge).
    pub rho: f64,
    /// Angle on the disc, radians.
    pub phi: f64,
    /// Share of the transmitted power: the Gaussian's integral over the cell;
    /// all weights of a layout sum to 1.
    pub weight: f64,
    /// ρ·cos φ (precomputed: a shot needs no trigonometry).
    pub u: f64,
    /// ρ·sin φ.
    pub v: f64,
    /// The cell: radii `rho_in..rho_out` and angles `phi_from..phi_to` of the unit disc.
    pub rho_in: f64,
    /// Outer radius of the cell.
    pub rho_out: f64,
    /// First angle of the cell, radians.
    pub phi_from: f64,
    /// Last angle of the cell, radians.
    pub phi_to: f64,
}

/// ∫∫ exp(−2ρ²) ρ dρ dφ over the polar cell: the Gaussian profile's power in it,
/// exactly (the 1/e² radius is ρ = 1).
fn gaussian_mass(rho_in: f64, rho_out: f64, phi_from: f64, phi_to: f64) -> f64 {
    0.25 * ((-2.0 * rho_in * rho_in).exp() - (-2.0 * rho_out * rho_out).exp()) * (phi_to - phi_from)
}

impl SubRay {
    /// The sample at the middle of a polar cell, weighted by the cell's Gaussian mass
    /// (not yet normalised).
    fn of_cell(rho_in: f64, rho_out: f64, phi_from: f64, phi_to: f64) -> SubRay {
        // The centre cell (a full disc) keeps its sample on the axis.
        let full = phi_to - phi_from >= std::f64::consts::TAU - 1e-12 && rho_in == 0.0;
        let rho = if full { 0.0 } else { 0.5 * (rho_in + rho_out) };
        let phi = if full { 0.0 } else { 0.5 * (phi_from + phi_to) };
        SubRay {
            rho,
            phi,
            weight: gaussian_mass(rho_in, rho_out, phi_from, phi_to),
            u: rho * phi.cos(),
            v: rho * phi.sin(),
            rho_in,
            rho_out,
            phi_from,
            phi_to,
        }
    }

    /// Splits the cell into about `split`² sub-cells (`split` radial bands, each
    /// cut into near-square pieces), their weights summing to this sample's weight.
    pub fn refine(&self, split: usize) -> Vec<SubRay> {
        let split = split.max(1);
        let dr = (self.rho_out - self.rho_in) / split as f64;
        let mut out = Vec::new();
        for i in 0..split {
            let (r0, r1) = (
                self.rho_in + dr * i as f64,
                self.rho_in + dr * (i + 1) as f64,
            );
            let arc = 0.5 * (r0 + r1) * (self.phi_to - self.phi_from);
            let pieces = ((arc / dr).round() as usize).clamp(1, 16 * split);
            let dphi = (self.phi_to - self.phi_from) / pieces as f64;
            for j in 0..pieces {
                let (p0, p1) = (
                    self.phi_from + dphi * j as f64,
                    self.phi_from + dphi * (j + 1) as f64,
                );
                out.push(SubRay::of_cell(r0, r1, p0, p1));
            }
        }
        let mass: f64 = out.iter().map(|s| s.weight).sum();
        let scale = if mass > 0.0 { self.weight / mass } else { 0.0 };
        for s in &mut out {
            s.weight *= scale;
        }
        out
    }
}

/// Deterministic layout of `n` sub-rays (at least 1): a centre ray plus hexagonal
/// rings of 6k rays (1, 7, 19, 37, 61… fill whole rings; other counts leave the
/// outer ring partial). Each sample stands for a polar cell of the unit disc
/// (ring k of K spans ρ = (k − ½)/(K + ½) … (k + ½)/(K + ½), cut into equal sectors
/// around its samples) and weighs the Gaussian profile's exact mass in that cell
/// (ASSUMPTION: Gaussian, TAB. 1 footprint = 1/e² diameter, truncated there).
pub fn sub_ray_layout(n: usize) -> Vec<SubRay> {
    use std::f64::consts::TAU;
    let n = n.max(1);
    let mut rings = 0usize;
    while 1 + 3 * rings * (rings + 1) < n {
        rings += 1;
    }
    let scale = rings as f64 + 0.5;
    let mut out = Vec::with_capacity(n);
    out.push(SubRay::of_cell(0.0, 0.5 / scale, 0.0, TAU));
    let mut left = n - 1;
    for k in 1..=rings {
        let count = (6 * k).min(left);
        if count == 0 {
            break;
        }
        left -= count;
        let (r0, r1) = ((k as f64 - 0.5) / scale, (k as f64 + 0.5) / scale);
        // Odd rings are rotated by half a step so rays do not line up radially.
        let offset = if k % 2 == 1 { 0.5 } else { 0.0 };
        let step = TAU / count as f64;
        for j in 0..count {
            let phi = step * (j as f64 + offset);
            // The sample sits in the middle of its cell: radius k/(K + ½), angle φ.
            out.push(SubRay::of_cell(r0, r1, phi - 0.5 * step, phi + 0.5 * step));
        }
    }
    // The cells tile the unit disc (a partial outer ring has fewer, wider
    // sectors), so the masses sum to the truncated Gaussian's: normalise to 1.
    let total: f64 = out.iter().map(|s| s.weight).sum();
    for s in &mut out {
        s.weight /= total;
    }
    out
}

/// A shot's frame, from which every sub-ray of a layout sample (u, v) follows:
/// origin o + r_a·u + r_b·v and direction along d + t_a·u + t_b·v (scaled to unit
/// length), world, f64. The bundles of a shot (coarse, refined cells, rim probes)
/// and the plane integral all read this one frame.
#[derive(Debug, Clone, Copy)]
pub(crate) struct BeamFrame {
    /// The beam's origin.
    pub o: Vec3,
    /// The aperture's offsets: half the aperture along the two perpendiculars.
    pub ra: Vec3,
    pub rb: Vec3,
    /// The beam axis, unit.
    pub d: Vec3,
    /// The tangential tilts: tan(θ/2) along the perpendiculars, turned a quarter
    /// (a radial origin offset goes with a tangential direction offset).
    pub ta: Vec3,
    pub tb: Vec3,
}

impl BeamFrame {
    /// The frame of a beam from `origin` along `dir` (normalised here) with
    /// aperture half-width `half_aperture_m` and half-angle tangent `half_tan`.
    pub(crate) fn new(origin: &Vec3, dir: &Vec3, half_aperture_m: f64, half_tan: f64) -> Self {
        let d = dir.normalize();
        let (e1, e2) = perpendicular_basis(&d);
        BeamFrame {
            o: *origin,
            ra: e1 * half_aperture_m,
            rb: e2 * half_aperture_m,
            d,
            ta: e2 * half_tan,
            tb: -e1 * half_tan,
        }
    }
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
