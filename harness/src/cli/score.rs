//! `skybench score FILE.mcap`: re-scores a run from its evidence file alone and says whether
//! the verdict and the scene hash match the recording (exit 0 match, 1 mismatch, 2 unreadable,
//! 3 `--json` not written). A killed run's `FILE.mcap.partial` is read as well (truncated).

use std::path::PathBuf;
use std::process::ExitCode;

use crate::report;

/// Arguments of `skybench score`.
#[derive(clap::Args)]
pub struct ScoreArgs {
    /// Evidence file (MCAP) written by `run --record` or `suite --out`, or the
    /// `FILE.mcap.partial` a killed or failed run left.
    pub file: PathBuf,
    /// Also write the recomputed score and verdict as JSON.
    #[arg(long)]
    pub json: Option<PathBuf>,
}

/// Runs `skybench score`.
pub fn run(a: ScoreArgs) -> anyhow::Result<ExitCode> {
    let loaded = match report::load_run(&a.file) {
        Ok(l) => l,
        Err(e) => {
            eprintln!("{}", skybench::error_chain(&e));
            return Ok(ExitCode::from(2));
        }
    };
    let r = match report::rescore(&loaded) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("{}", skybench::error_chain(&e));
            return Ok(ExitCode::from(2));
        }
    };
    println!("score {} (scene {})", a.file.display(), loaded.scene.name);
    if loaded.file.truncated {
        println!(
            "  file:       truncated ({})",
            loaded.file.stop_reason.as_deref().unwrap_or("no summary")
        );
    }
    println!("  poses:      {}", loaded.file.poses.len());
    let s = &r.scored.score;
    if let Some(c) = &s.min_clearance {
        println!(
            "  clearance:  min {:.2} m to `{}` at {:.2} s",
            c.clearance_m, c.obstacle, c.t_s
        );
    }
    if let Some(t) = &s.min_safety_time {
        println!(
            "  safety t:   min {:.2} s (`{}` at {:.2} s)",
            t.safety_time_s, t.obstacle, t.t_s
        );
    }
    println!(
        "  verdict:    {:?} (recorded: {})",
        r.verdict.outcome,
        r.recorded
            .as_ref()
            .map_or("none".to_string(), |v| format!("{:?}", v.outcome))
    );
    for c in r.verdict.failed() {
        println!("    ✗ {c}");
        if let Some(a) = &c.attribution {
            println!("      cause: {a}");
        }
    }
    if let Some(e) = &r.verdict.attribution_error {
        println!("  attribution: not computed: {e}");
    }
    println!(
        "  scene hash: {} ({})",
        if r.scene_hash_matches {
            "matches"
        } else {
            "DIFFERS"
        },
        r.scene_sha256
    );
    for d in &r.differences {
        println!("  mismatch:   {d}");
    }
    if let Some(path) = &a.json {
        let v = serde_json::json!({
            "matches": r.matches(),
            "scene_hash_matches": r.scene_hash_matches,
            "differences": r.differences,
            "verdict": r.verdict,
            "recorded_verdict": r.recorded,
            "score": r.scored.score,
        });
        if let Err(e) =
            crate::output::write_atomic(path, (serde_json::to_string_pretty(&v)? + "\n").as_bytes())
        {
            println!("  json:       NOT written: {}", skybench::error_chain(&e));
            eprintln!("skybench: error: {}", skybench::error_chain(&e));
            return Ok(ExitCode::from(crate::output::EXIT_OUTPUT));
        }
    }
    println!(
        "  result:     {}",
        if r.matches() { "MATCH" } else { "MISMATCH" }
    );
    Ok(ExitCode::from(if r.matches() { 0 } else { 1 }))
}
