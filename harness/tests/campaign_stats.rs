//! Campaign statistics (`campaign::stats`) and their pictures (`plot::draw_pass_rate`,
//! `plot::draw_heat_map`): intervals against published values, binning, the
//! sensor-limited split, what P(pass) counts, percentiles, order independence, and
//! pictures of small and empty campaigns.

use std::collections::BTreeMap;
use std::path::Path;

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use skybench_harness::campaign::stats::{
    CampaignStats, PairStats, Z_95, clopper_pearson, compute, stats_csv, stats_json,
    wilson_interval,
};
use skybench_harness::campaign::{
    Binning, FailureCause, ParamAxis, ParamValue, RunRecord, RunStatus,
};
use skybench_harness::plot::{PlotError, draw_heat_map, draw_pass_rate};

use crate::common::temp_dir;

fn close(got: (f64, f64), want: (f64, f64)) {
    let ok = (got.0 - want.0).abs() < 5e-5 && (got.1 - want.1).abs() < 5e-5;
    assert!(
        ok,
        "got [{:.6}, {:.6}], want [{}, {}]",
        got.0, got.1, want.0, want.1
    );
}

fn num(x: f64) -> ParamValue {
    ParamValue::Number(x)
}

fn text(s: &str) -> ParamValue {
    ParamValue::Text(s.into())
}

/// A run with `params`, `status` and the numbers the statistics read.
fn run(
    index: usize,
    params: &[(&str, ParamValue)],
    status: RunStatus,
    cause: Option<FailureCause>,
    safety: Option<f64>,
    clearance: Option<f64>,
) -> RunRecord {
    RunRecord {
        index,
        name: format!("run-{index:04}"),
        params: params
            .iter()
            .map(|(k, v)| (k.to_string(), v.clone()))
            .collect::<BTreeMap<_, _>>(),
        scene_sha256: "0".repeat(64),
        status,
        cause,
        min_safety_time_s: safety,
        min_clearance_m: clearance,
        min_clearance_obstacle: None,
        sim_time_s: Some(30.0),
        message: String::new(),
        evidence: None,
        evidence_sha256: None,
        top_view: None,
    }
}

fn passed(index: usize, params: &[(&str, ParamValue)]) -> RunRecord {
    run(
        index,
        params,
        RunStatus::Passed,
        None,
        Some(5.0),
        Some(10.0),
    )
}

fn values(name: &str, v: Vec<ParamValue>) -> ParamAxis {
    ParamAxis {
        name: name.into(),
        unit: "m".into(),
        binning: Binning::Values { values: v },
    }
}

fn edges(name: &str, e: &[f64]) -> ParamAxis {
    ParamAxis {
        name: name.into(),
        unit: "deg".into(),
        binning: Binning::Edges { edges: e.to_vec() },
    }
}

fn stats_of(axes: &[ParamAxis], runs: &[RunRecord]) -> CampaignStats {
    compute("test", &"a".repeat(64), Some("abc123"), axes, &[], runs)
}

#[test]
fn wilson_matches_known_values() {
    close(wilson_interval(8, 10, Z_95), (0.4902, 0.9433));
    close(wilson_interval(0, 10, Z_95), (0.0, 0.2775));
    close(wilson_interval(10, 10, Z_95), (0.7225, 1.0));
    close(wilson_interval(5, 10, Z_95), (0.2366, 0.7634));
    assert_eq!(wilson_interval(0, 10, Z_95).0, 0.0);
    assert_eq!(wilson_interval(10, 10, Z_95).1, 1.0);
    assert_eq!(wilson_interval(0, 0, Z_95), (0.0, 1.0));
    assert_eq!(wilson_interval(3, 0, Z_95), (0.0, 1.0));
    assert_eq!(wilson_interval(3, 5, f64::NAN), (0.0, 1.0));
    // More successes than trials is read as all of them.
    assert_eq!(wilson_interval(12, 10, Z_95), wilson_interval(10, 10, Z_95));
}

