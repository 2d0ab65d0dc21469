//! Online mapping: each range return becomes a world point by the paper's
//! eq. (5)/(6) at the pose of its timestamp, with the sensor's mount angles
//! and lever arm (configured on the command line, like a real installation);
//! points inside the vertical band around the flight altitude mark the
//! occupancy grid, whose exact Euclidean distance transform is kept current
//! incrementally.
//!
//! Unseen space is not free (issue 15): a visibility layer records the cells
//! each shot's beam has swept (free along the beam up to its return, or up to
//! [`CLEAR_RANGE_M`] for a no-target shot), and a run of returns at
//! consistent positions along a sweep is taken as a surface
//! ([`Mapper::surface_extensions`]) that goes on beyond its seen ends until a
//! beam has been seen to pass there.

use crate::distance::{DistanceError, IncrementalEdt};
use crate::grid::{GridError, OccupancyGrid, world_point_from_range};

use super::history::Pose;

/// Errors of the mapper.
#[derive(Debug, thiserror::Error)]
pub enum MapperError {
    /// The grid could not be built.
    #[error("mapper: grid")]
    Grid(#[from] GridError),
    /// The distance transform failed.
    #[error("mapper: distance transform")]
    Distance(#[from] DistanceError),
    /// No area to map (no points given).
    #[error("mapper: no mission or position to place the grid around")]
    NoExtent,
}

/// How the range finder is installed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Mount {
    /// α of eq. (5): beam elevation above body x, rad.
    pub alpha_rad: f64,
    /// β of eq. (5): beam azimuth from body x, to the right, rad.
    pub beta_rad: f64,
    /// Reference point → exit aperture, body FRD, m.
    pub lever_arm: [f64; 3],
}

impl Default for Mount {
    fn default() -> Self {
        Self {
            alpha_rad: 0.0,
            beta_rad: 0.0,
            lever_arm: [0.0; 3],
        }
    }
}

/// The world point of a range at a pose (eq. (5); eq. (6) when α = β = 0 and no
/// lever arm). Heading is the yaw, climb the pitch, bank the roll.
pub fn range_point(pose: &Pose, mount: &Mount, range_m: f64) -> [f64; 3] {
    world_point_from_range(
        pose.position,
        pose.attitude[2],
        pose.attitude[1],
        pose.attitude[0],
        mount.alpha_rad,
        mount.beta_rad,
        mount.lever_arm,
        range_m,
    )
}

/// The map: grid, its incremental exact distance transform, and the obstacle points.
pub struct Mapper {
    grid: OccupancyGrid,
    edt: IncrementalEdt,
    points: Vec<[f64; 3]>,
    mount: Mount,
    vertical_band_m: f64,
    /// Visibility layer: for each cell a beam has crossed without a return
    /// (row-major), the heading of the last such beam as [`heading_code`]; 0
    /// for a cell no beam has crossed.
    swept: Vec<u8>,
}

/// How far a no-target shot proves the beam's line free, m. ASSUMPTION: the
/// RS400's P_d 0.9 range for an effective reflectivity ρ·cos(i) = 0.05
/// (docs/beam-model.md: 84.9 m): black paint at normal incidence, or a
/// ρ = 0.2 wall met at 75° from its normal — which is how a turning beam
/// meets an oblique wall; a brighter or squarer surface is seen further.
pub const CLEAR_RANGE_M: f64 = 85.0;

/// A no-target beam clears a stretch of a surface's line only when it crosses
/// that line at least this steeply, rad (15°: incidence 75° from the normal,
/// where ρ·cos i = 0.05 for ρ = 0.2 — [`CLEAR_RANGE_M`]'s own assumption).
/// A beam along a wall at grazing incidence passes "through" it unseen.
pub const MIN_CLEARING_ANGLE_RAD: f64 = 15.0 * std::f64::consts::PI / 180.0;

/// The visibility-layer code of a cell the aircraft itself has flown through.
const FLOWN: u8 = 255;

/// A beam heading (rad) as a visibility-layer code 1..=254 (0 is "not
/// swept", [`FLOWN`] "flown through").
fn heading_code(heading: f64) -> u8 {
    let t = heading.rem_euclid(std::f64::consts::TAU) / std::f64::consts::TAU;
    1 + ((t * 253.0).round() as u8).min(253)
}

/// The heading (rad) a visibility-layer code stands for (±0.7°).
fn heading_of_code(code: u8) -> f64 {
    f64::from(code.saturating_sub(1)) / 253.0 * std::f64::consts::TAU
}

/// Consecutive returns closer than this belong to one run along a sweep, m:
/// the 2 s safety zone at the P 200's 15.3 m/s (30.6 m). Two objects closer
/// than that cannot be flown between anyway, so joining them into one
/// surface loses no gap (a row of trees 22 m apart is a wall to the
/// aircraft); at grazing incidence a sweeping beam's hits lie this far apart.
pub const RUN_GAP_M: f64 = 30.6;

/// A run shorter than this is a compact object, not a surface, m (ASSUMPTION:
/// a tower's face seen across a sweep spans at most its diameter, ≤ 10 m for
/// the towers and masts the P 200 meets).
pub const MIN_SURFACE_M: f64 = 12.0;

/// How far an extended return is taken to go on beyond its seen end, m
/// (ASSUMPTION: the walls and wire spans of the encounters are 200–500 m;
/// 150 m past the seen end covers the unseen part of such a surface from any
/// point the beam meets it, unless a beam has passed there).
pub const SURFACE_EXTENSION_M: f64 = 150.0;

/// Two mapped spots at most this far apart, with no beam having crossed the
/// line between them, are taken to be joined by an unseen surface, m.
/// ASSUMPTION: the walls and wire spans the P 200 meets are 200–500 m long,
/// and a straight approach sees such a wall at one spot (every return on the
/// track's line) and its next stretch only after a turn, as a second spot
/// up to ~250 m from the first; two separate objects further apart than this
/// leave a gap wide enough to plan through on what the beam shows later.
pub const BRIDGE_MAX_M: f64 = 250.0;

/// Mapped points closer than this are one spot for the bridges, m (the
/// planner's critical-point spacing).
const SPOT_SPACING_M: f64 = 10.0;

/// At most this many spots take part in the bridges (nearest first), so the
/// pairwise walk stays bounded on a dense map.
const MAX_SPOTS: usize = 32;

/// A surface: a run of returns along a straight line (its residual across the
/// line at most this fraction of its length).
const SURFACE_STRAIGHTNESS: f64 = 0.2;

/// Largest grid side, cells (keeps the transform cheap).
pub const MAX_CELLS_SIDE: usize = 2048;

impl Mapper {
    /// A grid covering the bounding box of `extent` (NED points) padded by
    /// `pad_m`, at `resolution_m` (coarsened if a side would exceed
    /// [`MAX_CELLS_SIDE`]).
    pub fn new(
        extent: &[[f64; 3]],
        pad_m: f64,
        resolution_m: f64,
        mount: Mount,
        vertical_band_m: f64,
    ) -> Result<Self, MapperError> {
        let finite: Vec<&[f64; 3]> = extent
            .iter()
            .filter(|p| p[0].is_finite() && p[1].is_finite())
            .collect();
        if finite.is_empty() {
            return Err(MapperError::NoExtent);
        }
        let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
        for p in &finite {
            x0 = x0.min(p[0]);
            x1 = x1.max(p[0]);
            y0 = y0.min(p[1]);
            y1 = y1.max(p[1]);
        }
        let (x0, x1, y0, y1) = (x0 - pad_m, x1 + pad_m, y0 - pad_m, y1 + pad_m);
        let mut res = resolution_m;
        let side = ((x1 - x0).max(y1 - y0) / res).ceil();
        if side > MAX_CELLS_SIDE as f64 {
            res = (x1 - x0).max(y1 - y0) / MAX_CELLS_SIDE as f64;
        }
        let rows = (((x1 - x0) / res).ceil() as usize).max(1);
        let cols = (((y1 - y0) / res).ceil() as usize).max(1);
        let grid = OccupancyGrid::new(rows, cols, res, [x0, y0])?;
        let edt = IncrementalEdt::new(grid.occupied(), rows, cols)?;
        Ok(Self {
            grid,
            edt,
            points: Vec::new(),
            mount,
            vertical_band_m,
            swept: vec![0; rows * cols],
        })
    }

