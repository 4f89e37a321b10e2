//! The viewer's state and everything it does that is not drawing: opening files (errors kept
//! for the error panel, the open episode kept), the current frame and horizon, playback at the
//! recorded rate, the frame switch (W or `E_t`), the colouring, the cameras, and the UMR chunk
//! of the current frame with the conjugation residual of every frame for the plots.
//!
//! Every field is private: the panels change the state through methods, and each method bumps
//! the revision counters its change needs, so that the 3D view re-uploads exactly when
//! something it drew changed:
//!
//! - [`ViewerState::episode_revision`]: the open episode's content (a new file, new layers, an
//!   edited motion); whoever analysed the episode (segmentation, DES) compares against it;
//! - [`ViewerState::cloud_revision`]: the uploaded clouds (the episode or its colouring);
//! - [`ViewerState::overlay_revision`]: the lines and markers of the current frame.
//!
//! Longer than the other rooms on purpose: the fields and every method that changes them stay
//! in one file, so that no revision bump can live anywhere else; most of its length is one
//! reader per field.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use umr_core::episode::Episode;
use umr_core::episode::gripper::{GripperEvent, gripper_events};
use umr_core::geometry::horizon::DEFAULT_HORIZON;
use umr_core::geometry::{PoseDistance, UmrChunk};
use umr_core::import::{Format, ImportOptions, read_episode, read_episodes_bytes};

use crate::render::camera::OrbitCamera;
use crate::render::offscreen::ViewFrame;
use crate::render::scene::{
    ColorMode, DEFAULT_FOREGROUND_RADIUS_M, DEFAULT_GHOST_KS, Gizmo, LayerColoring, PolicyOverlay,
    RobotOverlay,
};

/// How many recent files are remembered.
pub const RECENT_FILES: usize = 8;
/// Residuals above this (m or rad) are flagged in the UI.
pub const DEFAULT_RESIDUAL_TOLERANCE: f64 = 1e-9;
/// Splat diameter (px) of a new viewer.
pub const DEFAULT_POINT_SIZE_PX: f32 = 3.0;

/// The viewer's state (see the module docs).
#[derive(Debug, Clone)]
pub struct ViewerState {
    episode: Option<Arc<Episode>>,
    source: String,
    error: Option<String>,
    frame: usize,
    horizon: usize,
    playing: bool,
    speed: f64,
    play_clock_s: f64,
    view: ViewFrame,
    color_mode: ColorMode,
    layer_coloring: LayerColoring,
    ghost_ks: Vec<usize>,
    foreground_radius_m: f64,
    residual_tolerance: f64,
    point_size_px: f32,
    camera: OrbitCamera,
    recording_camera: bool,
    recent: Vec<String>,
    chunk: Option<UmrChunk>,
    residuals: Vec<PoseDistance>,
    events: Vec<GripperEvent>,
    reference: Option<Arc<Episode>>,
    gizmo: Option<Gizmo>,
    policy: Option<PolicyOverlay>,
    robot: Option<RobotOverlay>,
    episode_revision: u64,
    cloud_revision: u64,
    overlay_revision: u64,
    import: ImportOptions,
    last_source: Option<OpenedSource>,
}

/// What was last opened (or tried), so that a dataset can be opened again with other import
/// settings: a path, or the bytes of a dataset file (the browser has no paths; an episode NPZ's
/// bytes are not kept).
#[derive(Debug, Clone)]
pub enum OpenedSource {
    /// A file or directory.
    Path(PathBuf),
    /// A dataset file's name and bytes.
    Bytes {
        /// Its name.
        name: String,
        /// Its contents.
        bytes: Arc<[u8]>,
    },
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
            play_clock_s: 0.0,
            view: ViewFrame::World,
            color_mode: ColorMode::Rgb,
            layer_coloring: LayerColoring::default(),
            ghost_ks: DEFAULT_GHOST_KS.to_vec(),
            foreground_radius_m: DEFAULT_FOREGROUND_RADIUS_M,
            residual_tolerance: DEFAULT_RESIDUAL_TOLERANCE,
            point_size_px: DEFAULT_POINT_SIZE_PX,
            camera: OrbitCamera::default(),
            recording_camera: false,
            recent: Vec::new(),
            chunk: None,
            residuals: Vec::new(),
            events: Vec::new(),
            reference: None,
            gizmo: None,
            policy: None,
            robot: None,
            episode_revision: 0,
            cloud_revision: 0,
            overlay_revision: 0,
            import: ImportOptions::default(),
            last_source: None,
        }
    }
}

/// Reading the state.
impl ViewerState {
    /// The open episode.
    #[must_use]
    pub fn episode(&self) -> Option<&Arc<Episode>> {
        self.episode.as_ref()
    }

