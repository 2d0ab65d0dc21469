//! libFuzzer target `scene`: see `skybench_fuzz::scene` for what it drives and checks.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| skybench_fuzz::scene(data));
