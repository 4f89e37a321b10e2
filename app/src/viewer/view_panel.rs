//! The 3D view panel: the scene drawn by [`super::view3d::View3d`] as an egui image, the
//! camera's mouse and key controls (drag to orbit, right- or shift-drag to pan, scroll to zoom;
//! A/D orbit, W/S tilt, Q/E zoom), the hover readout of a point or triad in W and `E_t`, and
//! the DES gizmo's use of the pointer (click an object's point to select it, drag to move it in
//! the table plane, Shift-drag to turn it).

use umr_core::geometry::point_frames::point_f64;

use super::des_panel::DesPanel;
use super::picking::{pick_point, pick_triad, pointer_on_plane};
use super::state::ViewerState;
use super::view3d::View3d;

/// Radius (physical px) within which a point is picked.
const POINT_PICK_PX: f64 = 8.0;
/// Radius (physical px) within which a triad is picked.
const TRIAD_PICK_PX: f64 = 10.0;
/// Orbit per key press frame (rad) and zoom step (log factor).
const KEY_STEP: f64 = 0.03;
/// Orbit per dragged egui point (rad).
const DRAG_ORBIT_RAD: f64 = 0.01;
/// Zoom per scrolled egui point (log factor).
const SCROLL_ZOOM: f64 = 0.002;

/// What the 3D view last drew: which episode (by [`ViewerState::episode_revision`]) and frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RenderedFrame {
    /// The episode revision that was drawn.
    pub episode_revision: u64,
    /// The frame that was drawn.
    pub frame: usize,
}

/// The 3D view panel's state: its GPU resources (made on first use), where it was laid out and
/// what it drew last.
#[derive(Default)]
pub struct ViewPanel {
    view3d: Option<View3d>,
    last_render: Option<RenderedFrame>,
    view_rect: Option<egui::Rect>,
}

impl ViewPanel {
    /// Where the 3D view was laid out in the last frame (egui points: CSS pixels in a browser at
    /// zoom 1).
    #[must_use]
    pub fn view_rect(&self) -> Option<egui::Rect> {
        self.view_rect
    }

    /// What the 3D view drew last (`None` before its first frame or without a GPU).
    #[must_use]
    pub fn last_render(&self) -> Option<RenderedFrame> {
        self.last_render
    }

    /// The camera keys, unless a text field has the focus.
    pub fn keys(&self, state: &mut ViewerState, ctx: &egui::Context) {
        if ctx.memory(|m| m.focused().is_some()) {
            return;
        }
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
        let axis = |plus: bool, minus: bool| f64::from(u8::from(plus)) - f64::from(u8::from(minus));
        let (yaw, pitch, zoom) = (axis(d, a), axis(w, s), axis(e, q));
        if yaw != 0.0 || pitch != 0.0 || zoom != 0.0 {
            let camera = state.orbit_camera_mut();
            camera.rotate(yaw * KEY_STEP, pitch * KEY_STEP);
            camera.zoom((zoom * KEY_STEP).exp());
            ctx.request_repaint();
        }
    }

    /// Draw the view; `render_state` is egui's wgpu state (`None` draws no 3D view, as in UI
    /// tests without a GPU).
    // Sizes are non-negative egui lengths, rounded before the casts.
    #[allow(clippy::cast_sign_loss)]
    pub fn ui(
        &mut self,
        state: &mut ViewerState,
        des: &mut DesPanel,
        ui: &mut egui::Ui,
        render_state: Option<&egui_wgpu::RenderState>,
    ) {
        let size = ui.available_size();
        let (rect, response) = ui.allocate_exact_size(size, egui::Sense::click_and_drag());
        self.view_rect = Some(rect);
        let ppp = ui.ctx().pixels_per_point();
        let px = [
            (rect.width() * ppp).round() as u32,
            (rect.height() * ppp).round() as u32,
        ];
        let to_px = |p: egui::Pos2| {
            let local = (p - rect.min) * ppp;
            [f64::from(local.x), f64::from(local.y)]
        };
        if !gizmo_input(state, des, &response, px, &to_px) {
            camera_input(state, &response);
        }
        if let Some(pointer) = response.hover_pos() {
            hover_readout(state, &response, px, to_px(pointer));
        }
        let Some(render_state) = render_state else {
            ui.painter().text(
                rect.center(),
                egui::Align2::CENTER_CENTER,
                "3D view needs a wgpu device",
                egui::FontId::proportional(16.0),
                egui::Color32::GRAY,
            );
            return;
        };
        let view = self.view3d.get_or_insert_with(|| View3d::new(render_state));
        if px[0] == 0 || px[1] == 0 {
            return;
        }
        match view.render(render_state, state, px) {
            Ok(Some(texture)) => {
                self.last_render = Some(RenderedFrame {
                    episode_revision: state.episode_revision(),
                    frame: state.frame(),
                });
                ui.painter().image(
                    texture,
                    rect,
                    egui::Rect::from_min_max(egui::pos2(0.0, 0.0), egui::pos2(1.0, 1.0)),
                    egui::Color32::WHITE,
                );
            }
            Ok(None) => {}
            Err(error) => state.set_error(format!("{}: {error}", state.source())),
        }
    }
}

