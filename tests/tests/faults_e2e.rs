//! Fault injection end to end: each fault family visible on the wire or in
//! the state when enabled and absent when disabled; impossible setpoints from
//! the flight software rejected or clamped, and named in the outcome.

use skybench::faults::FaultKind;
use skybench::wire::Direction;
use skybench_e2e::{open_field_scene, tower_ahead_scene};
use skybench_harness::runner::{EndReason, RunConfig, RunOutcome, run};

use crate::support::{scene_text as scene, test_fsw};

fn cfg(args: &str) -> RunConfig {
    RunConfig {
        fsw: Some(test_fsw(args)),
        raw_log: true,
        ..RunConfig::default()
    }
}

/// A short open-field run with `faults` appended to the scene.
fn fly(faults: &str, args: &str) -> RunOutcome {
    let text = format!("{}\n{faults}", open_field_scene(6.0));
    run(&scene(&text), &cfg(args)).expect("run")
}

fn to_fsw(o: &RunOutcome) -> Vec<u8> {
    o.rs400_raw
        .iter()
        .filter(|c| c.direction == Direction::ToFsw)
        .flat_map(|c| c.bytes.iter().copied())
        .collect()
}

fn kinds(o: &RunOutcome, k: FaultKind) -> usize {
    o.faults.iter().filter(|e| e.kind == k).count()
}

/// A number after `key` in a Debug string.
fn field(s: &str, key: &str) -> Option<f64> {
    let i = s.find(key)? + key.len();
    let rest = s.get(i..)?;
    let end = rest.find([',', ' ', '}']).unwrap_or(rest.len());
    rest.get(..end)?.parse().ok()
}

#[test]
fn no_faults_no_events_and_sensor_silence_removes_frames() {
    let base = fly("", "");
    assert!(base.faults.is_empty() && base.active_faults.is_empty());
    let silent = fly("[faults.sensor.silence]\nfrom_s = 1\nduration_s = 2\n", "");
    assert_eq!(silent.active_faults, ["sensor"]);
    assert_eq!(kinds(&silent, FaultKind::SensorSilence), 1);
    // 20 Hz for 2 s: 40 frames fewer on the wire.
    assert_eq!(
        base.device_stats.frames_sent - silent.device_stats.frames_sent,
        40,
        "{:?} {:?}",
        base.device_stats,
        silent.device_stats
    );
}

#[test]
fn line_bit_flips_reach_the_wire() {
    let base = fly("", "");
    let flipped = fly("[faults.line]\nbit_flip_probability = 0.05\n", "");
    let (a, b) = (to_fsw(&base), to_fsw(&flipped));
    assert_eq!(a.len(), b.len(), "bit flips keep the length");
    let bits: u32 = a.iter().zip(&b).map(|(x, y)| (x ^ y).count_ones()).sum();
    assert!(bits > 0, "no bit changed on the wire");
    let per_byte = bits as f64 / a.len() as f64;
    assert!((per_byte - 0.05).abs() < 0.02, "{per_byte}");
    assert!(kinds(&flipped, FaultKind::LineBitFlip) > 0);
}

#[test]
fn line_disconnect_silences_the_wire_in_its_window() {
    let cut = fly("[faults.line.disconnect]\nfrom_s = 2\nduration_s = 1\n", "");
    let in_window = cut
        .rs400_raw
        .iter()
        .filter(|c| c.direction == Direction::ToFsw)
        .filter(|c| (2_000_000..3_000_000).contains(&c.t_us))
        .count();
    assert_eq!(in_window, 0);
    assert_eq!(kinds(&cut, FaultKind::LineDisconnect), 20);
}

#[test]
fn gnss_bias_reaches_the_state_sent_to_the_fsw() {
    let check = |o: &RunOutcome| -> Vec<f64> {
        o.mavlink_raw
            .iter()
            .filter(|r| r.name == "LOCAL_POSITION_NED")
            .filter_map(|r| {
                let ms = field(&r.decoded, "time_boot_ms: ")? as u64;
                let x = field(&r.decoded, " x: ")?;
                let truth = o.poses.iter().find(|(t, _)| *t == ms * 1000)?.1.position[0];
                Some(x - truth)
            })
            .collect()
    };
    let base = check(&fly("", ""));
    assert!(base.len() > 100);
    assert!(base.iter().all(|d| d.abs() < 0.01), "{base:?}");
    let biased = check(&fly("[faults.gnss]\nbias_m = [5, 0, 0]\n", ""));
    assert!(biased.len() > 100);
    assert!(biased.iter().all(|d| (d - 5.0).abs() < 0.01), "{biased:?}");
}

