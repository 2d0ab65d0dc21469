//! The mission side of a score: waypoints reached per the poses and per the
//! runner, flown and planned path lengths, time to complete.

use skybench::scene::Scene;
use skybench::scene::Vec3;

use super::{PoseSample, RunFacts, WaypointScore, arr};

/// The planned route of a scene: start and waypoints with their acceptance radii.
#[derive(Debug, Clone)]
pub(super) struct Route {
    start: Vec3,
    waypoints: Vec<(Vec3, f64)>,
}

/// What a run made of the route.
pub(super) struct RouteScore {
    pub waypoints: Vec<WaypointScore>,
    pub waypoints_reached: usize,
    pub waypoints_reached_runner: usize,
    pub flown_path_m: f64,
    pub planned_path_m: f64,
    pub time_to_complete_s: Option<f64>,
}

impl Route {
    /// The route of a scene (`expect.waypoint_radius_m`, if valid, overrides every radius).
    pub fn new(scene: &Scene) -> Self {
        let radius_override = scene
            .expect
            .waypoint_radius_m
            .filter(|r| r.is_finite() && *r >= 0.0);
        Self {
            start: scene.vehicle.position,
            waypoints: scene
                .mission
                .waypoints
                .iter()
                .map(|w| (w.position, radius_override.unwrap_or(w.acceptance_radius_m)))
                .collect(),
        }
    }

    /// Scores the route of a run.
    pub fn score(&self, samples: &[PoseSample], facts: &RunFacts) -> RouteScore {
        let waypoints = self.waypoints_of(samples, facts);
        let waypoints_reached = waypoints.iter().filter(|w| w.reached_t_s.is_some()).count();
        let waypoints_reached_runner = waypoints.iter().filter(|w| w.runner_reached).count();
        let time_to_complete_s = if !waypoints.is_empty() && waypoints_reached == waypoints.len() {
            waypoints.last().and_then(|w| w.reached_t_s)
        } else {
            None
        };
        let flown_path_m = samples
            .windows(2)
            .map(|w| (w[1].position - w[0].position).norm())
            .sum();
        let mut planned_path_m = 0.0;
        let mut from = self.start;
        for (p, _) in &self.waypoints {
            planned_path_m += (p - from).norm();
            from = *p;
        }
        RouteScore {
            waypoints,
            waypoints_reached,
            waypoints_reached_runner,
            flown_path_m,
            planned_path_m,
            time_to_complete_s,
        }
    }

    /// Waypoints reached in mission order, from the poses (horizontal distance
    /// within the radius) and from the runner.
    fn waypoints_of(&self, samples: &[PoseSample], facts: &RunFacts) -> Vec<WaypointScore> {
        let mut from = 0usize;
        let mut blocked = false;
        self.waypoints
            .iter()
            .enumerate()
            .map(|(i, (p, radius))| {
                let mut reached = None;
                let mut min_d: Option<f64> = None;
                if !blocked {
                    for (k, s) in samples.iter().enumerate().skip(from) {
                        let d =
                            ((s.position.x - p.x).powi(2) + (s.position.y - p.y).powi(2)).sqrt();
                        min_d = Some(min_d.map_or(d, |m| m.min(d)));
                        if d <= *radius {
                            reached = Some(s.t_us as f64 * 1e-6);
                            from = k;
                            break;
                        }
                    }
                    blocked = reached.is_none();
                }
                let runner = facts.waypoints_reached.iter().find(|r| r.index == i);
                WaypointScore {
                    index: i,
                    position: arr(p),
                    radius_m: *radius,
                    reached_t_s: reached,
                    min_distance_m: min_d,
                    runner_reached: runner.is_some(),
                    runner_t_s: runner.and_then(|r| r.t_us).map(|t| t as f64 * 1e-6),
                }
            })
            .collect()
    }
}
