//! The one in-memory episode: per frame a point cloud (xyz `f32` in the world frame, optional
//! RGB `u8`, optional per-point or per-frame layers), `world_from_ee`, a gripper command in
//! [0, 1] and a timestamp; per episode an optional instruction and camera calibration.
//!
//! An [`Episode`] is always valid: it is built through [`Episode::new`], which checks every
//! invariant (same N in every frame, rigid poses, finite values, increasing timestamps,
//! gripper in range) and reports the first violation with its key and frame.

use nalgebra::{Isometry3, Matrix3, Matrix4, Rotation3, Translation3, UnitQuaternion, Vector3};

use super::npy::{ArrayData, NpyArray};
use crate::error::EpisodeErrorKind;
use crate::geometry::Pose;

/// Control rate assumed when a file has no `timestamps`.
pub const DEFAULT_RATE_HZ: f64 = 20.0;
/// Rotation drift `max |RᵀR − I|` above which a pose is an error.
pub const MAX_ROTATION_DRIFT: f64 = 1e-3;
/// Rotation drift above which a pose is re-orthonormalised (below it, kept bit for bit).
pub const REORTHONORMALIZE_DRIFT: f64 = 1e-9;

/// Precision a float series (the gripper) was stored with, kept so that it is written back alike.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum FloatPrecision {
    /// `float32`
    #[default]
    F32,
    /// `float64`
    F64,
}

/// What a layer is indexed by.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum LayerKind {
    /// Shape (T, N): one value per point.
    Point,
    /// Shape (T,): one value per frame.
    Frame,
}

/// A named numeric array of shape (T, N) or (T,), kept in its own dtype and written back as is.
#[derive(Debug, Clone, PartialEq)]
pub struct Layer {
    /// The NPZ key, e.g. `labels`, `foreground`, `cue_contact`.
    pub name: String,
    /// The values.
    pub array: NpyArray,
}

impl Layer {
    /// Whether the layer is per point or per frame.
    #[must_use]
    pub fn kind(&self) -> LayerKind {
        if self.array.shape.len() == 2 {
            LayerKind::Point
        } else {
            LayerKind::Frame
        }
    }
}

/// Everything an episode holds, unvalidated: build one and pass it to [`Episode::new`].
#[derive(Debug, Clone, PartialEq, Default)]
pub struct EpisodeParts {
    /// N, the number of points in every frame.
    pub points_per_frame: usize,
    /// T·N points in the world frame, frame-major.
    pub points: Vec<[f32; 3]>,
    /// Optional T·N colours.
    pub colors: Option<Vec<[u8; 3]>>,
    /// T homogeneous `world_from_ee` matrices.
    pub ee_pose: Vec<Matrix4<f64>>,
    /// T gripper commands, 0 open … 1 closed.
    pub gripper: Vec<f64>,
    /// Precision the gripper is written with.
    pub gripper_precision: FloatPrecision,
    /// T timestamps in seconds; `None` means [`DEFAULT_RATE_HZ`].
    pub timestamps_s: Option<Vec<f64>>,
    /// Language instruction.
    pub instruction: Option<String>,
    /// Pinhole intrinsics K.
    pub camera_intrinsics: Option<Matrix3<f64>>,
    /// `world_from_camera` (`OpenCV` axes).
    pub camera_extrinsics: Option<Matrix4<f64>>,
    /// Per-point and per-frame layers.
    pub layers: Vec<Layer>,
    /// Other NPZ entries, kept verbatim (`name.npy` → raw bytes) and written back.
    pub extras: Vec<(String, Vec<u8>)>,
}

/// A validated demonstration.
#[derive(Debug, Clone, PartialEq)]
pub struct Episode {
    parts: EpisodeParts,
    world_from_ee: Vec<Pose>,
    bounds: ([f32; 3], [f32; 3]),
}

/// Largest `|RᵀR − I|` entry of a 3×3 block.
fn rotation_drift(r: &Matrix3<f64>) -> f64 {
    (r.transpose() * r - Matrix3::identity()).abs().max()
}

