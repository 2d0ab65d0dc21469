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

use glam::Vec3A;
use parry3d::query::Ray;

use super::{Beam, Echo, Footprint, FootprintHit, SubRay, geometry};
use crate::frames;
use crate::scene::Vec3;
use crate::world::World;
use crate::world::query::{Bundle, NearPrimitive, SubHit, cast_sub_rays};

mod refine;

pub(super) use refine::Refinement;
pub use refine::{MAX_REFINE_SPLIT, REFINE_SPLIT};

/// Buffers reused from shot to shot (a shot allocates nothing once they have grown).
#[derive(Debug, Default)]
pub(super) struct Scratch {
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
            // A plain comparison (one `maxss`) instead of `f32::max`'s NaN handling,
            // which was a three-instruction chain through the loop. Same value: a NaN
            // is skipped either way (and a NaN ray is refused by the cast anyway).
            let (o2, d2) = (
                (ray.origin - central.origin).length_squared(),
                (ray.dir - central.dir).length_squared(),
            );
            if o2 > offset_sq {
                offset_sq = o2;
            }
            if d2 > tilt_sq {
                tilt_sq = d2;
            }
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
        // Room for every hit up front: the pushes below never reallocate.
        out.hits.reserve(bundle.rays.len());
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
                if let Some((f, s)) = refine.cell(level, k) {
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
            out.hits.reserve(fine.rays.len());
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
