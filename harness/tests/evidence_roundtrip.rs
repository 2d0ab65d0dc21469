//! Evidence files end to end: every record kind written and read back with the `mcap` crate's
//! own reader and with `read_evidence`; drop without `finish`; power-loss truncation.

use std::collections::BTreeMap;
use std::path::PathBuf;

use foxglove::Decode;
use foxglove::messages::{FrameTransform, Log, PoseInFrame, SceneUpdate};
use serde::Serialize;
use skybench_harness::evidence::{
    Direction, EvidenceError, EvidenceOptions, EvidenceWriter, GeomPose, LogLevel,
    ObstacleGeometry, RunMetadata, SceneGeometry, ShapeGeometry, read_evidence, sha256_hex,
};

/// A fresh path in the system temp dir, unique per test and process.
fn temp_path(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("skybench-evidence-{}", std::process::id()));
    let _ = std::fs::create_dir_all(&dir);
    let p = dir.join(name);
    let _ = std::fs::remove_file(&p);
    p
}

/// Stand-in for the bench's shot record (defined elsewhere): anything `Serialize` goes.
#[derive(Serialize)]
struct Shot {
    true_range_m: Option<f64>,
    hit_point: Option<[f64; 3]>,
    obstacle: Option<String>,
    coverage: f64,
    sub_rays: u32,
    reported_range_m: Option<f64>,
}

fn scene_geometry() -> SceneGeometry {
    let h = std::f64::consts::FRAC_1_SQRT_2;
    SceneGeometry {
        obstacles: vec![
            ObstacleGeometry {
                name: "hangar".into(),
                pose: GeomPose::at([200.0, 0.0, -10.0]),
                shape: ShapeGeometry::Box {
                    half_extents: [10.0, 20.0, 10.0],
                },
                color: None,
            },
            ObstacleGeometry {
                name: "balloon".into(),
                pose: GeomPose::at([300.0, 50.0, -60.0]),
                shape: ShapeGeometry::Sphere { radius: 5.0 },
                color: Some([1.0, 0.0, 0.0, 1.0]),
            },
            ObstacleGeometry {
                name: "mast".into(),
                pose: GeomPose::at([150.0, -30.0, -25.0]),
                shape: ShapeGeometry::Cylinder {
                    radius: 0.5,
                    half_height: 25.0,
                },
                color: None,
            },
            ObstacleGeometry {
                name: "tank".into(),
                pose: GeomPose {
                    position: [100.0, 80.0, -3.0],
                    orientation: [h, 0.0, 0.0, h],
                },
                shape: ShapeGeometry::Capsule {
                    radius: 3.0,
                    half_height: 8.0,
                },
                color: None,
            },
            ObstacleGeometry {
                name: "power_line".into(),
                pose: GeomPose::IDENTITY,
                shape: ShapeGeometry::Wire {
                    points: vec![
                        [250.0, -100.0, -30.0],
                        [250.0, 0.0, -27.0],
                        [250.0, 100.0, -30.0],
                    ],
                    diameter: 0.012,
                },
                color: None,
            },
            ObstacleGeometry {
                name: "tower".into(),
                pose: GeomPose::at([400.0, 0.0, 0.0]),
                shape: ShapeGeometry::Mesh {
                    vertices: vec![
                        [0.0, 0.0, 0.0],
                        [10.0, 0.0, 0.0],
                        [0.0, 10.0, 0.0],
                        [0.0, 0.0, -40.0],
                    ],
                    triangles: vec![[0, 1, 3], [1, 2, 3], [2, 0, 3]],
                },
                color: None,
            },
        ],
        mission: vec![
            [0.0, 0.0, -50.0],
            [500.0, 0.0, -50.0],
            [500.0, 300.0, -50.0],
        ],
    }
}

fn run_metadata() -> RunMetadata {
    let mut m = RunMetadata::for_run_now(
        "0.1.0",
        "scenes/paper_fig5.toml",
        b"scene bytes",
        7,
        "lockstep",
        vec![
            "saa".into(),
            "fly".into(),
            "--rs400".into(),
            "/dev/pts/4".into(),
        ],
    );
    m.extra.insert("baud".into(), "9600".into());
    m
}

