//! A parallel gripper read off a human hand, one frame at a time.
//!
//! With `k` the frame's keypoints (world frame):
//!
//! * grip point `p = (k_thumb_tip + k_index_tip) / 2`;
//! * closing axis `y = normalise(k_index_tip − k_thumb_tip)` (thumb → index), across the jaws
//!   as a robot's fingers slide;
//! * approach `z`: from the wrist through the knuckles, `a = mean(k_MCP) − k_wrist` for the
//!   index, middle, ring and little knuckles, made orthogonal to the jaws,
//!   `z = normalise(a − (a·y) y)`: wrist → fingertips, as a robot's fingers point;
//! * `x = y × z`, so `world_from_ee = [x y z | p]` is a right-handed rigid pose in the robot
//!   episodes' end-effector convention (`docs/episode-format.md`).
//! * closure `c = 1 − clamp(‖k_index_tip − k_thumb_tip‖ / w_open, 0, 1)`, turned into the
//!   gripper command by a dead band of half-width `h`: the command takes the closure's value
//!   when it moves more than `h` away from the command, or reaches 0 or 1, and holds otherwise,
//!   so keypoint jitter below `h` never opens or closes the gripper.
//!
//! Pinched fingers bring the tips together and leave no closing axis: then the thumb IP → index
//! DIP direction is used, and failing that the previous frame's axis; the approach falls back
//! to the previous frame's alike. Only a first frame with neither is an error.

use nalgebra::{Matrix3, Matrix4, Vector3};

use super::joints::{HAND_KEYPOINTS, HandJoints};

/// One frame's keypoints.
pub type HandFrame = [[f64; 3]; HAND_KEYPOINTS];

/// How a hand becomes a gripper.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VirtualGripperConfig {
    /// Thumb-to-index tip distance at which the gripper counts as fully open (m).
    pub open_width_m: f64,
    /// Half-width of the gripper command's dead band, in closure units.
    pub hysteresis: f64,
    /// Shortest vector an axis is taken from (m); shorter ones fall back.
    pub min_axis_m: f64,
}

impl Default for VirtualGripperConfig {
    fn default() -> Self {
        Self {
            open_width_m: 0.10,
            hysteresis: 0.05,
            min_axis_m: 0.005,
        }
    }
}

/// Why a frame's hand gives no gripper.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("frame {frame}: {message}")]
pub struct HandFrameError {
    /// The frame.
    pub frame: usize,
    /// What is wrong.
    pub message: String,
}

/// The virtual gripper of a whole demonstration.
#[derive(Debug, Clone, PartialEq)]
pub struct VirtualGripper {
    /// `world_from_ee` per frame.
    pub world_from_ee: Vec<Matrix4<f64>>,
    /// Closure per frame before the dead band, 0 open … 1 closed.
    pub closure: Vec<f64>,
    /// The gripper command per frame.
    pub gripper: Vec<f64>,
}

fn point(frame: &HandFrame, i: usize) -> Vector3<f64> {
    Vector3::from(frame[i])
}

fn unit_if_long(v: Vector3<f64>, min_m: f64) -> Option<Vector3<f64>> {
    let norm = v.norm();
    (norm >= min_m).then(|| v / norm)
}

/// The gripper of every frame of `frames`, keypoints indexed by `joints`.
pub fn virtual_gripper(
    frames: &[HandFrame],
    joints: &HandJoints,
    config: &VirtualGripperConfig,
) -> Result<VirtualGripper, HandFrameError> {
    if !(config.open_width_m > 0.0 && config.open_width_m.is_finite()) {
        return Err(HandFrameError {
            frame: 0,
            message: format!(
                "the open width must be positive, not {} m",
                config.open_width_m
            ),
        });
    }
    let mut out = VirtualGripper {
        world_from_ee: Vec::with_capacity(frames.len()),
        closure: Vec::with_capacity(frames.len()),
        gripper: Vec::with_capacity(frames.len()),
    };
    let mut previous: Option<(Vector3<f64>, Vector3<f64>)> = None;
    for (t, frame) in frames.iter().enumerate() {
        let fail = |message: String| HandFrameError { frame: t, message };
        if let Some((joint, value)) = frame
            .iter()
            .enumerate()
            .find_map(|(j, p)| p.iter().find(|v| !v.is_finite()).map(|v| (j, *v)))
        {
            return Err(fail(format!(
                "keypoint {joint} has the non-finite value {value}"
            )));
        }
        let (thumb_tip, index_tip) = (
            point(frame, joints.thumb_tip()),
            point(frame, joints.index_tip()),
        );
        let tips = index_tip - thumb_tip;
        let y = unit_if_long(tips, config.min_axis_m)
            .or_else(|| {
                unit_if_long(
                    point(frame, joints.index[2]) - point(frame, joints.thumb[2]),
                    config.min_axis_m,
                )
            })
            .or(previous.map(|(y, _)| y))
            .ok_or_else(|| {
                fail(format!(
                    "the thumb and index finger coincide (tips {:.1} mm apart), so the \
                     gripper's closing axis is undefined",
                    tips.norm() * 1e3
                ))
            })?;
        let knuckles = joints
            .knuckles
            .iter()
            .map(|&i| point(frame, i))
            .sum::<Vector3<f64>>()
            / 4.0;
        let approach = knuckles - point(frame, joints.wrist);
        let z = unit_if_long(approach - approach.dot(&y) * y, config.min_axis_m)
            .or_else(|| previous.and_then(|(_, z)| unit_if_long(z - z.dot(&y) * y, 1e-6)))
            .ok_or_else(|| {
                fail(
                    "the knuckles lie on the closing axis through the wrist, so the \
                     gripper's approach is undefined"
                        .into(),
                )
            })?;
        let x = y.cross(&z);
        let rotation = Matrix3::from_columns(&[x, y, z]);
        let grip = (thumb_tip + index_tip) / 2.0;
        let mut pose = Matrix4::identity();
        pose.fixed_view_mut::<3, 3>(0, 0).copy_from(&rotation);
        pose.fixed_view_mut::<3, 1>(0, 3).copy_from(&grip);
        out.world_from_ee.push(pose);
        let closure = 1.0 - (tips.norm() / config.open_width_m).clamp(0.0, 1.0);
        out.closure.push(closure);
        previous = Some((y, z));
    }
    out.gripper = dead_band(&out.closure, config.hysteresis);
    Ok(out)
}

/// The command that follows `closure` only when it moves more than `half_width` away, or
/// reaches 0 or 1.
///
/// ```
/// use umr_core::episode::hand::virtual_gripper::dead_band;
/// let command = dead_band(&[0.0, 0.04, 0.48, 0.52, 0.47, 0.9, 0.88, 1.0], 0.05);
/// assert_eq!(command, vec![0.0, 0.0, 0.48, 0.48, 0.48, 0.9, 0.9, 1.0]);
/// ```
#[must_use]
pub fn dead_band(closure: &[f64], half_width: f64) -> Vec<f64> {
    let mut held: Option<f64> = None;
    closure
        .iter()
        .map(|&c| {
            let next = match held {
                Some(h) if (c - h).abs() <= half_width && c > 0.0 && c < 1.0 => h,
                _ => c,
            };
            held = Some(next);
            next
        })
        .collect()
}
