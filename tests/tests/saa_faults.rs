//! Closed loop, lockstep, under faults: `saa fly` (a separate process)
//! against the bench on the paper's FIG. 14 under the documented default
//! fault mix (`scenes/faults/fig14-default-mix.toml`: dropouts, spurious near
//! returns, GNSS noise, MAVLink state loss; `docs/faults.md`) and FIG. 15 with
//! heavy dropouts (`scenes/faults/fig15-dropouts.toml`) and under the default
//! mix (`scenes/faults/fig15-default-mix.toml`), judged by the
//! harness's scorer (`skybench_harness::score::Scorer` + `Verdict::judge`)
//! against each scene's `[expect]`. Each test also checks that the faults
//! really were injected, so a pass is not a pass on a clean run.
//!
//! The helpers are those of `saa_closed_loop.rs` (finding `saa` next to the
//! test executable; skipped with a message when it is missing: run
//! `cargo build -p skybench-saa` first). Decision logs land in
//! `target/saa-faults/<scene>-<strategy>.jsonl`.

use crate::support::*;

/// Decision logs of this file's runs land in `target/<LOG_DIR>/`.
const LOG_DIR: &str = "saa-faults";

/// Flies `scene_rel` with `saa fly` and asserts the verdict passes and the
/// faults named in `families` were active and injected.
fn assert_passes_under_faults(scene_rel: &str, families: &[&str]) {
    let Some(f) = fly_with_saa(LOG_DIR, scene_rel, "pattern") else {
        return;
    };
    eprintln!(
        "faults: {:?}, {} injected",
        f.out.active_faults,
        f.out.faults.len()
    );
    for fam in families {
        assert!(
            f.out.active_faults.iter().any(|a| a.contains(fam)),
            "{scene_rel}: fault family {fam} not active: {:?}",
            f.out.active_faults
        );
    }
    assert!(
        !f.out.faults.is_empty(),
        "{scene_rel}: no fault was injected"
    );
    assert!(
        f.verdict.passed,
        "{scene_rel}: {}FSW output tail {:?}",
        f.verdict, f.out.fsw_output_tail
    );
}

#[test]
fn fig14_passes_under_the_default_mix() {
    assert_passes_under_faults(
        "scenes/faults/fig14-default-mix.toml",
        &["default-mix", "sensor", "mavlink", "gnss"],
    );
    // Seed 14 puts spurious echoes at 15.9, 19.0 and 38.3 m (they turned the
    // aircraft before the confirmation rule): the decision log must show them
    // as clutter and no turn may start on a near return.
    let log = repo().join("target/saa-faults/fig14-default-mix-pattern.jsonl");
    let Ok(text) = std::fs::read_to_string(&log) else {
        return; // skipped above (no saa binary)
    };
    let events: Vec<serde_json::Value> = text
        .lines()
        .filter_map(|l| serde_json::from_str(l).ok())
        .collect();
    let clutter = events.iter().filter(|e| e["event"] == "clutter").count();
    assert!(clutter >= 1, "no clutter in {}", log.display());
    for e in events.iter().filter(|e| e["event"] == "turn") {
        let d = e["distance_m"].as_f64().unwrap_or(0.0);
        assert!(d >= 40.0, "a turn on a near return: {e}");
    }
}

#[test]
fn fig15_passes_under_heavy_dropouts() {
    assert_passes_under_faults("scenes/faults/fig15-dropouts.toml", &["sensor"]);
}

#[test]
fn fig15_passes_under_the_default_mix() {
    assert_passes_under_faults(
        "scenes/faults/fig15-default-mix.toml",
        &["default-mix", "sensor", "mavlink", "gnss"],
    );
}
