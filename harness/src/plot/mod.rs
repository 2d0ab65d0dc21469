//! Pictures beside the numbers: top views of flights (FIG. 6 style) and time
//! series (clearance, ranges), as SVG or PNG chosen by the file extension.
//!
//! Drawing goes through `plotters` so the same code renders both formats;
//! this module only decides what goes on the page.

mod campaign;
mod detection;
mod grid_image;
mod series;
mod top_view;

pub use campaign::{draw_heat_map, draw_pass_rate};
pub use detection::{DetectionCurve, DetectionPlot, draw_detection_plot};
pub use grid_image::{GreyMaps, GreyPanel, draw_grey_maps, equal_scale};
pub use series::{Series, Threshold, TimePlot, draw_time_plot};
pub use top_view::{
    BeamLine, Footprint, TopView, beam_line, draw_top_view, footprint_of, footprint_with_mesh,
    open_loop_top_view, scene_footprints,
};

use std::path::Path;

use plotters::coord::{CoordTranslate, Shift};
use plotters::prelude::{
    BLACK, BitMapBackend, ChartContext, Color, DrawingArea, DrawingBackend, IntoDrawingArea,
    RGBColor, SVGBackend, SeriesLabelPosition, WHITE,
};

/// Line colours of the multi-series charts (time plots, detection curves), in
/// order: matplotlib's first five, distinguishable in print and for most colour
/// vision deficiencies.
pub(crate) const PALETTE: [RGBColor; 5] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
];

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

/// A picture that draws itself on any plotters backend, so one drawing serves SVG and PNG.
pub(crate) trait Picture {
    /// Draws on `root` (already white); `path` names the file in errors, `format` is
    /// the one being written (for choices a format needs, such as grey levels).
    fn render<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
        path: &Path,
        format: Format,
    ) -> Result<(), PlotError>;
}

/// Draws `picture` on a white `size` (pixels) canvas to `path`, SVG or PNG by its extension.
/// The picture is drawn under a temporary name and renamed into place
/// ([`crate::output::write_atomic_with`]): a file under `path` is always a whole picture.
pub(crate) fn draw_picture(
    picture: &impl Picture,
    path: &Path,
    size: (u32, u32),
) -> Result<(), PlotError> {
    let format = Format::of(path)?;
    crate::output::write_atomic_with(
        path,
        // Errors name `path`, the file the caller asked for, not the temporary one.
        |tmp| match format {
            Format::Svg => paint(picture, SVGBackend::new(tmp, size), path, format),
            Format::Png => png_file(tmp, size, path, |b| paint(picture, b, path, format)),
        },
        |e| draw_err(path, skybench::error_chain(&e)),
    )
}

/// Draws with `draw` on an in-memory RGB canvas of `size` (pixels) and writes it to
/// `file` as PNG; `path` names the picture in errors.
///
/// The workspace's `image` encodes it: plotters' own PNG writer (its
/// `bitmap_encoder` feature) would build a second, older `image` with its own PNG
/// crate, half a minute of every clean build for the same bytes.
pub(crate) fn png_file(
    file: &Path,
    size: (u32, u32),
    path: &Path,
    draw: impl FnOnce(BitMapBackend<'_>) -> Result<(), PlotError>,
) -> Result<(), PlotError> {
    let (w, h) = size;
    let mut canvas = vec![0u8; w as usize * h as usize * 3];
    draw(BitMapBackend::with_buffer(&mut canvas, size))?;
    image::save_buffer_with_format(
        file,
        &canvas,
        w,
        h,
        image::ExtendedColorType::Rgb8,
        image::ImageFormat::Png,
    )
    .map_err(|e| draw_err(path, e))
}

fn paint<DB: DrawingBackend>(
    picture: &impl Picture,
    backend: DB,
    path: &Path,
    format: Format,
) -> Result<(), PlotError> {
    let root = backend.into_drawing_area();
    root.fill(&WHITE).map_err(|e| draw_err(path, e))?;
    picture.render(&root, path, format)?;
    // Presenting reports the write error that dropping the backend would swallow.
    root.present().map_err(|e| draw_err(path, e))
}

/// Draws the legend of `chart` at `position`: framed, on translucent white.
pub(crate) fn draw_legend<'a, DB: DrawingBackend + 'a, CT: CoordTranslate>(
    chart: &mut ChartContext<'a, DB, CT>,
    position: SeriesLabelPosition,
    path: &Path,
) -> Result<(), PlotError> {
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .position(position)
        .draw()
        .map_err(|e| draw_err(path, e))
}

/// Wraps a backend error with the file it concerns.
pub(crate) fn draw_err(path: &Path, e: impl std::fmt::Display) -> PlotError {
    PlotError::Draw {
        path: path.display().to_string(),
        message: e.to_string(),
    }
}
