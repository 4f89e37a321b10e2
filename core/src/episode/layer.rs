//! Layers: named numeric arrays of shape (T, N) (per point: labels, the foreground, the cues)
//! or (T,) (per frame), kept in their own dtype and written back as they were read.

use super::layer_names::LABELS;
use super::npy::{ArrayData, NpyArray};
use crate::error::EpisodeErrorKind;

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
    /// Whether an array named `name` can be a layer of an episode of `frames` frames of
    /// `points` points: numeric, not an episode field ([`RESERVED_KEYS`]), of shape
    /// `(frames, points)` or `(frames,)`. How readers decide which extra arrays are layers.
    ///
    /// ```
    /// use umr_core::episode::Layer;
    /// use umr_core::episode::npy::{ArrayData, NpyArray};
    /// let per_point = NpyArray { shape: vec![2, 3], data: ArrayData::I32(vec![0; 6]) };
    /// assert!(Layer::admits("labels", &per_point, 2, 3));
    /// assert!(!Layer::admits("labels", &per_point, 2, 4));
    /// assert!(!Layer::admits("gripper", &per_point, 2, 3));
    /// ```
    #[must_use]
    pub fn admits(name: &str, array: &NpyArray, frames: usize, points: usize) -> bool {
        array.data.is_numeric()
            && !RESERVED_KEYS.contains(&name)
            && (array.shape == [frames, points] || array.shape == [frames])
    }

    /// Check the layer against an episode of `frames` frames of `points` points: the shape,
    /// finite values, and for `labels` integers of shape (T, N).
    pub fn validate(&self, frames: usize, points: usize) -> Result<(), EpisodeErrorKind> {
        check_layer(self, frames, points)
    }

    /// The values as integers, for the integer dtypes that hold any label exactly (8 to 32
    /// bits, signed or not, and signed 64 bits); `None` for other dtypes.
    #[must_use]
    pub fn integer_values(&self) -> Option<Vec<i64>> {
        fn widen<T: Copy + Into<i64>>(v: &[T]) -> Vec<i64> {
            v.iter().map(|&x| x.into()).collect()
        }
        Some(match &self.array.data {
            ArrayData::I8(v) => widen(v),
            ArrayData::I16(v) => widen(v),
            ArrayData::I32(v) => widen(v),
            ArrayData::I64(v) => v.clone(),
            ArrayData::U8(v) => widen(v),
            ArrayData::U16(v) => widen(v),
            ArrayData::U32(v) => widen(v),
            _ => return None,
        })
    }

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

/// Check `layer` against an episode of `t` frames of `n` points.
pub(super) fn check_layer(layer: &Layer, t: usize, n: usize) -> Result<(), EpisodeErrorKind> {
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
    if layer.name == LABELS && layer.integer_values().is_none() {
        return Err(bad(format!(
            "labels must be integers, found dtype {}",
            layer.array.data.descr()
        )));
    }
    if layer.name == LABELS && layer.kind() != LayerKind::Point {
        return Err(bad(format!("labels must have shape ({t}, {n})")));
    }
    Ok(())
}
