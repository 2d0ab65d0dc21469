//! Evidence of a finished run (`skybench run --record FILE`): the outcome's
//! streams written to an MCAP file with the evidence writer.

use std::path::Path;

use skybench::frames::body_to_world;
use skybench::link::Direction as LinkDirection;
use skybench::scene::Scene;

use super::closed_loop::RunOutcome;
use super::fsw::Stream;
use crate::evidence::{
    Direction, EvidenceError, EvidenceSummary, EvidenceWriter, LogLevel, RunMetadata,
};

/// Writes poses, shot truth and beams, the MAVLink raw log, the FSW's output
/// (`log`, at sim time ≈ wall time × real-time factor), the scene file as an
/// attachment, metadata and the outcome as the verdict.
pub fn write_evidence(
    path: &Path,
    scene_path: &Path,
    scene: &Scene,
    o: &RunOutcome,
) -> Result<EvidenceSummary, EvidenceError> {
    let mut w = EvidenceWriter::create(path)?;
    let scene_bytes = std::fs::read(scene_path).unwrap_or_default();
    let meta = RunMetadata::for_run_now(
        env!("CARGO_PKG_VERSION"),
        &scene_path.display().to_string(),
        &scene_bytes,
        scene.seed,
        &format!("{:?}", o.clock).to_lowercase(),
        o.fsw_command.clone().unwrap_or_default(),
    );
    w.write_metadata(&meta)?;
    if !scene_bytes.is_empty() {
        w.attach("scene.toml", "application/toml", &scene_bytes)?;
    }
    for (t_us, p) in &o.poses {
        let q = body_to_world(
            p.heading_deg.to_radians(),
            p.climb_deg.to_radians(),
            p.bank_deg.to_radians(),
        );
        w.vehicle_pose(*t_us, p.position, [q.i, q.j, q.k, q.w])?;
    }
    for s in &o.shots {
        let t_us = (s.t_s * 1e6).round() as u64;
        w.shot_truth(t_us, s)?;
        let reach = s.truth_range_m.unwrap_or(scene.sensor.max_range_m);
        let end = [0, 1, 2].map(|i| s.beam_origin[i] + s.beam_direction[i] * reach);
        w.beam(t_us, s.beam_origin, end, s.detected)?;
    }
    for r in &o.mavlink_raw {
        let dir = match r.direction {
            LinkDirection::In => Direction::FromFsw,
            LinkDirection::Out => Direction::ToFsw,
        };
        w.mavlink(u64::from(r.time_boot_ms) * 1000, dir, &r.bytes, &r.decoded)?;
    }
    let sim_end_us = (o.sim_time_s * 1e6) as u64;
    for l in &o.fsw_output {
        let t_us = ((l.wall_s * o.real_time_factor * 1e6) as u64).min(sim_end_us);
        let (level, source) = match l.stream {
            Stream::Stdout => (LogLevel::Info, "fsw.stdout"),
            Stream::Stderr => (LogLevel::Warning, "fsw.stderr"),
        };
        w.log_from(t_us, level, source, &l.text)?;
    }
    w.verdict(o)?;
    w.finish()
}
