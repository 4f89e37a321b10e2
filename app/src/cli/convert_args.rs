//! `umr convert`: its arguments, and the options they make.

use std::path::PathBuf;

use clap::Args;
use umr_core::episode::hand::{HandOptions, HandOrder, VirtualGripperConfig};
use umr_core::import::StateLayout;

use super::batch_args::BatchArgs;
use super::values::CompressionArg;
use crate::AppError;
use crate::batch::{InputKind, is_batch};
use crate::commands::convert::ConvertOptions;
use crate::commands::dataset_run::{DatasetJob, DatasetRun, Planned};

/// Arguments of `umr convert`.
#[derive(Debug, Args)]
pub struct ConvertArgs {
    /// Input: an episode NPZ, or a dataset — a DP3 / `DemoGen` zarr or a `LeRobot` v3 dataset (a
    /// directory, or a zip of one), a robomimic / LIBERO HDF5 file; the format is told by
    /// content.
    pub input: PathBuf,
    /// Output NPZ; a directory for every episode of a dataset (`episode_000.npz` …).
    pub output: PathBuf,
    /// Datasets: convert only this episode (0-based) into the file OUT.
    #[arg(long)]
    pub episode: Option<usize>,
    /// Datasets: the layout of the state rows, left to right, e.g. `pos3,quat_xyzw4,gripper1`
    /// or `skip7,pos3,quat_xyzw4` (fields: pos3, `quat_xyzw4`, `quat_wxyz4`, `axis_angle3`,
    /// gripper1 (0 open … 1 closed), `gripper_pm1` (−1 … +1), skipK). Required: the pose is
    /// never guessed.
    #[arg(long)]
    pub state_layout: Option<StateLayout>,
    /// Datasets: the layout of the action rows, for the gripper when the state has none,
    /// e.g. `skip6,gripper_pm1`.
    #[arg(long)]
    pub action_layout: Option<StateLayout>,
    /// Datasets with depth images (robomimic, LIBERO): the camera that makes clouds of them.
    #[command(flatten)]
    pub camera: super::CameraArgs,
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
    /// Hand demonstrations (`hand_keypoints` instead of `ee_pose`): the keypoints' joint
    /// order, `openpose` (as `WiLoR` and `HaMeR` write it) or `mano`; default: the file's
    /// `hand_order`, else `openpose`.
    #[arg(long)]
    pub hand_order: Option<HandOrder>,
    /// Hand demonstrations: the hand's instance id in `labels`, whose points are dropped;
    /// default: the file's `hand_label`, else none.
    #[arg(long)]
    pub hand_label: Option<i64>,
    /// Hand demonstrations: the thumb-to-index tip distance of a fully open gripper (m).
    #[arg(long, default_value_t = VirtualGripperConfig::default().open_width_m)]
    pub hand_open_width_m: f64,
    /// Hand demonstrations: half-width of the gripper command's dead band against keypoint
    /// jitter, in closure units (0 … 1).
    #[arg(long, default_value_t = VirtualGripperConfig::default().hysteresis)]
    pub hand_hysteresis: f64,
    /// Replace an existing output file.
    #[arg(long)]
    pub force: bool,
    /// Dataset runs: a directory of episode and dataset files (or a quoted glob) converted
    /// into OUT at their relative paths.
    #[command(flatten)]
    pub batch: BatchArgs,
}

impl ConvertArgs {
    /// One file or dataset, or a batch over a directory or glob of them.
    ///
    /// # Errors
    /// An invalid setting; `--layers-from` or `--truth` (which belong to one episode) in a
    /// batch.
    pub fn plan(self) -> Result<Planned<ConvertOptions>, AppError> {
        let inputs = vec![self.input.clone()];
        if !(self.batch.given() || is_batch(&inputs, InputKind::Datasets)) {
            return ConvertOptions::try_from(self).map(Planned::One);
        }
        let batch = self.batch.clone();
        let options = ConvertOptions::try_from(self)?;
        if options.layers_from.is_some() || options.truth.is_some() {
            return Err(AppError::InvalidArgument(
                "--layers-from and --truth belong to one episode, not to a directory or glob"
                    .into(),
            ));
        }
        Ok(Planned::Dataset(Box::new(DatasetRun {
            settings: batch.settings("convert", options.output.clone())?,
            job: DatasetJob::Convert(options),
            inputs,
            json: false,
        })))
    }
}

impl TryFrom<ConvertArgs> for ConvertOptions {
    type Error = AppError;

    fn try_from(args: ConvertArgs) -> Result<Self, AppError> {
        if args.max_points == Some(0) {
            return Err(AppError::InvalidArgument(
                "--max-points must be at least 1".into(),
            ));
        }
        if !(args.hand_open_width_m > 0.0 && args.hand_open_width_m.is_finite()) {
            return Err(AppError::InvalidArgument(format!(
                "--hand-open-width-m must be a positive length, not {}",
                args.hand_open_width_m
            )));
        }
        if !(0.0..0.5).contains(&args.hand_hysteresis) {
            return Err(AppError::InvalidArgument(format!(
                "--hand-hysteresis must be in [0, 0.5), not {}",
                args.hand_hysteresis
            )));
        }
        Ok(Self {
            hand: HandOptions {
                order: args.hand_order,
                hand_label: args.hand_label,
                gripper: VirtualGripperConfig {
                    open_width_m: args.hand_open_width_m,
                    hysteresis: args.hand_hysteresis,
                    ..VirtualGripperConfig::default()
                },
            },
            camera: args.camera.spec()?,
            episode: args.episode,
            state_layout: args.state_layout,
            action_layout: args.action_layout,
            input: args.input,
            output: args.output,
            compression: args.compression.into(),
            max_points: args.max_points,
            seed: args.seed,
            layers_from: args.layers_from,
            truth: args.truth,
            force: args.force,
            into_dir: false,
        })
    }
}
