//! `skybench sim`: open-loop simulation — the scene flown on the internal
//! autopilot, the sensor firing at its rate, no flight software.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use crate::plot::{self, BeamLine, TopView};
use anyhow::Context;
use skybench::scene::{self, Scene};
use skybench::sim::{self, SimOptions, SimSummary};

/// Arguments of `skybench sim`.
#[derive(clap::Args)]
pub struct SimArgs {
    /// Scene file (TOML).
    pub scene: PathBuf,
    /// Simulated duration, seconds (default: the scene's `duration_s`).
    #[arg(long)]
    pub duration: Option<f64>,
    /// Write one JSON object per shot to this file (JSON Lines).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Draw the top view (flight path, obstacles, beams: hits black, misses red) to this .svg or .png.
    #[arg(long)]
    pub plot: Option<PathBuf>,
    /// Write the summary as JSON to this file.
    #[arg(long)]
    pub json: Option<PathBuf>,
}

/// Runs `skybench sim`.
pub fn run(a: SimArgs) -> anyhow::Result<ExitCode> {
    let scene = match scene::load_file(&a.scene) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("{}", skybench::error_chain(&e));
            return Ok(ExitCode::from(2));
        }
    };
    let opts = SimOptions {
        duration_s: a.duration,
        ..SimOptions::default()
    };
    let mut out = a.out.as_deref().map(create).transpose()?;
    let mut beams = Vec::new();
    let mut write_error = None;
    let summary = sim::run_open_loop(&scene, &opts, |rec, _| {
        if let Some(w) = out.as_mut()
            && write_error.is_none()
            && let Err(e) = serde_json::to_writer(&mut *w, rec)
                .map_err(std::io::Error::other)
                .and_then(|()| w.write_all(b"\n"))
        {
            write_error = Some(e);
        }
        beams.push(plot::beam_line(rec, scene.sensor.max_range_m));
    })
    .with_context(|| format!("{}: cannot simulate", a.scene.display()))?;
    if let Some(e) = write_error {
        return Err(e).context(format!(
            "{}: writing shots",
            a.out.as_deref().unwrap_or(Path::new("")).display()
        ));
    }
    if let Some(mut w) = out {
        w.flush().context("flushing the shot file")?;
    }
    print_summary(&scene, &summary);
    if let Some(path) = &a.json {
        let text = serde_json::to_string_pretty(&summary)?;
        std::fs::write(path, text + "\n")
            .with_context(|| format!("{}: cannot write", path.display()))?;
    }
    if let Some(path) = &a.plot {
        make_parent(path)?;
        let view = top_view(&scene, &summary, beams);
        plot::draw_top_view(&view, path)?;
        println!("top view: {}", path.display());
    }
    Ok(ExitCode::SUCCESS)
}

fn create(path: &Path) -> anyhow::Result<BufWriter<File>> {
    make_parent(path)?;
    Ok(BufWriter::new(File::create(path).with_context(|| {
        format!("{}: cannot create", path.display())
    })?))
}

fn make_parent(path: &Path) -> anyhow::Result<()> {
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)
            .with_context(|| format!("{}: cannot create directory", dir.display()))?;
    }
    Ok(())
}

/// The FIG. 6-style top view of an open-loop run.
pub fn top_view(scene: &Scene, summary: &SimSummary, beams: Vec<BeamLine>) -> TopView {
    let title = format!(
        "{} — top view ({} shots, {} returns)",
        scene.name, summary.shots, summary.returns
    );
    plot::open_loop_top_view(scene, title, &summary.path, beams)
}

fn print_summary(scene: &Scene, s: &SimSummary) {
    println!("scene {} — {:.1} s simulated", scene.name, s.duration_s);
    println!(
        "shots {}   returns {} (of which {} false alarms)   no-target {}   (of which {} met something too faint to detect)",
        s.shots, s.returns, s.false_alarms, s.no_target, s.undetected_contacts
    );
    match &s.closest {
        Some(c) => println!(
            "closest true range {:.2} m to {} at t = {:.2} s",
            c.range_m, c.obstacle, c.t_s
        ),
        None => println!("closest true range: no return"),
    }
    if !s.hits_per_obstacle.is_empty() {
        println!("returns per obstacle:");
        for (name, n) in &s.hits_per_obstacle {
            println!("  {name:<24} {n}");
        }
    }
    if !scene.mission.waypoints.is_empty() {
        println!(
            "waypoints reached {}/{}{}",
            s.waypoints_reached.len(),
            scene.mission.waypoints.len(),
            if s.mission_complete {
                " (mission complete)"
            } else {
                ""
            }
        );
    }
}
