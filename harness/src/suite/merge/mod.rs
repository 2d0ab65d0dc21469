//! `skybench suite merge`: the shares of a partitioned suite (`--partition K/N`, one
//! output directory per CI machine) put back into one output directory, as the suite
//! would have written it on one machine. See `docs/suites.md`, "Spreading a suite over CI
//! machines".
//!
//! Every partial is untrusted input (a CI artifact, downloaded): its files are read only
//! as regular files (no symlinks, FIFOs or devices), size-capped, and each is checked
//! against the partial's `SHA256SUMS` before it is used — the copy in the output too, so a
//! file changed between the check and the copy is caught. `partial` reads and checks a
//! share, `order` checks the shares against each other and puts their results in the
//! single-machine order, `place` links or copies their files into the output.

mod order;
mod partial;
mod place;

use std::io;
use std::path::{Component, Path, PathBuf};

pub use partial::{MAX_CHECKSUMS_BYTES, MAX_FILE_BYTES, MAX_SUMMARY_BYTES, load_partial};

use super::{
    CHECKSUMS_NAME, INDEX_NAME, JUNIT_NAME, SUMMARY_NAME, SuiteOutputs, SuiteReport, finish_outputs,
};
use crate::output::{self, OutputError, OutputLock};

/// Why partials could not be merged. Each names the file or directory concerned.
#[derive(Debug, thiserror::Error)]
pub enum MergeError {
    /// No partial directory was given.
    #[error("suite merge: no partial output directories given")]
    NoPartials,
    /// A partial's file is missing, unreadable, not a regular file, too large, not what
    /// the partial's `SHA256SUMS` says, or not a suite summary.
    #[error("suite merge: {path}: {why}", path = .path.display())]
    Damaged {
        /// The file (or directory).
        path: PathBuf,
        /// What is wrong with it (an OS error included).
        why: String,
    },
    /// Two partials are not shares of one suite run: suite names, code revisions,
    /// versions, partition counts, scene counts, seeds or fault overrides differ.
    #[error(
        "suite merge: {a} and {b} are not shares of one suite run: {what} differ ({va} vs {vb})",
        a = .a.display(), b = .b.display()
    )]
    Mismatch {
        /// The first partial's summary.
        a: PathBuf,
        /// The other partial's summary.
        b: PathBuf,
        /// What differs (`code revisions`, …).
        what: &'static str,
        /// The first one's value.
        va: String,
        /// The other one's value.
        vb: String,
    },
    /// The same partition is given twice.
    #[error(
        "suite merge: partition {index}/{count} given twice: {first} and {second}",
        first = .first.display(), second = .second.display()
    )]
    Duplicate {
        /// K.
        index: usize,
        /// N.
        count: usize,
        /// One directory holding it.
        first: PathBuf,
        /// The other.
        second: PathBuf,
    },
    /// Not every partition of the suite is given.
    #[error(
        "suite merge: incomplete: partition(s) {missing} of {count} missing \
         (given: {given}); merge every share"
    )]
    Incomplete {
        /// N.
        count: usize,
        /// The missing K's (the first few, then how many more).
        missing: String,
        /// The directories given, with their K.
        given: String,
    },
    /// The partials do not fit together as shares of one scene list (a scene in two
    /// shares, out of order, or two scenes that would write the same file).
    #[error("suite merge: {0}")]
    Inconsistent(String),
    /// The output directory is one of the partials, or inside one.
    #[error(
        "suite merge: --out {out} {relation} the partial {input}: merging into a partial \
         would overwrite what is being merged; choose another output directory",
        out = .out.display(), input = .input.display()
    )]
    OutIsInput {
        /// The output directory.
        out: PathBuf,
        /// The partial.
        input: PathBuf,
        /// `is` or `is inside`.
        relation: &'static str,
    },
    /// A partial lies inside the output directory where the merge writes a file of the
    /// same name.
    #[error(
        "suite merge: the partial {input} is in --out {out}, where the merge writes {name}: \
         move it, or choose another output directory",
        input = .input.display(), out = .out.display()
    )]
    InputInTheWay {
        /// The partial.
        input: PathBuf,
        /// The output directory.
        out: PathBuf,
        /// The name the merge writes there.
        name: String,
    },
    /// [`merge_locked`] was handed the lock of another directory.
    #[error(
        "suite merge: the lock {lock} is not the lock of --out {out}",
        lock = .lock.display(), out = .out.display()
    )]
    Lock {
        /// The output directory.
        out: PathBuf,
        /// The lock held.
        lock: PathBuf,
    },
    /// The output could not be locked or written (names the file).
    #[error(transparent)]
    Output(#[from] OutputError),
}

