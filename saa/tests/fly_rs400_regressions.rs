//! Regressions found by fuzzing `saa fly`'s RS400 parser (`fuzz/` target
//! `saa_frames`): what the parser reports must not depend on how the serial
//! reads split the stream.

use skybench_saa::fly::rs400::{Reading, Rs400Parser, Rs400Stats};

/// Readings and counters after feeding `data` in reads of `step` bytes.
fn parse_in_steps(data: &[u8], step: usize) -> (Vec<Reading>, Rs400Stats) {
    let mut p = Rs400Parser::new();
    let readings = data
        .chunks(step)
        .flat_map(|c| p.feed(c))
        .map(|f| f.reading)
        .collect();
    (readings, p.stats())
}

/// Every read size from 1 to 40 bytes gives what one read of everything gives.
#[track_caller]
fn split_invariant(data: &[u8]) -> (Vec<Reading>, Rs400Stats) {
    let whole = parse_in_steps(data, data.len().max(1));
    for step in 1..=40 {
        assert_eq!(parse_in_steps(data, step), whole, "reads of {step} bytes");
    }
    whole
}

/// The fuzzer's input: an over-long `ERR:` frame counted as 7 garbage bytes in
/// one read but 46 when the reads split it (the bytes after the marker were
/// rescanned as garbage).
#[test]
fn fuzz_crash_overlong_frame_counted_the_same_whatever_the_reads() {
    let data = b"\x00DIS\xffDIST:12DIS2DIST:0042.T:12DIS2DIST:0042.0\x0a0\x0dMERR:\x0d\x0aerr:1238777777177777/777777777777777.777777\x0d\x0a";
    let (_, stats) = split_invariant(data);
    assert_eq!(stats.ranges, 0);
}

/// A terminated frame longer than the longest body is bad, even in one read
/// (a split read sees it grow too long before its terminator arrives).
#[test]
fn overlong_terminated_frame_is_bad_in_any_reads() {
    let mut data = b"DIST:".to_vec();
    data.extend_from_slice(&[b' '; 30]);
    data.extend_from_slice(b"1M\r\nDIST:0007.00M\r\n");
    let (readings, stats) = split_invariant(&data);
    assert_eq!(readings, vec![Reading::Range { metres: 7.0 }]);
    assert_eq!((stats.bad_frames, stats.garbage_bytes), (1, 0));
}

/// The rest of an over-long frame belongs to that bad frame, not to garbage,
/// and a marker inside it starts the next frame.
#[test]
fn overlong_frame_cut_by_a_marker() {
    let mut data = b"DIST:".to_vec();
    data.extend_from_slice(&[b'7'; 40]);
    data.extend_from_slice(b"DIST:0042.00M\r\n");
    let (readings, stats) = split_invariant(&data);
    assert_eq!(readings, vec![Reading::Range { metres: 42.0 }]);
    assert_eq!((stats.bad_frames, stats.garbage_bytes), (1, 0));
}
