//! The real client libraries a user brings — MAVSDK (the `mavsdk` 4.x Python
//! package, the native binding of the C++ library), pymavlink and MAVProxy —
//! flown by `skybench run` as any flight software is: the programs in
//! `tests/clients/` (and `examples/mavsdk_companion.py`) get `{rs400} {baud}
//! {mavlink}` on their command line and know nothing of the bench.
//!
//! The Python venv comes from `tests/clients/setup-venv` (PyPI, idempotent,
//! locked against concurrent callers); a test makes it if it is missing, and a
//! venv that cannot be made fails the test with the reason — never a skip.
//! `SKYBENCH_CLIENTS_PYTHON` points the tests at another interpreter that has
//! the packages.
//!
//! Each test is one run, paced in wall-clock time, so each asks for the shortest
//! duration its assertion allows. The programs print `check NAME: ...` lines
//! (kept with `--fsw-log`); the tests assert on those and on the bench's own
//! truth (`--json-full`: verdict, poses, link counters).
//!
//! **A test binary of their own** (`cargo test -p skybench-e2e --test clients`).
//! These runs are paced: the bench keeps wall-clock time at 1x, and the client
//! libraries keep wall-clock watchdogs (MAVSDK drops a vehicle after 3 s
//! without a HEARTBEAT; the programs wait seconds for replies). A lockstep run
//! takes a core and more for as long as it flies (the bench spins for each
//! answer, `saa fly` wakes on each state), so a paced run beside lockstep runs
//! on a 2-core CI machine can fall behind real time. Cargo runs test binaries
//! one after another, and libtest runs one binary's tests in the order of their
//! names on `RUST_TEST_THREADS` threads (eight: `.cargo/config.toml`); in the
//! shared `integration` binary the short tests after `clients::` (`clock::`,
//! `closed_loop::`, `saa_*`) ran on the threads the first client tests freed,
//! beside the client tests still flying (all seventeen `saa fly` runs beside
//! two pymavlink tests, sampled on 2026-12-18). Here nothing else runs: a
//! client test shares the machine with other client tests alone, and those
//! mostly wait. A process-wide lock in the test support would protect only the
//! tests that remember to take it, and a lower priority for the lockstep side
//! would still leave it the kernel work it causes (the pty's flush runs in
//! kernel worker threads at their own priority). So: no lockstep test in this
//! file.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

use serde_json::Value;
use skybench::frames::{Geodetic, geodetic_to_ned, ned_to_geodetic};
use skybench::scene::{Scene, load_file};

/// The repository root (the e2e crate's parent directory).
fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .map(Path::to_path_buf)
        .unwrap_or_default()
}

/// Logs and outcomes of this file's runs land in `target/<LOG_DIR>/`.
const LOG_DIR: &str = "clients";
/// fig14: a tower between the start and the first waypoint.
const FIG14: &str = "scenes/paper/fig14-short.toml";

/// The venv's python: made (or found up to date) once per test process.
fn python() -> &'static Path {
    static PY: OnceLock<Result<PathBuf, String>> = OnceLock::new();
    match PY.get_or_init(make_venv) {
        Ok(p) => p,
        Err(e) => panic!("{e}"),
    }
}

fn make_venv() -> Result<PathBuf, String> {
    if let Some(p) = std::env::var_os("SKYBENCH_CLIENTS_PYTHON") {
        return Ok(PathBuf::from(p));
    }
    let script = repo().join("tests/clients/setup-venv");
    let out = Command::new("bash")
        .arg(&script)
        .output()
        .map_err(|e| format!("cannot run {}: {e}", script.display()))?;
    if !out.status.success() {
        return Err(format!(
            "the client venv could not be made: {} exited with {}:\n{}",
            script.display(),
            out.status,
            String::from_utf8_lossy(&out.stderr)
        ));
    }
    let stdout = String::from_utf8_lossy(&out.stdout);
    let py = stdout
        .lines()
        .next_back()
        .map(str::trim)
        .unwrap_or_default();
    if py.is_empty() || !Path::new(py).is_file() {
        return Err(format!(
            "{} printed no python path (stdout {stdout:?})",
            script.display()
        ));
    }
    Ok(PathBuf::from(py))
}

