//! `skybench scene check|schema`.

use std::path::PathBuf;
use std::process::ExitCode;

use skybench::scene::{self, ObstacleShape, Scene};

/// `skybench scene …` subcommands.
#[derive(clap::Subcommand)]
pub enum SceneCommand {
    /// Validate scene files: print a summary of each, or its located error (exit code 2 on any error).
    Check {
        /// Scene files (TOML).
        #[arg(required = true)]
        files: Vec<PathBuf>,
    },
    /// Print the JSON Schema of the scene file format.
    Schema,
}

/// Runs a `scene` subcommand.
pub fn run(c: SceneCommand) -> anyhow::Result<ExitCode> {
    match c {
        SceneCommand::Schema => {
            println!("{}", scene::json_schema());
            Ok(ExitCode::SUCCESS)
        }
        SceneCommand::Check { files } => {
            let mut failed = 0usize;
            for f in &files {
                match scene::load_file(f) {
                    Ok(s) => println!("{}: ok: {}", f.display(), summary(&s)),
                    Err(e) => {
                        failed += 1;
                        eprintln!("{}", skybench::error_chain(&e));
                    }
                }
            }
            if failed > 0 {
                eprintln!("{failed} of {} scene file(s) invalid", files.len());
                Ok(ExitCode::from(2))
            } else {
                Ok(ExitCode::SUCCESS)
            }
        }
    }
}

/// One line: name, obstacle count by kind, terrain, waypoints or manoeuvre, duration.
fn summary(s: &Scene) -> String {
    let mut kinds: Vec<(&str, usize)> = Vec::new();
    for o in &s.obstacles {
        let k = match o.shape {
            ObstacleShape::Box { .. } => "box",
            ObstacleShape::Sphere { .. } => "sphere",
            ObstacleShape::Cylinder { .. } => "cylinder",
            ObstacleShape::Capsule { .. } => "capsule",
            ObstacleShape::Wire { .. } => "wire",
            ObstacleShape::Mesh(_) => "mesh",
        };
        match kinds.iter_mut().find(|(n, _)| *n == k) {
            Some((_, c)) => *c += 1,
            None => kinds.push((k, 1)),
        }
    }
    let moving = s.obstacles.iter().filter(|o| o.motion.is_some()).count();
    let detail = if kinds.is_empty() {
        String::new()
    } else {
        let list: Vec<String> = kinds.iter().map(|(k, c)| format!("{c} {k}")).collect();
        format!(" ({})", list.join(", "))
    };
    let mut out = format!("`{}`, {} obstacle(s){detail}", s.name, s.obstacles.len());
    if moving > 0 {
        out.push_str(&format!(", {moving} moving"));
    }
    if let Some(t) = &s.terrain {
        out.push_str(&format!(", terrain {}×{}", t.rows, t.cols));
    }
    out.push_str(&format!(", {} waypoint(s)", s.mission.waypoints.len()));
    if let Some(scene::Manoeuvre::SteadyTurn {
        rate_rps,
        duration_s,
        ..
    }) = s.manoeuvre
    {
        out.push_str(&format!(
            ", steady turn {:.1} °/s for {duration_s} s",
            rate_rps.to_degrees()
        ));
    }
    out.push_str(&format!(", {} s", s.duration_s));
    out
}
