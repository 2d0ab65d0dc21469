//! Byte transports for the emulated RS400 — a pseudo-terminal whose slave the
//! flight software opens, or a real serial port — with reader detection,
//! reconnects, and [`LineRunner`], the thread that owns transport, pacer and
//! device.
//!
//! Linux pty notes: the bench closes its own copy of the slave so that the
//! master reports `POLLHUP` (and reads return `EIO`) while nobody has the slave
//! open; bytes are then dropped and counted instead of filling the buffer. The
//! master is non-blocking: a reader that opened the slave but stopped reading
//! makes writes fail with `EAGAIN`, and those bytes are dropped and counted too.
//!
//! A pty delivers asynchronously: `write` on the master queues the bytes and a
//! kernel work item moves them to the slave's read buffer a little later (µs,
//! or ms under load). Lockstep needs "every frame measured up to a state is
//! readable before the state leaves", so [`Transport::settle`] waits until the
//! slave's input queue (`FIONREAD` through a short-lived slave fd) holds the
//! bytes written since the last call.

use crate::faults::{FaultEvent, LineFaultModel};
use crate::wire::{Direction, WireChunk};
use std::io::{Read, Write};
use std::os::fd::{AsFd, AsRawFd, OwnedFd};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc::{Receiver, RecvTimeoutError, Sender, channel};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use nix::errno::Errno;
use nix::fcntl::{FcntlArg, OFlag, fcntl};
use nix::poll::{PollFd, PollFlags, PollTimeout, poll};
use nix::sys::termios::{FlushArg, SetArg, cfmakeraw, tcflush, tcgetattr, tcsetattr};
use serde::Serialize;

use super::device::{DeviceStats, Rs400Device};
use super::line::{Clock, MonotonicClock, Pacer, PacerStats};
use crate::scene::{Parity, SerialLine};

/// How often a vanished serial port is looked for again.
const REOPEN_INTERVAL: Duration = Duration::from_millis(250);
/// Longest the runner waits before looking at host bytes and the link again.
const POLL_INTERVAL: Duration = Duration::from_millis(1);

/// Errors opening a transport.
#[derive(Debug, thiserror::Error)]
pub enum TransportError {
    /// A pty operation failed.
    #[error("rs400 pty: {what}")]
    Pty {
        /// The step that failed.
        what: &'static str,
        /// The OS error.
        source: Errno,
    },
    /// The `--link` symlink could not be made.
    #[error("rs400 pty: link {path}: {message}")]
    Link {
        /// The link path.
        path: PathBuf,
        /// What went wrong.
        message: String,
    },
    /// A serial port could not be opened.
    #[error("rs400 serial {path}")]
    Serial {
        /// The device path.
        path: PathBuf,
        /// The serialport error.
        source: serialport::Error,
    },
    /// The runner thread could not be started.
    #[error("rs400 line runner: cannot spawn thread: {0}")]
    Spawn(std::io::Error),
}

/// Whether someone is at the far end.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum LinkState {
    /// Bytes are delivered.
    Connected,
    /// The pty exists but nobody has its slave open; bytes are dropped.
    NoReader,
    /// The serial port is gone (unplugged); bytes are dropped; reopening is attempted.
    Disconnected,
}

/// What became of bytes handed to a transport.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct WriteOutcome {
    /// Bytes delivered.
    pub written: usize,
    /// Bytes dropped (no reader, buffer full, port gone).
    pub dropped: usize,
    /// The write failed with an error other than "nobody listening" / "would block".
    pub error: bool,
}

/// A pseudo-terminal whose slave path the flight software opens.
#[derive(Debug)]
pub struct PtyPort {
    master: OwnedFd,
    slave_path: PathBuf,
    link: Option<PathBuf>,
    reader: bool,
    /// Bytes written since the last [`PtyPort::settle`].
    unsettled: usize,
}

nix::ioctl_read_bad!(
    /// Bytes waiting in a tty's input queue (`FIONREAD`, as `TIOCINQ`).
    input_queue_len,
    nix::libc::FIONREAD,
    nix::libc::c_int
);

