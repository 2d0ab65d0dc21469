//! The footprint of one shot: the sub-rays that sample it, their cast into the
//! world, and the adaptive refinement of the cells where the footprint straddles
//! a silhouette. What they meet becomes power and echoes in [`super::detect`].
//!
//! Each sample of the layout stands for a cell of the footprint disc (see
//! [`super::geometry::sub_ray_layout`]). A cell is *refined* — replaced by about
//! s² sub-samples that split its weight exactly — when a wire or mast may cross
//! it (tested against the capsule or cylinder axis, so a wire that slips between
//! the samples is still found; s = `refine_split`), and, more coarsely
//! (s = [`refine::REFINE_EDGE_SPLIT`]), when its sample disagrees with a neighbour's (hit
//! against miss, another obstacle, a depth step) or, near any other primitive,
//! with a probe on the footprint's rim. Everything
//! else keeps one sample per cell, so a footprint on open terrain costs what it
//! did. `docs/beam-model.md` ("Thin wires") gives the convergence this buys.

use std::cell::RefCell;

use glam::{Vec3A, Vec4};
use parry3d::query::Ray;

use super::geometry::BeamFrame;
use super::{Beam, Echo, EchoGroups, Footprint, FootprintHit, SubRay};
use crate::frames;
use crate::scene::Vec3;
use crate::world::World;
use crate::world::query::{
    Bundle, CastMethod, HitSpan, LANES, NearPrimitive, PlaneHit, RayQuad, SubHit, SubHits,
    cast_bundle, cast_bundle_or_plane, primitives_near,
};

mod refine;

use refine::DEPTH_STEP_M;
pub(super) use refine::Refinement;
pub use refine::{MAX_REFINE_SPLIT, REFINE_SPLIT};

/// Samples of the footprint disc as the bundle is built from them, one lane per
/// sample: place (u, v) on the unit disc, direction scale and power weight.
/// Sealed (padded to whole quads) before use: padding lanes have scale 0, so
/// their rays have a zero direction and hit nothing, and weight 0.
#[derive(Debug, Clone, Default)]
pub(super) struct SampleQuads {
    u: Vec<f32>,
    v: Vec<f32>,
    scale: Vec<f32>,
    weight: Vec<f64>,
    /// Samples (padding excluded).
    len: usize,
    /// Largest ρ of the samples (what bounds the bundle's spread).
    rho_max: f32,
}

impl SampleQuads {
    /// The samples `samples` of a beam of half-angle tangent `half_tan`, sealed.
    pub(super) fn new(samples: &[SubRay], half_tan: f64) -> SampleQuads {
        let mut q = SampleQuads::unsealed(samples, half_tan);
        q.seal();
        q
    }

    /// The samples without padding, to be appended to others with [`SampleQuads::extend`].
    pub(super) fn unsealed(samples: &[SubRay], half_tan: f64) -> SampleQuads {
        SampleQuads {
            u: samples.iter().map(|s| s.u as f32).collect(),
            v: samples.iter().map(|s| s.v as f32).collect(),
            // 1/|dir + tangential·tan(θ/2)| at radius ρ (the tangential offset is
            // ⟂ dir): fixed by the layout, so a shot needs no square root.
            scale: samples
                .iter()
                .map(|s| (1.0 / (1.0 + (s.rho * half_tan).powi(2)).sqrt()) as f32)
                .collect(),
            weight: samples.iter().map(|s| s.weight).collect(),
            len: samples.len(),
            rho_max: samples.iter().map(|s| s.rho as f32).fold(0.0, f32::max),
        }
    }

    pub(super) fn clear(&mut self) {
        self.u.clear();
        self.v.clear();
        self.scale.clear();
        self.weight.clear();
        self.len = 0;
        self.rho_max = 0.0;
    }

    /// Appends the samples of an unsealed `other` (to this unsealed set).
    pub(super) fn extend(&mut self, other: &SampleQuads) {
        let n = other.len;
        self.u.extend_from_slice(&other.u[..n]);
        self.v.extend_from_slice(&other.v[..n]);
        self.scale.extend_from_slice(&other.scale[..n]);
        self.weight.extend_from_slice(&other.weight[..n]);
        self.len += n;
        self.rho_max = self.rho_max.max(other.rho_max);
    }

