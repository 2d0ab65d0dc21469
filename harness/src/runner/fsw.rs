//! Flight-software supervision: the command line with its placeholders, the
//! child in its own process group (killed by the kernel if the bench dies), its
//! output captured line by line, exit detection, and a stop that ends the group
//! and what escaped it, with bounded waits (see `docs/closed-loop.md`).

use std::io::{BufRead, BufReader, Read, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use serde::Serialize;

/// Output lines kept in memory per run; older lines are dropped (and counted)
/// so an FSW that floods its stdout cannot exhaust the bench's memory.
pub const MAX_KEPT_LINES: usize = 20_000;
/// Longest line kept, bytes (the rest is cut off).
const MAX_LINE_BYTES: usize = 4096;
/// Time the FSW gets between SIGTERM and SIGKILL.
pub const TERM_GRACE: Duration = Duration::from_secs(2);
/// Longest wait for the output readers once the FSW's group is dead: a process
/// that escaped the group can hold the pipes open for ever.
pub const OUTPUT_GRACE: Duration = Duration::from_secs(1);

/// Runs started by this process, for the environment mark of each.
static RUNS: AtomicU64 = AtomicU64::new(0);

/// Errors of starting the flight software.
#[derive(Debug, thiserror::Error)]
pub enum FswError {
    /// The command line does not split into words (unbalanced quotes).
    #[error("fsw command `{0}`: unbalanced quotes")]
    Split(String),
    /// The command line is empty.
    #[error("fsw command is empty")]
    Empty,
    /// An unknown `{placeholder}`.
    #[error(
        "fsw command `{command}`: unknown placeholder `{{{name}}}` (known: rs400, baud, mavlink, scene)"
    )]
    Placeholder {
        /// The command line.
        command: String,
        /// The placeholder's name.
        name: String,
    },
    /// The program could not be started.
    #[error("fsw: cannot start `{program}`")]
    Spawn {
        /// The program.
        program: String,
        /// The OS error.
        source: std::io::Error,
    },
    /// The log file could not be created.
    #[error("fsw log {path}")]
    Log {
        /// The file.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
}

/// Values substituted for `{rs400}`, `{baud}`, `{mavlink}` and `{scene}`.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Placeholders {
    /// Serial device the FSW opens (pty slave path).
    pub rs400: String,
    /// Baud of that line.
    pub baud: String,
    /// MAVLink address the FSW opens (the link's peer address).
    pub mavlink: String,
    /// Scene file path.
    pub scene: String,
}

/// Splits `command` into words like a POSIX shell (quotes, backslashes; no
/// expansion, no pipes) and substitutes the placeholders inside each word, so
/// a substituted path with spaces stays one argument.
pub fn expand_command(command: &str, p: &Placeholders) -> Result<Vec<String>, FswError> {
    let words = shlex::split(command).ok_or_else(|| FswError::Split(command.to_string()))?;
    if words.is_empty() {
        return Err(FswError::Empty);
    }
    words
        .iter()
        .map(|w| {
            substitute(w, p).map_err(|name| FswError::Placeholder {
                command: command.to_string(),
                name,
            })
        })
        .collect()
}

/// Replaces every `{name}` in `word`; `{{` and `}}` stand for literal braces.
fn substitute(word: &str, p: &Placeholders) -> Result<String, String> {
    let mut out = String::with_capacity(word.len());
    let mut rest = word;
    while let Some(i) = rest.find(['{', '}']) {
        out.push_str(&rest[..i]);
        let tail = &rest[i..];
        if tail.starts_with("{{") || tail.starts_with("}}") {
            out.push_str(&tail[..1]);
            rest = &tail[2..];
            continue;
        }
        if let Some(after) = tail.strip_prefix('}') {
            out.push('}');
            rest = after;
            continue;
        }
        let Some(end) = tail.find('}') else {
            out.push_str(tail);
            rest = "";
            break;
        };
        let name = &tail[1..end];
        out.push_str(match name {
            "rs400" => &p.rs400,
            "baud" => &p.baud,
            "mavlink" => &p.mavlink,
            "scene" => &p.scene,
            other => return Err(other.to_string()),
        });
        rest = &tail[end + 1..];
    }
    out.push_str(rest);
    Ok(out)
}

