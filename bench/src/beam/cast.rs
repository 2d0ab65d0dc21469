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

use parry3d::math::{Pose, Real, Vector};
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

/// The sub-rays of one shot and the bounds the candidate method relies on.
#[derive(Debug, Clone)]
pub struct Bundle {
    /// Sub-rays, unit directions, world frame.
    pub rays: Vec<Ray>,
    /// The beam axis, unit direction.
    pub central: Ray,
    /// Bound on how far a sub-ray point at parameter t ≤ max range lies from the
    /// axis point at the same t, metres (with slack for f32 rounding).
    pub reach: f32,
    /// Largest |origin_k − origin| over the sub-rays, metres.
    pub offset: f32,
    /// Largest |dir_k − dir| over the sub-rays.
    pub tilt: f32,
}

/// Casts the bundle's rays up to `max_toi`, writing each ray's first hit into `out`.
pub fn cast_sub_rays(
    world: &World,
    bundle: &Bundle,
    max_toi: f32,
    method: CastMethod,
    out: &mut Vec<Option<SubHit>>,
) {
    out.clear();
    let rays = &bundle.rays;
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
        CastMethod::Candidates => candidates(world, bundle, max_toi, out),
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

/// The beam axis prepared for box tests against boxes grown by the reach.
#[derive(Clone, Copy)]
struct FatRay {
    /// origin + reach: subtracted from a box's mins (the grown box starts at mins − reach).
    lo: glam::Vec3A,
    /// origin − reach: subtracted from a box's maxs.
    hi: glam::Vec3A,
    inv: glam::Vec3A,
}

impl FatRay {
    fn new(ray: &Ray, reach: f32) -> Self {
        let o = glam::Vec3A::from(ray.origin);
        let r = glam::Vec3A::splat(reach);
        Self {
            lo: o + r,
            hi: o - r,
            inv: glam::Vec3A::from(inv_dir(ray.dir)),
        }
    }

    /// Entry parameter into the grown box, `f32::MAX` on a miss (SIMD, conservative:
    /// rounding is covered by the slack in the reach).
    #[inline(always)]
    fn entry(&self, node: &BvhNode) -> f32 {
        let t1 = (glam::Vec3A::from(node.mins()) - self.lo) * self.inv;
        let t2 = (glam::Vec3A::from(node.maxs()) - self.hi) * self.inv;
        let tmin = t1.min(t2).max_element();
        let tmax = t1.max(t2).min_element();
        if tmax >= tmin && tmax >= 0.0 {
            tmin
        } else {
            f32::MAX
        }
    }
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
fn candidates(world: &World, bundle: &Bundle, max_toi: f32, out: &mut Vec<Option<SubHit>>) {
    let (rays, central, reach) = (&bundle.rays, &bundle.central, bundle.reach);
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
    let fat = FatRay::new(central, reach);
    let mut local = Vec::with_capacity(rays.len());
    let local = RefCell::new(&mut local);
    let _ = qp.bvh.find_best(
        max_toi,
        |node: &BvhNode, _| fat.entry(node),
        |leaf, _| {
            let before = bound.get();
            let (_, co) = world.leaf(leaf)?;
            let pose = co.position();
            if let Some(mesh) = co.shape().as_trimesh() {
                let mut local = local.borrow_mut();
                local.clear();
                // Terrain and most meshes sit at the identity pose, where parry's
                // inverse transform returns the ray unchanged (up to the sign of a zero).
                let identity = *pose == Pose::IDENTITY;
                if identity {
                    local.extend_from_slice(rays);
                } else {
                    local.extend(rays.iter().map(|r| r.inverse_transform_by(pose)));
                }
                let lc = if identity {
                    *central
                } else {
                    central.inverse_transform_by(pose)
                };
                let lfat = FatRay::new(&lc, reach);
                let _ = mesh.bvh().find_best(
                    bound.get(),
                    |node: &BvhNode, _| lfat.entry(node),
                    |tri_id, _| {
                        let before = bound.get();
                        let tri = mesh.triangle(tri_id);
                        if beam_misses_triangle(
                            &lc,
                            bundle.offset,
                            bundle.tilt,
                            tri.a,
                            tri.b,
                            tri.c,
                        ) {
                            return None;
                        }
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
    // Footprints mostly land on one or two triangles: reuse the last normal.
    let mut last_normal: Option<(u32, u32, Vector)> = None;
    for (k, b) in best.into_inner().into_iter().enumerate() {
        // Parry's composite cast keeps a hit only strictly before max_toi.
        if b.collider == u32::MAX || b.toi >= max_toi {
            out.push(None);
            continue;
        }
        let (Some((obstacle, co)), Some(ray)) = (world.leaf(b.collider), rays.get(k)) else {
            out.push(None);
            continue;
        };
        let cos_incidence = match last_normal {
            Some((c, t, n)) if c == b.collider && t == b.triangle => n.dot(ray.dir).abs(),
            _ => match co.shape().as_trimesh() {
                Some(mesh) if b.triangle != u32::MAX => {
                    let tri = mesh.triangle(b.triangle);
                    let n = (tri.b - tri.a).cross(tri.c - tri.a).normalize_or_zero();
                    let world_n = co.position().rotation * n;
                    last_normal = Some((b.collider, b.triangle, world_n));
                    world_n.dot(ray.dir).abs()
                }
                _ => hit_normal(co.shape(), co.position(), ray, b.toi)
                    .dot(ray.dir)
                    .abs(),
            },
        };
        out.push(Some(SubHit {
            obstacle,
            toi: b.toi,
            cos_incidence,
        }));
    }
}

/// True when no line of the bundle can cross the triangle: two of its edges see
/// every sub-ray line on opposite sides.
///
/// The side of a line (o, d) relative to edge e = b − a is s = d·(e × (a − o)); for
/// a sub-ray (o + δo, d + δd) with |d + δd| = 1 it moves by at most
/// |δd|·|e × (a − o)| + |e|·|δo|. Where |s| exceeds that bound (with slack for
/// rounding) the side is the same for every sub-ray; a line crosses the triangle
/// only if all three sides agree.
#[inline(always)]
fn beam_misses_triangle(
    axis: &Ray,
    offset: f32,
    tilt: f32,
    a: Vector,
    b: Vector,
    c: Vector,
) -> bool {
    let side = |p: Vector, q: Vector| -> i8 {
        let e = q - p;
        let ep = e.cross(p - axis.origin);
        let s = axis.dir.dot(ep);
        let len_ep = ep.length();
        let bound = (tilt * len_ep + e.length() * offset) * 1.01 + 1e-5 * (len_ep + e.length());
        if s > bound {
            1
        } else if s < -bound {
            -1
        } else {
            0
        }
    };
    let (s1, s2, s3) = (side(a, b), side(b, c), side(c, a));
    s1 * s2 < 0 || s2 * s3 < 0 || s1 * s3 < 0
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
