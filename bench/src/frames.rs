//! Frames and the one place where math types are converted.
//!
//! **World frame: NED.** x north, y east, z down, metres, origin at the scene's
//! geodetic origin ([`crate::scene::GeoOrigin`]). The paper's eq. (1) uses the
//! same axes (its z_g increases downward: ż = −V sin γ). Positions above the
//! origin therefore have negative z. MAVLink's LOCAL_POSITION_NED is this frame.
//!
//! **Body frame: FRD.** x forward, y right, z down. Heading χ is measured from
//! north, clockwise positive; climb angle γ positive nose-up.
//!
//! The bench's kinematics and scene model use nalgebra `f64`; rapier and parry
//! (0.36/0.31) use glam `f32`. Convert only through the functions here.

use nalgebra::{UnitQuaternion, Vector3};

use crate::scene::GeoOrigin;

/// nalgebra f64 world vector → glam f32 (parry's `Vector`).
#[inline]
pub fn to_glam(v: &Vector3<f64>) -> glam::Vec3 {
    glam::Vec3::new(v.x as f32, v.y as f32, v.z as f32)
}

/// glam f32 → nalgebra f64 world vector.
#[inline]
pub fn from_glam(v: glam::Vec3) -> Vector3<f64> {
    Vector3::new(v.x as f64, v.y as f64, v.z as f64)
}

/// nalgebra rotation → glam f32 quaternion.
#[inline]
pub fn quat_to_glam(q: &UnitQuaternion<f64>) -> glam::Quat {
    let c = q.as_ref().coords; // (i, j, k, w)
    glam::Quat::from_xyzw(c.x as f32, c.y as f32, c.z as f32, c.w as f32).normalize()
}

/// nalgebra translation + rotation → parry/rapier pose (glam f32).
#[inline]
pub fn pose_to_glam(
    translation: &Vector3<f64>,
    rotation: &UnitQuaternion<f64>,
) -> parry3d::math::Pose {
    parry3d::math::Pose::from_parts(to_glam(translation), quat_to_glam(rotation))
}

/// parry/rapier pose (glam f32) → nalgebra translation and rotation.
pub fn pose_from_glam(pose: &parry3d::math::Pose) -> (Vector3<f64>, UnitQuaternion<f64>) {
    let q = pose.rotation;
    let rot = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
        q.w as f64, q.x as f64, q.y as f64, q.z as f64,
    ));
    (from_glam(pose.translation), rot)
}

/// Rotation body (FRD) → world (NED) for heading χ (yaw), climb angle γ (pitch)
/// and bank φ (roll), the aerospace Z-Y-X sequence.
pub fn body_to_world(heading_rad: f64, climb_rad: f64, bank_rad: f64) -> UnitQuaternion<f64> {
    UnitQuaternion::from_euler_angles(bank_rad, climb_rad, heading_rad)
}

/// Unit vector in the world frame for course χ and flight-path angle γ (eq. 1 normalised).
pub fn direction(heading_rad: f64, climb_rad: f64) -> Vector3<f64> {
    Vector3::new(
        climb_rad.cos() * heading_rad.cos(),
        climb_rad.cos() * heading_rad.sin(),
        -climb_rad.sin(),
    )
}

/// WGS-84 semi-major axis, metres.
const WGS84_A: f64 = 6_378_137.0;
/// WGS-84 first eccentricity squared.
const WGS84_E2: f64 = 6.694_379_990_14e-3;

/// Geodetic position: latitude and longitude in radians, altitude above MSL in metres.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Geodetic {
    /// Latitude, radians.
    pub lat_rad: f64,
    /// Longitude, radians.
    pub lon_rad: f64,
    /// Altitude above mean sea level, metres.
    pub alt_m: f64,
}

/// NED offset from the origin → geodetic, using the local radii of curvature at
/// the origin (tangent-plane approximation; error < 1 cm within 5 km, which is
/// far inside the flight areas of a scene).
pub fn ned_to_geodetic(origin: &GeoOrigin, ned: &Vector3<f64>) -> Geodetic {
    let (r_n, r_e) = radii(origin.lat_rad);
    Geodetic {
        lat_rad: origin.lat_rad + ned.x / r_n,
        lon_rad: origin.lon_rad + ned.y / (r_e * origin.lat_rad.cos()),
        alt_m: origin.alt_m - ned.z,
    }
}

/// Geodetic → NED offset from the origin (inverse of [`ned_to_geodetic`]).
pub fn geodetic_to_ned(origin: &GeoOrigin, geo: &Geodetic) -> Vector3<f64> {
    let (r_n, r_e) = radii(origin.lat_rad);
    Vector3::new(
        (geo.lat_rad - origin.lat_rad) * r_n,
        (geo.lon_rad - origin.lon_rad) * r_e * origin.lat_rad.cos(),
        origin.alt_m - geo.alt_m,
    )
}

/// Meridian (north) and prime-vertical (east) radii of curvature at a latitude.
fn radii(lat_rad: f64) -> (f64, f64) {
    let s = lat_rad.sin();
    let w = (1.0 - WGS84_E2 * s * s).sqrt();
    let r_e = WGS84_A / w;
    let r_n = WGS84_A * (1.0 - WGS84_E2) / (w * w * w);
    (r_n, r_e)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn geodetic_round_trip() {
        let o = GeoOrigin {
            lat_rad: 52.27_f64.to_radians(),
            lon_rad: 10.53_f64.to_radians(),
            alt_m: 80.0,
        };
        let p = Vector3::new(1234.5, -678.9, -55.0);
        let g = ned_to_geodetic(&o, &p);
        assert!((g.alt_m - 135.0).abs() < 1e-9);
        let back = geodetic_to_ned(&o, &g);
        assert!((back - p).norm() < 1e-6);
        // One degree of latitude is about 111 km.
        let one_deg = geodetic_to_ned(
            &o,
            &Geodetic {
                lat_rad: o.lat_rad + 1f64.to_radians(),
                ..g
            },
        );
        assert!((one_deg.x - 111_300.0).abs() < 500.0, "{}", one_deg.x);
    }

    #[test]
    fn body_x_points_along_heading() {
        let q = body_to_world(90f64.to_radians(), 0.0, 0.0);
        let v = q * Vector3::x();
        assert!((v - Vector3::y()).norm() < 1e-12, "east at χ = 90°: {v}");
        let climb = body_to_world(0.0, 10f64.to_radians(), 0.0) * Vector3::x();
        assert!((climb - direction(0.0, 10f64.to_radians())).norm() < 1e-12);
    }

    #[test]
    fn glam_round_trip() {
        let v = Vector3::new(1.5, -2.25, 3.0);
        assert_eq!(from_glam(to_glam(&v)), v);
    }
}
