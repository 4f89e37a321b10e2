//! The native runner: the viewer in a window (eframe with wgpu), started on a file, which
//! remembers the recent files across sessions ([`super::recent`]). Only the real app writes
//! them; UI tests drive [`super::ViewerApp`] directly.

use std::path::Path;

use umr_core::import::ImportOptions;

use super::app::ViewerApp;
use super::recent;
use super::state::ViewerState;

/// Size of a new window (logical pixels).
const WINDOW_SIZE: [f32; 2] = [1400.0, 900.0];

/// The viewer as an eframe app, with the recent files last saved.
pub struct NativeApp {
    viewer: ViewerApp,
    saved_recent: Vec<String>,
}

impl NativeApp {
    /// An app on `state`, whose recent files count as saved.
    #[must_use]
    pub fn new(state: ViewerState) -> Self {
        let saved_recent = state.recent().to_vec();
        Self {
            viewer: ViewerApp::new(state),
            saved_recent,
        }
    }
}

impl eframe::App for NativeApp {
    fn ui(&mut self, ui: &mut egui::Ui, frame: &mut eframe::Frame) {
        let render_state = frame.wgpu_render_state().cloned();
        self.viewer.show(ui, render_state.as_ref());
        let state = self.viewer.state_mut();
        if state.recent() != self.saved_recent.as_slice() {
            self.saved_recent = state.recent().to_vec();
            if let Err(error) = recent::save(&self.saved_recent) {
                state.set_error(format!("cannot remember recent files: {error}"));
            }
        }
    }
}

/// Open the native viewer window on `state`.
pub fn run_window(state: ViewerState) -> Result<(), eframe::Error> {
    let options = eframe::NativeOptions {
        viewport: egui::ViewportBuilder::default()
            .with_inner_size(WINDOW_SIZE)
            .with_title("UMR Studio"),
        renderer: eframe::Renderer::Wgpu,
        ..eframe::NativeOptions::default()
    };
    eframe::run_native(
        "UMR Studio",
        options,
        Box::new(|_| Ok(Box::new(NativeApp::new(state)))),
    )
}

/// Why the window did not open.
#[derive(Debug, thiserror::Error)]
#[error("cannot open the viewer window: {0}")]
pub struct WindowError(#[from] eframe::Error);

/// Open the viewer on the episode at `path`, with the remembered recent files. A file that
/// does not open is shown in the viewer's error panel; the viewer still starts.
pub fn run(path: &Path) -> Result<(), WindowError> {
    run_with(path, ImportOptions::default())
}

/// [`run`], opening datasets of other formats as `import` says.
pub fn run_with(path: &Path, import: ImportOptions) -> Result<(), WindowError> {
    let mut state = ViewerState::default();
    state.set_import(import);
    state.set_recent(recent::load());
    state.open_path(path);
    Ok(run_window(state)?)
}
