//! The bundle-versus-triangle tests of the candidate cast: a conservative
//! Plücker pre-test that rejects a triangle for the whole bundle at once, and
//! parry's ray–triangle arithmetic run on four sub-rays per SSE register.
//!
//! Kept apart from the traversal because bit-identity with parry lives here:
//! `four_lanes_match_parry_bit_for_bit` is the proof, next to the code it checks.

use glam::{BVec4A, Vec4};
use parry3d::math::Vector;
use parry3d::query::Ray;

/// Sub-rays per SIMD group: glam's `Vec4` is one SSE2 register on x86-64 (the
/// baseline CI builds for), so four lanes need no target features.
pub const LANES: usize = 4;

/// Four sub-rays side by side (structure of arrays) for the 4-wide triangle test:
/// origins `o` and directions `d`, one ray per lane.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RayQuad {
    /// Origins, x of each lane.
    pub ox: Vec4,
    /// Origins, y.
    pub oy: Vec4,
    /// Origins, z.
    pub oz: Vec4,
    /// Directions, x.
    pub dx: Vec4,
    /// Directions, y.
    pub dy: Vec4,
    /// Directions, z.
    pub dz: Vec4,
}

impl RayQuad {
    /// The points `o + d·t` of the four rays at times `t`, lane by lane (the operations
    /// of `Ray::point_at`), as x, y and z lanes.
    #[inline(always)]
    pub fn points_at(&self, t: Vec4) -> [Vec4; 3] {
        [
            self.ox + self.dx * t,
            self.oy + self.dy * t,
            self.oz + self.dz * t,
        ]
    }

    /// Packs up to four rays; missing lanes get a zero direction, which the
    /// triangle test rejects (`n·d = 0`), and their best time stays −∞ besides.
    pub fn pack(rays: &[Ray]) -> Self {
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

    /// The four lanes as rays (bit for bit what was packed).
    #[inline]
    pub fn rays(&self) -> [Ray; LANES] {
        let [ox, oy, oz, dx, dy, dz] =
            [self.ox, self.oy, self.oz, self.dx, self.dy, self.dz].map(|v| v.to_array());
        std::array::from_fn(|k| {
            Ray::new(
                Vector::new(ox[k], oy[k], oz[k]),
                Vector::new(dx[k], dy[k], dz[k]),
            )
        })
    }
}

/// Where a bundle's lines can cross a triangle, as far as its edges tell.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Crossing {
    /// No line of the bundle crosses the triangle.
    None,
    /// Every line crosses its interior (away from every edge).
    All,
    /// Some lines may cross it: test each.
    Some,
}

/// Classifies the bundle against a triangle: [`Crossing::None`] when two of its
/// edges see every sub-ray line on opposite sides, [`Crossing::All`] when all three
/// see every line on the same side.
///
/// The side of a line (o, d) relative to edge e = b − a is s = d·(e × (a − o)); for
/// a sub-ray (o + δo, d + δd) with |d + δd| = 1 it moves by at most
/// |δd|·|e × (a − o)| + |e|·|δo|. Where |s| exceeds that bound (with slack for
/// rounding) the side is the same for every sub-ray; a line crosses the triangle
/// if and only if all three sides agree.
#[inline(always)]
pub(super) fn beam_crossing(
    axis: &Ray,
    offset: f32,
    tilt: f32,
    a: Vector,
    b: Vector,
    c: Vector,
) -> Crossing {
    // The three edges (a→b, b→c, c→a) side by side in SSE lanes (the fourth lane
    // repeats the first): per lane the operations of `e.cross(p − o)`, `d·ep` and
    // the lengths in glam's order, so each side is what the scalar form gives.
    let lanes = |x: [f32; 3]| Vec4::new(x[0], x[1], x[2], x[0]);
    let (o, d) = (axis.origin, axis.dir);
    let (px, py, pz) = (
        lanes([a.x, b.x, c.x]),
        lanes([a.y, b.y, c.y]),
        lanes([a.z, b.z, c.z]),
    );
    let (qx, qy, qz) = (
        lanes([b.x, c.x, a.x]),
        lanes([b.y, c.y, a.y]),
        lanes([b.z, c.z, a.z]),
    );
    let (ex, ey, ez) = (qx - px, qy - py, qz - pz);
    let s = Vec4::splat;
    let (rx, ry, rz) = (px - s(o.x), py - s(o.y), pz - s(o.z));
    let (cx, cy, cz) = (ey * rz - ry * ez, ez * rx - rz * ex, ex * ry - rx * ey);
    let side = s(d.x) * cx + s(d.y) * cy + s(d.z) * cz;
    let len_ep = (cx * cx + cy * cy + cz * cz).sqrt();
    let len_e = (ex * ex + ey * ey + ez * ez).sqrt();
    let bound = (s(tilt) * len_ep + len_e * s(offset)) * s(1.01) + s(1e-5) * (len_ep + len_e);
    let (above, below) = (
        side.cmpgt(bound).bitmask() & 0b111,
        side.cmplt(-bound).bitmask() & 0b111,
    );
    if above != 0 && below != 0 {
        // Two edges see every line on opposite sides.
        Crossing::None
    } else if above == 0b111 || below == 0b111 {
        Crossing::All
    } else {
        Crossing::Some
    }
}

