//! `umr manifest merge`: its arguments.

use std::path::PathBuf;

use clap::{Args, Subcommand};

/// Arguments of `umr manifest`.
#[derive(Debug, Args)]
pub struct ManifestArgs {
    /// What to do with manifests.
    #[command(subcommand)]
    pub action: ManifestAction,
}

/// The `umr manifest` subcommands.
#[derive(Debug, Subcommand)]
pub enum ManifestAction {
    /// Merge the manifests of a dataset's shards (or of several runs) into one, with one line
    /// per input: the last whose output is there with its recorded hash, else the last `ok`,
    /// else the last.
    Merge {
        /// Manifests, or directories whose `manifest*.jsonl` are read.
        #[arg(required = true)]
        inputs: Vec<PathBuf>,
        /// The merged manifest (written atomically; may be one of the inputs).
        #[arg(long)]
        out: PathBuf,
        /// Print JSON.
        #[arg(long)]
        json: bool,
    },
}
