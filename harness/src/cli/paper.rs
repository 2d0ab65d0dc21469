//! `skybench paper`: reproduce the paper's figures and tables from our code.

use std::path::PathBuf;
use std::process::ExitCode;

use crate::paper::{self, PaperOptions};

/// Arguments of `skybench paper`.
#[derive(clap::Args)]
pub struct PaperArgs {
    /// Output directory for the pictures (SVG and PNG), summary.txt and summary.json.
    #[arg(long)]
    pub out: PathBuf,
    /// Directory of the paper scenes (default: scenes/paper of this repository).
    #[arg(long)]
    pub scenes: Option<PathBuf>,
}

/// Runs `skybench paper`: prints the summary and where the files are; any
/// error (e.g. an unwritable DIR) is printed with its path and exits 2.
pub fn run(a: PaperArgs) -> anyhow::Result<ExitCode> {
    let opts = PaperOptions {
        out_dir: a.out.clone(),
        scenes_dir: a.scenes.unwrap_or_else(paper::default_scenes_dir),
    };
    match paper::reproduce(&opts) {
        Ok(report) => {
            print!("{}", report.summary_text());
            println!();
            println!("written to {}:", a.out.display());
            for f in &report.files {
                println!("  {}", a.out.join(f).display());
            }
            Ok(ExitCode::SUCCESS)
        }
        Err(e) => {
            eprintln!("skybench paper: {}", skybench::error_chain(&e));
            Ok(ExitCode::from(2))
        }
    }
}
