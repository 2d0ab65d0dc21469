//! End-to-end closed loops: the runner in-process, the test flight software as
//! a real separate process over a real pty and UDP.

use std::time::Duration;

use skybench_e2e::{open_field_scene, tower_ahead_scene};
use skybench_harness::runner::{EndReason, FswSpec, RunConfig, RunOutcome, run};

use crate::support::{scene_text as scene, test_fsw};

fn fsw(args: &str) -> Option<FswSpec> {
    Some(test_fsw(args))
}

fn lockstep(args: &str) -> RunConfig {
    RunConfig {
        fsw: fsw(args),
        ..RunConfig::default()
    }
}

/// Mean turn rate (deg/s) between sim times a and b from the pose stream.
fn turn_rate_dps(o: &RunOutcome, a: f64, b: f64) -> f64 {
    let at = |t: f64| {
        o.poses
            .iter()
            .find(|(us, _)| *us as f64 / 1e6 >= t)
            .map(|(_, p)| p.heading_deg)
            .expect("pose")
    };
    // Unwrap through every tick so a crossing of ±180° does not count as a jump.
    let mut total = 0.0;
    let mut prev: Option<f64> = None;
    for (us, p) in &o.poses {
        let t = *us as f64 / 1e6;
        if t < a || t > b {
            continue;
        }
        if let Some(q) = prev {
            total += (p.heading_deg - q + 540.0).rem_euclid(360.0) - 180.0;
        }
        prev = Some(p.heading_deg);
    }
    let _ = at(a);
    total / (b - a)
}

/// Frames the test FSW reports it decoded (its last status line).
fn fsw_frames(o: &RunOutcome) -> u64 {
    o.fsw_output_tail
        .iter()
        .rev()
        .find_map(|l| {
            l.split_whitespace()
                .find_map(|w| w.strip_prefix("frames="))
                .and_then(|n| n.parse().ok())
        })
        .unwrap_or(0)
}

#[test]
fn yaw_rate_is_followed_and_the_mission_resumes_after_the_setpoints_stop() {
    let s = scene(&open_field_scene(150.0));
    let o = run(&s, &lockstep("--mode turn --t1 2 --t2 6 --rate-dps 10")).expect("run");
    let link = o.link_stats.as_ref().expect("link");
    assert_eq!(o.reason, EndReason::MissionComplete, "{o:#?}");
    assert_eq!(o.waypoints_reached, [0, 1]);
    assert_eq!(link.mission_downloads, 1, "the FSW fetched the mission");
    assert!(
        link.setpoints_accepted >= 290,
        "{}",
        link.setpoints_accepted
    );
    assert!(
        fsw_frames(&o) > 100,
        "the FSW decoded range frames: {:?}",
        o.fsw_output_tail
    );
    // Setpoints from 2 s, applied one tick later; the 0.3 s turn lag settles by ~4 s.
    let r = turn_rate_dps(&o, 4.0, 8.0);
    assert!((r - 10.0).abs() < 0.5, "turn rate {r} °/s, commanded 10");
    // 1 s after the last setpoint (t = 8 s) the autopilot has the vehicle again.
    assert!(
        (o.offboard_time_s - 7.0).abs() < 0.1,
        "offboard {} s",
        o.offboard_time_s
    );
    assert_eq!(o.fsw_exit.as_deref(), Some("signal 15 (SIGTERM)"));
}

#[test]
fn a_yaw_rate_above_the_limit_is_clamped_to_18_degrees_per_second() {
    let s = scene(&open_field_scene(10.0));
    let o = run(&s, &lockstep("--mode turn --t1 1 --t2 20 --rate-dps 40")).expect("run");
    assert_eq!(o.reason, EndReason::Duration);
    let r = turn_rate_dps(&o, 3.0, 9.0);
    assert!(
        r <= 18.0 + 1e-6 && r > 17.5,
        "turn rate {r} °/s with 40 commanded"
    );
}

#[test]
fn lockstep_runs_repeat_byte_for_byte() {
    let s = scene(&open_field_scene(25.0));
    let cfg = lockstep("--mode turn --t1 3 --t2 4 --rate-dps 15");
    let a = run(&s, &cfg).expect("run a");
    let b = run(&s, &cfg).expect("run b");
    assert_eq!(a.reason, EndReason::Duration);
    let poses = |o: &RunOutcome| serde_json::to_vec(&o.poses).expect("json");
    let shots = |o: &RunOutcome| serde_json::to_vec(&o.shots).expect("json");
    assert!(a.shots.len() >= 500 && a.poses.len() >= 1250);
    assert!(
        a.shots.iter().any(|s| s.truth_range_m.is_some()),
        "the tower is seen in the turn"
    );
    assert!(poses(&a) == poses(&b), "pose streams differ");
    assert!(shots(&a) == shots(&b), "truth streams differ");
}

