//! FIG. 14/15: the Bézier return to the waypoint around the obstacle point P
//! for a short and a long obstacle-to-waypoint distance — one whole section
//! against two sections, their minimum distances to P and safety-zone times
//! t = d_min / V against the paper's ≈ 18 m / 1.2 s and ≈ 50 m / 3.3 s, and
//! the decision at the 2 s threshold.
//!
//! S, P and WP come from the scenes; the turning point T (152, 20) is the
//! paper's (where its aircraft first senses P). The curves come from
//! `skybench_saa::pattern::plan`, the planner `saa fly` uses.

use std::path::{Path, PathBuf};

use plotters::coord::Shift;
use plotters::element::DashedPathElement;
use plotters::prelude::*;
use serde::Serialize;
use skybench::scene::{self, ObstacleShape};
use skybench_saa::bezier::{CubicBezier, Vec2};
use skybench_saa::pattern::{self, Candidate, Choice, SAFETY_THRESHOLD_S, Scenario};

use super::{PaperError, both_formats};
use crate::plot::{PlotError, equal_scale};

/// The paper's turning point T, where the obstacle is first sensed.
pub const PAPER_T: (f64, f64) = (152.0, 20.0);

/// One candidate's numbers.
#[derive(Debug, Clone, Serialize)]
pub struct CandidateNumbers {
    /// Minimum distance to P, m.
    pub min_distance_m: f64,
    /// d_min / V, s.
    pub safety_time_s: f64,
    /// Arc length, m.
    pub length_m: f64,
    /// Every section within the turn-rate limit κ ≤ ω/V.
    pub within_turn_rate: bool,
    /// Control points of each section, [x, y] metres.
    pub control_points: Vec<[[f64; 2]; 4]>,
    /// The curve's point closest to P, [x, y].
    pub closest_point: [f64; 2],
}

/// One of FIG. 14/15, ours beside the paper's.
#[derive(Debug, Clone, Serialize)]
pub struct BezierCase {
    /// "FIG. 14" or "FIG. 15".
    pub figure: String,
    /// Scene name.
    pub scene: String,
    /// Start S, [x, y].
    pub start: [f64; 2],
    /// Turning point T (the paper's), [x, y].
    pub turn_start: [f64; 2],
    /// Obstacle point P, [x, y].
    pub obstacle: [f64; 2],
    /// Waypoint WP, [x, y].
    pub waypoint: [f64; 2],
    /// D_ob-WP, m.
    pub d_ob_wp_m: f64,
    /// D = |P − T|, m.
    pub d_m: f64,
    /// TAB. 5 category.
    pub category: String,
    /// Its turn rate, °/s.
    pub turn_rate_dps: f64,
    /// Speed V, m/s.
    pub speed_mps: f64,
    /// End of the turn Q, where the Bézier starts, [x, y].
    pub turn_end: [f64; 2],
    /// Heading at Q, degrees.
    pub turn_end_heading_deg: f64,
    /// Abeam point A, [x, y].
    pub abeam: [f64; 2],
    /// The whole section (the paper's dashed curve).
    pub whole: CandidateNumbers,
    /// Two sections (the paper's solid curve).
    pub two: CandidateNumbers,
    /// Our decision.
    pub choice: String,
    /// The paper's d_min of the dashed (whole) curve, m.
    pub paper_min_distance_m: f64,
    /// The paper's safety time of the dashed curve, s.
    pub paper_safety_time_s: f64,
    /// The paper's recommendation.
    pub paper_choice: String,
    /// Safety-zone threshold, s.
    pub threshold_s: f64,
}

fn choice_text(c: Choice) -> &'static str {
    match c {
        Choice::WholeSection => "whole section",
        Choice::TwoSections => "two sections",
    }
}

fn xy(v: Vec2) -> [f64; 2] {
    [v.x, v.y]
}

