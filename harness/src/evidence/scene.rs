//! Conversion of [`SceneGeometry`], beams and poses into Foxglove messages.
//!
//! Everything stays in NED: entities and transforms live in the `world_ned` frame, which a
//! static transform places under Foxglove's z-up `world` root (see [`ned_to_enu_transform`]).

use foxglove::messages::{
    Color, CubePrimitive, CylinderPrimitive, Duration, FrameTransform, KeyValuePair, LinePrimitive,
    Point3, Pose, PoseInFrame, Quaternion, SceneEntity, SceneUpdate, SpherePrimitive, Timestamp,
    TriangleListPrimitive, Vector3, line_primitive,
};

use super::types::{GeomPose, ObstacleGeometry, SceneGeometry, ShapeGeometry};

/// Foxglove's z-up root frame (ENU: x east, y north, z up).
pub const FRAME_WORLD: &str = "world";
/// The bench's NED world frame, a child of [`FRAME_WORLD`].
pub const FRAME_WORLD_NED: &str = "world_ned";
/// The vehicle body frame (FRD), a child of [`FRAME_WORLD_NED`].
pub const FRAME_VEHICLE: &str = "vehicle";

/// Default obstacle colour (grey, slightly transparent so the beam stays visible inside).
const OBSTACLE_COLOR: [f64; 4] = [0.62, 0.64, 0.70, 0.85];
/// Default wire colour (orange: wires are the hazard the bench is about).
const WIRE_COLOR: [f64; 4] = [1.0, 0.55, 0.05, 1.0];
/// Mission path colour (cyan).
const MISSION_COLOR: [f64; 4] = [0.1, 0.8, 0.9, 1.0];
/// Beam colour when the sensor reported a target.
const BEAM_HIT_COLOR: [f64; 4] = [0.2, 0.95, 0.25, 1.0];
/// Beam colour when it did not (the paper's FIG. 5 draws these red).
const BEAM_MISS_COLOR: [f64; 4] = [0.95, 0.15, 0.1, 0.8];
/// On-screen width of wires, beam and mission path, pixels.
const LINE_PX: f64 = 2.0;

/// A geometry problem found while converting a scene, naming the obstacle.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct GeometryProblem(pub String);

/// Sim time in nanoseconds → Foxglove timestamp.
pub fn timestamp(t_ns: u64) -> Timestamp {
    let sec = u32::try_from(t_ns / 1_000_000_000).unwrap_or(u32::MAX);
    Timestamp::new(sec, (t_ns % 1_000_000_000) as u32)
}

/// Microseconds → Foxglove duration (saturating).
pub fn duration_us(us: u64) -> Duration {
    let sec = i32::try_from(us / 1_000_000).unwrap_or(i32::MAX);
    Duration::new(sec, ((us % 1_000_000) * 1000) as u32)
}

fn color(c: [f64; 4]) -> Color {
    Color {
        r: c[0],
        g: c[1],
        b: c[2],
        a: c[3],
    }
}

fn v3(p: [f64; 3]) -> Vector3 {
    Vector3 {
        x: p[0],
        y: p[1],
        z: p[2],
    }
}

fn p3(p: [f64; 3]) -> Point3 {
    Point3 {
        x: p[0],
        y: p[1],
        z: p[2],
    }
}

fn quat(q: [f64; 4]) -> Quaternion {
    Quaternion {
        x: q[0],
        y: q[1],
        z: q[2],
        w: q[3],
    }
}

fn pose(p: &GeomPose) -> Pose {
    Pose {
        position: Some(v3(p.position)),
        orientation: Some(quat(p.orientation)),
    }
}