    /// Records the cells the beam of a shot at `pose` crossed free: up to one
    /// cell short of its return at `range_m`, or up to [`CLEAR_RANGE_M`] for
    /// a no-target shot (`None`); only the part of the beam inside the
    /// vertical band around the vehicle counts.
    pub fn sweep(&mut self, pose: &Pose, range_m: Option<f64>) {
        let a = range_point(pose, &self.mount, 0.0);
        let b = range_point(pose, &self.mount, 1.0);
        let d = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
        if !d.iter().chain(a.iter()).all(|v| v.is_finite()) {
            return;
        }
        let res = self.grid.resolution();
        // Where the aircraft is, nothing is: its own cell and those around
        // it (the hull) are free whatever a surface's continuation says.
        let cols = self.grid.cols();
        for (dx, dy) in [(0.0, 0.0), (res, 0.0), (-res, 0.0), (0.0, res), (0.0, -res)] {
            if let Some((r, c)) = self.grid.world_to_cell(a[0] + dx, a[1] + dy)
                && let Some(v) = self.swept.get_mut(r * cols + c)
            {
                *v = FLOWN;
            }
        }
        let mut len = match range_m {
            Some(r) if r.is_finite() => r - 1.5 * res,
            Some(_) => return,
            None => CLEAR_RANGE_M,
        };
        if d[2].abs() > 1e-9 {
            len = len.min(self.vertical_band_m / d[2].abs());
        }
        let horiz = d[0].hypot(d[1]);
        if len <= 0.0 || horiz < 1e-6 {
            return;
        }
        let code = heading_code(d[1].atan2(d[0]));
        let step = 0.5 * res;
        let n = (len / step).ceil().min(1e5) as usize;
        for i in 0..=n {
            let s = (i as f64 * step).min(len);
            if let Some((r, c)) = self.grid.world_to_cell(a[0] + d[0] * s, a[1] + d[1] * s)
                && let Some(v) = self.swept.get_mut(r * cols + c)
                && *v != FLOWN
            {
                *v = code;
            }
        }
    }

