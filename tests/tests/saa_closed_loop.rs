//! Closed loop, lockstep: `saa fly` (the reference flight software, a
//! separate process) against the bench on the paper's FIG. 14/15 scenes and
//! the power-line, forest, building, crossing and ridge scenes, judged by the
//! harness's scorer (`skybench_harness::score`) against each scene's
//! `[expect]` block: no collision, every waypoint, a safety-zone time (hull
//! clearance / ground speed) of at least 2 s at all times, within the
//! duration. A second set flies the obstacle scenes with the bench's internal
//! autopilot only (no flight software) and asserts that they are dangerous:
//! each must collide or break the 2 s margin, so the obstacle really blocks
//! the path. The ridge is not in that set: its mission climbs over the crest
//! with a margin (the operator planned the terrain), so it is safe without
//! avoidance; what it checks is that `saa fly` leaves that climb alone.
//!
//! Every run prints a row of the results table in `docs/saa-fly.md` (scene,
//! strategy, outcome, min clearance, min safety time, flight time) and the
//! verdict's criteria.
//!
//! Finding `saa`: `CARGO_BIN_EXE_saa` exists only for the tests of the crate
//! that owns the binary, so this test looks for it next to its own executable
//! (`target/<profile>/saa`, one level above `deps/`). The test is skipped with
//! a message when it is missing: run `cargo build -p skybench-saa` first.

use skybench::scene::{Vec3, Waypoint, load_file, load_str};

use crate::support::*;

/// Decision logs of this file's runs land in `target/<LOG_DIR>/`.
const LOG_DIR: &str = "saa-closed-loop";

fn assert_passes(scene_rel: &str) {
    assert_passes_with(scene_rel, "pattern");
}

fn assert_passes_with(scene_rel: &str, strategy: &str) {
    let Some(f) = fly_with_saa(LOG_DIR, scene_rel, strategy) else {
        return;
    };
    assert!(
        f.verdict.passed,
        "{scene_rel} [{strategy}]: {}FSW output tail {:?}",
        f.verdict, f.out.fsw_output_tail
    );
}

fn assert_blocks(scene_rel: &str) {
    let f = fly(LOG_DIR, scene_rel, None, "none");
    report(scene_rel, "none (autopilot only)", &f);
    let t = f
        .score
        .min_safety_time
        .as_ref()
        .map_or(f64::INFINITY, |t| t.safety_time_s);
    assert!(
        f.score.collision.is_some() || t < 2.0,
        "{scene_rel}: a flight without avoidance is safe (min safety time {t:.2} s): the obstacle does not block the path"
    );
}

#[test]
fn fig14_short_passes() {
    assert_passes("scenes/paper/fig14-short.toml");
}

#[test]
fn fig15_long_passes() {
    assert_passes("scenes/paper/fig15-long.toml");
}

#[test]
fn powerline_passes() {
    assert_passes("scenes/extra/powerline.toml");
}

#[test]
fn forest_passes() {
    assert_passes("scenes/extra/forest.toml");
}

#[test]
fn building_passes() {
    assert_passes("scenes/extra/building.toml");
}

#[test]
fn crossing_passes() {
    assert_passes("scenes/extra/crossing.toml");
}

#[test]
fn ridge_passes() {
    assert_passes("scenes/extra/ridge.toml");
}

// The issue-15 rules, each on the family scene that shows it (docs/saa-fly.md,
// "Beyond the paper's scenes"): before them, each of these failed.

/// The map picks the side and the bridges keep the plan off the unseen
/// stretch of a head-on oblique wall.
#[test]
fn oblique_wall_met_head_on_passes() {
    assert_passes("encounters/families/oblique/oblique-wall-01.toml");
}

/// The turn's sweep lines up into a surface and reverses toward its
/// receding end.
#[test]
fn oblique_wall_with_its_near_end_beside_the_track_passes() {
    assert_passes("encounters/families/oblique/oblique-wall-10.toml");
}

/// A* with the unseen stretches blocked goes round a long oblique wall.
#[test]
fn long_oblique_wall_passes_by_the_astar_fallback() {
    assert_passes("encounters/families/oblique/oblique-wall-06.toml");
}

/// Vertical avoidance: a ridge too long to go round is climbed over.
#[test]
fn ridge_across_the_track_is_climbed_over() {
    assert_passes("encounters/families/terrain/ridge-60-w400.toml");
}

/// A lone object first seen close may be a crosser: the plan keeps its zone
/// from where it could have moved to.
#[test]
fn crossing_mover_from_the_left_passes() {
    assert_passes("encounters/families/movers/mover-left-3mps-60.toml");
}

#[test]
fn fig14_short_passes_with_astar() {
    assert_passes_with("scenes/paper/fig14-short.toml", "astar");
}

#[test]
fn building_passes_with_astar() {
    assert_passes_with("scenes/extra/building.toml", "astar");
}

#[test]
fn scenes_block_the_path_without_avoidance() {
    for s in [
        "scenes/paper/fig14-short.toml",
        "scenes/paper/fig15-long.toml",
        "scenes/extra/powerline.toml",
        "scenes/extra/forest.toml",
        "scenes/extra/building.toml",
        "scenes/extra/crossing.toml",
    ] {
        assert_blocks(s);
    }
}

