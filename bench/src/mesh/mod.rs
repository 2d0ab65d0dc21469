//! Mesh files (OBJ, STL, glTF/GLB) and generated meshes: loading, validation, repair.
//!
//! Every loader produces vertices already scaled and converted into the
//! obstacle frame (NED axes, see [`MeshSource`]) and then runs [`repair`], so
//! downstream code (the world's trimesh colliders) only ever sees finite
//! coordinates, in-range indices and non-degenerate, unique triangles.

use std::collections::{HashMap, HashSet};
use std::path::{Path, PathBuf};

mod gltf_file;
mod source;

pub use gltf_file::MAX_NODE_INSTANCES;
pub use source::MeshSource;

use crate::input_file::{self, InputKind};

/// Most vertices a mesh file may give (after glTF node instancing, before welding).
pub const MAX_MESH_VERTICES: usize = 4_000_000;
/// Most triangles a mesh file may give (after glTF node instancing).
pub const MAX_MESH_TRIANGLES: usize = 4_000_000;

/// The files a mesh pulls in besides itself, resolved as the loader resolves them: a glTF's
/// external buffers. OBJ material libraries and glTF images are never read (materials are
/// unused), so they are not listed. An error means the mesh itself does not parse.
pub fn referenced_files(src: &MeshSource) -> Result<Vec<PathBuf>, MeshError> {
    let ext = src
        .path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase)
        .unwrap_or_default();
    match ext.as_str() {
        "gltf" | "glb" => gltf_file::referenced_files(&src.path),
        _ => Ok(Vec::new()),
    }
}

/// A triangle mesh ready for the world: obstacle-frame vertices (NED axes, metres).
#[derive(Debug, Clone, PartialEq)]
pub struct MeshData {
    /// Vertex positions, obstacle frame, metres.
    pub vertices: Vec<[f64; 3]>,
    /// Triangles as indices into `vertices`.
    pub triangles: Vec<[u32; 3]>,
    /// What [`repair`] changed.
    pub repairs: RepairReport,
}

/// Counts of what [`repair`] removed or merged.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct RepairReport {
    /// Vertices merged into an earlier vertex with exactly the same coordinates.
    pub welded_vertices: usize,
    /// Vertices no triangle refers to (dropped).
    pub unused_vertices: usize,
    /// Triangles dropped because two corners coincide or the area is zero.
    pub degenerate_triangles: usize,
    /// Triangles dropped because the same three vertices already form a triangle.
    pub duplicate_triangles: usize,
}

impl RepairReport {
    /// True when the input needed no change.
    pub fn is_clean(&self) -> bool {
        *self == Self::default()
    }
}

/// Errors of mesh loading and validation; every message names the file.
#[derive(Debug, thiserror::Error)]
pub enum MeshError {
    /// The file could not be opened or read.
    #[error("{path}: cannot read mesh file: {reason}")]
    Read {
        /// The file.
        path: String,
        /// What went wrong.
        reason: String,
    },
    /// The file could not be read by the shared reader (not a regular file, too large,
    /// missing); its message names the path once.
    #[error(transparent)]
    Input(#[from] crate::input_file::InputError),
    /// The file's extension names no supported format.
    #[error("{path}: unsupported mesh format (expected .obj, .stl, .gltf or .glb)")]
    Format {
        /// The file.
        path: String,
    },
    /// The file was read but its content is unusable.
    #[error("{what}: {reason}")]
    Invalid {
        /// The file (or generated mesh) concerned.
        what: String,
        /// What is wrong, naming the element.
        reason: String,
    },
}

/// Loads a mesh file by extension (OBJ, STL ascii/binary, glTF, GLB), scales it,
/// converts its axes into the obstacle frame, and repairs it.
pub fn load(src: &MeshSource) -> Result<MeshData, MeshError> {
    let what = src.path.display().to_string();
    let ext = src
        .path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase)
        .unwrap_or_default();
    let (raw_vertices, triangles) = match ext.as_str() {
        "obj" => read_obj(&src.path, &what)?,
        "stl" => read_stl(&src.path, &what)?,
        // glTF is y-up by specification; bring it to z-up first so that the
        // scene's `z_up` convention means the same for every format.
        "gltf" | "glb" => {
            let (v, t) = gltf_file::read_gltf(&src.path, &what)?;
            (v.into_iter().map(|[x, y, z]| [x, -z, y]).collect(), t)
        }
        _ => return Err(MeshError::Format { path: what }),
    };
    let vertices = raw_vertices
        .into_iter()
        .map(|[x, y, z]| {
            let (x, y, z) = (x * src.scale.x, y * src.scale.y, z * src.scale.z);
            if src.z_up { [y, x, -z] } else { [x, y, z] }
        })
        .collect();
    repair(vertices, triangles, &what)
}

