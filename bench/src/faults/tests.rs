//! Statistics over seeded draws: each fault's effect, and its absence when off.

use super::*;
use crate::scene::{FaultWindow, load_str};

const T: SimTimeUs = 100_000;

fn sensor(cfg: SensorFaults) -> SensorFaultModel {
    SensorFaultModel::new(&cfg, 42)
}

#[test]
fn disabled_faults_change_nothing() {
    let f = FaultSet::from_faults(&Faults::default(), 1);
    assert!(!f.any());
    let mut s = f.sensor.clone();
    let mut l = f.line.clone();
    let mut ev = Vec::new();
    for i in 0..1000 {
        assert_eq!(s.apply(i * T, Some(50.0), &mut ev), Some(Some(50.0)));
        l.submit(i * T, b"DIST:0050.00M\r\n", &mut ev);
        assert_eq!(l.due(i * T), b"DIST:0050.00M\r\n");
    }
    let mut m = PacketFaultModel::new(&MavlinkFaults::default(), 1);
    m.offer(0, 7u32, &mut ev);
    assert_eq!(m.due(0), [7]);
    assert!(ev.is_empty());
}

#[test]
fn dropout_rate_and_burst_length() {
    let p = 0.05;
    let mut s = sensor(SensorFaults {
        dropout_probability: p,
        dropout_burst: 3,
        ..SensorFaults::default()
    });
    let mut ev = Vec::new();
    let n = 20_000;
    let mut run = 0;
    let mut runs = Vec::new();
    for i in 0..n {
        match s.apply(i * T, Some(80.0), &mut ev) {
            Some(None) => run += 1,
            Some(Some(_)) => {
                if run > 0 {
                    runs.push(run);
                }
                run = 0;
            }
            None => panic!("no silence configured"),
        }
    }
    // Bursts back to back merge, so every run is a multiple of 3.
    assert!(runs.iter().all(|r| r % 3 == 0), "{runs:?}");
    let starts = ev
        .iter()
        .filter(|e| e.kind == FaultKind::SensorDropout)
        .count();
    // A burst can start only on a shot outside a burst: rate ≈ p per free shot.
    let free = n as f64 - 3.0 * starts as f64;
    let rate = starts as f64 / free;
    assert!((rate - p).abs() < 0.01, "rate {rate}");
}

#[test]
fn stuck_at_holds_the_last_range_then_releases() {
    let w = FaultWindow {
        from_s: 1.0,
        duration_s: 0.5,
    };
    let mut s = sensor(SensorFaults {
        stuck: Some((w, None)),
        ..SensorFaults::default()
    });
    let mut ev = Vec::new();
    let out: Vec<_> = (0..30)
        .map(|i| s.apply(i * T, Some(100.0 - i as f64), &mut ev))
        .collect();
    assert_eq!(out[9], Some(Some(91.0)));
    assert!(
        out[10..15].iter().all(|o| *o == Some(Some(91.0))),
        "{out:?}"
    );
    assert_eq!(out[15], Some(Some(85.0)));
    assert_eq!(ev.len(), 1);
    assert_eq!(ev[0].kind, FaultKind::SensorStuck);
    assert_eq!(ev[0].t_us, 10 * T);
}

#[test]
fn spurious_returns_are_near_and_at_the_rate() {
    let mut s = sensor(SensorFaults {
        spurious_probability: 0.1,
        spurious_range_m: (5.0, 20.0),
        ..SensorFaults::default()
    });
    let mut ev = Vec::new();
    let n = 10_000;
    let mut spurious = 0;
    for i in 0..n {
        let r = s.apply(i * T, None, &mut ev).flatten();
        if let Some(r) = r {
            assert!((5.0..=20.0).contains(&r));
            spurious += 1;
        }
    }
    let rate = spurious as f64 / n as f64;
    assert!((rate - 0.1).abs() < 0.01, "{rate}");
    assert_eq!(ev.len(), spurious);
    // Behind a nearer true target a scatterer cannot appear.
    assert_eq!(s.apply(0, Some(1.0), &mut ev), Some(Some(1.0)));
}

#[test]
fn bias_is_exact_and_noise_burst_has_its_sigma_in_its_window() {
    let w = FaultWindow {
        from_s: 10.0,
        duration_s: 10_000.0,
    };
    let mut s = sensor(SensorFaults {
        bias_m: 2.5,
        noise_burst: Some((w, 3.0)),
        ..SensorFaults::default()
    });
    let mut ev = Vec::new();
    for i in 0..100 {
        assert_eq!(s.apply(i * T, Some(50.0), &mut ev), Some(Some(52.5)));
    }
    let xs: Vec<f64> = (100..20_100)
        .filter_map(|i| s.apply(i * T, Some(150.0), &mut ev).flatten())
        .collect();
    let mean = xs.iter().sum::<f64>() / xs.len() as f64;
    let sd = (xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / xs.len() as f64).sqrt();
    assert!((mean - 152.5).abs() < 0.1, "{mean}");
    assert!((sd - 3.0).abs() < 0.1, "{sd}");
    let kinds: Vec<_> = ev.iter().map(|e| e.kind).collect();
    assert_eq!(kinds, [FaultKind::SensorBias, FaultKind::SensorNoiseBurst]);
}

