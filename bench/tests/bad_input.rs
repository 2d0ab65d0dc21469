//! The bad-input corpus: every malformed scene and mesh under `tests/bad_input/`
//! is refused with exactly the location and message listed in
//! `tests/bad_input/expected.txt`; the `ok_*` cases (non-manifold meshes) load.
//!
//! Manifest lines are `file | line:col | message fragment` or
//! `file | ok | N triangles`. To see what every case produces now (when adding a
//! case), run `BAD_INPUT_PRINT=1 cargo test -p skybench --test integration bad_input:: -- --nocapture`.

use std::path::{Path, PathBuf};

use skybench::scene::{ObstacleShape, load_file};

fn corpus_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/bad_input")
}

/// What a case must produce.
#[derive(Debug)]
enum Expect {
    /// Refused at `line:col` with a message containing the fragment.
    Error {
        line: usize,
        col: usize,
        fragment: String,
    },
    /// Loads; its mesh obstacles have this many triangles in total.
    Loads { triangles: usize },
}

/// Parses the manifest; a malformed line fails the test with its number.
fn manifest() -> Vec<(String, Expect)> {
    let path = corpus_dir().join("expected.txt");
    let text = std::fs::read_to_string(&path).expect("read expected.txt");
    let mut out = Vec::new();
    for (n, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let parts: Vec<&str> = line.splitn(3, " | ").collect();
        let [file, loc, what] = parts[..] else {
            panic!("expected.txt:{}: need `file | line:col | fragment`", n + 1);
        };
        let expect = if loc == "ok" {
            let triangles = what
                .strip_suffix(" triangles")
                .and_then(|t| t.parse().ok())
                .unwrap_or_else(|| panic!("expected.txt:{}: `ok` needs `N triangles`", n + 1));
            Expect::Loads { triangles }
        } else {
            let (l, c) = loc
                .split_once(':')
                .and_then(|(l, c)| Some((l.parse().ok()?, c.parse().ok()?)))
                .unwrap_or_else(|| panic!("expected.txt:{}: bad location `{loc}`", n + 1));
            Expect::Error {
                line: l,
                col: c,
                fragment: what.to_string(),
            }
        };
        out.push((file.to_string(), expect));
    }
    out
}

/// Triangles of all mesh obstacles of a loaded scene.
fn mesh_triangles(scene: &skybench::scene::Scene) -> usize {
    scene
        .obstacles
        .iter()
        .filter_map(|o| match &o.shape {
            ObstacleShape::Mesh(src) => Some(
                skybench::mesh::load(src)
                    .expect("mesh reloads")
                    .triangles
                    .len(),
            ),
            _ => None,
        })
        .sum()
}

#[test]
fn every_case_gives_its_exact_error_and_location() {
    let dir = corpus_dir();
    let print = std::env::var_os("BAD_INPUT_PRINT").is_some();
    let mut failures = Vec::new();
    for (file, expect) in manifest() {
        let path = dir.join(&file);
        let result = load_file(&path);
        if print {
            match &result {
                Ok(s) => println!("{file} | ok | {} triangles", mesh_triangles(s)),
                Err(e) => match e.location() {
                    Some((l, c)) => println!("{file} | {l}:{c} | {}", e.message()),
                    None => println!("{file} | - | {e}"),
                },
            }
        }
        match (expect, result) {
            (Expect::Loads { triangles }, Ok(s)) => {
                let got = mesh_triangles(&s);
                if got != triangles {
                    failures.push(format!("{file}: {got} triangles, expected {triangles}"));
                }
            }
            (Expect::Loads { .. }, Err(e)) => {
                failures.push(format!("{file}: should load, got: {e}"))
            }
            (Expect::Error { .. }, Ok(_)) => {
                failures.push(format!("{file}: loaded but must be refused"))
            }
            (
                Expect::Error {
                    line,
                    col,
                    fragment,
                },
                Err(e),
            ) => {
                let shown = e.to_string();
                let prefix = format!("{}:{line}:{col}: ", path.display());
                if e.location() != Some((line, col)) || !shown.starts_with(&prefix) {
                    failures.push(format!("{file}: expected at {line}:{col}, got:\n{shown}"));
                } else if !e.message().contains(&fragment) {
                    failures.push(format!("{file}: message lacks `{fragment}`:\n{shown}"));
                }
            }
        }
    }
    assert!(
        failures.is_empty(),
        "{} case(s) wrong:\n{}",
        failures.len(),
        failures.join("\n")
    );
}

