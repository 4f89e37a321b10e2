//! The foreground panel: run the motion-aware segmentation teacher on the open episode
//! ([`super::segment_job`], off the UI thread: a native thread, or the page's Web Worker) with
//! progress and Cancel; a finished run adds its layers to the episode and
//! colours by q. "foreground only" hides the rest of the cloud.

use std::sync::Arc;

use umr_core::episode::layer_names::FOREGROUND;
use umr_core::segmentation::TeacherConfig;

use super::segment_job::{JobState, Runner, SegmentJob};
use super::state::ViewerState;

/// How often the progress of a teacher off the UI thread is redrawn.
const PROGRESS_INTERVAL: std::time::Duration = std::time::Duration::from_millis(100);

/// The foreground panel's state: the running job and what it last reported.
#[derive(Default)]
pub struct ForegroundPanel {
    job: Option<SegmentJob>,
    progress: Option<(usize, usize)>,
    status: Option<String>,
    /// Where the last job ran (the browser test checks the worker took it).
    last_runner: Option<Runner>,
}

impl ForegroundPanel {
    /// Start segmenting the open episode; a running job is cancelled first.
    pub fn start(&mut self, state: &ViewerState) {
        if let Some(job) = &mut self.job {
            job.cancel();
        }
        self.progress = None;
        self.status = None;
        self.job = None;
        let Some(episode) = state.episode() else {
            return;
        };
        match SegmentJob::start(
            Arc::clone(episode),
            state.episode_revision(),
            TeacherConfig::default(),
        ) {
            Ok(job) => self.job = Some(job),
            Err(error) => self.status = Some(error.to_string()),
        }
    }

    /// Whether a segmentation is running, and its progress (frames done, frames).
    #[must_use]
    pub fn progress(&self, state: &ViewerState) -> Option<(usize, usize)> {
        self.job
            .as_ref()
            .map(|_| self.progress.unwrap_or((0, state.frames())))
    }

    /// Where the running or last job ran.
    #[must_use]
    pub fn last_runner(&self) -> Option<Runner> {
        self.last_runner
    }

    /// Cancel the running job, as its Cancel button does.
    pub fn cancel(&mut self) {
        if let Some(job) = &mut self.job {
            job.cancel();
        }
    }

    /// Check on the job; a finished one adds its layers to the open episode (when it is still
    /// the one it ran on) and colours by q.
    pub fn poll(&mut self, state: &mut ViewerState, ctx: &egui::Context) {
        let Some(job) = &mut self.job else {
            return;
        };
        let polled = job.poll();
        self.last_runner = Some(job.runner());
        match polled {
            JobState::Running(done, total) => {
                self.progress = Some((done, total));
                // A thread or a worker needs no UI frames to make progress: a few a second
                // keep the progress bar current and leave the cores to the teacher. In the
                // page the teacher advances only between UI frames.
                match job.runner() {
                    Runner::Thread | Runner::Worker => {
                        ctx.request_repaint_after(PROGRESS_INTERVAL);
                    }
                    Runner::Page => ctx.request_repaint(),
                }
            }
            JobState::Finished(segmentation) => {
                let same_episode = job.episode_revision == state.episode_revision();
                self.job = None;
                self.progress = None;
                match (state.episode(), same_episode) {
                    (Some(episode), true) => {
                        let mut episode = (**episode).clone();
                        match segmentation.apply_to(&mut episode) {
                            Ok(()) => {
                                state.replace_layers(episode);
                                state.color_by_layer(FOREGROUND);
                                self.status = Some("foreground computed".into());
                            }
                            Err(error) => state.set_error(error.to_string()),
                        }
                    }
                    _ => self.status = Some("dropped: another episode is open".into()),
                }
            }
            JobState::Stopped(why) => {
                self.job = None;
                self.progress = None;
                self.status = Some(why);
            }
        }
    }

    /// Draw the panel: compute (progress, cancel), foreground only, colour by q.
    pub fn ui(&mut self, state: &mut ViewerState, ui: &mut egui::Ui) {
        ui.heading("Foreground");
        let has_foreground = state
            .episode()
            .is_some_and(|e| e.layer(FOREGROUND).is_some());
        if let Some((done, total)) = self.progress(state) {
            ui.horizontal(|ui| {
                ui.add(
                    egui::ProgressBar::new(done as f32 / total.max(1) as f32)
                        .desired_width(150.0)
                        .text(format!("segmenting {done}/{total}")),
                );
                if ui.button("Cancel").clicked() {
                    self.cancel();
                }
            });
        } else if ui
            .add_enabled(
                state.episode().is_some(),
                egui::Button::new("Compute foreground"),
            )
            .on_hover_text("motion-aware segmentation (paper eqs. 6-8)")
            .clicked()
        {
            self.start(state);
        }
        if let Some(status) = &self.status {
            ui.small(status.clone());
        }
        if has_foreground {
            ui.horizontal(|ui| {
                let mut coloring = state.layer_coloring().clone();
                ui.checkbox(&mut coloring.foreground_only, "foreground only");
                state.set_layer_coloring(coloring);
                if ui.button("Colour by q").clicked() {
                    state.color_by_layer(FOREGROUND);
                }
            });
        }
    }
}
