//! Occupancy grid (paper §4.1.1): a rows × cols raster of occupied/free cells
//! over the NED ground plane, the world ↔ cell mapping, and the paper's
//! eq. (5)/(6) turning a laser range into a world point.
//!
//! # Conventions
//!
//! World frame: NED, x north, y east, z down, metres (as the bench and the
//! paper's eq. (1)). The grid lies in the x–y plane; z is ignored when marking.
//!
//! The grid is laid out **like an image of a north-up map**: row 0 is the
//! northern edge, rows grow southward; column 0 is the western edge, columns
//! grow eastward. `origin` is the world (x, y) of the grid's **south-west
//! corner**, so with `x_max = origin[0] + rows · resolution`:
//!
//! ```text
//! row = floor((x_max − x) / resolution)      col = floor((y − origin[1]) / resolution)
//! ```
//!
//! The grid covers x ∈ (origin[0], x_max] and y ∈ [origin[1], origin[1] + cols · resolution).
//! Cell (row, col) has its centre at
//! `x = x_max − (row + ½)·res`, `y = origin[1] + (col + ½)·res`.
//! The occupied mask is stored row-major (`index = row · cols + col`), the
//! layout the distance transforms and A* take.

use thiserror::Error;

/// Largest number of rows or columns of a grid; keeps squared cell distances
/// inside `u32` for the exact Euclidean transform.
pub const MAX_SIDE: usize = 32_768;

/// Errors building or addressing an occupancy grid.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum GridError {
    /// The resolution is not a finite positive number.
    #[error("occupancy grid: resolution must be finite and > 0 m/cell, got {0}")]
    BadResolution(f64),
    /// The origin is not finite.
    #[error("occupancy grid: origin must be finite, got ({0}, {1})")]
    BadOrigin(f64, f64),
    /// A side is larger than [`MAX_SIDE`].
    #[error("occupancy grid: {rows} × {cols} exceeds the largest side of {MAX_SIDE} cells")]
    TooLarge {
        /// Requested rows.
        rows: usize,
        /// Requested columns.
        cols: usize,
    },
    /// A mask's length does not equal rows × cols.
    #[error("occupancy grid: mask has {len} cells, expected {rows} × {cols}")]
    ShapeMismatch {
        /// Mask length.
        len: usize,
        /// Rows.
        rows: usize,
        /// Columns.
        cols: usize,
    },
    /// A cell index lies outside the grid.
    #[error("occupancy grid: cell ({row}, {col}) is outside the {rows} × {cols} grid")]
    OutOfBounds {
        /// Row asked for.
        row: usize,
        /// Column asked for.
        col: usize,
        /// Rows of the grid.
        rows: usize,
        /// Columns of the grid.
        cols: usize,
    },
}

/// A rows × cols occupancy grid over the NED ground plane (see the module docs
/// for the layout).
#[derive(Debug, Clone, PartialEq)]
pub struct OccupancyGrid {
    rows: usize,
    cols: usize,
    resolution: f64,
    origin: [f64; 2],
    occupied: Vec<bool>,
}

impl OccupancyGrid {
    /// An all-free grid; `origin` is the world (x, y) of the south-west corner.
    pub fn new(
        rows: usize,
        cols: usize,
        resolution_m: f64,
        origin: [f64; 2],
    ) -> Result<Self, GridError> {
        Self::check(rows, cols, resolution_m, origin)?;
        Ok(Self {
            rows,
            cols,
            resolution: resolution_m,
            origin,
            occupied: vec![false; rows * cols],
        })
    }

    /// A grid from a row-major occupied mask, 1 m/cell, south-west corner at (0, 0).
    pub fn from_mask(rows: usize, cols: usize, occupied: Vec<bool>) -> Result<Self, GridError> {
        Self::check(rows, cols, 1.0, [0.0, 0.0])?;
        if occupied.len() != rows * cols {
            return Err(GridError::ShapeMismatch {
                len: occupied.len(),
                rows,
                cols,
            });
        }
        Ok(Self {
            rows,
            cols,
            resolution: 1.0,
            origin: [0.0, 0.0],
            occupied,
        })
    }