#[test]
fn mavlink_loss_drops_state_messages() {
    let base = fly("", "");
    let lossy = fly("[faults.mavlink]\nloss_probability = 0.2\n", "");
    let out = |o: &RunOutcome| {
        o.link_stats
            .as_ref()
            .and_then(|l| l.messages_out.get("LOCAL_POSITION_NED").copied())
            .unwrap_or(0)
    };
    let lost = kinds(&lossy, FaultKind::MavlinkLoss);
    assert!(lost > 20, "{lost}");
    assert!(
        out(&lossy) < out(&base),
        "{} vs {}",
        out(&lossy),
        out(&base)
    );
    assert_eq!(
        lossy.reason,
        EndReason::Duration,
        "the run survives the loss"
    );
}

#[test]
fn nan_setpoints_are_rejected_counted_and_named() {
    let o = fly("", "--mode nan-setpoints --t1 1");
    let l = o.link_stats.as_ref().expect("link");
    assert!(l.setpoints_rejected > 100, "{l:?}");
    assert_eq!(l.setpoints_accepted, 0);
    let why = format!("{l:?}");
    assert!(why.contains("NaN") || why.contains("not finite"), "{why}");
    assert_eq!(o.offboard_time_s, 0.0, "the mission keeps flying");
    assert!(!o.reason.is_failure(), "{:?}", o.reason);
}

#[test]
fn wild_yaw_rate_is_clamped_to_the_airframe_limit() {
    // 170 °/s asked, 18 °/s flown (P 200 limit).
    let o = fly("", "--mode wild-setpoints --t1 1 --rate-dps 170");
    let l = o.link_stats.as_ref().expect("link");
    assert!(l.setpoints_accepted > 100, "{l:?}");
    let h = |t: u64| {
        o.poses
            .iter()
            .find(|(us, _)| *us >= t)
            .map(|(_, p)| p.heading_deg)
            .expect("pose")
    };
    let turned = (h(5_000_000) - h(3_000_000) + 540.0).rem_euclid(360.0) - 180.0;
    assert!((turned / 2.0 - 18.0).abs() < 0.5, "{turned}");
}

#[test]
fn a_fsw_that_cannot_cope_fails_with_the_fault_named() {
    // The test FSW never avoids: with the sensor blinded it hits the tower, and the
    // outcome names the active faults beside the end reason.
    let text = format!(
        "{}\n[faults]\npreset = \"default-mix\"\n[faults.sensor.silence]\nfrom_s = 0\nduration_s = 60\n",
        tower_ahead_scene()
    );
    let o = run(&scene(&text), &cfg("--mode straight")).expect("run");
    assert_eq!(o.reason, EndReason::Collision);
    assert!(o.reason.is_failure());
    assert_eq!(
        o.active_faults,
        ["preset default-mix", "sensor", "mavlink", "gnss"]
    );
    assert!(kinds(&o, FaultKind::SensorSilence) == 1);
    assert_eq!(o.device_stats.frames_sent, 0);
}

#[test]
fn shipped_fault_scenes_load_with_their_faults() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenes/faults");
    let mix = skybench::scene::load_file(&dir.join("fig14-default-mix.toml")).expect("fig14");
    assert_eq!(mix.faults, skybench::scene::default_mix());
    let drop = skybench::scene::load_file(&dir.join("fig15-dropouts.toml")).expect("fig15");
    assert_eq!(drop.faults.sensor.dropout_probability, 0.1);
    assert_eq!(drop.faults.sensor.dropout_burst, 3);
}

