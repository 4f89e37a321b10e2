//! What the 3D view draws for one frame, built on the CPU from an episode and its UMR chunk:
//! the ground grid, the Ego Trajectory (polyline and triads placed in the world by `C`), the
//! World Flow ghosts (end-effector triads `Δ^W T_k · C` and foreground points `Δ^W T_k · p`,
//! next to the recorded foreground of frame t+k), the recorded end-effector path and the
//! end-effector marker.

use bytemuck::{Pod, Zeroable};
use nalgebra::{Isometry3, Point3, Vector3};
use umr_core::episode::foreground::{FOREGROUND_MIN_Q, flow_points};
use umr_core::episode::layer_names::{FOREGROUND, LABELS};
use umr_core::episode::npy::ArrayData;
use umr_core::episode::{Episode, Layer, LayerKind};
use umr_core::geometry::UmrChunk;
use umr_core::geometry::point_frames::transform_point;

/// One splat: world position and RGBA colour (16 bytes, a vertex-buffer instance).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct PointInstance {
    /// World position (m).
    pub position: [f32; 3],
    /// RGBA.
    pub color: [u8; 4],
}

/// One end of a line segment.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct LineVertex {
    /// World position (m).
    pub position: [f32; 3],
    /// RGBA.
    pub color: [u8; 4],
}

/// Colour of the end-effector marker, drawn on top of everything.
pub const EE_MARKER_COLOR: [u8; 4] = [255, 0, 255, 255];
/// Colour of the Ego Trajectory polyline.
pub const EGO_COLOR: [u8; 4] = [40, 220, 255, 255];
/// Colour of World Flow ghosts.
pub const FLOW_COLOR: [u8; 4] = [255, 150, 30, 255];
/// Colour of the true future foreground at t+k, drawn next to the World Flow ghosts.
pub const FUTURE_COLOR: [u8; 4] = [90, 230, 120, 255];
/// Colour of the recorded end-effector path.
pub const PATH_COLOR: [u8; 4] = [120, 120, 200, 255];
/// Colour of the ground grid.
pub const GRID_COLOR: [u8; 4] = [90, 90, 90, 255];

/// How points are coloured.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ColorMode {
    /// The recorded RGB (height when there is none).
    #[default]
    Rgb,
    /// A colour map of the height z.
    Height,
    /// The `labels` layer (or `foreground` scores), one colour per id.
    Layer,
}

// The values are clamped to [0, 255] before the casts.
#[allow(clippy::cast_sign_loss)]
fn height_color(z: f32, lo: f32, hi: f32) -> [u8; 4] {
    let s = ((z - lo) / (hi - lo).max(1e-6)).clamp(0.0, 1.0);
    // Blue → green → yellow.
    let r = (255.0 * (2.0 * s - 1.0).clamp(0.0, 1.0)) as u8;
    let g = (255.0 * (2.0 * s).clamp(0.0, 1.0)) as u8;
    let b = (255.0 * (1.0 - 2.0 * s).clamp(0.0, 1.0)) as u8;
    [r, g, b, 255]
}

/// A fixed, distinct colour per label id.
#[must_use]
// `abs()` first, so the cast cannot lose a sign.
#[allow(clippy::cast_sign_loss)]
pub fn label_color(id: f64) -> [u8; 4] {
    const PALETTE: [[u8; 4]; 8] = [
        [110, 110, 110, 255],
        [230, 60, 60, 255],
        [60, 180, 75, 255],
        [70, 110, 240, 255],
        [245, 200, 40, 255],
        [145, 30, 180, 255],
        [70, 240, 240, 255],
        [240, 50, 230, 255],
    ];
    let index = if id.is_finite() {
        (id.abs() as usize) % PALETTE.len()
    } else {
        0
    };
    PALETTE[index]
}