fn numbers(c: &Candidate, p: Vec2) -> CandidateNumbers {
    let closest = c
        .sections
        .iter()
        .map(|s| {
            let (t, d) = s.min_distance(p);
            (d, s.point(t))
        })
        .min_by(|a, b| a.0.total_cmp(&b.0))
        .map_or(p, |(_, q)| q);
    CandidateNumbers {
        min_distance_m: c.min_distance_m,
        safety_time_s: c.safety_time_s,
        length_m: c.length_m,
        within_turn_rate: c.within_turn_rate,
        control_points: c
            .sections
            .iter()
            .map(|s| [xy(s.p[0]), xy(s.p[1]), xy(s.p[2]), xy(s.p[3])])
            .collect(),
        closest_point: xy(closest),
    }
}

/// Plans the FIG. 14 or FIG. 15 case of a scene.
pub(crate) fn plan_case(figure: &str, scene_path: &Path) -> Result<BezierCase, PaperError> {
    let sc = scene::load_file(scene_path)?;
    let missing = |what: &str| PaperError::SceneContent {
        scene: sc.name.clone(),
        what: format!("{figure} needs {what}"),
    };
    let obstacle = sc
        .obstacles
        .iter()
        .find(|o| matches!(o.shape, ObstacleShape::Cylinder { .. }))
        .ok_or_else(|| missing("a cylinder obstacle (P)"))?;
    let wp = sc
        .mission
        .waypoints
        .first()
        .ok_or_else(|| missing("a first waypoint (WP)"))?;
    let s = Vec2::new(sc.vehicle.position.x, sc.vehicle.position.y);
    let p = Vec2::new(obstacle.pose.translation.x, obstacle.pose.translation.y);
    let w = Vec2::new(wp.position.x, wp.position.y);
    let t = Vec2::new(PAPER_T.0, PAPER_T.1);
    let v = sc.vehicle.airspeed_mps;
    let scenario = Scenario::new(t, sc.vehicle.heading_rad, p, w, v);
    let plan = pattern::plan(&scenario).map_err(|e| PaperError::Saa {
        figure: if figure == "FIG. 14" {
            "FIG. 14"
        } else {
            "FIG. 15"
        },
        message: skybench::error_chain(&e),
    })?;
    let (paper_d, paper_t, paper_choice) = if figure == "FIG. 14" {
        (18.0, 1.2, Choice::TwoSections)
    } else {
        (50.0, 3.3, Choice::WholeSection)
    };
    Ok(BezierCase {
        figure: figure.to_string(),
        scene: sc.name.clone(),
        start: xy(s),
        turn_start: xy(t),
        obstacle: xy(p),
        waypoint: xy(w),
        d_ob_wp_m: p.dist(w),
        d_m: p.dist(t),
        category: format!("{:?}", plan.category),
        turn_rate_dps: plan.category.turn_rate_deg_s(),
        speed_mps: v,
        turn_end: xy(plan.turn_end),
        turn_end_heading_deg: plan.turn_end_heading_rad.to_degrees(),
        abeam: xy(plan.abeam_point),
        whole: numbers(&plan.whole, p),
        two: numbers(&plan.two, p),
        choice: choice_text(plan.choice).to_string(),
        paper_min_distance_m: paper_d,
        paper_safety_time_s: paper_t,
        paper_choice: choice_text(paper_choice).to_string(),
        threshold_s: SAFETY_THRESHOLD_S,
    })
}

fn sections(c: &CandidateNumbers) -> Vec<CubicBezier> {
    c.control_points
        .iter()
        .filter_map(|cp| {
            let v = |i: usize| cp.get(i).map_or(Vec2::default(), |p| Vec2::new(p[0], p[1]));
            CubicBezier::new(v(0), v(1), v(2), v(3)).ok()
        })
        .collect()
}

