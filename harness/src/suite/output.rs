//! What a suite hands to people and CI: the summary table, JUnit XML and the JSON summary.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Component, Path, PathBuf};
use std::time::Duration;

use quick_junit::{NonSuccessKind, Property, Report, TestCase, TestCaseStatus, TestSuite};

use super::{SceneResult, SceneStatus, SuiteError, SuiteReport};

fn opt(v: Option<f64>, unit: &str) -> String {
    match v {
        Some(x) if x.is_finite() => format!("{x:.2} {unit}"),
        Some(_) => "∞".into(),
        None => "—".into(),
    }
}

fn status_word(s: SceneStatus) -> &'static str {
    match s {
        SceneStatus::Passed => "PASS",
        SceneStatus::Failed => "FAIL",
        SceneStatus::Skipped => "SKIP",
        SceneStatus::Error => "ERROR",
    }
}

/// Whether a scene failed only for reasons the attribution calls sensor-limited: every
/// failed criterion is attributed, and to the sensor. A failure with any criterion of
/// the flight software's, or none attributed (the FSW crashed, a waypoint missed on
/// its own), is the flight software's.
pub fn sensor_limited(r: &SceneResult) -> bool {
    r.status == SceneStatus::Failed
        && r.verdict.as_ref().is_some_and(|v| {
            let mut failed = v.failed().peekable();
            failed.peek().is_some()
                && failed.all(|c| {
                    c.attribution
                        .as_ref()
                        .is_some_and(|a| a.cause == crate::score::Cause::SensorLimited)
                })
        })
}

/// Runs that were feasible (all but the sensor-limited failures and those that did not
/// run) and how many of them passed: the flight software's own pass rate.
pub fn feasible_counts(rep: &SuiteReport) -> (usize, usize) {
    let ran = rep.count(SceneStatus::Passed) + rep.count(SceneStatus::Failed);
    let limited = rep.results.iter().filter(|r| sensor_limited(r)).count();
    (ran - limited, rep.count(SceneStatus::Passed))
}

/// "N passed, N failed (F flight software, S sensor-limited), N skipped, N could not run
/// — T s", as the table and the index end.
fn counts_line(rep: &SuiteReport) -> String {
    let failed = rep.count(SceneStatus::Failed);
    let limited = rep.results.iter().filter(|r| sensor_limited(r)).count();
    let split = if failed > 0 {
        format!(
            " ({} flight software, {limited} sensor-limited)",
            failed - limited
        )
    } else {
        String::new()
    };
    format!(
        "{} passed, {} failed{split}, {} skipped, {} could not run — {:.1} s{}",
        rep.count(SceneStatus::Passed),
        failed,
        rep.count(SceneStatus::Skipped),
        rep.count(SceneStatus::Error),
        rep.wall_time_s,
        if rep.interrupted {
            " (interrupted)"
        } else {
            ""
        }
    )
}

/// The cause column of a scene: the failed criteria's attribution in short
/// ("fsw", "sensor", "fsw+sensor"), "—" when there is none.
fn cause_word(r: &SceneResult) -> String {
    let w = r
        .verdict
        .as_ref()
        .map(|v| v.cause_short())
        .unwrap_or_default();
    if w.is_empty() { "—".into() } else { w }
}

/// The failed criteria's attributions, one line each ("criterion: cause (numbers)").
fn cause_lines(r: &SceneResult) -> Vec<String> {
    r.verdict
        .iter()
        .flat_map(|v| v.failed())
        .filter_map(|c| c.attribution.as_ref().map(|a| format!("{}: {a}", c.name)))
        .collect()
}

