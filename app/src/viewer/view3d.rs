//! The 3D view inside egui: the scene is rendered with wgpu into the view's own colour + depth
//! target (MSAA where the adapter allows), then shown as an egui image — egui's own pass has no
//! depth buffer. The episode's clouds are uploaded once; changing frame only moves a buffer
//! offset and rebuilds the small overlay.

use egui_wgpu::RenderState;
use nalgebra::Vector3;

use super::state::ViewerState;
use crate::render::camera::recording_clip_from_world;
use crate::render::gpu::{CloudTooLarge, Globals, SceneRenderer, SceneTargets};
use crate::render::offscreen::{COLOR_FORMAT, ViewFrame, background};
use crate::render::scene::{OverlayExtras, OverlayOptions, cloud_instances, overlay_with_extras};

struct Targets {
    scene: SceneTargets,
    texture_id: egui::TextureId,
}

/// GPU resources of the 3D view.
pub struct View3d {
    renderer: SceneRenderer,
    sample_count: u32,
    targets: Option<Targets>,
    uploaded_episode: u64,
    uploaded_overlay: u64,
    uploaded_color_mode: crate::render::scene::ColorMode,
    uploaded_coloring: crate::render::scene::LayerColoring,
    /// Splat diameter (px).
    pub point_size_px: f32,
}

impl View3d {
    /// Create the pipelines on egui's device.
    #[must_use]
    pub fn new(render_state: &RenderState) -> Self {
        let flags = render_state
            .adapter
            .get_texture_format_features(COLOR_FORMAT)
            .flags;
        let sample_count = if flags.sample_count_supported(4) {
            4
        } else {
            1
        };
        Self {
            renderer: SceneRenderer::new(&render_state.device, COLOR_FORMAT, sample_count),
            sample_count,
            targets: None,
            uploaded_episode: u64::MAX,
            uploaded_overlay: u64::MAX,
            uploaded_color_mode: crate::render::scene::ColorMode::Rgb,
            uploaded_coloring: crate::render::scene::LayerColoring::default(),
            point_size_px: 3.0,
        }
    }

    fn ensure_targets(&mut self, render_state: &RenderState, size: [u32; 2]) -> egui::TextureId {
        if let Some(t) = &self.targets
            && t.scene.size == size
        {
            return t.texture_id;
        }
        let device = &render_state.device;
        let scene = SceneTargets::new(
            device,
            COLOR_FORMAT,
            size,
            self.sample_count,
            wgpu::TextureUsages::TEXTURE_BINDING,
        );
        let view = scene
            .color
            .create_view(&wgpu::TextureViewDescriptor::default());
        let mut egui_renderer = render_state.renderer.write();
        let texture_id = match self.targets.take() {
            Some(old) => {
                egui_renderer.update_egui_texture_from_wgpu_texture(
                    device,
                    &view,
                    wgpu::FilterMode::Linear,
                    old.texture_id,
                );
                old.texture_id
            }
            None => egui_renderer.register_native_texture(device, &view, wgpu::FilterMode::Linear),
        };
        self.targets = Some(Targets { scene, texture_id });
        texture_id
    }