    /// Pads the lanes to whole quads with inert samples.
    pub(super) fn seal(&mut self) {
        let lanes = self.len.div_ceil(LANES) * LANES;
        self.u.resize(lanes, 0.0);
        self.v.resize(lanes, 0.0);
        self.scale.resize(lanes, 0.0);
        self.weight.resize(lanes, 0.0);
    }

    pub(super) fn len(&self) -> usize {
        self.len
    }
}

/// Buffers reused from shot to shot (a shot allocates nothing once they have grown).
#[derive(Debug, Default)]
pub(super) struct Scratch {
    quads: Vec<RayQuad>,
    hits: SubHits,
    /// Per cell: 0 keep, 1 refine as an edge, 2 refine as a wire.
    flags: Vec<u8>,
    near: Vec<NearPrimitive>,
    probe_quads: Vec<RayQuad>,
    probe_hits: SubHits,
    fine_samples: SampleQuads,
    fine_quads: Vec<RayQuad>,
    fine_hits: SubHits,
}

/// The coarse cast of a shot: its bundle (hits in `Scratch::hits`) and how many of
/// its cells are flagged for refinement (in `Scratch::flags`).
struct Coarse {
    /// The shot's frame, for the refined cells' bundle.
    frame: BeamFrame,
    bundle: Bundle,
    flagged: usize,
    /// One pass over its hits (one obstacle? nearest, farthest).
    span: HitSpan,
}

thread_local! {
    static SCRATCH: RefCell<Scratch> = RefCell::default();
    static FOOTPRINT: RefCell<Footprint> = RefCell::default();
}

/// Runs `f` on this thread's footprint buffer (a shot allocates no footprint).
pub(super) fn with_footprint<R>(f: impl FnOnce(&mut Footprint) -> R) -> R {
    FOOTPRINT.with_borrow_mut(f)
}

impl Beam {
    /// The sub-rays of a beam from `origin` along unit `dir` (world, glam f32) and
    /// the bounds on their spread that the candidate cast relies on.
    pub fn sub_rays(&self, origin: &Vec3, dir: &Vec3) -> Bundle {
        self.bundle_of(&self.samples, &self.frame(origin, dir), Vec::new())
    }

    /// The frame of a shot from `origin` along `dir`.
    pub(super) fn frame(&self, origin: &Vec3, dir: &Vec3) -> BeamFrame {
        BeamFrame::new(origin, dir, 0.5 * self.sensor.aperture_m, self.half_tan)
    }