/// Writes every record kind once per tick for `ticks` ticks at 200 Hz, plus the one-offs.
fn write_everything(w: &mut EvidenceWriter, ticks: u64) -> Result<(), EvidenceError> {
    w.write_metadata(&run_metadata())?;
    w.attach(
        "scene.toml",
        "application/toml",
        b"[scene]\nname = \"fig5\"\n",
    )?;
    w.attach(
        "meshes/tower.obj",
        "model/obj",
        b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n",
    )?;
    w.scene(0, &scene_geometry())?;
    w.log(0, LogLevel::Info, "run started")?;
    for i in 0..ticks {
        let t = i * 5_000;
        let x = i as f64 * 0.076;
        w.vehicle_pose(t, [x, 0.0, -50.0], [0.0, 0.0, 0.0, 1.0])?;
        w.clearance(
            t,
            &serde_json::json!({"min_m": 200.0 - x, "obstacle": "hangar"}),
        )?;
        if i % 20 == 0 {
            w.rs400_bytes(t, Direction::ToFsw, b"DIST:0123.45M\r\n")?;
            w.rs400_frame(t, &serde_json::json!({"range_m": 123.45, "unit": "M"}))?;
            w.shot_truth(
                t,
                &Shot {
                    true_range_m: Some(123.4),
                    hit_point: Some([x + 123.4, 0.0, -50.0]),
                    obstacle: Some("hangar".into()),
                    coverage: 0.8,
                    sub_rays: 16,
                    reported_range_m: Some(123.45),
                },
            )?;
            w.beam(t, [x, 0.0, -50.0], [x + 123.4, 0.0, -50.0], true)?;
            w.mavlink(
                t,
                Direction::ToFsw,
                &[0xfd, 9, 0, 0, 1],
                &serde_json::json!({"type": "HEARTBEAT"}),
            )?;
            w.mavlink(
                t,
                Direction::FromFsw,
                &[0xfd, 1, 2],
                &serde_json::json!({"type": "SET_POSITION_TARGET_LOCAL_NED"}),
            )?;
            w.log_from(t, LogLevel::Warning, "fsw.stderr", "range jump")?;
        }
    }
    Ok(())
}

