//! Scoring a foreground against per-point instance labels: recall on the manipulated
//! object(s) and false-positive rates on the background and on objects that are never touched,
//! at `q > threshold`, pooled over the episode and per phase (pre-grasp: before the first
//! closing; carried: gripper closed; post-release: from the last opening on). A place target
//! (the object something is placed on) is foreground from the start of the place on (the place
//! window of the first carry that opens, [`crate::episode::place_window`]): it is scored by
//! recall from that frame on and by its false-positive rate before it. Robot points are not
//! scored. Label numbers differ between datasets, so the roles are parameters.

use serde::Serialize;

use crate::episode::gripper::{closed_runs, is_closed};
use crate::episode::place_window::place_window;
use crate::geometry::Pose;

/// Which labels play which role; any label not listed is background.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct LabelRoles {
    /// The manipulated object(s): scored by recall.
    pub manipulated: Vec<i64>,
    /// Not scored (robot links, the gripper, supports).
    pub ignored: Vec<i64>,
    /// Objects never touched: scored like background, separately.
    pub untouched: Vec<i64>,
    /// Place targets: foreground from the start of the place on, background before it.
    pub target: Vec<i64>,
}

impl LabelRoles {
    /// The shared robosuite Lift episodes: 0 background, 1 the cube, 2–4 the robot.
    #[must_use]
    pub fn robosuite_lift() -> Self {
        Self {
            manipulated: vec![1],
            ignored: vec![2, 3, 4],
            untouched: Vec::new(),
            target: Vec::new(),
        }
    }
}

/// The frame a place target is foreground from: the start of the place window of the first
/// carry that opens (`radius_m` as `TeacherConfig::place_radius_m`), the frame count when none
/// does.
#[must_use]
pub fn target_from_frame(world_from_ee: &[Pose], gripper: &[f64], radius_m: f64) -> usize {
    closed_runs(gripper)
        .iter()
        .find_map(|run| place_window(world_from_ee, run, radius_m, run.close))
        .map_or(gripper.len(), |window| window.start)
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
    /// Place-target points from the start of the place on.
    pub target_points_after: usize,
    /// Share of them above the threshold.
    pub target_recall: Option<f64>,
    /// Place-target points before the start of the place.
    pub target_points_before: usize,
    /// Share of them above the threshold.
    pub target_fpr: Option<f64>,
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
    target_after: [usize; 2],
    target_before: [usize; 2],
}

fn ratio([hit, all]: [usize; 2]) -> Option<f64> {
    (all > 0).then(|| hit as f64 / all as f64)
}

/// Score `foreground` (T·N, frame-major) against `labels` (T·N); place-target labels count as
/// foreground from frame `target_from` on ([`target_from_frame`]).
#[must_use]
pub fn evaluate(
    foreground: &[f32],
    labels: &[i64],
    points_per_frame: usize,
    gripper: &[f64],
    roles: &LabelRoles,
    threshold: f64,
    target_from: usize,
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
                } else if roles.target.contains(&label) {
                    if t >= target_from {
                        &mut c.target_after
                    } else {
                        &mut c.target_before
                    }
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
                target_points_after: c.target_after[1],
                target_recall: ratio(c.target_after),
                target_points_before: c.target_before[1],
                target_fpr: ratio(c.target_before),
            })
            .collect(),
    }
}
