//! libFuzzer target `mesh_with_files`: see `skybench_fuzz::mesh_with_files` for what it drives and checks.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| skybench_fuzz::mesh_with_files(data));
