//! The validated scene model: what every other module of the bench consumes.
//!
//! Everything here is already checked and converted: SI units, angles in
//! **radians**, positions in the world frame (NED, metres, origin at the
//! scene's geodetic origin — see [`crate::frames`]). The TOML surface syntax
//! (degrees, defaults, spans for error messages) lives in the loader; nothing
//! downstream ever sees a raw TOML value.

use std::path::PathBuf;

use nalgebra::{UnitQuaternion, Vector3};

use crate::mesh::MeshSource;
use crate::rs400::{Profile, SerialLine};

/// A world-frame (NED) position or vector, metres or m/s.
pub type Vec3 = Vector3<f64>;

/// A whole scenario: world, vehicle, sensor, mission and pass criteria.
#[derive(Debug, Clone)]
pub struct Scene {
    /// Short identifier, used in reports and test names.
    pub name: String,
    /// Free text shown in reports.
    pub description: String,
    /// Seed of every random draw of a run (noise, gusts, faults).
    pub seed: u64,
    /// Geodetic origin of the NED world frame.
    pub origin: GeoOrigin,
    /// Simulated duration of a run, seconds.
    pub duration_s: f64,
    /// The aircraft.
    pub vehicle: Vehicle,
    /// The laser range finder.
    pub sensor: Sensor,
    /// Static and moving obstacles.
    pub obstacles: Vec<Obstacle>,
    /// Terrain heightfield, if any.
    pub terrain: Option<Terrain>,
    /// Predefined flight path the internal autopilot flies.
    pub mission: Mission,
    /// Scripted manoeuvre that replaces the mission (open-loop studies, FIG. 5).
    pub manoeuvre: Option<Manoeuvre>,
    /// Wind model.
    pub wind: Wind,
    /// Pass criteria.
    pub expect: Expect,
    /// Injected faults (all off by default).
    pub faults: Faults,
    /// How the bench runs the scene (the command line overrides each setting).
    pub bench: BenchSettings,
    /// Directory the scene file lives in; mesh paths are resolved against it.
    pub base_dir: PathBuf,
    /// Path of the scene file itself, when loaded from a file.
    pub source_path: Option<PathBuf>,
}

/// Geodetic origin of the world frame (WGS-84).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GeoOrigin {
    /// Latitude, radians.
    pub lat_rad: f64,
    /// Longitude, radians.
    pub lon_rad: f64,
    /// Altitude above mean sea level of the world origin, metres.
    pub alt_m: f64,
}

/// The aircraft: initial state, performance limits, clearance hull.
#[derive(Debug, Clone)]
pub struct Vehicle {
    /// Initial position, NED metres (z negative above the origin).
    pub position: Vec3,
    /// Initial course/heading χ, radians from north, clockwise positive.
    pub heading_rad: f64,
    /// Airspeed V, m/s (default 55 km/h).
    pub airspeed_mps: f64,
    /// Allowed airspeed range for commanded speed changes, m/s.
    pub airspeed_range_mps: (f64, f64),
    /// Turn-rate limit |dχ/dt|, rad/s (18 °/s for the P 200).
    pub max_turn_rate_rps: f64,
    /// Climb-angle limits (min, max) of γ, radians (min negative = descent).
    pub climb_angle_limits_rad: (f64, f64),
    /// Time constant of the first-order lag on commanded turn rate, seconds
    /// (0 = the commanded rate is flown at once).
    pub turn_lag_s: f64,
    /// Shape used for clearance scoring.
    pub hull: Hull,
}

/// The vehicle's hull for clearance and collision checks, centred on the
/// vehicle's reference point, body axes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Hull {
    /// Sphere (default: 1 m radius for the P 200's 2 m span).
    Sphere {
        /// Radius, metres.
        radius_m: f64,
    },
    /// Capsule along the body y axis (the wing), radius and half length of the segment.
    Capsule {
        /// Radius, metres.
        radius_m: f64,
        /// Half length of the inner segment, metres.
        half_length_m: f64,
    },
    /// Box with half extents along body x, y, z.
    Box {
        /// Half extents, metres.
        half_extents_m: Vec3,
    },
}

