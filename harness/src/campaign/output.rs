//! What a campaign leaves in its output directory, and reading it back for a merge:
//!
//! ```text
//! DIR/campaign.json    the runs (parameters, outcome, evidence hash): the merge's input
//! DIR/stats.json|csv   the statistics (byte-identical for a merge of the partitions)
//! DIR/plots/*.svg|png  P(pass) per parameter with its band, heat maps
//! DIR/index.html       the report for people
//! DIR/scenes/*.toml    every expanded scene flown
//! DIR/runs/            the suite: evidence and pictures per run, its own index, JUnit, JSON
//! DIR/SHA256SUMS       every file above, written last
//! ```

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::stats::{self, CampaignStats};
use super::{FailureCause, ParamAxis, RunRecord, RunStatus, params_text};
use crate::suite::{Partition, SceneResult, SceneStatus, html, relative};

/// The runs file of a campaign directory.
pub const RESULTS_NAME: &str = "campaign.json";
/// Version of `campaign.json`'s layout.
pub const RESULTS_FORMAT: u32 = 1;

/// `campaign.json`: what one machine flew of a campaign.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CampaignResults {
    /// Layout version ([`RESULTS_FORMAT`]).
    pub format: u32,
    /// Campaign name.
    pub campaign: String,
    /// Its description.
    pub description: String,
    /// SHA-256 of the campaign file and its base scene.
    pub campaign_sha256: String,
    /// Git revision of the bench that flew it (`None` if unknown).
    pub code_revision: Option<String>,
    /// The bench's version.
    pub skybench_version: String,
    /// The share flown (`None`: the whole campaign, or a merge).
    pub partition: Option<Partition>,
    /// Runs in the whole campaign.
    pub total_runs: usize,
    /// Grid points the constraints left out.
    pub rejected: usize,
    /// The parameters and their bins.
    pub axes: Vec<ParamAxis>,
    /// The heat maps to draw.
    pub heat_maps: Vec<(String, String)>,
    /// The campaign's own pass criteria (`[expect]`), if any.
    #[serde(default)]
    pub expect: Option<super::file::CampaignExpect>,
    /// The runs flown here, by index.
    pub runs: Vec<RunRecord>,
}

/// The record of one flown run: the suite's result and the expansion's parameters.
pub fn record(run: &super::expand::Run, r: &SceneResult, out_dir: &Path) -> RunRecord {
    let status = match r.status {
        SceneStatus::Passed => RunStatus::Passed,
        SceneStatus::Failed => RunStatus::Failed,
        SceneStatus::Skipped => RunStatus::Skipped,
        SceneStatus::Error => RunStatus::Error,
    };
    let cause = (r.status == SceneStatus::Failed).then(|| {
        if crate::suite::sensor_limited(r) {
            FailureCause::SensorLimited
        } else {
            FailureCause::FlightSoftware
        }
    });
    let rel = |p: &Path| relative(p, out_dir);
    let evidence_sha256 = r.evidence.as_ref().and_then(|e| {
        r.outputs
            .iter()
            .find(|(p, _)| p == e)
            .map(|(_, s)| s.clone())
    });
    let top_view = r
        .report_dir
        .as_ref()
        .map(|d| d.join("top.svg"))
        .filter(|p| p.is_file())
        .map(|p| rel(&p));
    let finite = |x: Option<f64>| x.filter(|v| v.is_finite());
    RunRecord {
        index: run.index,
        name: run.name.clone(),
        params: run.params.clone(),
        scene_sha256: run.sha256.clone(),
        status,
        cause,
        min_safety_time_s: finite(r.min_safety_time_s),
        min_clearance_m: finite(r.min_clearance_m),
        min_clearance_obstacle: r.min_clearance_obstacle.clone(),
        sim_time_s: r.sim_time_s,
        message: r.message.clone(),
        evidence: r.evidence.as_deref().map(rel),
        evidence_sha256,
        top_view,
    }
}

/// The statistics of a campaign's results.
pub fn statistics(res: &CampaignResults) -> CampaignStats {
    stats::compute(
        &res.campaign,
        &res.campaign_sha256,
        res.code_revision.as_deref(),
        &res.axes,
        &res.heat_maps,
        &res.runs,
    )
}

/// The files written, with their SHA-256 as written, for `SHA256SUMS`.
pub type Written = Vec<(PathBuf, String)>;

