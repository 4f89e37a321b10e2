//! Seeded point subsampling, used to shrink an episode (e.g. the bundled sample): the same
//! random subset of point indices is kept in every frame. Points are independent samples per
//! frame (no correspondence across frames), so a shared subset keeps each frame's distribution.

use crate::rng::SplitMix64;

/// `count` distinct indices of `0..n`, sorted, drawn with `seed` (all of them when `count ≥ n`).
///
/// ```
/// use umr_core::episode::subsample::random_indices;
/// let a = random_indices(100, 10, 7);
/// assert_eq!(a.len(), 10);
/// assert!(a.windows(2).all(|w| w[0] < w[1]));
/// assert_eq!(a, random_indices(100, 10, 7));
/// ```
#[must_use]
pub fn random_indices(n: usize, count: usize, seed: u64) -> Vec<usize> {
    if count >= n {
        return (0..n).collect();
    }
    // Partial Fisher-Yates shuffle.
    let mut all: Vec<usize> = (0..n).collect();
    let mut rng = SplitMix64::new(seed);
    for i in 0..count {
        // `count < n`, so `n − i ≥ 1`: the range is never empty.
        let j = i + rng.index(n - i).unwrap_or(0);
        all.swap(i, j);
    }
    all.truncate(count);
    all.sort_unstable();
    all
}
