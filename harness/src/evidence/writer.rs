//! [`EvidenceWriter`]: one MCAP file per run, written so that a power loss keeps every
//! complete chunk and every exit path leaves a finalised file.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{self, BufWriter, Seek, SeekFrom, Write};
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::{Path, PathBuf};

use foxglove::Encode;
use foxglove::messages::{FrameTransform, Log, PoseInFrame, SceneUpdate};
use mcap::records::{MessageHeader, Metadata};
use mcap::{Attachment, Compression, WriteOptions, Writer};
use serde::Serialize;

use super::scene;
use super::types::{
    ATTACHMENT_HASHES_NAME, Direction, LogLevel, RUN_METADATA_NAME, RunMetadata, SceneGeometry,
};
use super::{EvidenceError, Topic, util};

/// Tuning of an [`EvidenceWriter`]; the defaults are what runs use.
#[derive(Debug, Clone, PartialEq)]
pub struct EvidenceOptions {
    /// Close a chunk before a record would take it past this many uncompressed bytes
    /// (default 256 KiB).
    pub chunk_bytes: u64,
    /// Close a chunk before it would span more than this much sim time, µs (default 1 s), so a slow run
    /// still reaches the disk often.
    pub chunk_span_us: u64,
    /// `fdatasync` the file after every chunk (default true). Off only for benchmarks and
    /// throw-away files: without it a power loss can drop what the OS had not written yet.
    pub sync_each_chunk: bool,
    /// Lifetime of a `/sensor/beam` line in the 3D replay, µs (default 100 ms = one shot at 10 Hz).
    pub beam_lifetime_us: u64,
    /// zstd level (0 = zstd's default, 3).
    pub compression_level: u32,
}

impl Default for EvidenceOptions {
    fn default() -> Self {
        Self {
            chunk_bytes: 256 * 1024,
            chunk_span_us: 1_000_000,
            sync_each_chunk: true,
            beam_lifetime_us: 100_000,
            compression_level: 0,
        }
    }
}

/// What [`EvidenceWriter::finish`] reports.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct EvidenceSummary {
    /// Messages written, all topics.
    pub messages: u64,
    /// Chunks written.
    pub chunks: u32,
    /// Attachments written.
    pub attachments: u32,
    /// File size, bytes.
    pub bytes: u64,
}

/// The file under the MCAP writer: buffered, tracks its own position (so the writer's
/// position queries do not flush the buffer), and on `flush` pushes to the OS and optionally
/// to the disk.
struct DurableFile {
    inner: BufWriter<File>,
    pos: u64,
    sync: bool,
}

impl Write for DurableFile {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        let n = self.inner.write(buf)?;
        self.pos += n as u64;
        Ok(n)
    }

    fn flush(&mut self) -> io::Result<()> {
        self.inner.flush()?;
        if self.sync {
            self.inner.get_ref().sync_data()?;
        }
        Ok(())
    }
}

impl Seek for DurableFile {
    fn seek(&mut self, pos: SeekFrom) -> io::Result<u64> {
        self.pos = self.inner.seek(pos)?;
        Ok(self.pos)
    }

    fn stream_position(&mut self) -> io::Result<u64> {
        Ok(self.pos)
    }
}

/// Registered channel id per [`Topic`] (0 = not registered yet; MCAP channel ids start at 1
/// with this writer) and the next sequence number.
#[derive(Default, Clone, Copy)]
struct ChannelSlot {
    id: Option<u16>,
    sequence: u32,
}

/// Writes one run's evidence: typed methods per record kind, each stamped with the sim time.
///
/// `log_time = publish_time = t_us × 1000` (sim time in ns). Chunks are zstd-compressed,
/// at most [`EvidenceOptions::chunk_bytes`] uncompressed, built in memory and appended whole,
/// then the file is flushed (and synced): a file cut off at any byte still reads up to its
/// last complete chunk. [`Self::finish`] writes the summary and index; dropping the writer
/// without it does the same, best effort, without panicking.
pub struct EvidenceWriter {
    path: PathBuf,
    /// Where the bytes go until [`Self::finish`] renames them to `path`
    /// (`path.partial`; `path` itself for a device such as `/dev/null`).
    partial: PathBuf,
    mcap: Option<Writer<DurableFile>>,
    options: EvidenceOptions,
    slots: [ChannelSlot; Topic::ALL.len()],
    /// Uncompressed bytes in the open chunk (our count: the writer's is private).
    chunk_bytes: u64,
    /// Log time of the first message of the open chunk, ns.
    chunk_start_ns: Option<u64>,
    /// Latest log time written, ns (stamps the verdict).
    last_ns: u64,
    messages: u64,
    buf: Vec<u8>,
}