#[test]
fn every_record_kind_round_trips_through_the_mcap_reader() -> Result<(), Box<dyn std::error::Error>>
{
    let path = temp_path("all.mcap");
    let mut w = EvidenceWriter::create(&path)?;
    write_everything(&mut w, 400)?;
    w.verdict(&serde_json::json!({"pass": true, "min_clearance_m": 169.6}))?;
    let summary = w.finish()?;
    let bytes = std::fs::read(&path)?;
    assert_eq!(summary.bytes, bytes.len() as u64);

    // The mcap crate's own indexed view: summary, channels, schemas, counts.
    let mcap_summary = mcap::Summary::read(&bytes)?.ok_or("no summary")?;
    let stats = mcap_summary.stats.clone().ok_or("no statistics")?;
    let mut by_topic: BTreeMap<String, (String, String, u64)> = BTreeMap::new();
    for (id, ch) in &mcap_summary.channels {
        let schema = ch
            .schema
            .as_ref()
            .map(|s| (s.name.clone(), s.encoding.clone()))
            .unwrap_or_default();
        let n = stats.channel_message_counts.get(id).copied().unwrap_or(0);
        by_topic.insert(ch.topic.clone(), (schema.0, schema.1, n));
    }
    let expect = |topic: &str, schema: &str, enc: &str, n: u64| {
        let got = by_topic.get(topic).cloned();
        assert_eq!(
            got,
            Some((schema.to_string(), enc.to_string(), n)),
            "{topic}"
        );
    };
    expect("/tf_static", "foxglove.FrameTransform", "protobuf", 1);
    expect("/tf", "foxglove.FrameTransform", "protobuf", 400);
    expect("/vehicle/pose", "foxglove.PoseInFrame", "protobuf", 400);
    expect("/scene", "foxglove.SceneUpdate", "protobuf", 1);
    expect("/sensor/beam", "foxglove.SceneUpdate", "protobuf", 20);
    expect("/log", "foxglove.Log", "protobuf", 21);
    expect("/sensor/truth", "skybench.ShotTruth", "jsonschema", 20);
    expect("/rs400/raw", "skybench.WireBytes", "jsonschema", 20);
    expect("/rs400/frames", "skybench.Rs400Frame", "jsonschema", 20);
    expect("/mavlink/in", "skybench.MavlinkPacket", "jsonschema", 20);
    expect("/mavlink/out", "skybench.MavlinkPacket", "jsonschema", 20);
    expect("/score/clearance", "skybench.Clearance", "jsonschema", 400);
    expect("/score/verdict", "skybench.Verdict", "jsonschema", 1);
    assert_eq!(by_topic.len(), 13);
    assert!(stats.chunk_count >= 1);
    assert_eq!(stats.attachment_count, 2);

    // Every message decodes as its schema says; spot-check contents.
    let mut scene_entities = Vec::new();
    let mut poses = 0;
    for msg in mcap::MessageStream::new(&bytes)? {
        let msg = msg?;
        assert_eq!(msg.log_time, msg.publish_time);
        let data: &[u8] = &msg.data;
        match msg.channel.topic.as_str() {
            "/tf_static" => {
                let tf = FrameTransform::decode(data)?;
                assert_eq!(
                    (tf.parent_frame_id.as_str(), tf.child_frame_id.as_str()),
                    ("world", "world_ned")
                );
            }
            "/tf" => {
                let tf = FrameTransform::decode(data)?;
                assert_eq!(
                    (tf.parent_frame_id.as_str(), tf.child_frame_id.as_str()),
                    ("world_ned", "vehicle")
                );
                assert_eq!(tf.translation.map(|v| v.z), Some(-50.0));
            }
            "/vehicle/pose" => {
                let p = PoseInFrame::decode(data)?;
                assert_eq!(p.frame_id, "world_ned");
                let ts = p.timestamp.ok_or("no timestamp")?;
                assert_eq!(
                    u64::from(ts.sec()) * 1_000_000_000 + u64::from(ts.nsec()),
                    msg.log_time
                );
                poses += 1;
            }
            "/scene" => scene_entities = SceneUpdate::decode(data)?.entities,
            "/sensor/beam" => {
                let u = SceneUpdate::decode(data)?;
                assert_eq!(u.entities.len(), 1);
                assert!(u.entities[0].lifetime.is_some());
                assert_eq!(u.entities[0].lines[0].points.len(), 2);
            }
            "/log" => {
                let l = Log::decode(data)?;
                assert!(l.name == "skybench" || l.name == "fsw.stderr");
            }
            "/rs400/raw" => {
                let v: serde_json::Value = serde_json::from_slice(data)?;
                assert_eq!(v["direction"], "to_fsw");
                assert_eq!(v["text"], "DIST:0123.45M\\r\\n");
                let raw = skybench_harness::evidence::base64_decode(
                    v["data_base64"].as_str().unwrap_or(""),
                );
                assert_eq!(raw.as_deref(), Some(&b"DIST:0123.45M\r\n"[..]));
            }
            topic => {
                let v: Result<serde_json::Value, _> = serde_json::from_slice(data);
                assert!(v.is_ok(), "{topic} is not JSON");
            }
        }
    }
    assert_eq!(poses, 400);
    let ids: Vec<&str> = scene_entities.iter().map(|e| e.id.as_str()).collect();
    assert_eq!(
        ids,
        [
            "hangar",
            "balloon",
            "mast",
            "tank",
            "power_line",
            "tower",
            "mission"
        ]
    );
    assert_eq!(scene_entities[0].cubes[0].size.map(|s| s.y), Some(40.0));
    assert_eq!(
        scene_entities[3].cylinders.len() + scene_entities[3].spheres.len(),
        3
    );
    assert_eq!(scene_entities[4].lines[0].points.len(), 3);
    assert_eq!(scene_entities[5].triangles[0].indices.len(), 9);
    assert_eq!(scene_entities[6].lines[0].points.len(), 3);

    // Metadata and attachments via the summary's indexes.
    let mut meta = BTreeMap::new();
    for idx in &mcap_summary.metadata_indexes {
        let m = mcap::read::metadata(&bytes, idx)?;
        meta.entry(m.name)
            .or_insert_with(BTreeMap::new)
            .extend(m.metadata);
    }
    let run = meta.get("skybench.run").ok_or("no run metadata")?;
    assert_eq!(run.get("seed").map(String::as_str), Some("7"));
    assert_eq!(run.get("clock_mode").map(String::as_str), Some("lockstep"));
    assert_eq!(run.get("scene_sha256"), Some(&sha256_hex(b"scene bytes")));
    assert!(run.get("start_time_utc").is_some_and(|t| t.ends_with('Z')));
    let hashes = meta
        .get("skybench.attachments")
        .ok_or("no attachment hashes")?;
    for idx in &mcap_summary.attachment_indexes {
        let a = mcap::read::attachment(&bytes, idx)?;
        assert_eq!(
            hashes.get(&a.name),
            Some(&sha256_hex(&a.data)),
            "{}",
            a.name
        );
    }

    // And the same through read_evidence.
    let ev = read_evidence(&path)?;
    assert!(!ev.truncated, "{:?}", ev.stop_reason);
    assert_eq!(ev.poses.len(), 400);
    assert!(ev.poses.windows(2).all(|p| p[0].t_us < p[1].t_us));
    assert_eq!(ev.poses[399].t_us, 399 * 5_000);
    assert_eq!(ev.clearance.len(), 400);
    assert_eq!(ev.truth.len(), 20);
    assert_eq!(ev.truth[0].value["obstacle"], "hangar");
    assert_eq!(ev.frames.len(), 20);
    assert_eq!(ev.logs.len(), 21);
    assert_eq!(
        ev.verdict,
        Some(serde_json::json!({"pass": true, "min_clearance_m": 169.6}))
    );
    assert_eq!(ev.run, Some(run_metadata_with_runtime_fields(&ev.run)));
    assert_eq!(ev.attachments.len(), 2);
    let scene = ev
        .attachments
        .get("scene.toml")
        .ok_or("no scene attachment")?;
    assert_eq!(scene.data, b"[scene]\nname = \"fig5\"\n");
    assert_eq!(scene.media_type, "application/toml");
    assert_eq!(ev.message_counts.get("/tf").copied(), Some(400));
    assert_eq!(
        ev.schemas.get("/scene").map(String::as_str),
        Some("foxglove.SceneUpdate")
    );
    Ok(())
}

