//! libFuzzer target `mesh`: see `skybench_fuzz::mesh` for what it drives and checks.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| skybench_fuzz::mesh(data));
