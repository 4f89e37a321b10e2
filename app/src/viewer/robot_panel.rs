//! The Robot panel: connect to a robot link (`umr robot`, or a ROS 2 robot behind
//! `rosbridge_server`), see its state, and send it motion — always previewed first.
//!
//! What would be sent is drawn as a ghost path with the safety verdict computed locally (the
//! same checks as the server's gate, [`umr_core::robot::safety`]): the demonstration's Ego
//! Trajectory from the current frame re-anchored at the robot's pose (eq. 4: the same relative
//! motion from wherever the hand is), the Policy panel's Ego chunk, or a teleoperation target
//! offset from the robot's pose. The path is drawn in W through the anchor
//! `world_from_base = C_t · (base_from_ee_now)⁻¹`, which puts the robot's hand on the
//! demonstration's end-effector at the previewed frame; the robot's live pose is drawn through
//! the same anchor, so execution can be watched against the demonstration. Before the first
//! preview the anchor is taken at the frame shown when the robot's pose first arrives.
//!
//! In Teleop, I/K, J/L and U/O move the target ±1 cm along the base's x, y and z (also the
//! drag values); while teleoperating, each move is sent at once.
//!
//! "Policy on the robot's view" closes the loop as `umr drive` does, with a person confirming
//! each chunk: the Policy panel's checkpoint predicts from the robot's latest `/umr/points` and
//! pose ([`crate::robot_link::policy_chunk`]), the first K actions of the Ego chunk are
//! previewed re-anchored at the robot, and after each executed chunk the next is predicted from
//! a view taken after it and put to Confirm again, until the episode succeeds
//! (`/umr/episode_status`) or the person stops. The robot's view is drawn in its own frame,
//! taken as the viewer's W (a simulator's world is the world of its demonstrations), with the
//! robot's hand and the path; New episode asks a simulator behind the link for a seeded one.
//!
//! Execute asks for an explicit Confirm while the preview is shown (arming first if needed).
//! Stop and E-stop are always one click away while connected, and Esc is the e-stop. The
//! heartbeat is sent from the UI thread every 50 ms while commanding: if the UI stalls, the
//! server stops the robot. A dropped connection shows at once and nothing more is sent.

use umr_core::geometry::{Action, Pose, se3};
use umr_core::robot::rosbridge::Level;
use umr_core::robot::trajectory::{Trajectory, TrajectoryPoint};
use web_time::{Duration, Instant};

use super::policy_source::LoadedPolicy;
use super::state::ViewerState;
use crate::render::scene::{PointInstance, RobotOverlay};
use crate::robot_link::policy_chunk::{ChunkRequest, next_chunk};
use crate::robot_link::{LinkEvent, LinkState, RobotLink, RobotState};

/// The default URL: a local `umr robot` or `rosbridge_server`.
pub const DEFAULT_URL: &str = "ws://127.0.0.1:9090";
/// How often the panel wakes the UI while connected (heartbeat, live pose).
const REPAINT: Duration = Duration::from_millis(30);

/// What the preview is made of.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PreviewSource {
    /// The demonstration from the current frame, re-anchored at the robot.
    Demonstration,
    /// The Policy panel's Ego chunk.
    Policy,
    /// A teleoperation target offset from the robot's pose.
    Teleop,
    /// The policy's chunk predicted from the robot's live view.
    LivePolicy,
}

/// The policy on the robot's view: its settings and where the loop is.
#[derive(Debug, Clone)]
struct LiveDrive {
    /// Actions of each chunk to execute (the paper's 28 of 32).
    execute: usize,
    /// Seed of the subsampling and the flow's noise.
    seed: u64,
    /// The seed New episode asks for.
    episode_seed: u32,
    /// The gripper command in force: the observation's gripper state.
    gripper_command: f64,
    /// After each executed chunk, predict the next and ask for Confirm.
    keep_going: bool,
    /// The view count when the last chunk ended: the next chunk waits for a newer view.
    waiting_for_view: Option<u64>,
    /// Chunks executed in this episode.
    chunks: usize,
    /// How long the last prediction took (ms).
    latency_ms: Option<f64>,
    /// The gripper command the chunk previewed ends with.
    previewed_gripper: Option<f64>,
}

impl Default for LiveDrive {
    fn default() -> Self {
        Self {
            execute: 28,
            seed: 0,
            episode_seed: 0,
            gripper_command: 0.0,
            keep_going: true,
            waiting_for_view: None,
            chunks: 0,
            latency_ms: None,
            previewed_gripper: None,
        }
    }
}

#[derive(Debug, Clone)]
struct Preview {
    source: PreviewSource,
    trajectory: Trajectory,
    verdict: Result<(), String>,
    world_from_base: Pose,
    teleop_target: Option<Pose>,
}

