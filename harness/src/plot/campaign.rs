//! Campaign pictures: P(pass) against one parameter with its Wilson 95 % band, and
//! P(pass) over two parameters as a heat map (`campaign::stats`).

use std::path::Path;

use plotters::coord::Shift;
use plotters::element::DashedPathElement;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::{Format, PALETTE, Picture, PlotError, draw_err, draw_legend, draw_picture};
use crate::campaign::stats::{BinStats, PairStats, ParamStats};

/// Draws P(pass) of each bin of `stats` against the parameter to `path` (`.svg` or
/// `.png`): points and line with the Wilson 95 % band shaded, the feasible-only P(pass)
/// (sensor-limited failures left out) dashed beside it, and each bin's run count in a
/// row above it. Numeric bins sit at their value or centre; other bins (texts)
/// one per slot, in order. A bin without a judged run leaves a gap.
pub fn draw_pass_rate(stats: &ParamStats, path: &Path, title: &str) -> Result<(), PlotError> {
    draw_picture(&PassRate { stats, title }, path, (900, 520))
}

/// Draws the cells of `pair` coloured by P(pass) to `path` (`.svg` or `.png`): a
/// colour-blind-safe red–yellow–blue ramp (ColorBrewer RdYlBu, red = 0, blue = 1), grey
/// for a cell without a judged run, each cell labelled passed/runs; the tick labels are
/// the bin labels of `x_axis` and `y_axis` (the parameters the pair crosses).
pub fn draw_heat_map(
    pair: &PairStats,
    x_axis: &ParamStats,
    y_axis: &ParamStats,
    path: &Path,
    title: &str,
) -> Result<(), PlotError> {
    let nx = pair.cells.iter().map(Vec::len).max().unwrap_or(0);
    let ny = pair.cells.len();
    // Cells of at least about 70 × 45 pixels, within a page-sized picture.
    let w = (260 + 70 * nx as u32).clamp(640, 1800);
    let h = (200 + 45 * ny as u32).clamp(420, 1400);
    let map = HeatMap {
        pair,
        x_axis,
        y_axis,
        title,
    };
    draw_picture(&map, path, (w, h))
}

/// "name [unit]", or the name alone.
fn axis_name(name: &str, unit: &str) -> String {
    if unit.is_empty() {
        name.to_string()
    } else {
        format!("{name} [{unit}]")
    }
}

/// A numeric tick without the float noise of its computation (`0.30000000000000004`).
fn tick_number(v: f64) -> String {
    let s = format!("{v:.6}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" { "0".into() } else { s.into() }
}

/// The label of slot `v` of a categorical axis (slots at 0, 1, …), empty between them.
fn slot_label(labels: &[String], v: f64) -> String {
    let slot = v.round();
    if (v - slot).abs() > 1e-6 || slot < 0.0 {
        return String::new();
    }
    labels.get(slot as usize).cloned().unwrap_or_default()
}

struct PassRate<'a> {
    stats: &'a ParamStats,
    title: &'a str,
}

/// Where each bin sits on the x axis: numeric (the value, or the centre of a range)
/// when every bin has finite ends, else its slot.
fn bin_positions(bins: &[BinStats]) -> (Vec<f64>, bool) {
    let ends = |b: &BinStats| match (b.lo, b.hi) {
        (Some(lo), Some(hi)) if lo.is_finite() && hi.is_finite() => Some((lo, hi)),
        _ => None,
    };
    let numeric: Option<Vec<f64>> = bins
        .iter()
        .map(|b| ends(b).map(|(lo, hi)| 0.5 * (lo + hi)))
        .collect();
    match numeric {
        Some(xs) if !xs.is_empty() => (xs, true),
        _ => ((0..bins.len()).map(|i| i as f64).collect(), false),
    }
}

/// Runs of consecutive points (in x order) where `value` is defined, each point as
/// (x, value, bin index); a bin without a value ends a run.
fn segments(
    order: &[usize],
    xs: &[f64],
    value: impl Fn(usize) -> Option<f64>,
) -> Vec<Vec<(f64, f64, usize)>> {
    let mut out: Vec<Vec<(f64, f64, usize)>> = vec![Vec::new()];
    for &i in order {
        match value(i).filter(|v| v.is_finite()) {
            Some(v) => {
                if let Some(seg) = out.last_mut() {
                    seg.push((xs[i], v.clamp(0.0, 1.0), i));
                }
            }
            None if out.last().is_some_and(|s| !s.is_empty()) => out.push(Vec::new()),
            None => {}
        }
    }
    out.retain(|s| !s.is_empty());
    out
}

