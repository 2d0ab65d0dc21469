//! The `[faults]` section: presets, probabilities in 0–1, windows, located errors.

use std::path::Path;

use super::{Cx, R};
use crate::scene::SceneError;
use crate::scene::model::{
    FaultWindow, Faults, GnssFaults, LineFaults, MavlinkFaults, SensorFaults, Vec3,
};
use crate::scene::raw::{RawFaultWindow, RawFaults, Sp};

/// Names of the presets `faults.preset` accepts.
pub const FAULT_PRESETS: [&str; 2] = ["none", "default-mix"];

/// The documented default fault mix: light dropouts, occasional spurious near
/// returns, a small GNSS noise, 1 % MAVLink state loss.
pub fn default_mix() -> Faults {
    Faults {
        preset: Some("default-mix".into()),
        sensor: SensorFaults {
            dropout_probability: 0.02,
            dropout_burst: 2,
            spurious_probability: 0.005,
            spurious_range_m: (3.0, 40.0),
            ..SensorFaults::default()
        },
        line: LineFaults::default(),
        mavlink: MavlinkFaults {
            loss_probability: 0.01,
            ..MavlinkFaults::default()
        },
        gnss: GnssFaults {
            sigma_m: 0.5,
            bias_m: Vec3::zeros(),
        },
    }
}

/// Origin name of command-line fault settings in error messages.
const OVERRIDE_ORIGIN: &str = "--fault";

/// Layers command-line fault settings over a scene's `[faults]`.
///
/// Each setting is `KEY=VALUE` with the key as it stands under `[faults]`
/// (`sensor.dropout_probability=0.05`, `line.disconnect={from_s=10, duration_s=2}`,
/// `preset=none`) and a TOML value (a bare word is taken as a string). They are
/// checked exactly as the scene's own keys are; an error names the setting's line
/// (1 = the first setting) and column in `--fault`.
pub fn override_faults(base: &Faults, settings: &[String]) -> Result<Faults, SceneError> {
    let mut text = String::new();
    for (i, setting) in settings.iter().enumerate() {
        let at = |msg: String| {
            let start = text.len();
            let mut shown = text.clone();
            shown.push_str(setting);
            SceneError::at(OVERRIDE_ORIGIN, &shown, start..start + setting.len(), msg)
        };
        if setting.contains(['\n', '\r']) {
            return Err(at(format!("setting {}: must be one line", i + 1)));
        }
        let Some((key, value)) = setting.split_once('=') else {
            return Err(at(format!(
                "setting {}: expected KEY=VALUE (e.g. sensor.dropout_probability=0.05), got {setting:?}",
                i + 1
            )));
        };
        let (key, value) = (key.trim(), value.trim());
        let key_ok = !key.is_empty()
            && key
                .split('.')
                .all(|p| !p.is_empty() && p.chars().all(|c| c.is_ascii_alphanumeric() || c == '_'));
        if !key_ok {
            return Err(at(format!(
                "setting {}: {key:?} is not a key under [faults] (e.g. sensor.dropout_probability)",
                i + 1
            )));
        }
        // A bare word (preset=default-mix) is meant as a string.
        let is_toml = toml::from_str::<toml::Table>(&format!("v = {value}")).is_ok();
        let value = if is_toml {
            value.to_string()
        } else {
            toml::Value::String(value.to_string()).to_string()
        };
        text.push_str(&format!("{key} = {value}\n"));
    }
    let cx = Cx {
        text: &text,
        origin: OVERRIDE_ORIGIN,
        base: Path::new("."),
    };
    let raw: RawFaults = toml::from_str(&text).map_err(|e| {
        let span = e.span().unwrap_or(0..0);
        cx.err(span, format!("faults: {}", e.message().trim_end()))
    })?;
    cx.faults_over(base.clone(), &raw)
}

