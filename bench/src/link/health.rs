//! The vehicle's health and identity as an autopilot reports them:
//! SYS_STATUS (sensors present, enabled, healthy), GPS_RAW_INT, HOME_POSITION
//! (home = where the vehicle was at the first tick), EXTENDED_SYS_STATE,
//! AUTOPILOT_VERSION per personality, and the answer to a PING request.
// Every MAVLink literal ends in `..Default::default()` so it compiles with and
// without `mav2-message-extensions`; messages without extensions make that
// update look needless.
#![allow(clippy::needless_update)]

use mavlink::dialects::common::{
    AUTOPILOT_VERSION_DATA, EXTENDED_SYS_STATE_DATA, GPS_RAW_INT_DATA, GpsFixType,
    HOME_POSITION_DATA, MavLandedState, MavMessage, MavProtocolCapability as Cap,
    MavSysStatusSensor as S, MavVtolState, PING_DATA, SYS_STATUS_DATA,
};
use serde::{Deserialize, Serialize};

use super::VehicleLink;
use super::personality::Autopilot;
use super::telemetry::VehicleTelemetry;

/// Horizontal accuracy above which the GNSS counts as unhealthy, m (PX4's
/// `EKF2_REQ_EPH` default: the estimator stops trusting a worse fix).
pub const GNSS_HEALTHY_EPH_M: f64 = 3.0;

/// Satellites reported in GPS_RAW_INT (a steady, good sky: simulated).
const SATELLITES: u8 = 12;

/// PX4 v1.15.4, release: `major << 24 | minor << 16 | patch << 8 | FIRMWARE_VERSION_TYPE_OFFICIAL`.
const PX4_VERSION: u32 = (1 << 24) | (15 << 16) | (4 << 8) | 0xFF;

/// ArduPlane V4.5.7, release, in the same encoding.
const ARDUPLANE_VERSION: u32 = (4 << 24) | (5 << 16) | (7 << 8) | 0xFF;

/// The custom-version bytes (autopilots put their git hash there).
const CUSTOM_VERSION: [u8; 8] = *b"skybench";

/// The fix quality the link reports (the rig derives it from the scene's GNSS fault).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GnssAccuracy {
    /// Horizontal accuracy (1 σ), m.
    pub eph_m: f64,
    /// Vertical accuracy (1 σ), m.
    pub epv_m: f64,
}

impl Default for GnssAccuracy {
    /// A good RTK-less fix (u-blox M8/M9 class in open sky).
    fn default() -> Self {
        GnssAccuracy {
            eph_m: 0.8,
            epv_m: 1.2,
        }
    }
}

impl GnssAccuracy {
    /// Good enough for the estimator (see [`GNSS_HEALTHY_EPH_M`]).
    pub fn healthy(&self) -> bool {
        self.eph_m.is_finite() && self.eph_m <= GNSS_HEALTHY_EPH_M
    }
}

/// Home: the first telemetry the link was given.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Home {
    lat_deg: f64,
    lon_deg: f64,
    alt_msl_m: f64,
    /// Home in the local frame of LOCAL_POSITION_NED, m.
    ned: [f64; 3],
}

impl Home {
    /// Home at the vehicle's position in `t` (on the ground below it: `alt_msl − rel_alt`).
    pub(super) fn at(t: &VehicleTelemetry) -> Home {
        let [x, y, z] = t.position_ned;
        Home {
            lat_deg: t.lat_deg,
            lon_deg: t.lon_deg,
            alt_msl_m: t.alt_msl_m - t.rel_alt_m,
            // Local z grows downward: home is rel_alt below the vehicle.
            ned: [x, y, z + t.rel_alt_m],
        }
    }
}

/// Degrees to 1e-7 degrees, clamped to ±`lim` degrees.
fn e7(v: f64, lim: f64) -> i32 {
    if !v.is_finite() {
        return 0;
    }
    (v * 1e7).round().clamp(-lim * 1e7, lim * 1e7) as i32
}

/// Metres to mm, saturating.
fn mm(v: f64) -> i32 {
    if !v.is_finite() {
        return 0;
    }
    (v * 1000.0)
        .round()
        .clamp(f64::from(i32::MIN), f64::from(i32::MAX)) as i32
}

/// Metres (or m/s) to a centi-unit u16 below the "unknown" value `u16::MAX`.
fn centi_u16(v: f64) -> u16 {
    if !v.is_finite() || v < 0.0 {
        return u16::MAX;
    }
    (v * 100.0).round().min(f64::from(u16::MAX - 1)) as u16
}