/// The ridge is a real obstacle across the path: the same terrain flown level
/// at the start altitude (50 m, below the 80 m crest) straight to a waypoint
/// beyond it hits the north flank. Only the planned climb makes it safe.
#[test]
fn ridge_blocks_a_level_mission() {
    let path = repo().join("scenes/extra/ridge.toml");
    let mut scene = load_file(&path).expect("scene loads");
    scene.mission.waypoints = vec![Waypoint {
        position: Vec3::new(750.0, 0.0, -50.0),
        acceptance_radius_m: 20.0,
    }];
    let f = fly_scene(LOG_DIR, scene, &path, None, "none-ridge-level");
    report("scenes/extra/ridge.toml", "none, level at 50 m", &f);
    let hit = f
        .score
        .collision
        .as_ref()
        .map(|c| (c.obstacle.as_str(), c.vehicle_position[0]));
    assert!(
        matches!(hit, Some(("ridge", north)) if (300.0..400.0).contains(&north)),
        "a level flight at 50 m must hit the ridge's north flank: {hit:?}"
    );
}

/// Same scene, same seed, lockstep ⇒ the same flight, to the bit, with `saa fly` (a
/// separate process reading a pty and a UDP socket): the bench waits until a tick's
/// frames are readable on the pty before the state leaves, and sends a tick's messages
/// in one datagram, so the FSW never sees half a tick. The fault scene adds seeded
/// dropouts, spurious returns, GNSS noise and state loss.
#[test]
fn saa_lockstep_runs_repeat_exactly() {
    let Some(bin) = saa_binary() else {
        eprintln!("SKIPPED: saa binary not found; run `cargo build -p skybench-saa` first");
        return;
    };
    for scene_rel in [
        "scenes/paper/fig14-short.toml",
        "scenes/faults/fig15-default-mix.toml",
    ] {
        let runs: Vec<Flown> = (0..3)
            .map(|i| {
                fly(
                    LOG_DIR,
                    scene_rel,
                    Some((&bin, "pattern")),
                    &format!("repeat-{i}"),
                )
            })
            .collect();
        let first = &runs[0];
        assert!(first.verdict.passed, "{scene_rel}: {}", first.verdict);
        for (i, other) in runs.iter().enumerate().skip(1) {
            assert_eq!(
                first.out.poses.len(),
                other.out.poses.len(),
                "{scene_rel} run {i}"
            );
            let diverged = first
                .out
                .poses
                .iter()
                .zip(&other.out.poses)
                .position(|(a, b)| a != b);
            assert_eq!(
                diverged, None,
                "{scene_rel}: run {i} diverges at tick {diverged:?}"
            );
            assert_eq!(first.out.shots, other.out.shots, "{scene_rel} run {i}");
            assert_eq!(first.out.faults, other.out.faults, "{scene_rel} run {i}");
        }
    }
}

/// `saa fly` answers no state before its mission is in. A wall 150 m ahead is seen
/// from the first shot, and the mission has 40 waypoints (40 round trips to download):
/// had `saa` answered the first states without its mission it would have flown them
/// blind, its first turn waiting for whichever state first saw the whole mission —
/// a race of wall-clock round trips that made one lockstep run in four of a campaign's
/// wire scene turn a tick late. Held answers cost no sim time in lockstep, so the turn
/// starts at the first detection's state, and three runs are one flight.
#[test]
fn saa_answers_no_state_before_its_mission_is_in() {
    let Some(bin) = saa_binary() else {
        eprintln!("SKIPPED: saa binary not found; run `cargo build -p skybench-saa` first");
        return;
    };
    let waypoints: String = (1..=40)
        .map(|k| {
            format!(
                "[[mission.waypoints]]\nposition_m = [{}, 0, -40]\n",
                300 + 10 * k
            )
        })
        .collect();
    let text = format!(
        r#"
name = "wall-ahead-long-mission"
seed = 41
duration_s = 6
[vehicle]
position_m = [0, 0, -40]
heading_deg = 0
[sensor]
rate_hz = 200
[sensor.line]
baud = 115200
[[obstacles]]
name = "wall"
reflectivity = 0.5
box = {{ size_m = [2, 60, 60] }}
position_m = [150, 0, -30]
{waypoints}
[expect]
no_collision = true
all_waypoints = false
"#
    );
    let path = repo().join("scenes/extra/wall-ahead-long-mission.toml");
    let scene = load_str(
        &text,
        "wall-ahead-long-mission.toml",
        &repo().join("scenes/extra"),
    )
    .expect("scene loads");
    let runs: Vec<Flown> = (0..3)
        .map(|i| {
            fly_scene(
                LOG_DIR,
                scene.clone(),
                &path,
                Some((&bin, "pattern")),
                &format!("mission-first-{i}"),
            )
        })
        .collect();
    let first_bank = |f: &Flown| {
        f.out
            .poses
            .iter()
            .find(|(_, p)| p.bank_deg.abs() > 0.01)
            .map(|(t_us, _)| *t_us as f64 * 1e-6)
    };
    let t0 = first_bank(&runs[0]);
    // The first frames (t = 5 ms on) are read with the state of 20 ms; the turn it
    // answers with takes effect at the next control update, 40 ms, and banks by 60 ms.
    assert!(
        t0.is_some_and(|t| t <= 0.061),
        "first bank at {t0:?} s: saa flew its first states without its mission"
    );
    for (i, other) in runs.iter().enumerate().skip(1) {
        assert_eq!(first_bank(other), t0, "run {i}: first bank");
        assert!(
            runs[0].out.poses == other.out.poses,
            "run {i}: poses differ"
        );
        assert_eq!(runs[0].out.shots, other.out.shots, "run {i}: shots");
    }
}
