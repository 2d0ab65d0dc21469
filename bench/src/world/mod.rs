//! The Rapier/Parry world built from a scene: colliders, movers, and (in
//! [`query`]) every geometric query against them.
//!
//! Every obstacle of the scene becomes one rapier collider (static obstacles on
//! the fixed ground, movers on their own kinematic position-based body); the
//! terrain, when present, is one more obstacle after the scene's obstacles
//! (index `scene.obstacles.len()`). A collider's `user_data` is its obstacle
//! index, which is how casts report *what* they hit (name, reflectivity).
//!
//! Coordinates are NED metres (see [`crate::frames`]); rapier/parry work in
//! glam `f32`, converted only through `frames`. The world is a pure function
//! of time: [`World::set_time`] places every mover and refreshes the query
//! structures, so the same `t` always gives the same geometry.
//!
//! Queries are grouped by verb in [`query`], as parry groups its own: `ray`,
//! `beam`, `contact`, `clearance`, and `hull` (the vehicle's shape they use).

use parry3d::math::{Pose, Rotation, Vector};
use parry3d::shape::{Shape, SharedShape};
use rapier3d::prelude::{
    BroadPhaseBvh, ColliderBuilder, ColliderHandle, ColliderSet, CollisionPipeline, IslandManager,
    NarrowPhase, QueryFilter, QueryPipeline, RigidBodyBuilder, RigidBodyHandle, RigidBodySet,
};

use crate::frames;
use crate::mesh::MeshSource;
use crate::scene::{Motion, Obstacle, ObstacleShape, Scene, Terrain, Vec3};

pub mod query;

/// Largest coordinate magnitude, metres, of any geometry handed to parry (obstacle
/// extents, terrain vertices, mover paths, vehicle poses). Parry works in `f32`
/// and its GJK asserts finite bounds: 1e300 becomes infinity, and squares of
/// 1e20 overflow. 10 000 km is beyond any scene and far below either limit
/// (at that size `f32` still resolves a metre). Queries refuse or skip larger
/// inputs rather than panic.
pub const MAX_COORD_M: f64 = 1.0e7;

/// Whether every coordinate of `v` is finite and within [`MAX_COORD_M`].
pub fn within_bounds(v: &Vec3) -> bool {
    v.iter().all(|c| c.is_finite() && c.abs() <= MAX_COORD_M)
}

/// Whether a parry box is finite and within [`MAX_COORD_M`].
fn aabb_within_bounds(aabb: &parry3d::bounding_volume::Aabb) -> bool {
    [aabb.mins, aabb.maxs]
        .iter()
        .all(|p| within_bounds(&frames::from_glam(*p)))
}

/// Errors building a world from a scene; each names the obstacle at fault.
#[derive(Debug, thiserror::Error)]
pub enum WorldError {
    /// A number of an obstacle's geometry is not finite or out of range.
    #[error("world: obstacle `{name}`: {what}")]
    BadGeometry {
        /// Obstacle name.
        name: String,
        /// What is wrong.
        what: String,
    },
    /// The mesh of an obstacle could not be loaded.
    #[error("world: obstacle `{name}`: mesh {path}: {message}")]
    Mesh {
        /// Obstacle name.
        name: String,
        /// Mesh file path.
        path: String,
        /// Loader message.
        message: String,
    },
    /// Parry refused to build a triangle mesh.
    #[error("world: obstacle `{name}`: triangle mesh rejected: {message}")]
    TriMesh {
        /// Obstacle name.
        name: String,
        /// Parry's message.
        message: String,
    },
}

/// Triangles of a mesh obstacle, vertices in the obstacle frame (NED metres).
#[derive(Debug, Clone, Default)]
pub struct MeshTriangles {
    /// Vertex positions.
    pub vertices: Vec<[f64; 3]>,
    /// Vertex indices of each triangle.
    pub triangles: Vec<[u32; 3]>,
}

/// A function that loads the triangles of a mesh obstacle.
pub type MeshLoader<'a> = &'a dyn Fn(&MeshSource) -> Result<MeshTriangles, String>;

