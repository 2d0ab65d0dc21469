//! The top view of a flight: obstacles, mission, flown path and beams, in map
//! orientation (east to the right, north up), equal scale on both axes.

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;
use skybench::scene::{Obstacle, ObstacleShape, Placement, Scene, Vec3};
use skybench::sim::ShotRecord;

use super::{Format, Picture, PlotError, draw_err, draw_legend, draw_picture};

/// An obstacle's outline projected on the horizontal plane (NED x, y).
#[derive(Debug, Clone)]
pub enum Footprint {
    /// A circle (sphere, vertical cylinder or capsule).
    Circle {
        /// Centre (north, east), metres.
        centre: (f64, f64),
        /// Radius, metres.
        radius: f64,
    },
    /// A closed convex polygon (boxes, meshes).
    Polygon(Vec<(f64, f64)>),
    /// A line (wires), drawn thicker than it is so it can be seen.
    Segment((f64, f64), (f64, f64)),
}

/// One beam of the range finder: from the aperture to the return, or to
/// maximum range when nothing was reported.
#[derive(Debug, Clone, Copy)]
pub struct BeamLine {
    /// Start (north, east), metres.
    pub from: (f64, f64),
    /// End (north, east), metres.
    pub to: (f64, f64),
    /// A target was reported (black) or not (red), as in the paper's FIG. 5/6.
    pub hit: bool,
}

/// Everything a top view shows.
#[derive(Debug, Clone, Default)]
pub struct TopView {
    /// Title above the plot.
    pub title: String,
    /// Obstacles with their names.
    pub obstacles: Vec<(String, Footprint)>,
    /// Mission waypoints (north, east) in order.
    pub waypoints: Vec<(f64, f64)>,
    /// The flown path (north, east).
    pub path: Vec<(f64, f64)>,
    /// Beams; drawn thin, under the path.
    pub beams: Vec<BeamLine>,
    /// Points a flight software could have mapped from the reported ranges.
    pub mapped_points: Vec<(f64, f64)>,
    /// The legend of `path` (`None`: "flown path").
    pub path_label: Option<String>,
    /// Other flights of the same scene drawn beside `path` for comparison (e.g. the
    /// flight software before a change), each with its legend; drawn dashed, under it.
    pub compared: Vec<(String, Vec<(f64, f64)>)>,
}

/// The horizontal outline of an obstacle at its placement (`None` for meshes,
/// whose outline the caller computes from the vertices with [`hull_footprint`]).
pub fn footprint_of(obstacle: &Obstacle, pose: &Placement) -> Option<Footprint> {
    footprint_with_mesh(obstacle, pose, None)
}

/// The horizontal outline of an obstacle; meshes use the given vertices
/// (obstacle frame), the convex hull of their projection.
pub fn footprint_with_mesh(
    obstacle: &Obstacle,
    pose: &Placement,
    mesh_vertices: Option<&[[f64; 3]]>,
) -> Option<Footprint> {
    let place = |p: Vec3| {
        let w = pose.rotation * p + pose.translation;
        (w.x, w.y)
    };
    let centre = place(Vec3::zeros());
    Some(match &obstacle.shape {
        ObstacleShape::Sphere { radius_m } => Footprint::Circle {
            centre,
            radius: *radius_m,
        },
        ObstacleShape::Cylinder { radius_m, .. } | ObstacleShape::Capsule { radius_m, .. } => {
            Footprint::Circle {
                centre,
                radius: *radius_m,
            }
        }
        ObstacleShape::Box { half_extents_m: h } => {
            let mut corners = Vec::with_capacity(8);
            for sx in [-1.0, 1.0] {
                for sy in [-1.0, 1.0] {
                    for sz in [-1.0, 1.0] {
                        corners.push(place(Vec3::new(sx * h.x, sy * h.y, sz * h.z)));
                    }
                }
            }
            Footprint::Polygon(convex_hull(corners))
        }
        ObstacleShape::Wire { from_m, to_m, .. } => {
            Footprint::Segment(place(*from_m), place(*to_m))
        }
        ObstacleShape::Mesh(_) => {
            let v = mesh_vertices?;
            Footprint::Polygon(convex_hull(
                v.iter()
                    .map(|p| place(Vec3::new(p[0], p[1], p[2])))
                    .collect(),
            ))
        }
    })
}

