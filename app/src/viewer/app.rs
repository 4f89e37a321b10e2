//! The viewer UI (egui): the top bar (open a file, recent files, the error panel), the control
//! panel (frame switch, colouring, horizon, World Flow ghosts, the conjugation check), the
//! timeline (slider, play/pause, speed, gripper events, keys), the plots and the 3D view.
//! `ViewerApp::show` draws everything into a `Ui`, so tests drive it through `egui_kittest`
//! without a window and the native and web entries only start it.

#[cfg(not(target_arch = "wasm32"))]
use std::path::PathBuf;

use egui_plot::{Legend, Line, Plot, PlotPoints, VLine};
use umr_core::episode::summary::GripperEventKind;
use umr_core::geometry::se3::rotation_distance_rad;

use super::des_panel::{DesPanel, stage_color};
use super::inbox::FileInbox;
use super::segment_job::{JobState, SegmentJob};
use super::state::ViewerState;
use super::view3d::{
    View3d, handle_camera_input, handle_camera_keys, pick_point, pick_triad, pointer_on_plane,
};
use crate::render::camera::OrbitCamera;
use crate::render::offscreen::ViewFrame;
use crate::render::scene::ColorMode;

/// The viewer: its state, the 3D view's GPU resources and the open-file field.
pub struct ViewerApp {
    /// Everything the UI shows.
    pub state: ViewerState,
    view3d: Option<View3d>,
    // The path field exists natively only; the browser has no file paths.
    #[cfg_attr(target_arch = "wasm32", allow(dead_code))]
    path_input: String,
    saved_recent: Vec<String>,
    inbox: FileInbox,
    pick_file_requested: bool,
    last_render: Option<RenderedFrame>,
    view_rect: Option<egui::Rect>,
    segment_job: Option<SegmentJob>,
    segment_progress: Option<(usize, usize)>,
    segment_status: Option<String>,
    /// The Data-Efficient Strategy panel.
    pub des_panel: DesPanel,
}

/// What the 3D view last drew: which episode (by [`ViewerState::episode_revision`]) and frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RenderedFrame {
    /// The episode revision that was drawn.
    pub episode_revision: u64,
    /// The frame that was drawn.
    pub frame: usize,
}

impl ViewerApp {
    /// A viewer with `state` (e.g. after opening a file).
    #[must_use]
    pub fn new(state: ViewerState) -> Self {
        let path_input = state.source.clone();
        let saved_recent = state.recent.clone();
        Self {
            state,
            view3d: None,
            path_input,
            saved_recent,
            inbox: FileInbox::default(),
            pick_file_requested: false,
            last_render: None,
            view_rect: None,
            segment_job: None,
            segment_progress: None,
            segment_status: None,
            des_panel: DesPanel::default(),
        }
    }

    /// The queue through which a page (or a test) hands files to this viewer; they are opened
    /// at the start of the next frame.
    #[must_use]
    pub fn inbox(&self) -> FileInbox {
        self.inbox.clone()
    }

    /// Whether the user asked to pick a file since the last call (the browser's "Open file..."
    /// button; the page then opens its file picker).
    pub fn take_pick_file_request(&mut self) -> bool {
        std::mem::take(&mut self.pick_file_requested)
    }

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

    /// Start the motion-aware segmentation of the open episode (off the UI thread natively, a
    /// frame per UI frame in the browser); a running one is cancelled first.
    pub fn start_segmentation(&mut self) {
        if let Some(job) = &mut self.segment_job {
            job.cancel();
        }
        self.segment_job = self.state.episode.as_ref().map(|episode| {
            SegmentJob::start(
                std::sync::Arc::clone(episode),
                self.state.episode_revision,
                umr_core::segmentation::TeacherConfig::default(),
            )
        });
        self.segment_progress = None;
        self.segment_status = None;
    }

    /// Whether a segmentation is running, and its progress (frames done, frames).
    #[must_use]
    pub fn segmentation_progress(&self) -> Option<(usize, usize)> {
        self.segment_job
            .as_ref()
            .map(|_| self.segment_progress.unwrap_or((0, self.state.frames())))
    }