/// The loader [`World::build`] uses for `ObstacleShape::Mesh`: `crate::mesh::load`.
///
/// This is the one switch point between the world and the mesh module.
pub fn default_mesh_loader(src: &MeshSource) -> Result<MeshTriangles, String> {
    crate::mesh::load(src)
        .map(|m| MeshTriangles {
            vertices: m.vertices,
            triangles: m.triangles,
        })
        .map_err(|e| e.to_string())
}

/// How an obstacle is held in the rapier world.
#[derive(Debug, Clone)]
enum Holder {
    /// Fixed collider; never moves.
    Static,
    /// Kinematic position-based body following a waypoint path.
    Mover {
        /// The body the collider hangs on.
        body: RigidBodyHandle,
        /// Its path.
        motion: Motion,
        /// Orientation of the obstacle frame (constant while moving).
        rotation: Rotation,
    },
}

/// One obstacle as built.
#[derive(Debug, Clone)]
struct Entry {
    /// Shared, so that a shot's truth names its obstacle without allocating.
    name: std::sync::Arc<str>,
    reflectivity: f64,
    collider: ColliderHandle,
    holder: Holder,
    /// The beam's four-wide tree over the obstacle's triangles, for a mesh.
    wide: Option<std::sync::Arc<query::WideBvh>>,
}

/// An obstacle as seen at the world's current time: what clearance scoring needs.
#[derive(Clone, Copy)]
pub struct ObstacleView<'a> {
    /// Obstacle index (scene order; the terrain last).
    pub index: usize,
    /// Obstacle name.
    pub name: &'a str,
    /// Diffuse reflectivity, 0–1.
    pub reflectivity: f64,
    /// Parry shape in its collider frame.
    pub shape: &'a dyn Shape,
    /// World pose of the collider frame (glam f32, NED).
    pub pose: Pose,
}

/// The physical world: rapier sets, broad phase and the obstacle table.
pub struct World {
    bodies: RigidBodySet,
    colliders: ColliderSet,
    broad_phase: BroadPhaseBvh,
    narrow_phase: NarrowPhase,
    islands: IslandManager,
    pipeline: CollisionPipeline,
    entries: Vec<Entry>,
    /// Obstacles that are primitives (no triangle mesh): a world of meshes and
    /// terrain alone has no wire or mast for the beam's refinement to look for.
    primitives: usize,
    time_s: f64,
    ground: query::Ground,
}

impl std::fmt::Debug for World {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("World")
            .field("obstacles", &self.entries.len())
            .field("time_s", &self.time_s)
            .finish()
    }
}

/// Prediction distance handed to rapier's collision pipeline, metres (no contacts are used).
const PREDICTION_M: f32 = 0.002;

impl World {
    /// Builds the world of a scene at t = 0, meshes loaded by [`default_mesh_loader`].
    pub fn build(scene: &Scene) -> Result<World, WorldError> {
        Self::build_with_meshes(scene, &default_mesh_loader)
    }

    /// Builds the world of a scene at t = 0 with a caller-supplied mesh loader.
    pub fn build_with_meshes(
        scene: &Scene,
        load_mesh: MeshLoader<'_>,
    ) -> Result<World, WorldError> {
        let mut world = World {
            bodies: RigidBodySet::new(),
            colliders: ColliderSet::new(),
            broad_phase: BroadPhaseBvh::new(),
            narrow_phase: NarrowPhase::new(),
            islands: IslandManager::new(),
            pipeline: CollisionPipeline::new(),
            entries: Vec::with_capacity(scene.obstacles.len() + 1),
            primitives: 0,
            time_s: 0.0,
            ground: query::Ground::of(scene),
        };
        for (index, ob) in scene.obstacles.iter().enumerate() {
            world.add_obstacle(index, ob, load_mesh)?;
        }
        if let Some(terrain) = &scene.terrain {
            world.add_terrain(scene.obstacles.len(), terrain)?;
        }
        world.set_time(0.0);
        Ok(world)
    }

