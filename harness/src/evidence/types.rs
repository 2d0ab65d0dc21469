//! Plain data the evidence writer takes and the reader gives back: directions, log levels,
//! run metadata and the 3D scene geometry the caller converts the bench's scene into.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use super::util;

pub use skybench::wire::Direction;

/// Severity of a `/log` line (maps onto `foxglove.Log.Level`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
pub enum LogLevel {
    /// Diagnostic detail.
    Debug,
    /// Normal progress (FSW stdout goes here).
    Info,
    /// Something unexpected that the run survived (FSW stderr goes here).
    Warning,
    /// A failure of the run or of the FSW.
    Error,
    /// The run cannot continue.
    Fatal,
}

impl LogLevel {
    /// The `foxglove.Log.Level` value.
    pub(crate) fn foxglove(self) -> foxglove::messages::log::Level {
        use foxglove::messages::log::Level;
        match self {
            LogLevel::Debug => Level::Debug,
            LogLevel::Info => Level::Info,
            LogLevel::Warning => Level::Warning,
            LogLevel::Error => Level::Error,
            LogLevel::Fatal => Level::Fatal,
        }
    }

    /// Back from a `foxglove.Log.Level` value (unknown values read as `Info`).
    pub(crate) fn from_foxglove(level: i32) -> Self {
        use foxglove::messages::log::Level;
        match Level::try_from(level) {
            Ok(Level::Debug) => LogLevel::Debug,
            Ok(Level::Warning) => LogLevel::Warning,
            Ok(Level::Error) => LogLevel::Error,
            Ok(Level::Fatal) => LogLevel::Fatal,
            _ => LogLevel::Info,
        }
    }
}

/// Name of the MCAP metadata record holding [`RunMetadata`].
pub const RUN_METADATA_NAME: &str = "skybench.run";
/// Name of the MCAP metadata records mapping attachment name → SHA-256 (one key per record).
pub const ATTACHMENT_HASHES_NAME: &str = "skybench.attachments";
/// Name of the metadata record of the clock a run used: `requested`, `used`, `speed`,
/// `decided_at_sim_s`, `reason` (written when the clock is decided).
pub const CLOCK_METADATA_NAME: &str = "skybench.clock";

/// Who ran what, where, when: the `skybench.run` metadata record of every evidence file.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct RunMetadata {
    /// Version of the bench (`CARGO_PKG_VERSION` of the binary that ran).
    pub bench_version: String,
    /// Git revision of the bench source, see [`util::git_revision`]; `None` if unknown.
    pub git_revision: Option<String>,
    /// Scene file path as given on the command line.
    pub scene_path: String,
    /// SHA-256 (lowercase hex) of the scene file's bytes.
    pub scene_sha256: String,
    /// Seed of every random draw of the run.
    pub seed: u64,
    /// Clock mode: `realtime`, `lockstep` or `fast`.
    pub clock_mode: String,
    /// The flight software's command line, argv as given (empty for open-loop runs).
    pub fsw_command: Vec<String>,
    /// Host name of the machine that ran the bench.
    pub host: String,
    /// Wall-clock start of the run, RFC 3339 UTC.
    pub start_time_utc: String,
    /// Further keys (written as `extra.<key>`), e.g. serial device, baud, suite name.
    pub extra: BTreeMap<String, String>,
}

impl RunMetadata {
    /// Metadata for a run starting now on this host: fills host, start time and git revision,
    /// and hashes the scene file's bytes.
    pub fn for_run_now(
        bench_version: &str,
        scene_path: &str,
        scene_bytes: &[u8],
        seed: u64,
        clock_mode: &str,
        fsw_command: Vec<String>,
    ) -> Self {
        Self {
            bench_version: bench_version.to_string(),
            git_revision: util::git_revision(),
            scene_path: scene_path.to_string(),
            scene_sha256: util::sha256_hex(scene_bytes),
            seed,
            clock_mode: clock_mode.to_string(),
            fsw_command,
            host: util::host_name(),
            start_time_utc: util::now_rfc3339_utc(),
            extra: BTreeMap::new(),
        }
    }

    /// The key/value map written to the MCAP metadata record (keys documented in `docs/evidence.md`).
    pub fn to_map(&self) -> BTreeMap<String, String> {
        let mut m = BTreeMap::new();
        m.insert("bench_version".into(), self.bench_version.clone());
        if let Some(rev) = &self.git_revision {
            m.insert("git_revision".into(), rev.clone());
        }
        m.insert("scene_path".into(), self.scene_path.clone());
        m.insert("scene_sha256".into(), self.scene_sha256.clone());
        m.insert("seed".into(), self.seed.to_string());
        m.insert("clock_mode".into(), self.clock_mode.clone());
        // A JSON array keeps arguments with spaces or quotes unambiguous.
        m.insert(
            "fsw_command".into(),
            serde_json::to_string(&self.fsw_command).unwrap_or_else(|_| "[]".into()),
        );
        m.insert("host".into(), self.host.clone());
        m.insert("start_time_utc".into(), self.start_time_utc.clone());
        for (k, v) in &self.extra {
            m.insert(format!("extra.{k}"), v.clone());
        }
        m
    }