#[derive(Debug, Clone, Copy)]
struct Execution {
    started: Instant,
    duration_s: f64,
    teleop: bool,
}

/// What the page and the tests read of the panel.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct RobotStatus {
    /// `connecting`, `connected` or `closed: why` (`None`: no link).
    pub link: Option<String>,
    /// The robot's reported `armed` and `e-stopped`.
    pub armed: Option<bool>,
    /// Whether the robot's e-stop is latched.
    pub estopped: Option<bool>,
    /// The last round trip to the server (ms).
    pub round_trip_ms: Option<f64>,
    /// The robot's position in its base frame.
    pub position_m: Option<[f64; 3]>,
    /// Points in the preview shown.
    pub preview_points: Option<usize>,
    /// The local verdict on it (`ok` or why not).
    pub verdict: Option<String>,
    /// Whether Confirm is being asked for.
    pub confirming: bool,
    /// Progress through the executing motion, 0 … 1.
    pub progress: Option<f64>,
    /// Motions completed.
    pub executed: usize,
    /// The last message (a refusal, a drop, an error).
    pub message: Option<String>,
    /// Points in the robot's latest view (`/umr/points`), once watched.
    pub view_points: Option<usize>,
    /// Chunks the policy on the robot's view executed in this episode.
    pub live_chunks: usize,
    /// Whether the simulator's episode succeeded (`/umr/episode_status`).
    pub episode_succeeded: Option<bool>,
}

/// The Robot panel.
pub struct RobotPanel {
    url: String,
    token: String,
    link: Option<RobotLink>,
    source: PreviewSource,
    steps: usize,
    time_scale: f64,
    teleop_offset_cm: [f64; 3],
    preview: Option<Preview>,
    /// `world_from_base`: where the robot is drawn in W (see the module docs).
    anchor: Option<Pose>,
    confirming: bool,
    pending_arm: Option<String>,
    execution: Option<Execution>,
    executed: usize,
    message: Option<String>,
    live: LiveDrive,
}

impl Default for RobotPanel {
    fn default() -> Self {
        Self {
            url: DEFAULT_URL.to_owned(),
            token: String::new(),
            link: None,
            source: PreviewSource::Demonstration,
            steps: 32,
            time_scale: 2.0,
            teleop_offset_cm: [0.0, 0.0, 5.0],
            preview: None,
            anchor: None,
            confirming: false,
            pending_arm: None,
            execution: None,
            executed: 0,
            message: None,
            live: LiveDrive::default(),
        }
    }
}

impl RobotPanel {
    /// Set the URL to connect to.
    pub fn set_url(&mut self, url: &str) {
        url.clone_into(&mut self.url);
    }

    /// Choose what the preview is made of.
    pub fn set_source(&mut self, source: PreviewSource) {
        self.source = source;
        self.preview = None;
        self.confirming = false;
        self.live.waiting_for_view = None;
        if source == PreviewSource::LivePolicy
            && let Some(link) = &mut self.link
        {
            link.watch_scene();
        }
    }

    /// Actions of each live chunk to execute (1 ..= 32).
    pub fn set_live_execute(&mut self, actions: usize) {
        self.live.execute = actions.clamp(1, 32);
    }

    /// After each executed live chunk, predict the next and ask for Confirm (or not).
    pub fn set_live_keep_going(&mut self, on: bool) {
        self.live.keep_going = on;
    }

    /// Ask the simulator behind the link for a new episode with `seed`; the live loop starts
    /// over (gripper open, no chunk executed).
    pub fn new_episode(&mut self, seed: u32) {
        let Some(link) = &mut self.link else { return };
        link.watch_scene();
        link.new_episode(seed);
        self.live.episode_seed = seed;
        self.live.gripper_command = 0.0;
        self.live.chunks = 0;
        self.live.waiting_for_view = None;
        self.preview = None;
        self.confirming = false;
    }

    /// Stretch the demonstration's and the policy's timing by this factor (2: half speed).
    pub fn set_time_scale(&mut self, scale: f64) {
        self.time_scale = scale.clamp(0.1, 100.0);
    }

    /// Connect (a previous link is dropped first).
    pub fn connect(&mut self, ctx: Option<&egui::Context>) {
        self.disconnect();
        let token = Some(self.token.clone()).filter(|t| !t.is_empty());
        let result = match ctx {
            Some(ctx) => {
                let ctx = ctx.clone();
                RobotLink::connect_with_wakeup(&self.url, token, move || ctx.request_repaint())
            }
            None => RobotLink::connect(&self.url, token),
        };
        match result {
            Ok(mut link) => {
                if self.source == PreviewSource::LivePolicy {
                    link.watch_scene();
                }
                self.link = Some(link);
                self.message = None;
            }
            Err(e) => self.message = Some(e.to_string()),
        }
    }

