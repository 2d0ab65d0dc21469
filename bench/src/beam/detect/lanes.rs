//! Power moments summed four lanes at a time: the one-surface footprint's sums
//! (sample k in lane k mod 4), on AVX as one f64 register per sum where the CPU
//! has it, else lane by lane.
//!
//! Bit-identity with the footprint path (`Beam::lone_sums`) lives here: each
//! AVX lane does [`LaneSums::add`]'s operations in its order (IEEE f64, no fused
//! multiply-add), so the sums are the same bits; `avx_quads_match_lane_sums` is
//! the check.

use glam::Vec4;

use super::{Moments, TINY, power_of};
use crate::beam::MIN_POWER_RANGE_M;
use crate::world::query::{LANES, RayQuad};

/// Power moments summed in four lanes (sample k in lane k mod 4), each lane's sums a
/// chain a quarter as long; the lanes are added pairwise at the end.
#[derive(Debug, Default, Clone, PartialEq)]
pub(super) struct LaneSums {
    energy: [f64; LANES],
    first: [f64; LANES],
    second: [f64; LANES],
    weight: [f64; LANES],
    point: [[f64; LANES]; 3],
}

/// The lanes of whole quads of one surface's hits, as the cast left them: rays,
/// times and |cos| of incidence (f32), footprint weights; the surface's
/// reflectivity, the reference's inverse and the base range of the moments.
pub(super) struct QuadHits<'a> {
    pub quads: &'a [RayQuad],
    pub toi: &'a [[f32; LANES]],
    pub cos: &'a [[f32; LANES]],
    pub weight: &'a [[f64; LANES]],
    pub rho: f64,
    pub inv_reference: f64,
    pub base: f64,
}

impl LaneSums {
    /// Adds one hit of power `x`, range `d` past the base, at `point`, of footprint
    /// weight `weight`, to `lane`.
    #[inline(always)]
    pub(super) fn add(&mut self, lane: usize, x: f64, d: f64, point: [f64; 3], weight: f64) {
        let l = x + TINY;
        let ld = l * d;
        self.energy[lane] += x;
        self.first[lane] += ld;
        self.second[lane] += ld * d;
        self.point[0][lane] += point[0] * l;
        self.point[1][lane] += point[1] * l;
        self.point[2][lane] += point[2] * l;
        self.weight[lane] += weight;
    }

    /// Adds every lane of whole quads: lane j of each quad to lane j, with the
    /// power of [`power_of`] and the point `o + d·t` in f32 (as the footprint
    /// stores it).
    #[inline]
    pub(super) fn add_quads(&mut self, hits: &QuadHits) {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx") {
            // SAFETY: the CPU has AVX (checked just above), all `avx::add_quads` needs.
            unsafe { avx::add_quads(self, hits) };
            return;
        }
        self.add_quads_by_lane(hits);
    }

    /// [`LaneSums::add_quads`] lane by lane (the x86-64 baseline, and the reference).
    pub(super) fn add_quads_by_lane(&mut self, hits: &QuadHits) {
        let lanes = hits.toi.iter().zip(hits.cos).zip(hits.weight);
        for (quad, ((t, c), w)) in hits.quads.iter().zip(lanes) {
            let p = quad
                .points_at(Vec4::from_array(*t))
                .map(|v| v.to_array().map(f64::from));
            for j in 0..LANES {
                let r = f64::from(t[j]);
                let x = power_of(w[j], f64::from(c[j]), r, hits.rho, hits.inv_reference);
                self.add(j, x, r - hits.base, [p[0][j], p[1][j], p[2][j]], w[j]);
            }
        }
    }

    /// The moments of `count` hits of `obstacle`, nearest and farthest `near`, `far`.
    pub(super) fn moments(&self, obstacle: usize, near: f64, far: f64, count: usize) -> Moments {
        let total = |v: &[f64; LANES]| (v[0] + v[1]) + (v[2] + v[3]);
        let [px, py, pz] = self.point.each_ref().map(total);
        Moments {
            obstacle,
            energy: total(&self.energy),
            first: total(&self.first),
            second: total(&self.second),
            point: crate::scene::Vec3::new(px, py, pz),
            weight: total(&self.weight),
            near,
            far,
            count: count as u32,
        }
    }
}

/// [`LaneSums::add_quads`] with each sum one 256-bit register of four f64 lanes.
#[cfg(target_arch = "x86_64")]
mod avx {
    use std::arch::x86_64::*;

    use super::{LaneSums, MIN_POWER_RANGE_M, QuadHits, TINY};