/// Rotates `v` by the unit quaternion `q = [x, y, z, w]`.
fn rotate(q: [f64; 4], v: [f64; 3]) -> [f64; 3] {
    let [qx, qy, qz, qw] = q;
    // t = 2 (q_vec × v); v' = v + w t + q_vec × t
    let t = [
        2.0 * (qy * v[2] - qz * v[1]),
        2.0 * (qz * v[0] - qx * v[2]),
        2.0 * (qx * v[1] - qy * v[0]),
    ];
    [
        v[0] + qw * t[0] + (qy * t[2] - qz * t[1]),
        v[1] + qw * t[1] + (qz * t[0] - qx * t[2]),
        v[2] + qw * t[2] + (qx * t[1] - qy * t[0]),
    ]
}

/// `pose` moved by `offset` expressed in the pose's own frame.
fn offset_pose(p: &GeomPose, offset: [f64; 3]) -> GeomPose {
    let d = rotate(p.orientation, offset);
    GeomPose {
        position: [
            p.position[0] + d[0],
            p.position[1] + d[1],
            p.position[2] + d[2],
        ],
        orientation: p.orientation,
    }
}

/// The static transform placing `world_ned` under the z-up `world` root.
///
/// A point p given in NED has ENU coordinates (p.y, p.x, −p.z): the rotation is a half turn
/// about the axis (1, 1, 0)/√2, quaternion `[√½, √½, 0, 0]`. Data stays NED; only this one
/// transform tells Foxglove how to stand it upright.
pub fn ned_to_enu_transform() -> FrameTransform {
    let h = std::f64::consts::FRAC_1_SQRT_2;
    FrameTransform {
        timestamp: Some(timestamp(0)),
        parent_frame_id: FRAME_WORLD.into(),
        child_frame_id: FRAME_WORLD_NED.into(),
        translation: Some(v3([0.0; 3])),
        rotation: Some(quat([h, h, 0.0, 0.0])),
    }
}

/// The vehicle's transform in `world_ned` (position NED, rotation body FRD → NED `[x, y, z, w]`).
pub fn vehicle_transform(t_ns: u64, position: [f64; 3], q: [f64; 4]) -> FrameTransform {
    FrameTransform {
        timestamp: Some(timestamp(t_ns)),
        parent_frame_id: FRAME_WORLD_NED.into(),
        child_frame_id: FRAME_VEHICLE.into(),
        translation: Some(v3(position)),
        rotation: Some(quat(q)),
    }
}

/// The vehicle's pose in `world_ned`.
pub fn vehicle_pose(t_ns: u64, position: [f64; 3], q: [f64; 4]) -> PoseInFrame {
    PoseInFrame {
        timestamp: Some(timestamp(t_ns)),
        frame_id: FRAME_WORLD_NED.into(),
        pose: Some(Pose {
            position: Some(v3(position)),
            orientation: Some(quat(q)),
        }),
    }
}

fn entity(t_ns: u64, id: &str) -> SceneEntity {
    SceneEntity {
        timestamp: Some(timestamp(t_ns)),
        frame_id: FRAME_WORLD_NED.into(),
        id: id.into(),
        ..Default::default()
    }
}

fn kv(key: &str, value: String) -> KeyValuePair {
    KeyValuePair {
        key: key.into(),
        value,
    }
}

fn line(
    kind: line_primitive::Type,
    p: &GeomPose,
    points: &[[f64; 3]],
    c: [f64; 4],
) -> LinePrimitive {
    LinePrimitive {
        r#type: kind as i32,
        pose: Some(pose(p)),
        thickness: LINE_PX,
        // Constant pixel width: a 12 mm wire drawn to scale vanishes at any useful zoom.
        scale_invariant: true,
        points: points.iter().copied().map(p3).collect(),
        color: Some(color(c)),
        ..Default::default()
    }
}