/// What the bench has: an IMU, compass, baro, pitot, GNSS, the estimator and the
/// control loops; no RC receiver and no battery monitor.
const SENSORS: S = S::MAV_SYS_STATUS_SENSOR_3D_GYRO
    .union(S::MAV_SYS_STATUS_SENSOR_3D_ACCEL)
    .union(S::MAV_SYS_STATUS_SENSOR_3D_MAG)
    .union(S::MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE)
    .union(S::MAV_SYS_STATUS_SENSOR_DIFFERENTIAL_PRESSURE)
    .union(S::MAV_SYS_STATUS_SENSOR_GPS)
    .union(S::MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL)
    .union(S::MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION)
    .union(S::MAV_SYS_STATUS_SENSOR_YAW_POSITION)
    .union(S::MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL)
    .union(S::MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL)
    .union(S::MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS)
    .union(S::MAV_SYS_STATUS_AHRS)
    .union(S::MAV_SYS_STATUS_PREARM_CHECK);

/// SYS_STATUS: every sensor healthy except the GNSS when its accuracy is too
/// poor; battery unknown (−1 / `u16::MAX`, as the spec says); `errors_comm` =
/// frames the link could not use.
pub(super) fn sys_status(gnss: &GnssAccuracy, errors_comm: u64) -> MavMessage {
    let health = if gnss.healthy() {
        SENSORS
    } else {
        SENSORS.difference(S::MAV_SYS_STATUS_SENSOR_GPS)
    };
    MavMessage::SYS_STATUS(SYS_STATUS_DATA {
        onboard_control_sensors_present: SENSORS,
        onboard_control_sensors_enabled: SENSORS,
        onboard_control_sensors_health: health,
        load: 0,
        voltage_battery: u16::MAX,
        current_battery: -1,
        drop_rate_comm: 0,
        errors_comm: errors_comm.min(u64::from(u16::MAX)) as u16,
        battery_remaining: -1,
        ..Default::default()
    })
}

/// GPS_RAW_INT: a 3D fix at the telemetry's position (GNSS faults already applied).
pub(super) fn gps_raw(t: &VehicleTelemetry, gnss: &GnssAccuracy) -> MavMessage {
    let [vn, ve, _] = t.velocity_ned;
    let ground = vn.hypot(ve);
    // Course over ground is undefined when (nearly) still.
    let cog = if ground.is_finite() && ground > 0.1 {
        ((ve.atan2(vn).to_degrees().rem_euclid(360.0) * 100.0).round() as u16) % 36000
    } else {
        u16::MAX
    };
    MavMessage::GPS_RAW_INT(GPS_RAW_INT_DATA {
        time_usec: if t.time_unix_usec > 0 {
            t.time_unix_usec
        } else {
            u64::from(t.time_boot_ms) * 1000
        },
        lat: e7(t.lat_deg, 90.0),
        lon: e7(t.lon_deg, 180.0),
        alt: mm(t.alt_msl_m),
        eph: centi_u16(gnss.eph_m),
        epv: centi_u16(gnss.epv_m),
        vel: centi_u16(ground),
        cog,
        fix_type: GpsFixType::GPS_FIX_TYPE_3D_FIX,
        satellites_visible: SATELLITES,
        ..Default::default()
    })
}

/// HOME_POSITION.
pub(super) fn home_position(h: &Home) -> MavMessage {
    MavMessage::HOME_POSITION(HOME_POSITION_DATA {
        latitude: e7(h.lat_deg, 90.0),
        longitude: e7(h.lon_deg, 180.0),
        altitude: mm(h.alt_msl_m),
        x: h.ned[0] as f32,
        y: h.ned[1] as f32,
        z: h.ned[2] as f32,
        q: [1.0, 0.0, 0.0, 0.0],
        ..Default::default()
    })
}

/// EXTENDED_SYS_STATE: a fixed wing (no VTOL state) in the air.
pub(super) fn extended_sys_state() -> MavMessage {
    MavMessage::EXTENDED_SYS_STATE(EXTENDED_SYS_STATE_DATA {
        vtol_state: MavVtolState::MAV_VTOL_STATE_UNDEFINED,
        landed_state: MavLandedState::MAV_LANDED_STATE_IN_AIR,
        ..Default::default()
    })
}

