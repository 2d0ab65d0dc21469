//! Evidence written by `skybench run --record`: read back with the `mcap` crate's reader,
//! re-scored by `skybench score` to the same verdict, and finalised when the run is stopped
//! with SIGINT.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use skybench_harness::evidence::read_evidence;

use crate::common;

use common::{SKYBENCH, fsw_cmd};

/// A fresh directory of this file's own, with the `meshes/` the scene refers to.
fn temp_dir(name: &str) -> PathBuf {
    let d = common::temp_dir("evrun", name);
    std::fs::create_dir_all(d.join("meshes")).expect("temp dir");
    d
}

/// A short mission past a box and a mesh obstacle (the mesh must travel as an attachment).
fn scene_text(duration_s: u32) -> String {
    format!(
        r#"
name = "evidence-run"
seed = 7
duration_s = {duration_s}
[vehicle]
position_m = [0, 0, -50]
heading_deg = 0
[[obstacles]]
name = "block"
reflectivity = 0.5
box = {{ size_m = [10, 10, 100] }}
position_m = [150, 40, -50]
[[obstacles]]
name = "shed"
reflectivity = 0.5
mesh = {{ file = "meshes/shed.obj", scale = 1, z_up = true }}
position_m = [100, -60, 0]
[[mission.waypoints]]
position_m = [200, 0, -50]
[[mission.waypoints]]
position_m = [400, 0, -50]
"#
    )
}

const SHED_OBJ: &str = "v 0 0 0\nv 10 0 0\nv 10 10 0\nv 0 10 0\nv 0 0 60\nv 10 0 60\nv 10 10 60\nv 0 10 60\n\
f 1 2 3\nf 1 3 4\nf 5 7 6\nf 5 8 7\nf 1 5 6\nf 1 6 2\nf 2 6 7\nf 2 7 3\nf 3 7 8\nf 3 8 4\nf 4 8 5\nf 4 5 1\n";

fn write_scene(dir: &Path, duration_s: u32) -> PathBuf {
    std::fs::write(dir.join("meshes/shed.obj"), SHED_OBJ).expect("mesh");
    let p = dir.join("scene.toml");
    std::fs::write(&p, scene_text(duration_s)).expect("scene");
    p
}

/// Every message, through the `mcap` crate's own linear reader.
fn mcap_topics(path: &Path) -> std::collections::BTreeMap<String, usize> {
    let bytes = std::fs::read(path).expect("read mcap");
    let mut topics = std::collections::BTreeMap::new();
    for m in mcap::MessageStream::new(&bytes).expect("mcap stream") {
        let m = m.expect("mcap message");
        *topics.entry(m.channel.topic.clone()).or_default() += 1;
    }
    topics
}

#[test]
fn a_recorded_run_reads_back_with_mcap_and_rescores_to_the_same_verdict() {
    let dir = temp_dir("roundtrip");
    let scene = write_scene(&dir, 40);
    let rec = dir.join("run.mcap");
    let out = Command::new(SKYBENCH)
        .arg("run")
        .arg(&scene)
        .args(["--fsw", &fsw_cmd(), "--record"])
        .arg(&rec)
        .output()
        .expect("skybench run");
    let text = String::from_utf8_lossy(&out.stdout).into_owned();
    assert!(text.contains("verdict"), "{text}");

    let topics = mcap_topics(&rec);
    for t in [
        "/tf",
        "/vehicle/pose",
        "/scene",
        "/sensor/truth",
        "/sensor/beam",
        "/rs400/raw",
        "/rs400/frames",
        "/mavlink/in",
        "/mavlink/out",
        "/score/clearance",
        "/score/verdict",
        "/log",
    ] {
        assert!(
            topics.get(t).is_some_and(|&n| n > 0),
            "no {t} in {topics:?}"
        );
    }
    assert_eq!(topics.get("/score/verdict"), Some(&1));

    let ev = read_evidence(&rec).expect("read_evidence");
    assert!(!ev.truncated);
    assert!(
        ev.attachments.contains_key("scene.toml"),
        "{:?}",
        ev.attachments.keys()
    );
    assert!(
        ev.attachments.contains_key("meshes/shed.obj"),
        "{:?}",
        ev.attachments.keys()
    );
    let run = ev.run.as_ref().expect("run metadata");
    assert_eq!(run.seed, 7);
    // The clock asked for (the default); what was used is the `skybench.clock` record.
    assert_eq!(run.clock_mode, "auto");
    assert!(!run.fsw_command.is_empty());
    // Every frame on the RS400 line was decoded back.
    assert_eq!(
        ev.frames.len() as u64,
        ev.truth.iter().filter(|_| true).count() as u64
    );

    let score = Command::new(SKYBENCH)
        .arg("score")
        .arg(&rec)
        .output()
        .expect("skybench score");
    let stext = String::from_utf8_lossy(&score.stdout).into_owned();
    assert_eq!(
        score.status.code(),
        Some(0),
        "{stext}{}",
        String::from_utf8_lossy(&score.stderr)
    );
    assert!(stext.contains("MATCH"), "{stext}");

    // A damaged scene attachment no longer matches: the reader refuses the file (exit 2).
    let mut bytes = std::fs::read(&rec).expect("read");
    let at = bytes
        .windows(14)
        .position(|w| w == b"name = \"eviden")
        .expect("scene text in the file");
    if let Some(b) = bytes.get_mut(at + 8) {
        *b = b'E';
    }
    let bad = dir.join("tampered.mcap");
    std::fs::write(&bad, &bytes).expect("write");
    let code = Command::new(SKYBENCH)
        .arg("score")
        .arg(&bad)
        .output()
        .expect("score")
        .status
        .code();
    assert_eq!(code, Some(2));

    let report = dir.join("report");
    let r = Command::new(SKYBENCH)
        .arg("report")
        .arg(&rec)
        .arg("-o")
        .arg(&report)
        .output()
        .expect("skybench report");
    assert_eq!(
        r.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&r.stderr)
    );
    for f in ["top", "clearance", "safety-time", "ranges"] {
        for ext in ["svg", "png"] {
            let p = report.join(format!("{f}.{ext}"));
            assert!(
                std::fs::metadata(&p).is_ok_and(|m| m.len() > 1000),
                "{}",
                p.display()
            );
        }
    }
}