/// The rotation nearest to `r` (polar decomposition by SVD).
fn nearest_rotation(r: &Matrix3<f64>) -> Matrix3<f64> {
    let svd = r.svd(true, true);
    match (svd.u, svd.v_t) {
        (Some(u), Some(v_t)) => {
            let mut u = u;
            if (u * v_t).determinant() < 0.0 {
                u.column_mut(2).neg_mut();
            }
            u * v_t
        }
        _ => *r,
    }
}

/// Check that a homogeneous matrix is a rigid transform; fix tiny drift in place.
fn check_pose(m: &mut Matrix4<f64>, frame: usize) -> Result<Pose, EpisodeErrorKind> {
    let bad = |message: String| EpisodeErrorKind::BadPose { frame, message };
    if let Some(v) = m.iter().find(|v| !v.is_finite()) {
        return Err(EpisodeErrorKind::NonFinite {
            key: "ee_pose".into(),
            frame,
            value: *v,
        });
    }
    let bottom = [m[(3, 0)], m[(3, 1)], m[(3, 2)], m[(3, 3)]];
    // The file format requires exactly [0, 0, 0, 1]; tolerance would hide a projective matrix.
    #[allow(clippy::float_cmp)]
    let exact_bottom = bottom == [0.0, 0.0, 0.0, 1.0];
    if !exact_bottom {
        return Err(bad(format!("bottom row is {bottom:?}, not [0, 0, 0, 1]")));
    }
    let r: Matrix3<f64> = m.fixed_view::<3, 3>(0, 0).into_owned();
    let det = r.determinant();
    if det < 0.0 {
        return Err(bad(format!(
            "rotation has determinant {det} < 0 (a reflection)"
        )));
    }
    let drift = rotation_drift(&r);
    if drift > MAX_ROTATION_DRIFT {
        return Err(bad(format!(
            "rotation is not orthonormal: max |R^T R - I| = {drift:e} > {MAX_ROTATION_DRIFT:e}"
        )));
    }
    let r = if drift > REORTHONORMALIZE_DRIFT {
        let fixed = nearest_rotation(&r);
        m.fixed_view_mut::<3, 3>(0, 0).copy_from(&fixed);
        fixed
    } else {
        r
    };
    let rotation = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r));
    let t = Vector3::new(m[(0, 3)], m[(1, 3)], m[(2, 3)]);
    Ok(Isometry3::from_parts(Translation3::from(t), rotation))
}

fn check_frames(key: &str, found: usize, expected: usize) -> Result<(), EpisodeErrorKind> {
    if found == expected {
        Ok(())
    } else {
        Err(EpisodeErrorKind::FrameCountMismatch {
            key: key.into(),
            found,
            expected,
        })
    }
}

fn check_finite_series(key: &str, values: &[f64]) -> Result<(), EpisodeErrorKind> {
    match values.iter().position(|v| !v.is_finite()) {
        Some(frame) => Err(EpisodeErrorKind::NonFinite {
            key: key.into(),
            frame,
            value: values[frame],
        }),
        None => Ok(()),
    }
}