#[test]
fn clopper_pearson_matches_known_values() {
    close(clopper_pearson(8, 10, 0.05), (0.4439, 0.9748));
    close(clopper_pearson(0, 10, 0.05), (0.0, 0.3085));
    close(clopper_pearson(10, 10, 0.05), (0.6915, 1.0));
    close(clopper_pearson(1, 10, 0.05), (0.0025, 0.4450));
    // Larger n (reference: bisection of the incomplete beta at 30 digits, mpmath).
    close(clopper_pearson(500, 1000, 0.05), (0.468549, 0.531451));
    close(clopper_pearson(9990, 10000, 0.05), (0.998162, 0.999520));
    assert_eq!(clopper_pearson(0, 0, 0.05), (0.0, 1.0));
    for alpha in [0.0, 1.0, -0.5, 2.0, f64::NAN, f64::INFINITY] {
        assert_eq!(clopper_pearson(4, 10, alpha), (0.0, 1.0), "alpha {alpha}");
    }
    assert_eq!(clopper_pearson(12, 10, 0.05), clopper_pearson(10, 10, 0.05));
    // A tiny alpha still ends (statrs's own inverse would not) and stays ordered.
    let (lo, hi) = clopper_pearson(200, 202, 1e-300);
    assert!((0.0..hi).contains(&lo) && hi <= 1.0, "[{lo}, {hi}]");
    // Exact is never narrower than Wilson at these counts.
    for k in 0..=20 {
        let (c, w) = (clopper_pearson(k, 20, 0.05), wilson_interval(k, 20, Z_95));
        assert!(
            c.0 <= w.0 + 1e-12 && c.1 >= w.1 - 1e-12,
            "k {k}: {c:?} vs {w:?}"
        );
    }
}

#[test]
fn bins_by_value_count_unlisted_values_as_unbinned() {
    let axes = [values(
        "distance",
        vec![num(100.0), num(150.0), text("far")],
    )];
    let runs = vec![
        passed(0, &[("distance", num(100.0))]),
        passed(1, &[("distance", num(100.0))]),
        passed(2, &[("distance", num(150.0))]),
        passed(3, &[("distance", num(175.0))]), // not listed
        passed(4, &[("distance", text("far"))]),
        passed(5, &[("distance", text("100"))]), // a text never equals a number
        passed(6, &[("other", num(1.0))]),       // without the parameter
    ];
    let s = stats_of(&axes, &runs);
    let p = &s.per_param[0];
    let counts: Vec<usize> = p.bins.iter().map(|b| b.runs).collect();
    assert_eq!(counts, [2, 1, 1]);
    assert_eq!(p.unbinned, 3);
    assert_eq!(s.overall.runs, 7);
    assert_eq!(p.bins[0].label, "100");
    assert_eq!((p.bins[0].lo, p.bins[0].hi), (Some(100.0), Some(100.0)));
    assert_eq!((p.bins[2].lo, p.bins[2].hi), (None, None));
}

#[test]
fn bins_by_edges_close_the_last_edge() {
    let axes = [edges("bearing", &[0.0, 10.0, 20.0])];
    let at = |i, x| passed(i, &[("bearing", num(x))]);
    let runs = vec![
        at(0, 0.0),
        at(1, 9.99),
        at(2, 10.0),
        at(3, 20.0), // the last edge belongs to the last bin
        at(4, 20.5),
        at(5, -1.0),
        at(6, f64::NAN),
    ];
    let s = stats_of(&axes, &runs);
    let p = &s.per_param[0];
    assert_eq!(p.bins.iter().map(|b| b.runs).collect::<Vec<_>>(), [2, 2]);
    assert_eq!(p.unbinned, 3);
    assert_eq!(p.bins[0].label, "0–10");
    assert_eq!((p.bins[1].lo, p.bins[1].hi), (Some(10.0), Some(20.0)));
}

#[test]
fn sensor_limited_failures_are_split_out_of_the_feasible_rate() {
    let f = |i, cause| run(i, &[], RunStatus::Failed, cause, Some(0.5), Some(1.0));
    let mut runs: Vec<RunRecord> = (0..6).map(|i| passed(i, &[])).collect();
    runs.push(f(6, Some(FailureCause::FlightSoftware)));
    runs.push(f(7, Some(FailureCause::SensorLimited)));
    runs.push(f(8, Some(FailureCause::SensorLimited)));
    runs.push(f(9, None)); // not attributed: the flight software's
    let b = stats_of(&[], &runs).overall;
    assert_eq!((b.passed, b.failed), (6, 4));
    assert_eq!((b.failed_flight_software, b.failed_sensor_limited), (2, 2));
    assert_eq!((b.feasible, b.feasible_passed), (8, 6));
    assert_eq!(b.p_pass, Some(0.6));
    assert_eq!(b.p_pass_feasible, Some(0.75));
    let (lo, hi) = wilson_interval(6, 8, Z_95);
    assert_eq!(b.feasible_wilson, [lo, hi]);
}