impl PtyPort {
    /// Creates a pty pair (raw, non-blocking master) and optionally a symlink `link` to its slave.
    pub fn open(link: Option<&Path>) -> Result<PtyPort, TransportError> {
        let pty = |what| move |source| TransportError::Pty { what, source };
        let pair = nix::pty::openpty(None, None).map_err(pty("openpty"))?;
        for fd in [pair.slave.as_fd(), pair.master.as_fd()] {
            // Raw on both sides: no echo of our frames back as "host bytes",
            // no CR→LF mapping, no line buffering for a reader that does not set termios.
            let mut t = tcgetattr(fd).map_err(pty("tcgetattr"))?;
            cfmakeraw(&mut t);
            tcsetattr(fd, SetArg::TCSANOW, &t).map_err(pty("tcsetattr"))?;
        }
        let slave_path = nix::unistd::ttyname(pair.slave.as_fd()).map_err(pty("ttyname"))?;
        let flags = fcntl(pair.master.as_fd(), FcntlArg::F_GETFL).map_err(pty("fcntl"))?;
        let flags = OFlag::from_bits_truncate(flags) | OFlag::O_NONBLOCK;
        fcntl(pair.master.as_fd(), FcntlArg::F_SETFL(flags)).map_err(pty("fcntl"))?;
        // Our slave copy is closed here (dropped) so "nobody listening" is visible as POLLHUP.
        drop(pair.slave);
        let link = match link {
            None => None,
            Some(l) => {
                make_link(l, &slave_path)?;
                Some(l.to_path_buf())
            }
        };
        Ok(PtyPort {
            master: pair.master,
            slave_path,
            link,
            reader: false,
            unsettled: 0,
        })
    }

    /// Waits, at most `timeout`, until the bytes written since the last call are readable
    /// at the slave; true when they are (or there were none, or nobody reads), false on
    /// the timeout — a reader that reads between writes, or a slave in canonical mode,
    /// can keep the count below what was written.
    fn settle(&mut self, timeout: Duration) -> bool {
        let expect = std::mem::take(&mut self.unsettled);
        if expect == 0 || !self.reader {
            return true;
        }
        let flags = OFlag::O_RDONLY | OFlag::O_NOCTTY | OFlag::O_NONBLOCK;
        let Ok(fd) = nix::fcntl::open(&self.slave_path, flags, nix::sys::stat::Mode::empty())
        else {
            return false;
        };
        let start = Instant::now();
        loop {
            let mut queued: nix::libc::c_int = 0;
            // SAFETY: FIONREAD writes one c_int through the pointer, which lives on this frame.
            if unsafe { input_queue_len(fd.as_raw_fd(), &mut queued) }.is_err() {
                return false;
            }
            if usize::try_from(queued).is_ok_and(|q| q >= expect) {
                return true;
            }
            if start.elapsed() >= timeout {
                return false;
            }
            std::thread::sleep(Duration::from_micros(20));
        }
    }

    /// The slave device the flight software opens (e.g. `/dev/pts/7`).
    pub fn slave_path(&self) -> &Path {
        &self.slave_path
    }

    /// The stable symlink, if any.
    pub fn link_path(&self) -> Option<&Path> {
        self.link.as_deref()
    }

    /// Whether a reader has the slave open (polls the master for `POLLHUP`).
    fn has_reader(&self) -> bool {
        let mut fds = [PollFd::new(self.master.as_fd(), PollFlags::POLLOUT)];
        match poll(&mut fds, PollTimeout::ZERO) {
            Ok(_) => !fds[0]
                .revents()
                .is_some_and(|r| r.intersects(PollFlags::POLLHUP | PollFlags::POLLERR)),
            Err(_) => false,
        }
    }

    /// Updates reader presence; returns `Some(new_state)` on a change.
    fn refresh(&mut self) -> Option<LinkState> {
        let now = self.has_reader();
        if now == self.reader {
            return None;
        }
        self.reader = now;
        if now {
            tracing::info!(path = %self.slave_path.display(), "rs400 pty: reader opened the slave");
            Some(LinkState::Connected)
        } else {
            tracing::warn!(path = %self.slave_path.display(), "rs400 pty: reader closed the slave; dropping bytes until one returns");
            // Stale bytes must not greet the next reader.
            let _ = tcflush(self.master.as_fd(), FlushArg::TCIOFLUSH);
            Some(LinkState::NoReader)
        }
    }