    /// The same cells placed at another resolution and origin.
    pub fn with_placement(
        mut self,
        resolution_m: f64,
        origin: [f64; 2],
    ) -> Result<Self, GridError> {
        Self::check(self.rows, self.cols, resolution_m, origin)?;
        self.resolution = resolution_m;
        self.origin = origin;
        Ok(self)
    }

    fn check(
        rows: usize,
        cols: usize,
        resolution_m: f64,
        origin: [f64; 2],
    ) -> Result<(), GridError> {
        if !(resolution_m.is_finite() && resolution_m > 0.0) {
            return Err(GridError::BadResolution(resolution_m));
        }
        if !(origin[0].is_finite() && origin[1].is_finite()) {
            return Err(GridError::BadOrigin(origin[0], origin[1]));
        }
        if rows > MAX_SIDE || cols > MAX_SIDE {
            return Err(GridError::TooLarge { rows, cols });
        }
        Ok(())
    }

    /// Number of rows (north → south).
    pub fn rows(&self) -> usize {
        self.rows
    }

    /// Number of columns (west → east).
    pub fn cols(&self) -> usize {
        self.cols
    }

    /// Cell size, metres.
    pub fn resolution(&self) -> f64 {
        self.resolution
    }

    /// World (x, y) of the south-west corner, metres.
    pub fn origin(&self) -> [f64; 2] {
        self.origin
    }

    /// The occupied mask, row-major (`row · cols + col`).
    pub fn occupied(&self) -> &[bool] {
        &self.occupied
    }

    /// Number of occupied cells.
    pub fn occupied_count(&self) -> usize {
        self.occupied.iter().filter(|&&o| o).count()
    }

    /// Row-major index of a cell, `None` outside the grid.
    pub fn index(&self, row: usize, col: usize) -> Option<usize> {
        (row < self.rows && col < self.cols).then(|| row * self.cols + col)
    }

    /// Whether a cell is occupied (`None` outside the grid).
    pub fn is_occupied(&self, row: usize, col: usize) -> Option<bool> {
        self.index(row, col)
            .and_then(|i| self.occupied.get(i).copied())
    }

    /// The cell holding world point (x north, y east), `None` outside the grid or for NaN.
    pub fn world_to_cell(&self, x: f64, y: f64) -> Option<(usize, usize)> {
        let x_max = self.origin[0] + self.rows as f64 * self.resolution;
        let r = ((x_max - x) / self.resolution).floor();
        let c = ((y - self.origin[1]) / self.resolution).floor();
        // The negated comparisons also reject NaN.
        if !(r >= 0.0 && r < self.rows as f64 && c >= 0.0 && c < self.cols as f64) {
            return None;
        }
        Some((r as usize, c as usize))
    }

    /// World (x, y) of a cell's centre, `None` outside the grid.
    pub fn cell_center(&self, row: usize, col: usize) -> Option<[f64; 2]> {
        self.index(row, col)?;
        let x_max = self.origin[0] + self.rows as f64 * self.resolution;
        Some([
            x_max - (row as f64 + 0.5) * self.resolution,
            self.origin[1] + (col as f64 + 0.5) * self.resolution,
        ])
    }

    /// Marks the cell holding a world point occupied; returns the cell, `None`
    /// (and no change) when the point lies outside the grid.
    pub fn mark_point(&mut self, x: f64, y: f64) -> Option<(usize, usize)> {
        let (r, c) = self.world_to_cell(x, y)?;
        self.mark_cell(r, c).ok()?;
        Some((r, c))
    }

    /// Marks a cell occupied.
    pub fn mark_cell(&mut self, row: usize, col: usize) -> Result<(), GridError> {
        let (rows, cols) = (self.rows, self.cols);
        let cell = self
            .index(row, col)
            .and_then(|i| self.occupied.get_mut(i))
            .ok_or(GridError::OutOfBounds {
                row,
                col,
                rows,
                cols,
            })?;
        *cell = true;
        Ok(())
    }

    /// Clears a cell (marks it free).
    pub fn clear_cell(&mut self, row: usize, col: usize) -> Result<(), GridError> {
        let (rows, cols) = (self.rows, self.cols);
        let cell = self
            .index(row, col)
            .and_then(|i| self.occupied.get_mut(i))
            .ok_or(GridError::OutOfBounds {
                row,
                col,
                rows,
                cols,
            })?;
        *cell = false;
        Ok(())
    }
}

