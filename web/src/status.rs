//! What the page (and the browser test) can read about the running viewer: the open episode,
//! its frame count, the current and last drawn frame, the last error, the 3D view's rectangle on
//! the canvas, the graphics backend, and when the first frame of an episode was drawn.

use serde::Serialize;
use umr_app::viewer::ViewerApp;
use umr_app::viewer::robot_panel::RobotStatus;

/// The viewer's state as the page sees it (serialised to JSON by `WebHandle::state_json`).
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct PageStatus {
    /// Source name of the open episode (`None` when none is open).
    pub episode: Option<String>,
    /// Frames of the open episode (0 when none).
    pub frames: usize,
    /// Points per frame of the open episode (0 when none).
    pub points_per_frame: usize,
    /// The current frame index t.
    pub frame: usize,
    /// The frame the 3D view last drew, if it drew one of the open episode.
    pub rendered_frame: Option<usize>,
    /// The error shown in the error panel, if any.
    pub error: Option<String>,
    /// The 3D view on the canvas, in CSS pixels: `[left, top, width, height]`.
    pub view_rect_css_px: Option<[f32; 4]>,
    /// The wgpu backend the page runs on (`BrowserWebGpu` or `Gl` for WebGL2).
    pub backend: Option<String>,
    /// `performance.now()` (ms since navigation) when the first frame of an episode was drawn.
    pub first_frame_ms: Option<f64>,
    /// Frames the UI has run.
    pub ui_frames: u64,
    /// Per-point layers of the open episode (e.g. `labels`, `foreground` after segmentation).
    pub layers: Vec<String>,
    /// A running segmentation: `[frames done, frames]`.
    pub segmentation_progress: Option<[usize; 2]>,
    /// Where the running or last segmentation ran: `worker` (the page's Web Worker) or `page`
    /// (the page's thread, where no worker could start).
    pub segmentation_runner: Option<String>,
    /// Whether the Policy panel's checkpoint is loaded (fetched when the panel is first opened).
    pub policy_loaded: bool,
    /// Why the checkpoint did not load, if it did not.
    pub policy_error: Option<String>,
    /// The frame of the prediction shown.
    pub policy_frame: Option<usize>,
    /// Its Euler step shown (10: the finished chunk).
    pub policy_step: usize,
    /// How long that prediction took in the page (ms).
    pub policy_latency_ms: Option<f64>,
    /// Its World–Ego consistency (mm).
    pub policy_consistency_mm: Option<f64>,
    /// While predicting while playing: predictions made, frames skipped.
    pub policy_played: [usize; 2],
    /// The longest time one frame spent predicting while playing (ms).
    pub policy_longest_frame_ms: Option<f64>,
    /// The Robot panel: the link, the robot's flags and pose, the preview and its verdict, the
    /// Confirm question, the progress of an execution and the motions completed.
    pub robot: RobotStatus,
}

impl PageStatus {
    /// Update from the viewer after one of its frames; `now_ms` is the page clock, used for
    /// [`Self::first_frame_ms`] the first time an episode's frame was drawn.
    pub fn update(&mut self, app: &ViewerApp, now_ms: f64) {
        let state = app.state();
        self.episode = state.episode().map(|_| state.source().to_string());
        self.frames = state.frames();
        self.points_per_frame = state.episode().map_or(0, |e| e.points_per_frame());
        self.frame = state.frame();
        self.error = state.error().map(str::to_string);
        self.ui_frames += 1;
        self.layers = state.episode().map_or_else(Vec::new, |e| {
            e.layers()
                .iter()
                .filter(|l| l.kind() == umr_core::episode::LayerKind::Point)
                .map(|l| l.name.clone())
                .collect()
        });
        self.segmentation_progress = app.segmentation_progress().map(|(d, t)| [d, t]);
        self.segmentation_runner = app.segmentation_runner().map(str::to_string);
        let policy = app.policy_status();
        self.policy_loaded = policy.loaded;
        self.policy_error = app.policy_load_error().map(str::to_string);
        self.policy_frame = policy.frame;
        self.policy_step = policy.step;
        self.policy_latency_ms = policy.latency_ms;
        self.policy_consistency_mm = policy.consistency_m.map(|m| m * 1e3);
        self.policy_played = [policy.played.0, policy.played.1];
        self.policy_longest_frame_ms = policy.longest_frame_ms;
        self.robot = app.robot_status();
        let drawn = app.last_render().filter(|r| {
            r.episode_revision == state.episode_revision() && state.episode().is_some()
        });
        self.rendered_frame = drawn.map(|r| r.frame);
        self.view_rect_css_px = app
            .view_rect()
            .map(|r| [r.left(), r.top(), r.width(), r.height()]);
        if drawn.is_some() && self.first_frame_ms.is_none() {
            self.first_frame_ms = Some(now_ms);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::PageStatus;
    use umr_app::viewer::{ViewerApp, ViewerState};

    #[test]
    fn reports_the_open_episode_and_the_error_and_no_drawn_frame_without_a_gpu() {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../assets/sample_lift.npz");
        let bytes = std::fs::read(path).unwrap();
        let mut state = ViewerState::default();
        assert!(state.open_bytes("sample_lift.npz", &bytes));
        state.set_frame(5);
        assert!(!state.open_bytes("broken.npz", &bytes[..500]));
        let app = ViewerApp::new(state);
        let mut status = PageStatus::default();
        status.update(&app, 12.5);
        assert_eq!(status.episode.as_deref(), Some("sample_lift.npz"));
        assert_eq!(status.frames, 222);
        assert_eq!(status.points_per_frame, 4096);
        assert_eq!(status.frame, 5);
        assert!(
            status
                .error
                .as_deref()
                .is_some_and(|e| e.starts_with("broken.npz: "))
        );
        // Nothing was drawn (no GPU here), so there is no first-frame time yet.
        assert_eq!(status.rendered_frame, None);
        assert_eq!(status.first_frame_ms, None);
        assert_eq!(status.ui_frames, 1);
        assert_eq!(status.layers, vec!["labels".to_string()]);
        assert_eq!(status.segmentation_progress, None);
        assert_eq!(status.segmentation_runner, None);
        assert!(!status.policy_loaded);
        assert_eq!(status.policy_frame, None);
        assert_eq!(status.robot.link, None);
        let json: serde_json::Value = serde_json::to_value(&status).unwrap();
        assert_eq!(json["frames"], 222);
        assert!(json["error"].is_string());
    }
}