/// The expected run metadata, with the fields that depend on when and where it ran taken
/// from what was read (the rest must match exactly).
fn run_metadata_with_runtime_fields(read: &Option<RunMetadata>) -> RunMetadata {
    let mut m = run_metadata();
    if let Some(r) = read {
        m.start_time_utc = r.start_time_utc.clone();
        m.git_revision = r.git_revision.clone();
    }
    m
}

#[test]
fn a_writer_dropped_without_finish_leaves_a_finalised_file()
-> Result<(), Box<dyn std::error::Error>> {
    let path = temp_path("dropped.mcap");
    let partial = {
        let mut w = EvidenceWriter::create(&path)?;
        write_everything(&mut w, 50)?;
        w.partial_path().to_path_buf()
        // No finish(): an early return, an FSW crash, a write error.
    };
    // Finalised with its summary, but under `.partial`: only finish() gives the final
    // name, which promises a finished run's evidence.
    assert!(
        !path.exists(),
        "an unfinished writer must not take the final name"
    );
    assert_eq!(partial.file_name(), Some("dropped.mcap.partial".as_ref()));
    let path = partial;
    let bytes = std::fs::read(&path)?;
    let summary = mcap::Summary::read(&bytes)?.ok_or("dropped file has no summary")?;
    assert_eq!(
        summary.stats.map(|s| s.message_count),
        Some(1 + 50 * 3 + 3 * 7 + 2)
    );
    let ev = read_evidence(&path)?;
    assert!(!ev.truncated);
    assert_eq!(ev.poses.len(), 50);
    assert_eq!(ev.verdict, None);
    Ok(())
}

