//! glTF/GLB loading that never trusts a count: buffers are resolved through the shared
//! reader, every accessor is bounds-checked against its buffer before anything is
//! allocated, and the node graph's expansion is counted against the mesh budget before it
//! is walked.
//!
//! gltf's own `import` reads any URI (a `/dev/zero` buffer is read until memory runs out)
//! and its accessor reader trusts `count` (a 700-byte file with a sparse accessor of count
//! 10^12 makes it reserve terabytes). So this module uses only gltf's parser and validator
//! and reads buffers and accessors itself.

use std::path::{Component, Path, PathBuf};

use super::{MAX_MESH_TRIANGLES, MAX_MESH_VERTICES, MeshError, Soup, offset_triangle};
use crate::input_file::{self, BUFFER_MAX_BYTES, InputKind};

/// Most node visits when the scene graph is expanded (a node reachable along several paths
/// counts once per path): a 4 kB DAG can name 2^40 instances.
pub const MAX_NODE_INSTANCES: u64 = 1_000_000;

type Invalid<'a> = &'a dyn Fn(String) -> MeshError;

/// A mesh to read and its world matrix (column-major, glTF's file axes).
type Instance<'a> = (gltf::Mesh<'a>, [[f64; 4]; 4]);

/// Reads a glTF or GLB file into file-axis (y-up) triangles with node transforms applied.
pub(super) fn read_gltf(path: &Path, what: &str) -> Result<Soup, MeshError> {
    let invalid = |reason: String| MeshError::Invalid {
        what: what.to_string(),
        reason,
    };
    let bytes = input_file::read(path, InputKind::Mesh)?;
    let (document, blob) = parse(&bytes, &invalid)?;
    let plan = plan(&document, &invalid)?;
    let buffers = load_buffers(&document, path, blob, &invalid)?;

    let mut out: Soup = (Vec::new(), Vec::new());
    for (mesh, m) in plan {
        add_mesh(&mesh, &m, &buffers, &mut out, &invalid)?;
    }
    Ok(out)
}

/// The files a glTF pulls in besides itself: its external buffers, resolved as the loader
/// resolves them (images are never read: materials are unused). `data:` URIs and the GLB
/// blob are inside the file.
pub(super) fn referenced_files(path: &Path) -> Result<Vec<PathBuf>, MeshError> {
    let what = path.display().to_string();
    let invalid = |reason: String| MeshError::Invalid {
        what: what.clone(),
        reason,
    };
    let bytes = input_file::read(path, InputKind::Mesh)?;
    let (document, _) = parse(&bytes, &invalid)?;
    let mut out = Vec::new();
    for b in document.buffers() {
        if let gltf::buffer::Source::Uri(uri) = b.source()
            && !uri.starts_with("data:")
        {
            let p = resolve_uri(path, uri)
                .map_err(|why| invalid(format!("buffer {} (uri {uri:?}): {why}", b.index())))?;
            if !out.contains(&p) {
                out.push(p);
            }
        }
    }
    Ok(out)
}

/// Header check, the dangling-accessor pre-check, then gltf's validating parse.
fn parse(
    bytes: &[u8],
    invalid: Invalid<'_>,
) -> Result<(gltf::Document, Option<Vec<u8>>), MeshError> {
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
    check_dangling_accessors(bytes, invalid)?;
    let gltf = gltf::Gltf::from_slice(bytes)
        .map_err(|e| invalid(format!("not a valid glTF file: {e}")))?;
    Ok((gltf.document, gltf.blob))
}

