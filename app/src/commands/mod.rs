//! The `umr` subcommands as library functions: each takes its options (built from the command
//! line by [`crate::cli`]) and returns the text to print, so tests call them directly and
//! `main.rs` only parses and dispatches. Long commands report progress through a callback.

pub mod augment;
pub mod convert;
pub mod dataset_run;
pub mod drive;
pub mod eval;
pub mod export_ply;
pub mod export_rrd;
pub mod flow;
pub mod infer;
pub mod info;
pub mod link_motion;
pub mod manifest;
pub mod output_guard;
pub mod render;
pub mod replay;
pub mod rerun_log;
pub mod rerun_stream;
pub mod robot;
pub mod segment;
pub mod sim_check;
pub mod teacher_cache;
pub mod train;
pub mod training_plot;

pub use convert::{ConvertOptions, convert};
pub use flow::{FlowReport, flow_report};
pub use info::info;
