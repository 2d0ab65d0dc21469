//! The one-triangle outcome of a candidate cast: when the first triangle that can
//! meet the bundle has every sub-ray line crossing its interior, its sub-ray lanes
//! are not computed at once. The traversal goes on against a conservative bound on
//! the times at which the bundle meets the triangle's plane; if nothing else can
//! reach a sub-ray first, the cast ends with a [`PlaneHit`] (the whole footprint lies
//! on that triangle, and the beam model integrates it on the plane), else the
//! lanes are computed after all, in the order they would have been.
//!
//! Exactness rests on two bounds: [`plane_span`] holds every sub-ray's f32 time of
//! impact on the triangle (so pruning against its far end drops nothing that could
//! come first), and the Plücker pre-test's `Crossing::All` (every line crosses the
//! interior, so parry's barycentric test passes in every lane).

use parry3d::math::{Pose, Vector};
use parry3d::query::Ray;

use super::triangle::TriangleEdges;
use crate::frames::{from_glam, pose_from_glam};
use crate::scene::Vec3;

/// How far off grazing the bundle must meet a plane for the shortcut: the axis's
/// |cos i| at least this many times the bound on the sub-rays' tilt, so that their
/// times on the plane stay within a few per cent of each other's (ASSUMPTION, a
/// margin, not physics: at the RS400's spread it is 89.7° of incidence).
const MIN_COS_PER_TILT: f64 = 20.0;

/// Relative f32 rounding allowed for parry's time of impact, per metre of the
/// largest coordinate in play over |cos i| (parry's `(o − a)·n / (n·d)` rounds
/// by a few f32 steps of the coordinates; this is ~30 times that).
const ROUNDING_PER_M: f64 = 1e-5;

/// Conservative bounds (near, far) on the times at which every sub-ray of a bundle
/// meets the plane of triangle (a, b, c): origins within `offset` of the axis's,
/// unit directions within `tilt` of it. `None` unless every sub-ray meets the
/// plane ahead of its origin, before `max_toi`, well away from grazing; then the
/// unit normal of the plane (f64, the winding's `(b − a) × (c − a)`) comes with them.
pub(super) fn plane_span(
    axis: &Ray,
    offset: f32,
    tilt: f32,
    max_toi: f32,
    [a, b, c]: [Vector; 3],
) -> Option<(f32, f32, Vec3)> {
    let [a, b, c, o, d] = [a, b, c, axis.origin, axis.dir].map(from_glam);
    let n = (b - a).cross(&(c - a));
    let len = n.norm();
    if !(len > 0.0 && len.is_finite()) {
        return None;
    }
    let n = n / len;
    // Sub-ray k meets the plane at t_k = n·(a − o_k) / n·d_k, with
    // |n·(o_k − o)| ≤ offset and |n·(d_k − d)| ≤ tilt.
    let (num, den) = (n.dot(&(a - o)), n.dot(&d));
    let (offset, tilt) = (f64::from(offset), f64::from(tilt));
    if !(den.abs() > MIN_COS_PER_TILT * tilt && num * den > 0.0) {
        return None;
    }
    let (num, den) = (num.abs(), den.abs());
    let scale = [o, a, b, c].iter().map(|p| p.amax()).fold(1.0, f64::max);
    let slack = ROUNDING_PER_M * scale / den;
    let near = (num - offset) / (den + tilt) - slack;
    let far = (num + offset) / (den - tilt) + slack;
    // f64 → f32 rounds by far less than the slack.
    (near > 0.0 && far < f64::from(max_toi)).then_some((near as f32, far as f32, n))
}

/// The triangle a candidate cast deferred: every sub-ray meets its interior,
/// within `near..=far` (metres).
#[derive(Debug, Clone, Copy)]
pub(super) struct Deferred {
    pub edges: TriangleEdges,
    /// Broad-phase leaf (collider index) and triangle of its mesh.
    pub leaf: u32,
    pub triangle: u32,
    pub near: f32,
    pub far: f32,
    /// The plane in the mesh's frame: unit normal and a corner.
    pub normal: Vec3,
    pub corner: Vec3,
    /// The mesh's pose, `None` at the identity (terrain).
    pub pose: Option<Pose>,
}

/// A candidate cast whose every sub-ray meets the interior of one triangle, and
/// nothing before it: the plane that triangle lies on, and how to write the
/// sub-ray lanes the cast did not compute ([`PlaneHit::write_hits`]).
#[derive(Debug, Clone, Copy)]
pub struct PlaneHit {
    /// Obstacle index.
    pub obstacle: usize,
    /// Unit normal of the plane, world frame.
    pub normal: Vec3,
    /// A corner of the triangle, world frame: a point of the plane.
    pub point: Vec3,
    pub(super) deferred: Deferred,
}

impl PlaneHit {
    /// A lower bound on every sub-ray's time of impact, metres.
    pub fn near(&self) -> f32 {
        self.deferred.near
    }

    /// An upper bound on every sub-ray's time of impact, metres.
    pub fn far(&self) -> f32 {
        self.deferred.far
    }
}

impl Deferred {
    /// The plane hit of this triangle of `obstacle`, in the world frame.
    pub(super) fn hit(self, obstacle: usize) -> PlaneHit {
        let (normal, point) = match &self.pose {
            None => (self.normal, self.corner),
            Some(pose) => {
                // The mesh's placement in f64: the same rotation and translation.
                let (shift, rotation) = pose_from_glam(pose);
                (rotation * self.normal, rotation * self.corner + shift)
            }
        };
        PlaneHit {
            obstacle,
            normal,
            point,
            deferred: self,
        }
    }

    /// Triangle `tri` (leaf `leaf`, index `triangle`) of a mesh at `pose`, which every
    /// line of a bundle around `axis` (in the mesh's frame) crosses inside, deferred,
    /// if [`plane_span`] bounds its times.
    pub(super) fn of(
        axis: &Ray,
        offset: f32,
        tilt: f32,
        max_toi: f32,
        tri: &[Vector; 3],
        (leaf, triangle): (u32, u32),
        pose: Option<Pose>,
    ) -> Option<Deferred> {
        let (near, far, normal) = plane_span(axis, offset, tilt, max_toi, *tri)?;
        let [a, b, c] = *tri;
        Some(Deferred {
            edges: TriangleEdges::new(a, b, c),
            leaf,
            triangle,
            near,
            far,
            normal,
            corner: from_glam(a),
            pose,
        })
    }
}
