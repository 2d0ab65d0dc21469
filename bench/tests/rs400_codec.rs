//! RS400 codec: documented frames byte for byte, seeded round trips over every
//! unit, rounding at .005, over-range, and the tolerant streaming decoder.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use skybench::rs400::Unit;
use skybench::rs400::{Codec, Decoder, Parity, Profile, Reading, SerialLine};
use skybench::rs400::{check_line_capacity, max_frame_len};

fn codec() -> Codec {
    Codec::new(&Profile::builtin())
}

#[test]
fn documented_frames_literally() {
    let c = codec();
    assert_eq!(
        c.encode_range(123.45, Unit::Metres).unwrap(),
        b"DIST:0123.45M\r\n"
    );
    assert_eq!(
        c.encode_range(0.0, Unit::Metres).unwrap(),
        b"DIST:0000.00M\r\n"
    );
    assert_eq!(
        c.encode_range(9999.99, Unit::Feet).unwrap(),
        b"DIST:9999.99F\r\n"
    );
    assert_eq!(
        c.encode_range(12.3, Unit::Yards).unwrap(),
        b"DIST:0012.30Y\r\n"
    );
    assert_eq!(c.no_target_frame(Unit::Metres), b"DIST:----.--M\r\n");
    assert_eq!(c.no_target_frame(Unit::Feet), b"DIST:----.--F\r\n");
    assert_eq!(c.error_frame(5), b"ERR:05\r\n");
    assert_eq!(c.error_frame(3), b"ERR:03\r\n");
    assert_eq!(
        c.encode_range(123.45, Unit::Metres).unwrap(),
        [
            0x44, 0x49, 0x53, 0x54, 0x3a, 0x30, 0x31, 0x32, 0x33, 0x2e, 0x34, 0x35, 0x4d, 0x0d,
            0x0a
        ]
    );
    assert_eq!(c.max_frame_len(), 15);
    assert_eq!(max_frame_len(&Profile::builtin()), 15);
    // A measurement in metres shown in feet, and the over-range error frame.
    assert_eq!(
        c.encode_measurement(Some(100.0), Unit::Feet),
        b"DIST:0328.08F\r\n"
    );
    assert_eq!(
        c.encode_measurement(Some(3048.0), Unit::Feet),
        b"ERR:05\r\n",
        "10000 ft does not fit"
    );
    assert_eq!(
        c.encode_measurement(Some(-1.0), Unit::Metres),
        b"ERR:05\r\n"
    );
    assert_eq!(
        c.encode_measurement(Some(f64::NAN), Unit::Metres),
        b"ERR:05\r\n"
    );
    assert_eq!(
        c.encode_measurement(None, Unit::Yards),
        b"DIST:----.--Y\r\n"
    );
}

#[test]
fn rounding_ties_go_up() {
    let c = codec();
    assert_eq!(
        c.encode_range(1.005, Unit::Metres).unwrap(),
        b"DIST:0001.01M\r\n"
    );
    assert_eq!(
        c.encode_range(0.005, Unit::Metres).unwrap(),
        b"DIST:0000.01M\r\n"
    );
    assert_eq!(
        c.encode_range(2.675, Unit::Metres).unwrap(),
        b"DIST:0002.68M\r\n"
    );
    assert_eq!(
        c.encode_range(1.0049, Unit::Metres).unwrap(),
        b"DIST:0001.00M\r\n"
    );
    assert_eq!(
        c.encode_range(9999.994, Unit::Metres).unwrap(),
        b"DIST:9999.99M\r\n"
    );
    assert!(
        c.encode_range(9999.995, Unit::Metres).is_err(),
        "rounds to 10000.00"
    );
}

