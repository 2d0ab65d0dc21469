//! [`read_evidence`]: everything `skybench score` needs from an evidence file, finalised or
//! cut off mid-run.
//!
//! The file is always read linearly, record by record, from the start (a streaming read that
//! needs no summary): a finalised file and a truncated one take the same path, and the
//! summary's statistics, when present, are only a cross-check. Each chunk is CRC-checked
//! whole before any of its messages is used, so a chunk cut off by a power loss contributes
//! nothing and everything before it is kept.

use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::Read;
use std::path::{Path, PathBuf};

use foxglove::Decode;
use foxglove::messages::{Log, PoseInFrame};
use mcap::records::Record;
use mcap::sans_io::linear_reader::{LinearReadEvent, LinearReader, LinearReaderOptions};

use super::types::{ATTACHMENT_HASHES_NAME, LogLevel, RUN_METADATA_NAME, RunMetadata};
use super::{EvidenceError, Topic, util};

/// Largest record (or decompressed chunk) the reader accepts: bounds what a corrupt length
/// field can make it allocate. A 1 M-triangle terrain scene message is ~30 MB.
const RECORD_LIMIT: usize = 512 * 1024 * 1024;

/// A JSON record with its sim time.
#[derive(Debug, Clone, PartialEq)]
pub struct Stamped {
    /// Sim time, µs.
    pub t_us: u64,
    /// The record.
    pub value: serde_json::Value,
}

/// A vehicle pose from `/vehicle/pose`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PoseSample {
    /// Sim time, µs.
    pub t_us: u64,
    /// Position, NED metres.
    pub position_ned: [f64; 3],
    /// Rotation body FRD → NED, `[x, y, z, w]`.
    pub quaternion: [f64; 4],
}

/// A `/log` line.
#[derive(Debug, Clone, PartialEq)]
pub struct LogLine {
    /// Sim time, µs.
    pub t_us: u64,
    /// Severity.
    pub level: LogLevel,
    /// Source (`skybench`, `fsw.stdout`, …).
    pub source: String,
    /// The text.
    pub text: String,
}

/// An attachment read back.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct EvidenceAttachment {
    /// Media type as written.
    pub media_type: String,
    /// The bytes.
    pub data: Vec<u8>,
    /// SHA-256 of `data`, lowercase hex (checked against the recorded hash).
    pub sha256: String,
}

/// Everything read from an evidence file.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct EvidenceFile {
    /// The file read.
    pub path: PathBuf,
    /// Metadata records by name; records with the same name are merged in file order.
    pub metadata: BTreeMap<String, BTreeMap<String, String>>,
    /// The `skybench.run` record, parsed (`None` if the file has none).
    pub run: Option<RunMetadata>,
    /// Attachments by name.
    pub attachments: BTreeMap<String, EvidenceAttachment>,
    /// Vehicle poses in file (= time) order.
    pub poses: Vec<PoseSample>,
    /// `/sensor/truth` records.
    pub truth: Vec<Stamped>,
    /// `/rs400/frames` records.
    pub frames: Vec<Stamped>,
    /// `/score/clearance` records.
    pub clearance: Vec<Stamped>,
    /// `/faults` records: every injected fault.
    pub faults: Vec<Stamped>,
    /// The last `/score/verdict` record, if the run got that far.
    pub verdict: Option<serde_json::Value>,
    /// `/log` lines.
    pub logs: Vec<LogLine>,
    /// Messages read per topic.
    pub message_counts: BTreeMap<String, u64>,
    /// Schema name per topic.
    pub schemas: BTreeMap<String, String>,
    /// The file ends before its footer (power loss, kill -9): only complete chunks were read.
    pub truncated: bool,
    /// Why reading stopped early, when `truncated`.
    pub stop_reason: Option<String>,
}

