//! The footprint of one shot: the sub-rays that sample it, their cast into the
//! world, and the adaptive refinement of the cells where the footprint straddles
//! a silhouette. What they meet becomes power and echoes in [`super::detect`].
//!
//! Each sample of the layout stands for a cell of the footprint disc (see
//! [`super::geometry::sub_ray_layout`]). A cell is *refined* — replaced by about
//! s² sub-samples that split its weight exactly — when a wire or mast may cross
//! it (tested against the capsule or cylinder axis, so a wire that slips between
//! the samples is still found; s = `refine_split`), and, more coarsely
//! (s = [`REFINE_EDGE_SPLIT`]), when its sample disagrees with a neighbour's (hit
//! against miss, another obstacle, a depth step) or, near any other primitive,
//! with a probe on the footprint's rim. Everything
//! else keeps one sample per cell, so a footprint on open terrain costs what it
//! did. `docs/beam-model.md` ("Thin wires") gives the convergence this buys.

use std::cell::RefCell;

use glam::Vec3A;
use parry3d::query::Ray;

use super::{Beam, Echo, Footprint, FootprintHit, SubRay, geometry};
use crate::frames;
use crate::scene::Vec3;
use crate::world::World;
use crate::world::query::{
    Bundle, NearPrimitive, NearShape, SubHit, cast_sub_rays, primitives_near, segment_distance,
};

/// Default refinement of a cell a wire or mast may cross: ≈ 6 × 6 sub-samples of
/// the 37-sample layout (ASSUMPTION, set by the convergence measured in
/// `tests/beam_convergence.rs`: 4 still passes it, 3 does not; layouts with more
/// samples split less, as s·√(37/n) rounded up).
pub const REFINE_SPLIT: usize = 6;
/// Refinement of a cell on an edge or a depth step: ≈ 4 × 4 sub-samples
/// (ASSUMPTION, measured the same way: edges pass with 3, fail with 2; a straight
/// edge averages its sampling error along its length, a wire does not). Capped
/// by `refine_split`.
pub const REFINE_EDGE_SPLIT: usize = 4;
/// Largest `refine_split` accepted (memory: the sub-samples are laid out once per beam).
pub const MAX_REFINE_SPLIT: usize = 32;
/// Neighbouring samples on the same obstacle whose ranges differ by more than this
/// straddle a depth step, metres (ASSUMPTION: the 1.5 m range gate, c·τ/2 of a
/// ~10 ns pulse: surfaces closer than that return one echo, whose power and
/// range the coarse samples already weigh to first order; well above the
/// ≈ 0.1–0.3 m a smooth surface spreads between neighbours at 80–85° incidence).
pub const DEPTH_STEP_M: f32 = 1.5;

/// The refinement of a layout: neighbours, cell sizes, sub-samples and rim probes.
#[derive(Debug, Clone, Default)]
pub(super) struct Refinement {
    /// Sub-samples per side at each level (edge, wire); 0 when refinement is off
    /// (or the layout is already fine).
    split: [usize; 2],
    /// Indices of each cell's neighbouring cells.
    neighbours: Vec<Vec<u32>>,
    /// Largest distance from a cell's sample to any point of the cell, unit disc.
    reach: Vec<f32>,
    /// Each cell's sub-samples at each level (weights sum to the cell's) and their
    /// direction scales.
    fine: [Vec<Vec<SubRay>>; 2],
    fine_scale: [Vec<Vec<f32>>; 2],
    /// Weightless samples on the footprint's rim, and the outer cells each borders.
    probes: Vec<SubRay>,
    probe_scale: Vec<f32>,
    probe_cells: Vec<(u32, u32)>,
}

/// 1/|dir + tangential·tan(θ/2)| of a sample at radius ρ (the tangential offset is ⟂ dir).
pub(super) fn dir_scale(rho: f64, half_tan: f64) -> f32 {
    (1.0 / (1.0 + (rho * half_tan).powi(2)).sqrt()) as f32
}