/// The protocols each autopilot announces, as far as the bench serves them (no
/// FTP, fence, rally or attitude targets): PX4 packs integer parameters
/// bytewise, ArduPilot C-casts them.
pub fn capabilities(autopilot: Autopilot) -> Cap {
    let common = Cap::MAV_PROTOCOL_CAPABILITY_MISSION_FLOAT
        | Cap::MAV_PROTOCOL_CAPABILITY_MISSION_INT
        | Cap::MAV_PROTOCOL_CAPABILITY_COMMAND_INT
        | Cap::MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
        | Cap::MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT
        | Cap::MAV_PROTOCOL_CAPABILITY_MAVLINK2;
    match autopilot {
        Autopilot::Px4 => common | Cap::MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE,
        Autopilot::ArduPilot => common | Cap::MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST,
    }
}

/// AUTOPILOT_VERSION: a release version per personality, a uid derived from our
/// ids ("SKYBENCH" with the system and component id in the low bytes).
pub(super) fn autopilot_version(
    autopilot: Autopilot,
    system_id: u8,
    component_id: u8,
) -> MavMessage {
    let version = match autopilot {
        Autopilot::Px4 => PX4_VERSION,
        Autopilot::ArduPilot => ARDUPLANE_VERSION,
    };
    let uid = (u64::from_be_bytes(*b"SKYBENCH") & !0xFFFF)
        | (u64::from(system_id) << 8)
        | u64::from(component_id);
    MavMessage::AUTOPILOT_VERSION(AUTOPILOT_VERSION_DATA {
        capabilities: capabilities(autopilot),
        uid,
        flight_sw_version: version,
        middleware_sw_version: version,
        flight_custom_version: CUSTOM_VERSION,
        middleware_custom_version: CUSTOM_VERSION,
        ..Default::default()
    })
}

impl VehicleLink {
    /// Sets the fix quality GPS_RAW_INT and SYS_STATUS report (the rig: from the scene's GNSS fault).
    pub fn set_gnss_accuracy(&mut self, accuracy: GnssAccuracy) {
        self.gnss = accuracy;
    }

    /// Frames received that the link could not use (for SYS_STATUS `errors_comm`).
    pub(super) fn comm_errors(&self) -> u64 {
        self.stats.bad_crc + self.stats.malformed + self.stats.unknown_ids
    }

    /// PING: a request (target system and component 0) is answered to its sender
    /// with its own time and sequence, as PX4 and ArduPilot do; a PING addressed
    /// to us is a reply to a ping we never sent and is ignored.
    pub(super) fn ping_received(&mut self, d: &PING_DATA, peer: (u8, u8)) {
        if d.target_system != 0 || d.target_component != 0 {
            return;
        }
        self.send(MavMessage::PING(PING_DATA {
            time_usec: d.time_usec,
            seq: d.seq,
            target_system: peer.0,
            target_component: peer.1,
            ..Default::default()
        }));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn home_is_below_the_first_position() {
        let t = VehicleTelemetry {
            position_ned: [10.0, -5.0, -80.0],
            alt_msl_m: 164.0,
            rel_alt_m: 80.0,
            lat_deg: 52.0,
            lon_deg: 10.0,
            ..Default::default()
        };
        let h = Home::at(&t);
        assert_eq!(h.alt_msl_m, 84.0);
        assert_eq!(h.ned, [10.0, -5.0, 0.0]);
    }

    #[test]
    fn poor_gnss_clears_only_the_gps_health_bit() {
        let bad = GnssAccuracy {
            eph_m: 5.0,
            epv_m: 8.0,
        };
        let MavMessage::SYS_STATUS(s) = sys_status(&bad, 0) else {
            panic!("SYS_STATUS");
        };
        assert!(
            !s.onboard_control_sensors_health
                .contains(S::MAV_SYS_STATUS_SENSOR_GPS)
        );
        assert!(
            s.onboard_control_sensors_health
                .contains(S::MAV_SYS_STATUS_SENSOR_3D_GYRO)
        );
        assert!(
            s.onboard_control_sensors_present
                .contains(S::MAV_SYS_STATUS_SENSOR_GPS)
        );
    }

    #[test]
    fn versions_encode_major_minor_patch_release() {
        assert_eq!(PX4_VERSION, 0x010F_04FF);
        assert_eq!(ARDUPLANE_VERSION, 0x0405_07FF);
        assert!(!capabilities(Autopilot::Px4).contains(Cap::MAV_PROTOCOL_CAPABILITY_FTP));
    }
}