    /// Drop the connection (stopping any motion first).
    pub fn disconnect(&mut self) {
        if let Some(link) = &mut self.link
            && link.commanding()
        {
            link.stop();
        }
        self.link = None;
        self.anchor = None;
        self.execution = None;
        self.confirming = false;
        self.pending_arm = None;
    }

    /// The panel's state.
    #[must_use]
    pub fn status(&self) -> RobotStatus {
        let link = self.link.as_ref();
        RobotStatus {
            link: link.map(|l| match l.state() {
                LinkState::Connecting => "connecting".to_owned(),
                LinkState::Connected => "connected".to_owned(),
                LinkState::Closed(why) => format!("closed: {why}"),
            }),
            armed: link.and_then(|l| l.robot().armed),
            estopped: link.and_then(|l| l.robot().estopped),
            round_trip_ms: link
                .and_then(RobotLink::round_trip)
                .map(|d| d.as_secs_f64() * 1e3),
            position_m: link
                .and_then(|l| l.robot().base_from_ee)
                .map(|p| [p.translation.x, p.translation.y, p.translation.z]),
            preview_points: self.preview.as_ref().map(|p| p.trajectory.points.len()),
            verdict: self.preview.as_ref().map(|p| match &p.verdict {
                Ok(()) => "ok".to_owned(),
                Err(e) => e.clone(),
            }),
            confirming: self.confirming,
            progress: self.progress(Instant::now()),
            executed: self.executed,
            message: self.message.clone(),
            view_points: link
                .and_then(|l| l.robot().cloud.as_ref())
                .map(|c| c.points.len()),
            live_chunks: self.live.chunks,
            episode_succeeded: link.and_then(episode_succeeded),
        }
    }

    /// What the robot last reported, while connected.
    #[must_use]
    pub fn robot_state(&self) -> Option<RobotState> {
        self.link.as_ref().map(|l| l.robot().clone())
    }

    fn progress(&self, now: Instant) -> Option<f64> {
        let e = self.execution?;
        if e.teleop {
            return None;
        }
        Some((now.duration_since(e.started).as_secs_f64() / e.duration_s.max(1e-9)).min(1.0))
    }

    /// Build the preview at the current frame from the chosen source; `policy` is the Policy
    /// panel's Ego chunk and its frame.
    pub fn preview(&mut self, state: &ViewerState, policy: Option<(usize, Vec<Action>)>) {
        self.confirming = false;
        let built = self.build(state, policy);
        self.show_preview(built);
    }

    fn show_preview(&mut self, built: Result<Preview, String>) {
        match built {
            Ok(preview) => {
                self.anchor = Some(preview.world_from_base);
                self.preview = Some(preview);
                self.message = None;
            }
            Err(why) => {
                self.preview = None;
                self.message = Some(why);
            }
        }
    }

    /// Predict the next chunk from the robot's live view with `model` and preview it.
    pub fn preview_live(&mut self, state: &ViewerState, model: Option<&LoadedPolicy>) {
        self.confirming = false;
        let built = self.build_live(state, model);
        self.show_preview(built);
    }

    fn build_live(
        &mut self,
        state: &ViewerState,
        model: Option<&LoadedPolicy>,
    ) -> Result<Preview, String> {
        let model = model.ok_or("open the Policy panel to load a checkpoint first")?;
        let link = self.link.as_ref().ok_or("not connected")?;
        let started = Instant::now();
        // The simulator's task, else the open demonstration's.
        let instruction = link
            .robot()
            .episode_instruction()
            .map(str::to_owned)
            .or_else(|| {
                state
                    .episode()
                    .and_then(|e| e.instruction())
                    .map(str::to_owned)
            })
            .unwrap_or_default();
        let chunk = next_chunk(
            link.robot(),
            &model.policy,
            model.meta.stats(),
            &ChunkRequest {
                instruction: &instruction,
                gripper_command: self.live.gripper_command,
                execute: self.live.execute,
                time_scale: self.time_scale,
                seed: self.live.seed,
            },
        )
        .map_err(|e| e.to_string())?;
        self.live.latency_ms = Some(started.elapsed().as_secs_f64() * 1e3);
        self.live.previewed_gripper = Some(chunk.gripper_command);
        let verdict = link.verdict(&chunk.trajectory).map_err(|e| e.to_string());
        Ok(Preview {
            source: PreviewSource::LivePolicy,
            trajectory: chunk.trajectory,
            verdict,
            // The robot's frame is drawn as W (see the module docs).
            world_from_base: Pose::identity(),
            teleop_target: None,
        })
    }