    fn add_obstacle(
        &mut self,
        index: usize,
        ob: &Obstacle,
        load_mesh: MeshLoader<'_>,
    ) -> Result<(), WorldError> {
        let bad = |what: String| WorldError::BadGeometry {
            name: ob.name.clone(),
            what,
        };
        if !(0.0..=1.0).contains(&ob.reflectivity) {
            return Err(bad(format!(
                "reflectivity {} is outside 0–1",
                ob.reflectivity
            )));
        }
        let (shape, local) = obstacle_shape(ob, load_mesh)?;
        let wide = wide_bvh(&ob.name, &shape)?;
        if !within_bounds(&ob.pose.translation) {
            return Err(bad(format!(
                "position {:?} is not within ±{MAX_COORD_M:e} m",
                ob.pose.translation.as_slice()
            )));
        }
        let placement = frames::pose_to_glam(&ob.pose.translation, &ob.pose.rotation);
        if !aabb_within_bounds(&shape.compute_aabb(&(placement * local))) {
            return Err(bad(format!(
                "extends beyond ±{MAX_COORD_M:e} m (parry works in f32)"
            )));
        }
        let user_data = index as u128;
        let (collider, holder) = match &ob.motion {
            None => {
                let co = ColliderBuilder::new(shape)
                    .position(placement * local)
                    .user_data(user_data)
                    .build();
                (self.colliders.insert(co), Holder::Static)
            }
            Some(motion) => {
                if motion.waypoints.is_empty() {
                    return Err(bad("motion has no waypoints".into()));
                }
                if !motion.speed_mps.is_finite() || motion.speed_mps < 0.0 {
                    return Err(bad(format!(
                        "motion speed {} m/s is not a finite non-negative number",
                        motion.speed_mps
                    )));
                }
                if motion
                    .waypoints
                    .iter()
                    .any(|w| !w.iter().all(|c| c.is_finite()))
                {
                    return Err(bad("a motion waypoint is not finite".into()));
                }
                if !motion.waypoints.iter().all(within_bounds) {
                    return Err(bad(format!(
                        "a motion waypoint is not within ±{MAX_COORD_M:e} m"
                    )));
                }
                let start = Pose::from_parts(
                    frames::to_glam(&position_at(motion, 0.0)),
                    placement.rotation,
                );
                let body = self.bodies.insert(
                    RigidBodyBuilder::kinematic_position_based()
                        .pose(start)
                        .build(),
                );
                let co = ColliderBuilder::new(shape)
                    .position(local)
                    .user_data(user_data)
                    .build();
                let handle = self
                    .colliders
                    .insert_with_parent(co, body, &mut self.bodies);
                (
                    handle,
                    Holder::Mover {
                        body,
                        motion: motion.clone(),
                        rotation: placement.rotation,
                    },
                )
            }
        };
        self.primitives += usize::from(wide.is_none());
        self.entries.push(Entry {
            name: ob.name.as_str().into(),
            reflectivity: ob.reflectivity,
            collider,
            holder,
            wide,
        });
        Ok(())
    }

    fn add_terrain(&mut self, index: usize, t: &Terrain) -> Result<(), WorldError> {
        let mesh = terrain_triangles(t)?;
        let shape = trimesh_shape(&t.name, &mesh)?;
        let wide = wide_bvh(&t.name, &shape)?;
        let co = ColliderBuilder::new(shape).user_data(index as u128).build();
        let collider = self.colliders.insert(co);
        self.entries.push(Entry {
            name: t.name.as_str().into(),
            reflectivity: t.reflectivity,
            collider,
            holder: Holder::Static,
            wide,
        });
        Ok(())
    }

    /// Places every mover where it is at time `t_s` (seconds; negative = 0) and
    /// refreshes the query structures. A pure function of `t_s`.
    pub fn set_time(&mut self, t_s: f64) {
        let t = if t_s.is_finite() { t_s.max(0.0) } else { 0.0 };
        self.time_s = t;
        for e in &self.entries {
            if let Holder::Mover {
                body,
                motion,
                rotation,
            } = &e.holder
                && let Some(b) = self.bodies.get_mut(*body)
            {
                let p = Pose::from_parts(frames::to_glam(&position_at(motion, t)), *rotation);
                b.set_position(p, true);
            }
        }
        // The collision pipeline propagates body poses to colliders and refits
        // the broad-phase BVH, which is what the query pipeline traverses.
        self.pipeline.step(
            PREDICTION_M,
            &mut self.islands,
            &mut self.broad_phase,
            &mut self.narrow_phase,
            &mut self.bodies,
            &mut self.colliders,
            &(),
            &(),
        );
    }

