//! Grey-level raster maps (the paper's FIG. 8 occupancy maps): one or more
//! panels side by side, each a north-up map at equal scale with a red line
//! drawn over it, and a shared 0 (black) … 1 (white) colour bar.

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;

use super::{Format, Picture, PlotError, draw_err, draw_legend, draw_picture};

/// Grey levels the PNG raster is quantised to.
const PNG_LEVELS: f32 = 64.0;
/// Grey levels of the SVG raster: neighbouring cells of one level merge into
/// one rectangle, and fewer levels (iso-distance bands) keep the file small.
const SVG_LEVELS: f32 = 20.0;

/// One grey-level map.
#[derive(Debug, Clone, Default)]
pub struct GreyPanel {
    /// Title above the panel.
    pub title: String,
    /// Rows of the raster (row 0 is the northern edge).
    pub rows: usize,
    /// Columns of the raster (column 0 is the western edge).
    pub cols: usize,
    /// Row-major values in 0–1 (0 black, 1 white); NaN is drawn white.
    pub values: Vec<f32>,
    /// World north extent (south edge, north edge), metres.
    pub north_m: (f64, f64),
    /// World east extent (west edge, east edge), metres.
    pub east_m: (f64, f64),
    /// A line drawn in red over the map (north, east), e.g. the flight path.
    pub line: Vec<(f64, f64)>,
    /// Legend text of the red line.
    pub line_label: String,
}

/// A figure of grey-level panels with a common colour bar.
#[derive(Debug, Clone, Default)]
pub struct GreyMaps {
    /// Figure title.
    pub title: String,
    /// The panels, left to right.
    pub panels: Vec<GreyPanel>,
    /// Text under the colour bar (what 0 and 1 mean).
    pub scale_label: String,
}

/// Draws the figure to `path` (`.svg` or `.png`).
pub fn draw_grey_maps(maps: &GreyMaps, path: &Path) -> Result<(), PlotError> {
    let n = maps.panels.len().max(1) as u32;
    draw_picture(maps, path, (n * 560, 700))
}

impl Picture for GreyMaps {
    fn render<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
        path: &Path,
        format: Format,
    ) -> Result<(), PlotError> {
        let levels = match format {
            Format::Svg => SVG_LEVELS,
            Format::Png => PNG_LEVELS,
        };
        render(self, root, path, levels)
    }
}

/// Widens the narrower of two ranges so that one unit spans as many pixels on
/// both axes of a `px` = (width, height) plotting area.
pub fn equal_scale(x: (f64, f64), y: (f64, f64), px: (u32, u32)) -> ((f64, f64), (f64, f64)) {
    let (w, h) = (f64::from(px.0.max(1)), f64::from(px.1.max(1)));
    let (sx, sy) = ((x.1 - x.0).max(1e-9), (y.1 - y.0).max(1e-9));
    let aspect = w / h;
    if sx / sy < aspect {
        let grow = (sy * aspect - sx) / 2.0;
        ((x.0 - grow, x.1 + grow), y)
    } else {
        let grow = (sx / aspect - sy) / 2.0;
        (x, (y.0 - grow, y.1 + grow))
    }
}

fn grey(v: f32, levels: f32) -> RGBColor {
    let v = if v.is_finite() {
        v.clamp(0.0, 1.0)
    } else {
        1.0
    };
    let g = ((v * levels).round() / levels * 255.0).round() as u8;
    RGBColor(g, g, g)
}

fn render<DB: DrawingBackend>(
    maps: &GreyMaps,
    root: &DrawingArea<DB, Shift>,
    path: &Path,
    levels: f32,
) -> Result<(), PlotError> {
    let e = |x| draw_err(path, x);
    let root = root.titled(&maps.title, ("sans-serif", 24)).map_err(e)?;
    let (_, h) = root.dim_in_pixel();
    let (maps_area, bar_area) = root.split_vertically(h.saturating_sub(80));
    let panels = maps_area.split_evenly((1, maps.panels.len().max(1)));
    for (panel, area) in maps.panels.iter().zip(panels.iter()) {
        draw_panel(panel, area, path, levels)?;
    }
    draw_bar(maps, &bar_area, path, levels)
}