impl MergeError {
    /// True for errors of the output rather than of the input (exit code 3, not 2).
    pub fn is_output(&self) -> bool {
        matches!(self, MergeError::Output(_))
    }
}

fn damaged(path: &Path, why: impl Into<String>) -> MergeError {
    MergeError::Damaged {
        path: path.to_path_buf(),
        why: why.into(),
    }
}

/// Merges the partial output directories of one partitioned suite (`suite --partition K/N
/// --out DIR`, every K of N once) into `out`, as a suite run on one machine writes it:
/// each result's evidence and pictures are hard-linked (copied where a link cannot be
/// made) into `out`, the results put back in the single-machine order, and `out` gets
/// `index.html`, `junit.xml`, `suite.json` and `SHA256SUMS` through [`finish_outputs`].
/// Takes `out`'s lock ([`output::lock_dir`]) for the duration; a caller that holds it
/// already calls [`merge_locked`].
///
/// Refused (nothing written in `out` but its lock) when a partial is missing, unreadable
/// or damaged (its `SHA256SUMS` missing, or a file not matching it), when the partials are
/// not shares of one suite run (suite name, code revision, bench version, partition count,
/// discovered scenes, seeds or fault overrides differ), when a partition is given twice or
/// one is missing, and when `out` is one of the partials. The merged report's outputs
/// that could not be written are in its `output_errors` (exit code 3).
pub fn merge(partials: &[PathBuf], out: &Path) -> Result<SuiteReport, MergeError> {
    check_output(partials, out)?;
    let lock = output::lock_dir(out)?;
    merge_locked(partials, out, &lock, None, None).map(|(report, _)| report)
}

/// Refuses an output directory that is one of the partials or inside one, before anything
/// creates it (taking its lock does): a directory that does not exist yet is judged by
/// the nearest one above it that does.
pub fn check_output(partials: &[PathBuf], out: &Path) -> Result<(), MergeError> {
    let Some(out_real) = resolved(out) else {
        // `..` below a missing directory: judged once the lock has made it.
        return Ok(());
    };
    for p in partials {
        let real = p
            .canonicalize()
            .map_err(|e| damaged(p, format!("cannot open: {e}")))?;
        if real == out_real || out_real.starts_with(&real) {
            return Err(MergeError::OutIsInput {
                out: out.to_path_buf(),
                input: p.clone(),
                relation: if real == out_real { "is" } else { "is inside" },
            });
        }
    }
    Ok(())
}

/// `path` with its longest existing ancestor resolved (symlinks, `..`) and the rest
/// appended; `None` when the rest holds `.` or `..`.
fn resolved(path: &Path) -> Option<PathBuf> {
    let abs = std::path::absolute(path).ok()?;
    let mut rest: Vec<&std::ffi::OsStr> = Vec::new();
    let mut at = abs.as_path();
    loop {
        if let Ok(real) = at.canonicalize() {
            let mut real = real;
            for c in rest.iter().rev() {
                real.push(c);
            }
            return Some(real);
        }
        match at.components().next_back() {
            Some(Component::Normal(n)) => rest.push(n),
            _ => return None,
        }
        at = at.parent()?;
    }
}

