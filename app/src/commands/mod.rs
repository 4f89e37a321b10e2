//! The `umr` subcommands as library functions: each takes its arguments and returns the text to
//! print, so tests call them directly and `main.rs` only parses arguments.

pub mod augment;
pub mod convert;
pub mod flow;
pub mod info;
pub mod render;
pub mod segment;

pub use convert::{ConvertOptions, convert};
pub use flow::{FlowReport, flow_report};
pub use info::info;
