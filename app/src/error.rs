//! The errors of the application library: typed, carrying the core's errors (with the file
//! they concern) rather than their text, so that each is rendered once, as one line, by the
//! binary or the viewer.

use umr_core::des::{DesError, ExportError};
use umr_core::error::InFile;
use umr_core::fs::FileError;
use umr_core::policy::CandleError;
use umr_core::policy::checkpoint::CheckpointError;
use umr_core::policy::dataset::DatasetError;
use umr_core::segmentation::SegmentationError;
use umr_core::{EpisodeError, GeometryError};

/// Something a command could not do; the message names the file, frame or value.
#[derive(Debug, thiserror::Error)]
pub enum AppError {
    /// Reading, validating or writing an episode failed.
    #[error(transparent)]
    Episode(#[from] EpisodeError),
    /// A UMR chunk could not be computed for the requested frame.
    #[error(transparent)]
    Geometry(#[from] InFile<GeometryError>),
    /// The Data-Efficient Strategy could not analyse or edit the episode.
    #[error(transparent)]
    Des(#[from] InFile<DesError>),
    /// Writing an augmentation run failed.
    #[error(transparent)]
    Export(#[from] ExportError),
    /// The segmentation teacher did not finish.
    #[error(transparent)]
    Segmentation(#[from] InFile<SegmentationError>),
    /// The output file exists and `--force` was not given.
    #[error("{0}: the output file exists (pass --force to replace it)")]
    OutputExists(String),
    /// The output path is a file the command reads.
    #[error("{output}: refusing to overwrite the source demonstration {input}")]
    WouldOverwriteSource {
        /// The output path.
        output: String,
        /// The input it resolves to.
        input: String,
    },
    /// The robot link's server could not start.
    #[cfg(not(target_arch = "wasm32"))]
    #[error(transparent)]
    RobotServer(#[from] crate::robot_server::ServerError),
    /// The robot link refused, dropped or could not reach the robot.
    #[error("{0}")]
    RobotLink(String),
    /// A command-line value is invalid.
    #[error("{0}")]
    InvalidArgument(String),
    /// Headless rendering failed.
    #[error(transparent)]
    Render(#[from] crate::render::offscreen::RenderError),
    /// A policy checkpoint could not be written or read.
    #[error(transparent)]
    Checkpoint(#[from] CheckpointError),
    /// An episode gave no training samples.
    #[error(transparent)]
    Dataset(#[from] InFile<DatasetError>),
    /// The network failed (a shape or a non-finite loss).
    #[error("policy: {0}")]
    Policy(#[from] CandleError),
    /// A file other than an episode could not be read or written.
    #[error(transparent)]
    File(#[from] FileError),
    /// Logging to Rerun failed (the recording stream, its encoder, or a viewer to reach).
    #[cfg(not(target_arch = "wasm32"))]
    #[error("rerun: {0}")]
    Rerun(String),
    /// A batch run finished with inputs that failed (the summary lists them).
    #[error("{0}")]
    BatchFailed(String),
    /// `umr drive` ended early after some episodes finished: their report (text or JSON, as
    /// asked) and why it ended.
    #[error("{reason}")]
    DriveEnded {
        /// The report of the episodes that finished.
        report: String,
        /// Why the run ended.
        reason: String,
    },
    /// JSON serialisation failed.
    #[error("cannot serialise JSON: {0}")]
    Json(#[from] serde_json::Error),
}

impl From<crate::robot_link::client::LinkError> for AppError {
    fn from(error: crate::robot_link::client::LinkError) -> Self {
        Self::RobotLink(error.to_string())
    }
}
