//! `umr augment FILE --count N --seed S [--translate-m R] [--yaw-rad A] --out DIR`: multiply a
//! demonstration with the Data-Efficient Strategy. Runs the segmentation teacher first when the
//! file has neither a `foreground` nor a `labels` layer, analyses the scene once, then writes
//! the outputs and `des.json` through [`umr_core::des::export`] (atomic, never over the source;
//! `des.json` rewritten after every episode so that an interrupted run describes exactly the
//! files it left).

use std::fmt::Write as _;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use umr_core::des::{Des, DesConfig, ExportError, ExportEvent, ExportOptions, export};
use umr_core::episode::layer_names::{FOREGROUND, LABELS};
use umr_core::episode::{Compression, read_npz_file};
use umr_core::error::InFile;
use umr_core::segmentation::{TeacherConfig, segment};

use super::output_guard::check_outputs;
use crate::AppError;

/// What `augment` does.
#[derive(Debug, Clone)]
pub struct AugmentOptions {
    /// The source demonstration.
    pub input: PathBuf,
    /// Episodes to write.
    pub count: usize,
    /// Seed of the first; episode i uses `seed + i`.
    pub seed: u64,
    /// DES settings.
    pub config: DesConfig,
    /// Output folder.
    pub out: PathBuf,
    /// Zip compression of the episodes.
    pub compression: Compression,
    /// Replace existing outputs.
    pub force: bool,
}

impl AugmentOptions {
    /// The export these options describe.
    #[must_use]
    pub fn export_options(&self) -> ExportOptions {
        ExportOptions::of_source(
            &self.input,
            self.out.clone(),
            self.count,
            self.seed,
            self.compression,
        )
    }
}

/// Time spent drawing and editing (from each `Next` to its `Writing`, or to its `Done` for an
/// output given up) and writing (from `Writing` to `Done`).
#[derive(Default)]
struct Timing {
    mark: Option<Instant>,
    edit: Duration,
    write: Duration,
    writing: bool,
}

impl Timing {
    fn observe(&mut self, event: ExportEvent) {
        let now = Instant::now();
        let since = self.mark.map_or(Duration::ZERO, |m| now - m);
        match event {
            ExportEvent::Next { .. } => self.writing = false,
            ExportEvent::Writing { .. } => {
                self.edit += since;
                self.writing = true;
            }
            ExportEvent::Done { .. } if self.writing => self.write += since,
            ExportEvent::Done { .. } => self.edit += since,
        }
        self.mark = Some(now);
    }
}

/// Run `augment`; `progress(done, total)` after each episode; stops cleanly between episodes
/// when `stop` is set.
pub fn run(
    options: &AugmentOptions,
    progress: &mut dyn FnMut(usize, usize),
    stop: &AtomicBool,
) -> Result<String, AppError> {
    let input = &options.input;
    let export_options = options.export_options();
    check_outputs(&[input], &export_options.paths(), options.force)?;
    let in_input = |error| InFile::new(input.display(), error);
    let started = Instant::now();
    let mut episode = read_npz_file(input)?;
    let mut report = String::new();
    if episode.layer(LABELS).is_none() && episode.layer(FOREGROUND).is_none() {
        let shared = Arc::new(episode);
        let segmentation = segment(
            Arc::clone(&shared),
            &TeacherConfig::default(),
            &mut |_, _| true,
        )
        .map_err(in_input)?;
        episode = Arc::try_unwrap(shared).unwrap_or_else(|a| (*a).clone());
        segmentation.apply_to(&mut episode).map_err(in_input)?;
        let _ = writeln!(
            report,
            "no foreground or labels layer: ran the segmentation teacher ({:.2} s)",
            started.elapsed().as_secs_f64()
        );
    }
    let analysed = Instant::now();
    let des = Des::new(Arc::new(episode), options.config.clone())
        .map_err(|error| InFile::new(input.display(), error))?;
    let analysis_s = analysed.elapsed().as_secs_f64();
    let mut timing = Timing::default();
    let summary = export(&des, &export_options, &mut |event| {
        timing.observe(event);
        match event {
            ExportEvent::Next { .. } => !stop.load(Ordering::Relaxed),
            ExportEvent::Done { index, total } => {
                progress(index + 1, total);
                true
            }
            ExportEvent::Writing { .. } => true,
        }
    })
    .map_err(|error| match error {
        ExportError::Des(error) => AppError::from(InFile::new(input.display(), error)),
        other => AppError::from(other),
    })?;
    let written = summary.report.episodes.len();
    if summary.interrupted {
        let _ = writeln!(report, "interrupted after {written} episodes");
    }
    let stages: Vec<String> = des.stages().iter().map(ToString::to_string).collect();
    let (edit_s, write_s) = (timing.edit.as_secs_f64(), timing.write.as_secs_f64());
    let done = summary.report.done();
    let _ = write!(
        report,
        "{}: {} object(s), {} gripper point(s) in frame 0; stages {}\n\
         wrote {written} episode(s) to {} ({} failed); analysis {analysis_s:.3} s, \
         editing {edit_s:.3} s ({:.1} episodes/s in memory), writing {write_s:.3} s \
         ({:.1} episodes/s with writing)",
        input.display(),
        des.scene().objects.len(),
        des.scene().gripper_points,
        stages.join(" "),
        options.out.display(),
        summary.report.failed.len(),
        done as f64 / edit_s.max(1e-9),
        done as f64 / (edit_s + write_s).max(1e-9),
    );
    Ok(report)
}
