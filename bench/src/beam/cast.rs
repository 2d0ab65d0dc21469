//! Casting a beam's sub-rays: one BVH traversal per shot ("candidates"), or
//! every sub-ray alone through rapier's query pipeline ("per sub-ray", the reference).
//!
//! The candidate method traverses the broad-phase BVH, and the BVH of every
//! triangle mesh met, once with the central ray against boxes inflated by the
//! beam's largest lateral reach (`reach`): a sub-ray point at parameter t lies
//! within `reach` of the central ray's point at the same t, so a box a sub-ray
//! enters at t is entered by the central ray against the inflated box no later
//! than t. Boxes entered after every sub-ray already has a nearer hit are pruned.
//! Each candidate triangle is tested against all sub-rays, four at a time in SSE
//! lanes, with a copy of parry's own ray–triangle arithmetic (same operations,
//! same order, hence the same f32 results), primitives with parry's own `cast_ray`. Results are therefore
//! identical to casting each sub-ray alone; `tests/beam_cast.rs` checks it.

use std::cell::{Cell, RefCell};

use glam::{BVec4A, Vec4};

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

/// Sub-rays per SIMD group: glam's `Vec4` is one SSE2 register on x86-64 (the
/// baseline CI builds for), so four lanes need no target features.
const LANES: usize = 4;

/// Four sub-rays side by side (structure of arrays) for the 4-wide triangle test.
#[derive(Debug, Clone, Copy)]
struct RayQuad {
    ox: Vec4,
    oy: Vec4,
    oz: Vec4,
    dx: Vec4,
    dy: Vec4,
    dz: Vec4,
}

impl RayQuad {
    /// Packs up to four rays; missing lanes get a zero direction, which the
    /// triangle test rejects (`n·d = 0`), and their best time stays −∞ besides.
    fn pack(rays: &[Ray]) -> Self {
        let mut lanes = [[0.0f32; LANES]; 6];
        for (k, ray) in rays.iter().take(LANES).enumerate() {
            let [ox, oy, oz, dx, dy, dz] = &mut lanes;
            let (o, d) = (ray.origin, ray.dir);
            (ox[k], oy[k], oz[k]) = (o.x, o.y, o.z);
            (dx[k], dy[k], dz[k]) = (d.x, d.y, d.z);
        }
        let [ox, oy, oz, dx, dy, dz] = lanes.map(Vec4::from_array);
        Self {
            ox,
            oy,
            oz,
            dx,
            dy,
            dz,
        }
    }
}

/// Best hits so far of the four sub-rays of a [`RayQuad`].
#[derive(Debug, Clone, Copy)]
struct BestQuad {
    toi: [f32; LANES],
    /// Broad-phase leaf (collider index) of each hit, u32::MAX for none.
    collider: [u32; LANES],
    /// Triangle of a mesh hit, u32::MAX for a primitive.
    triangle: [u32; LANES],
}

/// Buffers reused from shot to shot (a shot allocates nothing in the cast).
#[derive(Debug, Default)]
struct Scratch {
    /// The sub-rays in the world frame, packed.
    world: Vec<RayQuad>,
    /// The sub-rays in the frame of the mesh being traversed, packed.
    local: Vec<RayQuad>,
    /// The sub-rays in that frame, one by one.
    local_rays: Vec<Ray>,
    best: Vec<BestQuad>,
}

thread_local! {
    static SCRATCH: RefCell<Scratch> = RefCell::default();
}

/// The largest best time of impact: nothing entered after it can change a result.
fn bound_of(best: &[BestQuad]) -> f32 {
    best.iter()
        .fold(Vec4::splat(f32::NEG_INFINITY), |m, b| {
            m.max(Vec4::from_array(b.toi))
        })
        .max_element()
}

/// The lane of sub-ray `k`.
fn lane_mut(best: &mut [BestQuad], k: usize) -> Option<(&mut f32, &mut u32, &mut u32)> {
    let quad = best.get_mut(k / LANES)?;
    let lane = k % LANES;
    Some((
        quad.toi.get_mut(lane)?,
        quad.collider.get_mut(lane)?,
        quad.triangle.get_mut(lane)?,
    ))
}

