//! Evidence of a run (`skybench run --record FILE`, `serve --record FILE`, every scene of a
//! suite) written to one MCAP file with the evidence writer: streamed while the run goes
//! ([`StreamRecorder`]) or after it from the outcome ([`write_evidence_judged`]). Also the pieces `skybench score` re-uses: [`judge`] (score and verdict of an
//! outcome), [`run_facts`] and the [`VerdictRecord`] stored on `/score/verdict`.

use skybench::input_file::InputKind;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use skybench::frames::body_to_world;
use skybench::rs400::{Decoder, Reading};
use skybench::scene::{ObstacleShape, Scene};

use super::fsw::Stream;
use super::{ClockChoice, ClockDecision, EndReason, Observer, Ready, Recorded, RunOutcome, Status};
use crate::evidence::{
    Direction, EvidenceError, EvidenceSummary, EvidenceWriter, LogLevel, RunMetadata, SceneGeometry,
};
use crate::score::{
    PoseSample, ReachedWaypoint, RunFacts, Score, ScoreError, ScoredRun, Scorer, Verdict,
};

/// Evidence metadata naming command-line fault settings (`extra.fault_overrides`, a JSON
/// list in order of application); empty when there are none.
pub fn fault_override_metadata(settings: &[String]) -> BTreeMap<String, String> {
    let mut extra = BTreeMap::new();
    if !settings.is_empty() {
        let json = serde_json::to_string(settings).unwrap_or_default();
        extra.insert("fault_overrides".to_string(), json);
    }
    extra
}

/// Metadata key (under `extra.`) naming the attachment that holds the scene file.
pub const SCENE_ATTACHMENT_KEY: &str = "scene_attachment";

/// A scored and judged run.
#[derive(Debug, Clone)]
pub struct Judged {
    /// Score and per-tick clearance records.
    pub scored: ScoredRun,
    /// The verdict against the scene's `[expect]`.
    pub verdict: Verdict,
    /// The runner facts the score was computed with.
    pub facts: RunFacts,
}

/// The `/score/verdict` record: verdict, score and the runner facts (so `skybench score`
/// can recompute the same judgement from the poses in the file).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct VerdictRecord {
    /// The verdict (`None` when scoring failed; see `error`).
    pub verdict: Option<Verdict>,
    /// The score.
    pub score: Option<Score>,
    /// Runner facts the score used.
    pub facts: RunFacts,
    /// Why the run ended (runner words).
    pub end_reason: String,
    /// Process exit code of `skybench run` for this outcome.
    pub exit_code: u8,
    /// Sim time at the end, seconds.
    pub sim_time_s: f64,
    /// Why no verdict could be computed, if so.
    pub error: Option<String>,
}

/// The runner's facts of an outcome, as the scorer takes them.
pub fn run_facts(o: &RunOutcome) -> RunFacts {
    let fsw_failed = matches!(
        o.reason,
        EndReason::FswCrashed
            | EndReason::FswExitedEarly
            | EndReason::FswStalled
            | EndReason::FswNeverConnected
            | EndReason::FswNeverOpenedLine
    );
    RunFacts {
        end_reason: o.reason.describe().to_string(),
        fsw_failed,
        fsw_exit: o.fsw_exit.clone(),
        stalls: u64::from(o.reason == EndReason::FswStalled),
        waypoints_reached: o
            .waypoints_reached
            .iter()
            .map(|&index| ReachedWaypoint { index, t_us: None })
            .collect(),
        sensor: serde_json::to_value(&o.device_stats).unwrap_or_default(),
        link: serde_json::to_value(&o.link_stats).unwrap_or_default(),
        fsw: serde_json::json!({
            "command": o.fsw_command,
            "exit": o.fsw_exit,
            "leftovers": o.fsw_leftovers,
            "offboard_time_s": o.offboard_time_s,
        }),
    }
}

/// The outcome's poses as scorer samples.
pub fn pose_samples(o: &RunOutcome) -> Vec<PoseSample> {
    o.poses
        .iter()
        .map(|(t, p)| PoseSample::from_record(*t, p))
        .collect()
}