    /// The rays of `samples` for a shot of `frame`, packed in `quads` (cleared and
    /// reused).
    pub(super) fn bundle_of(
        &self,
        samples: &SampleQuads,
        frame: &BeamFrame,
        mut quads: Vec<RayQuad>,
    ) -> Bundle {
        let half_a = 0.5 * self.sensor.aperture_m;
        let half_tan = self.half_tan;
        let central = Ray::new(
            frames::to_glam(&frame.o),
            frames::to_glam(&frame.d).normalize(),
        );
        // The per-sub-ray arithmetic runs in f32 on SSE lanes around the f32 axis:
        // the offsets are millimetres, far above f32's resolution of them.
        let v3 = |v: &Vec3| Vec3A::from(frames::to_glam(v));
        let (o0, d0) = (Vec3A::from(central.origin), v3(&frame.d));
        let (ra, rb) = (v3(&frame.ra), v3(&frame.rb));
        let (ta, tb) = (v3(&frame.ta), v3(&frame.tb));
        let s = Vec4::splat;
        // Each axis component splatted once: the loop is four multiply-adds a lane.
        let [ox, oy, oz, rax, ray, raz, rbx, rby, rbz] =
            [o0.x, o0.y, o0.z, ra.x, ra.y, ra.z, rb.x, rb.y, rb.z].map(s);
        let [dx, dy, dz, tax, tay, taz, tbx, tby, tbz] =
            [d0.x, d0.y, d0.z, ta.x, ta.y, ta.z, tb.x, tb.y, tb.z].map(s);
        quads.clear();
        quads.reserve(samples.u.len() / LANES);
        // Whole quads as arrays: a zip of plain slice iterators, no chunk bookkeeping.
        let (us, vs, cs) = (
            samples.u.as_chunks::<LANES>().0,
            samples.v.as_chunks::<LANES>().0,
            samples.scale.as_chunks::<LANES>().0,
        );
        for ((u, v), c) in us.iter().zip(vs).zip(cs) {
            let (u, v, c) = (
                Vec4::from_array(*u),
                Vec4::from_array(*v),
                Vec4::from_array(*c),
            );
            // Origin offset radial, direction offset tangential: the skew rays'
            // envelope is the hyperboloid d(R) = √(a² + (Rθ)²). Lane by lane the
            // same operations in the same order as `o0 + ra·u + rb·v` on vectors.
            quads.push(RayQuad {
                ox: ox + rax * u + rbx * v,
                oy: oy + ray * u + rby * v,
                oz: oz + raz * u + rbz * v,
                // |dir + tangential·tanθ| is the same for every shot: no square root here.
                dx: (dx + tax * u + tbx * v) * c,
                dy: (dy + tay * u + tby * v) * c,
                dz: (dz + taz * u + tbz * v) * c,
            });
        }
        // The spreads from the layout, not measured ray by ray: origins lie within
        // a/2·ρ_max of the axis origin, and unit directions at angle atan(x),
        // x = ρ_max·tan(θ/2), within its chord 2·sin(atan(x)/2) ≤ x of the axis's;
        // f32 rounding of the sums adds a few steps of the largest coordinate (and
        // of 1 for the directions).
        let rho = f64::from(samples.rho_max);
        let rounding = 4.0 * f32::EPSILON * (o0.abs().max_element() + 1.0);
        let offset = (half_a * rho) as f32 + rounding;
        let tilt = (rho * half_tan) as f32 + 8.0 * f32::EPSILON;
        let max_toi = self.sensor.max_range_m as f32;
        Bundle::from_quads(quads, samples.len(), central, offset, tilt, max_toi)
    }

    /// Casts the beam from `origin` along `dir` without jitter or noise: the physics of one shot.
    pub fn cast(&self, world: &World, origin: &Vec3, dir: &Vec3) -> Echo {
        // One footprint buffer per thread, reused: a shot allocates no footprint.
        FOOTPRINT.with_borrow_mut(|footprint| {
            let mut groups = EchoGroups::default();
            let (sub_ray_hits, sub_rays) =
                self.echoes_into(world, origin, dir, footprint, &mut groups);
            self.echo_of_groups(world, groups, sub_ray_hits, sub_rays)
        })
    }

    /// What the footprint of a beam from `origin` along `dir` meets: every sample's
    /// hit, with the cells that straddle a silhouette refined.
    pub fn footprint(&self, world: &World, origin: &Vec3, dir: &Vec3) -> Footprint {
        // Room for every coarse cell at once: one allocation a shot, not one per doubling.
        let mut out = Footprint {
            hits: Vec::with_capacity(self.layout.len()),
            samples: 0,
        };
        self.footprint_into(world, origin, dir, &mut out);
        out
    }

    /// [`Beam::footprint`] into `out` (its buffer reused: no allocation per shot).
    pub fn footprint_into(&self, world: &World, origin: &Vec3, dir: &Vec3, out: &mut Footprint) {
        out.hits.clear();
        out.samples = 0;
        SCRATCH.with_borrow_mut(|scratch| self.footprint_with(world, origin, dir, scratch, out));
    }

    fn footprint_with(
        &self,
        world: &World,
        origin: &Vec3,
        dir: &Vec3,
        sc: &mut Scratch,
        out: &mut Footprint,
    ) {
        let coarse = self.coarse_cast(world, origin, dir, sc);
        self.finish_footprint(world, sc, coarse, out);
    }

