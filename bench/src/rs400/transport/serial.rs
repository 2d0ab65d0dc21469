//! The real serial port transport (USB adapter, UART): opened with the line's
//! settings, reopened when the device comes back.

use std::io::{Read, Write};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use super::{LinkState, TransportError, WriteOutcome};
use crate::rs400::{Parity, SerialLine};

/// How often a vanished serial port is looked for again.
const REOPEN_INTERVAL: Duration = Duration::from_millis(250);

/// A real serial port (USB adapter, UART) that reopens when the device comes back.
pub struct SerialLink {
    path: PathBuf,
    line: SerialLine,
    pub(super) port: Option<Box<dyn serialport::SerialPort>>,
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
    pub(super) fn refresh(&mut self) -> Option<LinkState> {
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
                tracing::debug!(error = %crate::error_chain(&e), "rs400 serial: reopen failed");
                None
            }
        }
    }

    pub(super) fn write(&mut self, bytes: &[u8]) -> WriteOutcome {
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

    pub(super) fn read(&mut self, buf: &mut [u8]) -> usize {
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