/// The table printed at the end of a suite: scene, verdict, cause (of a failure:
/// flight software or sensor-limited), min clearance, min safety-zone time, sim
/// duration, wall time; then one line per failed, skipped or broken scene (with its
/// causes); then totals.
pub fn summary_table(rep: &SuiteReport) -> String {
    let mut rows: Vec<[String; 7]> = vec![[
        "scene".into(),
        "verdict".into(),
        "cause".into(),
        "min clearance".into(),
        "min safety t".into(),
        "duration".into(),
        "wall".into(),
    ]];
    for r in &rep.results {
        rows.push([
            r.path.display().to_string(),
            status_word(r.status).into(),
            cause_word(r),
            opt(r.min_clearance_m, "m"),
            opt(r.min_safety_time_s, "s"),
            opt(r.sim_time_s, "s"),
            format!("{:.1} s", r.wall_time_s),
        ]);
    }
    let mut width = [0usize; 7];
    for row in &rows {
        for (w, c) in width.iter_mut().zip(row) {
            *w = (*w).max(c.chars().count());
        }
    }
    let mut out = String::new();
    for (i, row) in rows.iter().enumerate() {
        let mut line = String::new();
        for (k, (c, w)) in row.iter().zip(width).enumerate() {
            let pad = w.saturating_sub(c.chars().count());
            if k <= 2 {
                let _ = write!(line, "{c}{}  ", " ".repeat(pad));
            } else {
                let _ = write!(line, "{}{c}  ", " ".repeat(pad));
            }
        }
        out.push_str(line.trim_end());
        out.push('\n');
        if i == 0 {
            let total: usize = width.iter().sum::<usize>() + 2 * (width.len() - 1);
            out.push_str(&"-".repeat(total));
            out.push('\n');
        }
    }
    let notes: Vec<&SceneResult> = rep
        .results
        .iter()
        .filter(|r| r.status != SceneStatus::Passed || r.output_error.is_some())
        .collect();
    if !notes.is_empty() {
        out.push('\n');
        for r in notes {
            let _ = writeln!(
                out,
                "{} {}: {}",
                status_word(r.status),
                r.path.display(),
                r.message
            );
            for line in cause_lines(r) {
                let _ = writeln!(out, "  cause {line}");
            }
        }
    }
    let part = rep
        .partition
        .map(|p| {
            format!(
                " (partition {}/{} of {} scenes)",
                p.index, p.count, rep.discovered
            )
        })
        .unwrap_or_default();
    if !rep.output_errors.is_empty() {
        out.push('\n');
        for e in &rep.output_errors {
            let _ = writeln!(out, "OUTPUT {e}");
        }
    }
    let _ = writeln!(
        out,
        "\n{} scenes{part}: {}",
        rep.results.len(),
        counts_line(rep)
    );
    let (feasible, passed) = feasible_counts(rep);
    if feasible > 0 && rep.count(SceneStatus::Failed) > 0 {
        let _ = writeln!(
            out,
            "feasible (all but the sensor-limited failures): {passed} of {feasible} passed ({:.0} %)",
            100.0 * passed as f64 / feasible as f64
        );
    }
    out
}

/// `seconds` as a duration for JUnit, whatever the number (a NaN, negative or huge wall
/// time read back from a summary must not panic `Duration::from_secs_f64`).
fn junit_time(seconds: f64) -> Duration {
    Duration::try_from_secs_f64(seconds.max(0.0)).unwrap_or_default()
}