/// The DES gizmo's use of the view's input: a click selects the object under the pointer, a
/// primary drag moves it in the table plane (Shift: turns it). Whether the input was taken
/// (then the camera does not move).
fn gizmo_input(
    state: &mut ViewerState,
    des: &mut DesPanel,
    response: &egui::Response,
    px: [u32; 2],
    to_px: &dyn Fn(egui::Pos2) -> [f64; 2],
) -> bool {
    if !des.gizmo_active() {
        return false;
    }
    if response.clicked()
        && let Some(pointer) = response.interact_pointer_pos()
        && let Some((i, _)) = pick_point(state, px, to_px(pointer), POINT_PICK_PX)
    {
        des.pick(state, i);
        return true;
    }
    if !response.dragged_by(egui::PointerButton::Primary) {
        return false;
    }
    let (Some(pointer), Some(centre), Some(normal)) = (
        response.interact_pointer_pos(),
        des.gizmo_centre(),
        des.gizmo_normal(),
    ) else {
        return true;
    };
    let before = pointer - response.drag_delta();
    let from = pointer_on_plane(state, px, to_px(before), &centre, &normal);
    let to = pointer_on_plane(state, px, to_px(pointer), &centre, &normal);
    if let (Some(from), Some(to)) = (from, to) {
        let rotate = response.ctx.input(|i| i.modifiers.shift);
        des.drag(state, &from, &to, rotate);
    }
    true
}

/// Mouse input on the view moves the orbit camera: drag to orbit, right/middle drag or
/// shift-drag to pan, scroll to zoom.
fn camera_input(state: &mut ViewerState, response: &egui::Response) {
    let delta = response.drag_delta();
    let pan = response.dragged_by(egui::PointerButton::Secondary)
        || response.dragged_by(egui::PointerButton::Middle)
        || response.ctx.input(|i| i.modifiers.shift);
    if delta != egui::Vec2::ZERO {
        let camera = state.orbit_camera_mut();
        if pan {
            camera.pan(f64::from(delta.x), f64::from(delta.y));
        } else {
            camera.rotate(
                -f64::from(delta.x) * DRAG_ORBIT_RAD,
                f64::from(delta.y) * DRAG_ORBIT_RAD,
            );
        }
    }
    if response.hovered() {
        let scroll = response.ctx.input(|i| i.smooth_scroll_delta.y);
        if scroll != 0.0 {
            state
                .orbit_camera_mut()
                .zoom((-f64::from(scroll) * SCROLL_ZOOM).exp());
        }
    }
}

/// The coordinates of the triad or point under the pointer, in W and in `E_t`.
fn hover_readout(state: &ViewerState, response: &egui::Response, px: [u32; 2], pointer: [f64; 2]) {
    let Some(chunk) = state.chunk() else { return };
    let ee_from_world = chunk.world_from_ee.inverse();
    if let Some((k, pose)) = pick_triad(state, px, pointer, TRIAD_PICK_PX) {
        let t = pose.translation.vector;
        let in_ee = (ee_from_world * pose).translation.vector;
        let name = if k == 0 {
            "C = W T_(E,t)".to_string()
        } else {
            format!("Ego Trajectory k = {k}")
        };
        response.clone().on_hover_text_at_pointer(format!(
            "{name}\nW:   [{:+.4}, {:+.4}, {:+.4}] m\nE_t: [{:+.4}, {:+.4}, {:+.4}] m",
            t.x, t.y, t.z, in_ee.x, in_ee.y, in_ee.z
        ));
        return;
    }
    if let Some((i, p)) = pick_point(state, px, pointer, POINT_PICK_PX) {
        let world = point_f64(p);
        let in_ee = ee_from_world * world;
        response.clone().on_hover_text_at_pointer(format!(
            "point {i}\nW:   [{:+.4}, {:+.4}, {:+.4}] m\nE_t: [{:+.4}, {:+.4}, {:+.4}] m",
            world.x, world.y, world.z, in_ee.x, in_ee.y, in_ee.z
        ));
    }
}