    /// The ground: the terrain's surface inside its extent, the plane z = 0 elsewhere.
    pub fn ground(&self) -> &query::Ground {
        &self.ground
    }

    /// The time the world was last set to, seconds.
    pub fn time_s(&self) -> f64 {
        self.time_s
    }

    /// Number of obstacles (the terrain included).
    pub fn obstacle_count(&self) -> usize {
        self.entries.len()
    }

    /// Name of obstacle `idx`, if it exists.
    pub fn obstacle_name(&self, idx: usize) -> Option<&str> {
        self.entries.get(idx).map(|e| &*e.name)
    }

    /// Name of obstacle `idx` as a shared string (a clone is a reference count).
    pub fn obstacle_name_shared(&self, idx: usize) -> Option<std::sync::Arc<str>> {
        self.entries.get(idx).map(|e| e.name.clone())
    }

    /// Reflectivity of obstacle `idx`, if it exists.
    pub fn obstacle_reflectivity(&self, idx: usize) -> Option<f64> {
        self.entries.get(idx).map(|e| e.reflectivity)
    }

    /// Every obstacle with its shape and current pose.
    pub fn obstacles(&self) -> impl Iterator<Item = ObstacleView<'_>> {
        self.entries.iter().enumerate().filter_map(|(index, e)| {
            let co = self.colliders.get(e.collider)?;
            Some(ObstacleView {
                index,
                name: &e.name,
                reflectivity: e.reflectivity,
                shape: co.shape(),
                pose: *co.position(),
            })
        })
    }

    /// The rapier query pipeline over the world's colliders (built per call: it is a borrowed view).
    pub fn query_pipeline(&self) -> QueryPipeline<'_> {
        self.broad_phase.as_query_pipeline(
            self.narrow_phase.query_dispatcher(),
            &self.bodies,
            &self.colliders,
            QueryFilter::default(),
        )
    }

    /// Whether some obstacle is a primitive (not a triangle mesh).
    pub(crate) fn has_primitives(&self) -> bool {
        self.primitives > 0
    }

    /// The beam's four-wide tree over obstacle `index`'s triangles, for a mesh.
    pub(crate) fn wide_bvh(&self, index: usize) -> Option<&query::WideBvh> {
        self.entries.get(index)?.wide.as_deref()
    }

    /// Obstacle index and collider of a broad-phase leaf id (a collider index).
    pub(crate) fn leaf(&self, leaf: u32) -> Option<(usize, &rapier3d::geometry::Collider)> {
        let (co, _) = self.colliders.get_unknown_gen(leaf)?;
        Some((co.user_data as usize, co))
    }
}

/// Where a mover's frame origin is at time `t_s` along its waypoints at constant speed.
///
/// A looping path closes back to the first waypoint and repeats; a non-looping
/// one stops at the last waypoint. No waypoints gives the origin.
pub fn position_at(motion: &Motion, t_s: f64) -> Vec3 {
    let wps = &motion.waypoints;
    let Some(first) = wps.first() else {
        return Vec3::zeros();
    };
    let mut segs: Vec<(Vec3, Vec3)> = wps.windows(2).map(|w| (w[0], w[1])).collect();
    if motion.looping
        && wps.len() > 1
        && let Some(last) = wps.last()
    {
        segs.push((*last, *first));
    }
    let total: f64 = segs.iter().map(|(a, b)| (b - a).norm()).sum();
    let speed = if motion.speed_mps.is_finite() {
        motion.speed_mps.max(0.0)
    } else {
        0.0
    };
    let t = if t_s.is_finite() { t_s.max(0.0) } else { 0.0 };
    if total.is_nan() || total <= 0.0 || speed == 0.0 {
        return *first;
    }
    let mut s = speed * t;
    if motion.looping {
        s %= total;
    } else if s >= total {
        return wps.last().copied().unwrap_or(*first);
    }
    for (a, b) in &segs {
        let len = (b - a).norm();
        if s <= len && len > 0.0 {
            return a + (b - a) * (s / len);
        }
        s -= len;
    }
    segs.last().map(|(_, b)| *b).unwrap_or(*first)
}

