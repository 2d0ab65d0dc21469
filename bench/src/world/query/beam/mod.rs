//! The beam query: the first hit of every sub-ray of a beam bundle, by one BVH
//! traversal per shot ("candidates"), or every sub-ray alone through rapier's
//! query pipeline ("per sub-ray", the reference). The beam model (`crate::beam`)
//! makes the bundle and turns the hits into power and echoes; only the
//! geometry against the world is here.
//!
//! The candidate method traverses the broad-phase BVH, and the four-wide tree
//! ([`WideBvh`]) of every triangle mesh met, once with the central ray against boxes inflated by the
//! beam's largest lateral reach (`reach`): a sub-ray point at parameter t lies
//! within `reach` of the central ray's point at the same t, so a box a sub-ray
//! enters at t is entered by the central ray against the inflated box no later
//! than t. Boxes entered after every sub-ray already has a nearer hit are pruned.
//! Each candidate triangle is tested against all sub-rays, four at a time in SSE
//! lanes, with a copy of parry's own ray–triangle arithmetic (same operations,
//! same order, hence the same f32 results), primitives with parry's own
//! `cast_ray` (cylinders and cones with `cast_ray_and_get_normal`, the same
//! GJK cast, keeping the normal: `Best::primitive`). Results are therefore
//! identical to casting each sub-ray alone; `tests/beam_cast.rs` checks it.
//!
//! Data stays in lanes end to end: the bundle is a slice of [`RayQuad`]s, the
//! traversal keeps per quad the best times and the candidate each came from, and
//! the hits come back as [`SubHits`] (structure of arrays, padded to whole quads).
//!
//! [`cast_bundle_or_plane`] may stop short of the lanes: when every sub-ray meets
//! the interior of one triangle and nothing before it, it returns that triangle's
//! [`PlaneHit`] for the beam model to integrate on the plane (see `plane.rs`).

use std::cell::{Cell, RefCell};

use glam::Vec4;

use parry3d::math::{Pose, Real, Vector};
use parry3d::partitioning::BvhNode;
use parry3d::query::Ray;

use super::ray::hit_normal;
use crate::world::World;

mod near;
mod plane;
mod triangle;
mod wide;

pub use near::{NearPrimitive, NearShape, primitives_near, segment_distance};
pub use plane::PlaneHit;
pub use triangle::{LANES, RayQuad};
pub use wide::WideBvh;

use plane::Deferred;
use triangle::{Crossing, TriangleEdges, beam_crossing, triangle_lanes};
use wide::FatLanes;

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

/// The sub-rays of one shot, packed four to a [`RayQuad`] as the 4-wide triangle
/// test reads them, and the bounds the candidate method relies on.
#[derive(Debug, Clone)]
pub struct Bundle {
    /// The sub-rays in SSE lanes; lanes past `len` have a zero direction.
    quads: Vec<RayQuad>,
    len: usize,
    /// The beam axis, unit direction.
    pub central: Ray,
    /// Bound on how far a sub-ray point at parameter t ≤ max range lies from the
    /// axis point at the same t, metres (with slack for f32 rounding).
    pub reach: f32,
    /// Bound on |origin_k − origin| over the sub-rays, metres.
    pub offset: f32,
    /// Bound on |dir_k − dir| over the sub-rays.
    pub tilt: f32,
}

impl Bundle {
    /// A bundle of `len` rays packed in `quads`, around `central`, whose origins lie
    /// within `offset` and unit directions within `tilt` of the axis's (bounds that
    /// already include f32 rounding), for casts up to `max_toi`.
    pub fn from_quads(
        quads: Vec<RayQuad>,
        len: usize,
        central: Ray,
        offset: f32,
        tilt: f32,
        max_toi: f32,
    ) -> Bundle {
        // Slack for f32 rounding of the box tests (far above it at 360 m).
        let reach = (offset + max_toi * tilt) * 1.01 + 1e-3 + max_toi * 1e-6;
        Bundle {
            len: len.min(quads.len() * LANES),
            quads,
            central,
            reach,
            offset: offset * 1.01 + 1e-6,
            tilt: tilt * 1.01 + 1e-7,
        }
    }

