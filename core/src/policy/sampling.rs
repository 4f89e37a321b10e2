//! Seeded draws for the policy: standard normal (Box–Muller), Gamma(α, 1) (Marsaglia and Tsang
//! 2000, with the α < 1 boost `G(α) = G(α + 1) · U^{1/α}`) and Beta(α, β) = `X / (X + Y)` with
//! `X ~ Gamma(α)`, `Y ~ Gamma(β)`. Everything comes from [`SplitMix64`], so the same seed gives
//! the same weights, prior noise and flow times on every platform, the browser included.
//!
//! The flow time of the official code is `s ~ Beta(1.5, 1)` (mean 0.6); in the paper's
//! convention, noise at τ = 0, it is used as τ = 1 − s ([`super::flow_matching`]).

use crate::rng::SplitMix64;

/// A source of normal, Gamma and Beta draws over [`SplitMix64`].
#[derive(Debug, Clone)]
pub struct Sampler {
    rng: SplitMix64,
    /// The second value of the last Box–Muller pair, not yet handed out.
    spare_normal: Option<f64>,
}

impl Sampler {
    /// A sampler from a seed.
    #[must_use]
    pub fn new(seed: u64) -> Self {
        Self {
            rng: SplitMix64::new(seed),
            spare_normal: None,
        }
    }

    /// A uniform draw in `(0, 1]` (never zero, so that its logarithm is finite).
    pub fn uniform_open(&mut self) -> f64 {
        1.0 - self.rng.next_f64()
    }

    /// A uniform draw in `[0, 1)`.
    pub fn uniform(&mut self) -> f64 {
        self.rng.next_f64()
    }

    /// A standard normal draw.
    pub fn normal(&mut self) -> f64 {
        if let Some(spare) = self.spare_normal.take() {
            return spare;
        }
        let radius = (-2.0 * self.uniform_open().ln()).sqrt();
        let angle = std::f64::consts::TAU * self.uniform();
        self.spare_normal = Some(radius * angle.sin());
        radius * angle.cos()
    }

    /// `count` standard normal draws as f32.
    #[allow(clippy::cast_possible_truncation)] // f32 weights and noise by design
    pub fn normals_f32(&mut self, count: usize) -> Vec<f32> {
        (0..count).map(|_| self.normal() as f32).collect()
    }

    /// A Gamma(`shape`, 1) draw; `shape` must be positive and finite (else NaN).
    pub fn gamma(&mut self, shape: f64) -> f64 {
        if !(shape.is_finite() && shape > 0.0) {
            return f64::NAN;
        }
        if shape < 1.0 {
            let boost = self.uniform_open().powf(1.0 / shape);
            return self.gamma(shape + 1.0) * boost;
        }
        let d = shape - 1.0 / 3.0;
        let c = 1.0 / (9.0 * d).sqrt();
        loop {
            let x = self.normal();
            let v = 1.0 + c * x;
            if v <= 0.0 {
                continue;
            }
            let v = v * v * v;
            let u = self.uniform_open();
            if u.ln() < 0.5 * x * x + d - d * v + d * v.ln() {
                return d * v;
            }
        }
    }

    /// A Beta(`alpha`, `beta`) draw in `[0, 1]`; both parameters must be positive (else NaN).
    pub fn beta(&mut self, alpha: f64, beta: f64) -> f64 {
        let x = self.gamma(alpha);
        let y = self.gamma(beta);
        x / (x + y)
    }
}

#[cfg(test)]
// Exact values are the point of these checks (the arithmetic is exact in f32), and counts
// become f64 for the statistics.
#[allow(clippy::float_cmp, clippy::cast_precision_loss)]
mod tests {
    use super::Sampler;

    fn mean_and_variance(values: &[f64]) -> (f64, f64) {
        let n = values.len() as f64;
        let mean = values.iter().sum::<f64>() / n;
        let variance = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0);
        (mean, variance)
    }

    #[test]
    fn normal_gamma_and_beta_have_their_moments() {
        let mut sampler = Sampler::new(7);
        let n = 200_000usize;
        let normals: Vec<f64> = (0..n).map(|_| sampler.normal()).collect();
        let (mean, variance) = mean_and_variance(&normals);
        assert!(
            mean.abs() < 0.01 && (variance - 1.0).abs() < 0.01,
            "{mean} {variance}"
        );
        // Skewness and the share beyond 2σ tell a normal from other unit-variance laws.
        let beyond = normals.iter().filter(|v| v.abs() > 2.0).count() as f64 / n as f64;
        assert!((beyond - 0.0455).abs() < 0.002, "{beyond}");

        for shape in [0.5, 1.5, 4.0] {
            let draws: Vec<f64> = (0..n).map(|_| sampler.gamma(shape)).collect();
            let (mean, variance) = mean_and_variance(&draws);
            assert!(
                (mean - shape).abs() < 0.02 * shape,
                "gamma {shape}: mean {mean}"
            );
            assert!(
                (variance - shape).abs() < 0.05 * shape,
                "gamma {shape}: var {variance}"
            );
        }

        // Beta(1.5, 1): mean α/(α+β) = 0.6, variance αβ/((α+β)²(α+β+1)) = 1.5/21.875.
        let draws: Vec<f64> = (0..n).map(|_| sampler.beta(1.5, 1.0)).collect();
        assert!(draws.iter().all(|v| (0.0..=1.0).contains(v)));
        let (mean, variance) = mean_and_variance(&draws);
        assert!((mean - 0.6).abs() < 0.003, "{mean}");
        assert!((variance - 1.5 / 21.875).abs() < 0.001, "{variance}");
        // Its CDF is s^1.5: P(s < 0.5) = 0.354.
        let below = draws.iter().filter(|v| **v < 0.5).count() as f64 / n as f64;
        assert!((below - 0.5f64.powf(1.5)).abs() < 0.005, "{below}");
    }

    #[test]
    fn the_same_seed_gives_the_same_draws_and_bad_parameters_give_nan() {
        let draw = |seed| {
            let mut s = Sampler::new(seed);
            (s.normals_f32(5), s.beta(1.5, 1.0), s.gamma(0.3))
        };
        assert_eq!(draw(11), draw(11));
        assert_ne!(draw(11).0, draw(12).0);
        let mut s = Sampler::new(1);
        assert!(s.gamma(0.0).is_nan() && s.gamma(f64::NAN).is_nan() && s.beta(-1.0, 1.0).is_nan());
    }
}