/// gltf-json 1.4's validator indexes the accessor list by a primitive's
/// attribute without a bounds check (a panic on a dangling index): check the
/// attributes on an unvalidated parse first. Parse errors are left to the real parse.
fn check_dangling_accessors(bytes: &[u8], invalid: Invalid<'_>) -> Result<(), MeshError> {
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

/// What one mesh instance costs: vertices and triangles of its triangle primitives, as the
/// accessors declare them (their counts are checked against the buffers later).
fn mesh_cost(mesh: &gltf::Mesh) -> (u64, u64) {
    let (mut v, mut t) = (0u64, 0u64);
    for prim in mesh.primitives() {
        if prim.mode() != gltf::mesh::Mode::Triangles {
            continue;
        }
        let nv = prim
            .get(&gltf::Semantic::Positions)
            .map_or(0, |a| a.count() as u64);
        let ni = prim.indices().map_or(nv, |a| a.count() as u64);
        v = v.saturating_add(nv);
        t = t.saturating_add(ni / 3);
    }
    (v, t)
}

/// The mesh instances to read, each with its world matrix, after counting what the node
/// graph expands to — instances, vertices, triangles, all saturating — against the budget,
/// so that a DAG naming 2^40 instances is refused without being walked.
fn plan<'a>(doc: &'a gltf::Document, invalid: Invalid<'_>) -> Result<Vec<Instance<'a>>, MeshError> {
    let scenes: Vec<gltf::Scene> = match doc.default_scene() {
        Some(s) => vec![s],
        None => doc.scenes().collect(),
    };
    // A document without scenes still has meshes, which are then taken untransformed.
    if scenes.is_empty() {
        let (mut v, mut t) = (0u64, 0u64);
        for mesh in doc.meshes() {
            let (mv, mt) = mesh_cost(&mesh);
            v = v.saturating_add(mv);
            t = t.saturating_add(mt);
        }
        check_budget(doc.meshes().len() as u64, v, t, invalid)?;
        return Ok(doc.meshes().map(|m| (m, IDENTITY)).collect());
    }

    // Per node: (visits, vertices, triangles) of its subtree, by an explicit post-order
    // walk (no recursion: a 100 000-deep chain must not blow the stack). A node met again
    // while on the path is a cycle.
    let n = doc.nodes().len();
    let mut cost: Vec<Option<(u64, u64, u64)>> = vec![None; n];
    let mut on_path = vec![false; n];
    let nodes: Vec<gltf::Node> = doc.nodes().collect();
    let (mut visits, mut verts, mut tris) = (0u64, 0u64, 0u64);
    for scene in &scenes {
        for root in scene.nodes() {
            let mut stack: Vec<(usize, bool)> = vec![(root.index(), false)];
            while let Some((i, children_done)) = stack.pop() {
                if cost.get(i).copied().flatten().is_some() {
                    continue;
                }
                let Some(node) = nodes.get(i) else { continue };
                if children_done {
                    on_path[i] = false;
                    let (mut c, mut v, mut t) = (1u64, 0u64, 0u64);
                    if let Some(mesh) = node.mesh() {
                        let (mv, mt) = mesh_cost(&mesh);
                        v = mv;
                        t = mt;
                    }
                    for ch in node.children() {
                        let (cc, cv, ct) = cost[ch.index()].unwrap_or((0, 0, 0));
                        c = c.saturating_add(cc);
                        v = v.saturating_add(cv);
                        t = t.saturating_add(ct);
                    }
                    cost[i] = Some((c, v, t));
                    continue;
                }
                if on_path[i] {
                    return Err(invalid(format!("node {i} is its own ancestor (a cycle)")));
                }
                on_path[i] = true;
                stack.push((i, true));
                for ch in node.children() {
                    if on_path.get(ch.index()).copied().unwrap_or(false) {
                        return Err(invalid(format!(
                            "node {} is its own ancestor (a cycle through node {i})",
                            ch.index()
                        )));
                    }
                    stack.push((ch.index(), false));
                }
            }
            let (c, v, t) = cost[root.index()].unwrap_or((0, 0, 0));
            visits = visits.saturating_add(c);
            verts = verts.saturating_add(v);
            tris = tris.saturating_add(t);
        }
    }
    check_budget(visits, verts, tris, invalid)?;

    // Within budget: expand, applying node transforms.
    let mut out = Vec::new();
    for scene in scenes {
        let mut stack: Vec<(gltf::Node, [[f64; 4]; 4])> =
            scene.nodes().map(|n| (n, IDENTITY)).collect();
        while let Some((node, parent)) = stack.pop() {
            let local = node.transform().matrix().map(|col| col.map(f64::from));
            let world = mat_mul(&parent, &local);
            if let Some(mesh) = node.mesh() {
                out.push((mesh, world));
            }
            stack.extend(node.children().map(|c| (c, world)));
        }
    }
    Ok(out)
}

fn check_budget(
    instances: u64,
    vertices: u64,
    triangles: u64,
    invalid: Invalid<'_>,
) -> Result<(), MeshError> {
    if instances > MAX_NODE_INSTANCES {
        return Err(invalid(format!(
            "the node graph expands to {instances} node instances, more than the {MAX_NODE_INSTANCES} a mesh may have"
        )));
    }
    if vertices > MAX_MESH_VERTICES as u64 || triangles > MAX_MESH_TRIANGLES as u64 {
        return Err(invalid(format!(
            "the mesh expands to {vertices} vertices and {triangles} triangles (with node instances), more than the budget of {MAX_MESH_VERTICES} vertices and {MAX_MESH_TRIANGLES} triangles"
        )));
    }
    Ok(())
}

/// Resolves a buffer URI against the glTF's directory. Only plain relative paths inside
/// that directory are followed: an absolute path, a `..` component or a scheme (`file:`,
/// `http:`) is refused, so a mesh from elsewhere cannot make the bench read (and the
/// evidence attach) arbitrary files.
fn resolve_uri(gltf_path: &Path, uri: &str) -> Result<PathBuf, String> {
    if let Some(colon) = uri.find(':')
        && uri[..colon]
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || "+-.".contains(c))
    {
        return Err("only relative file names and data: URIs are read".into());
    }
    let decoded = percent_decode(uri).ok_or("bad percent-encoding")?;
    let rel = Path::new(&decoded);
    if rel.is_absolute()
        || rel
            .components()
            .any(|c| !matches!(c, Component::Normal(_) | Component::CurDir))
    {
        return Err(
            "must be a relative path inside the glTF's directory (no absolute path, no `..`)"
                .into(),
        );
    }
    let dir = gltf_path.parent().unwrap_or(Path::new("."));
    Ok(dir.join(rel))
}

