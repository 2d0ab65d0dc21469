//! The TOML surface syntax of scene files, exactly as written (degrees, unit
//! suffixes, optional keys); every value keeps its byte span for error messages.
//!
//! Every table denies unknown keys. Shapes are optional sub-tables with a manual
//! "exactly one" check in the loader, because `deny_unknown_fields` does not
//! combine with `flatten` or internally tagged enums.

use std::borrow::Cow;
use std::ops::Range;

use schemars::{JsonSchema, Schema, SchemaGenerator};
use serde::Deserialize;
use serde_spanned::Spanned;

/// A value with its byte span in the scene text; its schema is that of `T`.
#[derive(Debug, Clone, Deserialize)]
#[serde(transparent)]
pub struct Sp<T>(pub Spanned<T>);

impl<T> Sp<T> {
    /// The value.
    pub fn v(&self) -> &T {
        self.0.get_ref()
    }
    /// Byte span of the value in the scene text.
    pub fn span(&self) -> Range<usize> {
        self.0.span()
    }
}

impl<T: JsonSchema> JsonSchema for Sp<T> {
    fn inline_schema() -> bool {
        true
    }
    fn schema_name() -> Cow<'static, str> {
        T::schema_name()
    }
    fn json_schema(generator: &mut SchemaGenerator) -> Schema {
        generator.subschema_for::<T>()
    }
}

/// A skybench scene: world, vehicle, sensor, mission and pass criteria. World frame NED
/// (x north, y east, z down, metres; heights above the origin are negative z).
#[derive(Debug, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RawScene {
    /// Short identifier used in reports and test names.
    pub name: Sp<String>,
    /// Free text shown in reports. Default "".
    pub description: Option<String>,
    /// Seed of every random draw of a run. Default 0.
    pub seed: Option<u64>,
    /// Simulated duration of a run, seconds (> 0).
    pub duration_s: Sp<f64>,
    /// Geodetic origin of the world frame. Default: near Braunschweig (52.3192°N, 10.5561°E, 84 m).
    pub origin: Option<RawOrigin>,
    /// The aircraft.
    pub vehicle: Sp<RawVehicle>,
    /// The laser range finder (Opti-Logic RS400 defaults).
    pub sensor: Option<RawSensor>,
    /// Static and moving obstacles.
    #[serde(default)]
    pub obstacles: Vec<Sp<RawObstacle>>,
    /// Terrain heightfield.
    pub terrain: Option<Sp<RawTerrain>>,
    /// The predefined flight path.
    pub mission: Option<Sp<RawMission>>,
    /// A scripted steady turn flown instead of the mission.
    pub manoeuvre: Option<Sp<RawManoeuvre>>,
    /// Wind model. Default: calm.
    pub wind: Option<RawWind>,
    /// Pass criteria.
    pub expect: Option<RawExpect>,
    /// Injected faults. Default: none.
    pub faults: Option<RawFaults>,
    /// How the bench runs this scene (its clock); the command line overrides it.
    pub bench: Option<RawBench>,
}

/// How the bench runs the scene (see `docs/closed-loop.md`, "Choosing the clock").
#[derive(Debug, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RawBench {
    /// "auto" (default: lockstep for a flight software that follows the lockstep rule,
    /// paced time otherwise), "lockstep" or "realtime".
    pub clock: Option<crate::time::ClockChoice>,
    /// Paced runs: sim seconds per wall second (0.01–1000). Default 1.
    pub speed: Option<Sp<f64>>,
    /// Send a TIMESYNC request with every state and count the replies as lockstep
    /// acknowledgements. Default false.
    pub timesync: Option<bool>,
    /// MAVLink 2 signing on the vehicle link: a key file (relative to the scene; 64 hex
    /// digits or a passphrase). `--mavlink-signing-key` overrides it. The key is never
    /// attached to the evidence.
    pub signing_key_file: Option<Sp<String>>,
}

/// Geodetic origin of the world frame (WGS-84).
#[derive(Debug, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RawOrigin {
    /// Latitude, degrees (−90…90). Default 52.3192.
    pub lat_deg: Option<Sp<f64>>,
    /// Longitude, degrees (−180…180). Default 10.5561.
    pub lon_deg: Option<Sp<f64>>,
    /// Altitude of the origin above mean sea level, metres. Default 84.
    pub alt_m: Option<Sp<f64>>,
}