impl Refinement {
    /// The refinement of `layout` for a beam of half-angle tangent `half_tan`.
    pub(super) fn new(layout: &[SubRay], half_tan: f64, split: usize) -> Refinement {
        let n = layout.len().max(1);
        let scaled =
            |s: usize| (s.min(MAX_REFINE_SPLIT) as f64 * (37.0 / n as f64).sqrt()).ceil() as usize;
        let split = [scaled(split.min(REFINE_EDGE_SPLIT)), scaled(split)];
        if split[1] <= 1 {
            return Refinement::default();
        }
        // Sample spacing on the unit disc: the centre cell's diameter, 1/(K + ½).
        let spacing = layout.first().map_or(1.0, |c| 2.0 * c.rho_out);
        let neighbours = layout
            .iter()
            .enumerate()
            .map(|(i, a)| {
                layout
                    .iter()
                    .enumerate()
                    .filter(|&(j, b)| j != i && (a.u - b.u).hypot(a.v - b.v) < 1.6 * spacing)
                    .map(|(j, _)| j as u32)
                    .collect()
            })
            .collect();
        let reach = layout
            .iter()
            .map(|c| {
                let corners = [
                    (c.rho_in, c.phi_from),
                    (c.rho_in, c.phi_to),
                    (c.rho_out, c.phi_from),
                    (c.rho_out, c.phi_to),
                    (c.rho_out, 0.5 * (c.phi_from + c.phi_to)),
                ];
                let far = corners
                    .iter()
                    .map(|&(r, p)| (r * p.cos() - c.u).hypot(r * p.sin() - c.v))
                    .fold(0.0, f64::max);
                // The centre cell is a disc round its sample.
                let far = if c.rho_in == 0.0 { c.rho_out } else { far };
                (far * 1.05) as f32
            })
            .collect();
        let fine = split.map(|s| layout.iter().map(|c| c.refine(s)).collect::<Vec<_>>());
        let fine_scale = fine.each_ref().map(|level| {
            level
                .iter()
                .map(|f| f.iter().map(|s| dir_scale(s.rho, half_tan)).collect())
                .collect()
        });
        // Rim probes: the middle and the first corner of every outer cell.
        let outer: Vec<usize> = (0..layout.len())
            .filter(|&i| layout[i].rho_out > 0.999 && layout[i].rho_in > 0.0)
            .collect();
        let mut probes = Vec::new();
        let mut probe_cells = Vec::new();
        for (k, &i) in outer.iter().enumerate() {
            let c = &layout[i];
            let prev = outer[(k + outer.len() - 1) % outer.len()];
            for (phi, cells) in [
                (0.5 * (c.phi_from + c.phi_to), (i, i)),
                (c.phi_from, (i, prev)),
            ] {
                let rho = 0.995;
                probes.push(SubRay {
                    rho,
                    phi,
                    weight: 0.0,
                    u: rho * phi.cos(),
                    v: rho * phi.sin(),
                    rho_in: rho,
                    rho_out: rho,
                    phi_from: phi,
                    phi_to: phi,
                });
                probe_cells.push((cells.0 as u32, cells.1 as u32));
            }
        }
        let probe_scale = probes.iter().map(|s| dir_scale(s.rho, half_tan)).collect();
        Refinement {
            split,
            neighbours,
            reach,
            fine,
            fine_scale,
            probes,
            probe_scale,
            probe_cells,
        }
    }

    /// Whether any cell can be refined.
    pub(super) fn enabled(&self) -> bool {
        self.split[1] > 1
    }
}

/// Whether two samples' hits straddle a silhouette or a depth step.
fn differ(a: &Option<SubHit>, b: &Option<SubHit>) -> bool {
    match (a, b) {
        (None, None) => false,
        (Some(a), Some(b)) => a.obstacle != b.obstacle || (a.toi - b.toi).abs() > DEPTH_STEP_M,
        _ => true,
    }
}

/// Buffers reused from shot to shot (a shot allocates nothing once they have grown).
#[derive(Debug, Default)]
struct Scratch {
    rays: Vec<Ray>,
    hits: Vec<Option<SubHit>>,
    /// Per cell: 0 keep, 1 refine as an edge, 2 refine as a wire.
    flags: Vec<u8>,
    near: Vec<NearPrimitive>,
    probe_rays: Vec<Ray>,
    probe_hits: Vec<Option<SubHit>>,
    fine: Vec<SubRay>,
    fine_scale: Vec<f32>,
    fine_rays: Vec<Ray>,
    fine_hits: Vec<Option<SubHit>>,
}

thread_local! {
    static SCRATCH: RefCell<Scratch> = RefCell::default();
    static FOOTPRINT: RefCell<Footprint> = RefCell::default();
}

impl Beam {
    /// The sub-rays of a beam from `origin` along unit `dir` (world, glam f32) and
    /// the bounds on their spread that the candidate cast relies on.
    pub fn sub_rays(&self, origin: &Vec3, dir: &Vec3) -> Bundle {
        self.bundle_of(&self.layout, &self.dir_scale, origin, dir, Vec::new())
    }