    /// Check on the segmentation job; a finished one adds its layers to the open episode and
    /// colours by q.
    fn poll_segmentation(&mut self, ctx: &egui::Context) {
        let Some(job) = &mut self.segment_job else {
            return;
        };
        match job.poll() {
            JobState::Running(done, total) => {
                self.segment_progress = Some((done, total));
                ctx.request_repaint();
            }
            JobState::Finished(segmentation) => {
                let same_episode = job.episode_revision == self.state.episode_revision;
                self.segment_job = None;
                self.segment_progress = None;
                match (&self.state.episode, same_episode) {
                    (Some(episode), true) => {
                        let mut episode = (**episode).clone();
                        match segmentation.apply_to(&mut episode) {
                            Ok(()) => {
                                self.state.replace_layers(episode);
                                self.state.color_mode = ColorMode::Layer;
                                self.state.layer_coloring.name = Some("foreground".into());
                                self.segment_status = Some("foreground computed".into());
                            }
                            Err(error) => self.state.error = Some(error.to_string()),
                        }
                    }
                    _ => self.segment_status = Some("dropped: another episode is open".into()),
                }
            }
            JobState::Stopped(why) => {
                self.segment_job = None;
                self.segment_progress = None;
                self.segment_status = Some(why);
            }
        }
    }

    /// The foreground section: compute (progress, cancel), foreground only, colour by q.
    fn foreground_ui(&mut self, ui: &mut egui::Ui) {
        ui.heading("Foreground");
        let has_episode = self.state.episode.is_some();
        let has_foreground = self
            .state
            .episode
            .as_ref()
            .is_some_and(|e| e.layer("foreground").is_some());
        if let Some((done, total)) = self.segmentation_progress() {
            ui.horizontal(|ui| {
                ui.add(
                    egui::ProgressBar::new(done as f32 / total.max(1) as f32)
                        .desired_width(150.0)
                        .text(format!("segmenting {done}/{total}")),
                );
                if ui.button("Cancel").clicked()
                    && let Some(job) = &mut self.segment_job
                {
                    job.cancel();
                }
            });
        } else if ui
            .add_enabled(has_episode, egui::Button::new("Compute foreground"))
            .on_hover_text("motion-aware segmentation (paper eqs. 6-8)")
            .clicked()
        {
            self.start_segmentation();
        }
        if let Some(status) = &self.segment_status {
            ui.small(status.clone());
        }
        if has_foreground {
            ui.horizontal(|ui| {
                ui.checkbox(
                    &mut self.state.layer_coloring.foreground_only,
                    "foreground only",
                );
                if ui.button("Colour by q").clicked() {
                    self.state.color_mode = ColorMode::Layer;
                    self.state.layer_coloring.name = Some("foreground".into());
                }
            });
        }
    }

    /// Draw the whole UI; `render_state` is egui's wgpu state (`None` draws no 3D view, as in
    /// UI tests without a GPU).
    pub fn show(&mut self, ui: &mut egui::Ui, render_state: Option<&egui_wgpu::RenderState>) {
        self.handle_input(ui.ctx());
        self.poll_segmentation(ui.ctx());
        egui::Panel::top("umr_top").show(ui, |ui| self.top_bar_ui(ui));
        egui::Panel::left("umr_controls")
            .default_size(260.0)
            .show(ui, |ui| {
                egui::ScrollArea::vertical().show(ui, |ui| {
                    self.controls_ui(ui);
                    ui.separator();
                    self.foreground_ui(ui);
                    ui.separator();
                    self.des_panel.ui(&mut self.state, ui);
                });
            });
        egui::Panel::bottom("umr_timeline").show(ui, |ui| self.timeline_ui(ui));
        egui::Panel::bottom("umr_plots")
            .default_size(170.0)
            .resizable(true)
            .show(ui, |ui| self.plots_ui(ui));
        egui::CentralPanel::default().show(ui, |ui| self.view_ui(ui, render_state));
        if self.state.playing {
            ui.ctx().request_repaint();
        }
    }

    fn handle_input(&mut self, ctx: &egui::Context) {
        let typing = ctx.memory(|m| m.focused().is_some());
        let (space, left, right, dt, dropped) = ctx.input(|i| {
            (
                i.key_pressed(egui::Key::Space),
                i.key_pressed(egui::Key::ArrowLeft),
                i.key_pressed(egui::Key::ArrowRight),
                f64::from(i.stable_dt),
                i.raw.dropped_files.clone(),
            )
        });
        if !typing {
            handle_camera_keys(ctx, &mut self.state);
            if space {
                self.state.playing = !self.state.playing;
            }
            if left {
                self.state.step(-1);
            }
            if right {
                self.state.step(1);
            }
        }
        self.state.tick(dt.min(0.25));
        for file in dropped {
            self.receive_dropped(ctx, file);
        }
        for file in self.inbox.drain() {
            match file.bytes {
                Ok(bytes) => {
                    self.state.open_bytes(&file.name, &bytes);
                }
                Err(error) => {
                    self.state.error =
                        Some(format!("{}: cannot read the file: {error}", file.name));
                }
            }
        }
    }

