//! Detection curves: P(detect) against range, the analytic receiver model as a
//! line and the simulated shots as dots beside it (`docs/beam-model.md`).

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;

use super::{Format, PALETTE, Picture, PlotError, draw_err, draw_legend, draw_picture};

/// One target's curve: the model and the simulation at the same ranges.
#[derive(Debug, Clone)]
pub struct DetectionCurve {
    /// Legend text (the target).
    pub label: String,
    /// (range m, P(detect)) of the analytic model, in range order.
    pub analytic: Vec<(f64, f64)>,
    /// (range m, fraction of shots detected) of the simulation.
    pub simulated: Vec<(f64, f64)>,
}

/// Several targets' curves on one pair of axes.
#[derive(Debug, Clone, Default)]
pub struct DetectionPlot {
    /// Title above the plot.
    pub title: String,
    /// The curves.
    pub curves: Vec<DetectionCurve>,
}

/// Draws a detection plot to `path` (`.svg` or `.png`).
pub fn draw_detection_plot(plot: &DetectionPlot, path: &Path) -> Result<(), PlotError> {
    draw_picture(plot, path, (900, 500))
}

impl Picture for DetectionPlot {
    fn render<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
        path: &Path,
        _format: Format,
    ) -> Result<(), PlotError> {
        let e = |x| draw_err(path, x);
        let r_max = self
            .curves
            .iter()
            .flat_map(|c| c.analytic.iter().chain(&c.simulated))
            .map(|p| p.0)
            .filter(|r| r.is_finite())
            .fold(1.0_f64, f64::max);
        let mut chart = ChartBuilder::on(root)
            .caption(&self.title, ("sans-serif", 20))
            .margin(15)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d(0.0..r_max, 0.0..1.05)
            .map_err(e)?;
        chart
            .configure_mesh()
            .x_desc("range [m]")
            .y_desc("P(detect)")
            .light_line_style(RGBColor(235, 235, 235))
            .draw()
            .map_err(e)?;
        for (i, c) in self.curves.iter().enumerate() {
            let colour = PALETTE[i % PALETTE.len()];
            let line: Vec<(f64, f64)> = c
                .analytic
                .iter()
                .copied()
                .filter(|p| p.0.is_finite() && p.1.is_finite())
                .collect();
            chart
                .draw_series(std::iter::once(PathElement::new(
                    line,
                    colour.stroke_width(2),
                )))
                .map_err(e)?
                .label(format!("{} (model)", c.label))
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2))
                });
            chart
                .draw_series(
                    c.simulated
                        .iter()
                        .filter(|p| p.0.is_finite() && p.1.is_finite())
                        .map(|p| Cross::new(*p, 4, colour.stroke_width(1))),
                )
                .map_err(e)?
                .label(format!("{} (simulated)", c.label))
                .legend(move |(x, y)| Cross::new((x + 10, y), 4, colour.stroke_width(1)));
        }
        // Lower left: the curves are all near 1 at short range, so nothing hides there.
        draw_legend(&mut chart, SeriesLabelPosition::LowerLeft, path)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn detection_plot_draws_both_curves() {
        let dir = std::env::temp_dir().join(format!("skybench-detection-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let plot = DetectionPlot {
            title: "walls".into(),
            curves: vec![DetectionCurve {
                label: "bright wall".into(),
                analytic: vec![(100.0, 1.0), (200.0, 0.5), (300.0, f64::NAN)],
                simulated: vec![(100.0, 0.99), (200.0, 0.52)],
            }],
        };
        let p = dir.join("d.svg");
        draw_detection_plot(&plot, &p).unwrap();
        let svg = std::fs::read_to_string(&p).unwrap();
        assert!(svg.contains("bright wall (model)") && svg.contains("P(detect)"));
        let _ = std::fs::remove_dir_all(&dir);
    }
}
