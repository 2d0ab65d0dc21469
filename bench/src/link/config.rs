//! The link's configuration: address, identity, default stream rates, setpoint
//! bounds and the vehicle's parameters at start.

use serde::Serialize;

use super::address::DEFAULT_ADDRESS;
use super::params::VehicleParams;
use super::personality::Autopilot;
use super::setpoint::SetpointLimits;

/// Stream rates in Hz (0 disables a stream). A rate left out of a
/// deserialised config keeps its default.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, serde::Deserialize)]
#[serde(default)]
pub struct StreamRates {
    /// HEARTBEAT.
    pub heartbeat_hz: f64,
    /// SYSTEM_TIME.
    pub system_time_hz: f64,
    /// ATTITUDE.
    pub attitude_hz: f64,
    /// LOCAL_POSITION_NED.
    pub local_position_hz: f64,
    /// GLOBAL_POSITION_INT.
    pub global_position_hz: f64,
    /// VFR_HUD.
    pub vfr_hud_hz: f64,
    /// MISSION_CURRENT (also sent at once on change).
    pub mission_current_hz: f64,
    /// TIMESYNC requests from the bench (for lockstep with FSWs that answer them).
    pub timesync_hz: f64,
    /// SYS_STATUS (sensor health; PX4 streams it at 1 Hz).
    pub sys_status_hz: f64,
    /// GPS_RAW_INT (the GNSS fix).
    pub gps_raw_hz: f64,
    /// HOME_POSITION (PX4: 0.5 Hz; also sent on request).
    pub home_position_hz: f64,
    /// EXTENDED_SYS_STATE (landed state, VTOL state).
    pub extended_sys_state_hz: f64,
}

impl Default for StreamRates {
    fn default() -> Self {
        StreamRates {
            heartbeat_hz: 1.0,
            system_time_hz: 1.0,
            attitude_hz: 50.0,
            local_position_hz: 50.0,
            global_position_hz: 50.0,
            vfr_hud_hz: 10.0,
            mission_current_hz: 1.0,
            timesync_hz: 0.0,
            // PX4's rates on a normal-mode link (mavlink_main.cpp, MAVLINK_MODE_NORMAL).
            sys_status_hz: 1.0,
            gps_raw_hz: 1.0,
            home_position_hz: 0.5,
            extended_sys_state_hz: 1.0,
        }
    }
}

/// Link configuration.
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
pub struct LinkConfig {
    /// Address the bench opens (see [`super::LinkAddress`]).
    pub address: String,
    /// The autopilot the link poses as (mode numbers, parameters, version).
    pub autopilot: Autopilot,
    /// Our MAVLink system id.
    pub system_id: u8,
    /// Our MAVLink component id (1 = autopilot).
    pub component_id: u8,
    /// Default stream rates.
    pub rates: StreamRates,
    /// Setpoint bounds.
    pub limits: SetpointLimits,
    /// The vehicle's parameters at start (the rig fills them from the scene).
    #[serde(default)]
    pub params: VehicleParams,
    /// Record every message in and out for [`super::VehicleLink::drain_raw_log`].
    pub raw_log: bool,
    /// MAVLink 2 signing: with a key the link signs every frame it sends and takes
    /// only frames signed with it, fresh (`link/signing.rs`). Without, signed frames
    /// are accepted unverified. Never serialised.
    #[serde(skip)]
    pub signing_key: Option<super::SigningKey>,
}

impl Default for LinkConfig {
    fn default() -> Self {
        LinkConfig {
            address: DEFAULT_ADDRESS.to_string(),
            autopilot: Autopilot::default(),
            system_id: 1,
            component_id: 1,
            rates: StreamRates::default(),
            limits: SetpointLimits::default(),
            params: VehicleParams::default(),
            raw_log: false,
            signing_key: None,
        }
    }
}
