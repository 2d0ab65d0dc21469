//! Fuzz entry points for skybench's untrusted-input parsers, shared by the
//! libFuzzer targets (`fuzz_targets/*.rs`) and by the corpus replay test
//! `harness/tests/fuzz_corpus.rs`, which includes this file with `#[path]` so
//! that `cargo test` replays every seed through exactly the same code.
//!
//! Each function must never panic on any input; where a cheap property holds
//! for every input (chunking does not change a streaming parser's output,
//! every frame the device sends decodes, an accepted scene or mesh is finite)
//! it asserts it, so the fuzzer finds wrong answers as well as crashes.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use skybench::link::{LinkConfig, LinkEvent, SigningKey, VehicleLink, VehicleTelemetry};
use skybench::mesh::MeshSource;
use skybench::rs400::HostParser;
use skybench::rs400::{Decoder, Profile, Reading, Rs400Device};
use skybench::scene::Vec3;
use skybench_saa::fly::rs400::Rs400Parser;

/// The directory relative scene paths resolve against while fuzzing: the bench's
/// test data (meshes, terrain CSV), so seeds can name real files.
pub fn scene_base_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../bench/tests/data")
}

/// Splits `data` into chunks whose sizes come from `pattern` (1 + b % 31 per
/// pattern byte, cycled), so one input exercises many read boundaries.
fn chunks<'a>(data: &'a [u8], pattern: &[u8]) -> Vec<&'a [u8]> {
    let mut out = Vec::new();
    let mut rest = data;
    let mut i = 0usize;
    while !rest.is_empty() {
        let step = pattern
            .get(i % pattern.len().max(1))
            .map_or(1, |b| 1 + usize::from(b % 31));
        let (head, tail) = rest.split_at(step.min(rest.len()));
        out.push(head);
        rest = tail;
        i += 1;
    }
    out
}

/// `skybench::scene::load_str` on the input as UTF-8 text (non-UTF-8 input is
/// lossily converted, so byte-level mutations still reach the TOML parser).
pub fn scene(data: &[u8]) {
    let text = String::from_utf8_lossy(data);
    let base = scene_base_dir();
    match skybench::scene::load_str(&text, "fuzz.toml", &base) {
        Ok(s) => {
            assert!(s.duration_s.is_finite() && s.duration_s > 0.0);
            assert!(!s.name.is_empty());
            let (lo, hi) = s.vehicle.airspeed_range_mps;
            assert!(lo > 0.0 && lo <= hi && (lo..=hi).contains(&s.vehicle.airspeed_mps));
            assert!(s.vehicle.position.iter().all(|c| c.is_finite()));
            assert!(s.sensor.rate_hz.is_finite() && s.sensor.sub_rays >= 1);
        }
        Err(e) => {
            let shown = e.to_string();
            assert!(!shown.is_empty());
            if let Some((line, col)) = e.location() {
                // A location must point into the text (or just past its end).
                assert!(line >= 1 && col >= 1);
                assert!(
                    line <= text.lines().count() + 1,
                    "line {line} beyond the text: {shown}"
                );
            }
        }
    }
}

/// Mesh formats the `mesh` target can write, chosen by the input's first byte.
const MESH_EXTS: [&str; 4] = ["obj", "stl", "glb", "gltf"];

/// `skybench::mesh::load` on the input written to a temporary file; the first
/// byte picks the extension (OBJ, STL, GLB, glTF), the rest is the file.
pub fn mesh(data: &[u8]) {
    let Some((&sel, body)) = data.split_first() else {
        return;
    };
    let ext = MESH_EXTS[usize::from(sel) % MESH_EXTS.len()];
    let dir = std::env::temp_dir().join(format!("skybench-fuzz-mesh-{}", std::process::id()));
    if std::fs::create_dir_all(&dir).is_err() {
        return;
    }
    let path = dir.join(format!("input.{ext}"));
    if std::fs::write(&path, body).is_err() {
        return;
    }
    let src = MeshSource {
        path,
        scale: Vec3::new(1.0, 1.0, 1.0),
        z_up: sel & 0x80 != 0,
    };
    if let Ok(m) = skybench::mesh::load(&src) {
        assert!(!m.triangles.is_empty());
        assert!(m.vertices.iter().flatten().all(|c| c.is_finite()));
        let n = m.vertices.len();
        assert!(m.triangles.iter().flatten().all(|&k| (k as usize) < n));
    }
}

