//! `--faults PRESET` and `--fault KEY=VALUE`: command-line overrides of a scene's
//! `[faults]`, shared by `run`, `serve` and `suite`.

use std::collections::BTreeMap;

use crate::runner::record::fault_override_metadata;
use skybench::scene::{Scene, SceneError, override_faults};

/// Fault overrides on the command line (layered over each scene's `[faults]`).
#[derive(clap::Args, Debug, Clone, Default)]
pub struct FaultArgs {
    /// Replace the scene's [faults] with a preset: none, default-mix (applied before --fault).
    #[arg(long, value_name = "PRESET")]
    pub faults: Option<String>,
    /// Set one [faults] key over the scene's, as under [faults] with a TOML value
    /// (repeatable): --fault sensor.dropout_probability=0.05
    /// --fault 'line.disconnect={from_s=10, duration_s=2}'
    #[arg(long = "fault", value_name = "KEY=VALUE")]
    pub fault: Vec<String>,
}

impl FaultArgs {
    /// The settings in the order they apply (the preset first).
    pub fn settings(&self) -> Vec<String> {
        let preset = self.faults.iter().map(|p| format!("preset={p}"));
        preset.chain(self.fault.iter().cloned()).collect()
    }

    /// Applies the overrides to `scene` (nothing when none were given).
    pub fn apply(&self, scene: &mut Scene) -> Result<(), SceneError> {
        let settings = self.settings();
        if !settings.is_empty() {
            scene.faults = override_faults(&scene.faults, &settings)?;
        }
        Ok(())
    }

    /// Checks the overrides on their own, so a bad flag stops before anything runs.
    pub fn check(&self) -> Result<(), SceneError> {
        override_faults(&Default::default(), &self.settings()).map(|_| ())
    }

    /// Evidence metadata naming the overrides (`extra.fault_overrides`), if any.
    pub fn metadata(&self) -> BTreeMap<String, String> {
        fault_override_metadata(&self.settings())
    }
}