/// The parry shape of an obstacle and its pose in the obstacle frame.
fn obstacle_shape(
    ob: &Obstacle,
    load_mesh: MeshLoader<'_>,
) -> Result<(SharedShape, Pose), WorldError> {
    let bad = |what: String| WorldError::BadGeometry {
        name: ob.name.clone(),
        what,
    };
    let pos = |v: f64, what: &str| -> Result<f32, WorldError> {
        if v.is_finite() && v > 0.0 {
            Ok(v as f32)
        } else {
            Err(bad(format!("{what} {v} must be a positive finite number")))
        }
    };
    // Parry's cylinder is along its local y axis; the scene's is along z.
    let y_to_z = Rotation::from_rotation_x(std::f32::consts::FRAC_PI_2);
    Ok(match &ob.shape {
        ObstacleShape::Box { half_extents_m: h } => (
            SharedShape::cuboid(
                pos(h.x, "half extent x")?,
                pos(h.y, "half extent y")?,
                pos(h.z, "half extent z")?,
            ),
            Pose::IDENTITY,
        ),
        ObstacleShape::Sphere { radius_m } => {
            (SharedShape::ball(pos(*radius_m, "radius")?), Pose::IDENTITY)
        }
        ObstacleShape::Cylinder {
            radius_m,
            half_height_m,
        } => (
            SharedShape::cylinder(
                pos(*half_height_m, "half height")?,
                pos(*radius_m, "radius")?,
            ),
            Pose::from_rotation(y_to_z),
        ),
        ObstacleShape::Capsule {
            radius_m,
            half_height_m,
        } => (
            SharedShape::capsule_z(
                pos(*half_height_m, "half height")?,
                pos(*radius_m, "radius")?,
            ),
            Pose::IDENTITY,
        ),
        ObstacleShape::Wire {
            from_m,
            to_m,
            diameter_m,
        } => {
            let axis = to_m - from_m;
            let len = axis.norm();
            if len.is_nan()
                || len <= 0.0
                || !len.is_finite()
                || !from_m.iter().all(|c| c.is_finite())
            {
                return Err(bad("wire ends must be finite and distinct".into()));
            }
            // A capsule, not a cylinder: parry casts rays on capsules analytically,
            // while its GJK cylinder cast is off by centimetres — more than a 12 mm
            // wire. The 6 mm hemispherical ends are immaterial.
            let radius = pos(*diameter_m, "wire diameter")? * 0.5;
            (
                SharedShape::capsule(frames::to_glam(from_m), frames::to_glam(to_m), radius),
                Pose::IDENTITY,
            )
        }
        ObstacleShape::Mesh(src) => {
            let mesh = load_mesh(src).map_err(|message| WorldError::Mesh {
                name: ob.name.clone(),
                path: src.path.display().to_string(),
                message,
            })?;
            (trimesh_shape(&ob.name, &mesh)?, Pose::IDENTITY)
        }
    })
}

/// The beam's four-wide tree of a mesh shape (`None` for a primitive).
fn wide_bvh(
    name: &str,
    shape: &SharedShape,
) -> Result<Option<std::sync::Arc<query::WideBvh>>, WorldError> {
    let Some(mesh) = shape.as_trimesh() else {
        return Ok(None);
    };
    match query::WideBvh::of_trimesh(mesh) {
        Some(tree) => Ok(Some(std::sync::Arc::new(tree))),
        None => Err(WorldError::BadGeometry {
            name: name.to_string(),
            what: format!(
                "mesh has {} triangles, more than the beam's index takes ({})",
                mesh.num_triangles(),
                query::WideBvh::MAX_TRIANGLES
            ),
        }),
    }
}