/// Sim time µs → MCAP log time ns (saturating: a wild time must not panic the run).
fn ns(t_us: u64) -> u64 {
    t_us.saturating_mul(1000)
}

/// Bytes a message record adds to a chunk besides its payload: opcode, length, header.
const MESSAGE_OVERHEAD: u64 = 1 + 8 + 2 + 4 + 8 + 8;

impl EvidenceWriter {
    /// Creates the evidence file for `path` with default options (see
    /// [`Self::create_with_options`]).
    pub fn create(path: impl AsRef<Path>) -> Result<Self, EvidenceError> {
        Self::create_with_options(path, EvidenceOptions::default())
    }

    /// Creates the evidence file for `path`: the bytes stream into `path.partial`
    /// (truncated if it exists) and [`Self::finish`] renames it to `path`, so a file under
    /// the final name is always a finished run's; a killed or failed run leaves
    /// `path.partial`, readable to its last chunk. A device (`/dev/null`) is written in place.
    pub fn create_with_options(
        path: impl AsRef<Path>,
        options: EvidenceOptions,
    ) -> Result<Self, EvidenceError> {
        let path = path.as_ref().to_path_buf();
        let partial = if crate::output::is_special(&path) {
            path.clone()
        } else {
            // An earlier run's file under the final name must not pass for this run's
            // while it streams (or after it was killed).
            crate::output::remove_stale(&path);
            crate::output::partial_path(&path)
        };
        let file = File::create(&partial).map_err(|source| EvidenceError::Create {
            path: partial.clone(),
            source,
        })?;
        let sink = DurableFile {
            inner: BufWriter::with_capacity(64 * 1024, file),
            pos: 0,
            // A device (`/dev/null`) cannot be synced (EINVAL) and needs no syncing.
            sync: options.sync_each_chunk && partial != path,
        };
        let opts = WriteOptions::new()
            .compression(Some(Compression::Zstd))
            .compression_level(options.compression_level)
            // Single-threaded zstd: chunks are small, and the run loop owns the other core.
            .compression_threads(0)
            .library(format!("skybench-harness {}", env!("CARGO_PKG_VERSION")))
            // We close chunks ourselves (size and sim-time span) and flush after each.
            .chunk_size(None)
            // Buffer each chunk in memory and append it whole: with seeking, the writer
            // streams a chunk behind a placeholder header and patches it at the end, so a
            // power loss would leave a chunk no reader can delimit.
            .disable_seeking(true);
        let mcap = opts.create(sink).map_err(|source| EvidenceError::Write {
            path: path.clone(),
            what: "header",
            source,
        })?;
        let mut w = Self {
            path,
            partial,
            mcap: Some(mcap),
            options,
            slots: [ChannelSlot::default(); Topic::ALL.len()],
            chunk_bytes: 0,
            chunk_start_ns: None,
            last_ns: 0,
            messages: 0,
            buf: Vec::with_capacity(4096),
        };
        // The frame that stands NED upright in Foxglove, first so every replay has it.
        w.write_foxglove(Topic::TfStatic, 0, &scene::ned_to_enu_transform())?;
        Ok(w)
    }

    /// The evidence file's final name (it exists once [`Self::finish`] succeeded).
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The file the bytes are streamed into until [`Self::finish`]: `path.partial`.
    pub fn partial_path(&self) -> &Path {
        &self.partial
    }

    fn writer(&mut self) -> Result<&mut Writer<DurableFile>, EvidenceError> {
        match self.mcap.as_mut() {
            Some(w) => Ok(w),
            None => Err(EvidenceError::Closed {
                path: self.path.clone(),
            }),
        }
    }