    /// Where the open episode came from (a path, or a name in the browser).
    #[must_use]
    pub fn source(&self) -> &str {
        &self.source
    }

    /// The last error, shown until dismissed; the open episode stays open.
    #[must_use]
    pub fn error(&self) -> Option<&str> {
        self.error.as_deref()
    }

    /// Number of frames of the open episode (0 when none).
    #[must_use]
    pub fn frames(&self) -> usize {
        self.episode.as_ref().map_or(0, |e| e.frames())
    }

    /// The current frame t, always inside the open episode (0 when none is open).
    #[must_use]
    pub fn frame(&self) -> usize {
        self.frame
    }

    /// Horizon H.
    #[must_use]
    pub fn horizon(&self) -> usize {
        self.horizon
    }

    /// Whether playback runs.
    #[must_use]
    pub fn playing(&self) -> bool {
        self.playing
    }

    /// Playback speed factor.
    #[must_use]
    pub fn speed(&self) -> f64 {
        self.speed
    }

    /// Whether the scene is shown in W or in `E_t`.
    #[must_use]
    pub fn view(&self) -> ViewFrame {
        self.view
    }

    /// Point colouring.
    #[must_use]
    pub fn color_mode(&self) -> ColorMode {
        self.color_mode
    }

    /// Layer and threshold of the layer colouring.
    #[must_use]
    pub fn layer_coloring(&self) -> &LayerColoring {
        &self.layer_coloring
    }

    /// Offsets k at which World Flow ghosts are drawn.
    #[must_use]
    pub fn ghost_ks(&self) -> &[usize] {
        &self.ghost_ks
    }

    /// Foreground radius around the end-effector (m) when the file has no layer.
    #[must_use]
    pub fn foreground_radius_m(&self) -> f64 {
        self.foreground_radius_m
    }

    /// Residual tolerance of the colour cue.
    #[must_use]
    pub fn residual_tolerance(&self) -> f64 {
        self.residual_tolerance
    }

    /// Splat diameter (px).
    #[must_use]
    pub fn point_size_px(&self) -> f32 {
        self.point_size_px
    }

    /// The orbit camera.
    #[must_use]
    pub fn camera(&self) -> &OrbitCamera {
        &self.camera
    }

    /// Whether the view looks through the recording camera instead of the orbit camera.
    #[must_use]
    pub fn recording_camera(&self) -> bool {
        self.recording_camera
    }

    /// Whether the open episode has a recording camera to look through.
    #[must_use]
    pub fn has_recording_camera(&self) -> bool {
        self.episode
            .as_ref()
            .is_some_and(|e| e.camera_extrinsics().is_some() && e.camera_intrinsics().is_some())
    }

    /// Recently opened files, newest first.
    #[must_use]
    pub fn recent(&self) -> &[String] {
        &self.recent
    }

    /// The chunk of the current frame.
    #[must_use]
    pub fn chunk(&self) -> Option<&UmrChunk> {
        self.chunk.as_ref()
    }

    /// The conjugation residual of every frame at the current horizon.
    #[must_use]
    pub fn residuals(&self) -> &[PoseDistance] {
        &self.residuals
    }

    /// Gripper events of the open episode.
    #[must_use]
    pub fn events(&self) -> &[GripperEvent] {
        &self.events
    }

    /// The original an edited episode was made from (a DES preview), drawn ghosted under it.
    #[must_use]
    pub fn reference(&self) -> Option<&Arc<Episode>> {
        self.reference.as_ref()
    }

    /// The gizmo of the object being edited (DES).
    #[must_use]
    pub fn gizmo(&self) -> Option<&Gizmo> {
        self.gizmo.as_ref()
    }

    /// The policy prediction drawn over the current frame, if any.
    #[must_use]
    pub fn policy_overlay(&self) -> Option<&PolicyOverlay> {
        self.policy.as_ref()
    }

    /// Draw a policy prediction (`None`: none).
    pub fn set_policy_overlay(&mut self, policy: Option<PolicyOverlay>) {
        if policy != self.policy {
            self.policy = policy;
            self.overlay_changed();
        }
    }

    /// The robot link's preview and live pose, if drawn.
    #[must_use]
    pub fn robot_overlay(&self) -> Option<&RobotOverlay> {
        self.robot.as_ref()
    }

    /// Draw the robot link's preview and live pose (`None`: none).
    pub fn set_robot_overlay(&mut self, robot: Option<RobotOverlay>) {
        if robot != self.robot {
            self.robot = robot;
            self.overlay_changed();
        }
    }

    /// Bumped whenever the open episode's content changes.
    #[must_use]
    pub fn episode_revision(&self) -> u64 {
        self.episode_revision
    }

    /// Bumped whenever the clouds must be uploaded again (episode or colouring).
    #[must_use]
    pub fn cloud_revision(&self) -> u64 {
        self.cloud_revision
    }

