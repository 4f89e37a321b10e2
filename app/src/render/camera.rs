//! Cameras of the 3D view, as `clip_from_world` matrices for wgpu's clip space
//! (x right, y up, depth in [0, 1]).
//!
//! * Orbit: a look-at camera around a target (`view_from_world`), perspective projection.
//! * Recording: the demonstration's own camera, `camera_from_world = (world_from_camera)⁻¹`
//!   with `OpenCV` axes (x right, y down, z forward) and pinhole K scaled to the output size:
//!
//! ```text
//!   u = fx x/z + cx,  v = fy y/z + cy            (pixel centres at integers)
//!   x_ndc = 2 (u + ½) / W − 1,  y_ndc = 1 − 2 (v + ½) / H
//! ```
//!
//!   The recorded image size is taken as `(2 cx, 2 cy)` (principal point at the centre); K is
//!   scaled uniformly to fit the output and centred.
//! * Ego: a camera fixed in the current end-effector frame `E_t`, behind and above the gripper,
//!   so that `clip_from_world = clip_from_camera · camera_from_ee · ee_from_world`.

use nalgebra::{Isometry3, Matrix3, Matrix4, Perspective3, Point3, Vector3};

/// Near and far planes (m).
pub const NEAR_M: f64 = 0.01;
/// Far plane (m).
pub const FAR_M: f64 = 100.0;

/// Map OpenGL depth [-1, 1] to wgpu's [0, 1].
fn gl_to_wgpu_depth() -> Matrix4<f64> {
    Matrix4::new(
        1.0, 0.0, 0.0, 0.0, //
        0.0, 1.0, 0.0, 0.0, //
        0.0, 0.0, 0.5, 0.5, //
        0.0, 0.0, 0.0, 1.0,
    )
}

/// An orbit camera: yaw about world z, pitch above the horizontal plane.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OrbitCamera {
    /// The point looked at (world, m).
    pub target: Point3<f64>,
    /// Distance from target to eye (m).
    pub distance_m: f64,
    /// Rotation about world z (rad).
    pub yaw_rad: f64,
    /// Elevation (rad), kept within ±89°.
    pub pitch_rad: f64,
    /// Vertical field of view (rad).
    pub fov_y_rad: f64,
}

impl OrbitCamera {
    /// A camera that frames an axis-aligned box.
    #[must_use]
    pub fn framing(min: [f32; 3], max: [f32; 3]) -> Self {
        let lo = Vector3::new(f64::from(min[0]), f64::from(min[1]), f64::from(min[2]));
        let hi = Vector3::new(f64::from(max[0]), f64::from(max[1]), f64::from(max[2]));
        let radius = ((hi - lo).norm() * 0.5).max(0.05);
        let fov_y_rad = 50f64.to_radians();
        Self {
            target: Point3::from((lo + hi) * 0.5),
            distance_m: radius / (fov_y_rad * 0.5).sin() * 1.1,
            yaw_rad: 200f64.to_radians(),
            pitch_rad: 35f64.to_radians(),
            fov_y_rad,
        }
    }

    /// The eye position in the world.
    #[must_use]
    pub fn eye(&self) -> Point3<f64> {
        let (sy, cy) = self.yaw_rad.sin_cos();
        let (sp, cp) = self.pitch_rad.sin_cos();
        self.target + Vector3::new(cp * cy, cp * sy, sp) * self.distance_m
    }

    /// `clip_from_world` for an image of `width × height` pixels.
    #[must_use]
    pub fn clip_from_world(&self, width: u32, height: u32) -> Matrix4<f64> {
        let view_from_world = Isometry3::look_at_rh(&self.eye(), &self.target, &Vector3::z());
        let aspect = f64::from(width.max(1)) / f64::from(height.max(1));
        let projection = Perspective3::new(aspect, self.fov_y_rad, NEAR_M, FAR_M);
        gl_to_wgpu_depth() * projection.as_matrix() * view_from_world.to_homogeneous()
    }

    /// Orbit by a mouse drag (rad).
    pub fn rotate(&mut self, yaw_rad: f64, pitch_rad: f64) {
        self.yaw_rad += yaw_rad;
        self.pitch_rad =
            (self.pitch_rad + pitch_rad).clamp(-89f64.to_radians(), 89f64.to_radians());
    }

    /// Zoom by a factor (> 1 moves away).
    pub fn zoom(&mut self, factor: f64) {
        self.distance_m = (self.distance_m * factor).clamp(0.02, 50.0);
    }

