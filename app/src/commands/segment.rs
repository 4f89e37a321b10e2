//! `umr segment FILE [--out OUT.npz] [--eval TRUTH.npz]`: run the motion-aware segmentation
//! teacher, write the episode with the `foreground` and `cue_*` layers (atomically, never over
//! the input), and score it against ground-truth labels per phase.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

use umr_core::EpisodeError;
use umr_core::episode::npz::{check_not_source, read_file_bytes, read_npz_arrays};
use umr_core::episode::{Compression, read_npz_file, write_npz_file};
use umr_core::segmentation::{LabelRoles, SegmentationScores, TeacherConfig, TeacherRun, evaluate};

use crate::AppError;

/// What `segment` does.
#[derive(Debug, Clone)]
pub struct SegmentOptions {
    /// Teacher settings.
    pub config: TeacherConfig,
    /// Where to write the segmented episode.
    pub out: Option<PathBuf>,
    /// Ground truth to score against (an NPZ with `labels` (T, N)).
    pub eval: Option<PathBuf>,
    /// Label roles of the ground truth.
    pub roles: LabelRoles,
    /// Threshold on q for the scores.
    pub threshold: f64,
    /// Replace an existing output (never the input).
    pub force: bool,
    /// Print JSON instead of text.
    pub json: bool,
}

/// Read the per-point `labels` (T, N) of a ground-truth NPZ.
pub fn read_labels(path: &Path, frames: usize, points: usize) -> Result<Vec<i64>, AppError> {
    let name = path.display().to_string();
    let bytes = read_file_bytes(path)?;
    let arrays = read_npz_arrays(&bytes).map_err(|kind| EpisodeError::new(&name, kind))?;
    let (_, labels) = arrays
        .into_iter()
        .find(|(key, _)| key == "labels")
        .ok_or_else(|| AppError::InvalidArgument(format!("{name}: no `labels` array")))?;
    if labels.shape != [frames, points] {
        return Err(AppError::InvalidArgument(format!(
            "{name}: `labels` has shape {:?}, the episode is ({frames}, {points})",
            labels.shape
        )));
    }
    (0..labels.data.len())
        .map(|i| {
            labels
                .data
                .get_f64(i)
                .filter(|v| v.fract() == 0.0)
                .map(|v| v as i64)
                .ok_or_else(|| {
                    AppError::InvalidArgument(format!(
                        "{name}: `labels` element {i} is not an integer"
                    ))
                })
        })
        .collect()
}

fn percent(v: Option<f64>) -> String {
    v.map_or_else(|| "-".to_string(), |v| format!("{:.1} %", v * 100.0))
}

/// The scores as a text table.
#[must_use]
pub fn scores_table(scores: &SegmentationScores) -> String {
    let mut out = format!(
        "at q > {}:\n{:<13} {:>6} {:>14} {:>16} {:>15}\n",
        scores.threshold, "phase", "frames", "object recall", "background FPR", "untouched FPR"
    );
    for p in &scores.phases {
        let _ = writeln!(
            out,
            "{:<13} {:>6} {:>14} {:>16} {:>15}",
            p.phase,
            p.frames,
            percent(p.object_recall),
            percent(p.background_fpr),
            percent(p.untouched_fpr)
        );
    }
    out
}

/// Segment `input`; `progress(done, total)` reports frames done.
pub fn run(
    input: &Path,
    options: &SegmentOptions,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<String, AppError> {
    if let Some(out) = &options.out {
        check_not_source(input, out)?;
        if out.exists() && !options.force {
            return Err(AppError::OutputExists(out.display().to_string()));
        }
    }
    let episode = Arc::new(read_npz_file(input)?);
    let labels = match &options.eval {
        Some(path) => Some(read_labels(
            path,
            episode.frames(),
            episode.points_per_frame(),
        )?),
        None => None,
    };
    // The stages of `segment`, timed one by one.
    let started = Instant::now();
    let mut teacher = TeacherRun::new(Arc::clone(&episode), options.config.clone());
    let trees_s = started.elapsed().as_secs_f64();
    let queries = teacher.comotion_queries();
    loop {
        let (done, total) = teacher.progress();
        progress(done, total);
        if teacher.step(32) {
            break;
        }
    }
    let (done, total) = teacher.progress();
    progress(done, total);
    let counts = teacher.query_counts();
    let comotion_s = started.elapsed().as_secs_f64() - trees_s;
    let segmentation = teacher.finish();
    let seconds = started.elapsed().as_secs_f64();
    let cues_s = seconds - trees_s - comotion_s;
    let mut report = format!(
        "{}: {} frames x {} points segmented in {seconds:.2} s (trees {trees_s:.2} s, \
         co-motion {comotion_s:.2} s: {queries} queries, {:.1} M/s, of them {} exact, {} \
         bounded, {} not needed; cues {cues_s:.2} s)",
        input.display(),
        episode.frames(),
        episode.points_per_frame(),
        queries as f64 / comotion_s.max(1e-9) / 1e6,
        counts.exact,
        counts.bounded,
        counts.skipped,
    );
    if let Some(out) = &options.out {
        let mut segmented = (*episode).clone();
        segmentation
            .apply_to(&mut segmented)
            .map_err(|e| AppError::InvalidArgument(format!("{}: {e}", input.display())))?;
        write_npz_file(out, &segmented, Compression::Deflated)?;
        let _ = write!(report, "; wrote {}", out.display());
    }
    let scores = labels.map(|labels| {
        evaluate(
            &segmentation.foreground,
            &labels,
            episode.points_per_frame(),
            episode.gripper(),
            &options.roles,
            options.threshold,
        )
    });
    if options.json {
        return Ok(serde_json::to_string_pretty(&serde_json::json!({
            "file": input.display().to_string(),
            "seconds": seconds,
            "stages_s": { "trees": trees_s, "comotion": comotion_s, "cues": cues_s },
            "comotion_queries": queries,
            "comotion_answers": {
                "exact": counts.exact,
                "bounded": counts.bounded,
                "not_needed": counts.skipped,
            },
            "out": options.out.as_ref().map(|p| p.display().to_string()),
            "scores": scores,
        }))?);
    }
    if let Some(scores) = scores {
        report.push('\n');
        report.push_str(&scores_table(&scores));
    }
    Ok(report)
}