/// One obstacle → one entity (id = obstacle name).
fn obstacle_entity(t_ns: u64, o: &ObstacleGeometry) -> Result<SceneEntity, GeometryProblem> {
    let mut e = entity(t_ns, &o.name);
    e.metadata.push(kv("name", o.name.clone()));
    let c = o.color.unwrap_or(OBSTACLE_COLOR);
    let bad = |what: &str| GeometryProblem(format!("obstacle {:?}: {what}", o.name));
    match &o.shape {
        ShapeGeometry::Box { half_extents: h } => {
            e.metadata.push(kv("shape", "box".into()));
            e.cubes.push(CubePrimitive {
                pose: Some(pose(&o.pose)),
                size: Some(v3([2.0 * h[0], 2.0 * h[1], 2.0 * h[2]])),
                color: Some(color(c)),
            });
        }
        ShapeGeometry::Sphere { radius } => {
            e.metadata.push(kv("shape", "sphere".into()));
            let d = 2.0 * radius;
            e.spheres.push(SpherePrimitive {
                pose: Some(pose(&o.pose)),
                size: Some(v3([d, d, d])),
                color: Some(color(c)),
            });
        }
        ShapeGeometry::Cylinder {
            radius,
            half_height,
        } => {
            e.metadata.push(kv("shape", "cylinder".into()));
            e.cylinders
                .push(cylinder(&o.pose, *radius, *half_height, c));
        }
        ShapeGeometry::Capsule {
            radius,
            half_height,
        } => {
            e.metadata.push(kv("shape", "capsule".into()));
            e.cylinders
                .push(cylinder(&o.pose, *radius, *half_height, c));
            let d = 2.0 * radius;
            for sign in [-1.0, 1.0] {
                e.spheres.push(SpherePrimitive {
                    pose: Some(pose(&offset_pose(&o.pose, [0.0, 0.0, sign * half_height]))),
                    size: Some(v3([d, d, d])),
                    color: Some(color(c)),
                });
            }
        }
        ShapeGeometry::Wire { points, diameter } => {
            if points.len() < 2 {
                return Err(bad("a wire needs at least two points"));
            }
            e.metadata.push(kv("shape", "wire".into()));
            e.metadata.push(kv("diameter_m", diameter.to_string()));
            let c = o.color.unwrap_or(WIRE_COLOR);
            e.lines
                .push(line(line_primitive::Type::LineStrip, &o.pose, points, c));
        }
        ShapeGeometry::Mesh {
            vertices,
            triangles,
        } => {
            let n = vertices.len();
            if let Some(t) = triangles
                .iter()
                .find(|t| t.iter().any(|&i| i as usize >= n))
            {
                return Err(bad(&format!(
                    "triangle {t:?} indexes past the {n} vertices"
                )));
            }
            e.metadata.push(kv("shape", "mesh".into()));
            e.metadata
                .push(kv("triangles", triangles.len().to_string()));
            e.triangles.push(TriangleListPrimitive {
                pose: Some(pose(&o.pose)),
                points: vertices.iter().copied().map(p3).collect(),
                color: Some(color(c)),
                indices: triangles.iter().flatten().copied().collect(),
                ..Default::default()
            });
        }
    }
    Ok(e)
}

fn cylinder(p: &GeomPose, radius: f64, half_height: f64, c: [f64; 4]) -> CylinderPrimitive {
    let d = 2.0 * radius;
    CylinderPrimitive {
        pose: Some(pose(p)),
        size: Some(v3([d, d, 2.0 * half_height])),
        bottom_scale: 1.0,
        top_scale: 1.0,
        color: Some(color(c)),
    }
}

/// The whole scene as one update: one entity per obstacle, plus `mission` (path and waypoints).
pub fn scene_update(t_ns: u64, scene: &SceneGeometry) -> Result<SceneUpdate, GeometryProblem> {
    let mut entities = Vec::with_capacity(scene.obstacles.len() + 1);
    for o in &scene.obstacles {
        entities.push(obstacle_entity(t_ns, o)?);
    }
    if !scene.mission.is_empty() {
        let mut e = entity(t_ns, "mission");
        e.lines.push(line(
            line_primitive::Type::LineStrip,
            &GeomPose::IDENTITY,
            &scene.mission,
            MISSION_COLOR,
        ));
        for &wp in &scene.mission {
            e.spheres.push(SpherePrimitive {
                pose: Some(pose(&GeomPose::at(wp))),
                size: Some(v3([2.0, 2.0, 2.0])),
                color: Some(color(MISSION_COLOR)),
            });
        }
        entities.push(e);
    }
    Ok(SceneUpdate {
        deletions: Vec::new(),
        entities,
    })
}

