//! Motion-aware segmentation run from the viewer without freezing it: natively on a worker
//! thread (frames in parallel), in the browser a bounded batch of frames per UI frame on the
//! page's thread.
//! Either way it reports progress and can be cancelled; the result arrives as a
//! [`Segmentation`] for the episode it was started on.

use std::sync::Arc;

use umr_core::episode::Episode;
use umr_core::segmentation::{Segmentation, SegmentationError, TeacherConfig, TeacherRun};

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
    use std::sync::Arc;

    use super::{Episode, JobState, TeacherConfig, TeacherRun};

    /// Nearest-neighbour queries per UI frame: a fraction of a second of work in the page.
    const QUERIES_PER_POLL: usize = 300_000;

    pub struct Inner {
        run: Option<TeacherRun>,
        frames_per_poll: usize,
    }

    impl Inner {
        pub fn start(episode: Arc<Episode>, config: TeacherConfig) -> Self {
            // The config was validated by `SegmentJob::start`.
            let run = TeacherRun::new(episode, config).ok();
            let per_frame = run
                .as_ref()
                .map_or(1, |r| r.comotion_queries() / r.progress().1.max(1));
            Self {
                frames_per_poll: (QUERIES_PER_POLL / per_frame.max(1)).max(1),
                run,
            }
        }

        /// A bounded batch of frames per UI frame keeps the page responsive.
        pub fn poll(&mut self) -> JobState {
            let Some(run) = self.run.as_mut() else {
                return JobState::Stopped("cancelled".into());
            };
            if run.step(self.frames_per_poll) {
                match self.run.take() {
                    Some(run) => JobState::Finished(Box::new(run.finish())),
                    None => JobState::Stopped("cancelled".into()),
                }
            } else {
                let (done, total) = run.progress();
                JobState::Running(done, total)
            }
        }

        pub fn cancel(&mut self) {
            self.run = None;
        }
    }
}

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

    /// Progress, or the result.
    pub fn poll(&mut self) -> JobState {
        self.inner.poll()
    }

    /// Ask the job to stop; the next poll reports it stopped.
    pub fn cancel(&mut self) {
        self.inner.cancel();
    }
}