    fn build(
        &self,
        state: &ViewerState,
        policy: Option<(usize, Vec<Action>)>,
    ) -> Result<Preview, String> {
        let link = self.link.as_ref().ok_or("not connected")?;
        let robot = link.robot();
        let base_from_ee = robot
            .base_from_ee
            .ok_or("the robot's pose is not known yet")?;
        let gripper = robot.gripper.unwrap_or(0.0);
        let episode = state.episode().ok_or("no demonstration is open")?;
        let times = episode.timestamps_s();
        let dt_s = if times.len() >= 2 {
            (times[1] - times[0]).max(1e-3)
        } else {
            0.05
        };
        let (frame, mut trajectory, teleop_target) = match self.source {
            PreviewSource::Demonstration => {
                let frame = state.frame();
                let t = Trajectory::from_demonstration(
                    episode.world_from_ee(),
                    episode.gripper(),
                    times,
                    frame,
                    Some(self.steps),
                    &base_from_ee,
                    gripper,
                )
                .map_err(|e| e.to_string())?;
                (frame, t, None)
            }
            PreviewSource::Policy => {
                let (frame, chunk) = policy.ok_or("predict a chunk in the Policy panel first")?;
                let t = Trajectory::from_ego_chunk(&chunk, dt_s, &base_from_ee, gripper)
                    .map_err(|e| e.to_string())?;
                (frame, t, None)
            }
            PreviewSource::LivePolicy => {
                return Err("the live policy previews through preview_live".into());
            }
            PreviewSource::Teleop => {
                let [x, y, z] = self.teleop_offset_cm.map(|c| c * 1e-2);
                let target = Pose::translation(x, y, z) * base_from_ee;
                let t = Trajectory {
                    points: vec![
                        TrajectoryPoint {
                            time_s: 0.0,
                            base_from_ee,
                            gripper,
                        },
                        TrajectoryPoint {
                            time_s: 1.0,
                            base_from_ee: target,
                            gripper,
                        },
                    ],
                };
                (state.frame(), t, Some(target))
            }
        };
        if teleop_target.is_none() {
            for p in &mut trajectory.points {
                p.time_s *= self.time_scale;
            }
        }
        let verdict = match teleop_target {
            // Teleop targets are clamped and rate-limited by the server, not refused.
            Some(_) => Ok(()),
            None => link.verdict(&trajectory).map_err(|e| e.to_string()),
        };
        let c = episode
            .world_from_ee()
            .get(frame)
            .copied()
            .unwrap_or_else(Pose::identity);
        Ok(Preview {
            source: self.source,
            trajectory,
            verdict,
            world_from_base: c * base_from_ee.inverse(),
            teleop_target,
        })
    }

    /// Execute: ask for Confirm (only with an accepted preview on a live link).
    pub fn request_execute(&mut self) {
        let ok = self.preview.as_ref().is_some_and(|p| p.verdict.is_ok());
        let live = self.link.as_ref().is_some_and(RobotLink::is_connected);
        if ok && live && self.execution.is_none() {
            self.confirming = true;
        }
    }

    /// Cancel the Confirm question.
    pub fn cancel(&mut self) {
        self.confirming = false;
    }

    /// Confirm: arm if needed, then send the previewed motion.
    pub fn confirm(&mut self, now: Instant) {
        if !self.confirming {
            return;
        }
        self.confirming = false;
        let Some(link) = &mut self.link else { return };
        if link.robot().armed == Some(true) {
            self.send(now);
        } else {
            self.pending_arm = Some(link.arm(true, now));
        }
    }

    /// Send the preview, re-anchored if the robot moved since it was made.
    fn send(&mut self, now: Instant) {
        let (Some(link), Some(preview)) = (&mut self.link, &mut self.preview) else {
            return;
        };
        let Some(current) = link.robot().base_from_ee else {
            self.message = Some("the robot's pose is not known".into());
            return;
        };
        let planned_start = preview
            .trajectory
            .points
            .first()
            .map_or(current, |p| p.base_from_ee);
        if se3::translation_distance_m(&planned_start, &current) > 1e-6 {
            let shift = current * planned_start.inverse();
            for p in &mut preview.trajectory.points {
                p.base_from_ee = shift * p.base_from_ee;
            }
            preview.teleop_target = preview.teleop_target.map(|t| shift * t);
        }
        let result = match preview.teleop_target {
            Some(target) => link.teleop(&target, now),
            None => link.execute(&preview.trajectory, now),
        };
        match result {
            Ok(()) => {
                self.execution = Some(Execution {
                    started: now,
                    duration_s: preview.trajectory.duration_s(),
                    teleop: preview.teleop_target.is_some(),
                });
                self.message = None;
                if preview.source == PreviewSource::LivePolicy
                    && let Some(gripper) = self.live.previewed_gripper
                {
                    self.live.gripper_command = gripper;
                }
            }
            Err(e) => self.message = Some(e.to_string()),
        }
    }

