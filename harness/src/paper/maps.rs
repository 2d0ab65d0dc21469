//! FIG. 8: the occupancy maps of the FIG. 5 run under the chessboard,
//! city-block and Euclidean metrics. The run's returns, turned into world
//! points with eq. (5)/(6), mark an [`OccupancyGrid`]; each transform is
//! normalised (0 black on obstacles, 1 white far away) and drawn with the
//! flight path in red, as the paper does.

use std::path::{Path, PathBuf};

use serde::Serialize;
use skybench_saa::distance::{DistanceField, Metric, Saturation, distance_transform};
use skybench_saa::grid::OccupancyGrid;

use super::turn::TurnRun;
use super::{PaperError, both_formats};
use crate::plot::{self, GreyMaps, GreyPanel};

/// Cell size of the map, metres.
pub const RESOLUTION_M: f64 = 2.0;
/// Free margin around the mapped points and the path, metres.
pub const MARGIN_M: f64 = 40.0;
/// The danger radius the areas are compared at: the paper's 2 s safety-zone
/// threshold at the flown speed, so d = 2 s · V.
pub const DANGER_TIME_S: f64 = 2.0;

/// One metric's map, in numbers.
#[derive(Debug, Clone, Serialize)]
pub struct MetricStats {
    /// Metric name.
    pub metric: String,
    /// Largest distance in the map, m.
    pub max_distance_m: f64,
    /// Area within the danger radius of an obstacle cell, m².
    pub area_within_m2: f64,
    /// That area relative to the Euclidean one.
    pub area_ratio_to_euclidean: f64,
    /// Mean of (this distance − Euclidean distance) over free cells, m (negative: shade overvalued).
    pub mean_diff_to_euclidean_m: f64,
    /// Largest |this distance − Euclidean distance|, m.
    pub max_abs_diff_to_euclidean_m: f64,
}

/// Numbers of FIG. 8.
#[derive(Debug, Clone, Serialize)]
pub struct MapsResult {
    /// Cell size, m.
    pub resolution_m: f64,
    /// Grid rows (north–south).
    pub rows: usize,
    /// Grid columns (west–east).
    pub cols: usize,
    /// World (x north, y east) of the grid's south-west corner, m.
    pub origin_m: [f64; 2],
    /// Returns converted with eq. (5)/(6).
    pub mapped_points: usize,
    /// Points outside the grid (none by construction; counted to prove it).
    pub points_outside: usize,
    /// Occupied cells.
    pub occupied_cells: usize,
    /// Common saturation distance of the normalised maps (the Euclidean maximum), m.
    pub saturation_m: f64,
    /// Danger radius d = 2 s · V, m.
    pub danger_radius_m: f64,
    /// Chessboard, city-block, Euclidean.
    pub metrics: Vec<MetricStats>,
}

fn saa(message: impl std::fmt::Display) -> PaperError {
    PaperError::Saa {
        figure: "FIG. 8",
        message: message.to_string(),
    }
}