    /// Bumped whenever the overlay must be rebuilt.
    #[must_use]
    pub fn overlay_revision(&self) -> u64 {
        self.overlay_revision
    }

    /// Whether the current chunk's conjugation residual exceeds the tolerance.
    #[must_use]
    pub fn residual_exceeds_tolerance(&self) -> bool {
        self.chunk.as_ref().is_some_and(|c| {
            c.conjugation_residual.translation_m > self.residual_tolerance
                || c.conjugation_residual.rotation_rad > self.residual_tolerance
        })
    }
}

/// Opening and replacing episodes.
impl ViewerState {
    /// How datasets of other formats are opened (their episode and declared layouts).
    pub fn set_import(&mut self, import: ImportOptions) {
        self.import = import;
    }

    /// Open a file (an episode NPZ, or one episode of a dataset, as [`Self::set_import`]
    /// says); on error keep what was open and remember the message.
    pub fn open_path(&mut self, path: &Path) -> bool {
        self.last_source = Some(OpenedSource::Path(path.to_path_buf()));
        match read_episode(path, &self.import) {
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
        self.last_source = match Format::of_bytes(bytes) {
            Ok(Format::Npz) | Err(_) => None,
            Ok(_) => Some(OpenedSource::Bytes {
                name: name.to_owned(),
                bytes: Arc::from(bytes),
            }),
        };
        let import = ImportOptions {
            episode: Some(self.import.episode.unwrap_or(0)),
            ..self.import.clone()
        };
        match read_episodes_bytes(name, bytes, &import).map(|mut all| all.remove(0).episode) {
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

    /// How datasets are opened now.
    #[must_use]
    pub fn import(&self) -> &ImportOptions {
        &self.import
    }

    /// What was last opened or tried.
    #[must_use]
    pub fn last_source(&self) -> Option<&OpenedSource> {
        self.last_source.as_ref()
    }

    /// Open what was last opened or tried again, with `import`; `false` (and the error shown)
    /// when it does not open or nothing was.
    pub fn reopen_with(&mut self, import: ImportOptions) -> bool {
        self.import = import;
        match self.last_source.clone() {
            Some(OpenedSource::Path(path)) => self.open_path(&path),
            Some(OpenedSource::Bytes { name, bytes }) => self.open_bytes(&name, &bytes),
            None => {
                self.error = Some("no dataset was opened yet".into());
                false
            }
        }
    }

    /// Make `episode` the open one, at frame 0, camera framing it.
    pub fn set_episode(&mut self, episode: Episode, source: String) {
        let (lo, hi) = episode.bounds();
        self.camera = OrbitCamera::framing(lo, hi);
        self.events = gripper_events(episode.gripper());
        self.episode = Some(Arc::new(episode));
        self.recording_camera = self.has_recording_camera();
        self.reference = None;
        self.gizmo = None;
        self.policy = None;
        self.recent.retain(|r| r != &source);
        self.recent.insert(0, source.clone());
        self.recent.truncate(RECENT_FILES);
        self.source = source;
        self.error = None;
        self.frame = 0;
        self.playing = false;
        self.play_clock_s = 0.0;
        self.episode_changed();
        self.recompute_residuals();
        self.recompute_chunk();
    }

    /// Replace the open episode by a version of itself with added or changed layers (the same
    /// frames, points and poses, e.g. after segmentation): frame, camera and playback stay.
    pub fn replace_layers(&mut self, episode: Episode) {
        self.episode = Some(Arc::new(episode));
        self.episode_changed();
        self.overlay_changed();
    }

    /// Show `edited`, an edit of `reference` (the same frames and points per frame, moved
    /// points and end-effector poses, e.g. a DES preview), with `reference` ghosted under it:
    /// frame, camera and playback stay; the chunk and the residuals follow the new poses.
    pub fn show_edit(&mut self, edited: Episode, reference: Arc<Episode>) {
        self.reference = Some(reference);
        self.replace_motion(edited);
    }

    /// Show `source` again after an edit (see [`Self::show_edit`]), without the ghost.
    pub fn show_source(&mut self, source: Episode) {
        self.reference = None;
        self.replace_motion(source);
    }

    /// Drop the ghosted reference (its edit no longer applies).
    pub fn clear_reference(&mut self) {
        if self.reference.take().is_some() {
            self.overlay_changed();
        }
    }

    fn replace_motion(&mut self, episode: Episode) {
        self.episode = Some(Arc::new(episode));
        self.frame = self.frame.min(self.frames().saturating_sub(1));
        self.episode_changed();
        self.recompute_residuals();
        self.recompute_chunk();
    }

    /// Remember `message` for the error panel.
    pub fn set_error(&mut self, message: String) {
        self.error = Some(message);
    }

    /// Dismiss the error panel.
    pub fn dismiss_error(&mut self) {
        self.error = None;
    }

    /// The recent files (e.g. as loaded at start-up), newest first.
    pub fn set_recent(&mut self, recent: Vec<String>) {
        self.recent = recent;
        self.recent.truncate(RECENT_FILES);
    }
}

/// Time: frame, horizon and playback.
impl ViewerState {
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

    /// Start or stop playback.
    pub fn set_playing(&mut self, playing: bool) {
        self.playing = playing;
    }

    /// Playback speed factor (clamped to [0.01, 100]).
    pub fn set_speed(&mut self, speed: f64) {
        if speed.is_finite() {
            self.speed = speed.clamp(0.01, 100.0);
        }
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
}

/// How the scene is drawn.
impl ViewerState {
    /// Show the scene in W or in `E_t`.
    pub fn set_view(&mut self, view: ViewFrame) {
        if view != self.view {
            self.view = view;
            self.overlay_changed();
        }
    }

    /// Toggle the frame switch W ↔ `E_t`.
    pub fn toggle_view(&mut self) {
        self.set_view(match self.view {
            ViewFrame::World => ViewFrame::Ego,
            ViewFrame::Ego => ViewFrame::World,
        });
    }

    /// Colour points by `mode`.
    pub fn set_color_mode(&mut self, mode: ColorMode) {
        if mode != self.color_mode {
            self.color_mode = mode;
            self.cloud_changed();
        }
    }

    /// The layer, threshold and "foreground only" of the layer colouring.
    pub fn set_layer_coloring(&mut self, coloring: LayerColoring) {
        if coloring != self.layer_coloring {
            self.layer_coloring = coloring;
            self.cloud_changed();
        }
    }

    /// Colour by the layer `name` (e.g. the `foreground` after segmentation).
    pub fn color_by_layer(&mut self, name: &str) {
        self.set_color_mode(ColorMode::Layer);
        let coloring = LayerColoring {
            name: Some(name.to_string()),
            ..self.layer_coloring.clone()
        };
        self.set_layer_coloring(coloring);
    }

    /// Draw the World Flow ghosts at offset `k` or not.
    pub fn set_ghost(&mut self, k: usize, on: bool) {
        let has = self.ghost_ks.contains(&k);
        if on && !has {
            self.ghost_ks.push(k);
        } else if !on && has {
            self.ghost_ks.retain(|&x| x != k);
        } else {
            return;
        }
        self.overlay_changed();
    }

    /// The foreground radius (m) World Flow carries without a layer.
    pub fn set_foreground_radius_m(&mut self, radius_m: f64) {
        // Exact: only a changed value needs a new overlay.
        #[allow(clippy::float_cmp)]
        let changed = radius_m != self.foreground_radius_m;
        if radius_m.is_finite() && radius_m > 0.0 && changed {
            self.foreground_radius_m = radius_m;
            self.overlay_changed();
        }
    }

    /// Splat diameter (px), within [1, 64].
    pub fn set_point_size_px(&mut self, size_px: f32) {
        if size_px.is_finite() {
            self.point_size_px = size_px.clamp(1.0, 64.0);
        }
    }

    /// The gizmo of the object being edited (DES), or none.
    pub fn set_gizmo(&mut self, gizmo: Option<Gizmo>) {
        if gizmo != self.gizmo {
            self.gizmo = gizmo;
            self.overlay_changed();
        }
    }
}

/// Cameras.
impl ViewerState {
    /// The orbit camera, to move it; the view then uses the orbit camera.
    pub fn orbit_camera_mut(&mut self) -> &mut OrbitCamera {
        self.recording_camera = false;
        &mut self.camera
    }

    /// Look through the recording camera (when the episode has one) or the orbit camera.
    pub fn set_recording_camera(&mut self, on: bool) {
        self.recording_camera = on && self.has_recording_camera();
    }

    /// Frame the open episode's bounds with the orbit camera (the default box without one).
    pub fn frame_scene(&mut self) {
        self.camera = match &self.episode {
            Some(e) => {
                let (lo, hi) = e.bounds();
                OrbitCamera::framing(lo, hi)
            }
            None => OrbitCamera::default(),
        };
        self.recording_camera = false;
    }
}

impl ViewerState {
    fn episode_changed(&mut self) {
        self.episode_revision += 1;
        self.cloud_changed();
    }

    fn cloud_changed(&mut self) {
        self.cloud_revision += 1;
    }

    fn overlay_changed(&mut self) {
        self.overlay_revision += 1;
    }

    fn recompute_chunk(&mut self) {
        self.chunk = self.episode.as_ref().and_then(|e| {
            UmrChunk::new(e.world_from_ee(), e.gripper(), self.frame, self.horizon).ok()
        });
        self.overlay_changed();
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
