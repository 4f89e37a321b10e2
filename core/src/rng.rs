//! The one seeded random generator of the project: `SplitMix64` (Steele, Lea and Flood 2014),
//! small, fast and well mixed, so that every seeded result (point subsets, RANSAC samples, DES
//! perturbations) is the same on every platform, the browser included.
//!
//! ```text
//! s ← s + 0x9E3779B97F4A7C15
//! z ← (s ⊕ (s ≫ 30)) · 0xBF58476D1CE4E5B9
//! z ← (z ⊕ (z ≫ 27)) · 0x94D049BB133111EB
//! x = z ⊕ (z ≫ 31)
//! ```

use std::num::NonZeroU64;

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

    /// A uniform integer in `0..bound`, by rejection so it is unbiased. The bound is non-zero
    /// by type: an empty range has no value to draw.
    ///
    /// ```
    /// use std::num::NonZeroU64;
    /// use umr_core::rng::SplitMix64;
    /// let mut rng = SplitMix64::new(3);
    /// let six = NonZeroU64::new(6).unwrap();
    /// assert!((0..100).all(|_| rng.below(six) < 6));
    /// ```
    pub fn below(&mut self, bound: NonZeroU64) -> u64 {
        let bound = bound.get();
        let zone = u64::MAX - u64::MAX % bound;
        loop {
            let x = self.next_u64();
            if x < zone {
                return x % bound;
            }
        }
    }

    /// A uniform index into a collection of `len` elements; `None` when it is empty.
    ///
    /// ```
    /// use umr_core::rng::SplitMix64;
    /// let mut rng = SplitMix64::new(3);
    /// assert!(rng.index(10).is_some_and(|i| i < 10));
    /// assert_eq!(rng.index(0), None);
    /// ```
    pub fn index(&mut self, len: usize) -> Option<usize> {
        let bound = NonZeroU64::new(u64::try_from(len).ok()?)?;
        usize::try_from(self.below(bound)).ok()
    }

    /// A uniform draw in `[0, 1)`, from the top 53 bits (exactly representable).
    pub fn next_f64(&mut self) -> f64 {
        // 53 random bits, exactly representable.
        #[allow(clippy::cast_precision_loss)]
        let v = (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64;
        v
    }
}