/// The aircraft (P 200 defaults).
#[derive(Debug, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RawVehicle {
    /// Initial position, NED metres (z = −altitude above the origin).
    pub position_m: Sp<[f64; 3]>,
    /// Initial heading χ, degrees from north, clockwise. Default 0.
    pub heading_deg: Option<Sp<f64>>,
    /// Airspeed V, m/s. Default 15.278 (55 km/h).
    pub airspeed_mps: Option<Sp<f64>>,
    /// Allowed airspeed range [min, max], m/s. Default [10, 25].
    pub airspeed_range_mps: Option<Sp<[f64; 2]>>,
    /// Turn-rate limit, degrees/second (> 0). Default 18.
    pub max_turn_rate_dps: Option<Sp<f64>>,
    /// Climb-angle limits [min, max], degrees. Default [−15, 15].
    pub climb_limits_deg: Option<Sp<[f64; 2]>>,
    /// Time constant of the lag on commanded turn rate, seconds (≥ 0). Default 0.3.
    pub turn_lag_s: Option<Sp<f64>>,
    /// Clearance hull. Default: sphere of radius 1 m.
    pub hull: Option<Sp<RawHull>>,
}

/// Vehicle hull: exactly one of `sphere`, `capsule`, `box`.
#[derive(Debug, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RawHull {
    /// Sphere around the reference point.
    pub sphere: Option<Sp<RawSphere>>,
    /// Capsule along the wing (body y axis).
    pub capsule: Option<Sp<RawHullCapsule>>,
    /// Box along body axes.
    #[serde(rename = "box")]
    pub box_: Option<Sp<RawBox>>,
}

/// Capsule hull along the body y axis.
#[derive(Debug, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RawHullCapsule {
    /// Radius, metres (> 0).
    pub radius_m: Sp<f64>,
    /// Half length of the inner segment, metres (≥ 0).
    pub half_length_m: Sp<f64>,
}

/// The laser range finder (Opti-Logic RS400 defaults).
#[derive(Debug, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RawSensor {
    /// Measurement rate, Hz (10–200). Default 10.
    pub rate_hz: Option<Sp<f64>>,
    /// Mount angle α: beam elevation above body x, degrees. Default 0.
    pub mount_alpha_deg: Option<Sp<f64>>,
    /// Mount angle β: beam azimuth from body x, to the right, degrees. Default 0.
    pub mount_beta_deg: Option<Sp<f64>>,
    /// Lever arm reference point → exit aperture, body FRD, metres. Default [0, 0, 0].
    pub lever_arm_m: Option<Sp<[f64; 3]>>,
    /// Full beam divergence, milliradians (> 0). Default 0.4975: with the default
    /// aperture, TAB. 1's 5.00 cm at 100 m (`skybench::beam::RS400_DIVERGENCE_MRAD`).
    pub divergence_mrad: Option<Sp<f64>>,
    /// Beam diameter at the exit aperture, metres (≥ 0). Default 0.005 (ASSUMPTION:
    /// not published; `skybench::beam::RS400_APERTURE_M`).
    pub aperture_m: Option<Sp<f64>>,
    /// Sub-rays sampling the footprint (≥ 1). Default 37.
    pub sub_rays: Option<Sp<u32>>,
    /// Accuracy bound ±, metres (> 0). Default 1.
    pub accuracy_m: Option<Sp<f64>>,
    /// Maximum range, metres (> 0). Default 360.
    pub max_range_m: Option<Sp<f64>>,
    /// Range error model. Default "signal" (σ from the echo's SNR, 0.33 m at the rated maximum range).
    pub noise: Option<Sp<RawNoise>>,
    /// Serial line. Default 9600 8N1.
    pub line: Option<RawLine>,
}

/// Range error model name.
#[derive(Debug, Clone, Copy, Deserialize, JsonSchema, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum RawNoiseModel {
    /// No noise.
    None,
    /// Gaussian, truncated at the accuracy bound.
    Gaussian,
    /// Uniform in ±accuracy.
    Uniform,
    /// From the echo's signal-to-noise ratio (the receiver model), truncated at the accuracy bound.
    Signal,
}

/// Range error model.
#[derive(Debug, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RawNoise {
    /// Model. Default "gaussian" when `sigma_m` is given, else "signal".
    pub model: Option<RawNoiseModel>,
    /// Standard deviation for "gaussian", metres (> 0). Default 0.33 (±1 m ≈ 3σ).
    pub sigma_m: Option<Sp<f64>>,
}

