//! `skybench campaign merge`: the output directories of `campaign run --partition K/N`
//! (one per CI job) combined into one, as if one machine had flown the whole campaign.
//! Partials of another campaign file, another code revision or an incomplete set are
//! refused; the runs' suite outputs are merged by `suite::merge`, which checks every
//! file against its partial's `SHA256SUMS`.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use super::RunRecord;
use super::output::{CampaignResults, RESULTS_FORMAT, RESULTS_NAME};

/// Why partials cannot be merged (each names the file or directory).
#[derive(Debug, thiserror::Error)]
pub enum CampaignMergeError {
    /// A partial's `campaign.json` cannot be read or parsed.
    #[error("{path}: {why}", path = .path.display())]
    Partial {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        why: String,
    },
    /// The partials do not belong together, or do not make a whole.
    #[error("campaign merge: {0}")]
    Mismatch(String),
    /// The runs' suite outputs could not be merged.
    #[error("campaign merge: the runs: {0}")]
    Suite(String),
    /// A merged file could not be written.
    #[error(transparent)]
    Output(#[from] crate::output::OutputError),
}

/// A merged campaign, ready for its reports.
#[derive(Debug)]
pub struct Merged {
    /// The union of the partials' runs, as one machine's `campaign.json` would be.
    pub results: CampaignResults,
    /// The scene files copied into the output.
    pub scenes: Vec<PathBuf>,
    /// Outputs of the runs that could not be written.
    pub errors: Vec<String>,
    /// The merged suite's exit code (failures, errors).
    pub suite_exit: u8,
}

/// Reads a partial's `campaign.json`.
pub fn load_partial(dir: &Path) -> Result<CampaignResults, CampaignMergeError> {
    let path = dir.join(RESULTS_NAME);
    let bad = |why: String| CampaignMergeError::Partial {
        path: path.clone(),
        why,
    };
    let bytes = skybench::input_file::read(&path, skybench::input_file::InputKind::Scene)
        .map_err(|e| bad(e.to_string()))?;
    let res: CampaignResults = serde_json::from_slice(&bytes)
        .map_err(|e| bad(format!("not a campaign results file: {e}")))?;
    if res.format != RESULTS_FORMAT {
        return Err(bad(format!(
            "format {} (this skybench reads format {RESULTS_FORMAT})",
            res.format
        )));
    }
    Ok(res)
}

/// Merges the partials in `dirs` into `out`.
pub fn merge(dirs: &[PathBuf], out: &Path) -> Result<Merged, CampaignMergeError> {
    // OUT must be neither a partial nor inside one (the suite merge's own rule).
    crate::suite::merge::check_output(dirs, out)
        .map_err(|e| CampaignMergeError::Mismatch(skybench::error_chain(&e)))?;
    let mut parts = Vec::with_capacity(dirs.len());
    for d in dirs {
        parts.push((d.clone(), load_partial(d)?));
    }
    let Some((first_dir, first)) = parts.first() else {
        return Err(CampaignMergeError::Mismatch("no partials given".into()));
    };
    let mut seen: BTreeMap<usize, &Path> = BTreeMap::new();
    let count = first.partition.map(|p| p.count);
    for (d, p) in &parts {
        let differs = |what: &str, a: &str, b: &str| {
            CampaignMergeError::Mismatch(format!(
                "{} and {} are not the same campaign run: {what} {a} ≠ {b}",
                first_dir.display(),
                d.display()
            ))
        };
        if p.campaign_sha256 != first.campaign_sha256 {
            return Err(differs(
                "campaign sha256",
                &first.campaign_sha256,
                &p.campaign_sha256,
            ));
        }
        if p.code_revision != first.code_revision {
            return Err(differs(
                "code revision",
                first.code_revision.as_deref().unwrap_or("unknown"),
                p.code_revision.as_deref().unwrap_or("unknown"),
            ));
        }
        if p.axes != first.axes || p.total_runs != first.total_runs {
            return Err(differs("expansion", "(axes, total runs)", "(different)"));
        }
        let Some(part) = p.partition else {
            return Err(CampaignMergeError::Mismatch(format!(
                "{} is a whole campaign, not a partition: nothing to merge",
                d.display()
            )));
        };
        if Some(part.count) != count {
            return Err(differs(
                "partition count",
                &count.unwrap_or(0).to_string(),
                &part.count.to_string(),
            ));
        }
        if let Some(other) = seen.insert(part.index, d) {
            return Err(CampaignMergeError::Mismatch(format!(
                "partition {}/{} given twice: {} and {}",
                part.index,
                part.count,
                other.display(),
                d.display()
            )));
        }
    }
    let n = count.unwrap_or(0);
    let missing: Vec<String> = (1..=n)
        .filter(|k| !seen.contains_key(k))
        .map(|k| format!("{k}/{n}"))
        .collect();
    if !missing.is_empty() {
        return Err(CampaignMergeError::Mismatch(format!(
            "partition(s) {} missing: a merge needs every share",
            missing.join(", ")
        )));
    }
    let mut runs: BTreeMap<usize, RunRecord> = BTreeMap::new();
    for (d, p) in &parts {
        for r in &p.runs {
            if runs.insert(r.index, r.clone()).is_some() {
                return Err(CampaignMergeError::Mismatch(format!(
                    "{}: run {} is in two partials",
                    d.display(),
                    r.name
                )));
            }
        }
    }

    let suite_dirs: Vec<PathBuf> = dirs.iter().map(|d| d.join("runs")).collect();
    let report = crate::suite::merge::merge(&suite_dirs, &out.join("runs"))
        .map_err(|e| CampaignMergeError::Suite(skybench::error_chain(&e)))?;

    // The scenes, checked against the hash each partial recorded when it expanded them.
    let scene_dir = out.join("scenes");
    std::fs::create_dir_all(&scene_dir).map_err(|source| crate::output::OutputError::Io {
        path: scene_dir.clone(),
        what: "cannot create the directory",
        source,
    })?;
    let mut scenes = Vec::with_capacity(runs.len());
    for (d, p) in &parts {
        for r in &p.runs {
            let src = d.join("scenes").join(format!("{}.toml", r.name));
            let bytes = std::fs::read(&src).map_err(|e| CampaignMergeError::Partial {
                path: src.clone(),
                why: e.to_string(),
            })?;
            if crate::evidence::sha256_hex(&bytes) != r.scene_sha256 {
                return Err(CampaignMergeError::Partial {
                    path: src,
                    why: "changed since it was expanded (its SHA-256 differs from campaign.json)"
                        .into(),
                });
            }
            let dst = scene_dir.join(format!("{}.toml", r.name));
            crate::output::write_atomic(&dst, &bytes)?;
            scenes.push((r.index, dst));
        }
    }
    scenes.sort();
    let results = CampaignResults {
        partition: None,
        runs: runs.into_values().collect(),
        ..first.clone()
    };
    Ok(Merged {
        results,
        scenes: scenes.into_iter().map(|(_, p)| p).collect(),
        errors: report.output_errors.clone(),
        suite_exit: report.exit_code(),
    })
}