    /// Sub-rays in the bundle.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether the bundle has no sub-ray.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The sub-rays, in layout order.
    pub fn rays(&self) -> impl Iterator<Item = Ray> + '_ {
        self.quads.iter().flat_map(RayQuad::rays).take(self.len)
    }

    /// The packed sub-rays.
    pub fn quads(&self) -> &[RayQuad] {
        &self.quads
    }

    /// The quad buffer back, for the next shot's bundle.
    pub fn into_quads(self) -> Vec<RayQuad> {
        self.quads
    }

    /// Whether parry can take every sub-ray up to `max_toi` (see `ray_within_bounds`).
    fn within_bounds(&self, max_toi: f32) -> bool {
        let max = Vec4::splat(crate::world::MAX_COORD_M as f32);
        let finite = Vec4::splat(f32::MAX);
        // NaN fails every comparison, so NaN and ±∞ are refused alike.
        max_toi.is_finite()
            && max_toi >= 0.0
            && self.quads.iter().all(|q| {
                (q.ox.abs().cmple(max)
                    & q.oy.abs().cmple(max)
                    & q.oz.abs().cmple(max)
                    & q.dx.abs().cmple(finite)
                    & q.dy.abs().cmple(finite)
                    & q.dz.abs().cmple(finite))
                .all()
            })
    }
}

/// The first hits of a bundle's sub-rays, one lane per sub-ray (structure of
/// arrays, padded to whole quads: lanes past `len` are misses).
#[derive(Debug, Clone, Default)]
pub struct SubHits {
    toi: Vec<f32>,
    cos: Vec<f32>,
    /// Obstacle index, [`SubHits::MISS`] for none.
    obstacle: Vec<u32>,
    len: usize,
}

impl SubHits {
    /// The obstacle lane of a sub-ray that met nothing.
    pub const MISS: u32 = u32::MAX;

    /// Sub-rays cast.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether no sub-ray was cast.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Sub-ray `k`'s hit.
    #[inline]
    pub fn get(&self, k: usize) -> Option<SubHit> {
        if k >= self.len {
            return None;
        }
        let obstacle = *self.obstacle.get(k)?;
        (obstacle != Self::MISS).then(|| SubHit {
            obstacle: obstacle as usize,
            toi: self.toi.get(k).copied().unwrap_or(f32::NAN),
            cos_incidence: self.cos.get(k).copied().unwrap_or(0.0),
        })
    }