/// Writes `campaign.json`, the statistics `st` (of `res`), the plots and `index.html`
/// into `dir`; returns what was written and what could not be (each naming the file).
pub fn write_reports(
    dir: &Path,
    res: &CampaignResults,
    st: &CampaignStats,
) -> (Written, Vec<String>) {
    let mut w = Writes::default();
    match serde_json::to_string_pretty(res) {
        Ok(text) => w.put(dir.join(RESULTS_NAME), (text + "\n").as_bytes()),
        Err(e) => w.errors.push(format!("{RESULTS_NAME}: NOT written: {e}")),
    }
    w.put(dir.join("stats.json"), stats::stats_json(st).as_bytes());
    w.put(dir.join("stats.csv"), stats::stats_csv(st).as_bytes());
    let plots = dir.join("plots");
    if let Err(e) = std::fs::create_dir_all(&plots) {
        w.errors
            .push(format!("{}: NOT written: {e}", plots.display()));
    }
    for p in &st.per_param {
        let title = format!(
            "{}: P(pass) against {}",
            res.campaign,
            axis_label(&p.name, &p.unit)
        );
        let stem = plots.join(format!("pass-rate-{}", p.name));
        w.picture(dir, &stem, title, |file, title| {
            crate::plot::draw_pass_rate(p, file, title)
        });
    }
    for pair in &st.pairs {
        let (Some(xs), Some(ys)) = (
            st.per_param.iter().find(|p| p.name == pair.x),
            st.per_param.iter().find(|p| p.name == pair.y),
        ) else {
            continue;
        };
        let title = format!(
            "{}: P(pass) over {} × {}",
            res.campaign,
            axis_label(&xs.name, &xs.unit),
            axis_label(&ys.name, &ys.unit)
        );
        let stem = plots.join(format!("heat-{}-{}", pair.x, pair.y));
        w.picture(dir, &stem, title, |file, title| {
            crate::plot::draw_heat_map(pair, xs, ys, file, title)
        });
    }
    let html = index_html(res, st, &w.pictures);
    w.put(dir.join("index.html"), html.as_bytes());
    (w.written, w.errors)
}

/// What `write_reports` has written (with the hash of each as written), what it could
/// not write, and the pictures the index shows (file relative to the directory, title).
#[derive(Default)]
struct Writes {
    written: Written,
    errors: Vec<String>,
    pictures: Vec<(String, String)>,
}

impl Writes {
    fn put(&mut self, path: PathBuf, bytes: &[u8]) {
        match crate::output::write_atomic(&path, bytes) {
            Ok(()) => self
                .written
                .push((path, crate::evidence::sha256_hex(bytes))),
            Err(e) => self
                .errors
                .push(format!("NOT written: {}", skybench::error_chain(&e))),
        }
    }

    /// Draws a picture as `STEM.svg`, which the index shows, and `STEM.png` beside it
    /// for documents that take no SVG.
    fn picture(
        &mut self,
        dir: &Path,
        stem: &Path,
        title: String,
        draw: impl Fn(&Path, &str) -> Result<(), crate::plot::PlotError>,
    ) {
        for ext in ["svg", "png"] {
            let file = PathBuf::from(format!("{}.{ext}", stem.display()));
            if let Err(e) = draw(&file, &title) {
                self.errors
                    .push(format!("NOT written: {}", skybench::error_chain(&e)));
                continue;
            }
            // The plot wrote the file itself: hash it as it is now.
            match std::fs::read(&file) {
                Ok(bytes) => self
                    .written
                    .push((file.clone(), crate::evidence::sha256_hex(&bytes))),
                Err(e) => self.errors.push(format!(
                    "{}: cannot read back what was written: {e}",
                    file.display()
                )),
            }
            if ext == "svg" {
                self.pictures.push((relative(&file, dir), title.clone()));
            }
        }
    }
}

fn axis_label(name: &str, unit: &str) -> String {
    if unit.is_empty() {
        name.to_string()
    } else {
        format!("{name} ({unit})")
    }
}

fn pct(x: impl Into<Option<f64>>) -> String {
    match x.into() {
        Some(v) if v.is_finite() => format!("{:.1} %", 100.0 * v),
        _ => "—".into(),
    }
}

fn opt(x: Option<f64>, unit: &str) -> String {
    match x {
        Some(v) if v.is_finite() => format!("{v:.2} {unit}"),
        _ => "—".into(),
    }
}

fn bin_row(out: &mut String, label: &str, b: &stats::BinStats) {
    let _ = writeln!(
        out,
        "<tr><td>{}</td><td>{}</td><td>{}</td><td>{} ({} fsw, {} sensor)</td><td>{}</td>\
         <td><b>{}</b></td><td>{} – {}</td><td>{} – {}</td><td>{}</td><td>{}</td><td>{}</td></tr>",
        html(label),
        b.runs,
        b.passed,
        b.failed,
        b.failed_flight_software,
        b.failed_sensor_limited,
        b.errors,
        pct(b.p_pass),
        pct(b.wilson[0]),
        pct(b.wilson[1]),
        pct(b.clopper_pearson[0]),
        pct(b.clopper_pearson[1]),
        pct(b.p_pass_feasible),
        opt(b.min_safety_time_s, "s"),
        opt(b.min_clearance_m, "m"),
    );
}

