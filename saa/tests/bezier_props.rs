//! Bézier curve properties: endpoints, tangents, arc length, curvature.

use skybench_saa::bezier::{ArcLengthTable, CubicBezier, Vec2};

fn s_curve() -> CubicBezier {
    CubicBezier::new(
        Vec2::new(0.0, 0.0),
        Vec2::new(40.0, 80.0),
        Vec2::new(90.0, -30.0),
        Vec2::new(120.0, 10.0),
    )
    .unwrap()
}

fn close(a: Vec2, b: Vec2, tol: f64) -> bool {
    a.dist(b) <= tol
}

#[test]
fn endpoints_and_end_tangents() {
    let c = s_curve();
    let [p0, p1, p2, p3] = c.p;
    assert!(close(c.point(0.0), p0, 1e-12));
    assert!(close(c.point(1.0), p3, 1e-12));
    assert!(close(c.derivative(0.0), (p1 - p0) * 3.0, 1e-12));
    assert!(close(c.derivative(1.0), (p3 - p2) * 3.0, 1e-12));
    assert!(close(
        c.second_derivative(0.0),
        (p2 - p1 * 2.0 + p0) * 6.0,
        1e-12
    ));
    // Bernstein form: B(1/2) = (P0 + 3P1 + 3P2 + P3) / 8.
    assert!(close(
        c.point(0.5),
        (p0 + p1 * 3.0 + p2 * 3.0 + p3) * 0.125,
        1e-12
    ));
}

#[test]
fn derivative_matches_finite_difference() {
    let c = s_curve();
    for &t in &[0.1, 0.37, 0.8] {
        let h = 1e-6;
        let fd = (c.point(t + h) - c.point(t - h)) * (0.5 / h);
        assert!(close(fd, c.derivative(t), 1e-5));
        let fd2 = (c.derivative(t + h) - c.derivative(t - h)) * (0.5 / h);
        assert!(close(fd2, c.second_derivative(t), 1e-4));
    }
}

#[test]
fn length_against_dense_polyline() {
    let c = s_curve();
    let n = 200_000;
    let poly: f64 = (0..n)
        .map(|i| {
            c.point(i as f64 / n as f64)
                .dist(c.point((i + 1) as f64 / n as f64))
        })
        .sum();
    let l = c.length();
    assert!((l - poly).abs() / l < 1e-8, "{l} vs {poly}");
    let table = ArcLengthTable::new(&c, 64).unwrap();
    assert!((table.length() - l).abs() / l < 1e-10);
}

#[test]
fn equal_arc_length_sampling() {
    let c = s_curve();
    let table = ArcLengthTable::new(&c, 64).unwrap();
    let n = 50;
    let pts = table.sample_equal(n).unwrap();
    assert_eq!(pts.len(), n + 1);
    let ds = table.length() / n as f64;
    for w in pts.windows(2) {
        let seg = c.length_between(w[0].0, w[1].0);
        assert!((seg - ds).abs() / ds < 1e-3, "{seg} vs {ds}");
    }
    assert!(close(pts[0].1, c.p[0], 1e-9));
    assert!(close(pts[n].1, c.p[3], 1e-9));
}

#[test]
fn curvature_of_a_quarter_circle_approximation() {
    // Standard cubic approximation of a unit-radius quarter circle, scaled to R.
    let r = 50.0;
    let k = 0.552_284_749_8 * r;
    let c = CubicBezier::new(
        Vec2::new(r, 0.0),
        Vec2::new(r, k),
        Vec2::new(k, r),
        Vec2::new(0.0, r),
    )
    .unwrap();
    // The cubic circle approximation is within ~2.2 % in curvature.
    for i in 0..=10 {
        let t = i as f64 / 10.0;
        assert!(
            (c.curvature(t) - 1.0 / r).abs() < 0.03 / r,
            "t={t} κ={}",
            c.curvature(t)
        );
    }
    // Straight line: zero curvature.
    let line = CubicBezier::new(
        Vec2::new(0.0, 0.0),
        Vec2::new(1.0, 1.0),
        Vec2::new(2.0, 2.0),
        Vec2::new(3.0, 3.0),
    )
    .unwrap();
    assert!(line.curvature(0.3).abs() < 1e-12);
}

#[test]
fn turn_rate_check_reports_violating_t() {
    let r = 50.0;
    let k = 0.552_284_749_8 * r;
    let c = CubicBezier::new(
        Vec2::new(r, 0.0),
        Vec2::new(r, k),
        Vec2::new(k, r),
        Vec2::new(0.0, r),
    )
    .unwrap();
    let v = 15.0;
    // ω = V/R·1.1 flies it; V/R·0.5 does not.
    assert!(c.turn_rate_violation(v / r * 1.1, v).unwrap().is_none());
    let bad = c
        .turn_rate_violation(v / r * 0.5, v)
        .unwrap()
        .expect("violation");
    assert!((0.0..=1.0).contains(&bad.t));
    assert!(bad.curvature > bad.limit);
    assert!(c.turn_rate_violation(0.0, v).is_err());
}

#[test]
fn from_pose_respects_curvature_limit() {
    let kappa = (5f64).to_radians() / 15.28;
    let pc = CubicBezier::from_pose(
        Vec2::new(0.0, 0.0),
        0.0,
        Vec2::new(400.0, 60.0),
        Some(0.0),
        kappa,
    )
    .unwrap();
    assert!(pc.within_limit);
    assert!(pc.max_curvature <= kappa);
    assert!((pc.curve.heading(0.0)).abs() < 1e-12);
    assert!((pc.curve.heading(1.0)).abs() < 1e-12);
    // Free end heading: mirrored about the chord, like a circular arc.
    let free = CubicBezier::from_pose(Vec2::new(0.0, 0.0), 0.0, Vec2::new(100.0, 100.0), None, 1.0)
        .unwrap();
    assert!((free.curve.heading(1.0) - std::f64::consts::FRAC_PI_2).abs() < 1e-9);
    // Too tight: reported, not hidden.
    let tight = CubicBezier::from_pose(
        Vec2::new(0.0, 0.0),
        0.0,
        Vec2::new(10.0, 30.0),
        Some(0.0),
        1e-3,
    )
    .unwrap();
    assert!(!tight.within_limit);
    assert!(
        CubicBezier::from_pose(Vec2::new(1.0, 1.0), 0.0, Vec2::new(1.0, 1.0), None, 1.0).is_err()
    );
}

#[test]
fn min_distance_to_point() {
    let line = CubicBezier::new(
        Vec2::new(0.0, 0.0),
        Vec2::new(10.0, 0.0),
        Vec2::new(20.0, 0.0),
        Vec2::new(30.0, 0.0),
    )
    .unwrap();
    let (t, d) = line.min_distance(Vec2::new(12.0, 5.0));
    assert!((d - 5.0).abs() < 1e-9);
    assert!((t - 0.4).abs() < 1e-6);
    assert!(
        CubicBezier::new(
            Vec2::new(f64::NAN, 0.0),
            Vec2::default(),
            Vec2::default(),
            Vec2::default()
        )
        .is_err()
    );
}
