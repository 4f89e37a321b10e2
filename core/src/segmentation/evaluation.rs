//! Scoring a foreground against per-point instance labels: recall on the manipulated
//! object(s) and false-positive rates on the background and on objects that are never touched,
//! at `q > threshold`, pooled over the episode and per phase (pre-grasp: before the first
//! closing; carried: gripper closed; post-release: from the last opening on). Robot points and
//! supports (objects something is placed on) are not scored. Label numbers differ between
//! datasets, so the roles are parameters.

use serde::Serialize;

use crate::episode::gripper::{closed_runs, is_closed};

/// Which labels play which role; any label not listed is background.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct LabelRoles {
    /// The manipulated object(s): scored by recall.
    pub manipulated: Vec<i64>,
    /// Not scored (robot links, the gripper, supports).
    pub ignored: Vec<i64>,
    /// Objects never touched: scored like background, separately.
    pub untouched: Vec<i64>,
}

impl LabelRoles {
    /// The shared robosuite Lift episodes: 0 background, 1 the cube, 2–4 the robot.
    #[must_use]
    pub fn robosuite_lift() -> Self {
        Self {
            manipulated: vec![1],
            ignored: vec![2, 3, 4],
            untouched: Vec::new(),
        }
    }
}

/// Scores of one phase.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PhaseScores {
    /// `pooled`, `pre_grasp`, `carried` or `post_release`.
    pub phase: &'static str,
    /// Frames in the phase.
    pub frames: usize,
    /// Manipulated-object points.
    pub object_points: usize,
    /// Share of them above the threshold (`None` without any).
    pub object_recall: Option<f64>,
    /// Background points.
    pub background_points: usize,
    /// Share of them above the threshold.
    pub background_fpr: Option<f64>,
    /// Untouched-object points.
    pub untouched_points: usize,
    /// Share of them above the threshold.
    pub untouched_fpr: Option<f64>,
}

/// Scores of an episode.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SegmentationScores {
    /// The threshold on q.
    pub threshold: f64,
    /// Pooled first, then the phases.
    pub phases: Vec<PhaseScores>,
}

impl SegmentationScores {
    /// The scores of `phase`.
    #[must_use]
    pub fn phase(&self, phase: &str) -> Option<&PhaseScores> {
        self.phases.iter().find(|p| p.phase == phase)
    }
}

#[derive(Default)]
struct Counts {
    frames: usize,
    object: [usize; 2],
    background: [usize; 2],
    untouched: [usize; 2],
}

fn ratio([hit, all]: [usize; 2]) -> Option<f64> {
    (all > 0).then(|| hit as f64 / all as f64)
}

/// Score `foreground` (T·N, frame-major) against `labels` (T·N).
#[must_use]
pub fn evaluate(
    foreground: &[f32],
    labels: &[i64],
    points_per_frame: usize,
    gripper: &[f64],
    roles: &LabelRoles,
    threshold: f64,
) -> SegmentationScores {
    let frames = gripper.len();
    let carries = closed_runs(gripper);
    let first_close = carries.first().map_or(frames, |c| c.close);
    let last_open = carries.last().map_or(frames, |c| c.open);
    let names = ["pooled", "pre_grasp", "carried", "post_release"];
    let mut counts: [Counts; 4] = Default::default();
    for (t, &command) in gripper.iter().enumerate() {
        let phases = [true, t < first_close, is_closed(command), t >= last_open];
        for (p, &inside) in phases.iter().enumerate() {
            if inside {
                counts[p].frames += 1;
            }
        }
        for i in 0..points_per_frame {
            let k = t * points_per_frame + i;
            let (Some(&label), Some(&q)) = (labels.get(k), foreground.get(k)) else {
                continue;
            };
            let hit = usize::from(f64::from(q) > threshold);
            for (p, &inside) in phases.iter().enumerate() {
                if !inside {
                    continue;
                }
                let c = &mut counts[p];
                let slot = if roles.manipulated.contains(&label) {
                    &mut c.object
                } else if roles.ignored.contains(&label) {
                    continue;
                } else if roles.untouched.contains(&label) {
                    &mut c.untouched
                } else {
                    &mut c.background
                };
                slot[0] += hit;
                slot[1] += 1;
            }
        }
    }
    SegmentationScores {
        threshold,
        phases: names
            .iter()
            .zip(counts)
            .map(|(&phase, c)| PhaseScores {
                phase,
                frames: c.frames,
                object_points: c.object[1],
                object_recall: ratio(c.object),
                background_points: c.background[1],
                background_fpr: ratio(c.background),
                untouched_points: c.untouched[1],
                untouched_fpr: ratio(c.untouched),
            })
            .collect(),
    }
}
