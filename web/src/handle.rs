//! The page's handle on the viewer (`new WebHandle()` in JavaScript): it starts eframe's web
//! runner on a canvas (wgpu on WebGPU where the browser has it, else WebGL2), hands files from
//! the page to the viewer, reports the viewer's state as JSON, and shows a Rust panic on the page
//! (element `#umr-panic`) instead of leaving a frozen canvas.

use std::cell::RefCell;
use std::rc::Rc;

use eframe::wasm_bindgen::JsCast as _;
use umr_app::viewer::inbox::{FileInbox, ReadError};
use umr_app::viewer::{ViewerApp, ViewerState};
use wasm_bindgen::prelude::{JsValue, wasm_bindgen};

use crate::status::PageStatus;

/// Id of the page element that shows a panic.
pub const PANIC_ELEMENT_ID: &str = "umr-panic";
/// Id of the page's `<input type="file">` that the "Open file..." button opens.
pub const FILE_INPUT_ID: &str = "umr-file-input";

/// What the handle and the running app share (the page is single-threaded).
#[derive(Default)]
struct Shared {
    inbox: FileInbox,
    ctx: Option<egui::Context>,
    status: PageStatus,
    #[cfg(feature = "test-hooks")]
    panic_requested: bool,
    segment_requested: bool,
    cancel_requested: bool,
    policy_load_requested: bool,
    policy_predict_requested: Option<u64>,
    play_with_policy_requested: Option<bool>,
    robot_requests: Vec<RobotRequest>,
}

/// What the page asked of the Robot panel, done at the next frame.
enum RobotRequest {
    Connect(String),
    Preview,
    Execute,
    Confirm,
    EStop,
}

/// The running viewer, as JavaScript sees it.
#[wasm_bindgen]
pub struct WebHandle {
    runner: eframe::WebRunner,
    shared: Rc<RefCell<Shared>>,
}

#[wasm_bindgen]
impl WebHandle {
    /// Install the panic reporting and the console logger; nothing runs until [`Self::start`].
    #[wasm_bindgen(constructor)]
    #[must_use]
    #[allow(clippy::new_without_default)]
    pub fn new() -> Self {
        install_panic_banner();
        // A second handle on the same page finds the logger installed; that is fine.
        let _ = eframe::WebLogger::init(log::LevelFilter::Warn);
        Self {
            runner: eframe::WebRunner::new(),
            shared: Rc::new(RefCell::new(Shared::default())),
        }
    }

    /// Start the viewer on `canvas`.
    pub async fn start(&self, canvas: web_sys::HtmlCanvasElement) -> Result<(), JsValue> {
        let shared = Rc::clone(&self.shared);
        self.runner
            .start(
                canvas,
                eframe::WebOptions::default(),
                Box::new(move |cc| {
                    shared.borrow_mut().ctx = Some(cc.egui_ctx.clone());
                    Ok(Box::new(WebApp {
                        viewer: ViewerApp::new(ViewerState::default()),
                        shared,
                    }))
                }),
            )
            .await
    }

    /// Open an episode from bytes (the page's file picker, its bundled sample); a bad file shows
    /// the error panel and the open episode stays.
    pub fn open_bytes(&self, name: &str, bytes: Vec<u8>) {
        self.deliver(name, Ok(bytes));
    }

    /// Report that the page could not get a file's bytes (e.g. the sample's HTTP status).
    pub fn open_failed(&self, name: &str, reason: &str) {
        self.deliver(name, Err(ReadError(reason.to_string())));
    }

    /// The viewer's state as JSON: the fields of [`PageStatus`] (`episode`, `frames`, `frame`,
    /// `rendered_frame`, `error`, `view_rect_css_px`, `backend`, `first_frame_ms`, ...).
    #[must_use]
    pub fn state_json(&self) -> String {
        self.shared
            .try_borrow()
            .ok()
            .and_then(|s| serde_json::to_string(&s.status).ok())
            .unwrap_or_else(|| "null".to_string())
    }

    /// Whether Rust panicked (the viewer then stops; the page shows the message).
    #[must_use]
    pub fn has_panicked(&self) -> bool {
        self.runner.has_panicked()
    }

    /// The panic message, if Rust panicked.
    #[must_use]
    pub fn panic_message(&self) -> Option<String> {
        self.runner.panic_summary().map(|s| s.message())
    }

