//! Logging a demonstration to Rerun: what the viewer draws, as Rerun entities on the timelines
//! `frame` (the frame index) and `time` (the recording's seconds). `umr export-rrd` writes it
//! to an `.rrd` file, `umr view --rerun` streams it to a Rerun viewer.
//!
//! Per frame t, under `world/`:
//! * `cloud`: the points with their colours; `foreground`: the points World Flow carries
//!   ([`flow_points`]: the `foreground` layer, else labels or the gripper's neighbourhood);
//! * `ee`: `C_t = W T_{E,t}` as a transform with its axes;
//! * `chunk/ego_trajectory`: the Ego Trajectory `E_t T_{E,t+k}`, k = 0..H (eq. 1), placed in the
//!   world by `C_t` as a line strip, and `chunk/ego_axes` the approach (z) axis of every pose;
//! * `chunk/world_flow`: World Flow `Δ^W T_k` (eqs. 2–3) carrying the foreground's centroid as a
//!   line strip, and `chunk/world_flow_ghosts` the foreground carried to `t + H`;
//!
//! and the scalars `scalars/gripper`, `scalars/conjugation_residual_mm` and `_deg` (eq. 4, the
//! identity's numerical residual), `scalars/attachment_residual_mm` (how far World Flow's rigid
//! carry to `t + H` lands from the recorded foreground). The recorded end-effector path is
//! `world/ee_path`, static. DES variants go under `variants/<name>/` and policy predictions
//! under `policy/`.

use std::path::Path;

use nalgebra::{Isometry3, Point3, Vector3};
use rerun::{
    Arrows3D, Color, LineStrips3D, Points3D, Quaternion, RecordingStream, RecordingStreamError,
    Scalars, Transform3D, TransformAxes3D,
};
use umr_core::episode::Episode;
use umr_core::episode::foreground::flow_points;
use umr_core::geometry::UmrChunk;
use umr_core::geometry::attachment_residual::attachment_residuals;
use umr_core::geometry::point_frames::transform_point;

/// Orange of the Ego Trajectory (the viewer's).
const EGO_COLOR: [u8; 3] = [255, 140, 0];
/// Cyan of World Flow.
const FLOW_COLOR: [u8; 3] = [0, 200, 255];
/// Magenta of the foreground.
const FOREGROUND_COLOR: [u8; 3] = [230, 60, 200];
/// Grey of points without colours.
const POINT_COLOR: [u8; 3] = [170, 170, 170];
/// Green of a policy's Ego prediction; its World prediction is blue.
const POLICY_EGO_COLOR: [u8; 3] = [60, 220, 90];
const POLICY_WORLD_COLOR: [u8; 3] = [80, 110, 255];

/// What is logged of an episode.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LogOptions {
    /// Chunk horizon H.
    pub horizon: usize,
    /// Radius around the end-effector for the foreground without a `foreground` layer (m).
    pub foreground_radius_m: f64,
    /// Log the chunk overlays and scalars (off for DES variants: their cloud and pose only).
    pub overlays: bool,
}

/// How much was logged, per entity kind.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Logged {
    /// Frames logged.
    pub frames: usize,
    /// Points logged over all frames.
    pub points: usize,
}

fn color(rgb: [u8; 3]) -> Color {
    Color::from_rgb(rgb[0], rgb[1], rgb[2])
}

fn position(p: Point3<f64>) -> [f32; 3] {
    #[allow(clippy::cast_possible_truncation)]
    [p.x as f32, p.y as f32, p.z as f32]
}

fn transform(pose: &Isometry3<f64>) -> Transform3D {
    let t = pose.translation.vector;
    let q = pose.rotation.coords;
    #[allow(clippy::cast_possible_truncation)]
    Transform3D::from_translation_rotation(
        [t.x as f32, t.y as f32, t.z as f32],
        Quaternion::from_xyzw([q.x as f32, q.y as f32, q.z as f32, q.w as f32]),
    )
}

/// Set both timelines to frame `t` of `episode`.
pub fn set_frame(rec: &RecordingStream, episode: &Episode, t: usize) {
    #[allow(clippy::cast_possible_wrap)]
    rec.set_time_sequence("frame", t as i64);
    rec.set_duration_secs(
        "time",
        episode.timestamps_s()[t] - episode.timestamps_s()[0],
    );
}

/// Log `episode` under the entity path `prefix` (`""` for the demonstration itself).
///
/// # Errors
/// The recording stream's, e.g. a sink that cannot be written.
pub fn log_episode(
    rec: &RecordingStream,
    prefix: &str,
    episode: &Episode,
    options: &LogOptions,
) -> Result<Logged, RecordingStreamError> {
    let path = |name: &str| format!("{prefix}{name}");
    let path_points: Vec<[f32; 3]> = episode
        .world_from_ee()
        .iter()
        .map(|pose| position(pose * Point3::origin()))
        .collect();
    rec.log_static(
        path("world/ee_path"),
        &LineStrips3D::new([path_points]).with_colors([color(POINT_COLOR)]),
    )?;
    rec.log_static(path("world/ee"), &TransformAxes3D::new(0.05))?;
    let attachment = if options.overlays {
        attachment_residuals(episode, options.horizon, &|t| {
            flow_points(episode, t, options.foreground_radius_m)
        })
    } else {
        Vec::new()
    };
    let mut logged = Logged::default();
    for t in 0..episode.frames() {
        set_frame(rec, episode, t);
        let points = episode.frame_points(t);
        let colors: Vec<Color> = match episode.frame_colors(t) {
            Some(c) => c.iter().map(|&rgb| color(rgb)).collect(),
            None => vec![color(POINT_COLOR)],
        };
        rec.log(
            path("world/cloud"),
            &Points3D::new(points.iter().copied())
                .with_colors(colors)
                .with_radii([0.002]),
        )?;
        let pose = episode.world_from_ee()[t];
        rec.log(path("world/ee"), &transform(&pose))?;
        logged.frames += 1;
        logged.points += points.len();
        if !options.overlays {
            continue;
        }
        let foreground: Vec<[f32; 3]> = flow_points(episode, t, options.foreground_radius_m)
            .into_iter()
            .map(|i| points[i])
            .collect();
        rec.log(
            path("world/foreground"),
            &Points3D::new(foreground.iter().copied())
                .with_colors([color(FOREGROUND_COLOR)])
                .with_radii([0.003]),
        )?;
        rec.log(
            path("scalars/gripper"),
            &Scalars::single(episode.gripper()[t]),
        )?;
        if let Some(Some(residual_m)) = attachment.get(t) {
            rec.log(
                path("scalars/attachment_residual_mm"),
                &Scalars::single(residual_m * 1e3),
            )?;
        }
        let Ok(chunk) = UmrChunk::new(
            episode.world_from_ee(),
            episode.gripper(),
            t,
            options.horizon,
        ) else {
            continue;
        };
        log_chunk(rec, prefix, &chunk, &foreground)?;
    }
    Ok(logged)
}

