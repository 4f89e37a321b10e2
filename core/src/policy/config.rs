//! The policy's sizes, saved with every checkpoint (`config.json`). The default stays under
//! 2 M parameters (an f32 checkpoint under 8 MB) so that it trains on a 2-core CPU within an
//! hour and runs in the browser; [`PolicyConfig::tiny`] is what the tests train.

use serde::{Deserialize, Serialize};

use crate::error::ConfigError;

/// The nonlinearity of every MLP (point MLPs, `PriorSeg`, transformer blocks).
///
/// GELU is the transformer default, but candle evaluates it with a scalar `tanh` per element,
/// which made it a third of a chunk's inference time (`BENCHMARKS.md`); `max(x, 0)` costs a
/// comparison.
/// Checkpoints written before this field existed were GELU and load as such.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Activation {
    /// GELU, tanh approximation.
    #[default]
    Gelu,
    /// max(x, 0).
    Relu,
}

impl Activation {
    /// Apply it.
    ///
    /// # Errors
    /// candle's.
    pub fn apply(self, x: &candle_core::Tensor) -> candle_core::Result<candle_core::Tensor> {
        match self {
            Self::Gelu => x.gelu(),
            Self::Relu => x.relu(),
        }
    }
}

/// Sizes of the network and of its inputs.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct PolicyConfig {
    /// Chunk length H (the paper: 32).
    pub horizon: usize,
    /// Cloud points after farthest-point sampling.
    pub cloud_points: usize,
    /// Points of the virtual gripper.
    pub gripper_points: usize,
    /// Fine tokens (foreground) and the neighbours each groups.
    pub fine_tokens: usize,
    /// See `fine_tokens`.
    pub fine_neighbours: usize,
    /// Coarse tokens (background) and the neighbours each groups.
    pub coarse_tokens: usize,
    /// See `coarse_tokens`.
    pub coarse_neighbours: usize,
    /// Token width d.
    pub width: usize,
    /// Attention heads (d must be a multiple).
    pub heads: usize,
    /// Transformer blocks of each stream's Point Action Adapter.
    pub adapter_layers: usize,
    /// Transformer blocks of the shared Point Action Expert.
    pub expert_layers: usize,
    /// Hashed word buckets of the instruction embedding.
    pub vocabulary: usize,
    /// Hidden width of the point MLPs (grouping and `PriorSeg`).
    pub point_width: usize,
    /// The MLPs' nonlinearity (absent in a checkpoint: GELU, what it was trained with).
    #[serde(default)]
    pub activation: Activation,
    /// The length unit (mm) of every coordinate the network sees: point coordinates, token
    /// centres, neighbours' offsets and the bridges' translations are divided by it, so that
    /// they reach the first layers at order one (in metres, a neighbour's offset of a few
    /// millimetres would need weights in the hundreds to matter). Absent in a checkpoint:
    /// 1000 (metres), what it was trained with.
    #[serde(default = "metres")]
    pub coordinate_unit_mm: usize,
}

/// The coordinate unit of checkpoints written before [`PolicyConfig::coordinate_unit_mm`].
fn metres() -> usize {
    1000
}

impl PolicyConfig {
    /// [`Self::coordinate_unit_mm`] in metres.
    #[must_use]
    #[allow(clippy::cast_precision_loss)]
    pub fn coordinate_unit_m(&self) -> f64 {
        self.coordinate_unit_mm as f64 * 1e-3
    }
}

impl Default for PolicyConfig {
    fn default() -> Self {
        Self {
            horizon: 32,
            cloud_points: 1024,
            gripper_points: 96,
            fine_tokens: 32,
            fine_neighbours: 16,
            coarse_tokens: 16,
            coarse_neighbours: 32,
            width: 96,
            heads: 4,
            adapter_layers: 1,
            expert_layers: 2,
            vocabulary: 256,
            point_width: 64,
            activation: Activation::Relu,
            coordinate_unit_mm: 100,
        }
    }
}

impl PolicyConfig {
    /// A configuration small enough to train in a test (< 50 k parameters).
    #[must_use]
    pub fn tiny() -> Self {
        Self {
            horizon: 8,
            cloud_points: 128,
            gripper_points: 24,
            fine_tokens: 8,
            fine_neighbours: 8,
            coarse_tokens: 4,
            coarse_neighbours: 8,
            width: 32,
            heads: 2,
            adapter_layers: 1,
            expert_layers: 1,
            vocabulary: 16,
            point_width: 16,
            activation: Activation::Relu,
            coordinate_unit_mm: 100,
        }
    }

    /// Check every size.
    ///
    /// # Errors
    /// [`ConfigError`] naming the first size out of range.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let positive = [
            ("horizon", self.horizon),
            ("cloud_points", self.cloud_points),
            ("gripper_points", self.gripper_points),
            ("fine_tokens", self.fine_tokens),
            ("fine_neighbours", self.fine_neighbours),
            ("coarse_tokens", self.coarse_tokens),
            ("coarse_neighbours", self.coarse_neighbours),
            ("width", self.width),
            ("heads", self.heads),
            ("expert_layers", self.expert_layers),
            ("vocabulary", self.vocabulary),
            ("point_width", self.point_width),
            ("coordinate_unit_mm", self.coordinate_unit_mm),
        ];
        for (name, value) in positive {
            ConfigError::check(name, value.to_string(), value > 0, "a positive integer")?;
        }
        ConfigError::check(
            "width",
            self.width.to_string(),
            self.width.is_multiple_of(self.heads),
            "a multiple of `heads`",
        )
    }
}

#[cfg(test)]
mod tests {
    use super::{Activation, PolicyConfig};

    #[test]
    fn a_config_without_the_later_fields_reads_as_what_it_was_trained_with() {
        let mut json = serde_json::to_value(PolicyConfig::default()).unwrap();
        assert_eq!(json["activation"], "relu");
        assert_eq!(json["coordinate_unit_mm"], 100);
        let object = json.as_object_mut().unwrap();
        object.remove("activation");
        object.remove("coordinate_unit_mm");

        let old: PolicyConfig = serde_json::from_value(json).unwrap();
        assert_eq!(old.activation, Activation::Gelu);
        assert_eq!(old.coordinate_unit_mm, 1000);

        assert!((old.coordinate_unit_m() - 1.0).abs() < 1e-12);
        let zero = PolicyConfig {
            coordinate_unit_mm: 0,
            ..PolicyConfig::default()
        };
        assert!(
            zero.validate()
                .unwrap_err()
                .to_string()
                .contains("coordinate_unit_mm")
        );
    }
}
