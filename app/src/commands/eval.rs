//! `umr eval MODEL FILE... [--stride K] [--seed S] [--json]`: a trained policy against each
//! demonstration's own chunks ([`umr_core::policy::evaluation`]): Ego translation error (mean
//! over k and at the last step, cm), rotation error (deg), gripper accuracy, World–Ego
//! consistency, and `PriorSeg`'s intersection over union with the teacher's foreground (the file's `foreground`
//! layer, else the teacher runs) and with the `labels` layer's manipulated object when present;
//! the translation error and gripper accuracy also before and from the demonstration's first
//! grasp (`before_grasp`, `from_grasp`; in the text, "pre-grasp cm" and "post-grasp cm" with
//! each phase's frame count).

use std::fmt::Write as _;
use std::path::PathBuf;

use umr_core::episode::layer_names::LABELS;
use umr_core::episode::read_npz_file;
use umr_core::policy::checkpoint::load;
use umr_core::policy::evaluation::{PhaseScores, PolicyScores, evaluate_policy};

use super::teacher_cache::TeacherCache;
use crate::AppError;

/// What `eval` does.
#[derive(Debug, Clone)]
pub struct EvalOptions {
    /// The checkpoint directory.
    pub model: PathBuf,
    /// The episodes.
    pub inputs: Vec<PathBuf>,
    /// Every how many frames to predict.
    pub stride: usize,
    /// Seed of the subsamples and priors.
    pub seed: u64,
    /// Label values of the manipulated object(s) in `labels`.
    pub manipulated: Vec<i64>,
    /// Where the teacher's foregrounds are cached.
    pub teacher_cache: TeacherCache,
    /// Print JSON instead of text.
    pub json: bool,
}

/// Evaluate.
///
/// # Errors
/// [`AppError`] naming the checkpoint or the file.
pub fn run(options: &EvalOptions) -> Result<String, AppError> {
    let (policy, _, meta) = load(&options.model)?;
    let mut results = Vec::new();
    for file in &options.inputs {
        let episode = read_npz_file(file)?;
        let (foreground, _) = options.teacher_cache.foreground(&episode, file)?;
        #[allow(clippy::cast_possible_truncation)]
        let labels: Option<Vec<bool>> = episode
            .layer(LABELS)
            .and_then(|l| l.array.data.to_f64_vec())
            .map(|values| {
                values
                    .into_iter()
                    .map(|v| options.manipulated.contains(&(v.round() as i64)))
                    .collect()
            });
        let scores = evaluate_policy(
            &policy,
            meta.stats(),
            &episode,
            &foreground,
            labels.as_deref(),
            options.stride,
            options.seed,
        )?;
        results.push((file.display().to_string(), scores));
    }
    if options.json {
        let json: Vec<serde_json::Value> = results
            .iter()
            .map(|(file, scores)| serde_json::json!({ "file": file, "scores": scores }))
            .collect();
        return Ok(serde_json::to_string_pretty(&json)?);
    }
    let mut out = format!(
        "{:<32} {:>6} {:>10} {:>10} {:>14} {:>14} {:>9} {:>8} {:>12} {:>9} {:>9}\n",
        "file",
        "frames",
        "trans cm",
        "final cm",
        "pre-grasp cm",
        "post-grasp cm",
        "rot deg",
        "gripper",
        "consist. mm",
        "IoU q",
        "IoU lab"
    );
    let cell = |v: Option<f64>| v.map_or_else(|| "-".to_string(), |v| format!("{v:.2}"));
    // A phase's mean translation error (cm) and its frames, "-" for a phase with none.
    let phase_cell = |p: &PhaseScores| {
        if p.frames == 0 {
            "-".to_string()
        } else {
            format!("{:.2} ({})", p.translation_error_m * 100.0, p.frames)
        }
    };
    for (file, s) in &results {
        let PolicyScores { frames, .. } = *s;
        let _ = writeln!(
            out,
            "{file:<32} {frames:>6} {:>10.2} {:>10.2} {:>14} {:>14} {:>9.2} {:>7.1}% {:>12.2} {:>9} {:>9}",
            s.translation_error_m * 100.0,
            s.final_translation_error_m * 100.0,
            phase_cell(&s.before_grasp),
            phase_cell(&s.from_grasp),
            s.rotation_error_rad.to_degrees(),
            s.gripper_accuracy * 100.0,
            s.consistency_m * 1e3,
            cell(s.prior_seg_iou_teacher),
            cell(s.prior_seg_iou_labels),
        );
    }
    Ok(out)
}