fn sample(c: &CandidateNumbers) -> Vec<(f64, f64)> {
    sections(c)
        .iter()
        .flat_map(|s| {
            (0..=200).map(move |i| {
                let q = s.point(f64::from(i) / 200.0);
                (q.x, q.y)
            })
        })
        .collect()
}

/// The turn from T to Q on its circle of radius V/ω (heading increasing).
fn turn_arc(c: &BezierCase) -> Vec<(f64, f64)> {
    let omega = c.turn_rate_dps.to_radians();
    let r = c.speed_mps / omega;
    let t = Vec2::new(c.turn_start[0], c.turn_start[1]);
    let q = Vec2::new(c.turn_end[0], c.turn_end[1]);
    let chi0 = (Vec2::new(c.waypoint[0], c.waypoint[1]) - t).heading();
    let dchi = c.turn_end_heading_deg.to_radians() - chi0;
    let u = Vec2::from_heading(chi0);
    let n = u.perp();
    let mut pts: Vec<(f64, f64)> = (0..=50)
        .map(|i| {
            let th = dchi * f64::from(i) / 50.0;
            let p = t + u * (r * th.sin()) + n * (r * (1.0 - th.cos()));
            (p.x, p.y)
        })
        .collect();
    pts.push((q.x, q.y));
    pts
}

/// Draws `STEM.svg` and `STEM.png`.
pub(crate) fn draw(c: &BezierCase, out: &Path, stem: &str) -> Result<Vec<PathBuf>, PaperError> {
    both_formats(out, stem, |p| {
        let size = (1200, 1000);
        match crate::plot::Format::of(p)? {
            crate::plot::Format::Svg => render(c, SVGBackend::new(p, size).into_drawing_area(), p),
            crate::plot::Format::Png => {
                crate::plot::png_file(p, size, p, |b| render(c, b.into_drawing_area(), p))
            }
        }
    })
}

const WHOLE: RGBColor = RGBColor(230, 120, 0);
const TWO: RGBColor = RGBColor(30, 90, 200);

fn render<DB: DrawingBackend>(
    c: &BezierCase,
    root: DrawingArea<DB, Shift>,
    path: &Path,
) -> Result<(), PlotError> {
    let e = |x| crate::plot::draw_err(path, x);
    root.fill(&WHITE).map_err(e)?;
    let short = if c.figure == "FIG. 14" {
        "short"
    } else {
        "long"
    };
    let root = root
        .titled(
            &format!(
                "{} — Bézier sections for {short} D_ob-WP = {:.0} m (D = {:.0} m → cat. {}, {:.0} °/s; decision: {})",
                c.figure, c.d_ob_wp_m, c.d_m, c.category, c.turn_rate_dps, c.choice
            ),
            ("sans-serif", 21),
        )
        .map_err(e)?;
    let (top, bottom) = root.split_vertically(430);
    let all: Vec<(f64, f64)> = sample(&c.whole)
        .into_iter()
        .chain(sample(&c.two))
        .chain([
            (c.start[0], c.start[1]),
            (c.obstacle[0], c.obstacle[1]),
            (c.waypoint[0], c.waypoint[1]),
        ])
        .collect();
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for (x, y) in &all {
        x0 = x0.min(*x);
        x1 = x1.max(*x);
        y0 = y0.min(*y);
        y1 = y1.max(*y);
    }
    let pad = 20.0;
    panel(
        c,
        &top,
        path,
        "whole flight (x_g right, y_g up, equal scale)",
        (x0 - pad, x1 + pad),
        (y0 - pad, y1 + pad),
        SeriesLabelPosition::UpperLeft,
    )?;
    let (px, py) = (c.obstacle[0], c.obstacle[1]);
    panel(
        c,
        &bottom,
        path,
        "near the obstacle P: minimum distances and the 2 s safety zone",
        (px - 150.0, px + 150.0),
        (py - 40.0, py + 100.0),
        // Below the curves, where the zoom is empty; up top it would hide A.
        SeriesLabelPosition::LowerLeft,
    )?;
    root.present().map_err(e)?;
    Ok(())
}

