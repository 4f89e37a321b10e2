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

/// How long sending what was logged may take once everything is logged.
pub const SEND_TIMEOUT: std::time::Duration = std::time::Duration::from_secs(30);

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

/// Fail at once when nothing listens at the `host:port` of a `scheme://host:port/path` URL
/// (the Rerun SDK would keep the data and retry forever); a URL of another form is left to
/// the SDK to judge.
fn check_reachable(url: &str) -> Result<(), AppError> {
    let Some(authority) = url
        .split_once("://")
        .and_then(|(_, rest)| rest.split('/').next())
    else {
        return Ok(());
    };
    let Ok(addresses) = std::net::ToSocketAddrs::to_socket_addrs(authority) else {
        return Ok(());
    };
    let timeout = std::time::Duration::from_secs(5);
    if addresses
        .into_iter()
        .any(|a| std::net::TcpStream::connect_timeout(&a, timeout).is_ok())
    {
        Ok(())
    } else {
        Err(rerun_error(format!(
            "{url}: nothing listens there (start a viewer with `rerun`, or leave the URL out \
             to spawn one)"
        )))
    }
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
    if let RerunTarget::Connect(url) = &options.target {
        check_reachable(url)?;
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
    // A viewer that stops answering must not hang the command.
    if let Err(error) = rec.flush_with_timeout(SEND_TIMEOUT) {
        // Dropping the stream would wait for the unsent data forever; the command ends here.
        std::mem::forget(rec);
        return Err(rerun_error(format!(
            "{}: not everything was sent within {} s ({error})",
            match &options.target {
                RerunTarget::Spawn => "the spawned viewer",
                RerunTarget::Connect(url) => url.as_str(),
            },
            SEND_TIMEOUT.as_secs()
        )));
    }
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
