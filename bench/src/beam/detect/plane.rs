//! The echo of a footprint that lies wholly inside one triangle, integrated on its
//! plane: every sample's time, power and point in closed form (f64), summed four
//! lanes at a time, with no sub-ray cast, no hit lanes and no footprint written.
//!
//! It is the sampled model itself, evaluated exactly on the plane instead of
//! through parry's f32 ray–triangle arithmetic: sample k's ray (origin
//! o + r_a·u + r_b·v, unit direction c·(d + t_a·u + t_b·v), as `Beam::bundle_of`
//! builds it) meets the plane n·x = n·p at t = (n·(p − o) − n·(r_a·u + r_b·v)) /
//! (c·(n·d + n·(t_a·u + t_b·v))), with |cos i| the denominator's magnitude. The
//! echo differs from the sampled one only by the f32 rounding of the latter
//! (micrometres to a millimetre in range: `tests/beam_plane.rs`).
//!
//! Each lane does the same IEEE operations in the same order with and without AVX
//! (no fused multiply-add), so the sums are the same bits on every x86-64.

use super::{Moments, TINY};
use crate::beam::geometry::BeamFrame;
use crate::beam::{MIN_POWER_RANGE_M, SubRay};
use crate::world::query::LANES;

/// The layout's samples as the plane integral reads them, four to a quad (f64):
/// place (u, v) on the unit disc, direction scale c, power weight w, and 1 for a
/// sample, 0 for padding (padding is a weightless copy of the first sample, so its
/// time is the base range: it moves no nearest or farthest range).
#[derive(Debug, Clone, Default)]
pub(in crate::beam) struct PlaneSamples {
    quads: Vec<SampleQuad>,
    len: usize,
}

#[derive(Debug, Clone, Copy, Default)]
struct SampleQuad {
    u: [f64; LANES],
    v: [f64; LANES],
    c: [f64; LANES],
    w: [f64; LANES],
    live: [f64; LANES],
}

impl PlaneSamples {
    /// The samples of `layout` for a beam of half-angle tangent `half_tan`.
    pub(in crate::beam) fn new(layout: &[SubRay], half_tan: f64) -> PlaneSamples {
        let scale = |s: &SubRay| 1.0 / (1.0 + (s.rho * half_tan).powi(2)).sqrt();
        let (u0, v0, c0) = layout
            .first()
            .map_or((0.0, 0.0, 1.0), |s| (s.u, s.v, scale(s)));
        let mut quads = vec![
            SampleQuad {
                u: [u0; LANES],
                v: [v0; LANES],
                c: [c0; LANES],
                w: [0.0; LANES],
                live: [0.0; LANES],
            };
            layout.len().div_ceil(LANES)
        ];
        for (k, s) in layout.iter().enumerate() {
            let (q, j) = (&mut quads[k / LANES], k % LANES);
            q.u[j] = s.u;
            q.v[j] = s.v;
            q.c[j] = scale(s);
            q.w[j] = s.weight;
            q.live[j] = 1.0;
        }
        PlaneSamples {
            quads,
            len: layout.len(),
        }
    }

    /// Samples (padding excluded).
    pub(in crate::beam) fn len(&self) -> usize {
        self.len
    }
}

/// A shot against a plane, in the numbers every sample needs (see the module docs):
/// n·(p − o), n·d, n·r_a, n·r_b, n·t_a, n·t_b; the reflectivity over the reference
/// power, and the range the moments are taken against.
#[derive(Debug, Clone, Copy)]
pub(super) struct PlaneShot {
    pub num: f64,
    pub den: f64,
    pub n_ra: f64,
    pub n_rb: f64,
    pub n_ta: f64,
    pub n_tb: f64,
    pub rho_per_reference: f64,
    pub base: f64,
}

/// The lane sums of the plane integral (sample k in lane k mod 4).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub(super) struct PlaneSums {
    energy: [f64; LANES],
    first: [f64; LANES],
    second: [f64; LANES],
    weight: [f64; LANES],
    /// Σ l, Σ l·u, Σ l·v, Σ l·c·t, Σ l·c·t·u, Σ l·c·t·v: the mean point's parts.
    l: [f64; LANES],
    lu: [f64; LANES],
    lv: [f64; LANES],
    lt: [f64; LANES],
    ltu: [f64; LANES],
    ltv: [f64; LANES],
    near: [f64; LANES],
    far: [f64; LANES],
}

impl PlaneShot {
    /// Sample 0's time on the plane (the base range the moments are taken against,
    /// as the sampled path takes them against the first sample's).
    pub(super) fn time_of_first(&self, samples: &PlaneSamples) -> f64 {
        let Some(q) = samples.quads.first() else {
            return self.num / self.den;
        };
        let alpha = q.u[0] * self.n_ra + q.v[0] * self.n_rb;
        let beta = q.u[0] * self.n_ta + q.v[0] * self.n_tb;
        (self.num - alpha) / (q.c[0] * (self.den + beta))
    }

