//! The coupling of the two streams (paper eq. 9) as the affine map it is on the 10-D action
//! `[t, c₁, c₂, g]` (translation, the two rot6d columns, gripper), with `C = W T_{E,t} = (R, p)`:
//!
//! ```text
//!   Φ_C([t, c₁, c₂, g]) = [R t + p, R c₁, R c₂, g]        Φ_C⁻¹([t, c₁, c₂, g]) = [Rᵀ(t − p), Rᵀ c₁, Rᵀ c₂, g]
//! ```
//!
//! It is exact on any 10-vector, not only on valid rotations, which is what the flow needs: the
//! coupled prior is `z^E = μ_E + σ_E ⊙ ε`, `z^W = Φ_C(z^E)`, in physical units, and only then is
//! each stream normalised by its own statistics ([`Normalization`]), in which space the
//! interpolation, the velocity targets and the Euler steps happen.

use nalgebra::{Matrix3, Vector3};

use crate::geometry::action10::ACTION_DIM;
use crate::geometry::se3::Pose;

/// One 10-D action in f32, as the network sees it.
pub type Action10 = [f32; ACTION_DIM];

/// The smallest standard deviation a normalised dimension gets: a dimension that never varies
/// in the data (a gripper that never closes, a rotation column that never turns) is divided by
/// this instead of by nearly zero.
pub const MIN_STD: f32 = 1e-3;

fn rotation_and_translation(world_from_ee_t: &Pose) -> (Matrix3<f64>, Vector3<f64>) {
    (
        *world_from_ee_t.rotation.to_rotation_matrix().matrix(),
        world_from_ee_t.translation.vector,
    )
}

#[allow(clippy::cast_possible_truncation)] // f32 actions by design
fn apply(rotation: &Matrix3<f64>, offset: &Vector3<f64>, v: &Action10) -> Action10 {
    let part = |i: usize| Vector3::new(f64::from(v[i]), f64::from(v[i + 1]), f64::from(v[i + 2]));
    let t = rotation * part(0) + offset;
    let c1 = rotation * part(3);
    let c2 = rotation * part(6);
    [
        t.x as f32,
        t.y as f32,
        t.z as f32,
        c1.x as f32,
        c1.y as f32,
        c1.z as f32,
        c2.x as f32,
        c2.y as f32,
        c2.z as f32,
        v[9],
    ]
}

/// `Φ_C(v)`: an Ego action (or any 10-vector) to the World stream.
#[must_use]
pub fn phi(world_from_ee_t: &Pose, ego: &Action10) -> Action10 {
    let (rotation, translation) = rotation_and_translation(world_from_ee_t);
    apply(&rotation, &translation, ego)
}

/// `Φ_C⁻¹(v)`: a World action (or any 10-vector) to the Ego stream.
#[must_use]
pub fn phi_inverse(world_from_ee_t: &Pose, world: &Action10) -> Action10 {
    let (rotation, translation) = rotation_and_translation(world_from_ee_t);
    let inverse = rotation.transpose();
    apply(&inverse, &(-(inverse * translation)), world)
}

/// Per-dimension mean and standard deviation of one stream's actions.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Normalization {
    /// Mean of each dimension.
    pub mean: Action10,
    /// Standard deviation of each dimension, at least [`MIN_STD`].
    pub std: Action10,
}

impl Normalization {
    /// The statistics of `actions` (at least one); `None` for none or a non-finite value.
    #[must_use]
    #[allow(clippy::cast_possible_truncation, clippy::cast_precision_loss)]
    pub fn of(actions: &[Action10]) -> Option<Self> {
        if actions.is_empty() || actions.iter().flatten().any(|v| !v.is_finite()) {
            return None;
        }
        let n = actions.len() as f64;
        let mut mean = [0f32; ACTION_DIM];
        let mut std = [0f32; ACTION_DIM];
        for d in 0..ACTION_DIM {
            let m = actions.iter().map(|a| f64::from(a[d])).sum::<f64>() / n;
            let var = actions
                .iter()
                .map(|a| (f64::from(a[d]) - m).powi(2))
                .sum::<f64>()
                / n;
            mean[d] = m as f32;
            std[d] = (var.sqrt() as f32).max(MIN_STD);
        }
        Some(Self { mean, std })
    }

    /// `(v − μ) / σ`.
    #[must_use]
    pub fn normalize(&self, v: &Action10) -> Action10 {
        std::array::from_fn(|d| (v[d] - self.mean[d]) / self.std[d])
    }

    /// `μ + σ ⊙ v`.
    #[must_use]
    pub fn denormalize(&self, v: &Action10) -> Action10 {
        std::array::from_fn(|d| self.mean[d] + self.std[d] * v[d])
    }
}

/// The coupled prior of one chunk, already normalised: `z^E = μ_E + σ_E ⊙ ε` and
/// `z^W = Φ_C(z^E)` in physical units, then each normalised by its stream's statistics.
/// `epsilon` holds the H standard-normal 10-vectors.
#[must_use]
pub fn coupled_prior(
    world_from_ee_t: &Pose,
    epsilon: &[Action10],
    ego: &Normalization,
    world: &Normalization,
) -> (Vec<Action10>, Vec<Action10>) {
    epsilon
        .iter()
        .map(|e| {
            let z_ego = ego.denormalize(e);
            let z_world = phi(world_from_ee_t, &z_ego);
            (ego.normalize(&z_ego), world.normalize(&z_world))
        })
        .unzip()
}