/// `skybench::mesh::load` on a mesh **and the file it refers to**: the grammar the `mesh`
/// target cannot reach (glTF external buffers, OBJ material libraries, sparse accessors
/// over a real buffer, node graphs). Byte 0 picks the extension as in [`mesh`], bytes 1–2
/// (little endian) the length of the mesh file; the rest is the companion file, written as
/// both `buf.bin` (a glTF's `"uri":"buf.bin"`) and `mat.mtl` (an OBJ's `mtllib mat.mtl`).
/// Same properties as [`mesh`]; `referenced_files` must agree with the load.
pub fn mesh_with_files(data: &[u8]) {
    let Some((&sel, rest)) = data.split_first() else {
        return;
    };
    let Some((len, rest)) = rest.split_first_chunk::<2>() else {
        return;
    };
    let len = usize::from(u16::from_le_bytes(*len)).min(rest.len());
    let (body, companion) = rest.split_at(len);
    let ext = MESH_EXTS[usize::from(sel) % MESH_EXTS.len()];
    let dir = std::env::temp_dir().join(format!("skybench-fuzz-meshf-{}", std::process::id()));
    if std::fs::create_dir_all(&dir).is_err() {
        return;
    }
    let path = dir.join(format!("input.{ext}"));
    let ok = std::fs::write(&path, body).is_ok()
        && std::fs::write(dir.join("buf.bin"), companion).is_ok()
        && std::fs::write(dir.join("mat.mtl"), companion).is_ok();
    if !ok {
        return;
    }
    let src = MeshSource {
        path,
        scale: Vec3::new(1.0, 1.0, 1.0),
        z_up: sel & 0x80 != 0,
    };
    if let Ok(m) = skybench::mesh::load(&src) {
        assert!(!m.triangles.is_empty());
        assert!(m.vertices.iter().flatten().all(|c| c.is_finite()));
        let n = m.vertices.len();
        assert!(m.triangles.iter().flatten().all(|&k| (k as usize) < n));
        // A mesh that loads names only files inside its directory.
        let files = skybench::mesh::referenced_files(&src).expect("a loaded mesh re-parses");
        assert!(files.iter().all(|f| f.starts_with(&dir)), "{files:?}");
    }
}

/// The built-in profile, parsed once (parsing it per input would dominate the run time).
fn builtin() -> &'static Profile {
    static P: OnceLock<Profile> = OnceLock::new();
    P.get_or_init(Profile::builtin)
}

/// Decodes `frame` alone with a fresh decoder: it must be exactly one reading.
fn decodes_alone(profile: &Profile, frame: &[u8]) -> Reading {
    let got = Decoder::new(profile).feed(frame);
    assert_eq!(
        got.len(),
        1,
        "frame {:?} decoded to {got:?}",
        String::from_utf8_lossy(frame)
    );
    got[0]
}

/// Drives an [`Rs400Device`] with `host` bytes in chunks, a measurement between
/// chunks, and checks every byte the device sends decodes with its own profile.
fn drive_device(profile: &Profile, host: &[u8]) {
    let rate = profile.device.rate_min_hz;
    let Ok(mut dev) = Rs400Device::new(profile, rate) else {
        return;
    };
    let mut now_us = 0u64;
    for chunk in chunks(host, host) {
        // Advance time by up to ~65 ms per chunk (several 200 Hz periods).
        let dt = chunk
            .iter()
            .take(2)
            .fold(0u64, |a, &b| a << 8 | u64::from(b));
        now_us += dt;
        let reply = dev.on_host_bytes(now_us, chunk);
        if !reply.is_empty() {
            // One or more error frames, and nothing else.
            let mut dec = Decoder::new(profile);
            let got = dec.feed(&reply);
            assert!(
                !got.is_empty() && got.iter().all(|r| matches!(r, Reading::Error(_))),
                "reply {got:?}"
            );
            assert_eq!(
                (dec.garbage_bytes(), dec.pending()),
                (0, 0),
                "reply {reply:?}"
            );
        }
        let d = &dev.profile().device;
        assert!((d.rate_min_hz..=d.rate_max_hz).contains(&dev.rate_hz()));
        // A range from the chunk: none, in range, huge, negative or NaN.
        let range = match chunk.first().map(|b| b % 5) {
            Some(0) | None => None,
            Some(1) => Some(f64::from(chunk.len() as u32) * 37.5),
            Some(2) => Some(1e12),
            Some(3) => Some(-1.0),
            _ => Some(f64::NAN),
        };
        if let Some(frame) = dev.measurement(now_us, range) {
            let r = decodes_alone(profile, &frame);
            if range.is_none() {
                assert_eq!(r, Reading::NoTarget);
            }
        }
    }
}

/// The RS400 host-command parser and the emulated device with the built-in profile.
pub fn rs400_host(data: &[u8]) {
    let profile = builtin();
    // Chunking must not change what the parser understands.
    let whole = HostParser::new(profile).feed(data);
    let mut p = HostParser::new(profile);
    let pieces: Vec<_> = chunks(data, data)
        .into_iter()
        .flat_map(|c| p.feed(c))
        .collect();
    assert_eq!(whole, pieces);
    assert!(p.pending() <= data.len());
    drive_device(profile, data);
}