    /// Pan by a drag of `(right, up)` screen units: the target moves in the view plane by a
    /// distance proportional to the camera's distance (`PAN_PER_UNIT` of it per unit).
    pub fn pan(&mut self, right: f64, up: f64) {
        const PAN_PER_UNIT: f64 = 0.002;
        let forward = (self.target - self.eye()).normalize();
        let right_axis = forward.cross(&Vector3::z()).normalize();
        let up_axis = right_axis.cross(&forward);
        let scale = self.distance_m * PAN_PER_UNIT;
        self.target += (-right_axis * right + up_axis * up) * scale;
    }
}

impl Default for OrbitCamera {
    /// A camera framing the unit cube around the origin.
    fn default() -> Self {
        Self::framing([-0.5; 3], [0.5; 3])
    }
}

/// `clip_from_camera` for an `OpenCV` pinhole camera (x right, y down, z forward).
#[must_use]
pub fn clip_from_opencv_camera(k: &Matrix3<f64>, width: u32, height: u32) -> Matrix4<f64> {
    let (w, h) = (f64::from(width.max(1)), f64::from(height.max(1)));
    // Scale K from the recorded size (2 cx, 2 cy) to fit the output, keeping square pixels, and
    // centre it (letterbox) when the aspect ratios differ.
    let (w0, h0) = ((2.0 * k[(0, 2)]).max(1.0), (2.0 * k[(1, 2)]).max(1.0));
    let s = (w / w0).min(h / h0);
    let (fx, fy) = (k[(0, 0)] * s, k[(1, 1)] * s);
    // Pixel centres sit at integers, so edges are at −½: scale about the image corner.
    let (cx, cy) = (
        s * (k[(0, 2)] + 0.5) - 0.5 + 0.5 * (w - w0 * s),
        s * (k[(1, 2)] + 0.5) - 0.5 + 0.5 * (h - h0 * s),
    );
    let a = FAR_M / (FAR_M - NEAR_M);
    Matrix4::new(
        2.0 * fx / w,
        0.0,
        2.0 * (cx + 0.5) / w - 1.0,
        0.0, //
        0.0,
        -2.0 * fy / h,
        1.0 - 2.0 * (cy + 0.5) / h,
        0.0, //
        0.0,
        0.0,
        a,
        -a * NEAR_M, //
        0.0,
        0.0,
        1.0,
        0.0,
    )
}

/// `clip_from_world` of the recording camera.
#[must_use]
pub fn recording_clip_from_world(
    world_from_camera: &Matrix4<f64>,
    k: &Matrix3<f64>,
    width: u32,
    height: u32,
) -> Matrix4<f64> {
    let camera_from_world = world_from_camera
        .try_inverse()
        .unwrap_or_else(Matrix4::identity);
    clip_from_opencv_camera(k, width, height) * camera_from_world
}

/// `clip_from_world` of the ego camera: fixed in `E_t`, behind and above the gripper.
#[must_use]
pub fn ego_clip_from_world(
    world_from_ee: &Isometry3<f64>,
    width: u32,
    height: u32,
) -> Matrix4<f64> {
    // In E_t, z is the approach direction (out of the gripper); "above" is −z.
    let eye_in_ee = Point3::new(-0.35, 0.0, -0.45);
    let target_in_ee = Point3::new(0.0, 0.0, 0.08);
    let camera_from_ee = Isometry3::look_at_rh(&eye_in_ee, &target_in_ee, &-Vector3::z());
    let aspect = f64::from(width.max(1)) / f64::from(height.max(1));
    let projection = Perspective3::new(aspect, 55f64.to_radians(), NEAR_M, FAR_M);
    gl_to_wgpu_depth()
        * projection.as_matrix()
        * (camera_from_ee * world_from_ee.inverse()).to_homogeneous()
}

/// Project a world point to pixel coordinates (column, row) with `clip_from_world`; `None`
/// behind the camera.
#[must_use]
pub fn project_to_pixel(
    clip_from_world: &Matrix4<f64>,
    p: &Point3<f64>,
    width: u32,
    height: u32,
) -> Option<(f64, f64)> {
    let clip = clip_from_world * p.to_homogeneous();
    if clip.w <= 1e-9 {
        return None;
    }
    let (x, y) = (clip.x / clip.w, clip.y / clip.w);
    Some((
        (x + 1.0) * 0.5 * f64::from(width) - 0.5,
        (1.0 - y) * 0.5 * f64::from(height) - 0.5,
    ))
}

