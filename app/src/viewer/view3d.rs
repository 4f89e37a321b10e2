//! The 3D view inside egui: the scene is rendered with wgpu into the view's own colour + depth
//! target (MSAA where the adapter allows), then shown as an egui image — egui's own pass has no
//! depth buffer. The episode's clouds are uploaded once; changing frame only moves a buffer
//! offset and rebuilds the small overlay.

use egui_wgpu::RenderState;

use super::state::ViewerState;
use crate::render::camera::{ego_clip_from_world, recording_clip_from_world};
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
    uploaded_cloud: Option<u64>,
    uploaded_overlay: Option<u64>,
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
            uploaded_cloud: None,
            uploaded_overlay: None,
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
        let (Some(episode), Some(chunk)) = (state.episode(), state.chunk()) else {
            return Ok(None);
        };
        let device = &render_state.device;
        let max_px = device.limits().max_texture_dimension_2d.max(1);
        let size = [size[0].clamp(1, max_px), size[1].clamp(1, max_px)];
        if self.uploaded_cloud != Some(state.cloud_revision()) {
            // Marked first: a cloud too large for the device is reported once, not every frame.
            self.uploaded_cloud = Some(state.cloud_revision());
            self.renderer.upload_cloud(
                device,
                &cloud_instances(
                    episode,
                    state.color_mode(),
                    state.layer_coloring(),
                    0..episode.frames(),
                ),
                episode.points_per_frame(),
            )?;
        }
        if self.uploaded_overlay != Some(state.overlay_revision()) {
            let options = OverlayOptions {
                ghost_ks: state.ghost_ks().to_vec(),
                foreground_radius_m: state.foreground_radius_m(),
                grid: true,
            };
            self.renderer.set_overlay(
                device,
                &overlay_with_extras(
                    episode,
                    chunk,
                    &options,
                    &OverlayExtras {
                        reference: state.reference().map(AsRef::as_ref),
                        gizmo: state.gizmo(),
                        policy: state.policy_overlay(),
                        robot: state.robot_overlay(),
                    },
                ),
            );
            self.uploaded_overlay = Some(state.overlay_revision());
        }
        let clip_from_world = view_clip_from_world(state, size);
        self.renderer.prepare(
            &render_state.queue,
            &Globals::new(&clip_from_world, size[0], size[1], state.point_size_px()),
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
            .record(&mut encoder, &self.renderer, state.frame(), background());
        render_state.queue.submit([encoder.finish()]);
        Ok(Some(texture_id))
    }
}

/// `clip_from_world` of the viewer's current camera for a target of `size` pixels.
#[must_use]
pub fn view_clip_from_world(state: &ViewerState, size: [u32; 2]) -> nalgebra::Matrix4<f64> {
    let recording = state
        .episode()
        .and_then(|e| e.camera_extrinsics().zip(e.camera_intrinsics()));
    match (
        state.view(),
        state.chunk(),
        state.recording_camera(),
        recording,
    ) {
        (ViewFrame::Ego, Some(chunk), ..) => {
            ego_clip_from_world(&chunk.world_from_ee, size[0], size[1])
        }
        (ViewFrame::World, _, true, Some((e, k))) => {
            recording_clip_from_world(e, k, size[0], size[1])
        }
        _ => state.camera().clip_from_world(size[0], size[1]),
    }
}
