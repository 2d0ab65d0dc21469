//! Pictures beside the numbers: top views of flights (FIG. 6 style) and time
//! series (clearance, ranges), as SVG or PNG chosen by the file extension.
//!
//! Drawing goes through `plotters` so the same code renders both formats;
//! this module only decides what goes on the page.

mod grid_image;
mod series;
mod top_view;

pub use grid_image::{GreyMaps, GreyPanel, draw_grey_maps, equal_scale};
pub use series::{Series, Threshold, TimePlot, draw_time_plot};
pub use top_view::{
    BeamLine, Footprint, TopView, draw_top_view, footprint_of, footprint_with_mesh,
};

use std::path::Path;

/// Output format of a picture, from the file name.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    /// Scalable vector graphics.
    Svg,
    /// Portable network graphics.
    Png,
}

/// Errors drawing a picture.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    /// The extension is neither `.svg` nor `.png`.
    #[error("{path}: unknown picture format (expected a .svg or .png file name)")]
    UnknownFormat {
        /// The file name given.
        path: String,
    },
    /// The drawing backend failed (I/O, font).
    #[error("{path}: drawing failed: {message}")]
    Draw {
        /// The file being drawn.
        path: String,
        /// What the backend said.
        message: String,
    },
}

impl Format {
    /// The format a path asks for.
    pub fn of(path: &Path) -> Result<Self, PlotError> {
        match path
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase)
            .as_deref()
        {
            Some("svg") => Ok(Format::Svg),
            Some("png") => Ok(Format::Png),
            _ => Err(PlotError::UnknownFormat {
                path: path.display().to_string(),
            }),
        }
    }
}

/// Wraps a backend error with the file it concerns.
pub(crate) fn draw_err(path: &Path, e: impl std::fmt::Display) -> PlotError {
    PlotError::Draw {
        path: path.display().to_string(),
        message: e.to_string(),
    }
}