    /// Stop the motion (the robot holds).
    pub fn stop(&mut self) {
        if let Some(link) = &mut self.link {
            link.stop();
        }
        self.execution = None;
        self.confirming = false;
        self.pending_arm = None;
    }

    /// Latch the e-stop.
    pub fn estop(&mut self, now: Instant) {
        if let Some(link) = &mut self.link {
            link.estop(now);
        }
        self.execution = None;
        self.confirming = false;
        self.pending_arm = None;
        self.message = Some("e-stop".into());
    }

    /// Handle the link and keep the overlay current; called every frame, open or not.
    pub fn tick(
        &mut self,
        state: &mut ViewerState,
        model: Option<&LoadedPolicy>,
        ctx: &egui::Context,
    ) {
        let now = Instant::now();
        if self.link.is_some() && ctx.input(|i| i.key_pressed(egui::Key::Escape)) {
            self.estop(now);
        }
        if self.source == PreviewSource::Teleop
            && self.link.is_some()
            && !ctx.memory(|m| m.focused().is_some())
        {
            let step = ctx.input(|i| {
                let key = |k: egui::Key| f64::from(u8::from(i.key_pressed(k)));
                [
                    key(egui::Key::I) - key(egui::Key::K),
                    key(egui::Key::J) - key(egui::Key::L),
                    key(egui::Key::U) - key(egui::Key::O),
                ]
            });
            if step.iter().any(|s| s.abs() > 0.5) {
                self.nudge_teleop(step, state, now);
            }
        }
        self.poll(now);
        self.continue_live(state, model);
        if self.link.is_some() {
            ctx.request_repaint_after(REPAINT);
        }
        self.anchor_on_first_pose(state);
        state.set_robot_overlay(self.overlay());
    }

    /// After a live chunk ended: once a newer view arrives, predict the next chunk and ask for
    /// Confirm, or stop when the episode succeeded (without a UI: the page's hooks and tests).
    pub fn continue_live(&mut self, state: &ViewerState, model: Option<&LoadedPolicy>) {
        let Some(seen) = self.live.waiting_for_view else {
            return;
        };
        let Some(link) = &self.link else {
            self.live.waiting_for_view = None;
            return;
        };
        if episode_succeeded(link) == Some(true) {
            self.live.waiting_for_view = None;
            self.message = Some(format!(
                "the episode succeeded after {} chunk(s)",
                self.live.chunks
            ));
            return;
        }
        if link.robot().clouds_received <= seen {
            return;
        }
        self.live.waiting_for_view = None;
        self.preview_live(state, model);
        self.request_execute();
    }

    /// Move the teleop target by `step_cm` (base frame). While teleoperating, the new target is
    /// sent at once (the server approaches it at its rate limits); otherwise the preview follows.
    pub fn nudge_teleop(&mut self, step_cm: [f64; 3], state: &ViewerState, now: Instant) {
        for (offset, step) in self.teleop_offset_cm.iter_mut().zip(step_cm) {
            *offset = (*offset + step).clamp(-30.0, 30.0);
        }
        let teleoperating = self.execution.is_some_and(|e| e.teleop);
        let anchor = self.preview.as_ref().and_then(|p| {
            p.teleop_target
                .map(|t| (t, p.trajectory.points.first().map(|q| q.base_from_ee)))
        });
        if teleoperating && let (Some((_, Some(origin))), Some(link)) = (anchor, &mut self.link) {
            // Offsets are from where teleoperation started, not from where the hand is now.
            let [x, y, z] = self.teleop_offset_cm.map(|c| c * 1e-2);
            let target = Pose::translation(x, y, z) * origin;
            if let Err(e) = link.teleop(&target, now) {
                self.message = Some(e.to_string());
            }
            if let Some(preview) = &mut self.preview {
                preview.teleop_target = Some(target);
                if let Some(last) = preview.trajectory.points.last_mut() {
                    last.base_from_ee = target;
                }
            }
        } else if self
            .preview
            .as_ref()
            .is_some_and(|p| p.source == PreviewSource::Teleop)
        {
            self.preview(state, None);
        }
    }