/// The bench's command line as a separate process: `skybench` itself, built in this
/// package (`tests/Cargo.toml`), so cargo rebuilds it with the tests and it is
/// never an old `target/<profile>/skybench`.
fn skybench() -> PathBuf {
    PathBuf::from(env!("CARGO_BIN_EXE_skybench-e2e-cli"))
}

/// A word of a `--fsw` command line, quoted for its shell-like split.
fn quote(p: &Path) -> String {
    format!("'{}'", p.display().to_string().replace('\'', r"'\''"))
}

/// One `skybench run` of a client program, and what it left.
struct ClientRun {
    name: String,
    success: bool,
    stdout: String,
    stderr: String,
    outcome: Value,
    /// The program's output lines (stdout and stderr), without the log's stamps.
    lines: Vec<String>,
}

impl ClientRun {
    /// The text of the first `check NAME: TEXT` line.
    fn check(&self, name: &str) -> Option<&str> {
        let prefix = format!("check {name}: ");
        // Anywhere in the line: a client's own echo without a newline (MAVProxy's
        // "Arming checks disabled") can run into the check line that follows it.
        self.lines
            .iter()
            .find_map(|l| l.find(&prefix).map(|i| &l[i + prefix.len()..]))
    }

    /// `check(name)`, or a failure that shows the run.
    fn expect(&self, name: &str) -> &str {
        match self.check(name) {
            Some(t) => t,
            None => panic!(
                "{}: the client printed no `check {name}:` line\n{}",
                self.name,
                self.context()
            ),
        }
    }

    /// The bench's summary, the program's FAIL lines and its last output.
    fn context(&self) -> String {
        let fails: Vec<&String> = self
            .lines
            .iter()
            .filter(|l| l.starts_with("FAIL:"))
            .collect();
        let tail = self.lines.len().saturating_sub(40);
        format!(
            "--- skybench stdout\n{}--- skybench stderr\n{}--- client FAIL lines\n{fails:#?}\n--- client output (last 40 lines)\n{}",
            self.stdout,
            self.stderr,
            self.lines[tail..].join("\n")
        )
    }

    fn reason(&self) -> &str {
        self.outcome["reason"].as_str().unwrap_or("?")
    }

    /// Poses as (t s, north, east, heading °).
    fn poses(&self) -> Vec<(f64, f64, f64, f64)> {
        self.outcome["poses"]
            .as_array()
            .map(|a| {
                a.iter()
                    .filter_map(|p| {
                        let t = p[0].as_f64()? / 1e6;
                        let pos = &p[1]["position"];
                        Some((
                            t,
                            pos[0].as_f64()?,
                            pos[1].as_f64()?,
                            p[1]["heading_deg"].as_f64()?,
                        ))
                    })
                    .collect()
            })
            .unwrap_or_default()
    }

    fn link(&self, counter: &str) -> u64 {
        self.outcome["link_stats"][counter].as_u64().unwrap_or(0)
    }
}

