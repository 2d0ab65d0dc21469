//! `${…}` in a campaign's strings: `"${range_m}"` alone puts the parameter's value
//! (a number stays a number, a table a table), `"${range_m * cosd(a_deg)}"` alone a
//! number, and `"tower-${range_m}"` a string with the values written in. Compiled once
//! per campaign, rendered once per run.

use super::expr::Expr;
use super::file::{Level, number_value};

/// A TOML value with its `${…}` compiled.
#[derive(Debug, Clone)]
pub enum Compiled {
    /// No `${` anywhere inside: used as it is.
    Literal(toml::Value),
    /// A string that is exactly one `${…}`: the value's own type.
    Whole(Piece),
    /// A string with `${…}` among text: a string.
    Text(Vec<Piece>),
    /// An array with templates inside.
    Array(Vec<Compiled>),
    /// A table with templates inside.
    Table(Vec<(String, Compiled)>),
}

/// A part of a templated string.
#[derive(Debug, Clone)]
pub enum Piece {
    /// Text as written.
    Text(String),
    /// `${name}`: the parameter's level.
    Param(usize),
    /// `${expression}`.
    Expr(Expr),
}

/// Compiles a value; `names` are the parameters, in order.
pub fn compile(value: &toml::Value, names: &[&str]) -> Result<Compiled, String> {
    Ok(match value {
        toml::Value::String(s) if s.contains("${") => {
            let pieces = pieces(s, names)?;
            match <[Piece; 1]>::try_from(pieces) {
                Ok([p @ (Piece::Param(_) | Piece::Expr(_))]) => Compiled::Whole(p),
                Ok([p]) => Compiled::Text(vec![p]),
                Err(ps) => Compiled::Text(ps),
            }
        }
        toml::Value::Array(a) => {
            let items: Vec<Compiled> = a
                .iter()
                .map(|v| compile(v, names))
                .collect::<Result<_, _>>()?;
            if items.iter().all(|c| matches!(c, Compiled::Literal(_))) {
                Compiled::Literal(value.clone())
            } else {
                Compiled::Array(items)
            }
        }
        toml::Value::Table(t) => {
            let items: Vec<(String, Compiled)> = t
                .iter()
                .map(|(k, v)| compile(v, names).map(|c| (k.clone(), c)))
                .collect::<Result<_, _>>()?;
            if items.iter().all(|(_, c)| matches!(c, Compiled::Literal(_))) {
                Compiled::Literal(value.clone())
            } else {
                Compiled::Table(items)
            }
        }
        other => Compiled::Literal(other.clone()),
    })
}

fn pieces(s: &str, names: &[&str]) -> Result<Vec<Piece>, String> {
    let mut out = Vec::new();
    let mut rest = s;
    while let Some(open) = rest.find("${") {
        if open > 0 {
            out.push(Piece::Text(rest[..open].to_string()));
        }
        let body = &rest[open + 2..];
        let close = body
            .find('}')
            .ok_or_else(|| format!("`${{` without its `}}` in {s:?}"))?;
        let inner = body[..close].trim();
        if let Some(i) = names.iter().position(|n| *n == inner) {
            out.push(Piece::Param(i));
        } else {
            let var = |n: &str| names.iter().position(|k| *k == n);
            let e = Expr::parse(inner, &var, names).map_err(|e| format!("`${{{inner}}}`: {e}"))?;
            out.push(Piece::Expr(e));
        }
        rest = &body[close + 1..];
    }
    if !rest.is_empty() {
        out.push(Piece::Text(rest.to_string()));
    }
    Ok(out)
}

/// The value of a run: `levels[i]` is parameter i's level, `numbers[i]` the number
/// expressions see for it (NaN for a text without one: an expression using it fails).
pub fn render(c: &Compiled, levels: &[&Level], numbers: &[f64]) -> Result<toml::Value, String> {
    Ok(match c {
        Compiled::Literal(v) => v.clone(),
        Compiled::Whole(Piece::Param(i)) => level(levels, *i)?.value.clone(),
        Compiled::Whole(Piece::Expr(e)) => number_value(eval(e, numbers)?),
        Compiled::Whole(Piece::Text(t)) => toml::Value::String(t.clone()),
        Compiled::Text(ps) => {
            let mut s = String::new();
            for p in ps {
                match p {
                    Piece::Text(t) => s.push_str(t),
                    Piece::Param(i) => s.push_str(&level(levels, *i)?.label.to_string()),
                    Piece::Expr(e) => {
                        s.push_str(&super::ParamValue::Number(eval(e, numbers)?).to_string())
                    }
                }
            }
            toml::Value::String(s)
        }
        Compiled::Array(items) => toml::Value::Array(
            items
                .iter()
                .map(|c| render(c, levels, numbers))
                .collect::<Result<_, _>>()?,
        ),
        Compiled::Table(items) => {
            let mut t = toml::Table::new();
            for (k, c) in items {
                t.insert(k.clone(), render(c, levels, numbers)?);
            }
            toml::Value::Table(t)
        }
    })
}

fn level<'a>(levels: &[&'a Level], i: usize) -> Result<&'a Level, String> {
    levels
        .get(i)
        .copied()
        .ok_or_else(|| "internal: parameter index out of range".to_string())
}

fn eval(e: &Expr, numbers: &[f64]) -> Result<f64, String> {
    e.eval(numbers).map_err(|why| {
        if numbers.iter().any(|x| x.is_nan()) {
            // A text value (a side, a material) has no number: NaN spreads through the
            // arithmetic, and this says where it came from.
            format!("{why}: a text parameter has no number (give it numeric values and labels)")
        } else {
            why
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::campaign::ParamValue;

    fn lv(x: f64) -> Level {
        Level {
            number: Some(x),
            value: number_value(x),
            label: ParamValue::Number(x),
        }
    }

    #[test]
    fn whole_templates_keep_their_type_and_text_templates_interpolate() {
        let names = ["range_m", "side"];
        let side = Level {
            number: Some(-1.0),
            value: toml::Value::Integer(-1),
            label: ParamValue::Text("left".into()),
        };
        let range = lv(250.0);
        let levels = [&range, &side];
        let numbers = [250.0, -1.0];
        let r = |src: &str| {
            let v: toml::Value = toml::from_str::<toml::Table>(&format!("v = {src}"))
                .ok()
                .and_then(|t| t.get("v").cloned())
                .unwrap_or(toml::Value::Boolean(false));
            compile(&v, &names)
                .and_then(|c| render(&c, &levels, &numbers))
                .map(|v| v.to_string())
        };
        assert_eq!(r("\"${range_m}\""), Ok("250".into()));
        assert_eq!(r("\"${range_m / 1000}\""), Ok("0.25".into()));
        assert_eq!(
            r("[\"${range_m}\", \"${side * 30}\", -40]"),
            Ok("[250, -30, -40]".into())
        );
        assert_eq!(
            r("\"tower-${range_m}-${side}\""),
            Ok("\"tower-250-left\"".into())
        );
        assert_eq!(r("\"plain\""), Ok("\"plain\"".into()));
        assert!(r("\"${nope}\"").is_err_and(|e| e.contains("unknown parameter `nope`")));
        assert!(r("\"${range_m\"").is_err_and(|e| e.contains("without its")));
        assert!(r("\"${range_m / 0}\"").is_err_and(|e| e.contains("not a finite number")));
    }
}
