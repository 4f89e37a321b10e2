//! The viewer UI (egui), composed of panels that each keep their own state: the top bar (open
//! a file, the error panel), the control panel, the foreground (segmentation) panel, the
//! Data-Efficient Strategy panel and the Policy panel on the left, the timeline and the plots at
//! the bottom, and the 3D view in the middle. [`ViewerApp::show`] draws everything into a `Ui`,
//! so tests drive it through `egui_kittest` without a window, and the native runner
//! ([`super::native`]) and the browser entry (`umr_web`) only start it. The Policy panel sits under the DES panel and
//! the Robot panel (the robot link) under it.

use super::controls_panel::ControlsPanel;
use super::dataset_panel::DatasetPanel;
use super::des_panel::DesPanel;
use super::foreground_panel::ForegroundPanel;
use super::inbox::FileInbox;
use super::plots_panel::PlotsPanel;
use super::policy_panel::{PolicyPanel, PolicyStatus};
use super::robot_panel::{RobotPanel, RobotStatus};
use super::segment_job::Runner;
use super::state::ViewerState;
use super::timeline_panel::TimelinePanel;
use super::top_bar::TopBar;
use super::view_panel::{RenderedFrame, ViewPanel};

/// Width of the left panel at start (egui points).
const LEFT_PANEL_WIDTH: f32 = 260.0;
/// Height of the plots at start (egui points).
const PLOTS_HEIGHT: f32 = 170.0;
/// Longest wall-clock step playback takes at once (s), e.g. after the window was hidden.
const MAX_TICK_S: f64 = 0.25;

/// The viewer: its state and its panels.
pub struct ViewerApp {
    state: ViewerState,
    top_bar: TopBar,
    controls: ControlsPanel,
    dataset: DatasetPanel,
    foreground: ForegroundPanel,
    des: DesPanel,
    timeline: TimelinePanel,
    plots: PlotsPanel,
    policy: PolicyPanel,
    robot: RobotPanel,
    view: ViewPanel,
    inbox: FileInbox,
}

impl ViewerApp {
    /// A viewer with `state` (e.g. after opening a file).
    #[must_use]
    pub fn new(state: ViewerState) -> Self {
        Self {
            top_bar: TopBar::new(state.source()),
            state,
            controls: ControlsPanel,
            dataset: DatasetPanel::default(),
            foreground: ForegroundPanel::default(),
            des: DesPanel::default(),
            timeline: TimelinePanel,
            plots: PlotsPanel::default(),
            policy: PolicyPanel::default(),
            robot: RobotPanel::default(),
            view: ViewPanel::default(),
            inbox: FileInbox::default(),
        }
    }

    /// Everything the UI shows.
    #[must_use]
    pub fn state(&self) -> &ViewerState {
        &self.state
    }

    /// The state, to change it from outside the UI (tests, the page).
    pub fn state_mut(&mut self) -> &mut ViewerState {
        &mut self.state
    }

    /// The Data-Efficient Strategy panel.
    #[must_use]
    pub fn des_panel(&self) -> &DesPanel {
        &self.des
    }

    /// The Data-Efficient Strategy panel and the state it edits, to drive it from outside.
    pub fn des_panel_mut(&mut self) -> (&mut DesPanel, &mut ViewerState) {
        (&mut self.des, &mut self.state)
    }

    /// The plots panel and the state it plots (the attachment residuals, for tests).
    pub fn plots_panel_mut(&mut self) -> (&mut PlotsPanel, &ViewerState) {
        (&mut self.plots, &self.state)
    }

    /// The Policy panel and the state it draws into, to drive it from outside (the page's test
    /// hooks, the UI tests).
    pub fn policy_panel_mut(&mut self) -> (&mut PolicyPanel, &mut ViewerState) {
        (&mut self.policy, &mut self.state)
    }

    /// The Robot panel, the state it draws into and the Policy panel's Ego chunk (what the
    /// panel can send), to drive it from outside (the page's test hooks, the tests).
    pub fn robot_panel_mut(
        &mut self,
    ) -> (
        &mut RobotPanel,
        &mut ViewerState,
        Option<(usize, Vec<umr_core::geometry::Action>)>,
    ) {
        let chunk = self.policy.ego_chunk();
        (&mut self.robot, &mut self.state, chunk)
    }

    /// The Robot panel's state.
    #[must_use]
    pub fn robot_status(&self) -> RobotStatus {
        self.robot.status()
    }

    /// Why the Policy panel's checkpoint did not load, if it did not.
    #[must_use]
    pub fn policy_load_error(&self) -> Option<&str> {
        self.policy.load_error()
    }