    /// Render the current frame into the view's target and return the egui texture to show
    /// (`Ok(None)` when there is nothing to draw). The target is capped at the device's largest
    /// texture (2048 px on some WebGL2 devices) and stretched to the view. An episode too large
    /// for the device is reported once, as an error, and not drawn.
    pub fn render(
        &mut self,
        render_state: &RenderState,
        state: &ViewerState,
        size: [u32; 2],
    ) -> Result<Option<egui::TextureId>, CloudTooLarge> {
        let (Some(episode), Some(chunk)) = (state.episode.as_ref(), state.chunk.as_ref()) else {
            return Ok(None);
        };
        let device = &render_state.device;
        let max_px = device.limits().max_texture_dimension_2d.max(1);
        let size = [size[0].clamp(1, max_px), size[1].clamp(1, max_px)];
        if self.uploaded_episode != state.episode_revision
            || self.uploaded_color_mode != state.color_mode
            || self.uploaded_coloring != state.layer_coloring
        {
            self.uploaded_episode = state.episode_revision;
            self.uploaded_color_mode = state.color_mode;
            self.uploaded_coloring = state.layer_coloring.clone();
            self.renderer.upload_cloud(
                device,
                &cloud_instances(
                    episode,
                    state.color_mode,
                    &state.layer_coloring,
                    0..episode.frames(),
                ),
                episode.points_per_frame(),
            )?;
        }
        if self.uploaded_overlay != state.overlay_revision {
            let options = OverlayOptions {
                ghost_ks: state.ghost_ks.clone(),
                foreground_radius_m: state.foreground_radius_m,
                grid: true,
            };
            self.renderer.set_overlay(
                device,
                &overlay_with_extras(
                    episode,
                    chunk,
                    &options,
                    &OverlayExtras {
                        reference: state.reference.as_deref(),
                        gizmo: state.gizmo.as_ref(),
                    },
                ),
            );
            self.uploaded_overlay = state.overlay_revision;
        }
        let clip_from_world = view_clip_from_world(state, size);
        self.renderer.prepare(
            &render_state.queue,
            &Globals::new(&clip_from_world, size[0], size[1], self.point_size_px),
        );
        let texture_id = self.ensure_targets(render_state, size);
        let Some(targets) = self.targets.as_ref() else {
            return Ok(None);
        };
        let mut encoder = device.create_command_encoder(&wgpu::CommandEncoderDescriptor {
            label: Some("umr view"),
        });
        targets
            .scene
            .record(&mut encoder, &self.renderer, state.frame, background());
        render_state.queue.submit([encoder.finish()]);
        Ok(Some(texture_id))
    }
}

/// `clip_from_world` of the viewer's current camera for a target of `size` pixels.
#[must_use]
pub fn view_clip_from_world(state: &ViewerState, size: [u32; 2]) -> nalgebra::Matrix4<f64> {
    let episode = state.episode.as_ref();
    let recording = episode.and_then(|e| e.camera_extrinsics().zip(e.camera_intrinsics()));
    match (
        state.view,
        state.chunk.as_ref(),
        state.recording_camera,
        recording,
    ) {
        (ViewFrame::Ego, Some(chunk), ..) => {
            crate::render::camera::ego_clip_from_world(&chunk.world_from_ee, size[0], size[1])
        }
        (ViewFrame::World, _, true, Some((e, k))) => {
            recording_clip_from_world(e, k, size[0], size[1])
        }
        _ => state.camera.clip_from_world(size[0], size[1]),
    }
}

/// The point of the current frame nearest to `pointer_px` (within `radius_px`) in a view of
/// `size` pixels: its index and world position.
#[must_use]
pub fn pick_point(
    state: &ViewerState,
    size: [u32; 2],
    pointer_px: [f64; 2],
    radius_px: f64,
) -> Option<(usize, [f32; 3])> {
    let episode = state.episode.as_ref()?;
    let clip = view_clip_from_world(state, size);
    let mut best: Option<(f64, usize)> = None;
    for (i, p) in episode.frame_points(state.frame).iter().enumerate() {
        let world = nalgebra::Point3::new(f64::from(p[0]), f64::from(p[1]), f64::from(p[2]));
        if let Some((c, r)) =
            crate::render::camera::project_to_pixel(&clip, &world, size[0], size[1])
        {
            let d = (c - pointer_px[0]).hypot(r - pointer_px[1]);
            if d <= radius_px && best.is_none_or(|(bd, _)| d < bd) {
                best = Some((d, i));
            }
        }
    }
    best.map(|(_, i)| (i, episode.frame_points(state.frame)[i]))
}

/// Where the ray through `pointer_px` meets the plane through `point` with normal `normal`;
/// `None` when it runs parallel to it or the plane is behind the camera.
#[must_use]
pub fn pointer_on_plane(
    state: &ViewerState,
    size: [u32; 2],
    pointer_px: [f64; 2],
    point: &Vector3<f64>,
    normal: &Vector3<f64>,
) -> Option<Vector3<f64>> {
    let clip = view_clip_from_world(state, size);
    let (origin, direction) =
        crate::render::camera::pixel_ray(&clip, (pointer_px[0], pointer_px[1]), size[0], size[1])?;
    let denominator = normal.dot(&direction);
    if denominator.abs() < 1e-9 {
        return None;
    }
    let s = normal.dot(&(point - origin.coords)) / denominator;
    (s > 0.0).then(|| origin.coords + direction * s)
}