/// Which per-point layer colours the cloud in [`ColorMode::Layer`], and the threshold for float
/// layers (scores at or above it are highlighted).
#[derive(Debug, Clone, PartialEq)]
pub struct LayerColoring {
    /// Layer name; `None` picks `labels`, then `foreground`, then the first per-point layer.
    pub name: Option<String>,
    /// Threshold for float layers.
    pub threshold: f64,
    /// Show only the foreground: points whose `foreground` layer is below `threshold` are not
    /// drawn (every point is drawn when the episode has no such layer).
    pub foreground_only: bool,
}

impl Default for LayerColoring {
    fn default() -> Self {
        Self {
            name: None,
            threshold: FOREGROUND_MIN_Q,
            foreground_only: false,
        }
    }
}

/// The per-point layer [`ColorMode::Layer`] uses.
#[must_use]
pub fn coloring_layer<'a>(episode: &'a Episode, coloring: &LayerColoring) -> Option<&'a Layer> {
    let per_point = |l: &&Layer| l.kind() == LayerKind::Point;
    coloring
        .name
        .as_deref()
        .and_then(|n| episode.layer(n))
        .filter(per_point)
        .or_else(|| episode.layer(LABELS).filter(per_point))
        .or_else(|| episode.layer(FOREGROUND).filter(per_point))
        .or_else(|| episode.layers().iter().find(per_point))
}

/// The points of `frames` as splat instances, frame-major (the viewer uploads all frames once).
#[must_use]
pub fn cloud_instances(
    episode: &Episode,
    mode: ColorMode,
    coloring: &LayerColoring,
    frames: std::ops::Range<usize>,
) -> Vec<PointInstance> {
    let (lo, hi) = (episode.bounds().0[2], episode.bounds().1[2]);
    let layer = coloring_layer(episode, coloring);
    let float_layer = layer.is_some_and(|l| {
        matches!(
            l.array.data,
            ArrayData::F16(_) | ArrayData::F32(_) | ArrayData::F64(_)
        )
    });
    let n = episode.points_per_frame();
    let range = frames.start.min(episode.frames()) * n..frames.end.min(episode.frames()) * n;
    let hide_below = coloring
        .foreground_only
        .then(|| {
            episode
                .layer(FOREGROUND)
                .filter(|l| l.kind() == LayerKind::Point)
        })
        .flatten();
    let points = &episode.points()[range.clone()];
    points
        .iter()
        .zip(range)
        .map(|(p, i)| {
            let color = match (mode, episode.colors(), layer) {
                (ColorMode::Rgb, Some(c), _) => [c[i][0], c[i][1], c[i][2], 255],
                (ColorMode::Layer, _, Some(l)) => {
                    let v = l.array.data.get_f64(i).unwrap_or(0.0);
                    match (float_layer, v >= coloring.threshold) {
                        (false, _) => label_color(v),
                        (true, true) => FLOW_COLOR,
                        (true, false) => [90, 90, 90, 255],
                    }
                }
                _ => height_color(p[2], lo, hi),
            };
            // Alpha 0: the splat shader discards the point.
            let hidden = hide_below
                .is_some_and(|l| l.array.data.get_f64(i).unwrap_or(0.0) < coloring.threshold);
            PointInstance {
                position: *p,
                color: if hidden { [0, 0, 0, 0] } else { color },
            }
        })
        .collect()
}

/// The overlay geometry of one frame.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Overlay {
    /// Depth-tested line segments (pairs of vertices).
    pub lines: Vec<LineVertex>,
    /// Depth-tested splats (World Flow ghosts of the foreground).
    pub ghosts: Vec<PointInstance>,
    /// Splats drawn on top of everything (the end-effector marker).
    pub markers: Vec<PointInstance>,
}

impl Overlay {
    fn segment(&mut self, a: Point3<f64>, b: Point3<f64>, color: [u8; 4]) {
        let v = |p: Point3<f64>| LineVertex {
            position: [p.x as f32, p.y as f32, p.z as f32],
            color,
        };
        self.lines.push(v(a));
        self.lines.push(v(b));
    }

