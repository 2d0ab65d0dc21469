//! The static-obstacle passes of the broad phase (`docs/scoring.md`): pass 1
//! samples each obstacle sparsely, pass 2 queries exactly every tick whose
//! lower bound could undercut a minimum or the near margin, bounds the rest,
//! and sweeps the ticks the hull could have touched something in.

use skybench::world::ObstacleView;
use skybench::world::query::Separation;

use super::probe::{BOUND_SLACK_M, Probe};
use super::tally::Tally;
use super::{ContactSource, ScoreError};

/// One obstacle's exact values from pass 1, as (tick, value), in tick order.
pub(super) type Sparse = Vec<(usize, Separation)>;

/// Pass 1: each static obstacle exactly at the first tick, then whenever the
/// bound from the last exact value has lost half of it (every tick when
/// `exhaustive`). Every value is an upper bound on the minima.
pub(super) fn sample_sparsely(
    probe: &Probe<'_>,
    statics: &[&ObstacleView<'_>],
    exhaustive: bool,
    tally: &mut Tally,
) -> Result<Vec<Sparse>, ScoreError> {
    let mut out = Vec::with_capacity(statics.len());
    for view in statics {
        let mut list: Sparse = Vec::new();
        for k in 0..probe.track.ticks() {
            let need = match list.last() {
                None => true,
                Some((j, e)) => {
                    let lo = e.dist - probe.displacement(*j, k) - BOUND_SLACK_M;
                    exhaustive || lo < 0.5 * e.dist
                }
            };
            if need {
                let e = probe.exact(view, k, &view.pose, tally)?;
                list.push((k, e));
            }
        }
        out.push(list);
    }
    Ok(out)
}

/// Pass 2: exact wherever the bound could undercut a minimum or `near`
/// (metres); elsewhere the tick keeps the bound. Contacts and sweeps per tick.
pub(super) fn refine(
    probe: &Probe<'_>,
    statics: &[&ObstacleView<'_>],
    sparse: &[Sparse],
    near: f64,
    tally: &mut Tally,
) -> Result<(), ScoreError> {
    let track = probe.track;
    for (view, list) in statics.iter().zip(sparse) {
        // The latest exact value (pass 1 or 2) and the next pass-1 value.
        let mut last: Option<(usize, f64)> = None;
        let mut next_i = 0usize;
        let mut prev_value = f64::INFINITY;
        for k in 0..track.ticks() {
            while list.get(next_i).is_some_and(|(j, _)| *j < k) {
                next_i += 1;
            }
            let value = match list.get(next_i) {
                Some((j, e)) if *j == k => {
                    last = Some((k, e.dist));
                    e.dist
                }
                next => {
                    let lo = lower_bound(probe, k, last, next);
                    if needs_exact(tally, lo, track.speed[k], near) {
                        let e = probe.exact(view, k, &view.pose, tally)?;
                        last = Some((k, e.dist));
                        e.dist
                    } else {
                        if let Some(b) = tally.tick_bound.get_mut(k) {
                            *b = b.min(lo);
                        }
                        lo.max(0.0)
                    }
                }
            };
            if value <= 0.0 {
                tally.touch(track.t_s(k), view.index, k, ContactSource::Tick);
            }
            // Continuous check over k-1 → k: only if the hull could have touched on the way.
            if k > 0 && prev_value.max(value) - probe.displacement(k - 1, k) - BOUND_SLACK_M <= 0.0
            {
                probe.sweep(view, k, [&view.pose, &view.pose], tally)?;
            }
            prev_value = value;
        }
    }
    Ok(())
}

/// Lower bound on the clearance at tick `k` from the exact values before (`last`) and after (`next`).
fn lower_bound(
    probe: &Probe<'_>,
    k: usize,
    last: Option<(usize, f64)>,
    next: Option<&(usize, Separation)>,
) -> f64 {
    let mut lo = f64::NEG_INFINITY;
    if let Some((j, c)) = last {
        lo = lo.max(c - probe.displacement(j, k) - BOUND_SLACK_M);
    }
    if let Some((j, e)) = next {
        lo = lo.max(e.dist - probe.displacement(k, *j) - BOUND_SLACK_M);
    }
    lo
}

/// Whether a tick with lower bound `lo` and ground speed `v` could hold a
/// minimum (ties included) or lie within the near margin.
fn needs_exact(tally: &Tally, lo: f64, v: f64, near: f64) -> bool {
    lo < near
        || tally.min_c.is_none_or(|m| lo <= m.value)
        || (v > 0.0 && tally.min_t.is_none_or(|m| lo / v <= m.value))
}
