//! The realtime driver of the RS400 pump: a thread that owns the port, the pacer
//! and the pump, paces frames at the line's baud against the wall clock, and
//! honours host commands as they arrive. The simulation submits measurements
//! ([`MeasurementSource::Channel`]) or the thread asks a function for them.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc::{Receiver, RecvTimeoutError, Sender, channel};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::Duration;

use serde::Serialize;

use super::clock::PacedClock;
use super::pump::{Rs400Pump, micros};
use crate::faults::{FaultEvent, LineFaultModel};
use crate::rs400::{Clock, Pacer, PacerStats};
use crate::rs400::{DeviceStats, Rs400Device};
use crate::rs400::{LinkState, Transport, TransportError};
use crate::wire::WireChunk;

/// Longest the runner waits before looking at host bytes and the link again.
const POLL_INTERVAL: Duration = Duration::from_millis(1);

/// Where the runner's measurements come from.
pub enum MeasurementSource {
    /// Pushed by the simulation with [`LineRunner::submit`].
    Channel,
    /// Called by the runner at each due shot with the sim time (µs): range in metres or `None`.
    Function(Box<dyn FnMut(u64) -> Option<f64> + Send>),
}

/// Everything the runner counts.
#[derive(Debug, Clone, Serialize)]
pub struct RunnerStats {
    /// Device and line counters.
    pub device: DeviceStats,
    /// Pacing statistics.
    pub pacer: PacerStats,
    /// The link's state.
    pub link: LinkState,
    /// Largest delay of a frame's start after its due time, ns.
    pub max_start_late_ns: u64,
    /// Host bytes received.
    pub host_bytes: u64,
}

/// The evidence tap: traffic held until the owner drains it, at most `limit` bytes (the
/// rest is counted, not kept, so a consumer that stops draining cannot exhaust memory).
#[derive(Default)]
struct Tap {
    limit: usize,
    held: usize,
    chunks: Vec<WireChunk>,
    dropped_bytes: u64,
}

impl Tap {
    fn push(&mut self, chunk: WireChunk) {
        if self.limit == 0 {
            return;
        }
        let len = chunk.bytes.len();
        if self.held + len > self.limit {
            self.dropped_bytes += len as u64;
            return;
        }
        self.held += len;
        self.chunks.push(chunk);
    }
}

struct Shared {
    stats: Mutex<RunnerStats>,
    next_due_us: AtomicU64,
    stop: AtomicBool,
    tap: Mutex<Tap>,
    /// Faults the line injected, not yet drained.
    faults: Mutex<Vec<FaultEvent>>,
}

/// A thread owning a port, a pacer and the pump: the simulation submits
/// measurements (or the runner calls a source), host commands are honoured.
pub struct LineRunner {
    tx: Sender<(u64, Option<f64>)>,
    shared: Arc<Shared>,
    clock: PacedClock,
    device_path: PathBuf,
    handle: Option<JoinHandle<()>>,
}

impl std::fmt::Debug for LineRunner {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LineRunner")
            .field("device_path", &self.device_path)
            .finish_non_exhaustive()
    }
}

impl LineRunner {
    /// Starts the runner thread; its clock's epoch (sim time 0 in realtime mode) is now.
    pub fn spawn(
        transport: Transport,
        device: Rs400Device,
        source: MeasurementSource,
    ) -> Result<LineRunner, TransportError> {
        Self::spawn_with_faults(transport, device, source, None)
    }

    /// As [`LineRunner::spawn`], with line faults applied to every measurement frame
    /// before it is paced onto the line (bytes held back by latency leave when due, to
    /// within the runner's 1 ms poll); the events are collected for
    /// [`LineRunner::drain_fault_events`]. Host-command replies are not faulted (as in
    /// lockstep).
    pub fn spawn_with_faults(
        transport: Transport,
        device: Rs400Device,
        source: MeasurementSource,
        faults: Option<LineFaultModel>,
    ) -> Result<LineRunner, TransportError> {
        let faults = faults.unwrap_or_else(LineFaultModel::disabled);
        Self::spawn_pump(transport, Rs400Pump::new(device, faults, true), source)
    }

