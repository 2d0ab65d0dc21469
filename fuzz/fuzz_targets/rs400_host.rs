//! libFuzzer target `rs400_host`: see `skybench_fuzz::rs400_host` for what it drives and checks.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| skybench_fuzz::rs400_host(data));
