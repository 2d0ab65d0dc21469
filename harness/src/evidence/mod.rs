//! MCAP evidence files: the writer every run uses ([`EvidenceWriter`]) and the reader
//! `skybench score` uses ([`read_evidence`]).
//!
//! One file per run holds the wire bytes both ways, decoded frames, sensor truth, vehicle
//! poses, MAVLink traffic, clearances and the verdict, with the scene and its meshes as
//! attachments and versions, seed, command line and hashes as metadata. Foxglove's schemas
//! (`foxglove.FrameTransform`, `PoseInFrame`, `SceneUpdate`, `Log`, protobuf) make it open as
//! a 3D replay; the bench's own records are JSON with `jsonschema` schemas.
//!
//! Frames: all data is NED (`world_ned`); one static transform on `/tf_static` puts
//! `world_ned` under Foxglove's z-up `world` root. The full contract — topics, schemas,
//! metadata keys, durability — is `docs/evidence.md`.

mod from_scene;
mod reader;
mod scene;
mod types;
mod util;
mod writer;

use std::borrow::Cow;
use std::path::PathBuf;

use foxglove::Encode;
use foxglove::messages::{FrameTransform, Log, PoseInFrame, SceneUpdate};

pub use from_scene::{ConvertedScene, convert_scene};
pub use reader::{EvidenceAttachment, EvidenceFile, LogLine, PoseSample, Stamped, read_evidence};
pub use scene::{FRAME_VEHICLE, FRAME_WORLD, FRAME_WORLD_NED};
pub use types::{
    ATTACHMENT_HASHES_NAME, CLOCK_METADATA_NAME, Direction, GeomPose, LogLevel, ObstacleGeometry,
    RUN_METADATA_NAME, RunMetadata, SceneGeometry, ShapeGeometry,
};
pub use util::{
    base64_decode, base64_encode, git_revision, host_name, now_rfc3339_utc, sha256_hex,
};
pub use writer::{EvidenceOptions, EvidenceSummary, EvidenceWriter};

/// Errors writing or reading an evidence file; every variant names the file.
#[derive(Debug, thiserror::Error)]
pub enum EvidenceError {
    /// The file could not be created.
    #[error("{path}: cannot create evidence file", path = .path.display())]
    Create {
        /// The evidence file.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// The MCAP writer failed.
    #[error("{path}: writing {what} failed", path = .path.display())]
    Write {
        /// The evidence file.
        path: PathBuf,
        /// What was being written.
        what: &'static str,
        /// The MCAP error.
        source: mcap::McapError,
    },
    /// An I/O error outside the MCAP writer (closing, syncing, reading).
    #[error("{path}: {what}", path = .path.display())]
    Io {
        /// The evidence file.
        path: PathBuf,
        /// What was being done.
        what: &'static str,
        /// The OS error.
        source: std::io::Error,
    },
    /// A record could not be serialised.
    #[error("{path}: cannot encode a {what} record: {message}", path = .path.display())]
    Encode {
        /// The evidence file.
        path: PathBuf,
        /// The topic.
        what: &'static str,
        /// The encoder's message.
        message: String,
    },
    /// The scene geometry handed to [`EvidenceWriter::scene`] is malformed.
    #[error("{path}: bad scene geometry: {message}", path = .path.display())]
    Geometry {
        /// The evidence file.
        path: PathBuf,
        /// What is wrong, naming the obstacle.
        message: String,
    },
    /// A file to attach could not be read.
    #[error("{path}: cannot read {source_path} to attach it", path = .path.display(), source_path = .source_path.display())]
    AttachmentSource {
        /// The evidence file.
        path: PathBuf,
        /// The file that was to be attached.
        source_path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// The writer was already finished (or failed while finishing).
    #[error("{path}: evidence writer already closed", path = .path.display())]
    Closed {
        /// The evidence file.
        path: PathBuf,
    },
    /// The file is not an MCAP file, or is damaged before its first complete chunk.
    #[error("{path}: not a readable MCAP evidence file: {message}", path = .path.display())]
    NotEvidence {
        /// The evidence file.
        path: PathBuf,
        /// What the reader found.
        message: String,
    },
    /// An attachment's bytes do not hash to the SHA-256 recorded when it was written.
    #[error("{path}: attachment {name:?} has SHA-256 {actual}, but {expected} was recorded", path = .path.display())]
    AttachmentHash {
        /// The evidence file.
        path: PathBuf,
        /// The attachment name.
        name: String,
        /// The hash recorded in `skybench.attachments`.
        expected: String,
        /// The hash of the bytes found.
        actual: String,
    },
}

/// The topics of an evidence file (one channel each, registered on first use).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Topic {
    /// `/tf_static`: `world` → `world_ned` (NED → Foxglove's z-up), once at t = 0.
    TfStatic,
    /// `/tf`: `world_ned` → `vehicle`, every pose.
    Tf,
    /// `/vehicle/pose`: the vehicle pose in `world_ned`.
    VehiclePose,
    /// `/scene`: obstacles and the mission path.
    Scene,
    /// `/sensor/beam`: one short-lived line per shot.
    SensorBeam,
    /// `/sensor/truth`: per-shot truth records.
    SensorTruth,
    /// `/rs400/raw`: bytes on the range finder's serial line.
    Rs400Raw,
    /// `/rs400/frames`: decoded range-finder frames.
    Rs400Frames,
    /// `/mavlink/in`: MAVLink from the flight software to the bench.
    MavlinkIn,
    /// `/mavlink/out`: MAVLink from the bench to the flight software.
    MavlinkOut,
    /// `/score/clearance`: clearance records.
    ScoreClearance,
    /// `/score/verdict`: the verdict.
    ScoreVerdict,
    /// `/log`: bench, FSW and fault-injection log lines.
    Log,
    /// `/faults`: every injected fault with its sim time, kind and detail.
    Faults,
}

impl Topic {
    /// Every topic, in channel-slot order.
    pub const ALL: [Topic; 14] = [
        Topic::TfStatic,
        Topic::Tf,
        Topic::VehiclePose,
        Topic::Scene,
        Topic::SensorBeam,
        Topic::SensorTruth,
        Topic::Rs400Raw,
        Topic::Rs400Frames,
        Topic::MavlinkIn,
        Topic::MavlinkOut,
        Topic::ScoreClearance,
        Topic::ScoreVerdict,
        Topic::Log,
        Topic::Faults,
    ];

