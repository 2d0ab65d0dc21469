//! From the tally to what a score reports: one clearance record per tick, the
//! minimum clearance and safety-zone time with their place, and the collision.

use skybench::world::ObstacleView;

use super::tally::Tally;
use super::track::Track;
use super::{ClearanceAt, ClearanceRecord, Collision, SafetyTimeAt, arr};

/// One record per tick: the exact value where one was taken and not undercut
/// by a bound, the bound elsewhere.
pub(super) fn tick_records(track: &Track<'_>, tally: &Tally) -> Vec<ClearanceRecord> {
    (0..track.ticks())
        .map(|k| {
            let b = tally.best[k];
            let bound = tally.tick_bound[k].max(0.0);
            let exact = b.is_some_and(|b| b.dist <= bound);
            let clearance = match b {
                Some(b) => Some(b.dist.min(bound)),
                None if bound.is_finite() => Some(bound),
                None => None,
            };
            let v = track.speed[k];
            ClearanceRecord {
                t_us: track.samples[k].t_us,
                clearance_m: clearance,
                exact,
                obstacle: b.filter(|_| exact).map(|b| b.obstacle as u32),
                hull_point: b
                    .filter(|_| exact)
                    .and_then(|b| b.points)
                    .map(|p| arr(&p.0)),
                obstacle_point: b
                    .filter(|_| exact)
                    .and_then(|b| b.points)
                    .map(|p| arr(&p.1)),
                ground_speed_mps: v,
                safety_time_s: clearance.filter(|_| v > 0.0).map(|c| c / v),
                tau_s: tally.tick_tau[k],
            }
        })
        .collect()
}

/// The name of obstacle `o` among `views` (`#o` if unknown).
fn name(views: &[ObstacleView<'_>], o: usize) -> String {
    views
        .iter()
        .find(|v| v.index == o)
        .map_or_else(|| format!("#{o}"), |v| v.name.to_string())
}

/// The minimum clearance of the run, where and against what.
pub(super) fn min_clearance(
    track: &Track<'_>,
    tally: &Tally,
    views: &[ObstacleView<'_>],
) -> Option<ClearanceAt> {
    tally.min_c.map(|m| ClearanceAt {
        clearance_m: m.dist,
        t_us: track.samples[m.tick].t_us,
        t_s: track.t_s(m.tick),
        obstacle: name(views, m.obstacle),
        obstacle_index: m.obstacle,
        vehicle_position: arr(&track.samples[m.tick].position),
        hull_point: m.points.map(|p| arr(&p.0)),
        obstacle_point: m.points.map(|p| arr(&p.1)),
    })
}

/// The minimum safety-zone time of the run and where.
pub(super) fn min_safety_time(
    track: &Track<'_>,
    tally: &Tally,
    views: &[ObstacleView<'_>],
) -> Option<SafetyTimeAt> {
    tally.min_t.map(|m| SafetyTimeAt {
        safety_time_s: m.value,
        t_us: track.samples[m.tick].t_us,
        t_s: track.t_s(m.tick),
        clearance_m: m.dist,
        ground_speed_mps: track.speed[m.tick],
        obstacle: name(views, m.obstacle),
    })
}

/// The first contact, with the vehicle position interpolated inside its tick.
pub(super) fn collision(
    track: &Track<'_>,
    tally: &Tally,
    views: &[ObstacleView<'_>],
) -> Option<Collision> {
    let (samples, t_s) = (track.samples, |k| track.t_s(k));
    tally.contact.map(|c| {
        let (t, k) = (c.t_s, c.tick);
        let (a, b) = (&samples[k], samples.get(k + 1).unwrap_or(&samples[k]));
        let span = t_s(k + 1).max(t_s(k)) - t_s(k);
        let f = if span > 0.0 {
            ((t - t_s(k)) / span).clamp(0.0, 1.0)
        } else {
            0.0
        };
        Collision {
            t_us: (t * 1e6).floor().max(0.0) as u64,
            t_s: t,
            obstacle: name(views, c.obstacle),
            obstacle_index: c.obstacle,
            vehicle_position: arr(&(a.position + (b.position - a.position) * f)),
            source: c.source,
        }
    })
}