/// A parry triangle mesh from f64 triangles, checking every index and coordinate.
fn trimesh_shape(name: &str, mesh: &MeshTriangles) -> Result<SharedShape, WorldError> {
    let bad = |what: String| WorldError::BadGeometry {
        name: name.to_string(),
        what,
    };
    if mesh.triangles.is_empty() {
        return Err(bad("mesh has no triangles".into()));
    }
    if mesh
        .vertices
        .iter()
        .any(|v| !v.iter().all(|c| c.is_finite()))
    {
        return Err(bad("mesh has a non-finite vertex".into()));
    }
    let n = mesh.vertices.len();
    if let Some(t) = mesh
        .triangles
        .iter()
        .find(|t| t.iter().any(|&i| i as usize >= n))
    {
        return Err(bad(format!("triangle {t:?} indexes past the {n} vertices")));
    }
    let verts: Vec<Vector> = mesh
        .vertices
        .iter()
        .map(|v| Vector::new(v[0] as f32, v[1] as f32, v[2] as f32))
        .collect();
    SharedShape::trimesh(verts, mesh.triangles.clone()).map_err(|e| WorldError::TriMesh {
        name: name.to_string(),
        message: e.to_string(),
    })
}

/// The terrain heightfield as triangles in world NED (two per grid cell).
pub fn terrain_triangles(t: &Terrain) -> Result<MeshTriangles, WorldError> {
    let bad = |what: String| WorldError::BadGeometry {
        name: t.name.clone(),
        what,
    };
    if t.rows < 2 || t.cols < 2 {
        return Err(bad(format!(
            "terrain grid {}×{} needs at least 2×2 samples",
            t.rows, t.cols
        )));
    }
    let count = t
        .rows
        .checked_mul(t.cols)
        .ok_or_else(|| bad("terrain grid is too large".into()))?;
    if t.heights_m.len() != count {
        return Err(bad(format!(
            "terrain has {} heights for a {}×{} grid",
            t.heights_m.len(),
            t.rows,
            t.cols
        )));
    }
    if u32::try_from(count).is_err() {
        return Err(bad("terrain grid has more than 2^32 samples".into()));
    }
    if !(t.size_m.0 > 0.0 && t.size_m.1 > 0.0 && t.size_m.0.is_finite() && t.size_m.1.is_finite()) {
        return Err(bad(format!("terrain size {:?} must be positive", t.size_m)));
    }
    let dn = t.size_m.0 / (t.rows - 1) as f64;
    let de = t.size_m.1 / (t.cols - 1) as f64;
    let mut vertices = Vec::with_capacity(count);
    for (k, h) in t.heights_m.iter().enumerate() {
        let (r, c) = (k / t.cols, k % t.cols);
        // Heights are up-positive; NED z is down.
        let v = Vec3::new(
            t.corner.x + r as f64 * dn,
            t.corner.y + c as f64 * de,
            t.corner.z - h,
        );
        // Guarded here, before parry sees an f32 infinity (its GJK asserts on it).
        if !within_bounds(&v) {
            return Err(bad(format!(
                "terrain point (row {r}, column {c}) at height {h:?} m is not within ±{MAX_COORD_M:e} m"
            )));
        }
        vertices.push([v.x, v.y, v.z]);
    }
    let mut triangles = Vec::with_capacity(2 * (t.rows - 1) * (t.cols - 1));
    let id = |r: usize, c: usize| (r * t.cols + c) as u32;
    for r in 0..t.rows - 1 {
        for c in 0..t.cols - 1 {
            triangles.push([id(r, c), id(r + 1, c), id(r, c + 1)]);
            triangles.push([id(r + 1, c), id(r + 1, c + 1), id(r, c + 1)]);
        }
    }
    Ok(MeshTriangles {
        vertices,
        triangles,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn position_at_loops_and_stops() {
        let m = Motion {
            waypoints: vec![Vec3::zeros(), Vec3::new(10.0, 0.0, 0.0)],
            speed_mps: 2.0,
            looping: false,
        };
        assert_eq!(position_at(&m, 2.5), Vec3::new(5.0, 0.0, 0.0));
        assert_eq!(position_at(&m, 100.0), Vec3::new(10.0, 0.0, 0.0));
        let l = Motion { looping: true, ..m };
        // 20 m loop: at t = 7.5 s, s = 15 m → 5 m back along the closing segment.
        assert!((position_at(&l, 7.5) - Vec3::new(5.0, 0.0, 0.0)).norm() < 1e-12);
        assert!((position_at(&l, 12.5) - Vec3::new(5.0, 0.0, 0.0)).norm() < 1e-12);
    }
}
