//! The clearance queries: how far the hull is from an obstacle at a pose
//! (parry closest points), where inside a tick it first touches one (shape
//! casts), how far any hull point can move between two poses (the bound the
//! scorer's broad phase rests on), and where an obstacle is at any time without
//! setting the world's clock. The scorer (`skybench_harness::score`) decides
//! which of these to ask and keeps the minima; every number comes from here.

use nalgebra::UnitQuaternion;
use parry3d::math::{Pose, Vector};
use parry3d::query::{
    ClosestPoints, NonlinearRigidMotion, ShapeCastOptions, cast_shapes, cast_shapes_nonlinear,
    closest_points,
};
use parry3d::shape::SharedShape;

use super::hull::{hull_shape, rotation_radius};
use crate::frames::{from_glam, to_glam};
use crate::scene::{Hull, Motion, Scene, Vec3};
use crate::world::{MAX_COORD_M, ObstacleView, World, position_at, within_bounds};

/// A clearance query parry has no algorithm for (hull against this obstacle's shape).
#[derive(Debug, Clone, thiserror::Error)]
#[error("clearance: obstacle `{obstacle}`: parry cannot {query} the hull against its shape")]
pub struct Unsupported {
    /// Obstacle name.
    pub obstacle: String,
    /// Which query, as a verb phrase ("shape-cast").
    pub query: &'static str,
}

/// Why a clearance query was not made.
#[derive(Debug, Clone, thiserror::Error)]
pub enum QueryError {
    /// Parry has no algorithm for the pair.
    #[error(transparent)]
    Unsupported(#[from] Unsupported),
    /// A pose is not finite or beyond [`MAX_COORD_M`]: parry (f32) would get an
    /// infinity, on which its GJK asserts. Refused before the call.
    #[error(
        "clearance: obstacle `{obstacle}`: the {what} pose is not finite or not within ±{MAX_COORD_M:e} m (parry works in f32); not queried"
    )]
    OutOfRange {
        /// Obstacle name.
        obstacle: String,
        /// Whose pose ("vehicle", "obstacle").
        what: &'static str,
    },
}

/// Whether parry can take `pose`: finite rotation, translation within bounds.
fn pose_ok(pose: &Pose) -> bool {
    pose.rotation.is_finite() && within_bounds(&from_glam(pose.translation))
}

/// Refuses the query when a vehicle or obstacle pose is out of parry's range.
fn check_poses(view: &ObstacleView<'_>, veh: &[&Pose], obs: &[&Pose]) -> Result<(), QueryError> {
    let out = |what| QueryError::OutOfRange {
        obstacle: view.name.to_string(),
        what,
    };
    if !veh.iter().all(|p| pose_ok(p)) {
        return Err(out("vehicle"));
    }
    if !obs.iter().all(|p| pose_ok(p)) {
        return Err(out("obstacle"));
    }
    Ok(())
}

/// An exact hull–obstacle separation at one pose.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Separation {
    /// Distance, metres (0 = touching or intersecting).
    pub dist: f64,
    /// Hull point and obstacle point, NED (none when intersecting).
    pub points: Option<(Vec3, Vec3)>,
}

/// The scene's hull, ready for clearance queries.
#[derive(Clone)]
pub struct HullClearance {
    hull: SharedShape,
    is_sphere: bool,
    rot_radius: f64,
}

impl std::fmt::Debug for HullClearance {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("HullClearance")
            .field("is_sphere", &self.is_sphere)
            .field("rot_radius", &self.rot_radius)
            .finish_non_exhaustive()
    }
}

impl HullClearance {
    /// Queries for this hull.
    pub fn new(hull: &Hull) -> Self {
        Self {
            hull: hull_shape(hull),
            is_sphere: matches!(hull, Hull::Sphere { .. }),
            rot_radius: rotation_radius(hull),
        }
    }

    /// Exact clearance between the hull at `veh` and obstacle `view` at `obs`.
    pub fn distance(
        &self,
        view: &ObstacleView<'_>,
        veh: &Pose,
        obs: &Pose,
    ) -> Result<Separation, QueryError> {
        check_poses(view, &[veh], &[obs])?;
        match closest_points(veh, self.hull.as_ref(), obs, view.shape, f32::MAX) {
            Ok(ClosestPoints::Intersecting) => Ok(Separation {
                dist: 0.0,
                points: None,
            }),
            Ok(ClosestPoints::WithinMargin(a, b)) => {
                let (a, b) = (from_glam(a), from_glam(b));
                Ok(Separation {
                    dist: (b - a).norm(),
                    points: Some((a, b)),
                })
            }
            // Disjoint beyond f32::MAX cannot happen for finite poses; say "far".
            Ok(ClosestPoints::Disjoint) => Ok(Separation {
                dist: f32::MAX as f64,
                points: None,
            }),
            Err(_) => Err(Unsupported {
                obstacle: view.name.to_string(),
                query: "compute closest points of",
            }
            .into()),
        }
    }