/// Validates and cleans a triangle soup: rejects non-finite coordinates and
/// out-of-range indices (naming `what` and the element), welds exact-duplicate
/// vertices, drops degenerate and duplicate triangles and unused vertices.
pub fn repair(
    vertices: Vec<[f64; 3]>,
    triangles: Vec<[u32; 3]>,
    what: &str,
) -> Result<MeshData, MeshError> {
    let invalid = |reason: String| MeshError::Invalid {
        what: what.to_string(),
        reason,
    };
    for (i, v) in vertices.iter().enumerate() {
        if v.iter().any(|c| !c.is_finite()) {
            return Err(invalid(format!(
                "vertex {i} has a non-finite coordinate ({}, {}, {})",
                v[0], v[1], v[2]
            )));
        }
    }
    let n = vertices.len();
    for (i, t) in triangles.iter().enumerate() {
        if let Some(bad) = t.iter().find(|&&k| k as usize >= n) {
            return Err(invalid(format!(
                "triangle {i} refers to vertex {bad}, but there are only {n} vertices"
            )));
        }
    }
    let mut report = RepairReport::default();

    // Weld exact duplicates. -0.0 and 0.0 are the same point: normalise the sign of zero.
    let key = |v: &[f64; 3]| v.map(|c| if c == 0.0 { 0u64 } else { c.to_bits() });
    let mut first_of: HashMap<[u64; 3], u32> = HashMap::with_capacity(n);
    let mut remap = Vec::with_capacity(n);
    for (i, v) in vertices.iter().enumerate() {
        let idx = u32::try_from(i).map_err(|_| invalid("more than 2^32 vertices".into()))?;
        let target = *first_of.entry(key(v)).or_insert(idx);
        if target != idx {
            report.welded_vertices += 1;
        }
        remap.push(target);
    }

    let mut seen: HashSet<[u32; 3]> = HashSet::with_capacity(triangles.len());
    let mut kept = Vec::with_capacity(triangles.len());
    for t in &triangles {
        // Indices were range-checked above, so `get` never fails here; keep it non-panicking anyway.
        let Some(w) = t
            .iter()
            .map(|&k| remap.get(k as usize).copied())
            .collect::<Option<Vec<u32>>>()
        else {
            continue;
        };
        let w = [w[0], w[1], w[2]];
        if w[0] == w[1] || w[1] == w[2] || w[0] == w[2] || zero_area(&vertices, w) {
            report.degenerate_triangles += 1;
            continue;
        }
        let mut sorted = w;
        sorted.sort_unstable();
        if !seen.insert(sorted) {
            report.duplicate_triangles += 1;
            continue;
        }
        kept.push(w);
    }
    if kept.is_empty() {
        return Err(invalid(format!(
            "no usable triangles ({} in the file, {} degenerate, {} duplicate)",
            triangles.len(),
            report.degenerate_triangles,
            report.duplicate_triangles
        )));
    }

    // Compact: keep only referenced vertices, in first-use order.
    let mut new_index: HashMap<u32, u32> = HashMap::new();
    let mut out_vertices = Vec::new();
    let mut out_triangles = Vec::with_capacity(kept.len());
    for t in kept {
        let mut nt = [0u32; 3];
        for (slot, &k) in nt.iter_mut().zip(t.iter()) {
            let next = out_vertices.len() as u32;
            *slot = *new_index.entry(k).or_insert_with(|| {
                out_vertices.push(vertices.get(k as usize).copied().unwrap_or_default());
                next
            });
        }
        out_triangles.push(nt);
    }
    report.unused_vertices = n - report.welded_vertices - out_vertices.len();
    Ok(MeshData {
        vertices: out_vertices,
        triangles: out_triangles,
        repairs: report,
    })
}

/// True when the triangle's area is zero (collinear corners), relative to its size.
fn zero_area(vertices: &[[f64; 3]], t: [u32; 3]) -> bool {
    let p = |k: u32| vertices.get(k as usize).copied().unwrap_or_default();
    let (a, b, c) = (p(t[0]), p(t[1]), p(t[2]));
    let u = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
    let v = [c[0] - a[0], c[1] - a[1], c[2] - a[2]];
    let cross = [
        u[1] * v[2] - u[2] * v[1],
        u[2] * v[0] - u[0] * v[2],
        u[0] * v[1] - u[1] * v[0],
    ];
    let area2 = cross.iter().map(|x| x * x).sum::<f64>();
    let scale = u.iter().chain(v.iter()).map(|x| x * x).sum::<f64>();
    // |u × v|² ≤ |u|²|v|²; "zero" means below rounding noise of the edge lengths.
    area2 <= scale * scale * 1e-24
}

