//! First detectable: the bench's own beam fired (without jitter or noise) along
//! the flown path at the sensor's schedule, and for every obstacle the first shot
//! whose return from it the receiver more likely reports than not.
//!
//! A shot's echoes come nearest first from `Beam::cast` (the footprint's sub-rays
//! met what they met, so a nearer obstacle occludes by itself); the first-return
//! receiver reports echo k with probability P_k · Π_{j<k}(1 − P_j). An obstacle is
//! detectable in a shot when that probability is at least ½ (at most one echo
//! of a shot can be).

use nalgebra::UnitQuaternion;
use skybench::beam::{Beam, BeamError, beam_ray};
use skybench::scene::{Scene, Vec3};
use skybench::world::World;

use super::{Detectable, ObstacleDetectability};
use crate::score::PoseSample;

/// Probability of being the reported return at and above which an obstacle
/// counts as detectable in a shot: "more likely reported than not", the same
/// ½ the beam's own noiseless truth (`Echo::truth`) uses.
pub const P_REPORT_DETECTABLE: f64 = 0.5;

/// The vehicle pose at `t_us`, interpolated between the samples around it
/// (position linearly, attitude by slerp); `None` outside the samples.
/// `cursor` carries the segment found last (times asked in order).
fn pose_at(
    samples: &[PoseSample],
    t_us: u64,
    cursor: &mut usize,
) -> Option<(Vec3, UnitQuaternion<f64>)> {
    let first = samples.first()?;
    let last = samples.last()?;
    if t_us < first.t_us || t_us > last.t_us {
        return None;
    }
    while *cursor + 1 < samples.len() && samples[*cursor + 1].t_us <= t_us {
        *cursor += 1;
    }
    let a = &samples[*cursor];
    let Some(b) = samples.get(*cursor + 1) else {
        return Some((a.position, a.attitude));
    };
    if b.t_us <= a.t_us {
        return Some((a.position, a.attitude));
    }
    let f = (t_us - a.t_us) as f64 / (b.t_us - a.t_us) as f64;
    let position = a.position + (b.position - a.position) * f;
    let attitude = a
        .attitude
        .try_slerp(&b.attitude, f, 1e-12)
        .unwrap_or(a.attitude);
    Some((position, attitude))
}

/// The world a beam is cast in: the scorer's fixed one, or one that movers move in.
pub enum Casting<'a> {
    /// No movers: the world never changes.
    Fixed(&'a World),
    /// Movers: the world is placed at each shot's time.
    Moving(&'a mut World),
}

impl Casting<'_> {
    /// The world at time `t_s`.
    fn at(&mut self, t_s: f64) -> &World {
        match self {
            Casting::Fixed(w) => w,
            Casting::Moving(w) => {
                w.set_time(t_s);
                w
            }
        }
    }
}

/// Every obstacle of the world (scene order, terrain last) with its first
/// detectable shot along `samples`, among the shots up to `until_us`.
pub fn first_detectable(
    scene: &Scene,
    mut casting: Casting<'_>,
    samples: &[PoseSample],
    until_us: u64,
) -> Result<Vec<ObstacleDetectability>, BeamError> {
    let beam = Beam::new(&scene.sensor, scene.seed)?;
    let n = casting.at(0.0).obstacle_count();
    let mut first: Vec<Option<Detectable>> = vec![None; n];
    // Whether obstacle i was detectable in the previous shot (for the run length).
    let mut running = vec![false; n];
    let period_us = 1e6 / scene.sensor.rate_hz;
    let end_us = samples.last().map_or(0, |s| s.t_us).min(until_us);
    let mut cursor = 0usize;
    let mut k: u64 = 0;
    loop {
        // The bench's schedule: shot k at round(k · 10⁶ / rate) µs.
        let t_us = (k as f64 * period_us).round() as u64;
        if t_us > end_us || !period_us.is_finite() {
            break;
        }
        k += 1;
        let Some((position, attitude)) = pose_at(samples, t_us, &mut cursor) else {
            continue;
        };
        let t_s = t_us as f64 * 1e-6;
        let (origin, dir) = beam_ray(&position, &attitude, &scene.sensor);
        let echo = beam.cast(casting.at(t_s), &origin, &dir);
        let mut survive = 1.0;
        let mut seen: Option<(usize, f64, f64)> = None;
        for g in echo.groups.as_slice() {
            let p = g.p_detect * survive;
            if p >= P_REPORT_DETECTABLE {
                seen = Some((g.obstacle, g.range_m, p));
                break;
            }
            survive *= 1.0 - g.p_detect;
        }
        for (i, run) in running.iter_mut().enumerate() {
            let now = seen.is_some_and(|s| s.0 == i);
            if let Some(d) = first[i].as_mut().filter(|_| now) {
                d.shots_total += 1;
                if *run && d.shots_in_a_row == d.shots_total - 1 {
                    d.shots_in_a_row += 1;
                }
            }
            *run = now;
        }
        if let Some((i, range_m, p)) = seen
            && let Some(slot) = first.get_mut(i)
            && slot.is_none()
        {
            *slot = Some(Detectable {
                t_s,
                range_m,
                p_report: p,
                shots_in_a_row: 1,
                shots_total: 1,
            });
        }
    }
    let world = casting.at(0.0);
    Ok((0..n)
        .map(|i| ObstacleDetectability {
            obstacle: world.obstacle_name(i).unwrap_or("?").to_string(),
            obstacle_index: i,
            first: first[i].clone(),
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn poses_interpolate_between_samples_and_not_outside() {
        let s =
            |t_us, x| PoseSample::from_euler(t_us, Vec3::new(x, 0.0, -50.0), 0.0, 0.0, 0.0, 15.0);
        let samples = vec![s(0, 0.0), s(20_000, 0.3), s(40_000, 0.6)];
        let mut c = 0;
        let (p, _) = pose_at(&samples, 30_000, &mut c).expect("inside");
        assert!((p.x - 0.45).abs() < 1e-12);
        assert_eq!(c, 1);
        assert!(pose_at(&samples, 40_000, &mut c).is_some());
        assert!(pose_at(&samples, 40_001, &mut c).is_none());
    }
}
