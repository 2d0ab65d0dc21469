//! FIG. 5/6: the steady 180° turn of the FIG. 5 scene flown open loop, its
//! beams (returns black, no target red) and the turn's numbers against the
//! paper's 18 °/s at 55 km/h, 180° in 10 s.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::Serialize;
use skybench::scene::{self, Manoeuvre, Scene};
use skybench::sim::{self, ShotRecord, SimOptions, SimSummary};
use skybench_saa::grid::world_point_from_range;

use super::{PaperError, both_formats};
use crate::plot::{self, TopView};

/// The paper's turn rate, °/s.
pub const PAPER_TURN_RATE_DPS: f64 = 18.0;
/// The paper's speed, km/h.
pub const PAPER_SPEED_KMH: f64 = 55.0;
/// The paper's turn: 180° ...
pub const PAPER_TURN_DEG: f64 = 180.0;
/// ... in 10 s.
pub const PAPER_TURN_S: f64 = 10.0;
/// The paper's sensor rate, Hz.
pub const PAPER_RATE_HZ: f64 = 10.0;

/// Numbers of the FIG. 5/6 run.
#[derive(Debug, Clone, Serialize)]
pub struct TurnResult {
    /// Scene name.
    pub scene: String,
    /// Scene seed (noise, gusts).
    pub seed: u64,
    /// Airspeed V, m/s.
    pub speed_mps: f64,
    /// Commanded turn rate ω, °/s.
    pub turn_rate_dps: f64,
    /// Radius V/ω of our scene, m.
    pub radius_model_m: f64,
    /// Radius V/ω at the paper's 18 °/s and 55 km/h, m.
    pub radius_paper_m: f64,
    /// Radius flown: half the horizontal displacement over the 180° turn, m.
    pub radius_flown_m: f64,
    /// Scripted turn duration, s.
    pub turn_duration_s: f64,
    /// Heading change flown from the turn's start to its scripted end, degrees.
    pub heading_change_deg: f64,
    /// Heading change over the whole run, once the turn-rate lag has settled, degrees.
    pub heading_change_total_deg: f64,
    /// First-order lag on the commanded turn rate, s (the heading trails by ω·τ).
    pub turn_lag_s: f64,
    /// Time from the turn's start until the heading had changed by 180° ± 0.5° (shot resolution), s.
    pub time_to_180_s: Option<f64>,
    /// Sensor rate, Hz.
    pub rate_hz: f64,
    /// Simulated duration, s.
    pub duration_s: f64,
    /// Shots fired over the whole run.
    pub shots: u64,
    /// Shots with a reported range.
    pub returns: u64,
    /// Shots fired during the turn (its start and end included).
    pub shots_in_turn: u64,
    /// Returns during the turn.
    pub returns_in_turn: u64,
    /// Returns per obstacle.
    pub returns_per_obstacle: BTreeMap<String, u64>,
    /// Mean horizontal distance between the eq. (5) point and the true echo point, m.
    pub eq5_mean_error_m: f64,
    /// Largest such distance, m.
    pub eq5_max_error_m: f64,
}

/// The run and everything the maps need from it.
pub(crate) struct TurnRun {
    /// The numbers.
    pub result: TurnResult,
    /// The scene flown.
    pub scene: Scene,
    /// The run's summary (path included).
    pub summary: SimSummary,
    /// Every shot.
    pub shots: Vec<ShotRecord>,
    /// Reported returns converted to world NED points with eq. (5).
    pub mapped: Vec<[f64; 3]>,
}

/// The world point of a reported range by the paper's eq. (5), from the pose
/// the shot was fired at and the scene's mount angles and lever arm.
pub(crate) fn mapped_point(scene: &Scene, rec: &ShotRecord) -> Option<[f64; 3]> {
    let range = rec.range_m?;
    let s = &scene.sensor;
    Some(world_point_from_range(
        rec.vehicle.position,
        rec.vehicle.heading_deg.to_radians(),
        rec.vehicle.climb_deg.to_radians(),
        rec.vehicle.bank_deg.to_radians(),
        s.mount_alpha_rad,
        s.mount_beta_rad,
        [s.lever_arm_m.x, s.lever_arm_m.y, s.lever_arm_m.z],
        range,
    ))
}