    fn write_err(
        &self,
        what: &'static str,
    ) -> impl FnOnce(mcap::McapError) -> EvidenceError + use<> {
        let path = self.path.clone();
        move |source| EvidenceError::Write { path, what, source }
    }

    /// Registers `topic`'s schema and channel on first use and returns the channel id.
    fn channel(&mut self, topic: Topic) -> Result<u16, EvidenceError> {
        if let Some(id) = self.slots[topic as usize].id {
            return Ok(id);
        }
        let (name, encoding, data, message_encoding) = topic.schema();
        let schema_err = self.write_err("schema");
        let channel_err = self.write_err("channel");
        let w = self.writer()?;
        let schema_id = w.add_schema(&name, &encoding, &data).map_err(schema_err)?;
        let id = w
            .add_channel(schema_id, topic.name(), &message_encoding, &BTreeMap::new())
            .map_err(channel_err)?;
        self.slots[topic as usize].id = Some(id);
        // Schema and channel records go into the open chunk: count them against its size.
        self.chunk_bytes += (data.len() + name.len() + topic.name().len() + 64) as u64;
        Ok(id)
    }

    /// Writes `self.buf` as one message on `topic` at `t_ns`, first closing the open chunk
    /// if the message would push it past the size target or the sim-time span.
    fn write_buf(&mut self, topic: Topic, t_ns: u64) -> Result<(), EvidenceError> {
        let channel_id = self.channel(topic)?;
        let len = self.buf.len() as u64 + MESSAGE_OVERHEAD;
        let span_ns = self.options.chunk_span_us.saturating_mul(1000);
        let over_size = self.chunk_bytes > 0 && self.chunk_bytes + len > self.options.chunk_bytes;
        let over_span = self
            .chunk_start_ns
            .is_some_and(|s| t_ns.saturating_sub(s) > span_ns);
        if over_size || over_span {
            self.flush()?;
        }
        let slot = &mut self.slots[topic as usize];
        let header = MessageHeader {
            channel_id,
            sequence: slot.sequence,
            log_time: t_ns,
            publish_time: t_ns,
        };
        slot.sequence = slot.sequence.wrapping_add(1);
        let err = self.write_err("message");
        let buf = std::mem::take(&mut self.buf);
        let result = self.writer()?.write_to_known_channel(&header, &buf);
        self.buf = buf;
        result.map_err(err)?;
        self.messages += 1;
        self.last_ns = self.last_ns.max(t_ns);
        self.chunk_bytes += len;
        self.chunk_start_ns.get_or_insert(t_ns);
        Ok(())
    }

    fn write_foxglove<M: Encode>(
        &mut self,
        topic: Topic,
        t_ns: u64,
        msg: &M,
    ) -> Result<(), EvidenceError> {
        self.buf.clear();
        if let Err(e) = msg.encode(&mut self.buf) {
            return Err(EvidenceError::Encode {
                path: self.path.clone(),
                what: topic.name(),
                message: e.to_string(),
            });
        }
        self.write_buf(topic, t_ns)
    }

    fn write_json(
        &mut self,
        topic: Topic,
        t_ns: u64,
        value: &impl Serialize,
    ) -> Result<(), EvidenceError> {
        self.buf.clear();
        if let Err(e) = serde_json::to_writer(&mut self.buf, value) {
            return Err(EvidenceError::Encode {
                path: self.path.clone(),
                what: topic.name(),
                message: e.to_string(),
            });
        }
        self.write_buf(topic, t_ns)
    }

    /// Closes the open chunk (if any), writes it and flushes (and syncs) the file.
    pub fn flush(&mut self) -> Result<(), EvidenceError> {
        let err = self.write_err("flush");
        self.writer()?.flush().map_err(err)?;
        self.chunk_bytes = 0;
        self.chunk_start_ns = None;
        Ok(())
    }

    /// Writes the `skybench.run` metadata record (call once, before the first tick).
    pub fn write_metadata(&mut self, meta: &RunMetadata) -> Result<(), EvidenceError> {
        self.write_metadata_map(RUN_METADATA_NAME, meta.to_map())
    }

