//! The pulsed receiver: threshold detection in Gaussian noise, its false-alarm
//! rate, range noise from the signal-to-noise ratio, and truncated sampling.
//!
//! The RS400 class of range finder is a direct-detection receiver: an APD's
//! voltage is the (real, non-negative) echo pulse plus Gaussian noise (thermal,
//! background and shot noise, dominated by the first two at these signal levels).
//! A pulse of peak amplitude SNR (in noise standard deviations) is detected when
//! the sample at its peak crosses the threshold T, so
//!
//!   P_d = P(SNR + n > T) = Φ(SNR − T),   n ~ N(0, 1),
//!
//! exactly (there is no envelope detector, hence no Rice/Marcum-Q statistics).
//! Noise alone crosses T with probability Q(T) per independent range cell, and the
//! window holds N = (2·R_max/c)/τ cells, so the per-shot false-alarm rate is
//! P_fa = 1 − (1 − Q(T))^N; T is solved from the design P_fa.
//! Φ is `libm::erfc` (the well-kept port of musl's libm, already a dependency of
//! the geometry crates); Φ⁻¹ is Acklam's rational approximation refined by one
//! Halley step against that Φ (relative error ≈ 1e-15).
//!
//! P_d is evaluated once per echo in the detector's hot path, where erfc (two
//! `exp` calls in the tails, where dim echoes' SNR − T lies) cost as much as
//! summing a footprint. [`normal_cdf_fast`] gives the same Φ from its Taylor
//! series about tabulated nodes (the table built once from erfc): |error| < 1e-14
//! against erfc, and no `exp`. The statistics crates on crates.io (statrs,
//! puruspe, special) compute erfc the same way libm does, so none is faster.

/// Speed of light in vacuum, m/s (SI definition).
pub const SPEED_OF_LIGHT_MPS: f64 = 299_792_458.0;

/// Standard normal CDF Φ(x) = ½·erfc(−x/√2).
pub fn normal_cdf(x: f64) -> f64 {
    0.5 * libm::erfc(-x * std::f64::consts::FRAC_1_SQRT_2)
}

/// Spacing of the nodes of [`normal_cdf_fast`]'s table.
const PHI_STEP: f64 = 0.125;
/// The table spans [−PHI_SPAN, PHI_SPAN]; beyond it Φ is 1 (to the last bit: erfc
/// returns exactly 2 for arguments below −6, i.e. x > 8.49) or erfc is used.
const PHI_SPAN: f64 = 8.5;
/// Taylor terms per node: the remainder t⁹/9!·|He₈(ξ)|·φ(ξ) with |t| ≤ 1/16 is
/// below 2e-15 (the evaluation below is written out for these nine).
const PHI_TERMS: usize = 9;

/// Per node z₀ = −PHI_SPAN + k·PHI_STEP, the Taylor coefficients of Φ(z₀ + t):
/// c₀ = Φ(z₀), c_k = (−1)^(k−1)·He_(k−1)(z₀)·φ(z₀)/k! (the k-th derivative of Φ
/// is φ^(k−1) = (−1)^(k−1)·He_(k−1)·φ, He the probabilists' Hermite polynomials).
fn phi_table() -> &'static [[f64; PHI_TERMS]] {
    static TABLE: std::sync::OnceLock<Vec<[f64; PHI_TERMS]>> = std::sync::OnceLock::new();
    TABLE.get_or_init(|| {
        let nodes = (2.0 * PHI_SPAN / PHI_STEP).round() as usize + 1;
        (0..nodes)
            .map(|k| {
                let z = -PHI_SPAN + k as f64 * PHI_STEP;
                let density = (-0.5 * z * z).exp() / (2.0 * std::f64::consts::PI).sqrt();
                let mut c = [0.0; PHI_TERMS];
                c[0] = normal_cdf(z);
                // He₀ = 1, He₁ = z, He_(n+1) = z·He_n − n·He_(n−1).
                let (mut he_prev, mut he) = (0.0, 1.0);
                let mut factorial = 1.0;
                for (n, ck) in c.iter_mut().enumerate().skip(1) {
                    factorial *= n as f64;
                    let sign = if n % 2 == 1 { 1.0 } else { -1.0 };
                    *ck = sign * he * density / factorial;
                    let next = z * he - (n - 1) as f64 * he_prev;
                    (he_prev, he) = (he, next);
                }
                c
            })
            .collect()
    })
}

