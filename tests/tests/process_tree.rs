//! The flight software's process tree and the bench's own shutdown (issue 13):
//! a `setsid` grandchild that keeps the FSW's stdout open neither hangs the run
//! nor outlives it; Ctrl-C ends a run with exit 130 and evidence with a verdict;
//! SIGKILL of `skybench run` still ends the FSW and its group; the FSW inherits
//! none of the bench's descriptors; below ground is a collision in the loop and
//! in `skybench score`; terrain heights of ±1e300 end in an error, not a panic.
//!
//! Timings are generous bounds: what is tested is that nothing hangs.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

use skybench::scene::{Scene, Terrain, Vec3, load_str};
use skybench_harness::evidence::read_evidence;
use skybench_harness::runner::record::judge;
use skybench_harness::runner::{ClockChoice, EndReason, FswSpec, RunConfig, run};
use skybench_harness::score::{PoseSample, RunFacts, Scorer};

const TEST_FSW: &str = env!("CARGO_BIN_EXE_test_fsw");

/// The bench's command line as a separate process: `skybench` built in this package
/// (see `tests/Cargo.toml`), so it is always the code under test.
fn skybench() -> &'static Path {
    Path::new(env!("CARGO_BIN_EXE_skybench-e2e-cli"))
}

/// A fresh directory for one test.
fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!(
        "skybench-process-tree-{}-{name}",
        std::process::id()
    ));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("temp dir");
    d
}

/// Open field at 50 m, one far waypoint, `duration_s` long.
fn field_scene(duration_s: f64) -> String {
    format!(
        r#"
name = "process-tree"
seed = 5
duration_s = {duration_s}
[vehicle]
position_m = [0, 0, -50]
[expect]
all_waypoints = false
[[mission.waypoints]]
position_m = [5000, 0, -50]
"#
    )
}

/// The test FSW following the mission, after `prefix` (shell words run first).
fn fsw_after(prefix: &str) -> String {
    format!(
        "sh -c '{prefix} exec {TEST_FSW} --rs400 \"$0\" --baud \"$1\" --mavlink \"$2\" --mode follow-mission' {{rs400}} {{baud}} {{mavlink}}"
    )
}

/// Whether process `pid` is gone (or a zombie: dead, only not yet reaped).
fn dead(pid: i32) -> bool {
    match std::fs::read_to_string(format!("/proc/{pid}/stat")) {
        Err(_) => true,
        Ok(s) => s
            .rfind(')')
            .and_then(|i| s[i + 1..].split_whitespace().next())
            .is_some_and(|st| st == "Z" || st == "X"),
    }
}

