//! `umr train`, `umr infer` and `umr eval`: their arguments, and the options they make.

use std::path::PathBuf;

use clap::{Args, ValueEnum};
use umr_core::policy::config::PolicyConfig;

use crate::AppError;
use crate::commands::eval::EvalOptions;
use crate::commands::infer::InferOptions;
use crate::commands::train::TrainOptions;

/// The network's size.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum PolicySize {
    /// The default (about 1 M parameters).
    Default,
    /// The tests' (under 50 k parameters): seconds per hundred steps.
    Tiny,
}

/// Arguments of `umr train`.
#[derive(Debug, Args)]
pub struct TrainArgs {
    /// Episode files, or directories of them (`*.npz`, not `*.truth.npz`).
    #[arg(required = true)]
    pub data: Vec<PathBuf>,
    /// Checkpoint directory (gets model.safetensors, config.json, loss.csv, loss.png).
    #[arg(long)]
    pub out: PathBuf,
    /// Optimiser steps.
    #[arg(long, default_value_t = 2000)]
    pub steps: usize,
    /// Seed of the weights, batches and noise.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Samples per step.
    #[arg(long, default_value_t = 8)]
    pub batch: usize,
    /// Take a sample every this many frames.
    #[arg(long, default_value_t = 2)]
    pub stride: usize,
    /// Network size.
    #[arg(long, value_enum, default_value = "default")]
    pub size: PolicySize,
    /// Replace an existing checkpoint in --out.
    #[arg(long)]
    pub force: bool,
}

impl TryFrom<TrainArgs> for TrainOptions {
    type Error = AppError;

    fn try_from(args: TrainArgs) -> Result<Self, AppError> {
        for (flag, value) in [
            ("--steps", args.steps),
            ("--batch", args.batch),
            ("--stride", args.stride),
        ] {
            if value == 0 {
                return Err(AppError::InvalidArgument(format!(
                    "{flag} must be at least 1, not 0"
                )));
            }
        }
        let command = std::env::args().collect::<Vec<_>>().join(" ");
        Ok(Self {
            inputs: args.data,
            out: args.out,
            steps: args.steps,
            seed: args.seed,
            batch: args.batch,
            stride: args.stride,
            policy: match args.size {
                PolicySize::Default => PolicyConfig::default(),
                PolicySize::Tiny => PolicyConfig::tiny(),
            },
            force: args.force,
            command,
        })
    }
}

/// Arguments of `umr infer`.
#[derive(Debug, Args)]
pub struct InferArgs {
    /// Checkpoint directory (from `umr train`).
    pub model: PathBuf,
    /// Episode NPZ.
    pub file: PathBuf,
    /// Frame t (0-based).
    #[arg(long)]
    pub frame: usize,
    /// Seed of the cloud subsample and the prior.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
}

impl From<InferArgs> for InferOptions {
    fn from(args: InferArgs) -> Self {
        Self {
            model: args.model,
            input: args.file,
            frame: args.frame,
            seed: args.seed,
            json: args.json,
        }
    }
}

/// Arguments of `umr eval`.
#[derive(Debug, Args)]
pub struct EvalArgs {
    /// Checkpoint directory (from `umr train`).
    pub model: PathBuf,
    /// Episode NPZ files.
    #[arg(required = true)]
    pub files: Vec<PathBuf>,
    /// Predict at every this many frames.
    #[arg(long, default_value_t = 8)]
    pub stride: usize,
    /// Seed of the cloud subsamples and the priors.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Labels of the manipulated object(s) in a `labels` layer, comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "1")]
    pub manipulated: Vec<i64>,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
}

impl TryFrom<EvalArgs> for EvalOptions {
    type Error = AppError;

    fn try_from(args: EvalArgs) -> Result<Self, AppError> {
        if args.stride == 0 {
            return Err(AppError::InvalidArgument(
                "--stride must be at least 1, not 0".into(),
            ));
        }
        Ok(Self {
            model: args.model,
            inputs: args.files,
            stride: args.stride,
            seed: args.seed,
            manipulated: args.manipulated,
            json: args.json,
        })
    }
}
