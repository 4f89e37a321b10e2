//! The viewer's state and everything it does that is not drawing: opening files (errors kept
//! for the error panel, the open episode kept), the current frame and horizon, playback at the
//! recorded rate, the frame switch (W or `E_t`), and the UMR chunk of the current frame with the
//! conjugation residual of every frame for the plots.

use std::path::Path;
use std::sync::Arc;

use umr_core::episode::summary::{GripperEvent, gripper_events};
use umr_core::episode::{Episode, read_npz_bytes, read_npz_file};
use umr_core::geometry::horizon::DEFAULT_HORIZON;
use umr_core::geometry::{PoseDistance, UmrChunk};

use crate::render::camera::OrbitCamera;
use crate::render::offscreen::ViewFrame;
use crate::render::scene::{ColorMode, LayerColoring};

/// How many recent files are remembered.
pub const RECENT_FILES: usize = 8;
/// Residuals above this (m or rad) are flagged in the UI.
pub const DEFAULT_RESIDUAL_TOLERANCE: f64 = 1e-9;

/// The viewer's state.
#[derive(Debug, Clone)]
pub struct ViewerState {
    /// The open episode.
    pub episode: Option<Arc<Episode>>,
    /// Where it came from.
    pub source: String,
    /// The last error (shown until dismissed); the open episode stays open.
    pub error: Option<String>,
    /// Current frame t.
    pub frame: usize,
    /// Horizon H.
    pub horizon: usize,
    /// Playing at the recorded rate.
    pub playing: bool,
    /// Playback speed factor.
    pub speed: f64,
    /// Show the scene in W or in `E_t`.
    pub view: ViewFrame,
    /// Point colouring.
    pub color_mode: ColorMode,
    /// Layer and threshold of the layer colouring.
    pub layer_coloring: LayerColoring,
    /// Offsets k at which World Flow ghosts are drawn.
    pub ghost_ks: Vec<usize>,
    /// Foreground radius around the end-effector (m) when the file has no layer.
    pub foreground_radius_m: f64,
    /// Residual tolerance for the colour cue.
    pub residual_tolerance: f64,
    /// The orbit camera.
    pub camera: OrbitCamera,
    /// Look through the recording camera instead of the orbit camera.
    pub recording_camera: bool,
    /// Recently opened files, newest first.
    pub recent: Vec<String>,
    /// The chunk of the current frame.
    pub chunk: Option<UmrChunk>,
    /// Conjugation residual of every frame at the current horizon.
    pub residuals: Vec<PoseDistance>,
    /// Gripper events of the open episode.
    pub events: Vec<GripperEvent>,
    /// The original an edited episode was made from (a DES preview), drawn ghosted under it.
    pub reference: Option<Arc<Episode>>,
    /// The gizmo of the object being edited (DES).
    pub gizmo: Option<crate::render::scene::Gizmo>,
    /// Bumped whenever the overlay must be rebuilt.
    pub overlay_revision: u64,
    /// Bumped whenever a new episode (cloud) must be uploaded.
    pub episode_revision: u64,
    play_clock_s: f64,
}

impl Default for ViewerState {
    fn default() -> Self {
        Self {
            episode: None,
            source: String::new(),
            error: None,
            frame: 0,
            horizon: DEFAULT_HORIZON,
            playing: false,
            speed: 1.0,
            view: ViewFrame::World,
            color_mode: ColorMode::Rgb,
            layer_coloring: LayerColoring::default(),
            ghost_ks: vec![16, 32],
            foreground_radius_m: 0.1,
            residual_tolerance: DEFAULT_RESIDUAL_TOLERANCE,
            camera: OrbitCamera::framing([-0.5; 3], [0.5; 3]),
            recording_camera: false,
            recent: Vec::new(),
            chunk: None,
            residuals: Vec::new(),
            events: Vec::new(),
            reference: None,
            gizmo: None,
            overlay_revision: 0,
            episode_revision: 0,
            play_clock_s: 0.0,
        }
    }
}

impl ViewerState {
    /// Number of frames of the open episode (0 when none).
    #[must_use]
    pub fn frames(&self) -> usize {
        self.episode.as_ref().map_or(0, |e| e.frames())
    }

    /// Open a file; on error keep what was open and remember the message.
    pub fn open_path(&mut self, path: &Path) -> bool {
        match read_npz_file(path) {
            Ok(episode) => {
                self.set_episode(episode, path.display().to_string());
                true
            }
            Err(error) => {
                self.error = Some(error.to_string());
                false
            }
        }
    }

    /// Open bytes (drag-and-drop, the browser); on error keep what was open.
    pub fn open_bytes(&mut self, name: &str, bytes: &[u8]) -> bool {
        match read_npz_bytes(name, bytes) {
            Ok(episode) => {
                self.set_episode(episode, name.to_string());
                true
            }
            Err(error) => {
                self.error = Some(error.to_string());
                false
            }
        }
    }