    /// The echoes of a beam from `origin` along `dir` into `groups` (empty), with
    /// `footprint` as the buffer for the footprint when one is built; returns the
    /// sub-rays that hit and the samples cast.
    ///
    /// A footprint that needs no refinement and lies on one surface within one gate
    /// (most shots) is detected straight from the cast's lanes
    /// ([`Beam::lone_lanes`]); every other is built and grouped as
    /// [`Beam::footprint_into`] and [`Beam::echo_groups`] would. Both give the same
    /// echoes, bit for bit.
    pub(super) fn echoes_into(
        &self,
        world: &World,
        origin: &Vec3,
        dir: &Vec3,
        footprint: &mut Footprint,
        groups: &mut EchoGroups,
    ) -> (usize, usize) {
        footprint.hits.clear();
        footprint.samples = 0;
        SCRATCH.with_borrow_mut(|sc| {
            let max_toi = self.sensor.max_range_m as f32;
            let frame = self.frame(origin, dir);
            let bundle = self.bundle_of(&self.samples, &frame, std::mem::take(&mut sc.quads));
            if self.params.plane_shortcut && self.params.method == CastMethod::Candidates {
                // Most terrain shots: the footprint inside one triangle, integrated on
                // its plane with no lanes at all (`Beam::plane_echo`).
                if let Some(hit) = cast_bundle_or_plane(world, &bundle, max_toi, &mut sc.hits) {
                    if self.plane_is_final(world, &bundle, &hit, sc)
                        && let Some(echo) = self.plane_echo(world, &hit, &frame)
                    {
                        let n = bundle.len();
                        groups.push(echo);
                        sc.quads = bundle.into_quads();
                        return (n, n);
                    }
                    hit.write_hits(world, &bundle, max_toi, &mut sc.hits);
                }
            } else {
                cast_bundle(world, &bundle, max_toi, self.params.method, &mut sc.hits);
            }
            let coarse = self.coarse_flags(world, frame, bundle, sc);
            if coarse.flagged == 0
                && let Some(echo) = self.lone_lanes(
                    world,
                    &coarse.bundle,
                    &sc.hits,
                    &coarse.span,
                    &self.samples.weight,
                )
            {
                let n = coarse.bundle.len();
                groups.push(echo);
                sc.quads = coarse.bundle.into_quads();
                return (n, n);
            }
            self.finish_footprint(world, sc, coarse, footprint);
            self.echo_groups_into(world, footprint, groups);
            (footprint.hits.len(), footprint.samples)
        })
    }

    /// The coarse cast of the layout's samples into `sc.hits`, and the cells it
    /// flags for refinement in `sc.flags`.
    fn coarse_cast(&self, world: &World, origin: &Vec3, dir: &Vec3, sc: &mut Scratch) -> Coarse {
        let max_toi = self.sensor.max_range_m as f32;
        let frame = self.frame(origin, dir);
        let bundle = self.bundle_of(&self.samples, &frame, std::mem::take(&mut sc.quads));
        cast_bundle(world, &bundle, max_toi, self.params.method, &mut sc.hits);
        self.coarse_flags(world, frame, bundle, sc)
    }

    /// Whether the footprint of a plane hit is final as it is: every sub-ray's range
    /// within one gate and one depth step (by the hit's bounds), and no wire or solid
    /// near the beam that could flag a cell for refinement.
    fn plane_is_final(
        &self,
        world: &World,
        bundle: &Bundle,
        hit: &PlaneHit,
        sc: &mut Scratch,
    ) -> bool {
        let extent = hit.far() - hit.near();
        let refine = self.refinement.enabled();
        if !(f64::from(extent) <= self.params.range_gate_m && (!refine || extent <= DEPTH_STEP_M)) {
            return false;
        }
        if !refine || !world.has_primitives() {
            return true;
        }
        primitives_near(world, bundle, self.sensor.max_range_m as f32, &mut sc.near);
        sc.near.is_empty()
    }

    /// The cells of the coarse cast in `sc.hits` flagged for refinement (in `sc.flags`).
    fn coarse_flags(
        &self,
        world: &World,
        frame: BeamFrame,
        bundle: Bundle,
        sc: &mut Scratch,
    ) -> Coarse {
        sc.flags.clear();
        sc.flags.resize(self.layout.len(), 0);
        let span = sc.hits.span();
        let flagged =
            if self.refinement.enabled() && self.flag_cells(world, &frame, &bundle, &span, sc) {
                sc.flags.iter().filter(|&&f| f > 0).count()
            } else {
                0
            };
        Coarse {
            frame,
            bundle,
            flagged,
            span,
        }
    }