    /// Every sub-ray's hit, in order.
    pub fn iter(&self) -> impl Iterator<Item = Option<SubHit>> + '_ {
        (0..self.len).map(|k| self.get(k))
    }

    /// Times of impact, one per sub-ray (meaningless where the obstacle lane is
    /// [`SubHits::MISS`]).
    pub fn tois(&self) -> &[f32] {
        self.toi.get(..self.len).unwrap_or_default()
    }

    /// Obstacle lanes, one per sub-ray.
    pub fn obstacles(&self) -> &[u32] {
        self.obstacle.get(..self.len).unwrap_or_default()
    }

    /// One pass over the hits: what the refinement's and the detector's shortcuts ask.
    pub fn span(&self) -> HitSpan {
        let (tois, obstacles) = (self.tois(), self.obstacles());
        let first = obstacles.first().copied().unwrap_or(Self::MISS);
        let mut span = HitSpan {
            first,
            one_obstacle: true,
            near: f32::INFINITY,
            far: f32::NEG_INFINITY,
            nan: false,
        };
        for (&t, &o) in tois.iter().zip(obstacles) {
            span.one_obstacle &= o == first;
            // Plain comparisons (`minss`/`maxss`): a NaN is skipped.
            span.near = if t < span.near { t } else { span.near };
            span.far = if t > span.far { t } else { span.far };
            span.nan |= t.is_nan();
        }
        span
    }

    /// Times, |cos| of incidence and obstacle lanes padded to whole quads (the
    /// padding lanes are misses), for code that reads them four at a time.
    pub fn padded(&self) -> (&[f32], &[f32], &[u32]) {
        (&self.toi, &self.cos, &self.obstacle)
    }

    /// Sized for `len` rays in `quads` quads, the lanes' values left as they were.
    fn resize(&mut self, len: usize, quads: usize) {
        let lanes = quads * LANES;
        self.len = len.min(lanes);
        self.toi.resize(lanes, f32::INFINITY);
        self.cos.resize(lanes, 0.0);
        self.obstacle.resize(lanes, Self::MISS);
    }

    /// Sized as [`SubHits::resize`], every lane a miss.
    fn reset_misses(&mut self, len: usize, quads: usize) {
        self.toi.clear();
        self.cos.clear();
        self.obstacle.clear();
        self.resize(len, quads);
    }

    fn set(&mut self, k: usize, hit: SubHit) {
        if k >= self.len {
            return;
        }
        if let (Some(t), Some(c), Some(o)) = (
            self.toi.get_mut(k),
            self.cos.get_mut(k),
            self.obstacle.get_mut(k),
        ) {
            (*t, *c, *o) = (hit.toi, hit.cos_incidence, hit.obstacle as u32);
        }
    }
}

/// What one pass over a bundle's hits tells ([`SubHits::span`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HitSpan {
    /// The first sub-ray's obstacle lane ([`SubHits::MISS`] for a miss, or no sub-ray).
    pub first: u32,
    /// Whether every sub-ray's obstacle lane is `first`'s.
    pub one_obstacle: bool,
    /// Nearest time (NaNs skipped; +∞ for none, and a miss is +∞).
    pub near: f32,
    /// Farthest time (NaNs skipped; −∞ for none).
    pub far: f32,
    /// Whether some time is NaN.
    pub nan: bool,
}

/// Casts the bundle's rays up to `max_toi`, writing each ray's first hit into `out`.
pub fn cast_sub_rays(
    world: &World,
    bundle: &Bundle,
    max_toi: f32,
    method: CastMethod,
    out: &mut Vec<Option<SubHit>>,
) {
    let mut hits = SubHits::default();
    cast_bundle(world, bundle, max_toi, method, &mut hits);
    out.clear();
    out.extend(hits.iter());
}

/// [`cast_sub_rays`] into structure-of-arrays hits (no allocation once `out` has grown).
pub fn cast_bundle(
    world: &World,
    bundle: &Bundle,
    max_toi: f32,
    method: CastMethod,
    out: &mut SubHits,
) {
    // Guarded before parry (its GJK asserts on infinities): a bundle with a ray
    // it cannot take sees nothing.
    if !bundle.within_bounds(max_toi) {
        out.reset_misses(bundle.len(), bundle.quads().len());
        return;
    }
    match method {
        CastMethod::PerSubRay => {
            out.reset_misses(bundle.len(), bundle.quads().len());
            for (k, ray) in bundle.rays().enumerate() {
                if let Some(h) = world.cast_glam_ray(&ray, max_toi) {
                    out.set(
                        k,
                        SubHit {
                            obstacle: h.obstacle,
                            toi: h.range_m as f32,
                            cos_incidence: (crate::frames::to_glam(&h.normal).dot(ray.dir)).abs(),
                        },
                    );
                }
            }
        }
        CastMethod::Candidates => {
            // The candidate cast writes every lane, hit or miss.
            out.resize(bundle.len(), bundle.quads().len());
            SCRATCH.with_borrow_mut(|scratch| {
                candidates::<false>(world, bundle, max_toi, scratch, out)
            });
        }
    }
}

