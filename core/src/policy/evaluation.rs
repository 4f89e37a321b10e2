//! A policy against a demonstration's own chunks, at every `stride`-th frame: the Ego
//! translation error (mean over the in-episode steps k, and at the last of them), the rotation
//! error, the gripper's open/closed agreement, the World–Ego consistency of each prediction, and
//! `PriorSeg`'s intersection over union with the teacher's foreground and, when given, with the
//! labelled manipulated object.
//!
//! The translation and gripper scores are also split at the demonstration's first grasp (the
//! first frame whose gripper command is ≥ 0.5). Before it the robot reaches for an object the
//! observation shows, so the chunk is determined by what the policy sees; from it on the robot
//! carries the object to wherever the demonstrator chose, which one frame need not show (the
//! shared Lift demonstrations place the cube at spots up to 10 cm apart under one instruction),
//! so a held-out error there is partly no policy's to remove.

use candle_core::Result;

use super::batch::{Observation, pose_of};
use super::chunk_targets::chunk_targets;
use super::coupling::{Action10, Normalization};
use super::infer::Inference;
use super::model::Policy;
use crate::episode::Episode;
use crate::geometry::se3::rotation_distance_rad;

/// Pooled scores of one episode (means over the evaluated frames unless said otherwise).
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct PolicyScores {
    /// Frames evaluated.
    pub frames: usize,
    /// Ego translation error, mean over the in-episode steps (m).
    pub translation_error_m: f64,
    /// Ego translation error at the last in-episode step (m).
    pub final_translation_error_m: f64,
    /// Rotation error, mean over the in-episode steps (rad).
    pub rotation_error_rad: f64,
    /// Share of in-episode steps whose gripper command (≥ 0.5 closed) matches.
    pub gripper_accuracy: f64,
    /// World–Ego consistency, mean (m).
    pub consistency_m: f64,
    /// World–Ego consistency, worst frame (m).
    pub worst_consistency_m: f64,
    /// `PriorSeg` against the teacher's q ≥ 0.5, pooled intersection over union.
    pub prior_seg_iou_teacher: Option<f64>,
    /// `PriorSeg` against the labelled manipulated object, pooled.
    pub prior_seg_iou_labels: Option<f64>,
    /// The frames before the demonstration's first grasp.
    pub before_grasp: PhaseScores,
    /// The frames from the first grasp on (all of them are "before" when it never grasps).
    pub from_grasp: PhaseScores,
}

/// The translation and gripper scores of the frames of one phase of the demonstration.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct PhaseScores {
    /// Frames evaluated in the phase.
    pub frames: usize,
    /// Ego translation error, mean over the in-episode steps, mean over the frames (m).
    pub translation_error_m: f64,
    /// Ego translation error at the last in-episode step, mean over the frames (m).
    pub final_translation_error_m: f64,
    /// Share of the phase's in-episode steps whose gripper command matches.
    pub gripper_accuracy: f64,
}

/// Sums of one phase, turned into [`PhaseScores`] at the end.
#[derive(Default)]
struct PhaseSums {
    frames: usize,
    translation_m: f64,
    final_translation_m: f64,
    steps: usize,
    gripper_hits: usize,
}

impl PhaseSums {
    /// Both phases' sums together (the whole episode's).
    fn with(&self, other: &Self) -> Self {
        Self {
            frames: self.frames + other.frames,
            translation_m: self.translation_m + other.translation_m,
            final_translation_m: self.final_translation_m + other.final_translation_m,
            steps: self.steps + other.steps,
            gripper_hits: self.gripper_hits + other.gripper_hits,
        }
    }

    #[allow(clippy::cast_precision_loss)]
    fn scores(&self) -> PhaseScores {
        let per_frame = |sum: f64| {
            if self.frames > 0 {
                sum / self.frames as f64
            } else {
                0.0
            }
        };
        PhaseScores {
            frames: self.frames,
            translation_error_m: per_frame(self.translation_m),
            final_translation_error_m: per_frame(self.final_translation_m),
            gripper_accuracy: if self.steps > 0 {
                self.gripper_hits as f64 / self.steps as f64
            } else {
                0.0
            },
        }
    }
}

/// The first frame whose gripper command is ≥ 0.5 (closed); the frame count when none is.
#[must_use]
pub fn first_grasp_frame(gripper: &[f64]) -> usize {
    gripper
        .iter()
        .position(|g| *g >= 0.5)
        .unwrap_or(gripper.len())
}

/// The distance (m) between two physical 10-vectors' translations.
#[must_use]
pub fn translation_error_m(p: &Action10, q: &Action10) -> f64 {
    f64::from((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2)).sqrt()
}

/// The mean over the steps `mask` keeps of [`translation_error_m`]; `None` when it keeps none.
#[must_use]
pub fn mean_translation_error_m(
    predicted: &[Action10],
    target: &[Action10],
    mask: &[bool],
) -> Option<f64> {
    let errors: Vec<f64> = predicted
        .iter()
        .zip(target)
        .zip(mask)
        .filter(|(_, keep)| **keep)
        .map(|((p, q), _)| translation_error_m(p, q))
        .collect();
    (!errors.is_empty()).then(|| errors.iter().sum::<f64>() / errors.len() as f64)
}

fn iou([both, either]: [usize; 2]) -> Option<f64> {
    #[allow(clippy::cast_precision_loss)]
    (either > 0).then(|| both as f64 / either as f64)
}