    /// Starts the runner thread driving `pump` on `transport` (its clock's epoch, sim
    /// time 0 in realtime mode, is now). The pump's tap feeds [`LineRunner::drain_tap`].
    pub fn spawn_pump(
        transport: Transport,
        pump: Rs400Pump,
        source: MeasurementSource,
    ) -> Result<LineRunner, TransportError> {
        let clock = PacedClock::starting_at(Duration::ZERO, 1.0);
        Self::spawn_pump_on(transport, pump, source, clock)
    }

    /// As [`LineRunner::spawn_pump`], paced by `clock` (a run switching to paced time
    /// mid-way, or running faster than the wall clock).
    pub fn spawn_pump_on(
        transport: Transport,
        mut pump: Rs400Pump,
        source: MeasurementSource,
        clock: PacedClock,
    ) -> Result<LineRunner, TransportError> {
        pump.set_tap(true);
        let (tx, rx) = channel();
        let device = pump.device();
        let pacer = Pacer::new(&device.profile().serial_line(), transport.needs_pacing());
        let shared = Arc::new(Shared {
            stats: Mutex::new(RunnerStats {
                device: device.stats().clone(),
                pacer: pacer.stats().clone(),
                link: transport.state(),
                max_start_late_ns: 0,
                host_bytes: 0,
            }),
            next_due_us: AtomicU64::new(device.next_measurement_due().unwrap_or(u64::MAX)),
            stop: AtomicBool::new(false),
            tap: Mutex::new(Tap::default()),
            faults: Mutex::new(Vec::new()),
        });
        let device_path = transport.device_path().to_path_buf();
        let worker = Worker {
            transport,
            pump,
            pacer,
            clock,
            shared: shared.clone(),
            source,
            rx,
            host_bytes: 0,
        };
        let handle = std::thread::Builder::new()
            .name("rs400-line".into())
            .spawn(move || worker.run())
            .map_err(TransportError::Spawn)?;
        Ok(LineRunner {
            tx,
            shared,
            clock,
            device_path,
            handle: Some(handle),
        })
    }

    /// Hands a measurement for sim time `t_us` to the device (sent if a shot was due); false if the runner stopped.
    pub fn submit(&self, t_us: u64, range_m: Option<f64>) -> bool {
        self.tx.send((t_us, range_m)).is_ok()
    }

    /// Sim time (µs) of the next due shot, as last published by the runner.
    pub fn next_due_us(&self) -> Option<u64> {
        let v = self.shared.next_due_us.load(Ordering::SeqCst);
        (v != u64::MAX).then_some(v)
    }

    /// The runner's clock now, µs since its start (sim time in realtime mode).
    pub fn now_us(&self) -> u64 {
        u64::try_from(self.clock.now().as_micros()).unwrap_or(u64::MAX)
    }

    /// The runner's clock.
    pub fn clock(&self) -> PacedClock {
        self.clock
    }

    /// The path the far end opens.
    pub fn device_path(&self) -> &Path {
        &self.device_path
    }

    /// A snapshot of the counters.
    pub fn stats(&self) -> RunnerStats {
        match self.shared.stats.lock() {
            Ok(s) => s.clone(),
            Err(p) => p.into_inner().clone(),
        }
    }

    /// Starts keeping the line traffic (both ways) for [`LineRunner::drain_tap`], at most
    /// `limit_bytes` undrained; `0` turns the tap off.
    pub fn enable_tap(&self, limit_bytes: usize) {
        lock(&self.shared.tap).limit = limit_bytes;
    }

    /// The traffic tapped since the last call, oldest first.
    pub fn drain_tap(&self) -> Vec<WireChunk> {
        let mut tap = lock(&self.shared.tap);
        tap.held = 0;
        std::mem::take(&mut tap.chunks)
    }

    /// The line faults injected since the last call, oldest first.
    pub fn drain_fault_events(&self) -> Vec<FaultEvent> {
        std::mem::take(&mut *lock(&self.shared.faults))
    }

    /// Bytes the tap could not keep because it was full (not drained in time).
    pub fn tap_dropped_bytes(&self) -> u64 {
        lock(&self.shared.tap).dropped_bytes
    }

    /// Stops the thread and returns the final counters.
    pub fn stop(mut self) -> RunnerStats {
        self.shutdown();
        self.stats()
    }

