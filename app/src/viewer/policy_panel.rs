//! The Policy panel: load a checkpoint (the bundled one by default, loaded the first time the
//! panel is opened), predict a chunk at the current frame with a seed, and look inside the
//! flow: Step shows one Euler step at a time (τ shown), Run to end the finished chunk. Both
//! streams are drawn in W beside the demonstration's own chunk: the World stream's poses as
//! they are, the Ego stream's mapped by `C_t` (paper eq. 10's Φ); they coincide when the streams
//! agree. A plot shows the bridge residual after every step (eq. 11's `G^E` against `G^W`), and
//! the points `PriorSeg` marks foreground can be drawn over the cloud, next to the teacher's
//! colouring. "Predict while playing" predicts at each new frame during playback and skips the
//! frames that went by while it computed.
//!
//! Inference runs on the UI thread (the page has no other): about 40 ms natively
//! (BENCHMARKS.md), a few times that in the page. While playing, a prediction is spread over
//! frames so that none waits for a whole one: `PriorSeg` and the encoders in the frame it
//! starts, then one Euler step per frame; the finished chunk is shown at once, and the next
//! prediction starts at the frame then shown. Predict, Step and Run to end compute at once.

use egui_plot::{Legend, Line, Plot, PlotPoints};
use umr_core::policy::batch::{Observation, pose_of};
use umr_core::policy::chunk_targets::chunk_targets;
use umr_core::policy::evaluation::mean_translation_error_m;
use umr_core::policy::flow_matching::EULER_STEPS;
use umr_core::policy::infer::{ChunkDistance, FlowState, Inference, Prediction};

use std::rc::Rc;

use umr_core::policy::model::Policy;

use super::policy_source::{BundledLoad, LoadedPolicy};
use super::state::ViewerState;
use crate::render::scene::PolicyOverlay;

/// A prediction and every state of its flow.
struct Shown {
    frame: usize,
    seed: u64,
    episode_revision: u64,
    states: Vec<FlowState>,
    prediction: Prediction,
    cloud_indices: Vec<usize>,
    world_from_ee: umr_core::geometry::se3::Pose,
    latency_ms: f64,
    /// The state drawn (0 the prior … `EULER_STEPS`).
    step: usize,
    /// Mean translation error (m) of the finished Ego chunk against the demonstration's own.
    demo_error_m: Option<f64>,
}

/// A prediction being computed across frames while playing (see the module docs).
struct Pending {
    frame: usize,
    seed: u64,
    episode_revision: u64,
    inference: Inference<Rc<Policy>>,
    states: Vec<FlowState>,
    cloud_indices: Vec<usize>,
    world_from_ee: umr_core::geometry::se3::Pose,
    /// Time spent computing it, summed over its frames.
    compute_s: f64,
}

/// What the page and the tests read of the panel.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PolicyStatus {
    /// Whether a checkpoint is loaded.
    pub loaded: bool,
    /// The frame of the prediction shown, if any.
    pub frame: Option<usize>,
    /// Its Euler step shown.
    pub step: usize,
    /// How long the last prediction took (ms).
    pub latency_ms: Option<f64>,
    /// World–Ego consistency of the prediction shown (m).
    pub consistency_m: Option<f64>,
    /// Mean Ego translation error against the demonstration's chunk (m).
    pub demo_error_m: Option<f64>,
    /// Predictions made while playing, and frames skipped meanwhile.
    pub played: (usize, usize),
    /// Whether a prediction is being computed across frames.
    pub pending: bool,
    /// The longest time one frame spent predicting while playing (ms).
    pub longest_frame_ms: Option<f64>,
}

/// The Policy panel.
#[derive(Default)]
pub struct PolicyPanel {
    bundled: BundledLoad,
    model: Option<LoadedPolicy>,
    load_error: Option<String>,
    seed: u64,
    shown: Option<Shown>,
    predict_while_playing: bool,
    show_prior_seg: bool,
    /// Predictions while playing, and frames skipped.
    played: (usize, usize),
    /// The frame of the last prediction made while playing.
    last_played: Option<usize>,
    /// The prediction being computed while playing.
    pending: Option<Pending>,
    /// The longest time one frame spent predicting while playing (s).
    longest_frame_s: Option<f64>,
}

impl PolicyPanel {
    /// Start loading the bundled checkpoint (the panel does this when it is first opened).
    pub fn load_bundled(&mut self, ctx: &egui::Context) {
        self.bundled.start(ctx);
        self.poll();
    }

    fn poll(&mut self) {
        match self.bundled.take() {
            Some(Ok(model)) if self.model.is_none() => self.model = Some(model),
            Some(Err(error)) => self.load_error = Some(error),
            _ => {}
        }
    }