#[test]
fn errors_and_skips_are_counted_but_not_in_p_pass() {
    let mut runs: Vec<RunRecord> = (0..3).map(|i| passed(i, &[])).collect();
    runs.push(run(3, &[], RunStatus::Failed, None, Some(0.1), Some(0.2)));
    runs.push(run(4, &[], RunStatus::Error, None, None, None));
    runs.push(run(5, &[], RunStatus::Error, None, Some(0.01), Some(0.01)));
    runs.push(run(6, &[], RunStatus::Skipped, None, None, None));
    let s = stats_of(&[], &runs);
    let b = &s.overall;
    assert_eq!((b.runs, b.errors, b.skipped), (7, 2, 1));
    assert_eq!(b.p_pass, Some(0.75));
    let (lo, hi) = wilson_interval(3, 4, Z_95);
    assert_eq!(b.wilson, [lo, hi]);
    let (lo, hi) = clopper_pearson(3, 4, 0.05);
    assert_eq!(b.clopper_pearson, [lo, hi]);
    // The errored run's numbers are not a flight's: the minimum is the failed run's.
    assert_eq!(b.min_safety_time_s, Some(0.1));
    assert_eq!(b.min_clearance_m, Some(0.2));
    let csv = stats_csv(&s);
    let all = csv.lines().nth(1).unwrap();
    assert!(
        all.starts_with("(all),(all),,,7,3,1,1,0,2,0.7500,"),
        "{all}"
    );
}

#[test]
fn percentiles_are_nearest_rank_over_finite_values() {
    // Safety times 1..=20 s, plus one run never in the safety zone (∞, stored as
    // None), one ∞ held in memory, and a NaN: those three have no value.
    let mut runs: Vec<RunRecord> = (1..=20)
        .map(|i| {
            let t = f64::from(i as u32);
            run(i, &[], RunStatus::Passed, None, Some(t), Some(2.0 * t))
        })
        .collect();
    runs.push(run(21, &[], RunStatus::Passed, None, None, Some(100.0)));
    runs.push(run(
        22,
        &[],
        RunStatus::Passed,
        None,
        Some(f64::INFINITY),
        None,
    ));
    runs.push(run(23, &[], RunStatus::Passed, None, Some(f64::NAN), None));
    let b = stats_of(&[], &runs).overall;
    assert_eq!(b.min_safety_time_s, Some(1.0));
    // ⌈0.05 · 20⌉ = 1, ⌈0.5 · 20⌉ = 10.
    assert_eq!(b.p05_safety_time_s, Some(1.0));
    assert_eq!(b.p50_safety_time_s, Some(10.0));
    // 21 clearances (2..=40 and 100): ⌈0.05 · 21⌉ = 2.
    assert_eq!(b.min_clearance_m, Some(2.0));
    assert_eq!(b.p05_clearance_m, Some(4.0));
    let none = stats_of(&[], &[run(0, &[], RunStatus::Passed, None, None, None)]).overall;
    assert_eq!(
        (none.min_safety_time_s, none.p50_safety_time_s),
        (None, None)
    );
}

#[test]
fn worst_runs_are_failures_first_then_lowest_safety_time() {
    let axes = [values("side", vec![text("left"), text("right")])];
    let l = [("side", text("left"))];
    let r = [("side", text("right"))];
    let runs = vec![
        run(0, &l, RunStatus::Passed, None, Some(0.2), Some(1.0)),
        run(1, &l, RunStatus::Failed, None, Some(3.0), Some(1.0)),
        run(2, &l, RunStatus::Failed, None, None, Some(1.0)),
        run(3, &l, RunStatus::Passed, None, Some(0.1), Some(1.0)),
        run(4, &l, RunStatus::Error, None, Some(0.0), None),
        run(5, &r, RunStatus::Passed, None, Some(0.1), Some(1.0)),
        run(6, &r, RunStatus::Failed, None, Some(3.0), Some(1.0)),
        run(7, &r, RunStatus::Passed, None, None, Some(1.0)),
    ];
    let s = stats_of(&axes, &runs);
    // Failed by safety time (∞ last), ties by index; errors are not flights.
    assert_eq!(s.per_param[0].bins[0].worst, [1, 2, 3]);
    assert_eq!(s.per_param[0].bins[1].worst, [6, 5, 7]);
    assert_eq!(s.worst_runs, [1, 6, 2, 3, 5]);
}

