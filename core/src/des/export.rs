//! Writing an augmentation run to a folder, as `umr augment` and the viewer's Export do: for
//! output i (seed `S + i`) the episode `<stem>_des_<i>.npz` (atomically) and `des.json`
//! ([`super::report`]), rewritten after every output so that a run stopped at any point
//! describes exactly the files it left. An output whose every draw is rejected is listed as
//! failed, and the run goes on. [`export_checked`] also puts every edited episode to a check
//! before writing it (`umr augment --validate` replays it in a simulator): one that fails is
//! not written and is listed as dropped, with the check's reason.

use std::path::{Path, PathBuf};

use super::report::{DesReport, FailedDraw};
use super::{Augmentation, Des, DesError};
use crate::episode::{Compression, Episode, write_npz_file};
use crate::error::EpisodeError;
use crate::fs::{FileError, write_atomic};

/// The name of the run's record in the output folder.
pub const REPORT_FILE: &str = "des.json";

/// What an export writes.
#[derive(Debug, Clone, PartialEq)]
pub struct ExportOptions {
    /// Outputs to write.
    pub count: usize,
    /// Seed of the first; output i uses `seed + i`.
    pub seed: u64,
    /// Output folder (created when missing).
    pub out: PathBuf,
    /// File names are `<stem>_des_<i>.npz`.
    pub stem: String,
    /// The source as `des.json` names it.
    pub source: String,
    /// Zip compression of the episodes.
    pub compression: Compression,
}

impl ExportOptions {
    /// An export of `count` outputs of the demonstration at `source` into `out`, named after
    /// the source's stem, with output i drawn from `seed + i`.
    #[must_use]
    pub fn of_source(
        source: &Path,
        out: PathBuf,
        count: usize,
        seed: u64,
        compression: Compression,
    ) -> Self {
        Self {
            count,
            seed,
            out,
            stem: source
                .file_stem()
                .map_or_else(|| "episode".into(), |s| s.to_string_lossy().into_owned()),
            source: source.display().to_string(),
            compression,
        }
    }

    /// The file names of the outputs, in order.
    #[must_use]
    pub fn file_names(&self) -> Vec<String> {
        (0..self.count)
            .map(|i| format!("{}_des_{i}.npz", self.stem))
            .collect()
    }

    /// The paths of the outputs, in order.
    #[must_use]
    pub fn paths(&self) -> Vec<PathBuf> {
        self.file_names()
            .iter()
            .map(|name| self.out.join(name))
            .collect()
    }
}

/// Where an export is, reported to its observer; the observer's answer to [`Self::Next`]
/// decides whether it goes on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ExportEvent {
    /// About to draw output `index` (of `total`).
    Next {
        /// Output index.
        index: usize,
        /// Outputs in all.
        total: usize,
    },
    /// Output `index` is drawn and edited; its check starts ([`export_checked`] only).
    Checking {
        /// Output index.
        index: usize,
    },
    /// Output `index` is drawn, edited (and passed its check); writing it starts.
    Writing {
        /// Output index.
        index: usize,
    },
    /// Output `index` is written (or listed as failed) and `des.json` updated.
    Done {
        /// Output index.
        index: usize,
        /// Outputs in all.
        total: usize,
    },
}

/// What an export did.
#[derive(Debug, Clone, PartialEq)]
pub struct ExportSummary {
    /// The record written as `des.json`.
    pub report: DesReport,
    /// Whether the observer stopped it before every output was done.
    pub interrupted: bool,
}