/// JUnit XML: one `<testsuite>` named after the suite, one `<testcase>` per scene
/// (classname = the scene's directory, name = its file stem). Failures carry the failed
/// criteria as message and every criterion as description; errors the load or run error;
/// skips their reason; `system-out` the FSW's last output lines.
pub fn junit_xml(rep: &SuiteReport) -> Result<String, SuiteError> {
    let mut suite = TestSuite::new(rep.name.as_str());
    suite.set_time(junit_time(rep.wall_time_s));
    if let Some(p) = rep.partition {
        suite.add_property(Property::new(
            "partition",
            format!("{}/{}", p.index, p.count),
        ));
    }
    for r in &rep.results {
        let status = match r.status {
            SceneStatus::Passed => TestCaseStatus::success(),
            SceneStatus::Skipped => {
                let mut s = TestCaseStatus::skipped();
                s.set_message(r.message.as_str());
                s
            }
            SceneStatus::Failed => {
                let mut s = TestCaseStatus::non_success(NonSuccessKind::Failure);
                let cause = cause_word(r);
                let message = if cause == "—" {
                    r.message.clone()
                } else {
                    format!("{} [cause: {cause}]", r.message)
                };
                s.set_message(message).set_type("verdict");
                if let Some(v) = &r.verdict {
                    let mut lines: Vec<String> = Vec::new();
                    for c in &v.criteria {
                        lines.push(format!("{} {c}", if c.passed { "✓" } else { "✗" }));
                        if let Some(a) = &c.attribution {
                            lines.push(format!("  cause: {a}"));
                        }
                    }
                    s.set_description(lines.join("\n"));
                }
                s
            }
            SceneStatus::Error => {
                let mut s = TestCaseStatus::non_success(NonSuccessKind::Error);
                s.set_message(r.message.as_str()).set_type("could_not_run");
                s
            }
        };
        let mut tc = TestCase::new(r.name.as_str(), status);
        tc.set_classname(r.group.as_str());
        tc.set_time(junit_time(r.wall_time_s));
        for (k, v) in [
            ("min_clearance_m", r.min_clearance_m),
            ("min_safety_time_s", r.min_safety_time_s),
            ("sim_time_s", r.sim_time_s),
        ] {
            if let Some(v) = v {
                tc.add_property(Property::new(k, format!("{v:.3}")));
            }
        }
        if let Some(c) = &r.clock {
            tc.add_property(Property::new("clock", c.as_str()));
        }
        if r.status == SceneStatus::Failed && cause_word(r) != "—" {
            tc.add_property(Property::new("cause", cause_word(r)));
        }
        if let Some(e) = &r.evidence {
            tc.add_property(Property::new("evidence", e.display().to_string()));
        }
        if !r.active_faults.is_empty() {
            tc.add_property(Property::new("faults", r.active_faults.join(", ")));
            tc.add_property(Property::new(
                "faults_injected",
                r.faults_injected.to_string(),
            ));
        }
        if let Some(e) = &r.output_error {
            tc.add_property(Property::new("output_error", e.as_str()));
        }
        if !r.fsw_output_tail.is_empty() {
            tc.set_system_out(r.fsw_output_tail.join("\n"));
        }
        suite.add_test_case(tc);
    }
    let mut report = Report::new(rep.name.as_str());
    report.add_test_suite(suite);
    report
        .to_string()
        .map_err(|e| SuiteError::Junit(e.to_string()))
}

/// The JSON summary: counts, exit code and every scene's result, with what `suite merge`
/// checks the shares of a suite against each other by (revision, version, seeds, fault
/// overrides). It reads back into a [`SuiteReport`] (the counts are derived).
pub fn json_summary(rep: &SuiteReport) -> serde_json::Value {
    serde_json::json!({
        "suite": rep.name,
        "partition": rep.partition,
        "discovered": rep.discovered,
        "git_revision": rep.git_revision,
        "bench_version": rep.bench_version,
        "seeds": rep.seeds,
        "fault_overrides": rep.fault_overrides,
        "total": rep.results.len(),
        "passed": rep.count(SceneStatus::Passed),
        "failed": rep.count(SceneStatus::Failed),
        "failed_sensor_limited": rep.results.iter().filter(|r| sensor_limited(r)).count(),
        "feasible": feasible_counts(rep).0,
        "feasible_passed": feasible_counts(rep).1,
        "skipped": rep.count(SceneStatus::Skipped),
        "errors": rep.count(SceneStatus::Error),
        "interrupted": rep.interrupted,
        "output_errors": rep.output_errors,
        "exit_code": rep.exit_code(),
        "wall_time_s": rep.wall_time_s,
        "scenes": rep.results,
    })
}

