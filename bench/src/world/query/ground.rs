//! The ground query: is the vehicle's reference point below the ground. The
//! ground is the terrain's surface inside the terrain's extent (the same two
//! triangles per cell as the terrain's collider), and the plane z = 0 — the
//! scene origin's altitude (`docs/scene-format.md`) — everywhere else, or
//! everywhere when the scene has no terrain.
//!
//! Why a query of its own: parry's contact test with the terrain's triangle
//! mesh sees only the hull *crossing* the surface, so a vehicle wholly under
//! the terrain, or under the plane where there is no collider at all, touched
//! nothing and flew on "safe". The loop ([`super::ContactTest`]) and the scorer
//! both ask this one function on the same positions, so they agree. It works
//! in `f64` and needs no parry call.

use crate::scene::{Scene, Terrain, Vec3};

/// Name of the plane z = 0 in contacts (the terrain keeps its own name).
pub const GROUND_NAME: &str = "ground";

/// The ground of one scene.
#[derive(Debug, Clone)]
pub struct Ground {
    surface: Option<Surface>,
    /// Obstacle index of the plane: after the scene's obstacles and the terrain.
    plane_index: usize,
}

/// The terrain's surface as NED z per grid point.
#[derive(Debug, Clone)]
struct Surface {
    name: String,
    index: usize,
    corner: (f64, f64),
    cell: (f64, f64),
    rows: usize,
    cols: usize,
    /// NED z of each grid point, row-major.
    z: Vec<f64>,
}

/// What a point is below.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Below<'a> {
    /// The terrain's name, or [`GROUND_NAME`] for the plane.
    pub name: &'a str,
    /// Obstacle index: the terrain's (scene order, terrain last), or one past it for the plane.
    pub index: usize,
    /// How far below, metres (> 0).
    pub depth_m: f64,
}

impl Ground {
    /// The ground of `scene`. A terrain whose grid is inconsistent or not finite
    /// (the world refuses to build it) leaves only the plane.
    pub fn of(scene: &Scene) -> Ground {
        let terrain_index = scene.obstacles.len();
        let surface = scene
            .terrain
            .as_ref()
            .and_then(|t| Surface::of(t, terrain_index));
        Ground {
            surface,
            plane_index: terrain_index + usize::from(scene.terrain.is_some()),
        }
    }

    /// NED z of the ground under north `n`, east `e`, with what it is.
    fn at(&self, n: f64, e: f64) -> (f64, &str, usize) {
        if let Some(s) = &self.surface
            && let Some(z) = s.z_at(n, e)
        {
            return (z, &s.name, s.index);
        }
        (0.0, GROUND_NAME, self.plane_index)
    }

    /// What `p` (NED) is below, if it is below the ground. A non-finite point is
    /// below nothing: the scorer refuses such samples, and the loop's state is finite.
    pub fn below(&self, p: &Vec3) -> Option<Below<'_>> {
        if !p.iter().all(|c| c.is_finite()) {
            return None;
        }
        let (z, name, index) = self.at(p.x, p.y);
        // NED: z grows downwards, so below the ground is z > ground z.
        let depth_m = p.z - z;
        (depth_m > 0.0).then_some(Below {
            name,
            index,
            depth_m,
        })
    }
}

impl Surface {
    fn of(t: &Terrain, index: usize) -> Option<Surface> {
        let (rows, cols) = (t.rows, t.cols);
        if rows < 2 || cols < 2 || t.heights_m.len() != rows.checked_mul(cols)? {
            return None;
        }
        let cell = (
            t.size_m.0 / (rows - 1) as f64,
            t.size_m.1 / (cols - 1) as f64,
        );
        let z: Vec<f64> = t.heights_m.iter().map(|h| t.corner.z - h).collect();
        let finite = cell.0.is_finite() && cell.0 > 0.0 && cell.1.is_finite() && cell.1 > 0.0;
        (finite && z.iter().all(|v| v.is_finite())).then(|| Surface {
            name: t.name.clone(),
            index,
            corner: (t.corner.x, t.corner.y),
            cell,
            rows,
            cols,
            z,
        })
    }

    /// NED z of the surface at (n, e), `None` outside the extent. Each cell is
    /// split along its (r+1, c)–(r, c+1) diagonal, as `terrain_triangles` splits it.
    fn z_at(&self, n: f64, e: f64) -> Option<f64> {
        let u = (n - self.corner.0) / self.cell.0;
        let v = (e - self.corner.1) / self.cell.1;
        let (last_r, last_c) = ((self.rows - 1) as f64, (self.cols - 1) as f64);
        if !(0.0..=last_r).contains(&u) || !(0.0..=last_c).contains(&v) {
            return None;
        }
        // The far edges belong to the last cell.
        let r = (u.floor() as usize).min(self.rows - 2);
        let c = (v.floor() as usize).min(self.cols - 2);
        let (fu, fv) = (u - r as f64, v - c as f64);
        let z = |r: usize, c: usize| self.z[r * self.cols + c];
        let (z00, z10, z01, z11) = (z(r, c), z(r + 1, c), z(r, c + 1), z(r + 1, c + 1));
        Some(if fu + fv <= 1.0 {
            z00 + fu * (z10 - z00) + fv * (z01 - z00)
        } else {
            z11 + (1.0 - fu) * (z01 - z11) + (1.0 - fv) * (z10 - z11)
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::load_str;

    fn scene(terrain: &str) -> Scene {
        let text = format!(
            r#"
name = "g"
duration_s = 10
[vehicle]
position_m = [0, 0, -50]
[[mission.waypoints]]
position_m = [500, 0, -50]
{terrain}
"#
        );
        load_str(&text, "test", std::path::Path::new(".")).expect("scene")
    }

    #[test]
    fn below_the_plane_without_terrain() {
        let g = Ground::of(&scene(""));
        assert_eq!(g.below(&Vec3::new(0.0, 0.0, -1.0)), None);
        let b = g.below(&Vec3::new(0.0, 0.0, 108.0)).expect("below");
        assert_eq!((b.name, b.index), (GROUND_NAME, 0));
        assert!((b.depth_m - 108.0).abs() < 1e-12);
        assert_eq!(g.below(&Vec3::new(f64::NAN, 0.0, 5.0)), None);
    }

    #[test]
    fn below_the_terrain_inside_its_extent_the_plane_outside() {
        // A slope rising north: 0 m at row 0, 100 m at row 1 (100 m further north).
        let g = Ground::of(&scene(
            "[terrain]\nsize_m = [100, 100]\nheights_m = [[0, 0], [100, 100]]\n",
        ));
        // At n = 50 the surface is 50 m up (z = −50): z = −40 is 10 m underground.
        let b = g.below(&Vec3::new(50.0, 50.0, -40.0)).expect("below");
        assert_eq!((b.name, b.index), ("terrain", 0));
        assert!((b.depth_m - 10.0).abs() < 1e-9, "{b:?}");
        assert_eq!(g.below(&Vec3::new(50.0, 50.0, -60.0)), None);
        // Outside the extent the plane z = 0 is the ground.
        assert_eq!(g.below(&Vec3::new(500.0, 0.0, -40.0)), None);
        let b = g.below(&Vec3::new(500.0, 0.0, 1.0)).expect("below");
        assert_eq!((b.name, b.index), (GROUND_NAME, 1));
    }
}
