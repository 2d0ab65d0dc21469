//! Mesh loading and repair: fixtures in `tests/data/`, broken files, a GLB built here.

use std::path::{Path, PathBuf};

use skybench::mesh::{self, MeshData, MeshError, MeshSource};
use skybench::scene::Vec3;

fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(name)
}

fn src(path: PathBuf, z_up: bool, scale: f64) -> MeshSource {
    MeshSource {
        path,
        scale: Vec3::new(scale, scale, scale),
        z_up,
    }
}

/// (min, max) corner of the vertices.
fn bounds(m: &MeshData) -> ([f64; 3], [f64; 3]) {
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for v in &m.vertices {
        for k in 0..3 {
            lo[k] = lo[k].min(v[k]);
            hi[k] = hi[k].max(v[k]);
        }
    }
    (lo, hi)
}

fn assert_cube(m: &MeshData, lo: [f64; 3], hi: [f64; 3]) {
    assert_eq!(m.triangles.len(), 12, "a cube has 12 triangles");
    assert_eq!(m.vertices.len(), 8, "welded cube has 8 vertices");
    let (l, h) = bounds(m);
    for k in 0..3 {
        assert!(
            (l[k] - lo[k]).abs() < 1e-9 && (h[k] - hi[k]).abs() < 1e-9,
            "bounds {l:?} {h:?}"
        );
    }
}

#[test]
fn obj_cube_loads_scaled_and_converted_to_ned() {
    // z-up file: (x, y, z) → (y, x, −z); scale 2 first.
    let m = mesh::load(&src(data("cube.obj"), true, 2.0)).unwrap();
    assert_cube(&m, [0.0, 0.0, -2.0], [2.0, 2.0, 0.0]);
    assert!(m.repairs.is_clean(), "{:?}", m.repairs);
}

#[test]
fn obj_without_z_up_keeps_axes() {
    let m = mesh::load(&src(data("cube.obj"), false, 1.0)).unwrap();
    assert_cube(&m, [0.0, 0.0, 0.0], [1.0, 1.0, 1.0]);
}

#[test]
fn stl_ascii_and_binary_weld_to_the_same_cube() {
    for f in ["cube_ascii.stl", "cube_binary.stl"] {
        let m = mesh::load(&src(data(f), true, 1.0)).unwrap();
        assert_cube(&m, [0.0, 0.0, -1.0], [1.0, 1.0, 0.0]);
    }
}

#[test]
fn per_axis_scale_applies_in_file_axes() {
    let s = MeshSource {
        path: data("cube.obj"),
        scale: Vec3::new(1.0, 2.0, 3.0),
        z_up: true,
    };
    let m = mesh::load(&s).unwrap();
    // file y (2) becomes north, file x (1) east, file z (3) up.
    let (l, h) = bounds(&m);
    assert_eq!((l, h), ([0.0, 0.0, -3.0], [2.0, 1.0, 0.0]));
}

#[test]
fn gltf_embedded_buffer_with_node_transforms() {
    // Node translation +10 along glTF x; glTF y-up → z-up → NED.
    let m = mesh::load(&src(data("cube.gltf"), true, 1.0)).unwrap();
    assert_cube(&m, [-1.0, 10.0, -1.0], [0.0, 11.0, 0.0]);
}

/// A one-triangle GLB with a BIN chunk, written to a temp file.
fn write_glb(dir: &Path, translation: [f64; 3]) -> PathBuf {
    let pos: Vec<u8> = [[0f32, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]
        .iter()
        .flat_map(|v| v.iter().flat_map(|c| c.to_le_bytes()))
        .collect();
    let json = serde_json::json!({
        "asset": {"version": "2.0"},
        "scene": 0, "scenes": [{"nodes": [0]}],
        "nodes": [{"mesh": 0, "translation": translation}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0}}]}],
        "buffers": [{"byteLength": pos.len()}],
        "bufferViews": [{"buffer": 0, "byteOffset": 0, "byteLength": pos.len()}],
        "accessors": [{"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3",
                       "min": [0, 0, 0], "max": [1, 1, 0]}]
    });
    let mut j = serde_json::to_vec(&json).unwrap();
    while !j.len().is_multiple_of(4) {
        j.push(b' ');
    }
    let total = 12 + 8 + j.len() + 8 + pos.len();
    let mut glb = Vec::new();
    glb.extend_from_slice(b"glTF");
    glb.extend_from_slice(&2u32.to_le_bytes());
    glb.extend_from_slice(&(total as u32).to_le_bytes());
    glb.extend_from_slice(&(j.len() as u32).to_le_bytes());
    glb.extend_from_slice(b"JSON");
    glb.extend_from_slice(&j);
    glb.extend_from_slice(&(pos.len() as u32).to_le_bytes());
    glb.extend_from_slice(b"BIN\0");
    glb.extend_from_slice(&pos);
    let path = dir.join("tri.glb");
    std::fs::write(&path, glb).unwrap();
    path
}