/// [`cast_bundle`] by the candidate method, except that a bundle whose every sub-ray
/// meets the interior of one triangle (of a mesh or the terrain), with nothing
/// before it, returns that triangle's [`PlaneHit`] and leaves the lanes
/// of `out` unwritten: most terrain shots, which the beam model then integrates on
/// the plane. [`PlaneHit::write_hits`] writes them, bit for bit as [`cast_bundle`]
/// would have.
pub fn cast_bundle_or_plane(
    world: &World,
    bundle: &Bundle,
    max_toi: f32,
    out: &mut SubHits,
) -> Option<PlaneHit> {
    if !bundle.within_bounds(max_toi) {
        out.reset_misses(bundle.len(), bundle.quads().len());
        return None;
    }
    out.resize(bundle.len(), bundle.quads().len());
    SCRATCH.with_borrow_mut(|scratch| candidates::<true>(world, bundle, max_toi, scratch, out))
}

impl PlaneHit {
    /// Writes the lanes of the cast that gave this hit (`bundle`, up to `max_toi`)
    /// into `out`: the same bits as [`cast_bundle`] by the candidate method.
    pub fn write_hits(&self, world: &World, bundle: &Bundle, max_toi: f32, out: &mut SubHits) {
        out.resize(bundle.len(), bundle.quads().len());
        SCRATCH.with_borrow_mut(|scratch| {
            scratch.start(bundle, max_toi);
            let d = &self.deferred;
            let (local, mut best) = scratch.parts();
            // The sub-rays in the mesh's frame, as the cast made them.
            let frame = match &d.pose {
                Some(pose) => in_frame(bundle.quads(), pose, local),
                None => bundle.quads(),
            };
            // The first and only candidate, against lanes at `max_toi`: as the cast
            // would have computed it when it met the triangle.
            let _ = best.triangle(frame, &d.edges, true, d.leaf, d.triangle);
            scratch.write_hits(world, bundle, max_toi, out);
        });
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

    /// The same, splatted for the four-wide tree's node tests.
    fn lanes(&self) -> FatLanes {
        FatLanes::new(self.lo, self.hi, self.inv)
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

/// A triangle or primitive that gave some sub-ray its best hit so far.
#[derive(Debug, Clone, Copy)]
struct Candidate {
    /// Broad-phase leaf (collider index).
    collider: u32,
    /// Triangle of a mesh, [`NOT_A_TRIANGLE`] for a primitive.
    triangle: u32,
    /// A triangle's unnormalised normal in its mesh's frame, `(b − a) × (c − a)`
    /// as the lane test computed it from the tree's copy of the vertices (zero for
    /// a primitive): the output reads it here, not from the mesh's own index and
    /// vertex buffers, which a 1M-triangle mesh keeps far from the cache.
    normal: Vector,
}

const NOT_A_TRIANGLE: u32 = u32::MAX;

/// A candidate index as the bits of an f32 lane (`select` moves bits unchanged).
#[inline(always)]
fn index_lanes(index: u32) -> Vec4 {
    Vec4::splat(f32::from_bits(index))
}

/// Buffers reused from shot to shot (a shot allocates nothing in the cast).
#[derive(Debug, Default)]
struct Scratch {
    /// The sub-rays in the frame of the mesh being traversed, packed.
    local: Vec<RayQuad>,
    /// Per quad: the best time of impact of each lane so far.
    best_toi: Vec<Vec4>,
    /// Per quad: the candidate each lane's best hit came from (index bits, `u32::MAX` none).
    best_of: Vec<Vec4>,
    /// Per quad: the world normal of each lane's best hit when a cylinder or a cone
    /// gave it (see [`Best::primitive`]); not read for other lanes.
    best_normal: Vec<[Vector; LANES]>,
    candidates: Vec<Candidate>,
    /// Per candidate: obstacle index and world normal (`None` for a primitive,
    /// whose normal depends on where it is hit).
    resolved: Vec<(u32, Option<Vector>)>,
}

thread_local! {
    static SCRATCH: RefCell<Scratch> = RefCell::default();
}

/// The best hits of the traversal so far: times and where they came from.
struct Best<'a> {
    toi: &'a mut Vec<Vec4>,
    of: &'a mut Vec<Vec4>,
    normal: &'a mut Vec<[Vector; LANES]>,
    candidates: &'a mut Vec<Candidate>,
}

impl Best<'_> {
    /// Tests one triangle against every quad, keeping each lane's nearer hit; the
    /// new largest best time if any lane improved.
    #[inline(always)]
    fn triangle(
        &mut self,
        quads: &[RayQuad],
        edges: &TriangleEdges,
        inside: bool,
        leaf: u32,
        tri: u32,
    ) -> Option<f32> {
        let index = index_lanes(self.candidates.len() as u32);
        let (improved, top) = triangle_lanes(edges, quads, self.toi, self.of, index, inside);
        if !improved {
            return None;
        }
        self.candidates.push(Candidate {
            collider: leaf,
            triangle: tri,
            normal: edges.normal(),
        });
        Some(top)
    }

    /// Casts a primitive (not a mesh) with parry, ray by ray; the new largest best
    /// time if any lane improved.
    ///
    /// A cylinder or a cone is cast by parry's GJK (`cast_ray` is
    /// `cast_ray_and_get_normal` without the normal for them), which costs some
    /// 15 000 instructions a hit: their normal is kept from this cast, and not
    /// asked again of a second cast once the winner is known (FIG. 14's tower
    /// spent 29 % of the bench's loop on those). It is the same normal: GJK's
    /// iterations do not depend on the cast's length limit, which only ends a
    /// cast early, and the second cast's limit is past the hit. Other primitives
    /// (balls, cuboids, capsules) have an analytic `cast_ray` of their own and
    /// keep it, with the normal asked afterwards (`hit_normal`).
    fn primitive(
        &mut self,
        rays: impl Iterator<Item = Ray>,
        node: &BvhNode,
        shape: &dyn parry3d::shape::Shape,
        pose: &Pose,
        leaf: u32,
    ) -> Option<f32> {
        let index = self.candidates.len() as u32;
        let mut improved = false;
        // The normals are kept for primitives only: sized when the first is met.
        if self.normal.len() < self.toi.len() {
            self.normal.resize(self.toi.len(), [Vector::ZERO; LANES]);
        }
        let support_map = shape.as_cylinder().is_some() || shape.as_cone().is_some();
        for (k, ray) in rays.enumerate() {
            let (q, lane) = (k / LANES, k % LANES);
            let (Some(toi), Some(of), Some(normal)) = (
                self.toi.get_mut(q),
                self.of.get_mut(q),
                self.normal.get_mut(q),
            ) else {
                break;
            };
            let best = toi[lane];
            // Rapier casts a shape only when the ray meets its broad-phase box
            // before the best hit so far; mirror that, since parry's GJK casts
            // (cylinders) can report hits a little outside the box.
            if fat_entry(node, ray.origin, inv_dir(ray.dir), 0.0) >= best {
                continue;
            }
            let hit = if support_map {
                shape
                    .cast_ray_and_get_normal(pose, &ray, best, true)
                    .map(|h| (h.time_of_impact, h.normal))
            } else {
                shape
                    .cast_ray(pose, &ray, best, true)
                    .map(|t| (t, Vector::ZERO))
            };
            if let Some((t, n)) = hit
                && t < best
            {
                toi[lane] = t;
                of[lane] = f32::from_bits(index);
                normal[lane] = n;
                improved = true;
            }
        }
        if !improved {
            return None;
        }
        self.candidates.push(Candidate {
            collider: leaf,
            triangle: NOT_A_TRIANGLE,
            normal: Vector::ZERO,
        });
        Some(self.bound())
    }

    /// The largest best time of impact: nothing entered after it can change a result.
    fn bound(&self) -> f32 {
        self.toi
            .iter()
            .fold(Vec4::NEG_INFINITY, |m, t| m.max(*t))
            .max_element()
    }
}

/// The sub-rays `quads` in the frame of a mesh at `pose` (parry's inverse transform,
/// ray by ray), into `local`.
fn in_frame<'a>(quads: &[RayQuad], pose: &Pose, local: &'a mut Vec<RayQuad>) -> &'a [RayQuad] {
    local.clear();
    local.extend(
        quads
            .iter()
            .map(|q| RayQuad::pack(&q.rays().map(|r| r.inverse_transform_by(pose)))),
    );
    local
}

