//! Output files that cannot lie: an advisory lock per output (a suite's `--out DIR`, a
//! run's `--record FILE`), and writes that reach their final name only complete (temporary
//! name in the same directory, `fsync`, `rename`, `fsync` of the directory). See
//! `docs/evidence.md` ("Output files") and `docs/suites.md`.

use std::fs::{File, OpenOptions};
use std::io::{self, Read, Write};
use std::os::unix::fs::MetadataExt;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use nix::errno::Errno;
use nix::fcntl::{Flock, FlockArg};

/// Exit code of a command that could not write its evidence or outputs (disk full, an
/// output in use by another run, a read-only directory, …): distinct from 2, bad input.
pub const EXIT_OUTPUT: u8 = 3;

/// Name of the lock file a suite holds in its `--out` directory.
pub const DIR_LOCK_NAME: &str = ".skybench.lock";

/// Suffix of an evidence file being streamed: `run.mcap.partial` until it is finalised and
/// renamed to `run.mcap`. A killed run leaves its evidence there.
pub const PARTIAL_SUFFIX: &str = ".partial";

/// Errors of the output layer; every variant names the path.
#[derive(Debug, thiserror::Error)]
pub enum OutputError {
    /// Another process holds the output's lock.
    #[error(
        "{what} is in use by another skybench ({holder}): refusing to write into it \
         (lock {lock}); wait for it, or choose another output",
        what = .guarded.display(), lock = .lock.display()
    )]
    Locked {
        /// The output directory or file.
        guarded: PathBuf,
        /// The lock file.
        lock: PathBuf,
        /// What the holder wrote into the lock (pid, command, start).
        holder: String,
    },
    /// An I/O error on `path`.
    #[error("{path}: {what}", path = .path.display())]
    Io {
        /// The file or directory.
        path: PathBuf,
        /// What was being done.
        what: &'static str,
        /// The OS error.
        #[source]
        source: io::Error,
    },
}

fn io_err(path: &Path, what: &'static str) -> impl FnOnce(io::Error) -> OutputError + use<> {
    let path = path.to_path_buf();
    move |source| OutputError::Io { path, what, source }
}

/// An exclusive advisory lock (`flock`) on a lock file, held until dropped. The lock file
/// carries the holder's pid, command line and start time for the refusal message; it is
/// removed on release. A holder that dies (even by SIGKILL) releases the lock with its
/// file descriptor, so a stale lock file never blocks anyone.
#[derive(Debug)]
pub struct OutputLock {
    path: PathBuf,
    file: Option<Flock<File>>,
}

impl OutputLock {
    /// The lock file.
    pub fn path(&self) -> &Path {
        &self.path
    }
}

impl Drop for OutputLock {
    fn drop(&mut self) {
        // Unlink while still holding the lock: a process that opened the old file will
        // find, once it gets the lock, that the path no longer names it, and retry.
        let _ = std::fs::remove_file(&self.path);
        self.file.take();
    }
}

/// Locks the output directory `dir` (created if missing) for a suite's duration:
/// `dir/.skybench.lock`. A second writer is refused at once, naming the holder.
pub fn lock_dir(dir: &Path) -> Result<OutputLock, OutputError> {
    std::fs::create_dir_all(dir).map_err(io_err(dir, "cannot create the output directory"))?;
    lock_at(&dir.join(DIR_LOCK_NAME), dir)
}

/// Locks one output file (a run's `--record FILE`) through `.FILE.lock` beside it, so two
/// runs recording to the same file cannot interleave their writes.
pub fn lock_file(file: &Path) -> Result<OutputLock, OutputError> {
    let name = file
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "output".into());
    lock_at(&sibling(file, &format!(".{name}.lock")), file)
}

/// `name` in the directory of `path`.
fn sibling(path: &Path, name: &str) -> PathBuf {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.join(name),
        _ => PathBuf::from(name),
    }
}