    fn write(&mut self, bytes: &[u8]) -> WriteOutcome {
        if !self.reader {
            return WriteOutcome {
                written: 0,
                dropped: bytes.len(),
                error: false,
            };
        }
        match nix::unistd::write(self.master.as_fd(), bytes) {
            Ok(n) => {
                self.unsettled += n;
                WriteOutcome {
                    written: n,
                    dropped: bytes.len() - n.min(bytes.len()),
                    error: false,
                }
            }
            Err(Errno::EAGAIN) | Err(Errno::EIO) => WriteOutcome {
                written: 0,
                dropped: bytes.len(),
                error: false,
            },
            Err(e) => {
                tracing::warn!(error = %e, "rs400 pty: write failed");
                WriteOutcome {
                    written: 0,
                    dropped: bytes.len(),
                    error: true,
                }
            }
        }
    }

    fn read(&mut self, buf: &mut [u8]) -> Result<usize, Errno> {
        match nix::unistd::read(self.master.as_fd(), buf) {
            Ok(n) => Ok(n),
            Err(Errno::EAGAIN) | Err(Errno::EIO) => Ok(0),
            Err(e) => Err(e),
        }
    }
}

impl Drop for PtyPort {
    fn drop(&mut self) {
        if let Some(l) = &self.link {
            // Remove the link only if it still points at our slave.
            if std::fs::read_link(l).is_ok_and(|t| t == self.slave_path) {
                let _ = std::fs::remove_file(l);
            }
        }
    }
}

/// Points symlink `link` at `target`, replacing an existing symlink (never a regular file).
fn make_link(link: &Path, target: &Path) -> Result<(), TransportError> {
    let err = |message: String| TransportError::Link {
        path: link.to_path_buf(),
        message,
    };
    match std::fs::symlink_metadata(link) {
        Ok(m) if m.file_type().is_symlink() => {
            std::fs::remove_file(link)
                .map_err(|e| err(format!("cannot replace the old link: {e}")))?;
        }
        Ok(_) => {
            return Err(err(
                "exists and is not a symlink; refusing to replace it".into()
            ));
        }
        Err(_) => {}
    }
    std::os::unix::fs::symlink(target, link).map_err(|e| err(format!("cannot create: {e}")))
}

/// A real serial port (USB adapter, UART) that reopens when the device comes back.
pub struct SerialLink {
    path: PathBuf,
    line: SerialLine,
    port: Option<Box<dyn serialport::SerialPort>>,
    last_try: Instant,
}

impl std::fmt::Debug for SerialLink {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SerialLink")
            .field("path", &self.path)
            .field("open", &self.port.is_some())
            .finish()
    }
}

impl SerialLink {
    /// Opens `path` with `line`'s settings (baud, data bits, parity, stop bits; no flow control).
    pub fn open(path: &Path, line: &SerialLine) -> Result<SerialLink, TransportError> {
        let port = open_port(path, line)?;
        Ok(SerialLink {
            path: path.to_path_buf(),
            line: line.clone(),
            port: Some(port),
            last_try: Instant::now(),
        })
    }

    /// The device path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    fn lost(&mut self, what: &str, e: &std::io::Error) {
        tracing::warn!(path = %self.path.display(), error = %e, "rs400 serial: {what} failed; port lost, will reopen");
        self.port = None;
        self.last_try = Instant::now();
    }

    /// Tries to reopen a lost port; returns `Some(new_state)` on a change.
    fn refresh(&mut self) -> Option<LinkState> {
        if self.port.is_some() || self.last_try.elapsed() < REOPEN_INTERVAL {
            return None;
        }
        self.last_try = Instant::now();
        if !self.path.exists() {
            return None;
        }
        match open_port(&self.path, &self.line) {
            Ok(p) => {
                tracing::info!(path = %self.path.display(), "rs400 serial: port reopened");
                self.port = Some(p);
                Some(LinkState::Connected)
            }
            Err(e) => {
                tracing::debug!(error = %e, "rs400 serial: reopen failed");
                None
            }
        }
    }

    fn write(&mut self, bytes: &[u8]) -> WriteOutcome {
        let Some(port) = self.port.as_mut() else {
            return WriteOutcome {
                written: 0,
                dropped: bytes.len(),
                error: false,
            };
        };
        match port.write(bytes) {
            Ok(n) => WriteOutcome {
                written: n,
                dropped: bytes.len() - n.min(bytes.len()),
                error: false,
            },
            Err(e)
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::TimedOut | std::io::ErrorKind::WouldBlock
                ) =>
            {
                WriteOutcome {
                    written: 0,
                    dropped: bytes.len(),
                    error: false,
                }
            }
            Err(e) => {
                self.lost("write", &e);
                WriteOutcome {
                    written: 0,
                    dropped: bytes.len(),
                    error: true,
                }
            }
        }
    }

    fn read(&mut self, buf: &mut [u8]) -> usize {
        let Some(port) = self.port.as_mut() else {
            return 0;
        };
        match port.bytes_to_read() {
            Ok(0) => {
                // A vanished USB adapter often shows only as POLLHUP on read.
                match port.read(&mut buf[..0]) {
                    Err(e)
                        if !matches!(
                            e.kind(),
                            std::io::ErrorKind::TimedOut | std::io::ErrorKind::WouldBlock
                        ) =>
                    {
                        self.lost("read", &e);
                    }
                    _ => {}
                }
                0
            }
            Ok(_) => match port.read(buf) {
                Ok(n) => n,
                Err(e)
                    if matches!(
                        e.kind(),
                        std::io::ErrorKind::TimedOut | std::io::ErrorKind::WouldBlock
                    ) =>
                {
                    0
                }
                Err(e) => {
                    self.lost("read", &e);
                    0
                }
            },
            Err(e) => {
                self.lost("status", &std::io::Error::other(e.to_string()));
                0
            }
        }
    }
}