/// Parity name.
#[derive(Debug, Clone, Copy, Deserialize, JsonSchema, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum RawParity {
    /// No parity bit.
    None,
    /// Even parity.
    Even,
    /// Odd parity.
    Odd,
}

/// Serial line settings.
#[derive(Debug, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RawLine {
    /// Baud rate, bit/s (> 0). Default 9600.
    pub baud: Option<Sp<u32>>,
    /// Data bits (5–8). Default 8.
    pub data_bits: Option<Sp<u8>>,
    /// Parity. Default "none".
    pub parity: Option<RawParity>,
    /// Stop bits (1 or 2). Default 1.
    pub stop_bits: Option<Sp<u8>>,
    /// Protocol profile file, relative to the scene file. Default: built-in profile.
    pub profile: Option<Sp<String>>,
}

/// An obstacle: exactly one shape table, optional placement and motion.
#[derive(Debug, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RawObstacle {
    /// Unique name.
    pub name: Sp<String>,
    /// Diffuse reflectivity at 905 nm, 0–1. Default 0.5.
    pub reflectivity: Option<Sp<f64>>,
    /// Box shape.
    #[serde(rename = "box")]
    pub box_: Option<Sp<RawBox>>,
    /// Sphere shape.
    pub sphere: Option<Sp<RawSphere>>,
    /// Vertical cylinder (along the obstacle frame's z axis), centred on the position.
    pub cylinder: Option<Sp<RawCylinder>>,
    /// Vertical capsule, centred on the position.
    pub capsule: Option<Sp<RawCylinder>>,
    /// Thin wire between two points (obstacle frame).
    pub wire: Option<Sp<RawWire>>,
    /// Triangle mesh from a file.
    pub mesh: Option<Sp<RawMesh>>,
    /// Position of the shape's centre (mesh: its file origin), NED metres. Default [0, 0, 0].
    /// Not allowed together with `motion` (the first motion waypoint is the start).
    pub position_m: Option<Sp<[f64; 3]>>,
    /// Rotation [roll, pitch, yaw], degrees, applied Z-Y-X (yaw first). Default [0, 0, 0].
    pub rotation_deg: Option<Sp<[f64; 3]>>,
    /// Motion along waypoints.
    pub motion: Option<Sp<RawMotion>>,
}

/// Box given by its full size.
#[derive(Debug, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RawBox {
    /// Full size along the frame's x, y, z (north, east, down when unrotated), metres (> 0).
    pub size_m: Sp<[f64; 3]>,
}

/// Sphere.
#[derive(Debug, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RawSphere {
    /// Radius, metres (> 0).
    pub radius_m: Sp<f64>,
}

/// Cylinder or capsule along the frame's z axis.
#[derive(Debug, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RawCylinder {
    /// Radius, metres (> 0).
    pub radius_m: Sp<f64>,
    /// Full height, metres (> 0; for a capsule including the caps, ≥ 2·radius).
    pub height_m: Sp<f64>,
}

/// Thin wire (power line, guy wire).
#[derive(Debug, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RawWire {
    /// First end, obstacle frame, metres.
    pub from_m: Sp<[f64; 3]>,
    /// Second end, obstacle frame, metres (≠ from_m).
    pub to_m: Sp<[f64; 3]>,
    /// Diameter, metres (> 0). Default 0.012.
    pub diameter_m: Option<Sp<f64>>,
}

/// Mesh scale: one number or per axis.
#[derive(Debug, Clone, Copy, Deserialize, JsonSchema)]
#[serde(
    untagged,
    expecting = "expected mesh `scale` to be a number or an array [x, y, z] of numbers"
)]
pub enum RawScale {
    /// Uniform scale.
    Uniform(f64),
    /// Per-axis scale, file axes.
    PerAxis([f64; 3]),
}

/// Triangle mesh from a file.
#[derive(Debug, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RawMesh {
    /// OBJ, STL (ascii or binary), glTF or GLB file, relative to the scene file.
    pub file: Sp<String>,
    /// Scale applied in file axes, > 0. Default 1.
    pub scale: Option<Sp<RawScale>>,
    /// File axes are z-up: file (x, y, z) → NED (y, x, −z). Default true. glTF (y-up by
    /// specification) is first converted to z-up.
    pub z_up: Option<bool>,
}

/// Motion of a dynamic obstacle.
#[derive(Debug, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RawMotion {
    /// Waypoints of the obstacle's origin, NED metres (≥ 2; the first is the start).
    pub waypoints_m: Sp<Vec<[f64; 3]>>,
    /// Speed along the path, m/s (> 0).
    pub speed_mps: Sp<f64>,
    /// Loop back to the first waypoint (true) or stop at the last. Default false.
    pub looping: Option<bool>,
}