/// The horizontal outlines of the scene's obstacles at their t = 0 placement, with
/// their names; meshes are loaded for their outline, one that does not load is left out.
pub fn scene_footprints(scene: &Scene) -> Vec<(String, Footprint)> {
    scene
        .obstacles
        .iter()
        .filter_map(|o| {
            let mesh = match &o.shape {
                ObstacleShape::Mesh(src) => skybench::mesh::load(src).ok().map(|m| m.vertices),
                _ => None,
            };
            footprint_with_mesh(o, &o.pose, mesh.as_deref()).map(|f| (o.name.clone(), f))
        })
        .collect()
}

/// The beam of a shot: a reported return ends at the echo; no target draws the beam
/// to maximum range.
pub fn beam_line(rec: &ShotRecord, max_range_m: f64) -> BeamLine {
    let o = rec.beam_origin;
    let d = rec.beam_direction;
    let length = rec.range_m.unwrap_or(max_range_m);
    BeamLine {
        from: (o[0], o[1]),
        to: (o[0] + d[0] * length, o[1] + d[1] * length),
        hit: rec.range_m.is_some(),
    }
}

/// The FIG. 6-style top view of an open-loop run: the scene's obstacles and mission
/// waypoints, the path flown (NED positions) and the beams of `shots`; no mapped points.
pub fn open_loop_top_view(
    scene: &Scene,
    title: String,
    path: &[[f64; 3]],
    shots: impl IntoIterator<Item = BeamLine>,
) -> TopView {
    TopView {
        title,
        obstacles: scene_footprints(scene),
        waypoints: scene
            .mission
            .waypoints
            .iter()
            .map(|w| (w.position.x, w.position.y))
            .collect(),
        path: path.iter().map(|p| (p[0], p[1])).collect(),
        beams: shots.into_iter().collect(),
        mapped_points: Vec::new(),
        path_label: None,
        compared: Vec::new(),
    }
}

/// Andrew's monotone chain; returns the hull counter-clockwise.
fn convex_hull(mut pts: Vec<(f64, f64)>) -> Vec<(f64, f64)> {
    pts.retain(|p| p.0.is_finite() && p.1.is_finite());
    pts.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
    pts.dedup();
    if pts.len() < 3 {
        return pts;
    }
    let cross = |o: (f64, f64), a: (f64, f64), b: (f64, f64)| {
        (a.0 - o.0) * (b.1 - o.1) - (a.1 - o.1) * (b.0 - o.0)
    };
    let mut hull: Vec<(f64, f64)> = Vec::with_capacity(pts.len() * 2);
    for pass in 0..2 {
        let start = hull.len();
        let iter: Box<dyn Iterator<Item = &(f64, f64)>> = if pass == 0 {
            Box::new(pts.iter())
        } else {
            Box::new(pts.iter().rev())
        };
        for &p in iter {
            while hull.len() >= start + 2
                && cross(hull[hull.len() - 2], hull[hull.len() - 1], p) <= 0.0
            {
                hull.pop();
            }
            hull.push(p);
        }
        hull.pop();
    }
    hull
}

/// Draws a top view to `path` (`.svg` or `.png`).
pub fn draw_top_view(view: &TopView, path: &Path) -> Result<(), PlotError> {
    draw_picture(view, path, (1000, 900))
}