    /// See [`LaneSums::add_quads`].
    ///
    /// # Safety
    /// The CPU must have AVX.
    #[target_feature(enable = "avx")]
    pub(super) unsafe fn add_quads(sums: &mut LaneSums, hits: &QuadHits) {
        let load = |v: &[f64; 4]| unsafe { _mm256_loadu_pd(v.as_ptr()) };
        let store = |v: &mut [f64; 4], x: __m256d| unsafe { _mm256_storeu_pd(v.as_mut_ptr(), x) };
        let mut energy = load(&sums.energy);
        let mut first = load(&sums.first);
        let mut second = load(&sums.second);
        let mut weight = load(&sums.weight);
        let mut px = load(&sums.point[0]);
        let mut py = load(&sums.point[1]);
        let mut pz = load(&sums.point[2]);
        let s = |x: f64| _mm256_set1_pd(x);
        let (rho, inv_reference, base) = (s(hits.rho), s(hits.inv_reference), s(hits.base));
        let (min_range, zero, tiny) = (s(MIN_POWER_RANGE_M), _mm256_setzero_pd(), s(TINY));
        let lanes = hits.toi.iter().zip(hits.cos).zip(hits.weight);
        for (quad, ((t, c), w)) in hits.quads.iter().zip(lanes) {
            let t4 = glam::Vec4::from_array(*t);
            // The point in f32 (as the footprint stores it), then widened.
            let [qx, qy, qz] = quad.points_at(t4).map(|v| _mm256_cvtps_pd(v.into()));
            let r = _mm256_cvtps_pd(t4.into());
            let cos = _mm256_cvtps_pd(glam::Vec4::from_array(*c).into());
            let w = load(w);
            // power_of: ranges not above the minimum (and NaN) count as it; a power
            // not above zero (and NaN) is zero. Ordered comparisons, as `>` is.
            let rp = _mm256_blendv_pd(min_range, r, _mm256_cmp_pd::<_CMP_GT_OQ>(r, min_range));
            let num = _mm256_mul_pd(_mm256_mul_pd(_mm256_mul_pd(w, rho), cos), inv_reference);
            let x = _mm256_div_pd(num, _mm256_mul_pd(rp, rp));
            let x = _mm256_blendv_pd(zero, x, _mm256_cmp_pd::<_CMP_GT_OQ>(x, zero));
            // LaneSums::add.
            let d = _mm256_sub_pd(r, base);
            let l = _mm256_add_pd(x, tiny);
            let ld = _mm256_mul_pd(l, d);
            energy = _mm256_add_pd(energy, x);
            first = _mm256_add_pd(first, ld);
            second = _mm256_add_pd(second, _mm256_mul_pd(ld, d));
            px = _mm256_add_pd(px, _mm256_mul_pd(qx, l));
            py = _mm256_add_pd(py, _mm256_mul_pd(qy, l));
            pz = _mm256_add_pd(pz, _mm256_mul_pd(qz, l));
            weight = _mm256_add_pd(weight, w);
        }
        store(&mut sums.energy, energy);
        store(&mut sums.first, first);
        store(&mut sums.second, second);
        store(&mut sums.weight, weight);
        store(&mut sums.point[0], px);
        store(&mut sums.point[1], py);
        store(&mut sums.point[2], pz);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};

    /// The AVX sums are the lane-by-lane sums bit for bit, over random quads that
    /// include ranges below the power floor, zero and NaN cosines, and NaN times.
    #[test]
    fn avx_quads_match_lane_sums() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        for round in 0..200 {
            let n = rng.random_range(1..12);
            let mut v = |lo: f32, hi: f32| {
                Vec4::from_array(std::array::from_fn(|_| rng.random_range(lo..hi)))
            };
            let quads: Vec<RayQuad> = (0..n)
                .map(|_| RayQuad {
                    ox: v(-500.0, 500.0),
                    oy: v(-500.0, 500.0),
                    oz: v(-80.0, 0.0),
                    dx: v(-1.0, 1.0),
                    dy: v(-1.0, 1.0),
                    dz: v(-1.0, 1.0),
                })
                .collect();
            // Now and then a NaN, a zero or a range below the power floor.
            let mut special = |hi: f32| match rng.random_range(0..20) {
                0 => f32::NAN,
                1 => 0.0,
                2 => 1e-3,
                _ => rng.random_range(0.0..hi),
            };
            let toi: Vec<[f32; 4]> = (0..n)
                .map(|_| std::array::from_fn(|_| special(360.0)))
                .collect();
            let cos: Vec<[f32; 4]> = (0..n)
                .map(|_| std::array::from_fn(|_| special(1.0)))
                .collect();
            let weight: Vec<[f64; 4]> = (0..n)
                .map(|_| std::array::from_fn(|_| rng.random_range(0.0..0.05)))
                .collect();
            let hits = QuadHits {
                quads: &quads,
                toi: &toi,
                cos: &cos,
                weight: &weight,
                rho: rng.random_range(0.0..1.0),
                inv_reference: 1.0 / 7e-6,
                base: rng.random_range(0.0..360.0),
            };
            let (mut fast, mut reference) = (LaneSums::default(), LaneSums::default());
            fast.add_quads(&hits);
            reference.add_quads_by_lane(&hits);
            let bits = |s: &LaneSums| {
                [
                    s.energy, s.first, s.second, s.weight, s.point[0], s.point[1], s.point[2],
                ]
                .map(|a| a.map(f64::to_bits))
            };
            assert_eq!(bits(&fast), bits(&reference), "round {round}");
        }
    }
}