/// Evaluate `policy` on `episode` at frames 0, `stride`, …; `foreground` is the teacher's q
/// (T·N) and `labels` the manipulated-object truth per point (T·N), if any. Frame t's cloud and
/// prior use seed `seed + t`.
///
/// # Errors
/// candle's.
#[allow(clippy::cast_precision_loss)]
pub fn evaluate_policy(
    policy: &Policy,
    stats: [Normalization; 2],
    episode: &Episode,
    foreground: &[f32],
    labels: Option<&[bool]>,
    stride: usize,
    seed: u64,
) -> Result<PolicyScores> {
    let config = policy.config();
    let n = episode.points_per_frame();
    let mut scores = PolicyScores::default();
    let (mut teacher, mut truth) = ([0usize; 2], [0usize; 2]);
    let grasp = first_grasp_frame(episode.gripper());
    let mut phases = [PhaseSums::default(), PhaseSums::default()];
    for t in (0..episode.frames()).step_by(stride.max(1)) {
        let frame_seed = seed.wrapping_add(t as u64);
        let observation = Observation::from_episode(episode, t, config, frame_seed);
        let indices = observation.cloud_indices.clone();
        let prediction = Inference::new(policy, stats, observation, frame_seed)?.finish()?;
        let targets = chunk_targets(
            episode.world_from_ee(),
            episode.gripper(),
            t,
            config.horizon,
        )
        .map_err(|e| candle_core::Error::Msg(e.to_string()))?;
        let valid: Vec<usize> = (0..config.horizon).filter(|&k| targets.mask[k]).collect();
        let Some(&last) = valid.last() else {
            continue;
        };
        let distance = |k: usize| translation_error_m(&prediction.ego[k], &targets.ego[k]);
        let mean_m = valid.iter().map(|&k| distance(k)).sum::<f64>() / valid.len() as f64;
        let hits = valid
            .iter()
            .filter(|&&k| (prediction.ego[k][9] >= 0.5) == (targets.ego[k][9] >= 0.5))
            .count();
        let phase = &mut phases[usize::from(t >= grasp)];
        phase.frames += 1;
        phase.translation_m += mean_m;
        phase.final_translation_m += distance(last);
        phase.steps += valid.len();
        phase.gripper_hits += hits;
        scores.rotation_error_rad += valid
            .iter()
            .map(|&k| {
                rotation_distance_rad(&pose_of(&prediction.ego[k]), &pose_of(&targets.ego[k]))
            })
            .sum::<f64>()
            / valid.len() as f64;
        scores.consistency_m += prediction.consistency.translation_m;
        scores.worst_consistency_m = scores
            .worst_consistency_m
            .max(prediction.consistency.translation_m);
        for (j, &i) in indices.iter().enumerate() {
            let predicted = prediction.foreground[j] >= 0.5;
            let by_teacher = foreground.get(t * n + i).is_some_and(|q| *q >= 0.5);
            teacher[0] += usize::from(predicted && by_teacher);
            teacher[1] += usize::from(predicted || by_teacher);
            if let Some(labels) = labels {
                let labelled = labels.get(t * n + i).copied().unwrap_or(false);
                truth[0] += usize::from(predicted && labelled);
                truth[1] += usize::from(predicted || labelled);
            }
        }
    }
    let whole = phases[0].with(&phases[1]).scores();
    scores.frames = whole.frames;
    scores.translation_error_m = whole.translation_error_m;
    scores.final_translation_error_m = whole.final_translation_error_m;
    scores.gripper_accuracy = whole.gripper_accuracy;
    if scores.frames > 0 {
        let frames = scores.frames as f64;
        scores.rotation_error_rad /= frames;
        scores.consistency_m /= frames;
    }
    scores.prior_seg_iou_teacher = iou(teacher);
    scores.prior_seg_iou_labels = labels.and_then(|_| iou(truth));
    scores.before_grasp = phases[0].scores();
    scores.from_grasp = phases[1].scores();
    Ok(scores)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_first_grasp_is_the_first_closed_command() {
        assert_eq!(first_grasp_frame(&[0.0, 0.2, 0.5, 1.0, 0.0]), 2);
        assert_eq!(first_grasp_frame(&[0.0, 0.49]), 2);
        assert_eq!(first_grasp_frame(&[]), 0);
    }

    #[test]
    fn phase_scores_are_means_of_their_own_frames() {
        let sums = PhaseSums {
            frames: 2,
            translation_m: 0.03,
            final_translation_m: 0.05,
            steps: 8,
            gripper_hits: 6,
        };
        let scores = sums.scores();
        assert_eq!(scores.frames, 2);
        assert!((scores.translation_error_m - 0.015).abs() < 1e-12);
        assert!((scores.final_translation_error_m - 0.025).abs() < 1e-12);
        assert!((scores.gripper_accuracy - 0.75).abs() < 1e-12);
        assert_eq!(PhaseSums::default().scores(), PhaseScores::default());
        let whole = sums
            .with(&PhaseSums {
                frames: 1,
                translation_m: 0.06,
                final_translation_m: 0.01,
                steps: 2,
                gripper_hits: 2,
            })
            .scores();
        assert_eq!(whole.frames, 3);
        assert!((whole.translation_error_m - 0.03).abs() < 1e-12);
        assert!((whole.final_translation_error_m - 0.02).abs() < 1e-12);
        assert!((whole.gripper_accuracy - 0.8).abs() < 1e-12);
    }
}