/// Runs `skybench run scene --fsw "PY -u script LEAD… {rs400} {baud} {mavlink} OPTS…" BENCH…`.
fn run_client(
    name: &str,
    scene: &str,
    script: &str,
    (lead, opts): (&[&str], &[&str]),
    bench: &[&str],
) -> ClientRun {
    let root = repo();
    let dir = root.join("target").join(LOG_DIR);
    std::fs::create_dir_all(&dir).expect("log directory");
    let json = dir.join(format!("{name}.json"));
    let log = dir.join(format!("{name}.fsw.log"));
    let _ = std::fs::remove_file(&json);
    let _ = std::fs::remove_file(&log);
    let fsw = format!(
        "{} -u {} {} {{rs400}} {{baud}} {{mavlink}} {}",
        quote(python()),
        quote(&root.join(script)),
        lead.join(" "),
        opts.join(" ")
    );
    let out = Command::new(skybench())
        .current_dir(&root)
        .arg("run")
        .arg(root.join(scene))
        .arg("--fsw")
        .arg(&fsw)
        // Python with MAVProxy or MAVSDK takes seconds to import on a loaded
        // 2-core machine: a slow boot is not what these tests judge.
        .args(["--connect-timeout", "30"])
        .arg("--json")
        .arg(&json)
        .arg("--json-full")
        .arg("--fsw-log")
        .arg(&log)
        .args(bench)
        .output()
        .expect("skybench runs");
    let outcome = std::fs::read_to_string(&json)
        .ok()
        .and_then(|t| serde_json::from_str(&t).ok())
        .unwrap_or(Value::Null);
    let lines = std::fs::read_to_string(&log)
        .unwrap_or_default()
        .lines()
        .filter_map(|l| {
            // `{wall_s:10.3} {tag} {text}`
            let (_, rest) = l.trim_start().split_once(' ')?;
            Some(rest.split_once(' ').map_or("", |(_, t)| t).to_string())
        })
        .collect();
    let run = ClientRun {
        name: name.to_string(),
        success: out.status.success(),
        stdout: String::from_utf8_lossy(&out.stdout).into_owned(),
        stderr: String::from_utf8_lossy(&out.stderr).into_owned(),
        outcome,
        lines,
    };
    eprintln!(
        "{name}: {} after {:.1} s sim / {:.1} s wall",
        run.reason(),
        run.outcome["sim_time_s"].as_f64().unwrap_or(f64::NAN),
        run.outcome["wall_time_s"].as_f64().unwrap_or(f64::NAN)
    );
    run
}

fn scene(rel: &str) -> Scene {
    load_file(&repo().join(rel)).expect("scene loads")
}

/// `key=value` out of a check line.
fn field<'a>(text: &'a str, key: &str) -> Option<&'a str> {
    text.split_whitespace()
        .find_map(|w| w.strip_prefix(key).and_then(|r| r.strip_prefix('=')))
}

fn num(text: &str, key: &str) -> f64 {
    field(text, key)
        .and_then(|v| v.parse().ok())
        .unwrap_or(f64::NAN)
}

/// The numbers in a text, in order (`"1200 m -> min 35 m"` → [1200, 35]).
fn numbers(text: &str) -> Vec<f64> {
    text.split(|c: char| !(c.is_ascii_digit() || c == '.' || c == '-'))
        .filter_map(|w| w.parse().ok())
        .collect()
}

/// (lat°, lon°) of a scene point, NED metres.
fn geodetic(s: &Scene, ned: &skybench::scene::Vec3) -> (f64, f64) {
    let g = ned_to_geodetic(&s.origin, ned);
    (g.lat_rad.to_degrees(), g.lon_rad.to_degrees())
}

fn ned(s: &Scene, lat: f64, lon: f64) -> (f64, f64) {
    let p = geodetic_to_ned(
        &s.origin,
        &Geodetic {
            lat_rad: lat.to_radians(),
            lon_rad: lon.to_radians(),
            alt_m: s.origin.alt_m,
        },
    );
    (p.x, p.y)
}

// ---------------------------------------------------------------------------
// The MAVSDK companion (examples/mavsdk_companion.py) flies fig14.

fn companion_passes_fig14(control: &str) {
    let r = run_client(
        &format!("companion-{control}"),
        FIG14,
        "examples/mavsdk_companion.py",
        (&[], &["--control", control]),
        &[],
    );
    let ctx = r.context();
    assert!(
        r.success && r.stdout.contains("verdict:    PASS"),
        "fig14 with {control}: not a pass\n{ctx}"
    );
    assert_eq!(r.reason(), "MissionComplete", "{ctx}");
    assert!(r.outcome["collision"].is_null(), "{ctx}");
    assert!(
        r.lines.iter().any(|l| l.starts_with("obstacle at")),
        "the companion never saw the tower on its range finder\n{ctx}"
    );
    // The companion flew it, not the bench's own autopilot.
    let offboard = r.outcome["offboard_time_s"].as_f64().unwrap_or(0.0);
    assert!(offboard > 30.0, "offboard only {offboard} s\n{ctx}");
    assert_eq!(
        r.link("setpoints_rejected"),
        0,
        "{}\n{ctx}",
        r.outcome["link_stats"]["last_reject_reason"]
    );
}

