//! A share's output directory read and checked: `SHA256SUMS` parsed, every file it lists
//! hashed (regular files only, never through a symlink, size-capped), `suite.json` read
//! from the bytes that were hashed, the results pointed at where the files are now.

use std::collections::BTreeMap;
use std::fs::{File, OpenOptions};
use std::io::{self, Read};
use std::os::unix::fs::OpenOptionsExt;
use std::path::{Component, Path, PathBuf};

use sha2::{Digest, Sha256};

use super::{MergeError, damaged};
use crate::suite::{
    CHECKSUMS_NAME, Partition, SUMMARY_NAME, SceneResult, SuiteReport, parse_checksums,
};

const MIB: u64 = 1024 * 1024;

/// Largest `SHA256SUMS` of a partial, bytes (a line is about 100 bytes).
pub const MAX_CHECKSUMS_BYTES: u64 = 64 * MIB;

/// Largest `suite.json` of a partial, bytes (a result is a few KiB).
pub const MAX_SUMMARY_BYTES: u64 = 512 * MIB;

/// Largest file of a partial that is hashed and copied, bytes: far above any evidence file
/// or picture a suite writes, and it keeps a sparse file claiming terabytes from being read
/// for hours.
pub const MAX_FILE_BYTES: u64 = 16 * 1024 * MIB;

/// A partial as loaded: its directory, its summary and its checksums (path relative to
/// the directory → SHA-256).
pub(super) struct Partial {
    /// The directory.
    pub(super) dir: PathBuf,
    /// Its `suite.json`.
    pub(super) summary: PathBuf,
    /// The summary read.
    pub(super) report: SuiteReport,
    /// `SHA256SUMS`: path relative to `dir` → SHA-256.
    pub(super) sums: BTreeMap<PathBuf, String>,
}

impl Partial {
    /// The share it holds (an unpartitioned suite is the one share of one).
    pub(super) fn share(&self) -> Partition {
        self.report
            .partition
            .unwrap_or(Partition { index: 1, count: 1 })
    }
}

/// Reads the output directory of a finished suite (`suite --out DIR`, partitioned or
/// not): checks every file its `SHA256SUMS` lists against it (regular files only, each
/// named when it does not match), then reads `DIR/suite.json` (which must be listed) into
/// the report. Evidence and picture paths in the results are rewritten to where the files
/// are now, `DIR/<name>.mcap` and `DIR/<name>/` (the summary names them where the suite
/// wrote them, often another machine's path); each must be listed in `SHA256SUMS`.
pub fn load_partial(dir: &Path) -> Result<SuiteReport, MergeError> {
    load(dir).map(|p| p.report)
}

pub(super) fn load(dir: &Path) -> Result<Partial, MergeError> {
    match std::fs::metadata(dir) {
        Ok(m) if m.is_dir() => {}
        Ok(_) => return Err(damaged(dir, "not a directory")),
        Err(e) => return Err(damaged(dir, format!("cannot open: {e}"))),
    }
    let sums_path = dir.join(CHECKSUMS_NAME);
    let sums_text = match read_capped(&sums_path, MAX_CHECKSUMS_BYTES) {
        Ok(b) => String::from_utf8(b).map_err(|_| damaged(&sums_path, "not UTF-8 text"))?,
        Err(e) if e.kind() == io::ErrorKind::NotFound => {
            return Err(damaged(
                &sums_path,
                "missing: not the output directory of a finished suite (a suite whose \
                 outputs failed or that was killed writes none)",
            ));
        }
        Err(e) => return Err(damaged(&sums_path, e.to_string())),
    };
    let sums = parse_checksums(&sums_text).map_err(|why| damaged(&sums_path, why))?;
    let summary = dir.join(SUMMARY_NAME);
    let Some(summary_sha) = sums.get(Path::new(SUMMARY_NAME)) else {
        return Err(damaged(
            &summary,
            format!(
                "not listed in {}: written by a skybench from before `suite merge`, \
                 or not a suite's output",
                sums_path.display()
            ),
        ));
    };
    for (rel, sha) in &sums {
        if rel != Path::new(SUMMARY_NAME) {
            verify(dir, rel, sha)?;
        }
    }
    // The summary is hashed and parsed from the same bytes: no window between the two.
    check_path(dir, Path::new(SUMMARY_NAME))?;
    let bytes = read_capped(&summary, MAX_SUMMARY_BYTES)
        .map_err(|e| damaged(&summary, format!("cannot read: {e}")))?;
    let now = crate::evidence::sha256_hex(&bytes);
    if &now != summary_sha {
        return Err(not_matching(&summary, summary_sha, &now));
    }
    let mut report: SuiteReport = serde_json::from_slice(&bytes)
        .map_err(|e| damaged(&summary, format!("not a suite summary: {e}")))?;
    if let Some(p) = report.partition
        && (p.index == 0 || p.index > p.count)
    {
        return Err(damaged(
            &summary,
            format!(
                "partition {}/{} is not a share (1 ≤ K ≤ N)",
                p.index, p.count
            ),
        ));
    }
    for r in &mut report.results {
        relocate(dir, &summary, &sums, r)?;
    }
    Ok(Partial {
        dir: dir.to_path_buf(),
        summary,
        report,
        sums,
    })
}

