//! The `umr` command line: its clap definitions, and the conversion of each subcommand's
//! arguments into the options of [`crate::commands`]. `main.rs` parses with [`Cli`] and
//! dispatches; whatever a value means is decided here, once.
//!
//! Lists are comma-separated (`--offsets 1,2,4`, clap's `value_delimiter`). Settings that a
//! core config validates (`DesConfig::validate`, `TeacherConfig::validate`) are reported under
//! the flag that set them (`--yaw-rad must be a finite angle >= 0, not -1`).

mod augment_args;
mod batch_args;
mod camera_args;
mod convert_args;
mod manifest_args;
mod ply_args;
mod policy_args;
mod render_args;
mod rerun_args;
mod robot_args;
mod segment_args;
mod values;

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use clap::{Args, Parser, Subcommand};
use umr_core::ConfigError;
use umr_core::geometry::horizon::DEFAULT_HORIZON;

pub use augment_args::AugmentArgs;
pub use batch_args::BatchArgs;
pub use camera_args::CameraArgs;
pub use convert_args::ConvertArgs;
pub use manifest_args::{ManifestAction, ManifestArgs};
pub use ply_args::ExportPlyArgs;
pub use policy_args::{EvalArgs, InferArgs, PolicySize, TrainArgs};
pub use render_args::{RenderArgs, parse_ghosts, parse_size};
pub use rerun_args::{ExportRrdArgs, log_options};
pub use robot_args::{DriveArgs, ReplayArgs, RobotArgs, parse_workspace};
pub use segment_args::SegmentArgs;
pub use values::{CameraArg, ColorArg, CompressionArg, ViewArg};

use crate::AppError;

/// UMR Studio: inspect demonstrations through World Flow and Ego Trajectory.
#[derive(Debug, Parser)]
#[command(name = "umr", version, about)]
pub struct Cli {
    /// What to do (default: open the viewer on the bundled sample).
    #[command(subcommand)]
    pub command: Option<Command>,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Open the viewer (default: the bundled sample).
    View(ViewArgs),
    /// Frames, points, duration, gripper events, EE path length, bounding box and layers.
    Info(InfoArgs),
    /// The UMR chunk at one frame: Ego Trajectory, World Flow, actions and the conjugation residual.
    Flow(FlowArgs),
    /// Render the 3D view of one frame offscreen to a PNG (no window or display needed).
    Render(RenderArgs),
    /// Motion-aware segmentation: write `foreground` and `cue_*` layers, score against labels.
    Segment(SegmentArgs),
    /// Multiply a demonstration with the Data-Efficient Strategy: perturbed objects, edited
    /// interactions, regenerated free-space motion; writes the episodes and des.json.
    Augment(AugmentArgs),
    /// Validate and rewrite an episode, or import a dataset (atomic; never over the input).
    Convert(ConvertArgs),
    /// The manifests of dataset runs: merge the shards' into one.
    Manifest(ManifestArgs),
    /// Write a demonstration (with DES variants and policy predictions) as a Rerun recording.
    ExportRrd(ExportRrdArgs),
    /// Write one frame's cloud as PLY, its colours and per-point layers as vertex properties.
    ExportPly(ExportPlyArgs),
    /// Train the policy (coupled flow matching over World and Ego) on demonstrations.
    Train(TrainArgs),
    /// Predict both action chunks at one frame with a trained policy.
    Infer(InferArgs),
    /// Score a trained policy against demonstrations' own chunks.
    Eval(EvalArgs),
    /// Serve the robot link (rosbridge v2 over WebSocket) with the safety gate and a built-in
    /// simulated robot.
    Robot(RobotArgs),
    /// Preview a demonstration's motion on a connected robot; execute it with --confirm.
    Replay(ReplayArgs),
    /// Close the loop: the policy drives a connected robot from its view, chunk by chunk,
    /// each previewed and confirmed.
    Drive(DriveArgs),
}

/// Arguments of `umr view`.
#[derive(Debug, Args)]
pub struct ViewArgs {
    /// Episode NPZ, or a dataset (DP3 zarr, robomimic / LIBERO HDF5, `LeRobot` v3; see
    /// `umr convert`).
    pub file: Option<PathBuf>,
    /// Datasets: the episode to open (0-based; default 0).
    #[arg(long)]
    pub episode: Option<usize>,
    /// Datasets: the layout of the state rows (as for `umr convert`).
    #[arg(long)]
    pub state_layout: Option<umr_core::import::StateLayout>,
    /// Datasets: the layout of the action rows (as for `umr convert`).
    #[arg(long)]
    pub action_layout: Option<umr_core::import::StateLayout>,
    /// Datasets with depth images: the camera that makes clouds of them (as for `umr convert`).
    #[command(flatten)]
    pub camera: CameraArgs,
    /// View it in Rerun instead of this viewer: stream the episode (and, with --model, the
    /// policy's predictions as they are made) to a Rerun viewer, spawned from the `rerun`
    /// executable on the PATH (`pip install rerun-sdk`), or the one at this URL
    /// (`rerun+http://127.0.0.1:9876/proxy`).
    #[arg(long, value_name = "URL", num_args = 0..=1, default_missing_value = "spawn")]
    pub rerun: Option<String>,
    /// With --rerun, a policy checkpoint directory whose predictions are streamed.
    #[arg(long, requires = "rerun")]
    pub model: Option<PathBuf>,
    /// With --model, predict at every K-th frame.
    #[arg(long, default_value_t = 16)]
    pub predict_every: usize,
}