/// A user protocol profile (TOML up to the first NUL byte, merged over the
/// built-in one) and, if it validates, the device and decoder of that profile
/// fed the rest of the input.
pub fn rs400_profile(data: &[u8]) {
    let split = data.iter().position(|&b| b == 0).unwrap_or(data.len());
    let (toml, rest) = data.split_at(split);
    let Ok(text) = std::str::from_utf8(toml) else {
        return;
    };
    let Ok(profile) = Profile::from_toml_over_builtin(text, "fuzz-profile.toml") else {
        return;
    };
    let rest = rest.get(1..).unwrap_or(&[]);
    drive_device(&profile, rest);
    decoder_with(&profile, rest);
}

/// The bench's streaming RS400 decoder (used by `skybench listen` on a real line).
pub fn rs400_decoder(data: &[u8]) {
    decoder_with(builtin(), data);
}

fn decoder_with(profile: &Profile, data: &[u8]) {
    let mut whole = Decoder::new(profile);
    let a = whole.feed(data);
    let mut bytewise = Decoder::new(profile);
    let b: Vec<Reading> = data.iter().filter_map(|&x| bytewise.push(x)).collect();
    assert_eq!(a, b);
    assert_eq!(whole.garbage_bytes(), bytewise.garbage_bytes());
    assert!(whole.pending() <= whole.codec().max_frame_len());
    assert!(whole.garbage_bytes() + whole.pending() as u64 <= data.len() as u64);
    for r in &a {
        if let Reading::Range { value, .. } = r {
            assert!(value.is_finite() && *value >= 0.0);
        }
    }
}

/// The `saa` flight software's RS400 frame parser, whole and in chunks.
pub fn saa_frames(data: &[u8]) {
    let mut whole = Rs400Parser::new();
    let a: Vec<_> = whole.feed(data).into_iter().map(|f| f.reading).collect();
    let mut p = Rs400Parser::new();
    let b: Vec<_> = chunks(data, data)
        .into_iter()
        .flat_map(|c| p.feed(c))
        .map(|f| f.reading)
        .collect();
    assert_eq!(a, b);
    assert_eq!(whole.stats(), p.stats());
    // Only a partial frame (marker + at most the longest body + slack) is ever held.
    assert!(
        whole.pending() <= 64,
        "parser holds {} bytes",
        whole.pending()
    );
    for r in a {
        if let skybench_saa::fly::rs400::Reading::Range { metres } = r {
            assert!(metres.is_finite() && metres >= 0.0);
        }
    }
}

/// Bytes from the flight software into the bench's MAVLink vehicle link
/// ([`VehicleLink::ingest`]): the first byte picks datagram or stream framing,
/// the raw log and how to split, the rest are received bytes. A fresh link per
/// input keeps every finding reproducible. Accepted setpoints must be finite.
pub fn mavlink_link(data: &[u8]) {
    let Some((&mode, body)) = data.split_first() else {
        return;
    };
    let cfg = LinkConfig {
        // An ephemeral loopback port; no peer ever sends to it, so nothing leaves.
        address: "udpin:127.0.0.1:0".to_string(),
        raw_log: mode & 1 != 0,
        // Bit 7 also turns MAVLink 2 signing on: every frame then goes through the
        // signature and replay checks (and is refused) before any handler.
        signing_key: (mode & 0x80 != 0).then(|| SigningKey::from_passphrase("fuzz")),
        ..LinkConfig::default()
    };
    let Ok(mut link) = VehicleLink::open(cfg) else {
        return;
    };
    let telemetry = VehicleTelemetry {
        time_boot_ms: 1000,
        position_ned: [0.0, 0.0, -50.0],
        velocity_ned: [15.0, 0.0, 0.0],
        airspeed_mps: 15.0,
        groundspeed_mps: 15.0,
        lat_deg: 52.3,
        lon_deg: 10.5,
        alt_msl_m: 134.0,
        rel_alt_m: 50.0,
        ..VehicleTelemetry::default()
    };
    link.tick(&telemetry);
    let datagram = mode & 2 != 0;
    let mut events: Vec<LinkEvent> = Vec::new();
    for c in chunks(body, &[mode >> 2]) {
        events.extend(link.ingest(c, datagram));
    }
    for e in events {
        if let LinkEvent::Setpoint(s) = e {
            let finite = |v: Option<[f64; 3]>| v.is_none_or(|v| v.iter().all(|c| c.is_finite()));
            assert!(finite(s.position_ned) && finite(s.velocity_ned), "{s:?}");
            assert!(s.yaw_rad.is_none_or(f64::is_finite));
            assert!(s.yaw_rate_rps.is_none_or(f64::is_finite));
        }
    }
    let _ = link.drain_raw_log();
}