    fn triad(&mut self, pose: &Isometry3<f64>, length_m: f64, tint: Option<[u8; 4]>) {
        let o = pose * Point3::origin();
        let axes = [
            (Vector3::x(), [230, 40, 40, 255]),
            (Vector3::y(), [40, 200, 40, 255]),
            (Vector3::z(), [50, 90, 240, 255]),
        ];
        for (axis, color) in axes {
            self.segment(
                o,
                pose * Point3::from(axis * length_m),
                tint.unwrap_or(color),
            );
        }
    }
}

/// Offsets k of the World Flow ghosts drawn by default.
pub const DEFAULT_GHOST_KS: [usize; 2] = [16, 32];
/// Radius (m) around the end-effector of the foreground World Flow carries without a layer.
pub const DEFAULT_FOREGROUND_RADIUS_M: f64 = 0.1;

/// What to put in the overlay.
#[derive(Debug, Clone, PartialEq)]
pub struct OverlayOptions {
    /// Offsets k (1..=H) at which World Flow ghosts are drawn.
    pub ghost_ks: Vec<usize>,
    /// Radius (m) of the foreground around the end-effector when no layer says otherwise.
    pub foreground_radius_m: f64,
    /// Draw the ground grid.
    pub grid: bool,
}

impl Default for OverlayOptions {
    fn default() -> Self {
        Self {
            ghost_ks: DEFAULT_GHOST_KS.to_vec(),
            foreground_radius_m: DEFAULT_FOREGROUND_RADIUS_M,
            grid: true,
        }
    }
}

/// Build the overlay of `chunk` (its frame and horizon) for `episode`.
#[must_use]
pub fn overlay(episode: &Episode, chunk: &UmrChunk, options: &OverlayOptions) -> Overlay {
    let mut out = Overlay::default();
    let c = chunk.world_from_ee;
    if options.grid {
        let (lo, hi) = episode.bounds();
        let step = 0.1;
        let z = f64::from(lo[2]);
        let (x0, x1) = (
            (f64::from(lo[0]) / step).floor() * step,
            (f64::from(hi[0]) / step).ceil() * step,
        );
        let (y0, y1) = (
            (f64::from(lo[1]) / step).floor() * step,
            (f64::from(hi[1]) / step).ceil() * step,
        );
        let mut x = x0;
        while x <= x1 + 1e-9 {
            out.segment(Point3::new(x, y0, z), Point3::new(x, y1, z), GRID_COLOR);
            x += step;
        }
        let mut y = y0;
        while y <= y1 + 1e-9 {
            out.segment(Point3::new(x0, y, z), Point3::new(x1, y, z), GRID_COLOR);
            y += step;
        }
        out.triad(&Isometry3::identity(), 0.1, None);
    }
    // The recorded end-effector path.
    for w in episode.world_from_ee().windows(2) {
        out.segment(w[0] * Point3::origin(), w[1] * Point3::origin(), PATH_COLOR);
    }
    // Ego Trajectory placed in the world: C · E_t T_{E,t+k}.
    let mut previous = c * Point3::origin();
    for (k, ego) in chunk.ego_trajectory.iter().enumerate() {
        let world_pose = c * ego;
        let here = world_pose * Point3::origin();
        out.segment(previous, here, EGO_COLOR);
        previous = here;
        if (k + 1) % 8 == 0 || k + 1 == chunk.horizon {
            out.triad(&world_pose, 0.03, None);
        }
    }
    out.triad(&c, 0.05, None);
    // World Flow ghosts: Δ^W T_k carries the end-effector and the foreground.
    let foreground = flow_points(episode, chunk.frame, options.foreground_radius_m);
    let points = episode.frame_points(chunk.frame);
    for &k in &options.ghost_ks {
        let Some(flow) = chunk.world_flow.get(k.saturating_sub(1)) else {
            continue;
        };
        out.triad(&(flow * c), 0.04, Some(FLOW_COLOR));
        for &i in &foreground {
            out.ghosts.push(PointInstance {
                position: transform_point(flow, points[i]),
                color: FLOW_COLOR,
            });
        }
        // The recorded future: the foreground of frame t+k where it really is.
        let future = (chunk.frame + k).min(episode.frames().saturating_sub(1));
        let future_points = episode.frame_points(future);
        for i in flow_points(episode, future, options.foreground_radius_m) {
            out.ghosts.push(PointInstance {
                position: future_points[i],
                color: FUTURE_COLOR,
            });
        }
    }
    let t = c.translation.vector;
    out.markers.push(PointInstance {
        position: [t.x as f32, t.y as f32, t.z as f32],
        color: EE_MARKER_COLOR,
    });
    out
}

