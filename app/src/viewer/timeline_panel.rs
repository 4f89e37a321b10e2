//! The timeline: play/pause at the recorded rate, single steps, speed, the frame slider with
//! the gripper events marked under it and the DES stages as a strip above it, the time, and
//! the keys (Space play/pause, Left/Right step).

use umr_core::des::Stage;
use umr_core::episode::gripper::GripperEventKind;

use super::des_panel::stage_color;
use super::state::ViewerState;

/// Colour of a close event.
const CLOSE_COLOR: egui::Color32 = egui::Color32::from_rgb(255, 120, 60);
/// Colour of an open event.
const OPEN_COLOR: egui::Color32 = egui::Color32::from_rgb(80, 200, 255);
/// The slider's track is this much shorter than its rectangle (its value text).
const SLIDER_TEXT_WIDTH: f32 = 60.0;

/// The timeline (it keeps no state of its own: the frame and playback are the viewer's).
#[derive(Debug, Clone, Copy, Default)]
pub struct TimelinePanel;

impl TimelinePanel {
    /// The timeline's keys, unless a text field has the focus.
    pub fn keys(self, state: &mut ViewerState, ctx: &egui::Context) {
        if ctx.memory(|m| m.focused().is_some()) {
            return;
        }
        let (space, left, right) = ctx.input(|i| {
            (
                i.key_pressed(egui::Key::Space),
                i.key_pressed(egui::Key::ArrowLeft),
                i.key_pressed(egui::Key::ArrowRight),
            )
        });
        if space {
            state.set_playing(!state.playing());
        }
        if left {
            state.step(-1);
        }
        if right {
            state.step(1);
        }
    }

    /// Draw the timeline with `stages` marked (DES; empty without an analysis).
    pub fn ui(self, state: &mut ViewerState, stages: &[Stage], ui: &mut egui::Ui) {
        let frames = state.frames();
        ui.horizontal(|ui| {
            if ui
                .button(if state.playing() { "Pause" } else { "Play" })
                .clicked()
            {
                state.set_playing(!state.playing());
            }
            if ui
                .button("<")
                .on_hover_text("previous frame (Left)")
                .clicked()
            {
                state.step(-1);
            }
            if ui.button(">").on_hover_text("next frame (Right)").clicked() {
                state.step(1);
            }
            let mut speed = state.speed();
            if ui
                .add(
                    egui::Slider::new(&mut speed, 0.1..=4.0)
                        .logarithmic(true)
                        .text("speed"),
                )
                .changed()
            {
                state.set_speed(speed);
            }
            let mut frame = state.frame();
            let slider = ui.add_enabled(
                frames > 0,
                egui::Slider::new(&mut frame, 0..=frames.saturating_sub(1)).text("frame"),
            );
            if slider.changed() {
                state.set_frame(frame);
            }
            if frames > 1 {
                Self::marks(state, stages, ui, slider.rect);
            }
            if let Some(e) = state.episode() {
                ui.label(format!("t = {:.2} s", e.timestamps_s()[state.frame()]));
            }
        });
        ui.horizontal(|ui| {
            let events: Vec<String> = state
                .events()
                .iter()
                .map(|e| format!("{} @ {}", e.kind.name(), e.frame))
                .collect();
            ui.small(format!(
                "gripper events: {}   keys: Space play/pause, Left/Right step",
                if events.is_empty() {
                    "none".into()
                } else {
                    events.join(", ")
                }
            ));
        });
    }

    /// Gripper events under the slider, DES stages as a strip above it.
    fn marks(state: &ViewerState, stages: &[Stage], ui: &egui::Ui, rect: egui::Rect) {
        let frames = state.frames();
        let width = (rect.width() - SLIDER_TEXT_WIDTH).max(1.0);
        let x = |t: usize| rect.left() + width * t.min(frames - 1) as f32 / (frames - 1) as f32;
        for stage in stages {
            ui.painter().line_segment(
                [
                    egui::pos2(x(stage.start), rect.top() + 1.0),
                    egui::pos2(x(stage.end), rect.top() + 1.0),
                ],
                (3.0, stage_color(stage.kind)),
            );
        }
        for event in state.events() {
            let color = match event.kind {
                GripperEventKind::Close => CLOSE_COLOR,
                GripperEventKind::Open => OPEN_COLOR,
            };
            ui.painter().line_segment(
                [
                    egui::pos2(x(event.frame), rect.bottom() - 3.0),
                    egui::pos2(x(event.frame), rect.bottom() + 3.0),
                ],
                (3.0, color),
            );
        }
    }
}
