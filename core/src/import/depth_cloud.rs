//! Point clouds from a dataset's depth images, when the user gives the camera (datasets such as
//! robomimic and LIBERO store depth, when they do, but no camera parameters).
//!
//! A pixel (u, v) at its centre with metric depth z lies at
//! `p_C = (z (u + ½ − cx) / fx, z (v + ½ − cy) / fy, z)` in the camera frame C (`OpenCV` axes: x
//! right, y down, z forward), and at `p_W = world_from_camera · p_C` in the world. robosuite
//! writes depth normalised to [0, 1] by its near and far planes; metric depth is then
//! `z = near / (1 − d (1 − near / far))`. Images stored upside down (LIBERO's, robosuite's
//! OpenGL convention) are flipped first. Pixels without a depth inside (0, far) are dropped.

use nalgebra::{Matrix3, Matrix4, Point3, Vector3};

use crate::error::ConfigError;

/// How the depth image encodes distance.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum DepthEncoding {
    /// Metres along the optical axis.
    Metric,
    /// robosuite's: 0 … 1 between the near and far planes (m).
    Normalized {
        /// Near plane (m).
        near_m: f64,
        /// Far plane (m).
        far_m: f64,
    },
}

/// A camera given by the user: which observation key, its pinhole and its pose.
#[derive(Debug, Clone, PartialEq)]
pub struct CameraSpec {
    /// The observation key prefix: `agentview` reads `agentview_depth` and `agentview_image` /
    /// `agentview_rgb`.
    pub name: String,
    /// K.
    pub intrinsics: Matrix3<f64>,
    /// `world_from_camera`, `OpenCV` axes.
    pub world_from_camera: Matrix4<f64>,
    /// The depth encoding.
    pub depth: DepthEncoding,
    /// Whether the images are stored upside down; `None`: the format's own convention.
    pub flip_vertical: Option<bool>,
}

impl CameraSpec {
    /// A camera from `fx, fy, cx, cy`, a row-major `world_from_camera` and the depth encoding,
    /// checked: positive focal lengths, a rigid pose, near < far.
    pub fn new(
        name: &str,
        pinhole: [f64; 4],
        world_from_camera: [f64; 16],
        depth: DepthEncoding,
        flip_vertical: Option<bool>,
    ) -> Result<Self, ConfigError> {
        let [fx, fy, cx, cy] = pinhole;
        ConfigError::check(
            "intrinsics",
            format!("{pinhole:?}"),
            fx > 0.0 && fy > 0.0 && pinhole.iter().all(|v| v.is_finite()),
            "fx,fy,cx,cy with positive, finite focal lengths",
        )?;
        let pose = Matrix4::from_row_slice(&world_from_camera);
        let rotation = pose.fixed_view::<3, 3>(0, 0).into_owned();
        let rigid = world_from_camera.iter().all(|v| v.is_finite())
            && (rotation.transpose() * rotation - Matrix3::identity())
                .abs()
                .max()
                < 1e-3
            && rotation.determinant() > 0.0
            && pose.row(3).iter().copied().eq([0.0, 0.0, 0.0, 1.0]);
        ConfigError::check(
            "extrinsics",
            format!("{world_from_camera:?}"),
            rigid,
            "16 numbers, row-major, of a rigid world_from_camera (bottom row 0,0,0,1)",
        )?;
        if let DepthEncoding::Normalized { near_m, far_m } = depth {
            ConfigError::check(
                "depth",
                format!("normalized:{near_m},{far_m}"),
                near_m > 0.0 && far_m > near_m && far_m.is_finite(),
                "normalized:NEAR,FAR with 0 < NEAR < FAR (m)",
            )?;
        }
        ConfigError::check(
            "camera",
            name,
            !name.is_empty(),
            "an observation key prefix",
        )?;
        Ok(Self {
            name: name.to_owned(),
            intrinsics: Matrix3::new(fx, 0.0, cx, 0.0, fy, cy, 0.0, 0.0, 1.0),
            world_from_camera: pose,
            depth,
            flip_vertical,
        })
    }

    /// Metric depth of a stored value, `None` when the pixel has none.
    fn metric(&self, value: f64) -> Option<f64> {
        let z = match self.depth {
            DepthEncoding::Metric => value,
            DepthEncoding::Normalized { near_m, far_m } => {
                near_m / (1.0 - value * (1.0 - near_m / far_m))
            }
        };
        let far = match self.depth {
            DepthEncoding::Metric => f64::INFINITY,
            DepthEncoding::Normalized { far_m, .. } => far_m,
        };
        (z.is_finite() && z > 0.0 && z < far * (1.0 - 1e-9)).then_some(z)
    }

