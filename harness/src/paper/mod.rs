//! `skybench paper`: reproduces the paper's results from our code — FIG. 5/6
//! (the turn with beams), FIG. 8 (the three occupancy maps), TAB. 2–4 and
//! FIG. 11/12 (the A* example), FIG. 14/15 (Bézier sections and safety
//! zones) — as SVG/PNG pictures plus `summary.txt`/`summary.json` that put our
//! numbers beside the paper's.
//!
//! Everything is deterministic: the open-loop run uses the seed of the FIG. 5
//! scene, and the rest is pure computation.

mod astar;
mod bezier;
mod maps;
mod summary;
mod turn;

use std::path::{Path, PathBuf};

use serde::Serialize;

pub use astar::{AStarResult, PAPER_GRID, TableRow};
pub use bezier::{BezierCase, CandidateNumbers};
pub use maps::{MapsResult, MetricStats};
pub use turn::TurnResult;

/// Errors of `skybench paper`.
#[derive(Debug, thiserror::Error)]
pub enum PaperError {
    /// The output directory cannot be created or written.
    #[error("paper: {}: cannot write the output directory", path.display())]
    OutDir {
        /// The directory (or the file in it that failed).
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// A file in the output directory cannot be written.
    #[error("paper: {}: cannot write", path.display())]
    Write {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// A paper scene cannot be loaded.
    #[error("paper")]
    Scene(#[from] skybench::scene::SceneError),
    /// The open-loop simulation failed.
    #[error("paper: simulating {scene}")]
    Sim {
        /// Scene name.
        scene: String,
        /// The simulation error.
        source: skybench::sim::SimError,
    },
    /// A picture could not be drawn.
    #[error("paper")]
    Plot(#[from] crate::plot::PlotError),
    /// A scene lacks what a figure needs (manoeuvre, obstacle, waypoint).
    #[error("paper: {scene}: {what}")]
    SceneContent {
        /// Scene name.
        scene: String,
        /// What is missing.
        what: String,
    },
    /// A computation of the `saa` library failed (grid, transform, A*, pattern).
    #[error("paper: {figure}: {message}")]
    Saa {
        /// The figure or table being computed.
        figure: &'static str,
        /// The library's message.
        message: String,
    },
    /// The summary could not be serialised.
    #[error("paper: summary.json")]
    Json(#[from] serde_json::Error),
}

/// Where to read the scenes and write the results.
#[derive(Debug, Clone)]
pub struct PaperOptions {
    /// Output directory (created if missing).
    pub out_dir: PathBuf,
    /// Directory holding `fig05-turn.toml`, `fig14-short.toml`, `fig15-long.toml`.
    pub scenes_dir: PathBuf,
}

/// Every number `skybench paper` reports, as written to `summary.json`.
#[derive(Debug, Clone, Serialize)]
pub struct PaperReport {
    /// FIG. 5/6: the open-loop turn.
    pub turn: TurnResult,
    /// FIG. 8: the occupancy maps.
    pub maps: MapsResult,
    /// TAB. 2–4, FIG. 11/12: the A* example.
    pub astar: AStarResult,
    /// FIG. 14 (short D_ob-WP) and FIG. 15 (long D_ob-WP).
    pub bezier: Vec<BezierCase>,
    /// Files written, in order, as names inside the output directory (so
    /// the JSON is the same wherever it is written).
    pub files: Vec<String>,
}

impl PaperReport {
    /// The side-by-side comparison with the paper, as printed and written to `summary.txt`.
    pub fn summary_text(&self) -> String {
        summary::render(self)
    }
}

/// The paper scenes shipped with the repository: `./scenes/paper` when it
/// exists (running from the repository root), else the copy next to this crate.
pub fn default_scenes_dir() -> PathBuf {
    let here = PathBuf::from("scenes/paper");
    if here.join("fig05-turn.toml").is_file() {
        here
    } else {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenes/paper")
    }
}

/// Runs every reproduction, writes the pictures and both summaries into
/// `opts.out_dir`, and returns the numbers.
pub fn reproduce(opts: &PaperOptions) -> Result<PaperReport, PaperError> {
    let out = &opts.out_dir;
    prepare_out_dir(out)?;
    let mut files = Vec::new();

    let run = turn::fly(&opts.scenes_dir.join("fig05-turn.toml"))?;
    files.extend(turn::draw(&run, out)?);
    let (maps, map_files) = maps::build_and_draw(&run, out)?;
    files.extend(map_files);

    let astar = astar::reproduce()?;
    files.extend(astar::draw(&astar, out)?);

    let mut bezier = Vec::new();
    for (figure, file, stem) in [
        ("FIG. 14", "fig14-short.toml", "fig14-bezier-short"),
        ("FIG. 15", "fig15-long.toml", "fig15-bezier-long"),
    ] {
        let case = bezier::plan_case(figure, &opts.scenes_dir.join(file))?;
        files.extend(bezier::draw(&case, out, stem)?);
        bezier.push(case);
    }

    let summary_txt = out.join("summary.txt");
    let summary_json = out.join("summary.json");
    files.push(summary_txt.clone());
    files.push(summary_json.clone());
    let files = files
        .iter()
        .map(|f| {
            f.file_name().map_or_else(
                || f.display().to_string(),
                |n| n.to_string_lossy().into_owned(),
            )
        })
        .collect();
    let report = PaperReport {
        turn: run.result,
        maps,
        astar,
        bezier,
        files,
    };
    write(&summary_txt, report.summary_text().as_bytes())?;
    let json = serde_json::to_string_pretty(&report)? + "\n";
    write(&summary_json, json.as_bytes())?;
    Ok(report)
}

/// Creates the directory and proves it writable before any work is done, so
/// a bad `--out` fails at once with its path.
fn prepare_out_dir(out: &Path) -> Result<(), PaperError> {
    std::fs::create_dir_all(out).map_err(|source| PaperError::OutDir {
        path: out.to_path_buf(),
        source,
    })?;
    let probe = out.join(".skybench-paper-write-test");
    std::fs::write(&probe, b"").map_err(|source| PaperError::OutDir {
        path: out.to_path_buf(),
        source,
    })?;
    // The probe is only a test; failing to remove it changes nothing.
    let _ = std::fs::remove_file(&probe);
    Ok(())
}

fn write(path: &Path, bytes: &[u8]) -> Result<(), PaperError> {
    std::fs::write(path, bytes).map_err(|source| PaperError::Write {
        path: path.to_path_buf(),
        source,
    })
}

/// Draws one picture as both `STEM.svg` and `STEM.png` with `draw`.
fn both_formats(
    out: &Path,
    stem: &str,
    mut draw: impl FnMut(&Path) -> Result<(), crate::plot::PlotError>,
) -> Result<Vec<PathBuf>, PaperError> {
    let mut files = Vec::new();
    for ext in ["svg", "png"] {
        let path = out.join(format!("{stem}.{ext}"));
        draw(&path)?;
        files.push(path);
    }
    Ok(files)
}
