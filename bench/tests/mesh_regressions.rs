//! Regressions found by fuzzing the mesh loader (`fuzz/` target `mesh`).

use std::path::Path;

use skybench::mesh::{MeshError, MeshSource, load};
use skybench::scene::Vec3;

fn load_file(name: &str) -> Result<skybench::mesh::MeshData, MeshError> {
    load(&MeshSource {
        path: Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("tests/bad_input/meshes")
            .join(name),
        scale: Vec3::new(1.0, 1.0, 1.0),
        z_up: true,
    })
}

/// A 759-byte GLB whose header claims 4.1 GB made gltf allocate that much
/// before reading (out of memory under the fuzzer's limit; an abort where
/// memory is short). It is now refused from the header, naming both sizes.
#[test]
fn glb_header_length_beyond_the_file_is_refused_without_allocating_it() {
    let e = load_file("fuzz_glb_4gib_length.glb").expect_err("must be refused");
    let shown = e.to_string();
    assert!(
        shown.contains("GLB header declares 4100612719 bytes, the file has 759"),
        "{shown}"
    );
}

/// A GLB length below the 12-byte header underflowed inside gltf (a panic
/// with overflow checks on).
#[test]
fn glb_header_length_below_the_header_is_refused() {
    let e = load_file("glb_length_under_header.glb").expect_err("must be refused");
    assert!(
        e.to_string()
            .contains("GLB header declares 4 bytes, the file has 16"),
        "{e}"
    );
}

/// A glTF whose primitive's POSITION names an accessor that does not exist
/// made gltf-json's validator panic (index out of bounds); it is now refused.
#[test]
fn gltf_dangling_position_accessor_is_refused_not_a_panic() {
    let e = load_file("fuzz_gltf_dangling_accessor.gltf").expect_err("must be refused");
    assert!(
        e.to_string()
            .contains("uses accessor 0, but there are only 0"),
        "{e}"
    );
}

/// A POSITION accessor that is not VEC3 of FLOAT tripped an assertion in
/// gltf's accessor reader (element size 12 ≠ 16); it is now refused.
#[test]
fn gltf_position_of_the_wrong_type_is_refused_not_a_panic() {
    let e = load_file("fuzz_gltf_position_not_vec3.gltf").expect_err("must be refused");
    assert!(
        e.to_string().contains("POSITION must be VEC3 of FLOAT"),
        "{e}"
    );
}
