//! The primitives (not triangle meshes) a beam's cone may touch, and the
//! segment geometry the footprint refinement tests them with: which cells of the
//! footprint a wire or mast can cross, even where it slips between the samples.

use glam::Vec3A;
use parry3d::math::Vector;
use parry3d::partitioning::BvhNode;

use super::{Bundle, FatRay};
use crate::world::World;

/// What the refinement needs to know of a primitive near the beam.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum NearShape {
    /// A capsule (scene wires) or cylinder (masts): the points within `radius` of
    /// the segment `a`–`b` (world frame), with flat ends for a cylinder.
    Segment {
        /// One end of the axis.
        a: Vector,
        /// The other end.
        b: Vector,
        /// Radius, metres.
        radius: f32,
        /// Cylinder (flat ends) rather than capsule (round ends).
        flat_ends: bool,
    },
    /// Any other primitive (box, ball, …): only its silhouette against the
    /// footprint's samples tells where it is.
    Solid,
}

/// A primitive whose broad-phase box the beam's cone enters within range.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NearPrimitive {
    /// Obstacle index.
    pub obstacle: usize,
    /// Its shape, as far as the refinement cares.
    pub shape: NearShape,
}

/// Writes into `out` every primitive whose broad-phase box, grown by the bundle's
/// reach, the beam axis enters before `max_toi`: a superset of what any sub-ray
/// of the bundle can meet (the same bound as the candidate cast's).
pub fn primitives_near(world: &World, bundle: &Bundle, max_toi: f32, out: &mut Vec<NearPrimitive>) {
    out.clear();
    // Meshes and terrain alone: nothing to walk the broad phase for.
    if !world.has_primitives() || !super::super::ray::ray_within_bounds(&bundle.central, max_toi) {
        return;
    }
    let qp = world.query_pipeline();
    let fat = FatRay::new(&bundle.central, bundle.reach);
    for leaf in qp.bvh.leaves(|node: &BvhNode| fat.entry(node) <= max_toi) {
        let Some((obstacle, co)) = world.leaf(leaf) else {
            continue;
        };
        let shape = co.shape();
        if shape.as_trimesh().is_some() {
            continue;
        }
        let pose = co.position();
        let near = if let Some(c) = shape.as_capsule() {
            NearShape::Segment {
                a: pose.transform_point(c.segment.a),
                b: pose.transform_point(c.segment.b),
                radius: c.radius,
                flat_ends: false,
            }
        } else if let Some(c) = shape.as_cylinder() {
            // Parry's cylinder axis is its local y.
            let h = Vector::new(0.0, c.half_height, 0.0);
            NearShape::Segment {
                a: pose.transform_point(-h),
                b: pose.transform_point(h),
                radius: c.radius,
                flat_ends: true,
            }
        } else {
            NearShape::Solid
        };
        out.push(NearPrimitive {
            obstacle,
            shape: near,
        });
    }
}

/// Closest approach of segments p1–q1 and p2–q2: (distance, s, t) with the closest
/// points at p1 + s·(q1 − p1) and p2 + t·(q2 − p2), s, t ∈ [0, 1]. Degenerate
/// segments (points) are handled; NaN input gives a NaN distance.
///
/// The standard clamped solution (Ericson, *Real-Time Collision Detection*, §5.1.9).
pub fn segment_distance(p1: Vec3A, q1: Vec3A, p2: Vec3A, q2: Vec3A) -> (f32, f32, f32) {
    let (d1, d2, r) = (q1 - p1, q2 - p2, p1 - p2);
    let (a, e, f) = (d1.dot(d1), d2.dot(d2), d2.dot(r));
    let eps = f32::EPSILON;
    let (s, t) = if a <= eps && e <= eps {
        (0.0, 0.0)
    } else if a <= eps {
        (0.0, (f / e).clamp(0.0, 1.0))
    } else {
        let c = d1.dot(r);
        if e <= eps {
            ((-c / a).clamp(0.0, 1.0), 0.0)
        } else {
            let b = d1.dot(d2);
            let denom = a * e - b * b;
            let mut s = if denom > eps * a * e {
                ((b * f - c * e) / denom).clamp(0.0, 1.0)
            } else {
                0.0
            };
            let mut t = (b * s + f) / e;
            if t < 0.0 {
                t = 0.0;
                s = (-c / a).clamp(0.0, 1.0);
            } else if t > 1.0 {
                t = 1.0;
                s = ((b - c) / a).clamp(0.0, 1.0);
            }
            (s, t)
        }
    };
    let gap = (p1 + d1 * s) - (p2 + d2 * t);
    (gap.length(), s, t)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crossing_parallel_and_point_segments() {
        let v = Vec3A::new;
        // Crossing at right angles 2 apart.
        let (d, s, t) = segment_distance(
            v(-1.0, 0.0, 0.0),
            v(1.0, 0.0, 0.0),
            v(0.0, -1.0, 2.0),
            v(0.0, 1.0, 2.0),
        );
        assert!((d - 2.0).abs() < 1e-6 && (s - 0.5).abs() < 1e-6 && (t - 0.5).abs() < 1e-6);
        // Closest at an end: clamped.
        let (d, s, _) = segment_distance(
            v(0.0, 0.0, 0.0),
            v(1.0, 0.0, 0.0),
            v(3.0, -1.0, 0.0),
            v(3.0, 1.0, 0.0),
        );
        assert!((d - 2.0).abs() < 1e-6 && s == 1.0);
        // Parallel, offset 1.
        let (d, _, _) = segment_distance(
            v(0.0, 0.0, 0.0),
            v(4.0, 0.0, 0.0),
            v(1.0, 1.0, 0.0),
            v(2.0, 1.0, 0.0),
        );
        assert!((d - 1.0).abs() < 1e-6);
        // A point against a segment, and NaN.
        let (d, _, _) = segment_distance(
            v(0.0, 3.0, 0.0),
            v(0.0, 3.0, 0.0),
            v(-1.0, 0.0, 0.0),
            v(1.0, 0.0, 0.0),
        );
        assert!((d - 3.0).abs() < 1e-6);
        let (d, _, _) = segment_distance(
            v(f32::NAN, 0.0, 0.0),
            v(1.0, 0.0, 0.0),
            v(0.0, 0.0, 0.0),
            v(0.0, 1.0, 0.0),
        );
        assert!(d.is_nan());
    }
}