#[test]
fn mavsdk_companion_passes_fig14_with_velocity_ned() {
    companion_passes_fig14("velocity-ned");
}

#[test]
fn mavsdk_companion_passes_fig14_with_velocity_body_and_yaw_rate() {
    companion_passes_fig14("velocity-body");
}

#[test]
fn mavsdk_companion_passes_fig14_with_attitude_rate() {
    companion_passes_fig14("attitude-rate");
}

// ---------------------------------------------------------------------------
// MAVSDK plugins, one check per run (tests/clients/mavsdk_probe.py).

fn probe(check: &str, duration_s: u32, opts: &[&str]) -> ClientRun {
    let d = duration_s.to_string();
    let r = run_client(
        &format!("mavsdk-{check}"),
        FIG14,
        "tests/clients/mavsdk_probe.py",
        (&[check], opts),
        &["--duration", &d],
    );
    assert!(
        r.check("done").is_some(),
        "mavsdk {check}: the checks did not finish\n{}",
        r.context()
    );
    r
}

#[test]
fn mavsdk_mission_download_matches_the_scene_and_an_upload_reads_back() {
    let s = scene(FIG14);
    let r = probe("mission", 15, &[]);
    let ctx = r.context();
    let n = s.mission.waypoints.len();
    assert_eq!(r.expect("mission-download"), format!("{n} items"), "{ctx}");
    for (k, w) in s.mission.waypoints.iter().enumerate() {
        let item = r
            .lines
            .iter()
            .find_map(|l| l.strip_prefix(&format!("item {k} ")))
            .unwrap_or_else(|| panic!("no item {k}\n{ctx}"));
        let (lat, lon) = geodetic(&s, &w.position);
        assert!(
            (num(item, "lat") - lat).abs() < 1e-6,
            "item {k} {item}: lat {lat}"
        );
        assert!(
            (num(item, "lon") - lon).abs() < 1e-6,
            "item {k} {item}: lon {lon}"
        );
        // Home is the scene origin: the relative altitude is the height above it.
        assert!(
            (num(item, "rel_alt") + w.position.z).abs() < 0.1,
            "item {k} {item}"
        );
        assert!(
            (num(item, "radius") - w.acceptance_radius_m).abs() < 0.1,
            "item {k} {item}"
        );
    }
    assert_eq!(
        r.expect("mission-upload"),
        format!("{} items uploaded", n + 1)
    );
    assert_eq!(
        r.expect("mission-readback"),
        format!("{} items equal", n + 1)
    );
    assert!(r.link("mission_uploads") >= 1, "{ctx}");
}

#[test]
fn mavsdk_telemetry_health_is_all_ok() {
    let r = probe("health", 12, &[]);
    let ctx = r.context();
    assert!(r.expect("health").starts_with("all ok"), "{ctx}");
    let fields: Vec<&String> = r
        .lines
        .iter()
        .filter(|l| l.starts_with("health "))
        .collect();
    assert_eq!(fields.len(), 7, "{ctx}");
    for f in fields {
        assert!(f.ends_with("=True"), "{f}\n{ctx}");
    }
}