    /// The points (world frame) and colours of one depth image of `height` × `width` (and its
    /// RGB image, when given), in row-major pixel order of the upright image.
    #[must_use]
    #[allow(clippy::cast_possible_truncation, clippy::cast_precision_loss)]
    pub fn back_project(
        &self,
        depth: &[f64],
        rgb: Option<&[u8]>,
        (height, width): (usize, usize),
        flip: bool,
    ) -> FrameCloud {
        let (fx, fy) = (self.intrinsics[(0, 0)], self.intrinsics[(1, 1)]);
        let (cx, cy) = (self.intrinsics[(0, 2)], self.intrinsics[(1, 2)]);
        let mut points = Vec::with_capacity(height * width);
        let mut colors = Vec::with_capacity(height * width);
        for v in 0..height {
            let stored_row = if flip { height - 1 - v } else { v };
            for u in 0..width {
                let i = stored_row * width + u;
                let Some(z) = depth.get(i).and_then(|&d| self.metric(d)) else {
                    continue;
                };
                let camera = Point3::new(
                    z * (u as f64 + 0.5 - cx) / fx,
                    z * (v as f64 + 0.5 - cy) / fy,
                    z,
                );
                let world = self.world_from_camera.transform_point(&camera);
                points.push([world.x as f32, world.y as f32, world.z as f32]);
                let color = rgb
                    .and_then(|c| c.get(3 * i..3 * i + 3))
                    .map_or([128; 3], |c| [c[0], c[1], c[2]]);
                colors.push(color);
            }
        }
        (points, colors)
    }

    /// The camera's position in the world (m).
    #[must_use]
    pub fn position_m(&self) -> Vector3<f64> {
        self.world_from_camera.fixed_view::<3, 1>(0, 3).into_owned()
    }
}

/// One frame's points (world frame) and their colours.
pub type FrameCloud = (Vec<[f32; 3]>, Vec<[u8; 3]>);

/// Keep `keep` of each frame's points, picked evenly along them (every frame must keep the
/// same number: N is fixed); the points and colours of all frames, frame-major.
#[must_use]
pub fn even_subsets(frames: Vec<FrameCloud>, keep: usize) -> FrameCloud {
    let mut points = Vec::with_capacity(frames.len() * keep);
    let mut colors = Vec::with_capacity(frames.len() * keep);
    for (p, c) in frames {
        for k in 0..keep {
            let i = k * p.len() / keep.max(1);
            points.push(p[i]);
            colors.push(c[i]);
        }
    }
    (points, colors)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pixels_land_where_the_pinhole_and_pose_put_them_and_out_of_range_ones_drop() {
        // A camera 1 m above the table looking straight down: x_C = x_W, y_C = −y_W, z_C = −z_W.
        let pose = [
            1.0, 0.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, 0.0, -1.0, 1.0, 0.0, 0.0, 0.0, 1.0,
        ];
        let (near_m, far_m) = (0.1, 3.0);
        let camera = CameraSpec::new(
            "top",
            [100.0, 100.0, 2.0, 1.5],
            pose,
            DepthEncoding::Normalized { near_m, far_m },
            None,
        )
        .unwrap();
        // Depth 1 m everywhere (the table plane z = 0), one pixel at the far plane.
        let d = (1.0 - near_m / 1.0) / (1.0 - near_m / far_m);
        let mut depth = vec![d; 12];
        depth[5] = 1.0;
        let rgb: Vec<u8> = (0..36).collect();
        let (points, colors) = camera.back_project(&depth, Some(&rgb), (3, 4), false);
        assert_eq!(points.len(), 11);
        for p in &points {
            assert!(p[2].abs() < 1e-6, "{p:?}");
        }
        // Pixel (u 0, v 0): x = (0.5 − 2) / 100, y = −(0.5 − 1.5) / 100.
        assert!((points[0][0] + 0.015).abs() < 1e-6 && (points[0][1] - 0.01).abs() < 1e-6);
        assert_eq!(colors[0], [0, 1, 2]);
        // Flipped: the first upright row is the last stored one.
        let (_, flipped) = camera.back_project(&depth, Some(&rgb), (3, 4), true);
        assert_eq!(flipped[0], [24, 25, 26]);
        assert!(
            CameraSpec::new(
                "top",
                [0.0, 1.0, 0.0, 0.0],
                pose,
                DepthEncoding::Metric,
                None
            )
            .is_err()
        );
        let mut skew = pose;
        skew[0] = 2.0;
        assert!(
            CameraSpec::new(
                "top",
                [1.0, 1.0, 0.0, 0.0],
                skew,
                DepthEncoding::Metric,
                None
            )
            .is_err()
        );
    }
}