/// The y value of the row of run counts above P(pass) = 1 (a tick there says "runs");
/// above, not below, so that the legend in the lower right (where pass rates seldom
/// are) never hides a count.
const COUNT_ROW: f64 = 1.1;

impl Picture for PassRate<'_> {
    fn render<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
        path: &Path,
        _format: Format,
    ) -> Result<(), PlotError> {
        let e = |x| draw_err(path, x);
        let bins = &self.stats.bins;
        let (xs, numeric) = bin_positions(bins);
        let (x0, x1) = if numeric {
            let lo = bins.iter().filter_map(|b| b.lo).fold(f64::MAX, f64::min);
            let hi = bins.iter().filter_map(|b| b.hi).fold(f64::MIN, f64::max);
            let pad = ((hi - lo) * 0.05).max(if hi > lo { 0.0 } else { 1.0 });
            (lo - pad, hi + pad)
        } else {
            (-0.5, bins.len().max(1) as f64 - 0.5)
        };
        let labels: Vec<String> = bins.iter().map(|b| b.label.clone()).collect();
        let mut chart = ChartBuilder::on(root)
            .caption(self.title, ("sans-serif", 20))
            .margin(15)
            .x_label_area_size(45)
            .y_label_area_size(60)
            // Above 1 the row of run counts, its tick labelled "runs".
            .build_cartesian_2d(x0..x1, -0.03..1.17)
            .map_err(e)?;
        let x_name = |v: &f64| {
            if numeric {
                tick_number(*v)
            } else {
                slot_label(&labels, *v)
            }
        };
        let y_name = |v: &f64| {
            if *v > 1.0 + 1e-9 {
                "runs".to_string()
            } else {
                format!("{:.1}", v + 0.0)
            }
        };
        let mut mesh = chart.configure_mesh();
        mesh.x_desc(axis_name(&self.stats.name, &self.stats.unit))
            .y_desc("P(pass)")
            .light_line_style(RGBColor(235, 235, 235))
            .x_label_formatter(&x_name)
            .y_label_formatter(&y_name)
            .y_labels(14);
        if !numeric {
            mesh.x_labels(bins.len().max(1));
        }
        mesh.draw().map_err(e)?;

        // Points in x order (a sweep may list its values in any order).
        let mut order: Vec<usize> = (0..bins.len()).collect();
        order.sort_by(|&a, &b| xs[a].total_cmp(&xs[b]).then(a.cmp(&b)));
        let main = PALETTE[0];
        let feasible = PALETTE[3];
        let band = main.mix(0.18).filled();

        for seg in segments(&order, &xs, |i| bins[i].p_pass) {
            if seg.len() >= 2 {
                let mut poly: Vec<(f64, f64)> = seg
                    .iter()
                    .map(|&(x, _, i)| (x, bins[i].wilson[1]))
                    .collect();
                poly.extend(seg.iter().rev().map(|&(x, _, i)| (x, bins[i].wilson[0])));
                chart
                    .draw_series(std::iter::once(Polygon::new(poly, band)))
                    .map_err(e)?;
            } else {
                // A lone point has no band to span: a wide translucent whisker.
                let (x, _, i) = seg[0];
                chart
                    .draw_series(std::iter::once(PathElement::new(
                        vec![(x, bins[i].wilson[0]), (x, bins[i].wilson[1])],
                        main.mix(0.35).stroke_width(8),
                    )))
                    .map_err(e)?;
            }
        }
        for seg in segments(&order, &xs, |i| bins[i].p_pass_feasible) {
            let line: Vec<(f64, f64)> = seg.iter().map(|&(x, v, _)| (x, v)).collect();
            chart
                .draw_series(std::iter::once(DashedPathElement::new(
                    line.clone(),
                    6,
                    4,
                    feasible.stroke_width(2),
                )))
                .map_err(e)?;
            chart
                .draw_series(
                    line.iter()
                        .map(|&p| Circle::new(p, 4, feasible.stroke_width(2))),
                )
                .map_err(e)?;
        }
        for seg in segments(&order, &xs, |i| bins[i].p_pass) {
            let line: Vec<(f64, f64)> = seg.iter().map(|&(x, v, _)| (x, v)).collect();
            chart
                .draw_series(std::iter::once(PathElement::new(
                    line.clone(),
                    main.stroke_width(2),
                )))
                .map_err(e)?;
            chart
                .draw_series(line.iter().map(|&p| Circle::new(p, 4, main.filled())))
                .map_err(e)?;
        }

        // The legend, whatever was drawn (an empty campaign still says what is what).
        let none = std::iter::empty::<Circle<(f64, f64), i32>>;
        chart
            .draw_series(none())
            .map_err(e)?
            .label("P(pass)")
            .legend(move |(x, y)| {
                EmptyElement::at((x, y))
                    + PathElement::new(vec![(0, 0), (20, 0)], main.stroke_width(2))
                    + Circle::new((10, 0), 4, main.filled())
            });
        chart
            .draw_series(none())
            .map_err(e)?
            .label("Wilson 95 % interval")
            .legend(move |(x, y)| Rectangle::new([(x, y - 6), (x + 20, y + 6)], band));
        chart
            .draw_series(none())
            .map_err(e)?
            .label("P(pass), sensor-limited failures excluded")
            .legend(move |(x, y)| {
                EmptyElement::at((x, y))
                    + DashedPathElement::new(vec![(0, 0), (20, 0)], 6, 4, feasible.stroke_width(2))
                    + Circle::new((10, 0), 4, feasible.stroke_width(2))
            });

        let font = TextStyle::from(("sans-serif", 12).into_font())
            .pos(Pos::new(HPos::Center, VPos::Center));
        chart
            .draw_series(bins.iter().zip(&xs).map(|(b, &x)| {
                let text = if b.errors > 0 {
                    format!("{} ({} err)", b.runs, b.errors)
                } else {
                    b.runs.to_string()
                };
                Text::new(text, (x, COUNT_ROW), font.clone())
            }))
            .map_err(e)?;
        draw_legend(&mut chart, SeriesLabelPosition::LowerRight, path)
    }
}