    /// The MCAP topic name.
    pub fn name(self) -> &'static str {
        match self {
            Topic::TfStatic => "/tf_static",
            Topic::Tf => "/tf",
            Topic::VehiclePose => "/vehicle/pose",
            Topic::Scene => "/scene",
            Topic::SensorBeam => "/sensor/beam",
            Topic::SensorTruth => "/sensor/truth",
            Topic::Rs400Raw => "/rs400/raw",
            Topic::Rs400Frames => "/rs400/frames",
            Topic::MavlinkIn => "/mavlink/in",
            Topic::MavlinkOut => "/mavlink/out",
            Topic::ScoreClearance => "/score/clearance",
            Topic::ScoreVerdict => "/score/verdict",
            Topic::Log => "/log",
            Topic::Faults => "/faults",
        }
    }

    /// The topic for an MCAP topic name.
    pub fn from_name(name: &str) -> Option<Topic> {
        Topic::ALL.into_iter().find(|t| t.name() == name)
    }

    /// Schema name, schema encoding, schema data and message encoding of the topic.
    pub(crate) fn schema(self) -> (String, String, Cow<'static, [u8]>, String) {
        match self {
            Topic::TfStatic | Topic::Tf => foxglove_schema::<FrameTransform>(),
            Topic::VehiclePose => foxglove_schema::<PoseInFrame>(),
            Topic::Scene | Topic::SensorBeam => foxglove_schema::<SceneUpdate>(),
            Topic::Log => foxglove_schema::<Log>(),
            Topic::SensorTruth => json_schema("skybench.ShotTruth", SHOT_TRUTH_SCHEMA),
            Topic::Rs400Raw => json_schema("skybench.WireBytes", WIRE_BYTES_SCHEMA),
            Topic::Rs400Frames => json_schema("skybench.Rs400Frame", RS400_FRAME_SCHEMA),
            Topic::MavlinkIn | Topic::MavlinkOut => {
                json_schema("skybench.MavlinkPacket", MAVLINK_SCHEMA)
            }
            Topic::ScoreClearance => json_schema("skybench.Clearance", CLEARANCE_SCHEMA),
            Topic::ScoreVerdict => json_schema("skybench.Verdict", VERDICT_SCHEMA),
            Topic::Faults => json_schema("skybench.Fault", FAULT_SCHEMA),
        }
    }
}

fn foxglove_schema<M: Encode>() -> (String, String, Cow<'static, [u8]>, String) {
    match M::get_schema() {
        Some(s) => (s.name, s.encoding, s.data, M::get_message_encoding()),
        // Every foxglove::messages type has a schema; an empty one is still a valid MCAP.
        None => (
            String::new(),
            String::new(),
            Cow::Borrowed(&[]),
            M::get_message_encoding(),
        ),
    }
}