/// `%XX` decoding of a URI path; `None` on a malformed escape or non-UTF-8 result.
fn percent_decode(s: &str) -> Option<String> {
    let b = s.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    while i < b.len() {
        if b[i] == b'%' {
            let hex = std::str::from_utf8(b.get(i + 1..i + 3)?).ok()?;
            out.push(u8::from_str_radix(hex, 16).ok()?);
            i += 3;
        } else {
            out.push(b[i]);
            i += 1;
        }
    }
    String::from_utf8(out).ok()
}

/// Every buffer's bytes: the GLB blob, a decoded `data:` URI or a file through the shared
/// reader; each must hold at least the `byteLength` it declares.
fn load_buffers(
    doc: &gltf::Document,
    path: &Path,
    mut blob: Option<Vec<u8>>,
    invalid: Invalid<'_>,
) -> Result<Vec<Vec<u8>>, MeshError> {
    let mut out = Vec::with_capacity(doc.buffers().len());
    for b in doc.buffers() {
        let i = b.index();
        let data = match b.source() {
            gltf::buffer::Source::Bin => blob.take().ok_or_else(|| {
                invalid(format!(
                    "buffer {i} refers to a GLB binary chunk, but there is none"
                ))
            })?,
            gltf::buffer::Source::Uri(uri) if uri.starts_with("data:") => decode_data_uri(uri)
                .map_err(|why| invalid(format!("buffer {i}: data URI: {why}")))?,
            gltf::buffer::Source::Uri(uri) => {
                let file = resolve_uri(path, uri)
                    .map_err(|why| invalid(format!("buffer {i} (uri {uri:?}): {why}")))?;
                input_file::read(&file, InputKind::Buffer)
                    .map_err(|e| invalid(format!("buffer {i} (uri {uri:?}): {e}")))?
            }
        };
        if data.len() < b.length() {
            return Err(invalid(format!(
                "buffer {i} declares {} bytes, but has {}",
                b.length(),
                data.len()
            )));
        }
        out.push(data);
    }
    Ok(out)
}

/// Decodes `data:[<media type>];base64,<data>`, refusing anything decoding to more than
/// [`BUFFER_MAX_BYTES`] before decoding.
fn decode_data_uri(uri: &str) -> Result<Vec<u8>, String> {
    let (head, payload) = uri.split_once(',').ok_or("no `,` in the data URI")?;
    if !head.ends_with(";base64") {
        return Err("only base64 data URIs are supported".into());
    }
    if (payload.len() as u64 / 4).saturating_mul(3) > BUFFER_MAX_BYTES {
        return Err(format!(
            "decodes to more than the {BUFFER_MAX_BYTES} bytes a buffer may have"
        ));
    }
    base64_decode(payload).ok_or_else(|| "not valid base64".into())
}

/// Standard base64 (RFC 4648, `=` padding optional).
fn base64_decode(s: &str) -> Option<Vec<u8>> {
    let val = |c: u8| -> Option<u32> {
        Some(match c {
            b'A'..=b'Z' => c - b'A',
            b'a'..=b'z' => c - b'a' + 26,
            b'0'..=b'9' => c - b'0' + 52,
            b'+' => 62,
            b'/' => 63,
            _ => return None,
        } as u32)
    };
    let s = s.trim_end_matches('=').as_bytes();
    let mut out = Vec::with_capacity(s.len() / 4 * 3 + 3);
    for chunk in s.chunks(4) {
        if chunk.len() == 1 {
            return None;
        }
        let mut acc = 0u32;
        for (k, &c) in chunk.iter().enumerate() {
            acc |= val(c)? << (18 - 6 * k);
        }
        let bytes = acc.to_be_bytes();
        out.extend_from_slice(&bytes[1..chunk.len()]);
    }
    Some(out)
}