/// Statistical model of the range error.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum RangeNoise {
    /// No noise (reported = quantised true range).
    None,
    /// Zero-mean Gaussian with this standard deviation, metres, truncated at the accuracy bound.
    Gaussian {
        /// Standard deviation, metres.
        sigma_m: f64,
    },
    /// Uniform in ±accuracy.
    Uniform,
    /// From the echo's signal-to-noise ratio: σ_R = √(σ₀² + (k/SNR)²), truncated at
    /// the accuracy bound (the receiver model of `docs/beam-model.md`; the default).
    Signal,
}

/// The laser range finder (Opti-Logic RS400 by default).
#[derive(Debug, Clone)]
pub struct Sensor {
    /// Measurement rate, Hz (10–200).
    pub rate_hz: f64,
    /// Mount angle α of eq. (5): elevation of the beam above the body x axis, radians.
    pub mount_alpha_rad: f64,
    /// Mount angle β of eq. (5): azimuth of the beam from the body x axis, radians (to the right positive).
    pub mount_beta_rad: f64,
    /// Lever arm from the vehicle reference point to the exit aperture, body FRD, metres.
    pub lever_arm_m: Vec3,
    /// Full divergence angle of the beam, radians (default 0.4975 mrad: with the
    /// default 5 mm aperture, TAB. 1's 5 cm at 100 m).
    pub divergence_rad: f64,
    /// Diameter of the beam at the exit aperture, metres (default 5 mm, ASSUMPTION).
    pub aperture_m: f64,
    /// Number of sub-rays sampling the footprint.
    pub sub_rays: usize,
    /// Accuracy bound ±, metres (1 m).
    pub accuracy_m: f64,
    /// Maximum range for a bright target, metres (360 m).
    pub max_range_m: f64,
    /// Range error model.
    pub noise: RangeNoise,
    /// Serial line settings (used by the RS400 emulator).
    pub line: SerialLine,
    /// The protocol the emulated RS400 speaks: `line.profile` (or the built-in
    /// profile) with `line`'s serial settings, loaded once by the scene loader so
    /// that no later stage resolves or loads the profile again.
    pub protocol: Profile,
}

/// An obstacle: a shape, how it reflects, and how it moves.
#[derive(Debug, Clone)]
pub struct Obstacle {
    /// Unique name, reported in truth and clearance records.
    pub name: String,
    /// Diffuse reflectivity at 905 nm, 0–1 (white paint ≈ 0.8, concrete ≈ 0.3, black ≈ 0.05).
    pub reflectivity: f64,
    /// Geometry in the obstacle's own frame.
    pub shape: ObstacleShape,
    /// Placement of the shape's frame in the world (at t = 0 for movers).
    pub pose: Placement,
    /// Motion for dynamic obstacles.
    pub motion: Option<Motion>,
}

/// Rigid placement: rotation then translation, world frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Placement {
    /// Translation, NED metres.
    pub translation: Vec3,
    /// Rotation from the obstacle frame to the world frame.
    pub rotation: UnitQuaternion<f64>,
}

impl Placement {
    /// A pure translation.
    pub fn at(translation: Vec3) -> Self {
        Self {
            translation,
            rotation: UnitQuaternion::identity(),
        }
    }
}

/// Obstacle geometry, expressed in the obstacle's frame (see [`Obstacle::pose`]).
#[derive(Debug, Clone)]
pub enum ObstacleShape {
    /// Axis-aligned (in its own frame) box with these half extents.
    Box {
        /// Half extents, metres.
        half_extents_m: Vec3,
    },
    /// Sphere.
    Sphere {
        /// Radius, metres.
        radius_m: f64,
    },
    /// Cylinder along the frame's z axis (vertical in NED when unrotated), centred.
    Cylinder {
        /// Radius, metres.
        radius_m: f64,
        /// Half height, metres.
        half_height_m: f64,
    },
    /// Capsule along the frame's z axis, centred.
    Capsule {
        /// Radius, metres.
        radius_m: f64,
        /// Half length of the inner segment, metres.
        half_height_m: f64,
    },
    /// A thin cylinder between two points (power line, guy wire); points in the obstacle frame.
    Wire {
        /// First end, metres.
        from_m: Vec3,
        /// Second end, metres.
        to_m: Vec3,
        /// Diameter, metres (e.g. 0.012).
        diameter_m: f64,
    },
    /// Triangle mesh loaded from a file.
    Mesh(MeshSource),
}

