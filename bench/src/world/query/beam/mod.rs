//! The beam query: the first hit of every sub-ray of a beam bundle, by one BVH
//! traversal per shot ("candidates"), or every sub-ray alone through rapier's
//! query pipeline ("per sub-ray", the reference). The beam model (`crate::beam`)
//! makes the bundle and turns the hits into power and echoes; only the
//! geometry against the world is here.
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

use glam::Vec4;

use parry3d::math::{Pose, Real, Vector};
use parry3d::partitioning::BvhNode;
use parry3d::query::Ray;

use super::ray::hit_normal;
use crate::world::World;

mod near;
mod triangle;

pub use near::{NearPrimitive, NearShape, primitives_near, segment_distance};

use triangle::{LANES, RayQuad, beam_misses_triangle, quad_triangle_toi};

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
    // Guarded before parry (its GJK asserts on infinities): a bundle with a ray
    // it cannot take sees nothing.
    if !rays
        .iter()
        .all(|r| super::ray::ray_within_bounds(r, max_toi))
    {
        out.extend(rays.iter().map(|_| None));
        return;
    }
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

/// World normals of the last few (collider, triangle) pairs met, replaced round
/// robin: the same computation as without it, done once per triangle a shot.
#[derive(Default)]
struct NormalCache {
    keys: [(u32, u32); NORMAL_SLOTS],
    normals: [Vector; NORMAL_SLOTS],
    filled: usize,
    next: usize,
}

/// Triangles a footprint's normals are kept for (≈ 2 per terrain footprint; the
/// refined ones along a ridge meet a few more).
const NORMAL_SLOTS: usize = 4;

impl NormalCache {
    #[inline]
    fn get(&self, collider: u32, triangle: u32) -> Option<Vector> {
        self.keys
            .iter()
            .zip(&self.normals)
            .take(self.filled)
            .find(|(k, _)| **k == (collider, triangle))
            .map(|(_, n)| *n)
    }

    #[inline]
    fn put(&mut self, collider: u32, triangle: u32, normal: Vector) {
        if let (Some(k), Some(n)) = (
            self.keys.get_mut(self.next),
            self.normals.get_mut(self.next),
        ) {
            *k = (collider, triangle);
            *n = normal;
        }
        self.filled = (self.filled + 1).min(NORMAL_SLOTS);
        self.next = (self.next + 1) % NORMAL_SLOTS;
    }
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
    out.reserve(rays.len());
    // Footprints mostly land on a few triangles, their rays interleaved ring by
    // ring: keep the last few normals (a one-entry cache recomputed a normal at
    // every switch between two triangles), and the last collider's lookup.
    let mut normals = NormalCache::default();
    let mut last_leaf: Option<(u32, usize, &rapier3d::geometry::Collider)> = None;
    let lanes = best.iter().flat_map(|b| {
        b.toi
            .iter()
            .zip(b.collider.iter().zip(&b.triangle))
            .map(|(t, (c, tr))| (*t, *c, *tr))
    });
    for (ray, (toi, collider, triangle)) in rays.iter().zip(lanes) {
        // Parry's composite cast keeps a hit only strictly before max_toi.
        if collider == u32::MAX || toi >= max_toi {
            out.push(None);
            continue;
        }
        let (obstacle, co) = match last_leaf {
            Some((c, obstacle, co)) if c == collider => (obstacle, co),
            _ => match world.leaf(collider) {
                Some((obstacle, co)) => {
                    last_leaf = Some((collider, obstacle, co));
                    (obstacle, co)
                }
                None => {
                    out.push(None);
                    continue;
                }
            },
        };
        let cos_incidence = match normals.get(collider, triangle) {
            Some(n) => n.dot(ray.dir).abs(),
            None => match co.shape().as_trimesh() {
                Some(mesh) if triangle != u32::MAX => {
                    let tri = mesh.triangle(triangle);
                    let n = (tri.b - tri.a).cross(tri.c - tri.a).normalize_or_zero();
                    let world_n = co.position().rotation * n;
                    normals.put(collider, triangle, world_n);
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