fn lock_at(lock: &Path, guarded: &Path) -> Result<OutputLock, OutputError> {
    // A bounded number of retries: each retry means a holder released the lock between our
    // open and our flock, which cannot go on for long.
    for _ in 0..100 {
        let file = OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(lock)
            .map_err(io_err(lock, "cannot open the lock file"))?;
        let mut locked = match Flock::lock(file, FlockArg::LockExclusiveNonblock) {
            Ok(l) => l,
            Err((mut file, Errno::EWOULDBLOCK)) => {
                let mut holder = String::new();
                let _ = file.read_to_string(&mut holder);
                let holder = holder.trim().replace('\n', ", ");
                return Err(OutputError::Locked {
                    guarded: guarded.to_path_buf(),
                    lock: lock.to_path_buf(),
                    holder: if holder.is_empty() {
                        "holder unknown: it is just starting".into()
                    } else {
                        holder
                    },
                });
            }
            Err((_, e)) => {
                return Err(OutputError::Io {
                    path: lock.to_path_buf(),
                    what: "cannot lock",
                    source: io::Error::from(e),
                });
            }
        };
        let ours = locked
            .metadata()
            .map_err(io_err(lock, "cannot stat the lock file"))?;
        match std::fs::metadata(lock) {
            Ok(m) if m.dev() == ours.dev() && m.ino() == ours.ino() => {}
            // The previous holder unlinked it as it released: lock the new one.
            _ => continue,
        }
        let command: Vec<String> = std::env::args().collect();
        let info = format!(
            "pid {}\ncommand {}\nsince {}\n",
            std::process::id(),
            command.join(" "),
            crate::evidence::now_rfc3339_utc()
        );
        locked
            .set_len(0)
            .and_then(|()| locked.write_all(info.as_bytes()))
            .and_then(|()| locked.flush())
            .map_err(io_err(lock, "cannot write the lock file"))?;
        return Ok(OutputLock {
            path: lock.to_path_buf(),
            file: Some(locked),
        });
    }
    Err(OutputError::Io {
        path: lock.to_path_buf(),
        what: "cannot lock",
        source: io::Error::other("the lock file kept being replaced"),
    })
}

/// `path` with [`PARTIAL_SUFFIX`]: where an evidence file is streamed until finalised.
pub fn partial_path(path: &Path) -> PathBuf {
    let mut s = path.as_os_str().to_os_string();
    s.push(PARTIAL_SUFFIX);
    PathBuf::from(s)
}

/// True when `path` exists and is not a regular file (a device, a pipe: `/dev/stdout`,
/// `/dev/null`): such a target is written in place, never replaced by a rename.
pub fn is_special(path: &Path) -> bool {
    std::fs::metadata(path).is_ok_and(|m| !m.is_file())
}

/// A temporary name for `path` in its own directory (so the rename is atomic), hidden and
/// unique per process and call; it keeps `path`'s extension (image encoders choose the
/// format by it).
pub fn temp_path(path: &Path) -> PathBuf {
    static NEXT: AtomicU64 = AtomicU64::new(0);
    let n = NEXT.fetch_add(1, Ordering::Relaxed);
    let stem = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "output".into());
    let ext = path
        .extension()
        .map(|e| format!(".{}", e.to_string_lossy()))
        .unwrap_or_default();
    sibling(
        path,
        &format!(".{stem}.tmp-{}-{n}{ext}", std::process::id()),
    )
}

/// The directory holding `path` (`.` for a bare file name).
fn parent_dir(path: &Path) -> PathBuf {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

/// `fsync`s the directory holding `path`, so a rename into it survives a power loss.
pub fn sync_parent_io(path: &Path) -> io::Result<()> {
    File::open(parent_dir(path)).and_then(|d| d.sync_all())
}

/// [`sync_parent_io`], the error naming the directory.
pub fn sync_parent(path: &Path) -> Result<(), OutputError> {
    sync_parent_io(path).map_err(io_err(&parent_dir(path), "cannot sync the directory"))
}

/// Renames the finished `tmp` to `path` and syncs the directory. `tmp` must already be
/// synced.
pub fn commit(tmp: &Path, path: &Path) -> Result<(), OutputError> {
    std::fs::rename(tmp, path).map_err(io_err(path, "cannot rename into place"))?;
    sync_parent(path)
}

/// Removes what an earlier run left at `path` after this run failed to write it, so an old
/// file cannot pass for this run's output. Best effort; only regular files.
pub fn remove_stale(path: &Path) {
    if std::fs::symlink_metadata(path).is_ok_and(|m| m.is_file()) {
        let _ = std::fs::remove_file(path);
    }
}

/// Writes `bytes` to `path` so that a file under that name is always complete: into a
/// temporary file beside it, `fsync`, rename, `fsync` of the directory. A device or pipe
/// (`/dev/stdout`) is written in place. On failure nothing is left under `path` (an earlier
/// file there is removed) nor under the temporary name.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), OutputError> {
    if is_special(path) {
        return OpenOptions::new()
            .write(true)
            .open(path)
            .and_then(|mut f| f.write_all(bytes).and_then(|()| f.flush()))
            .map_err(io_err(path, "cannot write"));
    }
    let tmp = temp_path(path);
    let written = (|| {
        let mut f = OpenOptions::new().write(true).create_new(true).open(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()
    })()
    .map_err(io_err(path, "cannot write"))
    .and_then(|()| commit(&tmp, path));
    if written.is_err() {
        let _ = std::fs::remove_file(&tmp);
        remove_stale(path);
    }
    written
}

/// Writes many files into one directory as [`write_atomic`] would each, for thousands
/// of small files (a campaign's scenes): every file into a temporary name, one
/// `syncfs` of the file system instead of an `fsync` per file, then the renames and
/// one `fsync` of the directory. A file under its final name is still always complete;
/// on failure the temporary files are removed and the error names the file.
pub fn write_many_atomic(dir: &Path, files: &[(PathBuf, &[u8])]) -> Result<(), OutputError> {
    let mut temps: Vec<PathBuf> = Vec::with_capacity(files.len());
    let cleanup = |temps: &[PathBuf]| {
        for t in temps {
            let _ = std::fs::remove_file(t);
        }
    };
    for (path, bytes) in files {
        let tmp = temp_path(path);
        let written = OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&tmp)
            .and_then(|mut f| f.write_all(bytes));
        temps.push(tmp);
        if let Err(e) = written {
            cleanup(&temps);
            return Err(io_err(path, "cannot write")(e));
        }
    }
    let synced = File::open(dir).and_then(|d| nix::unistd::syncfs(&d).map_err(io::Error::from));
    if let Err(e) = synced {
        cleanup(&temps);
        return Err(io_err(dir, "cannot sync the file system")(e));
    }
    for (k, ((path, _), tmp)) in files.iter().zip(&temps).enumerate() {
        if let Err(e) = std::fs::rename(tmp, path) {
            cleanup(&temps[k..]);
            return Err(io_err(path, "cannot rename into place")(e));
        }
    }
    File::open(dir)
        .and_then(|d| d.sync_all())
        .map_err(io_err(dir, "cannot sync the directory"))
}

