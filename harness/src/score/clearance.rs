//! The clearance engine: exact parry queries where they can matter, a proven
//! lower bound everywhere else, and shape casts between ticks.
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

use parry3d::math::{Pose, Vector};
use parry3d::query::{
    ClosestPoints, NonlinearRigidMotion, ShapeCastOptions, cast_shapes, cast_shapes_nonlinear,
    closest_points,
};
use parry3d::shape::SharedShape;
use skybench::frames::{from_glam, pose_to_glam, to_glam};
use skybench::scene::Vec3;
use skybench::scene::model::{Hull, Motion, Scene};
use skybench::world::{ObstacleView, World, position_at};

use super::{
    ClearanceAt, ClearanceRecord, Collision, ContactSource, MoverScore, PoseSample, RunFacts,
    SafetyTimeAt, Score, ScoreError, ScoredRun, WaypointScore, arr,
};

/// Slack subtracted from every lower bound, metres: parry works in f32, so an
/// exact value may sit a little below its real-number bound. Larger slack only
/// costs queries, never correctness.
const BOUND_SLACK_M: f64 = 1e-3;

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

/// The hull as a parry shape in body axes (FRD, centred on the reference point).
/// Degenerate sizes (the scene loader rejects them) become a 1 cm ball, never a panic.
pub fn hull_shape(hull: &Hull) -> SharedShape {
    let pos = |v: f64| {
        if v.is_finite() && v > 0.0 {
            v as f32
        } else {
            0.01
        }
    };
    match *hull {
        Hull::Sphere { radius_m } => SharedShape::ball(pos(radius_m)),
        Hull::Capsule {
            radius_m,
            half_length_m,
        } => SharedShape::capsule_y(
            if half_length_m.is_finite() {
                half_length_m.max(0.0) as f32
            } else {
                0.0
            },
            pos(radius_m),
        ),
        Hull::Box { half_extents_m } => SharedShape::cuboid(
            pos(half_extents_m.x),
            pos(half_extents_m.y),
            pos(half_extents_m.z),
        ),
    }
}

/// Radius of the sphere about the reference point that a rotation of the hull
/// moves its points on (0 for a sphere: rotating it moves nothing).
fn rotation_radius(hull: &Hull) -> f64 {
    let fin = |v: f64| if v.is_finite() { v.abs() } else { 0.0 };
    match *hull {
        Hull::Sphere { .. } => 0.0,
        Hull::Capsule {
            radius_m,
            half_length_m,
        } => fin(radius_m) + fin(half_length_m),
        Hull::Box { half_extents_m: h } => {
            (fin(h.x).powi(2) + fin(h.y).powi(2) + fin(h.z).powi(2)).sqrt()
        }
    }
}

/// Scores runs of one scene.
pub struct Scorer {
    scene_name: String,
    world: World,
    hull: SharedShape,
    hull_is_sphere: bool,
    rot_radius: f64,
    /// Motion of each obstacle index that moves, with its start position.
    motions: Vec<Option<(Motion, Vec3)>>,
    start: Vec3,
    waypoints: Vec<(Vec3, f64)>,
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

/// An exact hull–obstacle query at one tick.
#[derive(Debug, Clone, Copy)]
struct Exact {
    dist: f64,
    /// Hull point and obstacle point, NED (none when intersecting).
    points: Option<(Vec3, Vec3)>,
}

/// The best exact value of a tick so far.
#[derive(Debug, Clone, Copy)]
struct TickBest {
    dist: f64,
    obstacle: usize,
    points: Option<(Vec3, Vec3)>,
}

/// Running minimum over exact evaluations, lexicographic on (value, tick, obstacle).
#[derive(Debug, Clone, Copy)]
struct Min {
    value: f64,
    tick: usize,
    obstacle: usize,
    dist: f64,
    points: Option<(Vec3, Vec3)>,
}

fn better(a: &Option<Min>, value: f64, tick: usize, obstacle: usize) -> bool {
    match a {
        None => true,
        Some(m) => (value, tick, obstacle) < (m.value, m.tick, m.obstacle),
    }
}

impl Scorer {
    /// A scorer for a scene, building its world (meshes loaded from disk).
    pub fn new(scene: &Scene) -> Result<Self, ScoreError> {
        Ok(Self::with_world(scene, World::build(scene)?))
    }