/// Every injected fault reaches the evidence with its time: `/faults` records (kind,
/// family, detail) and a `fault` line on `/log`, both when streamed during the run and
/// when written after it; `skybench report` draws them as a timeline.
#[test]
fn faults_are_recorded_in_the_evidence_with_their_time() {
    use skybench_harness::evidence::read_evidence;
    use skybench_harness::runner::{record, run_observed};
    let faults = "[faults]\npreset = \"default-mix\"\n[faults.line]\nbit_flip_probability = 0.01\n";
    let text = format!("{}\n{faults}", open_field_scene(6.0));
    let dir = std::env::temp_dir().join(format!("skybench-e2e-faults-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("dir");
    let scene_path = dir.join("scene.toml");
    std::fs::write(&scene_path, &text).expect("scene");
    let s = scene(&text);
    let streamed = dir.join("streamed.mcap");
    let mut recorder = record::StreamRecorder::create(
        &streamed,
        &scene_path,
        &s,
        skybench_harness::runner::ClockChoice::Lockstep,
        None,
        Default::default(),
        None,
    )
    .expect("recorder");
    let o = run_observed(&s, &cfg(""), &mut recorder).expect("run");
    let judged = record::judge(&s, &o);
    recorder.finish(&o, &judged).expect("finish");
    let after = dir.join("after.mcap");
    record::write_evidence(&after, &scene_path, &s, &o).expect("record");
    let families: std::collections::BTreeSet<&str> =
        o.faults.iter().map(|f| f.kind.family()).collect();
    assert!(
        families.contains("sensor") && families.contains("line") && families.contains("gnss"),
        "families injected: {families:?}"
    );
    for path in [&streamed, &after] {
        let ev = read_evidence(path).expect("read");
        assert_eq!(ev.faults.len(), o.faults.len(), "{}", path.display());
        for (rec, f) in ev.faults.iter().zip(&o.faults) {
            assert_eq!(rec.t_us, f.t_us, "{}", path.display());
            assert_eq!(rec.value["kind"], format!("{:?}", f.kind));
            assert_eq!(rec.value["family"], f.kind.family());
            assert_eq!(rec.value["detail"], f.detail.as_str());
            assert!((rec.value["t_s"].as_f64().unwrap() - f.t_us as f64 * 1e-6).abs() < 1e-9);
        }
        let logged = ev.logs.iter().filter(|l| l.source == "fault").count();
        assert_eq!(logged, o.faults.len(), "{}", path.display());
    }
    let report = dir.join("report");
    let loaded = skybench_harness::report::load_run(&streamed).expect("load");
    let files = skybench_harness::report::draw_report(&loaded, &report).expect("report");
    assert!(
        files.files.iter().any(|f| f.ends_with("faults.svg")),
        "{:?}",
        files.files
    );
    let _ = std::fs::remove_dir_all(dir);
}

/// In realtime the paced line thread applies the line faults too: flipped bits reach the
/// wire, the disconnect window carries nothing, latency holds every frame back, and the
/// events come back to the outcome.
#[test]
fn line_faults_apply_in_realtime_too() {
    let faults = "[faults.line]\nbit_flip_probability = 0.05\nlatency_ms = 40\n\
                  disconnect = { from_s = 1, duration_s = 1 }\n";
    let text = format!("{}\n{faults}", open_field_scene(3.0));
    let cfg = RunConfig {
        clock: skybench_harness::runner::ClockChoice::Realtime,
        ..cfg("")
    };
    let o = run(&scene(&text), &cfg).expect("run");
    assert_eq!(o.reason, EndReason::Duration, "{:?}", o.reason);
    assert!(kinds(&o, FaultKind::LineBitFlip) > 0);
    assert_eq!(kinds(&o, FaultKind::LineLatency), 1);
    // 20 Hz for the 1 s window (one frame more or less at the window's edges).
    let lost = kinds(&o, FaultKind::LineDisconnect);
    assert!(
        (19..=21).contains(&lost),
        "{lost} frames lost to the disconnect"
    );
    let to_fsw: Vec<_> = o
        .rs400_raw
        .iter()
        .filter(|c| c.direction == Direction::ToFsw)
        .collect();
    assert!(!to_fsw.is_empty());
    // Latency: nothing leaves before 40 ms; the window (plus the held-back tail) is empty.
    assert!(
        to_fsw.iter().all(|c| c.t_us >= 40_000),
        "a frame left early"
    );
    let in_window = to_fsw
        .iter()
        .filter(|c| (1_100_000..2_000_000).contains(&c.t_us))
        .count();
    assert_eq!(in_window, 0, "bytes on a disconnected line");
    // Flipped bits show as bytes no RS400 frame contains.
    let frame_bytes = b"DIST:0123456789.-M\r\nER";
    let odd = to_fsw
        .iter()
        .flat_map(|c| c.bytes.iter())
        .filter(|b| !frame_bytes.contains(b))
        .count();
    assert!(odd > 0, "no faulted byte on the wire");
}