    /// Handle what arrived on the link (without a UI: the page's hooks and the tests).
    pub fn poll(&mut self, now: Instant) {
        let Some(link) = &mut self.link else { return };
        let events = link.poll(now);
        for event in events {
            match event {
                LinkEvent::Closed(why) => {
                    self.execution = None;
                    self.confirming = false;
                    self.pending_arm = None;
                    self.message = Some(format!("connection lost: {why}; nothing more is sent"));
                }
                LinkEvent::Status {
                    level: Level::Error,
                    msg,
                } => {
                    // Part of a motion refused (e.g. its gripper half): stop all of it.
                    if self.execution.take().is_some()
                        && let Some(link) = &mut self.link
                    {
                        link.stop();
                    }
                    self.message = Some(msg);
                }
                LinkEvent::Status { msg, .. } if msg.starts_with("motion stopped") => {
                    self.execution = None;
                    self.message = Some(msg);
                }
                LinkEvent::ServiceResult {
                    id,
                    success,
                    message,
                    ..
                } if Some(&id) == self.pending_arm.as_ref() => {
                    self.pending_arm = None;
                    if success {
                        self.send(now);
                    } else {
                        self.message = Some(format!("/umr/arm: {message}"));
                    }
                }
                _ => {}
            }
        }
        if let Some(e) = self.execution
            && !e.teleop
            && now.duration_since(e.started).as_secs_f64() >= e.duration_s + 0.1
        {
            self.execution = None;
            self.executed += 1;
            if let Some(link) = &mut self.link {
                link.finish();
                if self.preview.as_ref().map(|p| p.source) == Some(PreviewSource::LivePolicy) {
                    self.live.chunks += 1;
                    if self.live.keep_going {
                        self.live.waiting_for_view = Some(link.robot().clouds_received);
                    }
                }
            }
        }
        // The link stops commanding when the server stopped the motion or the link dropped.
        if self.execution.is_some() && !self.link.as_ref().is_some_and(RobotLink::commanding) {
            self.execution = None;
        }
    }

    fn overlay(&self) -> Option<RobotOverlay> {
        let world_from_base = self.anchor?;
        let live = self
            .link
            .as_ref()
            .and_then(|l| l.robot().base_from_ee)
            .map(|p| world_from_base * p);
        let preview = self.preview.as_ref();
        let view = match (&self.source, self.link.as_ref()) {
            (PreviewSource::LivePolicy, Some(link)) => {
                link.robot().cloud.as_ref().map_or_else(Vec::new, |cloud| {
                    let to_world = world_from_base.cast::<f32>();
                    cloud
                        .points
                        .iter()
                        .enumerate()
                        .map(|(i, p)| {
                            let [r, g, b] = cloud
                                .colors
                                .as_ref()
                                .and_then(|c| c.get(i).copied())
                                .unwrap_or([160, 160, 160]);
                            let w = to_world * nalgebra::Point3::from(*p);
                            PointInstance {
                                position: [w.x, w.y, w.z],
                                color: [r, g, b, 255],
                            }
                        })
                        .collect()
                })
            }
            _ => Vec::new(),
        };
        Some(RobotOverlay {
            view,
            path: preview.map_or_else(Vec::new, |p| {
                p.trajectory
                    .points
                    .iter()
                    .map(|q| world_from_base * q.base_from_ee)
                    .collect()
            }),
            accepted: preview.is_some_and(|p| p.verdict.is_ok()),
            live,
        })
    }

    /// Until a preview sets it, anchor the robot at the frame shown when its pose first came,
    /// so its live hand is drawn from the start.
    fn anchor_on_first_pose(&mut self, state: &ViewerState) {
        if self.anchor.is_some() {
            return;
        }
        if self.source == PreviewSource::LivePolicy && self.link.is_some() {
            self.anchor = Some(Pose::identity());
            return;
        }
        let pose = self.link.as_ref().and_then(|l| l.robot().base_from_ee);
        let c = state
            .episode()
            .and_then(|e| e.world_from_ee().get(state.frame()).copied());
        if let (Some(base_from_ee), Some(c)) = (pose, c) {
            self.anchor = Some(c * base_from_ee.inverse());
        }
    }

    /// Draw the panel; `policy` is the Policy panel's Ego chunk and its frame, `model` its
    /// checkpoint (for the policy on the robot's view).
    pub fn ui(
        &mut self,
        state: &mut ViewerState,
        policy: Option<(usize, Vec<Action>)>,
        model: Option<&LoadedPolicy>,
        ui: &mut egui::Ui,
    ) {
        egui::CollapsingHeader::new("Robot")
            .default_open(false)
            .show(ui, |ui| self.body(state, policy, model, ui));
    }

