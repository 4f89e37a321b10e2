//! The control panel: what the open episode is, the frame switch (W or `E_t`), the point
//! colouring (RGB, height, a layer with its score threshold), the cameras, the splat size, and
//! the World Flow / Ego Trajectory settings with the conjugation check of the current chunk.

use umr_core::episode::LayerKind;

use super::state::ViewerState;
use crate::render::offscreen::ViewFrame;
use crate::render::scene::{ColorMode, coloring_layer};

/// Colour of a conjugation residual within tolerance.
const RESIDUAL_OK: egui::Color32 = egui::Color32::from_rgb(120, 220, 120);
/// Colour of a conjugation residual above tolerance.
const RESIDUAL_BAD: egui::Color32 = egui::Color32::from_rgb(255, 90, 90);
/// Ghost offsets offered (those up to the horizon are shown).
const GHOST_CHOICES: [usize; 7] = [1, 8, 16, 24, 32, 48, 64];
/// Largest horizon the slider offers.
const MAX_HORIZON: usize = 64;

/// The control panel (it keeps no state of its own: everything it edits is the viewer's).
#[derive(Debug, Clone, Copy, Default)]
pub struct ControlsPanel;

impl ControlsPanel {
    /// Draw the panel.
    pub fn ui(self, state: &mut ViewerState, ui: &mut egui::Ui) {
        Self::episode_ui(state, ui);
        ui.separator();
        ui.heading("View");
        let mut ego = state.view() == ViewFrame::Ego;
        if ui
            .checkbox(&mut ego, "Ego frame E_t (else world W)")
            .changed()
        {
            state.toggle_view();
        }
        ui.horizontal(|ui| {
            ui.label("Colour");
            let mut mode = state.color_mode();
            ui.selectable_value(&mut mode, ColorMode::Rgb, "RGB");
            ui.selectable_value(&mut mode, ColorMode::Height, "Height");
            ui.selectable_value(&mut mode, ColorMode::Layer, "Layer");
            state.set_color_mode(mode);
        });
        Self::layer_coloring_ui(state, ui);
        Self::camera_buttons_ui(state, ui);
        let mut size = state.point_size_px();
        if ui
            .add(egui::Slider::new(&mut size, 1.0..=12.0).text("point size px"))
            .changed()
        {
            state.set_point_size_px(size);
        }
        ui.separator();
        Self::umr_ui(state, ui);
    }

    fn episode_ui(state: &ViewerState, ui: &mut egui::Ui) {
        ui.heading("Episode");
        match state.episode() {
            Some(e) => {
                ui.label(state.source());
                ui.label(format!(
                    "{} frames x {} points",
                    e.frames(),
                    e.points_per_frame()
                ));
                if let Some(text) = e.instruction() {
                    ui.label(format!("\"{text}\""));
                }
            }
            None => {
                ui.label("No episode open.");
            }
        }
    }

    fn layer_coloring_ui(state: &mut ViewerState, ui: &mut egui::Ui) {
        let Some(episode) = state.episode().cloned() else {
            return;
        };
        if state.color_mode() != ColorMode::Layer {
            return;
        }
        let names: Vec<String> = episode
            .layers()
            .iter()
            .filter(|l| l.kind() == LayerKind::Point)
            .map(|l| l.name.clone())
            .collect();
        let mut coloring = state.layer_coloring().clone();
        let current = coloring_layer(&episode, &coloring).map(|l| l.name.clone());
        egui::ComboBox::from_label("layer")
            .selected_text(current.clone().unwrap_or_else(|| "none".into()))
            .show_ui(ui, |ui| {
                for name in names {
                    if ui
                        .selectable_label(current.as_deref() == Some(name.as_str()), &name)
                        .clicked()
                    {
                        coloring.name = Some(name);
                    }
                }
            });
        ui.add(egui::Slider::new(&mut coloring.threshold, 0.0..=1.0).text("score threshold"));
        state.set_layer_coloring(coloring);
    }

    fn camera_buttons_ui(state: &mut ViewerState, ui: &mut egui::Ui) {
        ui.horizontal(|ui| {
            if ui.button("Frame scene").clicked() {
                state.frame_scene();
            }
            if ui
                .add_enabled(
                    state.has_recording_camera(),
                    egui::Button::new("Recording camera"),
                )
                .clicked()
            {
                state.set_recording_camera(true);
            }
            if ui.button("Reset").clicked() {
                state.frame_scene();
            }
        });
    }

    fn umr_ui(state: &mut ViewerState, ui: &mut egui::Ui) {
        ui.heading("World Flow vs Ego Trajectory");
        let mut h = state.horizon();
        if ui
            .add(egui::Slider::new(&mut h, 1..=MAX_HORIZON).text("horizon H"))
            .changed()
        {
            state.set_horizon(h);
        }
        let mut radius = state.foreground_radius_m();
        if ui
            .add(egui::Slider::new(&mut radius, 0.01..=0.5).text("foreground radius m"))
            .changed()
        {
            state.set_foreground_radius_m(radius);
        }
        ui.horizontal(|ui| {
            ui.label("ghosts at k =");
            for k in GHOST_CHOICES {
                if k > state.horizon() {
                    continue;
                }
                let mut on = state.ghost_ks().contains(&k);
                if ui.checkbox(&mut on, k.to_string()).changed() {
                    state.set_ghost(k, on);
                }
            }
        });
        if let Some(chunk) = state.chunk() {
            let r = chunk.conjugation_residual;
            let color = if state.residual_exceeds_tolerance() {
                RESIDUAL_BAD
            } else {
                RESIDUAL_OK
            };
            ui.colored_label(
                color,
                format!(
                    "conjugation residual |C^-1 dW C - E|: {:.2e} m, {:.2e} rad",
                    r.translation_m, r.rotation_rad
                ),
            );
            let c = chunk.world_from_ee.translation.vector;
            ui.label(format!(
                "C translation [{:.3}, {:.3}, {:.3}] m",
                c.x, c.y, c.z
            ));
            if let Some(last) = chunk.ego_trajectory.last() {
                let t = last.translation.vector;
                ui.label(format!(
                    "E_t T_(t+H) [{:+.3}, {:+.3}, {:+.3}] m",
                    t.x, t.y, t.z
                ));
            }
        }
    }
}