/// Scores an outcome against its scene and judges it.
pub fn judge(scene: &Scene, o: &RunOutcome) -> Result<Judged, ScoreError> {
    let facts = run_facts(o);
    let scorer = Scorer::new(scene)?;
    let samples = pose_samples(o);
    let scored = scorer.score(&samples, &facts)?;
    let verdict = crate::score::judge(scene, &scorer, &samples, &scored);
    Ok(Judged {
        scored,
        verdict,
        facts,
    })
}

/// Files a scene uses besides itself (meshes and the buffers a glTF refers to, terrain CSV,
/// protocol profile), each with the attachment name: its path relative to the scene's
/// directory as the scene writes it (`../meshes/building.obj`), or the path itself when
/// absolute.
pub fn scene_files(scene: &Scene) -> Vec<(String, PathBuf)> {
    let mut out: Vec<(String, PathBuf)> = Vec::new();
    let mut add = |resolved: PathBuf| {
        let name = match resolved.strip_prefix(&scene.base_dir) {
            Ok(rel) if !resolved.is_absolute() || scene.base_dir.is_absolute() => rel
                .components()
                .map(|c| c.as_os_str().to_string_lossy().into_owned())
                .collect::<Vec<_>>()
                .join("/"),
            _ => resolved.display().to_string(),
        };
        if !out.iter().any(|(n, _)| *n == name) {
            out.push((name, resolved));
        }
    };
    for ob in &scene.obstacles {
        if let ObstacleShape::Mesh(src) = &ob.shape {
            add(src.path.clone());
            // A glTF's external buffers: without them the evidence cannot rebuild the mesh.
            // The loader resolved them already (the scene loaded), so an error here means the
            // file changed since; the mesh is then attached alone and the writer notes nothing
            // more (re-scoring will say what is missing).
            if let Ok(files) = skybench::mesh::referenced_files(src) {
                for f in files {
                    add(f);
                }
            }
        }
    }
    // The loader resolved both paths against the scene's directory already.
    if let Some(p) = &scene.sensor.line.profile {
        add(p.clone());
    }
    if let Some(f) = scene.terrain.as_ref().and_then(|t| t.file.as_ref()) {
        add(f.clone());
    }
    // Never `[bench] signing_key_file`: the key stays out of the evidence.
    out
}

/// The scene's obstacles (meshes loaded, terrain as a mesh) and mission for `/scene`.
/// Obstacles whose mesh cannot be loaded are left out (the run already loaded them once).
pub fn scene_geometry(scene: &Scene) -> SceneGeometry {
    let converted = crate::evidence::convert_scene(scene);
    for why in &converted.skipped {
        tracing::warn!("evidence: {why}");
    }
    let mut geometry = converted.geometry;
    // The replay's mission line starts where the vehicle does.
    let start = scene.vehicle.position;
    geometry.mission.insert(0, [start.x, start.y, start.z]);
    geometry
}

/// The clock's metadata keys: what was asked, what was used, at what speed and why.
fn clock_metadata(requested: ClockChoice, d: Option<&ClockDecision>) -> BTreeMap<String, String> {
    let mut m = BTreeMap::new();
    m.insert("requested".into(), requested.name().into());
    if let Some(d) = d {
        m.insert("used".into(), d.used.name().into());
        m.insert("speed".into(), d.speed.to_string());
        m.insert("decided_at_sim_s".into(), format!("{:.3}", d.at_sim_s));
        m.insert("reason".into(), d.reason.clone());
    }
    m
}

/// Scores the outcome, then writes the evidence (see [`write_evidence_judged`]).
pub fn write_evidence(
    path: &Path,
    scene_path: &Path,
    scene: &Scene,
    o: &RunOutcome,
) -> Result<EvidenceSummary, EvidenceError> {
    let judged = judge(scene, o);
    write_evidence_judged(path, scene_path, scene, o, &judged, &BTreeMap::new())
}