/// Why an export stopped.
#[derive(Debug, thiserror::Error)]
pub enum ExportError {
    /// The output folder could not be created.
    #[error("{}: cannot create the folder: {source}", folder.display())]
    Folder {
        /// The folder.
        folder: PathBuf,
        /// The operating-system error.
        source: std::io::Error,
    },
    /// An accepted edit did not make a valid episode.
    #[error(transparent)]
    Des(#[from] DesError),
    /// An episode could not be written.
    #[error(transparent)]
    Episode(#[from] EpisodeError),
    /// `des.json` could not be written.
    #[error(transparent)]
    Report(#[from] FileError),
    /// `des.json` could not be serialised.
    #[error("cannot serialise des.json: {0}")]
    Json(#[from] serde_json::Error),
    /// The check could not go on (not a verdict on the output: its link dropped, say).
    #[error("the check of output {index} stopped the run: {reason}")]
    Check {
        /// The output being checked.
        index: usize,
        /// Why.
        reason: String,
    },
}

/// A check of an edited episode (the augmentation, and the episode it makes).
pub type CheckFn<'a> = dyn FnMut(&Augmentation, &Episode) -> Check + 'a;

/// What a check made of an edited episode.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Check {
    /// Write it.
    Keep,
    /// Do not write it; listed as dropped with this reason.
    Drop(String),
    /// Stop the run (the check itself failed); the files written so far stay listed.
    Abort(String),
}

/// Write `options.count` augmentations of `des` (see the module docs). `observer` hears every
/// step; returning `false` at [`ExportEvent::Next`] stops the run there, leaving only complete,
/// listed files.
pub fn export(
    des: &Des,
    options: &ExportOptions,
    observer: &mut dyn FnMut(ExportEvent) -> bool,
) -> Result<ExportSummary, ExportError> {
    export_outputs(des, options, observer, None)
}

/// As [`export`], with every edited episode put to `check` before it is written (see the
/// module docs).
///
/// # Errors
/// As [`export`], and [`ExportError::Check`] when the check aborts.
pub fn export_checked(
    des: &Des,
    options: &ExportOptions,
    observer: &mut dyn FnMut(ExportEvent) -> bool,
    check: &mut CheckFn<'_>,
) -> Result<ExportSummary, ExportError> {
    export_outputs(des, options, observer, Some(check))
}

fn export_outputs(
    des: &Des,
    options: &ExportOptions,
    observer: &mut dyn FnMut(ExportEvent) -> bool,
    mut check: Option<&mut CheckFn<'_>>,
) -> Result<ExportSummary, ExportError> {
    create_folder(&options.out)?;
    let names = options.file_names();
    let total = names.len();
    let mut report = DesReport::new(options.source.clone());
    let mut interrupted = false;
    for (index, name) in names.iter().enumerate() {
        if !observer(ExportEvent::Next { index, total }) {
            interrupted = true;
            break;
        }
        let seed = options.seed.wrapping_add(index as u64);
        match des.augment(seed) {
            Ok(augmentation) => {
                let edited = des.episode(&augmentation)?;
                let verdict = match check.as_mut() {
                    Some(check) => {
                        observer(ExportEvent::Checking { index });
                        check(&augmentation, &edited)
                    }
                    None => Check::Keep,
                };
                match verdict {
                    Check::Keep => {
                        observer(ExportEvent::Writing { index });
                        write_npz_file(&options.out.join(name), &edited, options.compression)?;
                        report
                            .episodes
                            .push(DesReport::episode(des, &augmentation, name));
                    }
                    Check::Drop(reason) => report.dropped.push(FailedDraw {
                        seed,
                        error: reason,
                    }),
                    Check::Abort(reason) => return Err(ExportError::Check { index, reason }),
                }
            }
            Err(error) => report.failed.push(FailedDraw {
                seed,
                error: error.to_string(),
            }),
        }
        let text = serde_json::to_string_pretty(&report)?;
        write_atomic(&options.out.join(REPORT_FILE), text.as_bytes())?;
        observer(ExportEvent::Done { index, total });
    }
    Ok(ExportSummary {
        report,
        interrupted,
    })
}

fn create_folder(folder: &Path) -> Result<(), ExportError> {
    std::fs::create_dir_all(folder).map_err(|source| ExportError::Folder {
        folder: folder.to_path_buf(),
        source,
    })
}