#[test]
fn pairs_cross_every_two_parameters_or_the_ones_asked_for() {
    let axes = [
        values("a", vec![num(1.0), num(2.0)]),
        edges("b", &[0.0, 1.0, 2.0, 3.0]),
        values("c", vec![text("x")]),
    ];
    let runs = vec![
        passed(0, &[("a", num(1.0)), ("b", num(0.5)), ("c", text("x"))]),
        passed(1, &[("a", num(2.0)), ("b", num(2.5)), ("c", text("x"))]),
        run(
            2,
            &[("a", num(2.0)), ("b", num(2.9))],
            RunStatus::Failed,
            None,
            None,
            None,
        ),
        passed(3, &[("a", num(9.0)), ("b", num(2.9))]), // a unbinned: in no a×b cell
    ];
    let s = stats_of(&axes, &runs);
    let names: Vec<(&str, &str)> = s.pairs.iter().map(|p| (&*p.x, &*p.y)).collect();
    assert_eq!(names, [("a", "b"), ("a", "c"), ("b", "c")]);
    let ab = &s.pairs[0];
    assert_eq!(
        (ab.cells.len(), ab.cells[0].len()),
        (3, 2),
        "[y_bin][x_bin]"
    );
    assert_eq!(ab.cells[0][0].runs, 1);
    assert_eq!((ab.cells[2][1].runs, ab.cells[2][1].passed), (2, 1));
    assert_eq!(ab.cells[2][1].label, "2 × 2–3");
    let total: usize = ab.cells.iter().flatten().map(|c| c.runs).sum();
    assert_eq!(total, 3);

    let asked = [
        ("c".to_string(), "a".to_string()),
        ("a".to_string(), "nope".to_string()),
        ("b".to_string(), "b".to_string()),
    ];
    let s = compute("t", "", None, &axes, &asked, &runs);
    assert_eq!(s.pairs.len(), 1);
    assert_eq!((s.pairs[0].x.as_str(), s.pairs[0].y.as_str()), ("c", "a"));
    assert_eq!((s.pairs[0].cells.len(), s.pairs[0].cells[0].len()), (2, 1));
}

/// A made-up campaign of `n` runs over three parameters with every kind of outcome.
fn random_campaign(n: usize, seed: u64) -> (Vec<ParamAxis>, Vec<RunRecord>) {
    let axes = vec![
        values(
            "distance",
            vec![num(50.0), num(100.0), num(150.0), num(200.0)],
        ),
        edges("bearing", &[-30.0, -10.0, 10.0, 30.0]),
        values(
            "material",
            vec![text("wood"), text("steel, painted"), text("glass")],
        ),
    ];
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let materials = ["wood", "steel, painted", "glass", "rope"];
    let runs = (0..n)
        .map(|i| {
            let d = [50.0, 100.0, 150.0, 200.0][rng.random_range(0..4)];
            let params = [
                ("distance", num(d)),
                ("bearing", num(rng.random_range(-35.0..35.0))),
                ("material", text(materials[rng.random_range(0..4)])),
            ];
            let (status, cause) = match rng.random_range(0..10) {
                0 => (RunStatus::Failed, Some(FailureCause::SensorLimited)),
                1 => (RunStatus::Failed, Some(FailureCause::FlightSoftware)),
                2 => (RunStatus::Error, None),
                3 => (RunStatus::Skipped, None),
                _ => (RunStatus::Passed, None),
            };
            let judged = matches!(status, RunStatus::Passed | RunStatus::Failed);
            let safety = (judged && rng.random_range(0..5) > 0).then(|| rng.random_range(0.0..9.0));
            let clearance = judged.then(|| rng.random_range(0.0..30.0));
            run(i, &params, status, cause, safety, clearance)
        })
        .collect();
    (axes, runs)
}

#[test]
fn stats_do_not_depend_on_the_order_of_the_runs() {
    let (axes, runs) = random_campaign(400, 16);
    let s = stats_of(&axes, &runs);
    let (json, csv) = (stats_json(&s), stats_csv(&s));
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let mut shuffled = runs.clone();
    for _ in 0..5 {
        // Fisher–Yates.
        for i in (1..shuffled.len()).rev() {
            shuffled.swap(i, rng.random_range(0..=i));
        }
        let t = stats_of(&axes, &shuffled);
        assert_eq!(stats_json(&t), json);
        assert_eq!(stats_csv(&t), csv);
    }
    // Two "partitions" concatenated the other way round, as a merge might read them.
    let (a, b) = runs.split_at(137);
    let merged: Vec<RunRecord> = b.iter().chain(a).cloned().collect();
    assert_eq!(stats_json(&stats_of(&axes, &merged)), json);
    // stats.json reads back as the same statistics.
    let back: CampaignStats = serde_json::from_str(&json).unwrap();
    assert_eq!(back, s);
}