    /// The rays of `samples` (direction scales `scales`) for a beam from `origin`
    /// along `dir`, built in `rays` (cleared and reused).
    fn bundle_of(
        &self,
        samples: &[SubRay],
        scales: &[f32],
        origin: &Vec3,
        dir: &Vec3,
        mut rays: Vec<Ray>,
    ) -> Bundle {
        let dir = dir.normalize();
        let (e1, e2) = geometry::perpendicular_basis(&dir);
        let half_a = 0.5 * self.sensor.aperture_m;
        let half_tan = (0.5 * self.sensor.divergence_rad).tan();
        let central = Ray::new(frames::to_glam(origin), frames::to_glam(&dir).normalize());
        // The per-sub-ray arithmetic runs in f32 on SSE vectors around the f32 axis:
        // the offsets are millimetres, far above f32's resolution of them.
        let v3 = |v: Vec3| Vec3A::from(frames::to_glam(&v));
        let (o0, d0) = (Vec3A::from(central.origin), v3(dir));
        let (ra, rb) = (v3(e1 * half_a), v3(e2 * half_a));
        let (ta, tb) = (v3(e2 * half_tan), v3(-e1 * half_tan));
        // Squared spreads: the square root of the largest is the largest root, exactly.
        let (mut offset_sq, mut tilt_sq) = (0.0f32, 0.0f32);
        rays.clear();
        rays.extend(samples.iter().zip(scales).map(|(s, &scale)| {
            let (u, v) = (s.u as f32, s.v as f32);
            // Origin offset radial, direction offset tangential: the skew rays'
            // envelope is the hyperboloid d(R) = √(a² + (Rθ)²).
            let o = o0 + ra * u + rb * v;
            // |dir + tangential·tanθ| is the same for every shot: no square root here.
            let d = (d0 + ta * u + tb * v) * scale;
            let ray = Ray::new(o.into(), d.into());
            offset_sq = offset_sq.max((ray.origin - central.origin).length_squared());
            tilt_sq = tilt_sq.max((ray.dir - central.dir).length_squared());
            ray
        }));
        let (offset, tilt) = (offset_sq.sqrt(), tilt_sq.sqrt());
        let max_toi = self.sensor.max_range_m as f32;
        // Slack for f32 rounding of the box tests (far above it at 360 m).
        let reach = (offset + max_toi * tilt) * 1.01 + 1e-3 + max_toi * 1e-6;
        Bundle {
            rays,
            central,
            reach,
            offset: offset * 1.01 + 1e-6,
            tilt: tilt * 1.01 + 1e-7,
        }
    }

    /// Casts the beam from `origin` along `dir` without jitter or noise: the physics of one shot.
    pub fn cast(&self, world: &World, origin: &Vec3, dir: &Vec3) -> Echo {
        // One footprint buffer per thread, reused: a shot allocates no footprint.
        FOOTPRINT.with_borrow_mut(|footprint| {
            self.footprint_into(world, origin, dir, footprint);
            self.detect(world, footprint)
        })
    }

    /// What the footprint of a beam from `origin` along `dir` meets: every sample's
    /// hit, with the cells that straddle a silhouette refined.
    pub fn footprint(&self, world: &World, origin: &Vec3, dir: &Vec3) -> Footprint {
        let mut out = Footprint::default();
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
        let max_toi = self.sensor.max_range_m as f32;
        let method = self.params.method;
        let bundle = self.bundle_of(
            &self.layout,
            &self.dir_scale,
            origin,
            dir,
            std::mem::take(&mut sc.rays),
        );
        cast_sub_rays(world, &bundle, max_toi, method, &mut sc.hits);
        let refine = &self.refinement;
        sc.flags.clear();
        sc.flags.resize(self.layout.len(), 0);
        if refine.enabled() {
            self.flag_cells(world, origin, dir, &bundle, sc);
        }
        let mut samples = 0;
        for (k, ((ray, hit), s)) in bundle
            .rays
            .iter()
            .zip(&sc.hits)
            .zip(&self.layout)
            .enumerate()
        {
            if sc.flags.get(k).is_some_and(|&f| f > 0) {
                continue;
            }
            samples += 1;
            if let Some(h) = hit {
                out.hits.push(hit_of(ray, h, s.weight));
            }
        }
        if sc.flags.iter().any(|&f| f > 0) {
            sc.fine.clear();
            sc.fine_scale.clear();
            for (k, &level) in sc.flags.iter().enumerate().filter(|(_, f)| **f > 0) {
                let level = usize::from(level - 1);
                if let (Some(f), Some(s)) =
                    (refine.fine[level].get(k), refine.fine_scale[level].get(k))
                {
                    sc.fine.extend_from_slice(f);
                    sc.fine_scale.extend_from_slice(s);
                }
            }
            let fine = self.bundle_of(
                &sc.fine,
                &sc.fine_scale,
                origin,
                dir,
                std::mem::take(&mut sc.fine_rays),
            );
            cast_sub_rays(world, &fine, max_toi, method, &mut sc.fine_hits);
            samples += fine.rays.len();
            for ((ray, hit), s) in fine.rays.iter().zip(&sc.fine_hits).zip(&sc.fine) {
                if let Some(h) = hit {
                    out.hits.push(hit_of(ray, h, s.weight));
                }
            }
            sc.fine_rays = fine.rays;
        }
        out.samples = samples;
        sc.rays = bundle.rays;
    }