    /// Whether a beam has crossed the cell of world (x, y) free (false
    /// outside the grid).
    pub fn is_swept(&self, x: f64, y: f64) -> bool {
        self.grid
            .world_to_cell(x, y)
            .and_then(|(r, c)| self.swept.get(r * self.grid.cols() + c).copied())
            .is_some_and(|v| v != 0)
    }

    /// The unseen continuations of the surfaces seen within `radius` of
    /// `here`, as points every grid cell: each run of returns (consecutive
    /// points closer than [`RUN_GAP_M`]) at least [`MIN_SURFACE_M`] long and
    /// straight is a surface; beyond each seen end it is taken to go on along
    /// its line for [`SURFACE_EXTENSION_M`], up to the first cell a beam has
    /// crossed free (or an occupied cell, or the grid's edge).
    pub fn surface_extensions(&self, here: [f64; 2], radius: f64) -> Vec<[f64; 2]> {
        let near: Vec<[f64; 2]> = self
            .points
            .iter()
            .filter(|p| (p[0] - here[0]).hypot(p[1] - here[1]) <= radius)
            .map(|p| [p[0], p[1]])
            .collect();
        let mut out = Vec::new();
        let mut start = 0;
        for i in 1..=near.len() {
            let broken = match (near.get(i), near.get(i.wrapping_sub(1))) {
                (Some(p), Some(q)) => (p[0] - q[0]).hypot(p[1] - q[1]) > RUN_GAP_M,
                _ => true,
            };
            if broken {
                if let Some(run) = near.get(start..i)
                    && let Some((a, b)) = surface_of(run)
                {
                    self.extend(a, b, &mut out);
                    self.extend(b, a, &mut out);
                }
                start = i;
            }
        }
        out
    }