impl Picture for TopView {
    fn render<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
        path: &Path,
        _format: Format,
    ) -> Result<(), PlotError> {
        let e = |x| draw_err(path, x);
        let (w, h) = root.dim_in_pixel();
        // Margins below: 60 px label area left and bottom, caption ~40 px.
        let aspect = (w as f64 - 80.0) / (h as f64 - 110.0);
        let (e0, e1, n0, n1) = bounds(self, aspect);
        let mut chart = ChartBuilder::on(root)
            .caption(&self.title, ("sans-serif", 22))
            .margin(15)
            .x_label_area_size(45)
            .y_label_area_size(60)
            .build_cartesian_2d(e0..e1, n0..n1)
            .map_err(e)?;
        chart
            .configure_mesh()
            .x_desc("y east [m]")
            .y_desc("x north [m]")
            .light_line_style(TRANSPARENT)
            .draw()
            .map_err(e)?;

        let obstacle_fill = RGBColor(120, 140, 170).mix(0.45);
        let obstacle_edge = RGBColor(60, 70, 90);
        for (name, f) in &self.obstacles {
            let label_at = match f {
                Footprint::Circle { centre, radius } => {
                    let ring: Vec<(f64, f64)> = (0..=48)
                        .map(|i| {
                            let a = i as f64 / 48.0 * std::f64::consts::TAU;
                            (centre.1 + radius * a.sin(), centre.0 + radius * a.cos())
                        })
                        .collect();
                    chart
                        .draw_series(std::iter::once(Polygon::new(
                            ring.clone(),
                            obstacle_fill.filled(),
                        )))
                        .map_err(e)?;
                    chart
                        .draw_series(std::iter::once(PathElement::new(ring, obstacle_edge)))
                        .map_err(e)?;
                    (centre.1 + radius, centre.0 + radius)
                }
                Footprint::Polygon(p) => {
                    let ring: Vec<(f64, f64)> = p.iter().map(|(n, ea)| (*ea, *n)).collect();
                    chart
                        .draw_series(std::iter::once(Polygon::new(
                            ring.clone(),
                            obstacle_fill.filled(),
                        )))
                        .map_err(e)?;
                    let mut closed = ring.clone();
                    if let Some(first) = ring.first() {
                        closed.push(*first);
                    }
                    chart
                        .draw_series(std::iter::once(PathElement::new(closed, obstacle_edge)))
                        .map_err(e)?;
                    ring.iter()
                        .copied()
                        .fold((f64::MIN, f64::MIN), |a, b| (a.0.max(b.0), a.1.max(b.1)))
                }
                Footprint::Segment(a, b) => {
                    let line = vec![(a.1, a.0), (b.1, b.0)];
                    chart
                        .draw_series(std::iter::once(PathElement::new(
                            line,
                            RGBColor(200, 120, 0).stroke_width(3),
                        )))
                        .map_err(e)?;
                    (b.1, b.0)
                }
            };
            chart
                .draw_series(std::iter::once(Text::new(
                    name.clone(),
                    label_at,
                    ("sans-serif", 13).into_font(),
                )))
                .map_err(e)?;
        }

        for b in &self.beams {
            let colour = if b.hit {
                BLACK.mix(0.55)
            } else {
                RED.mix(0.35)
            };
            chart
                .draw_series(std::iter::once(PathElement::new(
                    vec![(b.from.1, b.from.0), (b.to.1, b.to.0)],
                    colour,
                )))
                .map_err(e)?;
        }
        let hits = self
            .beams
            .iter()
            .filter(|b| b.hit)
            .map(|b| Circle::new((b.to.1, b.to.0), 2, BLACK.filled()));
        chart.draw_series(hits).map_err(e)?;
        if !self.mapped_points.is_empty() {
            chart
                .draw_series(
                    self.mapped_points
                        .iter()
                        .map(|p| Cross::new((p.1, p.0), 3, MAGENTA)),
                )
                .map_err(e)?
                .label("mapped points")
                .legend(|(x, y)| Cross::new((x, y), 3, MAGENTA));
        }

        if !self.waypoints.is_empty() {
            let pts: Vec<(f64, f64)> = self.waypoints.iter().map(|(n, ea)| (*ea, *n)).collect();
            chart
                .draw_series(std::iter::once(PathElement::new(
                    pts.clone(),
                    GREEN.mix(0.8).stroke_width(1),
                )))
                .map_err(e)?
                .label("mission")
                .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], GREEN));
            chart
                .draw_series(pts.iter().map(|p| {
                    EmptyElement::at(*p)
                        + plotters::element::Rectangle::new([(-4, -4), (4, 4)], BLACK.filled())
                }))
                .map_err(e)?;
        }
        for (i, (label, other)) in self.compared.iter().enumerate() {
            let colour = COMPARED[i % COMPARED.len()];
            let pts: Vec<(f64, f64)> = other.iter().map(|(n, ea)| (*ea, *n)).collect();
            chart
                .draw_series(DashedLineSeries::new(pts, 8, 5, colour.stroke_width(2)))
                .map_err(e)?
                .label(label.clone())
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2))
                });
        }
        if !self.path.is_empty() {
            let pts: Vec<(f64, f64)> = self.path.iter().map(|(n, ea)| (*ea, *n)).collect();
            chart
                .draw_series(std::iter::once(PathElement::new(
                    pts.clone(),
                    BLUE.stroke_width(2),
                )))
                .map_err(e)?
                .label(self.path_label.as_deref().unwrap_or("flown path"))
                .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLUE.stroke_width(2)));
            if let Some(start) = pts.first() {
                chart
                    .draw_series(std::iter::once(Circle::new(*start, 5, BLUE.filled())))
                    .map_err(e)?;
            }
        }
        draw_legend(&mut chart, SeriesLabelPosition::UpperLeft, path)
    }
}