/// Grey of the ghosted original under an edited episode.
pub const REFERENCE_COLOR: [u8; 4] = [150, 150, 150, 255];

/// Yellow of the object gizmo's ring.
pub const GIZMO_COLOR: [u8; 4] = [250, 210, 40, 255];

/// The handle of the object being edited: a ring about the table normal and the two in-plane
/// axes of its translation, at its edited centroid.
#[derive(Debug, Clone, PartialEq)]
pub struct Gizmo {
    /// Centre (world, m).
    pub centre: Vector3<f64>,
    /// The table normal (the yaw axis).
    pub normal: Vector3<f64>,
    /// The in-plane axes u and v of the translation.
    pub axes: [Vector3<f64>; 2],
    /// Ring radius (m).
    pub radius_m: f64,
}

/// Red of the policy's World chunk.
pub const POLICY_WORLD_COLOR: [u8; 4] = [240, 60, 60, 255];
/// Magenta of the policy's Ego chunk mapped into W by `C_t`.
pub const POLICY_EGO_COLOR: [u8; 4] = [220, 70, 230, 255];
/// Pink of the points `PriorSeg` calls foreground.
pub const PRIOR_SEG_COLOR: [u8; 4] = [255, 140, 200, 255];

/// A policy prediction to draw: both streams' chunks as end-effector poses in W, and the points
/// `PriorSeg` marked foreground.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PolicyOverlay {
    /// `C_t`, where both chunks start.
    pub world_from_ee: Isometry3<f64>,
    /// The World stream's poses `W_k` (already in W).
    pub world: Vec<Isometry3<f64>>,
    /// The Ego stream's poses mapped into W: `C_t B_k`.
    pub ego_in_world: Vec<Isometry3<f64>>,
    /// Points of the frame `PriorSeg` marked foreground (empty: not shown).
    pub foreground: Vec<[f32; 3]>,
}

/// The robot link's preview and the robot, drawn in W through `world_from_base` (the anchor
/// that puts the robot's hand on the demonstration's `C_t` when the preview was made).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RobotOverlay {
    /// The path that would be sent (or is being executed), in W.
    pub path: Vec<Isometry3<f64>>,
    /// Whether the local safety check passed (green path) or refused it (red).
    pub accepted: bool,
    /// The robot's live end-effector pose in W.
    pub live: Option<Isometry3<f64>>,
    /// The robot's live view (`/umr/points`) in W, in its colours (empty: not shown).
    pub view: Vec<PointInstance>,
}

/// The colour of an accepted preview path.
pub const ROBOT_PATH_OK_COLOR: [u8; 4] = [70, 220, 120, 255];
/// The colour of a refused preview path.
pub const ROBOT_PATH_REFUSED_COLOR: [u8; 4] = [240, 70, 40, 255];
/// The tint of the robot's live end-effector.
pub const ROBOT_LIVE_COLOR: [u8; 4] = [250, 220, 60, 255];