    /// The Policy panel's state.
    #[must_use]
    pub fn policy_status(&self) -> PolicyStatus {
        self.policy.status()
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
        self.top_bar.take_pick_file_request()
    }

    /// Where the 3D view was laid out in the last frame (egui points: CSS pixels in a browser at
    /// zoom 1).
    #[must_use]
    pub fn view_rect(&self) -> Option<egui::Rect> {
        self.view.view_rect()
    }

    /// What the 3D view drew last (`None` before its first frame or without a GPU).
    #[must_use]
    pub fn last_render(&self) -> Option<RenderedFrame> {
        self.view.last_render()
    }

    /// Start the motion-aware segmentation of the open episode (off the UI thread: a native
    /// thread, or the page's Web Worker); a running one is cancelled first.
    pub fn start_segmentation(&mut self) {
        self.foreground.start(&self.state);
    }

    /// Cancel a running segmentation (the foreground panel's Cancel).
    pub fn cancel_segmentation(&mut self) {
        self.foreground.cancel();
    }

    /// Where the running or last segmentation ran (`thread`, `worker`, `page`).
    #[must_use]
    pub fn segmentation_runner(&self) -> Option<&'static str> {
        self.foreground.last_runner().map(Runner::name)
    }

    /// Whether a segmentation is running, and its progress (frames done, frames).
    #[must_use]
    pub fn segmentation_progress(&self) -> Option<(usize, usize)> {
        self.foreground.progress(&self.state)
    }

    /// Draw the whole UI; `render_state` is egui's wgpu state (`None` draws no 3D view, as in
    /// UI tests without a GPU).
    pub fn show(&mut self, ui: &mut egui::Ui, render_state: Option<&egui_wgpu::RenderState>) {
        self.handle_input(ui.ctx());
        self.foreground.poll(&mut self.state, ui.ctx());
        self.policy.tick(&mut self.state);
        self.robot
            .tick(&mut self.state, self.policy.loaded(), ui.ctx());
        egui::Panel::top("umr_top").show(ui, |ui| self.top_bar.ui(&mut self.state, ui));
        egui::Panel::left("umr_controls")
            .default_size(LEFT_PANEL_WIDTH)
            .show(ui, |ui| {
                egui::ScrollArea::vertical().show(ui, |ui| {
                    self.controls.ui(&mut self.state, ui);
                    ui.separator();
                    self.dataset.ui(&mut self.state, ui);
                    ui.separator();
                    self.foreground.ui(&mut self.state, ui);
                    ui.separator();
                    self.des.ui(&mut self.state, ui);
                    ui.separator();
                    self.policy.ui(&mut self.state, ui);
                    ui.separator();
                    let chunk = self.policy.ego_chunk();
                    self.robot
                        .ui(&mut self.state, chunk, self.policy.loaded(), ui);
                });
            });
        egui::Panel::bottom("umr_timeline").show(ui, |ui| {
            self.timeline.ui(&mut self.state, self.des.stages(), ui);
        });
        egui::Panel::bottom("umr_plots")
            .default_size(PLOTS_HEIGHT)
            .resizable(true)
            .show(ui, |ui| self.plots.ui(&self.state, ui));
        egui::CentralPanel::default().show(ui, |ui| {
            self.view
                .ui(&mut self.state, &mut self.des, ui, render_state);
        });
        if self.state.playing() {
            ui.ctx().request_repaint();
        }
    }

    fn handle_input(&mut self, ctx: &egui::Context) {
        self.view.keys(&mut self.state, ctx);
        self.timeline.keys(&mut self.state, ctx);
        let (dt, dropped) = ctx.input(|i| (f64::from(i.stable_dt), i.raw.dropped_files.clone()));
        self.state.tick(dt.min(MAX_TICK_S));
        for file in dropped {
            self.receive_dropped(ctx, file);
        }
        for file in self.inbox.drain() {
            match file.bytes {
                Ok(bytes) => {
                    self.state.open_bytes(&file.name, &bytes);
                }
                Err(error) => self
                    .state
                    .set_error(format!("{}: cannot read the file: {error}", file.name)),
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
        self.inbox
            .push(&name, file.bytes().map_err(super::inbox::ReadError));
    }

    #[cfg(target_arch = "wasm32")]
    fn receive_dropped(&self, ctx: &egui::Context, file: egui::DroppedFileHandle) {
        let inbox = self.inbox.clone();
        let ctx = ctx.clone();
        wasm_bindgen_futures::spawn_local(async move {
            let name = file.path().display().to_string();
            let bytes = file.bytes_async().await;
            inbox.push(&name, bytes.map_err(super::inbox::ReadError));
            ctx.request_repaint();
        });
    }
}