fn open_port(
    path: &Path,
    line: &SerialLine,
) -> Result<Box<dyn serialport::SerialPort>, TransportError> {
    let data_bits = match line.data_bits {
        5 => serialport::DataBits::Five,
        6 => serialport::DataBits::Six,
        7 => serialport::DataBits::Seven,
        _ => serialport::DataBits::Eight,
    };
    let parity = match line.parity {
        Parity::None => serialport::Parity::None,
        Parity::Even => serialport::Parity::Even,
        Parity::Odd => serialport::Parity::Odd,
    };
    let stop_bits = if line.stop_bits == 2 {
        serialport::StopBits::Two
    } else {
        serialport::StopBits::One
    };
    serialport::new(path.to_string_lossy(), line.baud)
        .data_bits(data_bits)
        .parity(parity)
        .stop_bits(stop_bits)
        .flow_control(serialport::FlowControl::None)
        .timeout(Duration::from_millis(1))
        .open()
        .map_err(|source| TransportError::Serial {
            path: path.to_path_buf(),
            source,
        })
}

/// A transport the runner writes frames to and reads host bytes from.
#[derive(Debug)]
pub enum Transport {
    /// A pseudo-terminal (paced by the bench).
    Pty(PtyPort),
    /// A real serial port (paced by its UART).
    Serial(SerialLink),
}

impl Transport {
    /// A new pty, optionally with a stable symlink.
    pub fn pty(link: Option<&Path>) -> Result<Transport, TransportError> {
        PtyPort::open(link).map(Transport::Pty)
    }

    /// A real serial port with the line's settings.
    pub fn serial(path: &Path, line: &SerialLine) -> Result<Transport, TransportError> {
        SerialLink::open(path, line).map(Transport::Serial)
    }

    /// The path the far end opens (pty slave or link) or the port's path.
    pub fn device_path(&self) -> &Path {
        match self {
            Transport::Pty(p) => p.link_path().unwrap_or(p.slave_path()),
            Transport::Serial(s) => s.path(),
        }
    }

    /// Whether the bench must pace bytes itself (a pty has no baud; a UART paces itself).
    pub fn needs_pacing(&self) -> bool {
        matches!(self, Transport::Pty(_))
    }

    /// Looks at the far end; returns the new state when it changed.
    pub fn refresh(&mut self) -> Option<LinkState> {
        match self {
            Transport::Pty(p) => p.refresh(),
            Transport::Serial(s) => s.refresh(),
        }
    }

    /// Current state.
    pub fn state(&self) -> LinkState {
        match self {
            Transport::Pty(p) if p.reader => LinkState::Connected,
            Transport::Pty(_) => LinkState::NoReader,
            Transport::Serial(s) if s.port.is_some() => LinkState::Connected,
            Transport::Serial(_) => LinkState::Disconnected,
        }
    }

    /// Writes without blocking; what cannot be delivered is dropped and reported.
    pub fn write(&mut self, bytes: &[u8]) -> WriteOutcome {
        match self {
            Transport::Pty(p) => p.write(bytes),
            Transport::Serial(s) => s.write(bytes),
        }
    }

