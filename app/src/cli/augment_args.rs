//! `umr augment`: its arguments, and the options they make (the DES config validated under the
//! flags).

use std::path::PathBuf;

use clap::Args;
use umr_core::des::DesConfig;

use super::flag_error;
use super::values::CompressionArg;
use crate::AppError;
use crate::commands::augment::AugmentOptions;

/// Arguments of `umr augment`.
#[derive(Debug, Args)]
pub struct AugmentArgs {
    /// Episode NPZ (with a `foreground` or `labels` layer, else the teacher runs first).
    pub file: PathBuf,
    /// Episodes to write.
    #[arg(long, default_value_t = 10)]
    pub count: usize,
    /// Seed of the first episode (episode i uses seed + i).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Radius (m) of the disc of planar translations.
    #[arg(long, default_value_t = 0.10)]
    pub translate_m: f64,
    /// Largest yaw (rad) about the vertical axis through an object.
    #[arg(long, default_value_t = 0.5)]
    pub yaw_rad: f64,
    /// Output folder (gets <stem>_des_<i>.npz and des.json).
    #[arg(long)]
    pub out: PathBuf,
    /// Zip compression of the episodes (stored: faster to write, larger files).
    #[arg(long, value_enum, default_value = "deflate")]
    pub compression: CompressionArg,
    /// Replace existing outputs (never the source).
    #[arg(long)]
    pub force: bool,
}

impl TryFrom<AugmentArgs> for AugmentOptions {
    type Error = AppError;

    fn try_from(args: AugmentArgs) -> Result<Self, AppError> {
        let config = DesConfig {
            translate_m: args.translate_m,
            yaw_rad: args.yaw_rad,
            ..DesConfig::default()
        };
        config.validate().map_err(|e| flag_error(&e))?;
        Ok(Self {
            input: args.file,
            count: args.count,
            seed: args.seed,
            config,
            out: args.out,
            compression: args.compression.into(),
            force: args.force,
        })
    }
}
