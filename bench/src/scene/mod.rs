//! Scene files: the TOML format, its validation with located errors, its JSON
//! Schema, and the validated [`model`] every other module consumes.
//!
//! The surface format is documented in `docs/scene-format.md`; [`raw`] mirrors it
//! one to one, [`load_file`]/[`load_str`] check and convert it into [`Scene`].

mod error;
mod load;
mod model;
mod raw;

pub use error::SceneError;
pub use load::{
    DEFAULT_AIRSPEED_MPS, FAULT_PRESETS, Ridge, default_mix, load_file, load_str, override_faults,
};
pub use model::*;
pub use raw::Sp;

/// The JSON Schema (draft 2020-12) of the scene file format, pretty-printed.
pub fn json_schema() -> String {
    let mut schema = serde_json::Value::from(schemars::schema_for!(raw::RawScene));
    strip_null(&mut schema);
    serde_json::to_string_pretty(&schema).unwrap_or_else(|e| format!("{{\"error\": \"{e}\"}}"))
}

/// TOML has no null: an optional key is simply absent. Remove the `null`
/// alternatives schemars adds for `Option` fields, so editors do not offer them.
fn strip_null(v: &mut serde_json::Value) {
    use serde_json::Value;
    match v {
        Value::Object(map) => {
            if let Some(Value::Array(types)) = map.get_mut("type") {
                types.retain(|t| t != "null");
                if types.len() == 1 {
                    let only = types.remove(0);
                    map.insert("type".into(), only);
                }
            }
            if let Some(Value::Array(alts)) = map.get_mut("anyOf") {
                alts.retain(|a| a.get("type").is_none_or(|t| t != "null"));
                if alts.len() == 1
                    && let Some(Value::Object(inner)) = alts.pop()
                {
                    map.remove("anyOf");
                    for (k, x) in inner {
                        map.entry(k).or_insert(x);
                    }
                }
            }
            map.values_mut().for_each(strip_null);
        }
        Value::Array(items) => items.iter_mut().for_each(strip_null),
        _ => {}
    }
}
