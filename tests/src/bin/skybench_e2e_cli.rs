//! `skybench` itself (all of it is `skybench_harness::cli`), built in the e2e package
//! for the tests that run the bench as a separate process: see `tests/Cargo.toml`.

fn main() -> std::process::ExitCode {
    skybench_harness::cli::main()
}
