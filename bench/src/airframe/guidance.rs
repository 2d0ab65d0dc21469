//! Lateral guidance geometry: angle wrapping, direct-to courses, the
//! line-following (vector-field) law that removes cross-track error on a leg,
//! and the loiter-circle vector field (Hold, Return, reposition).

use std::f64::consts::{FRAC_PI_2, PI, TAU};

use crate::scene::Vec3;

/// Wrap an angle to (−π, π].
pub fn wrap_pi(a: f64) -> f64 {
    if !a.is_finite() {
        return 0.0;
    }
    let mut w = a.rem_euclid(TAU); // [0, 2π)
    if w > PI {
        w -= TAU;
    }
    w
}

/// Ground course (rad from north) of the horizontal line from `from` to `to`;
/// `None` if the two points coincide horizontally (closer than 1 mm).
pub fn course_to(from: &Vec3, to: &Vec3) -> Option<f64> {
    let dx = to.x - from.x;
    let dy = to.y - from.y;
    if dx.hypot(dy) < 1e-3 || !dx.is_finite() || !dy.is_finite() {
        None
    } else {
        Some(dy.atan2(dx))
    }
}

/// Horizontal distance between two points, metres.
pub fn horizontal_distance(a: &Vec3, b: &Vec3) -> f64 {
    (a.x - b.x).hypot(a.y - b.y)
}

/// Where a point lies relative to a horizontal leg from `a` to `b`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LegGeometry {
    /// Course of the leg, radians from north.
    pub course_rad: f64,
    /// Signed cross-track distance, metres (positive = right of the track, looking along it).
    pub cross_track_m: f64,
    /// Along-track distance from `a`, metres.
    pub along_track_m: f64,
    /// Horizontal length of the leg, metres.
    pub length_m: f64,
}

/// Leg geometry of `p` relative to the leg `a` → `b`; `None` for a leg shorter than 1 mm.
pub fn leg_geometry(a: &Vec3, b: &Vec3, p: &Vec3) -> Option<LegGeometry> {
    let course = course_to(a, b)?;
    let (s, c) = course.sin_cos();
    let (rx, ry) = (p.x - a.x, p.y - a.y);
    Some(LegGeometry {
        course_rad: course,
        // Right-hand normal of (c, s) in NED's x-north/y-east plane is (−s, c).
        cross_track_m: -s * rx + c * ry,
        along_track_m: c * rx + s * ry,
        length_m: horizontal_distance(a, b),
    })
}

/// Desired ground course of the vector-field line-following law:
/// χ_d = χ_leg − χ_∞ · (2/π) · atan(e / L). Far from the line the aircraft
/// approaches it at `approach_rad` (χ_∞); near it the command is linear in the
/// cross-track error `e` with the length scale `l_m`, which sets the damping.
pub fn line_following_course(leg: &LegGeometry, approach_rad: f64, l_m: f64) -> f64 {
    let l = if l_m > 1e-6 { l_m } else { 1e-6 };
    let chi_inf = approach_rad.abs().min(FRAC_PI_2);
    wrap_pi(leg.course_rad - chi_inf * (2.0 / PI) * (leg.cross_track_m / l).atan())
}

/// Gain of the loiter-circle field: how steeply the course turns toward the
/// circle per radius of radial error (2: 45° of correction at half a radius out,
/// well damped with the heading law's first-order response).
pub const ORBIT_GAIN: f64 = 2.0;

/// Desired ground course of the loiter-circle vector field around `center` at
/// `radius_m` (positive = clockwise seen from above, as PX4's NAV_LOITER_RAD and
/// ArduPilot's WP_LOITER_RAD), and that course's rate of change for a vehicle
/// on the field at `ground_speed_mps` — the feed-forward turn rate, V/R on the circle.
///
/// χ_d = φ + λ(π/2 + atan(K(d − R)/R)), φ the bearing from the centre, d the
/// distance, λ = ±1 the direction. Far out it points at the centre, on the
/// circle along the tangent, inside outward. Along the field
/// χ̇ = λV cos a (1/d − (K/R) cos a sin a), a = atan(K(d − R)/R).
/// `None` at the centre itself (no bearing) or for a radius below 1 m.
pub fn orbit_course(
    center: &Vec3,
    radius_m: f64,
    p: &Vec3,
    ground_speed_mps: f64,
) -> Option<(f64, f64)> {
    let r = radius_m.abs();
    if !(r.is_finite() && r >= 1.0) {
        return None;
    }
    let (dx, dy) = (p.x - center.x, p.y - center.y);
    let d = dx.hypot(dy);
    if !(d.is_finite() && d >= 1e-3) {
        return None;
    }
    let lambda = if radius_m < 0.0 { -1.0 } else { 1.0 };
    let phi = dy.atan2(dx);
    let a = (ORBIT_GAIN * (d - r) / r).atan();
    let course = wrap_pi(phi + lambda * (FRAC_PI_2 + a));
    let v = if ground_speed_mps.is_finite() {
        ground_speed_mps.max(0.0)
    } else {
        0.0
    };
    let rate = lambda * v * a.cos() * (1.0 / d - ORBIT_GAIN / r * a.cos() * a.sin());
    Some((course, rate))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wrap_is_half_open() {
        assert!((wrap_pi(PI) - PI).abs() < 1e-15);
        assert!((wrap_pi(-PI) - PI).abs() < 1e-15);
        assert!((wrap_pi(3.0 * PI / 2.0) + PI / 2.0).abs() < 1e-12);
        assert_eq!(wrap_pi(f64::NAN), 0.0);
    }

    #[test]
    fn cross_track_sign_is_right_of_track() {
        // Leg due north; a point to the east is right of the track.
        let g = leg_geometry(
            &Vec3::zeros(),
            &Vec3::new(100.0, 0.0, 0.0),
            &Vec3::new(30.0, 5.0, 0.0),
        );
        let g = g.expect("leg is long enough");
        assert!((g.cross_track_m - 5.0).abs() < 1e-12);
        assert!((g.along_track_m - 30.0).abs() < 1e-12);
        // Right of track: steer left (course below the leg's).
        assert!(line_following_course(&g, 1.0, 50.0) < 0.0);
        assert!(leg_geometry(&Vec3::zeros(), &Vec3::zeros(), &Vec3::x()).is_none());
    }

    #[test]
    fn orbit_field_is_tangent_on_the_circle_and_inbound_far_out() {
        let c = Vec3::zeros();
        // North of the centre on a clockwise circle: fly east at V/R.
        let (course, rate) = orbit_course(&c, 100.0, &Vec3::new(100.0, 0.0, 0.0), 20.0).unwrap();
        assert!((course - FRAC_PI_2).abs() < 1e-12);
        assert!((rate - 0.2).abs() < 1e-12);
        // Counter-clockwise: fly west, turning left.
        let (course, rate) = orbit_course(&c, -100.0, &Vec3::new(100.0, 0.0, 0.0), 20.0).unwrap();
        assert!((course + FRAC_PI_2).abs() < 1e-12 && rate < 0.0);
        // Far north: nearly straight south, toward the centre.
        let (course, _) = orbit_course(&c, 100.0, &Vec3::new(1e5, 0.0, 0.0), 20.0).unwrap();
        assert!((course.abs() - PI).abs() < 0.02);
        assert!(orbit_course(&c, 100.0, &c, 20.0).is_none());
        assert!(orbit_course(&c, f64::NAN, &Vec3::x(), 20.0).is_none());
    }
}
