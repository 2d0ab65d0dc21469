//! The RS400 pump: the one path range frames take from the emulated device to
//! a port — device → line faults → port → tap — with no I/O of its own
//! (sans-io, as the mcap crate's core): the lockstep loop and the realtime line
//! thread are thin drivers that own the port and the clock and call it.
//!
//! Every byte the bench puts on an RS400 port goes through [`write_to_port`];
//! line faults are applied only in [`Rs400Pump::measure`]. What reached the line
//! (not what was offered) is tapped for the evidence.

use std::time::Duration;

use crate::faults::{FaultEvent, LineFaultModel};
use crate::rs400::{Clock, Pacer};
use crate::rs400::{DeviceStats, Rs400Device};
use crate::rs400::{LinkState, Transport};
use crate::time::SimTimeUs;
use crate::wire::{Direction, WireChunk};

/// The device, its faulted line and the tap, between a simulation and a port.
#[derive(Debug)]
pub struct Rs400Pump {
    device: Rs400Device,
    faults: LineFaultModel,
    fault_events: Vec<FaultEvent>,
    tap: Option<Vec<WireChunk>>,
    max_start_late_ns: u64,
}

impl Rs400Pump {
    /// A pump for `device` whose frames pass the line faults `faults`; `tap` keeps the
    /// line's traffic both ways for [`Rs400Pump::drain_tap`].
    pub fn new(device: Rs400Device, faults: LineFaultModel, tap: bool) -> Self {
        Self {
            device,
            faults,
            fault_events: Vec::new(),
            tap: tap.then(Vec::new),
            max_start_late_ns: 0,
        }
    }

    /// Starts (or stops) tapping the line's traffic.
    pub fn set_tap(&mut self, on: bool) {
        match (on, self.tap.is_some()) {
            (true, false) => self.tap = Some(Vec::new()),
            (false, true) => self.tap = None,
            _ => {}
        }
    }

    /// The emulated device.
    pub fn device(&self) -> &Rs400Device {
        &self.device
    }

    /// The emulated device's counters, mutable (reconnects are counted by the driver).
    pub fn stats_mut(&mut self) -> &mut DeviceStats {
        self.device.stats_mut()
    }

    /// The measurement for sim time `t_us` (`None` = no return) handed to the device:
    /// the bytes to put on the line now — the device's frame, if one was due, through
    /// the line faults (which may hold it back, corrupt it or lose it).
    pub fn measure(&mut self, t_us: SimTimeUs, range_m: Option<f64>) -> Vec<u8> {
        let Some(frame) = self.device.measurement(t_us, range_m) else {
            return Vec::new();
        };
        if !self.faults.enabled() {
            return frame;
        }
        self.faults.submit(t_us, &frame, &mut self.fault_events);
        self.faults.due(t_us)
    }

    /// Bytes held back by line latency whose time has come by `now_us`.
    pub fn release(&mut self, now_us: SimTimeUs) -> Vec<u8> {
        if !self.faults.enabled() {
            return Vec::new();
        }
        self.faults.due(now_us)
    }

    /// Host bytes that arrived at `now_us`: tapped and applied to the device; returns
    /// its reply (error frames; not faulted, as a reply is not a measurement).
    pub fn host(&mut self, now_us: SimTimeUs, bytes: &[u8]) -> Vec<u8> {
        self.record(now_us, Direction::FromFsw, bytes);
        self.device.on_host_bytes(now_us, bytes)
    }

    /// Puts `bytes` on `port` at once, as of sim time `t_us` (lockstep: the line is as
    /// fast as the loop).
    pub fn put(&mut self, port: &mut Transport, t_us: SimTimeUs, bytes: &[u8]) {
        if bytes.is_empty() {
            return;
        }
        let written = write_to_port(port, self.device.stats_mut(), bytes);
        self.record(
            t_us,
            Direction::ToFsw,
            bytes.get(..written).unwrap_or(bytes),
        );
    }

    /// Puts `frame` on `port` through `pacer` from `due` on `clock` (or now, if late):
    /// byte by byte at the line's baud on a pty, whole on a UART that paces itself. The
    /// bytes that reached the line are tapped as one chunk stamped with the first byte's
    /// time. A line nobody reads is not paced: its bytes are dropped and counted.
    pub fn put_paced(
        &mut self,
        port: &mut Transport,
        pacer: &mut Pacer,
        clock: &dyn Clock,
        due: Duration,
        frame: &[u8],
    ) {
        if frame.is_empty() {
            return;
        }
        let now = clock.now();
        let late = u64::try_from(now.saturating_sub(due).as_nanos()).unwrap_or(u64::MAX);
        self.max_start_late_ns = self.max_start_late_ns.max(late);
        if port.state() != LinkState::Connected {
            self.device.stats_mut().bytes_dropped += frame.len() as u64;
            return;
        }
        let mut written = Vec::new();
        let mut first_us = None;
        let stats = self.device.stats_mut();
        pacer.send(clock, due.max(now), frame, |chunk| {
            let n = write_to_port(port, stats, chunk);
            if n > 0 {
                first_us.get_or_insert_with(|| micros(clock.now()));
                written.extend_from_slice(chunk.get(..n).unwrap_or(chunk));
            }
        });
        if let Some(t_us) = first_us {
            self.record(t_us, Direction::ToFsw, &written);
        }
    }

    /// The line traffic tapped since the last call, oldest first.
    pub fn drain_tap(&mut self) -> Vec<WireChunk> {
        self.tap.as_mut().map(std::mem::take).unwrap_or_default()
    }

    /// The line faults injected since the last call, oldest first.
    pub fn drain_fault_events(&mut self) -> Vec<FaultEvent> {
        std::mem::take(&mut self.fault_events)
    }

    /// Largest delay of a paced frame's start after its due time, ns.
    pub fn max_start_late_ns(&self) -> u64 {
        self.max_start_late_ns
    }

    fn record(&mut self, t_us: SimTimeUs, direction: Direction, bytes: &[u8]) {
        if let Some(tap) = self.tap.as_mut()
            && !bytes.is_empty()
        {
            tap.push(WireChunk {
                t_us,
                direction,
                bytes: bytes.to_vec(),
            });
        }
    }
}

/// The one place the bench writes RS400 bytes to a port, for both clocks: writes
/// without blocking, counts what could not be delivered and write errors into the
/// device's counters, and returns how many bytes reached the line.
pub fn write_to_port(port: &mut Transport, stats: &mut DeviceStats, bytes: &[u8]) -> usize {
    let out = port.write(bytes);
    stats.bytes_dropped += out.dropped as u64;
    if out.error {
        stats.line_errors += 1;
    }
    out.written
}

/// A clock reading in whole microseconds.
pub(crate) fn micros(d: Duration) -> u64 {
    u64::try_from(d.as_micros()).unwrap_or(u64::MAX)
}
