//! Finding and ending what the flight software left behind: processes that
//! escaped its process group (`setsid`, a double fork) but carry the run's
//! environment mark or hold its output pipes, and the guardian that ends the
//! group if the bench itself dies without a chance to stop it (SIGKILL).
//!
//! Why these and not a cgroup or a subreaper: a cgroup v2 needs a writable,
//! delegated hierarchy, which an unprivileged CI job rarely has; a subreaper
//! (`PR_SET_CHILD_SUBREAPER`) makes orphans our children, and reaping them
//! without `waitpid(-1)` (which would steal the exit status of another run's
//! FSW in `suite -j N`) needs the same search by pid anyway. The environment
//! mark and the pipe inode need nothing but `/proc` of our own uid. What they
//! cannot see is listed in `docs/closed-loop.md` ("Supervision").

use std::os::fd::BorrowedFd;
use std::process::{Child, ChildStdin, Command, Stdio};

/// The environment variable that marks every process of one FSW's tree.
pub const MARK_VAR: &str = "SKYBENCH_FSW_RUN";

/// A process of the FSW's tree found outside its process group.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Stray {
    /// Its pid.
    pub pid: i32,
    /// Its command name (`/proc/PID/comm`), if readable.
    pub comm: String,
}

impl std::fmt::Display for Stray {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "pid {} ({})", self.pid, self.comm)
    }
}

/// The inode of the pipe behind `fd` (what `/proc/PID/fd/N` of every holder
/// shows as `pipe:[INODE]`), if it is a pipe.
pub fn pipe_inode(fd: BorrowedFd<'_>) -> Option<u64> {
    let st = nix::sys::stat::fstat(fd).ok()?;
    (st.st_mode & nix::libc::S_IFMT == nix::libc::S_IFIFO).then_some(st.st_ino)
}

/// Pids of every process in `/proc` but ours.
fn other_pids() -> Vec<i32> {
    let me = std::process::id() as i32;
    let Ok(dir) = std::fs::read_dir("/proc") else {
        return Vec::new();
    };
    dir.filter_map(|e| e.ok()?.file_name().to_str()?.parse::<i32>().ok())
        .filter(|&p| p != me && p > 1)
        .collect()
}

fn stray(pid: i32) -> Stray {
    let comm = std::fs::read_to_string(format!("/proc/{pid}/comm"))
        .map(|s| s.trim_end().to_string())
        .unwrap_or_else(|_| "?".to_string());
    Stray { pid, comm }
}

/// State letter and process group of `pid` (`/proc/PID/stat`), if it exists.
fn state_and_group(pid: i32) -> Option<(String, i32)> {
    let s = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    // The fields follow the command name in parentheses, which may hold spaces:
    // state, ppid, pgrp, …
    let mut rest = s[s.rfind(')')? + 1..].split_whitespace();
    let state = rest.next()?.to_string();
    let _ppid = rest.next()?;
    let pgrp = rest.next()?.parse().ok()?;
    Some((state, pgrp))
}

/// A live process outside process group `group` (whose members the group kill ends).
fn live_outside(pid: i32, group: i32) -> bool {
    state_and_group(pid).is_some_and(|(state, g)| state != "Z" && state != "X" && g != group)
}

/// Live processes outside process group `group` whose environment holds
/// `MARK_VAR=mark`. Only our uid's processes are readable, which are the only
/// ones we could end anyway.
pub fn marked(mark: &str, group: i32) -> Vec<Stray> {
    let entry = format!("{MARK_VAR}={mark}");
    other_pids()
        .into_iter()
        .filter(|&pid| {
            std::fs::read(format!("/proc/{pid}/environ"))
                .is_ok_and(|env| env.split(|&b| b == 0).any(|e| e == entry.as_bytes()))
        })
        .filter(|&pid| live_outside(pid, group))
        .map(stray)
        .collect()
}

/// Whether `pid` holds a descriptor on one of the pipes `inodes`.
pub fn holds(pid: i32, inodes: &[u64]) -> bool {
    let names: Vec<String> = inodes.iter().map(|i| format!("pipe:[{i}]")).collect();
    let Ok(fds) = std::fs::read_dir(format!("/proc/{pid}/fd")) else {
        return false;
    };
    fds.filter_map(Result::ok).any(|fd| {
        std::fs::read_link(fd.path())
            .is_ok_and(|t| names.iter().any(|n| t.as_os_str() == n.as_str()))
    })
}

/// Live processes other than ours, outside process group `group`, that hold
/// a descriptor on one of the pipes `inodes`.
pub fn holders(inodes: &[u64], group: i32) -> Vec<Stray> {
    if inodes.is_empty() {
        return Vec::new();
    }
    other_pids()
        .into_iter()
        .filter(|&pid| holds(pid, inodes) && live_outside(pid, group))
        .map(stray)
        .collect()
}

/// SIGKILL to one process (errors ignored: it may be gone already).
pub fn kill(pid: i32) {
    let _ = nix::sys::signal::kill(
        nix::unistd::Pid::from_raw(pid),
        nix::sys::signal::Signal::SIGKILL,
    );
}

/// A small `sh` that ends the FSW's process group and every marked process
/// when its stdin reaches end of file, i.e. when the bench dies without
/// stopping the FSW (SIGKILL, a crash). `PR_SET_PDEATHSIG` ends only the FSW
/// itself: the signal is not inherited by its children, and the group outlives
/// its leader. On a normal stop the bench kills the guardian first.
pub struct Guardian {
    child: Child,
    /// Held, never written: its close (by the kernel, when we die) is the signal.
    _stdin: Option<ChildStdin>,
}

impl std::fmt::Debug for Guardian {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Guardian")
            .field("pid", &self.child.id())
            .finish()
    }
}

impl Guardian {
    /// Starts the guardian of process group `group` and of the processes marked `mark`.
    /// `None` (with a warning) when `sh` cannot be started: the run goes on unguarded.
    pub fn start(group: i32, mark: &str) -> Option<Guardian> {
        use std::os::unix::process::CommandExt;
        // The mark holds only digits and '-' (see `FswProcess::spawn`), so it is safe
        // inside the script; the script itself does not carry it in its environment.
        let script = format!(
            "read _ ; kill -KILL -- -{group} 2>/dev/null ; \
             for f in /proc/[0-9]*/environ ; do \
               if tr '\\0' '\\n' < \"$f\" 2>/dev/null | grep -qx '{MARK_VAR}={mark}' ; then \
                 p=${{f#/proc/}} ; kill -KILL \"${{p%/environ}}\" 2>/dev/null ; \
               fi ; \
             done"
        );
        let spawned = Command::new("sh")
            .arg("-c")
            .arg(script)
            .env_remove(MARK_VAR)
            .stdin(Stdio::piped())
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            // Its own group: a Ctrl-C at the terminal must not end the guardian first.
            .process_group(0)
            .spawn();
        match spawned {
            Ok(mut child) => {
                let stdin = child.stdin.take();
                Some(Guardian {
                    child,
                    _stdin: stdin,
                })
            }
            Err(e) => {
                tracing::warn!(error = %e, "fsw: cannot start the guardian `sh`; if the bench is killed, the FSW's children may outlive it");
                None
            }
        }
    }
}

impl Drop for Guardian {
    fn drop(&mut self) {
        // Ended without letting it act (the bench stopped the FSW itself): only our
        // death must fire it.
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}