    /// Native: read the dropped file now. Browser: read it asynchronously into the inbox and
    /// repaint when it is there.
    #[cfg(not(target_arch = "wasm32"))]
    // Same signature as the browser's, which moves the handle into a future.
    #[allow(clippy::unused_self, clippy::needless_pass_by_value)]
    fn receive_dropped(&self, _ctx: &egui::Context, file: egui::DroppedFileHandle) {
        let name = file.path().display().to_string();
        self.inbox.push(&name, file.bytes());
    }

    #[cfg(target_arch = "wasm32")]
    fn receive_dropped(&self, ctx: &egui::Context, file: egui::DroppedFileHandle) {
        let inbox = self.inbox.clone();
        let ctx = ctx.clone();
        wasm_bindgen_futures::spawn_local(async move {
            let name = file.path().display().to_string();
            let bytes = file.bytes_async().await;
            inbox.push(&name, bytes);
            ctx.request_repaint();
        });
    }

    fn top_bar_ui(&mut self, ui: &mut egui::Ui) {
        ui.horizontal(|ui| {
            ui.strong("UMR Studio");
            ui.separator();
            #[cfg(not(target_arch = "wasm32"))]
            self.path_ui(ui);
            #[cfg(target_arch = "wasm32")]
            if ui.button("Open file...").clicked() {
                self.pick_file_requested = true;
            }
            ui.label("or drop a file here");
        });
        if let Some(error) = self.state.error.clone() {
            egui::Frame::new()
                .fill(egui::Color32::from_rgb(80, 20, 20))
                .inner_margin(6.0)
                .show(ui, |ui| {
                    ui.horizontal(|ui| {
                        ui.colored_label(
                            egui::Color32::from_rgb(255, 160, 160),
                            format!("Error: {error}"),
                        );
                        if ui.button("Dismiss").clicked() {
                            self.state.error = None;
                        }
                    });
                });
        }
    }

    /// The path field, Open, Browse... and the recent files (native: files have paths).
    #[cfg(not(target_arch = "wasm32"))]
    fn path_ui(&mut self, ui: &mut egui::Ui) {
        let field = ui.add(
            egui::TextEdit::singleline(&mut self.path_input)
                .hint_text("episode .npz path")
                .desired_width(360.0),
        );
        let enter = field.lost_focus() && ui.input(|i| i.key_pressed(egui::Key::Enter));
        if ui.button("Open").clicked() || enter {
            let path = PathBuf::from(self.path_input.trim());
            self.state.open_path(&path);
        }
        if ui.button("Browse...").clicked()
            && let Some(path) = rfd::FileDialog::new()
                .add_filter("UMR episode", &["npz"])
                .pick_file()
        {
            self.path_input = path.display().to_string();
            self.state.open_path(&path);
        }
        ui.menu_button("Recent", |ui| {
            if self.state.recent.is_empty() {
                ui.label("none yet");
            }
            for recent in self.state.recent.clone() {
                if ui.button(&recent).clicked() {
                    self.path_input.clone_from(&recent);
                    self.state.open_path(&PathBuf::from(&recent));
                    ui.close();
                }
            }
        });
    }