/// One shot's beam as a short-lived line entity (id `beam`, replaced by the next shot).
pub fn beam_update(
    t_ns: u64,
    origin: [f64; 3],
    end: [f64; 3],
    hit: bool,
    lifetime_us: u64,
) -> SceneUpdate {
    let mut e = entity(t_ns, "beam");
    e.lifetime = Some(duration_us(lifetime_us));
    let c = if hit { BEAM_HIT_COLOR } else { BEAM_MISS_COLOR };
    e.lines.push(line(
        line_primitive::Type::LineStrip,
        &GeomPose::IDENTITY,
        &[origin, end],
        c,
    ));
    e.metadata.push(kv("hit", hit.to_string()));
    if hit {
        e.spheres.push(SpherePrimitive {
            pose: Some(pose(&GeomPose::at(end))),
            size: Some(v3([0.6, 0.6, 0.6])),
            color: Some(color(c)),
        });
    }
    SceneUpdate {
        deletions: Vec::new(),
        entities: vec![e],
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ned_to_enu_rotation_maps_axes() {
        let t = ned_to_enu_transform();
        let r = t.rotation.unwrap_or_default();
        let q = [r.x, r.y, r.z, r.w];
        let close = |a: [f64; 3], b: [f64; 3]| a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-12);
        // north → ENU y, east → ENU x, down → ENU −z
        assert!(close(rotate(q, [1.0, 0.0, 0.0]), [0.0, 1.0, 0.0]));
        assert!(close(rotate(q, [0.0, 1.0, 0.0]), [1.0, 0.0, 0.0]));
        assert!(close(rotate(q, [0.0, 0.0, 1.0]), [0.0, 0.0, -1.0]));
    }

    #[test]
    fn capsule_end_spheres_follow_the_rotation() {
        // 90° about x: local z → NED −y
        let h = std::f64::consts::FRAC_1_SQRT_2;
        let p = GeomPose {
            position: [10.0, 0.0, 0.0],
            orientation: [h, 0.0, 0.0, h],
        };
        let o = ObstacleGeometry {
            name: "pole".into(),
            pose: p,
            shape: ShapeGeometry::Capsule {
                radius: 1.0,
                half_height: 5.0,
            },
            color: None,
        };
        let e = obstacle_entity(0, &o).unwrap_or_default();
        assert_eq!(e.spheres.len(), 2);
        let ys: Vec<f64> = e
            .spheres
            .iter()
            .filter_map(|s| s.pose.and_then(|p| p.position))
            .map(|v| v.y)
            .collect();
        assert!(
            (ys[0] - 5.0).abs() < 1e-9 && (ys[1] + 5.0).abs() < 1e-9,
            "{ys:?}"
        );
    }

    #[test]
    fn bad_mesh_index_and_short_wire_are_refused_by_name() {
        let mesh = ObstacleGeometry {
            name: "tower".into(),
            pose: GeomPose::IDENTITY,
            shape: ShapeGeometry::Mesh {
                vertices: vec![[0.0; 3]; 3],
                triangles: vec![[0, 1, 3]],
            },
            color: None,
        };
        let err = obstacle_entity(0, &mesh)
            .err()
            .map(|e| e.0)
            .unwrap_or_default();
        assert!(err.contains("tower") && err.contains("3 vertices"), "{err}");
        let wire = ObstacleGeometry {
            name: "span".into(),
            pose: GeomPose::IDENTITY,
            shape: ShapeGeometry::Wire {
                points: vec![[0.0; 3]],
                diameter: 0.01,
            },
            color: None,
        };
        assert!(obstacle_entity(0, &wire).is_err());
    }
}
