//! Mesh files (OBJ, STL, glTF/GLB) and generated meshes: loading, validation, repair.
//!
//! Every loader produces vertices already scaled and converted into the
//! obstacle frame (NED axes, see [`MeshSource`]) and then runs [`repair`], so
//! downstream code (the world's trimesh colliders) only ever sees finite
//! coordinates, in-range indices and non-degenerate, unique triangles.

use std::collections::{HashMap, HashSet};
use std::path::Path;

mod source;

pub use source::MeshSource;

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
            let (v, t) = read_gltf(&src.path, &what)?;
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
type Soup = (Vec<[f64; 3]>, Vec<[u32; 3]>);

fn read_obj(path: &Path, what: &str) -> Result<Soup, MeshError> {
    let opts = tobj::LoadOptions {
        triangulate: true,
        single_index: true,
        ..Default::default()
    };
    let (models, _materials) = tobj::load_obj(path, &opts).map_err(|e| MeshError::Read {
        path: what.to_string(),
        reason: e.to_string(),
    })?;
    let mut vertices = Vec::new();
    let mut triangles = Vec::new();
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

/// Adds a vertex offset to a triangle's indices, refusing anything beyond u32.
fn offset_triangle(base: u64, t: [u64; 3]) -> Option<[u32; 3]> {
    let f = |k: u64| u32::try_from(base.checked_add(k)?).ok();
    Some([f(t[0])?, f(t[1])?, f(t[2])?])
}

fn read_stl(path: &Path, what: &str) -> Result<Soup, MeshError> {
    let read_err = |e: std::io::Error| MeshError::Read {
        path: what.to_string(),
        reason: e.to_string(),
    };
    let file = std::fs::File::open(path).map_err(read_err)?;
    let mut reader = std::io::BufReader::new(file);
    let mesh = stl_io::read_stl(&mut reader).map_err(|e| MeshError::Invalid {
        what: what.to_string(),
        reason: format!("not a valid STL file: {e}"),
    })?;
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

fn read_gltf(path: &Path, what: &str) -> Result<Soup, MeshError> {
    let invalid = |reason: String| MeshError::Invalid {
        what: what.to_string(),
        reason,
    };
    let bytes = std::fs::read(path).map_err(|e| MeshError::Read {
        path: what.to_string(),
        reason: e.to_string(),
    })?;
    // gltf trusts the GLB header's total length: from a reader it allocates that
    // many bytes up front (a 760-byte file could ask for 4 GiB), and a length
    // under the 12-byte header overflows. Check it against the real file first.
    if let Some(head) = bytes.get(..12).filter(|h| h.starts_with(b"glTF")) {
        let declared = u32::from_le_bytes([head[8], head[9], head[10], head[11]]) as usize;
        if declared < 12 || declared > bytes.len() {
            return Err(invalid(format!(
                "not a valid glTF file: GLB header declares {declared} bytes, the file has {}",
                bytes.len()
            )));
        }
    }
    check_gltf_accessors(&bytes, &invalid)?;
    let gltf = gltf::Gltf::from_slice(&bytes).map_err(|e| match e {
        gltf::Error::Io(io) => MeshError::Read {
            path: what.to_string(),
            reason: io.to_string(),
        },
        other => MeshError::Invalid {
            what: what.to_string(),
            reason: format!("not a valid glTF file: {other}"),
        },
    })?;
    let gltf::Gltf { document, blob } = gltf;
    let buffers = gltf::import_buffers(&document, path.parent(), blob)
        .map_err(|e| invalid(format!("cannot load its buffers: {e}")))?;

    let mut out: Soup = (Vec::new(), Vec::new());
    // Walk the default scene (or every scene), applying node transforms; a document
    // without scenes still has meshes, which are then taken untransformed.
    let scenes: Vec<gltf::Scene> = match document.default_scene() {
        Some(s) => vec![s],
        None => document.scenes().collect(),
    };
    if scenes.is_empty() {
        for mesh in document.meshes() {
            add_gltf_mesh(&mesh, &IDENTITY, &buffers, &mut out, &invalid)?;
        }
    } else {
        for scene in scenes {
            // Explicit stack instead of recursion: a malicious node graph cannot blow the stack,
            // and a depth cap stops cycles (which validation should already have refused).
            let mut stack: Vec<(gltf::Node, [[f64; 4]; 4], usize)> =
                scene.nodes().map(|n| (n, IDENTITY, 0)).collect();
            while let Some((node, parent, depth)) = stack.pop() {
                if depth > 64 {
                    return Err(invalid(
                        "node hierarchy deeper than 64 levels (cycle?)".into(),
                    ));
                }
                let local = node.transform().matrix().map(|col| col.map(f64::from));
                let world = mat_mul(&parent, &local);
                if let Some(mesh) = node.mesh() {
                    add_gltf_mesh(&mesh, &world, &buffers, &mut out, &invalid)?;
                }
                stack.extend(node.children().map(|c| (c, world, depth + 1)));
            }
        }
    }
    Ok(out)
}

/// gltf-json 1.4's validator indexes the accessor list by a primitive's
/// attribute without a bounds check (a panic on a dangling index): check the
/// attributes on an unvalidated parse first. Parse errors are left to the real parse.
fn check_gltf_accessors(
    bytes: &[u8],
    invalid: &dyn Fn(String) -> MeshError,
) -> Result<(), MeshError> {
    let Ok(unchecked) = gltf::Gltf::from_slice_without_validation(bytes) else {
        return Ok(());
    };
    let root = unchecked.document.as_json();
    let n = root.accessors.len();
    for (mi, mesh) in root.meshes.iter().enumerate() {
        for (pi, prim) in mesh.primitives.iter().enumerate() {
            if let Some(a) = prim.attributes.values().find(|a| a.value() >= n) {
                return Err(invalid(format!(
                    "not a valid glTF file: mesh {mi} primitive {pi} uses accessor {}, but there are only {n}",
                    a.value()
                )));
            }
        }
    }
    Ok(())
}

/// 4×4 identity, column-major like glTF.
const IDENTITY: [[f64; 4]; 4] = [
    [1.0, 0.0, 0.0, 0.0],
    [0.0, 1.0, 0.0, 0.0],
    [0.0, 0.0, 1.0, 0.0],
    [0.0, 0.0, 0.0, 1.0],
];

/// Product a·b of column-major 4×4 matrices.
fn mat_mul(a: &[[f64; 4]; 4], b: &[[f64; 4]; 4]) -> [[f64; 4]; 4] {
    let mut m = [[0.0; 4]; 4];
    for (c, col) in m.iter_mut().enumerate() {
        for (r, cell) in col.iter_mut().enumerate() {
            *cell = (0..4).map(|k| a[k][r] * b[c][k]).sum();
        }
    }
    m
}

fn add_gltf_mesh(
    mesh: &gltf::Mesh,
    m: &[[f64; 4]; 4],
    buffers: &[gltf::buffer::Data],
    out: &mut Soup,
    invalid: &dyn Fn(String) -> MeshError,
) -> Result<(), MeshError> {
    for prim in mesh.primitives() {
        // Points and lines have no surface; the beam cannot hit them.
        if prim.mode() != gltf::mesh::Mode::Triangles {
            continue;
        }
        // gltf's reader asserts (panics) when an accessor's element type is not
        // the one it reads: check POSITION is VEC3 float and indices scalar integers.
        use gltf::accessor::{DataType, Dimensions};
        if let Some(a) = prim.get(&gltf::Semantic::Positions)
            && (a.data_type() != DataType::F32 || a.dimensions() != Dimensions::Vec3)
        {
            return Err(invalid(format!(
                "mesh {} primitive {}: POSITION must be VEC3 of FLOAT, got {:?} of {:?}",
                mesh.index(),
                prim.index(),
                a.dimensions(),
                a.data_type()
            )));
        }
        if let Some(a) = prim.indices()
            && (a.dimensions() != Dimensions::Scalar
                || !matches!(a.data_type(), DataType::U8 | DataType::U16 | DataType::U32))
        {
            return Err(invalid(format!(
                "mesh {} primitive {}: indices must be SCALAR unsigned integers, got {:?} of {:?}",
                mesh.index(),
                prim.index(),
                a.dimensions(),
                a.data_type()
            )));
        }
        let reader = prim.reader(|b| buffers.get(b.index()).map(|d| d.0.as_slice()));
        let Some(positions) = reader.read_positions() else {
            return Err(invalid(format!(
                "mesh {} primitive {}: no POSITION attribute",
                mesh.index(),
                prim.index()
            )));
        };
        let base = out.0.len() as u64;
        let count = positions.len() as u64;
        out.0.extend(positions.map(|p| {
            let p = p.map(f64::from);
            [0, 1, 2].map(|r| m[0][r] * p[0] + m[1][r] * p[1] + m[2][r] * p[2] + m[3][r])
        }));
        let indices: Vec<u64> = match reader.read_indices() {
            Some(ix) => ix.into_u32().map(u64::from).collect(),
            None => (0..count).collect(),
        };
        for (i, t) in indices.chunks_exact(3).enumerate() {
            if t.iter().any(|&k| k >= count) {
                return Err(invalid(format!(
                    "mesh {} primitive {} triangle {i}: index out of range ({} vertices)",
                    mesh.index(),
                    prim.index(),
                    count
                )));
            }
            let tri = offset_triangle(base, [t[0], t[1], t[2]])
                .ok_or_else(|| invalid("more than 2^32 vertices".into()))?;
            out.1.push(tri);
        }
    }
    Ok(())
}
