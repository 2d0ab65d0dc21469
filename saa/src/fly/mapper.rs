//! Online mapping: each range return becomes a world point by the paper's
//! eq. (5)/(6) at the pose of its timestamp, with the sensor's mount angles
//! and lever arm (configured on the command line, like a real installation);
//! points inside the vertical band around the flight altitude mark the
//! occupancy grid, whose exact Euclidean distance transform is kept current
//! incrementally.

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
}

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
        })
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
        self.points
            .iter()
            .map(|p| (p[0] - x).hypot(p[1] - y))
            .fold(f64::INFINITY, f64::min)
    }
}