struct HeatMap<'a> {
    pair: &'a PairStats,
    x_axis: &'a ParamStats,
    y_axis: &'a ParamStats,
    title: &'a str,
}

/// ColorBrewer RdYlBu (5 classes), red to blue: distinguishable with the common colour
/// vision deficiencies and in grey print.
const RAMP: [RGBColor; 5] = [
    RGBColor(215, 25, 28),
    RGBColor(253, 174, 97),
    RGBColor(255, 255, 191),
    RGBColor(171, 217, 233),
    RGBColor(44, 123, 182),
];

/// A cell without a judged run.
const NO_RUNS: RGBColor = RGBColor(200, 200, 200);

/// The ramp's colour at `p` in [0, 1], linear between its classes.
fn ramp(p: f64) -> RGBColor {
    let t = if p.is_finite() {
        p.clamp(0.0, 1.0)
    } else {
        0.0
    } * (RAMP.len() - 1) as f64;
    let k = (t.floor() as usize).min(RAMP.len() - 2);
    let f = t - k as f64;
    let (a, b) = (RAMP[k], RAMP[k + 1]);
    let mix = |u: u8, v: u8| (f64::from(u) + (f64::from(v) - f64::from(u)) * f).round() as u8;
    RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

/// Black or white, whichever reads on `bg`.
fn text_colour(bg: RGBColor) -> RGBColor {
    let lum = 0.299 * f64::from(bg.0) + 0.587 * f64::from(bg.1) + 0.114 * f64::from(bg.2);
    if lum < 110.0 { WHITE } else { BLACK }
}

impl Picture for HeatMap<'_> {
    fn render<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
        path: &Path,
        _format: Format,
    ) -> Result<(), PlotError> {
        let e = |x| draw_err(path, x);
        let cells = &self.pair.cells;
        let nx = cells.iter().map(Vec::len).max().unwrap_or(0);
        let ny = cells.len();
        let labels = |a: &ParamStats, n: usize| -> Vec<String> {
            (0..n)
                .map(|i| a.bins.get(i).map(|b| b.label.clone()).unwrap_or_default())
                .collect()
        };
        let (x_labels, y_labels) = (labels(self.x_axis, nx), labels(self.y_axis, ny));
        let (w, _) = root.dim_in_pixel();
        let (main_area, bar_area) = root.split_horizontally(w.saturating_sub(110));

        // Cell i spans [i − ½, i + ½], so the integer ticks fall on the cell centres.
        let mut chart = ChartBuilder::on(&main_area)
            .caption(self.title, ("sans-serif", 20))
            .margin(15)
            .x_label_area_size(45)
            .y_label_area_size(100)
            .build_cartesian_2d(-0.5..nx.max(1) as f64 - 0.5, -0.5..ny.max(1) as f64 - 0.5)
            .map_err(e)?;
        let x_name = |v: &f64| slot_label(&x_labels, *v);
        let y_name = |v: &f64| slot_label(&y_labels, *v);
        chart
            .configure_mesh()
            .disable_mesh()
            .x_desc(axis_name(&self.x_axis.name, &self.x_axis.unit))
            .y_desc(axis_name(&self.y_axis.name, &self.y_axis.unit))
            .x_labels(nx.max(1))
            .y_labels(ny.max(1))
            .x_label_formatter(&x_name)
            .y_label_formatter(&y_name)
            .draw()
            .map_err(e)?;

        let (pw, ph) = chart.plotting_area().dim_in_pixel();
        let cell_px = (pw / nx.max(1) as u32).min(ph / ny.max(1) as u32);
        let size = (cell_px / 4).clamp(9, 16);
        for (j, row) in cells.iter().enumerate() {
            for (i, cell) in row.iter().enumerate() {
                let (x, y) = (i as f64, j as f64);
                let bg = cell.p_pass.filter(|p| p.is_finite()).map_or(NO_RUNS, ramp);
                chart
                    .draw_series([
                        Rectangle::new([(x - 0.5, y - 0.5), (x + 0.5, y + 0.5)], bg.filled()),
                        Rectangle::new([(x - 0.5, y - 0.5), (x + 0.5, y + 0.5)], WHITE),
                    ])
                    .map_err(e)?;
                let fg = text_colour(bg);
                let font = TextStyle::from(("sans-serif", size).into_font())
                    .pos(Pos::new(HPos::Center, VPos::Center))
                    .color(&fg);
                let mut lines = vec![format!("{}/{}", cell.passed, cell.runs)];
                if cell.errors > 0 {
                    lines.push(format!("{} err", cell.errors));
                }
                let step = 0.22;
                let top = y + step * (lines.len() - 1) as f64 / 2.0;
                chart
                    .draw_series(
                        lines
                            .into_iter()
                            .enumerate()
                            .map(|(k, t)| Text::new(t, (x, top - step * k as f64), font.clone())),
                    )
                    .map_err(e)?;
            }
        }
        colour_bar(&bar_area, path)
    }
}