/// Rotation matrix M_gk (row-major) from the body/kinematic frame (x forward,
/// y right, z down) to the earth frame (NED) for heading χ, climb γ and bank φ:
/// the aerospace Z-Y-X sequence, M = R_z(χ) · R_y(γ) · R_x(φ).
pub fn body_to_earth(heading_rad: f64, climb_rad: f64, bank_rad: f64) -> [[f64; 3]; 3] {
    let (sc, cc) = heading_rad.sin_cos();
    let (sg, cg) = climb_rad.sin_cos();
    let (sp, cp) = bank_rad.sin_cos();
    [
        [cc * cg, cc * sg * sp - sc * cp, cc * sg * cp + sc * sp],
        [sc * cg, sc * sg * sp + cc * cp, sc * sg * cp - cc * sp],
        [-sg, cg * sp, cg * cp],
    ]
}

fn mul(m: &[[f64; 3]; 3], v: [f64; 3]) -> [f64; 3] {
    [
        m[0][0] * v[0] + m[0][1] * v[1] + m[0][2] * v[2],
        m[1][0] * v[0] + m[1][1] * v[1] + m[1][2] * v[2],
        m[2][0] * v[0] + m[2][1] * v[1] + m[2][2] * v[2],
    ]
}

/// World (NED) point hit by a range measurement, the paper's eq. (5):
/// `position + M_gk · (lever_arm_body + D · (cos α cos β, cos α sin β, −sin α))`.
///
/// α (`mount_alpha_rad`) tilts the beam up (positive = above the nose, −z in
/// the body frame), β (`mount_beta_rad`) to the right. With α = β = 0, zero
/// bank and zero lever arm this is eq. (6): `D · (cos γ cos χ, cos γ sin χ, −sin γ)`
/// from the aircraft's position.
#[allow(clippy::too_many_arguments)] // the paper's eq. (5) has exactly these inputs
pub fn world_point_from_range(
    position: [f64; 3],
    heading_rad: f64,
    climb_rad: f64,
    bank_rad: f64,
    mount_alpha_rad: f64,
    mount_beta_rad: f64,
    lever_arm_body: [f64; 3],
    range_m: f64,
) -> [f64; 3] {
    let (sa, ca) = mount_alpha_rad.sin_cos();
    let (sb, cb) = mount_beta_rad.sin_cos();
    let body = [
        lever_arm_body[0] + range_m * ca * cb,
        lever_arm_body[1] + range_m * ca * sb,
        lever_arm_body[2] - range_m * sa,
    ];
    let m = body_to_earth(heading_rad, climb_rad, bank_rad);
    let d = mul(&m, body);
    [position[0] + d[0], position[1] + d[1], position[2] + d[2]]
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: [f64; 3], b: [f64; 3]) -> bool {
        a.iter().zip(b.iter()).all(|(x, y)| (x - y).abs() < 1e-9)
    }

    #[test]
    fn cell_mapping_is_north_up() {
        let g = OccupancyGrid::new(10, 20, 2.0, [100.0, -50.0]).expect("grid");
        // x_max = 120: the northern edge is row 0.
        assert_eq!(g.world_to_cell(119.9, -49.9), Some((0, 0)));
        assert_eq!(g.world_to_cell(100.1, -10.1), Some((9, 19)));
        assert_eq!(
            g.world_to_cell(100.0, 0.0),
            None,
            "south edge x = x_min is outside"
        );
        assert_eq!(g.world_to_cell(110.0, -10.0), None, "east edge is outside");
        assert_eq!(g.world_to_cell(f64::NAN, 0.0), None);
        assert_eq!(g.cell_center(0, 0), Some([119.0, -49.0]));
        assert_eq!(g.cell_center(9, 19), Some([101.0, -11.0]));
        assert_eq!(g.cell_center(10, 0), None);
    }

    #[test]
    fn cell_center_round_trips() {
        let g = OccupancyGrid::new(7, 9, 0.5, [-3.0, 4.0]).expect("grid");
        for r in 0..7 {
            for c in 0..9 {
                let [x, y] = g.cell_center(r, c).expect("inside");
                assert_eq!(g.world_to_cell(x, y), Some((r, c)));
            }
        }
    }

    #[test]
    fn mark_point_sets_the_right_cell() {
        let mut g = OccupancyGrid::new(4, 4, 1.0, [0.0, 0.0]).expect("grid");
        assert_eq!(g.mark_point(3.5, 0.5), Some((0, 0)));
        assert_eq!(g.mark_point(0.5, 3.5), Some((3, 3)));
        assert_eq!(g.mark_point(9.0, 0.0), None);
        assert_eq!(g.occupied_count(), 2);
        assert_eq!(g.is_occupied(0, 0), Some(true));
        assert_eq!(g.is_occupied(3, 3), Some(true));
        assert_eq!(g.is_occupied(1, 1), Some(false));
        assert!(g.occupied()[15]);
        assert!(g.mark_cell(4, 0).is_err());
    }

    #[test]
    fn bad_placement_is_refused() {
        assert!(OccupancyGrid::new(2, 2, 0.0, [0.0, 0.0]).is_err());
        assert!(OccupancyGrid::new(2, 2, f64::NAN, [0.0, 0.0]).is_err());
        assert!(OccupancyGrid::new(2, 2, 1.0, [f64::INFINITY, 0.0]).is_err());
        assert!(OccupancyGrid::new(MAX_SIDE + 1, 2, 1.0, [0.0, 0.0]).is_err());
        assert!(OccupancyGrid::from_mask(2, 2, vec![false; 3]).is_err());
    }

    #[test]
    fn eq6_straight_ahead() {
        // α = β = 0: D (cos γ cos χ, cos γ sin χ, −sin γ) from the position.
        let (chi, gamma, d) = (30f64.to_radians(), 10f64.to_radians(), 100.0);
        let p = world_point_from_range([150.0, 10.0, 5.0], chi, gamma, 0.0, 0.0, 0.0, [0.0; 3], d);
        let want = [
            150.0 + d * gamma.cos() * chi.cos(),
            10.0 + d * gamma.cos() * chi.sin(),
            5.0 - d * gamma.sin(),
        ];
        assert!(close(p, want), "{p:?} vs {want:?}");
        // Bank does not move a beam along the roll axis.
        let banked =
            world_point_from_range([150.0, 10.0, 5.0], chi, gamma, 0.7, 0.0, 0.0, [0.0; 3], d);
        assert!(close(banked, want));
    }

    #[test]
    fn eq5_mount_angles_by_hand() {
        // Heading east, level: body x = east, body y = south, body z = down.
        let east = 90f64.to_radians();
        // β = 90°: beam to the right wing → south.
        let p = world_point_from_range(
            [0.0; 3],
            east,
            0.0,
            0.0,
            0.0,
            90f64.to_radians(),
            [0.0; 3],
            10.0,
        );
        assert!(close(p, [-10.0, 0.0, 0.0]), "{p:?}");
        // α = 30° up, heading north: 10·(cos30, 0, −sin30) = (8.660…, 0, −5).
        let p = world_point_from_range(
            [0.0; 3],
            0.0,
            0.0,
            0.0,
            30f64.to_radians(),
            0.0,
            [0.0; 3],
            10.0,
        );
        assert!(close(p, [10.0 * 3f64.sqrt() / 2.0, 0.0, -5.0]), "{p:?}");
        // Bank 90° right, heading north: body y (right wing) points down, so a
        // beam mounted at β = 90° goes straight down.
        let p = world_point_from_range(
            [1.0, 2.0, -50.0],
            0.0,
            0.0,
            90f64.to_radians(),
            0.0,
            90f64.to_radians(),
            [0.0; 3],
            20.0,
        );
        assert!(close(p, [1.0, 2.0, -30.0]), "{p:?}");
        // Lever arm 1 m forward, 0.5 m right, heading east: +1 east, +0.5 south.
        let p = world_point_from_range([0.0; 3], east, 0.0, 0.0, 0.0, 0.0, [1.0, 0.5, 0.0], 0.0);
        assert!(close(p, [-0.5, 1.0, 0.0]), "{p:?}");
    }

    #[test]
    fn rotation_is_orthonormal() {
        let m = body_to_earth(0.3, -0.2, 1.1);
        for i in 0..3 {
            for j in 0..3 {
                let dot: f64 = (0..3).map(|k| m[k][i] * m[k][j]).sum();
                let want = if i == j { 1.0 } else { 0.0 };
                assert!((dot - want).abs() < 1e-12);
            }
        }
    }
}