/// A 10 × 10 × 60 m block as glTF with its buffer in a separate `.bin` (the usual export
/// form): the JSON and the buffer's bytes.
fn block_gltf_with_bin(bin_name: &str) -> (String, Vec<u8>) {
    let mut bin = Vec::new();
    for z in [0f32, 60.0] {
        for (x, y) in [(0f32, 0f32), (10.0, 0.0), (10.0, 10.0), (0.0, 10.0)] {
            // glTF is y-up: the block's height goes along y.
            for c in [x, z, y] {
                bin.extend_from_slice(&c.to_le_bytes());
            }
        }
    }
    let faces: [u16; 36] = [
        0, 2, 1, 0, 3, 2, 4, 5, 6, 4, 6, 7, 0, 1, 5, 0, 5, 4, 1, 2, 6, 1, 6, 5, 2, 3, 7, 2, 7, 6,
        3, 0, 4, 3, 4, 7,
    ];
    for i in faces {
        bin.extend_from_slice(&i.to_le_bytes());
    }
    let json = format!(
        r#"{{"asset":{{"version":"2.0"}},"scene":0,"scenes":[{{"nodes":[0]}}],"nodes":[{{"mesh":0}}],
"meshes":[{{"primitives":[{{"attributes":{{"POSITION":0}},"indices":1,"mode":4}}]}}],
"buffers":[{{"byteLength":{len},"uri":"{bin_name}"}}],
"bufferViews":[{{"buffer":0,"byteOffset":0,"byteLength":96}},{{"buffer":0,"byteOffset":96,"byteLength":72}}],
"accessors":[{{"bufferView":0,"componentType":5126,"count":8,"type":"VEC3","min":[0,0,0],"max":[10,60,10]}},
{{"bufferView":1,"componentType":5123,"count":36,"type":"SCALAR"}}]}}"#,
        len = bin.len()
    );
    (json, bin)
}