    /// The lane sums over `samples`, on AVX where the CPU has it (the same bits).
    pub(super) fn sums(&self, samples: &PlaneSamples) -> PlaneSums {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx") {
            // SAFETY: the CPU has AVX (checked just above), all `sums_avx` needs.
            return unsafe { self.sums_avx(samples) };
        }
        self.sums_baseline(samples)
    }

    /// [`PlaneShot::sums`] with AVX: the same code, vectorised four f64 lanes wide.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx")]
    unsafe fn sums_avx(&self, samples: &PlaneSamples) -> PlaneSums {
        self.sums_body(samples)
    }

    /// [`PlaneShot::sums`] on the x86-64 baseline (and the reference of the AVX form).
    pub(super) fn sums_baseline(&self, samples: &PlaneSamples) -> PlaneSums {
        self.sums_body(samples)
    }

    #[inline(always)]
    fn sums_body(&self, samples: &PlaneSamples) -> PlaneSums {
        // Accumulators as locals, one register each (a struct's fields stay in memory).
        let zero = [0.0; LANES];
        let (mut energy, mut first, mut second, mut weight) = (zero, zero, zero, zero);
        let (mut sl, mut slu, mut slv, mut slt, mut sltu, mut sltv) =
            (zero, zero, zero, zero, zero, zero);
        let (mut near, mut far) = ([f64::INFINITY; LANES], [f64::NEG_INFINITY; LANES]);
        for q in &samples.quads {
            for j in 0..LANES {
                let (u, v, c, w) = (q.u[j], q.v[j], q.c[j], q.w[j]);
                let alpha = u * self.n_ra + v * self.n_rb;
                let beta = u * self.n_ta + v * self.n_tb;
                let den = c * (self.den + beta);
                let t = (self.num - alpha) / den;
                // |cos i| = |n·d_k|; the power law as `power_of` has it.
                let cos = den.abs();
                let rp = if t > MIN_POWER_RANGE_M {
                    t
                } else {
                    MIN_POWER_RANGE_M
                };
                let x = w * self.rho_per_reference * cos / (rp * rp);
                let x = if x > 0.0 { x } else { 0.0 };
                let l = (x + TINY) * q.live[j];
                let d = t - self.base;
                let ld = l * d;
                energy[j] += x;
                first[j] += ld;
                second[j] += ld * d;
                weight[j] += w;
                sl[j] += l;
                slu[j] += l * u;
                slv[j] += l * v;
                let lct = l * c * t;
                slt[j] += lct;
                sltu[j] += lct * u;
                sltv[j] += lct * v;
                near[j] = if d < near[j] { d } else { near[j] };
                far[j] = if d > far[j] { d } else { far[j] };
            }
        }
        PlaneSums {
            energy,
            first,
            second,
            weight,
            l: sl,
            lu: slu,
            lv: slv,
            lt: slt,
            ltu: sltu,
            ltv: sltv,
            near,
            far,
        }
    }
}

impl PlaneSums {
    /// The moments of the `count` samples of `obstacle` (mean point from `frame`).
    pub(super) fn moments(&self, obstacle: usize, count: usize, frame: &BeamFrame) -> Moments {
        let total = |v: &[f64; LANES]| (v[0] + v[1]) + (v[2] + v[3]);
        let lowest = |v: &[f64; LANES]| v.iter().copied().fold(f64::INFINITY, f64::min);
        let highest = |v: &[f64; LANES]| v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        // Σ l·(o + r_a·u + r_b·v + c·t·(d + t_a·u + t_b·v)).
        let point = frame.o * total(&self.l)
            + frame.ra * total(&self.lu)
            + frame.rb * total(&self.lv)
            + frame.d * total(&self.lt)
            + frame.ta * total(&self.ltu)
            + frame.tb * total(&self.ltv);
        Moments {
            obstacle,
            energy: total(&self.energy),
            first: total(&self.first),
            second: total(&self.second),
            point,
            weight: total(&self.weight),
            near: lowest(&self.near),
            far: highest(&self.far),
            count: count as u32,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::beam::geometry::sub_ray_layout;
    use crate::scene::Vec3;

    /// The AVX lanes and the baseline's give the same bits, on planes met head-on,
    /// at grazing incidence, dark and bright, near (inside the 1 m power floor) and far.
    #[test]
    fn avx_plane_sums_match_the_baseline() {
        let samples = PlaneSamples::new(&sub_ray_layout(37), 2.5e-4);
        assert_eq!(samples.len(), 37);
        for (k, (num, den)) in [(300.0, 1.0), (52.0, 0.17), (0.4, 0.9), (120.0, -0.05)]
            .into_iter()
            .enumerate()
        {
            let shot = PlaneShot {
                num,
                den,
                n_ra: 1e-3 * k as f64,
                n_rb: -2e-3,
                n_ta: 2e-4,
                n_tb: -1e-4 * k as f64,
                rho_per_reference: [0.0, 0.3, 0.9, 0.05][k],
                base: num / den,
            };
            let a = shot.sums(&samples);
            let b = shot.sums_baseline(&samples);
            let bits = |s: &PlaneSums| {
                [
                    s.energy, s.first, s.second, s.weight, s.l, s.lu, s.lv, s.lt, s.ltu, s.ltv,
                    s.near, s.far,
                ]
                .map(|v| v.map(f64::to_bits))
            };
            assert_eq!(bits(&a), bits(&b), "plane {k}");
            // Padding moves nothing: the weights sum to the layout's.
            let total: f64 = sub_ray_layout(37).iter().map(|s| s.weight).sum();
            let m = a.moments(
                0,
                37,
                &BeamFrame {
                    o: Vec3::zeros(),
                    ra: Vec3::zeros(),
                    rb: Vec3::zeros(),
                    d: Vec3::x(),
                    ta: Vec3::zeros(),
                    tb: Vec3::zeros(),
                },
            );
            assert!((m.weight - total).abs() < 1e-12, "plane {k}: {}", m.weight);
            assert!(m.near <= 0.0 && m.far >= 0.0, "plane {k}: {m:?}");
        }
    }
}