/// Writes one run's evidence: metadata, the scene file and every file it uses as
/// attachments, the 3D scene, poses, shot truth and beams, RS400 bytes both ways and their
/// decoded frames, MAVLink both ways, FSW output, clearance per tick and the verdict.
/// `extra` goes into the metadata's `extra.` keys (suite name, …). The file is finished
/// before returning; on an error return the writer's drop finalises what was written.
pub fn write_evidence_judged(
    path: &Path,
    scene_path: &Path,
    scene: &Scene,
    o: &RunOutcome,
    judged: &Result<Judged, ScoreError>,
    extra: &BTreeMap<String, String>,
) -> Result<EvidenceSummary, EvidenceError> {
    let mut w = EvidenceWriter::create(path)?;
    let mut extra = extra.clone();
    extra.insert("end_reason".into(), o.reason.describe().into());
    write_header(
        &mut w,
        scene_path,
        scene,
        o.clock_requested,
        o.fsw_command.clone().unwrap_or_default(),
        &extra,
    )?;
    w.write_metadata_map(
        crate::evidence::CLOCK_METADATA_NAME,
        clock_metadata(o.clock_requested, o.clock_decision.as_ref()),
    )?;
    let mut decoder = frame_decoder(scene);
    write_streams(
        &mut w,
        scene,
        &mut decoder,
        &Recorded {
            poses: &o.poses,
            shots: &o.shots,
            wire: &o.rs400_raw,
            mavlink: &o.mavlink_raw,
            faults: &o.faults,
        },
    )?;
    write_tail(&mut w, o, judged)?;
    w.finish()
}

/// Metadata (with `extra`), the scene file and every file it uses as attachments, and the
/// 3D scene: everything known before the run's first tick.
fn write_header(
    w: &mut EvidenceWriter,
    scene_path: &Path,
    scene: &Scene,
    clock: ClockChoice,
    fsw_command: Vec<String>,
    extra: &BTreeMap<String, String>,
) -> Result<(), EvidenceError> {
    // The bench's reader: a scene path that failed to load may be /dev/zero or a FIFO.
    let scene_bytes = skybench::input_file::read(scene_path, InputKind::Scene).unwrap_or_default();
    let mut meta = RunMetadata::for_run_now(
        env!("CARGO_PKG_VERSION"),
        &scene_path.display().to_string(),
        &scene_bytes,
        scene.seed,
        clock.name(),
        fsw_command,
    );
    meta.extra.extend(extra.clone());
    let scene_name = scene_path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "scene.toml".into());
    meta.extra
        .insert(SCENE_ATTACHMENT_KEY.into(), scene_name.clone());
    w.write_metadata(&meta)?;
    if !scene_bytes.is_empty() {
        w.attach(&scene_name, "application/toml", &scene_bytes)?;
    }
    for (name, file) in scene_files(scene) {
        match w.attach_file(&file, &name) {
            Ok(_) => {}
            // A file that vanished since the run is noted, not fatal: the rest is still evidence.
            Err(e @ EvidenceError::AttachmentSource { .. }) => {
                w.log(0, LogLevel::Warning, &skybench::error_chain(&e))?
            }
            Err(e) => return Err(e),
        }
    }
    w.scene(0, &scene_geometry(scene))
}

/// The decoder of the bytes to the FSW, through the bench's own codec as an FSW reads
/// them: the scene's protocol, loaded with the scene.
fn frame_decoder(scene: &Scene) -> Decoder {
    Decoder::new(&scene.sensor.protocol)
}

/// Poses, truth, beams, RS400 bytes and frames, MAVLink: one tick's worth or a whole run's.
fn write_streams(
    w: &mut EvidenceWriter,
    scene: &Scene,
    decoder: &mut Decoder,
    new: &Recorded<'_>,
) -> Result<(), EvidenceError> {
    for s in new.shots {
        let t_us = (s.t_s * 1e6).round() as u64;
        w.shot_truth(t_us, s)?;
        let reach = s.truth_range_m.unwrap_or(scene.sensor.max_range_m);
        let end = [0, 1, 2].map(|i| s.beam_origin[i] + s.beam_direction[i] * reach);
        w.beam(t_us, s.beam_origin, end, s.detected)?;
    }
    for c in new.wire {
        let dir = c.direction;
        w.rs400_bytes(c.t_us, dir, &c.bytes)?;
        if dir == Direction::ToFsw {
            for r in decoder.feed(&c.bytes) {
                w.rs400_frame(c.t_us, &FrameRecord::of(&r))?;
            }
        }
    }
    for r in new.mavlink {
        w.mavlink(
            u64::from(r.time_boot_ms) * 1000,
            r.direction,
            &r.bytes,
            &r.decoded,
        )?;
    }
    for f in new.faults {
        let record = FaultRecord {
            t_s: f.t_us as f64 * 1e-6,
            family: f.kind.family().to_string(),
            kind: format!("{:?}", f.kind),
            detail: f.detail.clone(),
        };
        let text = format!("{} {}: {}", record.family, record.kind, record.detail);
        w.fault(f.t_us, &record, &text)?;
    }
    for (t_us, p) in new.poses {
        let q = body_to_world(
            p.heading_deg.to_radians(),
            p.climb_deg.to_radians(),
            p.bank_deg.to_radians(),
        );
        w.vehicle_pose(*t_us, p.position, [q.i, q.j, q.k, q.w])?;
    }
    Ok(())
}

