//! Scene loader: TOML text → [`RawScene`] → checked, converted [`Scene`].
//!
//! Conversion applies the documented defaults, converts degrees to radians and
//! checks every value, reporting errors at the span of the offending value.

use std::collections::HashMap;
use std::ops::Range;
use std::path::{Path, PathBuf};

use nalgebra::UnitQuaternion;

use super::error::SceneError;
use super::model::*;
use super::raw::*;
use crate::input_file::{self, InputKind};
use crate::mesh::MeshSource;
use crate::rs400::{Parity, Profile, SerialLine, check_line_capacity, max_frame_len};

/// Default airspeed: 55 km/h, the P 200's average speed.
pub const DEFAULT_AIRSPEED_MPS: f64 = 55.0 / 3.6;
/// Default origin latitude, degrees (Braunschweig-Wolfsburg airfield).
pub const DEFAULT_LAT_DEG: f64 = 52.3192;
/// Default origin longitude, degrees.
pub const DEFAULT_LON_DEG: f64 = 10.5561;
/// Default origin altitude above MSL, metres.
pub const DEFAULT_ALT_M: f64 = 84.0;

/// Reads and loads a scene file; mesh and terrain files resolve against its directory.
pub fn load_file(path: &Path) -> Result<Scene, SceneError> {
    let bytes = input_file::read(path, InputKind::Scene).map_err(|error| SceneError::Read {
        path: path.to_path_buf(),
        error,
    })?;
    let text = String::from_utf8(bytes).map_err(|e| {
        // Binary or mis-encoded input: name the line and column of the first
        // bad byte (the text before it is valid, so its offsets hold in the lossy copy).
        let at = e.utf8_error().valid_up_to();
        let byte = e.as_bytes().get(at).copied().unwrap_or(0);
        let lossy = String::from_utf8_lossy(e.as_bytes());
        SceneError::at(
            &path.display().to_string(),
            &lossy,
            at..at + 1,
            format!(
                "not UTF-8 text: byte 0x{byte:02x} at offset {at} (a scene is a UTF-8 TOML file)"
            ),
        )
    })?;
    let base = path.parent().map(Path::to_path_buf).unwrap_or_default();
    let base = if base.as_os_str().is_empty() {
        PathBuf::from(".")
    } else {
        base
    };
    let mut scene = load_str(&text, &path.display().to_string(), &base)?;
    scene.source_path = Some(path.to_path_buf());
    Ok(scene)
}

/// Loads a scene from text; `origin_name` names it in errors, `base_dir` resolves file paths.
pub fn load_str(text: &str, origin_name: &str, base_dir: &Path) -> Result<Scene, SceneError> {
    let cx = Cx {
        text,
        origin: origin_name,
        base: base_dir,
    };
    let raw: RawScene = toml::from_str(text).map_err(|e| {
        let span = e.span().unwrap_or(0..0);
        cx.err(span, e.message().trim_end().to_string())
    })?;
    cx.scene(raw)
}

mod faults;
pub use faults::{FAULT_PRESETS, default_mix, override_faults};

/// Largest magnitude of a length or position, metres (1000 km: any real flight area;
/// far beyond it f32 geometry and the geodetic conversion stop meaning anything).
pub const MAX_LENGTH_M: f64 = 1e6;
/// Largest magnitude of a terrain height (and of the origin's altitude), metres.
pub const MAX_HEIGHT_M: f64 = 1e5;
/// Largest magnitude of a speed (airspeed, mover, wind, gust σ), m/s.
pub const MAX_SPEED_MPS: f64 = 1e3;
/// Largest time (durations, windows, time constants), seconds (about 11.6 days).
pub const MAX_TIME_S: f64 = 1e6;
/// Largest magnitude of an angle, degrees.
pub const MAX_ANGLE_DEG: f64 = 1e6;
/// Largest magnitude of an angular rate, degrees per second.
pub const MAX_RATE_DPS: f64 = 3600.0;
/// Largest magnitude of a frequency, Hz.
pub const MAX_FREQ_HZ: f64 = 1e6;
/// Most heights in a terrain grid (inline, CSV or generated ridge).
pub const MAX_TERRAIN_POINTS: usize = 4_000_000;
/// Most sub-rays per shot (the beam model's limit).
pub const MAX_SUB_RAYS: usize = 4096;
/// Divergence bound (exclusive), mrad: the beam model's cone is under 0.1 rad.
pub const MAX_DIVERGENCE_MRAD: f64 = 100.0;
/// Exit aperture bound (exclusive), metres.
pub const MAX_APERTURE_M: f64 = 1.0;
/// Most mission waypoints: MAVLink's MISSION_COUNT is a u16.
pub const MAX_WAYPOINTS: usize = u16::MAX as usize;

/// The magnitude bound of a key by its unit suffix: every key carries its unit, so one rule
/// bounds every number a scene holds. Absurd magnitudes (1e300 m) are finite but make the
/// f32 geometry, parry and the scorer produce garbage or panic; they are refused here.
fn unit_bound(key: &str) -> Option<(f64, &'static str)> {
    let k = key.trim_end_matches(|c: char| c == ']' || c.is_ascii_digit() || c == '[');
    if k.ends_with("_mps") {
        Some((MAX_SPEED_MPS, "m/s"))
    } else if k.ends_with("_dps") {
        Some((MAX_RATE_DPS, "°/s"))
    } else if k.ends_with("_hz") {
        Some((MAX_FREQ_HZ, "Hz"))
    } else if k.ends_with("_deg") {
        Some((MAX_ANGLE_DEG, "°"))
    } else if k.ends_with("alt_m") {
        Some((MAX_HEIGHT_M, "m"))
    } else if k.ends_with("_m") {
        Some((MAX_LENGTH_M, "m"))
    } else if k.ends_with("_s") {
        Some((MAX_TIME_S, "s"))
    } else {
        None
    }
}

/// A number for a message: exponent form when huge or tiny (1e300 is not 301 digits).
fn show(x: f64) -> String {
    if x != 0.0 && !(1e-6..1e15).contains(&x.abs()) {
        format!("{x:e}")
    } else {
        format!("{x}")
    }
}

