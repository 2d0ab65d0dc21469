//! The pseudo-terminal transport: a raw, non-blocking master whose slave the
//! flight software opens.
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
//! readable before the state leaves", so [`super::Transport::settle`] waits until the
//! slave's input queue (`FIONREAD` through a short-lived slave fd) holds the
//! bytes written since the last call.

use std::os::fd::{AsFd, AsRawFd, OwnedFd};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use nix::errno::Errno;
use nix::fcntl::{FcntlArg, OFlag, fcntl};
use nix::poll::{PollFd, PollFlags, PollTimeout, poll};
use nix::sys::termios::{FlushArg, SetArg, cfmakeraw, tcflush, tcgetattr, tcsetattr};

use super::{LinkState, TransportError, WriteOutcome};

/// A pseudo-terminal whose slave path the flight software opens.
#[derive(Debug)]
pub struct PtyPort {
    master: OwnedFd,
    slave_path: PathBuf,
    link: Option<PathBuf>,
    pub(super) reader: bool,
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
    ///
    /// Every descriptor is opened close-on-exec in the same call that creates it
    /// (`posix_openpt(O_CLOEXEC)`, `open(O_CLOEXEC)`): `suite -j N` spawns one
    /// run's FSW while another run opens its pty, and a flag set afterwards
    /// (`openpty`, then `fcntl`) would leave a window for the FSW to inherit
    /// the other run's master.
    pub fn open(link: Option<&Path>) -> Result<PtyPort, TransportError> {
        let pty = |what| move |source| TransportError::Pty { what, source };
        let master = nix::pty::posix_openpt(OFlag::O_RDWR | OFlag::O_NOCTTY | OFlag::O_CLOEXEC)
            .map_err(pty("posix_openpt"))?;
        nix::pty::grantpt(&master).map_err(pty("grantpt"))?;
        nix::pty::unlockpt(&master).map_err(pty("unlockpt"))?;
        let slave_path = PathBuf::from(nix::pty::ptsname_r(&master).map_err(pty("ptsname"))?);
        let slave = nix::fcntl::open(
            &slave_path,
            OFlag::O_RDWR | OFlag::O_NOCTTY | OFlag::O_CLOEXEC,
            nix::sys::stat::Mode::empty(),
        )
        .map_err(pty("open slave"))?;
        let master = OwnedFd::from(master);
        for fd in [slave.as_fd(), master.as_fd()] {
            // Raw on both sides: no echo of our frames back as "host bytes",
            // no CR→LF mapping, no line buffering for a reader that does not set termios.
            let mut t = tcgetattr(fd).map_err(pty("tcgetattr"))?;
            cfmakeraw(&mut t);
            tcsetattr(fd, SetArg::TCSANOW, &t).map_err(pty("tcsetattr"))?;
        }
        let flags = fcntl(master.as_fd(), FcntlArg::F_GETFL).map_err(pty("fcntl"))?;
        let flags = OFlag::from_bits_truncate(flags) | OFlag::O_NONBLOCK;
        fcntl(master.as_fd(), FcntlArg::F_SETFL(flags)).map_err(pty("fcntl"))?;
        // Our slave copy is closed here (dropped) so "nobody listening" is visible as POLLHUP.
        drop(slave);
        let link = match link {
            None => None,
            Some(l) => {
                make_link(l, &slave_path)?;
                Some(l.to_path_buf())
            }
        };
        Ok(PtyPort {
            master,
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
    pub(super) fn settle(&mut self, timeout: Duration) -> bool {
        let expect = std::mem::take(&mut self.unsettled);
        if expect == 0 || !self.reader {
            return true;
        }
        // Close-on-exec: short-lived, but another run's thread may spawn an FSW meanwhile.
        let flags = OFlag::O_RDONLY | OFlag::O_NOCTTY | OFlag::O_NONBLOCK | OFlag::O_CLOEXEC;
        let Ok(fd) = nix::fcntl::open(&self.slave_path, flags, nix::sys::stat::Mode::empty())
        else {
            return false;
        };
        let start = Instant::now();
        let mut flushed = false;
        loop {
            let mut queued: nix::libc::c_int = 0;
            // SAFETY: FIONREAD writes one c_int through the pointer, which lives on this frame.
            if unsafe { input_queue_len(fd.as_raw_fd(), &mut queued) }.is_err() {
                return false;
            }
            if usize::try_from(queued).is_ok_and(|q| q >= expect) {
                return true;
            }
            if !flushed {
                // Deliver what is in flight now: with nothing readable, the tty layer's
                // poll runs the port's pending buffer work itself (n_tty_poll →
                // tty_buffer_flush_work) instead of leaving it to a kernel worker that
                // a loaded machine schedules milliseconds later. Measured on this VM
                // under a build: 15 % of writes were not yet readable right after
                // the write, and took up to 12–16 ms to be; after this poll every one
                // of 100 000 was. (With bytes already queued — a reader that left
                // some unread — the poll does not flush, and the wait below decides.)
                flushed = true;
                let mut fds = [PollFd::new(fd.as_fd(), PollFlags::POLLIN)];
                let _ = poll(&mut fds, PollTimeout::ZERO);
                continue;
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
    pub(super) fn refresh(&mut self) -> Option<LinkState> {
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

    pub(super) fn write(&mut self, bytes: &[u8]) -> WriteOutcome {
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

    pub(super) fn read(&mut self, buf: &mut [u8]) -> Result<usize, Errno> {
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
