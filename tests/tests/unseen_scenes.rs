//! The held-out encounter set `encounters/unseen/` (issue 15, "Done when"): every
//! file loads with the loader `skybench scene check` runs
//! (`skybench::scene::load_file`), is a closed-loop mission scene with the
//! set's pass mark, says what it tests in a header comment, and has a seed of
//! its own. Flying the set is `skybench suite encounters/unseen` (its README); this
//! only keeps the files honest, so it flies nothing.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use skybench::scene::load_file;

/// The set's directory, from this package's manifest.
fn unseen_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../encounters/unseen")
}

/// Every `*.toml` of the set, sorted by path (the suite's order).
fn scene_files() -> Vec<PathBuf> {
    let dir = unseen_dir();
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|entry| entry.expect("directory entry").path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    files.sort();
    files
}

#[test]
fn every_unseen_scene_passes_scene_check_and_carries_the_pass_mark() {
    let files = scene_files();
    // The held-out set: 30–36 encounters (encounters/unseen/README.md).
    assert!(
        (30..=36).contains(&files.len()),
        "encounters/unseen holds {} scenes, expected 30–36",
        files.len()
    );
    let mut seeds = BTreeSet::new();
    let mut names = BTreeSet::new();
    for path in &files {
        let shown = path.display();
        let scene = load_file(path).unwrap_or_else(|e| panic!("{shown}: scene check fails: {e}"));
        let stem = path
            .file_stem()
            .and_then(|s| s.to_str())
            .unwrap_or_default();
        assert_eq!(scene.name, stem, "{shown}: name differs from the file name");
        assert!(names.insert(scene.name.clone()), "{shown}: duplicate name");
        assert!(
            seeds.insert(scene.seed),
            "{shown}: seed {} used twice",
            scene.seed
        );
        // Closed loop: a mission to fly, no scripted manoeuvre (the suite would skip it).
        assert!(scene.manoeuvre.is_none(), "{shown}: scripted manoeuvre");
        assert!(!scene.mission.waypoints.is_empty(), "{shown}: no mission");
        // The pass mark of the set: no collision, 2 s of safety time, every waypoint.
        assert!(scene.expect.no_collision, "{shown}: no_collision is off");
        assert_eq!(
            scene.expect.min_safety_time_s, 2.0,
            "{shown}: min_safety_time_s"
        );
        assert!(scene.expect.all_waypoints, "{shown}: all_waypoints is off");
        assert!(
            !scene.obstacles.is_empty() || scene.terrain.is_some(),
            "{shown}: nothing to avoid"
        );
        // The header comment says what the scene tests and its key numbers.
        let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{shown}: {e}"));
        assert!(
            text.starts_with("# Unseen set, "),
            "{shown}: no header comment"
        );
        assert!(
            text.contains("Detection"),
            "{shown}: header gives no detection range"
        );
        assert!(
            text.contains("V/omega"),
            "{shown}: header gives no turn radius"
        );
    }
}

#[test]
fn the_unseen_readme_lists_every_scene() {
    let readme_path = unseen_dir().join("README.md");
    let readme = std::fs::read_to_string(&readme_path)
        .unwrap_or_else(|e| panic!("{}: {e}", readme_path.display()));
    for path in scene_files() {
        let stem = path
            .file_stem()
            .and_then(|s| s.to_str())
            .unwrap_or_default();
        assert!(
            readme.contains(&format!("`{stem}`")),
            "encounters/unseen/README.md does not list `{stem}`"
        );
    }
}