/// Terrain as a regular heightfield (heights up, metres).
#[derive(Debug, Clone)]
pub struct Terrain {
    /// Name used in truth records.
    pub name: String,
    /// Reflectivity, 0–1.
    pub reflectivity: f64,
    /// Number of rows (north direction) and columns (east direction).
    pub rows: usize,
    /// Number of columns.
    pub cols: usize,
    /// Heights above the world origin (up positive, metres), row-major, rows × cols.
    pub heights_m: Vec<f64>,
    /// North-east extent covered by the grid, metres.
    pub size_m: (f64, f64),
    /// World position of the grid's (row 0, col 0) corner at height 0, NED.
    pub corner: Vec3,
    /// The CSV file the heights were read from (`terrain.file`, resolved against
    /// the scene's directory), kept for the evidence; `None` for inline or generated heights.
    pub file: Option<PathBuf>,
}

/// Motion of a dynamic obstacle along waypoints at constant speed.
#[derive(Debug, Clone)]
pub struct Motion {
    /// Waypoints of the obstacle frame's origin, NED metres (the first is the start).
    pub waypoints: Vec<Vec3>,
    /// Speed along the path, m/s.
    pub speed_mps: f64,
    /// Loop back to the first waypoint (true) or stop at the last (false).
    pub looping: bool,
}

/// The predefined flight path.
#[derive(Debug, Clone, Default)]
pub struct Mission {
    /// Waypoints in order.
    pub waypoints: Vec<Waypoint>,
}

/// One mission waypoint.
#[derive(Debug, Clone, PartialEq)]
pub struct Waypoint {
    /// Position, NED metres.
    pub position: Vec3,
    /// The waypoint counts as reached within this horizontal distance, metres.
    pub acceptance_radius_m: f64,
}

/// A scripted manoeuvre flown instead of the mission.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Manoeuvre {
    /// A steady level turn at this rate (positive = clockwise seen from above, i.e. to the right)
    /// for this long, then straight flight.
    SteadyTurn {
        /// Turn rate dχ/dt, rad/s.
        rate_rps: f64,
        /// Start of the turn, seconds after start.
        start_s: f64,
        /// Duration of the turn, seconds.
        duration_s: f64,
    },
}

/// Wind: a constant vector plus a seeded gust field.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Wind {
    /// Mean wind the air moves with, NED m/s (a wind *from* the west is +y).
    pub mean: Vec3,
    /// Standard deviation of the gusts per axis, m/s (0 = no gusts).
    pub gust_sigma_mps: f64,
    /// Correlation time of the gusts, seconds.
    pub gust_tau_s: f64,
}

impl Default for Wind {
    fn default() -> Self {
        Self {
            mean: Vec3::zeros(),
            gust_sigma_mps: 0.0,
            gust_tau_s: 2.0,
        }
    }
}

/// A scene's `[bench]` table: the clock it asks for, the signing key file. `None` = the
/// bench's default.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct BenchSettings {
    /// The clock (`auto` when unset).
    pub clock: Option<crate::time::ClockChoice>,
    /// Pacing factor of paced runs (1 when unset).
    pub speed: Option<f64>,
    /// TIMESYNC with every state, replies counted as acknowledgements.
    pub timesync: Option<bool>,
    /// The MAVLink 2 signing key file, resolved against the scene's directory; read
    /// (and checked) by the run, not by the loader.
    pub signing_key_file: Option<std::path::PathBuf>,
}

/// Pass criteria of a run.
#[derive(Debug, Clone, PartialEq)]
pub struct Expect {
    /// A collision fails the run.
    pub no_collision: bool,
    /// Minimum safety-zone time t = clearance / ground speed, seconds (paper: 2 s).
    pub min_safety_time_s: f64,
    /// Minimum clearance from hull to any obstacle, metres (0 = only collision counts).
    pub min_clearance_m: f64,
    /// All mission waypoints must be reached.
    pub all_waypoints: bool,
    /// Override of the waypoints' acceptance radius for the verdict, metres.
    pub waypoint_radius_m: Option<f64>,
    /// The mission must be complete within this time, seconds (default: the scene's duration).
    pub max_time_s: Option<f64>,
}

