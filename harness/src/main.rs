//! `skybench`: the bench's command line (all of it is [`skybench_harness::cli`]).

fn main() -> std::process::ExitCode {
    skybench_harness::cli::main()
}
