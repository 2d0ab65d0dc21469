//! libFuzzer target `rs400_decoder`: see `skybench_fuzz::rs400_decoder` for what it drives and checks.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| skybench_fuzz::rs400_decoder(data));
