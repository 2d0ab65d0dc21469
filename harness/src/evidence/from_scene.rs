//! The bench's [`Scene`] → [`SceneGeometry`] for `/scene`, and the mesh files to attach.
//!
//! Kept apart from the writer so the evidence format does not depend on the scene model:
//! only this file changes when the model does.

use std::path::PathBuf;

use skybench::scene::{ObstacleShape, Placement, Scene, Terrain};

use super::types::{GeomPose, ObstacleGeometry, SceneGeometry, ShapeGeometry};

/// A scene converted for the 3D replay.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ConvertedScene {
    /// Obstacles (at their t = 0 placement), terrain as a mesh, mission waypoints.
    pub geometry: SceneGeometry,
    /// Resolved paths of the mesh files the scene uses (for [`super::EvidenceWriter::attach_scene`]).
    pub mesh_paths: Vec<PathBuf>,
    /// Obstacles left out of the replay and why (a mesh that no longer loads, bad terrain).
    pub skipped: Vec<String>,
}

fn pose_of(p: &Placement) -> GeomPose {
    let q = p.rotation;
    GeomPose {
        position: [p.translation.x, p.translation.y, p.translation.z],
        orientation: [q.i, q.j, q.k, q.w],
    }
}

/// The terrain's colour in the replay (earth brown).
const TERRAIN_COLOR: [f64; 4] = [0.55, 0.5, 0.4, 1.0];

/// Converts the scene: every obstacle, the terrain and the mission path.
///
/// The one builder of `/scene` geometry: the run's evidence
/// ([`crate::runner::record::scene_geometry`]) uses it too.
pub fn convert_scene(scene: &Scene) -> ConvertedScene {
    let mut out = ConvertedScene::default();
    for o in &scene.obstacles {
        let shape = match &o.shape {
            ObstacleShape::Box { half_extents_m: h } => ShapeGeometry::Box {
                half_extents: [h.x, h.y, h.z],
            },
            ObstacleShape::Sphere { radius_m } => ShapeGeometry::Sphere { radius: *radius_m },
            ObstacleShape::Cylinder {
                radius_m,
                half_height_m,
            } => ShapeGeometry::Cylinder {
                radius: *radius_m,
                half_height: *half_height_m,
            },
            ObstacleShape::Capsule {
                radius_m,
                half_height_m,
            } => ShapeGeometry::Capsule {
                radius: *radius_m,
                half_height: *half_height_m,
            },
            ObstacleShape::Wire {
                from_m,
                to_m,
                diameter_m,
            } => ShapeGeometry::Wire {
                points: vec![[from_m.x, from_m.y, from_m.z], [to_m.x, to_m.y, to_m.z]],
                diameter: *diameter_m,
            },
            ObstacleShape::Mesh(src) => {
                out.mesh_paths.push(src.path.clone());
                match skybench::mesh::load(src) {
                    Ok(m) => ShapeGeometry::Mesh {
                        vertices: m.vertices,
                        triangles: m.triangles,
                    },
                    Err(e) => {
                        out.skipped.push(format!("obstacle {:?}: {e}", o.name));
                        continue;
                    }
                }
            }
        };
        out.geometry.obstacles.push(ObstacleGeometry {
            name: o.name.clone(),
            pose: pose_of(&o.pose),
            shape,
            color: None,
        });
    }
    if let Some(t) = &scene.terrain {
        match terrain_mesh(t) {
            Ok(shape) => out.geometry.obstacles.push(ObstacleGeometry {
                name: t.name.clone(),
                pose: GeomPose::IDENTITY,
                shape,
                color: Some(TERRAIN_COLOR),
            }),
            Err(why) => out.skipped.push(format!("terrain {:?}: {why}", t.name)),
        }
    }
    out.geometry.mission = scene
        .mission
        .waypoints
        .iter()
        .map(|w| [w.position.x, w.position.y, w.position.z])
        .collect();
    out
}

/// The heightfield as a triangle mesh in NED: the bench's own triangulation, the one
/// the physics world collides with, so the replay shows the ground the run flew over.
fn terrain_mesh(t: &Terrain) -> Result<ShapeGeometry, String> {
    skybench::world::terrain_triangles(t)
        .map(|m| ShapeGeometry::Mesh {
            vertices: m.vertices,
            triangles: m.triangles,
        })
        .map_err(|e| e.to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn terrain(rows: usize, cols: usize, heights: Vec<f64>) -> Terrain {
        Terrain {
            name: "ground".into(),
            reflectivity: 0.3,
            rows,
            cols,
            heights_m: heights,
            size_m: (100.0, 50.0),
            corner: skybench::scene::Vec3::new(-50.0, -25.0, 0.0),
            file: None,
        }
    }

    #[test]
    fn terrain_becomes_a_ned_mesh_with_two_triangles_per_cell() {
        let t = terrain(3, 2, vec![0.0, 0.0, 10.0, 10.0, 0.0, 5.0]);
        let Ok(ShapeGeometry::Mesh {
            vertices,
            triangles,
        }) = terrain_mesh(&t)
        else {
            panic!("terrain not converted");
        };
        assert_eq!(vertices.len(), 6);
        assert_eq!(triangles.len(), 2 * 2);
        // Row 1, col 0: 50 m north of the corner, 10 m up (z = −10 in NED).
        assert_eq!(vertices[2], [0.0, -25.0, -10.0]);
        assert_eq!(vertices[5], [50.0, 25.0, -5.0]);
        assert!(
            triangles
                .iter()
                .flatten()
                .all(|&i| (i as usize) < vertices.len())
        );
    }

    #[test]
    fn malformed_terrain_is_refused_with_the_reason() {
        let err = terrain_mesh(&terrain(3, 2, vec![0.0; 5]))
            .err()
            .unwrap_or_default();
        assert!(err.contains("5 heights"), "{err}");
        assert!(terrain_mesh(&terrain(1, 2, vec![0.0; 2])).is_err());
    }
}