/// The world ray `(origin, unit direction)` through pixel `(column, row)`: the inverse of
/// [`project_to_pixel`] (depth 0 to 1 of the clip space); `None` for a singular matrix.
#[must_use]
pub fn pixel_ray(
    clip_from_world: &Matrix4<f64>,
    pixel: (f64, f64),
    width: u32,
    height: u32,
) -> Option<(Point3<f64>, Vector3<f64>)> {
    let world_from_clip = clip_from_world.try_inverse()?;
    let x = (pixel.0 + 0.5) / f64::from(width.max(1)) * 2.0 - 1.0;
    let y = 1.0 - (pixel.1 + 0.5) / f64::from(height.max(1)) * 2.0;
    let at = |depth: f64| {
        let h = world_from_clip * nalgebra::Vector4::new(x, y, depth, 1.0);
        (h.w.abs() > 1e-12).then(|| Point3::new(h.x / h.w, h.y / h.w, h.z / h.w))
    };
    let (near, far) = (at(0.0)?, at(1.0)?);
    Some((near, (far - near).try_normalize(1e-12)?))
}

#[cfg(test)]
mod tests {
    use nalgebra::{Matrix3, Matrix4, Point3, Vector3};

    use super::{OrbitCamera, pixel_ray, project_to_pixel, recording_clip_from_world};

    #[test]
    fn the_ray_through_a_projected_pixel_passes_through_the_point() {
        let camera = OrbitCamera::framing([-0.5, -0.4, 0.7], [0.3, 0.4, 1.1]);
        let clip = camera.clip_from_world(640, 480);
        for p in [Point3::new(0.1, 0.2, 0.8), Point3::new(-0.3, 0.1, 1.0)] {
            let pixel = project_to_pixel(&clip, &p, 640, 480).unwrap();
            let (origin, direction) = pixel_ray(&clip, pixel, 640, 480).unwrap();
            let off = (p - origin) - direction * (p - origin).dot(&direction);
            assert!(off.norm() < 1e-6, "{}", off.norm());
        }
    }

    #[test]
    fn recording_camera_projects_like_the_pinhole_model() {
        let k = Matrix3::new(193.0, 0.0, 80.0, 0.0, 190.0, 80.0, 0.0, 0.0, 1.0);
        // world_from_camera: camera at (0.5, 0, 1.3) looking down the world −z.
        let world_from_camera = Matrix4::new(
            1.0, 0.0, 0.0, 0.5, //
            0.0, -1.0, 0.0, 0.0, //
            0.0, 0.0, -1.0, 1.3, //
            0.0, 0.0, 0.0, 1.0,
        );
        let clip = recording_clip_from_world(&world_from_camera, &k, 160, 160);
        for p in [
            Point3::new(0.5, 0.0, 0.8),
            Point3::new(0.6, -0.1, 0.9),
            Point3::new(0.3, 0.2, 0.7),
        ] {
            let cam = world_from_camera.try_inverse().unwrap() * p.to_homogeneous();
            let (u, v) = (193.0 * cam.x / cam.z + 80.0, 190.0 * cam.y / cam.z + 80.0);
            let (c, r) = project_to_pixel(&clip, &p, 160, 160).unwrap();
            assert!(
                (c - u).abs() < 1e-9 && (r - v).abs() < 1e-9,
                "({c}, {r}) vs ({u}, {v})"
            );
            // At twice the size, pixel coordinates scale about the pixel-centre convention.
            let (c2, r2) = project_to_pixel(
                &recording_clip_from_world(&world_from_camera, &k, 320, 320),
                &p,
                320,
                320,
            )
            .unwrap();
            assert!(
                (c2 - (2.0 * (u + 0.5) - 0.5)).abs() < 1e-9
                    && (r2 - (2.0 * (v + 0.5) - 0.5)).abs() < 1e-9
            );
        }
        // Behind the camera there is no pixel.
        assert!(project_to_pixel(&clip, &Point3::new(0.5, 0.0, 2.0), 160, 160).is_none());
    }

    #[test]
    fn orbit_camera_sees_its_target_at_the_centre() {
        let mut camera = OrbitCamera::framing([-1.0, -1.0, 0.0], [1.0, 1.0, 1.0]);
        camera.rotate(0.7, -0.2);
        camera.zoom(1.5);
        let (c, r) =
            project_to_pixel(&camera.clip_from_world(640, 480), &camera.target, 640, 480).unwrap();
        assert!(
            (c - 319.5).abs() < 1e-6 && (r - 239.5).abs() < 1e-6,
            "({c}, {r})"
        );
        // Pitch is clamped short of the pole, so the view never degenerates.
        camera.rotate(0.0, 10.0);
        assert!(camera.pitch_rad < 89.5f64.to_radians());
        let eye = camera.eye();
        assert!(
            (eye - camera.target).norm() > 0.0
                && (eye - camera.target).cross(&Vector3::z()).norm() > 0.0
        );
    }
}
