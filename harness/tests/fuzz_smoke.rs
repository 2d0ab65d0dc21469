//! A deterministic mutation smoke over the fuzz seed corpora: every seed of
//! `fuzz/corpus/<target>/` is mutated a fixed number of times with a seeded
//! ChaCha8 stream (bit flips, interesting bytes, insertions, deletions,
//! duplicated ranges, splices with another seed, truncation) and fed to the
//! same entry points the libFuzzer targets call (`fuzz/src/lib.rs`), which
//! assert their properties.
//!
//! This is what CI can afford in place of libFuzzer (no nightly flags, no
//! sanitizer build of rapier and parry; a few seconds): not coverage-guided,
//! so it finds regressions near the seeds rather than new paths. A failure
//! names the target, seed and mutant and leaves the input in
//! `target/fuzz-smoke-failures/` for `cargo fuzz run <target> FILE`.

use crate::fuzz_entry;

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::{Path, PathBuf};

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Bytes that often matter to parsers.
const INTERESTING: &[u8] = b"\x00\xff\x7f\x80\n\r\t \"'=[]{},.:-+0123456789eEnN#\\";

fn seeds(target: &str) -> Vec<(PathBuf, Vec<u8>)> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../fuzz/corpus")
        .join(target);
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.is_file())
        .collect();
    files.sort();
    files
        .into_iter()
        .map(|f| {
            let data = std::fs::read(&f).expect("read seed");
            (f, data)
        })
        .collect()
}

/// One to four stacked mutations of `input` (`other` for splices).
fn mutate(rng: &mut ChaCha8Rng, input: &[u8], other: &[u8]) -> Vec<u8> {
    let mut out = input.to_vec();
    for _ in 0..rng.random_range(1..=4) {
        let len = out.len();
        let at = if len == 0 {
            0
        } else {
            rng.random_range(0..len)
        };
        match rng.random_range(0..8) {
            0 if len > 0 => out[at] ^= 1 << rng.random_range(0..8),
            1 if len > 0 => out[at] = INTERESTING[rng.random_range(0..INTERESTING.len())],
            2 => out.insert(at, INTERESTING[rng.random_range(0..INTERESTING.len())]),
            3 if len > 0 => {
                let end = (at + rng.random_range(1..=16)).min(len);
                out.drain(at..end);
            }
            4 if len > 0 => {
                let end = (at + rng.random_range(1..=32)).min(len);
                let copy = out[at..end].to_vec();
                let to = rng.random_range(0..=out.len());
                out.splice(to..to, copy);
            }
            5 if !other.is_empty() => {
                let from = rng.random_range(0..other.len());
                let end = (from + rng.random_range(1..=64)).min(other.len());
                out.splice(at..at, other[from..end].iter().copied());
            }
            6 if len > 0 => out.truncate(at),
            _ if len > 0 => out[at] = rng.random(),
            _ => out.push(rng.random()),
        }
    }
    out
}

/// Feeds `per_seed` mutants of every seed to `entry`; returns how many inputs ran.
fn smoke(target: &str, entry: fn(&[u8]), per_seed: usize) -> usize {
    let seeds = seeds(target);
    assert!(!seeds.is_empty(), "no seeds for {target}");
    let mut rng = ChaCha8Rng::seed_from_u64(0x5eed_f022);
    let mut ran = 0;
    for (i, (path, data)) in seeds.iter().enumerate() {
        let other = &seeds[(i + 1) % seeds.len()].1;
        for m in 0..per_seed {
            let input = mutate(&mut rng, data, other);
            if catch_unwind(AssertUnwindSafe(|| entry(&input))).is_err() {
                let dir =
                    Path::new(env!("CARGO_MANIFEST_DIR")).join("../target/fuzz-smoke-failures");
                let _ = std::fs::create_dir_all(&dir);
                let file = dir.join(format!("{target}-{i}-{m}"));
                let _ = std::fs::write(&file, &input);
                panic!(
                    "{target}: mutant {m} of seed {} failed; input saved as {}",
                    path.display(),
                    file.display()
                );
            }
            ran += 1;
        }
    }
    ran
}

#[test]
fn scene_mutants() {
    assert!(smoke("scene", fuzz_entry::scene, 800) >= 8000);
}

#[test]
fn mesh_mutants() {
    assert!(smoke("mesh", fuzz_entry::mesh, 800) >= 8000);
}

#[test]
fn mesh_with_files_mutants() {
    assert!(smoke("mesh_with_files", fuzz_entry::mesh_with_files, 800) >= 3200);
}

#[test]
fn rs400_host_mutants() {
    assert!(smoke("rs400_host", fuzz_entry::rs400_host, 2000) >= 6000);
}

#[test]
fn rs400_profile_mutants() {
    assert!(smoke("rs400_profile", fuzz_entry::rs400_profile, 1000) >= 3000);
}

#[test]
fn rs400_decoder_mutants() {
    assert!(smoke("rs400_decoder", fuzz_entry::rs400_decoder, 3000) >= 6000);
}

#[test]
fn saa_frames_mutants() {
    assert!(smoke("saa_frames", fuzz_entry::saa_frames, 2000) >= 6000);
}

#[test]
fn mavlink_link_mutants() {
    assert!(smoke("mavlink_link", fuzz_entry::mavlink_link, 1000) >= 6000);
}

/// The smoke fails, naming the mutant, when an entry point panics on one.
#[test]
#[should_panic(expected = "rs400_decoder: mutant")]
fn a_panicking_entry_point_fails_the_smoke() {
    smoke("rs400_decoder", |d| assert!(!d.contains(&0xff)), 500);
}