/// The candidate method (see the module docs).
fn candidates(world: &World, bundle: &Bundle, max_toi: f32, out: &mut Vec<Option<SubHit>>) {
    SCRATCH.with_borrow_mut(|scratch| candidates_with(world, bundle, max_toi, scratch, out));
}

fn candidates_with(
    world: &World,
    bundle: &Bundle,
    max_toi: f32,
    scratch: &mut Scratch,
    out: &mut Vec<Option<SubHit>>,
) {
    let (rays, central, reach) = (&bundle.rays, &bundle.central, bundle.reach);
    let Scratch {
        world: world_quads,
        local,
        local_rays,
        best,
    } = scratch;
    world_quads.clear();
    world_quads.extend(rays.chunks(LANES).map(RayQuad::pack));
    best.clear();
    best.extend(rays.chunks(LANES).map(|chunk| {
        let mut toi = [f32::NEG_INFINITY; LANES];
        for t in toi.iter_mut().take(chunk.len()) {
            *t = max_toi;
        }
        BestQuad {
            toi,
            collider: [u32::MAX; LANES],
            triangle: [u32::MAX; LANES],
        }
    }));
    let best = RefCell::new(best);
    let local = RefCell::new((local, local_rays));
    let world_quads: &[RayQuad] = world_quads;
    let bound = Cell::new(max_toi);
    let qp = world.query_pipeline();
    let fat = FatRay::new(central, reach);
    let _ = qp.bvh.find_best(
        max_toi,
        |node: &BvhNode, _| fat.entry(node),
        |leaf, _| {
            let before = bound.get();
            let (_, co) = world.leaf(leaf)?;
            let pose = co.position();
            if let Some(mesh) = co.shape().as_trimesh() {
                // Terrain and most meshes sit at the identity pose, where parry's
                // inverse transform returns the ray unchanged (up to the sign of a zero).
                let identity = *pose == Pose::IDENTITY;
                let mut local = local.borrow_mut();
                let (local_quads, local_rays) = &mut *local;
                let (quads, lc): (&[RayQuad], Ray) = if identity {
                    (world_quads, *central)
                } else {
                    local_rays.clear();
                    local_rays.extend(rays.iter().map(|r| r.inverse_transform_by(pose)));
                    local_quads.clear();
                    local_quads.extend(local_rays.chunks(LANES).map(RayQuad::pack));
                    (local_quads, central.inverse_transform_by(pose))
                };
                let lfat = FatRay::new(&lc, reach);
                let _ = mesh.bvh().find_best(
                    bound.get(),
                    |node: &BvhNode, _| lfat.entry(node),
                    |tri_id, _| {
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
                        let mut best = best.borrow_mut();
                        let mut improved = false;
                        for (quad, b) in quads.iter().zip(best.iter_mut()) {
                            let current = Vec4::from_array(b.toi);
                            let (hit, toi) = quad_triangle_toi(tri.a, ab, ac, n, quad, current);
                            let mask = hit.bitmask();
                            if mask == 0 {
                                continue;
                            }
                            improved = true;
                            b.toi = Vec4::select(hit, toi, current).to_array();
                            for lane in 0..LANES {
                                if mask & (1 << lane) != 0
                                    && let (Some(c), Some(t)) =
                                        (b.collider.get_mut(lane), b.triangle.get_mut(lane))
                                {
                                    *c = leaf;
                                    *t = tri_id;
                                }
                            }
                        }
                        if !improved {
                            return None;
                        }
                        let before = bound.get();
                        bound.set(bound_of(&best));
                        (bound.get() < before).then_some(bound.get())
                    },
                );
            } else {
                let shape = co.shape();
                let node = qp.bvh.leaf_node(leaf)?;
                let mut best = best.borrow_mut();
                for (k, ray) in rays.iter().enumerate() {
                    // Rapier casts a shape only when the ray meets its broad-phase box
                    // before the best hit so far; mirror that, since parry's GJK casts
                    // (cylinders) can report hits a little outside the box.
                    if let Some((toi, collider, triangle)) = lane_mut(&mut best, k)
                        && fat_entry(node, ray.origin, inv_dir(ray.dir), 0.0) < *toi
                        && let Some(t) = shape.cast_ray(pose, ray, *toi, true)
                        && t < *toi
                    {
                        *toi = t;
                        *collider = leaf;
                        *triangle = u32::MAX;
                    }
                }
                bound.set(bound_of(&best));
            }
            (bound.get() < before).then_some(bound.get())
        },
    );
    let best = best.into_inner();
    out.clear();
    // Footprints mostly land on one or two triangles: reuse the last normal.
    let mut last_normal: Option<(u32, u32, Vector)> = None;
    let lanes = best.iter().flat_map(|b| {
        (0..LANES).map(move |l| (b.toi.get(l), b.collider.get(l), b.triangle.get(l)))
    });
    for (ray, lane) in rays.iter().zip(lanes) {
        let (Some(&toi), Some(&collider), Some(&triangle)) = lane else {
            out.push(None);
            continue;
        };
        // Parry's composite cast keeps a hit only strictly before max_toi.
        if collider == u32::MAX || toi >= max_toi {
            out.push(None);
            continue;
        }
        let Some((obstacle, co)) = world.leaf(collider) else {
            out.push(None);
            continue;
        };
        let cos_incidence = match last_normal {
            Some((c, t, n)) if c == collider && t == triangle => n.dot(ray.dir).abs(),
            _ => match co.shape().as_trimesh() {
                Some(mesh) if triangle != u32::MAX => {
                    let tri = mesh.triangle(triangle);
                    let n = (tri.b - tri.a).cross(tri.c - tri.a).normalize_or_zero();
                    let world_n = co.position().rotation * n;
                    last_normal = Some((collider, triangle, world_n));
                    world_n.dot(ray.dir).abs()
                }
                _ => hit_normal(co.shape(), co.position(), ray, toi)
                    .dot(ray.dir)
                    .abs(),
            },
        };
        out.push(Some(SubHit {
            obstacle,
            toi,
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

/// Parry 0.31's `local_ray_intersection_with_triangle` (time of impact only) for
/// four sub-rays at once, with the triangle's edges and normal precomputed.
///
/// Each lane performs parry's operations in parry's order (glam's `dot` and
/// `cross` spelled out), and SSE lanes round exactly like scalar f32, so each
/// lane's time of impact is bit-identical to parry's; parry's early returns
/// become masks, written as the same comparisons so NaNs fall the same way.
/// Returns the lanes that hit strictly before `best` and their times.
#[inline(always)]
fn quad_triangle_toi(
    a: Vector,
    ab: Vector,
    ac: Vector,
    n: Vector,
    q: &RayQuad,
    best: Vec4,
) -> (BVec4A, Vec4) {
    let s = Vec4::splat;
    let zero = Vec4::ZERO;
    // d = n·dir
    let d = s(n.x) * q.dx + s(n.y) * q.dy + s(n.z) * q.dz;
    let (apx, apy, apz) = (q.ox - s(a.x), q.oy - s(a.y), q.oz - s(a.z));
    // t = ap·n
    let t = apx * s(n.x) + apy * s(n.y) + apz * s(n.z);
    let parallel = d.cmpeq(zero);
    let away = (t.cmplt(zero) & d.cmplt(zero)) | (t.cmpgt(zero) & d.cmpgt(zero));
    let d = d.abs();
    // e = −(dir × ap)
    let ex = -(q.dy * apz - apy * q.dz);
    let ey = -(q.dz * apx - apz * q.dx);
    let ez = -(q.dx * apy - apx * q.dy);
    let ac_e = s(ac.x) * ex + s(ac.y) * ey + s(ac.z) * ez;
    let ab_e = s(ab.x) * ex + s(ab.y) * ey + s(ab.z) * ez;
    let behind = t.cmplt(zero);
    let v = Vec4::select(behind, -ac_e, ac_e);
    let w = Vec4::select(behind, ab_e, -ab_e);
    let outside = v.cmplt(zero) | v.cmpgt(d) | w.cmplt(zero) | (v + w).cmpgt(d);
    let invd = Vec4::ONE / d;
    let toi = Vec4::select(behind, -t * invd, t * invd);
    // Parry keeps toi ≤ max_toi; the caller then keeps it only if strictly better.
    (!(parallel | away | outside) & toi.cmplt(best), toi)
}

#[cfg(test)]
mod tests {
    use super::*;
    use parry3d::query::details::local_ray_intersection_with_triangle;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// Times parry gives each ray, strictly before `best`.
    fn parry_toi(a: Vector, b: Vector, c: Vector, ray: &Ray, best: f32) -> Option<f32> {
        local_ray_intersection_with_triangle(a, b, c, ray)
            .map(|(hit, _)| hit.time_of_impact)
            .filter(|&t| t <= best && t < best)
    }

    #[test]
    fn four_lanes_match_parry_bit_for_bit() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let mut unit = move || rng.random_range(-1.0f32..1.0);
        let mut v = |scale: f32| Vector::new(unit() * scale, unit() * scale, unit() * scale);
        let (mut hits, mut misses) = (0, 0);
        for i in 0..20_000 {
            let (a, b, c) = (v(5.0), v(5.0), v(5.0));
            // Rays aimed near the triangle (many hit), some degenerate (zero direction,
            // origin on the plane, parallel to it).
            let mut rays = Vec::new();
            for lane in 0..LANES {
                let o = v(20.0);
                // Points in and just outside the triangle, so about half the rays hit.
                let (r, q) = (0.55 * (v(1.0).x + 1.0), 0.55 * (v(1.0).y + 1.0));
                let target = a + (b - a) * r + (c - a) * q;
                let dir = match (i + lane) % 17 {
                    0 => Vector::ZERO,
                    1 => (b - a).normalize(),
                    _ => (target - o).normalize(),
                };
                let origin = if (i + lane) % 23 == 0 { a } else { o };
                rays.push(Ray::new(origin, dir));
            }
            let best = [360.0, 10.0, 25.0, f32::NEG_INFINITY];
            let (ab, ac) = (b - a, c - a);
            let (hit, toi) = quad_triangle_toi(
                a,
                ab,
                ac,
                ab.cross(ac),
                &RayQuad::pack(&rays),
                Vec4::from_array(best),
            );
            let mask = hit.bitmask();
            for (lane, ray) in rays.iter().enumerate() {
                let expected = parry_toi(a, b, c, ray, best[lane]);
                let got = (mask & (1 << lane) != 0).then(|| toi.to_array()[lane]);
                assert_eq!(
                    expected.map(f32::to_bits),
                    got.map(f32::to_bits),
                    "case {i} lane {lane}: {ray:?} vs ({a}, {b}, {c})"
                );
                if got.is_some() {
                    hits += 1;
                } else {
                    misses += 1;
                }
            }
        }
        // The cases must exercise both outcomes.
        assert!(
            hits > 15_000 && misses > 15_000,
            "{hits} hits, {misses} misses"
        );
    }

    #[test]
    fn packing_leaves_missing_lanes_inert() {
        let ray = Ray::new(Vector::new(0.0, 0.0, -5.0), Vector::Z);
        let quad = RayQuad::pack(&[ray]);
        let (a, b, c) = (
            Vector::new(-1.0, -1.0, 0.0),
            Vector::new(2.0, -1.0, 0.0),
            Vector::new(-1.0, 2.0, 0.0),
        );
        let (ab, ac) = (b - a, c - a);
        let (hit, toi) = quad_triangle_toi(a, ab, ac, ab.cross(ac), &quad, Vec4::splat(100.0));
        assert_eq!(hit.bitmask(), 0b0001);
        assert_eq!(toi.x, 5.0);
    }
}