/// Terrain: exactly one of `heights_m`, `ridge`, `file`.
#[derive(Debug, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RawTerrain {
    /// Name in truth records. Default "terrain".
    pub name: Option<String>,
    /// Reflectivity 0–1. Default 0.3.
    pub reflectivity: Option<Sp<f64>>,
    /// World [north, east] of the grid's (row 0, col 0) corner, metres. Default [0, 0].
    pub corner_m: Option<Sp<[f64; 2]>>,
    /// Extent [north, east] of the grid, metres (> 0). Required.
    pub size_m: Sp<[f64; 2]>,
    /// Inline heights (up, metres above the origin): rows go north, columns east (≥ 2 × 2).
    pub heights_m: Option<Sp<Vec<Vec<f64>>>>,
    /// Generated ridge.
    pub ridge: Option<Sp<RawRidge>>,
    /// CSV heightmap file (rows north, comma-separated heights in metres), relative to the scene file.
    pub file: Option<Sp<String>>,
    /// Grid spacing of generated terrain, metres (> 0). Default 5.
    pub cell_m: Option<Sp<f64>>,
}

/// A straight ridge with a raised-cosine cross-section.
#[derive(Debug, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RawRidge {
    /// A point [north, east] on the crest line, metres.
    pub crest_m: Sp<[f64; 2]>,
    /// Direction of the crest line, degrees from north. Default 90 (crest runs east–west).
    pub axis_deg: Option<Sp<f64>>,
    /// Crest height above the origin, metres (> 0).
    pub height_m: Sp<f64>,
    /// Full base width across the crest, metres (> 0).
    pub width_m: Sp<f64>,
}

/// The predefined flight path.
#[derive(Debug, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RawMission {
    /// Waypoints in order.
    #[serde(default)]
    pub waypoints: Vec<RawWaypoint>,
}

/// A mission waypoint.
#[derive(Debug, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RawWaypoint {
    /// Position, NED metres.
    pub position_m: Sp<[f64; 3]>,
    /// Reached within this horizontal distance, metres (> 0). Default 15.
    pub acceptance_radius_m: Option<Sp<f64>>,
}

/// A steady level turn flown instead of the mission.
#[derive(Debug, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RawManoeuvre {
    /// Turn rate, degrees/second (positive = right, clockwise from above; |rate| ≤ max_turn_rate_dps).
    pub turn_rate_dps: Sp<f64>,
    /// Start of the turn, seconds after start (≥ 0). Default 0.
    pub start_s: Option<Sp<f64>>,
    /// Duration of the turn, seconds (> 0).
    pub duration_s: Sp<f64>,
}

/// Wind: constant vector plus seeded gusts.
#[derive(Debug, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RawWind {
    /// Mean wind the air moves with, NED m/s. Default [0, 0, 0].
    pub mean_mps: Option<Sp<[f64; 3]>>,
    /// Gust standard deviation per axis, m/s (≥ 0). Default 0.
    pub gust_sigma_mps: Option<Sp<f64>>,
    /// Gust correlation time, seconds (> 0). Default 2.
    pub gust_tau_s: Option<Sp<f64>>,
}

/// Pass criteria.
#[derive(Debug, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RawExpect {
    /// A collision fails the run. Default true.
    pub no_collision: Option<bool>,
    /// Minimum safety-zone time clearance / ground speed, seconds (≥ 0). Default 2.
    pub min_safety_time_s: Option<Sp<f64>>,
    /// Minimum clearance hull → obstacle, metres (≥ 0). Default 0.
    pub min_clearance_m: Option<Sp<f64>>,
    /// All mission waypoints must be reached. Default true.
    pub all_waypoints: Option<bool>,
    /// Override of the waypoints' acceptance radius for the verdict, metres (> 0).
    pub waypoint_radius_m: Option<Sp<f64>>,
    /// Mission must be complete within this time, seconds (> 0). Default: duration_s.
    pub max_time_s: Option<Sp<f64>>,
}

/// Injected faults, all off by default (see `docs/faults.md`).
#[derive(Debug, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RawFaults {
    /// Named preset applied first ("none" or "default-mix"); keys given here override it.
    pub preset: Option<Sp<String>>,
    /// Faults of the range finder's measurements.
    pub sensor: Option<RawSensorFaults>,
    /// Faults of the RS400 serial line (both clock modes).
    pub line: Option<RawLineFaults>,
    /// Faults of the MAVLink state stream to the flight software.
    pub mavlink: Option<RawMavlinkFaults>,
    /// A poor GNSS fix: noise and bias on the position sent to the flight software.
    pub gnss: Option<RawGnssFaults>,
}

