//! Which bin of a parameter a run's value falls in, and what each bin is called.

use crate::campaign::record::{Binning, ParamValue};

/// One bin of a parameter as the statistics name it.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct BinDef {
    /// `100`, `left`, `100–150`.
    pub label: String,
    /// Lower end of a numeric bin (its value, for a numeric value bin).
    pub lo: Option<f64>,
    /// Upper end of a numeric bin (its value, for a numeric value bin).
    pub hi: Option<f64>,
}

/// The bins of a binning, in order.
pub(crate) fn bin_defs(binning: &Binning) -> Vec<BinDef> {
    match binning {
        Binning::Values { values } => values
            .iter()
            .map(|v| BinDef {
                label: v.to_string(),
                lo: v.as_number(),
                hi: v.as_number(),
            })
            .collect(),
        // Shortest round-trip forms, so a label reads back as its edges: "0.1–0.2".
        Binning::Edges { edges } => edges
            .windows(2)
            .map(|w| BinDef {
                label: format!("{}–{}", w[0], w[1]),
                lo: Some(w[0]),
                hi: Some(w[1]),
            })
            .collect(),
    }
}

/// The bin `value` belongs to, if any.
///
/// Values: the first listed value equal to it (numbers compared exactly, so `100` and
/// `100.0` are one value and NaN matches nothing; a number never equals a text).
/// Edges: `k` with `edges[k] ≤ x < edges[k+1]`, the last bin also taking
/// `x == edges[last]`; a text, NaN or a number outside the edges goes nowhere. Edges
/// that are not ascending give some bin or none, never a panic.
pub(crate) fn bin_of(binning: &Binning, value: &ParamValue) -> Option<usize> {
    match binning {
        Binning::Values { values } => values.iter().position(|v| same_value(v, value)),
        Binning::Edges { edges } => {
            let x = value.as_number()?;
            let (first, last) = (*edges.first()?, *edges.last()?);
            if edges.len() < 2 || !(x >= first && x <= last) {
                return None;
            }
            if x == last {
                return Some(edges.len() - 2);
            }
            // Edges at or below x; the bin starts at the last of them.
            let below = edges.partition_point(|&e| e <= x);
            below.checked_sub(1).filter(|&k| k + 1 < edges.len())
        }
    }
}

/// Equality of two parameter values as binning sees it: exact for numbers (so
/// `-0 == 0`, and NaN equals nothing), byte-wise for texts.
fn same_value(a: &ParamValue, b: &ParamValue) -> bool {
    match (a, b) {
        (ParamValue::Number(x), ParamValue::Number(y)) => x == y,
        (ParamValue::Text(x), ParamValue::Text(y)) => x == y,
        _ => false,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn edges(e: &[f64]) -> Binning {
        Binning::Edges { edges: e.to_vec() }
    }

    #[test]
    fn edges_are_half_open_but_the_last_is_closed() {
        let b = edges(&[0.0, 10.0, 20.0]);
        let at = |x: f64| bin_of(&b, &ParamValue::Number(x));
        assert_eq!(at(0.0), Some(0));
        assert_eq!(at(9.999), Some(0));
        assert_eq!(at(10.0), Some(1));
        assert_eq!(at(20.0), Some(1));
        assert_eq!(at(-0.1), None);
        assert_eq!(at(20.1), None);
        assert_eq!(at(f64::NAN), None);
        assert_eq!(bin_of(&b, &ParamValue::Text("5".into())), None);
    }

    #[test]
    fn degenerate_edges_never_panic() {
        for e in [
            &[][..],
            &[1.0],
            &[5.0, 1.0, 3.0],
            &[f64::NAN, 1.0],
            &[1.0, 1.0],
        ] {
            for x in [0.0, 1.0, 2.0, 5.0, f64::INFINITY] {
                if let Some(k) = bin_of(&edges(e), &ParamValue::Number(x)) {
                    assert!(k + 1 < e.len());
                }
            }
        }
        assert!(bin_defs(&edges(&[1.0])).is_empty());
    }

    #[test]
    fn labels() {
        let d = bin_defs(&edges(&[100.0, 150.0, 200.5]));
        assert_eq!(d[0].label, "100–150");
        assert_eq!(d[1].label, "150–200.5");
        let v = Binning::Values {
            values: vec![ParamValue::Number(0.012), ParamValue::Text("left".into())],
        };
        let d = bin_defs(&v);
        assert_eq!((d[0].label.as_str(), d[0].lo), ("0.012", Some(0.012)));
        assert_eq!((d[1].label.as_str(), d[1].lo), ("left", None));
    }
}
