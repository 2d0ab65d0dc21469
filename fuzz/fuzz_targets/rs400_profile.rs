//! libFuzzer target `rs400_profile`: see `skybench_fuzz::rs400_profile` for what it drives and checks.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| skybench_fuzz::rs400_profile(data));