    fn body(
        &mut self,
        state: &mut ViewerState,
        policy: Option<(usize, Vec<Action>)>,
        model: Option<&LoadedPolicy>,
        ui: &mut egui::Ui,
    ) {
        let now = Instant::now();
        ui.horizontal(|ui| {
            let label = ui.label("URL");
            ui.add(egui::TextEdit::singleline(&mut self.url).desired_width(150.0))
                .labelled_by(label.id);
            if self.link.is_none() {
                if ui.button("Connect").clicked() {
                    self.connect(Some(ui.ctx()));
                }
            } else if ui.button("Disconnect").clicked() {
                self.disconnect();
            }
        });
        if self.link.is_none() {
            ui.horizontal(|ui| {
                let label = ui.label("token");
                ui.add(
                    egui::TextEdit::singleline(&mut self.token)
                        .password(true)
                        .desired_width(120.0),
                )
                .labelled_by(label.id);
            });
        }
        let red = egui::Color32::from_rgb(230, 80, 80);
        if let Some(message) = &self.message {
            ui.colored_label(red, message);
        }
        let Some(link) = &self.link else {
            ui.weak("start a robot with `umr robot`, or a ROS 2 robot behind rosbridge_server");
            return;
        };
        match link.state() {
            LinkState::Connecting => {
                ui.horizontal(|ui| {
                    ui.spinner();
                    ui.label("connecting...");
                });
                return;
            }
            LinkState::Closed(why) => {
                ui.colored_label(red, format!("disconnected: {why}"));
                return;
            }
            LinkState::Connected => {}
        }
        self.state_ui(now, ui);
        ui.separator();
        self.preview_ui(state, policy, model, now, ui);
    }

    /// The robot's state, Stop, E-stop and arming.
    fn state_ui(&mut self, now: Instant, ui: &mut egui::Ui) {
        let Some(link) = &self.link else { return };
        let robot = link.robot().clone();
        let yes_no = |v: Option<bool>| v.map_or("?", |b| if b { "yes" } else { "no" });
        ui.label(format!(
            "armed {}, e-stop {}, round trip {}",
            yes_no(robot.armed),
            yes_no(robot.estopped),
            link.round_trip().map_or("?".to_owned(), |d| format!(
                "{:.1} ms",
                d.as_secs_f64() * 1e3
            ))
        ));
        if let Some(p) = robot.base_from_ee {
            ui.label(format!(
                "hand at ({:.3}, {:.3}, {:.3}) m in {:?}, gripper {:.2}",
                p.translation.x,
                p.translation.y,
                p.translation.z,
                robot.frame_id,
                robot.gripper.unwrap_or(0.0)
            ));
        }
        ui.horizontal(|ui| {
            if ui.button("Stop").clicked() {
                self.stop();
            }
            let estop =
                egui::Button::new(egui::RichText::new("E-STOP (Esc)").color(egui::Color32::WHITE))
                    .fill(egui::Color32::from_rgb(180, 30, 30));
            if ui.add(estop).clicked() {
                self.estop(now);
            }
        });
        if let Some(link) = &mut self.link {
            ui.horizontal(|ui| {
                if robot.estopped == Some(true) {
                    if ui.button("Clear e-stop").clicked() {
                        link.clear_estop(now);
                    }
                } else if robot.armed == Some(true) {
                    if ui.button("Disarm").clicked() {
                        link.arm(false, now);
                    }
                } else if ui.button("Arm").clicked() {
                    link.arm(true, now);
                }
            });
        }
    }

