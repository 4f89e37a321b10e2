//! Which training sample each slot of a batch takes.
//!
//! By default every slot draws uniformly, with replacement, from all samples, so the DES variants
//! (paper Sec. III-C) weigh by their number: with N variants per source demonstration about
//! N / (N + 1) of every batch comes from variants. With a source share `s ∈ [0, 1]` each slot
//! first picks its pool, the source demonstrations' own samples with probability `s` and their
//! variants otherwise, then a sample uniformly within it; the expected share of source samples
//! per batch is `s` whatever the number of variants. A training set without variants (or
//! without sources) ignores the share. The draws come from the trainer's [`SplitMix64`], so
//! the same seed gives the same batches; without a share the sequence is exactly that of one
//! uniform index per slot.

use crate::error::ConfigError;
use crate::rng::SplitMix64;

/// The pools of a training set and how a batch slot chooses between them.
#[derive(Debug, Clone)]
pub struct BatchDraw {
    total: usize,
    sources: Vec<usize>,
    variants: Vec<usize>,
    source_share: Option<f64>,
}

impl BatchDraw {
    /// `is_source[i]`: whether sample `i` comes from a source demonstration (else from one of
    /// its DES variants).
    ///
    /// # Errors
    /// [`ConfigError`] when the share is not a number in `[0, 1]`.
    pub fn new(is_source: &[bool], source_share: Option<f64>) -> Result<Self, ConfigError> {
        if let Some(share) = source_share {
            ConfigError::check(
                "source_share",
                share,
                (0.0..=1.0).contains(&share),
                "a fraction in [0, 1]",
            )?;
        }
        let (sources, variants) = (0..is_source.len()).partition(|&i| is_source[i]);
        Ok(Self {
            total: is_source.len(),
            sources,
            variants,
            source_share,
        })
    }

    /// The share of source samples a batch holds in expectation.
    #[must_use]
    #[allow(clippy::cast_precision_loss)]
    pub fn expected_source_share(&self) -> Option<f64> {
        if self.total == 0 {
            return None;
        }
        Some(match self.source_share {
            Some(share) if self.mixes() => share,
            _ => self.sources.len() as f64 / self.total as f64,
        })
    }

    fn mixes(&self) -> bool {
        !self.sources.is_empty() && !self.variants.is_empty()
    }

    /// The index of the next slot's sample; `None` for an empty training set.
    pub fn draw(&self, rng: &mut SplitMix64) -> Option<usize> {
        match self.source_share {
            Some(share) if self.mixes() => {
                let pool = if rng.next_f64() < share {
                    &self.sources
                } else {
                    &self.variants
                };
                rng.index(pool.len()).map(|i| pool[i])
            }
            _ => rng.index(self.total),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::BatchDraw;
    use crate::rng::SplitMix64;

    /// 10 source samples then 90 variant samples.
    fn set() -> Vec<bool> {
        (0..100).map(|i| i < 10).collect()
    }

    fn source_fraction(draw: &BatchDraw, draws: usize) -> f64 {
        let mut rng = SplitMix64::new(7);
        let set = set();
        let sources = (0..draws)
            .filter(|_| draw.draw(&mut rng).is_some_and(|i| set[i]))
            .count();
        #[allow(clippy::cast_precision_loss)]
        let fraction = sources as f64 / draws as f64;
        fraction
    }

    #[test]
    fn without_a_share_the_draws_are_one_uniform_index_each() {
        let draw = BatchDraw::new(&set(), None).unwrap();
        let (mut a, mut b) = (SplitMix64::new(3), SplitMix64::new(3));
        for _ in 0..1000 {
            assert_eq!(draw.draw(&mut a), b.index(100));
        }
        let fraction = source_fraction(&draw, 20_000);
        assert!((fraction - 0.1).abs() < 0.01, "{fraction}");
        assert_eq!(draw.expected_source_share(), Some(0.1));
    }

    #[test]
    fn a_share_sets_the_fraction_of_source_samples() {
        for share in [0.0, 0.25, 0.5, 1.0] {
            let draw = BatchDraw::new(&set(), Some(share)).unwrap();
            let fraction = source_fraction(&draw, 20_000);
            assert!((fraction - share).abs() < 0.015, "{share}: {fraction}");
            assert_eq!(draw.expected_source_share(), Some(share));
        }
        // Every sample of the chosen pool is reachable: all 10 sources at share 1.
        let draw = BatchDraw::new(&set(), Some(1.0)).unwrap();
        let mut rng = SplitMix64::new(1);
        let mut seen = [false; 10];
        for _ in 0..1000 {
            seen[draw.draw(&mut rng).unwrap()] = true;
        }
        assert!(seen.iter().all(|s| *s));
    }

    #[test]
    fn a_set_of_one_kind_ignores_the_share_and_an_empty_one_draws_nothing() {
        let draw = BatchDraw::new(&[true; 5], Some(0.0)).unwrap();
        let mut rng = SplitMix64::new(2);
        assert!((0..100).all(|_| draw.draw(&mut rng).is_some_and(|i| i < 5)));
        assert_eq!(draw.expected_source_share(), Some(1.0));
        let empty = BatchDraw::new(&[], Some(0.5)).unwrap();
        assert_eq!(empty.draw(&mut rng), None);
        assert_eq!(empty.expected_source_share(), None);
    }

    #[test]
    fn a_share_outside_zero_to_one_is_refused_by_name() {
        for bad in [-0.1, 1.5, f64::NAN] {
            let error = BatchDraw::new(&set(), Some(bad)).unwrap_err();
            assert_eq!(error.field, "source_share", "{bad}");
        }
    }
}
