//! The learning-rate schedule of training: a linear warm-up from 0 to the peak over
//! `warmup_steps`, then a cosine decay to `floor · peak` at `total_steps`,
//!
//! ```text
//!   lr(s) = peak · (s + 1) / warmup                                   s < warmup
//!   lr(s) = peak · (floor + (1 − floor) · ½ (1 + cos(π · p))),  p = (s − warmup) / (total − warmup)
//! ```
//!
//! and `floor · peak` past the end.

/// Warm-up plus cosine decay.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CosineSchedule {
    /// The rate at the end of the warm-up.
    pub peak: f64,
    /// Steps of linear warm-up.
    pub warmup_steps: usize,
    /// Steps in all (warm-up included).
    pub total_steps: usize,
    /// The last rate as a share of the peak.
    pub floor: f64,
}

impl CosineSchedule {
    /// The rate at (0-based) step `step`.
    #[must_use]
    #[allow(clippy::cast_precision_loss)] // step counts are far below 2^52
    pub fn rate(&self, step: usize) -> f64 {
        if step < self.warmup_steps {
            return self.peak * (step + 1) as f64 / self.warmup_steps as f64;
        }
        let decay = self.total_steps.saturating_sub(self.warmup_steps).max(1);
        let progress = ((step - self.warmup_steps) as f64 / decay as f64).min(1.0);
        let cosine = 0.5 * (1.0 + (std::f64::consts::PI * progress).cos());
        self.peak * (self.floor + (1.0 - self.floor) * cosine)
    }
}

#[cfg(test)]
// Exact values are the point of these checks (the arithmetic is exact in f32), and counts
// become f64 for the statistics.
#[allow(clippy::float_cmp, clippy::cast_precision_loss)]
mod tests {
    use super::CosineSchedule;

    #[test]
    fn warms_up_linearly_then_decays_by_a_cosine_to_the_floor() {
        let schedule = CosineSchedule {
            peak: 1e-3,
            warmup_steps: 10,
            total_steps: 110,
            floor: 0.1,
        };
        assert!((schedule.rate(0) - 1e-4).abs() < 1e-15);
        assert!((schedule.rate(4) - 5e-4).abs() < 1e-15);
        assert!((schedule.rate(9) - 1e-3).abs() < 1e-15);
        assert!((schedule.rate(10) - 1e-3).abs() < 1e-15);
        // Half-way through the decay the cosine is at its middle.
        assert!((schedule.rate(60) - 1e-3 * (0.1 + 0.9 * 0.5)).abs() < 1e-12);
        assert!((schedule.rate(110) - 1e-4).abs() < 1e-15);
        assert!((schedule.rate(10_000) - 1e-4).abs() < 1e-15);
        let rates: Vec<f64> = (10..=110).map(|s| schedule.rate(s)).collect();
        assert!(rates.windows(2).all(|w| w[1] <= w[0]));
        let no_warmup = CosineSchedule {
            warmup_steps: 0,
            ..schedule
        };
        assert!((no_warmup.rate(0) - 1e-3).abs() < 1e-15);
    }
}
