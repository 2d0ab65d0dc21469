//! The scorer's counted queries: every exact distance and every sweep a pass
//! makes goes through [`Probe`], so each is counted, and its result noted in
//! the [`Tally`], in one place. The geometry itself is
//! `skybench::world::query::clearance`'s.

use parry3d::math::Pose;
use skybench::world::ObstacleView;
use skybench::world::query::{HullClearance, ObstaclePaths, Separation};

use super::ContactSource;
use super::ScoreError;
use super::tally::Tally;
use super::track::Track;

/// Slack subtracted from every lower bound, metres: parry works in f32, so an
/// exact value may sit a little below its real-number bound. Larger slack only
/// costs queries, never correctness.
pub(super) const BOUND_SLACK_M: f64 = 1e-3;

/// The hull queries, the obstacle paths and the track one run is scored on.
pub(super) struct Probe<'a> {
    pub hull: &'a HullClearance,
    pub paths: &'a ObstaclePaths,
    pub track: &'a Track<'a>,
}

impl Probe<'_> {
    /// Exact clearance of obstacle `view`, placed at `obs`, at tick `k`: counted
    /// and taken into the minima.
    pub fn exact(
        &self,
        view: &ObstacleView<'_>,
        k: usize,
        obs: &Pose,
        tally: &mut Tally,
    ) -> Result<Separation, ScoreError> {
        let e = self.hull.distance(view, &self.track.veh[k], obs)?;
        tally.exact_queries += 1;
        let v = self.track.speed.get(k).copied().unwrap_or(0.0);
        tally.note(k, view.index, &e, v);
        Ok(e)
    }

    /// Largest displacement of any hull point between samples `j` and `k`, metres.
    pub fn displacement(&self, j: usize, k: usize) -> f64 {
        let (a, b) = (&self.track.samples[j], &self.track.samples[k]);
        self.hull
            .displacement([&a.position, &b.position], [&a.attitude, &b.attitude])
    }

    /// Continuous check over tick `k−1 → k` (k ≥ 1) against obstacle `view`
    /// moving from `obs[0]` to `obs[1]`: counted, a hit taken as a contact.
    pub fn sweep(
        &self,
        view: &ObstacleView<'_>,
        k: usize,
        obs: [&Pose; 2],
        tally: &mut Tally,
    ) -> Result<(), ScoreError> {
        tally.sweep_casts += 1;
        let (track, j) = (self.track, k - 1);
        let (a, b) = (&track.samples[j], &track.samples[k]);
        let veh = [&track.veh[j], &track.veh[k]];
        if let Some(f) = self
            .hull
            .first_contact(view, veh, [&a.attitude, &b.attitude], obs)?
        {
            let t = track.t_s(j) + f * (track.t_s(k) - track.t_s(j));
            tally.touch(t, view.index, j, ContactSource::Sweep);
        }
        Ok(())
    }
}