/// Waits up to `limit` for every pid to be dead.
fn all_dead_within(pids: &[i32], limit: Duration) -> bool {
    let t0 = Instant::now();
    while t0.elapsed() < limit {
        if pids.iter().all(|&p| dead(p)) {
            return true;
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    pids.iter().all(|&p| dead(p))
}

/// Pids written to `file` by the FSW's shell (waits up to 20 s for the file).
fn read_pids(file: &Path) -> Vec<i32> {
    let t0 = Instant::now();
    loop {
        if let Ok(s) = std::fs::read_to_string(file)
            && s.ends_with('\n')
        {
            return s
                .split_whitespace()
                .filter_map(|w| w.parse().ok())
                .collect();
        }
        assert!(
            t0.elapsed() < Duration::from_secs(20),
            "the FSW never wrote {}",
            file.display()
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Waits up to `limit` for `child`; kills it (and fails) if it hangs.
fn wait_bounded(mut child: Child, limit: Duration, what: &str) -> (Output, Duration) {
    let t0 = Instant::now();
    while t0.elapsed() < limit {
        if child.try_wait().expect("try_wait").is_some() {
            return (child.wait_with_output().expect("output"), t0.elapsed());
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let _ = child.kill();
    let out = child.wait_with_output().expect("output");
    panic!(
        "{what}: still running after {limit:?}\nstdout:\n{}\nstderr:\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
}

/// `skybench run SCENE --fsw FSW ARGS…` with its output captured.
fn spawn_run(scene: &Path, fsw: &str, args: &[&str]) -> Child {
    Command::new(skybench())
        .arg("run")
        .arg(scene)
        .arg("--fsw")
        .arg(fsw)
        .args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn skybench run")
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

#[test]
fn a_setsid_grandchild_holding_stdout_neither_hangs_the_run_nor_outlives_it() {
    let dir = temp_dir("setsid");
    let scene = dir.join("s.toml");
    std::fs::write(&scene, field_scene(5.0)).expect("scene");
    let pids = dir.join("pids");
    // The grandchild leaves the FSW's group and session, and keeps its stdout.
    let fsw = fsw_after(&format!(
        "setsid sleep 300 & echo $! > {}.tmp && mv {0}.tmp {0};",
        pids.display()
    ));
    let rec = dir.join("run.mcap");
    let child = spawn_run(
        &scene,
        &fsw,
        &[
            "--clock",
            "lockstep",
            "--record",
            rec.to_str().expect("utf-8"),
        ],
    );
    let (out, took) = wait_bounded(child, Duration::from_secs(60), "skybench run");
    let grandchild = read_pids(&pids);
    eprintln!("run took {took:?}\n{}", text(&out.stdout));
    assert_eq!(out.status.code(), Some(0), "{}", text(&out.stderr));
    assert!(
        took < Duration::from_secs(40),
        "the run waited for the grandchild"
    );
    assert!(
        all_dead_within(&grandchild, Duration::from_secs(5)),
        "the setsid grandchild {grandchild:?} outlived the run"
    );
    let stdout = text(&out.stdout);
    assert!(
        grandchild
            .iter()
            .any(|p| stdout.contains(&format!("pid {p} (sleep)"))),
        "the summary names the escaped grandchild: {stdout}"
    );
    let ev = read_evidence(&rec).expect("evidence reads");
    assert!(ev.verdict.is_some(), "the evidence has a verdict");
}

#[test]
fn ctrl_c_ends_the_run_with_130_and_evidence_with_a_verdict() {
    let dir = temp_dir("sigint");
    let scene = dir.join("s.toml");
    std::fs::write(&scene, field_scene(600.0)).expect("scene");
    let pids = dir.join("pids");
    let fsw = fsw_after(&format!(
        "setsid sleep 300 & echo $! > {}.tmp && mv {0}.tmp {0};",
        pids.display()
    ));
    let rec = dir.join("run.mcap");
    // Realtime: a 600 s scene lasts until the signal.
    let child = spawn_run(
        &scene,
        &fsw,
        &[
            "--clock",
            "realtime",
            "--record",
            rec.to_str().expect("utf-8"),
        ],
    );
    let grandchild = read_pids(&pids);
    // Past the connect phase: the bench is flying.
    std::thread::sleep(Duration::from_secs(3));
    let pid = nix::unistd::Pid::from_raw(child.id() as i32);
    nix::sys::signal::kill(pid, nix::sys::signal::Signal::SIGINT).expect("SIGINT");
    let (out, took) = wait_bounded(child, Duration::from_secs(30), "skybench run after SIGINT");
    eprintln!("ended {took:?} after SIGINT\n{}", text(&out.stdout));
    assert_eq!(out.status.code(), Some(130), "{}", text(&out.stderr));
    assert!(
        took < Duration::from_secs(15),
        "Ctrl-C took {took:?} to end the run"
    );
    let ev = read_evidence(&rec).expect("evidence reads");
    assert!(ev.verdict.is_some(), "the evidence has a verdict");
    assert!(
        all_dead_within(&grandchild, Duration::from_secs(5)),
        "the setsid grandchild {grandchild:?} outlived the run"
    );
}

#[test]
fn sigkill_of_the_bench_ends_the_fsw_and_its_group() {
    let dir = temp_dir("sigkill");
    let scene = dir.join("s.toml");
    std::fs::write(&scene, field_scene(600.0)).expect("scene");
    let pids = dir.join("pids");
    // $$ becomes the test FSW (exec); one child stays in its group, one leaves it.
    let fsw = fsw_after(&format!(
        "sleep 300 & a=$!; setsid sleep 300 & b=$!; echo $$ $a $b > {}.tmp && mv {0}.tmp {0};",
        pids.display()
    ));
    let mut child = Command::new(skybench())
        .arg("run")
        .arg(&scene)
        .arg("--fsw")
        .arg(&fsw)
        .args(["--clock", "realtime"])
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("spawn");
    let tree = read_pids(&pids);
    assert_eq!(tree.len(), 3, "{tree:?}");
    std::thread::sleep(Duration::from_secs(2));
    assert!(!dead(tree[0]), "the FSW runs");
    child.kill().expect("SIGKILL");
    let _ = child.wait();
    let ok = all_dead_within(&tree, Duration::from_secs(15));
    for &p in &tree {
        if !dead(p) {
            let _ = nix::sys::signal::kill(
                nix::unistd::Pid::from_raw(p),
                nix::sys::signal::Signal::SIGKILL,
            );
        }
    }
    assert!(
        ok,
        "FSW, its group child or its setsid child outlived the bench: {tree:?}"
    );
}

#[test]
fn the_fsw_inherits_none_of_the_benchs_descriptors() {
    let dir = temp_dir("fds");
    let scene = dir.join("s.toml");
    std::fs::write(&scene, field_scene(3.0)).expect("scene");
    let log = dir.join("fsw.log");
    let rec = dir.join("run.mcap");
    // `ls` lists its parent shell's descriptors: what the FSW was started with.
    let fsw = fsw_after("ls -l /proc/$$/fd;");
    let child = spawn_run(
        &scene,
        &fsw,
        &[
            "--clock",
            "lockstep",
            "--record",
            rec.to_str().expect("utf-8"),
            "--fsw-log",
            log.to_str().expect("utf-8"),
        ],
    );
    let (out, _) = wait_bounded(child, Duration::from_secs(60), "skybench run");
    assert_eq!(out.status.code(), Some(0), "{}", text(&out.stderr));
    let log = std::fs::read_to_string(&log).expect("fsw log");
    let fds: Vec<(u32, String)> = log
        .lines()
        .filter_map(|l| {
            let (left, target) = l.split_once(" -> ")?;
            let fd = left.split_whitespace().last()?.parse().ok()?;
            Some((fd, target.trim().to_string()))
        })
        .collect();
    eprintln!("the FSW's descriptors: {fds:?}");
    assert!(fds.len() >= 3, "ls listed the descriptors: {log}");
    let held = |fd: u32| fds.iter().find(|(n, _)| *n == fd).map(|(_, t)| t.as_str());
    assert_eq!(held(0), Some("/dev/null"));
    assert!(held(1).is_some_and(|t| t.starts_with("pipe:")));
    assert!(held(2).is_some_and(|t| t.starts_with("pipe:")));
    // Descriptors this test process was itself started with (not close-on-exec)
    // reach every child it spawns, the bench included: they are not the bench's.
    let ours = inheritable_fds();
    for (fd, target) in fds.iter().filter(|(fd, _)| *fd > 2) {
        assert!(
            ours.contains(&(*fd, target.clone())),
            "the FSW inherited fd {fd} -> {target} (this test's inheritable fds: {ours:?})"
        );
    }
}

/// This process's descriptors without close-on-exec, with their targets.
fn inheritable_fds() -> Vec<(u32, String)> {
    const O_CLOEXEC: u32 = 0o2000000;
    let Ok(dir) = std::fs::read_dir("/proc/self/fd") else {
        return Vec::new();
    };
    dir.filter_map(Result::ok)
        .filter_map(|e| {
            let fd: u32 = e.file_name().to_str()?.parse().ok()?;
            let info = std::fs::read_to_string(format!("/proc/self/fdinfo/{fd}")).ok()?;
            let flags = info
                .lines()
                .find_map(|l| l.strip_prefix("flags:"))
                .and_then(|f| u32::from_str_radix(f.trim(), 8).ok())?;
            let target = std::fs::read_link(e.path()).ok()?;
            (flags & O_CLOEXEC == 0).then(|| (fd, target.display().to_string()))
        })
        .collect()
}

/// A flat terrain 100 m high over ±2 km around the origin.
fn hill_scene() -> String {
    r#"
name = "underground"
duration_s = 20
[vehicle]
position_m = [0, 0, -50]
[terrain]
corner_m = [-2000, -2000]
size_m = [4000, 4000]
heights_m = [[100, 100], [100, 100]]
[[mission.waypoints]]
position_m = [1000, 0, -50]
"#
    .to_string()
}

#[test]
fn a_vehicle_under_the_terrain_collides_in_the_loop_and_in_the_score() {
    let dir = temp_dir("under-terrain");
    let path = dir.join("s.toml");
    std::fs::write(&path, hill_scene()).expect("scene");
    let scene = load_str(&hill_scene(), "underground", &dir).expect("scene");
    let cfg = RunConfig {
        clock: ClockChoice::Lockstep,
        fsw: Some(FswSpec {
            command: format!(
                "{TEST_FSW} --rs400 {{rs400}} --baud {{baud}} --mavlink {{mavlink}} --mode follow-mission"
            ),
            log: None,
        }),
        keep_streams: true,
        ..RunConfig::default()
    };
    let o = run(&scene, &cfg).expect("run");
    assert_eq!(o.reason, EndReason::Collision, "{:?}", o.collision);
    let (t, name) = o.collision.clone().expect("collision");
    assert_eq!((t, name.as_str()), (0.0, "terrain"));
    let judged = judge(&scene, &o).expect("judged");
    let c = judged.scored.score.collision.expect("the scorer sees it");
    assert_eq!((c.t_s, c.obstacle.as_str()), (0.0, "terrain"));
    assert!(!judged.verdict.passed);

    // The CLI and `skybench score` on its evidence agree.
    let rec = dir.join("run.mcap");
    let fsw = fsw_after("");
    let child = spawn_run(
        &path,
        &fsw,
        &[
            "--clock",
            "lockstep",
            "--record",
            rec.to_str().expect("utf-8"),
        ],
    );
    let (out, _) = wait_bounded(child, Duration::from_secs(60), "skybench run");
    let stdout = text(&out.stdout);
    assert_eq!(out.status.code(), Some(1), "{stdout}");
    assert!(stdout.contains("collision:  terrain at 0.00 s"), "{stdout}");
    let json = dir.join("score.json");
    let score = Command::new(skybench())
        .arg("score")
        .arg(&rec)
        .arg("--json")
        .arg(&json)
        .output()
        .expect("skybench score");
    assert_eq!(score.status.code(), Some(0), "{}", text(&score.stdout));
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).expect("json")).expect("json");
    assert_eq!(v["score"]["collision"]["obstacle"], "terrain", "{v:#}");
}

#[test]
fn setpoints_into_the_ground_plane_are_a_collision() {
    let scene = load_str(&field_scene(60.0), "dive", Path::new(".")).expect("scene");
    let cfg = RunConfig {
        clock: ClockChoice::Lockstep,
        fsw: Some(FswSpec {
            command: format!(
                "{TEST_FSW} --rs400 {{rs400}} --baud {{baud}} --mavlink {{mavlink}} --mode dive"
            ),
            log: None,
        }),
        keep_streams: true,
        ..RunConfig::default()
    };
    let o = run(&scene, &cfg).expect("run");
    let lowest = o
        .poses
        .iter()
        .map(|(_, p)| p.position[2])
        .fold(f64::NEG_INFINITY, f64::max);
    assert_eq!(o.reason, EndReason::Collision, "lowest z {lowest}");
    let (t, name) = o.collision.clone().expect("collision");
    assert_eq!(name, "ground");
    assert!(
        t > 0.0 && lowest > 0.0 && lowest < 5.0,
        "t {t}, lowest z {lowest}"
    );
    let judged = judge(&scene, &o).expect("judged");
    let c = judged.scored.score.collision.expect("the scorer sees it");
    assert_eq!(c.obstacle, "ground");
    assert!((c.t_s - t).abs() < 1e-9, "scorer {} vs loop {t}", c.t_s);
}

/// A scene whose terrain heights are ±1e300 (finite f64, infinite in parry's f32).
fn huge_terrain() -> Scene {
    let mut s = load_str(&field_scene(10.0), "huge", Path::new(".")).expect("scene");
    s.terrain = Some(Terrain {
        name: "terrain".into(),
        reflectivity: 0.3,
        rows: 2,
        cols: 2,
        heights_m: vec![1e300, -1e300, -1e300, 1e300],
        size_m: (1000.0, 1000.0),
        corner: Vec3::new(-500.0, -500.0, 0.0),
        file: None,
    });
    s
}

#[test]
fn terrain_heights_of_1e300_are_an_error_not_a_panic() {
    // The scorer (as `skybench score` builds it from the evidence's scene).
    let e = Scorer::new(&huge_terrain()).expect_err("refused");
    let msg = skybench::error_chain(&e);
    assert!(msg.contains("terrain"), "{msg}");

    // A sane world with an absurd pose: a located error, no parry call.
    let s = load_str(
        &(field_scene(10.0)
            + "[[obstacles]]\nname = \"box\"\nbox = { size_m = [1, 1, 1] }\nposition_m = [10, 0, -50]\n"),
        "box",
        Path::new("."),
    )
    .expect("scene");
    let scorer = Scorer::new(&s).expect("scorer");
    let pose =
        |t_us, x| PoseSample::from_euler(t_us, Vec3::new(x, 0.0, -50.0), 0.0, 0.0, 0.0, 15.0);
    let e = scorer
        .score(&[pose(0, 0.0), pose(20_000, 1e300)], &RunFacts::default())
        .expect_err("refused");
    assert!(skybench::error_chain(&e).contains("pose sample 1"), "{e}");

    // `skybench run` and `skybench score` of that scene as files: errors, never a panic.
    let dir = temp_dir("huge");
    let path = dir.join("huge.toml");
    std::fs::write(
        &path,
        field_scene(10.0)
            + "[terrain]\ncorner_m = [-500, -500]\nsize_m = [1000, 1000]\nheights_m = [[1e300, -1e300], [-1e300, 1e300]]\n",
    )
    .expect("scene");
    let rec = dir.join("run.mcap");
    let child = spawn_run(
        &path,
        &fsw_after(""),
        &[
            "--clock",
            "lockstep",
            "--record",
            rec.to_str().expect("utf-8"),
        ],
    );
    let (out, _) = wait_bounded(child, Duration::from_secs(60), "skybench run");
    let stderr = text(&out.stderr);
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert_ne!(out.status.code(), Some(0), "{stderr}");
    assert_ne!(out.status.code(), Some(101), "{stderr}");
    if rec.is_file() {
        let score = Command::new(skybench())
            .arg("score")
            .arg(&rec)
            .output()
            .expect("skybench score");
        let stderr = text(&score.stderr);
        eprintln!("skybench score: {:?}\n{stderr}", score.status);
        assert!(!stderr.contains("panicked"), "{stderr}");
        assert!(!score.status.success(), "{}", text(&score.stdout));
        assert_ne!(score.status.code(), Some(101), "{stderr}");
        assert!(
            stderr.contains("terrain"),
            "the error names the terrain: {stderr}"
        );
    }
}