/// Writes the file that `write` produces at a temporary path, then renames it to `path`
/// (as [`write_atomic`], for writers that want a path: plotters, image encoders).
pub fn write_atomic_with<E>(
    path: &Path,
    write: impl FnOnce(&Path) -> Result<(), E>,
    on_io: impl FnOnce(OutputError) -> E,
) -> Result<(), E> {
    if is_special(path) {
        return write(path);
    }
    let tmp = temp_path(path);
    let result = write(&tmp).and_then(|()| {
        File::open(&tmp)
            .and_then(|f| f.sync_all())
            .map_err(io_err(path, "cannot sync"))
            .and_then(|()| commit(&tmp, path))
            .map_err(on_io)
    });
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
        remove_stale(path);
    }
    result
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dir(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("skybench-output-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).expect("dir");
        d
    }

    #[test]
    fn a_second_lock_is_refused_naming_the_holder_and_released_on_drop() {
        let d = dir("lock");
        let first = lock_dir(&d).expect("first lock");
        let second = lock_dir(&d).expect_err("second lock");
        let text = second.to_string();
        assert!(
            text.contains(&format!("pid {}", std::process::id())),
            "{text}"
        );
        assert!(text.contains(&d.display().to_string()), "{text}");
        drop(first);
        assert!(!d.join(DIR_LOCK_NAME).exists(), "lock file removed");
        let _again = lock_dir(&d).expect("lock after release");
        let _ = std::fs::remove_dir_all(&d);
    }

    /// A lock file left by a holder that died (SIGKILL: no unlink) holds no lock: the
    /// next writer takes it over and writes its own pid.
    #[test]
    fn a_stale_lock_file_does_not_block() {
        let d = dir("stale");
        std::fs::write(d.join(DIR_LOCK_NAME), "pid 999999\ncommand dead\n").expect("stale");
        let l = lock_dir(&d).expect("stale lock taken over");
        let text = std::fs::read_to_string(l.path()).expect("lock file");
        assert!(
            text.starts_with(&format!("pid {}\n", std::process::id())),
            "{text}"
        );
        drop(l);
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn atomic_writes_leave_only_the_final_file() {
        let d = dir("atomic");
        let p = d.join("out.json");
        write_atomic(&p, b"{}\n").expect("write");
        assert_eq!(std::fs::read(&p).expect("read"), b"{}\n");
        let names: Vec<_> = std::fs::read_dir(&d)
            .expect("list")
            .map(|e| e.expect("entry").file_name())
            .collect();
        assert_eq!(names.len(), 1, "{names:?}");
        // A write that cannot happen (the directory is gone) names the path.
        let gone = d.join("missing").join("x.json");
        let e = write_atomic(&gone, b"x").expect_err("no directory");
        assert!(e.to_string().contains("x.json"), "{e}");
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn partial_and_temp_names_stay_beside_the_file() {
        assert_eq!(
            partial_path(Path::new("a/run.mcap")),
            PathBuf::from("a/run.mcap.partial")
        );
        let t = temp_path(Path::new("a/top.png"));
        assert_eq!(t.parent(), Some(Path::new("a")));
        assert!(t.extension().is_some_and(|e| e == "png"), "{t:?}");
    }
}