    /// Writes a metadata record with any name (fault plans, suite info, …).
    pub fn write_metadata_map(
        &mut self,
        name: &str,
        metadata: BTreeMap<String, String>,
    ) -> Result<(), EvidenceError> {
        let err = self.write_err("metadata");
        let record = Metadata {
            name: name.to_string(),
            metadata,
        };
        self.writer()?.write_metadata(&record).map_err(err)?;
        // write_metadata closed any open chunk; get it onto the disk too.
        self.flush()
    }

    /// Attaches `bytes` under `name` and records its SHA-256 in a `skybench.attachments`
    /// metadata record; returns the hash (lowercase hex).
    pub fn attach(
        &mut self,
        name: &str,
        media_type: &str,
        bytes: &[u8],
    ) -> Result<String, EvidenceError> {
        let sha = util::sha256_hex(bytes);
        let t = self.last_ns;
        let att = Attachment {
            log_time: t,
            create_time: t,
            name: name.to_string(),
            media_type: media_type.to_string(),
            data: std::borrow::Cow::Borrowed(bytes),
        };
        let err = self.write_err("attachment");
        self.writer()?.attach(&att).map_err(err)?;
        let mut m = BTreeMap::new();
        m.insert(name.to_string(), sha.clone());
        self.write_metadata_map(ATTACHMENT_HASHES_NAME, m)?;
        Ok(sha)
    }

    /// Reads the file at `path` and attaches it under `name` (media type from the extension);
    /// returns its SHA-256.
    pub fn attach_file(&mut self, path: &Path, name: &str) -> Result<String, EvidenceError> {
        // Through the bench's one reader: the file passed the scene's checks when it was
        // loaded, but it is opened again here and may have been swapped for a FIFO or a
        // device since (the largest cap of a file a scene pulls in bounds it).
        let bytes = skybench::input_file::read(path, skybench::input_file::InputKind::Buffer)
            .map_err(|e| EvidenceError::AttachmentSource {
                path: self.path.clone(),
                source_path: path.to_path_buf(),
                source: std::io::Error::other(e.to_string()),
            })?;
        self.attach(name, media_type_for(path), &bytes)
    }

    /// Attaches a scene file and the meshes it uses so the run can be rebuilt from the
    /// evidence alone: the scene under its file name, each mesh under its path relative to
    /// the scene's directory (its file name if it lies elsewhere). Returns the attachment
    /// names with their SHA-256, scene first.
    pub fn attach_scene(
        &mut self,
        scene_path: &Path,
        mesh_paths: &[PathBuf],
    ) -> Result<Vec<(String, String)>, EvidenceError> {
        let file_name = |p: &Path| {
            p.file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_else(|| "scene".into())
        };
        let scene_dir = scene_path.parent().unwrap_or(Path::new(""));
        let mut out = Vec::with_capacity(1 + mesh_paths.len());
        let name = file_name(scene_path);
        out.push((name.clone(), self.attach_file(scene_path, &name)?));
        for mesh in mesh_paths {
            let rel = match mesh.strip_prefix(scene_dir) {
                Ok(rel) if !scene_dir.as_os_str().is_empty() => {
                    // Forward slashes: the names must mean the same on every host.
                    let parts: Vec<String> = rel
                        .components()
                        .map(|c| c.as_os_str().to_string_lossy().into_owned())
                        .collect();
                    parts.join("/")
                }
                _ if mesh.is_relative() && scene_dir.as_os_str().is_empty() => {
                    mesh.to_string_lossy().replace('\\', "/")
                }
                _ => file_name(mesh),
            };
            let sha = self.attach_file(mesh, &rel)?;
            out.push((rel, sha));
        }
        Ok(out)
    }

    /// Bytes on the RS400 serial line → `/rs400/raw`.
    pub fn rs400_bytes(
        &mut self,
        t_us: u64,
        direction: Direction,
        bytes: &[u8],
    ) -> Result<(), EvidenceError> {
        let record = WireRecord {
            direction,
            len: bytes.len(),
            data_base64: util::base64_encode(bytes),
            text: util::printable(bytes),
            decoded: None::<()>,
        };
        self.write_json(Topic::Rs400Raw, ns(t_us), &record)
    }

