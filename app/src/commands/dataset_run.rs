//! `umr segment|augment|convert` over a dataset: a directory, glob or several files in, a
//! directory out that mirrors the inputs' relative paths, through the resumable, shardable
//! batch runner of [`crate::batch`].
//!
//! | command | input | output under OUT |
//! |---|---|---|
//! | segment | `a/b.npz` | `a/b.npz` with the layers |
//! | augment | `a/b.npz` | `a/b/` with `b_des_<i>.npz` and its own `des.json` |
//! | convert | `a/b.npz` | `a/b.npz` |
//! | convert | `a/b.hdf5`, `a/b.zarr`, a `LeRobot` directory `a/b` | `a/b/episode_000.npz` … |
//!
//! Each input runs the single-file command with the same options, its output replacing what
//! an interrupted run left there (an augment folder's earlier variants and `des.json` are
//! removed first) (the manifest says which outputs are done, see
//! [`crate::batch::runner`]); an output directory inside an input directory is refused.

use std::path::PathBuf;
use std::sync::atomic::AtomicBool;

use super::augment::{AugmentOptions, seed_in_name};
use super::convert::ConvertOptions;
use super::output_guard::is_inside;
use super::segment::SegmentOptions;
use crate::AppError;
use crate::batch::content_hash::sha256_hex;
use crate::batch::inputs::roots;
use crate::batch::{
    BatchEvent, BatchInput, BatchItem, BatchSettings, BatchSummary, InputKind, ManifestLine,
    Status, discover, run_batch,
};

/// A command planned from the command line: one file, or a dataset.
#[derive(Debug)]
pub enum Planned<T> {
    /// One input, as before.
    One(T),
    /// A dataset.
    Dataset(Box<DatasetRun>),
}

/// The command a dataset run applies to each input, with its options (whose input and output
/// are replaced per input).
#[derive(Debug, Clone)]
pub enum DatasetJob {
    /// `umr segment`.
    Segment(SegmentOptions),
    /// `umr augment`; with `seed_from_names`, each source's `--validate` seed comes from its
    /// name (`_s<seed>`).
    Augment {
        /// The options.
        options: AugmentOptions,
        /// Take each source's seed from its name.
        seed_from_names: bool,
    },
    /// `umr convert`.
    Convert(ConvertOptions),
}

/// A dataset run: the job, the command line's inputs, and how the batch is run.
#[derive(Debug, Clone)]
pub struct DatasetRun {
    /// What is done to each input.
    pub job: DatasetJob,
    /// Files, directories and globs.
    pub inputs: Vec<PathBuf>,
    /// Output directory, shard, parallelism and manifest.
    pub settings: BatchSettings,
    /// Print the summary as JSON.
    pub json: bool,
}

/// An augment run that stops in the middle of a source would leave a partial output: a batch
/// stops between inputs instead.
static NEVER: AtomicBool = AtomicBool::new(false);

fn is_episode_file(input: &BatchInput) -> bool {
    !input.path.is_dir() && input.relative.to_lowercase().ends_with(".npz")
}

impl DatasetJob {
    fn kind(&self) -> InputKind {
        match self {
            Self::Convert(_) => InputKind::Datasets,
            Self::Segment(_) | Self::Augment { .. } => InputKind::Episodes,
        }
    }

    /// The command's name in the manifest.
    #[must_use]
    pub fn command(&self) -> &'static str {
        match self {
            Self::Segment(_) => "segment",
            Self::Augment { .. } => "augment",
            Self::Convert(_) => "convert",
        }
    }

    /// The SHA-256 of umr's version, the command and its options with the input, the output
    /// and `--force` left out: what an output was made with, so that a rerun with other
    /// options (another `--count`, other `--offsets`) redoes every input.
    #[must_use]
    pub fn options_sha256(&self) -> String {
        let options = match self {
            Self::Segment(options) => format!(
                "{:?}",
                SegmentOptions {
                    input: PathBuf::new(),
                    out: None,
                    force: false,
                    json: false,
                    ..options.clone()
                }
            ),
            Self::Augment {
                options,
                seed_from_names,
            } => format!(
                "{:?} {seed_from_names}",
                AugmentOptions {
                    input: PathBuf::new(),
                    out: PathBuf::new(),
                    force: false,
                    ..options.clone()
                }
            ),
            Self::Convert(options) => format!(
                "{:?}",
                ConvertOptions {
                    input: PathBuf::new(),
                    output: PathBuf::new(),
                    force: false,
                    into_dir: false,
                    ..options.clone()
                }
            ),
        };
        sha256_hex(
            format!(
                "umr {} {} {options}",
                env!("CARGO_PKG_VERSION"),
                self.command()
            )
            .as_bytes(),
        )
    }

    fn output(&self, settings: &BatchSettings, input: &BatchInput) -> PathBuf {
        let mirrored = match self {
            Self::Convert(_) if !is_episode_file(input) => input.relative_stem(),
            Self::Segment(_) | Self::Convert(_) => input.relative.clone(),
            Self::Augment { .. } => input.relative_stem(),
        };
        settings.out_root.join(mirrored)
    }

    fn work(&self, item: &BatchItem) -> Result<(), AppError> {
        let input = item.input.path.clone();
        let output = item.output.clone();
        match self {
            Self::Segment(options) => {
                let options = SegmentOptions {
                    input,
                    out: Some(output),
                    force: true,
                    json: false,
                    ..options.clone()
                };
                super::segment::run(&options, &mut |_, _| {}).map(drop)
            }
            Self::Augment {
                options,
                seed_from_names,
            } => {
                let mut options = AugmentOptions {
                    input,
                    out: output,
                    force: true,
                    ..options.clone()
                };
                remove_earlier_variants(&options.input, &options.out);
                if let (Some(validate), true) = (&mut options.validate, *seed_from_names) {
                    validate.source_seed = seed_in_name(&options.input).ok_or_else(|| {
                        AppError::InvalidArgument(format!(
                            "--validate needs the source's seed: {} does not end in _s<seed> \
                             (give --source-seed)",
                            options.input.display()
                        ))
                    })?;
                }
                super::augment::run(&options, &mut |_, _| {}, &NEVER).map(drop)
            }
            Self::Convert(options) => {
                let into_dir = !is_episode_file(&item.input);
                let options = ConvertOptions {
                    input,
                    output,
                    force: true,
                    into_dir,
                    ..options.clone()
                };
                super::convert(&options).map(drop)
            }
        }
    }
}

