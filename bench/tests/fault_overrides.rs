//! Command-line `--fault KEY=VALUE` settings layered over a scene's `[faults]`.

use skybench::scene::{Faults, default_mix, override_faults};

fn set(base: &Faults, settings: &[&str]) -> Result<Faults, String> {
    let settings: Vec<String> = settings.iter().map(|s| s.to_string()).collect();
    override_faults(base, &settings).map_err(|e| e.to_string())
}

#[test]
fn settings_replace_only_the_keys_they_name() {
    let f = set(&default_mix(), &["sensor.dropout_probability=0.1"]).unwrap();
    assert_eq!(f.sensor.dropout_probability, 0.1);
    // The rest of the scene's faults stay as they were.
    let mix = default_mix();
    assert_eq!(f.sensor.dropout_burst, mix.sensor.dropout_burst);
    assert_eq!(f.mavlink, mix.mavlink);
    assert_eq!(f.gnss, mix.gnss);
    assert_eq!(f.preset.as_deref(), Some("default-mix"));
}

#[test]
fn a_preset_replaces_the_scene_faults_then_keys_apply() {
    let off = set(&default_mix(), &["preset=none"]).unwrap();
    assert_eq!(off.sensor, Faults::default().sensor);
    assert_eq!(off.gnss, Faults::default().gnss);
    assert_eq!(off.preset.as_deref(), Some("none"));
    // A bare word or a quoted string both name the preset.
    let quoted = set(&Faults::default(), &["preset=\"default-mix\""]).unwrap();
    let bare = set(
        &Faults::default(),
        &[
            "preset=default-mix",
            "line.latency_ms=20",
            "line.disconnect={from_s=3, duration_s=1.5}",
        ],
    )
    .unwrap();
    assert_eq!(quoted, default_mix());
    assert_eq!(bare.sensor, default_mix().sensor);
    assert!((bare.line.latency_s - 0.02).abs() < 1e-12);
    let w = bare.line.disconnect.expect("window");
    assert_eq!((w.from_s, w.duration_s), (3.0, 1.5));
}

#[test]
fn bad_settings_name_the_setting_and_what_was_expected() {
    let e = set(
        &Faults::default(),
        &["gnss.sigma_m=1", "sensor.dropout_probability=2"],
    )
    .unwrap_err();
    assert!(e.starts_with("--fault:2:"), "{e}");
    assert!(
        e.contains("faults.sensor.dropout_probability") && e.contains("within 0–1"),
        "{e}"
    );
    let e = set(&Faults::default(), &["sensor.dropout_chance=0.1"]).unwrap_err();
    assert!(
        e.starts_with("--fault:1:") && e.contains("dropout_chance"),
        "{e}"
    );
    let e = set(&Faults::default(), &["sensor.dropout_probability"]).unwrap_err();
    assert!(e.contains("expected KEY=VALUE"), "{e}");
    let e = set(&Faults::default(), &["sensor..x=1"]).unwrap_err();
    assert!(e.contains("not a key under [faults]"), "{e}");
    let e = set(&Faults::default(), &["preset=everything"]).unwrap_err();
    assert!(
        e.contains("unknown preset") && e.contains("default-mix"),
        "{e}"
    );
    // A setting cannot smuggle a second key or table in.
    let e = set(&Faults::default(), &["gnss.sigma_m=1\n[vehicle]"]).unwrap_err();
    assert!(e.contains("must be one line"), "{e}");
}