const BIN_HEADER: &str = "<tr><th>bin</th><th>runs</th><th>passed</th><th>failed</th>\
    <th>errors</th><th>P(pass)</th><th>Wilson 95 %</th><th>Clopper–Pearson 95 %</th>\
    <th>P(pass | feasible)</th><th>min safety t</th><th>min clearance</th></tr>";

/// The campaign's `index.html`: the overall result with its intervals, the pictures,
/// the table per parameter, the worst runs with their top views, and every run.
pub fn index_html(
    res: &CampaignResults,
    st: &CampaignStats,
    pictures: &[(String, String)],
) -> String {
    let mut out = String::new();
    let o = &st.overall;
    let _ = write!(
        out,
        "<!doctype html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>campaign {}</title>\n\
         <style>body{{font-family:sans-serif;margin:2em;max-width:80em}}table{{border-collapse:collapse;margin-bottom:1.5em}}\
         td,th{{border:1px solid #ccc;padding:3px 7px;text-align:left}}.passed{{color:#070}}.failed,.error{{color:#b00}}\
         figure{{display:inline-block;margin:0 1em 1em 0;vertical-align:top}}img{{width:520px}}code{{font-size:90%}}</style></head><body>\n\
         <h1>Campaign {}</h1>\n<p>{}</p>\n",
        html(&res.campaign),
        html(&res.campaign),
        html(&res.description)
    );
    let _ = writeln!(
        out,
        "<p><b>P(pass) = {}</b> ({} of {} scored runs), Wilson 95 % {} – {}, Clopper–Pearson 95 % {} – {}. \
         Failures: {} flight software, {} sensor-limited; {} could not run. \
         P(pass | feasible) = {} (sensor-limited failures left out: the flight software's own rate).</p>",
        pct(o.p_pass),
        o.passed,
        o.passed + o.failed,
        pct(o.wilson[0]),
        pct(o.wilson[1]),
        pct(o.clopper_pearson[0]),
        pct(o.clopper_pearson[1]),
        o.failed_flight_software,
        o.failed_sensor_limited,
        o.errors,
        pct(o.p_pass_feasible),
    );
    let _ = writeln!(
        out,
        "<p>{} runs{}; campaign sha256 <code>{}</code>; revision <code>{}</code>; skybench {}. \
         Machine-readable: <a href=\"stats.json\">stats.json</a>, <a href=\"stats.csv\">stats.csv</a>, \
         <a href=\"{RESULTS_NAME}\">{RESULTS_NAME}</a>; every run: <a href=\"runs/index.html\">runs/index.html</a>, \
         <a href=\"runs/junit.xml\">JUnit</a>; checksums: <a href=\"SHA256SUMS\">SHA256SUMS</a>.</p>",
        res.runs.len(),
        if res.rejected > 0 {
            format!(
                " ({} grid points left out by the constraints)",
                res.rejected
            )
        } else {
            String::new()
        },
        html(&res.campaign_sha256),
        html(res.code_revision.as_deref().unwrap_or("unknown")),
        html(&res.skybench_version),
    );
    for (file, title) in pictures {
        let _ = writeln!(
            out,
            "<figure><a href=\"{f}\"><img src=\"{f}\" alt=\"{t}\"></a><figcaption>{t}</figcaption></figure>",
            f = html(file),
            t = html(title)
        );
    }
    for p in &st.per_param {
        let _ = writeln!(
            out,
            "<h2>By {}</h2>\n<table>{BIN_HEADER}",
            html(&axis_label(&p.name, &p.unit))
        );
        for b in &p.bins {
            bin_row(&mut out, &b.label, b);
        }
        out.push_str("</table>\n");
    }
    let by_index = |i: usize| res.runs.iter().find(|r| r.index == i);
    let worst: Vec<&RunRecord> = st.worst_runs.iter().filter_map(|&i| by_index(i)).collect();
    if !worst.is_empty() {
        out.push_str("<h2>Worst runs</h2>\n");
        for r in worst {
            let caption = format!(
                "{}: {} — {}; min safety t {}, min clearance {}",
                r.name,
                status_word(r.status),
                params_text(&r.params),
                opt(r.min_safety_time_s, "s"),
                opt(r.min_clearance_m, "m")
            );
            match &r.top_view {
                Some(tv) => {
                    let _ = writeln!(
                        out,
                        "<figure><a href=\"{f}\"><img src=\"{f}\" alt=\"top view of {n}\"></a>\
                         <figcaption>{c}</figcaption></figure>",
                        f = html(tv),
                        n = html(&r.name),
                        c = html(&caption)
                    );
                }
                None => {
                    let _ = writeln!(out, "<p>{}</p>", html(&caption));
                }
            }
        }
    }
    out.push_str(
        "<h2>Every run</h2>\n<table><tr><th>run</th><th>parameters</th><th>verdict</th>\
         <th>cause</th><th>min safety t</th><th>min clearance</th><th>evidence (sha256)</th><th>message</th></tr>\n",
    );
    for r in &res.runs {
        let evidence = match (&r.evidence, &r.evidence_sha256) {
            (Some(e), Some(s)) => format!(
                "<a href=\"{}\">{}</a> <code>{}…</code>",
                html(e),
                html(e),
                html(s.get(..12).unwrap_or(s))
            ),
            (Some(e), None) => format!("<a href=\"{}\">{}</a>", html(e), html(e)),
            _ => "—".into(),
        };
        let _ = writeln!(
            out,
            "<tr><td><a href=\"scenes/{n}.toml\">{n}</a></td><td>{}</td><td class=\"{}\">{}</td><td>{}</td>\
             <td>{}</td><td>{}</td><td>{evidence}</td><td>{}</td></tr>",
            html(&params_text(&r.params)),
            status_class(r.status),
            status_word(r.status),
            match r.cause {
                Some(FailureCause::FlightSoftware) => "flight software",
                Some(FailureCause::SensorLimited) => "sensor-limited",
                None => "",
            },
            opt(r.min_safety_time_s, "s"),
            opt(r.min_clearance_m, "m"),
            html(&r.message),
            n = html(&r.name),
        );
    }
    out.push_str("</table>\n</body></html>\n");
    out
}