    /// Marks in `sc.flags` the cells of the coarse cast `sc.hits` to refine.
    fn flag_cells(
        &self,
        world: &World,
        origin: &Vec3,
        dir: &Vec3,
        bundle: &Bundle,
        sc: &mut Scratch,
    ) {
        let refine = &self.refinement;
        let max_toi = self.sensor.max_range_m as f32;
        // Most footprints lie on one surface: every sample on one obstacle within
        // one depth step needs no neighbour comparison.
        let uniform = match sc.hits.first() {
            Some(Some(first)) => {
                let (mut lo, mut hi) = (first.toi, first.toi);
                sc.hits.iter().all(|h| {
                    h.is_some_and(|h| {
                        (lo, hi) = (lo.min(h.toi), hi.max(h.toi));
                        h.obstacle == first.obstacle
                    })
                }) && hi - lo <= DEPTH_STEP_M
            }
            Some(None) => sc.hits.iter().all(Option::is_none),
            None => true,
        };
        for (k, nbs) in refine.neighbours.iter().enumerate().filter(|_| !uniform) {
            let Some(h) = sc.hits.get(k) else { continue };
            if nbs
                .iter()
                .any(|&j| sc.hits.get(j as usize).is_some_and(|g| differ(h, g)))
                && let Some(f) = sc.flags.get_mut(k)
            {
                *f = (*f).max(1);
            }
        }
        primitives_near(world, bundle, max_toi, &mut sc.near);
        let half_a = 0.5 * self.sensor.aperture_m as f32;
        let half_tan = (0.5 * self.sensor.divergence_rad).tan() as f32;
        let mut solid = false;
        for p in &sc.near {
            let NearShape::Segment {
                a,
                b,
                radius,
                flat_ends,
            } = p.shape
            else {
                solid = true;
                continue;
            };
            let (a, b) = (Vec3A::from(a), Vec3A::from(b));
            let length = (b - a).length();
            for ((ray, &cell_reach), flag) in bundle
                .rays
                .iter()
                .zip(&refine.reach)
                .zip(sc.flags.iter_mut())
            {
                let (o, d) = (Vec3A::from(ray.origin), Vec3A::from(ray.dir));
                let (dist, s, t) = segment_distance(o, o + d * max_toi, a, b);
                if dist.is_nan() {
                    continue;
                }
                // The cell's rays lie within cell_reach·(footprint radius) of its
                // sample's ray near the closest approach (with a margin beyond it).
                let range = (s * max_toi * 1.1 + 1.0).min(max_toi);
                let spread = cell_reach * (half_a * half_a + (range * half_tan).powi(2)).sqrt();
                let spread = spread * 1.05 + 1e-4;
                let touches = dist <= radius + spread;
                let end_gap = t.min(1.0 - t) * length;
                let inside = dist + spread <= radius && (!flat_ends || end_gap > spread);
                if touches && !inside {
                    *flag = 2;
                }
            }
        }
        if solid && !refine.probes.is_empty() {
            let probes = self.bundle_of(
                &refine.probes,
                &refine.probe_scale,
                origin,
                dir,
                std::mem::take(&mut sc.probe_rays),
            );
            cast_sub_rays(
                world,
                &probes,
                max_toi,
                self.params.method,
                &mut sc.probe_hits,
            );
            for (h, &(c1, c2)) in sc.probe_hits.iter().zip(&refine.probe_cells) {
                for c in [c1, c2] {
                    let c = c as usize;
                    if sc.hits.get(c).is_some_and(|g| differ(h, g))
                        && let Some(f) = sc.flags.get_mut(c)
                    {
                        *f = (*f).max(1);
                    }
                }
            }
            sc.probe_rays = probes.rays;
        }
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