#[test]
fn mavsdk_action_hold_loiters() {
    let r = probe("hold", 30, &[]);
    let ctx = r.context();
    assert_eq!(r.expect("hold"), "mode HOLD", "{ctx}");
    assert_eq!(r.reason(), "Duration", "{ctx}");
    // The last 20 s, by the bench's truth: a circle, not the mission's straight
    // line (which covers about 300 m in that time: 150 m from its middle).
    let poses = r.poses();
    let end = poses.last().map_or(0.0, |p| p.0);
    let tail: Vec<_> = poses.iter().filter(|p| p.0 >= end - 20.0).collect();
    assert!(tail.len() > 100, "{ctx}");
    let (cn, ce) = (
        tail.iter().map(|p| p.1).sum::<f64>() / tail.len() as f64,
        tail.iter().map(|p| p.2).sum::<f64>() / tail.len() as f64,
    );
    let spread = tail
        .iter()
        .map(|p| (p.1 - cn).hypot(p.2 - ce))
        .fold(0.0, f64::max);
    let swept: f64 = tail
        .windows(2)
        .map(|w| (w[1].3 - w[0].3 + 540.0).rem_euclid(360.0) - 180.0)
        .sum();
    assert!(
        spread < 140.0,
        "spread {spread:.0} m over the last 20 s\n{ctx}"
    );
    assert!(
        swept.abs() > 120.0,
        "heading swept {swept:.0}° over the last 20 s\n{ctx}"
    );
}

#[test]
fn mavsdk_action_return_to_launch_heads_home() {
    let r = probe("rtl", 35, &[]);
    let ctx = r.context();
    assert_eq!(r.expect("rtl"), "mode RETURN_TO_LAUNCH", "{ctx}");
    // Home is the scene origin; the start is 131 m from it and the mission leads away.
    let closest = r
        .poses()
        .iter()
        .filter(|p| p.0 > 10.0)
        .map(|p| p.1.hypot(p.2))
        .fold(f64::INFINITY, f64::min);
    assert!(
        closest < 100.0,
        "closest to home after 10 s: {closest:.0} m\n{ctx}"
    );
}

#[test]
fn mavsdk_action_goto_location_flies_there() {
    let s = scene(FIG14);
    let r = probe("goto", 45, &[]);
    let ctx = r.context();
    let goto = r.expect("goto");
    let (n, e) = ned(&s, num(goto, "lat"), num(goto, "lon"));
    let closest = r
        .poses()
        .iter()
        .map(|p| (p.1 - n).hypot(p.2 - e))
        .fold(f64::INFINITY, f64::min);
    // A fixed wing does not stop at a goto point: PX4 circles it at NAV_LOITER_RAD
    // (80 m by default), so "there" is on that circle.
    assert!(
        closest < 80.0 + 15.0,
        "closest to the goto point ({n:.0}, {e:.0}): {closest:.0} m\n{ctx}"
    );
    assert!(r.outcome["collision"].is_null(), "{ctx}");
}

#[test]
fn mavsdk_param_set_changes_the_value_read_back() {
    let r = probe("param", 15, &[]);
    let ctx = r.context();
    let list = numbers(r.expect("param-list"));
    assert!(list.first().is_some_and(|n| *n > 0.0), "{ctx}");
    let set = r.expect("param-set");
    let v = numbers(set);
    assert!(v.len() >= 3, "{set}\n{ctx}");
    let (before, asked, back) = (v[v.len() - 3], v[v.len() - 2], v[v.len() - 1]);
    assert!(
        (back - asked).abs() < 1e-4 && (asked - before).abs() > 0.1,
        "{set}\n{ctx}"
    );
}

// ---------------------------------------------------------------------------
// MAVProxy over its stdin (tests/clients/mavproxy_session.py), both personalities.

