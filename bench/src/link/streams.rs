//! The stream scheduler: which telemetry message goes out when. Each stream
//! has an interval (from [`StreamRates`], changed by SET_MESSAGE_INTERVAL) and
//! a due time in sim µs; a tick sends the streams that are due, in a fixed
//! order, plus any the flight software requested once (REQUEST_MESSAGE,
//! GET_HOME_POSITION, REQUEST_AUTOPILOT_CAPABILITIES) and the next slice of a
//! parameter list.

use mavlink::MessageData;
use mavlink::dialects::common::{
    ATTITUDE_DATA, AUTOPILOT_VERSION_DATA, EXTENDED_SYS_STATE_DATA, GLOBAL_POSITION_INT_DATA,
    GPS_RAW_INT_DATA, HEARTBEAT_DATA, HOME_POSITION_DATA, LOCAL_POSITION_NED_DATA,
    MESSAGE_INTERVAL_DATA, MISSION_CURRENT_DATA, MavMessage, MavResult, SYS_STATUS_DATA,
    SYSTEM_TIME_DATA, TIMESYNC_DATA, VFR_HUD_DATA,
};

use super::VehicleLink;
use super::config::StreamRates;
use super::health::{self, Home};
use super::mode::heartbeat;
use super::telemetry::VehicleTelemetry;

/// The streamed messages.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Stream {
    Heartbeat,
    SystemTime,
    Attitude,
    LocalPosition,
    GlobalPosition,
    VfrHud,
    MissionCurrent,
    Timesync,
    SysStatus,
    GpsRaw,
    HomePosition,
    ExtendedSysState,
}

/// All streams, in send order within a tick (and in declaration order: a
/// stream's discriminant indexes its schedule).
const STREAMS: [Stream; 12] = [
    Stream::Heartbeat,
    Stream::SystemTime,
    Stream::Attitude,
    Stream::LocalPosition,
    Stream::GlobalPosition,
    Stream::VfrHud,
    Stream::MissionCurrent,
    Stream::Timesync,
    Stream::SysStatus,
    Stream::GpsRaw,
    Stream::HomePosition,
    Stream::ExtendedSysState,
];

impl Stream {
    fn message_id(self) -> u32 {
        match self {
            Stream::Heartbeat => HEARTBEAT_DATA::ID,
            Stream::SystemTime => SYSTEM_TIME_DATA::ID,
            Stream::Attitude => ATTITUDE_DATA::ID,
            Stream::LocalPosition => LOCAL_POSITION_NED_DATA::ID,
            Stream::GlobalPosition => GLOBAL_POSITION_INT_DATA::ID,
            Stream::VfrHud => VFR_HUD_DATA::ID,
            Stream::MissionCurrent => MISSION_CURRENT_DATA::ID,
            Stream::Timesync => TIMESYNC_DATA::ID,
            Stream::SysStatus => SYS_STATUS_DATA::ID,
            Stream::GpsRaw => GPS_RAW_INT_DATA::ID,
            Stream::HomePosition => HOME_POSITION_DATA::ID,
            Stream::ExtendedSysState => EXTENDED_SYS_STATE_DATA::ID,
        }
    }

    fn from_message_id(id: u32) -> Option<Stream> {
        STREAMS.iter().copied().find(|s| s.message_id() == id)
    }

    fn default_hz(self, r: &StreamRates) -> f64 {
        match self {
            Stream::Heartbeat => r.heartbeat_hz,
            Stream::SystemTime => r.system_time_hz,
            Stream::Attitude => r.attitude_hz,
            Stream::LocalPosition => r.local_position_hz,
            Stream::GlobalPosition => r.global_position_hz,
            Stream::VfrHud => r.vfr_hud_hz,
            Stream::MissionCurrent => r.mission_current_hz,
            Stream::Timesync => r.timesync_hz,
            Stream::SysStatus => r.sys_status_hz,
            Stream::GpsRaw => r.gps_raw_hz,
            Stream::HomePosition => r.home_position_hz,
            Stream::ExtendedSysState => r.extended_sys_state_hz,
        }
    }
}

/// Interval in µs for a rate in Hz (None = disabled).
fn interval_of(hz: f64) -> Option<u64> {
    if hz.is_finite() && hz > 0.0 {
        Some((1e6 / hz).round().max(1.0) as u64)
    } else {
        None
    }
}

/// Schedule of one stream.
#[derive(Debug, Clone, Copy)]
struct Schedule {
    interval_us: Option<u64>,
    next_due_us: u64,
}

/// Every stream's schedule, and the one-off messages requested for the next tick.
pub(super) struct Scheduler {
    schedules: [Schedule; STREAMS.len()],
    requested: Vec<u32>,
}

impl Scheduler {
    /// Every stream at its default rate, all due at the first tick.
    pub(super) fn new(rates: &StreamRates) -> Self {
        Scheduler {
            schedules: STREAMS.map(|s| Schedule {
                interval_us: interval_of(s.default_hz(rates)),
                next_due_us: 0,
            }),
            requested: Vec::new(),
        }
    }
}

impl VehicleLink {
    /// Sends every stream due at `telemetry`'s time (and MISSION_CURRENT if it
    /// changed), then the next slice of a parameter list. The first telemetry fixes home.
    pub(super) fn send_due_streams(&mut self, telemetry: &VehicleTelemetry) {
        if self.home.is_none() {
            self.home = Some(Home::at(telemetry));
        }
        let now_us = u64::from(telemetry.time_boot_ms) * 1000;
        for (i, stream) in STREAMS.iter().enumerate() {
            let schedule = &mut self.scheduler.schedules[i];
            let Some(iv) = schedule.interval_us else {
                continue;
            };
            if now_us < schedule.next_due_us {
                continue;
            }
            let next = schedule.next_due_us + iv;
            // A late tick (or a long pause) must not trigger a burst of catch-up sends.
            schedule.next_due_us = if next > now_us { next } else { now_us + iv };
            if *stream == Stream::MissionCurrent {
                self.mission_current_changed = false;
            }
            self.send_stream(*stream, telemetry);
        }
        if self.mission_current_changed {
            self.mission_current_changed = false;
            self.send_stream(Stream::MissionCurrent, telemetry);
        }
        self.send_param_slice();
    }