/// Raw triangle soup as read from a file: file-axis vertices and indices.
pub(crate) type Soup = (Vec<[f64; 3]>, Vec<[u32; 3]>);

fn read_obj(path: &Path, what: &str) -> Result<Soup, MeshError> {
    let bytes = read_input(path)?;
    let opts = tobj::LoadOptions {
        triangulate: true,
        single_index: true,
        ..Default::default()
    };
    // `mtllib` is never followed: materials are unused, and the named file could be a
    // FIFO (a hang), `/dev/zero` (endless) or anything else on the machine.
    let (models, _materials) = tobj::load_obj_buf(&mut std::io::Cursor::new(bytes), &opts, |_| {
        Err(tobj::LoadError::OpenFileFailed)
    })
    .map_err(|e| MeshError::Read {
        path: what.to_string(),
        reason: e.to_string(),
    })?;
    let nv: usize = models.iter().map(|m| m.mesh.positions.len() / 3).sum();
    let nt: usize = models.iter().map(|m| m.mesh.indices.len() / 3).sum();
    check_budget(nv, nt, what)?;
    let mut vertices = Vec::with_capacity(nv);
    let mut triangles = Vec::with_capacity(nt);
    for model in &models {
        let base = vertices.len() as u64;
        let m = &model.mesh;
        vertices.extend(
            m.positions
                .chunks_exact(3)
                .map(|c| [c[0] as f64, c[1] as f64, c[2] as f64]),
        );
        for (fi, f) in m.indices.chunks_exact(3).enumerate() {
            let tri = offset_triangle(base, [f[0] as u64, f[1] as u64, f[2] as u64]).ok_or_else(
                || MeshError::Invalid {
                    what: what.to_string(),
                    reason: format!("object `{}` face {fi}: index out of range", model.name),
                },
            )?;
            triangles.push(tri);
        }
    }
    Ok((vertices, triangles))
}

/// A mesh file's bytes through the shared reader (regular file, size cap).
fn read_input(path: &Path) -> Result<Vec<u8>, MeshError> {
    input_file::read(path, InputKind::Mesh).map_err(MeshError::Input)
}

/// Refuses a mesh over the vertex or triangle budget.
fn check_budget(vertices: usize, triangles: usize, what: &str) -> Result<(), MeshError> {
    if vertices > MAX_MESH_VERTICES || triangles > MAX_MESH_TRIANGLES {
        return Err(MeshError::Invalid {
            what: what.to_string(),
            reason: format!(
                "{vertices} vertices and {triangles} triangles, more than the budget of {MAX_MESH_VERTICES} vertices and {MAX_MESH_TRIANGLES} triangles"
            ),
        });
    }
    Ok(())
}

/// Adds a vertex offset to a triangle's indices, refusing anything beyond u32.
pub(crate) fn offset_triangle(base: u64, t: [u64; 3]) -> Option<[u32; 3]> {
    let f = |k: u64| u32::try_from(base.checked_add(k)?).ok();
    Some([f(t[0])?, f(t[1])?, f(t[2])?])
}

fn read_stl(path: &Path, what: &str) -> Result<Soup, MeshError> {
    let bytes = read_input(path)?;
    // Binary STL: 84-byte header, then 50 bytes a facet; the facet count is bounded by the
    // capped file size, so stl_io's reading cannot outgrow it.
    let mesh =
        stl_io::read_stl(&mut std::io::Cursor::new(bytes)).map_err(|e| MeshError::Invalid {
            what: what.to_string(),
            reason: format!("not a valid STL file: {e}"),
        })?;
    check_budget(mesh.vertices.len(), mesh.faces.len(), what)?;
    let vertices = mesh
        .vertices
        .iter()
        .map(|v| [v[0] as f64, v[1] as f64, v[2] as f64])
        .collect();
    let mut triangles = Vec::with_capacity(mesh.faces.len());
    for (i, f) in mesh.faces.iter().enumerate() {
        let v = f.vertices;
        let tri = offset_triangle(0, [v[0] as u64, v[1] as u64, v[2] as u64]).ok_or_else(|| {
            MeshError::Invalid {
                what: what.to_string(),
                reason: format!("facet {i}: index out of range"),
            }
        })?;
        triangles.push(tri);
    }
    Ok((vertices, triangles))
}
