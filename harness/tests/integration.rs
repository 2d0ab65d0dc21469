//! The harness's integration tests, one binary (as ripgrep does): each file below
//! was its own test binary, and linking the whole bench into every one of them
//! dominated `cargo test` on a small machine.
//!
//! Process-wide state is shared now: temp paths carry a per-file prefix (and the
//! pid), and no test installs signal handlers, sets env vars or changes directory.

// Helpers, compiled once for all the tests.
/// The bench's generated bad-input cases (FIFOs, devices, sparse and huge files).
#[path = "../../bench/tests/bad_input_gen.rs"]
mod bad_input_gen;
/// The `skybench` binary, temp dirs and the served pty the CLI tests share.
mod common;
/// The fuzz entry points (`fuzz/src/lib.rs`), replayed and mutated by `fuzz_corpus` and
/// `fuzz_smoke` through exactly the code the libFuzzer targets call.
#[path = "../../fuzz/src/lib.rs"]
mod fuzz_entry;
/// Scenes and flights the scoring tests share.
mod score_support;

// The tests, one module per former test binary.
mod bad_input_cli;
mod campaign_cli;
mod campaign_stats;
mod evidence_roundtrip;
mod evidence_run_cli;
mod evidence_stream_kill;
mod evidence_stream_rs400;
mod evidence_stream_serve;
mod fuzz_corpus;
mod fuzz_smoke;
mod output_integrity;
mod paper_cli;
mod score_attribution;
mod score_clearance;
mod score_verdict;
mod serve_pty;
mod signing_cli;
mod suite_cause;
mod suite_cli;
mod suite_merge;