/// The ramp as a vertical bar from P(pass) 0 to 1, and the grey of an empty cell.
fn colour_bar<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    path: &Path,
) -> Result<(), PlotError> {
    let e = |x| draw_err(path, x);
    let mut bar = ChartBuilder::on(area)
        .margin_top(60)
        .margin_bottom(60)
        .margin_right(15)
        .y_label_area_size(40)
        .caption("P(pass)", ("sans-serif", 14))
        .build_cartesian_2d(0.0..1.0, -0.15..1.0)
        .map_err(e)?;
    let y_name = |v: &f64| {
        if *v < -1e-9 {
            "none".to_string()
        } else {
            format!("{v:.1}")
        }
    };
    bar.configure_mesh()
        .disable_mesh()
        .disable_x_axis()
        .y_labels(12)
        .y_label_style(("sans-serif", 12))
        .y_label_formatter(&y_name)
        .draw()
        .map_err(e)?;
    const STEPS: usize = 50;
    bar.draw_series((0..STEPS).map(|k| {
        let (a, b) = (k as f64 / STEPS as f64, (k + 1) as f64 / STEPS as f64);
        Rectangle::new([(0.0, a), (1.0, b)], ramp(0.5 * (a + b)).filled())
    }))
    .map_err(e)?;
    bar.draw_series(std::iter::once(Rectangle::new(
        [(0.0, -0.14), (1.0, -0.06)],
        NO_RUNS.filled(),
    )))
    .map_err(e)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ramp_ends_and_text_contrast() {
        assert_eq!(ramp(0.0), RAMP[0]);
        assert_eq!(ramp(1.0), RAMP[4]);
        assert_eq!(ramp(0.5), RAMP[2]);
        assert_eq!(ramp(f64::NAN), RAMP[0]);
        assert_eq!(text_colour(RAMP[2]), BLACK);
        assert_eq!(text_colour(RGBColor(20, 20, 60)), WHITE);
    }

    #[test]
    fn ticks() {
        assert_eq!(tick_number(0.30000000000000004), "0.3");
        assert_eq!(tick_number(150.0), "150");
        assert_eq!(tick_number(-0.0000001), "0");
        assert_eq!(tick_number(-12.5), "-12.5");
    }

    #[test]
    fn slots() {
        let l = vec!["a".to_string(), "b".to_string()];
        assert_eq!(slot_label(&l, 1.0), "b");
        assert_eq!(slot_label(&l, 0.5), "");
        assert_eq!(slot_label(&l, 2.0), "");
        assert_eq!(slot_label(&l, -1.0), "");
    }
}
