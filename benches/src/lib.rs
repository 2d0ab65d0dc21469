//! `skybench-benches` has no code of its own: it builds the criterion benches that live
//! beside each crate (`bench/benches`, `harness/benches`, `saa/benches`), so that
//! criterion is nobody else's dev-dependency. See `benches/Cargo.toml`.