/// A triangle as parry's ray test reads it: corner `a`, the edges `ab` and `ac`
/// from it, and their cross product `n` (unnormalised), computed once a triangle.
#[derive(Debug, Clone, Copy)]
pub(super) struct TriangleEdges {
    a: Vector,
    ab: Vector,
    ac: Vector,
    n: Vector,
}

impl TriangleEdges {
    /// The unnormalised normal `(b − a) × (c − a)`.
    pub(super) fn normal(&self) -> Vector {
        self.n
    }

    /// The edges of triangle (a, b, c), in parry's operations.
    #[inline(always)]
    pub(super) fn new(a: Vector, b: Vector, c: Vector) -> Self {
        let (ab, ac) = (b - a, c - a);
        TriangleEdges {
            a,
            ab,
            ac,
            n: ab.cross(ac),
        }
    }
}

/// Parry 0.31's `local_ray_intersection_with_triangle` (time of impact only) for
/// four sub-rays at once, with the triangle's edges and normal precomputed.
///
/// Each lane performs parry's operations in parry's order (glam's `dot` and
/// `cross` spelled out), and SSE lanes round exactly like scalar f32, so each
/// lane's time of impact is bit-identical to parry's; parry's early returns
/// become masks, written as the same comparisons so NaNs fall the same way.
/// Returns the lanes that hit strictly before `best` and their times. With
/// `inside` (every line crosses the triangle's interior, [`Crossing::All`])
/// the barycentric test is skipped: parry's would pass for every lane.
#[inline(always)]
pub(super) fn quad_triangle_toi(
    tri: &TriangleEdges,
    q: &RayQuad,
    best: Vec4,
    inside: bool,
) -> (BVec4A, Vec4) {
    let TriangleEdges { a, ab, ac, n } = *tri;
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
    let behind = t.cmplt(zero);
    let outside = if inside {
        BVec4A::FALSE
    } else {
        // e = −(dir × ap)
        let ex = -(q.dy * apz - apy * q.dz);
        let ey = -(q.dz * apx - apz * q.dx);
        let ez = -(q.dx * apy - apx * q.dy);
        let ac_e = s(ac.x) * ex + s(ac.y) * ey + s(ac.z) * ez;
        let ab_e = s(ab.x) * ex + s(ab.y) * ey + s(ab.z) * ez;
        let v = Vec4::select(behind, -ac_e, ac_e);
        let w = Vec4::select(behind, ab_e, -ab_e);
        v.cmplt(zero) | v.cmpgt(d) | w.cmplt(zero) | (v + w).cmpgt(d)
    };
    let invd = Vec4::ONE / d;
    let toi = Vec4::select(behind, -t * invd, t * invd);
    // Parry keeps toi ≤ max_toi; the caller then keeps it only if strictly better.
    (!(parallel | away | outside) & toi.cmplt(best), toi)
}

