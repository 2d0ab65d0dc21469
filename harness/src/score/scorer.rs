//! The scorer: one run's poses in, a [`ScoredRun`] out, composed of passes that
//! each do one job (movers, the two static passes of the broad phase, the
//! per-tick records, the route). The geometry is
//! `skybench::world::query::clearance`'s; the passes decide what to ask.
//!
//! Broad phase (see `docs/scoring.md`): the distance from a rigid body to a
//! fixed set is 1-Lipschitz in the largest displacement of any of the body's
//! points, so an exact value `c` at pose `j` bounds the value at pose `k` from
//! below by `c − D(j, k)`, `D = |Δp| + 2 R sin(θ/2)` (R the hull's bounding
//! radius, θ the attitude change). A first pass samples each static obstacle
//! sparsely (whenever the bound has lost half its value), which gives an upper
//! bound on the run's minima; the second pass queries exactly every tick whose
//! lower bound does not clear those minima (or a "near" margin). Every tick that
//! could hold the minimum is therefore computed exactly: the reported minima
//! equal a brute-force evaluation, ties resolved the same way (earliest tick,
//! then lowest obstacle index). Movers are few and always queried exactly.
//! Last, the ground pass: a tick below the ground (terrain or the plane z = 0)
//! is a contact, whatever the clearances say.

use skybench::scene::Scene;
use skybench::world::query::{GROUND_NAME, HullClearance, ObstaclePaths};
use skybench::world::{ObstacleView, World};

use super::probe::Probe;
use super::route::Route;
use super::tally::Tally;
use super::track::Track;
use super::{RunFacts, Score, ScoreError, ScoredRun, ground, movers, records, statics};
use crate::score::PoseSample;

/// Tunables of the scorer.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScoreOptions {
    /// Ticks whose clearance may be below this are queried exactly, so the
    /// per-tick records are exact within it (beyond, they carry a lower bound), metres.
    pub exact_within_m: f64,
    /// Query every obstacle exactly at every tick (no broad phase): the reference for tests.
    pub exhaustive: bool,
}

impl Default for ScoreOptions {
    fn default() -> Self {
        Self {
            exact_within_m: 50.0,
            exhaustive: false,
        }
    }
}

/// The safety minima of a pose stream ([`Scorer::minima`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Minima {
    /// Minimum clearance.
    pub min_clearance: Option<super::ClearanceAt>,
    /// Minimum safety-zone time.
    pub min_safety_time: Option<super::SafetyTimeAt>,
    /// First contact (the plane z = 0 has the index after the obstacles).
    pub collision: Option<super::Collision>,
}

/// Scores runs of one scene.
pub struct Scorer {
    scene_name: String,
    world: World,
    hull: HullClearance,
    paths: ObstaclePaths,
    route: Route,
    options: ScoreOptions,
}

impl std::fmt::Debug for Scorer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Scorer")
            .field("scene", &self.scene_name)
            .field("world", &self.world)
            .field("options", &self.options)
            .finish_non_exhaustive()
    }
}

impl Scorer {
    /// A scorer for a scene, building its world (meshes loaded from disk).
    pub fn new(scene: &Scene) -> Result<Self, ScoreError> {
        Ok(Self::with_world(scene, World::build(scene)?))
    }

    /// A scorer for a scene with an already built world of that scene.
    pub fn with_world(scene: &Scene, world: World) -> Self {
        Self {
            scene_name: scene.name.clone(),
            hull: HullClearance::new(&scene.vehicle.hull),
            paths: ObstaclePaths::new(scene, &world),
            route: Route::new(scene),
            world,
            options: ScoreOptions::default(),
        }
    }

    /// The same scorer with other options.
    pub fn with_options(mut self, options: ScoreOptions) -> Self {
        self.options = options;
        self
    }

    /// The world the scorer queries (obstacles at t = 0).
    pub fn world(&self) -> &World {
        &self.world
    }