    /// Parses the map written by [`Self::to_map`]; missing keys become empty, a bad seed or
    /// command line is reported by name.
    pub fn from_map(m: &BTreeMap<String, String>) -> Result<Self, String> {
        let get = |k: &str| m.get(k).cloned().unwrap_or_default();
        let seed = match m.get("seed") {
            Some(s) => s
                .parse::<u64>()
                .map_err(|e| format!("metadata key seed = {s:?}: {e}"))?,
            None => 0,
        };
        let fsw_command = match m.get("fsw_command") {
            Some(s) => serde_json::from_str::<Vec<String>>(s)
                .map_err(|e| format!("metadata key fsw_command = {s:?}: {e}"))?,
            None => Vec::new(),
        };
        let extra = m
            .iter()
            .filter_map(|(k, v)| k.strip_prefix("extra.").map(|k| (k.to_string(), v.clone())))
            .collect();
        Ok(Self {
            bench_version: get("bench_version"),
            git_revision: m.get("git_revision").cloned(),
            scene_path: get("scene_path"),
            scene_sha256: get("scene_sha256"),
            seed,
            clock_mode: get("clock_mode"),
            fsw_command,
            host: get("host"),
            start_time_utc: get("start_time_utc"),
            extra,
        })
    }
}

/// A rigid pose in the NED world: translation (metres) and rotation as a quaternion `[x, y, z, w]`
/// from the shape's own frame to NED.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GeomPose {
    /// Translation, NED metres.
    pub position: [f64; 3],
    /// Rotation shape frame → NED, `[x, y, z, w]`.
    pub orientation: [f64; 4],
}

impl GeomPose {
    /// The identity pose (shape frame = NED world).
    pub const IDENTITY: GeomPose = GeomPose {
        position: [0.0; 3],
        orientation: [0.0, 0.0, 0.0, 1.0],
    };

    /// A pure translation.
    pub fn at(position: [f64; 3]) -> Self {
        Self {
            position,
            orientation: [0.0, 0.0, 0.0, 1.0],
        }
    }
}

/// Shapes the 3D replay can draw, in the obstacle's own frame (placed by [`ObstacleGeometry::pose`]).
#[derive(Debug, Clone, PartialEq)]
pub enum ShapeGeometry {
    /// Box with these half extents along the frame's axes.
    Box {
        /// Half extents, metres.
        half_extents: [f64; 3],
    },
    /// Sphere centred on the frame origin.
    Sphere {
        /// Radius, metres.
        radius: f64,
    },
    /// Cylinder along the frame's z axis, centred.
    Cylinder {
        /// Radius, metres.
        radius: f64,
        /// Half height, metres.
        half_height: f64,
    },
    /// Capsule along the frame's z axis, centred: a cylinder and two end spheres.
    Capsule {
        /// Radius, metres.
        radius: f64,
        /// Half length of the inner segment, metres.
        half_height: f64,
    },
    /// A wire (power line, guy wire): a polyline of at least two points and its diameter.
    Wire {
        /// Points along the wire, metres (two for a straight span, more for a sagging one).
        points: Vec<[f64; 3]>,
        /// Diameter, metres (kept as metadata; drawn with a constant on-screen width).
        diameter: f64,
    },
    /// Triangle mesh: vertices and index triples into them.
    Mesh {
        /// Vertices, metres.
        vertices: Vec<[f64; 3]>,
        /// Triangles as indices into `vertices`.
        triangles: Vec<[u32; 3]>,
    },
}

/// One obstacle of the 3D scene.
#[derive(Debug, Clone, PartialEq)]
pub struct ObstacleGeometry {
    /// Unique name (the entity id in Foxglove; the same name as in truth records).
    pub name: String,
    /// Placement of the shape's frame in the NED world.
    pub pose: GeomPose,
    /// The shape.
    pub shape: ShapeGeometry,
    /// RGBA colour, 0–1; `None` for the default per shape kind.
    pub color: Option<[f64; 4]>,
}

/// The 3D scene drawn on `/scene`: obstacles and the mission path, NED metres.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct SceneGeometry {
    /// Obstacles (and terrain as a mesh).
    pub obstacles: Vec<ObstacleGeometry>,
    /// Mission waypoints in order, NED metres.
    pub mission: Vec<[f64; 3]>,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn run_metadata_round_trips_through_the_map() {
        let mut meta = RunMetadata::for_run_now(
            "0.1.0",
            "scenes/wire.toml",
            b"scene",
            42,
            "lockstep",
            vec![
                "saa".into(),
                "fly".into(),
                "--port".into(),
                "/dev/pts/3 x".into(),
            ],
        );
        meta.extra.insert("baud".into(), "9600".into());
        let back = RunMetadata::from_map(&meta.to_map());
        assert_eq!(back, Ok(meta));
    }

    #[test]
    fn run_metadata_reports_a_bad_seed_by_key() {
        let mut m = BTreeMap::new();
        m.insert("seed".to_string(), "x".to_string());
        let err = RunMetadata::from_map(&m).err().unwrap_or_default();
        assert!(err.contains("seed"), "{err}");
    }
}
