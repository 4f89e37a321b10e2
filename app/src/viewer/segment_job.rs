//! Motion-aware segmentation run from the viewer without freezing it: natively on a worker
//! thread (frames in parallel); in the browser in a module Web Worker (`umr_worker.js`, the
//! same wasm module: the episode goes there as NPZ bytes and the layers come back as NPZ
//! bytes, `umr_web::worker`), and where no worker can start, a bounded batch of frames per UI
//! frame on the page's thread.
//! Either way it reports progress and can be cancelled; the result arrives as a
//! [`Segmentation`] for the episode it was started on.

use std::sync::Arc;

use umr_core::episode::Episode;
use umr_core::segmentation::{Segmentation, SegmentationError, TeacherConfig, TeacherRun};

/// Where the teacher runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Runner {
    /// A native thread (frames in parallel).
    Thread,
    /// The page's Web Worker, at full speed off the page's thread.
    Worker,
    /// The page's thread, a bounded batch of frames per UI frame (where no worker can start).
    Page,
}

impl Runner {
    /// `thread`, `worker` or `page`.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::Thread => "thread",
            Self::Worker => "worker",
            Self::Page => "page",
        }
    }
}

/// What a poll of the job found.
#[derive(Debug)]
pub enum JobState {
    /// Still running: frames done and frames in all.
    Running(usize, usize),
    /// Done.
    Finished(Box<Segmentation>),
    /// Cancelled, or the worker failed.
    Stopped(String),
}

#[cfg(not(target_arch = "wasm32"))]
mod imp {
    /// Frames per step: small, so that Cancel is quick.
    const FRAMES_PER_STEP: usize = 4;

    use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
    use std::sync::{Arc, mpsc};

    use super::{Episode, JobState, TeacherConfig, TeacherRun};

    pub struct Inner {
        done: Arc<AtomicUsize>,
        total: usize,
        cancel: Arc<AtomicBool>,
        result: mpsc::Receiver<JobState>,
    }

    impl Inner {
        pub fn start(episode: Arc<Episode>, config: TeacherConfig) -> Self {
            let done = Arc::new(AtomicUsize::new(0));
            let cancel = Arc::new(AtomicBool::new(false));
            let (send, result) = mpsc::channel();
            let total = episode.frames();
            let (worker_done, worker_cancel) = (Arc::clone(&done), Arc::clone(&cancel));
            std::thread::spawn(move || {
                let mut run = match TeacherRun::new(episode, config) {
                    Ok(run) => run,
                    Err(error) => {
                        let _ = send.send(JobState::Stopped(error.to_string()));
                        return;
                    }
                };
                loop {
                    if worker_cancel.load(Ordering::Relaxed) {
                        let _ = send.send(JobState::Stopped("cancelled".into()));
                        return;
                    }
                    let finished = run.step(FRAMES_PER_STEP);
                    worker_done.store(run.progress().0, Ordering::Relaxed);
                    if finished {
                        break;
                    }
                }
                let _ = send.send(JobState::Finished(Box::new(run.finish())));
            });
            Self {
                done,
                total,
                cancel,
                result,
            }
        }

        #[allow(clippy::unused_self)] // the same signature as the browser's
        pub fn runner(&self) -> super::Runner {
            super::Runner::Thread
        }

        pub fn poll(&mut self) -> JobState {
            match self.result.try_recv() {
                Ok(state) => state,
                Err(mpsc::TryRecvError::Empty) => {
                    JobState::Running(self.done.load(Ordering::Relaxed), self.total)
                }
                Err(mpsc::TryRecvError::Disconnected) => {
                    JobState::Stopped("the segmentation worker stopped unexpectedly".into())
                }
            }
        }

        pub fn cancel(&mut self) {
            self.cancel.store(true, Ordering::Relaxed);
        }
    }
}

#[cfg(target_arch = "wasm32")]
mod imp {
    use std::cell::RefCell;
    use std::rc::Rc;
    use std::sync::Arc;

    use umr_core::episode::npz::read_npz_arrays;
    use umr_core::episode::{Compression, write_npz_bytes};
    use wasm_bindgen::JsCast as _;
    use wasm_bindgen::JsValue;
    use wasm_bindgen::closure::Closure;

    use super::{Episode, JobState, Runner, Segmentation, TeacherConfig, TeacherRun};

    /// The worker script, relative to the page (`web/build.sh` puts it next to `umr_web.js`).
    pub const WORKER_SCRIPT: &str = "./umr_worker.js";

    thread_local! {
        /// The script the next job's worker loads ([`WORKER_SCRIPT`] unless a test changed it).
        static SCRIPT: RefCell<String> = RefCell::new(WORKER_SCRIPT.to_string());
    }

    /// Load the next jobs' worker from `url` (the browser test points it at a missing script to
    /// exercise running in the page).
    pub fn set_worker_script(url: &str) {
        SCRIPT.with(|script| url.clone_into(&mut script.borrow_mut()));
    }