    fn controls_ui(&mut self, ui: &mut egui::Ui) {
        let state = &mut self.state;
        ui.heading("Episode");
        match &state.episode {
            Some(e) => {
                ui.label(state.source.clone());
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
        ui.separator();
        ui.heading("View");
        let mut ego = state.view == ViewFrame::Ego;
        if ui
            .checkbox(&mut ego, "Ego frame E_t (else world W)")
            .changed()
        {
            state.toggle_view();
        }
        ui.horizontal(|ui| {
            ui.label("Colour");
            ui.selectable_value(&mut state.color_mode, ColorMode::Rgb, "RGB");
            ui.selectable_value(&mut state.color_mode, ColorMode::Height, "Height");
            ui.selectable_value(&mut state.color_mode, ColorMode::Layer, "Layer");
        });
        Self::layer_coloring_ui(state, ui);
        Self::camera_buttons_ui(state, ui);
        if let Some(view) = &mut self.view3d {
            ui.add(egui::Slider::new(&mut view.point_size_px, 1.0..=12.0).text("point size px"));
        }
        ui.separator();
        ui.heading("World Flow vs Ego Trajectory");
        let mut h = state.horizon;
        if ui
            .add(egui::Slider::new(&mut h, 1..=64).text("horizon H"))
            .changed()
        {
            state.set_horizon(h);
        }
        let mut radius = state.foreground_radius_m;
        if ui
            .add(egui::Slider::new(&mut radius, 0.01..=0.5).text("foreground radius m"))
            .changed()
        {
            state.foreground_radius_m = radius;
            state.overlay_revision += 1;
        }
        ui.horizontal(|ui| {
            ui.label("ghosts at k =");
            for k in [1, 8, 16, 24, 32, 48, 64] {
                if k > state.horizon {
                    continue;
                }
                let mut on = state.ghost_ks.contains(&k);
                if ui.checkbox(&mut on, k.to_string()).changed() {
                    if on {
                        state.ghost_ks.push(k);
                    } else {
                        state.ghost_ks.retain(|&x| x != k);
                    }
                    state.overlay_revision += 1;
                }
            }
        });
        if let Some(chunk) = &state.chunk {
            let r = chunk.conjugation_residual;
            let color = if state.residual_exceeds_tolerance() {
                egui::Color32::from_rgb(255, 90, 90)
            } else {
                egui::Color32::from_rgb(120, 220, 120)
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

    fn layer_coloring_ui(state: &mut ViewerState, ui: &mut egui::Ui) {
        if state.color_mode == ColorMode::Layer
            && let Some(episode) = state.episode.clone()
        {
            let names: Vec<String> = episode
                .layers()
                .iter()
                .filter(|l| l.kind() == umr_core::episode::LayerKind::Point)
                .map(|l| l.name.clone())
                .collect();
            let current = crate::render::scene::coloring_layer(&episode, &state.layer_coloring)
                .map(|l| l.name.clone());
            egui::ComboBox::from_label("layer")
                .selected_text(current.clone().unwrap_or_else(|| "none".into()))
                .show_ui(ui, |ui| {
                    for name in names {
                        if ui
                            .selectable_label(current.as_deref() == Some(name.as_str()), &name)
                            .clicked()
                        {
                            state.layer_coloring.name = Some(name);
                        }
                    }
                });
            ui.add(
                egui::Slider::new(&mut state.layer_coloring.threshold, 0.0..=1.0)
                    .text("score threshold"),
            );
        }
    }

    fn camera_buttons_ui(state: &mut ViewerState, ui: &mut egui::Ui) {
        ui.horizontal(|ui| {
            if ui.button("Frame scene").clicked()
                && let Some(e) = &state.episode
            {
                let (lo, hi) = e.bounds();
                state.camera = OrbitCamera::framing(lo, hi);
                state.recording_camera = false;
            }
            let has_camera = state.episode.as_ref().is_some_and(|e| {
                e.camera_extrinsics().is_some() && e.camera_intrinsics().is_some()
            });
            if ui
                .add_enabled(has_camera, egui::Button::new("Recording camera"))
                .clicked()
            {
                state.recording_camera = true;
            }
            if ui.button("Reset").clicked() {
                state.camera = OrbitCamera::framing([-0.5; 3], [0.5; 3]);
                if let Some(e) = &state.episode {
                    let (lo, hi) = e.bounds();
                    state.camera = OrbitCamera::framing(lo, hi);
                }
                state.recording_camera = false;
            }
        });
    }

    fn timeline_ui(&mut self, ui: &mut egui::Ui) {
        let stages = self.des_panel.stages().to_vec();
        let state = &mut self.state;
        let frames = state.frames();
        ui.horizontal(|ui| {
            if ui
                .button(if state.playing { "Pause" } else { "Play" })
                .clicked()
            {
                state.playing = !state.playing;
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
            ui.add(
                egui::Slider::new(&mut state.speed, 0.1..=4.0)
                    .logarithmic(true)
                    .text("speed"),
            );
            let mut frame = state.frame;
            let slider = ui.add_enabled(
                frames > 0,
                egui::Slider::new(&mut frame, 0..=frames.saturating_sub(1)).text("frame"),
            );
            if slider.changed() {
                state.set_frame(frame);
            }
            // Gripper events marked under the slider, DES stages as a strip above it.
            if frames > 1 {
                let rect = slider.rect;
                let width = (rect.width() - 60.0).max(1.0);
                for stage in &stages {
                    let x = |t: usize| {
                        rect.left() + width * t.min(frames - 1) as f32 / (frames - 1) as f32
                    };
                    ui.painter().line_segment(
                        [
                            egui::pos2(x(stage.start), rect.top() + 1.0),
                            egui::pos2(x(stage.end), rect.top() + 1.0),
                        ],
                        (3.0, stage_color(stage.kind)),
                    );
                }
                for event in &state.events {
                    let x = rect.left() + width * event.frame as f32 / (frames - 1) as f32;
                    let color = match event.kind {
                        GripperEventKind::Close => egui::Color32::from_rgb(255, 120, 60),
                        GripperEventKind::Open => egui::Color32::from_rgb(80, 200, 255),
                    };
                    ui.painter().line_segment(
                        [
                            egui::pos2(x, rect.bottom() - 3.0),
                            egui::pos2(x, rect.bottom() + 3.0),
                        ],
                        (3.0, color),
                    );
                }
            }
            if let Some(e) = &state.episode {
                ui.label(format!("t = {:.2} s", e.timestamps_s()[state.frame]));
            }
        });
        ui.horizontal(|ui| {
            let events: Vec<String> = state
                .events
                .iter()
                .map(|e| {
                    format!(
                        "{} @ {}",
                        if e.kind == GripperEventKind::Close {
                            "close"
                        } else {
                            "open"
                        },
                        e.frame
                    )
                })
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

    fn plots_ui(&self, ui: &mut egui::Ui) {
        let state = &self.state;
        let Some(e) = &state.episode else { return };
        let ts = e.timestamps_s();
        let poses = e.world_from_ee();
        let now = ts[state.frame];
        let series = |f: &dyn Fn(usize) -> f64| {
            (0..e.frames())
                .map(|t| [ts[t], f(t)])
                .collect::<PlotPoints>()
        };
        ui.columns(2, |columns| {
            Plot::new("umr_ee_plot")
                .legend(Legend::default())
                .height(150.0)
                .show(&mut columns[0], |plot| {
                    for (axis, name) in ["x", "y", "z"].iter().enumerate() {
                        plot.line(Line::new(
                            format!("EE {name} m"),
                            series(&|t| poses[t].translation.vector[axis]),
                        ));
                    }
                    plot.line(Line::new(
                        "EE rotation from t=0 rad",
                        series(&|t| rotation_distance_rad(&poses[0], &poses[t])),
                    ));
                    plot.line(Line::new("gripper", series(&|t| e.gripper()[t])));
                    plot.vline(VLine::new("now", now));
                });
            Plot::new("umr_residual_plot")
                .legend(Legend::default())
                .height(150.0)
                .show(&mut columns[1], |plot| {
                    let r = &state.residuals;
                    plot.line(Line::new(
                        "residual m",
                        r.iter()
                            .enumerate()
                            .map(|(t, d)| [ts[t], d.translation_m])
                            .collect::<PlotPoints>(),
                    ));
                    plot.line(Line::new(
                        "residual rad",
                        r.iter()
                            .enumerate()
                            .map(|(t, d)| [ts[t], d.rotation_rad])
                            .collect::<PlotPoints>(),
                    ));
                    plot.vline(VLine::new("now", now));
                });
        });
    }

    /// The DES gizmo's use of the 3D view's input: a click selects the object under the
    /// pointer, a primary drag moves it in the table plane (Shift: turns it). Whether the
    /// input was taken (then the camera does not move).
    fn gizmo_input(
        &mut self,
        response: &egui::Response,
        rect: egui::Rect,
        px: [u32; 2],
        ppp: f32,
    ) -> bool {
        if !self.des_panel.gizmo_active() {
            return false;
        }
        let to_px = |p: egui::Pos2| {
            let local = (p - rect.min) * ppp;
            [f64::from(local.x), f64::from(local.y)]
        };
        if response.clicked()
            && let Some(pointer) = response.interact_pointer_pos()
            && let Some((i, _)) = pick_point(&self.state, px, to_px(pointer), 8.0)
        {
            self.des_panel.pick(&mut self.state, i);
            return true;
        }
        if !response.dragged_by(egui::PointerButton::Primary) {
            return false;
        }
        let (Some(pointer), Some(centre), Some(normal)) = (
            response.interact_pointer_pos(),
            self.des_panel.gizmo_centre(),
            self.des_panel.gizmo_normal(),
        ) else {
            return true;
        };
        let before = pointer - response.drag_delta();
        let on_plane =
            |p: egui::Pos2| pointer_on_plane(&self.state, px, to_px(p), &centre, &normal);
        if let (Some(from), Some(to)) = (on_plane(before), on_plane(pointer)) {
            let rotate = response.ctx.input(|i| i.modifiers.shift);
            self.des_panel.drag(&mut self.state, &from, &to, rotate);
        }
        true
    }

    // Sizes are non-negative egui lengths, rounded before the casts.
    #[allow(clippy::cast_sign_loss)]
    fn view_ui(&mut self, ui: &mut egui::Ui, render_state: Option<&egui_wgpu::RenderState>) {
        let size = ui.available_size();
        let (rect, response) = ui.allocate_exact_size(size, egui::Sense::click_and_drag());
        self.view_rect = Some(rect);
        let ppp = ui.ctx().pixels_per_point();
        let px = [
            (rect.width() * ppp).round() as u32,
            (rect.height() * ppp).round() as u32,
        ];
        if !self.gizmo_input(&response, rect, px, ppp) {
            handle_camera_input(&response, &mut self.state);
        }
        if let Some(pointer) = response.hover_pos() {
            let local = (pointer - rect.min) * ppp;
            let pointer = [f64::from(local.x), f64::from(local.y)];
            let triad = pick_triad(&self.state, px, pointer, 10.0);
            let hit = if triad.is_some() {
                None
            } else {
                pick_point(&self.state, px, pointer, 8.0)
            };
            if let (Some((k, pose)), Some(chunk)) = (triad, &self.state.chunk) {
                let t = pose.translation.vector;
                let in_ee = (chunk.world_from_ee.inverse() * pose).translation.vector;
                let name = if k == 0 {
                    "C = W T_(E,t)".to_string()
                } else {
                    format!("Ego Trajectory k = {k}")
                };
                response.clone().on_hover_text_at_pointer(format!(
                    "{name}\nW:   [{:+.4}, {:+.4}, {:+.4}] m\nE_t: [{:+.4}, {:+.4}, {:+.4}] m",
                    t.x, t.y, t.z, in_ee.x, in_ee.y, in_ee.z
                ));
            }
            if let (Some((i, p)), Some(chunk)) = (hit, &self.state.chunk) {
                let world =
                    nalgebra::Point3::new(f64::from(p[0]), f64::from(p[1]), f64::from(p[2]));
                let in_ee = chunk.world_from_ee.inverse() * world;
                response.clone().on_hover_text_at_pointer(format!(
                    "point {i}\nW:   [{:+.4}, {:+.4}, {:+.4}] m\nE_t: [{:+.4}, {:+.4}, {:+.4}] m",
                    world.x, world.y, world.z, in_ee.x, in_ee.y, in_ee.z
                ));
            }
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
        match view.render(render_state, &self.state, px) {
            Ok(Some(texture)) => {
                self.last_render = Some(RenderedFrame {
                    episode_revision: self.state.episode_revision,
                    frame: self.state.frame,
                });
                ui.painter().image(
                    texture,
                    rect,
                    egui::Rect::from_min_max(egui::pos2(0.0, 0.0), egui::pos2(1.0, 1.0)),
                    egui::Color32::WHITE,
                );
            }
            Ok(None) => {}
            Err(error) => self.state.error = Some(format!("{}: {error}", self.state.source)),
        }
    }
}

impl eframe::App for ViewerApp {
    fn ui(&mut self, ui: &mut egui::Ui, frame: &mut eframe::Frame) {
        let render_state = frame.wgpu_render_state().cloned();
        self.show(ui, render_state.as_ref());
        // Remember recent files across sessions (only the real app writes them, not UI tests).
        if self.state.recent != self.saved_recent {
            self.saved_recent.clone_from(&self.state.recent);
            if let Err(error) = super::recent::save(&self.saved_recent) {
                self.state.error = Some(format!("cannot remember recent files: {error}"));
            }
        }
    }
}

/// Open the native viewer window on `state`.
#[cfg(not(target_arch = "wasm32"))]
pub fn run_native(state: ViewerState) -> Result<(), eframe::Error> {
    let options = eframe::NativeOptions {
        viewport: egui::ViewportBuilder::default()
            .with_inner_size([1400.0, 900.0])
            .with_title("UMR Studio"),
        renderer: eframe::Renderer::Wgpu,
        ..eframe::NativeOptions::default()
    };
    eframe::run_native(
        "UMR Studio",
        options,
        Box::new(|_| Ok(Box::new(ViewerApp::new(state)))),
    )
}
