//! Byte transports for the emulated RS400 — a pseudo-terminal whose slave the
//! flight software opens ([`pty`]), or a real serial port ([`serial`]) — with
//! reader detection and reconnects. No timing and no protocol here: the pump in
//! [`crate::rig`] decides what to write and when.

mod pty;
mod serial;

use std::path::{Path, PathBuf};
use std::time::Duration;

use nix::errno::Errno;
use serde::Serialize;

pub use pty::PtyPort;
pub use serial::SerialLink;

use crate::rs400::SerialLine;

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
    #[error("rs400 line runner: cannot spawn thread")]
    Spawn(#[source] std::io::Error),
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

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::{Read, Write};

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

    /// `settle` makes what was written readable at the slave at once, even with no
    /// time to wait: its zero-timeout poll runs the kernel's pending delivery instead
    /// of waiting for a worker (without it, a share of writes, 15 % on a loaded VM,
    /// is not yet readable right after the write, and a zero timeout gives up).
    #[test]
    fn pty_settle_delivers_every_write_without_waiting() {
        let mut t = Transport::pty(None).expect("pty");
        let Transport::Pty(p) = &t else { panic!("pty") };
        let mut reader = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .open(p.slave_path())
            .expect("open slave");
        assert_eq!(t.refresh(), Some(LinkState::Connected));
        let frame = [b'D'; 40];
        let mut late = 0;
        for _ in 0..20_000 {
            assert_eq!(t.write(&frame).written, frame.len());
            if !t.settle(Duration::ZERO) {
                late += 1;
            }
            let mut got = [0u8; 40];
            reader.read_exact(&mut got).expect("read the frame");
        }
        assert_eq!(late, 0, "writes not readable when settle returned");
    }
}
