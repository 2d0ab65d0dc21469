//! libFuzzer target `saa_frames`: see `skybench_fuzz::saa_frames` for what it drives and checks.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| skybench_fuzz::saa_frames(data));