fn draw_panel<DB: DrawingBackend>(
    p: &GreyPanel,
    area: &DrawingArea<DB, Shift>,
    path: &Path,
    levels: f32,
) -> Result<(), PlotError> {
    let e = |x| draw_err(path, x);
    let build = |x: (f64, f64), y: (f64, f64)| {
        ChartBuilder::on(area)
            .caption(&p.title, ("sans-serif", 17))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(55)
            .build_cartesian_2d(x.0..x.1, y.0..y.1)
    };
    // Measure the plotting area first, then widen the ranges to equal scale.
    let probe = build(p.east_m, p.north_m).map_err(e)?;
    let (x, y) = equal_scale(p.east_m, p.north_m, probe.plotting_area().dim_in_pixel());
    drop(probe);
    let mut chart = build(x, y).map_err(e)?;
    chart
        .configure_mesh()
        .x_desc("y east [m]")
        .y_desc("x north [m]")
        .disable_mesh()
        .draw()
        .map_err(e)?;
    let rows = p.rows.max(1);
    let cols = p.cols.max(1);
    let dn = (p.north_m.1 - p.north_m.0) / rows as f64;
    let de = (p.east_m.1 - p.east_m.0) / cols as f64;
    let mut rects = Vec::new();
    for (r, row) in p.values.chunks(cols).enumerate().take(rows) {
        let top = p.north_m.1 - r as f64 * dn;
        let bottom = top - dn;
        let mut c0 = 0;
        while c0 < row.len() {
            let colour = grey(row.get(c0).copied().unwrap_or(f32::NAN), levels);
            let mut c1 = c0 + 1;
            while c1 < row.len() && grey(row.get(c1).copied().unwrap_or(f32::NAN), levels) == colour
            {
                c1 += 1;
            }
            let left = p.east_m.0 + c0 as f64 * de;
            let right = p.east_m.0 + c1 as f64 * de;
            rects.push(Rectangle::new(
                [(left, top), (right, bottom)],
                colour.filled(),
            ));
            c0 = c1;
        }
    }
    chart.draw_series(rects).map_err(e)?;
    // The raster's frame, so white areas at the edge stay visible.
    chart
        .draw_series(std::iter::once(Rectangle::new(
            [(p.east_m.0, p.north_m.1), (p.east_m.1, p.north_m.0)],
            RGBColor(90, 90, 90).stroke_width(1),
        )))
        .map_err(e)?;
    if !p.line.is_empty() {
        let pts: Vec<(f64, f64)> = p.line.iter().map(|(n, ea)| (*ea, *n)).collect();
        chart
            .draw_series(std::iter::once(PathElement::new(pts, RED.stroke_width(2))))
            .map_err(e)?
            .label(&p.line_label)
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], RED.stroke_width(2)));
        draw_legend(&mut chart, SeriesLabelPosition::UpperLeft, path)?;
    }
    Ok(())
}

fn draw_bar<DB: DrawingBackend>(
    maps: &GreyMaps,
    area: &DrawingArea<DB, Shift>,
    path: &Path,
    levels: f32,
) -> Result<(), PlotError> {
    let e = |x| draw_err(path, x);
    let (w, _) = area.dim_in_pixel();
    let side = (w / 4) as i32;
    let mut chart = ChartBuilder::on(area)
        .margin_left(side)
        .margin_right(side)
        .margin_top(4)
        .x_label_area_size(45)
        .build_cartesian_2d(0.0..1.0_f64, 0.0..1.0_f64)
        .map_err(e)?;
    chart
        .configure_mesh()
        .disable_mesh()
        .disable_y_axis()
        .x_labels(6)
        .x_label_style(("sans-serif", 14))
        .axis_desc_style(("sans-serif", 15))
        .x_desc(&maps.scale_label)
        .draw()
        .map_err(e)?;
    let steps = 100;
    chart
        .draw_series((0..steps).map(|i| {
            let a = i as f64 / steps as f64;
            let b = (i + 1) as f64 / steps as f64;
            Rectangle::new([(a, 0.0), (b, 1.0)], grey(a as f32, levels).filled())
        }))
        .map_err(e)?;
    chart
        .draw_series(std::iter::once(Rectangle::new(
            [(0.0, 0.0), (1.0, 1.0)],
            BLACK.stroke_width(1),
        )))
        .map_err(e)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn equal_scale_widens_the_narrow_axis() {
        let (x, y) = equal_scale((0.0, 100.0), (0.0, 10.0), (200, 100));
        assert_eq!(x, (0.0, 100.0));
        assert!(((y.1 - y.0) - 50.0).abs() < 1e-9 && y.0 < 0.0);
        let (x, y) = equal_scale((0.0, 10.0), (0.0, 100.0), (200, 100));
        assert_eq!(y, (0.0, 100.0));
        assert!(((x.1 - x.0) - 200.0).abs() < 1e-9);
    }

    #[test]
    fn grey_levels_clamp_and_nan_is_white() {
        assert_eq!(grey(-1.0, PNG_LEVELS), RGBColor(0, 0, 0));
        assert_eq!(grey(2.0, PNG_LEVELS), RGBColor(255, 255, 255));
        assert_eq!(grey(f32::NAN, SVG_LEVELS), RGBColor(255, 255, 255));
        // Two levels: everything below ¼ is black.
        assert_eq!(grey(0.2, 2.0), RGBColor(0, 0, 0));
    }
}