/// Which stream a line came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum Stream {
    /// Standard output.
    Stdout,
    /// Standard error.
    Stderr,
}

/// One line the FSW printed.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct OutputLine {
    /// Wall time since the FSW started, seconds.
    pub wall_s: f64,
    /// The stream.
    pub stream: Stream,
    /// The text (lossy UTF-8, without the newline).
    pub text: String,
}

#[derive(Default)]
struct Captured {
    lines: std::collections::VecDeque<OutputLine>,
    dropped: u64,
    log: Option<std::fs::File>,
}

/// A running flight software.
pub struct FswProcess {
    child: Child,
    pid: i32,
    started: Instant,
    captured: Arc<Mutex<Captured>>,
    readers: Vec<JoinHandle<()>>,
    status: Option<ExitStatus>,
    argv: Vec<String>,
    /// `SKYBENCH_FSW_RUN`'s value in the FSW's environment (inherited by its tree).
    mark: String,
    /// Inodes of the stdout and stderr pipes (their holders are the FSW's tree).
    pipes: Vec<u64>,
    guardian: Option<super::proctree::Guardian>,
    /// What the stop found outside the group and ended, in words.
    leftovers: Vec<String>,
}

impl std::fmt::Debug for FswProcess {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("FswProcess")
            .field("pid", &self.pid)
            .field("argv", &self.argv)
            .field("status", &self.status)
            .finish()
    }
}

impl FswProcess {
    /// Starts `argv` in a new process group (so a stop reaches its children
    /// too), stdin closed, stdout/stderr captured; also appended to `log` if given.
    ///
    /// The child gets `PR_SET_PDEATHSIG(SIGKILL)`, so it dies with the thread that
    /// started it (the run's thread, which also stops it), and its environment
    /// carries a per-run mark (`SKYBENCH_FSW_RUN`) that its descendants inherit. A
    /// guardian `sh` ends the group and the marked processes if the bench dies.
    pub fn spawn(argv: &[String], log: Option<&Path>) -> Result<FswProcess, FswError> {
        use std::os::fd::AsFd;
        use std::os::unix::process::CommandExt;
        let (program, args) = argv.split_first().ok_or(FswError::Empty)?;
        let log = log
            .map(|path| {
                std::fs::File::create(path).map_err(|source| FswError::Log {
                    path: path.to_path_buf(),
                    source,
                })
            })
            .transpose()?;
        let parent = nix::unistd::getpid().as_raw();
        let mark = format!("{parent}-{}", RUNS.fetch_add(1, Ordering::Relaxed));
        let mut cmd = Command::new(program);
        cmd.args(args)
            .env(super::proctree::MARK_VAR, &mark)
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .process_group(0);
        // SAFETY: the closure runs in the forked child before exec and makes only
        // async-signal-safe system calls (prctl, getppid); it allocates nothing.
        unsafe {
            cmd.pre_exec(move || {
                use nix::libc;
                if libc::prctl(
                    libc::PR_SET_PDEATHSIG,
                    libc::SIGKILL as libc::c_ulong,
                    0,
                    0,
                    0,
                ) != 0
                {
                    return Err(std::io::Error::last_os_error());
                }
                // The bench may have died between fork and prctl: then no signal
                // would ever come, and we must not start an orphan FSW.
                if libc::getppid() != parent {
                    return Err(std::io::Error::other("the bench exited during the spawn"));
                }
                Ok(())
            });
        }
        let mut child = cmd.spawn().map_err(|source| FswError::Spawn {
            program: program.clone(),
            source,
        })?;
        let pid = i32::try_from(child.id()).unwrap_or(i32::MAX);
        let started = Instant::now();
        let captured = Arc::new(Mutex::new(Captured {
            log,
            ..Captured::default()
        }));
        let mut readers = Vec::new();
        let mut pipes = Vec::new();
        if let Some(out) = child.stdout.take() {
            pipes.extend(super::proctree::pipe_inode(out.as_fd()));
            readers.push(reader(out, Stream::Stdout, started, captured.clone()));
        }
        if let Some(err) = child.stderr.take() {
            pipes.extend(super::proctree::pipe_inode(err.as_fd()));
            readers.push(reader(err, Stream::Stderr, started, captured.clone()));
        }
        let guardian = super::proctree::Guardian::start(pid, &mark);
        Ok(FswProcess {
            child,
            pid,
            started,
            captured,
            readers,
            status: None,
            argv: argv.to_vec(),
            mark,
            pipes,
            guardian,
            leftovers: Vec::new(),
        })
    }

