//! `stats.json` and `stats.csv`: the statistics as deterministic text, byte-identical
//! for equal statistics (the merge of partitions is checked against a single machine's
//! run byte for byte).

use std::fmt::Write as _;

use super::{ALL, BinStats, CampaignStats};

/// The statistics as pretty JSON with a trailing newline. Absent numbers (no judged
/// run, no finite value) are `null`, and so would be any non-finite number.
pub fn stats_json(stats: &CampaignStats) -> String {
    // Serialising these types cannot fail (no maps, no custom serialisers); the
    // fallback only keeps the function total.
    let mut s = serde_json::to_string_pretty(stats)
        .unwrap_or_else(|e| format!("{{\"error\": {:?}}}", e.to_string()));
    s.push('\n');
    s
}

/// The columns of `stats.csv`, in order.
pub const CSV_HEADER: &str = "param,bin,lo,hi,runs,passed,failed,failed_flight_software,\
failed_sensor_limited,errors,p_pass,wilson_lo,wilson_hi,cp_lo,cp_hi,p_pass_feasible,\
feasible_wilson_lo,feasible_wilson_hi,min_safety_time_s,p05_safety_time_s,min_clearance_m";

/// The statistics as CSV: a header, the whole campaign (`param` and `bin` both
/// `(all)`), then one row per bin of each parameter. Pair cells are in the JSON only.
///
/// Rates, intervals, times and clearances have 4 decimals; `lo`/`hi` are the edges as
/// given (shortest form that reads back the same); an absent value is an empty field.
/// A field with a comma, quote or line break is quoted (RFC 4180). Lines end in `\n`.
pub fn stats_csv(stats: &CampaignStats) -> String {
    let mut out = String::from(CSV_HEADER);
    out.push('\n');
    row(&mut out, ALL, &stats.overall);
    for p in &stats.per_param {
        for b in &p.bins {
            row(&mut out, &p.name, b);
        }
    }
    out
}

fn row(out: &mut String, param: &str, b: &BinStats) {
    let edge = |v: Option<f64>| match v {
        Some(x) if x.is_finite() => format!("{}", x + 0.0),
        _ => String::new(),
    };
    let fields = [
        quote(param),
        quote(&b.label),
        edge(b.lo),
        edge(b.hi),
        b.runs.to_string(),
        b.passed.to_string(),
        b.failed.to_string(),
        b.failed_flight_software.to_string(),
        b.failed_sensor_limited.to_string(),
        b.errors.to_string(),
        fixed(b.p_pass),
        fixed(Some(b.wilson[0])),
        fixed(Some(b.wilson[1])),
        fixed(Some(b.clopper_pearson[0])),
        fixed(Some(b.clopper_pearson[1])),
        fixed(b.p_pass_feasible),
        fixed(Some(b.feasible_wilson[0])),
        fixed(Some(b.feasible_wilson[1])),
        fixed(b.min_safety_time_s),
        fixed(b.p05_safety_time_s),
        fixed(b.min_clearance_m),
    ];
    let _ = writeln!(out, "{}", fields.join(","));
}

/// 4 decimals; empty for no value or a non-finite one. Adding 0.0 turns -0 into 0, so a
/// zero prints as `0.0000` however it was reached.
fn fixed(v: Option<f64>) -> String {
    match v {
        Some(x) if x.is_finite() => format!("{:.4}", x + 0.0),
        _ => String::new(),
    }
}

/// A CSV field, quoted when it holds a comma, a quote or a line break.
fn quote(s: &str) -> String {
    if s.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quoting_and_fixed() {
        assert_eq!(quote("100–150"), "100–150");
        assert_eq!(quote("a,b"), "\"a,b\"");
        assert_eq!(quote("say \"x\""), "\"say \"\"x\"\"\"");
        assert_eq!(fixed(Some(-0.0)), "0.0000");
        assert_eq!(fixed(Some(0.49016)), "0.4902");
        assert_eq!(fixed(Some(f64::NAN)), "");
        assert_eq!(fixed(None), "");
    }
}