#[test]
fn a_file_cut_off_mid_run_reads_up_to_its_last_complete_chunk()
-> Result<(), Box<dyn std::error::Error>> {
    let path = temp_path("long.mcap");
    // Small chunks so a short test spans many; no fsync (tmp files, and speed).
    let opts = EvidenceOptions {
        chunk_bytes: 16 * 1024,
        sync_each_chunk: false,
        ..Default::default()
    };
    let mut w = EvidenceWriter::create_with_options(&path, opts)?;
    write_everything(&mut w, 4000)?;
    // Simulate the power loss while the writer is still open: copy what is on disk now
    // (it streams into `long.mcap.partial` until finished).
    let on_disk = std::fs::read(w.partial_path())?;
    drop(w);

    // Where the complete chunks end, per the mcap crate's own linear reader.
    let chunk_ends = chunk_ends(&on_disk)?;
    assert!(
        chunk_ends.len() >= 5,
        "only {} chunks flushed",
        chunk_ends.len()
    );

    // Cut in the middle of a chunk well inside the file.
    let k = chunk_ends.len() / 2;
    let cut = (chunk_ends[k] + chunk_ends[k + 1]) / 2;
    let cut_path = temp_path("cut.mcap");
    std::fs::write(&cut_path, &on_disk[..cut])?;

    // The complete chunks' messages, counted with the mcap crate on the prefix that ends at
    // chunk k (the linear/summary-less read of the truncated file must agree with it).
    let prefix = &on_disk[..chunk_ends[k]];
    let (mut poses_expected, mut clearance_expected) = (0usize, 0usize);
    for msg in
        mcap::MessageStream::new_with_options(prefix, mcap::read::Options::IgnoreEndMagic.into())?
    {
        let Ok(msg) = msg else { break };
        match msg.channel.topic.as_str() {
            "/vehicle/pose" => poses_expected += 1,
            "/score/clearance" => clearance_expected += 1,
            _ => {}
        }
    }
    assert!(
        poses_expected > 100 && poses_expected < 4000,
        "{poses_expected}"
    );

    let ev = read_evidence(&cut_path)?;
    assert!(ev.truncated);
    assert!(ev.stop_reason.is_some());
    assert_eq!(ev.poses.len(), poses_expected);
    // A chunk may end between a tick's pose and its clearance: count each on its own.
    assert_eq!(ev.clearance.len(), clearance_expected);
    assert!(ev.run.is_some(), "metadata written up front survives");
    assert_eq!(ev.attachments.len(), 2);
    // Poses are a gap-free prefix of the run.
    assert!(
        ev.poses
            .iter()
            .enumerate()
            .all(|(i, p)| p.t_us == i as u64 * 5_000)
    );

    // Cut exactly at a chunk boundary: everything before it, still flagged truncated.
    std::fs::write(&cut_path, &on_disk[..chunk_ends[k]])?;
    let ev = read_evidence(&cut_path)?;
    assert!(ev.truncated);
    assert_eq!(ev.poses.len(), poses_expected);
    Ok(())
}

/// End offsets of the complete chunk records of `bytes`, per the mcap crate's linear reader.
fn chunk_ends(bytes: &[u8]) -> Result<Vec<usize>, Box<dyn std::error::Error>> {
    let mut ends = Vec::new();
    let mut pos = 8usize; // after the magic
    for rec in mcap::read::LinearReader::new_with_options(
        bytes,
        mcap::read::Options::IgnoreEndMagic.into(),
    )? {
        let Ok(rec) = rec else { break };
        let len = record_len(bytes, pos).ok_or("record header")?;
        pos += 9 + len;
        if matches!(rec, mcap::records::Record::Chunk { .. }) {
            ends.push(pos);
        }
    }
    Ok(ends)
}

/// Length field of the record starting at `pos` (after its opcode byte).
fn record_len(buf: &[u8], pos: usize) -> Option<usize> {
    let b: [u8; 8] = buf.get(pos + 1..pos + 9)?.try_into().ok()?;
    usize::try_from(u64::from_le_bytes(b)).ok()
}

