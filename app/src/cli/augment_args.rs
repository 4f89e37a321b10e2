//! `umr augment`: its arguments, and the options they make (the DES config validated under the
//! flags).

use std::path::PathBuf;

use clap::Args;
use umr_core::des::DesConfig;
use umr_core::robot::safety::SafetyLimits;

use super::flag_error;
use super::values::CompressionArg;
use crate::AppError;
use crate::commands::augment::AugmentOptions;
use crate::commands::sim_check::ValidateOptions;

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
}

/// The seed in a recorder's file name `<task>_s<seed>.npz`.
fn seed_in_name(path: &std::path::Path) -> Option<u32> {
    let stem = path.file_stem()?.to_str()?;
    let (_, digits) = stem.rsplit_once("_s")?;
    if digits.is_empty() || !digits.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    digits.parse().ok()
}

impl TryFrom<AugmentArgs> for AugmentOptions {
    type Error = AppError;

    fn try_from(args: AugmentArgs) -> Result<Self, AppError> {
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
                    None => seed_in_name(&args.file).ok_or_else(|| {
                        AppError::InvalidArgument(format!(
                            "--validate needs --source-seed: {} does not end in _s<seed>",
                            args.file.display()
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
            input: args.file,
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

#[cfg(test)]
mod tests {
    use std::path::Path;

    use super::seed_in_name;

    #[test]
    fn the_recorders_names_give_their_seed() {
        assert_eq!(seed_in_name(Path::new("runs/lift_s7.npz")), Some(7));
        assert_eq!(seed_in_name(Path::new("stackon_s120.npz")), Some(120));
        assert_eq!(seed_in_name(Path::new("lift_s.npz")), None);
        assert_eq!(seed_in_name(Path::new("lift_s7x.npz")), None);
        assert_eq!(seed_in_name(Path::new("episode.npz")), None);
    }
}
