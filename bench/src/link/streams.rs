//! The stream scheduler: which telemetry message goes out when. Each stream
//! has an interval (from [`StreamRates`], changed by SET_MESSAGE_INTERVAL) and
//! a due time in sim µs; a tick sends the streams that are due, in a fixed
//! order, plus any the flight software requested once.

use mavlink::MessageData;
use mavlink::dialects::common::{
    ATTITUDE_DATA, AUTOPILOT_VERSION_DATA, GLOBAL_POSITION_INT_DATA, HEARTBEAT_DATA,
    LOCAL_POSITION_NED_DATA, MESSAGE_INTERVAL_DATA, MISSION_CURRENT_DATA, MavMessage,
    MavProtocolCapability, MavResult, SYSTEM_TIME_DATA, TIMESYNC_DATA, VFR_HUD_DATA,
};

use super::VehicleLink;
use super::config::StreamRates;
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
}

/// All streams, in send order within a tick.
const STREAMS: [Stream; 8] = [
    Stream::Heartbeat,
    Stream::SystemTime,
    Stream::Attitude,
    Stream::LocalPosition,
    Stream::GlobalPosition,
    Stream::VfrHud,
    Stream::MissionCurrent,
    Stream::Timesync,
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
    /// Sends every stream due at `telemetry`'s time (and MISSION_CURRENT if it changed).
    pub(super) fn send_due_streams(&mut self, telemetry: &VehicleTelemetry) {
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
        self.scheduler.requested.push(id);
        MAV_RESULT_ACCEPTED
    }

    /// MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES: AUTOPILOT_VERSION at the next tick.
    pub(super) fn request_autopilot_version(&mut self) -> MavResult {
        self.scheduler.requested.push(AUTOPILOT_VERSION_DATA::ID);
        MavResult::MAV_RESULT_ACCEPTED
    }

    fn send_by_id(&mut self, id: u32) {
        if id == AUTOPILOT_VERSION_DATA::ID {
            let caps = MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_MISSION_INT
                | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_COMMAND_INT
                | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
                | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT
                | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_MAVLINK2;
            self.send(MavMessage::AUTOPILOT_VERSION(AUTOPILOT_VERSION_DATA {
                capabilities: caps,
                ..Default::default()
            }));
        } else if let (Some(s), Some(t)) = (Stream::from_message_id(id), self.telemetry) {
            self.send_stream(s, &t);
        }
    }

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
        };
        self.send(msg);
    }
}