/// Where an accessor's elements lie, all bounds checked: element `k` is
/// `data[start + k·stride ..][..elem]`, or zero when there is no buffer view.
struct Layout<'b> {
    data: &'b [u8],
    start: usize,
    stride: usize,
    elem: usize,
    count: usize,
}

/// The bytes `offset..offset + len` of a buffer view, checked against its buffer.
fn view_bytes<'b>(
    view: &gltf::buffer::View,
    buffers: &'b [Vec<u8>],
    invalid: Invalid<'_>,
) -> Result<&'b [u8], MeshError> {
    let buf = buffers.get(view.buffer().index()).ok_or_else(|| {
        invalid(format!(
            "buffer view {} names a missing buffer",
            view.index()
        ))
    })?;
    view.offset()
        .checked_add(view.length())
        .and_then(|end| buf.get(view.offset()..end))
        .ok_or_else(|| {
            invalid(format!(
                "buffer view {} (offset {}, length {}) lies outside its buffer of {} bytes",
                view.index(),
                view.offset(),
                view.length(),
                buf.len()
            ))
        })
}

/// Checks an accessor's extent against its view and buffer and its count against the
/// budget, before any element is read.
fn layout<'b>(
    acc: &gltf::Accessor,
    buffers: &'b [Vec<u8>],
    max_count: usize,
    invalid: Invalid<'_>,
) -> Result<Layout<'b>, MeshError> {
    let (count, elem) = (acc.count(), acc.size());
    if count > max_count {
        return Err(invalid(format!(
            "accessor {} has count {count}, more than the {max_count} a mesh may have",
            acc.index()
        )));
    }
    let Some(view) = acc.view() else {
        return Ok(Layout {
            data: &[],
            start: 0,
            stride: elem,
            elem,
            count,
        });
    };
    let data = view_bytes(&view, buffers, invalid)?;
    let stride = view.stride().unwrap_or(elem);
    if stride < elem {
        return Err(invalid(format!(
            "accessor {}: byteStride {stride} is less than its element size {elem}",
            acc.index()
        )));
    }
    let end = match count {
        0 => Some(acc.offset()),
        n => (n - 1)
            .checked_mul(stride)
            .and_then(|x| x.checked_add(acc.offset()))
            .and_then(|x| x.checked_add(elem)),
    };
    if end.is_none_or(|e| e > data.len()) {
        return Err(invalid(format!(
            "accessor {} (offset {}, count {count}, stride {stride}) reads past the end of buffer view {} ({} bytes)",
            acc.index(),
            acc.offset(),
            view.index(),
            data.len()
        )));
    }
    Ok(Layout {
        data,
        start: acc.offset(),
        stride,
        elem,
        count,
    })
}

/// Reads an accessor's elements through `decode` (element bytes → value), applying sparse
/// substitution, every extent checked first.
fn read_accessor<T: Copy>(
    acc: &gltf::Accessor,
    buffers: &[Vec<u8>],
    max_count: usize,
    zero: T,
    decode: impl Fn(&[u8]) -> T,
    invalid: Invalid<'_>,
) -> Result<Vec<T>, MeshError> {
    let l = layout(acc, buffers, max_count, invalid)?;
    let mut out: Vec<T> = if l.data.is_empty() && acc.view().is_none() {
        vec![zero; l.count]
    } else {
        (0..l.count)
            .map(|k| {
                let at = l.start + k * l.stride;
                l.data.get(at..at + l.elem).map_or(zero, &decode)
            })
            .collect()
    };
    if let Some(sp) = acc.sparse() {
        let n = sp.count();
        if n > l.count {
            return Err(invalid(format!(
                "accessor {}: sparse count {n} exceeds the accessor's count {}",
                acc.index(),
                l.count
            )));
        }
        let (ix, vals) = (sp.indices(), sp.values());
        let isize = ix.index_type().size();
        let idata = view_bytes(&ix.view(), buffers, invalid)?;
        let vdata = view_bytes(&vals.view(), buffers, invalid)?;
        let fits = |d: &[u8], off: usize, size: usize| {
            n.checked_mul(size)
                .and_then(|b| b.checked_add(off))
                .is_some_and(|end| end <= d.len())
        };
        if !fits(idata, ix.offset(), isize) || !fits(vdata, vals.offset(), l.elem) {
            return Err(invalid(format!(
                "accessor {}: sparse indices or values ({n} of them) read past their buffer views",
                acc.index()
            )));
        }
        for k in 0..n {
            let at = ix.offset() + k * isize;
            let i = match isize {
                1 => idata[at] as usize,
                2 => u16::from_le_bytes([idata[at], idata[at + 1]]) as usize,
                _ => u32::from_le_bytes([idata[at], idata[at + 1], idata[at + 2], idata[at + 3]])
                    as usize,
            };
            let slot = out.get_mut(i).ok_or_else(|| {
                invalid(format!(
                    "accessor {}: sparse index {i} is not below its count {}",
                    acc.index(),
                    l.count
                ))
            })?;
            let v = vals.offset() + k * l.elem;
            *slot = decode(&vdata[v..v + l.elem]);
        }
    }
    Ok(out)
}