fn panel<DB: DrawingBackend>(
    c: &BezierCase,
    area: &DrawingArea<DB, Shift>,
    path: &Path,
    title: &str,
    x: (f64, f64),
    y: (f64, f64),
    legend_at: SeriesLabelPosition,
) -> Result<(), PlotError> {
    let e = |x| crate::plot::draw_err(path, x);
    let build = |x: (f64, f64), y: (f64, f64)| {
        ChartBuilder::on(area)
            .caption(title, ("sans-serif", 16))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(55)
            .build_cartesian_2d(x.0..x.1, y.0..y.1)
    };
    let probe = build(x, y).map_err(e)?;
    let (x, y) = equal_scale(x, y, probe.plotting_area().dim_in_pixel());
    drop(probe);
    let mut chart = build(x, y).map_err(e)?;
    chart
        .configure_mesh()
        .x_desc("x_g (north) [m]")
        .y_desc("y_g (east) [m]")
        .light_line_style(RGBColor(238, 238, 238))
        .draw()
        .map_err(e)?;
    let clip = |pts: Vec<(f64, f64)>| -> Vec<(f64, f64)> {
        pts.into_iter()
            .filter(|p| p.0 >= x.0 && p.0 <= x.1 && p.1 >= y.0 && p.1 <= y.1)
            .collect()
    };

    // Safety zone: the 2 s threshold as a radius around P.
    let zone = c.threshold_s * c.speed_mps;
    let (px, py) = (c.obstacle[0], c.obstacle[1]);
    let ring: Vec<(f64, f64)> = (0..=72)
        .map(|i| {
            let a = f64::from(i) / 72.0 * std::f64::consts::TAU;
            (px + zone * a.cos(), py + zone * a.sin())
        })
        .collect();
    chart
        .draw_series(std::iter::once(Polygon::new(
            clip(ring.clone()),
            RED.mix(0.08).filled(),
        )))
        .map_err(e)?;
    chart
        .draw_series(std::iter::once(PathElement::new(clip(ring), RED.mix(0.5))))
        .map_err(e)?
        .label(format!(
            "safety zone {:.0} s · V = {zone:.1} m around P",
            c.threshold_s
        ))
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], RED.mix(0.5)));

    let leg = vec![(c.start[0], c.start[1]), (c.turn_start[0], c.turn_start[1])];
    chart
        .draw_series(std::iter::once(PathElement::new(
            clip(leg.into_iter().chain(turn_arc(c)).collect()),
            BLACK.stroke_width(2),
        )))
        .map_err(e)?
        .label(format!(
            "S → T, then turn at {:.0} °/s (cat. {}) to Q",
            c.turn_rate_dps, c.category
        ))
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK.stroke_width(2)));

    let chosen = |name: &str| if c.choice == name { " — chosen" } else { "" };
    chart
        .draw_series(std::iter::once(PathElement::new(
            clip(sample(&c.two)),
            TWO.stroke_width(3),
        )))
        .map_err(e)?
        .label(format!(
            "two sections (solid): d_min {:.1} m, t {:.2} s, {:.0} m long{}",
            c.two.min_distance_m,
            c.two.safety_time_s,
            c.two.length_m,
            chosen("two sections")
        ))
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], TWO.stroke_width(3)));
    chart
        .draw_series(std::iter::once(DashedPathElement::new(
            clip(sample(&c.whole)),
            10,
            6,
            WHOLE.stroke_width(3),
        )))
        .map_err(e)?
        .label(format!(
            "whole section (dashed): d_min {:.1} m, t {:.2} s, {:.0} m long{} (paper ≈ {:.0} m, {:.1} s)",
            c.whole.min_distance_m,
            c.whole.safety_time_s,
            c.whole.length_m,
            chosen("whole section"),
            c.paper_min_distance_m,
            c.paper_safety_time_s
        ))
        .legend(|(x, y)| {
            DashedPathElement::new(vec![(x, y), (x + 20, y)], 5, 3, WHOLE.stroke_width(3))
        });
    // The minimum distances as thin lines from P to each curve's closest point.
    for (cand, colour) in [(&c.two, TWO), (&c.whole, WHOLE)] {
        chart
            .draw_series(std::iter::once(PathElement::new(
                clip(vec![
                    (px, py),
                    (cand.closest_point[0], cand.closest_point[1]),
                ]),
                colour.stroke_width(1),
            )))
            .map_err(e)?;
    }

    let mark = |p: [f64; 2], name: &str| (p[0], p[1], name.to_string());
    let points = [
        mark(c.start, "S"),
        mark(c.turn_start, "T"),
        mark(c.turn_end, "Q"),
        mark(c.abeam, "A"),
    ];
    for (x, y, name) in clip_named(&points, x, y) {
        chart
            .draw_series(std::iter::once(
                EmptyElement::at((x, y))
                    + Circle::new((0, 0), 4, BLACK.filled())
                    + Text::new(name, (6, -18), ("sans-serif", 16).into_font()),
            ))
            .map_err(e)?;
    }
    if let Some((x, y, _)) = clip_named(&[mark(c.obstacle, "P")], x, y).first() {
        chart
            .draw_series(std::iter::once(
                EmptyElement::at((*x, *y))
                    + Cross::new((0, 0), 7, RED.stroke_width(3))
                    + Text::new("P", (8, -20), ("sans-serif", 18).into_font()),
            ))
            .map_err(e)?;
    }
    if let Some((x, y, _)) = clip_named(&[mark(c.waypoint, "WP")], x, y).first() {
        chart
            .draw_series(std::iter::once(
                EmptyElement::at((*x, *y))
                    + Rectangle::new([(-5, -5), (5, 5)], BLACK.filled())
                    + Text::new("WP", (8, -20), ("sans-serif", 16).into_font()),
            ))
            .map_err(e)?;
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.9))
        .border_style(BLACK)
        .label_font(("sans-serif", 14))
        .position(legend_at)
        .draw()
        .map_err(e)?;
    Ok(())
}

