//! Replays every seed of the fuzz corpora (`fuzz/corpus/<target>/`) through
//! the same entry points the libFuzzer targets call (`fuzz/src/lib.rs`,
//! included by path in `integration.rs`), so `cargo test` catches a regression on any seed
//! without nightly, libFuzzer or sanitizers.

use crate::fuzz_entry;

use std::path::Path;

/// Feeds every file of `fuzz/corpus/<target>/` to `entry`; returns how many.
fn replay(target: &str, entry: fn(&[u8])) -> usize {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../fuzz/corpus")
        .join(target);
    let mut files: Vec<_> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.is_file())
        .collect();
    files.sort();
    for f in &files {
        let data = std::fs::read(f).expect("read seed");
        // A panic here names the seed: the entry points assert their properties.
        eprintln!("replaying {}", f.display());
        entry(&data);
    }
    files.len()
}

#[test]
fn scene_seeds() {
    assert!(replay("scene", fuzz_entry::scene) >= 5);
}

#[test]
fn mesh_seeds() {
    assert!(replay("mesh", fuzz_entry::mesh) >= 5);
}

#[test]
fn mesh_with_files_seeds() {
    assert!(replay("mesh_with_files", fuzz_entry::mesh_with_files) >= 4);
}

#[test]
fn rs400_host_seeds() {
    assert!(replay("rs400_host", fuzz_entry::rs400_host) >= 3);
}

#[test]
fn rs400_profile_seeds() {
    assert!(replay("rs400_profile", fuzz_entry::rs400_profile) >= 3);
}

#[test]
fn rs400_decoder_seeds() {
    assert!(replay("rs400_decoder", fuzz_entry::rs400_decoder) >= 2);
}

#[test]
fn saa_frames_seeds() {
    assert!(replay("saa_frames", fuzz_entry::saa_frames) >= 2);
}

#[test]
fn mavlink_link_seeds() {
    assert!(replay("mavlink_link", fuzz_entry::mavlink_link) >= 5);
}