fn status_word(s: RunStatus) -> &'static str {
    match s {
        RunStatus::Passed => "PASS",
        RunStatus::Failed => "FAIL",
        RunStatus::Skipped => "SKIP",
        RunStatus::Error => "ERROR",
    }
}

fn status_class(s: RunStatus) -> &'static str {
    match s {
        RunStatus::Passed => "passed",
        RunStatus::Failed => "failed",
        RunStatus::Skipped => "skipped",
        RunStatus::Error => "error",
    }
}

/// The text summary printed at the end of `campaign run` and `merge`: overall, then
/// one line per bin of each parameter.
pub fn summary_text(st: &CampaignStats) -> String {
    let mut out = String::new();
    let line = |out: &mut String, label: &str, b: &stats::BinStats| {
        let _ = writeln!(
            out,
            "  {label:<24} {:>3}/{:<3} passed  P = {:>7}  [{:>7}, {:>7}]  fsw {:>2}  sensor {:>2}  errors {:>2}  min t {}",
            b.passed,
            b.passed + b.failed,
            pct(b.p_pass),
            pct(b.wilson[0]),
            pct(b.wilson[1]),
            b.failed_flight_software,
            b.failed_sensor_limited,
            b.errors,
            opt(b.min_safety_time_s, "s"),
        );
    };
    let _ = writeln!(
        out,
        "campaign {}: P(pass) with Wilson 95 % intervals",
        st.name
    );
    line(&mut out, "(all)", &st.overall);
    for p in &st.per_param {
        let _ = writeln!(out, " by {}:", axis_label(&p.name, &p.unit));
        for b in &p.bins {
            line(&mut out, &b.label, b);
        }
    }
    out
}

/// The campaign's `[expect]` checked against its statistics: one line per criterion
/// ("P(pass) 83.3 % ≥ 80.0 %: holds") and whether all hold. No criteria: `None`.
pub fn judge(res: &CampaignResults, st: &CampaignStats) -> Option<(Vec<String>, bool)> {
    let e = res.expect?;
    let o = &st.overall;
    let mut lines = Vec::new();
    let mut all = true;
    for (name, got, min) in [
        ("P(pass)", o.p_pass, e.p_pass_min),
        (
            "P(pass | feasible)",
            o.p_pass_feasible,
            e.p_pass_feasible_min,
        ),
        (
            "P(pass) Wilson 95 % lower bound",
            (o.passed + o.failed > 0).then_some(o.wilson[0]),
            e.p_pass_lower_bound_min,
        ),
    ] {
        let Some(min) = min else { continue };
        // No scored run gives NaN: that is not evidence of anything, so it fails.
        let holds = got.is_some_and(|g| g.is_finite() && g >= min);
        all &= holds;
        lines.push(format!(
            "{name} {} ≥ {}: {}",
            pct(got),
            pct(min),
            if holds { "holds" } else { "FAILS" }
        ));
    }
    Some((lines, all))
}