#[test]
fn silence_sends_no_frame_in_its_window() {
    let mut s = sensor(SensorFaults {
        silence: Some(FaultWindow {
            from_s: 0.5,
            duration_s: 1.0,
        }),
        ..SensorFaults::default()
    });
    let mut ev = Vec::new();
    let silent = (0..30)
        .filter(|&i| s.apply(i * T, Some(10.0), &mut ev).is_none())
        .count();
    assert_eq!(silent, 10);
    assert_eq!(ev.len(), 1);
}

fn line(cfg: LineFaults) -> LineFaultModel {
    LineFaultModel::new(&cfg, 7)
}

const FRAME: &[u8] = b"DIST:0123.45M\r\n";

#[test]
fn bit_flips_per_byte_match_p_and_change_one_bit() {
    let mut l = line(LineFaults {
        bit_flip_probability: 0.02,
        ..LineFaults::default()
    });
    let mut ev = Vec::new();
    let mut flipped = 0usize;
    let n = 5000;
    for i in 0..n {
        let out = l.corrupt(i, FRAME, &mut ev);
        assert_eq!(out.len(), FRAME.len());
        for (a, b) in out.iter().zip(FRAME) {
            let d = (a ^ b).count_ones();
            assert!(d <= 1);
            flipped += d as usize;
        }
    }
    let rate = flipped as f64 / (n as usize * FRAME.len()) as f64;
    assert!((rate - 0.02).abs() < 0.002, "{rate}");
    assert!(ev.iter().all(|e| e.kind == FaultKind::LineBitFlip));
}

#[test]
fn drops_duplicates_inserts_and_framing_errors_change_the_length_as_expected() {
    let n = 4000u64;
    let bytes = (n as usize * FRAME.len()) as f64;
    let count = |cfg: LineFaults| {
        let mut l = line(cfg);
        let mut ev = Vec::new();
        let mut len = 0usize;
        let mut nul = 0usize;
        for i in 0..n {
            let o = l.corrupt(i, FRAME, &mut ev);
            len += o.len();
            nul += o.iter().filter(|b| **b == 0).count();
        }
        (len as f64, nul as f64, ev)
    };
    let (len, _, ev) = count(LineFaults {
        drop_probability: 0.05,
        ..LineFaults::default()
    });
    assert!(((bytes - len) / bytes - 0.05).abs() < 0.005);
    assert!(ev.iter().all(|e| e.kind == FaultKind::LineDrop));
    let (len, _, _) = count(LineFaults {
        duplicate_probability: 0.05,
        ..LineFaults::default()
    });
    assert!(((len - bytes) / bytes - 0.05).abs() < 0.005);
    let (len, _, ev) = count(LineFaults {
        insert_probability: 0.05,
        ..LineFaults::default()
    });
    assert!(((len - bytes) / bytes - 0.05).abs() < 0.005);
    assert!(ev.iter().all(|e| e.kind == FaultKind::LineInsert));
    let (len, nul, _) = count(LineFaults {
        framing_error_probability: 0.05,
        ..LineFaults::default()
    });
    assert_eq!(len, bytes);
    assert!((nul / bytes - 0.05).abs() < 0.005);
}

#[test]
fn disconnect_loses_frames_and_latency_delays_them_in_order() {
    let mut l = line(LineFaults {
        disconnect: Some(FaultWindow {
            from_s: 0.0,
            duration_s: 0.25,
        }),
        latency_s: 0.05,
        jitter_s: 0.2,
        ..LineFaults::default()
    });
    let mut ev = Vec::new();
    let mut got = Vec::new();
    for i in 0..10 {
        l.submit(i * T, format!("F{i}").as_bytes(), &mut ev);
        got.extend(l.due(i * T));
    }
    got.extend(l.due(10 * T + 300_000));
    // Frames 0–2 fell in the window; the rest arrive late but in order.
    assert_eq!(got, b"F3F4F5F6F7F8F9");
    let lost = ev
        .iter()
        .filter(|e| e.kind == FaultKind::LineDisconnect)
        .count();
    assert_eq!(lost, 3);
    let mut l2 = line(LineFaults {
        latency_s: 0.05,
        ..LineFaults::default()
    });
    l2.submit(0, b"A", &mut ev);
    assert!(l2.due(49_999).is_empty());
    assert_eq!(l2.due(50_000), b"A");
}

