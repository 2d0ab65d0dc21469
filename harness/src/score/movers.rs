//! The movers pass: every moving obstacle queried exactly at every tick (they
//! are few), with the closest point of approach, TCAS tau and the continuous
//! check over the relative motion taken from the same values.

use skybench::scene::Motion;
use skybench::world::query::Separation;
use skybench::world::{ObstacleView, position_at};

use super::probe::{BOUND_SLACK_M, Probe};
use super::tally::Tally;
use super::{ContactSource, MoverScore, PoseSample, ScoreError};

/// Scores every mover of `views` into `tally`; returns each one's CPA and tau.
pub(super) fn score_movers(
    probe: &Probe<'_>,
    views: &[ObstacleView<'_>],
    tally: &mut Tally,
) -> Result<Vec<MoverScore>, ScoreError> {
    let (track, paths) = (probe.track, probe.paths);
    let mut movers = Vec::new();
    for view in views.iter().filter(|v| paths.is_mover(v.index)) {
        let mut cpa: Option<(f64, usize)> = None;
        let mut tau_min: Option<(f64, usize)> = None;
        let mut prev_dist = 0.0f64;
        for k in 0..track.ticks() {
            let obs = paths.pose_at(view, track.t_s(k));
            let e = probe.exact(view, k, &obs, tally)?;
            if e.dist <= 0.0 {
                tally.touch(track.t_s(k), view.index, k, ContactSource::Tick);
            }
            if cpa.is_none_or(|c| e.dist < c.0) {
                cpa = Some((e.dist, k));
            }
            let motion = paths.motion(view.index);
            if let (Some(tau), Some(s)) = (
                motion.and_then(|m| tau(m, &e, &track.samples[k])),
                tally.tick_tau.get_mut(k),
            ) {
                *s = Some(s.map_or(tau, |x: f64| x.min(tau)));
                if tau_min.is_none_or(|m| tau < m.0) {
                    tau_min = Some((tau, k));
                }
            }
            // Continuous check over k-1 → k with the relative motion.
            if k > 0 {
                let obs_a = paths.pose_at(view, track.t_s(k - 1));
                let reach = probe.displacement(k - 1, k)
                    + (obs.translation - obs_a.translation).length() as f64;
                let lo = prev_dist.max(e.dist);
                if lo - reach - BOUND_SLACK_M <= 0.0 {
                    probe.sweep(view, k, [&obs_a, &obs], tally)?;
                }
            }
            prev_dist = e.dist;
        }
        if let Some((c, k)) = cpa {
            movers.push(MoverScore {
                obstacle: view.name.to_string(),
                obstacle_index: view.index,
                cpa_m: c,
                cpa_t_s: track.t_s(k),
                min_tau_s: tau_min.map(|m| m.0),
                min_tau_t_s: tau_min.map(|m| track.t_s(m.1)),
            });
        }
    }
    Ok(movers)
}

/// TCAS tau against a mover on `motion` at one tick: −range / range-rate while
/// closing. The range is the clearance; its rate is the relative velocity along
/// the separation direction (exact for the distance between translating convex sets).
fn tau(motion: &Motion, e: &Separation, s: &PoseSample) -> Option<f64> {
    let (a, b) = e.points?;
    let sep = b - a;
    let r = sep.norm();
    if r.is_nan() || r <= 0.0 {
        return None;
    }
    let t = s.t_us as f64 * 1e-6;
    // Central difference over ±1 ms; one-sided at t = 0 (paths are piecewise linear).
    let h = 1e-3;
    let (t0, t1) = ((t - h).max(0.0), t + h);
    let v_obs = (position_at(motion, t1) - position_at(motion, t0)) / (t1 - t0);
    let rate = (sep / r).dot(&(v_obs - s.ground_velocity));
    (rate < 0.0).then(|| -r / rate)
}
