//! The one in-memory episode: per frame a point cloud (xyz `f32` in the world frame, optional
//! RGB `u8`, optional per-point or per-frame layers), `world_from_ee`, a gripper command in
//! [0, 1] and a timestamp; per episode an optional instruction and camera calibration.
//!
//! An [`Episode`] is always valid: it is built through [`Episode::new`], which checks every
//! invariant ([`super::validation`]: same N in every frame, rigid poses, finite values,
//! increasing timestamps, gripper in range, well-shaped [`super::layer`]s) and reports the
//! first violation with its key and frame.

use nalgebra::{Matrix3, Matrix4};

pub use super::layer::{Layer, LayerKind, RESERVED_KEYS};
pub use super::validation::{DEFAULT_RATE_HZ, MAX_ROTATION_DRIFT, REORTHONORMALIZE_DRIFT};

use super::layer_names::LABELS;
use super::npy::NpyArray;
use super::validation::{Validated, validate};
use crate::cloud::bounding_box;
use crate::error::EpisodeErrorKind;
use crate::geometry::Pose;

/// Precision a float series (the gripper) was stored with, kept so that it is written back alike.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum FloatPrecision {
    /// `float32`
    #[default]
    F32,
    /// `float64`
    F64,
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
        let Validated {
            world_from_ee,
            timestamps_s,
        } = validate(&mut parts)?;
        parts.timestamps_s = Some(timestamps_s);
        let bounds = if parts.points.is_empty() {
            // A trajectory-only episode: the end-effector path frames it.
            #[allow(clippy::cast_possible_truncation)]
            let path: Vec<[f32; 3]> = world_from_ee
                .iter()
                .map(|p| p.translation.vector.map(|v| v as f32).into())
                .collect();
            bounding_box(&path)
        } else {
            bounding_box(&parts.points)
        };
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

    /// Number of points per frame N; 0 for a trajectory-only episode (a dataset without
    /// clouds: its frames are its poses).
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

    /// Axis-aligned bounds `(min, max)` of all points of all frames (m), computed once; of the
    /// end-effector path for a trajectory-only episode (no points).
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
        self.gather_points(indices.len(), |_| indices)
    }

    /// A copy keeping, in frame `f`, the points `per_frame[f]` (one list per frame, all of one
    /// length, each index `< N`); colours and per-point layers are reduced alike.
    pub fn select_points_per_frame(
        &self,
        per_frame: &[Vec<usize>],
    ) -> Result<Self, EpisodeErrorKind> {
        let len = per_frame.first().map_or(0, Vec::len);
        if per_frame.len() != self.frames() || per_frame.iter().any(|k| k.len() != len) {
            return Err(EpisodeErrorKind::BadArray {
                key: "points".into(),
                message: format!(
                    "a point selection needs one list per frame ({}), all of one length",
                    self.frames()
                ),
            });
        }
        self.gather_points(len, |f| &per_frame[f])
    }

    fn gather_points<'a>(
        &self,
        len: usize,
        indices_of: impl Fn(usize) -> &'a [usize],
    ) -> Result<Self, EpisodeErrorKind> {
        let n = self.parts.points_per_frame;
        let t = self.frames();
        if let Some(&bad) = (0..t).flat_map(&indices_of).find(|&&i| i >= n) {
            return Err(EpisodeErrorKind::BadArray {
                key: "points".into(),
                message: format!("point index {bad} is out of range (N = {n})"),
            });
        }
        let pick = |frame: usize, i: usize| frame * n + i;
        let mut parts = self.parts.clone();
        parts.points_per_frame = len;
        parts.points = (0..t)
            .flat_map(|f| {
                indices_of(f)
                    .iter()
                    .map(move |&i| self.parts.points[pick(f, i)])
            })
            .collect();
        parts.colors = self.parts.colors.as_ref().map(|c| {
            (0..t)
                .flat_map(|f| indices_of(f).iter().map(move |&i| c[pick(f, i)]))
                .collect()
        });
        for layer in &mut parts.layers {
            if layer.kind() == LayerKind::Point
                && let Some(selected) = layer.array.select_points_by(len, &indices_of)
            {
                layer.array = selected;
            }
        }
        Self::new(parts)
    }

    /// Import every array of `arrays` that [`Layer::admits`] as a layer (added or replacing
    /// one of the same name); the names imported, in order.
    pub fn import_layers(
        &mut self,
        arrays: Vec<(String, NpyArray)>,
    ) -> Result<Vec<String>, EpisodeErrorKind> {
        let (t, n) = (self.frames(), self.points_per_frame());
        let mut imported = Vec::new();
        for (name, array) in arrays {
            if Layer::admits(&name, &array, t, n) {
                imported.push(name.clone());
                self.set_layer(Layer { name, array })?;
            }
        }
        Ok(imported)
    }

    /// The `labels` layer as integers (T·N, frame-major), when the episode has one; the model
    /// guarantees it is an integer (T, N) layer.
    #[must_use]
    pub fn labels(&self) -> Option<Vec<i64>> {
        self.layer(LABELS).and_then(Layer::integer_values)
    }

    /// Add or replace a layer, validating its shape.
    pub fn set_layer(&mut self, layer: Layer) -> Result<(), EpisodeErrorKind> {
        layer.validate(self.frames(), self.points_per_frame())?;
        match self.parts.layers.iter_mut().find(|l| l.name == layer.name) {
            Some(existing) => *existing = layer,
            None => self.parts.layers.push(layer),
        }
        Ok(())
    }
}
