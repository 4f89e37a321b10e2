//! `umr_app`: the UMR Studio application library. It holds everything the native `umr` binary
//! and (later) the browser entry run: today the command-line subcommands over `umr_core`; the
//! egui viewer joins it so that `main.rs` and `umr_web` stay thin wrappers.

pub mod commands;
pub mod error;
pub mod render;
pub mod sample;
pub mod viewer;

pub use error::AppError;