/// The triad nearest to `pointer_px` (within `radius_px`): `k = 0` is the current pose `C`,
/// `k ≥ 1` the Ego Trajectory pose `C · E_t T_{E,t+k}`; returns `k` and the world pose.
#[must_use]
pub fn pick_triad(
    state: &ViewerState,
    size: [u32; 2],
    pointer_px: [f64; 2],
    radius_px: f64,
) -> Option<(usize, nalgebra::Isometry3<f64>)> {
    let chunk = state.chunk.as_ref()?;
    let clip = view_clip_from_world(state, size);
    let c = chunk.world_from_ee;
    let poses = std::iter::once(c).chain(chunk.ego_trajectory.iter().map(|e| c * e));
    let mut best: Option<(f64, usize, nalgebra::Isometry3<f64>)> = None;
    for (k, pose) in poses.enumerate() {
        let origin = pose * nalgebra::Point3::origin();
        if let Some((col, row)) =
            crate::render::camera::project_to_pixel(&clip, &origin, size[0], size[1])
        {
            let d = (col - pointer_px[0]).hypot(row - pointer_px[1]);
            if d <= radius_px && best.as_ref().is_none_or(|(bd, ..)| d < *bd) {
                best = Some((d, k, pose));
            }
        }
    }
    best.map(|(_, k, pose)| (k, pose))
}

/// Keyboard camera control: A/D orbit, W/S tilt, Q/E zoom.
pub fn handle_camera_keys(ctx: &egui::Context, state: &mut ViewerState) {
    let (a, d, w, s, q, e) = ctx.input(|i| {
        (
            i.key_down(egui::Key::A),
            i.key_down(egui::Key::D),
            i.key_down(egui::Key::W),
            i.key_down(egui::Key::S),
            i.key_down(egui::Key::Q),
            i.key_down(egui::Key::E),
        )
    });
    let step = 0.03;
    let yaw = f64::from(u8::from(d)) - f64::from(u8::from(a));
    let pitch = f64::from(u8::from(w)) - f64::from(u8::from(s));
    let zoom = f64::from(u8::from(e)) - f64::from(u8::from(q));
    if yaw != 0.0 || pitch != 0.0 || zoom != 0.0 {
        state.recording_camera = false;
        state.camera.rotate(yaw * step, pitch * step);
        state.camera.zoom((zoom * step).exp());
        ctx.request_repaint();
    }
}

/// Apply mouse input on the 3D view to the orbit camera: drag to orbit, right/middle drag or
/// shift-drag to pan, scroll to zoom.
pub fn handle_camera_input(response: &egui::Response, state: &mut ViewerState) {
    let delta = response.drag_delta();
    let pan = response.dragged_by(egui::PointerButton::Secondary)
        || response.dragged_by(egui::PointerButton::Middle)
        || response.ctx.input(|i| i.modifiers.shift);
    if delta != egui::Vec2::ZERO {
        state.recording_camera = false;
        if pan {
            let camera = &mut state.camera;
            let forward = (camera.target - camera.eye()).normalize();
            let right = forward.cross(&Vector3::z()).normalize();
            let up = right.cross(&forward);
            let scale = camera.distance_m * 0.002;
            camera.target += (-right * f64::from(delta.x) + up * f64::from(delta.y)) * scale;
        } else {
            state
                .camera
                .rotate(-f64::from(delta.x) * 0.01, f64::from(delta.y) * 0.01);
        }
    }
    if response.hovered() {
        let scroll = response.ctx.input(|i| i.smooth_scroll_delta.y);
        if scroll != 0.0 {
            state.recording_camera = false;
            state.camera.zoom((-f64::from(scroll) * 0.002).exp());
        }
    }
}
