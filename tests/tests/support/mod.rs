//! Shared by the end-to-end tests: the test flight software's command line and
//! scene text loading for the runner tests; for the closed-loop `saa fly` tests,
//! find the binary, fly a scene in lockstep, judge it with the harness's scorer,
//! print a results-table row. Each `saa` test file passes its own log directory
//! under `target/` (its `LOG_DIR`).
#![allow(dead_code)]

use skybench::frames::{body_to_world, direction};
use skybench::scene::{Scene, Vec3, load_file, load_str};
use skybench_harness::runner::record::run_facts;
use skybench_harness::runner::{ClockChoice, FswSpec, RunConfig, RunOutcome, run};
use skybench_harness::score::{PoseSample, Score, Scorer, Verdict};
use std::path::{Path, PathBuf};

/// `test_fsw` with `args` after its line and link placeholders.
pub fn test_fsw(args: &str) -> FswSpec {
    FswSpec {
        command: format!(
            "{} --rs400 {{rs400}} --baud {{baud}} --mavlink {{mavlink}} {args}",
            env!("CARGO_BIN_EXE_test_fsw")
        ),
        log: None,
    }
}

/// A scene from its TOML text (relative paths against the working directory).
pub fn scene_text(text: &str) -> Scene {
    load_str(text, "e2e", Path::new(".")).expect("scene")
}

pub fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .map(Path::to_path_buf)
        .unwrap_or_default()
}

/// `target/<profile>/saa`, next to this test's `deps/` directory; `None` when it
/// is not built. Cargo builds another package's binary only for that package's
/// tests, so a `cargo test -p skybench-e2e` after an edit of `saa/` would fly the
/// old `saa`: a binary older than a file of `saa/src/` or `saa/Cargo.toml` fails
/// the test, naming the file and the build command.
pub fn saa_binary() -> Option<PathBuf> {
    let exe = std::env::current_exe().ok()?;
    let profile_dir = exe.parent()?.parent()?;
    let p = profile_dir.join("saa");
    if !p.is_file() {
        return None;
    }
    let sources = [repo().join("saa/src"), repo().join("saa/Cargo.toml")];
    if let Some(newer) = newer_source(&p, &sources) {
        let release = profile_dir.file_name().is_some_and(|d| d == "release");
        panic!(
            "{} is older than {}: it would test old code; run `cargo build -p skybench-saa{}` first",
            p.display(),
            newer.display(),
            if release { " --release" } else { "" }
        );
    }
    Some(p)
}

/// A file under `sources` (files or directories, walked) modified after `binary`
/// was, if any.
fn newer_source(binary: &Path, sources: &[PathBuf]) -> Option<PathBuf> {
    let built = std::fs::metadata(binary).and_then(|m| m.modified()).ok()?;
    let mut pending: Vec<PathBuf> = sources.to_vec();
    while let Some(path) = pending.pop() {
        let Ok(meta) = std::fs::metadata(&path) else {
            continue;
        };
        if meta.is_dir() {
            if let Ok(entries) = std::fs::read_dir(&path) {
                pending.extend(entries.filter_map(|e| e.ok().map(|e| e.path())));
            }
        } else if meta.modified().is_ok_and(|m| m > built) {
            return Some(path);
        }
    }
    None
}

/// The outcome's poses as scorer samples with the true ground velocity: its
/// direction from the flown positions (central difference, so wind drift and
/// turns are in it, unlike the heading), its magnitude the recorded ground
/// speed. Where the positions do not move (rest, a single sample) the
/// velocity lies along heading and climb.
pub fn pose_samples(out: &RunOutcome) -> Vec<PoseSample> {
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
pub struct Flown {
    pub scene: Scene,
    pub out: RunOutcome,
    pub score: Score,
    pub verdict: Verdict,
}

/// Flies `scene_rel` (relative to the repository), logging to `target/<log_dir>/`.
pub fn fly(log_dir: &str, scene_rel: &str, fsw: Option<(&Path, &str)>, log_name: &str) -> Flown {
    let path = repo().join(scene_rel);
    let scene = load_file(&path).expect("scene loads");
    fly_scene(log_dir, scene, &path, fsw, log_name)
}

/// Flies a loaded `scene` (read from `path`), logging to `target/<log_dir>/`.
pub fn fly_scene(
    log_dir: &str,
    scene: Scene,
    path: &Path,
    fsw: Option<(&Path, &str)>,
    log_name: &str,
) -> Flown {
    let out_dir = repo().join("target").join(log_dir);
    let _ = std::fs::create_dir_all(&out_dir);
    let cfg = RunConfig {
        clock: ClockChoice::Lockstep,
        fsw: fsw.map(|(bin, strategy)| FswSpec {
            command: format!(
                "{} fly --rs400 {{rs400}} --baud {{baud}} --mavlink {{mavlink}} --strategy {strategy} --log {}",
                bin.display(),
                out_dir.join(format!("{log_name}.jsonl")).display()
            ),
            log: Some(out_dir.join(format!("{log_name}.stderr.txt"))),
        }),
        mavlink: fsw.map(|_| skybench_harness::runner::DEFAULT_MAVLINK.to_string()),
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
pub fn report(scene_rel: &str, strategy: &str, f: &Flown) {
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

/// Flies `scene_rel` with `saa fly --strategy strategy` (log `<stem>-<strategy>`) and
/// prints its results row; `None`, with a SKIPPED line, when the saa binary is missing.
pub fn fly_with_saa(log_dir: &str, scene_rel: &str, strategy: &str) -> Option<Flown> {
    let Some(bin) = saa_binary() else {
        eprintln!(
            "SKIPPED: saa binary not found next to the test executable; run `cargo build -p skybench-saa` first"
        );
        return None;
    };
    let name = Path::new(scene_rel)
        .file_stem()
        .and_then(|s| s.to_str())
        .unwrap_or("scene")
        .to_string();
    let f = fly(
        log_dir,
        scene_rel,
        Some((&bin, strategy)),
        &format!("{name}-{strategy}"),
    );
    report(scene_rel, strategy, &f);
    Some(f)
}