impl Scratch {
    /// The buffer for sub-rays in a mesh's frame, and the traversal's best hits.
    fn parts(&mut self) -> (&mut Vec<RayQuad>, Best<'_>) {
        let Scratch {
            local,
            best_toi,
            best_of,
            best_normal,
            candidates,
            ..
        } = self;
        let best = Best {
            toi: best_toi,
            of: best_of,
            normal: best_normal,
            candidates,
        };
        (local, best)
    }

    /// Every lane of the bundle's quads at "nothing met before `max_toi`", no candidate.
    fn start(&mut self, bundle: &Bundle, max_toi: f32) {
        let quads = bundle.quads().len();
        self.best_toi.clear();
        self.best_toi.resize(quads, Vec4::splat(max_toi));
        // Lanes past the bundle's rays start at −∞: never improved, never the bound.
        for (q, quad) in self
            .best_toi
            .iter_mut()
            .enumerate()
            .skip(bundle.len() / LANES)
        {
            let real = bundle.len().saturating_sub(q * LANES);
            let mut lanes = quad.to_array();
            for t in lanes.iter_mut().skip(real) {
                *t = f32::NEG_INFINITY;
            }
            *quad = Vec4::from_array(lanes);
        }
        self.best_of.clear();
        self.best_of.resize(quads, index_lanes(u32::MAX));
        // Sized by `Best::primitive` if a primitive is met (most shots meet none).
        self.best_normal.clear();
        self.candidates.clear();
    }
}

