//! A share's files put into the merged output: hard-linked (copied where a link cannot be
//! made) through a temporary name, checked against the share's `SHA256SUMS` there, then
//! renamed into place.

use std::fs::OpenOptions;
use std::io::{self, Read};
use std::path::Path;

use super::partial::{
    MAX_FILE_BYTES, Partial, check_path, not_matching, open_regular, sha256_file,
};
use super::{MergeError, damaged};
use crate::output::{self, OutputError};
use crate::suite::{CHECKSUMS_NAME, SceneResult};

/// Puts a result's evidence and pictures into `out` under `name` (the single-machine run's
/// names), pointing the result at them and recording each file for `SHA256SUMS`.
pub(super) fn place_result(
    partial: &Partial,
    r: &mut SceneResult,
    out: &Path,
    name: &str,
) -> Result<(), MergeError> {
    r.outputs.clear();
    if let Some(ev) = r.evidence.take() {
        let rel = ev.strip_prefix(&partial.dir).unwrap_or(&ev).to_path_buf();
        let sha = partial
            .sums
            .get(&rel)
            .ok_or_else(|| damaged(&ev, format!("not listed in {CHECKSUMS_NAME}")))?;
        let dst = out.join(format!("{name}.mcap"));
        place_file(&partial.dir, &rel, sha, &dst)?;
        r.outputs.push((dst.clone(), sha.clone()));
        r.evidence = Some(dst);
    }
    if let Some(pics) = r.report_dir.take() {
        let rel_dir = pics
            .strip_prefix(&partial.dir)
            .unwrap_or(&pics)
            .to_path_buf();
        let dst_dir = out.join(name);
        for (rel, sha) in partial.sums.range(rel_dir.clone()..) {
            let Ok(inner) = rel.strip_prefix(&rel_dir) else {
                break;
            };
            if inner.as_os_str().is_empty() {
                continue;
            }
            let dst = dst_dir.join(inner);
            if let Some(parent) = dst.parent() {
                std::fs::create_dir_all(parent).map_err(|e| OutputError::Io {
                    path: parent.to_path_buf(),
                    what: "cannot create the directory",
                    source: e,
                })?;
            }
            place_file(&partial.dir, rel, sha, &dst)?;
            r.outputs.push((dst, sha.clone()));
        }
        r.report_dir = Some(dst_dir);
    }
    Ok(())
}

/// Hard-links (or, where that fails — another file system, a file system without links —
/// copies) the partial's file `dir/rel` to `dst`, through a temporary name, and checks what
/// landed there against `sha` before it takes the final name.
fn place_file(dir: &Path, rel: &Path, sha: &str, dst: &Path) -> Result<(), MergeError> {
    check_path(dir, rel)?;
    let src = dir.join(rel);
    let tmp = output::temp_path(dst);
    let placed = std::fs::hard_link(&src, &tmp).or_else(|_| copy(&src, &tmp));
    if let Err(e) = placed {
        let _ = std::fs::remove_file(&tmp);
        return Err(match e {
            Placing::Read(e) => damaged(&src, format!("cannot read: {e}")),
            Placing::Write(e) => OutputError::Io {
                path: dst.to_path_buf(),
                what: "cannot write",
                source: e,
            }
            .into(),
        });
    }
    let now = match sha256_file(&tmp) {
        Ok(now) => now,
        Err(e) => {
            let _ = std::fs::remove_file(&tmp);
            return Err(damaged(&src, format!("cannot read: {e}")));
        }
    };
    if now != sha {
        let _ = std::fs::remove_file(&tmp);
        return Err(not_matching(&src, sha, &now));
    }
    let committed = output::commit(&tmp, dst);
    // rename(2) of a link onto another link of the same file (a merge repeated into the
    // same directory) succeeds and does nothing, leaving the temporary name behind.
    let _ = std::fs::remove_file(&tmp);
    committed.map_err(MergeError::from)
}

/// Which side of a copy failed.
enum Placing {
    Read(io::Error),
    Write(io::Error),
}

impl From<io::Error> for Placing {
    fn from(e: io::Error) -> Self {
        Placing::Write(e)
    }
}

/// Copies a regular file to the new file `tmp` and syncs it.
fn copy(src: &Path, tmp: &Path) -> Result<(), Placing> {
    let mut from = open_regular(src).map_err(Placing::Read)?;
    let mut to = OpenOptions::new().write(true).create_new(true).open(tmp)?;
    let mut buf = vec![0u8; 1 << 16];
    let mut total = 0u64;
    loop {
        let n = from.read(&mut buf).map_err(Placing::Read)?;
        if n == 0 {
            break;
        }
        total += n as u64;
        if total > MAX_FILE_BYTES {
            return Err(Placing::Read(io::Error::other("grew while being copied")));
        }
        io::Write::write_all(&mut to, buf.get(..n).unwrap_or_default())?;
    }
    to.sync_all()?;
    Ok(())
}
