//! The text of `summary.txt`: every figure's and table's numbers, ours beside
//! the paper's, with the differences explained.

use std::fmt::Write as _;

use super::PaperReport;
use super::astar::TableRow;
use super::bezier::BezierCase;
use super::turn::{
    PAPER_RATE_HZ, PAPER_SPEED_KMH, PAPER_TURN_DEG, PAPER_TURN_RATE_DPS, PAPER_TURN_S,
};

/// Column header of a TAB. 2–4 table, aligned with [`TableRow::text`].
const HEADER: &str = "Nodes  f(v)  g(v)  h(v)    P";

/// Renders the whole summary.
pub(crate) fn render(r: &PaperReport) -> String {
    let mut s = String::new();
    // Writing into a String cannot fail; the results are ignored on purpose.
    let _ = writeln!(s, "skybench paper — our numbers beside the paper's");
    let _ = writeln!(s, "================================================");
    let _ = writeln!(s);
    turn(&mut s, r);
    maps(&mut s, r);
    astar(&mut s, r);
    for c in &r.bezier {
        bezier(&mut s, c);
    }
    let _ = writeln!(s, "Decisions");
    for c in &r.bezier {
        let _ = writeln!(
            s,
            "  {} decision: {} (paper: {}){}",
            c.figure,
            c.choice,
            c.paper_choice,
            if c.choice == c.paper_choice {
                ""
            } else {
                "  ≠ DIFFERS"
            }
        );
    }
    let _ = writeln!(s);
    let _ = writeln!(s, "Files");
    for f in &r.files {
        let _ = writeln!(s, "  {f}");
    }
    s
}

fn row3(s: &mut String, what: &str, paper: &str, ours: &str) {
    let _ = writeln!(s, "  {what:<34} {paper:<26} {ours}");
}

fn turn(s: &mut String, r: &PaperReport) {
    let t = &r.turn;
    let _ = writeln!(
        s,
        "FIG. 5/6 — steady turn with beams (scene {}, seed {}; picture fig05-06-turn.svg/png)",
        t.scene, t.seed
    );
    row3(s, "quantity", "paper", "ours");
    row3(
        s,
        "speed V",
        &format!("≈ {PAPER_SPEED_KMH:.0} km/h"),
        &format!("{:.1} km/h = {:.3} m/s", t.speed_mps * 3.6, t.speed_mps),
    );
    row3(
        s,
        "turn rate ω",
        &format!("{PAPER_TURN_RATE_DPS:.0} °/s"),
        &format!("{:.1} °/s", t.turn_rate_dps),
    );
    row3(
        s,
        "radius V/ω",
        &format!("{:.2} m (V/ω, not printed)", t.radius_paper_m),
        &format!(
            "{:.2} m (V/ω); flown {:.2} m",
            t.radius_model_m, t.radius_flown_m
        ),
    );
    row3(
        s,
        "turn",
        &format!("{PAPER_TURN_DEG:.0}° in {PAPER_TURN_S:.0} s"),
        &format!(
            "{:.1}° in {:.1} s, {:.1}° in all; within 0.5° of 180° after {}",
            t.heading_change_deg,
            t.turn_duration_s,
            t.heading_change_total_deg,
            t.time_to_180_s
                .map_or_else(|| "never".to_string(), |v| format!("{v:.1} s"))
        ),
    );
    let _ = writeln!(
        s,
        "  {:<34} {:<26} the airframe's turn-rate lag τ = {:.1} s makes the heading trail by ω·τ = {:.1}° and catch up after the command ends",
        "",
        "",
        t.turn_lag_s,
        t.turn_rate_dps * t.turn_lag_s
    );
    row3(
        s,
        "sensor rate",
        &format!("{PAPER_RATE_HZ:.0} Hz"),
        &format!("{:.0} Hz", t.rate_hz),
    );
    row3(
        s,
        "shots / returns in the turn",
        "not given",
        &format!("{} / {}", t.shots_in_turn, t.returns_in_turn),
    );
    row3(
        s,
        "shots / returns, whole run",
        "not given",
        &format!("{} / {} over {:.0} s", t.shots, t.returns, t.duration_s),
    );
    let per: Vec<String> = t
        .returns_per_obstacle
        .iter()
        .map(|(k, v)| format!("{k} {v}"))
        .collect();
    let _ = writeln!(s, "  returns per obstacle: {}", per.join(", "));
    let _ = writeln!(
        s,
        "  eq. (5)/(6) points vs the true echo points: mean {:.2} m, max {:.2} m (the RS400's ±1 m)",
        t.eq5_mean_error_m, t.eq5_max_error_m
    );
    let _ = writeln!(s);
}