    /// Nearest-neighbour queries per UI frame when the teacher runs in the page: a fraction of
    /// a second of work.
    const QUERIES_PER_POLL: usize = 300_000;

    /// What the worker's messages left for the next poll.
    #[derive(Default)]
    struct Reports {
        /// Frames done and frames in all, from the last progress message.
        progress: Option<(usize, usize)>,
        /// The result or the failure.
        outcome: Option<JobState>,
        /// The worker failed before it reported any progress: run in the page instead.
        unavailable: Option<String>,
    }

    /// The teacher in a module Web Worker; dropping it terminates the worker.
    struct WorkerRun {
        worker: web_sys::Worker,
        reports: Rc<RefCell<Reports>>,
        _on_message: Closure<dyn FnMut(web_sys::MessageEvent)>,
        _on_error: Closure<dyn FnMut(web_sys::Event)>,
    }

    impl Drop for WorkerRun {
        fn drop(&mut self) {
            self.worker.terminate();
        }
    }

    fn field(object: &JsValue, name: &str) -> JsValue {
        js_sys::Reflect::get(object, &JsValue::from_str(name)).unwrap_or(JsValue::UNDEFINED)
    }

    #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)] // frame counts
    fn count(value: &JsValue) -> usize {
        value.as_f64().map_or(0, |v| v.max(0.0) as usize)
    }

    /// What one message of the worker means for the job.
    fn receive(reports: &mut Reports, data: &JsValue, frames: usize, points_per_frame: usize) {
        let kind = field(data, "kind").as_string().unwrap_or_default();
        match kind.as_str() {
            "progress" => {
                reports.progress =
                    Some((count(&field(data, "done")), count(&field(data, "total"))));
            }
            "done" => {
                let bytes = field(data, "layers")
                    .dyn_into::<js_sys::Uint8Array>()
                    .map(|a| a.to_vec())
                    .unwrap_or_default();
                reports.outcome = Some(
                    read_npz_arrays(&bytes)
                        .and_then(|arrays| {
                            Segmentation::from_layers(frames, points_per_frame, arrays)
                        })
                        .map_or_else(
                            |e| {
                                JobState::Stopped(format!(
                                    "the segmentation worker returned bad layers: {e}"
                                ))
                            },
                            |s| JobState::Finished(Box::new(s)),
                        ),
                );
            }
            _ => {
                let message = field(data, "message")
                    .as_string()
                    .unwrap_or_else(|| format!("unexpected message {kind:?}"));
                if reports.progress.is_none() {
                    reports.unavailable = Some(message);
                } else {
                    reports.outcome = Some(JobState::Stopped(format!(
                        "the segmentation worker failed: {message}"
                    )));
                }
            }
        }
    }

    impl WorkerRun {
        fn start(episode: &Episode, config: &TeacherConfig) -> Result<Self, String> {
            let config = serde_json::to_string(config).map_err(|e| e.to_string())?;
            let bytes = write_npz_bytes(episode, Compression::Stored).map_err(|e| e.to_string())?;
            let options = web_sys::WorkerOptions::new();
            options.set_type(web_sys::WorkerType::Module);
            let script = SCRIPT.with(|script| script.borrow().clone());
            let worker = web_sys::Worker::new_with_options(&script, &options)
                .map_err(|e| format!("{e:?}"))?;
            let reports = Rc::new(RefCell::new(Reports::default()));
            let (frames, points_per_frame) = (episode.frames(), episode.points_per_frame());
            let on_message = {
                let reports = Rc::clone(&reports);
                Closure::<dyn FnMut(web_sys::MessageEvent)>::new(
                    move |event: web_sys::MessageEvent| {
                        if let Ok(mut reports) = reports.try_borrow_mut() {
                            receive(&mut reports, &event.data(), frames, points_per_frame);
                        }
                    },
                )
            };
            let on_error = {
                let reports = Rc::clone(&reports);
                Closure::<dyn FnMut(web_sys::Event)>::new(move |event: web_sys::Event| {
                    event.prevent_default();
                    let message = event.dyn_ref::<web_sys::ErrorEvent>().map_or_else(
                        || format!("cannot load {script}"),
                        web_sys::ErrorEvent::message,
                    );
                    if let Ok(mut reports) = reports.try_borrow_mut() {
                        let data = js_sys::Object::new();
                        let _ = js_sys::Reflect::set(&data, &"kind".into(), &"error".into());
                        let _ = js_sys::Reflect::set(&data, &"message".into(), &message.into());
                        receive(&mut reports, &data, frames, points_per_frame);
                    }
                })
            };
            worker.set_onmessage(Some(on_message.as_ref().unchecked_ref()));
            worker.set_onerror(Some(on_error.as_ref().unchecked_ref()));
            let array = js_sys::Uint8Array::from(bytes.as_slice());
            drop(bytes);
            let message = js_sys::Object::new();
            let set = |key: &str, value: &JsValue| {
                js_sys::Reflect::set(&message, &JsValue::from_str(key), value)
            };
            set("name", &JsValue::from_str("episode.npz"))
                .and_then(|_| set("bytes", &array))
                .and_then(|_| set("config", &JsValue::from_str(&config)))
                .map_err(|e| format!("{e:?}"))?;
            let run = Self {
                worker,
                reports,
                _on_message: on_message,
                _on_error: on_error,
            };
            run.worker
                .post_message_with_transfer(&message, &js_sys::Array::of1(&array.buffer()))
                .map_err(|e| format!("{e:?}"))?;
            Ok(run)
        }
    }