    /// First contact of the hull with obstacle `view` while both move from
    /// pose `[0]` to pose `[1]` of a tick, as a fraction of the tick.
    pub fn first_contact(
        &self,
        view: &ObstacleView<'_>,
        veh: [&Pose; 2],
        attitude: [&UnitQuaternion<f64>; 2],
        obs: [&Pose; 2],
    ) -> Result<Option<f64>, QueryError> {
        check_poses(view, &veh, &obs)?;
        let unsupported = || Unsupported {
            obstacle: view.name.to_string(),
            query: "shape-cast",
        };
        let ([veh_a, veh_b], [obs_a, obs_b]) = (veh, obs);
        // Velocities per tick, so the time of impact is the fraction of the tick.
        let v_veh = veh_b.translation - veh_a.translation;
        let v_obs = obs_b.translation - obs_a.translation;
        let turn = (attitude[1] * attitude[0].inverse()).scaled_axis();
        if !turn.iter().all(|c| c.is_finite()) {
            return Err(QueryError::OutOfRange {
                obstacle: view.name.to_string(),
                what: "vehicle",
            });
        }
        let hit = if self.is_sphere || turn.norm() < 1e-12 {
            let opts = ShapeCastOptions {
                max_time_of_impact: 1.0,
                ..ShapeCastOptions::default()
            };
            cast_shapes(
                veh_a,
                v_veh,
                self.hull.as_ref(),
                obs_a,
                v_obs,
                view.shape,
                opts,
            )
            .map_err(|_| unsupported())?
        } else {
            let m1 = NonlinearRigidMotion::new(*veh_a, Vector::ZERO, v_veh, to_glam(&turn));
            let m2 = NonlinearRigidMotion::new(*obs_a, Vector::ZERO, v_obs, Vector::ZERO);
            cast_shapes_nonlinear(&m1, self.hull.as_ref(), &m2, view.shape, 0.0, 1.0, true)
                .map_err(|_| unsupported())?
        };
        Ok(hit.map(|h| (h.time_of_impact as f64).clamp(0.0, 1.0)))
    }

    /// Largest displacement of any hull point between two vehicle poses
    /// (position, attitude), metres: `|Δp| + 2 R sin(θ/2)`. Clearance to a
    /// fixed set is 1-Lipschitz in it, which is what makes a bound from one
    /// exact value valid at another pose.
    pub fn displacement(&self, position: [&Vec3; 2], attitude: [&UnitQuaternion<f64>; 2]) -> f64 {
        let theta = attitude[0].angle_to(attitude[1]);
        (position[1] - position[0]).norm() + 2.0 * self.rot_radius * (0.5 * theta).sin().abs()
    }
}

/// Where every obstacle is at any time, relative to the world at t = 0, without
/// moving the world: movers translate rigidly along their path exactly as
/// [`World::set_time`] places them.
#[derive(Debug, Clone)]
pub struct ObstaclePaths {
    /// Motion of each obstacle index that moves, with its start position.
    motions: Vec<Option<(Motion, Vec3)>>,
}

impl ObstaclePaths {
    /// The paths of a scene's obstacles, indexed like `world` (built from that scene).
    pub fn new(scene: &Scene, world: &World) -> Self {
        let mut motions: Vec<Option<(Motion, Vec3)>> = scene
            .obstacles
            .iter()
            .map(|o| o.motion.as_ref().map(|m| (m.clone(), position_at(m, 0.0))))
            .collect();
        motions.resize(world.obstacle_count().max(motions.len()), None);
        Self { motions }
    }

    /// World pose of obstacle `view` (seen at t = 0) at time `t_s`.
    pub fn pose_at(&self, view: &ObstacleView<'_>, t_s: f64) -> Pose {
        match self.motions.get(view.index).and_then(|m| m.as_ref()) {
            Some((motion, p0)) => {
                let mut pose = view.pose;
                pose.translation += to_glam(&(position_at(motion, t_s) - p0));
                pose
            }
            None => view.pose,
        }
    }

    /// The path of obstacle `index`, if it moves.
    pub fn motion(&self, index: usize) -> Option<&Motion> {
        self.motions.get(index)?.as_ref().map(|(m, _)| m)
    }

    /// Whether obstacle `index` moves.
    pub fn is_mover(&self, index: usize) -> bool {
        self.motion(index).is_some()
    }
}
