//! Where a mesh comes from: the file, its scale and its axis convention, as a
//! scene's mesh obstacle names it and [`super::load`] reads it.

use std::path::PathBuf;

use nalgebra::Vector3;

/// A mesh file and how to bring it into the obstacle frame.
#[derive(Debug, Clone)]
pub struct MeshSource {
    /// Resolved path of the file (OBJ, STL, glTF or GLB by extension).
    pub path: PathBuf,
    /// Uniform or per-axis scale applied first.
    pub scale: Vector3<f64>,
    /// The file's axes are z-up (most tools): convert to NED (x north, y east, z down)
    /// by mapping file (x, y, z) → (y, x, −z) before `pose` applies.
    pub z_up: bool,
}