fn clip_named(pts: &[(f64, f64, String)], x: (f64, f64), y: (f64, f64)) -> Vec<(f64, f64, String)> {
    pts.iter()
        .filter(|p| p.0 >= x.0 && p.0 <= x.1 && p.1 >= y.0 && p.1 <= y.1)
        .cloned()
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn case(figure: &str, file: &str) -> BezierCase {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenes/paper");
        plan_case(figure, &dir.join(file)).expect("paper scene plans")
    }

    #[test]
    fn drawn_turn_arc_ends_at_the_planners_turn_end() {
        for (fig, file) in [
            ("FIG. 14", "fig14-short.toml"),
            ("FIG. 15", "fig15-long.toml"),
        ] {
            let c = case(fig, file);
            let arc = turn_arc(&c);
            // The last computed arc point (before the appended Q itself).
            let end = arc[arc.len() - 2];
            let d = (end.0 - c.turn_end[0]).hypot(end.1 - c.turn_end[1]);
            assert!(d < 0.5, "{fig}: arc ends {d:.3} m from Q");
            assert_eq!(arc[0], (c.turn_start[0], c.turn_start[1]));
        }
    }

    #[test]
    fn closest_point_is_at_the_minimum_distance() {
        let c = case("FIG. 14", "fig14-short.toml");
        for cand in [&c.whole, &c.two] {
            let d = (cand.closest_point[0] - c.obstacle[0])
                .hypot(cand.closest_point[1] - c.obstacle[1]);
            assert!(
                (d - cand.min_distance_m).abs() < 1e-6,
                "{d} vs {}",
                cand.min_distance_m
            );
        }
        assert!(c.whole.min_distance_m < c.two.min_distance_m);
    }
}