#[test]
fn a_flight_software_that_stops_answering_is_stalled_within_the_watchdog() {
    let s = scene(&open_field_scene(60.0));
    let cfg = RunConfig {
        stall_timeout: Duration::from_secs(1),
        ..lockstep("--mode hang --t1 2")
    };
    let o = run(&s, &cfg).expect("run");
    assert_eq!(o.reason, EndReason::FswStalled);
    assert!(
        (o.sim_time_s - 2.0).abs() < 0.05,
        "stalled at {}",
        o.sim_time_s
    );
    assert!(o.wall_time_s < 3.0, "wall {}", o.wall_time_s);
    assert!(o.reason.is_failure());
}

#[test]
fn crash_exit_garbage_and_never_connect_end_in_clear_verdicts() {
    let s = scene(&open_field_scene(8.0));
    let crash = run(&s, &lockstep("--mode crash-at-start")).expect("run");
    assert_eq!(crash.reason, EndReason::FswCrashed);
    assert_eq!(crash.fsw_exit.as_deref(), Some("exit 3"));
    assert_eq!(crash.exit_code(), 1);

    let exit = run(&s, &lockstep("--mode exit-mid --t1 3")).expect("run");
    assert_eq!(exit.reason, EndReason::FswExitedEarly);
    assert_eq!(exit.fsw_exit.as_deref(), Some("exit 0"));
    assert!((exit.sim_time_s - 3.0).abs() < 0.05, "{}", exit.sim_time_s);

    let garbage = run(&s, &lockstep("--mode garbage")).expect("run");
    assert_eq!(garbage.reason, EndReason::Duration, "{garbage:#?}");
    let link = garbage.link_stats.as_ref().expect("link");
    assert!(link.garbage_bytes > 1000, "{}", link.garbage_bytes);
    assert!(
        garbage.device_stats.garbage_bytes > 1000,
        "{:?}",
        garbage.device_stats
    );
    assert_eq!(garbage.exit_code(), 0);

    let cfg = RunConfig {
        connect_timeout: Duration::from_millis(800),
        ..lockstep("--mode never-connect")
    };
    let never = run(&s, &cfg).expect("run");
    assert_eq!(never.reason, EndReason::FswNeverConnected);
    assert_eq!(never.sim_time_s, 0.0);

    // MAVLink but no range finder: named as such, before any sim time passes.
    let cfg = RunConfig {
        connect_timeout: Duration::from_millis(800),
        ..lockstep("--mode no-sensor")
    };
    let blind = run(&s, &cfg).expect("run");
    assert_eq!(blind.reason, EndReason::FswNeverOpenedLine);
    assert_eq!(blind.sim_time_s, 0.0);
    assert_eq!(blind.exit_code(), 1);
    assert!(
        blind
            .reason
            .describe()
            .contains("never opened the RS400 line"),
        "{}",
        blind.reason.describe()
    );
}

#[test]
fn flying_straight_into_a_tower_is_a_collision() {
    let s = scene(&tower_ahead_scene());
    let o = run(&s, &lockstep("--mode straight")).expect("run");
    assert_eq!(o.reason, EndReason::Collision, "{o:#?}");
    let (t, name) = o.collision.clone().expect("collision");
    assert_eq!(name, "tower");
    // Tower face at x = 195, hull radius 1 m, 15 m/s from x = 0.
    assert!((t - 194.0 / 15.0).abs() < 0.5, "hit at {t}");
}

#[test]
fn real_time_factor_of_a_120_s_lockstep_run() {
    let s = scene(
        r#"
name = "e2e-rtf"
seed = 11
duration_s = 120
[vehicle]
position_m = [0, 0, -50]
[[obstacles]]
name = "tower"
cylinder = { radius_m = 10, height_m = 100 }
position_m = [900, 0, -50]
[[mission.waypoints]]
position_m = [400, 300, -50]
[[mission.waypoints]]
position_m = [3000, 300, -50]
"#,
    );
    let o = run(&s, &lockstep("--mode follow-mission")).expect("run");
    assert_eq!(o.reason, EndReason::Duration, "{o:#?}");
    assert!((o.sim_time_s - 120.0).abs() < 1e-9);
    println!(
        "real-time factor, 120 s lockstep with test_fsw: {:.0}× ({:.3} s wall, {} ticks, {} shots)",
        o.real_time_factor,
        o.wall_time_s,
        o.poses.len(),
        o.shots.len()
    );
    assert!(o.real_time_factor > 1.0);
}

