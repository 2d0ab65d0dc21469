//! One module per subcommand of `skybench`.

pub mod listen;
pub mod scene;
pub mod sim;