    /// Start the motion-aware segmentation of the open episode (what "Compute foreground" does);
    /// it runs in the page's Web Worker, and `state_json` reports its progress
    /// (`segmentation_progress`) and where it runs (`segmentation_runner`).
    pub fn compute_foreground(&self) {
        self.request(|shared| shared.segment_requested = true);
    }

    /// Cancel a running segmentation (what its Cancel button does).
    pub fn cancel_foreground(&self) {
        self.request(|shared| shared.cancel_requested = true);
    }

    /// Load the bundled policy checkpoint (what opening the Policy panel does): fetched from
    /// `policy/` beside the page, only now. `state_json` reports `policy_loaded` and
    /// `policy_error`.
    pub fn load_policy(&self) {
        self.request(|shared| shared.policy_load_requested = true);
    }

    /// Predict a chunk at the current frame with `seed` (the Policy panel's Run to end), once
    /// the checkpoint is loaded; `state_json` reports the frame, the step, the latency and the
    /// World–Ego consistency (`policy_*`).
    pub fn predict_policy(&self, seed: u32) {
        self.request(|shared| shared.policy_predict_requested = Some(u64::from(seed)));
    }

    /// Play the episode with "Predict while playing" on (`true`), or stop both (`false`);
    /// `state_json` reports the predictions made and frames skipped (`policy_played`) and the
    /// longest time one frame spent predicting (`policy_longest_frame_ms`).
    pub fn play_with_policy(&self, on: bool) {
        self.request(move |shared| shared.play_with_policy_requested = Some(on));
    }

    /// Connect the Robot panel to a robot link at `url` (its Connect button).
    pub fn robot_connect(&self, url: &str) {
        let url = url.to_owned();
        self.request(move |shared| shared.robot_requests.push(RobotRequest::Connect(url)));
    }

    /// Preview the demonstration from the current frame re-anchored at the robot (its Preview
    /// button); `state_json` reports `robot.preview_points` and `robot.verdict`.
    pub fn robot_preview(&self) {
        self.request(|shared| shared.robot_requests.push(RobotRequest::Preview));
    }

    /// Ask to execute the preview (its Execute... button): Confirm is asked for.
    pub fn robot_execute(&self) {
        self.request(|shared| shared.robot_requests.push(RobotRequest::Execute));
    }

    /// Answer Confirm: arm if needed and send; `robot.progress` and `robot.executed` follow.
    pub fn robot_confirm(&self) {
        self.request(|shared| shared.robot_requests.push(RobotRequest::Confirm));
    }

    /// The e-stop (its E-STOP button, or Esc).
    pub fn robot_estop(&self) {
        self.request(|shared| shared.robot_requests.push(RobotRequest::EStop));
    }

    /// Make the viewer panic in its next frame: how the browser test checks that a panic is
    /// reported on the page rather than freezing it. Only in a build with the `test-hooks`
    /// feature.
    #[cfg(feature = "test-hooks")]
    pub fn debug_panic(&self) {
        self.request(|shared| shared.panic_requested = true);
    }

    /// Load the segmentation worker of the next runs from `url` instead of `umr_worker.js`: how
    /// the browser test makes the worker fail to start, to check that the teacher then runs in
    /// the page. Only in a build with the `test-hooks` feature.
    #[cfg(feature = "test-hooks")]
    pub fn debug_worker_script(&self, url: &str) {
        umr_app::viewer::segment_job::set_worker_script(url);
    }

    /// Stop the viewer and release the canvas.
    pub fn destroy(&self) {
        self.runner.destroy();
    }

    /// Leave a request for the next UI frame and wake it.
    fn request(&self, set: impl FnOnce(&mut Shared)) {
        if let Ok(mut shared) = self.shared.try_borrow_mut() {
            set(&mut shared);
            if let Some(ctx) = &shared.ctx {
                ctx.request_repaint();
            }
        }
    }

    fn deliver(&self, name: &str, bytes: Result<Vec<u8>, ReadError>) {
        let shared = self.shared.borrow();
        shared.inbox.push(name, bytes);
        if let Some(ctx) = &shared.ctx {
            ctx.request_repaint();
        }
    }
}