    /// The command line as started.
    pub fn argv(&self) -> &[String] {
        &self.argv
    }

    /// Process id (also the process group id).
    pub fn pid(&self) -> i32 {
        self.pid
    }

    /// The exit status if the FSW has exited (never blocks).
    pub fn try_exit(&mut self) -> Option<ExitStatus> {
        if self.status.is_none() {
            self.status = self.child.try_wait().ok().flatten();
        }
        self.status
    }

    /// Stops the FSW: SIGTERM to its process group, up to [`TERM_GRACE`] to
    /// exit, then SIGKILL to the group; then SIGKILL to every process that
    /// escaped the group but carries the run's mark, and up to
    /// [`OUTPUT_GRACE`] for the output readers. A process still holding the
    /// output after that is named in [`FswProcess::leftovers`], killed, and
    /// given one more grace; then the readers are left behind rather than
    /// waited for. Returns the exit status. Idempotent; never blocks for long.
    pub fn stop(&mut self) -> Option<ExitStatus> {
        use nix::sys::signal::{Signal, killpg};
        use nix::unistd::Pid;
        let group = Pid::from_raw(self.pid);
        if self.try_exit().is_none() {
            let _ = killpg(group, Signal::SIGTERM);
            let deadline = Instant::now() + TERM_GRACE;
            while self.try_exit().is_none() && Instant::now() < deadline {
                std::thread::sleep(Duration::from_millis(5));
            }
            if self.try_exit().is_none() {
                let _ = killpg(group, Signal::SIGKILL);
                self.status = self.child.wait().ok();
            }
        }
        if self.readers.is_empty() && self.guardian.is_none() {
            return self.status;
        }
        // Children it left in its group would keep our pipes open: end them too.
        let _ = killpg(group, Signal::SIGKILL);
        for s in super::proctree::marked(&self.mark, self.pid) {
            let held = if super::proctree::holds(s.pid, &self.pipes) {
                " and held its output open"
            } else {
                ""
            };
            super::proctree::kill(s.pid);
            let what = format!("{s} escaped the FSW's process group{held}; killed");
            tracing::warn!("fsw: {what}");
            self.leftovers.push(what);
        }
        if !self.join_readers(OUTPUT_GRACE) {
            // Unmarked (it cleared its environment) but it has our pipes: the FSW's too.
            for s in super::proctree::holders(&self.pipes, self.pid) {
                super::proctree::kill(s.pid);
                let what = format!("{s} held the FSW's output open after it ended; killed");
                tracing::warn!("fsw: {what}");
                self.leftovers.push(what);
            }
            if !self.join_readers(OUTPUT_GRACE) {
                tracing::warn!(
                    "fsw: a process still holds the FSW's output open; no longer waiting for it"
                );
                self.leftovers
                    .push("an unknown process held the FSW's output open; not waited for".into());
                self.readers.clear();
            }
        }
        // The group is stopped: the guardian has nothing left to guard.
        self.guardian = None;
        self.status
    }

