//! The rig's RS400 line: the pump driven by the loop itself (lockstep) or by
//! the paced line thread (realtime), behind one set of verbs the rig calls each
//! tick.

use std::time::Duration;

use super::clock::PacedClock;
use super::pump::Rs400Pump;
use super::realtime::{LineRunner, MeasurementSource, RunnerStats};
use crate::faults::FaultEvent;
use crate::rs400::DeviceStats;
use crate::rs400::{LinkState, Transport, TransportError};
use crate::time::SimTimeUs;
use crate::wire::WireChunk;

/// Most realtime line traffic held between two drains (one tick): far above any line's rate.
const TAP_LIMIT_BYTES: usize = 16 << 20;

/// Host bytes read per tick at most, in reads of 1 KiB: a flood cannot hold the loop.
const HOST_READS_PER_TICK: usize = 64;

/// Longest a lockstep tick waits for its RS400 frames to reach the FSW's side of the pty.
pub const SETTLE_TIMEOUT: Duration = Duration::from_millis(50);

/// The line in one of its three states.
#[derive(Debug)]
pub(super) enum Rs400Line {
    /// Lockstep: the loop puts frames on the port through the pump as the sim makes them.
    Lockstep { port: Transport, pump: Rs400Pump },
    /// Realtime, before the clock starts (the thread's epoch is sim time 0).
    Pending { port: Transport, pump: Rs400Pump },
    /// Realtime: the paced line thread owns port and pump.
    Realtime(LineRunner),
}

impl Rs400Line {
    /// Realtime: starts the paced thread now on `clock`, tapping the traffic when `tap`.
    pub(super) fn start(self, tap: bool, clock: PacedClock) -> Result<Rs400Line, TransportError> {
        match self {
            Rs400Line::Pending { port, pump } => Self::paced(port, pump, tap, clock),
            other => Ok(other),
        }
    }

    /// Hands the loop's line to a paced thread on `clock` (a run whose clock was decided
    /// paced after it started); the pump, its device state and held bytes carry over.
    pub(super) fn into_paced(
        self,
        tap: bool,
        clock: PacedClock,
    ) -> Result<Rs400Line, TransportError> {
        match self {
            Rs400Line::Lockstep { port, pump } | Rs400Line::Pending { port, pump } => {
                Self::paced(port, pump, tap, clock)
            }
            other => Ok(other),
        }
    }

    fn paced(
        port: Transport,
        pump: Rs400Pump,
        tap: bool,
        clock: PacedClock,
    ) -> Result<Rs400Line, TransportError> {
        let runner = LineRunner::spawn_pump_on(port, pump, MeasurementSource::Channel, clock)?;
        if tap {
            runner.enable_tap(TAP_LIMIT_BYTES);
        }
        Ok(Rs400Line::Realtime(runner))
    }

    /// The paced thread's clock (realtime only).
    pub(super) fn clock(&self) -> Option<PacedClock> {
        match self {
            Rs400Line::Realtime(r) => Some(r.clock()),
            _ => None,
        }
    }

    /// A shot's measurement at `t_us` (`None` = no return); line faults inside the pump.
    pub(super) fn shot(&mut self, t_us: SimTimeUs, range_m: Option<f64>) {
        match self {
            Rs400Line::Lockstep { port, pump } => {
                let bytes = pump.measure(t_us, range_m);
                pump.put(port, t_us, &bytes);
            }
            Rs400Line::Realtime(r) => {
                r.submit(t_us, range_m);
            }
            Rs400Line::Pending { .. } => {}
        }
    }

    /// Lockstep: bytes held back by line latency that are due by `now_us`.
    pub(super) fn release(&mut self, now_us: SimTimeUs) {
        if let Rs400Line::Lockstep { port, pump } = self {
            let bytes = pump.release(now_us);
            pump.put(port, now_us, &bytes);
        }
    }

    /// Lockstep: host bytes that arrived are applied at `now_us` (replies go out at
    /// once); returns the device's new rate when a command changed it.
    pub(super) fn host(&mut self, now_us: SimTimeUs) -> Option<f64> {
        let Rs400Line::Lockstep { port, pump } = self else {
            return None;
        };
        let before = pump.device().rate_hz();
        let mut buf = [0u8; 1024];
        for _ in 0..HOST_READS_PER_TICK {
            let n = port.read(&mut buf);
            if n == 0 {
                break;
            }
            let reply = pump.host(now_us, buf.get(..n).unwrap_or(&[]));
            pump.put(port, now_us, &reply);
        }
        let after = pump.device().rate_hz();
        (after != before).then_some(after)
    }

    /// Lockstep: waits until the frames written since the last call are readable by
    /// the FSW (a pty delivers asynchronously). False when they were not within
    /// [`SETTLE_TIMEOUT`].
    pub(super) fn settle(&mut self) -> bool {
        match self {
            Rs400Line::Lockstep { port, .. } => port.settle(SETTLE_TIMEOUT),
            _ => true,
        }
    }

    /// Looks at the far end (a reader opened or closed the pty, a port came back).
    pub(super) fn refresh(&mut self) {
        if let Rs400Line::Lockstep { port, pump } | Rs400Line::Pending { port, pump } = self
            && port.refresh() == Some(LinkState::Connected)
        {
            pump.stats_mut().reconnects += 1;
        }
    }

    /// Whether someone is at the far end.
    pub(super) fn state(&self) -> LinkState {
        match self {
            Rs400Line::Lockstep { port, .. } | Rs400Line::Pending { port, .. } => port.state(),
            Rs400Line::Realtime(r) => r.stats().link,
        }
    }

    /// The device's counters now.
    pub(super) fn device_stats(&self) -> DeviceStats {
        match self {
            Rs400Line::Lockstep { pump, .. } | Rs400Line::Pending { pump, .. } => {
                pump.device().stats().clone()
            }
            Rs400Line::Realtime(r) => r.stats().device,
        }
    }

    /// The traffic tapped and the line faults injected since the last call.
    pub(super) fn drain(&mut self, wire: &mut Vec<WireChunk>, faults: &mut Vec<FaultEvent>) {
        match self {
            Rs400Line::Lockstep { pump, .. } | Rs400Line::Pending { pump, .. } => {
                faults.extend(pump.drain_fault_events());
                wire.extend(pump.drain_tap());
            }
            Rs400Line::Realtime(r) => {
                faults.extend(r.drain_fault_events());
                wire.extend(r.drain_tap());
            }
        }
    }

    /// Only the line faults injected since the last call (lockstep keeps them in shot order).
    pub(super) fn drain_faults(&mut self, faults: &mut Vec<FaultEvent>) {
        if let Rs400Line::Lockstep { pump, .. } = self {
            faults.extend(pump.drain_fault_events());
        }
    }

    /// Stops the line: the device's final counters, and the realtime thread's timing.
    pub(super) fn finish(self) -> (DeviceStats, Option<RunnerStats>) {
        match self {
            Rs400Line::Lockstep { pump, .. } | Rs400Line::Pending { pump, .. } => {
                (pump.device().stats().clone(), None)
            }
            Rs400Line::Realtime(r) => {
                let s = r.stop();
                (s.device.clone(), Some(s))
            }
        }
    }
}
