//! Time-series plots: clearance and safety-zone time against time with their
//! thresholds, reported against true range, and the like.

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;

use super::{Format, PALETTE, Picture, PlotError, draw_err, draw_legend, draw_picture};

/// One line of a time plot; `NaN` values leave gaps (e.g. no return).
#[derive(Debug, Clone)]
pub struct Series {
    /// Legend text.
    pub label: String,
    /// (time s, value) samples in time order.
    pub points: Vec<(f64, f64)>,
    /// Draw points as dots instead of a line (sparse data such as range shots).
    pub dots: bool,
}

/// A horizontal threshold line (e.g. 2 s safety-zone time).
#[derive(Debug, Clone)]
pub struct Threshold {
    /// Legend text.
    pub label: String,
    /// Value.
    pub value: f64,
}

/// A plot of several series against time.
#[derive(Debug, Clone, Default)]
pub struct TimePlot {
    /// Title above the plot.
    pub title: String,
    /// Label of the value axis, with unit.
    pub y_label: String,
    /// The lines.
    pub series: Vec<Series>,
    /// Threshold lines.
    pub thresholds: Vec<Threshold>,
    /// Upper limit of the value axis (values above are clipped), if any.
    pub y_max: Option<f64>,
    /// Names for the whole values 1, 2, … of the value axis (a plot of categories, such
    /// as one row per fault kind); empty for a numeric axis.
    pub y_categories: Vec<String>,
}

/// Draws a time plot to `path` (`.svg` or `.png`).
pub fn draw_time_plot(plot: &TimePlot, path: &Path) -> Result<(), PlotError> {
    draw_picture(plot, path, (1000, 500))
}

impl Picture for TimePlot {
    fn render<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
        path: &Path,
        _format: Format,
    ) -> Result<(), PlotError> {
        let e = |x| draw_err(path, x);
        let finite = self
            .series
            .iter()
            .flat_map(|s| s.points.iter())
            .filter(|p| p.0.is_finite() && p.1.is_finite());
        let (mut t0, mut t1, mut v0, mut v1) = (f64::MAX, f64::MIN, 0.0_f64, f64::MIN);
        for &(t, v) in finite {
            t0 = t0.min(t);
            t1 = t1.max(t);
            v0 = v0.min(v);
            v1 = v1.max(v);
        }
        for th in &self.thresholds {
            v1 = v1.max(th.value);
        }
        if t0 > t1 {
            (t0, t1) = (0.0, 1.0);
        }
        if t1 - t0 < 1e-9 {
            t1 = t0 + 1.0;
        }
        if let Some(m) = self.y_max {
            v1 = v1.min(m);
        }
        if v1 <= v0 {
            v1 = v0 + 1.0;
        }
        let v1 = v1 + (v1 - v0) * 0.05;
        let mut chart = ChartBuilder::on(root)
            .caption(&self.title, ("sans-serif", 20))
            .margin(15)
            .x_label_area_size(40)
            // Category names ("SensorSpurious") need more room than numbers.
            .y_label_area_size(if self.y_categories.is_empty() {
                60
            } else {
                150
            })
            .build_cartesian_2d(t0..t1, v0..v1)
            .map_err(e)?;
        let categories = &self.y_categories;
        let y_name = |v: &f64| {
            let row = v.round();
            match categories.get((row as usize).wrapping_sub(1)) {
                Some(name) if (v - row).abs() < 1e-6 && row >= 1.0 => name.clone(),
                _ if categories.is_empty() => format!("{v}"),
                _ => String::new(),
            }
        };
        let mut mesh = chart.configure_mesh();
        mesh.x_desc("time [s]")
            .y_desc(&self.y_label)
            .light_line_style(RGBColor(235, 235, 235))
            .y_label_formatter(&y_name);
        if !categories.is_empty() {
            // One tick per row: 0 … n + 1 on the axis, the rows at 1 … n.
            mesh.y_labels(categories.len() + 2);
        }
        mesh.draw().map_err(e)?;
        for (i, s) in self.series.iter().enumerate() {
            let colour = PALETTE[i % PALETTE.len()];
            let clip = |v: f64| v.min(v1);
            if s.dots {
                chart
                    .draw_series(
                        s.points
                            .iter()
                            .filter(|p| p.1.is_finite())
                            .map(|p| Circle::new((p.0, clip(p.1)), 2, colour.filled())),
                    )
                    .map_err(e)?
                    .label(&s.label)
                    .legend(move |(x, y)| Circle::new((x + 10, y), 3, colour.filled()));
            } else {
                // NaN splits the line into runs.
                let mut runs: Vec<Vec<(f64, f64)>> = vec![Vec::new()];
                for &(t, v) in &s.points {
                    if v.is_finite() {
                        if let Some(run) = runs.last_mut() {
                            run.push((t, clip(v)));
                        }
                    } else if runs.last().is_some_and(|r| !r.is_empty()) {
                        runs.push(Vec::new());
                    }
                }
                let mut first = true;
                for run in runs.into_iter().filter(|r| !r.is_empty()) {
                    let series = chart
                        .draw_series(std::iter::once(PathElement::new(
                            run,
                            colour.stroke_width(2),
                        )))
                        .map_err(e)?;
                    if first {
                        series.label(&s.label).legend(move |(x, y)| {
                            PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2))
                        });
                        first = false;
                    }
                }
            }
        }
        for th in &self.thresholds {
            chart
                .draw_series(std::iter::once(PathElement::new(
                    vec![(t0, th.value), (t1, th.value)],
                    BLACK.stroke_width(1),
                )))
                .map_err(e)?
                .label(&th.label)
                .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK));
        }
        draw_legend(&mut chart, SeriesLabelPosition::UpperRight, path)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn time_plot_with_gaps_and_threshold() {
        let dir = std::env::temp_dir().join(format!("skybench-series-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let plot = TimePlot {
            title: "clearance".into(),
            y_label: "m".into(),
            series: vec![
                Series {
                    label: "clearance".into(),
                    points: vec![(0.0, 5.0), (1.0, f64::NAN), (2.0, 3.0), (3.0, 4.0)],
                    dots: false,
                },
                Series {
                    label: "range".into(),
                    points: vec![(0.5, 2.0), (1.5, 2.5)],
                    dots: true,
                },
            ],
            thresholds: vec![Threshold {
                label: "2 s".into(),
                value: 2.0,
            }],
            y_max: None,
            y_categories: Vec::new(),
        };
        let p = dir.join("c.svg");
        draw_time_plot(&plot, &p).unwrap();
        let svg = std::fs::read_to_string(&p).unwrap();
        assert!(svg.contains("clearance") && svg.contains("time [s]"));
        // A category axis names its rows instead of numbering them.
        let rows = TimePlot {
            y_categories: vec!["SensorDropout".into(), "LineBitFlip".into()],
            y_max: Some(3.0),
            ..plot
        };
        let p = dir.join("rows.svg");
        draw_time_plot(&rows, &p).unwrap();
        let svg = std::fs::read_to_string(&p).unwrap();
        assert!(svg.contains("SensorDropout") && svg.contains("LineBitFlip"));
        assert!(
            !svg.contains(">2.5<"),
            "no numeric ticks on a category axis"
        );
    }
}