    /// The panel's state, for the page and the tests.
    #[must_use]
    pub fn status(&self) -> PolicyStatus {
        PolicyStatus {
            loaded: self.model.is_some(),
            frame: self.shown.as_ref().map(|s| s.frame),
            step: self.shown.as_ref().map_or(0, |s| s.step),
            latency_ms: self.shown.as_ref().map(|s| s.latency_ms),
            consistency_m: self
                .shown
                .as_ref()
                .map(|s| s.prediction.consistency.translation_m),
            demo_error_m: self.shown.as_ref().and_then(|s| s.demo_error_m),
            played: self.played,
            pending: self.pending.is_some(),
            longest_frame_ms: self.longest_frame_s.map(|s| s * 1e3),
        }
    }

    /// The finished Ego chunk of the prediction shown (`E_t`-relative poses and gripper) and its
    /// frame: what the Robot panel can send.
    #[must_use]
    pub fn ego_chunk(&self) -> Option<(usize, Vec<umr_core::geometry::Action>)> {
        let shown = self.shown.as_ref()?;
        let actions = shown
            .prediction
            .ego
            .iter()
            .map(|v| umr_core::geometry::Action {
                pose: pose_of(v),
                gripper: f64::from(v[9]).clamp(0.0, 1.0),
            })
            .collect();
        Some((shown.frame, actions))
    }

    /// The loaded checkpoint, if any.
    #[must_use]
    pub fn loaded(&self) -> Option<&LoadedPolicy> {
        self.model.as_ref()
    }

    /// The error of the last load, if it failed.
    #[must_use]
    pub fn load_error(&self) -> Option<&str> {
        self.load_error.as_deref()
    }

    /// Set the seed of the next prediction.
    pub fn set_seed(&mut self, seed: u64) {
        self.seed = seed;
    }

    /// Turn "predict while playing" on or off.
    pub fn set_predict_while_playing(&mut self, on: bool) {
        self.predict_while_playing = on;
        self.played = (0, 0);
        self.last_played = None;
        self.pending = None;
        self.longest_frame_s = None;
    }

    /// Draw `PriorSeg`'s foreground over the cloud, or not.
    pub fn set_show_prior_seg(&mut self, on: bool, state: &mut ViewerState) {
        self.show_prior_seg = on;
        self.publish(state);
    }

    fn is_current(&self, state: &ViewerState) -> bool {
        self.shown.as_ref().is_some_and(|s| {
            s.frame == state.frame()
                && s.seed == self.seed
                && s.episode_revision == state.episode_revision()
        })
    }

    /// Predict at the current frame (all steps computed, `step` of them shown).
    fn predict(&mut self, state: &mut ViewerState, step: usize) {
        let (Some(model), Some(episode)) = (&self.model, state.episode()) else {
            return;
        };
        let frame = state.frame();
        let started = web_time::Instant::now();
        let config = model.policy.config();
        let observation = Observation::from_episode(episode, frame, config, self.seed);
        let cloud_indices = observation.cloud_indices.clone();
        let world_from_ee = observation.world_from_ee;
        let result = Inference::new(
            Rc::clone(&model.policy),
            model.meta.stats(),
            observation,
            self.seed,
        )
        .and_then(Inference::finish_with_history);
        let latency_ms = started.elapsed().as_secs_f64() * 1e3;
        match result {
            Ok((states, prediction)) => {
                let demo_error_m = demo_error_m(episode, frame, &prediction);
                self.shown = Some(Shown {
                    frame,
                    seed: self.seed,
                    episode_revision: state.episode_revision(),
                    states,
                    prediction,
                    cloud_indices,
                    world_from_ee,
                    latency_ms,
                    step: step.min(EULER_STEPS),
                    demo_error_m,
                });
            }
            Err(error) => state.set_error(format!("policy at frame {frame}: {error}")),
        }
        self.publish(state);
    }

    /// Predict at the current frame and show the finished chunk.
    pub fn run_to_end(&mut self, state: &mut ViewerState) {
        if self.is_current(state) {
            if let Some(shown) = &mut self.shown {
                shown.step = EULER_STEPS;
            }
            self.publish(state);
        } else {
            self.predict(state, EULER_STEPS);
        }
    }

    /// Show the next Euler step (a new prediction at the current frame starts at step 1).
    pub fn step(&mut self, state: &mut ViewerState) {
        if self.is_current(state) {
            if let Some(shown) = &mut self.shown {
                shown.step = (shown.step + 1).min(EULER_STEPS);
            }
            self.publish(state);
        } else {
            self.predict(state, 1);
        }
    }

    /// Forget the prediction and take it off the view.
    pub fn clear(&mut self, state: &mut ViewerState) {
        self.shown = None;
        self.publish(state);
    }