/// Points a result's evidence and pictures at `dir`, where the partial holds them now,
/// refusing a name that is not a plain file name or a file not listed in `SHA256SUMS`.
fn relocate(
    dir: &Path,
    summary: &Path,
    sums: &BTreeMap<PathBuf, String>,
    r: &mut SceneResult,
) -> Result<(), MergeError> {
    if let Some(ev) = &r.evidence {
        let name = plain_name(ev).ok_or_else(|| {
            damaged(
                summary,
                format!("{}: evidence {:?} is not a file name", r.name, ev),
            )
        })?;
        if !sums.contains_key(Path::new(&name)) {
            return Err(damaged(
                summary,
                format!(
                    "{}: its evidence {name} is not listed in {CHECKSUMS_NAME}",
                    r.name
                ),
            ));
        }
        r.evidence = Some(dir.join(name));
    }
    if let Some(pics) = &r.report_dir {
        let name = plain_name(pics).ok_or_else(|| {
            damaged(
                summary,
                format!(
                    "{}: picture directory {:?} is not a file name",
                    r.name, pics
                ),
            )
        })?;
        r.report_dir = Some(dir.join(name));
    }
    Ok(())
}

/// The last component of `path` when it is an ordinary name (not `..`, `/`, empty).
pub(super) fn plain_name(path: &Path) -> Option<String> {
    match path.components().next_back() {
        Some(Component::Normal(n)) => n.to_str().map(str::to_string),
        _ => None,
    }
}

/// Refuses a path below `dir` that goes through a symlink or is not a regular file: a suite
/// writes neither, and following one would read (and copy) what lies outside the partial.
pub(super) fn check_path(dir: &Path, rel: &Path) -> Result<(), MergeError> {
    let mut at = dir.to_path_buf();
    let n = rel.components().count();
    for (i, c) in rel.components().enumerate() {
        at.push(c);
        let m = std::fs::symlink_metadata(&at).map_err(|e| {
            damaged(
                &at,
                format!("listed in {CHECKSUMS_NAME} but cannot be opened: {e}"),
            )
        })?;
        let last = i + 1 == n;
        if m.file_type().is_symlink() {
            return Err(damaged(&at, "a symbolic link (a suite writes none)"));
        }
        if last && !m.is_file() {
            return Err(damaged(&at, "not a regular file"));
        }
        if !last && !m.is_dir() {
            return Err(damaged(&at, "not a directory"));
        }
    }
    Ok(())
}

/// Opens a regular file for reading without following a symlink and without blocking (a
/// FIFO put in its place), refusing anything else or anything over [`MAX_FILE_BYTES`].
pub(super) fn open_regular(path: &Path) -> io::Result<File> {
    let flags = nix::fcntl::OFlag::O_NOFOLLOW | nix::fcntl::OFlag::O_NONBLOCK;
    let f = OpenOptions::new()
        .read(true)
        .custom_flags(flags.bits())
        .open(path)?;
    let m = f.metadata()?;
    if !m.is_file() {
        return Err(io::Error::other("not a regular file"));
    }
    if m.len() > MAX_FILE_BYTES {
        return Err(io::Error::other(format!(
            "{} bytes, over the {} bytes a partial's file may have",
            m.len(),
            MAX_FILE_BYTES
        )));
    }
    Ok(f)
}

/// The whole of a regular file, at most `max` bytes.
fn read_capped(path: &Path, max: u64) -> io::Result<Vec<u8>> {
    let f = open_regular(path)?;
    let mut bytes = Vec::new();
    f.take(max + 1).read_to_end(&mut bytes)?;
    if bytes.len() as u64 > max {
        return Err(io::Error::other(format!("larger than {max} bytes")));
    }
    Ok(bytes)
}

/// SHA-256 of a file read through to its end (at most [`MAX_FILE_BYTES`]), lowercase hex.
pub(super) fn sha256_file(path: &Path) -> io::Result<String> {
    let f = open_regular(path)?;
    let mut hasher = Sha256::new();
    let mut buf = vec![0u8; 1 << 16];
    let mut r = f.take(MAX_FILE_BYTES + 1);
    let mut total = 0u64;
    loop {
        let n = r.read(&mut buf)?;
        if n == 0 {
            break;
        }
        total += n as u64;
        hasher.update(buf.get(..n).unwrap_or_default());
    }
    if total > MAX_FILE_BYTES {
        return Err(io::Error::other("grew while being read"));
    }
    Ok(hasher
        .finalize()
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect())
}

pub(super) fn not_matching(path: &Path, listed: &str, now: &str) -> MergeError {
    damaged(
        path,
        format!(
            "does not match {CHECKSUMS_NAME} (listed SHA-256 {listed}, the file's {now}): \
             changed or damaged since its suite wrote it"
        ),
    )
}

/// Checks the file `rel` of the partial `dir` against its listed SHA-256.
fn verify(dir: &Path, rel: &Path, sha: &str) -> Result<(), MergeError> {
    check_path(dir, rel)?;
    let path = dir.join(rel);
    let now = sha256_file(&path).map_err(|e| damaged(&path, format!("cannot read: {e}")))?;
    if now != sha {
        return Err(not_matching(&path, sha, &now));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn checksums_parse_and_refuse_paths_outside() {
        let h = "a".repeat(64);
        let ok = parse_checksums(&format!("{h}  x.mcap\n{h} *x/top.svg\n")).expect("parses");
        assert_eq!(ok.len(), 2);
        for bad in [
            format!("{h}  ../x"),
            format!("{h}  /etc/passwd"),
            format!("{h} x"),
            format!("{}  x", "g".repeat(64)),
            "short".to_string(),
            format!("{h}  x\n{}  x", "b".repeat(64)),
            "é".repeat(40),
        ] {
            assert!(parse_checksums(&bad).is_err(), "{bad:?}");
        }
    }
}