#[test]
fn every_scene_file_is_in_the_manifest_and_there_are_at_least_30() {
    let listed: Vec<String> = manifest().into_iter().map(|(f, _)| f).collect();
    let mut on_disk: Vec<String> = std::fs::read_dir(corpus_dir())
        .expect("read bad_input/")
        .filter_map(|e| e.ok()?.file_name().into_string().ok())
        .filter(|n| n.ends_with(".toml"))
        .collect();
    on_disk.sort();
    let missing: Vec<_> = on_disk.iter().filter(|f| !listed.contains(f)).collect();
    let stale: Vec<_> = listed.iter().filter(|f| !on_disk.contains(f)).collect();
    assert!(
        missing.is_empty(),
        "scene files without an expected.txt line: {missing:?}"
    );
    assert!(
        stale.is_empty(),
        "expected.txt names files that do not exist: {stale:?}"
    );
    let refused = manifest()
        .iter()
        .filter(|(_, e)| matches!(e, Expect::Error { .. }))
        .count();
    assert!(refused >= 30, "only {refused} malformed cases");
}

/// The cases that cannot be files in the repository (FIFOs, `/dev/zero`, a sparse 6 GiB
/// mesh, a terrain over the point cap, 70 000 waypoints), made in a scratch directory: each
/// is refused with its location and message, or loads, and none hangs, aborts or reads
/// more than its cap (a hang here is the failure: on main the FIFO cases never return).
#[test]
fn generated_cases_are_refused_at_their_place_without_hanging_or_reading_everything() {
    use crate::bad_input_gen::{GenExpect, generate};
    let dir = std::env::temp_dir().join(format!("skybench-badgen-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("scratch dir");
    let mut failures = Vec::new();
    for case in generate(&dir) {
        let result = load_file(&case.scene);
        let name = case.name;
        match (&case.expect, result) {
            (GenExpect::Loads(n), Ok(s)) => {
                let got = mesh_triangles(&s);
                if got != *n {
                    failures.push(format!("{name}: {got} triangles, expected {n}"));
                }
            }
            (GenExpect::Loads(_), Err(e)) => failures.push(format!("{name}: should load: {e}")),
            (_, Ok(_)) => failures.push(format!("{name}: loaded but must be refused")),
            (GenExpect::At(line, col, fragment), Err(e)) => {
                let prefix = format!("{}:{line}:{col}: ", case.scene.display());
                let shown = e.to_string();
                if e.location() != Some((*line, *col)) || !shown.starts_with(&prefix) {
                    failures.push(format!(
                        "{name}: expected at {line}:{col}, got:\n{}",
                        cut(&shown)
                    ));
                } else if !e.message().contains(fragment) {
                    failures.push(format!(
                        "{name}: message lacks `{fragment}`:\n{}",
                        cut(&shown)
                    ));
                }
            }
            (GenExpect::Unlocated(fragment), Err(e)) => {
                if !e.to_string().contains(fragment) {
                    failures.push(format!("{name}: message lacks `{fragment}`:\n{e}"));
                }
            }
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
    assert!(
        failures.is_empty(),
        "{} case(s) wrong:\n{}",
        failures.len(),
        failures.join("\n")
    );
}

/// The first 600 characters of a message (a quoted 8 MB CSV line would flood the log).
fn cut(s: &str) -> String {
    s.chars().take(600).collect()
}
