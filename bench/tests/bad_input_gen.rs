//! Bad-input cases that cannot live in the repository as files: a FIFO, a symlink to
//! `/dev/zero`, a sparse 6 GiB mesh, a terrain just over the point cap, a 70 000-waypoint
//! mission. [`generate`] makes them in a scratch directory; `bad_input.rs` loads them with
//! `scene::load_file` and `harness/tests/bad_input_cli.rs` (which includes this file by
//! path) runs `skybench scene check` on them under a memory limit.
#![allow(dead_code)]

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// What a generated case must produce.
#[derive(Debug, Clone)]
pub enum GenExpect {
    /// Refused at `line:col` with a message containing the fragment.
    At(usize, usize, &'static str),
    /// Refused without a location (the scene file itself is unreadable), message fragment.
    Unlocated(&'static str),
    /// Loads, its meshes total this many triangles.
    Loads(usize),
}

/// One generated case: a name, the scene path to load, what it must give.
#[derive(Debug, Clone)]
pub struct GenCase {
    /// Short name for failure messages.
    pub name: &'static str,
    /// The scene file (or the special file) to load.
    pub scene: PathBuf,
    /// The outcome.
    pub expect: GenExpect,
}

const HEAD: &str = "name = \"t\"\nduration_s = 60\n[vehicle]\nposition_m = [0, 0, -50]\n\
[[mission.waypoints]]\nposition_m = [500, 0, -50]\n";

const CUBE_OBJ: &str = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 0 1\nv 1 0 1\nv 1 1 1\nv 0 1 1\n\
f 1 3 2\nf 1 4 3\nf 5 6 7\nf 5 7 8\nf 1 2 6\nf 1 6 5\nf 2 3 7\nf 2 7 6\nf 3 4 8\nf 3 8 7\nf 4 1 5\nf 4 5 8\n";

/// A glTF triangle whose one buffer is the file `uri` (36 bytes: three VEC3 floats).
fn gltf_with_buffer(uri: &str) -> String {
    format!(
        r#"{{"asset":{{"version":"2.0"}},"scene":0,"scenes":[{{"nodes":[0]}}],"nodes":[{{"mesh":0}}],
"meshes":[{{"primitives":[{{"attributes":{{"POSITION":0}},"mode":4}}]}}],
"buffers":[{{"byteLength":36,"uri":"{uri}"}}],
"bufferViews":[{{"buffer":0,"byteOffset":0,"byteLength":36}}],
"accessors":[{{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3","min":[0,0,0],"max":[1,1,0]}}]}}"#
    )
}

/// A mesh scene: the `file = …` value starts at line 9, column 17.
fn mesh_scene(dir: &Path, name: &str, mesh: &str) -> PathBuf {
    let p = dir.join(name);
    let text = format!("{HEAD}[[obstacles]]\nname = \"a\"\nmesh = {{ file = \"{mesh}\" }}\n");
    std::fs::write(&p, text).expect("write scene");
    p
}

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).expect("write scene");
    p
}

fn fifo(path: &Path) {
    nix::unistd::mkfifo(path, nix::sys::stat::Mode::S_IRWXU).expect("mkfifo");
}

/// Makes every generated case under `dir` (which must be fresh) and lists them.
pub fn generate(dir: &Path) -> Vec<GenCase> {
    let meshes = dir.join("meshes");
    std::fs::create_dir_all(&meshes).expect("meshes dir");
    let mut out = Vec::new();
    let mut case = |name, scene, expect| {
        out.push(GenCase {
            name,
            scene,
            expect,
        })
    };

    // OBJ whose material library is a FIFO: the loader must not open it (main hung here).
    fifo(&meshes.join("fifo.mtl"));
    std::fs::write(
        meshes.join("mtllib_fifo.obj"),
        format!("mtllib fifo.mtl\n{CUBE_OBJ}"),
    )
    .expect("obj");
    case(
        "obj mtllib FIFO",
        mesh_scene(dir, "mtllib_fifo.toml", "meshes/mtllib_fifo.obj"),
        GenExpect::Loads(12),
    );

    // A sparse 6 GiB OBJ (no disk used): refused by its size before a byte is read.
    let huge = std::fs::File::create(meshes.join("huge.obj")).expect("huge.obj");
    huge.set_len(6 << 30).expect("set_len 6 GiB");
    drop(huge);
    case(
        "sparse 6 GiB OBJ",
        mesh_scene(dir, "huge_obj.toml", "meshes/huge.obj"),
        GenExpect::At(
            9,
            17,
            "has 6442450944 bytes, more than the 134217728 bytes (128 MiB) a mesh file may have",
        ),
    );

    // The mesh file itself a FIFO, and a character device.
    fifo(&meshes.join("fifo.obj"));
    case(
        "mesh file FIFO",
        mesh_scene(dir, "mesh_fifo.toml", "meshes/fifo.obj"),
        GenExpect::At(9, 17, "fifo.obj is a FIFO, not a regular file"),
    );
    case(
        "mesh file /dev/zero",
        mesh_scene(dir, "mesh_dev_zero.toml", "/dev/zero"),
        GenExpect::At(9, 17, "/dev/zero is a character device, not a regular file"),
    );

    // A glTF buffer that is a symlink to /dev/zero (main read 4 GB before failing).
    std::os::unix::fs::symlink("/dev/zero", meshes.join("zero.bin")).expect("symlink");
    std::fs::write(meshes.join("zero.gltf"), gltf_with_buffer("zero.bin")).expect("gltf");
    case(
        "glTF buffer -> /dev/zero",
        mesh_scene(dir, "gltf_zero_buffer.toml", "meshes/zero.gltf"),
        GenExpect::At(9, 17, "buffer 0 (uri \"zero.bin\"): "),
    );
    // A glTF buffer that is a FIFO.
    fifo(&meshes.join("fifo.bin"));
    std::fs::write(meshes.join("fifo_buf.gltf"), gltf_with_buffer("fifo.bin")).expect("gltf");
    case(
        "glTF buffer FIFO",
        mesh_scene(dir, "gltf_fifo_buffer.toml", "meshes/fifo_buf.gltf"),
        GenExpect::At(
            9,
            17,
            "fifo.bin is a FIFO, not a regular file (a glTF buffer must be a file)",
        ),
    );

    // The scene path itself: /dev/zero and a FIFO.
    case(
        "scene /dev/zero",
        PathBuf::from("/dev/zero"),
        GenExpect::Unlocated(
            "/dev/zero is a character device, not a regular file (a scene file must be a file)",
        ),
    );
    let scene_fifo = dir.join("fifo_scene.toml");
    fifo(&scene_fifo);
    case(
        "scene FIFO",
        scene_fifo,
        GenExpect::Unlocated("fifo_scene.toml is a FIFO, not a regular file"),
    );

    // Terrain and profile files that are devices or FIFOs.
    fifo(&meshes.join("fifo.csv"));
    case(
        "terrain file FIFO",
        write(
            dir,
            "terrain_fifo.toml",
            &format!("{HEAD}[terrain]\nsize_m = [100, 100]\nfile = \"meshes/fifo.csv\"\n"),
        ),
        GenExpect::At(9, 8, "fifo.csv is a FIFO, not a regular file"),
    );
    fifo(&meshes.join("fifo_profile.toml"));
    case(
        "profile FIFO",
        write(
            dir,
            "profile_fifo.toml",
            &format!("{HEAD}[sensor]\nline = {{ profile = \"meshes/fifo_profile.toml\" }}\n"),
        ),
        GenExpect::At(8, 20, "fifo_profile.toml is a FIFO, not a regular file"),
    );

    // CSV terrain just over the point cap (2 × 2 000 001 heights, 8 MB): refused while
    // parsing, before 1.7 GB of rows are built.
    let mut csv = String::with_capacity(8_000_010);
    for _ in 0..2 {
        csv.push_str(&"0 ".repeat(2_000_001));
        csv.push('\n');
    }
    std::fs::write(meshes.join("huge.csv"), csv).expect("csv");
    case(
        "CSV terrain over the point cap",
        write(
            dir,
            "terrain_huge_csv.toml",
            &format!("{HEAD}[terrain]\nsize_m = [100, 100]\nfile = \"meshes/huge.csv\"\n"),
        ),
        GenExpect::At(
            9,
            8,
            "line 2: more than the 4000000 heights a terrain may have",
        ),
    );

    // 70 000 waypoints: MAVLink's count is a u16; the 65 536th is blamed.
    let mut text =
        String::from("name = \"t\"\nduration_s = 60\n[vehicle]\nposition_m = [0, 0, -50]\n");
    for i in 0..70_000 {
        let _ = write!(
            text,
            "[[mission.waypoints]]\nposition_m = [{}, 0, -50]\n",
            i % 1000
        );
    }
    case(
        "70 000 waypoints",
        write(dir, "waypoints_70000.toml", &text),
        // Waypoint k's position_m is on line 6 + 2k.
        GenExpect::At(
            6 + 2 * 65_535,
            14,
            "mission.waypoints: 70000 waypoints, more than the 65535 a MAVLink mission can hold",
        ),
    );
    out
}