    /// Scores a run from its pose samples (time order) and the runner's facts.
    ///
    /// The passes run in this order, which ties depend on: movers, static pass
    /// 1 (sparse), static pass 2 (bounded, with the sweeps), then the reports.
    pub fn score(&self, samples: &[PoseSample], facts: &RunFacts) -> Result<ScoredRun, ScoreError> {
        let track = Track::new(samples)?;
        let views: Vec<ObstacleView<'_>> = self.world.obstacles().collect();
        let (tally, movers) =
            self.passes(&track, &views, self.options.exhaustive, self.near_m())?;
        let ticks = records::tick_records(&track, &tally);
        let route = self.route.score(samples, facts);
        let n = track.ticks();
        let score = Score {
            scene: self.scene_name.clone(),
            ticks: n as u64,
            start_t_s: track.t_s(0),
            end_t_s: track.t_s(n.saturating_sub(1)),
            min_clearance: records::min_clearance(&track, &tally, &views),
            min_safety_time: records::min_safety_time(&track, &tally, &views),
            // The plane z = 0 is no obstacle of the world: it has the index after them.
            collision: records::collision(&track, &tally, &views).map(|mut c| {
                if c.obstacle_index >= views.len() {
                    c.obstacle = GROUND_NAME.to_string();
                }
                c
            }),
            movers,
            waypoints: route.waypoints,
            waypoints_reached: route.waypoints_reached,
            waypoints_reached_runner: route.waypoints_reached_runner,
            flown_path_m: route.flown_path_m,
            planned_path_m: route.planned_path_m,
            time_to_complete_s: route.time_to_complete_s,
            end_reason: facts.end_reason.clone(),
            fsw_failed: facts.fsw_failed,
            fsw_exit: facts.fsw_exit.clone(),
            stalls: facts.stalls,
            sensor: facts.sensor.clone(),
            link: facts.link.clone(),
            fsw: facts.fsw.clone(),
            exact_queries: tally.exact_queries,
            sweep_casts: tally.sweep_casts,
        };
        Ok(ScoredRun { score, ticks })
    }

    /// The safety minima of a pose stream alone (minimum clearance and safety-zone
    /// time, first contact), with pass 2 exact only where a minimum could lie (as
    /// `exact_within_m = 0`): what the attribution asks of a trial manoeuvre, cheaply.
    pub fn minima(&self, samples: &[PoseSample]) -> Result<Minima, ScoreError> {
        let track = Track::new(samples)?;
        let views: Vec<ObstacleView<'_>> = self.world.obstacles().collect();
        let (tally, _) = self.passes(&track, &views, false, 0.0)?;
        Ok(Minima {
            min_clearance: records::min_clearance(&track, &tally, &views),
            min_safety_time: records::min_safety_time(&track, &tally, &views),
            collision: records::collision(&track, &tally, &views),
        })
    }

    /// The passes over a track, in the order ties depend on: movers, static
    /// pass 1 (sparse, or every tick when `exhaustive`), static pass 2 (exact
    /// within `near_m` of a minimum), the ground. Returns the tally and the
    /// movers' scores.
    fn passes(
        &self,
        track: &Track,
        views: &[ObstacleView<'_>],
        exhaustive: bool,
        near_m: f64,
    ) -> Result<(Tally, Vec<super::MoverScore>), ScoreError> {
        let probe = Probe {
            hull: &self.hull,
            paths: &self.paths,
            track,
        };
        let mut tally = Tally::new(track.ticks());
        let movers = movers::score_movers(&probe, views, &mut tally)?;
        let statics: Vec<&ObstacleView<'_>> = views
            .iter()
            .filter(|v| !self.paths.is_mover(v.index))
            .collect();
        let sparse = statics::sample_sparsely(&probe, &statics, exhaustive, &mut tally)?;
        statics::refine(&probe, &statics, &sparse, near_m, &mut tally)?;
        ground::touch_ground(track, self.world.ground(), &mut tally);
        Ok((tally, movers))
    }

    /// The near margin of pass 2, metres (0 when the option is not finite).
    fn near_m(&self) -> f64 {
        if self.options.exact_within_m.is_finite() {
            self.options.exact_within_m
        } else {
            0.0
        }
    }
}