/// Reads an evidence file, finalised or truncated.
///
/// Errors only when the file cannot be opened, is not MCAP, holds a record that does not
/// decode as its schema says, disagrees with its own summary, or has an attachment whose
/// SHA-256 differs from the one recorded — a damaged tail is not an error but `truncated`.
pub fn read_evidence(path: impl AsRef<Path>) -> Result<EvidenceFile, EvidenceError> {
    let path = path.as_ref().to_path_buf();
    let mut file = File::open(&path).map_err(|source| EvidenceError::Io {
        path: path.clone(),
        what: "opening",
        source,
    })?;
    let file_len = file
        .metadata()
        .map_err(|source| EvidenceError::Io {
            path: path.clone(),
            what: "opening",
            source,
        })?
        .len();
    // Bytes handed to the reader so far: tells a cut-off tail from damage in the middle.
    let mut consumed: u64 = 0;
    let mut reader = LinearReader::new_with_options(
        LinearReaderOptions::default()
            .with_prevalidate_chunk_crcs(true)
            .with_validate_data_section_crc(true)
            .with_validate_summary_section_crc(true)
            .with_record_length_limit(RECORD_LIMIT),
    );
    let mut acc = Accumulator {
        out: EvidenceFile {
            path: path.clone(),
            ..Default::default()
        },
        ..Default::default()
    };
    let mut stop: Option<String> = None;
    while let Some(event) = reader.next_event() {
        match event {
            Ok(LinearReadEvent::ReadRequest(need)) => match file.read(reader.insert(need)) {
                Ok(n) => {
                    consumed += n as u64;
                    reader.notify_read(n)
                }
                Err(e) => {
                    stop = Some(format!("read error: {e}"));
                    break;
                }
            },
            Ok(LinearReadEvent::Record { data, opcode }) => {
                match mcap::parse_record(opcode, data) {
                    Ok(record) => acc.record(record)?,
                    Err(e) => {
                        stop = Some(format!("bad record (opcode {opcode:#04x}): {e}"));
                        break;
                    }
                }
            }
            Err(e) => {
                stop = Some(e.to_string());
                break;
            }
        }
    }
    if let Some(why) = &stop
        && consumed < file_len
    {
        // The reader failed with bytes of the file still unread: not a cut-off tail but a
        // damaged record (bad CRC, bad length) in the middle. Scoring half a file silently
        // would hide that, so refuse.
        return Err(acc.bad(format!(
            "damaged before byte {consumed} of {file_len}: {why}"
        )));
    }
    acc.finish(stop)
}

#[derive(Default)]
struct Accumulator {
    out: EvidenceFile,
    /// Schema id → schema name.
    schemas: HashMap<u16, String>,
    /// Channel id → topic.
    channels: HashMap<u16, String>,
    header_seen: bool,
    footer_seen: bool,
    messages: u64,
    stats_messages: Option<u64>,
}

impl Accumulator {
    fn bad(&self, message: String) -> EvidenceError {
        EvidenceError::NotEvidence {
            path: self.out.path.clone(),
            message,
        }
    }

    fn record(&mut self, record: Record<'_>) -> Result<(), EvidenceError> {
        match record {
            Record::Header(_) => self.header_seen = true,
            Record::Footer(_) => self.footer_seen = true,
            Record::Schema { header, .. } => {
                self.schemas.insert(header.id, header.name);
            }
            Record::Channel(ch) => {
                let schema = self.schemas.get(&ch.schema_id).cloned().unwrap_or_default();
                self.out.schemas.insert(ch.topic.clone(), schema);
                self.channels.insert(ch.id, ch.topic);
            }
            Record::Message { header, data } => {
                self.message(header.channel_id, header.log_time, &data)?
            }
            Record::Metadata(m) => {
                self.out
                    .metadata
                    .entry(m.name)
                    .or_default()
                    .extend(m.metadata);
            }
            Record::Attachment { header, data, .. } => {
                let att = EvidenceAttachment {
                    media_type: header.media_type,
                    sha256: util::sha256_hex(&data),
                    data: data.into_owned(),
                };
                self.out.attachments.insert(header.name, att);
            }
            Record::Statistics(s) => self.stats_messages = Some(s.message_count),
            _ => {}
        }
        Ok(())
    }

