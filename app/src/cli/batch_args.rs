//! The flags every dataset command shares (`umr segment|augment|convert DIR|GLOB`): the shard,
//! the parallelism and the manifest.

use std::path::PathBuf;

use clap::Args;

use crate::AppError;
use crate::batch::{BatchSettings, Shard};

/// Flags of a batch run over a dataset.
#[derive(Debug, Clone, Default, Args)]
#[command(next_help_heading = "Datasets (a directory, a quoted glob or several files as input)")]
pub struct BatchArgs {
    /// Only the inputs whose relative path hashes to I mod N (0-based; SHA-256, see
    /// docs/scale.md): N jobs with I = 0 … N−1 cover the dataset, each input in one.
    #[arg(long, value_name = "I/N")]
    pub shard: Option<Shard>,
    /// Inputs worked on, and held in memory, at once (default: the threads, at most 8).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Threads shared by all inputs, the per-episode parallelism included (default:
    /// `RAYON_NUM_THREADS`, else the cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// The manifest (JSON lines) to write (default: OUT/manifest.jsonl, with --shard
    /// OUT/manifest.shard-I-of-N.jsonl).
    #[arg(long)]
    pub manifest: Option<PathBuf>,
}

impl BatchArgs {
    /// Whether a flag of batch runs was given (which makes one file a batch of one).
    #[must_use]
    pub fn given(&self) -> bool {
        self.shard.is_some()
            || self.jobs.is_some()
            || self.threads.is_some()
            || self.manifest.is_some()
    }

    /// The settings of a run of `command` into `out_root`.
    ///
    /// # Errors
    /// `--jobs 0` or `--threads 0`.
    pub fn settings(
        &self,
        command: &'static str,
        out_root: PathBuf,
    ) -> Result<BatchSettings, AppError> {
        for (flag, value) in [("--jobs", self.jobs), ("--threads", self.threads)] {
            if value == Some(0) {
                return Err(AppError::InvalidArgument(format!(
                    "{flag} must be at least 1"
                )));
            }
        }
        let threads = self.threads.unwrap_or_else(|| {
            std::env::var("RAYON_NUM_THREADS")
                .ok()
                .and_then(|v| v.parse().ok())
                .filter(|&n| n > 0)
                .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, usize::from))
        });
        Ok(BatchSettings {
            command,
            out_root,
            shard: self.shard,
            jobs: self.jobs.unwrap_or(threads.min(8)),
            threads,
            manifest: self.manifest.clone(),
            // Set by the dataset run from its job's options.
            options_sha256: String::new(),
        })
    }
}