impl Cx<'_> {
    /// A probability in [0, 1].
    fn prob(&self, v: &Option<Sp<f64>>, key: &str, default: f64) -> R<f64> {
        v.as_ref().map_or(Ok(default), |v| {
            self.range(v, key, 0.0, 1.0, "(a probability)")
        })
    }

    fn window(&self, from: &Sp<f64>, duration: &Sp<f64>, key: &str) -> R<FaultWindow> {
        Ok(FaultWindow {
            from_s: self.nonneg(from, &format!("{key}.from_s"))?,
            duration_s: self.pos(duration, &format!("{key}.duration_s"))?,
        })
    }

    fn window_of(&self, w: &Option<Sp<RawFaultWindow>>, key: &str) -> R<Option<FaultWindow>> {
        w.as_ref()
            .map(|w| self.window(&w.v().from_s, &w.v().duration_s, key))
            .transpose()
    }

    /// Checks and converts `[faults]`; absent means all off.
    pub(super) fn faults(&self, f: Option<&RawFaults>) -> R<Faults> {
        match f {
            Some(f) => self.faults_over(Faults::default(), f),
            None => Ok(Faults::default()),
        }
    }

    /// Checks `f` and layers it over `base`: a preset replaces `base`, then every key
    /// given replaces its value.
    fn faults_over(&self, base: Faults, f: &RawFaults) -> R<Faults> {
        let mut out = match &f.preset {
            None => base,
            Some(p) => match p.v().as_str() {
                "none" => Faults {
                    preset: Some("none".into()),
                    ..Faults::default()
                },
                "default-mix" => default_mix(),
                other => {
                    return Err(self.err(
                        p.span(),
                        format!(
                            "faults.preset: unknown preset {other:?} (known: {})",
                            FAULT_PRESETS.join(", ")
                        ),
                    ));
                }
            },
        };
        if let Some(s) = &f.sensor {
            let o = &mut out.sensor;
            o.dropout_probability = self.prob(
                &s.dropout_probability,
                "faults.sensor.dropout_probability",
                o.dropout_probability,
            )?;
            if let Some(b) = &s.dropout_burst {
                if *b.v() == 0 {
                    return Err(self.err(
                        b.span(),
                        "faults.sensor.dropout_burst must be ≥ 1, got 0".into(),
                    ));
                }
                o.dropout_burst = *b.v();
            }
            if let Some(st) = &s.stuck {
                let w = self.window(&st.v().from_s, &st.v().duration_s, "faults.sensor.stuck")?;
                let r = st
                    .v()
                    .range_m
                    .as_ref()
                    .map(|r| self.pos(r, "faults.sensor.stuck.range_m"))
                    .transpose()?;
                o.stuck = Some((w, r));
            }
            o.spurious_probability = self.prob(
                &s.spurious_probability,
                "faults.sensor.spurious_probability",
                o.spurious_probability,
            )?;
            if let Some(r) = &s.spurious_range_m {
                let [lo, hi] = self.finite_n(r, "faults.sensor.spurious_range_m")?;
                if !(lo > 0.0 && lo <= hi) {
                    return Err(self.err(
                        r.span(),
                        format!("faults.sensor.spurious_range_m must satisfy 0 < min ≤ max, got [{lo}, {hi}]"),
                    ));
                }
                o.spurious_range_m = (lo, hi);
            }
            o.bias_m = self.opt(&s.bias_m, "faults.sensor.bias_m", o.bias_m, Self::num)?;
            if let Some(nb) = &s.noise_burst {
                let w = self.window(
                    &nb.v().from_s,
                    &nb.v().duration_s,
                    "faults.sensor.noise_burst",
                )?;
                let sigma = self.pos(&nb.v().sigma_m, "faults.sensor.noise_burst.sigma_m")?;
                o.noise_burst = Some((w, sigma));
            }
            if s.silence.is_some() {
                o.silence = self.window_of(&s.silence, "faults.sensor.silence")?;
            }
        }
        if let Some(l) = &f.line {
            let o = &mut out.line;
            o.bit_flip_probability = self.prob(
                &l.bit_flip_probability,
                "faults.line.bit_flip_probability",
                o.bit_flip_probability,
            )?;
            o.drop_probability = self.prob(
                &l.drop_probability,
                "faults.line.drop_probability",
                o.drop_probability,
            )?;
            o.duplicate_probability = self.prob(
                &l.duplicate_probability,
                "faults.line.duplicate_probability",
                o.duplicate_probability,
            )?;
            o.insert_probability = self.prob(
                &l.insert_probability,
                "faults.line.insert_probability",
                o.insert_probability,
            )?;
            o.framing_error_probability = self.prob(
                &l.framing_error_probability,
                "faults.line.framing_error_probability",
                o.framing_error_probability,
            )?;
            if l.disconnect.is_some() {
                o.disconnect = self.window_of(&l.disconnect, "faults.line.disconnect")?;
            }
            o.latency_s = self.opt(
                &l.latency_ms,
                "faults.line.latency_ms",
                o.latency_s * 1e3,
                Self::nonneg,
            )? / 1e3;
            o.jitter_s = self.opt(
                &l.jitter_ms,
                "faults.line.jitter_ms",
                o.jitter_s * 1e3,
                Self::nonneg,
            )? / 1e3;
        }
        if let Some(m) = &f.mavlink {
            let o = &mut out.mavlink;
            o.loss_probability = self.prob(
                &m.loss_probability,
                "faults.mavlink.loss_probability",
                o.loss_probability,
            )?;
            o.delay_s = self.opt(
                &m.delay_ms,
                "faults.mavlink.delay_ms",
                o.delay_s * 1e3,
                Self::nonneg,
            )? / 1e3;
            o.reorder_probability = self.prob(
                &m.reorder_probability,
                "faults.mavlink.reorder_probability",
                o.reorder_probability,
            )?;
        }
        if let Some(g) = &f.gnss {
            let o = &mut out.gnss;
            o.sigma_m = self.opt(&g.sigma_m, "faults.gnss.sigma_m", o.sigma_m, Self::nonneg)?;
            if let Some(b) = &g.bias_m {
                o.bias_m = self.vec3(b, "faults.gnss.bias_m")?;
            }
        }
        Ok(out)
    }
}