    /// Joins the output readers that finish within `grace`; true when none is left.
    fn join_readers(&mut self, grace: Duration) -> bool {
        let deadline = Instant::now() + grace;
        loop {
            let (done, running): (Vec<_>, Vec<_>) =
                self.readers.drain(..).partition(JoinHandle::is_finished);
            for h in done {
                let _ = h.join();
            }
            self.readers = running;
            if self.readers.is_empty() {
                return true;
            }
            if Instant::now() >= deadline {
                return false;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
    }

    /// What the stop found outside the FSW's process group (escaped processes,
    /// holders of its output), in words; empty for a well-behaved FSW.
    pub fn leftovers(&self) -> &[String] {
        &self.leftovers
    }

    /// The mark in the FSW's environment (`SKYBENCH_FSW_RUN=…`).
    pub fn mark(&self) -> &str {
        &self.mark
    }

    /// Every line kept so far, in arrival order.
    pub fn output(&self) -> Vec<OutputLine> {
        match self.captured.lock() {
            Ok(c) => c.lines.iter().cloned().collect(),
            Err(p) => p.into_inner().lines.iter().cloned().collect(),
        }
    }

    /// The last `n` lines' text.
    pub fn tail(&self, n: usize) -> Vec<String> {
        let out = self.output();
        let skip = out.len().saturating_sub(n);
        out.into_iter().skip(skip).map(|l| l.text).collect()
    }

    /// Lines dropped because more than [`MAX_KEPT_LINES`] arrived.
    pub fn dropped_lines(&self) -> u64 {
        match self.captured.lock() {
            Ok(c) => c.dropped,
            Err(p) => p.into_inner().dropped,
        }
    }

    /// Wall time since start.
    pub fn elapsed(&self) -> Duration {
        self.started.elapsed()
    }
}

impl Drop for FswProcess {
    fn drop(&mut self) {
        self.stop();
    }
}

fn reader(
    pipe: impl Read + Send + 'static,
    stream: Stream,
    started: Instant,
    captured: Arc<Mutex<Captured>>,
) -> JoinHandle<()> {
    std::thread::spawn(move || {
        let mut r = BufReader::new(pipe);
        let mut buf = Vec::new();
        loop {
            buf.clear();
            // Bounded read: a line without a newline cannot grow without limit.
            match (&mut r)
                .take(MAX_LINE_BYTES as u64)
                .read_until(b'\n', &mut buf)
            {
                Ok(0) | Err(_) => break,
                Ok(_) => {}
            }
            let text = String::from_utf8_lossy(&buf)
                .trim_end_matches(['\n', '\r'])
                .to_string();
            let line = OutputLine {
                wall_s: started.elapsed().as_secs_f64(),
                stream,
                text,
            };
            let mut c = match captured.lock() {
                Ok(c) => c,
                Err(p) => p.into_inner(),
            };
            if let Some(f) = c.log.as_mut() {
                let tag = match stream {
                    Stream::Stdout => "out",
                    Stream::Stderr => "err",
                };
                let _ = writeln!(f, "{:10.3} {tag} {}", line.wall_s, line.text);
            }
            if c.lines.len() >= MAX_KEPT_LINES {
                c.lines.pop_front();
                c.dropped += 1;
            }
            c.lines.push_back(line);
        }
    })
}

/// A short human description of an exit status ("exit 3", "signal 9 (SIGKILL)").
pub fn describe_exit(status: &ExitStatus) -> String {
    use std::os::unix::process::ExitStatusExt;
    if let Some(code) = status.code() {
        format!("exit {code}")
    } else if let Some(sig) = status.signal() {
        match nix::sys::signal::Signal::try_from(sig) {
            Ok(s) => format!("signal {sig} ({})", s.as_str()),
            Err(_) => format!("signal {sig}"),
        }
    } else {
        "unknown exit".to_string()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ph() -> Placeholders {
        Placeholders {
            rs400: "/dev/pts/9".into(),
            baud: "9600".into(),
            mavlink: "udpout:127.0.0.1:5000".into(),
            scene: "/tmp/a b.toml".into(),
        }
    }

    #[test]
    fn placeholders_are_substituted_per_word() {
        let argv = expand_command(
            "saa fly --rs400 {rs400} --baud={baud} --mavlink '{mavlink}' {scene} '{{x}}'",
            &ph(),
        )
        .expect("expand");
        assert_eq!(
            argv,
            [
                "saa",
                "fly",
                "--rs400",
                "/dev/pts/9",
                "--baud=9600",
                "--mavlink",
                "udpout:127.0.0.1:5000",
                "/tmp/a b.toml",
                "{x}"
            ]
        );
    }

    #[test]
    fn bad_commands_are_refused() {
        assert!(matches!(
            expand_command("a {nope}", &ph()),
            Err(FswError::Placeholder { .. })
        ));
        assert!(matches!(
            expand_command("a 'b", &ph()),
            Err(FswError::Split(_))
        ));
        assert!(matches!(expand_command("  ", &ph()), Err(FswError::Empty)));
    }

    #[test]
    fn output_is_captured_and_stop_kills_the_group() {
        let argv: Vec<String> = ["sh", "-c", "echo hello; echo oops >&2; sleep 30 & sleep 30"]
            .iter()
            .map(|s| s.to_string())
            .collect();
        let mut p = FswProcess::spawn(&argv, None).expect("spawn");
        let t0 = Instant::now();
        while p.output().len() < 2 && t0.elapsed() < Duration::from_secs(5) {
            std::thread::sleep(Duration::from_millis(10));
        }
        assert!(p.try_exit().is_none());
        let status = p.stop().expect("status");
        assert!(!status.success());
        assert!(t0.elapsed() < Duration::from_secs(5), "stop took too long");
        let texts: Vec<String> = p.output().into_iter().map(|l| l.text).collect();
        assert!(texts.contains(&"hello".to_string()));
        assert!(texts.contains(&"oops".to_string()));
        // stop() joined the readers, so every holder of the pipes — including
        // the background `sleep` — is dead (an orphan would keep them open).
    }

    /// Whether `pid` is gone or a zombie.
    fn dead(pid: i32) -> bool {
        match std::fs::read_to_string(format!("/proc/{pid}/stat")) {
            Err(_) => true,
            Ok(s) => s
                .rfind(')')
                .and_then(|i| s[i + 1..].split_whitespace().next())
                .is_some_and(|st| st == "Z" || st == "X"),
        }
    }

    #[test]
    fn stop_ends_escaped_grandchildren_in_bounded_time() {
        // One escapee keeps the mark (found by it), one clears its environment
        // (found as a holder of the stdout pipe). Both keep stdout open.
        let argv: Vec<String> = [
            "sh",
            "-c",
            "setsid sleep 300 & a=$!; env -i setsid sleep 301 & b=$!; echo $a $b; sleep 30",
        ]
        .iter()
        .map(|s| s.to_string())
        .collect();
        let mut p = FswProcess::spawn(&argv, None).expect("spawn");
        let t0 = Instant::now();
        while p.output().is_empty() && t0.elapsed() < Duration::from_secs(10) {
            std::thread::sleep(Duration::from_millis(10));
        }
        let pids: Vec<i32> = p
            .output()
            .first()
            .map(|l| {
                l.text
                    .split_whitespace()
                    .filter_map(|w| w.parse().ok())
                    .collect()
            })
            .unwrap_or_default();
        assert_eq!(pids.len(), 2, "{:?}", p.output());
        // Both must have escaped (setsid done, sleep running) before the stop, or a
        // slow machine lets the group kill take one that has not left yet.
        let is_sleep = |q: i32| {
            std::fs::read_to_string(format!("/proc/{q}/comm")).is_ok_and(|c| c.trim() == "sleep")
        };
        let t0 = Instant::now();
        while !pids.iter().all(|&q| is_sleep(q)) && t0.elapsed() < Duration::from_secs(10) {
            std::thread::sleep(Duration::from_millis(10));
        }
        let t1 = Instant::now();
        p.stop();
        let took = t1.elapsed();
        assert!(took < Duration::from_secs(10), "stop took {took:?}");
        let t2 = Instant::now();
        while !pids.iter().all(|&q| dead(q)) && t2.elapsed() < Duration::from_secs(5) {
            std::thread::sleep(Duration::from_millis(20));
        }
        for &q in &pids {
            if !dead(q) {
                super::super::proctree::kill(q);
            }
        }
        assert!(pids.iter().all(|&q| dead(q)), "{pids:?} outlived the stop");
        let left = p.leftovers().join("; ");
        assert!(
            left.contains(&format!("pid {} (sleep) escaped", pids[0])),
            "{left}"
        );
        assert!(
            left.contains(&format!(
                "pid {} (sleep) held the FSW's output open",
                pids[1]
            )),
            "{left}"
        );
    }

    #[test]
    fn exit_codes_are_described() {
        let mut p =
            FswProcess::spawn(&["sh".into(), "-c".into(), "exit 3".into()], None).expect("spawn");
        let t0 = Instant::now();
        while p.try_exit().is_none() && t0.elapsed() < Duration::from_secs(5) {
            std::thread::sleep(Duration::from_millis(5));
        }
        let s = p.try_exit().expect("exited");
        assert_eq!(describe_exit(&s), "exit 3");
    }
}