#[test]
fn seeded_round_trips_every_unit() {
    let c = codec();
    let mut d = Decoder::new(&Profile::builtin());
    let mut rng = ChaCha8Rng::seed_from_u64(400);
    for i in 0..20_000 {
        let unit = Unit::ALL[i % 3];
        // Mostly in range, some exactly on ties, some beyond the field.
        let v: f64 = match i % 5 {
            0 => f64::from(rng.random_range(0u32..1_000_000)) / 100.0 + 0.005,
            1 => rng.random_range(9990.0..10_010.0),
            _ => rng.random_range(0.0..10_000.0),
        };
        match c.encode_range(v, unit) {
            Ok(frame) => {
                let r = d.feed(&frame);
                let [Reading::Range { value, unit: u }] = r[..] else {
                    panic!("{v}: {r:?}")
                };
                assert_eq!(u, unit);
                assert!((value - v).abs() <= 0.005 + 1e-6, "{v} -> {value}");
                // Re-encoding what was decoded gives the same bytes.
                assert_eq!(c.encode_range(value, unit).unwrap(), frame);
            }
            Err(_) => assert!(v >= 9999.995 - 1e-6, "{v} refused"),
        }
    }
    assert_eq!(d.garbage_bytes(), 0);
    for r in [Reading::NoTarget, Reading::Error(4)] {
        assert_eq!(d.feed(&c.encode(&r).unwrap()), [r]);
    }
}

#[test]
fn profile_variants_round_trip() {
    let p = Profile::from_toml_over_builtin(
        "[frame]\nprefix = \"D=\"\npad = \"space\"\nint_digits = 3\ndecimals = 1\nterminator = \"\\n\"\n\
         no_target = \"NO TARGET\\n\"\n[frame.units]\nmetres = \"m\"\n",
        "test",
    )
    .unwrap();
    let c = Codec::new(&p);
    assert_eq!(c.encode_range(5.26, Unit::Metres).unwrap(), b"D=  5.3m\n");
    assert_eq!(c.no_target_frame(Unit::Feet), b"NO TARGET\n");
    let mut d = Decoder::new(&p);
    let got = d.feed(b"D=  5.3m\nNO TARGET\nERR:02\nD=999.9F\n");
    assert_eq!(
        got,
        [
            Reading::Range {
                value: 5.3,
                unit: Unit::Metres
            },
            Reading::NoTarget,
            Reading::Error(2),
            Reading::Range {
                value: 999.9,
                unit: Unit::Feet
            }
        ]
    );
    assert!(c.encode_range(1000.0, Unit::Metres).is_err());
    let p = Profile::from_toml_over_builtin("[frame]\npad = \"none\"\n", "t").unwrap();
    assert_eq!(
        Codec::new(&p).encode_range(7.5, Unit::Metres).unwrap(),
        b"DIST:7.50M\r\n"
    );
}

#[test]
fn decoder_survives_splits_garbage_and_lost_bytes() {
    let c = codec();
    let mut d = Decoder::new(&Profile::builtin());
    let mut stream = Vec::new();
    stream.extend_from_slice(b"\x00\xffjunk");
    stream.extend_from_slice(b"DIST:0001.00M\r\n");
    stream.extend_from_slice(b"DIST:0002.0"); // lost the rest of a frame
    stream.extend_from_slice(b"DIST:0003.00M\r\n");
    stream.extend_from_slice(b"DIST:0004.00M\r"); // lost LF
    stream.extend_from_slice(b"DIST:0005.00M\r\n");
    stream.extend_from_slice(b"DIST:00X6.00M\r\n"); // corrupted
    stream.extend_from_slice(&c.no_target_frame(Unit::Metres));
    stream.extend_from_slice(b"ERR:1\r\n"); // too few digits
    stream.extend_from_slice(b"ERR:07\r\n");
    let mut got = Vec::new();
    // One byte at a time, then odd chunk sizes: the same frames either way.
    for b in &stream {
        got.extend(d.feed(std::slice::from_ref(b)));
    }
    let expect = vec![
        Reading::Range {
            value: 1.0,
            unit: Unit::Metres,
        },
        Reading::Range {
            value: 3.0,
            unit: Unit::Metres,
        },
        Reading::Range {
            value: 5.0,
            unit: Unit::Metres,
        },
        Reading::NoTarget,
        Reading::Error(7),
    ];
    assert_eq!(got, expect);
    let garbage_one = d.garbage_bytes();
    assert_eq!(garbage_one, 6 + 11 + 14 + 15 + 7);
    let mut d2 = Decoder::new(&Profile::builtin());
    let got2: Vec<_> = stream.chunks(7).flat_map(|ch| d2.feed(ch)).collect();
    assert_eq!(got2, expect);
    assert_eq!(d2.garbage_bytes(), garbage_one);
}

