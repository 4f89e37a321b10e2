//! `umr export-rrd FILE --out x.rrd [--variant V.npz ...] [--model DIR --predict-every K]`:
//! the demonstration as a Rerun recording ([`super::rerun_log`]), DES variants beside it under
//! `variants/<name>/` and, with a checkpoint, the policy's prediction every K frames under
//! `policy/`. The recording is built in memory and written atomically, never over an input.

use std::fmt::Write as _;
use std::path::PathBuf;

use rerun::RecordingStreamBuilder;
use umr_core::episode::{Episode, read_npz_file};
use umr_core::fs::write_atomic;
use umr_core::policy::batch::Observation;
use umr_core::policy::checkpoint::{CONFIG_FILE, WEIGHTS_FILE, load};
use umr_core::policy::infer::Inference;

use super::output_guard::check_outputs;
use super::rerun_log::{
    LogOptions, Logged, log_episode, log_prediction, set_frame, variant_prefix,
};
use crate::AppError;

/// The application id of every recording UMR Studio makes.
pub const APPLICATION_ID: &str = "umr_studio";

/// What `export-rrd` does.
#[derive(Debug, Clone)]
pub struct ExportRrdOptions {
    /// The demonstration.
    pub input: PathBuf,
    /// The `.rrd` written.
    pub output: PathBuf,
    /// DES variants (or any other episodes) logged beside it.
    pub variants: Vec<PathBuf>,
    /// A policy checkpoint whose predictions are logged.
    pub model: Option<PathBuf>,
    /// Predict at every K-th frame.
    pub predict_every: usize,
    /// Seed of the predictions.
    pub seed: u64,
    /// Horizon, foreground radius.
    pub log: LogOptions,
    /// Replace an existing output (never an input).
    pub force: bool,
}

/// A Rerun error as one line (some of its messages span several).
pub(crate) fn rerun_error(error: impl std::fmt::Display) -> AppError {
    AppError::Rerun(
        error
            .to_string()
            .split_whitespace()
            .collect::<Vec<_>>()
            .join(" "),
    )
}

/// Log the predictions of the checkpoint `model` at every `every`-th frame of `episode`.
pub(crate) fn log_predictions(
    rec: &rerun::RecordingStream,
    model: &std::path::Path,
    episode: &Episode,
    every: usize,
    seed: u64,
) -> Result<usize, AppError> {
    let (policy, _, meta) = load(model)?;
    let mut count = 0;
    for t in (0..episode.frames()).step_by(every.max(1)) {
        let observation = Observation::from_episode(episode, t, policy.config(), seed);
        let prediction = Inference::new(&policy, meta.stats(), observation, seed)?.finish()?;
        set_frame(rec, episode, t);
        log_prediction(
            rec,
            &episode.world_from_ee()[t],
            &prediction.ego,
            &prediction.world,
            prediction.consistency.translation_m,
        )
        .map_err(rerun_error)?;
        count += 1;
    }
    Ok(count)
}

/// Export.
///
/// # Errors
/// [`AppError`] for a bad episode, variant or checkpoint, an output that exists or is an
/// input, or a recording that cannot be encoded or written.
pub fn run(options: &ExportRrdOptions) -> Result<String, AppError> {
    if options.predict_every == 0 {
        return Err(AppError::InvalidArgument(
            "--predict-every must be at least 1".into(),
        ));
    }
    let mut inputs = vec![options.input.clone()];
    inputs.extend(options.variants.iter().cloned());
    if let Some(model) = &options.model {
        inputs.extend([model.join(WEIGHTS_FILE), model.join(CONFIG_FILE)]);
    }
    check_outputs(
        &inputs,
        std::slice::from_ref(&options.output),
        options.force,
    )?;
    let episode = read_npz_file(&options.input)?;
    let variants = options
        .variants
        .iter()
        .map(|path| Ok((variant_prefix(path), read_npz_file(path)?)))
        .collect::<Result<Vec<_>, AppError>>()?;
    let (rec, storage) = RecordingStreamBuilder::new(APPLICATION_ID)
        .memory()
        .map_err(rerun_error)?;
    let logged = log_episode(&rec, "", &episode, &options.log).map_err(rerun_error)?;
    let mut total = Logged::default();
    for (prefix, variant) in &variants {
        let only_clouds = LogOptions {
            overlays: false,
            ..options.log
        };
        let v = log_episode(&rec, prefix, variant, &only_clouds).map_err(rerun_error)?;
        total.frames += v.frames;
        total.points += v.points;
    }
    let predictions = match &options.model {
        Some(model) => log_predictions(&rec, model, &episode, options.predict_every, options.seed)?,
        None => 0,
    };
    let bytes = storage.drain_as_bytes().map_err(rerun_error)?;
    drop(rec);
    write_atomic(&options.output, &bytes)?;
    let mut report = format!(
        "wrote {} ({:.1} MB): {} frames, {} points",
        options.output.display(),
        bytes.len() as f64 / 1e6,
        logged.frames,
        logged.points
    );
    if !variants.is_empty() {
        let _ = write!(
            report,
            "; {} variants ({} frames)",
            variants.len(),
            total.frames
        );
    }
    if predictions > 0 {
        let _ = write!(report, "; {predictions} policy predictions");
    }
    Ok(report)
}
