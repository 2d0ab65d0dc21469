//! The vehicle's hull as the queries see it: the parry shape of the scene's
//! [`Hull`] and the radius its points turn on (for displacement bounds).

use parry3d::shape::SharedShape;

use crate::scene::Hull;

/// The hull as a parry shape in body axes (FRD, centred on the reference point).
/// Degenerate sizes (the scene loader rejects them) become a 1 cm ball, never a panic.
pub fn hull_shape(hull: &Hull) -> SharedShape {
    let pos = |v: f64| {
        if v.is_finite() && v > 0.0 {
            v as f32
        } else {
            0.01
        }
    };
    match *hull {
        Hull::Sphere { radius_m } => SharedShape::ball(pos(radius_m)),
        Hull::Capsule {
            radius_m,
            half_length_m,
        } => SharedShape::capsule_y(
            if half_length_m.is_finite() {
                half_length_m.max(0.0) as f32
            } else {
                0.0
            },
            pos(radius_m),
        ),
        Hull::Box { half_extents_m } => SharedShape::cuboid(
            pos(half_extents_m.x),
            pos(half_extents_m.y),
            pos(half_extents_m.z),
        ),
    }
}

/// Radius of the sphere about the reference point that a rotation of the hull
/// moves its points on (0 for a sphere: rotating it moves nothing).
pub fn rotation_radius(hull: &Hull) -> f64 {
    let fin = |v: f64| if v.is_finite() { v.abs() } else { 0.0 };
    match *hull {
        Hull::Sphere { .. } => 0.0,
        Hull::Capsule {
            radius_m,
            half_length_m,
        } => fin(radius_m) + fin(half_length_m),
        Hull::Box { half_extents_m: h } => {
            (fin(h.x).powi(2) + fin(h.y).powi(2) + fin(h.z).powi(2)).sqrt()
        }
    }
}
