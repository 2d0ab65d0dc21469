//! The vehicle's state as the bench hands it to the link, and how each
//! telemetry stream encodes it (units, scaling and clamping per message).

use mavlink::dialects::common::{
    ATTITUDE_DATA, GLOBAL_POSITION_INT_DATA, LOCAL_POSITION_NED_DATA, MavMessage, SYSTEM_TIME_DATA,
    VFR_HUD_DATA,
};
use serde::Serialize;

/// What the bench hands the link each tick: the vehicle's true state at sim time.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct VehicleTelemetry {
    /// Sim time since start, ms (MAVLink `time_boot_ms`).
    pub time_boot_ms: u32,
    /// Position, world NED, metres from the scene origin.
    pub position_ned: [f64; 3],
    /// Velocity, world NED, m/s.
    pub velocity_ned: [f64; 3],
    /// Roll (bank), rad.
    pub roll_rad: f64,
    /// Pitch, rad.
    pub pitch_rad: f64,
    /// Yaw (heading), rad from north, clockwise.
    pub yaw_rad: f64,
    /// Body roll rate, rad/s.
    pub rollspeed: f64,
    /// Body pitch rate, rad/s.
    pub pitchspeed: f64,
    /// Body yaw rate, rad/s.
    pub yawspeed: f64,
    /// True airspeed, m/s.
    pub airspeed_mps: f64,
    /// Ground speed, m/s.
    pub groundspeed_mps: f64,
    /// Climb rate (positive up), m/s.
    pub climb_mps: f64,
    /// Heading, degrees 0–360.
    pub heading_deg: f64,
    /// Latitude, degrees.
    pub lat_deg: f64,
    /// Longitude, degrees.
    pub lon_deg: f64,
    /// Altitude above MSL, metres.
    pub alt_msl_m: f64,
    /// Altitude above home, metres.
    pub rel_alt_m: f64,
    /// Unix time, µs (sim epoch + sim time; 0 if unknown).
    pub time_unix_usec: u64,
}

/// MAVLink carries most of these as f32.
fn f(v: f64) -> f32 {
    v as f32
}

impl VehicleTelemetry {
    /// SYSTEM_TIME.
    pub(super) fn system_time(&self) -> MavMessage {
        MavMessage::SYSTEM_TIME(SYSTEM_TIME_DATA {
            time_unix_usec: self.time_unix_usec,
            time_boot_ms: self.time_boot_ms,
        })
    }

    /// ATTITUDE.
    pub(super) fn attitude(&self) -> MavMessage {
        MavMessage::ATTITUDE(ATTITUDE_DATA {
            time_boot_ms: self.time_boot_ms,
            roll: f(self.roll_rad),
            pitch: f(self.pitch_rad),
            yaw: f(self.yaw_rad),
            rollspeed: f(self.rollspeed),
            pitchspeed: f(self.pitchspeed),
            yawspeed: f(self.yawspeed),
        })
    }

    /// LOCAL_POSITION_NED.
    pub(super) fn local_position(&self) -> MavMessage {
        MavMessage::LOCAL_POSITION_NED(LOCAL_POSITION_NED_DATA {
            time_boot_ms: self.time_boot_ms,
            x: f(self.position_ned[0]),
            y: f(self.position_ned[1]),
            z: f(self.position_ned[2]),
            vx: f(self.velocity_ned[0]),
            vy: f(self.velocity_ned[1]),
            vz: f(self.velocity_ned[2]),
        })
    }

    /// GLOBAL_POSITION_INT: integers, clamped so extreme states saturate instead of wrapping.
    pub(super) fn global_position(&self) -> MavMessage {
        let cm = |v: f64| {
            (v * 100.0)
                .round()
                .clamp(f64::from(i16::MIN), f64::from(i16::MAX)) as i16
        };
        let e7 = |v: f64, lim: f64| (v * 1e7).round().clamp(-lim * 1e7, lim * 1e7) as i32;
        let mm = |v: f64| {
            (v * 1000.0)
                .round()
                .clamp(f64::from(i32::MIN), f64::from(i32::MAX)) as i32
        };
        MavMessage::GLOBAL_POSITION_INT(GLOBAL_POSITION_INT_DATA {
            time_boot_ms: self.time_boot_ms,
            lat: e7(self.lat_deg, 90.0),
            lon: e7(self.lon_deg, 180.0),
            alt: mm(self.alt_msl_m),
            relative_alt: mm(self.rel_alt_m),
            vx: cm(self.velocity_ned[0]),
            vy: cm(self.velocity_ned[1]),
            vz: cm(self.velocity_ned[2]),
            hdg: if self.heading_deg.is_finite() {
                ((self.heading_deg.rem_euclid(360.0) * 100.0).round() as u16) % 36000
            } else {
                u16::MAX
            },
        })
    }

    /// VFR_HUD.
    pub(super) fn vfr_hud(&self) -> MavMessage {
        MavMessage::VFR_HUD(VFR_HUD_DATA {
            airspeed: f(self.airspeed_mps),
            groundspeed: f(self.groundspeed_mps),
            alt: f(self.alt_msl_m),
            climb: f(self.climb_mps),
            heading: if self.heading_deg.is_finite() {
                (self.heading_deg.rem_euclid(360.0).round() as i16) % 360
            } else {
                0
            },
            throttle: 0,
        })
    }
}