/// Remove what an earlier augment of `source` left in its output folder (`des.json`,
/// `<stem>_des_<i>.npz`), so that a redone folder holds this run's variants only (a run with a
/// smaller `--count` would leave the earlier run's extra ones).
fn remove_earlier_variants(source: &std::path::Path, folder: &std::path::Path) {
    let stem = source
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let prefix = format!("{stem}_des_");
    let Ok(listing) = std::fs::read_dir(folder) else {
        return;
    };
    for entry in listing.filter_map(Result::ok) {
        let name = entry.file_name().to_string_lossy().into_owned();
        let variant = name
            .strip_prefix(&prefix)
            .and_then(|rest| rest.strip_suffix(".npz"))
            .is_some_and(|i| !i.is_empty() && i.bytes().all(|b| b.is_ascii_digit()));
        if variant || name == "des.json" {
            let _ = std::fs::remove_file(entry.path());
        }
    }
}

/// The inputs of `run` (this shard's) with their outputs, and the size of the whole dataset.
///
/// # Errors
/// As [`discover`]; an output directory inside an input directory.
pub fn plan(run: &DatasetRun) -> Result<(Vec<BatchItem>, usize), AppError> {
    let out = &run.settings.out_root;
    for root in roots(&run.inputs) {
        if is_inside(out, &root) {
            return Err(AppError::WouldOverwriteSource {
                output: out.display().to_string(),
                input: format!(
                    "{} (the output directory is inside the input's)",
                    root.display()
                ),
            });
        }
    }
    let inputs = discover(&run.inputs, run.job.kind())?;
    let in_dataset = inputs.len();
    let items = inputs
        .into_iter()
        .filter(|input| {
            run.settings
                .shard
                .is_none_or(|shard| shard.contains(&input.relative))
        })
        .map(|input| BatchItem {
            output: run.job.output(&run.settings, &input),
            input,
        })
        .collect();
    Ok((items, in_dataset))
}

/// Run `run`; `events` as the batch runner reports them.
///
/// # Errors
/// See [`plan`] and [`run_batch`]; inputs that fail are in the summary, not errors.
pub fn run(
    run: &DatasetRun,
    events: &mut dyn FnMut(BatchEvent<'_>),
    stop: &AtomicBool,
) -> Result<BatchSummary, AppError> {
    let (items, in_dataset) = plan(run)?;
    let job = &run.job;
    let settings = BatchSettings {
        options_sha256: job.options_sha256(),
        ..run.settings.clone()
    };
    run_batch(
        &items,
        in_dataset,
        &settings,
        &|item| job.work(item),
        events,
        stop,
    )
}

/// One finished input as a log line: `[3/50] ok a/b.npz (1.23 s)`.
#[must_use]
pub fn progress_line(done: usize, total: usize, line: &ManifestLine, skipped: bool) -> String {
    match (line.status, skipped) {
        (Status::Ok, true) => format!(
            "[{done}/{total}] skipped {} (done before; output verified)",
            line.relative
        ),
        (Status::Ok, false) => format!(
            "[{done}/{total}] ok {} ({:.2} s)",
            line.relative, line.seconds
        ),
        (Status::Failed, _) => format!(
            "[{done}/{total}] failed {}: {}",
            line.relative,
            line.error.as_deref().unwrap_or("")
        ),
    }
}
