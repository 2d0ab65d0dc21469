//! Paths into a scene's TOML (`sensor.line.baud`, `obstacles.tower.position_m`,
//! `obstacles[2].wire.diameter_m`) and setting a value at one. An array of tables is
//! entered by index or by the `name` of the element, so a campaign can name the
//! obstacle it varies instead of counting.

/// One step of a path.
#[derive(Debug, Clone, PartialEq)]
pub enum Step {
    /// A key of a table, or the `name` of an element of an array of tables.
    Key(String),
    /// An index into an array (0-based); the array's length appends.
    Index(usize),
}

/// Parses `a.b[2].c` into steps.
pub fn parse(path: &str) -> Result<Vec<Step>, String> {
    let mut steps = Vec::new();
    for part in path.split('.') {
        let (key, mut rest) = match part.find('[') {
            Some(i) => (&part[..i], &part[i..]),
            None => (part, ""),
        };
        if key.is_empty() && (rest.is_empty() || steps.is_empty()) {
            return Err(format!("empty step in path `{path}`"));
        }
        if !key.is_empty() {
            match key.parse::<usize>() {
                Ok(i) => steps.push(Step::Index(i)),
                Err(_) => steps.push(Step::Key(key.to_string())),
            }
        }
        while !rest.is_empty() {
            let close = rest
                .find(']')
                .ok_or_else(|| format!("unclosed `[` in path `{path}`"))?;
            let inner = &rest[1..close];
            let i = inner
                .parse::<usize>()
                .map_err(|_| format!("`[{inner}]` in path `{path}` is not an index ≥ 0"))?;
            steps.push(Step::Index(i));
            rest = &rest[close + 1..];
            if !rest.is_empty() && !rest.starts_with('[') {
                return Err(format!("unexpected `{rest}` after `]` in path `{path}`"));
            }
        }
    }
    if steps.is_empty() {
        return Err("empty path".into());
    }
    Ok(steps)
}

/// Sets `value` at `steps` in `table`, creating missing tables on the way.
pub fn set(table: &mut toml::Table, steps: &[Step], value: toml::Value) -> Result<(), String> {
    let Some((Step::Key(first), rest)) = steps.split_first() else {
        return Err("a path starts with a key of the scene (e.g. `sensor`)".into());
    };
    if rest.is_empty() {
        table.insert(first.clone(), value);
        return Ok(());
    }
    let next = table
        .entry(first.clone())
        .or_insert_with(|| match rest.first() {
            Some(Step::Index(_)) => toml::Value::Array(Vec::new()),
            _ => toml::Value::Table(toml::Table::new()),
        });
    set_in(next, rest, value, first)
}

fn set_in(
    at: &mut toml::Value,
    steps: &[Step],
    value: toml::Value,
    where_: &str,
) -> Result<(), String> {
    let Some((step, rest)) = steps.split_first() else {
        *at = value;
        return Ok(());
    };
    match (at, step) {
        (toml::Value::Table(t), Step::Key(k)) => {
            if rest.is_empty() {
                t.insert(k.clone(), value);
                return Ok(());
            }
            let next = t.entry(k.clone()).or_insert_with(|| match rest.first() {
                Some(Step::Index(_)) => toml::Value::Array(Vec::new()),
                _ => toml::Value::Table(toml::Table::new()),
            });
            set_in(next, rest, value, &format!("{where_}.{k}"))
        }
        (toml::Value::Array(a), Step::Index(i)) => {
            let len = a.len();
            if *i == len {
                a.push(toml::Value::Table(toml::Table::new()));
            }
            let el = a.get_mut(*i).ok_or_else(|| {
                format!("{where_}[{i}]: the base has {len} element(s) (index {len} appends one)")
            })?;
            set_in(el, rest, value, &format!("{where_}[{i}]"))
        }
        (toml::Value::Array(a), Step::Key(k)) => {
            let names: Vec<String> = a
                .iter()
                .filter_map(|e| e.get("name").and_then(|n| n.as_str()).map(str::to_string))
                .collect();
            let el = a
                .iter_mut()
                .find(|e| e.get("name").and_then(|n| n.as_str()) == Some(k.as_str()))
                .ok_or_else(|| {
                    format!(
                        "{where_}: no element named `{k}` (names: {})",
                        if names.is_empty() {
                            "none".to_string()
                        } else {
                            names.join(", ")
                        }
                    )
                })?;
            set_in(el, rest, value, &format!("{where_}.{k}"))
        }
        (other, step) => Err(format!(
            "{where_} is {}, cannot enter it with {}",
            kind(other),
            match step {
                Step::Key(k) => format!("key `{k}`"),
                Step::Index(i) => format!("index [{i}]"),
            }
        )),
    }
}

fn kind(v: &toml::Value) -> &'static str {
    match v {
        toml::Value::String(_) => "a string",
        toml::Value::Integer(_) => "an integer",
        toml::Value::Float(_) => "a float",
        toml::Value::Boolean(_) => "a boolean",
        toml::Value::Datetime(_) => "a date",
        toml::Value::Array(_) => "an array",
        toml::Value::Table(_) => "a table",
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn table(text: &str) -> toml::Table {
        toml::from_str(text).unwrap_or_default()
    }

    #[test]
    fn paths_parse_keys_indices_and_names() {
        assert_eq!(
            parse("obstacles[2].wire.diameter_m"),
            Ok(vec![
                Step::Key("obstacles".into()),
                Step::Index(2),
                Step::Key("wire".into()),
                Step::Key("diameter_m".into()),
            ])
        );
        assert_eq!(
            parse("obstacles.0.position_m[1]"),
            Ok(vec![
                Step::Key("obstacles".into()),
                Step::Index(0),
                Step::Key("position_m".into()),
                Step::Index(1),
            ])
        );
        for bad in ["", "a..b", "a[", "a[x]", "a[1]b", "[1]"] {
            assert!(parse(bad).is_err(), "{bad:?}");
        }
    }

    #[test]
    fn set_reaches_by_name_index_and_creates_tables() {
        let mut t = table(
            "[[obstacles]]\nname = \"pole\"\nposition_m = [1, 2, 3]\n\
             [[obstacles]]\nname = \"wire\"\n",
        );
        let ok =
            |t: &mut toml::Table, p: &str, v: toml::Value| set(t, &parse(p).unwrap_or_default(), v);
        assert!(ok(&mut t, "obstacles.wire.reflectivity", 0.5.into()).is_ok());
        assert!(ok(&mut t, "obstacles[0].position_m[1]", 7.into()).is_ok());
        assert!(ok(&mut t, "sensor.line.baud", 115200.into()).is_ok());
        assert!(ok(&mut t, "obstacles[2].name", "new".into()).is_ok());
        let text = toml::to_string(&t).unwrap_or_default();
        assert!(text.contains("reflectivity = 0.5"), "{text}");
        assert!(text.contains("position_m = [1, 7, 3]"), "{text}");
        assert!(text.contains("baud = 115200"), "{text}");
        assert!(text.contains("name = \"new\""), "{text}");
        let e = ok(&mut t, "obstacles.tower.x", 1.into())
            .err()
            .unwrap_or_default();
        assert!(
            e.contains("no element named `tower` (names: pole, wire, new)"),
            "{e}"
        );
        let e = ok(&mut t, "obstacles[9].x", 1.into())
            .err()
            .unwrap_or_default();
        assert!(e.contains("has 3 element(s)"), "{e}");
        let e = ok(&mut t, "sensor.line.baud.x", 1.into())
            .err()
            .unwrap_or_default();
        assert!(e.contains("is an integer"), "{e}");
    }
}