/// A scene whose mesh is a glTF with an external `.bin` buffer: the evidence attaches the
/// buffer next to the glTF, and `skybench score` rebuilds the mesh from the attachments
/// alone (the originals are deleted first) to the recorded verdict. On main the buffer was
/// not attached and re-scoring failed with `cannot load its buffers`.
#[test]
fn a_gltf_with_an_external_buffer_travels_in_the_evidence_and_rescores() {
    let dir = temp_dir("gltf-bin");
    let (json, bin) = block_gltf_with_bin("shed%20data.bin");
    std::fs::write(dir.join("meshes/shed.gltf"), json).expect("gltf");
    std::fs::write(dir.join("meshes/shed data.bin"), bin).expect("bin");
    let scene = dir.join("scene.toml");
    std::fs::write(
        &scene,
        scene_text(30).replace("meshes/shed.obj", "meshes/shed.gltf"),
    )
    .expect("scene");
    let rec = dir.join("run.mcap");
    let out = Command::new(SKYBENCH)
        .arg("run")
        .arg(&scene)
        .args(["--fsw", &fsw_cmd(), "--record"])
        .arg(&rec)
        .output()
        .expect("skybench run");
    assert!(
        rec.is_file(),
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    let ev = read_evidence(&rec).expect("read_evidence");
    let names: Vec<&String> = ev.attachments.keys().collect();
    assert!(
        ev.attachments.contains_key("meshes/shed.gltf")
            && ev.attachments.contains_key("meshes/shed data.bin"),
        "{names:?}"
    );
    // Only the evidence is left: re-scoring must not read the originals.
    std::fs::remove_dir_all(dir.join("meshes")).expect("remove meshes");
    let score = Command::new(SKYBENCH)
        .arg("score")
        .arg(&rec)
        .output()
        .expect("skybench score");
    let stext = String::from_utf8_lossy(&score.stdout).into_owned();
    assert_eq!(
        score.status.code(),
        Some(0),
        "{stext}{}",
        String::from_utf8_lossy(&score.stderr)
    );
    assert!(stext.contains("MATCH"), "{stext}");
}

#[test]
fn sigint_mid_run_leaves_a_finalised_readable_file() {
    let dir = temp_dir("sigint");
    let scene = write_scene(&dir, 60);
    let rec = dir.join("interrupted.mcap");
    let mut child = Command::new(SKYBENCH)
        .arg("run")
        .arg(&scene)
        .args(["--clock", "realtime", "--fsw", &fsw_cmd(), "--record"])
        .arg(&rec)
        .stdout(std::process::Stdio::piped())
        .spawn()
        .expect("spawn skybench run");
    std::thread::sleep(Duration::from_millis(2500));
    let pid = nix::unistd::Pid::from_raw(i32::try_from(child.id()).expect("pid"));
    nix::sys::signal::kill(pid, nix::sys::signal::Signal::SIGINT).expect("SIGINT");
    let t0 = Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait().expect("wait") {
            break s;
        }
        assert!(
            t0.elapsed() < Duration::from_secs(20),
            "run did not stop on SIGINT"
        );
        std::thread::sleep(Duration::from_millis(50));
    };
    assert_eq!(status.code(), Some(130));
    let ev = read_evidence(&rec).expect("read_evidence after SIGINT");
    assert!(!ev.truncated, "{:?}", ev.stop_reason);
    assert!(ev.poses.len() > 20, "{} poses", ev.poses.len());
    let verdict = ev.verdict.as_ref().expect("verdict record");
    assert_eq!(verdict["end_reason"], "interrupted");
    // The mcap crate reads it whole too.
    assert!(mcap_topics(&rec).contains_key("/score/verdict"));
}

/// `--faults PRESET` and `--fault KEY=VALUE` switch faults on from the command line: the
/// run injects them, the evidence names the overrides and holds every fault; a bad
/// setting stops `run` and `suite` with exit 2 and names itself.
#[test]
fn fault_overrides_on_the_command_line_are_injected_and_recorded() {
    let dir = temp_dir("faults");
    let scene = write_scene(&dir, 6);
    let mcap = dir.join("faulted.mcap");
    let out = Command::new(SKYBENCH)
        .arg("run")
        .arg(&scene)
        .args(["--fsw", &fsw_cmd(), "--faults", "default-mix"])
        .args(["--fault", "sensor.dropout_probability=0.2"])
        .args(["--fault", "sensor.silence={from_s=2, duration_s=1}"])
        .arg("--record")
        .arg(&mcap)
        .output()
        .expect("run");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("faults:"), "{stdout}");
    let ev = read_evidence(&mcap).expect("read");
    let kinds: Vec<&str> = ev
        .faults
        .iter()
        .filter_map(|f| f.value["kind"].as_str())
        .collect();
    // One silence window, and dropouts at about 20 % of 60 shots (10 Hz for 6 s).
    assert_eq!(kinds.iter().filter(|k| **k == "SensorSilence").count(), 1);
    let dropouts = kinds.iter().filter(|k| **k == "SensorDropout").count();
    assert!(
        (4..=20).contains(&dropouts),
        "{dropouts} dropouts: {kinds:?}"
    );
    assert!(
        kinds.contains(&"GnssError"),
        "the preset's GNSS noise: {kinds:?}"
    );
    let meta = ev.run.as_ref().expect("run metadata");
    let overrides = meta.extra.get("fault_overrides").expect("overrides named");
    assert!(
        overrides.contains("preset=default-mix") && overrides.contains("dropout_probability=0.2"),
        "{overrides}"
    );

    for cmd in ["run", "suite"] {
        let out = Command::new(SKYBENCH)
            .arg(cmd)
            .arg(&scene)
            .args(["--fsw", &fsw_cmd(), "--fault", "line.drop_probability=1.5"])
            .output()
            .expect("run");
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{cmd}: {stderr}");
        assert!(
            stderr.contains("--fault:1:") && stderr.contains("faults.line.drop_probability"),
            "{cmd}: {stderr}"
        );
    }
    let _ = std::fs::remove_dir_all(dir);
}
