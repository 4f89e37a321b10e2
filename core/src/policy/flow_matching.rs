//! Flow matching as the paper writes it (eq. 10), noise at τ = 0 and data at τ = 1:
//!
//! ```text
//!   `x_τ` = (1 − τ) z + τ a,     u = dx_τ/dτ = a − z,     τ = 1 − s,  s ~ Beta(1.5, 1)
//! ```
//!
//! The official code draws s ~ Beta(1.5, 1) with noise at s = 1, which favours noisy states; in
//! the paper's convention that is τ = 1 − s. Inference integrates `dx/dτ = v_θ(x_τ, τ)` from
//! τ = 0 to 1 with [`EULER_STEPS`] Euler steps, both streams jointly (eq. 12).

use super::coupling::Action10;
use super::sampling::Sampler;

/// Euler steps of inference.
pub const EULER_STEPS: usize = 10;

/// The flow-time distribution's parameters: s ~ Beta(α, β), τ = 1 − s.
pub const FLOW_TIME_BETA: (f64, f64) = (1.5, 1.0);

/// A training flow time τ = 1 − s, s ~ Beta(1.5, 1).
pub fn flow_time(sampler: &mut Sampler) -> f64 {
    1.0 - sampler.beta(FLOW_TIME_BETA.0, FLOW_TIME_BETA.1)
}

/// `x_τ = (1 − τ) z + τ a`, step by step.
#[must_use]
#[allow(clippy::cast_possible_truncation)]
pub fn interpolate(noise: &[Action10], target: &[Action10], tau: f64) -> Vec<Action10> {
    let tau = tau as f32;
    noise
        .iter()
        .zip(target)
        .map(|(z, a)| std::array::from_fn(|d| (1.0 - tau) * z[d] + tau * a[d]))
        .collect()
}

/// The velocity target `u = a − z`.
#[must_use]
pub fn velocity_target(noise: &[Action10], target: &[Action10]) -> Vec<Action10> {
    noise
        .iter()
        .zip(target)
        .map(|(z, a)| std::array::from_fn(|d| a[d] - z[d]))
        .collect()
}

/// One Euler step `x ← x + Δτ · v`.
#[allow(clippy::cast_possible_truncation)]
pub fn euler_step(x: &mut [Action10], velocity: &[Action10], d_tau: f64) {
    let d_tau = d_tau as f32;
    for (xk, vk) in x.iter_mut().zip(velocity) {
        for d in 0..xk.len() {
            xk[d] += d_tau * vk[d];
        }
    }
}

/// The flow times at which the Euler steps evaluate the velocity: `τ_i = i / steps`,
/// i = 0..steps.
#[must_use]
#[allow(clippy::cast_precision_loss)]
pub fn euler_times(steps: usize) -> Vec<f64> {
    (0..steps).map(|i| i as f64 / steps as f64).collect()
}

#[cfg(test)]
// Exact values are the point of these checks (the arithmetic is exact in f32), and counts
// become f64 for the statistics.
#[allow(clippy::float_cmp, clippy::cast_precision_loss)]
mod tests {
    use super::{EULER_STEPS, euler_step, euler_times, flow_time, interpolate, velocity_target};
    use crate::policy::coupling::Action10;
    use crate::policy::sampling::Sampler;

    #[test]
    fn interpolation_ends_at_noise_and_data_and_the_target_velocity_carries_one_to_the_other() {
        let z: Vec<Action10> = vec![[1.0; 10], [-2.0; 10]];
        let a: Vec<Action10> = vec![[3.0; 10], [0.5; 10]];
        assert_eq!(interpolate(&z, &a, 0.0), z);
        assert_eq!(interpolate(&z, &a, 1.0), a);
        assert_eq!(interpolate(&z, &a, 0.25)[0][0], 1.5);
        let u = velocity_target(&z, &a);
        assert_eq!(u[1][4], 2.5);
        // With the exact velocity the Euler steps land on the data.
        let mut x = z.clone();
        let times = euler_times(EULER_STEPS);
        assert_eq!(times.len(), EULER_STEPS);
        assert_eq!(times[0], 0.0);
        for _ in &times {
            euler_step(&mut x, &u, 1.0 / EULER_STEPS as f64);
        }
        assert!(
            x.iter()
                .flatten()
                .zip(a.iter().flatten())
                .all(|(p, q)| (p - q).abs() < 1e-5)
        );
    }

    #[test]
    fn flow_times_favour_the_noisy_end() {
        let mut sampler = Sampler::new(3);
        let taus: Vec<f64> = (0..50_000).map(|_| flow_time(&mut sampler)).collect();
        assert!(taus.iter().all(|t| (0.0..=1.0).contains(t)));
        let mean = taus.iter().sum::<f64>() / taus.len() as f64;
        // τ = 1 − s with E[s] = 0.6: E[τ] = 0.4, nearer the noise at τ = 0.
        assert!((mean - 0.4).abs() < 0.005, "{mean}");
    }
}