/// A time window of a fault.
#[derive(Debug, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RawFaultWindow {
    /// Start, seconds after start (≥ 0).
    pub from_s: Sp<f64>,
    /// Length, seconds (> 0).
    pub duration_s: Sp<f64>,
}

/// A stuck-at range: the sensor repeats one range for a while.
#[derive(Debug, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RawStuckFault {
    /// Start, seconds after start (≥ 0).
    pub from_s: Sp<f64>,
    /// Length, seconds (> 0).
    pub duration_s: Sp<f64>,
    /// Range reported while stuck, metres (> 0). Default: the last range reported before.
    pub range_m: Option<Sp<f64>>,
}

/// A burst of extra range noise.
#[derive(Debug, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RawNoiseBurstFault {
    /// Start, seconds after start (≥ 0).
    pub from_s: Sp<f64>,
    /// Length, seconds (> 0).
    pub duration_s: Sp<f64>,
    /// Extra Gaussian noise, metres (> 0).
    pub sigma_m: Sp<f64>,
}

/// Faults of the range finder's measurements.
#[derive(Debug, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RawSensorFaults {
    /// Probability per shot that a dropout burst starts (0–1). Default 0.
    pub dropout_probability: Option<Sp<f64>>,
    /// Shots reported as "no target" per dropout burst (≥ 1). Default 1.
    pub dropout_burst: Option<Sp<u32>>,
    /// Stuck-at range window.
    pub stuck: Option<Sp<RawStuckFault>>,
    /// Probability per shot of a spurious near return (bird, rain drop) (0–1). Default 0.
    pub spurious_probability: Option<Sp<f64>>,
    /// Range of spurious returns [min, max], metres, drawn uniformly (0 < min ≤ max). Default [2, 30].
    pub spurious_range_m: Option<Sp<[f64; 2]>>,
    /// Constant bias added to every range, metres. Default 0.
    pub bias_m: Option<Sp<f64>>,
    /// A window of extra range noise.
    pub noise_burst: Option<Sp<RawNoiseBurstFault>>,
    /// A window in which the sensor sends no frame at all.
    pub silence: Option<Sp<RawFaultWindow>>,
}

/// Faults of the RS400 serial line.
#[derive(Debug, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RawLineFaults {
    /// Probability per byte of one flipped bit (0–1). Default 0.
    pub bit_flip_probability: Option<Sp<f64>>,
    /// Probability per byte that it is lost (0–1). Default 0.
    pub drop_probability: Option<Sp<f64>>,
    /// Probability per byte that it arrives twice (0–1). Default 0.
    pub duplicate_probability: Option<Sp<f64>>,
    /// Probability per byte that a random byte is inserted after it (0–1). Default 0.
    pub insert_probability: Option<Sp<f64>>,
    /// Probability per byte of a framing error: the byte arrives as NUL, as a UART reports it (0–1). Default 0.
    pub framing_error_probability: Option<Sp<f64>>,
    /// A window in which the line carries nothing (a pulled cable).
    pub disconnect: Option<Sp<RawFaultWindow>>,
    /// Added latency of every frame, milliseconds (≥ 0). Default 0.
    pub latency_ms: Option<Sp<f64>>,
    /// Added uniform jitter 0…jitter on top of the latency, milliseconds (≥ 0). Default 0.
    pub jitter_ms: Option<Sp<f64>>,
}

/// Faults of the MAVLink state stream.
#[derive(Debug, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RawMavlinkFaults {
    /// Probability that one tick's state is lost (0–1). Default 0.
    pub loss_probability: Option<Sp<f64>>,
    /// Delay of every state, milliseconds (≥ 0). Default 0.
    pub delay_ms: Option<Sp<f64>>,
    /// Probability that a state is held back behind the next one (0–1). Default 0.
    pub reorder_probability: Option<Sp<f64>>,
}

/// A poor GNSS fix.
#[derive(Debug, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RawGnssFaults {
    /// Gaussian position noise per axis, metres (≥ 0). Default 0.
    pub sigma_m: Option<Sp<f64>>,
    /// Constant position bias, NED metres. Default [0, 0, 0].
    pub bias_m: Option<Sp<[f64; 3]>>,
}