/// One triangle against every quad of a bundle: each lane keeps the nearer of its
/// best time `toi` and the triangle's, and `of` takes `index` where the triangle
/// wins. Returns whether any lane improved and the largest best time after.
/// Runs two quads per AVX register where the CPU has AVX (the same operations
/// per lane, so the same bits: `avx_lanes_match_sse_lanes`), else one per SSE2 register.
#[inline(always)]
pub(super) fn triangle_lanes(
    tri: &TriangleEdges,
    quads: &[RayQuad],
    toi: &mut [Vec4],
    of: &mut [Vec4],
    index: Vec4,
    inside: bool,
) -> (bool, f32) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx") {
        // SAFETY: the CPU has AVX (checked just above), all `avx::lanes` needs.
        return unsafe { avx::lanes(tri, quads, toi, of, index, inside) };
    }
    sse_lanes(tri, quads, toi, of, index, inside)
}

/// [`triangle_lanes`] four lanes at a time (SSE2, the x86-64 baseline).
#[inline(always)]
pub(super) fn sse_lanes(
    tri: &TriangleEdges,
    quads: &[RayQuad],
    toi: &mut [Vec4],
    of: &mut [Vec4],
    index: Vec4,
    inside: bool,
) -> (bool, f32) {
    let mut improved = BVec4A::FALSE;
    let mut top = Vec4::NEG_INFINITY;
    // Branch-free over the quads: the candidate index rides along in a lane select.
    for ((quad, toi), of) in quads.iter().zip(toi.iter_mut()).zip(of.iter_mut()) {
        let (hit, t) = quad_triangle_toi(tri, quad, *toi, inside);
        *toi = Vec4::select(hit, t, *toi);
        *of = Vec4::select(hit, index, *of);
        improved |= hit;
        top = top.max(*toi);
    }
    (improved.any(), top.max_element())
}

/// The AVX form of [`sse_lanes`]: quads 2k and 2k + 1 share one 256-bit register,
/// each lane doing [`quad_triangle_toi`]'s operations in its order (products,
/// sums, the same ordered comparisons, masks as selects), hence its bits.
#[cfg(target_arch = "x86_64")]
mod avx {
    use std::arch::x86_64::*;

    use glam::Vec4;

    use super::{RayQuad, TriangleEdges, sse_lanes};

    #[inline]
    #[target_feature(enable = "avx")]
    fn pair(lo: Vec4, hi: Vec4) -> __m256 {
        _mm256_set_m128(hi.into(), lo.into())
    }