    /// An injected fault → `/faults`, and a `fault` line on `/log` (Foxglove's Log panel).
    pub fn fault(
        &mut self,
        t_us: u64,
        record: &impl Serialize,
        text: &str,
    ) -> Result<(), EvidenceError> {
        self.write_json(Topic::Faults, ns(t_us), record)?;
        self.log_from(t_us, LogLevel::Warning, "fault", text)
    }

    /// A decoded RS400 frame → `/rs400/frames`.
    pub fn rs400_frame(&mut self, t_us: u64, frame: &impl Serialize) -> Result<(), EvidenceError> {
        self.write_json(Topic::Rs400Frames, ns(t_us), frame)
    }

    /// One shot's truth (true range, hit point, obstacle, coverage, sub-rays, reported range)
    /// → `/sensor/truth`.
    pub fn shot_truth(&mut self, t_us: u64, record: &impl Serialize) -> Result<(), EvidenceError> {
        self.write_json(Topic::SensorTruth, ns(t_us), record)
    }

    /// Vehicle pose (NED position, body FRD → NED quaternion `[x, y, z, w]`) → `/tf`
    /// (`world_ned` → `vehicle`) and `/vehicle/pose`.
    pub fn vehicle_pose(
        &mut self,
        t_us: u64,
        position_ned: [f64; 3],
        quaternion: [f64; 4],
    ) -> Result<(), EvidenceError> {
        let t = ns(t_us);
        let tf: FrameTransform = scene::vehicle_transform(t, position_ned, quaternion);
        self.write_foxglove(Topic::Tf, t, &tf)?;
        let pose: PoseInFrame = scene::vehicle_pose(t, position_ned, quaternion);
        self.write_foxglove(Topic::VehiclePose, t, &pose)
    }

    /// The 3D scene (obstacles, mission path) → `/scene`. Call at start, and again when
    /// movers have moved.
    pub fn scene(&mut self, t_us: u64, geometry: &SceneGeometry) -> Result<(), EvidenceError> {
        let t = ns(t_us);
        let update: SceneUpdate =
            scene::scene_update(t, geometry).map_err(|p| EvidenceError::Geometry {
                path: self.path.clone(),
                message: p.0,
            })?;
        self.write_foxglove(Topic::Scene, t, &update)
    }

    /// One shot's beam (origin → end, NED) → `/sensor/beam`, a line that lives
    /// [`EvidenceOptions::beam_lifetime_us`].
    pub fn beam(
        &mut self,
        t_us: u64,
        origin: [f64; 3],
        end: [f64; 3],
        hit: bool,
    ) -> Result<(), EvidenceError> {
        let t = ns(t_us);
        let update = scene::beam_update(t, origin, end, hit, self.options.beam_lifetime_us);
        self.write_foxglove(Topic::SensorBeam, t, &update)
    }

    /// A MAVLink packet: `FromFsw` → `/mavlink/in` (into the bench), `ToFsw` → `/mavlink/out`.
    pub fn mavlink(
        &mut self,
        t_us: u64,
        direction: Direction,
        raw: &[u8],
        decoded: &impl Serialize,
    ) -> Result<(), EvidenceError> {
        let topic = match direction {
            Direction::FromFsw => Topic::MavlinkIn,
            Direction::ToFsw => Topic::MavlinkOut,
        };
        let record = WireRecord {
            direction,
            len: raw.len(),
            data_base64: util::base64_encode(raw),
            text: String::new(),
            decoded: Some(decoded),
        };
        self.write_json(topic, ns(t_us), &record)
    }

    /// A clearance record → `/score/clearance`.
    pub fn clearance(&mut self, t_us: u64, record: &impl Serialize) -> Result<(), EvidenceError> {
        self.write_json(Topic::ScoreClearance, ns(t_us), record)
    }