/// Evidence metadata record naming who talked on the vehicle link (the flight software's
/// peer, changes of peer, strangers): written at the end, when the counts are known.
pub const LINK_PEER_METADATA_NAME: &str = "skybench.link_peer";

/// The link-peer metadata keys: `peer`, `peer_changes`, `stranger_datagrams`,
/// `stranger_connections`, `strangers` (JSON list), `summary`, `raw_log_dropped`; with
/// MAVLink 2 signing, `signing_key_fingerprint` (never the key), `signing_verified`,
/// `signing_unsigned`, `signing_bad_signature`, `signing_replayed`, `signing_summary`.
pub fn link_peer_metadata(o: &RunOutcome) -> Option<BTreeMap<String, String>> {
    let p = o.link_peer.as_ref()?;
    let mut m = BTreeMap::new();
    m.insert("peer".into(), p.peer.clone().unwrap_or_default());
    m.insert(
        "peer_changes".into(),
        serde_json::to_string(&p.changes).unwrap_or_default(),
    );
    m.insert(
        "stranger_datagrams".into(),
        p.stranger_datagrams.to_string(),
    );
    m.insert(
        "stranger_connections".into(),
        p.stranger_connections.to_string(),
    );
    m.insert(
        "strangers".into(),
        serde_json::to_string(&p.strangers).unwrap_or_default(),
    );
    m.insert(
        "strangers_untracked".into(),
        p.strangers_untracked.to_string(),
    );
    m.insert("summary".into(), p.describe_strangers().unwrap_or_default());
    if let Some(l) = &o.link_stats {
        m.insert("raw_log_dropped".into(), l.raw_log_dropped.to_string());
        m.insert(
            "raw_log_dropped_bytes".into(),
            l.raw_log_dropped_bytes.to_string(),
        );
        let s = &l.signing;
        if let Some(fp) = &s.key_fingerprint {
            m.insert("signing_key_fingerprint".into(), fp.clone());
            for (k, v) in [
                ("signing_verified", s.verified),
                ("signing_unsigned", s.unsigned),
                ("signing_bad_signature", s.bad_signature),
                ("signing_replayed", s.replayed),
            ] {
                m.insert(k.into(), v.to_string());
            }
            m.insert("signing_summary".into(), s.describe().unwrap_or_default());
        }
    }
    Some(m)
}

/// What only the end knows: the FSW's output, the end of the run, clearance per tick and
/// the verdict (the scorer needs the whole run).
fn write_tail(
    w: &mut EvidenceWriter,
    o: &RunOutcome,
    judged: &Result<Judged, ScoreError>,
) -> Result<(), EvidenceError> {
    let sim_end_us = (o.sim_time_s * 1e6) as u64;
    if let Some(m) = link_peer_metadata(o) {
        w.write_metadata_map(LINK_PEER_METADATA_NAME, m)?;
    }
    for s in o.link_peer.iter().flat_map(|p| &p.strangers) {
        let t_us = u64::from(s.first_sim_ms.unwrap_or(0)) * 1000;
        let text = format!(
            "vehicle link: stranger {} sent {} datagrams ({} bytes) and {} connections, \
             first at sim {:.3} s: ignored (not the flight software's peer)",
            s.address,
            s.datagrams,
            s.bytes,
            s.connections_refused,
            t_us as f64 * 1e-6
        );
        w.log(t_us, LogLevel::Warning, &text)?;
    }
    for l in &o.fsw_output {
        let t_us = ((l.wall_s * o.real_time_factor * 1e6) as u64).min(sim_end_us);
        let (level, source) = match l.stream {
            Stream::Stdout => (LogLevel::Info, "fsw.stdout"),
            Stream::Stderr => (LogLevel::Warning, "fsw.stderr"),
        };
        w.log_from(t_us, level, source, &l.text)?;
    }
    w.log(
        sim_end_us,
        if o.reason.is_failure() {
            LogLevel::Warning
        } else {
            LogLevel::Info
        },
        &format!(
            "run ended: {} at {:.3} s",
            o.reason.describe(),
            o.sim_time_s
        ),
    )?;
    if let Ok(j) = judged {
        for r in &j.scored.ticks {
            w.clearance(r.t_us, r)?;
        }
    }
    let record = match judged {
        Ok(j) => VerdictRecord {
            verdict: Some(j.verdict.clone()),
            score: Some(j.scored.score.clone()),
            facts: j.facts.clone(),
            end_reason: o.reason.describe().into(),
            exit_code: o.exit_code(),
            sim_time_s: o.sim_time_s,
            error: None,
        },
        Err(e) => VerdictRecord {
            verdict: None,
            score: None,
            facts: run_facts(o),
            end_reason: o.reason.describe().into(),
            exit_code: o.exit_code(),
            sim_time_s: o.sim_time_s,
            error: Some(skybench::error_chain(e)),
        },
    };
    w.verdict(&record)
}

