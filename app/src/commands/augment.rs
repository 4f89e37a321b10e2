//! `umr augment FILE --count N --seed S [--translate-m R] [--yaw-rad A] --out DIR`: multiply a
//! demonstration with the Data-Efficient Strategy. Runs the segmentation teacher first when the
//! file has neither a `foreground` nor a `labels` layer, analyses the scene once, then writes
//! the outputs and `des.json` through [`umr_core::des::export`] (atomic, never over the source;
//! `des.json` rewritten after every episode so that an interrupted run describes exactly the
//! files it left). With `--validate URL` every variant is first replayed in a simulator behind
//! the robot link ([`super::sim_check`]) and written only when it succeeds there.

use std::fmt::Write as _;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use umr_core::des::{
    Des, DesConfig, DesReport, ExportError, ExportEvent, ExportOptions, export, export_checked,
};
use umr_core::episode::layer_names::{FOREGROUND, LABELS};
use umr_core::episode::{Compression, read_npz_file};
use umr_core::error::InFile;
use umr_core::segmentation::{TeacherConfig, segment};

use super::output_guard::check_outputs;
use super::sim_check::{SimCheck, ValidateOptions};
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
    /// Check every variant in a simulator first.
    pub validate: Option<ValidateOptions>,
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

/// What an export is doing between two events.
#[derive(Default, Clone, Copy)]
enum Phase {
    #[default]
    Edit,
    Check,
    Write,
}

/// Time spent drawing and editing (from each `Next` to its `Checking` or `Writing`, or to its
/// `Done` for an output given up), checking (from `Checking` on) and writing (from `Writing` to
/// `Done`).
#[derive(Default)]
struct Timing {
    mark: Option<Instant>,
    phase: Phase,
    edit: Duration,
    check: Duration,
    write: Duration,
}

impl Timing {
    fn observe(&mut self, event: ExportEvent) {
        let now = Instant::now();
        let since = self.mark.map_or(Duration::ZERO, |m| now - m);
        if !matches!(event, ExportEvent::Next { .. }) {
            *match self.phase {
                Phase::Edit => &mut self.edit,
                Phase::Check => &mut self.check,
                Phase::Write => &mut self.write,
            } += since;
        }
        self.phase = match event {
            ExportEvent::Next { .. } | ExportEvent::Done { .. } => Phase::Edit,
            ExportEvent::Checking { .. } => Phase::Check,
            ExportEvent::Writing { .. } => Phase::Write,
        };
        self.mark = Some(now);
    }
}

/// The seed in a recorder's file name `<task>_s<seed>.npz`.
#[must_use]
pub fn seed_in_name(path: &std::path::Path) -> Option<u32> {
    let stem = path.file_stem()?.to_str()?;
    let (_, digits) = stem.rsplit_once("_s")?;
    if digits.is_empty() || !digits.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    digits.parse().ok()
}

/// Connect to the simulator and replay the unedited source, which must succeed.
fn start_validation<'a>(
    validate: &ValidateOptions,
    des: &Des,
    stop: &'a AtomicBool,
    report: &mut String,
) -> Result<SimCheck<'a>, AppError> {
    let mut sim = SimCheck::connect(validate.clone(), stop)?;
    let checked = Instant::now();
    if let Err(error) = sim.check_source(des.source()) {
        sim.finish();
        return Err(error);
    }
    let _ = writeln!(
        report,
        "the source, replayed unedited in the simulator, succeeded ({:.1} s)",
        checked.elapsed().as_secs_f64()
    );
    Ok(sim)
}

/// With `--force`: a file an earlier run left at the name of an output this run dropped or gave
/// up is not this run's, and `des.json` does not list it.
fn remove_stale_outputs(options: &AugmentOptions, export: &ExportOptions, record: &DesReport) {
    let paths = export.paths();
    for gone in record.dropped.iter().chain(&record.failed) {
        let index = gone.seed.wrapping_sub(options.seed);
        if let Some(path) = usize::try_from(index).ok().and_then(|i| paths.get(i)) {
            let _ = std::fs::remove_file(path);
        }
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
    let mut sim = match &options.validate {
        Some(validate) => Some(start_validation(validate, &des, stop, &mut report)?),
        None => None,
    };
    let mut timing = Timing::default();
    let mut observer = |event| {
        timing.observe(event);
        match event {
            ExportEvent::Next { .. } => !stop.load(Ordering::Relaxed),
            ExportEvent::Done { index, total } => {
                progress(index + 1, total);
                true
            }
            ExportEvent::Writing { .. } | ExportEvent::Checking { .. } => true,
        }
    };
    let exported = match sim.as_mut() {
        Some(sim) => export_checked(&des, &export_options, &mut observer, &mut |a, edited| {
            sim.check(&des, a, edited)
        }),
        None => export(&des, &export_options, &mut observer),
    };
    let validation = sim.map(|sim| {
        let counts = (sim.succeeded, sim.tried);
        sim.finish();
        counts
    });
    let summary = exported.map_err(|error| match error {
        ExportError::Des(error) => AppError::from(InFile::new(input.display(), error)),
        other => AppError::from(other),
    })?;
    let written = summary.report.episodes.len();
    if summary.interrupted {
        let _ = writeln!(report, "interrupted after {written} episodes");
    }
    if options.force {
        remove_stale_outputs(options, &export_options, &summary.report);
    }
    if let Some((succeeded, tried)) = validation {
        let _ = writeln!(
            report,
            "validation: {succeeded} of {tried} variant(s) succeeded in the simulator ({:.0} %), \
             {} dropped (listed in des.json); {:.1} s of replays",
            100.0 * succeeded as f64 / tried.max(1) as f64,
            summary.report.dropped.len(),
            timing.check.as_secs_f64()
        );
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

#[cfg(test)]
mod tests {
    use std::path::Path;

    use super::seed_in_name;

    #[test]
    fn the_recorders_names_give_their_seed() {
        assert_eq!(seed_in_name(Path::new("runs/lift_s7.npz")), Some(7));
        assert_eq!(seed_in_name(Path::new("stackon_s120.npz")), Some(120));
        assert_eq!(seed_in_name(Path::new("lift_s.npz")), None);
        assert_eq!(seed_in_name(Path::new("lift_s7x.npz")), None);
        assert_eq!(seed_in_name(Path::new("episode.npz")), None);
    }
}