    /// The teacher in the page: a bounded batch of frames per UI frame.
    struct PageRun {
        run: TeacherRun,
        frames_per_poll: usize,
    }

    impl PageRun {
        fn start(episode: Arc<Episode>, config: TeacherConfig) -> Option<Self> {
            // The config was validated by `SegmentJob::start`.
            let run = TeacherRun::new(episode, config).ok()?;
            let per_frame = run.comotion_queries() / run.progress().1.max(1);
            Some(Self {
                frames_per_poll: (QUERIES_PER_POLL / per_frame.max(1)).max(1),
                run,
            })
        }
    }

    enum Run {
        /// In the worker; the episode and settings are kept until it reports progress, in
        /// case it cannot run and the page has to.
        Worker(WorkerRun, Option<(Arc<Episode>, TeacherConfig)>),
        Page(PageRun),
        Over,
    }

    pub struct Inner {
        run: Run,
        runner: Runner,
        total: usize,
    }

    impl Inner {
        pub fn start(episode: Arc<Episode>, config: TeacherConfig) -> Self {
            let total = episode.frames();
            let (run, runner) = match WorkerRun::start(&episode, &config) {
                Ok(worker) => (Run::Worker(worker, Some((episode, config))), Runner::Worker),
                Err(why) => {
                    log::warn!("segmenting in the page: no worker ({why})");
                    let run = PageRun::start(episode, config).map_or(Run::Over, Run::Page);
                    (run, Runner::Page)
                }
            };
            Self { run, runner, total }
        }

        pub fn runner(&self) -> Runner {
            self.runner
        }

        pub fn poll(&mut self) -> JobState {
            match &mut self.run {
                Run::Worker(worker, keep) => {
                    let (progress, outcome, unavailable) = {
                        let mut reports = worker.reports.borrow_mut();
                        (
                            reports.progress,
                            reports.outcome.take(),
                            reports.unavailable.take(),
                        )
                    };
                    if let Some(why) = unavailable {
                        log::warn!("segmenting in the page: the worker could not run ({why})");
                        self.runner = Runner::Page;
                        self.run = keep
                            .take()
                            .and_then(|(episode, config)| PageRun::start(episode, config))
                            .map_or(Run::Over, Run::Page);
                        return JobState::Running(0, self.total);
                    }
                    if progress.is_some() {
                        *keep = None;
                    }
                    if let Some(outcome) = outcome {
                        self.run = Run::Over;
                        return outcome;
                    }
                    let (done, total) = progress.unwrap_or((0, self.total));
                    JobState::Running(done, total)
                }
                Run::Page(page) => {
                    if page.run.step(page.frames_per_poll) {
                        match std::mem::replace(&mut self.run, Run::Over) {
                            Run::Page(page) => JobState::Finished(Box::new(page.run.finish())),
                            _ => JobState::Stopped("cancelled".into()),
                        }
                    } else {
                        let (done, total) = page.run.progress();
                        JobState::Running(done, total)
                    }
                }
                Run::Over => JobState::Stopped("cancelled".into()),
            }
        }

        pub fn cancel(&mut self) {
            self.run = Run::Over;
        }
    }
}

#[cfg(target_arch = "wasm32")]
pub use imp::{WORKER_SCRIPT, set_worker_script};

/// A segmentation in progress for one episode.
pub struct SegmentJob {
    /// The episode revision it was started for (a result for another episode is dropped).
    pub episode_revision: u64,
    inner: imp::Inner,
}

impl SegmentJob {
    /// Start segmenting `episode`.
    ///
    /// # Errors
    /// [`SegmentationError::Config`] for a setting outside its range.
    pub fn start(
        episode: Arc<Episode>,
        episode_revision: u64,
        config: TeacherConfig,
    ) -> Result<Self, SegmentationError> {
        config.validate()?;
        Ok(Self {
            episode_revision,
            inner: imp::Inner::start(episode, config),
        })
    }

    /// Where the teacher runs (in the browser it moves from the worker to the page when the
    /// worker cannot start).
    #[must_use]
    pub fn runner(&self) -> Runner {
        self.inner.runner()
    }

    /// Progress, or the result.
    pub fn poll(&mut self) -> JobState {
        self.inner.poll()
    }

    /// Ask the job to stop; the next poll reports it stopped.
    pub fn cancel(&mut self) {
        self.inner.cancel();
    }
}