/// Evidence written while the run goes (`run --record`, `serve --record`): an [`Observer`]
/// that writes metadata, attachments and the scene when the run is ready, then every
/// tick's poses, shots, beams, RS400 bytes and MAVLink records as they happen, so a power
/// cut keeps everything up to the last chunk (≤ 1 s of sim time); [`StreamRecorder::finish`]
/// adds clearance and verdict. Another observer (`serve`'s console) can ride along.
pub struct StreamRecorder<'a> {
    path: PathBuf,
    w: Option<EvidenceWriter>,
    scene: &'a Scene,
    scene_path: PathBuf,
    clock: ClockChoice,
    fsw_command: Option<Vec<String>>,
    extra: BTreeMap<String, String>,
    decoder: Decoder,
    header_written: bool,
    /// The first write error: recording stops there, the run goes on, `finish` reports it.
    error: Option<EvidenceError>,
    inner: Option<&'a mut dyn Observer>,
}

impl<'a> StreamRecorder<'a> {
    /// Creates the file now (so a bad path fails before the run). `fsw_command` names the
    /// FSW in the metadata (`None`: the command the run starts); `extra` goes into the
    /// metadata's `extra.` keys; `inner` also sees every hook.
    pub fn create(
        path: &Path,
        scene_path: &Path,
        scene: &'a Scene,
        clock: ClockChoice,
        fsw_command: Option<Vec<String>>,
        extra: BTreeMap<String, String>,
        inner: Option<&'a mut dyn Observer>,
    ) -> Result<Self, EvidenceError> {
        Ok(StreamRecorder {
            path: path.to_path_buf(),
            w: Some(EvidenceWriter::create(path)?),
            scene,
            scene_path: scene_path.to_path_buf(),
            clock,
            fsw_command,
            extra,
            decoder: frame_decoder(scene),
            header_written: false,
            error: None,
            inner,
        })
    }

    fn header(&mut self, fsw_argv: Option<&[String]>) {
        if self.header_written {
            return;
        }
        self.header_written = true;
        let command = self
            .fsw_command
            .clone()
            .or_else(|| fsw_argv.map(<[String]>::to_vec))
            .unwrap_or_default();
        if let Some(w) = self.w.as_mut()
            && let Err(e) = write_header(
                w,
                &self.scene_path,
                self.scene,
                self.clock,
                command,
                &self.extra,
            )
        {
            self.fail(e);
        }
    }

    fn fail(&mut self, e: EvidenceError) {
        tracing::warn!("evidence: {}; recording stopped", skybench::error_chain(&e));
        self.error.get_or_insert(e);
        // Dropping the writer finalises what reached the file.
        self.w = None;
    }

    /// Adds what only the end knows (FSW output, clearance per tick, the verdict) and
    /// finalises the file. Returns the first write error of the run, if any.
    pub fn finish(
        mut self,
        o: &RunOutcome,
        judged: &Result<Judged, ScoreError>,
    ) -> Result<EvidenceSummary, EvidenceError> {
        self.header(o.fsw_command.as_deref());
        if let Some(e) = self.error.take() {
            return Err(e);
        }
        let Some(mut w) = self.w.take() else {
            return Err(EvidenceError::Closed {
                path: self.path.clone(),
            });
        };
        write_tail(&mut w, o, judged)?;
        w.finish()
    }
}