    /// The preview's source and settings, Preview, Execute and Confirm, progress and statuses.
    fn preview_ui(
        &mut self,
        state: &mut ViewerState,
        policy: Option<(usize, Vec<Action>)>,
        model: Option<&LoadedPolicy>,
        now: Instant,
        ui: &mut egui::Ui,
    ) {
        let red = egui::Color32::from_rgb(230, 80, 80);
        self.settings_ui(ui);
        if self.source == PreviewSource::LivePolicy {
            self.live_ui(model.is_some(), ui);
        }
        ui.horizontal(|ui| {
            if ui.button("Preview").clicked() {
                if self.source == PreviewSource::LivePolicy {
                    self.preview_live(state, model);
                } else {
                    self.preview(state, policy);
                }
            }
            let can_execute = self.preview.as_ref().is_some_and(|p| p.verdict.is_ok())
                && self.execution.is_none();
            if ui
                .add_enabled(can_execute, egui::Button::new("Execute..."))
                .clicked()
            {
                self.request_execute();
            }
        });
        if let Some(preview) = &self.preview {
            let what = match preview.source {
                PreviewSource::Demonstration => "demonstration",
                PreviewSource::Policy => "policy chunk",
                PreviewSource::Teleop => "teleop target",
                PreviewSource::LivePolicy => "policy chunk on the robot's view",
            };
            ui.label(format!(
                "{what}: {} points, {:.2} s",
                preview.trajectory.points.len(),
                preview.trajectory.duration_s()
            ));
            match &preview.verdict {
                Ok(()) => {
                    ui.colored_label(
                        egui::Color32::from_rgb(70, 200, 110),
                        "safety check: ok (green path)",
                    );
                }
                Err(why) => {
                    ui.colored_label(red, format!("refused (red path): {why}"));
                }
            }
        }
        if self.confirming {
            let (points, duration) = self.preview.as_ref().map_or((0, 0.0), |p| {
                (p.trajectory.points.len(), p.trajectory.duration_s())
            });
            ui.label(format!(
                "Send {points} points over {duration:.2} s to {}?",
                self.url
            ));
            ui.horizontal(|ui| {
                if ui.button("Confirm").clicked() {
                    self.confirm(now);
                }
                if ui.button("Cancel").clicked() {
                    self.cancel();
                }
            });
        }
        if let Some(progress) = self.progress(now) {
            ui.add(egui::ProgressBar::new(progress as f32).text("executing"));
        } else if self.execution.is_some() {
            ui.label("teleoperating: Stop ends it");
        }
        if let Some(link) = &self.link {
            for (level, msg) in link.statuses().rev().take(3) {
                ui.weak(format!("{}: {msg}", level.as_str()));
            }
        }
    }
    /// The policy on the robot's view: what the robot shows, the episode, the loop's settings.
    fn live_ui(&mut self, has_model: bool, ui: &mut egui::Ui) {
        let Some(link) = &self.link else { return };
        let robot = link.robot();
        match (&robot.cloud, &robot.cloud_error) {
            (_, Some(why)) => {
                ui.colored_label(
                    egui::Color32::from_rgb(230, 80, 80),
                    format!("/umr/points: {why}"),
                );
            }
            (Some(cloud), None) => {
                ui.label(format!(
                    "view: {} points in {:?} ({} received)",
                    cloud.points.len(),
                    cloud.header.frame_id,
                    robot.clouds_received
                ));
            }
            (None, None) => {
                ui.weak("no view yet: the robot publishes none on /umr/points");
            }
        }
        if let Some(status) = &robot.episode {
            let field = |name: &str| status.get(name).map_or("?".to_owned(), ToString::to_string);
            ui.label(format!(
                "episode: seed {}, step {}, succeeded {}; {} chunk(s) executed",
                field("seed"),
                field("step"),
                field("succeeded"),
                self.live.chunks
            ));
        }
        if !has_model {
            ui.weak("open the Policy panel to load a checkpoint");
        }
        if let Some(ms) = self.live.latency_ms {
            ui.weak(format!("last prediction {ms:.0} ms"));
        }
        ui.horizontal(|ui| {
            ui.add(
                egui::DragValue::new(&mut self.live.execute)
                    .range(1..=32)
                    .prefix("execute "),
            );
            ui.add(egui::DragValue::new(&mut self.live.seed).prefix("seed "));
            ui.checkbox(&mut self.live.keep_going, "next chunk after each");
        });
        ui.horizontal(|ui| {
            let mut seed = self.live.episode_seed;
            ui.add(egui::DragValue::new(&mut seed).prefix("episode seed "));
            self.live.episode_seed = seed;
            if ui.button("New episode").clicked() {
                self.new_episode(seed);
            }
        });
    }

    /// The preview's source and its settings.
    fn settings_ui(&mut self, ui: &mut egui::Ui) {
        ui.horizontal(|ui| {
            for (source, label) in [
                (PreviewSource::Demonstration, "Demonstration"),
                (PreviewSource::Policy, "Policy chunk"),
                (PreviewSource::Teleop, "Teleop"),
                (PreviewSource::LivePolicy, "Policy on the robot's view"),
            ] {
                if ui.selectable_label(self.source == source, label).clicked() {
                    self.set_source(source);
                }
            }
        });
        match self.source {
            PreviewSource::Teleop => {
                ui.horizontal(|ui| {
                    for (axis, value) in ["x", "y", "z"].iter().zip(&mut self.teleop_offset_cm) {
                        ui.add(
                            egui::DragValue::new(value)
                                .range(-30.0..=30.0)
                                .speed(0.2)
                                .prefix(format!("{axis} "))
                                .suffix(" cm"),
                        );
                    }
                });
            }
            _ => {
                ui.horizontal(|ui| {
                    if self.source == PreviewSource::Demonstration {
                        ui.add(
                            egui::DragValue::new(&mut self.steps)
                                .range(1..=1000)
                                .prefix("steps "),
                        );
                    }
                    ui.add(
                        egui::DragValue::new(&mut self.time_scale)
                            .range(0.1..=100.0)
                            .speed(0.05)
                            .prefix("time × "),
                    );
                });
            }
        }
    }
}

/// Whether the simulator's episode succeeded, from its latest `/umr/episode_status`.
fn episode_succeeded(link: &RobotLink) -> Option<bool> {
    link.robot().episode_succeeded()
}