#[test]
fn a_run_is_recorded_as_evidence() {
    let text = open_field_scene(6.0);
    let dir = std::env::temp_dir().join(format!("skybench-e2e-record-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("dir");
    let scene_path = dir.join("scene.toml");
    std::fs::write(&scene_path, &text).expect("scene");
    let cfg = RunConfig {
        raw_log: true,
        ..lockstep("--mode turn --t1 1 --t2 2")
    };
    let s = scene(&text);
    let o = run(&s, &cfg).expect("run");
    assert!(!o.mavlink_raw.is_empty() && !o.fsw_output.is_empty());
    let mcap = dir.join("run.mcap");
    skybench_harness::runner::record::write_evidence(&mcap, &scene_path, &s, &o).expect("record");
    let ev = skybench_harness::evidence::read_evidence(&mcap).expect("read");
    assert_eq!(ev.poses.len(), o.poses.len());
    assert_eq!(ev.truth.len(), o.shots.len());
    assert!(ev.attachments.contains_key("scene.toml"));
    let _ = std::fs::remove_dir_all(dir);
}

/// A flight software that closes its RS400 port and opens it again: the bench keeps
/// flying, counts the frames nobody read as dropped and the reopening as a reconnect, and
/// the FSW reads frames again afterwards.
#[test]
fn a_flight_software_that_closes_and_reopens_the_line_is_served_again() {
    let s = scene(&open_field_scene(8.0));
    let cfg = RunConfig {
        raw_log: true,
        ..lockstep("--mode reopen --t1 2 --t2 2")
    };
    let o = run(&s, &cfg).expect("run");
    assert_eq!(o.reason, EndReason::Duration, "{o:#?}");
    assert!(o.device_stats.reconnects >= 1, "{:?}", o.device_stats);
    // 20 Hz for the 2 s it was closed: about 40 frames of 15 bytes went nowhere. At least
    // half: on a loaded machine the pty shows the close to the pump a few frames late (the
    // kernel still buffers those), which once left fewer than 400 bytes counted.
    assert!(o.device_stats.bytes_dropped >= 300, "{:?}", o.device_stats);
    let log: Vec<&str> = o.fsw_output.iter().map(|l| l.text.as_str()).collect();
    let reopened = log
        .iter()
        .position(|l| l.contains("reopened the rs400 line"))
        .expect("the FSW reopened its port");
    // After reopening, the FSW's periodic line reports frames read on the new port.
    let frames_after = log.iter().skip(reopened + 1).find_map(|l| {
        let rest = l.split("frames=").nth(1)?;
        rest.split_whitespace().next()?.parse::<u64>().ok()
    });
    assert!(frames_after.is_some_and(|n| n > 0), "{log:#?}");
}

/// An FSW that reads its RS400 port as bytes arrive (a reader thread polling every
/// millisecond) races the bench's wait for delivery before each state (the wait looks
/// for the bytes in the pty's input queue, which the reader empties). The run must
/// still complete with every frame delivered and none dropped; a wait that loses the
/// race only times out (and after a few misses in a row the bench stops waiting).
#[test]
fn an_eagerly_reading_flight_software_gets_every_frame_in_lockstep() {
    let s = scene(&open_field_scene(20.0));
    let o = run(&s, &lockstep("--mode follow-mission --eager-serial")).expect("run");
    assert!(!o.reason.is_failure(), "{:?}", o.reason);
    // 20 s at 20 Hz: every frame reached the line, none dropped.
    assert!(o.device_stats.frames_sent >= 399, "{:?}", o.device_stats);
    assert_eq!(o.device_stats.bytes_dropped, 0, "{:?}", o.device_stats);
    println!(
        "eager reader: {} ticks in {:.3} s wall (RTF {:.0}×)",
        o.poses.len(),
        o.wall_time_s,
        o.real_time_factor
    );
}

/// The report's top view keeps every beam with a return and thins the misses to at
/// most `MAX_MISS_BEAMS`, saying so in its title (a 200 Hz minute is 12 000 beams).
#[test]
fn the_report_top_view_thins_misses_but_keeps_every_return() {
    use skybench_harness::report::{MAX_MISS_BEAMS, load_run, top_view};
    // North at 15 m/s towards a tower 800 m ahead: 360 m range reaches it after ~29 s,
    // so about 580 shots miss and the last ~200 return.
    let text = r#"
name = "thin"
seed = 3
duration_s = 40
[vehicle]
position_m = [0, 0, -50]
heading_deg = 0
[sensor]
rate_hz = 20
[[obstacles]]
name = "tower"
reflectivity = 0.9
cylinder = { radius_m = 10, height_m = 100 }
position_m = [800, 0, -50]
[[mission.waypoints]]
position_m = [700, 0, -50]
"#;
    let dir = std::env::temp_dir().join(format!("skybench-e2e-thin-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("dir");
    let scene_path = dir.join("scene.toml");
    std::fs::write(&scene_path, text).expect("scene");
    let s = scene(text);
    let o = run(
        &s,
        &RunConfig {
            raw_log: true,
            ..lockstep("--mode follow-mission")
        },
    )
    .expect("run");
    let mcap = dir.join("run.mcap");
    skybench_harness::runner::record::write_evidence(&mcap, &scene_path, &s, &o).expect("record");
    let view = top_view(&load_run(&mcap).expect("load"));
    let returns = o.shots.iter().filter(|s| s.range_m.is_some()).count();
    let misses = o.shots.len() - returns;
    assert!(
        misses > MAX_MISS_BEAMS && returns > 0,
        "{misses} misses, {returns} returns"
    );
    let drawn_hits = view.beams.iter().filter(|b| b.hit).count();
    let drawn_misses = view.beams.len() - drawn_hits;
    assert_eq!(drawn_hits, returns);
    assert!(
        (MAX_MISS_BEAMS / 2..=MAX_MISS_BEAMS).contains(&drawn_misses),
        "{drawn_misses}"
    );
    assert!(
        view.title.contains(&format!("of {misses} misses drawn")),
        "{}",
        view.title
    );
    let _ = std::fs::remove_dir_all(dir);
}