impl Episode {
    /// Validate parts into an episode.
    ///
    /// ```
    /// use nalgebra::Matrix4;
    /// use umr_core::episode::{Episode, EpisodeParts};
    /// let parts = EpisodeParts {
    ///     points_per_frame: 1,
    ///     points: vec![[0.0, 0.0, 0.0], [0.0, 0.0, 0.1]],
    ///     ee_pose: vec![Matrix4::identity(); 2],
    ///     gripper: vec![0.0, 1.0],
    ///     ..EpisodeParts::default()
    /// };
    /// let episode = Episode::new(parts).unwrap();
    /// assert_eq!(episode.timestamps_s(), &[0.0, 0.05]);
    /// ```
    pub fn new(mut parts: EpisodeParts) -> Result<Self, EpisodeErrorKind> {
        let n = parts.points_per_frame;
        if n == 0 {
            return Err(EpisodeErrorKind::Empty(
                "point clouds are empty (0 points per frame)",
            ));
        }
        if parts.points.is_empty() {
            return Err(EpisodeErrorKind::Empty("the episode has no frames"));
        }
        if !parts.points.len().is_multiple_of(n) {
            return Err(EpisodeErrorKind::BadArray {
                key: "points".into(),
                message: format!(
                    "{} points do not split into frames of {n}",
                    parts.points.len()
                ),
            });
        }
        let t = parts.points.len() / n;
        if let Some(i) = parts
            .points
            .iter()
            .position(|p| p.iter().any(|v| !v.is_finite()))
        {
            let p = parts.points[i];
            let value = p
                .iter()
                .copied()
                .find(|v| !v.is_finite())
                .unwrap_or(f32::NAN);
            return Err(EpisodeErrorKind::NonFinite {
                key: "points".into(),
                frame: i / n,
                value: f64::from(value),
            });
        }
        if let Some(colors) = &parts.colors
            && colors.len() != parts.points.len()
        {
            return Err(EpisodeErrorKind::BadArray {
                key: "colors".into(),
                message: format!(
                    "{} colours for {} points (expected shape ({t}, {n}, 3))",
                    colors.len(),
                    parts.points.len()
                ),
            });
        }
        check_frames("ee_pose", parts.ee_pose.len(), t)?;
        let world_from_ee = parts
            .ee_pose
            .iter_mut()
            .enumerate()
            .map(|(frame, m)| check_pose(m, frame))
            .collect::<Result<Vec<_>, _>>()?;
        check_frames("gripper", parts.gripper.len(), t)?;
        check_finite_series("gripper", &parts.gripper)?;
        if let Some(frame) = parts.gripper.iter().position(|g| !(0.0..=1.0).contains(g)) {
            return Err(EpisodeErrorKind::GripperOutOfRange {
                frame,
                value: parts.gripper[frame],
            });
        }
        let timestamps_s = match &parts.timestamps_s {
            Some(ts) => {
                check_frames("timestamps", ts.len(), t)?;
                check_finite_series("timestamps", ts)?;
                if let Some(i) = ts.windows(2).position(|w| w[1] <= w[0]) {
                    return Err(EpisodeErrorKind::NonIncreasingTimestamps {
                        frame: i + 1,
                        value: ts[i + 1],
                        previous: ts[i],
                    });
                }
                ts.clone()
            }
            None => (0..t).map(|i| i as f64 / DEFAULT_RATE_HZ).collect(),
        };
        check_calibration(&parts)?;
        for layer in &parts.layers {
            check_layer(layer, t, n)?;
        }
        parts.timestamps_s = Some(timestamps_s);
        let bounds = parts.points.iter().fold(
            ([f32::INFINITY; 3], [f32::NEG_INFINITY; 3]),
            |(lo, hi), p| {
                (
                    [lo[0].min(p[0]), lo[1].min(p[1]), lo[2].min(p[2])],
                    [hi[0].max(p[0]), hi[1].max(p[1]), hi[2].max(p[2])],
                )
            },
        );
        Ok(Self {
            parts,
            world_from_ee,
            bounds,
        })
    }

    /// Number of frames T.
    #[must_use]
    pub fn frames(&self) -> usize {
        self.world_from_ee.len()
    }

    /// Number of points per frame N.
    #[must_use]
    pub fn points_per_frame(&self) -> usize {
        self.parts.points_per_frame
    }

    /// All T·N points, frame-major, world frame.
    #[must_use]
    pub fn points(&self) -> &[[f32; 3]] {
        &self.parts.points
    }

    /// The N points of frame `t` in the world frame (empty when out of range).
    #[must_use]
    pub fn frame_points(&self, t: usize) -> &[[f32; 3]] {
        let n = self.parts.points_per_frame;
        self.parts.points.get(t * n..(t + 1) * n).unwrap_or(&[])
    }

    /// Axis-aligned bounds `(min, max)` of all points of all frames (m), computed once.
    #[must_use]
    pub fn bounds(&self) -> ([f32; 3], [f32; 3]) {
        self.bounds
    }

    /// All colours, if the file had them.
    #[must_use]
    pub fn colors(&self) -> Option<&[[u8; 3]]> {
        self.parts.colors.as_deref()
    }