/// Colours of compared flights: orange, then grey (blue is the main path's).
const COMPARED: [RGBColor; 2] = [RGBColor(230, 120, 0), RGBColor(110, 110, 110)];

/// Bounds (east min, east max, north min, north max) covering everything, padded
/// and widened so that one metre is as long on both axes.
fn bounds(view: &TopView, aspect: f64) -> (f64, f64, f64, f64) {
    let mut pts: Vec<(f64, f64)> = Vec::new();
    pts.extend(&view.path);
    for (_, other) in &view.compared {
        pts.extend(other);
    }
    pts.extend(&view.waypoints);
    for (_, f) in &view.obstacles {
        match f {
            Footprint::Circle { centre, radius } => {
                pts.push((centre.0 - radius, centre.1 - radius));
                pts.push((centre.0 + radius, centre.1 + radius));
            }
            Footprint::Polygon(p) => pts.extend(p),
            Footprint::Segment(a, b) => pts.extend([a, b]),
        }
    }
    // Beams reach up to 360 m; the paper's FIG. 5/6 shows them whole, so do we.
    for b in &view.beams {
        pts.extend([b.from, b.to]);
    }
    if pts.is_empty() {
        pts.push((0.0, 0.0));
    }
    let (mut n0, mut n1, mut e0, mut e1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for (n, e) in pts {
        n0 = n0.min(n);
        n1 = n1.max(n);
        e0 = e0.min(e);
        e1 = e1.max(e);
    }
    let pad = ((n1 - n0).max(e1 - e0) * 0.08).max(10.0);
    let (mut e0, mut e1, mut n0, mut n1) = (e0 - pad, e1 + pad, n0 - pad, n1 + pad);
    // Equal scale: widen the narrower axis (aspect = plot width / plot height).
    let (w, h) = (e1 - e0, n1 - n0);
    if w / h < aspect {
        let grow = (h * aspect - w) / 2.0;
        e0 -= grow;
        e1 += grow;
    } else {
        let grow = (w / aspect - h) / 2.0;
        n0 -= grow;
        n1 += grow;
    }
    (e0, e1, n0, n1)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hull_of_square_with_inner_point() {
        let h = convex_hull(vec![
            (0.0, 0.0),
            (1.0, 0.0),
            (1.0, 1.0),
            (0.0, 1.0),
            (0.5, 0.5),
        ]);
        assert_eq!(h.len(), 4);
        assert!(!h.contains(&(0.5, 0.5)));
    }

    #[test]
    fn bounds_have_equal_scale() {
        let view = TopView {
            path: vec![(0.0, 0.0), (100.0, 10.0)],
            ..Default::default()
        };
        let (e0, e1, n0, n1) = bounds(&view, 2.0);
        assert!(((e1 - e0) / (n1 - n0) - 2.0).abs() < 1e-9);
        assert!(e0 <= 0.0 && e1 >= 10.0 && n0 <= 0.0 && n1 >= 100.0);
    }

    #[test]
    fn svg_and_png_are_written() {
        let dir = std::env::temp_dir().join(format!("skybench-plot-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let view = TopView {
            title: "test".into(),
            obstacles: vec![(
                "pole".into(),
                Footprint::Circle {
                    centre: (50.0, 5.0),
                    radius: 2.0,
                },
            )],
            waypoints: vec![(0.0, 0.0), (100.0, 0.0)],
            path: vec![(0.0, 0.0), (50.0, 1.0), (100.0, 0.0)],
            beams: vec![BeamLine {
                from: (0.0, 0.0),
                to: (48.0, 5.0),
                hit: true,
            }],
            mapped_points: vec![(48.0, 5.0)],
            path_label: Some("after".into()),
            compared: vec![("before".into(), vec![(0.0, 0.0), (100.0, 0.0)])],
        };
        for name in ["t.svg", "t.png"] {
            let p = dir.join(name);
            draw_top_view(&view, &p).unwrap();
            assert!(
                std::fs::metadata(&p).unwrap().len() > 1000,
                "{name} too small"
            );
        }
        let svg = std::fs::read_to_string(dir.join("t.svg")).unwrap();
        assert!(svg.contains("pole") && svg.contains("north"));
        // A compared flight is drawn and named in the legend beside the main path's.
        let words: Vec<&str> = svg.lines().map(str::trim).collect();
        assert!(words.contains(&"before") && words.contains(&"after"));
        assert!(draw_top_view(&view, &dir.join("t.jpg")).is_err());
    }
}
