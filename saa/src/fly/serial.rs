//! The range finder's serial line: opens a device (a real port or a pty) raw
//! 8N1 at the configured baud with termios, and reads it without blocking.

use std::os::fd::{AsFd, OwnedFd};
use std::path::{Path, PathBuf};

use nix::errno::Errno;
use nix::fcntl::{OFlag, open};
use nix::sys::stat::Mode;
use nix::sys::termios::{
    BaudRate, ControlFlags, SetArg, cfmakeraw, cfsetspeed, tcgetattr, tcsetattr,
};

/// Errors of the serial line.
#[derive(Debug, thiserror::Error)]
pub enum SerialError {
    /// The device could not be opened.
    #[error("serial {path}: cannot open")]
    Open {
        /// The device.
        path: PathBuf,
        /// The OS error.
        source: Errno,
    },
    /// termios refused the settings.
    #[error("serial {path}: cannot configure raw 8N1 at {baud} baud")]
    Configure {
        /// The device.
        path: PathBuf,
        /// The baud rate asked for.
        baud: u32,
        /// The OS error.
        source: Errno,
    },
    /// A baud rate termios has no constant for.
    #[error("serial {path}: unsupported baud rate {baud}")]
    BadBaud {
        /// The device.
        path: PathBuf,
        /// The baud rate asked for.
        baud: u32,
    },
    /// Reading failed (the device went away).
    #[error("serial {path}: read failed")]
    Read {
        /// The device.
        path: PathBuf,
        /// The OS error.
        source: Errno,
    },
}

fn baud_rate(baud: u32) -> Option<BaudRate> {
    Some(match baud {
        1200 => BaudRate::B1200,
        2400 => BaudRate::B2400,
        4800 => BaudRate::B4800,
        9600 => BaudRate::B9600,
        19200 => BaudRate::B19200,
        38400 => BaudRate::B38400,
        57600 => BaudRate::B57600,
        115200 => BaudRate::B115200,
        230400 => BaudRate::B230400,
        460800 => BaudRate::B460800,
        921600 => BaudRate::B921600,
        _ => return None,
    })
}

/// Bits on the line per byte for 8N1: start + 8 data + stop.
pub const BITS_PER_BYTE_8N1: u32 = 10;

/// An open, non-blocking serial line.
#[derive(Debug)]
pub struct SerialLine {
    fd: OwnedFd,
    path: PathBuf,
    baud: u32,
    /// The read buffer, reused (read once per state: not zeroed again each time).
    buf: Box<[u8]>,
}

impl SerialLine {
    /// Opens `path` raw 8N1 at `baud`, non-blocking, without becoming its controlling tty.
    pub fn open(path: &Path, baud: u32) -> Result<Self, SerialError> {
        let rate = baud_rate(baud).ok_or_else(|| SerialError::BadBaud {
            path: path.to_path_buf(),
            baud,
        })?;
        let fd = open(
            path,
            OFlag::O_RDWR | OFlag::O_NOCTTY | OFlag::O_NONBLOCK | OFlag::O_CLOEXEC,
            Mode::empty(),
        )
        .map_err(|source| SerialError::Open {
            path: path.to_path_buf(),
            source,
        })?;
        let configure = |fd: &OwnedFd| -> Result<(), Errno> {
            let mut t = tcgetattr(fd.as_fd())?;
            cfmakeraw(&mut t);
            // 8N1, receiver on, ignore modem lines.
            t.control_flags &= !(ControlFlags::PARENB | ControlFlags::CSTOPB | ControlFlags::CSIZE);
            t.control_flags |= ControlFlags::CS8 | ControlFlags::CREAD | ControlFlags::CLOCAL;
            cfsetspeed(&mut t, rate)?;
            tcsetattr(fd.as_fd(), SetArg::TCSANOW, &t)
        };
        configure(&fd).map_err(|source| SerialError::Configure {
            path: path.to_path_buf(),
            baud,
            source,
        })?;
        Ok(Self {
            fd,
            path: path.to_path_buf(),
            baud,
            buf: vec![0; 4096].into_boxed_slice(),
        })
    }

    /// The configured baud rate.
    pub fn baud(&self) -> u32 {
        self.baud
    }

    /// Seconds one byte takes on the line (8N1).
    pub fn byte_time_s(&self) -> f64 {
        f64::from(BITS_PER_BYTE_8N1) / f64::from(self.baud)
    }

    /// Appends every byte waiting to `out` without blocking; returns how many.
    /// A hung-up pty (EIO) reads as zero bytes: the bench may reopen it.
    pub fn read_available(&mut self, out: &mut Vec<u8>) -> Result<usize, SerialError> {
        let mut total = 0;
        loop {
            match nix::unistd::read(self.fd.as_fd(), &mut self.buf[..]) {
                Ok(0) => return Ok(total),
                Ok(n) => {
                    out.extend_from_slice(self.buf.get(..n).unwrap_or(&[]));
                    total += n;
                }
                Err(Errno::EAGAIN) | Err(Errno::EIO) => return Ok(total),
                Err(Errno::EINTR) => continue,
                Err(source) => {
                    return Err(SerialError::Read {
                        path: self.path.clone(),
                        source,
                    });
                }
            }
        }
    }

    /// The device path.
    pub fn path(&self) -> &Path {
        &self.path
    }
}
