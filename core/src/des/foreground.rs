//! What DES takes as foreground, per point of every frame: from the file's `labels` layer when
//! it has one (every label but the background's, the most frequent label of frame 0), else
//! from the teacher's `foreground` layer above [`DesConfig::foreground_threshold`].

use std::collections::BTreeMap;

use super::DesError;
use super::config::DesConfig;
use crate::episode::Episode;
use crate::episode::layer_names::FOREGROUND;

/// Foreground per point and frame (frame-major, T·N), and the labels where the file has them.
#[derive(Debug, Clone, PartialEq)]
pub struct PointForeground {
    /// Whether each point takes part in the manipulation.
    pub is_foreground: Vec<bool>,
    /// The instance labels (T·N), when the episode has a `labels` layer.
    pub labels: Option<Vec<i64>>,
}

impl PointForeground {
    /// The foreground of `episode` (see the module docs).
    ///
    /// # Errors
    /// [`DesError::NoForeground`] without a `labels` or `foreground` layer,
    /// [`DesError::BadLayer`] for a `foreground` layer that is not per point.
    pub fn of(episode: &Episode, config: &DesConfig) -> Result<Self, DesError> {
        let n = episode.points_per_frame();
        let total = episode.frames() * n;
        if let Some(labels) = episode.labels() {
            let mut counts: BTreeMap<i64, usize> = BTreeMap::new();
            for &l in &labels[..n.min(labels.len())] {
                *counts.entry(l).or_default() += 1;
            }
            let background = counts
                .iter()
                .max_by_key(|&(_, &c)| c)
                .map_or(0, |(&l, _)| l);
            return Ok(Self {
                is_foreground: labels.iter().map(|&l| l != background).collect(),
                labels: Some(labels),
            });
        }
        let layer = episode.layer(FOREGROUND).ok_or(DesError::NoForeground)?;
        let values = layer
            .array
            .data
            .to_f64_vec()
            .filter(|v| v.len() == total)
            .ok_or_else(|| DesError::BadLayer {
                layer: FOREGROUND.into(),
                message: format!("expected {total} numeric values (T, N)"),
            })?;
        let threshold = f64::from(config.foreground_threshold);
        Ok(Self {
            is_foreground: values.iter().map(|&q| q > threshold).collect(),
            labels: None,
        })
    }
}