    /// The colours of frame `t`.
    #[must_use]
    pub fn frame_colors(&self, t: usize) -> Option<&[[u8; 3]]> {
        let n = self.parts.points_per_frame;
        self.parts
            .colors
            .as_ref()
            .and_then(|c| c.get(t * n..(t + 1) * n))
    }

    /// `world_from_ee` per frame.
    #[must_use]
    pub fn world_from_ee(&self) -> &[Pose] {
        &self.world_from_ee
    }

    /// `world_from_ee` per frame as stored (homogeneous matrices).
    #[must_use]
    pub fn ee_pose_matrices(&self) -> &[Matrix4<f64>] {
        &self.parts.ee_pose
    }

    /// Gripper command per frame, 0 open … 1 closed.
    #[must_use]
    pub fn gripper(&self) -> &[f64] {
        &self.parts.gripper
    }

    /// Timestamps in seconds (from the file, or 20 Hz when it had none).
    #[must_use]
    pub fn timestamps_s(&self) -> &[f64] {
        self.parts.timestamps_s.as_deref().unwrap_or_default()
    }

    /// The language instruction.
    #[must_use]
    pub fn instruction(&self) -> Option<&str> {
        self.parts.instruction.as_deref()
    }

    /// Pinhole intrinsics K.
    #[must_use]
    pub fn camera_intrinsics(&self) -> Option<&Matrix3<f64>> {
        self.parts.camera_intrinsics.as_ref()
    }

    /// `world_from_camera`.
    #[must_use]
    pub fn camera_extrinsics(&self) -> Option<&Matrix4<f64>> {
        self.parts.camera_extrinsics.as_ref()
    }

    /// Per-point and per-frame layers.
    #[must_use]
    pub fn layers(&self) -> &[Layer] {
        &self.parts.layers
    }

    /// The layer named `name`.
    #[must_use]
    pub fn layer(&self, name: &str) -> Option<&Layer> {
        self.parts.layers.iter().find(|l| l.name == name)
    }

    /// Other NPZ entries kept verbatim.
    #[must_use]
    pub fn extras(&self) -> &[(String, Vec<u8>)] {
        &self.parts.extras
    }

    /// All parts, e.g. to edit and re-validate.
    #[must_use]
    pub fn parts(&self) -> &EpisodeParts {
        &self.parts
    }

    /// Take the parts back (timestamps made explicit).
    #[must_use]
    pub fn into_parts(self) -> EpisodeParts {
        self.parts
    }

    /// A copy keeping only the points at `indices` (each `< N`) in every frame; colours and
    /// per-point layers are reduced alike.
    pub fn select_points(&self, indices: &[usize]) -> Result<Self, EpisodeErrorKind> {
        let n = self.parts.points_per_frame;
        if let Some(&bad) = indices.iter().find(|&&i| i >= n) {
            return Err(EpisodeErrorKind::BadArray {
                key: "points".into(),
                message: format!("point index {bad} is out of range (N = {n})"),
            });
        }
        let t = self.frames();
        let pick = |frame: usize, i: usize| frame * n + i;
        let mut parts = self.parts.clone();
        parts.points_per_frame = indices.len();
        parts.points = (0..t)
            .flat_map(|f| indices.iter().map(move |&i| self.parts.points[pick(f, i)]))
            .collect();
        parts.colors = self.parts.colors.as_ref().map(|c| {
            (0..t)
                .flat_map(|f| indices.iter().map(move |&i| c[pick(f, i)]))
                .collect()
        });
        for layer in &mut parts.layers {
            if layer.kind() == LayerKind::Point {
                let order: Vec<usize> = (0..t)
                    .flat_map(|f| indices.iter().map(move |&i| pick(f, i)))
                    .collect();
                layer.array = gather(&layer.array, &order, vec![t, indices.len()]);
            }
        }
        Self::new(parts)
    }

    /// Add or replace a layer, validating its shape.
    pub fn set_layer(&mut self, layer: Layer) -> Result<(), EpisodeErrorKind> {
        check_layer(&layer, self.frames(), self.points_per_frame())?;
        match self.parts.layers.iter_mut().find(|l| l.name == layer.name) {
            Some(existing) => *existing = layer,
            None => self.parts.layers.push(layer),
        }
        Ok(())
    }
}