    /// The footprint of the `coarse` cast: its unflagged hits, and the refined cells
    /// cast and added.
    fn finish_footprint(
        &self,
        world: &World,
        sc: &mut Scratch,
        coarse: Coarse,
        out: &mut Footprint,
    ) {
        let Coarse {
            frame,
            bundle,
            flagged,
            ..
        } = coarse;
        let max_toi = self.sensor.max_range_m as f32;
        let method = self.params.method;
        let refine = &self.refinement;
        let mut samples = bundle.len() - flagged.min(bundle.len());
        push_hits(
            &bundle,
            &sc.hits,
            &self.samples.weight,
            &sc.flags,
            &mut out.hits,
        );
        if flagged > 0 {
            sc.fine_samples.clear();
            for (k, &level) in sc.flags.iter().enumerate().filter(|(_, f)| **f > 0) {
                if let Some(cell) = refine.cell(usize::from(level - 1), k) {
                    sc.fine_samples.extend(cell);
                }
            }
            sc.fine_samples.seal();
            let fine = self.bundle_of(&sc.fine_samples, &frame, std::mem::take(&mut sc.fine_quads));
            cast_bundle(world, &fine, max_toi, method, &mut sc.fine_hits);
            samples += fine.len();
            push_hits(
                &fine,
                &sc.fine_hits,
                &sc.fine_samples.weight,
                &[],
                &mut out.hits,
            );
            sc.fine_quads = fine.into_quads();
        }
        out.samples = samples;
        sc.quads = bundle.into_quads();
    }

    /// The footprint of sub-ray hits `hits` (one per ray of `rays`, in layout order,
    /// unrefined).
    pub fn footprint_of(&self, rays: &[Ray], hits: &[Option<SubHit>]) -> Footprint {
        let hits = rays
            .iter()
            .zip(hits)
            .zip(&self.layout)
            .filter_map(|((ray, h), s)| Some(hit_of(ray, h.as_ref()?, s.weight)))
            .collect();
        Footprint {
            hits,
            samples: self.layout.len(),
        }
    }
}

/// Appends to `out` the hits of the samples of `bundle` (cast into `hits`) whose
/// cell `skip` does not flag, each with its sample's weight: points from the
/// packed rays four at a time (`o + d·t` lane by lane, as `Ray::point_at`).
fn push_hits(
    bundle: &Bundle,
    hits: &SubHits,
    weight: &[f64],
    skip: &[u8],
    out: &mut Vec<FootprintHit>,
) {
    out.reserve(bundle.len());
    let (tois, coss, obstacles) = hits.padded();
    let lanes = tois
        .as_chunks::<LANES>()
        .0
        .iter()
        .zip(coss.as_chunks::<LANES>().0)
        .zip(obstacles.as_chunks::<LANES>().0)
        .zip(weight.as_chunks::<LANES>().0);
    for (q, (quad, (((toi, cos), obstacle), weight))) in
        bundle.quads().iter().zip(lanes).enumerate()
    {
        let t = Vec4::from_array(*toi);
        let [px, py, pz] = quad.points_at(t).map(|v| v.to_array());
        // Padding lanes are misses: no bound on the lane count is needed.
        for lane in 0..LANES {
            if obstacle[lane] == SubHits::MISS
                || (!skip.is_empty() && skip.get(q * LANES + lane).is_some_and(|&f| f > 0))
            {
                continue;
            }
            out.push(FootprintHit {
                weight: weight[lane],
                range_m: f64::from(toi[lane]),
                obstacle: obstacle[lane] as usize,
                cos_incidence: f64::from(cos[lane]),
                point: Vec3::new(px[lane].into(), py[lane].into(), pz[lane].into()),
            });
        }
    }
}

/// A sample's hit as the detector sees it.
fn hit_of(ray: &Ray, h: &SubHit, weight: f64) -> FootprintHit {
    FootprintHit {
        weight,
        range_m: h.toi as f64,
        obstacle: h.obstacle,
        cos_incidence: h.cos_incidence as f64,
        point: frames::from_glam(ray.point_at(h.toi)),
    }
}
