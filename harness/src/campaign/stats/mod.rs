//! Campaign statistics: P(pass) per parameter bin and per pair of parameters, with
//! Wilson and Clopper–Pearson 95 % intervals, split by whose failure it was, and the
//! safety-time and clearance margins; written as `stats.json` and `stats.csv`.
//!
//! Choices a reader of the numbers must know:
//!
//! - **P(pass) = passed / (passed + failed).** Runs that could not run or be scored
//!   (`errors`) and runs not flown (`skipped`) are left out of the rate and its
//!   intervals — they say nothing about the flight software — but are counted in every
//!   bin and shown, so a bin with many errors is visible as such.
//! - **Feasible P(pass) = passed / (passed + flight-software failures)**: the flight
//!   software's own pass rate, sensor-limited failures left out. A failure with no
//!   attribution counts as the flight software's.
//! - **Percentiles are nearest-rank** (the value at rank ⌈p·m/100⌉ of the m sorted
//!   values) over the judged runs (passed or failed) with a finite value. An infinite
//!   safety time (never on a course into the safety zone) is stored as no value, so
//!   the low percentiles are over the finite times alone: never above the percentile
//!   over all runs with ∞ counted, i.e. on the safe side.
//! - **Order does not matter**: runs are sorted by index first, and every number is a
//!   count or an order statistic, so a merge of partitions gives byte-identical text.

mod bins;
mod interval;
mod tally;
mod text;

pub use interval::{Z_95, clopper_pearson, wilson_interval};
pub use text::{CSV_HEADER, stats_csv, stats_json};

use serde::{Deserialize, Serialize};

use self::bins::{BinDef, bin_defs, bin_of};
use super::record::{ParamAxis, RunRecord};

/// Runs the whole campaign lists as its worst.
pub const WORST_OVERALL: usize = 5;

/// The numbers of one bin (or of the whole campaign, or of one cell of a pair).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BinStats {
    /// The bin's name: its value (`100`, `left`) or its range (`100–150`).
    pub label: String,
    /// Lower end of a numeric bin; its value for a numeric value bin.
    pub lo: Option<f64>,
    /// Upper end of a numeric bin; its value for a numeric value bin.
    pub hi: Option<f64>,
    /// Every run in the bin, whatever its outcome.
    pub runs: usize,
    /// Runs that passed.
    pub passed: usize,
    /// Runs that failed, for any cause.
    pub failed: usize,
    /// Failures that are the flight software's (or not attributed).
    pub failed_flight_software: usize,
    /// Failures attributed to the sensor alone.
    pub failed_sensor_limited: usize,
    /// Runs that could not run or could not be scored.
    pub errors: usize,
    /// Runs not flown.
    pub skipped: usize,
    /// passed / (passed + failed); `None` without a judged run.
    pub p_pass: Option<f64>,
    /// Wilson 95 % interval of `p_pass`, `[0, 1]` without a judged run.
    pub wilson: [f64; 2],
    /// Clopper–Pearson (exact) 95 % interval of `p_pass`.
    pub clopper_pearson: [f64; 2],
    /// Runs a flight software could have passed: passed + flight-software failures.
    pub feasible: usize,
    /// Feasible runs that passed (all passed runs).
    pub feasible_passed: usize,
    /// feasible_passed / feasible; `None` without a feasible run.
    pub p_pass_feasible: Option<f64>,
    /// Wilson 95 % interval of `p_pass_feasible`.
    pub feasible_wilson: [f64; 2],
    /// Smallest finite minimum safety-zone time of the judged runs, seconds.
    pub min_safety_time_s: Option<f64>,
    /// Nearest-rank 5th percentile of the same, seconds.
    pub p05_safety_time_s: Option<f64>,
    /// Nearest-rank median of the same, seconds.
    pub p50_safety_time_s: Option<f64>,
    /// Smallest minimum hull clearance of the judged runs, metres.
    pub min_clearance_m: Option<f64>,
    /// Nearest-rank 5th percentile of the same, metres.
    pub p05_clearance_m: Option<f64>,
    /// Campaign indices of up to three worst runs: failed first, then the lowest
    /// safety time, ties by index.
    pub worst: Vec<usize>,
}

/// One varied parameter's bins.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ParamStats {
    /// The parameter's name in the campaign file.
    pub name: String,
    /// Its unit, may be empty.
    pub unit: String,
    /// One entry per bin, in the binning's order.
    pub bins: Vec<BinStats>,
    /// Runs in no bin: without this parameter, or with a value that no bin holds.
    /// They are still counted in the campaign's overall numbers.
    pub unbinned: usize,
}

/// Two parameters against each other: one cell per pair of bins.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PairStats {
    /// The parameter along the horizontal axis.
    pub x: String,
    /// The parameter along the vertical axis.
    pub y: String,
    /// `cells[y_bin][x_bin]`; a cell's label is "x label × y label".
    pub cells: Vec<Vec<BinStats>>,
}

