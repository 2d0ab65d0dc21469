//! TAB. 5 categories and the FIG. 14/15 section choice.

use skybench_saa::bezier::Vec2;
use skybench_saa::pattern::{
    Choice, SAFETY_THRESHOLD_S, Scenario, TurnCategory, plan, safety_time,
};

const V: f64 = 55.0 / 3.6;

#[test]
fn tab5_boundaries() {
    assert_eq!(TurnCategory::from_distance(0.0).unwrap(), TurnCategory::I);
    assert_eq!(
        TurnCategory::from_distance(149.999).unwrap(),
        TurnCategory::I
    );
    assert_eq!(
        TurnCategory::from_distance(150.0).unwrap(),
        TurnCategory::II
    );
    assert_eq!(
        TurnCategory::from_distance(299.999).unwrap(),
        TurnCategory::II
    );
    assert_eq!(
        TurnCategory::from_distance(300.0).unwrap(),
        TurnCategory::III
    );
    assert_eq!(
        TurnCategory::from_distance(398.0).unwrap(),
        TurnCategory::III
    );
    assert_eq!(TurnCategory::I.turn_rate_deg_s(), 18.0);
    assert_eq!(TurnCategory::II.turn_rate_deg_s(), 9.0);
    assert_eq!(TurnCategory::III.turn_rate_deg_s(), 5.0);
    assert!(TurnCategory::from_distance(-1.0).is_err());
    assert!(TurnCategory::from_distance(f64::NAN).is_err());
}

#[test]
fn safety_time_matches_paper_numbers() {
    // Paper: 18 m → 1.2 s, 50 m → 3.3 s at 55 km/h.
    assert!((safety_time(18.0, V) - 1.18).abs() < 0.01);
    assert!((safety_time(50.0, V) - 3.27).abs() < 0.01);
}

fn scenario(wp_x: f64) -> Scenario {
    Scenario::new(
        Vec2::new(152.0, 20.0),
        0.0,
        Vec2::new(550.0, 20.0),
        Vec2::new(wp_x, 20.0),
        V,
    )
}

#[test]
fn fig14_short_d_ob_wp_picks_two_sections() {
    let p = plan(&scenario(650.0)).unwrap();
    println!(
        "FIG. 14 (D_ob-WP = 100 m): whole d_min {:.1} m, t {:.2} s (paper ≈ 18 m, 1.2 s); two sections d_min {:.1} m, t {:.2} s; lengths {:.0} / {:.0} m; Q = ({:.1}, {:.1})",
        p.whole.min_distance_m,
        p.whole.safety_time_s,
        p.two.min_distance_m,
        p.two.safety_time_s,
        p.whole.length_m,
        p.two.length_m,
        p.turn_end.x,
        p.turn_end.y
    );
    assert_eq!(p.category, TurnCategory::III);
    assert!(p.whole.safety_time_s < SAFETY_THRESHOLD_S);
    assert!(p.two.safety_time_s >= SAFETY_THRESHOLD_S);
    assert!(p.whole.length_m < p.two.length_m);
    assert_eq!(p.choice, Choice::TwoSections);
    assert_eq!(p.sections.len(), 2);
    assert_eq!(p.safety_time_s, p.two.safety_time_s);
    // The sections join at the abeam point and end at the waypoint.
    assert!(p.sections[0].p[3].dist(p.abeam_point) < 1e-9);
    assert!(p.sections[1].p[3].dist(Vec2::new(650.0, 20.0)) < 1e-9);
}

#[test]
fn fig15_long_d_ob_wp_picks_whole_section() {
    let p = plan(&scenario(1050.0)).unwrap();
    println!(
        "FIG. 15 (D_ob-WP = 500 m): whole d_min {:.1} m, t {:.2} s (paper ≈ 50 m, 3.3 s); two sections d_min {:.1} m, t {:.2} s; lengths {:.0} / {:.0} m",
        p.whole.min_distance_m,
        p.whole.safety_time_s,
        p.two.min_distance_m,
        p.two.safety_time_s,
        p.whole.length_m,
        p.two.length_m
    );
    assert!(p.whole.safety_time_s >= SAFETY_THRESHOLD_S);
    assert!(p.whole.length_m < p.two.length_m);
    assert_eq!(p.choice, Choice::WholeSection);
    assert_eq!(p.sections.len(), 1);
    // Whole-section tangent at Q is the aircraft heading there (no kink).
    let h = p.sections[0].heading(0.0);
    assert!((h - p.turn_end_heading_rad).abs() < 1e-9);
}

#[test]
fn whole_section_gets_closer_as_waypoint_nears_obstacle() {
    let d: Vec<f64> = [1050.0, 850.0, 750.0, 650.0]
        .iter()
        .map(|&x| plan(&scenario(x)).unwrap().whole.min_distance_m)
        .collect();
    assert!(d.windows(2).all(|w| w[0] > w[1]), "{d:?}");
}

#[test]
fn bad_inputs_are_errors() {
    let mut s = scenario(650.0);
    s.speed_m_s = 0.0;
    assert!(plan(&s).is_err());
    let mut s = scenario(650.0);
    s.obstacle.x = f64::NAN;
    assert!(plan(&s).is_err());
}