    /// Hand the shown state to the view.
    fn publish(&self, state: &mut ViewerState) {
        let overlay = self.shown.as_ref().and_then(|shown| {
            if shown.episode_revision != state.episode_revision() {
                return None;
            }
            let at = shown.states.get(shown.step)?;
            let c = shown.world_from_ee;
            let foreground = match (self.show_prior_seg, state.episode()) {
                (true, Some(episode)) => {
                    let points = episode.frame_points(shown.frame);
                    shown
                        .cloud_indices
                        .iter()
                        .zip(&shown.prediction.foreground)
                        .filter(|(_, p)| **p >= 0.5)
                        .filter_map(|(&i, _)| points.get(i).copied())
                        .collect()
                }
                _ => Vec::new(),
            };
            Some(PolicyOverlay {
                world_from_ee: c,
                world: at.physical[0].iter().map(pose_of).collect(),
                ego_in_world: at.physical[1].iter().map(|v| c * pose_of(v)).collect(),
                foreground,
            })
        });
        state.set_policy_overlay(overlay);
    }

    /// Called every frame by the viewer, open or not: predicts while playing.
    pub fn tick(&mut self, state: &mut ViewerState) {
        self.poll();
        if self
            .shown
            .as_ref()
            .is_some_and(|s| s.episode_revision != state.episode_revision())
        {
            self.clear(state);
        }
        if !(self.predict_while_playing && state.playing() && self.model.is_some()) {
            self.pending = None;
            return;
        }
        let started = web_time::Instant::now();
        if self.pending.is_some() {
            self.advance_pending(state);
        } else {
            let frame = state.frame();
            if self.last_played == Some(frame) {
                return;
            }
            if let Some(last) = self.last_played
                && frame > last + 1
            {
                self.played.1 += frame - last - 1;
            }
            self.last_played = Some(frame);
            self.start_pending(state);
        }
        let spent_s = started.elapsed().as_secs_f64();
        self.longest_frame_s = Some(self.longest_frame_s.map_or(spent_s, |l| l.max(spent_s)));
    }

    /// Start a prediction at the current frame: `PriorSeg`, the encoders, the prior.
    fn start_pending(&mut self, state: &mut ViewerState) {
        let (Some(model), Some(episode)) = (&self.model, state.episode()) else {
            return;
        };
        let started = web_time::Instant::now();
        let frame = state.frame();
        let observation =
            Observation::from_episode(episode, frame, model.policy.config(), self.seed);
        let cloud_indices = observation.cloud_indices.clone();
        let world_from_ee = observation.world_from_ee;
        match Inference::new(
            Rc::clone(&model.policy),
            model.meta.stats(),
            observation,
            self.seed,
        ) {
            Ok(inference) => {
                let states = vec![inference.state()];
                self.pending = Some(Pending {
                    frame,
                    seed: self.seed,
                    episode_revision: state.episode_revision(),
                    inference,
                    states,
                    cloud_indices,
                    world_from_ee,
                    compute_s: started.elapsed().as_secs_f64(),
                });
            }
            Err(error) => state.set_error(format!("policy at frame {frame}: {error}")),
        }
    }

    /// One Euler step of the prediction in progress; the last one shows it.
    fn advance_pending(&mut self, state: &mut ViewerState) {
        let Some(pending) = &mut self.pending else {
            return;
        };
        let started = web_time::Instant::now();
        let frame = pending.frame;
        match pending.inference.step() {
            Ok(true) => pending.states.push(pending.inference.state()),
            Ok(false) => {}
            Err(error) => {
                self.pending = None;
                state.set_error(format!("policy at frame {frame}: {error}"));
                return;
            }
        }
        pending.compute_s += started.elapsed().as_secs_f64();
        if pending.inference.steps_taken() < EULER_STEPS {
            return;
        }
        let Some(pending) = self.pending.take() else {
            return;
        };
        if pending.episode_revision != state.episode_revision() {
            return;
        }
        match pending.inference.finish() {
            Ok(prediction) => {
                let demo_error_m = state
                    .episode()
                    .and_then(|episode| demo_error_m(episode, frame, &prediction));
                self.shown = Some(Shown {
                    frame,
                    seed: pending.seed,
                    episode_revision: pending.episode_revision,
                    states: pending.states,
                    prediction,
                    cloud_indices: pending.cloud_indices,
                    world_from_ee: pending.world_from_ee,
                    latency_ms: pending.compute_s * 1e3,
                    step: EULER_STEPS,
                    demo_error_m,
                });
                self.played.0 += 1;
            }
            Err(error) => state.set_error(format!("policy at frame {frame}: {error}")),
        }
        self.publish(state);
    }

    /// Draw the panel.
    pub fn ui(&mut self, state: &mut ViewerState, ui: &mut egui::Ui) {
        let response = egui::CollapsingHeader::new("Policy")
            .default_open(false)
            .show(ui, |ui| self.body(state, ui));
        if response.body_returned.is_some() && !self.bundled.started() && self.model.is_none() {
            self.load_bundled(ui.ctx());
        }
    }