/// Φ(x) as [`normal_cdf`] gives it, |difference| < 1e-14 (measured 1.8e-15;
/// relative < 1e-9 down to x = −6.5, where Φ ≈ 4e-11), from the Taylor series about the nearest node of a
/// table 1/8 apart: one lookup and a degree-8 polynomial, no `exp`. NaN gives NaN.
pub fn normal_cdf_fast(x: f64) -> f64 {
    if x >= PHI_SPAN {
        return 1.0;
    }
    // Also NaN and the far lower tail (Φ < 1e-17): erfc, exact and rare.
    if x.is_nan() || x <= -PHI_SPAN {
        return normal_cdf(x);
    }
    let table = phi_table();
    // The nearest node: x + PHI_SPAN > 0 here, so adding ½ and truncating (`as`,
    // one instruction) rounds; `round` is a libm call without SSE4.1.
    let k = ((x + PHI_SPAN) * (1.0 / PHI_STEP) + 0.5) as usize;
    let t = x - (-PHI_SPAN + k as f64 * PHI_STEP);
    // In range by the tests above; `get` keeps even a rounding surprise panic-free.
    match table.get(k) {
        // Estrin's scheme: the same polynomial as Horner's rule in a third of its
        // dependency chain (P_d ends the detector's serial chain of each shot).
        Some(c) => {
            let (t2, t4) = (t * t, t * t * t * t);
            let low = (c[0] + c[1] * t) + (c[2] + c[3] * t) * t2;
            let high = (c[4] + c[5] * t) + (c[6] + c[7] * t) * t2;
            low + (high + c[8] * t4) * t4
        }
        None => normal_cdf(x),
    }
}

/// Standard normal quantile Φ⁻¹(p); ±∞ at p = 0, 1 and NaN outside [0, 1].
pub fn normal_quantile(p: f64) -> f64 {
    if p.is_nan() || !(0.0..=1.0).contains(&p) {
        return f64::NAN;
    }
    if p == 0.0 {
        return f64::NEG_INFINITY;
    }
    if p == 1.0 {
        return f64::INFINITY;
    }
    // P. J. Acklam (2003), "An algorithm for computing the inverse normal
    // cumulative distribution function": rational approximations, |rel err| < 1.15e-9.
    const A: [f64; 6] = [
        -3.969_683_028_665_376e1,
        2.209_460_984_245_205e2,
        -2.759_285_104_469_687e2,
        1.383_577_518_672_69e2,
        -3.066_479_806_614_716e1,
        2.506_628_277_459_239,
    ];
    const B: [f64; 5] = [
        -5.447_609_879_822_406e1,
        1.615_858_368_580_409e2,
        -1.556_989_798_598_866e2,
        6.680_131_188_771_972e1,
        -1.328_068_155_288_572e1,
    ];
    const C: [f64; 6] = [
        -7.784_894_002_430_293e-3,
        -3.223_964_580_411_365e-1,
        -2.400_758_277_161_838,
        -2.549_732_539_343_734,
        4.374_664_141_464_968,
        2.938_163_982_698_783,
    ];
    const D: [f64; 4] = [
        7.784_695_709_041_462e-3,
        3.224_671_290_700_398e-1,
        2.445_134_137_142_996,
        3.754_408_661_907_416,
    ];
    const P_LOW: f64 = 0.02425;
    let tail = |q: f64| {
        (((((C[0] * q + C[1]) * q + C[2]) * q + C[3]) * q + C[4]) * q + C[5])
            / ((((D[0] * q + D[1]) * q + D[2]) * q + D[3]) * q + 1.0)
    };
    let x = if p < P_LOW {
        tail((-2.0 * p.ln()).sqrt())
    } else if p <= 1.0 - P_LOW {
        let q = p - 0.5;
        let r = q * q;
        (((((A[0] * r + A[1]) * r + A[2]) * r + A[3]) * r + A[4]) * r + A[5]) * q
            / (((((B[0] * r + B[1]) * r + B[2]) * r + B[3]) * r + B[4]) * r + 1.0)
    } else {
        -tail((-2.0 * (1.0 - p).ln()).sqrt())
    };
    // One Halley step against the exact Φ (Acklam's refinement).
    let e = normal_cdf(x) - p;
    let u = e * (2.0 * std::f64::consts::PI).sqrt() * (0.5 * x * x).exp();
    let refined = x - u / (1.0 + 0.5 * x * u);
    if refined.is_finite() { refined } else { x }
}

