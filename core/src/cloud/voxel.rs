//! Voxel downsampling: one point per occupied cube of side `voxel_m`, the first one in input
//! order, so the result is deterministic and a subset of the input. A cloud gathered from many
//! frames becomes one of roughly uniform density.

use std::collections::HashSet;

/// The points of `points` that are the first in their voxel of side `voxel_m` (all of them
/// when `voxel_m` is not a positive finite side; non-finite points are dropped).
///
/// ```
/// use umr_core::cloud::voxel::downsample;
/// let points = [[0.0, 0.0, 0.0], [0.001, 0.0, 0.0], [0.01, 0.0, 0.0]];
/// assert_eq!(downsample(&points, 0.005), vec![[0.0, 0.0, 0.0], [0.01, 0.0, 0.0]]);
/// ```
#[must_use]
pub fn downsample(points: &[[f32; 3]], voxel_m: f32) -> Vec<[f32; 3]> {
    let finite = points.iter().filter(|p| p.iter().all(|v| v.is_finite()));
    if !(voxel_m.is_finite() && voxel_m > 0.0) {
        return finite.copied().collect();
    }
    let mut occupied = HashSet::new();
    #[allow(clippy::cast_possible_truncation)]
    finite
        .filter(|p| occupied.insert(p.map(|v| (v / voxel_m).floor() as i64)))
        .copied()
        .collect()
}
