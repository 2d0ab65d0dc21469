//! The emulated RS400 as a state machine, independent of I/O: it says when the
//! next measurement is due, turns a measurement into frame bytes, and applies
//! host commands (continuous on/off, single shot, rate, unit).
//!
//! Time is sim time in integer microseconds since start (in realtime mode the
//! monotonic wall clock since start).

use serde::Serialize;

use super::codec::Codec;
use super::host::{HostCommand, HostEvent, HostParser, IgnoreReason};
use super::line::{CapacityError, check_line_capacity};
use super::profile::{PowerOn, Profile, Unit};
use super::serial_line::SerialLine;

/// Errors creating a device.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DeviceError {
    /// The rate is outside the profile's range.
    #[error("rs400 device: rate {rate_hz} Hz is outside the device's {min}–{max} Hz")]
    RateOutOfRange {
        /// Requested rate.
        rate_hz: f64,
        /// Lowest rate.
        min: f64,
        /// Highest rate.
        max: f64,
    },
    /// The line cannot carry the rate.
    #[error(transparent)]
    Capacity(#[from] CapacityError),
}

/// Counters of a device and its line.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize)]
pub struct DeviceStats {
    /// Frames produced (range, no-target and error frames).
    pub frames_sent: u64,
    /// Range frames.
    pub range_frames: u64,
    /// No-target frames.
    pub no_target_frames: u64,
    /// Error frames (over-range measurements and command replies).
    pub error_frames: u64,
    /// Well-formed host commands applied.
    pub host_commands: u64,
    /// Commands refused (bad argument, rate out of range or over line capacity).
    pub refused_commands: u64,
    /// Printable lines that were no command.
    pub unknown_commands: u64,
    /// Host bytes ignored (unknown, garbled or overlong lines).
    pub garbage_bytes: u64,
    /// Continuous shots skipped because the caller fell more than a period behind.
    pub skipped_shots: u64,
    /// Write/read errors on the line.
    pub line_errors: u64,
    /// Bytes dropped because nobody was reading (or the port was gone).
    pub bytes_dropped: u64,
    /// Times the line came back (a reader opened the pty, a port reappeared).
    pub reconnects: u64,
}

/// The emulated device.
#[derive(Debug, Clone)]
pub struct Rs400Device {
    profile: Profile,
    codec: Codec,
    parser: HostParser,
    line: SerialLine,
    rate_hz: f64,
    unit: Unit,
    continuous: bool,
    /// Continuous schedule: shot n is due at anchor + n / rate.
    anchor_us: u64,
    shot_n: u64,
    single_due_us: Option<u64>,
    stats: DeviceStats,
}

impl Rs400Device {
    /// A device with `profile` at `rate_hz`, powered on at time 0; refuses rates out of range or over line capacity.
    pub fn new(profile: &Profile, rate_hz: f64) -> Result<Rs400Device, DeviceError> {
        let line = profile.serial_line();
        let dev = Rs400Device {
            profile: profile.clone(),
            codec: Codec::new(profile),
            parser: HostParser::new(profile),
            line,
            rate_hz,
            unit: profile.device.unit,
            continuous: profile.device.power_on == PowerOn::Continuous,
            anchor_us: 0,
            shot_n: 0,
            single_due_us: None,
            stats: DeviceStats::default(),
        };
        dev.check_rate(rate_hz)?;
        Ok(dev)
    }

    fn check_rate(&self, rate_hz: f64) -> Result<(), DeviceError> {
        let d = &self.profile.device;
        if !(rate_hz >= d.rate_min_hz && rate_hz <= d.rate_max_hz) {
            return Err(DeviceError::RateOutOfRange {
                rate_hz,
                min: d.rate_min_hz,
                max: d.rate_max_hz,
            });
        }
        check_line_capacity(rate_hz, self.codec.max_frame_len(), &self.line)?;
        Ok(())
    }

    /// The profile.
    pub fn profile(&self) -> &Profile {
        &self.profile
    }