#[test]
fn random_bytes_never_panic_and_frames_still_found() {
    let c = codec();
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let mut d = Decoder::new(&Profile::builtin());
    let mut planted = 0;
    for round in 0..2_000 {
        let n = rng.random_range(0..200);
        let junk: Vec<u8> = (0..n).map(|_| rng.random()).collect();
        d.feed(&junk);
        // Terminate the junk so it cannot swallow the planted frame.
        d.feed(b"\r\n");
        let v = f64::from(round) / 10.0;
        let frame = c.encode_range(v, Unit::Metres).unwrap();
        let got = d.feed(&frame);
        assert_eq!(
            got,
            [Reading::Range {
                value: v,
                unit: Unit::Metres
            }],
            "round {round}"
        );
        planted += 1;
    }
    assert!(d.frames() >= planted);
    assert!(d.garbage_bytes() > 100_000);
}

#[test]
fn capacity_refusal_names_the_numbers() {
    let line = SerialLine {
        baud: 9600,
        data_bits: 8,
        parity: Parity::None,
        stop_bits: 1,
        profile: None,
    };
    let e = check_line_capacity(200.0, 15, &line).unwrap_err();
    let msg = e.to_string();
    for needle in [
        "200 Hz",
        "15 B",
        "10 bit/char",
        "30000 bit/s",
        "9600 baud",
        "8N1",
        "64.0 Hz",
    ] {
        assert!(msg.contains(needle), "{needle:?} missing in: {msg}");
    }
    let l7e2 = SerialLine {
        parity: Parity::Even,
        stop_bits: 2,
        data_bits: 7,
        ..line.clone()
    };
    let msg = check_line_capacity(100.0, 15, &l7e2)
        .unwrap_err()
        .to_string();
    assert!(
        msg.contains("7E2") && msg.contains("11 bit/char") && msg.contains("16500 bit/s"),
        "{msg}"
    );
    assert!(check_line_capacity(64.0, 15, &line).is_ok());
    assert!(
        check_line_capacity(
            200.0,
            15,
            &SerialLine {
                baud: 38400,
                ..line
            }
        )
        .is_ok()
    );
}

/// A profile whose own frames cannot be read back — its terminator also occurs inside a
/// frame, or the no-target text holds the unit placeholder twice — is refused at load,
/// naming the key (fuzz finding: `no_target = "--{U}\r\n{U}\n"` with `terminator = "\n"`
/// validated, and every no-target frame then decoded as garbage).
#[test]
fn profiles_whose_frames_do_not_read_back_are_refused() {
    for (toml, key) in [
        (
            "[frame]\nterminator = \"\\n\"\nno_target = \"--{U}\\r\\n{U}\\n\"\n",
            "frame.no_target",
        ),
        (
            "[frame]\nterminator = \"\\n\"\nno_target = \"--\\n--\\n\"\n",
            "frame.no_target",
        ),
        (
            "[frame]\nprefix = \"D=\"\nterminator = \"=\"\nno_target = \"none=\"\n",
            "frame.prefix",
        ),
        (
            "[frame]\nerror_prefix = \"ERRX\"\nterminator = \"X\"\nno_target = \"none X\"\n",
            "frame.error_prefix",
        ),
    ] {
        let e = Profile::from_toml_over_builtin(toml, "test").expect_err(toml);
        let msg = e.to_string();
        assert!(msg.contains(key), "{toml}: {msg}");
    }
    // The fuzz input itself.
    let crash = std::fs::read(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../fuzz/corpus/rs400_profile/regression-terminator-inside-no-target"
    ))
    .expect("regression input");
    let end = crash.iter().position(|&b| b == 0).unwrap_or(crash.len());
    let text = String::from_utf8_lossy(&crash[..end]);
    let e = Profile::from_toml_over_builtin(&text, "fuzz").expect_err("refused");
    assert!(e.to_string().contains("frame.no_target"), "{e}");
}
