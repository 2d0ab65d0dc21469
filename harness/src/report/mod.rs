//! Working from an evidence file alone: rebuild the scene from its attachments, re-score the
//! run from the recorded poses (`skybench score`), and draw the report pictures
//! (`skybench report`: top view, clearance, safety-zone time, reported vs true range).
//! See `docs/reports.md`.

mod draw;

use std::path::{Component, Path, PathBuf};

use nalgebra::{Quaternion, UnitQuaternion};
use skybench::scene::{Scene, Vec3};

pub use draw::{MAX_MISS_BEAMS, ReportFiles, draw_report, top_view};

use crate::evidence::{EvidenceError, EvidenceFile, read_evidence};
use crate::runner::record::{SCENE_ATTACHMENT_KEY, VerdictRecord};
use crate::score::{PoseSample, ScoreError, ScoredRun, Scorer, Verdict};

/// Errors working from an evidence file; each names the file.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    /// The file cannot be read as evidence.
    #[error(transparent)]
    Evidence(#[from] EvidenceError),
    /// The file lacks something re-scoring needs.
    #[error("{path}: {what}", path = .path.display())]
    Missing {
        /// The evidence file.
        path: PathBuf,
        /// What is missing.
        what: String,
    },
    /// The attached scene does not load.
    #[error("{path}: the attached scene does not load: {message}", path = .path.display())]
    Scene {
        /// The evidence file.
        path: PathBuf,
        /// The loader's message.
        message: String,
    },
    /// Scratch files for the attachments could not be written.
    #[error("{path}: unpacking attachments into {dir}", path = .path.display(), dir = .dir.display())]
    Unpack {
        /// The evidence file.
        path: PathBuf,
        /// The scratch directory.
        dir: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// Scoring failed.
    #[error("{path}", path = .path.display())]
    Score {
        /// The evidence file.
        path: PathBuf,
        /// The scorer's error.
        source: ScoreError,
    },
    /// A picture could not be drawn.
    #[error(transparent)]
    Plot(#[from] crate::plot::PlotError),
    /// The output directory could not be created.
    #[error("{path}", path = .path.display())]
    OutDir {
        /// The directory.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
}

/// An evidence file with the scene rebuilt from its attachments.
#[derive(Debug)]
pub struct LoadedRun {
    /// What the file holds.
    pub file: EvidenceFile,
    /// The scene, loaded from the attached scene file (meshes from the attachments).
    pub scene: Scene,
    /// The recorded `/score/verdict` record, if present and readable.
    pub recorded: Option<VerdictRecord>,
    /// SHA-256 of the attached scene file.
    pub scene_sha256: String,
    /// The unpacked attachments (meshes are read from there when a world is built); removed on drop.
    _scratch: Scratch,
}

/// A scratch directory removed on drop.
#[derive(Debug)]
struct Scratch(PathBuf);

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// Number of leading `..` of a relative attachment name (how deep the scene must sit).
fn ups(name: &str) -> usize {
    Path::new(name)
        .components()
        .take_while(|c| matches!(c, Component::ParentDir))
        .count()
}

/// `name` joined under `dir`, refusing names that would leave `root` (absolute names,
/// `..` after a normal component pointing outside).
fn safe_join(root: &Path, dir: &Path, name: &str) -> Option<PathBuf> {
    let p = Path::new(name);
    if p.is_absolute() {
        return None;
    }
    let mut out = dir.to_path_buf();
    for c in p.components() {
        match c {
            Component::ParentDir => {
                if !out.pop() || !out.starts_with(root) {
                    return None;
                }
            }
            Component::Normal(s) => out.push(s),
            Component::CurDir => {}
            _ => return None,
        }
    }
    out.starts_with(root).then_some(out)
}

/// Reads an evidence file and rebuilds its scene: the attached scene file is written into a
/// scratch directory with every other attachment at its scene-relative name, then loaded as
/// a file, so mesh, terrain and profile paths resolve exactly as they did for the run.
pub fn load_run(path: &Path) -> Result<LoadedRun, ReportError> {
    let file = read_evidence(path)?;
    let missing = |what: &str| ReportError::Missing {
        path: path.to_path_buf(),
        what: what.to_string(),
    };
    let scene_name = file
        .run
        .as_ref()
        .and_then(|r| r.extra.get(SCENE_ATTACHMENT_KEY).cloned())
        .or_else(|| {
            file.attachments
                .iter()
                .find(|(_, a)| a.media_type == "application/toml")
                .map(|(n, _)| n.clone())
        })
        .ok_or_else(|| missing("no scene attachment"))?;
    let scene_att = file.attachments.get(&scene_name).ok_or_else(|| {
        missing(&format!(
            "scene attachment {scene_name:?} is not in the file"
        ))
    })?;
    let scene_sha256 = scene_att.sha256.clone();

    let stamp = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos());
    let root =
        std::env::temp_dir().join(format!("skybench-evidence-{}-{stamp}", std::process::id()));
    let scratch = Scratch(root.clone());
    let depth = file.attachments.keys().map(|n| ups(n)).max().unwrap_or(0);
    let mut scene_dir = root.clone();
    for _ in 0..depth {
        scene_dir.push("d");
    }
    let unpack = |source| ReportError::Unpack {
        path: path.to_path_buf(),
        dir: root.clone(),
        source,
    };
    std::fs::create_dir_all(&scene_dir).map_err(unpack)?;
    let scene_file = scene_dir.join(
        Path::new(&scene_name)
            .file_name()
            .unwrap_or_else(|| std::ffi::OsStr::new("scene.toml")),
    );
    std::fs::write(&scene_file, &scene_att.data).map_err(unpack)?;
    for (name, att) in &file.attachments {
        if *name == scene_name {
            continue;
        }
        // Absolute names stay where they were: the loader reads the original file.
        if let Some(target) = safe_join(&root, &scene_dir, name) {
            if let Some(parent) = target.parent() {
                std::fs::create_dir_all(parent).map_err(unpack)?;
            }
            std::fs::write(&target, &att.data).map_err(unpack)?;
        }
    }
    let scene = skybench::scene::load_file(&scene_file).map_err(|e| ReportError::Scene {
        path: path.to_path_buf(),
        message: skybench::error_chain(&e),
    })?;
    let recorded = file
        .verdict
        .as_ref()
        .and_then(|v| serde_json::from_value::<VerdictRecord>(v.clone()).ok());
    Ok(LoadedRun {
        file,
        scene,
        recorded,
        scene_sha256,
        _scratch: scratch,
    })
}

/// The recorded poses as scorer samples. Ground speed comes from the recorded per-tick
/// clearance records (the runner's exact value) or, where absent, from central differences
/// of the positions; the velocity points along the body x axis, as the runner's samples do.
pub fn pose_samples(file: &EvidenceFile) -> Vec<PoseSample> {
    let speeds: std::collections::BTreeMap<u64, f64> = file
        .clearance
        .iter()
        .filter_map(|c| {
            c.value
                .get("ground_speed_mps")
                .and_then(|v| v.as_f64())
                .map(|v| (c.t_us, v))
        })
        .collect();
    let p = &file.poses;
    (0..p.len())
        .filter_map(|k| {
            let s = p.get(k)?;
            let [x, y, z, w] = s.quaternion;
            let attitude = UnitQuaternion::from_quaternion(Quaternion::new(w, x, y, z));
            let speed = speeds.get(&s.t_us).copied().unwrap_or_else(|| {
                let a = p.get(k.saturating_sub(1)).unwrap_or(s);
                let b = p.get(k + 1).unwrap_or(s);
                let dt = (b.t_us.saturating_sub(a.t_us)) as f64 * 1e-6;
                let d = Vec3::from(b.position_ned) - Vec3::from(a.position_ned);
                if dt > 0.0 { d.norm() / dt } else { 0.0 }
            });
            Some(PoseSample {
                t_us: s.t_us,
                position: Vec3::from(s.position_ned),
                attitude,
                ground_velocity: attitude * Vec3::x() * speed,
            })
        })
        .collect()
}

/// A re-scoring and how it compares with what the file recorded.
#[derive(Debug, Clone)]
pub struct Rescore {
    /// The new score.
    pub scored: ScoredRun,
    /// The new verdict.
    pub verdict: Verdict,
    /// The recorded verdict, if any.
    pub recorded: Option<Verdict>,
    /// Differences between the recorded and the new verdict (empty = they match).
    pub differences: Vec<String>,
    /// The attached scene hashes to the recorded `scene_sha256`.
    pub scene_hash_matches: bool,
    /// The recorded scene hash.
    pub recorded_scene_sha256: Option<String>,
    /// The attached scene's hash.
    pub scene_sha256: String,
}

impl Rescore {
    /// Verdict and scene hash both match the recording.
    pub fn matches(&self) -> bool {
        self.recorded.is_some() && self.differences.is_empty() && self.scene_hash_matches
    }
}

fn close(a: Option<f64>, b: Option<f64>) -> bool {
    match (a, b) {
        (Some(x), Some(y)) => (x - y).abs() <= 1e-6 * x.abs().max(y.abs()).max(1.0) || x == y,
        (None, None) => true,
        _ => false,
    }
}

/// Compares two verdicts criterion by criterion (outcome, pass flags, values, thresholds,
/// the cause of a failure when both carry one).
pub fn compare_verdicts(recorded: &Verdict, new: &Verdict) -> Vec<String> {
    let mut out = Vec::new();
    if recorded.outcome != new.outcome {
        out.push(format!(
            "outcome: recorded {:?}, recomputed {:?}",
            recorded.outcome, new.outcome
        ));
    }
    for c in &recorded.criteria {
        match new.criterion(&c.name) {
            None => out.push(format!("{}: recorded, not recomputed", c.name)),
            Some(n) => {
                if n.passed != c.passed {
                    out.push(format!(
                        "{}: recorded passed = {}, recomputed {}",
                        c.name, c.passed, n.passed
                    ));
                }
                // Files written before the attribution carry none: only a label that
                // changed is a difference.
                if let (Some(a), Some(b)) = (&c.attribution, &n.attribution)
                    && a.cause != b.cause
                {
                    out.push(format!(
                        "{}: recorded cause {}, recomputed {}",
                        c.name, a.cause, b.cause
                    ));
                }
                if !close(c.value, n.value) || !close(c.threshold, n.threshold) {
                    out.push(format!(
                        "{}: recorded value {:?} (threshold {:?}), recomputed {:?} ({:?})",
                        c.name, c.value, c.threshold, n.value, n.threshold
                    ));
                }
            }
        }
    }
    for n in &new.criteria {
        if recorded.criterion(&n.name).is_none() {
            out.push(format!("{}: recomputed, not recorded", n.name));
        }
    }
    out
}

/// Re-scores a loaded run from its poses and the recorded runner facts, and compares.
pub fn rescore(run: &LoadedRun) -> Result<Rescore, ReportError> {
    let facts = run
        .recorded
        .as_ref()
        .map(|r| r.facts.clone())
        .unwrap_or_default();
    let samples = pose_samples(&run.file);
    let score_err = |source| ReportError::Score {
        path: run.file.path.clone(),
        source,
    };
    let scorer = Scorer::new(&run.scene).map_err(score_err)?;
    let scored = scorer.score(&samples, &facts).map_err(score_err)?;
    let verdict = crate::score::judge(&run.scene, &scorer, &samples, &scored);
    let recorded = run.recorded.as_ref().and_then(|r| r.verdict.clone());
    let differences = match &recorded {
        Some(r) => compare_verdicts(r, &verdict),
        None => vec!["the file records no verdict".to_string()],
    };
    let recorded_scene_sha256 = run.file.run.as_ref().map(|r| r.scene_sha256.clone());
    Ok(Rescore {
        scene_hash_matches: recorded_scene_sha256.as_deref() == Some(run.scene_sha256.as_str()),
        recorded_scene_sha256,
        scene_sha256: run.scene_sha256.clone(),
        scored,
        verdict,
        recorded,
        differences,
    })
}
