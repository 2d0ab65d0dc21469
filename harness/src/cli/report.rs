//! `skybench report FILE.mcap [-o DIR]`: the pictures of a run from its evidence file (top
//! view, clearance, safety-zone time, reported vs true range; SVG and PNG).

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
    let files = match report::draw_report(&loaded, &dir) {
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
