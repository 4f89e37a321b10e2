//! `umr convert`: its arguments, and the options they make.

use std::path::PathBuf;

use clap::Args;

use super::values::CompressionArg;
use crate::AppError;
use crate::commands::convert::ConvertOptions;

/// Arguments of `umr convert`.
#[derive(Debug, Args)]
pub struct ConvertArgs {
    /// Input episode NPZ.
    pub input: PathBuf,
    /// Output NPZ.
    pub output: PathBuf,
    /// Zip compression of the output.
    #[arg(long, value_enum, default_value = "deflate")]
    pub compression: CompressionArg,
    /// Keep at most this many points per frame (one seeded subset for all frames).
    #[arg(long)]
    pub max_points: Option<usize>,
    /// Seed of the point subset.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Import the (T, N) and (T,) numeric arrays of this NPZ as layers.
    #[arg(long)]
    pub layers_from: Option<PathBuf>,
    /// The input's ground truth (`.truth.npz`): written beside the output as
    /// `<output stem>.truth.npz`, its per-point arrays reduced with the same point subset.
    #[arg(long)]
    pub truth: Option<PathBuf>,
    /// Replace an existing output file.
    #[arg(long)]
    pub force: bool,
}

impl TryFrom<ConvertArgs> for ConvertOptions {
    type Error = AppError;

    fn try_from(args: ConvertArgs) -> Result<Self, AppError> {
        if args.max_points == Some(0) {
            return Err(AppError::InvalidArgument(
                "--max-points must be at least 1".into(),
            ));
        }
        Ok(Self {
            input: args.input,
            output: args.output,
            compression: args.compression.into(),
            max_points: args.max_points,
            seed: args.seed,
            layers_from: args.layers_from,
            truth: args.truth,
            force: args.force,
        })
    }
}
