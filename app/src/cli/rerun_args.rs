//! `umr export-rrd` and `umr view --rerun`: their arguments, and the options they make.

use std::path::PathBuf;

use clap::Args;
use umr_core::geometry::horizon::DEFAULT_HORIZON;

use crate::AppError;
use crate::commands::export_rrd::ExportRrdOptions;
use crate::commands::rerun_log::LogOptions;
use crate::render::scene::DEFAULT_FOREGROUND_RADIUS_M;

/// Arguments of `umr export-rrd`.
#[derive(Debug, Args)]
pub struct ExportRrdArgs {
    /// Episode NPZ.
    pub file: PathBuf,
    /// The Rerun recording written (`.rrd`).
    #[arg(long)]
    pub out: PathBuf,
    /// A DES variant (or any episode) to log beside it, under `variants/<file stem>/`;
    /// repeat for more.
    #[arg(long = "variant")]
    pub variants: Vec<PathBuf>,
    /// A policy checkpoint directory: log its predictions under `policy/`.
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// With --model, predict at every K-th frame.
    #[arg(long, default_value_t = 16)]
    pub predict_every: usize,
    /// Seed of the predictions.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Chunk horizon H of the overlays.
    #[arg(long, default_value_t = DEFAULT_HORIZON)]
    pub horizon: usize,
    /// Replace an existing output file.
    #[arg(long)]
    pub force: bool,
}

/// The overlays' settings, as the viewer's defaults.
#[must_use]
pub fn log_options(horizon: usize) -> LogOptions {
    LogOptions {
        horizon,
        foreground_radius_m: DEFAULT_FOREGROUND_RADIUS_M,
        overlays: true,
    }
}

impl TryFrom<ExportRrdArgs> for ExportRrdOptions {
    type Error = AppError;

    fn try_from(args: ExportRrdArgs) -> Result<Self, AppError> {
        if args.horizon == 0 {
            return Err(AppError::InvalidArgument(
                "--horizon must be at least 1".into(),
            ));
        }
        Ok(Self {
            input: args.file,
            output: args.out,
            variants: args.variants,
            model: args.model,
            predict_every: args.predict_every,
            seed: args.seed,
            log: log_options(args.horizon),
            force: args.force,
        })
    }
}