    fn message(
        &mut self,
        channel_id: u16,
        log_time: u64,
        data: &[u8],
    ) -> Result<(), EvidenceError> {
        let Some(topic_name) = self.channels.get(&channel_id).cloned() else {
            return Err(self.bad(format!("message on unknown channel {channel_id}")));
        };
        self.messages += 1;
        *self
            .out
            .message_counts
            .entry(topic_name.clone())
            .or_insert(0) += 1;
        let t_us = log_time / 1000;
        let json = |s: &Self| {
            serde_json::from_slice::<serde_json::Value>(data).map_err(|e| {
                s.bad(format!(
                    "{topic_name} record at t = {t_us} µs is not JSON: {e}"
                ))
            })
        };
        match Topic::from_name(&topic_name) {
            Some(Topic::VehiclePose) => {
                let msg = PoseInFrame::decode(data)
                    .map_err(|e| self.bad(format!("{topic_name} at t = {t_us} µs: {e}")))?;
                let pose = msg.pose.unwrap_or_default();
                let p = pose.position.unwrap_or_default();
                let q = pose.orientation.unwrap_or_default();
                self.out.poses.push(PoseSample {
                    t_us,
                    position_ned: [p.x, p.y, p.z],
                    quaternion: [q.x, q.y, q.z, q.w],
                });
            }
            Some(Topic::Log) => {
                let msg = Log::decode(data)
                    .map_err(|e| self.bad(format!("{topic_name} at t = {t_us} µs: {e}")))?;
                self.out.logs.push(LogLine {
                    t_us,
                    level: LogLevel::from_foxglove(msg.level),
                    source: msg.name,
                    text: msg.message,
                });
            }
            Some(Topic::SensorTruth) => {
                let value = json(self)?;
                self.out.truth.push(Stamped { t_us, value });
            }
            Some(Topic::Rs400Frames) => {
                let value = json(self)?;
                self.out.frames.push(Stamped { t_us, value });
            }
            Some(Topic::ScoreClearance) => {
                let value = json(self)?;
                self.out.clearance.push(Stamped { t_us, value });
            }
            Some(Topic::ScoreVerdict) => self.out.verdict = Some(json(self)?),
            Some(Topic::Faults) => {
                let value = json(self)?;
                self.out.faults.push(Stamped { t_us, value });
            }
            // Counted only: the 3D and wire topics are for people, not for re-scoring.
            _ => {}
        }
        Ok(())
    }

    fn finish(mut self, stop: Option<String>) -> Result<EvidenceFile, EvidenceError> {
        if !self.header_seen {
            let why = stop.unwrap_or_else(|| "empty file".into());
            return Err(self.bad(why));
        }
        if let Some(n) = self.stats_messages
            && n != self.messages
        {
            return Err(self.bad(format!(
                "summary counts {n} messages, the data section holds {}",
                self.messages
            )));
        }
        if let Some(hashes) = self.out.metadata.get(ATTACHMENT_HASHES_NAME) {
            for (name, expected) in hashes {
                if let Some(att) = self.out.attachments.get(name)
                    && &att.sha256 != expected
                {
                    return Err(EvidenceError::AttachmentHash {
                        path: self.out.path.clone(),
                        name: name.clone(),
                        expected: expected.clone(),
                        actual: att.sha256.clone(),
                    });
                }
            }
        }
        if let Some(m) = self.out.metadata.get(RUN_METADATA_NAME) {
            let run = RunMetadata::from_map(m).map_err(|e| self.bad(e))?;
            self.out.run = Some(run);
        }
        self.out.truncated = stop.is_some() || !self.footer_seen;
        self.out.stop_reason = match stop {
            Some(s) => Some(s),
            None if !self.footer_seen => Some("file ends before its footer".into()),
            None => None,
        };
        Ok(self.out)
    }
}