    /// Waits, at most `timeout`, until the bytes written since the last call are readable
    /// by the far end (pty: in the slave's input queue; a serial port's UART sends them on
    /// its own, so true at once). False on the timeout.
    pub fn settle(&mut self, timeout: Duration) -> bool {
        match self {
            Transport::Pty(p) => p.settle(timeout),
            Transport::Serial(_) => true,
        }
    }

    /// Reads available bytes without blocking (0 when none); a lost serial port reads as 0.
    pub fn read(&mut self, buf: &mut [u8]) -> usize {
        match self {
            Transport::Pty(p) => p.read(buf).unwrap_or_else(|e| {
                tracing::warn!(error = %e, "rs400 pty: read failed");
                0
            }),
            Transport::Serial(s) => s.read(buf),
        }
    }
}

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
    fn push(&mut self, t_us: u64, direction: Direction, bytes: &[u8]) {
        if self.limit == 0 || bytes.is_empty() {
            return;
        }
        if self.held + bytes.len() > self.limit {
            self.dropped_bytes += bytes.len() as u64;
            return;
        }
        self.held += bytes.len();
        self.chunks.push(WireChunk {
            t_us,
            direction,
            bytes: bytes.to_vec(),
        });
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

/// A thread owning a transport, a pacer and a device: the simulation submits
/// measurements (or the runner calls a source), host commands are honoured.
pub struct LineRunner {
    tx: Sender<(u64, Option<f64>)>,
    shared: Arc<Shared>,
    clock: MonotonicClock,
    device_path: PathBuf,
    handle: Option<JoinHandle<()>>,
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
        let clock = MonotonicClock::new();
        let (tx, rx) = channel();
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
            device,
            pacer,
            clock,
            shared: shared.clone(),
            source,
            rx,
            max_late: 0,
            host_bytes: 0,
            faults: faults.filter(LineFaultModel::enabled),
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
    pub fn clock(&self) -> MonotonicClock {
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
    device: Rs400Device,
    pacer: Pacer,
    clock: MonotonicClock,
    shared: Arc<Shared>,
    source: MeasurementSource,
    rx: Receiver<(u64, Option<f64>)>,
    max_late: u64,
    host_bytes: u64,
    faults: Option<LineFaultModel>,
}

impl Worker {
    fn now_us(&self) -> u64 {
        u64::try_from(self.clock.now().as_micros()).unwrap_or(u64::MAX)
    }

    fn run(mut self) {
        let mut buf = [0u8; 4096];
        if !super::line::request_realtime_priority() {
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
                let now = self.now_us();
                let got = buf.get(..n).unwrap_or(&[]);
                lock(&self.shared.tap).push(now, Direction::FromFsw, got);
                let reply = self.device.on_host_bytes(now, got);
                if !reply.is_empty() {
                    self.send(self.clock.now(), &reply);
                }
            }
            match &mut self.source {
                MeasurementSource::Function(f) => {
                    let now = self.clock.now();
                    match self.device.next_measurement_due() {
                        Some(due) if Duration::from_micros(due) <= now => {
                            let range = f(due);
                            if let Some(frame) = self.device.measurement(due, range) {
                                self.send_faulted(due, &frame);
                            }
                        }
                        Some(due) => self
                            .clock
                            .sleep_until(Duration::from_micros(due).min(now + POLL_INTERVAL)),
                        None => self.clock.sleep_until(now + POLL_INTERVAL),
                    }
                }
                MeasurementSource::Channel => match self.rx.recv_timeout(POLL_INTERVAL) {
                    Ok((t, range)) => {
                        if let Some(frame) = self.device.measurement(t, range) {
                            self.send_faulted(t, &frame);
                        }
                    }
                    Err(RecvTimeoutError::Timeout) => {}
                    // Nobody can submit any more; keep honouring host bytes until stopped.
                    Err(RecvTimeoutError::Disconnected) => {
                        self.clock.sleep_until(self.clock.now() + POLL_INTERVAL)
                    }
                },
            }
            self.release_delayed();
            self.publish();
        }
        self.publish();
    }

    /// A measurement frame for sim time `t_us`, through the line faults when there are any.
    fn send_faulted(&mut self, t_us: u64, frame: &[u8]) {
        let Some(model) = self.faults.as_mut() else {
            self.send(Duration::from_micros(t_us), frame);
            return;
        };
        let mut events = Vec::new();
        model.submit(t_us, frame, &mut events);
        let due = model.due(t_us);
        if !events.is_empty() {
            lock(&self.shared.faults).extend(events);
        }
        if !due.is_empty() {
            self.send(Duration::from_micros(t_us), &due);
        }
    }

    /// Bytes held back by latency faults whose time has come.
    fn release_delayed(&mut self) {
        let now_us = self.now_us();
        let Some(model) = self.faults.as_mut() else {
            return;
        };
        let due = model.due(now_us);
        if !due.is_empty() {
            self.send(self.clock.now(), &due);
        }
    }

    fn refresh_link(&mut self) {
        if let Some(state) = self.transport.refresh()
            && state == LinkState::Connected
        {
            self.device.stats_mut().reconnects += 1;
        }
    }

    /// Sends `frame` paced from `due` (or now, if the runner is late).
    fn send(&mut self, due: Duration, frame: &[u8]) {
        let now = self.clock.now();
        let late = u64::try_from(now.saturating_sub(due).as_nanos()).unwrap_or(u64::MAX);
        self.max_late = self.max_late.max(late);
        if self.transport.state() != LinkState::Connected {
            // Nobody listens: keep simulating, count, do not spend time pacing.
            self.device.stats_mut().bytes_dropped += frame.len() as u64;
            return;
        }
        let start = due.max(now);
        let (transport, stats) = (&mut self.transport, self.device.stats_mut());
        // Only the bytes that reached the line are evidence; the frame is one tap chunk
        // stamped with its first byte's time.
        let mut written = Vec::new();
        let mut first_us = None;
        let clock = self.clock;
        self.pacer.send(&self.clock, start, frame, |chunk| {
            let out = transport.write(chunk);
            stats.bytes_dropped += out.dropped as u64;
            if out.error {
                stats.line_errors += 1;
            }
            if out.written > 0 {
                first_us.get_or_insert_with(|| {
                    u64::try_from(clock.now().as_micros()).unwrap_or(u64::MAX)
                });
                written.extend_from_slice(chunk.get(..out.written).unwrap_or(chunk));
            }
        });
        if let Some(t_us) = first_us {
            lock(&self.shared.tap).push(t_us, Direction::ToFsw, &written);
        }
    }

    fn publish(&self) {
        let due = self.device.next_measurement_due().unwrap_or(u64::MAX);
        self.shared.next_due_us.store(due, Ordering::SeqCst);
        let snapshot = RunnerStats {
            device: self.device.stats().clone(),
            pacer: self.pacer.stats().clone(),
            link: self.transport.state(),
            max_start_late_ns: self.max_late,
            host_bytes: self.host_bytes,
        };
        match self.shared.stats.lock() {
            Ok(mut s) => *s = snapshot,
            Err(p) => *p.into_inner() = snapshot,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pty_detects_reader_and_link_is_replaced_and_removed() {
        let dir = std::env::temp_dir().join(format!("rs400-link-{}", std::process::id()));
        let _ = std::fs::create_dir_all(&dir);
        let link = dir.join("rs400");
        let _ = std::fs::remove_file(&link);
        std::os::unix::fs::symlink("/nonexistent", &link).expect("old link");
        let mut t = Transport::pty(Some(&link)).expect("pty");
        let Transport::Pty(p) = &t else { panic!("pty") };
        let slave = p.slave_path().to_path_buf();
        assert_eq!(std::fs::read_link(&link).expect("link"), slave);
        assert_eq!(t.refresh(), None, "no reader yet");
        assert_eq!(t.write(b"lost").dropped, 4);
        let mut reader = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .open(&link)
            .expect("open slave");
        assert_eq!(t.refresh(), Some(LinkState::Connected));
        assert_eq!(t.write(b"hi").written, 2);
        let mut got = [0u8; 2];
        reader.read_exact(&mut got).expect("read");
        assert_eq!(&got, b"hi");
        reader.write_all(b"S\r").expect("write");
        std::thread::sleep(Duration::from_millis(20));
        let mut buf = [0u8; 8];
        assert_eq!(t.read(&mut buf), 2);
        drop(reader);
        assert_eq!(t.refresh(), Some(LinkState::NoReader));
        drop(t);
        assert!(
            std::fs::symlink_metadata(&link).is_err(),
            "link removed on drop"
        );
        let _ = std::fs::remove_dir(&dir);
    }
}
