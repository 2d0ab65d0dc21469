//! One module per subcommand of `skybench`.

pub mod clock;
pub mod faults;
pub mod listen;
pub mod paper;
pub mod report;
pub mod run;
pub mod scene;
pub mod score;
pub mod serve;
pub mod sim;
pub mod suite;
