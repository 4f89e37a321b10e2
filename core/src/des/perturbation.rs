//! Rigid perturbations of objects. A perturbation is the world left-multiplier
//! `P = H'_obj H_obj⁻¹` of paper eq. 13; the sampled ones are a planar translation `δ` drawn
//! uniformly from a disc of radius R in the table plane and a yaw `θ` uniform in `[−A, A]`
//! about the table normal through the object's centroid c:
//!
//! ```text
//! P = Trans(c + δ) · Rot(n, θ) · Trans(−c)
//! ```

use nalgebra::{Translation3, Unit, UnitQuaternion, Vector3};

use crate::cloud::TablePlane;
use crate::geometry::Pose;
use crate::rng::SplitMix64;

/// The perturbation moving an object at `centroid` by `offset_m` (world) and turning it by
/// `yaw_rad` about `axis` through its centroid.
///
/// ```
/// use nalgebra::{Point3, Vector3};
/// use umr_core::des::perturbation::planar;
/// let c = Vector3::new(0.1, 0.2, 0.8);
/// let p = planar(&c, &Vector3::new(0.05, 0.0, 0.0), &Vector3::z(), 0.3);
/// let moved = p * Point3::from(c);
/// assert!((moved.coords - Vector3::new(0.15, 0.2, 0.8)).norm() < 1e-12);
/// ```
#[must_use]
pub fn planar(
    centroid: &Vector3<f64>,
    offset_m: &Vector3<f64>,
    axis: &Vector3<f64>,
    yaw_rad: f64,
) -> Pose {
    let rotation = UnitQuaternion::from_axis_angle(&Unit::new_normalize(*axis), yaw_rad);
    Pose::from_parts(Translation3::from(centroid + offset_m), rotation)
        * Pose::from_parts(Translation3::from(-centroid), UnitQuaternion::identity())
}

/// A planar perturbation in the table's own coordinates: what is sampled, and what the
/// viewer's fields edit.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PlanarPerturbation {
    /// Translation along the table's first in-plane axis (m).
    pub offset_u_m: f64,
    /// Translation along its second in-plane axis (m).
    pub offset_v_m: f64,
    /// Yaw about the table normal through the object's centroid (rad).
    pub yaw_rad: f64,
}

impl PlanarPerturbation {
    /// Draw one (see the module docs).
    #[must_use]
    pub fn sample(rng: &mut SplitMix64, radius_m: f64, yaw_rad: f64) -> Self {
        let r = radius_m * rng.next_f64().sqrt();
        let phi = std::f64::consts::TAU * rng.next_f64();
        let theta = yaw_rad * (2.0 * rng.next_f64() - 1.0);
        Self {
            offset_u_m: r * phi.cos(),
            offset_v_m: r * phi.sin(),
            yaw_rad: theta,
        }
    }

    /// The world left-multiplier `H' H⁻¹` for an object at `centroid` on `table`.
    #[must_use]
    pub fn to_pose(&self, centroid: &Vector3<f64>, table: &TablePlane) -> Pose {
        let offset = table.axes[0] * self.offset_u_m + table.axes[1] * self.offset_v_m;
        planar(centroid, &offset, &table.normal, self.yaw_rad)
    }
}
