//! `umr view FILE --rerun [URL] [--model DIR]`: view a demonstration in Rerun. The episode is
//! streamed to a live Rerun viewer, spawned from the `rerun` executable on the PATH or reached
//! at a gRPC proxy URL, with the same entities as `umr export-rrd` ([`super::rerun_log`]); with
//! a checkpoint, each policy prediction is sent as soon as it is made.

use std::fmt::Write as _;
use std::path::PathBuf;

use rerun::RecordingStreamBuilder;
use umr_core::episode::read_npz_file;
use umr_core::policy::checkpoint::{CONFIG_FILE, WEIGHTS_FILE};

use super::export_rrd::{APPLICATION_ID, log_predictions, rerun_error};
use super::rerun_log::{LogOptions, log_episode};
use crate::AppError;

/// Where the stream goes.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum RerunTarget {
    /// Spawn a Rerun viewer (or use the one already listening on the default port).
    Spawn,
    /// A running viewer or server's gRPC proxy, e.g. `rerun+http://127.0.0.1:9876/proxy`.
    Connect(String),
}

impl RerunTarget {
    /// `spawn`, or a URL.
    #[must_use]
    pub fn parse(value: &str) -> Self {
        if value == "spawn" {
            Self::Spawn
        } else {
            Self::Connect(value.to_owned())
        }
    }
}

/// What is streamed, and where.
#[derive(Debug, Clone)]
pub struct StreamOptions {
    /// The demonstration.
    pub input: PathBuf,
    /// The viewer.
    pub target: RerunTarget,
    /// A checkpoint whose predictions are streamed.
    pub model: Option<PathBuf>,
    /// Predict at every K-th frame.
    pub predict_every: usize,
    /// Horizon, foreground radius.
    pub log: LogOptions,
}

/// Stream, blocking until everything is sent.
///
/// # Errors
/// [`AppError`] for a bad episode or checkpoint, a URL that is not a Rerun proxy, a viewer
/// that cannot be spawned, or a stream that fails.
pub fn stream(options: &StreamOptions) -> Result<String, AppError> {
    if options.predict_every == 0 {
        return Err(AppError::InvalidArgument(
            "--predict-every must be at least 1".into(),
        ));
    }
    let episode = read_npz_file(&options.input)?;
    if let Some(model) = &options.model {
        // Fail before connecting when the checkpoint is not there.
        for file in [WEIGHTS_FILE, CONFIG_FILE] {
            umr_core::fs::read_bytes(&model.join(file))?;
        }
    }
    let builder = RecordingStreamBuilder::new(APPLICATION_ID);
    let rec = match &options.target {
        RerunTarget::Spawn => builder.spawn(),
        RerunTarget::Connect(url) => builder.connect_grpc_opts(url.as_str()),
    }
    .map_err(rerun_error)?;
    let logged = log_episode(&rec, "", &episode, &options.log).map_err(rerun_error)?;
    let predictions = match &options.model {
        Some(model) => log_predictions(&rec, model, &episode, options.predict_every, 0)?,
        None => 0,
    };
    rec.flush_blocking().map_err(rerun_error)?;
    let mut report = format!(
        "streamed {} to Rerun: {} frames, {} points",
        options.input.display(),
        logged.frames,
        logged.points
    );
    if predictions > 0 {
        let _ = write!(report, "; {predictions} policy predictions");
    }
    Ok(report)
}