/// Builds the grid and the three maps, draws `fig08-occupancy-maps.svg/png`.
pub(crate) fn build_and_draw(
    run: &TurnRun,
    out: &Path,
) -> Result<(MapsResult, Vec<PathBuf>), PaperError> {
    let pts: Vec<(f64, f64)> = run
        .mapped
        .iter()
        .map(|p| (p[0], p[1]))
        .chain(run.summary.path.iter().map(|p| (p[0], p[1])))
        .filter(|p| p.0.is_finite() && p.1.is_finite())
        .collect();
    if run.mapped.is_empty() || pts.is_empty() {
        return Err(saa("the FIG. 5 run reported no return to map"));
    }
    let fold = |f: fn(f64, f64) -> f64, init: f64, sel: fn(&(f64, f64)) -> f64| {
        pts.iter().map(sel).fold(init, f)
    };
    let x0 = fold(f64::min, f64::MAX, |p| p.0) - MARGIN_M;
    let x1 = fold(f64::max, f64::MIN, |p| p.0) + MARGIN_M;
    let y0 = fold(f64::min, f64::MAX, |p| p.1) - MARGIN_M;
    let y1 = fold(f64::max, f64::MIN, |p| p.1) + MARGIN_M;
    // Snap the corner to whole cells so the map's numbers are round.
    let (x0, y0) = (
        (x0 / RESOLUTION_M).floor() * RESOLUTION_M,
        (y0 / RESOLUTION_M).floor() * RESOLUTION_M,
    );
    let rows = ((x1 - x0) / RESOLUTION_M).ceil() as usize;
    let cols = ((y1 - y0) / RESOLUTION_M).ceil() as usize;
    let mut grid = OccupancyGrid::new(rows, cols, RESOLUTION_M, [x0, y0]).map_err(saa)?;
    let mut outside = 0;
    for p in &run.mapped {
        if grid.mark_point(p[0], p[1]).is_none() {
            outside += 1;
        }
    }

    let metrics = [
        ("chessboard", Metric::Chessboard),
        ("city-block", Metric::CityBlock),
        ("Euclidean", Metric::Euclidean),
    ];
    let mut fields: Vec<(&str, DistanceField)> = Vec::new();
    for (name, m) in metrics {
        let f = distance_transform(grid.occupied(), rows, cols, m).map_err(saa)?;
        fields.push((name, f));
    }
    let euclid = fields
        .last()
        .map(|(_, f)| f.clone())
        .ok_or_else(|| saa("no Euclidean map"))?;
    let sat_cells = euclid.max_finite().unwrap_or(1.0).max(1.0);
    let danger_m = DANGER_TIME_S * run.result.speed_mps;
    let cell_area = RESOLUTION_M * RESOLUTION_M;
    let area = |f: &DistanceField| {
        f.values()
            .iter()
            .filter(|&&d| f64::from(d) * RESOLUTION_M <= danger_m)
            .count() as f64
            * cell_area
    };
    let euclid_area = area(&euclid);
    let mut stats = Vec::new();
    let mut panels = Vec::new();
    let path: Vec<(f64, f64)> = run.summary.path.iter().map(|p| (p[0], p[1])).collect();
    for (name, f) in &fields {
        let (mut sum, mut n, mut max_abs) = (0.0, 0usize, 0.0_f64);
        for (&a, &b) in f.values().iter().zip(euclid.values()) {
            if b > 0.0 && a.is_finite() && b.is_finite() {
                let d = f64::from(a - b) * RESOLUTION_M;
                sum += d;
                n += 1;
                max_abs = max_abs.max(d.abs());
            }
        }
        let a = area(f);
        stats.push(MetricStats {
            metric: (*name).to_string(),
            max_distance_m: f64::from(f.max_finite().unwrap_or(0.0)) * RESOLUTION_M,
            area_within_m2: a,
            area_ratio_to_euclidean: if euclid_area > 0.0 {
                a / euclid_area
            } else {
                0.0
            },
            mean_diff_to_euclidean_m: if n > 0 { sum / n as f64 } else { 0.0 },
            max_abs_diff_to_euclidean_m: max_abs,
        });
        // One saturation for all three, so a grey level means the same metres in each.
        let values = f.normalized(Saturation::Cells(sat_cells)).map_err(saa)?;
        panels.push(GreyPanel {
            title: format!("{name} (area ≤ {danger_m:.0} m: {:.0} m²)", a),
            rows,
            cols,
            values,
            north_m: (x0, x0 + rows as f64 * RESOLUTION_M),
            east_m: (y0, y0 + cols as f64 * RESOLUTION_M),
            line: path.clone(),
            line_label: "flight path".into(),
        });
    }
    let saturation_m = f64::from(sat_cells) * RESOLUTION_M;
    let figure = GreyMaps {
        title: format!(
            "FIG. 8 — occupancy maps of the FIG. 5 run ({} returns by eq. (5)/(6), {:.0} m cells)",
            run.mapped.len(),
            RESOLUTION_M
        ),
        panels,
        scale_label: format!(
            "normalised distance min(d / {saturation_m:.0} m, 1): 0 = obstacle (black), 1 = far away (white)"
        ),
    };
    let files = both_formats(out, "fig08-occupancy-maps", |p| {
        plot::draw_grey_maps(&figure, p)
    })?;
    Ok((
        MapsResult {
            resolution_m: RESOLUTION_M,
            rows,
            cols,
            origin_m: [x0, y0],
            mapped_points: run.mapped.len(),
            points_outside: outside,
            occupied_cells: grid.occupied_count(),
            saturation_m,
            danger_radius_m: danger_m,
            metrics: stats,
        },
        files,
    ))
}