    /// See [`super::triangle_lanes`].
    ///
    /// # Safety
    /// The CPU must have AVX.
    #[target_feature(enable = "avx")]
    pub(super) unsafe fn lanes(
        tri: &TriangleEdges,
        quads: &[RayQuad],
        toi: &mut [Vec4],
        of: &mut [Vec4],
        index: Vec4,
        inside: bool,
    ) -> (bool, f32) {
        let TriangleEdges { a, ab, ac, n } = *tri;
        let s = |x: f32| _mm256_set1_ps(x);
        let zero = _mm256_setzero_ps();
        let sign = s(-0.0);
        let (nx, ny, nz) = (s(n.x), s(n.y), s(n.z));
        let (ax, ay, az) = (s(a.x), s(a.y), s(a.z));
        let (acx, acy, acz) = (s(ac.x), s(ac.y), s(ac.z));
        let (abx, aby, abz) = (s(ab.x), s(ab.y), s(ab.z));
        let index8 = pair(index, index);
        let mut improved = zero;
        let mut top = s(f32::NEG_INFINITY);
        let pairs = quads.len() / 2;
        for k in 0..pairs {
            let (Some(q0), Some(q1)) = (quads.get(2 * k), quads.get(2 * k + 1)) else {
                break;
            };
            let (Some(&t0), Some(&t1), Some(&f0), Some(&f1)) = (
                toi.get(2 * k),
                toi.get(2 * k + 1),
                of.get(2 * k),
                of.get(2 * k + 1),
            ) else {
                break;
            };
            let (ox, oy, oz) = (pair(q0.ox, q1.ox), pair(q0.oy, q1.oy), pair(q0.oz, q1.oz));
            let (dx, dy, dz) = (pair(q0.dx, q1.dx), pair(q0.dy, q1.dy), pair(q0.dz, q1.dz));
            let best = pair(t0, t1);
            let best_of = pair(f0, f1);
            let mul = |x, y| _mm256_mul_ps(x, y);
            let add = |x, y| _mm256_add_ps(x, y);
            let sub = |x, y| _mm256_sub_ps(x, y);
            // d = n·dir
            let d = add(add(mul(nx, dx), mul(ny, dy)), mul(nz, dz));
            let (apx, apy, apz) = (sub(ox, ax), sub(oy, ay), sub(oz, az));
            // t = ap·n
            let t = add(add(mul(apx, nx), mul(apy, ny)), mul(apz, nz));
            let parallel = _mm256_cmp_ps::<_CMP_EQ_OQ>(d, zero);
            let away = _mm256_or_ps(
                _mm256_and_ps(
                    _mm256_cmp_ps::<_CMP_LT_OS>(t, zero),
                    _mm256_cmp_ps::<_CMP_LT_OS>(d, zero),
                ),
                _mm256_and_ps(
                    _mm256_cmp_ps::<_CMP_GT_OS>(t, zero),
                    _mm256_cmp_ps::<_CMP_GT_OS>(d, zero),
                ),
            );
            let d = _mm256_andnot_ps(sign, d);
            let behind = _mm256_cmp_ps::<_CMP_LT_OS>(t, zero);
            let neg = |x| _mm256_xor_ps(x, sign);
            let outside = if inside {
                zero
            } else {
                // e = −(dir × ap)
                let ex = neg(sub(mul(dy, apz), mul(apy, dz)));
                let ey = neg(sub(mul(dz, apx), mul(apz, dx)));
                let ez = neg(sub(mul(dx, apy), mul(apx, dy)));
                let ac_e = add(add(mul(acx, ex), mul(acy, ey)), mul(acz, ez));
                let ab_e = add(add(mul(abx, ex), mul(aby, ey)), mul(abz, ez));
                let v = _mm256_blendv_ps(ac_e, neg(ac_e), behind);
                let w = _mm256_blendv_ps(neg(ab_e), ab_e, behind);
                _mm256_or_ps(
                    _mm256_or_ps(
                        _mm256_cmp_ps::<_CMP_LT_OS>(v, zero),
                        _mm256_cmp_ps::<_CMP_GT_OS>(v, d),
                    ),
                    _mm256_or_ps(
                        _mm256_cmp_ps::<_CMP_LT_OS>(w, zero),
                        _mm256_cmp_ps::<_CMP_GT_OS>(add(v, w), d),
                    ),
                )
            };
            let invd = _mm256_div_ps(s(1.0), d);
            let hit_t = _mm256_blendv_ps(mul(t, invd), mul(neg(t), invd), behind);
            let rejected = _mm256_or_ps(_mm256_or_ps(parallel, away), outside);
            let hit = _mm256_andnot_ps(rejected, _mm256_cmp_ps::<_CMP_LT_OS>(hit_t, best));
            let new_best = _mm256_blendv_ps(best, hit_t, hit);
            let new_of = _mm256_blendv_ps(best_of, index8, hit);
            improved = _mm256_or_ps(improved, hit);
            top = _mm256_max_ps(top, new_best);
            let lo = |x| Vec4::from(_mm256_castps256_ps128(x));
            let hi = |x| Vec4::from(_mm256_extractf128_ps::<1>(x));
            if let (Some(t0), Some(f0)) = (toi.get_mut(2 * k), of.get_mut(2 * k)) {
                (*t0, *f0) = (lo(new_best), lo(new_of));
            }
            if let (Some(t1), Some(f1)) = (toi.get_mut(2 * k + 1), of.get_mut(2 * k + 1)) {
                (*t1, *f1) = (hi(new_best), hi(new_of));
            }
        }
        let mut any = _mm256_movemask_ps(improved) != 0;
        let top = Vec4::from(_mm256_castps256_ps128(top))
            .max(Vec4::from(_mm256_extractf128_ps::<1>(top)))
            .max_element();
        // An odd last quad in SSE.
        let rest = 2 * pairs;
        let (rest_any, rest_top) = sse_lanes(
            tri,
            quads.get(rest..).unwrap_or_default(),
            toi.get_mut(rest..).unwrap_or_default(),
            of.get_mut(rest..).unwrap_or_default(),
            index,
            inside,
        );
        any |= rest_any;
        (any, top.max(rest_top))
    }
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
            let (hit, toi) = quad_triangle_toi(
                &TriangleEdges::new(a, b, c),
                &RayQuad::pack(&rays),
                Vec4::from_array(best),
                false,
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

    /// Where the bundle test says every line crosses the interior, skipping the
    /// barycentric test changes nothing, bit for bit; and it never says so of a
    /// bundle with a line outside.
    #[test]
    fn inside_bundles_match_parry_without_the_barycentric_test() {
        let mut rng = ChaCha8Rng::seed_from_u64(12);
        let mut unit = move || rng.random_range(-1.0f32..1.0);
        let (mut inside, mut straddling) = (0, 0);
        for i in 0..20_000 {
            let v = |u: &mut dyn FnMut() -> f32, scale: f32| {
                Vector::new(u() * scale, u() * scale, u() * scale)
            };
            let (a, b, c) = (v(&mut unit, 5.0), v(&mut unit, 5.0), v(&mut unit, 5.0));
            // A bundle of four rays around an axis aimed at a point of the triangle
            // (sometimes near an edge), spread like a footprint.
            let (r, q) = (0.5 * (unit() + 1.0), 0.5 * (unit() + 1.0));
            let (r, q) = if r + q > 1.0 {
                (1.0 - r, 1.0 - q)
            } else {
                (r, q)
            };
            let target = a + (b - a) * r + (c - a) * q;
            let origin = v(&mut unit, 40.0);
            let axis = Ray::new(origin, (target - origin).normalize());
            let (offset, tilt) = (0.01 * (unit() + 1.0), 0.002 * (unit() + 1.0));
            let rays: Vec<Ray> = (0..LANES)
                .map(|_| {
                    let o = origin + v(&mut unit, offset / 1.8);
                    let d = (axis.dir + v(&mut unit, tilt / 1.8)).normalize();
                    Ray::new(o, d)
                })
                .collect();
            let spread_o = rays
                .iter()
                .map(|r| (r.origin - origin).length())
                .fold(0.0, f32::max);
            let spread_d = rays
                .iter()
                .map(|r| (r.dir - axis.dir).length())
                .fold(0.0, f32::max);
            let crossing = beam_crossing(&axis, spread_o, spread_d, a, b, c);
            let best = Vec4::splat(if i % 3 == 0 { 30.0 } else { 360.0 });
            let quad = RayQuad::pack(&rays);
            let (hit, toi) = quad_triangle_toi(&TriangleEdges::new(a, b, c), &quad, best, true);
            let mask = hit.bitmask();
            match crossing {
                Crossing::All => {
                    inside += 1;
                    for (lane, ray) in rays.iter().enumerate() {
                        let expected = parry_toi(a, b, c, ray, best.x);
                        let got = (mask & (1 << lane) != 0).then(|| toi.to_array()[lane]);
                        assert_eq!(
                            expected.map(f32::to_bits),
                            got.map(f32::to_bits),
                            "case {i} lane {lane}"
                        );
                    }
                }
                Crossing::None => {
                    for ray in &rays {
                        assert_eq!(parry_toi(a, b, c, ray, f32::MAX), None, "case {i}");
                    }
                }
                Crossing::Some => straddling += 1,
            }
        }
        assert!(
            inside > 5_000 && straddling > 500,
            "{inside} inside, {straddling} straddling"
        );
    }

    /// The edge-by-edge form of [`beam_crossing`] (what it computes three lanes at once).
    fn crossing_one_edge_at_a_time(
        axis: &Ray,
        offset: f32,
        tilt: f32,
        a: Vector,
        b: Vector,
        c: Vector,
    ) -> Crossing {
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
        if s1 * s2 < 0 || s2 * s3 < 0 || s1 * s3 < 0 {
            Crossing::None
        } else if s1 != 0 && s1 == s2 && s2 == s3 {
            Crossing::All
        } else {
            Crossing::Some
        }
    }

    #[test]
    fn three_lane_crossing_equals_edge_by_edge() {
        let mut rng = ChaCha8Rng::seed_from_u64(13);
        let mut unit = move || rng.random_range(-1.0f32..1.0);
        let mut counts = [0usize; 3];
        for i in 0..100_000 {
            let mut v = |scale: f32| Vector::new(unit() * scale, unit() * scale, unit() * scale);
            let (a, b, c) = (v(5.0), v(5.0), v(5.0));
            let origin = v(40.0);
            let target = if i % 2 == 0 {
                (a + b + c) / 3.0 + v(2.0)
            } else {
                v(6.0)
            };
            let dir = if i % 97 == 0 {
                Vector::new(f32::NAN, 0.0, 1.0)
            } else {
                (target - origin).normalize()
            };
            let axis = Ray::new(origin, dir);
            let (offset, tilt) = (0.05 * (v(1.0).x + 1.0), 0.01 * (v(1.0).y + 1.0));
            let got = beam_crossing(&axis, offset, tilt, a, b, c);
            assert_eq!(
                got,
                crossing_one_edge_at_a_time(&axis, offset, tilt, a, b, c),
                "case {i}"
            );
            counts[got as usize] += 1;
        }
        assert!(counts.iter().all(|&n| n > 5_000), "{counts:?}");
    }

    /// The AVX path gives the SSE path's bits: times, candidate lanes, the
    /// improvement flag and the bound, on random bundles and triangles (degenerate
    /// rays, inside and straddling, odd quad counts).
    #[test]
    fn avx_lanes_match_sse_lanes() {
        if !std::arch::is_x86_feature_detected!("avx") {
            eprintln!("no AVX on this CPU: only the SSE path runs here");
            return;
        }
        let mut rng = ChaCha8Rng::seed_from_u64(14);
        let mut unit = move || rng.random_range(-1.0f32..1.0);
        let mut improved_cases = 0;
        for i in 0..5_000 {
            let mut v = |scale: f32| Vector::new(unit() * scale, unit() * scale, unit() * scale);
            let (a, b, c) = (v(5.0), v(5.0), v(5.0));
            let quads: Vec<RayQuad> = (0..1 + i % 11)
                .map(|q| {
                    let rays: Vec<Ray> = (0..LANES)
                        .map(|lane| {
                            let o = v(20.0);
                            let target = (a + b + c) / 3.0 + v(3.0);
                            let d = match (i + q + lane) % 13 {
                                0 => Vector::ZERO,
                                1 => (b - a).normalize(),
                                _ => (target - o).normalize(),
                            };
                            Ray::new(if (i + lane) % 29 == 0 { a } else { o }, d)
                        })
                        .collect();
                    RayQuad::pack(&rays)
                })
                .collect();
            let best: Vec<Vec4> = quads
                .iter()
                .map(|_| Vec4::new(360.0, 20.0 + 20.0 * unit().abs(), f32::NEG_INFINITY, 30.0))
                .collect();
            let of: Vec<Vec4> = quads
                .iter()
                .map(|_| Vec4::splat(f32::from_bits(u32::MAX)))
                .collect();
            let index = Vec4::splat(f32::from_bits(7));
            let edges = TriangleEdges::new(a, b, c);
            let inside = i % 5 == 0;
            let (mut t1, mut o1) = (best.clone(), of.clone());
            let (mut t2, mut o2) = (best.clone(), of.clone());
            let r1 = sse_lanes(&edges, &quads, &mut t1, &mut o1, index, inside);
            // SAFETY: AVX was detected above.
            let r2 = unsafe { avx::lanes(&edges, &quads, &mut t2, &mut o2, index, inside) };
            let bits = |v: &[Vec4]| -> Vec<u32> {
                v.iter()
                    .flat_map(|x| x.to_array().map(f32::to_bits))
                    .collect()
            };
            assert_eq!(r1.0, r2.0, "case {i}: improved");
            assert_eq!(r1.1.to_bits(), r2.1.to_bits(), "case {i}: bound");
            assert_eq!(bits(&t1), bits(&t2), "case {i}: times");
            assert_eq!(bits(&o1), bits(&o2), "case {i}: candidates");
            improved_cases += usize::from(r1.0);
        }
        assert!(improved_cases > 1_000, "{improved_cases} cases improved");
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
        let (hit, toi) = quad_triangle_toi(
            &TriangleEdges::new(a, b, c),
            &quad,
            Vec4::splat(100.0),
            false,
        );
        assert_eq!(hit.bitmask(), 0b0001);
        assert_eq!(toi.x, 5.0);
    }
}
