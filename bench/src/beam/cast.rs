//! Casting a beam's sub-rays: one BVH traversal per shot ("candidates"), or
//! every sub-ray alone through rapier's query pipeline ("per sub-ray", the reference).
//!
//! The candidate method traverses the broad-phase BVH, and the BVH of every
//! triangle mesh met, once with the central ray against boxes inflated by the
//! beam's largest lateral reach (`reach`): a sub-ray point at parameter t lies
//! within `reach` of the central ray's point at the same t, so a box a sub-ray
//! enters at t is entered by the central ray against the inflated box no later
//! than t. Boxes entered after every sub-ray already has a nearer hit are pruned.
//! Each candidate triangle is tested against all sub-rays with a copy of parry's
//! own ray–triangle arithmetic (same operations, same order, hence the same
//! f32 results), primitives with parry's own `cast_ray`. Results are therefore
//! identical to casting each sub-ray alone; `tests/beam_cast.rs` checks it.

use std::cell::{Cell, RefCell};

use parry3d::math::{Real, Vector};
use parry3d::partitioning::BvhNode;
use parry3d::query::Ray;

use crate::world::{World, hit_normal};

/// The first thing one sub-ray meets.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SubHit {
    /// Obstacle index.
    pub obstacle: usize,
    /// Distance along the sub-ray's unit direction, metres (parry's f32 time of impact).
    pub toi: f32,
    /// |cos| of the angle between the sub-ray and the surface normal.
    pub cos_incidence: f32,
}

/// How to cast the sub-rays of a shot.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum CastMethod {
    /// One fat traversal per shot, then exact tests on the candidates (fast).
    #[default]
    Candidates,
    /// Each sub-ray through rapier's `QueryPipeline::cast_ray` (reference).
    PerSubRay,
}

/// Casts `rays` (unit directions) up to `max_toi`, writing each ray's first hit into `out`.
///
/// `central` is the beam axis and `reach` a bound on how far any sub-ray point at
/// parameter t ≤ `max_toi` lies from the axis point at the same t.
pub fn cast_sub_rays(
    world: &World,
    rays: &[Ray],
    central: &Ray,
    reach: f32,
    max_toi: f32,
    method: CastMethod,
    out: &mut Vec<Option<SubHit>>,
) {
    out.clear();
    match method {
        CastMethod::PerSubRay => {
            out.extend(rays.iter().map(|ray| {
                world.cast_glam_ray(ray, max_toi).map(|h| SubHit {
                    obstacle: h.obstacle,
                    toi: h.range_m as f32,
                    cos_incidence: (crate::frames::to_glam(&h.normal).dot(ray.dir)).abs(),
                })
            }));
        }
        CastMethod::Candidates => candidates(world, rays, central, reach, max_toi, out),
    }
}

/// What a sub-ray hit, kept compact during traversal.
#[derive(Debug, Clone, Copy)]
struct Best {
    toi: f32,
    /// Broad-phase leaf (collider index) of the hit, u32::MAX for none.
    collider: u32,
    /// Triangle of a mesh hit, u32::MAX for a primitive.
    triangle: u32,
}

/// Parry's inverse direction for its SIMD slab test (tiny components clamped the same way).
fn inv_dir(dir: Vector) -> Vector {
    dir.map(|r| {
        if r.abs() < Real::EPSILON {
            r.signum() / Real::EPSILON
        } else {
            1.0 / r
        }
    })
}

/// Entry parameter of the ray into the node's box grown by `reach`, or `f32::MAX` on a miss.
#[inline]
fn fat_entry(node: &BvhNode, origin: Vector, inv: Vector, reach: f32) -> f32 {
    let grow = Vector::splat(reach);
    let t1 = (node.mins() - grow - origin) * inv;
    let t2 = (node.maxs() + grow - origin) * inv;
    let tmin = t1.min(t2).max_element();
    let tmax = t1.max(t2).min_element();
    if tmax >= tmin && tmax >= 0.0 {
        tmin
    } else {
        f32::MAX
    }
}