/// The viewer plus what the page needs from each frame.
struct WebApp {
    viewer: ViewerApp,
    shared: Rc<RefCell<Shared>>,
}

impl eframe::App for WebApp {
    fn ui(&mut self, ui: &mut egui::Ui, frame: &mut eframe::Frame) {
        let (incoming, segment_requested, cancel_requested, policy_load, policy_predict) = {
            let mut shared = self.shared.borrow_mut();
            #[cfg(feature = "test-hooks")]
            assert!(
                !shared.panic_requested,
                "panic requested by the page (WebHandle.debug_panic)"
            );
            let segment = std::mem::take(&mut shared.segment_requested);
            let cancel = std::mem::take(&mut shared.cancel_requested);
            let load = std::mem::take(&mut shared.policy_load_requested);
            // A prediction waits for the checkpoint.
            let predict = if self.viewer.policy_status().loaded {
                shared.policy_predict_requested.take()
            } else {
                None
            };
            (shared.inbox.drain(), segment, cancel, load, predict)
        };
        let robot_requests = std::mem::take(&mut self.shared.borrow_mut().robot_requests);
        let play_with_policy = if self.viewer.policy_status().loaded {
            self.shared.borrow_mut().play_with_policy_requested.take()
        } else {
            None
        };
        if let Some(on) = play_with_policy {
            let (panel, state) = self.viewer.policy_panel_mut();
            panel.set_predict_while_playing(on);
            state.set_playing(on);
        }
        for request in robot_requests {
            let (panel, state, chunk) = self.viewer.robot_panel_mut();
            let now = web_time::Instant::now();
            match request {
                RobotRequest::Connect(url) => {
                    panel.set_url(&url);
                    panel.connect(Some(ui.ctx()));
                }
                RobotRequest::Preview => panel.preview(state, chunk),
                RobotRequest::Execute => panel.request_execute(),
                RobotRequest::Confirm => panel.confirm(now),
                RobotRequest::EStop => panel.estop(now),
            }
        }
        let inbox = self.viewer.inbox();
        for file in incoming {
            inbox.push(&file.name, file.bytes);
        }
        if segment_requested {
            self.viewer.start_segmentation();
        }
        if cancel_requested {
            self.viewer.cancel_segmentation();
        }
        if policy_load {
            self.viewer.policy_panel_mut().0.load_bundled(ui.ctx());
        }
        if let Some(seed) = policy_predict {
            let (panel, state) = self.viewer.policy_panel_mut();
            panel.set_seed(seed);
            panel.run_to_end(state);
        }
        let render_state = frame.wgpu_render_state().cloned();
        self.viewer.show(ui, render_state.as_ref());
        if self.viewer.take_pick_file_request() {
            open_file_picker();
        }
        let now_ms = web_sys::window()
            .and_then(|w| w.performance())
            .map_or(0.0, |p| p.now());
        let mut shared = self.shared.borrow_mut();
        shared.status.update(&self.viewer, now_ms);
        shared.status.backend = render_state
            .as_ref()
            .map(|r| format!("{:?}", r.adapter.get_info().backend));
    }
}

/// Click the page's file input (allowed: the user just clicked "Open file...").
fn open_file_picker() {
    let input = web_sys::window()
        .and_then(|w| w.document())
        .and_then(|d| d.get_element_by_id(FILE_INPUT_ID))
        .and_then(|e| e.dyn_into::<web_sys::HtmlElement>().ok());
    if let Some(input) = input {
        input.click();
    } else {
        log::error!("the page has no #{FILE_INPUT_ID} element to pick files with");
    }
}

/// Chain a panic hook that writes the message into `#umr-panic` and unhides it; eframe's runner
/// (installed after it) stops the app and logs the panic to the console.
fn install_panic_banner() {
    let previous = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        previous(info);
        let Some(document) = web_sys::window().and_then(|w| w.document()) else {
            return;
        };
        if let Some(element) = document.get_element_by_id(PANIC_ELEMENT_ID) {
            element.set_text_content(Some(&format!(
                "UMR Studio stopped: {info}. Reload the page to start again; the browser console \
                 has the details."
            )));
            let _ = element.remove_attribute("hidden");
        }
        if let Some(body) = document.body() {
            let _ = body.set_attribute("data-umr-panicked", "true");
        }
    }));
}