    /// A scorer for a scene with an already built world of that scene.
    pub fn with_world(scene: &Scene, world: World) -> Self {
        let mut motions: Vec<Option<(Motion, Vec3)>> = scene
            .obstacles
            .iter()
            .map(|o| o.motion.as_ref().map(|m| (m.clone(), position_at(m, 0.0))))
            .collect();
        motions.resize(world.obstacle_count().max(motions.len()), None);
        let radius_override = scene
            .expect
            .waypoint_radius_m
            .filter(|r| r.is_finite() && *r >= 0.0);
        Self {
            scene_name: scene.name.clone(),
            hull: hull_shape(&scene.vehicle.hull),
            hull_is_sphere: matches!(scene.vehicle.hull, Hull::Sphere { .. }),
            rot_radius: rotation_radius(&scene.vehicle.hull),
            world,
            motions,
            start: scene.vehicle.position,
            waypoints: scene
                .mission
                .waypoints
                .iter()
                .map(|w| (w.position, radius_override.unwrap_or(w.acceptance_radius_m)))
                .collect(),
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

    /// World pose of obstacle `view` at time `t_s`: movers translate rigidly along
    /// their path exactly as [`World::set_time`] places them.
    fn obstacle_pose(&self, view: &ObstacleView<'_>, t_s: f64) -> Pose {
        match self.motions.get(view.index).and_then(|m| m.as_ref()) {
            Some((motion, p0)) => {
                let mut pose = view.pose;
                pose.translation += to_glam(&(position_at(motion, t_s) - p0));
                pose
            }
            None => view.pose,
        }
    }

    fn is_mover(&self, index: usize) -> bool {
        self.motions.get(index).is_some_and(|m| m.is_some())
    }

    /// Exact clearance between the hull at `veh` and an obstacle at `obs`.
    fn exact(&self, view: &ObstacleView<'_>, veh: &Pose, obs: &Pose) -> Result<Exact, ScoreError> {
        match closest_points(veh, self.hull.as_ref(), obs, view.shape, f32::MAX) {
            Ok(ClosestPoints::Intersecting) => Ok(Exact {
                dist: 0.0,
                points: None,
            }),
            Ok(ClosestPoints::WithinMargin(a, b)) => {
                let (a, b) = (from_glam(a), from_glam(b));
                Ok(Exact {
                    dist: (b - a).norm(),
                    points: Some((a, b)),
                })
            }
            // Disjoint beyond f32::MAX cannot happen for finite poses; say "far".
            Ok(ClosestPoints::Disjoint) => Ok(Exact {
                dist: f32::MAX as f64,
                points: None,
            }),
            Err(_) => Err(ScoreError::Unsupported {
                obstacle: view.name.to_string(),
                query: "compute closest points of",
            }),
        }
    }

    /// First contact inside the tick `k → k+1`, as a fraction of the tick.
    fn sweep(
        &self,
        view: &ObstacleView<'_>,
        a: &(Pose, &PoseSample),
        b: &(Pose, &PoseSample),
        obs_a: &Pose,
        obs_b: &Pose,
    ) -> Result<Option<f64>, ScoreError> {
        let unsupported = || ScoreError::Unsupported {
            obstacle: view.name.to_string(),
            query: "shape-cast",
        };
        // Velocities per tick, so the time of impact is the fraction of the tick.
        let v_veh = b.0.translation - a.0.translation;
        let v_obs = obs_b.translation - obs_a.translation;
        let turn = (b.1.attitude * a.1.attitude.inverse()).scaled_axis();
        let hit = if self.hull_is_sphere || turn.norm() < 1e-12 {
            let opts = ShapeCastOptions {
                max_time_of_impact: 1.0,
                ..ShapeCastOptions::default()
            };
            cast_shapes(
                &a.0,
                v_veh,
                self.hull.as_ref(),
                obs_a,
                v_obs,
                view.shape,
                opts,
            )
            .map_err(|_| unsupported())?
        } else {
            let m1 = NonlinearRigidMotion::new(a.0, Vector::ZERO, v_veh, to_glam(&turn));
            let m2 = NonlinearRigidMotion::new(*obs_a, Vector::ZERO, v_obs, Vector::ZERO);
            cast_shapes_nonlinear(&m1, self.hull.as_ref(), &m2, view.shape, 0.0, 1.0, true)
                .map_err(|_| unsupported())?
        };
        Ok(hit.map(|h| (h.time_of_impact as f64).clamp(0.0, 1.0)))
    }

    /// Largest displacement of any hull point between two samples, metres.
    fn displacement(&self, a: &PoseSample, b: &PoseSample) -> f64 {
        let theta = a.attitude.angle_to(&b.attitude);
        (b.position - a.position).norm() + 2.0 * self.rot_radius * (0.5 * theta).sin().abs()
    }

    /// Scores a run from its pose samples (time order) and the runner's facts.
    pub fn score(&self, samples: &[PoseSample], facts: &RunFacts) -> Result<ScoredRun, ScoreError> {
        check_samples(samples)?;
        let views: Vec<ObstacleView<'_>> = self.world.obstacles().collect();
        let n = samples.len();
        let t_s = |k: usize| samples.get(k).map_or(0.0, |s| s.t_us as f64 * 1e-6);
        let veh: Vec<Pose> = samples
            .iter()
            .map(|s| pose_to_glam(&s.position, &s.attitude))
            .collect();
        let speed: Vec<f64> = samples.iter().map(|s| s.ground_velocity.norm()).collect();
        let mut exact_queries = 0u64;
        let mut sweep_casts = 0u64;

        // Upper bounds on the minima (min clearance, min safety time), lowered by every exact value.
        let mut min_c: Option<Min> = None;
        let mut min_t: Option<Min> = None;
        let mut best: Vec<Option<TickBest>> = vec![None; n];
        let mut contact: Option<(f64, usize, usize, ContactSource)> = None; // (t_s, obstacle, tick, source)
        let note = |k: usize,
                    o: usize,
                    e: &Exact,
                    min_c: &mut Option<Min>,
                    min_t: &mut Option<Min>,
                    best: &mut [Option<TickBest>]| {
            if better(min_c, e.dist, k, o) {
                *min_c = Some(Min {
                    value: e.dist,
                    tick: k,
                    obstacle: o,
                    dist: e.dist,
                    points: e.points,
                });
            }
            let v = speed.get(k).copied().unwrap_or(0.0);
            if v > 0.0 && better(min_t, e.dist / v, k, o) {
                *min_t = Some(Min {
                    value: e.dist / v,
                    tick: k,
                    obstacle: o,
                    dist: e.dist,
                    points: e.points,
                });
            }
            if let Some(slot) = best.get_mut(k)
                && slot.is_none_or(|b| e.dist < b.dist)
            {
                *slot = Some(TickBest {
                    dist: e.dist,
                    obstacle: o,
                    points: e.points,
                });
            }
        };

        // Movers: exact at every tick (they are few); CPA and tau from the same values.
        let mut movers = Vec::new();
        let mut tick_tau: Vec<Option<f64>> = vec![None; n];
        let mut mover_prev: Vec<f64> = Vec::new();
        for view in views.iter().filter(|v| self.is_mover(v.index)) {
            let mut cpa: Option<(f64, usize)> = None;
            let mut tau_min: Option<(f64, usize)> = None;
            mover_prev.clear();
            for k in 0..n {
                let obs = self.obstacle_pose(view, t_s(k));
                let e = self.exact(view, &veh[k], &obs)?;
                exact_queries += 1;
                note(k, view.index, &e, &mut min_c, &mut min_t, &mut best);
                if e.dist <= 0.0 && contact.is_none_or(|c| (t_s(k), view.index) < (c.0, c.1)) {
                    contact = Some((t_s(k), view.index, k, ContactSource::Tick));
                }
                if cpa.is_none_or(|c| e.dist < c.0) {
                    cpa = Some((e.dist, k));
                }
                if let (Some(tau), Some(s)) = (self.tau(view, &e, &samples[k]), tick_tau.get_mut(k))
                {
                    *s = Some(s.map_or(tau, |x: f64| x.min(tau)));
                    if tau_min.is_none_or(|m| tau < m.0) {
                        tau_min = Some((tau, k));
                    }
                }
                mover_prev.push(e.dist);
                // Continuous check over k-1 → k with the relative motion.
                if k > 0 {
                    let reach = self.displacement(&samples[k - 1], &samples[k])
                        + (obs.translation - self.obstacle_pose(view, t_s(k - 1)).translation)
                            .length() as f64;
                    let lo = mover_prev.get(k - 1).copied().unwrap_or(0.0).max(e.dist);
                    if lo - reach - BOUND_SLACK_M <= 0.0 {
                        sweep_casts += 1;
                        let obs_a = self.obstacle_pose(view, t_s(k - 1));
                        if let Some(f) = self.sweep(
                            view,
                            &(veh[k - 1], &samples[k - 1]),
                            &(veh[k], &samples[k]),
                            &obs_a,
                            &obs,
                        )? {
                            let t = t_s(k - 1) + f * (t_s(k) - t_s(k - 1));
                            if contact.is_none_or(|c| (t, view.index) < (c.0, c.1)) {
                                contact = Some((t, view.index, k - 1, ContactSource::Sweep));
                            }
                        }
                    }
                }
            }
            if let Some((c, k)) = cpa {
                movers.push(MoverScore {
                    obstacle: view.name.to_string(),
                    obstacle_index: view.index,
                    cpa_m: c,
                    cpa_t_s: t_s(k),
                    min_tau_s: tau_min.map(|m| m.0),
                    min_tau_t_s: tau_min.map(|m| t_s(m.1)),
                });
            }
        }

        // Static obstacles, pass 1: sparse exact samples (whenever the bound has lost half).
        let statics: Vec<&ObstacleView<'_>> =
            views.iter().filter(|v| !self.is_mover(v.index)).collect();
        let mut samples1: Vec<Vec<(usize, Exact)>> = Vec::with_capacity(statics.len());
        for view in &statics {
            let mut list: Vec<(usize, Exact)> = Vec::new();
            for k in 0..n {
                let need = match list.last() {
                    None => true,
                    Some((j, e)) => {
                        let lo =
                            e.dist - self.displacement(&samples[*j], &samples[k]) - BOUND_SLACK_M;
                        self.options.exhaustive || lo < 0.5 * e.dist
                    }
                };
                if need {
                    let e = self.exact(view, &veh[k], &view.pose)?;
                    exact_queries += 1;
                    note(k, view.index, &e, &mut min_c, &mut min_t, &mut best);
                    list.push((k, e));
                }
            }
            samples1.push(list);
        }

        // Pass 2: exact wherever the bound could undercut a minimum or the near margin.
        let near = if self.options.exact_within_m.is_finite() {
            self.options.exact_within_m
        } else {
            0.0
        };
        let mut tick_bound: Vec<f64> = vec![f64::INFINITY; n];
        for (view, list) in statics.iter().zip(&samples1) {
            let mut last: Option<(usize, f64)> = None;
            let mut next_i = 0usize;
            let mut prev_value = f64::INFINITY;
            for k in 0..n {
                while list.get(next_i).is_some_and(|(j, _)| *j < k) {
                    next_i += 1;
                }
                let value = match list.get(next_i) {
                    Some((j, e)) if *j == k => {
                        last = Some((k, e.dist));
                        e.dist
                    }
                    next => {
                        let mut lo = f64::NEG_INFINITY;
                        if let Some((j, c)) = last {
                            lo = lo.max(
                                c - self.displacement(&samples[j], &samples[k]) - BOUND_SLACK_M,
                            );
                        }
                        if let Some((j, e)) = next {
                            lo = lo.max(
                                e.dist
                                    - self.displacement(&samples[k], &samples[*j])
                                    - BOUND_SLACK_M,
                            );
                        }
                        let v = speed[k];
                        let need = lo < near
                            || min_c.is_none_or(|m| lo <= m.value)
                            || (v > 0.0 && min_t.is_none_or(|m| lo / v <= m.value));
                        if need {
                            let e = self.exact(view, &veh[k], &view.pose)?;
                            exact_queries += 1;
                            note(k, view.index, &e, &mut min_c, &mut min_t, &mut best);
                            last = Some((k, e.dist));
                            e.dist
                        } else {
                            if let Some(b) = tick_bound.get_mut(k) {
                                *b = b.min(lo);
                            }
                            lo.max(0.0)
                        }
                    }
                };
                if value <= 0.0 && contact.is_none_or(|c| (t_s(k), view.index) < (c.0, c.1)) {
                    contact = Some((t_s(k), view.index, k, ContactSource::Tick));
                }
                // Continuous check over k-1 → k: only if the hull could have touched on the way.
                if k > 0
                    && prev_value.max(value)
                        - self.displacement(&samples[k - 1], &samples[k])
                        - BOUND_SLACK_M
                        <= 0.0
                {
                    sweep_casts += 1;
                    if let Some(f) = self.sweep(
                        view,
                        &(veh[k - 1], &samples[k - 1]),
                        &(veh[k], &samples[k]),
                        &view.pose,
                        &view.pose,
                    )? {
                        let t = t_s(k - 1) + f * (t_s(k) - t_s(k - 1));
                        if contact.is_none_or(|c| (t, view.index) < (c.0, c.1)) {
                            contact = Some((t, view.index, k - 1, ContactSource::Sweep));
                        }
                    }
                }
                prev_value = value;
            }
        }

        let name = |o: usize| {
            views
                .iter()
                .find(|v| v.index == o)
                .map_or_else(|| format!("#{o}"), |v| v.name.to_string())
        };
        let ticks: Vec<ClearanceRecord> = (0..n)
            .map(|k| {
                let b = best[k];
                let bound = tick_bound[k].max(0.0);
                let exact = b.is_some_and(|b| b.dist <= bound);
                let clearance = match b {
                    Some(b) => Some(b.dist.min(bound)),
                    None if bound.is_finite() => Some(bound),
                    None => None,
                };
                let v = speed[k];
                ClearanceRecord {
                    t_us: samples[k].t_us,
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
                    tau_s: tick_tau[k],
                }
            })
            .collect();

        let min_clearance = min_c.map(|m| ClearanceAt {
            clearance_m: m.dist,
            t_us: samples[m.tick].t_us,
            t_s: t_s(m.tick),
            obstacle: name(m.obstacle),
            obstacle_index: m.obstacle,
            vehicle_position: arr(&samples[m.tick].position),
            hull_point: m.points.map(|p| arr(&p.0)),
            obstacle_point: m.points.map(|p| arr(&p.1)),
        });
        let min_safety_time = min_t.map(|m| SafetyTimeAt {
            safety_time_s: m.value,
            t_us: samples[m.tick].t_us,
            t_s: t_s(m.tick),
            clearance_m: m.dist,
            ground_speed_mps: speed[m.tick],
            obstacle: name(m.obstacle),
        });
        let collision = contact.map(|(t, o, k, source)| {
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
                obstacle: name(o),
                obstacle_index: o,
                vehicle_position: arr(&(a.position + (b.position - a.position) * f)),
                source,
            }
        });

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

        let score = Score {
            scene: self.scene_name.clone(),
            ticks: n as u64,
            start_t_s: t_s(0),
            end_t_s: t_s(n.saturating_sub(1)),
            min_clearance,
            min_safety_time,
            collision,
            movers,
            waypoints,
            waypoints_reached,
            waypoints_reached_runner,
            flown_path_m,
            planned_path_m,
            time_to_complete_s,
            end_reason: facts.end_reason.clone(),
            fsw_failed: facts.fsw_failed,
            fsw_exit: facts.fsw_exit.clone(),
            stalls: facts.stalls,
            sensor: facts.sensor.clone(),
            link: facts.link.clone(),
            fsw: facts.fsw.clone(),
            exact_queries,
            sweep_casts,
        };
        Ok(ScoredRun { score, ticks })
    }

    /// TCAS tau against a mover at one tick: −range / range-rate while closing.
    /// The range is the clearance; its rate is the relative velocity along the
    /// separation direction (exact for the distance between translating convex sets).
    fn tau(&self, view: &ObstacleView<'_>, e: &Exact, s: &PoseSample) -> Option<f64> {
        let (a, b) = e.points?;
        let sep = b - a;
        let r = sep.norm();
        if r.is_nan() || r <= 0.0 {
            return None;
        }
        let (motion, _) = self.motions.get(view.index)?.as_ref()?;
        let t = s.t_us as f64 * 1e-6;
        // Central difference over ±1 ms; one-sided at t = 0 (paths are piecewise linear).
        let h = 1e-3;
        let (t0, t1) = ((t - h).max(0.0), t + h);
        let v_obs = (position_at(motion, t1) - position_at(motion, t0)) / (t1 - t0);
        let rate = (sep / r).dot(&(v_obs - s.ground_velocity));
        (rate < 0.0).then(|| -r / rate)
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

/// Refuses samples with non-finite numbers or times going backwards.
fn check_samples(samples: &[PoseSample]) -> Result<(), ScoreError> {
    let mut prev = 0u64;
    for (index, s) in samples.iter().enumerate() {
        let bad = |what: &str| ScoreError::BadSample {
            index,
            t_us: s.t_us,
            what: what.to_string(),
        };
        if !s.position.iter().all(|c| c.is_finite()) {
            return Err(bad("position is not finite"));
        }
        if !s.ground_velocity.iter().all(|c| c.is_finite()) {
            return Err(bad("ground velocity is not finite"));
        }
        if !s.attitude.coords.iter().all(|c| c.is_finite()) {
            return Err(bad("attitude is not finite"));
        }
        if index > 0 && s.t_us < prev {
            return Err(bad("time goes backwards"));
        }
        prev = s.t_us;
    }
    Ok(())
}