#[test]
fn damaged_files_are_reported_not_misread() -> Result<(), Box<dyn std::error::Error>> {
    let junk = temp_path("junk.mcap");
    std::fs::write(&junk, b"this is not an mcap file")?;
    let err = read_evidence(&junk).err().ok_or("junk read as evidence")?;
    assert!(err.to_string().contains("junk.mcap"), "{err}");

    // Flip a byte inside the attachment: the recorded SHA-256 catches it.
    let path = temp_path("tampered.mcap");
    let mut w = EvidenceWriter::create(&path)?;
    w.attach(
        "scene.toml",
        "application/toml",
        b"name = \"ORIGINAL-SCENE\"",
    )?;
    w.finish()?;
    let mut bytes = std::fs::read(&path)?;
    let at = bytes
        .windows(8)
        .position(|win| win == b"ORIGINAL")
        .ok_or("attachment bytes")?;
    bytes[at] = b'X';
    std::fs::write(&path, &bytes)?;
    match read_evidence(&path) {
        Err(EvidenceError::AttachmentHash { name, .. }) => assert_eq!(name, "scene.toml"),
        // The MCAP attachment CRC may catch it first: then it is damage, never truncation.
        Err(EvidenceError::NotEvidence { message, .. }) => {
            assert!(message.contains("damaged"), "{message}")
        }
        Ok(_) => panic!("a tampered attachment read as clean evidence"),
        Err(e) => panic!("unexpected error {e}"),
    }

    // A flipped byte inside a chunk in the middle of a finalised file: damage, not truncation.
    let path = temp_path("damaged_chunk.mcap");
    let opts = EvidenceOptions {
        chunk_bytes: 16 * 1024,
        sync_each_chunk: false,
        ..Default::default()
    };
    let mut w = EvidenceWriter::create_with_options(&path, opts)?;
    write_everything(&mut w, 2000)?;
    w.finish()?;
    let mut bytes = std::fs::read(&path)?;
    let ends = chunk_ends(&bytes)?;
    assert!(ends.len() >= 4);
    let k = ends.len() / 2;
    let mid = (ends[k] + ends[k + 1]) / 2;
    bytes[mid] ^= 0x55;
    std::fs::write(&path, &bytes)?;
    match read_evidence(&path) {
        Err(EvidenceError::NotEvidence { message, .. }) => {
            assert!(message.contains("damaged"), "{message}")
        }
        Ok(ev) => panic!(
            "damaged chunk read as evidence (truncated = {})",
            ev.truncated
        ),
        Err(e) => panic!("unexpected error {e}"),
    }
    Ok(())
}

#[test]
fn bad_geometry_names_the_obstacle_and_file() -> Result<(), Box<dyn std::error::Error>> {
    let path = temp_path("badgeom.mcap");
    let mut w = EvidenceWriter::create(&path)?;
    let scene = SceneGeometry {
        obstacles: vec![ObstacleGeometry {
            name: "broken_mesh".into(),
            pose: GeomPose::IDENTITY,
            shape: ShapeGeometry::Mesh {
                vertices: vec![[0.0; 3]],
                triangles: vec![[0, 0, 7]],
            },
            color: None,
        }],
        mission: vec![],
    };
    let err = w
        .scene(0, &scene)
        .err()
        .ok_or("bad mesh accepted")?
        .to_string();
    assert!(
        err.contains("broken_mesh") && err.contains("badgeom.mcap"),
        "{err}"
    );
    // The writer is still usable afterwards.
    w.vehicle_pose(0, [0.0; 3], [0.0, 0.0, 0.0, 1.0])?;
    w.finish()?;
    assert_eq!(read_evidence(&path)?.poses.len(), 1);
    Ok(())
}

#[test]
fn chunks_close_at_256_kib_or_one_sim_second() -> Result<(), Box<dyn std::error::Error>> {
    // Size bound: ~2 MB of truth records within one sim-millisecond.
    let path = temp_path("chunk_size.mcap");
    let mut w = EvidenceWriter::create(&path)?;
    let blob = "x".repeat(1000);
    for i in 0..2000u64 {
        w.shot_truth(i / 1000, &serde_json::json!({"i": i, "pad": blob}))?;
    }
    w.finish()?;
    let bytes = std::fs::read(&path)?;
    let summary = mcap::Summary::read(&bytes)?.ok_or("no summary")?;
    let sizes: Vec<u64> = summary
        .chunk_indexes
        .iter()
        .map(|c| c.uncompressed_size)
        .collect();
    assert!(sizes.len() >= 7, "{sizes:?}");
    // Never past the 256 KiB target (no single record is that large).
    assert!(sizes.iter().all(|&s| s <= 256 * 1024), "{sizes:?}");

    // Span bound: a slow 1 Hz stream for 10 s still closes a chunk once it would span more
    // than one sim second (here every second message).
    let path = temp_path("chunk_span.mcap");
    let mut w = EvidenceWriter::create(&path)?;
    for s in 0..=10u64 {
        w.vehicle_pose(s * 1_000_000, [s as f64, 0.0, -50.0], [0.0, 0.0, 0.0, 1.0])?;
    }
    w.finish()?;
    let bytes = std::fs::read(&path)?;
    let summary = mcap::Summary::read(&bytes)?.ok_or("no summary")?;
    for c in &summary.chunk_indexes {
        assert!(
            c.message_end_time - c.message_start_time <= 1_000_000_000,
            "{c:?}"
        );
    }
    assert!(
        summary.chunk_indexes.len() >= 5,
        "{}",
        summary.chunk_indexes.len()
    );
    Ok(())
}