impl Default for Expect {
    fn default() -> Self {
        Self {
            no_collision: true,
            min_safety_time_s: 2.0,
            min_clearance_m: 0.0,
            all_waypoints: true,
            waypoint_radius_m: None,
            max_time_s: None,
        }
    }
}

/// Injected faults of a run, all off by default (see `docs/faults.md`).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Faults {
    /// The preset the scene named, if any ("default-mix").
    pub preset: Option<String>,
    /// Faults of the range finder's measurements.
    pub sensor: SensorFaults,
    /// Faults of the RS400 serial line.
    pub line: LineFaults,
    /// Faults of the MAVLink state stream.
    pub mavlink: MavlinkFaults,
    /// A poor GNSS fix on the state sent to the flight software.
    pub gnss: GnssFaults,
}

/// A time window [from, from + duration) of sim time, seconds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FaultWindow {
    /// Start, seconds.
    pub from_s: f64,
    /// Length, seconds.
    pub duration_s: f64,
}

impl FaultWindow {
    /// Sim time `t_s` lies in the window.
    pub fn contains(&self, t_s: f64) -> bool {
        t_s >= self.from_s && t_s < self.from_s + self.duration_s
    }
}

/// Faults of the range finder's measurements.
#[derive(Debug, Clone, PartialEq)]
pub struct SensorFaults {
    /// Probability per shot that a dropout burst starts.
    pub dropout_probability: f64,
    /// Shots reported as "no target" per burst (≥ 1).
    pub dropout_burst: u32,
    /// Stuck-at window and the range held (None: the last range reported before it).
    pub stuck: Option<(FaultWindow, Option<f64>)>,
    /// Probability per shot of a spurious near return.
    pub spurious_probability: f64,
    /// Uniform range of spurious returns (min, max), metres.
    pub spurious_range_m: (f64, f64),
    /// Constant bias added to every range, metres.
    pub bias_m: f64,
    /// A window of extra Gaussian noise and its sigma, metres.
    pub noise_burst: Option<(FaultWindow, f64)>,
    /// A window without any frame.
    pub silence: Option<FaultWindow>,
}

impl Default for SensorFaults {
    fn default() -> Self {
        Self {
            dropout_probability: 0.0,
            dropout_burst: 1,
            stuck: None,
            spurious_probability: 0.0,
            spurious_range_m: (2.0, 30.0),
            bias_m: 0.0,
            noise_burst: None,
            silence: None,
        }
    }
}

/// Faults of the RS400 serial line (probabilities per byte).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct LineFaults {
    /// One flipped bit.
    pub bit_flip_probability: f64,
    /// Byte lost.
    pub drop_probability: f64,
    /// Byte arrives twice.
    pub duplicate_probability: f64,
    /// A random byte inserted after it.
    pub insert_probability: f64,
    /// Framing error: the byte arrives as NUL.
    pub framing_error_probability: f64,
    /// A window in which the line carries nothing.
    pub disconnect: Option<FaultWindow>,
    /// Added latency of every frame, seconds.
    pub latency_s: f64,
    /// Added uniform jitter on top of the latency, seconds.
    pub jitter_s: f64,
}

/// Faults of the MAVLink state stream.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct MavlinkFaults {
    /// Probability that one tick's state is lost.
    pub loss_probability: f64,
    /// Delay of every state, seconds.
    pub delay_s: f64,
    /// Probability that a state is held back behind the next one.
    pub reorder_probability: f64,
}

/// A poor GNSS fix.
#[derive(Debug, Clone, PartialEq)]
pub struct GnssFaults {
    /// Gaussian noise per axis, metres.
    pub sigma_m: f64,
    /// Constant bias, NED metres.
    pub bias_m: Vec3,
}

impl Default for GnssFaults {
    fn default() -> Self {
        Self {
            sigma_m: 0.0,
            bias_m: Vec3::zeros(),
        }
    }
}