/// Text safe inside HTML.
pub(crate) fn html(text: &str) -> String {
    text.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// `path` relative to `base` when it lies below it, for links that survive moving the
/// artifact directory.
pub(crate) fn relative(path: &Path, base: &Path) -> String {
    path.strip_prefix(base)
        .unwrap_or(path)
        .to_string_lossy()
        .into_owned()
}

/// The pictures of a scene's report, in the order shown.
const PICTURES: [(&str, &str); 5] = [
    ("top", "top view: flown path, obstacles, beams"),
    ("clearance", "hull clearance to the nearest obstacle"),
    ("safety-time", "safety-zone time"),
    ("ranges", "reported vs true range"),
    ("faults", "injected faults"),
];

/// `index.html` of a suite's output directory: the results table, then per scene its
/// verdict, message, evidence link and report pictures (SVG, linked relative to `out_dir`,
/// so the directory can be published as a CI artifact as it is).
pub fn html_index(rep: &SuiteReport, out_dir: &Path) -> String {
    let mut out = String::new();
    let title = format!("{}: {} scenes", rep.name, rep.results.len());
    let _ = write!(
        out,
        "<!doctype html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>{}</title>\n\
         <style>body{{font-family:sans-serif;margin:2em}}table{{border-collapse:collapse}}\
         td,th{{border:1px solid #ccc;padding:4px 8px;text-align:left}}\
         .PASS{{color:#070}}.FAIL{{color:#b00}}.ERROR{{color:#b00}}.SKIP{{color:#777}}\
         figure{{display:inline-block;margin:0 1em 1em 0}}img{{width:480px}}</style></head><body>\n\
         <h1>{}</h1>\n<p>{}</p>\n",
        html(&title),
        html(&title),
        html(&counts_line(rep)),
    );
    out.push_str(
        "<table><tr><th>scene</th><th>verdict</th><th>cause</th><th>min clearance</th><th>min safety t</th>\
         <th>duration</th><th>end</th><th>faults</th><th>evidence</th></tr>\n",
    );
    for (i, r) in rep.results.iter().enumerate() {
        let word = status_word(r.status);
        let evidence = r.evidence.as_deref().map_or("—".to_string(), |e| {
            let rel = html(&relative(e, out_dir));
            format!("<a href=\"{rel}\">{rel}</a>")
        });
        let clearance = match (&r.min_clearance_m, &r.min_clearance_obstacle) {
            (Some(_), Some(ob)) => format!("{} ({})", opt(r.min_clearance_m, "m"), html(ob)),
            _ => opt(r.min_clearance_m, "m"),
        };
        let faults = if r.active_faults.is_empty() {
            "—".to_string()
        } else {
            format!(
                "{} ({} injected)",
                html(&r.active_faults.join(", ")),
                r.faults_injected
            )
        };
        let _ = writeln!(
            out,
            "<tr><td><a href=\"#s{i}\">{}</a></td><td class=\"{word}\">{word}</td><td>{}</td><td>{clearance}</td>\
             <td>{}</td><td>{}</td><td>{}</td><td>{faults}</td><td>{evidence}</td></tr>",
            html(&r.path.display().to_string()),
            html(&cause_word(r)),
            opt(r.min_safety_time_s, "s"),
            opt(r.sim_time_s, "s"),
            html(r.end_reason.as_deref().unwrap_or("—")),
        );
    }
    out.push_str("</table>\n");
    for (i, r) in rep.results.iter().enumerate() {
        let word = status_word(r.status);
        let _ = writeln!(
            out,
            "<h2 id=\"s{i}\">{} <span class=\"{word}\">{word}</span></h2>\n<p>{}</p>",
            html(&r.path.display().to_string()),
            html(&r.message),
        );
        let causes = cause_lines(r);
        if !causes.is_empty() {
            out.push_str("<ul class=\"cause\">");
            for line in causes {
                let _ = write!(out, "<li>cause {}</li>", html(&line));
            }
            out.push_str("</ul>\n");
        }
        let Some(dir) = &r.report_dir else {
            continue;
        };
        for (name, caption) in PICTURES {
            let svg = dir.join(format!("{name}.svg"));
            if svg.is_file() {
                let rel = html(&relative(&svg, out_dir));
                let _ = writeln!(
                    out,
                    "<figure><a href=\"{rel}\"><img src=\"{rel}\" alt=\"{caption}\"></a>\
                     <figcaption>{caption}</figcaption></figure>"
                );
            }
        }
    }
    out.push_str("</body></html>\n");
    out
}

/// Name of the checksum file a suite writes into its output directory.
pub const CHECKSUMS_NAME: &str = "SHA256SUMS";

/// Name of the suite's HTML index in its output directory.
pub const INDEX_NAME: &str = "index.html";

/// Name of the JSON summary a suite always writes into its output directory (what
/// `--json` writes; `suite merge` reads it).
pub const SUMMARY_NAME: &str = "suite.json";

/// Name of the JUnit XML a suite always writes into its output directory.
pub const JUNIT_NAME: &str = "junit.xml";

/// `SHA256SUMS` as written by a suite (and read by `sha256sum -c`): `HEX  PATH` per line
/// (`HEX *PATH` accepted), paths relative and below the directory.
pub fn parse_checksums(text: &str) -> Result<BTreeMap<PathBuf, String>, String> {
    let mut sums = BTreeMap::new();
    for (n, line) in text.lines().enumerate() {
        let n = n + 1;
        if line.is_empty() {
            continue;
        }
        let (hex, rest) = line
            .split_at_checked(64)
            .ok_or_else(|| format!("line {n}: not `SHA-256  path`"))?;
        if !hex.chars().all(|c| c.is_ascii_hexdigit()) {
            return Err(format!("line {n}: {hex:?} is not a SHA-256 in hex"));
        }
        let rel = rest
            .strip_prefix("  ")
            .or_else(|| rest.strip_prefix(" *"))
            .ok_or_else(|| format!("line {n}: not `SHA-256  path`"))?;
        let rel = PathBuf::from(rel);
        let below = rel.components().count() > 0
            && rel.components().all(|c| matches!(c, Component::Normal(_)));
        if !below {
            return Err(format!(
                "line {n}: {} is not a path inside the directory",
                rel.display()
            ));
        }
        let hex = hex.to_ascii_lowercase();
        if let Some(old) = sums.insert(rel.clone(), hex.clone())
            && old != hex
        {
            return Err(format!(
                "line {n}: {} listed twice with different SHA-256",
                rel.display()
            ));
        }
    }
    Ok(sums)
}

/// Writes `dir/SHA256SUMS` (atomically): the SHA-256 of each of `files` (the files this
/// suite wrote, as hashed when written), sorted by path relative to `dir`, in the format
/// `sha256sum -c` checks — so what lands in a certification file can be shown to be what
/// the suite produced. Files outside `dir` are left out.
pub fn write_checksums(dir: &Path, files: &[(PathBuf, String)]) -> Result<PathBuf, SuiteError> {
    let mut lines: Vec<(String, &str)> = files
        .iter()
        .filter_map(|(f, sha)| rel_in(f, dir).map(|rel| (rel, sha.as_str())))
        .map(|(rel, sha)| (rel.to_string_lossy().into_owned(), sha))
        .collect();
    lines.sort();
    lines.dedup();
    let mut out = String::new();
    for (rel, sha) in lines {
        let _ = writeln!(out, "{sha}  {rel}");
    }
    let sums = dir.join(CHECKSUMS_NAME);
    crate::output::write_atomic(&sums, out.as_bytes()).map_err(|e| SuiteError::Output(e.into()))?;
    Ok(sums)
}

/// Where [`finish_outputs`] put the suite-level files.
#[derive(Debug, Clone, Default)]
pub struct SuiteOutputs {
    /// `DIR/index.html`, when written.
    pub index: Option<PathBuf>,
    /// `DIR/SHA256SUMS`, when written (only if every output is complete and unchanged).
    pub checksums: Option<PathBuf>,
}

/// `path` relative to `dir`, if it lies there: as named (`DIR/x.mcap`), or else with both
/// resolved (a `--json` given as another spelling of a path inside `DIR`).
fn rel_in(path: &Path, dir: &Path) -> Option<PathBuf> {
    if let Ok(rel) = path.strip_prefix(dir) {
        return Some(rel.to_path_buf());
    }
    let parent = path.parent().filter(|d| !d.as_os_str().is_empty());
    let parent = parent.unwrap_or(Path::new(".")).canonicalize().ok()?;
    let rel = parent.strip_prefix(dir.canonicalize().ok()?).ok()?;
    Some(rel.join(path.file_name()?))
}

/// Writes what a suite hands over after its scenes ran — `DIR/index.html`, the JUnit XML
/// and the JSON summary, into `DIR` (`junit.xml`, `suite.json`) and where `junit` and
/// `json` say (each atomically: complete under its final name or absent) — then
/// checks every file the suite wrote into `DIR` (still there, the same bytes as written)
/// and only then writes `DIR/SHA256SUMS`, last. A failure is
/// recorded in `rep.output_errors` (the suite then exits 3); a suite with any failed or
/// changed output writes no `SHA256SUMS`, so none can vouch for incomplete evidence.
pub fn finish_outputs(
    rep: &mut SuiteReport,
    out_dir: Option<&Path>,
    junit: Option<&Path>,
    json: Option<&Path>,
) -> SuiteOutputs {
    let mut done = SuiteOutputs::default();
    let mut written: Vec<(PathBuf, String)> = Vec::new();
    let mut put =
        |rep: &mut SuiteReport, path: &Path, bytes: &[u8]| match crate::output::write_atomic(
            path, bytes,
        ) {
            Ok(()) => {
                written.push((path.to_path_buf(), crate::evidence::sha256_hex(bytes)));
                true
            }
            Err(e) => {
                rep.output_errors
                    .push(format!("NOT written: {}", skybench::error_chain(&e)));
                false
            }
        };
    if let Some(dir) = out_dir {
        let index = dir.join(INDEX_NAME);
        if put(rep, &index, html_index(rep, dir).as_bytes()) {
            done.index = Some(index);
        }
    }
    let junit_paths = targets(out_dir, JUNIT_NAME, junit);
    if !junit_paths.is_empty() {
        match junit_xml(rep) {
            Ok(xml) => {
                for path in &junit_paths {
                    put(rep, path, xml.as_bytes());
                }
            }
            Err(e) => {
                for path in &junit_paths {
                    rep.output_errors.push(format!(
                        "{}: NOT written: {}",
                        path.display(),
                        skybench::error_chain(&e)
                    ));
                }
            }
        }
    }
    let json_paths = targets(out_dir, SUMMARY_NAME, json);
    if !json_paths.is_empty() {
        // The exit code in the summary counts every failure up to here.
        match serde_json::to_string_pretty(&json_summary(rep)) {
            Ok(text) => {
                let text = text + "\n";
                for path in &json_paths {
                    put(rep, path, text.as_bytes());
                }
            }
            Err(e) => {
                for path in &json_paths {
                    rep.output_errors
                        .push(format!("{}: NOT written: {e}", path.display()));
                }
            }
        }
    }
    let Some(dir) = out_dir else {
        return done;
    };
    // Everything the suite wrote into DIR, as it was when written.
    let mut files: Vec<(PathBuf, String)> = rep
        .results
        .iter()
        .flat_map(|r| r.outputs.iter().cloned())
        .collect();
    files.extend(
        written
            .into_iter()
            .filter(|(p, _)| rel_in(p, dir).is_some()),
    );
    for (path, sha) in &files {
        if let Some(why) = changed(path, sha) {
            rep.output_errors.push(why);
        }
    }
    if rep.outputs_failed() {
        rep.output_errors.push(format!(
            "{}: NOT written: the suite's outputs are incomplete or damaged (above)",
            dir.join(CHECKSUMS_NAME).display()
        ));
        return done;
    }
    match write_checksums(dir, &files) {
        Ok(p) => done.checksums = Some(p),
        Err(e) => rep
            .output_errors
            .push(format!("NOT written: {}", skybench::error_chain(&e))),
    }
    done
}

/// Where one of the suite's files goes: `DIR/name` (always, with an output directory) and
/// the command line's `extra` unless it is that same file.
fn targets(out_dir: Option<&Path>, name: &str, extra: Option<&Path>) -> Vec<PathBuf> {
    let mut paths: Vec<PathBuf> = out_dir.map(|d| d.join(name)).into_iter().collect();
    if let Some(extra) = extra {
        let same = out_dir.is_some_and(|d| rel_in(extra, d).is_some_and(|r| r == Path::new(name)));
        if !same {
            paths.push(extra.to_path_buf());
        }
    }
    paths
}

/// Why the file the suite wrote at `path` with SHA-256 `sha` is no longer that file, if so:
/// gone, or different bytes (another process wrote into the directory). The bytes were
/// hashed right after the evidence writer finished (summary written and synced), and the
/// pictures were drawn by reading that evidence back whole, so equal bytes are readable
/// evidence: reading every file through the MCAP reader again would only cost time.
fn changed(path: &Path, sha: &str) -> Option<String> {
    let bytes = match std::fs::read(path) {
        Ok(b) => b,
        Err(e) => {
            return Some(format!(
                "{}: damaged: cannot read it back: {e}",
                path.display()
            ));
        }
    };
    let now = crate::evidence::sha256_hex(&bytes);
    if now != sha {
        return Some(format!(
            "{}: damaged: changed after it was written (SHA-256 {sha} when written, {now} now): \
             did another process write into the directory?",
            path.display()
        ));
    }
    None
}
