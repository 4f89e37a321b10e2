//! Batch runs over datasets: `umr segment`, `umr augment` and `umr convert` given directories
//! or globs (`docs/scale.md`).
//!
//! - [`inputs`]: what a directory or glob holds, and the relative path each input is known by.
//! - [`shard`]: `--shard I/N`, by a hash of the relative path.
//! - [`content_hash`]: the SHA-256 of an input or output (file or directory).
//! - [`manifest`]: the JSON-lines record of a run, its resume point, and `umr manifest merge`.
//! - [`runner`]: the run itself: resume, parallelism with bounded memory, failures.

pub mod content_hash;
pub mod inputs;
pub mod manifest;
pub mod runner;
pub mod shard;

pub use inputs::{BatchInput, InputKind, collect, discover, is_batch};
pub use manifest::{ManifestLine, Status};
pub use runner::{BatchEvent, BatchItem, BatchSettings, BatchSummary, run_batch};
pub use shard::Shard;