    /// Sends the messages REQUEST_MESSAGE asked for since the last tick.
    pub(super) fn send_requested(&mut self) {
        for id in std::mem::take(&mut self.scheduler.requested) {
            self.send_by_id(id);
        }
    }

    /// MAV_CMD_SET_MESSAGE_INTERVAL: −1 disables, 0 restores the default, > 0 is µs.
    pub(super) fn set_message_interval(&mut self, id: f32, iv: f32) -> MavResult {
        use MavResult::*;
        if !id.is_finite() || !iv.is_finite() || id < 0.0 {
            return MAV_RESULT_DENIED;
        }
        let Some(stream) = Stream::from_message_id(id as u32) else {
            return MAV_RESULT_DENIED;
        };
        let schedule = &mut self.scheduler.schedules[stream as usize];
        schedule.interval_us = if iv == -1.0 {
            None
        } else if iv == 0.0 {
            interval_of(stream.default_hz(&self.cfg.rates))
        } else if iv > 0.0 {
            Some(iv as u64)
        } else {
            return MAV_RESULT_DENIED;
        };
        // Start the new rhythm at the next tick.
        schedule.next_due_us = 0;
        MAV_RESULT_ACCEPTED
    }

    /// MAV_CMD_GET_MESSAGE_INTERVAL: answers with MESSAGE_INTERVAL (−1 = disabled).
    pub(super) fn get_message_interval(&mut self, id: f32) -> MavResult {
        use MavResult::*;
        let Some(stream) = (id.is_finite() && id >= 0.0)
            .then(|| Stream::from_message_id(id as u32))
            .flatten()
        else {
            return MAV_RESULT_DENIED;
        };
        let interval_us = self.scheduler.schedules[stream as usize]
            .interval_us
            .map_or(-1, |v| v.min(i32::MAX as u64) as i32);
        self.send(MavMessage::MESSAGE_INTERVAL(MESSAGE_INTERVAL_DATA {
            interval_us,
            message_id: id as u16,
        }));
        MAV_RESULT_ACCEPTED
    }

    /// MAV_CMD_REQUEST_MESSAGE: a stream's message or AUTOPILOT_VERSION, sent at the next tick.
    pub(super) fn request_message(&mut self, id: f32) -> MavResult {
        use MavResult::*;
        if !id.is_finite() || id < 0.0 {
            return MAV_RESULT_DENIED;
        }
        let id = id as u32;
        if Stream::from_message_id(id).is_none() && id != AUTOPILOT_VERSION_DATA::ID {
            return MAV_RESULT_DENIED;
        }
        self.request_once(id);
        MAV_RESULT_ACCEPTED
    }

    /// MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES: AUTOPILOT_VERSION at the next tick.
    pub(super) fn request_autopilot_version(&mut self) -> MavResult {
        self.request_once(AUTOPILOT_VERSION_DATA::ID);
        MavResult::MAV_RESULT_ACCEPTED
    }

    /// MAV_CMD_GET_HOME_POSITION: HOME_POSITION at the next tick (home is the first tick's position).
    pub(super) fn request_home_position(&mut self) -> MavResult {
        self.request_once(HOME_POSITION_DATA::ID);
        MavResult::MAV_RESULT_ACCEPTED
    }

    /// Queues a one-off message for the next tick; a message already queued is
    /// sent once (a flood of requests cannot grow the queue).
    fn request_once(&mut self, id: u32) {
        if !self.scheduler.requested.contains(&id) {
            self.scheduler.requested.push(id);
        }
    }

    fn send_by_id(&mut self, id: u32) {
        if id == AUTOPILOT_VERSION_DATA::ID {
            let (sys, comp) = (self.cfg.system_id, self.cfg.component_id);
            self.send(health::autopilot_version(self.cfg.autopilot, sys, comp));
        } else if let (Some(s), Some(t)) = (Stream::from_message_id(id), self.telemetry) {
            self.send_stream(s, &t);
        }
    }

    // MISSION_CURRENT ends in `..Default::default()` for its extension fields
    // (`mav2-message-extensions`); without them the update looks needless.
    #[allow(clippy::needless_update)]
    fn send_stream(&mut self, stream: Stream, t: &VehicleTelemetry) {
        let msg = match stream {
            Stream::Heartbeat => heartbeat(self.cfg.autopilot, self.mode),
            Stream::SystemTime => t.system_time(),
            Stream::Attitude => t.attitude(),
            Stream::LocalPosition => t.local_position(),
            Stream::GlobalPosition => t.global_position(),
            Stream::VfrHud => t.vfr_hud(),
            Stream::MissionCurrent => {
                if self.mission.is_empty() {
                    return;
                }
                self.mission_current_message()
            }
            Stream::Timesync => {
                self.send_timesync_request();
                return;
            }
            Stream::SysStatus => health::sys_status(&self.gnss, self.comm_errors()),
            Stream::GpsRaw => health::gps_raw(t, &self.gnss),
            Stream::HomePosition => match &self.home {
                Some(h) => health::home_position(h),
                None => return,
            },
            Stream::ExtendedSysState => health::extended_sys_state(),
        };
        self.send(msg);
    }
}