fn mavproxy(personality: &str, first_mode: &str) {
    let s = scene(FIG14);
    let mut bench = vec!["--duration", "30"];
    if personality != "px4" {
        bench.extend(["--autopilot", personality]);
    }
    let r = run_client(
        &format!("mavproxy-{personality}"),
        FIG14,
        "tests/clients/mavproxy_session.py",
        (&[], &["--mode", "LOITER"]),
        &bench,
    );
    let ctx = r.context();
    assert_eq!(r.expect("mavproxy-mode"), first_mode, "{ctx}");
    assert!(r.expect("mavproxy-modes").contains("LOITER"), "{ctx}");
    assert_eq!(r.expect("mavproxy-mode-changed"), "LOITER", "{ctx}");
    let params = numbers(r.expect("mavproxy-params"));
    assert!(params.first().is_some_and(|n| *n > 0.0), "{ctx}");
    // Every scene waypoint is in the list, in order, at its place (an ArduPilot
    // mission may lead with the home item).
    let wps: Vec<&String> = r.lines.iter().filter(|l| l.starts_with("wp ")).collect();
    let n = s.mission.waypoints.len();
    assert!(wps.len() >= n, "{wps:?}\n{ctx}");
    for (w, line) in s.mission.waypoints.iter().zip(&wps[wps.len() - n..]) {
        let (lat, lon) = geodetic(&s, &w.position);
        assert!(
            (num(line, "lat") - lat).abs() < 1e-6 && (num(line, "lon") - lon).abs() < 1e-6,
            "{line} is not at {lat}, {lon}\n{ctx}"
        );
    }
    assert!(r.check("done").is_some(), "{ctx}");
}

#[test]
fn mavproxy_names_and_changes_the_mode_fetches_params_and_the_mission_px4() {
    mavproxy("px4", "MISSION");
}

#[test]
fn mavproxy_names_and_changes_the_mode_fetches_params_and_the_mission_ardupilot() {
    mavproxy("ardupilot", "AUTO");
}

// ---------------------------------------------------------------------------
// pymavlink GUIDED against the ArduPilot personality (tests/clients/pymavlink_guided.py).

#[test]
fn pymavlink_guided_reaches_the_points_on_ardupilot() {
    let r = run_client(
        "pymavlink-guided",
        FIG14,
        "tests/clients/pymavlink_guided.py",
        (&[], &[]),
        &["--duration", "60", "--autopilot", "ardupilot"],
    );
    let ctx = r.context();
    assert!(
        r.expect("guided-heartbeat").contains("autopilot=3"),
        "{ctx}"
    );
    assert_eq!(r.expect("guided-mode"), "GUIDED", "{ctx}");
    for step in ["guided-reposition", "guided-position-target"] {
        let d = numbers(r.expect(step));
        assert!(d.len() >= 2, "{step}\n{ctx}");
        assert!(
            d[0] > 200.0 && d[1] < 100.0,
            "{step}: {:.0} m -> min {:.0} m\n{ctx}",
            d[0],
            d[1]
        );
    }
    assert!(r.check("done").is_some(), "{ctx}");
}

// ---------------------------------------------------------------------------
// MAVLink 2 signing with pymavlink's own (tests/clients/pymavlink_signing.py).

/// The signing tests' passphrase (the key is its SHA-256, as in MAVProxy).
const PASSPHRASE: &str = "skybench e2e signing passphrase";

/// A key file (a passphrase, as MAVProxy's `signing setup` takes it) for a run.
fn key_file(name: &str) -> PathBuf {
    let dir = repo().join("target").join(LOG_DIR);
    std::fs::create_dir_all(&dir).expect("log directory");
    let path = dir.join(format!("{name}.key"));
    std::fs::write(&path, format!("{PASSPHRASE}\n")).expect("key file");
    path
}

