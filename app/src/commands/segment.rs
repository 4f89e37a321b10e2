//! `umr segment FILE [--out OUT.npz] [--eval TRUTH.npz]`: run the motion-aware segmentation
//! teacher, write the episode with the `foreground` and `cue_*` layers (atomically, never over
//! the input), and score it against ground-truth labels per phase.

use std::fmt::Write as _;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Instant;

use umr_core::episode::npz::write_npz_file_reusing;
use umr_core::episode::truth::Truth;
use umr_core::episode::{Compression, read_npz_bytes};
use umr_core::error::InFile;
use umr_core::fs::read_bytes;
use umr_core::segmentation::evaluation::target_from_frame;
use umr_core::segmentation::{LabelRoles, SegmentationScores, TeacherConfig, TeacherRun, evaluate};

use super::output_guard::check_outputs;
use crate::AppError;

/// What `segment` does.
#[derive(Debug, Clone)]
pub struct SegmentOptions {
    /// The episode.
    pub input: PathBuf,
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

fn percent(v: Option<f64>) -> String {
    v.map_or_else(|| "-".to_string(), |v| format!("{:.1} %", v * 100.0))
}

/// The scores as a text table; with `target_from`, the place-target columns too (the frame
/// the target is foreground from).
#[must_use]
pub fn scores_table(scores: &SegmentationScores, target_from: Option<usize>) -> String {
    let mut out = format!(
        "at q > {}:\n{:<13} {:>6} {:>14} {:>16} {:>15}",
        scores.threshold, "phase", "frames", "object recall", "background FPR", "untouched FPR"
    );
    if target_from.is_some() {
        let _ = write!(out, " {:>14} {:>11}", "target recall", "target FPR");
    }
    out.push('\n');
    for p in &scores.phases {
        let _ = write!(
            out,
            "{:<13} {:>6} {:>14} {:>16} {:>15}",
            p.phase,
            p.frames,
            percent(p.object_recall),
            percent(p.background_fpr),
            percent(p.untouched_fpr)
        );
        if target_from.is_some() {
            let _ = write!(
                out,
                " {:>14} {:>11}",
                percent(p.target_recall),
                percent(p.target_fpr)
            );
        }
        out.push('\n');
    }
    if let Some(from) = target_from {
        let _ = writeln!(
            out,
            "the place target is foreground from frame {from} (the start of the place)"
        );
    }
    out
}

/// Segment `options.input`; `progress(done, total)` reports frames done.
pub fn run(
    options: &SegmentOptions,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<String, AppError> {
    let input = &options.input;
    check_outputs(&[input], options.out.as_slice(), options.force)?;
    let started = Instant::now();
    let bytes = read_bytes(input).map_err(umr_core::error::EpisodeError::from)?;
    let episode = Arc::new(read_npz_bytes(&input.display().to_string(), &bytes)?);
    let read_s = started.elapsed().as_secs_f64();
    let labels = options
        .eval
        .as_ref()
        .map(|path| Truth::read_file(path, episode.frames(), episode.points_per_frame()))
        .transpose()?
        .map(|truth| truth.labels);
    // The stages of `segment`, timed one by one.
    let started = Instant::now();
    let mut teacher = TeacherRun::new(Arc::clone(&episode), options.config.clone())
        .map_err(|error| InFile::new(input.display(), error))?;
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
    let mut write_s = None;
    if let Some(out) = &options.out {
        let mut segmented = (*episode).clone();
        segmentation
            .apply_to(&mut segmented)
            .map_err(|error| InFile::new(input.display(), error))?;
        let writing = Instant::now();
        // The points, colours and poses are the input's: copied as they are, still compressed.
        write_npz_file_reusing(out, &segmented, Compression::Deflated, &bytes)?;
        let seconds = writing.elapsed().as_secs_f64();
        write_s = Some(seconds);
        let _ = write!(
            report,
            "; read in {read_s:.2} s, wrote {} in {seconds:.2} s",
            out.display(),
        );
    }
    let target_from = target_from_frame(
        episode.world_from_ee(),
        episode.gripper(),
        options.config.place_radius_m,
    );
    let scores = labels.map(|labels| {
        evaluate(
            &segmentation.foreground,
            &labels,
            episode.points_per_frame(),
            episode.gripper(),
            &options.roles,
            options.threshold,
            target_from,
        )
    });
    if options.json {
        return Ok(serde_json::to_string_pretty(&serde_json::json!({
            "file": input.display().to_string(),
            "seconds": seconds,
            "stages_s": { "trees": trees_s, "comotion": comotion_s, "cues": cues_s },
            "read_s": read_s,
            "write_s": write_s,
            "comotion_queries": queries,
            "comotion_answers": {
                "exact": counts.exact,
                "bounded": counts.bounded,
                "not_needed": counts.skipped,
            },
            "out": options.out.as_ref().map(|p| p.display().to_string()),
            "scores": scores,
            "target_from_frame": (!options.roles.target.is_empty()).then_some(target_from),
        }))?);
    }
    if let Some(scores) = scores {
        report.push('\n');
        let shown = (!options.roles.target.is_empty()).then_some(target_from);
        report.push_str(&scores_table(&scores, shown));
    }
    Ok(report)
}