fn log_chunk(
    rec: &RecordingStream,
    prefix: &str,
    chunk: &UmrChunk,
    foreground: &[[f32; 3]],
) -> Result<(), RecordingStreamError> {
    let path = |name: &str| format!("{prefix}{name}");
    let c = chunk.world_from_ee;
    let ego_in_world: Vec<Isometry3<f64>> = std::iter::once(c)
        .chain(chunk.ego_trajectory.iter().map(|ego| c * ego))
        .collect();
    rec.log(
        path("world/chunk/ego_trajectory"),
        &LineStrips3D::new([ego_in_world
            .iter()
            .map(|pose| position(pose * Point3::origin()))
            .collect::<Vec<_>>()])
        .with_colors([color(EGO_COLOR)]),
    )?;
    rec.log(
        path("world/chunk/ego_axes"),
        &Arrows3D::from_vectors(
            ego_in_world
                .iter()
                .map(|pose| position(Point3::from(pose * Vector3::z() * 0.02))),
        )
        .with_origins(
            ego_in_world
                .iter()
                .map(|pose| position(pose * Point3::origin())),
        )
        .with_colors([color(EGO_COLOR)]),
    )?;
    if !foreground.is_empty() {
        #[allow(clippy::cast_precision_loss)]
        let centroid = foreground.iter().fold(Vector3::zeros(), |sum, p| {
            sum + Vector3::new(f64::from(p[0]), f64::from(p[1]), f64::from(p[2]))
        }) / foreground.len() as f64;
        let carried: Vec<[f32; 3]> = std::iter::once(Isometry3::identity())
            .chain(chunk.world_flow.iter().copied())
            .map(|flow| position(flow * Point3::from(centroid)))
            .collect();
        rec.log(
            path("world/chunk/world_flow"),
            &LineStrips3D::new([carried]).with_colors([color(FLOW_COLOR)]),
        )?;
        if let Some(last) = chunk.world_flow.last() {
            rec.log(
                path("world/chunk/world_flow_ghosts"),
                &Points3D::new(foreground.iter().map(|&p| transform_point(last, p)))
                    .with_colors([color(FLOW_COLOR)])
                    .with_radii([0.002]),
            )?;
        }
    }
    let residual = chunk.conjugation_residual;
    rec.log(
        path("scalars/conjugation_residual_mm"),
        &Scalars::single(residual.translation_m * 1e3),
    )?;
    rec.log(
        path("scalars/conjugation_residual_deg"),
        &Scalars::single(residual.rotation_rad.to_degrees()),
    )?;
    Ok(())
}

/// Log one policy prediction at frame `t`: the Ego chunk placed in the world by `C_t` and the
/// World chunk, as line strips from the end-effector, and their World–Ego consistency.
///
/// # Errors
/// The recording stream's.
pub fn log_prediction(
    rec: &RecordingStream,
    world_from_ee: &Isometry3<f64>,
    ego: &[[f32; 10]],
    world: &[[f32; 10]],
    consistency_m: f64,
) -> Result<(), RecordingStreamError> {
    let start = position(world_from_ee * Point3::origin());
    let strip = |actions: &[[f32; 10]], place: &dyn Fn(Point3<f64>) -> Point3<f64>| {
        std::iter::once(start)
            .chain(actions.iter().map(|a| {
                position(place(Point3::new(
                    f64::from(a[0]),
                    f64::from(a[1]),
                    f64::from(a[2]),
                )))
            }))
            .collect::<Vec<_>>()
    };
    rec.log(
        "policy/ego_prediction",
        &LineStrips3D::new([strip(ego, &|p| world_from_ee * p)])
            .with_colors([color(POLICY_EGO_COLOR)]),
    )?;
    rec.log(
        "policy/world_prediction",
        &LineStrips3D::new([strip(world, &|p| p)]).with_colors([color(POLICY_WORLD_COLOR)]),
    )?;
    rec.log(
        "scalars/policy_consistency_mm",
        &Scalars::single(consistency_m * 1e3),
    )?;
    Ok(())
}

/// The entity prefix of a DES variant read from `path`: `variants/<file stem>/`, with
/// characters Rerun's paths reserve replaced.
#[must_use]
pub fn variant_prefix(path: &Path) -> String {
    let stem = path.file_stem().map_or_else(
        || "variant".to_owned(),
        |s| s.to_string_lossy().into_owned(),
    );
    let clean: String = stem
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '_' || c == '-' {
                c
            } else {
                '_'
            }
        })
        .collect();
    format!("variants/{clean}/")
}