/// Computes the lanes of the triangle waiting in `deferred`, if any, as they would
/// have been when it was met (the first candidate, against lanes still at the
/// maximum range), `frame` holding the sub-rays in its mesh's frame; lowers `bound`.
/// Kept out of line: the traversal's loop stays small, and this runs once a shot at most.
#[inline(never)]
fn materialize(
    best: &RefCell<Best<'_>>,
    deferred: &RefCell<Option<Deferred>>,
    bound: &Cell<f32>,
    frame: &[RayQuad],
) {
    let waiting = deferred.borrow_mut().take();
    if let Some(d) = waiting
        && let Some(top) = best
            .borrow_mut()
            .triangle(frame, &d.edges, true, d.leaf, d.triangle)
    {
        bound.set(bound.get().min(top));
    }
}

/// The candidate method (see the module docs). With `DEFER`, a cast whose every
/// sub-ray meets the interior of one triangle of a mesh, and
/// nothing before it, returns that triangle's [`PlaneHit`] and leaves `out` unwritten
/// (see `plane.rs`).
fn candidates<const DEFER: bool>(
    world: &World,
    bundle: &Bundle,
    max_toi: f32,
    scratch: &mut Scratch,
    out: &mut SubHits,
) -> Option<PlaneHit> {
    let (quads, central, reach) = (bundle.quads(), &bundle.central, bundle.reach);
    scratch.start(bundle, max_toi);
    let (local, best) = scratch.parts();
    let best = RefCell::new(best);
    let local = RefCell::new(local);
    let bound = Cell::new(max_toi);
    // The triangle whose lanes wait (see `plane.rs`).
    let deferred: RefCell<Option<Deferred>> = RefCell::new(None);
    let materialize = |frame: &[RayQuad]| materialize(&best, &deferred, &bound, frame);
    let qp = world.query_pipeline();
    let fat = FatRay::new(central, reach);
    let _ = qp.bvh.find_best(
        max_toi,
        |node: &BvhNode, _| fat.entry(node),
        |leaf, _| {
            let before = bound.get();
            let (obstacle, co) = world.leaf(leaf)?;
            let pose = co.position();
            // A triangle waiting from a moved mesh has its sub-rays in `local`, which
            // this leaf may overwrite: its lanes first.
            if DEFER && deferred.borrow().as_ref().is_some_and(|d| d.pose.is_some()) {
                materialize(&local.borrow());
            }
            // Only a mesh obstacle has a tree (`World` builds one for each).
            if let Some(wide) = world.wide_bvh(obstacle) {
                // Terrain and most meshes sit at the identity pose, where parry's
                // inverse transform returns the ray unchanged (up to the sign of a zero).
                let identity = *pose == Pose::IDENTITY;
                let mut local = local.borrow_mut();
                let (quads, lc): (&[RayQuad], Ray) = if identity {
                    (quads, *central)
                } else {
                    (
                        in_frame(quads, pose, &mut local),
                        central.inverse_transform_by(pose),
                    )
                };
                let lfat = FatRay::new(&lc, reach).lanes();
                wide.traverse(&lfat, bound.get(), |tri, tri_id| {
                    let [a, b, c] = *tri;
                    let crossing = beam_crossing(&lc, bundle.offset, bundle.tilt, a, b, c);
                    if crossing == Crossing::None {
                        return None;
                    }
                    let inside = crossing == Crossing::All;
                    let before = bound.get();
                    // Whether a triangle waits, and whether it is terrain's (at the identity).
                    let waiting = if DEFER {
                        deferred.borrow().as_ref().map(|d| d.pose.is_none())
                    } else {
                        None
                    };
                    if let Some(from_terrain) = waiting {
                        // A second triangle may reach a sub-ray: the first one's lanes
                        // first (a moved mesh's triangle waits only within its mesh).
                        materialize(if from_terrain { bundle.quads() } else { quads });
                    } else if DEFER
                        && inside
                        && best.borrow().candidates.is_empty()
                        && let Some(d) = Deferred::of(
                            &lc,
                            bundle.offset,
                            bundle.tilt,
                            max_toi,
                            tri,
                            (leaf, tri_id),
                            (!identity).then_some(*pose),
                        )
                    {
                        // Every lane would meet it within `near..=far`: prune against `far`.
                        bound.set(d.far.min(before));
                        *deferred.borrow_mut() = Some(d);
                        return (bound.get() < before).then_some(bound.get());
                    }
                    let edges = TriangleEdges::new(a, b, c);
                    if let Some(top) = best
                        .borrow_mut()
                        .triangle(quads, &edges, inside, leaf, tri_id)
                    {
                        bound.set(top);
                    }
                    (bound.get() < before).then_some(bound.get())
                });
            } else {
                if DEFER {
                    // Only terrain's (identity-pose) triangle can still wait here.
                    materialize(bundle.quads());
                }
                let node = qp.bvh.leaf_node(leaf)?;
                if let Some(top) =
                    best.borrow_mut()
                        .primitive(bundle.rays(), node, co.shape(), pose, leaf)
                {
                    bound.set(top);
                }
            }
            (bound.get() < before).then_some(bound.get())
        },
    );
    if let Some(d) = deferred.into_inner() {
        let (obstacle, _) = world.leaf(d.leaf)?;
        return Some(d.hit(obstacle));
    }
    scratch.write_hits(world, bundle, max_toi, out);
    None
}