/// Conversion context: the text for locating errors, the base for files.
struct Cx<'a> {
    text: &'a str,
    origin: &'a str,
    base: &'a Path,
}

type R<T> = Result<T, SceneError>;

impl Cx<'_> {
    fn err(&self, span: Range<usize>, msg: String) -> SceneError {
        SceneError::at(self.origin, self.text, span, msg)
    }

    /// A finite number, within the bound of the key's unit (see [`unit_bound`]).
    fn num(&self, v: &Sp<f64>, key: &str) -> R<f64> {
        let x = *v.v();
        if !x.is_finite() {
            return Err(self.err(v.span(), format!("{key} must be a finite number, got {x}")));
        }
        match unit_bound(key) {
            Some((max, unit)) if x.abs() > max => Err(self.err(
                v.span(),
                format!("{key} must be within ±{max} {unit}, got {}", show(x)),
            )),
            _ => Ok(x),
        }
    }

    /// A finite number > 0.
    fn pos(&self, v: &Sp<f64>, key: &str) -> R<f64> {
        let x = self.num(v, key)?;
        if x > 0.0 {
            Ok(x)
        } else {
            Err(self.err(v.span(), format!("{key} must be > 0, got {x}")))
        }
    }

    /// A finite number ≥ 0.
    fn nonneg(&self, v: &Sp<f64>, key: &str) -> R<f64> {
        let x = self.num(v, key)?;
        if x >= 0.0 {
            Ok(x)
        } else {
            Err(self.err(v.span(), format!("{key} must be ≥ 0, got {x}")))
        }
    }

    /// Optional value through a check, else the default.
    fn opt(
        &self,
        v: &Option<Sp<f64>>,
        key: &str,
        default: f64,
        check: fn(&Self, &Sp<f64>, &str) -> R<f64>,
    ) -> R<f64> {
        v.as_ref().map_or(Ok(default), |v| check(self, v, key))
    }

    /// An optional value through a check, else the default; it must be below `max`.
    #[allow(clippy::too_many_arguments)]
    fn below(
        &self,
        v: &Option<Sp<f64>>,
        key: &str,
        default: f64,
        check: fn(&Self, &Sp<f64>, &str) -> R<f64>,
        max: f64,
        unit: &str,
    ) -> R<f64> {
        let x = self.opt(v, key, default, check)?;
        match v {
            Some(v) if x >= max => Err(self.err(
                v.span(),
                format!("{key} must be below {max} {unit}, got {x}"),
            )),
            _ => Ok(x),
        }
    }

    /// A finite number in [lo, hi].
    fn range(&self, v: &Sp<f64>, key: &str, lo: f64, hi: f64, unit: &str) -> R<f64> {
        let x = self.num(v, key)?;
        if (lo..=hi).contains(&x) {
            Ok(x)
        } else {
            Err(self.err(
                v.span(),
                format!("{key} must be within {lo}–{hi} {unit}, got {x}"),
            ))
        }
    }

    /// Finite components, each within the bound of the key's unit (see [`unit_bound`]).
    fn finite_n<const N: usize>(&self, v: &Sp<[f64; N]>, key: &str) -> R<[f64; N]> {
        let a = *v.v();
        if let Some(i) = a.iter().position(|c| !c.is_finite()) {
            return Err(self.err(
                v.span(),
                format!("{key}[{i}] must be a finite number, got {}", a[i]),
            ));
        }
        if let Some((max, unit)) = unit_bound(key)
            && let Some(i) = a.iter().position(|c| c.abs() > max)
        {
            return Err(self.err(
                v.span(),
                format!(
                    "{key}[{i}] must be within ±{max} {unit}, got {}",
                    show(a[i])
                ),
            ));
        }
        Ok(a)
    }

    fn vec3(&self, v: &Sp<[f64; 3]>, key: &str) -> R<Vec3> {
        Ok(Vec3::from(self.finite_n(v, key)?))
    }

    fn scene(&self, raw: RawScene) -> R<Scene> {
        let duration_s = self.pos(&raw.duration_s, "duration_s")?;
        let name = raw.name.v().trim().to_string();
        if name.is_empty() {
            return Err(self.err(raw.name.span(), "name must not be empty".into()));
        }
        let origin = self.origin_of(raw.origin.as_ref())?;
        let vehicle = self.vehicle(raw.vehicle.v())?;
        let sensor = self.sensor(raw.sensor.as_ref())?;

        let mut obstacles = Vec::with_capacity(raw.obstacles.len());
        let mut names: HashMap<String, usize> = HashMap::new();
        for (i, o) in raw.obstacles.iter().enumerate() {
            let ob = self.obstacle(o, i)?;
            let line = self.line_of(o.v().name.span());
            if let Some(first) = names.insert(ob.name.clone(), line) {
                return Err(self.err(
                    o.v().name.span(),
                    format!("duplicate obstacle name `{}` (first used on line {first}); names must be unique", ob.name),
                ));
            }
            obstacles.push(ob);
        }
        let terrain = raw.terrain.as_ref().map(|t| self.terrain(t)).transpose()?;
        if let (Some(t), Some(raw_t)) = (&terrain, &raw.terrain)
            && names.contains_key(&t.name)
        {
            return Err(self.err(
                raw_t.span(),
                format!("terrain name `{}` is also an obstacle name", t.name),
            ));
        }

        let mut mission = Mission::default();
        if let Some(m) = &raw.mission {
            let wps = &m.v().waypoints;
            // MISSION_COUNT is a u16: more would be served truncated to the flight software.
            if let Some(w) = wps.get(MAX_WAYPOINTS) {
                return Err(self.err(
                    w.position_m.span(),
                    format!(
                        "mission.waypoints: {} waypoints, more than the {MAX_WAYPOINTS} a MAVLink mission can hold",
                        wps.len()
                    ),
                ));
            }
            for (i, w) in wps.iter().enumerate() {
                let key = format!("mission.waypoints[{i}]");
                let position = self.vec3(&w.position_m, &format!("{key}.position_m"))?;
                // The flight software gets the waypoint as latitude/longitude: one that
                // leaves the globe's range would be clamped (a different mission), so refuse it.
                let g = crate::frames::ned_to_geodetic(&origin, &position);
                let (lat, lon) = (g.lat_rad.to_degrees(), g.lon_rad.to_degrees());
                if !(lat.abs() <= 90.0 && lon.abs() <= 180.0) {
                    return Err(self.err(
                        w.position_m.span(),
                        format!(
                            "{key}.position_m lies at latitude {lat:.6}°, longitude {lon:.6}° from the origin: outside ±90°/±180°, so the mission sent to the flight software would not be this one"
                        ),
                    ));
                }
                mission.waypoints.push(Waypoint {
                    position,
                    acceptance_radius_m: self.opt(
                        &w.acceptance_radius_m,
                        &format!("{key}.acceptance_radius_m"),
                        15.0,
                        Self::pos,
                    )?,
                });
            }
        }
        let manoeuvre = match &raw.manoeuvre {
            None => None,
            Some(m) => {
                let mv = m.v();
                let rate = self.num(&mv.turn_rate_dps, "manoeuvre.turn_rate_dps")?;
                if rate.to_radians().abs() > vehicle.max_turn_rate_rps * (1.0 + 1e-12) {
                    return Err(self.err(
                        mv.turn_rate_dps.span(),
                        format!(
                            "manoeuvre.turn_rate_dps {rate} exceeds the vehicle's max_turn_rate_dps {}",
                            vehicle.max_turn_rate_rps.to_degrees()
                        ),
                    ));
                }
                Some(Manoeuvre::SteadyTurn {
                    rate_rps: rate.to_radians(),
                    start_s: self.opt(&mv.start_s, "manoeuvre.start_s", 0.0, Self::nonneg)?,
                    duration_s: self.pos(&mv.duration_s, "manoeuvre.duration_s")?,
                })
            }
        };
        if mission.waypoints.is_empty() && manoeuvre.is_none() {
            let span = raw.mission.as_ref().map_or(0..0, |m| m.span());
            return Err(self.err(
                span,
                "the scene needs something to fly: add [[mission.waypoints]] or a [manoeuvre]"
                    .into(),
            ));
        }

        let wind = match &raw.wind {
            None => Wind::default(),
            Some(w) => Wind {
                mean: match &w.mean_mps {
                    Some(v) => self.vec3(v, "wind.mean_mps")?,
                    None => Vec3::zeros(),
                },
                gust_sigma_mps: self.opt(
                    &w.gust_sigma_mps,
                    "wind.gust_sigma_mps",
                    0.0,
                    Self::nonneg,
                )?,
                gust_tau_s: self.opt(&w.gust_tau_s, "wind.gust_tau_s", 2.0, Self::pos)?,
            },
        };
        let expect = match &raw.expect {
            None => Expect::default(),
            Some(e) => {
                let d = Expect::default();
                Expect {
                    no_collision: e.no_collision.unwrap_or(d.no_collision),
                    min_safety_time_s: self.opt(
                        &e.min_safety_time_s,
                        "expect.min_safety_time_s",
                        d.min_safety_time_s,
                        Self::nonneg,
                    )?,
                    min_clearance_m: self.opt(
                        &e.min_clearance_m,
                        "expect.min_clearance_m",
                        0.0,
                        Self::nonneg,
                    )?,
                    all_waypoints: e.all_waypoints.unwrap_or(d.all_waypoints),
                    waypoint_radius_m: e
                        .waypoint_radius_m
                        .as_ref()
                        .map(|v| self.pos(v, "expect.waypoint_radius_m"))
                        .transpose()?,
                    max_time_s: e
                        .max_time_s
                        .as_ref()
                        .map(|v| self.pos(v, "expect.max_time_s"))
                        .transpose()?,
                }
            }
        };

        Ok(Scene {
            name,
            description: raw.description.unwrap_or_default(),
            seed: raw.seed.unwrap_or(0),
            origin,
            duration_s,
            vehicle,
            sensor,
            obstacles,
            terrain,
            mission,
            manoeuvre,
            wind,
            expect,
            faults: self.faults(raw.faults.as_ref())?,
            bench: match &raw.bench {
                None => BenchSettings::default(),
                Some(b) => {
                    BenchSettings {
                        clock: b.clock,
                        speed: match &b.speed {
                            None => None,
                            Some(v) => {
                                let x = self.num(v, "bench.speed")?;
                                Some(crate::time::check_speed(x).map_err(|why| {
                                    self.err(v.span(), format!("bench.speed: {why}"))
                                })?)
                            }
                        },
                        timesync: b.timesync,
                        // Resolved, not read: the run reads it (and names it when it
                        // is bad). A scene unpacked from evidence has no key file (the
                        // evidence never holds it) and must still load for reports.
                        signing_key_file: b
                            .signing_key_file
                            .as_ref()
                            .map(|p| self.base.join(p.v())),
                    }
                }
            },
            base_dir: self.base.to_path_buf(),
            source_path: None,
        })
    }

    fn line_of(&self, span: Range<usize>) -> usize {
        self.text
            .get(..span.start)
            .map_or(0, |s| s.matches('\n').count())
            + 1
    }

    fn origin_of(&self, o: Option<&RawOrigin>) -> R<GeoOrigin> {
        let (lat, lon, alt) = match o {
            None => (DEFAULT_LAT_DEG, DEFAULT_LON_DEG, DEFAULT_ALT_M),
            Some(o) => (
                o.lat_deg.as_ref().map_or(Ok(DEFAULT_LAT_DEG), |v| {
                    self.range(v, "origin.lat_deg", -90.0, 90.0, "degrees")
                })?,
                o.lon_deg.as_ref().map_or(Ok(DEFAULT_LON_DEG), |v| {
                    self.range(v, "origin.lon_deg", -180.0, 180.0, "degrees")
                })?,
                self.opt(&o.alt_m, "origin.alt_m", DEFAULT_ALT_M, Self::num)?,
            ),
        };
        Ok(GeoOrigin {
            lat_rad: lat.to_radians(),
            lon_rad: lon.to_radians(),
            alt_m: alt,
        })
    }

    fn vehicle(&self, v: &RawVehicle) -> R<Vehicle> {
        let position = self.vec3(&v.position_m, "vehicle.position_m")?;
        let heading = self.opt(&v.heading_deg, "vehicle.heading_deg", 0.0, Self::num)?;
        let airspeed = self.opt(
            &v.airspeed_mps,
            "vehicle.airspeed_mps",
            DEFAULT_AIRSPEED_MPS,
            Self::pos,
        )?;
        let (lo, hi) = match &v.airspeed_range_mps {
            None => (10.0, 25.0),
            Some(r) => {
                let [lo, hi] = self.finite_n(r, "vehicle.airspeed_range_mps")?;
                if !(lo > 0.0 && lo <= hi) {
                    return Err(self.err(
                        r.span(),
                        format!("vehicle.airspeed_range_mps must be [min, max] with 0 < min ≤ max, got [{lo}, {hi}]"),
                    ));
                }
                (lo, hi)
            }
        };
        if !(lo..=hi).contains(&airspeed) {
            // Blame the airspeed if given, else the range that excludes the default.
            let span = match (&v.airspeed_mps, &v.airspeed_range_mps) {
                (Some(a), _) => a.span(),
                (None, Some(r)) => r.span(),
                (None, None) => 0..0,
            };
            return Err(self.err(
                span,
                format!("vehicle.airspeed_mps {airspeed} lies outside vehicle.airspeed_range_mps [{lo}, {hi}]"),
            ));
        }
        let turn = self.opt(
            &v.max_turn_rate_dps,
            "vehicle.max_turn_rate_dps",
            18.0,
            Self::pos,
        )?;
        let (cmin, cmax) = match &v.climb_limits_deg {
            None => (-15.0, 15.0),
            Some(c) => {
                let [a, b] = self.finite_n(c, "vehicle.climb_limits_deg")?;
                if a > b {
                    return Err(self.err(
                        c.span(),
                        format!("vehicle.climb_limits_deg must be [min, max] with min ≤ max, got [{a}, {b}]"),
                    ));
                }
                // The airframe flies level between them: min ≤ 0 ≤ max, strictly inside ±90°.
                if a <= -90.0 || b >= 90.0 || a > 0.0 || b < 0.0 {
                    return Err(self.err(
                        c.span(),
                        format!("vehicle.climb_limits_deg must be [min, max] with −90° < min ≤ 0 ≤ max < 90°, got [{a}, {b}]"),
                    ));
                }
                (a, b)
            }
        };
        let hull = match &v.hull {
            None => Hull::Sphere { radius_m: 1.0 },
            Some(h) => {
                let hv = h.v();
                let given: Vec<&str> = [
                    hv.sphere.as_ref().map(|_| "sphere"),
                    hv.capsule.as_ref().map(|_| "capsule"),
                    hv.box_.as_ref().map(|_| "box"),
                ]
                .into_iter()
                .flatten()
                .collect();
                if given.len() != 1 {
                    return Err(self.err(
                        h.span(),
                        format!(
                            "vehicle.hull needs exactly one of `sphere`, `capsule`, `box`, found {}",
                            list_or_none(&given)
                        ),
                    ));
                }
                if let Some(s) = &hv.sphere {
                    Hull::Sphere {
                        radius_m: self.pos(&s.v().radius_m, "vehicle.hull.sphere.radius_m")?,
                    }
                } else if let Some(c) = &hv.capsule {
                    Hull::Capsule {
                        radius_m: self.pos(&c.v().radius_m, "vehicle.hull.capsule.radius_m")?,
                        half_length_m: self
                            .nonneg(&c.v().half_length_m, "vehicle.hull.capsule.half_length_m")?,
                    }
                } else if let Some(b) = &hv.box_ {
                    Hull::Box {
                        half_extents_m: self.size3(&b.v().size_m, "vehicle.hull.box.size_m")? / 2.0,
                    }
                } else {
                    Hull::Sphere { radius_m: 1.0 }
                }
            }
        };
        Ok(Vehicle {
            position,
            heading_rad: heading.to_radians(),
            airspeed_mps: airspeed,
            airspeed_range_mps: (lo, hi),
            max_turn_rate_rps: turn.to_radians(),
            climb_angle_limits_rad: (cmin.to_radians(), cmax.to_radians()),
            turn_lag_s: self.opt(&v.turn_lag_s, "vehicle.turn_lag_s", 0.3, Self::nonneg)?,
            hull,
        })
    }

    /// A full size with every component > 0.
    fn size3(&self, v: &Sp<[f64; 3]>, key: &str) -> R<Vec3> {
        let a = self.finite_n(v, key)?;
        if let Some(i) = a.iter().position(|&c| c <= 0.0) {
            return Err(self.err(v.span(), format!("{key}[{i}] must be > 0, got {}", a[i])));
        }
        Ok(Vec3::from(a))
    }

    /// Completes the line from the protocol profile (the scene's own
    /// `[sensor.line]` keys win over the profile's serial settings) and
    /// refuses a sensor rate the line cannot carry, with the numbers.
    /// Returns the line and the profile merged with it (the scene's protocol).
    fn line_with_profile(
        &self,
        s: &RawSensor,
        mut line: SerialLine,
        rate_hz: f64,
    ) -> R<(SerialLine, Profile)> {
        let raw = s.line.as_ref();
        let profile_span = raw
            .and_then(|l| l.profile.as_ref())
            .map(|p| p.span())
            .unwrap_or(0..0);
        let profile = Profile::load(line.profile.as_deref()).map_err(|e| {
            self.err(
                profile_span.clone(),
                format!("sensor.line.profile: {}", crate::error_chain(&e)),
            )
        })?;
        // The device refuses a rate outside the profile's range when a run starts.
        let d = &profile.device;
        if !(rate_hz >= d.rate_min_hz && rate_hz <= d.rate_max_hz) {
            let span = s
                .rate_hz
                .as_ref()
                .map_or(profile_span.clone(), |v| v.span());
            return Err(self.err(
                span,
                format!(
                    "sensor.rate_hz {rate_hz} Hz is outside the protocol profile's {}–{} Hz",
                    d.rate_min_hz, d.rate_max_hz
                ),
            ));
        }
        let from_profile = profile.serial_line();
        if raw.is_none_or(|l| l.baud.is_none()) {
            line.baud = from_profile.baud;
        }
        if raw.is_none_or(|l| l.data_bits.is_none()) {
            line.data_bits = from_profile.data_bits;
        }
        if raw.is_none_or(|l| l.parity.is_none()) {
            line.parity = from_profile.parity;
        }
        if raw.is_none_or(|l| l.stop_bits.is_none()) {
            line.stop_bits = from_profile.stop_bits;
        }
        let protocol = profile.with_line(&line);
        let frame_len = max_frame_len(&protocol);
        if let Err(e) = check_line_capacity(rate_hz, frame_len, &line) {
            // Point at the rate when the scene sets it, else at the baud, else the profile.
            let span = s
                .rate_hz
                .as_ref()
                .map(|v| v.span())
                .or_else(|| raw.and_then(|l| l.baud.as_ref()).map(|b| b.span()))
                .unwrap_or(profile_span);
            return Err(self.err(span, format!("sensor.rate_hz: {e}")));
        }
        Ok((line, protocol))
    }

    fn sensor(&self, s: Option<&RawSensor>) -> R<Sensor> {
        let empty;
        let s = match s {
            Some(s) => s,
            None => {
                empty = RawSensor {
                    rate_hz: None,
                    mount_alpha_deg: None,
                    mount_beta_deg: None,
                    lever_arm_m: None,
                    divergence_mrad: None,
                    aperture_m: None,
                    sub_rays: None,
                    accuracy_m: None,
                    max_range_m: None,
                    noise: None,
                    line: None,
                };
                &empty
            }
        };
        let rate_hz = s.rate_hz.as_ref().map_or(Ok(10.0), |v| {
            self.range(v, "sensor.rate_hz", 10.0, 200.0, "Hz (RS400)")
        })?;
        let sub_rays = match &s.sub_rays {
            None => 37,
            Some(v) if *v.v() >= 1 && (*v.v() as usize) <= MAX_SUB_RAYS => *v.v() as usize,
            Some(v) if *v.v() >= 1 => {
                return Err(self.err(
                    v.span(),
                    format!(
                        "sensor.sub_rays must be at most {MAX_SUB_RAYS} (the beam model's layout), got {}",
                        v.v()
                    ),
                ));
            }
            Some(v) => {
                return Err(self.err(
                    v.span(),
                    format!("sensor.sub_rays must be ≥ 1, got {}", v.v()),
                ));
            }
        };
        let accuracy_m = self.opt(&s.accuracy_m, "sensor.accuracy_m", 1.0, Self::pos)?;
        let noise = match &s.noise {
            None => RangeNoise::Signal,
            Some(n) => match n.v().model.unwrap_or(if n.v().sigma_m.is_some() {
                RawNoiseModel::Gaussian
            } else {
                RawNoiseModel::Signal
            }) {
                RawNoiseModel::Gaussian => RangeNoise::Gaussian {
                    sigma_m: self.opt(&n.v().sigma_m, "sensor.noise.sigma_m", 0.33, Self::pos)?,
                },
                other => {
                    if let Some(sig) = &n.v().sigma_m {
                        return Err(self.err(
                            sig.span(),
                            format!("sensor.noise.sigma_m applies only to model \"gaussian\", not {other:?}"),
                        ));
                    }
                    match other {
                        RawNoiseModel::None => RangeNoise::None,
                        RawNoiseModel::Uniform => RangeNoise::Uniform,
                        _ => RangeNoise::Signal,
                    }
                }
            },
        };
        let line = match &s.line {
            None => SerialLine {
                baud: 9600,
                data_bits: 8,
                parity: Parity::None,
                stop_bits: 1,
                profile: None,
            },
            Some(l) => SerialLine {
                baud: match &l.baud {
                    None => 9600,
                    Some(b) if *b.v() > 0 => *b.v(),
                    Some(b) => {
                        return Err(self.err(b.span(), "sensor.line.baud must be > 0".into()));
                    }
                },
                data_bits: match &l.data_bits {
                    None => 8,
                    Some(b) if (5..=8).contains(b.v()) => *b.v(),
                    Some(b) => {
                        return Err(self.err(
                            b.span(),
                            format!("sensor.line.data_bits must be 5–8, got {}", b.v()),
                        ));
                    }
                },
                parity: match l.parity.unwrap_or(RawParity::None) {
                    RawParity::None => Parity::None,
                    RawParity::Even => Parity::Even,
                    RawParity::Odd => Parity::Odd,
                },
                stop_bits: match &l.stop_bits {
                    None => 1,
                    Some(b) if matches!(b.v(), 1 | 2) => *b.v(),
                    Some(b) => {
                        return Err(self.err(
                            b.span(),
                            format!("sensor.line.stop_bits must be 1 or 2, got {}", b.v()),
                        ));
                    }
                },
                profile: match &l.profile {
                    None => None,
                    Some(p) => Some(self.existing_file(p, "sensor.line.profile")?),
                },
            },
        };
        let (line, protocol) = self.line_with_profile(s, line, rate_hz)?;
        Ok(Sensor {
            rate_hz,
            mount_alpha_rad: self
                .opt(&s.mount_alpha_deg, "sensor.mount_alpha_deg", 0.0, Self::num)?
                .to_radians(),
            mount_beta_rad: self
                .opt(&s.mount_beta_deg, "sensor.mount_beta_deg", 0.0, Self::num)?
                .to_radians(),
            lever_arm_m: match &s.lever_arm_m {
                Some(v) => self.vec3(v, "sensor.lever_arm_m")?,
                None => Vec3::zeros(),
            },
            divergence_rad: self.below(
                &s.divergence_mrad,
                "sensor.divergence_mrad",
                // TAB. 1's 5 cm at 100 m with the default aperture (see the constant).
                crate::beam::RS400_DIVERGENCE_MRAD,
                Self::pos,
                MAX_DIVERGENCE_MRAD,
                "mrad (the beam model's cone)",
            )? * 1e-3,
            aperture_m: self.below(
                &s.aperture_m,
                "sensor.aperture_m",
                // ASSUMPTION (not published): see the constant.
                crate::beam::RS400_APERTURE_M,
                Self::nonneg,
                MAX_APERTURE_M,
                "m",
            )?,
            sub_rays,
            accuracy_m,
            max_range_m: self.opt(&s.max_range_m, "sensor.max_range_m", 360.0, Self::pos)?,
            noise,
            line,
            protocol,
        })
    }

    /// Resolves a relative path against the scene's directory; it must be a regular file
    /// (a FIFO or device would hang or never end; the reader checks again on the open file).
    fn existing_file(&self, p: &Sp<String>, key: &str) -> R<PathBuf> {
        use std::os::unix::fs::FileTypeExt;
        let path = self.base.join(p.v());
        let what = match std::fs::metadata(&path) {
            Ok(m) if m.is_file() => return Ok(path),
            Ok(m) if m.is_dir() => "a directory, not a file".to_string(),
            Ok(m) if m.file_type().is_fifo() => "a FIFO, not a regular file".to_string(),
            Ok(m) if m.file_type().is_char_device() => {
                "a character device, not a regular file".to_string()
            }
            Ok(_) => "not a regular file".to_string(),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
                return Err(self.err(
                    p.span(),
                    format!("{key}: file not found: tried {}", path.display()),
                ));
            }
            Err(e) => format!("unreadable: {e}"),
        };
        Err(self.err(p.span(), format!("{key}: {} is {what}", path.display())))
    }

    /// Reads a file the scene refers to through the shared reader, the error at the key.
    fn read_input(&self, p: &Sp<String>, path: &Path, kind: InputKind, key: &str) -> R<Vec<u8>> {
        input_file::read(path, kind).map_err(|e| self.err(p.span(), format!("{key}: {e}")))
    }

    fn obstacle(&self, o: &Sp<RawObstacle>, i: usize) -> R<Obstacle> {
        let ov = o.v();
        let name = ov.name.v().trim().to_string();
        if name.is_empty() {
            return Err(self.err(
                ov.name.span(),
                format!("obstacles[{i}].name must not be empty"),
            ));
        }
        let key = format!("obstacle `{name}`");
        let reflectivity = match &ov.reflectivity {
            None => 0.5,
            Some(r) => self.range(r, &format!("{key}: reflectivity"), 0.0, 1.0, "")?,
        };
        let given: Vec<&str> = [
            ov.box_.as_ref().map(|_| "box"),
            ov.sphere.as_ref().map(|_| "sphere"),
            ov.cylinder.as_ref().map(|_| "cylinder"),
            ov.capsule.as_ref().map(|_| "capsule"),
            ov.wire.as_ref().map(|_| "wire"),
            ov.mesh.as_ref().map(|_| "mesh"),
        ]
        .into_iter()
        .flatten()
        .collect();
        if given.len() != 1 {
            // Point at the second shape when there are two, else at the table.
            let span = match given.get(1) {
                Some(&second) => self.shape_span(ov, second).unwrap_or(o.span()),
                None => o.span(),
            };
            return Err(self.err(
                span,
                format!(
                    "{key} needs exactly one shape of `box`, `sphere`, `cylinder`, `capsule`, `wire`, `mesh`; found {}",
                    list_or_none(&given)
                ),
            ));
        }
        let shape = if let Some(b) = &ov.box_ {
            ObstacleShape::Box {
                half_extents_m: self.size3(&b.v().size_m, &format!("{key}: box.size_m"))? / 2.0,
            }
        } else if let Some(s) = &ov.sphere {
            ObstacleShape::Sphere {
                radius_m: self.pos(&s.v().radius_m, &format!("{key}: sphere.radius_m"))?,
            }
        } else if let Some(c) = &ov.cylinder {
            ObstacleShape::Cylinder {
                radius_m: self.pos(&c.v().radius_m, &format!("{key}: cylinder.radius_m"))?,
                half_height_m: self.pos(&c.v().height_m, &format!("{key}: cylinder.height_m"))?
                    / 2.0,
            }
        } else if let Some(c) = &ov.capsule {
            let r = self.pos(&c.v().radius_m, &format!("{key}: capsule.radius_m"))?;
            let h = self.pos(&c.v().height_m, &format!("{key}: capsule.height_m"))?;
            if h < 2.0 * r {
                return Err(self.err(
                    c.v().height_m.span(),
                    format!("{key}: capsule.height_m {h} (including the caps) must be ≥ 2 × radius_m = {}", 2.0 * r),
                ));
            }
            ObstacleShape::Capsule {
                radius_m: r,
                half_height_m: h / 2.0 - r,
            }
        } else if let Some(w) = &ov.wire {
            let wv = w.v();
            let from = self.vec3(&wv.from_m, &format!("{key}: wire.from_m"))?;
            let to = self.vec3(&wv.to_m, &format!("{key}: wire.to_m"))?;
            if (to - from).norm() <= 1e-9 {
                return Err(self.err(
                    wv.to_m.span(),
                    format!("{key}: wire has zero length (from_m = to_m)"),
                ));
            }
            ObstacleShape::Wire {
                from_m: from,
                to_m: to,
                diameter_m: self.opt(
                    &wv.diameter_m,
                    &format!("{key}: wire.diameter_m"),
                    0.012,
                    Self::pos,
                )?,
            }
        } else if let Some(m) = &ov.mesh {
            ObstacleShape::Mesh(self.mesh(m.v(), &key)?)
        } else {
            return Err(self.err(o.span(), format!("{key} has no shape")));
        };

        let rotation = match &ov.rotation_deg {
            None => UnitQuaternion::identity(),
            Some(r) => {
                let [roll, pitch, yaw] = self.finite_n(r, &format!("{key}: rotation_deg"))?;
                UnitQuaternion::from_euler_angles(
                    roll.to_radians(),
                    pitch.to_radians(),
                    yaw.to_radians(),
                )
            }
        };
        let motion = match &ov.motion {
            None => None,
            Some(m) => {
                if let Some(p) = &ov.position_m {
                    return Err(self.err(
                        p.span(),
                        format!("{key}: position_m conflicts with motion; the first of motion.waypoints_m is the start"),
                    ));
                }
                let mv = m.v();
                let pts = mv.waypoints_m.v();
                if pts.len() < 2 {
                    return Err(self.err(
                        mv.waypoints_m.span(),
                        format!(
                            "{key}: motion.waypoints_m needs at least 2 points, got {}",
                            pts.len()
                        ),
                    ));
                }
                if let Some((j, p)) = pts
                    .iter()
                    .enumerate()
                    .find(|(_, p)| p.iter().any(|c| !c.is_finite()))
                {
                    return Err(self.err(
                        mv.waypoints_m.span(),
                        format!("{key}: motion.waypoints_m[{j}] = {p:?} is not finite"),
                    ));
                }
                if let Some((j, p)) = pts
                    .iter()
                    .enumerate()
                    .find(|(_, p)| p.iter().any(|c| c.abs() > MAX_LENGTH_M))
                {
                    return Err(self.err(
                        mv.waypoints_m.span(),
                        format!("{key}: motion.waypoints_m[{j}] = {p:?} must be within ±{MAX_LENGTH_M} m"),
                    ));
                }
                Some(Motion {
                    waypoints: pts.iter().map(|p| Vec3::from(*p)).collect(),
                    speed_mps: self.pos(&mv.speed_mps, &format!("{key}: motion.speed_mps"))?,
                    looping: mv.looping.unwrap_or(false),
                })
            }
        };
        let translation = match (&ov.position_m, &motion) {
            (Some(p), _) => self.vec3(p, &format!("{key}: position_m"))?,
            (None, Some(m)) => m.waypoints.first().copied().unwrap_or_else(Vec3::zeros),
            (None, None) => Vec3::zeros(),
        };
        Ok(Obstacle {
            name,
            reflectivity,
            shape,
            pose: Placement {
                translation,
                rotation,
            },
            motion,
        })
    }

    fn shape_span(&self, o: &RawObstacle, which: &str) -> Option<Range<usize>> {
        match which {
            "box" => o.box_.as_ref().map(Sp::span),
            "sphere" => o.sphere.as_ref().map(Sp::span),
            "cylinder" => o.cylinder.as_ref().map(Sp::span),
            "capsule" => o.capsule.as_ref().map(Sp::span),
            "wire" => o.wire.as_ref().map(Sp::span),
            "mesh" => o.mesh.as_ref().map(Sp::span),
            _ => None,
        }
    }

    fn mesh(&self, m: &RawMesh, key: &str) -> R<MeshSource> {
        let path = self.existing_file(&m.file, &format!("{key}: mesh.file"))?;
        let scale = match &m.scale {
            None => Vec3::new(1.0, 1.0, 1.0),
            Some(s) => {
                let v = match *s.v() {
                    RawScale::Uniform(k) => [k; 3],
                    RawScale::PerAxis(a) => a,
                };
                if v.iter().any(|c| !c.is_finite() || *c <= 0.0) {
                    return Err(self.err(
                        s.span(),
                        format!(
                            "{key}: mesh.scale must be finite and > 0 on every axis, got {v:?}"
                        ),
                    ));
                }
                Vec3::from(v)
            }
        };
        let src = MeshSource {
            path,
            scale,
            z_up: m.z_up.unwrap_or(true),
        };
        // Load now so that `scene check` catches broken meshes; the world loads it again.
        let data = crate::mesh::load(&src)
            .map_err(|e| self.err(m.file.span(), format!("{key}: bad mesh: {e}")))?;
        if let Some((i, v)) = data
            .vertices
            .iter()
            .enumerate()
            .find(|(_, v)| v.iter().any(|c| c.abs() > MAX_LENGTH_M))
        {
            return Err(self.err(
                m.file.span(),
                format!(
                    "{key}: mesh vertex {i} at {v:?} (scaled) lies beyond ±{MAX_LENGTH_M} m of the obstacle's origin"
                ),
            ));
        }
        Ok(src)
    }

    fn terrain(&self, t: &Sp<RawTerrain>) -> R<Terrain> {
        let tv = t.v();
        let name = tv.name.clone().unwrap_or_else(|| "terrain".to_string());
        let reflectivity = match &tv.reflectivity {
            None => 0.3,
            Some(r) => self.range(r, "terrain.reflectivity", 0.0, 1.0, "")?,
        };
        let [cn, ce] = match &tv.corner_m {
            None => [0.0, 0.0],
            Some(c) => self.finite_n(c, "terrain.corner_m")?,
        };
        let size = self.finite_n(&tv.size_m, "terrain.size_m")?;
        if let Some(i) = size.iter().position(|&c| c <= 0.0) {
            return Err(self.err(
                tv.size_m.span(),
                format!("terrain.size_m[{i}] must be > 0, got {}", size[i]),
            ));
        }
        let given: Vec<&str> = [
            tv.heights_m.as_ref().map(|_| "heights_m"),
            tv.ridge.as_ref().map(|_| "ridge"),
            tv.file.as_ref().map(|_| "file"),
        ]
        .into_iter()
        .flatten()
        .collect();
        if given.len() != 1 {
            return Err(self.err(
                t.span(),
                format!(
                    "[terrain] needs exactly one of `heights_m`, `ridge`, `file`; found {}",
                    list_or_none(&given)
                ),
            ));
        }
        // Only a CSV terrain has a source file; the evidence attaches it.
        let mut file = None;
        let (rows, cols, heights) = if let Some(h) = &tv.heights_m {
            grid_from_rows(h.v())
                .map_err(|m| self.err(h.span(), format!("terrain.heights_m: {m}")))?
        } else if let Some(f) = &tv.file {
            let path = self.existing_file(f, "terrain.file")?;
            let bytes = self.read_input(f, &path, InputKind::Terrain, "terrain.file")?;
            let text = String::from_utf8(bytes).map_err(|e| {
                self.err(
                    f.span(),
                    format!(
                        "terrain.file {}: not UTF-8 text (byte offset {})",
                        path.display(),
                        e.utf8_error().valid_up_to()
                    ),
                )
            })?;
            let rows = parse_csv(&text)
                .map_err(|m| self.err(f.span(), format!("terrain.file {}: {m}", path.display())))?;
            let grid = grid_from_rows(&rows)
                .map_err(|m| self.err(f.span(), format!("terrain.file {}: {m}", path.display())))?;
            file = Some(path);
            grid
        } else if let Some(r) = &tv.ridge {
            let cell = self.opt(&tv.cell_m, "terrain.cell_m", 5.0, Self::pos)?;
            let rv = r.v();
            let crest = self.finite_n(&rv.crest_m, "terrain.ridge.crest_m")?;
            let axis = self
                .opt(&rv.axis_deg, "terrain.ridge.axis_deg", 90.0, Self::num)?
                .to_radians();
            let height = self.pos(&rv.height_m, "terrain.ridge.height_m")?;
            if height > MAX_HEIGHT_M {
                return Err(self.err(
                    rv.height_m.span(),
                    format!(
                        "terrain.ridge.height_m must be within ±{MAX_HEIGHT_M} m, got {height}"
                    ),
                ));
            }
            let width = self.pos(&rv.width_m, "terrain.ridge.width_m")?;
            let rows = (size[0] / cell).ceil() as usize + 1;
            let cols = (size[1] / cell).ceil() as usize + 1;
            if rows.saturating_mul(cols) > MAX_TERRAIN_POINTS {
                return Err(self.err(
                    t.span(),
                    format!(
                        "terrain grid of {rows} × {cols} points is too large; raise terrain.cell_m"
                    ),
                ));
            }
            let ridge = Ridge {
                crest: (crest[0], crest[1]),
                axis_rad: axis,
                height_m: height,
                width_m: width,
            };
            let mut h = Vec::with_capacity(rows * cols);
            for r in 0..rows {
                for c in 0..cols {
                    let n = cn + size[0] * r as f64 / (rows - 1) as f64;
                    let e = ce + size[1] * c as f64 / (cols - 1) as f64;
                    h.push(ridge.height_at(n, e));
                }
            }
            (rows, cols, h)
        } else {
            return Err(self.err(t.span(), "[terrain] has no height source".into()));
        };
        Ok(Terrain {
            name,
            reflectivity,
            rows,
            cols,
            heights_m: heights,
            size_m: (size[0], size[1]),
            corner: Vec3::new(cn, ce, 0.0),
            file,
        })
    }
}

