//! libFuzzer target `mavlink_link`: see `skybench_fuzz::mavlink_link` for what it drives and checks.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| skybench_fuzz::mavlink_link(data));