/// Everything `stats.json` holds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CampaignStats {
    /// The campaign's name.
    pub name: String,
    /// SHA-256 of the campaign file.
    pub campaign_sha256: String,
    /// Revision of the code that flew it, if known.
    pub code_revision: Option<String>,
    /// Every run, in one bin labelled `(all)`.
    pub overall: BinStats,
    /// One entry per varied parameter, in the order given.
    pub per_param: Vec<ParamStats>,
    /// One entry per pair of parameters.
    pub pairs: Vec<PairStats>,
    /// Campaign indices of up to five worst runs of the whole campaign.
    pub worst_runs: Vec<usize>,
}

/// The label of the whole campaign's bin (and the CSV's `param` of its row).
pub const ALL: &str = "(all)";

/// The statistics of a campaign's runs.
///
/// `axes` are the varied parameters (each with its binning, decided from the whole
/// expansion). `pairs` lists `(x, y)` parameter names to cross; empty means every pair
/// of `axes` in their order (`(axes[i], axes[j])` for i < j). A pair naming an unknown
/// parameter, or one parameter twice, is left out. `runs` may come in any order and
/// from any number of partitions.
pub fn compute(
    name: &str,
    campaign_sha256: &str,
    code_revision: Option<&str>,
    axes: &[ParamAxis],
    pairs: &[(String, String)],
    runs: &[RunRecord],
) -> CampaignStats {
    // Every result is a count or an order statistic, so the order of `runs` cannot
    // show; sorting anyway keeps that true for whatever is added later.
    let mut runs: Vec<&RunRecord> = runs.iter().collect();
    runs.sort_by_key(|r| r.index);

    let all = BinDef {
        label: ALL.into(),
        lo: None,
        hi: None,
    };
    let overall = BinStats::of(all, &runs);
    // Each axis's bin per run, computed once for the parameters and the pairs.
    let binned: Vec<Vec<Option<usize>>> = axes
        .iter()
        .map(|a| {
            runs.iter()
                .map(|r| r.params.get(&a.name).and_then(|v| bin_of(&a.binning, v)))
                .collect()
        })
        .collect();
    let per_param = axes
        .iter()
        .zip(&binned)
        .map(|(axis, of)| param_stats(axis, &runs, of))
        .collect();
    let pairs = pair_list(axes, pairs)
        .into_iter()
        .map(|(i, j)| pair_stats(&axes[i], &axes[j], &runs, &binned[i], &binned[j]))
        .collect();
    CampaignStats {
        name: name.into(),
        campaign_sha256: campaign_sha256.into(),
        code_revision: code_revision.map(Into::into),
        overall,
        per_param,
        pairs,
        worst_runs: tally::worst_indices(&runs, WORST_OVERALL),
    }
}

fn param_stats(axis: &ParamAxis, runs: &[&RunRecord], of: &[Option<usize>]) -> ParamStats {
    let defs = bin_defs(&axis.binning);
    let mut members: Vec<Vec<&RunRecord>> = vec![Vec::new(); defs.len()];
    let mut unbinned = 0;
    for (r, k) in runs.iter().zip(of) {
        match k.and_then(|k| members.get_mut(k)) {
            Some(m) => m.push(r),
            None => unbinned += 1,
        }
    }
    ParamStats {
        name: axis.name.clone(),
        unit: axis.unit.clone(),
        bins: defs
            .into_iter()
            .zip(&members)
            .map(|(d, m)| BinStats::of(d, m))
            .collect(),
        unbinned,
    }
}

/// Index pairs into `axes` of the pairs asked for (or of every pair).
fn pair_list(axes: &[ParamAxis], pairs: &[(String, String)]) -> Vec<(usize, usize)> {
    if pairs.is_empty() {
        let n = axes.len();
        return (0..n)
            .flat_map(|i| (i + 1..n).map(move |j| (i, j)))
            .collect();
    }
    let find = |name: &str| axes.iter().position(|a| a.name == name);
    pairs
        .iter()
        .filter_map(|(x, y)| Some((find(x)?, find(y)?)))
        .filter(|(i, j)| i != j)
        .collect()
}

fn pair_stats(
    x: &ParamAxis,
    y: &ParamAxis,
    runs: &[&RunRecord],
    x_of: &[Option<usize>],
    y_of: &[Option<usize>],
) -> PairStats {
    let (xd, yd) = (bin_defs(&x.binning), bin_defs(&y.binning));
    let mut members: Vec<Vec<Vec<&RunRecord>>> = vec![vec![Vec::new(); xd.len()]; yd.len()];
    for ((r, xk), yk) in runs.iter().zip(x_of).zip(y_of) {
        if let (Some(xk), Some(yk)) = (xk, yk)
            && let Some(cell) = members.get_mut(*yk).and_then(|row| row.get_mut(*xk))
        {
            cell.push(r);
        }
    }
    let cells = yd
        .iter()
        .zip(&members)
        .map(|(yb, row)| {
            xd.iter()
                .zip(row)
                .map(|(xb, m)| {
                    let def = BinDef {
                        label: format!("{} × {}", xb.label, yb.label),
                        lo: None,
                        hi: None,
                    };
                    BinStats::of(def, m)
                })
                .collect()
        })
        .collect();
    PairStats {
        x: x.name.clone(),
        y: y.name.clone(),
        cells,
    }
}