/// A straight ridge with a raised-cosine cross-section, heights up.
#[derive(Debug, Clone, Copy)]
pub struct Ridge {
    /// A point (north, east) on the crest line, metres.
    pub crest: (f64, f64),
    /// Direction of the crest line from north, radians.
    pub axis_rad: f64,
    /// Crest height, metres.
    pub height_m: f64,
    /// Full base width, metres.
    pub width_m: f64,
}

impl Ridge {
    /// Terrain height (up, metres) at a north-east point.
    pub fn height_at(&self, north: f64, east: f64) -> f64 {
        let (dn, de) = (north - self.crest.0, east - self.crest.1);
        // Distance from the crest line = component across its direction.
        let d = (dn * self.axis_rad.sin() - de * self.axis_rad.cos()).abs();
        let half = self.width_m / 2.0;
        if d >= half {
            0.0
        } else {
            self.height_m * 0.5 * (1.0 + (std::f64::consts::PI * d / half).cos())
        }
    }
}

/// Row-major heights from rows of equal length (≥ 2 × 2, finite).
fn grid_from_rows(rows: &[Vec<f64>]) -> Result<(usize, usize, Vec<f64>), String> {
    let n = rows.len();
    let m = rows.first().map_or(0, Vec::len);
    if n < 2 || m < 2 {
        return Err(format!(
            "needs at least 2 rows of at least 2 heights, got {n} × {m}"
        ));
    }
    if n.saturating_mul(m) > MAX_TERRAIN_POINTS {
        return Err(format!(
            "a grid of {n} × {m} heights is more than the {MAX_TERRAIN_POINTS} a terrain may have"
        ));
    }
    let mut out = Vec::with_capacity(n * m);
    for (i, r) in rows.iter().enumerate() {
        if r.len() != m {
            return Err(format!("row {i} has {} heights, row 0 has {m}", r.len()));
        }
        if let Some(j) = r.iter().position(|h| !h.is_finite()) {
            return Err(format!("row {i} column {j} is not a finite number"));
        }
        if let Some(j) = r.iter().position(|h| h.abs() > MAX_HEIGHT_M) {
            return Err(format!(
                "row {i} column {j}: height {} must be within ±{MAX_HEIGHT_M} m",
                show(r[j])
            ));
        }
        out.extend_from_slice(r);
    }
    Ok((n, m, out))
}