    /// The unseen stretches between mapped spots within `radius` of `here`, as
    /// points every grid cell: for two spots (points merged within 10 m)
    /// farther apart than [`RUN_GAP_M`] (closer ones are one run already) and
    /// at most [`BRIDGE_MAX_M`], when no cell on the segment between them has
    /// been crossed free by a beam, the segment may be the part of one
    /// surface the beam did not see (an oblique wall met head-on shows one
    /// spot; its next stretch appears only after a turn). A plan through it
    /// is a plan through unseen space, refused like one through a surface's
    /// continuation, and such a surface goes on past both spots as a seen one
    /// does ([`SURFACE_EXTENSION_M`], until a beam crossed its line). One
    /// cell crossed steeply enough ([`MIN_CLEARING_ANGLE_RAD`]) breaks a
    /// bridge: a beam passed between the two.
    pub fn unseen_bridges(&self, here: [f64; 2], radius: f64) -> Vec<[f64; 2]> {
        let mut near: Vec<([f64; 2], f64)> = self
            .points
            .iter()
            .map(|p| ([p[0], p[1]], (p[0] - here[0]).hypot(p[1] - here[1])))
            .filter(|(_, d)| *d <= radius)
            .collect();
        near.sort_by(|a, b| a.1.total_cmp(&b.1));
        let mut spots: Vec<[f64; 2]> = Vec::new();
        for (p, _) in near {
            if spots.len() >= MAX_SPOTS {
                break;
            }
            if spots
                .iter()
                .all(|q| (p[0] - q[0]).hypot(p[1] - q[1]) > SPOT_SPACING_M)
            {
                spots.push(p);
            }
        }
        let res = self.grid.resolution();
        let mut out = Vec::new();
        let mut segment = Vec::new();
        for (i, a) in spots.iter().enumerate() {
            for b in spots.iter().skip(i + 1) {
                let len = (b[0] - a[0]).hypot(b[1] - a[1]);
                if len <= RUN_GAP_M || len > BRIDGE_MAX_M {
                    continue;
                }
                segment.clear();
                let n = (len / res).ceil() as usize;
                let crossed = (1..n).any(|k| {
                    let t = k as f64 / n as f64;
                    let (x, y) = (a[0] + (b[0] - a[0]) * t, a[1] + (b[1] - a[1]) * t);
                    // The beams that hit a spot sweep up to 1.5 cells short of
                    // it, so the cells next to either end prove nothing.
                    let inside = (t * len).min((1.0 - t) * len) > 3.0 * res;
                    match self.grid.world_to_cell(x, y) {
                        Some((r, c)) => {
                            if self.grid.is_occupied(r, c) != Some(true) {
                                segment.push([x, y]);
                            }
                            inside && self.cleared_across(r, c, b[0] - a[0], b[1] - a[1])
                        }
                        // Off the grid is outside the mission's area: not bridged.
                        None => true,
                    }
                });
                if !crossed {
                    out.extend_from_slice(&segment);
                    // A surface through both spots would go on past them too.
                    self.extend(*a, *b, &mut out);
                    self.extend(*b, *a, &mut out);
                }
            }
        }
        out
    }

    /// Whether a beam crossed cell (r, c) free at an angle from a surface along
    /// (dx, dy) wide enough to have seen that surface: at least
    /// [`MIN_CLEARING_ANGLE_RAD`]. A beam that grazed the line proves nothing
    /// about it — it would have missed a wall there too. Off the grid counts
    /// as cleared (nothing to plan there).
    fn cleared_across(&self, r: usize, c: usize, dx: f64, dy: f64) -> bool {
        match self.swept.get(r * self.grid.cols() + c).copied() {
            None => true,
            Some(0) => false,
            Some(FLOWN) => true,
            Some(code) => {
                let beam = heading_of_code(code);
                let line = dy.atan2(dx);
                // Angle between two undirected lines, in [0, π/2].
                let a = (beam - line).rem_euclid(std::f64::consts::PI);
                a.min(std::f64::consts::PI - a) >= MIN_CLEARING_ANGLE_RAD
            }
        }
    }

    /// Points beyond `to` on the line `from` → `to` until a swept or occupied cell.
    fn extend(&self, from: [f64; 2], to: [f64; 2], out: &mut Vec<[f64; 2]>) {
        let (dx, dy) = (to[0] - from[0], to[1] - from[1]);
        let n = dx.hypot(dy);
        if n < 1e-9 {
            return;
        }
        let (ux, uy) = (dx / n, dy / n);
        let res = self.grid.resolution();
        let mut s = res;
        while s <= SURFACE_EXTENSION_M {
            let (x, y) = (to[0] + ux * s, to[1] + uy * s);
            let Some((r, c)) = self.grid.world_to_cell(x, y) else {
                break;
            };
            if self.cleared_across(r, c, ux, uy) {
                break;
            }
            if self.grid.is_occupied(r, c) != Some(true) {
                out.push([x, y]);
            }
            s += res;
        }
    }