impl Scratch {
    /// Writes into `out` the best hit of every lane found by the traversal: its
    /// obstacle, time and |cos i| (normals resolved once a candidate).
    fn write_hits(&mut self, world: &World, bundle: &Bundle, max_toi: f32, out: &mut SubHits) {
        let quads = bundle.quads();
        let Scratch {
            best_toi,
            best_of,
            best_normal,
            candidates,
            resolved,
            ..
        } = self;
        // Each candidate's obstacle and (for a triangle) world normal, once a shot:
        // footprints mostly land on one or two triangles.
        resolved.clear();
        let mut primitives = false;
        resolved.extend(candidates.iter().map(|c| {
            let Some((obstacle, co)) = world.leaf(c.collider) else {
                return (SubHits::MISS, None);
            };
            // The same normal as `mesh.triangle(i)`'s (b − a) × (c − a), bit for bit:
            // the tree holds the mesh's vertices unchanged.
            let normal = if c.triangle != NOT_A_TRIANGLE {
                Some(co.position().rotation * c.normal.normalize_or_zero())
            } else {
                primitives = true;
                None
            };
            (obstacle as u32, normal)
        }));
        let lanes = out
            .toi
            .as_chunks_mut::<LANES>()
            .0
            .iter_mut()
            .zip(out.cos.as_chunks_mut::<LANES>().0)
            .zip(out.obstacle.as_chunks_mut::<LANES>().0);
        let limit = Vec4::splat(max_toi);
        for (q, (((quad, toi), of), ((out_toi, out_cos), out_obstacle))) in quads
            .iter()
            .zip(best_toi.iter())
            .zip(best_of.iter())
            .zip(lanes)
            .enumerate()
        {
            // Gather each lane's candidate normal, then |n·d| four lanes at once (the
            // same products and sums, in glam's order, as `n.dot(d)` lane by lane).
            let of = of.to_array().map(f32::to_bits);
            let mut obstacle = [SubHits::MISS; LANES];
            let mut primitive_lanes = false;
            let [nx, ny, nz] = match resolved.get(of[0] as usize) {
                // Most quads lie on one triangle: one lookup, the normal splatted.
                Some(&(o, Some(v))) if of.iter().all(|&c| c == of[0]) => {
                    obstacle = [o; LANES];
                    [Vec4::splat(v.x), Vec4::splat(v.y), Vec4::splat(v.z)]
                }
                _ => {
                    let mut n = [[0.0f32; LANES]; 3];
                    for (lane, &c) in of.iter().enumerate() {
                        if let Some(&(o, normal)) = resolved.get(c as usize) {
                            obstacle[lane] = o;
                            match normal {
                                Some(v) => (n[0][lane], n[1][lane], n[2][lane]) = (v.x, v.y, v.z),
                                None => primitive_lanes = true,
                            }
                        }
                    }
                    n.map(Vec4::from_array)
                }
            };
            let cos = (nx * quad.dx + ny * quad.dy + nz * quad.dz).abs();
            // Parry's composite cast keeps a hit only strictly before max_toi.
            let kept = toi.cmplt(limit);
            *out_toi = Vec4::select(kept, *toi, Vec4::INFINITY).to_array();
            *out_cos = cos.to_array();
            // Every lane written: the hits were not reset to misses first. (A lane
            // select moves the index bits unchanged, as `index_lanes` does.)
            let miss = index_lanes(SubHits::MISS);
            let obstacles = Vec4::from_array(obstacle.map(f32::from_bits));
            *out_obstacle = Vec4::select(kept, obstacles, miss)
                .to_array()
                .map(f32::to_bits);
            if primitives && primitive_lanes {
                // A primitive's normal depends on where it is hit: ask parry, lane by lane.
                let rays = quad.rays();
                for lane in 0..LANES {
                    let c = of[lane] as usize;
                    let (Some(cand), Some(&(_, None))) = (candidates.get(c), resolved.get(c))
                    else {
                        continue;
                    };
                    let Some((_, co)) = world.leaf(cand.collider) else {
                        out_obstacle[lane] = SubHits::MISS;
                        continue;
                    };
                    let ray = rays[lane];
                    let shape = co.shape();
                    // A cylinder's or a cone's normal came with its hit (`Best::primitive`).
                    let n = if shape.as_cylinder().is_some() || shape.as_cone().is_some() {
                        best_normal.get(q).map_or(Vector::ZERO, |n| n[lane])
                    } else {
                        hit_normal(shape, co.position(), &ray, out_toi[lane])
                    };
                    out_cos[lane] = n.dot(ray.dir).abs();
                }
            }
        }
    }
}
