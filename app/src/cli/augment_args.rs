//! `umr augment`: its arguments, and the options they make (the DES config validated under the
//! flags).

use std::path::PathBuf;

use clap::Args;
use umr_core::des::DesConfig;
use umr_core::robot::safety::SafetyLimits;

use super::batch_args::BatchArgs;
use super::flag_error;
use super::values::CompressionArg;
use crate::AppError;
use crate::batch::{InputKind, is_batch};
use crate::commands::augment::{AugmentOptions, seed_in_name};
use crate::commands::dataset_run::{DatasetJob, DatasetRun, Planned};
use crate::commands::sim_check::ValidateOptions;

/// Arguments of `umr augment`.
#[derive(Debug, Args)]
pub struct AugmentArgs {
    /// Episode NPZ (with a `foreground` or `labels` layer, else the teacher runs first); or a
    /// dataset: directories, quoted globs or several files, each source augmented into
    /// OUT/<its relative path without .npz>/.
    #[arg(required = true, value_name = "FILE|DIR|GLOB")]
    pub files: Vec<PathBuf>,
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
    /// Output folder (gets <stem>_des_<i>.npz and des.json); for a dataset, the folder of
    /// one such folder per source.
    #[arg(long)]
    pub out: PathBuf,
    /// Zip compression of the episodes (stored: faster to write, larger files).
    #[arg(long, value_enum, default_value = "deflate")]
    pub compression: CompressionArg,
    /// Replace existing outputs (never the source).
    #[arg(long)]
    pub force: bool,
    /// Replay every variant in the simulator behind this robot link (`umr robot --no-sim
    /// --use-sim-time` with the robosuite robot on the source's task) and write only those that
    /// succeed; the unedited source is replayed first and must succeed.
    #[arg(long, value_name = "URL")]
    pub validate: Option<String>,
    /// The seed the source was recorded from (default: from a name ending in `_s<seed>`, as
    /// the recorder writes).
    #[arg(long, requires = "validate")]
    pub source_seed: Option<u32>,
    /// Auth token of the robot link.
    #[arg(long, requires = "validate")]
    pub token: Option<String>,
    /// Stretch the replays' time by this factor.
    #[arg(long, default_value_t = 1.0, requires = "validate")]
    pub time_scale: f64,
    /// Seconds to wait for the simulator.
    #[arg(long, default_value_t = 20.0, requires = "validate")]
    pub timeout_s: f64,
    /// Dataset runs.
    #[command(flatten)]
    pub batch: BatchArgs,
}

impl AugmentArgs {
    /// One source, or a dataset run (one simulator: with --validate, one source at a time).
    ///
    /// # Errors
    /// An invalid setting.
    pub fn plan(mut self) -> Result<Planned<AugmentOptions>, AppError> {
        if !(self.batch.given() || is_batch(&self.files, InputKind::Episodes)) {
            return AugmentOptions::try_from(self).map(Planned::One);
        }
        let (files, mut batch) = (self.files.clone(), self.batch.clone());
        let seed_from_names = self.validate.is_some() && self.source_seed.is_none();
        if seed_from_names {
            // Each source's own, from its name (checked per source).
            self.source_seed = Some(0);
        }
        if self.validate.is_some() {
            batch.jobs = Some(1);
        }
        let options = AugmentOptions::try_from(self)?;
        Ok(Planned::Dataset(Box::new(DatasetRun {
            settings: batch.settings("augment", options.out.clone())?,
            job: DatasetJob::Augment {
                options,
                seed_from_names,
            },
            inputs: files,
            json: false,
        })))
    }
}

impl TryFrom<AugmentArgs> for AugmentOptions {
    type Error = AppError;

    fn try_from(args: AugmentArgs) -> Result<Self, AppError> {
        let input = args.files.first().cloned().unwrap_or_default();
        let mut config = DesConfig {
            translate_m: args.translate_m,
            yaw_rad: args.yaw_rad,
            ..DesConfig::default()
        };
        config.validate().map_err(|e| flag_error(&e))?;
        let validate = match args.validate {
            Some(url) => {
                let timeout = super::robot_args::motion_flags(args.time_scale, args.timeout_s)?;
                let source_seed = match args.source_seed {
                    Some(seed) => seed,
                    None => seed_in_name(&input).ok_or_else(|| {
                        AppError::InvalidArgument(format!(
                            "--validate needs --source-seed: {} does not end in _s<seed>",
                            input.display()
                        ))
                    })?,
                };
                // Draw only variants the gate would pass at the replay's speed.
                config.motion_limits = Some(SafetyLimits::default().at_own_timing(args.time_scale));
                Some(ValidateOptions {
                    url,
                    token: args.token,
                    source_seed,
                    time_scale: args.time_scale,
                    timeout,
                })
            }
            None => None,
        };
        Ok(Self {
            input,
            count: args.count,
            seed: args.seed,
            config,
            out: args.out,
            compression: args.compression.into(),
            force: args.force,
            validate,
        })
    }
}
