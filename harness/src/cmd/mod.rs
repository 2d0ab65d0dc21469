//! One module per subcommand of `skybench`.

pub mod listen;
pub mod paper;
pub mod run;
pub mod scene;
pub mod serve;
pub mod sim;
pub mod suite;