/// Parses CSV heights: one row per line, commas or whitespace between numbers, `#` comments.
fn parse_csv(text: &str) -> Result<Vec<Vec<f64>>, String> {
    let mut rows = Vec::new();
    // Count while parsing: a file of millions of points must stop at the cap, not after
    // every height is in memory.
    let mut points = 0usize;
    for (ln, line) in text.lines().enumerate() {
        let line = line.split('#').next().unwrap_or("").trim();
        if line.is_empty() {
            continue;
        }
        points += line
            .split(|c: char| c == ',' || c.is_whitespace())
            .filter(|s| !s.is_empty())
            .count();
        if points > MAX_TERRAIN_POINTS {
            return Err(format!(
                "line {}: more than the {MAX_TERRAIN_POINTS} heights a terrain may have",
                ln + 1
            ));
        }
        let row = line
            .split(|c: char| c == ',' || c.is_whitespace())
            .filter(|s| !s.is_empty())
            .map(|s| {
                s.parse::<f64>()
                    .map_err(|_| format!("line {}: `{s}` is not a number", ln + 1))
            })
            .collect::<Result<Vec<_>, _>>()?;
        rows.push(row);
    }
    Ok(rows)
}

fn list_or_none(v: &[&str]) -> String {
    if v.is_empty() {
        "none".into()
    } else {
        v.iter()
            .map(|s| format!("`{s}`"))
            .collect::<Vec<_>>()
            .join(" and ")
    }
}
