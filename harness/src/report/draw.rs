//! The report pictures of one evidence file: top view, clearance, safety-zone time and
//! reported vs true range against time, each as SVG and PNG.

use std::path::{Path, PathBuf};

use skybench::scene::ObstacleShape;

use super::{LoadedRun, ReportError};
use crate::plot::{
    BeamLine, Series, Threshold, TimePlot, TopView, draw_time_plot, draw_top_view,
    footprint_with_mesh,
};

/// The files a report wrote.
#[derive(Debug, Clone, Default)]
pub struct ReportFiles {
    /// Every picture written, SVG and PNG.
    pub files: Vec<PathBuf>,
}

fn f(v: &serde_json::Value, key: &str) -> Option<f64> {
    v.get(key).and_then(serde_json::Value::as_f64)
}

fn vec3(v: &serde_json::Value, key: &str) -> Option<[f64; 3]> {
    let a = v.get(key)?.as_array()?;
    Some([
        a.first()?.as_f64()?,
        a.get(1)?.as_f64()?,
        a.get(2)?.as_f64()?,
    ])
}

/// Most beams without a return the top view draws (all returns are drawn).
pub const MAX_MISS_BEAMS: usize = 400;

/// The top view: obstacles, planned path (start and waypoints), flown path, the beams
/// (black hit, every one; red none, thinned to at most `MAX_MISS_BEAMS`) and the points a flight software could have mapped from the
/// reported ranges: eq. (5), beam origin + range × beam direction of the recorded pose.
pub fn top_view(run: &LoadedRun) -> TopView {
    let scene = &run.scene;
    let mut obstacles = Vec::new();
    for o in &scene.obstacles {
        let mesh = match &o.shape {
            ObstacleShape::Mesh(src) => skybench::mesh::load(src).ok().map(|m| m.vertices),
            _ => None,
        };
        if let Some(fp) = footprint_with_mesh(o, &o.pose, mesh.as_deref()) {
            obstacles.push((o.name.clone(), fp));
        }
    }
    let mut waypoints = vec![(scene.vehicle.position.x, scene.vehicle.position.y)];
    waypoints.extend(
        scene
            .mission
            .waypoints
            .iter()
            .map(|w| (w.position.x, w.position.y)),
    );
    let path = run
        .file
        .poses
        .iter()
        .map(|p| (p.position_ned[0], p.position_ned[1]))
        .collect();
    let mut beams = Vec::new();
    let mut mapped_points = Vec::new();
    // At 200 Hz a minute of misses drawn to maximum range buries the picture in red:
    // keep every hit, and every k-th miss so that at most MAX_MISS_BEAMS are drawn.
    let misses = run
        .file
        .truth
        .iter()
        .filter(|t| f(&t.value, "range_m").is_none())
        .count();
    let every = misses.div_ceil(MAX_MISS_BEAMS).max(1);
    let mut miss_index = 0usize;
    for t in &run.file.truth {
        let v = &t.value;
        let (Some(o), Some(d)) = (vec3(v, "beam_origin"), vec3(v, "beam_direction")) else {
            continue;
        };
        let reported = f(v, "range_m");
        if reported.is_none() {
            miss_index += 1;
            if !(miss_index - 1).is_multiple_of(every) {
                continue;
            }
        }
        let reach = reported.unwrap_or(scene.sensor.max_range_m);
        let end = [0, 1, 2].map(|i| o[i] + d[i] * reach);
        beams.push(BeamLine {
            from: (o[0], o[1]),
            to: (end[0], end[1]),
            hit: reported.is_some(),
        });
        if reported.is_some() {
            mapped_points.push((end[0], end[1]));
        }
    }
    let thinned = if every > 1 {
        format!("; 1 in {every} of {misses} misses drawn")
    } else {
        String::new()
    };
    TopView {
        title: format!(
            "{}: top view (planned, flown, beams, mapped points{thinned})",
            scene.name
        ),
        obstacles,
        waypoints,
        path,
        beams,
        mapped_points,
        path_label: None,
        compared: Vec::new(),
    }
}