    /// The verdict → `/score/verdict`, stamped with the latest time written, then flushed.
    pub fn verdict(&mut self, verdict: &impl Serialize) -> Result<(), EvidenceError> {
        let t = self.last_ns;
        self.write_json(Topic::ScoreVerdict, t, verdict)?;
        self.flush()
    }

    /// A log line from the bench → `/log` (`foxglove.Log`, name `skybench`).
    pub fn log(&mut self, t_us: u64, level: LogLevel, text: &str) -> Result<(), EvidenceError> {
        self.log_from(t_us, level, "skybench", text)
    }

    /// A log line from a named source (`fsw.stdout`, `fsw.stderr`, `fault`, …) → `/log`.
    pub fn log_from(
        &mut self,
        t_us: u64,
        level: LogLevel,
        source: &str,
        text: &str,
    ) -> Result<(), EvidenceError> {
        let t = ns(t_us);
        let msg = Log {
            timestamp: Some(scene::timestamp(t)),
            level: level.foxglove() as i32,
            message: text.to_string(),
            name: source.to_string(),
            ..Default::default()
        };
        self.write_foxglove(Topic::Log, t, &msg)
    }

    /// Writes the summary and index, syncs the file and renames it from `path.partial` to
    /// its final name (then syncs the directory). On an error the final name is not
    /// created: what was written stays in `path.partial`.
    pub fn finish(mut self) -> Result<EvidenceSummary, EvidenceError> {
        let summary = self.finish_inner()?;
        // (An error above returns before the rename: the final name stays absent.)
        if self.partial != self.path {
            let io_err = |source| EvidenceError::Io {
                path: self.path.clone(),
                what: "renaming the finished file into place",
                source,
            };
            std::fs::rename(&self.partial, &self.path)
                .and_then(|()| crate::output::sync_parent_io(&self.path))
                .map_err(io_err)?;
        }
        Ok(summary)
    }

    fn finish_inner(&mut self) -> Result<EvidenceSummary, EvidenceError> {
        let Some(mut w) = self.mcap.take() else {
            return Err(EvidenceError::Closed {
                path: self.path.clone(),
            });
        };
        let summary = w.finish().map_err(self.write_err("summary"))?;
        let mut file = w.into_inner();
        let io_err = |source| EvidenceError::Io {
            path: self.path.clone(),
            what: "closing",
            source,
        };
        file.inner.flush().map_err(io_err)?;
        // The summary is what makes the file indexed; sync it whatever the chunk setting.
        if self.partial != self.path {
            file.inner.get_ref().sync_all().map_err(io_err)?;
        }
        let stats = summary.stats.unwrap_or_default();
        Ok(EvidenceSummary {
            messages: self.messages,
            chunks: stats.chunk_count,
            attachments: stats.attachment_count,
            bytes: file.pos,
        })
    }
}

impl Drop for EvidenceWriter {
    /// Finalises a file that was not finished (error return, FSW crash, a write error)
    /// with its summary, but leaves it under `path.partial`: it is not a finished run's
    /// evidence, and the final name promises one. Never panics: a failure here only means
    /// the file stays summary-less, which the reader handles.
    fn drop(&mut self) {
        if self.mcap.is_some() {
            let _ = catch_unwind(AssertUnwindSafe(|| {
                if let Err(e) = self.finish_inner() {
                    tracing::warn!("{}", skybench::error_chain(&e));
                }
            }));
        }
    }
}

/// JSON body of `/rs400/raw` and `/mavlink/*` records.
#[derive(Serialize)]
struct WireRecord<D: Serialize> {
    direction: Direction,
    len: usize,
    data_base64: String,
    #[serde(skip_serializing_if = "String::is_empty")]
    text: String,
    #[serde(skip_serializing_if = "Option::is_none")]
    decoded: Option<D>,
}

/// Media type of an attached file by extension.
fn media_type_for(path: &Path) -> &'static str {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    match ext.as_deref() {
        Some("toml") => "application/toml",
        Some("json") => "application/json",
        Some("obj") => "model/obj",
        Some("stl") => "model/stl",
        Some("gltf") => "model/gltf+json",
        Some("glb") => "model/gltf-binary",
        Some("txt") => "text/plain",
        _ => "application/octet-stream",
    }
}