#[test]
fn pymavlink_signed_gets_verified_telemetry_and_only_its_signed_commands_take_effect() {
    let key = key_file("pymavlink-signing");
    let key = key.to_str().expect("utf-8 path");
    let mcap = repo()
        .join("target")
        .join(LOG_DIR)
        .join("pymavlink-signing.mcap");
    let _ = std::fs::remove_file(&mcap);
    let r = run_client(
        "pymavlink-signing",
        FIG14,
        "tests/clients/pymavlink_signing.py",
        (&[], &["--key", &quote(Path::new(key))]),
        &[
            "--duration",
            "20",
            "--autopilot",
            "ardupilot",
            "--mavlink-signing-key",
            key,
            "--record",
            mcap.to_str().expect("utf-8 path"),
        ],
    );
    let ctx = r.context();
    // pymavlink verified the bench's frames (it drops what is not signed with its key).
    assert!(
        r.expect("signing-heartbeat").contains("signed=True"),
        "{ctx}"
    );
    let tel = r.expect("signing-telemetry");
    assert!(
        num(tel, "goodsig") > 0.0 && num(tel, "badsig") == 0.0,
        "{tel}\n{ctx}"
    );
    assert_eq!(num(tel, "positions"), num(tel, "signed"), "{tel}\n{ctx}");
    // The unsigned mode change did nothing; the signed one took effect.
    assert!(
        r.expect("signing-unsigned-ignored")
            .starts_with("mode=AUTO"),
        "{ctx}"
    );
    assert_eq!(r.expect("signing-mode"), "LOITER", "{ctx}");
    assert!(r.check("done").is_some(), "{ctx}");
    // The bench's own count: every frame it took was verified, the unsigned one dropped.
    let s = &r.outcome["link_stats"]["signing"];
    assert!(s["verified"].as_u64().unwrap_or(0) >= 2, "{s}\n{ctx}");
    assert!(s["unsigned"].as_u64().unwrap_or(0) >= 1, "{s}\n{ctx}");
    assert_eq!(s["bad_signature"], 0, "{s}\n{ctx}");
    assert_eq!(s["replayed"], 0, "{s}\n{ctx}");
    assert_eq!(
        s["key_fingerprint"].as_str().map(str::len),
        Some(8),
        "{ctx}"
    );
    let fp = skybench::link::SigningKey::from_passphrase(PASSPHRASE).fingerprint();
    assert_eq!(s["key_fingerprint"], fp.as_str(), "{ctx}");
    assert!(
        r.stdout.contains(&format!("  signing:    key {fp}: ")),
        "{ctx}"
    );
    // The evidence names the key by its fingerprint and has the counts; the key itself
    // is nowhere in what the run printed or wrote as JSON.
    let ev = skybench_harness::evidence::read_evidence(&mcap).expect("evidence");
    let meta = ev
        .metadata
        .get(skybench_harness::runner::record::LINK_PEER_METADATA_NAME)
        .expect("link peer metadata");
    assert_eq!(meta["signing_key_fingerprint"], fp, "{meta:?}");
    assert_eq!(
        meta["signing_unsigned"],
        s["unsigned"].to_string(),
        "{meta:?}"
    );
    let json = serde_json::to_string(&r.outcome).expect("json");
    for text in [&json, &r.stdout, &r.stderr] {
        assert!(!text.contains(PASSPHRASE), "the passphrase leaked");
    }
}

#[test]
fn pymavlink_unsigned_against_a_signing_bench_is_counted_and_changes_nothing() {
    let key = key_file("pymavlink-unsigned");
    let key = key.to_str().expect("utf-8 path");
    let r = run_client(
        "pymavlink-unsigned",
        FIG14,
        "tests/clients/pymavlink_signing.py",
        (&[], &["--wait", "5"]),
        &[
            "--duration",
            "20",
            "--autopilot",
            "ardupilot",
            "--mavlink-signing-key",
            key,
        ],
    );
    let ctx = r.context();
    // Never the peer: the bench sent it nothing, and it gave up.
    assert!(r.check("signing-heartbeat").is_none(), "{ctx}");
    assert!(
        r.lines.iter().any(|l| l.contains("FAIL: no HEARTBEAT")),
        "{ctx}"
    );
    let s = &r.outcome["link_stats"]["signing"];
    assert!(s["unsigned"].as_u64().unwrap_or(0) >= 1, "{s}\n{ctx}");
    assert_eq!(s["verified"], 0, "{s}\n{ctx}");
    assert_eq!(r.link("setpoints_accepted"), 0, "{ctx}");
    let stats = &r.outcome["link_stats"];
    assert!(
        stats["messages_in"]
            .as_object()
            .is_none_or(|m| m.is_empty()),
        "{stats}\n{ctx}"
    );
    assert!(
        stats["command_results"]
            .as_object()
            .is_none_or(|m| m.is_empty()),
        "{ctx}"
    );
    assert!(r.outcome["link_peer"]["peer"].is_null(), "{ctx}");
}