/// Arguments of `umr info`.
#[derive(Debug, Args)]
pub struct InfoArgs {
    /// Episode NPZ (default: the bundled sample).
    pub file: Option<PathBuf>,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
}

/// Arguments of `umr flow`.
#[derive(Debug, Args)]
pub struct FlowArgs {
    /// Episode NPZ.
    pub file: PathBuf,
    /// Frame t (0-based).
    #[arg(long)]
    pub frame: usize,
    /// Horizon H (≥ 1).
    #[arg(long, default_value_t = DEFAULT_HORIZON)]
    pub horizon: usize,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
}

/// A core config's error under the flag that set the field (`yaw_rad` → `--yaw-rad`).
#[must_use]
pub fn flag_error(error: &ConfigError) -> AppError {
    prefixed_flag_error("", error)
}

/// [`flag_error`] for flags named with a prefix before the field (`des-`: `yaw_rad` →
/// `--des-yaw-rad`).
#[must_use]
pub fn prefixed_flag_error(prefix: &str, error: &ConfigError) -> AppError {
    AppError::InvalidArgument(format!(
        "--{prefix}{} must be {}, not {}",
        error.field.replace('_', "-"),
        error.expected,
        error.value
    ))
}

/// A flag that Ctrl-C sets, so that a long command stops between two units of work. Without a
/// handler (one is already installed), Ctrl-C still never leaves a partial file: every write
/// goes to a temporary file renamed into place.
#[must_use]
pub fn stop_on_ctrl_c() -> Arc<AtomicBool> {
    let stop = Arc::new(AtomicBool::new(false));
    let handler_stop = Arc::clone(&stop);
    let _ = ctrlc::set_handler(move || handler_stop.store(true, Ordering::Relaxed));
    stop
}

#[cfg(test)]
mod tests {
    use clap::Parser as _;

    use super::{Cli, Command, parse_ghosts, parse_size};

    #[test]
    fn lists_split_on_commas_and_sizes_and_ghosts_parse() {
        let cli = Cli::try_parse_from([
            "umr",
            "segment",
            "a.npz",
            "--out",
            "b.npz",
            "--offsets",
            "1,3,9",
        ])
        .unwrap();
        let Some(Command::Segment(args)) = cli.command else {
            panic!("not segment");
        };
        assert_eq!(args.offsets, vec![1, 3, 9]);
        assert_eq!(args.ignored, vec![2, 3, 4]);
        assert!(args.untouched.is_empty());
        assert!(
            Cli::try_parse_from([
                "umr",
                "segment",
                "a.npz",
                "--eval",
                "t.npz",
                "--offsets",
                "1,x"
            ])
            .is_err()
        );
        assert_eq!(parse_size("640x480").unwrap(), (640, 480));
        assert!(parse_size("0x10").is_err());
        assert_eq!(parse_ghosts(&["none".into()]).unwrap(), Vec::<usize>::new());
        assert_eq!(parse_ghosts(&["4".into(), "8".into()]).unwrap(), vec![4, 8]);
        assert!(parse_ghosts(&["4".into(), "none".into()]).is_err());
        assert!(parse_ghosts(&["0".into()]).is_err());
    }

    #[test]
    fn a_source_share_needs_des_and_a_fraction() {
        let options = |extra: &[&str]| {
            let cli = Cli::try_parse_from(
                ["umr", "train", "a.npz", "--out", "m"]
                    .iter()
                    .chain(extra)
                    .copied(),
            )
            .unwrap();
            let Some(Command::Train(args)) = cli.command else {
                panic!("not train");
            };
            crate::commands::train::TrainOptions::try_from(args)
        };
        let taken = options(&["--des", "10", "--source-share", "0.5"]).unwrap();
        assert_eq!(taken.source_share, Some(0.5));
        assert_eq!(taken.des_config, umr_core::des::DesConfig::default());
        let wider = options(&["--des", "10", "--des-translate-m", "0.14"]).unwrap();
        assert!((wider.des_config.translate_m - 0.14).abs() < 1e-12);
        let error = options(&["--des", "10", "--des-yaw-rad=-1"]).unwrap_err();
        assert!(
            error.to_string().starts_with("--des-yaw-rad must be"),
            "{error}"
        );
        assert_eq!(options(&[]).unwrap().source_share, None);
        let alone = options(&["--source-share", "0.5"]).unwrap_err();
        assert!(alone.to_string().contains("needs --des"), "{alone}");
        for bad in ["1.5", "-0.1", "NaN"] {
            let share = format!("--source-share={bad}");
            let error = options(&["--des", "2", &share]).unwrap_err();
            assert!(error.to_string().contains("[0, 1]"), "{bad}: {error}");
        }
    }
}