    fn body(&mut self, state: &mut ViewerState, ui: &mut egui::Ui) {
        match (&self.model, &self.load_error) {
            (Some(model), _) => {
                ui.label(format!(
                    "{}: {} parameters, H = {}",
                    model.name,
                    model.parameters,
                    model.policy.config().horizon
                ));
            }
            (None, Some(error)) => {
                ui.colored_label(egui::Color32::from_rgb(230, 80, 80), error);
            }
            (None, None) => {
                ui.horizontal(|ui| {
                    ui.spinner();
                    ui.label("loading the bundled checkpoint...");
                });
            }
        }
        #[cfg(not(target_arch = "wasm32"))]
        if ui.button("Load checkpoint folder...").clicked()
            && let Some(dir) = rfd::FileDialog::new().pick_folder()
        {
            match super::policy_source::from_dir(&dir) {
                Ok(model) => {
                    self.model = Some(model);
                    self.load_error = None;
                    self.clear(state);
                }
                Err(error) => self.load_error = Some(error),
            }
        }
        if self.model.is_none() || state.episode().is_none() {
            return;
        }
        ui.add(
            egui::DragValue::new(&mut self.seed)
                .range(0..=u64::from(u32::MAX))
                .prefix("seed "),
        );
        ui.horizontal(|ui| {
            if ui.button("Predict").clicked() {
                self.predict(state, EULER_STEPS);
            }
            if ui.button("Step").clicked() {
                self.step(state);
            }
            if ui.button("Run to end").clicked() {
                self.run_to_end(state);
            }
            if ui.button("Clear").clicked() {
                self.clear(state);
            }
        });
        let mut playing = self.predict_while_playing;
        if ui.checkbox(&mut playing, "Predict while playing").changed() {
            self.set_predict_while_playing(playing);
        }
        if self.predict_while_playing {
            ui.label(format!(
                "{} predicted, {} frames skipped; longest frame {}",
                self.played.0,
                self.played.1,
                self.longest_frame_s
                    .map_or("-".to_owned(), |s| format!("{:.0} ms", s * 1e3))
            ));
        }
        let mut prior_seg = self.show_prior_seg;
        if ui
            .checkbox(&mut prior_seg, "Show PriorSeg foreground (pink)")
            .changed()
        {
            self.set_show_prior_seg(prior_seg, state);
        }
        let Some(shown) = &self.shown else {
            ui.weak("red: World stream, magenta: Ego stream mapped by C_t");
            return;
        };
        readout(shown, ui);
    }
}

/// Mean translation error (m) of a finished Ego chunk at `frame` against the demonstration's
/// own chunk there.
fn demo_error_m(
    episode: &umr_core::episode::Episode,
    frame: usize,
    prediction: &Prediction,
) -> Option<f64> {
    chunk_targets(
        episode.world_from_ee(),
        episode.gripper(),
        frame,
        prediction.ego.len(),
    )
    .ok()
    .and_then(|targets| mean_translation_error_m(&prediction.ego, &targets.ego, &targets.mask))
}

/// What the shown prediction says: its step and τ, latency, residuals, the plot.
fn readout(shown: &Shown, ui: &mut egui::Ui) {
    let at = &shown.states[shown.step.min(shown.states.len() - 1)];
    ui.label(format!(
        "frame {}, step {}/{EULER_STEPS}, τ = {:.1}; {:.0} ms",
        shown.frame, shown.step, at.tau, shown.latency_ms
    ));
    ui.label(format!(
        "bridge residual {:.2} mm, {:.2}°",
        at.residual.translation_m * 1e3,
        at.residual.rotation_rad.to_degrees()
    ));
    let c = shown.prediction.consistency;
    ui.label(format!(
        "World–Ego consistency {:.2} mm, {:.2}°",
        c.translation_m * 1e3,
        c.rotation_rad.to_degrees()
    ));
    if let Some(error) = shown.demo_error_m {
        ui.label(format!(
            "Ego chunk vs the demonstration: {:.2} cm mean",
            error * 1e2
        ));
    }
    let points = |pick: fn(&ChunkDistance) -> f64| {
        shown
            .states
            .iter()
            .enumerate()
            .map(|(k, s)| [k as f64, pick(&s.residual)])
            .collect::<PlotPoints>()
    };
    Plot::new("umr_policy_residual")
        .legend(Legend::default())
        .height(110.0)
        .show(ui, |plot| {
            plot.line(Line::new(
                "bridge residual mm",
                points(|d| d.translation_m * 1e3),
            ));
            plot.line(Line::new(
                "bridge residual deg",
                points(|d| d.rotation_rad.to_degrees()),
            ));
            plot.vline(egui_plot::VLine::new("shown", shown.step as f64));
        });
}
