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

use std::path::{Path, PathBuf};

use skybench::frames::{body_to_world, direction};
use skybench::scene::{Scene, Vec3, Waypoint, load_file};
use skybench_harness::runner::record::run_facts;
use skybench_harness::runner::{ClockMode, FswSpec, RunConfig, RunOutcome, run};
use skybench_harness::score::{PoseSample, Score, Scorer, Verdict};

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

/// The outcome's poses as scorer samples with the true ground velocity: its
/// direction from the flown positions (central difference, so wind drift and
/// turns are in it, unlike the heading), its magnitude the recorded ground
/// speed. Where the positions do not move (rest, a single sample) the
/// velocity lies along heading and climb.
fn pose_samples(out: &RunOutcome) -> Vec<PoseSample> {
    let pos = |p: &[f64; 3]| Vec3::new(p[0], p[1], p[2]);
    let n = out.poses.len();
    out.poses
        .iter()
        .enumerate()
        .map(|(k, (t_us, r))| {
            let prev = out.poses.get(k.saturating_sub(1));
            let next = out.poses.get((k + 1).min(n.saturating_sub(1)));
            let flown = match (prev, next) {
                (Some((t0, a)), Some((t1, b))) if t1 > t0 => {
                    let d = pos(&b.position) - pos(&a.position);
                    (d.norm() > 1e-6).then(|| d / d.norm())
                }
                _ => None,
            };
            let (heading, climb) = (r.heading_deg.to_radians(), r.climb_deg.to_radians());
            let dir = flown.unwrap_or_else(|| direction(heading, climb));
            PoseSample {
                t_us: *t_us,
                position: pos(&r.position),
                attitude: body_to_world(heading, climb, r.bank_deg.to_radians()),
                ground_velocity: dir * r.ground_speed_mps,
            }
        })
        .collect()
}

/// A flown scene: its outcome, score and verdict.
struct Flown {
    scene: Scene,
    out: RunOutcome,
    score: Score,
    verdict: Verdict,
}

fn fly(scene_rel: &str, fsw: Option<(&Path, &str)>, log_name: &str) -> Flown {
    let path = repo().join(scene_rel);
    let scene = load_file(&path).expect("scene loads");
    fly_scene(scene, &path, fsw, log_name)
}

fn fly_scene(scene: Scene, path: &Path, fsw: Option<(&Path, &str)>, log_name: &str) -> Flown {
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
        scene_path: Some(path.to_path_buf()),
        ..RunConfig::default()
    };
    let out = run(&scene, &cfg).expect("run starts");
    let scorer = Scorer::new(&scene).expect("scorer builds the scene's world");
    let score = scorer
        .score(&pose_samples(&out), &run_facts(&out))
        .expect("run scores")
        .score;
    let verdict = Verdict::judge(&score, &scene.expect, scene.duration_s);
    Flown {
        scene,
        out,
        score,
        verdict,
    }
}

/// The results-table row of a run, then the verdict's criteria.
fn report(scene_rel: &str, strategy: &str, f: &Flown) {
    let s = &f.score;
    let outcome = match (&s.collision, s.time_to_complete_s) {
        (Some(c), _) => format!("collision with {} at {:.1} s", c.obstacle, c.t_s),
        (None, Some(_)) if s.waypoints_reached >= f.scene.mission.waypoints.len() => {
            "mission complete".to_string()
        }
        _ => format!(
            "{} ({}/{} waypoints)",
            s.end_reason,
            s.waypoints_reached,
            f.scene.mission.waypoints.len()
        ),
    };
    let clearance = s
        .min_clearance
        .as_ref()
        .map_or("—".to_string(), |c| format!("{:.1} m", c.clearance_m));
    let safety = s.min_safety_time.as_ref().map_or("—".to_string(), |t| {
        format!(
            "{:.2} s (at {:.1} s, {})",
            t.safety_time_s, t.t_s, t.obstacle
        )
    });
    let flight = s
        .time_to_complete_s
        .map_or("—".to_string(), |t| format!("{t:.1} s"));
    let name = scene_rel
        .trim_start_matches("scenes/")
        .trim_end_matches(".toml");
    eprintln!(
        "| `{name}` | {strategy} | {outcome} | {clearance} | {safety} | {flight} | (offboard {:.1} s)\n{}",
        f.out.offboard_time_s, f.verdict
    );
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
    let f = fly(scene_rel, Some((&bin, strategy)), &name);
    report(scene_rel, strategy, &f);
    assert!(
        f.verdict.passed,
        "{scene_rel} [{strategy}]: {}FSW output tail {:?}",
        f.verdict, f.out.fsw_output_tail
    );
}

fn assert_blocks(scene_rel: &str) {
    let f = fly(scene_rel, None, "none");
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
    let f = fly_scene(scene, &path, None, "none-ridge-level");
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
