//! The errors of the application library.

use umr_core::{EpisodeError, GeometryError};

/// Something a command could not do; the message names the file, frame or value.
#[derive(Debug, thiserror::Error)]
pub enum AppError {
    /// Reading, validating or writing an episode failed.
    #[error(transparent)]
    Episode(#[from] EpisodeError),
    /// A UMR chunk could not be computed for the requested frame.
    #[error("{file}: {error}")]
    Geometry {
        /// The episode file.
        file: String,
        /// What was wrong.
        error: GeometryError,
    },
    /// The output file exists and `--force` was not given.
    #[error("{0}: the output file exists (pass --force to replace it)")]
    OutputExists(String),
    /// A command-line value is invalid.
    #[error("{0}")]
    InvalidArgument(String),
    /// Headless rendering failed.
    #[error(transparent)]
    Render(#[from] crate::render::offscreen::RenderError),
    /// JSON serialisation failed.
    #[error("cannot serialise JSON: {0}")]
    Json(#[from] serde_json::Error),
}
