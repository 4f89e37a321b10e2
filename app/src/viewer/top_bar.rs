//! The top bar: open a file (natively by path, with the file dialog or from the recent files;
//! in the browser through the page's file picker), and the error panel, which keeps the open
//! episode and shows the last error until it is dismissed.

#[cfg(not(target_arch = "wasm32"))]
use std::path::PathBuf;

use super::state::ViewerState;

/// Fill of the error panel.
const ERROR_FILL: egui::Color32 = egui::Color32::from_rgb(80, 20, 20);
/// Text of the error panel.
const ERROR_TEXT: egui::Color32 = egui::Color32::from_rgb(255, 160, 160);

/// The top bar's state.
#[derive(Debug, Clone, Default)]
pub struct TopBar {
    // The path field exists natively only; the browser has no file paths.
    #[cfg_attr(target_arch = "wasm32", allow(dead_code))]
    path_input: String,
    pick_file_requested: bool,
}

impl TopBar {
    /// A top bar whose path field shows `source`.
    #[must_use]
    pub fn new(source: &str) -> Self {
        Self {
            path_input: source.to_string(),
            pick_file_requested: false,
        }
    }

    /// Whether the user asked to pick a file since the last call (the browser's "Open file..."
    /// button; the page then opens its file picker).
    pub fn take_pick_file_request(&mut self) -> bool {
        std::mem::take(&mut self.pick_file_requested)
    }

    /// Draw the bar and the error panel.
    pub fn ui(&mut self, state: &mut ViewerState, ui: &mut egui::Ui) {
        ui.horizontal(|ui| {
            ui.strong("UMR Studio");
            ui.separator();
            #[cfg(not(target_arch = "wasm32"))]
            self.path_ui(state, ui);
            #[cfg(target_arch = "wasm32")]
            if ui.button("Open file...").clicked() {
                self.pick_file_requested = true;
            }
            ui.label("or drop a file here");
        });
        if let Some(error) = state.error().map(str::to_string) {
            egui::Frame::new()
                .fill(ERROR_FILL)
                .inner_margin(6.0)
                .show(ui, |ui| {
                    ui.horizontal(|ui| {
                        ui.colored_label(ERROR_TEXT, format!("Error: {error}"));
                        if ui.button("Dismiss").clicked() {
                            state.dismiss_error();
                        }
                    });
                });
        }
    }

    /// The path field, Open, Browse... and the recent files (native: files have paths).
    #[cfg(not(target_arch = "wasm32"))]
    fn path_ui(&mut self, state: &mut ViewerState, ui: &mut egui::Ui) {
        let field = ui.add(
            egui::TextEdit::singleline(&mut self.path_input)
                .hint_text("episode .npz, or a dataset (.zarr directory or .zip)")
                .desired_width(360.0),
        );
        let enter = field.lost_focus() && ui.input(|i| i.key_pressed(egui::Key::Enter));
        if ui.button("Open").clicked() || enter {
            let path = PathBuf::from(self.path_input.trim());
            state.open_path(&path);
        }
        if ui.button("Browse...").clicked()
            && let Some(path) = rfd::FileDialog::new()
                .add_filter("UMR episode or dataset", &["npz", "zip"])
                .pick_file()
        {
            self.path_input = path.display().to_string();
            state.open_path(&path);
        }
        ui.menu_button("Recent", |ui| {
            if state.recent().is_empty() {
                ui.label("none yet");
            }
            for recent in state.recent().to_vec() {
                if ui.button(&recent).clicked() {
                    self.path_input.clone_from(&recent);
                    state.open_path(&PathBuf::from(&recent));
                    ui.close();
                }
            }
        });
    }
}