/// Draws every picture into `dir`: `top.{svg,png}`, `clearance.{svg,png}`,
/// `safety-time.{svg,png}`, `ranges.{svg,png}`.
pub fn draw_report(run: &LoadedRun, dir: &Path) -> Result<ReportFiles, ReportError> {
    std::fs::create_dir_all(dir).map_err(|source| ReportError::OutDir {
        path: dir.to_path_buf(),
        source,
    })?;
    let mut out = ReportFiles::default();
    let view = top_view(run);
    for ext in ["svg", "png"] {
        let p = dir.join(format!("top.{ext}"));
        draw_top_view(&view, &p)?;
        out.files.push(p);
    }
    let expect = &run.scene.expect;
    let t_s = |us: u64| us as f64 * 1e-6;
    let clearance: Vec<(f64, f64)> = run
        .file
        .clearance
        .iter()
        .map(|c| (t_s(c.t_us), f(&c.value, "clearance_m").unwrap_or(f64::NAN)))
        .collect();
    let safety: Vec<(f64, f64)> = run
        .file
        .clearance
        .iter()
        .map(|c| {
            (
                t_s(c.t_us),
                f(&c.value, "safety_time_s").unwrap_or(f64::NAN),
            )
        })
        .collect();
    let mut c_thr = vec![Threshold {
        label: "contact (0 m)".into(),
        value: 0.0,
    }];
    if expect.min_clearance_m > 0.0 {
        c_thr.push(Threshold {
            label: format!("required {:.1} m", expect.min_clearance_m),
            value: expect.min_clearance_m,
        });
    }
    // Far from everything the values only bound the truth from below; clip the axis so the
    // close approach — the part that matters — fills the picture.
    let c_max = clearance
        .iter()
        .map(|p| p.1)
        .filter(|v| v.is_finite())
        .fold(f64::NAN, f64::min);
    let plots = [
        (
            "clearance",
            TimePlot {
                title: format!("{}: hull clearance to the nearest obstacle", run.scene.name),
                y_label: "clearance [m]".into(),
                series: vec![Series {
                    label: "clearance".into(),
                    points: clearance,
                    dots: false,
                }],
                thresholds: c_thr,
                y_max: c_max.is_finite().then(|| (c_max * 4.0).max(60.0)),
                y_categories: Vec::new(),
            },
        ),
        (
            "safety-time",
            TimePlot {
                title: format!(
                    "{}: safety-zone time t = clearance / ground speed",
                    run.scene.name
                ),
                y_label: "t [s]".into(),
                series: vec![Series {
                    label: "safety-zone time".into(),
                    points: safety,
                    dots: false,
                }],
                thresholds: vec![Threshold {
                    label: format!("required {:.1} s", expect.min_safety_time_s),
                    value: expect.min_safety_time_s,
                }],
                y_max: Some((expect.min_safety_time_s * 5.0).max(10.0)),
                y_categories: Vec::new(),
            },
        ),
        (
            "ranges",
            TimePlot {
                title: format!("{}: reported vs true range", run.scene.name),
                y_label: "range [m]".into(),
                series: vec![
                    Series {
                        label: "true range".into(),
                        points: run
                            .file
                            .truth
                            .iter()
                            .filter_map(|t| Some((t_s(t.t_us), f(&t.value, "truth_range_m")?)))
                            .collect(),
                        dots: true,
                    },
                    Series {
                        label: "reported range".into(),
                        points: run
                            .file
                            .truth
                            .iter()
                            .filter_map(|t| Some((t_s(t.t_us), f(&t.value, "range_m")?)))
                            .collect(),
                        dots: true,
                    },
                ],
                thresholds: vec![Threshold {
                    label: format!("max range {:.0} m", run.scene.sensor.max_range_m),
                    value: run.scene.sensor.max_range_m,
                }],
                y_max: Some(run.scene.sensor.max_range_m * 1.1),
                y_categories: Vec::new(),
            },
        ),
    ];
    let mut plots = plots.to_vec();
    if let Some(timeline) = fault_timeline(run) {
        plots.push(("faults", timeline));
    }
    for (name, plot) in &plots {
        for ext in ["svg", "png"] {
            let p = dir.join(format!("{name}.{ext}"));
            draw_time_plot(plot, &p)?;
            out.files.push(p);
        }
    }
    Ok(out)
}

/// One row of dots per fault kind at the times it was injected (`None` without faults),
/// to set beside the clearance profile: did the close approach follow a fault?
fn fault_timeline(run: &LoadedRun) -> Option<TimePlot> {
    let mut rows: Vec<(String, Vec<(f64, f64)>)> = Vec::new();
    for fault in &run.file.faults {
        let kind = fault
            .value
            .get("kind")
            .and_then(|k| k.as_str())
            .unwrap_or("?");
        let row = match rows.iter().position(|(k, _)| k == kind) {
            Some(i) => i,
            None => {
                rows.push((kind.to_string(), Vec::new()));
                rows.len() - 1
            }
        };
        if let Some((_, points)) = rows.get_mut(row) {
            points.push((fault.t_us as f64 * 1e-6, (row + 1) as f64));
        }
    }
    if rows.is_empty() {
        return None;
    }
    let height = rows.len() as f64 + 1.0;
    let categories = rows.iter().map(|(kind, _)| kind.clone()).collect();
    Some(TimePlot {
        title: format!(
            "{}: injected faults ({} events)",
            run.scene.name,
            run.file.faults.len()
        ),
        y_label: "fault kind".into(),
        series: rows
            .into_iter()
            .map(|(kind, points)| Series {
                label: format!("{kind} ({})", points.len()),
                points,
                dots: true,
            })
            .collect(),
        thresholds: Vec::new(),
        y_max: Some(height),
        y_categories: categories,
    })
}
