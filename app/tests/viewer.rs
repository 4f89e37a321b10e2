//! The viewer UI driven headlessly through `egui_kittest` (AccessKit): open the bundled sample,
//! step frames with the keyboard and the buttons, toggle the frame switch, and show a bad file's
//! error while keeping the open episode.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use egui_kittest::Harness;
use egui_kittest::kittest::Queryable as _;
use umr_app::render::offscreen::ViewFrame;
use umr_app::viewer::{ViewerApp, ViewerState};

fn harness() -> Harness<'static, ViewerApp> {
    let mut state = ViewerState::default();
    assert!(state.open_path(&umr_app::sample::sample_path()));
    Harness::builder()
        .with_size([1200.0, 800.0])
        .build_ui_state(
            |ui, app: &mut ViewerApp| app.show(ui, None),
            ViewerApp::new(state),
        )
}

#[test]
fn stepping_frames_with_keys_and_buttons() {
    let mut harness = harness();
    harness.run();
    assert_eq!(harness.state().state.frame, 0);
    harness.key_press(egui::Key::ArrowRight);
    harness.run();
    harness.key_press(egui::Key::ArrowRight);
    harness.run();
    assert_eq!(harness.state().state.frame, 2);
    harness.get_by_label(">").click();
    harness.run();
    assert_eq!(harness.state().state.frame, 3);
    harness.key_press(egui::Key::ArrowLeft);
    harness.run();
    assert_eq!(harness.state().state.frame, 2);
    // The chunk follows the frame, and its residual is shown.
    assert_eq!(harness.state().state.chunk.as_ref().unwrap().frame, 2);
    harness.get_by_label_contains("conjugation residual");
    // Stepping back past frame 0 stays at 0.
    for _ in 0..5 {
        harness.key_press(egui::Key::ArrowLeft);
        harness.run();
    }
    assert_eq!(harness.state().state.frame, 0);
}

#[test]
fn frame_switch_and_playback() {
    let mut harness = harness();
    harness.run();
    harness.get_by_label("Ego frame E_t (else world W)").click();
    harness.run();
    assert_eq!(harness.state().state.view, ViewFrame::Ego);
    harness.get_by_label("Ego frame E_t (else world W)").click();
    harness.run();
    assert_eq!(harness.state().state.view, ViewFrame::World);
    harness.get_by_label("Play").click();
    harness.run_steps(1);
    assert!(harness.state().state.playing);
    // Playback follows the recorded timestamps: 0.5 s at 20 Hz is 10 frames.
    harness.state_mut().state.tick(0.5);
    assert_eq!(harness.state().state.frame, 10);
    harness.key_press(egui::Key::Space);
    harness.run_steps(1);
    assert!(!harness.state().state.playing);
}

#[test]
fn a_bad_file_shows_an_error_and_keeps_the_episode() {
    let mut harness = harness();
    harness.run();
    harness.state_mut().state.set_frame(5);
    assert!(
        !harness
            .state_mut()
            .state
            .open_path(std::path::Path::new("/nonexistent/broken.npz"))
    );
    harness.run();
    harness.get_by_label_contains("/nonexistent/broken.npz");
    assert_eq!(harness.state().state.frames(), 222);
    assert_eq!(harness.state().state.frame, 5);
    harness.get_by_label("Dismiss").click();
    harness.run();
    assert!(harness.state().state.error.is_none());
    // The horizon slider's value reaches the chunk.
    harness.state_mut().state.set_horizon(8);
    assert_eq!(
        harness
            .state()
            .state
            .chunk
            .as_ref()
            .unwrap()
            .ego_trajectory
            .len(),
        8
    );
}