impl Observer for StreamRecorder<'_> {
    fn ready(&mut self, info: &Ready) {
        if let Some(i) = self.inner.as_deref_mut() {
            i.ready(info);
        }
        self.header(info.fsw_argv.as_deref());
    }

    fn clock(&mut self, d: &ClockDecision) {
        if let Some(i) = self.inner.as_deref_mut() {
            i.clock(d);
        }
        if let Some(w) = self.w.as_mut()
            && let Err(e) = w.write_metadata_map(
                crate::evidence::CLOCK_METADATA_NAME,
                clock_metadata(self.clock, Some(d)),
            )
        {
            self.fail(e);
        }
    }

    fn status(&mut self, status: &Status) {
        if let Some(i) = self.inner.as_deref_mut() {
            i.status(status);
        }
    }

    fn record(&mut self, new: &Recorded<'_>) {
        if let Some(i) = self.inner.as_deref_mut() {
            i.record(new);
        }
        let Some(w) = self.w.as_mut() else {
            return;
        };
        if let Err(e) = write_streams(w, self.scene, &mut self.decoder, new) {
            self.fail(e);
        }
    }
}

/// `/faults` body: one injected fault.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct FaultRecord {
    /// Sim time, seconds.
    pub t_s: f64,
    /// `sensor`, `line`, `mavlink` or `gnss`.
    pub family: String,
    /// The kind (`SensorDropout`, `LineBitFlip`, …; see `docs/faults.md`).
    pub kind: String,
    /// What was changed, by how much.
    pub detail: String,
}

/// `/rs400/frames` body: one decoded frame.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct FrameRecord {
    /// `range`, `no_target` or `error`.
    pub kind: String,
    /// The range in the frame's unit.
    pub value: Option<f64>,
    /// The unit (`Metres`, `Feet`, `Yards`).
    pub unit: Option<String>,
    /// The range in metres.
    pub range_m: Option<f64>,
    /// The device's error code.
    pub error_code: Option<u16>,
}

impl FrameRecord {
    /// The record of a decoded reading.
    pub fn of(r: &Reading) -> Self {
        match r {
            Reading::Range { value, unit } => FrameRecord {
                kind: "range".into(),
                value: Some(*value),
                unit: Some(format!("{unit:?}")),
                range_m: Some(unit.to_metres(*value)),
                error_code: None,
            },
            Reading::NoTarget => FrameRecord {
                kind: "no_target".into(),
                value: None,
                unit: None,
                range_m: None,
                error_code: None,
            },
            Reading::Error(code) => FrameRecord {
                kind: "error".into(),
                value: None,
                unit: None,
                range_m: None,
                error_code: Some(*code),
            },
        }
    }
}

/// Evidence of a run that could not start or failed mid-way (a run error): metadata, the
/// scene attachments and a verdict record carrying the error, so every attempt leaves a file.
pub fn write_error_evidence(
    path: &Path,
    scene_path: &Path,
    scene: Option<&Scene>,
    clock: ClockChoice,
    error: &str,
) -> Result<EvidenceSummary, EvidenceError> {
    let mut w = EvidenceWriter::create(path)?;
    // The bench's reader: a scene path that failed to load may be /dev/zero or a FIFO.
    let scene_bytes = skybench::input_file::read(scene_path, InputKind::Scene).unwrap_or_default();
    let mut meta = RunMetadata::for_run_now(
        env!("CARGO_PKG_VERSION"),
        &scene_path.display().to_string(),
        &scene_bytes,
        scene.map_or(0, |s| s.seed),
        clock.name(),
        Vec::new(),
    );
    let scene_name = scene_path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "scene.toml".into());
    meta.extra
        .insert(SCENE_ATTACHMENT_KEY.into(), scene_name.clone());
    meta.extra.insert("error".into(), error.into());
    w.write_metadata(&meta)?;
    if !scene_bytes.is_empty() {
        w.attach(&scene_name, "application/toml", &scene_bytes)?;
    }
    w.log(0, LogLevel::Error, error)?;
    w.verdict(&VerdictRecord {
        verdict: None,
        score: None,
        facts: RunFacts::default(),
        end_reason: "could not run".into(),
        exit_code: 2,
        sim_time_s: 0.0,
        error: Some(error.into()),
    })?;
    w.finish()
}
