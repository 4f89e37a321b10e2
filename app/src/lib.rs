//! `umr_app`: the UMR Studio application library. It holds everything the native `umr` binary
//! and the browser entry (`umr_web`) run: the egui viewer and its wgpu 3D view for both, and,
//! natively only, the command-line subcommands over `umr_core` and headless rendering, so that
//! `main.rs` and `umr_web` stay thin wrappers.

#[cfg(not(target_arch = "wasm32"))]
pub mod batch;
#[cfg(not(target_arch = "wasm32"))]
pub mod cli;
#[cfg(not(target_arch = "wasm32"))]
pub mod commands;
pub mod error;
#[cfg(not(target_arch = "wasm32"))]
pub mod progress;
pub mod render;
pub mod robot_link;
#[cfg(not(target_arch = "wasm32"))]
pub mod robot_server;
pub mod sample;
pub mod viewer;

pub use error::AppError;