    fn shutdown(&mut self) {
        self.shared.stop.store(true, Ordering::SeqCst);
        if let Some(h) = self.handle.take() {
            let _ = h.join();
        }
    }
}

impl Drop for LineRunner {
    fn drop(&mut self) {
        self.shutdown();
    }
}

/// Locks `m`, taking the data of a poisoned lock (a panicked holder left it consistent:
/// every update is a single assignment or push).
fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    match m.lock() {
        Ok(g) => g,
        Err(p) => p.into_inner(),
    }
}

struct Worker {
    transport: Transport,
    pump: Rs400Pump,
    pacer: Pacer,
    clock: PacedClock,
    shared: Arc<Shared>,
    source: MeasurementSource,
    rx: Receiver<(u64, Option<f64>)>,
    host_bytes: u64,
}

impl Worker {
    fn now_us(&self) -> u64 {
        micros(self.clock.now())
    }

    fn run(mut self) {
        let mut buf = [0u8; 4096];
        if !crate::rs400::request_realtime_priority() {
            tracing::debug!(
                "rs400 line runner: no real-time priority; pacing may jitter under load"
            );
        }
        self.refresh_link();
        while !self.shared.stop.load(Ordering::SeqCst) {
            self.refresh_link();
            let n = self.transport.read(&mut buf);
            if n > 0 {
                self.host_bytes += n as u64;
                let now = self.clock.now();
                let reply = self.pump.host(micros(now), buf.get(..n).unwrap_or(&[]));
                self.put(now, &reply);
            }
            match &mut self.source {
                MeasurementSource::Function(f) => {
                    let now = self.clock.now();
                    match self.pump.device().next_measurement_due() {
                        Some(due) if Duration::from_micros(due) <= now => {
                            let range = f(due);
                            let bytes = self.pump.measure(due, range);
                            self.put(Duration::from_micros(due), &bytes);
                        }
                        Some(due) => self
                            .clock
                            .sleep_until(Duration::from_micros(due).min(now + POLL_INTERVAL)),
                        None => self.clock.sleep_until(now + POLL_INTERVAL),
                    }
                }
                MeasurementSource::Channel => match self.rx.recv_timeout(POLL_INTERVAL) {
                    Ok((t, range)) => {
                        let bytes = self.pump.measure(t, range);
                        self.put(Duration::from_micros(t), &bytes);
                    }
                    Err(RecvTimeoutError::Timeout) => {}
                    // Nobody can submit any more; keep honouring host bytes until stopped.
                    Err(RecvTimeoutError::Disconnected) => {
                        self.clock.sleep_until(self.clock.now() + POLL_INTERVAL)
                    }
                },
            }
            // Bytes held back by latency faults leave when due, to within the poll.
            let held = self.pump.release(self.now_us());
            self.put(self.clock.now(), &held);
            self.publish();
        }
        self.publish();
    }

    fn put(&mut self, due: Duration, bytes: &[u8]) {
        let (port, pacer, clock) = (&mut self.transport, &mut self.pacer, &self.clock);
        self.pump.put_paced(port, pacer, clock, due, bytes);
    }

    fn refresh_link(&mut self) {
        if let Some(state) = self.transport.refresh()
            && state == LinkState::Connected
        {
            self.pump.stats_mut().reconnects += 1;
        }
    }

    fn publish(&mut self) {
        let tapped = self.pump.drain_tap();
        if !tapped.is_empty() {
            let mut tap = lock(&self.shared.tap);
            for chunk in tapped {
                tap.push(chunk);
            }
        }
        let faults = self.pump.drain_fault_events();
        if !faults.is_empty() {
            lock(&self.shared.faults).extend(faults);
        }
        let device = self.pump.device();
        let due = device.next_measurement_due().unwrap_or(u64::MAX);
        self.shared.next_due_us.store(due, Ordering::SeqCst);
        *lock(&self.shared.stats) = RunnerStats {
            device: device.stats().clone(),
            pacer: self.pacer.stats().clone(),
            link: self.transport.state(),
            max_start_late_ns: self.pump.max_start_late_ns(),
            host_bytes: self.host_bytes,
        };
    }
}
