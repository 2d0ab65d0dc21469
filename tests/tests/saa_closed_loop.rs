//! Closed loop, lockstep: `saa fly` (the reference flight software, a
//! separate process) against the bench on the paper's FIG. 14/15 scenes and
//! the power-line, forest and building scenes: no collision, every waypoint,
//! and a safety-zone time (hull clearance / ground speed) of at least 2 s at
//! all times. A second set flies the same scenes with the bench's internal
//! autopilot only (no flight software) and asserts that they are dangerous:
//! each must collide or break the 2 s margin, so the obstacle really blocks
//! the path.
//!
//! Finding `saa`: `CARGO_BIN_EXE_saa` exists only for the tests of the crate
//! that owns the binary, so this test looks for it next to its own executable
//! (`target/<profile>/saa`, one level above `deps/`). The test is skipped with
//! a message when it is missing: run `cargo build -p skybench-saa` first.

use std::path::{Path, PathBuf};

use parry3d::math::Vector;
use skybench::scene::{Hull, Scene, load_file};
use skybench::world::World;
use skybench_harness::runner::{ClockMode, EndReason, FswSpec, RunConfig, RunOutcome, run};

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .map(Path::to_path_buf)
        .unwrap_or_default()
}

/// `target/<profile>/saa`, next to this test's `deps/` directory.
fn saa_binary() -> Option<PathBuf> {
    let exe = std::env::current_exe().ok()?;
    let profile_dir = exe.parent()?.parent()?;
    let p = profile_dir.join("saa");
    p.is_file().then_some(p)
}

fn hull_radius(h: &Hull) -> f64 {
    match *h {
        Hull::Sphere { radius_m } => radius_m,
        Hull::Capsule {
            radius_m,
            half_length_m,
        } => radius_m + half_length_m,
        Hull::Box { half_extents_m } => half_extents_m.norm(),
    }
}

/// Smallest safety-zone time over the run: (distance from the reference
/// point to the nearest obstacle surface − the hull's bounding radius) /
/// ground speed. Conservative: the bounding sphere covers every attitude.
/// (`skybench_harness::score` will replace this once it lands.)
fn min_safety_time(scene: &Scene, world: &mut World, out: &RunOutcome) -> (f64, f64, f64) {
    let r = hull_radius(&scene.vehicle.hull);
    let mut worst = (f64::INFINITY, f64::INFINITY, 0.0);
    for (t_us, pose) in &out.poses {
        // Moving obstacles (crossing) are where their motion puts them now.
        world.set_time(*t_us as f64 / 1e6);
        let p = Vector::new(
            pose.position[0] as f32,
            pose.position[1] as f32,
            pose.position[2] as f32,
        );
        let d = world
            .obstacles()
            .map(|ob| f64::from(ob.shape.distance_to_point(&ob.pose, p, true)))
            .fold(f64::INFINITY, f64::min);
        let clearance = (d - r).max(0.0);
        let t = clearance / pose.ground_speed_mps.max(0.1);
        if t < worst.0 {
            worst = (t, clearance, *t_us as f64 / 1e6);
        }
    }
    worst
}

fn fly(
    scene_rel: &str,
    fsw: Option<(&Path, &str)>,
    log_name: &str,
) -> Option<(Scene, RunOutcome, (f64, f64, f64))> {
    let path = repo().join(scene_rel);
    let scene = load_file(&path).expect("scene loads");
    let mut world = World::build(&scene).expect("world builds");
    let out_dir = repo().join("target").join("saa-closed-loop");
    let _ = std::fs::create_dir_all(&out_dir);
    let cfg = RunConfig {
        clock: ClockMode::Lockstep,
        fsw: fsw.map(|(bin, strategy)| FswSpec {
            command: format!(
                "{} fly --rs400 {{rs400}} --baud {{baud}} --mavlink {{mavlink}} --strategy {strategy} --log {}",
                bin.display(),
                out_dir.join(format!("{log_name}.jsonl")).display()
            ),
            log: Some(out_dir.join(format!("{log_name}.stderr.txt"))),
        }),
        mavlink: fsw.map(|_| skybench_harness::runner::closed_loop::DEFAULT_MAVLINK.to_string()),
        scene_path: Some(path.clone()),
        ..RunConfig::default()
    };
    let out = run(&scene, &cfg).expect("run starts");
    let safety = min_safety_time(&scene, &mut world, &out);
    Some((scene, out, safety))
}

fn assert_passes(scene_rel: &str) {
    assert_passes_with(scene_rel, "pattern");
}

fn assert_passes_with(scene_rel: &str, strategy: &str) {
    let Some(bin) = saa_binary() else {
        eprintln!(
            "SKIPPED: saa binary not found next to the test executable; run `cargo build -p skybench-saa` first"
        );
        return;
    };
    let name = Path::new(scene_rel)
        .file_stem()
        .and_then(|s| s.to_str())
        .unwrap_or("scene")
        .to_string();
    let name = format!("{name}-{strategy}");
    let Some((scene, out, (t, clearance, at))) = fly(scene_rel, Some((&bin, strategy)), &name)
    else {
        return;
    };
    eprintln!(
        "{scene_rel} [{strategy}]: {:?} after {:.1} s, waypoints {:?}/{}, collision {:?}, min safety time {t:.2} s (clearance {clearance:.1} m at t = {at:.1} s), offboard {:.1} s",
        out.reason,
        out.sim_time_s,
        out.waypoints_reached,
        scene.mission.waypoints.len(),
        out.collision,
        out.offboard_time_s
    );
    assert!(
        out.collision.is_none(),
        "{scene_rel}: collision {:?}; FSW output tail {:?}",
        out.collision,
        out.fsw_output_tail
    );
    assert_eq!(
        out.reason,
        EndReason::MissionComplete,
        "{scene_rel}: tail {:?}",
        out.fsw_output_tail
    );
    assert!(
        t >= 2.0,
        "{scene_rel}: safety time {t:.2} s (clearance {clearance:.1} m at {at:.1} s) < 2 s"
    );
}

fn assert_blocks(scene_rel: &str) {
    let Some((_, out, (t, clearance, at))) = fly(scene_rel, None, "none") else {
        return;
    };
    eprintln!(
        "{scene_rel} without avoidance: {:?}, collision {:?}, min safety time {t:.2} s ({clearance:.1} m at {at:.1} s)",
        out.reason, out.collision
    );
    assert!(
        out.collision.is_some() || t < 2.0,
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
#[ignore = "needs vertical avoidance (climb over the ridge): not implemented yet, see docs/saa-fly.md"]
fn ridge_passes() {
    assert_passes("scenes/extra/ridge.toml");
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
        "scenes/extra/ridge.toml",
    ] {
        assert_blocks(s);
    }
}