/// A zero-mean normal of standard deviation `sigma` truncated to (−bound, bound),
/// sampled by inverse CDF from one uniform `u` in [0, 1): one draw, whatever the
/// parameters (so a shot always takes the same number of numbers from the stream).
pub fn truncated_normal(sigma: f64, bound: f64, u: f64) -> f64 {
    if bound <= 0.0 || sigma <= 0.0 || sigma.is_nan() {
        return 0.0;
    }
    let u = u.clamp(0.0, 1.0);
    let z = bound / sigma;
    if z < 1e-6 || !z.is_finite() {
        // σ ≫ bound: the truncated normal is flat, i.e. uniform in the band.
        return ((2.0 * u - 1.0) * bound).clamp(-bound, bound) * (1.0 - 1e-12);
    }
    // Sample the half below the median by symmetry: Φ(−z) is accurate even far out.
    let lo = normal_cdf(-z);
    let half = 0.5 - lo;
    let (s, v) = if u < 0.5 {
        (-1.0, 2.0 * u)
    } else {
        (1.0, 2.0 * (1.0 - u))
    };
    // v ∈ (0, 1]: a point of the lower half between Φ(−z) and ½.
    let x = normal_quantile(lo + v * half);
    let x = if x.is_finite() { x } else { -z };
    // Strictly inside the band: the ends have probability zero, but rounding must not reach them.
    -s * (x * sigma).clamp(-bound * (1.0 - 1e-12), 0.0)
}

/// The receiver's calibration: threshold, reference SNR and range-noise law.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Receiver {
    /// Detection threshold in noise standard deviations.
    pub threshold_snr: f64,
    /// Peak SNR of the reference echo (ρ_ref filling the footprint, normal, at R_max).
    pub reference_snr: f64,
    /// Range-noise floor σ₀, metres.
    pub sigma_floor_m: f64,
    /// σ_R·SNR of the signal-limited term, metres: σ_R = √(σ₀² + (k/SNR)²).
    pub sigma_k_m: f64,
}

impl Receiver {
    /// Calibrates a receiver.
    ///
    /// * `design_pfa`: per-shot false-alarm probability the threshold is set for;
    /// * `cells`: independent range cells per shot (window / pulse width);
    /// * `pd_at_reference`: P_d of the reference echo (the data sheet's max range);
    /// * `sigma_at_reference_m`: σ_R of the reference echo;
    /// * `sigma_floor_m`: σ_R of a strong echo.
    pub fn calibrate(
        design_pfa: f64,
        cells: f64,
        pd_at_reference: f64,
        sigma_at_reference_m: f64,
        sigma_floor_m: f64,
    ) -> Receiver {
        // Per-cell probability from the per-shot one: 1 − (1 − P_fa)^(1/N), in a
        // form that keeps its digits for small P_fa.
        let per_cell = -((-design_pfa).ln_1p() / cells.max(1.0)).exp_m1();
        let threshold_snr = -normal_quantile(per_cell);
        let reference_snr = threshold_snr + normal_quantile(pd_at_reference);
        let k2 = sigma_at_reference_m.powi(2) - sigma_floor_m.powi(2);
        Receiver {
            threshold_snr,
            reference_snr,
            sigma_floor_m,
            sigma_k_m: reference_snr * k2.max(0.0).sqrt(),
        }
    }

    /// P_d of a pulse of peak amplitude `snr` (noise standard deviations).
    pub fn p_detect(&self, snr: f64) -> f64 {
        if snr.is_nan() {
            return 0.0;
        }
        normal_cdf_fast(snr - self.threshold_snr)
    }

