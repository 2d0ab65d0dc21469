//! Single-ray casts against the world: the nearest hit of one ray, and the
//! surface normal of a hit already found (the beam query reuses it).

use parry3d::math::{Pose, Vector};
use parry3d::query::Ray;
use parry3d::shape::Shape;

use crate::frames;
use crate::scene::Vec3;
use crate::world::World;

/// One ray hit in the world (f64 NED at the API).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RayHit {
    /// Obstacle index.
    pub obstacle: usize,
    /// Distance along the unit direction, metres.
    pub range_m: f64,
    /// Unit surface normal at the hit (world frame, orientation as parry gives it).
    pub normal: Vec3,
}

impl World {
    /// Casts one ray with rapier's query pipeline (solid shapes): nearest hit within `max_range_m`.
    /// `dir` need not be unit; ranges are metres along its normalised direction.
    pub fn cast_ray(&self, origin: &Vec3, dir: &Vec3, max_range_m: f64) -> Option<RayHit> {
        let n = dir.norm();
        if n.is_nan() || n <= 0.0 || !n.is_finite() {
            return None;
        }
        let ray = Ray::new(frames::to_glam(origin), frames::to_glam(&(dir / n)));
        self.cast_glam_ray(&ray, max_range_m as f32)
    }

    /// [`World::cast_ray`] on a glam ray; the range is in units of `ray.dir`.
    /// A ray parry cannot take (see [`ray_within_bounds`]) hits nothing.
    pub(super) fn cast_glam_ray(&self, ray: &Ray, max_toi: f32) -> Option<RayHit> {
        if !ray_within_bounds(ray, max_toi) {
            return None;
        }
        let qp = self.query_pipeline();
        let (handle, hit) = qp.cast_ray_and_get_normal(ray, max_toi, true)?;
        let co = self.colliders.get(handle)?;
        Some(RayHit {
            obstacle: co.user_data as usize,
            range_m: hit.time_of_impact as f64,
            normal: frames::from_glam(hit.normal),
        })
    }
}

/// Whether parry can take `ray` up to `max_toi`: a finite origin within
/// [`MAX_COORD_M`](crate::world::MAX_COORD_M), a finite direction, a finite non-negative range. Ray casts
/// against cylinders and cones run parry's GJK, which asserts on infinities.
pub(super) fn ray_within_bounds(ray: &Ray, max_toi: f32) -> bool {
    // In f32, as `within_bounds` would judge it: 1e7 is exact in f32 and every
    // f32 converts to f64 exactly, so the comparison is the same (and the beam
    // checks dozens of sub-rays per shot).
    const MAX: f32 = crate::world::MAX_COORD_M as f32;
    ray.origin.is_finite()
        && ray.origin.abs().max_element() <= MAX
        && ray.dir.is_finite()
        && max_toi.is_finite()
        && max_toi >= 0.0
}

/// The surface normal where `ray` meets `shape` at `toi` (zero if parry finds none there).
pub(super) fn hit_normal(shape: &dyn Shape, pose: &Pose, ray: &Ray, toi: f32) -> Vector {
    // Re-cast with a tiny slack beyond the known hit: the normal query is only
    // needed for the winning hit, so the per-ray cost stays with `cast_ray`.
    let slack = 1e-3 + toi.abs() * 1e-5;
    shape
        .cast_ray_and_get_normal(pose, ray, toi + slack, true)
        .map(|i| i.normal)
        .unwrap_or(Vector::ZERO)
}