fn json_schema(name: &str, schema: &'static str) -> (String, String, Cow<'static, [u8]>, String) {
    (
        name.into(),
        "jsonschema".into(),
        Cow::Borrowed(schema.as_bytes()),
        "json".into(),
    )
}

/// `/rs400/raw`: exact bytes (base64) plus a printable rendering.
const WIRE_BYTES_SCHEMA: &str = r#"{
  "$schema": "https://json-schema.org/draft/2020-12/schema",
  "title": "skybench.WireBytes",
  "description": "Bytes seen on the range finder's serial line. data_base64 is the exact record; text escapes non-printable bytes.",
  "type": "object",
  "properties": {
    "direction": {"type": "string", "enum": ["to_fsw", "from_fsw"]},
    "len": {"type": "integer", "minimum": 0},
    "data_base64": {"type": "string", "contentEncoding": "base64"},
    "text": {"type": "string"}
  },
  "required": ["direction", "len", "data_base64"]
}"#;

/// `/mavlink/in`, `/mavlink/out`.
const MAVLINK_SCHEMA: &str = r#"{
  "$schema": "https://json-schema.org/draft/2020-12/schema",
  "title": "skybench.MavlinkPacket",
  "description": "One MAVLink packet: exact bytes (base64) and the decoded message.",
  "type": "object",
  "properties": {
    "direction": {"type": "string", "enum": ["to_fsw", "from_fsw"]},
    "len": {"type": "integer", "minimum": 0},
    "data_base64": {"type": "string", "contentEncoding": "base64"},
    "decoded": {}
  },
  "required": ["direction", "len", "data_base64"]
}"#;

/// `/rs400/frames`: whatever the RS400 codec decodes (kept open so the codec can evolve).
const RS400_FRAME_SCHEMA: &str = r#"{
  "$schema": "https://json-schema.org/draft/2020-12/schema",
  "title": "skybench.Rs400Frame",
  "description": "A decoded RS400 frame as produced by the bench's codec (e.g. range_m, unit, no_target).",
  "type": "object"
}"#;

/// `/sensor/truth`: the bench's shot record.
const SHOT_TRUTH_SCHEMA: &str = r#"{
  "$schema": "https://json-schema.org/draft/2020-12/schema",
  "title": "skybench.ShotTruth",
  "description": "Truth of one range-finder shot: true range, hit point (NED m), obstacle name, footprint coverage, sub-ray summary and the range reported to the FSW. Fields are the bench's shot record.",
  "type": "object"
}"#;

/// `/score/clearance`.
const CLEARANCE_SCHEMA: &str = r#"{
  "$schema": "https://json-schema.org/draft/2020-12/schema",
  "title": "skybench.Clearance",
  "description": "Clearance of the vehicle hull to the obstacles at one tick (minimum distance, nearest obstacle).",
  "type": "object"
}"#;

/// `/score/verdict`.
const VERDICT_SCHEMA: &str = r#"{
  "$schema": "https://json-schema.org/draft/2020-12/schema",
  "title": "skybench.Verdict",
  "description": "The run's verdict: pass/fail, reasons and the scores behind them.",
  "type": "object"
}"#;

/// `/faults`.
const FAULT_SCHEMA: &str = r#"{
  "$schema": "https://json-schema.org/draft/2020-12/schema",
  "title": "skybench.Fault",
  "description": "One injected fault (docs/faults.md): when, which kind, and what it changed.",
  "type": "object",
  "properties": {
    "t_s": {"type": "number", "description": "sim time, seconds"},
    "family": {"type": "string", "enum": ["sensor", "line", "mavlink", "gnss"]},
    "kind": {"type": "string"},
    "detail": {"type": "string"}
  },
  "required": ["t_s", "family", "kind", "detail"]
}"#;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn topic_names_round_trip_and_json_schemas_parse() {
        for t in Topic::ALL {
            assert_eq!(Topic::from_name(t.name()), Some(t));
            let (name, enc, data, msg_enc) = t.schema();
            assert!(!name.is_empty(), "{t:?}");
            if enc == "jsonschema" {
                assert_eq!(msg_enc, "json");
                let v: Result<serde_json::Value, _> = serde_json::from_slice(&data);
                assert!(v.is_ok(), "{t:?} schema is not JSON");
            } else {
                assert_eq!((enc.as_str(), msg_enc.as_str()), ("protobuf", "protobuf"));
                assert!(name.starts_with("foxglove."));
            }
        }
    }
}