    /// Current rate, Hz.
    pub fn rate_hz(&self) -> f64 {
        self.rate_hz
    }

    /// Current unit.
    pub fn unit(&self) -> Unit {
        self.unit
    }

    /// Whether continuous output is on.
    pub fn is_continuous(&self) -> bool {
        self.continuous
    }

    /// Counters.
    pub fn stats(&self) -> &DeviceStats {
        &self.stats
    }

    /// Counters, for the transport's line counters.
    pub fn stats_mut(&mut self) -> &mut DeviceStats {
        &mut self.stats
    }

    fn period_offset_us(&self, n: u64) -> u64 {
        (n as f64 * 1e6 / self.rate_hz).round() as u64
    }

    fn continuous_due(&self) -> Option<u64> {
        self.continuous
            .then(|| self.anchor_us + self.period_offset_us(self.shot_n))
    }

    /// Sim time (µs) of the next measurement, if any is due (continuous output or a single shot).
    pub fn next_measurement_due(&self) -> Option<u64> {
        match (self.continuous_due(), self.single_due_us) {
            (Some(a), Some(b)) => Some(a.min(b)),
            (a, b) => a.or(b),
        }
    }

    /// Hands the measurement for time `t_us` (range in metres, `None` = no return) to
    /// the device; returns the frame to send if a shot was due at or before `t_us`.
    pub fn measurement(&mut self, t_us: u64, range_m: Option<f64>) -> Option<Vec<u8>> {
        let due = self.next_measurement_due()?;
        if t_us < due {
            return None;
        }
        if self.single_due_us.is_some_and(|s| s <= t_us) {
            self.single_due_us = None;
        }
        if self.continuous_due().is_some_and(|c| c <= t_us) {
            self.shot_n += 1;
            if self.continuous_due().is_some_and(|c| c <= t_us) {
                // More than a period behind: skip the missed shots rather than burst.
                let behind = t_us - self.anchor_us;
                let missed = (behind as f64 * self.rate_hz / 1e6).floor() as u64;
                self.stats.skipped_shots += missed.saturating_sub(self.shot_n - 1);
                self.anchor_us = t_us;
                self.shot_n = 1;
            }
        }
        let frame = self.codec.encode_measurement(range_m, self.unit);
        self.stats.frames_sent += 1;
        match range_m {
            None => self.stats.no_target_frames += 1,
            Some(_) if frame.starts_with(self.profile.frame.error_prefix.as_bytes()) => {
                self.stats.error_frames += 1;
            }
            Some(_) => self.stats.range_frames += 1,
        }
        Some(frame)
    }

    /// Applies host bytes received at `now_us`; returns reply bytes to send (error frames), possibly empty.
    pub fn on_host_bytes(&mut self, now_us: u64, bytes: &[u8]) -> Vec<u8> {
        let mut reply = Vec::new();
        for ev in self.parser.feed(bytes) {
            match ev {
                HostEvent::Command(c) => self.apply(now_us, c, &mut reply),
                HostEvent::BadArgument(text) => {
                    tracing::warn!(command = %text, "rs400: host command with a bad argument");
                    self.stats.refused_commands += 1;
                    self.push_error(self.profile.errors.bad_argument, &mut reply);
                }
                HostEvent::Ignored {
                    bytes,
                    reason,
                    text,
                } => {
                    tracing::debug!(bytes, ?reason, text = %text, "rs400: ignored host bytes");
                    self.stats.garbage_bytes += bytes as u64;
                    if reason == IgnoreReason::Unknown {
                        self.stats.unknown_commands += 1;
                    }
                }
            }
        }
        reply
    }

    fn push_error(&mut self, code: u16, reply: &mut Vec<u8>) {
        reply.extend_from_slice(&self.codec.error_frame(code));
        self.stats.frames_sent += 1;
        self.stats.error_frames += 1;
    }

