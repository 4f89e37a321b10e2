//! Seeded point subsampling, used to shrink an episode (e.g. the bundled sample): the same
//! random subset of point indices is kept in every frame. Points are independent samples per
//! frame (no correspondence across frames), so a shared subset keeps each frame's distribution.

/// `SplitMix64`: a small, well-mixed deterministic generator.
#[derive(Debug, Clone)]
pub struct SplitMix64(u64);

impl SplitMix64 {
    /// A generator from a seed.
    #[must_use]
    pub fn new(seed: u64) -> Self {
        Self(seed)
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// A uniform integer in `0..bound` (`bound > 0`), by rejection so it is unbiased.
    pub fn below(&mut self, bound: u64) -> u64 {
        let zone = u64::MAX - u64::MAX % bound;
        loop {
            let x = self.next_u64();
            if x < zone {
                return x % bound;
            }
        }
    }
}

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
        let j = i + rng.below((n - i) as u64) as usize;
        all.swap(i, j);
    }
    all.truncate(count);
    all.sort_unstable();
    all
}