/// Names that are episode fields and therefore cannot be layers.
pub const RESERVED_KEYS: [&str; 8] = [
    "points",
    "colors",
    "ee_pose",
    "gripper",
    "timestamps",
    "instruction",
    "camera_intrinsics",
    "camera_extrinsics",
];

fn check_calibration(parts: &EpisodeParts) -> Result<(), EpisodeErrorKind> {
    let calibration = [
        (
            "camera_intrinsics",
            parts
                .camera_intrinsics
                .as_ref()
                .map(nalgebra::Matrix::as_slice),
        ),
        (
            "camera_extrinsics",
            parts
                .camera_extrinsics
                .as_ref()
                .map(nalgebra::Matrix::as_slice),
        ),
    ];
    for (key, values) in calibration {
        if let Some(v) = values.and_then(|v| v.iter().find(|x| !x.is_finite())) {
            return Err(EpisodeErrorKind::BadArray {
                key: key.into(),
                message: format!("non-finite value {v}"),
            });
        }
    }
    Ok(())
}

fn check_layer(layer: &Layer, t: usize, n: usize) -> Result<(), EpisodeErrorKind> {
    let bad = |message: String| EpisodeErrorKind::BadArray {
        key: layer.name.clone(),
        message,
    };
    if RESERVED_KEYS.contains(&layer.name.as_str()) {
        return Err(bad("is an episode field, not a layer".into()));
    }
    if !layer.array.data.is_numeric() {
        return Err(bad(format!(
            "layers must be numeric, found dtype {}",
            layer.array.data.descr()
        )));
    }
    let shape = &layer.array.shape;
    if shape.as_slice() != [t, n] && shape.as_slice() != [t] {
        return Err(bad(format!(
            "layer shape {shape:?} is neither ({t}, {n}) nor ({t},)"
        )));
    }
    if layer.array.data.len() != layer.array.element_count() {
        return Err(bad("data length disagrees with the shape".into()));
    }
    if let Some((i, value)) = layer.array.data.first_non_finite() {
        return Err(EpisodeErrorKind::NonFinite {
            key: layer.name.clone(),
            frame: i / shape.get(1).copied().unwrap_or(1).max(1),
            value,
        });
    }
    if layer.name == "labels"
        && !matches!(
            layer.array.data,
            ArrayData::I32(_)
                | ArrayData::I64(_)
                | ArrayData::I16(_)
                | ArrayData::I8(_)
                | ArrayData::U8(_)
                | ArrayData::U16(_)
                | ArrayData::U32(_)
        )
    {
        return Err(bad(format!(
            "labels must be integers, found dtype {}",
            layer.array.data.descr()
        )));
    }
    if layer.name == "labels" && layer.kind() != LayerKind::Point {
        return Err(bad(format!("labels must have shape ({t}, {n})")));
    }
    Ok(())
}

/// Elements of `array` at `order`, reshaped to `shape`.
fn gather(array: &NpyArray, order: &[usize], shape: Vec<usize>) -> NpyArray {
    macro_rules! g {
        ($v:expr, $variant:ident) => {
            ArrayData::$variant(order.iter().map(|&i| $v[i]).collect())
        };
    }
    let data = match &array.data {
        ArrayData::Bool(v) => g!(v, Bool),
        ArrayData::I8(v) => g!(v, I8),
        ArrayData::I16(v) => g!(v, I16),
        ArrayData::I32(v) => g!(v, I32),
        ArrayData::I64(v) => g!(v, I64),
        ArrayData::U8(v) => g!(v, U8),
        ArrayData::U16(v) => g!(v, U16),
        ArrayData::U32(v) => g!(v, U32),
        ArrayData::U64(v) => g!(v, U64),
        ArrayData::F16(v) => g!(v, F16),
        ArrayData::F32(v) => g!(v, F32),
        ArrayData::F64(v) => g!(v, F64),
        other => other.clone(),
    };
    NpyArray { shape, data }
}