fn maps(s: &mut String, r: &PaperReport) {
    let m = &r.maps;
    let _ = writeln!(
        s,
        "FIG. 8 — occupancy maps (picture fig08-occupancy-maps.svg/png)"
    );
    let _ = writeln!(
        s,
        "  {} returns of the FIG. 5 run → eq. (5)/(6) → OccupancyGrid {} × {} cells of {:.0} m \
         (south-west corner x = {:.0} m, y = {:.0} m), {} occupied, {} outside",
        m.mapped_points,
        m.rows,
        m.cols,
        m.resolution_m,
        m.origin_m[0],
        m.origin_m[1],
        m.occupied_cells,
        m.points_outside
    );
    let _ = writeln!(
        s,
        "  normalised map n = min(d / {:.0} m, 1), one saturation for all three (the Euclidean maximum): \
         0 black on obstacles, 1 white far away; flight path in red",
        m.saturation_m
    );
    let _ = writeln!(
        s,
        "  {:<11} {:>10} {:>22} {:>13} {:>16} {:>16}",
        "metric",
        "max d [m]",
        format!("area d ≤ {:.1} m [m²]", m.danger_radius_m),
        "vs Euclidean",
        "mean d − d_E [m]",
        "max |d − d_E| [m]"
    );
    for st in &m.metrics {
        let _ = writeln!(
            s,
            "  {:<11} {:>10.1} {:>22.0} {:>13.3} {:>16.2} {:>16.2}",
            st.metric,
            st.max_distance_m,
            st.area_within_m2,
            st.area_ratio_to_euclidean,
            st.mean_diff_to_euclidean_m,
            st.max_abs_diff_to_euclidean_m
        );
    }
    let _ = writeln!(
        s,
        "  paper (§4.1.1): \"Unlike the representation by means of the Chessboard metric and \
         City-Block metric, the Euclidean metric do not show overvaluation in the resulting shade \
         from the transformation.\""
    );
    let find = |name: &str| m.metrics.iter().find(|x| x.metric == name);
    if let (Some(c), Some(b)) = (find("chessboard"), find("city-block")) {
        let _ = writeln!(
            s,
            "  ours: the danger radius d = 2 s · V marks {:.2}× the Euclidean area under chessboard \
             (d_chess ≤ d_E: square shades, danger overvalued by up to {:.1} m) and {:.2}× under \
             city-block (d_city ≥ d_E: diamond shades, off-axis distances overstated by up to {:.1} m). \
             Only the Euclidean map's shade is round around each return, like the true surroundings \
             in FIG. 6.",
            c.area_ratio_to_euclidean,
            c.max_abs_diff_to_euclidean_m,
            b.area_ratio_to_euclidean,
            b.max_abs_diff_to_euclidean_m
        );
    }
    let _ = writeln!(s);
}

fn table(s: &mut String, title: &str, ours: &[TableRow], paper: &[TableRow]) {
    let _ = writeln!(s, "{title}");
    let _ = writeln!(s, "  {:<28}   |  {:<28}", "ours", "paper");
    let _ = writeln!(s, "  {HEADER:>28}   |  {HEADER:>28}");
    let n = ours.len().max(paper.len());
    for i in 0..n {
        let o = ours.get(i).map_or_else(|| " ".repeat(28), TableRow::text);
        let p = paper.get(i).map_or_else(|| " ".repeat(28), TableRow::text);
        let mark = match (ours.get(i), paper.get(i)) {
            (Some(a), Some(b)) if a == b => "  same",
            (Some(a), Some(_)) if a.node == "S" => "  (the paper leaves S blank)",
            (Some(a), Some(_)) if a.node == "30" => "  ≠ paper misprint (see below)",
            _ => "  ≠",
        };
        let _ = writeln!(s, "  {o}   |  {p}{mark}");
    }
}