    /// Make `episode` the open one, at frame 0, camera framing it.
    pub fn set_episode(&mut self, episode: Episode, source: String) {
        let (lo, hi) = episode.bounds();
        self.camera = OrbitCamera::framing(lo, hi);
        self.recording_camera =
            episode.camera_extrinsics().is_some() && episode.camera_intrinsics().is_some();
        self.events = gripper_events(episode.gripper());
        self.episode = Some(Arc::new(episode));
        self.reference = None;
        self.gizmo = None;
        self.recent.retain(|r| r != &source);
        self.recent.insert(0, source.clone());
        self.recent.truncate(RECENT_FILES);
        self.source = source;
        self.error = None;
        self.frame = 0;
        self.playing = false;
        self.play_clock_s = 0.0;
        self.episode_revision += 1;
        self.recompute_residuals();
        self.recompute_chunk();
    }

    /// Replace the open episode by a version of itself with added or changed layers (the same
    /// frames, points and poses, e.g. after segmentation): frame, camera and playback stay.
    pub fn replace_layers(&mut self, episode: Episode) {
        self.episode = Some(Arc::new(episode));
        self.episode_revision += 1;
        self.overlay_revision += 1;
    }

    /// Replace the open episode by an edited version of itself (the same frames and points per
    /// frame, moved points and end-effector poses, e.g. a DES preview): frame, camera and
    /// playback stay; the chunk and the residuals follow the new poses.
    pub fn replace_motion(&mut self, episode: Episode) {
        self.episode = Some(Arc::new(episode));
        self.episode_revision += 1;
        self.recompute_residuals();
        self.recompute_chunk();
    }

    /// Go to frame `t` (clamped).
    pub fn set_frame(&mut self, t: usize) {
        let last = self.frames().saturating_sub(1);
        let t = t.min(last);
        if t != self.frame || self.chunk.is_none() {
            self.frame = t;
            self.recompute_chunk();
        }
        if let Some(e) = &self.episode {
            let ts = e.timestamps_s();
            self.play_clock_s = ts[self.frame] - ts[0];
        }
    }

    /// Step by `delta` frames (clamped to the episode).
    pub fn step(&mut self, delta: i64) {
        let t = i64::try_from(self.frame)
            .unwrap_or(0)
            .saturating_add(delta)
            .max(0);
        self.set_frame(usize::try_from(t).unwrap_or(0));
    }

    /// Set the horizon (≥ 1).
    pub fn set_horizon(&mut self, h: usize) {
        let h = h.max(1);
        if h != self.horizon {
            self.horizon = h;
            self.recompute_residuals();
            self.recompute_chunk();
        }
    }

    /// Toggle the frame switch W ↔ `E_t`.
    pub fn toggle_view(&mut self) {
        self.view = match self.view {
            ViewFrame::World => ViewFrame::Ego,
            ViewFrame::Ego => ViewFrame::World,
        };
        self.overlay_revision += 1;
    }

    /// Advance playback by `dt_s` of wall time (at `speed`), following the recorded timestamps
    /// and looping at the end.
    pub fn tick(&mut self, dt_s: f64) {
        let Some(episode) = self.episode.clone() else {
            return;
        };
        if !self.playing {
            return;
        }
        let ts = episode.timestamps_s();
        let duration = ts[ts.len() - 1] - ts[0];
        self.play_clock_s += dt_s * self.speed;
        if self.play_clock_s > duration {
            self.play_clock_s = 0.0;
        }
        let target = ts[0] + self.play_clock_s;
        let t = ts.partition_point(|&x| x <= target).saturating_sub(1);
        if t != self.frame {
            self.frame = t;
            self.recompute_chunk();
        }
    }

    /// Whether the current chunk's conjugation residual exceeds the tolerance.
    #[must_use]
    pub fn residual_exceeds_tolerance(&self) -> bool {
        self.chunk.as_ref().is_some_and(|c| {
            c.conjugation_residual.translation_m > self.residual_tolerance
                || c.conjugation_residual.rotation_rad > self.residual_tolerance
        })
    }

    fn recompute_chunk(&mut self) {
        self.chunk = self.episode.as_ref().and_then(|e| {
            UmrChunk::new(e.world_from_ee(), e.gripper(), self.frame, self.horizon).ok()
        });
        self.overlay_revision += 1;
    }

    fn recompute_residuals(&mut self) {
        self.residuals = self.episode.as_ref().map_or_else(Vec::new, |e| {
            (0..e.frames())
                .filter_map(|t| UmrChunk::new(e.world_from_ee(), e.gripper(), t, self.horizon).ok())
                .map(|c| c.conjugation_residual)
                .collect()
        });
    }
}