#[test]
fn packet_loss_rate_delay_and_reordering() {
    let mut m = PacketFaultModel::new(
        &MavlinkFaults {
            loss_probability: 0.01,
            ..MavlinkFaults::default()
        },
        3,
    );
    let mut ev = Vec::new();
    let n = 50_000u64;
    let mut sent = 0;
    for i in 0..n {
        m.offer(i, i, &mut ev);
        sent += m.due(i).len();
    }
    let loss = 1.0 - sent as f64 / n as f64;
    assert!((loss - 0.01).abs() < 0.002, "{loss}");
    assert_eq!(ev.len() as u64, n - sent as u64);

    let mut d = PacketFaultModel::new(
        &MavlinkFaults {
            delay_s: 0.1,
            ..MavlinkFaults::default()
        },
        3,
    );
    d.offer(0, 'a', &mut ev);
    assert!(d.due(99_999).is_empty());
    assert_eq!(d.due(100_000), ['a']);

    let mut r = PacketFaultModel::new(
        &MavlinkFaults {
            reorder_probability: 1.0,
            ..MavlinkFaults::default()
        },
        3,
    );
    let mut order = Vec::new();
    for i in 0..6u32 {
        r.offer(u64::from(i), i, &mut ev);
        order.extend(r.due(u64::from(i)));
    }
    assert_eq!(order, [1, 0, 3, 2, 5, 4]);
}

#[test]
fn gnss_bias_is_exact_and_noise_has_sigma() {
    let origin = GeoOrigin {
        lat_rad: 52.0f64.to_radians(),
        lon_rad: 10.0f64.to_radians(),
        alt_m: 84.0,
    };
    let bias = Vec3::new(3.0, -2.0, 1.0);
    let mut g = GnssFaultModel::new(
        &GnssFaults {
            sigma_m: 0.0,
            bias_m: bias,
        },
        9,
    );
    let mut ev = Vec::new();
    let mut tel = VehicleTelemetry {
        position_ned: [10.0, 20.0, -50.0],
        ..VehicleTelemetry::default()
    };
    g.apply(0, &mut tel, &origin, &mut ev);
    assert_eq!(tel.position_ned, [13.0, 18.0, -49.0]);
    assert!((tel.rel_alt_m - 49.0).abs() < 1e-12);
    assert!((tel.alt_msl_m - 133.0).abs() < 1e-6);
    let mut g = GnssFaultModel::new(
        &GnssFaults {
            sigma_m: 2.0,
            bias_m: Vec3::zeros(),
        },
        9,
    );
    let xs: Vec<f64> = (0..20_000).map(|_| g.error().x).collect();
    let sd = (xs.iter().map(|x| x * x).sum::<f64>() / xs.len() as f64).sqrt();
    assert!((sd - 2.0).abs() < 0.05, "{sd}");
    assert_eq!(ev.len(), 1);
}

#[test]
fn same_seed_same_faults() {
    let cfg = SensorFaults {
        dropout_probability: 0.1,
        spurious_probability: 0.1,
        ..SensorFaults::default()
    };
    let run = |seed| {
        let mut s = SensorFaultModel::new(&cfg, seed);
        let mut ev = Vec::new();
        (0..500)
            .map(|i| s.apply(i * T, Some(100.0), &mut ev))
            .collect::<Vec<_>>()
    };
    assert_eq!(run(1), run(1));
    assert_ne!(run(1), run(2));
}

const SCENE: &str = r#"
name = "f"
duration_s = 10
[vehicle]
position_m = [0, 0, -50]
[[mission.waypoints]]
position_m = [500, 0, -50]
"#;

#[test]
fn scene_faults_default_off_preset_and_overrides() {
    let s = load_str(SCENE, "f.toml", std::path::Path::new(".")).expect("scene");
    assert_eq!(s.faults, Faults::default());
    let text = format!(
        "{SCENE}[faults]\npreset = \"default-mix\"\n[faults.mavlink]\nloss_probability = 0.2\n[faults.line]\nlatency_ms = 30\n"
    );
    let s = load_str(&text, "f.toml", std::path::Path::new(".")).expect("scene");
    assert_eq!(s.faults.sensor, crate::scene::default_mix().sensor);
    assert_eq!(s.faults.mavlink.loss_probability, 0.2);
    assert!((s.faults.line.latency_s - 0.03).abs() < 1e-12);
    assert_eq!(s.faults.gnss.sigma_m, 0.5);
    let f = FaultSet::new(&s);
    assert_eq!(
        f.active(),
        ["preset default-mix", "sensor", "line", "mavlink", "gnss"]
    );
}

#[test]
fn scene_fault_errors_are_located() {
    let bad = [
        ("[faults]\npreset = \"storm\"\n", "unknown preset"),
        (
            "[faults.sensor]\ndropout_probability = 1.5\n",
            "dropout_probability",
        ),
        ("[faults.line]\nbit_flips = 0.1\n", "unknown field"),
        (
            "[faults.sensor]\nspurious_range_m = [10, 5]\n",
            "0 < min ≤ max",
        ),
        ("[faults.sensor]\ndropout_burst = 0\n", "≥ 1"),
        (
            "[faults.line.disconnect]\nfrom_s = 1\nduration_s = 0\n",
            "duration_s must be > 0",
        ),
    ];
    for (tail, want) in bad {
        let text = format!("{SCENE}{tail}");
        let e = load_str(&text, "f.toml", std::path::Path::new(".")).expect_err(tail);
        let msg = e.to_string();
        assert!(msg.contains(want), "{tail}: {msg}");
        assert!(
            e.location().is_some_and(|(line, _)| line > 7),
            "{tail}: {msg}"
        );
    }
}