fn astar(s: &mut String, r: &PaperReport) {
    let a = &r.astar;
    let _ = writeln!(
        s,
        "TAB. 2–4, FIG. 11/12 — A* on the paper's 6 × 6 grid (picture fig11-12-astar.svg/png)"
    );
    let _ = writeln!(
        s,
        "  start S = node {}, goal G = node {}, obstacles {:?}; g: 10 straight / 14 diagonal, \
         h: city-block; nodes numbered row-major from the upper left, from 1",
        a.start_node, a.goal_node, a.obstacles
    );
    for line in a.grid.lines() {
        let _ = writeln!(s, "    {line}");
    }
    table(
        s,
        "TAB. 2 — open set (priority queue) after expanding S",
        &a.tab2_ours,
        &a.tab2_paper,
    );
    table(
        s,
        "TAB. 3 — closed set after the second expansion",
        &a.tab3_ours,
        &a.tab3_paper,
    );
    table(
        s,
        "TAB. 4 — completed closed set (nodes on the path)",
        &a.tab4_ours,
        &a.tab4_paper,
    );
    let full: Vec<String> = a.closed_full.iter().map(|r| r.node.clone()).collect();
    let path: Vec<String> = a
        .path
        .iter()
        .map(|&n| {
            if n == a.start_node {
                "S".to_string()
            } else {
                n.to_string()
            }
        })
        .collect();
    let _ = writeln!(s, "  path: {} (paper: S–15–16–23–30–36)", path.join("–"));
    let _ = writeln!(s, "  cost: {} (paper: 62)", a.cost);
    let _ = writeln!(
        s,
        "  nodes expanded: {}; our full closed set in closing order: {}",
        a.expanded,
        full.join(", ")
    );
    let _ = writeln!(
        s,
        "  node 21 (f = 74) ties with 16 and is expanded first by our LIFO tie-break; the paper's \
         TAB. 4 lists only the nodes on the path"
    );
    let _ = writeln!(
        s,
        "  misprint: the paper's TAB. 4 prints node 30 with g = 32, h = 30; its f = 62 fits only \
         g = g(23) + 14 = 52 and h = 10 (node 30 is one row above the goal 36). We show 62/52/10."
    );
    for d in &a.differences {
        let _ = writeln!(s, "  difference: {d}");
    }
    let _ = writeln!(s);
}

fn bezier(s: &mut String, c: &BezierCase) {
    let short = if c.figure == "FIG. 14" {
        "short"
    } else {
        "long"
    };
    let stem = if c.figure == "FIG. 14" {
        "fig14-bezier-short"
    } else {
        "fig15-bezier-long"
    };
    let _ = writeln!(
        s,
        "{} — Bézier sections for {short} D_ob-WP (scene {}; picture {stem}.svg/png)",
        c.figure, c.scene
    );
    let p = |v: [f64; 2]| format!("({:.0}, {:.0})", v[0], v[1]);
    let _ = writeln!(
        s,
        "  S {}, T {} (the paper's turning point), P {}, WP {}: D_ob-WP = {:.0} m, D = |P − T| = {:.0} m",
        p(c.start),
        p(c.turn_start),
        p(c.obstacle),
        p(c.waypoint),
        c.d_ob_wp_m,
        c.d_m
    );
    let _ = writeln!(
        s,
        "  turn: category {} at {:.0} °/s (paper: D = 398 m → 5 °/s) to Q ({:.1}, {:.1}), heading {:.1}°; abeam point A {}",
        c.category,
        c.turn_rate_dps,
        c.turn_end[0],
        c.turn_end[1],
        c.turn_end_heading_deg,
        p(c.abeam)
    );
    row3(s, "quantity", "paper", "ours");
    row3(
        s,
        "whole section (dashed) d_min",
        &format!("≈ {:.0} m", c.paper_min_distance_m),
        &format!("{:.1} m", c.whole.min_distance_m),
    );
    row3(
        s,
        "whole section safety time d_min/V",
        &format!("{:.1} s", c.paper_safety_time_s),
        &format!("{:.2} s", c.whole.safety_time_s),
    );
    row3(
        s,
        "two sections (solid) d_min",
        "not given",
        &format!("{:.1} m", c.two.min_distance_m),
    );
    row3(
        s,
        "two sections safety time",
        "not given",
        &format!("{:.2} s", c.two.safety_time_s),
    );
    row3(
        s,
        "length whole / two sections",
        "two sections longer",
        &format!("{:.0} m / {:.0} m", c.whole.length_m, c.two.length_m),
    );
    row3(
        s,
        "within the turn-rate limit",
        "not given",
        &format!(
            "whole {}, two sections {}",
            yes(c.whole.within_turn_rate),
            yes(c.two.within_turn_rate)
        ),
    );
    row3(
        s,
        &format!("decision (threshold {:.0} s)", c.threshold_s),
        &c.paper_choice,
        &c.choice,
    );
    let _ = writeln!(
        s,
        "  the paper gives no control points; ours come from pattern::plan (docs/saa-planning.md), \
         so d_min differs; the decision {} the paper's",
        if c.choice == c.paper_choice {
            "is"
        } else {
            "is NOT"
        }
    );
    let _ = writeln!(s);
}

fn yes(b: bool) -> &'static str {
    if b { "yes" } else { "no" }
}