    fn apply(&mut self, now_us: u64, cmd: HostCommand, reply: &mut Vec<u8>) {
        tracing::debug!(?cmd, now_us, "rs400: host command");
        match cmd {
            HostCommand::Single => {
                self.single_due_us = Some(self.single_due_us.map_or(now_us, |s| s.min(now_us)));
            }
            HostCommand::Continuous => {
                if !self.continuous {
                    self.continuous = true;
                    self.anchor_us = now_us;
                    self.shot_n = 0;
                }
            }
            HostCommand::Stop => self.continuous = false,
            HostCommand::Rate(hz) => {
                let hz = hz as f64;
                match self.check_rate(hz) {
                    Ok(()) => {
                        // The next shot follows the new period from now.
                        self.rate_hz = hz;
                        self.anchor_us = now_us;
                        self.shot_n = 1;
                    }
                    Err(e) => {
                        tracing::warn!(error = %e, "rs400: rate change refused");
                        self.stats.refused_commands += 1;
                        let code = match e {
                            DeviceError::RateOutOfRange { .. } => {
                                self.profile.errors.rate_out_of_range
                            }
                            DeviceError::Capacity(_) => self.profile.errors.line_capacity,
                        };
                        self.push_error(code, reply);
                        return;
                    }
                }
            }
            HostCommand::Unit(u) => self.unit = u,
        }
        self.stats.host_commands += 1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn continuous_schedule_single_and_stop() {
        let p = Profile::builtin();
        let mut d = Rs400Device::new(&p, 10.0).expect("10 Hz at 9600 baud");
        assert_eq!(d.next_measurement_due(), Some(0));
        assert_eq!(
            d.measurement(0, Some(123.45)).as_deref(),
            Some(&b"DIST:0123.45M\r\n"[..])
        );
        assert_eq!(d.next_measurement_due(), Some(100_000));
        assert_eq!(d.measurement(50_000, Some(1.0)), None);
        assert_eq!(
            d.measurement(100_000, None).as_deref(),
            Some(&b"DIST:----.--M\r\n"[..])
        );
        assert!(d.on_host_bytes(150_000, b"X\r").is_empty());
        assert_eq!(d.next_measurement_due(), None);
        assert!(d.on_host_bytes(160_000, b"S\r").is_empty());
        assert_eq!(d.next_measurement_due(), Some(160_000));
        assert!(d.measurement(160_100, Some(2.0)).is_some());
        assert_eq!(d.next_measurement_due(), None);
        assert_eq!(d.on_host_bytes(170_000, b"R500\r"), b"ERR:03\r\n");
        assert_eq!(
            d.on_host_bytes(170_000, b"R100\r"),
            b"ERR:04\r\n",
            "100 Hz × 15 B × 10 > 9600"
        );
        assert!(d.on_host_bytes(170_000, b"R50\rUF\rC\r").is_empty());
        assert_eq!(d.next_measurement_due(), Some(170_000));
        assert_eq!(
            d.measurement(170_000, Some(0.3048)).as_deref(),
            Some(&b"DIST:0001.00F\r\n"[..])
        );
        assert_eq!(d.next_measurement_due(), Some(190_000));
        let s = d.stats();
        assert_eq!(
            (
                s.frames_sent,
                s.no_target_frames,
                s.error_frames,
                s.host_commands
            ),
            (6, 1, 2, 5)
        );
    }

    #[test]
    fn falling_behind_skips_shots() {
        let mut d = Rs400Device::new(&Profile::builtin(), 10.0).expect("ok");
        assert!(d.measurement(0, Some(1.0)).is_some());
        assert!(d.measurement(1_000_000, Some(1.0)).is_some());
        assert_eq!(d.next_measurement_due(), Some(1_100_000));
        assert_eq!(d.stats().skipped_shots, 9);
    }

    #[test]
    fn constructor_refuses() {
        let p = Profile::builtin();
        assert!(matches!(
            Rs400Device::new(&p, 5.0),
            Err(DeviceError::RateOutOfRange { .. })
        ));
        let e = Rs400Device::new(&p, 200.0).unwrap_err();
        assert!(
            e.to_string().contains("30000 bit/s") && e.to_string().contains("9600"),
            "{e}"
        );
    }
}