/// Flies the FIG. 5 scene open loop.
pub(crate) fn fly(scene_path: &Path) -> Result<TurnRun, PaperError> {
    let scene = scene::load_file(scene_path)?;
    let (rate_rps, start_s, turn_s) = match scene.manoeuvre {
        Some(Manoeuvre::SteadyTurn {
            rate_rps,
            start_s,
            duration_s,
        }) => (rate_rps, start_s, duration_s),
        None => {
            return Err(PaperError::SceneContent {
                scene: scene.name.clone(),
                what: "FIG. 5 needs a [manoeuvre] steady turn".into(),
            });
        }
    };
    let opts = SimOptions::default();
    let mut shots = Vec::new();
    let summary =
        sim::run_open_loop(&scene, &opts, |rec, _| shots.push(rec.clone())).map_err(|source| {
            PaperError::Sim {
                scene: scene.name.clone(),
                source,
            }
        })?;

    let v = scene.vehicle.airspeed_mps;
    let end_s = start_s + turn_s;
    // Shot times are k/rate; a small tolerance keeps the shot at exactly the end.
    let in_turn = |t: f64| t >= start_s - 1e-9 && t <= end_s + 1e-9;
    let turn_shots: Vec<&ShotRecord> = shots.iter().filter(|r| in_turn(r.t_s)).collect();
    let unwrapped = unwrap_headings(&turn_shots);
    let heading_change_deg = match (unwrapped.first(), unwrapped.last()) {
        (Some(a), Some(b)) => (b - a).abs(),
        _ => 0.0,
    };
    let later: Vec<&ShotRecord> = shots.iter().filter(|r| r.t_s >= start_s - 1e-9).collect();
    let unwrapped_all = unwrap_headings(&later);
    let heading_change_total_deg = match (unwrapped_all.first(), unwrapped_all.last()) {
        (Some(a), Some(b)) => (b - a).abs(),
        _ => 0.0,
    };
    let time_to_180_s = unwrapped_all.first().and_then(|h0| {
        later
            .iter()
            .zip(&unwrapped_all)
            .find(|(_, h)| (*h - h0).abs() >= PAPER_TURN_DEG - 0.5)
            .map(|(r, _)| r.t_s - start_s)
    });
    let path_at = |t: f64| {
        let i = (t * f64::from(opts.control_hz)).round() as usize;
        summary.path.get(i).copied()
    };
    let radius_flown_m = match (path_at(start_s), path_at(end_s)) {
        (Some(a), Some(b)) => 0.5 * (a[0] - b[0]).hypot(a[1] - b[1]),
        _ => f64::NAN,
    };

    let mut mapped = Vec::new();
    let mut errors = Vec::new();
    for rec in &shots {
        if let Some(p) = mapped_point(&scene, rec) {
            if let Some(h) = rec.hit_point {
                errors.push((p[0] - h[0]).hypot(p[1] - h[1]));
            }
            mapped.push(p);
        }
    }
    let eq5_mean_error_m = if errors.is_empty() {
        0.0
    } else {
        errors.iter().sum::<f64>() / errors.len() as f64
    };
    let eq5_max_error_m = errors.iter().copied().fold(0.0, f64::max);

    let result = TurnResult {
        scene: scene.name.clone(),
        seed: scene.seed,
        speed_mps: v,
        turn_rate_dps: rate_rps.to_degrees(),
        radius_model_m: v / rate_rps.abs(),
        radius_paper_m: (PAPER_SPEED_KMH / 3.6) / PAPER_TURN_RATE_DPS.to_radians(),
        radius_flown_m,
        turn_duration_s: turn_s,
        heading_change_deg,
        heading_change_total_deg,
        turn_lag_s: scene.vehicle.turn_lag_s,
        time_to_180_s,
        rate_hz: scene.sensor.rate_hz,
        duration_s: summary.duration_s,
        shots: summary.shots,
        returns: summary.returns,
        shots_in_turn: turn_shots.len() as u64,
        returns_in_turn: turn_shots.iter().filter(|r| r.range_m.is_some()).count() as u64,
        returns_per_obstacle: summary.hits_per_obstacle.clone(),
        eq5_mean_error_m,
        eq5_max_error_m,
    };
    Ok(TurnRun {
        result,
        scene,
        summary,
        shots,
        mapped,
    })
}

/// Headings of the shots in degrees, unwrapped so a turn through ±180° is continuous.
fn unwrap_headings(shots: &[&ShotRecord]) -> Vec<f64> {
    let mut out: Vec<f64> = Vec::with_capacity(shots.len());
    for r in shots {
        let h = r.vehicle.heading_deg;
        let next = match out.last() {
            Some(&prev) => prev + (h - prev + 180.0).rem_euclid(360.0) - 180.0,
            None => h,
        };
        out.push(next);
    }
    out
}

/// The FIG. 6-style top view of the run, with the eq. (5) points.
fn top_view(run: &TurnRun) -> TopView {
    let scene = &run.scene;
    let r = &run.result;
    let title = format!(
        "FIG. 5/6 — {:.0}° turn at {:.0} °/s, {:.0} Hz: {} shots, {} returns (beams: black = return, red = none)",
        r.heading_change_total_deg, r.turn_rate_dps, r.rate_hz, r.shots, r.returns
    );
    let beams = run
        .shots
        .iter()
        .map(|s| plot::beam_line(s, scene.sensor.max_range_m));
    TopView {
        mapped_points: run.mapped.iter().map(|p| (p[0], p[1])).collect(),
        ..plot::open_loop_top_view(scene, title, &run.summary.path, beams)
    }
}

/// Draws `fig05-06-turn.svg` and `.png`.
pub(crate) fn draw(run: &TurnRun, out: &Path) -> Result<Vec<PathBuf>, PaperError> {
    let view = top_view(run);
    both_formats(out, "fig05-06-turn", |p| plot::draw_top_view(&view, p))
}
