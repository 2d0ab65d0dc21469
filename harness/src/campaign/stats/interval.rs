//! Confidence intervals for a pass rate: Wilson's score interval and the exact
//! Clopper–Pearson interval.

use statrs::function::beta::checked_beta_reg;

/// The normal quantile of a two-sided 95 % interval, Φ⁻¹(0.975).
pub const Z_95: f64 = 1.959963984540054;

/// Wilson's score interval for `passed` successes in `n` trials at normal quantile `z`
/// (95 %: [`Z_95`]), as `(lo, hi)` within [0, 1].
///
/// `n = 0` gives `(0, 1)`: no runs, no knowledge. `passed > n` is read as `n` (it cannot
/// happen in a campaign; the clamp only keeps the function total). A negative `z` is
/// read as `|z|`; a non-finite one gives `(0, 1)`.
pub fn wilson_interval(passed: usize, n: usize, z: f64) -> (f64, f64) {
    if n == 0 || !z.is_finite() {
        return (0.0, 1.0);
    }
    let k = passed.min(n);
    let (nf, z) = (n as f64, z.abs());
    let p = k as f64 / nf;
    let z2 = z * z;
    let denom = 1.0 + z2 / nf;
    let centre = (p + z2 / (2.0 * nf)) / denom;
    let half = z * (p * (1.0 - p) / nf + z2 / (4.0 * nf * nf)).sqrt() / denom;
    // At k = 0 and k = n the bound is 0 or 1 exactly; the formula gets there only up
    // to rounding, and a -1e-17 would print as "-0.0000".
    let lo = if k == 0 {
        0.0
    } else {
        (centre - half).clamp(0.0, 1.0)
    };
    let hi = if k == n {
        1.0
    } else {
        (centre + half).clamp(0.0, 1.0)
    };
    (lo, hi)
}

/// The exact (Clopper–Pearson) two-sided interval of confidence `1 − alpha` for
/// `passed` successes in `n` trials, as `(lo, hi)`: the `alpha/2` quantile of
/// Beta(k, n − k + 1) and the `1 − alpha/2` quantile of Beta(k + 1, n − k).
///
/// `n = 0` gives `(0, 1)`; `passed > n` is read as `n`. An `alpha` that is not in
/// (0, 1) (or NaN) gives `(0, 1)`: there is no interval of that confidence to report,
/// and the whole range never claims too much.
///
/// The quantiles are found by bisection on statrs's regularized incomplete beta
/// function, not by statrs's own inverse: that one panics or does not return for
/// very small probabilities (statrs 0.19, issue #435), which a tiny `alpha` would
/// reach; bisection always ends and is monotone in its arguments.
pub fn clopper_pearson(passed: usize, n: usize, alpha: f64) -> (f64, f64) {
    if n == 0 || !(alpha > 0.0 && alpha < 1.0) {
        return (0.0, 1.0);
    }
    let k = passed.min(n);
    let (kf, nf) = (k as f64, n as f64);
    let lo = if k == 0 {
        0.0
    } else {
        beta_quantile(kf, nf - kf + 1.0, alpha / 2.0).unwrap_or(0.0)
    };
    let hi = if k == n {
        1.0
    } else {
        beta_quantile(kf + 1.0, nf - kf, 1.0 - alpha / 2.0).unwrap_or(1.0)
    };
    (lo, hi)
}

/// The `q` quantile of Beta(a, b) (a, b > 0, 0 < q < 1) by bisection on its CDF; `None`
/// if the CDF cannot be evaluated (it can for every input the callers give).
fn beta_quantile(a: f64, b: f64, q: f64) -> Option<f64> {
    let (mut lo, mut hi) = (0.0_f64, 1.0_f64);
    // 200 halvings leave a width of 6e-61, below the spacing of doubles at any
    // quantile above about 1e-45; the loop stops earlier, once the midpoint is one of
    // the two ends (the ends are adjacent doubles).
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            break;
        }
        let cdf = checked_beta_reg(a, b, mid).ok()?;
        if !cdf.is_finite() {
            return None;
        }
        if cdf < q {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    Some(0.5 * (lo + hi))
}