#[cfg(test)]
// Exact values are the point of these checks (the arithmetic is exact in f32), and counts
// become f64 for the statistics.
#[allow(clippy::float_cmp, clippy::cast_precision_loss)]
mod tests {
    use nalgebra::{Isometry3, Vector3};

    use super::{Action10, MIN_STD, Normalization, coupled_prior, phi, phi_inverse};
    use crate::geometry::action10::Action;
    use crate::geometry::conjugation;

    fn pose() -> Isometry3<f64> {
        Isometry3::new(Vector3::new(0.4, -0.2, 0.9), Vector3::new(0.3, -1.1, 2.0))
    }

    #[test]
    #[allow(clippy::cast_possible_truncation)]
    fn phi_is_eq_9_on_valid_actions_and_inverts_exactly_on_any_vector() {
        let ego = Action {
            pose: Isometry3::new(
                Vector3::new(0.01, 0.02, -0.03),
                Vector3::new(0.2, 0.1, -0.4),
            ),
            gripper: 0.7,
        };
        let ego_f32: Action10 = ego.to_vector().map(|v| v as f32);
        let expected = conjugation::phi(&pose(), &ego).to_vector();
        let got = phi(&pose(), &ego_f32);
        for d in 0..10 {
            assert!(
                (f64::from(got[d]) - expected[d]).abs() < 1e-6,
                "{d}: {got:?} {expected:?}"
            );
        }
        let any: Action10 = [0.3, -2.0, 5.0, 1.5, 0.0, -0.5, 2.0, 2.0, 0.1, -3.0];
        let back = phi_inverse(&pose(), &phi(&pose(), &any));
        for d in 0..10 {
            assert!((back[d] - any[d]).abs() < 1e-5, "{back:?} {any:?}");
        }
        // Φ is affine: Φ(a) − Φ(b) = R (a − b) on the pose parts, so the midpoint maps to the
        // midpoint (what interpolating the two streams jointly relies on).
        let mid: Action10 = std::array::from_fn(|d| 0.5 * (any[d] + ego_f32[d]));
        let (pa, pb, pm) = (
            phi(&pose(), &any),
            phi(&pose(), &ego_f32),
            phi(&pose(), &mid),
        );
        for d in 0..10 {
            assert!((pm[d] - 0.5 * (pa[d] + pb[d])).abs() < 1e-5);
        }
    }

    #[test]
    fn normalization_round_trips_and_floors_constant_dimensions() {
        let actions: Vec<Action10> = (0..50)
            .map(|i| {
                let x = i as f32 * 0.01;
                [
                    x,
                    2.0 * x,
                    -x,
                    1.0,
                    0.0,
                    0.0,
                    0.0,
                    1.0,
                    0.0,
                    if i % 2 == 0 { 0.0 } else { 1.0 },
                ]
            })
            .collect();
        let stats = Normalization::of(&actions).unwrap();
        assert!((stats.mean[0] - 0.245).abs() < 1e-5);
        assert!((stats.std[9] - 0.5).abs() < 1e-6);
        assert_eq!(stats.std[3], MIN_STD);
        let v = actions[7];
        let back = stats.denormalize(&stats.normalize(&v));
        assert!(v.iter().zip(back).all(|(a, b)| (a - b).abs() < 1e-5));
        assert_eq!(Normalization::of(&[]), None);
        assert_eq!(Normalization::of(&[[f32::NAN; 10]]), None);
    }

    #[test]
    fn the_coupled_prior_is_phi_of_the_ego_prior_in_physical_units() {
        let ego = Normalization {
            mean: [0.01, 0.0, 0.02, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.5],
            std: [0.02, 0.03, 0.01, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1, 0.5],
        };
        let world = Normalization {
            mean: [0.5, 0.0, 1.0, 0.0, 0.0, 1.0, 0.0, 1.0, 0.0, 0.5],
            std: [0.1, 0.2, 0.05, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5],
        };
        let epsilon: Vec<Action10> = vec![[0.5, -1.0, 2.0, 0.1, 0.2, -0.3, 1.0, 0.0, -1.0, 0.3]; 3];
        let (z_ego, z_world) = coupled_prior(&pose(), &epsilon, &ego, &world);
        assert_eq!(z_ego.len(), 3);
        for (e, w) in z_ego.iter().zip(&z_world) {
            let physical_world = phi(&pose(), &ego.denormalize(e));
            let got = world.denormalize(w);
            assert!(
                physical_world
                    .iter()
                    .zip(got)
                    .all(|(a, b)| (a - b).abs() < 1e-5)
            );
            // The Ego prior is ε itself in its own normalised space.
            assert!(e.iter().zip(epsilon[0]).all(|(a, b)| (a - b).abs() < 1e-5));
        }
    }
}
