//! `skybench report FILE.mcap [-o DIR] [--compare OTHER.mcap]`: the pictures of a run from
//! its evidence file (top view, clearance, safety-zone time, reported vs true range; SVG
//! and PNG), and a top view beside another run of the same scene.

use std::path::PathBuf;
use std::process::ExitCode;

use crate::{output, report};

/// Arguments of `skybench report`.
#[derive(clap::Args)]
pub struct ReportArgs {
    /// Evidence file (MCAP), or the `FILE.mcap.partial` a killed or failed run left.
    pub file: PathBuf,
    /// Output directory (default: FILE without `.mcap`, plus `-report`).
    #[arg(short = 'o', long)]
    pub out: Option<PathBuf>,
    /// Another run of the same scene (e.g. the flight software before a change): also
    /// draw `compare-top.{svg,png}`, both flown paths on one top view.
    #[arg(long, value_name = "OTHER.mcap")]
    pub compare: Option<PathBuf>,
    /// Legends of the compared run and of FILE, in that order.
    #[arg(long, value_name = "OTHER,FILE", default_value = "before,after")]
    pub labels: String,
}

/// Runs `skybench report`.
pub fn run(a: ReportArgs) -> anyhow::Result<ExitCode> {
    let dir = a.out.clone().unwrap_or_else(|| {
        // `run.mcap.partial` (a killed run's evidence) reports like `run.mcap`.
        let file = a
            .file
            .to_str()
            .and_then(|f| f.strip_suffix(output::PARTIAL_SUFFIX))
            .map_or_else(|| a.file.clone(), PathBuf::from);
        let stem = file
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "run".into());
        a.file.with_file_name(format!("{stem}-report"))
    });
    let loaded = match report::load_run(&a.file) {
        Ok(l) => l,
        Err(e) => {
            eprintln!("{}", skybench::error_chain(&e));
            return Ok(ExitCode::from(2));
        }
    };
    let other = match a.compare.as_deref().map(report::load_run) {
        None => None,
        Some(Ok(o)) => {
            if o.scene_sha256 != loaded.scene_sha256 {
                eprintln!(
                    "skybench: warning: {} flew another scene file than {} (scene SHA-256 differs)",
                    a.file.display(),
                    a.compare.as_deref().unwrap_or(&a.file).display()
                );
            }
            Some(o)
        }
        Some(Err(e)) => {
            eprintln!("--compare: {}", skybench::error_chain(&e));
            return Ok(ExitCode::from(2));
        }
    };
    let (other_label, label) = a.labels.split_once(',').unwrap_or(("before", "after"));
    let drawn = report::draw_report(&loaded, &dir).and_then(|mut files| {
        if let Some(other) = &other {
            files
                .files
                .extend(draw_comparison(&loaded, label, other, other_label, &dir)?);
        }
        Ok(files)
    });
    let files = match drawn {
        Ok(f) => f,
        Err(e) => {
            // The evidence read; what failed is writing the pictures.
            eprintln!("skybench: error: {}", skybench::error_chain(&e));
            return Ok(ExitCode::from(output::EXIT_OUTPUT));
        }
    };
    for f in &files.files {
        println!("{}", f.display());
    }
    Ok(ExitCode::SUCCESS)
}

/// `compare-top.{svg,png}`: `run`'s top view (beams, mapped points) with `other`'s flown
/// path beside its own.
fn draw_comparison(
    run: &report::LoadedRun,
    label: &str,
    other: &report::LoadedRun,
    other_label: &str,
    dir: &std::path::Path,
) -> Result<Vec<PathBuf>, report::ReportError> {
    let mut view = report::top_view(run);
    let other_path = report::top_view(other).path;
    view.title = format!("{}: {other_label} (dashed) and {label}", run.scene.name);
    view.path_label = Some(label.to_string());
    view.compared = vec![(other_label.to_string(), other_path)];
    let mut files = Vec::new();
    for ext in ["svg", "png"] {
        let p = dir.join(format!("compare-top.{ext}"));
        crate::plot::draw_top_view(&view, &p)?;
        files.push(p);
    }
    Ok(files)
}
