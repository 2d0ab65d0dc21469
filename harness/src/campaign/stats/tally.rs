//! One bin's numbers from the runs in it: counts by outcome, pass rates with their
//! intervals, safety-time and clearance percentiles, the worst runs.

use std::cmp::Ordering;

use super::BinStats;
use super::bins::BinDef;
use super::interval::{Z_95, clopper_pearson, wilson_interval};
use crate::campaign::record::{FailureCause, RunRecord, RunStatus};

/// Runs a bin lists as its worst.
pub(crate) const WORST_PER_BIN: usize = 3;

/// A failed run is the flight software's unless its cause says sensor-limited: a
/// failure without an attribution (the flight software crashed, a waypoint missed on its
/// own) is the flight software's, as in the suite's split (`suite::sensor_limited`).
fn sensor_limited(r: &RunRecord) -> bool {
    r.status == RunStatus::Failed && r.cause == Some(FailureCause::SensorLimited)
}

/// Whether the run flew to a verdict (passed or failed), the runs P(pass) counts.
fn judged(r: &RunRecord) -> bool {
    matches!(r.status, RunStatus::Passed | RunStatus::Failed)
}

/// A finite value; ∞ and NaN are no value (∞ safety time is stored as `None` in
/// `campaign.json`, so a run held in memory and one read back must count alike).
fn finite(v: Option<f64>) -> Option<f64> {
    v.filter(|x| x.is_finite())
}

/// The nearest-rank `pct`-th percentile of ascending `sorted`: the value at 1-based
/// rank ⌈pct·m/100⌉ (at least 1), computed in integers so that no rounding moves it.
pub(crate) fn nearest_rank(sorted: &[f64], pct: usize) -> Option<f64> {
    let m = sorted.len();
    if m == 0 {
        return None;
    }
    let rank = (pct.min(100) * m).div_ceil(100).max(1);
    sorted.get(rank - 1).copied()
}

/// Ascending finite values of `field` over the judged runs.
fn sorted_values(runs: &[&RunRecord], field: impl Fn(&RunRecord) -> Option<f64>) -> Vec<f64> {
    let mut v: Vec<f64> = runs
        .iter()
        .filter(|r| judged(r))
        .filter_map(|r| finite(field(r)))
        .collect();
    v.sort_by(f64::total_cmp);
    v
}

/// Worst first: failed before passed, then the lowest safety time (no value counts as
/// ∞), then the lower index. Only judged runs are candidates: a run that did not fly
/// says nothing about how close a flight came.
pub(crate) fn worst_order(a: &RunRecord, b: &RunRecord) -> Ordering {
    let not_failed = |r: &RunRecord| r.status != RunStatus::Failed;
    let t = |r: &RunRecord| finite(r.min_safety_time_s).unwrap_or(f64::INFINITY);
    not_failed(a)
        .cmp(&not_failed(b))
        .then(t(a).total_cmp(&t(b)))
        .then(a.index.cmp(&b.index))
}

/// Indices of the `count` worst judged runs of `runs`, worst first ([`worst_order`]).
pub(crate) fn worst_indices(runs: &[&RunRecord], count: usize) -> Vec<usize> {
    let mut cand: Vec<&RunRecord> = runs.iter().copied().filter(|r| judged(r)).collect();
    cand.sort_by(|a, b| worst_order(a, b));
    cand.iter().take(count).map(|r| r.index).collect()
}

impl BinStats {
    /// The statistics of the runs in one bin.
    pub(crate) fn of(def: BinDef, runs: &[&RunRecord]) -> Self {
        let count = |s: RunStatus| runs.iter().filter(|r| r.status == s).count();
        let (passed, failed) = (count(RunStatus::Passed), count(RunStatus::Failed));
        let failed_sensor_limited = runs.iter().filter(|r| sensor_limited(r)).count();
        let failed_flight_software = failed - failed_sensor_limited;
        let judged_n = passed + failed;
        let feasible = passed + failed_flight_software;
        let rate = |k: usize, n: usize| (n > 0).then(|| k as f64 / n as f64);
        let (w_lo, w_hi) = wilson_interval(passed, judged_n, Z_95);
        let (cp_lo, cp_hi) = clopper_pearson(passed, judged_n, 0.05);
        let (fw_lo, fw_hi) = wilson_interval(passed, feasible, Z_95);
        let safety = sorted_values(runs, |r| r.min_safety_time_s);
        let clearance = sorted_values(runs, |r| r.min_clearance_m);
        BinStats {
            label: def.label,
            lo: def.lo,
            hi: def.hi,
            runs: runs.len(),
            passed,
            failed,
            failed_flight_software,
            failed_sensor_limited,
            errors: count(RunStatus::Error),
            skipped: count(RunStatus::Skipped),
            p_pass: rate(passed, judged_n),
            wilson: [w_lo, w_hi],
            clopper_pearson: [cp_lo, cp_hi],
            feasible,
            feasible_passed: passed,
            p_pass_feasible: rate(passed, feasible),
            feasible_wilson: [fw_lo, fw_hi],
            min_safety_time_s: safety.first().copied(),
            p05_safety_time_s: nearest_rank(&safety, 5),
            p50_safety_time_s: nearest_rank(&safety, 50),
            min_clearance_m: clearance.first().copied(),
            p05_clearance_m: nearest_rank(&clearance, 5),
            worst: worst_indices(runs, WORST_PER_BIN),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nearest_rank_percentiles() {
        assert_eq!(nearest_rank(&[], 5), None);
        assert_eq!(nearest_rank(&[3.0], 5), Some(3.0));
        let v: Vec<f64> = (1..=20).map(f64::from).collect();
        // ⌈0.05·20⌉ = 1, ⌈0.5·20⌉ = 10, ⌈0.05·21⌉ = 2.
        assert_eq!(nearest_rank(&v, 5), Some(1.0));
        assert_eq!(nearest_rank(&v, 50), Some(10.0));
        assert_eq!(nearest_rank(&v, 100), Some(20.0));
        let v: Vec<f64> = (1..=21).map(f64::from).collect();
        assert_eq!(nearest_rank(&v, 5), Some(2.0));
        assert_eq!(nearest_rank(&v, 50), Some(11.0));
    }
}