#[test]
fn scene_and_meshes_attach_under_scene_relative_names() -> Result<(), Box<dyn std::error::Error>> {
    let dir = temp_path("scene_dir");
    std::fs::create_dir_all(dir.join("meshes"))?;
    let scene = dir.join("fig5.toml");
    let mesh = dir.join("meshes").join("tower.obj");
    std::fs::write(&scene, b"name = \"fig5\"\n")?;
    std::fs::write(&mesh, b"v 0 0 0\n")?;
    let path = temp_path("with_scene.mcap");
    let mut w = EvidenceWriter::create(&path)?;
    let names = w.attach_scene(&scene, std::slice::from_ref(&mesh))?;
    assert_eq!(names[0].0, "fig5.toml");
    assert_eq!(names[1].0, "meshes/tower.obj");
    assert_eq!(names[1].1, sha256_hex(b"v 0 0 0\n"));
    // A missing mesh is an error naming both files.
    let missing = dir.join("meshes").join("gone.stl");
    let err = w
        .attach_scene(&scene, &[missing])
        .err()
        .ok_or("missing mesh attached")?
        .to_string();
    assert!(
        err.contains("gone.stl") && err.contains("with_scene.mcap"),
        "{err}"
    );
    w.finish()?;
    let ev = read_evidence(&path)?;
    let att = ev.attachments.get("meshes/tower.obj").ok_or("no mesh")?;
    assert_eq!(
        (att.media_type.as_str(), att.data.as_slice()),
        ("model/obj", &b"v 0 0 0\n"[..])
    );
    assert_eq!(
        ev.metadata.get("skybench.attachments").map(|m| m.len()),
        Some(2)
    );
    Ok(())
}

#[test]
fn every_bundled_scene_converts_writes_and_attaches() -> Result<(), Box<dyn std::error::Error>> {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../scenes");
    let mut files = Vec::new();
    for sub in ["paper", "extra"] {
        let Ok(dir) = std::fs::read_dir(root.join(sub)) else {
            continue;
        };
        for e in dir.flatten() {
            if e.path().extension().is_some_and(|x| x == "toml") {
                files.push(e.path());
            }
        }
    }
    files.sort();
    let mut converted = 0;
    for file in files {
        let scene = match skybench::scene::load_file(&file) {
            Ok(s) => s,
            // Scene files are others' work in progress; this test is about the conversion.
            Err(_) => continue,
        };
        let conv = skybench_harness::evidence::convert_scene(&scene);
        assert!(
            conv.skipped.is_empty(),
            "{}: {:?}",
            file.display(),
            conv.skipped
        );
        let name = format!("scene-{}.mcap", scene.name);
        let path = temp_path(&name);
        let mut w = EvidenceWriter::create(&path)?;
        let attached = w.attach_scene(&file, &conv.mesh_paths)?;
        assert_eq!(attached.len(), 1 + conv.mesh_paths.len());
        w.scene(0, &conv.geometry)?;
        w.finish()?;
        let ev = read_evidence(&path)?;
        assert_eq!(
            ev.message_counts.get("/scene").copied(),
            Some(1),
            "{}",
            file.display()
        );
        assert_eq!(ev.attachments.len(), attached.len());
        let expected = scene.obstacles.len() + usize::from(scene.terrain.is_some());
        assert_eq!(
            conv.geometry.obstacles.len(),
            expected,
            "{}",
            file.display()
        );
        converted += 1;
    }
    assert!(converted >= 1, "no bundled scene loaded");
    Ok(())
}