    /// The grid.
    pub fn grid(&self) -> &OccupancyGrid {
        &self.grid
    }

    /// The incremental distance transform (distances in cells).
    pub fn edt(&self) -> &IncrementalEdt {
        &self.edt
    }

    /// The mounting used.
    pub fn mount(&self) -> &Mount {
        &self.mount
    }

    /// Obstacle points mapped so far (NED).
    pub fn points(&self) -> &[[f64; 3]] {
        &self.points
    }

    /// Maps one range at `pose`: returns the world point, and whether it was
    /// marked (inside the vertical band around the vehicle and the grid).
    pub fn add_return(&mut self, pose: &Pose, range_m: f64) -> ([f64; 3], bool) {
        let p = range_point(pose, &self.mount, range_m);
        if !(p.iter().all(|v| v.is_finite()))
            || (p[2] - pose.position[2]).abs() > self.vertical_band_m
        {
            return (p, false);
        }
        let Some((r, c)) = self.grid.world_to_cell(p[0], p[1]) else {
            return (p, false);
        };
        let fresh = self.grid.is_occupied(r, c) == Some(false);
        if fresh && (self.grid.mark_cell(r, c).is_err() || self.edt.add_obstacle(r, c).is_err()) {
            return (p, false);
        }
        self.points.push(p);
        (p, true)
    }

    /// Distance from world (x, y) to the nearest mapped cell centre, metres
    /// (`None` outside the grid; infinite on an empty map).
    pub fn clearance(&self, x: f64, y: f64) -> Option<f64> {
        let (r, c) = self.grid.world_to_cell(x, y)?;
        let d = self.edt.distance(r, c)?;
        Some(if d.is_finite() {
            f64::from(d) * self.grid.resolution()
        } else {
            f64::INFINITY
        })
    }

    /// Exact minimum distance from (x, y) to the mapped points, metres (brute
    /// force over the points within `radius`; infinite if none).
    pub fn nearest_point_distance(&self, x: f64, y: f64) -> f64 {
        // Squared distances, one root at the end: this runs for every sample
        // of every candidate plan, and libm's hypot was a third of it.
        self.points
            .iter()
            .map(|p| (p[0] - x).powi(2) + (p[1] - y).powi(2))
            .fold(f64::INFINITY, f64::min)
            .sqrt()
    }
}

/// The seen ends of a run of points if it is a straight surface: at least
/// [`MIN_SURFACE_M`] between its extreme projections on its principal axis,
/// and an RMS distance from that axis at most [`SURFACE_STRAIGHTNESS`] of it.
pub fn surface_of(run: &[[f64; 2]]) -> Option<([f64; 2], [f64; 2])> {
    if run.len() < 3 {
        return None;
    }
    let n = run.len() as f64;
    let (mx, my) = run
        .iter()
        .fold((0.0, 0.0), |a, p| (a.0 + p[0] / n, a.1 + p[1] / n));
    let (mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0);
    for p in run {
        let (x, y) = (p[0] - mx, p[1] - my);
        sxx += x * x / n;
        sxy += x * y / n;
        syy += y * y / n;
    }
    // Principal axis of the 2 × 2 covariance.
    let theta = 0.5 * (2.0 * sxy).atan2(sxx - syy);
    let (ux, uy) = (theta.cos(), theta.sin());
    let (mut lo, mut hi, mut across) = (f64::INFINITY, f64::NEG_INFINITY, 0.0);
    for p in run {
        let (x, y) = (p[0] - mx, p[1] - my);
        let t = x * ux + y * uy;
        lo = lo.min(t);
        hi = hi.max(t);
        across += (x * uy - y * ux).powi(2) / n;
    }
    let len = hi - lo;
    (len >= MIN_SURFACE_M && across.sqrt() <= SURFACE_STRAIGHTNESS * len)
        .then_some(([mx + ux * lo, my + uy * lo], [mx + ux * hi, my + uy * hi]))
}
