//! The footprint of one shot: the sub-rays that sample it and their cast into the
//! world. What they meet becomes power and echoes in [`super::detect`].

use parry3d::query::Ray;

use super::{Beam, Echo, Footprint, FootprintHit, geometry};
use crate::frames;
use crate::scene::Vec3;
use crate::world::World;
use crate::world::query::{Bundle, SubHit, cast_sub_rays};

impl Beam {
    /// The sub-rays of a beam from `origin` along unit `dir` (world, glam f32) and
    /// the bounds on their spread that the candidate cast relies on.
    pub fn sub_rays(&self, origin: &Vec3, dir: &Vec3) -> Bundle {
        let dir = dir.normalize();
        let (e1, e2) = geometry::perpendicular_basis(&dir);
        let half_a = 0.5 * self.sensor.aperture_m;
        let half_tan = (0.5 * self.sensor.divergence_rad).tan();
        let central = Ray::new(frames::to_glam(origin), frames::to_glam(&dir).normalize());
        // The per-sub-ray arithmetic runs in f32 on SSE vectors around the f32 axis:
        // the offsets are millimetres, far above f32's resolution of them.
        let v3 = |v: Vec3| glam::Vec3A::from(frames::to_glam(&v));
        let (o0, d0) = (glam::Vec3A::from(central.origin), v3(dir));
        let (ra, rb) = (v3(e1 * half_a), v3(e2 * half_a));
        let (ta, tb) = (v3(e2 * half_tan), v3(-e1 * half_tan));
        // Squared spreads: the square root of the largest is the largest root, exactly.
        let (mut offset_sq, mut tilt_sq) = (0.0f32, 0.0f32);
        let rays: Vec<Ray> = self
            .layout
            .iter()
            .zip(&self.dir_scale)
            .map(|(s, &scale)| {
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
            })
            .collect();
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
        let footprint = self.footprint(world, origin, dir);
        self.detect(world, &footprint)
    }

    /// What the footprint of a beam from `origin` along `dir` meets: every sub-ray's hit.
    pub fn footprint(&self, world: &World, origin: &Vec3, dir: &Vec3) -> Footprint {
        let mut hits = Vec::with_capacity(self.layout.len());
        let bundle = self.sub_rays(origin, dir);
        cast_sub_rays(
            world,
            &bundle,
            self.sensor.max_range_m as f32,
            self.params.method,
            &mut hits,
        );
        self.footprint_of(&bundle.rays, &hits)
    }

    /// The footprint of sub-ray hits `hits` (one per ray of `rays`, in layout order).
    pub fn footprint_of(&self, rays: &[Ray], hits: &[Option<SubHit>]) -> Footprint {
        let hits = rays
            .iter()
            .zip(hits)
            .zip(&self.layout)
            .filter_map(|((ray, h), s)| {
                let h = h.as_ref()?;
                Some(FootprintHit {
                    weight: s.weight,
                    range_m: h.toi as f64,
                    obstacle: h.obstacle,
                    cos_incidence: h.cos_incidence as f64,
                    point: frames::from_glam(ray.point_at(h.toi)),
                })
            })
            .collect();
        Footprint {
            hits,
            samples: self.layout.len(),
        }
    }
}
