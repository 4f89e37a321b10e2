//! The policy's sizes, saved with every checkpoint (`config.json`). The default stays under
//! 2 M parameters (an f32 checkpoint under 8 MB) so that it trains on a 2-core CPU within an
//! hour and runs in the browser; [`PolicyConfig::tiny`] is what the tests train.

use serde::{Deserialize, Serialize};

use crate::error::ConfigError;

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