fn f32_at(b: &[u8], k: usize) -> f32 {
    f32::from_le_bytes([b[4 * k], b[4 * k + 1], b[4 * k + 2], b[4 * k + 3]])
}

fn add_mesh(
    mesh: &gltf::Mesh,
    m: &[[f64; 4]; 4],
    buffers: &[Vec<u8>],
    out: &mut Soup,
    invalid: Invalid<'_>,
) -> Result<(), MeshError> {
    use gltf::accessor::{DataType, Dimensions};
    for prim in mesh.primitives() {
        // Points and lines have no surface; the beam cannot hit them.
        if prim.mode() != gltf::mesh::Mode::Triangles {
            continue;
        }
        let (mi, pi) = (mesh.index(), prim.index());
        let Some(pos) = prim.get(&gltf::Semantic::Positions) else {
            return Err(invalid(format!(
                "mesh {mi} primitive {pi}: no POSITION attribute"
            )));
        };
        if pos.data_type() != DataType::F32 || pos.dimensions() != Dimensions::Vec3 {
            return Err(invalid(format!(
                "mesh {mi} primitive {pi}: POSITION must be VEC3 of FLOAT, got {:?} of {:?}",
                pos.dimensions(),
                pos.data_type()
            )));
        }
        let room = MAX_MESH_VERTICES.saturating_sub(out.0.len());
        let positions = read_accessor(
            &pos,
            buffers,
            room,
            [0f32; 3],
            |b| [f32_at(b, 0), f32_at(b, 1), f32_at(b, 2)],
            invalid,
        )?;
        let base = out.0.len() as u64;
        let count = positions.len() as u64;
        out.0.extend(positions.into_iter().map(|p| {
            let p = p.map(f64::from);
            [0, 1, 2].map(|r| m[0][r] * p[0] + m[1][r] * p[1] + m[2][r] * p[2] + m[3][r])
        }));
        let room = MAX_MESH_TRIANGLES
            .saturating_sub(out.1.len())
            .saturating_mul(3);
        let indices: Vec<u64> = match prim.indices() {
            Some(a) => {
                if a.dimensions() != Dimensions::Scalar {
                    return Err(invalid(format!(
                        "mesh {mi} primitive {pi}: indices must be SCALAR unsigned integers, got {:?} of {:?}",
                        a.dimensions(),
                        a.data_type()
                    )));
                }
                match a.data_type() {
                    DataType::U8 => read_accessor(&a, buffers, room, 0, |b| b[0] as u64, invalid)?,
                    DataType::U16 => read_accessor(
                        &a,
                        buffers,
                        room,
                        0,
                        |b| u16::from_le_bytes([b[0], b[1]]) as u64,
                        invalid,
                    )?,
                    DataType::U32 => read_accessor(
                        &a,
                        buffers,
                        room,
                        0,
                        |b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as u64,
                        invalid,
                    )?,
                    other => {
                        return Err(invalid(format!(
                            "mesh {mi} primitive {pi}: indices must be SCALAR unsigned integers, got {:?} of {other:?}",
                            a.dimensions()
                        )));
                    }
                }
            }
            None => {
                if count as usize > room {
                    return Err(invalid(format!(
                        "mesh {mi} primitive {pi}: {count} vertices without indices exceed the triangle budget"
                    )));
                }
                (0..count).collect()
            }
        };
        for (i, t) in indices.chunks_exact(3).enumerate() {
            if t.iter().any(|&k| k >= count) {
                return Err(invalid(format!(
                    "mesh {mi} primitive {pi} triangle {i}: index out of range ({count} vertices)"
                )));
            }
            let tri = offset_triangle(base, [t[0], t[1], t[2]])
                .ok_or_else(|| invalid("more than 2^32 vertices".into()))?;
            out.1.push(tri);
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