#[test]
fn text_outputs_are_fixed_format() {
    let (axes, runs) = random_campaign(60, 3);
    let s = stats_of(&axes, &runs);
    let json = stats_json(&s);
    assert!(json.ends_with("}\n"));
    assert!(json.contains("\"campaign_sha256\": \"aaaa"));
    assert!(json.contains("\"code_revision\": \"abc123\""));
    let csv = stats_csv(&s);
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(
        lines[0],
        "param,bin,lo,hi,runs,passed,failed,failed_flight_software,failed_sensor_limited,\
         errors,p_pass,wilson_lo,wilson_hi,cp_lo,cp_hi,p_pass_feasible,feasible_wilson_lo,\
         feasible_wilson_hi,min_safety_time_s,p05_safety_time_s,min_clearance_m"
    );
    assert!(lines[1].starts_with("(all),(all),,,60,"));
    // Header, overall, 4 + 3 + 3 bins.
    assert_eq!(lines.len(), 2 + 4 + 3 + 3);
    assert!(lines[2].starts_with("distance,50,50,50,"), "{}", lines[2]);
    assert!(csv.contains("\nbearing,-30–-10,-30,-10,"));
    assert!(csv.contains("\nmaterial,\"steel, painted\",,,"));
    for line in &lines[1..] {
        // 21 fields, the quoted comma aside.
        let fields = line.replace("\"steel, painted\"", "x").split(',').count();
        assert_eq!(fields, 21, "{line}");
        let p_pass = line.replace("\"steel, painted\"", "x");
        let p_pass = p_pass.split(',').nth(10).unwrap();
        assert!(p_pass.is_empty() || (p_pass.len() == 6 && p_pass.as_bytes()[1] == b'.'));
    }
}

#[test]
fn zero_runs_give_whole_intervals_and_empty_values() {
    let axes = [values("d", vec![num(1.0)]), edges("e", &[0.0, 1.0])];
    let s = stats_of(&axes, &[]);
    let b = &s.overall;
    assert_eq!((b.runs, b.p_pass, b.p_pass_feasible), (0, None, None));
    assert_eq!((b.wilson, b.clopper_pearson), ([0.0, 1.0], [0.0, 1.0]));
    assert!(b.worst.is_empty() && s.worst_runs.is_empty());
    assert_eq!(s.pairs[0].cells[0][0].runs, 0);
    let json = stats_json(&s);
    assert!(json.contains("\"p_pass\": null"));
    let csv = stats_csv(&s);
    assert!(
        csv.contains(
            "\n(all),(all),,,0,0,0,0,0,0,,0.0000,1.0000,0.0000,1.0000,,0.0000,1.0000,,,\n"
        )
    );
    // No parameters at all.
    let s = stats_of(&[], &[]);
    assert!(s.per_param.is_empty() && s.pairs.is_empty());
    assert_eq!(stats_csv(&s).lines().count(), 2);
}

fn assert_svg(path: &Path, must: &[&str]) {
    let svg = std::fs::read_to_string(path).unwrap();
    assert!(
        svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"),
        "{path:?}"
    );
    for m in must {
        assert!(svg.contains(m), "{path:?} lacks {m:?}");
    }
}

fn assert_png(path: &Path) {
    let bytes = std::fs::read(path).unwrap();
    let img = image::load_from_memory_with_format(&bytes, image::ImageFormat::Png).unwrap();
    assert!(img.width() > 100 && img.height() > 100, "{path:?}");
}

