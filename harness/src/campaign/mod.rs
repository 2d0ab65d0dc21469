//! Encounter campaigns (`skybench campaign`): a base scene and the parameters to vary
//! over it (grid sweeps, seeded random draws, constraints), expanded into ordinary
//! scene files, flown as a suite, and summed up as statistics a safety engineer can
//! sign: P(pass) per parameter bin with its 95 % interval, split by whose failure it
//! was. See `docs/campaigns.md`.

pub mod expand;
pub mod expr;
pub mod file;
pub mod merge;
pub mod output;
pub mod path;
pub mod record;
pub mod stats;
pub mod template;

pub use record::{Binning, FailureCause, ParamAxis, ParamValue, RunRecord, RunStatus, params_text};

/// The JSON Schema (draft 2020-12) of the campaign file format, pretty-printed.
pub fn json_schema() -> String {
    let schema = schemars::schema_for!(file::RawCampaign);
    serde_json::to_string_pretty(&schema).unwrap_or_else(|e| format!("{{\"error\": \"{e}\"}}"))
}