/// The candidate method (see the module docs).
fn candidates(
    world: &World,
    rays: &[Ray],
    central: &Ray,
    reach: f32,
    max_toi: f32,
    out: &mut Vec<Option<SubHit>>,
) {
    let best = RefCell::new(vec![
        Best {
            toi: max_toi,
            collider: u32::MAX,
            triangle: u32::MAX
        };
        rays.len()
    ]);
    // The largest best time of impact over all sub-rays: nothing entered after it can matter.
    let bound = Cell::new(max_toi);
    let refresh = |b: &[Best]| {
        let m = b.iter().fold(0.0f32, |m, x| m.max(x.toi));
        bound.set(m);
    };
    let qp = world.query_pipeline();
    let inv = inv_dir(central.dir);
    let mut local = Vec::with_capacity(rays.len());
    let local = RefCell::new(&mut local);
    let _ = qp.bvh.find_best(
        max_toi,
        |node: &BvhNode, _| fat_entry(node, central.origin, inv, reach),
        |leaf, _| {
            let before = bound.get();
            let (_, co) = world.leaf(leaf)?;
            let pose = co.position();
            if let Some(mesh) = co.shape().as_trimesh() {
                let mut local = local.borrow_mut();
                local.clear();
                local.extend(rays.iter().map(|r| r.inverse_transform_by(pose)));
                let lc = central.inverse_transform_by(pose);
                let linv = inv_dir(lc.dir);
                let _ = mesh.bvh().find_best(
                    bound.get(),
                    |node: &BvhNode, _| fat_entry(node, lc.origin, linv, reach),
                    |tri_id, _| {
                        let before = bound.get();
                        let tri = mesh.triangle(tri_id);
                        let ab = tri.b - tri.a;
                        let ac = tri.c - tri.a;
                        let n = ab.cross(ac);
                        let mut b = best.borrow_mut();
                        for (k, ray) in local.iter().enumerate() {
                            if let Some(slot) = b.get_mut(k)
                                && let Some(t) = ray_triangle_toi(tri.a, ab, ac, n, ray, slot.toi)
                                && t < slot.toi
                            {
                                *slot = Best {
                                    toi: t,
                                    collider: leaf,
                                    triangle: tri_id,
                                };
                            }
                        }
                        refresh(&b);
                        (bound.get() < before).then_some(bound.get())
                    },
                );
            } else {
                let shape = co.shape();
                let node = qp.bvh.leaf_node(leaf)?;
                let mut b = best.borrow_mut();
                for (k, ray) in rays.iter().enumerate() {
                    // Rapier casts a shape only when the ray meets its broad-phase box
                    // before the best hit so far; mirror that, since parry's GJK casts
                    // (cylinders) can report hits a little outside the box.
                    if let Some(slot) = b.get_mut(k)
                        && fat_entry(node, ray.origin, inv_dir(ray.dir), 0.0) < slot.toi
                        && let Some(t) = shape.cast_ray(pose, ray, slot.toi, true)
                        && t < slot.toi
                    {
                        *slot = Best {
                            toi: t,
                            collider: leaf,
                            triangle: u32::MAX,
                        };
                    }
                }
                refresh(&b);
            }
            (bound.get() < before).then_some(bound.get())
        },
    );
    out.clear();
    for (k, b) in best.into_inner().into_iter().enumerate() {
        // Parry's composite cast keeps a hit only strictly before max_toi.
        let hit = (b.collider != u32::MAX && b.toi < max_toi)
            .then_some(())
            .and_then(|_| {
                let (obstacle, co) = world.leaf(b.collider)?;
                let ray = rays.get(k)?;
                let cos_incidence = if b.triangle != u32::MAX
                    && let Some(mesh) = co.shape().as_trimesh()
                {
                    let tri = mesh.triangle(b.triangle);
                    let n = (tri.b - tri.a).cross(tri.c - tri.a).normalize_or_zero();
                    let world_n = co.position().rotation * n;
                    world_n.dot(ray.dir).abs()
                } else {
                    hit_normal(co.shape(), co.position(), ray, b.toi)
                        .dot(ray.dir)
                        .abs()
                };
                Some(SubHit {
                    obstacle,
                    toi: b.toi,
                    cos_incidence,
                })
            });
        out.push(hit);
    }
}

/// Parry 0.31's `local_ray_intersection_with_triangle` (time of impact only), with the
/// triangle's edges and normal precomputed; the operations are the same, in the
/// same order, so the result is bit-identical. `None` beyond `max_toi`.
#[inline(always)]
fn ray_triangle_toi(
    a: Vector,
    ab: Vector,
    ac: Vector,
    n: Vector,
    ray: &Ray,
    max_toi: f32,
) -> Option<f32> {
    let d = n.dot(ray.dir);
    if d == 0.0 {
        return None;
    }
    let ap = ray.origin - a;
    let t = ap.dot(n);
    if (t < 0.0 && d < 0.0) || (t > 0.0 && d > 0.0) {
        return None;
    }
    let d = d.abs();
    let e = -ray.dir.cross(ap);
    let toi = if t < 0.0 {
        let v = -ac.dot(e);
        if v < 0.0 || v > d {
            return None;
        }
        let w = ab.dot(e);
        if w < 0.0 || v + w > d {
            return None;
        }
        let invd = 1.0 / d;
        -t * invd
    } else {
        let v = ac.dot(e);
        if v < 0.0 || v > d {
            return None;
        }
        let w = -ab.dot(e);
        if w < 0.0 || v + w > d {
            return None;
        }
        let invd = 1.0 / d;
        t * invd
    };
    (toi <= max_toi).then_some(toi)
}