#[test]
fn glb_with_bin_chunk_and_no_indices() {
    let dir = std::env::temp_dir().join(format!("skybench-mesh-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = write_glb(&dir, [0.0, 5.0, 0.0]);
    let m = mesh::load(&src(p, false, 1.0)).unwrap();
    assert_eq!(m.triangles.len(), 1);
    // glTF y-up → z-up: (x, y, z) → (x, −z, y); translation +5 in glTF y becomes z = 5.
    let (l, h) = bounds(&m);
    assert_eq!((l, h), ([0.0, 0.0, 5.0], [1.0, 0.0, 6.0]));
    std::fs::remove_dir_all(&dir).ok();
}

fn err_of(name: &str) -> String {
    match mesh::load(&src(data(name), true, 1.0)) {
        Ok(m) => panic!("{name} loaded: {m:?}"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn nan_vertex_is_rejected_naming_file_and_vertex() {
    let e = err_of("nan.obj");
    assert!(
        e.contains("nan.obj") && e.contains("vertex 2") && e.contains("non-finite"),
        "{e}"
    );
}

#[test]
fn bad_index_is_rejected_naming_the_file() {
    let e = err_of("bad_index.obj");
    assert!(e.contains("bad_index.obj"), "{e}");
}

#[test]
fn empty_and_degenerate_only_meshes_have_no_usable_triangles() {
    for f in ["empty.obj", "degenerate.obj"] {
        let e = err_of(f);
        assert!(e.contains(f) && e.contains("no usable triangles"), "{e}");
    }
    assert!(err_of("degenerate.obj").contains("2 degenerate"));
}

#[test]
fn missing_file_and_unknown_format_are_errors() {
    let e = err_of("does-not-exist.obj");
    assert!(
        e.contains("does-not-exist.obj") && e.contains("not found"),
        "{e}"
    );
    let e = mesh::load(&src(data("cube.ply"), true, 1.0)).unwrap_err();
    assert!(matches!(e, MeshError::Format { .. }), "{e}");
    let e = err_of("does-not-exist.stl");
    assert!(e.contains("does-not-exist.stl"), "{e}");
    let e = err_of("does-not-exist.gltf");
    assert!(e.contains("does-not-exist.gltf"), "{e}");
}

#[test]
fn garbage_stl_and_gltf_are_errors_not_panics() {
    let dir = std::env::temp_dir().join(format!("skybench-garbage-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for name in ["g.stl", "g.gltf", "g.glb", "g.obj"] {
        let p = dir.join(name);
        std::fs::write(&p, b"\x00\x01garbage{not a mesh").unwrap();
        assert!(mesh::load(&src(p, true, 1.0)).is_err(), "{name} loaded");
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn repair_welds_drops_and_counts() {
    let v = vec![
        [0.0, 0.0, 0.0],
        [1.0, 0.0, 0.0],
        [0.0, 1.0, 0.0],
        [-0.0, 0.0, 0.0], // duplicate of 0 (signed zero)
        [5.0, 5.0, 5.0],  // unused
        [2.0, 0.0, 0.0],  // collinear with 0 and 1
    ];
    let t = vec![[0, 1, 2], [3, 1, 2], [2, 1, 0], [0, 1, 5], [0, 0, 1]];
    let m = mesh::repair(v, t, "test").unwrap();
    assert_eq!(m.triangles.len(), 1);
    assert_eq!(m.vertices.len(), 3);
    let r = m.repairs;
    assert_eq!(r.welded_vertices, 1);
    assert_eq!(
        r.duplicate_triangles, 2,
        "[3,1,2] welds onto [0,1,2]; [2,1,0] is the same face"
    );
    assert_eq!(r.degenerate_triangles, 2);
    assert_eq!(
        r.unused_vertices, 2,
        "vertex 4 and, after dropping, vertex 5"
    );
}

#[test]
fn repair_rejects_out_of_range_and_infinite() {
    let e = mesh::repair(vec![[0.0; 3]; 3], vec![[0, 1, 3]], "x.obj")
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("x.obj") && e.contains("triangle 0") && e.contains("vertex 3"),
        "{e}"
    );
    let e = mesh::repair(vec![[0.0, f64::INFINITY, 0.0]], vec![], "y.stl")
        .unwrap_err()
        .to_string();
    assert!(e.contains("y.stl") && e.contains("vertex 0"), "{e}");
}