/// What the viewer adds to the overlay beyond the chunk.
#[derive(Debug, Clone, Copy, Default)]
pub struct OverlayExtras<'a> {
    /// The original an edited episode was made from.
    pub reference: Option<&'a Episode>,
    /// The gizmo of the object being edited.
    pub gizmo: Option<&'a Gizmo>,
    /// A policy prediction.
    pub policy: Option<&'a PolicyOverlay>,
    /// The robot link's preview and live pose.
    pub robot: Option<&'a RobotOverlay>,
}

/// [`overlay`], plus the gizmo, and the ghosted original when `episode` is an edit of the
/// reference (same frames and points): the reference's end-effector path, its pose at the
/// chunk's frame, and its points of that frame that the edit moved.
#[must_use]
pub fn overlay_with_extras(
    episode: &Episode,
    chunk: &UmrChunk,
    options: &OverlayOptions,
    extras: &OverlayExtras,
) -> Overlay {
    let mut out = overlay(episode, chunk, options);
    if let Some(policy) = extras.policy {
        for (poses, color) in [
            (&policy.world, POLICY_WORLD_COLOR),
            (&policy.ego_in_world, POLICY_EGO_COLOR),
        ] {
            let mut previous = policy.world_from_ee * Point3::origin();
            for (k, pose) in poses.iter().enumerate() {
                let here = pose * Point3::origin();
                out.segment(previous, here, color);
                previous = here;
                if k + 1 == poses.len() {
                    out.triad(pose, 0.03, Some(color));
                }
            }
        }
        out.ghosts
            .extend(policy.foreground.iter().map(|&position| PointInstance {
                position,
                color: PRIOR_SEG_COLOR,
            }));
    }
    if let Some(robot) = extras.robot {
        let color = if robot.accepted {
            ROBOT_PATH_OK_COLOR
        } else {
            ROBOT_PATH_REFUSED_COLOR
        };
        for pair in robot.path.windows(2) {
            out.segment(
                pair[0] * Point3::origin(),
                pair[1] * Point3::origin(),
                color,
            );
        }
        if let Some(last) = robot.path.last() {
            out.triad(last, 0.03, Some(color));
        }
        if let Some(live) = &robot.live {
            out.triad(live, 0.05, Some(ROBOT_LIVE_COLOR));
        }
        out.ghosts.extend_from_slice(&robot.view);
    }
    if let Some(gizmo) = extras.gizmo {
        let c = Point3::from(gizmo.centre);
        let [u, v] = gizmo.axes;
        out.segment(c, c + u * gizmo.radius_m, [230, 60, 60, 255]);
        out.segment(c, c + v * gizmo.radius_m, [60, 200, 60, 255]);
        let at = |k: usize| {
            let a = std::f64::consts::TAU * k as f64 / 48.0;
            c + (u * a.cos() + v * a.sin()) * gizmo.radius_m
        };
        for k in 0..48 {
            out.segment(at(k), at(k + 1), GIZMO_COLOR);
        }
    }
    let Some(reference) = extras.reference.filter(|r| {
        r.frames() == episode.frames() && r.points_per_frame() == episode.points_per_frame()
    }) else {
        return out;
    };
    let path = reference.world_from_ee();
    for w in path.windows(2) {
        out.segment(
            w[0] * Point3::origin(),
            w[1] * Point3::origin(),
            REFERENCE_COLOR,
        );
    }
    if let Some(pose) = path.get(chunk.frame) {
        out.triad(pose, 0.05, Some(REFERENCE_COLOR));
    }
    let t = chunk.frame.min(episode.frames().saturating_sub(1));
    for (original, edited) in reference
        .frame_points(t)
        .iter()
        .zip(episode.frame_points(t))
    {
        // Bit-exact: the edit copies the points it does not move.
        #[allow(clippy::float_cmp)]
        let moved = original != edited;
        if moved {
            out.ghosts.push(PointInstance {
                position: *original,
                color: REFERENCE_COLOR,
            });
        }
    }
    out
}