    /// σ_R of an echo of peak amplitude `snr`: √(σ₀² + (k/SNR)²), metres
    /// (timing jitter = rise time / SNR, and the rise time ∝ τ; with SNR counted in
    /// power this is the familiar τ/√SNR_power).
    pub fn range_sigma_m(&self, snr: f64) -> f64 {
        let s = self.sigma_k_m / snr.max(1e-9);
        (self.sigma_floor_m * self.sigma_floor_m + s * s).sqrt()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantile_inverts_the_cdf() {
        for &p in &[
            1e-12, 1e-7, 0.001, 0.02425, 0.1, 0.5, 0.9, 0.97575, 0.999_999,
        ] {
            let x = normal_quantile(p);
            assert!(
                ((normal_cdf(x) - p) / p).abs() < 1e-12,
                "p {p}: x {x}, Φ(x) {}",
                normal_cdf(x)
            );
        }
        assert!((normal_quantile(0.975) - 1.959_963_984_540_054).abs() < 1e-12);
        assert!(normal_quantile(f64::NAN).is_nan() && normal_quantile(1.5).is_nan());
        assert_eq!(normal_quantile(0.0), f64::NEG_INFINITY);
    }

    #[test]
    fn fast_cdf_is_erfc_to_rounding() {
        // Every node, every midpoint and a dense grid, past both ends of the table.
        let (mut worst_abs, mut worst_rel) = (0.0f64, 0.0f64);
        for k in -1_000_000..=1_000_000 {
            let x = k as f64 * 1e-5 - 0.0000037;
            let (fast, exact) = (normal_cdf_fast(x), normal_cdf(x));
            worst_abs = worst_abs.max((fast - exact).abs());
            if x > -6.5 {
                worst_rel = worst_rel.max(((fast - exact) / exact).abs());
            }
        }
        assert!(worst_abs < 1e-14, "abs {worst_abs:e}");
        assert!(worst_rel < 1e-9, "rel {worst_rel:e}");
        for x in [-8.5, -8.4375, 0.0, 8.4999, 8.5, 40.0, -40.0] {
            assert!((normal_cdf_fast(x) - normal_cdf(x)).abs() < 1e-14, "{x}");
        }
        assert!(normal_cdf_fast(f64::NAN).is_nan());
        assert_eq!(normal_cdf_fast(f64::INFINITY), 1.0);
        assert_eq!(normal_cdf_fast(f64::NEG_INFINITY), 0.0);
    }

    #[test]
    fn truncated_normal_stays_inside_and_keeps_its_quantiles() {
        let (sigma, bound) = (0.5, 1.0);
        let n = 20_000;
        let xs: Vec<f64> = (0..n)
            .map(|k| truncated_normal(sigma, bound, (k as f64 + 0.5) / n as f64))
            .collect();
        assert!(xs.iter().all(|x| x.abs() < bound));
        assert!(xs.windows(2).all(|w| w[1] >= w[0]), "monotone in u");
        // The median is 0 and the CDF at 0.5 m is the truncated normal's.
        let below = xs.iter().filter(|&&x| x < 0.5).count() as f64 / n as f64;
        let expect = (normal_cdf(1.0) - normal_cdf(-2.0)) / (normal_cdf(2.0) - normal_cdf(-2.0));
        assert!((below - expect).abs() < 1e-3, "{below} vs {expect}");
        for (s, b, u) in [
            (f64::NAN, 1.0, 0.3),
            (0.0, 1.0, 0.3),
            (1.0, 0.0, 0.3),
            (f64::INFINITY, 1.0, 0.3),
        ] {
            let x = truncated_normal(s, b, u);
            assert!(x.is_finite() && x.abs() <= b.max(0.0), "{s} {b}: {x}");
        }
    }

    #[test]
    fn calibration_hits_its_points() {
        let rx = Receiver::calibrate(1e-4, 240.0, 0.9, 1.0 / 3.0, 0.05);
        let per_cell = 1.0 - normal_cdf(rx.threshold_snr);
        let pfa = 1.0 - (1.0 - per_cell).powf(240.0);
        assert!((pfa - 1e-4).abs() < 1e-9, "{pfa}");
        assert!((rx.p_detect(rx.reference_snr) - 0.9).abs() < 1e-12);
        assert!((rx.range_sigma_m(rx.reference_snr) - 1.0 / 3.0).abs() < 1e-12);
        assert!((rx.range_sigma_m(1e6) - 0.05).abs() < 1e-6);
        assert_eq!(rx.p_detect(f64::NAN), 0.0);
    }
}
