//! The support plane (the table) estimated from the background cloud: RANSAC over planes whose
//! normal is within 30° of the world's vertical axis, refined by least squares on the inliers
//! (the normal is the eigenvector of the smallest eigenvalue of their covariance), and its
//! extent as the 1st–99th percentile box of the inliers in the plane's own 2D coordinates.
//! Heights are signed distances along the upward normal, `h(p) = n·p − d`.

use nalgebra::{Matrix3, SymmetricEigen, Vector2, Vector3};

use crate::rng::SplitMix64;

/// Planes drawn by RANSAC.
pub const RANSAC_SAMPLES: usize = 256;
/// Largest angle (degrees) between the table's normal and the world's vertical axis.
pub const MAX_TILT_DEG: f64 = 30.0;
/// A plane must hold at least one in this many points (10 %).
pub const MIN_INLIER_SHARE_INVERSE: usize = 10;
/// The extent is the box between these quantiles of the inliers' plane coordinates.
pub const EXTENT_PERCENTILES: (f64, f64) = (0.01, 0.99);

/// A plane with its extent.
#[derive(Debug, Clone, PartialEq)]
pub struct TablePlane {
    /// Unit normal, pointing to the side the world's +z is on.
    pub normal: Vector3<f64>,
    /// `n·p = offset_m` on the plane.
    pub offset_m: f64,
    /// Two unit in-plane axes `(u, v)`, orthogonal to the normal.
    pub axes: [Vector3<f64>; 2],
    /// Extent in `(u, v)` coordinates: `[min, max]`.
    pub extent: [Vector2<f64>; 2],
    /// Inlier points the fit used.
    pub inliers: usize,
}

impl TablePlane {
    /// Fit the plane to `points` (the background of a frame). `inlier_m` is the inlier
    /// distance. `None` when no plane within 30° of horizontal holds at least 10 % of them.
    #[must_use]
    pub fn fit(points: &[[f32; 3]], inlier_m: f64, seed: u64) -> Option<Self> {
        if points.len() < 3 {
            return None;
        }
        let p = |i: usize| {
            let q = points[i];
            Vector3::new(f64::from(q[0]), f64::from(q[1]), f64::from(q[2]))
        };
        let mut rng = SplitMix64::new(seed);
        let mut draw = || rng.index(points.len()).map(p);
        let mut best: Option<(usize, Vector3<f64>, f64)> = None;
        for _ in 0..RANSAC_SAMPLES {
            let (Some(a), Some(b), Some(c)) = (draw(), draw(), draw()) else {
                return None;
            };
            let Some(mut normal) = (b - a).cross(&(c - a)).try_normalize(1e-12) else {
                continue;
            };
            if normal.z < 0.0 {
                normal = -normal;
            }
            if normal.z < MAX_TILT_DEG.to_radians().cos() {
                continue;
            }
            let offset = normal.dot(&a);
            let count = (0..points.len())
                .filter(|&i| (normal.dot(&p(i)) - offset).abs() <= inlier_m)
                .count();
            if best.as_ref().is_none_or(|(c, _, _)| count > *c) {
                best = Some((count, normal, offset));
            }
        }
        let (count, normal, offset) = best?;
        if count * MIN_INLIER_SHARE_INVERSE < points.len() {
            return None;
        }
        let inliers: Vec<Vector3<f64>> = (0..points.len())
            .map(p)
            .filter(|q| (normal.dot(q) - offset).abs() <= inlier_m)
            .collect();
        #[allow(clippy::cast_precision_loss)]
        let count_f = inliers.len() as f64;
        let mean = inliers.iter().sum::<Vector3<f64>>() / count_f;
        let covariance = inliers
            .iter()
            .map(|q| (q - mean) * (q - mean).transpose())
            .sum::<Matrix3<f64>>()
            / count_f;
        let eigen = SymmetricEigen::new(covariance);
        let smallest = eigen.eigenvalues.imin();
        let mut refined = eigen.eigenvectors.column(smallest).into_owned();
        if refined.z < 0.0 {
            refined = -refined;
        }
        let normal = if refined.z >= MAX_TILT_DEG.to_radians().cos() {
            refined
        } else {
            normal
        };
        let offset_m = normal.dot(&mean);
        let u = (Vector3::x() - normal * normal.x)
            .try_normalize(1e-9)
            .or_else(|| (Vector3::y() - normal * normal.y).try_normalize(1e-9))?;
        let v = normal.cross(&u);
        let percentile = |values: &mut Vec<f64>| {
            values.sort_by(f64::total_cmp);
            let at = |q: f64| {
                #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
                let i = ((values.len() - 1) as f64 * q).round() as usize;
                values[i]
            };
            (at(EXTENT_PERCENTILES.0), at(EXTENT_PERCENTILES.1))
        };
        let (mut us, mut vs): (Vec<f64>, Vec<f64>) =
            inliers.iter().map(|q| (u.dot(q), v.dot(q))).unzip();
        let (u_lo, u_hi) = percentile(&mut us);
        let (v_lo, v_hi) = percentile(&mut vs);
        Some(Self {
            normal,
            offset_m,
            axes: [u, v],
            extent: [Vector2::new(u_lo, v_lo), Vector2::new(u_hi, v_hi)],
            inliers: inliers.len(),
        })
    }

    /// Signed height (m) of `p` above the plane.
    #[must_use]
    pub fn height_m(&self, p: &Vector3<f64>) -> f64 {
        self.normal.dot(p) - self.offset_m
    }

    /// `p` in the plane's `(u, v)` coordinates.
    #[must_use]
    pub fn plane_coordinates(&self, p: &Vector3<f64>) -> Vector2<f64> {
        Vector2::new(self.axes[0].dot(p), self.axes[1].dot(p))
    }

    /// Whether `p` projects inside the table's extent.
    #[must_use]
    pub fn covers(&self, p: &Vector3<f64>) -> bool {
        let c = self.plane_coordinates(p);
        (0..2).all(|a| c[a] >= self.extent[0][a] && c[a] <= self.extent[1][a])
    }
}