#[test]
fn pass_rate_and_heat_map_pictures() {
    let dir = temp_dir("campaign-stats", "plots");
    // Empty bins: no run at 200 m, none in the first bearing bin.
    let axes = vec![
        values(
            "distance",
            vec![num(50.0), num(100.0), num(150.0), num(200.0)],
        ),
        edges("bearing", &[-90.0, -40.0, 0.0, 40.0]),
        values("material", vec![text("wood"), text("glass")]),
    ];
    let (_, mut runs) = random_campaign(80, 5);
    for r in &mut runs {
        if r.params.get("distance") == Some(&num(200.0)) {
            r.params.insert("distance".into(), num(150.0));
        }
    }
    let s = stats_of(&axes, &runs);
    assert_eq!(s.per_param[0].bins[3].runs, 0);
    assert_eq!(s.per_param[1].bins[0].runs, 0);
    for ext in ["svg", "png"] {
        for (k, p) in s.per_param.iter().enumerate() {
            let f = dir.join(format!("pass-{k}.{ext}"));
            draw_pass_rate(p, &f, &format!("P(pass) against {}", p.name)).unwrap();
        }
        let f = dir.join(format!("heat.{ext}"));
        draw_heat_map(
            &s.pairs[0],
            &s.per_param[0],
            &s.per_param[1],
            &f,
            "distance × bearing",
        )
        .unwrap();
        let f = dir.join(format!("heat-text.{ext}"));
        draw_heat_map(
            &s.pairs[2],
            &s.per_param[1],
            &s.per_param[2],
            &f,
            "bearing × material",
        )
        .unwrap();
    }
    assert_svg(
        &dir.join("pass-0.svg"),
        &["distance [m]", "P(pass)", "Wilson 95 %", "sensor-limited"],
    );
    assert_svg(&dir.join("pass-2.svg"), &["wood", "glass"]);
    assert_svg(
        &dir.join("heat.svg"),
        &["-40–0", "distance [m]", "bearing [deg]"],
    );
    let cell = &s.pairs[0].cells[1][0];
    assert_svg(
        &dir.join("heat.svg"),
        &[&format!("{}/{}", cell.passed, cell.runs)],
    );
    for f in ["pass-0", "pass-1", "pass-2", "heat", "heat-text"] {
        assert_png(&dir.join(format!("{f}.png")));
    }

    // Zero runs, one bin, no bins, a pair without cells: drawn, not a panic.
    let empty = stats_of(&axes, &[]);
    let one = stats_of(
        &[values("d", vec![num(7.0)])],
        &[passed(0, &[("d", num(7.0))])],
    );
    let no_bins = stats_of(&[edges("e", &[1.0])], &[passed(0, &[("e", num(1.0))])]);
    let mut hollow = empty.pairs[0].clone();
    hollow.cells.clear();
    for ext in ["svg", "png"] {
        draw_pass_rate(&empty.per_param[0], &dir.join(format!("e0.{ext}")), "empty").unwrap();
        draw_pass_rate(&empty.per_param[2], &dir.join(format!("e2.{ext}")), "empty").unwrap();
        draw_pass_rate(&one.per_param[0], &dir.join(format!("one.{ext}")), "one").unwrap();
        draw_pass_rate(
            &no_bins.per_param[0],
            &dir.join(format!("nb.{ext}")),
            "none",
        )
        .unwrap();
        let (x, y) = (&empty.per_param[0], &empty.per_param[1]);
        draw_heat_map(
            &empty.pairs[0],
            x,
            y,
            &dir.join(format!("he.{ext}")),
            "empty",
        )
        .unwrap();
        draw_heat_map(&hollow, x, y, &dir.join(format!("hh.{ext}")), "hollow").unwrap();
        // Axes that do not match the pair's cells only lose tick labels.
        let z = &no_bins.per_param[0];
        draw_heat_map(
            &s.pairs[0],
            z,
            z,
            &dir.join(format!("hm.{ext}")),
            "mismatch",
        )
        .unwrap();
    }
    assert_svg(&dir.join("e0.svg"), &["P(pass)"]);
    assert_svg(&dir.join("he.svg"), &["0/0"]);
    assert_png(&dir.join("e0.png"));
    assert_png(&dir.join("he.png"));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn picture_errors_name_the_file() {
    let s = stats_of(&[values("d", vec![num(1.0)])], &[]);
    let err = draw_pass_rate(&s.per_param[0], Path::new("/tmp/rate.jpeg"), "t").unwrap_err();
    assert!(matches!(err, PlotError::UnknownFormat { .. }));
    assert!(err.to_string().contains("/tmp/rate.jpeg"), "{err}");
    let missing = Path::new("/nonexistent-skybench-dir/rate.svg");
    let err = draw_pass_rate(&s.per_param[0], missing, "t").unwrap_err();
    assert!(
        err.to_string()
            .contains("/nonexistent-skybench-dir/rate.svg"),
        "{err}"
    );
    let p = &s.per_param[0];
    let pair = PairStats {
        x: "d".into(),
        y: "d".into(),
        cells: Vec::new(),
    };
    let err = draw_heat_map(&pair, p, p, missing, "t").unwrap_err();
    assert!(err.to_string().contains("rate.svg"), "{err}");
}