/// [`merge`] for a caller holding `out`'s lock already, with the JUnit XML and the JSON
/// summary also written to `junit` and `json` (as `suite --junit/--json`); returns the
/// merged report and where the suite-level files went.
pub fn merge_locked(
    partials: &[PathBuf],
    out: &Path,
    lock: &OutputLock,
    junit: Option<&Path>,
    json: Option<&Path>,
) -> Result<(SuiteReport, SuiteOutputs), MergeError> {
    if partials.is_empty() {
        return Err(MergeError::NoPartials);
    }
    let out_real = out.canonicalize().map_err(|e| OutputError::Io {
        path: out.to_path_buf(),
        what: "cannot open the output directory",
        source: e,
    })?;
    let lock_dir = lock.path().parent().and_then(|d| d.canonicalize().ok());
    if lock_dir.as_deref() != Some(out_real.as_path()) {
        return Err(MergeError::Lock {
            out: out.to_path_buf(),
            lock: lock.path().to_path_buf(),
        });
    }
    // Before reading anything: a merge into one of its inputs would replace the files it
    // is about to check.
    check_output(partials, out)?;
    let mut inside_out: Vec<(PathBuf, PathBuf)> = Vec::new();
    for p in partials {
        let real = p
            .canonicalize()
            .map_err(|e| damaged(p, format!("cannot open: {e}")))?;
        if let Ok(rel) = real.strip_prefix(&out_real) {
            inside_out.push((p.clone(), rel.to_path_buf()));
        }
    }
    let loaded = partials
        .iter()
        .map(|p| partial::load(p))
        .collect::<Result<Vec<_>, _>>()?;
    let shares = order::check_shares(&loaded)?;
    let (mut results, names) = order::interleave(&loaded, &shares)?;
    for (input, rel) in &inside_out {
        let Some(Component::Normal(first)) = rel.components().next() else {
            continue;
        };
        let first = first.to_string_lossy();
        let ours = [CHECKSUMS_NAME, INDEX_NAME, JUNIT_NAME, SUMMARY_NAME]
            .iter()
            .any(|n| *n == first)
            || names
                .iter()
                .any(|n| *n == first || format!("{n}.mcap") == first);
        if ours {
            return Err(MergeError::InputInTheWay {
                input: input.clone(),
                out: out.to_path_buf(),
                name: first.into_owned(),
            });
        }
    }
    // As a suite does at its start: an earlier index, summary or checksums must not vouch
    // for this merge's files while it runs, nor after it fails.
    for name in [CHECKSUMS_NAME, INDEX_NAME, SUMMARY_NAME, JUNIT_NAME] {
        let old = out.join(name);
        match std::fs::remove_file(&old) {
            Err(e) if e.kind() != io::ErrorKind::NotFound => {
                return Err(OutputError::Io {
                    path: old,
                    what: "cannot remove the earlier file",
                    source: e,
                }
                .into());
            }
            _ => {}
        }
    }
    for ((r, share), name) in results.iter_mut().zip(&names) {
        let partial = &loaded[*share];
        place::place_result(partial, r, out, name)?;
    }
    let first = &loaded[0].report;
    let mut report = SuiteReport {
        name: first.name.clone(),
        partition: None,
        discovered: first.discovered,
        git_revision: first.git_revision.clone(),
        bench_version: first.bench_version.clone(),
        seeds: first.seeds.clone(),
        fault_overrides: first.fault_overrides.clone(),
        results: results.into_iter().map(|(r, _)| r).collect(),
        // The shares ran side by side: the suite took as long as the slowest.
        wall_time_s: loaded
            .iter()
            .map(|p| p.report.wall_time_s)
            .fold(0.0, f64::max),
        interrupted: loaded.iter().any(|p| p.report.interrupted),
        output_errors: Vec::new(),
    };
    let written = finish_outputs(&mut report, Some(out), junit, json);
    Ok((report, written))
}
